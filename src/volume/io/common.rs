//! What every format's reader and writer shares: the load options and size limits, the errors,
//! the on-disk types, the payload decoder (raw, gzip, zlib; any endianness), header lines, the
//! layout of raw files, atomic writes.

use std::fmt;
use std::fs::File;
use std::io::{self, BufReader, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use glam::DVec3;

use crate::volume::{Dims, Volume, VoxelData, VoxelType};

/// Largest accepted size of one axis.
pub const MAX_DIM: usize = 16_384;

pub use crate::volume::DEFAULT_MAX_BYTES;

/// Options for [`load`].
#[derive(Debug, Clone)]
pub struct LoadOptions {
    /// Refuse volumes whose voxels would take more than this many bytes in memory.
    pub max_bytes: u64,
    /// Read the file as headerless raw data with this layout (required for `.raw` files).
    pub raw: Option<RawSpec>,
    /// DICOM: which series of a folder to load (`N`, 1-based as `info` lists them, or a Series
    /// Instance UID); needed when a folder holds more than one.
    pub series: Option<String>,
    /// 4D files (NIfTI): which volume of the series to load, from 1; the first when `None`.
    pub timepoint: Option<usize>,
    /// OME-Zarr: which resolution level to read (0 the finest); the finest that fits
    /// `max_bytes` when `None`.
    pub level: Option<usize>,
    /// OME-Zarr: which channel to read, from 1; the first when `None`.
    pub channel: Option<usize>,
    /// Where the load reports how far it is, and is asked to stop ([`LoadProgress::cancel`]).
    pub progress: Option<Arc<LoadProgress>>,
}

/// How far a load is, shared between the loading thread and whoever shows it. Loaders count
/// what they have read (decoded bytes of a payload, DICOM objects, OME-Zarr slabs) against what
/// they will read; a cancelled load stops at its next count with [`ErrorKind::Cancelled`] and
/// returns nothing.
#[derive(Debug, Default)]
pub struct LoadProgress {
    done: AtomicU64,
    total: AtomicU64,
    cancelled: AtomicBool,
    /// Everything is read; what follows (the caller's own work on the volume) is not counted.
    read: AtomicBool,
}

impl LoadProgress {
    /// The fraction read, once the loader knows how much there is.
    #[must_use]
    pub fn fraction(&self) -> Option<f32> {
        let total = self.total.load(Ordering::Relaxed);
        (total > 0)
            .then(|| (self.done.load(Ordering::Relaxed) as f64 / total as f64).min(1.0) as f32)
    }

    /// Ask the load to stop.
    pub fn cancel(&self) {
        self.cancelled.store(true, Ordering::Relaxed);
    }

    #[must_use]
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Relaxed)
    }

    /// Say that everything is read (the caller goes on with the volume, uncounted).
    pub fn finish_reading(&self) {
        self.read.store(true, Ordering::Relaxed);
    }

    /// Whether everything is read ([`Self::finish_reading`]).
    #[must_use]
    pub fn is_read(&self) -> bool {
        self.read.load(Ordering::Relaxed)
    }

    /// More work ahead (in the loader's unit).
    pub(crate) fn expect(&self, n: u64) {
        self.total.fetch_add(n, Ordering::Relaxed);
    }

    /// Work done; an error when the load was cancelled.
    pub(crate) fn advance(&self, path: &Path, n: u64) -> Result<(), LoadError> {
        self.done.fetch_add(n, Ordering::Relaxed);
        self.check(path)
    }

    /// An error when the load was cancelled.
    pub(crate) fn check(&self, path: &Path) -> Result<(), LoadError> {
        if self.is_cancelled() {
            Err(LoadError::new(path, ErrorKind::Cancelled))
        } else {
            Ok(())
        }
    }
}

/// [`LoadProgress::check`] and [`LoadProgress::advance`] for an optional progress.
pub(crate) fn advance(p: Option<&LoadProgress>, path: &Path, n: u64) -> Result<(), LoadError> {
    p.map_or(Ok(()), |p| p.advance(path, n))
}

/// A reader that counts what it reads into a [`LoadProgress`], at most 8 MiB a call (so a
/// large read reports as it goes), and fails once the load is cancelled.
struct Counted<'a, R> {
    inner: R,
    progress: &'a LoadProgress,
}

impl<R: Read> Read for Counted<'_, R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if self.progress.is_cancelled() {
            return Err(io::Error::other("loading cancelled"));
        }
        let n = buf.len().min(8 << 20);
        let got = self.inner.read(&mut buf[..n])?;
        self.progress.done.fetch_add(got as u64, Ordering::Relaxed);
        Ok(got)
    }
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            max_bytes: DEFAULT_MAX_BYTES,
            raw: None,
            series: None,
            timepoint: None,
            level: None,
            channel: None,
            progress: None,
        }
    }
}

/// A failure to load or save a volume, naming the file.
#[derive(Debug)]
pub struct LoadError {
    pub path: PathBuf,
    pub kind: ErrorKind,
}

/// What went wrong.
#[derive(Debug)]
pub enum ErrorKind {
    /// The file could not be opened or read.
    Io(io::Error),
    /// Neither the extension nor the first bytes match a supported format.
    UnknownFormat(String),
    /// A header field is missing, malformed or contradicts another.
    Header {
        line: Option<usize>,
        field: String,
        message: String,
    },
    /// A dimension is zero, negative or larger than [`MAX_DIM`].
    BadDimensions(String),
    /// The volume would need more memory than the limit allows.
    TooLarge { bytes: u128, limit: u64 },
    /// The voxel type is not one this program reads.
    UnsupportedType(String),
    /// The file ends before all voxels were read.
    Truncated { expected: u64, found: u64 },
    /// The data holds more bytes than the header's dimensions and type account for.
    TrailingData { expected: u64 },
    /// The compressed stream is corrupt.
    Decompress(String),
    /// A valid file that uses a feature this program does not support.
    Unsupported(String),
    /// The load was cancelled ([`LoadProgress::cancel`]).
    Cancelled,
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.path.display())?;
        match &self.kind {
            ErrorKind::Io(e) if e.kind() == io::ErrorKind::NotFound => match e.get_ref() {
                // A reader's own account of what is missing (the other half of a pair).
                Some(why) => write!(f, "file not found: {why}"),
                None => write!(f, "file not found"),
            },
            ErrorKind::Io(e) => write!(f, "cannot read: {e}"),
            ErrorKind::UnknownFormat(m) => write!(f, "unknown format: {m}"),
            ErrorKind::Header {
                line,
                field,
                message,
            } => match line {
                Some(l) => write!(f, "line {l}: field '{field}': {message}"),
                None => write!(f, "field '{field}': {message}"),
            },
            ErrorKind::BadDimensions(m) => write!(f, "bad dimensions: {m}"),
            ErrorKind::TooLarge { bytes, limit } => write!(
                f,
                "volume needs {bytes} bytes, more than the limit of {limit} bytes; refused before allocating"
            ),
            ErrorKind::UnsupportedType(t) => write!(f, "unsupported voxel type '{t}'"),
            ErrorKind::Truncated { expected, found } => write!(
                f,
                "truncated data: the dimensions need {expected} bytes of voxels but only {found} are present"
            ),
            ErrorKind::TrailingData { expected } => write!(
                f,
                "the data is longer than the {expected} bytes the dimensions and voxel type need; the header disagrees with the data"
            ),
            ErrorKind::Decompress(m) => write!(f, "corrupt compressed data: {m}"),
            ErrorKind::Unsupported(m) => write!(f, "unsupported: {m}"),
            ErrorKind::Cancelled => write!(f, "loading cancelled"),
        }
    }
}

// No `source`: the message already includes the I/O error's text, and error chains printed
// with `{:#}` would repeat it.
impl std::error::Error for LoadError {}

impl LoadError {
    pub(crate) fn new(path: &Path, kind: ErrorKind) -> Self {
        Self {
            path: path.to_path_buf(),
            kind,
        }
    }

    pub(crate) fn io(path: &Path, e: io::Error) -> Self {
        Self::new(path, ErrorKind::Io(e))
    }

    pub(crate) fn header(
        path: &Path,
        line: Option<usize>,
        field: &str,
        message: impl Into<String>,
    ) -> Self {
        Self::new(
            path,
            ErrorKind::Header {
                line,
                // A field may be a whole malformed line: keep it short and printable.
                field: field
                    .chars()
                    .take(60)
                    .flat_map(char::escape_debug)
                    .collect(),
                message: message.into(),
            },
        )
    }
}

/// Byte order of multi-byte samples in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Endian {
    Little,
    Big,
}

impl Endian {
    #[must_use]
    pub fn native() -> Self {
        if cfg!(target_endian = "little") {
            Self::Little
        } else {
            Self::Big
        }
    }
}

/// Element types that files store. Types without a [`VoxelType`] of their own are converted:
/// i8 to i16 (exact), i32, u32 and f64 to f32 (exact up to 2^24 in magnitude for integers;
/// f64 rounds to the nearest f32).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiskType {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl DiskType {
    #[must_use]
    pub fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }

    /// The in-memory type this disk type loads as.
    #[must_use]
    pub fn voxel_type(self) -> VoxelType {
        match self {
            Self::U8 => VoxelType::U8,
            Self::U16 => VoxelType::U16,
            Self::I8 | Self::I16 => VoxelType::I16,
            Self::I32 | Self::U32 | Self::F32 | Self::F64 => VoxelType::F32,
        }
    }
}

impl From<VoxelType> for DiskType {
    fn from(t: VoxelType) -> Self {
        match t {
            VoxelType::U8 => Self::U8,
            VoxelType::U16 => Self::U16,
            VoxelType::I16 => Self::I16,
            VoxelType::F32 => Self::F32,
        }
    }
}

/// How a payload is encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    Raw,
    /// gzip (RFC 1952), possibly several members.
    Gzip,
    /// zlib (RFC 1950), as MetaImage's `CompressedData = True`.
    Zlib,
}

/// Check dimensions and the memory limit before anything is allocated; returns the voxel count.
pub(crate) fn check_dims(
    path: &Path,
    dims: Dims,
    ty: DiskType,
    opts: &LoadOptions,
) -> Result<usize, LoadError> {
    for (axis, &n) in ["x", "y", "z"].iter().zip(dims.iter()) {
        if n == 0 {
            return Err(LoadError::new(
                path,
                ErrorKind::BadDimensions(format!("size along {axis} is 0")),
            ));
        }
        if n > MAX_DIM {
            return Err(LoadError::new(
                path,
                ErrorKind::BadDimensions(format!(
                    "size along {axis} is {n}, larger than the maximum of {MAX_DIM}"
                )),
            ));
        }
    }
    let count = dims.iter().map(|&n| n as u128).product::<u128>();
    let mem = count * ty.voxel_type().size().max(ty.size()) as u128;
    if mem > u128::from(opts.max_bytes) {
        return Err(LoadError::new(
            path,
            ErrorKind::TooLarge {
                bytes: mem,
                limit: opts.max_bytes,
            },
        ));
    }
    usize::try_from(count).map_err(|_| {
        LoadError::new(
            path,
            ErrorKind::BadDimensions("too many voxels for this machine".into()),
        )
    })
}

/// Where a payload lives and how it is stored.
#[derive(Debug, Clone)]
pub(crate) struct Payload<'a> {
    pub path: &'a Path,
    /// Byte offset of the payload in the file.
    pub offset: u64,
    pub encoding: Encoding,
    pub ty: DiskType,
    pub endian: Endian,
    pub count: usize,
    /// Whether bytes after the voxels are an error (true) or ignored (false).
    pub strict_end: bool,
    /// Bytes of the decoded stream to skip before the voxels (NIfTI's `vox_offset` in a `.nii.gz`).
    pub skip: u64,
    /// Where the decoded bytes are counted, and the load cancelled.
    pub progress: Option<&'a LoadProgress>,
}

/// Read a payload into voxels of the payload's in-memory type.
pub(crate) fn read_payload(p: &Payload<'_>) -> Result<VoxelData, LoadError> {
    let path = p.path;
    let mut file = File::open(path).map_err(|e| LoadError::io(path, e))?;
    let expected = p.count as u64 * p.ty.size() as u64;
    if p.encoding == Encoding::Raw {
        let len = file.metadata().map_err(|e| LoadError::io(path, e))?.len();
        let avail = len.saturating_sub(p.offset);
        if avail < expected {
            return Err(LoadError::new(
                path,
                ErrorKind::Truncated {
                    expected,
                    found: avail,
                },
            ));
        }
        if p.strict_end && avail > expected {
            return Err(LoadError::new(path, ErrorKind::TrailingData { expected }));
        }
    }
    // No seek to the start: a compressed payload may come through a pipe.
    if p.offset > 0 {
        file.seek(SeekFrom::Start(p.offset))
            .map_err(|e| LoadError::io(path, e))?;
    }
    let file = BufReader::with_capacity(1 << 20, file);
    let decoder: Box<dyn Read> = match p.encoding {
        Encoding::Raw => Box::new(file),
        Encoding::Gzip => Box::new(flate2::read::MultiGzDecoder::new(file)),
        Encoding::Zlib => Box::new(flate2::read::ZlibDecoder::new(file)),
    };
    let mut reader: Box<dyn Read + '_> = match p.progress {
        Some(progress) => {
            progress.expect(p.skip + expected);
            Box::new(Counted {
                inner: decoder,
                progress,
            })
        }
        None => decoder,
    };
    let cancelled = |e: LoadError| match p.progress {
        Some(progress) if progress.is_cancelled() => LoadError::new(path, ErrorKind::Cancelled),
        _ => e,
    };
    let compressed = p.encoding != Encoding::Raw;
    if p.skip > 0 {
        let skipped = io::copy(&mut (&mut reader).take(p.skip), &mut io::sink())
            .map_err(|e| cancelled(stream_error(path, DecodeError::Io(e), expected, compressed)))?;
        if skipped < p.skip {
            return Err(LoadError::new(
                path,
                ErrorKind::Truncated { expected, found: 0 },
            ));
        }
    }
    let data = decode(&mut reader, p.ty, p.endian, p.count)
        .map_err(|e| cancelled(stream_error(path, e, expected, compressed)))?;
    if compressed && p.strict_end {
        let mut probe = [0u8; 1];
        match reader.read(&mut probe) {
            Ok(0) => {}
            Ok(_) => return Err(LoadError::new(path, ErrorKind::TrailingData { expected })),
            Err(e) => return Err(stream_error(path, DecodeError::Io(e), expected, true)),
        }
    }
    Ok(data)
}

/// Decoding failure: an I/O error, or the stream ended after `found` bytes.
#[derive(Debug)]
pub(crate) enum DecodeError {
    Io(io::Error),
    Eof { found: u64 },
}

fn stream_error(path: &Path, e: DecodeError, expected: u64, compressed: bool) -> LoadError {
    match e {
        DecodeError::Eof { found } => {
            LoadError::new(path, ErrorKind::Truncated { expected, found })
        }
        DecodeError::Io(e)
            if compressed
                && matches!(
                    e.kind(),
                    io::ErrorKind::InvalidData | io::ErrorKind::InvalidInput
                ) =>
        {
            LoadError::new(path, ErrorKind::Decompress(e.to_string()))
        }
        DecodeError::Io(e) if compressed && e.kind() == io::ErrorKind::UnexpectedEof => {
            LoadError::new(
                path,
                ErrorKind::Decompress(format!("compressed stream ends early ({e})")),
            )
        }
        DecodeError::Io(e) => LoadError::io(path, e),
    }
}

/// Fill `buf` completely, reporting how far it got on early end of stream.
fn fill(reader: &mut dyn Read, buf: &mut [u8], done_before: u64) -> Result<(), DecodeError> {
    let mut off = 0;
    while off < buf.len() {
        match reader.read(&mut buf[off..]) {
            Ok(0) => {
                return Err(DecodeError::Eof {
                    found: done_before + off as u64,
                });
            }
            Ok(n) => off += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(DecodeError::Io(e)),
        }
    }
    Ok(())
}

/// Read `count` elements of `ty` in byte order `endian` and convert them to the in-memory type.
pub(crate) fn decode(
    reader: &mut dyn Read,
    ty: DiskType,
    endian: Endian,
    count: usize,
) -> Result<VoxelData, DecodeError> {
    let swap = endian != Endian::native();
    Ok(match ty {
        DiskType::U8 => {
            let mut v = vec![0u8; count];
            fill(reader, &mut v, 0)?;
            VoxelData::U8(v)
        }
        DiskType::I8 => {
            let mut v = vec![0u8; count];
            fill(reader, &mut v, 0)?;
            VoxelData::I16(v.into_iter().map(|b| i16::from(b.cast_signed())).collect())
        }
        DiskType::U16 => {
            let mut v = vec![0u16; count];
            fill(reader, bytemuck::cast_slice_mut(&mut v), 0)?;
            if swap {
                v.iter_mut().for_each(|x| *x = x.swap_bytes());
            }
            VoxelData::U16(v)
        }
        DiskType::I16 => {
            let mut v = vec![0i16; count];
            fill(reader, bytemuck::cast_slice_mut(&mut v), 0)?;
            if swap {
                v.iter_mut().for_each(|x| *x = x.swap_bytes());
            }
            VoxelData::I16(v)
        }
        DiskType::F32 => {
            let mut v = vec![0u32; count];
            fill(reader, bytemuck::cast_slice_mut(&mut v), 0)?;
            VoxelData::F32(
                v.into_iter()
                    .map(|x| f32::from_bits(if swap { x.swap_bytes() } else { x }))
                    .collect(),
            )
        }
        DiskType::I32 | DiskType::U32 => {
            let mut v = vec![0u32; count];
            fill(reader, bytemuck::cast_slice_mut(&mut v), 0)?;
            let signed = ty == DiskType::I32;
            VoxelData::F32(
                v.into_iter()
                    .map(|x| {
                        let x = if swap { x.swap_bytes() } else { x };
                        if signed {
                            x.cast_signed() as f32
                        } else {
                            x as f32
                        }
                    })
                    .collect(),
            )
        }
        DiskType::F64 => {
            let mut v = vec![0u64; count];
            fill(reader, bytemuck::cast_slice_mut(&mut v), 0)?;
            VoxelData::F32(
                v.into_iter()
                    .map(|x| f64::from_bits(if swap { x.swap_bytes() } else { x }) as f32)
                    .collect(),
            )
        }
    })
}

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

/// Display name of a file: its file name.
pub(crate) fn display_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// Write `bytes` to `path` atomically: a temporary file in the same folder, then a rename, so a
/// crash never leaves a half-written file in place of a good one.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> io::Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty());
    let name = path
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "path has no file name"))?;
    let tmp_name = format!(".{}.tmp{}", name.to_string_lossy(), std::process::id());
    let tmp = dir.map_or_else(|| PathBuf::from(&tmp_name), |d| d.join(&tmp_name));
    let result = (|| {
        let mut f = io::BufWriter::new(File::create(&tmp)?);
        write(&mut f)?;
        let f = f.into_inner().map_err(io::IntoInnerError::into_error)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Reads a text header line by line, keeping the line number and the byte offset after the line
/// (where attached data starts). Reads at most `limit` bytes of `path`.
pub(crate) struct HeaderLines<'a> {
    path: &'a Path,
    reader: BufReader<io::Take<File>>,
    buf: Vec<u8>,
    /// Byte offset just after the last line returned.
    pub offset: u64,
    /// 1-based number of the last line returned.
    pub line_no: usize,
}

impl<'a> HeaderLines<'a> {
    pub fn open(path: &'a Path, limit: u64) -> Result<Self, LoadError> {
        let file = File::open(path).map_err(|e| LoadError::io(path, e))?;
        Ok(Self {
            path,
            reader: BufReader::new(file.take(limit)),
            buf: Vec::new(),
            offset: 0,
            line_no: 0,
        })
    }

    /// The next line without its line ending, or `None` at the end (or the limit).
    pub fn next_line(&mut self) -> Result<Option<String>, LoadError> {
        self.buf.clear();
        let n = io::BufRead::read_until(&mut self.reader, b'\n', &mut self.buf)
            .map_err(|e| LoadError::io(self.path, e))?;
        if n == 0 {
            return Ok(None);
        }
        self.offset += n as u64;
        self.line_no += 1;
        let text = String::from_utf8_lossy(&self.buf);
        Ok(Some(text.trim_end_matches(['\n', '\r']).to_string()))
    }
}

/// Parse three whitespace- or comma-separated numbers.
pub(crate) fn parse_triple<T: std::str::FromStr>(s: &str) -> Option<[T; 3]> {
    let parts: Vec<T> = s
        .split(|c: char| c.is_whitespace() || c == ',' || c == 'x')
        .filter(|p| !p.is_empty())
        .map(str::parse)
        .collect::<Result<_, _>>()
        .ok()?;
    parts.try_into().ok()
}

/// Check that a spacing is finite and positive.
pub(crate) fn check_spacing(
    path: &Path,
    line: Option<usize>,
    field: &str,
    s: [f64; 3],
) -> Result<glam::DVec3, LoadError> {
    if s.iter().all(|v| v.is_finite() && *v > 0.0) {
        Ok(glam::DVec3::from_array(s))
    } else {
        Err(LoadError::header(
            path,
            line,
            field,
            format!("spacing must be finite and positive, got {s:?}"),
        ))
    }
}

/// The voxels to write for formats without a value scaling: the stored data when the value map
/// is the identity, else the data units as f32.
pub(crate) fn data_in_units(volume: &Volume) -> VoxelData {
    let map = volume.value_map();
    if map.is_identity() {
        return volume.data().clone();
    }
    let d = volume.data();
    VoxelData::F32(
        (0..d.len())
            .map(|i| map.apply(d.get_f64(i)) as f32)
            .collect(),
    )
}
