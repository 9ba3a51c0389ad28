//! Single-pass ray casting on the GPU: one compute invocation a pixel, writing an `Rgba32Float`
//! image. Entry shader `shaders/raycast.wgsl`; `shaders/raycast_bricked.wgsl` for a brick pool
//! (src/gpu/bricked.rs), the same ray caster with two more bindings.

use super::GpuContext;
use super::params::Params;
use super::renderer::{Frame, MethodRenderer, Variant, band_target};
use crate::render::BlendMode;

/// The ray-casting pipelines: one shader module, a pipeline per variant made on first use and
/// kept.
#[derive(Debug)]
pub struct Raycaster {
    module: wgpu::ShaderModule,
    pipeline_layout: wgpu::PipelineLayout,
    pipelines: std::sync::Mutex<std::collections::HashMap<Variant, wgpu::ComputePipeline>>,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    /// Samples a brick pool through its page table (bindings 6 and 7).
    bricked: bool,
    /// The side of a skipping cell in finest voxels (a brick pool's bricks), when not the
    /// macrocells' `CELL`.
    skip_cell: Option<f64>,
}

impl Raycaster {
    #[must_use]
    pub fn new(ctx: &GpuContext, classification: &wgpu::BindGroupLayout) -> Self {
        Self::with(ctx, classification, false)
    }

    /// The ray caster of a brick pool, skipping by cells of `cell` finest voxels (its bricks).
    #[must_use]
    pub fn bricked(ctx: &GpuContext, classification: &wgpu::BindGroupLayout, cell: f64) -> Self {
        Self {
            skip_cell: Some(cell),
            ..Self::with(ctx, classification, true)
        }
    }

    fn with(ctx: &GpuContext, classification: &wgpu::BindGroupLayout, bricked: bool) -> Self {
        let device = &ctx.device;
        let module = super::shaders::module(
            ctx,
            if bricked {
                "raycast_bricked.wgsl"
            } else {
                "raycast.wgsl"
            },
        );
        let entry = |binding, ty| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty,
            count: None,
        };
        let [e0, e1, e2] = super::common_layout_entries(wgpu::ShaderStages::COMPUTE);
        let storage = wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: true },
            has_dynamic_offset: false,
            min_binding_size: None,
        };
        let pages = [entry(6, storage), entry(7, storage)];
        let entries = [
            e0,
            e1,
            e2,
            super::gradients::layout_entry(wgpu::ShaderStages::COMPUTE),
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
        ];
        let all: Vec<_> = entries
            .into_iter()
            .chain(pages.into_iter().filter(|_| bricked))
            .collect();
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("raycast"),
            entries: &all,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("raycast"),
            bind_group_layouts: &[Some(&layout), Some(classification)],
            immediate_size: 0,
        });
        let sampler = super::volume_sampler(ctx, "volume");
        Self {
            module,
            pipeline_layout,
            pipelines: std::sync::Mutex::default(),
            layout,
            sampler,
            bricked,
            skip_cell: None,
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
                let mut constants = vec![
                    ("SHADING", f64::from(u8::from(v.shading))),
                    ("LAYERS", f64::from(v.layers)),
                    ("BLEND", f64::from(v.blend)),
                    ("MID", f64::from(u8::from(v.mid))),
                    ("PRECOMPUTED", f64::from(u8::from(v.precomputed))),
                    ("GRAD_OPACITY", f64::from(u8::from(v.grad_opacity))),
                    ("TF2D", f64::from(u8::from(v.tf2d))),
                    ("CLASSIFY", f64::from(u8::from(v.classify))),
                    ("PRE", f64::from(u8::from(v.pre))),
                    ("SKIP", f64::from(u8::from(v.skip))),
                    ("ADAPTIVE", f64::from(u8::from(v.adaptive))),
                    ("ISO_SPLIT", f64::from(u8::from(v.iso_split))),
                ];
                if let Some(c) = self.skip_cell {
                    constants.push(("SKIP_CELL", c));
                }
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
}

impl MethodRenderer for Raycaster {
    fn render(&self, f: &Frame<'_>) -> wgpu::Texture {
        let output = band_target(f.ctx, f.size);
        self.render_rows(f, &output, 0..f.size.1);
        output
    }

    fn render_rows(
        &self,
        f: &Frame<'_>,
        target: &wgpu::Texture,
        rows: std::ops::Range<u32>,
    ) -> bool {
        let width = f.size.0;
        let rows = rows.start.min(f.size.1)..rows.end.min(f.size.1);
        if rows.is_empty() {
            return true;
        }
        let device = &f.ctx.device;
        let params = f.buffer_of(&Params {
            first_row: rows.start,
            end_row: rows.end,
            ..f.params(None)
        });
        let out_view = target.create_view(&wgpu::TextureViewDescriptor::default());
        let pages = match (self.bricked, f.bricks) {
            (false, _) => Vec::new(),
            (true, Some(b)) => vec![
                wgpu::BindGroupEntry {
                    binding: 6,
                    resource: b.pages.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 7,
                    resource: b.info.as_entire_binding(),
                },
            ],
            (true, None) => return false,
        };
        let entries: Vec<_> = {
            let [a, b, c] = super::common_entries(&params, &f.volume.view, &self.sampler);
            [
                a,
                b,
                c,
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::TextureView(f.gradients),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: wgpu::BindingResource::TextureView(&out_view),
                },
                wgpu::BindGroupEntry {
                    binding: 5,
                    resource: wgpu::BindingResource::TextureView(&f.occupancy.view),
                },
            ]
            .into_iter()
            .chain(pages)
            .collect()
        };
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("raycast"),
            layout: &self.layout,
            entries: &entries,
        });
        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("raycast"),
        });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("raycast"),
                timestamp_writes: None,
            });
            let variant = Variant::of(f.settings);
            let variant = Variant {
                skip: f.occupancy.skip && f.settings.blend == BlendMode::Composite,
                adaptive: f.occupancy.adaptive,
                iso_split: f.options.iso_split && variant.layers > 0,
                ..variant
            };
            pass.set_pipeline(&self.pipeline(f.ctx, variant));
            pass.set_bind_group(0, &bind, &[]);
            pass.set_bind_group(1, &f.class.bind_group, &[]);
            pass.dispatch_workgroups(width.div_ceil(8), rows.len().div_ceil(8) as u32, 1);
        }
        f.ctx.queue.submit([enc.finish()]);
        true
    }
}
