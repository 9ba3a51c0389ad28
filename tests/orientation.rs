//! Patient coordinates: each format's frame (DICOM and MetaImage LPS, NIfTI RAS, NRRD by its
//! `space`), the voxel-to-patient transform in LPS, and the anatomical letters at the edges of
//! the slice views — checked against the files' own headers, read here independently.

mod common;

use std::io::Read;

use glam::{DMat3, DVec3};
use voxview::inspect::{self, Axis, Convention, EdgeLabels, ViewFlip};
use voxview::volume::PatientFrame;
use voxview::volume::io::dicom_export::{Export, write_series};
use voxview::volume::io::{self, LoadOptions};

fn labels(l: &EdgeLabels) -> [&'static str; 4] {
    [l.left, l.right, l.top, l.bottom]
}

#[test]
fn colin27_is_ras_and_its_views_are_labelled_from_its_sform() {
    let path = common::data("ch2.nii.gz");
    let v = io::load(&path, &LoadOptions::default()).expect("load");
    assert_eq!(v.placement().patient, PatientFrame::Ras);
    // The sform read straight from the header (srow_x, srow_y, srow_z at 280, 296, 312).
    let mut bytes = Vec::new();
    flate2::read::GzDecoder::new(std::fs::File::open(&path).expect("open"))
        .take(348)
        .read_to_end(&mut bytes)
        .expect("gunzip");
    let f = |o: usize| f64::from(f32::from_le_bytes(bytes[o..o + 4].try_into().expect("4")));
    let sform_code = i16::from_le_bytes([bytes[254], bytes[255]]);
    assert!(sform_code > 0);
    let srow = |o: usize| [f(o), f(o + 4), f(o + 8), f(o + 12)];
    let (x, y, z) = (srow(280), srow(296), srow(312));
    // RAS → LPS: x and y negated.
    let m = v.patient_from_voxel().expect("patient");
    for (i, want) in [
        [-x[0], -y[0], z[0]],
        [-x[1], -y[1], z[1]],
        [-x[2], -y[2], z[2]],
        [-x[3], -y[3], z[3]],
    ]
    .iter()
    .enumerate()
    {
        let got = m.col(i).truncate();
        assert!(
            (got - DVec3::from_array(*want)).length() < 1e-4,
            "column {i}: {got} vs {want:?}"
        );
    }
    // Colin27's sform is diagonal with positive entries: voxel x → right, y → anterior, z →
    // superior; the views show x across and y down (axial), z up (coronal, sagittal).
    assert!(x[0] > 0.0 && y[1] > 0.0 && z[2] > 0.0);
    let axial = inspect::edge_labels(&v, Axis::Axial, ViewFlip::default()).expect("labels");
    assert_eq!(labels(&axial), ["L", "R", "P", "A"]);
    assert!(!axial.oblique);
    let coronal = inspect::edge_labels(&v, Axis::Coronal, ViewFlip::default()).expect("labels");
    assert_eq!(labels(&coronal), ["L", "R", "S", "I"]);
    let sagittal = inspect::edge_labels(&v, Axis::Sagittal, ViewFlip::default()).expect("labels");
    assert_eq!(labels(&sagittal), ["P", "A", "S", "I"]);
    // The hover readout gives patient millimetres.
    let r = inspect::readout(&v, [0, 0, 0]);
    let p = r.patient.expect("patient position");
    assert!((DVec3::from_array(p) - DVec3::new(-x[3], -y[3], z[3])).length() < 1e-4);
}

#[test]
fn the_dicom_ct_is_lps_and_an_oblique_series_is_labelled_as_such() {
    let ct = common::load_data("cranium.nhdr");
    // The NRRD CT states no space: no patient frame, no labels.
    assert_eq!(ct.placement().patient, PatientFrame::Unknown);
    assert!(inspect::edge_labels(&ct, Axis::Axial, ViewFlip::default()).is_none());
    assert!(inspect::readout(&ct, [1, 2, 3]).patient.is_none());
    for (degrees, oblique) in [(0.0, false), (0.5, false), (25.0, true)] {
        let dir = tempfile::tempdir().expect("tempdir");
        let rotation = DMat3::from_axis_angle(DVec3::Z, f64::to_radians(degrees));
        let ex = Export {
            rotation,
            ..Export::default()
        };
        write_series(&ct, dir.path(), &ex).expect("write");
        let v = io::load_path(dir.path(), &LoadOptions::default()).expect("load");
        assert_eq!(v.placement().patient, PatientFrame::Lps);
        // DICOM rows run to the patient's left, columns to the back, slices to the head.
        let axial = inspect::edge_labels(&v, Axis::Axial, ViewFlip::default()).expect("labels");
        assert_eq!(labels(&axial), ["R", "L", "A", "P"], "{degrees}°");
        assert_eq!(axial.oblique, oblique, "{degrees}°");
        let sagittal =
            inspect::edge_labels(&v, Axis::Sagittal, ViewFlip::default()).expect("labels");
        assert_eq!(labels(&sagittal), ["A", "P", "S", "I"], "{degrees}°");
    }
}

#[test]
fn nrrd_space_sets_the_frame_and_survives_a_round_trip_through_every_writer() {
    let dir = tempfile::tempdir().expect("tempdir");
    let raw = dir.path().join("v.raw");
    std::fs::write(&raw, (0..24u8).collect::<Vec<_>>()).expect("write");
    for (space, frame, x_letter) in [
        ("left-posterior-superior", PatientFrame::Lps, "L"),
        ("RAS", PatientFrame::Ras, "R"),
        ("left-anterior-superior", PatientFrame::Lps, "L"),
        ("scanner-xyz", PatientFrame::Unknown, ""),
    ] {
        let h = dir.path().join("v.nhdr");
        std::fs::write(
            &h,
            format!(
                "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 3 2\nspace: {space}\n\
                 space directions: (1,0,0) (0,1,0) (0,0,2)\nspace origin: (10,20,30)\n\
                 encoding: raw\ndata file: v.raw\n"
            ),
        )
        .expect("write");
        let v = io::load_path(&h, &LoadOptions::default()).expect("load");
        assert_eq!(v.placement().patient, frame, "{space}");
        let Some(m) = v.patient_from_voxel() else {
            assert_eq!(frame, PatientFrame::Unknown);
            continue;
        };
        let axial = inspect::edge_labels(&v, Axis::Axial, ViewFlip::default()).expect("labels");
        assert_eq!(axial.right, x_letter, "{space}");
        // LAS: y runs anterior, so voxel y points to A in LPS terms (y negated).
        if space == "left-anterior-superior" {
            assert!(m.col(1).y < 0.0);
        }
        for name in ["w.nrrd", "w.mha", "w.nii"] {
            let p = dir.path().join(name);
            match name {
                "w.nrrd" => io::nrrd::save(&v, &p, false),
                "w.mha" => io::metaimage::save(&v, &p, false),
                _ => io::nifti::save(&v, &p),
            }
            .expect("save");
            let back = io::load_path(&p, &LoadOptions::default()).expect("load");
            let mb = back
                .patient_from_voxel()
                .unwrap_or_else(|| panic!("{space} → {name}: the frame is lost"));
            let d = (m - mb).to_cols_array();
            assert!(
                d.iter().all(|x| x.abs() < 1e-5),
                "{space} → {name}: {m:?} vs {mb:?}"
            );
        }
    }
}

/// The labels a view shows in a convention.
fn shown(v: &voxview::volume::Volume, axis: Axis, c: Convention) -> [&'static str; 4] {
    let flip = inspect::view_flip(v, axis, c);
    labels(&inspect::edge_labels(v, axis, flip).expect("labels"))
}

#[test]
fn radiological_and_neurological_views_put_the_patient_where_each_convention_says() {
    // Colin27 (voxel x → R, y → A) and the CT as a DICOM series (x → L, y → P): stored
    // mirror-images of each other, shown the same way in each convention.
    let colin = common::load_data("ch2.nii.gz");
    let ct = common::load_data("cranium.nhdr");
    let dir = tempfile::tempdir().expect("tempdir");
    write_series(&ct, dir.path(), &Export::default()).expect("write");
    let dicom = io::load_path(dir.path(), &LoadOptions::default()).expect("load");
    for v in [&colin, &dicom] {
        let r = Convention::Radiological;
        assert_eq!(shown(v, Axis::Axial, r), ["R", "L", "A", "P"], "{}", v.name);
        assert_eq!(
            shown(v, Axis::Coronal, r),
            ["R", "L", "S", "I"],
            "{}",
            v.name
        );
        assert_eq!(
            shown(v, Axis::Sagittal, r),
            ["A", "P", "S", "I"],
            "{}",
            v.name
        );
        let n = Convention::Neurological;
        assert_eq!(shown(v, Axis::Axial, n), ["L", "R", "A", "P"], "{}", v.name);
        assert_eq!(
            shown(v, Axis::Coronal, n),
            ["L", "R", "S", "I"],
            "{}",
            v.name
        );
        assert_eq!(
            shown(v, Axis::Sagittal, n),
            ["A", "P", "S", "I"],
            "{}",
            v.name
        );
    }
    // A volume in no patient frame stays in voxel order.
    assert_eq!(
        inspect::view_flip(&ct, Axis::Axial, Convention::Neurological),
        ViewFlip::default()
    );
    // Mirroring is its own inverse, and a voxel maps to the fraction the view shows it at.
    let f = ViewFlip {
        across: true,
        down: true,
    };
    let x = [0.25, 0.625];
    assert_eq!(f.apply(f.apply(x)), x);
}

/// The GPU slice view draws a mirrored view as the exact mirror image of the voxel-order view.
#[test]
fn a_mirrored_slice_view_is_the_mirror_image_pixel_for_pixel() {
    use voxview::gpu::slice_view::{SliceViewParams, SliceViewRenderer};
    use voxview::gpu::texture::VolumeTexture;
    let v = common::load_data("ch2.nii.gz");
    let ctx = common::ctx();
    let tex = VolumeTexture::upload(ctx, &v).expect("upload");
    let renderer = SliceViewRenderer::new(ctx);
    let binding = renderer.binding(ctx, &tex, None);
    let size = (96u32, 80u32);
    let view = [f64::from(size.0), f64::from(size.1)];
    let render = |axis: Axis, flip: ViewFlip| {
        let map = inspect::Framing::default().view_map(axis, v.dims(), v.spacing(), view);
        let p = SliceViewParams {
            axis,
            index: v.dims()[axis.normal()] / 2,
            map,
            flip,
            view_px: view,
            crosshair: v.dims().map(|d| d / 2),
            window: inspect::WindowLevel::auto(v.histogram()),
            nearest: true,
            background: [0.0, 0.0, 0.0],
        };
        let img = renderer.render(ctx, &binding, &tex, &p, size, None);
        voxview::gpu::image::read_texture(ctx, &img.texture, size, 4).expect("read")
    };
    for axis in Axis::ALL {
        let plain = render(axis, ViewFlip::default());
        let mirrored = render(
            axis,
            ViewFlip {
                across: true,
                down: false,
            },
        );
        let (w, h) = (size.0 as usize, size.1 as usize);
        let mut differs = 0;
        for y in 0..h {
            for x in 0..w {
                let a = &plain[4 * (y * w + x)..4 * (y * w + x) + 4];
                let b = &mirrored[4 * (y * w + (w - 1 - x))..4 * (y * w + (w - 1 - x)) + 4];
                if a != b {
                    differs += 1;
                }
            }
        }
        // Nearest-neighbour sampling of an even-width fit: the mirror is exact.
        assert_eq!(
            differs, 0,
            "{axis:?}: {differs} pixels differ from the mirror"
        );
        assert!(plain.chunks(4).any(|p| p[0] > 0), "{axis:?}: empty slice");
    }
}
