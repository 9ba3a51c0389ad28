//! The `voxview` command line.

use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, Subcommand};

use voxview::cli::VolumeArgs;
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
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Info { volume, json }) => info(&volume, json),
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
