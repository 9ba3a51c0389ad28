//! Slice inspection, independent of any UI: which voxel axes an axial, coronal or sagittal view
//! shows, how a view's zoom and pan map its pixels to the slice and back, window/level (with the
//! usual CT presets) and the readout of one voxel. The workstation's slice views, their shader
//! parameters and the tests all use these functions, so a click, a hover readout and the image
//! under the cursor agree by construction.

use glam::{DVec3, DVec4};

use crate::render::{Clip, ClipPlane, Crop};
use crate::volume::{Histogram, Volume};

/// The three axis-aligned slice orientations, named as for a patient scanned head first
/// (voxel x left–right, y front–back, z foot–head).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Axis {
    /// Plane of constant z (voxel x across, y down).
    Axial,
    /// Plane of constant y (voxel x across, z up).
    Coronal,
    /// Plane of constant x (voxel y across, z up).
    Sagittal,
}

impl Axis {
    pub const ALL: [Self; 3] = [Self::Axial, Self::Coronal, Self::Sagittal];

    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Axial => "Axial",
            Self::Coronal => "Coronal",
            Self::Sagittal => "Sagittal",
        }
    }

    /// The voxel axis perpendicular to the plane.
    #[must_use]
    pub fn normal(self) -> usize {
        match self {
            Self::Axial => 2,
            Self::Coronal => 1,
            Self::Sagittal => 0,
        }
    }

    /// The voxel axes shown across and down the view, and whether "down" runs against the
    /// axis (z is shown increasing upwards).
    #[must_use]
    pub fn plane_axes(self) -> (usize, usize, bool) {
        match self {
            Self::Axial => (0, 1, false),
            Self::Coronal => (0, 2, true),
            Self::Sagittal => (1, 2, true),
        }
    }
}

/// How a slice view frames its slice: the slice fitted into the view keeping its physical
/// aspect, magnified by `zoom` about the view centre and moved by `pan` (in mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Framing {
    pub zoom: f64,
    pub pan_mm: [f64; 2],
}

impl Default for Framing {
    fn default() -> Self {
        Self {
            zoom: 1.0,
            pan_mm: [0.0; 2],
        }
    }
}

/// Zoom limits of a slice view.
pub const MIN_ZOOM: f64 = 0.25;
pub const MAX_ZOOM: f64 = 64.0;

/// The affine map from view pixels to slice fractions: `fraction = pixel × scale + offset`,
/// per axis; fractions 0…1 cover the slice across and down the view (before any flip).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewMap {
    pub scale: [f64; 2],
    pub offset: [f64; 2],
}

impl ViewMap {
    #[must_use]
    pub fn to_fraction(&self, px: [f64; 2]) -> [f64; 2] {
        [
            px[0] * self.scale[0] + self.offset[0],
            px[1] * self.scale[1] + self.offset[1],
        ]
    }

    #[must_use]
    pub fn to_pixel(&self, f: [f64; 2]) -> [f64; 2] {
        [
            (f[0] - self.offset[0]) / self.scale[0],
            (f[1] - self.offset[1]) / self.scale[1],
        ]
    }
}

/// Physical width and height (mm) of a slice of `axis`.
#[must_use]
pub fn slice_size_mm(axis: Axis, dims: [usize; 3], spacing: DVec3) -> [f64; 2] {
    let (a, b, _) = axis.plane_axes();
    [dims[a] as f64 * spacing[a], dims[b] as f64 * spacing[b]]
}

impl Framing {
    /// The map for a view of `view_px` pixels (width, height).
    #[must_use]
    pub fn view_map(
        &self,
        axis: Axis,
        dims: [usize; 3],
        spacing: DVec3,
        view_px: [f64; 2],
    ) -> ViewMap {
        let [w_mm, h_mm] = slice_size_mm(axis, dims, spacing);
        let fit = (view_px[0] / w_mm).min(view_px[1] / h_mm).max(1e-9);
        let px_per_mm = fit * self.zoom;
        // pixel → mm from the slice centre: (p − c) / px_per_mm − pan; → fraction: mm / size + ½.
        let scale = [1.0 / (px_per_mm * w_mm), 1.0 / (px_per_mm * h_mm)];
        let offset = [
            0.5 - (0.5 * view_px[0] / px_per_mm + self.pan_mm[0]) / w_mm,
            0.5 - (0.5 * view_px[1] / px_per_mm + self.pan_mm[1]) / h_mm,
        ];
        ViewMap { scale, offset }
    }

    /// Zoom by `factor` keeping the slice point under `anchor_px` where it is.
    pub fn zoom_about(
        &mut self,
        factor: f64,
        anchor_px: [f64; 2],
        axis: Axis,
        dims: [usize; 3],
        spacing: DVec3,
        view_px: [f64; 2],
    ) {
        let before = self
            .view_map(axis, dims, spacing, view_px)
            .to_fraction(anchor_px);
        self.zoom = (self.zoom * factor).clamp(MIN_ZOOM, MAX_ZOOM);
        let after = self
            .view_map(axis, dims, spacing, view_px)
            .to_fraction(anchor_px);
        let [w_mm, h_mm] = slice_size_mm(axis, dims, spacing);
        // A pan of +1 mm moves the fraction under a fixed pixel by −1/size.
        self.pan_mm[0] += (after[0] - before[0]) * w_mm;
        self.pan_mm[1] += (after[1] - before[1]) * h_mm;
    }
}

/// The physical length (mm for scans) of a line between two slice fractions of `axis`.
#[must_use]
pub fn length_mm(axis: Axis, dims: [usize; 3], spacing: DVec3, a: [f64; 2], b: [f64; 2]) -> f64 {
    let [w, h] = slice_size_mm(axis, dims, spacing);
    ((b[0] - a[0]) * w).hypot((b[1] - a[1]) * h)
}

/// The voxel (i, j, k) of a slice fraction on the slice `index` of `axis`, or `None` outside
/// the slice.
#[must_use]
pub fn voxel_at(axis: Axis, dims: [usize; 3], index: usize, f: [f64; 2]) -> Option<[usize; 3]> {
    if !(0.0..1.0).contains(&f[0]) || !(0.0..1.0).contains(&f[1]) {
        return None;
    }
    let (a, b, flip) = axis.plane_axes();
    let fb = if flip { 1.0 - f[1] } else { f[1] };
    let mut v = [0usize; 3];
    v[axis.normal()] = index.min(dims[axis.normal()] - 1);
    v[a] = ((f[0] * dims[a] as f64) as usize).min(dims[a] - 1);
    v[b] = ((fb * dims[b] as f64) as usize).min(dims[b] - 1);
    Some(v)
}

/// The slice fraction of a voxel's centre in a view of `axis` (the inverse of [`voxel_at`]).
#[must_use]
pub fn fraction_of(axis: Axis, dims: [usize; 3], voxel: [usize; 3]) -> [f64; 2] {
    let (a, b, flip) = axis.plane_axes();
    let fa = (voxel[a] as f64 + 0.5) / dims[a] as f64;
    let fb = (voxel[b] as f64 + 0.5) / dims[b] as f64;
    [fa, if flip { 1.0 - fb } else { fb }]
}

/// Window and level in data units: values from `level − window/2` (black) to
/// `level + window/2` (white).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowLevel {
    pub window: f64,
    pub level: f64,
}

/// The usual CT windows (Hounsfield units): name, window, level.
pub const CT_WINDOWS: [(&str, f64, f64); 4] = [
    ("Bone", 1800.0, 400.0),
    ("Soft tissue", 400.0, 40.0),
    ("Lung", 1500.0, -600.0),
    ("Brain", 80.0, 40.0),
];

impl WindowLevel {
    /// The whole value range.
    #[must_use]
    pub fn full(range: [f64; 2]) -> Self {
        let w = (range[1] - range[0]).max(f64::MIN_POSITIVE);
        Self {
            window: w,
            level: 0.5 * (range[0] + range[1]),
        }
    }

    /// From the 1st to the 99th percentile of the histogram (the whole range when flat).
    #[must_use]
    pub fn auto(h: &Histogram) -> Self {
        let (lo, hi) = (h.quantile(0.01), h.quantile(0.99));
        if hi > lo {
            Self {
                window: hi - lo,
                level: 0.5 * (lo + hi),
            }
        } else {
            Self::full([h.min(), h.max()])
        }
    }

    /// The lowest and highest values of the window.
    #[must_use]
    pub fn bounds(&self) -> [f64; 2] {
        [
            self.level - 0.5 * self.window,
            self.level + 0.5 * self.window,
        ]
    }

    /// Grey level 0…1 of a value.
    #[must_use]
    pub fn grey(&self, v: f64) -> f64 {
        let [lo, _] = self.bounds();
        ((v - lo) / self.window).clamp(0.0, 1.0)
    }

    /// Change by a mouse drag of (`dx`, `dy`) pixels: right widens the window (×e per 200 px),
    /// up raises the level (by the window per 500 px). The window stays positive and finite.
    pub fn drag(&mut self, dx: f64, dy: f64) {
        let w = self.window * (dx / 200.0).exp();
        if w.is_finite() && w > 1e-12 {
            self.window = w;
        }
        let l = self.level - dy * self.window / 500.0;
        if l.is_finite() {
            self.level = l;
        }
    }
}

/// Whether a volume looks like CT in Hounsfield units (air near −1000, bone above +300), so
/// the CT window presets apply.
#[must_use]
pub fn looks_like_ct(volume: &Volume) -> bool {
    let [lo, hi] = volume.range();
    (-3100.0..=-900.0).contains(&lo) && hi >= 300.0
}

/// What the hover readout shows for one voxel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Readout {
    pub voxel: [usize; 3],
    /// Position of the voxel centre in the scan's world coordinates (mm for scans).
    pub world: [f64; 3],
    /// Position of the voxel centre in patient coordinates, LPS mm, when the file places the
    /// grid in the patient.
    pub patient: Option<[f64; 3]>,
    /// The value in data units.
    pub value: f64,
}

/// The readout of a voxel (clamped into the volume).
#[must_use]
pub fn readout(volume: &Volume, voxel: [usize; 3]) -> Readout {
    let d = volume.dims();
    let v = [
        voxel[0].min(d[0] - 1),
        voxel[1].min(d[1] - 1),
        voxel[2].min(d[2] - 1),
    ];
    let h = DVec4::new(v[0] as f64, v[1] as f64, v[2] as f64, 1.0);
    let w = volume.world_from_voxel() * h;
    Readout {
        voxel: v,
        world: [w.x, w.y, w.z],
        patient: volume.patient_from_voxel().map(|m| {
            let p = m * h;
            [p.x, p.y, p.z]
        }),
        value: volume.value(v[0], v[1], v[2]),
    }
}

/// The patient directions at the edges of a slice view, as the view shows the slice (voxel
/// axes across and down, `Axis::plane_axes`): the letter of the patient axis nearest to each
/// screen direction (L/R, P/A, S/I).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EdgeLabels {
    pub left: &'static str,
    pub right: &'static str,
    pub top: &'static str,
    pub bottom: &'static str,
    /// The plane is more than [`OBLIQUE_DEGREES`] off the nearest patient plane: the view shows
    /// the nearest voxel plane, not a true axial/coronal/sagittal one.
    pub oblique: bool,
}

/// How far (degrees) a voxel axis may be from a patient axis before a view counts as oblique.
pub const OBLIQUE_DEGREES: f64 = 1.0;

/// The letter of the patient axis nearest to an LPS direction (L/R, P/A, S/I), and the cosine of
/// the angle between them.
#[must_use]
pub fn patient_letter(d: DVec3) -> (&'static str, f64) {
    let d = d.normalize();
    let (i, positive) = nearest_axis(d);
    let letter = match (i, positive) {
        (0, true) => "L",
        (0, false) => "R",
        (1, true) => "P",
        (1, false) => "A",
        (2, true) => "S",
        _ => "I",
    };
    (letter, d[i].abs())
}

/// How slice views put the patient on the screen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Convention {
    /// Radiological: the patient's left on the screen's right (as if facing the patient, or
    /// looking up from the feet); sagittal with anterior on the left.
    #[default]
    Radiological,
    /// Neurological: the patient's left on the screen's left (looking down from above).
    Neurological,
}

/// Mirroring of a slice view beyond the voxel order (`Axis::plane_axes`): the view shows the
/// fraction `1 − f` across (and/or down) where a flag is set. Applied to slice fractions both
/// ways (it is its own inverse), so pixels, voxels and the image agree.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ViewFlip {
    pub across: bool,
    pub down: bool,
}

impl ViewFlip {
    /// A voxel-order slice fraction as the view shows it, or back.
    #[must_use]
    pub fn apply(self, f: [f64; 2]) -> [f64; 2] {
        [
            if self.across { 1.0 - f[0] } else { f[0] },
            if self.down { 1.0 - f[1] } else { f[1] },
        ]
    }
}

/// The patient axis index and sign nearest to an LPS direction.
fn nearest_axis(d: DVec3) -> (usize, bool) {
    let a = d.abs();
    let i = if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    };
    (i, d[i] > 0.0)
}

/// The mirroring that puts a view of a patient-placed volume in `convention`: screen right the
/// patient's left (radiological) or right (neurological) in axial and coronal views, anterior on
/// the left in sagittal ones, and posterior (axial) or inferior (coronal, sagittal) down. A view
/// whose voxel axes are not the anatomical ones the name promises (e.g. a sagittal acquisition in
/// the "axial" view) is left in voxel order, labelled as it is. No patient frame: voxel order.
#[must_use]
pub fn view_flip(volume: &Volume, axis: Axis, convention: Convention) -> ViewFlip {
    let Some(m) = volume.patient_from_voxel() else {
        return ViewFlip::default();
    };
    let (a, b, flip_down) = axis.plane_axes();
    let col = |i: usize| m.col(i).truncate();
    let across = col(a);
    let down = if flip_down { -col(b) } else { col(b) };
    // Wanted screen-right and screen-down directions: (LPS axis, positive?).
    let left_on_right = convention == Convention::Radiological;
    let (want_right, want_down) = match axis {
        Axis::Axial => ((0, left_on_right), (1, true)),
        Axis::Coronal => ((0, left_on_right), (2, false)),
        Axis::Sagittal => ((1, true), (2, false)),
    };
    let flip = |d: DVec3, (i, positive): (usize, bool)| {
        let (j, s) = nearest_axis(d);
        j == i && s != positive
    };
    ViewFlip {
        across: flip(across, want_right),
        down: flip(down, want_down),
    }
}

/// The edge labels of a slice view of `axis` shown with `flip`; `None` when the volume is in
/// no patient frame.
#[must_use]
pub fn edge_labels(volume: &Volume, axis: Axis, flip: ViewFlip) -> Option<EdgeLabels> {
    let m = volume.patient_from_voxel()?;
    let (a, b, flip_down) = axis.plane_axes();
    let col = |i: usize| m.col(i).truncate();
    let across = if flip.across { -col(a) } else { col(a) };
    let down = if flip_down != flip.down {
        -col(b)
    } else {
        col(b)
    };
    let (right, ca) = patient_letter(across);
    let (left, _) = patient_letter(-across);
    let (bottom, cb) = patient_letter(down);
    let (top, _) = patient_letter(-down);
    let limit = OBLIQUE_DEGREES.to_radians().cos();
    Some(EdgeLabels {
        left,
        right,
        top,
        bottom,
        oblique: ca < limit || cb < limit,
    })
}

/// The outline of the plane through a voxel's centre perpendicular to `axis`, in render space
/// (the box centred on the origin), for drawing the crosshair planes in the 3D view.
#[must_use]
pub fn plane_outline(
    axis: Axis,
    dims: [usize; 3],
    spacing: DVec3,
    voxel: [usize; 3],
) -> Vec<DVec3> {
    let n = axis.normal();
    let half = DVec3::new(dims[0] as f64, dims[1] as f64, dims[2] as f64) * spacing * 0.5;
    let mut normal = DVec3::ZERO;
    normal[n] = 1.0;
    let d = (voxel[n] as f64 + 0.5) * spacing[n] - half[n];
    crate::slicing::plane_box_polygon(half, normal, d)
}

/// A distance measured in a slice view: slice fractions of its ends, and its slice index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ruler {
    pub from: [f64; 2],
    pub to: [f64; 2],
    /// The slice it was drawn on.
    pub slice: usize,
}

/// One end of the crop box: the volume axis and whether it is the upper end.
pub type CropBound = (usize, bool);

/// The crop box in a slice view of `axis`, as slice fractions before the view flip: across and
/// down, each end's fraction and the bound it is.
#[must_use]
pub fn crop_edges(axis: Axis, crop: &Crop) -> [[(f64, CropBound); 2]; 2] {
    let (a, b, flip) = axis.plane_axes();
    let across = [(crop.lo[a], (a, false)), (crop.hi[a], (a, true))];
    let down = if flip {
        [
            (1.0 - crop.hi[b], (b, true)),
            (1.0 - crop.lo[b], (b, false)),
        ]
    } else {
        [(crop.lo[b], (b, false)), (crop.hi[b], (b, true))]
    };
    [across, down]
}

/// Move one crop bound to where slice fraction `f` (before the view flip) lies on it, keeping
/// at least one voxel between the ends and the box inside 0…1.
pub fn set_crop_bound(
    crop: &mut Crop,
    axis: Axis,
    bound: CropBound,
    f: [f64; 2],
    dims: [usize; 3],
) {
    let (a, _, flip) = axis.plane_axes();
    let (i, upper) = bound;
    let v = if i == a {
        f[0]
    } else if flip {
        1.0 - f[1]
    } else {
        f[1]
    };
    let gap = 1.0 / dims[i].max(1) as f64;
    if upper {
        crop.hi[i] = v.clamp((crop.lo[i] + gap).min(1.0), 1.0);
    } else {
        crop.lo[i] = v.clamp(0.0, (crop.hi[i] - gap).max(0.0));
    }
}

/// The crop box's twelve edges in render space (the box's own when nothing is cropped).
#[must_use]
pub fn crop_box_edges(dims: [usize; 3], spacing: DVec3, crop: &Crop) -> Vec<[DVec3; 2]> {
    let (lo, hi) = crate::render::BoxGeometry::new(dims, spacing).crop_bounds(crop);
    let corner = |i: usize| {
        DVec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    };
    let mut out = Vec::with_capacity(12);
    for i in 0..8usize {
        for bit in [1, 2, 4] {
            if i & bit == 0 {
                out.push([corner(i), corner(i | bit)]);
            }
        }
    }
    out
}

/// A clip plane at a slice: perpendicular to `axis` through the centre of `voxel`'s slice,
/// keeping the side away from `eye` (render space; the 3D view's camera), so the cut opens the
/// volume towards the viewer.
#[must_use]
pub fn clip_at_slice(
    axis: Axis,
    dims: [usize; 3],
    spacing: DVec3,
    voxel: [usize; 3],
    eye: DVec3,
) -> ClipPlane {
    let n = axis.normal();
    let half = crate::render::BoxGeometry::new(dims, spacing).half;
    let c = (voxel[n] as f64 + 0.5) * spacing[n] - half[n];
    // The normal points to the removed side: towards the eye.
    let sign = if eye[n] >= c { 1.0 } else { -1.0 };
    let mut normal = [0.0; 3];
    normal[n] = sign;
    ClipPlane {
        normal,
        d: sign * c,
    }
}

/// The faces the clip planes cut out of the crop box, in render space, for outlining them in
/// the 3D view (one polygon a plane; empty for a plane that cuts nothing that is kept).
#[must_use]
pub fn clip_face_outlines(
    dims: [usize; 3],
    spacing: DVec3,
    crop: &Crop,
    clip: &Clip,
) -> Vec<Vec<DVec3>> {
    let geo = crate::render::BoxGeometry::new(dims, spacing);
    let (lo, hi) = geo.crop_bounds(crop);
    let planes: Vec<(DVec3, f64)> = clip.planes.iter().map(ClipPlane::unit).collect();
    crate::slicing::clip_faces(geo.half, lo, hi, &planes)
}

/// Where a clip plane crosses the slice of `axis` through `voxel`: the ends of the line inside
/// the slice, as slice fractions before the view flip (across, down, as [`crop_edges`]); `None`
/// when it misses the slice.
#[must_use]
pub fn clip_line_in_slice(
    axis: Axis,
    dims: [usize; 3],
    spacing: DVec3,
    voxel: [usize; 3],
    plane: &ClipPlane,
) -> Option<[[f64; 2]; 2]> {
    let (n, d) = plane.unit();
    let outline = plane_outline(axis, dims, spacing, voxel);
    let half = crate::render::BoxGeometry::new(dims, spacing).half;
    let (a, b, flip) = axis.plane_axes();
    let to_fraction = |p: DVec3| {
        let fb = (p[b] + half[b]) / (2.0 * half[b]);
        [
            (p[a] + half[a]) / (2.0 * half[a]),
            if flip { 1.0 - fb } else { fb },
        ]
    };
    let mut ends = Vec::with_capacity(2);
    for i in 0..outline.len() {
        let (p, q) = (outline[i], outline[(i + 1) % outline.len()]);
        let (sp, sq) = (n.dot(p) - d, n.dot(q) - d);
        if (sp < 0.0) != (sq < 0.0) {
            ends.push(to_fraction(p + (q - p) * (sp / (sp - sq))));
        }
    }
    match ends[..] {
        [e0, e1] => Some([e0, e1]),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DIMS: [usize; 3] = [64, 48, 20];

    fn spacing() -> DVec3 {
        DVec3::new(0.5, 0.5, 2.0)
    }

    #[test]
    fn view_map_round_trips_and_keeps_the_aspect() {
        let f = Framing {
            zoom: 1.7,
            pan_mm: [3.0, -2.0],
        };
        for axis in Axis::ALL {
            let m = f.view_map(axis, DIMS, spacing(), [300.0, 200.0]);
            let p = [123.4, 56.7];
            let back = m.to_pixel(m.to_fraction(p));
            assert!((back[0] - p[0]).abs() < 1e-9 && (back[1] - p[1]).abs() < 1e-9);
            // One pixel spans the same number of mm across and down.
            let [w, h] = slice_size_mm(axis, DIMS, spacing());
            assert!((m.scale[0] * w - m.scale[1] * h).abs() < 1e-12);
        }
    }

    #[test]
    fn unzoomed_slice_is_centred_and_fits() {
        let m = Framing::default().view_map(Axis::Axial, DIMS, spacing(), [400.0, 400.0]);
        // 32 × 24 mm in a 400² view: fitted across, centred down.
        let c = m.to_fraction([200.0, 200.0]);
        assert!((c[0] - 0.5).abs() < 1e-12 && (c[1] - 0.5).abs() < 1e-12);
        assert!(m.to_fraction([0.0, 200.0])[0].abs() < 1e-12);
        assert!((m.to_fraction([400.0, 200.0])[0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn zoom_about_keeps_the_anchor() {
        let mut f = Framing::default();
        let anchor = [90.0, 40.0];
        let before = f
            .view_map(Axis::Coronal, DIMS, spacing(), [320.0, 240.0])
            .to_fraction(anchor);
        f.zoom_about(2.5, anchor, Axis::Coronal, DIMS, spacing(), [320.0, 240.0]);
        let after = f
            .view_map(Axis::Coronal, DIMS, spacing(), [320.0, 240.0])
            .to_fraction(anchor);
        assert!((before[0] - after[0]).abs() < 1e-12 && (before[1] - after[1]).abs() < 1e-12);
        assert!((f.zoom - 2.5).abs() < 1e-12);
    }

    #[test]
    fn voxel_and_fraction_are_inverse() {
        for axis in Axis::ALL {
            for v in [[0, 0, 0], [63, 47, 19], [10, 20, 5]] {
                let f = fraction_of(axis, DIMS, v);
                let got = voxel_at(axis, DIMS, v[axis.normal()], f).expect("inside");
                assert_eq!(got, v, "{axis:?}");
            }
            assert_eq!(voxel_at(axis, DIMS, 0, [1.0, 0.5]), None);
            assert_eq!(voxel_at(axis, DIMS, 0, [0.5, -0.01]), None);
        }
        // Coronal and sagittal show z upwards: the top row is the last slice.
        assert_eq!(
            voxel_at(Axis::Coronal, DIMS, 3, [0.0, 0.0]),
            Some([0, 3, 19])
        );
    }

    #[test]
    fn window_level_maps_and_drags_safely() {
        let mut wl = WindowLevel {
            window: 400.0,
            level: 40.0,
        };
        assert_eq!(wl.grey(-160.0), 0.0);
        assert_eq!(wl.grey(240.0), 1.0);
        assert!((wl.grey(40.0) - 0.5).abs() < 1e-12);
        wl.drag(200.0, 0.0);
        assert!((wl.window - 400.0 * std::f64::consts::E).abs() < 1e-9);
        wl.drag(-1e6, 1e9);
        assert!(wl.window > 0.0 && wl.window.is_finite() && wl.level.is_finite());
    }

    #[test]
    fn lengths_follow_the_spacing_of_the_plane() {
        // Sagittal shows y (0.5 mm) across and z (2 mm) down.
        let a = fraction_of(Axis::Sagittal, DIMS, [0, 10, 5]);
        let b = fraction_of(Axis::Sagittal, DIMS, [0, 14, 8]);
        let l = length_mm(Axis::Sagittal, DIMS, spacing(), a, b);
        assert!((l - (2.0f64).hypot(6.0)).abs() < 1e-9, "{l}");
    }

    #[test]
    fn plane_outline_lies_in_the_plane() {
        let poly = plane_outline(Axis::Sagittal, DIMS, spacing(), [10, 0, 0]);
        assert_eq!(poly.len(), 4);
        let x = 10.5 * 0.5 - 16.0;
        assert!(poly.iter().all(|p| (p.x - x).abs() < 1e-9));
    }

    #[test]
    fn a_clip_at_a_slice_keeps_the_far_side_and_crosses_the_other_views() {
        let spacing = spacing();
        let geo = crate::render::BoxGeometry::new(DIMS, spacing);
        let voxel = [10, 30, 5];
        for eye in [DVec3::new(0.0, 0.0, 100.0), DVec3::new(0.0, 0.0, -100.0)] {
            let p = clip_at_slice(Axis::Axial, DIMS, spacing, voxel, eye);
            let (n, d) = p.unit();
            // The slice's own voxel centre lies on the plane; the eye's side is cut away.
            let z = (voxel[2] as f64 + 0.5) * spacing.z - geo.half.z;
            assert!((n.dot(DVec3::new(1.0, -2.0, z)) - d).abs() < 1e-12);
            assert!(n.dot(eye) > d);
            assert!(n.dot(-eye) < d);
            // A coronal view through the same voxel shows it as a horizontal line at the slice.
            let line = clip_line_in_slice(Axis::Coronal, DIMS, spacing, voxel, &p).expect("line");
            let down = 1.0 - (voxel[2] as f64 + 0.5) / DIMS[2] as f64;
            for e in line {
                assert!((e[1] - down).abs() < 1e-12, "{line:?}");
            }
            assert!(
                (line[0][0] - line[1][0]).abs() > 0.99,
                "across the whole view"
            );
            // The axial view itself lies in the plane: no line.
            assert_eq!(
                clip_line_in_slice(Axis::Axial, DIMS, spacing, [10, 30, 9], &p),
                None,
                "a parallel slice is not crossed"
            );
        }
        // Its face in 3D is the box's cross-section there, and vanishes when cropped away.
        let p = clip_at_slice(Axis::Sagittal, DIMS, spacing, [16, 0, 0], DVec3::X * 100.0);
        let clip = Clip {
            planes: vec![p],
            cap: true,
        };
        let faces = clip_face_outlines(DIMS, spacing, &Crop::FULL, &clip);
        assert_eq!(faces[0].len(), 4);
        let crop = Crop {
            lo: [0.5, 0.0, 0.0],
            hi: [1.0, 1.0, 1.0],
        };
        assert!(clip_face_outlines(DIMS, spacing, &crop, &clip)[0].is_empty());
    }
}
