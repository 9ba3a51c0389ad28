//! Every writer's output reads back identical: voxels, dimensions, type, value map and placement.

use std::path::Path;

use glam::{DMat3, DVec3};
use voxview::volume::io::{self, DiskType, Endian, LoadOptions, RawSpec};
use voxview::volume::phantom;
use voxview::volume::{Placement, SpacingUnit, ValueMap, Volume, VoxelData, VoxelType};

/// Deterministic test volumes of every voxel type, with odd dimensions and anisotropic spacing.
fn volumes() -> Vec<Volume> {
    let dims = [7, 5, 3];
    let n = 7 * 5 * 3;
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    let placement = Placement::with_spacing(DVec3::new(0.5, 0.75, 1.25));
    let mut out = vec![
        Volume::new(
            "u8",
            dims,
            VoxelData::U8((0..n).map(|_| next() as u8).collect()),
            ValueMap::IDENTITY,
            placement,
        ),
        Volume::new(
            "u16",
            dims,
            VoxelData::U16((0..n).map(|_| next() as u16).collect()),
            ValueMap::IDENTITY,
            placement,
        ),
        Volume::new(
            "i16",
            dims,
            VoxelData::I16((0..n).map(|_| next() as i16).collect()),
            ValueMap::IDENTITY,
            placement,
        ),
    ];
    for spec in ["marschner-lobb:9x10x11", "shepp-logan:16", "gaussian:8"] {
        out.push(phantom::from_spec(spec).expect("phantom"));
    }
    out
}

fn assert_same(a: &Volume, b: &Volume, what: &str) {
    assert_same_voxels(a, b, what);
    // In the frame the file stores (NIfTI converts LPS to RAS).
    let pa = a
        .placement()
        .in_frame(b.placement().patient)
        .unwrap_or(*a.placement());
    let (oa, ob) = (pa.origin, b.placement().origin);
    assert!(
        (oa - ob).abs().max_element() <= 1e-6,
        "{what}: origin {oa} vs {ob}"
    );
}

/// Voxels, type, range and spacing (formats without an origin: raw, QVIS).
fn assert_same_voxels(a: &Volume, b: &Volume, what: &str) {
    assert_eq!(a.dims(), b.dims(), "{what}: dims");
    assert_eq!(a.voxel_type(), b.voxel_type(), "{what}: type");
    assert_eq!(a.data(), b.data(), "{what}: voxels");
    if a.value_map().is_identity() {
        assert_eq!(a.range(), b.range(), "{what}: range");
    } else {
        // NIfTI stores the slope and intercept as f32.
        let (ra, rb) = (a.range(), b.range());
        assert!(
            (ra[0] - rb[0]).abs() <= 1e-6 && (ra[1] - rb[1]).abs() <= 1e-6,
            "{what}: range"
        );
    }
    let (sa, sb) = (a.spacing(), b.spacing());
    assert!(
        (sa - sb).abs().max_element() <= 1e-6 * sa.max_element(),
        "{what}: spacing {sa} vs {sb}"
    );
}

fn load(path: &Path) -> Volume {
    io::load_path(path, &LoadOptions::default())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn raw_round_trip() {
    let dir = tempfile::tempdir().expect("tempdir");
    for v in volumes() {
        let p = dir.path().join(format!("{}.raw", v.name.replace(':', "_")));
        io::raw::save(&v, &p).expect("save");
        let spec = RawSpec {
            dims: v.dims(),
            ty: DiskType::from(v.voxel_type()),
            endian: Endian::Little,
            spacing: Some(v.spacing()),
            header_bytes: 0,
        };
        let back = io::load_path(
            &p,
            &LoadOptions {
                raw: Some(spec),
                ..LoadOptions::default()
            },
        )
        .expect("load");
        assert_same_voxels(&v, &back, "raw");
    }
}

#[test]
fn nrrd_round_trips_attached_and_detached_raw_and_gzip() {
    let dir = tempfile::tempdir().expect("tempdir");
    for v in volumes() {
        let stem = v.name.replace(':', "_");
        for gzip in [false, true] {
            let p = dir.path().join(format!("{stem}-{gzip}.nrrd"));
            io::nrrd::save(&v, &p, gzip).expect("save");
            assert_same(&v, &load(&p), &format!("nrrd gzip={gzip} {stem}"));
            let h = dir.path().join(format!("{stem}-{gzip}.nhdr"));
            let d = dir.path().join(format!("{stem}-{gzip}.data"));
            io::nrrd::save_detached(&v, &h, &d, gzip).expect("save");
            assert_same(&v, &load(&h), &format!("nhdr gzip={gzip} {stem}"));
        }
    }
}

#[test]
fn metaimage_round_trips_mhd_mha_and_zlib() {
    let dir = tempfile::tempdir().expect("tempdir");
    for v in volumes() {
        let stem = v.name.replace(':', "_");
        for (ext, compress) in [("mhd", false), ("mha", false), ("mha", true), ("mhd", true)] {
            let p = dir.path().join(format!("{stem}-{compress}.{ext}"));
            io::metaimage::save(&v, &p, compress).expect("save");
            assert_same(&v, &load(&p), &format!("{ext} compress={compress} {stem}"));
        }
    }
}

#[test]
fn nifti_round_trips_and_keeps_the_value_map() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut vols = volumes();
    // A quantized phantom: u16 voxels with a slope and intercept back to phantom units.
    vols.push(phantom::from_spec("marschner-lobb:12:u16").expect("phantom"));
    for v in vols {
        let stem = v.name.replace(':', "_");
        for ext in ["nii", "nii.gz"] {
            let p = dir.path().join(format!("{stem}.{ext}"));
            io::nifti::save(&v, &p).expect("save");
            let back = load(&p);
            assert_same(&v, &back, &format!("{ext} {stem}"));
            let (a, b) = (v.value_map(), back.value_map());
            assert!(
                (a.slope - b.slope).abs() <= 1e-7 * a.slope.abs(),
                "{ext} slope"
            );
            assert!((a.intercept - b.intercept).abs() <= 1e-7, "{ext} intercept");
        }
    }
}

#[test]
fn qvis_and_den_round_trip() {
    let dir = tempfile::tempdir().expect("tempdir");
    for v in volumes() {
        let stem = v.name.replace(':', "_");
        let dat = dir.path().join(format!("{stem}.dat"));
        if v.voxel_type() == VoxelType::I16 {
            assert!(io::qvis::save(&v, &dat).is_err(), "QVIS has no i16");
        } else {
            io::qvis::save(&v, &dat).expect("save");
            assert_same_voxels(&v, &load(&dat), &format!("qvis {stem}"));
        }
        if v.voxel_type() == VoxelType::U8 {
            let den = dir.path().join(format!("{stem}.den"));
            io::den::save(&v, &den).expect("save");
            let back = load(&den);
            assert_eq!(back.data(), v.data());
            assert_eq!(back.dims(), v.dims());
        }
    }
}

#[test]
fn oriented_placement_round_trips_through_nrrd_metaimage_and_nifti() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rot = DMat3::from_rotation_z(0.3) * DMat3::from_rotation_x(-0.2);
    let v = Volume::new(
        "oriented",
        [4, 3, 2],
        VoxelData::I16((0..24).map(|i| i * 100 - 1024).collect()),
        ValueMap::IDENTITY,
        Placement {
            spacing: DVec3::new(0.9, 0.8, 2.5),
            origin: DVec3::new(-120.0, 30.5, 7.25),
            axes: rot,
            unit: SpacingUnit::Millimetre,
            patient: voxview::volume::PatientFrame::Lps,
        },
    );
    for name in ["o.nrrd", "o.mha", "o.nii"] {
        let p = dir.path().join(name);
        match name {
            "o.nrrd" => io::nrrd::save(&v, &p, false),
            "o.mha" => io::metaimage::save(&v, &p, false),
            _ => io::nifti::save(&v, &p),
        }
        .expect("save");
        let back = load(&p);
        assert_same(&v, &back, name);
        // Each format keeps the patient position of every voxel (NIfTI stores RAS, the
        // others LPS).
        let (a, b) = (
            v.patient_from_voxel().expect("LPS"),
            back.patient_from_voxel()
                .unwrap_or_else(|| panic!("{name}: the patient frame is lost")),
        );
        let probe = DVec3::new(3.0, 2.0, 1.0);
        let d = a.transform_point3(probe) - b.transform_point3(probe);
        assert!(
            d.length() < 1e-4,
            "{name}: patient_from_voxel differs by {d}"
        );
    }
}

/// The NIfTI-1, NIfTI-2, pair, 4D and Analyze files nibabel wrote
/// (`scripts/make-nifti-fixtures.py`) read with nibabel's shape, voxels and affine.
#[test]
fn nifti_variants_read_as_nibabel_reads_them() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/nifti");
    let expected: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("expected.json")).expect("expected.json"),
    )
    .expect("json");
    let expected = expected.as_object().expect("object");
    let with_timepoint = |t: Option<usize>| LoadOptions {
        timepoint: t,
        ..LoadOptions::default()
    };
    let mut checked = 0;
    for (name, e) in expected {
        if name == "n1-5d.nii" {
            continue;
        }
        let shape: Vec<usize> = e["shape"]
            .as_array()
            .expect("shape")
            .iter()
            .map(|v| v.as_u64().expect("int") as usize)
            .collect();
        let affine: Vec<Vec<f64>> = e["affine"]
            .as_array()
            .expect("affine")
            .iter()
            .map(|r| {
                r.as_array()
                    .expect("row")
                    .iter()
                    .map(|x| x.as_f64().expect("f"))
                    .collect()
            })
            .collect();
        let times = shape.get(3).copied().unwrap_or(1);
        // A pair opens from either half.
        let mut paths = vec![dir.join(name)];
        if let Some(stem) = name.strip_suffix(".hdr") {
            paths.push(dir.join(format!("{stem}.img")));
        }
        if let Some(stem) = name.strip_suffix(".img.gz") {
            paths.push(dir.join(format!("{stem}.hdr.gz")));
        }
        for path in &paths {
            for t in 1..=times {
                let v = io::load_path(path, &with_timepoint(Some(t)))
                    .unwrap_or_else(|err| panic!("{}: {err}", path.display()));
                let what = format!("{} volume {t}", path.display());
                assert_eq!(v.dims().to_vec(), shape[..3].to_vec(), "{what}: dims");
                for (x, y, z) in [
                    (0, 0, 0),
                    (6, 0, 0),
                    (0, 4, 0),
                    (0, 0, 3),
                    (6, 4, 3),
                    (3, 2, 1),
                ] {
                    let want = (x + 10 * y + 100 * z + 1000 * (t - 1)) as f64;
                    assert_eq!(v.value(x, y, z), want, "{what}: voxel ({x}, {y}, {z})");
                }
                if name.starts_with("analyze") {
                    // No orientation: spacing only (nibabel's affine is its own guess).
                    assert!(v.patient_from_voxel().is_none(), "{what}: no patient frame");
                    for (i, row) in affine.iter().take(3).enumerate() {
                        let s = v.spacing()[i];
                        assert!((s - row[i].abs()).abs() < 1e-6, "{what}: spacing {i}");
                    }
                    assert!(
                        v.note().is_some_and(|n| n.contains("Analyze")),
                        "{what}: note"
                    );
                    continue;
                }
                // nibabel's affine is RAS; voxview's patient frame is LPS.
                let m = v.patient_from_voxel().expect("patient frame");
                for (r, row) in affine.iter().take(3).enumerate() {
                    let flip = if r < 2 { -1.0 } else { 1.0 };
                    for (c, a) in row.iter().enumerate() {
                        let (got, want) = (m.col(c)[r], flip * a);
                        assert!(
                            (got - want).abs() < 1e-5,
                            "{what}: patient_from_voxel[{r}][{c}] {got} vs {want}"
                        );
                    }
                }
                if times > 1 {
                    let note = v.note().expect("a 4D file has a note");
                    assert!(note.contains(&format!("{times} volumes")), "{what}: {note}");
                }
            }
            checked += 1;
        }
        if times > 1 {
            // The first volume by default; one past the last is refused, naming the count.
            let v = io::load_path(&dir.join(name), &with_timepoint(None)).expect("default");
            assert_eq!(
                v.value(1, 1, 1),
                111.0,
                "{name}: the first volume by default"
            );
            for bad in [0, times + 1] {
                let err = io::load_path(&dir.join(name), &with_timepoint(Some(bad)))
                    .expect_err("out of range")
                    .to_string();
                assert!(err.contains(&format!("holds {times}")), "{name}: {err}");
            }
        }
    }
    assert_eq!(checked, 13, "files and halves checked");
    // A 5D file (a component axis) is refused, naming the axis.
    let err = io::load_path(&dir.join("n1-5d.nii"), &LoadOptions::default())
        .expect_err("5D")
        .to_string();
    assert!(err.contains("dim[5] = 2"), "{err}");
    // --timepoint on a format with one volume is an error, not ignored.
    let tmp = tempfile::tempdir().expect("tempdir");
    let nrrd = tmp.path().join("v.nrrd");
    io::nrrd::save(&volumes()[0], &nrrd, false).expect("save");
    let err = io::load_path(&nrrd, &with_timepoint(Some(2)))
        .expect_err("timepoint on NRRD")
        .to_string();
    assert!(err.contains("--timepoint"), "{err}");
    // Half a pair is an error naming what is missing.
    for (keep, missing) in [("pair1.hdr", "pair1.img"), ("pair1.img", "pair1.hdr")] {
        std::fs::copy(dir.join(keep), tmp.path().join(keep)).expect("copy");
        let err = io::load_path(&tmp.path().join(keep), &LoadOptions::default())
            .expect_err("half a pair")
            .to_string();
        let ext = &missing[missing.len() - 4..];
        assert!(
            err.contains(ext) && err.contains("missing"),
            "{keep}: {err}"
        );
        std::fs::remove_file(tmp.path().join(keep)).expect("rm");
    }
}
