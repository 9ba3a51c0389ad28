//! The GPU side of the workstation: one [`VolumeScene`] (the volume texture shared by the 3D
//! view, the three slice views and the compare tab), the slice-view and blit pipelines, and the
//! `egui_wgpu` callbacks that render offscreen in `prepare` and composite in `paint`. A 3D
//! rendering is redone only when what it depends on (the request) changed; otherwise the last
//! image is composited again.
//!
//! A full-quality image (every GPU method renders in bands: ray casting by rows of its dispatch,
//! slicing through a scissor) is refined across frames: a quick preview first where the last
//! image shows another view, then bands of rows, each sized from the last band's measured time
//! so a frame's rendering stays within its budget (what [`FRAME_TARGET_MS`] leaves of a frame
//! after the window's own painting, measured), drawn over the preview as they finish. The
//! finished image is the one-shot image bit for bit; any other request (a drag's coarse image,
//! a new camera) abandons it.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, channel};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use eframe::{egui, egui_wgpu};

use crate::bricking::{SliceDetail, SliceViewport};
use crate::gpu::GpuContext;
use crate::gpu::blit::{Blit, BlitSource};
use crate::gpu::bricked::{BrickStats, BrickedOptions, BrickedScene};
use crate::gpu::image::GpuImage;
use crate::gpu::scene::{BuiltGradients, GradientJob, RenderRequest, VolumeScene};
use crate::gpu::slice_view::{SliceImage, SliceViewBinding, SliceViewParams, SliceViewRenderer};
use crate::gpu::texture::VolumeTexture;
use crate::gpu::timer::GpuTimer;
use crate::gpu::warm::Warmer;
use crate::method::{Method, Quality};
use crate::volume::Volume;
use crate::volume::io::zarr::Store;
use crate::volume::io::zarr::bricks::{BrickCache, BrickKey};

/// What a refining frame may take in all (wall time): the window's own painting, measured
/// between one frame's bands and the next's, and the frame's bands, which get what is left
/// within [`BAND_BUDGET_LIMITS_MS`].
pub const FRAME_TARGET_MS: f64 = 125.0;
/// What a frame's bands may take (wall time, GPU work included) before the window's painting
/// has been measured: with its ~40 ms under lavapipe, frames near 120 ms.
pub const BAND_BUDGET_MS: f64 = 72.0;
/// The least and the most a frame's bands may take: a window whose painting takes most of
/// [`FRAME_TARGET_MS`] still refines, and one that paints in no time (a real GPU) still
/// answers input about ten times a second.
pub const BAND_BUDGET_LIMITS_MS: (f64, f64) = (36.0, 100.0);
/// The window's painting is the longest of this many frames' (the budget follows a slower
/// frame at once, a faster one after a few).
pub const PAINT_FRAMES: usize = 4;
/// How far a frame's last band may go over the budget (and over a band's target) where it
/// finishes the image: a frame of its own would pay the window's own ~40 ms for a few rows
/// (Shepp–Logan at 512²: 1–5 ms of rows in the third frame of a 126 ms image). Such a frame is
/// planned to take at most [`FRAME_TARGET_MS`] and this.
pub const FINISH_OVER_MS: f64 = 15.0;
/// The preview's resolution (a fraction of the view's) where a refinement starts on a view the
/// last image does not show.
pub const PREVIEW_SCALE: f32 = 0.125;
/// The most rows a band of an image with no row costs to plan from may have: a few rows of
/// background say nothing of the rows below (Colin27 skin and brain at 512²: rows 49–81 took
/// 5.5 ms, rows 81–145 132 ms).
pub const UNPLANNED_ROWS: u32 = 32;
/// Bytes of decoded bricks the slice views' details keep (their own cache, beside the 3D
/// view's).
pub const SLICE_CACHE_BYTES: u64 = 192 << 20;
/// The longest side of a slice view's detail, in voxels of its level.
pub const SLICE_DETAIL_SIDE: usize = 512;

/// Bytes of bricks one frame uploads to the pool at most while a store streams in: a brick
/// pass's CPU work (assembling each slot's apron) stays a small share of a frame.
pub const BRICK_UPLOAD_PER_FRAME: u64 = 8 << 20;
/// What a frame's image of a view whose bricks are still streaming in may take (wall time):
/// its resolution follows from the last one's time. The full-quality image is refined in bands
/// once the view has settled.
pub const STREAM_BUDGET_MS: f64 = 40.0;
/// The resolution (a fraction of the view's) of those images: at most, at least, at first.
const STREAM_SCALE: [f32; 3] = [0.5, 0.0625, 0.0625];

/// A full-quality image that shades from a gradient volume still being built beside the window
/// is refined from it, not with gradients on the fly, where the build expects to be done within
/// this (the view shows its preview meanwhile): a refinement on the fly would hold the build
/// back and then be drawn again (Colin27: its 7 M voxels take about 0.7 s; a 512³ volume's
/// 12–15 s are not waited for).
pub const GRADIENT_WAIT_MS: f64 = 1500.0;

/// How far a bricked view has streamed (a summary of [`BrickStats`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BrickProgress {
    pub wanted: usize,
    pub resident: usize,
    pub failed: usize,
    pub over_budget: usize,
    pub gpu_bytes: u64,
    pub cpu_bytes: u64,
    /// The step's unit in finest-level voxels (1: the view reaches the finest level).
    pub step_factor: f64,
    /// [`BrickStats::settled`]: streaming more will not change the image.
    pub settled: bool,
}

impl BrickProgress {
    fn of(s: &BrickStats) -> Self {
        Self {
            wanted: s.wanted,
            resident: s.resident,
            failed: s.failed,
            over_budget: s.over_budget,
            gpu_bytes: s.gpu_bytes,
            cpu_bytes: s.cpu_bytes,
            step_factor: s.step_factor,
            settled: s.settled(),
        }
    }
}

/// Counters for the status bar, the tests and the UI benchmark.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RenderStats {
    /// 3D images finished (a frame that changed nothing adds none; a refined image counts once,
    /// when its last band is done).
    pub renders: u64,
    /// Bands of refinements rendered, and previews.
    pub bands: u64,
    /// Bands whose cost (for planning the next ones) came from GPU timestamps, not the wall
    /// clock ([`crate::gpu::timer`]; only where the device has timestamp queries).
    pub gpu_timed_bands: u64,
    pub previews: u64,
    /// The refinement under way: rows done and rows.
    pub refining: Option<(u32, u32)>,
    /// Wall time from a refinement's start to its last band (its frames included).
    pub last_refine_ms: f64,
    /// Classification table uploads.
    pub lut_uploads: u64,
    /// Volumes uploaded on the window's thread (a load uploads on the loader's; only the
    /// volume the window starts with is uploaded here).
    pub window_uploads: u64,
    /// Slice images drawn (a slice view redraws only when it changed).
    pub slice_renders: u64,
    /// Wall time of the last 3D rendering, GPU work included (a refined image: its bands'
    /// and preview's sum).
    pub last_ms: f64,
    pub last_size: (u32, u32),
    /// The 3D view waits for a pipeline made beside the window (its last image shown
    /// meanwhile): the first rendering of a new variant of the method's shader.
    pub compiling: bool,
    /// The bricked view's streaming, when the 3D view ray casts a store by bricks.
    pub bricks: Option<BrickProgress>,
    /// Per slice view: the level of the detail it wants around the crosshair, and whether it
    /// shows it (its bricks arrived), when the volume has bricks and the view is zoomed in
    /// past the overview level's voxels.
    pub slice_details: [Option<(usize, bool)>; 3],
    /// What the last refining frame's bands were allowed ([`FRAME_TARGET_MS`] less the
    /// window's painting), in ms.
    pub band_budget_ms: f64,
}

/// What a 3D rendering depends on: the volume and the renderer's request.
#[derive(Debug, Clone, PartialEq)]
pub struct Request3d {
    pub volume_id: u64,
    pub render: RenderRequest,
}

/// A full-quality image being rendered in bands.
struct Refinement {
    req: Request3d,
    /// The pool it draws ([`Scene::pool_key`]).
    pool: Option<u64>,
    texture: wgpu::Texture,
    source: BlitSource,
    rows: u32,
    rows_done: u32,
    /// Rows of the last band and its time per row less the fixed cost (ms).
    last_rows: u32,
    ms_per_row: f64,
    /// What a band costs whatever its rows (ms): the last image's ([`Profile`]), else the time
    /// of the first band, image row 0 alone; lowered by any band that costs less. Slicing draws
    /// every slice for a band, so this is most of a thin band's time there (tens of ms on
    /// lavapipe at 2000 slices); ray casting's is a dispatch's few ms.
    fixed_ms: Option<f64>,
    /// The last image's row costs (same height), and how this image's bands compare with it
    /// so far (measured / predicted).
    profile: Option<Vec<f64>>,
    drift: f64,
    /// This image's bands so far: rows and time (ms), to share each band's time less the
    /// final fixed cost among its rows once the image is done.
    bands: Vec<(std::ops::Range<u32>, f64)>,
    /// Measured and predicted time of this image's bands so far (ms).
    measured: f64,
    expected: f64,
    /// Rendering time so far (ms), and when it started.
    render_ms: f64,
    started: Instant,
    /// Slicing: the warmer drawing this view's first row on its device (src/gpu/warm.rs),
    /// waited for before the first band, which then finds the view's shader variant compiled.
    warming: Option<Receiver<()>>,
}

/// What a refined image's bands cost, to plan the next image's: its method, the fixed cost of
/// a band: the cheapest band of the image, rows and all (an upper bound that the image's many
/// bands bring close, where one row alone can cost as much as a band of background rows
/// several times over: Colin27 with the 2D TF, row 0 8–9 ms, 16 rows of background 2.7 ms),
/// and each row's cost less that ([`shares`]); in tests, its bands (rows, ms).
struct Profile {
    #[cfg(test)]
    bands: Vec<(std::ops::Range<u32>, f64)>,
    fixed_ms: f64,
    method: Method,
    rows: Vec<f64>,
}

impl Profile {
    fn of(done: &Refinement) -> Self {
        let fixed_ms = done.fixed_ms.unwrap_or(0.0);
        Self {
            rows: shares(&done.bands, fixed_ms, done.profile.as_deref(), done.rows),
            #[cfg(test)]
            bands: done.bands.clone(),
            fixed_ms,
            method: done.req.render.method,
        }
    }
}

/// The share of a band's time [`shares`] spreads evenly over its rows, the rest following the
/// row costs the band was planned from: a row an older image found cheap can be found costly
/// again.
const PROFILE_EVEN_SHARE: f64 = 0.2;

/// Each of `height` rows' cost (ms): a band's time less the fixed cost, shared among its rows
/// in proportion to `prior` (the row costs the bands were planned from, whose shape within a
/// band the band's time alone cannot tell: Shepp–Logan at 512², an image's rows 104–232 took
/// 77 ms; shared evenly, rows 104–136 were given 19 of them, and the next image's rows 0–136,
/// planned at 23.7 ms, took 6.9), [`PROFILE_EVEN_SHARE`] of it evenly; evenly where there is
/// no prior or it gives the band nothing. Rows no band covers keep the prior's cost (0
/// without one); none is below zero.
fn shares(
    bands: &[(std::ops::Range<u32>, f64)],
    fixed_ms: f64,
    prior: Option<&[f64]>,
    height: u32,
) -> Vec<f64> {
    let prior = prior.filter(|p| p.len() == height as usize);
    let mut rows = prior.map_or_else(|| vec![0.0; height as usize], <[f64]>::to_vec);
    for (band, ms) in bands {
        let (a, b) = (
            band.start.min(height) as usize,
            band.end.min(height) as usize,
        );
        if a >= b {
            continue;
        }
        let ms = (ms - fixed_ms).max(0.0);
        let n = (b - a) as f64;
        let weights = prior.map(|p| &p[a..b]);
        let sum = weights.map_or(0.0, |w| w.iter().map(|c| c.max(0.0)).sum::<f64>());
        for (i, c) in rows[a..b].iter_mut().enumerate() {
            *c = match weights {
                Some(w) if sum > 0.0 => {
                    ms * ((1.0 - PROFILE_EVEN_SHARE) * w[i].max(0.0) / sum + PROFILE_EVEN_SHARE / n)
                }
                _ => ms / n,
            };
        }
    }
    rows
}

/// A store ray cast by bricks from every level, in place of the loaded (overview) level.
struct Bricks {
    scene: BrickedScene,
    /// The slice views' bricks, and the level the open volume is (the overview).
    slice_cache: BrickCache,
    overview: usize,
    /// Counts the changes of the pool and page table: an image drawn before one is stale.
    generation: u64,
    /// The first error of a rendering, reported once.
    error: Option<String>,
}

/// The open volume on the GPU.
struct Scene {
    id: u64,
    volume: VolumeScene,
    bricks: Option<Bricks>,
    /// The last 3D image, what it shows and the pool it drew ([`Scene::pool_key`]).
    image: Option<(Request3d, Option<u64>, wgpu::Texture, BlitSource)>,
    /// Whether the last 3D image was drawn with what the scene has since replaced (gradients
    /// on the fly before the gradient volume came): shown until its redrawing is done.
    image_stale: bool,
    refining: Option<Refinement>,
    /// The row costs of the last refined image, with its method's fixed cost a band.
    profile: Option<Profile>,
    /// The full-quality request and pool the last streaming image was drawn for.
    streamed: Option<(Request3d, Option<u64>)>,
    slices: [SliceViewBinding; 3],
    /// Each slice view's last image and what it shows (with the detail drawn over it).
    slice_images: [Option<SliceShown>; 3],
    /// Each slice view's detail: wanted, and the one its binding holds with its map.
    details: [DetailSlot; 3],
}

/// A slice view's image: what it shows (the detail drawn over it too), and its texture.
type SliceShown = (SliceViewParams, Option<SliceDetail>, SliceImage, BlitSource);

/// The map from the volume's texture coordinates to a detail's, across and down.
type DetailMap = ([f64; 2], [f64; 2]);

/// A slice view's detail from the bricks.
#[derive(Default)]
struct DetailSlot {
    want: Option<SliceDetail>,
    shown: Option<(SliceDetail, VolumeTexture, DetailMap)>,
}

/// The open volume's gradient volume, built in slabs ([`gradients::BESIDE_WINDOW`]) on a
/// thread beside the window's while its 3D view shades with gradients on the fly
/// ([`VolumeScene::gradient_job`]); dropping it stops the build.
///
/// [`gradients::BESIDE_WINDOW`]: crate::gpu::gradients::BESIDE_WINDOW
struct GradientWork {
    /// Slabs built, and in all (`done << 32 | total`; 0 before the first).
    slabs: Arc<AtomicU64>,
    /// Set to stop the build (the view no longer needs it, another volume was opened).
    stop: Arc<AtomicBool>,
    /// Set by the window once the frame that asked for the build has been drawn: the build
    /// waits for it (at most [`GradientWork::WAIT`]), so that frame's GPU work does not queue
    /// behind the build's first slab, which carries wgpu's zero-fill of the whole gradient
    /// texture (0.7 s for 512³ on lavapipe).
    go: Arc<AtomicBool>,
    /// When the build expects to be done, in milliseconds from its last slab (`u64::MAX`
    /// until three slabs are: the first carries the texture's zero-fill, and one interval
    /// after it is a noisy measure).
    eta_ms: Arc<AtomicU64>,
    /// Set while the 3D view refines an image (told each frame by [`Gpu::poll_gradients`]): the
    /// build waits between slabs (at most [`GradientWork::YIELD`] a slab), so the refinement
    /// has lavapipe's one queue to itself instead of sharing each frame with slabs.
    yield_to: Arc<AtomicBool>,
    /// Whether the view waits for this build (its preview shown meanwhile) rather than refine
    /// with gradients on the fly: decided once, when the build first knows how long it takes,
    /// so the view does not go back and forth (abandoning refinements) as the estimate moves.
    wait: Option<bool>,
    rx: Receiver<BuiltGradients>,
}

impl GradientWork {
    /// The longest the build waits for the window's next frame.
    const WAIT: Duration = Duration::from_secs(2);
    /// The longest the build waits, between two slabs, for the view's refinement.
    const YIELD: Duration = Duration::from_secs(1);

    fn start(job: GradientJob) -> Self {
        let (tx, rx) = channel();
        let work = Self {
            slabs: Arc::new(AtomicU64::new(0)),
            stop: Arc::new(AtomicBool::new(false)),
            go: Arc::new(AtomicBool::new(false)),
            eta_ms: Arc::new(AtomicU64::new(u64::MAX)),
            yield_to: Arc::new(AtomicBool::new(false)),
            wait: None,
            rx,
        };
        let (slabs, stop, go) = (work.slabs.clone(), work.stop.clone(), work.go.clone());
        let (eta_ms, yield_to) = (work.eta_ms.clone(), work.yield_to.clone());
        std::thread::spawn(move || {
            let asked = Instant::now();
            while !go.load(Ordering::Relaxed)
                && !stop.load(Ordering::Relaxed)
                && asked.elapsed() < Self::WAIT
            {
                std::thread::sleep(Duration::from_millis(2));
            }
            // When the first slab was done, and the time waited for the view since.
            let mut first = None;
            let mut yielded = Duration::ZERO;
            let built = job.run(crate::gpu::gradients::BESIDE_WINDOW, &mut |done, total| {
                slabs.store(u64::from(done) << 32 | u64::from(total), Ordering::Relaxed);
                match first {
                    None => first = Some(Instant::now()),
                    // From two slabs after the first on (one alone is a noisy measure).
                    Some(t) if done >= 3 => {
                        let busy = t.elapsed().saturating_sub(yielded);
                        let per_slab = busy.as_secs_f64() * 1e3 / f64::from(done - 1);
                        let eta = per_slab * f64::from(total - done);
                        eta_ms.store(eta as u64, Ordering::Relaxed);
                    }
                    Some(_) => {}
                }
                let waited = Instant::now();
                while done < total
                    && yield_to.load(Ordering::Relaxed)
                    && !stop.load(Ordering::Relaxed)
                    && waited.elapsed() < Self::YIELD
                {
                    std::thread::sleep(Duration::from_millis(2));
                }
                if first.is_some() {
                    yielded += waited.elapsed();
                }
                !stop.load(Ordering::Relaxed)
            });
            if let Some(built) = built {
                let _ = tx.send(built);
            }
        });
        work
    }

    /// Whether the view waits for the gradient volume: while too few slabs are built to tell
    /// how long the build takes, and then for good where it expects to be done within
    /// [`GRADIENT_WAIT_MS`].
    fn waited_for(&mut self) -> bool {
        if self.wait.is_none() {
            let eta = self.eta_ms.load(Ordering::Relaxed);
            if eta != u64::MAX {
                self.wait = Some(eta as f64 <= GRADIENT_WAIT_MS);
            }
        }
        self.wait.unwrap_or(true)
    }

    /// Slabs built and in all, once the first is.
    fn slabs(&self) -> Option<(u32, u32)> {
        let n = self.slabs.load(Ordering::Relaxed);
        (n != 0).then_some(((n >> 32) as u32, n as u32))
    }
}

impl Drop for GradientWork {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// Pipelines and the open volume; shared by the app and its paint callbacks.
pub struct Gpu {
    pub ctx: GpuContext,
    blit: Blit,
    slice_view: SliceViewRenderer,
    scene: Option<Scene>,
    pub stats: RenderStats,
    /// Refine full-quality images across frames (off: one shot, the window waits).
    pub progressive: bool,
    /// Ray cast a store that has bricks from every level (off: the loaded level alone).
    pub bricked: bool,
    /// The resolution of the images drawn while bricks stream in ([`STREAM_SCALE`]).
    stream_scale: f32,
    /// Times each band on the GPU, where the device has timestamp queries.
    timer: Option<GpuTimer>,
    /// The open volume's gradient volume while it is built beside the window.
    gradients: Option<GradientWork>,
    /// Set once the pipeline being made beside the window is made, and the thread making it.
    compiling: Option<(Arc<AtomicBool>, std::thread::JoinHandle<()>)>,
    /// Warmers of volumes no longer open, ending on threads of their own (joined on drop).
    retired: Vec<std::thread::JoinHandle<()>>,
    /// Compiles the open volume's new pipeline variants on a second device first (lavapipe).
    warmer: Option<Warmer>,
    /// Asks the window for a frame when a pipeline made beside it is made.
    pub repaint: Option<egui::Context>,
    /// Frames begun ([`Gpu::poll_gradients`] counts them).
    frame: u64,
    /// The frame whose refinement step ended last with the image unfinished, and when.
    refined_at: Option<(u64, Instant)>,
    /// The window's own time in the last [`PAINT_FRAMES`] frames that refined one after
    /// another: from the end of one frame's bands to the start of the next's (its painting, its
    /// present, the other views), in ms.
    painting: std::collections::VecDeque<f64>,
}

impl Drop for Gpu {
    /// Waits for the threads that use the devices (a pipeline being made, warmers ending):
    /// none outlives the window's GPU state.
    fn drop(&mut self) {
        drop(self.warmer.take());
        if let Some((_, t)) = self.compiling.take() {
            let _ = t.join();
        }
        for t in self.retired.drain(..) {
            let _ = t.join();
        }
    }
}

/// The shared handle.
pub type SharedGpu = Arc<Mutex<Gpu>>;

/// The rendering counters of the shared state, zero without a GPU.
#[must_use]
pub fn stats(gpu: Option<&SharedGpu>) -> RenderStats {
    gpu.map(|g| lock(g).stats).unwrap_or_default()
}

/// Lock, recovering from a panic in another holder (the data stay usable).
pub fn lock(g: &SharedGpu) -> MutexGuard<'_, Gpu> {
    g.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl Gpu {
    /// Pipelines for views drawn into `target` (the window's surface format).
    #[must_use]
    pub fn new(ctx: GpuContext, target: wgpu::TextureFormat) -> Self {
        Self {
            blit: Blit::new(&ctx, target),
            slice_view: SliceViewRenderer::new(&ctx),
            scene: None,
            stats: RenderStats::default(),
            progressive: true,
            bricked: true,
            stream_scale: STREAM_SCALE[2],
            timer: GpuTimer::new(&ctx),
            gradients: None,
            compiling: None,
            retired: Vec::new(),
            warmer: None,
            repaint: None,
            frame: 0,
            refined_at: None,
            painting: std::collections::VecDeque::new(),
            ctx,
        }
    }

    /// Make `volume` the one shared texture (replacing the last one only on success): its
    /// upload where it was made beforehand (on this device, by the loader's thread), else
    /// uploaded here.
    pub fn set_volume(
        &mut self,
        id: u64,
        volume: &Arc<Volume>,
        uploaded: Option<Result<VolumeScene, String>>,
    ) -> Result<(), String> {
        let source = volume;
        let volume = match uploaded {
            Some(scene) => scene?,
            None => {
                self.stats.window_uploads += 1;
                VolumeScene::new(&self.ctx, source)?
            }
        };
        self.stats.compiling = false;
        // The last volume's warmer waits for what it renders: dropped beside the window.
        self.retired.retain(|t| !t.is_finished());
        if let Some(old) = self.warmer.take()
            && let Ok(t) = std::thread::Builder::new()
                .name("warmer drop".into())
                .spawn(move || drop(old))
        {
            self.retired.push(t);
        }
        self.warmer = Warmer::for_volume(&self.ctx, source.clone());
        let slices =
            std::array::from_fn(|_| self.slice_view.binding(&self.ctx, &volume.texture, None));
        self.stats.bricks = None;
        self.gradients = None;
        self.scene = Some(Scene {
            id,
            volume,
            bricks: None,
            streamed: None,
            image: None,
            image_stale: false,
            refining: None,
            profile: None,
            slices,
            slice_images: [None, None, None],
            details: Default::default(),
        });
        self.stats.slice_details = [None; 3];
        Ok(())
    }

    /// The open volume's scene counters (tables, occupancies, gradient volumes).
    #[must_use]
    pub fn scene_stats(&self) -> Option<crate::gpu::scene::SceneStats> {
        self.scene.as_ref().map(|s| s.volume.stats)
    }

    /// Whether the open volume's gradient volume is being built beside the window.
    #[must_use]
    pub fn gradients_coming(&self) -> bool {
        self.gradients.is_some()
    }

    /// The fraction of that gradient volume built, once its first slab is.
    #[must_use]
    pub fn gradients_progress(&self) -> Option<f32> {
        let (done, total) = self.gradients.as_ref()?.slabs()?;
        Some(done as f32 / total.max(1) as f32)
    }

    /// Once a frame, before the views are drawn: let a gradient build asked for by an earlier
    /// frame go (that frame has been drawn), and install the gradient volume it built once it
    /// has (`true`: the 3D view draws again). It also counts the frame: the bands' budget is
    /// measured from the window's time between two frames that refine one after the other.
    pub fn poll_gradients(&mut self) -> bool {
        self.frame += 1;
        let Some(work) = self.gradients.as_ref() else {
            return false;
        };
        work.go.store(true, Ordering::Relaxed);
        work.yield_to
            .store(self.stats.refining.is_some(), Ordering::Relaxed);
        match work.rx.try_recv() {
            Ok(built) => {
                self.gradients = None;
                self.install_gradients(built)
            }
            Err(std::sync::mpsc::TryRecvError::Empty) => false,
            Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                // It built none (the volume is too large for one): the view keeps shading on
                // the fly.
                self.gradients = None;
                false
            }
        }
    }

    /// Start building the gradient volume a 3D rendering of `settings` samples beside the
    /// window, unless the open volume has it or it is being built; stop a build the rendering
    /// does not need. The window never builds one on its own thread (seconds for 512³ on
    /// lavapipe): the view shades on the fly until it comes.
    fn gradients_for(&mut self, settings: &crate::render::RenderSettings) {
        let Some(scene) = self.scene.as_mut() else {
            return;
        };
        if !crate::gpu::gradients::needed(settings) {
            if self.gradients.take().is_some() {
                scene.volume.forget_gradient_job();
            }
            return;
        }
        let step = settings.shading.gradient_step;
        if scene.volume.has_gradients_for(step) {
            return;
        }
        // A build for another step stops (dropped), and its volume would be refused.
        self.gradients = Some(GradientWork::start(scene.volume.gradient_job(step)));
    }

    /// Give the open volume a gradient volume built for it beside the window (`false` where it
    /// is another's, or the scene built its own meanwhile): images drawn meanwhile, with
    /// gradients on the fly, are drawn again.
    pub fn install_gradients(&mut self, built: BuiltGradients) -> bool {
        let Some(scene) = self.scene.as_mut() else {
            return false;
        };
        if !scene.volume.install_gradients(built) {
            return false;
        }
        let needed = |r: &Request3d| crate::gpu::gradients::needed(&r.render.settings);
        if scene.image.as_ref().is_some_and(|(r, ..)| needed(r)) {
            scene.image_stale = true;
            scene.streamed = None;
        }
        if scene.refining.as_ref().is_some_and(|r| needed(&r.req)) {
            scene.refining = None;
            self.stats.refining = None;
        }
        true
    }

    /// Ray cast the open volume's store by bricks from every level (the open volume is one of
    /// its levels); a short description of what is streamed, or why it cannot be.
    pub fn set_bricks(&mut self, id: u64, store: Store) -> Result<String, String> {
        let Some(scene) = self.scene.as_mut().filter(|s| s.id == id) else {
            return Err("the volume is not open".into());
        };
        let opts = BrickedOptions {
            upload_per_frame: BRICK_UPLOAD_PER_FRAME,
            // One core decodes bricks; the other stays with the window.
            threads: 1,
            ..BrickedOptions::default()
        };
        let dims = scene.volume.texture.dims.map(|d| d as usize);
        let slice_cache =
            BrickCache::open(store.clone(), SLICE_CACHE_BYTES, 2).map_err(|e| e.to_string())?;
        let bricked = BrickedScene::open(&self.ctx, store, opts)?;
        let overview = (0..bricked.grid.levels.len())
            .find(|&l| bricked.grid.levels[l].dims == dims)
            .ok_or("the open volume is not one of the store's levels")?;
        let levels = bricked.grid.levels.len();
        let d = bricked.grid.levels[0].dims;
        let mut note = format!(
            "ray cast by bricks from {levels} levels ({}×{}×{} finest; {} slots, {:.0} MiB GPU, {:.0} MiB CPU)",
            d[0],
            d[1],
            d[2],
            bricked.capacity(),
            opts.gpu_budget as f64 / f64::from(1 << 20),
            opts.cpu_budget as f64 / f64::from(1 << 20),
        );
        for n in &bricked.notes {
            note += &format!("; {n}");
        }
        scene.bricks = Some(Bricks {
            scene: bricked,
            slice_cache,
            overview,
            generation: 0,
            error: None,
        });
        scene.image = None;
        scene.refining = None;
        Ok(note)
    }

    /// Whether the open volume has bricks to ray cast from.
    #[must_use]
    pub fn has_bricks(&self) -> bool {
        self.scene.as_ref().is_some_and(|s| s.bricks.is_some())
    }

    /// The first error of the bricked view: a brick that could not be read (its region is
    /// drawn from a coarser level, or missing), or a rendering that failed.
    #[must_use]
    pub fn bricks_error(&self) -> Option<String> {
        let b = self.scene.as_ref()?.bricks.as_ref()?;
        b.error
            .clone()
            .or_else(|| b.scene.stats.first_error.clone())
    }

    /// Render the 3D view unless its last image already shows `req`: in one shot, or the next
    /// band of its refinement.
    pub fn render_3d(&mut self, req: &Request3d) {
        self.stats.compiling = false;
        let Some(scene) = self.scene.as_mut() else {
            return;
        };
        if scene.id != req.volume_id || req.render.size.0 == 0 || req.render.size.1 == 0 {
            return;
        }
        self.gradients_for(&req.render.settings);
        let Some(scene) = self.scene.as_mut() else {
            return;
        };
        let bricked = self.bricked && req.render.method == Method::Raycast;
        self.stats.bricks = None;
        if bricked && let Some(b) = scene.bricks.as_mut() {
            // What has arrived goes to the pool, unless a refinement of this request is under
            // way: its bands draw the pool as it began, so they end as its one-shot image.
            if !scene.refining.as_ref().is_some_and(|r| r.req == *req) {
                match b.scene.prepare(&req.render) {
                    Ok(true) => b.generation += 1,
                    Ok(false) => {}
                    Err(e) => {
                        b.error.get_or_insert(e);
                    }
                }
            }
            self.stats.bricks = Some(BrickProgress::of(&b.scene.stats));
        }
        let pool = pool_key(scene.bricks.as_ref(), bricked);
        let fresh = !scene.image_stale
            && scene
                .image
                .as_ref()
                .is_some_and(|(r, p, _, _)| r == req && *p == pool);
        if fresh {
            scene.refining = None;
            self.stats.refining = None;
            return;
        }
        // A pipeline the rendering needs that the method has not made yet is made beside the
        // window, which shows its last image meanwhile (where it refines full-quality images:
        // in one shot the window waits anyway).
        if self.progressive && pool.is_none() && self.pipeline_pending(req) {
            return;
        }
        let Some(scene) = self.scene.as_mut() else {
            return;
        };
        // Bricks still streaming in: a quick image of what has arrived, redrawn as more does;
        // the full-quality image once the view has settled.
        if pool.is_some()
            && self.progressive
            && req.render.quality == Quality::Full
            && self.stats.bricks.is_some_and(|b| !b.settled)
        {
            self.stream(req, pool);
            return;
        }
        if self.progressive
            && req.render.quality == Quality::Full
            && (pool.is_some() || VolumeScene::renders_in_bands(req.render.method))
        {
            if crate::gpu::gradients::needed(&req.render.settings)
                && self
                    .gradients
                    .as_mut()
                    .is_some_and(GradientWork::waited_for)
            {
                // Its preview until the gradient volume comes.
                scene.refining = None;
                self.stats.refining = None;
                self.ctx.wait();
                self.preview(req, pool, Instant::now());
                return;
            }
            self.refine(req, pool);
            return;
        }
        scene.refining = None;
        self.stats.refining = None;
        // The time of this rendering alone: earlier frames' work (egui's painting) first.
        self.ctx.wait();
        let t0 = Instant::now();
        let Ok((texture, size)) =
            render_one(&mut scene.volume, scene.bricks.as_ref(), pool, &req.render)
        else {
            return;
        };
        self.ctx.wait();
        let source = self.blit.source(&self.ctx, &texture, size);
        self.stats.renders += 1;
        self.stats.lut_uploads = scene.volume.stats.class_uploads;
        self.stats.last_ms = t0.elapsed().as_secs_f64() * 1e3;
        self.stats.last_size = size;
        scene.image = Some((req.clone(), pool, texture, source));
        scene.image_stale = false;
    }

    /// Whether the 3D view waits for a pipeline being made beside the window: the one asked
    /// for earlier, or the one `req` needs, started here (warmed first on the [`Warmer`]'s
    /// device where there is one). `false` once the method has what `req` needs.
    fn pipeline_pending(&mut self, req: &Request3d) -> bool {
        if let Some((done, _)) = &self.compiling {
            if !done.load(Ordering::Acquire) {
                self.stats.compiling = true;
                return true;
            }
            self.compiling = None;
        }
        let Some(scene) = self.scene.as_mut() else {
            return false;
        };
        let Ok(Some(job)) = scene.volume.pipeline_job(&req.render) else {
            return false;
        };
        let warmed = self.warmer.as_ref().map(|w| w.warm(&req.render, &job));
        let done = Arc::new(AtomicBool::new(false));
        let made = done.clone();
        let repaint = self.repaint.clone();
        let spawned = std::thread::Builder::new()
            .name("pipeline".into())
            .spawn(move || {
                if let Some(warmed) = warmed {
                    let _ = warmed.recv();
                }
                job.run();
                made.store(true, Ordering::Release);
                if let Some(ctx) = repaint {
                    ctx.request_repaint();
                }
            });
        let Ok(thread) = spawned else {
            // Made as the rendering needs it.
            return false;
        };
        scene.refining = None;
        self.stats.refining = None;
        self.compiling = Some((done, thread));
        self.stats.compiling = true;
        true
    }

    /// An image of `req` at a reduced resolution while its bricks stream in, unless the last
    /// one already shows this pool; the resolution adapts so it takes about
    /// [`STREAM_BUDGET_MS`].
    fn stream(&mut self, req: &Request3d, pool: Option<u64>) {
        let Some(scene) = self.scene.as_mut() else {
            return;
        };
        scene.refining = None;
        self.stats.refining = None;
        let key = (req.clone(), pool);
        if scene.streamed.as_ref() == Some(&key) {
            return;
        }
        let preview = Request3d {
            volume_id: req.volume_id,
            render: RenderRequest {
                quality: Quality::Coarse {
                    scale: self.stream_scale,
                },
                ..req.render.clone()
            },
        };
        self.ctx.wait();
        let t0 = Instant::now();
        let Ok((texture, size)) = render_one(
            &mut scene.volume,
            scene.bricks.as_ref(),
            pool,
            &preview.render,
        ) else {
            return;
        };
        self.ctx.wait();
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let source = self.blit.source(&self.ctx, &texture, size);
        scene.image = Some((preview, pool, texture, source));
        scene.streamed = Some(key);
        self.stats.previews += 1;
        self.stats.last_ms = ms;
        self.stats.last_size = size;
        if ms > 0.0 {
            let k = (STREAM_BUDGET_MS / ms).sqrt().clamp(0.5, 1.5) as f32;
            self.stream_scale = (self.stream_scale * k).clamp(STREAM_SCALE[1], STREAM_SCALE[0]);
        }
    }

    /// A quick preview of `req` (at [`PREVIEW_SCALE`]) where the last image shows another view
    /// (not only a coarser one of this), so that bands refine the right picture: the
    /// milliseconds since `t0` once drawn, 0 where none was needed.
    fn preview(&mut self, req: &Request3d, pool: Option<u64>, t0: Instant) -> f64 {
        let Some(scene) = self.scene.as_mut() else {
            return 0.0;
        };
        let shows_view = scene.image.as_ref().is_some_and(|(r, _, _, _)| {
            r.render.method == req.render.method
                && r.render.camera == req.render.camera
                && r.render.settings == req.render.settings
                && r.render.size == req.render.size
        });
        if shows_view {
            return 0.0;
        }
        let preview = Request3d {
            volume_id: req.volume_id,
            render: RenderRequest {
                quality: Quality::Coarse {
                    scale: PREVIEW_SCALE,
                },
                ..req.render.clone()
            },
        };
        let Ok((texture, size)) = render_one(
            &mut scene.volume,
            scene.bricks.as_ref(),
            pool,
            &preview.render,
        ) else {
            return 0.0;
        };
        self.ctx.wait();
        let source = self.blit.source(&self.ctx, &texture, size);
        scene.image = Some((preview, pool, texture, source));
        self.stats.previews += 1;
        t0.elapsed().as_secs_f64() * 1e3
    }

    /// The next band of the refinement of `req` drawing `pool` (started, with a preview, when
    /// it is new).
    fn refine(&mut self, req: &Request3d, pool: Option<u64>) {
        if self.scene.is_none() {
            return;
        }
        self.ctx.wait();
        let t0 = Instant::now();
        if let Some((frame, end)) = self.refined_at.take()
            && frame + 1 == self.frame
        {
            if self.painting.len() == PAINT_FRAMES {
                self.painting.pop_front();
            }
            self.painting
                .push_back(t0.duration_since(end).as_secs_f64() * 1e3);
        }
        let budget = self.band_budget();
        self.stats.band_budget_ms = budget;
        self.refine_step(req, pool, t0, budget);
        // Measured from here where the next frame goes on with the refinement (it is asked
        // for at once; a frame after a finished image may come much later).
        if self.scene.as_ref().is_some_and(|s| s.refining.is_some()) {
            self.refined_at = Some((self.frame, Instant::now()));
        }
    }

    /// What this frame's bands may take: what [`FRAME_TARGET_MS`] leaves after the window's
    /// own painting (the longest of the last frames'), within [`BAND_BUDGET_LIMITS_MS`];
    /// [`BAND_BUDGET_MS`] before it has been measured.
    fn band_budget(&self) -> f64 {
        let painting = self.painting.iter().copied().fold(f64::NAN, f64::max);
        if painting.is_nan() {
            BAND_BUDGET_MS
        } else {
            (FRAME_TARGET_MS - painting).clamp(BAND_BUDGET_LIMITS_MS.0, BAND_BUDGET_LIMITS_MS.1)
        }
    }

    /// [`Gpu::refine`]'s work in a frame begun at `t0` whose bands may take `budget` ms.
    fn refine_step(&mut self, req: &Request3d, pool: Option<u64>, t0: Instant, budget: f64) {
        if self
            .scene
            .as_ref()
            .and_then(|s| s.refining.as_ref())
            .is_none_or(|r| r.req != *req || r.pool != pool)
        {
            // Asked for first: the warmer compiles while the window draws the preview.
            let warming = self
                .warmer
                .as_ref()
                .zip(self.scene.as_ref())
                .filter(|_| pool.is_none() && VolumeScene::banding(&req.render).whole_frame)
                .map(|(w, scene)| {
                    let repaint = self.repaint.clone();
                    // The code the window's bands run (on the fly while the gradient volume
                    // comes), not the request's.
                    w.warm_rows(
                        &scene.volume.as_rendered(&req.render),
                        Box::new(move || {
                            if let Some(ctx) = repaint {
                                ctx.request_repaint();
                            }
                        }),
                    )
                });
            let spent = self.preview(req, pool, t0);
            let Some(scene) = self.scene.as_mut() else {
                return;
            };
            let (size, _) = req.render.resolved();
            // The row costs of the last image of this height and method, if any, size the
            // bands: a view turned a little costs about the same row by row. Its fixed cost
            // too (or that of the refinement this one replaces, measured on more bands), so
            // that no band of row 0 alone is needed to measure it.
            let (profile, fixed_ms) = scene
                .refining
                .as_ref()
                .map(|r| {
                    // Its prior, with what its bands so far measured.
                    let rows = r
                        .profile
                        .as_deref()
                        .map(|p| shares(&r.bands, r.fixed_ms.unwrap_or(0.0), Some(p), r.rows));
                    (rows, r.fixed_ms, r.req.render.method)
                })
                .or_else(|| {
                    let p = scene.profile.as_ref()?;
                    Some((Some(p.rows.clone()), Some(p.fixed_ms), p.method))
                })
                .filter(|(p, _, method)| {
                    *method == req.render.method
                        && p.as_ref().is_some_and(|p| p.len() == size.1 as usize)
                })
                .map_or((None, None), |(p, fixed, _)| (p, fixed));
            let texture = if pool.is_some() {
                crate::gpu::renderer::band_target(&self.ctx, size)
            } else {
                scene.volume.band_target(&req.render)
            };
            let source = self.blit.source(&self.ctx, &texture, size);
            scene.refining = Some(Refinement {
                req: req.clone(),
                pool,
                texture,
                source,
                rows: size.1,
                rows_done: 0,
                last_rows: 0,
                ms_per_row: 0.0,
                fixed_ms,
                profile,
                drift: 1.0,
                bands: Vec::new(),
                measured: 0.0,
                expected: 0.0,
                render_ms: spent,
                started: t0,
                warming,
            });
        }
        let Some(scene) = self.scene.as_mut() else {
            return;
        };
        if let Some(r) = scene.refining.as_mut()
            && let Some(w) = &r.warming
        {
            if matches!(w.try_recv(), Err(std::sync::mpsc::TryRecvError::Empty)) {
                // The preview stays until the warmer has drawn the view's first row.
                self.stats.compiling = true;
                return;
            }
            r.warming = None;
        }
        // Bands until the frame's budget is spent. The first, where no last image says what a
        // band costs, is row 0 alone, to measure the fixed cost of a band; then each a few
        // rows in whole granules (ray casting: its workgroups' 8 rows; slicing: 1), or fewer
        // rows where one granule would be over it, predicted (the fixed cost plus the rows')
        // to take at most a third of the budget, or all of what is left where the fixed cost
        // is over a third of that or the method's bands cost much whatever their rows
        // (slicing, `Banding::whole_frame`): from the last image's row costs where there is
        // one (scaled by how this image's bands compare with it so far), else from this
        // image's last band, growing at most twofold and to at most [`UNPLANNED_ROWS`] (rows
        // of background say nothing of the rows below). A band after the frame's first goes
        // to the next frame where what is left would not hold one row, or would spend more on
        // the fixed cost than on rows (slicing's ~13 ms fixed cost would buy one row of 5 ms),
        // unless it finishes the image within [`FINISH_OVER_MS`] over the budget. A band
        // measured before the next is planned keeps a misprediction to one short band.
        let banding = VolumeScene::banding(&req.render);
        let granule = banding.granule;
        let mut bands_now = 0;
        loop {
            let Some(r) = scene.refining.as_mut() else {
                return;
            };
            let spent = t0.elapsed().as_secs_f64() * 1e3;
            let left = budget - spent;
            let fixed = r.fixed_ms.unwrap_or(0.0);
            let mut target = left.clamp(budget / 6.0, budget / 3.0);
            if banding.whole_frame || fixed > target / 3.0 {
                target = left.max(budget / 6.0);
            }
            let raw = |r: &Refinement, rows: u32| -> Option<f64> {
                let p = r.profile.as_ref()?;
                let (a, b) = (
                    r.rows_done as usize,
                    ((r.rows_done + rows).min(r.rows)) as usize,
                );
                Some(p[a..b].iter().sum::<f64>())
            };
            let predict = |r: &Refinement, rows: u32| -> f64 {
                fixed + raw(r, rows).map_or(r.ms_per_row * f64::from(rows), |ms| ms * r.drift)
            };
            // The image's last rows now where they are predicted to take at most
            // [`FINISH_OVER_MS`] more than what is left and than a band's target.
            let rest = r.rows - r.rows_done;
            let finish = r.profile.is_some()
                && r.fixed_ms.is_some()
                && predict(r, rest) <= target.min(left) + FINISH_OVER_MS;
            if !finish
                && ((r.last_rows > 0 && left < budget / 6.0)
                    || (bands_now > 0
                        && r.fixed_ms.is_some()
                        && (left < 2.0 * fixed || predict(r, 1) > left)))
            {
                return;
            }
            let rows = if r.fixed_ms.is_none() {
                1
            } else if finish {
                rest
            } else if r.profile.is_some() {
                let mut rows = granule;
                while r.rows_done + rows < r.rows
                    && raw(r, rows + granule).is_some_and(|ms| fixed + ms * r.drift <= target)
                {
                    rows += granule;
                }
                // Rows so costly that one granule's are over the target: fewer (the
                // rows past a band's end cost nothing).
                while rows > 1 && raw(r, rows).is_some_and(|ms| fixed + ms * r.drift > target) {
                    rows -= 1;
                }
                rows
            } else if r.ms_per_row > 0.0 {
                match ((target - fixed).max(0.0) / r.ms_per_row) as u32 {
                    k if k >= granule => {
                        let most = (2 * r.last_rows.max(4)).min(UNPLANNED_ROWS).max(granule);
                        (k / granule * granule).clamp(granule, most)
                    }
                    k => k.max(1),
                }
            } else {
                8
            };
            let band = r.rows_done..(r.rows_done + rows).min(r.rows);
            let expected = raw(r, rows);
            let t1 = Instant::now();
            if let Some(t) = &self.timer {
                t.start(&self.ctx);
            }
            if !matches!(
                render_rows(
                    &mut scene.volume,
                    scene.bricks.as_ref(),
                    pool,
                    &req.render,
                    &r.texture,
                    band.clone()
                ),
                Ok(true)
            ) {
                scene.refining = None;
                self.stats.refining = None;
                return;
            }
            // The band's cost for planning: its GPU time where timestamps exist (no submission
            // or wake-up latency in it), else the wall clock around a wait.
            let gpu_ms = self.timer.as_ref().and_then(|t| t.stop_ms(&self.ctx));
            self.ctx.wait();
            let wall_ms = t1.elapsed().as_secs_f64() * 1e3;
            if gpu_ms.is_some() {
                self.stats.gpu_timed_bands += 1;
            }
            let ms = gpu_ms.unwrap_or(wall_ms);
            let n = band.end - band.start;
            let fixed = r.fixed_ms.map_or(ms, |f| f.min(ms));
            r.fixed_ms = Some(fixed);
            r.ms_per_row = (ms - fixed) / f64::from(n);
            r.bands.push((band.clone(), ms));
            if let Some(e) = expected {
                r.measured += ms - fixed;
                r.expected += e;
                // Bands long enough to measure (not a few rows of background, where a band's
                // fixed cost dominates) set the scale, within a factor of two.
                if r.expected >= budget / 6.0 {
                    r.drift = (r.measured / r.expected).clamp(0.5, 2.0);
                }
            }
            r.last_rows = n;
            r.rows_done = band.end;
            bands_now += 1;
            r.render_ms += wall_ms;
            self.stats.bands += 1;
            self.stats.refining = Some((r.rows_done, r.rows));
            if r.rows_done >= r.rows {
                let done = scene.refining.take().expect("refinement");
                scene.profile = Some(Profile::of(&done));
                self.stats.renders += 1;
                self.stats.lut_uploads = scene.volume.stats.class_uploads;
                self.stats.last_ms = done.render_ms;
                self.stats.last_refine_ms = done.started.elapsed().as_secs_f64() * 1e3;
                self.stats.last_size = (done.texture.width(), done.texture.height());
                self.stats.refining = None;
                scene.image = Some((done.req, done.pool, done.texture, done.source));
                scene.image_stale = false;
                return;
            }
        }
    }

    /// Render `req` on the window's device and read it back as 8-bit RGBA (opaque), with the
    /// wall time in milliseconds (checks of the compare tab's background renders against the
    /// window's). `None` without a volume.
    pub fn render_rgba8(&mut self, req: &RenderRequest) -> Option<(Vec<u8>, f64)> {
        let scene = self.scene.as_mut()?;
        let t0 = Instant::now();
        let (texture, size) = scene.volume.render(req).ok()?;
        let image = GpuImage::read(&self.ctx, &texture, size);
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let mut rgba = image.to_rgba8();
        rgba.iter_mut().skip(3).step_by(4).for_each(|a| *a = 255);
        Some((rgba, ms))
    }

    /// Draw slice view `slot` unless its last image already shows `params` at `size`.
    pub fn render_slice(
        &mut self,
        volume_id: u64,
        slot: usize,
        params: &SliceViewParams,
        size: (u32, u32),
    ) {
        let Some(scene) = self.scene.as_mut() else {
            return;
        };
        if scene.id != volume_id || size.0 == 0 || size.1 == 0 || slot >= 3 {
            return;
        }
        self.update_detail(slot, params);
        let Some(scene) = self.scene.as_mut() else {
            return;
        };
        let ds = &scene.details[slot];
        let detail = ds
            .shown
            .as_ref()
            .filter(|(d, _, _)| ds.want.as_ref() == Some(d));
        let key = detail.map(|(d, _, _)| d.clone());
        let fresh = scene.slice_images[slot]
            .as_ref()
            .is_some_and(|(p, k, img, _)| p == params && *k == key && img.size == size);
        if fresh {
            return;
        }
        let image = self.slice_view.render(
            &self.ctx,
            &scene.slices[slot],
            &scene.volume.texture,
            params,
            size,
            detail.map(|(_, _, m)| *m),
        );
        let source = self.blit.source(&self.ctx, &image.texture, size);
        scene.slice_images[slot] = Some((*params, key, image, source));
        self.stats.slice_renders += 1;
    }

    /// The detail slice view `slot` wants (the finest level a pixel resolves, around the
    /// crosshair): its bricks requested, and once they are all in, assembled into the view's
    /// detail texture.
    fn update_detail(&mut self, slot: usize, p: &SliceViewParams) {
        let Some(scene) = self.scene.as_mut() else {
            return;
        };
        let Some(b) = scene.bricks.as_mut() else {
            self.stats.slice_details[slot] = None;
            return;
        };
        let grid = &b.scene.grid;
        let (a, bx, _) = p.axis.plane_axes();
        let n = p.axis.normal();
        let dims = scene.volume.texture.dims.map(f64::from);
        let visible = [0, 1].map(|k| {
            let lo = p.map.offset[k];
            [lo, lo + p.view_px[k] * p.map.scale[k]]
        });
        let want = grid.slice_detail(
            b.overview,
            [a, bx, n],
            &SliceViewport {
                t_slice: (p.index as f64 + 0.5) / dims[n],
                visible,
                view_px: p.view_px,
                focus: [a, bx].map(|k| (p.crosshair[k] as f64 + 0.5) / dims[k]),
            },
            SLICE_DETAIL_SIDE,
        );
        let ds = &mut scene.details[slot];
        ds.want.clone_from(&want);
        let Some(want) = want else {
            self.stats.slice_details[slot] = None;
            return;
        };
        if ds.shown.as_ref().is_some_and(|(d, _, _)| *d == want) {
            self.stats.slice_details[slot] = Some((want.level, true));
            return;
        }
        self.stats.slice_details[slot] = Some((want.level, false));
        let keys: Vec<BrickKey> = grid
            .slice_detail_bricks(&want)
            .into_iter()
            .map(|[x, y, z]| BrickKey {
                level: want.level,
                chunk: [z as u64, y as u64, x as u64],
            })
            .collect();
        let mut bricks = Vec::with_capacity(keys.len());
        for k in &keys {
            match b.slice_cache.get(*k) {
                Some(Ok(brick)) => bricks.push(brick),
                Some(Err(e)) => {
                    b.error.get_or_insert(e);
                    return;
                }
                None => b.slice_cache.request(*k),
            }
        }
        if bricks.len() < keys.len() {
            return;
        }
        let store = b.slice_cache.store();
        let (Some(ty), map) = (store.levels[want.level].voxel, store.value_map()) else {
            return;
        };
        match crate::gpu::slice_view::detail_texture(
            &self.ctx,
            &want,
            grid.levels[want.level].brick,
            &bricks,
            ty,
            &scene.volume.texture,
            map,
        ) {
            Ok(texture) => {
                let m = grid.slice_detail_map(b.overview, &want);
                scene.slices[slot] =
                    self.slice_view
                        .binding(&self.ctx, &scene.volume.texture, Some(&texture));
                ds.shown = Some((want.clone(), texture, m));
                self.stats.slice_details[slot] = Some((want.level, true));
            }
            Err(e) => {
                b.error.get_or_insert(e);
            }
        }
    }

    /// The classification of the table in use, if any.
    #[must_use]
    pub fn classification(&self) -> Option<&crate::transfer::Classification> {
        let scene = self.scene.as_ref()?;
        Some(&scene.volume.class_table()?.key.classification)
    }
}

/// The pool an image draws: the bricks' generation when `bricked` and the volume has them,
/// `None` for the loaded volume.
fn pool_key(bricks: Option<&Bricks>, bricked: bool) -> Option<u64> {
    bricks.filter(|_| bricked).map(|b| b.generation)
}

/// One image of `req` from `pool` (the bricks, prepared for `req`, or the loaded volume).
fn render_one(
    volume: &mut VolumeScene,
    bricks: Option<&Bricks>,
    pool: Option<u64>,
    req: &RenderRequest,
) -> Result<(wgpu::Texture, (u32, u32)), String> {
    match (pool, bricks) {
        (Some(_), Some(b)) => b.scene.draw(req),
        _ => volume.render(req),
    }
}

/// Rows of `req`'s image from `pool` into `target`, as [`render_one`] makes them.
fn render_rows(
    volume: &mut VolumeScene,
    bricks: Option<&Bricks>,
    pool: Option<u64>,
    req: &RenderRequest,
    target: &wgpu::Texture,
    rows: std::ops::Range<u32>,
) -> Result<bool, String> {
    match (pool, bricks) {
        (Some(_), Some(b)) => b.scene.draw_rows(req, target, rows),
        _ => volume.render_rows(req, target, rows),
    }
}

/// What a view's paint callback draws.
pub enum ViewKind {
    /// The 3D view's rendering.
    View3d(Box<Request3d>),
    /// Slice view `slot` (0, 1, 2) showing `params` at `size` pixels.
    Slice {
        volume_id: u64,
        slot: usize,
        params: SliceViewParams,
        size: (u32, u32),
    },
}

/// A view's paint callback: renders offscreen in `prepare` when what it shows changed, and
/// composites the image in `paint`.
pub struct ViewCallback {
    pub gpu: SharedGpu,
    pub kind: ViewKind,
}

impl egui_wgpu::CallbackTrait for ViewCallback {
    fn prepare(
        &self,
        _device: &wgpu::Device,
        _queue: &wgpu::Queue,
        _screen: &egui_wgpu::ScreenDescriptor,
        _encoder: &mut wgpu::CommandEncoder,
        _resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let mut g = lock(&self.gpu);
        match &self.kind {
            ViewKind::View3d(request) => g.render_3d(request),
            ViewKind::Slice {
                volume_id,
                slot,
                params,
                size,
            } => g.render_slice(*volume_id, *slot, params, *size),
        }
        Vec::new()
    }

    fn paint(
        &self,
        info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        _resources: &egui_wgpu::CallbackResources,
    ) {
        let g = lock(&self.gpu);
        let Some(scene) = g.scene.as_ref() else {
            return;
        };
        let v = info.viewport_in_pixels();
        let size = (v.width_px.max(0) as u32, v.height_px.max(0) as u32);
        let source = match &self.kind {
            ViewKind::View3d(r) if scene.id == r.volume_id => {
                let last = scene.image.as_ref().map(|(_, _, _, s)| s);
                if let Some(refining) = scene.refining.as_ref().filter(|f| f.req == **r) {
                    // The preview (or last image), then the finished rows over it.
                    if let Some(s) = last {
                        g.blit.draw(pass, s, size);
                    }
                    let clip = info.clip_rect_in_pixels();
                    let bottom = v.top_px as i64
                        + i64::from(refining.rows_done) * v.height_px.max(0) as i64
                            / i64::from(refining.rows.max(1));
                    let (x0, x1) = (
                        clip.left_px.max(0) as i64,
                        (clip.left_px + clip.width_px) as i64,
                    );
                    let (y0, y1) = (
                        clip.top_px.max(v.top_px).max(0) as i64,
                        bottom.min((clip.top_px + clip.height_px) as i64),
                    );
                    if x1 > x0 && y1 > y0 {
                        pass.set_scissor_rect(
                            x0 as u32,
                            y0 as u32,
                            (x1 - x0) as u32,
                            (y1 - y0) as u32,
                        );
                        g.blit.draw(pass, &refining.source, size);
                    }
                    return;
                }
                last
            }
            ViewKind::Slice {
                volume_id, slot, ..
            } if scene.id == *volume_id => scene
                .slice_images
                .get(*slot)
                .and_then(|i| i.as_ref().map(|(_, _, _, s)| s)),
            _ => None,
        };
        if let Some(source) = source {
            g.blit.draw(pass, source, size);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{
        Arc, BAND_BUDGET_LIMITS_MS, BAND_BUDGET_MS, FRAME_TARGET_MS, Gpu, GpuImage, PAINT_FRAMES,
        PROFILE_EVEN_SHARE, Request3d, UNPLANNED_ROWS, shares,
    };
    use crate::camera::OrbitCamera;
    use crate::gpu::scene::{RenderRequest, VolumeScene};
    use crate::gpu::{GpuContext, Pacing};
    use crate::method::{Method, Quality};
    use crate::render::{Gradients, RenderSettings};
    use crate::transfer::{Classification, TransferFunction};
    use crate::volume::phantom;

    /// A 32² ray-cast request of volume 1 with `settings`.
    fn req(settings: &RenderSettings) -> Request3d {
        Request3d {
            volume_id: 1,
            render: RenderRequest::new(
                Method::Raycast,
                settings.clone(),
                OrbitCamera::default(),
                (32, 32),
            ),
        }
    }

    /// The request the 3D view's last 32×32 image shows, and its pixels.
    fn last_image(gpu: &Gpu) -> (Request3d, Vec<[f32; 4]>) {
        let (r, _, tex, _) = gpu
            .scene
            .as_ref()
            .expect("scene")
            .image
            .as_ref()
            .expect("image");
        (r.clone(), GpuImage::read(&gpu.ctx, tex, (32, 32)).pixels)
    }

    /// A ray-cast request of volume 1 with `settings` from the default camera turned by
    /// `azimuth` degrees, of `size`.
    fn turned(settings: &RenderSettings, azimuth: f64, size: (u32, u32)) -> Request3d {
        let mut camera = OrbitCamera::default();
        camera.azimuth_deg += azimuth;
        Request3d {
            volume_id: 1,
            render: RenderRequest::new(Method::Raycast, settings.clone(), camera, size),
        }
    }

    /// Two window states with volume 1 `v`: one refining its images, one drawing them in one
    /// shot.
    fn refining_and_one_shot(ctx: &GpuContext, v: &Arc<crate::volume::Volume>) -> (Gpu, Gpu) {
        let mut gpu = Gpu::new(ctx.clone(), wgpu::TextureFormat::Rgba8Unorm);
        gpu.set_volume(1, v, None).expect("set");
        let mut once = Gpu::new(ctx.clone(), wgpu::TextureFormat::Rgba8Unorm);
        once.progressive = false;
        once.set_volume(1, v, None).expect("set");
        (gpu, once)
    }

    /// The pixels of the 3D view's last image, of `size`.
    fn shown(g: &Gpu, size: (u32, u32)) -> Vec<[f32; 4]> {
        let (_, _, tex, _) = g
            .scene
            .as_ref()
            .and_then(|s| s.image.as_ref())
            .expect("image");
        GpuImage::read(&g.ctx, tex, size).pixels
    }

    /// Render `req` until its refinement, if any, is done: the images finished so far.
    fn finish(gpu: &mut Gpu, req: &Request3d) -> u64 {
        let start = std::time::Instant::now();
        for _ in 0..100_000 {
            gpu.render_3d(req);
            if gpu.stats.compiling && start.elapsed() < std::time::Duration::from_secs(120) {
                std::thread::sleep(std::time::Duration::from_millis(2));
                continue;
            }
            if gpu.stats.refining.is_none() {
                break;
            }
        }
        gpu.stats.renders
    }

    /// A rendering that needs a pipeline variant the method has not made waits for it beside
    /// the window, the last image shown meanwhile (no frame compiles it), then draws with it:
    /// the image is the one a window that makes it in the frame draws (one shot: the window
    /// waits, and compiles in the frame).
    #[test]
    fn a_new_variant_is_made_beside_the_window_while_the_last_image_stays() {
        let ctx = GpuContext::headless().expect("a GPU adapter");
        let v = Arc::new(phantom::from_spec("sphere:24").expect("phantom"));
        let settings =
            RenderSettings::new(Classification::Lut(TransferFunction::ramp(0.2, 1.0, 0.5)));
        let mut shaded = settings.clone();
        shaded.shading.enabled = true;
        shaded.shading.gradients = Gradients::OnTheFly;
        let mut gpu = Gpu::new(ctx.clone(), wgpu::TextureFormat::Rgba8Unorm);
        gpu.set_volume(1, &v, None).expect("set");
        let first = finish(&mut gpu, &req(&settings));
        assert_eq!(first, 1);
        let before = last_image(&gpu);
        gpu.render_3d(&req(&shaded));
        assert!(gpu.stats.compiling, "the shaded variant is being made");
        assert_eq!(gpu.stats.renders, first, "nothing drawn meanwhile");
        assert_eq!(last_image(&gpu), before, "the last image stays");
        assert_eq!(finish(&mut gpu, &req(&shaded)), first + 1, "then drawn");
        assert!(!gpu.stats.compiling);
        let (shown, pixels) = last_image(&gpu);
        assert_eq!(shown, req(&shaded));

        // One shot: made in the frame.
        let mut once = Gpu::new(ctx.clone(), wgpu::TextureFormat::Rgba8Unorm);
        once.progressive = false;
        once.set_volume(1, &v, None).expect("set");
        once.render_3d(&req(&shaded));
        assert!(!once.stats.compiling);
        assert_eq!(once.stats.renders, 1, "drawn in the frame");
        assert_eq!(last_image(&once).1, pixels, "the same image, bit for bit");
    }

    /// A profile's row costs: each band's time less the fixed cost, shared evenly among its
    /// rows with no prior (none below zero, none past the image); with one, in proportion to it
    /// but for [`PROFILE_EVEN_SHARE`] shared evenly, each band's total kept, evenly where the
    /// prior gives the band nothing, and rows no band covers keeping the prior's cost.
    #[test]
    fn a_profile_shares_each_band_less_the_fixed_cost_among_its_rows() {
        let bands = vec![(0..1, 8.0), (1..17, 10.0), (17..33, 2.5), (33..40, 1.0)];
        let rows = shares(&bands, 2.5, None, 36);
        assert_eq!(rows.len(), 36);
        assert_eq!(rows[0], 5.5);
        assert!(rows[1..17].iter().all(|&r| r == 7.5 / 16.0));
        assert!(rows[17..].iter().all(|&r| r == 0.0), "{rows:?}");

        // The prior: rows 1–8 three times rows 9–16, rows 17–32 nothing.
        let mut prior = vec![1.0; 36];
        prior[1..9].fill(3.0);
        prior[17..33].fill(0.0);
        let rows = shares(&bands[1..3], 2.5, Some(&prior), 36);
        let e = PROFILE_EVEN_SHARE;
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12;
        assert!(
            rows[1..9]
                .iter()
                .all(|&r| close(r, 7.5 * ((1.0 - e) * 3.0 / 32.0 + e / 16.0)))
        );
        assert!(
            rows[9..17]
                .iter()
                .all(|&r| close(r, 7.5 * ((1.0 - e) / 32.0 + e / 16.0)))
        );
        assert!(
            close(rows[1..17].iter().sum::<f64>(), 7.5),
            "the band's total kept"
        );
        assert!(rows[1] > 2.0 * rows[9], "the prior's shape: {rows:?}");
        assert!(
            rows[17..33].iter().all(|&r| r == 0.0),
            "a band of 2.5 ms less 2.5"
        );
        assert_eq!(rows[0], 1.0, "uncovered rows keep the prior's");
        assert_eq!(rows[33..], [1.0, 1.0, 1.0]);
        let rows = shares(&[(17..33, 4.5)], 2.5, Some(&prior), 36);
        assert!(
            rows[17..33].iter().all(|&r| r == 2.0 / 16.0),
            "evenly where the prior gives the band nothing: {rows:?}"
        );
        assert_eq!(
            shares(&bands, 2.5, Some(&prior[..20]), 36),
            shares(&bands, 2.5, None, 36),
            "a prior of another height is none"
        );
    }

    /// With no last image to plan from, a refinement measures a band's fixed cost with row 0
    /// alone, then grows its bands at most twofold and to at most [`UNPLANNED_ROWS`]; the next
    /// image of the same height and method is planned from this one's bands and fixed cost
    /// (its cheapest band), so draws no band to measure it; both are the one-shot image, bit
    /// for bit.
    #[test]
    fn bands_are_planned_from_the_last_image_and_its_fixed_cost() {
        let ctx = GpuContext::headless().expect("a GPU adapter");
        let v = Arc::new(phantom::from_spec("sphere:24").expect("phantom"));
        let settings =
            RenderSettings::new(Classification::Lut(TransferFunction::ramp(0.2, 1.0, 0.5)));
        let tall = |azimuth: f64| turned(&settings, azimuth, (16, 200));
        let bands = |gpu: &Gpu| {
            let p = gpu.scene.as_ref().and_then(|s| s.profile.as_ref());
            let p = p.expect("a finished refinement's profile");
            (p.bands.clone(), p.fixed_ms)
        };
        let (mut gpu, mut once) = refining_and_one_shot(&ctx, &v);
        let read = |g: &Gpu| shown(g, (16, 200));
        for (i, azimuth) in [0.0, 1.5].into_iter().enumerate() {
            finish(&mut gpu, &tall(azimuth));
            let (b, fixed) = bands(&gpu);
            assert!(
                b.windows(2).all(|w| w[0].0.end == w[1].0.start)
                    && b[0].0.start == 0
                    && b.last().is_some_and(|l| l.0.end == 200),
                "the bands cover the rows once, in order: {b:?}"
            );
            let cheapest = b.iter().map(|(_, ms)| *ms).fold(f64::INFINITY, f64::min);
            assert!(
                fixed <= cheapest,
                "fixed {fixed} ms, cheapest band {cheapest}"
            );
            if i == 0 {
                assert_eq!(b[0].0, 0..1, "row 0 alone measures the fixed cost");
                assert!(
                    b.windows(2).all(|w| {
                        let (a, n) = (w[0].0.len() as u32, w[1].0.len() as u32);
                        n <= UNPLANNED_ROWS && n <= 2 * a.max(4)
                    }),
                    "unplanned bands grow at most twofold, to at most {UNPLANNED_ROWS} rows: {b:?}"
                );
            } else {
                assert!(b[0].0.len() > 1, "no band to measure the fixed cost: {b:?}");
            }
            once.render_3d(&tall(azimuth));
            assert_eq!(
                read(&gpu),
                read(&once),
                "image {i}: the one-shot image, bit for bit"
            );
        }
    }

    /// The bands' budget follows the window's own time between one frame's bands and the next
    /// (its painting): [`BAND_BUDGET_MS`] before any is measured, its least where the window
    /// takes most of [`FRAME_TARGET_MS`], more once [`PAINT_FRAMES`] frames took next to none;
    /// a frame that began without refining, or the pause after a finished image, is not taken
    /// for painting. The images are the one-shot image, bit for bit.
    #[test]
    fn the_bands_budget_is_what_the_windows_painting_leaves_of_a_frame() {
        let ctx = GpuContext::headless().expect("a GPU adapter");
        let v = Arc::new(phantom::from_spec("sphere:64").expect("phantom"));
        let mut settings =
            RenderSettings::new(Classification::Lut(TransferFunction::ramp(0.1, 1.0, 0.05)));
        // Dense enough that an image takes a few frames of the least budget.
        settings.step = 0.02;
        let view = |azimuth: f64| turned(&settings, azimuth, (256, 256));
        let (mut gpu, mut once) = refining_and_one_shot(&ctx, &v);
        let read = |g: &Gpu| shown(g, (256, 256));
        // A frame: begun, the view drawn, then the window's `painting` (slept).
        let frame = |gpu: &mut Gpu, req: &Request3d, painting: u64| {
            gpu.poll_gradients();
            gpu.render_3d(req);
            std::thread::sleep(std::time::Duration::from_millis(painting));
            gpu.stats.band_budget_ms
        };

        // The pipeline made first (its frames begin none).
        finish(&mut gpu, &view(80.0));
        // Painting of 130 ms: over the frame's target, so the least budget from the second
        // frame on.
        let slow = view(0.0);
        let mut budgets = vec![frame(&mut gpu, &slow, 130)];
        while gpu.stats.refining.is_some() {
            budgets.push(frame(&mut gpu, &slow, 130));
        }
        assert_eq!(budgets[0], BAND_BUDGET_MS, "{budgets:?}");
        assert!(
            budgets.len() >= 3 && budgets[1..].iter().all(|&b| b == BAND_BUDGET_LIMITS_MS.0),
            "{budgets:?}"
        );
        once.render_3d(&slow);
        assert_eq!(read(&gpu), read(&once), "bit for bit");

        // A pause after the finished image, then a frame that begins without drawing the
        // view: neither is painting, so the budget stays the least.
        std::thread::sleep(std::time::Duration::from_millis(200));
        let fast = view(40.0);
        let mut budgets = vec![frame(&mut gpu, &fast, 0)];
        gpu.poll_gradients();
        std::thread::sleep(std::time::Duration::from_millis(200));
        while gpu.stats.refining.is_some() {
            budgets.push(frame(&mut gpu, &fast, 0));
        }
        assert!(budgets.len() > PAINT_FRAMES + 1, "{budgets:?}");
        assert!(
            budgets[..=PAINT_FRAMES]
                .iter()
                .all(|&b| b == BAND_BUDGET_LIMITS_MS.0),
            "the slow frames' painting is kept for {PAINT_FRAMES} measured frames: {budgets:?}"
        );
        // The window's time between frames here is a GPU wait and a few calls, far less than
        // 60 ms (a pause or the frame without the view taken for painting: 200 ms).
        assert!(
            budgets[PAINT_FRAMES + 1..]
                .iter()
                .all(|&b| b > FRAME_TARGET_MS - 60.0),
            "then more: {budgets:?}"
        );
        once.render_3d(&fast);
        assert_eq!(read(&gpu), read(&once), "bit for bit");
    }

    /// A slicing refinement of a new view waits, its preview shown, for the warmer to draw the
    /// view's first row (lavapipe compiles a variant per view there), then draws its bands to
    /// the one-shot image, bit for bit; a view asked for while one is warmed replaces it.
    #[test]
    fn a_slicing_view_is_warmed_beside_the_window_before_its_bands() {
        let ctx = GpuContext::headless().expect("a GPU adapter");
        let v = Arc::new(phantom::from_spec("sphere:24").expect("phantom"));
        let settings =
            RenderSettings::new(Classification::Lut(TransferFunction::ramp(0.2, 1.0, 0.5)));
        let view = |azimuth_deg: f64| Request3d {
            volume_id: 1,
            render: RenderRequest::new(
                Method::SliceView,
                settings.clone(),
                OrbitCamera {
                    azimuth_deg,
                    ..OrbitCamera::default()
                },
                (32, 32),
            ),
        };
        let mut gpu = Gpu::new(ctx.clone(), wgpu::TextureFormat::Rgba8Unorm);
        gpu.set_volume(1, &v, None).expect("set");
        let warms = gpu.warmer.is_some();
        let first = finish(&mut gpu, &view(10.0));
        assert_eq!(first, 1);
        for (k, azimuths) in [vec![20.0], vec![30.0, 40.0]].into_iter().enumerate() {
            // Held, so that nothing it draws (or finds in Mesa's cache) races the checks.
            let hold = gpu.warmer.as_ref().map(crate::gpu::warm::Warmer::hold);
            for &a in &azimuths {
                gpu.render_3d(&view(a));
                let r = gpu
                    .scene
                    .as_ref()
                    .and_then(|s| s.refining.as_ref())
                    .expect("a refinement");
                assert_eq!(r.req, view(a));
                assert_eq!(r.warming.is_some(), warms, "warmed where a warmer is");
                if warms {
                    assert_eq!(r.rows_done, 0, "no band before the warmer has drawn");
                    assert!(gpu.stats.compiling);
                    let shown = gpu.scene.as_ref().and_then(|s| s.image.as_ref());
                    assert!(
                        shown.is_some_and(|(r, ..)| r.render.quality != Quality::Full),
                        "its preview shown"
                    );
                }
            }
            drop(hold);
            let last = view(*azimuths.last().expect("a view"));
            assert_eq!(finish(&mut gpu, &last), first + 1 + k as u64);
            let (shown, banded) = last_image(&gpu);
            assert_eq!(shown, last);
            let mut once = Gpu::new(ctx.clone(), wgpu::TextureFormat::Rgba8Unorm);
            once.progressive = false;
            once.set_volume(1, &v, None).expect("set");
            once.render_3d(&last);
            assert_eq!(
                last_image(&once).1,
                banded,
                "the one-shot image, bit for bit"
            );
        }
    }

    /// The 3D image drawn while the loader's gradient volume was still coming (gradients on
    /// the fly) is drawn again when it comes, in one shot and in bands; an image that did not
    /// shade is kept.
    #[test]
    fn an_image_drawn_before_the_gradient_volume_came_is_drawn_again() {
        let ctx = GpuContext::headless().expect("a GPU adapter");
        let v = phantom::from_spec("sphere:24").expect("phantom");
        let mut settings =
            RenderSettings::new(Classification::Lut(TransferFunction::ramp(0.2, 1.0, 0.5)));
        settings.shading.enabled = true;
        settings.shading.gradients = Gradients::Precomputed;
        let (shaded, mut plain) = (req(&settings), settings.clone());
        plain.shading.enabled = false;
        let plain = req(&plain);
        for progressive in [false, true] {
            let mut gpu = Gpu::new(ctx.clone(), wgpu::TextureFormat::Rgba8Unorm);
            gpu.progressive = progressive;
            let mut scene = VolumeScene::new(&ctx, &v).expect("upload");
            let job = scene.gradient_job(settings.shading.gradient_step);
            gpu.set_volume(1, &Arc::new(v.clone()), Some(Ok(scene)))
                .expect("set");
            let first = finish(&mut gpu, &shaded);
            assert_eq!(first, 1, "progressive {progressive}: drawn, on the fly");
            assert_eq!(finish(&mut gpu, &shaded), first, "and then fresh");
            let built = job.run(Pacing::Whole, &mut |_, _| true).expect("built");
            assert!(gpu.install_gradients(built));
            assert_eq!(
                finish(&mut gpu, &shaded),
                first + 1,
                "progressive {progressive}: drawn again with the gradient volume"
            );
            assert_eq!(finish(&mut gpu, &shaded), first + 1, "and then fresh");
            let stats = gpu.scene_stats().expect("scene");
            assert_eq!((stats.gradient_builds, stats.gradients_installed), (0, 1));

            // Unshaded: the image is not drawn again when a gradient volume comes.
            let mut scene = VolumeScene::new(&ctx, &v).expect("upload");
            let job = scene.gradient_job(settings.shading.gradient_step);
            gpu.set_volume(2, &Arc::new(v.clone()), Some(Ok(scene)))
                .expect("set");
            let plain = Request3d {
                volume_id: 2,
                ..plain.clone()
            };
            let n = finish(&mut gpu, &plain);
            assert!(
                gpu.install_gradients(job.run(Pacing::Whole, &mut |_, _| true).expect("built"))
            );
            assert_eq!(
                finish(&mut gpu, &plain),
                n,
                "progressive {progressive}: kept"
            );
        }
    }

    /// The window builds no gradient volume on its own thread: turning shading on draws a
    /// preview at once (gradients on the fly) while one is built beside it, and refines the
    /// image from it once it comes (or on the fly meanwhile where it is expected to take
    /// longer than [`super::GRADIENT_WAIT_MS`]); another step stops that build and starts one
    /// for the new step (the first one's volume is never installed); turning shading off
    /// stops it.
    #[test]
    fn turning_shading_on_builds_the_gradient_volume_beside_the_window() {
        let ctx = GpuContext::headless().expect("a GPU adapter");
        let v = phantom::from_spec("sphere:24").expect("phantom");
        let mut settings =
            RenderSettings::new(Classification::Lut(TransferFunction::ramp(0.2, 1.0, 0.5)));
        let mut gpu = Gpu::new(ctx.clone(), wgpu::TextureFormat::Rgba8Unorm);
        gpu.set_volume(1, &Arc::new(v.clone()), None).expect("set");
        // Until it comes (the build goes once a frame after it was asked for has begun).
        let installed = |gpu: &mut Gpu| {
            let start = std::time::Instant::now();
            while gpu.gradients_coming() && start.elapsed() < std::time::Duration::from_secs(60) {
                if gpu.poll_gradients() {
                    return true;
                }
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            false
        };
        let held = |gpu: &Gpu| {
            let scene = &gpu.scene.as_ref().expect("scene").volume;
            (
                scene.gradient_volume().map(|g| f64::from_bits(g.step_bits)),
                scene.stats.gradient_builds,
                scene.stats.gradients_installed,
            )
        };
        assert_eq!(finish(&mut gpu, &req(&settings)), 1, "unshaded");
        assert!(!gpu.gradients_coming(), "unshaded: none asked for");

        settings.shading.enabled = true;
        settings.shading.gradients = Gradients::Precomputed;
        let shaded = req(&settings);
        let previews = gpu.stats.previews;
        assert_eq!(
            finish(&mut gpu, &shaded),
            1,
            "not refined on the fly: its gradient volume comes soon"
        );
        assert_eq!(gpu.stats.previews, previews + 1, "its preview, at once");
        assert!(gpu.gradients_coming(), "the gradient volume is being built");
        assert!(installed(&mut gpu), "and comes");
        assert_eq!(finish(&mut gpu, &shaded), 2, "refined from it");
        assert_eq!(finish(&mut gpu, &shaded), 2, "and then fresh");
        assert_eq!(gpu.stats.previews, previews + 1, "over the preview");
        assert_eq!(held(&gpu), (Some(1.0), 0, 1));

        // A build that expects to take longer than the view waits for: refined on the fly
        // meanwhile (the build, one slab here, waits for a poll and sets no estimate).
        settings.shading.gradient_step = 1.5;
        let long = req(&settings);
        gpu.render_3d(&long);
        gpu.gradients
            .as_ref()
            .expect("a build")
            .eta_ms
            .store(60_000, std::sync::atomic::Ordering::Relaxed);
        assert_eq!(finish(&mut gpu, &long), 3, "refined on the fly");
        assert!(gpu.gradients_coming());

        // Another step before it comes stops it.
        settings.shading.gradient_step = 2.0;
        let two = req(&settings);
        let n = finish(&mut gpu, &two);
        assert!(installed(&mut gpu), "step 2's comes");
        assert_eq!(
            held(&gpu),
            (Some(2.0), 0, 2),
            "step 1.5's was never installed"
        );
        assert_eq!(finish(&mut gpu, &two), n + 1, "drawn again with it");

        // Shading off while a build is under way stops it: nothing comes, and turning it on
        // again asks for another.
        settings.shading.gradient_step = 0.5;
        finish(&mut gpu, &req(&settings));
        assert!(gpu.gradients_coming());
        let mut plain = settings.clone();
        plain.shading.enabled = false;
        finish(&mut gpu, &req(&plain));
        assert!(!gpu.gradients_coming(), "stopped");
        assert_eq!(held(&gpu), (None, 0, 2), "freed, and none installed");
        finish(&mut gpu, &req(&settings));
        assert!(gpu.gradients_coming(), "asked for again");
        assert!(installed(&mut gpu));
        assert_eq!(held(&gpu), (Some(0.5), 0, 3));
    }

    /// A gradient build beside the window waits between slabs while the view refines (told
    /// by the window each frame), and goes on once it is done.
    #[test]
    fn a_gradient_build_beside_the_window_yields_to_the_views_refinement() {
        use std::sync::atomic::Ordering;
        let ctx = GpuContext::headless().expect("a GPU adapter");
        // 128³: slabs of 16 slices, 8 of them.
        let v = phantom::from_spec("sphere:128").expect("phantom");
        let mut scene = VolumeScene::new(&ctx, &v).expect("upload");
        let work = super::GradientWork::start(scene.gradient_job(1.0));
        work.yield_to.store(true, Ordering::Relaxed);
        work.go.store(true, Ordering::Relaxed);
        std::thread::sleep(std::time::Duration::from_millis(400));
        let (done, total) = work.slabs().unwrap_or((0, 8));
        assert!(
            done <= 1 && total == 8,
            "waits after its first slab while the view refines: {done} of {total}"
        );
        work.yield_to.store(false, Ordering::Relaxed);
        let built = work
            .rx
            .recv_timeout(std::time::Duration::from_secs(60))
            .expect("built once the view is done");
        assert!(scene.install_gradients(built));
    }
}
