// Blinn-Phong with a headlight, two-sided. A gradient too short to normalize is shaded as
// facing the light (ambient + diffuse), never normalized into NaN.

#include "common/params.wgsl"
#include "common/sampling.wgsl"

fn shade(color: vec3<f32>, p: vec3<f32>, view_dir: vec3<f32>) -> vec3<f32> {
    if (!SHADING) {
        return color;
    }
    let g = gradient(p);
    let span = max(abs(params.tex_hi - params.tex_lo), 1e-30);
    let g_voxel = g * params.spacing / span;
    var diffuse = 1.0;
    var specular = 0.0;
    if (length(g_voxel) >= MIN_GRADIENT) {
        let n = normalize(g);
        let c = abs(dot(n, -view_dir));
        diffuse = c;
        specular = pow(c, params.shininess);
    }
    return color * (params.ambient + params.diffuse * diffuse) + vec3<f32>(params.specular * specular);
}
