//! The per-frame parameter block shared by every GPU method, written word by word in the order
//! of `Params` in `shaders/common/params.wgsl`.

use glam::DVec3;

use super::texture::VolumeTexture;
use crate::camera::OrbitCamera;
use crate::render::{BlendMode, BoxGeometry, RenderSettings};
use crate::transfer::MAX_LAYERS;

/// Words in the block.
pub const WORDS: usize = 76;

struct Words(Vec<u32>);

impl Words {
    fn f(&mut self, v: f64) -> &mut Self {
        self.0.push((v as f32).to_bits());
        self
    }
    fn u(&mut self, v: u32) -> &mut Self {
        self.0.push(v);
        self
    }
    fn v3(&mut self, v: DVec3) -> &mut Self {
        self.f(v.x).f(v.y).f(v.z)
    }
}

/// The shader's code for a blend mode.
#[must_use]
pub fn blend_code(b: BlendMode) -> u32 {
    match b {
        BlendMode::Composite => 0,
        BlendMode::Maximum => 1,
        BlendMode::Minimum => 2,
        BlendMode::Average => 3,
    }
}

/// Slicing parameters: the slices' unit normal and whether opacity follows the path length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SliceParams {
    pub normal: DVec3,
    pub correct_path: bool,
}

/// The parameter words for one frame.
#[must_use]
pub fn words(
    volume: &VolumeTexture,
    geometry: &BoxGeometry,
    range: [f64; 2],
    camera: &OrbitCamera,
    settings: &RenderSettings,
    (width, height): (u32, u32),
    slices: Option<SliceParams>,
) -> Vec<u32> {
    let f = camera.frame(geometry.radius(), width, height);
    let s = settings;
    let mut w = Words(Vec::with_capacity(WORDS));
    w.v3(f.eye).u(u32::from(f.orthographic));
    w.v3(f.forward).u(width);
    w.v3(f.right).u(height);
    w.v3(f.up).u(s.max_steps);
    w.v3(geometry.half).f(s.step * geometry.voxel());
    w.v3(DVec3::ONE / (2.0 * geometry.half)).f(geometry.voxel());
    w.v3(geometry.spacing * s.shading.gradient_step)
        .u(u32::from(s.jitter));
    w.v3(geometry.spacing).u(blend_code(s.blend));
    w.v3(DVec3::from_array(s.background))
        .u(u32::from(s.early_termination));
    let layers = &s.layers[..s.layers.len().min(MAX_LAYERS)];
    w.f(volume.texture_from_data(range[0]))
        .f(volume.texture_from_data(range[1]))
        .u(u32::from(s.shading.enabled))
        .u(layers.len() as u32);
    let sh = &s.shading;
    w.f(sh.ambient).f(sh.diffuse).f(sh.specular).f(sh.shininess);
    for k in 0..MAX_LAYERS {
        w.f(layers
            .get(k)
            .map_or(0.0, |l| volume.texture_from_data(l.value)));
    }
    for k in 0..MAX_LAYERS {
        w.f(layers.get(k).map_or(0.0, |l| l.opacity));
    }
    for k in 0..MAX_LAYERS {
        let c = layers.get(k).map_or([0.0; 3], |l| l.color);
        w.f(c[0]).f(c[1]).f(c[2]).f(1.0);
    }
    w.u(super::raycast::LUT_SIZE as u32).u(0).u(0).u(0);
    let sp = slices.unwrap_or(SliceParams {
        normal: f.forward,
        correct_path: false,
    });
    w.v3(sp.normal).u(u32::from(sp.correct_path));
    debug_assert_eq!(w.0.len(), WORDS);
    w.0
}
