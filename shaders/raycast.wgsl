// Single-pass GPU ray casting (thesis sections 3.4, 4.2.4): one compute invocation a pixel.
// The sampling and compositing rules are those of src/render.rs, which the CPU reference follows.

#include "common/params.wgsl"
#include "common/ray.wgsl"
#include "common/sampling.wgsl"
#include "common/classify.wgsl"
#include "common/shading.wgsl"
#include "common/composite.wgsl"
#include "common/iso.wgsl"
#include "common/cap.wgsl"

// The parameters in a read-only storage buffer: Mesa's lavapipe folds uniform-buffer values
// that steer branches into the shader and compiles it again for every new value, which made
// each new camera cost a shader compile (src/gpu/mod.rs `common_layout_entries`).
@group(0) @binding(0) var<storage, read> params: Params;

// The band's pixels, row by row, the width rounded up to 16 texels a row (src/gpu/raycast.rs
// copies them into the image): a storage buffer, not a storage image, since llvmpipe compiles a
// shader again for each power-of-two class of the images it writes (docs/PERFORMANCE.md, "The
// workstation's frame time"), so a drag whose coarse images change size met up to four compiles
// a variant.
@group(0) @binding(4) var<storage, read_write> output: array<vec4<f32>>;
// Per-macrocell occupancy (src/skipping.rs): 0 = nothing visible in the cell, skip it.
@group(0) @binding(5) var occupancy: texture_3d<u32>;

// Empty-space skipping compiled in (compositing only: MIP and friends see every sample).
override SKIP: bool = false;
// Adaptive sampling compiled in: the occupancy texture holds each cell's segment length in steps
// (src/skipping.rs `StepGrid`, a power of two), and no cell is leapt.
override ADAPTIVE: bool = false;
// src/skipping.rs `EMPTY`: a cell with nothing visible and no iso value.
const EMPTY_CELL: u32 = 0x80u;
// Refined sampling compiled in (src/render.rs `Sampling::Refined`; compositing, no iso layers):
// REFINE_STEPS sub-segments where a segment's or the next one's sample is over REFINE_OPACITY
// (over one step) while the ray is below REFINE_BELOW_ALPHA.
override REFINE: bool = false;
// Iso layers: march to the first crossing without the iso code, then on with it (`march`).
override ISO_SPLIT: bool = false;
// A skipping cell's side in voxels: the macrocells' (src/skipping.rs), or a brick pool's bricks
// (the occupancy then one texel a brick: 0 where the page table says empty).
override SKIP_CELL: f32 = CELL;

// The macrocell that bounds the trilinear footprint of a sample at p.
fn cell_of(p: vec3<f32>) -> vec3<i32> {
    let n = 2.0 * params.half / params.spacing;
    let v = clamp((p + params.half) / params.spacing - 0.5, vec3<f32>(0.0), n - 1.0);
    let c = vec3<i32>(floor(floor(v) / SKIP_CELL));
    return min(c, vec3<i32>(textureDimensions(occupancy)) - 1);
}

// Where the ray leaves a cell's footprint region (floor(v) in [8c, 8c + 8) per axis).
fn cell_exit(r: Ray, c: vec3<i32>) -> f32 {
    let lo = (vec3<f32>(c) * SKIP_CELL + 0.5) * params.spacing - params.half;
    let hi = (vec3<f32>(c + 1) * SKIP_CELL + 0.5) * params.spacing - params.half;
    let eps = 1e-12;
    let sd = select(r.dir, select(vec3<f32>(eps), vec3<f32>(-eps), r.dir < vec3<f32>(0.0)), abs(r.dir) < vec3<f32>(eps));
    let inv = 1.0 / sd;
    let tmax = max((lo - r.origin) * inv, (hi - r.origin) * inv);
    return min(min(tmax.x, tmax.y), tmax.z);
}

// Pre-integrated segments (src/render.rs): the samples are the segments' ends, t0 + i dt and t1.
fn trace_pre(start: Accum, r: Ray, t0: f32, t1: f32, n: u32, dt: f32) -> vec4<f32> {
    var acc = start;
    var ta = t0;
    var va = sample_volume(position(r, t0));
    var i = 0u;
    loop {
        if (i >= n) {
            break;
        }
        if (SKIP) {
            let c = cell_of(position(r, ta));
            if (textureLoad(occupancy, c, 0).r == 0u) {
                // A segment with both ends in an empty cell is transparent (its values lie in
                // the cell's range) and crosses no iso value: go on from the cell's last
                // segment start, whose segment leaves the cell and is integrated.
                let next = max(u32(ceil((cell_exit(r, c) - t0) / dt)), i + 1u);
                let last = min(next, n) - 1u;
                if (last > i) {
                    i = last;
                    ta = t0 + f32(i) * dt;
                    va = sample_volume(position(r, ta));
                    continue;
                }
            }
        }
        var tb = t1;
        if (i + 1u < n) {
            tb = t0 + f32(i + 1u) * dt;
        }
        let vb = sample_volume(position(r, tb));
        if (LAYERS > 0u) {
            iso_hits(&acc, r, ta, va, tb, vb);
        }
        if (CLASSIFY) {
            let e = preintegrated(va, vb, tb - ta);
            if (e.a > 0.0) {
                let g = sample_gradient(position(r, 0.5 * (ta + tb)));
                let rgb = shade_with(e.rgb / e.a, g, r.dir);
                composite(&acc, rgb, e.a * gradient_factor_with(g));
            }
        }
        if (params.early_termination != 0u && acc.alpha >= TERMINATION_ALPHA) {
            break;
        }
        ta = tb;
        va = vb;
        i++;
    }
    return over_background(acc);
}

// Where a leap from segment i lands on segment `next`: the last sample before it, (t, value), from
// which the next crossing test brackets one step as without the leap; `prev` where it lands on
// the next segment.
fn leap_prev(r: Ray, t0: f32, t1: f32, dt: f32, j: f32, i: u32, next: u32, n: u32, prev: vec2<f32>) -> vec2<f32> {
    let last = min(next, n) - 1u;
    if (last > i) {
        let t = sample_t(t0, t1, dt, last, j);
        return vec2<f32>(t, sample_volume(position(r, t)));
    }
    return prev;
}

// The compositing loop's state (`march`).
struct March {
    acc: Accum,
    t_prev: f32,
    v_prev: f32,
    i: u32,
    terminated: bool,
    crossed: bool,
};

// The compositing loop from segment (*st).i on. With `to_crossing` (iso layers, ISO_SPLIT) it
// stops at the first sample pair that brackets an iso value, before that iteration changes
// anything, so the full loop then takes it from the same state: the same image bit for bit.
// llvmpipe (Mesa 22) runs every branch of a loop body under a lane mask, so the refinement and
// the shaded hits cost at every sample of the full loop, crossing or not; the first loop has
// neither. An opaque layer ends a ray at its first hit, so the full loop then runs a sample or
// two; behind a translucent one it runs the rest of the ray (docs/PERFORMANCE.md "Iso layers").
//
// With skipping, the outer loop takes one macrocell a pass: it looks the cell of sample i up
// once, and the inner loop samples the cell's segments without lookups (on llvmpipe the leap's
// code would otherwise run at every sample, taken or not). A sample in an empty cell is the
// inner loop's only one: its crossing test is made, and the outer loop leaps past the cell.
fn march(st: ptr<function, March>, r: Ray, t0: f32, t1: f32, n: u32, dt: f32, j: f32, to_crossing: bool) {
    var acc = (*st).acc;
    var t_prev = (*st).t_prev;
    var v_prev = (*st).v_prev;
    var terminated = false;
    var crossed = false;
    var i = (*st).i;
    // Refined: c0 and c1 the classified samples of segments k0 and k0 + 1 (c1 once `n1`), taken
    // before the segment is composited; c2 the one of k0 + 2, taken during it; `q` the
    // sub-segment being taken (REFINE_STEPS: none). Sub-segment s is sampled at (s + u) / K of
    // the segment, sub-segment s_m at the segment's own sample (its offset j).
    var k0 = 0xffffffffu;
    var n1 = false;
    var c0 = vec4<f32>(0.0);
    var c1 = vec4<f32>(0.0);
    var c2 = vec4<f32>(0.0);
    // Their gradients, where a sample's value and gradient come in one fetch (VALUES) or a 2D
    // transfer function or gradient opacity takes them at the sample; and their
    // gradient-opacity factors (1 without it).
    var g0 = vec3<f32>(0.0);
    var g1 = vec3<f32>(0.0);
    var g2 = vec3<f32>(0.0);
    var f0 = 1.0;
    var f1 = 1.0;
    var f2 = 1.0;
    var q = REFINE_STEPS;
    let s_m = min(u32(floor(j * f32(REFINE_STEPS))), REFINE_STEPS - 1u);
    let u = j * f32(REFINE_STEPS) - f32(s_m);
    loop {
        if (i >= n) {
            break;
        }
        // The segments this pass samples, i … end − 1; `leap`: the first past an empty cell.
        var end = n;
        var leap = 0u;
        // A pass of one segment in an empty cell: its sample has no opacity.
        var pass_empty = false;
        if (SKIP) {
            let c = cell_of(position(r, sample_t(t0, t1, dt, i, j)));
            var next = max(u32(ceil((cell_exit(r, c) - t0) / dt - j)), i + 1u);
            let empty = textureLoad(occupancy, c, 0).r == 0u;
            // Walk on through the following cells of the same kind, where a step costs a cell
            // lookup, not a pass of the sampling loop: an occupied run is sampled in one inner
            // loop, an empty run leapt at once (the same samples leapt, the same image). With iso
            // layers an empty run goes on only through neighbouring cells: their ranges share
            // the voxels of their aprons and hold no iso value, so every value in them lies on
            // the same side of each one, and no crossing test the run leaves out could find one.
            var c_cur = c;
            loop {
                if (next >= n) {
                    break;
                }
                let c_next = cell_of(position(r, sample_t(t0, t1, dt, next, j)));
                if ((textureLoad(occupancy, c_next, 0).r == 0u) != empty) {
                    break;
                }
                if (LAYERS > 0u && empty && any(abs(c_next - c_cur) > vec3<i32>(1))) {
                    break;
                }
                c_cur = c_next;
                next = max(u32(ceil((cell_exit(r, c_next) - t0) / dt - j)), next + 1u);
            }
            if (REFINE && empty) {
                // Refined: the run's last segment is drawn, not leapt, for its sub-segments may
                // lie past the cells and the next sample decides whether it takes them (every
                // segment before it has its sample and the next one's in the cells: nothing).
                next -= 1u;
            }
            if (empty && next > i) {
                // Nothing in the cells has opacity or an iso value: leap to the first sample
                // past them. Iso layers keep exact crossings: the first and last samples of the
                // leap are taken.
                leap = next;
                end = i + 1u;
            } else if (empty) {
                end = i + 1u;
                pass_empty = true;
            } else {
                end = min(next, n);
            }
        }
        if (REFINE) {
            // Refined segments (src/render.rs `Sampling::Refined`; the reference: src/cpu). One
            // sample an iteration, whatever it is for, so lanes that refine and lanes that do
            // not run the same code (llvmpipe runs a branch any lane takes in every lane). A
            // segment's sample and the next one's are taken before it (the first of a ray, or of
            // a pass after a leap, primed) and decide whether it is drawn from its sample in one
            // iteration, or from REFINE_STEPS sub-segments in as many: the sub-segment at the
            // segment's sample is drawn from it, and that iteration takes the sample two ahead.
            loop {
                if (i >= end || (SKIP && leap > 0u)) {
                    break;
                }
                let a0 = t0 + f32(i) * dt;
                let seg = min(a0 + dt, t1) - a0;
                let ti = sample_t(t0, t1, dt, i, j);
                let ready = k0 == i && n1;
                if (!ready && k0 != i && pass_empty) {
                    // In an empty cell: nothing to take.
                    k0 = i;
                    c0 = vec4<f32>(0.0);
                    n1 = false;
                }
                let prime0 = !ready && k0 != i;
                let prime1 = !ready && k0 == i;
                if (ready && q == REFINE_STEPS) {
                    // Opacities over one step (the table's, times the gradient-opacity factor:
                    // what is composited), the next one's where there is one.
                    let a_next = select(0.0, c1.a * f1, i + 1u < n);
                    if (max(c0.a * f0, a_next) > REFINE_OPACITY && acc.alpha < REFINE_BELOW_ALPHA) {
                        q = 0u;
                    }
                }
                let sub = ready && q < REFINE_STEPS;
                let whole = ready && q == REFINE_STEPS;
                let own = whole || (sub && q == s_m);
                var tp = ti;
                if (prime1) {
                    tp = sample_t(t0, t1, dt, i + 1u, j);
                } else if (own) {
                    tp = sample_t(t0, t1, dt, i + 2u, j);
                } else if (sub) {
                    tp = a0 + (f32(q) + u) * (seg / f32(REFINE_STEPS));
                }
                let pp = position(r, tp);
                let vgp = sample_value_gradient(pp);
                // The sample's gradient where it comes with the value (VALUES), or the 2D
                // transfer function classifies with it, or gradient opacity's factor needs it
                // (the decision to refine takes the factor; a transparent sample's is never
                // used); else taken where composited, below.
                let at_sample = VALUES || TF2D || GRAD_OPACITY;
                var gp = vgp.xyz;
                if (TF2D && !VALUES) {
                    gp = sample_gradient(pp);
                }
                let cp = classify_with(vgp.w, gp);
                if (GRAD_OPACITY && !TF2D && !VALUES && cp.a > 0.0) {
                    gp = sample_gradient(pp);
                }
                let fp = gradient_factor_with(gp);
                // What this iteration composites: a sub-segment, or segment i from its sample.
                var cc = cp;
                var tc = tp;
                var len = seg / f32(REFINE_STEPS);
                if (own) {
                    cc = c0;
                    tc = ti;
                }
                if (whole) {
                    len = seg;
                }
                if (ready && cc.a > 0.0) {
                    var g = gp;
                    var f = fp;
                    if (own) {
                        g = g0;
                        f = f0;
                    }
                    if (!at_sample) {
                        g = sample_gradient(position(r, tc));
                    }
                    composite(&acc, shade_with(cc.rgb, g, r.dir), correct_opacity(cc.a, len) * f);
                }
                if (prime0) {
                    k0 = i;
                    c0 = cp;
                    g0 = gp;
                    f0 = fp;
                    n1 = false;
                }
                if (prime1) {
                    c1 = cp;
                    g1 = gp;
                    f1 = fp;
                    n1 = true;
                }
                if (own) {
                    c2 = cp;
                    g2 = gp;
                    f2 = fp;
                }
                var advance = whole;
                if (sub) {
                    q += 1u;
                    advance = q == REFINE_STEPS;
                }
                if (advance) {
                    c0 = c1;
                    c1 = c2;
                    g0 = g1;
                    g1 = g2;
                    f0 = f1;
                    f1 = f2;
                    k0 = i + 1u;
                    i += 1u;
                }
                if (params.early_termination != 0u && acc.alpha >= TERMINATION_ALPHA) {
                    terminated = true;
                    break;
                }
            }
        } else {
            loop {
                if (i >= end) {
                    break;
                }
                // Adaptive: the segment spans m aligned steps (src/render.rs); one step is the fixed
                // rule's segment.
                var m = 1u;
                var empty_cell = vec3<i32>(-1);
                if (ADAPTIVE) {
                    let c = cell_of(position(r, t0 + f32(i) * dt));
                    let o = textureLoad(occupancy, c, 0).r;
                    if (o == EMPTY_CELL) {
                        empty_cell = c;
                    } else {
                        m = min(max(o, 1u), 1u << min(countTrailingZeros(i), 31u));
                    }
                }
                var t = sample_t(t0, t1, dt, i, j);
                var long_seg = 0.0;
                if (m > 1u) {
                    let a = t0 + f32(i) * dt;
                    // Midpoint samples (adaptive segments take no other).
                    long_seg = min(a + f32(m) * dt, t1) - a;
                    t = a + j * long_seg;
                }
                let p = position(r, t);
                // Iso layers test every sample pair once, before the branch below: one copy of the
                // crossing code, where a leap and a sample in neighbouring lanes would otherwise run
                // two (a CPU rasterizer runs every branch any lane takes).
                var v = 0.0;
                var vg = vec4<f32>(0.0);
                if (LAYERS > 0u) {
                    vg = sample_value_gradient(p);
                    v = vg.w;
                    if (i > 0u || MID) {
                        if (to_crossing) {
                            if (crosses_any(v_prev, v)) {
                                // Iteration i again in the full loop, from the same state.
                                crossed = true;
                                break;
                            }
                        } else {
                            iso_hits(&acc, r, t_prev, v_prev, t, v);
                        }
                    }
                    t_prev = t;
                    v_prev = v;
                }
                if (SKIP && leap > 0u) {
                    break;
                }
                if (ADAPTIVE && empty_cell.x >= 0) {
                    // Out of an empty cell to the first one-step sample past it (src/render.rs): the
                    // samples leapt lie in it and are transparent; iso layers keep one-step brackets.
                    let next = min(ceil((cell_exit(r, empty_cell) - t0) / dt - j), f32(n));
                    if (next >= f32(i) + 1.0) {
                        let f = u32(next);
                        if (LAYERS > 0u) {
                            let prev = leap_prev(r, t0, t1, dt, j, i, f, n, vec2<f32>(t_prev, v_prev));
                            t_prev = prev.x;
                            v_prev = prev.y;
                        }
                        i = f;
                        continue;
                    }
                }
                if (LAYERS == 0u) {
                    vg = sample_value_gradient(p);
                    v = vg.w;
                }
                var c = vec4<f32>(0.0);
                var g = vec3<f32>(0.0);
                if (TF2D) {
                    g = gradient_or(p, vg);
                    c = classify_with(v, g);
                } else if (CLASSIFY) {
                    c = classify(v);
                }
                if (c.a > 0.0) {
                    let a0 = t0 + f32(i) * dt;
                    var seg = min(a0 + dt, t1) - a0;
                    if (m > 1u) {
                        seg = long_seg;
                    }
                    if (!TF2D) {
                        g = gradient_or(p, vg);
                    }
                    let rgb = shade_with(c.rgb, g, r.dir);
                    composite(&acc, rgb, correct_opacity(c.a, seg) * gradient_factor_with(g));
                }
                if (params.early_termination != 0u && acc.alpha >= TERMINATION_ALPHA) {
                    terminated = true;
                    break;
                }
                i += m;
            }
        }
        if (terminated || crossed) {
            break;
        }
        if (SKIP && leap > 0u) {
            if (LAYERS > 0u) {
                let prev = leap_prev(r, t0, t1, dt, j, i, leap, n, vec2<f32>(t_prev, v_prev));
                t_prev = prev.x;
                v_prev = prev.y;
            }
            i = leap;
        }
    }
    (*st).acc = acc;
    (*st).t_prev = t_prev;
    (*st).v_prev = v_prev;
    (*st).i = i;
    (*st).terminated = terminated;
    (*st).crossed = crossed;
}

// `j`: the sample offset within a segment (common/ray.wgsl `sample_offset`).
fn trace(r: Ray, j: f32) -> vec4<f32> {
    let span = ray_clip(r);
    let t0 = span.x;
    let t1 = span.y;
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
        var lo = 3.0e38;
        var hi = -3.0e38;
        for (var i = 0u; i < n; i++) {
            let t = sample_t(t0, t1, dt, i, j);
            let v = sample_volume(position(r, t));
            if (BLEND == BLEND_MAXIMUM) {
                m = max(m, v);
            } else if (BLEND == BLEND_MINIMUM) {
                m = min(m, v);
            } else {
                let a = t0 + f32(i) * dt;
                m += v * (min(a + dt, t1) - a);
                lo = min(lo, v);
                hi = max(hi, v);
            }
        }
        if (BLEND == BLEND_AVERAGE) {
            // A mean lies within its samples; rounding must not push it out (on a constant
            // volume the classification domain is one value, and a step past it changes the
            // colour).
            m = clamp(m / len, lo, hi);
        }
        let c = classify(m);
        return vec4<f32>(c.rgb * c.a + (1.0 - c.a) * params.background, c.a);
    }

    cap(&acc, r, span);
    if (PRE) {
        return trace_pre(acc, r, t0, t1, n, dt);
    }
    // Midpoint samples leave half a segment at each end: the entry value opens the first
    // crossing test and the exit value closes the last (src/render.rs).
    //
    // The entry value, and a LUT sample at it, are taken whatever the rule, even where nothing
    // reads them (only midpoint iso layers read v_prev; a start-of-segment loop sets it before
    // its first crossing test). On lavapipe a loop whose textures are first sampled inside it
    // ran up to twice as slow; with these two samples before it the post-classified loop is
    // faster on every scene measured and the images are the same bit for bit (figures in
    // docs/PERFORMANCE.md "Texture samples before the loop"; the cause is a reading of the
    // measurements: most likely the textures' descriptor loads then leave the loop). A
    // gradient-volume sample and an entry sample before the MIP loop gained nothing measurable.
    var t_prev = t0;
    var v_prev = sample_volume(position(r, t0));
    if (CLASSIFY && !TF2D) {
        let lut = classify(v_prev);
    }
    var st = March(acc, t_prev, v_prev, 0u, false, false);
    if (ISO_SPLIT && LAYERS > 0u) {
        march(&st, r, t0, t1, n, dt, j, true);
        if (st.crossed) {
            march(&st, r, t0, t1, n, dt, j, false);
        }
    } else {
        march(&st, r, t0, t1, n, dt, j, false);
    }
    acc = st.acc;
    if (MID && LAYERS > 0u && !st.terminated) {
        iso_hits(&acc, r, st.t_prev, st.v_prev, t1, sample_volume(position(r, t1)));
    }
    return over_background(acc);
}

@compute @workgroup_size(8, 8, 1)
fn cs_main(
    @builtin(workgroup_id) group: vec3<u32>,
    @builtin(local_invocation_id) local: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    // The dispatch's rows of workgroups in a stride coprime to their count, so that any run of
    // workgroups (what a CPU rasterizer hands one thread) holds rows from all over the band;
    // each row's workgroups stay side by side (neighbours share the volume's cache lines).
    let group_row = (group.y * max(params.row_stride, 1u)) % groups.y;
    let id = vec2<u32>(group.x * 8u + local.x, group_row * 8u + local.y);
    // A dispatch covers rows params.first_row … params.end_row (0: to the image's last): a
    // pixel is the same in any band.
    let y = id.y + params.first_row;
    if (id.x >= params.width || y >= params.height || (params.end_row != 0u && y >= params.end_row)) {
        return;
    }
    let r = camera_ray(f32(id.x) + 0.5, f32(y) + 0.5);
    var j = -1.0;
    if (params.jitter != 0u) {
        j = pixel_jitter(id.x, y);
    }
    // Rows of 256 bytes a multiple (a buffer-to-texture copy's row alignment).
    let pitch = (params.width + 15u) / 16u * 16u;
    output[id.y * pitch + id.x] = trace(r, sample_offset(j));
}
