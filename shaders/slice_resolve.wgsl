// Resolve pass of the slicing methods' MIP / MinIP / average: classify the blended value
// (rule 7 of src/render.rs) and composite it once over the background.

#include "common/params.wgsl"
#include "common/classify.wgsl"

// The parameters in a read-only storage buffer: Mesa's lavapipe folds uniform-buffer values
// that steer branches into the shader and compiles it again for every new value, which made
// each new camera cost a shader compile (src/gpu/mod.rs `common_layout_entries`).
@group(0) @binding(0) var<storage, read> params: Params;

@group(0) @binding(4) var accumulated: texture_2d<f32>;
@group(0) @binding(5) var output: texture_storage_2d<rgba32float, write>;

@compute @workgroup_size(8, 8, 1)
fn cs_main(@builtin(global_invocation_id) id: vec3<u32>) {
    // A dispatch covers rows params.first_row … params.end_row (0: to the image's last): a
    // band of a progressive rendering.
    let y = id.y + params.first_row;
    if (id.x >= params.width || y >= params.height || (params.end_row != 0u && y >= params.end_row)) {
        return;
    }
    let xy = vec2<i32>(i32(id.x), i32(y));
    let a = textureLoad(accumulated, xy, 0);
    var out = vec4<f32>(params.background, 0.0);
    var covered = a.a > 0.0;
    var m = a.r;
    if (BLEND == BLEND_AVERAGE) {
        covered = a.g > 0.0;
        m = a.r / max(a.g, 1e-30);
    }
    if (covered) {
        let c = classify(m);
        out = vec4<f32>(c.rgb * c.a + (1.0 - c.a) * params.background, c.a);
    }
    textureStore(output, xy, out);
}
