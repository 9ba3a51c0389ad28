//! Scripted runs of the real window: screenshots of the whole window and of every tab (for the
//! documentation, under Xvfb), and the UI frame-time benchmark (every tab visible, the 3D image
//! sized to 512², while dragging and at full quality). [`Scripted`] wraps the app and drives it
//! through its public interface, as a user's inputs would.

use std::path::{Path, PathBuf};
use std::time::Instant;

use eframe::egui;

use super::app::App;
use super::launch::Automation;
use super::tab::Tab;

/// The app driven by a script: the script acts before and after each of the app's frames.
pub struct Scripted {
    pub app: App,
    runner: Runner,
}

impl Scripted {
    #[must_use]
    pub fn new(app: App, kind: Automation) -> Self {
        Self {
            app,
            runner: Runner::new(kind),
        }
    }
}

impl eframe::App for Scripted {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        self.runner.before_frame(&mut self.app, &ctx);
        self.app.ui(ui, frame);
        self.runner.after_frame(&mut self.app, &ctx);
    }

    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        self.app.clear_color(visuals)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Settle,
    Drag,
    Refine,
    Full,
    Idle,
    Unshade,
    Shade,
    Open,
    Done,
}

/// Refinements timed in the refining phase.
const REFINEMENTS: usize = 5;

impl Phase {
    fn name(self) -> &'static str {
        match self {
            Self::Settle => "settle",
            Self::Drag => "dragging (coarse)",
            Self::Refine => "refining (after one turn of the camera)",
            Self::Full => "full quality in one shot",
            Self::Idle => "idle (nothing changed)",
            Self::Unshade => "shading off",
            Self::Shade => "shading on from a gradient volume (until its image is finished)",
            Self::Open => {
                "opening the volume again (read and uploaded in the background; then the frames after)"
            }
            Self::Done => "done",
        }
    }
}

/// One timed frame.
#[derive(Debug, Clone, Copy)]
struct Sample {
    phase: Phase,
    frame_ms: f64,
    /// Time in the app's `ui` (building the frame), the rest is tessellation, painting, present.
    ui_ms: f64,
    render_ms: Option<f64>,
    size: (u32, u32),
}

/// The state of a scripted run.
struct Runner {
    kind: Automation,
    frame: u64,
    step: u32,
    expected: usize,
    wait_until: u64,
    // Benchmark.
    phase: Phase,
    in_phase: usize,
    last_start: Option<Instant>,
    last_phase: Phase,
    renders_before: u64,
    samples: Vec<Sample>,
    last_ui_ms: f64,
    /// Settling: frames in a row whose 3D image was finished.
    finished_frames: usize,
    /// A fraction of a degree added to the camera's azimuth when the benchmark starts, new each
    /// run, so no two runs see the same cameras: a driver that caches work by the values it
    /// renders with (a shader cache on disk) cannot make a second run look faster than a
    /// user's first drag.
    azimuth_offset: f64,
    /// Refining phase: when the camera last turned, the images finished by then, and the
    /// time from each turn to its finished image (ms).
    turned: Option<(Instant, u64)>,
    refine_ms: Vec<f64>,
    /// Opening phase: the document open when the volume was asked for again, and the frames
    /// drawn since the new one came in.
    reopened: Option<(u64, usize)>,
    open_error: Option<String>,
    /// Shading phases: the document's shading before them, and (once shading is on again)
    /// when it was turned on, the images finished by then, the time to the first new image
    /// (a preview or a finished one) and to the finished image shaded from the gradient
    /// volume (ms).
    shading_before: Option<crate::render::Shading>,
    shaded: Option<(Instant, u64, u64)>,
    shade_ms: Option<(f64, f64)>,
    first_shaded_ms: Option<f64>,
    /// The first finished image after shading was turned on (gradients on the fly or from the
    /// gradient volume), ms.
    first_full_ms: Option<f64>,
    stress: Stress,
}

/// The resize stress's state.
#[derive(Default)]
struct Stress {
    /// The window's first size (points) and the resizes done.
    base: Option<egui::Vec2>,
    done: u32,
    /// The thread submitting beside the window's last resize.
    submitter: Option<std::thread::JoinHandle<()>>,
    /// Errors of dropped frames counted when nothing submitted any more, and those after.
    dropped_before: u64,
    dropped_after: u64,
}

impl Stress {
    /// Whether the thread of the last resize still submits.
    fn submitting(&self) -> bool {
        self.submitter.as_ref().is_some_and(|t| !t.is_finished())
    }
}

impl Runner {
    fn new(kind: Automation) -> Self {
        Self {
            kind,
            frame: 0,
            step: 0,
            expected: 0,
            wait_until: 0,
            phase: Phase::Settle,
            in_phase: 0,
            last_start: None,
            last_phase: Phase::Settle,
            renders_before: 0,
            samples: Vec::new(),
            last_ui_ms: 0.0,
            finished_frames: 0,
            azimuth_offset: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0.0, |d| f64::from(d.subsec_nanos() % 1_000_000) / 1e6),
            turned: None,
            refine_ms: Vec::new(),
            reopened: None,
            open_error: None,
            shading_before: None,
            shaded: None,
            shade_ms: None,
            first_shaded_ms: None,
            first_full_ms: None,
            stress: Stress::default(),
        }
    }

    fn before_frame(&mut self, app: &mut App, ctx: &egui::Context) {
        self.frame += 1;
        if let Automation::Bench { .. } = self.kind {
            let now = Instant::now();
            let stats = app.render_stats();
            if let Some(t) = self.last_start
                && self.last_phase != Phase::Settle
            {
                let rendered = stats.renders > self.renders_before;
                self.samples.push(Sample {
                    phase: self.last_phase,
                    frame_ms: (now - t).as_secs_f64() * 1e3,
                    ui_ms: self.last_ui_ms,
                    render_ms: rendered.then_some(stats.last_ms),
                    size: stats.last_size,
                });
            }
            self.renders_before = stats.renders;
            self.last_start = Some(now);
            self.last_phase = self.phase;
            match self.phase {
                Phase::Drag => {
                    app.document_mut().camera.azimuth_deg += 1.5;
                    app.set_dragging(true);
                }
                Phase::Refine => {
                    // Turn once, then hold still until the refined image is finished.
                    app.set_dragging(false);
                    match self.turned {
                        None => {
                            app.document_mut().camera.azimuth_deg += 1.5;
                            self.turned = Some((now, stats.renders));
                        }
                        Some((t, renders)) if stats.renders > renders => {
                            self.refine_ms.push((now - t).as_secs_f64() * 1e3);
                            self.turned = None;
                        }
                        Some(_) => {}
                    }
                }
                Phase::Full => {
                    app.document_mut().camera.azimuth_deg += 1.5;
                    app.set_dragging(false);
                    app.set_progressive(false);
                }
                _ => {
                    app.set_dragging(false);
                    app.set_progressive(true);
                }
            }
            ctx.request_repaint();
        }
    }

    fn after_frame(&mut self, app: &mut App, ctx: &egui::Context) {
        if let Some(t) = self.last_start {
            self.last_ui_ms = t.elapsed().as_secs_f64() * 1e3;
        }
        match self.kind.clone() {
            Automation::Screenshots { dir } => self.screenshots(app, ctx, &dir),
            Automation::Bench {
                frames,
                out,
                target,
            } => self.bench(app, ctx, frames, out.as_ref(), target),
            Automation::ResizeStress { resizes, dir } => {
                self.resize_stress(app, ctx, resizes, &dir);
            }
        }
    }

    /// Resize the window again and again while another thread submits to the device, then
    /// screenshot the window: the screenshot is taken from the surface's texture, so its size
    /// says whether the surface follows the window.
    fn resize_stress(&mut self, app: &mut App, ctx: &egui::Context, resizes: u32, dir: &Path) {
        /// Frames from one resize to the next, and how long the other thread submits.
        const FRAMES_APART: u64 = 30;
        const SUBMIT_MS: u128 = 600;
        /// Frames counted for errors once nothing else submits.
        const AFTER_FRAMES: u64 = 20;
        ctx.request_repaint();
        // Nothing of the window's own submits beside it (a load, a gradient volume) but the
        // stress's thread.
        if self.frame < 12
            || app.loading()
            || app.gradients_coming()
            || self.frame < self.wait_until
        {
            return;
        }
        match self.step {
            0 => {
                self.stress.base = Some(ctx.content_rect().size());
                self.step = 1;
            }
            1 if self.stress.done < resizes => {
                if let Some(g) = &app.gpu {
                    let g = super::scene::lock(g);
                    let (device, queue) = (g.ctx.device.clone(), g.ctx.queue.clone());
                    self.stress.submitter = Some(std::thread::spawn(move || {
                        let t = Instant::now();
                        while t.elapsed().as_millis() < SUBMIT_MS {
                            let e = device.create_command_encoder(&Default::default());
                            queue.submit([e.finish()]);
                        }
                    }));
                }
                let base = self.stress.base.unwrap_or(egui::vec2(800.0, 600.0));
                let size = if self.stress.done.is_multiple_of(2) {
                    base + egui::vec2(120.0, 90.0)
                } else {
                    base
                };
                ctx.send_viewport_cmd(egui::ViewportCommand::InnerSize(size));
                self.stress.done += 1;
                self.wait_until = self.frame + FRAMES_APART;
            }
            1 if !self.stress.submitting() => {
                // Nothing submits beside the window any more: a few frames to settle, then
                // count the frames dropped from here on.
                self.wait_until = self.frame + 10;
                self.step = 2;
            }
            2 => {
                self.stress.dropped_before = app.surface_counts().1;
                self.wait_until = self.frame + AFTER_FRAMES;
                self.step = 3;
            }
            3 => {
                if !self.save_into(app, ctx, dir) {
                    return;
                }
                self.stress.dropped_after = app.surface_counts().1 - self.stress.dropped_before;
                app.screenshot_named(None, None, "resize-stress.png");
                self.expected = app.screenshots_done() + 1;
                self.step = 4;
            }
            4 if app.screenshots_done() >= self.expected => {
                let (raced, dropped) = app.surface_counts();
                let window = ctx.content_rect().size() * ctx.pixels_per_point();
                println!(
                    "resize stress: {resizes} resizes, {raced} surface configurations raced, \
                     {dropped} errors of frames drawn at the wrong size, {} in the \
                     {AFTER_FRAMES} frames after the last submission; the window {}x{} pixels",
                    self.stress.dropped_after,
                    window.x.round(),
                    window.y.round()
                );
                for p in app.screenshots_written() {
                    eprintln!("wrote {}", p.display());
                }
                ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                self.step = 99;
            }
            _ => {}
        }
    }

    /// Have the app save its screenshots into `dir`, made where missing; where it cannot be
    /// made, say so and close the window (the script ends): `false`.
    fn save_into(&mut self, app: &mut App, ctx: &egui::Context, dir: &Path) -> bool {
        if let Err(e) = std::fs::create_dir_all(dir) {
            eprintln!("cannot create {}: {e}", dir.display());
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            self.step = 99;
            return false;
        }
        app.set_screenshot_dir(dir.to_path_buf());
        true
    }

    fn screenshots(&mut self, app: &mut App, ctx: &egui::Context, dir: &Path) {
        // While the sweep measures, the window repaints only as the sweep asks (its progress),
        // as it would for a user.
        if !app.sweep_busy() {
            ctx.request_repaint();
        }
        // The 3D image finished (refined to its last row) before anything is written.
        if self.frame < 12
            || app.loading()
            || app.gradients_coming()
            || self.frame < self.wait_until
            || app.gradient_histogram_building()
            || (app.view3d_rect().is_some()
                && (app.render_stats().refining.is_some() || app.render_stats().compiling))
            || (app.view3d_rect().is_some()
                && app.render_stats().bricks.is_some_and(|b| !b.settled))
        {
            return;
        }
        match self.step {
            0 => {
                if !self.save_into(app, ctx, dir) {
                    return;
                }
                app.screenshot_named(None, None, "workstation.png");
                let tabs = app.tab_rects().to_vec();
                for &(tab, rect) in &tabs {
                    app.screenshot_named(Some(tab), Some(rect), &format!("{}.png", tab.slug()));
                }
                self.expected = app.screenshots_done() + 1 + tabs.len();
                self.step = 1;
            }
            1 if app.screenshots_done() >= self.expected => {
                app.focus_tab(Tab::Compare);
                app.run_compare();
                self.step = 2;
            }
            2 if !app.compare_busy() => {
                // The time-against-error sweep of every method at the tab's size too.
                app.run_sweep([true, true, true], 256);
                self.step = 5;
            }
            5 if !app.sweep_busy() => {
                // Let the results show for a few frames.
                self.wait_until = self.frame + 6;
                self.step = 3;
            }
            3 => {
                if let Some(r) = app.tab_rect(Tab::Compare) {
                    app.screenshot_named(Some(Tab::Compare), Some(r), "compare.png");
                    self.expected = app.screenshots_done() + 1;
                }
                self.step = 4;
            }
            4 if app.screenshots_done() >= self.expected => {
                for p in app.screenshots_written() {
                    eprintln!("wrote {}", p.display());
                }
                if let Some(csv) = app.sweep_csv() {
                    eprintln!("the compare tab's sweep:\n{csv}");
                }
                if !app.errors().is_empty() {
                    eprintln!("errors shown: {:?}", app.errors());
                }
                ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                self.step = 99;
            }
            _ => {}
        }
    }

    fn bench(
        &mut self,
        app: &mut App,
        ctx: &egui::Context,
        frames: usize,
        out: Option<&PathBuf>,
        target: (u32, u32),
    ) {
        self.in_phase += 1;
        match self.phase {
            Phase::Settle => {
                // Size the window so the 3D image is the target size.
                if let Some(r) = app.view3d_rect() {
                    let ppp = ctx.pixels_per_point();
                    let dw = target.0 as f32 / ppp - r.width();
                    let dh = target.1 as f32 / ppp - r.height();
                    if dw.abs() >= 1.0 || dh.abs() >= 1.0 {
                        if self.in_phase.is_multiple_of(4) {
                            let inner = ctx.content_rect().size();
                            ctx.send_viewport_cmd(egui::ViewportCommand::InnerSize(
                                inner + egui::vec2(dw / 0.66, dh / 0.68),
                            ));
                        }
                        if self.in_phase < 400 {
                            return;
                        }
                    }
                }
                // Thirty frames, the last five with the image finished (its pipelines made, its
                // gradient volume come and drawn with), so the phases time the window, not its
                // first compiles.
                self.finished_frames = if Self::finished(app) {
                    self.finished_frames + 1
                } else {
                    0
                };
                if self.in_phase >= 30
                    && (self.finished_frames >= 5 || self.in_phase >= 30 * frames)
                {
                    app.document_mut().camera.azimuth_deg += self.azimuth_offset;
                    self.next_phase(Phase::Drag);
                }
            }
            Phase::Drag if self.in_phase >= frames => self.next_phase(Phase::Refine),
            Phase::Refine
                if self.refine_ms.len() >= REFINEMENTS || self.in_phase >= 50 * frames =>
            {
                self.next_phase(Phase::Full);
            }
            Phase::Full if self.in_phase >= frames => self.next_phase(Phase::Idle),
            Phase::Idle if self.in_phase >= frames => {
                // Shading off until its image is finished, then on with a gradient volume
                // (freed while off): what the window does while that volume is built.
                let shading = &mut app.document_mut().settings.shading;
                self.shading_before = Some(*shading);
                shading.enabled = false;
                self.next_phase(Phase::Unshade);
            }
            Phase::Unshade
                if (self.in_phase >= 3 && Self::finished(app)) || self.in_phase >= 50 * frames =>
            {
                let shading = &mut app.document_mut().settings.shading;
                shading.enabled = true;
                shading.gradients = crate::render::Gradients::Precomputed;
                let stats = app.render_stats();
                self.shaded = Some((Instant::now(), stats.renders, stats.previews));
                self.next_phase(Phase::Shade);
            }
            Phase::Shade => {
                let Some((t, renders, previews)) = self.shaded else {
                    return;
                };
                let stats = app.render_stats();
                let ms = t.elapsed().as_secs_f64() * 1e3;
                if self.first_shaded_ms.is_none()
                    && (stats.renders > renders || stats.previews > previews)
                {
                    self.first_shaded_ms = Some(ms);
                }
                if self.first_full_ms.is_none() && stats.renders > renders {
                    self.first_full_ms = Some(ms);
                }
                let done = stats.renders > renders && Self::finished(app);
                if done || self.in_phase >= 100 * frames {
                    if done {
                        self.shade_ms = Some((self.first_shaded_ms.unwrap_or(ms), ms));
                    }
                    if let Some(s) = self.shading_before.take() {
                        app.document_mut().settings.shading = s;
                    }
                    self.start_open(app);
                }
            }
            Phase::Open => {
                let Some((id, after)) = self.reopened else {
                    return;
                };
                if app.document().id != id {
                    self.reopened = Some((id, after + 1));
                } else if !app.loading() {
                    self.open_error = Some(format!(
                        "the volume did not open again: {:?}",
                        app.errors().last()
                    ));
                }
                if after + 1 >= frames || self.open_error.is_some() || self.in_phase >= 100 * frames
                {
                    self.phase = Phase::Done;
                    self.report(app, ctx, out);
                    ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                }
            }
            _ => {}
        }
    }

    /// The same volume opened again, as File > Open would: the frames while it is read and
    /// uploaded in the background, and `frames` after it came in.
    fn start_open(&mut self, app: &mut App) {
        let doc = app.document();
        self.reopened = Some((doc.id, 0));
        let source = doc.source.clone();
        app.open(&source);
        self.next_phase(Phase::Open);
    }

    /// Whether the 3D image is finished: refined to its last row, from its gradient volume
    /// where it shades from one.
    fn finished(app: &App) -> bool {
        let s = app.render_stats();
        !app.gradients_coming() && s.refining.is_none() && !s.compiling
    }

    fn next_phase(&mut self, p: Phase) {
        self.phase = p;
        self.in_phase = 0;
    }

    fn report(&self, app: &App, ctx: &egui::Context, out: Option<&PathBuf>) {
        let median = |mut v: Vec<f64>| -> f64 {
            if v.is_empty() {
                return f64::NAN;
            }
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        // The nearest-rank percentile.
        let pct = |mut v: Vec<f64>, p: usize| -> f64 {
            if v.is_empty() {
                return f64::NAN;
            }
            v.sort_by(f64::total_cmp);
            v[(v.len() * p).div_ceil(100).clamp(1, v.len()) - 1]
        };
        let rect = app.view3d_rect().unwrap_or(egui::Rect::NOTHING);
        if let Some(a) = app.adapter() {
            println!("adapter {a}");
        }
        let ppp = ctx.pixels_per_point();
        let window = ctx.content_rect().size() * ppp;
        println!(
            "window {:.0}×{:.0} px; 3D view {:.0}×{:.0} px; volume {}; method {}; azimuth offset {:.6}°",
            window.x,
            window.y,
            rect.width() * ppp,
            rect.height() * ppp,
            app.document().volume.name,
            app.document().method.label(),
            self.azimuth_offset
        );
        println!(
            "| phase | frames | median frame ms | p90 frame ms | p99 frame ms | max frame ms | median ms building the UI | 3D images | median 3D render ms | 3D image |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|");
        let mut one_shot = f64::NAN;
        for phase in [
            Phase::Drag,
            Phase::Refine,
            Phase::Full,
            Phase::Idle,
            Phase::Shade,
            Phase::Open,
        ] {
            // The first two frames of a phase still carry the previous one (not so opening:
            // its first frame asks for the volume, and every frame after is the load's).
            // Nor turning shading on: its first frame is the one that turns it on.
            let skip = if matches!(phase, Phase::Open | Phase::Shade) {
                0
            } else {
                2
            };
            let s: Vec<&Sample> = self
                .samples
                .iter()
                .filter(|s| s.phase == phase)
                .skip(skip)
                .collect();
            let frame: Vec<f64> = s.iter().map(|x| x.frame_ms).collect();
            let ui_ms: Vec<f64> = s.iter().map(|x| x.ui_ms).collect();
            let render: Vec<f64> = s.iter().filter_map(|x| x.render_ms).collect();
            let size = s
                .iter()
                .rev()
                .find(|x| x.render_ms.is_some())
                .map_or_else(|| "—".to_string(), |x| format!("{}×{}", x.size.0, x.size.1));
            let max = frame.iter().copied().fold(f64::NAN, f64::max);
            if phase == Phase::Full {
                one_shot = median(render.clone());
            }
            println!(
                "| {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {} | {:.1} | {size} |",
                phase.name(),
                frame.len(),
                median(frame.clone()),
                pct(frame.clone(), 90),
                pct(frame, 99),
                max,
                median(ui_ms),
                render.len(),
                median(render),
            );
        }
        let refine = median(self.refine_ms.clone());
        let lo = self.refine_ms.iter().copied().fold(f64::NAN, f64::min);
        let hi = self.refine_ms.iter().copied().fold(f64::NAN, f64::max);
        println!(
            "refined images: {}; from the camera's turn to the finished image {refine:.1} ms median ({lo:.1}–{hi:.1}); the one-shot rendering {one_shot:.1} ms; ratio {:.2}",
            self.refine_ms.len(),
            refine / one_shot
        );
        match self.shade_ms {
            Some((first, done)) => println!(
                "shading turned on: the first new image {first:.1} ms after, the first finished image {:.1} ms after, the finished image from the gradient volume {done:.1} ms after",
                self.first_full_ms.unwrap_or(done)
            ),
            None => {
                println!("shading turned on: the image from the gradient volume did not finish")
            }
        }
        let stats = app.render_stats();
        println!(
            "bands: {}, {} of them timed by GPU timestamps (the rest by the wall clock); the last refining frame's bands allowed {:.1} ms",
            stats.bands, stats.gpu_timed_bands, stats.band_budget_ms
        );
        println!(
            "volumes uploaded on the window's thread: {}{}",
            stats.window_uploads,
            self.open_error
                .as_ref()
                .map_or_else(String::new, |e| format!("; {e}"))
        );
        if let Some(path) = out {
            let mut csv = String::from("phase,frame_ms,ui_ms,render_ms,width,height\n");
            for s in &self.samples {
                csv += &format!(
                    "{},{:.3},{:.3},{},{},{}\n",
                    s.phase.name(),
                    s.frame_ms,
                    s.ui_ms,
                    s.render_ms.map_or_else(String::new, |r| format!("{r:.3}")),
                    s.size.0,
                    s.size.1
                );
            }
            if let Err(e) = crate::volume::io::write_atomic(path, |w| w.write_all(csv.as_bytes())) {
                eprintln!("cannot write {}: {e}", path.display());
            }
        }
    }
}
