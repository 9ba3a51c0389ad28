//! Headerless raw volumes: the layout comes from the command line.

use std::io::{self, Write};
use std::path::Path;

use glam::DVec3;

use super::{
    DiskType, Encoding, Endian, LoadError, LoadOptions, Payload, check_dims, display_name,
    read_payload,
};
use crate::volume::{Dims, Placement, ValueMap, Volume};

/// The layout of a raw file.
#[derive(Debug, Clone, PartialEq)]
pub struct RawSpec {
    pub dims: Dims,
    pub ty: DiskType,
    pub endian: Endian,
    /// Voxel spacing in mm; `None` for unknown (1 × 1 × 1 assumed).
    pub spacing: Option<DVec3>,
    /// Bytes to skip before the voxels.
    pub header_bytes: u64,
}

impl RawSpec {
    /// Parse a type name for raw files: `u8`, `i8`, `u16`, `i16`, `u32`, `i32`, `f32`, `f64`.
    #[must_use]
    pub fn parse_type(s: &str) -> Option<DiskType> {
        Some(match s.trim().to_ascii_lowercase().as_str() {
            "u8" | "uint8" | "uchar" => DiskType::U8,
            "i8" | "int8" | "char" => DiskType::I8,
            "u16" | "uint16" | "ushort" => DiskType::U16,
            "i16" | "int16" | "short" => DiskType::I16,
            "u32" | "uint32" | "uint" => DiskType::U32,
            "i32" | "int32" | "int" => DiskType::I32,
            "f32" | "float32" | "float" => DiskType::F32,
            "f64" | "float64" | "double" => DiskType::F64,
            _ => return None,
        })
    }
}

/// Load a raw file: the file size must equal `header_bytes + voxels × type size` exactly.
pub fn load(path: &Path, spec: &RawSpec, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let count = check_dims(path, spec.dims, spec.ty, opts)?;
    let placement = match spec.spacing {
        Some(s) => {
            let s = super::check_spacing(path, None, "--spacing", s.to_array())?;
            Placement::with_spacing(s)
        }
        None => Placement::default(),
    };
    let data = read_payload(&Payload {
        path,
        offset: spec.header_bytes,
        encoding: Encoding::Raw,
        ty: spec.ty,
        endian: spec.endian,
        count,
        strict_end: true,
        skip: 0,
    })?;
    Ok(Volume::new(
        display_name(path),
        spec.dims,
        data,
        ValueMap::IDENTITY,
        placement,
    ))
}

/// Write the stored voxels as little-endian raw bytes, x fastest.
pub fn save(volume: &Volume, path: &Path) -> io::Result<()> {
    let bytes = volume.data().to_le_bytes();
    super::write_atomic(path, |w: &mut dyn Write| w.write_all(&bytes))
}
