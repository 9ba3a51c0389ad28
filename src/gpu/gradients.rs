//! The gradient volume ([`Gradients::Precomputed`](crate::render::Gradients)): central
//! differences at every voxel centre, computed once on the GPU (`shaders/gradients.wgsl`) into
//! an `Rgba16Float` 3D texture that shading samples once instead of sampling the volume six
//! times — or, where [`holds_values`] says, an `Rgba32Float` one that holds each voxel's value
//! beside its gradient, so that the ray caster (and a slicing method's composited fragment)
//! takes a shaded sample's value and gradient in one fetch. [`super::scene::VolumeScene`] builds it when a rendering needs it, keeps it while the
//! gradient step stays the same, and frees it when a rendering does not need it.

use super::params::Params;
use super::texture::VolumeTexture;
use super::{GpuContext, Pacing};
use crate::camera::OrbitCamera;
use crate::render::{BoxGeometry, Gradients, RenderSettings};

/// The texture format of gradients alone: 8 bytes a voxel, filterable everywhere.
pub const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
/// The texture format of gradients with the values (the value in w): 16 bytes a voxel,
/// filterable with `FLOAT32_FILTERABLE`. The value is the volume's texel as an f32, which
/// filters as the volume's own samples do (the same images bit for bit where only the value
/// is read).
pub const VALUES_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;
/// The largest gradient volume with values (bytes): past it, gradients alone, half the size
/// (512 × 512 × 128 voxels take 512 MiB; a 512³ volume 2 GiB, against 1 GiB without values).
pub const VALUES_MAX_BYTES: u64 = 512 << 20;

/// Whether a gradient volume of `dims` on this device holds the values too: on a CPU adapter
/// (lavapipe, where a filtered fetch costs its own instructions whatever it reads, and one
/// fetch of four floats in place of the value's and the gradient's takes a shaded sample a
/// fifth to a quarter closer to an unshaded one: docs/PERFORMANCE.md "Precomputed
/// gradients"), with `FLOAT32_FILTERABLE`, up to [`VALUES_MAX_BYTES`]. Not on a GPU, where
/// nothing here has measured it (and f32 filtering is often slower than f16).
#[must_use]
pub fn holds_values(ctx: &GpuContext, dims: [u32; 3]) -> bool {
    values_rule(
        ctx.adapter_info.device_type == wgpu::DeviceType::Cpu,
        ctx.features.contains(wgpu::Features::FLOAT32_FILTERABLE),
        dims,
    )
}

fn values_rule(cpu: bool, f32_filterable: bool, dims: [u32; 3]) -> bool {
    let bytes = dims.iter().map(|&d| u64::from(d)).product::<u64>() * 16;
    cpu && f32_filterable && bytes <= VALUES_MAX_BYTES
}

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
    /// It holds each voxel's value in w ([`VALUES_FORMAT`]; else [`FORMAT`], w zero).
    pub values: bool,
    /// The submissions it was built in.
    pub submissions: u32,
}

/// The pipelines that build gradient volumes (gradients alone, and with the values), each
/// made on first use.
pub struct GradientBuilder {
    module: wgpu::ShaderModule,
    stages: [std::sync::OnceLock<Stage>; 2],
    sampler: wgpu::Sampler,
}

/// One of the builder's pipelines and its layout.
struct Stage {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
}

impl GradientBuilder {
    #[must_use]
    pub fn new(ctx: &GpuContext) -> Self {
        Self {
            module: super::shaders::module(ctx, "gradients.wgsl"),
            stages: Default::default(),
            sampler: super::volume_sampler(ctx, "gradients"),
        }
    }

    /// The pipeline writing gradients alone or with the values (binding 4 or 6 of
    /// shaders/gradients.wgsl, entry `cs_main` or `cs_values`).
    fn stage(&self, ctx: &GpuContext, values: bool) -> &Stage {
        self.stages[usize::from(values)].get_or_init(|| Self::make_stage(ctx, &self.module, values))
    }

    fn make_stage(ctx: &GpuContext, module: &wgpu::ShaderModule, values: bool) -> Stage {
        let device = &ctx.device;
        let (binding, format, entry) = if values {
            (6, VALUES_FORMAT, "cs_values")
        } else {
            (4, FORMAT, "cs_main")
        };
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
                    binding,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::StorageTexture {
                        access: wgpu::StorageTextureAccess::WriteOnly,
                        format,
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
            module,
            entry_point: Some(entry),
            compilation_options: wgpu::PipelineCompilationOptions::default(),
            cache: None,
        });
        Stage { pipeline, layout }
    }

    /// Build the gradient volume of a volume texture for central differences of
    /// `gradient_step` voxels, with the values where `values` ([`holds_values`]), onto the
    /// queue as `pacing` says, telling `go(done, total)` after each submission; it stops, with
    /// no volume, when `go` answers `false` before the last. The texels do not depend on the
    /// pacing.
    #[must_use]
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        &self,
        ctx: &GpuContext,
        volume: &VolumeTexture,
        geometry: &BoxGeometry,
        range: [f64; 2],
        gradient_step: f64,
        values: bool,
        pacing: Pacing,
        go: &mut dyn FnMut(u32, u32) -> bool,
    ) -> Option<GradientVolume> {
        let device = &ctx.device;
        let stage = self.stage(ctx, values);
        let texture = volume_texture(ctx, "gradient volume", volume.dims, values);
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
            layout: &stage.layout,
            entries: &[
                a,
                b,
                c,
                wgpu::BindGroupEntry {
                    binding: if values { 6 } else { 4 },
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
                pass.set_pipeline(&stage.pipeline);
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
            values,
            submissions: slabs,
        })
    }
}

impl GradientVolume {
    /// A gradient volume of `dims` whose texels are never written (zeros): what a scene that
    /// renders only so that the driver compiles its pipelines binds (src/gpu/warm.rs), in
    /// place of a build; images shaded from it are wrong.
    #[must_use]
    pub fn unbuilt(ctx: &GpuContext, dims: [u32; 3], gradient_step: f64, values: bool) -> Self {
        let texture = volume_texture(ctx, "unbuilt gradient volume", dims, values);
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        Self {
            texture,
            view,
            step_bits: gradient_step.to_bits(),
            values,
            submissions: 0,
        }
    }
}

/// A gradient-format 3D texture of `dims` (with the values: [`VALUES_FORMAT`]) that shaders
/// sample and the builder writes.
fn volume_texture(ctx: &GpuContext, label: &str, dims: [u32; 3], values: bool) -> wgpu::Texture {
    super::image::texture_3d(
        ctx,
        label,
        dims,
        if values { VALUES_FORMAT } else { FORMAT },
        wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::STORAGE_BINDING,
    )
}

/// A 1×1×1 stand-in bound where no gradient volume is needed (the binding always exists).
#[must_use]
pub fn placeholder(ctx: &GpuContext) -> wgpu::TextureView {
    volume_texture(ctx, "no gradient volume", [1, 1, 1], false)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Values beside the gradients on a CPU adapter with f32 filtering, up to the size limit.
    #[test]
    fn gradient_volumes_hold_values_on_a_cpu_adapter_up_to_their_size_limit() {
        assert!(values_rule(true, true, [256, 256, 108]));
        assert!(values_rule(true, true, [512, 512, 128]), "512 MiB exactly");
        assert!(!values_rule(true, true, [512, 512, 129]));
        assert!(!values_rule(true, true, [512, 512, 512]));
        assert!(!values_rule(false, true, [64, 64, 64]), "not on a GPU");
        assert!(
            !values_rule(true, false, [64, 64, 64]),
            "not without f32 filtering"
        );
    }
}
