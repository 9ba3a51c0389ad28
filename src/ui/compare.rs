//! Compare: the 3D view's camera and settings rendered by each chosen method at one size, side
//! by side, with each method's median render time, its error against the f64 CPU reference (on
//! request; computed in the background) and an absolute-difference image. The methods render
//! in a background thread on a device of their own (a warm-up, which is the image shown, and
//! the timed runs of each in turn, timed as `voxview bench` times them), so the window never
//! waits for a render; it shows a progress bar and Cancel, and redraws twice a second while
//! they run (its frames share the processor with the renders on a software rasterizer). The
//! reference starts when they are done, so its threads do not share the cores with renders
//! being timed.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::time::{Duration, Instant};

use eframe::egui;

use super::context::TabContext;
use crate::cpu::{self, Scene, Trilinear};
use crate::gpu::GpuContext;
use crate::gpu::scene::{RenderRequest, VolumeScene};
use crate::method::Method;
use crate::metrics::{Metrics, abs_diff_rgba8, compare_rgba8};
use crate::render::{BoxGeometry, Integration};
use crate::volume::Volume;

/// What the background renders report.
enum Msg {
    /// A method's image (its warm-up render) and its median time.
    Shot {
        name: String,
        rgba: Vec<u8>,
        ms: f64,
    },
    /// A method that cannot render this, and why.
    Skipped { name: String, why: String },
    /// The renders stopped on an error (no device, no volume texture, a timed render that
    /// failed); the shots sent before it stay.
    Failed(String),
    /// Every method is done (or the renders were cancelled).
    Done,
}

/// The methods rendering in the background.
struct Job {
    rx: Receiver<Msg>,
    /// Renders done, of how many.
    done: Arc<AtomicUsize>,
    total: usize,
    cancel: Arc<AtomicBool>,
    /// What every shot renders, and for which document.
    base: RenderRequest,
    doc_id: u64,
}

/// Timed renders per method (after one warm-up); the median is reported.
pub const TIMED_RUNS: usize = 5;

/// How often the window redraws while the methods render: often enough for the progress bar,
/// rarely enough not to slow what is timed.
const REDRAW_WHILE_RENDERING: Duration = Duration::from_millis(500);

/// One method's result.
pub struct Shot {
    pub name: String,
    pub rgba: Vec<u8>,
    /// Median time of a render, submitted and waited for (ms), as `voxview bench` reports it;
    /// for the reference, its one render.
    pub ms: f64,
    /// Against the reference (or, without one, against the first method).
    pub metrics: Option<Metrics>,
    texture: Option<egui::TextureHandle>,
    /// The difference image and the gain it was made with.
    diff: Option<(f32, egui::TextureHandle)>,
}

impl Shot {
    fn new(name: String, rgba: Vec<u8>, ms: f64) -> Self {
        Self {
            name,
            rgba,
            ms,
            metrics: None,
            texture: None,
            diff: None,
        }
    }
}

/// The compare tab's state.
pub struct Compare {
    pub methods: [bool; 3],
    pub with_reference: bool,
    /// Each method post-classified and pre-integrated, side by side.
    pub both_classifications: bool,
    pub size: u32,
    /// The size the shots were rendered at.
    shot_size: u32,
    pub gain: f32,
    pub shots: Vec<Shot>,
    /// The CPU reference, once computed.
    pub reference: Option<Shot>,
    /// Methods that could not render the last request, and why; or why nothing rendered.
    pub notes: Vec<String>,
    job: Option<Receiver<(Vec<u8>, f64)>>,
    /// The reference's pixels done, of how many, and its cancel flag.
    job_progress: Arc<AtomicU64>,
    job_pixels: u64,
    job_cancel: Arc<AtomicBool>,
    /// The request the shots were made for.
    made_for: Option<(u64, RenderRequest)>,
    /// Time against error over steps.
    pub sweep: super::sweep::Sweep,
    /// The methods rendering.
    renders: Option<Job>,
}

impl Default for Compare {
    fn default() -> Self {
        Self {
            methods: [true, true, true],
            with_reference: true,
            both_classifications: false,
            size: 256,
            shot_size: 256,
            gain: 4.0,
            shots: Vec::new(),
            reference: None,
            notes: Vec::new(),
            job: None,
            job_progress: Arc::new(AtomicU64::new(0)),
            job_pixels: 0,
            job_cancel: Arc::new(AtomicBool::new(false)),
            made_for: None,
            sweep: super::sweep::Sweep::default(),
            renders: None,
        }
    }
}

impl Compare {
    /// Whether the methods are still rendering or the reference is still being computed.
    #[must_use]
    pub fn busy(&self) -> bool {
        self.job.is_some() || self.renders.is_some()
    }

    /// The renders done and to do, while the methods render.
    #[must_use]
    pub fn renders(&self) -> Option<(usize, usize)> {
        self.renders
            .as_ref()
            .map(|j| (j.done.load(Ordering::Relaxed).min(j.total), j.total))
    }

    /// The reference's fraction done, while it is computed.
    #[must_use]
    pub fn progress(&self) -> Option<f32> {
        self.job.is_some().then(|| {
            self.job_progress.load(Ordering::Relaxed) as f32 / self.job_pixels.max(1) as f32
        })
    }

    /// Stop rendering the methods (the shots made so far stay) and computing the reference
    /// (the shots stay, unscored against it).
    pub fn cancel(&mut self) {
        if let Some(j) = self.renders.take() {
            j.cancel.store(true, Ordering::Relaxed);
        }
        self.job_cancel.store(true, Ordering::Relaxed);
        self.job = None;
    }

    /// Collect what the background renders finished, start the reference after the last, and
    /// collect a finished reference.
    pub fn poll(&mut self, ctx: &egui::Context, cx: &TabContext<'_>) {
        self.collect_renders(ctx, cx);
        let Some(rx) = &self.job else {
            return;
        };
        match rx.try_recv() {
            Ok((rgba, ms)) => {
                self.job = None;
                self.reference = Some(Shot::new("CPU reference (f64)".into(), rgba, ms));
                self.score();
            }
            Err(TryRecvError::Empty) => {
                ctx.request_repaint_after(Duration::from_millis(100));
            }
            Err(TryRecvError::Disconnected) => self.job = None,
        }
    }

    /// Metrics and difference images against the reference, or against the first method.
    fn score(&mut self) {
        let n = self.shot_size;
        let base = match &self.reference {
            Some(r) => Some(r.rgba.clone()),
            None => self.shots.first().map(|s| s.rgba.clone()),
        };
        let Some(base) = base else {
            return;
        };
        for s in &mut self.shots {
            s.metrics = compare_rgba8(n, n, &base, &s.rgba).ok();
            s.diff = None;
        }
    }
}

impl Compare {
    /// Start rendering every chosen method in the background (the reference, when asked, once
    /// they are done).
    pub fn run(&mut self, cx: &TabContext<'_>) {
        if cx.gpu.is_none() {
            return;
        }
        let n = self.size;
        let base = RenderRequest::new(
            Method::Raycast,
            cx.doc.settings.clone(),
            cx.doc.camera,
            (n, n),
        );
        let classifications = if self.both_classifications {
            vec![Integration::Post, Integration::Pre]
        } else {
            vec![cx.doc.settings.integration]
        };
        let both = self.both_classifications;
        let runs: Vec<(Method, Integration, String)> = Method::VOLUME_GPU
            .into_iter()
            .zip(self.methods)
            .filter(|(_, on)| *on)
            .flat_map(|(m, _)| classifications.iter().map(move |&c| (m, c)))
            .map(|(m, c)| {
                let name = if both {
                    format!("{} · {}", m.label(), c.name())
                } else {
                    m.label().to_string()
                };
                (m, c, name)
            })
            .collect();
        // Whatever was under way for an earlier request stops.
        self.cancel();
        self.shots.clear();
        self.notes.clear();
        self.shot_size = n;
        self.reference = None;
        self.made_for = Some((cx.doc.id, base.clone()));
        let (tx, rx) = channel();
        let done = Arc::new(AtomicUsize::new(0));
        let cancel = Arc::new(AtomicBool::new(false));
        let total = runs.len() * (1 + TIMED_RUNS);
        let volume = cx.doc.volume.clone();
        let (d, c, b) = (done.clone(), cancel.clone(), base.clone());
        std::thread::spawn(move || {
            let end = match render_all(&volume, &b, runs, &tx, &d, &c) {
                Ok(()) => Msg::Done,
                Err(e) => Msg::Failed(e),
            };
            let _ = tx.send(end);
        });
        self.renders = Some(Job {
            rx,
            done,
            total,
            cancel,
            base,
            doc_id: cx.doc.id,
        });
    }

    /// The background renders' results so far; the reference starts after the last.
    fn collect_renders(&mut self, ctx: &egui::Context, cx: &TabContext<'_>) {
        let Some(j) = &self.renders else {
            return;
        };
        if j.doc_id != cx.doc.id {
            // Another volume: these shots would not be of it.
            self.cancel();
            return;
        }
        let mut finished = false;
        loop {
            match j.rx.try_recv() {
                Ok(Msg::Shot { name, rgba, ms }) => self.shots.push(Shot::new(name, rgba, ms)),
                Ok(Msg::Skipped { name, why }) => self.notes.push(format!("{name}: {why}")),
                Ok(Msg::Failed(e)) => {
                    self.notes
                        .push(format!("the methods could not render: {e}"));
                    finished = true;
                    break;
                }
                Ok(Msg::Done) | Err(TryRecvError::Disconnected) => {
                    finished = true;
                    break;
                }
                Err(TryRecvError::Empty) => break,
            }
        }
        if !finished {
            ctx.request_repaint_after(REDRAW_WHILE_RENDERING);
            return;
        }
        ctx.request_repaint();
        let Some(j) = self.renders.take() else {
            return;
        };
        if self.with_reference {
            self.start_reference(cx, &j.base);
        }
        self.score();
    }

    /// Compute the f64 reference of `base` in the background.
    fn start_reference(&mut self, cx: &TabContext<'_>, base: &RenderRequest) {
        let n = self.shot_size;
        let (tx, rx) = channel();
        let volume = cx.doc.volume.clone();
        let settings = base.settings.clone();
        let camera = base.camera;
        let (progress, cancel) = (
            Arc::new(AtomicU64::new(0)),
            Arc::new(AtomicBool::new(false)),
        );
        self.job_progress = progress.clone();
        self.job_cancel = cancel.clone();
        self.job_pixels = u64::from(n) * u64::from(n);
        std::thread::spawn(move || {
            let t0 = std::time::Instant::now();
            let scene = Scene {
                geometry: BoxGeometry::of(&volume),
                range: volume.range(),
                settings: &settings,
                camera: &camera,
            };
            let img = cpu::render_cancellable(
                &Trilinear::new(&volume),
                &scene,
                n,
                n,
                &|done| progress.store(done, Ordering::Relaxed),
                &cancel,
            );
            if let Some(img) = img {
                let mut rgba = img.to_rgba8();
                rgba.iter_mut().skip(3).step_by(4).for_each(|a| *a = 255);
                let _ = tx.send((rgba, t0.elapsed().as_secs_f64() * 1e3));
            }
        });
        self.job = Some(rx);
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, cx: &mut TabContext<'_>) {
        let tab_rect = ui.max_rect();
        ui.horizontal_wrapped(|ui| {
            for (i, m) in Method::VOLUME_GPU.into_iter().enumerate() {
                ui.checkbox(&mut self.methods[i], m.label());
            }
            ui.checkbox(&mut self.with_reference, "CPU reference");
            ui.checkbox(&mut self.both_classifications, "post & pre")
                .on_hover_text(
                    "each method post-classified and pre-integrated, side by side (the \
                     reference follows the 3D view's classification)",
                );
            egui::ComboBox::from_id_salt("compare-size")
                .selected_text(format!("{0}×{0}", self.size))
                .show_ui(ui, |ui| {
                    for s in [128, 256, 384, 512] {
                        ui.selectable_value(&mut self.size, s, format!("{s}×{s}"));
                    }
                });
            if ui
                .add_enabled(!self.busy(), egui::Button::new("Render"))
                .clicked()
            {
                self.run(cx);
            }
            ui.add(egui::Slider::new(&mut self.gain, 1.0..=32.0).text("difference gain"));
            if let Some((done, total)) = self.renders() {
                ui.add(
                    egui::ProgressBar::new(done as f32 / total.max(1) as f32)
                        .desired_width(160.0)
                        .text(format!("rendering {done}/{total}")),
                );
                if ui
                    .button("Cancel")
                    .on_hover_text("stop rendering (the images made so far stay)")
                    .clicked()
                {
                    self.cancel();
                }
            }
            if let Some(f) = self.progress() {
                ui.add(
                    egui::ProgressBar::new(f)
                        .desired_width(160.0)
                        .text(format!("CPU reference {:.0} %", 100.0 * f)),
                );
                if ui
                    .button("Cancel")
                    .on_hover_text("stop computing the reference")
                    .clicked()
                {
                    self.cancel();
                }
            }
            cx.screenshot_button(ui, super::tab::Tab::Compare, tab_rect);
        });
        let (methods, both, size) = (self.methods, self.both_classifications, self.size);
        self.sweep.ui(ui, cx, &methods, both, size);
        let stale = self.made_for.as_ref().is_some_and(|(id, r)| {
            r.settings != cx.doc.settings || r.camera != cx.doc.camera || *id != cx.doc.id
        });
        if stale {
            ui.colored_label(
                ui.visuals().warn_fg_color,
                "the view changed since these images were made: Render again to compare it",
            );
        }
        for n in &self.notes {
            ui.colored_label(ui.visuals().warn_fg_color, n);
        }
        if self.shots.is_empty() && self.reference.is_none() {
            ui.label("Render shows the 3D view's camera and settings by each method chosen.");
            return;
        }
        let n = self.shot_size as usize;
        let against = if self.reference.is_some() {
            "the reference".to_string()
        } else {
            self.shots
                .first()
                .map_or_else(String::new, |s| s.name.clone())
        };
        let gain = self.gain;
        let base = self
            .reference
            .as_ref()
            .map(|r| r.rgba.clone())
            .or_else(|| self.shots.first().map(|s| s.rgba.clone()));
        let side =
            ((ui.available_width() - 16.0) / (self.shots.len() + 1) as f32).clamp(64.0, n as f32);
        let ctx = ui.ctx().clone();
        let load = |name: &str, rgba: &[u8]| {
            ctx.load_texture(
                name,
                egui::ColorImage::from_rgba_unmultiplied([n, n], rgba),
                egui::TextureOptions::NEAREST,
            )
        };
        ui.horizontal_top(|ui| {
            if let Some(r) = &mut self.reference {
                let t = r
                    .texture
                    .get_or_insert_with(|| load("compare-reference", &r.rgba));
                ui.allocate_ui(egui::vec2(side, f32::INFINITY), |ui| {
                    ui.vertical(|ui| {
                        ui.image((t.id(), egui::vec2(side, side)));
                        ui.strong(&r.name);
                        ui.label(format!("{:.0} ms (one render, all cores)", r.ms));
                    });
                });
            }
            for (i, s) in self.shots.iter_mut().enumerate() {
                let t = s
                    .texture
                    .get_or_insert_with(|| load(&format!("compare-{i}"), &s.rgba));
                if let Some(base) = &base
                    && s.diff.as_ref().is_none_or(|(g, _)| *g != gain)
                {
                    let d = abs_diff_rgba8(n as u32, n as u32, base, &s.rgba, gain);
                    s.diff = Some((gain, load(&format!("compare-diff-{i}"), &d)));
                }
                ui.allocate_ui(egui::vec2(side, f32::INFINITY), |ui| {
                    ui.vertical(|ui| {
                        ui.image((t.id(), egui::vec2(side, side)));
                        ui.strong(&s.name);
                        ui.label(format!("{:.1} ms, median of {TIMED_RUNS}", s.ms));
                        if let Some(m) = &s.metrics {
                            ui.label(format!(
                                "vs {against}: RMSE {:.2}, max {:.0} (8-bit steps), FLIP {:.4}",
                                m.rmse, m.max_abs, m.flip_mean
                            ));
                        }
                        if let Some((_, d)) = &s.diff {
                            ui.label(format!("|difference| × {gain}"));
                            ui.image((d.id(), egui::vec2(side, side)));
                        }
                    });
                });
            }
        });
    }
}

/// Render each of `runs` (a method, a classification, a name) of `base` on a device of its own:
/// a warm-up, read back as the shot's image, then [`TIMED_RUNS`] renders timed as `voxview
/// bench` times them (submitted and waited for). Stops between renders when `cancel` is set.
fn render_all(
    volume: &Volume,
    base: &RenderRequest,
    runs: Vec<(Method, Integration, String)>,
    tx: &Sender<Msg>,
    done: &AtomicUsize,
    cancel: &AtomicBool,
) -> Result<(), String> {
    let ctx = GpuContext::headless().map_err(|e| e.to_string())?;
    let mut scene = VolumeScene::new(&ctx, volume)?;
    let cancelled = || cancel.load(Ordering::Relaxed);
    for (method, integration, name) in runs {
        if cancelled() {
            return Ok(());
        }
        let mut req = RenderRequest {
            method,
            ..base.clone()
        };
        req.settings.integration = integration;
        let image = match scene.render_image(&req) {
            Ok(image) => image,
            Err(why) => {
                done.fetch_add(1 + TIMED_RUNS, Ordering::Relaxed);
                let _ = tx.send(Msg::Skipped { name, why });
                continue;
            }
        };
        done.fetch_add(1, Ordering::Relaxed);
        let mut times = Vec::with_capacity(TIMED_RUNS);
        for _ in 0..TIMED_RUNS {
            if cancelled() {
                return Ok(());
            }
            let t = Instant::now();
            scene.render(&req)?;
            ctx.wait();
            times.push(t.elapsed().as_secs_f64() * 1e3);
            done.fetch_add(1, Ordering::Relaxed);
        }
        times.sort_by(f64::total_cmp);
        let mut rgba = image.to_rgba8();
        rgba.iter_mut().skip(3).step_by(4).for_each(|a| *a = 255);
        let _ = tx.send(Msg::Shot {
            name,
            rgba,
            ms: times[times.len() / 2],
        });
    }
    Ok(())
}
