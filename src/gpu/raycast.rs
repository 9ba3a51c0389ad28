//! Single-pass ray casting on the GPU: one compute invocation a pixel, writing an `Rgba32Float`
//! image. Entry shader `shaders/raycast.wgsl`; `shaders/raycast_bricked.wgsl` for a brick pool
//! (src/gpu/bricked.rs), the same ray caster with two more bindings.

use super::GpuContext;
use super::params::Params;
use super::renderer::{Frame, MethodRenderer, PipelineJob, Variant, band_target};
use crate::render::BlendMode;

/// The ray-casting pipelines: one shader module, a pipeline per variant made on first use (or
/// beforehand on another thread, [`MethodRenderer::pipeline_job`]) and kept.
#[derive(Debug)]
pub struct Raycaster {
    module: wgpu::ShaderModule,
    pipeline_layout: wgpu::PipelineLayout,
    pipelines: Pipelines,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    /// Samples a brick pool through its page table (bindings 6 and 7).
    bricked: bool,
    /// The side of a skipping cell in finest voxels (a brick pool's bricks), when not the
    /// macrocells' `CELL`.
    skip_cell: Option<f64>,
}

/// The pipelines made, by variant (shared with the threads that make them beforehand).
type Pipelines =
    std::sync::Arc<std::sync::Mutex<std::collections::HashMap<Variant, wgpu::ComputePipeline>>>;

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
            // The band's pixels (a buffer: see `dispatch_rows`).
            entry(
                4,
                wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Storage { read_only: false },
                    has_dynamic_offset: false,
                    min_binding_size: None,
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
            pipelines: Pipelines::default(),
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
                make_pipeline(
                    &ctx.device,
                    &self.pipeline_layout,
                    &self.module,
                    &self.constants(v),
                )
            })
            .clone()
    }

    /// The shader's `override` constants for a variant.
    fn constants(&self, v: Variant) -> Vec<(&'static str, f64)> {
        let mut constants = v.constants();
        constants.extend([
            ("SKIP", f64::from(u8::from(v.skip))),
            ("ADAPTIVE", f64::from(u8::from(v.adaptive))),
            ("REFINE", f64::from(u8::from(v.refine))),
            ("ISO_SPLIT", f64::from(u8::from(v.iso_split))),
            ("VALUES", f64::from(u8::from(v.values))),
        ]);
        if let Some(c) = self.skip_cell {
            constants.push(("SKIP_CELL", c));
        }
        constants
    }

    /// The variant a frame renders with.
    fn variant(f: &Frame<'_>) -> Variant {
        let variant = Variant::of(f.settings);
        Variant {
            skip: f.occupancy.skip && f.settings.blend == BlendMode::Composite,
            adaptive: f.occupancy.adaptive,
            refine: f.settings.refined(),
            iso_split: f.options.iso_split && variant.layers > 0,
            // Where samples are classified: with iso layers alone no sample between the hits
            // is composited, and a sample's fetch of four floats would buy nothing.
            values: f.gradient_values && variant.classify,
            ..variant
        }
    }
}

/// A ray-casting pipeline of `module` with these constants.
fn make_pipeline(
    device: &wgpu::Device,
    layout: &wgpu::PipelineLayout,
    module: &wgpu::ShaderModule,
    constants: &[(&str, f64)],
) -> wgpu::ComputePipeline {
    device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("raycast"),
        layout: Some(layout),
        module,
        entry_point: Some("cs_main"),
        compilation_options: wgpu::PipelineCompilationOptions {
            constants,
            zero_initialize_workgroup_memory: false,
        },
        cache: None,
    })
}

impl MethodRenderer for Raycaster {
    fn render(&self, f: &Frame<'_>) -> wgpu::Texture {
        let output = band_target(f.ctx, f.size);
        self.render_rows(f, &output, 0..f.size.1);
        output
    }

    fn pipeline_job(&self, f: &Frame<'_>) -> Option<PipelineJob> {
        let variant = Self::variant(f);
        if self
            .pipelines
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .contains_key(&variant)
        {
            return None;
        }
        let device = f.ctx.device.clone();
        let (layout, module) = (self.pipeline_layout.clone(), self.module.clone());
        let constants = self.constants(variant);
        let pipelines = self.pipelines.clone();
        Some(PipelineJob::new(
            variant,
            Box::new(move || {
                let made = make_pipeline(&device, &layout, &module, &constants);
                pipelines
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .entry(variant)
                    .or_insert(made);
            }),
        ))
    }

    fn render_rows(
        &self,
        f: &Frame<'_>,
        target: &wgpu::Texture,
        rows: std::ops::Range<u32>,
    ) -> bool {
        let rows = rows.start.min(f.size.1)..rows.end.min(f.size.1);
        // Bands of at most as many rows as one buffer, and one storage binding, holds.
        let row_bytes = u64::from(output_pitch(f.size.0)) * TEXEL_BYTES;
        let limits = f.ctx.device.limits();
        let bytes = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        let most = (bytes / row_bytes).clamp(1, u64::from(u32::MAX)) as u32;
        row_chunks(rows, most).all(|chunk| self.dispatch_rows(f, target, chunk))
    }
}

/// `rows` in consecutive chunks of at most `most` rows (`most` ≥ 1).
fn row_chunks(rows: std::ops::Range<u32>, most: u32) -> impl Iterator<Item = std::ops::Range<u32>> {
    let most = most.max(1);
    let end = rows.end;
    (rows.start..end)
        .step_by(most as usize)
        .map(move |s| s..end.min(s.saturating_add(most)))
}

/// The stride in which a dispatch of `groups` rows of workgroups takes them
/// (shaders/raycast.wgsl `cs_main`: row `i` of the dispatch draws row `i · stride mod groups`):
/// the integer nearest `groups` / φ that is coprime to `groups` (the lower of two as near), so
/// every row is drawn once and any run of rows (lavapipe gives each of its threads an equal run
/// of a dispatch's workgroups) spreads over all of them, as the golden ratio's multiples spread
/// over a circle; 1 for one or two rows.
#[must_use]
pub fn row_stride(groups: u32) -> u32 {
    if groups <= 2 {
        return 1;
    }
    let gcd = |mut a: u32, mut b: u32| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    let near = (f64::from(groups) / PHI).round() as u32;
    // Some k < groups finds one: groups − 1 is coprime to groups.
    (0..groups)
        .flat_map(|k| [near.wrapping_sub(k), near + k])
        .find(|&s| 0 < s && s < groups && gcd(s, groups) == 1)
        .unwrap_or(1)
}

/// The golden ratio.
const PHI: f64 = 1.618_033_988_749_895;

/// Bytes of an `Rgba32Float` texel.
const TEXEL_BYTES: u64 = 16;

/// Texels a row of the ray caster's output buffer: the width rounded up to 16 (256 bytes, the
/// row alignment of a buffer-to-texture copy; shaders/raycast.wgsl `cs_main` computes the same).
fn output_pitch(width: u32) -> u32 {
    width.div_ceil(16) * 16
}

impl Raycaster {
    /// Render `rows` (not empty, within the image) into a buffer and copy them into `target`.
    /// The shader writes a buffer, not the image: llvmpipe compiles a shader again for each
    /// power-of-two class of the images it writes (docs/PERFORMANCE.md, "The workstation's frame
    /// time"), and a buffer has no such class.
    fn dispatch_rows(
        &self,
        f: &Frame<'_>,
        target: &wgpu::Texture,
        rows: std::ops::Range<u32>,
    ) -> bool {
        let width = f.size.0;
        if rows.is_empty() {
            return true;
        }
        let device = &f.ctx.device;
        let groups = (width.div_ceil(8), (rows.len() as u32).div_ceil(8));
        let spread =
            f.options.spread_rows && f.ctx.adapter_info.device_type == wgpu::DeviceType::Cpu;
        let params = f.buffer_of(&Params {
            first_row: rows.start,
            end_row: rows.end,
            row_stride: if spread { row_stride(groups.1) } else { 1 },
            ..f.params(None)
        });
        let pitch = output_pitch(width);
        let pixels = f.ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("raycast output rows"),
            size: u64::from(pitch) * u64::from(rows.len() as u32) * TEXEL_BYTES,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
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
                    resource: pixels.as_entire_binding(),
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
            pass.set_pipeline(&self.pipeline(f.ctx, Self::variant(f)));
            pass.set_bind_group(0, &bind, &[]);
            pass.set_bind_group(1, &f.class.bind_group, &[]);
            pass.dispatch_workgroups(groups.0, groups.1, 1);
        }
        enc.copy_buffer_to_texture(
            wgpu::TexelCopyBufferInfo {
                buffer: &pixels,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(pitch * TEXEL_BYTES as u32),
                    rows_per_image: Some(rows.len() as u32),
                },
            },
            wgpu::TexelCopyTextureInfo {
                texture: target,
                mip_level: 0,
                origin: wgpu::Origin3d {
                    x: 0,
                    y: rows.start,
                    z: 0,
                },
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::Extent3d {
                width,
                height: rows.len() as u32,
                depth_or_array_layers: 1,
            },
        );
        f.ctx.queue.submit([enc.finish()]);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_chunks_cover_the_rows_once_in_order() {
        let all: Vec<_> = row_chunks(3..20, 5).collect();
        assert_eq!(all, vec![3..8, 8..13, 13..18, 18..20]);
        assert_eq!(row_chunks(0..4, 4).collect::<Vec<_>>(), vec![0..4]);
        assert_eq!(row_chunks(0..4, 0).count(), 4, "at least a row a chunk");
        assert_eq!(row_chunks(7..7, 3).count(), 0);
        let top: Vec<_> = row_chunks(u32::MAX - 3..u32::MAX, 2).collect();
        assert_eq!(
            top,
            vec![u32::MAX - 3..u32::MAX - 1, u32::MAX - 1..u32::MAX]
        );
    }

    /// How unevenly `threads` equal runs of a dispatch's `groups` rows of workgroups, taken in
    /// `stride`, cover the band: the most rows any run holds of any window of the band over or
    /// under its share (lavapipe gives each thread `groups / threads` workgroups in a row, the
    /// rest one by one).
    fn unevenness(groups: u32, stride: u32, threads: u32) -> f64 {
        let per = groups / threads;
        let mut worst: f64 = 0.0;
        for t in 0..threads {
            let mut mine = vec![false; groups as usize];
            for i in t * per..(t + 1) * per {
                mine[(u64::from(i) * u64::from(stride) % u64::from(groups)) as usize] = true;
            }
            let share = f64::from(per) / f64::from(groups);
            let (mut held, mut hi, mut lo) = (0.0, 0.0_f64, 0.0_f64);
            for (k, m) in mine.iter().enumerate() {
                held += f64::from(u8::from(*m));
                let over = held - share * (k + 1) as f64;
                (hi, lo) = (hi.max(over), lo.min(over));
            }
            worst = worst.max(hi - lo);
        }
        worst
    }

    /// The stride draws every row of a dispatch once, and any of 2, 4, 8 or 16 equal runs of
    /// its workgroups (a CPU rasterizer's threads) holds its share of every part of the band
    /// within 4 rows or a twelfth of them, where top to bottom the first of two runs holds
    /// the top half.
    #[test]
    fn a_row_stride_draws_every_row_once_and_spreads_each_run_over_the_band() {
        for groups in 1..=1024 {
            let s = row_stride(groups);
            let mut seen = vec![false; groups as usize];
            for i in 0..groups {
                let r = (u64::from(i) * u64::from(s) % u64::from(groups)) as usize;
                assert!(!seen[r], "{groups} rows, stride {s}: row {r} twice");
                seen[r] = true;
            }
            for threads in [2, 4, 8, 16] {
                if groups < threads {
                    continue;
                }
                let u = unevenness(groups, s, threads);
                let bound = (f64::from(groups) / 12.0).max(4.0);
                assert!(
                    u <= bound,
                    "{groups} rows, stride {s}, {threads} runs: {u} rows uneven (bound {bound})"
                );
            }
        }
        assert_eq!(
            row_stride(64),
            39,
            "64 / φ ≈ 39.6; 40 shares a factor with 64"
        );
        // In order, the first of two runs holds the top half: 16 rows over its share of it.
        assert_eq!(unevenness(64, 1, 2), 16.0);
    }

    #[test]
    fn output_rows_are_whole_copy_rows() {
        for w in [1, 15, 16, 17, 512, 913] {
            let p = output_pitch(w);
            assert!(p >= w && p - w < 16);
            assert_eq!(u64::from(p) * TEXEL_BYTES % 256, 0);
        }
    }
}
