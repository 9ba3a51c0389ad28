// One axis-aligned slice of the shared volume texture, windowed to grey, drawn into an
// Rgba8Unorm image of display values (the blit pass composites it into the view). The
// view-to-slice map and the axes follow src/inspect.rs.

#include common/fullscreen.wgsl

struct SliceView {
    // slice fraction = uv × map.xy + map.zw (uv over the view, 0…1)
    map: vec4<f32>,
    // voxel axes across and down the view, the normal, and 1 when "down" runs against its axis
    axes: vec4<u32>,
    // texture coordinate of the slice along the normal
    slice_t: f32,
    // window in texture values: grey = (t − lo) × inv_width
    lo: f32,
    inv_width: f32,
    nearest: u32,
    background: vec4<f32>,
    // 1 when the view shows the slice mirrored across (the display convention)
    flip_across: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
};

@group(0) @binding(0) var<uniform> view: SliceView;
@group(0) @binding(1) var volume_tex: texture_3d<f32>;
@group(0) @binding(2) var volume_sampler: sampler;

@fragment
fn fs_slice(v: FullscreenOut) -> @location(0) vec4<f32> {
    let f = v.uv * view.map.xy + view.map.zw;
    if (any(f < vec2<f32>(0.0)) || any(f >= vec2<f32>(1.0))) {
        return vec4<f32>(view.background.rgb, 1.0);
    }
    let down = select(f.y, 1.0 - f.y, view.axes.w != 0u);
    var t = vec3<f32>(0.0);
    t[view.axes.x] = select(f.x, 1.0 - f.x, view.flip_across != 0u);
    t[view.axes.y] = down;
    t[view.axes.z] = view.slice_t;
    var value: f32;
    if (view.nearest != 0u) {
        let d = vec3<i32>(textureDimensions(volume_tex));
        let c = clamp(vec3<i32>(t * vec3<f32>(d)), vec3<i32>(0), d - vec3<i32>(1));
        value = textureLoad(volume_tex, c, 0).r;
    } else {
        value = textureSampleLevel(volume_tex, volume_sampler, t, 0.0).r;
    }
    let g = clamp((value - view.lo) * view.inv_width, 0.0, 1.0);
    return vec4<f32>(vec3<f32>(g), 1.0);
}
