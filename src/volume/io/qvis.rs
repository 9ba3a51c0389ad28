//! `.dat` files: the QVIS text header used by the classic volvis.org datasets, and the binary
//! `.dat` of the TU Wien datasets (three little-endian u16 dimensions, then 16-bit voxels).
//!
//! QVIS header, one `Key: value` a line:
//! ```text
//! ObjectFileName: foot.raw
//! Resolution:     256 256 256
//! SliceThickness: 1 1 1
//! Format:         UCHAR
//! ```
//! `ObjectFileName` is relative to the `.dat` file. `Format` is `UCHAR`, `USHORT` or `FLOAT`
//! (little-endian). Other keys (`TaggedFileName`, `ObjectModel`, `GridType`, ...) are accepted
//! and ignored.

use std::fs;
use std::path::Path;

use super::common::{
    DiskType, Encoding, Endian, ErrorKind, LoadError, LoadOptions, Payload, check_dims,
    check_spacing, display_name, parse_triple, read_payload,
};
use crate::volume::{Placement, ValueMap, Volume};

/// Largest QVIS header we read.
const MAX_HEADER: u64 = 64 * 1024;

pub fn load(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let len = fs::metadata(path)
        .map_err(|e| LoadError::io(path, e))?
        .len();
    let mut head = Vec::new();
    std::io::Read::read_to_end(
        &mut std::io::Read::take(
            fs::File::open(path).map_err(|e| LoadError::io(path, e))?,
            MAX_HEADER,
        ),
        &mut head,
    )
    .map_err(|e| LoadError::io(path, e))?;
    if head.starts_with(b"ObjectFileName") || looks_textual(&head) {
        if len > MAX_HEADER {
            return Err(LoadError::header(
                path,
                None,
                "ObjectFileName",
                "a QVIS header this large is not a header",
            ));
        }
        let text = String::from_utf8(head).map_err(|_| {
            LoadError::header(
                path,
                None,
                "ObjectFileName",
                "header is not valid UTF-8 text",
            )
        })?;
        return load_text(path, &text, opts);
    }
    load_binary(path, &head, len, opts)
}

fn looks_textual(head: &[u8]) -> bool {
    !head.is_empty()
        && head
            .iter()
            .take(256)
            .all(|&b| b.is_ascii_graphic() || b.is_ascii_whitespace())
}

fn load_text(path: &Path, text: &str, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let mut object = None;
    let mut resolution = None;
    let mut spacing = None;
    let mut format = None;
    for (i, raw) in text.lines().enumerate() {
        let line_no = Some(i + 1);
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let Some((key, value)) = line.split_once(':') else {
            return Err(LoadError::header(
                path,
                line_no,
                line,
                "expected 'Key: value'",
            ));
        };
        let (key, value) = (key.trim(), value.trim());
        match key {
            "ObjectFileName" => object = Some(value.to_string()),
            "Resolution" => {
                let r: [usize; 3] = parse_triple(value).ok_or_else(|| {
                    LoadError::header(
                        path,
                        line_no,
                        key,
                        format!("expected three non-negative integers, got '{value}'"),
                    )
                })?;
                resolution = Some(r);
            }
            "SliceThickness" => {
                let s: [f64; 3] = parse_triple(value).ok_or_else(|| {
                    LoadError::header(
                        path,
                        line_no,
                        key,
                        format!("expected three numbers, got '{value}'"),
                    )
                })?;
                spacing = Some(check_spacing(path, line_no, key, s)?);
            }
            "Format" => {
                format = Some(match value.to_ascii_uppercase().as_str() {
                    "UCHAR" => DiskType::U8,
                    "USHORT" => DiskType::U16,
                    "FLOAT" => DiskType::F32,
                    other => {
                        return Err(LoadError::new(
                            path,
                            ErrorKind::UnsupportedType(format!(
                                "{other} (line {}; QVIS Format must be UCHAR, USHORT or FLOAT)",
                                i + 1
                            )),
                        ));
                    }
                });
            }
            _ => {}
        }
    }
    let object = object
        .filter(|o| !o.is_empty())
        .ok_or_else(|| LoadError::header(path, None, "ObjectFileName", "missing"))?;
    let dims = resolution.ok_or_else(|| LoadError::header(path, None, "Resolution", "missing"))?;
    let ty = format.ok_or_else(|| LoadError::header(path, None, "Format", "missing"))?;
    let data_path = path.parent().unwrap_or(Path::new("")).join(&object);
    let count = check_dims(path, dims, ty, opts)?;
    let data = read_payload(&Payload {
        path: &data_path,
        offset: 0,
        encoding: Encoding::Raw,
        ty,
        endian: Endian::Little,
        count,
        strict_end: true,
        skip: 0,
        progress: opts.progress.as_deref(),
    })?;
    let placement = spacing.map_or_else(Placement::default, Placement::with_spacing);
    Ok(Volume::new(
        display_name(path),
        dims,
        data,
        ValueMap::IDENTITY,
        placement,
    ))
}

fn load_binary(
    path: &Path,
    head: &[u8],
    len: u64,
    opts: &LoadOptions,
) -> Result<Volume, LoadError> {
    if head.len() < 6 {
        return Err(LoadError::new(
            path,
            ErrorKind::UnknownFormat(
                "a .dat file is either a QVIS text header or three u16 dimensions and 16-bit data"
                    .into(),
            ),
        ));
    }
    let d = |i: usize| usize::from(u16::from_le_bytes([head[2 * i], head[2 * i + 1]]));
    let dims = [d(0), d(1), d(2)];
    let count = check_dims(path, dims, DiskType::U16, opts)?;
    let expected = 6 + 2 * count as u64;
    if expected != len {
        return Err(LoadError::new(
            path,
            ErrorKind::UnknownFormat(format!(
                "not a QVIS text header, and as a binary .dat its dimensions {dims:?} need {expected} bytes but the file has {len}"
            )),
        ));
    }
    let data = read_payload(&Payload {
        path,
        offset: 6,
        encoding: Encoding::Raw,
        ty: DiskType::U16,
        endian: Endian::Little,
        count,
        strict_end: true,
        skip: 0,
        progress: opts.progress.as_deref(),
    })?;
    Ok(Volume::new(
        display_name(path),
        dims,
        data,
        ValueMap::IDENTITY,
        Placement::default(),
    ))
}

/// Write a QVIS `.dat` header beside a raw file of the volume's voxels (u8 → UCHAR,
/// u16 → USHORT, f32 → FLOAT; i16 has no QVIS format and is refused).
pub fn save(volume: &crate::volume::Volume, dat: &Path) -> std::io::Result<()> {
    use crate::volume::VoxelType;
    let format = match volume.voxel_type() {
        VoxelType::U8 => "UCHAR",
        VoxelType::U16 => "USHORT",
        VoxelType::F32 => "FLOAT",
        VoxelType::I16 => {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "QVIS has no signed 16-bit format",
            ));
        }
    };
    let raw = dat.with_extension("raw");
    super::raw::save(volume, &raw)?;
    let [x, y, z] = volume.dims();
    let s = volume.spacing();
    let object = display_name(&raw);
    let text = format!(
        "ObjectFileName: {object}\nTaggedFileName: ---\nResolution: {x} {y} {z}\nSliceThickness: {} {} {}\nFormat: {format}\nObjectModel: I\nGridType: EQUIDISTANT\n",
        s.x, s.y, s.z
    );
    super::common::write_atomic(dat, |w| w.write_all(text.as_bytes()))
}
