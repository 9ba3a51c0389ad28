//! The axial, coronal and sagittal views: one slice of the shared volume texture each, through
//! the crosshair. Wheel and keys step through slices, a click moves the crosshair (and so the
//! other two views), right-drag sets window/level, ctrl+wheel zooms, middle-drag pans.

use eframe::{egui, egui_wgpu};

use super::app::{App, Ruler, Tab, fmt_value, slot};
use super::scene::{ViewCallback, ViewKind};
use super::view3d::PLANE_COLOURS;
use crate::gpu::slice_view::SliceViewParams;
use crate::inspect::{self, Axis, Framing, WindowLevel};
use crate::transfer::{Classification, ControlPoint};

/// Points of wheel movement per slice when the wheel reports points.
const POINTS_PER_SLICE: f32 = 40.0;

impl App {
    pub(super) fn slice_ui(&mut self, ui: &mut egui::Ui, axis: Axis) {
        let s = slot(axis);
        let n = axis.normal();
        let dims = self.doc.volume.dims();
        let spacing = self.doc.volume.spacing();
        // The tab does not clear its background (the image covers it): the toolbar gets one.
        let background = ui.painter().add(egui::Shape::Noop);
        let top = ui.max_rect();
        self.slice_toolbar(ui, axis);
        let (rect, response) =
            ui.allocate_exact_size(ui.available_size(), egui::Sense::click_and_drag());
        ui.painter().set(
            background,
            super::app::frame_around(ui, top.union(ui.clip_rect()), rect),
        );
        self.slice_rects[s] = Some(rect);
        if rect.width() < 2.0 || rect.height() < 2.0 {
            return;
        }
        let view = [f64::from(rect.width()), f64::from(rect.height())];
        let local = |p: egui::Pos2| [f64::from(p.x - rect.min.x), f64::from(p.y - rect.min.y)];

        // Wheel, keys: slices; ctrl+wheel: zoom.
        if response.hovered() {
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
                            self.doc.framing[s].zoom_about(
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
                let k = (self.doc.crosshair[n] as i64 + steps).clamp(0, dims[n] as i64 - 1);
                self.doc.crosshair[n] = k as usize;
            }
        }
        let map = self.doc.framing[s].view_map(axis, dims, spacing, view);
        // Click or drag: crosshair.
        let primary = response.dragged_by(egui::PointerButton::Primary)
            || response.clicked_by(egui::PointerButton::Primary);
        let shift = ui.input(|i| i.modifiers.shift);
        let measuring = self.doc.measure[s];
        if measuring && response.dragged_by(egui::PointerButton::Primary) && !shift {
            if let (Some(o), Some(p)) = (
                ui.input(|i| i.pointer.press_origin()),
                response.interact_pointer_pos(),
            ) {
                self.doc.rulers[s] = Some(Ruler {
                    from: map.to_fraction(local(o)),
                    to: map.to_fraction(local(p)),
                    slice: self.doc.crosshair[n],
                });
            }
        } else if primary
            && !measuring
            && !shift
            && let Some(p) = response.interact_pointer_pos()
            && let Some(v) =
                inspect::voxel_at(axis, dims, self.doc.crosshair[n], map.to_fraction(local(p)))
        {
            self.doc.crosshair = v;
        }
        // Right-drag: window/level; middle or shift-drag: pan.
        let d = response.drag_delta();
        if response.dragged_by(egui::PointerButton::Secondary) {
            self.doc.window.drag(f64::from(d.x), f64::from(d.y));
        }
        if response.dragged_by(egui::PointerButton::Middle)
            || (shift && response.dragged_by(egui::PointerButton::Primary))
        {
            let [w_mm, h_mm] = inspect::slice_size_mm(axis, dims, spacing);
            let f = &mut self.doc.framing[s];
            f.pan_mm[0] += f64::from(d.x) * map.scale[0] * w_mm;
            f.pan_mm[1] += f64::from(d.y) * map.scale[1] * h_mm;
        }
        let map = self.doc.framing[s].view_map(axis, dims, spacing, view);
        let hover = response.hover_pos().and_then(|p| {
            inspect::voxel_at(axis, dims, self.doc.crosshair[n], map.to_fraction(local(p)))
        });
        // Right-click: add a TF control point or an iso layer at the voxel's value.
        if let Some(v) = hover {
            let value = self.doc.volume.value(v[0], v[1], v[2]);
            response.context_menu(|ui| {
                ui.label(format!("voxel {v:?}: {}", fmt_value(value)));
                if ui.button("Add a TF control point at this value").clicked() {
                    self.add_tf_point(value);
                    ui.close();
                }
                if ui
                    .add_enabled(
                        self.doc.settings.layers.len() < crate::transfer::MAX_LAYERS,
                        egui::Button::new("Add an iso-surface layer at this value"),
                    )
                    .clicked()
                {
                    self.add_iso_layer(value);
                    ui.close();
                }
            });
        }

        // The slice, drawn by the GPU from the shared texture.
        if let Some(gpu) = &self.gpu {
            let ppp = ui.ctx().pixels_per_point();
            let bg = ui.visuals().extreme_bg_color;
            ui.painter().add(egui_wgpu::Callback::new_paint_callback(
                rect,
                ViewCallback {
                    gpu: gpu.clone(),
                    kind: ViewKind::Slice {
                        volume_id: self.doc.id,
                        slot: s,
                        size: (
                            ((rect.width() * ppp).round() as u32).max(1),
                            ((rect.height() * ppp).round() as u32).max(1),
                        ),
                        params: SliceViewParams {
                            axis,
                            index: self.doc.crosshair[n],
                            map,
                            view_px: view,
                            window: self.doc.window,
                            nearest: self.doc.nearest[s],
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
        // Crosshair: the lines of the other two planes.
        let painter = ui.painter_at(rect);
        let c = inspect::fraction_of(axis, dims, self.doc.crosshair);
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
        // The measurement on this slice.
        if let Some(r) = self.doc.rulers[s]
            && r.slice == self.doc.crosshair[n]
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
                format!("{mm:.1} {}", self.doc.volume.placement().unit.suffix()),
                egui::FontId::monospace(12.0),
                colour,
            );
        }
        // Slice index, and the readout under the pointer.
        let font = egui::FontId::monospace(12.0);
        painter.text(
            rect.left_top() + egui::vec2(6.0, 4.0),
            egui::Align2::LEFT_TOP,
            format!(
                "{} {} / {}",
                axis.name(),
                self.doc.crosshair[n] + 1,
                dims[n]
            ),
            font.clone(),
            egui::Color32::from_gray(230),
        );
        let wl = self.doc.window;
        painter.text(
            rect.right_top() + egui::vec2(-6.0, 4.0),
            egui::Align2::RIGHT_TOP,
            format!("W {} L {}", fmt_value(wl.window), fmt_value(wl.level)),
            font.clone(),
            egui::Color32::from_gray(230),
        );
        if let Some(v) = hover {
            let r = inspect::readout(&self.doc.volume, v);
            let unit = self.doc.volume.placement().unit.suffix();
            painter.text(
                rect.left_bottom() + egui::vec2(6.0, -4.0),
                egui::Align2::LEFT_BOTTOM,
                format!(
                    "i {} j {} k {}  ({:.1}, {:.1}, {:.1}) {unit}  value {}",
                    r.voxel[0],
                    r.voxel[1],
                    r.voxel[2],
                    r.world[0],
                    r.world[1],
                    r.world[2],
                    fmt_value(r.value)
                ),
                font,
                egui::Color32::from_rgb(255, 230, 120),
            );
        }
    }

    fn slice_toolbar(&mut self, ui: &mut egui::Ui, axis: Axis) {
        let s = slot(axis);
        let n = axis.normal();
        let dims = self.doc.volume.dims();
        ui.horizontal_wrapped(|ui| {
            let mut k = self.doc.crosshair[n] + 1;
            if ui
                .add(
                    egui::DragValue::new(&mut k)
                        .range(1..=dims[n])
                        .prefix("slice "),
                )
                .changed()
            {
                self.doc.crosshair[n] = k - 1;
            }
            ui.checkbox(&mut self.doc.nearest[s], "nearest")
                .on_hover_text("nearest-neighbour sampling (off: trilinear)");
            ui.checkbox(&mut self.doc.measure[s], "ruler")
                .on_hover_text("drag to measure a distance (off: drag moves the crosshair)");
            let ct = inspect::looks_like_ct(&self.doc.volume);
            egui::ComboBox::from_id_salt(("wl", s))
                .selected_text("W/L")
                .show_ui(ui, |ui| {
                    if ct {
                        for (name, w, l) in inspect::CT_WINDOWS {
                            if ui.button(format!("{name} (W {w} L {l})")).clicked() {
                                self.doc.window = WindowLevel {
                                    window: w,
                                    level: l,
                                };
                            }
                        }
                    }
                    if ui.button("Auto (1–99 %)").clicked() {
                        self.doc.window = WindowLevel::auto(self.doc.volume.histogram());
                    }
                    if ui.button("Full range").clicked() {
                        self.doc.window = WindowLevel::full(self.doc.volume.range());
                    }
                });
            if ui
                .small_button("fit")
                .on_hover_text("reset zoom and pan")
                .clicked()
            {
                self.doc.framing[s] = Framing::default();
            }
            if ui
                .small_button("PNG")
                .on_hover_text("screenshot of this view")
                .clicked()
                && let Some(r) = self.tab_rect(Tab::Slice(axis))
            {
                self.shots
                    .request(ui.ctx(), Some(Tab::Slice(axis)), Some(r));
            }
        });
    }

    /// Add a control point at `value` with the colour and opacity the TF has there.
    pub(super) fn add_tf_point(&mut self, value: f64) {
        if let Classification::Lut(tf) = &mut self.doc.settings.classification {
            let [r, g, b, a] = tf.eval(value);
            let i = tf.points.partition_point(|p| p.value <= value);
            tf.points.insert(
                i,
                ControlPoint {
                    value,
                    color: [r, g, b],
                    alpha: if tf.points.is_empty() { 0.1 } else { a },
                },
            );
            self.tf.selected = Some(i);
            self.status.text = format!("control point added at {}", fmt_value(value));
            self.status.error = false;
        } else {
            self.status.text =
                "the transfer function is a thesis TF: convert it to control points first".into();
            self.status.error = true;
        }
    }

    /// Add an iso-surface layer at `value` (up to the limit).
    pub(super) fn add_iso_layer(&mut self, value: f64) {
        let layers = &mut self.doc.settings.layers;
        if layers.len() >= crate::transfer::MAX_LAYERS {
            return;
        }
        const COLOURS: [[f64; 3]; 4] = [
            [0.95, 0.9, 0.8],
            [0.9, 0.4, 0.3],
            [0.3, 0.6, 0.95],
            [0.4, 0.85, 0.4],
        ];
        layers.push(crate::transfer::IsoLayer {
            value,
            color: COLOURS[layers.len() % COLOURS.len()],
            opacity: 0.6,
        });
    }
}
