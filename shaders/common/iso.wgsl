// Iso-surface layers: crossings of value - iso between two samples on a ray, refined by
// Illinois steps and composited nearest first (src/render.rs rule 5).

#include "common/params.wgsl"
#include "common/ray.wgsl"
#include "common/sampling.wgsl"
#include "common/shading.wgsl"
#include "common/composite.wgsl"

// A bracket [a, b] of an iso crossing with f = value - iso at its ends (fa on the `below` side),
// the latest estimate m, and which end the last step kept (1: b, -1: a, 0: none yet).
struct Bracket {
    a: f32,
    b: f32,
    fa: f32,
    fb: f32,
    m: f32,
    kept: i32,
};

// One Illinois (modified regula falsi) step: the secant point of the bracket replaces the end
// on its side; an end kept twice in a row has its value halved, so the bracket closes from both
// sides (src/render.rs rule 5; the reference takes the same steps).
fn secant(r: Ray, iso: f32, below: bool, br: Bracket) -> Bracket {
    var o = br;
    let w = clamp(-o.fa / (o.fb - o.fa), 0.0, 1.0);
    o.m = o.a + w * (o.b - o.a);
    let f = sample_volume(position(r, o.m)) - iso;
    if ((f < 0.0) == below) {
        o.a = o.m;
        o.fa = f;
        if (br.kept == 1) {
            o.fb = 0.5 * o.fb;
        }
        o.kept = 1;
    } else {
        o.b = o.m;
        o.fb = f;
        if (br.kept == -1) {
            o.fa = 0.5 * o.fa;
        }
        o.kept = -1;
    }
    return o;
}

// Refine an iso crossing between t_a (value v_a, on the `below` side) and t_b (v_b) by
// ISO_REFINEMENTS Illinois steps, written out: llvmpipe ends a shader's loops after 65535
// iterations of all of them together, and a ray of 16384 samples crossing many layers would reach
// it (tests/shaders.rs checks the count against ISO_REFINEMENTS).
fn refine(r: Ray, t_a: f32, t_b: f32, v_a: f32, v_b: f32, iso: f32, below: bool) -> f32 {
    var br = Bracket(t_a, t_b, v_a - iso, v_b - iso, 0.5 * (t_a + t_b), 0);
    br = secant(r, iso, below, br);
    br = secant(r, iso, below, br);
    br = secant(r, iso, below, br);
    br = secant(r, iso, below, br);
    return br.m;
}

// Whether layer k's iso value lies between two values (a value equal to it counts as above).
fn crosses(k: u32, a: f32, b: f32) -> bool {
    let iso = params.layer_value[k];
    return (a < iso) != (b < iso);
}

// Layer k's hit between (t_prev, v_prev) and (t, v) as (t, k), or (3e38, 4) for none.
fn hit(r: Ray, k: u32, t_prev: f32, v_prev: f32, t: f32, v: f32) -> vec2<f32> {
    if (!crosses(k, v_prev, v)) {
        return vec2<f32>(3.0e38, 4.0);
    }
    let iso = params.layer_value[k];
    return vec2<f32>(refine(r, t_prev, t, v_prev, v, iso, v_prev < iso), f32(k));
}

// The pair in order of (t, layer).
fn order(a: vec2<f32>, b: vec2<f32>) -> array<vec2<f32>, 2> {
    if (a.x > b.x || (a.x == b.x && a.y > b.y)) {
        return array<vec2<f32>, 2>(b, a);
    }
    return array<vec2<f32>, 2>(a, b);
}

// Composite one hit from `hit` (nothing for none).
fn composite_hit(acc: ptr<function, Accum>, r: Ray, h: vec2<f32>) {
    if (h.y > 3.5) {
        return;
    }
    let k = u32(h.y);
    let rgb = shade(params.layer_color[k].rgb, position(r, h.x), r.dir);
    composite(acc, rgb, params.layer_opacity[k]);
}

// Composite the iso hits between samples (t_prev, v_prev) and (t, v), nearest first.
fn iso_hits(acc: ptr<function, Accum>, r: Ray, t_prev: f32, v_prev: f32, t: f32, v: f32) {
    // Most sample pairs bracket no crossing: a test of plain comparisons first, written out
    // without a loop, so the hit lists below (private arrays, costly on a CPU rasterizer whose
    // lanes run every branch any lane takes) are only set up when a lane has a crossing. It also
    // keeps the loops below from running at every sample: llvmpipe ends a shader's loops after
    // 65535 iterations of all of them together, which rays of some 15000 samples reached.
    var any = crosses(0u, v_prev, v);
    if (LAYERS > 1u) {
        any = any || crosses(1u, v_prev, v);
    }
    if (LAYERS > 2u) {
        any = any || crosses(2u, v_prev, v);
    }
    if (LAYERS > 3u) {
        any = any || crosses(3u, v_prev, v);
    }
    if (!any) {
        return;
    }
    // Up to four hits, nearest first; a layer without a crossing sorts last (t = 3e38, k = 4).
    // No loops (see refine) and fixed indices only.
    var h0 = hit(r, 0u, t_prev, v_prev, t, v);
    var h1 = vec2<f32>(3.0e38, 4.0);
    var h2 = vec2<f32>(3.0e38, 4.0);
    var h3 = vec2<f32>(3.0e38, 4.0);
    if (LAYERS > 1u) {
        h1 = hit(r, 1u, t_prev, v_prev, t, v);
    }
    if (LAYERS > 2u) {
        h2 = hit(r, 2u, t_prev, v_prev, t, v);
    }
    if (LAYERS > 3u) {
        h3 = hit(r, 3u, t_prev, v_prev, t, v);
    }
    // A sorting network on (t, layer): equal distances keep the layers' order.
    var lo = order(h0, h1);
    h0 = lo[0]; h1 = lo[1];
    lo = order(h2, h3);
    h2 = lo[0]; h3 = lo[1];
    lo = order(h0, h2);
    h0 = lo[0]; h2 = lo[1];
    lo = order(h1, h3);
    h1 = lo[0]; h3 = lo[1];
    lo = order(h1, h2);
    h1 = lo[0]; h2 = lo[1];
    composite_hit(acc, r, h0);
    composite_hit(acc, r, h1);
    composite_hit(acc, r, h2);
    composite_hit(acc, r, h3);
}

