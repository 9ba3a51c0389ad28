//! The per-frame parameter block shared by every GPU method: [`Params`], a `#[repr(C)]` Pod
//! struct that is `Params` in `shaders/common/params.wgsl` field for field (a test compares the
//! two layouts through naga).

use glam::DVec3;

use super::texture::VolumeTexture;
use crate::camera::OrbitCamera;
use crate::render::{BlendMode, BoxGeometry, MAX_CLIP_PLANES, RenderSettings};
use crate::transfer::{MAX_GRADIENT_POINTS, MAX_LAYERS};

/// A `#[repr(C)]` Pod struct mirrored by a WGSL struct, with its field table for the layout test.
macro_rules! wgsl_struct {
    ($(#[$m:meta])* pub struct $name:ident { $($(#[$fm:meta])* pub $f:ident : $t:ty,)* }) => {
        $(#[$m])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
        pub struct $name { $($(#[$fm])* pub $f: $t,)* }

        impl $name {
            /// Name, byte offset and size of every field, to check against the WGSL struct.
            #[must_use]
            pub fn layout() -> Vec<(&'static str, usize, usize)> {
                vec![$((stringify!($f), std::mem::offset_of!($name, $f), std::mem::size_of::<$t>()),)*]
            }
        }
    };
}
pub(crate) use wgsl_struct;

wgsl_struct! {
    /// What one frame of any method needs: the camera, the box, the sampling and shading
    /// parameters, the iso layers, and the slicing methods' slice normal.
    pub struct Params {
        pub eye: [f32; 3],
        pub orthographic: u32,
        pub forward: [f32; 3],
        pub width: u32,
        pub right: [f32; 3],
        pub height: u32,
        pub up: [f32; 3],
        pub max_steps: u32,
        pub half: [f32; 3],
        /// Step between samples in world units.
        pub step: f32,
        pub inv_size: [f32; 3],
        /// One voxel (the smallest spacing).
        pub voxel: f32,
        pub grad_h: [f32; 3],
        pub jitter: u32,
        pub spacing: [f32; 3],
        pub blend: u32,
        pub background: [f32; 3],
        pub early_termination: u32,
        pub tex_lo: f32,
        pub tex_hi: f32,
        pub shading: u32,
        pub layer_count: u32,
        pub ambient: f32,
        pub diffuse: f32,
        pub specular: f32,
        pub shininess: f32,
        pub layer_value: [f32; 4],
        pub layer_opacity: [f32; 4],
        pub layer_color: [[f32; 4]; 4],
        pub slice_normal: [f32; 3],
        pub correct_path: u32,
        /// Ray casting and slicing's resolve pass: the image row of the dispatch's first row
        /// (a band of a progressive rendering; 0 for the whole image).
        pub first_row: u32,
        /// Whether a crop box smaller than the volume's box or a clip plane is set (slicing
        /// discards what lies outside; rays are clipped to `crop_lo`…`crop_hi` and the planes
        /// either way).
        pub crop_active: u32,
        /// Clip planes in use (the first `clip_count` of `clip`).
        pub clip_count: u32,
        /// Whether cut faces are capped (`RenderSettings::clip.cap`).
        pub cap: u32,
        /// The crop box in render space (the box itself when nothing is cropped).
        pub crop_lo: [f32; 3],
        pub pad3: u32,
        pub crop_hi: [f32; 3],
        pub pad4: u32,
        /// Clip planes, unit normal and offset: kept where n·p ≤ d.
        pub clip: [[f32; 4]; MAX_CLIP_PLANES],
        /// Gradient opacity: points (gradient, factor) two to a vec4, in data units per world
        /// unit; `grad_count` of them.
        pub grad_points: [[f32; 4]; MAX_GRADIENT_POINTS / 2],
        pub grad_count: u32,
        /// Data units per texture unit: |∇f| in data units from the texture's gradient.
        pub grad_scale: f32,
        /// Ray casting and slicing's resolve pass: the row after the dispatch's last (a band; 0
        /// for the whole image).
        pub end_row: u32,
        /// Ray casting: the dispatch's rows of workgroups are taken in this stride, coprime to
        /// their count (0 or 1: top to bottom; `raycast::row_stride`).
        pub row_stride: u32,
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

fn v3(v: DVec3) -> [f32; 3] {
    v.as_vec3().to_array()
}

impl Params {
    /// The parameters for one frame.
    #[must_use]
    pub fn new(
        volume: &VolumeTexture,
        geometry: &BoxGeometry,
        range: [f64; 2],
        camera: &OrbitCamera,
        settings: &RenderSettings,
        (width, height): (u32, u32),
        slices: Option<SliceParams>,
    ) -> Self {
        let f = camera.frame(geometry.radius(), width, height);
        let s = settings;
        let sh = &s.shading;
        let layers = &s.layers[..s.layers.len().min(MAX_LAYERS)];
        let layer = |k: usize| layers.get(k);
        let sp = slices.unwrap_or(SliceParams {
            normal: f.forward,
            correct_path: false,
        });
        let f32_of = |v: f64| v as f32;
        let crop = geometry.crop_bounds(&s.crop);
        Self {
            eye: v3(f.eye),
            orthographic: u32::from(f.orthographic),
            forward: v3(f.forward),
            width,
            right: v3(f.right),
            height,
            up: v3(f.up),
            max_steps: s.max_steps,
            half: v3(geometry.half),
            step: f32_of(s.step * geometry.voxel()),
            inv_size: v3(DVec3::ONE / (2.0 * geometry.half)),
            voxel: f32_of(geometry.voxel()),
            grad_h: v3(geometry.spacing * sh.gradient_step),
            jitter: u32::from(s.jitter),
            spacing: v3(geometry.spacing),
            blend: blend_code(s.blend),
            background: v3(DVec3::from_array(s.background)),
            early_termination: u32::from(s.early_termination),
            tex_lo: f32_of(volume.texture_from_data(range[0])),
            tex_hi: f32_of(volume.texture_from_data(range[1])),
            shading: u32::from(sh.enabled),
            layer_count: layers.len() as u32,
            ambient: f32_of(sh.ambient),
            diffuse: f32_of(sh.diffuse),
            specular: f32_of(sh.specular),
            shininess: f32_of(sh.shininess),
            layer_value: std::array::from_fn(|k| {
                layer(k).map_or(0.0, |l| f32_of(volume.texture_from_data(l.value)))
            }),
            layer_opacity: std::array::from_fn(|k| layer(k).map_or(0.0, |l| f32_of(l.opacity))),
            layer_color: std::array::from_fn(|k| {
                let c = layer(k).map_or([0.0; 3], |l| l.color);
                [f32_of(c[0]), f32_of(c[1]), f32_of(c[2]), 1.0]
            }),
            slice_normal: v3(sp.normal),
            correct_path: u32::from(sp.correct_path),
            first_row: 0,
            crop_active: u32::from(!s.crop.is_full() || !s.clip.is_empty()),
            crop_lo: v3(crop.0),
            crop_hi: v3(crop.1),
            pad3: 0,
            pad4: 0,
            grad_points: std::array::from_fn(|k| {
                let pt = |i: usize| {
                    s.gradient_opacity
                        .points
                        .get(i)
                        .map_or([0.0; 2], |p| [f32_of(p.gradient), f32_of(p.factor)])
                };
                let (a, b) = (pt(2 * k), pt(2 * k + 1));
                [a[0], a[1], b[0], b[1]]
            }),
            grad_count: s.gradient_opacity.points.len().min(MAX_GRADIENT_POINTS) as u32,
            grad_scale: {
                let tex_span =
                    volume.texture_from_data(range[1]) - volume.texture_from_data(range[0]);
                if tex_span.abs() > 0.0 {
                    f32_of((range[1] - range[0]) / tex_span)
                } else {
                    0.0
                }
            },
            end_row: 0,
            row_stride: 0,
            clip_count: s.clip.planes.len().min(MAX_CLIP_PLANES) as u32,
            cap: u32::from(s.clip.cap && !s.clip.planes.is_empty()),
            clip: std::array::from_fn(|k| {
                s.clip.planes.get(k).map_or([0.0; 4], |p| {
                    let (n, d) = p.unit();
                    [n.x as f32, n.y as f32, n.z as f32, d as f32]
                })
            }),
        }
    }
}
