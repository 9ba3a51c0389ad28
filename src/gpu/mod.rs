//! The GPU renderer (wgpu). It knows nothing of egui: the workstation hands it a device and a
//! queue; the command line and the tests make a headless one with [`GpuContext::headless`].
//!
//! | file | what |
//! |---|---|
//! | `mod.rs` | the context, shader sources with `#include` |
//! | `texture.rs` | the one volume texture per volume and its texture-value mapping |
//! | `raycast.rs` | single-pass ray casting (compute), parameters, readback |
//! | `params.rs` | the per-frame parameter block shared by every method |
//! | `slice.rs` | object-aligned, view-aligned and single-slice texture slicing (render pipelines, blending) |
//! | `blit.rs` | composites an offscreen rendering into a view of the workstation |
//! | `slice_view.rs` | one axis-aligned slice of the volume texture, windowed, drawn into a view |
//! | `probe.rs` | a bare trilinear-sampling probe: the speed ceiling for benchmarks |

pub mod blit;
pub mod params;
pub mod probe;
pub mod raycast;
pub mod slice;
pub mod slice_view;
pub mod texture;

use std::sync::Arc;

/// A device and queue, with what the adapter can do.
#[derive(Debug, Clone)]
pub struct GpuContext {
    pub device: Arc<wgpu::Device>,
    pub queue: Arc<wgpu::Queue>,
    pub adapter_info: wgpu::AdapterInfo,
    pub features: wgpu::Features,
}

/// Failure to get a GPU.
#[derive(Debug)]
pub struct GpuError(pub String);

impl std::fmt::Display for GpuError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for GpuError {}

/// Features used when the adapter has them.
pub fn wanted_features() -> wgpu::Features {
    wgpu::Features::TEXTURE_FORMAT_16BIT_NORM
        | wgpu::Features::FLOAT32_FILTERABLE
        | wgpu::Features::FLOAT32_BLENDABLE
}

impl GpuContext {
    /// A headless context. The adapter is chosen through wgpu's environment variables
    /// (`WGPU_BACKEND`, `WGPU_ADAPTER_NAME`, `WGPU_POWER_PREF`); on a machine without a GPU that is
    /// Mesa's lavapipe.
    pub fn headless() -> Result<Self, GpuError> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = pollster::block_on(wgpu::util::initialize_adapter_from_env_or_default(
            &instance, None,
        ))
        .map_err(|e| {
            GpuError(format!(
                "no GPU adapter ({e}); on a machine without a GPU install Mesa's software Vulkan driver (mesa-vulkan-drivers)"
            ))
        })?;
        let features = adapter.features() & wanted_features();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("voxview"),
            required_features: features,
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| GpuError(format!("cannot open the GPU device: {e}")))?;
        Ok(Self {
            device: Arc::new(device),
            queue: Arc::new(queue),
            adapter_info: adapter.get_info(),
            features,
        })
    }

    /// Wrap a device made elsewhere (the workstation's eframe render state).
    #[must_use]
    pub fn from_device(
        device: Arc<wgpu::Device>,
        queue: Arc<wgpu::Queue>,
        adapter_info: wgpu::AdapterInfo,
    ) -> Self {
        let features = device.features();
        Self {
            device,
            queue,
            adapter_info,
            features,
        }
    }

    /// Block until the GPU is idle.
    pub fn wait(&self) {
        let _ = self.device.poll(wgpu::PollType::wait_indefinitely());
    }
}

/// Layout of the bindings every method shares (`shaders/common/params.wgsl`): parameters, the
/// volume, its sampler, the LUT.
#[must_use]
pub fn common_layout_entries(visibility: wgpu::ShaderStages) -> [wgpu::BindGroupLayoutEntry; 4] {
    let entry = |binding, ty| wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty,
        count: None,
    };
    let texture = |view_dimension| wgpu::BindingType::Texture {
        sample_type: wgpu::TextureSampleType::Float { filterable: true },
        view_dimension,
        multisampled: false,
    };
    [
        entry(
            0,
            wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
        ),
        entry(1, texture(wgpu::TextureViewDimension::D3)),
        entry(
            2,
            wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
        ),
        entry(3, texture(wgpu::TextureViewDimension::D1)),
    ]
}

/// The bindings every method shares (`shaders/common/params.wgsl`): parameters, the volume,
/// its sampler and the LUT.
#[must_use]
pub fn common_entries<'a>(
    params: &'a wgpu::Buffer,
    volume: &'a wgpu::TextureView,
    sampler: &'a wgpu::Sampler,
    lut: &'a wgpu::TextureView,
) -> [wgpu::BindGroupEntry<'a>; 4] {
    [
        wgpu::BindGroupEntry {
            binding: 0,
            resource: params.as_entire_binding(),
        },
        wgpu::BindGroupEntry {
            binding: 1,
            resource: wgpu::BindingResource::TextureView(volume),
        },
        wgpu::BindGroupEntry {
            binding: 2,
            resource: wgpu::BindingResource::Sampler(sampler),
        },
        wgpu::BindGroupEntry {
            binding: 3,
            resource: wgpu::BindingResource::TextureView(lut),
        },
    ]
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

/// The WGSL sources under `shaders/`, embedded at build time.
const SOURCES: &[(&str, &str)] = &[
    (
        "common/fullscreen.wgsl",
        include_str!("../../shaders/common/fullscreen.wgsl"),
    ),
    ("blit.wgsl", include_str!("../../shaders/blit.wgsl")),
    (
        "slice_view.wgsl",
        include_str!("../../shaders/slice_view.wgsl"),
    ),
    (
        "common/params.wgsl",
        include_str!("../../shaders/common/params.wgsl"),
    ),
    (
        "common/ray.wgsl",
        include_str!("../../shaders/common/ray.wgsl"),
    ),
    (
        "common/sampling.wgsl",
        include_str!("../../shaders/common/sampling.wgsl"),
    ),
    (
        "common/classify.wgsl",
        include_str!("../../shaders/common/classify.wgsl"),
    ),
    (
        "common/shading.wgsl",
        include_str!("../../shaders/common/shading.wgsl"),
    ),
    (
        "common/composite.wgsl",
        include_str!("../../shaders/common/composite.wgsl"),
    ),
    ("raycast.wgsl", include_str!("../../shaders/raycast.wgsl")),
    ("probe.wgsl", include_str!("../../shaders/probe.wgsl")),
    (
        "common/iso.wgsl",
        include_str!("../../shaders/common/iso.wgsl"),
    ),
    ("slice.wgsl", include_str!("../../shaders/slice.wgsl")),
    (
        "slice_resolve.wgsl",
        include_str!("../../shaders/slice_resolve.wgsl"),
    ),
];

/// A shader's source with every `#include "file"` line replaced by that file (once each).
///
/// # Panics
/// If a name or an include is not among the embedded sources (a build error in practice:
/// the shader tests load every entry file).
#[must_use]
pub fn shader_source(name: &str) -> String {
    let mut seen = Vec::new();
    expand(name, &mut seen)
}

fn expand(name: &str, seen: &mut Vec<String>) -> String {
    if seen.iter().any(|s| s == name) {
        return String::new();
    }
    seen.push(name.to_string());
    let src = SOURCES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, s)| *s)
        .unwrap_or_else(|| panic!("shader '{name}' is not embedded"));
    let mut out = String::with_capacity(src.len());
    for line in src.lines() {
        if let Some(inc) = line.trim().strip_prefix("#include ") {
            out += &expand(inc.trim().trim_matches('"'), seen);
        } else {
            out += line;
            out.push('\n');
        }
    }
    out
}

/// Entry files of the GPU methods (for validation tests).
pub const ENTRY_SHADERS: &[&str] = &[
    "raycast.wgsl",
    "probe.wgsl",
    "slice.wgsl",
    "slice_resolve.wgsl",
    "blit.wgsl",
    "slice_view.wgsl",
];
