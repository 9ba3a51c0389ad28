//! The `voxview` command line.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use clap::{Parser, Subcommand, ValueEnum};

use voxview::camera::OrbitCamera;
use voxview::cli::{LayoutArgs, VolumeArgs, parse_size};
use voxview::cpu::{self, Scene, Trilinear};
use voxview::gpu::GpuContext;
use voxview::gpu::raycast::Raycaster;
use voxview::gpu::texture::VolumeTexture;
use voxview::render::{BlendMode, BoxGeometry, RenderSettings, Shading};
use voxview::transfer::{Classification, IsoLayer, TransferFunction};
use voxview::volume::Volume;

#[derive(Debug, Parser)]
#[command(
    name = "voxview",
    version,
    about = "Direct volume rendering of medical and scientific scans"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Method {
    /// Single-pass GPU ray casting
    Raycast,
    /// The f64 CPU reference renderer (trilinear sampling)
    Reference,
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
    #[arg(long, value_enum, default_value = "raycast")]
    method: Method,
    /// Step between samples in voxels
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    step: f64,
    /// Image size WxH
    #[arg(long, default_value = "512x512")]
    size: String,
    #[arg(long, default_value_t = -90.0, allow_negative_numbers = true)]
    azimuth: f64,
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
    elevation: f64,
    /// Camera distance in bounding radii of the volume
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
    distance: f64,
    /// Orthographic projection
    #[arg(long)]
    ortho: bool,
    /// No jitter (repeatable images for tests and comparisons)
    #[arg(long)]
    deterministic: bool,
    /// composite, mip, minip or average
    #[arg(long, default_value = "composite")]
    blend: String,
    /// Blinn–Phong shading
    #[arg(long)]
    shade: bool,
    /// Central-difference step in voxels
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    gradient_step: f64,
    /// Iso-surface layer VALUE[:R,G,B[:OPACITY]] in data units (up to four)
    #[arg(long = "iso", value_name = "LAYER")]
    iso: Vec<String>,
    /// Classification: lut (from the histogram), none (iso layers only), thesis-scaled,
    /// thesis-graph, thesis-window
    #[arg(long, default_value = "lut")]
    tf: String,
    /// Output PNG
    #[arg(long)]
    out: PathBuf,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Info { volume, json }) => info(&volume, json),
        Some(Command::Render(args)) => render(&args),
        Some(Command::Compare { a, b, diff }) => compare(&a, &b, diff.as_deref()),
        None => {
            use clap::CommandFactory;
            let _ = Cli::command().print_help();
            Ok(())
        }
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

fn settings_from(args: &RenderArgs, volume: &Volume) -> anyhow::Result<RenderSettings> {
    let classification = match args.tf.as_str() {
        "lut" => Classification::Lut(TransferFunction::from_histogram(volume.histogram())),
        "none" => Classification::Lut(TransferFunction::default()),
        "thesis-scaled" => Classification::ThesisScaled {
            color: [1.0, 0.9, 0.8, 0.1],
        },
        "thesis-graph" => Classification::ThesisGraph,
        "thesis-window" => Classification::ThesisWindow {
            color: [1.0, 0.9, 0.8, 0.3],
        },
        other => {
            bail!("--tf '{other}' is not lut, none, thesis-scaled, thesis-graph or thesis-window")
        }
    };
    let blend = BlendMode::parse(&args.blend).with_context(|| {
        format!(
            "--blend '{}' is not composite, mip, minip or average",
            args.blend
        )
    })?;
    let layers = args
        .iso
        .iter()
        .map(|s| parse_layer(s))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let s = RenderSettings {
        layers,
        shading: Shading {
            enabled: args.shade,
            gradient_step: args.gradient_step,
            ..Shading::default()
        },
        blend,
        step: args.step,
        jitter: !args.deterministic,
        ..RenderSettings::new(classification)
    };
    s.validate().map_err(anyhow::Error::msg)?;
    Ok(s)
}

fn render(args: &RenderArgs) -> anyhow::Result<()> {
    let size = parse_size(&args.size).map_err(anyhow::Error::msg)?;
    let camera = OrbitCamera {
        azimuth_deg: args.azimuth,
        elevation_deg: args.elevation,
        distance: args.distance,
        orthographic: args.ortho,
        ..OrbitCamera::default()
    };
    camera.validate().map_err(anyhow::Error::msg)?;
    if args
        .out
        .extension()
        .is_none_or(|e| !e.eq_ignore_ascii_case("png"))
    {
        bail!("--out '{}' must name a .png file", args.out.display());
    }
    let volume = args.layout.load(&args.volume)?;
    let settings = settings_from(args, &volume)?;
    let geometry = BoxGeometry::of(&volume);
    let t0 = Instant::now();
    let rgba = match args.method {
        Method::Reference => {
            let scene = Scene {
                geometry,
                range: volume.range(),
                settings: &settings,
                camera: &camera,
            };
            cpu::render(&Trilinear::new(&volume), &scene, size.0, size.1).to_rgba8()
        }
        Method::Raycast => {
            let ctx = GpuContext::headless()?;
            let tex = VolumeTexture::upload(&ctx, &volume).map_err(anyhow::Error::msg)?;
            let lut = Raycaster::lut(&ctx, &settings, volume.range());
            let rc = Raycaster::new(&ctx);
            rc.render(
                &ctx,
                &tex,
                &lut,
                &geometry,
                volume.range(),
                &camera,
                &settings,
                size,
            )
            .to_rgba8()
        }
    };
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    // The image is composited over the background: write it opaque.
    let mut rgba = rgba;
    rgba.iter_mut().skip(3).step_by(4).for_each(|a| *a = 255);
    voxview::metrics::write_png(&args.out, size.0, size.1, &rgba).map_err(anyhow::Error::msg)?;
    eprintln!(
        "{}: {}×{} in {ms:.0} ms",
        args.out.display(),
        size.0,
        size.1
    );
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
        let (w, h, pa) = voxview::metrics::read_png(a).map_err(anyhow::Error::msg)?;
        let (_, _, pb) = voxview::metrics::read_png(b).map_err(anyhow::Error::msg)?;
        let img = voxview::metrics::abs_diff_rgba8(w, h, &pa, &pb, 8.0);
        voxview::metrics::write_png(d, w, h, &img).map_err(anyhow::Error::msg)?;
    }
    Ok(())
}

fn info(args: &VolumeArgs, json: bool) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let v = args.load()?;
    let load_ms = t0.elapsed().as_secs_f64() * 1e3;
    if json {
        println!("{}", serde_json::to_string_pretty(&info_json(&v, load_ms))?);
    } else {
        print!("{}", info_text(&v, load_ms));
    }
    Ok(())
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
    out += &format!("  voxel type   {}\n", v.voxel_type());
    if !map.is_identity() {
        out += &format!(
            "  value map    stored × {} + {}\n",
            map.slope, map.intercept
        );
    }
    out += &format!("  range        {lo} … {hi}\n");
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
