//! [`VolumeScene`]: the GPU facade every caller renders through — the command line, `bench`, the
//! tests and the workstation. It owns the one volume texture, the min–max grid, the
//! classification table and the occupancy (each cached by what it depends on), and the
//! methods' renderers (made on first use); it renders any GPU [`Method`] into a texture.
//!
//! A method is registered in [`renderer_for`] — one arm per method.

use std::collections::HashMap;

use super::classify::{ClassTable, Classifier};
use super::gradients::{GradientBuilder, GradientVolume};
use super::image::GpuImage;
use super::occupancy::Occupancy;
use super::raycast::Raycaster;
use super::renderer::{Frame, MethodRenderer, PipelineJob, band_target};
use super::slice::{Proxy, Slicer};
use super::texture::{Precision, VolumeTexture};
use super::{GpuContext, Pacing};
use crate::camera::OrbitCamera;
use crate::method::{Method, MethodOptions, Quality};
use crate::render::{BlendMode, BoxGeometry, RenderSettings};
use crate::skipping::MinMaxGrid;
use crate::volume::Volume;

/// How a slicing method of `req` blends (the single slice composites); `None` for other
/// methods.
fn slicing_blend(req: &RenderRequest) -> Option<BlendMode> {
    match req.method {
        Method::SliceView | Method::SliceObject => Some(req.settings.blend),
        Method::SliceSingle => Some(BlendMode::Composite),
        _ => None,
    }
}

/// How a method's image is best cut into bands of rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Banding {
    /// The rows a band is best a multiple of: ray casting dispatches workgroups 8 rows high
    /// (`shaders/raycast.wgsl`), so a band of 9 rows costs about what 16 do; slicing
    /// rasterizes through a scissor, so each row costs its own (1).
    pub granule: u32,
    /// Whether a band costs so much whatever its rows that a frame should draw one band, as
    /// many rows as its budget holds. Slicing draws every slice for every band: on lavapipe
    /// about 13 ms a band through the CT head at 512² (1350 scissored triangles), against a
    /// few ms for a band of background rows, so the cheapest band seen understates it. Ray
    /// casting's band is one dispatch.
    pub whole_frame: bool,
}

/// The renderer of a GPU method; `None` for the CPU reference.
fn renderer_for(
    ctx: &GpuContext,
    classification: &wgpu::BindGroupLayout,
    method: Method,
) -> Option<Box<dyn MethodRenderer>> {
    Some(match method {
        Method::Raycast => Box::new(Raycaster::new(ctx, classification)),
        Method::SliceView => Box::new(Slicer::new(ctx, classification, Proxy::ViewAligned)),
        Method::SliceObject => Box::new(Slicer::new(ctx, classification, Proxy::ObjectAligned)),
        Method::SliceSingle => Box::new(Slicer::new(ctx, classification, Proxy::Single)),
        Method::Reference => return None,
    })
}

/// One rendering: what it shows and how.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderRequest {
    pub method: Method,
    pub settings: RenderSettings,
    pub camera: OrbitCamera,
    /// The image size at full quality.
    pub size: (u32, u32),
    pub options: MethodOptions,
    pub quality: Quality,
}

impl RenderRequest {
    /// A full-quality request with the default options.
    #[must_use]
    pub fn new(
        method: Method,
        settings: RenderSettings,
        camera: OrbitCamera,
        size: (u32, u32),
    ) -> Self {
        Self {
            method,
            settings,
            camera,
            size,
            options: MethodOptions::default(),
            quality: Quality::Full,
        }
    }

    /// The size and settings as rendered (the quality applied).
    #[must_use]
    pub fn resolved(&self) -> ((u32, u32), RenderSettings) {
        let (size, step) = self.quality.apply(self.size, self.settings.step);
        let mut s = self.settings.clone();
        s.step = step;
        (size, s)
    }
}

/// Counters for the status bar, tests and benchmarks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SceneStats {
    /// Classification tables uploaded.
    pub class_uploads: u64,
    /// Occupancies computed.
    pub occupancy_builds: u64,
    /// Gradient volumes built by the scene.
    pub gradient_builds: u64,
    /// Gradient volumes built elsewhere and installed ([`VolumeScene::install_gradients`]).
    pub gradients_installed: u64,
}

/// A scene's gradient volume to build on another thread ([`VolumeScene::gradient_job`]).
pub struct GradientJob {
    ctx: GpuContext,
    texture: VolumeTexture,
    geometry: BoxGeometry,
    range: [f64; 2],
    step: f64,
    values: bool,
    token: u64,
}

/// What a [`GradientJob`] built, for [`VolumeScene::install_gradients`].
pub struct BuiltGradients {
    volume: GradientVolume,
    token: u64,
}

impl GradientJob {
    /// Build the gradient volume onto the queue as `pacing` says, telling `go` after each
    /// submission how many of how many are done; `None` when `go` stopped it.
    #[must_use]
    pub fn run(
        self,
        pacing: Pacing,
        go: &mut dyn FnMut(u32, u32) -> bool,
    ) -> Option<BuiltGradients> {
        let volume = GradientBuilder::new(&self.ctx).build(
            &self.ctx,
            &self.texture,
            &self.geometry,
            self.range,
            self.step,
            self.values,
            pacing,
            go,
        )?;
        Some(BuiltGradients {
            volume,
            token: self.token,
        })
    }
}

/// A volume on the GPU and everything rendering it needs.
pub struct VolumeScene {
    ctx: GpuContext,
    pub texture: VolumeTexture,
    pub grid: MinMaxGrid,
    pub range: [f64; 2],
    pub geometry: BoxGeometry,
    /// Nodes per axis of pre-integration tables for this volume.
    pub pre_size: usize,
    classifier: Classifier,
    class: Option<ClassTable>,
    occupancy: Option<Occupancy>,
    /// Tables and occupancies of earlier settings, kept for renderings that come back to them
    /// ([`Self::keep_resources`]; empty unless asked for).
    spare_class: Vec<ClassTable>,
    spare_occupancy: Vec<Occupancy>,
    /// Whether a rendering that needs no gradient volume keeps it
    /// ([`Self::keep_resources`]).
    keep: bool,
    /// Whether its gradient volumes hold the values ([`Self::set_gradient_values`]).
    gradient_values: bool,
    /// The gradient volume, while renderings shade with precomputed gradients.
    gradients: Option<GradientVolume>,
    gradient_builder: Option<GradientBuilder>,
    /// A gradient volume being built elsewhere ([`Self::gradient_job`]): its job's token and
    /// central-difference step (f64 bits). Meanwhile renderings that would sample it compute
    /// their gradients on the fly.
    gradients_coming: Option<(u64, u64)>,
    no_gradients: wgpu::TextureView,
    renderers: HashMap<Method, Box<dyn MethodRenderer>>,
    pub stats: SceneStats,
}

impl std::fmt::Debug for VolumeScene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VolumeScene")
            .field("dims", &self.texture.dims)
            .field("range", &self.range)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl VolumeScene {
    /// Upload a volume ([`Precision::Exact`]) and build its min–max grid.
    pub fn new(ctx: &GpuContext, volume: &Volume) -> Result<Self, String> {
        Self::with_precision(ctx, volume, Precision::Exact)
    }

    /// Upload a volume with the given precision for 8-bit data.
    pub fn with_precision(
        ctx: &GpuContext,
        volume: &Volume,
        precision: Precision,
    ) -> Result<Self, String> {
        Self::paced(ctx, volume, precision, Pacing::Whole)
    }

    /// Upload a volume, its texture's copy onto the queue as `pacing` says (the workstation's
    /// loader: in slabs, [`super::texture::BESIDE_WINDOW`]).
    pub fn paced(
        ctx: &GpuContext,
        volume: &Volume,
        precision: Precision,
        pacing: Pacing,
    ) -> Result<Self, String> {
        let texture = VolumeTexture::upload_paced(ctx, volume, precision, pacing)?;
        Ok(Self {
            gradient_values: super::gradients::holds_values(ctx, texture.dims),
            texture,
            grid: MinMaxGrid::build(volume),
            range: volume.range(),
            geometry: BoxGeometry::of(volume),
            pre_size: crate::transfer::preintegrate::table_size(volume),
            classifier: Classifier::new(ctx),
            class: None,
            occupancy: None,
            spare_class: Vec::new(),
            spare_occupancy: Vec::new(),
            keep: false,
            gradients: None,
            gradient_builder: None,
            gradients_coming: None,
            no_gradients: super::gradients::placeholder(ctx),
            renderers: HashMap::new(),
            stats: SceneStats::default(),
            ctx: ctx.clone(),
        })
    }

    /// Keep every classification table, occupancy and gradient volume a rendering made, so that
    /// renderings that take turns between settings (a benchmark's configurations, round after
    /// round) find them made and measure only their rendering. Off by default: a scene holds
    /// what its last rendering used (a gradient volume is 8 or 16 bytes a voxel).
    pub fn keep_resources(&mut self) {
        self.keep = true;
    }

    /// The classification table last used, if any.
    #[must_use]
    pub fn class_table(&self) -> Option<&ClassTable> {
        self.class.as_ref()
    }

    /// The occupancy last used, if any.
    #[must_use]
    pub fn occupancy(&self) -> Option<&Occupancy> {
        self.occupancy.as_ref()
    }

    /// The gradient volume, if one is held (renderings with precomputed gradients build it;
    /// others free it).
    #[must_use]
    pub fn gradient_volume(&self) -> Option<&GradientVolume> {
        self.gradients.as_ref()
    }

    /// Build the gradient volume for central differences `step` voxels apart, unless it is
    /// built, onto the queue as `pacing` says, before a rendering needs it (a rendering that
    /// needs it builds it in one dispatch; one that does not frees it). The workstation's
    /// loader builds it on its own thread instead, after handing the scene over
    /// ([`Self::gradient_job`]).
    pub fn build_gradients(&mut self, step: f64, pacing: Pacing) {
        if self
            .gradients
            .as_ref()
            .is_none_or(|g| g.step_bits != step.to_bits() || g.values != self.gradient_values)
        {
            let builder = self
                .gradient_builder
                .get_or_insert_with(|| GradientBuilder::new(&self.ctx));
            self.gradients = builder.build(
                &self.ctx,
                &self.texture,
                &self.geometry,
                self.range,
                step,
                self.gradient_values,
                pacing,
                &mut |_, _| true,
            );
            self.stats.gradient_builds += 1;
        }
    }

    /// Give the scene a gradient volume for `step` that is never built (zeros) where it has
    /// none for that step: for a scene that renders only so that the driver compiles the
    /// pipelines (src/gpu/warm.rs), which bind one of the same format and size. Images shaded
    /// from it are wrong.
    pub fn unbuilt_gradients(&mut self, step: f64) {
        if !self.has_gradients_for(step) {
            self.gradients = Some(GradientVolume::unbuilt(
                &self.ctx,
                self.texture.dims,
                step,
                self.gradient_values,
            ));
        }
    }

    /// A job that builds this scene's gradient volume for central differences `step` voxels
    /// apart on another thread (the workstation's loader, after handing the scene to the
    /// window), for [`Self::install_gradients`]. Until it is installed, renderings that would
    /// sample a gradient volume of that step compute their gradients on the fly instead, so
    /// that a shaded volume shows before its gradient volume is built (seconds on lavapipe
    /// for 512³); a rendering that asks for another step builds its own, as ever.
    #[must_use]
    pub fn gradient_job(&mut self, step: f64) -> GradientJob {
        static TOKENS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let token = TOKENS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.gradients_coming = Some((token, step.to_bits()));
        GradientJob {
            ctx: self.ctx.clone(),
            texture: self.texture.clone(),
            geometry: self.geometry,
            range: self.range,
            step,
            values: self.gradient_values,
            token,
        }
    }

    /// Whether the gradient volumes this scene builds from now on hold each voxel's value
    /// beside its gradient, so that the ray caster takes both in one fetch (the default:
    /// [`super::gradients::holds_values`]). A gradient volume of the other kind is built again
    /// when a rendering next needs one. The images differ only by the gradients' precision
    /// (f32 against f16).
    pub fn set_gradient_values(&mut self, values: bool) {
        self.gradient_values = values;
    }

    /// Whether a gradient volume is being built elsewhere for this scene.
    #[must_use]
    pub fn gradients_coming(&self) -> bool {
        self.gradients_coming.is_some()
    }

    /// Whether renderings that sample a gradient volume for central differences `step`
    /// voxels apart have it, or are waiting for the one a [`GradientJob`] builds.
    #[must_use]
    pub fn has_gradients_for(&self, step: f64) -> bool {
        let bits = step.to_bits();
        self.gradients
            .as_ref()
            .is_some_and(|g| g.step_bits == bits && g.values == self.gradient_values)
            || self.gradients_coming.is_some_and(|(_, s)| s == bits)
    }

    /// Wait no more for the gradient volume of the last [`Self::gradient_job`] (its build was
    /// stopped): renderings that need one build it themselves again, and that job's volume is
    /// refused.
    pub fn forget_gradient_job(&mut self) {
        self.gradients_coming = None;
    }

    /// Take the gradient volume a [`GradientJob`] of this scene built: `true` when it is now
    /// the scene's. It is not taken from another scene's job, nor when the scene built one
    /// itself meanwhile (a rendering asked for another step); either way the scene then
    /// waits for none.
    pub fn install_gradients(&mut self, built: BuiltGradients) -> bool {
        let Some((token, _)) = self.gradients_coming else {
            return false;
        };
        if token != built.token {
            return false;
        }
        self.gradients_coming = None;
        if self.gradients.is_some() {
            return false;
        }
        self.gradients = Some(built.volume);
        self.stats.gradients_installed += 1;
        true
    }

    /// `req` as a rendering of it here runs now ([`Self::while_gradients_come`]): what a
    /// second device must render to compile the same code (src/gpu/warm.rs).
    #[must_use]
    pub fn as_rendered(&self, req: &RenderRequest) -> RenderRequest {
        let mut r = req.clone();
        self.while_gradients_come(&mut r.settings);
        r
    }

    /// The settings a rendering of `settings` runs with: gradients on the fly where it would
    /// sample a gradient volume still being built elsewhere.
    fn while_gradients_come(&self, settings: &mut RenderSettings) {
        let step = settings.shading.gradient_step.to_bits();
        if super::gradients::needed(settings)
            && self.gradients_coming.is_some_and(|(_, s)| s == step)
            && self.gradients.as_ref().is_none_or(|g| g.step_bits != step)
        {
            settings.shading.gradients = crate::render::Gradients::OnTheFly;
        }
    }

    /// Make the classification table, the occupancy and the gradient volume current for these
    /// (resolved) settings.
    fn prepare(&mut self, settings: &RenderSettings, skip: bool) {
        if super::gradients::needed(settings) {
            self.build_gradients(settings.shading.gradient_step, Pacing::Whole);
        } else if !self.keep {
            // Freed when a rendering does not need it: 8 or 16 bytes a voxel.
            self.gradients = None;
        }
        // Keys are compared against the settings in place: a frame that changes nothing clones
        // nothing.
        let geometry = self.geometry;
        let (ctx, texture, range, pre_size) = (&self.ctx, &self.texture, self.range, self.pre_size);
        let (classifier, stats) = (&self.classifier, &mut self.stats);
        make_current(
            &mut self.class,
            &mut self.spare_class,
            self.keep,
            |c| c.key.matches(settings, &geometry),
            || {
                stats.class_uploads += 1;
                classifier.table(ctx, settings, texture, range, &geometry, pre_size)
            },
        );
        let (class, grid) = (self.class.as_ref(), &self.grid);
        make_current(
            &mut self.occupancy,
            &mut self.spare_occupancy,
            self.keep,
            |o| o.key.matches(settings, skip),
            || {
                stats.occupancy_builds += 1;
                Occupancy::build(
                    ctx,
                    settings,
                    skip,
                    texture,
                    range,
                    geometry.spacing,
                    grid,
                    class,
                )
            },
        );
    }

    /// Render into a new texture (submitted, not waited for) and the size it has. Errors for
    /// the CPU reference, which is no GPU method.
    pub fn render(&mut self, req: &RenderRequest) -> Result<(wgpu::Texture, (u32, u32)), String> {
        self.with_frame(req, |renderer, frame| renderer.render(frame))
    }

    /// Whether `method` renders in bands ([`Self::render_rows`]): every GPU method.
    #[must_use]
    pub fn renders_in_bands(method: Method) -> bool {
        method != Method::Reference
    }

    /// How a refinement of `req` is best cut into bands ([`Self::render_rows`]).
    #[must_use]
    pub fn banding(req: &RenderRequest) -> Banding {
        if slicing_blend(req).is_some() {
            Banding {
                granule: 1,
                whole_frame: true,
            }
        } else {
            Banding {
                granule: 8,
                whole_frame: false,
            }
        }
    }

    /// Render rows `rows` of `req` into `target` (a [`Self::band_target`] of the request;
    /// submitted, not waited for): the rows as [`Self::render`] makes them, once every band
    /// before them in the image has been drawn into `target` (a refinement draws them from
    /// row 0 down). `Ok(false)` (nothing rendered) for a method that renders whole images only.
    pub fn render_rows(
        &mut self,
        req: &RenderRequest,
        target: &wgpu::Texture,
        rows: std::ops::Range<u32>,
    ) -> Result<bool, String> {
        let (size, _) = req.resolved();
        super::renderer::check_band_target(target, size)?;
        let (format, usage) = self.band_needs(req);
        if target.format() != format || !target.usage().contains(usage) {
            return Err(format!(
                "band target ({:?}, {:?}) is not {}'s image ({format:?}, {usage:?})",
                target.format(),
                target.usage(),
                req.method.label()
            ));
        }
        self.with_frame(req, |renderer, frame| {
            renderer.render_rows(frame, target, rows)
        })
        .map(|(done, _)| done)
    }

    /// An image for [`Self::render_rows`] of `req`: its resolved size, the format its
    /// method renders (ray casting: [`band_target`]; slicing: [`super::slice::image_for`]).
    #[must_use]
    pub fn band_target(&self, req: &RenderRequest) -> wgpu::Texture {
        let (size, _) = req.resolved();
        match slicing_blend(req) {
            Some(blend) => super::slice::image_for(&self.ctx, blend, size),
            None => band_target(&self.ctx, size),
        }
    }

    /// The format and usage a band target of `req` must have.
    fn band_needs(&self, req: &RenderRequest) -> (wgpu::TextureFormat, wgpu::TextureUsages) {
        match slicing_blend(req) {
            Some(BlendMode::Composite) => (
                super::slice::accumulation_format(&self.ctx),
                wgpu::TextureUsages::RENDER_ATTACHMENT,
            ),
            Some(_) => (
                wgpu::TextureFormat::Rgba32Float,
                wgpu::TextureUsages::STORAGE_BINDING,
            ),
            // Ray casting copies its rows in (src/gpu/raycast.rs).
            None => (
                wgpu::TextureFormat::Rgba32Float,
                wgpu::TextureUsages::COPY_DST,
            ),
        }
    }

    /// Prepare what `req` needs and run `f` on its method and frame.
    fn with_frame<R>(
        &mut self,
        req: &RenderRequest,
        f: impl FnOnce(&dyn MethodRenderer, &Frame<'_>) -> R,
    ) -> Result<(R, (u32, u32)), String> {
        let (size, mut settings) = req.resolved();
        self.while_gradients_come(&mut settings);
        if size.0 == 0 || size.1 == 0 {
            return Err(format!("image size {}×{} is empty", size.0, size.1));
        }
        if !self.renderers.contains_key(&req.method) {
            let r = renderer_for(&self.ctx, &self.classifier.layout, req.method)
                .ok_or_else(|| format!("{} is not a GPU method", req.method.label()))?;
            self.renderers.insert(req.method, r);
        }
        self.prepare(&settings, req.options.skip);
        let (Some(class), Some(occupancy), Some(renderer)) = (
            self.class.as_ref(),
            self.occupancy.as_ref(),
            self.renderers.get(&req.method),
        ) else {
            return Err("the scene could not prepare the rendering".into());
        };
        let frame = Frame {
            ctx: &self.ctx,
            volume: &self.texture,
            geometry: &self.geometry,
            range: self.range,
            camera: &req.camera,
            settings: &settings,
            size,
            class,
            occupancy,
            gradients: self
                .gradients
                .as_ref()
                .filter(|_| super::gradients::needed(&settings))
                .map_or(&self.no_gradients, |g| &g.view),
            gradient_values: self
                .gradients
                .as_ref()
                .is_some_and(|g| g.values && super::gradients::needed(&settings)),
            options: &req.options,
            bricks: None,
            transient: matches!(req.quality, Quality::Coarse { .. }),
        };
        Ok((f(renderer.as_ref(), &frame), size))
    }

    /// The pipeline a rendering of `req` needs that its method has not made yet and can make
    /// on another thread ([`MethodRenderer::pipeline_job`]); `None` where it has it. Prepares
    /// the scene for `req` as a rendering of it would.
    pub fn pipeline_job(&mut self, req: &RenderRequest) -> Result<Option<PipelineJob>, String> {
        self.with_frame(req, |renderer, frame| renderer.pipeline_job(frame))
            .map(|(job, _)| job)
    }

    /// The device the scene is on.
    #[must_use]
    pub fn ctx(&self) -> &GpuContext {
        &self.ctx
    }

    /// Render and read the image back (blocking).
    pub fn render_image(&mut self, req: &RenderRequest) -> Result<GpuImage, String> {
        let (tex, size) = self.render(req)?;
        Ok(GpuImage::read(&self.ctx, &tex, size))
    }
}

/// Make `current` a resource that `serves`: it as it is, else a kept one that does (taken from
/// `spare`), else a new one from `make`; the one it replaces goes to `spare` where the scene
/// keeps its resources, else is dropped.
fn make_current<T>(
    current: &mut Option<T>,
    spare: &mut Vec<T>,
    keep: bool,
    serves: impl Fn(&T) -> bool,
    make: impl FnOnce() -> T,
) {
    if current.as_ref().is_some_and(&serves) {
        return;
    }
    let next = match spare.iter().position(&serves) {
        Some(i) => spare.swap_remove(i),
        None => make(),
    };
    if let Some(old) = current.replace(next)
        && keep
    {
        spare.push(old);
    }
}

#[cfg(test)]
mod tests {
    use super::super::classify::ClassKey;
    use super::super::occupancy::OccupancyKey;
    use crate::render::{BlendMode, BoxGeometry, RenderSettings};
    use crate::transfer::{Classification, IsoLayer, TransferFunction};
    use crate::volume::phantom;

    /// Settings that differ in what a table or an occupancy depends on, and in what it does not.
    fn variants() -> Vec<RenderSettings> {
        let base = RenderSettings::new(Classification::Lut(TransferFunction::ramp(0.0, 1.0, 0.3)));
        let mut out = vec![base.clone()];
        let mut s = base.clone();
        s.step = 0.25;
        out.push(s);
        let mut s = base.clone();
        s.blend = BlendMode::Maximum;
        out.push(s);
        let mut s = base.clone();
        s.classification = Classification::ThesisGraph;
        out.push(s);
        let mut s = base.clone();
        s.layers.push(IsoLayer {
            value: 0.5,
            color: [1.0; 3],
            opacity: 1.0,
        });
        out.push(s);
        let mut s = base;
        s.shading.enabled = true;
        s.jitter = false;
        out.push(s);
        out
    }

    #[test]
    fn keys_match_exactly_the_settings_that_make_equal_keys() {
        let geo = BoxGeometry::of(&phantom::from_spec("box:8").expect("phantom"));
        let all = variants();
        for a in &all {
            for b in &all {
                let (ka, kb) = (ClassKey::of(a, &geo), ClassKey::of(b, &geo));
                assert_eq!(ka.matches(b, &geo), ka == kb, "class key {a:?} / {b:?}");
                for (sa, sb) in [(true, true), (true, false), (false, true), (false, false)] {
                    let (oa, ob) = (OccupancyKey::of(a, sa), OccupancyKey::of(b, sb));
                    assert_eq!(oa.matches(b, sb), oa == ob, "occupancy key {sa} {sb}");
                }
            }
        }
    }
}
