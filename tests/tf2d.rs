//! The 2D transfer function over (value, |∇f|): the closed form on a linear ramp (the CPU
//! reference and the GPU ray caster), every GPU method against the f64 reference on the CT and
//! the Colin27 MRI head (precomputed and on-the-fly gradients, with a clip plane capped, and with
//! a crop box, the capped plane and gradient opacity together),
//! empty-space skipping exact with it, presets and their version.

mod common;

use glam::DVec3;
use voxview::camera::OrbitCamera;
use voxview::cpu::{self, Analytic, Scene};
use voxview::method::Method;
use voxview::render::{BoxGeometry, ClipPlane, Crop, Gradients, Integration, RenderSettings};
use voxview::transfer::preset::Preset;
use voxview::transfer::tf2d::{Widget, WidgetShape};
use voxview::transfer::{Classification, GradientOpacity, GradientPoint, Tf2d, TransferFunction};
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

/// A widget over every value in `values`, flat in value, over gradients `gradient`.
fn slab(values: [f64; 2], gradient: [f64; 2], color: [f64; 3], alpha: f64) -> Widget {
    Widget {
        shape: WidgetShape::Trapezoid,
        value: [values[0], values[0], values[1], values[1]],
        gradient,
        color,
        alpha,
    }
}

fn worst(img: &[[f64; 4]], exact: &[[f64; 4]]) -> f64 {
    img.iter()
        .zip(exact)
        .flat_map(|(p, e)| (0..3).map(move |k| (p[k] - e[k]).abs()))
        .fold(0.0f64, f64::max)
}

#[test]
fn the_2d_tf_on_a_linear_ramp_is_the_closed_form() {
    // The 1D TF (c1, α1) everywhere plus a widget (c2, α2) over every value at the ramp's
    // gradient 0.2: one medium of opacity α1 + α2 and the opacity-weighted colour. A widget
    // whose gradient range misses 0.2 leaves the 1D image.
    let (c1, a1) = ([0.9, 0.6, 0.3], 0.05);
    let (c2, a2) = ([0.1, 0.4, 0.95], 0.07);
    let mixed: [f64; 3] = std::array::from_fn(|k| (a1 * c1[k] + a2 * c2[k]) / (a1 + a2));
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
    fn scene<'a>(geometry: BoxGeometry, s: &'a RenderSettings, cam: &'a OrbitCamera) -> Scene<'a> {
        Scene {
            geometry,
            range: [0.3, 0.7],
            settings: s,
            camera: cam,
        }
    }
    for step in [0.5, 1.0, 0.37] {
        let plain = common::deterministic(common::one_colour(c1, a1, 0.0), step);
        let on = |gradient| RenderSettings {
            tf2d: Tf2d {
                gradient_max: 1.0,
                widgets: vec![slab([0.0, 1.0], gradient, c2, a2)],
            },
            ..plain.clone()
        };
        let (inside, outside) = (on([0.1, 0.3]), on([0.25, 0.5]));
        let img = cpu::render(&sampler, &scene(geometry, &inside, &cam), w, h);
        let e = worst(
            &img.pixels,
            &common::closed_form(&geometry, &cam, &plain, (w, h), mixed, a1 + a2, 1.0),
        );
        let off = cpu::render(&sampler, &scene(geometry, &outside, &cam), w, h);
        let e_off = worst(
            &off.pixels,
            &common::closed_form(&geometry, &cam, &plain, (w, h), c1, a1, 1.0),
        );
        eprintln!("ramp, step {step}: worst {e:e} in range, {e_off:e} out of range");
        assert!(e <= 1e-9 && e_off <= 1e-9, "step {step}: {e:e}, {e_off:e}");
    }

    // The GPU: a ramp volume along x (f32), the widget's gradient range from 0.1 to 3 times
    // the slope so the smaller differences within half a voxel of the x faces (the clamped
    // texture: a quarter to a half of the slope) are inside it too.
    let n = [40usize, 12, 10];
    let spacing = DVec3::new(1.0, 1.3, 1.6);
    let slope = 2.5;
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
    for gradients in Gradients::ALL {
        let mut s = RenderSettings {
            tf2d: Tf2d {
                gradient_max: 4.0 * slope,
                widgets: vec![slab([-1e3, 1e3], [0.1 * slope, 3.0 * slope], c2, a2)],
            },
            ..common::deterministic(common::one_colour(c1, a1, 0.0), 0.5)
        };
        s.shading.gradients = gradients;
        let cam = OrbitCamera {
            azimuth_deg: 37.0,
            elevation_deg: -52.0,
            ..OrbitCamera::default()
        };
        let size = (48, 40);
        let exact = common::closed_form(&geo, &cam, &s, size, mixed, a1 + a2, 1.0);
        for method in [Method::Raycast, Method::SliceView, Method::SliceObject] {
            let mut scene = common::scene(&v);
            let gpu = common::render_with(&mut scene, method, common::plain(true), &s, &cam, size);
            let (rmse, max) = common::lsb(&exact, &gpu.pixels);
            eprintln!(
                "ramp volume, {} ({}): RMSE {rmse:.4} LSB, max {max:.3}",
                method.name(),
                gradients.name()
            );
            // Ray casting is the closed form's segmentation; slicing's slabs are not (the
            // path-corrected slab lengths differ at the box's faces).
            let bound = if method == Method::Raycast { 1.0 } else { 2.0 };
            assert!(
                rmse <= bound,
                "{} {}: RMSE {rmse} LSB",
                method.name(),
                gradients.name()
            );
        }
    }
}

/// A boundary widget for a volume: Kniss's triangle, apex at 40 % of the value range and zero
/// gradient, widening to 10 … 70 % at a gradient of 10 % of the range per voxel; the table's top
/// 1.5 times higher.
fn boundary(v: &Volume) -> Tf2d {
    let [lo, hi] = v.range();
    let span = hi - lo;
    let g = 0.1 * span / v.spacing().min_element();
    Tf2d {
        gradient_max: 1.5 * g,
        widgets: vec![Widget {
            shape: WidgetShape::Triangle,
            value: [
                lo + 0.1 * span,
                lo + 0.4 * span,
                lo + 0.4 * span,
                lo + 0.7 * span,
            ],
            gradient: [0.0, g],
            color: [0.95, 0.75, 0.6],
            alpha: 0.3,
        }],
    }
}

fn cases() -> Vec<common::Case> {
    let mut out = common::tf_cases();
    for (v, s, _, _) in &mut out {
        s.tf2d = boundary(v);
    }
    out
}

#[test]
fn every_gpu_method_classifies_with_the_2d_tf_as_the_reference_does() {
    for (v, s, cam, name) in cases() {
        let flat = RenderSettings {
            tf2d: Tf2d::default(),
            ..s.clone()
        };
        for gradients in Gradients::ALL {
            let mut with = s.clone();
            let mut without = flat.clone();
            with.shading.gradients = gradients;
            without.shading.gradients = gradients;
            let check = common::Check {
                correct_path: true,
                slicing: true,
                min_changed: 200,
            };
            let tag = format!("{name} {}", gradients.name());
            common::assert_like_reference(&v, &without, &with, &cam, (64, 64), &tag, &check);
        }
        // A capped clip plane through the middle: the cap is classified by the 2D TF too.
        let cut = |mut s: RenderSettings| {
            s.clip.planes = vec![ClipPlane {
                normal: [0.3, -0.2, 1.0],
                d: 0.0,
            }];
            s.clip.cap = true;
            s
        };
        let check = common::Check {
            correct_path: true,
            slicing: true,
            min_changed: 100,
        };
        let tag = format!("{name} clipped and capped");
        common::assert_like_reference(
            &v,
            &cut(flat.clone()),
            &cut(s.clone()),
            &cam,
            (64, 64),
            &tag,
            &check,
        );
        // Everything at once: a crop box, the capped plane, gradient opacity and the widget.
        let all = |mut s: RenderSettings| {
            s.crop = Crop {
                lo: [0.1, 0.0, 0.15],
                hi: [0.9, 0.8, 1.0],
            };
            let r = v.range();
            let g = 0.05 * (r[1] - r[0]) / v.spacing().min_element();
            s.gradient_opacity = GradientOpacity::new(vec![
                GradientPoint {
                    gradient: 0.0,
                    factor: 0.2,
                },
                GradientPoint {
                    gradient: g,
                    factor: 1.0,
                },
            ])
            .expect("curve");
            cut(s)
        };
        let tag = format!("{name} cropped, clipped, capped, gradient opacity");
        common::assert_like_reference(
            &v,
            &all(flat.clone()),
            &all(s.clone()),
            &cam,
            (64, 64),
            &tag,
            &check,
        );
    }
}

#[test]
fn skipping_stays_exact_with_the_2d_tf() {
    for (v, mut s, cam, name) in cases() {
        // Only the widgets: the 1D TF transparent, so every opaque cell is the 2D TF's.
        let (mut plain, mut skip) = (common::scene(&v), common::scene(&v));
        common::assert_skipping_exact(&mut plain, &mut skip, &s, &cam, name);
        s.classification = Classification::Lut(TransferFunction::default());
        let tag = format!("{name}, widgets alone");
        common::assert_skipping_exact(&mut plain, &mut skip, &s, &cam, &tag);
    }
}

#[test]
fn presets_keep_the_2d_tf_in_version_3_and_refuse_bad_widgets() {
    let p = common::preset("cranium/ct-bone.toml");
    let mut s = p.settings();
    s.tf2d = Tf2d {
        gradient_max: 600.0,
        widgets: vec![
            Widget {
                shape: WidgetShape::Triangle,
                value: [-900.0, -500.0, -500.0, -100.0],
                gradient: [0.0, 400.0],
                color: [0.9, 0.7, 0.6],
                alpha: 0.3,
            },
            slab([300.0, 2000.0], [100.0, 600.0], [1.0, 1.0, 0.9], 0.5),
        ],
    };
    let text = Preset::from_settings("skin", p.method(), &s, &p.camera(), None)
        .to_toml()
        .expect("toml");
    assert!(
        text.contains("version = 3") && text.contains("[tf2d]"),
        "{text}"
    );
    let back = Preset::parse(&text, std::path::Path::new("skin.toml")).expect("parse");
    assert_eq!(back.settings().tf2d, s.tf2d);
    // Without widgets nothing is written and the version stays 1.
    let plain = Preset::from_settings("plain", p.method(), &p.settings(), &p.camera(), None)
        .to_toml()
        .expect("toml");
    assert!(plain.contains("version = 1") && !plain.contains("tf2d"));
    let first = "shape = \"triangle\"";
    for (bad, what) in [
        (
            text.replace("version = 3", "version = 2"),
            "field 'tf2d' needs version = 3",
        ),
        (
            text.replace("gradient_max = 600.0", "gradient_max = -1.0"),
            "field 'tf2d': gradient_max -1 must be finite and > 0",
        ),
        (text.replacen(first, "shape = \"circle\"", 1), "circle"),
        (
            text.replace("alpha = 0.3", "alpha = 1.3"),
            "field 'tf2d': widget 1: opacity 1.3 is not in [0, 1]",
        ),
        (
            text.replace("value = [-900.0, -500.0", "value = [-400.0, -500.0"),
            "widget 1: value corners [-400.0, -500.0, -500.0, -100.0] must not decrease",
        ),
        (
            text.replace("[render]\n", "[render]\nclassification = \"pre\"\n"),
            "\"pre\" takes a 1D transfer function",
        ),
        (
            text.replace("version = 3", "version = 4"),
            "newer than this program",
        ),
    ] {
        assert_ne!(bad, text, "{what}: the edit applies");
        let err = Preset::parse(&bad, std::path::Path::new("bad.toml"))
            .expect_err(what)
            .to_string();
        assert!(err.contains(what), "{what}: {err}");
    }
    // Settings refuse pre-integration with a 2D TF, and renderers never pre-integrate it.
    s.integration = Integration::Pre;
    assert!(
        s.validate()
            .expect_err("pre")
            .contains("1D transfer function")
    );
    assert!(!s.pre_integrated());
}
