// One triangle covering the viewport, for passes that draw a whole view (the workstation's
// blit and slice views). uv is (0, 0) at the viewport's top-left and (1, 1) at its bottom-right.

struct FullscreenOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_fullscreen(@builtin(vertex_index) i: u32) -> FullscreenOut {
    let x = f32((i << 1u) & 2u);
    let y = f32(i & 2u);
    var o: FullscreenOut;
    o.pos = vec4<f32>(x * 2.0 - 1.0, 1.0 - y * 2.0, 0.0, 1.0);
    o.uv = vec2<f32>(x, y);
    return o;
}

// Display values are written as they are (as the PNG files hold them); an sRGB target would
// encode them again, so they are decoded first.
fn for_target(c: vec3<f32>, srgb_target: u32) -> vec3<f32> {
    if (srgb_target == 0u) {
        return c;
    }
    let lo = c / 12.92;
    let hi = pow((c + 0.055) / 1.055, vec3<f32>(2.4));
    return select(hi, lo, c <= vec3<f32>(0.04045));
}
