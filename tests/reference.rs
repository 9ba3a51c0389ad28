//! The CPU reference renderer against closed-form integrals of the emission–absorption model.

mod common;

use glam::DVec3;
use voxview::camera::OrbitCamera;
use voxview::cpu::{self, Analytic, Scene};
use voxview::render::{BoxGeometry, RenderSettings, SampleAt, sample_offset};
use voxview::transfer::IsoLayer;
use voxview::transfer::{Classification, ControlPoint, TransferFunction};
use voxview::volume::phantom::{Field, GaussianBlob};

/// Chord length of a line through an axis-aligned box, clipped to t ≥ 0 (Liang–Barsky; written
/// apart from the renderer's slab test on purpose).
fn chord(o: DVec3, d: DVec3, half: DVec3) -> (f64, f64) {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for a in 0..3 {
        let (oa, da, h) = (o[a], d[a], half[a]);
        if da == 0.0 {
            if oa.abs() > h {
                return (0.0, 0.0);
            }
            continue;
        }
        let (mut ta, mut tb) = ((-h - oa) / da, (h - oa) / da);
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        t0 = t0.max(ta);
        t1 = t1.min(tb);
    }
    if t1 > t0 { (t0, t1) } else { (0.0, 0.0) }
}

fn poses() -> Vec<OrbitCamera> {
    let mut v = Vec::new();
    for (az, el, ortho) in [
        (-90.0, 0.0, true),
        (0.0, 0.0, false),
        (37.0, 21.0, false),
        (-143.0, -64.0, true),
        (10.0, 89.0, false),
    ] {
        v.push(OrbitCamera {
            azimuth_deg: az,
            elevation_deg: el,
            distance: 2.5,
            orthographic: ortho,
            ..OrbitCamera::default()
        });
    }
    v
}

#[test]
fn homogeneous_box_matches_the_closed_form() {
    let geometry = BoxGeometry::new([40, 30, 20], DVec3::new(1.0, 1.5, 2.0));
    let (c, alpha) = ([0.9, 0.6, 0.3], 0.02);
    let tf = TransferFunction::new(vec![ControlPoint {
        value: 1.0,
        color: c,
        alpha,
    }])
    .expect("tf");
    let sigma = -(1.0 - alpha).ln() / geometry.voxel();
    let field = common::Constant;
    let sampler = Analytic {
        field: &field,
        exact_gradient: true,
    };
    let (w, h) = (24, 18);
    let mut worst = 0.0f64;
    for step in [1.0, 0.37, 3.0] {
        let s = common::deterministic(Classification::Lut(tf.clone()), step);
        for cam in poses() {
            let scene = Scene {
                geometry,
                range: [0.0, 1.0],
                settings: &s,
                camera: &cam,
            };
            let img = cpu::render(&sampler, &scene, w, h);
            let frame = cam.frame(geometry.radius(), w, h);
            let mut hits = 0;
            for y in 0..h {
                for x in 0..w {
                    let ray = frame.ray(f64::from(x) + 0.5, f64::from(y) + 0.5, w, h);
                    let (t0, t1) = chord(ray.origin, ray.dir, geometry.half);
                    let tr = (-sigma * (t1 - t0)).exp();
                    hits += usize::from(t1 > t0);
                    let px = img.pixels[(y * w + x) as usize];
                    let exact = common::over_background(c, s.background, tr);
                    for (p, e) in px.iter().zip(&exact).take(3) {
                        worst = worst.max((p - e).abs() / e);
                    }
                }
            }
            assert!(hits > 20, "the box is in view");
        }
    }
    eprintln!("constant box: worst relative error {worst:e}");
    assert!(worst <= 1e-6, "worst relative error {worst:e}");
}

#[test]
fn gaussian_blob_matches_the_erf_closed_form() {
    // A 64³ grid over the phantom cube: render space is phantom space.
    let n = 64;
    let sp = 2.0 / (n - 1) as f64;
    let geometry = BoxGeometry::new([n; 3], DVec3::splat(sp));
    let blob = GaussianBlob {
        amplitude: 1.0,
        centre: DVec3::new(0.1, -0.05, 0.2),
        sigma: 0.25,
    };
    let density = 0.08; // extinction per voxel at value 1
    let color = [1.0, 0.8, 0.5];
    let sampler = Analytic {
        field: &blob,
        exact_gradient: true,
    };
    let (w, h) = (20, 20);
    let mut worst = 0.0f64;
    let s = common::deterministic(Classification::Absorption { color, density }, 0.05);
    for cam in poses() {
        let scene = Scene {
            geometry,
            range: [0.0, 1.0],
            settings: &s,
            camera: &cam,
        };
        let frame = cam.frame(geometry.radius(), w, h);
        for y in 0..h {
            for x in 0..w {
                let ray = frame.ray(f64::from(x) + 0.5, f64::from(y) + 0.5, w, h);
                // Samples at segment midpoints (offset 0.5): second-order quadrature.
                let px = cpu::trace(&sampler, &scene, &ray, 0.5);
                let (ta, tb) = chord(ray.origin, ray.dir, geometry.half);
                // τ = σ₀ e^(−b²/2s²) s √(π/2) [erf((t_b−t_c)/(√2 s)) − erf((t_a−t_c)/(√2 s))]
                let sigma0 = density / geometry.voxel();
                let tc = (blob.centre - ray.origin).dot(ray.dir);
                let b2 = (ray.origin + ray.dir * tc - blob.centre).length_squared();
                let sq = std::f64::consts::SQRT_2 * blob.sigma;
                let tau = if tb > ta {
                    sigma0
                        * (-b2 / (2.0 * blob.sigma * blob.sigma)).exp()
                        * blob.sigma
                        * (std::f64::consts::PI / 2.0).sqrt()
                        * (libm::erf((tb - tc) / sq) - libm::erf((ta - tc) / sq))
                } else {
                    0.0
                };
                let tr = (-tau).exp();
                for k in 0..3 {
                    let exact = color[k] * (1.0 - tr) + s.background[k] * tr;
                    worst = worst.max((px[k] - exact).abs() / exact);
                }
            }
        }
    }
    eprintln!("gaussian blob: worst relative error {worst:e}");
    assert!(worst <= 1e-6, "worst relative error {worst:e}");
}

/// Observed orders log2(e_k / e_{k+1}) of the differences between successive halvings.
fn observed_orders(at: SampleAt) -> Vec<f64> {
    let offset = sample_offset(at, None);
    let n = 48;
    let geometry = BoxGeometry::new([n; 3], DVec3::splat(2.0 / (n - 1) as f64));
    let blob = GaussianBlob {
        amplitude: 1.0,
        centre: DVec3::new(0.3, 0.1, -0.2),
        sigma: 0.35,
    };
    let sampler = Analytic {
        field: &blob,
        exact_gradient: true,
    };
    let cam = OrbitCamera {
        azimuth_deg: 23.0,
        elevation_deg: 17.0,
        ..OrbitCamera::default()
    };
    let (w, h) = (24, 24);
    let render = |step: f64| -> Vec<f64> {
        let s = RenderSettings {
            sample_at: at,
            ..common::deterministic(
                Classification::Absorption {
                    color: [1.0; 3],
                    density: 0.1,
                },
                step,
            )
        };
        let scene = Scene {
            geometry,
            range: [0.0, 1.0],
            settings: &s,
            camera: &cam,
        };
        let frame = cam.frame(geometry.radius(), w, h);
        (0..w * h)
            .map(|i| {
                let ray = frame.ray(f64::from(i % w) + 0.5, f64::from(i / w) + 0.5, w, h);
                cpu::trace(&sampler, &scene, &ray, offset)[3]
            })
            .collect()
    };
    let imgs: Vec<_> = [1.0, 0.5, 0.25, 0.125].iter().map(|&d| render(d)).collect();
    let e: Vec<f64> = imgs
        .windows(2)
        .map(|w| {
            (w[0]
                .iter()
                .zip(&w[1])
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                / w[0].len() as f64)
                .sqrt()
        })
        .collect();
    e.windows(2).map(|p| (p[0] / p[1]).log2()).collect()
}

#[test]
fn riemann_compositing_converges_with_order_one() {
    let orders = observed_orders(SampleAt::Start);
    eprintln!("left-point orders {orders:?}");
    for p in orders {
        assert!(
            (0.8..=1.3).contains(&p),
            "left-point samples: observed order {p}"
        );
    }
}

#[test]
fn midpoint_samples_converge_with_order_two() {
    let orders = observed_orders(SampleAt::Mid);
    eprintln!("midpoint orders {orders:?}");
    for p in orders {
        assert!(
            (1.8..=2.3).contains(&p),
            "midpoint samples: observed order {p}"
        );
    }
}

/// Value x + 0.5 (0 … 1 across the box [-0.5, 0.5]³): one iso crossing per ray along x.
struct RampX;
impl Field for RampX {
    fn value(&self, p: DVec3) -> f64 {
        p.x + 0.5
    }
    fn gradient(&self, _p: DVec3) -> DVec3 {
        DVec3::X
    }
    fn value_range(&self) -> [f64; 2] {
        [0.0, 1.0]
    }
}

#[test]
fn midpoint_samples_test_the_whole_ray_for_iso_crossings() {
    // Rays along +x through the ramp cross every iso value in (0, 1) exactly once. With midpoint
    // samples the half segments at the entry and the exit are tested too, so every layer is
    // found once, wherever it lies and whatever the step; start-of-segment samples miss a
    // crossing that lies past the last sample.
    let geometry = BoxGeometry::new([10; 3], DVec3::splat(0.1));
    let sampler = Analytic {
        field: &RampX,
        exact_gradient: true,
    };
    let cam = OrbitCamera {
        azimuth_deg: 180.0,
        elevation_deg: 0.0,
        orthographic: true,
        distance: 3.0,
        ..OrbitCamera::default()
    };
    let frame = cam.frame(geometry.radius(), 8, 8);
    let ray = frame.ray(4.5, 4.5, 8, 8);
    assert!(ray.dir.x > 0.999, "the ray runs along +x: {}", ray.dir);
    let opacity = 0.6;
    let layer = |value: f64| IsoLayer {
        value,
        color: [1.0, 0.5, 0.25],
        opacity,
    };
    let mut start_missed = 0;
    for step in [0.3, 1.0, 2.7, 7.0, 20.0] {
        for value in [0.001, 0.01, 0.04, 0.3, 0.5, 0.77, 0.96, 0.99, 0.999] {
            let found = |at: SampleAt| {
                let s = RenderSettings {
                    sample_at: at,
                    layers: vec![layer(value)],
                    ..common::deterministic(Classification::Lut(TransferFunction::default()), step)
                };
                let scene = Scene {
                    geometry,
                    range: [0.0, 1.0],
                    settings: &s,
                    camera: &cam,
                };
                cpu::trace(&sampler, &scene, &ray, sample_offset(at, None))[3]
            };
            let mid = found(SampleAt::Mid);
            assert!(
                (mid - opacity).abs() < 1e-12,
                "step {step}, iso {value}: opacity {mid}, one hit is {opacity}"
            );
            start_missed += usize::from(found(SampleAt::Start) == 0.0);
        }
    }
    assert!(start_missed > 0, "the test reaches the exit half segment");
}

/// The reference with progress is the reference; it counts every pixel; once cancelled it stops
/// and returns nothing.
#[test]
fn the_reference_reports_progress_and_can_be_cancelled() {
    use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
    let volume = voxview::volume::phantom::from_spec("marschner-lobb:21").expect("phantom");
    let settings = RenderSettings::new(Classification::Lut(TransferFunction::ramp(0.0, 1.0, 0.3)));
    let camera = OrbitCamera::default();
    let scene = Scene {
        geometry: BoxGeometry::of(&volume),
        range: volume.range(),
        settings: &settings,
        camera: &camera,
    };
    let sampler = cpu::Trilinear::new(&volume);
    let (w, h) = (23, 17);
    let plain = cpu::render(&sampler, &scene, w, h);
    let most = AtomicU64::new(0);
    let tracked = cpu::render_with_progress(&sampler, &scene, w, h, &|done| {
        most.fetch_max(done, Ordering::Relaxed);
    });
    assert_eq!(plain.pixels, tracked.pixels);
    assert_eq!(most.load(Ordering::Relaxed), u64::from(w * h));
    let cancel = AtomicBool::new(true);
    let calls = AtomicU64::new(0);
    let none = cpu::render_cancellable(
        &sampler,
        &scene,
        w,
        h,
        &|_| {
            calls.fetch_add(1, Ordering::Relaxed);
        },
        &cancel,
    );
    assert!(none.is_none(), "a cancelled reference returns nothing");
    assert_eq!(calls.load(Ordering::Relaxed), 0, "and traces no row");
    // Cancelled part way (from the progress callback): it stops, nothing is returned.
    let cancel = AtomicBool::new(false);
    let rows = AtomicU64::new(0);
    let part = cpu::render_cancellable(
        &sampler,
        &scene,
        w,
        h,
        &|_| {
            if rows.fetch_add(1, Ordering::Relaxed) >= 2 {
                cancel.store(true, Ordering::Relaxed);
            }
        },
        &cancel,
    );
    assert!(part.is_none());
    assert!(
        rows.load(Ordering::Relaxed) < u64::from(h),
        "stopped before the last row"
    );
}
