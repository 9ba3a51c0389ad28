// The frame's parameters bound as a uniform buffer (the slicing shaders' binding;
// shaders/slice_transient.wgsl provides this file with a storage binding in its place).

#include "common/params.wgsl"

@group(0) @binding(0) var<uniform> params: Params;
