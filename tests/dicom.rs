//! DICOM series: the real CT written as series with what real exports vary (shuffled files,
//! per-slice rescale, enhanced multi-frame, implicit VR, MONOCHROME1, oblique), read back
//! voxel-for-voxel with its geometry; pydicom's own test files (CT, MR in several transfer
//! syntaxes, RT dose multi-frame, a DICOMDIR); and every bad input a clear error.

mod common;

use std::path::{Path, PathBuf};

use glam::{DMat3, DVec3};
use voxview::volume::io::dicom::{self, Scan};
use voxview::volume::io::dicom_export::{Compression, Export, write_series};
use voxview::volume::io::{self, LoadOptions};
use voxview::volume::{Volume, VoxelData};

const CT: &str = "cranium.nhdr";

fn pydicom(name: &str) -> PathBuf {
    let p = common::data_dir().join("pydicom").join(name);
    assert!(
        p.exists(),
        "{} missing: run scripts/fetch-dicom-testfiles.sh",
        p.display()
    );
    p
}

fn load(path: &Path) -> Result<Volume, String> {
    io::load_path(path, &LoadOptions::default()).map_err(|e| e.to_string())
}

fn load_series(path: &Path, series: &str) -> Result<Volume, String> {
    let opts = LoadOptions {
        series: Some(series.into()),
        ..LoadOptions::default()
    };
    io::load_path(path, &opts).map_err(|e| e.to_string())
}

fn scan(path: &Path) -> Scan {
    dicom::scan(path).expect("scan")
}

/// The CT, cropped in z to keep the series small (every axis still more than one voxel).
fn ct() -> Volume {
    common::load_data(CT)
}

fn assert_same_geometry(a: &Volume, b: &Volume, tol: f64) {
    assert_eq!(a.dims(), b.dims());
    let (pa, pb) = (a.placement(), b.placement());
    assert!(
        (pa.spacing - pb.spacing).abs().max_element() < tol,
        "spacing {:?} vs {:?}",
        pa.spacing,
        pb.spacing
    );
    assert!(
        (pa.origin - pb.origin).abs().max_element() < tol,
        "origin {:?} vs {:?}",
        pa.origin,
        pb.origin
    );
    let d = (pa.axes - pb.axes).to_cols_array();
    assert!(
        d.iter().all(|x| x.abs() < tol),
        "axes {:?} vs {:?}",
        pa.axes,
        pb.axes
    );
}

#[test]
fn the_ct_as_a_shuffled_series_with_per_slice_rescale_reads_back_voxel_for_voxel() {
    let v = ct();
    let dir = tempfile::tempdir().expect("tempdir");
    let ex = Export {
        vary_rescale: true,
        shuffle: Some(7),
        window: Some([40.0, 400.0]),
        ..Export::default()
    };
    let files = write_series(&v, dir.path(), &ex).expect("write");
    assert_eq!(files.len(), v.dims()[2]);
    // Something that is not DICOM in the same folder is counted and ignored.
    std::fs::write(dir.path().join("README.txt"), "not an image").expect("write");
    let s = scan(dir.path());
    assert_eq!(s.series.len(), 1);
    assert_eq!(s.not_dicom, 1);
    assert_eq!(s.series[0].slices, v.dims()[2]);
    assert_eq!(s.series[0].dims(), v.dims());
    let back = load(dir.path()).expect("load");
    // HU integers in i16 range stay i16, identical to the NRRD's voxels.
    assert!(matches!(back.data(), VoxelData::I16(_)));
    assert_eq!(back.data(), v.data(), "voxels differ");
    assert_same_geometry(&back, &v, 1e-6);
    assert_eq!(back.display_window(), Some([40.0, 400.0]));
    assert_eq!(back.range(), v.range());
}

#[test]
fn an_enhanced_multi_frame_object_and_implicit_vr_monochrome1_read_back_the_same() {
    let v = ct();
    for ex in [
        Export {
            multi_frame: true,
            vary_rescale: true,
            ..Export::default()
        },
        Export {
            implicit: true,
            monochrome1: true,
            shuffle: Some(3),
            ..Export::default()
        },
    ] {
        let dir = tempfile::tempdir().expect("tempdir");
        write_series(&v, dir.path(), &ex).expect("write");
        let back = load(dir.path()).unwrap_or_else(|e| panic!("{ex:?}: {e}"));
        assert_eq!(back.data(), v.data(), "{ex:?}: voxels differ");
        assert_same_geometry(&back, &v, 1e-6);
    }
}

/// JPEG Lossless (process 14, first-order prediction) as PACS archives store CT: the encoder in
/// `io::jpeg_lossless` and dicom-rs's decoder are independent, so a voxel-for-voxel round trip
/// checks both; dcm2niix decodes the same files below.
#[test]
fn the_ct_as_jpeg_lossless_reads_back_voxel_for_voxel() {
    let v = ct();
    for ex in [
        Export {
            compression: Compression::JpegLossless,
            vary_rescale: true,
            shuffle: Some(5),
            ..Export::default()
        },
        Export {
            compression: Compression::JpegLossless,
            multi_frame: true,
            monochrome1: true,
            ..Export::default()
        },
    ] {
        let dir = tempfile::tempdir().expect("tempdir");
        let files = write_series(&v, dir.path(), &ex).expect("write");
        // Compressed, as the syntax promises (the CT's noise costs bits; air does not).
        let bytes: u64 = files
            .iter()
            .map(|f| std::fs::metadata(f).expect("file").len())
            .sum();
        let native = (v.voxel_count() * 2) as u64;
        assert!(
            bytes < native * 7 / 10,
            "{bytes} bytes for {native} bytes of pixels"
        );
        let s = scan(dir.path());
        assert_eq!(s.series.len(), 1);
        let back = load(dir.path()).unwrap_or_else(|e| panic!("{ex:?}: {e}"));
        assert_eq!(back.data(), v.data(), "{ex:?}: voxels differ");
        assert_same_geometry(&back, &v, 1e-6);
    }
}

/// JPEG Baseline (8-bit, lossy) as old MR and secondary-capture archives hold it: the MRI
/// (Colin27, 8-bit) written at quality 95 by the `image` crate's encoder. dicom-rs's decoder
/// (jpeg-decoder) must give each slice what an independent decoder (the `image` crate's,
/// zune-jpeg) gives, within one grey level (IDCT rounding); the volume must be the MRI within
/// the codec's loss, in place and in order.
#[test]
fn the_mri_as_jpeg_baseline_decodes_as_an_independent_decoder_does() {
    use dicom_pixeldata::PixelDecoder;
    let v = common::load_data("ch2.nii.gz");
    assert!(matches!(v.data(), VoxelData::U8(_)));
    let dir = tempfile::tempdir().expect("tempdir");
    let ex = Export {
        compression: Compression::JpegBaseline(95),
        modality: "MR".into(),
        shuffle: Some(9),
        ..Export::default()
    };
    let files = write_series(&v, dir.path(), &ex).expect("write");
    let mut worst = 0i32;
    for f in files.iter().step_by(6) {
        let obj = dicom_object::open_file(f).expect("open");
        let ours = obj.decode_pixel_data().expect("decode").into_data();
        let fragment = &obj
            .element(dicom_dictionary_std::tags::PIXEL_DATA)
            .expect("pixels")
            .fragments()
            .expect("encapsulated")[0];
        let theirs = image::load_from_memory_with_format(fragment, image::ImageFormat::Jpeg)
            .expect("image decodes the fragment")
            .into_luma8();
        assert_eq!(ours.len(), theirs.len());
        for (a, b) in ours.iter().zip(theirs.as_raw()) {
            worst = worst.max((i32::from(*a) - i32::from(*b)).abs());
        }
    }
    assert!(
        worst <= 1,
        "the two JPEG decoders differ by up to {worst} grey levels"
    );
    let back = load(dir.path()).expect("load");
    assert!(matches!(back.data(), VoxelData::U8(_)));
    assert_same_geometry(&back, &v, 1e-6);
    let (VoxelData::U8(a), VoxelData::U8(b)) = (back.data(), v.data()) else {
        unreachable!()
    };
    let n = a.len() as f64;
    let rmse = (a
        .iter()
        .zip(b)
        .map(|(&x, &y)| (f64::from(x) - f64::from(y)).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    // Quality 95 on an MRI: about one grey level; a slice out of order would be tens.
    println!("JPEG Baseline q95 round trip: RMSE {rmse:.3} grey levels, decoders within {worst}");
    assert!(rmse < 1.5, "RMSE {rmse:.3} grey levels against the MRI");
}

#[test]
fn an_oblique_series_keeps_its_orientation_and_maps_voxels_to_patient_positions() {
    let v = ct();
    let rotation = DMat3::from_axis_angle(DVec3::new(1.0, 1.0, 0.3).normalize(), 0.45);
    let dir = tempfile::tempdir().expect("tempdir");
    let ex = Export {
        rotation,
        shuffle: Some(11),
        ..Export::default()
    };
    let files = write_series(&v, dir.path(), &ex).expect("write");
    let back = load(dir.path()).expect("load");
    assert_eq!(back.data(), v.data());
    let axes = back.placement().axes;
    let want = rotation * v.placement().axes;
    let d = (axes - want).to_cols_array();
    assert!(d.iter().all(|x| x.abs() < 1e-9), "{axes:?} vs {want:?}");
    // Every file's Image Position (Patient) is where world_from_voxel puts its slice's first
    // voxel (read independently of the loader, through dicom-object).
    let m = back.world_from_voxel();
    for f in files.iter().take(10) {
        let obj = dicom_object::open_file(f).expect("open");
        let ipp = obj
            .element(dicom_dictionary_std::tags::IMAGE_POSITION_PATIENT)
            .expect("ipp")
            .to_multi_float64()
            .expect("floats");
        let ipp = DVec3::new(ipp[0], ipp[1], ipp[2]);
        let k = (ipp - back.placement().origin).dot(axes.z_axis) / back.spacing().z;
        assert!((k - k.round()).abs() < 1e-6, "slice index {k}");
        let p = m.transform_point3(DVec3::new(0.0, 0.0, k.round()));
        assert!((p - ipp).length() < 1e-6, "{p} vs {ipp}");
    }
}

#[test]
fn a_missing_slice_and_inconsistent_sizes_are_refused_with_where() {
    let v = ct();
    let dir = tempfile::tempdir().expect("tempdir");
    let ex = Export {
        drop_slice: Some(40),
        shuffle: Some(1),
        ..Export::default()
    };
    write_series(&v, dir.path(), &ex).expect("write");
    let e = load(dir.path()).expect_err("a missing slice");
    assert!(
        e.contains("missing slices") && e.contains("1 between"),
        "{e}"
    );

    // Two stacks of different sizes under one Series Instance UID.
    let dir = tempfile::tempdir().expect("tempdir");
    let small = io::load("phantom:sphere:16", &LoadOptions::default()).expect("phantom");
    write_series(&small, &dir.path().join("a"), &Export::default()).expect("write");
    let large = io::load("phantom:sphere:20", &LoadOptions::default()).expect("phantom");
    write_series(&large, &dir.path().join("b"), &Export::default()).expect("write");
    let e = load(dir.path()).expect_err("inconsistent sizes");
    assert!(e.contains("inconsistent slice sizes"), "{e}");
}

#[test]
fn two_series_in_one_folder_are_listed_and_picked_by_number_or_uid() {
    let v = ct();
    let sphere = io::load("phantom:sphere:24", &LoadOptions::default()).expect("phantom");
    let dir = tempfile::tempdir().expect("tempdir");
    write_series(
        &v,
        dir.path(),
        &Export {
            series_uid: "1.2.3.4.1".into(),
            series_number: 2,
            description: "head".into(),
            shuffle: Some(5),
            ..Export::default()
        },
    )
    .expect("write");
    write_series(
        &sphere,
        dir.path(),
        &Export {
            series_uid: "1.2.3.4.2".into(),
            series_number: 1,
            description: "sphere".into(),
            shuffle: Some(6),
            ..Export::default()
        },
    )
    .expect("write");
    let s = scan(dir.path());
    assert_eq!(s.series.len(), 2);
    // Ordered by series number.
    assert_eq!(s.series[0].description, "sphere");
    assert_eq!(s.series[1].description, "head");
    let e = load(dir.path()).expect_err("two series");
    assert!(e.contains("2 series") && e.contains("--series"), "{e}");
    assert_eq!(load_series(dir.path(), "2").expect("2").dims(), v.dims());
    assert_eq!(
        load_series(dir.path(), "1.2.3.4.2").expect("uid").dims(),
        sphere.dims()
    );
    let e = load_series(dir.path(), "3").expect_err("no third");
    assert!(e.contains("there are 2 series"), "{e}");
    let e = load_series(dir.path(), "9.9.9").expect_err("no such uid");
    assert!(e.contains("no series has this UID"), "{e}");
}

#[test]
fn pydicom_ct_and_mr_load_with_their_geometry_and_values() {
    // Expected values from pydicom 3.0.2 (pixel_array × slope + intercept).
    let ct = load(&pydicom("CT_small.dcm")).expect("CT_small");
    assert_eq!(ct.dims(), [128, 128, 1]);
    assert!(matches!(ct.data(), VoxelData::I16(_)));
    assert_eq!(ct.range(), [-896.0, 1167.0]);
    let sum: f64 = (0..128 * 128).map(|i| ct.value(i % 128, i / 128, 0)).sum();
    assert_eq!(sum, -1_950_906.0);
    let p = ct.placement();
    assert!((p.origin - DVec3::new(-158.135803, -179.035797, -75.699997)).length() < 1e-9);
    assert!((p.spacing.x - 0.661468).abs() < 1e-12 && (p.spacing.y - 0.661468).abs() < 1e-12);

    let mr = load(&pydicom("MR_small.dcm")).expect("MR_small");
    assert_eq!(mr.dims(), [64, 64, 1]);
    assert_eq!(mr.range(), [127.0, 2145.0]);
    assert_eq!(mr.display_window(), Some([600.0, 1600.0]));
    // The same image in other transfer syntaxes decodes to the same voxels.
    for f in [
        "MR_small_implicit.dcm",
        "MR_small_bigendian.dcm",
        "MR_small_expb.dcm",
        "MR_small_RLE.dcm",
        "MR_small_padded.dcm",
    ] {
        let other = load(&pydicom(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert_eq!(other.data(), mr.data(), "{f}");
        assert_same_geometry(&other, &mr, 1e-9);
    }
}

#[test]
fn pydicom_rt_dose_multi_frame_places_its_frames_from_the_grid_offsets() {
    let dose = load(&pydicom("rtdose.dcm")).expect("rtdose");
    assert_eq!(dose.dims(), [10, 10, 15]);
    assert!(matches!(dose.data(), VoxelData::F32(_)));
    // Grid Frame Offset Vector 0, 5, …, 70 mm; Pixel Spacing 10 mm.
    assert!(
        (dose.spacing() - DVec3::new(10.0, 10.0, 5.0))
            .abs()
            .max_element()
            < 1e-9
    );
    let [lo, hi] = dose.range();
    assert!(
        (lo - 0.795).abs() < 1e-6 && (hi - 1.254).abs() < 1e-6,
        "{lo} {hi}"
    );
    let other = load(&pydicom("rtdose_expb.dcm")).expect("rtdose_expb");
    assert_eq!(other.data(), dose.data(), "big endian");
    // dicom-rs decodes 8- and 16-bit RLE only: 32-bit RLE is refused up front, by name.
    let e = load(&pydicom("rtdose_rle.dcm")).expect_err("32-bit RLE");
    assert!(e.contains("RLE Lossless with 32-bit samples"), "{e}");
}

#[test]
fn a_dicomdir_lists_its_series_and_splits_a_series_by_orientation() {
    let s = scan(&pydicom("dicomdirtests/DICOMDIR"));
    assert!(s.series.len() >= 5, "{} series", s.series.len());
    let total: usize = s.series.iter().map(|x| x.files).sum();
    assert!(total >= 20, "{total} images");
    // The folder scan finds the same images.
    let by_folder = scan(&pydicom("dicomdirtests"));
    let total_folder: usize = by_folder.series.iter().map(|x| x.files).sum();
    assert_eq!(total_folder, total);
    // Every series loads with its listed dimensions, except the one "Routine Brain" CT whose
    // four files are two pairs 200 mm apart (the test tree keeps only some of its slices): it
    // is refused as missing slices.
    let mut refused = Vec::new();
    for (i, series) in s.series.iter().enumerate() {
        match load_series(&pydicom("dicomdirtests/DICOMDIR"), &(i + 1).to_string()) {
            Ok(v) => assert_eq!(v.dims(), series.dims(), "{}", series.label()),
            Err(e) => {
                assert!(e.contains("missing slices"), "{}: {e}", series.label());
                refused.push(series.description.clone());
            }
        }
    }
    assert_eq!(refused, ["Routine Brain"]);
}

#[test]
fn monochrome1_is_inverted_so_that_bright_is_high() {
    // A MONOCHROME1 CR from the DICOMDIR tree, against its stored values read through
    // dicom-pixeldata directly and rescaled: v = min + max − (stored × slope + intercept).
    let s = scan(&pydicom("dicomdirtests"));
    let (i, cr) = s
        .series
        .iter()
        .enumerate()
        .find(|(_, x)| x.modality == "CR")
        .expect("a CR series");
    assert_eq!(cr.files, 1);
    let v = load_series(&pydicom("dicomdirtests"), &(i + 1).to_string()).expect("CR");
    let file = walk_for_series(&pydicom("dicomdirtests"), &cr.uid);
    let obj = dicom_object::open_file(&file).expect("open");
    use dicom_pixeldata::PixelDecoder;
    let number = |tag| obj.element(tag).ok().and_then(|e| e.to_float64().ok());
    let slope = number(dicom_dictionary_std::tags::RESCALE_SLOPE).unwrap_or(1.0);
    let intercept = number(dicom_dictionary_std::tags::RESCALE_INTERCEPT).unwrap_or(0.0);
    let data: Vec<f64> = obj
        .decode_pixel_data()
        .expect("decode")
        .data()
        .chunks_exact(2)
        .map(|c| f64::from(u16::from_le_bytes([c[0], c[1]])) * slope + intercept)
        .collect();
    let lo = data.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = data.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let [nx, _, _] = v.dims();
    for (k, &d) in data.iter().enumerate() {
        let got = v.value(k % nx, k / nx, 0);
        // Stored as f32 (the rescale is not integral).
        assert!(
            (got - (lo + hi - d)).abs() < 1e-3 * (1.0 + d.abs()),
            "pixel {k}: {got} vs {}",
            lo + hi - d
        );
    }
}

fn walk_for_series(dir: &Path, uid: &str) -> PathBuf {
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("dir").flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if let Ok(o) = dicom_object::OpenFileOptions::new()
                .read_until(dicom_dictionary_std::tags::PIXEL_DATA)
                .open_file(&p)
                && o.element(dicom_dictionary_std::tags::SERIES_INSTANCE_UID)
                    .ok()
                    .and_then(|e| e.to_str().ok())
                    .is_some_and(|s| s.trim() == uid)
            {
                return p;
            }
        }
    }
    panic!("no file of series {uid}");
}

#[test]
fn bad_dicom_input_gets_a_clear_error() {
    // Unsupported transfer syntaxes name themselves.
    for (f, name) in [
        ("MR_small_jpeg_ls_lossless.dcm", "JPEG-LS Lossless"),
        ("MR_small_jp2klossless.dcm", "JPEG 2000"),
    ] {
        let e = load(&pydicom(f)).expect_err(f);
        assert!(e.contains(name) && e.contains("not decoded"), "{f}: {e}");
    }
    // A truncated pixel data element.
    let e = load(&pydicom("MR_truncated.dcm")).expect_err("truncated");
    assert!(
        e.contains("truncated") || e.contains("cannot read") || e.contains("cannot decode"),
        "{e}"
    );
    // 12-bit JPEG (extended process): the decoder says which feature it lacks.
    let e = load(&pydicom("JPGExtended.dcm")).expect_err("12-bit JPEG");
    assert!(
        e.contains("unsupported") && e.contains("SamplePrecision(12)") && !e.contains("corrupt"),
        "{e}"
    );
    // Colour is not a scalar volume.
    let e = load(&pydicom("SC_rgb_rle.dcm")).expect_err("rgb");
    assert!(e.contains("colour"), "{e}");
    // A folder without DICOM: its files are counted.
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("a.txt"), "x").expect("write");
    std::fs::write(dir.path().join("b.bin"), [0u8; 300]).expect("write");
    let e = load(dir.path()).expect_err("no DICOM");
    assert!(
        e.contains("no DICOM image series") && e.contains("2 non-DICOM files ignored"),
        "{e}"
    );
    // A DICOM object without an image.
    let e = load(&pydicom("rtplan.dcm")).expect_err("no image");
    assert!(e.contains("without an image"), "{e}");
}

#[test]
fn a_mutated_dicom_header_is_an_error_or_a_volume_never_a_panic() {
    let original = std::fs::read(pydicom("MR_small.dcm")).expect("read");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("m.dcm");
    let mut rng = common::Rng(0xD1C0);
    let header_end = 132 + 2000;
    let (mut ok, mut err) = (0, 0);
    // dicom-rs zero-fills a buffer of an element's declared length before reading it, so a
    // mutated length costs up to a second here: 150 cases.
    for case in 0..150 {
        let mut bytes = original.clone();
        let n = 1 + (rng.f() * 4.0) as usize;
        for _ in 0..n {
            let at = 132 + (rng.f() * (header_end - 132) as f64) as usize;
            bytes[at] = (rng.f() * 256.0) as u8;
        }
        if case % 10 == 0 {
            bytes.truncate(132 + (rng.f() * original.len() as f64) as usize);
        }
        std::fs::write(&path, &bytes).expect("write");
        let r = std::panic::catch_unwind(|| load(&path));
        match r {
            Ok(Ok(v)) => {
                ok += 1;
                assert!(v.voxel_count() > 0);
            }
            Ok(Err(e)) => {
                err += 1;
                assert!(
                    e.contains("m.dcm"),
                    "case {case}: the error names no file: {e}"
                );
            }
            Err(_) => panic!("case {case}: loading panicked"),
        }
    }
    assert!(ok > 0 && err > 0, "{ok} loaded, {err} refused");
}

/// `dcm2niix` (Debian's, which `scripts/test.sh` installs) on the same series: its NIfTI, read
/// by voxview's NIfTI loader (RAS), must put every voxel at the patient position (LPS) voxview's
/// DICOM reader gives it, within 1e-3 mm, with the same value.
#[test]
fn dcm2niix_places_every_voxel_where_the_dicom_reader_does() {
    use glam::{DMat4, DVec4};
    let v = ct();
    let rotation = DMat3::from_axis_angle(DVec3::new(0.2, 1.0, 0.1).normalize(), 0.35);
    let cases = [
        (
            "axial",
            Export {
                shuffle: Some(21),
                ..Export::default()
            },
        ),
        (
            "oblique",
            Export {
                rotation,
                shuffle: Some(22),
                ..Export::default()
            },
        ),
        (
            "enhanced",
            Export {
                multi_frame: true,
                ..Export::default()
            },
        ),
        (
            "jpeg-lossless",
            Export {
                compression: Compression::JpegLossless,
                shuffle: Some(23),
                vary_rescale: true,
                ..Export::default()
            },
        ),
    ];
    for (name, ex) in cases {
        let dir = tempfile::tempdir().expect("tempdir");
        let series = dir.path().join("series");
        write_series(&v, &series, &ex).expect("write");
        let ours = load(&series).expect("load");
        let out = dir.path().join("nii");
        std::fs::create_dir_all(&out).expect("mkdir");
        let run = std::process::Command::new("dcm2niix")
            .args(["-z", "n", "-b", "n", "-f", "x", "-o"])
            .arg(&out)
            .arg(&series)
            .output()
            .expect("dcm2niix not found: scripts/test.sh installs it (apt-get install dcm2niix)");
        assert!(
            run.status.success(),
            "{name}: dcm2niix failed: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        let nii: Vec<PathBuf> = std::fs::read_dir(&out)
            .expect("dir")
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|e| e == "nii"))
            .collect();
        assert_eq!(nii.len(), 1, "{name}: dcm2niix wrote {nii:?}");
        let theirs = load(&nii[0]).expect("nifti");
        let ras_to_lps = DMat4::from_diagonal(DVec4::new(-1.0, -1.0, 1.0, 1.0));
        let m_theirs = ras_to_lps * theirs.world_from_voxel();
        let m_ours = ours.world_from_voxel();
        // Our voxel index → theirs: a signed permutation with integer offsets.
        let q = m_theirs.inverse() * m_ours;
        let qr = DMat4::from_cols_array(&q.to_cols_array().map(f64::round));
        let d = (m_theirs * qr - m_ours).to_cols_array();
        assert!(
            d.iter().all(|x| x.abs() < 1e-3),
            "{name}: voxel-to-patient transforms differ by {d:?}\nours {m_ours:?}\ntheirs {m_theirs:?}"
        );
        let mut dims_sorted = ours.dims();
        dims_sorted.sort_unstable();
        let mut theirs_sorted = theirs.dims();
        theirs_sorted.sort_unstable();
        assert_eq!(dims_sorted, theirs_sorted, "{name}");
        let [nx, ny, nz] = ours.dims();
        let mut worst = 0.0f64;
        for z in (0..nz).step_by(3) {
            for y in (0..ny).step_by(5) {
                for x in (0..nx).step_by(5) {
                    let j = qr.transform_point3(DVec3::new(x as f64, y as f64, z as f64));
                    let value = theirs.value(j.x as usize, j.y as usize, j.z as usize);
                    worst = worst.max((value - ours.value(x, y, z)).abs());
                }
            }
        }
        assert!(worst < 1e-3, "{name}: values differ by up to {worst}");
    }
}

/// The CT opened from a DICOM series renders the image the NRRD CT renders (the bone preset,
/// ray casting, 128²): RMSE in 8-bit steps.
#[test]
fn the_ct_series_renders_the_image_of_the_nrrd_ct() {
    use voxview::method::Method;
    let v = ct();
    let dir = tempfile::tempdir().expect("tempdir");
    let ex = Export {
        vary_rescale: true,
        shuffle: Some(99),
        ..Export::default()
    };
    write_series(&v, dir.path(), &ex).expect("write");
    let series = load(dir.path()).expect("load");
    let preset = common::preset("cranium/ct-bone.toml");
    let (settings, cam) = (preset.settings(), preset.camera());
    let a = common::render(&v, Method::Raycast, &settings, &cam, (128, 128)).to_rgba8();
    let b = common::render(&series, Method::Raycast, &settings, &cam, (128, 128)).to_rgba8();
    let se: f64 = a
        .iter()
        .zip(&b)
        .map(|(&x, &y)| (f64::from(x) - f64::from(y)).powi(2))
        .sum();
    let rmse = (se / a.len() as f64).sqrt();
    assert!(rmse <= 0.5, "RMSE {rmse} LSB");
    assert!(a.iter().any(|&x| x > 0), "the image is not empty");
}

/// A gantry tilt (each slice offset along its rows in proportion to its position) is resampled
/// onto the first slice's grid: exactly for a shift of one pixel a slice, and as bilinear
/// interpolation of the untilted slices (the CPU reference's trilinear sampler of the original
/// volume, at whole slices) for 15°; the volume says so in its note.
#[test]
fn a_gantry_tilt_is_resampled_onto_the_first_slices_grid() {
    use voxview::cpu::{Sampler, Trilinear};
    let v = ct();
    let spacing = v.spacing();
    let [nx, ny, nz] = v.dims();
    let geo = voxview::render::BoxGeometry::of(&v);
    let original = Trilinear::new(&v);
    for (degrees, exact) in [
        ((spacing.x / spacing.z).atan().to_degrees(), true),
        (15.0, false),
    ] {
        let dir = tempfile::tempdir().expect("tempdir");
        let ex = Export {
            tilt_degrees: degrees,
            shuffle: Some(3),
            ..Export::default()
        };
        write_series(&v, dir.path(), &ex).expect("write");
        let t = load(dir.path()).expect("a tilted series loads");
        assert_eq!(t.dims(), v.dims());
        let note = t.note().unwrap_or_default();
        assert!(
            note.contains("gantry tilt") && note.contains(&format!("{degrees:.2}°")),
            "{note}"
        );
        // Slice k of the file is shifted by k × shift pixels along x.
        let shift = spacing.z * degrees.to_radians().tan() / spacing.x;
        let (mut worst, mut compared, mut moved) = (0.0f64, 0, 0);
        for k in (0..nz).step_by(7) {
            for j in (0..ny).step_by(9) {
                for i in (0..nx).step_by(3) {
                    let x = i as f64 - k as f64 * shift;
                    if x < 0.0 || x > (nx - 1) as f64 {
                        continue;
                    }
                    let want = if exact {
                        v.value(x.round() as usize, j, k)
                    } else {
                        let c = DVec3::new(x, j as f64, k as f64);
                        original.value((c + DVec3::splat(0.5)) * spacing - geo.half)
                    };
                    let got = t.value(i, j, k);
                    worst = worst.max((got - want).abs());
                    compared += 1;
                    moved += usize::from((v.value(i, j, k) - got).abs() > 50.0);
                }
            }
        }
        eprintln!("tilt {degrees:.2}°: worst {worst} over {compared} voxels, {moved} moved");
        let bound = if exact { 0.0 } else { 0.5 };
        assert!(worst <= bound, "tilt {degrees:.2}°: values off by {worst}");
        assert!(
            compared > 1000 && moved > 100,
            "{compared} compared, {moved} moved"
        );
    }
    // Offsets that are not a tilt's line are still refused: one slice moved 3 mm sideways.
    let dir = tempfile::tempdir().expect("tempdir");
    let files = write_series(&v, dir.path(), &Export::default()).expect("write");
    let victim = files[files.len() / 2].clone();
    let mut o = dicom_object::open_file(&victim).expect("open");
    let ipp = o
        .element(dicom_dictionary_std::tags::IMAGE_POSITION_PATIENT)
        .expect("ipp")
        .to_multi_float64()
        .expect("floats");
    o.put(dicom_core::DataElement::new(
        dicom_dictionary_std::tags::IMAGE_POSITION_PATIENT,
        dicom_core::VR::DS,
        dicom_core::PrimitiveValue::from(format!("{}\\{}\\{}", ipp[0] + 3.0, ipp[1], ipp[2])),
    ));
    o.write_to_file(&victim).expect("write");
    let e = load(dir.path()).expect_err("one slice off");
    assert!(e.contains("not in proportion"), "{e}");
}
