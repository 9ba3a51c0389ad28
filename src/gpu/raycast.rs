//! Single-pass ray casting on the GPU: one compute invocation a pixel, writing an `Rgba32Float`
//! image; the parameters follow `shaders/common/params.wgsl` word for word.

use wgpu::util::DeviceExt;

use super::GpuContext;
use super::texture::VolumeTexture;
use crate::camera::OrbitCamera;
use crate::render::{BlendMode, BoxGeometry, RenderSettings};
use crate::transfer::MAX_LAYERS;

/// LUT entries (over the volume's range).
pub const LUT_SIZE: usize = 4096;

/// An image read back from the GPU: linear RGBA, f32, row-major from the top-left.
#[derive(Debug, Clone, PartialEq)]
pub struct GpuImage {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<[f32; 4]>,
}

/// The transfer-function LUT on the GPU, with the macrocell occupancy it implies when
/// empty-space skipping is on.
#[derive(Debug)]
pub struct Lut {
    pub texture: wgpu::Texture,
    pub view: wgpu::TextureView,
    /// Per-cell occupancy (R8Uint, 1×1×1 "occupied" when not skipping).
    pub occupancy: wgpu::TextureView,
    /// Whether the ray caster leaps over empty cells with this LUT.
    pub skip: bool,
    /// The occupancy on the CPU (cells along x, y, z; one byte a cell), for the slicing
    /// methods to drop slices that only cross empty cells.
    pub cells: Option<([usize; 3], Vec<u8>)>,
}

/// Which code a pipeline variant contains (the shader's `override` constants).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Variant {
    pub shading: bool,
    pub layers: u32,
    pub blend: u32,
    pub skip: bool,
}

impl Variant {
    #[must_use]
    pub fn of(settings: &RenderSettings) -> Self {
        Self {
            shading: settings.shading.enabled,
            layers: settings.layers.len().min(MAX_LAYERS) as u32,
            blend: super::params::blend_code(settings.blend),
            skip: false,
        }
    }
}

/// The ray-casting pipelines: one shader module, a pipeline per variant made on first use and
/// kept.
#[derive(Debug)]
pub struct Raycaster {
    module: wgpu::ShaderModule,
    pipeline_layout: wgpu::PipelineLayout,
    pipelines: std::sync::Mutex<std::collections::HashMap<Variant, wgpu::ComputePipeline>>,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
}

impl Raycaster {
    #[must_use]
    pub fn new(ctx: &GpuContext) -> Self {
        let device = &ctx.device;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("raycast"),
            source: wgpu::ShaderSource::Wgsl(super::shader_source("raycast.wgsl").into()),
        });
        let entry = |binding, ty| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty,
            count: None,
        };
        let [e0, e1, e2, e3] = super::common_layout_entries(wgpu::ShaderStages::COMPUTE);
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("raycast"),
            entries: &[
                e0,
                e1,
                e2,
                e3,
                entry(
                    4,
                    wgpu::BindingType::StorageTexture {
                        access: wgpu::StorageTextureAccess::WriteOnly,
                        format: wgpu::TextureFormat::Rgba32Float,
                        view_dimension: wgpu::TextureViewDimension::D2,
                    },
                ),
                entry(
                    5,
                    wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Uint,
                        view_dimension: wgpu::TextureViewDimension::D3,
                        multisampled: false,
                    },
                ),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("raycast"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("volume"),
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            address_mode_w: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        Self {
            module,
            pipeline_layout,
            pipelines: std::sync::Mutex::default(),
            layout,
            sampler,
        }
    }

    /// The pipeline for a variant, compiled on first use.
    fn pipeline(&self, ctx: &GpuContext, v: Variant) -> wgpu::ComputePipeline {
        let mut cache = self
            .pipelines
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        cache
            .entry(v)
            .or_insert_with(|| {
                let constants = [
                    ("SHADING", f64::from(u8::from(v.shading))),
                    ("LAYERS", f64::from(v.layers)),
                    ("BLEND", f64::from(v.blend)),
                    ("SKIP", f64::from(u8::from(v.skip))),
                ];
                ctx.device
                    .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                        label: Some("raycast"),
                        layout: Some(&self.pipeline_layout),
                        module: &self.module,
                        entry_point: Some("cs_main"),
                        compilation_options: wgpu::PipelineCompilationOptions {
                            constants: &constants,
                            zero_initialize_workgroup_memory: false,
                        },
                        cache: None,
                    })
            })
            .clone()
    }

    /// The LUT for a classification over the volume's range (upload when the TF or the step
    /// changes): `LUT_SIZE` × 1 RGBA, `Rgba32Float` where float textures filter, else
    /// `Rgba16Float`. For compositing, opacities are pre-corrected for the nominal step
    /// (α_Δ = 1 − (1 − α)^(Δ/voxel)), so full-length segments need no `pow` on the GPU.
    #[must_use]
    pub fn lut(ctx: &GpuContext, settings: &RenderSettings, range: [f64; 2]) -> Lut {
        let mut lut = settings.classification.lut(range, LUT_SIZE);
        if settings.blend == BlendMode::Composite {
            for e in &mut lut {
                let a = f64::from(e[3]);
                e[3] = if a >= 1.0 {
                    1.0
                } else {
                    (1.0 - (1.0 - a).powf(settings.step)) as f32
                };
            }
        }
        let f32_ok = ctx.features.contains(wgpu::Features::FLOAT32_FILTERABLE);
        let (format, bytes) = if f32_ok {
            (
                wgpu::TextureFormat::Rgba32Float,
                bytemuck::cast_slice(&lut).to_vec(),
            )
        } else {
            let h: Vec<u16> = lut
                .iter()
                .flatten()
                .map(|&c| super::texture::half_bits(c))
                .collect();
            (
                wgpu::TextureFormat::Rgba16Float,
                bytemuck::cast_slice(&h).to_vec(),
            )
        };
        let texture = ctx.device.create_texture_with_data(
            &ctx.queue,
            &wgpu::TextureDescriptor {
                label: Some("lut"),
                size: wgpu::Extent3d {
                    width: LUT_SIZE as u32,
                    height: 1,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D1,
                format,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            },
            wgpu::util::TextureDataOrder::LayerMajor,
            &bytes,
        );
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        Lut {
            texture,
            view,
            occupancy: occupancy_texture(ctx, [1, 1, 1], &[1]),
            skip: false,
            cells: None,
        }
    }

    /// Per-cell occupancy of `grid` (1 = sample it) for a classification and iso layers, as the
    /// skipping ray caster uses it; computed on the CPU.
    #[must_use]
    pub fn occupancy(
        settings: &RenderSettings,
        volume: &VolumeTexture,
        range: [f64; 2],
        grid: &crate::skipping::MinMaxGrid,
    ) -> Vec<u8> {
        let alphas: Vec<f32> = settings
            .classification
            .lut(range, LUT_SIZE)
            .iter()
            .map(|e| e[3])
            .collect();
        let (t_lo, t_hi) = (
            volume.texture_from_data(range[0]),
            volume.texture_from_data(range[1]),
        );
        let last = (LUT_SIZE - 1) as f64;
        // Stored value → texture value → LUT coordinate.
        let to_lut = |stored: f64| {
            let t = (stored - volume.bias) / volume.scale;
            if t_hi > t_lo {
                (t - t_lo) / (t_hi - t_lo) * last
            } else {
                0.0
            }
        };
        let iso: Vec<f64> = settings
            .layers
            .iter()
            .map(|l| (l.value - volume.intercept) / volume.slope)
            .collect();
        grid.occupancy(&alphas, to_lut, &iso)
    }

    /// The LUT with empty-space skipping: the occupancy of each macrocell of `grid` (the
    /// volume's min–max grid, built once) for this classification and these iso layers.
    /// Skipping applies to compositing; MIP, MinIP and average sample everything.
    #[must_use]
    pub fn lut_skipping(
        ctx: &GpuContext,
        settings: &RenderSettings,
        volume: &VolumeTexture,
        range: [f64; 2],
        grid: &crate::skipping::MinMaxGrid,
    ) -> Lut {
        let mut lut = Self::lut(ctx, settings, range);
        if settings.blend != BlendMode::Composite {
            return lut;
        }
        let occ = Self::occupancy(settings, volume, range, grid);
        let cells = grid.cells.map(|c| c as u32);
        lut.occupancy = occupancy_texture(ctx, cells, &occ);
        lut.skip = true;
        lut.cells = Some((grid.cells, occ));
        lut
    }

    /// Render into a new `Rgba32Float` texture (for the workstation to composite).
    #[allow(clippy::too_many_arguments)]
    pub fn render_to_texture(
        &self,
        ctx: &GpuContext,
        volume: &VolumeTexture,
        lut: &Lut,
        geometry: &BoxGeometry,
        range: [f64; 2],
        camera: &OrbitCamera,
        settings: &RenderSettings,
        size: (u32, u32),
    ) -> wgpu::Texture {
        let (width, height) = size;
        let device = &ctx.device;
        let words = super::params::words(
            volume,
            geometry,
            range,
            camera,
            settings,
            (width, height),
            None,
        );
        let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::cast_slice(&words),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let output = super::image_target(
            ctx,
            "raycast output",
            (width, height),
            wgpu::TextureFormat::Rgba32Float,
            wgpu::TextureUsages::STORAGE_BINDING | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let out_view = output.create_view(&wgpu::TextureViewDescriptor::default());
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("raycast"),
            layout: &self.layout,
            entries: &{
                let [a, b, c, d] =
                    super::common_entries(&params, &volume.view, &self.sampler, &lut.view);
                [
                    a,
                    b,
                    c,
                    d,
                    wgpu::BindGroupEntry {
                        binding: 4,
                        resource: wgpu::BindingResource::TextureView(&out_view),
                    },
                    wgpu::BindGroupEntry {
                        binding: 5,
                        resource: wgpu::BindingResource::TextureView(&lut.occupancy),
                    },
                ]
            },
        });
        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("raycast"),
        });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("raycast"),
                timestamp_writes: None,
            });
            let variant = Variant {
                skip: lut.skip && settings.blend == BlendMode::Composite,
                ..Variant::of(settings)
            };
            pass.set_pipeline(&self.pipeline(ctx, variant));
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(width.div_ceil(8), height.div_ceil(8), 1);
        }
        ctx.queue.submit([enc.finish()]);
        output
    }

    /// Render and read the image back (blocking).
    #[allow(clippy::too_many_arguments)]
    pub fn render(
        &self,
        ctx: &GpuContext,
        volume: &VolumeTexture,
        lut: &Lut,
        geometry: &BoxGeometry,
        range: [f64; 2],
        camera: &OrbitCamera,
        settings: &RenderSettings,
        size: (u32, u32),
    ) -> GpuImage {
        let tex = self.render_to_texture(ctx, volume, lut, geometry, range, camera, settings, size);
        read_rgba32f(ctx, &tex, size)
    }
}

/// A `R8Uint` 3D texture of per-cell occupancy.
fn occupancy_texture(ctx: &GpuContext, cells: [u32; 3], occ: &[u8]) -> wgpu::TextureView {
    ctx.device
        .create_texture_with_data(
            &ctx.queue,
            &wgpu::TextureDescriptor {
                label: Some("occupancy"),
                size: wgpu::Extent3d {
                    width: cells[0],
                    height: cells[1],
                    depth_or_array_layers: cells[2],
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D3,
                format: wgpu::TextureFormat::R8Uint,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            },
            wgpu::util::TextureDataOrder::LayerMajor,
            occ,
        )
        .create_view(&wgpu::TextureViewDescriptor::default())
}

/// Copy an `Rgba32Float` texture back to the CPU (blocking); NaN pixels if the device is lost.
#[must_use]
pub fn read_rgba32f(ctx: &GpuContext, tex: &wgpu::Texture, size: (u32, u32)) -> GpuImage {
    let n = (size.0 * size.1) as usize;
    let pixels = super::read_texture(ctx, tex, size, 16).map_or_else(
        || vec![[f32::NAN; 4]; n],
        |bytes| {
            bytemuck::cast_slice::<u8, f32>(&bytes)
                .chunks_exact(4)
                .map(|c| [c[0], c[1], c[2], c[3]])
                .collect()
        },
    );
    GpuImage {
        width: size.0,
        height: size.1,
        pixels,
    }
}

impl GpuImage {
    /// 8-bit RGBA (clamped, rounded), as written to PNG.
    #[must_use]
    pub fn to_rgba8(&self) -> Vec<u8> {
        self.pixels
            .iter()
            .flat_map(|p| p.map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8))
            .collect()
    }
}
