//! The workstation: an eframe window (wgpu renderer) with an egui_dock layout of a 3D view,
//! axial, coronal and sagittal slice views, the transfer-function editor and a compare tab, all
//! drawing from one volume texture. This is the only module that uses egui.
//!
//! | file | what |
//! |---|---|
//! | `app.rs` | the app: the document, the tabs, menus, dock layout, status bar, presets, loading |
//! | `launch.rs` | how the workstation starts (`Launch`) and what a script does (`Automation`) |
//! | `tab.rs` | the dock's tabs, the status message, formatting, the frame around a GPU view |
//! | `context.rs` | `TabContext`: the document and shared services each tab's `ui` gets |
//! | `scene.rs` | the shared GPU state and the `egui_wgpu` paint callbacks |
//! | `view3d.rs` | `View3d`: orbit/zoom/pan, camera presets, render controls, crosshair planes |
//! | `slices.rs` | `SliceView`: scrolling, window/level, zoom/pan, ruler, readout, crosshair |
//! | `tf_editor.rs` | `TfEditor`: the histogram-backed TF and iso-layer editor |
//! | `tf2d_editor.rs` | `Tf2dEditor`: the 2D TF's widgets over the value × gradient histogram |
//! | `compare.rs` | `Compare`: methods side by side with frame times, RMSE and difference images |
//! | `files.rs` | opening files: dialogs, the raw-layout dialog, recent files, background loading |
//! | `surface.rs` | `SurfaceWatch`: the window's surface when its configuration is raced (its errors let pass, a reconfiguration) |
//! | `screenshot.rs` | PNG screenshots of any view with the render state in a text chunk |
//! | `automation.rs` | `Scripted`: the app driven by a script through its public interface (screenshots of every tab, the UI frame-time benchmark) |

mod app;
mod automation;
mod compare;
mod context;
mod files;
mod launch;
mod scene;
mod screenshot;
mod session;
mod slices;
mod surface;
mod sweep;
mod tab;
mod tf2d_editor;
mod tf_editor;
mod view3d;

use std::sync::Arc;

pub use app::{App, Document};
pub use launch::{Automation, BUILT_IN, Launch};
pub use scene::RenderStats;
pub use screenshot::STATE_KEY;
pub use session::{SESSION_VERSION, default_path as default_session_path};
pub use slices::SliceView;
pub use tab::Tab;
pub use view3d::{CLIP_COLOUR, CROP_COLOUR, View3d};

use eframe::egui_wgpu;

/// The wgpu setup of the workstation: the adapter wgpu's environment picks, with the features
/// and limits the renderer uses when the adapter has them (16-bit normalized and filterable
/// float textures, the adapter's own 3D texture limit).
#[must_use]
pub fn wgpu_setup() -> egui_wgpu::WgpuSetup {
    let mut setup = egui_wgpu::WgpuSetupCreateNew::without_display_handle();
    setup.device_descriptor = Arc::new(|adapter: &wgpu::Adapter| wgpu::DeviceDescriptor {
        label: Some("voxview"),
        required_features: adapter.features() & crate::gpu::wanted_features(),
        required_limits: adapter.limits(),
        ..Default::default()
    });
    egui_wgpu::WgpuSetup::CreateNew(setup)
}

/// Open the workstation window and run until it is closed.
pub fn run(launch: Launch) -> anyhow::Result<()> {
    let bench = matches!(launch.automation, Some(Automation::Bench { .. }));
    let script = launch.automation.clone();
    let size = launch.window_size.unwrap_or([1600.0, 1000.0]);
    let options = eframe::NativeOptions {
        viewport: eframe::egui::ViewportBuilder::default()
            .with_title("voxview")
            .with_inner_size(size)
            .with_drag_and_drop(true),
        renderer: eframe::Renderer::Wgpu,
        // The views show rendered values as they are; egui's dithering would add noise to them
        // (and costs a hash per pixel on a software rasterizer).
        dithering: false,
        wgpu_options: egui_wgpu::WgpuConfiguration {
            wgpu_setup: wgpu_setup(),
            // The benchmark measures frames, not the display's refresh.
            surface: egui_wgpu::SurfaceConfig {
                present_mode: if bench {
                    wgpu::PresentMode::AutoNoVsync
                } else {
                    wgpu::PresentMode::AutoVsync
                },
                ..egui_wgpu::SurfaceConfig::LOW_LATENCY
            },
            ..Default::default()
        },
        ..Default::default()
    };
    eframe::run_native(
        "voxview",
        options,
        Box::new(move |cc| {
            let app = App::new(cc, launch);
            Ok(match script {
                Some(kind) => Box::new(automation::Scripted::new(app, kind)),
                None => Box::new(app) as Box<dyn eframe::App>,
            })
        }),
    )
    .map_err(|e| anyhow::anyhow!("cannot open the workstation window: {e}"))
}
