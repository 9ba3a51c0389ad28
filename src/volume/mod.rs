//! The volume model: a regular grid of scalar samples with real units.
//!
//! A [`Volume`] keeps the voxel type it was stored with (u8, u16, i16, f32), the linear map from
//! stored values to data units (NIfTI's `scl_slope`/`scl_inter`; identity elsewhere, so CT stays
//! in Hounsfield units), the voxel spacing in millimetres, the placement of the grid in world space
//! (`world_from_voxel`), the finite value range in data units and a histogram computed once at load.
//!
//! Layout: x varies fastest, then y, then z (`index = x + nx * (y + ny * z)`).

pub mod gradient_histogram;
pub mod histogram;
pub mod io;
pub mod phantom;
pub mod voxels;

/// Default limit on the memory a volume's voxels may take (4 GiB).
pub const DEFAULT_MAX_BYTES: u64 = 4 << 30;

use glam::{DMat3, DMat4, DVec3};

pub use histogram::{Histogram, HistogramSummary};

pub use voxels::{ValueMap, VoxelData, VoxelType};

/// Where the grid sits in world space (millimetres where the format says so).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Distance between sample centres along x, y, z (always positive).
    pub spacing: DVec3,
    /// World position of voxel (0, 0, 0).
    pub origin: DVec3,
    /// Unit direction of each grid axis in world space (columns: i, j, k).
    pub axes: DMat3,
    /// What the spacing is measured in.
    pub unit: SpacingUnit,
    /// Which patient frame world coordinates are in, when the file says.
    pub patient: PatientFrame,
}

/// The patient frame a volume's world coordinates are given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum PatientFrame {
    /// DICOM's: +x towards the patient's left, +y posterior, +z superior (head).
    Lps,
    /// NIfTI's (and RAS+ NRRD's): +x right, +y anterior, +z superior.
    Ras,
    /// The file does not place the grid in a patient frame (raw, QVIS, VolPack, phantoms,
    /// NRRD without `space`).
    Unknown,
}

impl PatientFrame {
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Lps => "LPS",
            Self::Ras => "RAS",
            Self::Unknown => "none",
        }
    }
}

/// The unit of a volume's spacing and world coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SpacingUnit {
    /// Millimetres, as stated by the file (or the command line).
    Millimetre,
    /// The file states no spacing; 1 × 1 × 1 is assumed.
    Unspecified,
    /// The analytic phantoms' cube [−1, 1]³.
    Phantom,
}

impl SpacingUnit {
    /// The unit's short name, for a rate per length ("value/mm").
    #[must_use]
    pub fn short(self) -> &'static str {
        match self {
            Self::Millimetre => "mm",
            Self::Unspecified | Self::Phantom => "unit",
        }
    }

    /// Suffix for printing a length.
    #[must_use]
    pub fn suffix(self) -> &'static str {
        match self {
            Self::Millimetre => " mm",
            Self::Unspecified => " (not stored; assumed)",
            Self::Phantom => " (phantom units; the phantom spans [-1, 1])",
        }
    }
}

impl Default for Placement {
    fn default() -> Self {
        Self {
            spacing: DVec3::ONE,
            origin: DVec3::ZERO,
            axes: DMat3::IDENTITY,
            unit: SpacingUnit::Unspecified,
            patient: PatientFrame::Unknown,
        }
    }
}

impl Placement {
    #[must_use]
    pub fn with_spacing(spacing: DVec3) -> Self {
        Self {
            spacing,
            unit: SpacingUnit::Millimetre,
            ..Self::default()
        }
    }

    /// `origin + axes * diag(spacing) * index` as a homogeneous matrix.
    #[must_use]
    pub fn voxel_to_world(&self) -> DMat4 {
        let linear = self.axes * DMat3::from_diagonal(self.spacing);
        DMat4::from_cols(
            linear.x_axis.extend(0.0),
            linear.y_axis.extend(0.0),
            linear.z_axis.extend(0.0),
            self.origin.extend(1.0),
        )
    }

    /// The same placement in another patient frame (LPS ↔ RAS: x and y negated); `None` when
    /// either frame is unknown and they differ.
    #[must_use]
    pub fn in_frame(&self, frame: PatientFrame) -> Option<Self> {
        if frame == self.patient {
            return Some(*self);
        }
        if frame == PatientFrame::Unknown || self.patient == PatientFrame::Unknown {
            return None;
        }
        let flip = DMat3::from_diagonal(DVec3::new(-1.0, -1.0, 1.0));
        Some(Self {
            origin: flip * self.origin,
            axes: flip * self.axes,
            patient: frame,
            ..*self
        })
    }
}

/// Grid dimensions `[nx, ny, nz]`.
pub type Dims = [usize; 3];

/// A loaded or generated volume.
#[derive(Debug, Clone)]
pub struct Volume {
    /// A short display name (file name, or the phantom's address).
    pub name: String,
    dims: Dims,
    data: VoxelData,
    value_map: ValueMap,
    placement: Placement,
    range: [f64; 2],
    non_finite: usize,
    histogram: Histogram,
    display_window: Option<[f64; 2]>,
    note: Option<String>,
}

impl Volume {
    /// Build a volume; computes the value range and the histogram.
    ///
    /// # Panics
    /// If `data.len()` is not `dims[0] * dims[1] * dims[2]` (loaders check this first and
    /// report a [`io::LoadError`]); this is a programming error, not bad input.
    #[must_use]
    pub fn new(
        name: impl Into<String>,
        dims: Dims,
        data: VoxelData,
        value_map: ValueMap,
        placement: Placement,
    ) -> Self {
        assert_eq!(
            dims.iter().product::<usize>(),
            data.len(),
            "voxel count does not match the dimensions"
        );
        let (histogram, non_finite) = Histogram::compute(&data, value_map);
        let range = [histogram.min(), histogram.max()];
        Self {
            name: name.into(),
            dims,
            data,
            value_map,
            placement,
            range,
            non_finite,
            histogram,
            display_window: None,
            note: None,
        }
    }

    /// The display window the file recommends, `[centre, width]` in data units (DICOM's Window
    /// Center/Width); slice views start with it.
    #[must_use]
    pub fn with_display_window(mut self, window: Option<[f64; 2]>) -> Self {
        self.display_window = window.filter(|[c, w]| c.is_finite() && w.is_finite() && *w > 0.0);
        self
    }

    /// The file's recommended display window, `[centre, width]` in data units.
    #[must_use]
    pub fn display_window(&self) -> Option<[f64; 2]> {
        self.display_window
    }

    /// What the reader wants the user to know about how the file was read (one volume of a
    /// 4D series was picked, a header without orientation…); shown when the volume opens.
    #[must_use]
    pub fn with_note(mut self, note: impl Into<String>) -> Self {
        self.note = Some(note.into());
        self
    }

    /// The reader's note, if any.
    #[must_use]
    pub fn note(&self) -> Option<&str> {
        self.note.as_deref()
    }

    #[must_use]
    pub fn dims(&self) -> Dims {
        self.dims
    }

    #[must_use]
    pub fn voxel_count(&self) -> usize {
        self.data.len()
    }

    #[must_use]
    pub fn voxel_type(&self) -> VoxelType {
        self.data.voxel_type()
    }

    #[must_use]
    pub fn data(&self) -> &VoxelData {
        &self.data
    }

    #[must_use]
    pub fn value_map(&self) -> ValueMap {
        self.value_map
    }

    #[must_use]
    pub fn placement(&self) -> &Placement {
        &self.placement
    }

    #[must_use]
    pub fn spacing(&self) -> DVec3 {
        self.placement.spacing
    }

    /// Finite value range `[min, max]` in data units (NaN and Inf excluded). `[0, 0]` when
    /// no voxel is finite.
    #[must_use]
    pub fn range(&self) -> [f64; 2] {
        self.range
    }

    /// Number of NaN or infinite voxels (only float data can have them).
    #[must_use]
    pub fn non_finite_count(&self) -> usize {
        self.non_finite
    }

    #[must_use]
    pub fn histogram(&self) -> &Histogram {
        &self.histogram
    }

    /// Linear index of voxel (x, y, z).
    #[must_use]
    pub fn index(&self, x: usize, y: usize, z: usize) -> usize {
        x + self.dims[0] * (y + self.dims[1] * z)
    }

    /// The value of voxel (x, y, z) in data units.
    #[must_use]
    pub fn value(&self, x: usize, y: usize, z: usize) -> f64 {
        self.value_map.apply(self.data.get_f64(self.index(x, y, z)))
    }

    /// Homogeneous transform from voxel indices (x, y, z; voxel centres at integers) to world
    /// coordinates: `origin + axes * diag(spacing) * index`.
    #[must_use]
    pub fn world_from_voxel(&self) -> DMat4 {
        self.placement.voxel_to_world()
    }

    /// Voxel indices to patient coordinates, LPS millimetres (DICOM's frame), when the file
    /// places the grid in a patient frame.
    #[must_use]
    pub fn patient_from_voxel(&self) -> Option<DMat4> {
        self.placement
            .in_frame(PatientFrame::Lps)
            .map(|p| p.voxel_to_world())
    }

    /// The unit LPS directions of the voxel axes x, y, z (columns), when the file places the
    /// grid in the patient.
    #[must_use]
    pub fn patient_axes(&self) -> Option<DMat3> {
        self.placement.in_frame(PatientFrame::Lps).map(|p| p.axes)
    }

    /// Physical extent of the sampled grid (centre of the first to centre of the last voxel).
    #[must_use]
    pub fn extent(&self) -> DVec3 {
        let n = DVec3::new(
            self.dims[0] as f64,
            self.dims[1] as f64,
            self.dims[2] as f64,
        );
        (n - DVec3::ONE).max(DVec3::ZERO) * self.placement.spacing
    }
}
