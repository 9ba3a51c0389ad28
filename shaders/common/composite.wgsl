// Front-to-back compositing with premultiplied colour.

#include "common/params.wgsl"

struct Accum {
    color: vec3<f32>,
    alpha: f32,
};

fn composite(acc: ptr<function, Accum>, rgb: vec3<f32>, a: f32) {
    let w = (1.0 - (*acc).alpha) * a;
    (*acc).color += w * rgb;
    (*acc).alpha += w;
}

fn over_background(acc: Accum) -> vec4<f32> {
    return vec4<f32>(acc.color + (1.0 - acc.alpha) * params.background, acc.alpha);
}
