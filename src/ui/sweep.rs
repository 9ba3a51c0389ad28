//! The compare tab's time-against-error sweep: the chosen methods (and classifications) at
//! steps of 2, 1, ½ and ¼ voxel, at the 3D view's camera, each timed and scored against the f64
//! CPU reference by the code `voxview bench` runs (`crate::bench::run`), on a device of its own
//! in a background thread, with progress and cancel; a plot of time against error (one point a
//! run, one line a method), the table, and the table as CSV.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, channel};
use std::sync::{Arc, Mutex};

use eframe::egui;

use super::context::TabContext;
use crate::bench::{self, Row};
use crate::gpu::GpuContext;
use crate::method::Method;
use crate::render::{Integration, Sampling};

/// The steps swept (voxels).
pub const STEPS: [f64; 4] = [2.0, 1.0, 0.5, 0.25];
/// Timed renders a configuration (after one warm-up); the median is reported.
pub const RUNS: usize = 3;

/// A sweep under way.
struct Job {
    rx: Receiver<Result<Vec<Row>, String>>,
    /// Measurements done, of how many, and what is being measured.
    progress: Arc<Mutex<(usize, usize, String)>>,
    cancel: Arc<AtomicBool>,
}

/// The sweep's state.
pub struct Sweep {
    job: Option<Job>,
    pub rows: Vec<Row>,
    /// The last sweep's error, or a note (cancelled, exported).
    pub note: Option<String>,
    /// Where "Export CSV" writes.
    pub csv_path: String,
}

impl Default for Sweep {
    fn default() -> Self {
        Self {
            job: None,
            rows: Vec::new(),
            note: None,
            csv_path: "sweep.csv".into(),
        }
    }
}

impl Sweep {
    #[must_use]
    pub fn busy(&self) -> bool {
        self.job.is_some()
    }

    /// Start a sweep of `methods` (with both classifications when `both`, else the view's) at
    /// the view's camera and settings, `size`², replacing any sweep under way.
    pub fn start(&mut self, cx: &TabContext<'_>, methods: Vec<Method>, both: bool, size: u32) {
        self.cancel();
        self.note = None;
        if methods.is_empty() {
            self.note = Some("choose at least one method".into());
            return;
        }
        let (tx, rx) = channel();
        let progress = Arc::new(Mutex::new((0, 0, String::from("starting"))));
        let cancel = Arc::new(AtomicBool::new(false));
        let volume = cx.doc.volume.clone();
        let settings = cx.doc.settings.clone();
        let camera = cx.doc.camera;
        let classification = if both {
            vec![Integration::Post, Integration::Pre]
        } else {
            vec![settings.integration]
        };
        // The segments the 3D view draws: the document's where they apply, else fixed ones
        // (`bench::run` runs no configuration whose segments would not be drawn).
        let sampling = if settings.adaptive() || settings.refined() {
            settings.sampling
        } else {
            Sampling::Fixed
        };
        let (p, c) = (progress.clone(), cancel.clone());
        std::thread::spawn(move || {
            let result = GpuContext::headless()
                .map_err(|e| e.to_string())
                .and_then(|ctx| {
                    let job = bench::Job {
                        name: &volume.name,
                        volume: &volume,
                        settings: &settings,
                        camera: &camera,
                    };
                    let axes = bench::Axes {
                        methods: &methods,
                        sample_at: &[settings.sample_at],
                        sampling: &[sampling],
                        classification: &classification,
                        gradients: &[settings.shading.gradients],
                        shading: &[settings.shading.enabled],
                        steps: &STEPS,
                    };
                    let mut report = |done: usize, total: usize, label: &str| {
                        if let Ok(mut g) = p.lock() {
                            *g = (done, total, label.to_string());
                        }
                    };
                    bench::run(&ctx, &job, &axes, (size, size), RUNS, &mut report, &c)
                });
            let _ = tx.send(result);
        });
        self.job = Some(Job {
            rx,
            progress,
            cancel,
        });
    }

    /// Stop the sweep under way (its results so far are dropped).
    pub fn cancel(&mut self) {
        if let Some(j) = self.job.take() {
            j.cancel.store(true, Ordering::Relaxed);
            self.note = Some("sweep cancelled".into());
        }
    }

    /// Collect a finished sweep.
    pub fn poll(&mut self, ctx: &egui::Context) {
        let Some(j) = &self.job else {
            return;
        };
        match j.rx.try_recv() {
            Ok(Ok(rows)) => {
                self.rows = rows;
                self.job = None;
            }
            Ok(Err(e)) => {
                self.note = Some(format!("the sweep failed: {e}"));
                self.job = None;
            }
            Err(std::sync::mpsc::TryRecvError::Empty) => {
                // Twice a second: the window's frames share the processor with the sweep's
                // renders on a software rasterizer, and would slow what it measures.
                ctx.request_repaint_after(std::time::Duration::from_millis(500));
            }
            Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                self.note = Some("the sweep stopped".into());
                self.job = None;
            }
        }
    }

    /// The table as `voxview bench` writes it.
    #[must_use]
    pub fn csv(&self) -> String {
        bench::csv(&self.rows)
    }

    /// Write the table to `path` (atomically).
    pub fn export(&mut self, path: &std::path::Path) -> Result<(), String> {
        let text = self.csv();
        crate::volume::io::write_atomic(path, |w| w.write_all(text.as_bytes()))
            .map_err(|e| format!("cannot write {}: {e}", path.display()))
    }

    /// The sweep's controls, progress, plot and table.
    pub fn ui(
        &mut self,
        ui: &mut egui::Ui,
        cx: &TabContext<'_>,
        methods: &[bool; 3],
        both: bool,
        size: u32,
    ) {
        self.poll(ui.ctx());
        ui.horizontal_wrapped(|ui| {
            let chosen: Vec<Method> = Method::VOLUME_GPU
                .into_iter()
                .zip(methods)
                .filter(|(_, on)| **on)
                .map(|(m, _)| m)
                .collect();
            if ui
                .add_enabled(!self.busy(), egui::Button::new("Sweep steps"))
                .on_hover_text(
                    "each chosen method at steps 2, 1, ½, ¼ voxel: time against error (RMSE \
                     against the CPU reference at ¹⁄₁₆ voxel), in the background",
                )
                .clicked()
            {
                self.start(cx, chosen, both, size);
            }
            if let Some(j) = &self.job {
                let (done, total, label) =
                    j.progress
                        .lock()
                        .map(|g| g.clone())
                        .unwrap_or((0, 0, String::new()));
                let f = done as f32 / total.max(1) as f32;
                ui.add(
                    egui::ProgressBar::new(f)
                        .desired_width(160.0)
                        .text(format!("sweep {done}/{total}")),
                );
                ui.label(label);
                if ui.button("Cancel sweep").clicked() {
                    self.cancel();
                }
            }
            if !self.rows.is_empty() {
                ui.add(egui::TextEdit::singleline(&mut self.csv_path).desired_width(160.0));
                if ui.button("Export CSV").clicked() {
                    let path = PathBuf::from(self.csv_path.trim());
                    self.note = Some(match self.export(&path) {
                        Ok(()) => format!("wrote {}", path.display()),
                        Err(e) => e,
                    });
                }
            }
            if let Some(n) = &self.note {
                ui.label(n);
            }
        });
        if !self.rows.is_empty() {
            ui.horizontal_top(|ui| {
                plot(ui, &self.rows);
                table(ui, &self.rows);
            });
        }
    }
}

/// A series of the plot: one method and classification, its points coarse to fine.
fn series(rows: &[Row]) -> Vec<(String, Vec<&Row>)> {
    let mut out: Vec<(String, Vec<&Row>)> = Vec::new();
    for r in rows {
        let name = format!("{} {}", r.method.name(), r.integration.name());
        match out.iter_mut().find(|(n, _)| *n == name) {
            Some((_, v)) => v.push(r),
            None => out.push((name, vec![r])),
        }
    }
    out
}

/// Time (ms) against RMSE (8-bit steps), both on log axes.
fn plot(ui: &mut egui::Ui, rows: &[Row]) {
    let colours = [
        egui::Color32::from_rgb(90, 160, 255),
        egui::Color32::from_rgb(255, 140, 70),
        egui::Color32::from_rgb(90, 210, 110),
        egui::Color32::from_rgb(220, 100, 220),
        egui::Color32::from_rgb(240, 210, 80),
        egui::Color32::from_rgb(120, 220, 220),
    ];
    let (rect, _) = ui.allocate_exact_size(egui::vec2(380.0, 240.0), egui::Sense::hover());
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 2.0, ui.visuals().extreme_bg_color);
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (r.median_ms, r.error.rmse))
        .filter(|(t, e)| *t > 0.0 && *e > 0.0 && t.is_finite() && e.is_finite())
        .collect();
    if pts.is_empty() {
        return;
    }
    let decades = |lo: f64, hi: f64| {
        (
            lo.log10().floor(),
            hi.log10().ceil().max(lo.log10().floor() + 1.0),
        )
    };
    let (t0, t1) = decades(
        pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min),
        pts.iter().map(|p| p.0).fold(0.0, f64::max),
    );
    let (e0, e1) = decades(
        pts.iter().map(|p| p.1).fold(f64::INFINITY, f64::min),
        pts.iter().map(|p| p.1).fold(0.0, f64::max),
    );
    let inner = egui::Rect::from_min_max(
        rect.min + egui::vec2(44.0, 20.0),
        rect.max - egui::vec2(8.0, 28.0),
    );
    let at = |t: f64, e: f64| {
        let x = (t.log10() - t0) / (t1 - t0);
        let y = (e.log10() - e0) / (e1 - e0);
        egui::pos2(
            inner.left() + inner.width() * x as f32,
            inner.bottom() - inner.height() * y as f32,
        )
    };
    let text = ui.visuals().text_color();
    let grid = ui.visuals().weak_text_color().gamma_multiply(0.4);
    let font = egui::FontId::proportional(11.0);
    for d in t0 as i32..=t1 as i32 {
        let x = at(10f64.powi(d), 10f64.powf(e0)).x;
        painter.line_segment(
            [egui::pos2(x, inner.top()), egui::pos2(x, inner.bottom())],
            (1.0, grid),
        );
        painter.text(
            egui::pos2(x, inner.bottom() + 2.0),
            egui::Align2::CENTER_TOP,
            decade(d),
            font.clone(),
            text,
        );
    }
    for d in e0 as i32..=e1 as i32 {
        let y = at(10f64.powf(t0), 10f64.powi(d)).y;
        painter.line_segment(
            [egui::pos2(inner.left(), y), egui::pos2(inner.right(), y)],
            (1.0, grid),
        );
        painter.text(
            egui::pos2(inner.left() - 4.0, y),
            egui::Align2::RIGHT_CENTER,
            decade(d),
            font.clone(),
            text,
        );
    }
    painter.text(
        egui::pos2(inner.center().x, rect.bottom() - 2.0),
        egui::Align2::CENTER_BOTTOM,
        "median ms",
        font.clone(),
        text,
    );
    painter.text(
        egui::pos2(rect.left() + 2.0, rect.top() + 2.0),
        egui::Align2::LEFT_TOP,
        "RMSE (LSB)",
        font.clone(),
        text,
    );
    for (k, (name, rows)) in series(rows).iter().enumerate() {
        let c = colours[k % colours.len()];
        let line: Vec<egui::Pos2> = rows
            .iter()
            .filter(|r| r.median_ms > 0.0 && r.error.rmse > 0.0)
            .map(|r| at(r.median_ms, r.error.rmse))
            .collect();
        painter.add(egui::Shape::line(line.clone(), (1.5, c)));
        for p in line {
            painter.circle_filled(p, 3.0, c);
        }
        painter.text(
            egui::pos2(inner.right() - 4.0, inner.top() + 4.0 + 13.0 * k as f32),
            egui::Align2::RIGHT_TOP,
            name,
            font.clone(),
            c,
        );
    }
}

/// A decade's tick label: 0.1, 1, 10, 100, 1k, 10k…
fn decade(d: i32) -> String {
    if d >= 3 {
        format!("{}k", 10i64.pow((d - 3) as u32))
    } else {
        format!("{}", 10f64.powi(d))
    }
}

/// The sweep's rows.
fn table(ui: &mut egui::Ui, rows: &[Row]) {
    egui::ScrollArea::vertical()
        .id_salt("sweep-table")
        .max_height(240.0)
        .show(ui, |ui| {
            egui::Grid::new("sweep-grid").striped(true).show(ui, |ui| {
                for h in [
                    "method",
                    "classification",
                    "step",
                    "median ms",
                    "RMSE",
                    "max",
                    "FLIP",
                ] {
                    ui.strong(h);
                }
                ui.end_row();
                for r in rows {
                    ui.label(r.method.label());
                    ui.label(r.integration.name());
                    ui.label(format!("{}", r.step));
                    ui.label(format!("{:.1}", r.median_ms));
                    ui.label(format!("{:.3}", r.error.rmse));
                    ui.label(format!("{:.0}", r.error.max_abs));
                    ui.label(format!("{:.4}", r.error.flip_mean));
                    ui.end_row();
                }
            });
        });
}
