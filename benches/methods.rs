//! Frame time of each method on each real scan, in the shape of the thesis's Table 5.1:
//! `cargo bench --bench methods`.
//!
//! Sample distance 0.01 and 0.001 of the volume's longest side (the thesis's unit cube), the same
//! for slicing (slice distance) and ray casting (step). Each scan is rendered with its shipped
//! preset (jitter off) from the preset's camera at 256². Median of 3 runs after a warm-up,
//! wall time around a blocking submit.

use std::path::PathBuf;
use std::time::Instant;

use voxview::gpu::GpuContext;
use voxview::gpu::scene::{RenderRequest, VolumeScene};
use voxview::method::{Method, MethodOptions};
use voxview::render::BoxGeometry;
use voxview::transfer::preset::Preset;
use voxview::volume::io::{self, LoadOptions};

const SIZE: (u32, u32) = (256, 256);
const RUNS: usize = 3;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let data = std::env::var_os("VOXVIEW_DATA").map_or_else(|| root.join("data"), PathBuf::from);
    let ctx = GpuContext::headless().expect("GPU adapter");
    let scans = [
        (
            "CT head 256×256×108",
            "cranium.nhdr",
            "cranium/ct-bone.toml",
        ),
        (
            "MRI brain 128×128×84",
            "brainsmall.den",
            "brainsmall/mri-brain.toml",
        ),
        ("MRI head 181×217×181", "ch2.nii.gz", "ch2/mri-head.toml"),
        (
            "MRI head 128×128×62",
            "KmeansTest_T1UCharRaw.nii.gz",
            "kmeans-t1/mri-head.toml",
        ),
    ];
    println!(
        "adapter: {} ({:?}); image {}×{}; frames per second (median frame ms)\n",
        ctx.adapter_info.name, ctx.adapter_info.backend, SIZE.0, SIZE.1
    );
    println!(
        "| scan | view-aligned 0.01 | view-aligned 0.001 | object-aligned 0.01 | object-aligned 0.001 | ray casting 0.01 | ray casting 0.001 |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (label, file, preset) in scans {
        let path = data.join(file);
        if !path.exists() {
            eprintln!(
                "skipping {label}: {} missing (scripts/fetch-datasets.sh)",
                path.display()
            );
            continue;
        }
        let v = io::load(&path.to_string_lossy(), &LoadOptions::default()).expect("load");
        let p = Preset::load(&root.join("presets").join(preset)).expect("preset");
        let mut scene = VolumeScene::new(&ctx, &v).expect("upload");
        let geo = BoxGeometry::of(&v);
        let longest = 2.0 * geo.half.max_element();
        let cam = p.camera();
        let mut row = format!("| {label} |");
        for method in [Method::SliceView, Method::SliceObject, Method::Raycast] {
            for fraction in [0.01, 0.001] {
                let mut s = p.settings();
                s.jitter = false;
                s.step = fraction * longest / geo.voxel();
                // The thesis's methods: no skipping, no path correction.
                let request = RenderRequest {
                    options: MethodOptions {
                        skip: false,
                        ..MethodOptions::default()
                    },
                    ..RenderRequest::new(method, s, cam, SIZE)
                };
                let mut frame = || {
                    let _t = scene.render(&request).expect("render");
                    ctx.wait();
                };
                frame();
                let ms = median(
                    (0..RUNS)
                        .map(|_| {
                            let t = Instant::now();
                            frame();
                            t.elapsed().as_secs_f64() * 1e3
                        })
                        .collect(),
                );
                row += &format!(" {:.1} ({ms:.0} ms) |", 1e3 / ms);
            }
        }
        println!("{row}");
    }
}
