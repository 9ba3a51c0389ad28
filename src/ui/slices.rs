//! The axial, coronal and sagittal views: one slice of the shared volume texture each, through
//! the crosshair. Wheel and keys step through slices, a click moves the crosshair (and so the
//! other two views), right-drag sets window/level, ctrl+wheel zooms, middle-drag pans.

use eframe::{egui, egui_wgpu};

use super::context::TabContext;
use super::scene::{ViewCallback, ViewKind};
use super::tab::{Tab, fmt_value, slot};
use super::view3d::PLANE_COLOURS;
use crate::gpu::slice_view::SliceViewParams;
use crate::inspect::{self, Axis, Framing, Ruler, WindowLevel};

/// Points of wheel movement per slice when the wheel reports points.
const POINTS_PER_SLICE: f32 = 40.0;

/// Where a slice view's image lies in the volume: its axis, the voxel axis normal to the slice,
/// the volume's grid and spacing, the view's size (points).
#[derive(Debug, Clone, Copy)]
struct Place {
    axis: Axis,
    n: usize,
    dims: [usize; 3],
    spacing: glam::DVec3,
    view: [f64; 2],
}

impl Place {
    fn new(axis: Axis, rect: egui::Rect, doc: &crate::document::Document) -> Self {
        Self {
            axis,
            n: axis.normal(),
            dims: doc.volume.dims(),
            spacing: doc.volume.spacing(),
            view: [f64::from(rect.width()), f64::from(rect.height())],
        }
    }

    /// A point relative to the image's top-left corner.
    fn local(&self, rect: egui::Rect, p: egui::Pos2) -> [f64; 2] {
        [f64::from(p.x - rect.min.x), f64::from(p.y - rect.min.y)]
    }
}

/// One slice view's own state.
#[derive(Debug, Clone)]
pub struct SliceView {
    pub axis: Axis,
    /// The image's area in the last frame (points).
    pub rect: Option<egui::Rect>,
    pub framing: Framing,
    /// Nearest-neighbour sampling (off: trilinear).
    pub nearest: bool,
    /// A drag measures instead of moving the crosshair.
    pub measure: bool,
    /// The last measurement.
    pub ruler: Option<Ruler>,
    /// The crop box's edges can be dragged (and are drawn even when nothing is cropped).
    pub crop_edit: bool,
    /// The crop bound being dragged.
    crop_drag: Option<inspect::CropBound>,
}

/// How near (points) to a crop edge a drag must start to move it.
pub const CROP_GRAB: f64 = 8.0;

impl SliceView {
    #[must_use]
    pub fn new(axis: Axis) -> Self {
        Self {
            axis,
            rect: None,
            framing: Framing::default(),
            nearest: false,
            measure: false,
            ruler: None,
            crop_edit: false,
            crop_drag: None,
        }
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, cx: &mut TabContext<'_>) {
        let axis = self.axis;
        let n = axis.normal();
        let dims = cx.doc.volume.dims();
        let spacing = cx.doc.volume.spacing();
        let top = ui.max_rect();
        self.toolbar(ui, cx, top);
        let (rect, response) =
            ui.allocate_exact_size(ui.available_size(), egui::Sense::click_and_drag());
        self.rect = Some(rect);
        if rect.width() < 2.0 || rect.height() < 2.0 {
            return;
        }
        let view = [f64::from(rect.width()), f64::from(rect.height())];
        let local = |p: egui::Pos2| [f64::from(p.x - rect.min.x), f64::from(p.y - rect.min.y)];
        if response.hovered() {
            self.scroll(ui, &response, rect, cx);
        }
        self.pointer(ui, &response, rect, cx);
        let map = self.framing.view_map(axis, dims, spacing, view);
        let flip = inspect::view_flip(&cx.doc.volume, axis, cx.doc.convention);
        let hover = response.hover_pos().and_then(|p| {
            let f = flip.apply(map.to_fraction(local(p)));
            inspect::voxel_at(axis, dims, cx.doc.crosshair[n], f)
        });
        if let Some(v) = hover {
            Self::context_menu(&response, v, cx);
        }
        self.paint(ui, rect, map, cx);
        self.overlay(ui, rect, map, hover, cx);
    }

    /// Wheel and keys step through slices; ctrl+wheel zooms about the pointer.
    fn scroll(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        rect: egui::Rect,
        cx: &mut TabContext<'_>,
    ) {
        let place = Place::new(self.axis, rect, cx.doc);
        let Place {
            axis,
            n,
            dims,
            spacing,
            view,
        } = place;
        let local = |p: egui::Pos2| place.local(rect, p);
        let (events, ctrl) = ui.input(|i| (i.events.clone(), i.modifiers.command));
        let mut steps = 0i64;
        for e in &events {
            if let egui::Event::MouseWheel { unit, delta, .. } = e {
                let lines = match unit {
                    egui::MouseWheelUnit::Line => delta.y,
                    egui::MouseWheelUnit::Point => delta.y / POINTS_PER_SLICE,
                    egui::MouseWheelUnit::Page => delta.y * 10.0,
                };
                if ctrl {
                    if let Some(p) = response.hover_pos() {
                        self.framing.zoom_about(
                            (f64::from(lines) * 0.15).exp(),
                            local(p),
                            axis,
                            dims,
                            spacing,
                            view,
                        );
                    }
                } else {
                    // Wheel up shows the next slice; at least one slice a notch.
                    let l = if lines.abs() < 1.0 {
                        lines.signum()
                    } else {
                        lines.round()
                    };
                    steps += l as i64;
                }
            }
        }
        ui.input(|i| {
            for (key, d) in [
                (egui::Key::ArrowUp, 1),
                (egui::Key::ArrowDown, -1),
                (egui::Key::PageUp, 10),
                (egui::Key::PageDown, -10),
            ] {
                if i.key_pressed(key) {
                    steps += d;
                }
            }
            if i.key_pressed(egui::Key::Home) {
                steps = -(dims[n] as i64);
            }
            if i.key_pressed(egui::Key::End) {
                steps = dims[n] as i64;
            }
        });
        if steps != 0 {
            let k = (cx.doc.crosshair[n] as i64 + steps).clamp(0, dims[n] as i64 - 1);
            cx.doc.crosshair[n] = k as usize;
        }
    }

    /// Click or drag: the crosshair (or a measurement); right-drag: window/level; middle or
    /// shift-drag: pan.
    fn pointer(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        rect: egui::Rect,
        cx: &mut TabContext<'_>,
    ) {
        let place = Place::new(self.axis, rect, cx.doc);
        let Place {
            axis,
            n,
            dims,
            spacing,
            view,
        } = place;
        let local = |p: egui::Pos2| place.local(rect, p);
        let map = self.framing.view_map(axis, dims, spacing, view);
        let shift = ui.input(|i| i.modifiers.shift);
        let flip = inspect::view_flip(&cx.doc.volume, axis, cx.doc.convention);
        // Crop editing: a drag that starts on a crop edge moves that edge.
        if self.crop_edit
            && !shift
            && response.drag_started_by(egui::PointerButton::Primary)
            && let Some(o) = ui.input(|i| i.pointer.press_origin())
        {
            self.crop_drag = nearest_crop_edge(axis, &cx.doc.settings.crop, map, flip, local(o));
        }
        if let Some(bound) = self.crop_drag {
            if response.dragged_by(egui::PointerButton::Primary)
                && let Some(p) = response.interact_pointer_pos()
            {
                let f = flip.apply(map.to_fraction(local(p)));
                inspect::set_crop_bound(&mut cx.doc.settings.crop, axis, bound, f, dims);
            }
            if !response.dragged() {
                self.crop_drag = None;
            }
            return;
        }
        // Click or drag: crosshair.
        let primary = response.dragged_by(egui::PointerButton::Primary)
            || response.clicked_by(egui::PointerButton::Primary);
        let measuring = self.measure;
        if measuring && response.dragged_by(egui::PointerButton::Primary) && !shift {
            if let (Some(o), Some(p)) = (
                ui.input(|i| i.pointer.press_origin()),
                response.interact_pointer_pos(),
            ) {
                self.ruler = Some(Ruler {
                    from: map.to_fraction(local(o)),
                    to: map.to_fraction(local(p)),
                    slice: cx.doc.crosshair[n],
                });
            }
        } else if primary
            && !measuring
            && !shift
            && let Some(p) = response.interact_pointer_pos()
            && let Some(v) = inspect::voxel_at(
                axis,
                dims,
                cx.doc.crosshair[n],
                inspect::view_flip(&cx.doc.volume, axis, cx.doc.convention)
                    .apply(map.to_fraction(local(p))),
            )
        {
            cx.doc.crosshair = v;
        }
        // Right-drag: window/level; middle or shift-drag: pan.
        let d = response.drag_delta();
        if response.dragged_by(egui::PointerButton::Secondary) {
            cx.doc.window.drag(f64::from(d.x), f64::from(d.y));
        }
        if response.dragged_by(egui::PointerButton::Middle)
            || (shift && response.dragged_by(egui::PointerButton::Primary))
        {
            let [w_mm, h_mm] = inspect::slice_size_mm(axis, dims, spacing);
            let f = &mut self.framing;
            f.pan_mm[0] += f64::from(d.x) * map.scale[0] * w_mm;
            f.pan_mm[1] += f64::from(d.y) * map.scale[1] * h_mm;
        }
    }

    /// The crop box's outline (and the edges' handles while editing).
    fn draw_crop(
        &self,
        painter: &egui::Painter,
        rect: egui::Rect,
        map: inspect::ViewMap,
        cx: &TabContext<'_>,
    ) {
        let crop = &cx.doc.settings.crop;
        if !self.crop_edit && crop.is_full() {
            return;
        }
        let flip = inspect::view_flip(&cx.doc.volume, self.axis, cx.doc.convention);
        let [across, down] = inspect::crop_edges(self.axis, crop);
        let corner = |fa: f64, fd: f64| {
            let [x, y] = map.to_pixel(flip.apply([fa, fd]));
            rect.min + egui::vec2(x as f32, y as f32)
        };
        let (a0, a1, d0, d1) = (across[0].0, across[1].0, down[0].0, down[1].0);
        let pts = vec![
            corner(a0, d0),
            corner(a1, d0),
            corner(a1, d1),
            corner(a0, d1),
            corner(a0, d0),
        ];
        let colour = super::view3d::CROP_COLOUR;
        painter.add(egui::Shape::line(pts, egui::Stroke::new(1.5, colour)));
        if self.crop_edit {
            let (am, dm) = (0.5 * (a0 + a1), 0.5 * (d0 + d1));
            for p in [
                corner(a0, dm),
                corner(a1, dm),
                corner(am, d0),
                corner(am, d1),
            ] {
                painter.rect_filled(
                    egui::Rect::from_center_size(p, egui::vec2(7.0, 7.0)),
                    1.0,
                    colour,
                );
            }
        }
    }

    /// Right-click: add a TF control point or an iso layer at the voxel's value.
    fn context_menu(response: &egui::Response, v: [usize; 3], cx: &mut TabContext<'_>) {
        let value = cx.doc.volume.value(v[0], v[1], v[2]);
        response.context_menu(|ui| {
            ui.label(format!("voxel {v:?}: {}", fmt_value(value)));
            if ui.button("Add a TF control point at this value").clicked() {
                cx.add_tf_point(value);
                ui.close();
            }
            if ui
                .add_enabled(
                    cx.doc.settings.layers.len() < crate::transfer::MAX_LAYERS,
                    egui::Button::new("Add an iso-surface layer at this value"),
                )
                .clicked()
            {
                cx.doc.add_iso_layer(value);
                ui.close();
            }
        });
    }

    /// The slice, drawn by the GPU from the shared texture.
    fn paint(&self, ui: &egui::Ui, rect: egui::Rect, map: inspect::ViewMap, cx: &TabContext<'_>) {
        let axis = self.axis;
        let s = slot(axis);
        let n = axis.normal();
        let view = [f64::from(rect.width()), f64::from(rect.height())];
        if let Some(gpu) = cx.gpu {
            let ppp = ui.ctx().pixels_per_point();
            let bg = ui.visuals().extreme_bg_color;
            ui.painter().add(egui_wgpu::Callback::new_paint_callback(
                rect,
                ViewCallback {
                    gpu: gpu.clone(),
                    kind: ViewKind::Slice {
                        volume_id: cx.doc.id,
                        slot: s,
                        size: (
                            ((rect.width() * ppp).round() as u32).max(1),
                            ((rect.height() * ppp).round() as u32).max(1),
                        ),
                        params: SliceViewParams {
                            axis,
                            index: cx.doc.crosshair[n],
                            map,
                            flip: inspect::view_flip(&cx.doc.volume, axis, cx.doc.convention),
                            view_px: view,
                            crosshair: cx.doc.crosshair,
                            window: cx.doc.window,
                            nearest: self.nearest,
                            background: [
                                f32::from(bg.r()) / 255.0,
                                f32::from(bg.g()) / 255.0,
                                f32::from(bg.b()) / 255.0,
                            ],
                        },
                    },
                },
            ));
        }
    }

    /// The crosshair lines, the measurement, the slice index and the readout under the pointer.
    fn overlay(
        &self,
        ui: &egui::Ui,
        rect: egui::Rect,
        map: inspect::ViewMap,
        hover: Option<[usize; 3]>,
        cx: &TabContext<'_>,
    ) {
        let axis = self.axis;
        let s = slot(axis);
        let n = axis.normal();
        let dims = cx.doc.volume.dims();
        let spacing = cx.doc.volume.spacing();
        // Crosshair: the lines of the other two planes.
        let painter = ui.painter_at(rect);
        self.draw_crop(&painter, rect, map, cx);
        let flip = inspect::view_flip(&cx.doc.volume, axis, cx.doc.convention);
        let c = flip.apply(inspect::fraction_of(axis, dims, cx.doc.crosshair));
        let p = map.to_pixel(c);
        let (a, b, _) = axis.plane_axes();
        let colour_of = |voxel_axis: usize| {
            let other = Axis::ALL
                .into_iter()
                .find(|x| x.normal() == voxel_axis)
                .unwrap_or(Axis::Axial);
            PLANE_COLOURS[slot(other)]
        };
        let x = rect.min.x + p[0] as f32;
        let y = rect.min.y + p[1] as f32;
        painter.line_segment(
            [egui::pos2(x, rect.top()), egui::pos2(x, rect.bottom())],
            egui::Stroke::new(1.0, colour_of(a)),
        );
        painter.line_segment(
            [egui::pos2(rect.left(), y), egui::pos2(rect.right(), y)],
            egui::Stroke::new(1.0, colour_of(b)),
        );
        painter.rect_stroke(
            rect.shrink(0.5),
            0.0,
            egui::Stroke::new(1.0, PLANE_COLOURS[s]),
            egui::StrokeKind::Inside,
        );
        // Where each clip plane crosses this slice (over the crosshair, which
        // a plane added at the crosshair runs along).
        for plane in &cx.doc.settings.clip.planes {
            if let Some(ends) =
                inspect::clip_line_in_slice(axis, dims, spacing, cx.doc.crosshair, plane)
            {
                let pts = ends.map(|f| {
                    let [x, y] = map.to_pixel(flip.apply(f));
                    rect.min + egui::vec2(x as f32, y as f32)
                });
                painter.add(egui::Shape::dashed_line(
                    &pts,
                    egui::Stroke::new(2.0, super::view3d::CLIP_COLOUR),
                    6.0,
                    4.0,
                ));
            }
        }
        // The measurement on this slice.
        if let Some(r) = self.ruler
            && r.slice == cx.doc.crosshair[n]
        {
            let a = map.to_pixel(r.from);
            let b = map.to_pixel(r.to);
            let (pa, pb) = (
                rect.min + egui::vec2(a[0] as f32, a[1] as f32),
                rect.min + egui::vec2(b[0] as f32, b[1] as f32),
            );
            let colour = egui::Color32::from_rgb(255, 220, 60);
            painter.line_segment([pa, pb], egui::Stroke::new(1.5, colour));
            painter.circle_filled(pa, 2.5, colour);
            painter.circle_filled(pb, 2.5, colour);
            let mm = inspect::length_mm(axis, dims, spacing, r.from, r.to);
            painter.text(
                pb + egui::vec2(6.0, -6.0),
                egui::Align2::LEFT_BOTTOM,
                format!("{mm:.1} {}", cx.doc.volume.placement().unit.suffix()),
                egui::FontId::monospace(12.0),
                colour,
            );
        }
        // The patient's directions at the edges (where the file places the grid).
        if let Some(l) = inspect::edge_labels(&cx.doc.volume, axis, flip) {
            let big = egui::FontId::proportional(15.0);
            let colour = egui::Color32::from_rgb(120, 220, 255);
            let c = rect.center();
            for (pos, align, text) in [
                (
                    egui::pos2(rect.left() + 6.0, c.y),
                    egui::Align2::LEFT_CENTER,
                    l.left,
                ),
                (
                    egui::pos2(rect.right() - 6.0, c.y),
                    egui::Align2::RIGHT_CENTER,
                    l.right,
                ),
                (
                    egui::pos2(c.x, rect.top() + 4.0),
                    egui::Align2::CENTER_TOP,
                    l.top,
                ),
                (
                    egui::pos2(c.x, rect.bottom() - 20.0),
                    egui::Align2::CENTER_BOTTOM,
                    l.bottom,
                ),
            ] {
                painter.text(pos, align, text, big.clone(), colour);
            }
            if l.oblique {
                painter.text(
                    rect.left_top() + egui::vec2(6.0, 20.0),
                    egui::Align2::LEFT_TOP,
                    "oblique: nearest voxel plane",
                    egui::FontId::monospace(11.0),
                    colour,
                );
            }
        }
        // Slice index, and the readout under the pointer.
        let font = egui::FontId::monospace(12.0);
        painter.text(
            rect.left_top() + egui::vec2(6.0, 4.0),
            egui::Align2::LEFT_TOP,
            format!("{} {} / {}", axis.name(), cx.doc.crosshair[n] + 1, dims[n]),
            font.clone(),
            egui::Color32::from_gray(230),
        );
        let wl = cx.doc.window;
        painter.text(
            rect.right_top() + egui::vec2(-6.0, 4.0),
            egui::Align2::RIGHT_TOP,
            format!("W {} L {}", fmt_value(wl.window), fmt_value(wl.level)),
            font.clone(),
            egui::Color32::from_gray(230),
        );
        // A bricked store's finer level around the crosshair, once its bricks are in.
        if let Some((level, shown)) = cx.render_stats().slice_details[slot(axis)] {
            if !shown {
                ui.ctx()
                    .request_repaint_after(std::time::Duration::from_millis(40));
            }
            painter.text(
                rect.right_top() + egui::vec2(-6.0, 20.0),
                egui::Align2::RIGHT_TOP,
                if shown {
                    format!("level {level} around the crosshair")
                } else {
                    format!("reading level {level}…")
                },
                egui::FontId::monospace(11.0),
                egui::Color32::from_gray(200),
            );
        }
        if let Some(v) = hover {
            let r = inspect::readout(&cx.doc.volume, v);
            let unit = cx.doc.volume.placement().unit.suffix();
            // Patient coordinates (LPS) where the file places the grid in the patient.
            let (frame, pos) = match r.patient {
                Some(p) => ("LPS ", p),
                None => ("", r.world),
            };
            painter.text(
                rect.left_bottom() + egui::vec2(6.0, -4.0),
                egui::Align2::LEFT_BOTTOM,
                format!(
                    "i {} j {} k {}  {frame}({:.1}, {:.1}, {:.1}){unit}  value {}",
                    r.voxel[0],
                    r.voxel[1],
                    r.voxel[2],
                    pos[0],
                    pos[1],
                    pos[2],
                    fmt_value(r.value)
                ),
                font,
                egui::Color32::from_rgb(255, 230, 120),
            );
        }
    }

    fn toolbar(&mut self, ui: &mut egui::Ui, cx: &mut TabContext<'_>, tab_rect: egui::Rect) {
        let axis = self.axis;
        let s = slot(axis);
        let n = axis.normal();
        let dims = cx.doc.volume.dims();
        ui.horizontal_wrapped(|ui| {
            let mut k = cx.doc.crosshair[n] + 1;
            if ui
                .add(
                    egui::DragValue::new(&mut k)
                        .range(1..=dims[n])
                        .prefix("slice "),
                )
                .changed()
            {
                cx.doc.crosshair[n] = k - 1;
            }
            ui.checkbox(&mut self.nearest, "nearest")
                .on_hover_text("nearest-neighbour sampling (off: trilinear)");
            ui.checkbox(&mut self.measure, "ruler")
                .on_hover_text("drag to measure a distance (off: drag moves the crosshair)");
            ui.checkbox(&mut self.crop_edit, "crop")
                .on_hover_text("drag an edge of the crop box (yellow) to cut the volume");
            let full = cx.doc.settings.clip.planes.len() >= crate::render::MAX_CLIP_PLANES;
            if ui
                .add_enabled(!full, egui::Button::new("clip here").small())
                .on_hover_text(
                    "add a clip plane at this slice, cutting away the side towards the 3D \
                     view's camera (the 3D view's \"clip\" menu edits it)",
                )
                .clicked()
            {
                let v = &cx.doc.volume;
                let radius = crate::render::BoxGeometry::of(v).radius();
                let eye = cx.doc.camera.frame(radius, 1, 1).eye;
                let p = inspect::clip_at_slice(axis, dims, v.spacing(), cx.doc.crosshair, eye);
                cx.doc.settings.clip.planes.push(p);
            }
            let ct = inspect::looks_like_ct(&cx.doc.volume);
            egui::ComboBox::from_id_salt(("wl", s))
                .selected_text("W/L")
                .show_ui(ui, |ui| {
                    if ct {
                        for (name, w, l) in inspect::CT_WINDOWS {
                            if ui.button(format!("{name} (W {w} L {l})")).clicked() {
                                cx.doc.window = WindowLevel {
                                    window: w,
                                    level: l,
                                };
                            }
                        }
                    }
                    if ui.button("Auto (1–99 %)").clicked() {
                        cx.doc.window = WindowLevel::auto(cx.doc.volume.histogram());
                    }
                    if ui.button("Full range").clicked() {
                        cx.doc.window = WindowLevel::full(cx.doc.volume.range());
                    }
                });
            if ui
                .small_button("fit")
                .on_hover_text("reset zoom and pan")
                .clicked()
            {
                self.framing = Framing::default();
            }
            cx.screenshot_button(ui, Tab::Slice(axis), tab_rect);
        });
    }
}

/// The crop edge within [`CROP_GRAB`] points of view pixel `p`, the nearest one.
fn nearest_crop_edge(
    axis: Axis,
    crop: &crate::render::Crop,
    map: inspect::ViewMap,
    flip: inspect::ViewFlip,
    p: [f64; 2],
) -> Option<inspect::CropBound> {
    let [across, down] = inspect::crop_edges(axis, crop);
    let mut best: Option<(f64, inspect::CropBound)> = None;
    let mut consider = |d: f64, bound| {
        if d <= CROP_GRAB && best.is_none_or(|(b, _)| d < b) {
            best = Some((d, bound));
        }
    };
    for (f, bound) in across {
        let x = map.to_pixel(flip.apply([f, 0.5]))[0];
        consider((x - p[0]).abs(), bound);
    }
    for (f, bound) in down {
        let y = map.to_pixel(flip.apply([0.5, f]))[1];
        consider((y - p[1]).abs(), bound);
    }
    best.map(|(_, b)| b)
}
