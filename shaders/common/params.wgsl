// Per-frame parameters shared by every method: `Params` in src/gpu/params.rs, a #[repr(C)]
// struct whose layout a test checks against this one through naga.

#include "generated/constants.wgsl"

struct Params {
    eye: vec3<f32>,
    orthographic: u32,
    forward: vec3<f32>,
    width: u32,
    right: vec3<f32>,
    height: u32,
    up: vec3<f32>,
    max_steps: u32,
    half: vec3<f32>,
    // Step between samples in world units.
    step: f32,
    // 1 / box size: texcoord = (p + half) * inv_size.
    inv_size: vec3<f32>,
    // Length of one voxel (the smallest spacing), the reference length of TF opacities.
    voxel: f32,
    // Central-difference step per axis in world units.
    grad_h: vec3<f32>,
    jitter: u32,
    spacing: vec3<f32>,
    blend: u32,
    background: vec3<f32>,
    early_termination: u32,
    // Texture values of the volume's range ends.
    tex_lo: f32,
    tex_hi: f32,
    shading: u32,
    layer_count: u32,
    ambient: f32,
    diffuse: f32,
    specular: f32,
    shininess: f32,
    // Iso values in texture units, and opacities.
    layer_value: vec4<f32>,
    layer_opacity: vec4<f32>,
    layer_color: array<vec4<f32>, 4>,
    // Slicing: the slices' unit normal, and whether opacity is corrected for the path length
    // along each pixel's ray between slices (1) or taken for the slice distance (0, as the
    // classic methods do).
    slice_normal: vec3<f32>,
    correct_path: u32,
    // Ray casting and slicing's resolve pass: the image row of the dispatch's first row (a
    // band of a progressive rendering; 0 for the whole image).
    first_row: u32,
    // Whether a crop box smaller than the volume's box or a clip plane is set: slicing discards
    // fragments outside (rays are clipped to crop_lo … crop_hi, the box itself when nothing is
    // cropped, and to the clip planes either way).
    crop_active: u32,
    // Clip planes in use, and whether their cut faces are capped (src/render.rs `Clip`).
    clip_count: u32,
    cap: u32,
    crop_lo: vec3<f32>,
    pad3: u32,
    crop_hi: vec3<f32>,
    pad4: u32,
    // Unit normal and offset of each clip plane: kept where n·p <= d.
    clip: array<vec4<f32>, MAX_CLIP_PLANES>,
    // Gradient opacity (src/transfer `GradientOpacity`): points (gradient, factor), two to a
    // vec4, gradients in data units per world unit; grad_scale turns texture units into data
    // units.
    grad_points: array<vec4<f32>, GRAD_POINT_VEC4S>,
    grad_count: u32,
    grad_scale: f32,
    // Ray casting and slicing's resolve pass: the row after the dispatch's last (a band of a
    // progressive rendering; 0 for the whole image).
    end_row: u32,
    // Ray casting: the dispatch's rows of workgroups taken in this stride, coprime to their
    // count (0 or 1: top to bottom).
    row_stride: u32,
};

// Pipeline variants: code a scene does not need is compiled out, not branched around (a software
// rasterizer runs both sides of a branch under a mask, so a skipped branch still costs).
override SHADING: bool = false;
override LAYERS: u32 = 0u;
override BLEND: u32 = 0u;
// Samples at segment midpoints (src/render.rs `SampleAt::Mid`) rather than at their starts.
override MID: bool = false;
// Samples are classified; false when the classification is transparent everywhere (iso layers
// alone), so no LUT lookup is made.
override CLASSIFY: bool = true;
// Gradient opacity multiplies each sample's opacity (common/shading.wgsl `gradient_factor`).
override GRAD_OPACITY: bool = false;
// The 2D transfer function classifies composited samples (common/classify.wgsl `classify_with`).
override TF2D: bool = false;

// Blend codes, TERMINATION_ALPHA, MIN_GRADIENT, ISO_REFINEMENTS, CELL: generated/constants.wgsl,
// written from the Rust constants by src/gpu/shaders.rs.

// `params` itself (group 0, binding 0) is declared by each entry shader: compute shaders read it
// from a read-only storage buffer, the slicing rasterizer from a uniform buffer
// (src/gpu/mod.rs `common_layout_entries`).
@group(0) @binding(1) var volume_tex: texture_3d<f32>;
@group(0) @binding(2) var volume_sampler: sampler;
