//! MetaImage (ITK): `.mhd` with a separate data file, `.mha` with the data after the header.
//!
//! `Key = value` lines; `ElementDataFile` is the last one (`LOCAL` for data that follows it).
//! Read: `NDims` 3 (or 2), `DimSize`, `ElementType` (MET_UCHAR, MET_CHAR, MET_USHORT, MET_SHORT,
//! MET_UINT, MET_INT, MET_FLOAT, MET_DOUBLE), `ElementSpacing` (else `ElementSize`),
//! `ElementByteOrderMSB` / `BinaryDataByteOrderMSB`, `CompressedData` (zlib), `HeaderSize`
//! (-1: the data ends the file), `Offset` / `Position` / `Origin`, `TransformMatrix` /
//! `Rotation` / `Orientation`, `ElementNumberOfChannels` 1.

use std::io::{self, Write};
use std::path::Path;

use glam::{DMat3, DVec3};

use super::common::{
    DiskType, Encoding, Endian, ErrorKind, LoadError, LoadOptions, Payload, check_dims,
    check_spacing, display_name, read_payload,
};
use crate::volume::{PatientFrame, Placement, SpacingUnit, ValueMap, Volume, VoxelType};

const MAX_HEADER: u64 = 1 << 20;

fn element_type(s: &str) -> Option<DiskType> {
    Some(match s {
        "MET_UCHAR" => DiskType::U8,
        "MET_CHAR" => DiskType::I8,
        "MET_USHORT" => DiskType::U16,
        "MET_SHORT" => DiskType::I16,
        "MET_UINT" => DiskType::U32,
        "MET_INT" => DiskType::I32,
        "MET_FLOAT" => DiskType::F32,
        "MET_DOUBLE" => DiskType::F64,
        _ => return None,
    })
}

fn numbers(path: &Path, line: usize, key: &str, value: &str) -> Result<Vec<f64>, LoadError> {
    value
        .split_whitespace()
        .map(|p| {
            p.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    LoadError::header(
                        path,
                        Some(line),
                        key,
                        format!("'{p}' is not a finite number"),
                    )
                })
        })
        .collect()
}

fn boolean(path: &Path, line: usize, key: &str, value: &str) -> Result<bool, LoadError> {
    match value.to_ascii_lowercase().as_str() {
        "true" | "1" => Ok(true),
        "false" | "0" => Ok(false),
        _ => Err(LoadError::header(
            path,
            Some(line),
            key,
            format!("expected True or False, got '{value}'"),
        )),
    }
}

#[allow(clippy::too_many_lines)]
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let mut lines = super::common::HeaderLines::open(path, MAX_HEADER)?;
    let mut ndims = None;
    let mut dim_size: Option<Vec<f64>> = None;
    let mut ty = None;
    let mut spacing: Option<(usize, Vec<f64>)> = None;
    let mut element_size: Option<(usize, Vec<f64>)> = None;
    let mut msb = false;
    let mut compressed = false;
    let mut header_size: i64 = 0;
    let mut channels = 1.0;
    let mut origin = None;
    let mut matrix: Option<(usize, Vec<f64>)> = None;
    let mut data_file = None;
    while let Some(text) = lines.next_line()? {
        let line_no = lines.line_no;
        let text = text.trim();
        if text.is_empty() {
            continue;
        }
        let Some((key, value)) = text.split_once('=') else {
            return Err(LoadError::header(
                path,
                Some(line_no),
                text,
                "expected 'Key = value'",
            ));
        };
        let (key, value) = (key.trim(), value.trim());
        match key {
            "ObjectType" if !value.eq_ignore_ascii_case("image") => {
                return Err(LoadError::new(
                    path,
                    ErrorKind::Unsupported(format!("ObjectType '{value}' (only Image)")),
                ));
            }
            "NDims" => {
                ndims = Some(value.parse::<usize>().map_err(|_| {
                    LoadError::header(
                        path,
                        Some(line_no),
                        key,
                        format!("expected an integer, got '{value}'"),
                    )
                })?);
            }
            "DimSize" => dim_size = Some(numbers(path, line_no, key, value)?),
            "ElementType" => {
                ty = Some(element_type(value).ok_or_else(|| {
                    LoadError::new(
                        path,
                        ErrorKind::UnsupportedType(format!("{value} (line {line_no})")),
                    )
                })?);
            }
            "ElementSpacing" => spacing = Some((line_no, numbers(path, line_no, key, value)?)),
            "ElementSize" => element_size = Some((line_no, numbers(path, line_no, key, value)?)),
            "ElementByteOrderMSB" | "BinaryDataByteOrderMSB" => {
                msb = boolean(path, line_no, key, value)?;
            }
            "CompressedData" => compressed = boolean(path, line_no, key, value)?,
            "HeaderSize" => {
                header_size = value
                    .parse()
                    .ok()
                    .filter(|&v: &i64| v >= -1)
                    .ok_or_else(|| {
                        LoadError::header(
                            path,
                            Some(line_no),
                            key,
                            format!("expected an integer ≥ -1, got '{value}'"),
                        )
                    })?;
            }
            "ElementNumberOfChannels" => {
                channels = numbers(path, line_no, key, value)?
                    .first()
                    .copied()
                    .unwrap_or(1.0);
            }
            "Offset" | "Position" | "Origin" => {
                let v = numbers(path, line_no, key, value)?;
                origin = Some((line_no, key.to_string(), v));
            }
            "TransformMatrix" | "Rotation" | "Orientation" => {
                matrix = Some((line_no, numbers(path, line_no, key, value)?));
            }
            "ElementDataFile" => {
                data_file = Some(value.to_string());
                break;
            }
            _ => {}
        }
    }
    let data_file =
        data_file.ok_or_else(|| LoadError::header(path, None, "ElementDataFile", "missing"))?;
    let ndims = ndims.ok_or_else(|| LoadError::header(path, None, "NDims", "missing"))?;
    if !(2..=3).contains(&ndims) {
        return Err(LoadError::new(
            path,
            ErrorKind::Unsupported(format!("NDims = {ndims} (2 or 3)")),
        ));
    }
    let ds = dim_size.ok_or_else(|| LoadError::header(path, None, "DimSize", "missing"))?;
    if ds.len() != ndims {
        return Err(LoadError::header(
            path,
            None,
            "DimSize",
            format!("{} sizes for NDims = {ndims}", ds.len()),
        ));
    }
    let mut dims = [1usize; 3];
    for (d, &v) in dims.iter_mut().zip(&ds) {
        if v < 0.0 || v.fract() != 0.0 {
            return Err(LoadError::new(
                path,
                ErrorKind::BadDimensions(format!("DimSize {v} is not a non-negative integer")),
            ));
        }
        *d = v as usize;
    }
    if channels != 1.0 {
        return Err(LoadError::new(
            path,
            ErrorKind::Unsupported(format!(
                "ElementNumberOfChannels = {channels} (scalar volumes only)"
            )),
        ));
    }
    let ty = ty.ok_or_else(|| LoadError::header(path, None, "ElementType", "missing"))?;
    let mut placement = Placement::default();
    if let Some((line, s)) = spacing.or(element_size) {
        if s.len() != ndims {
            return Err(LoadError::header(
                path,
                Some(line),
                "ElementSpacing",
                format!("{} values for NDims = {ndims}", s.len()),
            ));
        }
        let mut sp = [1.0; 3];
        sp[..ndims].copy_from_slice(&s);
        placement.spacing = check_spacing(path, Some(line), "ElementSpacing", sp)?;
        placement.unit = SpacingUnit::Millimetre;
    }
    // ITK's physical space, which MetaImage's geometry is given in, is LPS.
    if origin.is_some() || matrix.is_some() {
        placement.patient = PatientFrame::Lps;
    }
    if let Some((line, key, o)) = origin {
        if o.len() != ndims {
            return Err(LoadError::header(
                path,
                Some(line),
                &key,
                format!("{} values for NDims = {ndims}", o.len()),
            ));
        }
        let mut v = [0.0; 3];
        v[..ndims].copy_from_slice(&o);
        placement.origin = DVec3::from_array(v);
    }
    if let Some((line, m)) = matrix {
        if m.len() != ndims * ndims {
            return Err(LoadError::header(
                path,
                Some(line),
                "TransformMatrix",
                format!("{} values, expected {}", m.len(), ndims * ndims),
            ));
        }
        let mut cols = [DVec3::X, DVec3::Y, DVec3::Z];
        for (i, c) in cols.iter_mut().enumerate().take(ndims) {
            let mut v = [0.0; 3];
            v[..ndims].copy_from_slice(&m[i * ndims..(i + 1) * ndims]);
            *c = DVec3::from_array(v);
        }
        let axes = DMat3::from_cols(cols[0], cols[1], cols[2]);
        if axes.determinant().abs() < 1e-6 {
            return Err(LoadError::header(
                path,
                Some(line),
                "TransformMatrix",
                "the matrix is singular",
            ));
        }
        placement.axes = DMat3::from_cols(
            axes.x_axis.normalize(),
            axes.y_axis.normalize(),
            axes.z_axis.normalize(),
        );
    }
    let count = check_dims(path, dims, ty, opts)?;
    let offset = lines.offset;
    let local = data_file.eq_ignore_ascii_case("LOCAL");
    if data_file.starts_with("LIST") || data_file.contains('%') {
        return Err(LoadError::new(
            path,
            ErrorKind::Unsupported(format!(
                "ElementDataFile = {data_file} (one data file is read)"
            )),
        ));
    }
    let data_path = if local {
        path.to_path_buf()
    } else {
        path.parent().unwrap_or(Path::new("")).join(&data_file)
    };
    let bytes = count as u64 * ty.size() as u64;
    let encoding = if compressed {
        Encoding::Zlib
    } else {
        Encoding::Raw
    };
    let (offset, strict_end) = if local {
        (offset, true)
    } else if header_size == -1 {
        if compressed {
            return Err(LoadError::header(
                path,
                None,
                "HeaderSize",
                "-1 cannot be used with CompressedData",
            ));
        }
        let len = std::fs::metadata(&data_path)
            .map_err(|e| LoadError::io(&data_path, e))?
            .len();
        (len.saturating_sub(bytes), false)
    } else {
        (header_size.unsigned_abs(), true)
    };
    let data = read_payload(&Payload {
        path: &data_path,
        offset,
        encoding,
        ty,
        endian: if msb { Endian::Big } else { Endian::Little },
        count,
        strict_end,
        skip: 0,
        progress: opts.progress.as_deref(),
    })?;
    Ok(Volume::new(
        display_name(path),
        dims,
        data,
        ValueMap::IDENTITY,
        placement,
    ))
}

fn met_type(t: VoxelType) -> &'static str {
    match t {
        VoxelType::U8 => "MET_UCHAR",
        VoxelType::U16 => "MET_USHORT",
        VoxelType::I16 => "MET_SHORT",
        VoxelType::F32 => "MET_FLOAT",
    }
}

/// Write `.mha` (data attached) or `.mhd` (data in `<stem>.raw` or `<stem>.zraw` beside it),
/// chosen by the extension. `compress` writes zlib data.
pub fn save(volume: &Volume, path: &Path, compress: bool) -> io::Result<()> {
    let data = super::common::data_in_units(volume);
    let mut payload = data.to_le_bytes();
    if compress {
        let mut enc = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
        enc.write_all(&payload)?;
        payload = enc.finish()?;
    }
    let attached = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mha"));
    let [x, y, z] = volume.dims();
    // MetaImage (ITK) geometry is LPS: a RAS placement is converted.
    let placement = volume.placement();
    let p = &placement.in_frame(PatientFrame::Lps).unwrap_or(*placement);
    let m = p.axes;
    let mut text = format!(
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\nCompressedData = {}\n",
        if compress { "True" } else { "False" }
    );
    if compress {
        text += &format!("CompressedDataSize = {}\n", payload.len());
    }
    text += &format!(
        "TransformMatrix = {} {} {} {} {} {} {} {} {}\nOffset = {} {} {}\nElementSpacing = {} {} {}\nDimSize = {x} {y} {z}\nElementType = {}\n",
        m.x_axis.x,
        m.x_axis.y,
        m.x_axis.z,
        m.y_axis.x,
        m.y_axis.y,
        m.y_axis.z,
        m.z_axis.x,
        m.z_axis.y,
        m.z_axis.z,
        p.origin.x,
        p.origin.y,
        p.origin.z,
        p.spacing.x,
        p.spacing.y,
        p.spacing.z,
        met_type(data.voxel_type()),
    );
    if attached {
        text += "ElementDataFile = LOCAL\n";
        super::common::write_atomic(path, |w| {
            w.write_all(text.as_bytes())?;
            w.write_all(&payload)
        })
    } else {
        let data_path = path.with_extension(if compress { "zraw" } else { "raw" });
        super::common::write_atomic(&data_path, |w| w.write_all(&payload))?;
        text += &format!("ElementDataFile = {}\n", display_name(&data_path));
        super::common::write_atomic(path, |w| w.write_all(text.as_bytes()))
    }
}
