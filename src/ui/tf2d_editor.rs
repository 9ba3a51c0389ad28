//! The 2D transfer function's plot and controls, part of the TF editor: the value × gradient
//! magnitude histogram (log counts, built once per volume in a background thread) under the
//! widgets, which are dragged to move, by their corner handles to reshape and by their top and
//! bottom edges to change their gradient range; double-click adds a trapezoid, right-click
//! removes one. The side panel edits every number.

use std::sync::Arc;
use std::sync::mpsc::{Receiver, channel};

use eframe::egui;

use super::context::TabContext;
use super::tab::fmt_value;
use crate::render::Integration;
use crate::transfer::Tf2d;
use crate::transfer::tf2d::{MAX_WIDGETS, Widget, WidgetShape};
use crate::volume::Volume;
use crate::volume::gradient_histogram::GradientHistogram;

/// Pixels within which a handle or edge is grabbed.
const GRAB: f32 = 7.0;

/// What is being dragged: widget i as a whole, its value corner k, its peak (b and c where
/// they coincide, a triangle's apex), its bottom or top edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Drag {
    Move(usize),
    Corner(usize, usize),
    Peak(usize),
    Bottom(usize),
    Top(usize),
}

/// The 2D editor's state.
#[derive(Default)]
pub struct Tf2dEditor {
    histogram: Option<Arc<GradientHistogram>>,
    pending: Option<Receiver<GradientHistogram>>,
    /// The histogram's image and what it was made for.
    image: Option<(ImageKey, egui::TextureHandle)>,
    drag: Option<Drag>,
    pub selected: Option<usize>,
    /// The plot's axes in the last frame.
    last: Option<Axes2>,
}

impl std::fmt::Debug for Tf2dEditor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tf2dEditor")
            .field("histogram", &self.histogram.is_some())
            .field("selected", &self.selected)
            .finish_non_exhaustive()
    }
}

/// What the histogram's image was made for: its size, the value range, the gradient top.
type ImageKey = ([usize; 2], [f64; 2], f64);

/// A quadrilateral in (value, gradient).
type Quad = [(f64, f64); 4];

/// The map between (value, gradient) and the plot.
#[derive(Debug, Clone, Copy)]
struct Axes2 {
    rect: egui::Rect,
    lo: f64,
    hi: f64,
    top: f64,
}

impl Axes2 {
    fn x(&self, v: f64) -> f32 {
        self.rect.left() + ((v - self.lo) / (self.hi - self.lo)) as f32 * self.rect.width()
    }
    fn y(&self, g: f64) -> f32 {
        self.rect.bottom() - (g / self.top).clamp(0.0, 1.0) as f32 * self.rect.height()
    }
    fn pos(&self, v: f64, g: f64) -> egui::Pos2 {
        egui::pos2(self.x(v), self.y(g))
    }
    fn value(&self, x: f32) -> f64 {
        self.lo + f64::from((x - self.rect.left()) / self.rect.width()) * (self.hi - self.lo)
    }
    fn gradient(&self, y: f32) -> f64 {
        f64::from((self.rect.bottom() - y) / self.rect.height()).clamp(0.0, 1.0) * self.top
    }
    /// Data units per point along x and y.
    fn per_point(&self) -> (f64, f64) {
        (
            (self.hi - self.lo) / f64::from(self.rect.width()),
            self.top / f64::from(self.rect.height()),
        )
    }
}

/// The outline of a widget in (value, gradient): its outer polygon and, for the full-opacity
/// part, the inner one.
fn outline(w: &Widget) -> (Quad, Quad) {
    let [g0, g1] = w.gradient;
    let lo = w.corners_at(g0);
    let hi = w.corners_at(g1);
    (
        [(lo[0], g0), (lo[3], g0), (hi[3], g1), (hi[0], g1)],
        [(lo[1], g0), (lo[2], g0), (hi[2], g1), (hi[1], g1)],
    )
}

/// Where corner k of a widget's handles is drawn: a trapezoid's four on its top edge; a
/// triangle's b and c at its apex (bottom), a and d at the top.
fn handle(w: &Widget, k: usize) -> (f64, f64) {
    let [g0, g1] = w.gradient;
    match (w.shape, k) {
        (WidgetShape::Triangle, 1 | 2) => (w.value[k], g0),
        _ => (w.value[k], g1),
    }
}

fn colour32(c: [f64; 3], alpha: u8) -> egui::Color32 {
    let b = |x: f64| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
    egui::Color32::from_rgba_unmultiplied(b(c[0]), b(c[1]), b(c[2]), alpha)
}

/// Whether p lies inside the convex quadrilateral q (either winding).
fn inside(q: &[egui::Pos2; 4], p: egui::Pos2) -> bool {
    let mut sign = 0.0f32;
    for k in 0..4 {
        let (a, b) = (q[k], q[(k + 1) % 4]);
        let c = (b - a).x * (p - a).y - (b - a).y * (p - a).x;
        if c.abs() < 1e-6 {
            continue;
        }
        if sign == 0.0 {
            sign = c.signum();
        } else if c.signum() != sign {
            return false;
        }
    }
    true
}

/// The distance from p to the segment a–b.
fn to_segment(p: egui::Pos2, a: egui::Pos2, b: egui::Pos2) -> f32 {
    let ab = b - a;
    let t = if ab.length_sq() > 0.0 {
        ((p - a).dot(ab) / ab.length_sq()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t).distance(p)
}

impl Tf2dEditor {
    /// Start building the volume's histogram if it is not there or on its way; the thread
    /// wakes the window when it is done.
    pub fn request_histogram(&mut self, ctx: &egui::Context, volume: &Arc<Volume>) {
        if let Some(rx) = &self.pending {
            if let Ok(h) = rx.try_recv() {
                self.histogram = Some(Arc::new(h));
                self.pending = None;
                self.image = None;
            }
            return;
        }
        if self.histogram.is_none() {
            let (tx, rx) = channel();
            let v = Arc::clone(volume);
            let ctx = ctx.clone();
            std::thread::spawn(move || {
                let _ = tx.send(GradientHistogram::build(&v));
                ctx.request_repaint();
            });
            self.pending = Some(rx);
        }
    }

    /// The histogram, once built.
    #[must_use]
    pub fn histogram(&self) -> Option<&GradientHistogram> {
        self.histogram.as_deref()
    }

    /// Where handle k (value corner a, b, c, d) of widget i was drawn in the last frame.
    #[must_use]
    pub fn handle_pos(&self, tf: &Tf2d, i: usize, k: usize) -> Option<egui::Pos2> {
        let w = tf.widgets.get(i)?;
        let (v, g) = handle(w, k.min(3));
        Some(self.last?.pos(v, g))
    }

    /// Where widget i's centre was drawn in the last frame.
    #[must_use]
    pub fn widget_pos(&self, tf: &Tf2d, i: usize) -> Option<egui::Pos2> {
        let w = tf.widgets.get(i)?;
        let axes = self.last?;
        let g = 0.5 * (w.gradient[0] + w.gradient[1]);
        let c = w.corners_at(g);
        Some(axes.pos(0.5 * (c[1] + c[2]), g))
    }

    /// The top of the plot's gradient axis: the 2D TF's, else the histogram's.
    fn top(&self, tf: &Tf2d) -> f64 {
        if tf.gradient_max > 0.0 {
            tf.gradient_max
        } else {
            self.histogram.as_ref().map_or(1.0, |h| h.gradient_top)
        }
    }

    /// The plot: histogram, widgets and their handles, and its interaction.
    pub fn plot(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        plot: egui::Rect,
        visible: [f64; 2],
        cx: &mut TabContext<'_>,
    ) {
        self.request_histogram(ui.ctx(), &cx.doc.volume);
        let (lo, hi) = if visible[1] > visible[0] {
            (visible[0], visible[1])
        } else {
            (visible[0] - 0.5, visible[0] + 0.5)
        };
        let axes = Axes2 {
            rect: plot,
            lo,
            hi,
            top: self.top(&cx.doc.settings.tf2d),
        };
        self.last = Some(axes);
        self.edit(ui, response, &axes, cx);
        self.draw(ui, response, &axes, cx);
    }

    fn grab(&self, tf: &Tf2d, axes: &Axes2, p: egui::Pos2) -> Option<Drag> {
        // Handles of the selected widget first, then of any; then edges; then insides, the
        // last drawn (topmost) first.
        let order: Vec<usize> = self
            .selected
            .filter(|&i| i < tf.widgets.len())
            .into_iter()
            .chain((0..tf.widgets.len()).rev())
            .collect();
        for &i in &order {
            let w = &tf.widgets[i];
            let best = (0..4)
                .map(|k| {
                    let (v, g) = handle(w, k);
                    (k, axes.pos(v, g).distance(p))
                })
                .filter(|(_, d)| *d <= GRAB)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((k, _)) = best {
                if (k == 1 || k == 2) && w.value[1] == w.value[2] {
                    return Some(Drag::Peak(i));
                }
                return Some(Drag::Corner(i, k));
            }
        }
        for &i in &order {
            let (outer, _) = outline(&tf.widgets[i]);
            let q = outer.map(|(v, g)| axes.pos(v, g));
            if to_segment(p, q[0], q[1]) <= GRAB {
                return Some(Drag::Bottom(i));
            }
            if to_segment(p, q[3], q[2]) <= GRAB {
                return Some(Drag::Top(i));
            }
        }
        order.into_iter().find_map(|i| {
            let (outer, _) = outline(&tf.widgets[i]);
            inside(&outer.map(|(v, g)| axes.pos(v, g)), p).then_some(Drag::Move(i))
        })
    }

    fn edit(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        axes: &Axes2,
        cx: &mut TabContext<'_>,
    ) {
        let shift = ui.input(|i| i.modifiers.shift);
        if response.drag_started_by(egui::PointerButton::Primary)
            && !shift
            && let Some(p) = ui.input(|i| i.pointer.press_origin())
        {
            self.drag = self.grab(&cx.doc.settings.tf2d, axes, p);
            if let Some(d) = self.drag {
                self.selected = Some(match d {
                    Drag::Move(i)
                    | Drag::Corner(i, _)
                    | Drag::Peak(i)
                    | Drag::Bottom(i)
                    | Drag::Top(i) => i,
                });
            }
        }
        let pointer = response.interact_pointer_pos();
        if response.dragged()
            && let (Some(d), Some(p)) = (self.drag, pointer)
        {
            let (dx, dy) = axes.per_point();
            let delta = response.drag_delta();
            let tf = &mut cx.doc.settings.tf2d;
            match d {
                Drag::Move(i) => {
                    if let Some(w) = tf.widgets.get_mut(i) {
                        let dv = f64::from(delta.x) * dx;
                        let dg = (-f64::from(delta.y) * dy).max(-w.gradient[0]);
                        w.value = w.value.map(|v| v + dv);
                        w.gradient = w.gradient.map(|g| g + dg);
                    }
                }
                Drag::Corner(i, k) => {
                    if let Some(w) = tf.widgets.get_mut(i) {
                        let lo = if k > 0 { w.value[k - 1] } else { f64::MIN };
                        let hi = if k < 3 { w.value[k + 1] } else { f64::MAX };
                        w.value[k] = axes.value(p.x).clamp(lo, hi);
                    }
                }
                Drag::Peak(i) => {
                    if let Some(w) = tf.widgets.get_mut(i) {
                        let v = axes.value(p.x).clamp(w.value[0], w.value[3]);
                        (w.value[1], w.value[2]) = (v, v);
                    }
                }
                Drag::Bottom(i) => {
                    if let Some(w) = tf.widgets.get_mut(i) {
                        let min_gap = 1e-6 * axes.top;
                        w.gradient[0] = axes.gradient(p.y).clamp(0.0, w.gradient[1] - min_gap);
                    }
                }
                Drag::Top(i) => {
                    if let Some(w) = tf.widgets.get_mut(i) {
                        let min_gap = 1e-6 * axes.top;
                        w.gradient[1] = axes.gradient(p.y).max(w.gradient[0] + min_gap);
                    }
                }
            }
            *cx.interacting = true;
        }
        if response.drag_stopped() {
            self.drag = None;
        }
        if response.clicked()
            && let Some(p) = response.interact_pointer_pos()
        {
            self.selected = match self.grab(&cx.doc.settings.tf2d, axes, p) {
                Some(
                    Drag::Move(i)
                    | Drag::Corner(i, _)
                    | Drag::Peak(i)
                    | Drag::Bottom(i)
                    | Drag::Top(i),
                ) => Some(i),
                None => None,
            };
        }
        if response.double_clicked()
            && let Some(p) = response.interact_pointer_pos()
            && self.grab(&cx.doc.settings.tf2d, axes, p).is_none()
        {
            let (v, g) = (axes.value(p.x), axes.gradient(p.y));
            self.add(cx, WidgetShape::Trapezoid, v, g, axes.hi - axes.lo);
        }
        if response.secondary_clicked()
            && let Some(p) = response.interact_pointer_pos()
            && let Some(
                Drag::Move(i) | Drag::Corner(i, _) | Drag::Peak(i) | Drag::Bottom(i) | Drag::Top(i),
            ) = self.grab(&cx.doc.settings.tf2d, axes, p)
        {
            cx.doc.settings.tf2d.widgets.remove(i);
            self.selected = None;
        }
    }

    /// Add a widget centred on value `v` at gradient `g`, `width` the visible value span.
    fn add(&mut self, cx: &mut TabContext<'_>, shape: WidgetShape, v: f64, g: f64, width: f64) {
        let s = &mut cx.doc.settings;
        if s.tf2d.widgets.len() >= MAX_WIDGETS {
            return;
        }
        if s.tf2d.gradient_max <= 0.0 {
            s.tf2d.gradient_max = self.histogram.as_ref().map_or_else(
                || {
                    let v = &cx.doc.volume;
                    let span = (v.range()[1] - v.range()[0]).abs().max(f64::MIN_POSITIVE);
                    0.2 * span / v.spacing().min_element()
                },
                |h| h.gradient_top,
            );
        }
        let top = s.tf2d.gradient_max;
        let range = cx.doc.volume.range();
        let base = s.classification.eval(v, range);
        let color = if base[3] > 0.0 {
            [base[0], base[1], base[2]]
        } else {
            [0.95, 0.8, 0.6]
        };
        let w = match shape {
            WidgetShape::Trapezoid => {
                let g0 = (g - 0.2 * top).max(0.0);
                Widget {
                    shape,
                    value: [
                        v - 0.12 * width,
                        v - 0.06 * width,
                        v + 0.06 * width,
                        v + 0.12 * width,
                    ],
                    gradient: [g0, g0 + 0.4 * top],
                    color,
                    alpha: 0.3,
                }
            }
            WidgetShape::Triangle => Widget {
                shape,
                value: [v - 0.15 * width, v, v, v + 0.15 * width],
                gradient: [0.0, 0.8 * top],
                color,
                alpha: 0.3,
            },
        };
        s.tf2d.widgets.push(w);
        // Pre-integration takes a 1D TF: the 2D TF is post-classified.
        s.integration = Integration::Post;
        self.selected = Some(s.tf2d.widgets.len() - 1);
    }

    fn draw(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        axes: &Axes2,
        cx: &TabContext<'_>,
    ) {
        let plot = axes.rect;
        let painter = ui.painter_at(plot.expand(4.0));
        painter.rect_filled(plot, 2.0, ui.visuals().extreme_bg_color);
        if let Some(h) = &self.histogram {
            let size = [
                (plot.width() as usize).clamp(2, 512),
                (plot.height() as usize).clamp(2, 256),
            ];
            let key = (size, [axes.lo, axes.hi], axes.top);
            if self.image.as_ref().is_none_or(|(k, _)| *k != key) {
                let scale = (1.0 + f64::from(h.max_count)).ln().max(1e-9);
                let mut img = egui::ColorImage::filled(size, egui::Color32::TRANSPARENT);
                for y in 0..size[1] {
                    let g = axes.top * (size[1] - 1 - y) as f64 / (size[1] - 1) as f64;
                    for x in 0..size[0] {
                        let v = axes.lo + (axes.hi - axes.lo) * (x as f64 + 0.5) / size[0] as f64;
                        let c = h.at(v, g);
                        if c > 0 {
                            let k = ((1.0 + f64::from(c)).ln() / scale).clamp(0.0, 1.0);
                            let l = (40.0 + 200.0 * k) as u8;
                            img.pixels[y * size[0] + x] = egui::Color32::from_gray(l);
                        }
                    }
                }
                let tex =
                    ui.ctx()
                        .load_texture("gradient histogram", img, egui::TextureOptions::NEAREST);
                self.image = Some((key, tex));
            }
            if let Some((_, tex)) = &self.image {
                painter.image(
                    tex.id(),
                    plot,
                    egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0)),
                    egui::Color32::WHITE,
                );
            }
        } else {
            painter.text(
                plot.center(),
                egui::Align2::CENTER_CENTER,
                "building the value × gradient histogram…",
                egui::FontId::proportional(14.0),
                ui.visuals().text_color(),
            );
        }
        let tf = &cx.doc.settings.tf2d;
        for (i, w) in tf.widgets.iter().enumerate() {
            let selected = self.selected == Some(i);
            let (outer, inner) = outline(w);
            let q = |pts: Quad| pts.map(|(v, g)| axes.pos(v, g)).to_vec();
            let stroke = egui::Stroke::new(
                if selected { 2.0 } else { 1.0 },
                if selected {
                    egui::Color32::YELLOW
                } else {
                    egui::Color32::WHITE
                },
            );
            painter.add(egui::Shape::convex_polygon(
                q(outer),
                colour32(w.color, 40),
                stroke,
            ));
            painter.add(egui::Shape::convex_polygon(
                q(inner),
                colour32(w.color, 110),
                egui::Stroke::NONE,
            ));
            for k in 0..4 {
                let (v, g) = handle(w, k);
                painter.circle(axes.pos(v, g), 4.0, colour32(w.color, 255), stroke);
            }
        }
        let small = egui::FontId::proportional(11.0);
        let text = ui.visuals().text_color();
        painter.text(
            plot.left_top() + egui::vec2(4.0, 2.0),
            egui::Align2::LEFT_TOP,
            format!("gradient {}", fmt_value(axes.top)),
            small.clone(),
            text,
        );
        if let Some(p) = response.hover_pos()
            && plot.contains(p)
        {
            let (v, g) = (axes.value(p.x), axes.gradient(p.y));
            let count = self.histogram.as_ref().map_or(0, |h| h.at(v, g));
            painter.text(
                plot.right_top() + egui::vec2(-4.0, 2.0),
                egui::Align2::RIGHT_TOP,
                format!(
                    "value {}  gradient {}  count {count}",
                    fmt_value(v),
                    fmt_value(g)
                ),
                small,
                text,
            );
        }
    }

    /// The side panel's section: the widgets' numbers, add and remove.
    pub fn side(&mut self, ui: &mut egui::Ui, cx: &mut TabContext<'_>, visible: [f64; 2]) {
        let v = &cx.doc.volume;
        let range = v.range();
        let speed = ((range[1] - range[0]) / 1000.0).max(1e-6);
        let unit = format!("value/{}", v.placement().unit.short());
        let n = cx.doc.settings.tf2d.widgets.len();
        ui.heading(if n == 0 {
            "2D transfer function (off)".to_string()
        } else {
            format!("2D transfer function ({n} widgets)")
        })
        .on_hover_text(
            "widgets over value × gradient magnitude, added to the 1D transfer function: \
             a triangle picks out the boundary between two materials, a trapezoid a material \
             at a range of gradients (Kniss et al. 2002)",
        );
        let tf = &mut cx.doc.settings.tf2d;
        let top_speed = (tf.gradient_max.abs() * 0.005).max(1e-6);
        if n > 0 {
            ui.horizontal(|ui| {
                ui.label("gradient axis top");
                ui.add(
                    egui::DragValue::new(&mut tf.gradient_max)
                        .range(1e-9..=f64::MAX)
                        .speed(top_speed)
                        .suffix(format!(" {unit}")),
                )
                .on_hover_text("higher gradients are classified as at the top");
            });
        }
        let mut remove = None;
        for (i, w) in tf.widgets.iter_mut().enumerate() {
            let selected = self.selected == Some(i);
            ui.horizontal(|ui| {
                if ui
                    .selectable_label(selected, format!("widget {}", i + 1))
                    .clicked()
                {
                    self.selected = Some(i);
                }
                egui::ComboBox::from_id_salt(("widget shape", i))
                    .selected_text(match w.shape {
                        WidgetShape::Trapezoid => "trapezoid",
                        WidgetShape::Triangle => "triangle",
                    })
                    .show_ui(ui, |ui| {
                        ui.selectable_value(&mut w.shape, WidgetShape::Trapezoid, "trapezoid");
                        ui.selectable_value(&mut w.shape, WidgetShape::Triangle, "triangle");
                    });
                let mut c = w.color.map(|x| x as f32);
                if egui::color_picker::color_edit_button_rgb(ui, &mut c).changed() {
                    w.color = c.map(f64::from);
                }
                ui.add(
                    egui::DragValue::new(&mut w.alpha)
                        .speed(0.005)
                        .range(0.0..=1.0)
                        .prefix("α "),
                );
                if ui.small_button("remove").clicked() {
                    remove = Some(i);
                }
            });
            if selected {
                ui.horizontal(|ui| {
                    ui.label("value");
                    for k in 0..4 {
                        let lo = if k > 0 { w.value[k - 1] } else { f64::MIN };
                        let hi = if k < 3 { w.value[k + 1] } else { f64::MAX };
                        ui.add(
                            egui::DragValue::new(&mut w.value[k])
                                .speed(speed)
                                .range(lo..=hi),
                        );
                    }
                });
                ui.horizontal(|ui| {
                    ui.label("gradient");
                    let g1 = w.gradient[1];
                    ui.add(
                        egui::DragValue::new(&mut w.gradient[0])
                            .speed(top_speed)
                            .range(0.0..=g1),
                    );
                    let g0 = w.gradient[0];
                    ui.add(
                        egui::DragValue::new(&mut w.gradient[1])
                            .speed(top_speed)
                            .range(g0..=f64::MAX),
                    );
                });
                if w.gradient[1] <= w.gradient[0] {
                    w.gradient[1] = w.gradient[0] + top_speed;
                }
            }
        }
        if let Some(i) = remove {
            tf.widgets.remove(i);
            self.selected = None;
        }
        let mid = 0.5 * (visible[0] + visible[1]);
        let width = visible[1] - visible[0];
        let top = self.top(&cx.doc.settings.tf2d);
        ui.horizontal(|ui| {
            let full = cx.doc.settings.tf2d.widgets.len() >= MAX_WIDGETS;
            if ui
                .add_enabled(!full, egui::Button::new("Add trapezoid"))
                .clicked()
            {
                self.add(cx, WidgetShape::Trapezoid, mid, 0.4 * top, width);
            }
            if ui
                .add_enabled(!full, egui::Button::new("Add triangle"))
                .clicked()
            {
                self.add(cx, WidgetShape::Triangle, mid, 0.0, width);
            }
            if ui
                .add_enabled(
                    !cx.doc.settings.tf2d.is_off(),
                    egui::Button::new("Remove widgets"),
                )
                .clicked()
            {
                cx.doc.settings.tf2d.widgets.clear();
                self.selected = None;
            }
        });
        if !cx.doc.settings.tf2d.is_off() && cx.doc.settings.integration == Integration::Pre {
            ui.label("pre-integration takes a 1D transfer function: segments are post-classified");
        }
    }
}
