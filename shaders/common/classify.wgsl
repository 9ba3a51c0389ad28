// Classification through the LUT (linear interpolation between entries, like the CPU's
// piecewise-linear transfer function) and opacity correction for a segment's length.

fn classify(t: f32) -> vec4<f32> {
    let span = params.tex_hi - params.tex_lo;
    var u = 0.0;
    if (abs(span) > 0.0) {
        u = clamp((t - params.tex_lo) / span, 0.0, 1.0);
    }
    let last = f32(params.lut_size - 1u);
    let x = u * last;
    let i = min(u32(floor(x)), params.lut_size - 1u);
    let j = min(i + 1u, params.lut_size - 1u);
    return mix(lut[i], lut[j], x - f32(i));
}

// alpha' = 1 - (1 - alpha)^(len / voxel), with alpha = 1 kept opaque (no pow(0, x)).
fn correct_opacity(alpha: f32, len: f32) -> f32 {
    if (alpha >= 1.0) {
        return 1.0;
    }
    return 1.0 - exp2(log2(1.0 - alpha) * (len / params.voxel));
}
