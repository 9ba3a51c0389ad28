// A bare trilinear-sampling probe: the speed ceiling a ray caster is measured against.
// One invocation a pixel; `samples` trilinear fetches along +z through the texture, composited
// front to back with a constant opacity per sample. No shading, no LUT, no early termination.

struct Probe {
    width: u32,
    height: u32,
    samples: u32,
    _pad: u32,
};

@group(0) @binding(0) var<uniform> probe: Probe;
@group(0) @binding(1) var volume_tex: texture_3d<f32>;
@group(0) @binding(2) var volume_sampler: sampler;
@group(0) @binding(3) var output: texture_storage_2d<rgba32float, write>;

@compute @workgroup_size(8, 8, 1)
fn cs_main(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= probe.width || id.y >= probe.height) {
        return;
    }
    let uv = (vec2<f32>(id.xy) + 0.5) / vec2<f32>(f32(probe.width), f32(probe.height));
    var c = 0.0;
    var a = 0.0;
    let dz = 1.0 / f32(probe.samples);
    for (var i = 0u; i < probe.samples; i++) {
        let v = textureSampleLevel(volume_tex, volume_sampler, vec3<f32>(uv, (f32(i) + 0.5) * dz), 0.0).r;
        let alpha = 0.01 * v;
        c += (1.0 - a) * alpha * v;
        a += (1.0 - a) * alpha;
    }
    textureStore(output, vec2<i32>(id.xy), vec4<f32>(c, c, c, a));
}
