//! The real window under Xvfb (eframe, winit, the wgpu surface on lavapipe):
//! `voxview data/cranium.nhdr --screenshots DIR` loads the real CT, draws every tab and writes a
//! screenshot of the window and of each tab, then exits; `voxview --resize-stress N` resizes
//! the window while another thread submits to the device and survives the raced surface
//! configurations. `scripts/test.sh` installs Xvfb and fetches the CT.

mod common;

use common::data_dir;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Standard deviation of the RGB values of a PNG (a blank view has none).
fn spread(path: &std::path::Path) -> f64 {
    let (_, _, rgba) = voxview::metrics::read_png(path).expect("PNG");
    let v: Vec<f64> = rgba
        .chunks_exact(4)
        .flat_map(|p| p[..3].iter().map(|&c| f64::from(c)))
        .collect();
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
}

/// Run `voxview ARGS` in a window under Xvfb until it exits (at most `limit_s`): its status,
/// stdout and stderr.
fn run_window(
    args: &[&std::ffi::OsStr],
    limit_s: u64,
) -> (std::process::ExitStatus, String, String) {
    let xvfb = Command::new("xvfb-run").arg("--help").output();
    assert!(
        xvfb.is_ok(),
        "xvfb-run is missing: install xvfb (scripts/test.sh does)"
    );
    let mut child = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1920x1200x24"])
        .arg(env!("CARGO_BIN_EXE_voxview"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start xvfb-run");
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if t0.elapsed() > Duration::from_secs(limit_s) {
            let _ = child.kill();
            panic!("the window did not finish within {limit_s} s");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let out = child.wait_with_output().expect("output");
    (
        status,
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn the_real_window_opens_the_ct_and_saves_screenshots_of_every_tab() {
    let ct = data_dir().join("cranium.nhdr");
    assert!(
        ct.exists(),
        "{} is missing: run scripts/fetch-datasets.sh first",
        ct.display()
    );
    let dir = tempfile::tempdir().expect("tempdir");
    let (status, _, stderr) = run_window(
        &[
            ct.as_os_str(),
            "--window-size".as_ref(),
            "1400x900".as_ref(),
            "--screenshots".as_ref(),
            dir.path().as_os_str(),
        ],
        300,
    );
    assert!(status.success(), "voxview failed: {stderr}");
    assert!(!stderr.contains("errors shown"), "{stderr}");
    for name in [
        "workstation",
        "3d-view",
        "axial",
        "coronal",
        "sagittal",
        "transfer-function",
        "compare",
    ] {
        let p = dir.path().join(format!("{name}.png"));
        assert!(p.exists(), "{name}.png not written: {stderr}");
        let s = spread(&p);
        assert!(s > 5.0, "{name}.png is nearly uniform (spread {s:.2})");
    }
    // The window is the requested size; the state chunk names the CT and its shipped preset.
    let (w, h, _) = voxview::metrics::read_png(&dir.path().join("workstation.png")).expect("PNG");
    assert_eq!((w, h), (1400, 900));
    let text = voxview::metrics::read_png_text(&dir.path().join("3d-view.png")).expect("text");
    let state = &text
        .iter()
        .find(|(k, _)| k == voxview::ui::STATE_KEY)
        .expect("state chunk")
        .1;
    let p = voxview::transfer::preset::Preset::parse(state, &dir.path().join("3d-view.png"))
        .expect("a preset");
    let d = p.dataset.expect("dataset");
    assert_eq!(d.name, "cranium.nhdr");
    assert_eq!(d.dims, [256, 256, 108]);
}

/// The number before `word` in `line` ("12 resizes" → 12).
fn count_before(line: &str, word: &str) -> u64 {
    let at = line
        .find(word)
        .unwrap_or_else(|| panic!("no '{word}' in {line}"));
    line[..at]
        .split_whitespace()
        .last()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no count before '{word}' in {line}"))
}

#[test]
fn the_window_survives_resizes_raced_by_another_threads_submissions() {
    // wgpu refuses to configure a surface while another thread submits; egui then draws at the
    // window's new size onto the surface's old texture. Each resize here is raced by a thread
    // submitting for 0.6 s: the window must not fail, must drop no frame once nothing else
    // submits, and its last frame (the screenshot, taken from the surface's texture) must be
    // the window's size.
    let dir = tempfile::tempdir().expect("tempdir");
    let (status, stdout, stderr) = run_window(
        &[
            "--window-size".as_ref(),
            "1000x700".as_ref(),
            "--resize-stress".as_ref(),
            "12".as_ref(),
            "--screenshot-dir".as_ref(),
            dir.path().as_os_str(),
        ],
        300,
    );
    assert!(status.success(), "voxview failed: {stderr}");
    let line = stdout
        .lines()
        .find(|l| l.starts_with("resize stress:"))
        .unwrap_or_else(|| panic!("no summary: {stdout}{stderr}"));
    eprintln!("{line}");
    assert_eq!(count_before(line, "resizes"), 12);
    // The stress is real: on lavapipe every run so far raced dozens of configurations.
    assert!(
        count_before(line, "surface configurations raced") > 0,
        "no configuration was raced, so nothing was tested: {line}"
    );
    assert_eq!(
        count_before(line, "in the 20 frames after"),
        0,
        "frames still dropped after the race: {line}"
    );
    let shot = dir.path().join("resize-stress.png");
    let (w, h, _) = voxview::metrics::read_png(&shot).expect("PNG");
    assert!(
        line.ends_with(&format!("the window {w}x{h} pixels")),
        "the last frame is {w}x{h}: {line}"
    );
    assert_eq!((w, h), (1000, 700), "the window ends at its first size");
    let s = spread(&shot);
    assert!(s > 5.0, "the last frame is nearly uniform (spread {s:.2})");
}
