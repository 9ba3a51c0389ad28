//! The command line: `info` output and clear errors for bad arguments and files.

use std::path::Path;
use std::process::{Command, Output};

fn voxview(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_voxview"))
        .args(args)
        .output()
        .expect("run voxview")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn info_json_on_a_phantom() {
    let o = voxview(&["info", "--json", "phantom:marschner-lobb:41"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(j["dims"], serde_json::json!([41, 41, 41]));
    assert_eq!(j["voxel_type"], "f32");
    assert_eq!(j["spacing"], serde_json::json!([0.05, 0.05, 0.05]));
    let r = j["range"].as_array().expect("range");
    assert!(r[0].as_f64().expect("min") >= 0.0 && r[1].as_f64().expect("max") <= 1.0);
    assert!(j["load_ms"].as_f64().is_some());
}

#[test]
fn info_text_names_the_fields() {
    let o = voxview(&["info", "phantom:shepp-logan:32:u8"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    for w in [
        "dimensions",
        "32 × 32 × 32",
        "voxel type   u8",
        "value map",
        "range",
        "histogram",
        "load time",
    ] {
        assert!(text.contains(w), "missing '{w}' in:\n{text}");
    }
}

#[test]
fn bad_arguments_are_clear_errors() {
    let cases: &[(&[&str], &str)] = &[
        (&["info", "/no/such/file.nii"], "file not found"),
        (&["info", "phantom:teapot"], "unknown phantom 'teapot'"),
        (&["info", "phantom:box:0"], "each side must be"),
        (&["info", "x.raw", "--dims", "10x10"], "--dims '10x10'"),
        (
            &["info", "x.raw", "--dims", "4x4x4", "--type", "u12"],
            "--type 'u12'",
        ),
        (&["info", "x.raw", "--type", "u8"], "needs --dims"),
        (
            &[
                "info",
                "x.raw",
                "--dims",
                "4x4x4",
                "--type",
                "u8",
                "--spacing",
                "1,0,1",
            ],
            "positive",
        ),
        (
            &[
                "info", "x.raw", "--dims", "4x4x4", "--type", "u8", "--endian", "middle",
            ],
            "--endian 'middle'",
        ),
        (&["info", "--bogus", "phantom:box"], "--bogus"),
        // The window's scripted runs, refused before a window opens.
        (&["--ui-bench", "3"], "--ui-bench 3: at least 5 frames"),
        (
            &["--resize-stress", "2", "--ui-bench", "10"],
            "--resize-stress runs on its own",
        ),
        (
            &["--resize-stress", "x"],
            "invalid value 'x' for '--resize-stress <N>'",
        ),
        (
            &["--screenshots", "/proc/no/such/dir"],
            "--screenshots /proc/no/such/dir: cannot create it",
        ),
        (
            &[
                "--resize-stress",
                "2",
                "--screenshot-dir",
                "/proc/no/such/dir",
            ],
            "--screenshot-dir /proc/no/such/dir: cannot create it",
        ),
    ];
    for (args, want) in cases {
        let o = voxview(args);
        assert!(!o.status.success(), "{args:?} succeeded");
        let e = stderr(&o);
        assert!(e.contains(want), "{args:?}: expected '{want}' in: {e}");
        assert!(!e.contains("panicked"), "{args:?} panicked: {e}");
    }
}

#[test]
fn render_writes_a_png_and_refuses_impossible_values() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("ml.png");
    let out_s = out.to_str().expect("utf-8 path");
    let o = voxview(&[
        "render",
        "--volume",
        "phantom:marschner-lobb:24",
        "--method",
        "reference",
        "--size",
        "32x24",
        "--deterministic",
        "--iso",
        "0.5",
        "--shade",
        "--tf",
        "none",
        "--out",
        out_s,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (w, h, px) = voxview::metrics::read_png(&out).expect("png");
    assert_eq!((w, h), (32, 24));
    assert!(
        px.chunks(4).any(|p| p[0] > 50),
        "the iso-surface is visible"
    );
    let cases: &[(&[&str], &str)] = &[
        (&["--step", "0"], "step must be a positive"),
        (&["--step", "-1"], "step must be a positive"),
        (&["--size", "0x10"], "each side must be"),
        (&["--size", "big"], "not WxH"),
        (&["--distance", "0"], "distance must be positive"),
        (&["--blend", "sum"], "--blend 'sum'"),
        (&["--iso", "abc"], "--iso 'abc'"),
        (&["--tf", "rainbow"], "--tf 'rainbow'"),
        (&["--frobnicate"], "--frobnicate"),
        (&["--crop", "0,1,0,1,0.7,0.2"], "keeps nothing"),
        (&["--clip", "0,0,0,1"], "normal must not be zero"),
        (
            &["--gradient-opacity", "0:2"],
            "--gradient-opacity '0:2': gradient opacity point 1: factor 2 is not in [0, 1]",
        ),
        (&["--gradient-opacity", "5"], "'5' is not GRADIENT:FACTOR"),
        (&["--gradient-opacity", "a:1"], "'a' is not a number"),
        (&["--clip", "1,0"], "needs four"),
        (&["--clip", "1,0,0,x"], "four numbers"),
        (&["--clip", "1,0,0,inf"], "must be finite"),
        (
            &[
                "--clip", "1,0,0,0", "--clip", "1,0,0,0", "--clip", "1,0,0,0", "--clip", "1,0,0,0",
                "--clip", "1,0,0,0", "--clip", "1,0,0,0", "--clip", "1,0,0,0",
            ],
            "at most 6 clip planes",
        ),
    ];
    for (extra, want) in cases {
        let mut args = vec![
            "render",
            "--volume",
            "phantom:box:8",
            "--method",
            "reference",
            "--out",
            out_s,
        ];
        args.extend_from_slice(extra);
        let o = voxview(&args);
        assert!(!o.status.success(), "{extra:?} succeeded");
        let e = stderr(&o);
        assert!(e.contains(want), "{extra:?}: expected '{want}' in: {e}");
    }
    let o = voxview(&["render", "--volume", "phantom:box:8", "--out", "/tmp/x.jpg"]);
    assert!(stderr(&o).contains("must name a .png"), "{}", stderr(&o));
}

/// A CSV file's header and rows, split at commas (bench.csv quotes nothing).
fn csv_table(csv: &str) -> (Vec<&str>, Vec<Vec<&str>>) {
    let mut lines = csv.lines().map(|l| l.split(',').collect::<Vec<_>>());
    let header = lines.next().expect("header");
    (header, lines.collect())
}

#[test]
fn bench_writes_csv_markdown_and_a_plot_and_error_falls_with_the_step() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().to_str().expect("utf-8");
    let o = voxview(&[
        "bench",
        "--volume",
        "phantom:gaussian:24",
        "--steps",
        "2,0.5",
        "--sample-at",
        "start,mid",
        "--classification",
        "post,pre",
        "--sampling",
        "fixed,adaptive",
        "--size",
        "32x32",
        "--runs",
        "1",
        "--out",
        out,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(dir.path().join("bench.csv")).expect("csv");
    let (header, rows) = csv_table(&csv);
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    assert_eq!(
        rows.len(),
        20,
        "3 methods × (2 sample positions post-classified + pre-integrated) × 2 steps, and \
         adaptive ray casting (midpoints, post-classified) × 2 steps:\n{csv}"
    );
    let adaptive: Vec<&Vec<&str>> = rows
        .iter()
        .filter(|r| r[col("sampling")] == "adaptive")
        .collect();
    assert_eq!(adaptive.len(), 2, "{csv}");
    assert!(adaptive.iter().all(|r| r[col("method")] == "raycast"
        && r[col("classification")] == "post"
        && r[col("sample_at")] == "mid"));
    for method in ["raycast", "slice-view", "slice-object"] {
        for (class, at) in [("post", "start"), ("post", "mid"), ("pre", "ends")] {
            let rmse: Vec<f64> = rows
                .iter()
                .filter(|r| {
                    r[col("method")] == method
                        && r[col("classification")] == class
                        && r[col("sample_at")] == at
                        && r[col("sampling")] == "fixed"
                })
                .map(|r| r[col("rmse_lsb")].parse().expect("rmse"))
                .collect();
            assert_eq!(rmse.len(), 2, "{method} {class} {at}:\n{csv}");
            assert!(
                rmse[1] <= rmse[0],
                "{method} {at}: error falls as the step shrinks: {rmse:?}"
            );
        }
    }
    assert!(dir.path().join("bench.md").exists());
    let table = std::fs::read_to_string(dir.path().join("equal_error.md")).expect("table");
    assert_eq!(
        table.lines().filter(|l| l.starts_with("| phantom")).count(),
        3,
        "one row per error target:\n{table}"
    );
    let (w, h, _) =
        voxview::metrics::read_png(&dir.path().join("time_vs_error_phantom_gaussian_24.png"))
            .expect("plot");
    assert_eq!((w, h), (900, 600));
    let bad = voxview(&[
        "bench",
        "--volume",
        "phantom:box:8",
        "--methods",
        "splat",
        "--out",
        out,
    ]);
    assert!(
        stderr(&bad).contains("--methods: 'splat'"),
        "{}",
        stderr(&bad)
    );
    let bad = voxview(&[
        "bench",
        "--volume",
        "phantom:box:8",
        "--sample-at",
        "mid,end",
        "--out",
        out,
    ]);
    assert!(
        !bad.status.success() && stderr(&bad).contains("--sample-at: 'end'"),
        "{}",
        stderr(&bad)
    );
    let bad = voxview(&[
        "bench",
        "--volume",
        "phantom:box:8",
        "--sampling",
        "fixed,smart",
        "--out",
        out,
    ]);
    assert!(
        !bad.status.success() && stderr(&bad).contains("--sampling: 'smart'"),
        "{}",
        stderr(&bad)
    );
}

/// `--shading on,off` measures each shading against its own reference and compares the two
/// in shading.md; unshaded configurations take one gradient source.
#[test]
fn bench_measures_shaded_and_unshaded_each_against_its_own_reference() {
    let dir = tempfile::tempdir().expect("tempdir");
    let run = |shading: &str, sub: &str| {
        let out = dir.path().join(sub);
        let o = voxview(&[
            "bench",
            "--volume",
            "phantom:gaussian:24",
            "--methods",
            "raycast,slice-view",
            "--steps",
            "2,0.5",
            "--gradients",
            "on-the-fly,precomputed",
            "--shading",
            shading,
            "--size",
            "32x32",
            "--runs",
            "2",
            "--out",
            out.to_str().expect("utf-8"),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        out
    };
    let both = run("on,off", "both");
    let csv = std::fs::read_to_string(both.join("bench.csv")).expect("csv");
    let (header, rows) = csv_table(&csv);
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let count = |shading: &str| rows.iter().filter(|r| r[col("shading")] == shading).count();
    assert_eq!(
        (count("on"), count("off")),
        (8, 4),
        "2 methods × 2 steps, × 2 gradient sources where shaded:\n{csv}"
    );
    // The unshaded rows' errors are those of a run with shading off alone (the same
    // reference), and differ from the shaded rows'.
    let off = run("off", "off");
    let alone = std::fs::read_to_string(off.join("bench.csv")).expect("csv");
    let errors = |text: &str, shading: &str| -> Vec<String> {
        csv_table(text)
            .1
            .into_iter()
            .filter(|r| r[col("shading")] == shading)
            .map(|r| {
                format!(
                    "{} {} {}",
                    r[col("method")],
                    r[col("step_voxels")],
                    r[col("rmse_lsb")]
                )
            })
            .collect()
    };
    assert_eq!(errors(&csv, "off"), errors(&alone, "off"));
    let shaded = errors(&csv, "on");
    for e in errors(&csv, "off") {
        assert!(!shaded.contains(&e), "{e}: as a shaded row's:\n{csv}");
    }
    assert!(
        !off.join("shading.md").exists(),
        "no comparison without both"
    );
    let cost = std::fs::read_to_string(both.join("shading.md")).expect("shading.md");
    assert_eq!(
        cost.lines().filter(|l| l.starts_with("| phantom")).count(),
        8,
        "each shaded configuration against its unshaded one:\n{cost}"
    );
    let table = std::fs::read_to_string(both.join("equal_error.md")).expect("table");
    for scene in ["shaded", "unshaded"] {
        assert_eq!(
            table
                .lines()
                .filter(|l| l.starts_with(&format!("| phantom:gaussian:24, {scene} |")))
                .count(),
            3,
            "one row per error target and shading:\n{table}"
        );
    }
    for file in ["shaded", "unshaded"] {
        let png = both.join(format!("time_vs_error_phantom_gaussian_24_{file}.png"));
        assert!(png.exists(), "{}", png.display());
    }
    let bad = voxview(&[
        "bench",
        "--volume",
        "phantom:box:8",
        "--shading",
        "on,maybe",
        "--out",
        both.to_str().expect("utf-8"),
    ]);
    assert!(
        !bad.status.success() && stderr(&bad).contains("--shading: 'maybe' is not on or off"),
        "{}",
        stderr(&bad)
    );
}

/// A phantom obeys the memory limit like a file: refused before it is sampled, naming the limit.
#[test]
fn phantoms_obey_the_memory_limit() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("p.png");
    let out_s = out.to_str().expect("utf-8 path");
    let o = voxview(&[
        "render",
        "--volume",
        "phantom:sphere:512",
        "--max-mib",
        "1",
        "--out",
        out_s,
    ]);
    assert!(!o.status.success(), "a 512³ phantom within 1 MiB");
    let e = stderr(&o);
    assert!(
        e.contains("more than the limit of 1048576 bytes"),
        "the limit is named: {e}"
    );
    assert!(!out.exists(), "nothing written");
    let o = voxview(&["info", "phantom:sphere:16", "--max-mib", "1"]);
    assert!(o.status.success(), "16³ fits in 1 MiB: {}", stderr(&o));
}

/// `render --out x.exr` writes 32-bit float RGBA and `compare` reads it, so errors below one
/// 8-bit step are measured: the ray caster against the f64 reference.
#[test]
fn float_images_measure_errors_below_one_8_bit_step() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = |n: &str| dir.path().join(n).to_str().expect("utf-8").to_string();
    let render = |method: &str, out: &str| {
        let o = voxview(&[
            "render",
            "--volume",
            "phantom:gaussian:16",
            "--size",
            "24x20",
            "--step",
            "0.5",
            "--deterministic",
            "--method",
            method,
            "--out",
            out,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    };
    render("raycast", &path("gpu.exr"));
    render("reference", &path("ref.exr"));
    let (w, h, gpu) =
        voxview::metrics::read_float(std::path::Path::new(&path("gpu.exr"))).expect("read exr");
    assert_eq!((w, h), (24, 20));
    assert!(
        gpu.iter()
            .all(|p| p[3] == 1.0 && p.iter().all(|c| c.is_finite()))
    );
    let o = voxview(&["compare", &path("gpu.exr"), &path("ref.exr")]);
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "{}", stderr(&o));
    let rmse: f64 = out
        .split_whitespace()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no RMSE in {out}"));
    // f32 against f64: far below one 8-bit step, and not rounded to zero.
    assert!(rmse > 0.0 && rmse < 0.05, "{out}");
    // Written exactly: the file holds the f32 values it was given.
    let px: Vec<[f32; 4]> = (0..6)
        .map(|i| [i as f32 / 7.0, 0.123_456_7, -0.5, 1.0])
        .collect();
    voxview::metrics::write_exr(std::path::Path::new(&path("x.exr")), 3, 2, &px).expect("write");
    let (_, _, back) =
        voxview::metrics::read_float(std::path::Path::new(&path("x.exr"))).expect("read");
    assert_eq!(back, px);
    // A broken file is an error naming it, and a wrong extension is refused.
    std::fs::write(path("bad.exr"), b"not an image").expect("write");
    let o = voxview(&["compare", &path("bad.exr"), &path("ref.exr")]);
    assert!(
        !o.status.success() && stderr(&o).contains("bad.exr"),
        "{}",
        stderr(&o)
    );
    let o = voxview(&[
        "render",
        "--volume",
        "phantom:box:4",
        "--out",
        &path("x.tiff"),
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains(".exr"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn timepoint_picks_a_volume_of_a_4d_nifti_and_says_so() {
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/nifti/n1-4d.nii");
    let o = voxview(&["info", "--json", "--timepoint", "3", file]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    // Volume 3 holds i + 10 j + 100 k + 2000 over a 7 × 5 × 4 grid.
    assert_eq!(j["range"], serde_json::json!([2000.0, 2346.0]));
    let note = j["note"].as_str().expect("note");
    assert!(
        note.contains("3 volumes") && note.contains("volume 3"),
        "{note}"
    );
    assert!(stderr(&o).contains("volume 3 is shown"), "{}", stderr(&o));
    let o = voxview(&["info", "--timepoint", "4", file]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("holds 3"), "{}", stderr(&o));
}

/// `convert` writes OME-Zarr and the other formats, `info` lists a store's levels, `--level`
/// and `--max-mib` pick one (the note says which and why), and bad requests are refused.
#[test]
fn convert_writes_ome_zarr_and_info_lists_its_levels() {
    let dir = tempfile::tempdir().expect("tmp");
    let store = dir.path().join("ml.zarr");
    let s = store.to_str().expect("utf8");
    let o = voxview(&["convert", "phantom:marschner-lobb:80", s, "--chunk", "32"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("3 levels") && out.contains("level 2: 20×20×20"),
        "{out}"
    );

    let o = voxview(&["info", s]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    for w in [
        "OME-Zarr 0.5 on Zarr v3",
        "80×80×80",
        "40×40×40",
        "zstd",
        "chunk ranges",
    ] {
        assert!(text.contains(w), "'{w}' missing from:\n{text}");
    }
    let o = voxview(&["info", "--json", "--level", "1", s]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(j["dims"], serde_json::json!([40, 40, 40]));
    assert_eq!(j["zarr"]["levels"].as_array().map(Vec::len), Some(3));
    assert!(stderr(&o).contains("level 1 of 3"), "{}", stderr(&o));
    // 80³ f32 is 2 MiB: a 1 MiB limit reads level 1 and says why.
    let o = voxview(&["info", "--json", "--max-mib", "1", s]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(j["dims"], serde_json::json!([40, 40, 40]));
    assert!(
        stderr(&o).contains("level 0 (80×80×80, 2 MiB) is over the limit of 1 MiB"),
        "{}",
        stderr(&o)
    );

    // The other formats by extension; NRRD reads back with the same voxels.
    let nrrd = dir.path().join("ml.nrrd");
    let o = voxview(&["convert", s, nrrd.to_str().expect("utf8"), "--level", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = voxview(&["info", "--json", nrrd.to_str().expect("utf8")]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(j["dims"], serde_json::json!([20, 20, 20]));

    for (args, expect) in [
        (vec!["convert", "phantom:box:8", s], "already exists"),
        (
            vec!["convert", "phantom:box:8", "x.xyz"],
            "the extension picks the format",
        ),
        (
            vec!["convert", "phantom:box:8", "y.zarr", "--chunk", "4"],
            "chunk size 4",
        ),
        (
            vec!["convert", "phantom:box:8", "y.zarr", "--levels", "0"],
            "--levels 0",
        ),
        (
            vec!["info", s, "--level", "3"],
            "--level 3: the store has 3 levels",
        ),
        (
            vec!["info", "phantom:box:8", "--level", "1"],
            "--level picks a level",
        ),
    ] {
        let o = voxview(&args);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(stderr(&o).contains(expect), "{args:?}: {}", stderr(&o));
    }
    assert!(!Path::new("y.zarr").exists());
}

/// `render --bricked` streams a store and says how it went (bricks, times, high-water marks);
/// its options without --bricked, a volume that is not a store, and bad budgets are refused.
#[test]
fn render_bricked_reports_its_bricks_and_refuses_what_does_not_apply() {
    let dir = tempfile::tempdir().expect("tmp");
    let store = dir.path().join("ml.zarr");
    let s = store.to_str().expect("utf8");
    let o = voxview(&["convert", "phantom:marschner-lobb:80", s, "--chunk", "32"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let png = dir.path().join("b.png");
    let p = png.to_str().expect("utf8");
    let common = ["render", "--size", "48x40", "--out", p];
    let o = voxview(&[&common[..], &["--volume", s, "--bricked", "--repeat", "2"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    for w in [
        "bricked: 3 levels",
        "0 failed",
        "full detail",
        "warm rendering of the settled view: median",
        "memory high-water: GPU",
    ] {
        assert!(err.contains(w), "'{w}' missing from:\n{err}");
    }
    let img = image::open(&png).expect("the image").to_rgba8();
    assert_eq!(img.dimensions(), (48, 40));

    for (args, expect) in [
        (
            vec!["--volume", "phantom:box:8", "--gpu-budget", "64"],
            "go with --bricked",
        ),
        (
            vec![
                "--volume",
                "phantom:box:8",
                "--method",
                "reference",
                "--repeat",
                "2",
            ],
            "--repeat times the GPU methods",
        ),
        (
            vec!["--volume", "phantom:box:8", "--bricked"],
            "--bricked renders OME-Zarr stores",
        ),
        (
            vec!["--volume", s, "--bricked", "--gpu-budget", "0"],
            "--gpu-budget 0",
        ),
        (
            vec!["--volume", s, "--bricked", "--level", "1"],
            "--bricked uses every level",
        ),
        (
            vec!["--volume", s, "--bricked", "--method", "slice-view"],
            "a bricked volume is ray cast",
        ),
    ] {
        let o = voxview(&[&common[..], &args[..]].concat());
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(stderr(&o).contains(expect), "{args:?}: {}", stderr(&o));
    }
}
