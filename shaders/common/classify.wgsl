// Classification (src/gpu/classify.rs), its own bind group: the LUT texture over the volume's
// range (entry i at texel centre (i + 0.5)/N holds the TF at lo + i (hi - lo)/(N - 1); linear
// filtering interpolates between entries like the CPU's piecewise-linear TF) and the step its
// opacities are corrected for; and the table of pre-integrated segments (2D, front value along
// x, back value along y, premultiplied colour; a 1x1 placeholder when segments are
// post-classified); and the 2D transfer function's table (value along x as the LUT, gradient
// magnitude along y up to grad_top; a 1x1 placeholder when off).

#include "common/params.wgsl"

struct Classification {
    // Texture values of the LUT's domain ends.
    tex_lo: f32,
    tex_hi: f32,
    // The segment length (world units) the LUT's opacities are corrected for.
    corrected_step: f32,
    size: u32,
    // Nodes per axis of the pre-integration table.
    pre_size: u32,
    // The 2D table's top gradient (data units per world unit), its rows and value columns.
    grad_top: f32,
    rows: u32,
    cols: u32,
};

@group(1) @binding(0) var<uniform> classification: Classification;
@group(1) @binding(1) var lut_tex: texture_1d<f32>;
@group(1) @binding(2) var lut_sampler: sampler;
@group(1) @binding(3) var pre_tex: texture_2d<f32>;
@group(1) @binding(4) var tf2d_tex: texture_2d<f32>;

// Segments are pre-integrated (src/transfer/preintegrate.rs) instead of post-classified.
override PRE: bool = false;

// The texture coordinate of texture value t in a table of n nodes over the volume's range
// (node i at texel centre (i + 0.5) / n).
fn table_coord(t: f32, n: f32) -> f32 {
    let span = classification.tex_hi - classification.tex_lo;
    var u = 0.0;
    if (abs(span) > 0.0) {
        u = clamp((t - classification.tex_lo) / span, 0.0, 1.0);
    }
    return (u * (n - 1.0) + 0.5) / n;
}

fn classify(t: f32) -> vec4<f32> {
    return textureSampleLevel(lut_tex, lut_sampler, table_coord(t, f32(classification.size)), 0.0);
}

// The classification of a composited sample of texture value t whose gradient is grad (texture
// units per world unit): the 2D table (src/transfer/tf2d.rs) at (t, |grad| in data units) when
// TF2D, else the LUT. Gradients above the table's top are classified as at the top.
fn classify_with(t: f32, grad: vec3<f32>) -> vec4<f32> {
    if (TF2D) {
        let rows = f32(classification.rows);
        let w = clamp(length(grad) * params.grad_scale / classification.grad_top, 0.0, 1.0);
        let uv = vec2<f32>(table_coord(t, f32(classification.cols)), (w * (rows - 1.0) + 0.5) / rows);
        return textureSampleLevel(tf2d_tex, lut_sampler, uv, 0.0);
    }
    return classify(t);
}

// The pre-integrated segment from texture value `front` to `back`, `len` world units long:
// premultiplied colour and opacity. The table holds segments of classification.corrected_step;
// another length scales the optical depth (exact for opacity) and keeps the mean colour.
fn preintegrated(front: f32, back: f32, len: f32) -> vec4<f32> {
    let n = f32(classification.pre_size);
    let uv = vec2<f32>(table_coord(front, n), table_coord(back, n));
    let e = textureSampleLevel(pre_tex, lut_sampler, uv, 0.0);
    let ratio = len / classification.corrected_step;
    if (abs(ratio - 1.0) <= 1e-4 || e.a <= 0.0 || e.a >= 1.0) {
        return e;
    }
    // Small opacities scale linearly (1 - (1 - a)^r rounds badly in f32 there).
    var a = e.a * ratio;
    if (a > 1e-3) {
        a = 1.0 - exp2(log2(1.0 - e.a) * ratio);
    }
    return vec4<f32>(e.rgb * (a / e.a), a);
}

// The LUT's opacities are already corrected for a segment of classification.corrected_step;
// a segment of another length (the last one of a ray, or every one when max_steps stretched the
// step) is corrected from there: alpha' = 1 - (1 - alpha)^(len / step), alpha = 1 kept opaque
// (no pow(0, x)). Full segments cost no transcendental at all.
fn correct_opacity(alpha: f32, len: f32) -> f32 {
    let ratio = len / classification.corrected_step;
    if (abs(ratio - 1.0) <= 1e-4) {
        return alpha;
    }
    if (alpha >= 1.0) {
        return 1.0;
    }
    return 1.0 - exp2(log2(1.0 - alpha) * ratio);
}
