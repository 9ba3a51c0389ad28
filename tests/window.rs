//! The real window: `voxview data/cranium.nhdr --screenshots DIR` under Xvfb (eframe, winit,
//! the wgpu surface on lavapipe) loads the real CT, draws every tab and writes a screenshot of
//! the window and of each tab, then exits. `scripts/test.sh` installs Xvfb and fetches the CT.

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

#[test]
fn the_real_window_opens_the_ct_and_saves_screenshots_of_every_tab() {
    let ct = data_dir().join("cranium.nhdr");
    assert!(
        ct.exists(),
        "{} is missing: run scripts/fetch-datasets.sh first",
        ct.display()
    );
    let xvfb = Command::new("xvfb-run").arg("--help").output();
    assert!(
        xvfb.is_ok(),
        "xvfb-run is missing: install xvfb (scripts/test.sh does)"
    );
    let dir = tempfile::tempdir().expect("tempdir");
    let mut child = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1920x1200x24"])
        .arg(env!("CARGO_BIN_EXE_voxview"))
        .arg(&ct)
        .args(["--window-size", "1400x900", "--screenshots"])
        .arg(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start xvfb-run");
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if t0.elapsed() > Duration::from_secs(300) {
            let _ = child.kill();
            panic!("the window did not finish within 300 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let out = child.wait_with_output().expect("output");
    let stderr = String::from_utf8_lossy(&out.stderr);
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
