//! Texture slicing on the GPU: object-aligned stacks, view-aligned polygons, and the single
//! textured slice, drawn with a render pipeline and hardware blending into an accumulation
//! target of `Rgba32Float` where the adapter blends it, else `Rgba16Float` (never 8 bits, which
//! would round thin slices to zero).

use std::collections::HashMap;
use std::sync::Mutex;

use glam::DVec3;
use wgpu::util::DeviceExt;

use super::GpuContext;
use super::params::{self, SliceParams};
use super::raycast::{GpuImage, Lut, Variant, read_rgba32f};
use super::texture::VolumeTexture;
use crate::camera::OrbitCamera;
use crate::render::{BoxGeometry, RenderSettings};
use crate::slicing;

/// Most slices drawn in one frame.
pub const MAX_SLICES: usize = 16_384;

/// Which slicing method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SliceMethod {
    /// Axis-aligned stacks; `correct_path` corrects opacity for the real path through a slab.
    ObjectAligned { correct_path: bool },
    /// Polygons perpendicular to the view direction; `correct_path` corrects opacity for the
    /// longer path of off-axis perspective rays.
    ViewAligned { correct_path: bool },
    /// One textured slice through the volume, perpendicular to `normal` (render space, need not
    /// be unit) at signed distance `offset` (world units) from the centre.
    Single { normal: [f64; 3], offset: f64 },
}

/// The slicing pipelines (made per variant on first use) and their shared state.
#[derive(Debug)]
pub struct Slicer {
    module: wgpu::ShaderModule,
    layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    pipelines: Mutex<HashMap<(Variant, bool), wgpu::RenderPipeline>>,
    resolve_module: wgpu::ShaderModule,
    resolves: Mutex<HashMap<u32, wgpu::ComputePipeline>>,
    sampler: wgpu::Sampler,
    /// The accumulation format.
    pub format: wgpu::TextureFormat,
}

impl Slicer {
    #[must_use]
    pub fn new(ctx: &GpuContext) -> Self {
        let device = &ctx.device;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("slice"),
            source: wgpu::ShaderSource::Wgsl(super::shader_source("slice.wgsl").into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("slice"),
            entries: &super::common_layout_entries(wgpu::ShaderStages::VERTEX_FRAGMENT),
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("slice"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let resolve_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("slice resolve"),
            source: wgpu::ShaderSource::Wgsl(super::shader_source("slice_resolve.wgsl").into()),
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("slice volume"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let format = if ctx.features.contains(wgpu::Features::FLOAT32_BLENDABLE) {
            wgpu::TextureFormat::Rgba32Float
        } else {
            wgpu::TextureFormat::Rgba16Float
        };
        Self {
            module,
            layout,
            pipeline_layout,
            pipelines: Mutex::default(),
            resolve_module,
            resolves: Mutex::default(),
            sampler,
            format,
        }
    }

    fn resolve_pipeline(&self, ctx: &GpuContext, blend: u32) -> wgpu::ComputePipeline {
        let mut cache = self
            .resolves
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        cache
            .entry(blend)
            .or_insert_with(|| {
                let constants = [("BLEND", f64::from(blend))];
                ctx.device
                    .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                        label: Some("slice resolve"),
                        layout: None,
                        module: &self.resolve_module,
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

    fn pipeline(&self, ctx: &GpuContext, v: Variant, single: bool) -> wgpu::RenderPipeline {
        let mut cache = self
            .pipelines
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        cache
            .entry((v, single))
            .or_insert_with(|| {
                let constants = [
                    ("SHADING", f64::from(u8::from(v.shading))),
                    ("LAYERS", f64::from(v.layers)),
                    ("BLEND", f64::from(v.blend)),
                    ("SINGLE", f64::from(u8::from(single))),
                ];
                let (dst_factor, operation) = match v.blend {
                    0 => (
                        wgpu::BlendFactor::OneMinusSrcAlpha,
                        wgpu::BlendOperation::Add,
                    ),
                    1 => (wgpu::BlendFactor::One, wgpu::BlendOperation::Max),
                    2 => (wgpu::BlendFactor::One, wgpu::BlendOperation::Min),
                    _ => (wgpu::BlendFactor::One, wgpu::BlendOperation::Add),
                };
                let over = wgpu::BlendComponent {
                    src_factor: wgpu::BlendFactor::One,
                    dst_factor,
                    operation,
                };
                // Coverage for MIP / MinIP: alpha keeps the max of the fragments' 1.
                let alpha = if v.blend == 2 {
                    wgpu::BlendComponent {
                        src_factor: wgpu::BlendFactor::One,
                        dst_factor: wgpu::BlendFactor::One,
                        operation: wgpu::BlendOperation::Max,
                    }
                } else {
                    over
                };
                ctx.device
                    .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                        label: Some("slice"),
                        layout: Some(&self.pipeline_layout),
                        vertex: wgpu::VertexState {
                            module: &self.module,
                            entry_point: Some("vs_main"),
                            compilation_options: wgpu::PipelineCompilationOptions {
                                constants: &constants,
                                zero_initialize_workgroup_memory: false,
                            },
                            buffers: &[Some(wgpu::VertexBufferLayout {
                                array_stride: 12,
                                step_mode: wgpu::VertexStepMode::Vertex,
                                attributes: &wgpu::vertex_attr_array![0 => Float32x3],
                            })],
                        },
                        primitive: wgpu::PrimitiveState::default(),
                        depth_stencil: None,
                        multisample: wgpu::MultisampleState::default(),
                        fragment: Some(wgpu::FragmentState {
                            module: &self.module,
                            entry_point: Some("fs_main"),
                            compilation_options: wgpu::PipelineCompilationOptions {
                                constants: &constants,
                                zero_initialize_workgroup_memory: false,
                            },
                            targets: &[Some(wgpu::ColorTargetState {
                                format: self.format,
                                blend: Some(wgpu::BlendState { color: over, alpha }),
                                write_mask: wgpu::ColorWrites::ALL,
                            })],
                        }),
                        multiview_mask: None,
                        cache: None,
                    })
            })
            .clone()
    }

    /// Triangles (back to front) and the slice normal for a method and camera. With an
    /// occupancy (`cells`, from a skipping LUT, compositing only), slices whose plane lies
    /// entirely outside the depth range of the occupied cells are dropped, keeping one slice
    /// beyond each end so iso crossings at the boundary are still tested.
    #[must_use]
    pub fn geometry(
        method: SliceMethod,
        geometry: &BoxGeometry,
        camera: &OrbitCamera,
        settings: &RenderSettings,
        size: (u32, u32),
        cells: Option<&([usize; 3], Vec<u8>)>,
    ) -> (Vec<[f32; 3]>, DVec3) {
        let frame = camera.frame(geometry.radius(), size.0, size.1);
        let spacing = settings.step * geometry.voxel();
        let keep = |n: DVec3, poly: &[DVec3]| -> bool {
            let Some((dims, occ)) = cells else {
                return true;
            };
            let depth = n.dot(poly[0]);
            match slicing::occupied_depths(
                geometry.half,
                geometry.spacing,
                *dims,
                occ,
                crate::skipping::CELL,
                n,
            ) {
                None => false,
                Some((lo, hi)) => depth >= lo - 1.01 * spacing && depth <= hi + 1.01 * spacing,
            }
        };
        let mut tris = Vec::new();
        let mut fan = |poly: &[DVec3]| {
            for i in 1..poly.len().saturating_sub(1) {
                for p in [poly[0], poly[i], poly[i + 1]] {
                    tris.push(p.as_vec3().to_array());
                }
            }
        };
        let normal = match method {
            SliceMethod::ObjectAligned { .. } => {
                let stack =
                    slicing::object_aligned(geometry.half, frame.forward, spacing, MAX_SLICES);
                let mut n = DVec3::ZERO;
                n[stack.axis] = 1.0;
                for q in stack.quads.iter().filter(|q| keep(n, &q[..])) {
                    fan(q);
                }
                n
            }
            SliceMethod::ViewAligned { .. } => {
                for poly in slicing::view_aligned(geometry.half, frame.forward, spacing, MAX_SLICES)
                    .iter()
                    .filter(|p| keep(frame.forward, p))
                {
                    fan(poly);
                }
                frame.forward
            }
            SliceMethod::Single { normal, offset } => {
                let n = DVec3::from_array(normal).normalize_or(DVec3::Z);
                fan(&slicing::plane_box_polygon(geometry.half, n, offset));
                n
            }
        };
        (tris, normal)
    }

    /// Render with a slicing method and read the image back (linear RGBA, background
    /// composited, alpha = accumulated opacity).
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
        method: SliceMethod,
    ) -> GpuImage {
        let tex = self.render_to_texture(
            ctx, volume, lut, geometry, range, camera, settings, size, method,
        );
        if self.format == wgpu::TextureFormat::Rgba32Float {
            read_rgba32f(ctx, &tex, size)
        } else {
            read_rgba16f(ctx, &tex, size)
        }
    }

    /// Render into a new texture: [`Slicer::format`] for compositing, `Rgba32Float` for MIP,
    /// MinIP and average (the resolved image).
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
        method: SliceMethod,
    ) -> wgpu::Texture {
        let device = &ctx.device;
        let cells = lut
            .cells
            .as_ref()
            .filter(|_| settings.blend == crate::render::BlendMode::Composite);
        let (tris, normal) = Self::geometry(method, geometry, camera, settings, size, cells);
        let correct_path = matches!(
            method,
            SliceMethod::ObjectAligned { correct_path: true }
                | SliceMethod::ViewAligned { correct_path: true }
        );
        let words = params::words(
            volume,
            geometry,
            range,
            camera,
            settings,
            size,
            Some(SliceParams {
                normal,
                correct_path,
            }),
        );
        let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("slice params"),
            contents: bytemuck::cast_slice(&words),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("slices"),
            contents: if tris.is_empty() {
                &[0u8; 12]
            } else {
                bytemuck::cast_slice(&tris)
            },
            usage: wgpu::BufferUsages::VERTEX,
        });
        let target = super::image_target(
            ctx,
            "slice accumulation",
            size,
            self.format,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let view = target.create_view(&wgpu::TextureViewDescriptor::default());
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("slice"),
            layout: &self.layout,
            entries: &super::common_entries(&params, &volume.view, &self.sampler, &lut.view),
        });
        let single = matches!(method, SliceMethod::Single { .. });
        let variant = Variant::of(settings);
        let blend = if single { 0 } else { variant.blend };
        let pipeline = self.pipeline(ctx, Variant { blend, ..variant }, single);
        let bg = settings.background;
        let clear = match blend {
            0 => wgpu::Color {
                r: bg[0],
                g: bg[1],
                b: bg[2],
                a: 0.0,
            },
            1 => wgpu::Color {
                r: -3.0e38,
                g: 0.0,
                b: 0.0,
                a: 0.0,
            },
            2 => wgpu::Color {
                r: 3.0e38,
                g: 0.0,
                b: 0.0,
                a: 0.0,
            },
            _ => wgpu::Color::TRANSPARENT,
        };
        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("slice"),
        });
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("slice"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        // Background colour with zero opacity: "over" blending then leaves the
                        // composite over the background in RGB and the accumulated opacity in A.
                        load: wgpu::LoadOp::Clear(clear),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            if !tris.is_empty() {
                pass.set_pipeline(&pipeline);
                pass.set_bind_group(0, &bind, &[]);
                pass.set_vertex_buffer(0, vertices.slice(..));
                pass.draw(0..tris.len() as u32, 0..1);
            }
        }
        if blend == 0 {
            ctx.queue.submit([enc.finish()]);
            return target;
        }
        // MIP / MinIP / average: classify the blended values.
        let out = super::image_target(
            ctx,
            "slice resolve",
            size,
            wgpu::TextureFormat::Rgba32Float,
            wgpu::TextureUsages::STORAGE_BINDING | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let out_view = out.create_view(&wgpu::TextureViewDescriptor::default());
        let resolve = self.resolve_pipeline(ctx, blend);
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("slice resolve"),
            layout: &resolve.get_bind_group_layout(0),
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: params.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::TextureView(&lut.view),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
                wgpu::BindGroupEntry {
                    binding: 5,
                    resource: wgpu::BindingResource::TextureView(&out_view),
                },
            ],
        });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            pass.set_pipeline(&resolve);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(size.0.div_ceil(8), size.1.div_ceil(8), 1);
        }
        ctx.queue.submit([enc.finish()]);
        out
    }
}

/// Read an `Rgba16Float` texture back as f32 (blocking); NaN pixels if the device is lost.
#[must_use]
pub fn read_rgba16f(ctx: &GpuContext, tex: &wgpu::Texture, size: (u32, u32)) -> GpuImage {
    let n = (size.0 * size.1) as usize;
    let pixels = super::read_texture(ctx, tex, size, 8).map_or_else(
        || vec![[f32::NAN; 4]; n],
        |bytes| {
            bytemuck::cast_slice::<u8, u16>(&bytes)
                .chunks_exact(4)
                .map(|c| c.iter().map(|&h| half_to_f32(h)).collect::<Vec<_>>())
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

/// IEEE half to f32.
fn half_to_f32(h: u16) -> f32 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = i32::from((h >> 10) & 0x1f);
    let mant = f32::from(h & 0x3ff);
    sign * match exp {
        0 => mant * 2f32.powi(-24),
        31 => {
            if mant == 0.0 {
                f32::INFINITY
            } else {
                f32::NAN
            }
        }
        e => (1.0 + mant / 1024.0) * 2f32.powi(e - 15),
    }
}
