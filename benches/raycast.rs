//! Ray-casting throughput: `cargo bench --bench raycast`.
//!
//! Samples per second of the GPU ray caster on a 256³ u8 volume at 512² (every ray crosses the
//! whole box along an axis: 256 samples a ray at one-voxel steps), unshaded and shaded, beside a
//! bare trilinear-sampling probe on the same adapter and texture. Wall time around a blocking
//! submit; median of the runs after a warm-up. Set `LP_NUM_THREADS` to fix lavapipe's threads.

use std::time::Instant;

use voxview::camera::OrbitCamera;
use voxview::gpu::GpuContext;
use voxview::gpu::probe::Probe;
use voxview::gpu::scene::{RenderRequest, VolumeScene};
use voxview::gpu::texture::Precision;
use voxview::method::{Method, MethodOptions};
use voxview::render::{BoxGeometry, RenderSettings, ray_box, segments};
use voxview::transfer::{Classification, TransferFunction};
use voxview::volume::phantom;

fn runs() -> usize {
    std::env::var("VOXVIEW_BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(7)
}
const SIZE: u32 = 512;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time_once(f: impl FnOnce()) -> f64 {
    let t = Instant::now();
    f();
    t.elapsed().as_secs_f64()
}

/// Samples the ray caster takes for this camera (no early termination): Σ over rays of the
/// segment count of `render::segments`.
fn sample_count(geo: &BoxGeometry, cam: &OrbitCamera, s: &RenderSettings) -> u64 {
    let frame = cam.frame(geo.radius(), SIZE, SIZE);
    let mut total = 0u64;
    for y in 0..SIZE {
        for x in 0..SIZE {
            let r = frame.ray(f64::from(x) + 0.5, f64::from(y) + 0.5, SIZE, SIZE);
            if let Some((t0, t1)) = ray_box(r.origin, r.dir, geo.half) {
                total += u64::from(segments(t0, t1, s.step * geo.voxel(), s.max_steps).0);
            }
        }
    }
    total
}

fn main() {
    let ctx = GpuContext::headless().expect("GPU adapter");
    let volume = phantom::from_spec("shepp-logan:256:u8").expect("phantom");
    // The probe's texture is R8Unorm by definition; the ray caster samples the same one.
    let mut scene = VolumeScene::with_precision(&ctx, &volume, Precision::Compact).expect("upload");
    let geo = BoxGeometry::of(&volume);
    // Orthographic along y, framed so the box's face fills the image exactly.
    let tan_half = (OrbitCamera::default().fov_y_deg.to_radians() * 0.5).tan();
    let cam = OrbitCamera {
        azimuth_deg: -90.0,
        elevation_deg: 0.0,
        orthographic: true,
        distance: geo.half.x / (tan_half * geo.radius()),
        ..OrbitCamera::default()
    };
    let probe = Probe::new(&ctx);
    let rays = f64::from(SIZE * SIZE);
    let variants: Vec<(bool, RenderSettings)> = [false, true]
        .into_iter()
        .map(|shaded| {
            let mut s = RenderSettings {
                step: 1.0,
                jitter: false,
                early_termination: false,
                ..RenderSettings::new(Classification::Lut(TransferFunction::ramp(0.0, 1.0, 0.02)))
            };
            s.shading.enabled = shaded;
            (shaded, s)
        })
        .collect();
    let requests: Vec<RenderRequest> = variants
        .iter()
        .map(|(_, s)| RenderRequest {
            options: MethodOptions {
                skip: false,
                ..MethodOptions::default()
            },
            ..RenderRequest::new(Method::Raycast, s.clone(), cam, (SIZE, SIZE))
        })
        .collect();
    let counts: Vec<u64> = variants
        .iter()
        .map(|(_, s)| sample_count(&geo, &cam, s))
        .collect();
    let run_probe = |scene: &VolumeScene| probe.run(&ctx, &scene.texture, SIZE, SIZE, 256);
    let run_caster = |scene: &mut VolumeScene, k: usize| {
        let _out = scene.render(&requests[k]).expect("render");
        ctx.wait();
    };
    // Warm-up (pipelines compiled, caches warm), then interleaved runs: the machine is noisy, so
    // each run times the probe and every variant back to back and the ratios are per run.
    run_probe(&scene);
    (0..variants.len()).for_each(|k| run_caster(&mut scene, k));
    let mut probe_t = Vec::new();
    let mut caster_t = vec![Vec::new(); variants.len()];
    for _ in 0..runs() {
        probe_t.push(time_once(|| run_probe(&scene)));
        for (k, t) in caster_t.iter_mut().enumerate() {
            t.push(time_once(|| run_caster(&mut scene, k)));
        }
    }
    println!(
        "adapter: {} ({:?}), LP_NUM_THREADS={}",
        ctx.adapter_info.name,
        ctx.adapter_info.backend,
        std::env::var("LP_NUM_THREADS").unwrap_or_else(|_| "unset".into())
    );
    println!(
        "volume: 256³ u8 ({:?}), image {SIZE}², one-voxel steps, {} interleaved runs after a warm-up\n",
        scene.texture.format,
        runs()
    );
    println!(
        "| renderer | samples | median ms | Msamples/s | of probe (median of per-run ratios) |"
    );
    println!("|---|---|---|---|---|");
    let probe_samples = rays * 256.0;
    println!(
        "| bare trilinear probe | {} | {:.1} | {:.1} | 100 % |",
        probe_samples as u64,
        median(probe_t.clone()) * 1e3,
        probe_samples / median(probe_t.clone()) / 1e6
    );
    for (k, (shaded, _)) in variants.iter().enumerate() {
        let n = counts[k] as f64;
        let ratios: Vec<f64> = probe_t
            .iter()
            .zip(&caster_t[k])
            .map(|(p, c)| (n / c) / (probe_samples / p))
            .collect();
        let t = median(caster_t[k].clone());
        println!(
            "| ray caster, {} | {} | {:.1} | {:.1} | {:.0} % |",
            if *shaded {
                "shaded (6 more fetches a sample)"
            } else {
                "unshaded"
            },
            counts[k],
            t * 1e3,
            n / t / 1e6,
            100.0 * median(ratios)
        );
    }
}
