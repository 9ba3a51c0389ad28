//! Headerless raw volumes: the layout comes from the command line.

use std::io::{self, Write};
use std::path::Path;

use super::common::{
    Encoding, LoadError, LoadOptions, Payload, RawSpec, check_dims, display_name, read_payload,
};
use crate::volume::{Placement, ValueMap, Volume};

/// Load a raw file: the file size must equal `header_bytes + voxels × type size` exactly.
pub fn load(path: &Path, spec: &RawSpec, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let count = check_dims(path, spec.dims, spec.ty, opts)?;
    let placement = match spec.spacing {
        Some(s) => {
            let s = super::common::check_spacing(path, None, "--spacing", s.to_array())?;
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
        progress: opts.progress.as_deref(),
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
    super::common::write_atomic(path, |w: &mut dyn Write| w.write_all(&bytes))
}
