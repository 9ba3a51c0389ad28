//! The command line: `info` output and clear errors for bad arguments and files.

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
    ];
    for (args, want) in cases {
        let o = voxview(args);
        assert!(!o.status.success(), "{args:?} succeeded");
        let e = stderr(&o);
        assert!(e.contains(want), "{args:?}: expected '{want}' in: {e}");
        assert!(!e.contains("panicked"), "{args:?} panicked: {e}");
    }
}
