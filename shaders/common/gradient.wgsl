// Central-difference gradients of the volume, through whichever `sample_volume` the entry shader
// samples with (common/sampling.wgsl, or common/bricks.wgsl for a brick pool).

#include "common/params.wgsl"
#include "common/sampling.wgsl"

// Central differences of step grad_h per axis, in texture value per world unit.
fn gradient(p: vec3<f32>) -> vec3<f32> {
    let h = params.grad_h;
    let dx = sample_volume(p + vec3<f32>(h.x, 0.0, 0.0)) - sample_volume(p - vec3<f32>(h.x, 0.0, 0.0));
    let dy = sample_volume(p + vec3<f32>(0.0, h.y, 0.0)) - sample_volume(p - vec3<f32>(0.0, h.y, 0.0));
    let dz = sample_volume(p + vec3<f32>(0.0, 0.0, h.z)) - sample_volume(p - vec3<f32>(0.0, 0.0, h.z));
    return vec3<f32>(dx, dy, dz) / (2.0 * h);
}
