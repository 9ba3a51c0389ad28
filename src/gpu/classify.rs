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
//!
//! The 2D transfer function (`crate::transfer::tf2d`) adds a table (binding 4) of `TF2D_COLUMNS`
//! values by `GRADIENT_ROWS` gradient magnitudes, the 1D classification combined with the
//! widgets, opacities corrected as the LUT's; `classify_with(value, gradient)` samples it.

use wgpu::util::DeviceExt;

use super::GpuContext;
use super::texture::VolumeTexture;
use crate::render::{BlendMode, BoxGeometry, RenderSettings};
use crate::transfer::preintegrate::PreTable;
use crate::transfer::tf2d::GRADIENT_ROWS;
use crate::transfer::{Classification, Tf2d};

/// LUT entries (over the volume's range).
pub const LUT_SIZE: usize = 4096;

/// Value columns of the 2D transfer function's table (over the volume's range, as the LUT's).
pub const TF2D_COLUMNS: usize = 1024;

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
        /// The 2D table's top gradient (data units per world unit) and its rows (1: none).
        pub grad_top: f32,
        pub rows: u32,
        /// The 2D table's value columns.
        pub cols: u32,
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
    /// The 2D transfer function, when it classifies.
    pub tf2d: Option<Tf2d>,
}

impl ClassKey {
    #[must_use]
    pub fn of(settings: &RenderSettings, geometry: &BoxGeometry) -> Self {
        Self {
            classification: settings.classification.clone(),
            corrected: settings.blend == BlendMode::Composite,
            step_bits: corrected_step(settings, geometry).to_bits(),
            pre: settings.pre_integrated(),
            tf2d: settings.tf2d_on().then(|| settings.tf2d.clone()),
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
            && match &self.tf2d {
                Some(t) => settings.tf2d_on() && *t == settings.tf2d,
                None => !settings.tf2d_on(),
            }
    }
}

/// The segment length the shader gets: the nominal step in world units.
fn corrected_step(settings: &RenderSettings, geometry: &BoxGeometry) -> f32 {
    (settings.step * geometry.voxel()) as f32
}

/// Opacities per voxel corrected for the step (`transfer::segment_opacity`): the one place the
/// GPU's tables are corrected.
fn correct_for_step(entries: &mut [[f32; 4]], step: f64) {
    for e in entries {
        e[3] = crate::transfer::segment_opacity(f64::from(e[3]), step) as f32;
    }
}

/// The LUT's entries for these settings over `range`: the classification, with opacities
/// corrected for the step when compositing.
#[must_use]
pub fn lut_entries(settings: &RenderSettings, range: [f64; 2]) -> Vec<[f32; 4]> {
    let mut lut = settings.classification.lut(range, LUT_SIZE);
    if settings.blend == BlendMode::Composite {
        correct_for_step(&mut lut, settings.step);
    }
    lut
}

/// The 2D transfer function's table for these settings over `range` (`GRADIENT_ROWS` rows of
/// `TF2D_COLUMNS`, row-major), opacities per voxel (not corrected for the step); `None` when
/// the 2D transfer function is off.
#[must_use]
pub fn tf2d_entries(settings: &RenderSettings, range: [f64; 2]) -> Option<Vec<[f32; 4]>> {
    if !settings.tf2d_on() {
        return None;
    }
    let lut = settings.classification.lut(range, TF2D_COLUMNS);
    let values: Vec<f64> = (0..TF2D_COLUMNS)
        .map(|i| range[0] + (range[1] - range[0]) * i as f64 / (TF2D_COLUMNS - 1) as f64)
        .collect();
    Some(settings.tf2d.table(&lut, &values))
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
    /// The 2D transfer function's table before its step correction, when it classifies (the
    /// occupancy reads its opacities).
    pub tf2d: Option<Vec<[f32; 4]>>,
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
                    entry(
                        4,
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
        let tf2d = tf2d_entries(settings, range);
        let rows = if tf2d.is_some() { GRADIENT_ROWS } else { 1 };
        let tf2d_view = match &tf2d {
            Some(t) => {
                let mut corrected = t.clone();
                // Only composited samples use it (`tf2d_on`): always corrected.
                correct_for_step(&mut corrected, settings.step);
                let size = [TF2D_COLUMNS as u32, rows as u32];
                rgba_texture(ctx, "2d transfer function", size, D2, &corrected)
            }
            None => rgba_texture(ctx, "2d transfer function", [1, 1], D2, &[[0.0; 4]]),
        }
        .create_view(&wgpu::TextureViewDescriptor::default());
        let params = ClassParams {
            tex_lo: volume.texture_from_data(range[0]) as f32,
            tex_hi: volume.texture_from_data(range[1]) as f32,
            corrected_step: corrected_step(settings, geometry),
            size: LUT_SIZE as u32,
            pre_size: pre.as_ref().map_or(1, |t| t.size as u32),
            grad_top: settings.tf2d.gradient_max as f32,
            rows: rows as u32,
            cols: TF2D_COLUMNS as u32,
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
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: wgpu::BindingResource::TextureView(&tf2d_view),
                },
            ],
        });
        ClassTable {
            key,
            texture,
            bind_group,
            entries,
            pre,
            tf2d,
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
