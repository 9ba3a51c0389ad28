//! The effect of early ray termination and empty-space skipping, each alone and together:
//! `cargo bench --bench skipping`.
//!
//! Each real scan with its shipped preset and camera at 384², step 0.5 voxel, jitter off. The four
//! configurations run interleaved, 5 times after a warm-up; medians, and speedups as the median
//! of per-run ratios against "neither".

use std::path::PathBuf;
use std::time::Instant;

use voxview::gpu::GpuContext;
use voxview::gpu::occupancy::cell_occupancy;
use voxview::gpu::scene::{RenderRequest, VolumeScene};
use voxview::method::{Method, MethodOptions};
use voxview::transfer::preset::Preset;
use voxview::volume::io::{self, LoadOptions};

const SIZE: (u32, u32) = (384, 384);
const RUNS: usize = 5;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let data = std::env::var_os("VOXVIEW_DATA").map_or_else(|| root.join("data"), PathBuf::from);
    let ctx = GpuContext::headless().expect("GPU adapter");
    let scans = [
        ("CT head, bone", "cranium.nhdr", "cranium/ct-bone.toml"),
        (
            "CT head, two iso-surfaces",
            "cranium.nhdr",
            "cranium/two-iso-surfaces.toml",
        ),
        ("MRI brain", "brainsmall.den", "brainsmall/mri-brain.toml"),
        ("MRI head (Colin27), iso", "ch2.nii.gz", "ch2/mri-head.toml"),
        (
            "MRI head (anisotropic)",
            "KmeansTest_T1UCharRaw.nii.gz",
            "kmeans-t1/mri-head.toml",
        ),
    ];
    println!(
        "adapter: {} ({:?}); image {}×{}; median ms (speedup against neither)\n",
        ctx.adapter_info.name, ctx.adapter_info.backend, SIZE.0, SIZE.1
    );
    println!("| scan, preset | empty cells | neither | early termination | skipping | both |");
    println!("|---|---|---|---|---|---|");
    for (label, file, preset) in scans {
        let path = data.join(file);
        if !path.exists() {
            eprintln!("skipping {label}: {} missing", path.display());
            continue;
        }
        let v = io::load(&path.to_string_lossy(), &LoadOptions::default()).expect("load");
        let p = Preset::load(&root.join("presets").join(preset)).expect("preset");
        // One scene per skipping mode, so neither recomputes its occupancy between runs.
        let mut plain = VolumeScene::new(&ctx, &v).expect("upload");
        let mut skipping = VolumeScene::new(&ctx, &v).expect("upload");
        let cam = p.camera();
        let mut s = p.settings();
        s.jitter = false;
        s.step = 0.5;
        let configs = [(false, false), (true, false), (false, true), (true, true)];
        let mut frame = |ert: bool, ess: bool| {
            let mut s = s.clone();
            s.early_termination = ert;
            let scene = if ess { &mut skipping } else { &mut plain };
            let request = RenderRequest {
                options: MethodOptions {
                    skip: ess,
                    ..MethodOptions::default()
                },
                ..RenderRequest::new(Method::Raycast, s, cam, SIZE)
            };
            let t = Instant::now();
            let _img = scene.render(&request).expect("render");
            ctx.wait();
            t.elapsed().as_secs_f64() * 1e3
        };
        for &(a, b) in &configs {
            frame(a, b);
        }
        let mut times = vec![Vec::new(); configs.len()];
        for _ in 0..RUNS {
            for (k, &(a, b)) in configs.iter().enumerate() {
                times[k].push(frame(a, b));
            }
        }
        // Share of empty cells for this preset.
        let occ = cell_occupancy(&s, &skipping.texture, v.range(), &skipping.grid, None);
        let empty = occ.iter().filter(|&&o| o == 0).count() as f64 / occ.len() as f64;
        let mut row = format!("| {label} | {:.0} % |", 100.0 * empty);
        for (k, t) in times.iter().enumerate() {
            let ratio = median(times[0].iter().zip(t).map(|(a, b)| a / b).collect());
            if k == 0 {
                row += &format!(" {:.0} |", median(t.clone()));
            } else {
                row += &format!(" {:.0} ({ratio:.2}×) |", median(t.clone()));
            }
        }
        println!("{row}");
    }
}
