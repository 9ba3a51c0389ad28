//! NRRD (`.nrrd` with the data attached after a blank line, `.nhdr` with a `data file`).
//!
//! Read: `type` (8-, 16-, 32-bit integers, float, double), `dimension` 3 (or 2 as one slice, or 4
//! with a first axis of size 1), `sizes`, `endian`, `encoding` raw / gzip / ascii, `spacings` or
//! `space directions` (+ `space origin`), `data file` relative to the header, `byte skip` (-1: the
//! data ends the file), `line skip`. `spacings` together with `space directions` is a contradiction
//! and refused, as the NRRD specification says.

use std::fs::File;
use std::io::{self, BufRead, BufReader, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use glam::{DMat3, DVec3};

use super::common::{
    DiskType, Encoding, Endian, ErrorKind, LoadError, LoadOptions, Payload, check_dims,
    display_name, read_payload,
};
use crate::volume::{PatientFrame, Placement, SpacingUnit, ValueMap, Volume, VoxelData, VoxelType};

/// Largest header we read.
const MAX_HEADER: u64 = 1 << 20;

#[derive(Debug, Default)]
struct Header {
    ty: Option<DiskType>,
    dimension: Option<usize>,
    sizes: Option<Vec<usize>>,
    endian: Option<Endian>,
    encoding: Option<NrrdEncoding>,
    spacings: Option<Vec<Option<f64>>>,
    directions: Option<Vec<Option<DVec3>>>,
    origin: Option<DVec3>,
    /// `space`, lower-case.
    space: Option<String>,
    data_file: Option<PathBuf>,
    byte_skip: i64,
    line_skip: u64,
    /// Byte offset just after the header's blank line (attached data).
    data_start: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum NrrdEncoding {
    Raw,
    Gzip,
    Ascii,
}

fn parse_type(s: &str) -> Option<DiskType> {
    Some(match s {
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => DiskType::U8,
        "signed char" | "int8" | "int8_t" => DiskType::I8,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => {
            DiskType::I16
        }
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => DiskType::U16,
        "int" | "signed int" | "int32" | "int32_t" => DiskType::I32,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => DiskType::U32,
        "float" => DiskType::F32,
        "double" => DiskType::F64,
        _ => return None,
    })
}

fn parse_vector(s: &str) -> Option<DVec3> {
    let inner = s.trim().strip_prefix('(')?.strip_suffix(')')?;
    let v: Vec<f64> = inner
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .ok()?;
    let v: [f64; 3] = v.try_into().ok()?;
    v.iter()
        .all(|x| x.is_finite())
        .then(|| DVec3::from_array(v))
}

/// Split `(a,b,c) none (d,e,f)` into its items.
fn split_vectors(s: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut rest = s.trim();
    while !rest.is_empty() {
        if rest.starts_with('(') {
            let end = rest.find(')').map_or(rest.len(), |i| i + 1);
            out.push(&rest[..end]);
            rest = rest[end..].trim_start();
        } else {
            let end = rest.find(char::is_whitespace).unwrap_or(rest.len());
            out.push(&rest[..end]);
            rest = rest[end..].trim_start();
        }
    }
    out
}

fn parse_header(path: &Path) -> Result<Header, LoadError> {
    let mut lines = super::common::HeaderLines::open(path, MAX_HEADER)?;
    let mut h = Header::default();
    while let Some(text) = lines.next_line()? {
        let (line_no, offset) = (lines.line_no, lines.offset);
        if line_no == 1 {
            if !text.starts_with("NRRD000") {
                return Err(LoadError::header(
                    path,
                    Some(1),
                    "magic",
                    "the first line must be NRRD0001 … NRRD0005",
                ));
            }
            continue;
        }
        if text.is_empty() {
            // A blank line ends the header; attached data follows.
            h.data_start = offset;
            return Ok(h);
        }
        if text.starts_with('#') {
            continue;
        }
        if text.contains(":=") {
            continue; // key/value pair: not needed here
        }
        let Some((field, value)) = text.split_once(": ") else {
            return Err(LoadError::header(
                path,
                Some(line_no),
                &text,
                "expected 'field: value'",
            ));
        };
        let field = field.trim();
        let value = value.trim();
        let bad = |m: String| LoadError::header(path, Some(line_no), field, m);
        match field {
            "type" => {
                h.ty = Some(parse_type(value).ok_or_else(|| {
                    LoadError::new(
                        path,
                        ErrorKind::UnsupportedType(format!("{value} (line {line_no})")),
                    )
                })?);
            }
            "dimension" => {
                h.dimension = Some(
                    value
                        .parse()
                        .map_err(|_| bad(format!("expected an integer, got '{value}'")))?,
                );
            }
            "sizes" => {
                let s: Vec<i64> = value
                    .split_whitespace()
                    .map(str::parse)
                    .collect::<Result<_, _>>()
                    .map_err(|_| bad(format!("expected integers, got '{value}'")))?;
                if let Some(&n) = s.iter().find(|&&n| n <= 0) {
                    return Err(LoadError::new(
                        path,
                        ErrorKind::BadDimensions(format!("line {line_no}: size {n} in '{value}'")),
                    ));
                }
                h.sizes = Some(
                    s.iter()
                        .map(|&n| usize::try_from(n).unwrap_or(usize::MAX))
                        .collect(),
                );
            }
            "endian" => {
                h.endian = Some(match value {
                    "little" => Endian::Little,
                    "big" => Endian::Big,
                    _ => return Err(bad(format!("expected little or big, got '{value}'"))),
                });
            }
            "encoding" => {
                h.encoding = Some(match value {
                    "raw" => NrrdEncoding::Raw,
                    "gzip" | "gz" => NrrdEncoding::Gzip,
                    "ascii" | "text" | "txt" => NrrdEncoding::Ascii,
                    "bzip2" | "bz2" | "hex" | "zrl" => {
                        return Err(LoadError::new(
                            path,
                            ErrorKind::Unsupported(format!(
                                "line {line_no}: encoding '{value}' (raw, gzip and ascii are read)"
                            )),
                        ));
                    }
                    _ => return Err(bad(format!("unknown encoding '{value}'"))),
                });
            }
            "spacings" => {
                let s = value
                    .split_whitespace()
                    .map(|p| {
                        if p.eq_ignore_ascii_case("nan") {
                            Ok(None)
                        } else {
                            p.parse::<f64>().map(Some)
                        }
                    })
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|_| bad(format!("expected numbers, got '{value}'")))?;
                h.spacings = Some(s);
            }
            "space directions" => {
                let dirs = split_vectors(value)
                    .into_iter()
                    .map(|item| {
                        if item == "none" {
                            Ok(None)
                        } else {
                            parse_vector(item).map(Some).ok_or_else(|| {
                                bad(format!("expected (x,y,z) or none, got '{item}'"))
                            })
                        }
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                h.directions = Some(dirs);
            }
            "space origin" => {
                h.origin = Some(
                    parse_vector(value)
                        .ok_or_else(|| bad(format!("expected (x,y,z), got '{value}'")))?,
                );
            }
            "data file" | "datafile" => {
                if value.starts_with("LIST") || value.split_whitespace().count() > 1 {
                    return Err(LoadError::new(
                        path,
                        ErrorKind::Unsupported(format!(
                            "line {line_no}: multi-file 'data file: {value}' (one data file is read)"
                        )),
                    ));
                }
                h.data_file = Some(PathBuf::from(value));
            }
            "byte skip" | "byteskip" => {
                h.byte_skip = value
                    .parse()
                    .ok()
                    .filter(|&v: &i64| v >= -1)
                    .ok_or_else(|| bad(format!("expected an integer ≥ -1, got '{value}'")))?;
            }
            "line skip" | "lineskip" => {
                h.line_skip = value
                    .parse()
                    .map_err(|_| bad(format!("expected a non-negative integer, got '{value}'")))?;
            }
            "space" => h.space = Some(value.trim().to_ascii_lowercase()),
            _ => {} // content, kinds, units, centers, ...: not needed to load
        }
    }
    let offset = lines.offset;
    if h.data_file.is_none() {
        return Err(LoadError::header(
            path,
            None,
            "data file",
            "no blank line ends the header and no 'data file' is named: the data is missing",
        ));
    }
    h.data_start = offset;
    Ok(h)
}

pub fn load(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let h = parse_header(path)?;
    let ty =
        h.ty.ok_or_else(|| LoadError::header(path, None, "type", "missing"))?;
    let dimension = h
        .dimension
        .ok_or_else(|| LoadError::header(path, None, "dimension", "missing"))?;
    let sizes = h
        .sizes
        .clone()
        .ok_or_else(|| LoadError::header(path, None, "sizes", "missing"))?;
    if sizes.len() != dimension {
        return Err(LoadError::header(
            path,
            None,
            "sizes",
            format!("{} sizes for dimension {dimension}", sizes.len()),
        ));
    }
    // Map axes to x, y, z: 2D is one slice; 4D must have a first (channel) axis of size 1.
    let spatial: Vec<usize> = match dimension {
        3 => vec![0, 1, 2],
        2 => vec![0, 1],
        4 if sizes[0] == 1 => vec![1, 2, 3],
        4 => {
            return Err(LoadError::new(
                path,
                ErrorKind::Unsupported(format!(
                    "{}-component voxels (sizes {sizes:?}): scalar volumes only",
                    sizes[0]
                )),
            ));
        }
        d => {
            return Err(LoadError::new(
                path,
                ErrorKind::Unsupported(format!(
                    "dimension {d} (2, 3, or 4 with a first axis of size 1)"
                )),
            ));
        }
    };
    let mut dims = [1usize; 3];
    for (d, &a) in dims.iter_mut().zip(&spatial) {
        *d = sizes[a];
    }
    let encoding = h
        .encoding
        .ok_or_else(|| LoadError::header(path, None, "encoding", "missing"))?;
    let endian = match (h.endian, ty.size(), encoding) {
        (Some(e), _, _) => e,
        (None, 1, _) | (None, _, NrrdEncoding::Ascii) => Endian::Little,
        (None, _, _) => {
            return Err(LoadError::header(
                path,
                None,
                "endian",
                "missing (needed for multi-byte types)",
            ));
        }
    };
    let placement = placement(path, &h, &spatial, dimension)?;
    let count = check_dims(path, dims, ty, opts)?;

    let data_path = match &h.data_file {
        Some(f) if f.is_absolute() => f.clone(),
        Some(f) => path.parent().unwrap_or(Path::new("")).join(f),
        None => path.to_path_buf(),
    };
    let base = if h.data_file.is_some() {
        0
    } else {
        h.data_start
    };
    let offset = skip_lines(&data_path, base, h.line_skip)?;
    let data = match encoding {
        NrrdEncoding::Ascii => read_ascii(&data_path, offset, ty, count)?,
        NrrdEncoding::Raw | NrrdEncoding::Gzip => {
            let encoding = if encoding == NrrdEncoding::Raw {
                Encoding::Raw
            } else {
                Encoding::Gzip
            };
            let bytes = count as u64 * ty.size() as u64;
            let (offset, strict_end) = match h.byte_skip {
                -1 if encoding == Encoding::Raw => {
                    let len = std::fs::metadata(&data_path)
                        .map_err(|e| LoadError::io(&data_path, e))?
                        .len();
                    (len.saturating_sub(bytes).max(offset), false)
                }
                -1 => {
                    return Err(LoadError::header(
                        path,
                        None,
                        "byte skip",
                        "-1 is only allowed with raw encoding",
                    ));
                }
                skip => (
                    offset + skip.unsigned_abs(),
                    h.data_file.is_some() || encoding == Encoding::Gzip,
                ),
            };
            read_payload(&Payload {
                path: &data_path,
                offset,
                encoding,
                ty,
                endian,
                count,
                strict_end,
                skip: 0,
                progress: opts.progress.as_deref(),
            })?
        }
    };
    Ok(Volume::new(
        display_name(path),
        dims,
        data,
        ValueMap::IDENTITY,
        placement,
    ))
}

fn placement(
    path: &Path,
    h: &Header,
    spatial: &[usize],
    dimension: usize,
) -> Result<Placement, LoadError> {
    let mut p = Placement::default();
    if h.spacings.is_some() && h.directions.is_some() {
        return Err(LoadError::header(
            path,
            None,
            "spacings",
            "given together with 'space directions': the header contradicts itself",
        ));
    }
    if let Some(s) = &h.spacings {
        if s.len() != dimension {
            return Err(LoadError::header(
                path,
                None,
                "spacings",
                format!("{} values for dimension {dimension}", s.len()),
            ));
        }
        let mut sp = [1.0; 3];
        for (o, &a) in sp.iter_mut().zip(spatial) {
            match s[a] {
                Some(v) if v.is_finite() && v > 0.0 => *o = v,
                Some(v) => {
                    return Err(LoadError::header(
                        path,
                        None,
                        "spacings",
                        format!("spacing {v} must be finite and positive"),
                    ));
                }
                None => {
                    return Err(LoadError::header(
                        path,
                        None,
                        "spacings",
                        "a spatial axis has spacing nan",
                    ));
                }
            }
        }
        p.spacing = DVec3::from_array(sp);
        p.unit = SpacingUnit::Millimetre;
    }
    if let Some(d) = &h.directions {
        if d.len() != dimension {
            return Err(LoadError::header(
                path,
                None,
                "space directions",
                format!("{} entries for dimension {dimension}", d.len()),
            ));
        }
        let mut cols = [DVec3::X, DVec3::Y, DVec3::Z];
        let mut sp = [1.0; 3];
        for (i, &a) in spatial.iter().enumerate() {
            let v = d[a].ok_or_else(|| {
                LoadError::header(
                    path,
                    None,
                    "space directions",
                    format!("spatial axis {a} has direction 'none'"),
                )
            })?;
            let len = v.length();
            if len <= 0.0 || !len.is_finite() {
                return Err(LoadError::header(
                    path,
                    None,
                    "space directions",
                    format!("axis {a} has a zero direction vector"),
                ));
            }
            sp[i] = len;
            cols[i] = v / len;
        }
        if spatial.len() == 2 {
            cols[2] = cols[0].cross(cols[1]).normalize_or(DVec3::Z);
        }
        let axes = DMat3::from_cols(cols[0], cols[1], cols[2]);
        if axes.determinant().abs() < 1e-6 {
            return Err(LoadError::header(
                path,
                None,
                "space directions",
                "the axis directions are linearly dependent",
            ));
        }
        p.axes = axes;
        p.spacing = DVec3::from_array(sp);
        p.unit = SpacingUnit::Millimetre;
    }
    if let Some(o) = h.origin {
        p.origin = o;
    }
    // The anatomical spaces; others (scanner-xyz, 3D-right-handed, …) place the grid in no
    // patient frame.
    p.patient = match h.space.as_deref() {
        Some("left-posterior-superior" | "lps") => PatientFrame::Lps,
        Some("right-anterior-superior" | "ras") => PatientFrame::Ras,
        Some("left-anterior-superior" | "las") => {
            // LAS to LPS: y negated.
            let flip = DMat3::from_diagonal(DVec3::new(1.0, -1.0, 1.0));
            p.axes = flip * p.axes;
            p.origin = flip * p.origin;
            PatientFrame::Lps
        }
        _ => PatientFrame::Unknown,
    };
    Ok(p)
}

/// Offset after skipping `lines` newline-terminated lines from `base`.
fn skip_lines(path: &Path, base: u64, lines: u64) -> Result<u64, LoadError> {
    if lines == 0 {
        return Ok(base);
    }
    let mut f = File::open(path).map_err(|e| LoadError::io(path, e))?;
    f.seek(SeekFrom::Start(base))
        .map_err(|e| LoadError::io(path, e))?;
    let mut r = BufReader::new(f);
    let mut offset = base;
    let mut buf = Vec::new();
    for _ in 0..lines {
        buf.clear();
        let n = r
            .read_until(b'\n', &mut buf)
            .map_err(|e| LoadError::io(path, e))?;
        if n == 0 {
            return Err(LoadError::header(
                path,
                None,
                "line skip",
                "the file ends before the lines to skip",
            ));
        }
        offset += n as u64;
    }
    Ok(offset)
}

fn read_ascii(
    path: &Path,
    offset: u64,
    ty: DiskType,
    count: usize,
) -> Result<VoxelData, LoadError> {
    let mut f = File::open(path).map_err(|e| LoadError::io(path, e))?;
    f.seek(SeekFrom::Start(offset))
        .map_err(|e| LoadError::io(path, e))?;
    let mut text = String::new();
    // At most ~32 characters a value.
    f.take(count as u64 * 32 + 1024)
        .read_to_string(&mut text)
        .map_err(|e| LoadError::io(path, e))?;
    let mut values = Vec::with_capacity(count);
    for tok in text
        .split(|c: char| c.is_whitespace() || c == ',')
        .filter(|t| !t.is_empty())
    {
        if values.len() == count {
            return Err(LoadError::new(
                path,
                ErrorKind::TrailingData {
                    expected: count as u64,
                },
            ));
        }
        let v: f64 = tok.parse().map_err(|_| {
            LoadError::header(path, None, "data", format!("'{tok}' is not a number"))
        })?;
        values.push(v);
    }
    if values.len() < count {
        return Err(LoadError::new(
            path,
            ErrorKind::Truncated {
                expected: count as u64,
                found: values.len() as u64,
            },
        ));
    }
    // Integers out of their type's range are an error rather than silently clamped.
    let out_of_range = |v: f64, lo: f64, hi: f64| v.fract() != 0.0 || v < lo || v > hi;
    let check = |lo: f64, hi: f64| -> Result<(), LoadError> {
        match values.iter().find(|&&v| out_of_range(v, lo, hi)) {
            Some(v) => Err(LoadError::header(
                path,
                None,
                "data",
                format!("value {v} does not fit the header's type"),
            )),
            None => Ok(()),
        }
    };
    Ok(match ty.voxel_type() {
        VoxelType::U8 => {
            check(0.0, 255.0)?;
            VoxelData::U8(values.iter().map(|&v| v as u8).collect())
        }
        VoxelType::U16 => {
            check(0.0, 65535.0)?;
            VoxelData::U16(values.iter().map(|&v| v as u16).collect())
        }
        VoxelType::I16 => {
            check(-32768.0, 32767.0)?;
            VoxelData::I16(values.iter().map(|&v| v as i16).collect())
        }
        VoxelType::F32 => VoxelData::F32(values.iter().map(|&v| v as f32).collect()),
    })
}

fn type_name(t: VoxelType) -> &'static str {
    match t {
        VoxelType::U8 => "uint8",
        VoxelType::U16 => "uint16",
        VoxelType::I16 => "int16",
        VoxelType::F32 => "float",
    }
}

/// The header text for a volume (without the final blank line or `data file`).
fn header_text(volume: &Volume, data: &VoxelData, encoding: &str) -> String {
    let [x, y, z] = volume.dims();
    let p = volume.placement();
    let mut s = format!(
        "NRRD0004\n# written by voxview\ntype: {}\ndimension: 3\nsizes: {x} {y} {z}\nendian: little\nencoding: {encoding}\n",
        type_name(data.voxel_type())
    );
    if p.axes == DMat3::IDENTITY && p.origin == DVec3::ZERO && p.patient == PatientFrame::Unknown {
        if p.unit != SpacingUnit::Unspecified {
            s += &format!(
                "spacings: {} {} {}\n",
                p.spacing.x, p.spacing.y, p.spacing.z
            );
        }
    } else {
        let v = |c: DVec3| format!("({},{},{})", c.x, c.y, c.z);
        let linear = p.axes * DMat3::from_diagonal(p.spacing);
        s += &format!(
            "space: {}\nspace directions: {} {} {}\nspace origin: {}\n",
            match p.patient {
                PatientFrame::Lps => "left-posterior-superior",
                PatientFrame::Ras => "right-anterior-superior",
                PatientFrame::Unknown => "3D-right-handed",
            },
            v(linear.x_axis),
            v(linear.y_axis),
            v(linear.z_axis),
            v(p.origin)
        );
    }
    s
}

fn payload_bytes(data: &VoxelData, gzip: bool) -> io::Result<Vec<u8>> {
    let raw = data.to_le_bytes();
    if !gzip {
        return Ok(raw);
    }
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    enc.write_all(&raw)?;
    enc.finish()
}

/// Write an attached `.nrrd` (raw or gzip). Scaled data is written in data units as float.
pub fn save(volume: &Volume, path: &Path, gzip: bool) -> io::Result<()> {
    let data = super::common::data_in_units(volume);
    let mut text = header_text(volume, &data, if gzip { "gzip" } else { "raw" });
    text.push('\n');
    let payload = payload_bytes(&data, gzip)?;
    super::common::write_atomic(path, |w| {
        w.write_all(text.as_bytes())?;
        w.write_all(&payload)
    })
}

/// Write a detached header `nhdr` and its data file `data` (raw or gzip). The header names the
/// data file relative to itself when they share a folder.
pub fn save_detached(volume: &Volume, nhdr: &Path, data_path: &Path, gzip: bool) -> io::Result<()> {
    let data = super::common::data_in_units(volume);
    let payload = payload_bytes(&data, gzip)?;
    super::common::write_atomic(data_path, |w| w.write_all(&payload))?;
    let name = if data_path.parent() == nhdr.parent() {
        display_name(data_path)
    } else {
        data_path.display().to_string()
    };
    let text = format!(
        "{}data file: {name}\n",
        header_text(volume, &data, if gzip { "gzip" } else { "raw" })
    );
    super::common::write_atomic(nhdr, |w| w.write_all(text.as_bytes()))
}
