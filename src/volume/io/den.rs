//! VolPack density files (`.den`), as shipped with VolPack's examples (`brainsmall.den`).
//!
//! A 62-byte header, then raw u8 voxels, x fastest:
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0 | i16 | version |
//! | 2 | 8 × i16[3] | orig min/max/len, extr min/max/len, map min/max |
//! | 50 | i16[3] | map_len: the dimensions x, y, z |
//! | 56 | i16 | map_warps |
//! | 58 | i32 | map_length: the voxel count |
//!
//! The byte order is the writer's; the header is read little-endian first and big-endian if the
//! voxel count only agrees that way. The format stores no spacing (1 × 1 × 1 is assumed).

use std::fs::File;
use std::io::{self, Read, Write};
use std::path::Path;

use super::common::{
    DiskType, Encoding, Endian, LoadError, LoadOptions, Payload, check_dims, display_name,
    read_payload,
};
use crate::volume::{Placement, ValueMap, Volume, VoxelData};

pub const HEADER_BYTES: usize = 62;

fn dims_from(h: &[u8; HEADER_BYTES], endian: Endian) -> ([i64; 3], i64) {
    let i16_at = |o: usize| {
        let b = [h[o], h[o + 1]];
        i64::from(match endian {
            Endian::Little => i16::from_le_bytes(b),
            Endian::Big => i16::from_be_bytes(b),
        })
    };
    let b = [h[58], h[59], h[60], h[61]];
    let length = i64::from(match endian {
        Endian::Little => i32::from_le_bytes(b),
        Endian::Big => i32::from_be_bytes(b),
    });
    ([i16_at(50), i16_at(52), i16_at(54)], length)
}

pub fn load(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let mut f = File::open(path).map_err(|e| LoadError::io(path, e))?;
    let mut h = [0u8; HEADER_BYTES];
    f.read_exact(&mut h).map_err(|e| {
        if e.kind() == io::ErrorKind::UnexpectedEof {
            LoadError::header(
                path,
                None,
                "header",
                format!("file is shorter than the {HEADER_BYTES}-byte .den header"),
            )
        } else {
            LoadError::io(path, e)
        }
    })?;
    let consistent =
        |(d, len): ([i64; 3], i64)| d.iter().all(|&n| n > 0) && d.iter().product::<i64>() == len;
    let le = dims_from(&h, Endian::Little);
    let be = dims_from(&h, Endian::Big);
    let (d, _) = if consistent(le) {
        le
    } else if consistent(be) {
        be
    } else {
        return Err(LoadError::header(
            path,
            None,
            "map_len",
            format!(
                "dimensions {:?} do not multiply to the stored voxel count {} (in either byte order)",
                le.0, le.1
            ),
        ));
    };
    let dims = d.map(|n| usize::try_from(n).unwrap_or(0));
    let count = check_dims(path, dims, DiskType::U8, opts)?;
    let data = read_payload(&Payload {
        path,
        offset: HEADER_BYTES as u64,
        encoding: Encoding::Raw,
        ty: DiskType::U8,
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

/// Write a u8 volume as a little-endian `.den` file.
pub fn save(volume: &Volume, path: &Path) -> io::Result<()> {
    let VoxelData::U8(v) = volume.data() else {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            ".den holds only u8 voxels",
        ));
    };
    let dims = volume.dims();
    let mut d = [0i16; 3];
    for (o, &n) in d.iter_mut().zip(dims.iter()) {
        *o = i16::try_from(n).map_err(|_| {
            io::Error::new(
                io::ErrorKind::InvalidInput,
                ".den dimensions must be below 32768",
            )
        })?;
    }
    let length = i32::try_from(v.len())
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "too many voxels for .den"))?;
    let mut h = Vec::with_capacity(HEADER_BYTES);
    h.extend_from_slice(&1i16.to_le_bytes());
    // orig, extr: min 0, max len-1, len; map min/max likewise.
    for _ in 0..2 {
        for &n in &d {
            h.extend_from_slice(&0i16.to_le_bytes());
            let _ = n;
        }
        for &n in &d {
            h.extend_from_slice(&(n - 1).to_le_bytes());
        }
        for &n in &d {
            h.extend_from_slice(&n.to_le_bytes());
        }
    }
    for _ in 0..3 {
        h.extend_from_slice(&0i16.to_le_bytes());
    }
    for &n in &d {
        h.extend_from_slice(&(n - 1).to_le_bytes());
    }
    for &n in &d {
        h.extend_from_slice(&n.to_le_bytes());
    }
    h.extend_from_slice(&0i16.to_le_bytes());
    h.extend_from_slice(&length.to_le_bytes());
    debug_assert_eq!(h.len(), HEADER_BYTES);
    super::common::write_atomic(path, |w: &mut dyn Write| {
        w.write_all(&h)?;
        w.write_all(v)
    })
}

/// Whether the first bytes of a file could be a `.den` header with this file length.
#[must_use]
pub fn matches(head: &[u8], len: u64) -> bool {
    let Ok(h) = <[u8; HEADER_BYTES]>::try_from(head.get(..HEADER_BYTES).unwrap_or(&[])) else {
        return false;
    };
    [Endian::Little, Endian::Big].into_iter().any(|e| {
        let (d, n) = dims_from(&h, e);
        d.iter().all(|&x| x > 0)
            && d.iter().product::<i64>() == n
            && n as u64 + HEADER_BYTES as u64 == len
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_62_bytes_and_dims_at_50() {
        let v = Volume::new(
            "t",
            [3, 4, 5],
            VoxelData::U8((0..60).collect()),
            ValueMap::IDENTITY,
            Placement::default(),
        );
        let dir = std::env::temp_dir().join(format!("vv-den-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_default();
        let p = dir.join("t.den");
        save(&v, &p).expect("save");
        let bytes = std::fs::read(&p).expect("read");
        assert_eq!(bytes.len(), 62 + 60);
        assert_eq!(i16::from_le_bytes([bytes[50], bytes[51]]), 3);
        assert_eq!(i16::from_le_bytes([bytes[54], bytes[55]]), 5);
        assert!(matches(&bytes, bytes.len() as u64));
        let back = load(&p, &LoadOptions::default()).expect("load");
        assert_eq!(back.data(), v.data());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
