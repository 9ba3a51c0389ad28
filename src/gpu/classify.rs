//! Classification on the GPU, its own module and bind group (group 1 in every method, declared
//! by `shaders/common/classify.wgsl`): the 1D LUT over the volume's range and the segment length
//! its opacities are corrected for. A method samples `classify(value)` and corrects a segment
//! of another length with `correct_opacity`; it never builds or keys a table itself.
//!
//! The one place the GPU applies the step rule (`transfer::segment_opacity`): for compositing,
//! a table's opacities are pre-corrected for the nominal step, α_Δ = 1 − (1 − α)^(Δ / voxel), so
//! a full segment needs no `pow`; the
//! table carries that Δ (world units) to the shader, and [`ClassKey`] holds it, so a cache
//! keyed by it can never pair a table with another step.
//!
//! Pre-integrated classification (`crate::transfer::preintegrate`) adds a 2D table (binding 3)
//! of segment integrals for the nominal step, looked up by `preintegrated(front, back, len)`;
//! a 1×1 placeholder when segments are post-classified.

use wgpu::util::DeviceExt;

use super::GpuContext;
use super::texture::VolumeTexture;
use crate::render::{BlendMode, BoxGeometry, RenderSettings};
use crate::transfer::Classification;
use crate::transfer::preintegrate::PreTable;

/// LUT entries (over the volume's range).
pub const LUT_SIZE: usize = 4096;

super::params::wgsl_struct! {
    /// `Classification` in `shaders/common/classify.wgsl`.
    pub struct ClassParams {
        /// Texture values of the LUT's domain ends.
        pub tex_lo: f32,
        pub tex_hi: f32,
        /// The segment length (world units) the LUT's opacities are corrected for.
        pub corrected_step: f32,
        pub size: u32,
        /// Nodes per axis of the pre-integration table (1: none).
        pub pre_size: u32,
        pub pad0: u32,
        pub pad1: u32,
        pub pad2: u32,
    }
}

/// What a table depends on: the classification, whether opacities are corrected (compositing)
/// and for which segment length (f32 bits of the world-unit step, as the shader gets it).
#[derive(Debug, Clone, PartialEq)]
pub struct ClassKey {
    pub classification: Classification,
    pub corrected: bool,
    pub step_bits: u32,
    /// Whether the table of pre-integrated segments is built.
    pub pre: bool,
}

impl ClassKey {
    #[must_use]
    pub fn of(settings: &RenderSettings, geometry: &BoxGeometry) -> Self {
        Self {
            classification: settings.classification.clone(),
            corrected: settings.blend == BlendMode::Composite,
            step_bits: corrected_step(settings, geometry).to_bits(),
            pre: settings.pre_integrated(),
        }
    }

    /// Whether a table of this key serves these settings (`*self == Self::of(…)`, without
    /// cloning).
    #[must_use]
    pub fn matches(&self, settings: &RenderSettings, geometry: &BoxGeometry) -> bool {
        self.classification == settings.classification
            && self.corrected == (settings.blend == BlendMode::Composite)
            && self.step_bits == corrected_step(settings, geometry).to_bits()
            && self.pre == settings.pre_integrated()
    }
}

/// The segment length the shader gets: the nominal step in world units.
fn corrected_step(settings: &RenderSettings, geometry: &BoxGeometry) -> f32 {
    (settings.step * geometry.voxel()) as f32
}

/// The LUT's entries for these settings over `range`: the classification, with opacities
/// corrected for the step when compositing.
#[must_use]
pub fn lut_entries(settings: &RenderSettings, range: [f64; 2]) -> Vec<[f32; 4]> {
    let mut lut = settings.classification.lut(range, LUT_SIZE);
    if settings.blend == BlendMode::Composite {
        for e in &mut lut {
            e[3] = crate::transfer::segment_opacity(f64::from(e[3]), settings.step) as f32;
        }
    }
    lut
}

/// The classification bind group's layout and sampler (one per device).
#[derive(Debug)]
pub struct Classifier {
    pub layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
}

/// A classification table on the GPU and its bind group.
#[derive(Debug)]
pub struct ClassTable {
    pub key: ClassKey,
    pub texture: wgpu::Texture,
    pub bind_group: wgpu::BindGroup,
    /// The entries as uploaded.
    pub entries: Vec<[f32; 4]>,
    /// The pre-integration table, when segments are pre-integrated.
    pub pre: Option<PreTable>,
}

impl Classifier {
    #[must_use]
    pub fn new(ctx: &GpuContext) -> Self {
        let visibility = wgpu::ShaderStages::COMPUTE | wgpu::ShaderStages::VERTEX_FRAGMENT;
        let entry = |binding, ty| wgpu::BindGroupLayoutEntry {
            binding,
            visibility,
            ty,
            count: None,
        };
        let layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("classification"),
                entries: &[
                    entry(
                        0,
                        wgpu::BindingType::Buffer {
                            ty: wgpu::BufferBindingType::Uniform,
                            has_dynamic_offset: false,
                            min_binding_size: None,
                        },
                    ),
                    entry(
                        1,
                        wgpu::BindingType::Texture {
                            sample_type: wgpu::TextureSampleType::Float { filterable: true },
                            view_dimension: wgpu::TextureViewDimension::D1,
                            multisampled: false,
                        },
                    ),
                    entry(
                        2,
                        wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    ),
                    entry(
                        3,
                        wgpu::BindingType::Texture {
                            sample_type: wgpu::TextureSampleType::Float { filterable: true },
                            view_dimension: wgpu::TextureViewDimension::D2,
                            multisampled: false,
                        },
                    ),
                ],
            });
        let sampler = ctx.device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("lut"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        Self { layout, sampler }
    }

    /// The table for these settings over the volume's `range`: `LUT_SIZE` × 1 RGBA,
    /// `Rgba32Float` where float textures filter, else `Rgba16Float`; with pre-integrated
    /// segments also their `pre_size` × `pre_size` table in the same format.
    #[must_use]
    #[allow(clippy::too_many_arguments)]
    pub fn table(
        &self,
        ctx: &GpuContext,
        settings: &RenderSettings,
        volume: &VolumeTexture,
        range: [f64; 2],
        geometry: &BoxGeometry,
        pre_size: usize,
    ) -> ClassTable {
        let key = ClassKey::of(settings, geometry);
        let entries = lut_entries(settings, range);
        let texture = rgba_texture(
            ctx,
            "lut",
            [LUT_SIZE as u32, 1],
            wgpu::TextureDimension::D1,
            &entries,
        );
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let pre = key
            .pre
            .then(|| PreTable::build(&settings.classification, range, pre_size, settings.step));
        const D2: wgpu::TextureDimension = wgpu::TextureDimension::D2;
        let pre_view = match &pre {
            Some(t) => rgba_texture(ctx, "pre-integration", [t.size as u32; 2], D2, &t.entries),
            None => rgba_texture(ctx, "pre-integration", [1, 1], D2, &[[0.0; 4]]),
        }
        .create_view(&wgpu::TextureViewDescriptor::default());
        let params = ClassParams {
            tex_lo: volume.texture_from_data(range[0]) as f32,
            tex_hi: volume.texture_from_data(range[1]) as f32,
            corrected_step: corrected_step(settings, geometry),
            size: LUT_SIZE as u32,
            pre_size: pre.as_ref().map_or(1, |t| t.size as u32),
            pad0: 0,
            pad1: 0,
            pad2: 0,
        };
        let buffer = ctx
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("classification"),
                contents: bytemuck::bytes_of(&params),
                usage: wgpu::BufferUsages::UNIFORM,
            });
        let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("classification"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: buffer.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::TextureView(&pre_view),
                },
            ],
        });
        ClassTable {
            key,
            texture,
            bind_group,
            entries,
            pre,
        }
    }
}

/// A 1D (height 1) or 2D RGBA table: `Rgba32Float` where float textures filter, else
/// `Rgba16Float`.
fn rgba_texture(
    ctx: &GpuContext,
    label: &str,
    size: [u32; 2],
    dimension: wgpu::TextureDimension,
    entries: &[[f32; 4]],
) -> wgpu::Texture {
    let f32_ok = ctx.features.contains(wgpu::Features::FLOAT32_FILTERABLE);
    let (format, bytes) = if f32_ok {
        (
            wgpu::TextureFormat::Rgba32Float,
            bytemuck::cast_slice(entries).to_vec(),
        )
    } else {
        let h: Vec<u16> = entries
            .iter()
            .flatten()
            .map(|&c| super::texture::half_bits(c))
            .collect();
        (
            wgpu::TextureFormat::Rgba16Float,
            bytemuck::cast_slice(&h).to_vec(),
        )
    };
    super::image::texture_with_data(ctx, label, [size[0], size[1], 1], dimension, format, &bytes)
}
