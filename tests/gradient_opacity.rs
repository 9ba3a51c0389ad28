//! Gradient-magnitude opacity: the closed form on a linear ramp (the CPU reference and the GPU
//! ray caster), every GPU method against the f64 reference on the CT and an MRI head (post- and
//! pre-integrated, precomputed and on-the-fly gradients), empty-space skipping exact with it,
//! presets and their version.

mod common;

use glam::DVec3;
use voxview::camera::OrbitCamera;
use voxview::cpu::{self, Analytic, Scene};
use voxview::method::Method;
use voxview::render::{BoxGeometry, Gradients, Integration, RenderSettings};
use voxview::transfer::preset::Preset;
use voxview::transfer::{GradientOpacity, GradientPoint};
use voxview::volume::phantom::Field;
use voxview::volume::{Placement, ValueMap, Volume, VoxelData};

/// f = 0.5 + 0.2 x over [−1, 1]³: |∇f| = 0.2 everywhere.
struct Ramp;
impl Field for Ramp {
    fn value(&self, p: DVec3) -> f64 {
        0.5 + 0.2 * p.x
    }
    fn gradient(&self, _p: DVec3) -> DVec3 {
        DVec3::new(0.2, 0.0, 0.0)
    }
    fn value_range(&self) -> [f64; 2] {
        [0.3, 0.7]
    }
}

fn curve(points: &[(f64, f64)]) -> GradientOpacity {
    GradientOpacity::new(
        points
            .iter()
            .map(|&(gradient, factor)| GradientPoint { gradient, factor })
            .collect(),
    )
    .expect("curve")
}

#[test]
fn gradient_opacity_on_a_linear_ramp_is_the_closed_form() {
    // The curve itself: linear between points, constant beyond, a jump taking the later point.
    let g = curve(&[(0.1, 0.3), (0.3, 0.9), (0.3, 0.2), (0.5, 0.2)]);
    for (x, want) in [
        (0.0, 0.3),
        (0.1, 0.3),
        (0.2, 0.6),
        (0.3, 0.2),
        (0.4, 0.2),
        (9.0, 0.2),
    ] {
        assert!((g.eval(x) - want).abs() < 1e-12, "G({x}) = {}", g.eval(x));
    }
    assert_eq!(GradientOpacity::default().eval(3.0), 1.0);

    let (c, alpha) = ([0.9, 0.6, 0.3], 0.08);
    let geometry = BoxGeometry::new([32; 3], DVec3::splat(2.0 / 32.0));
    let cam = OrbitCamera {
        azimuth_deg: 31.0,
        elevation_deg: 24.0,
        ..OrbitCamera::default()
    };
    let (w, h) = (24, 20);
    let sampler = Analytic {
        field: &Ramp,
        exact_gradient: true,
    };
    let g = curve(&[(0.1, 0.3), (0.3, 0.9)]);
    for step in [0.5, 1.0, 0.37] {
        let plain = common::deterministic(common::one_colour(c, alpha, 0.0), step);
        let s = RenderSettings {
            gradient_opacity: g.clone(),
            ..plain.clone()
        };
        let scene = |s| Scene {
            geometry,
            range: [0.3, 0.7],
            settings: s,
            camera: &cam,
        };
        let img = cpu::render(&sampler, &scene(&s), w, h);
        let exact = common::closed_form(&geometry, &cam, &s, (w, h), c, alpha, 0.6);
        let worst = img
            .pixels
            .iter()
            .zip(&exact)
            .flat_map(|(p, e)| (0..3).map(move |k| (p[k] - e[k]).abs()))
            .fold(0.0f64, f64::max);
        let without = cpu::render(&sampler, &scene(&plain), w, h);
        let moved = without
            .pixels
            .iter()
            .zip(&img.pixels)
            .filter(|(a, b)| (a[0] - b[0]).abs() > 0.02)
            .count();
        eprintln!("ramp, step {step}: worst {worst:e}, {moved} pixels changed by the curve");
        assert!(worst <= 1e-9, "step {step}: worst {worst:e}");
        assert!(moved > 100, "the factor 0.6 changes the image");
    }

    // The GPU: a ramp volume along x (f32), the curve flat at 0.6 from 0.2 to 2 times the slope
    // so the smaller differences within half a voxel of the x faces (the clamped texture: a
    // quarter to a half of the slope) read the same factor.
    let n = [40usize, 12, 10];
    let spacing = DVec3::new(1.0, 1.3, 1.6);
    let slope = 2.5; // data units per world unit
    let data: Vec<f32> = (0..n[0] * n[1] * n[2])
        .map(|i| (slope * (((i % n[0]) as f64) + 0.5) * spacing.x) as f32)
        .collect();
    let v = Volume::new(
        "ramp",
        n,
        VoxelData::F32(data),
        ValueMap::IDENTITY,
        Placement::with_spacing(spacing),
    );
    let geo = BoxGeometry::of(&v);
    let flat = curve(&[
        (0.0, 0.0),
        (0.2 * slope, 0.6),
        (2.0 * slope, 0.6),
        (3.0 * slope, 1.0),
    ]);
    for gradients in Gradients::ALL {
        let mut s = RenderSettings {
            gradient_opacity: flat.clone(),
            ..common::deterministic(common::one_colour(c, alpha, 0.0), 0.5)
        };
        s.shading.gradients = gradients;
        let cam = OrbitCamera {
            azimuth_deg: 37.0,
            elevation_deg: -52.0,
            ..OrbitCamera::default()
        };
        let size = (48, 40);
        let exact = common::closed_form(&geo, &cam, &s, size, c, alpha, 0.6);
        let gpu = common::render(&v, Method::Raycast, &s, &cam, size);
        let (rmse, max) = common::lsb(&exact, &gpu.pixels);
        eprintln!(
            "ramp volume on the GPU ({}): RMSE {rmse:.4} LSB, max {max:.3}",
            gradients.name()
        );
        assert!(rmse <= 1.0, "{}: RMSE {rmse} LSB", gradients.name());
        let truth = common::reference(&v, &s, &cam, size);
        let (rr, _) = common::lsb(
            &exact,
            &truth
                .pixels
                .iter()
                .map(|p| p.map(|x| x as f32))
                .collect::<Vec<_>>(),
        );
        assert!(
            rr <= 1e-3,
            "the reference on the ramp volume: RMSE {rr} LSB"
        );
    }
}

/// A curve for a volume: opacity scaled from 0.1 at a flat region to 1 at 5 % of the value
/// range per voxel (bone edges in the CT, tissue boundaries in the MRI).
fn boundary_curve(v: &Volume) -> GradientOpacity {
    let r = v.range();
    let voxel = v.spacing().min_element();
    curve(&[(0.0, 0.1), (0.05 * (r[1] - r[0]) / voxel, 1.0)])
}

fn cases() -> Vec<common::Case> {
    let mut out = common::tf_cases();
    for (v, s, _, _) in &mut out {
        s.gradient_opacity = boundary_curve(v);
    }
    out
}

#[test]
fn every_gpu_method_applies_gradient_opacity_as_the_reference_does() {
    for (v, s, cam, name) in cases() {
        for (integration, gradients) in [
            (Integration::Post, Gradients::Precomputed),
            (Integration::Post, Gradients::OnTheFly),
            (Integration::Pre, Gradients::Precomputed),
        ] {
            let mut s = RenderSettings {
                integration,
                ..s.clone()
            };
            s.shading.gradients = gradients;
            let flat = RenderSettings {
                gradient_opacity: GradientOpacity::default(),
                ..s.clone()
            };
            // Path-corrected slicing: the classic slice-distance opacity is off by itself on
            // this MRI TF (object-aligned 5.1 LSB without the curve, against 1.3 LSB
            // path-corrected). Pre-integrated: ray casting only.
            let check = common::Check {
                correct_path: true,
                slicing: integration == Integration::Post,
                min_changed: 200,
            };
            let tag = format!("{name} {} {}", integration.name(), gradients.name());
            common::assert_like_reference(&v, &flat, &s, &cam, (64, 64), &tag, &check);
        }
    }
}

#[test]
fn skipping_stays_exact_with_gradient_opacity() {
    for (v, s, cam, name) in cases() {
        let (mut plain, mut skip) = (common::scene(&v), common::scene(&v));
        common::assert_skipping_exact(&mut plain, &mut skip, &s, &cam, name);
    }
}

#[test]
fn presets_keep_gradient_opacity_in_version_2_and_refuse_bad_curves() {
    let p = common::preset("cranium/ct-bone.toml");
    assert_eq!(p.version, 1);
    assert!(p.settings().gradient_opacity.is_off());
    let text = Preset::from_settings("plain", p.method(), &p.settings(), &p.camera(), None)
        .to_toml()
        .expect("toml");
    assert!(
        text.contains("version = 1") && !text.contains("gradient_opacity"),
        "without gradient opacity a preset stays version 1"
    );
    let mut s = p.settings();
    s.gradient_opacity = curve(&[(0.0, 0.1), (120.0, 1.0)]);
    let text = Preset::from_settings("edges", p.method(), &s, &p.camera(), None)
        .to_toml()
        .expect("toml");
    assert!(text.contains("version = 2"), "{text}");
    let back = Preset::parse(&text, std::path::Path::new("edges.toml")).expect("parse");
    assert_eq!(back.settings().gradient_opacity, s.gradient_opacity);
    // The file without its gradient-opacity table, and a table of our own after it.
    let at = text.find("gradient_opacity").expect("written");
    let head = &text[..text[..at].rfind('\n').map_or(0, |i| i + 1)];
    let section = "[gradient_opacity]";
    for (bad, what) in [
        (
            format!("{head}{section}\npoints = [{{ gradient = 0.0, factor = 1.5 }}]\n"),
            "field 'gradient_opacity': gradient opacity point 1: factor 1.5 is not in [0, 1]",
        ),
        (
            format!("{head}{section}\npoints = [{{ gradient = -1.0, factor = 0.5 }}]\n"),
            "gradient -1 must be finite and ≥ 0",
        ),
        (
            format!(
                "{head}{section}\npoints = [{}]\n",
                ["{ gradient = 1.0, factor = 0.5 }"; 9].join(", ")
            ),
            "at most 8 gradient opacity points, got 9",
        ),
        (
            format!(
                "{}{section}\npoints = [{{ gradient = 1.0, factor = 0.5 }}]\n",
                head.replace("version = 2", "version = 1")
            ),
            "needs version = 2",
        ),
        (
            text.replace("version = 2", "version = 4"),
            "newer than this program",
        ),
    ] {
        let err = Preset::parse(&bad, std::path::Path::new("bad.toml"))
            .expect_err(what)
            .to_string();
        assert!(err.contains(what), "{what}: {err}");
    }
}
