//! The bare trilinear-sampling probe (`shaders/probe.wgsl`): rays × samples through a texture
//! with nothing else, the ceiling against which the ray caster's samples per second are judged.

use wgpu::util::DeviceExt;

use super::GpuContext;
use super::texture::VolumeTexture;

/// The probe pipeline.
#[derive(Debug)]
pub struct Probe {
    pipeline: wgpu::ComputePipeline,
    sampler: wgpu::Sampler,
}

impl Probe {
    #[must_use]
    pub fn new(ctx: &GpuContext) -> Self {
        let module = super::shaders::module(ctx, "probe.wgsl");
        let pipeline = ctx
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some("probe"),
                layout: None,
                module: &module,
                entry_point: Some("cs_main"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                cache: None,
            });
        let sampler = super::volume_sampler(ctx, "probe");
        Self { pipeline, sampler }
    }

    /// Run `width × height` rays of `samples` samples each and wait for the GPU.
    pub fn run(
        &self,
        ctx: &GpuContext,
        volume: &VolumeTexture,
        width: u32,
        height: u32,
        samples: u32,
    ) {
        let device = &ctx.device;
        let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("probe"),
            contents: bytemuck::cast_slice(&[width, height, samples, 0]),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let out = super::image::image_target(
            ctx,
            "probe output",
            (width, height),
            wgpu::TextureFormat::Rgba32Float,
            wgpu::TextureUsages::STORAGE_BINDING,
        );
        let view = out.create_view(&wgpu::TextureViewDescriptor::default());
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("probe"),
            layout: &self.pipeline.get_bind_group_layout(0),
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: params.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&volume.view),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
            ],
        });
        let mut enc =
            device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(width.div_ceil(8), height.div_ceil(8), 1);
        }
        ctx.queue.submit([enc.finish()]);
        ctx.wait();
    }
}
