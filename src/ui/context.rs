//! What every tab's `ui` gets: [`TabContext`], the document and the services the app shares.
//! A tab is a struct holding its own state with one `ui(&mut self, ui, &mut TabContext)` entry;
//! the app builds the context each frame from its own fields and hands it to the tab drawn.

use eframe::egui;

use super::scene::{self, RenderStats, SharedGpu};
use super::screenshot::Shots;
use super::tab::{Status, Tab, fmt_value};
use crate::document::Document;

/// The document and the app's shared services, for one tab's frame.
pub struct TabContext<'a> {
    pub doc: &'a mut Document,
    /// The GPU state shared by every view (none without eframe's wgpu renderer).
    pub gpu: Option<&'a SharedGpu>,
    pub shots: &'a Shots,
    pub status: &'a mut Status,
    /// The TF editor's selected control point (other tabs add and select points).
    pub tf_selected: &'a mut Option<usize>,
    /// Set by a tab when an interaction changes the 3D image this frame (coarse rendering).
    pub interacting: &'a mut bool,
    /// Whether the last frame was interacting.
    pub interacting_last_frame: bool,
    /// How long the last frame took (ms).
    pub last_frame_ms: f64,
}

impl TabContext<'_> {
    /// The 3D renderer's counters.
    #[must_use]
    pub fn render_stats(&self) -> RenderStats {
        scene::stats(self.gpu)
    }

    /// A "PNG" button that takes a screenshot of `tab` drawn at `rect`.
    pub fn screenshot_button(&self, ui: &mut egui::Ui, tab: Tab, rect: egui::Rect) {
        if ui
            .small_button("PNG")
            .on_hover_text("screenshot of this view")
            .clicked()
        {
            self.shots.request(ui.ctx(), Some(tab), Some(rect));
        }
    }

    /// Add a TF control point at `value` and select it, or say why not.
    pub fn add_tf_point(&mut self, value: f64) {
        match self.doc.add_tf_point(value) {
            Ok(i) => {
                *self.tf_selected = Some(i);
                *self.status = Status {
                    text: format!("control point added at {}", fmt_value(value)),
                    error: false,
                };
            }
            Err(e) => {
                *self.status = Status {
                    text: e,
                    error: true,
                };
            }
        }
    }
}
