//! The 3D view: the rendering (through the shared GPU state), orbit / zoom / pan, camera
//! presets, the render controls, and the crosshair planes drawn over the image.

use eframe::{egui, egui_wgpu};

use super::context::TabContext;
use super::scene::{Request3d, ViewCallback, ViewKind};
use super::tab::{Tab, slot};
use crate::camera::{OrbitCamera, ViewPreset};
use crate::gpu::scene::RenderRequest;
use crate::inspect::{self, Axis};
use crate::method::{Method, Quality};
use crate::render::{BlendMode, Gradients, Integration, SampleAt, Sampling};

/// Colours of the three crosshair planes (axial, coronal, sagittal), also used for the lines
/// in the slice views.
pub const PLANE_COLOURS: [egui::Color32; 3] = [
    egui::Color32::from_rgb(80, 160, 255),
    egui::Color32::from_rgb(90, 220, 110),
    egui::Color32::from_rgb(255, 120, 90),
];

/// What a frame should take while dragging; the coarse resolution adapts to it.
const FRAME_TARGET_MS: f64 = 45.0;
/// Bounds on what the coarse rendering may take of it: at least 12 ms even when the window's
/// own frame leaves nothing (a 3D view's share of a dragging frame stays well within 25 ms).
const MIN_BUDGET_MS: f64 = 12.0;
const MAX_BUDGET_MS: f64 = 30.0;
/// The coarsest resolution while dragging, as a fraction of the view's (32² of a 512² view,
/// for scenes whose rays are dear: an iso value in an MRI's noise).
const MIN_COARSE_SCALE: f32 = 0.0625;
/// How often a view whose bricks are still streaming looks for arrivals (ms).
const BRICK_POLL_MS: u64 = 40;
/// How often a view waiting for a pipeline made beside the window looks whether it is (ms;
/// the thread that makes it asks for a frame when it has, this is the fallback).
const COMPILE_POLL_MS: u64 = 250;

/// Degrees of orbit per point dragged.
const ORBIT_DEG_PER_POINT: f64 = 0.4;

/// The 3D view's own state.
#[derive(Debug, Clone)]
pub struct View3d {
    /// The image's area in the last frame (points).
    pub rect: Option<egui::Rect>,
    /// Resolution of coarse renderings as a fraction of the view's (adapts to a time budget).
    coarse_scale: f32,
    /// The size of the last coarse rendering asked for.
    last_coarse: Option<(u32, u32)>,
    /// What the view asked for in its last frame.
    pub last_request: Option<Request3d>,
    /// Show the crosshair planes.
    pub show_planes: bool,
}

impl Default for View3d {
    fn default() -> Self {
        Self {
            rect: None,
            // Until an image's cost is known, start small and grow (at most 1.3× a frame).
            coarse_scale: 0.125,
            last_coarse: None,
            last_request: None,
            show_planes: true,
        }
    }
}

impl View3d {
    pub fn ui(&mut self, ui: &mut egui::Ui, cx: &mut TabContext<'_>) {
        let top = ui.max_rect();
        self.toolbar(ui, cx, top);
        let (rect, response) =
            ui.allocate_exact_size(ui.available_size(), egui::Sense::click_and_drag());
        self.rect = Some(rect);
        if rect.width() < 2.0 || rect.height() < 2.0 {
            return;
        }
        Self::navigate(ui, &response, rect, cx);
        let coarse = self.request(ui, rect, cx);
        if self.show_planes {
            draw_planes(cx.doc, ui.painter_at(rect), rect);
        }
        if !cx.doc.settings.crop.is_full() {
            draw_crop_box(cx.doc, &ui.painter_at(rect), rect);
        }
        if !cx.doc.settings.clip.is_empty() {
            draw_clip_faces(cx.doc, &ui.painter_at(rect), rect);
        }
        draw_orientation_marker(cx.doc, &ui.painter_at(rect), rect);
        let stats = cx.render_stats();
        let refining = stats.refining.filter(|_| !coarse);
        if let Some((done, rows)) = refining {
            // A thin bar along the bottom edge: the fraction of rows refined.
            let f = done as f32 / rows.max(1) as f32;
            let bar = egui::Rect::from_min_max(
                rect.left_bottom() - egui::vec2(0.0, 3.0),
                egui::pos2(rect.left() + rect.width() * f, rect.bottom()),
            );
            ui.painter_at(rect)
                .rect_filled(bar, 0.0, egui::Color32::from_rgb(90, 170, 255));
        }
        let state = match refining {
            _ if stats.compiling => " (compiling shaders)".to_string(),
            _ if coarse => " (coarse)".to_string(),
            Some((done, rows)) => format!(
                " (refining {:.0} %)",
                100.0 * f64::from(done) / f64::from(rows.max(1))
            ),
            None => String::new(),
        };
        let bricks = stats.bricks.map_or_else(String::new, |b| {
            let mut t = format!("  bricks {}/{}", b.resident, b.wanted);
            if b.failed > 0 {
                t += &format!(", {} unreadable", b.failed);
            }
            if b.over_budget > 0 {
                t += &format!(", {} over the budget", b.over_budget);
            }
            if b.step_factor > 1.0 {
                t += &format!(", at 1/{:.0} resolution", b.step_factor);
            }
            t
        });
        ui.painter_at(rect).text(
            rect.left_bottom() + egui::vec2(6.0, -6.0),
            egui::Align2::LEFT_BOTTOM,
            format!(
                "{}{state}  {}×{}  {:.1} ms{bricks}",
                cx.doc.method.label(),
                stats.last_size.0,
                stats.last_size.1,
                stats.last_ms
            ),
            egui::FontId::monospace(12.0),
            egui::Color32::from_gray(200),
        );
    }

    /// Orbit, pan, zoom and reset from the pointer.
    fn navigate(
        ui: &egui::Ui,
        response: &egui::Response,
        rect: egui::Rect,
        cx: &mut TabContext<'_>,
    ) {
        let radius = crate::render::BoxGeometry::of(&cx.doc.volume).radius();
        let cam = &mut cx.doc.camera;
        let pan = response.dragged_by(egui::PointerButton::Secondary)
            || response.dragged_by(egui::PointerButton::Middle)
            || (response.dragged_by(egui::PointerButton::Primary)
                && ui.input(|i| i.modifiers.shift));
        let d = response.drag_delta();
        if response.dragged() && d != egui::Vec2::ZERO {
            if pan {
                let f = cam.frame(radius, 1, 1);
                let per_point =
                    2.0 * cam.distance * radius * (cam.fov_y_deg.to_radians() * 0.5).tan()
                        / f64::from(rect.height());
                let (r, u) = (f.right.normalize(), f.up.normalize());
                let mut t = glam::DVec3::from_array(cam.target);
                t -= r * f64::from(d.x) * per_point;
                t += u * f64::from(d.y) * per_point;
                cam.target = t.to_array();
            } else {
                cam.azimuth_deg -= f64::from(d.x) * ORBIT_DEG_PER_POINT;
                cam.azimuth_deg = (cam.azimuth_deg + 180.0).rem_euclid(360.0) - 180.0;
                cam.elevation_deg =
                    (cam.elevation_deg + f64::from(d.y) * ORBIT_DEG_PER_POINT).clamp(-89.9, 89.9);
            }
            *cx.interacting = true;
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                cam.distance = (cam.distance * (-f64::from(scroll) * 0.002).exp()).clamp(0.2, 50.0);
                *cx.interacting = true;
            }
        }
        if response.double_clicked() {
            *cam = OrbitCamera {
                azimuth_deg: cam.azimuth_deg,
                elevation_deg: cam.elevation_deg,
                ..OrbitCamera::default()
            };
        }
    }

    /// Ask for the rendering: coarse (a lower resolution and a longer step) while something is
    /// dragged. Whether it is coarse.
    fn request(&mut self, ui: &egui::Ui, rect: egui::Rect, cx: &TabContext<'_>) -> bool {
        let ppp = ui.ctx().pixels_per_point();
        let full = (
            ((rect.width() * ppp).round() as u32).max(1),
            ((rect.height() * ppp).round() as u32).max(1),
        );
        let coarse = *cx.interacting || cx.interacting_last_frame;
        let quality = if coarse {
            // The coarse resolution adapts so the whole frame takes about FRAME_TARGET_MS: the
            // rendering gets what the rest of the last frame left of it.
            let stats = cx.render_stats();
            let last_px = f64::from(stats.last_size.0) * f64::from(stats.last_size.1);
            if stats.last_ms > 0.0 && last_px > 0.0 {
                let rest = (cx.last_frame_ms - stats.last_ms).max(0.0);
                let budget = (FRAME_TARGET_MS - rest).clamp(MIN_BUDGET_MS, MAX_BUDGET_MS);
                if self.last_coarse == Some(stats.last_size) {
                    let k = (budget / stats.last_ms).sqrt().clamp(0.7, 1.3) as f32;
                    self.coarse_scale = (self.coarse_scale * k).clamp(MIN_COARSE_SCALE, 0.5);
                } else {
                    // The first coarse image after another one (a full image, another scene):
                    // sized from that image's cost a pixel (its step is finer, so this errs
                    // small), never larger than the scale learnt so far, so a first drag over
                    // a dear scene does not begin with a frame of hundreds of ms.
                    let full_px = f64::from(full.0) * f64::from(full.1);
                    let fit = (budget * last_px / stats.last_ms / full_px).sqrt() as f32;
                    self.coarse_scale = self.coarse_scale.min(fit).clamp(MIN_COARSE_SCALE, 0.5);
                }
            }
            let q = Quality::Coarse {
                scale: self.coarse_scale,
            };
            self.last_coarse = Some(q.apply(full, cx.doc.settings.step).0);
            q
        } else {
            Quality::Full
        };
        let request = Request3d {
            volume_id: cx.doc.id,
            render: RenderRequest {
                quality,
                ..RenderRequest::new(cx.doc.method, cx.doc.settings.clone(), cx.doc.camera, full)
            },
        };
        // A new full-quality image, or one being refined, needs the frames that come after this
        // one (the window otherwise paints only on input).
        if !coarse
            && (self.last_request.as_ref() != Some(&request)
                || cx.render_stats().refining.is_some())
        {
            ui.ctx().request_repaint();
        }
        // A pipeline being made beside the window: its thread asks for a frame when it is made
        // (and the view looks again now and then).
        if cx.render_stats().compiling {
            ui.ctx()
                .request_repaint_after(std::time::Duration::from_millis(COMPILE_POLL_MS));
        }
        // Bricks still streaming in: look for arrivals again soon (each frame uploads what
        // has come and refines the image with it).
        if cx.render_stats().bricks.is_some_and(|b| !b.settled) {
            ui.ctx()
                .request_repaint_after(std::time::Duration::from_millis(BRICK_POLL_MS));
        }
        if let Some(gpu) = cx.gpu {
            ui.painter().add(egui_wgpu::Callback::new_paint_callback(
                rect,
                ViewCallback {
                    gpu: gpu.clone(),
                    kind: ViewKind::View3d(Box::new(request.clone())),
                },
            ));
        }
        self.last_request = Some(request);
        coarse
    }

    fn toolbar(&mut self, ui: &mut egui::Ui, cx: &mut TabContext<'_>, tab_rect: egui::Rect) {
        ui.horizontal_wrapped(|ui| {
            let doc = &mut *cx.doc;
            egui::ComboBox::from_id_salt("method")
                .selected_text(doc.method.label())
                .show_ui(ui, |ui| {
                    for m in Method::VOLUME_GPU {
                        ui.selectable_value(&mut doc.method, m, m.label());
                    }
                });
            for (label, preset, tip) in [
                ("A", ViewPreset::Anterior, "anterior"),
                ("P", ViewPreset::Posterior, "posterior"),
                ("L", ViewPreset::Left, "left"),
                ("R", ViewPreset::Right, "right"),
                ("S", ViewPreset::Superior, "superior"),
                ("I", ViewPreset::Inferior, "inferior"),
            ] {
                if ui
                    .small_button(label)
                    .on_hover_text(format!("view from the {tip} side"))
                    .clicked()
                {
                    // The patient's side where the file places the grid in the patient.
                    let (az, el) = preset.patient_angles(doc.volume.patient_axes());
                    doc.camera.azimuth_deg = az;
                    doc.camera.elevation_deg = el;
                }
            }
            ui.separator();
            ui.label("step");
            ui.add(
                egui::DragValue::new(&mut doc.settings.step)
                    .range(0.05..=8.0)
                    .speed(0.01)
                    .suffix(" vx"),
            );
            ui.checkbox(&mut doc.settings.shading.enabled, "shading");
            ui.add_enabled(
                doc.settings.shading.enabled,
                egui::DragValue::new(&mut doc.settings.shading.gradient_step)
                    .range(0.1..=4.0)
                    .speed(0.01)
                    .prefix("h "),
            )
            .on_hover_text("central-difference step for gradients (voxels)");
            ui.add_enabled_ui(doc.settings.shading.enabled, |ui| {
                egui::ComboBox::from_id_salt("gradients")
                    .selected_text(doc.settings.shading.gradients.name())
                    .show_ui(ui, |ui| {
                        for g in Gradients::ALL {
                            ui.selectable_value(&mut doc.settings.shading.gradients, g, g.name());
                        }
                    })
                    .response
                    .on_hover_text(
                        "precomputed: a gradient volume built once (8 bytes a voxel), one sample \
                         a shade; on-the-fly: six samples a shade",
                    );
            });
            egui::ComboBox::from_id_salt("blend")
                .selected_text(blend_name(doc.settings.blend))
                .show_ui(ui, |ui| {
                    for b in [
                        BlendMode::Composite,
                        BlendMode::Maximum,
                        BlendMode::Minimum,
                        BlendMode::Average,
                    ] {
                        ui.selectable_value(&mut doc.settings.blend, b, blend_name(b));
                    }
                });
            egui::ComboBox::from_id_salt("sample at")
                .selected_text(format!("sample at {}", doc.settings.sample_at.name()))
                .show_ui(ui, |ui| {
                    for at in SampleAt::ALL {
                        ui.selectable_value(&mut doc.settings.sample_at, at, at.name());
                    }
                })
                .response
                .on_hover_text(
                    "where each segment between samples is sampled: mid (second order) or start",
                );
            egui::ComboBox::from_id_salt("sampling")
                .selected_text(format!("{} steps", doc.settings.sampling.name()))
                .show_ui(ui, |ui| {
                    for m in Sampling::ALL {
                        ui.selectable_value(&mut doc.settings.sampling, m, m.name());
                    }
                })
                .response
                .on_hover_text(
                    "fixed: every segment one step; adaptive: up to 64 steps where the \
                     classification cannot change by more than half an 8-bit step along the \
                     segment (ray casting, post-classified compositing)",
                );
            egui::ComboBox::from_id_salt("classification")
                .selected_text(format!("{}-classified", doc.settings.integration.name()))
                .show_ui(ui, |ui| {
                    for c in Integration::ALL {
                        ui.selectable_value(&mut doc.settings.integration, c, c.name());
                    }
                })
                .response
                .on_hover_text(
                    "post: each segment classified at its sample; pre: pre-integrated segments, \
                     the value linear between their ends (compositing)",
                );
            ui.checkbox(&mut doc.settings.jitter, "jitter");
            ui.checkbox(&mut doc.settings.early_termination, "early termination");
            crop_menu(ui, doc);
            clip_menu(ui, doc);
            ui.checkbox(&mut doc.camera.orthographic, "orthographic");
            ui.checkbox(&mut self.show_planes, "planes");
            cx.screenshot_button(ui, Tab::View3d, tab_rect);
        });
    }
}

/// The crop box numerically: per volume axis the kept interval as fractions of the box (the
/// slice views' "crop" handles drag the same bounds).
fn crop_menu(ui: &mut egui::Ui, doc: &mut crate::document::Document) {
    let label = if doc.settings.crop.is_full() {
        "crop".to_string()
    } else {
        "crop (on)".to_string()
    };
    ui.menu_button(label, |ui| {
        let dims = doc.volume.dims();
        let crop = &mut doc.settings.crop;
        egui::Grid::new("crop").num_columns(3).show(ui, |ui| {
            for (i, name) in ["x", "y", "z"].iter().enumerate() {
                let gap = 1.0 / dims[i].max(1) as f64;
                ui.label(*name);
                let hi = crop.hi[i];
                ui.add(
                    egui::DragValue::new(&mut crop.lo[i])
                        .range(0.0..=(hi - gap).max(0.0))
                        .speed(0.002)
                        .fixed_decimals(3),
                );
                let lo = crop.lo[i];
                ui.add(
                    egui::DragValue::new(&mut crop.hi[i])
                        .range((lo + gap).min(1.0)..=1.0)
                        .speed(0.002)
                        .fixed_decimals(3),
                );
                ui.end_row();
            }
        });
        ui.label("fractions of each volume axis; the slice views' \"crop\" drags the edges");
        if ui.button("Reset crop").clicked() {
            *crop = crate::render::Crop::FULL;
        }
    })
    .response
    .on_hover_text("the crop box: what lies outside is not rendered");
}

/// Clip planes numerically: each plane's normal and offset (mm from the volume's centre along
/// its axes; kept where n·p ≤ d), flipped or removed; new ones face the camera through the
/// crosshair (the slice views' "clip" adds one at their slice); capping.
fn clip_menu(ui: &mut egui::Ui, doc: &mut crate::document::Document) {
    use crate::render::{ClipPlane, MAX_CLIP_PLANES};
    let count = doc.settings.clip.planes.len();
    let label = if count == 0 {
        "clip".to_string()
    } else {
        format!("clip ({count})")
    };
    let geo = crate::render::BoxGeometry::of(&doc.volume);
    let radius = geo.radius();
    ui.menu_button(label, |ui| {
        let clip = &mut doc.settings.clip;
        let mut remove = None;
        egui::Grid::new("clip").num_columns(6).show(ui, |ui| {
            for (k, p) in clip.planes.iter_mut().enumerate() {
                ui.label(format!("{}", k + 1));
                for c in &mut p.normal {
                    ui.add(
                        egui::DragValue::new(c)
                            .range(-1.0..=1.0)
                            .speed(0.01)
                            .fixed_decimals(2),
                    );
                }
                let len = glam::DVec3::from_array(p.normal).length();
                ui.add(
                    egui::DragValue::new(&mut p.d)
                        .range(-radius * len..=radius * len)
                        .speed(0.5)
                        .prefix("d ")
                        .suffix(" mm"),
                );
                if ui.small_button("flip").clicked() {
                    p.normal = p.normal.map(|c| -c);
                    p.d = -p.d;
                }
                if ui.small_button("remove").clicked() {
                    remove = Some(k);
                }
                // A normal dragged to zero is not a plane: put it back along an axis.
                if p.validate().is_err() {
                    p.normal = [0.0, 0.0, 1.0];
                }
                ui.end_row();
            }
        });
        if let Some(k) = remove {
            clip.planes.remove(k);
        }
        ui.add_enabled_ui(clip.planes.len() < MAX_CLIP_PLANES, |ui| {
            if ui
                .button("Add a plane facing the camera")
                .on_hover_text("through the crosshair; what lies between it and the camera is cut")
                .clicked()
            {
                let frame = doc.camera.frame(radius, 1, 1);
                let v = doc.crosshair;
                let point = (glam::DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64)
                    + glam::DVec3::splat(0.5))
                    * geo.spacing
                    - geo.half;
                clip.planes.push(ClipPlane::through(point, -frame.forward));
            }
        });
        ui.checkbox(&mut clip.cap, "cap the cut faces")
            .on_hover_text(
                "the cut shows the values there through the TF and the innermost iso layer, \
                 shaded with the plane's normal",
            );
        ui.label("n·p ≤ d is kept, p in mm from the volume's centre");
        if ui.button("Remove all").clicked() {
            clip.planes.clear();
        }
    })
    .response
    .on_hover_text("clip planes: what lies beyond them is not rendered");
}

/// The faces the clip planes cut, projected with the view's camera.
fn draw_clip_faces(doc: &crate::document::Document, painter: &egui::Painter, rect: egui::Rect) {
    let v = &doc.volume;
    let s = &doc.settings;
    for poly in inspect::clip_face_outlines(v.dims(), v.spacing(), &s.crop, &s.clip) {
        outline(
            painter,
            &projector(doc, rect),
            &poly,
            egui::Stroke::new(1.0, CLIP_COLOUR),
        );
    }
}

/// The clip planes' colour in every view.
pub const CLIP_COLOUR: egui::Color32 = egui::Color32::from_rgb(80, 220, 230);

/// The crop box's edges, projected with the view's camera.
fn draw_crop_box(doc: &crate::document::Document, painter: &egui::Painter, rect: egui::Rect) {
    let v = &doc.volume;
    let to_screen = projector(doc, rect);
    for [a, b] in inspect::crop_box_edges(v.dims(), v.spacing(), &doc.settings.crop) {
        if let (Some(a), Some(b)) = (to_screen(a), to_screen(b)) {
            painter.line_segment([a, b], egui::Stroke::new(1.0, CROP_COLOUR));
        }
    }
}

/// Render space to the view's screen with its camera (`None` behind the eye).
fn projector(
    doc: &crate::document::Document,
    rect: egui::Rect,
) -> impl Fn(glam::DVec3) -> Option<egui::Pos2> {
    let radius = crate::render::BoxGeometry::of(&doc.volume).radius();
    let (w, h) = (rect.width().max(1.0) as u32, rect.height().max(1.0) as u32);
    let frame = doc.camera.frame(radius, w, h);
    move |p| {
        frame
            .project(p, w, h)
            .map(|[x, y]| rect.min + egui::vec2(x as f32, y as f32))
    }
}

/// A closed polygon's outline, when every corner is in front of the eye.
fn outline(
    painter: &egui::Painter,
    to_screen: &impl Fn(glam::DVec3) -> Option<egui::Pos2>,
    poly: &[glam::DVec3],
    stroke: egui::Stroke,
) {
    let pts: Option<Vec<egui::Pos2>> = poly.iter().map(|&p| to_screen(p)).collect();
    if let Some(mut pts) = pts.filter(|p| p.len() >= 3) {
        pts.push(pts[0]);
        painter.add(egui::Shape::line(pts, stroke));
    }
}

/// The crop box's colour in every view.
pub const CROP_COLOUR: egui::Color32 = egui::Color32::from_rgb(255, 200, 60);

/// The outlines of the three crosshair planes, projected with the view's camera.
fn draw_planes(doc: &crate::document::Document, painter: egui::Painter, rect: egui::Rect) {
    let v = &doc.volume;
    let to_screen = projector(doc, rect);
    for axis in Axis::ALL {
        let poly = inspect::plane_outline(axis, v.dims(), v.spacing(), doc.crosshair);
        let stroke = egui::Stroke::new(1.5, PLANE_COLOURS[slot(axis)]);
        outline(&painter, &to_screen, &poly, stroke);
    }
}

/// The patient's axes in the 3D view's top-right corner (L red, P green, S blue), projected
/// with the camera; a volume in no patient frame shows its voxel axes (x, y, z).
fn draw_orientation_marker(
    doc: &crate::document::Document,
    painter: &egui::Painter,
    rect: egui::Rect,
) {
    let frame = doc.camera.frame(1.0, 100, 100);
    let (right, up) = (frame.right.normalize(), frame.up.normalize());
    let lps = doc.volume.patient_axes().map(|a| a.transpose());
    let centre = egui::pos2(rect.right() - 40.0, rect.top() + 40.0);
    let colours = [
        egui::Color32::from_rgb(235, 90, 80),
        egui::Color32::from_rgb(110, 210, 110),
        egui::Color32::from_rgb(100, 150, 255),
    ];
    let (names, dirs): ([&str; 3], [glam::DVec3; 3]) = match lps {
        // Patient directions L, P, S in render space.
        Some(to_render) => (
            ["L", "P", "S"],
            [
                to_render * glam::DVec3::X,
                to_render * glam::DVec3::Y,
                to_render * glam::DVec3::Z,
            ],
        ),
        None => (
            ["x", "y", "z"],
            [glam::DVec3::X, glam::DVec3::Y, glam::DVec3::Z],
        ),
    };
    for ((name, d), colour) in names.iter().zip(dirs).zip(colours) {
        let tip = centre + egui::vec2(d.dot(right) as f32, -d.dot(up) as f32) * 26.0;
        painter.line_segment([centre, tip], egui::Stroke::new(2.0, colour));
        painter.text(
            tip,
            egui::Align2::CENTER_CENTER,
            *name,
            egui::FontId::proportional(13.0),
            colour,
        );
    }
}

fn blend_name(b: BlendMode) -> &'static str {
    match b {
        BlendMode::Composite => "composite",
        BlendMode::Maximum => "MIP",
        BlendMode::Minimum => "MinIP",
        BlendMode::Average => "average",
    }
}
