//! Scripted runs of the real window: screenshots of the whole window and of every tab (for the
//! documentation, under Xvfb), and the UI frame-time benchmark (every tab visible, the 3D image
//! sized to 512², while dragging and at full quality). [`Scripted`] wraps the app and drives it
//! through its public interface, as a user's inputs would.

use std::path::PathBuf;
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
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Settle,
    Drag,
    Full,
    Idle,
    Done,
}

impl Phase {
    fn name(self) -> &'static str {
        match self {
            Self::Settle => "settle",
            Self::Drag => "dragging (coarse)",
            Self::Full => "full quality",
            Self::Idle => "idle (nothing changed)",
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
                Phase::Full => {
                    app.document_mut().camera.azimuth_deg += 1.5;
                    app.set_dragging(false);
                }
                _ => app.set_dragging(false),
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
        }
    }

    fn screenshots(&mut self, app: &mut App, ctx: &egui::Context, dir: &std::path::Path) {
        ctx.request_repaint();
        if self.frame < 12 || app.loading() || self.frame < self.wait_until {
            return;
        }
        match self.step {
            0 => {
                if let Err(e) = std::fs::create_dir_all(dir) {
                    eprintln!("cannot create {}: {e}", dir.display());
                    ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                    self.step = 99;
                    return;
                }
                app.set_screenshot_dir(dir.to_path_buf());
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
                if self.in_phase >= 30 {
                    self.next_phase(Phase::Drag);
                }
            }
            Phase::Drag if self.in_phase >= frames => self.next_phase(Phase::Full),
            Phase::Full if self.in_phase >= frames => self.next_phase(Phase::Idle),
            Phase::Idle if self.in_phase >= frames => {
                self.phase = Phase::Done;
                self.report(app, ctx, out);
                ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            }
            _ => {}
        }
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
        let p90 = |mut v: Vec<f64>| -> f64 {
            if v.is_empty() {
                return f64::NAN;
            }
            v.sort_by(f64::total_cmp);
            v[(v.len() * 9 / 10).min(v.len() - 1)]
        };
        let rect = app.view3d_rect().unwrap_or(egui::Rect::NOTHING);
        if let Some(a) = app.adapter() {
            println!("adapter {a}");
        }
        let ppp = ctx.pixels_per_point();
        let window = ctx.content_rect().size() * ppp;
        println!(
            "window {:.0}×{:.0} px; 3D view {:.0}×{:.0} px; volume {}; method {}",
            window.x,
            window.y,
            rect.width() * ppp,
            rect.height() * ppp,
            app.document().volume.name,
            app.document().method.label()
        );
        println!(
            "| phase | frames | median frame ms | p90 frame ms | median ms building the UI | 3D renders | median 3D render ms | 3D image |"
        );
        println!("|---|---|---|---|---|---|---|---|");
        for phase in [Phase::Drag, Phase::Full, Phase::Idle] {
            // The first two frames of a phase still carry the previous one.
            let s: Vec<&Sample> = self
                .samples
                .iter()
                .filter(|s| s.phase == phase)
                .skip(2)
                .collect();
            let frame: Vec<f64> = s.iter().map(|x| x.frame_ms).collect();
            let ui_ms: Vec<f64> = s.iter().map(|x| x.ui_ms).collect();
            let render: Vec<f64> = s.iter().filter_map(|x| x.render_ms).collect();
            let size = s
                .iter()
                .rev()
                .find(|x| x.render_ms.is_some())
                .map_or_else(|| "—".to_string(), |x| format!("{}×{}", x.size.0, x.size.1));
            println!(
                "| {} | {} | {:.1} | {:.1} | {:.1} | {} | {:.1} | {size} |",
                phase.name(),
                frame.len(),
                median(frame.clone()),
                p90(frame),
                median(ui_ms),
                render.len(),
                median(render),
            );
        }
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
