//! Compare: the 3D view's camera and settings rendered by each chosen method at one size, side
//! by side, with each method's median frame time, its error against the f64 CPU reference (on
//! request; computed in the background) and an absolute-difference image. The methods render on
//! the window's GPU one render a frame (a warm-up and the timed runs of each in turn), so the
//! window keeps answering, with a progress bar and Cancel; the reference starts when they are
//! done, so its threads do not share the cores with renders being timed.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, channel};

use eframe::egui;

use super::context::TabContext;
use super::scene;
use crate::cpu::{self, Scene, Trilinear};
use crate::gpu::scene::RenderRequest;
use crate::method::Method;
use crate::metrics::{Metrics, abs_diff_rgba8, compare_rgba8};
use crate::render::{BoxGeometry, Integration};

/// The renders still to make, one a frame.
struct Queue {
    /// Each shot's method, classification and name.
    runs: Vec<(Method, Integration, String)>,
    /// The shot being rendered, and its renders done (the first a warm-up).
    next: usize,
    renders: usize,
    image: Option<Vec<u8>>,
    times: Vec<f64>,
    /// What every shot renders, and for which document.
    base: RenderRequest,
    doc_id: u64,
}

impl Queue {
    fn total(&self) -> usize {
        self.runs.len() * (1 + TIMED_RUNS)
    }
    fn done(&self) -> usize {
        self.next * (1 + TIMED_RUNS) + self.renders
    }
}

/// Timed renders per method (after one warm-up); the median is reported.
pub const TIMED_RUNS: usize = 5;

/// One method's result.
pub struct Shot {
    pub name: String,
    pub rgba: Vec<u8>,
    /// Median wall time of a render with readback (ms).
    pub ms: f64,
    /// Against the reference (or, without one, against the first method).
    pub metrics: Option<Metrics>,
    texture: Option<egui::TextureHandle>,
    /// The difference image and the gain it was made with.
    diff: Option<(f32, egui::TextureHandle)>,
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
    job: Option<Receiver<(Vec<u8>, f64)>>,
    /// The reference's pixels done, of how many, and its cancel flag.
    job_progress: Arc<AtomicU64>,
    job_pixels: u64,
    job_cancel: Arc<AtomicBool>,
    /// The request the shots were made for.
    made_for: Option<(u64, RenderRequest)>,
    /// Time against error over steps.
    pub sweep: super::sweep::Sweep,
    /// Renders still to make.
    queue: Option<Queue>,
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
            job: None,
            job_progress: Arc::new(AtomicU64::new(0)),
            job_pixels: 0,
            job_cancel: Arc::new(AtomicBool::new(false)),
            made_for: None,
            sweep: super::sweep::Sweep::default(),
            queue: None,
        }
    }
}

impl Compare {
    /// Whether the methods are still rendering or the reference is still being computed.
    #[must_use]
    pub fn busy(&self) -> bool {
        self.job.is_some() || self.queue.is_some()
    }

    /// The renders done and to do, while the methods render.
    #[must_use]
    pub fn renders(&self) -> Option<(usize, usize)> {
        self.queue.as_ref().map(|q| (q.done(), q.total()))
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
        self.queue = None;
        self.job_cancel.store(true, Ordering::Relaxed);
        self.job = None;
    }

    /// One render of the queue (the window's GPU, this frame), and a finished reference.
    pub fn poll(&mut self, ctx: &egui::Context, cx: &TabContext<'_>) {
        self.render_one(ctx, cx);
        let Some(rx) = &self.job else {
            return;
        };
        match rx.try_recv() {
            Ok((rgba, ms)) => {
                self.job = None;
                self.reference = Some(Shot {
                    name: "CPU reference (f64)".into(),
                    rgba,
                    ms,
                    metrics: None,
                    texture: None,
                    diff: None,
                });
                self.score();
            }
            Err(std::sync::mpsc::TryRecvError::Empty) => {
                ctx.request_repaint_after(std::time::Duration::from_millis(100));
            }
            Err(std::sync::mpsc::TryRecvError::Disconnected) => self.job = None,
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
    /// Start rendering every chosen method (one render a frame from the next frame on; the
    /// reference, when asked, once they are done).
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
        let runs = Method::VOLUME_GPU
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
        self.shot_size = n;
        self.reference = None;
        self.made_for = Some((cx.doc.id, base.clone()));
        self.queue = Some(Queue {
            runs,
            next: 0,
            renders: 0,
            image: None,
            times: Vec::new(),
            base,
            doc_id: cx.doc.id,
        });
    }

    /// The next render of the queue; the reference starts after the last.
    fn render_one(&mut self, ctx: &egui::Context, cx: &TabContext<'_>) {
        let Some(q) = &mut self.queue else {
            return;
        };
        let Some(gpu) = cx.gpu else {
            self.queue = None;
            return;
        };
        if q.doc_id != cx.doc.id {
            // Another volume: these shots would not be of it.
            self.queue = None;
            return;
        }
        if let Some((m, c, name)) = q.runs.get(q.next).cloned() {
            let mut req = RenderRequest {
                method: m,
                ..q.base.clone()
            };
            req.settings.integration = c;
            let out = scene::lock(gpu).render_rgba8(&req);
            match out {
                None => {
                    // The method cannot render this: skip it.
                    q.next += 1;
                    q.renders = 0;
                }
                Some((rgba, ms)) => {
                    if q.renders == 0 {
                        q.image = Some(rgba);
                    } else {
                        q.times.push(ms);
                    }
                    q.renders += 1;
                    if q.renders > TIMED_RUNS {
                        let mut times = std::mem::take(&mut q.times);
                        times.sort_by(f64::total_cmp);
                        self.shots.push(Shot {
                            name,
                            rgba: q.image.take().unwrap_or_default(),
                            ms: times.get(times.len() / 2).copied().unwrap_or(f64::NAN),
                            metrics: None,
                            texture: None,
                            diff: None,
                        });
                        q.next += 1;
                        q.renders = 0;
                    }
                }
            }
            ctx.request_repaint();
            if q.next < q.runs.len() {
                return;
            }
        }
        let Some(q) = self.queue.take() else {
            return;
        };
        if self.with_reference {
            self.start_reference(cx, &q.base);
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
