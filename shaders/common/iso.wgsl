// Iso-surface layers: crossings of value - iso between two samples on a ray, refined by
// bisection and composited nearest first (src/render.rs rule 5).

#include "common/params.wgsl"
#include "common/ray.wgsl"
#include "common/sampling.wgsl"
#include "common/shading.wgsl"
#include "common/composite.wgsl"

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
    // Most sample pairs bracket no crossing: a test of plain comparisons first, so the hit lists
    // below (private arrays, costly on a CPU rasterizer whose lanes run every branch any lane
    // takes) are only set up when a lane has a crossing.
    var any = false;
    for (var k = 0u; k < LAYERS; k++) {
        let iso = params.layer_value[k];
        any = any || ((v_prev < iso) != (v < iso));
    }
    if (!any) {
        return;
    }
    var hit_t = array<f32, 4>(0.0, 0.0, 0.0, 0.0);
    var hit_k = array<u32, 4>(0u, 0u, 0u, 0u);
    var n = 0u;
    for (var k = 0u; k < LAYERS; k++) {
        let iso = params.layer_value[k];
        if ((v_prev < iso) != (v < iso)) {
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

