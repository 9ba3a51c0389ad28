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
use voxview::gpu::raycast::Raycaster;
use voxview::gpu::texture::VolumeTexture;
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

fn time(mut f: impl FnMut()) -> f64 {
    f();
    median(
        (0..runs())
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64()
            })
            .collect(),
    )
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
    let tex = VolumeTexture::upload(&ctx, &volume).expect("upload");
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
    let rc = Raycaster::new(&ctx);
    let probe = Probe::new(&ctx);
    let rays = f64::from(SIZE * SIZE);
    let probe_s = time(|| probe.run(&ctx, &tex, SIZE, SIZE, 256));
    let probe_rate = rays * 256.0 / probe_s;
    println!(
        "adapter: {} ({:?}), LP_NUM_THREADS={}",
        ctx.adapter_info.name,
        ctx.adapter_info.backend,
        std::env::var("LP_NUM_THREADS").unwrap_or_else(|_| "unset".into())
    );
    println!(
        "volume: 256³ u8 ({:?}), image {SIZE}², one-voxel steps, median of {}\n",
        tex.format,
        runs()
    );
    println!("| renderer | samples | median ms | Msamples/s | of probe |");
    println!("|---|---|---|---|---|");
    println!(
        "| bare trilinear probe | {} | {:.1} | {:.1} | 100 % |",
        rays as u64 * 256,
        probe_s * 1e3,
        probe_rate / 1e6
    );
    for shaded in [false, true] {
        let mut s = RenderSettings {
            step: 1.0,
            jitter: false,
            early_termination: false,
            ..RenderSettings::new(Classification::Lut(TransferFunction::ramp(0.0, 1.0, 0.02)))
        };
        s.shading.enabled = shaded;
        let lut = Raycaster::lut(&ctx, &s, volume.range());
        let n = sample_count(&geo, &cam, &s);
        let secs = time(|| {
            let _tex = rc.render_to_texture(
                &ctx,
                &tex,
                &lut,
                &geo,
                volume.range(),
                &cam,
                &s,
                (SIZE, SIZE),
            );
            ctx.wait();
        });
        let rate = n as f64 / secs;
        println!(
            "| ray caster, {} | {n} | {:.1} | {:.1} | {:.0} % |",
            if shaded {
                "shaded (6 more fetches a sample)"
            } else {
                "unshaded"
            },
            secs * 1e3,
            rate / 1e6,
            100.0 * rate / probe_rate
        );
    }
}
