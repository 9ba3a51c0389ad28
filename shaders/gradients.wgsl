// The gradient volume (src/gpu/gradients.rs): common/sampling.wgsl's central differences at every
// voxel centre, stored as texture value per voxel along each axis (the shader divides by the
// spacing), so one filtered fetch replaces six when shading samples it.

#include "common/params.wgsl"
#include "common/gradient.wgsl"

// The parameters in a read-only storage buffer: Mesa's lavapipe folds uniform-buffer values
// that steer branches into the shader and compiles it again for every new value, which made
// each new camera cost a shader compile (src/gpu/mod.rs `common_layout_entries`).
@group(0) @binding(0) var<storage, read> params: Params;

@group(0) @binding(4) var gradients_out: texture_storage_3d<rgba16float, write>;
// A gradient volume that holds each voxel's value beside its gradient (src/gpu/gradients.rs
// `holds_values`): the ray caster takes both in one fetch.
@group(0) @binding(6) var gradients_values_out: texture_storage_3d<rgba32float, write>;
// The first voxel of this dispatch's slab (src/gpu/gradients.rs `Pacing::slab`), at a dynamic
// offset.
@group(0) @binding(5) var<storage, read> slab_origin: vec4<u32>;

// The voxel of an invocation, and its gradient; `valid` false past the volume.
struct Voxel {
    id: vec3<u32>,
    g: vec3<f32>,
    valid: bool,
};

fn voxel(gid: vec3<u32>) -> Voxel {
    let dims = textureDimensions(volume_tex);
    let id = gid + slab_origin.xyz;
    if (any(id >= dims)) {
        return Voxel(id, vec3<f32>(0.0), false);
    }
    let p = (vec3<f32>(id) + 0.5) * params.spacing - params.half;
    return Voxel(id, gradient(p) * params.spacing, true);
}

@compute @workgroup_size(4, 4, 4)
fn cs_main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let v = voxel(gid);
    if (v.valid) {
        textureStore(gradients_out, vec3<i32>(v.id), vec4<f32>(v.g, 0.0));
    }
}

// The value is the volume's texel, which filters as the volume's own samples do.
@compute @workgroup_size(4, 4, 4)
fn cs_values(@builtin(global_invocation_id) gid: vec3<u32>) {
    let v = voxel(gid);
    if (v.valid) {
        let value = textureLoad(volume_tex, vec3<i32>(v.id), 0).r;
        textureStore(gradients_values_out, vec3<i32>(v.id), vec4<f32>(v.g, value));
    }
}
