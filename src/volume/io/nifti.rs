//! NIfTI-1 single files (`.nii`, and `.nii.gz` gzip-compressed as a whole).
//!
//! Read from the 348-byte header: the byte order (from `sizeof_hdr`), `dim` (3D; 2D as one
//! slice; a fourth axis only of size 1), `datatype` (u8 2, i16 4, i32 8, f32 16, f64 64, i8 256,
//! u16 512, u32 768), `pixdim` with `xyzt_units` (metres and microns converted to mm),
//! `vox_offset`, `scl_slope` / `scl_inter` (kept as the volume's value map: data units are
//! `stored × slope + inter`; slope 0 means none), and the placement from the sform, else the
//! qform, else `pixdim`.

use std::fs::File;
use std::io::{self, Read, Write};
use std::path::Path;

use glam::{DMat3, DQuat, DVec3};

use super::common::{
    DiskType, Encoding, Endian, ErrorKind, LoadError, LoadOptions, Payload, check_dims,
    display_name, read_payload,
};
use crate::volume::{PatientFrame, Placement, SpacingUnit, ValueMap, Volume, VoxelType};

pub const HEADER_BYTES: usize = 348;

/// Whether the first bytes are an uncompressed NIfTI-1 header.
#[must_use]
pub fn looks_like_nifti(head: &[u8]) -> bool {
    head.len() >= HEADER_BYTES
        && (head[..4] == 348i32.to_le_bytes() || head[..4] == 348i32.to_be_bytes())
        && (&head[344..348] == b"n+1\0" || &head[344..348] == b"ni1\0")
}

struct Reader<'a> {
    h: &'a [u8; HEADER_BYTES],
    endian: Endian,
}

impl Reader<'_> {
    fn bytes<const N: usize>(&self, o: usize) -> [u8; N] {
        let mut b = [0u8; N];
        b.copy_from_slice(&self.h[o..o + N]);
        b
    }
    fn i16(&self, o: usize) -> i16 {
        match self.endian {
            Endian::Little => i16::from_le_bytes(self.bytes(o)),
            Endian::Big => i16::from_be_bytes(self.bytes(o)),
        }
    }
    fn f32(&self, o: usize) -> f32 {
        match self.endian {
            Endian::Little => f32::from_le_bytes(self.bytes(o)),
            Endian::Big => f32::from_be_bytes(self.bytes(o)),
        }
    }
    fn f64(&self, o: usize) -> f64 {
        f64::from(self.f32(o))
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

fn read_header(path: &Path, gz: bool) -> Result<[u8; HEADER_BYTES], LoadError> {
    let f = File::open(path).map_err(|e| LoadError::io(path, e))?;
    let mut r: Box<dyn Read> = if gz {
        Box::new(flate2::read::MultiGzDecoder::new(f))
    } else {
        Box::new(f)
    };
    let mut h = [0u8; HEADER_BYTES];
    r.read_exact(&mut h).map_err(|e| match e.kind() {
        io::ErrorKind::UnexpectedEof => LoadError::header(
            path,
            None,
            "sizeof_hdr",
            format!("file is shorter than the {HEADER_BYTES}-byte NIfTI-1 header"),
        ),
        io::ErrorKind::InvalidData | io::ErrorKind::InvalidInput if gz => {
            LoadError::new(path, ErrorKind::Decompress(e.to_string()))
        }
        _ => LoadError::io(path, e),
    })?;
    Ok(h)
}

#[allow(clippy::too_many_lines)]
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let gz = gzipped(path)?;
    let h = read_header(path, gz)?;
    let endian = if h[..4] == 348i32.to_le_bytes() {
        Endian::Little
    } else if h[..4] == 348i32.to_be_bytes() {
        Endian::Big
    } else {
        return Err(LoadError::header(
            path,
            None,
            "sizeof_hdr",
            "is not 348 in either byte order: not a NIfTI-1 file (NIfTI-2 is not read)",
        ));
    };
    let r = Reader { h: &h, endian };
    match &h[344..348] {
        b"n+1\0" => {}
        b"ni1\0" => {
            return Err(LoadError::new(
                path,
                ErrorKind::Unsupported(
                    "a .hdr/.img pair header (ni1); convert to a single .nii".into(),
                ),
            ));
        }
        m => {
            return Err(LoadError::header(
                path,
                None,
                "magic",
                format!("expected \"n+1\", got {:?}", String::from_utf8_lossy(m)),
            ));
        }
    }
    let dim: Vec<i16> = (0..8).map(|i| r.i16(40 + 2 * i)).collect();
    let ndim = dim[0];
    if !(1..=7).contains(&ndim) {
        return Err(LoadError::header(
            path,
            None,
            "dim[0]",
            format!("must be 1…7, got {ndim}"),
        ));
    }
    let ndim = ndim.unsigned_abs() as usize;
    let mut dims = [1usize; 3];
    for (i, d) in dims.iter_mut().enumerate().take(ndim.min(3)) {
        let n = dim[i + 1];
        if n <= 0 {
            return Err(LoadError::new(
                path,
                ErrorKind::BadDimensions(format!("dim[{}] = {n}", i + 1)),
            ));
        }
        *d = n.unsigned_abs() as usize;
    }
    if let Some(i) = (4..=ndim).find(|&i| dim[i] > 1) {
        return Err(LoadError::new(
            path,
            ErrorKind::Unsupported(format!(
                "dim[{i}] = {} (a series of volumes; one 3D volume is read)",
                dim[i]
            )),
        ));
    }
    let code = r.i16(70);
    let ty = datatype(code).map_err(|m| LoadError::new(path, ErrorKind::UnsupportedType(m)))?;
    let bitpix = r.i16(72);
    if i64::from(bitpix) != 8 * ty.size() as i64 {
        return Err(LoadError::header(
            path,
            None,
            "bitpix",
            format!(
                "{bitpix} contradicts datatype {code} ({} bits)",
                8 * ty.size()
            ),
        ));
    }
    let vox_offset = r.f64(108);
    if !vox_offset.is_finite() || vox_offset < HEADER_BYTES as f64 || vox_offset.fract() != 0.0 {
        return Err(LoadError::header(
            path,
            None,
            "vox_offset",
            format!("{vox_offset} is not a whole number ≥ 348"),
        ));
    }
    let slope = r.f64(112);
    let inter = r.f64(116);
    let value_map = if slope.is_finite() && slope != 0.0 {
        ValueMap {
            slope,
            intercept: if inter.is_finite() { inter } else { 0.0 },
        }
    } else {
        ValueMap::IDENTITY
    };
    let to_mm = match h[123] & 0x07 {
        1 => 1000.0,
        3 => 0.001,
        _ => 1.0,
    };
    let placement = placement(&r, to_mm);
    let count = check_dims(path, dims, ty, opts)?;
    let offset = vox_offset as u64;
    let data = read_payload(&Payload {
        path,
        offset: if gz { 0 } else { offset },
        encoding: if gz { Encoding::Gzip } else { Encoding::Raw },
        ty,
        endian,
        count,
        strict_end: false,
        skip: if gz { offset } else { 0 },
    })?;
    Ok(Volume::new(
        display_name(path),
        dims,
        data,
        value_map,
        placement,
    ))
}

fn placement(r: &Reader<'_>, to_mm: f64) -> Placement {
    let pixdim: Vec<f64> = (0..8).map(|i| r.f64(76 + 4 * i)).collect();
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
    let sform_code = r.i16(254);
    let qform_code = r.i16(252);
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
    if sform_code > 0 {
        let row = |o: usize| [r.f64(o), r.f64(o + 4), r.f64(o + 8), r.f64(o + 12)];
        let (x, y, z) = (row(280), row(296), row(312));
        let m = DMat3::from_cols(
            DVec3::new(x[0], y[0], z[0]),
            DVec3::new(x[1], y[1], z[1]),
            DVec3::new(x[2], y[2], z[2]),
        );
        if from_linear(m, DVec3::new(x[3], y[3], z[3]), &mut p) {
            return p;
        }
    }
    if qform_code > 0 {
        let (b, c, d) = (r.f64(256), r.f64(260), r.f64(264));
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
            let o = DVec3::new(r.f64(268), r.f64(272), r.f64(276));
            from_linear(m, o, &mut p);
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
