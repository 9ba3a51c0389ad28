// Classification (src/gpu/classify.rs), its own bind group: the LUT texture over the volume's
// range (entry i at texel centre (i + 0.5)/N holds the TF at lo + i (hi - lo)/(N - 1); linear
// filtering interpolates between entries like the CPU's piecewise-linear TF) and the step its
// opacities are corrected for.

struct Classification {
    // Texture values of the LUT's domain ends.
    tex_lo: f32,
    tex_hi: f32,
    // The segment length (world units) the LUT's opacities are corrected for.
    corrected_step: f32,
    size: u32,
};

@group(1) @binding(0) var<uniform> classification: Classification;
@group(1) @binding(1) var lut_tex: texture_1d<f32>;
@group(1) @binding(2) var lut_sampler: sampler;

fn classify(t: f32) -> vec4<f32> {
    let span = classification.tex_hi - classification.tex_lo;
    var u = 0.0;
    if (abs(span) > 0.0) {
        u = clamp((t - classification.tex_lo) / span, 0.0, 1.0);
    }
    let n = f32(classification.size);
    let x = (u * (n - 1.0) + 0.5) / n;
    return textureSampleLevel(lut_tex, lut_sampler, x, 0.0);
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
