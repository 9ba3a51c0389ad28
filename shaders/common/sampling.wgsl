// Volume sampling in render space (the box centred on the origin).

#include "common/params.wgsl"

fn texcoord_from_render(p: vec3<f32>) -> vec3<f32> {
    return (p + params.half) * params.inv_size;
}

fn sample_volume(p: vec3<f32>) -> f32 {
    return textureSampleLevel(volume_tex, volume_sampler, texcoord_from_render(p), 0.0).r;
}

// Central differences of step grad_h per axis, in texture value per world unit.
fn gradient(p: vec3<f32>) -> vec3<f32> {
    let h = params.grad_h;
    let dx = sample_volume(p + vec3<f32>(h.x, 0.0, 0.0)) - sample_volume(p - vec3<f32>(h.x, 0.0, 0.0));
    let dy = sample_volume(p + vec3<f32>(0.0, h.y, 0.0)) - sample_volume(p - vec3<f32>(0.0, h.y, 0.0));
    let dz = sample_volume(p + vec3<f32>(0.0, 0.0, h.z)) - sample_volume(p - vec3<f32>(0.0, 0.0, h.z));
    return vec3<f32>(dx, dy, dz) / (2.0 * h);
}
