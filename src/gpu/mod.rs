//! The GPU renderer (wgpu). It knows nothing of egui: the workstation hands it a device and a
//! queue; the command line and the tests make a headless one with [`GpuContext::headless`].
//! Everything renders through [`scene::VolumeScene`].
//!
//! | file | what |
//! |---|---|
//! | `mod.rs` | the context, the bindings every method shares |
//! | `shaders.rs` | the WGSL sources (found under `shaders/` at build time), `#include`, the shared constants |
//! | `scene.rs` | `VolumeScene`: the facade — volume texture, grid, cached classification and occupancy, the methods' registry |
//! | `renderer.rs` | the `MethodRenderer` trait every method implements, its `Frame`, pipeline variants |
//! | `raycast.rs` | single-pass ray casting (compute) |
//! | `bricked.rs` | `BrickedScene`: bricked multi-resolution ray casting of an OME-Zarr store — brick pool, page tables, streaming, eviction |
//! | `slice.rs` | object-aligned, view-aligned and single-slice texture slicing (render pipelines, blending) |
//! | `classify.rs` | classification: the LUT table and its bind group (group 1), the step correction |
//! | `occupancy.rs` | per-macrocell occupancy for exact empty-space skipping |
//! | `gradients.rs` | the gradient volume: central differences once per voxel, for precomputed gradients |
//! | `params.rs` | the per-frame parameter block (a Pod struct mirrored by WGSL) |
//! | `image.rs` | render targets, readback, `GpuImage` |
//! | `texture.rs` | the one volume texture per volume and its texture-value mapping |
//! | `blit.rs` | composites an offscreen rendering into a view of the workstation |
//! | `slice_view.rs` | one axis-aligned slice of the volume texture, windowed, drawn into a view |
//! | `probe.rs` | a bare trilinear-sampling probe: the speed ceiling for benchmarks |

pub mod blit;
pub mod bricked;
pub mod classify;
pub mod gradients;
pub mod image;
pub mod occupancy;
pub mod params;
pub mod probe;
pub mod raycast;
pub mod renderer;
pub mod scene;
pub mod shaders;
pub mod slice;
pub mod slice_view;
pub mod texture;
pub mod timer;
pub mod warm;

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

/// The features a GPU timer needs (`timer::GpuTimer`): timestamps between commands.
pub const TIMESTAMP_FEATURES: wgpu::Features =
    wgpu::Features::TIMESTAMP_QUERY.union(wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS);

/// Features used when the adapter has them.
pub fn wanted_features() -> wgpu::Features {
    wgpu::Features::TEXTURE_FORMAT_16BIT_NORM
        | wgpu::Features::FLOAT32_FILTERABLE
        | wgpu::Features::FLOAT32_BLENDABLE
        | TIMESTAMP_FEATURES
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

    /// Submit what the queue holds (texture and buffer writes) and block until it is done: a
    /// thread that uploads runs the copies itself, not the next submission of another.
    pub fn flush(&self) {
        self.queue.submit(std::iter::empty());
        self.wait();
    }

    /// Submit what the queue holds and, where `pacing` asks for slabs, block until it is done.
    pub fn submit_paced(&self, pacing: Pacing, commands: Option<wgpu::CommandBuffer>) {
        let submitted = self.queue.submit(commands);
        if matches!(pacing, Pacing::Slabs { .. }) {
            let _ = self.device.poll(wgpu::PollType::Wait {
                submission_index: Some(submitted),
                timeout: None,
            });
        }
    }
}

/// How a long piece of GPU work over a volume (its texture's copy, its gradient volume) goes onto
/// the queue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// One submission over the whole volume, not waited for: for work a rendering needs now.
    Whole,
    /// Slabs of about `voxels` voxels each, each submitted and waited for before the next:
    /// whole z-slices for a copy ([`Self::slices`]), bands of rows of a few slices for a
    /// compute pass ([`Self::slab`]). For a thread beside the window's: on a GPU with one
    /// queue (lavapipe), a frame the window submits meanwhile then waits behind one slab, not
    /// the whole piece of work.
    Slabs { voxels: u64 },
}

impl Pacing {
    /// The z-slices of one submission for a volume of `dims`, a multiple of `granule` (the
    /// slices of a compute workgroup; 1 for a copy).
    #[must_use]
    pub fn slices(self, dims: [u32; 3], granule: u32) -> u32 {
        let [x, y, z] = dims;
        match self {
            Pacing::Whole => z.next_multiple_of(granule),
            Pacing::Slabs { voxels } => {
                let slice = u64::from(x) * u64::from(y);
                let n = (voxels / slice.max(1)).clamp(1, u64::from(z));
                (n as u32).next_multiple_of(granule)
            }
        }
    }

    /// The rows and z-slices `[rows, slices]` of one submission of a compute pass over a
    /// volume of `dims` whose workgroups are `granule` voxels on a side: whole slices, a
    /// multiple of `granule` ([`Self::slices`]), where `voxels` holds `granule` of them; else
    /// bands of rows (a multiple of `granule`) of a layer `granule` slices deep, so that a
    /// slab of a large volume is as small as asked (512² slices: 2^18 voxels are a quarter
    /// of a layer of four).
    #[must_use]
    pub fn slab(self, dims: [u32; 3], granule: u32) -> [u32; 2] {
        let [x, y, _] = dims;
        match self {
            Pacing::Slabs { voxels }
                if voxels < u64::from(x) * u64::from(y) * u64::from(granule) =>
            {
                let row = u64::from(x) * u64::from(granule);
                let rows = (voxels / row.max(1)).clamp(1, u64::from(y)) as u32;
                [rows.next_multiple_of(granule), granule]
            }
            _ => [y.next_multiple_of(granule), self.slices(dims, granule)],
        }
    }
}

/// The sampler of the volume (and of textures that live on its grid): trilinear, clamped to the
/// edge.
#[must_use]
pub fn volume_sampler(ctx: &GpuContext, label: &str) -> wgpu::Sampler {
    ctx.device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some(label),
        address_mode_u: wgpu::AddressMode::ClampToEdge,
        address_mode_v: wgpu::AddressMode::ClampToEdge,
        address_mode_w: wgpu::AddressMode::ClampToEdge,
        mag_filter: wgpu::FilterMode::Linear,
        min_filter: wgpu::FilterMode::Linear,
        ..Default::default()
    })
}

/// How the parameters are bound for shaders of these stages: a read-only storage buffer for
/// compute shaders, a uniform buffer for the rasterizer's. Mesa's lavapipe (the software Vulkan
/// driver) folds uniform-buffer values that steer branches into a compute shader and compiles
/// it again whenever one changes: with the parameters in a uniform buffer every new camera cost
/// the ray caster an LLVM compile (0.3 s for a 64² image with two iso-surfaces, against 10 ms;
/// docs/PERFORMANCE.md). The rasterizer's slicing shaders read them per fragment, where a
/// uniform buffer is the cheaper (10–15 % on CT bone; 1.6× at 512² against the camera alone
/// from storage), though there too a new camera costs a compile (about 105 ms), which is why
/// images drawn once (a drag's coarse images) are sliced by `slice_transient.wgsl`, reading
/// them from storage ([`params_binding_of`]).
#[must_use]
pub fn params_binding(visibility: wgpu::ShaderStages) -> wgpu::BufferBindingType {
    if visibility == wgpu::ShaderStages::COMPUTE {
        wgpu::BufferBindingType::Storage { read_only: true }
    } else {
        wgpu::BufferBindingType::Uniform
    }
}

/// The entry shader that slices images drawn once, with the parameters in storage.
pub const TRANSIENT_SLICE_SHADER: &str = "slice_transient.wgsl";

/// How entry shader `name` (of these stages) binds the parameters: as [`params_binding`] says,
/// except [`TRANSIENT_SLICE_SHADER`], which reads them from a read-only storage buffer.
#[must_use]
pub fn params_binding_of(name: &str, visibility: wgpu::ShaderStages) -> wgpu::BufferBindingType {
    if name == TRANSIENT_SLICE_SHADER {
        wgpu::BufferBindingType::Storage { read_only: true }
    } else {
        params_binding(visibility)
    }
}

/// Layout of the bindings every method shares (`shaders/common/params.wgsl`, group 0):
/// parameters (bound as [`params_binding`] says), the volume, its sampler.
#[must_use]
pub fn common_layout_entries(visibility: wgpu::ShaderStages) -> [wgpu::BindGroupLayoutEntry; 3] {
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
                ty: params_binding(visibility),
                has_dynamic_offset: false,
                min_binding_size: None,
            },
        ),
        entry(1, texture(wgpu::TextureViewDimension::D3)),
        entry(
            2,
            wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
        ),
    ]
}

/// The bindings every method shares (`shaders/common/params.wgsl`, group 0): parameters, the
/// volume, its sampler.
#[must_use]
pub fn common_entries<'a>(
    params: &'a wgpu::Buffer,
    volume: &'a wgpu::TextureView,
    sampler: &'a wgpu::Sampler,
) -> [wgpu::BindGroupEntry<'a>; 3] {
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
    ]
}

#[cfg(test)]
mod tests {
    use super::Pacing;

    #[test]
    fn a_slab_is_as_small_as_asked_in_whole_workgroups() {
        let slabs = |voxels| Pacing::Slabs { voxels };
        // 512³ beside the window: a quarter of a layer of four slices, 2^18 voxels.
        assert_eq!(slabs(1 << 18).slab([512; 3], 4), [128, 4]);
        assert_eq!(512 * 128 * 4, 1 << 18);
        // A layer or more: whole slices, a multiple of four.
        assert_eq!(slabs(1 << 20).slab([512; 3], 4), [512, 4]);
        assert_eq!(slabs(3 << 20).slab([512; 3], 4), [512, 12]);
        // Less than a row of workgroups: one.
        assert_eq!(slabs(1).slab([18; 3], 4), [4, 4]);
        // Rows and slices round up to whole workgroups; the whole volume in one.
        assert_eq!(slabs(18 * 4 * 6).slab([18; 3], 4), [8, 4]);
        assert_eq!(Pacing::Whole.slab([18, 17, 15], 4), [20, 16]);
        // A copy's slabs are whole slices.
        assert_eq!(slabs(1 << 18).slices([512; 3], 1), 1);
    }
}
