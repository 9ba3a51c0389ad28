//! Texture slicing (object- and view-aligned) against ray casting and the CPU reference.

mod common;

use common::{data, preset};
use voxview::camera::OrbitCamera;
use voxview::cpu::{self, Scene, Trilinear};
use voxview::gpu::image::GpuImage;
use voxview::method::{Method, MethodOptions, Plane};
use voxview::render::{BoxGeometry, RenderSettings, SampleAt};
use voxview::transfer::Classification;
use voxview::volume::Volume;
use voxview::volume::io::{self, LoadOptions};
use voxview::volume::phantom;

/// A slicing method and its options (no skipping).
type Slicing = (Method, MethodOptions);

fn view(correct_path: bool) -> Slicing {
    (Method::SliceView, common::plain(correct_path))
}

fn object(correct_path: bool) -> Slicing {
    (Method::SliceObject, common::plain(correct_path))
}

fn single(normal: [f64; 3], offset: f64) -> Slicing {
    (
        Method::SliceSingle,
        MethodOptions {
            plane: Plane { normal, offset },
            ..common::plain(false)
        },
    )
}

/// Render with a slicing method, or ray casting when `method` is `None`.
fn render(
    v: &Volume,
    s: &RenderSettings,
    cam: &OrbitCamera,
    size: (u32, u32),
    method: Option<Slicing>,
) -> GpuImage {
    let (m, options) = method.unwrap_or((Method::Raycast, common::plain(false)));
    common::render_with(&mut common::scene(v), m, options, s, cam, size)
}

fn rgba8(img: &GpuImage) -> Vec<u8> {
    let mut px = img.to_rgba8();
    px.iter_mut().skip(3).step_by(4).for_each(|a| *a = 255);
    px
}

fn metrics(a: &[u8], b: &[u8], (w, h): (u32, u32)) -> voxview::metrics::Metrics {
    voxview::metrics::compare_rgba8(w, h, a, b).expect("metrics")
}

/// RMSE of the opacity channel, unquantized.
fn alpha_rmse(a: &GpuImage, b: &GpuImage) -> f64 {
    let sum: f64 = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .map(|(p, q)| f64::from(p[3] - q[3]).powi(2))
        .sum();
    (sum / a.pixels.len() as f64).sqrt()
}

#[test]
fn view_aligned_agrees_with_ray_casting_and_the_reference() {
    // Measured on lavapipe at 1/8-voxel slices (RMSE in 8-bit steps, FLIP mean), orthographic
    // and perspective: Marschner–Lobb's ρ = 0.5 iso-surface 6.3 / 6.8 LSB, FLIP 0.007 / 0.009
    // (its thin ridges are caught or missed depending on where samples fall, so slices and rays
    // disagree along silhouettes); the CT with the bone preset 0.64 / 0.59 LSB, FLIP 0.005.
    let cases = [
        (
            "marschner-lobb:41",
            "marschner-lobb/iso-0.5.toml",
            7.5,
            0.012,
        ),
        ("ct", "cranium/ct-bone.toml", 1.0, 0.01),
    ];
    for (name, preset_file, max_rmse, max_flip) in cases {
        let v = if name == "ct" {
            io::load(&data("cranium.nhdr"), &LoadOptions::default()).expect("ct")
        } else {
            phantom::from_spec(name).expect("phantom")
        };
        let p = preset(preset_file);
        let mut s = p.settings();
        s.jitter = false;
        s.step = 0.125;
        for ortho in [true, false] {
            let cam = OrbitCamera {
                orthographic: ortho,
                ..p.camera()
            };
            let size = (96, 96);
            let slices = render(&v, &s, &cam, size, Some(view(true)));
            let rays = render(&v, &s, &cam, size, None);
            let scene = Scene {
                geometry: BoxGeometry::of(&v),
                range: v.range(),
                settings: &s,
                camera: &cam,
            };
            let mut reference = cpu::render(&Trilinear::new(&v), &scene, size.0, size.1).to_rgba8();
            reference
                .iter_mut()
                .skip(3)
                .step_by(4)
                .for_each(|a| *a = 255);
            let vs_rays = metrics(&rgba8(&rays), &rgba8(&slices), size);
            let vs_ref = metrics(&reference, &rgba8(&slices), size);
            eprintln!(
                "{name} ortho={ortho}: view-aligned vs ray casting {vs_rays}; vs reference {vs_ref}"
            );
            for (what, m) in [("ray casting", vs_rays), ("reference", vs_ref)] {
                assert!(
                    m.rmse <= max_rmse && m.flip_mean <= max_flip,
                    "{name} ortho={ortho}: vs {what} {m}"
                );
            }
        }
    }
}

fn absorption(step: f64) -> RenderSettings {
    RenderSettings {
        jitter: false,
        early_termination: false,
        step,
        ..RenderSettings::new(Classification::Absorption {
            color: [1.0, 0.9, 0.8],
            density: 0.05,
        })
    }
}

#[test]
fn object_aligned_along_an_axis_matches_ray_casting() {
    // 48 voxels a side and half-voxel steps: slice planes and ray samples coincide.
    let v = phantom::from_spec("marschner-lobb:48").expect("phantom");
    let s = absorption(0.5);
    let cam = OrbitCamera {
        azimuth_deg: -90.0,
        elevation_deg: 0.0,
        orthographic: true,
        distance: 2.0,
        ..OrbitCamera::default()
    };
    let size = (64, 64);
    let slices = render(&v, &s, &cam, size, Some(object(false)));
    let rays = render(&v, &s, &cam, size, None);
    let m = metrics(&rgba8(&rays), &rgba8(&slices), size);
    eprintln!(
        "object-aligned along y vs ray casting: {m}, opacity RMSE {:.2e}",
        alpha_rmse(&rays, &slices)
    );
    // The one difference: the slice on the far face, which the ray's last segment stops short of.
    assert!(
        m.rmse <= 1.0 && m.max_abs <= 2.0 && m.flip_mean <= 0.03,
        "{m}"
    );
}

#[test]
fn object_aligned_error_grows_with_the_view_angle_and_path_correction_lowers_it() {
    let v = phantom::from_spec("marschner-lobb:48").expect("phantom");
    let s = absorption(0.5);
    let size = (64, 64);
    let mut plain = Vec::new();
    let mut corrected = Vec::new();
    for angle in [0.0, 15.0, 30.0, 44.0] {
        let cam = OrbitCamera {
            azimuth_deg: -90.0 + angle,
            elevation_deg: 0.0,
            orthographic: true,
            distance: 2.0,
            ..OrbitCamera::default()
        };
        let rays = render(&v, &s, &cam, size, None);
        let a = render(&v, &s, &cam, size, Some(object(false)));
        let b = render(&v, &s, &cam, size, Some(object(true)));
        plain.push(alpha_rmse(&rays, &a));
        corrected.push(alpha_rmse(&rays, &b));
    }
    eprintln!(
        "object-aligned opacity RMSE vs ray casting at 0°, 15°, 30°, 44°: plain {plain:?}, corrected {corrected:?}"
    );
    assert!(
        plain.windows(2).all(|w| w[1] > w[0]),
        "error grows with the angle: {plain:?}"
    );
    for k in 1..4 {
        assert!(
            corrected[k] < plain[k],
            "correction at angle {k}: {corrected:?} vs {plain:?}"
        );
    }
    for k in 2..4 {
        assert!(
            corrected[k] < 0.25 * plain[k],
            "correction at angle {k}: {corrected:?} vs {plain:?}"
        );
    }
    // Popping: just past 45° the stack switches to another axis (on a volume without the
    // x–y symmetry of Marschner–Lobb, which hides it).
    let v = phantom::from_spec("shepp-logan:48").expect("phantom");
    let s = absorption(3.0); // coarse slices, where the switch shows
    let at = |deg: f64| OrbitCamera {
        azimuth_deg: -90.0 + deg,
        elevation_deg: 0.0,
        orthographic: true,
        distance: 2.0,
        ..OrbitCamera::default()
    };
    let before = render(&v, &s, &at(44.9), size, Some(object(false)));
    let after = render(&v, &s, &at(45.1), size, Some(object(false)));
    let rays_before = render(&v, &s, &at(44.9), size, None);
    let rays_after = render(&v, &s, &at(45.1), size, None);
    let jump = alpha_rmse(&before, &after);
    let smooth = alpha_rmse(&rays_before, &rays_after);
    eprintln!("at the 45° switch: object-aligned jump {jump:.2e}, ray casting {smooth:.2e}");
    assert!(
        jump > 5.0 * smooth,
        "the stack switch pops: {jump} vs {smooth}"
    );
}

#[test]
fn view_aligned_converges_with_order_one_on_slices() {
    let v = phantom::from_spec("marschner-lobb:48").expect("phantom");
    let cam = OrbitCamera {
        azimuth_deg: 23.0,
        elevation_deg: 17.0,
        ..OrbitCamera::default()
    };
    let imgs: Vec<GpuImage> = [1.0, 0.5, 0.25, 0.125]
        .iter()
        .map(|&d| {
            let s = RenderSettings {
                sample_at: SampleAt::Start,
                ..absorption(d)
            };
            render(&v, &s, &cam, (64, 64), Some(view(true)))
        })
        .collect();
    let e: Vec<f64> = imgs.windows(2).map(|w| alpha_rmse(&w[0], &w[1])).collect();
    let p: Vec<f64> = e.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!("view-aligned: differences {e:?}, observed orders {p:?}");
    for o in p {
        assert!((0.8..=1.3).contains(&o), "observed order {o} from {e:?}");
    }
}

#[test]
fn slab_centres_are_more_accurate_than_slices_sampled_at_their_planes() {
    // Against ray casting at 1/32 voxel with midpoint samples, on a smooth field, over the
    // pixels whose ray crosses at least 12 voxels of the box (at the silhouette a ray may cross
    // no slice at all). The slicing methods accumulate in Rgba16Float where the adapter cannot
    // blend f32, which floors their error at about 1e-4 in alpha, so the steps are 1 and 0.5
    // voxels. Measured (RMSE of alpha, start → mid): view-aligned 2.2e-3 → 1.7e-5 and
    // 8.3e-4 → 3.4e-5; object-aligned 2.3e-3 → 6.0e-4 and 1.3e-3 → 3.4e-4 (its slices at
    // one-voxel steps lie midway between voxel planes on every ray, a systematic phase).
    let v = common::smooth_volume(64);
    let cam = OrbitCamera {
        azimuth_deg: 23.0,
        elevation_deg: 17.0,
        ..OrbitCamera::default()
    };
    let size = (48, 48);
    let geo = BoxGeometry::of(&v);
    let frame = cam.frame(geo.radius(), size.0, size.1);
    let inside: Vec<bool> = (0..size.0 * size.1)
        .map(|i| {
            let r = frame.ray(
                f64::from(i % size.0) + 0.5,
                f64::from(i / size.0) + 0.5,
                size.0,
                size.1,
            );
            voxview::render::ray_box(r.origin, r.dir, geo.half)
                .is_some_and(|(a, b)| b - a > 12.0 * geo.voxel())
        })
        .collect();
    let settings = |at: SampleAt, step: f64| RenderSettings {
        sample_at: at,
        classification: Classification::Absorption {
            color: [1.0; 3],
            density: 0.3,
        },
        ..absorption(step)
    };
    let error = |a: &GpuImage, b: &GpuImage| {
        let (mut sum, mut n) = (0.0, 0);
        for ((p, q), _) in a
            .pixels
            .iter()
            .zip(&b.pixels)
            .zip(&inside)
            .filter(|(_, m)| **m)
        {
            sum += f64::from(p[3] - q[3]).powi(2);
            n += 1;
        }
        (sum / f64::from(n)).sqrt()
    };
    let truth = render(&v, &settings(SampleAt::Mid, 1.0 / 32.0), &cam, size, None);
    for method in [view(true), object(true)] {
        for step in [1.0, 0.5] {
            let start = error(
                &render(
                    &v,
                    &settings(SampleAt::Start, step),
                    &cam,
                    size,
                    Some(method),
                ),
                &truth,
            );
            let mid = error(
                &render(&v, &settings(SampleAt::Mid, step), &cam, size, Some(method)),
                &truth,
            );
            eprintln!(
                "{:?} step {step}: start {start:.2e}, mid {mid:.2e}",
                method.0
            );
            assert!(
                mid * 3.0 <= start && mid <= 1e-3,
                "{:?} step {step}: start {start:e}, mid {mid:e}",
                method.0
            );
        }
    }
}

#[test]
fn single_slice_shows_the_values_of_its_plane() {
    let v = phantom::from_spec("shepp-logan:64").expect("phantom");
    let s = absorption(0.5);
    let cam = OrbitCamera {
        azimuth_deg: 0.0,
        elevation_deg: 90.0,
        orthographic: true,
        distance: 2.0,
        ..OrbitCamera::default()
    };
    let img = render(&v, &s, &cam, (64, 64), Some(single([0.0, 0.0, 1.0], 0.0)));
    assert!(img.pixels.iter().all(|p| p.iter().all(|c| c.is_finite())));
    // The skull (1.0) shows white, the brain (0.2) dark grey, outside the head black.
    let grey: Vec<f32> = img.pixels.iter().map(|p| p[0]).collect();
    let max = grey.iter().copied().fold(0.0f32, f32::max);
    assert!(max > 0.95, "skull visible: {max}");
    let centre = grey[32 * 64 + 32];
    assert!((centre - 0.2).abs() < 0.05, "brain at the centre: {centre}");
}

#[test]
fn slicing_blend_modes_agree_with_ray_casting() {
    use voxview::render::BlendMode;
    use voxview::transfer::TransferFunction;
    let v = phantom::from_spec("marschner-lobb:40:u8").expect("phantom");
    let cam = OrbitCamera::default();
    let size = (48, 48);
    for blend in [BlendMode::Maximum, BlendMode::Minimum, BlendMode::Average] {
        let s = RenderSettings {
            blend,
            jitter: false,
            step: 0.25,
            ..RenderSettings::new(Classification::Lut(TransferFunction::ramp(0.0, 1.0, 1.0)))
        };
        let rays = render(&v, &s, &cam, size, None);
        for method in [view(false), object(false)] {
            let slices = render(&v, &s, &cam, size, Some(method));
            let m = metrics(&rgba8(&rays), &rgba8(&slices), size);
            eprintln!("{blend:?} {method:?} vs ray casting: {m}");
            // Measured: RMSE 0.46 … 1.38 LSB, FLIP 0.005 … 0.018 (samples on planes, not at the
            // ray's segment positions).
            assert!(
                m.rmse <= 2.0 && m.flip_mean <= 0.02,
                "{blend:?} {method:?}: {m}"
            );
        }
    }
}
