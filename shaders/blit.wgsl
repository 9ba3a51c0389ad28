// Composite an offscreen rendering (an Rgba32Float, Rgba16Float or Rgba8Unorm texture,
// background already composited) into the workstation's view: bilinear from texel centres with
// textureLoad, since 32-bit float textures need not be filterable; one texel a pixel when the
// source has the view's size (FILTER = false).

#include common/fullscreen.wgsl

struct Blit {
    size: vec2<f32>,
    srgb_target: u32,
    pad: u32,
};

@group(0) @binding(0) var<uniform> blit: Blit;
@group(0) @binding(1) var source: texture_2d<f32>;

override FILTER: bool = true;

@fragment
fn fs_blit(v: FullscreenOut) -> @location(0) vec4<f32> {
    if (!FILTER) {
        let last = vec2<i32>(blit.size) - vec2<i32>(1);
        let t = clamp(vec2<i32>(v.uv * blit.size), vec2<i32>(0), last);
        let c = clamp(textureLoad(source, t, 0).rgb, vec3<f32>(0.0), vec3<f32>(1.0));
        return vec4<f32>(for_target(c, blit.srgb_target), 1.0);
    }
    let p = v.uv * blit.size - vec2<f32>(0.5);
    let p0 = floor(p);
    let w = p - p0;
    let last = vec2<i32>(blit.size) - vec2<i32>(1);
    let a = clamp(vec2<i32>(p0), vec2<i32>(0), last);
    let b = clamp(vec2<i32>(p0) + vec2<i32>(1), vec2<i32>(0), last);
    let c00 = textureLoad(source, vec2<i32>(a.x, a.y), 0).rgb;
    let c10 = textureLoad(source, vec2<i32>(b.x, a.y), 0).rgb;
    let c01 = textureLoad(source, vec2<i32>(a.x, b.y), 0).rgb;
    let c11 = textureLoad(source, vec2<i32>(b.x, b.y), 0).rgb;
    let c = clamp(mix(mix(c00, c10, w.x), mix(c01, c11, w.x), w.y), vec3<f32>(0.0), vec3<f32>(1.0));
    return vec4<f32>(for_target(c, blit.srgb_target), 1.0);
}
