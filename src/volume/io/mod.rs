//! Loading and saving volumes. One file per format; this module detects the format and dispatches to
//! it; `common.rs` holds the size limits and the shared decoding of voxel payloads (raw, gzip,
//! zlib; any endianness).
//!
//! Every failure is a [`LoadError`] that names the file and what is wrong with it. Nothing is
//! allocated for voxels before the header's dimensions have been checked against
//! [`LoadOptions::max_bytes`] and [`MAX_DIM`], and, for uncompressed data, against the file size.

pub mod common;
pub mod den;
pub mod dicom;
pub mod dicom_export;
pub mod jpeg_lossless;
pub mod metaimage;
pub mod nifti;
pub mod nrrd;
pub mod qvis;
pub mod raw;
pub mod zarr;

use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

pub(crate) use common::parse_triple;
pub use common::{
    DEFAULT_MAX_BYTES, DiskType, Encoding, Endian, ErrorKind, LoadError, LoadOptions, LoadProgress,
    MAX_DIM, RawSpec, write_atomic,
};

use super::Volume;

/// The formats this program reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Raw,
    Qvis,
    Den,
    Nrrd,
    MetaImage,
    Nifti,
    Dicom,
    Zarr,
}

impl Format {
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Raw => "raw",
            Self::Qvis => "QVIS .dat",
            Self::Den => "VolPack .den",
            Self::Nrrd => "NRRD",
            Self::MetaImage => "MetaImage",
            Self::Nifti => "NIfTI",
            Self::Dicom => "DICOM",
            Self::Zarr => "OME-Zarr",
        }
    }
}

const SUPPORTED: &str = "supported: .raw (with --dims and --type), .dat (QVIS), .den (VolPack), \
                         .nrrd/.nhdr, .mhd/.mha, .nii/.nii.gz, .hdr/.img (NIfTI or Analyze pairs), DICOM (a folder, a DICOMDIR or a .dcm file), \
                         OME-Zarr (a .zarr folder), \
                         or phantom:NAME[:SIZE]";

/// Decide the format from the extension, then from the first bytes.
pub fn detect(path: &Path, opts: &LoadOptions) -> Result<Format, LoadError> {
    if opts.raw.is_some() {
        return Ok(Format::Raw);
    }
    if zarr::applies(path) {
        return Ok(Format::Zarr);
    }
    if dicom::applies(path) {
        return Ok(Format::Dicom);
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let by_ext = [
        (".nii.gz", Format::Nifti),
        (".nii", Format::Nifti),
        (".hdr", Format::Nifti),
        (".hdr.gz", Format::Nifti),
        (".img", Format::Nifti),
        (".img.gz", Format::Nifti),
        (".nrrd", Format::Nrrd),
        (".nhdr", Format::Nrrd),
        (".mhd", Format::MetaImage),
        (".mha", Format::MetaImage),
        (".den", Format::Den),
        (".dat", Format::Qvis),
        (".raw", Format::Raw),
    ];
    if let Some(&(_, f)) = by_ext.iter().find(|(e, _)| name.ends_with(e)) {
        if f == Format::Raw {
            return Err(LoadError::new(
                path,
                ErrorKind::UnknownFormat(
                    "a raw file has no header: give its layout with --dims, --type \
                     (and --spacing, --endian, --header-bytes as needed)"
                        .into(),
                ),
            ));
        }
        return Ok(f);
    }
    // Sniff the first bytes.
    let mut head = Vec::with_capacity(512);
    File::open(path)
        .and_then(|f| f.take(512).read_to_end(&mut head))
        .map_err(|e| LoadError::io(path, e))?;
    if head.starts_with(b"NRRD000") {
        return Ok(Format::Nrrd);
    }
    if head.starts_with(b"ObjectFileName") {
        return Ok(Format::Qvis);
    }
    let text = String::from_utf8_lossy(&head);
    if text.trim_start().starts_with("ObjectType") || text.trim_start().starts_with("NDims") {
        return Ok(Format::MetaImage);
    }
    if nifti::looks_like_nifti(&head) || head.starts_with(&[0x1f, 0x8b]) {
        return Ok(Format::Nifti);
    }
    Err(LoadError::new(
        path,
        ErrorKind::UnknownFormat(format!(
            "neither the extension nor the first bytes identify the file ({SUPPORTED})"
        )),
    ))
}

/// Load a volume from a path, or a phantom from an address such as `phantom:marschner-lobb:64`.
pub fn load(source: &str, opts: &LoadOptions) -> Result<Volume, LoadError> {
    if let Some(spec) = source.strip_prefix("phantom:") {
        let path = Path::new(source);
        let p = super::phantom::parse_spec(spec)
            .map_err(|m| LoadError::new(path, ErrorKind::UnknownFormat(m)))?;
        refuse_zarr_selectors(path, "phantom", opts)?;
        if p.peak_bytes() > u128::from(opts.max_bytes) {
            return Err(LoadError::new(
                path,
                ErrorKind::TooLarge {
                    bytes: p.peak_bytes(),
                    limit: opts.max_bytes,
                },
            ));
        }
        return Ok(p.sample(source));
    }
    if zarr::is_url(source) {
        // A store over HTTP: OME-Zarr is the one format read from an address.
        let path = Path::new(source);
        if opts.raw.is_some() {
            return Err(LoadError::new(
                path,
                ErrorKind::Unsupported("--dims/--type describe a raw file, not an address".into()),
            ));
        }
        return zarr::load(path, opts);
    }
    load_path(Path::new(source), opts)
}

/// [`load`], as the workstation opens a source: an OME-Zarr store whose finest level does not
/// fit comes as its overview level and the store, for bricked ray casting
/// ([`zarr::load_overview`]).
pub fn load_with_store(
    source: &str,
    opts: &LoadOptions,
) -> Result<(Volume, Option<zarr::Store>), LoadError> {
    if !source.starts_with("phantom:") && opts.raw.is_none() && zarr::applies(Path::new(source)) {
        return zarr::load_overview(Path::new(source), opts);
    }
    Ok((load(source, opts)?, None))
}

/// `--level` and `--channel` pick a part of an OME-Zarr image; elsewhere they are refused.
fn refuse_zarr_selectors(path: &Path, what: &str, opts: &LoadOptions) -> Result<(), LoadError> {
    for (flag, set) in [
        ("--level", opts.level.is_some()),
        ("--channel", opts.channel.is_some_and(|c| c != 1)),
    ] {
        if set {
            return Err(LoadError::new(
                path,
                ErrorKind::Unsupported(format!(
                    "{flag} picks a level or channel of an OME-Zarr image; a {what} has one"
                )),
            ));
        }
    }
    Ok(())
}

/// Load a volume file.
pub fn load_path(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    if !path.exists() {
        return Err(LoadError::io(
            path,
            io::Error::from(io::ErrorKind::NotFound),
        ));
    }
    let format = detect(path, opts)?;
    if !matches!(format, Format::Nifti | Format::Zarr) && opts.timepoint.is_some_and(|t| t != 1) {
        return Err(LoadError::new(
            path,
            ErrorKind::Unsupported(format!(
                "--timepoint picks a volume of a 4D NIfTI file or OME-Zarr image; a {} file holds one volume",
                format.name()
            )),
        ));
    }
    if format != Format::Zarr {
        refuse_zarr_selectors(path, &format!("{} file", format.name()), opts)?;
    }
    match format {
        Format::Raw => match &opts.raw {
            Some(spec) => raw::load(path, spec, opts),
            None => Err(LoadError::new(
                path,
                ErrorKind::UnknownFormat("raw data needs --dims and --type".into()),
            )),
        },
        Format::Qvis => qvis::load(path, opts),
        Format::Den => den::load(path, opts),
        Format::Nrrd => nrrd::load(path, opts),
        Format::MetaImage => metaimage::load(path, opts),
        Format::Nifti => nifti::load(path, opts),
        Format::Dicom => dicom::load(path, opts),
        Format::Zarr => zarr::load(path, opts),
    }
}
