// Volume sampling from a brick pool (src/gpu/bricked.rs): the volume's levels cut into bricks,
// the resident ones held in slots of one 3D texture (`volume_tex`, the pool), each slot the
// brick plus a one-voxel apron on every side (its neighbours' voxels, or the edge voxel repeated
// at the volume's edge), so the pool's trilinear filter reads the same eight voxels as a texture
// of the whole level would. The page table has one entry per brick of the finest level: the
// finest level resident there (and the slot of its brick that covers the region, src/bricking.rs
// `BrickGrid::cover`), or that the region is empty under the current settings (every sample in
// it is transparent: a value inside its range stands for it), or that no level holds it yet.
// One lookup a sample. A pool is sampled only by compute shaders, which read both buffers as
// storage.
//
// An entry shader includes this file before the shared code, which then finds `sample_volume`
// here instead of in common/sampling.wgsl.
#provides "common/sampling.wgsl"

#include "common/params.wgsl"

// The finest level's brick grid, the pool's size, the stand-in for missing regions.
struct Bricking {
    // The finest level's last voxel index per axis (dims - 1).
    top: vec3<f32>,
    // The texture value of a sample no level holds yet.
    missing: f32,
    // The finest level's brick side in voxels per axis.
    brick: vec3<f32>,
    pad0: u32,
    // Its bricks per axis.
    grid: vec3<u32>,
    pad1: u32,
    // 1 / the pool's size in texels.
    inv_pool: vec3<f32>,
    pad2: u32,
};

// Two vec4s per finest-level brick: (k, state), (d, value). State PAGE_MISSING, PAGE_EMPTY (value:
// the stand-in) or PAGE_RESIDENT: a sample at finest-level voxel coordinate u0 is the pool's
// texel u0 * k + d (k: 1 / the level's scale factor, d: where the covering brick's slot lies,
// apron included; src/gpu/bricked.rs `BrickedScene::entry`).
@group(0) @binding(6) var<storage, read> pages: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read> bricking: Bricking;

// The plain texture mapping, for textures on the finest grid (unused with a pool: gradients are
// taken by central differences, common/gradient.wgsl).
fn texcoord_from_render(p: vec3<f32>) -> vec3<f32> {
    return (p + params.half) * params.inv_size;
}

// The finest-level coordinate is clamped to its voxel centres, as a whole-volume texture's
// clamp-to-edge sampler does; a sample past the volume's edge (central differences near a face)
// then stays inside its brick's slot instead of reaching the next slot's texels.
fn sample_volume(p: vec3<f32>) -> f32 {
    let u0 = clamp((p + params.half) / params.spacing - 0.5, vec3<f32>(0.0), bricking.top);
    let g = bricking.grid;
    let b = min(vec3<u32>(u0 / bricking.brick), g - 1u);
    let i = 2u * (b.x + g.x * (b.y + g.y * b.z));
    let e = pages[i];
    let f = pages[i + 1u];
    if (e.w == PAGE_RESIDENT) {
        let texel = u0 * e.xyz + f.xyz;
        return textureSampleLevel(volume_tex, volume_sampler, texel * bricking.inv_pool, 0.0).r;
    }
    if (e.w == PAGE_EMPTY) {
        return f.w;
    }
    return bricking.missing;
}
