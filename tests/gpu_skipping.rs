//! Empty-space skipping is exact: every pixel within half an 8-bit step of the image rendered
//! without it, on the CT with the bone preset, an MRI head with an iso layer, and a sparse phantom.

use std::path::PathBuf;

use voxview::camera::OrbitCamera;
use voxview::gpu::GpuContext;
use voxview::gpu::raycast::Raycaster;
use voxview::gpu::texture::VolumeTexture;
use voxview::render::{BoxGeometry, RenderSettings};
use voxview::skipping::MinMaxGrid;
use voxview::transfer::preset::Preset;
use voxview::transfer::{Classification, ControlPoint, TransferFunction};
use voxview::volume::Volume;
use voxview::volume::io::{self, LoadOptions};
use voxview::volume::phantom;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn data(name: &str) -> Volume {
    let dir = std::env::var_os("VOXVIEW_DATA").map_or_else(|| root().join("data"), PathBuf::from);
    let p = dir.join(name);
    assert!(
        p.exists(),
        "{} missing: run scripts/fetch-datasets.sh",
        p.display()
    );
    io::load(&p.to_string_lossy(), &LoadOptions::default()).expect("load")
}

fn check(label: &str, v: &Volume, s: &RenderSettings, poses: &[(f64, f64, f64)]) {
    let ctx = GpuContext::headless().expect("GPU");
    let rc = Raycaster::new(&ctx);
    let tex = VolumeTexture::upload(&ctx, v).expect("upload");
    let grid = MinMaxGrid::build(v);
    let plain = Raycaster::lut(&ctx, s, v.range());
    let skip = Raycaster::lut_skipping(&ctx, s, &tex, v.range(), &grid);
    assert!(skip.skip);
    let geo = BoxGeometry::of(v);
    for &(az, el, dist) in poses {
        let cam = OrbitCamera {
            azimuth_deg: az,
            elevation_deg: el,
            distance: dist,
            ..OrbitCamera::default()
        };
        let a = rc.render(&ctx, &tex, &plain, &geo, v.range(), &cam, s, (96, 96));
        let b = rc.render(&ctx, &tex, &skip, &geo, v.range(), &cam, s, (96, 96));
        let worst = a
            .pixels
            .iter()
            .zip(&b.pixels)
            .flat_map(|(p, q)| (0..4).map(move |k| (p[k] - q[k]).abs()))
            .fold(0.0f32, f32::max);
        let lit = a.pixels.iter().filter(|p| p[3] > 0.05).count();
        eprintln!(
            "{label} az {az} el {el}: max difference {:.4} LSB, {lit} pixels lit",
            worst * 255.0
        );
        assert!(lit > 100, "{label}: the scene is visible");
        assert!(
            worst * 255.0 <= 0.5,
            "{label} az {az} el {el}: skipping changed a pixel by {} LSB",
            worst * 255.0
        );
    }
}

const POSES: [(f64, f64, f64); 4] = [
    (90.0, 15.0, 2.6),
    (0.0, 0.0, 3.0),
    (-135.0, 40.0, 2.2),
    (30.0, -60.0, 0.8),
];

#[test]
fn exact_on_the_ct_with_the_bone_preset() {
    let v = data("cranium.nhdr");
    let p = Preset::load(&root().join("presets/cranium/ct-bone.toml")).expect("preset");
    let mut s = p.settings();
    s.jitter = false;
    check("CT bone", &v, &s, &POSES);
    // Jittered too: the same jitter with and without skipping.
    s.jitter = true;
    check("CT bone, jittered", &v, &s, &POSES[..2]);
}

#[test]
fn exact_on_an_mri_head_with_an_iso_layer() {
    let v = data("ch2.nii.gz");
    let p = Preset::load(&root().join("presets/ch2/mri-head.toml")).expect("preset");
    let mut s = p.settings();
    s.jitter = false;
    check("MRI head (iso)", &v, &s, &POSES);
    let p = Preset::load(&root().join("presets/brainsmall/mri-brain.toml")).expect("preset");
    let mut s = p.settings();
    s.jitter = false;
    check("MRI brain (TF)", &data("brainsmall.den"), &s, &POSES);
}

#[test]
fn exact_on_a_sparse_phantom() {
    let v = phantom::from_spec("gaussian:96:u16").expect("phantom");
    let tf = TransferFunction::new(vec![
        ControlPoint {
            value: 0.6,
            color: [1.0, 0.5, 0.2],
            alpha: 0.0,
        },
        ControlPoint {
            value: 0.9,
            color: [1.0, 0.9, 0.8],
            alpha: 0.3,
        },
    ])
    .expect("tf");
    let mut s = RenderSettings::new(Classification::Lut(tf));
    s.jitter = false;
    s.shading.enabled = true;
    check("sparse Gaussian", &v, &s, &POSES);
}

/// The comparisons above are not vacuous: the occupancy is mostly empty for the bone preset, and
/// a ray caster given an all-empty occupancy draws nothing, so it does leap.
#[test]
fn skipping_takes_effect() {
    let v = data("cranium.nhdr");
    let p = Preset::load(&root().join("presets/cranium/ct-bone.toml")).expect("preset");
    let mut s = p.settings();
    s.jitter = false;
    let ctx = GpuContext::headless().expect("GPU");
    let rc = Raycaster::new(&ctx);
    let tex = VolumeTexture::upload(&ctx, &v).expect("upload");
    let grid = MinMaxGrid::build(&v);
    let occ = Raycaster::occupancy(&s, &tex, v.range(), &grid);
    let empty = occ.iter().filter(|&&o| o == 0).count() as f64 / occ.len() as f64;
    eprintln!(
        "CT bone: {:.1} % of {} cells empty",
        100.0 * empty,
        occ.len()
    );
    assert!(empty > 0.5, "most cells are empty for bone: {empty}");
    let nothing = RenderSettings {
        classification: Classification::Lut(TransferFunction::default()),
        ..s.clone()
    };
    let mut lut = Raycaster::lut_skipping(&ctx, &nothing, &tex, v.range(), &grid);
    lut.view = Raycaster::lut(&ctx, &s, v.range()).view; // bone colours, empty occupancy
    let cam = p.camera();
    let img = rc.render(
        &ctx,
        &tex,
        &lut,
        &BoxGeometry::of(&v),
        v.range(),
        &cam,
        &s,
        (64, 64),
    );
    assert!(
        img.pixels.iter().all(|q| q[3] == 0.0),
        "all cells skipped: nothing drawn"
    );
}

/// Slicing drops the slices that cross only empty cells, and the image stays the same.
#[test]
fn slicing_drops_empty_slices_exactly() {
    use voxview::gpu::slice::{SliceMethod, Slicer};
    let ctx = GpuContext::headless().expect("GPU");
    let slicer = Slicer::new(&ctx);
    let v = phantom::from_spec("gaussian:96:u16").expect("phantom");
    let tf = TransferFunction::new(vec![
        ControlPoint {
            value: 0.6,
            color: [1.0, 0.5, 0.2],
            alpha: 0.0,
        },
        ControlPoint {
            value: 0.9,
            color: [1.0, 0.9, 0.8],
            alpha: 0.3,
        },
    ])
    .expect("tf");
    let mut s = RenderSettings::new(Classification::Lut(tf));
    s.jitter = false;
    s.shading.enabled = true;
    let tex = VolumeTexture::upload(&ctx, &v).expect("upload");
    let grid = MinMaxGrid::build(&v);
    let plain = Raycaster::lut(&ctx, &s, v.range());
    let skip = Raycaster::lut_skipping(&ctx, &s, &tex, v.range(), &grid);
    let geo = BoxGeometry::of(&v);
    for method in [
        SliceMethod::ViewAligned { correct_path: true },
        SliceMethod::ObjectAligned {
            correct_path: false,
        },
    ] {
        for &(az, el, dist) in &POSES {
            let cam = OrbitCamera {
                azimuth_deg: az,
                elevation_deg: el,
                distance: dist,
                ..OrbitCamera::default()
            };
            let all = Slicer::geometry(method, &geo, &cam, &s, (96, 96), None)
                .0
                .len();
            let kept = Slicer::geometry(method, &geo, &cam, &s, (96, 96), skip.cells.as_ref())
                .0
                .len();
            let a = slicer.render(
                &ctx,
                &tex,
                &plain,
                &geo,
                v.range(),
                &cam,
                &s,
                (96, 96),
                method,
            );
            let b = slicer.render(
                &ctx,
                &tex,
                &skip,
                &geo,
                v.range(),
                &cam,
                &s,
                (96, 96),
                method,
            );
            let worst = a
                .pixels
                .iter()
                .zip(&b.pixels)
                .flat_map(|(p, q)| (0..4).map(move |k| (p[k] - q[k]).abs()))
                .fold(0.0f32, f32::max);
            eprintln!(
                "{method:?} az {az}: {kept} of {all} vertices kept, max difference {:.4} LSB",
                worst * 255.0
            );
            assert!(kept < all, "some slices are dropped");
            assert!(
                worst * 255.0 <= 0.5,
                "{method:?} az {az}: {} LSB",
                worst * 255.0
            );
        }
    }
}
