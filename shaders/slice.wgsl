// Texture slicing (thesis sections 3.3, 4.2.2, 4.2.3): proxy polygons in render space, each
// fragment a sample on its pixel's ray, blended back to front with the hardware blend state
// (premultiplied "over": src × 1 + dst × (1 − src alpha)). Classification, shading and iso layers
// are the ray caster's, included from shaders/common/.

#include "common/params.wgsl"
#include "common/ray.wgsl"
#include "common/sampling.wgsl"
#include "common/classify.wgsl"
#include "common/shading.wgsl"
#include "common/composite.wgsl"
#include "common/iso.wgsl"

// The single textured slice of thesis Fig. 5.2 (opaque normalized value) instead of a stack.
override SINGLE: bool = false;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
};

// The camera of src/camera.rs as a projection: a point's NDC x is its ray's x (pixel centres
// at (i + 0.5) map to the same rays as the ray caster's), depth is constant, and points behind
// the eye are clipped (w <= 0).
@vertex
fn vs_main(@location(0) p: vec3<f32>) -> VsOut {
    let d = p - params.eye;
    let x = dot(d, params.right) / dot(params.right, params.right);
    let y = dot(d, params.up) / dot(params.up, params.up);
    var out: VsOut;
    if (params.orthographic != 0u) {
        out.clip = vec4<f32>(x, y, 0.5, 1.0);
    } else {
        let w = dot(d, params.forward);
        out.clip = vec4<f32>(x, y, 0.5 * w, w);
    }
    out.world = p;
    return out;
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    let r = camera_ray(in.clip.x, in.clip.y);
    let p = in.world;
    let t = dot(p - r.origin, r.dir);
    if (t < 0.0) {
        discard;
    }
    if (SINGLE) {
        let span = params.tex_hi - params.tex_lo;
        var g = 0.0;
        if (abs(span) > 0.0) {
            g = clamp((sample_volume(p) - params.tex_lo) / span, 0.0, 1.0);
        }
        return vec4<f32>(g, g, g, 1.0);
    }
    // Path length along this ray from the nearer slice to this one.
    let cos_t = max(abs(dot(r.dir, params.slice_normal)), 1e-6);
    let seg = params.step / cos_t;
    let v = sample_volume(p);
    // MIP / MinIP / average: the raw value goes to the blend unit (max, min or add; alpha marks
    // coverage), and shaders/slice_resolve.wgsl classifies the result.
    if (BLEND == BLEND_AVERAGE) {
        return vec4<f32>(v * seg, seg, 0.0, 1.0);
    }
    if (BLEND != BLEND_COMPOSITE) {
        return vec4<f32>(v, 0.0, 0.0, 1.0);
    }
    var acc = Accum(vec3<f32>(0.0), 0.0);
    if (LAYERS > 0u) {
        let t_prev = t - seg;
        let uvw = texcoord_from_render(position(r, t_prev));
        if (t_prev >= 0.0 && all(uvw >= vec3<f32>(0.0)) && all(uvw <= vec3<f32>(1.0))) {
            iso_hits(&acc, r, t_prev, sample_volume(position(r, t_prev)), t, v);
        }
    }
    let c = classify(v);
    if (c.a > 0.0) {
        var a = c.a;
        if (params.correct_path != 0u) {
            a = correct_opacity(c.a, seg);
        }
        composite(&acc, shade(c.rgb, p, r.dir), a);
    }
    return vec4<f32>(acc.color, acc.alpha);
}
