//! The one volume texture per loaded volume, shared by every view and method.
//!
//! | stored type | texture format | texture value t → stored value |
//! |---|---|---|
//! | u8 | `R16Unorm` (stored × 257), or `R8Unorm` with [`Precision::Compact`] | 255 t |
//! | u16 | `R16Unorm` (16 bits kept) | 65535 t |
//! | i16 | `R16Unorm`, biased by 32768 | 65535 t − 32768 |
//! | f32 | `R32Float` when filterable | t |
//!
//! Why u8 is widened by default: lavapipe filters `R8Unorm` with 8-bit fixed-point weights, and
//! the central-difference gradients built from those values shade differently from the f64
//! reference (measured on Colin27's shaded head: 773 of 9216 pixels off by more than 2 LSB with
//! `R8Unorm`, none with `R16Unorm` or `R32Float`). `Precision::Compact` keeps `R8Unorm` for half
//! the memory.
//!
//! Without `TEXTURE_FORMAT_16BIT_NORM`, 16-bit data goes to `R32Float` (exact: every 16-bit
//! integer is an f32) when `FLOAT32_FILTERABLE` is there. Without either, 16-bit and float data are
//! normalized over their range into `R16Float`, which keeps 11 significant bits: a relative error
//! up to 2⁻¹¹ of the value (about 2 HU on 12-bit CT), reported by [`VolumeTexture::precision`].

use super::{GpuContext, Pacing};
use crate::volume::{Volume, VoxelData, VoxelType};

/// The loader's pacing for the copy (a thread beside the window's): slabs of 2^20 voxels, each
/// written and waited for before the next, about 0.5 ms of lavapipe's queue a slab. The first
/// slab also carries wgpu's zero-fill of the whole texture (a 3D texture's first partial write
/// clears all of it): 160–170 ms for 512³ u16, against 196–212 ms for the one copy of the whole
/// (docs/PERFORMANCE.md, "Opening a volume").
pub const BESIDE_WINDOW: Pacing = Pacing::Slabs { voxels: 1 << 20 };

/// How 8-bit volumes are stored on the GPU.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Precision {
    /// Widen u8 to `R16Unorm` where available, so filtering is exact.
    #[default]
    Exact,
    /// Keep u8 as `R8Unorm` (half the memory; coarser filtering on some adapters).
    Compact,
}

/// The uploaded volume and the linear map from texture values to stored values. A clone is
/// another handle on the same texture.
#[derive(Debug, Clone)]
pub struct VolumeTexture {
    pub texture: wgpu::Texture,
    pub view: wgpu::TextureView,
    pub format: wgpu::TextureFormat,
    /// stored = t × scale + bias
    pub scale: f64,
    pub bias: f64,
    /// Data units = stored × slope + intercept (the volume's value map).
    pub slope: f64,
    pub intercept: f64,
    pub dims: [u32; 3],
}

impl VolumeTexture {
    /// Upload a volume with [`Precision::Exact`]. Refuses volumes larger than the device's 3D
    /// texture limit.
    pub fn upload(ctx: &GpuContext, volume: &Volume) -> Result<Self, String> {
        Self::upload_with(ctx, volume, Precision::Exact)
    }

    /// Upload a volume with the given precision for 8-bit data, in one submission.
    pub fn upload_with(
        ctx: &GpuContext,
        volume: &Volume,
        precision: Precision,
    ) -> Result<Self, String> {
        Self::upload_paced(ctx, volume, precision, Pacing::Whole)
    }

    /// Upload a volume with the given precision for 8-bit data, its copy onto the queue as
    /// `pacing` says: in slabs of z-slices, each encoded, written and waited for in turn (one
    /// slab's texels in memory at a time besides the volume), or as one texture with its data.
    /// The texels do not depend on the pacing.
    pub fn upload_paced(
        ctx: &GpuContext,
        volume: &Volume,
        precision: Precision,
        pacing: Pacing,
    ) -> Result<Self, String> {
        let limit = ctx.device.limits().max_texture_dimension_3d;
        let dims = volume.dims();
        if dims.iter().any(|&n| n > limit as usize) {
            return Err(format!(
                "volume {dims:?} exceeds this GPU's 3D texture limit of {limit} per side"
            ));
        }
        let dims = dims.map(|n| n as u32);
        let [lo, hi] = volume.range();
        let map = volume.value_map();
        // Stored-value range (for the R16Float fallback).
        let (s_lo, s_hi) = {
            let a = (lo - map.intercept) / map.slope;
            let b = (hi - map.intercept) / map.slope;
            (a.min(b), a.max(b))
        };
        let norm = |x: f64| {
            if s_hi > s_lo {
                (x - s_lo) / (s_hi - s_lo)
            } else {
                0.0
            }
        };
        let data = volume.data();
        let exact = Encoding::exact(ctx, volume.voxel_type(), precision);
        let (format, texel_bytes, scale, bias) = match exact {
            Some(e) => (e.format(), e.texel_bytes(), e.scale(), e.bias()),
            None => (wgpu::TextureFormat::R16Float, 2, s_hi - s_lo, s_lo),
        };
        // The texels of voxels `r` (x fastest, then y, then z).
        let encode = |r: std::ops::Range<usize>| match exact {
            Some(e) => e.encode_range(data, r),
            None => {
                let h: Vec<u16> = r.map(|i| half_bits(norm(data.get_f64(i)) as f32)).collect();
                bytemuck::cast_slice(&h).to_vec()
            }
        };
        let texture = match pacing {
            Pacing::Whole => super::image::texture_with_data(
                ctx,
                "volume",
                dims,
                wgpu::TextureDimension::D3,
                format,
                &encode(0..data.len()),
            ),
            Pacing::Slabs { .. } => {
                let texture = super::image::texture_3d(
                    ctx,
                    "volume",
                    dims,
                    format,
                    wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                );
                let [x, y, z] = dims;
                let slice = x as usize * y as usize;
                let slices = pacing.slices(dims, 1);
                for z0 in (0..z).step_by(slices as usize) {
                    let depth = slices.min(z - z0);
                    let first = z0 as usize * slice;
                    ctx.queue.write_texture(
                        wgpu::TexelCopyTextureInfo {
                            texture: &texture,
                            mip_level: 0,
                            origin: wgpu::Origin3d { x: 0, y: 0, z: z0 },
                            aspect: wgpu::TextureAspect::All,
                        },
                        &encode(first..first + depth as usize * slice),
                        wgpu::TexelCopyBufferLayout {
                            offset: 0,
                            bytes_per_row: Some(x * texel_bytes as u32),
                            rows_per_image: Some(y),
                        },
                        wgpu::Extent3d {
                            width: x,
                            height: y,
                            depth_or_array_layers: depth,
                        },
                    );
                    ctx.submit_paced(pacing, None);
                }
                texture
            }
        };
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        Ok(Self {
            texture,
            view,
            format,
            scale,
            bias,
            slope: map.slope,
            intercept: map.intercept,
            dims,
        })
    }

    /// A texture of `dims` texels in `encoding`, uninitialized, for volumes whose voxels are
    /// written into it piece by piece (a brick pool), with the value map of the volume it holds.
    #[must_use]
    pub fn blank(
        ctx: &GpuContext,
        label: &str,
        dims: [u32; 3],
        encoding: Encoding,
        map: crate::volume::ValueMap,
    ) -> Self {
        let format = encoding.format();
        let texture = super::image::texture_3d(
            ctx,
            label,
            dims,
            format,
            wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        );
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        Self {
            texture,
            view,
            format,
            scale: encoding.scale(),
            bias: encoding.bias(),
            slope: map.slope,
            intercept: map.intercept,
            dims,
        }
    }

    /// The texture value that holds data value `d`.
    #[must_use]
    pub fn texture_from_data(&self, d: f64) -> f64 {
        ((d - self.intercept) / self.slope - self.bias) / self.scale
    }

    /// The largest error of a texel against its stored value, in texture units (0 for exact
    /// formats).
    #[must_use]
    pub fn precision(&self) -> f64 {
        match self.format {
            wgpu::TextureFormat::R16Float => 2f64.powi(-11),
            _ => 0.0,
        }
    }
}

/// How stored values of a voxel type become texels without loss (the table above, less the
/// `R16Float` fallback).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// u8 widened to `R16Unorm` (× 257).
    WideU8,
    /// u8 as `R8Unorm`.
    U8,
    /// u16 as `R16Unorm`.
    U16,
    /// i16 biased by 32768 into `R16Unorm`.
    I16,
    /// Any type as `R32Float`.
    F32,
}

impl Encoding {
    /// The exact encoding of a type on this adapter, `None` where only `R16Float` is left.
    #[must_use]
    pub fn exact(ctx: &GpuContext, ty: VoxelType, precision: Precision) -> Option<Self> {
        let norm16 = ctx
            .features
            .contains(wgpu::Features::TEXTURE_FORMAT_16BIT_NORM);
        let f32_filter = ctx.features.contains(wgpu::Features::FLOAT32_FILTERABLE);
        match ty {
            VoxelType::U8 if norm16 && precision == Precision::Exact => Some(Self::WideU8),
            VoxelType::U8 => Some(Self::U8),
            VoxelType::U16 if norm16 => Some(Self::U16),
            VoxelType::I16 if norm16 => Some(Self::I16),
            _ if f32_filter => Some(Self::F32),
            _ => None,
        }
    }

    #[must_use]
    pub fn format(self) -> wgpu::TextureFormat {
        match self {
            Self::WideU8 | Self::U16 | Self::I16 => wgpu::TextureFormat::R16Unorm,
            Self::U8 => wgpu::TextureFormat::R8Unorm,
            Self::F32 => wgpu::TextureFormat::R32Float,
        }
    }

    /// Bytes of one texel.
    #[must_use]
    pub fn texel_bytes(self) -> usize {
        match self {
            Self::U8 => 1,
            Self::WideU8 | Self::U16 | Self::I16 => 2,
            Self::F32 => 4,
        }
    }

    /// stored = t × scale + bias
    #[must_use]
    pub fn scale(self) -> f64 {
        match self {
            Self::WideU8 | Self::U8 => 255.0,
            Self::U16 | Self::I16 => 65535.0,
            Self::F32 => 1.0,
        }
    }

    #[must_use]
    pub fn bias(self) -> f64 {
        if self == Self::I16 { -32768.0 } else { 0.0 }
    }

    /// Voxel `i` of `data` as texel bytes, appended to `out`.
    pub fn push(self, data: &VoxelData, i: usize, out: &mut Vec<u8>) {
        match (self, data) {
            (Self::WideU8, VoxelData::U8(v)) => {
                out.extend_from_slice(&(u16::from(v[i]) * 257).to_ne_bytes());
            }
            (Self::U8, VoxelData::U8(v)) => out.push(v[i]),
            (Self::U16, VoxelData::U16(v)) => out.extend_from_slice(&v[i].to_ne_bytes()),
            (Self::I16, VoxelData::I16(v)) => {
                out.extend_from_slice(&(v[i].cast_unsigned() ^ 0x8000).to_ne_bytes());
            }
            (_, d) => out.extend_from_slice(&(d.get_f64(i) as f32).to_ne_bytes()),
        }
    }

    /// Voxels `r` of `data` as texel bytes.
    #[must_use]
    pub fn encode_range(self, data: &VoxelData, r: std::ops::Range<usize>) -> Vec<u8> {
        match (self, data) {
            (Self::U8, VoxelData::U8(v)) => v[r].to_vec(),
            (Self::U16, VoxelData::U16(v)) => bytemuck::cast_slice(&v[r]).to_vec(),
            _ => {
                let mut out = Vec::with_capacity(r.len() * self.texel_bytes());
                for i in r {
                    self.push(data, i, &mut out);
                }
                out
            }
        }
    }
}

/// IEEE half-precision bits of an f32 in [0, 1] (round to nearest even).
pub(crate) fn half_bits(x: f32) -> u16 {
    let x = x.clamp(0.0, 1.0);
    if x == 0.0 {
        return 0;
    }
    let bits = x.to_bits();
    let exp = ((bits >> 23) & 0xff) as i32 - 127 + 15;
    let mant = bits & 0x7f_ffff;
    if exp <= 0 {
        // Subnormal half.
        let m = (mant | 0x80_0000) >> (1 - exp);
        let r = (m + 0x1000 + ((m >> 13) & 1) - 1) >> 13;
        return r as u16;
    }
    let r = ((exp as u32) << 10) | (mant >> 13);
    let round = mant & 0x1fff;
    let r = if round > 0x1000 || (round == 0x1000 && (r & 1) == 1) {
        r + 1
    } else {
        r
    };
    r as u16
}

#[cfg(test)]
mod tests {
    use super::half_bits;

    #[test]
    fn half_conversion_of_known_values() {
        assert_eq!(half_bits(1.0), 0x3c00);
        assert_eq!(half_bits(0.5), 0x3800);
        assert_eq!(half_bits(0.0), 0);
        assert_eq!(half_bits(0.333_333_34), 0x3555);
    }
}
