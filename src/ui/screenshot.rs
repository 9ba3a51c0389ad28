//! Screenshots of the window or of one view as PNG files that carry the render state: the
//! view's whole state as preset TOML in an iTXt chunk ([`STATE_KEY`]); that text saved as a
//! `.toml` file is the preset that reproduces the view.

use std::path::PathBuf;
use std::sync::mpsc::{Receiver, Sender, channel};

use eframe::egui;

use super::tab::{Status, Tab};
use crate::document::Document;

/// The PNG text keyword holding the preset TOML.
pub const STATE_KEY: &str = "voxview-state";
/// The PNG text keyword naming the view.
pub const VIEW_KEY: &str = "voxview-view";

struct Meta {
    tab: Option<Tab>,
    /// The area to keep, in points (the whole window when `None`).
    rect: Option<egui::Rect>,
    path: PathBuf,
}

/// Screenshot requests and their results.
pub struct Shots {
    pub dir: PathBuf,
    tx: Sender<(Meta, std::sync::Arc<egui::ColorImage>)>,
    rx: Receiver<(Meta, std::sync::Arc<egui::ColorImage>)>,
    /// Screenshots written (or failed) so far.
    pub done: usize,
    /// Paths written, in order.
    pub written: Vec<PathBuf>,
}

impl Shots {
    #[must_use]
    pub fn new(dir: PathBuf) -> Self {
        let (tx, rx) = channel();
        Self {
            dir,
            tx,
            rx,
            done: 0,
            written: Vec::new(),
        }
    }

    /// Ask for a screenshot of `rect` (the whole window when `None`), named after the tab and
    /// the time.
    pub fn request(&self, ctx: &egui::Context, tab: Option<Tab>, rect: Option<egui::Rect>) {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let name = format!("voxview-{}-{secs}.png", tab.map_or("window", Tab::slug));
        self.request_named(ctx, tab, rect, &name);
    }

    /// Ask for a screenshot written to `file_name` in the screenshot folder.
    pub fn request_named(
        &self,
        ctx: &egui::Context,
        tab: Option<Tab>,
        rect: Option<egui::Rect>,
        file_name: &str,
    ) {
        let meta = Meta {
            tab,
            rect,
            path: self.dir.join(file_name),
        };
        let tx = self.tx.clone();
        let c = ctx.clone();
        ctx.request_screenshot(move |image| {
            let _ = tx.send((meta, image));
            c.request_repaint();
        });
    }

    /// Write the screenshots that arrived; a status message for the last one.
    pub fn poll(&mut self, ctx: &egui::Context, doc: &Document) -> Option<Status> {
        let mut status = None;
        while let Ok((meta, image)) = self.rx.try_recv() {
            self.done += 1;
            let ppp = ctx.pixels_per_point();
            let (w, h) = (image.size[0], image.size[1]);
            let (x0, y0, x1, y1) = match meta.rect {
                None => (0, 0, w, h),
                Some(r) => {
                    let px = |v: f32, max: usize| ((v * ppp).round().max(0.0) as usize).min(max);
                    (
                        px(r.left(), w),
                        px(r.top(), h),
                        px(r.right(), w),
                        px(r.bottom(), h),
                    )
                }
            };
            if x1 <= x0 || y1 <= y0 {
                status = Some(Status {
                    text: "screenshot: the view has no area".into(),
                    error: true,
                });
                continue;
            }
            let mut rgba = Vec::with_capacity((x1 - x0) * (y1 - y0) * 4);
            for y in y0..y1 {
                for c in &image.pixels[y * w + x0..y * w + x1] {
                    rgba.extend_from_slice(&c.to_srgba_unmultiplied());
                }
            }
            let name = meta.tab.map_or("window", Tab::title);
            let state = toml::to_string(&doc.to_preset(name)).unwrap_or_default();
            let software = format!("voxview {}", env!("CARGO_PKG_VERSION"));
            let result = crate::metrics::write_png_with_text(
                &meta.path,
                (x1 - x0) as u32,
                (y1 - y0) as u32,
                &rgba,
                &[
                    (STATE_KEY, &state),
                    (VIEW_KEY, name),
                    ("Software", &software),
                ],
            );
            status = Some(match result {
                Ok(()) => {
                    self.written.push(meta.path.clone());
                    Status {
                        text: format!("screenshot saved: {}", meta.path.display()),
                        error: false,
                    }
                }
                Err(e) => Status {
                    text: format!("screenshot not saved: {e}"),
                    error: true,
                },
            });
        }
        status
    }
}
