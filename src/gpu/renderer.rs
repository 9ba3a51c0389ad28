//! What every GPU method implements: [`MethodRenderer`], rendering one [`Frame`] into a texture.
//! A method owns its pipelines and its entry shader; the volume texture, the classification
//! table and the occupancy come from [`super::scene::VolumeScene`], which registers the methods.

use super::GpuContext;
use super::classify::ClassTable;
use super::occupancy::Occupancy;
use super::params::{Params, SliceParams};
use super::texture::VolumeTexture;
use crate::camera::OrbitCamera;
use crate::method::MethodOptions;
use crate::render::{BoxGeometry, RenderSettings, SampleAt};
use crate::transfer::MAX_LAYERS;

/// Everything one rendering reads.
pub struct Frame<'a> {
    pub ctx: &'a GpuContext,
    pub volume: &'a VolumeTexture,
    pub geometry: &'a BoxGeometry,
    /// The volume's value range in data units.
    pub range: [f64; 2],
    pub camera: &'a OrbitCamera,
    /// The settings as rendered (a coarse quality already applied).
    pub settings: &'a RenderSettings,
    pub size: (u32, u32),
    pub class: &'a ClassTable,
    pub occupancy: &'a Occupancy,
    /// The gradient volume, or a placeholder where the settings do not shade with it.
    pub gradients: &'a wgpu::TextureView,
    /// The gradient volume holds the values too (`super::gradients::holds_values`).
    pub gradient_values: bool,
    pub options: &'a MethodOptions,
    /// A brick pool's page tables, when `volume` is a pool (src/gpu/bricked.rs).
    pub bricks: Option<BrickBuffers<'a>>,
    /// The image is drawn once (a coarse image of a moving view), not band after band from
    /// one camera: a method may choose code that compiles once for every view over code that
    /// runs faster (slicing on lavapipe: [`super::TRANSIENT_SLICE_SHADER`]). The image is the
    /// same either way.
    pub transient: bool,
}

/// The buffers a bricked ray caster reads besides the pool (`shaders/common/bricks.wgsl`).
#[derive(Debug, Clone, Copy)]
pub struct BrickBuffers<'a> {
    pub pages: &'a wgpu::Buffer,
    pub info: &'a wgpu::Buffer,
}

impl Frame<'_> {
    /// The parameter block of this frame.
    #[must_use]
    pub fn params(&self, slices: Option<SliceParams>) -> Params {
        Params::new(
            self.volume,
            self.geometry,
            self.range,
            self.camera,
            self.settings,
            self.size,
            slices,
        )
    }

    /// The parameter block in a buffer (bound as `super::params_binding` says).
    #[must_use]
    pub fn params_buffer(&self, slices: Option<SliceParams>) -> wgpu::Buffer {
        self.buffer_of(&self.params(slices))
    }

    /// A parameter block in a buffer.
    #[must_use]
    pub fn buffer_of(&self, params: &Params) -> wgpu::Buffer {
        use wgpu::util::DeviceExt;
        self.ctx
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("params"),
                contents: bytemuck::bytes_of(params),
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::STORAGE,
            })
    }
}

/// Which code a pipeline variant contains (the shader's `override` constants).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Variant {
    pub shading: bool,
    pub layers: u32,
    pub blend: u32,
    pub skip: bool,
    /// Samples at segment midpoints ([`SampleAt::Mid`]).
    pub mid: bool,
    /// Shading samples the gradient volume.
    pub precomputed: bool,
    /// Samples are classified (false: a transparent classification, iso layers alone).
    pub classify: bool,
    /// Segments are pre-integrated ([`RenderSettings::pre_integrated`]).
    pub pre: bool,
    /// Gradient opacity ([`RenderSettings::gradient_opacity_on`]).
    pub grad_opacity: bool,
    /// The 2D transfer function ([`RenderSettings::tf2d_on`]).
    pub tf2d: bool,
    /// Adaptive segments from the cells' multipliers (an occupancy that holds them).
    pub adaptive: bool,
    /// Refined segments ([`RenderSettings::refined`]; set by the ray caster).
    pub refine: bool,
    /// Ray casting with iso layers marches to the first crossing without the iso code
    /// ([`crate::method::MethodOptions::iso_split`]; set by the ray caster).
    pub iso_split: bool,
    /// The gradient volume holds the values: a shaded sample's value and gradient in one
    /// fetch ([`Frame::gradient_values`]; set by the ray caster and the slicing methods).
    pub values: bool,
}

impl Variant {
    #[must_use]
    pub fn of(settings: &RenderSettings) -> Self {
        Self {
            shading: settings.shading.enabled,
            layers: settings.layers.len().min(MAX_LAYERS) as u32,
            blend: super::params::blend_code(settings.blend),
            skip: false,
            mid: settings.sample_at == SampleAt::Mid,
            precomputed: super::gradients::needed(settings),
            classify: !settings.classification.transparent(),
            pre: settings.pre_integrated(),
            grad_opacity: settings.gradient_opacity_on(),
            tf2d: settings.tf2d_on(),
            adaptive: false,
            refine: false,
            iso_split: false,
            values: false,
        }
    }

    /// The `override` constants every method's shader declares, for this variant (a method
    /// adds its own).
    #[must_use]
    pub fn constants(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("SHADING", f64::from(u8::from(self.shading))),
            ("LAYERS", f64::from(self.layers)),
            ("BLEND", f64::from(self.blend)),
            ("MID", f64::from(u8::from(self.mid))),
            ("PRECOMPUTED", f64::from(u8::from(self.precomputed))),
            ("GRAD_OPACITY", f64::from(u8::from(self.grad_opacity))),
            ("TF2D", f64::from(u8::from(self.tf2d))),
            ("CLASSIFY", f64::from(u8::from(self.classify))),
            ("PRE", f64::from(u8::from(self.pre))),
        ]
    }
}

/// A pipeline a frame needs that its method has not made yet, to be made on another thread
/// ([`MethodRenderer::pipeline_job`]): the window goes on drawing while a driver compiles it.
pub struct PipelineJob {
    /// The code the pipeline holds (for a warm-up of the same code elsewhere).
    pub variant: Variant,
    make: Box<dyn FnOnce() + Send>,
}

impl PipelineJob {
    /// A job of `variant` that `make` does, keeping the pipeline with its method.
    #[must_use]
    pub fn new(variant: Variant, make: Box<dyn FnOnce() + Send>) -> Self {
        Self { variant, make }
    }

    /// Make the pipeline (blocking while the driver compiles it); the method renders with it
    /// from then on.
    pub fn run(self) {
        (self.make)();
    }
}

impl std::fmt::Debug for PipelineJob {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PipelineJob")
            .field("variant", &self.variant)
            .finish_non_exhaustive()
    }
}

/// A GPU method.
pub trait MethodRenderer: Send + Sync {
    /// Render into a new texture (`Rgba32Float`, or `Rgba16Float` where an accumulation target
    /// must blend and f32 does not), composited over the background, alpha the accumulated
    /// opacity. The work is submitted, not waited for.
    fn render(&self, frame: &Frame<'_>) -> wgpu::Texture;

    /// Render image rows `rows` of the frame into `target` (an image of the frame's size, of
    /// the kind [`MethodRenderer::render`] returns: [`band_target`] for ray casting,
    /// `super::slice::image_for` for slicing), each pixel exactly as `render` makes it: a
    /// rendering in bands, from row 0 down, one band a frame, ends as the one-shot image.
    /// `false` (nothing rendered) for a method that renders whole images only.
    fn render_rows(
        &self,
        _frame: &Frame<'_>,
        _target: &wgpu::Texture,
        _rows: std::ops::Range<u32>,
    ) -> bool {
        false
    }

    /// The pipeline `frame` needs, where the method has not made it yet and can make it on
    /// another thread; `None` where it has it (or makes its pipelines as it renders).
    fn pipeline_job(&self, _frame: &Frame<'_>) -> Option<PipelineJob> {
        None
    }
}

/// A band's target must be the image's size: `Err` naming both where it is not.
pub fn check_band_target(target: &wgpu::Texture, size: (u32, u32)) -> Result<(), String> {
    if (target.width(), target.height()) == size {
        return Ok(());
    }
    Err(format!(
        "band target {}×{} is not the image's {}×{}",
        target.width(),
        target.height(),
        size.0,
        size.1
    ))
}

/// The image a method that renders in bands writes: `Rgba32Float`, storage, copied into and
/// sampled.
#[must_use]
pub fn band_target(ctx: &GpuContext, size: (u32, u32)) -> wgpu::Texture {
    super::image::image_target(
        ctx,
        "raycast output",
        size,
        wgpu::TextureFormat::Rgba32Float,
        wgpu::TextureUsages::STORAGE_BINDING
            | wgpu::TextureUsages::TEXTURE_BINDING
            | wgpu::TextureUsages::COPY_DST,
    )
}
