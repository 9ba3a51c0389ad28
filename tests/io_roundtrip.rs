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
