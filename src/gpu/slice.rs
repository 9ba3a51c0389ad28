//! Texture slicing on the GPU: object-aligned stacks, view-aligned polygons, and the single
//! textured slice, drawn with a render pipeline and hardware blending into an accumulation
//! target of `Rgba32Float` where the adapter blends it, else `Rgba16Float` (never 8 bits, which
//! would round thin slices to zero).

//!
//! The three methods differ only in their proxy geometry ([`Proxy`]); each is a `Slicer` with
//! its proxy, registered in `gpu::scene`. Entry shaders `shaders/slice.wgsl` and, for MIP,
//! MinIP and average, the resolve pass `shaders/slice_resolve.wgsl`.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use glam::DVec3;
use wgpu::util::DeviceExt;

use super::GpuContext;
use super::params::{Params, SliceParams};
use super::renderer::{Frame, MethodRenderer, PipelineJob, Variant};
use crate::camera::OrbitCamera;
use crate::method::Plane;
use crate::render::{BlendMode, BoxGeometry, RenderSettings};
use crate::slicing;

/// Most slices drawn in one frame.
pub const MAX_SLICES: usize = 16_384;

/// The proxy geometry of a slicing method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Proxy {
    /// Axis-aligned stacks (path correction: the real path through a slab).
    ObjectAligned,
    /// Polygons perpendicular to the view direction (path correction: the longer path of
    /// off-axis perspective rays).
    ViewAligned,
    /// One textured slice through the volume ([`crate::method::MethodOptions::plane`]).
    Single,
}

/// What a slicing pipeline draws: the stack of slices, the single textured slice, or the caps
/// of clip planes (`fs_cap`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Draw {
    Slices,
    Single,
    Cap,
}

/// The slicing pipelines (made per variant on first use) and their shared state.
#[derive(Debug)]
pub struct Slicer {
    proxy: Proxy,
    /// `slice.wgsl` (parameters in a uniform buffer) for images drawn band after band from one
    /// camera, and `slice_transient.wgsl` (parameters in storage) for images drawn once
    /// ([`Frame::transient`]).
    shaders: [SliceShader; 2],
    /// Per variant, draw and shader (transient or not); shared with the threads that make
    /// them beside the window ([`MethodRenderer::pipeline_job`]).
    pipelines: Arc<Mutex<HashMap<PipelineKey, wgpu::RenderPipeline>>>,
    resolve_module: wgpu::ShaderModule,
    resolve_layout: wgpu::BindGroupLayout,
    resolve_pipeline_layout: wgpu::PipelineLayout,
    resolves: Arc<Mutex<HashMap<u32, wgpu::ComputePipeline>>>,
    sampler: wgpu::Sampler,
    /// The accumulation format.
    pub format: wgpu::TextureFormat,
}

/// A slicing pipeline: its variant, what it draws, and whether it is the transient shader's.
type PipelineKey = (Variant, Draw, bool);

/// A slicing entry shader and the layouts of its bindings.
#[derive(Debug, Clone)]
struct SliceShader {
    module: wgpu::ShaderModule,
    layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
}

impl SliceShader {
    fn new(ctx: &GpuContext, classification: &wgpu::BindGroupLayout, name: &str) -> Self {
        let device = &ctx.device;
        let stages = wgpu::ShaderStages::VERTEX_FRAGMENT;
        let [mut params, volume, sampler] = super::common_layout_entries(stages);
        params.ty = wgpu::BindingType::Buffer {
            ty: super::params_binding_of(name, stages),
            has_dynamic_offset: false,
            min_binding_size: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(name),
            entries: &[
                params,
                volume,
                sampler,
                super::gradients::layout_entry(stages),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(name),
            bind_group_layouts: &[Some(&layout), Some(classification)],
            immediate_size: 0,
        });
        Self {
            module: super::shaders::module(ctx, name),
            layout,
            pipeline_layout,
        }
    }
}

impl Slicer {
    #[must_use]
    pub fn new(ctx: &GpuContext, classification: &wgpu::BindGroupLayout, proxy: Proxy) -> Self {
        let device = &ctx.device;
        let shaders = [
            SliceShader::new(ctx, classification, "slice.wgsl"),
            SliceShader::new(ctx, classification, super::TRANSIENT_SLICE_SHADER),
        ];
        let resolve_module = super::shaders::module(ctx, "slice_resolve.wgsl");
        let entry = |binding, ty| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty,
            count: None,
        };
        let [params_entry, ..] = super::common_layout_entries(wgpu::ShaderStages::COMPUTE);
        let resolve_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("slice resolve"),
            entries: &[
                params_entry,
                entry(
                    4,
                    wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: false },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                ),
                entry(
                    5,
                    wgpu::BindingType::StorageTexture {
                        access: wgpu::StorageTextureAccess::WriteOnly,
                        format: wgpu::TextureFormat::Rgba32Float,
                        view_dimension: wgpu::TextureViewDimension::D2,
                    },
                ),
            ],
        });
        let resolve_pipeline_layout =
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("slice resolve"),
                bind_group_layouts: &[Some(&resolve_layout), Some(classification)],
                immediate_size: 0,
            });
        let sampler = super::volume_sampler(ctx, "slice volume");
        let format = accumulation_format(ctx);
        Self {
            proxy,
            shaders,
            pipelines: Arc::default(),
            resolve_module,
            resolve_layout,
            resolve_pipeline_layout,
            resolves: Arc::default(),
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
                make_resolve(
                    &ctx.device,
                    &self.resolve_pipeline_layout,
                    &self.resolve_module,
                    blend,
                )
            })
            .clone()
    }

    fn pipeline(
        &self,
        ctx: &GpuContext,
        v: Variant,
        draw: Draw,
        transient: bool,
    ) -> wgpu::RenderPipeline {
        let shader = &self.shaders[usize::from(transient)];
        let mut cache = self
            .pipelines
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        cache
            .entry((v, draw, transient))
            .or_insert_with(|| make_pipeline(&ctx.device, shader, self.format, v, draw))
            .clone()
    }

    /// The variant a frame draws with (a single slice composites).
    fn variant(&self, f: &Frame<'_>) -> Variant {
        let variant = Variant::of(f.settings);
        let blend = if self.proxy == Proxy::Single {
            0
        } else {
            variant.blend
        };
        Variant {
            blend,
            // A composited fragment's value and gradient in one fetch, where it classifies its
            // slab's sample (pre-integrated slabs sample their faces; the other blends the
            // value alone).
            values: f.gradient_values && variant.classify && !variant.pre && blend == 0,
            ..variant
        }
    }

    /// The pipelines a frame's image and its coarse images draw with: its variant's slices (or
    /// single slice) and caps, from both shaders.
    fn keys(&self, f: &Frame<'_>) -> Vec<PipelineKey> {
        let v = self.variant(f);
        let mut draws = vec![if self.proxy == Proxy::Single {
            Draw::Single
        } else {
            Draw::Slices
        }];
        if self.proxy != Proxy::Single && caps_drawn(f.settings) {
            draws.push(Draw::Cap);
        }
        [false, true]
            .into_iter()
            .flat_map(|transient| draws.iter().map(move |&d| (v, d, transient)))
            .collect()
    }

    /// Triangles (back to front) and the slice normal for a method and camera. With an
    /// occupancy (`cells`, from a skipping LUT, compositing only), slices whose plane lies
    /// entirely outside the depth range of the occupied cells are dropped, keeping one slice
    /// beyond each end so iso crossings at the boundary are still tested.
    #[must_use]
    #[allow(clippy::too_many_arguments)]
    pub fn geometry(
        proxy: Proxy,
        geometry: &BoxGeometry,
        camera: &OrbitCamera,
        settings: &RenderSettings,
        size: (u32, u32),
        cells: Option<&([usize; 3], Vec<u8>)>,
        plane: Plane,
    ) -> (Vec<[f32; 3]>, DVec3) {
        let frame = camera.frame(geometry.radius(), size.0, size.1);
        let spacing = settings.step * geometry.voxel();
        // The occupied cells' depth range along a stack's normal (found once a stack: every
        // slice of it shares the normal), and whether a slice at `depth` is within a slice
        // of it.
        let occupied = |n: DVec3| {
            cells.map(|(dims, occ)| {
                slicing::occupied_depths(
                    geometry.half,
                    geometry.spacing,
                    *dims,
                    occ,
                    crate::skipping::CELL,
                    n,
                )
            })
        };
        let keep = |range: Option<Option<(f64, f64)>>, n: DVec3, poly: &[DVec3]| -> bool {
            match range {
                None => true,
                Some(None) => false,
                Some(Some((lo, hi))) => {
                    let depth = n.dot(poly[0]);
                    depth >= lo - 1.01 * spacing && depth <= hi + 1.01 * spacing
                }
            }
        };
        // A crop box: the slices are cut to it (a hundredth of a slice beyond, so no fragment
        // the shader's tolerance keeps at a crop face is lost), the slice positions unchanged.
        // Clip planes the same way.
        let crop = (!settings.crop.is_full()).then(|| {
            let (lo, hi) = geometry.crop_bounds(&settings.crop);
            let margin = DVec3::splat(0.01 * spacing);
            (lo - margin, hi + margin)
        });
        let planes: Vec<(DVec3, f64)> = settings
            .clip
            .planes
            .iter()
            .map(|p| {
                let (n, d) = p.unit();
                (n, d + 0.01 * spacing)
            })
            .collect();
        let mut tris = Vec::new();
        let mut fan = |poly: &[DVec3]| {
            let mut clipped;
            let mut poly = poly;
            if proxy != Proxy::Single {
                if let Some((lo, hi)) = crop {
                    clipped = slicing::clip_to_box(poly, lo, hi);
                    poly = &clipped[..];
                }
                for &(n, d) in &planes {
                    clipped = slicing::clip_to_halfspace(poly, n, d);
                    poly = &clipped[..];
                }
            }
            fan_out(poly, &mut tris);
        };
        let normal = match proxy {
            Proxy::ObjectAligned => {
                let stack =
                    slicing::object_aligned(geometry.half, frame.forward, spacing, MAX_SLICES);
                let mut n = DVec3::ZERO;
                n[stack.axis] = 1.0;
                let range = occupied(n);
                for q in stack.quads.iter().filter(|q| keep(range, n, &q[..])) {
                    fan(q);
                }
                n
            }
            Proxy::ViewAligned => {
                let range = occupied(frame.forward);
                for poly in slicing::view_aligned(geometry.half, frame.forward, spacing, MAX_SLICES)
                    .iter()
                    .filter(|p| keep(range, frame.forward, p))
                {
                    fan(poly);
                }
                frame.forward
            }
            Proxy::Single => {
                let n = DVec3::from_array(plane.normal).normalize_or(DVec3::Z);
                fan(&slicing::plane_box_polygon(geometry.half, n, plane.offset));
                n
            }
        };
        (tris, normal)
    }

    /// Triangles covering the caps of the clip planes facing the camera (compositing with
    /// `clip.cap` only): each plane's face of the kept part, the box cut to the crop box and the
    /// other planes' kept sides. The faces of a convex region facing the eye do not overlap on
    /// screen, so each pixel is capped once; the fragment finds its cap along its ray.
    #[must_use]
    pub fn cap_geometry(
        geometry: &BoxGeometry,
        camera: &OrbitCamera,
        settings: &RenderSettings,
        size: (u32, u32),
    ) -> Vec<[f32; 3]> {
        let clip = &settings.clip;
        let mut tris = Vec::new();
        if !caps_drawn(settings) {
            return tris;
        }
        let frame = camera.frame(geometry.radius(), size.0, size.1);
        let (lo, hi) = geometry.crop_bounds(&settings.crop);
        let planes: Vec<(DVec3, f64)> = clip.planes.iter().map(|p| p.unit()).collect();
        let faces = slicing::clip_faces(geometry.half, lo, hi, &planes);
        for (&(n, d), poly) in planes.iter().zip(&faces) {
            let facing = if frame.orthographic {
                n.dot(frame.forward) < 0.0
            } else {
                n.dot(frame.eye) > d
            };
            if facing {
                fan_out(poly, &mut tris);
            }
        }
        tris
    }
}

/// Whether clip planes' cut faces are capped: a plane, capping on, compositing.
fn caps_drawn(settings: &RenderSettings) -> bool {
    settings.clip.cap && !settings.clip.planes.is_empty() && settings.blend == BlendMode::Composite
}

/// The resolve pass of MIP, MinIP or average (`blend`).
fn make_resolve(
    device: &wgpu::Device,
    layout: &wgpu::PipelineLayout,
    module: &wgpu::ShaderModule,
    blend: u32,
) -> wgpu::ComputePipeline {
    let constants = [("BLEND", f64::from(blend))];
    device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("slice resolve"),
        layout: Some(layout),
        module,
        entry_point: Some("cs_main"),
        compilation_options: wgpu::PipelineCompilationOptions {
            constants: &constants,
            zero_initialize_workgroup_memory: false,
        },
        cache: None,
    })
}

/// A slicing pipeline of `shader`'s code: variant `v` drawing `draw` into `format`.
fn make_pipeline(
    device: &wgpu::Device,
    shader: &SliceShader,
    format: wgpu::TextureFormat,
    v: Variant,
    draw: Draw,
) -> wgpu::RenderPipeline {
    let mut constants = v.constants();
    constants.push(("SINGLE", f64::from(u8::from(draw == Draw::Single))));
    constants.push(("VALUES", f64::from(u8::from(v.values))));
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
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("slice"),
        layout: Some(&shader.pipeline_layout),
        vertex: wgpu::VertexState {
            module: &shader.module,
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
            module: &shader.module,
            entry_point: Some(if draw == Draw::Cap {
                "fs_cap"
            } else {
                "fs_main"
            }),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants: &constants,
                zero_initialize_workgroup_memory: false,
            },
            targets: &[Some(wgpu::ColorTargetState {
                format,
                blend: Some(wgpu::BlendState { color: over, alpha }),
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// A convex polygon as a triangle fan.
fn fan_out(poly: &[DVec3], tris: &mut Vec<[f32; 3]>) {
    for i in 1..poly.len().saturating_sub(1) {
        for p in [poly[0], poly[i], poly[i + 1]] {
            tris.push(p.as_vec3().to_array());
        }
    }
}

/// The accumulation format of slicing on `ctx`: `Rgba32Float` where the adapter blends it,
/// else `Rgba16Float`.
#[must_use]
pub fn accumulation_format(ctx: &GpuContext) -> wgpu::TextureFormat {
    if ctx.features.contains(wgpu::Features::FLOAT32_BLENDABLE) {
        wgpu::TextureFormat::Rgba32Float
    } else {
        wgpu::TextureFormat::Rgba16Float
    }
}

/// The image a slicing method makes with `blend` (the single slice composites): the
/// accumulation target itself for compositing, the resolved `Rgba32Float` image for MIP, MinIP
/// and average. [`MethodRenderer::render_rows`] draws bands into one of these.
#[must_use]
pub fn image_for(ctx: &GpuContext, blend: BlendMode, size: (u32, u32)) -> wgpu::Texture {
    if blend == BlendMode::Composite {
        accumulation(ctx, size)
    } else {
        super::image::image_target(
            ctx,
            "slice resolve",
            size,
            wgpu::TextureFormat::Rgba32Float,
            wgpu::TextureUsages::STORAGE_BINDING | wgpu::TextureUsages::TEXTURE_BINDING,
        )
    }
}

fn accumulation(ctx: &GpuContext, size: (u32, u32)) -> wgpu::Texture {
    super::image::image_target(
        ctx,
        "slice accumulation",
        size,
        accumulation_format(ctx),
        wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
    )
}

impl MethodRenderer for Slicer {
    /// [`Slicer::format`] for compositing, `Rgba32Float` for MIP, MinIP and average (the
    /// resolved image): [`image_for`].
    fn render(&self, f: &Frame<'_>) -> wgpu::Texture {
        let blend = if self.proxy == Proxy::Single {
            BlendMode::Composite
        } else {
            f.settings.blend
        };
        let target = image_for(f.ctx, blend, f.size);
        self.render_rows(f, &target, 0..f.size.1);
        target
    }

    /// The pipelines of [`Slicer::keys`] and the resolve pass the frame's blend needs, where
    /// any is not made yet. Lavapipe still compiles a variant of the uniform-bound shader for
    /// each new view at its first draw (src/gpu/warm.rs `Warmer::warm_rows`).
    fn pipeline_job(&self, f: &Frame<'_>) -> Option<PipelineJob> {
        let variant = self.variant(f);
        let missing: Vec<PipelineKey> = {
            let made = self
                .pipelines
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            self.keys(f)
                .into_iter()
                .filter(|k| !made.contains_key(k))
                .collect()
        };
        let blend = variant.blend;
        let resolve = blend != 0
            && !self
                .resolves
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .contains_key(&blend);
        if missing.is_empty() && !resolve {
            return None;
        }
        let device = f.ctx.device.clone();
        let shaders = self.shaders.clone();
        let format = self.format;
        let (pipelines, resolves) = (self.pipelines.clone(), self.resolves.clone());
        let (layout, module) = (
            self.resolve_pipeline_layout.clone(),
            self.resolve_module.clone(),
        );
        Some(PipelineJob::new(
            variant,
            Box::new(move || {
                for key @ (v, draw, transient) in missing {
                    let made =
                        make_pipeline(&device, &shaders[usize::from(transient)], format, v, draw);
                    pipelines
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .entry(key)
                        .or_insert(made);
                }
                if resolve {
                    let made = make_resolve(&device, &layout, &module, blend);
                    resolves
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .entry(blend)
                        .or_insert(made);
                }
            }),
        ))
    }

    /// The slices drawn with a scissor around the rows, so every fragment in them is the
    /// one-shot image's. Compositing draws straight into `target`: a band starting at row 0
    /// clears the whole image, later bands keep what the earlier ones drew (bands come in
    /// order, as a refinement draws them). MIP, MinIP and average accumulate the band in an
    /// image of their own and resolve its rows into `target`.
    fn render_rows(
        &self,
        f: &Frame<'_>,
        target: &wgpu::Texture,
        rows: std::ops::Range<u32>,
    ) -> bool {
        let (ctx, settings, size) = (f.ctx, f.settings, f.size);
        let rows = rows.start.min(size.1)..rows.end.min(size.1);
        if rows.is_empty() {
            return true;
        }
        let device = &ctx.device;
        let cells = f
            .occupancy
            .cells
            .as_ref()
            .filter(|_| settings.blend == BlendMode::Composite);
        let (mut tris, normal) = Self::geometry(
            self.proxy,
            f.geometry,
            f.camera,
            settings,
            size,
            cells,
            f.options.plane,
        );
        let single = self.proxy == Proxy::Single;
        let slice_count = tris.len() as u32;
        if !single {
            tris.extend(Self::cap_geometry(f.geometry, f.camera, settings, size));
        }
        let params = f.buffer_of(&Params {
            first_row: rows.start,
            end_row: rows.end,
            ..f.params(Some(SliceParams {
                normal,
                correct_path: f.options.correct_path && !single,
            }))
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
        let transient = f.transient;
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("slice"),
            layout: &self.shaders[usize::from(transient)].layout,
            entries: &{
                let [a, b, c] = super::common_entries(&params, &f.volume.view, &self.sampler);
                [
                    a,
                    b,
                    c,
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: wgpu::BindingResource::TextureView(f.gradients),
                    },
                ]
            },
        });
        let variant = self.variant(f);
        let blend = variant.blend;
        let pipeline = self.pipeline(
            ctx,
            variant,
            if single { Draw::Single } else { Draw::Slices },
            transient,
        );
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
        // Compositing accumulates in the image itself; the others in an image of their own.
        let scratch = (blend != 0).then(|| accumulation(ctx, size));
        let view = scratch
            .as_ref()
            .unwrap_or(target)
            .create_view(&wgpu::TextureViewDescriptor::default());
        let load = if blend != 0 || rows.start == 0 {
            // Background colour with zero opacity: "over" blending then leaves the composite
            // over the background in RGB and the accumulated opacity in A.
            wgpu::LoadOp::Clear(clear)
        } else {
            wgpu::LoadOp::Load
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
                        load,
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            if !tris.is_empty() {
                pass.set_scissor_rect(0, rows.start, size.0, rows.len() as u32);
                pass.set_pipeline(&pipeline);
                pass.set_bind_group(0, &bind, &[]);
                pass.set_bind_group(1, &f.class.bind_group, &[]);
                pass.set_vertex_buffer(0, vertices.slice(..));
                pass.draw(0..slice_count, 0..1);
                if tris.len() as u32 > slice_count {
                    // The caps, in front of every slice ("over" blending, drawn last).
                    pass.set_pipeline(&self.pipeline(ctx, variant, Draw::Cap, transient));
                    pass.draw(slice_count..tris.len() as u32, 0..1);
                }
            }
        }
        if blend != 0 {
            // MIP / MinIP / average: classify the blended values of the band's rows.
            let out_view = target.create_view(&wgpu::TextureViewDescriptor::default());
            let resolve = self.resolve_pipeline(ctx, blend);
            let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("slice resolve"),
                layout: &self.resolve_layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: params.as_entire_binding(),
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
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            pass.set_pipeline(&resolve);
            pass.set_bind_group(0, &bind, &[]);
            pass.set_bind_group(1, &f.class.bind_group, &[]);
            pass.dispatch_workgroups(size.0.div_ceil(8), rows.len().div_ceil(8) as u32, 1);
        }
        ctx.queue.submit([enc.finish()]);
        true
    }
}
