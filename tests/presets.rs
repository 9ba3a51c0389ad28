//! Preset files: round trips, every shipped preset loads and renders (GPU against the CPU
//! reference, and a snapshot for the datasets whose licence allows committing images), error
//! messages for malformed files, and the Slicer import.

mod common;

use std::path::{Path, PathBuf};

use common::{data_dir, root};
use voxview::camera::OrbitCamera;
use voxview::cpu::{self, Scene, Trilinear};
use voxview::method::Method;
use voxview::render::{BoxGeometry, RenderSettings, Sampling};
use voxview::transfer::preset::{self, Preset};
use voxview::transfer::{Classification, ControlPoint, IsoLayer, TransferFunction};
use voxview::volume::Volume;
use voxview::volume::io::{self, LoadOptions};

fn shipped() -> Vec<PathBuf> {
    preset::find_files(&root().join("presets")).expect("presets/")
}

/// The volume a preset was made for: a phantom address, or a file in the data folder.
fn volume_for(p: &Preset) -> Volume {
    let name = &p
        .dataset
        .as_ref()
        .expect("shipped presets name their dataset")
        .name;
    let source = if name.starts_with("phantom:") {
        name.clone()
    } else {
        let f = data_dir().join(name);
        assert!(
            f.exists(),
            "{} is missing: run scripts/fetch-datasets.sh",
            f.display()
        );
        f.to_string_lossy().into_owned()
    };
    io::load(&source, &LoadOptions::default()).expect("load")
}

fn render_gpu(v: &Volume, s: &RenderSettings, cam: &OrbitCamera, size: (u32, u32)) -> Vec<u8> {
    let mut px = common::render(v, Method::Raycast, s, cam, size).to_rgba8();
    px.iter_mut().skip(3).step_by(4).for_each(|a| *a = 255);
    px
}

#[test]
fn settings_round_trip_through_a_file() {
    let tf = TransferFunction::new(vec![
        ControlPoint {
            value: -200.0,
            color: [0.1, 0.2, 0.3],
            alpha: 0.0,
        },
        ControlPoint {
            value: 700.0,
            color: [1.0, 0.9, 0.8],
            alpha: 0.45,
        },
    ])
    .expect("tf");
    let mut s = RenderSettings::new(Classification::Lut(tf));
    s.layers = vec![IsoLayer {
        value: 300.0,
        color: [0.9, 0.8, 0.7],
        opacity: 0.6,
    }];
    s.shading.enabled = true;
    s.shading.gradient_step = 0.75;
    s.step = 0.3;
    s.jitter = false;
    s.sampling = Sampling::Adaptive;
    let cam = OrbitCamera {
        azimuth_deg: 12.5,
        elevation_deg: -33.0,
        distance: 2.2,
        orthographic: true,
        ..OrbitCamera::default()
    };
    for classification in [
        s.classification.clone(),
        Classification::ThesisGraph,
        Classification::ThesisWindow {
            color: [1.0, 0.5, 0.25, 0.5],
        },
        Classification::Absorption {
            color: [1.0, 1.0, 0.5],
            density: 0.2,
        },
    ] {
        // Refined segments with the first classification, adaptive ones with the others.
        let sampling = if matches!(classification, Classification::Lut(_)) {
            Sampling::Refined
        } else {
            Sampling::Adaptive
        };
        let s = RenderSettings {
            classification,
            sampling,
            ..s.clone()
        };
        let p = Preset::from_settings("round trip", Method::Raycast, &s, &cam, None);
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("p.toml");
        p.save(&path).expect("save");
        let back = Preset::load(&path).expect("load");
        assert_eq!(back, p);
        assert_eq!(back.settings(), s);
        assert_eq!(back.camera(), cam);
        // Saving again over it leaves one complete file and no temporary files behind.
        back.save(&path).expect("save again");
        assert_eq!(Preset::load(&path).expect("load"), p);
        assert_eq!(std::fs::read_dir(dir.path()).expect("dir").count(), 1);
    }
}

/// Compare against a committed snapshot; `UPDATE_SNAPSHOTS=1` writes it.
fn check_snapshot(name: &str, w: u32, h: u32, px: &[u8]) {
    let path = root()
        .join("tests/snapshots/presets")
        .join(format!("{name}.png"));
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
        std::fs::create_dir_all(path.parent().expect("parent")).expect("mkdir");
        voxview::metrics::write_png(&path, w, h, px).expect("write snapshot");
        return;
    }
    let (sw, sh, snap) = voxview::metrics::read_png(&path)
        .unwrap_or_else(|e| panic!("{e} (run with UPDATE_SNAPSHOTS=1 to create it)"));
    assert_eq!((sw, sh), (w, h), "{name}: snapshot size");
    let m = voxview::metrics::compare_rgba8(w, h, &snap, px).expect("metrics");
    assert!(
        m.flip_mean <= 0.02 && m.rmse <= 2.0,
        "{name}: differs from its snapshot: {m}"
    );
}

#[test]
fn every_shipped_preset_loads_matches_its_dataset_and_renders() {
    let files = shipped();
    assert!(files.len() >= 8, "presets shipped: {files:?}");
    let (w, h) = (96, 96);
    for f in &files {
        let p = Preset::load(f).unwrap_or_else(|e| panic!("{e}"));
        let v = volume_for(&p);
        assert!(
            p.matches(&v, || preset::fingerprint(&v)),
            "{}: does not match its dataset",
            f.display()
        );
        let mut s = p.settings();
        s.jitter = false; // deterministic for the comparison
        let cam = p.camera();
        let gpu_px = render_gpu(&v, &s, &cam, (w, h));
        let scene = Scene {
            geometry: BoxGeometry::of(&v),
            range: v.range(),
            settings: &s,
            camera: &cam,
        };
        let mut ref_px = cpu::render(&Trilinear::new(&v), &scene, w, h).to_rgba8();
        ref_px.iter_mut().skip(3).step_by(4).for_each(|a| *a = 255);
        let m = voxview::metrics::compare_rgba8(w, h, &ref_px, &gpu_px).expect("metrics");
        // Iso-surfaces on noisy scans flip single silhouette pixels between f32 and f64, so
        // the bound is on the share of pixels within 2 LSB, plus FLIP for the whole image.
        let close = gpu_px
            .chunks(4)
            .zip(ref_px.chunks(4))
            .filter(|(a, b)| (0..3).all(|k| a[k].abs_diff(b[k]) <= 2))
            .count() as f64
            / f64::from(w * h);
        eprintln!(
            "{}: GPU vs reference {m}; {:.2} % within 2 LSB",
            f.display(),
            100.0 * close
        );
        assert!(
            close >= 0.99 && m.rmse <= 1.0 && m.flip_mean <= 0.01,
            "{}: GPU vs reference {m}, {close}",
            f.display()
        );
        // Something is drawn: at least 5 % of the pixels differ from the background.
        let bg = s.background.map(|c| (c * 255.0).round() as i32);
        let drawn = gpu_px
            .chunks(4)
            .filter(|p| (0..3).any(|k| (i32::from(p[k]) - bg[k]).abs() > 8))
            .count();
        assert!(
            drawn * 20 >= (w * h) as usize,
            "{}: only {drawn} pixels drawn",
            f.display()
        );
        // The CT is GPL-2 data: its renders are not committed, so no snapshot for it.
        let dataset = &p.dataset.as_ref().expect("dataset").name;
        if !dataset.starts_with("cranium") {
            let stem = f
                .strip_prefix(root().join("presets"))
                .expect("under presets/");
            let name = stem.with_extension("").to_string_lossy().replace('/', "--");
            check_snapshot(&name, w, h, &gpu_px);
        }
    }
}

fn error_of(text: &str) -> String {
    match Preset::parse(text, Path::new("bad.toml")) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

const GOOD: &str = r#"version = 1
name = "t"

[transfer]
kind = "lut"
points = [
  { value = 0.0, color = [0.0, 0.0, 0.0], alpha = 0.0 },
  { value = 1.0, color = [1.0, 1.0, 1.0], alpha = 0.5 },
]
"#;

#[test]
fn malformed_presets_get_errors_naming_file_line_and_field() {
    assert!(Preset::parse(GOOD, Path::new("good.toml")).is_ok());
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "alpha = 0.5 }",
            "alpha = 1.5 }",
            &["bad.toml", "line 8", "alpha", "[0, 1]"],
        ),
        (
            "kind = \"lut\"",
            "kind = 5",
            &["bad.toml", "line 5", "kind"],
        ),
        (
            "kind = \"lut\"",
            "kind = \"rainbow\"",
            &["transfer.kind", "rainbow"],
        ),
        (
            "kind = \"lut\"",
            "kind = \"lut\"\ncolourmap = \"hot\"",
            &["line 6", "unknown field", "colourmap"],
        ),
        (
            "name = \"t\"",
            "name = \"t\"\n[render]\nstep = -1.0",
            &["line 4", "step", "positive"],
        ),
        (
            "name = \"t\"",
            "name = \"t\"\n[camera]\ndistance = 0",
            &["distance"],
        ),
        (
            "name = \"t\"",
            "name = \"t\"\n[render]\nsampling = \"smart\"",
            &["line 4", "sampling", "smart"],
        ),
        (
            "version = 1",
            "version = 4",
            &["bad.toml", "version 4 is newer", "reads version 3"],
        ),
        ("version = 1\n", "", &["version", "missing"]),
        ("name = \"t\"", "name = ", &["bad.toml", "line 2"]),
        (
            "points = [",
            "colormap = \"plasma\"\npoints = [",
            &["colormap", "plasma", "known"],
        ),
        (
            "[transfer]",
            "[[layers]]\nvalue = 1.0\ncolor = [1.0, 1.0]\nopacity = 1.0\n[transfer]",
            &["line 6", "color"],
        ),
    ];
    for (from, to, words) in cases {
        assert!(GOOD.contains(from), "test case does not apply: {from}");
        let text = GOOD.replacen(from, to, 1);
        let e = error_of(&text);
        for w in *words {
            assert!(e.contains(w), "error for {to:?} lacks '{w}': {e}");
        }
    }
    // Five layers is one too many.
    let mut text = GOOD.to_string();
    for _ in 0..5 {
        text += "[[layers]]\nvalue = 0.5\ncolor = [1.0, 1.0, 1.0]\nopacity = 1.0\n";
    }
    assert!(error_of(&text).contains("at most 4"));
    let missing = Preset::load(Path::new("/no/such/preset.toml")).expect_err("missing");
    assert!(missing.to_string().contains("file not found"));
}

#[test]
fn a_bad_preset_stops_the_render_and_writes_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, GOOD.replace("alpha = 0.5", "alpha = 7")).expect("write");
    let out = dir.path().join("out.png");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_voxview"))
        .args([
            "render",
            "--volume",
            "phantom:box:8",
            "--method",
            "reference",
            "--preset",
        ])
        .arg(&bad)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run");
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("bad.toml") && e.contains("line 8"), "{e}");
    assert!(!out.exists(), "nothing is written for a bad preset");
}

/// Mutated preset text (byte flips, truncations) is accepted or refused with an error; it never
/// panics.
#[test]
fn mutated_presets_never_panic() {
    let seeds: Vec<String> = shipped()
        .iter()
        .map(|f| std::fs::read_to_string(f).expect("read"))
        .collect();
    let mut state = 99u64;
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 33) as usize
    };
    let (mut ok, mut err) = (0, 0);
    for seed in &seeds {
        for _ in 0..150 {
            let mut b = seed.clone().into_bytes();
            let i = next() % b.len();
            match next() % 3 {
                0 => b[i] = b"0123456789-.=[]{}\" \nxe"[next() % 22],
                1 => b.truncate(i),
                _ => {
                    b.remove(i);
                }
            }
            let text = String::from_utf8_lossy(&b);
            match Preset::parse(&text, Path::new("m.toml")) {
                Ok(p) => {
                    ok += 1;
                    let _ = p.settings();
                }
                Err(e) => {
                    err += 1;
                    assert!(e.to_string().starts_with("m.toml: "));
                }
            }
        }
    }
    assert!(ok > 50 && err > 50, "{ok} accepted, {err} refused");
}

#[test]
fn an_imported_slicer_preset_renders_the_ct_recognisably() {
    let xml =
        std::fs::read_to_string(root().join("tests/data/slicer-presets.xml")).expect("fixture");
    let imported = voxview::transfer::import::slicer_preset(&xml, "Test-CT-Bone").expect("import");
    let ours = Preset::load(&root().join("presets/cranium/ct-bone.toml")).expect("ct-bone");
    let v = volume_for(&ours);
    let cam = ours.camera();
    let (w, h) = (96, 96);
    let mask = |p: &Preset| -> Vec<bool> {
        let mut s = p.settings();
        s.jitter = false;
        render_gpu(&v, &s, &cam, (w, h))
            .chunks(4)
            .map(|q| q[0].max(q[1]).max(q[2]) > 40)
            .collect()
    };
    let (a, b) = (mask(&imported), mask(&ours));
    let inter = a.iter().zip(&b).filter(|(x, y)| **x && **y).count();
    let union = a.iter().zip(&b).filter(|(x, y)| **x || **y).count();
    let iou = inter as f64 / union.max(1) as f64;
    eprintln!("imported Slicer bone vs our bone preset: silhouette IoU {iou:.3}");
    assert!(union > (w * h / 10) as usize, "the skull is drawn");
    assert!(
        iou >= 0.8,
        "the imported preset shows the same skull: IoU {iou:.3}"
    );
}

/// Every table's fields have defaults: a table may give any subset of them.
#[test]
fn partial_tables_take_the_defaults_for_the_rest() {
    let text = "version = 1\nname = \"partial\"\n[transfer]\nkind = \"thesis-graph\"\n\
                [render]\nstep = 0.25\n[camera]\nazimuth_deg = 30.0\n[shading]\nenabled = true\n";
    let p = Preset::parse(text, Path::new("partial.toml")).expect("a partial preset parses");
    let d = Preset::parse(
        "version = 1\nname = \"d\"\n[transfer]\nkind = \"thesis-graph\"\n",
        Path::new("d.toml"),
    )
    .expect("defaults");
    assert_eq!(p.camera().azimuth_deg, 30.0);
    assert_eq!(
        OrbitCamera {
            azimuth_deg: 30.0,
            ..d.camera()
        },
        p.camera()
    );
    assert_eq!(p.settings().step, 0.25);
    assert!(p.settings().shading.enabled);
    assert_eq!(p.settings().background, d.settings().background);
    assert_eq!(p.method(), Method::Raycast);
    // And it renders: the command line with a preset whose [camera] holds only azimuth_deg.
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("partial.toml");
    std::fs::write(
        &file,
        "version = 1\nname = \"az\"\n[transfer]\nkind = \"thesis-graph\"\n[camera]\nazimuth_deg = 45.0\n",
    )
    .expect("write");
    let out = dir.path().join("az.png");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_voxview"))
        .args([
            "render",
            "--volume",
            "phantom:gaussian:16",
            "--size",
            "24x24",
        ])
        .arg("--preset")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.exists());
}
