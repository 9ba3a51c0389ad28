//! Helpers shared by the test files: the headless GPU, rendering through the facade, the real
//! scans and shipped presets, a deterministic generator. Each test file uses some of them.
#![allow(dead_code)]

pub mod http;

use std::path::PathBuf;
use std::sync::OnceLock;

use glam::DVec3;

use voxview::camera::OrbitCamera;
use voxview::cpu::{self, Scene, Trilinear};
use voxview::gpu::GpuContext;
use voxview::gpu::image::GpuImage;
use voxview::gpu::scene::{RenderRequest, VolumeScene};
use voxview::method::{Method, MethodOptions};
use voxview::render::{BoxGeometry, RenderSettings, ray_box, segments};
use voxview::transfer::preset::Preset;
use voxview::transfer::{Classification, ControlPoint, TransferFunction};
use voxview::volume::io::{self, LoadOptions};
use voxview::volume::phantom::Field;
use voxview::volume::{Placement, ValueMap, Volume, VoxelData};

/// The headless device, made once per test binary.
pub fn ctx() -> &'static GpuContext {
    static CTX: OnceLock<GpuContext> = OnceLock::new();
    CTX.get_or_init(|| {
        GpuContext::headless().expect("a GPU adapter (lavapipe: mesa-vulkan-drivers)")
    })
}

/// A scene of `volume` on the shared device.
pub fn scene(volume: &Volume) -> VolumeScene {
    VolumeScene::new(ctx(), volume).expect("upload")
}

/// Render with a method and options, read back.
pub fn render_with(
    scene: &mut VolumeScene,
    method: Method,
    options: MethodOptions,
    settings: &RenderSettings,
    cam: &OrbitCamera,
    size: (u32, u32),
) -> GpuImage {
    let request = RenderRequest {
        options,
        ..RenderRequest::new(method, settings.clone(), *cam, size)
    };
    scene.render_image(&request).expect("render")
}

/// Options without empty-space skipping, optionally with path correction.
pub fn plain(correct_path: bool) -> MethodOptions {
    MethodOptions {
        skip: false,
        correct_path,
        ..MethodOptions::default()
    }
}

/// Render a volume (uploaded for this call) with a method, no skipping, no path correction.
pub fn render(
    volume: &Volume,
    method: Method,
    settings: &RenderSettings,
    cam: &OrbitCamera,
    size: (u32, u32),
) -> GpuImage {
    render_with(
        &mut scene(volume),
        method,
        plain(false),
        settings,
        cam,
        size,
    )
}

/// The f64 CPU reference image of a volume (sampled trilinearly over its own range).
pub fn reference(
    volume: &Volume,
    settings: &RenderSettings,
    cam: &OrbitCamera,
    (w, h): (u32, u32),
) -> cpu::Image {
    let scene = Scene {
        geometry: BoxGeometry::of(volume),
        range: volume.range(),
        settings,
        camera: cam,
    };
    cpu::render(&Trilinear::new(volume), &scene, w, h)
}

/// A shipped preset on its scan: the volume, the preset's settings with jitter off, its camera
/// and its name.
pub type Case = (Volume, RenderSettings, OrbitCamera, &'static str);

/// The cases of these shipped presets (`presets/REL`), each scan loaded once.
pub fn preset_cases(names: &[&'static str]) -> Vec<Case> {
    let mut scans: Vec<(String, Volume)> = Vec::new();
    names
        .iter()
        .map(|&name| {
            let p = preset(name);
            let data = p
                .dataset
                .as_ref()
                .expect("a shipped preset names its scan")
                .name
                .clone();
            let v = match scans.iter().find(|(n, _)| *n == data) {
                Some((_, v)) => v.clone(),
                None => {
                    let v = load_data(&data);
                    scans.push((data, v.clone()));
                    v
                }
            };
            let mut s = p.settings();
            s.jitter = false;
            (v, s, p.camera(), name)
        })
        .collect()
}

/// The scenes the classification features are checked on: the CT bone preset, and the Colin27
/// MRI head preset with its iso-surfaces (which keep their own opacity) replaced by the
/// histogram TF, shaded, with the preset's camera.
pub fn tf_cases() -> Vec<Case> {
    let mut out = preset_cases(&["cranium/ct-bone.toml", "ch2/mri-head.toml"]);
    for (v, s, _, _) in &mut out {
        if s.classification.transparent() {
            s.layers.clear();
            s.classification = Classification::Lut(TransferFunction::from_histogram(v.histogram()));
            s.shading.enabled = true;
        }
    }
    out
}

/// The slicing methods' bound against the reference `truth` of these settings, the sweep's
/// (tests/sweep.rs): 2 LSB plus twice the reference's own change when its step is halved.
pub fn slicing_bound(
    volume: &Volume,
    settings: &RenderSettings,
    cam: &OrbitCamera,
    size: (u32, u32),
    truth: &cpu::Image,
) -> f64 {
    let finer = reference(
        volume,
        &RenderSettings {
            step: settings.step / 2.0,
            ..settings.clone()
        },
        cam,
        size,
    );
    let as_f32: Vec<[f32; 4]> = finer.pixels.iter().map(|p| p.map(|x| x as f32)).collect();
    2.0 + 2.0 * lsb(&truth.pixels, &as_f32).0
}

/// How [`assert_like_reference`] checks a feature.
pub struct Check {
    /// Slicing with path-corrected opacity (the classic slice-distance opacity can be off by
    /// itself on a TF, e.g. 5 LSB object-aligned on the MRI with its histogram TF).
    pub correct_path: bool,
    /// Check the slicing methods too.
    pub slicing: bool,
    /// The feature must change at least this many reference pixels by more than 4 LSB.
    pub min_changed: usize,
}

/// Settings `with` (`without` plus one feature) against the f64 reference: the feature changes
/// the reference image (over `min_changed` pixels by more than 4 LSB, over 100 lit), ray
/// casting is within 1 LSB RMSE, the slicing methods within the sweep's bound ([`slicing_bound`];
/// their error without the feature is printed beside). `tag` names the case.
pub fn assert_like_reference(
    volume: &Volume,
    without: &RenderSettings,
    with: &RenderSettings,
    cam: &OrbitCamera,
    size: (u32, u32),
    tag: &str,
    check: &Check,
) {
    let truth = reference(volume, with, cam, size);
    let plain_truth = reference(volume, without, cam, size);
    let lit = truth.pixels.iter().filter(|p| p[3] > 0.05).count();
    let changed = truth
        .pixels
        .iter()
        .zip(&plain_truth.pixels)
        .filter(|(a, b)| (a[0] - b[0]).abs() > 4.0 / 255.0)
        .count();
    assert!(
        lit > 100 && changed > check.min_changed,
        "{tag}: {lit} pixels lit, {changed} changed by the feature"
    );
    let gpu = render(volume, Method::Raycast, with, cam, size);
    let (rmse, max) = lsb(&truth.pixels, &gpu.pixels);
    eprintln!("{tag} raycast: RMSE {rmse:.4} LSB, max {max:.2} ({changed} pixels changed)");
    assert!(rmse <= 1.0, "{tag} raycast: RMSE {rmse} LSB");
    if !check.slicing {
        return;
    }
    let bound = slicing_bound(volume, with, cam, size, &truth);
    for method in [Method::SliceView, Method::SliceObject] {
        let mut scene = scene(volume);
        let options = self::plain(check.correct_path);
        let (own, _) = lsb(
            &plain_truth.pixels,
            &render_with(&mut scene, method, options, without, cam, size).pixels,
        );
        let gpu = render_with(&mut scene, method, options, with, cam, size);
        let (rmse, max) = lsb(&truth.pixels, &gpu.pixels);
        eprintln!(
            "{tag} {}: RMSE {rmse:.4} LSB (without the feature {own:.4}; bound {bound:.3}), max {max:.2}",
            method.name()
        );
        assert!(
            rmse <= bound,
            "{tag} {}: RMSE {rmse} LSB over {bound} ({own} without the feature)",
            method.name()
        );
    }
}

/// A homogeneous box: 24 × 20 × 16 voxels of 200 (u8), spacing 1 × 1.2 × 1.5 (closed-form tests).
pub fn constant_box() -> Volume {
    Volume::new(
        "constant",
        [24, 20, 16],
        VoxelData::U8(vec![200; 24 * 20 * 16]),
        ValueMap::IDENTITY,
        Placement::with_spacing(DVec3::new(1.0, 1.2, 1.5)),
    )
}

/// A TF of one colour `c` and opacity `alpha` everywhere (one control point at `value`).
pub fn one_colour(c: [f64; 3], alpha: f64, value: f64) -> Classification {
    Classification::Lut(
        TransferFunction::new(vec![ControlPoint {
            value,
            color: c,
            alpha,
        }])
        .expect("tf"),
    )
}

/// Skipping on (`skip`) and off (`plain`, two scenes of one volume) render identical pixels
/// with ray casting and both slicing methods; `tag` names the case in the message.
pub fn assert_skipping_exact(
    plain: &mut VolumeScene,
    skip: &mut VolumeScene,
    settings: &RenderSettings,
    cam: &OrbitCamera,
    tag: &str,
) {
    let skipping = MethodOptions {
        skip: true,
        ..MethodOptions::default()
    };
    for method in [Method::Raycast, Method::SliceView, Method::SliceObject] {
        let a = render_with(plain, method, self::plain(false), settings, cam, (64, 64));
        let b = render_with(skip, method, skipping, settings, cam, (64, 64));
        let differ = a
            .pixels
            .iter()
            .zip(&b.pixels)
            .filter(|(p, q)| p != q)
            .count();
        eprintln!("{tag} {}: {differ} pixels differ", method.name());
        assert_eq!(
            differ,
            0,
            "{tag} {}: skipping changed pixels",
            method.name()
        );
    }
}

/// RMSE and max abs error in 8-bit steps over the RGB channels.
pub fn lsb(a: &[[f64; 4]], b: &[[f32; 4]]) -> (f64, f64) {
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

/// Settings for closed-form and reference comparisons: no jitter, no early termination, a
/// coloured background (so transmittance shows in every channel).
pub fn deterministic(c: Classification, step: f64) -> RenderSettings {
    RenderSettings {
        jitter: false,
        early_termination: false,
        step,
        background: [0.1, 0.2, 0.3],
        ..RenderSettings::new(c)
    }
}

/// The composited colour of a medium of colour `c` whose segments of the ray through the box
/// (the renderer's segmentation, rule 3) each have opacity factor × (1 − (1 − α)^(L/voxel)).
pub fn closed_form(
    geo: &BoxGeometry,
    cam: &OrbitCamera,
    s: &RenderSettings,
    (w, h): (u32, u32),
    c: [f64; 3],
    alpha: f64,
    factor: f64,
) -> Vec<[f64; 4]> {
    let frame = cam.frame(geo.radius(), w, h);
    (0..w * h)
        .map(|i| {
            let ray = frame.ray(f64::from(i % w) + 0.5, f64::from(i / w) + 0.5, w, h);
            let mut tr = 1.0;
            if let Some((t0, t1)) = ray_box(ray.origin, ray.dir, geo.half) {
                let (n, dt) = segments(t0, t1, s.step * geo.voxel(), s.max_steps);
                let last = (t1 - t0) - f64::from(n - 1) * dt;
                let seg = |l: f64| factor * (1.0 - (1.0 - alpha).powf(l / geo.voxel()));
                tr = (1.0 - seg(dt)).powi(n as i32 - 1) * (1.0 - seg(last));
            }
            over_background(c, s.background, tr)
        })
        .collect()
}

/// A colour `c` of transmittance `tr` over `bg`, the emission–absorption closed form for a
/// homogeneous medium: RGB and opacity.
pub fn over_background(c: [f64; 3], bg: [f64; 3], tr: f64) -> [f64; 4] {
    [
        c[0] * (1.0 - tr) + bg[0] * tr,
        c[1] * (1.0 - tr) + bg[1] * tr,
        c[2] * (1.0 - tr) + bg[2] * tr,
        1.0 - tr,
    ]
}

/// The optical depth (length × σ⁻¹) a pixel channel `px` of a homogeneous medium of colour `c`
/// over background `bg` implies: the inverse of [`over_background`] for one channel.
pub fn depth(px: f64, c: f64, bg: f64, sigma: f64) -> f64 {
    -((px - c) / (bg - c)).ln() / sigma
}

/// Value 1 everywhere: the homogeneous box is the volume's whole box (closed-form tests).
pub struct Constant;
impl Field for Constant {
    fn value(&self, _p: DVec3) -> f64 {
        1.0
    }
    fn gradient(&self, _p: DVec3) -> DVec3 {
        DVec3::ZERO
    }
    fn value_range(&self) -> [f64; 2] {
        [1.0, 1.0]
    }
}

/// The project's root folder.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The real scans' folder (`VOXVIEW_DATA`, else `data/`).
pub fn data_dir() -> PathBuf {
    std::env::var_os("VOXVIEW_DATA").map_or_else(|| root().join("data"), PathBuf::from)
}

/// A real scan's path, which must exist.
pub fn data(name: &str) -> String {
    let p = data_dir().join(name);
    assert!(
        p.exists(),
        "{} missing: run scripts/fetch-datasets.sh",
        p.display()
    );
    p.to_string_lossy().into_owned()
}

/// A real scan, loaded.
pub fn load_data(name: &str) -> Volume {
    io::load(&data(name), &LoadOptions::default()).expect("load")
}

/// A shipped preset (`presets/REL`).
pub fn preset(rel: &str) -> Preset {
    Preset::load(&root().join("presets").join(rel)).expect("preset")
}

/// A small deterministic generator.
pub struct Rng(pub u64);

impl Rng {
    pub fn f(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// An f32 volume `n³` of a smooth field, wavelengths of many voxels, non-zero on the box faces:
/// 0.5 + 0.4 sin(1.3x + 0.7y) cos(0.9z) over [-1, 1]³. For convergence orders.
#[allow(dead_code)]
pub fn smooth_volume(n: usize) -> Volume {
    let data: Vec<f32> = (0..n * n * n)
        .map(|i| {
            let c = |k: usize| 2.0 * (k as f64 + 0.5) / n as f64 - 1.0;
            let (x, y, z) = (c(i % n), c(i / n % n), c(i / (n * n)));
            (0.5 + 0.4 * (1.3 * x + 0.7 * y).sin() * (0.9 * z).cos()) as f32
        })
        .collect();
    Volume::new(
        "smooth",
        [n; 3],
        voxview::volume::VoxelData::F32(data),
        voxview::volume::ValueMap::IDENTITY,
        voxview::volume::Placement::default(),
    )
}
