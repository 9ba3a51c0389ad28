//! The GPU ray caster (on lavapipe in CI) against closed forms and the f64 CPU reference.

mod common;

use common::Rng;
use glam::DVec3;
use voxview::camera::OrbitCamera;
use voxview::cpu::{self, Analytic, Scene, Trilinear};
use voxview::gpu::Pacing;
use voxview::gpu::image::GpuImage;
use voxview::gpu::scene::{RenderRequest, VolumeScene};
use voxview::gpu::texture::Precision;
use voxview::method::MethodOptions;
use voxview::method::{Method, Quality};
use voxview::render::{
    BlendMode, BoxGeometry, Gradients, Integration, RenderSettings, SampleAt, Sampling, Shading,
};
use voxview::skipping::{EMPTY, StepGrid};
use voxview::transfer::{Classification, ControlPoint, IsoLayer, TransferFunction};
use voxview::volume::phantom::{self, Field};
use voxview::volume::{Placement, ValueMap, Volume, VoxelData};

fn render_gpu(
    volume: &Volume,
    settings: &RenderSettings,
    cam: &OrbitCamera,
    size: (u32, u32),
) -> GpuImage {
    common::render(volume, Method::Raycast, settings, cam, size)
}

fn no_bad_pixels(img: &GpuImage) -> bool {
    img.pixels.iter().all(|p| p.iter().all(|c| c.is_finite()))
}

/// A small 8-bit volume named "stress", voxel i holding f(i) (x fastest).
fn stress_volume(dims: [usize; 3], f: &dyn Fn(usize) -> u8) -> Volume {
    let n = dims.iter().product::<usize>();
    Volume::new(
        "stress",
        dims,
        VoxelData::U8((0..n).map(f).collect()),
        ValueMap::IDENTITY,
        Placement::default(),
    )
}

#[test]
fn constant_box_matches_the_closed_form_within_one_lsb() {
    let v = common::constant_box();
    let (c, alpha) = ([0.9, 0.6, 0.3], 0.05);
    let tf = TransferFunction::new(vec![ControlPoint {
        value: 0.0,
        color: c,
        alpha,
    }])
    .expect("tf");
    let s = common::deterministic(Classification::Lut(tf.clone()), 0.25);
    let geo = BoxGeometry::of(&v);
    let sigma = -(1.0f64 - alpha).ln() / geo.voxel();
    for cam in [
        OrbitCamera::default(),
        OrbitCamera {
            azimuth_deg: 37.0,
            elevation_deg: -52.0,
            orthographic: true,
            ..OrbitCamera::default()
        },
    ] {
        let (w, h) = (64, 48);
        let img = render_gpu(&v, &s, &cam, (w, h));
        let frame = cam.frame(geo.radius(), w, h);
        let exact: Vec<[f64; 4]> = (0..w * h)
            .map(|i| {
                let ray = frame.ray(f64::from(i % w) + 0.5, f64::from(i / w) + 0.5, w, h);
                let len = voxview::render::ray_box(ray.origin, ray.dir, geo.half)
                    .map_or(0.0, |(a, b)| b - a);
                common::over_background(c, s.background, (-sigma * len).exp())
            })
            .collect();
        let (rmse, max) = common::lsb(&exact, &img.pixels);
        eprintln!("constant box vs closed form: RMSE {rmse:.4} LSB, max {max:.3} LSB");
        assert!(rmse <= 1.0, "RMSE {rmse} LSB (max {max})");
    }
}

#[test]
fn gaussian_blob_agrees_with_the_cpu_reference() {
    let v = phantom::from_spec("gaussian:48").expect("phantom");
    let s = common::deterministic(
        Classification::Absorption {
            color: [1.0, 0.8, 0.5],
            density: 0.1,
        },
        0.25,
    );
    let cam = OrbitCamera {
        azimuth_deg: 30.0,
        elevation_deg: 20.0,
        ..OrbitCamera::default()
    };
    let (w, h) = (64, 64);
    let img = render_gpu(&v, &s, &cam, (w, h));
    assert!(no_bad_pixels(&img));
    let peak = img.pixels.iter().map(|p| p[3]).fold(0.0f32, f32::max);
    assert!(peak > 0.3, "the blob is visible (peak opacity {peak})");
    let scene = Scene {
        geometry: BoxGeometry::of(&v),
        range: v.range(),
        settings: &s,
        camera: &cam,
    };
    let reference = cpu::render(&Trilinear::new(&v), &scene, w, h);
    let (rmse, max) = common::lsb(&reference.pixels, &img.pixels);
    eprintln!("gaussian: RMSE {rmse:.3} LSB, max {max:.2} LSB");
    assert!(rmse <= 0.5, "RMSE {rmse} LSB, max {max}");
    // And against the exact field: the trilinear reconstruction error of a 48³ grid.
    let blob = phantom::Phantom::by_name("gaussian").expect("phantom");
    let exact = cpu::render(
        &Analytic {
            field: blob.field(),
            exact_gradient: true,
        },
        &scene,
        w,
        h,
    );
    let (rmse, max) = common::lsb(&exact.pixels, &img.pixels);
    eprintln!("gaussian vs analytic field: RMSE {rmse:.3} LSB, max {max:.2} LSB");
    assert!(rmse <= 1.0, "against the analytic field: RMSE {rmse} LSB");
}

#[test]
fn shaded_iso_surfaces_agree_with_the_cpu_reference() {
    let v = phantom::from_spec("marschner-lobb:41").expect("phantom");
    let mut s = common::deterministic(
        Classification::Lut(TransferFunction::ramp(0.0, 1.0, 0.0)),
        0.25,
    );
    s.layers = vec![IsoLayer {
        value: 0.5,
        color: [0.9, 0.8, 0.6],
        opacity: 1.0,
    }];
    s.shading = Shading {
        enabled: true,
        ..Shading::default()
    };
    let cam = OrbitCamera {
        azimuth_deg: -60.0,
        elevation_deg: 30.0,
        ..OrbitCamera::default()
    };
    let (w, h) = (96, 96);
    let img = render_gpu(&v, &s, &cam, (w, h));
    assert!(no_bad_pixels(&img));
    let scene = Scene {
        geometry: BoxGeometry::of(&v),
        range: v.range(),
        settings: &s,
        camera: &cam,
    };
    let reference = cpu::render(&Trilinear::new(&v), &scene, w, h);
    let (rmse, max) = common::lsb(&reference.pixels, &img.pixels);
    eprintln!("ML iso vs trilinear reference: RMSE {rmse:.3} LSB, max {max:.2} LSB");
    let ml = phantom::MarschnerLobb::default();
    let exact = cpu::render(
        &Analytic {
            field: &ml,
            exact_gradient: true,
        },
        &scene,
        w,
        h,
    );
    let (rmse_exact, max_exact) = common::lsb(&exact.pixels, &img.pixels);
    eprintln!("ML iso vs analytic reference: RMSE {rmse_exact:.3} LSB, max {max_exact:.2} LSB");
    let m =
        voxview::metrics::compare_rgba8(w, h, &exact.to_rgba8(), &img.to_rgba8()).expect("metrics");
    eprintln!("ML iso vs analytic reference (8-bit): {m}");
    let mt = voxview::metrics::compare_rgba8(w, h, &reference.to_rgba8(), &img.to_rgba8())
        .expect("metrics");
    eprintln!("ML iso vs trilinear reference (8-bit): {mt}");
    assert!(mt.flip_mean <= 0.005, "vs trilinear reference: {mt}");
    // Measured: FLIP mean 0.0945, RMSE 23.8 LSB (8-bit) on lavapipe.
    assert!(m.flip_mean <= 0.11, "vs analytic reference: {m}");
    assert!(rmse <= 0.5, "vs trilinear reference: RMSE {rmse}");
    // Against the exact field and gradient the error is that of reconstructing Marschner–Lobb
    // from 41³ samples (trilinear values, central-difference normals): measured 24.4 LSB RMSE
    // in f32. The bound sits just above it, so a sampling or gradient regression fails.
    assert!(
        rmse_exact <= 27.0,
        "vs analytic reference: RMSE {rmse_exact}"
    );
    assert!(ml.value(DVec3::ZERO) > 0.0);
}

#[test]
fn blend_modes_agree_with_the_cpu_reference() {
    let v = phantom::from_spec("shepp-logan:40:u8").expect("phantom");
    for blend in [BlendMode::Maximum, BlendMode::Minimum, BlendMode::Average] {
        let mut s = common::deterministic(
            Classification::Lut(TransferFunction::ramp(0.0, 1.0, 1.0)),
            0.5,
        );
        s.blend = blend;
        let cam = OrbitCamera::default();
        let img = render_gpu(&v, &s, &cam, (48, 48));
        let scene = Scene {
            geometry: BoxGeometry::of(&v),
            range: v.range(),
            settings: &s,
            camera: &cam,
        };
        let reference = cpu::render(&Trilinear::new(&v), &scene, 48, 48);
        let (rmse, max) = common::lsb(&reference.pixels, &img.pixels);
        eprintln!("{blend:?} vs reference: RMSE {rmse:.3} LSB, max {max:.2} LSB");
        assert!(rmse <= 1.0, "{blend:?}: RMSE {rmse} LSB, max {max}");
    }
}

/// Observed orders log2(e_k / e_{k+1}) of the RMS differences of successive alpha images.
fn orders(imgs: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let e: Vec<f64> = imgs
        .windows(2)
        .map(|w| {
            let sum: f64 = w[0].iter().zip(&w[1]).map(|(a, b)| (a - b).powi(2)).sum();
            (sum / w[0].len() as f64).sqrt()
        })
        .collect();
    let p = e.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    (p, e)
}

#[test]
fn gpu_images_converge_with_order_one_from_segment_starts_and_two_from_midpoints() {
    // On a smooth field that is non-zero on the box faces, start-of-segment samples show the
    // first-order error of the left Riemann sum (from where the samples fall against the box);
    // midpoint samples, the shorter last segment included, are second order, the GPU as the f64
    // reference. Measured: start 0.99, 0.99; mid 2.10, 1.66 (reference 2.10, 1.73). The
    // trilinear interpolant's kinks at voxel planes make the midpoint order scatter about 2
    // below a voxel and fall towards 1 above one (steps 4 → 0.5: 1.14, 1.35), since a segment
    // longer than a voxel spans kinks whose error grows with Δ·voxel.
    let v = common::smooth_volume(64);
    let cam = OrbitCamera {
        azimuth_deg: 23.0,
        elevation_deg: 17.0,
        ..OrbitCamera::default()
    };
    let size = (48, 48);
    // Pre-integrated segments (value linear between the ends) are second order too: measured
    // 2.03, 1.85 (reference 2.04, 1.92), with differences about 1.5× the midpoint rule's.
    for (at, integration, steps, range) in [
        (
            SampleAt::Start,
            Integration::Post,
            [1.0, 0.5, 0.25, 0.125],
            0.8..=1.3,
        ),
        (
            SampleAt::Mid,
            Integration::Post,
            [1.0, 0.5, 0.25, 0.125],
            1.6..=2.4,
        ),
        (
            SampleAt::Mid,
            Integration::Pre,
            [1.0, 0.5, 0.25, 0.125],
            1.6..=2.4,
        ),
    ] {
        let at_label = format!("{at:?} {integration:?}");
        let settings = |step: f64| RenderSettings {
            sample_at: at,
            integration,
            ..common::deterministic(
                Classification::Absorption {
                    color: [1.0; 3],
                    density: 0.05,
                },
                step,
            )
        };
        let gpu: Vec<Vec<f64>> = steps
            .iter()
            .map(|&step| {
                render_gpu(&v, &settings(step), &cam, size)
                    .pixels
                    .iter()
                    .map(|p| f64::from(p[3]))
                    .collect()
            })
            .collect();
        let reference: Vec<Vec<f64>> = steps
            .iter()
            .map(|&step| {
                let s = settings(step);
                let scene = Scene {
                    geometry: BoxGeometry::of(&v),
                    range: v.range(),
                    settings: &s,
                    camera: &cam,
                };
                cpu::render(&Trilinear::new(&v), &scene, size.0, size.1)
                    .pixels
                    .iter()
                    .map(|p| p[3])
                    .collect()
            })
            .collect();
        let (pg, eg) = orders(&gpu);
        let (pr, er) = orders(&reference);
        eprintln!("{at_label}: GPU orders {pg:?} (differences {eg:?}); reference {pr:?} ({er:?})");
        for p in pr {
            assert!(
                range.contains(&p),
                "{at_label}: reference order {p} from {er:?}"
            );
        }
        for p in pg {
            assert!(range.contains(&p), "{at_label}: GPU order {p} from {eg:?}");
        }
    }
}

#[test]
fn stress_poses_settings_and_degenerate_volumes_give_finite_pixels() {
    let volumes = [
        phantom::from_spec("marschner-lobb:24:u16").expect("phantom"),
        phantom::from_spec("shepp-logan:20").expect("phantom"),
        stress_volume([8, 8, 8], &|_| 77),             // constant
        stress_volume([1, 1, 1], &|_| 200),            // one voxel
        stress_volume([1, 9, 1], &|i| (i * 25) as u8), // a line
        stress_volume([2, 2, 2], &|i| (i * 30) as u8), // 2×2×2
    ];
    let mut scenes: Vec<_> = volumes.iter().map(common::scene).collect();
    let spike = |range: [f64; 2]| {
        let m = 0.5 * (range[0] + range[1]);
        let d = (range[1] - range[0]).max(1e-6) * 1e-4;
        Classification::Lut(
            TransferFunction::new(vec![
                ControlPoint {
                    value: m - d,
                    color: [1.0; 3],
                    alpha: 0.0,
                },
                ControlPoint {
                    value: m,
                    color: [1.0, 0.5, 0.0],
                    alpha: 1.0,
                },
                ControlPoint {
                    value: m + d,
                    color: [1.0; 3],
                    alpha: 0.0,
                },
            ])
            .expect("tf"),
        )
    };
    let mut rng = Rng(2024);
    let mut cases = 0;
    let mut run = |k: usize, s: &RenderSettings, cam: &OrbitCamera, label: &str| {
        let img = common::render_with(
            &mut scenes[k],
            Method::Raycast,
            common::plain(false),
            s,
            cam,
            (16, 12),
        );
        assert!(no_bad_pixels(&img), "non-finite pixel: {label}");
        assert!(
            img.pixels
                .iter()
                .all(|p| p[3] >= -1e-6 && p[3] <= 1.0 + 1e-5),
            "opacity out of [0, 1]: {label}"
        );
        cases += 1;
    };
    // Fixed hard cases.
    let ramp = Classification::Lut(TransferFunction::ramp(0.0, 1.0, 0.5));
    let base = common::deterministic(ramp, 0.5);
    for (k, volume) in volumes.iter().enumerate() {
        let range = volume.range();
        let tfs = vec![
            Classification::Lut(TransferFunction::ramp(
                range[0],
                range[1].max(range[0] + 1.0),
                0.5,
            )),
            Classification::Lut(TransferFunction::ramp(range[0], range[1], 0.0)), // all zero
            spike(range),
        ];
        for (ti, tf) in tfs.into_iter().enumerate() {
            let mut s = RenderSettings {
                classification: tf.clone(),
                ..base.clone()
            };
            s.shading.enabled = ti == 0;
            s.layers = vec![IsoLayer {
                value: 0.5 * (range[0] + range[1]),
                color: [1.0; 3],
                opacity: 0.7,
            }];
            let poses = [
                (0.0, 0.0),
                (90.0, 0.0),
                (180.0, 0.0),
                (-90.0, 0.0),
                (0.0, 90.0),
                (0.0, -90.0),
                (45.0, 35.264),
            ];
            // Axis-aligned and diagonal views; camera inside (0.2), just outside a corner
            // (1.0001, grazing), and far away (1e4), perspective and orthographic.
            for (az, el) in poses {
                for (dist, ortho) in [
                    (3.0, false),
                    (0.2, false),
                    (1e4, false),
                    (1e4, true),
                    (1.0001, true),
                ] {
                    let cam = OrbitCamera {
                        azimuth_deg: az,
                        elevation_deg: el,
                        distance: dist,
                        orthographic: ortho,
                        ..OrbitCamera::default()
                    };
                    run(
                        k,
                        &s,
                        &cam,
                        &format!("volume {k} tf {ti} az {az} el {el} d {dist} ortho {ortho}"),
                    );
                }
            }
            // Extreme steps: 1e-4 voxel (bounded by max_steps) and 10 voxels.
            for step in [1e-4, 10.0] {
                let s = RenderSettings { step, ..s.clone() };
                for (az, el) in [poses[0], poses[6]] {
                    let cam = OrbitCamera {
                        azimuth_deg: az,
                        elevation_deg: el,
                        distance: 0.5,
                        ..OrbitCamera::default()
                    };
                    run(
                        k,
                        &s,
                        &cam,
                        &format!("volume {k} tf {ti} step {step} az {az}"),
                    );
                }
            }
        }
    }
    // Random poses and settings.
    for i in 0..240 {
        let k = (rng.f() * volumes.len() as f64) as usize % volumes.len();
        let range = volumes[k].range();
        let step = 10f64.powf(rng.f() * 5.0 - 4.0); // 1e-4 … 10 voxels
        let mut s = common::deterministic(
            Classification::Lut(TransferFunction::ramp(
                range[0],
                range[1].max(range[0] + 1.0),
                rng.f(),
            )),
            step,
        );
        s.jitter = rng.f() < 0.5;
        s.early_termination = rng.f() < 0.5;
        s.shading.enabled = rng.f() < 0.6;
        s.shading.gradient_step = 10f64.powf(rng.f() * 3.0 - 2.0);
        s.blend = [
            BlendMode::Composite,
            BlendMode::Maximum,
            BlendMode::Minimum,
            BlendMode::Average,
        ][i % 4];
        let n_layers = (rng.f() * 5.0) as usize;
        s.layers = (0..n_layers.min(4))
            .map(|_| IsoLayer {
                value: range[0] + rng.f() * (range[1] - range[0]),
                color: [rng.f(), rng.f(), rng.f()],
                opacity: rng.f(),
            })
            .collect();
        let cam = OrbitCamera {
            azimuth_deg: rng.f() * 360.0 - 180.0,
            elevation_deg: rng.f() * 180.0 - 90.0,
            distance: 10f64.powf(rng.f() * 4.0 - 1.0),
            orthographic: rng.f() < 0.3,
            fov_y_deg: 10.0 + rng.f() * 100.0,
            ..OrbitCamera::default()
        };
        run(k, &s, &cam, &format!("random case {i}: {s:?} {cam:?}"));
    }
    assert!(cases >= 240 + 6 * 3 * (7 * 5 + 4));
}

#[test]
fn precomputed_gradients_match_the_reference_and_stay_close_to_central_differences() {
    // The gradient volume holds central differences at voxel centres, interpolated; the reference
    // does the same in f64 (cpu::GradientGrid). Against the reference with the same rule the GPU
    // is within f32 and f16 rounding; against on-the-fly central differences the image moves by
    // what interpolating gradients changes: measured 1.62 LSB RMSE (max 22) on this
    // Marschner–Lobb, whose features are a few voxels wide, and 0.097 LSB on the CT bone preset
    // (256², reference). The bound below is a regression bound on this field.
    let v = phantom::from_spec("marschner-lobb:40:u16").expect("phantom");
    let cam = OrbitCamera {
        azimuth_deg: -35.0,
        elevation_deg: 25.0,
        ..OrbitCamera::default()
    };
    let mut s = common::deterministic(
        Classification::Lut(TransferFunction::ramp(0.3, 0.9, 0.4)),
        0.5,
    );
    s.layers = vec![IsoLayer {
        value: 0.5,
        color: [0.9, 0.8, 0.6],
        opacity: 0.6,
    }];
    s.shading.enabled = true;
    let size = (64, 64);
    let reference = |g: Gradients| {
        let s = RenderSettings {
            shading: Shading {
                gradients: g,
                ..s.shading
            },
            ..s.clone()
        };
        let scene = Scene {
            geometry: BoxGeometry::of(&v),
            range: v.range(),
            settings: &s,
            camera: &cam,
        };
        cpu::render(&Trilinear::new(&v), &scene, size.0, size.1)
    };
    let mut scene = common::scene(&v);
    let mut gpu = |g: Gradients| {
        let s = RenderSettings {
            shading: Shading {
                gradients: g,
                ..s.shading
            },
            ..s.clone()
        };
        common::render_with(
            &mut scene,
            Method::Raycast,
            common::plain(false),
            &s,
            &cam,
            size,
        )
    };
    let pre_gpu = gpu(Gradients::Precomputed);
    let otf_gpu = gpu(Gradients::OnTheFly);
    let (pre_ref, otf_ref) = (
        reference(Gradients::Precomputed),
        reference(Gradients::OnTheFly),
    );
    let (pre, pre_max) = common::lsb(&pre_ref.pixels, &pre_gpu.pixels);
    let (otf, _) = common::lsb(&otf_ref.pixels, &otf_gpu.pixels);
    let as_f32: Vec<[f32; 4]> = otf_ref.pixels.iter().map(|p| p.map(|c| c as f32)).collect();
    let (moved, moved_max) = common::lsb(&pre_ref.pixels, &as_f32);
    eprintln!(
        "precomputed vs reference: {pre:.3} LSB (max {pre_max:.2}); on-the-fly vs reference \
         {otf:.3}; precomputed against on-the-fly (reference): {moved:.3} LSB (max {moved_max:.1})"
    );
    assert!(
        pre <= 0.3 && pre_max <= 4.0,
        "precomputed vs reference: {pre} (max {pre_max})"
    );
    assert!(otf <= 0.3, "on-the-fly vs reference: {otf}");
    assert!(moved > 0.0, "the two rules differ");
    assert!(
        moved <= 2.0,
        "interpolated gradients move the image by {moved} LSB"
    );
}

#[test]
fn the_gradient_volume_is_built_once_when_needed_and_freed_when_not() {
    let v = phantom::from_spec("sphere:16").expect("phantom");
    let mut scene = common::scene(&v);
    let cam = OrbitCamera::default();
    let mut s = common::deterministic(
        Classification::Lut(TransferFunction::ramp(0.2, 1.0, 0.5)),
        1.0,
    );
    let render = |scene: &mut voxview::gpu::scene::VolumeScene, s: &RenderSettings| {
        common::render_with(
            scene,
            Method::Raycast,
            common::plain(false),
            s,
            &cam,
            (8, 8),
        )
    };
    render(&mut scene, &s);
    assert!(
        scene.gradient_volume().is_none(),
        "unshaded: no gradient volume"
    );
    s.shading.enabled = true;
    s.shading.gradients = Gradients::Precomputed;
    render(&mut scene, &s);
    render(&mut scene, &s);
    assert_eq!(scene.stats.gradient_builds, 1, "built once for two frames");
    s.shading.gradient_step = 0.5;
    render(&mut scene, &s);
    assert_eq!(
        scene.stats.gradient_builds, 2,
        "rebuilt for a new gradient step"
    );
    s.shading.gradients = Gradients::OnTheFly;
    render(&mut scene, &s);
    assert!(scene.gradient_volume().is_none(), "freed when not needed");
    // Built beforehand (as the workstation's loader does) for the step a rendering then asks
    // for: that rendering builds none, and its image is the one built on demand gives.
    s.shading.gradients = Gradients::Precomputed;
    let on_demand = render(&mut scene, &s);
    let mut early = common::scene(&v);
    early.build_gradients(s.shading.gradient_step, Pacing::Whole);
    assert_eq!(early.stats.gradient_builds, 1);
    let built_before = render(&mut early, &s);
    assert_eq!(early.stats.gradient_builds, 1, "the rendering built none");
    assert_eq!(built_before.pixels, on_demand.pixels, "the same image");
}

/// A scene that keeps its resources (the benchmark's, whose configurations take turns) makes
/// each configuration's table, occupancy and gradient volume once however often the
/// configurations alternate, and draws each image as a scene that keeps nothing does.
#[test]
fn a_scene_that_keeps_resources_makes_each_once_and_draws_the_same_images() {
    let v = phantom::from_spec("sphere:16").expect("phantom");
    let cam = OrbitCamera::default();
    let base = common::deterministic(
        Classification::Lut(TransferFunction::ramp(0.2, 1.0, 0.5)),
        1.0,
    );
    let mut shaded = base.clone();
    shaded.shading.enabled = true;
    shaded.shading.gradients = Gradients::Precomputed;
    let mut on_the_fly = shaded.clone();
    on_the_fly.shading.gradients = Gradients::OnTheFly;
    let mut fine = shaded.clone();
    fine.step = 0.5;
    let configs = [base, shaded, on_the_fly, fine];
    let render = |scene: &mut voxview::gpu::scene::VolumeScene, s: &RenderSettings| {
        let options = MethodOptions {
            skip: true,
            ..common::plain(false)
        };
        common::render_with(scene, Method::Raycast, options, s, &cam, (12, 12))
    };
    let mut kept = common::scene(&v);
    kept.keep_resources();
    let first: Vec<_> = configs.iter().map(|s| render(&mut kept, s)).collect();
    let made = kept.stats;
    assert_eq!(
        (
            made.class_uploads,
            made.occupancy_builds,
            made.gradient_builds
        ),
        (2, 1, 1),
        "a table per step (shading does not change it), one occupancy, one gradient volume: \
         {made:?}"
    );
    for round in 0..3 {
        for (k, s) in configs.iter().enumerate().rev() {
            let again = render(&mut kept, s);
            assert_eq!(again.pixels, first[k].pixels, "round {round}, config {k}");
        }
    }
    assert_eq!(kept.stats, made, "nothing made again in three rounds");
    // The same images from a scene that keeps nothing, which makes them again as it goes.
    let mut plain = common::scene(&v);
    for (k, s) in configs.iter().enumerate() {
        assert_eq!(render(&mut plain, s).pixels, first[k].pixels, "config {k}");
    }
    for s in &configs {
        render(&mut plain, s);
    }
    assert!(
        plain.stats.class_uploads > made.class_uploads
            && plain.stats.gradient_builds > made.gradient_builds,
        "a scene that keeps nothing makes them again: {:?}",
        plain.stats
    );
}

/// A gradient volume that holds the values (lavapipe's default: one fetch for a shaded sample's
/// value and gradient) draws what one of gradients alone does, up to the gradients' precision
/// (f32 against f16): fixed and refined segments, iso layers (whose crossings read the value
/// from the one fetch and from the volume alike), gradient opacity (refined too); 0.0007 and 0.0005 LSB on
/// CT bone at 256² (`voxview compare`).
#[test]
fn gradient_volumes_with_values_draw_what_gradients_alone_do() {
    use voxview::transfer::{GradientOpacity, GradientPoint};
    let v = phantom::from_spec("marschner-lobb:40:u16").expect("phantom");
    let cam = OrbitCamera {
        azimuth_deg: -35.0,
        elevation_deg: 25.0,
        ..OrbitCamera::default()
    };
    let mut plain = common::deterministic(
        Classification::Lut(TransferFunction::ramp(0.3, 0.9, 0.4)),
        0.5,
    );
    plain.shading.enabled = true;
    plain.shading.gradients = Gradients::Precomputed;
    plain.sample_at = SampleAt::Mid;
    let layered = RenderSettings {
        layers: vec![IsoLayer {
            value: 0.5,
            color: [0.9, 0.8, 0.6],
            opacity: 0.6,
        }],
        ..plain.clone()
    };
    let refined = RenderSettings {
        sampling: Sampling::Refined,
        step: 1.0,
        ..plain.clone()
    };
    let gradient_opacity = RenderSettings {
        gradient_opacity: GradientOpacity::new(vec![
            GradientPoint {
                gradient: 0.0,
                factor: 0.2,
            },
            GradientPoint {
                gradient: 2.0,
                factor: 1.0,
            },
        ])
        .expect("curve"),
        ..plain.clone()
    };
    let refined_gradient_opacity = RenderSettings {
        sampling: Sampling::Refined,
        step: 1.0,
        ..gradient_opacity.clone()
    };
    // A 2D transfer function classifies with the gradient of the same fetch.
    let tf2d = RenderSettings {
        tf2d: voxview::transfer::Tf2d {
            gradient_max: 8.0,
            widgets: vec![voxview::transfer::tf2d::Widget {
                shape: voxview::transfer::tf2d::WidgetShape::Trapezoid,
                value: [0.2, 0.35, 0.65, 0.8],
                gradient: [0.5, 6.0],
                color: [0.3, 0.6, 0.9],
                alpha: 0.3,
            }],
        },
        ..plain.clone()
    };
    let cases = [
        ("fixed", plain),
        ("iso layer", layered),
        ("refined", refined),
        ("gradient opacity", gradient_opacity),
        ("refined, gradient opacity", refined_gradient_opacity),
        ("2D transfer function", tf2d),
    ];
    let mut with = common::scene(&v);
    let mut alone = common::scene(&v);
    alone.set_gradient_values(false);
    // The slicing methods' composited fragments take value and gradient from the one fetch
    // too (refined segments are the ray caster's: fixed there).
    let methods = [Method::Raycast, Method::SliceView, Method::SliceObject];
    for ((name, s), method) in cases.iter().flat_map(|c| methods.map(|m| (c, m))) {
        let name = format!("{name}, {method:?}");
        let render = |scene: &mut VolumeScene, s: &RenderSettings| {
            let options = MethodOptions {
                skip: true,
                ..common::plain(false)
            };
            common::render_with(scene, method, options, s, &cam, (64, 64))
        };
        let a = render(&mut with, s);
        assert!(
            with.gradient_volume().is_some_and(|g| g.values),
            "{name}: this CPU adapter's gradient volume holds the values"
        );
        let b = render(&mut alone, s);
        assert!(alone.gradient_volume().is_some_and(|g| !g.values), "{name}");
        // In float, not 8-bit: a difference far below a step flips the rounding of a few
        // pixels, more of them in the slicing methods' images than in the ray caster's.
        // Measured 0.003–0.012 LSB (refined gradient opacity the most: seven factors from
        // f16 gradient lengths where a fixed segment takes one).
        let a64: Vec<[f64; 4]> = a.pixels.iter().map(|p| p.map(f64::from)).collect();
        let (rmse, _) = common::lsb(&a64, &b.pixels);
        let exact = (a.pixels.iter().zip(&b.pixels))
            .flat_map(|(x, y)| (0..4).map(move |k| f64::from((x[k] - y[k]).abs())))
            .fold(0.0, f64::max);
        eprintln!("{name}: RMSE {rmse:.5} LSB, largest difference {exact:.6}");
        assert!(
            rmse <= 0.05 && exact <= 2.0 / 255.0,
            "{name}: RMSE {rmse} LSB, largest difference {exact}"
        );
        assert!(
            exact > 0.0,
            "{name}: f32 and f16 gradients differ somewhere"
        );
    }
}

/// An 18³ Marschner–Lobb volume, a camera that sees every slice, and deterministic settings
/// that shade it with precomputed gradients.
fn shaded_ml18() -> (Volume, OrbitCamera, RenderSettings) {
    let cam = OrbitCamera {
        azimuth_deg: 30.0,
        elevation_deg: 35.0,
        ..OrbitCamera::default()
    };
    let mut s = common::deterministic(
        Classification::Lut(TransferFunction::ramp(0.2, 1.0, 0.5)),
        0.5,
    );
    s.shading.enabled = true;
    s.shading.gradients = Gradients::Precomputed;
    (phantom::from_spec("ml:18").expect("phantom"), cam, s)
}

#[test]
fn a_gradient_volume_built_in_slabs_is_the_one_built_whole() {
    // 18 slices: slabs of 4 slices (one layer of workgroups) leave a last slab of 2, and
    // slabs of 8 one of 2 too; slabs smaller than a layer are bands of 4 or 8 rows of one,
    // the last of 2 rows. Every slab's texels must be those of the one dispatch: the same
    // image, bit for bit, from a camera that sees every slice.
    let (v, cam, s) = shaded_ml18();
    let image = |pacing: Pacing| {
        let mut scene = common::scene(&v);
        scene.build_gradients(s.shading.gradient_step, pacing);
        let submissions = scene.gradient_volume().expect("built").submissions;
        let img = common::render_with(
            &mut scene,
            Method::Raycast,
            common::plain(false),
            &s,
            &cam,
            (48, 48),
        );
        assert_eq!(scene.stats.gradient_builds, 1, "the rendering built none");
        (submissions, img.pixels)
    };
    let (one, whole) = image(Pacing::Whole);
    assert_eq!(one, 1);
    let (slice, row) = (18 * 18, 18 * 4);
    for (voxels, slabs) in [
        (row, 25),
        (8 * row, 15),
        (4 * slice, 5),
        (8 * slice, 3),
        (100 * slice, 1),
    ] {
        let (n, pixels) = image(Pacing::Slabs { voxels });
        assert_eq!(n, slabs, "slabs of {voxels} voxels");
        assert_eq!(pixels, whole, "slabs of {voxels} voxels: the same image");
    }
    assert!(
        whole.iter().any(|p| p[3] > 0.0),
        "the image shows the volume"
    );
}

#[test]
fn a_scene_shades_on_the_fly_until_its_gradient_volume_built_elsewhere_comes() {
    // The workstation's loader hands the scene to the window and builds its gradient volume on
    // its own thread: meanwhile the scene's shaded images are the on-the-fly ones, afterwards
    // the precomputed ones, bit for bit, and the scene itself builds none.
    let (v, cam, s) = shaded_ml18();
    let render = |scene: &mut VolumeScene, s: &RenderSettings| {
        common::render_with(
            scene,
            Method::Raycast,
            common::plain(false),
            s,
            &cam,
            (40, 40),
        )
        .pixels
    };
    let mut on_the_fly = s.clone();
    on_the_fly.shading.gradients = Gradients::OnTheFly;
    let expect_on_the_fly = render(&mut common::scene(&v), &on_the_fly);
    let expect_precomputed = render(&mut common::scene(&v), &s);
    assert_ne!(
        expect_on_the_fly, expect_precomputed,
        "the two gradients are told apart"
    );

    let mut scene = common::scene(&v);
    let job = scene.gradient_job(s.shading.gradient_step);
    assert!(scene.gradients_coming());
    assert_eq!(
        render(&mut scene, &s),
        expect_on_the_fly,
        "meanwhile: on the fly"
    );
    assert_eq!(scene.stats.gradient_builds, 0, "the scene built none");
    let mut told = Vec::new();
    let built = std::thread::spawn(move || {
        let built = job.run(
            Pacing::Slabs {
                voxels: 4 * 18 * 18,
            },
            &mut |done, total| {
                told.push((done, total));
                true
            },
        );
        (built, told)
    })
    .join()
    .expect("the job's thread");
    let (built, told) = built;
    assert_eq!(
        told,
        (1..=5).map(|d| (d, 5)).collect::<Vec<_>>(),
        "each slab told"
    );
    assert!(scene.install_gradients(built.expect("built")));
    assert!(!scene.gradients_coming());
    assert_eq!(
        render(&mut scene, &s),
        expect_precomputed,
        "then: precomputed"
    );
    assert_eq!(
        (scene.stats.gradient_builds, scene.stats.gradients_installed),
        (0, 1),
        "the one built elsewhere, none by the scene"
    );

    // A job stopped part way builds nothing.
    let mut other = common::scene(&v);
    let job = other.gradient_job(s.shading.gradient_step);
    let mut calls = 0;
    let stopped = job.run(
        Pacing::Slabs {
            voxels: 4 * 18 * 18,
        },
        &mut |_, _| {
            calls += 1;
            calls < 2
        },
    );
    assert!(stopped.is_none(), "stopped after its second slab");
    assert_eq!(calls, 2);

    // Another scene's job is not taken; nor a job's volume once the scene built its own for
    // a step a rendering asked for meanwhile.
    let job = other.gradient_job(s.shading.gradient_step);
    let foreign = common::scene(&v).gradient_job(s.shading.gradient_step);
    let go = &mut |_, _| true;
    assert!(!other.install_gradients(foreign.run(Pacing::Whole, go).expect("built")));
    assert!(other.gradients_coming(), "still waiting for its own");
    let mut finer = s.clone();
    finer.shading.gradient_step = 0.5;
    let own = render(&mut other, &finer);
    assert_eq!(other.stats.gradient_builds, 1, "built its own for step 0.5");
    assert!(!other.install_gradients(job.run(Pacing::Whole, go).expect("built")));
    assert!(!other.gradients_coming());
    assert_eq!(render(&mut other, &finer), own, "kept its own");
}

#[test]
fn a_volume_uploaded_in_slabs_is_the_one_uploaded_whole() {
    // 19 slices of 18×17: slabs of one slice, of 4 (a last slab of 3) and of 100 (one slab),
    // for every stored type (each its own texel encoding: u8 widened, u16, i16 biased, f32).
    // Every slab's texels must land where the one copy puts them: the same image, bit for bit,
    // from two cameras that see every slice through a TF that sees every value.
    let dims = [18usize, 17, 19];
    let n: usize = dims.iter().product();
    // A different value in every voxel of a slice and a different pattern in every slice.
    let field = |i: usize| {
        let (x, y, z) = (i % 18, (i / 18) % 17, i / (18 * 17));
        ((x * 7 + y * 13 + z * 29) % 61) as f64 + (z as f64) * 0.5
    };
    let volumes = [
        VoxelData::U8((0..n).map(|i| (field(i) * 3.0) as u8).collect()),
        VoxelData::U16((0..n).map(|i| (field(i) * 700.0) as u16).collect()),
        VoxelData::I16((0..n).map(|i| (field(i) * 300.0 - 9000.0) as i16).collect()),
        VoxelData::F32((0..n).map(|i| (field(i) * 0.25 - 3.0) as f32).collect()),
    ];
    let cams = [
        OrbitCamera {
            azimuth_deg: 30.0,
            elevation_deg: 35.0,
            ..OrbitCamera::default()
        },
        OrbitCamera {
            azimuth_deg: 100.0,
            elevation_deg: -70.0,
            ..OrbitCamera::default()
        },
    ];
    for data in volumes {
        let v = Volume::new(
            "slabs",
            dims,
            data,
            ValueMap::IDENTITY,
            Placement::default(),
        );
        let [lo, hi] = v.range();
        let s = common::deterministic(
            Classification::Lut(TransferFunction::ramp(lo, hi, 0.3)),
            0.5,
        );
        let image = |pacing: Pacing| {
            let mut scene =
                VolumeScene::paced(common::ctx(), &v, Precision::Exact, pacing).expect("upload");
            cams.iter()
                .map(|cam| {
                    common::render_with(
                        &mut scene,
                        Method::Raycast,
                        common::plain(false),
                        &s,
                        cam,
                        (40, 40),
                    )
                    .pixels
                })
                .collect::<Vec<_>>()
        };
        let whole = image(Pacing::Whole);
        let ty = v.voxel_type();
        assert!(
            whole.iter().all(|img| img.iter().any(|p| p[3] > 0.1)),
            "{ty:?}: the images show the volume"
        );
        let slice = 18 * 17;
        for voxels in [slice, 4 * slice, 100 * slice] {
            assert_eq!(
                image(Pacing::Slabs { voxels }),
                whole,
                "{ty:?}, slabs of {voxels} voxels: the same images"
            );
        }
    }
}

/// A value linear along the ray and a TF of constant colour with opacity piecewise linear in
/// the value, with narrow peaks: pre-integration is exact whatever the step (segment ends on
/// table nodes), and the whole ray has a closed form; post-classification misses the peaks
/// between its samples. 128 voxels along x hold 0, 2, 4, …, 254 (u8): trilinear interpolation is
/// linear between the first and last voxel centres and constant outside; steps of 2.5 voxels
/// from the face put every segment end on an odd integer value (a table node) and one on the
/// last voxel centre.
#[test]
fn pre_integration_is_exact_on_a_linear_ramp() {
    let dims = [128, 4, 4];
    let n: usize = dims.iter().product();
    let v = Volume::new(
        "ramp",
        dims,
        VoxelData::U8((0..n).map(|i| (2 * (i % 128)) as u8).collect()),
        ValueMap::IDENTITY,
        Placement::default(),
    );
    let colour = [0.9, 0.6, 0.3];
    // (value, opacity): transparent below 8, two one-value peaks, a ramp.
    let points = [
        (0.0, 0.0),
        (8.0, 0.0),
        (60.0, 0.005),
        (61.0, 0.3),
        (62.0, 0.0),
        (150.0, 0.0),
        (151.0, 0.5),
        (152.0, 0.01),
        (254.0, 0.02),
    ];
    let tf = Classification::Lut(
        TransferFunction::new(
            points
                .iter()
                .map(|&(value, alpha)| ControlPoint {
                    value,
                    color: colour,
                    alpha,
                })
                .collect(),
        )
        .expect("tf"),
    );
    // Optical depth: per piece, half a voxel per value (the ramp rises 2 a voxel) times the
    // mean of −ln(1 − α) over α linear from a0 to a1, ((u0 − u0 ln u0) − (u1 − u1 ln u1)) /
    // (u0 − u1) with u = 1 − α; plus the half voxel at 254 beyond the last centre.
    let g = |u: f64| u - u * u.ln();
    let mean = |a0: f64, a1: f64| {
        let (u0, u1) = (1.0 - a0, 1.0 - a1);
        if (u0 - u1).abs() < 1e-15 {
            -u0.ln()
        } else {
            (g(u0) - g(u1)) / (u0 - u1)
        }
    };
    let depth: f64 = points
        .windows(2)
        .map(|w| 0.5 * (w[1].0 - w[0].0) * mean(w[0].1, w[1].1))
        .sum::<f64>()
        - 0.5 * (1.0f64 - 0.02).ln();
    let exact = 1.0 - (-depth).exp();
    let cam = OrbitCamera {
        azimuth_deg: 180.0,
        elevation_deg: 0.0,
        distance: 3.0,
        orthographic: true,
        ..OrbitCamera::default()
    };
    let mut scene = common::scene(&v);
    let mut errors = Vec::new();
    for integration in [Integration::Pre, Integration::Post] {
        let s = RenderSettings {
            integration,
            background: [0.0; 3],
            early_termination: false,
            ..common::deterministic(tf.clone(), 2.5)
        };
        let img = common::render_with(
            &mut scene,
            Method::Raycast,
            common::plain(false),
            &s,
            &cam,
            (33, 33),
        );
        // The centre pixel's ray runs along +x through the middle of the box (entering at
        // value 0: 180° looks from −x).
        let p = img.pixels[16 * 33 + 16];
        let err = (f64::from(p[3]) - exact)
            .abs()
            .max((f64::from(p[0]) - colour[0] * exact).abs());
        errors.push(err);
        if integration == Integration::Pre {
            // And the reference integrates the same segments exactly.
            let r = common::reference(&v, &s, &cam, (33, 33)).pixels[16 * 33 + 16];
            assert!((r[3] - exact).abs() < 1e-9, "reference {} vs {exact}", r[3]);
        }
    }
    eprintln!(
        "linear ramp, α {exact:.6}: pre-integrated off by {:.2e}, post-classified (midpoint) by \
         {:.2e}",
        errors[0], errors[1]
    );
    assert!(errors[0] <= 1e-5, "pre-integrated: {:.3e}", errors[0]);
    assert!(
        errors[1] > 1e-3,
        "the peaks fall between post-classified samples"
    );
}

/// Pre-integrated ray casting against the reference's exact segment integrals on the CT
/// presets, phantoms and the MRI: within the table's discretisation (RMSE ≤ 0.5 LSB).
#[test]
fn pre_integration_agrees_with_the_exact_reference() {
    let cases: Vec<(Volume, RenderSettings, OrbitCamera)> = {
        let mut out = Vec::new();
        let ct = common::load_data("cranium.nhdr");
        for name in [
            "cranium/ct-bone.toml",
            "cranium/two-iso-surfaces.toml",
            "cranium/iso-and-tf.toml",
        ] {
            let p = common::preset(name);
            out.push((ct.clone(), p.settings(), p.camera()));
        }
        let p = common::preset("brainsmall/mri-brain.toml");
        out.push((
            common::load_data("brainsmall.den"),
            p.settings(),
            p.camera(),
        ));
        let ml = phantom::from_spec("marschner-lobb:40:u8").expect("phantom");
        let mut s = RenderSettings::new(Classification::ThesisGraph);
        s.step = 1.5;
        out.push((ml, s, OrbitCamera::default()));
        out
    };
    for (v, mut s, cam) in cases {
        s.integration = Integration::Pre;
        s.jitter = false;
        let gpu = render_gpu(&v, &s, &cam, (64, 64));
        let truth = common::reference(&v, &s, &cam, (64, 64));
        let (rmse, max) = common::lsb(&truth.pixels, &gpu.pixels);
        let lit = truth.pixels.iter().filter(|p| p[3] > 0.05).count();
        eprintln!(
            "{} pre-integrated: RMSE {rmse:.4} LSB, max {max:.2}, {lit} lit",
            v.name
        );
        assert!(lit > 200, "{}: the scene is visible", v.name);
        assert!(rmse <= 0.5, "{}: RMSE {rmse} LSB", v.name);
    }
}

/// Pre-integration under stress, each case against the reference: a step TF (opacity jumping
/// 0 → 1 at one value), opacity near 1, a spike, tiny steps (bounded by max_steps, so every
/// segment has another length than the table's), huge steps, one-voxel and two-voxel volumes,
/// shading and iso layers.
#[test]
fn pre_integration_stress_agrees_with_the_reference() {
    let volumes = [
        phantom::from_spec("marschner-lobb:24:u16").expect("phantom"),
        phantom::from_spec("shepp-logan:20").expect("phantom"),
        stress_volume([1, 1, 1], &|_| 200),
        stress_volume([2, 2, 2], &|i| (i * 30) as u8),
        stress_volume([1, 9, 1], &|i| (i * 25) as u8),
    ];
    let point = |value, color, alpha| ControlPoint {
        value,
        color,
        alpha,
    };
    let (mut worst, mut unresolved) = (0.0f64, 0.0f64);
    let mut cases = 0;
    for v in &volumes {
        let [lo, hi] = v.range();
        let mid = 0.5 * (lo + hi);
        let d = (hi - lo).max(1e-6) * 1e-3;
        let tfs = [
            // Step: transparent below the middle, opaque above.
            vec![point(mid, [1.0; 3], 0.0), point(mid, [0.2, 0.6, 1.0], 1.0)],
            // Nearly opaque everywhere, colour varying.
            vec![
                point(lo, [1.0, 0.0, 0.0], 0.999_999),
                point(hi, [0.0, 0.0, 1.0], 0.999_9),
            ],
            // A spike.
            vec![
                point(mid - d, [1.0; 3], 0.0),
                point(mid, [1.0, 0.5, 0.0], 1.0),
                point(mid + d, [1.0; 3], 0.0),
            ],
            // A ramp through changing colour.
            vec![
                point(lo, [1.0, 0.0, 0.0], 0.0),
                point(hi, [0.0, 0.0, 1.0], 0.8),
            ],
        ];
        let mut scene = common::scene(v);
        for (ti, points) in tfs.into_iter().enumerate() {
            let tf = Classification::Lut(TransferFunction::new(points).expect("tf"));
            for step in [1e-4, 0.7, 10.0] {
                for (shade, iso) in [(false, false), (true, true)] {
                    let mut s = common::deterministic(tf.clone(), step);
                    s.integration = Integration::Pre;
                    s.early_termination = step > 1.0;
                    s.shading.enabled = shade;
                    if iso {
                        s.layers.push(IsoLayer {
                            value: lo + 0.3 * (hi - lo),
                            color: [0.3, 1.0, 0.3],
                            opacity: 0.6,
                        });
                    }
                    for (az, el, dist) in [(20.0, 10.0, 3.0), (45.0, 35.264, 0.3)] {
                        let cam = OrbitCamera {
                            azimuth_deg: az,
                            elevation_deg: el,
                            distance: dist,
                            ..OrbitCamera::default()
                        };
                        let label =
                            format!("{} tf {ti} step {step} shade {shade} d {dist}", v.name);
                        let gpu = common::render_with(
                            &mut scene,
                            Method::Raycast,
                            common::plain(false),
                            &s,
                            &cam,
                            (16, 12),
                        );
                        assert!(no_bad_pixels(&gpu), "non-finite pixel: {label}");
                        let truth = common::reference(v, &s, &cam, (16, 12));
                        assert!(
                            truth.pixels.iter().all(|p| p.iter().all(|c| c.is_finite())),
                            "reference non-finite: {label}"
                        );
                        let (rmse, _) = common::lsb(&truth.pixels, &gpu.pixels);
                        // What the table resolves is asserted: a continuous TF at steps up to
                        // a voxel, and the jump on the phantoms. Reported, not asserted: the jump
                        // on the one- to nine-voxel volumes from inside (the table smooths it over
                        // a node interval, one 8-bit value, across which these values run in a
                        // fraction of a voxel: 7–17 LSB); a spike narrower than a node interval
                        // (up to 146 LSB at tiny steps there); a nominal step whose opacity
                        // rounds to 1 in f32 loses a shorter segment's transparency
                        // (post-classification too); and a 10-voxel step, longer than these
                        // volumes, makes every ray one shortened segment, which keeps the nominal
                        // segment's colour weighting.
                        let resolved =
                            step <= 1.0 && (ti == 3 || ti == 1 || (ti == 0 && v.name != "stress"));
                        if resolved {
                            worst = worst.max(rmse);
                            assert!(rmse <= 2.0, "{label}: RMSE {rmse} LSB");
                        } else {
                            unresolved = unresolved.max(rmse);
                            if rmse > 2.0 {
                                eprintln!("not resolved by the table: {label}: RMSE {rmse:.2} LSB");
                            }
                        }
                        cases += 1;
                    }
                }
            }
        }
    }
    eprintln!(
        "pre-integration stress: {cases} cases, worst RMSE {worst:.3} LSB where the table \
         resolves the TF, {unresolved:.1} LSB where it does not"
    );
}

/// Pixels of `a` and `b` (images of one size) that are not the same bits.
fn differing(a: &GpuImage, b: &GpuImage) -> usize {
    assert_eq!(
        (a.width, a.height),
        (b.width, b.height),
        "images of one size"
    );
    a.pixels
        .iter()
        .zip(&b.pixels)
        .filter(|(p, q)| p.map(f32::to_bits) != q.map(f32::to_bits))
        .count()
}

/// A scene the bit-for-bit tests draw two ways: its name, volume and settings.
type Named = (String, Volume, RenderSettings);

/// The camera the bit-for-bit tests look from: off every axis.
fn tilted() -> OrbitCamera {
    OrbitCamera {
        azimuth_deg: 33.3,
        elevation_deg: 21.0,
        ..OrbitCamera::default()
    }
}

/// A ramp TF (α up to 0.4), shaded, with a translucent iso layer at 0.5: on Marschner–Lobb,
/// translucent matter, a surface and the shading all in one image.
fn ml_shaded_iso() -> RenderSettings {
    let mut s = RenderSettings::new(Classification::Lut(TransferFunction::ramp(0.0, 1.0, 0.4)));
    s.shading.enabled = true;
    s.layers.push(IsoLayer {
        value: 0.5,
        color: [0.9, 0.8, 0.7],
        opacity: 0.6,
    });
    s
}

/// The CT's shipped presets `names` on the CT, where the scan is present (none else).
fn ct_presets(names: &[&str]) -> Vec<Named> {
    if !std::path::Path::new(&common::data("cranium.nhdr")).exists() {
        return Vec::new();
    }
    let ct = common::load_data("cranium.nhdr");
    names
        .iter()
        .map(|&p| (p.to_string(), ct.clone(), common::preset(p).settings()))
        .collect()
}

/// A rendering in bands of rows (as the workstation refines an image, one band a frame) ends as
/// the one-shot image, bit for bit: uneven bands, a band past the last row, jitter, shading,
/// iso layers, skipping, the CT and its presets where the scans are present. An image drawn
/// once (a coarse image, which slicing draws with its parameters in storage) is, bit for bit,
/// the same image drawn at full quality.
#[test]
fn banded_rendering_is_the_one_shot_image_bit_for_bit() {
    let ml = phantom::from_spec("marschner-lobb:41").expect("phantom");
    let mut cases: Vec<Named> = vec![("ml shaded iso jittered".into(), ml, ml_shaded_iso())];
    cases.extend(ct_presets(&[
        "cranium/ct-bone.toml",
        "cranium/two-iso-surfaces.toml",
    ]));
    let cam = tilted();
    let size = (61, 47);
    let mut methods = vec![(Method::Raycast, BlendMode::Composite)];
    for m in [Method::SliceView, Method::SliceObject] {
        for b in [BlendMode::Composite, BlendMode::Maximum, BlendMode::Average] {
            methods.push((m, b));
        }
    }
    methods.push((Method::SliceSingle, BlendMode::Composite));
    let mut shown = Vec::new();
    for (name, volume, settings) in &cases {
        let mut scene = common::scene(volume);
        for &(method, blend) in &methods {
            let settings = RenderSettings {
                blend,
                ..settings.clone()
            };
            let req = RenderRequest::new(method, settings, cam, size);
            let one = scene.render_image(&req).expect("render");
            let target = scene.band_target(&req);
            let mut row = 0;
            for band in [1, 7, 8, 13, 100] {
                assert!(
                    scene
                        .render_rows(&req, &target, row..row + band)
                        .expect("band"),
                    "{} renders in bands",
                    method.label()
                );
                row += band;
            }
            let banded = GpuImage::read(common::ctx(), &target, size);
            let differ = differing(&one, &banded);
            let label = format!("{name}, {} {blend:?}", method.label());
            assert_eq!(differ, 0, "{label}: {differ} pixels differ");
            // Drawn once (a coarse image of a moving view; slicing then reads its parameters
            // from storage, shaders/slice_transient.wgsl): the pixels of the same image at
            // full quality, bit for bit.
            let coarse = RenderRequest {
                quality: Quality::Coarse { scale: 0.5 },
                ..req.clone()
            };
            let (coarse_size, coarse_settings) = coarse.resolved();
            let once = scene.render_image(&coarse).expect("coarse");
            let full = scene
                .render_image(&RenderRequest::new(
                    method,
                    coarse_settings,
                    cam,
                    coarse_size,
                ))
                .expect("full");
            let differ = differing(&once, &full);
            assert_eq!(differ, 0, "{label}: drawn once, {differ} pixels differ");
            // (A MIP or average through a bone TF, or a transparent one beside iso layers,
            // classifies to nothing: such an image is checked bit for bit only.)
            let shows = one.pixels.iter().any(|p| p[3] > 0.0);
            assert!(
                blend != BlendMode::Composite || shows,
                "{label}: the image shows something"
            );
            if shows {
                shown.push((method, blend));
            }
        }
    }
    for m in &methods {
        assert!(shown.contains(m), "{m:?} showed something in some case");
    }
    let mut scene = common::scene(&phantom::from_spec("box:8").expect("phantom"));
    assert!(VolumeScene::renders_in_bands(Method::SliceView));
    assert!(!VolumeScene::renders_in_bands(Method::Reference));
    // A target of another size or format is refused.
    let req = RenderRequest::new(Method::Raycast, cases[0].2.clone(), cam, size);
    let wrong = scene.band_target(&RenderRequest {
        size: (8, 8),
        ..req.clone()
    });
    assert!(scene.render_rows(&req, &wrong, 0..8).is_err());
    // Ray casting writes its image as storage, compositing slices render to theirs: neither
    // takes the other's.
    let slicing = RenderRequest::new(Method::SliceView, cases[0].2.clone(), cam, size);
    let ray_target = scene.band_target(&req);
    let slice_target = scene.band_target(&slicing);
    assert!(scene.render_rows(&slicing, &ray_target, 0..8).is_err());
    assert!(scene.render_rows(&req, &slice_target, 0..8).is_err());
}

/// Marching to the first iso crossing without the iso code, then on with it
/// (shaders/raycast.wgsl `march`), is the one loop's image bit for bit: opaque and translucent
/// layers, one, two and four of them, a TF beside them, both sample positions, jitter, skipping on and
/// off, early termination on and off, adaptive segments, and the CT's presets where the scan is
/// present.
#[test]
fn the_loop_split_at_the_first_iso_crossing_is_the_one_loop_bit_for_bit() {
    let layer = |value: f64, opacity: f64| IsoLayer {
        value,
        color: [0.9, 0.8, 0.7],
        opacity,
    };
    let ml = phantom::from_spec("marschner-lobb:41").expect("phantom");
    let mut cases: Vec<Named> = Vec::new();
    let mut opaque = RenderSettings::new(Classification::Lut(TransferFunction::default()));
    opaque.shading.enabled = true;
    opaque.layers.push(layer(0.5, 1.0));
    cases.push(("ml opaque".into(), ml.clone(), opaque.clone()));
    let mut with_tf = opaque.clone();
    with_tf.classification = Classification::Lut(TransferFunction::ramp(0.1, 0.9, 0.3));
    with_tf.layers = vec![
        layer(0.3, 0.4),
        layer(0.5, 1.0),
        layer(0.7, 0.6),
        layer(0.62, 0.2),
    ];
    for k in [2, 4] {
        let s = RenderSettings {
            layers: with_tf.layers[..k].to_vec(),
            ..with_tf.clone()
        };
        cases.push((format!("ml {k} layers and a TF"), ml.clone(), s));
    }
    let no_termination = RenderSettings {
        early_termination: false,
        ..opaque.clone()
    };
    cases.push((
        "ml opaque, no early termination".into(),
        ml.clone(),
        no_termination,
    ));
    cases.extend(ct_presets(&[
        "cranium/two-iso-surfaces.toml",
        "cranium/iso-and-tf.toml",
    ]));
    let cam = tilted();
    let size = (53, 41);
    for (name, volume, settings) in &cases {
        let mut scene = common::scene(volume);
        for (sample_at, jitter, skip, sampling) in [
            (SampleAt::Mid, false, true, Sampling::Fixed),
            (SampleAt::Start, false, true, Sampling::Fixed),
            (SampleAt::Mid, true, true, Sampling::Fixed),
            (SampleAt::Mid, false, false, Sampling::Fixed),
            (SampleAt::Mid, false, true, Sampling::Adaptive),
        ] {
            let s = RenderSettings {
                sample_at,
                jitter,
                sampling,
                ..settings.clone()
            };
            let render = |scene: &mut VolumeScene, split: bool| {
                let options = MethodOptions {
                    skip,
                    iso_split: split,
                    ..MethodOptions::default()
                };
                common::render_with(scene, Method::Raycast, options, &s, &cam, size)
            };
            let split = render(&mut scene, true);
            let one = render(&mut scene, false);
            let label =
                format!("{name}, {sample_at:?}, jitter {jitter}, skip {skip}, {sampling:?}");
            assert!(
                split.pixels.iter().any(|p| p[3] > 0.0),
                "{label}: shows something"
            );
            let differ = differing(&split, &one);
            assert_eq!(differ, 0, "{label}: {differ} pixels differ");
        }
    }
}

/// A dispatch's rows of workgroups taken in a stride (`MethodOptions::spread_rows`; on a CPU
/// adapter, where lavapipe hands each thread an equal run of workgroups) draw the image that
/// top to bottom draws, bit for bit: whole and in bands of any rows, jittered or not, shaded,
/// with iso layers and a crop box, on a phantom and on the CT's presets.
#[test]
fn workgroup_rows_in_a_stride_draw_the_image_in_order_draws() {
    let ctx = common::ctx();
    if ctx.adapter_info.device_type != wgpu::DeviceType::Cpu {
        eprintln!("not a CPU adapter: rows are drawn in order either way");
    }
    let ml = phantom::from_spec("marschner-lobb:41").expect("phantom");
    let mut s = ml_shaded_iso();
    s.jitter = true;
    s.crop.hi = [0.9, 0.8, 1.0];
    let mut cases: Vec<Named> = vec![("ml shaded iso jittered cropped".into(), ml, s)];
    let sl = phantom::from_spec("shepp-logan:64").expect("phantom");
    cases.push((
        "shepp-logan features".into(),
        sl,
        common::preset("shepp-logan/features.toml").settings(),
    ));
    cases.extend(ct_presets(&[
        "cranium/ct-bone.toml",
        "cranium/two-iso-surfaces.toml",
    ]));
    let cam = tilted();
    // 26 rows of workgroups whole (stride 15); bands of 5, 1, 9 and 11 rows of workgroups.
    let size = (77, 203);
    for (name, volume, settings) in &cases {
        let mut scene = common::scene(volume);
        let options = |spread_rows: bool| MethodOptions {
            spread_rows,
            ..MethodOptions::default()
        };
        let in_order = common::render_with(
            &mut scene,
            Method::Raycast,
            options(false),
            settings,
            &cam,
            size,
        );
        let spread = common::render_with(
            &mut scene,
            Method::Raycast,
            options(true),
            settings,
            &cam,
            size,
        );
        assert!(
            in_order.pixels.iter().any(|p| p[3] > 0.0),
            "{name}: shows something"
        );
        let differ = differing(&in_order, &spread);
        assert_eq!(differ, 0, "{name}, whole: {differ} pixels differ");
        let req = RenderRequest {
            options: options(true),
            ..RenderRequest::new(Method::Raycast, settings.clone(), cam, size)
        };
        let target = scene.band_target(&req);
        for rows in [0..37, 37..45, 45..117, 117..203] {
            assert!(scene.render_rows(&req, &target, rows).expect("band"));
        }
        let banded = GpuImage::read(ctx, &target, size);
        let differ = differing(&in_order, &banded);
        assert_eq!(differ, 0, "{name}, in bands: {differ} pixels differ");
    }
}

/// GPU timestamps measure what they bracket, in milliseconds: a band of ray casting timed by
/// [`GpuTimer`] against the wall clock around the same work and a wait. On lavapipe both clocks
/// see the same CPU threads, so the GPU time is most of the wall time, never more; a unit
/// mistake (ticks as nanoseconds, microseconds) would be off by a factor of a thousand.
#[test]
fn gpu_timestamps_time_a_band_in_milliseconds() {
    use voxview::gpu::TIMESTAMP_FEATURES;
    use voxview::gpu::timer::GpuTimer;
    let ctx = common::ctx();
    let Some(timer) = GpuTimer::new(ctx) else {
        assert!(!ctx.device.features().contains(TIMESTAMP_FEATURES));
        eprintln!("this adapter has no timestamp queries: bands are timed by the wall clock");
        return;
    };
    let ml = phantom::from_spec("marschner-lobb:64").expect("phantom");
    let mut s = RenderSettings::new(Classification::Lut(TransferFunction::ramp(0.0, 1.0, 0.2)));
    s.step = 0.25;
    let mut scene = common::scene(&ml);
    let size = (192, 192);
    let req = RenderRequest::new(Method::Raycast, s, OrbitCamera::default(), size);
    let target = scene.band_target(&req);
    let mut ratios = Vec::new();
    for _ in 0..3 {
        ctx.wait();
        let t = std::time::Instant::now();
        timer.start(ctx);
        assert!(scene.render_rows(&req, &target, 0..size.1).expect("band"));
        let gpu = timer.stop_ms(ctx).expect("timestamps");
        let wall = t.elapsed().as_secs_f64() * 1e3;
        assert!(gpu > 0.0, "{gpu} ms");
        ratios.push(gpu / wall);
    }
    ratios.sort_by(f64::total_cmp);
    let median = ratios[1];
    eprintln!("GPU time / wall time of a band: {ratios:?}");
    assert!(
        (0.2..=1.05).contains(&median),
        "GPU time {median:.3} of the wall time"
    );
}

/// Adaptive sampling where no cell may lengthen a segment (shaded presets: the bound counts the
/// normal's change as unbounded) only leaps over empty cells, as skipping does: the image is
/// the fixed rule's, bit for bit, on the GPU and in the reference.
#[test]
fn adaptive_sampling_without_long_segments_is_the_fixed_image() {
    let size = (96, 96);
    for (v, fixed, cam, name) in
        common::preset_cases(&["brainsmall/mri-brain.toml", "ch2/mri-head.toml"])
    {
        let adaptive = RenderSettings {
            sampling: Sampling::Adaptive,
            ..fixed.clone()
        };
        assert!(adaptive.adaptive(), "{name}");
        let steps = StepGrid::of_volume(&v, &adaptive);
        assert!(!steps.lengthens(), "{name}: a cell lengthens segments");
        let empty = steps.multipliers.iter().filter(|&&m| m == EMPTY).count();
        assert!(empty > 0, "{name}: no empty cell to leap");
        let mut scene = common::scene(&v);
        let options = MethodOptions::default();
        let a = common::render_with(&mut scene, Method::Raycast, options, &fixed, &cam, size);
        let b = common::render_with(&mut scene, Method::Raycast, options, &adaptive, &cam, size);
        let off = differing(&a, &b);
        assert_eq!(off, 0, "{name}: {off} GPU pixels differ");
        let ra = common::reference(&v, &fixed, &cam, size);
        let rb = common::reference(&v, &adaptive, &cam, size);
        let off = ra
            .pixels
            .iter()
            .zip(&rb.pixels)
            .filter(|(x, y)| x != y)
            .count();
        assert_eq!(off, 0, "{name}: {off} reference pixels differ");
        eprintln!("{name}: {empty} empty cells, images identical");
    }
}

/// Where the classification is flat over cells (a plateau of the TF) or changes slowly (a faint
/// ramp), unshaded, adaptive segments span many steps: fewer samples, the GPU following the
/// reference's rule, and the image the fixed rule's within half an 8-bit step.
#[test]
fn adaptive_segments_lengthen_where_the_classification_is_flat_and_agree_with_the_reference() {
    let v = common::smooth_volume(40);
    let point = |value: f64, alpha: f64| ControlPoint {
        value,
        color: [0.9, 0.6, 0.3],
        alpha,
    };
    // The field spans 0.1 … 0.9: a plateau over most of it; a faint ramp over all of it.
    let tfs = [
        (
            "plateau",
            TransferFunction::new(vec![point(0.12, 0.0), point(0.18, 0.08), point(1.0, 0.08)])
                .expect("tf"),
        ),
        ("faint ramp", TransferFunction::ramp(0.0, 1.0, 0.03)),
    ];
    let cam = OrbitCamera {
        azimuth_deg: 30.0,
        elevation_deg: 20.0,
        ..OrbitCamera::default()
    };
    let size = (64, 64);
    let mut failures = Vec::new();
    for (name, tf) in tfs {
        let fixed = common::deterministic(Classification::Lut(tf), 0.25);
        let adaptive = RenderSettings {
            sampling: Sampling::Adaptive,
            ..fixed.clone()
        };
        let steps = StepGrid::of_volume(&v, &adaptive);
        let long = steps
            .multipliers
            .iter()
            .filter(|&&m| m > 1 && m != EMPTY)
            .count();
        let geo = BoxGeometry::of(&v);
        let (nf, na) = (
            voxview::bench::sample_count_of(&v, &geo, &cam, &fixed, size),
            voxview::bench::sample_count_of(&v, &geo, &cam, &adaptive, size),
        );
        let tag = name;
        // Start-of-segment samples keep fixed segments.
        assert!(
            !RenderSettings {
                sample_at: SampleAt::Start,
                ..adaptive.clone()
            }
            .adaptive()
        );
        eprintln!(
            "{tag}: {long} of {} cells lengthen; {na} samples against {nf}",
            steps.multipliers.len()
        );
        assert!(long > 0, "{tag}: no cell lengthens");
        assert!(
            (na as f64) < 0.6 * nf as f64,
            "{tag}: {na} adaptive samples against {nf} fixed"
        );
        let truth_fixed = common::reference(&v, &fixed, &cam, size);
        let truth = common::reference(&v, &adaptive, &cam, size);
        let gpu = render_gpu(&v, &adaptive, &cam, size);
        let (rmse, max) = common::lsb(&truth.pixels, &gpu.pixels);
        let (own, own_max) = common::lsb(
            &truth_fixed.pixels,
            &truth
                .pixels
                .iter()
                .map(|p| p.map(|c| c as f32))
                .collect::<Vec<_>>(),
        );
        eprintln!(
            "{tag}: GPU against the adaptive reference RMSE {rmse:.4} LSB (max {max:.2}); \
             adaptive against fixed {own:.4} LSB (max {own_max:.2})"
        );
        if rmse > 0.1 {
            failures.push(format!("{tag}: GPU off the reference by {rmse} LSB"));
        }
        if own > 0.5 {
            failures.push(format!("{tag}: adaptive off fixed by {own} LSB"));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// A ray-casting pipeline made on another thread beforehand (as the window makes a new
/// variant's, `PipelineJob`) renders the image the scene makes when it makes the pipeline
/// itself, bit for bit; once made, no job is left for it. The warmer's request is that
/// variant's at one pixel, and a warmer renders it. The same for slicing's pipelines.
#[test]
fn a_pipeline_made_on_another_thread_renders_the_same_image() {
    use voxview::gpu::warm::{Warmer, request_for};
    let v = phantom::from_spec("sphere:24").expect("phantom");
    let mut s = RenderSettings::new(Classification::Lut(TransferFunction::ramp(0.2, 1.0, 0.5)));
    s.layers = vec![IsoLayer {
        value: 0.5,
        color: [0.9, 0.8, 0.6],
        opacity: 0.7,
    }];
    s.shading.enabled = true;
    s.shading.gradients = Gradients::OnTheFly;
    s.jitter = false;
    let cam = OrbitCamera::default();
    let req = RenderRequest::new(Method::Raycast, s.clone(), cam, (40, 32));
    let mut beside = common::scene(&v);
    let job = beside
        .pipeline_job(&req)
        .expect("prepared")
        .expect("a new scene has not made the pipeline");
    assert!(!job.variant.precomputed && job.variant.shading && job.variant.layers == 1);
    let warm = request_for(&req, &job);
    assert_eq!((warm.size, warm.quality), ((1, 1), Quality::Full));
    assert_eq!(warm.settings.shading.gradients, Gradients::OnTheFly);
    // Where a warmer pays (lavapipe, Mesa's shader cache on), it renders the variant.
    if let Some(w) = Warmer::for_volume(common::ctx(), std::sync::Arc::new(v.clone())) {
        w.warm(&req, &job)
            .recv_timeout(std::time::Duration::from_secs(120))
            .expect("the warmer renders it");
    }
    std::thread::spawn(move || job.run()).join().expect("made");
    assert!(
        beside.pipeline_job(&req).expect("prepared").is_none(),
        "made: no job left"
    );
    let a = beside.render_image(&req).expect("render");
    let b = common::scene(&v).render_image(&req).expect("render");
    assert!(a.pixels.iter().any(|p| p[3] > 0.1), "the sphere is drawn");
    assert_eq!(a.pixels, b.pixels, "bit for bit");
    // A pre-computed variant asks the warmer for gradients from the gradient volume.
    let mut pre = req.clone();
    pre.settings.shading.gradients = Gradients::Precomputed;
    let job = common::scene(&v)
        .pipeline_job(&pre)
        .expect("prepared")
        .expect("new");
    assert!(job.variant.precomputed);
    assert_eq!(
        request_for(&pre, &job).settings.shading.gradients,
        Gradients::Precomputed
    );
    // Slicing: the pipelines of its slices (and caps) from both of its shaders, and the resolve
    // pass of a blend that has one, made beside; then no job is left for the image or its
    // coarse images, and both are the images of a scene that made them itself.
    let mut clipped = s.clone();
    clipped.clip = voxview::render::Clip {
        planes: vec![voxview::render::ClipPlane {
            normal: [1.0, 0.2, 0.0],
            d: 0.1,
        }],
        cap: true,
    };
    for (method, settings) in [
        (Method::SliceView, s.clone()),
        (
            Method::SliceObject,
            RenderSettings {
                blend: BlendMode::Maximum,
                ..s.clone()
            },
        ),
        (Method::SliceView, clipped),
    ] {
        let full = RenderRequest::new(method, settings, cam, (40, 32));
        let coarse = RenderRequest {
            quality: Quality::Coarse { scale: 0.5 },
            ..full.clone()
        };
        let label = format!("{} {:?}", method.label(), full.settings.blend);
        let mut beside = common::scene(&v);
        let job = beside
            .pipeline_job(&full)
            .expect("prepared")
            .unwrap_or_else(|| panic!("{label}: a new scene has not made them"));
        std::thread::spawn(move || job.run()).join().expect("made");
        for r in [&full, &coarse] {
            assert!(
                beside.pipeline_job(r).expect("prepared").is_none(),
                "{label}: made, no job left"
            );
        }
        for r in [&full, &coarse] {
            let a = beside.render_image(r).expect("render");
            let b = common::scene(&v).render_image(r).expect("render");
            assert!(a.pixels.iter().any(|p| p[3] > 0.1), "{label}: drawn");
            assert_eq!(a.pixels, b.pixels, "{label}: bit for bit");
        }
    }
}

/// Refined sampling (`Sampling::Refined`): the GPU follows the reference's rule (skipping on
/// and off the same image, bit for bit; jittered too); one step with sevenths of it where a
/// segment or the next one is visible comes at least twice as close to the integral (the reference at 1/16
/// voxel) as one step alone, on a steep shaded surface (Marschner–Lobb; the CT bone preset
/// where the scan is present); and where it does not apply (start-of-segment samples) the
/// image is the fixed rule's, bit for bit.
#[test]
fn refined_sampling_follows_the_reference_and_comes_closer_to_the_integral() {
    let ml = phantom::from_spec("marschner-lobb:41").expect("phantom");
    let mut steep = RenderSettings::new(Classification::Lut(TransferFunction::ramp(0.5, 0.6, 0.9)));
    steep.shading.enabled = true;
    // Gradient opacity scales each sub-segment by its own gradient's factor.
    let faded = RenderSettings {
        gradient_opacity: voxview::transfer::GradientOpacity::new(vec![
            voxview::transfer::GradientPoint {
                gradient: 0.0,
                factor: 0.1,
            },
            voxview::transfer::GradientPoint {
                gradient: 1.5,
                factor: 1.0,
            },
        ])
        .expect("curve"),
        ..steep.clone()
    };
    let mut cases: Vec<Named> = vec![
        ("ml steep shaded".into(), ml.clone(), steep),
        ("ml steep shaded, gradient opacity".into(), ml, faded),
    ];
    cases.extend(ct_presets(&["cranium/ct-bone.toml"]));
    // A 2D transfer function classifies each sub-segment with its own gradient: from the
    // gradient volume's one fetch, or on the fly.
    if std::path::Path::new(&common::data("ch2.nii.gz")).exists() {
        for (v, s, _, name) in common::preset_cases(&["ch2/boundaries-2d.toml"]) {
            for gradients in [Gradients::Precomputed, Gradients::OnTheFly] {
                let mut s = s.clone();
                s.shading.gradients = gradients;
                cases.push((format!("{name}, {gradients:?}"), v.clone(), s));
            }
        }
    }
    let cam = tilted();
    let size = (64, 64);
    let mut failures = Vec::new();
    for (name, v, s) in cases {
        let fixed = RenderSettings {
            jitter: false,
            sample_at: SampleAt::Mid,
            sampling: Sampling::Fixed,
            step: 1.0,
            ..s
        };
        let refined = RenderSettings {
            sampling: Sampling::Refined,
            ..fixed.clone()
        };
        assert!(refined.refined(), "{name}");
        let truth = common::reference(
            &v,
            &RenderSettings {
                step: 1.0 / 16.0,
                ..fixed.clone()
            },
            &cam,
            size,
        );
        let as_f32 = |img: &cpu::Image| -> Vec<[f32; 4]> {
            img.pixels.iter().map(|p| p.map(|c| c as f32)).collect()
        };
        let r_fixed = common::reference(&v, &fixed, &cam, size);
        let r_refined = common::reference(&v, &refined, &cam, size);
        let (e_fixed, _) = common::lsb(&truth.pixels, &as_f32(&r_fixed));
        let (e_refined, _) = common::lsb(&truth.pixels, &as_f32(&r_refined));
        let gpu = render_gpu(&v, &refined, &cam, size);
        let (agree, agree_max) = common::lsb(&r_refined.pixels, &gpu.pixels);
        // What the GPU's classification alone costs against the reference's, one step: the
        // 2D transfer function's table filters across its widgets' edges, which the
        // reference evaluates exactly (0.3–0.5 LSB on the MRI preset); elsewhere ~0.001.
        let (own, _) = common::lsb(&r_fixed.pixels, &render_gpu(&v, &fixed, &cam, size).pixels);
        eprintln!(
            "{name}: against the integral, one step {e_fixed:.3} LSB, refined {e_refined:.3}; \
             GPU against the refined reference {agree:.4} LSB (max {agree_max:.2}), \
             against the fixed one {own:.4}"
        );
        // Refined segments halve the error of one step; with the 2D transfer function, whose
        // widgets' gradient edges lie inside a voxel as a surface's do, by 0.62 (MRI preset).
        let gain = if refined.tf2d_on() { 0.7 } else { 0.5 };
        if e_refined > gain * e_fixed {
            failures.push(format!(
                "{name}: refined {e_refined} LSB against one step's {e_fixed}"
            ));
        }
        if agree > 0.1 + own {
            failures.push(format!(
                "{name}: GPU off the reference by {agree} LSB ({own} at one step)"
            ));
        }
        // Jittered: each sub-segment at the offset's place in it, the one holding the
        // segment's sample at that sample (taken once on the GPU, before the segment).
        let jittered = RenderSettings {
            jitter: true,
            ..refined.clone()
        };
        let (agree_j, _) = common::lsb(
            &common::reference(&v, &jittered, &cam, size).pixels,
            &render_gpu(&v, &jittered, &cam, size).pixels,
        );
        let fixed_j = RenderSettings {
            jitter: true,
            ..fixed.clone()
        };
        let (own_j, _) = common::lsb(
            &common::reference(&v, &fixed_j, &cam, size).pixels,
            &render_gpu(&v, &fixed_j, &cam, size).pixels,
        );
        eprintln!(
            "{name}: jittered, GPU against the reference {agree_j:.4} LSB (fixed {own_j:.4})"
        );
        if agree_j > 0.1 + own_j {
            failures.push(format!(
                "{name}: jittered, GPU off the reference by {agree_j} LSB"
            ));
        }
        let mut plain = common::scene(&v);
        let mut skip = common::scene(&v);
        common::assert_skipping_exact(&mut plain, &mut skip, &refined, &cam, &name);
        let start = RenderSettings {
            sample_at: SampleAt::Start,
            ..fixed.clone()
        };
        let start_refined = RenderSettings {
            sampling: Sampling::Refined,
            ..start.clone()
        };
        assert!(!start_refined.refined(), "{name}");
        let a = render_gpu(&v, &start, &cam, size);
        let b = render_gpu(&v, &start_refined, &cam, size);
        assert_eq!(differing(&a, &b), 0, "{name}: start samples changed");
    }
    assert!(failures.is_empty(), "{failures:?}");
}
