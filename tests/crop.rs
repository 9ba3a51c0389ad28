//! The crop box: exact against closed forms (the CPU reference and the GPU ray caster), every
//! GPU method against the f64 reference on the CT and an MRI head, empty-space skipping exact
//! with it, presets and the command line.

mod common;

use glam::DVec3;
use voxview::camera::OrbitCamera;
use voxview::cpu::{self, Analytic, Scene};
use voxview::method::Method;
use voxview::render::{BoxGeometry, Crop, RenderSettings, ray_aabb};
use voxview::transfer::preset::Preset;

/// Chord of a line through the box [lo, hi] for t ≥ 0 (Liang–Barsky, apart from the renderer's
/// slab test on purpose).
fn chord(o: DVec3, d: DVec3, lo: DVec3, hi: DVec3) -> f64 {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for a in 0..3 {
        if d[a] == 0.0 {
            if o[a] < lo[a] || o[a] > hi[a] {
                return 0.0;
            }
            continue;
        }
        let (mut ta, mut tb) = ((lo[a] - o[a]) / d[a], (hi[a] - o[a]) / d[a]);
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        t0 = t0.max(ta);
        t1 = t1.min(tb);
    }
    (t1 - t0).max(0.0)
}

#[test]
fn a_box_cropped_in_half_gives_half_the_closed_form_integral() {
    let geometry = BoxGeometry::new([40, 30, 20], DVec3::new(1.0, 1.5, 2.0));
    let (c, alpha) = ([0.9, 0.6, 0.3], 0.02);
    let sigma = -(1.0f64 - alpha).ln() / geometry.voxel();
    let sampler = Analytic {
        field: &common::Constant,
        exact_gradient: true,
    };
    let (w, h) = (24, 18);
    let half_z = Crop {
        lo: [0.0, 0.0, 0.5],
        hi: [1.0, 1.0, 1.0],
    };
    let odd = Crop {
        lo: [0.1, 0.25, 0.0],
        hi: [0.7, 0.9, 0.35],
    };
    // Looking straight down z, orthographic: every ray crosses the whole depth, and half of it
    // when half the box is cropped away.
    let down = OrbitCamera {
        elevation_deg: 90.0,
        distance: 2.5,
        orthographic: true,
        ..OrbitCamera::default()
    };
    let oblique = OrbitCamera {
        azimuth_deg: 37.0,
        elevation_deg: 21.0,
        distance: 2.5,
        ..OrbitCamera::default()
    };
    let mut worst = 0.0f64;
    let mut worst_half = 0.0f64;
    for step in [1.0, 0.37, 3.0] {
        for cam in [down, oblique] {
            let full_s = common::deterministic(common::one_colour(c, alpha, 1.0), step);
            let full = cpu::render(
                &sampler,
                &Scene {
                    geometry,
                    range: [0.0, 1.0],
                    settings: &full_s,
                    camera: &cam,
                },
                w,
                h,
            );
            for crop in [half_z, odd] {
                let s = RenderSettings {
                    crop,
                    ..full_s.clone()
                };
                let img = cpu::render(
                    &sampler,
                    &Scene {
                        geometry,
                        range: [0.0, 1.0],
                        settings: &s,
                        camera: &cam,
                    },
                    w,
                    h,
                );
                let (lo, hi) = geometry.crop_bounds(&crop);
                let frame = cam.frame(geometry.radius(), w, h);
                let mut hits = 0;
                for y in 0..h {
                    for x in 0..w {
                        let i = (y * w + x) as usize;
                        let ray = frame.ray(f64::from(x) + 0.5, f64::from(y) + 0.5, w, h);
                        let len = chord(ray.origin, ray.dir, lo, hi);
                        hits += usize::from(len > 0.0);
                        let tr = (-sigma * len).exp();
                        let px = img.pixels[i];
                        let exact = common::over_background(c, s.background, tr);
                        for (p, e) in px.iter().zip(&exact).take(3) {
                            worst = worst.max((p - e).abs() / e);
                        }
                        if crop == half_z && cam == down {
                            let whole = full.pixels[i];
                            let (dc, df) = (
                                common::depth(px[0], c[0], s.background[0], sigma),
                                common::depth(whole[0], c[0], s.background[0], sigma),
                            );
                            if df > 0.0 {
                                worst_half = worst_half.max((dc / df - 0.5).abs());
                            }
                        }
                    }
                }
                assert!(hits > 20, "the cropped box is in view");
            }
        }
    }
    eprintln!(
        "cropped box: worst relative error {worst:e}, half crop depth ratio off by {worst_half:e}"
    );
    assert!(worst <= 1e-6, "worst relative error {worst:e}");
    assert!(
        worst_half <= 1e-6,
        "half the box: depth ratio off 0.5 by {worst_half:e}"
    );
}

#[test]
fn the_gpu_ray_caster_crops_a_constant_box_as_the_closed_form() {
    let v = common::constant_box();
    let (c, alpha) = ([0.9, 0.6, 0.3], 0.05);
    let s = RenderSettings {
        crop: Crop {
            lo: [0.2, 0.0, 0.5],
            hi: [1.0, 0.8, 1.0],
        },
        ..common::deterministic(common::one_colour(c, alpha, 0.0), 0.25)
    };
    let geo = BoxGeometry::of(&v);
    let (lo, hi) = geo.crop_bounds(&s.crop);
    let sigma = -(1.0f64 - alpha).ln() / geo.voxel();
    let cam = OrbitCamera {
        azimuth_deg: 37.0,
        elevation_deg: -52.0,
        ..OrbitCamera::default()
    };
    let (w, h) = (64, 48);
    let img = common::render(&v, Method::Raycast, &s, &cam, (w, h));
    let frame = cam.frame(geo.radius(), w, h);
    let exact: Vec<[f64; 4]> = (0..w * h)
        .map(|i| {
            let ray = frame.ray(f64::from(i % w) + 0.5, f64::from(i / w) + 0.5, w, h);
            let tr = (-sigma * chord(ray.origin, ray.dir, lo, hi)).exp();
            common::over_background(c, s.background, tr)
        })
        .collect();
    let (rmse, max) = common::lsb(&exact, &img.pixels);
    eprintln!("cropped constant box on the GPU vs closed form: RMSE {rmse:.4} LSB, max {max:.3}");
    assert!(rmse <= 1.0, "RMSE {rmse} LSB (max {max})");
}

/// Two crops per case: a half cut away (a face through the middle) and a corner block.
const CROPS: [Crop; 2] = [
    Crop {
        lo: [0.0, 0.0, 0.0],
        hi: [1.0, 0.55, 1.0],
    },
    Crop {
        lo: [0.3, 0.1, 0.2],
        hi: [0.9, 0.7, 0.85],
    },
];

fn cases() -> Vec<common::Case> {
    common::preset_cases(&[
        "cranium/ct-bone.toml",
        "cranium/two-iso-surfaces.toml",
        "ch2/mri-head.toml",
    ])
}

#[test]
fn every_gpu_method_crops_as_the_reference_does() {
    let check = common::Check {
        correct_path: false,
        slicing: true,
        min_changed: 50,
    };
    for (v, s, cam, name) in cases() {
        for crop in CROPS {
            let cropped = RenderSettings { crop, ..s.clone() };
            let tag = format!("{name} {crop:?}");
            common::assert_like_reference(&v, &s, &cropped, &cam, (64, 64), &tag, &check);
        }
    }
}

#[test]
fn skipping_stays_exact_with_a_crop() {
    for (v, s, cam, name) in cases() {
        let (mut plain, mut skip) = (common::scene(&v), common::scene(&v));
        for crop in CROPS {
            let s = RenderSettings { crop, ..s.clone() };
            common::assert_skipping_exact(
                &mut plain,
                &mut skip,
                &s,
                &cam,
                &format!("{name} {crop:?}"),
            );
        }
    }
}

#[test]
fn presets_keep_the_crop_and_refuse_a_bad_one() {
    let p = common::preset("cranium/ct-bone.toml");
    let mut s = p.settings();
    assert!(s.crop.is_full(), "shipped presets keep the whole box");
    assert!(
        !p.to_toml().expect("toml").contains("crop"),
        "no crop written when none is set"
    );
    s.crop = CROPS[1];
    let q = Preset::from_settings("cut", p.method(), &s, &p.camera(), None);
    let text = q.to_toml().expect("toml");
    let back = Preset::parse(&text, std::path::Path::new("cut.toml")).expect("parse");
    assert_eq!(back.settings().crop, CROPS[1]);
    for (bad, what) in [
        (
            "lo = [0.5, 0.0, 0.0]\nhi = [0.4, 1.0, 1.0]",
            "keeps nothing",
        ),
        (
            "lo = [-0.1, 0.0, 0.0]\nhi = [1.0, 1.0, 1.0]",
            "within 0 … 1",
        ),
    ] {
        // The crop table's lines replaced, the rest of the file kept.
        let mut lines: Vec<&str> = Vec::new();
        let mut in_crop = false;
        for l in text.lines() {
            if l.starts_with('[') {
                in_crop = l == "[render.crop]";
                lines.push(l);
                if in_crop {
                    lines.push(bad);
                }
            } else if !in_crop {
                lines.push(l);
            }
        }
        assert!(lines.contains(&"[render.crop]"), "{text}");
        let broken = lines.join("\n");
        let err = Preset::parse(&broken, std::path::Path::new("bad.toml"))
            .expect_err("bad crop")
            .to_string();
        assert!(err.contains("render.crop") && err.contains(what), "{err}");
    }
    // The command line.
    for (arg, what) in [
        ("0,1,0,1,0.6,0.4", "keeps nothing"),
        ("0,1,0,1", "needs six"),
        ("0,1,0,1,x,1", "six numbers"),
        ("0,1,0,1,0,1.5", "within 0 … 1"),
    ] {
        let err = Crop::parse(arg).expect_err(arg);
        assert!(err.contains(what), "{arg}: {err}");
    }
    assert_eq!(Crop::parse("0, 1, 0, 1, 0, 1"), Ok(Crop::FULL));
    // The reference's clipping is the renderers': the full crop is the box.
    let geo = BoxGeometry::new([3, 4, 5], DVec3::new(0.7, 1.1, 1.9));
    let (lo, hi) = geo.crop_bounds(&Crop::FULL);
    assert_eq!((lo, hi), (-geo.half, geo.half));
    let d = DVec3::new(0.3, -0.5, 0.8).normalize();
    assert_eq!(
        ray_aabb(DVec3::new(-3.0, 4.0, -6.0), d, lo, hi),
        voxview::render::ray_box(DVec3::new(-3.0, 4.0, -6.0), d, geo.half)
    );
}
