//! Compositing an offscreen rendering into a view: a full-viewport triangle that reads the
//! rendered texture (bilinear from texel centres, so a coarse image scales up smoothly) and
//! writes display values into the target, whatever its format.

use wgpu::util::DeviceExt;

use super::GpuContext;

/// The blit pipeline for one target format.
#[derive(Debug)]
pub struct Blit {
    /// Bilinear (a source of another size) and one texel a pixel (the same size).
    filtered: wgpu::RenderPipeline,
    exact: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    srgb_target: bool,
}

/// A view of a rendered texture, ready to draw.
#[derive(Debug, Clone)]
pub struct BlitSource {
    pub bind: wgpu::BindGroup,
    pub size: (u32, u32),
}

impl Blit {
    #[must_use]
    pub fn new(ctx: &GpuContext, target: wgpu::TextureFormat) -> Self {
        let device = &ctx.device;
        let module = super::shaders::module(ctx, "blit.wgsl");
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("blit"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: false },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
            ],
        });
        let filtered = fullscreen_pipeline(
            ctx,
            "blit",
            &module,
            "fs_blit",
            &layout,
            target,
            &[("FILTER", 1.0)],
        );
        let exact = fullscreen_pipeline(
            ctx,
            "blit exact",
            &module,
            "fs_blit",
            &layout,
            target,
            &[("FILTER", 0.0)],
        );
        Self {
            filtered,
            exact,
            layout,
            srgb_target: target.is_srgb(),
        }
    }

    /// Bind a rendered texture (`Rgba32Float` or `Rgba16Float`) of `size` pixels.
    #[must_use]
    pub fn source(
        &self,
        ctx: &GpuContext,
        texture: &wgpu::Texture,
        size: (u32, u32),
    ) -> BlitSource {
        let mut words = [0u32; 4];
        words[0] = (size.0 as f32).to_bits();
        words[1] = (size.1 as f32).to_bits();
        words[2] = u32::from(self.srgb_target);
        let uniform = ctx
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("blit"),
                contents: bytemuck::cast_slice(&words),
                usage: wgpu::BufferUsages::UNIFORM,
            });
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let bind = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("blit"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniform.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
            ],
        });
        BlitSource { bind, size }
    }

    /// Draw into the pass's current viewport, of `viewport` pixels.
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, source: &BlitSource, viewport: (u32, u32)) {
        pass.set_pipeline(if viewport == source.size {
            &self.exact
        } else {
            &self.filtered
        });
        pass.set_bind_group(0, &source.bind, &[]);
        pass.draw(0..3, 0..1);
    }
}

/// A pipeline drawing `common/fullscreen.wgsl`'s triangle with fragment entry `fragment`.
pub(crate) fn fullscreen_pipeline(
    ctx: &GpuContext,
    label: &str,
    module: &wgpu::ShaderModule,
    fragment: &str,
    layout: &wgpu::BindGroupLayout,
    target: wgpu::TextureFormat,
    constants: &[(&str, f64)],
) -> wgpu::RenderPipeline {
    let device = &ctx.device;
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: &[Some(layout)],
        immediate_size: 0,
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout: Some(&pipeline_layout),
        vertex: wgpu::VertexState {
            module,
            entry_point: Some("vs_fullscreen"),
            compilation_options: wgpu::PipelineCompilationOptions::default(),
            buffers: &[],
        },
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: None,
        multisample: wgpu::MultisampleState::default(),
        fragment: Some(wgpu::FragmentState {
            module,
            entry_point: Some(fragment),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants,
                ..Default::default()
            },
            targets: &[Some(wgpu::ColorTargetState {
                format: target,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}
