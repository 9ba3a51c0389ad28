// Texture slicing for an image drawn once (the coarse images of a moving view): shaders/slice.wgsl
// with the frame's parameters read from a read-only storage buffer. Lavapipe inlines the values
// of a uniform buffer that steer branches into the shader and compiles a variant for each new
// set: about 100 ms for the slicing shader, paid by every new camera. Values in storage are
// read, not inlined, so one compiled pipeline draws every view, at a higher cost per fragment
// (docs/PERFORMANCE.md); full-quality images, drawn band after band from one camera, keep the
// uniform binding.

#provides "common/params_uniform.wgsl"
#include "common/params.wgsl"

@group(0) @binding(0) var<storage, read> params: Params;

#include "slice.wgsl"
