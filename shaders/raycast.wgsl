// Single-pass GPU ray casting (thesis sections 3.4, 4.2.4): one compute invocation a pixel.
// The sampling and compositing rules are those of src/render.rs, which the CPU reference follows.

#include "common/params.wgsl"
#include "common/ray.wgsl"
#include "common/sampling.wgsl"
#include "common/classify.wgsl"
#include "common/shading.wgsl"
#include "common/composite.wgsl"

@group(0) @binding(4) var output: texture_storage_2d<rgba32float, write>;

fn position(r: Ray, t: f32) -> vec3<f32> {
    return r.origin + r.dir * t;
}

// Refine an iso crossing between t_a (value on the `below` side) and t_b by bisection.
fn refine(r: Ray, t_a: f32, t_b: f32, iso: f32, below: bool) -> f32 {
    var a = t_a;
    var b = t_b;
    for (var k = 0u; k < ISO_BISECTIONS; k++) {
        let m = 0.5 * (a + b);
        if ((sample_volume(position(r, m)) < iso) == below) {
            a = m;
        } else {
            b = m;
        }
    }
    return 0.5 * (a + b);
}

// Composite the iso hits between samples (t_prev, v_prev) and (t, v), nearest first.
fn iso_hits(acc: ptr<function, Accum>, r: Ray, t_prev: f32, v_prev: f32, t: f32, v: f32) {
    var hit_t = array<f32, 4>(0.0, 0.0, 0.0, 0.0);
    var hit_k = array<u32, 4>(0u, 0u, 0u, 0u);
    var n = 0u;
    for (var k = 0u; k < LAYERS; k++) {
        let iso = params.layer_value[k];
        if ((v_prev - iso) * (v - iso) < 0.0) {
            hit_t[n] = refine(r, t_prev, t, iso, v_prev < iso);
            hit_k[n] = k;
            n++;
        }
    }
    // Insertion sort by distance (at most four hits).
    for (var i = 1u; i < n; i++) {
        var j = i;
        while (j > 0u && hit_t[j - 1u] > hit_t[j]) {
            let tt = hit_t[j]; hit_t[j] = hit_t[j - 1u]; hit_t[j - 1u] = tt;
            let kk = hit_k[j]; hit_k[j] = hit_k[j - 1u]; hit_k[j - 1u] = kk;
            j--;
        }
    }
    for (var i = 0u; i < n; i++) {
        let k = hit_k[i];
        let rgb = shade(params.layer_color[k].rgb, position(r, hit_t[i]), r.dir);
        composite(acc, rgb, params.layer_opacity[k]);
    }
}

fn trace(r: Ray, j: f32) -> vec4<f32> {
    let range = ray_box(r.origin, r.dir, params.half);
    let t0 = range.x;
    let t1 = range.y;
    var acc = Accum(vec3<f32>(0.0), 0.0);
    if (!(t1 > t0)) {
        return over_background(acc);
    }
    // Segments as in src/render.rs: n = ceil(len / step), bounded by max_steps.
    let len = t1 - t0;
    var dt = params.step;
    var n_f = ceil(len / dt);
    if (n_f > f32(params.max_steps)) {
        n_f = f32(params.max_steps);
        dt = len / n_f;
    }
    let n = max(u32(n_f), 1u);

    if (BLEND != BLEND_COMPOSITE) {
        var m = 0.0;
        if (BLEND == BLEND_MAXIMUM) { m = -3.0e38; }
        if (BLEND == BLEND_MINIMUM) { m = 3.0e38; }
        for (var i = 0u; i < n; i++) {
            let t = min(t0 + (f32(i) + j) * dt, t1);
            let v = sample_volume(position(r, t));
            if (BLEND == BLEND_MAXIMUM) {
                m = max(m, v);
            } else if (BLEND == BLEND_MINIMUM) {
                m = min(m, v);
            } else {
                let a = t0 + f32(i) * dt;
                m += v * (min(a + dt, t1) - a);
            }
        }
        if (BLEND == BLEND_AVERAGE) {
            m = m / len;
        }
        let c = classify(m);
        return vec4<f32>(c.rgb * c.a + (1.0 - c.a) * params.background, c.a);
    }

    var t_prev = 0.0;
    var v_prev = 0.0;
    for (var i = 0u; i < n; i++) {
        let t = min(t0 + (f32(i) + j) * dt, t1);
        let p = position(r, t);
        let v = sample_volume(p);
        if (LAYERS > 0u && i > 0u) {
            iso_hits(&acc, r, t_prev, v_prev, t, v);
        }
        t_prev = t;
        v_prev = v;
        let c = classify(v);
        if (c.a > 0.0) {
            let a0 = t0 + f32(i) * dt;
            let seg = min(a0 + dt, t1) - a0;
            let rgb = shade(c.rgb, p, r.dir);
            composite(&acc, rgb, correct_opacity(c.a, seg));
        }
        if (params.early_termination != 0u && acc.alpha >= TERMINATION_ALPHA) {
            break;
        }
    }
    return over_background(acc);
}

@compute @workgroup_size(8, 8, 1)
fn cs_main(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= params.width || id.y >= params.height) {
        return;
    }
    let r = camera_ray(f32(id.x) + 0.5, f32(id.y) + 0.5);
    var j = 0.0;
    if (params.jitter != 0u) {
        j = pixel_jitter(id.x, id.y);
    }
    textureStore(output, vec2<i32>(id.xy), trace(r, j));
}
