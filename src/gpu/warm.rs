//! Compiling a pipeline's machine code beside the window, on lavapipe.
//!
//! Mesa's llvmpipe compiles a compute pipeline's machine code with LLVM at its first dispatch,
//! on the device's one queue: 0.3–1.5 s a variant of the ray caster, during which every frame
//! waits (docs/PERFORMANCE.md, "Pipelines made beside the window"). Making the pipeline on
//! another thread ([`super::renderer::PipelineJob`]) moves only the driver's front end off the
//! window's thread. A [`Warmer`] moves the rest: a second device, with its own queue thread and
//! its own copy of the volume, renders one pixel with the same variant first; Mesa's shader
//! cache on disk keeps the code it compiled, and the window's device then loads it at its
//! first dispatch instead of compiling it. Where the cache is off, or the device is a real GPU
//! (which compiles when the pipeline is made), there is nothing to warm and no warmer is made.
//!
//! Slicing has a compile of its own for every new view: lavapipe inlines values of a uniform
//! buffer into the shader and compiles a variant for each new set of them, and the slicing
//! shaders' full-quality images read their parameters from one (much cheaper per fragment than
//! storage: docs/PERFORMANCE.md). A view-aligned stack's first band of a new camera took 120–340
//! ms on the window's queue. [`Warmer::warm_rows`] draws the first row of the same request on
//! the warmer's device first: the same values, the same variant, found in the cache.

use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};

use super::GpuContext;
use super::renderer::{PipelineJob, Variant};
use super::scene::{RenderRequest, VolumeScene};
use crate::method::{Method, Quality};
use crate::render::Gradients;
use crate::volume::Volume;

/// The largest volume a warmer copies (voxels): its copy, and the gradient volume a shaded
/// variant builds, cost memory (on lavapipe the host's) besides the window's.
pub const MAX_VOXELS: usize = 1 << 24;

/// A second device that renders a variant once before the window's device does: its own copy
/// of the volume (made when the warmer is), with a gradient volume of the right size that is
/// never built where the variant samples one.
#[derive(Debug)]
pub struct Warmer {
    /// `None` once dropped: the thread then ends after what it is rendering.
    tx: Option<Sender<Warm>>,
    thread: Option<std::thread::JoinHandle<()>>,
    /// The volume's dimensions and voxel type: with the variant, what the compiled code
    /// depends on ([`WARMED`]).
    shape: ([usize; 3], crate::volume::VoxelType),
}

/// What a warmer renders once, and whom it tells.
enum Warm {
    /// A pipeline variant: the request as [`request_for`] makes it.
    Variant(RenderRequest, Sender<()>),
    /// The first row of a request in bands (slicing's per-view compile), then the callback.
    /// A newer one waiting behind it replaces it: only the latest view is still wanted.
    Rows(RenderRequest, Sender<()>, Box<dyn FnOnce() + Send>),
    /// Tests: wait until the sender is dropped (what is asked for meanwhile queues up).
    #[cfg(test)]
    Hold(Receiver<()>),
}

impl std::fmt::Debug for Warm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Variant(r, _) => f.debug_tuple("Variant").field(r).finish(),
            Self::Rows(r, _, _) => f.debug_tuple("Rows").field(r).finish(),
            #[cfg(test)]
            Self::Hold(_) => f.write_str("Hold"),
        }
    }
}

/// The variants warmed in this process (by method), with the shape of the volume they were
/// warmed for: Mesa's cache holds their code, so a volume of the same shape opened again needs
/// no warming.
#[allow(clippy::type_complexity)]
static WARMED: std::sync::Mutex<Vec<(Method, Variant, [usize; 3], crate::volume::VoxelType)>> =
    std::sync::Mutex::new(Vec::new());

impl Warmer {
    /// A warmer of `volume` for the window's device `ctx`, where one pays: a CPU adapter
    /// (lavapipe), Mesa's shader cache not turned off (`MESA_SHADER_CACHE_DISABLE`), and a
    /// volume of at most [`MAX_VOXELS`]. The second device and the copy are made on the
    /// warmer's thread, at once.
    #[must_use]
    pub fn for_volume(ctx: &GpuContext, volume: Arc<Volume>) -> Option<Self> {
        let cache_off = std::env::var("MESA_SHADER_CACHE_DISABLE")
            .is_ok_and(|v| !matches!(v.trim(), "" | "0" | "false" | "no"));
        if ctx.adapter_info.device_type != wgpu::DeviceType::Cpu
            || cache_off
            || volume.voxel_count() > MAX_VOXELS
        {
            return None;
        }
        let shape = (volume.dims(), volume.voxel_type());
        let (tx, rx) = channel::<Warm>();
        let thread = std::thread::Builder::new()
            .name("pipeline warmer".into())
            .spawn(move || {
                // Made at once, so that the first variant asked for waits for its compile only.
                let mut scene = GpuContext::headless()
                    .ok()
                    .and_then(|ctx| VolumeScene::new(&ctx, &volume).ok());
                drop(volume);
                while let Ok(first) = rx.recv() {
                    // What has queued up meanwhile, with only the latest view's rows kept (a
                    // dropped sender tells its refinement that nothing was warmed for it).
                    let mut queue = vec![first];
                    queue.extend(rx.try_iter());
                    let last_rows = queue.iter().rposition(|w| matches!(w, Warm::Rows(..)));
                    for (i, w) in queue.into_iter().enumerate() {
                        match w {
                            Warm::Variant(req, done) => {
                                if let Some(s) = scene.as_mut() {
                                    render_once(s, &req, None);
                                    // Slicing draws coarse images with a shader of their own.
                                    if VolumeScene::banding(&req).whole_frame {
                                        let coarse = RenderRequest {
                                            quality: Quality::Coarse { scale: 1.0 },
                                            ..req
                                        };
                                        render_once(s, &coarse, None);
                                    }
                                }
                                let _ = done.send(());
                            }
                            Warm::Rows(req, done, then) if Some(i) == last_rows => {
                                if let Some(s) = scene.as_mut() {
                                    render_once(s, &req, Some(0..1));
                                }
                                let _ = done.send(());
                                then();
                            }
                            Warm::Rows(..) => {}
                            #[cfg(test)]
                            Warm::Hold(until) => {
                                let _ = until.recv();
                            }
                        }
                    }
                }
            })
            .ok()?;
        Some(Self {
            tx: Some(tx),
            thread: Some(thread),
            shape,
        })
    }

    /// Render `job`'s variant of `req` once on the warmer's device: the receiver hears when it
    /// is done (or that the warmer has gone: its sender dropped).
    #[must_use]
    pub fn warm(&self, req: &RenderRequest, job: &PipelineJob) -> Receiver<()> {
        let (done, heard) = channel();
        let key = (req.method, job.variant, self.shape.0, self.shape.1);
        let mut warmed = WARMED
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if warmed.contains(&key) {
            let _ = done.send(());
        } else {
            warmed.push(key);
            if let Some(tx) = &self.tx {
                let _ = tx.send(Warm::Variant(request_for(req, job), done));
            }
        }
        heard
    }

    /// Draw the first row of `req` (a full-quality slicing image drawn in bands) on the
    /// warmer's device, then call `then`: the receiver hears when it is done, or that it was
    /// not (the warmer gone, or a newer view asked for before it began).
    #[must_use]
    pub fn warm_rows(&self, req: &RenderRequest, then: Box<dyn FnOnce() + Send>) -> Receiver<()> {
        let (done, heard) = channel();
        if let Some(tx) = &self.tx {
            let _ = tx.send(Warm::Rows(req.clone(), done, then));
        }
        heard
    }

    /// Tests: hold the warmer's thread until the returned sender is dropped.
    #[cfg(test)]
    pub(crate) fn hold(&self) -> Sender<()> {
        let (release, until) = channel();
        if let Some(tx) = &self.tx {
            let _ = tx.send(Warm::Hold(until));
        }
        release
    }
}

/// Render `req` once on the warmer's scene and wait for it: the whole image, or `rows` of it
/// as a band. Its image is not wanted; the gradient volume's texels do not change the code, so
/// one of the right size is made and never built.
fn render_once(s: &mut VolumeScene, req: &RenderRequest, rows: Option<std::ops::Range<u32>>) {
    if super::gradients::needed(&req.settings) {
        s.unbuilt_gradients(req.settings.shading.gradient_step);
    }
    let drawn = match rows {
        None => s.render(req).is_ok(),
        Some(rows) => {
            let target = s.band_target(req);
            s.render_rows(req, &target, rows).is_ok()
        }
    };
    if drawn {
        s.ctx().wait();
    }
}

impl Drop for Warmer {
    /// Waits for the thread, which ends after what it is rendering: no driver thread of the
    /// second device outlives its warmer (one running while the process exits crashed it).
    fn drop(&mut self) {
        drop(self.tx.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// `req` as the warmer renders it: one pixel, at full quality, with the gradients the job's
/// variant samples (the window's device shades on the fly while its gradient volume comes).
#[must_use]
pub fn request_for(req: &RenderRequest, job: &PipelineJob) -> RenderRequest {
    let mut warm = RenderRequest {
        quality: Quality::Full,
        size: (1, 1),
        ..req.clone()
    };
    if !job.variant.precomputed {
        warm.settings.shading.gradients = Gradients::OnTheFly;
    }
    warm
}
