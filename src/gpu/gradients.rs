//! The gradient volume ([`Gradients::Precomputed`](crate::render::Gradients)): central
//! differences at every voxel centre, computed once on the GPU (`shaders/gradients.wgsl`) into
//! an `Rgba16Float` 3D texture that shading samples once instead of sampling the volume six
//! times. [`super::scene::VolumeScene`] builds it when a rendering needs it, keeps it while the
//! gradient step stays the same, and frees it when a rendering does not need it.

use super::params::Params;
use super::texture::VolumeTexture;
use super::{GpuContext, Pacing};
use crate::camera::OrbitCamera;
use crate::render::{BoxGeometry, Gradients, RenderSettings};

/// The texture format: 8 bytes a voxel, filterable everywhere.
pub const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;

/// Whether these settings sample the gradient volume (shading or gradient opacity, with
/// precomputed gradients).
#[must_use]
pub fn needed(settings: &RenderSettings) -> bool {
    settings.needs_gradients() && settings.shading.gradients == Gradients::Precomputed
}

/// The loader's pacing (a thread beside the window's): slabs of 2^18 voxels (a 181×217×181
/// head in 23 slabs), each waited for before the next: of 2^18, 2^20 and one dispatch, the one
/// whose slowest window frame during the open was shortest (docs/PERFORMANCE.md).
pub const BESIDE_WINDOW: Pacing = Pacing::Slabs { voxels: 1 << 18 };

/// A built gradient volume.
pub struct GradientVolume {
    pub texture: wgpu::Texture,
    pub view: wgpu::TextureView,
    /// The central-difference step (voxels, f64 bits) it was built with.
    pub step_bits: u64,
    /// The submissions it was built in.
    pub submissions: u32,
}

/// The pipeline that builds gradient volumes.
pub struct GradientBuilder {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
}

impl GradientBuilder {
    #[must_use]
    pub fn new(ctx: &GpuContext) -> Self {
        let device = &ctx.device;
        let module = super::shaders::module(ctx, "gradients.wgsl");
        let [e0, e1, e2] = super::common_layout_entries(wgpu::ShaderStages::COMPUTE);
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("gradients"),
            entries: &[
                e0,
                e1,
                e2,
                wgpu::BindGroupLayoutEntry {
                    binding: 5,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        // Every slab's origin in one buffer, one bind group for all slabs.
                        ty: wgpu::BufferBindingType::Storage { read_only: true },
                        has_dynamic_offset: true,
                        min_binding_size: wgpu::BufferSize::new(16),
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 4,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::StorageTexture {
                        access: wgpu::StorageTextureAccess::WriteOnly,
                        format: FORMAT,
                        view_dimension: wgpu::TextureViewDimension::D3,
                    },
                    count: None,
                },
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("gradients"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("gradients"),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some("cs_main"),
            compilation_options: wgpu::PipelineCompilationOptions::default(),
            cache: None,
        });
        Self {
            pipeline,
            layout,
            sampler: super::volume_sampler(ctx, "gradients"),
        }
    }

    /// Build the gradient volume of a volume texture for central differences of
    /// `gradient_step` voxels, onto the queue as `pacing` says, telling `go(done, total)` after
    /// each submission; it stops, with no volume, when `go` answers `false` before the last.
    /// The texels do not depend on the pacing.
    #[must_use]
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        &self,
        ctx: &GpuContext,
        volume: &VolumeTexture,
        geometry: &BoxGeometry,
        range: [f64; 2],
        gradient_step: f64,
        pacing: Pacing,
        go: &mut dyn FnMut(u32, u32) -> bool,
    ) -> Option<GradientVolume> {
        let device = &ctx.device;
        let texture = volume_texture(ctx, "gradient volume", volume.dims);
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        // Only the box and the central-difference step of the parameter block are read.
        let mut settings = RenderSettings::new(crate::transfer::Classification::ThesisGraph);
        settings.shading.gradient_step = gradient_step;
        let params = Params::new(
            volume,
            geometry,
            range,
            &OrbitCamera::default(),
            &settings,
            (1, 1),
            None,
        );
        let buffer = {
            use wgpu::util::DeviceExt;
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("gradient params"),
                contents: bytemuck::bytes_of(&params),
                usage: wgpu::BufferUsages::STORAGE,
            })
        };
        let [x, y, z] = volume.dims;
        // Workgroups are 4 voxels on a side (shaders/gradients.wgsl).
        let [rows, slices] = pacing.slab(volume.dims, 4);
        let (bands, layers) = (y.div_ceil(rows), z.div_ceil(slices));
        let slabs = bands * layers;
        // Each slab's first voxel, one to an aligned offset.
        let align = ctx.device.limits().min_storage_buffer_offset_alignment;
        let origins = {
            let mut bytes = vec![0u8; (slabs * align) as usize];
            for i in 0..slabs {
                let at = (i * align) as usize;
                let origin = [0, (i % bands) * rows, (i / bands) * slices, 0];
                bytes[at..at + 16].copy_from_slice(bytemuck::cast_slice(&origin));
            }
            use wgpu::util::DeviceExt;
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("gradient slabs"),
                contents: &bytes,
                usage: wgpu::BufferUsages::STORAGE,
            })
        };
        let [a, b, c] = super::common_entries(&buffer, &volume.view, &self.sampler);
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("gradients"),
            layout: &self.layout,
            entries: &[
                a,
                b,
                c,
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
                wgpu::BindGroupEntry {
                    binding: 5,
                    resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: &origins,
                        offset: 0,
                        size: wgpu::BufferSize::new(16),
                    }),
                },
            ],
        });
        for i in 0..slabs {
            let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("gradients"),
            });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("gradients"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&self.pipeline);
                pass.set_bind_group(0, &bind, &[i * align]);
                let (y0, z0) = ((i % bands) * rows, (i / bands) * slices);
                let (height, depth) = (rows.min(y - y0), slices.min(z - z0));
                pass.dispatch_workgroups(x.div_ceil(4), height.div_ceil(4), depth.div_ceil(4));
            }
            ctx.submit_paced(pacing, Some(enc.finish()));
            if !go(i + 1, slabs) && i + 1 < slabs {
                return None;
            }
        }
        Some(GradientVolume {
            texture,
            view,
            step_bits: gradient_step.to_bits(),
            submissions: slabs,
        })
    }
}

impl GradientVolume {
    /// A gradient volume of `dims` whose texels are never written (zeros): what a scene that
    /// renders only so that the driver compiles its pipelines binds (src/gpu/warm.rs), in
    /// place of a build; images shaded from it are wrong.
    #[must_use]
    pub fn unbuilt(ctx: &GpuContext, dims: [u32; 3], gradient_step: f64) -> Self {
        let texture = volume_texture(ctx, "unbuilt gradient volume", dims);
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        Self {
            texture,
            view,
            step_bits: gradient_step.to_bits(),
            submissions: 0,
        }
    }
}

/// A gradient-format 3D texture of `dims` that shaders sample and the builder writes.
fn volume_texture(ctx: &GpuContext, label: &str, dims: [u32; 3]) -> wgpu::Texture {
    super::image::texture_3d(
        ctx,
        label,
        dims,
        FORMAT,
        wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::STORAGE_BINDING,
    )
}

/// A 1×1×1 stand-in bound where no gradient volume is needed (the binding always exists).
#[must_use]
pub fn placeholder(ctx: &GpuContext) -> wgpu::TextureView {
    volume_texture(ctx, "no gradient volume", [1, 1, 1])
        .create_view(&wgpu::TextureViewDescriptor::default())
}

/// The layout entry of the gradient volume (`shaders/common/shading.wgsl`, group 0 binding 3).
#[must_use]
pub fn layout_entry(visibility: wgpu::ShaderStages) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding: 3,
        visibility,
        ty: wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: true },
            view_dimension: wgpu::TextureViewDimension::D3,
            multisampled: false,
        },
        count: None,
    }
}
