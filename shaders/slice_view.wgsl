// One axis-aligned slice of the shared volume texture, windowed to grey, drawn into an
// Rgba8Unorm image of display values (the blit pass composites it into the view); where the
// view has a detail (a finer level's voxels around the crosshair, src/bricking.rs
// `SliceDetail`), from that. The view-to-slice map and the axes follow src/inspect.rs.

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
    // 1 when detail_tex holds a detail
    detail_on: u32,
    pad1: u32,
    pad2: u32,
    // detail texture coordinates across and down = t × detail.xy + detail.zw
    detail: vec4<f32>,
};

@group(0) @binding(0) var<uniform> view: SliceView;
@group(0) @binding(1) var volume_tex: texture_3d<f32>;
@group(0) @binding(2) var volume_sampler: sampler;
@group(0) @binding(3) var detail_tex: texture_3d<f32>;

fn slice_value(tex: texture_3d<f32>, t: vec3<f32>) -> f32 {
    if (view.nearest != 0u) {
        let d = vec3<i32>(textureDimensions(tex));
        let c = clamp(vec3<i32>(t * vec3<f32>(d)), vec3<i32>(0), d - vec3<i32>(1));
        return textureLoad(tex, c, 0).r;
    }
    return textureSampleLevel(tex, volume_sampler, t, 0.0).r;
}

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
    var value = 0.0;
    var in_detail = false;
    if (view.detail_on != 0u) {
        let d = vec2<f32>(t[view.axes.x], t[view.axes.y]) * view.detail.xy + view.detail.zw;
        if (all(d >= vec2<f32>(0.0)) && all(d <= vec2<f32>(1.0))) {
            var td = vec3<f32>(0.5);
            td[view.axes.x] = d.x;
            td[view.axes.y] = d.y;
            value = slice_value(detail_tex, td);
            in_detail = true;
        }
    }
    if (!in_detail) {
        value = slice_value(volume_tex, t);
    }
    let g = clamp((value - view.lo) * view.inv_width, 0.0, 1.0);
    return vec4<f32>(vec3<f32>(g), 1.0);
}
