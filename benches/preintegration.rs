//! Pre-integration table build time: `cargo bench --bench preintegration`.
//!
//! The table is rebuilt on the CPU whenever the TF or the step changes (a TF drag rebuilds it
//! every frame), so its build time bounds how interactive editing stays. For the table sizes
//! voxview uses (256 nodes for 8-bit data, 1024 for the CT and float data) and the shipped TFs,
//! the median of 9 builds after one warm-up, on all cores (rayon).

use std::time::Instant;

use voxview::transfer::Classification;
use voxview::transfer::preintegrate::PreTable;
use voxview::transfer::preset::Preset;

const RUNS: usize = 9;

fn median_ms(mut f: impl FnMut()) -> (f64, f64, f64) {
    f();
    let mut t: Vec<f64> = (0..RUNS)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    (t[0], t[RUNS / 2], t[RUNS - 1])
}

fn main() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let preset = |rel: &str| {
        Preset::load(&root.join("presets").join(rel))
            .expect("shipped preset")
            .settings()
    };
    let cases: Vec<(&str, Classification, [f64; 2], usize, f64)> = vec![
        (
            "CT bone (i16, 4011 values)",
            preset("cranium/ct-bone.toml").classification,
            [-1024.0, 2986.0],
            1024,
            0.5,
        ),
        (
            "CT bone, 256 nodes",
            preset("cranium/ct-bone.toml").classification,
            [-1024.0, 2986.0],
            256,
            0.5,
        ),
        (
            "brainsmall (u8)",
            preset("brainsmall/mri-brain.toml").classification,
            [0.0, 255.0],
            256,
            0.5,
        ),
        (
            "thesis graph (f32)",
            Classification::ThesisGraph,
            [0.0, 1.0],
            1024,
            1.0,
        ),
    ];
    println!("| TF | nodes | build ms (min / median / max of {RUNS}) |\n|---|---|---|");
    for (name, c, range, size, step) in cases {
        let (lo, med, hi) = median_ms(|| {
            std::hint::black_box(PreTable::build(&c, range, size, step));
        });
        println!("| {name} | {size}² | {lo:.1} / {med:.1} / {hi:.1} |");
    }
}
