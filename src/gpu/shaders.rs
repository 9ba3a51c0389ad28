//! The WGSL sources: every file under `shaders/`, embedded at build time (`build.rs` walks the
//! folder: no hand-kept list), with `#include "file"` expanded once per file, and the constants
//! the shaders share with the Rust side written from the Rust constants as the virtual file
//! `generated/constants.wgsl`.

use crate::render::{ISO_REFINEMENTS, MID_JITTER_SPREAD, MIN_GRADIENT, TERMINATION_ALPHA};

// `SOURCES` (every file: path under `shaders/`, text) and `ENTRY_SHADERS`, written by build.rs.
include!(concat!(env!("OUT_DIR"), "/shaders.rs"));

/// The name under which [`constants`] is included.
pub const CONSTANTS: &str = "generated/constants.wgsl";

/// WGSL declarations of the constants both sides use, from their one Rust definition.
#[must_use]
pub fn constants() -> String {
    use crate::render::BlendMode;
    let f = |name: &str, v: f64| format!("const {name}: f32 = {:?};\n", v as f32);
    let u = |name: &str, v: u32| format!("const {name}: u32 = {v}u;\n");
    let mut out = String::from("// Written by src/gpu/shaders.rs from the Rust constants.\n");
    for (name, b) in [
        ("BLEND_COMPOSITE", BlendMode::Composite),
        ("BLEND_MAXIMUM", BlendMode::Maximum),
        ("BLEND_MINIMUM", BlendMode::Minimum),
        ("BLEND_AVERAGE", BlendMode::Average),
    ] {
        out += &u(name, super::params::blend_code(b));
    }
    out += "// Opacity at which a ray stops: less than half an 8-bit step of light is left.\n";
    out += &f("TERMINATION_ALPHA", TERMINATION_ALPHA);
    out += "// Gradients shorter than this (normalized value per voxel) are not normalized.\n";
    out += &f("MIN_GRADIENT", MIN_GRADIENT);
    out += &u("ISO_REFINEMENTS", ISO_REFINEMENTS);
    out += "// With jitter and midpoint samples: the fraction of the segment the offset spans.\n";
    out += &f("MID_JITTER_SPREAD", MID_JITTER_SPREAD);
    out += "// Refined sampling (src/render.rs `Sampling::Refined`): sub-segments, the opacity\n// over one step over which they are taken, the ray's opacity from which they are not.\n";
    out += &u("REFINE_STEPS", crate::render::REFINE_STEPS);
    out += &f("REFINE_OPACITY", crate::render::REFINE_OPACITY);
    out += &f("REFINE_BELOW_ALPHA", crate::render::REFINE_BELOW_ALPHA);
    out += "// Clip planes a frame can hold (src/render.rs).\n";
    out += &u("MAX_CLIP_PLANES", crate::render::MAX_CLIP_PLANES as u32);
    out +=
        "// Gradient-opacity points a frame can hold, and the vec4s holding them (src/transfer).\n";
    out += &u(
        "GRAD_POINT_VEC4S",
        (crate::transfer::MAX_GRADIENT_POINTS / 2) as u32,
    );
    out += "// Macrocell side in voxels (src/skipping.rs).\n";
    out += &f("CELL", crate::skipping::CELL as f64);
    out += "// Brick pools (src/gpu/bricked.rs): page-table states.\n";
    out += &f("PAGE_MISSING", f64::from(crate::bricking::PAGE_MISSING));
    out += &f("PAGE_EMPTY", f64::from(crate::bricking::PAGE_EMPTY));
    out += &f("PAGE_RESIDENT", f64::from(crate::bricking::PAGE_RESIDENT));
    out
}

/// A shader's source with every `#include "file"` line replaced by that file (once each). A
/// `#provides "file"` line marks that file as already included: the including file defines what
/// it would (common/bricks.wgsl samples a brick pool in place of common/sampling.wgsl).
///
/// # Panics
/// If a name or an include is not among the embedded sources (a build error in practice:
/// the shader tests expand every file).
#[must_use]
pub fn shader_source(name: &str) -> String {
    let mut seen = Vec::new();
    expand(name, &mut seen)
}

fn expand(name: &str, seen: &mut Vec<String>) -> String {
    if seen.iter().any(|s| s == name) {
        return String::new();
    }
    seen.push(name.to_string());
    if name == CONSTANTS {
        return constants();
    }
    let src = SOURCES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, s)| *s)
        .unwrap_or_else(|| panic!("shader '{name}' is not embedded"));
    let mut out = String::with_capacity(src.len());
    for line in src.lines() {
        if let Some(inc) = line.trim().strip_prefix("#include ") {
            out += &expand(inc.trim().trim_matches('"'), seen);
        } else if let Some(name) = line.trim().strip_prefix("#provides ") {
            let name = name.trim().trim_matches('"').to_string();
            if !seen.contains(&name) {
                seen.push(name);
            }
        } else {
            out += line;
            out.push('\n');
        }
    }
    out
}

/// Every embedded file's name (entry shaders and the included ones under `common/`).
pub fn all() -> impl Iterator<Item = &'static str> {
    SOURCES.iter().map(|(n, _)| *n)
}

/// A shader module from an entry file.
#[must_use]
pub fn module(ctx: &super::GpuContext, name: &str) -> wgpu::ShaderModule {
    ctx.device
        .create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(name),
            source: wgpu::ShaderSource::Wgsl(shader_source(name).into()),
        })
}
