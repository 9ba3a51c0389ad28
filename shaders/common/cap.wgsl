// Caps of clip planes (src/render.rs `Clip`): where a ray enters the kept part through a clip
// plane, the cut face is a surface in front of the volume: the innermost iso layer containing
// the point, then the point's classification (its opacity as a surface's: the TF's opacity per
// voxel, times the gradient-opacity factor there), each shaded with the plane's normal.

#include "common/params.wgsl"
#include "common/ray.wgsl"
#include "common/sampling.wgsl"
#include "common/classify.wgsl"
#include "common/shading.wgsl"
#include "common/composite.wgsl"

// Blinn-Phong with a headlight and the unit normal n, two-sided (common/shading.wgsl `shade`
// with a given normal).
fn shade_normal(color: vec3<f32>, n: vec3<f32>, view_dir: vec3<f32>) -> vec3<f32> {
    if (!SHADING) {
        return color;
    }
    let c = abs(dot(n, -view_dir));
    return color * (params.ambient + params.diffuse * c) + vec3<f32>(params.specular * pow(c, params.shininess));
}

// The cap of `span` (common/ray.wgsl `ray_clip`), composited into acc; nothing when capping is
// off or the ray enters through the box.
fn cap(acc: ptr<function, Accum>, r: Ray, span: vec3<f32>) {
    if (params.cap == 0u || span.z < 0.0 || !(span.y > span.x)) {
        return;
    }
    let v = sample_volume(position(r, span.x));
    let n = params.clip[u32(span.z)].xyz;
    if (LAYERS > 0u) {
        var best = -1;
        for (var k = 0u; k < LAYERS; k++) {
            let iso = params.layer_value[k];
            if (v >= iso && (best < 0 || iso > params.layer_value[best])) {
                best = i32(k);
            }
        }
        if (best >= 0) {
            composite(acc, shade_normal(params.layer_color[best].rgb, n, r.dir), params.layer_opacity[best]);
        }
    }
    if (CLASSIFY || TF2D) {
        var c = vec4<f32>(0.0);
        if (TF2D) {
            c = classify_with(v, surface_gradient(position(r, span.x)));
        } else {
            c = classify(v);
        }
        if (c.a > 0.0) {
            let a = correct_opacity(c.a, params.voxel) * gradient_factor(position(r, span.x));
            composite(acc, shade_normal(c.rgb, n, r.dir), a);
        }
    }
}
