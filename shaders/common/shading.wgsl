// Blinn-Phong with a headlight, two-sided. A gradient too short to normalize is shaded as
// facing the light (ambient + diffuse), never normalized into NaN.

#include "common/params.wgsl"
#include "common/sampling.wgsl"
#include "common/gradient.wgsl"

// Precomputed gradients (src/render.rs `Gradients::Precomputed`): the gradient volume of
// shaders/gradients.wgsl, sampled once, instead of six samples of the volume.
override PRECOMPUTED: bool = false;
@group(0) @binding(3) var gradient_tex: texture_3d<f32>;

// The gradient at p in texture value per world unit.
fn surface_gradient(p: vec3<f32>) -> vec3<f32> {
    if (PRECOMPUTED) {
        let g = textureSampleLevel(gradient_tex, volume_sampler, texcoord_from_render(p), 0.0).xyz;
        return g / params.spacing;
    }
    return gradient(p);
}

fn shade(color: vec3<f32>, p: vec3<f32>, view_dir: vec3<f32>) -> vec3<f32> {
    if (!SHADING) {
        return color;
    }
    return shade_with(color, surface_gradient(p), view_dir);
}

// The gradient at p when shading, gradient opacity or the 2D transfer function needs it (zero
// otherwise, never read): one fetch serves all three.
fn sample_gradient(p: vec3<f32>) -> vec3<f32> {
    if (SHADING || GRAD_OPACITY || TF2D) {
        return surface_gradient(p);
    }
    return vec3<f32>(0.0);
}

// The gradient volume holds each voxel's value in w (src/gpu/gradients.rs `holds_values`; set by
// the ray caster and the slicing methods): a sample's value and gradient come from one fetch.
override VALUES: bool = false;

// The value at p in w and, with VALUES, its gradient (what `sample_gradient` gives) in xyz, from
// one fetch of the gradient volume (its w filters as the volume does: the same value); else the
// value alone, xyz zero (`gradient_or` then fetches the gradient).
fn sample_value_gradient(p: vec3<f32>) -> vec4<f32> {
    if (VALUES) {
        let s = textureSampleLevel(gradient_tex, volume_sampler, texcoord_from_render(p), 0.0);
        return vec4<f32>(s.xyz / params.spacing, s.w);
    }
    return vec4<f32>(vec3<f32>(0.0), sample_volume(p));
}

// The gradient at p, given what `sample_value_gradient` returned there.
fn gradient_or(p: vec3<f32>, vg: vec4<f32>) -> vec3<f32> {
    if (VALUES) {
        return vg.xyz;
    }
    return sample_gradient(p);
}

// `shade` with the gradient g at the sample given.
fn shade_with(color: vec3<f32>, g: vec3<f32>, view_dir: vec3<f32>) -> vec3<f32> {
    if (!SHADING) {
        return color;
    }
    let span = max(abs(params.tex_hi - params.tex_lo), 1e-30);
    let g_voxel = g * params.spacing / span;
    var diffuse = 1.0;
    var specular = 0.0;
    if (length(g_voxel) >= MIN_GRADIENT) {
        let n = normalize(g);
        let c = abs(dot(n, -view_dir));
        diffuse = c;
        specular = pow(c, params.shininess);
    }
    return color * (params.ambient + params.diffuse * diffuse) + vec3<f32>(params.specular * specular);
}

// Gradient point i of the gradient-opacity curve: (gradient, factor).
fn grad_point(i: u32) -> vec2<f32> {
    let q = params.grad_points[i / 2u];
    return select(q.zw, q.xy, i % 2u == 0u);
}

// The gradient-opacity factor at p (src/transfer `GradientOpacity::eval`): piecewise linear over
// |grad f| in data units per world unit, constant beyond the ends; 1 when off.
fn gradient_factor(p: vec3<f32>) -> f32 {
    if (!GRAD_OPACITY) {
        return 1.0;
    }
    return gradient_factor_with(surface_gradient(p));
}

// Walking the curve: the point before g, the factor so far, whether g's segment was found.
struct GradWalk {
    a: vec2<f32>,
    f: f32,
    done: bool,
};

// Point i of the walk (i < GRAD_POINT_VEC4S * 2).
fn grad_walk(w: ptr<function, GradWalk>, i: u32, g: f32) {
    if ((*w).done || i >= params.grad_count) {
        return;
    }
    let b = grad_point(i);
    if (g >= b.x) {
        (*w).f = b.y;
        (*w).a = b;
        return;
    }
    let a = (*w).a;
    if (g > a.x) {
        (*w).f = a.y + (b.y - a.y) * (g - a.x) / (b.x - a.x);
    }
    (*w).done = true;
}

// `gradient_factor` with the gradient at the sample given (texture units per world unit). The
// points are walked in straight code, not a loop: every loop of a shader shares llvmpipe's
// 65535 iterations, and one pass a point a sample cut long rays short (tests/sweep.rs
// `long_rays_with_gradient_opacity_agree_with_the_reference`; tests/shaders.rs checks the count).
fn gradient_factor_with(grad: vec3<f32>) -> f32 {
    if (!GRAD_OPACITY) {
        return 1.0;
    }
    let g = length(grad) * params.grad_scale;
    let a = grad_point(0u);
    var w = GradWalk(a, a.y, false);
    grad_walk(&w, 1u, g);
    grad_walk(&w, 2u, g);
    grad_walk(&w, 3u, g);
    grad_walk(&w, 4u, g);
    grad_walk(&w, 5u, g);
    grad_walk(&w, 6u, g);
    grad_walk(&w, 7u, g);
    return w.f;
}
