//! DICOM: a folder of files (searched recursively), a DICOMDIR, or one file (single- or
//! multi-frame), read through dicom-rs (`dicom-object`, `dicom-pixeldata`).
//!
//! A folder can hold several series. [`scan`] reads every file's header (never its pixels) and
//! groups the images by Series Instance UID, Frame of Reference and orientation; [`load`] builds
//! one group into a [`Volume`]:
//!
//! - slices are sorted by Image Position (Patient) projected on the slice normal (the cross
//!   product of the two Image Orientation (Patient) directions), never by file name or Instance
//!   Number; the slice spacing comes from the positions, not from Slice Thickness; positions that
//!   are not evenly spaced (a missing slice, a duplicate) are refused with where it happens;
//! - a stack whose slices are offset within their own plane in proportion to their position (a
//!   gantry tilt) is resampled onto the first slice's grid (bilinear, with a note); any other
//!   in-plane offset pattern is refused with its angle;
//! - stored values are masked to Bits Stored, sign-extended for Pixel Representation 1, mapped by
//!   each slice's own Rescale Slope/Intercept (RT dose: Dose Grid Scaling) to data units (CT:
//!   Hounsfield units), kept as i16 (or u8/u16) when every value is an integer in range, else f32;
//!   MONOCHROME1 is inverted (`min + max − v`) so that bright is high everywhere;
//! - enhanced multi-frame objects take position, orientation, spacing and rescale from their
//!   per-frame and shared functional groups; RT dose grids from Grid Frame Offset Vector;
//! - transfer syntaxes: implicit/explicit VR little endian, explicit big endian, deflate, RLE,
//!   JPEG baseline, extended and lossless; any other is refused with its name and UID;
//! - the world frame is DICOM's patient frame, LPS, in millimetres (`Volume::world_from_voxel`);
//! - the first slice's Window Center/Width become the volume's display window.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use dicom_core::Tag;
use dicom_dictionary_std::tags;
use dicom_object::{DefaultDicomObject, InMemDicomObject, OpenFileOptions};
use dicom_pixeldata::PixelDecoder;
use glam::{DMat3, DVec3};
use rayon::prelude::*;

use super::common::{ErrorKind, LoadError, LoadOptions, LoadProgress, MAX_DIM, advance};
use crate::volume::{PatientFrame, Placement, SpacingUnit, ValueMap, Volume, VoxelData};

/// Directory records' SOP class: a DICOMDIR is an index, not an image.
const MEDIA_STORAGE_DIRECTORY: &str = "1.2.840.10008.1.3.10";

/// Relative tolerance on slice spacing: positions further than this fraction of the spacing
/// from an even grid are refused.
const SPACING_TOLERANCE: f64 = 0.01;

/// The transfer syntaxes whose pixel data this build decodes (UID, name).
pub const DECODED_SYNTAXES: [(&str, &str); 10] = [
    ("1.2.840.10008.1.2", "Implicit VR Little Endian"),
    ("1.2.840.10008.1.2.1", "Explicit VR Little Endian"),
    ("1.2.840.10008.1.2.2", "Explicit VR Big Endian"),
    (
        "1.2.840.10008.1.2.1.99",
        "Deflated Explicit VR Little Endian",
    ),
    (
        "1.2.840.10008.1.2.1.98",
        "Encapsulated Uncompressed Explicit VR Little Endian",
    ),
    ("1.2.840.10008.1.2.5", "RLE Lossless"),
    ("1.2.840.10008.1.2.4.50", "JPEG Baseline (Process 1)"),
    ("1.2.840.10008.1.2.4.51", "JPEG Extended (Process 2 & 4)"),
    (
        "1.2.840.10008.1.2.4.57",
        "JPEG Lossless, Non-Hierarchical (Process 14)",
    ),
    (
        "1.2.840.10008.1.2.4.70",
        "JPEG Lossless, First-Order Prediction",
    ),
];

/// The header of one image object (one file), everything a series needs but its pixels.
#[derive(Debug, Clone)]
struct Header {
    path: PathBuf,
    series_uid: String,
    frame_of_reference: Option<String>,
    description: String,
    modality: String,
    series_number: Option<i64>,
    rows: u32,
    cols: u32,
    bits_allocated: u16,
    bits_stored: u16,
    high_bit: u16,
    signed: bool,
    samples: u16,
    photometric: String,
    transfer_syntax: String,
    pixel_spacing: Option<[f64; 2]>,
    /// Spacing Between Slices or Slice Thickness: used only when positions are missing.
    slice_hint: Option<f64>,
    window: Option<(f64, f64)>,
    gantry_tilt: f64,
    /// One entry per frame.
    frames: Vec<FrameInfo>,
}

/// What one frame of an object says about itself.
#[derive(Debug, Clone, Copy)]
struct FrameInfo {
    position: Option<DVec3>,
    orientation: Option<[f64; 6]>,
    slope: f64,
    intercept: f64,
}

/// One series (a Series Instance UID split further by frame of reference and orientation).
#[derive(Debug, Clone)]
pub struct Series {
    /// Series Instance UID.
    pub uid: String,
    /// "" when the UID alone names it; else which of its orientations/frames of reference.
    pub part: String,
    pub description: String,
    pub modality: String,
    pub number: Option<i64>,
    /// Files (objects) in the series.
    pub files: usize,
    /// Slices (frames) in the series.
    pub slices: usize,
    /// Columns × rows of the first image.
    pub size: [u32; 2],
    /// In-plane pixel spacing (x, y) in mm when stated.
    pub pixel_spacing: Option<[f64; 2]>,
    /// Slice spacing from the positions when it can be computed.
    pub slice_spacing: Option<f64>,
    headers: Vec<Header>,
}

impl Series {
    /// `uid` or `uid (part)`.
    #[must_use]
    pub fn label(&self) -> String {
        if self.part.is_empty() {
            self.uid.clone()
        } else {
            format!("{} ({})", self.uid, self.part)
        }
    }

    /// Dimensions as the volume would have them.
    #[must_use]
    pub fn dims(&self) -> [usize; 3] {
        [self.size[0] as usize, self.size[1] as usize, self.slices]
    }
}

/// What a folder, DICOMDIR or file holds.
#[derive(Debug, Clone, Default)]
pub struct Scan {
    /// Image series, ordered by series number, then UID.
    pub series: Vec<Series>,
    /// Files that are not DICOM (no `DICM` marker), ignored.
    pub not_dicom: usize,
    /// DICOM objects without an image (reports, plans, DICOMDIRs, …), ignored.
    pub without_image: usize,
    /// DICOM files that could not be read, with the reason.
    pub unreadable: Vec<(PathBuf, String)>,
}

impl Scan {
    /// One line per ignored category, for messages.
    #[must_use]
    pub fn ignored_summary(&self) -> String {
        let mut parts = Vec::new();
        if self.not_dicom > 0 {
            parts.push(format!("{} non-DICOM files ignored", self.not_dicom));
        }
        if self.without_image > 0 {
            parts.push(format!(
                "{} DICOM objects without an image ignored",
                self.without_image
            ));
        }
        if let Some((p, e)) = self.unreadable.first() {
            parts.push(format!(
                "{} unreadable DICOM files (first: {}: {e})",
                self.unreadable.len(),
                p.display()
            ));
        }
        parts.join("; ")
    }

    /// Pick a series: `N` (1-based, as `info` lists them) or a Series Instance UID; with no
    /// choice, the only series.
    pub fn pick(&self, path: &Path, choice: Option<&str>) -> Result<&Series, LoadError> {
        let list = || {
            self.series
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    format!(
                        "{}: {} {} '{}' ({} slices)",
                        i + 1,
                        s.label(),
                        s.modality,
                        s.description,
                        s.slices
                    )
                })
                .collect::<Vec<_>>()
                .join("; ")
        };
        if self.series.is_empty() {
            let mut m = "no DICOM image series found".to_string();
            let ignored = self.ignored_summary();
            if !ignored.is_empty() {
                m += &format!(" ({ignored})");
            }
            return Err(LoadError::new(path, ErrorKind::Unsupported(m)));
        }
        match choice {
            None if self.series.len() == 1 => Ok(&self.series[0]),
            None => Err(LoadError::new(
                path,
                ErrorKind::Unsupported(format!(
                    "{} series here; choose one with --series N or --series UID: {}",
                    self.series.len(),
                    list()
                )),
            )),
            Some(c) => {
                if let Ok(n) = c.parse::<usize>() {
                    if n >= 1 && n <= self.series.len() {
                        return Ok(&self.series[n - 1]);
                    }
                    return Err(LoadError::new(
                        path,
                        ErrorKind::Unsupported(format!(
                            "--series {n}: there are {} series (1…{}): {}",
                            self.series.len(),
                            self.series.len(),
                            list()
                        )),
                    ));
                }
                let matches: Vec<&Series> = self.series.iter().filter(|s| s.uid == c).collect();
                match matches.len() {
                    1 => Ok(matches[0]),
                    0 => Err(LoadError::new(
                        path,
                        ErrorKind::Unsupported(format!(
                            "--series {c}: no series has this UID: {}",
                            list()
                        )),
                    )),
                    _ => Err(LoadError::new(
                        path,
                        ErrorKind::Unsupported(format!(
                            "--series {c}: this UID holds {} parts (orientations or frames of \
                             reference); choose by number: {}",
                            matches.len(),
                            list()
                        )),
                    )),
                }
            }
        }
    }
}

/// Whether the path is something this module reads: a folder, a DICOMDIR, or a file with the
/// `DICM` marker (or a `.dcm` extension).
#[must_use]
pub fn applies(path: &Path) -> bool {
    if path.is_dir() || is_dicomdir_name(path) {
        return true;
    }
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    ext.as_deref() == Some("dcm") || has_dicm_marker(path)
}

fn is_dicomdir_name(path: &Path) -> bool {
    path.file_name()
        .is_some_and(|n| n.to_string_lossy().eq_ignore_ascii_case("DICOMDIR"))
}

/// The 128-byte preamble followed by `DICM`.
fn has_dicm_marker(path: &Path) -> bool {
    let mut head = [0u8; 132];
    File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && &head[128..] == b"DICM"
}

/// Find the image series under a folder, in a DICOMDIR, or in one file.
pub fn scan(path: &Path) -> Result<Scan, LoadError> {
    let files = if path.is_dir() {
        let mut files = Vec::new();
        walk(path, &mut files).map_err(|e| LoadError::io(path, e))?;
        files
    } else if is_dicomdir_name(path) {
        dicomdir_files(path)?
    } else {
        if !has_dicm_marker(path) {
            return Err(LoadError::new(
                path,
                ErrorKind::UnknownFormat(
                    "not a DICOM file: no 'DICM' marker after the 128-byte preamble".into(),
                ),
            ));
        }
        vec![path.to_path_buf()]
    };
    let mut scan = Scan::default();
    let read: Vec<(PathBuf, Option<HeaderRead>)> = files
        .into_par_iter()
        .map(|p| {
            let h = has_dicm_marker(&p).then(|| guarded("header", || read_header(&p)));
            (p, h)
        })
        .collect();
    let mut headers = Vec::new();
    for (p, r) in read {
        match r {
            None => scan.not_dicom += 1,
            Some(Err(e)) => scan.unreadable.push((p, e)),
            Some(Ok(None)) => scan.without_image += 1,
            Some(Ok(Some(h))) => headers.push(h),
        }
    }
    scan.series = group(headers);
    Ok(scan)
}

/// Every regular file under `dir`, sorted, hidden entries skipped.
fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)?.collect::<Result<_, _>>()?;
    entries.sort_by_key(std::fs::DirEntry::file_name);
    for e in entries {
        if e.file_name().to_string_lossy().starts_with('.') {
            continue;
        }
        let ty = e.file_type()?;
        let p = e.path();
        if ty.is_dir() {
            walk(&p, out)?;
        } else if ty.is_file() || (ty.is_symlink() && p.is_file()) {
            out.push(p);
        }
    }
    Ok(())
}

/// The files a DICOMDIR references (Referenced File ID, relative to its folder).
fn dicomdir_files(path: &Path) -> Result<Vec<PathBuf>, LoadError> {
    let obj = dicom_object::open_file(path)
        .map_err(|e| LoadError::new(path, ErrorKind::Decompress(format!("DICOMDIR: {e}"))))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let records = obj
        .get(tags::DIRECTORY_RECORD_SEQUENCE)
        .and_then(|e| e.items())
        .ok_or_else(|| {
            LoadError::new(
                path,
                ErrorKind::Header {
                    line: None,
                    field: "DirectoryRecordSequence".into(),
                    message: "missing: not a DICOMDIR".into(),
                },
            )
        })?;
    let mut files = Vec::new();
    for r in records {
        if let Some(id) = r
            .get(tags::REFERENCED_FILE_ID)
            .and_then(|e| e.to_multi_str().ok())
        {
            let mut p = base.to_path_buf();
            for part in id.iter() {
                let part = part.trim();
                // A path component, never a way out of the DICOMDIR's folder.
                if part.is_empty() || part == "." || part == ".." || part.contains(['/', '\\']) {
                    continue;
                }
                p.push(part);
            }
            if p != base && p.is_file() {
                files.push(p);
            }
        }
    }
    files.sort();
    files.dedup();
    Ok(files)
}

fn text(obj: &InMemDicomObject, tag: Tag) -> Option<String> {
    let s = obj.get(tag)?.to_str().ok()?.trim().to_string();
    (!s.is_empty()).then_some(s)
}

fn floats(obj: &InMemDicomObject, tag: Tag) -> Option<Vec<f64>> {
    obj.get(tag)?
        .to_multi_float64()
        .ok()
        .filter(|v| v.iter().all(|x| x.is_finite()))
}

fn float(obj: &InMemDicomObject, tag: Tag) -> Option<f64> {
    floats(obj, tag)?.first().copied()
}

fn int(obj: &InMemDicomObject, tag: Tag) -> Option<i64> {
    obj.get(tag)?.to_int::<i64>().ok()
}

/// The first item of a sequence.
fn item(obj: &InMemDicomObject, seq: Tag) -> Option<&InMemDicomObject> {
    obj.get(seq)?.items()?.first()
}

/// An attribute of a functional group macro: the frame's own group first, then the shared one.
fn functional<T>(
    frame: Option<&InMemDicomObject>,
    shared: Option<&InMemDicomObject>,
    seq: Tag,
    get: impl Fn(&InMemDicomObject) -> Option<T>,
) -> Option<T> {
    frame
        .and_then(|f| item(f, seq))
        .and_then(&get)
        .or_else(|| shared.and_then(|s| item(s, seq)).and_then(&get))
}

fn orientation(v: Vec<f64>) -> Option<[f64; 6]> {
    <[f64; 6]>::try_from(v).ok()
}

fn position(v: Vec<f64>) -> Option<DVec3> {
    <[f64; 3]>::try_from(v).ok().map(DVec3::from_array)
}

/// A header, `None` for a DICOM object without an image, or why the file cannot be read.
type HeaderRead = Result<Option<Header>, String>;

/// Read one file's header. `Ok(None)`: a DICOM object without an image.
fn read_header(path: &Path) -> HeaderRead {
    let obj = OpenFileOptions::new()
        .read_until(tags::PIXEL_DATA)
        .open_file(path)
        .map_err(|e| chain(&e))?;
    if obj
        .meta()
        .media_storage_sop_class_uid
        .trim_end_matches('\0')
        == MEDIA_STORAGE_DIRECTORY
    {
        return Ok(None);
    }
    let (Some(rows), Some(cols)) = (int(&obj, tags::ROWS), int(&obj, tags::COLUMNS)) else {
        return Ok(None);
    };
    let u32_of = |v: i64, what: &str| {
        u32::try_from(v)
            .ok()
            .filter(|&v| v > 0 && v as usize <= MAX_DIM)
            .ok_or_else(|| format!("{what} is {v}"))
    };
    let rows = u32_of(rows, "Rows")?;
    let cols = u32_of(cols, "Columns")?;
    let n_frames = match int(&obj, tags::NUMBER_OF_FRAMES) {
        None => 1,
        Some(n) => u32_of(n, "Number of Frames")? as usize,
    };
    let bits_allocated = int(&obj, tags::BITS_ALLOCATED).unwrap_or(0);
    let bits_stored = int(&obj, tags::BITS_STORED).unwrap_or(bits_allocated);
    let high_bit = int(&obj, tags::HIGH_BIT).unwrap_or(bits_stored - 1);
    if ![8, 16, 32].contains(&bits_allocated)
        || bits_stored < 1
        || bits_stored > bits_allocated
        || high_bit < bits_stored - 1
        || high_bit >= bits_allocated
    {
        return Err(format!(
            "Bits Allocated {bits_allocated}, Bits Stored {bits_stored}, High Bit {high_bit}: \
             only 8, 16 or 32 allocated bits with the stored bits inside are read"
        ));
    }
    let shared = item(&obj, tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE);
    let per_frame = obj
        .get(tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE)
        .and_then(|e| e.items());
    let modality = text(&obj, tags::MODALITY).unwrap_or_default();
    let top_orientation = floats(&obj, tags::IMAGE_ORIENTATION_PATIENT).and_then(orientation);
    let top_position = floats(&obj, tags::IMAGE_POSITION_PATIENT).and_then(position);
    let mut top_slope = float(&obj, tags::RESCALE_SLOPE).unwrap_or(1.0);
    let top_intercept = float(&obj, tags::RESCALE_INTERCEPT).unwrap_or(0.0);
    if modality == "RTDOSE"
        && let Some(s) = float(&obj, tags::DOSE_GRID_SCALING)
    {
        top_slope *= s;
    }
    let grid_offsets = floats(&obj, tags::GRID_FRAME_OFFSET_VECTOR);
    let mut frames = Vec::with_capacity(n_frames);
    for k in 0..n_frames {
        let own = per_frame.and_then(|items| items.get(k));
        let orientation = functional(own, shared, tags::PLANE_ORIENTATION_SEQUENCE, |g| {
            floats(g, tags::IMAGE_ORIENTATION_PATIENT).and_then(orientation)
        })
        .or(top_orientation);
        let mut position = functional(own, shared, tags::PLANE_POSITION_SEQUENCE, |g| {
            floats(g, tags::IMAGE_POSITION_PATIENT).and_then(position)
        });
        if position.is_none() {
            position = match (&grid_offsets, top_position, orientation) {
                // RT dose: offsets along the normal from the object's position.
                (Some(g), Some(p), Some(o)) if g.len() == n_frames => {
                    let n = normal(&o);
                    // Relative offsets start at 0; absolute ones at the first slice's z.
                    let rel = if g[0] == 0.0 { g[k] } else { g[k] - g[0] };
                    Some(p + n * rel)
                }
                _ if n_frames == 1 => top_position,
                _ => None,
            };
        }
        let (slope, intercept) = functional(
            own,
            shared,
            tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE,
            |g| {
                Some((
                    float(g, tags::RESCALE_SLOPE)?,
                    float(g, tags::RESCALE_INTERCEPT).unwrap_or(0.0),
                ))
            },
        )
        .unwrap_or((top_slope, top_intercept));
        frames.push(FrameInfo {
            position,
            orientation,
            slope,
            intercept,
        });
    }
    let pixel_spacing = functional(None, shared, tags::PIXEL_MEASURES_SEQUENCE, |g| {
        floats(g, tags::PIXEL_SPACING)
    })
    .or_else(|| floats(&obj, tags::PIXEL_SPACING))
    .and_then(|v| <[f64; 2]>::try_from(v).ok())
    .filter(|v| v.iter().all(|&x| x > 0.0));
    let slice_hint = functional(None, shared, tags::PIXEL_MEASURES_SEQUENCE, |g| {
        float(g, tags::SPACING_BETWEEN_SLICES).or_else(|| float(g, tags::SLICE_THICKNESS))
    })
    .or_else(|| float(&obj, tags::SPACING_BETWEEN_SLICES))
    .or_else(|| float(&obj, tags::SLICE_THICKNESS))
    .filter(|&x| x > 0.0);
    let window = match (
        float(&obj, tags::WINDOW_CENTER),
        float(&obj, tags::WINDOW_WIDTH),
    ) {
        (Some(c), Some(w)) if w > 0.0 => Some((c, w)),
        _ => None,
    };
    Ok(Some(Header {
        path: path.to_path_buf(),
        series_uid: text(&obj, tags::SERIES_INSTANCE_UID).unwrap_or_default(),
        frame_of_reference: text(&obj, tags::FRAME_OF_REFERENCE_UID),
        description: text(&obj, tags::SERIES_DESCRIPTION).unwrap_or_default(),
        modality,
        series_number: int(&obj, tags::SERIES_NUMBER),
        rows,
        cols,
        bits_allocated: bits_allocated as u16,
        bits_stored: bits_stored as u16,
        high_bit: high_bit as u16,
        signed: int(&obj, tags::PIXEL_REPRESENTATION) == Some(1),
        samples: int(&obj, tags::SAMPLES_PER_PIXEL).unwrap_or(1) as u16,
        photometric: text(&obj, tags::PHOTOMETRIC_INTERPRETATION).unwrap_or_default(),
        transfer_syntax: obj
            .meta()
            .transfer_syntax()
            .trim_end_matches('\0')
            .to_string(),
        pixel_spacing,
        slice_hint,
        window,
        gantry_tilt: float(&obj, tags::GANTRY_DETECTOR_TILT).unwrap_or(0.0),
        frames,
    }))
}

/// The slice normal: row direction × column direction.
fn normal(o: &[f64; 6]) -> DVec3 {
    DVec3::new(o[0], o[1], o[2]).cross(DVec3::new(o[3], o[4], o[5]))
}

/// Group headers into series: by UID, then frame of reference and orientation (rounded).
fn group(headers: Vec<Header>) -> Vec<Series> {
    type Key = (String, Option<String>, Option<[i64; 6]>);
    let mut by_uid: BTreeMap<String, BTreeMap<Key, Vec<Header>>> = BTreeMap::new();
    for h in headers {
        let o = h.frames[0]
            .orientation
            .map(|o| o.map(|x| (x * 1e4).round() as i64));
        let key = (h.series_uid.clone(), h.frame_of_reference.clone(), o);
        by_uid
            .entry(h.series_uid.clone())
            .or_default()
            .entry(key)
            .or_default()
            .push(h);
    }
    let mut out = Vec::new();
    for (uid, parts) in by_uid {
        let n_parts = parts.len();
        for (i, (_, mut headers)) in parts.into_iter().enumerate() {
            headers.sort_by(|a, b| a.path.cmp(&b.path));
            let first = &headers[0];
            let slices = headers.iter().map(|h| h.frames.len()).sum();
            let slice_spacing = geometry(&headers).ok().and_then(|g| g.spacing);
            out.push(Series {
                uid: uid.clone(),
                part: if n_parts > 1 {
                    format!("part {} of {n_parts}", i + 1)
                } else {
                    String::new()
                },
                description: first.description.clone(),
                modality: first.modality.clone(),
                number: first.series_number,
                files: headers.len(),
                slices,
                size: [first.cols, first.rows],
                pixel_spacing: first.pixel_spacing.map(|[r, c]| [c, r]),
                slice_spacing,
                headers,
            });
        }
    }
    out.sort_by(|a, b| {
        (a.number.unwrap_or(i64::MAX), &a.uid, &a.part).cmp(&(
            b.number.unwrap_or(i64::MAX),
            &b.uid,
            &b.part,
        ))
    });
    out
}

/// One slice of the volume: which object and frame, and its rescale.
#[derive(Debug, Clone, Copy)]
struct SliceRef {
    header: usize,
    frame: usize,
    slope: f64,
    intercept: f64,
}

/// Where the slices go.
struct Geometry {
    /// Slices in volume order.
    order: Vec<SliceRef>,
    origin: DVec3,
    axes: DMat3,
    /// Slice spacing, when the positions give it.
    spacing: Option<f64>,
    /// Whether orientation and position place the grid in the patient.
    oriented: bool,
    /// A tilted (sheared) stack: each slice's offset within its own plane per slice, in mm
    /// (patient space); the slices are shifted back by `k × shear` (slice k) onto slice 0's grid.
    shear: Option<DVec3>,
}

/// Sort the slices along the normal and check the spacing. An error is a message for the user.
fn geometry(headers: &[Header]) -> Result<Geometry, String> {
    let mut slices = Vec::new();
    for (hi, h) in headers.iter().enumerate() {
        for (fi, f) in h.frames.iter().enumerate() {
            slices.push((
                SliceRef {
                    header: hi,
                    frame: fi,
                    slope: f.slope,
                    intercept: f.intercept,
                },
                f.position,
                f.orientation,
            ));
        }
    }
    let orient = slices[0].2;
    let Some(o) = orient else {
        // No orientation: only a single object's own frame order is known.
        if headers.len() > 1 {
            return Err(format!(
                "{} files without Image Orientation (Patient): their slice order is unknown",
                headers.len()
            ));
        }
        return Ok(Geometry {
            order: slices.into_iter().map(|s| s.0).collect(),
            origin: DVec3::ZERO,
            axes: DMat3::IDENTITY,
            spacing: None,
            oriented: false,
            shear: None,
        });
    };
    let row = DVec3::new(o[0], o[1], o[2]);
    let col = DVec3::new(o[3], o[4], o[5]);
    if (row.length() - 1.0).abs() > 1e-3
        || (col.length() - 1.0).abs() > 1e-3
        || row.dot(col).abs() > 1e-3
    {
        return Err(format!(
            "Image Orientation (Patient) {o:?} is not two orthogonal unit vectors"
        ));
    }
    let (row, col) = (row.normalize(), col.normalize());
    let n = row.cross(col).normalize();
    if slices.iter().any(|s| s.1.is_none()) {
        if slices.len() > 1 {
            return Err("slices without Image Position (Patient): their order is unknown".into());
        }
        return Ok(Geometry {
            order: vec![slices[0].0],
            origin: DVec3::ZERO,
            axes: DMat3::from_cols(row, col, n),
            spacing: None,
            oriented: false,
            shear: None,
        });
    }
    let mut placed: Vec<(f64, DVec3, SliceRef)> = slices
        .iter()
        .map(|s| {
            let p = s.1.unwrap_or_default();
            (p.dot(n), p, s.0)
        })
        .collect();
    placed.sort_by(|a, b| a.0.total_cmp(&b.0));
    let name = |s: &SliceRef| {
        let h = &headers[s.header];
        if h.frames.len() > 1 {
            format!("{} frame {}", h.path.display(), s.frame + 1)
        } else {
            h.path.display().to_string()
        }
    };
    let origin = placed[0].1;
    if placed.len() == 1 {
        return Ok(Geometry {
            order: vec![placed[0].2],
            origin,
            axes: DMat3::from_cols(row, col, n),
            spacing: None,
            oriented: true,
            shear: None,
        });
    }
    for w in placed.windows(2) {
        if (w[1].0 - w[0].0).abs() < 1e-4 {
            return Err(format!(
                "two slices at the same position {:.3} mm along the normal: {} and {} \
                 (more than one acquisition in one series?)",
                w[0].0,
                name(&w[0].2),
                name(&w[1].2)
            ));
        }
    }
    // The spacing: the smallest gap (a missing slice makes a gap twice as long, never shorter).
    let gaps: Vec<f64> = placed.windows(2).map(|w| w[1].0 - w[0].0).collect();
    let dz = gaps.iter().copied().fold(f64::INFINITY, f64::min);
    let mut missing = Vec::new();
    for (i, &g) in gaps.iter().enumerate() {
        let k = g / dz;
        if (k - k.round()).abs() > SPACING_TOLERANCE * k.round().max(1.0) {
            return Err(format!(
                "slice spacing is not uniform: {g:.4} mm between {} and {} against {dz:.4} mm \
                 elsewhere",
                name(&placed[i].2),
                name(&placed[i + 1].2)
            ));
        }
        if k.round() > 1.0 {
            missing.push(format!(
                "{} between {:.3} and {:.3} mm",
                k.round() as i64 - 1,
                placed[i].0,
                placed[i + 1].0
            ));
        }
    }
    if !missing.is_empty() {
        return Err(format!(
            "missing slices (spacing {dz:.4} mm): {}",
            missing.join(", ")
        ));
    }
    // Tilt or shear: the stack's direction against the normal. A gantry tilt offsets slice k
    // by k times one in-plane vector: resampled onto slice 0's grid; any other pattern refused.
    let last = placed[placed.len() - 1].1;
    let stack = last - origin;
    let along = stack.dot(n);
    let offset = |p: DVec3| {
        let d = p - origin;
        d - n * d.dot(n)
    };
    let sideways = offset(last).length();
    let k_last = ((placed[placed.len() - 1].0 - placed[0].0) / dz).round();
    let per_slice = offset(last) / k_last;
    // Every slice on the line from the first to the last (a straight stack: on the normal).
    for p in &placed {
        let k = ((p.0 - placed[0].0) / dz).round();
        let off = (offset(p.1) - per_slice * k).length();
        if off > 1e-3 * (1.0 + sideways) {
            let angle = sideways.atan2(along.abs()).to_degrees();
            return Err(format!(
                "the slices are offset in their own plane, not in proportion to their position \
                 (slice {} is {off:.3} mm off the line from the first slice to the last, which \
                 are {sideways:.3} mm apart sideways, {angle:.2}°): not resampled",
                name(&p.2)
            ));
        }
    }
    let shear = (sideways > 1e-3 * (1.0 + along.abs())).then_some(per_slice);
    Ok(Geometry {
        order: placed.into_iter().map(|p| p.2).collect(),
        origin,
        axes: DMat3::from_cols(row, col, n),
        spacing: Some(dz),
        oriented: true,
        shear,
    })
}

/// How one object's stored words become integers: Bits Stored masked at High Bit,
/// sign-extended for Pixel Representation 1.
#[derive(Clone, Copy)]
struct StoredBits {
    shift: u32,
    mask: u64,
    bits: u32,
    signed: bool,
}

impl StoredBits {
    fn of(h: &Header) -> Self {
        let bits = u32::from(h.bits_stored).min(32);
        Self {
            shift: u32::from(h.high_bit + 1 - h.bits_stored),
            mask: (1u64 << bits) - 1,
            bits,
            signed: h.signed,
        }
    }

    /// The stored value of a word. Sign extension shifts the sign bit to the top and back (no
    /// branch per sample).
    fn value(self, word: u64) -> i64 {
        let v = (word >> self.shift) & self.mask;
        if self.signed {
            let ext = 64 - self.bits;
            ((v << ext) as i64) >> ext
        } else {
            v as i64
        }
    }

    /// An integral rescale that keeps every stored value Bits Stored allows within an `i32`:
    /// (slope, intercept) as integers.
    fn integral(self, slope: f64, intercept: f64) -> Option<(i64, i64)> {
        let (smin, smax) = if self.signed {
            (-(1i64 << (self.bits - 1)), (1i64 << (self.bits - 1)) - 1)
        } else {
            (0, (1i64 << self.bits) - 1)
        };
        let ends = [
            smin as f64 * slope + intercept,
            smax as f64 * slope + intercept,
        ];
        (slope.fract() == 0.0
            && intercept.fract() == 0.0
            && ends
                .iter()
                .all(|&e| e >= f64::from(i32::MIN) && e <= f64::from(i32::MAX)))
        .then_some((slope as i64, intercept as i64))
    }
}

/// The bytes of one frame of a decoded object.
fn frame_bytes<'a>(h: &Header, data: &'a [u8], frame: usize) -> Result<&'a [u8], ErrorKind> {
    let n = h.rows as usize * h.cols as usize * usize::from(h.bits_allocated / 8);
    data.get(frame * n..(frame + 1) * n)
        .ok_or(ErrorKind::Truncated {
            expected: (h.frames.len() * n) as u64,
            found: data.len() as u64,
        })
}

/// The data values of one frame (an integral rescale) when they all fit `i16`, the smallest
/// and largest.
fn i16_range(raw: &[u8], bytes: usize, sb: StoredBits, (s, b): (i64, i64)) -> Option<(i64, i64)> {
    let (a, z) = fold_words(raw, bytes, (i64::MAX, i64::MIN), |(a, z), w| {
        let v = sb.value(w);
        (a.min(v), z.max(v))
    });
    let (lo, hi) = ((a * s + b).min(z * s + b), (a * s + b).max(z * s + b));
    (lo >= i64::from(i16::MIN) && hi <= i64::from(i16::MAX)).then_some((lo, hi))
}

/// The stored values of one decoded frame, each mapped to data units: integers when the
/// rescale is integral and every result fits an `i32` (the common CT case, computed without
/// floating point), else `stored × slope + intercept` in f64, kept as integers when every value
/// is one.
fn frame_values(
    h: &Header,
    data: &[u8],
    frame: usize,
    slope: f64,
    intercept: f64,
) -> Result<SliceValues, ErrorKind> {
    let raw = frame_bytes(h, data, frame)?;
    let bytes = usize::from(h.bits_allocated / 8);
    let sb = StoredBits::of(h);
    if let Some((s, b)) = sb.integral(slope, intercept) {
        // The slice's own range decides how small its integers can be kept.
        if i16_range(raw, bytes, sb, (s, b)).is_some() {
            let map = |w: u64| (sb.value(w) * s + b) as i16;
            return Ok(SliceValues::I16(words(raw, bytes, map)));
        }
        let map = |w: u64| (sb.value(w) * s + b) as i32;
        return Ok(SliceValues::Int(words(raw, bytes, map)));
    }
    let values = words(raw, bytes, |w| sb.value(w) as f64 * slope + intercept);
    Ok(compact(values))
}

/// One frame's data values written into `dst` when every one is an integer that fits `i16`
/// (the values [`frame_values`] gives as `SliceValues::I16`); `false`, with `dst` to be
/// discarded, when one is not.
fn frame_into_i16(
    h: &Header,
    data: &[u8],
    frame: usize,
    slope: f64,
    intercept: f64,
    dst: &mut [i16],
) -> Result<bool, ErrorKind> {
    let raw = frame_bytes(h, data, frame)?;
    let bytes = usize::from(h.bits_allocated / 8);
    let sb = StoredBits::of(h);
    let Some((s, b)) = sb.integral(slope, intercept) else {
        // A fractional rescale (a dyadic slope, say) can still give integers: each value is
        // checked (a float-to-integer conversion and back, no rounding call).
        let mut exact = true;
        fill_words(raw, bytes, dst, |w| {
            let v = sb.value(w) as f64 * slope + intercept;
            let i = v as i32;
            exact &= f64::from(i) == v && i >= i32::from(i16::MIN) && i <= i32::from(i16::MAX);
            i as i16
        });
        return Ok(exact);
    };
    if i16_range(raw, bytes, sb, (s, b)).is_none() {
        return Ok(false);
    }
    fill_words(raw, bytes, dst, |w| (sb.value(w) * s + b) as i16);
    Ok(true)
}

/// Each little-endian sample of `bytes` bytes (1, 2 or 4) through `f`.
fn words<T: Copy + Default>(raw: &[u8], bytes: usize, f: impl Fn(u64) -> T) -> Vec<T> {
    let mut out = vec![T::default(); raw.len() / bytes];
    fill_words(raw, bytes, &mut out, f);
    out
}

/// Each little-endian sample of `bytes` bytes (1, 2 or 4) through `f`, into `dst`.
fn fill_words<T>(raw: &[u8], bytes: usize, dst: &mut [T], mut f: impl FnMut(u64) -> T) {
    match bytes {
        1 => {
            for (d, &b) in dst.iter_mut().zip(raw) {
                *d = f(u64::from(b));
            }
        }
        2 => {
            for (d, c) in dst.iter_mut().zip(raw.chunks_exact(2)) {
                *d = f(u64::from(u16::from_le_bytes([c[0], c[1]])));
            }
        }
        _ => {
            for (d, c) in dst.iter_mut().zip(raw.chunks_exact(4)) {
                *d = f(u64::from(u32::from_le_bytes([c[0], c[1], c[2], c[3]])));
            }
        }
    }
}

/// `f` folded over each little-endian sample of `bytes` bytes (1, 2 or 4).
fn fold_words<A>(raw: &[u8], bytes: usize, init: A, f: impl Fn(A, u64) -> A) -> A {
    match bytes {
        1 => raw.iter().fold(init, |a, &b| f(a, u64::from(b))),
        2 => raw.chunks_exact(2).fold(init, |a, c| {
            f(a, u64::from(u16::from_le_bytes([c[0], c[1]])))
        }),
        _ => raw.chunks_exact(4).fold(init, |a, c| {
            f(a, u64::from(u32::from_le_bytes([c[0], c[1], c[2], c[3]])))
        }),
    }
}

/// Values of one slice, compactly: integers when every value is one, 16-bit when they fit.
enum SliceValues {
    I16(Vec<i16>),
    Int(Vec<i32>),
    Float(Vec<f32>),
}

fn compact(v: Vec<f64>) -> SliceValues {
    if v.iter()
        .all(|&x| x.fract() == 0.0 && x >= f64::from(i32::MIN) && x <= f64::from(i32::MAX))
    {
        SliceValues::Int(v.into_iter().map(|x| x as i32).collect())
    } else {
        SliceValues::Float(v.into_iter().map(|x| x as f32).collect())
    }
}

/// Every integer slice's values through `f`, in slice order, into one buffer (slices in
/// parallel).
fn gather<T: Copy + Default + Send>(
    slices: &[SliceValues],
    total: usize,
    f: impl Fn(i32) -> T + Sync,
) -> Vec<T> {
    let mut out = vec![T::default(); total];
    let n = total / slices.len().max(1);
    out.par_chunks_mut(n.max(1))
        .zip(slices.par_iter())
        .for_each(|(dst, s)| match s {
            SliceValues::I16(v) => {
                for (d, &x) in dst.iter_mut().zip(v) {
                    *d = f(i32::from(x));
                }
            }
            SliceValues::Int(v) => {
                for (d, &x) in dst.iter_mut().zip(v) {
                    *d = f(x);
                }
            }
            SliceValues::Float(_) => {}
        });
    out
}

/// An error and its sources, one line.
fn chain(e: &dyn std::error::Error) -> String {
    let mut out = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let m = s.to_string();
        if !out.contains(&m) {
            out += &format!(": {m}");
        }
        source = s.source();
    }
    out
}

/// Run a dicom-rs call, turning a panic inside it into an error message.
fn guarded<T>(what: &str, f: impl FnOnce() -> Result<T, String>) -> Result<T, String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
        .unwrap_or_else(|_| Err(format!("the DICOM parser failed on this file ({what})")))
}

fn syntax_name(uid: &str) -> Option<&'static str> {
    DECODED_SYNTAXES
        .iter()
        .find(|(u, _)| *u == uid)
        .map(|(_, n)| *n)
}

/// The name of any transfer syntax the registry knows.
fn any_syntax_name(uid: &str) -> String {
    use dicom_encoding::transfer_syntax::TransferSyntaxIndex;
    dicom_transfer_syntax_registry::TransferSyntaxRegistry
        .get(uid)
        .map_or_else(
            || "an unknown transfer syntax".to_string(),
            |ts| ts.name().to_string(),
        )
}

/// One object's pixel bytes, the fast way where it applies ([`native_pixels`]), else through
/// dicom-rs; counted as one object into `progress`, which can cancel before and after.
fn object_pixels(h: &Header, progress: Option<&LoadProgress>) -> Result<Vec<u8>, LoadError> {
    advance(progress, &h.path, 0)?;
    let data = match native_pixels(h) {
        Some(data) => data,
        None => decoded_pixels(h)?,
    };
    advance(progress, &h.path, 1)?;
    Ok(data)
}

/// An object's pixel bytes decoded by dicom-rs (every syntax it reads), as little-endian
/// samples.
fn decoded_pixels(h: &Header) -> Result<Vec<u8>, LoadError> {
    guarded("pixel data", || {
        let obj: DefaultDicomObject = dicom_object::open_file(&h.path)
            .map_err(|e| format!("cannot read the object: {}", chain(&e)))?;
        // 32-bit samples in a big-endian OW element come back as native 16-bit words
        // in file order: swap each pair back into one 32-bit sample.
        let swap_words = h.bits_allocated == 32
            && h.transfer_syntax == "1.2.840.10008.1.2.2"
            && obj
                .get(tags::PIXEL_DATA)
                .is_some_and(|e| e.vr() == dicom_core::VR::OW);
        let pixels = obj
            .decode_pixel_data()
            .map_err(|e| format!("cannot decode the pixel data: {}", chain(&e)))?;
        let mut data = pixels.into_data();
        if swap_words {
            for c in data.chunks_exact_mut(4) {
                c.swap(0, 2);
                c.swap(1, 3);
            }
        }
        Ok(data)
    })
    .map_err(|m| {
        // A decoder that does not support a feature says so: not corruption.
        let kind = if m.contains("unsupported") {
            ErrorKind::Unsupported(m)
        } else {
            ErrorKind::Decompress(m)
        };
        LoadError::new(&h.path, kind)
    })
}

/// The pixel bytes of a native little-endian object read straight from its file, when its
/// Pixel Data element is the file's last and holds exactly the frames the header describes (its
/// tag, VR and length are checked where they must stand). `None` sends the object through
/// dicom-rs, which reads every element: an encapsulated, big-endian or deflated syntax, or
/// anything after the pixels (a padding or signature element). The values are the bytes
/// dicom-rs would return, without parsing the object a second time.
fn native_pixels(h: &Header) -> Option<Vec<u8>> {
    const IMPLICIT: &str = "1.2.840.10008.1.2";
    const EXPLICIT: &str = "1.2.840.10008.1.2.1";
    let explicit = match h.transfer_syntax.as_str() {
        IMPLICIT => false,
        EXPLICIT => true,
        _ => return None,
    };
    let expected =
        h.rows as usize * h.cols as usize * usize::from(h.bits_allocated / 8) * h.frames.len();
    // A value's length is even: an odd pixel count of 8-bit samples has one byte of padding.
    let stored = expected + (expected & 1);
    let mut bytes = std::fs::read(&h.path).ok()?;
    let start = bytes.len().checked_sub(stored)?;
    let head = &bytes[start.checked_sub(if explicit { 12 } else { 8 })?..start];
    let length = u32::try_from(stored).ok()?.to_le_bytes();
    let ok = head[..4] == [0xE0, 0x7F, 0x10, 0x00]
        && if explicit {
            matches!(&head[4..6], b"OW" | b"OB") && head[6..8] == [0, 0] && head[8..] == length
        } else {
            head[4..] == length
        };
    if !ok {
        return None;
    }
    bytes.drain(..start);
    bytes.truncate(expected);
    Some(bytes)
}

/// Every slice decoded to data values (a tilted stack resampled, MONOCHROME1 inverted) and the
/// type chosen from their range: the voxels, their range and a note on what was done.
fn decode_slices(
    path: &Path,
    headers: &[Header],
    slot_of: &[Vec<(usize, SliceRef)>],
    geometry: &Geometry,
    dims: [usize; 3],
    progress: Option<&LoadProgress>,
) -> Result<(VoxelData, f64, f64, Option<String>), LoadError> {
    let first = &headers[0];
    if let Some(p) = progress {
        p.expect(headers.len() as u64);
    }
    let err = |p: &Path, m: String| LoadError::new(p, ErrorKind::Unsupported(m));
    let decoded: Vec<Vec<(usize, SliceValues)>> = headers
        .par_iter()
        .zip(slot_of.par_iter())
        .map(|(h, slots)| {
            let data = object_pixels(h, progress)?;
            slots
                .iter()
                .map(|&(z, s)| {
                    frame_values(h, &data, s.frame, s.slope, s.intercept)
                        .map(|v| (z, v))
                        .map_err(|k| LoadError::new(&h.path, k))
                })
                .collect::<Result<Vec<_>, _>>()
        })
        .collect::<Result<_, _>>()?;
    let mut slices: Vec<Option<SliceValues>> = (0..dims[2]).map(|_| None).collect();
    for per_object in decoded {
        for (z, v) in per_object {
            slices[z] = Some(v);
        }
    }
    let slices: Vec<SliceValues> = slices.into_iter().flatten().collect();
    let all_int = slices
        .iter()
        .all(|s| matches!(s, SliceValues::I16(_) | SliceValues::Int(_)));
    let (lo, hi) = slices
        .par_iter()
        .map(|s| match s {
            SliceValues::I16(v) => {
                let (a, b) = v
                    .iter()
                    .fold((i16::MAX, i16::MIN), |(a, b), &x| (a.min(x), b.max(x)));
                (f64::from(a), f64::from(b))
            }
            SliceValues::Int(v) => {
                let (a, b) = v
                    .iter()
                    .fold((i32::MAX, i32::MIN), |(a, b), &x| (a.min(x), b.max(x)));
                (f64::from(a), f64::from(b))
            }
            SliceValues::Float(v) => {
                let (a, b) = v
                    .iter()
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &x| {
                        (a.min(x), b.max(x))
                    });
                (f64::from(a), f64::from(b))
            }
        })
        .reduce(
            || (f64::INFINITY, f64::NEG_INFINITY),
            |(a, b), (c, d)| (a.min(c), b.max(d)),
        );
    // A gantry tilt: every slice shifted back onto slice 0's grid (bilinear; what comes from
    // outside the scan gets the lowest value).
    let mut note = None;
    let slices = match (geometry.shear, first.pixel_spacing) {
        (Some(shear), Some([row_spacing, col_spacing])) => {
            let step = [
                shear.dot(geometry.axes.x_axis) / col_spacing,
                shear.dot(geometry.axes.y_axis) / row_spacing,
            ];
            let dz = geometry.spacing.unwrap_or(1.0);
            let angle = shear.length().atan2(dz).to_degrees();
            note = Some(format!(
                "a gantry tilt of {angle:.2}°: slice k was shifted back by k × {:.3} mm within \
                 its plane onto the first slice's grid (bilinear; {:.3} mm over the stack)",
                shear.length(),
                shear.length() * (dims[2] - 1) as f64
            ));
            slices
                .into_par_iter()
                .enumerate()
                .map(|(k, v)| {
                    let shift = [step[0] * k as f64, step[1] * k as f64];
                    unshear(v, [dims[0], dims[1]], shift, lo)
                })
                .collect()
        }
        (Some(_), None) => {
            return Err(err(
                path,
                "a tilted stack without Pixel Spacing cannot be resampled".into(),
            ));
        }
        _ => slices,
    };
    // MONOCHROME1: low values are bright; invert so that high is bright, as everywhere else.
    let invert = first.photometric == "MONOCHROME1";
    let flip = lo + hi;
    let total = dims.iter().product();
    let data = if all_int {
        // Inverting maps [lo, hi] onto itself, so the type chosen from the range holds it.
        let flip = flip as i64;
        let value = |x: i32| {
            if invert {
                flip - i64::from(x)
            } else {
                i64::from(x)
            }
        };
        let (lo, hi) = (lo as i64, hi as i64);
        if lo >= 0 && hi <= 255 && first.bits_allocated == 8 {
            VoxelData::U8(gather(&slices, total, |x| value(x) as u8))
        } else if lo >= i64::from(i16::MIN) && hi <= i64::from(i16::MAX) {
            VoxelData::I16(gather(&slices, total, |x| value(x) as i16))
        } else if lo >= 0 && hi <= i64::from(u16::MAX) {
            VoxelData::U16(gather(&slices, total, |x| value(x) as u16))
        } else {
            VoxelData::F32(gather(&slices, total, |x| value(x) as f32))
        }
    } else {
        let mut out = Vec::with_capacity(total);
        for s in slices {
            match s {
                SliceValues::I16(v) => out.extend(v.into_iter().map(f32::from)),
                SliceValues::Int(v) => out.extend(v.into_iter().map(|x| x as f32)),
                SliceValues::Float(v) => out.extend(v),
            }
        }
        if invert {
            for x in &mut out {
                *x = (flip - f64::from(*x)) as f32;
            }
        }
        VoxelData::F32(out)
    };
    Ok((data, lo, hi, note))
}

/// Where one frame's values go, and what it is.
type SliceTarget<'a> = (&'a mut [i16], SliceRef);

/// The common CT case in one pass: 16-bit samples whose integral rescale keeps every slice in
/// the i16 range, on an untilted stack, written straight into the volume (no copy a slice).
/// `None` when a slice does not fit (the caller decodes again, the general way).
fn direct_i16(
    headers: &[Header],
    slot_of: &[Vec<(usize, SliceRef)>],
    dims: [usize; 3],
    untilted: bool,
    progress: Option<&LoadProgress>,
) -> Result<Option<Vec<i16>>, LoadError> {
    if !untilted || headers[0].bits_allocated != 16 {
        return Ok(None);
    }
    if let Some(p) = progress {
        p.expect(headers.len() as u64);
    }
    let n = dims[0] * dims[1];
    let mut out = vec![0i16; n * dims[2]];
    let mut chunks: Vec<Option<&mut [i16]>> = out.chunks_mut(n).map(Some).collect();
    let jobs: Vec<(&Header, Vec<SliceTarget>)> = headers
        .iter()
        .zip(slot_of)
        .map(|(h, slots)| {
            let dst = slots
                .iter()
                .map(|&(z, s)| (chunks[z].take().expect("one object a slice"), s))
                .collect();
            (h, dst)
        })
        .collect();
    let fits = jobs
        .into_par_iter()
        .map(|(h, slots)| {
            let data = object_pixels(h, progress)?;
            for (dst, s) in slots {
                let fit = frame_into_i16(h, &data, s.frame, s.slope, s.intercept, dst)
                    .map_err(|k| LoadError::new(&h.path, k))?;
                if !fit {
                    return Ok(false);
                }
            }
            Ok(true)
        })
        .collect::<Result<Vec<bool>, LoadError>>()?;
    Ok(fits.into_iter().all(|f| f).then_some(out))
}

/// Load one series of a scan into a volume.
pub fn load_series(path: &Path, series: &Series, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let headers = &series.headers;
    let first = &headers[0];
    let err = |p: &Path, m: String| LoadError::new(p, ErrorKind::Unsupported(m));
    // Every object must agree on what a pixel is.
    for h in headers {
        if h.samples != 1 || !h.photometric.starts_with("MONOCHROME") {
            return Err(err(
                &h.path,
                format!(
                    "{} with {} samples per pixel: colour images are not scalar volumes",
                    h.photometric, h.samples
                ),
            ));
        }
        if syntax_name(&h.transfer_syntax).is_none() {
            return Err(err(
                &h.path,
                format!(
                    "transfer syntax {} ({}) is not decoded by this build (supported: {})",
                    any_syntax_name(&h.transfer_syntax),
                    h.transfer_syntax,
                    DECODED_SYNTAXES
                        .iter()
                        .map(|(_, n)| *n)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        }
        if h.transfer_syntax == "1.2.840.10008.1.2.5" && h.bits_allocated == 32 {
            return Err(err(
                &h.path,
                "RLE Lossless with 32-bit samples is not decoded by this build (dicom-rs \
                 decodes 8- and 16-bit RLE)"
                    .into(),
            ));
        }
        if (h.rows, h.cols) != (first.rows, first.cols) {
            return Err(LoadError::new(
                &h.path,
                ErrorKind::BadDimensions(format!(
                    "{} × {} pixels, but {} has {} × {}: one series, inconsistent slice sizes",
                    h.cols,
                    h.rows,
                    first.path.display(),
                    first.cols,
                    first.rows
                )),
            ));
        }
        if h.photometric != first.photometric {
            return Err(err(
                &h.path,
                format!(
                    "{} in a series of {} images",
                    h.photometric, first.photometric
                ),
            ));
        }
    }
    // A stated Gantry/Detector Tilt with positions along the normal means the scanner resampled
    // already; the positions decide (`geometry` refuses a sheared stack and names the angle).
    let geometry = geometry(headers).map_err(|m| {
        let tilt = first.gantry_tilt;
        if tilt.abs() > 1e-3 {
            err(path, format!("{m} (Gantry/Detector Tilt {tilt}°)"))
        } else {
            err(path, m)
        }
    })?;
    let dims = [
        first.cols as usize,
        first.rows as usize,
        geometry.order.len(),
    ];
    // The working copy keeps four bytes a voxel; the result needs at most four.
    super::common::check_dims(path, dims, super::common::DiskType::F32, opts)?;
    // Decode object by object (in parallel), frames into their slice's place.
    let mut slot_of: Vec<Vec<(usize, SliceRef)>> = vec![Vec::new(); headers.len()];
    for (z, s) in geometry.order.iter().enumerate() {
        slot_of[s.header].push((z, *s));
    }
    let (data, lo, hi, note) = match direct_i16(
        headers,
        &slot_of,
        dims,
        geometry.shear.is_none(),
        opts.progress.as_deref(),
    )? {
        Some(v) => {
            let (lo, hi) = v
                .par_chunks(1 << 16)
                .map(|c| {
                    c.iter()
                        .fold((i16::MAX, i16::MIN), |(a, b), &x| (a.min(x), b.max(x)))
                })
                .reduce(
                    || (i16::MAX, i16::MIN),
                    |(a, b), (c, d)| (a.min(c), b.max(d)),
                );
            let (lo, hi) = (f64::from(lo), f64::from(hi));
            let mut v = v;
            if first.photometric == "MONOCHROME1" {
                // Inverting maps [lo, hi] onto itself.
                let flip = (lo + hi) as i32;
                v.par_iter_mut()
                    .for_each(|x| *x = (flip - i32::from(*x)) as i16);
            }
            (VoxelData::I16(v), lo, hi, None)
        }
        None => decode_slices(
            path,
            headers,
            &slot_of,
            &geometry,
            dims,
            opts.progress.as_deref(),
        )?,
    };
    let invert = first.photometric == "MONOCHROME1";
    let flip = lo + hi;
    let mut placement = Placement {
        spacing: DVec3::ONE,
        origin: geometry.origin,
        axes: geometry.axes,
        unit: SpacingUnit::Unspecified,
        // Without Image Orientation (Patient) the grid is not placed in the patient.
        patient: if geometry.oriented {
            PatientFrame::Lps
        } else {
            PatientFrame::Unknown
        },
    };
    if let Some([row_spacing, col_spacing]) = first.pixel_spacing {
        placement.spacing = DVec3::new(
            col_spacing,
            row_spacing,
            geometry
                .spacing
                .or(first.slice_hint)
                .unwrap_or(col_spacing.min(row_spacing)),
        );
        placement.unit = SpacingUnit::Millimetre;
    }
    let name = path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into(),
    ) + &if series.description.is_empty() {
        String::new()
    } else {
        format!(" · {}", series.description)
    };
    let window = first.window.map(|(c, w)| {
        let c = if invert { flip - c } else { c };
        [c, w]
    });
    let volume =
        Volume::new(name, dims, data, ValueMap::IDENTITY, placement).with_display_window(window);
    Ok(match note {
        Some(n) => volume.with_note(n),
        None => volume,
    })
}

/// One slice (`size` columns × rows) moved back by `shift` pixels (columns, rows): the value at
/// (i, j) is the slice's own at (i − shift₀, j − shift₁) (its pixel (i, j) lies at (i + shift₀,
/// j + shift₁) of the first slice's grid), interpolated bilinearly, `fill` outside. Integers are rounded to the
/// nearest, so the slice keeps its type.
fn unshear(v: SliceValues, size: [usize; 2], shift: [f64; 2], fill: f64) -> SliceValues {
    let [w, h] = size;
    let sample = |get: &dyn Fn(usize) -> f64, i: usize, j: usize| -> f64 {
        let (x, y) = (i as f64 - shift[0], j as f64 - shift[1]);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let at = |xi: f64, yi: f64| {
            if xi < 0.0 || yi < 0.0 || xi >= w as f64 || yi >= h as f64 {
                fill
            } else {
                get(yi as usize * w + xi as usize)
            }
        };
        // Weights of zero skip their (possibly outside) neighbour: an exact shift is exact.
        let mut acc = 0.0;
        for (dx, wx) in [(0.0, 1.0 - fx), (1.0, fx)] {
            for (dy, wy) in [(0.0, 1.0 - fy), (1.0, fy)] {
                if wx * wy > 0.0 {
                    acc += wx * wy * at(x0 + dx, y0 + dy);
                }
            }
        }
        acc
    };
    let each = |get: &dyn Fn(usize) -> f64| -> Vec<f64> {
        (0..w * h).map(|p| sample(get, p % w, p / w)).collect()
    };
    match v {
        SliceValues::I16(d) => SliceValues::I16(
            each(&|p| f64::from(d[p]))
                .into_iter()
                .map(|x| x.round() as i16)
                .collect(),
        ),
        SliceValues::Int(d) => SliceValues::Int(
            each(&|p| f64::from(d[p]))
                .into_iter()
                .map(|x| x.round() as i32)
                .collect(),
        ),
        SliceValues::Float(d) => SliceValues::Float(
            each(&|p| f64::from(d[p]))
                .into_iter()
                .map(|x| x as f32)
                .collect(),
        ),
    }
}

/// Load a DICOM folder, DICOMDIR or file (the series `opts.series` names, else the only one).
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let scan = scan(path)?;
    let series = scan.pick(path, opts.series.as_deref())?;
    load_series(path, series, opts)
}

#[cfg(test)]
mod tests {
    use dicom_core::{DataElement, PrimitiveValue, VR};
    use dicom_dictionary_std::uids;
    use dicom_object::FileMetaTableBuilder;

    use super::*;
    use crate::volume::io::dicom_export::{Export, write_series};
    use crate::volume::phantom::Phantom;

    /// A small signed volume with values over the whole 16-bit stored range.
    fn volume() -> Volume {
        let mut s = 9u32;
        let dims = [7, 5, 4];
        let voxels = (0..dims.iter().product::<usize>())
            .map(|_| {
                s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                ((s >> 16) as i16) / 2
            })
            .collect();
        Volume::new(
            "noise",
            dims,
            VoxelData::I16(voxels),
            ValueMap::IDENTITY,
            Phantom::placement(dims),
        )
    }

    fn headers(dir: &Path) -> Vec<Header> {
        let scan = scan(dir).expect("scan");
        assert_eq!(scan.series.len(), 1);
        scan.series[0].headers.clone()
    }

    #[test]
    fn pixels_read_past_the_header_are_the_bytes_dicom_rs_decodes() {
        let v = volume();
        for ex in [
            Export::default(),
            Export {
                implicit: true,
                vary_rescale: true,
                ..Export::default()
            },
            Export {
                multi_frame: true,
                ..Export::default()
            },
        ] {
            let dir = tempfile::tempdir().expect("tempdir");
            write_series(&v, dir.path(), &ex).expect("write");
            let hs = headers(dir.path());
            for h in &hs {
                let direct = native_pixels(h).expect("a native object is read directly");
                assert_eq!(direct, decoded_pixels(h).expect("decode"), "{:?}", h.path);
            }
            let series = &scan(dir.path()).expect("scan").series[0];
            let back = load_series(dir.path(), series, &LoadOptions::default()).expect("load");
            assert_eq!(back.data(), v.data());
        }
    }

    #[test]
    fn values_beyond_i16_are_decoded_the_general_way_into_u16() {
        let dims = [6, 4, 3];
        let voxels: Vec<u16> = (0..72u16).map(|i| i * 900).collect();
        let v = Volume::new(
            "wide",
            dims,
            VoxelData::U16(voxels),
            ValueMap::IDENTITY,
            Phantom::placement(dims),
        );
        let dir = tempfile::tempdir().expect("tempdir");
        write_series(&v, dir.path(), &Export::default()).expect("write");
        let series = &scan(dir.path()).expect("scan").series[0];
        let back = load_series(dir.path(), series, &LoadOptions::default()).expect("load");
        assert!(matches!(back.data(), VoxelData::U16(_)));
        assert_eq!(back.data(), v.data());
    }

    #[test]
    fn anything_after_the_pixels_sends_the_object_through_dicom_rs() {
        let v = volume();
        let dir = tempfile::tempdir().expect("tempdir");
        let files = write_series(&v, dir.path(), &Export::default()).expect("write");
        // Trailing padding after the pixel data, as some scanners write it.
        let mut obj = dicom_object::open_file(&files[0]).expect("open");
        obj.put(DataElement::new(
            Tag(0xFFFC, 0xFFFC),
            VR::OB,
            PrimitiveValue::from(vec![0u8; 6]),
        ));
        obj.write_to_file(&files[0]).expect("write");
        let hs = headers(dir.path());
        let padded = hs.iter().find(|h| h.path == files[0]).expect("header");
        assert!(native_pixels(padded).is_none());
        let series = &scan(dir.path()).expect("scan").series[0];
        let back = load_series(dir.path(), series, &LoadOptions::default()).expect("load");
        assert_eq!(back.data(), v.data());
    }

    #[test]
    fn an_odd_number_of_8_bit_samples_is_read_without_its_padding_byte() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("odd.dcm");
        let mut obj = InMemDicomObject::new_empty();
        let us = |obj: &mut InMemDicomObject, tag, v: u16| {
            obj.put(DataElement::new(tag, VR::US, PrimitiveValue::from(v)));
        };
        us(&mut obj, tags::ROWS, 3);
        us(&mut obj, tags::COLUMNS, 3);
        us(&mut obj, tags::SAMPLES_PER_PIXEL, 1);
        us(&mut obj, tags::BITS_ALLOCATED, 8);
        us(&mut obj, tags::BITS_STORED, 8);
        us(&mut obj, tags::HIGH_BIT, 7);
        us(&mut obj, tags::PIXEL_REPRESENTATION, 0);
        obj.put(DataElement::new(
            tags::PHOTOMETRIC_INTERPRETATION,
            VR::CS,
            PrimitiveValue::from("MONOCHROME2"),
        ));
        obj.put(DataElement::new(
            tags::SOP_INSTANCE_UID,
            VR::UI,
            PrimitiveValue::from("1.2.3.4"),
        ));
        obj.put(DataElement::new(
            tags::PIXEL_DATA,
            VR::OB,
            PrimitiveValue::from(vec![1u8, 2, 3, 4, 5, 6, 7, 8, 9, 0]),
        ));
        let file = obj
            .with_meta(
                FileMetaTableBuilder::new()
                    .transfer_syntax(uids::EXPLICIT_VR_LITTLE_ENDIAN)
                    .media_storage_sop_class_uid(uids::SECONDARY_CAPTURE_IMAGE_STORAGE)
                    .media_storage_sop_instance_uid("1.2.3.4"),
            )
            .expect("meta");
        file.write_to_file(&path).expect("write");
        let hs = headers(dir.path());
        let direct = native_pixels(&hs[0]).expect("read directly");
        assert_eq!(direct, vec![1, 2, 3, 4, 5, 6, 7, 8, 9]);
        let decoded = decoded_pixels(&hs[0]).expect("decode");
        assert_eq!(direct[..], decoded[..9]);
    }
}
