// Volume sampling in render space (the box centred on the origin).

#include "common/params.wgsl"

fn texcoord_from_render(p: vec3<f32>) -> vec3<f32> {
    return (p + params.half) * params.inv_size;
}

fn sample_volume(p: vec3<f32>) -> f32 {
    return textureSampleLevel(volume_tex, volume_sampler, texcoord_from_render(p), 0.0).r;
}
