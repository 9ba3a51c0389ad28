//! Empty-space skipping is exact: every pixel within half an 8-bit step of the image rendered
//! without it, on the CT with the bone preset, an MRI head with an iso layer, and a sparse phantom.

mod common;

use common::{load_data as data, preset};
use voxview::camera::OrbitCamera;
use voxview::gpu::classify::Classifier;
use voxview::gpu::occupancy::{Occupancy, cell_occupancy};
use voxview::gpu::raycast::Raycaster;
use voxview::gpu::renderer::{Frame, MethodRenderer};
use voxview::gpu::slice::{Proxy, Slicer};
use voxview::method::{Method, MethodOptions};
use voxview::render::{BoxGeometry, Integration, RenderSettings};
use voxview::transfer::{Classification, ControlPoint, IsoLayer, TransferFunction};
use voxview::volume::Volume;
use voxview::volume::phantom;

fn check(label: &str, v: &Volume, s: &RenderSettings, poses: &[(f64, f64, f64)]) {
    let mut plain = common::scene(v);
    let mut skip = common::scene(v);
    let skipping = MethodOptions {
        skip: true,
        ..MethodOptions::default()
    };
    for &(az, el, dist) in poses {
        let cam = camera((az, el, dist));
        let a = common::render_with(
            &mut plain,
            Method::Raycast,
            common::plain(false),
            s,
            &cam,
            (96, 96),
        );
        let b = common::render_with(&mut skip, Method::Raycast, skipping, s, &cam, (96, 96));
        assert!(skip.occupancy().is_some_and(|o| o.skip));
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

/// An orbit camera at (azimuth, elevation, distance).
fn camera((az, el, dist): (f64, f64, f64)) -> OrbitCamera {
    OrbitCamera {
        azimuth_deg: az,
        elevation_deg: el,
        distance: dist,
        ..OrbitCamera::default()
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
    let p = preset("cranium/ct-bone.toml");
    let mut s = p.settings();
    s.jitter = false;
    check("CT bone", &v, &s, &POSES);
    // Jittered too: the same jitter with and without skipping.
    s.jitter = true;
    check("CT bone, jittered", &v, &s, &POSES[..2]);
}

#[test]
fn exact_with_pre_integrated_segments() {
    // A segment is leapt over only with both ends in one empty cell (ray casting), and a slice
    // dropped only when its slab lies in empty cells: the table has no opacity between their
    // values.
    let v = data("cranium.nhdr");
    for name in ["cranium/ct-bone.toml", "cranium/two-iso-surfaces.toml"] {
        let mut s = preset(name).settings();
        s.jitter = false;
        s.integration = Integration::Pre;
        check(&format!("{name}, pre-integrated"), &v, &s, &POSES);
    }
}

#[test]
fn exact_on_an_mri_head_with_an_iso_layer() {
    let v = data("ch2.nii.gz");
    let p = preset("ch2/mri-head.toml");
    let mut s = p.settings();
    s.jitter = false;
    check("MRI head (iso)", &v, &s, &POSES);
    let p = preset("brainsmall/mri-brain.toml");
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
    let p = preset("cranium/ct-bone.toml");
    let mut s = p.settings();
    s.jitter = false;
    let ctx = common::ctx();
    let scene = common::scene(&v);
    let occ = cell_occupancy(&s, &scene.texture, v.range(), &scene.grid, None);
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
    // Bone colours, the occupancy of an empty classification.
    let geometry = BoxGeometry::of(&v);
    let classifier = Classifier::new(ctx);
    let class = classifier.table(ctx, &s, &scene.texture, v.range(), &geometry, 2);
    let empty = Occupancy::build(
        ctx,
        &nothing,
        true,
        &scene.texture,
        v.range(),
        geometry.spacing,
        &scene.grid,
        None,
    );
    let cam = p.camera();
    let frame = Frame {
        ctx,
        volume: &scene.texture,
        geometry: &geometry,
        range: v.range(),
        camera: &cam,
        settings: &s,
        size: (64, 64),
        class: &class,
        occupancy: &empty,
        gradients: &voxview::gpu::gradients::placeholder(ctx),
        gradient_values: false,
        options: &MethodOptions::default(),
        bricks: None,
        transient: false,
    };
    let tex = Raycaster::new(ctx, &classifier.layout).render(&frame);
    let img = voxview::gpu::image::GpuImage::read(ctx, &tex, (64, 64));
    assert!(
        img.pixels.iter().all(|q| q[3] == 0.0),
        "all cells skipped: nothing drawn"
    );
}

/// Slicing drops the slices that cross only empty cells, and the image stays the same.
#[test]
fn slicing_drops_empty_slices_exactly() {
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
    let mut plain = common::scene(&v);
    let mut skip = common::scene(&v);
    let geo = BoxGeometry::of(&v);
    for (integration, method, proxy, correct_path) in [
        (
            Integration::Post,
            Method::SliceView,
            Proxy::ViewAligned,
            true,
        ),
        (
            Integration::Post,
            Method::SliceObject,
            Proxy::ObjectAligned,
            false,
        ),
        (
            Integration::Pre,
            Method::SliceView,
            Proxy::ViewAligned,
            true,
        ),
        (
            Integration::Pre,
            Method::SliceObject,
            Proxy::ObjectAligned,
            false,
        ),
    ] {
        s.integration = integration;
        let options = MethodOptions {
            correct_path,
            ..MethodOptions::default()
        };
        for &(az, el, dist) in &POSES {
            let cam = camera((az, el, dist));
            let plane = options.plane;
            let a = common::render_with(
                &mut plain,
                method,
                MethodOptions {
                    skip: false,
                    ..options
                },
                &s,
                &cam,
                (96, 96),
            );
            let b = common::render_with(&mut skip, method, options, &s, &cam, (96, 96));
            let cells = skip.occupancy().and_then(|o| o.cells.clone());
            let all = Slicer::geometry(proxy, &geo, &cam, &s, (96, 96), None, plane)
                .0
                .len();
            let kept = Slicer::geometry(proxy, &geo, &cam, &s, (96, 96), cells.as_ref(), plane)
                .0
                .len();
            let worst = a
                .pixels
                .iter()
                .zip(&b.pixels)
                .flat_map(|(p, q)| (0..4).map(move |k| (p[k] - q[k]).abs()))
                .fold(0.0f32, f32::max);
            eprintln!(
                "{method:?} {integration:?} az {az}: {kept} of {all} vertices kept, max \
                 difference {:.4} LSB",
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

/// A ball of 0 in a box of 255 (u8), the two joined by a ramp a few voxels wide: the cells inside
/// and outside are empty for an iso value between, on opposite sides of it.
fn shell() -> Volume {
    const N: usize = 64;
    let data = (0..N * N * N)
        .map(|i| {
            let d = |k: usize| k as f64 - 31.5;
            let r = (d(i % N).powi(2) + d(i / N % N).powi(2) + d(i / (N * N)).powi(2)).sqrt();
            (255.0 * ((r - 20.0) / 3.0).clamp(0.0, 1.0)).round() as u8
        })
        .collect();
    Volume::new(
        "shell",
        [N; 3],
        voxview::volume::VoxelData::U8(data),
        voxview::volume::ValueMap::IDENTITY,
        voxview::volume::Placement::default(),
    )
}

/// Runs of empty cells are leapt at once. With iso layers a run goes on only through neighbouring
/// cells: with steps longer than a cell, a sample in an empty cell outside the ball and the next
/// in an empty cell inside it bracket a crossing that only the cells between hold.
#[test]
fn an_iso_crossing_between_empty_cells_a_step_apart_is_kept() {
    let v = shell();
    let mut plain = common::scene(&v);
    let mut skip = common::scene(&v);
    let mut s = RenderSettings::new(Classification::Lut(TransferFunction::default()));
    s.jitter = false;
    s.shading.enabled = true;
    s.layers = vec![IsoLayer {
        value: 127.5,
        color: [0.9, 0.8, 0.6],
        opacity: 0.6,
    }];
    let occ = cell_occupancy(&s, &skip.texture, v.range(), &skip.grid, None);
    let side = |below: bool| {
        (skip.grid.ranges.iter().zip(&occ))
            .filter(|&(r, &o)| o == 0 && (r[1] < 127.5) == below)
            .count()
    };
    let (inside, outside) = (side(true), side(false));
    eprintln!("empty cells: {inside} inside the ball, {outside} outside");
    assert!(inside >= 8 && outside >= 64, "empty cells on both sides");
    for step in [20.0, 11.0, 3.0] {
        s.step = step;
        for &pose in &POSES {
            let cam = camera(pose);
            let tag = format!("shell, step {step}, az {}", pose.0);
            common::assert_skipping_exact(&mut plain, &mut skip, &s, &cam, &tag);
            let img = common::render_with(
                &mut plain,
                Method::Raycast,
                common::plain(false),
                &s,
                &cam,
                (64, 64),
            );
            let lit = img.pixels.iter().filter(|p| p[3] > 0.3).count();
            assert!(lit > 200, "{tag}: the ball is drawn ({lit} pixels)");
        }
    }
}
