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

// Whether any layer's iso value lies between two values.
fn crosses_any(a: f32, b: f32) -> bool {
    var any = crosses(0u, a, b);
    if (LAYERS > 1u) {
        any = any || crosses(1u, a, b);
    }
    if (LAYERS > 2u) {
        any = any || crosses(2u, a, b);
    }
    if (LAYERS > 3u) {
        any = any || crosses(3u, a, b);
    }
    return any;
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
    // Most sample pairs bracket no crossing: a test of plain comparisons first, written out.
    //
    // Code here costs at every sample whether or not a lane crosses: Mesa 22's llvmpipe runs
    // both sides of every branch under a lane mask (a never-taken branch of four gradient
    // fetches in the compositing loop made CT bone 1.6x slower). So the refinement and the
    // shaded composite are each written once, in a loop over the layers that cross, instead of
    // once per layer: the loops end when no lane has a layer left, most often after one pass.
    // llvmpipe ends all of a shader's loops together after 65535 iterations: with two or more
    // layers a sample spends three of them (the compositing loop's and the two below) plus two
    // per further crossing in its segment, so a ray of 16384 samples, the bound, fits
    // (tests/sweep.rs `long_rays_with_iso_layers_agree_with_the_reference`).
    if (!crosses_any(v_prev, v)) {
        return;
    }
    // Up to four hits, nearest first; a slot without a hit sorts last (t = 3e38, k = 4). The
    // crossing layers fill the slots in layer order; the sort makes the order the per-layer
    // slots had (keys (t, layer) are distinct), so the image is the same bit for bit.
    var h0 = vec2<f32>(3.0e38, 4.0);
    var h1 = vec2<f32>(3.0e38, 4.0);
    var h2 = vec2<f32>(3.0e38, 4.0);
    var h3 = vec2<f32>(3.0e38, 4.0);
    if (LAYERS == 1u) {
        h0 = hit(r, 0u, t_prev, v_prev, t, v);
    } else {
        var pending = select(0u, 1u, crosses(0u, v_prev, v));
        pending |= select(0u, 2u, crosses(1u, v_prev, v));
        if (LAYERS > 2u) {
            pending |= select(0u, 4u, crosses(2u, v_prev, v));
        }
        if (LAYERS > 3u) {
            pending |= select(0u, 8u, crosses(3u, v_prev, v));
        }
        var count = 0u;
        loop {
            if (pending == 0u) {
                break;
            }
            let k = firstTrailingBit(pending);
            pending &= pending - 1u;
            let iso = params.layer_value[k];
            let h = vec2<f32>(refine(r, t_prev, t, v_prev, v, iso, v_prev < iso), f32(k));
            if (count == 0u) {
                h0 = h;
            } else if (count == 1u) {
                h1 = h;
            } else if (count == 2u) {
                h2 = h;
            } else {
                h3 = h;
            }
            count++;
        }
    }
    // Sorting networks on (t, layer) for the layers there are: equal distances keep the
    // layers' order; slots past LAYERS hold no hit and are neither sorted nor composited.
    if (LAYERS == 2u) {
        let lo = order(h0, h1);
        h0 = lo[0]; h1 = lo[1];
    } else if (LAYERS == 3u) {
        var lo = order(h0, h1);
        h0 = lo[0]; h1 = lo[1];
        lo = order(h1, h2);
        h1 = lo[0]; h2 = lo[1];
        lo = order(h0, h1);
        h0 = lo[0]; h1 = lo[1];
    } else if (LAYERS > 3u) {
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
    }
    if (LAYERS == 1u) {
        composite_hit(acc, r, h0);
        return;
    }
    // Nearest first, up to the first empty slot.
    var q = 0u;
    loop {
        var h = h0;
        if (q == 1u) {
            h = h1;
        } else if (q == 2u) {
            h = h2;
        } else if (q == 3u) {
            h = h3;
        }
        if (q >= LAYERS || h.y > 3.5) {
            break;
        }
        composite_hit(acc, r, h);
        q++;
    }
}

