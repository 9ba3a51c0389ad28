// Rays: the camera ray through a pixel, entry and exit of the box, the jitter pattern.

#include "common/params.wgsl"

struct Ray {
    origin: vec3<f32>,
    dir: vec3<f32>,
};

fn position(r: Ray, t: f32) -> vec3<f32> {
    return r.origin + r.dir * t;
}

fn camera_ray(x: f32, y: f32) -> Ray {
    let ndc_x = 2.0 * x / f32(params.width) - 1.0;
    let ndc_y = 1.0 - 2.0 * y / f32(params.height);
    var r: Ray;
    if (params.orthographic != 0u) {
        r.origin = params.eye + params.right * ndc_x + params.up * ndc_y;
        r.dir = params.forward;
    } else {
        r.origin = params.eye;
        r.dir = normalize(params.forward + params.right * ndc_x + params.up * ndc_y);
    }
    return r;
}

// The ray's span inside the crop box (the volume's box when nothing is cropped) and on the kept
// side of every clip plane (src/render.rs `ray_span`): (t0, t1, the plane it enters through or
// -1). t1 <= t0 is a miss.
fn ray_clip(r: Ray) -> vec3<f32> {
    let box_span = ray_aabb(r.origin, r.dir, params.crop_lo, params.crop_hi);
    var t0 = box_span.x;
    var t1 = box_span.y;
    var entry = -1.0;
    for (var k = 0u; k < params.clip_count; k++) {
        let n = params.clip[k].xyz;
        let denom = dot(n, r.dir);
        let num = params.clip[k].w - dot(n, r.origin);
        if (abs(denom) < 1e-12) {
            if (num < 0.0) {
                t1 = -1.0;
            }
            continue;
        }
        let t = num / denom;
        if (denom < 0.0) {
            if (t > t0) {
                t0 = t;
                entry = f32(k);
            }
        } else {
            t1 = min(t1, t);
        }
    }
    return vec3<f32>(t0, t1, entry);
}

fn ray_crop(r: Ray) -> vec2<f32> {
    return ray_clip(r).xy;
}

// Slab test with direction components kept away from zero (same sign), so nothing divides by
// zero: WGSL may assume no Inf/NaN. Returns (t0, t1) clipped to t >= 0; t1 <= t0 is a miss.
// The box is [lo, hi] (src/render.rs `ray_aabb`).
fn ray_aabb(o: vec3<f32>, d: vec3<f32>, lo: vec3<f32>, hi: vec3<f32>) -> vec2<f32> {
    let eps = 1e-12;
    let sd = select(d, select(vec3<f32>(eps), vec3<f32>(-eps), d < vec3<f32>(0.0)), abs(d) < vec3<f32>(eps));
    let inv = 1.0 / sd;
    let ta = (lo - o) * inv;
    let tb = (hi - o) * inv;
    let tmin = min(ta, tb);
    let tmax = max(ta, tb);
    let t0 = max(max(max(tmin.x, tmin.y), tmin.z), 0.0);
    let t1 = min(min(tmax.x, tmax.y), tmax.z);
    return vec2<f32>(t0, t1);
}

// The sample of segment i of [t0, t1] cut into segments of dt, `offset` into the segment
// (src/render.rs `sample_t`): from t0 + i dt by offset × dt (start) or × the segment's length.
fn sample_t(t0: f32, t1: f32, dt: f32, i: u32, offset: f32) -> f32 {
    if (MID) {
        let a = t0 + f32(i) * dt;
        return a + offset * (min(a + dt, t1) - a);
    }
    return min(t0 + (f32(i) + offset) * dt, t1);
}

// The sample offset of src/render.rs `sample_offset`: `jitter` in [0, 1) or -1 for none.
fn sample_offset(jitter: f32) -> f32 {
    if (MID) {
        if (jitter < 0.0) {
            return 0.5;
        }
        return 0.5 + MID_JITTER_SPREAD * (jitter - 0.5);
    }
    return max(jitter, 0.0);
}

fn pixel_jitter(x: u32, y: u32) -> f32 {
    return fract(52.9829189 * fract(0.06711056 * f32(x) + 0.00583715 * f32(y)));
}
