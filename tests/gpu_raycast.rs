//! The GPU ray caster (on lavapipe in CI) against closed forms and the f64 CPU reference.

use std::sync::OnceLock;

use glam::DVec3;
use voxview::camera::OrbitCamera;
use voxview::cpu::{self, Analytic, Scene, Trilinear};
use voxview::gpu::GpuContext;
use voxview::gpu::raycast::{GpuImage, Raycaster};
use voxview::gpu::texture::VolumeTexture;
use voxview::render::{BlendMode, BoxGeometry, RenderSettings, Shading};
use voxview::transfer::{Classification, ControlPoint, IsoLayer, TransferFunction};
use voxview::volume::phantom::{self, Field};
use voxview::volume::{Placement, ValueMap, Volume, VoxelData};

fn gpu() -> &'static (GpuContext, Raycaster) {
    static GPU: OnceLock<(GpuContext, Raycaster)> = OnceLock::new();
    GPU.get_or_init(|| {
        let ctx = GpuContext::headless().expect("a GPU adapter (lavapipe: mesa-vulkan-drivers)");
        let rc = Raycaster::new(&ctx);
        (ctx, rc)
    })
}

fn render_gpu(
    volume: &Volume,
    settings: &RenderSettings,
    cam: &OrbitCamera,
    size: (u32, u32),
) -> GpuImage {
    let (ctx, rc) = gpu();
    let tex = VolumeTexture::upload(ctx, volume).expect("upload");
    let lut = Raycaster::lut_buffer(ctx, settings, volume.range());
    rc.render(
        ctx,
        &tex,
        &lut,
        &BoxGeometry::of(volume),
        volume.range(),
        cam,
        settings,
        size,
    )
}

/// RMSE and max abs error in 8-bit steps over the RGB channels.
fn lsb(a: &[[f64; 4]], b: &[[f32; 4]]) -> (f64, f64) {
    let mut sum = 0.0;
    let mut max = 0.0f64;
    for (p, q) in a.iter().zip(b) {
        for k in 0..3 {
            let d = (p[k] - f64::from(q[k])) * 255.0;
            sum += d * d;
            max = max.max(d.abs());
        }
    }
    ((sum / (3 * a.len()) as f64).sqrt(), max)
}

fn no_bad_pixels(img: &GpuImage) -> bool {
    img.pixels.iter().all(|p| p.iter().all(|c| c.is_finite()))
}

fn det(c: Classification, step: f64) -> RenderSettings {
    RenderSettings {
        jitter: false,
        early_termination: false,
        step,
        background: [0.1, 0.2, 0.3],
        ..RenderSettings::new(c)
    }
}

#[test]
fn constant_box_matches_the_closed_form_within_one_lsb() {
    let dims = [24, 20, 16];
    let v = Volume::new(
        "constant",
        dims,
        VoxelData::U8(vec![200; 24 * 20 * 16]),
        ValueMap::IDENTITY,
        Placement::with_spacing(DVec3::new(1.0, 1.2, 1.5)),
    );
    let (c, alpha) = ([0.9, 0.6, 0.3], 0.05);
    let tf = TransferFunction::new(vec![ControlPoint {
        value: 0.0,
        color: c,
        alpha,
    }])
    .expect("tf");
    let s = det(Classification::Lut(tf.clone()), 0.25);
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
                let tr = (-sigma * len).exp();
                let bg = s.background;
                [
                    c[0] * (1.0 - tr) + bg[0] * tr,
                    c[1] * (1.0 - tr) + bg[1] * tr,
                    c[2] * (1.0 - tr) + bg[2] * tr,
                    1.0 - tr,
                ]
            })
            .collect();
        let (rmse, max) = lsb(&exact, &img.pixels);
        assert!(rmse <= 1.0, "RMSE {rmse} LSB (max {max})");
    }
}

#[test]
fn gaussian_blob_agrees_with_the_cpu_reference() {
    let v = phantom::from_spec("gaussian:48").expect("phantom");
    let s = det(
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
    let (rmse, max) = lsb(&reference.pixels, &img.pixels);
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
    let (rmse, _) = lsb(&exact.pixels, &img.pixels);
    assert!(rmse <= 1.0, "against the analytic field: RMSE {rmse} LSB");
}

#[test]
fn shaded_iso_surfaces_agree_with_the_cpu_reference() {
    let v = phantom::from_spec("marschner-lobb:41").expect("phantom");
    let mut s = det(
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
    let (rmse, max) = lsb(&reference.pixels, &img.pixels);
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
    let (rmse_exact, max_exact) = lsb(&exact.pixels, &img.pixels);
    eprintln!("ML iso vs analytic reference: RMSE {rmse_exact:.3} LSB, max {max_exact:.2} LSB");
    assert!(rmse <= 0.5, "vs trilinear reference: RMSE {rmse}");
    // Against the exact field and gradient the error is that of reconstructing Marschner–Lobb
    // from 41³ samples (trilinear values, central-difference normals): measured 24.4 LSB RMSE.
    // A half-texel offset or a wrong gradient raises it far above this bound.
    assert!(rmse_exact <= 27.0, "vs analytic reference: RMSE {rmse_exact}");
    assert!(ml.value(DVec3::ZERO) > 0.0);
}

#[test]
fn blend_modes_agree_with_the_cpu_reference() {
    let v = phantom::from_spec("shepp-logan:40:u8").expect("phantom");
    for blend in [BlendMode::Maximum, BlendMode::Minimum, BlendMode::Average] {
        let mut s = det(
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
        let (rmse, max) = lsb(&reference.pixels, &img.pixels);
        assert!(rmse <= 1.0, "{blend:?}: RMSE {rmse} LSB, max {max}");
    }
}
