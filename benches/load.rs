//! Load-time benchmark: `cargo bench --bench load`.
//!
//! For each file: the median time of `voxview`'s loader (header, payload, endianness, value range
//! and histogram) beside the floor it cannot beat, measured in the same run: reading the file's
//! bytes into memory (`std::fs::read`; for a DICOM folder every file's bytes into one buffer of
//! their total size), or for gzip files, reading and inflating them with the same flate2 decoder. The ratio loader / floor says how much per-voxel overhead the loader adds.
//! The page cache is warm after the first run, so "disk" here is the page-cache read bandwidth.
//! The CT is also written as a DICOM series (one file a slice) and loaded from its folder, as it
//! is and upsampled to a clinical 512 × 512 × 300. The last column, not part of loading, is the
//! min–max grid a GPU scene builds when it uploads the volume, on every thread and on one, and the
//! whole upload to a GPU scene (what the workstation's loader thread does after loading), in one
//! submission and in the loader's slabs, then the gradient volume, in one dispatch and in slabs.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::DVec3;
use voxview::gpu::GpuContext;
use voxview::gpu::Pacing;
use voxview::gpu::scene::VolumeScene;
use voxview::gpu::texture::Precision;
use voxview::skipping::MinMaxGrid;
use voxview::volume::io::{self, DiskType, Endian, LoadOptions, RawSpec};
use voxview::volume::{Histogram, Placement, ValueMap, Volume, VoxelData};

const RUNS: usize = 9;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time(f: impl FnMut()) -> f64 {
    time_runs(RUNS, f)
}

/// The median of `runs` timed runs after one warm-up.
fn time_runs(runs: usize, mut f: impl FnMut()) -> f64 {
    f(); // warm-up: page cache, allocator
    median(
        (0..runs)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect(),
    )
}

fn floor_read(path: &Path) -> f64 {
    time(|| {
        let b = std::fs::read(path).expect("read");
        std::hint::black_box(b);
    })
}

fn floor_gunzip(path: &Path) -> f64 {
    time(|| {
        let f = std::fs::File::open(path).expect("open");
        let mut d =
            flate2::read::MultiGzDecoder::new(std::io::BufReader::with_capacity(1 << 20, f));
        let mut out = Vec::new();
        d.read_to_end(&mut out).expect("gunzip");
        std::hint::black_box(out);
    })
}

struct Row {
    name: String,
    mib: f64,
    floor_what: &'static str,
    floor_ms: f64,
    load_ms: f64,
    hist_ms: f64,
    grid_ms: f64,
    grid_one_thread_ms: f64,
    /// The upload: one submission, and in the loader's slabs.
    upload_ms: Option<(f64, f64, u32)>,
    /// The gradient volume: one submission, and in the loader's slabs.
    gradients_ms: Option<(f64, f64, u32)>,
}

/// Runs of the gradient-volume columns (a 512³ build takes seconds on lavapipe).
const GRADIENT_RUNS: usize = 3;

/// `v` resampled to `dims` by nearest voxel, over the same extent.
fn upsampled(v: &Volume, dims: [usize; 3]) -> Volume {
    let src = v.dims();
    let pick = |i: usize, axis: usize| i * src[axis] / dims[axis];
    let mut out = Vec::with_capacity(dims.iter().product());
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                out.push(v.value(pick(x, 0), pick(y, 1), pick(z, 2)) as i16);
            }
        }
    }
    let scale = DVec3::new(
        src[0] as f64 / dims[0] as f64,
        src[1] as f64 / dims[1] as f64,
        src[2] as f64 / dims[2] as f64,
    );
    Volume::new(
        "upsampled",
        dims,
        VoxelData::I16(out),
        ValueMap::IDENTITY,
        Placement {
            spacing: v.spacing() * scale,
            ..*v.placement()
        },
    )
}

fn bench(name: &str, path: &Path, opts: &LoadOptions, gz: bool, gpu: Option<&GpuContext>) -> Row {
    let load_ms = time(|| {
        let v = io::load_path(path, opts).expect("load");
        std::hint::black_box(v);
    });
    let v = io::load_path(path, opts).expect("load");
    let hist_ms = time(|| {
        std::hint::black_box(Histogram::compute(v.data(), v.value_map()));
    });
    // Not part of loading: the min–max grid (value ranges and neighbour differences per 8³ cell)
    // that every GPU scene of the volume builds when it uploads it.
    let grid_ms = time(|| {
        std::hint::black_box(MinMaxGrid::build(&v));
    });
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    let grid_one_thread_ms = one.install(|| {
        time(|| {
            std::hint::black_box(MinMaxGrid::build(&v));
        })
    });
    // The whole upload to a GPU scene (the texture and the grid), its copies submitted and
    // waited for: what the workstation's loader thread does after loading; in one submission,
    // and in the loader's slabs.
    let upload_ms = gpu.map(|ctx| {
        let upload = |pacing| {
            time(|| {
                let scene = VolumeScene::paced(ctx, &v, Precision::Exact, pacing).expect("upload");
                ctx.flush();
                std::hint::black_box(scene);
            })
        };
        let pacing = voxview::gpu::texture::BESIDE_WINDOW;
        let dims = v.dims().map(|n| n as u32);
        let slabs = dims[2].div_ceil(pacing.slices(dims, 1));
        (upload(Pacing::Whole), upload(pacing), slabs)
    });
    // The gradient volume the loader builds where the open document shades with precomputed
    // gradients: one dispatch, and the loader's slabs each waited for; both waited for.
    let gradients_ms = gpu.map(|ctx| {
        let mut scene = VolumeScene::new(ctx, &v).expect("upload");
        ctx.flush();
        let mut build = |pacing| {
            let (mut slabs, mut run) = (0, 0u32);
            let ms = time_runs(GRADIENT_RUNS, || {
                // A new step each run: the scene keeps a volume built for the same step.
                run += 1;
                scene.build_gradients(1.0 + f64::from(run) * 1e-9, pacing);
                ctx.wait();
                slabs = scene.gradient_volume().map_or(0, |g| g.submissions);
            });
            (ms, slabs)
        };
        let (whole, _) = build(Pacing::Whole);
        let (slabs, n) = build(voxview::gpu::gradients::BESIDE_WINDOW);
        (whole, slabs, n)
    });
    let (floor_what, floor_ms) = if gz {
        ("read + gunzip", floor_gunzip(path))
    } else if path.is_dir() {
        // A DICOM folder: every file's bytes read into one fresh buffer of their total size, as
        // `std::fs::read` reads a single file (a loader's volume is fresh memory too).
        let files: Vec<(PathBuf, usize)> = std::fs::read_dir(path)
            .expect("dir")
            .flatten()
            .map(|e| (e.path(), e.metadata().expect("size").len() as usize))
            .collect();
        let total = files.iter().map(|f| f.1).sum();
        (
            "read every file into one buffer",
            time(|| {
                let mut out = vec![0u8; total];
                let mut at = 0;
                for (f, len) in &files {
                    let mut file = std::fs::File::open(f).expect("open");
                    file.read_exact(&mut out[at..at + len]).expect("read");
                    at += len;
                }
                std::hint::black_box(out);
            }),
        )
    } else {
        ("read", floor_read(path))
    };
    Row {
        name: name.to_string(),
        mib: (v.voxel_count() * v.voxel_type().size()) as f64 / f64::from(1 << 20),
        floor_what,
        floor_ms,
        load_ms,
        hist_ms,
        grid_ms,
        grid_one_thread_ms,
        upload_ms,
        gradients_ms,
    }
}

fn data_dir() -> PathBuf {
    std::env::var_os("VOXVIEW_DATA").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data"),
        PathBuf::from,
    )
}

fn main() {
    let mut rows = Vec::new();
    let data = data_dir();
    let gpu = GpuContext::headless().ok();
    for (name, file, gz) in [
        (
            "CT head 256×256×108 i16 (.nhdr + raw)",
            "cranium.nhdr",
            false,
        ),
        ("MRI Colin27 181×217×181 u8 (.nii.gz)", "ch2.nii.gz", true),
    ] {
        let p = data.join(file);
        if p.exists() {
            let target = if gz {
                p.clone()
            } else {
                data.join("cranium_256x256x108_i16.raw")
            };
            let mut r = bench(name, &p, &LoadOptions::default(), gz, gpu.as_ref());
            if !gz {
                r.floor_ms = floor_read(&target);
            }
            rows.push(r);
        } else {
            eprintln!(
                "skipping {name}: {} missing (scripts/fetch-datasets.sh)",
                p.display()
            );
        }
    }
    // The CT written as a DICOM series (one file a slice, shuffled, a rescale per slice): the
    // floor is reading every file's bytes.
    let dicom_dir = tempfile::tempdir().expect("tempdir");
    let mut dicom_scan_ms = None;
    if let Ok(ct) = io::load_path(&data.join("cranium.nhdr"), &LoadOptions::default()) {
        let ex = io::dicom_export::Export {
            vary_rescale: true,
            shuffle: Some(1),
            ..io::dicom_export::Export::default()
        };
        io::dicom_export::write_series(&ct, dicom_dir.path(), &ex).expect("write");
        rows.push(bench(
            "CT head 256×256×108 as a DICOM series (108 files)",
            dicom_dir.path(),
            &LoadOptions::default(),
            false,
            gpu.as_ref(),
        ));
        dicom_scan_ms = Some(time(|| {
            std::hint::black_box(io::dicom::scan(dicom_dir.path()).expect("scan"));
        }));
        // A clinical-size series: the CT upsampled (nearest voxel) to 512 × 512 × 300.
        let big = upsampled(&ct, [512, 512, 300]);
        let big_dir = tempfile::tempdir().expect("tempdir");
        io::dicom_export::write_series(&big, big_dir.path(), &ex).expect("write");
        rows.push(bench(
            "CT upsampled to 512×512×300 as a DICOM series (300 files)",
            big_dir.path(),
            &LoadOptions::default(),
            false,
            gpu.as_ref(),
        ));
    }
    // A generated 512³ u16 raw file (256 MiB).
    let dir = tempfile::tempdir().expect("tempdir");
    let big = dir.path().join("big_512_u16.raw");
    let n = 512usize;
    let mut s = 1u32;
    let voxels: Vec<u16> = (0..n * n * n)
        .map(|i| {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            ((i % 4096) as u16) ^ ((s >> 20) as u16)
        })
        .collect();
    let bytes = VoxelData::U16(voxels).to_le_bytes();
    std::fs::write(&big, &bytes).expect("write");
    drop(bytes);
    let opts = LoadOptions {
        raw: Some(RawSpec {
            dims: [n; 3],
            ty: DiskType::U16,
            endian: Endian::Little,
            spacing: None,
            header_bytes: 0,
        }),
        ..LoadOptions::default()
    };
    rows.push(bench(
        "generated 512³ u16 (.raw)",
        &big,
        &opts,
        false,
        gpu.as_ref(),
    ));
    // The same data big-endian: the byte swap is the only extra work.
    let opts_be = LoadOptions {
        raw: opts.raw.clone().map(|r| RawSpec {
            endian: Endian::Big,
            ..r
        }),
        ..LoadOptions::default()
    };
    rows.push(bench(
        "generated 512³ u16 (.raw, read as big-endian)",
        &big,
        &opts_be,
        false,
        gpu.as_ref(),
    ));

    println!(
        "threads: {} (rayon), runs: median of {RUNS} after one warm-up\n",
        rayon::current_num_threads()
    );
    println!(
        "| volume | voxel MiB | floor | floor ms | load ms | of which histogram ms | load / floor | min–max grid ms (one thread) | GPU upload ms, grid included: one submission, in slabs (slabs) | gradient volume ms: one dispatch, in slabs (slabs) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        println!(
            "| {} | {:.1} | {} | {:.1} | {:.1} | {:.1} | {:.2} | {:.1} ({:.1}) | {} | {} |",
            r.name,
            r.mib,
            r.floor_what,
            r.floor_ms,
            r.load_ms,
            r.hist_ms,
            r.load_ms / r.floor_ms,
            r.grid_ms,
            r.grid_one_thread_ms,
            r.upload_ms.map_or_else(
                || "no GPU".to_string(),
                |(whole, slabs, n)| format!("{whole:.1}, {slabs:.1} ({n})")
            ),
            r.gradients_ms.map_or_else(
                || "no GPU".to_string(),
                |(whole, slabs, n)| format!("{whole:.1}, {slabs:.1} ({n})")
            )
        );
    }
    if let Some(ms) = dicom_scan_ms {
        println!(
            "\nDICOM series: finding the series (reading every header, no pixels) takes {ms:.1} ms of its load."
        );
    }
}
