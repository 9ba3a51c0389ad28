//! One axis-aligned slice of the shared volume texture, windowed to grey
//! (`shaders/slice_view.wgsl`), drawn into an `Rgba8Unorm` image of the view's size that is
//! redrawn only when the view changes; where a bricked store gives the view a detail (a finer
//! level's voxels around the crosshair, [`crate::bricking::SliceDetail`]), drawn from that. The view-to-slice map, the axes and the window come
//! from [`crate::inspect`], so what is drawn is what the readout reports.

use super::GpuContext;
use super::texture::{Encoding, Precision, VolumeTexture};
use crate::bricking::SliceDetail;
use crate::inspect::{Axis, ViewFlip, ViewMap, WindowLevel};
use crate::volume::io::zarr::bricks::Brick;
use crate::volume::{ValueMap, VoxelType};

/// Words in the uniform block (`SliceView` in the shader).
const WORDS: usize = 24;

/// What one slice view shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SliceViewParams {
    pub axis: Axis,
    /// Slice index along the axis's normal.
    pub index: usize,
    /// The map from view pixels to slice fractions, and the view's size in pixels.
    pub map: ViewMap,
    /// The view's mirroring of the voxel order (the display convention).
    pub flip: ViewFlip,
    pub view_px: [f64; 2],
    /// The crosshair (voxels): a detail is centred on it.
    pub crosshair: [usize; 3],
    pub window: WindowLevel,
    pub nearest: bool,
    /// Display RGB outside the slice.
    pub background: [f32; 3],
}

/// The slice-view pipeline for one target format.
#[derive(Debug)]
pub struct SliceViewRenderer {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
}

/// The format of slice images (display values).
pub const IMAGE_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// A view's uniform buffer and bindings (made once per view and volume).
#[derive(Debug)]
pub struct SliceViewBinding {
    buffer: wgpu::Buffer,
    bind: wgpu::BindGroup,
}

/// A rendered slice image.
#[derive(Debug)]
pub struct SliceImage {
    pub texture: wgpu::Texture,
    pub size: (u32, u32),
}

impl SliceViewRenderer {
    /// The pipeline drawing slice images ([`IMAGE_FORMAT`]).
    #[must_use]
    pub fn new(ctx: &GpuContext) -> Self {
        let target = IMAGE_FORMAT;
        let device = &ctx.device;
        let module = super::shaders::module(ctx, "slice_view.wgsl");
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("slice view"),
            entries: &{
                let [a, b, c] = super::common_layout_entries(wgpu::ShaderStages::FRAGMENT);
                let mut detail = b;
                detail.binding = 3;
                [a, b, c, detail]
            },
        });
        let pipeline = super::blit::fullscreen_pipeline(
            ctx,
            "slice view",
            &module,
            "fs_slice",
            &layout,
            target,
            &[],
        );
        let sampler = super::volume_sampler(ctx, "slice view");
        Self {
            pipeline,
            layout,
            sampler,
        }
    }

    /// Bindings for one view of `volume`, with its detail texture if it has one.
    #[must_use]
    pub fn binding(
        &self,
        ctx: &GpuContext,
        volume: &VolumeTexture,
        detail: Option<&VolumeTexture>,
    ) -> SliceViewBinding {
        let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("slice view"),
            size: (WORDS * 4) as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("slice view"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: buffer.as_entire_binding(),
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
                    resource: wgpu::BindingResource::TextureView(&detail.unwrap_or(volume).view),
                },
            ],
        });
        SliceViewBinding { buffer, bind }
    }

    /// Render a view into a new image of `size` pixels (submitted; not waited for); `detail`:
    /// the map from the volume's texture coordinates to those of the binding's detail, across
    /// and down ([`crate::bricking::BrickGrid::slice_detail_map`]).
    pub fn render(
        &self,
        ctx: &GpuContext,
        binding: &SliceViewBinding,
        volume: &VolumeTexture,
        p: &SliceViewParams,
        size: (u32, u32),
        detail: Option<([f64; 2], [f64; 2])>,
    ) -> SliceImage {
        ctx.queue.write_buffer(
            &binding.buffer,
            0,
            bytemuck::cast_slice(&words(volume, p, detail)),
        );
        let texture = super::image::image_target(
            ctx,
            "slice view",
            size,
            IMAGE_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let mut enc = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("slice view"),
            });
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("slice view"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &binding.bind, &[]);
            pass.draw(0..3, 0..1);
        }
        ctx.queue.submit([enc.finish()]);
        SliceImage { texture, size }
    }
}

/// The uniform block for a view.
fn words(
    volume: &VolumeTexture,
    p: &SliceViewParams,
    detail: Option<([f64; 2], [f64; 2])>,
) -> [u32; WORDS] {
    let ([sa, sb], [oa, ob]) = detail.unwrap_or(([0.0; 2], [0.0; 2]));
    let (a, b, flip) = p.axis.plane_axes();
    let n = p.axis.normal();
    let dims = volume.dims.map(f64::from);
    let index = (p.index as f64).min(dims[n] - 1.0);
    let [lo_d, hi_d] = p.window.bounds();
    let (lo, hi) = (
        volume.texture_from_data(lo_d),
        volume.texture_from_data(hi_d),
    );
    let inv_width = if hi != lo { 1.0 / (hi - lo) } else { 0.0 };
    let f = |x: f64| (x as f32).to_bits();
    // uv spans the view: fraction = uv × (view px × scale) + offset.
    [
        f(p.view_px[0] * p.map.scale[0]),
        f(p.view_px[1] * p.map.scale[1]),
        f(p.map.offset[0]),
        f(p.map.offset[1]),
        a as u32,
        b as u32,
        n as u32,
        // Down runs against its axis for z-up views, and again when the view is mirrored.
        u32::from(flip != p.flip.down),
        f((index + 0.5) / dims[n]),
        f(lo),
        f(inv_width),
        u32::from(p.nearest),
        p.background[0].to_bits(),
        p.background[1].to_bits(),
        p.background[2].to_bits(),
        1f32.to_bits(),
        u32::from(p.flip.across),
        u32::from(detail.is_some()),
        0,
        0,
        f(sa),
        f(sb),
        f(oa),
        f(ob),
    ]
}

/// A slice detail's voxels from its level's bricks (each holding its origin, size and voxels,
/// x fastest), as a texture encoded like `like` (the volume texture the view shows, whose
/// window and value map then apply unchanged). An error where `like` is not an exact encoding
/// of `ty`, or a brick is missing.
pub fn detail_texture(
    ctx: &GpuContext,
    d: &SliceDetail,
    brick: [usize; 3],
    bricks: &[std::sync::Arc<Brick>],
    ty: VoxelType,
    like: &VolumeTexture,
    map: ValueMap,
) -> Result<VolumeTexture, String> {
    let encoding = Encoding::exact(ctx, ty, Precision::Exact)
        .filter(|e| e.format() == like.format && e.scale() == like.scale && e.bias() == like.bias)
        .ok_or("the volume texture is not an exact encoding of its voxels")?;
    let by_brick: std::collections::HashMap<[usize; 3], &Brick> = bricks
        .iter()
        .map(|b| {
            let at = [0, 1, 2].map(|a| b.origin[a] / brick[a].max(1));
            (at, b.as_ref())
        })
        .collect();
    let dims = d.dims();
    let [a, b, n] = d.axes;
    let mut bytes = Vec::with_capacity(dims.iter().product::<usize>() * encoding.texel_bytes());
    let [w, h] = d.size();
    for j in 0..h {
        for i in 0..w {
            let mut p = [0; 3];
            p[a] = d.lo[0] + i;
            p[b] = d.lo[1] + j;
            p[n] = d.slice;
            let at = [0, 1, 2].map(|k| p[k] / brick[k].max(1));
            let br = by_brick
                .get(&at)
                .ok_or_else(|| format!("brick {at:?} of level {} is missing", d.level))?;
            let q = [0, 1, 2].map(|k| p[k] - br.origin[k]);
            if (0..3).any(|k| q[k] >= br.dims[k]) {
                return Err(format!(
                    "brick {at:?} of level {} does not hold voxel {p:?}",
                    d.level
                ));
            }
            encoding.push(
                &br.data,
                q[0] + br.dims[0] * (q[1] + br.dims[1] * q[2]),
                &mut bytes,
            );
        }
    }
    // The loop runs across then down: texel order (x fastest) when across is the lower axis.
    let bytes = if a < b {
        bytes
    } else {
        let t = encoding.texel_bytes();
        let mut out = vec![0; bytes.len()];
        for j in 0..h {
            for i in 0..w {
                let (src, dst) = ((j * w + i) * t, (i * h + j) * t);
                out[dst..dst + t].copy_from_slice(&bytes[src..src + t]);
            }
        }
        out
    };
    let size = dims.map(|x| x as u32);
    let detail = VolumeTexture::blank(ctx, "slice detail", size, encoding, map);
    ctx.queue.write_texture(
        detail.texture.as_image_copy(),
        &bytes,
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(size[0] * encoding.texel_bytes() as u32),
            rows_per_image: Some(size[1]),
        },
        wgpu::Extent3d {
            width: size[0],
            height: size[1],
            depth_or_array_layers: size[2],
        },
    );
    Ok(detail)
}
