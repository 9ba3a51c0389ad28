//! NIfTI-1 and NIfTI-2 (`.nii`, `.nii.gz`, and `.hdr`/`.img` pairs, either half gzipped), and
//! Analyze 7.5 `.hdr`/`.img` pairs.
//!
//! Read from the header (348 bytes for NIfTI-1 and Analyze, 540 for NIfTI-2; the version and the
//! byte order come from `sizeof_hdr`): `dim` (3D; 2D as one slice; a fourth axis is a series of
//! volumes, of which [`LoadOptions::timepoint`] picks one, the first by default; axes 5–7 only of
//! size 1), `datatype` (u8 2, i16 4, i32 8, f32 16, f64 64, i8 256, u16 512, u32 768), `pixdim`
//! with `xyzt_units` (metres and microns converted to mm), `vox_offset`, `scl_slope` /
//! `scl_inter` (kept as the volume's value map: data units are `stored × slope + inter`; slope 0
//! means none), and the placement from the sform, else the qform, else `pixdim`.
//!
//! An Analyze 7.5 header (a 348-byte `.hdr` without a NIfTI magic) gives the dimensions, type and
//! spacing only: its orientation field is not standardised in practice, so the volume has no
//! patient frame, and SPM's scale factor (`funused1`) is not applied.

use std::fs::File;
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};

use glam::{DMat3, DQuat, DVec3};

use super::common::{
    DiskType, Encoding, Endian, ErrorKind, LoadError, LoadOptions, Payload, check_dims,
    display_name, read_payload,
};
use crate::volume::{PatientFrame, Placement, SpacingUnit, ValueMap, Volume, VoxelType};

/// Size of a NIfTI-1 (and Analyze 7.5) header.
pub const HEADER_BYTES: usize = 348;
/// Size of a NIfTI-2 header.
pub const HEADER2_BYTES: usize = 540;

/// Whether the first bytes are an uncompressed NIfTI-1 or NIfTI-2 header.
#[must_use]
pub fn looks_like_nifti(head: &[u8]) -> bool {
    let size =
        |n: i32| head.len() >= 4 && (head[..4] == n.to_le_bytes() || head[..4] == n.to_be_bytes());
    (size(348)
        && head.len() >= HEADER_BYTES
        && (&head[344..348] == b"n+1\0" || &head[344..348] == b"ni1\0"))
        || (size(540) && head.len() >= 12 && (&head[4..8] == b"n+2\0" || &head[4..8] == b"ni2\0"))
}

/// Which header layout a file uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Version {
    Nifti1,
    Nifti2,
    Analyze,
}

/// The header fields the reader uses, in one form for every layout.
struct Header {
    version: Version,
    /// The voxels are in a separate `.img` file.
    pair: bool,
    endian: Endian,
    dim: [i64; 8],
    datatype: i16,
    bitpix: i16,
    pixdim: [f64; 8],
    vox_offset: f64,
    slope: f64,
    inter: f64,
    xyzt_units: u8,
    qform_code: i32,
    sform_code: i32,
    quatern: [f64; 3],
    qoffset: [f64; 3],
    srow: [[f64; 4]; 3],
}

struct Reader<'a> {
    h: &'a [u8],
    endian: Endian,
}

impl Reader<'_> {
    fn bytes<const N: usize>(&self, o: usize) -> [u8; N] {
        let mut b = [0u8; N];
        b.copy_from_slice(&self.h[o..o + N]);
        if self.endian == Endian::Big {
            b.reverse();
        }
        b
    }
    fn i16(&self, o: usize) -> i16 {
        i16::from_le_bytes(self.bytes(o))
    }
    fn i32(&self, o: usize) -> i32 {
        i32::from_le_bytes(self.bytes(o))
    }
    fn i64(&self, o: usize) -> i64 {
        i64::from_le_bytes(self.bytes(o))
    }
    fn f32(&self, o: usize) -> f64 {
        f64::from(f32::from_le_bytes(self.bytes(o)))
    }
    fn f64(&self, o: usize) -> f64 {
        f64::from_le_bytes(self.bytes(o))
    }
}

impl Header {
    /// NIfTI-1 or Analyze 7.5 (348 bytes).
    fn parse1(h: &[u8], endian: Endian, path: &Path, pair_name: bool) -> Result<Self, LoadError> {
        let r = Reader { h, endian };
        let (version, pair) = match &h[344..348] {
            b"n+1\0" => (Version::Nifti1, false),
            b"ni1\0" => (Version::Nifti1, true),
            _ if pair_name => (Version::Analyze, true),
            m => {
                return Err(LoadError::header(
                    path,
                    None,
                    "magic",
                    format!("expected \"n+1\", got {:?}", String::from_utf8_lossy(m)),
                ));
            }
        };
        let analyze = version == Version::Analyze;
        let row = |o: usize| [r.f32(o), r.f32(o + 4), r.f32(o + 8), r.f32(o + 12)];
        Ok(Self {
            version,
            pair,
            endian,
            dim: std::array::from_fn(|i| i64::from(r.i16(40 + 2 * i))),
            datatype: r.i16(70),
            bitpix: r.i16(72),
            pixdim: std::array::from_fn(|i| r.f32(76 + 4 * i)),
            vox_offset: r.f32(108),
            slope: if analyze { 0.0 } else { r.f32(112) },
            inter: if analyze { 0.0 } else { r.f32(116) },
            xyzt_units: if analyze { 0 } else { h[123] },
            qform_code: if analyze { 0 } else { i32::from(r.i16(252)) },
            sform_code: if analyze { 0 } else { i32::from(r.i16(254)) },
            quatern: [r.f32(256), r.f32(260), r.f32(264)],
            qoffset: [r.f32(268), r.f32(272), r.f32(276)],
            srow: [row(280), row(296), row(312)],
        })
    }

    /// NIfTI-2 (540 bytes).
    fn parse2(h: &[u8], endian: Endian, path: &Path) -> Result<Self, LoadError> {
        let r = Reader { h, endian };
        let pair = match &h[4..12] {
            b"n+2\0\r\n\x1a\n" => false,
            b"ni2\0\r\n\x1a\n" => true,
            m => {
                return Err(LoadError::header(
                    path,
                    None,
                    "magic",
                    format!(
                        "expected \"n+2\" and the bytes \\r\\n\\x1a\\n, got {:?}",
                        String::from_utf8_lossy(m)
                    ),
                ));
            }
        };
        let row = |o: usize| [r.f64(o), r.f64(o + 8), r.f64(o + 16), r.f64(o + 24)];
        let offset = r.i64(168);
        Ok(Self {
            version: Version::Nifti2,
            pair,
            endian,
            dim: std::array::from_fn(|i| r.i64(16 + 8 * i)),
            datatype: r.i16(12),
            bitpix: r.i16(14),
            pixdim: std::array::from_fn(|i| r.f64(104 + 8 * i)),
            #[allow(clippy::cast_precision_loss)]
            vox_offset: offset as f64,
            slope: r.f64(176),
            inter: r.f64(184),
            xyzt_units: (r.i32(500) & 0xff) as u8,
            qform_code: r.i32(344),
            sform_code: r.i32(348),
            quatern: [r.f64(352), r.f64(360), r.f64(368)],
            qoffset: [r.f64(376), r.f64(384), r.f64(392)],
            srow: [row(400), row(432), row(464)],
        })
    }

    fn size(&self) -> usize {
        if self.version == Version::Nifti2 {
            HEADER2_BYTES
        } else {
            HEADER_BYTES
        }
    }
}

fn datatype(code: i16) -> Result<DiskType, String> {
    Ok(match code {
        2 => DiskType::U8,
        4 => DiskType::I16,
        8 => DiskType::I32,
        16 => DiskType::F32,
        64 => DiskType::F64,
        256 => DiskType::I8,
        512 => DiskType::U16,
        768 => DiskType::U32,
        32 => return Err("complex64 (datatype 32)".into()),
        128 => return Err("rgb24 (datatype 128)".into()),
        1024 | 1280 => return Err(format!("64-bit integer (datatype {code})")),
        c => return Err(format!("datatype code {c}")),
    })
}

fn gzipped(path: &Path) -> Result<bool, LoadError> {
    let mut magic = [0u8; 2];
    let mut f = File::open(path).map_err(|e| LoadError::io(path, e))?;
    let n = f.read(&mut magic).map_err(|e| LoadError::io(path, e))?;
    Ok(n == 2 && magic == [0x1f, 0x8b])
}

/// The lower-case name of a path, and the part before `.hdr`/`.img` (with `.gz`) when it has one.
fn pair_stem(path: &Path) -> Option<(String, &'static str)> {
    let name = path.file_name()?.to_string_lossy().into_owned();
    let lower = name.to_ascii_lowercase();
    ["hdr", "img"].into_iter().find_map(|ext| {
        [format!(".{ext}"), format!(".{ext}.gz")]
            .iter()
            .find(|e| lower.ends_with(e.as_str()))
            .map(|e| (name[..name.len() - e.len()].to_string(), ext))
    })
}

/// The other half of a `.hdr`/`.img` pair: the same stem with the other extension, in the case
/// of the given name's extension or its opposite, gzipped or not.
fn partner(path: &Path, want: &str) -> Option<PathBuf> {
    let (stem, _) = pair_stem(path)?;
    let dir = path.parent().unwrap_or(Path::new(""));
    [
        want.to_string(),
        want.to_ascii_uppercase(),
        format!("{want}.gz"),
        format!("{}.GZ", want.to_ascii_uppercase()),
    ]
    .into_iter()
    .map(|e| dir.join(format!("{stem}.{e}")))
    .find(|p| p.is_file())
}

/// Whether a path names half of a `.hdr`/`.img` pair.
#[must_use]
pub fn is_pair_name(path: &Path) -> bool {
    pair_stem(path).is_some()
}

fn read_header(path: &Path, gz: bool) -> Result<Vec<u8>, LoadError> {
    let f = File::open(path).map_err(|e| LoadError::io(path, e))?;
    let mut r: Box<dyn Read> = if gz {
        Box::new(flate2::read::MultiGzDecoder::new(f))
    } else {
        Box::new(f)
    };
    let short = |have: usize| {
        LoadError::header(
            path,
            None,
            "sizeof_hdr",
            format!(
                "file is shorter than a NIfTI header ({have} bytes; NIfTI-1 and Analyze \
                 have {HEADER_BYTES}, NIfTI-2 {HEADER2_BYTES})"
            ),
        )
    };
    let fail = |e: io::Error, have: usize| match e.kind() {
        io::ErrorKind::UnexpectedEof => short(have),
        io::ErrorKind::InvalidData | io::ErrorKind::InvalidInput if gz => {
            LoadError::new(path, ErrorKind::Decompress(e.to_string()))
        }
        _ => LoadError::io(path, e),
    };
    let mut h = vec![0u8; 4];
    r.read_exact(&mut h).map_err(|e| fail(e, 0))?;
    let size = [348i32, 540]
        .into_iter()
        .find(|n| h[..4] == n.to_le_bytes() || h[..4] == n.to_be_bytes())
        .ok_or_else(|| {
            LoadError::header(
                path,
                None,
                "sizeof_hdr",
                "is neither 348 (NIfTI-1, Analyze 7.5) nor 540 (NIfTI-2) in either byte order: \
                 not a NIfTI file",
            )
        })?;
    h.resize(size as usize, 0);
    r.read_exact(&mut h[4..]).map_err(|e| fail(e, 4))?;
    Ok(h)
}

#[allow(clippy::too_many_lines)]
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    // A pair is opened from either half; the header is the .hdr.
    let pair_ext = pair_stem(path).map(|(_, e)| e);
    let header_path = match pair_ext {
        Some("img") => partner(path, "hdr").ok_or_else(|| {
            LoadError::new(
                path,
                ErrorKind::Io(io::Error::new(
                    io::ErrorKind::NotFound,
                    "an .img file needs its .hdr beside it (same name), which is missing",
                )),
            )
        })?,
        _ => path.to_path_buf(),
    };
    let hp = header_path.as_path();
    let h = read_header(hp, gzipped(hp)?)?;
    let endian = if h[..4] == 348i32.to_le_bytes() || h[..4] == 540i32.to_le_bytes() {
        Endian::Little
    } else {
        Endian::Big
    };
    let hdr = if h.len() == HEADER2_BYTES {
        Header::parse2(&h, endian, hp)?
    } else {
        Header::parse1(&h, endian, hp, pair_ext.is_some())?
    };
    let data_path = if hdr.pair {
        if pair_ext.is_none() {
            return Err(LoadError::header(
                hp,
                None,
                "magic",
                "says the voxels are in a separate .img file (a .hdr/.img pair), but this file \
                 is not named .hdr",
            ));
        }
        partner(hp, "img").ok_or_else(|| {
            LoadError::new(
                hp,
                ErrorKind::Io(io::Error::new(
                    io::ErrorKind::NotFound,
                    "the .img file of this .hdr (same name) is missing",
                )),
            )
        })?
    } else {
        hp.to_path_buf()
    };
    let ndim = hdr.dim[0];
    if !(1..=7).contains(&ndim) {
        return Err(LoadError::header(
            hp,
            None,
            "dim[0]",
            format!("must be 1…7, got {ndim}"),
        ));
    }
    let ndim = ndim.unsigned_abs() as usize;
    let mut sizes = [1usize; 7];
    for (i, d) in sizes.iter_mut().enumerate().take(ndim) {
        let n = hdr.dim[i + 1];
        if n <= 0 {
            return Err(LoadError::new(
                hp,
                ErrorKind::BadDimensions(format!("dim[{}] = {n}", i + 1)),
            ));
        }
        *d = usize::try_from(n).unwrap_or(usize::MAX);
    }
    let dims = [sizes[0], sizes[1], sizes[2]];
    if let Some(i) = (5..=ndim).find(|&i| sizes[i - 1] > 1) {
        return Err(LoadError::new(
            hp,
            ErrorKind::Unsupported(format!(
                "dim[{i}] = {} (a field of vectors, tensors or other components at each voxel; \
                 one scalar volume is read)",
                sizes[i - 1]
            )),
        ));
    }
    let volumes = sizes[3];
    let timepoint = opts.timepoint.unwrap_or(1);
    if timepoint == 0 || timepoint > volumes {
        return Err(LoadError::new(
            hp,
            ErrorKind::Unsupported(format!(
                "volume {timepoint} was asked for (--timepoint), but the file holds {volumes} \
                 (numbered from 1)"
            )),
        ));
    }
    let code = hdr.datatype;
    let ty = datatype(code).map_err(|m| LoadError::new(hp, ErrorKind::UnsupportedType(m)))?;
    if i64::from(hdr.bitpix) != 8 * ty.size() as i64 {
        return Err(LoadError::header(
            hp,
            None,
            "bitpix",
            format!(
                "{} contradicts datatype {code} ({} bits)",
                hdr.bitpix,
                8 * ty.size()
            ),
        ));
    }
    let min_offset = if hdr.pair { 0.0 } else { hdr.size() as f64 };
    let vox_offset = hdr.vox_offset;
    if !vox_offset.is_finite() || vox_offset < min_offset || vox_offset.fract() != 0.0 {
        return Err(LoadError::header(
            hp,
            None,
            "vox_offset",
            format!("{vox_offset} is not a whole number ≥ {min_offset}"),
        ));
    }
    let value_map = if hdr.slope.is_finite() && hdr.slope != 0.0 {
        ValueMap {
            slope: hdr.slope,
            intercept: if hdr.inter.is_finite() {
                hdr.inter
            } else {
                0.0
            },
        }
    } else {
        ValueMap::IDENTITY
    };
    let to_mm = match hdr.xyzt_units & 0x07 {
        1 => 1000.0,
        3 => 0.001,
        _ => 1.0,
    };
    let placement = placement(&hdr, to_mm);
    let count = check_dims(hp, dims, ty, opts)?;
    let offset = (vox_offset as u64)
        .saturating_add(((timepoint - 1) as u64).saturating_mul(count as u64 * ty.size() as u64));
    let gz = gzipped(&data_path)?;
    let data = read_payload(&Payload {
        path: &data_path,
        offset: if gz { 0 } else { offset },
        encoding: if gz { Encoding::Gzip } else { Encoding::Raw },
        ty,
        endian: hdr.endian,
        count,
        strict_end: false,
        skip: if gz { offset } else { 0 },
        progress: opts.progress.as_deref(),
    })?;
    let mut notes = Vec::new();
    if volumes > 1 {
        notes.push(format!(
            "a series of {volumes} volumes (dim[4]); volume {timepoint} is shown \
             (--timepoint N picks another)"
        ));
    }
    if hdr.version == Version::Analyze {
        notes.push(
            "an Analyze 7.5 header: no orientation, so no patient directions; the axes are \
             the voxel axes"
                .into(),
        );
    }
    let mut name = display_name(path);
    if volumes > 1 {
        name = format!("{name} [{timepoint}/{volumes}]");
    }
    let volume = Volume::new(name, dims, data, value_map, placement);
    Ok(if notes.is_empty() {
        volume
    } else {
        volume.with_note(notes.join("; "))
    })
}

fn placement(h: &Header, to_mm: f64) -> Placement {
    let pixdim = h.pixdim;
    let mut spacing = [1.0; 3];
    let mut known = true;
    for (s, &p) in spacing.iter_mut().zip(&pixdim[1..4]) {
        if p.is_finite() && p != 0.0 {
            *s = p.abs() * to_mm;
        } else {
            known = false;
        }
    }
    let mut p = Placement {
        spacing: DVec3::from_array(spacing),
        unit: if known {
            SpacingUnit::Millimetre
        } else {
            SpacingUnit::Unspecified
        },
        ..Placement::default()
    };
    let from_linear = |m: DMat3, origin: DVec3, p: &mut Placement| {
        let lens = DVec3::new(m.x_axis.length(), m.y_axis.length(), m.z_axis.length());
        if m.determinant().abs() > 1e-12 && lens.min_element() > 0.0 && lens.is_finite() {
            p.axes = DMat3::from_cols(m.x_axis / lens.x, m.y_axis / lens.y, m.z_axis / lens.z);
            p.spacing = lens * to_mm;
            p.origin = origin * to_mm;
            p.unit = SpacingUnit::Millimetre;
            p.patient = PatientFrame::Ras;
            true
        } else {
            false
        }
    };
    if h.sform_code > 0 {
        let [x, y, z] = h.srow;
        let m = DMat3::from_cols(
            DVec3::new(x[0], y[0], z[0]),
            DVec3::new(x[1], y[1], z[1]),
            DVec3::new(x[2], y[2], z[2]),
        );
        if from_linear(m, DVec3::new(x[3], y[3], z[3]), &mut p) {
            return p;
        }
    }
    if h.qform_code > 0 {
        let [b, c, d] = h.quatern;
        let a = (1.0 - (b * b + c * c + d * d)).max(0.0).sqrt();
        let q = DQuat::from_xyzw(b, c, d, a);
        if q.is_finite() {
            let rot = DMat3::from_quat(q.normalize());
            let qfac = if pixdim[0] < 0.0 { -1.0 } else { 1.0 };
            let s = p.spacing / to_mm;
            let m = DMat3::from_cols(
                rot.x_axis * s.x,
                rot.y_axis * s.y,
                rot.z_axis * (s.z * qfac),
            );
            from_linear(m, DVec3::from_array(h.qoffset), &mut p);
        }
    }
    p
}

/// Write a NIfTI-1 file; gzip-compressed when the name ends in `.gz`. The value map is stored
/// in `scl_slope` / `scl_inter`; the placement in both the sform and the qform.
pub fn save(volume: &Volume, path: &Path) -> io::Result<()> {
    let data = volume.data();
    let (code, bitpix): (i16, i16) = match data.voxel_type() {
        VoxelType::U8 => (2, 8),
        VoxelType::I16 => (4, 16),
        VoxelType::U16 => (512, 16),
        VoxelType::F32 => (16, 32),
    };
    let [nx, ny, nz] = volume.dims();
    let dim16 = |n: usize| {
        i16::try_from(n).map_err(|_| {
            io::Error::new(
                io::ErrorKind::InvalidInput,
                "NIfTI-1 dimensions must be below 32768",
            )
        })
    };
    let mut h = vec![0u8; HEADER_BYTES + 4];
    let put = |h: &mut Vec<u8>, o: usize, b: &[u8]| h[o..o + b.len()].copy_from_slice(b);
    put(&mut h, 0, &348i32.to_le_bytes());
    put(&mut h, 38, b"r");
    for (i, v) in [3, dim16(nx)?, dim16(ny)?, dim16(nz)?, 1, 1, 1, 1]
        .iter()
        .enumerate()
    {
        put(&mut h, 40 + 2 * i, &v.to_le_bytes());
    }
    put(&mut h, 70, &code.to_le_bytes());
    put(&mut h, 72, &bitpix.to_le_bytes());
    // NIfTI's world is RAS: a grid placed in LPS is converted; one in no patient frame is
    // written as it is (and read back as RAS).
    let placement = volume.placement();
    let p = &placement.in_frame(PatientFrame::Ras).unwrap_or(*placement);
    // qform: a rotation and qfac = ±1.
    let mut rot = p.axes;
    let qfac: f32 = if rot.determinant() < 0.0 {
        rot.z_axis = -rot.z_axis;
        -1.0
    } else {
        1.0
    };
    let q = DQuat::from_mat3(&rot).normalize();
    let q = if q.w < 0.0 { -q } else { q };
    let pixdim = [
        qfac,
        p.spacing.x as f32,
        p.spacing.y as f32,
        p.spacing.z as f32,
        1.0,
        1.0,
        1.0,
        1.0,
    ];
    for (i, v) in pixdim.iter().enumerate() {
        put(&mut h, 76 + 4 * i, &v.to_le_bytes());
    }
    put(&mut h, 108, &352f32.to_le_bytes());
    let map = volume.value_map();
    put(&mut h, 112, &(map.slope as f32).to_le_bytes());
    put(&mut h, 116, &(map.intercept as f32).to_le_bytes());
    h[123] = 2; // millimetres
    put(&mut h, 148, b"voxview");
    put(&mut h, 252, &2i16.to_le_bytes());
    put(&mut h, 254, &2i16.to_le_bytes());
    for (o, v) in [
        (256, q.x),
        (260, q.y),
        (264, q.z),
        (268, p.origin.x),
        (272, p.origin.y),
        (276, p.origin.z),
    ] {
        put(&mut h, o, &(v as f32).to_le_bytes());
    }
    let linear = p.axes * DMat3::from_diagonal(p.spacing);
    for (row, o) in [280usize, 296, 312].into_iter().enumerate() {
        let vals = [
            linear.x_axis[row],
            linear.y_axis[row],
            linear.z_axis[row],
            p.origin[row],
        ];
        for (k, v) in vals.iter().enumerate() {
            put(&mut h, o + 4 * k, &(*v as f32).to_le_bytes());
        }
    }
    put(&mut h, 344, b"n+1\0");
    let payload = data.to_le_bytes();
    let gz = path
        .file_name()
        .is_some_and(|n| n.to_string_lossy().to_ascii_lowercase().ends_with(".gz"));
    super::common::write_atomic(path, |w| {
        if gz {
            let mut enc = flate2::write::GzEncoder::new(w, flate2::Compression::fast());
            enc.write_all(&h)?;
            enc.write_all(&payload)?;
            enc.finish()?;
            Ok(())
        } else {
            w.write_all(&h)?;
            w.write_all(&payload)
        }
    })
}
