//! Image metrics: RMSE / max / PSNR against hand-computed values, FLIP ordering, the
//! difference image, PNG round trips and the errors for bad input.

use std::fs;
use std::path::Path;

use voxview::metrics::{self, Metrics};

/// A deterministic textured RGBA8 image whose RGB values stay within 0..=250 (so offsets of a
/// few LSB never clip) and whose alpha varies.
fn textured(width: u32, height: u32) -> Vec<u8> {
    let mut out = Vec::with_capacity((width * height * 4) as usize);
    for y in 0..height {
        for x in 0..width {
            out.push(((x * 7 + y * 3) % 251) as u8);
            out.push(((x * 2 + y * 11 + 40) % 251) as u8);
            out.push(((x * y + 90) % 251) as u8);
            out.push(((x + y) % 256) as u8);
        }
    }
    out
}

/// A small xorshift generator so "noise" is the same on every run.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

fn map_rgb(img: &[u8], mut f: impl FnMut(u8) -> u8) -> Vec<u8> {
    img.chunks_exact(4)
        .flat_map(|p| [f(p[0]), f(p[1]), f(p[2]), p[3]])
        .collect()
}

fn compare(w: u32, h: u32, a: &[u8], b: &[u8]) -> Metrics {
    metrics::compare_rgba8(w, h, a, b).expect("compare")
}

#[test]
fn identical_images_have_zero_error() {
    let img = textured(32, 24);
    let m = compare(32, 24, &img, &img);
    assert_eq!(m.rmse, 0.0);
    assert_eq!(m.max_abs, 0.0);
    assert!(m.psnr.is_infinite() && m.psnr > 0.0, "psnr {}", m.psnr);
    assert_eq!(m.flip_mean, 0.0);
}

#[test]
fn alpha_is_ignored() {
    let img = textured(16, 16);
    let other: Vec<u8> = img
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2], 255 - p[3]])
        .collect();
    assert_ne!(img, other);
    let m = compare(16, 16, &img, &other);
    assert_eq!((m.rmse, m.max_abs, m.flip_mean), (0.0, 0.0, 0.0));
    assert!(m.psnr.is_infinite());
}

#[test]
fn uniform_offset_of_three() {
    let img = textured(20, 15);
    let shifted = map_rgb(&img, |v| v + 3);
    let m = compare(20, 15, &img, &shifted);
    assert_eq!(m.rmse, 3.0);
    assert_eq!(m.max_abs, 3.0);
    let expected_psnr = 20.0 * (255.0f64 / 3.0).log10();
    assert!(
        (m.psnr - expected_psnr).abs() < 1e-9,
        "psnr {} vs {expected_psnr}",
        m.psnr
    );
    // Symmetric in the sign of the difference.
    let back = compare(20, 15, &shifted, &img);
    assert_eq!((back.rmse, back.max_abs), (3.0, 3.0));
}

#[test]
fn one_channel_of_one_pixel_changed_by_ten() {
    let img = textured(10, 10);
    let mut changed = img.clone();
    let i = (4 * 10 + 7) * 4 + 1; // green channel of pixel (7, 4)
    changed[i] += 10;
    let m = compare(10, 10, &img, &changed);
    // One squared error of 100 over 10·10·3 = 300 samples.
    let expected_rmse = (100.0f64 / 300.0).sqrt();
    assert!(
        (m.rmse - expected_rmse).abs() < 1e-12,
        "rmse {} vs {expected_rmse}",
        m.rmse
    );
    assert_eq!(m.max_abs, 10.0);
    let expected_psnr = 20.0 * (255.0 / expected_rmse).log10();
    assert!((m.psnr - expected_psnr).abs() < 1e-9, "psnr {}", m.psnr);
    assert!(
        m.flip_mean > 0.0,
        "a changed pixel must give some FLIP error"
    );
}

#[test]
fn flip_ranks_a_visible_change_far_above_one_lsb_noise() {
    let (w, h) = (64u32, 64u32);
    // Reference: left half black, right half white. Test: all black.
    let half: Vec<u8> = (0..w * h)
        .flat_map(|i| {
            let v = if i % w < w / 2 { 0 } else { 255 };
            [v, v, v, 255]
        })
        .collect();
    let black: Vec<u8> = (0..w * h).flat_map(|_| [0, 0, 0, 255]).collect();
    let visible = compare(w, h, &half, &black);
    eprintln!("black/white half: {visible}");

    // Dense noise: every R, G, B value independently -1, 0 or +1.
    let img = textured(w, h);
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let noisy = map_rgb(&img, |v| match rng.next() % 3 {
        0 => v.saturating_sub(1),
        1 => v + 1, // textured() keeps values <= 250
        _ => v,
    });
    let noise = compare(w, h, &img, &noisy);
    eprintln!("dense 1-LSB noise: {noise}");
    assert_eq!(noise.max_abs, 1.0);

    // Sparse noise: one channel value in twenty raised by 1.
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let sparse_img = map_rgb(&img, |v| {
        if rng.next().is_multiple_of(20) {
            v + 1
        } else {
            v
        }
    });
    let sparse = compare(w, h, &img, &sparse_img);
    eprintln!("sparse 1-LSB noise: {sparse}");
    assert_eq!(sparse.max_abs, 1.0);

    assert!(
        visible.flip_mean > 0.1 && visible.flip_mean <= 1.0,
        "black/white half: FLIP {}",
        visible.flip_mean
    );
    // FLIP amplifies tiny differences (its colour term is a 0.7 power), so dense 1-LSB noise
    // measures about 0.014 here and a uniform +1 offset about 0.036; well below a visible change.
    assert!(
        noise.flip_mean > 0.0 && noise.flip_mean < 0.03,
        "dense 1-LSB noise: FLIP {}",
        noise.flip_mean
    );
    assert!(
        sparse.flip_mean > 0.0 && sparse.flip_mean < 0.01,
        "sparse 1-LSB noise: FLIP {}",
        sparse.flip_mean
    );
    assert!(
        visible.flip_mean > 10.0 * noise.flip_mean,
        "visible {} vs noise {}",
        visible.flip_mean,
        noise.flip_mean
    );
}

#[test]
fn wrong_buffer_lengths_are_errors() {
    let img = textured(8, 8);
    let short = &img[..img.len() - 4];
    let e = metrics::compare_rgba8(8, 8, &img, short).expect_err("short test buffer");
    assert!(e.contains("252") && e.contains("256"), "{e}");
    let e = metrics::compare_rgba8(8, 8, short, &img).expect_err("short reference buffer");
    assert!(e.contains("reference"), "{e}");
    // Right length for neither: declared size larger than the data.
    assert!(metrics::compare_rgba8(9, 8, &img, &img).is_err());
    // An empty image has no error to measure.
    assert!(metrics::compare_rgba8(0, 8, &[], &[]).is_err());
}

#[test]
fn abs_diff_image() {
    let a = [10u8, 200, 50, 7, 0, 0, 0, 0];
    let b = [13u8, 190, 50, 99, 255, 1, 0, 0];
    assert_eq!(
        metrics::abs_diff_rgba8(2, 1, &a, &b, 1.0),
        vec![3, 10, 0, 255, 255, 1, 0, 255]
    );
    assert_eq!(
        metrics::abs_diff_rgba8(2, 1, &a, &b, 10.0),
        vec![30, 100, 0, 255, 255, 10, 0, 255]
    );
    assert_eq!(
        metrics::abs_diff_rgba8(2, 1, &a, &b, 0.5),
        vec![2, 5, 0, 255, 128, 1, 0, 255]
    );
}

#[test]
fn display_is_one_line() {
    let m = Metrics {
        rmse: 1.2341,
        max_abs: 7.0,
        psnr: 46.31,
        flip_mean: 0.01234,
    };
    assert_eq!(
        m.to_string(),
        "RMSE 1.234 LSB  max 7 LSB  PSNR 46.3 dB  FLIP 0.0123"
    );
    let img = textured(4, 4);
    let same = compare(4, 4, &img, &img).to_string();
    assert!(!same.contains('\n'));
    assert!(same.contains("PSNR inf dB"), "{same}");
}

#[test]
fn metrics_serialize() {
    let m = Metrics {
        rmse: 0.5,
        max_abs: 2.0,
        psnr: 54.15,
        flip_mean: 0.25,
    };
    let v: serde_json::Value = serde_json::to_value(m).expect("serialize");
    assert_eq!(v["rmse"], 0.5);
    assert_eq!(v["max_abs"], 2.0);
    assert_eq!(v["flip_mean"], 0.25);
}

fn no_stray_files(dir: &Path, expected: &[&str]) {
    let mut names: Vec<String> = fs::read_dir(dir)
        .expect("read_dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, expected, "unexpected files left in the directory");
}

#[test]
fn png_round_trip_is_byte_identical() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("round.png");
    let img = textured(33, 17);
    metrics::write_png(&path, 33, 17, &img).expect("write");
    let (w, h, back) = metrics::read_png(&path).expect("read");
    assert_eq!((w, h), (33, 17));
    assert_eq!(back, img);

    // Overwriting goes through a temporary file that is renamed away.
    let other = map_rgb(&img, |v| v / 2);
    metrics::write_png(&path, 33, 17, &other).expect("overwrite");
    assert_eq!(metrics::read_png(&path).expect("read").2, other);
    no_stray_files(dir.path(), &["round.png"]);

    let m = metrics::compare_files(&path, &path).expect("compare files");
    assert_eq!(m.rmse, 0.0);
}

#[test]
fn write_png_rejects_a_wrong_length_and_leaves_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("bad.png");
    let e = metrics::write_png(&path, 4, 4, &[0u8; 60]).expect_err("wrong length");
    assert!(e.contains("bad.png"), "{e}");
    no_stray_files(dir.path(), &[]);
    // A directory that does not exist.
    let e = metrics::write_png(&dir.path().join("nope").join("x.png"), 1, 1, &[0u8; 4])
        .expect_err("missing directory");
    assert!(e.contains("x.png"), "{e}");
}

#[test]
fn read_png_errors_name_the_file() {
    let dir = tempfile::tempdir().expect("tempdir");

    let missing = dir.path().join("missing-image.png");
    let e = metrics::read_png(&missing).expect_err("missing file");
    assert!(e.contains("missing-image.png"), "{e}");

    let text = dir.path().join("notes.png");
    fs::write(&text, b"this is plain text, not an image").expect("write");
    let e = metrics::read_png(&text).expect_err("not a PNG");
    assert!(e.contains("notes.png") && e.contains("not a PNG"), "{e}");

    let corrupt = dir.path().join("corrupt.png");
    let mut bytes = vec![0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];
    bytes.extend_from_slice(&[0u8; 40]);
    fs::write(&corrupt, &bytes).expect("write");
    let e = metrics::read_png(&corrupt).expect_err("corrupt PNG");
    assert!(e.contains("corrupt.png"), "{e}");

    let e = metrics::compare_files(&missing, &text).expect_err("compare missing");
    assert!(e.contains("missing-image.png"), "{e}");
}

#[test]
fn compare_files_with_different_sizes_is_an_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let a = dir.path().join("a.png");
    let b = dir.path().join("b.png");
    metrics::write_png(&a, 8, 6, &textured(8, 6)).expect("write a");
    metrics::write_png(&b, 6, 8, &textured(6, 8)).expect("write b");
    let e = metrics::compare_files(&a, &b).expect_err("size mismatch");
    assert!(e.contains("8x6") && e.contains("6x8"), "{e}");
    assert!(e.contains("a.png") && e.contains("b.png"), "{e}");

    // Same size: the metrics match compare_rgba8 on the buffers.
    let c = dir.path().join("c.png");
    let shifted = map_rgb(&textured(8, 6), |v| v + 3);
    metrics::write_png(&c, 8, 6, &shifted).expect("write c");
    let m = metrics::compare_files(&a, &c).expect("compare");
    assert_eq!(m, compare(8, 6, &textured(8, 6), &shifted));
    assert_eq!(m.rmse, 3.0);
}
