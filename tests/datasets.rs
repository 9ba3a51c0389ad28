//! `voxview info --json` on the real scans of the dataset list reports the right dimensions,
//! spacing, voxel type and value range. The scans are fetched by `scripts/fetch-datasets.sh`
//! (the README's test command runs it); `VOXVIEW_DATA` points elsewhere if set.

mod common;

use common::data_dir;
use std::process::Command;

fn info(file: &str) -> serde_json::Value {
    let path = data_dir().join(file);
    assert!(
        path.exists(),
        "{} is missing: run scripts/fetch-datasets.sh first",
        path.display()
    );
    let out = Command::new(env!("CARGO_BIN_EXE_voxview"))
        .args(["info", "--json"])
        .arg(&path)
        .output()
        .expect("run voxview");
    assert!(
        out.status.success(),
        "voxview info {file} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON")
}

fn check(file: &str, dims: [u64; 3], spacing: [f64; 3], ty: &str, range: [f64; 2]) {
    let j = info(file);
    let got_dims: Vec<u64> = j["dims"]
        .as_array()
        .expect("dims")
        .iter()
        .filter_map(serde_json::Value::as_u64)
        .collect();
    assert_eq!(got_dims, dims, "{file}: dims");
    let got_spacing: Vec<f64> = j["spacing"]
        .as_array()
        .expect("spacing")
        .iter()
        .filter_map(serde_json::Value::as_f64)
        .collect();
    assert_eq!(got_spacing.len(), 3, "{file}: spacing");
    for (g, e) in got_spacing.iter().zip(spacing) {
        assert!(
            (g - e).abs() < 5e-4,
            "{file}: spacing {got_spacing:?}, expected {spacing:?}"
        );
    }
    assert_eq!(j["voxel_type"], ty, "{file}: voxel type");
    let got_range: Vec<f64> = j["range"]
        .as_array()
        .expect("range")
        .iter()
        .filter_map(serde_json::Value::as_f64)
        .collect();
    assert_eq!(got_range, range, "{file}: range");
    let voxels = dims.iter().product::<u64>();
    assert_eq!(
        j["histogram"]["bins"].as_u64().map(|b| b > 0),
        Some(true),
        "{file}: histogram"
    );
    assert_eq!(j["voxels"].as_u64(), Some(voxels), "{file}: voxel count");
}

#[test]
fn ct_head_in_hounsfield_units() {
    check(
        "cranium.nhdr",
        [256, 256, 108],
        [0.957, 0.957, 1.5],
        "i16",
        [-1024.0, 2986.0],
    );
    let j = info("cranium.nhdr");
    assert_eq!(j["spacing_unit"], "millimetre");
}

#[test]
fn mri_head_small_volpack() {
    check(
        "brainsmall.den",
        [128, 128, 84],
        [1.0, 1.0, 1.0],
        "u8",
        [0.0, 202.0],
    );
    assert_eq!(info("brainsmall.den")["spacing_unit"], "unspecified");
}

#[test]
fn mri_colin27_nifti_gz() {
    check(
        "ch2.nii.gz",
        [181, 217, 181],
        [1.0, 1.0, 1.0],
        "u8",
        [0.0, 254.0],
    );
}

#[test]
fn mri_anisotropic_nifti_gz() {
    check(
        "KmeansTest_T1UCharRaw.nii.gz",
        [128, 128, 62],
        [2.0, 2.0, 3.0],
        "i16",
        [0.0, 255.0],
    );
}

#[test]
fn ct_raw_with_command_line_layout_matches_the_header() {
    let path = data_dir().join("cranium_256x256x108_i16.raw");
    let out = Command::new(env!("CARGO_BIN_EXE_voxview"))
        .args([
            "info",
            "--json",
            "--dims",
            "256x256x108",
            "--type",
            "i16",
            "--spacing",
            "0.9570312,0.9570312,1.5",
        ])
        .arg(&path)
        .output()
        .expect("run voxview");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let raw: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let nhdr = info("cranium.nhdr");
    for key in ["dims", "spacing", "voxel_type", "range", "histogram"] {
        assert_eq!(raw[key], nhdr[key], "{key}");
    }
}
