//! The transfer-function editor: the volume's histogram (log counts) in data units under the
//! piecewise-linear opacity curve and its control points, a colour bar, colormap presets, and
//! up to four iso-surface layers whose markers drag along the histogram. Every edit changes the
//! document's settings, so the 3D view shows it in the next frame. The plot switches to value ×
//! gradient magnitude for the 2D transfer function's widgets (`tf2d_editor.rs`).

use eframe::egui;

use super::context::TabContext;
use super::tab::fmt_value;
use super::tf2d_editor::Tf2dEditor;
use crate::document::Document;
use crate::transfer::preset::{COLORMAPS, colormap};
use crate::transfer::{Classification, ControlPoint, MAX_LAYERS, TransferFunction};

/// Pixels within which a point or marker is grabbed.
const GRAB: f32 = 8.0;
/// Height of the strip above the plot holding the iso-layer markers.
const ISO_STRIP: f32 = 16.0;
/// Height of the colour bar under the plot.
const COLOUR_BAR: f32 = 14.0;

/// What is being dragged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Drag {
    Point(usize),
    Layer(usize),
}

/// The editor's own state.
#[derive(Debug)]
pub struct TfEditor {
    /// Top of the opacity axis.
    pub y_max: f64,
    drag: Option<Drag>,
    /// The plot area in the last frame (points).
    plot: Option<egui::Rect>,
    /// Log-count bars per plot column, and the width and value range they were made for.
    bars: Option<(u32, [f64; 2], Vec<f32>)>,
    /// The value range shown (zoomed with the wheel); the volume's range when `None`.
    pub view: Option<[f64; 2]>,
    /// The plot shows value × gradient magnitude and the 2D transfer function.
    pub two_d_plot: bool,
    pub two_d: Tf2dEditor,
}

impl TfEditor {
    #[must_use]
    pub fn new(doc: &Document) -> Self {
        let max_alpha = match &doc.settings.classification {
            Classification::Lut(tf) => tf.points.iter().map(|p| p.alpha).fold(0.0, f64::max),
            _ => 1.0,
        };
        let y_max = [0.05, 0.1, 0.2, 0.5, 1.0]
            .into_iter()
            .find(|&m| m >= max_alpha * 1.2)
            .unwrap_or(1.0);
        Self {
            y_max,
            drag: None,
            plot: None,
            bars: None,
            view: None,
            two_d_plot: !doc.settings.tf2d.is_off(),
            two_d: Tf2dEditor::default(),
        }
    }

    /// Where point `i` was drawn in the last frame.
    #[must_use]
    pub fn point_pos(&self, doc: &Document, i: usize) -> Option<egui::Pos2> {
        let Classification::Lut(tf) = &doc.settings.classification else {
            return None;
        };
        let p = tf.points.get(i)?;
        let plot = self.plot?;
        Some(Axes::new(plot, self.visible(doc), self.y_max).pos(p.value, p.alpha))
    }

    /// The value range the plot shows.
    #[must_use]
    pub fn visible(&self, doc: &Document) -> [f64; 2] {
        self.view.unwrap_or_else(|| doc.volume.range())
    }
}

/// Where the plot's parts lie (points): the whole area, the iso-marker strip, the plot, the
/// colour bar.
#[derive(Debug, Clone, Copy)]
struct Layout {
    avail: egui::Rect,
    strip: egui::Rect,
    plot: egui::Rect,
    bar: egui::Rect,
}

/// The map between data (value, opacity) and the plot.
#[derive(Debug, Clone, Copy)]
struct Axes {
    rect: egui::Rect,
    lo: f64,
    hi: f64,
    y_max: f64,
}

impl Axes {
    fn new(rect: egui::Rect, range: [f64; 2], y_max: f64) -> Self {
        let (lo, hi) = if range[1] > range[0] {
            (range[0], range[1])
        } else {
            (range[0] - 0.5, range[0] + 0.5)
        };
        Self {
            rect,
            lo,
            hi,
            y_max,
        }
    }

    fn x(&self, v: f64) -> f32 {
        self.rect.left() + ((v - self.lo) / (self.hi - self.lo)) as f32 * self.rect.width()
    }

    fn y(&self, a: f64) -> f32 {
        self.rect.bottom() - (a / self.y_max).clamp(0.0, 1.0) as f32 * self.rect.height()
    }

    fn pos(&self, v: f64, a: f64) -> egui::Pos2 {
        egui::pos2(self.x(v), self.y(a))
    }

    fn value(&self, x: f32) -> f64 {
        self.lo
            + f64::from((x - self.rect.left()) / self.rect.width()).clamp(0.0, 1.0)
                * (self.hi - self.lo)
    }

    fn alpha(&self, y: f32) -> f64 {
        f64::from((self.rect.bottom() - y) / self.rect.height()).clamp(0.0, 1.0) * self.y_max
    }
}

fn colour32(c: [f64; 3]) -> egui::Color32 {
    let b = |x: f64| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
    egui::Color32::from_rgb(b(c[0]), b(c[1]), b(c[2]))
}

impl TfEditor {
    pub fn ui(&mut self, ui: &mut egui::Ui, cx: &mut TabContext<'_>) {
        egui::Panel::right("tf-side")
            .resizable(true)
            .default_size(300.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.side(ui, cx));
            });
        egui::CentralPanel::default().show(ui, |ui| self.plot(ui, cx));
    }

    fn plot(&mut self, ui: &mut egui::Ui, cx: &mut TabContext<'_>) {
        let avail = ui.available_rect_before_wrap();
        if avail.width() < 20.0 || avail.height() < ISO_STRIP + COLOUR_BAR + 20.0 {
            return;
        }
        let strip = egui::Rect::from_min_size(avail.min, egui::vec2(avail.width(), ISO_STRIP));
        let plot = egui::Rect::from_min_max(
            egui::pos2(avail.left(), strip.bottom() + 2.0),
            egui::pos2(avail.right(), avail.bottom() - COLOUR_BAR - 18.0),
        );
        let bar = egui::Rect::from_min_size(
            egui::pos2(plot.left(), plot.bottom() + 2.0),
            egui::vec2(plot.width(), COLOUR_BAR),
        );
        ui.allocate_rect(avail, egui::Sense::hover());
        let response = ui.interact(
            strip.union(plot),
            ui.make_persistent_id("tf-plot"),
            egui::Sense::click_and_drag(),
        );
        let range = cx.doc.volume.range();
        let axes = Axes::new(plot, self.visible(cx.doc), self.y_max);
        self.plot = Some(plot);
        let layout = Layout {
            avail,
            strip,
            plot,
            bar,
        };
        self.zoom_pan(ui, &response, &axes, &layout, range);
        if self.two_d_plot {
            let visible = self.visible(cx.doc);
            self.two_d
                .plot(ui, &response, strip.union(plot), visible, cx);
            let painter = ui.painter_at(avail);
            let small = egui::FontId::proportional(11.0);
            let text = ui.visuals().text_color();
            for (x, v, align) in [
                (plot.left(), axes.lo, egui::Align2::LEFT_TOP),
                (plot.right(), axes.hi, egui::Align2::RIGHT_TOP),
            ] {
                painter.text(
                    egui::pos2(x, plot.bottom() + 2.0),
                    align,
                    fmt_value(v),
                    small.clone(),
                    text,
                );
            }
            return;
        }
        self.edit(ui, &response, &axes, &layout, cx);
        self.draw(ui, &response, &axes, &layout, cx);
    }

    /// Wheel: zoom the value axis about the pointer; middle- or shift-drag: pan it.
    fn zoom_pan(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        axes: &Axes,
        layout: &Layout,
        range: [f64; 2],
    ) {
        let plot = layout.plot;
        if response.hovered()
            && let Some(p) = response.hover_pos()
        {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                let k = (-f64::from(scroll) * 0.003).exp();
                let at = axes.value(p.x);
                let full = (range[1] - range[0]).max(f64::MIN_POSITIVE);
                let width = ((axes.hi - axes.lo) * k).clamp(full * 1e-4, full);
                let t = f64::from((p.x - plot.left()) / plot.width());
                let lo = (at - t * width).clamp(range[0], range[1] - width);
                self.view = if width >= full {
                    None
                } else {
                    Some([lo, lo + width])
                };
            }
        }
        let shift = ui.input(|i| i.modifiers.shift);
        if (response.dragged_by(egui::PointerButton::Middle)
            || (shift && response.dragged_by(egui::PointerButton::Primary)))
            && let Some([lo, hi]) = self.view
        {
            let dv = -f64::from(response.drag_delta().x / plot.width()) * (hi - lo);
            let lo = (lo + dv).clamp(range[0], range[1] - (hi - lo));
            self.view = Some([lo, lo + (hi - lo)]);
        }
    }

    /// Drag, add, select and remove control points; drag iso-layer markers.
    fn edit(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        axes: &Axes,
        layout: &Layout,
        cx: &mut TabContext<'_>,
    ) {
        let Layout { strip, plot, .. } = *layout;
        let shift = ui.input(|i| i.modifiers.shift);
        let pointer = response.interact_pointer_pos().or(response.hover_pos());
        if response.drag_started_by(egui::PointerButton::Primary)
            && !shift
            && let Some(p) = ui.input(|i| i.pointer.press_origin())
        {
            self.drag = Self::grab(cx.doc, axes, strip, p);
            if let Some(Drag::Point(i)) = self.drag {
                *cx.tf_selected = Some(i);
            }
        }
        if response.dragged()
            && let (Some(d), Some(p)) = (self.drag, pointer)
        {
            match d {
                Drag::Point(i) => {
                    if let Classification::Lut(tf) = &mut cx.doc.settings.classification
                        && i < tf.points.len()
                    {
                        // A point stays between its neighbours.
                        let lo = if i > 0 {
                            tf.points[i - 1].value
                        } else {
                            f64::MIN
                        };
                        let hi = tf.points.get(i + 1).map_or(f64::MAX, |q| q.value);
                        tf.points[i].value = axes.value(p.x).clamp(lo, hi);
                        tf.points[i].alpha = axes.alpha(p.y);
                    }
                }
                Drag::Layer(i) => {
                    if let Some(l) = cx.doc.settings.layers.get_mut(i) {
                        l.value = axes.value(p.x);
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
            *cx.tf_selected = match Self::grab(cx.doc, axes, strip, p) {
                Some(Drag::Point(i)) => Some(i),
                _ => None,
            };
        }
        if response.double_clicked()
            && let Some(p) = response.interact_pointer_pos()
            && plot.contains(p)
            && Self::grab(cx.doc, axes, strip, p).is_none()
            && let Classification::Lut(tf) = &mut cx.doc.settings.classification
        {
            *cx.tf_selected = Some(tf.insert_point(axes.value(p.x), Some(axes.alpha(p.y))));
        }
        if response.secondary_clicked()
            && let Some(p) = response.interact_pointer_pos()
            && let Some(Drag::Point(i)) = Self::grab(cx.doc, axes, strip, p)
        {
            Self::delete_point(cx, i);
        }
        if response.hovered()
            && ui.input(|i| i.key_pressed(egui::Key::Delete))
            && let Some(i) = *cx.tf_selected
        {
            Self::delete_point(cx, i);
        }
    }

    /// The histogram, the curve and its points, the colour bar, the iso markers, the labels.
    fn draw(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        axes: &Axes,
        layout: &Layout,
        cx: &TabContext<'_>,
    ) {
        let Layout {
            avail,
            strip,
            plot,
            bar,
        } = *layout;
        let range = cx.doc.volume.range();
        let painter = ui.painter_at(avail);
        painter.rect_filled(plot, 2.0, ui.visuals().extreme_bg_color);
        self.draw_histogram(cx.doc, &painter, plot);
        if let Classification::Lut(tf) = &cx.doc.settings.classification {
            let mut line = vec![egui::pos2(
                plot.left(),
                axes.y(tf.points.first().map_or(0.0, |p| p.alpha)),
            )];
            line.extend(tf.points.iter().map(|p| axes.pos(p.value, p.alpha)));
            line.push(egui::pos2(
                plot.right(),
                axes.y(tf.points.last().map_or(0.0, |p| p.alpha)),
            ));
            painter.add(egui::Shape::line(
                line,
                egui::Stroke::new(1.5, ui.visuals().strong_text_color()),
            ));
            for (i, p) in tf.points.iter().enumerate() {
                let selected = *cx.tf_selected == Some(i);
                painter.circle(
                    axes.pos(p.value, p.alpha),
                    if selected { 6.5 } else { 5.0 },
                    colour32(p.color),
                    egui::Stroke::new(
                        if selected { 2.5 } else { 1.0 },
                        if selected {
                            egui::Color32::YELLOW
                        } else {
                            egui::Color32::WHITE
                        },
                    ),
                );
            }
        } else {
            painter.text(
                plot.center(),
                egui::Align2::CENTER_CENTER,
                "a thesis transfer function: convert it to control points to edit",
                egui::FontId::proportional(14.0),
                ui.visuals().text_color(),
            );
        }
        // Colour bar: the TF's colour, darkened where it is transparent.
        let classification = &cx.doc.settings.classification;
        let columns = (bar.width() as usize).clamp(2, 1024);
        let mut mesh = egui::Mesh::default();
        for c in 0..columns {
            let x0 = bar.left() + bar.width() * c as f32 / columns as f32;
            let x1 = bar.left() + bar.width() * (c + 1) as f32 / columns as f32;
            let v = axes.value(0.5 * (x0 + x1));
            let [r, g, b, a] = classification.eval(v, range);
            let k = (a / self.y_max).clamp(0.0, 1.0).sqrt().max(0.15);
            mesh.add_colored_rect(
                egui::Rect::from_x_y_ranges(x0..=x1, bar.y_range()),
                colour32([r * k, g * k, b * k]),
            );
        }
        painter.add(mesh);
        // Iso-layer markers.
        for (i, l) in cx.doc.settings.layers.iter().enumerate() {
            let x = axes.x(l.value);
            let c = colour32(l.color);
            painter.line_segment(
                [egui::pos2(x, plot.top()), egui::pos2(x, plot.bottom())],
                egui::Stroke::new(1.0, c),
            );
            painter.add(egui::Shape::convex_polygon(
                vec![
                    egui::pos2(x - 6.0, strip.top()),
                    egui::pos2(x + 6.0, strip.top()),
                    egui::pos2(x, strip.bottom()),
                ],
                c,
                egui::Stroke::new(1.0, egui::Color32::WHITE),
            ));
            painter.text(
                egui::pos2(x + 8.0, strip.top()),
                egui::Align2::LEFT_TOP,
                format!("iso {}", i + 1),
                egui::FontId::proportional(11.0),
                c,
            );
        }
        // Axis labels.
        let small = egui::FontId::proportional(11.0);
        let text = ui.visuals().text_color();
        painter.text(
            egui::pos2(plot.left(), bar.bottom() + 2.0),
            egui::Align2::LEFT_TOP,
            fmt_value(axes.lo),
            small.clone(),
            text,
        );
        painter.text(
            egui::pos2(plot.right(), bar.bottom() + 2.0),
            egui::Align2::RIGHT_TOP,
            fmt_value(axes.hi),
            small.clone(),
            text,
        );
        painter.text(
            plot.left_top() + egui::vec2(4.0, 2.0),
            egui::Align2::LEFT_TOP,
            format!("opacity {}", self.y_max),
            small.clone(),
            text,
        );
        if let Some(p) = response.hover_pos()
            && plot.contains(p)
        {
            let v = axes.value(p.x);
            let h = cx.doc.volume.histogram();
            let count = h.counts().get(h.bin_of(v)).copied().unwrap_or(0);
            painter.text(
                plot.right_top() + egui::vec2(-4.0, 2.0),
                egui::Align2::RIGHT_TOP,
                format!(
                    "value {}  opacity {:.3}  count {count}",
                    fmt_value(v),
                    axes.alpha(p.y)
                ),
                small,
                text,
            );
        }
    }

    /// The point or iso marker under `p`, if any (points first).
    fn grab(doc: &Document, axes: &Axes, strip: egui::Rect, p: egui::Pos2) -> Option<Drag> {
        if let Classification::Lut(tf) = &doc.settings.classification {
            let best = tf
                .points
                .iter()
                .enumerate()
                .map(|(i, q)| (i, axes.pos(q.value, q.alpha).distance(p)))
                .filter(|(_, d)| *d <= GRAB)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((i, _)) = best {
                return Some(Drag::Point(i));
            }
        }
        if p.y <= strip.bottom() + 2.0 {
            return doc
                .settings
                .layers
                .iter()
                .enumerate()
                .map(|(i, l)| (i, (axes.x(l.value) - p.x).abs()))
                .filter(|(_, d)| *d <= GRAB)
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(i, _)| Drag::Layer(i));
        }
        None
    }

    fn delete_point(cx: &mut TabContext<'_>, i: usize) {
        if let Classification::Lut(tf) = &mut cx.doc.settings.classification
            && i < tf.points.len()
        {
            tf.points.remove(i);
            *cx.tf_selected = None;
        }
    }

    fn draw_histogram(&mut self, doc: &Document, painter: &egui::Painter, plot: egui::Rect) {
        let columns = (plot.width() as u32).clamp(2, 2048);
        let h = doc.volume.histogram();
        let visible = self.visible(doc);
        if self
            .bars
            .as_ref()
            .is_none_or(|(w, v, _)| *w != columns || *v != visible)
        {
            let counts = h.counts();
            let [lo, hi] = visible;
            let per_column = (hi - lo) / f64::from(columns);
            let bars: Vec<u64> = (0..columns)
                .map(|c| {
                    let v0 = lo + per_column * f64::from(c);
                    if per_column > h.bin_width() {
                        // Several bins a column: their sum.
                        let a = h.bin_of(v0);
                        let b = if c + 1 == columns && hi >= h.max() {
                            counts.len()
                        } else {
                            h.bin_of(v0 + per_column)
                        };
                        counts[a..b.max(a + 1).min(counts.len())].iter().sum()
                    } else {
                        // Fewer bins than columns: the bin under the column's centre.
                        counts
                            .get(h.bin_of(v0 + 0.5 * per_column))
                            .copied()
                            .unwrap_or(0)
                    }
                })
                .collect();
            let max = bars.iter().copied().max().unwrap_or(0).max(1) as f64;
            let heights = bars
                .iter()
                .map(|&c| ((1.0 + c as f64).ln() / (1.0 + max).ln()) as f32)
                .collect();
            self.bars = Some((columns, visible, heights));
        }
        let Some((_, _, heights)) = &self.bars else {
            return;
        };
        let mut mesh = egui::Mesh::default();
        let colour = egui::Color32::from_gray(90);
        for (c, &hgt) in heights.iter().enumerate() {
            if hgt <= 0.0 {
                continue;
            }
            let x0 = plot.left() + plot.width() * c as f32 / columns as f32;
            let x1 = plot.left() + plot.width() * (c + 1) as f32 / columns as f32;
            mesh.add_colored_rect(
                egui::Rect::from_x_y_ranges(
                    x0..=x1,
                    (plot.bottom() - hgt * plot.height())..=plot.bottom(),
                ),
                colour,
            );
        }
        painter.add(mesh);
    }

    fn side(&mut self, ui: &mut egui::Ui, cx: &mut TabContext<'_>) {
        let range = cx.doc.volume.range();
        let speed = ((range[1] - range[0]) / 1000.0).max(1e-6);
        ui.horizontal(|ui| {
            ui.label("plot");
            ui.selectable_value(&mut self.two_d_plot, false, "value")
                .on_hover_text("the 1D transfer function over the histogram");
            ui.selectable_value(&mut self.two_d_plot, true, "value × gradient")
                .on_hover_text(
                    "the 2D transfer function's widgets over the value × gradient histogram",
                );
        });
        ui.heading("Transfer function");
        if !matches!(cx.doc.settings.classification, Classification::Lut(_)) {
            ui.label("A thesis transfer function is in use.");
            if ui.button("Convert to control points").clicked() {
                let c = cx.doc.settings.classification.clone();
                let points = (0..=16)
                    .map(|i| {
                        let v = range[0] + (range[1] - range[0]) * f64::from(i) / 16.0;
                        let [r, g, b, a] = c.eval(v, range);
                        ControlPoint {
                            value: v,
                            color: [r, g, b],
                            alpha: a,
                        }
                    })
                    .collect();
                cx.doc.settings.classification = Classification::Lut(TransferFunction { points });
            }
        }
        if let Classification::Lut(tf) = &mut cx.doc.settings.classification {
            ui.label(format!("{} control points", tf.points.len()));
            if let Some(i) = cx.tf_selected.filter(|&i| i < tf.points.len()) {
                let lo = if i > 0 {
                    tf.points[i - 1].value
                } else {
                    f64::MIN
                };
                let hi = tf.points.get(i + 1).map_or(f64::MAX, |q| q.value);
                let p = &mut tf.points[i];
                egui::Grid::new("point").num_columns(2).show(ui, |ui| {
                    ui.label("value");
                    ui.add(
                        egui::DragValue::new(&mut p.value)
                            .speed(speed)
                            .range(lo..=hi),
                    );
                    ui.end_row();
                    ui.label("opacity");
                    ui.add(
                        egui::DragValue::new(&mut p.alpha)
                            .speed(0.001)
                            .range(0.0..=1.0),
                    );
                    ui.end_row();
                    ui.label("colour");
                    let mut c = p.color.map(|x| x as f32);
                    if egui::color_picker::color_edit_button_rgb(ui, &mut c).changed() {
                        p.color = c.map(f64::from);
                    }
                    ui.end_row();
                });
                if ui.button("Delete point").clicked() {
                    tf.points.remove(i);
                    *cx.tf_selected = None;
                }
            } else {
                ui.label("click a point to edit it; double-click the plot to add one");
            }
            ui.horizontal(|ui| {
                ui.label("colormap");
                egui::ComboBox::from_id_salt("colormap")
                    .selected_text("apply…")
                    .show_ui(ui, |ui| {
                        for name in COLORMAPS {
                            if ui.button(name).clicked() {
                                let (a, b) = (
                                    tf.points.first().map_or(0.0, |p| p.value),
                                    tf.points.last().map_or(1.0, |p| p.value),
                                );
                                for p in &mut tf.points {
                                    let t = if b > a { (p.value - a) / (b - a) } else { 0.5 };
                                    if let Some(c) = colormap(name, t) {
                                        p.color = c;
                                    }
                                }
                            }
                        }
                    });
            });
        }
        ui.horizontal(|ui| {
            if ui
                .button("From histogram")
                .on_hover_text("replace with the default for this volume")
                .clicked()
            {
                cx.doc.settings.classification = Classification::Lut(
                    TransferFunction::from_histogram(cx.doc.volume.histogram()),
                );
                *cx.tf_selected = None;
            }
            if ui
                .add_enabled(self.view.is_some(), egui::Button::new("Full range"))
                .on_hover_text("the wheel zooms the value axis; shift- or middle-drag pans it")
                .clicked()
            {
                self.view = None;
            }
            egui::ComboBox::from_id_salt("ymax")
                .selected_text(format!("opacity axis {}", self.y_max))
                .show_ui(ui, |ui| {
                    for m in [1.0, 0.5, 0.2, 0.1, 0.05] {
                        ui.selectable_value(&mut self.y_max, m, format!("{m}"));
                    }
                });
        });
        ui.separator();
        ui.heading(format!(
            "Iso-surface layers ({}/{MAX_LAYERS})",
            cx.doc.settings.layers.len()
        ));
        let mut remove = None;
        for (i, l) in cx.doc.settings.layers.iter_mut().enumerate() {
            ui.horizontal(|ui| {
                ui.label(format!("{}", i + 1));
                ui.add(egui::DragValue::new(&mut l.value).speed(speed));
                let mut c = l.color.map(|x| x as f32);
                if egui::color_picker::color_edit_button_rgb(ui, &mut c).changed() {
                    l.color = c.map(f64::from);
                }
                ui.add(
                    egui::DragValue::new(&mut l.opacity)
                        .speed(0.005)
                        .range(0.0..=1.0)
                        .prefix("α "),
                );
                if ui.small_button("remove").clicked() {
                    remove = Some(i);
                }
            });
        }
        if let Some(i) = remove {
            cx.doc.settings.layers.remove(i);
        }
        if ui
            .add_enabled(
                cx.doc.settings.layers.len() < MAX_LAYERS,
                egui::Button::new("Add iso layer"),
            )
            .clicked()
        {
            let v = cx.doc.volume.histogram().quantile(0.9);
            cx.doc.add_iso_layer(v);
        }
        ui.separator();
        ui.heading("Shading");
        let sh = &mut cx.doc.settings.shading;
        ui.checkbox(&mut sh.enabled, "Blinn–Phong");
        egui::Grid::new("shading").num_columns(2).show(ui, |ui| {
            for (name, v, lo, hi) in [
                ("ambient", &mut sh.ambient, 0.0, 1.0),
                ("diffuse", &mut sh.diffuse, 0.0, 1.0),
                ("specular", &mut sh.specular, 0.0, 1.0),
                ("shininess", &mut sh.shininess, 1.0, 256.0),
            ] {
                ui.label(name);
                ui.add(egui::DragValue::new(v).speed(0.01).range(lo..=hi));
                ui.end_row();
            }
        });
        ui.separator();
        gradient_opacity_ui(ui, cx);
        ui.separator();
        let before = cx.doc.settings.tf2d.widgets.len();
        let visible = self.visible(cx.doc);
        self.two_d.side(ui, cx, visible);
        if cx.doc.settings.tf2d.widgets.len() > before {
            self.two_d_plot = true;
        }
    }
}

/// The gradient-opacity curve: points (gradient magnitude in data units per world unit, factor), added,
/// edited and removed; off when it has none.
fn gradient_opacity_ui(ui: &mut egui::Ui, cx: &mut TabContext<'_>) {
    use crate::transfer::{GradientPoint, MAX_GRADIENT_POINTS};
    let v = &cx.doc.volume;
    let span = (v.range()[1] - v.range()[0]).abs();
    // A gradient scale for new points: 5 % of the value range per voxel.
    let typical = 0.05 * span / v.spacing().min_element().max(f64::MIN_POSITIVE);
    let unit = format!("value/{}", v.placement().unit.short());
    let g = &mut cx.doc.settings.gradient_opacity;
    ui.heading(if g.is_off() {
        "Gradient opacity (off)".to_string()
    } else {
        format!("Gradient opacity ({} points)", g.points.len())
    })
    .on_hover_text(
        "each sample's opacity times a factor of the gradient magnitude: boundaries \
         between materials of equal value stand out (Slicer's and VTK's gradient opacity)",
    );
    let mut remove = None;
    egui::Grid::new("gradient opacity")
        .num_columns(3)
        .show(ui, |ui| {
            for (k, p) in g.points.iter_mut().enumerate() {
                ui.add(
                    egui::DragValue::new(&mut p.gradient)
                        .range(0.0..=f64::MAX)
                        .speed(typical * 0.01)
                        .prefix("gradient ")
                        .suffix(format!(" {unit}")),
                );
                ui.add(
                    egui::DragValue::new(&mut p.factor)
                        .range(0.0..=1.0)
                        .speed(0.01)
                        .prefix("× "),
                );
                if ui.small_button("remove").clicked() {
                    remove = Some(k);
                }
                ui.end_row();
            }
        });
    if let Some(k) = remove {
        g.points.remove(k);
    }
    // Dragging may put a point past its neighbour: keep them in order.
    g.points.sort_by(|a, b| a.gradient.total_cmp(&b.gradient));
    ui.horizontal(|ui| {
        let full = g.points.len() >= MAX_GRADIENT_POINTS;
        if ui
            .add_enabled(!full, egui::Button::new("Add point"))
            .clicked()
        {
            let next = g.points.last().map_or(0.0, |p| p.gradient + typical);
            let factor = if g.points.is_empty() { 0.0 } else { 1.0 };
            g.points.push(GradientPoint {
                gradient: next,
                factor,
            });
        }
        if ui.button("Off").clicked() {
            g.points.clear();
        }
    });
}
