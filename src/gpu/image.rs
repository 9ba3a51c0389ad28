//! Images on the GPU and back: render targets, blocking readback, and [`GpuImage`], the linear
//! RGBA f32 image every method's rendering reads back as.

use super::GpuContext;

/// An image read back from the GPU: linear RGBA, f32, row-major from the top-left.
#[derive(Debug, Clone, PartialEq)]
pub struct GpuImage {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<[f32; 4]>,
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

    /// Read a rendering back (blocking): `Rgba32Float` or `Rgba16Float`; NaN pixels if the device
    /// is lost.
    #[must_use]
    pub fn read(ctx: &GpuContext, tex: &wgpu::Texture, size: (u32, u32)) -> Self {
        let n = (size.0 * size.1) as usize;
        let half = tex.format() == wgpu::TextureFormat::Rgba16Float;
        let pixels = read_texture(ctx, tex, size, if half { 8 } else { 16 }).map_or_else(
            || vec![[f32::NAN; 4]; n],
            |bytes| {
                if half {
                    bytemuck::cast_slice::<u8, u16>(&bytes)
                        .chunks_exact(4)
                        .map(|c| [0, 1, 2, 3].map(|k| half_to_f32(c[k])))
                        .collect()
                } else {
                    bytemuck::cast_slice::<u8, f32>(&bytes)
                        .chunks_exact(4)
                        .map(|c| [c[0], c[1], c[2], c[3]])
                        .collect()
                }
            },
        );
        Self {
            width: size.0,
            height: size.1,
            pixels,
        }
    }
}

/// IEEE half to f32.
#[must_use]
pub fn half_to_f32(h: u16) -> f32 {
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

/// A texture the shaders sample (the volume, the LUT, the occupancy), filled with `bytes`
/// (layer-major), one mip level.
#[must_use]
pub fn texture_with_data(
    ctx: &GpuContext,
    label: &str,
    size: [u32; 3],
    dimension: wgpu::TextureDimension,
    format: wgpu::TextureFormat,
    bytes: &[u8],
) -> wgpu::Texture {
    use wgpu::util::DeviceExt;
    ctx.device.create_texture_with_data(
        &ctx.queue,
        &wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d {
                width: size[0],
                height: size[1],
                depth_or_array_layers: size[2],
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension,
            format,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        },
        wgpu::util::TextureDataOrder::LayerMajor,
        bytes,
    )
}

/// An empty 3D texture of `format` and `dims` with the given usages.
pub fn texture_3d(
    ctx: &GpuContext,
    label: &str,
    dims: [u32; 3],
    format: wgpu::TextureFormat,
    usage: wgpu::TextureUsages,
) -> wgpu::Texture {
    ctx.device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d {
            width: dims[0],
            height: dims[1],
            depth_or_array_layers: dims[2],
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D3,
        format,
        usage,
        view_formats: &[],
    })
}

/// A 2D image target of `format` and `size` with the given usages (plus copying out).
#[must_use]
pub fn image_target(
    ctx: &GpuContext,
    label: &str,
    (width, height): (u32, u32),
    format: wgpu::TextureFormat,
    usage: wgpu::TextureUsages,
) -> wgpu::Texture {
    ctx.device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: usage | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    })
}

/// Copy a 2D texture back to the CPU (blocking): its rows, unpadded, `bytes_per_pixel` each.
/// `None` when the buffer could not be mapped (device lost).
#[must_use]
pub fn read_texture(
    ctx: &GpuContext,
    tex: &wgpu::Texture,
    (width, height): (u32, u32),
    bytes_per_pixel: u32,
) -> Option<Vec<u8>> {
    let row = width * bytes_per_pixel;
    let padded =
        row.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: u64::from(padded) * u64::from(height),
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let mut enc = ctx
        .device
        .create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("readback"),
        });
    enc.copy_texture_to_buffer(
        tex.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &buffer,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(padded),
                rows_per_image: Some(height),
            },
        },
        wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
    );
    ctx.queue.submit([enc.finish()]);
    let slice = buffer.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    ctx.wait();
    rx.recv().ok()?.ok()?;
    let out = {
        let data = slice.get_mapped_range().ok()?;
        let mut out = Vec::with_capacity((row * height) as usize);
        for y in 0..height as usize {
            let start = y * padded as usize;
            out.extend_from_slice(&data[start..start + row as usize]);
        }
        out
    };
    buffer.unmap();
    Some(out)
}
