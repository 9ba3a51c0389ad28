// Classification through the LUT texture (entry i at texel centre (i + 0.5)/N holds the TF at
// lo + i (hi - lo)/(N - 1); linear filtering interpolates between entries like the CPU's
// piecewise-linear TF) and opacity correction for a segment's length.

fn classify(t: f32) -> vec4<f32> {
    let span = params.tex_hi - params.tex_lo;
    var u = 0.0;
    if (abs(span) > 0.0) {
        u = clamp((t - params.tex_lo) / span, 0.0, 1.0);
    }
    let n = f32(params.lut_size);
    let x = (u * (n - 1.0) + 0.5) / n;
    return textureSampleLevel(lut_tex, volume_sampler, x, 0.0);
}

// The LUT's opacities are already corrected for a segment of the nominal step (params.step);
// a segment of another length (the last one of a ray, or every one when max_steps stretched the
// step) is corrected from there: alpha' = 1 - (1 - alpha)^(len / step), alpha = 1 kept opaque
// (no pow(0, x)). Full segments cost no transcendental at all.
fn correct_opacity(alpha: f32, len: f32) -> f32 {
    let ratio = len / params.step;
    if (abs(ratio - 1.0) <= 1e-4) {
        return alpha;
    }
    if (alpha >= 1.0) {
        return 1.0;
    }
    return 1.0 - exp2(log2(1.0 - alpha) * ratio);
}
