//! A seeded random sweep, tried as a new user would: small images of phantoms and a real MRI from
//! random cameras (inside the volume too), steps from 1/20 to 7 voxels, every blend, shading and
//! iso layers on and off, both sample positions, post-classified and pre-integrated segments
//! (every fourth case), adaptive and refined segments (every eighth case each), each GPU
//! rendering against the f64 CPU reference at the same settings:
//! 1000 ray-casting cases, each within 2 LSB RMSE, and 300 slicing cases, checked for finite
//! pixels and reported against a bound; and 160 cases of gradient opacity and 2D transfer
//! functions, fixed and refined.

mod common;

use common::Rng;
use voxview::camera::OrbitCamera;
use voxview::cpu::{self, Scene, Trilinear};
use voxview::gpu::image::GpuImage;
use voxview::method::Method;
use voxview::render::{BlendMode, BoxGeometry, Integration, RenderSettings, SampleAt, Sampling};
use voxview::transfer::{Classification, IsoLayer, TransferFunction};
use voxview::volume::{Volume, phantom};

/// RMSE in 8-bit steps over RGB (each clamped to [0, 1] as displayed), and the largest
/// difference.
fn lsb(a: &cpu::Image, b: impl Iterator<Item = [f64; 4]>) -> (f64, f64) {
    let mut sum = 0.0;
    let mut max = 0.0f64;
    for (p, q) in a.pixels.iter().zip(b) {
        for k in 0..3 {
            let d = (p[k].clamp(0.0, 1.0) - q[k].clamp(0.0, 1.0)) * 255.0;
            sum += d * d;
            max = max.max(d.abs());
        }
    }
    ((sum / (3 * a.pixels.len()) as f64).sqrt(), max)
}

fn gpu_pixels(img: &GpuImage) -> impl Iterator<Item = [f64; 4]> + '_ {
    img.pixels.iter().map(|p| p.map(f64::from))
}

/// The RMSE (8-bit steps) the ray caster must meet against the reference: it follows the
/// reference's rules exactly, so what is left is f32 against f64 and the texture unit's 8-bit
/// filter weights.
const RAYCAST_RMSE: f64 = 2.0;

/// Ray-casting cases, each asserted; then slicing cases, reported.
const RAYCAST_CASES: usize = 1000;
const SLICING_CASES: usize = 300;

#[test]
fn random_cases_agree_with_the_reference() {
    let volumes: Vec<Volume> = vec![
        phantom::from_spec("marschner-lobb:20:u8").expect("phantom"),
        phantom::from_spec("shepp-logan:18").expect("phantom"),
        phantom::from_spec("sphere:12:u16").expect("phantom"),
        phantom::from_spec("gaussian:10").expect("phantom"),
        phantom::from_spec("box:1").expect("phantom"),
        common::load_data("brainsmall.den"),
    ];
    let mut scenes: Vec<_> = volumes.iter().map(common::scene).collect();
    let size = (40, 32);
    let mut rng = Rng(0x5eed_2026);
    let mut worst: Vec<(f64, String)> = Vec::new();
    let mut failures = Vec::new();
    let mut slicing_over = Vec::new();
    for case in 0..RAYCAST_CASES + SLICING_CASES {
        let k = (rng.f() * volumes.len() as f64) as usize % volumes.len();
        let v = &volumes[k];
        let range = v.range();
        let span = (range[1] - range[0]).max(1e-9);
        let at = |u: f64| range[0] + u * span;
        let cam = OrbitCamera {
            azimuth_deg: 360.0 * rng.f() - 180.0,
            elevation_deg: 180.0 * rng.f() - 90.0,
            // 0.001 … 4 bounding radii, the camera inside the box for a third of the cases.
            distance: 10f64.powf(-3.0 + 3.6 * rng.f()),
            orthographic: rng.f() < 0.3,
            ..OrbitCamera::default()
        };
        let step = 10f64.powf(-1.3 + 2.145 * rng.f()); // 0.05 … 7 voxels
        let blend = [
            BlendMode::Composite,
            BlendMode::Composite,
            BlendMode::Maximum,
            BlendMode::Minimum,
            BlendMode::Average,
        ][(rng.f() * 5.0) as usize % 5];
        let classification = match (rng.f() * 3.0) as usize {
            0 => Classification::Lut(TransferFunction::from_histogram(v.histogram())),
            1 => Classification::Lut(TransferFunction::ramp(at(0.2), at(0.9), 0.6 * rng.f())),
            _ => Classification::Lut(TransferFunction::default()),
        };
        let layers = (0..(rng.f() * 3.0) as usize)
            .map(|_| IsoLayer {
                value: at(0.05 + 0.9 * rng.f()),
                color: [rng.f(), rng.f(), rng.f()],
                opacity: rng.f(),
            })
            .collect();
        let mut s = RenderSettings {
            blend,
            step,
            layers,
            jitter: false,
            sample_at: if rng.f() < 0.5 {
                SampleAt::Mid
            } else {
                SampleAt::Start
            },
            early_termination: rng.f() < 0.7,
            ..RenderSettings::new(classification)
        };
        s.shading.enabled = rng.f() < 0.5;
        // Every fourth case pre-integrated (drawn from the case number, so the other cases are
        // the ones drawn before pre-integration existed).
        if case % 4 == 3 {
            s.integration = Integration::Pre;
        }
        // Every fourth other case with adaptive segments (where they apply: ray casting,
        // post-classified compositing), half of those with refined ones instead.
        if case % 8 == 1 {
            s.sampling = Sampling::Adaptive;
        } else if case % 8 == 5 {
            s.sampling = Sampling::Refined;
        }
        let method = if case < RAYCAST_CASES {
            Method::Raycast
        } else {
            [Method::SliceView, Method::SliceObject][case % 2]
        };
        // Slicing draws the slices in front of the eye; from inside the volume the object-aligned
        // stack meets rays nearly parallel to it, a limit of the method: the slicing methods are
        // swept from outside the bounding sphere.
        let cam = if method == Method::Raycast {
            cam
        } else {
            OrbitCamera {
                distance: cam.distance.max(1.05),
                ..cam
            }
        };
        let label = format!(
            "case {case}: {} {method:?} step {step:.4} {blend:?} shade {} layers {} {:?} {:?} {:?} \
             az {:.1} el {:.1} dist {:.4} ortho {}",
            v.name,
            s.shading.enabled,
            s.layers.len(),
            s.sample_at,
            s.integration,
            s.sampling,
            cam.azimuth_deg,
            cam.elevation_deg,
            cam.distance,
            cam.orthographic
        );
        let reference = |s: &RenderSettings| {
            let scene = Scene {
                geometry: BoxGeometry::of(v),
                range,
                settings: s,
                camera: &cam,
            };
            cpu::render(&Trilinear::new(v), &scene, size.0, size.1)
        };
        let truth = reference(&s);
        let gpu = common::render_with(&mut scenes[k], method, common::plain(true), &s, &cam, size);
        assert!(
            gpu.pixels.iter().all(|p| p.iter().all(|c| c.is_finite())),
            "non-finite pixel: {label}"
        );
        let (rmse, max) = lsb(&truth, gpu_pixels(&gpu));
        // The slicing methods sample where their planes cut the ray, not at the reference's
        // segment positions; their bound adds twice the reference's own change from the step to a
        // fifth of it (its discretisation error there).
        let bound = if method == Method::Raycast {
            RAYCAST_RMSE
        } else {
            let finer = reference(&RenderSettings {
                step: step / 5.0,
                ..s.clone()
            });
            RAYCAST_RMSE + 2.0 * lsb(&truth, finer.pixels.iter().copied()).0
        };
        let line = format!("{label}: RMSE {rmse:.3} LSB (bound {bound:.3}), max {max:.1}");
        if method == Method::Raycast {
            worst.push((rmse, line.clone()));
            if rmse > bound {
                failures.push(line);
            }
        } else if rmse > bound {
            slicing_over.push(line);
        }
    }
    eprintln!(
        "slicing: {} of {SLICING_CASES} cases over their bound:\n{}",
        slicing_over.len(),
        slicing_over.join("\n")
    );
    worst.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (_, w) in worst.iter().take(5) {
        eprintln!("ray casting, largest: {w}");
    }
    assert!(
        failures.is_empty(),
        "{} of {RAYCAST_CASES} ray-casting cases off the reference:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// The MRI seen from inside: rays of up to 16384 samples at tiny steps.
struct LongRays {
    volume: Volume,
    scene: voxview::gpu::scene::VolumeScene,
}

impl LongRays {
    fn new() -> Self {
        let volume = common::load_data("brainsmall.den");
        let scene = common::scene(&volume);
        Self { volume, scene }
    }

    /// RMSE and the largest difference (8-bit steps) of the ray caster against the reference.
    fn error(&mut self, s: &RenderSettings) -> (f64, f64) {
        let cam = OrbitCamera {
            distance: 0.001,
            elevation_deg: -90.0,
            azimuth_deg: 143.0,
            ..OrbitCamera::default()
        };
        let size = (40, 32);
        let truth = common::reference(&self.volume, s, &cam, size);
        let gpu = common::render_with(
            &mut self.scene,
            Method::Raycast,
            common::plain(false),
            s,
            &cam,
            size,
        );
        lsb(&truth, gpu_pixels(&gpu))
    }
}

#[test]
fn long_rays_with_iso_layers_agree_with_the_reference() {
    // llvmpipe ends all of a shader's loops together after 65535 iterations, so per-sample loops
    // in the iso path cut such rays short (56–70 LSB off when every layer's refinement was a
    // loop). With two or more layers the iso path has two loops, over the layers that cross (a
    // sample spends three iterations): layers of low opacity keep every ray to its last sample.
    let mut rays = LongRays::new();
    for (layers, opacity) in [(1usize, 0.43), (4, 0.43), (2, 0.02), (4, 0.02)] {
        for step in [0.003, 0.001] {
            let s = RenderSettings {
                step,
                jitter: false,
                layers: (0..layers)
                    .map(|k| IsoLayer {
                        value: 30.07 + 25.0 * k as f64,
                        color: [0.9, 0.8, 0.7],
                        opacity,
                    })
                    .collect(),
                ..RenderSettings::new(Classification::Lut(TransferFunction::default()))
            };
            let (rmse, max) = rays.error(&s);
            eprintln!(
                "{layers} layers of opacity {opacity}, step {step}: RMSE {rmse:.3} LSB, max {max:.1}"
            );
            assert!(
                rmse <= RAYCAST_RMSE,
                "{layers} layers of opacity {opacity}, step {step}: {rmse} LSB"
            );
        }
    }
}

#[test]
fn long_rays_with_gradient_opacity_agree_with_the_reference() {
    // A TF of little opacity (no ray ends early) and gradient opacity of eight points: the
    // curve was read in a loop a sample, which shared llvmpipe's 65535 iterations with the
    // compositing loop and cut such rays short (2.85 LSB at step 0.003).
    use voxview::transfer::{GradientOpacity, GradientPoint};
    let mut rays = LongRays::new();
    let points: Vec<GradientPoint> = (0..8)
        .map(|k| GradientPoint {
            gradient: 4.0 * k as f64,
            factor: 1.0 - 0.1 * k as f64,
        })
        .collect();
    for step in [0.003, 0.001] {
        let s = RenderSettings {
            step,
            jitter: false,
            gradient_opacity: GradientOpacity::new(points.clone()).expect("curve"),
            ..RenderSettings::new(Classification::Lut(TransferFunction::ramp(
                20.0, 120.0, 0.01,
            )))
        };
        let (rmse, max) = rays.error(&s);
        eprintln!("gradient opacity of 8 points, step {step}: RMSE {rmse:.3} LSB, max {max:.1}");
        assert!(rmse <= RAYCAST_RMSE, "step {step}: {rmse} LSB");
    }
}

#[test]
fn long_rays_refined_with_gradient_opacity_agree_with_the_reference() {
    // Refined segments on rays of up to 16384 samples: a TF opaque over any step, faded by
    // gradient opacity to little composited opacity (which decides whether a segment is
    // refined; seven iterations where one is).
    use voxview::transfer::{GradientOpacity, GradientPoint};
    let mut rays = LongRays::new();
    let faded = GradientOpacity::new(vec![
        GradientPoint {
            gradient: 0.0,
            factor: 1e-4,
        },
        GradientPoint {
            gradient: 1000.0,
            factor: 1e-4,
        },
    ])
    .expect("curve");
    for step in [0.003, 0.001] {
        let s = RenderSettings {
            step,
            jitter: false,
            sample_at: SampleAt::Mid,
            sampling: Sampling::Refined,
            gradient_opacity: faded.clone(),
            ..RenderSettings::new(Classification::Lut(TransferFunction::ramp(5.0, 40.0, 1.0)))
        };
        assert!(s.refined());
        let (rmse, max) = rays.error(&s);
        eprintln!(
            "refined, faded by gradient opacity, step {step}: RMSE {rmse:.3} LSB, max {max:.1}"
        );
        assert!(rmse <= RAYCAST_RMSE, "step {step}: {rmse} LSB");
    }
}

/// Gradient-dependent classification cases: ray-casting cases, each asserted.
const GRADIENT_CASES: usize = 160;

/// The sweep above for what depends on the gradient: gradient opacity (a random curve of two
/// or three points; half the cases), a 2D transfer function (one or two random widgets over
/// value and gradient; a quarter), or both (a quarter), with fixed or refined segments (half
/// each), either gradient source, shading on and off. Gradient opacity alone: each ray-cast
/// image within the sweep's 2 LSB of the reference. With a 2D transfer function: finite,
/// reported against the same bound, not asserted: the GPU classifies from a table of the
/// widgets, filtered linearly across their hard edges, where the reference evaluates them
/// exactly (docs/PERFORMANCE.md "The GPU against the CPU reference, per shipped preset"):
/// 3 of these 83 cases over 2 LSB, up to 5.6.
#[test]
fn random_gradient_cases_agree_with_the_reference() {
    use voxview::render::Gradients;
    use voxview::transfer::tf2d::{Widget, WidgetShape};
    use voxview::transfer::{GradientOpacity, GradientPoint, Tf2d};
    let volumes: Vec<Volume> = vec![
        phantom::from_spec("marschner-lobb:20:u8").expect("phantom"),
        phantom::from_spec("shepp-logan:18").expect("phantom"),
        phantom::from_spec("sphere:12:u16").expect("phantom"),
        common::load_data("brainsmall.den"),
    ];
    let mut scenes: Vec<_> = volumes.iter().map(common::scene).collect();
    let size = (40, 32);
    let mut rng = Rng(0x6ead_2026);
    let mut failures = Vec::new();
    let mut worst: Vec<(f64, String)> = Vec::new();
    let mut refined_cases = 0;
    let mut tf2d_cases = 0;
    let mut tf2d_over = Vec::new();
    // Gradient-opacity cases whose image shows something (a faded volume can show nothing).
    let mut visible = 0;
    for case in 0..GRADIENT_CASES {
        let k = (rng.f() * volumes.len() as f64) as usize % volumes.len();
        let v = &volumes[k];
        let range = v.range();
        let span = (range[1] - range[0]).max(1e-9);
        let at = |u: f64| range[0] + u * span;
        // A gradient scale: the range across a tenth of the volume's smallest extent.
        let geometry = BoxGeometry::of(v);
        let g_unit = span / (0.2 * geometry.half.min_element());
        let cam = OrbitCamera {
            azimuth_deg: 360.0 * rng.f() - 180.0,
            elevation_deg: 180.0 * rng.f() - 90.0,
            distance: 10f64.powf(-1.0 + 1.6 * rng.f()),
            orthographic: rng.f() < 0.3,
            ..OrbitCamera::default()
        };
        let step = 10f64.powf(-1.0 + 1.6 * rng.f()); // 0.1 … 4 voxels
        let mut s = RenderSettings {
            step,
            jitter: false,
            sample_at: SampleAt::Mid,
            early_termination: rng.f() < 0.7,
            ..RenderSettings::new(Classification::Lut(TransferFunction::ramp(
                at(0.2),
                at(0.9),
                0.05 + 0.55 * rng.f(),
            )))
        };
        s.shading.enabled = rng.f() < 0.5;
        s.shading.gradients = if rng.f() < 0.5 {
            Gradients::Precomputed
        } else {
            Gradients::OnTheFly
        };
        // 0, 1: gradient opacity alone; 2: a 2D TF alone; 3: both.
        let kind = (rng.f() * 4.0) as usize % 4;
        if kind >= 2 {
            let widgets = (0..1 + (rng.f() * 2.0) as usize)
                .map(|_| {
                    let mut corners = [rng.f(), rng.f(), rng.f(), rng.f()].map(at);
                    corners.sort_by(f64::total_cmp);
                    let g0 = rng.f() * g_unit;
                    Widget {
                        shape: if rng.f() < 0.5 {
                            WidgetShape::Trapezoid
                        } else {
                            WidgetShape::Triangle
                        },
                        value: corners,
                        gradient: [g0, g0 + (0.1 + rng.f()) * g_unit],
                        color: [rng.f(), rng.f(), rng.f()],
                        alpha: 0.8 * rng.f(),
                    }
                })
                .collect();
            s.tf2d = Tf2d {
                gradient_max: 2.0 * g_unit,
                widgets,
            };
        }
        if kind != 2 {
            let points = (0..2 + (rng.f() * 2.0) as usize)
                .map(|_| GradientPoint {
                    gradient: rng.f() * 2.0 * g_unit,
                    factor: rng.f(),
                })
                .collect();
            s.gradient_opacity = GradientOpacity::new(points).expect("curve");
        }
        if rng.f() < 0.5 {
            s.sampling = Sampling::Refined;
            refined_cases += usize::from(s.refined());
        }
        let label = format!(
            "case {case}: {} step {step:.4} shade {} {:?} 2D TF {} gradient opacity {} {:?} \
             az {:.1} el {:.1} dist {:.4} ortho {}",
            v.name,
            s.shading.enabled,
            s.shading.gradients,
            s.tf2d_on(),
            s.gradient_opacity_on(),
            s.sampling,
            cam.azimuth_deg,
            cam.elevation_deg,
            cam.distance,
            cam.orthographic
        );
        let truth = common::reference(v, &s, &cam, size);
        let gpu = common::render_with(
            &mut scenes[k],
            Method::Raycast,
            common::plain(true),
            &s,
            &cam,
            size,
        );
        assert!(
            gpu.pixels.iter().all(|p| p.iter().all(|c| c.is_finite())),
            "non-finite pixel: {label}"
        );
        let (rmse, max) = lsb(&truth, gpu_pixels(&gpu));
        let line = format!("{label}: RMSE {rmse:.3} LSB, max {max:.1}");
        if s.tf2d_on() {
            tf2d_cases += 1;
            if rmse > RAYCAST_RMSE {
                tf2d_over.push(line);
            }
        } else {
            if rmse > RAYCAST_RMSE {
                failures.push(line.clone());
            }
            visible += usize::from(truth.pixels.iter().any(|p| p[3] > 0.01));
            worst.push((rmse, line));
        }
    }
    eprintln!(
        "with a 2D TF: {} of {tf2d_cases} cases over {RAYCAST_RMSE} LSB:\n{}",
        tf2d_over.len(),
        tf2d_over.join("\n")
    );
    worst.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (_, w) in worst.iter().take(5) {
        eprintln!("gradient opacity alone, largest: {w}");
    }
    eprintln!("{refined_cases} of {GRADIENT_CASES} cases refined");
    assert!(
        refined_cases >= GRADIENT_CASES / 4,
        "{refined_cases} refined"
    );
    eprintln!(
        "{visible} of {} gradient-opacity images show something",
        worst.len()
    );
    assert!(
        worst.len() >= GRADIENT_CASES / 3 && visible * 4 >= worst.len() * 3,
        "{} gradient-opacity cases, {visible} showing something",
        worst.len()
    );
    assert!(
        failures.is_empty(),
        "{} gradient-opacity cases off the reference:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
