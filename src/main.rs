//! The `voxview` command line.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use clap::{Parser, Subcommand};

use voxview::camera::OrbitCamera;
use voxview::cli::{LayoutArgs, VolumeArgs, parse_size};
use voxview::cpu::{self, Scene, Trilinear};
use voxview::document::Document;
use voxview::gpu::GpuContext;
use voxview::gpu::scene::{RenderRequest, VolumeScene};
use voxview::method::{Method, MethodOptions, Plane};
use voxview::render::{
    BlendMode, BoxGeometry, ClipPlane, Crop, Gradients, Integration, RenderSettings, SampleAt,
    Sampling,
};
use voxview::transfer::preset::{self, Preset};
use voxview::transfer::tf2d::{Widget, WidgetShape};
use voxview::transfer::{
    Classification, GradientOpacity, GradientPoint, IsoLayer, TransferFunction,
};
use voxview::volume::Volume;

#[derive(Debug, Parser)]
#[command(
    name = "voxview",
    version,
    about = "Direct volume rendering of medical and scientific scans",
    long_about = "Direct volume rendering of medical and scientific scans.\n\nWithout a subcommand, \
                  opens the workstation window on VOLUME (or on a built-in Shepp-Logan phantom).",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    open: OpenArgs,
}

/// The workstation's arguments.
#[derive(Debug, clap::Args)]
struct OpenArgs {
    /// Volume to open (.nrrd .nhdr .mhd .mha .nii .nii.gz .dat .den .raw or phantom:NAME[:SIZE]);
    /// the built-in Shepp-Logan phantom when absent
    volume: Option<String>,
    #[command(flatten)]
    layout: LayoutArgs,
    /// Apply this preset file after opening
    #[arg(long, value_name = "FILE")]
    preset: Option<PathBuf>,
    /// Write a screenshot of the window and of every tab into DIR, then exit
    #[arg(long, value_name = "DIR")]
    screenshots: Option<PathBuf>,
    /// Time N frames each while dragging, at full quality and idle, with every tab visible and
    /// the 3D image at --bench-image; print the figures and exit
    #[arg(long, value_name = "N")]
    ui_bench: Option<usize>,
    /// The 3D image size the UI benchmark sizes the window for
    #[arg(long, value_name = "WxH", default_value = "512x512")]
    bench_image: String,
    /// Resize the window N times, each while another thread submits work to the device, then
    /// save a screenshot of the window (resize-stress.png in --screenshot-dir), print what the
    /// window's surface went through and exit
    #[arg(long, value_name = "N")]
    resize_stress: Option<u32>,
    /// Write the UI benchmark's frame times as CSV
    #[arg(long, value_name = "FILE")]
    bench_csv: Option<PathBuf>,
    /// Window size in points, e.g. 1600x1000
    #[arg(long, value_name = "WxH")]
    window_size: Option<String>,
    /// Where screenshots are saved
    #[arg(long, value_name = "DIR", default_value = ".")]
    screenshot_dir: PathBuf,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Describe a volume: dimensions, spacing, voxel type, value range, histogram, load time
    Info {
        #[command(flatten)]
        volume: VolumeArgs,
        /// Print JSON instead of text
        #[arg(long)]
        json: bool,
    },
    /// Render a volume to a PNG, headless
    Render(Box<RenderArgs>),
    /// Time against error for every method and step (CSV, Markdown, PNG plot)
    Bench(Box<BenchArgs>),
    /// List the presets made for a volume (same dimensions and voxel fingerprint)
    Presets {
        #[command(flatten)]
        volume: VolumeArgs,
        /// Folder searched recursively for .toml presets
        #[arg(long, default_value = "presets")]
        dir: PathBuf,
    },
    /// Import a 3D Slicer preset (presets.xml) or a ParaView colormap (.json) as a preset file
    Import {
        /// presets.xml (Slicer) or a colormap .json (ParaView)
        file: PathBuf,
        /// The preset or colormap to take (without it, the names are listed)
        #[arg(long)]
        name: Option<String>,
        /// ParaView colormaps: the preset whose points are recoloured
        #[arg(long)]
        onto: Option<PathBuf>,
        /// The preset file to write
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Write a volume in another format: OME-Zarr 0.5 with a multiscale pyramid and per-chunk
    /// value ranges (OUT ending in .zarr), NRRD (.nrrd), NIfTI-1 (.nii, .nii.gz), MetaImage (.mha,
    /// .mhd), VolPack (.den, u8 only), QVIS (.dat) or raw (.raw)
    Convert {
        #[command(flatten)]
        volume: VolumeArgs,
        /// The file or store to write (never overwritten)
        out: PathBuf,
        /// OME-Zarr: chunk edge in voxels, 16 … 512
        #[arg(long, default_value_t = 64)]
        chunk: u32,
        /// OME-Zarr: at most this many resolution levels (default: halved until one chunk holds
        /// the level)
        #[arg(long, value_name = "N")]
        levels: Option<usize>,
    },
    /// Compare two PNG images: RMSE and max error in 8-bit steps, PSNR, FLIP mean
    Compare {
        a: PathBuf,
        b: PathBuf,
        /// Also write the absolute difference (×8) to this PNG
        #[arg(long)]
        diff: Option<PathBuf>,
    },
}

#[derive(Debug, clap::Args)]
struct RenderArgs {
    /// Volume file or phantom:NAME[:SIZE[:TYPE]]
    #[arg(long)]
    volume: String,
    #[command(flatten)]
    layout: LayoutArgs,
    /// A preset file; the options below override its values when given
    #[arg(long)]
    preset: Option<PathBuf>,
    /// The method (default: the preset's, else raycast)
    #[arg(long, value_enum)]
    method: Option<Method>,
    /// Step between samples in voxels (default 0.5)
    #[arg(long, allow_negative_numbers = true)]
    step: Option<f64>,
    /// Where each segment between samples is sampled (default: the preset's, else mid)
    #[arg(long, value_enum)]
    sample_at: Option<SampleAt>,
    /// How segments are classified: post (at their sample) or pre (pre-integrated; default:
    /// the preset's, else post)
    #[arg(long, value_enum)]
    classification: Option<Integration>,
    /// Segment lengths: fixed (every segment one step), adaptive (long segments where the
    /// classification cannot change) or refined (sevenths of a step where a segment or the next one
    /// is visible); ray casting and the reference, midpoint samples, post-classified
    /// compositing (refined: with no iso layers); default: the preset's, else fixed
    #[arg(long, value_enum)]
    sampling: Option<Sampling>,
    /// Image size WxH
    #[arg(long, default_value = "512x512")]
    size: String,
    /// Degrees about +z (default −90: anterior)
    #[arg(long, allow_negative_numbers = true)]
    azimuth: Option<f64>,
    /// Degrees towards +z (default 20)
    #[arg(long, allow_negative_numbers = true)]
    elevation: Option<f64>,
    /// Camera distance in bounding radii of the volume (default 3)
    #[arg(long, allow_negative_numbers = true)]
    distance: Option<f64>,
    /// Orthographic projection
    #[arg(long)]
    ortho: bool,
    /// No jitter (repeatable images for tests and comparisons)
    #[arg(long)]
    deterministic: bool,
    /// composite, mip, minip or average
    #[arg(long)]
    blend: Option<String>,
    /// Blinn–Phong shading
    #[arg(long)]
    shade: bool,
    /// Central-difference step in voxels (default 1)
    #[arg(long, allow_negative_numbers = true)]
    gradient_step: Option<f64>,
    /// Where shading's gradients come from (default: the preset's, else precomputed)
    #[arg(long, value_enum)]
    gradients: Option<Gradients>,
    /// Iso-surface layer VALUE[:R,G,B[:OPACITY]] in data units (up to four; replaces the preset's)
    #[arg(long = "iso", value_name = "LAYER")]
    iso: Vec<String>,
    /// Classification: lut (from the histogram), none (iso layers only), thesis-scaled,
    /// thesis-graph, thesis-window
    #[arg(long)]
    tf: Option<String>,
    /// Do not skip empty space: macrocells (ray casting) or slices (slicing); the image is the
    /// same either way
    #[arg(long)]
    no_skip: bool,
    /// Ray casting: no early ray termination
    #[arg(long)]
    no_early_termination: bool,
    /// Slicing: correct opacity for each ray's real path between slices
    #[arg(long)]
    correct_path: bool,
    /// slice-single: x, y, z or diagonal
    #[arg(long, default_value = "z")]
    slice_axis: String,
    /// slice-single: position along the axis, −1 … 1 across the box
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    slice_position: f64,
    /// Crop box X0,X1,Y0,Y1,Z0,Z1: the kept part of each volume axis, fractions 0 … 1
    /// (default: the preset's, else the whole box)
    #[arg(long, value_name = "X0,X1,Y0,Y1,Z0,Z1")]
    crop: Option<String>,
    #[command(flatten)]
    clip: ClipArgs,
    /// Also save the settings used as a preset file
    #[arg(long)]
    save_preset: Option<PathBuf>,
    #[command(flatten)]
    bricks: BrickArgs,
    /// Output PNG
    #[arg(long)]
    out: PathBuf,
}

/// Bricked rendering of an OME-Zarr store (`render --bricked`).
#[derive(Debug, clap::Args)]
struct BrickArgs {
    /// Ray cast an OME-Zarr store bricked: stream the bricks the view needs, at the level of
    /// detail it needs, into a GPU brick pool, and render until all have arrived (the volume
    /// need not fit one texture or the GPU)
    #[arg(long)]
    bricked: bool,
    /// With --bricked: the brick pool's size on the GPU in MiB (default 512)
    #[arg(long, value_name = "MiB")]
    gpu_budget: Option<u64>,
    /// With --bricked: decoded bricks kept in memory, in MiB (default 1024)
    #[arg(long, value_name = "MiB")]
    cpu_budget: Option<u64>,
    /// With --bricked: refine a brick while one of its voxels covers more than this many pixels
    /// (default 1; 0: the finest level everywhere in view)
    #[arg(long, value_name = "PIXELS")]
    lod: Option<f64>,
    /// With --bricked: give up waiting for bricks after this many seconds (default 600)
    #[arg(long, value_name = "SECONDS")]
    brick_timeout: Option<f64>,
    /// GPU methods: render the image (with --bricked: the settled view) N more times and print
    /// the median time (a warm rendering, its pipeline compiled)
    #[arg(long, value_name = "N")]
    repeat: Option<u32>,
}

impl BrickArgs {
    fn options(&self) -> anyhow::Result<voxview::gpu::bricked::BrickedOptions> {
        let mut o = voxview::gpu::bricked::BrickedOptions::default();
        if !self.bricked
            && (self.gpu_budget.is_some()
                || self.cpu_budget.is_some()
                || self.lod.is_some()
                || self.brick_timeout.is_some())
        {
            bail!("--gpu-budget, --cpu-budget, --lod and --brick-timeout go with --bricked");
        }
        if self.repeat.is_some_and(|n| n == 0 || n > 1000) {
            bail!("--repeat takes 1 … 1000 renderings");
        }
        for (name, v, dst) in [
            ("--gpu-budget", self.gpu_budget, &mut o.gpu_budget),
            ("--cpu-budget", self.cpu_budget, &mut o.cpu_budget),
        ] {
            if let Some(mib) = v {
                if mib == 0 || mib > 1 << 24 {
                    bail!("{name} {mib} is not a size in MiB between 1 and 16777216");
                }
                *dst = mib << 20;
            }
        }
        if let Some(l) = self.lod {
            if !(l.is_finite() && (0.0..=64.0).contains(&l)) {
                bail!("--lod {l} is not a number of pixels from 0 to 64");
            }
            o.lod_pixels = l;
        }
        if let Some(t) = self.brick_timeout
            && !(t.is_finite() && t > 0.0)
        {
            bail!("--brick-timeout {t} is not a positive number of seconds");
        }
        Ok(o)
    }
}

/// Time `n` more runs of `f` and print the median, min and max.
fn warm_median(
    n: u32,
    what: &str,
    mut f: impl FnMut() -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let mut ms = Vec::with_capacity(n as usize);
    for _ in 0..n {
        let t = Instant::now();
        f()?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    ms.sort_by(f64::total_cmp);
    eprintln!(
        "warm rendering {what}: median {:.1} ms (min {:.1}, max {:.1}, {n} runs)",
        ms[ms.len() / 2],
        ms[0],
        ms[ms.len() - 1]
    );
    Ok(())
}

/// `render --bricked`: the store streamed into a brick pool until the view is complete.
fn render_bricked(args: &RenderArgs, size: (u32, u32)) -> anyhow::Result<(Vec<u8>, Vec<[f32; 4]>)> {
    use voxview::gpu::bricked::BrickedScene;
    use voxview::volume::io::zarr;
    let opts = args.bricks.options()?;
    let path = std::path::Path::new(&args.volume);
    if !(zarr::is_url(&args.volume) || zarr::applies(path)) {
        bail!(
            "--bricked renders OME-Zarr stores (a .zarr folder or an http:// address); '{}' is not one (voxview convert makes one)",
            args.volume
        );
    }
    let load = args.layout.options().map_err(anyhow::Error::msg)?;
    if load.level.is_some() {
        bail!("--level picks one level to load whole; --bricked uses every level");
    }
    let store = zarr::scan(path)?;
    // The settings are made as for a loaded volume, from the coarsest level (its histogram for
    // the default transfer function).
    let coarsest = store.levels.len().min(voxview::bricking::MAX_LEVELS) - 1;
    let proxy = zarr::load_level(&store, coarsest, &load)?;
    let (settings, camera, method) = settings_from(args, &proxy)?;
    let ctx = GpuContext::headless()?;
    let t0 = Instant::now();
    let mut scene = BrickedScene::open(&ctx, store, opts).map_err(anyhow::Error::msg)?;
    for n in &scene.notes {
        eprintln!("{}: {n}", args.volume);
    }
    let request = RenderRequest {
        options: MethodOptions {
            skip: !args.no_skip,
            ..MethodOptions::default()
        },
        ..RenderRequest::new(method, settings, camera, size)
    };
    let timeout = Duration::from_secs_f64(args.bricks.brick_timeout.unwrap_or(600.0));
    // Stream; render once when the whole view is drawn at some level (the first image) and
    // once when every brick is resident (full detail).
    let mut first: Option<f64> = None;
    let mut draw_ms;
    let img = loop {
        scene.prepare(&request).map_err(anyhow::Error::msg)?;
        let complete = scene.stats.settled() || t0.elapsed() >= timeout;
        if complete || (first.is_none() && scene.stats.coarse_complete) {
            let t = Instant::now();
            let (tex, size) = scene.draw(&request).map_err(anyhow::Error::msg)?;
            let img = voxview::gpu::image::GpuImage::read(&ctx, &tex, size);
            draw_ms = t.elapsed().as_secs_f64() * 1e3;
            first.get_or_insert(t0.elapsed().as_secs_f64());
            if complete {
                break img;
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let complete = scene.stats.complete();
    let total = t0.elapsed().as_secs_f64();
    if let Some(n) = args.bricks.repeat {
        warm_median(n, "of the settled view", || {
            scene
                .draw(&request)
                .map(|(tex, size)| {
                    let _ = voxview::gpu::image::GpuImage::read(&ctx, &tex, size);
                })
                .map_err(anyhow::Error::msg)
        })?;
    }
    let st = &scene.stats;
    let mib = |b: u64| b as f64 / f64::from(1u32 << 20);
    eprintln!(
        "bricked: {} levels, pool of {} slots ({:.0} MiB GPU budget, {:.0} MiB CPU budget)",
        scene.grid.levels.len(),
        scene.capacity(),
        mib(opts.gpu_budget),
        mib(opts.cpu_budget)
    );
    eprintln!(
        "bricks: {} wanted, {} resident, {} failed, {} empty (never read), {} over the GPU budget; {} uploads, {} evictions",
        st.wanted, st.resident, st.failed, st.empty, st.over_budget, st.uploads, st.evictions
    );
    if st.step_factor > 1.0 {
        eprintln!(
            "step: {} voxels of the finest level the view wants ({} finest-level voxels)",
            request.settings.step,
            request.settings.step * st.step_factor
        );
    }
    eprintln!(
        "first image (the view drawn at some level) {}, {} {total:.2} s; the last rendering took {draw_ms:.0} ms",
        first.map_or("never".to_string(), |t| format!("{t:.2} s")),
        if complete {
            "full detail"
        } else if st.settled() {
            "full detail not reached (bricks over the GPU budget drawn from coarser levels), settled in"
        } else {
            "full detail not reached (--brick-timeout) in"
        },
    );
    eprintln!(
        "memory high-water: GPU {:.1} MiB (pool, page tables), decoded bricks {:.1} MiB, process RSS {}",
        mib(st.gpu_high_water),
        mib(st.cpu_high_water),
        peak_memory_mib().map_or("unknown".into(), |m| format!("{m} MiB"))
    );
    if let Some(e) = &st.first_error {
        eprintln!(
            "warning: {} brick(s) could not be read; first: {e}",
            st.failed
        );
    }
    Ok((img.to_rgba8(), img.pixels))
}

/// Clip planes, caps, gradient opacity and the 2D transfer function, for `render` and `bench`.
#[derive(Debug, clap::Args)]
struct ClipArgs {
    /// Gradient opacity G:F,G:F,…: the factor F (0…1) on each sample's opacity at gradient
    /// magnitude G (data units per mm), linear between, constant beyond (up to 8 points; "off"
    /// for none; replaces the preset's)
    #[arg(long, value_name = "G:F,...")]
    gradient_opacity: Option<String>,
    /// A clip plane NX,NY,NZ,D keeping the side where n·p ≤ d, p in millimetres from the
    /// volume's centre along its axes (repeat for up to six; replaces the preset's planes)
    #[arg(long = "clip", value_name = "NX,NY,NZ,D", allow_hyphen_values = true)]
    planes: Vec<String>,
    /// Cap the cut faces of the clip planes (the cut shows the values there through the TF and
    /// the innermost iso layer)
    #[arg(long)]
    cap: bool,
    /// A 2D transfer function widget SHAPE:A,B,C,D:G0,G1:R,G,B:ALPHA — trapezoid or triangle,
    /// value corners A ≤ B ≤ C ≤ D, gradient range G0 … G1 (data units per mm), colour 0…1 and
    /// peak opacity per voxel (repeat for up to 16; replaces the preset's widgets; "off" for none)
    #[arg(
        long = "widget",
        value_name = "SHAPE:A,B,C,D:G0,G1:R,G,B:ALPHA",
        allow_hyphen_values = true
    )]
    widgets: Vec<String>,
    /// Top of the 2D transfer function's gradient axis (data units per mm; higher gradients are
    /// classified as there; default: the preset's; needed with --widget otherwise)
    #[arg(long, value_name = "G")]
    gradient_max: Option<f64>,
}

impl ClipArgs {
    /// The planes and the cap switch applied to settings; a bad plane is an error naming it.
    fn apply(&self, s: &mut RenderSettings) -> anyhow::Result<()> {
        if !self.planes.is_empty() {
            s.clip.planes = self
                .planes
                .iter()
                .map(|p| ClipPlane::parse(p).map_err(|m| anyhow::anyhow!("--clip: {m}")))
                .collect::<anyhow::Result<_>>()?;
        }
        if self.cap {
            s.clip.cap = true;
        }
        if let Some(g) = &self.gradient_opacity {
            s.gradient_opacity = parse_gradient_opacity(g)
                .map_err(|m| anyhow::anyhow!("--gradient-opacity '{g}': {m}"))?;
        }
        if self.widgets.iter().any(|w| w.trim() == "off") {
            if self.widgets.len() > 1 {
                bail!("--widget off cannot be given with other widgets");
            }
            s.tf2d.widgets.clear();
        } else if !self.widgets.is_empty() {
            s.tf2d.widgets = self
                .widgets
                .iter()
                .map(|w| parse_widget(w).map_err(|m| anyhow::anyhow!("--widget '{w}': {m}")))
                .collect::<anyhow::Result<_>>()?;
        }
        if let Some(g) = self.gradient_max {
            s.tf2d.gradient_max = g;
        }
        if !s.tf2d.is_off() && s.tf2d.gradient_max == 0.0 {
            bail!(
                "--widget needs --gradient-max (the top of the gradient axis, data units per mm)"
            );
        }
        s.tf2d
            .validate()
            .map_err(|m| anyhow::anyhow!("2D transfer function: {m}"))?;
        s.clip
            .validate()
            .map_err(|m| anyhow::anyhow!("--clip: {m}"))
    }
}

/// `SHAPE:A,B,C,D:G0,G1:R,G,B:ALPHA`.
fn parse_widget(text: &str) -> Result<Widget, String> {
    let parts: Vec<&str> = text.split(':').collect();
    let [shape, value, gradient, color, alpha] = parts[..] else {
        return Err(format!(
            "has {} ':'-separated parts; it needs five, SHAPE:A,B,C,D:G0,G1:R,G,B:ALPHA",
            parts.len()
        ));
    };
    let shape = match shape.trim() {
        "trapezoid" => WidgetShape::Trapezoid,
        "triangle" => WidgetShape::Triangle,
        other => return Err(format!("shape '{other}' is not trapezoid or triangle")),
    };
    fn nums<const N: usize>(t: &str, what: &str) -> Result<[f64; N], String> {
        let v: Vec<f64> = t
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| format!("{what} '{t}' is not {N} numbers"))?;
        v.try_into()
            .map_err(|v: Vec<f64>| format!("{what} '{t}' has {} numbers, not {N}", v.len()))
    }
    let w = Widget {
        shape,
        value: nums::<4>(value, "value corners")?,
        gradient: nums::<2>(gradient, "gradient range")?,
        color: nums::<3>(color, "colour")?,
        alpha: nums::<1>(alpha, "opacity")?[0],
    };
    w.validate()?;
    Ok(w)
}

/// `G:F,G:F,…` or `off`.
fn parse_gradient_opacity(text: &str) -> Result<GradientOpacity, String> {
    if text.trim() == "off" {
        return Ok(GradientOpacity::default());
    }
    let points = text
        .split(',')
        .map(|pair| {
            let (g, f) = pair
                .split_once(':')
                .ok_or_else(|| format!("'{pair}' is not GRADIENT:FACTOR"))?;
            let num = |t: &str| {
                t.trim()
                    .parse::<f64>()
                    .map_err(|_| format!("'{t}' is not a number"))
            };
            Ok(GradientPoint {
                gradient: num(g)?,
                factor: num(f)?,
            })
        })
        .collect::<Result<Vec<_>, String>>()?;
    GradientOpacity::new(points)
}

#[derive(Debug, clap::Args)]
struct BenchArgs {
    /// Volume files or phantom addresses (repeat for several)
    #[arg(long = "volume", required = true)]
    volumes: Vec<String>,
    #[command(flatten)]
    layout: LayoutArgs,
    /// A preset for every volume (default: the shipped preset made for it, else the histogram TF)
    #[arg(long)]
    preset: Option<PathBuf>,
    /// Comma-separated: raycast, slice-view, slice-object
    #[arg(long, default_value = "raycast,slice-view,slice-object")]
    methods: String,
    /// Comma-separated steps in voxels
    #[arg(long, default_value = "2,1,0.5,0.25")]
    steps: String,
    /// Comma-separated sample positions: start (first order), mid (second order)
    #[arg(long, default_value = "mid")]
    sample_at: String,
    /// Comma-separated classifications: post (each segment at its sample), pre (pre-integrated
    /// segments, sampled at their ends)
    #[arg(long, default_value = "post")]
    classification: String,
    /// Comma-separated segment lengths: fixed, adaptive, refined (each where it applies: ray
    /// casting, midpoint samples, post-classified compositing, adaptive with the 1D
    /// classification, refined with no iso layers; other combinations are not run)
    #[arg(long, default_value = "fixed")]
    sampling: String,
    /// Comma-separated gradient sources (shaded presets): on-the-fly, precomputed (default: the
    /// preset's)
    #[arg(long)]
    gradients: Option<String>,
    /// Comma-separated: on, off — each against a reference with that shading, and
    /// shading.md comparing the two (default: the preset's)
    #[arg(long)]
    shading: Option<String>,
    /// Instead of --steps: 0.01 and 0.001 of each volume's longest side, and table51.md in the
    /// shape of the thesis's Table 5.1
    #[arg(long)]
    table_5_1: bool,
    /// Image size WxH
    #[arg(long, default_value = "256x256")]
    size: String,
    /// Crop box X0,X1,Y0,Y1,Z0,Z1 (fractions 0 … 1 of each volume axis) for every volume
    /// (default: the preset's, else the whole box)
    #[arg(long, value_name = "X0,X1,Y0,Y1,Z0,Z1")]
    crop: Option<String>,
    #[command(flatten)]
    clip: ClipArgs,
    /// Timed rounds: each renders every configuration once, after one untimed rendering of each
    #[arg(long, default_value_t = 3)]
    runs: usize,
    /// Output folder for bench.csv, bench.md and the plots
    #[arg(long)]
    out: PathBuf,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Info { volume, json }) => info(&volume, json),
        Some(Command::Convert {
            volume,
            out,
            chunk,
            levels,
        }) => convert(&volume, &out, chunk, levels),
        Some(Command::Render(args)) => render(&args),
        Some(Command::Bench(args)) => bench(&args),
        Some(Command::Compare { a, b, diff }) => compare(&a, &b, diff.as_deref()),
        Some(Command::Presets { volume, dir }) => presets(&volume, &dir),
        Some(Command::Import {
            file,
            name,
            onto,
            out,
        }) => import(&file, name.as_deref(), onto.as_deref(), out.as_deref()),
        None => workstation(cli.open),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn parse_layer(s: &str) -> anyhow::Result<IsoLayer> {
    let mut parts = s.split(':');
    let value: f64 = parts
        .next()
        .and_then(|v| v.parse().ok())
        .filter(|v: &f64| v.is_finite())
        .with_context(|| format!("--iso '{s}': the value is not a number"))?;
    let color = match parts.next() {
        None => [0.9, 0.85, 0.75],
        Some(c) => {
            let v: Vec<f64> = c
                .split(',')
                .map(str::parse)
                .collect::<Result<_, _>>()
                .ok()
                .filter(|v: &Vec<f64>| v.len() == 3 && v.iter().all(|x| (0.0..=1.0).contains(x)))
                .with_context(|| format!("--iso '{s}': colour must be R,G,B in 0…1"))?;
            [v[0], v[1], v[2]]
        }
    };
    let opacity = match parts.next() {
        None => 1.0,
        Some(o) => o
            .parse()
            .ok()
            .filter(|o: &f64| (0.0..=1.0).contains(o))
            .with_context(|| format!("--iso '{s}': opacity must be in 0…1"))?,
    };
    if parts.next().is_some() {
        bail!("--iso '{s}': expected VALUE[:R,G,B[:OPACITY]]");
    }
    Ok(IsoLayer {
        value,
        color,
        opacity,
    })
}

/// The settings, camera and method of a render: the preset's (or the defaults), then the options
/// given on the command line.
fn workstation(args: OpenArgs) -> anyhow::Result<()> {
    let mut launch = voxview::ui::Launch::new(args.volume.clone());
    launch.load = args.layout.options().map_err(anyhow::Error::msg)?;
    if let Some(p) = &args.preset {
        // Checked before the window opens: a bad preset is an error, not a surprise.
        Preset::load(p)?;
        launch.preset = Some(p.clone());
    }
    if let Some(s) = &args.window_size {
        let (w, h) = parse_size(s).map_err(anyhow::Error::msg)?;
        launch.window_size = Some([w as f32, h as f32]);
    }
    launch.screenshot_dir = args.screenshot_dir.clone();
    launch.recent_file = recent_file();
    launch.session_file = voxview::ui::default_session_path();
    if let Some(dir) = args.screenshots {
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("--screenshots {}: cannot create it", dir.display()))?;
        launch.automation = Some(voxview::ui::Automation::Screenshots { dir });
        launch.recent_file = None;
        launch.session_file = None;
    }
    if let Some(frames) = args.ui_bench {
        if frames < 5 {
            bail!("--ui-bench {frames}: at least 5 frames per phase");
        }
        let target = parse_size(&args.bench_image).map_err(anyhow::Error::msg)?;
        launch.automation = Some(voxview::ui::Automation::Bench {
            frames,
            out: args.bench_csv.clone(),
            target,
        });
        launch.recent_file = None;
        launch.session_file = None;
    }
    if let Some(resizes) = args.resize_stress {
        if launch.automation.is_some() {
            bail!("--resize-stress runs on its own: not with --screenshots or --ui-bench");
        }
        let dir = &args.screenshot_dir;
        std::fs::create_dir_all(dir)
            .with_context(|| format!("--screenshot-dir {}: cannot create it", dir.display()))?;
        launch.automation = Some(voxview::ui::Automation::ResizeStress {
            resizes,
            dir: args.screenshot_dir.clone(),
        });
        launch.recent_file = None;
        launch.session_file = None;
    }
    voxview::ui::run(launch)
}

/// `$XDG_CONFIG_HOME/voxview/recent.txt`, else `~/.config/voxview/recent.txt`.
fn recent_file() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CONFIG_HOME")
        .map(PathBuf::from)
        .filter(|p| p.is_absolute())
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))?;
    Some(base.join("voxview").join("recent.txt"))
}

fn settings_from(
    args: &RenderArgs,
    volume: &Volume,
) -> anyhow::Result<(RenderSettings, OrbitCamera, Method)> {
    let (mut s, mut camera, mut method) = match &args.preset {
        Some(path) => {
            let p = Preset::load(path)?;
            (p.settings(), p.camera(), p.method())
        }
        None => (
            RenderSettings::new(Classification::Lut(TransferFunction::from_histogram(
                volume.histogram(),
            ))),
            OrbitCamera::default(),
            Method::Raycast,
        ),
    };
    if let Some(tf) = &args.tf {
        s.classification = match tf.as_str() {
            "lut" => Classification::Lut(TransferFunction::from_histogram(volume.histogram())),
            "none" => Classification::Lut(TransferFunction::default()),
            "thesis-scaled" => Classification::ThesisScaled {
                color: [1.0, 0.9, 0.8, 0.1],
            },
            "thesis-graph" => Classification::ThesisGraph,
            "thesis-window" => Classification::ThesisWindow {
                color: [1.0, 0.9, 0.8, 0.3],
            },
            other => bail!(
                "--tf '{other}' is not lut, none, thesis-scaled, thesis-graph or thesis-window"
            ),
        };
    }
    if let Some(b) = &args.blend {
        s.blend = BlendMode::parse(b)
            .with_context(|| format!("--blend '{b}' is not composite, mip, minip or average"))?;
    }
    if !args.iso.is_empty() {
        s.layers = args
            .iso
            .iter()
            .map(|l| parse_layer(l))
            .collect::<anyhow::Result<Vec<_>>>()?;
    }
    if args.shade {
        s.shading.enabled = true;
    }
    if let Some(h) = args.gradient_step {
        s.shading.gradient_step = h;
    }
    if let Some(g) = args.gradients {
        s.shading.gradients = g;
    }
    if let Some(step) = args.step {
        s.step = step;
    }
    if let Some(at) = args.sample_at {
        s.sample_at = at;
    }
    if let Some(c) = args.classification {
        s.integration = c;
    }
    if let Some(m) = args.sampling {
        s.sampling = m;
    }
    if args.deterministic {
        s.jitter = false;
    }
    if args.no_early_termination {
        s.early_termination = false;
    }
    if let Some(c) = &args.crop {
        s.crop = Crop::parse(c).map_err(|m| anyhow::anyhow!("--crop: {m}"))?;
    }
    args.clip.apply(&mut s)?;
    if let Some(m) = args.method {
        method = m;
    }
    if let Some(a) = args.azimuth {
        camera.azimuth_deg = a;
    }
    if let Some(e) = args.elevation {
        camera.elevation_deg = e;
    }
    if let Some(d) = args.distance {
        camera.distance = d;
    }
    if args.ortho {
        camera.orthographic = true;
    }
    s.validate().map_err(anyhow::Error::msg)?;
    camera.validate().map_err(anyhow::Error::msg)?;
    Ok((s, camera, method))
}

fn render(args: &RenderArgs) -> anyhow::Result<()> {
    let size = parse_size(&args.size).map_err(anyhow::Error::msg)?;
    let exr = voxview::metrics::is_exr(&args.out);
    if !exr
        && args
            .out
            .extension()
            .is_none_or(|e| !e.eq_ignore_ascii_case("png"))
    {
        bail!(
            "--out '{}' must name a .png (8-bit) or .exr (32-bit float) file",
            args.out.display()
        );
    }
    if args.bricks.bricked {
        if args.save_preset.is_some() {
            bail!("--save-preset is not available with --bricked");
        }
        let t0 = Instant::now();
        let (rgba, pixels) = render_bricked(args, size)?;
        write_image(&args.out, exr, size, rgba, pixels)?;
        eprintln!(
            "{}: {}×{} in {:.0} ms",
            args.out.display(),
            size.0,
            size.1,
            t0.elapsed().as_secs_f64() * 1e3
        );
        return Ok(());
    }
    args.bricks.options()?;
    let volume = args.layout.load(&args.volume)?;
    let (settings, camera, method) = settings_from(args, &volume)?;
    if method == Method::Reference && args.bricks.repeat.is_some() {
        bail!("--repeat times the GPU methods; the reference prints its time once");
    }
    let geometry = BoxGeometry::of(&volume);
    let mut options = MethodOptions {
        skip: !args.no_skip,
        correct_path: args.correct_path,
        ..MethodOptions::default()
    };
    if method == Method::SliceSingle {
        let normal = match args.slice_axis.as_str() {
            "x" => [1.0, 0.0, 0.0],
            "y" => [0.0, 1.0, 0.0],
            "z" => [0.0, 0.0, 1.0],
            "diagonal" => [1.0, 1.0, 1.0],
            a => bail!("--slice-axis '{a}' is not x, y, z or diagonal"),
        };
        if !(-1.0..=1.0).contains(&args.slice_position) {
            bail!("--slice-position {} is not in −1 … 1", args.slice_position);
        }
        let n = glam::DVec3::from_array(normal).normalize();
        let reach = geometry.half.dot(n.abs());
        options.plane = Plane {
            normal,
            offset: args.slice_position * reach,
        };
    }
    let t0 = Instant::now();
    // Linear RGBA composited over the background: 8-bit for a PNG (from the f64 reference
    // directly), float for an EXR.
    let (rgba, pixels): (Vec<u8>, Vec<[f32; 4]>) = if method == Method::Reference {
        let scene = Scene {
            geometry,
            range: volume.range(),
            settings: &settings,
            camera: &camera,
        };
        let bar = progress_bar(u64::from(size.0) * u64::from(size.1), "reference", "px");
        let img =
            cpu::render_with_progress(&Trilinear::new(&volume), &scene, size.0, size.1, &|done| {
                bar.set_position(done)
            });
        bar.finish_and_clear();
        let pixels = img.pixels.iter().map(|p| p.map(|c| c as f32)).collect();
        (img.to_rgba8(), pixels)
    } else {
        let ctx = GpuContext::headless()?;
        let mut scene = VolumeScene::new(&ctx, &volume).map_err(anyhow::Error::msg)?;
        let request = RenderRequest {
            options,
            ..RenderRequest::new(method, settings.clone(), camera, size)
        };
        let img = scene.render_image(&request).map_err(anyhow::Error::msg)?;
        if let Some(n) = args.bricks.repeat {
            warm_median(n, "of the image", || {
                scene
                    .render_image(&request)
                    .map(|_| ())
                    .map_err(anyhow::Error::msg)
            })?;
        }
        (img.to_rgba8(), img.pixels)
    };
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    write_image(&args.out, exr, size, rgba, pixels)?;
    eprintln!(
        "{}: {}×{} in {ms:.0} ms",
        args.out.display(),
        size.0,
        size.1
    );
    if let Some(path) = &args.save_preset {
        let name = path.file_stem().map_or_else(
            || "preset".to_string(),
            |s| s.to_string_lossy().into_owned(),
        );
        // The workstation's document writes the file, so both save the same state.
        let mut doc = Document::new(std::sync::Arc::new(volume), 0, args.volume.clone(), &[]);
        doc.settings = settings;
        doc.camera = camera;
        // A preset names no single slice: it keeps the volume rendering.
        doc.method = if method == Method::SliceSingle {
            Method::Raycast
        } else {
            method
        };
        doc.to_preset(&name)
            .save(path)
            .with_context(|| format!("cannot save the preset {}", path.display()))?;
    }
    Ok(())
}

/// Write a rendering, composited over the background, opaque: 8-bit PNG or float EXR.
fn write_image(
    out: &std::path::Path,
    exr: bool,
    size: (u32, u32),
    mut rgba: Vec<u8>,
    mut pixels: Vec<[f32; 4]>,
) -> anyhow::Result<()> {
    if exr {
        pixels.iter_mut().for_each(|p| p[3] = 1.0);
        voxview::metrics::write_exr(out, size.0, size.1, &pixels)
    } else {
        rgba.iter_mut().skip(3).step_by(4).for_each(|a| *a = 255);
        voxview::metrics::write_png(out, size.0, size.1, &rgba)
    }
    .map_err(anyhow::Error::msg)
}

/// The preset for a volume: the one given, else the first shipped preset made for it.
fn preset_for(given: Option<&std::path::Path>, volume: &Volume) -> anyhow::Result<Option<Preset>> {
    if let Some(p) = given {
        return Ok(Some(Preset::load(p)?));
    }
    let files = preset::find_files(std::path::Path::new("presets")).unwrap_or_default();
    let fp = std::cell::OnceCell::new();
    Ok(files.iter().filter_map(|f| Preset::load(f).ok()).find(|p| {
        p.matches(volume, || {
            fp.get_or_init(|| preset::fingerprint(volume)).clone()
        })
    }))
}

fn bench(args: &BenchArgs) -> anyhow::Result<()> {
    use voxview::bench::{self, Job};
    let size = parse_size(&args.size).map_err(anyhow::Error::msg)?;
    let methods = args
        .methods
        .split(',')
        .map(|m| {
            Method::parse(m.trim())
                .filter(|m| Method::VOLUME_GPU.contains(m))
                .with_context(|| {
                    format!(
                        "--methods: '{m}' is not {}",
                        Method::names(&Method::VOLUME_GPU)
                    )
                })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let steps: Vec<f64> = args
        .steps
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v > 0.0)
                .with_context(|| format!("--steps: '{s}' is not a positive number"))
        })
        .collect::<anyhow::Result<_>>()?;
    let sample_at: Vec<SampleAt> = args
        .sample_at
        .split(',')
        .map(|s| {
            SampleAt::parse(s.trim())
                .with_context(|| format!("--sample-at: '{s}' is not start or mid"))
        })
        .collect::<anyhow::Result<_>>()?;
    let classification: Vec<Integration> = args
        .classification
        .split(',')
        .map(|s| {
            Integration::parse(s.trim())
                .with_context(|| format!("--classification: '{s}' is not post or pre"))
        })
        .collect::<anyhow::Result<_>>()?;
    let sampling: Vec<Sampling> = args
        .sampling
        .split(',')
        .map(|s| {
            Sampling::parse(s.trim())
                .with_context(|| format!("--sampling: '{s}' is not fixed, adaptive or refined"))
        })
        .collect::<anyhow::Result<_>>()?;
    let gradients: Option<Vec<Gradients>> = args
        .gradients
        .as_deref()
        .map(|list| {
            list.split(',')
                .map(|g| {
                    Gradients::parse(g.trim()).with_context(|| {
                        format!("--gradients: '{g}' is not on-the-fly or precomputed")
                    })
                })
                .collect::<anyhow::Result<_>>()
        })
        .transpose()?;
    let shading: Option<Vec<bool>> = args
        .shading
        .as_deref()
        .map(|list| {
            let mut out: Vec<bool> = Vec::new();
            for v in list.split(',') {
                let on = match v.trim() {
                    "on" => true,
                    "off" => false,
                    _ => bail!("--shading: '{v}' is not on or off"),
                };
                if !out.contains(&on) {
                    out.push(on);
                }
            }
            Ok(out)
        })
        .transpose()?;
    if args.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let crop = args
        .crop
        .as_deref()
        .map(Crop::parse)
        .transpose()
        .map_err(|m| anyhow::anyhow!("--crop: {m}"))?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let ctx = GpuContext::headless()?;
    let mut all = Vec::new();
    let mut table = String::from(
        "| volume | view-aligned 0.01 | view-aligned 0.001 | object-aligned 0.01 | object-aligned 0.001 | ray casting 0.01 | ray casting 0.001 |\n|---|---|---|---|---|---|---|\n",
    );
    for source in &args.volumes {
        let volume = args.layout.load(source)?;
        let p = preset_for(args.preset.as_deref(), &volume)?;
        let (mut settings, camera) = match &p {
            Some(p) => (p.settings(), p.camera()),
            None => (
                RenderSettings::new(Classification::Lut(TransferFunction::from_histogram(
                    volume.histogram(),
                ))),
                OrbitCamera::default(),
            ),
        };
        if let Some(c) = crop {
            settings.crop = c;
        }
        args.clip.apply(&mut settings)?;
        if !settings.tf2d.is_off() && classification.contains(&Integration::Pre) {
            bail!(
                "--classification pre takes a 1D transfer function; with a 2D transfer function segments are post-classified"
            );
        }
        let geo = BoxGeometry::of(&volume);
        let steps = if args.table_5_1 {
            let longest = 2.0 * geo.half.max_element();
            vec![0.01 * longest / geo.voxel(), 0.001 * longest / geo.voxel()]
        } else {
            steps.clone()
        };
        let job = Job {
            name: &volume.name,
            volume: &volume,
            settings: &settings,
            camera: &camera,
        };
        let bar = progress_bar(0, "", "runs");
        let mut progress = |done: usize, total: usize, label: &str| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
            bar.set_message(label.to_string());
        };
        let preset_gradients = [settings.shading.gradients];
        let preset_shading = [settings.shading.enabled];
        let axes = bench::Axes {
            methods: &methods,
            sample_at: &sample_at,
            classification: &classification,
            sampling: &sampling,
            gradients: gradients.as_deref().unwrap_or(&preset_gradients),
            shading: shading.as_deref().unwrap_or(&preset_shading),
            steps: &steps,
        };
        let never = std::sync::atomic::AtomicBool::new(false);
        let rows = bench::run(&ctx, &job, &axes, size, args.runs, &mut progress, &never)
            .map_err(anyhow::Error::msg)?;
        bar.finish_and_clear();
        let stem: String = volume
            .name
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        // One plot per shading (each against its own reference).
        for shaded in [true, false] {
            let of: Vec<bench::Row> = rows
                .iter()
                .filter(|r| r.shaded == shaded)
                .cloned()
                .collect();
            if of.is_empty() {
                continue;
            }
            let (title, file) = if of.len() == rows.len() {
                (String::new(), String::new())
            } else if shaded {
                (", shaded".to_string(), "_shaded".to_string())
            } else {
                (", unshaded".to_string(), "_unshaded".to_string())
            };
            bench::plot(
                &of,
                &format!("{}{title}: time against error", volume.name),
                &args.out.join(format!("time_vs_error_{stem}{file}.png")),
            )
            .map_err(anyhow::Error::msg)?;
        }
        if args.table_5_1 {
            let fps = |m: Method, k: usize| {
                rows.iter()
                    .filter(|r| {
                        r.method == m
                            && r.sample_at == sample_at[0]
                            && r.integration == classification[0]
                            && r.shaded == axes.shading[0]
                            && r.gradients == axes.gradients[0]
                            && r.sampling == Sampling::Fixed
                    })
                    .nth(k)
                    .map_or_else(|| "–".to_string(), |r| format!("{:.1}", 1e3 / r.median_ms))
            };
            table += &format!(
                "| {} | {} | {} | {} | {} | {} | {} |\n",
                volume.name,
                fps(Method::SliceView, 0),
                fps(Method::SliceView, 1),
                fps(Method::SliceObject, 0),
                fps(Method::SliceObject, 1),
                fps(Method::Raycast, 0),
                fps(Method::Raycast, 1)
            );
        }
        all.extend(rows);
    }
    let write = |name: &str, text: &str| -> anyhow::Result<()> {
        let path = args.out.join(name);
        voxview::volume::io::write_atomic(&path, |w| w.write_all(text.as_bytes()))
            .with_context(|| format!("cannot write {}", path.display()))
    };
    write("bench.csv", &bench::csv(&all))?;
    write("bench.md", &bench::markdown(&all))?;
    write(
        "equal_error.md",
        &bench::equal_error(&all, &bench::ERROR_TARGETS),
    )?;
    if args.table_5_1 {
        write("table51.md", &table)?;
    }
    let cost = bench::shading_cost(&all);
    if !cost.is_empty() {
        write("shading.md", &cost)?;
    }
    print!("{}", bench::markdown(&all));
    print!("\n{}", bench::equal_error(&all, &bench::ERROR_TARGETS));
    if !cost.is_empty() {
        print!("\n{cost}");
    }
    eprintln!("written to {}", args.out.display());
    Ok(())
}

/// List the presets under `dir` (recursively), marking those made for the volume.
fn presets(args: &VolumeArgs, dir: &std::path::Path) -> anyhow::Result<()> {
    let volume = args.load()?;
    let files = preset::find_files(dir)?;
    let fp = std::cell::OnceCell::new();
    let mut matched = 0;
    for f in &files {
        match Preset::load(f) {
            Ok(p) => {
                if p.matches(&volume, || {
                    fp.get_or_init(|| preset::fingerprint(&volume)).clone()
                }) {
                    matched += 1;
                    println!("{}\t{}", f.display(), p.name);
                }
            }
            Err(e) => eprintln!("skipped: {e}"),
        }
    }
    eprintln!("{matched} of {} presets match {}", files.len(), volume.name);
    Ok(())
}

fn import(
    file: &std::path::Path,
    name: Option<&str>,
    onto: Option<&std::path::Path>,
    out: Option<&std::path::Path>,
) -> anyhow::Result<()> {
    use voxview::transfer::import;
    let text =
        std::fs::read_to_string(file).with_context(|| format!("cannot read {}", file.display()))?;
    let in_file = |e: String| anyhow::anyhow!("{}: {e}", file.display());
    let is_json = file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let preset = if is_json {
        let maps = import::paraview_colormaps(&text).map_err(in_file)?;
        let Some(name) = name else {
            for m in &maps {
                println!("{}", m.name);
            }
            return Ok(());
        };
        let map = maps
            .iter()
            .find(|m| m.name == name)
            .ok_or_else(|| in_file(format!("no colormap named '{name}'")))?;
        let onto =
            onto.context("--onto PRESET: the preset whose transfer function is recoloured")?;
        let mut p = Preset::load(onto)?;
        map.apply(&mut p).map_err(anyhow::Error::msg)?;
        p
    } else {
        let Some(name) = name else {
            for n in import::slicer_names(&text).map_err(in_file)? {
                println!("{n}");
            }
            return Ok(());
        };
        import::slicer_preset(&text, name).map_err(in_file)?
    };
    let out = out.context("--out FILE.toml: where to write the imported preset")?;
    preset
        .save(out)
        .with_context(|| format!("cannot write {}", out.display()))?;
    eprintln!("{}: written", out.display());
    Ok(())
}

fn compare(
    a: &std::path::Path,
    b: &std::path::Path,
    diff: Option<&std::path::Path>,
) -> anyhow::Result<()> {
    let m = voxview::metrics::compare_files(a, b).map_err(anyhow::Error::msg)?;
    println!("{m}");
    if let Some(d) = diff {
        let (w, h, pa) = voxview::metrics::read_float(a).map_err(anyhow::Error::msg)?;
        let (_, _, pb) = voxview::metrics::read_float(b).map_err(anyhow::Error::msg)?;
        let (pa, pb) = (
            voxview::metrics::quantize(&pa),
            voxview::metrics::quantize(&pb),
        );
        let img = voxview::metrics::abs_diff_rgba8(w, h, &pa, &pb, 8.0);
        voxview::metrics::write_png(d, w, h, &img).map_err(anyhow::Error::msg)?;
    }
    Ok(())
}

fn convert(
    args: &VolumeArgs,
    out: &std::path::Path,
    chunk: u32,
    levels: Option<usize>,
) -> anyhow::Result<()> {
    use voxview::volume::io::{den, metaimage, nifti, nrrd, qvis, raw, zarr};
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let ends = |e: &str| name.ends_with(e);
    let known = [
        ".zarr", ".nrrd", ".nii", ".nii.gz", ".mha", ".mhd", ".den", ".dat", ".raw",
    ];
    if !known.iter().any(|e| ends(e)) {
        anyhow::bail!(
            "{}: the extension picks the format; use one of {}",
            out.display(),
            known.join(" ")
        );
    }
    if levels == Some(0) {
        anyhow::bail!("--levels 0: a store has at least one level");
    }
    if out.exists() {
        anyhow::bail!(
            "{}: already exists; convert never overwrites",
            out.display()
        );
    }
    let opts = zarr::WriteOptions {
        chunk,
        max_levels: levels,
        ..zarr::WriteOptions::default()
    };
    // A phantom into OME-Zarr is computed chunk by chunk, never whole in memory (sides up to
    // the format limit).
    if let Some(spec) = args
        .volume
        .strip_prefix("phantom:")
        .filter(|_| ends(".zarr"))
    {
        let spec = voxview::volume::phantom::parse_spec_up_to(spec, voxview::volume::io::MAX_DIM)
            .map_err(anyhow::Error::msg)?;
        let t0 = Instant::now();
        let written =
            zarr::write_phantom(&spec, &args.volume, out, &opts).map_err(anyhow::Error::msg)?;
        print_written(out, &written, chunk, t0);
        return Ok(());
    }
    let v = args.load()?;
    let t0 = Instant::now();
    if ends(".zarr") {
        let written = zarr::write(&v, out, &opts).map_err(anyhow::Error::msg)?;
        print_written(out, &written, chunk, t0);
        return Ok(());
    }
    let result = if ends(".nrrd") {
        nrrd::save(&v, out, true)
    } else if ends(".nii") || ends(".nii.gz") {
        nifti::save(&v, out)
    } else if ends(".mha") || ends(".mhd") {
        metaimage::save(&v, out, true)
    } else if ends(".den") {
        den::save(&v, out)
    } else if ends(".dat") {
        qvis::save(&v, out)
    } else {
        raw::save(&v, out)
    };
    result.map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
    println!(
        "{}: written in {:.0} ms",
        out.display(),
        t0.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}

fn print_written(
    out: &std::path::Path,
    written: &voxview::volume::io::zarr::Written,
    chunk: u32,
    t0: Instant,
) {
    let n = written.levels.len();
    println!(
        "{}: OME-Zarr 0.5, {n} level{}, {chunk}³ chunks, zstd, in {:.1} s{}",
        out.display(),
        if n == 1 { "" } else { "s" },
        t0.elapsed().as_secs_f64(),
        peak_memory_mib().map_or_else(String::new, |m| format!(", peak memory {m} MiB"))
    );
    for (i, (d, stored)) in written.levels.iter().enumerate() {
        println!(
            "  level {i}: {}×{}×{}, {stored} chunks stored",
            d[0], d[1], d[2]
        );
    }
}

/// The process's peak resident memory (Linux: VmHWM), in MiB.
fn peak_memory_mib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib.div_ceil(1024))
}

fn info(args: &VolumeArgs, json: bool) -> anyhow::Result<()> {
    let path = std::path::Path::new(&args.volume);
    let zarr = args.layout.dims.is_none() && voxview::volume::io::zarr::applies(path);
    let mut store_json = None;
    if zarr {
        let store = voxview::volume::io::zarr::scan(path)?;
        if json {
            store_json = Some(zarr_json(&store));
        } else {
            print!("{}", zarr_text(&args.volume, &store));
        }
    }
    // A DICOM folder with several series and none chosen: list them.
    if !zarr
        && args.layout.series.is_none()
        && !args.volume.starts_with("phantom:")
        && path.exists()
    {
        let is_dicom = args.layout.dims.is_none() && voxview::volume::io::dicom::applies(path);
        if is_dicom {
            let scan = voxview::volume::io::dicom::scan(path)?;
            if scan.series.len() != 1 {
                if json {
                    println!("{}", serde_json::to_string_pretty(&series_json(&scan))?);
                } else {
                    print!("{}", series_text(&args.volume, &scan));
                }
                return Ok(());
            }
        }
    }
    let t0 = Instant::now();
    let v = args.load()?;
    let load_ms = t0.elapsed().as_secs_f64() * 1e3;
    if json {
        let mut j = info_json(&v, load_ms);
        if let Some(s) = store_json {
            j["zarr"] = s;
        }
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        print!("{}", info_text(&v, load_ms));
    }
    Ok(())
}

/// An OME-Zarr store's axes and levels, as a table.
fn zarr_text(source: &str, store: &voxview::volume::io::zarr::Store) -> String {
    let axes: Vec<String> = store
        .axes
        .iter()
        .map(|a| match &a.unit {
            Some(u) => format!("{} ({u})", a.name),
            None => a.name.clone(),
        })
        .collect();
    let mut out = format!(
        "{source}: {} on Zarr v{}{}, axes {}{}\n",
        store
            .ome_version
            .as_deref()
            .map_or_else(|| "a plain array".to_owned(), |v| format!("OME-Zarr {v}")),
        store.zarr_format,
        store
            .name
            .as_deref()
            .map_or_else(String::new, |n| format!(" '{n}'")),
        axes.join(", "),
        if store.voxview_placement {
            ", voxview's placement"
        } else {
            ""
        }
    );
    out += "  level  dims (x×y×z)       chunk (x×y×z)  type     scale (x, y, z)                MiB     codecs\n";
    let [z, y, x] = store.spatial;
    for (i, l) in store.levels.iter().enumerate() {
        let d = store.dims(i);
        out += &format!(
            "  {:<6} {:<18} {:<14} {:<8} {:<30} {:<7} {}{}\n",
            i,
            format!("{}×{}×{}", d[0], d[1], d[2]),
            format!("{}×{}×{}", l.chunks[x], l.chunks[y], l.chunks[z]),
            l.dtype,
            format!("{:.6}, {:.6}, {:.6}", l.scale[x], l.scale[y], l.scale[z]),
            l.volume_bytes(store.spatial).div_ceil(1 << 20),
            l.codecs.join(" "),
            if l.has_ranges { ", chunk ranges" } else { "" }
        );
    }
    for (kind, flag) in [
        (voxview::volume::io::zarr::AxisKind::Time, "--timepoint"),
        (voxview::volume::io::zarr::AxisKind::Channel, "--channel"),
    ] {
        if store.axis_of(kind).is_some() {
            out += &format!(
                "  {} {kind:?} values; {flag} picks one\n",
                store.count_of(kind)
            );
        }
    }
    out
}

fn zarr_json(store: &voxview::volume::io::zarr::Store) -> serde_json::Value {
    let levels: Vec<serde_json::Value> = store
        .levels
        .iter()
        .enumerate()
        .map(|(i, l)| {
            serde_json::json!({
                "path": l.path,
                "dims": store.dims(i),
                "shape": l.shape,
                "chunks": l.chunks,
                "dtype": l.dtype,
                "scale": l.scale,
                "translation": l.translation,
                "codecs": l.codecs,
                "chunk_ranges": l.has_ranges,
            })
        })
        .collect();
    serde_json::json!({
        "zarr_format": store.zarr_format,
        "ome_version": store.ome_version,
        "name": store.name,
        "axes": store.axes.iter().map(|a| serde_json::json!({"name": a.name, "kind": format!("{:?}", a.kind).to_lowercase(), "unit": a.unit})).collect::<Vec<_>>(),
        "levels": levels,
        "voxview_placement": store.voxview_placement,
    })
}
/// The series of a DICOM folder, as a table.
fn series_text(source: &str, scan: &voxview::volume::io::dicom::Scan) -> String {
    let mut out = format!("{source}: {} DICOM series\n", scan.series.len());
    out += "  N  modality  slices  dims            spacing (mm)          description / Series Instance UID\n";
    for (i, s) in scan.series.iter().enumerate() {
        let [x, y, z] = s.dims();
        let spacing = match (s.pixel_spacing, s.slice_spacing) {
            (Some([a, b]), Some(c)) => format!("{a:.4} × {b:.4} × {c:.4}"),
            (Some([a, b]), None) => format!("{a:.4} × {b:.4} × ?"),
            _ => "not stated".into(),
        };
        out += &format!(
            "  {:<2} {:<9} {:<7} {:<15} {:<21} '{}' {}\n",
            i + 1,
            s.modality,
            s.slices,
            format!("{x}×{y}×{z}"),
            spacing,
            s.description,
            s.label()
        );
    }
    let ignored = scan.ignored_summary();
    if !ignored.is_empty() {
        out += &format!("  ({ignored})\n");
    }
    if scan.series.len() > 1 {
        out += "  choose one with --series N or --series UID\n";
    }
    out
}

fn series_json(scan: &voxview::volume::io::dicom::Scan) -> serde_json::Value {
    let series: Vec<serde_json::Value> = scan
        .series
        .iter()
        .enumerate()
        .map(|(i, s)| {
            serde_json::json!({
                "n": i + 1,
                "uid": s.uid,
                "part": s.part,
                "modality": s.modality,
                "description": s.description,
                "series_number": s.number,
                "files": s.files,
                "slices": s.slices,
                "dims": s.dims(),
                "pixel_spacing": s.pixel_spacing,
                "slice_spacing": s.slice_spacing,
            })
        })
        .collect();
    serde_json::json!({
        "series": series,
        "not_dicom": scan.not_dicom,
        "without_image": scan.without_image,
        "unreadable": scan.unreadable.len(),
    })
}

fn info_json(v: &Volume, load_ms: f64) -> serde_json::Value {
    let s = v.spacing();
    let m = v.world_from_voxel();
    let rows: Vec<[f64; 4]> = (0..4).map(|r| m.row(r).to_array()).collect();
    serde_json::json!({
        "name": v.name,
        "dims": v.dims(),
        "spacing": [s.x, s.y, s.z],
        "spacing_unit": v.placement().unit,
        "voxel_type": v.voxel_type(),
        "range": v.range(),
        "value_map": v.value_map(),
        "non_finite": v.non_finite_count(),
        "voxels": v.voxel_count(),
        "bytes": v.voxel_count() * v.voxel_type().size(),
        "world_from_voxel": rows,
        "histogram": v.histogram().summary(),
        "load_ms": load_ms,
        "fingerprint": preset::fingerprint(v),
        "display_window": v.display_window(),
        "note": v.note(),
        "patient_frame": v.placement().patient,
        "patient_from_voxel": v
            .patient_from_voxel()
            .map(|m| (0..4).map(|r| m.row(r).to_array()).collect::<Vec<_>>()),
    })
}

fn info_text(v: &Volume, load_ms: f64) -> String {
    let [x, y, z] = v.dims();
    let s = v.spacing();
    let e = v.extent();
    let h = v.histogram().summary();
    let [lo, hi] = v.range();
    let map = v.value_map();
    let mut out = format!("{}\n", v.name);
    out += &format!(
        "  dimensions   {x} × {y} × {z} ({} voxels)\n",
        v.voxel_count()
    );
    out += &format!(
        "  spacing      {} × {} × {}{}\n",
        s.x,
        s.y,
        s.z,
        v.placement().unit.suffix()
    );
    out += &format!("  extent       {:.3} × {:.3} × {:.3}\n", e.x, e.y, e.z);
    out += &match v.patient_from_voxel() {
        Some(m) => {
            let letter = |i: usize| voxview::inspect::patient_letter(m.col(i).truncate()).0;
            format!(
                "  patient      stored {}; voxel axes x, y, z point to {}, {}, {}\n",
                v.placement().patient.name(),
                letter(0),
                letter(1),
                letter(2)
            )
        }
        None => "  patient      not placed in a patient frame by the file\n".to_string(),
    };
    out += &format!("  voxel type   {}\n", v.voxel_type());
    if !map.is_identity() {
        out += &format!(
            "  value map    stored × {} + {}\n",
            map.slope, map.intercept
        );
    }
    out += &format!("  range        {lo} … {hi}\n");
    if let Some([c, w]) = v.display_window() {
        out += &format!("  window       centre {c}, width {w} (from the file)\n");
    }
    if v.non_finite_count() > 0 {
        out += &format!(
            "  non-finite   {} voxels (NaN/Inf, excluded from range and histogram)\n",
            v.non_finite_count()
        );
    }
    out += &format!(
        "  histogram    {} bins of {}; mean {:.4}, sd {:.4}; p1 {:.4}, median {:.4}, p99 {:.4}; mode {:.4}\n",
        h.bins, h.bin_width, h.mean, h.std_dev, h.p01, h.p50, h.p99, h.mode
    );
    out += &format!("  load time    {load_ms:.1} ms\n");
    out
}

/// A progress bar on stderr (rate and ETA), drawn only when stderr is a terminal.
fn progress_bar(len: u64, message: &str, unit: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    let template = format!(
        "{{msg}} [{{bar:30}}] {{human_pos}}/{{human_len}} {unit} · {{per_sec:0}} · ETA {{eta}}"
    );
    if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
        bar.set_style(style.progress_chars("#>."));
    }
    bar.set_message(message.to_string());
    bar
}
