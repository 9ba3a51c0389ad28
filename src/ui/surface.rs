//! The window's surface when its configuration is raced: the errors wgpu reports then, and the
//! reconfiguration that mends it.
//!
//! wgpu refuses to configure a surface while another thread submits to the device (a loader's
//! upload, a gradient volume built beside the window): it reports the error and keeps the last
//! configuration. egui has taken the window's new size by then, so the frame it draws next sets
//! a scissor rect the surface's old texture does not contain, and every later frame does the
//! same until the surface is configured again — which egui does only on the next resize or on
//! a change of its surface configuration. [`SurfaceWatch`] tells these errors from every other
//! (which stay fatal, as wgpu's own handler makes them), drops the frames drawn at the wrong
//! size, and has the app change the frame latency for one frame and back, so that egui
//! configures the surface at the window's size again.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use eframe::egui_wgpu;

/// What a wgpu error on the window's device means.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// The surface's configuration was raced: it keeps its old size until configured again.
    Raced,
    /// A frame drawn at the window's size onto the surface's old texture: dropped.
    StaleFrame,
    /// Any other error.
    Fatal,
}

/// Where the surface's configuration stands; shared by the device's error handler and the app.
#[derive(Debug, Default)]
pub struct SurfaceWatch {
    /// A configuration was raced, and the app has not yet had the surface configured again.
    behind: AtomicBool,
    /// The app changed the surface configuration this frame; it restores it the next.
    restoring: AtomicBool,
    /// Configurations raced and errors of frames dropped, so far.
    raced: AtomicU64,
    dropped: AtomicU64,
}

impl SurfaceWatch {
    /// Judge an error and note what it says about the surface.
    pub fn judge(&self, e: &wgpu::Error) -> Verdict {
        let wgpu::Error::Validation { description, .. } = e else {
            return Verdict::Fatal;
        };
        if description.contains("come idle before reconfiguring the Surface") {
            self.behind.store(true, Ordering::SeqCst);
            self.raced.fetch_add(1, Ordering::SeqCst);
            Verdict::Raced
        } else if self.behind.load(Ordering::SeqCst)
            && description.contains("is not contained in the render target")
        {
            self.dropped.fetch_add(1, Ordering::SeqCst);
            Verdict::StaleFrame
        } else {
            Verdict::Fatal
        }
    }

    /// The device's error handler: the surface's own errors told and let pass, every other
    /// error fatal.
    pub fn on_error(&self, e: wgpu::Error) {
        match self.judge(&e) {
            Verdict::Raced => {
                eprintln!("the window's surface is configured again at its next frame: {e}")
            }
            Verdict::StaleFrame => {
                eprintln!("a frame drawn at the window's new size onto its old surface is dropped")
            }
            Verdict::Fatal => panic!("wgpu error: {e}"),
        }
    }

    /// Configurations raced and errors of frames drawn at the wrong size (two a frame: its
    /// pass and its submission), so far.
    pub fn counts(&self) -> (u64, u64) {
        (
            self.raced.load(Ordering::SeqCst),
            self.dropped.load(Ordering::SeqCst),
        )
    }

    /// The surface configuration to ask egui for this frame, given the one the window runs
    /// with (`wanted`): after a raced configuration the frame latency changed (so that egui
    /// configures the surface again, at the window's size), the next frame `wanted` again (a
    /// second configuration); `None` when nothing is to change. The caller requests a
    /// repaint whenever this returns `Some`.
    pub fn config(&self, wanted: egui_wgpu::SurfaceConfig) -> Option<egui_wgpu::SurfaceConfig> {
        if self.restoring.swap(false, Ordering::SeqCst) {
            return Some(wanted);
        }
        if !self.behind.swap(false, Ordering::SeqCst) {
            return None;
        }
        self.restoring.store(true, Ordering::SeqCst);
        let latency = match wanted.desired_maximum_frame_latency {
            Some(1) => 2,
            _ => 1,
        };
        Some(egui_wgpu::SurfaceConfig {
            desired_maximum_frame_latency: Some(latency),
            ..wanted
        })
    }
}

#[cfg(test)]
mod tests {
    use super::{SurfaceWatch, Verdict, egui_wgpu};

    /// An error as wgpu reports it, its description `d`.
    fn validation(d: &str) -> wgpu::Error {
        wgpu::Error::Validation {
            source: Box::new(std::io::Error::other(d.to_string())),
            description: d.to_string(),
        }
    }

    // wgpu-core 30's texts, as the handler gets them.
    const RACED: &str = "In Surface::configure\n    Failed to wait for GPU to come idle before \
                         reconfiguring the Surface";
    const SCISSOR: &str = "In a CommandEncoder, label = 'encoder'\n    In a set_scissor_rect \
                           command\n      Scissor Rect { x: 0, y: 0, w: 794, h: 992 } is not \
                           contained in the render target (794, 924, 1)";
    const OTHER: &str = "In Device::create_texture\n    Dimension X is zero";

    #[test]
    fn only_the_errors_of_a_raced_surface_configuration_are_let_pass() {
        let w = SurfaceWatch::default();
        // A stale frame's scissor error is a defect like any other while the surface is sized.
        assert_eq!(w.judge(&validation(SCISSOR)), Verdict::Fatal);
        assert_eq!(w.judge(&validation(OTHER)), Verdict::Fatal);
        assert_eq!(w.judge(&validation(RACED)), Verdict::Raced);
        w.on_error(validation(RACED));
        assert_eq!(w.judge(&validation(SCISSOR)), Verdict::StaleFrame);
        w.on_error(validation(SCISSOR));
        assert_eq!(w.judge(&validation(OTHER)), Verdict::Fatal);
        assert_eq!(
            w.counts(),
            (2, 2),
            "each raced configuration and dropped frame counted"
        );
        let fatal = std::panic::catch_unwind(|| w.on_error(validation(OTHER)));
        assert!(fatal.is_err(), "every other error stays fatal");
    }

    #[test]
    fn a_raced_configuration_has_the_surface_configured_twice_and_the_config_restored() {
        let w = SurfaceWatch::default();
        let wanted = egui_wgpu::SurfaceConfig {
            present_mode: wgpu::PresentMode::AutoNoVsync,
            desired_maximum_frame_latency: Some(1),
        };
        assert_eq!(w.config(wanted), None, "nothing raced, nothing changes");
        w.judge(&validation(RACED));
        let changed = w.config(wanted).expect("a change after the race");
        assert_ne!(changed, wanted, "egui configures only on a change");
        assert_eq!(changed.present_mode, wanted.present_mode);
        assert_eq!(changed.desired_maximum_frame_latency, Some(2));
        // Mended: the surface's frames are sized again, a stale frame's error fatal again.
        assert_eq!(w.judge(&validation(SCISSOR)), Verdict::Fatal);
        assert_eq!(
            w.config(wanted),
            Some(wanted),
            "the next frame restores the config"
        );
        assert_eq!(w.config(wanted), None);
        // Raced again while restoring: the restore comes first, then another round.
        w.judge(&validation(RACED));
        w.config(wanted);
        w.judge(&validation(RACED));
        assert_eq!(w.config(wanted), Some(wanted));
        assert_ne!(w.config(wanted), Some(wanted));
        assert_eq!(w.config(wanted), Some(wanted));
        assert_eq!(w.config(wanted), None);
        // Any other latency changes to 1.
        let two = egui_wgpu::SurfaceConfig {
            desired_maximum_frame_latency: None,
            ..wanted
        };
        w.judge(&validation(RACED));
        assert_eq!(
            w.config(two).map(|c| c.desired_maximum_frame_latency),
            Some(Some(1))
        );
    }
}
