// Texture slicing (thesis sections 3.3, 4.2.2, 4.2.3): proxy polygons in render space, each
// fragment a sample on its pixel's ray, blended back to front with the hardware blend state
// (premultiplied "over": src × 1 + dst × (1 − src alpha)). Classification, shading and iso layers
// are the ray caster's, included from shaders/common/.

#include "common/params_uniform.wgsl"
#include "common/ray.wgsl"
#include "common/sampling.wgsl"
#include "common/classify.wgsl"
#include "common/shading.wgsl"
#include "common/composite.wgsl"
#include "common/iso.wgsl"
#include "common/cap.wgsl"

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
    // Start rule: the fragment samples its slice and stands for the path from the nearer slice.
    // Midpoint rule: it stands for its slab, [t - seg/2, t + seg/2] clipped to the ray's span in
    // the box (the first and last slabs reach the box's faces), sampled at the slab's centre.
    var ts = t;
    var ps = p;
    var len = seg;
    var first = false;
    var last = false;
    let range = ray_crop(r);
    // A neighbouring slice within `tol` of a face counts as inside: a slice on a face (the
    // object-aligned stack has them) is drawn, and rounding must not make its neighbour claim
    // the same half slab.
    let tol = 1e-3 * seg;
    // Outside the crop box or a clip plane: nothing (the proxies reach a little beyond).
    if (params.crop_active != 0u && (t < range.x - tol || t > range.y + tol)) {
        discard;
    }
    if (MID) {
        first = t - seg < range.x - tol;
        last = t + seg > range.y + tol;
        let a = select(t - 0.5 * seg, range.x, first);
        let b = select(t + 0.5 * seg, range.y, last);
        ts = 0.5 * (a + b);
        ps = position(r, ts);
        len = b - a;
    }
    // The value, and with VALUES its gradient from the same fetch (composited slabs).
    let vg = sample_value_gradient(ps);
    let v = vg.w;
    // MIP / MinIP / average: the raw value goes to the blend unit (max, min or add; alpha marks
    // coverage), and shaders/slice_resolve.wgsl classifies the result.
    if (BLEND == BLEND_AVERAGE) {
        return vec4<f32>(v * len, len, 0.0, 1.0);
    }
    if (BLEND != BLEND_COMPOSITE) {
        return vec4<f32>(v, 0.0, 0.0, 1.0);
    }
    var acc = Accum(vec3<f32>(0.0), 0.0);
    if (PRE) {
        // The slab's segment, from its front face to its back face (the box's faces for the
        // first and last), pre-integrated.
        let a = select(t - 0.5 * seg, range.x, t - seg < range.x - tol);
        let b = select(t + 0.5 * seg, range.y, t + seg > range.y + tol);
        let va = sample_volume(position(r, a));
        let vb = sample_volume(position(r, b));
        if (LAYERS > 0u) {
            iso_hits(&acc, r, a, va, b, vb);
        }
        if (CLASSIFY) {
            var l = classification.corrected_step;
            if (params.correct_path != 0u) {
                l = b - a;
            }
            let e = preintegrated(va, vb, l);
            if (e.a > 0.0) {
                let g = sample_gradient(position(r, 0.5 * (a + b)));
                composite(&acc, shade_with(e.rgb / e.a, g, r.dir), e.a * gradient_factor_with(g));
            }
        }
        return vec4<f32>(acc.color, acc.alpha);
    }
    if (LAYERS > 0u) {
        if (MID) {
            // From the nearer slab's sample (or the entry, for the first slab) to this one.
            var tp = range.x;
            if (!first) {
                tp = select(t - seg, 0.5 * (range.x + t - 0.5 * seg), t - 2.0 * seg < range.x - tol);
            }
            iso_hits(&acc, r, tp, sample_volume(position(r, tp)), ts, v);
        } else {
            let t_prev = t - seg;
            let uvw = texcoord_from_render(position(r, t_prev));
            var inside = all(uvw >= vec3<f32>(0.0)) && all(uvw <= vec3<f32>(1.0));
            if (params.crop_active != 0u) {
                inside = t_prev >= range.x - tol;
            }
            if (t_prev >= 0.0 && inside) {
                iso_hits(&acc, r, t_prev, sample_volume(position(r, t_prev)), t, v);
            }
        }
    }
    var c = vec4<f32>(0.0);
    var g = vec3<f32>(0.0);
    if (TF2D) {
        g = gradient_or(ps, vg);
        c = classify_with(v, g);
    } else if (CLASSIFY) {
        c = classify(v);
    }
    if (c.a > 0.0) {
        var a = c.a;
        if (params.correct_path != 0u) {
            a = correct_opacity(c.a, len);
        }
        if (!TF2D) {
            g = gradient_or(ps, vg);
        }
        composite(&acc, shade_with(c.rgb, g, r.dir), a * gradient_factor_with(g));
    }
    if (MID && LAYERS > 0u && last) {
        // The last slab closes the ray at the exit face.
        iso_hits(&acc, r, ts, v, range.y, sample_volume(position(r, range.y)));
    }
    return vec4<f32>(acc.color, acc.alpha);
}

// The cap of a clip plane (src/render.rs `Clip`): the proxies are the faces of the kept part
// that face the eye, drawn after the slices; each fragment finds its cap along its ray.
@fragment
fn fs_cap(in: VsOut) -> @location(0) vec4<f32> {
    let r = camera_ray(in.clip.x, in.clip.y);
    var acc = Accum(vec3<f32>(0.0), 0.0);
    cap(&acc, r, ray_clip(r));
    return vec4<f32>(acc.color, acc.alpha);
}
