//! Image comparison metrics: RMSE, maximum absolute error, PSNR and NVIDIA FLIP,
//! plus PNG reading/writing and a visual difference image.
//!
//! Images are tightly packed, row-major, top-left-first 8-bit RGBA buffers
//! (`width * height * 4` bytes). Alpha is ignored by every metric: renders are compared
//! on their RGB channels only.
//!
//! This module knows nothing about rendering (no wgpu, no egui); it only compares pixels.

use std::fmt;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// How far a test image is from a reference image.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Metrics {
    /// Root-mean-square error over the R, G and B channels of every pixel, in 8-bit steps (LSB).
    pub rmse: f64,
    /// Largest absolute difference of any R, G or B channel, in 8-bit steps (LSB).
    pub max_abs: f64,
    /// Peak signal-to-noise ratio in dB, `20·log10(255 / rmse)`; `f64::INFINITY` when the
    /// images are identical (serde_json writes that as `null`).
    pub psnr: f64,
    /// Mean of the LDR-FLIP error map (0 = identical, 1 = maximally different), computed at
    /// `nv_flip::DEFAULT_PIXELS_PER_DEGREE` (67 pixels per degree).
    pub flip_mean: f64,
}

impl fmt::Display for Metrics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Errors below an 8-bit step (from EXR files) keep their digits.
        let rmse = if self.rmse > 0.0 && self.rmse < 1e-3 {
            format!("{:.3e}", self.rmse)
        } else {
            format!("{:.3}", self.rmse)
        };
        let max = if self.max_abs.fract() == 0.0 {
            format!("{}", self.max_abs)
        } else {
            format!("{:.4}", self.max_abs)
        };
        write!(
            f,
            "RMSE {rmse} LSB  max {max} LSB  PSNR {:.1} dB  FLIP {:.4}",
            self.psnr, self.flip_mean
        )
    }
}

/// Byte length of a `width`×`height` RGBA8 image, or an error when it is empty or too large.
fn rgba_len(width: u32, height: u32) -> Result<usize, String> {
    if width == 0 || height == 0 {
        return Err(format!("image is empty ({width}x{height})"));
    }
    // nv-flip computes `width * height * 3` in u32, so keep the RGB size within u32 as well.
    let pixels = u64::from(width) * u64::from(height);
    if pixels * 3 > u64::from(u32::MAX) {
        return Err(format!("image is too large ({width}x{height})"));
    }
    usize::try_from(pixels * 4).map_err(|_| format!("image is too large ({width}x{height})"))
}

fn check_len(what: &str, width: u32, height: u32, buf: &[u8]) -> Result<(), String> {
    let expected = rgba_len(width, height)?;
    if buf.len() != expected {
        return Err(format!(
            "{what} buffer has {} bytes, but a {width}x{height} RGBA8 image needs {expected}",
            buf.len()
        ));
    }
    Ok(())
}

/// Drops the alpha channel: RGBA8 → tightly packed RGB8.
fn rgb_of(rgba: &[u8]) -> Vec<u8> {
    rgba.chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect()
}

/// Compares `test` against `reference`, both `width`×`height` RGBA8 buffers.
///
/// Errors (rather than panicking) when a buffer's length is not `width * height * 4`, or
/// when the image is empty.
pub fn compare_rgba8(
    width: u32,
    height: u32,
    reference: &[u8],
    test: &[u8],
) -> Result<Metrics, String> {
    check_len("reference", width, height, reference)?;
    check_len("test", width, height, test)?;

    let mut sum_sq: u64 = 0;
    let mut max_abs: u8 = 0;
    for (r, t) in reference.chunks_exact(4).zip(test.chunks_exact(4)) {
        for c in 0..3 {
            let d = r[c].abs_diff(t[c]);
            sum_sq += u64::from(d) * u64::from(d);
            max_abs = max_abs.max(d);
        }
    }
    let samples = u64::from(width) * u64::from(height) * 3;
    let rmse = (sum_sq as f64 / samples as f64).sqrt();
    let psnr = if sum_sq == 0 {
        f64::INFINITY
    } else {
        20.0 * (255.0 / rmse).log10()
    };

    let ref_img = nv_flip::FlipImageRgb8::with_data(width, height, &rgb_of(reference));
    let test_img = nv_flip::FlipImageRgb8::with_data(width, height, &rgb_of(test));
    let error_map = nv_flip::flip(ref_img, test_img, nv_flip::DEFAULT_PIXELS_PER_DEGREE);
    let flip_mean = f64::from(nv_flip::FlipPool::from_image(&error_map).mean());

    Ok(Metrics {
        rmse,
        max_abs: f64::from(max_abs),
        psnr,
        flip_mean,
    })
}

/// A visual absolute-difference image: each RGB channel is `|a − b| × gain`, rounded and
/// clamped to 0..=255; alpha is 255.
///
/// # Panics
///
/// If `a` or `b` is not `width * height * 4` bytes long.
pub fn abs_diff_rgba8(width: u32, height: u32, a: &[u8], b: &[u8], gain: f32) -> Vec<u8> {
    let expected = u64::from(width) * u64::from(height) * 4;
    assert!(
        a.len() as u64 == expected && b.len() as u64 == expected,
        "abs_diff_rgba8: buffers of {} and {} bytes, but a {width}x{height} RGBA8 image needs {expected}",
        a.len(),
        b.len()
    );
    let mut out = Vec::with_capacity(a.len());
    for (pa, pb) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        for c in 0..3 {
            let d = f32::from(pa[c].abs_diff(pb[c])) * gain;
            // `as u8` saturates, and maps NaN to 0.
            out.push(d.round().clamp(0.0, 255.0) as u8);
        }
        out.push(255);
    }
    out
}

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

/// Reads a PNG file as RGBA8 (converting from whatever colour type and depth it holds),
/// returning `(width, height, rgba)`.
///
/// The error names the file and says what is wrong: it cannot be read (missing, a
/// directory, no permission), it is not a PNG, or it is a corrupt PNG.
pub fn read_png(path: &Path) -> Result<(u32, u32, Vec<u8>), String> {
    let bytes = fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    if !bytes.starts_with(&PNG_SIGNATURE) {
        return Err(format!(
            "{} is not a PNG file (no PNG signature)",
            path.display()
        ));
    }
    let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
        .map_err(|e| format!("cannot decode PNG {}: {e}", path.display()))?
        .into_rgba8();
    let (w, h) = img.dimensions();
    Ok((w, h, img.into_raw()))
}

/// Distinguishes temporary files of concurrent writers within one process.
static TMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes a `width`×`height` RGBA8 buffer as a PNG, atomically: the image is written to a
/// temporary file in the same directory and then renamed over `path`, so a reader never
/// sees a half-written file.
pub fn write_png(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<(), String> {
    write_png_with_text(path, width, height, rgba, &[])
}

/// [`write_png`] with UTF-8 text chunks (iTXt): `(keyword, text)` pairs, keywords of 1–79
/// Latin-1 characters. The workstation's screenshots carry their render state this way.
pub fn write_png_with_text(
    path: &Path,
    width: u32,
    height: u32,
    rgba: &[u8],
    text: &[(&str, &str)],
) -> Result<(), String> {
    check_len("image", width, height, rgba).map_err(|e| format!("{}: {e}", path.display()))?;

    let mut encoded = Vec::new();
    {
        let err = |e: png::EncodingError| format!("cannot encode PNG {}: {e}", path.display());
        let mut enc = png::Encoder::new(&mut encoded, width, height);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        for (k, t) in text {
            enc.add_itxt_chunk((*k).to_string(), (*t).to_string())
                .map_err(err)?;
        }
        let mut w = enc.write_header().map_err(err)?;
        w.write_image_data(rgba).map_err(err)?;
        w.finish().map_err(err)?;
    }

    write_bytes_atomic(path, &encoded)
}

/// Write `bytes` to `path` through a temporary file in the same folder and a rename, so a
/// reader never sees a half-written file and a failed write leaves the old one.
fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let file_name = path
        .file_name()
        .ok_or_else(|| format!("cannot write {}: not a file name", path.display()))?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(file_name);
    tmp_name.push(format!(
        ".tmp-{}-{}",
        std::process::id(),
        TMP_COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let tmp = dir.join(tmp_name);

    let write_tmp = || -> std::io::Result<()> {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    };
    if let Err(e) = write_tmp().and_then(|()| fs::rename(&tmp, path)) {
        let _ = fs::remove_file(&tmp);
        return Err(format!("cannot write {}: {e}", path.display()));
    }
    Ok(())
}

/// The text chunks (tEXt and iTXt) of a PNG file, as `(keyword, text)` pairs in file order.
pub fn read_png_text(path: &Path) -> Result<Vec<(String, String)>, String> {
    let bytes = fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let reader = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .map_err(|e| format!("cannot decode PNG {}: {e}", path.display()))?;
    let info = reader.info();
    let mut out: Vec<(String, String)> = info
        .uncompressed_latin1_text
        .iter()
        .map(|c| (c.keyword.clone(), c.text.clone()))
        .collect();
    for c in &info.utf8_text {
        let t = c
            .get_text()
            .map_err(|e| format!("{}: text chunk '{}': {e}", path.display(), c.keyword))?;
        out.push((c.keyword.clone(), t));
    }
    Ok(out)
}

/// Reads two PNG files and compares `b` (test) against `a` (reference).
///
/// Images of different sizes are an error naming both sizes.
pub fn compare_files(a: &Path, b: &Path) -> Result<Metrics, String> {
    let (wa, ha, fa) = read_float(a)?;
    let (wb, hb, fb) = read_float(b)?;
    if (wa, ha) != (wb, hb) {
        return Err(format!(
            "image sizes differ: {} is {wa}x{ha}, {} is {wb}x{hb}",
            a.display(),
            b.display()
        ));
    }
    let (ra, rb) = (quantize(&fa), quantize(&fb));
    let mut m = compare_rgba8(wa, ha, &ra, &rb)
        .map_err(|e| format!("comparing {} with {}: {e}", a.display(), b.display()))?;
    if is_exr(a) || is_exr(b) {
        // Full precision: RMSE and max from the float values (in 8-bit steps), FLIP from the
        // 8-bit images it is defined on.
        let (mut sum, mut max) = (0.0f64, 0.0f64);
        for (p, q) in fa.iter().zip(&fb) {
            for k in 0..3 {
                let d = (f64::from(p[k]) - f64::from(q[k])).abs() * 255.0;
                sum += d * d;
                max = max.max(d);
            }
        }
        m.rmse = (sum / (3 * fa.len()) as f64).sqrt();
        m.max_abs = max;
        m.psnr = if m.rmse == 0.0 {
            f64::INFINITY
        } else {
            20.0 * (255.0 / m.rmse).log10()
        };
    }
    Ok(m)
}

/// Whether a path names an OpenEXR file (by its extension).
#[must_use]
pub fn is_exr(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"))
}

/// RGBA in 0…1 (values outside kept) → RGBA8, clamped and rounded as PNGs are written.
#[must_use]
pub fn quantize(pixels: &[[f32; 4]]) -> Vec<u8> {
    pixels
        .iter()
        .flat_map(|p| p.map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8))
        .collect()
}

/// Read a PNG (8-bit, as 0…1) or an OpenEXR file (32-bit float) as float RGBA.
pub fn read_float(path: &Path) -> Result<(u32, u32, Vec<[f32; 4]>), String> {
    if !is_exr(path) {
        let (w, h, px) = read_png(path)?;
        let pixels = px
            .chunks_exact(4)
            .map(|p| [0, 1, 2, 3].map(|k| f32::from(p[k]) / 255.0))
            .collect();
        return Ok((w, h, pixels));
    }
    let img = image::ImageReader::open(path)
        .map_err(|e| format!("cannot open {}: {e}", path.display()))?
        .with_guessed_format()
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?
        .decode()
        .map_err(|e| format!("{} is not a readable OpenEXR image: {e}", path.display()))?
        .into_rgba32f();
    let (w, h) = img.dimensions();
    let pixels = img.pixels().map(|p| p.0).collect();
    Ok((w, h, pixels))
}

/// Write float RGBA as a 32-bit float OpenEXR file (atomically, like [`write_png`]).
pub fn write_exr(path: &Path, width: u32, height: u32, pixels: &[[f32; 4]]) -> Result<(), String> {
    rgba_len(width, height).map_err(|e| format!("{}: {e}", path.display()))?;
    if pixels.len() != (width as usize) * (height as usize) {
        return Err(format!(
            "{}: {} pixels for a {width}x{height} image",
            path.display(),
            pixels.len()
        ));
    }
    let img =
        image::Rgba32FImage::from_raw(width, height, pixels.iter().flatten().copied().collect())
            .ok_or_else(|| {
                format!(
                    "{}: pixel buffer does not fit {width}x{height}",
                    path.display()
                )
            })?;
    let mut encoded = std::io::Cursor::new(Vec::new());
    image::DynamicImage::ImageRgba32F(img)
        .write_to(&mut encoded, image::ImageFormat::OpenExr)
        .map_err(|e| format!("cannot encode OpenEXR {}: {e}", path.display()))?;
    write_bytes_atomic(path, encoded.get_ref())
}
