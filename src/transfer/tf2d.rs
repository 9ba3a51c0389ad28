//! The 2D transfer function over (value, |∇f|) (Kniss, Kindlmann and Hansen 2002): widgets,
//! each a region of the value × gradient-magnitude plane with one colour and a peak opacity,
//! added to the 1D classification of every composited sample.
//!
//! A widget's opacity at (v, g) is `alpha × p(v, g)`: zero outside its gradient range
//! [g0, g1] (data units per world unit, as [`super::GradientOpacity`]); inside, a trapezoid over
//! the value, 0 at corner a, rising linearly to 1 at b, 1 up to c, falling to 0 at d. A
//! [`WidgetShape::Trapezoid`] keeps its corners at every gradient (a = b, c = d: a rectangle);
//! a [`WidgetShape::Triangle`] has them at b and c at g0 and widens linearly to a and d at g1,
//! Kniss's triangle (b = c: an apex), which picks out a boundary whose gradient grows as the
//! value moves away from the material's.
//!
//! Contributions at a point — the 1D classification and each widget — are combined as one
//! emitter: opacity `min(1, Σ αₖ)`, colour the opacity-weighted mean. Gradients above
//! `gradient_max`, the top of the table the GPU samples, are classified as at the top (the CPU
//! reference follows the same rule).

use serde::{Deserialize, Serialize};

/// At most this many widgets.
pub const MAX_WIDGETS: usize = 16;

/// Rows of the GPU's table along the gradient axis (its value axis is the 1D LUT's).
pub const GRADIENT_ROWS: usize = 256;

/// How a widget's value corners depend on the gradient.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WidgetShape {
    /// The same corners at every gradient in range.
    #[default]
    Trapezoid,
    /// Corners b, c at the lowest gradient, widening to a, d at the highest.
    Triangle,
}

/// One widget of a 2D transfer function.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Widget {
    pub shape: WidgetShape,
    /// Value corners a ≤ b ≤ c ≤ d (data units).
    pub value: [f64; 4],
    /// Gradient range g0 < g1 (data units per world unit).
    pub gradient: [f64; 2],
    /// Emission colour, linear RGB 0…1.
    pub color: [f64; 3],
    /// Peak opacity per voxel, 0…1.
    pub alpha: f64,
}

impl Widget {
    /// Every number finite, the corners in order, the gradient range non-empty and ≥ 0, colour
    /// and opacity in 0…1.
    pub fn validate(&self) -> Result<(), String> {
        let v = self.value;
        if v.iter().any(|x| !x.is_finite()) {
            return Err(format!("value corners {v:?} must be finite"));
        }
        if !(v[0] <= v[1] && v[1] <= v[2] && v[2] <= v[3]) {
            return Err(format!(
                "value corners {v:?} must not decrease (a ≤ b ≤ c ≤ d)"
            ));
        }
        let [g0, g1] = self.gradient;
        if !(g0.is_finite() && g1.is_finite() && g0 >= 0.0 && g1 > g0) {
            return Err(format!(
                "gradient range {g0} … {g1} must be finite, ≥ 0 and increasing"
            ));
        }
        if self.color.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return Err(format!("colour {:?} is not in [0, 1]", self.color));
        }
        if !(0.0..=1.0).contains(&self.alpha) {
            return Err(format!("opacity {} is not in [0, 1]", self.alpha));
        }
        Ok(())
    }

    /// The value corners at gradient `g` (inside the gradient range).
    #[must_use]
    pub fn corners_at(&self, g: f64) -> [f64; 4] {
        let [a, b, c, d] = self.value;
        match self.shape {
            WidgetShape::Trapezoid => self.value,
            WidgetShape::Triangle => {
                let [g0, g1] = self.gradient;
                let t = ((g - g0) / (g1 - g0)).clamp(0.0, 1.0);
                [b + t * (a - b), b, c, c + t * (d - c)]
            }
        }
    }

    /// The widget's opacity at (v, g).
    #[must_use]
    pub fn opacity(&self, v: f64, g: f64) -> f64 {
        let [g0, g1] = self.gradient;
        if !(g >= g0 && g <= g1) || self.alpha == 0.0 {
            return 0.0;
        }
        let [a, b, c, d] = self.corners_at(g);
        let p = if v < a || v > d {
            0.0
        } else if v < b {
            (v - a) / (b - a)
        } else if v <= c {
            1.0
        } else {
            (d - v) / (d - c)
        };
        self.alpha * p
    }
}

/// A 2D transfer function: widgets, and the top of the gradient axis the GPU's table covers.
/// No widgets: off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Tf2d {
    /// Top of the table's gradient axis (data units per world unit); higher gradients are
    /// classified as there.
    #[serde(default)]
    pub gradient_max: f64,
    #[serde(default)]
    pub widgets: Vec<Widget>,
}

impl Tf2d {
    /// Off: no widgets.
    #[must_use]
    pub fn is_off(&self) -> bool {
        self.widgets.is_empty()
    }

    /// At most [`MAX_WIDGETS`], each valid; `gradient_max` finite and > 0 when any widget is set.
    pub fn validate(&self) -> Result<(), String> {
        if self.widgets.len() > MAX_WIDGETS {
            return Err(format!(
                "at most {MAX_WIDGETS} 2D transfer function widgets, got {}",
                self.widgets.len()
            ));
        }
        if !(self.is_off() || self.gradient_max.is_finite() && self.gradient_max > 0.0) {
            return Err(format!(
                "gradient_max {} must be finite and > 0",
                self.gradient_max
            ));
        }
        for (i, w) in self.widgets.iter().enumerate() {
            w.validate().map_err(|m| format!("widget {}: {m}", i + 1))?;
        }
        Ok(())
    }

    /// The widgets' combined emission at (v, g): `(Σ αₖ cₖ, Σ αₖ)` before clamping, so that
    /// [`combine`] can add the 1D classification.
    #[must_use]
    pub fn sums(&self, v: f64, g: f64) -> ([f64; 3], f64) {
        let g = g.min(self.gradient_max);
        let mut rgb = [0.0; 3];
        let mut alpha = 0.0;
        for w in &self.widgets {
            let a = w.opacity(v, g);
            if a > 0.0 {
                for (c, wc) in rgb.iter_mut().zip(w.color) {
                    *c += a * wc;
                }
                alpha += a;
            }
        }
        (rgb, alpha)
    }

    /// The classification at (v, g) with the 1D classification's `base` there: both as one
    /// emitter (module docs).
    #[must_use]
    pub fn classify(&self, base: [f64; 4], v: f64, g: f64) -> [f64; 4] {
        let (rgb, alpha) = self.sums(v, g);
        combine(base, rgb, alpha)
    }

    /// The table the GPU samples: `GRADIENT_ROWS` rows (row j at gradient
    /// `j × gradient_max / (GRADIENT_ROWS − 1)`) of the 1D LUT's columns (`lut`, entries of the
    /// values `values[i]`), each combined with the widgets there; opacities per voxel.
    #[must_use]
    pub fn table(&self, lut: &[[f32; 4]], values: &[f64]) -> Vec<[f32; 4]> {
        use rayon::prelude::*;
        let rows = GRADIENT_ROWS;
        let mut out = vec![[0.0f32; 4]; rows * lut.len()];
        out.par_chunks_mut(lut.len().max(1))
            .enumerate()
            .for_each(|(j, row)| {
                let g = self.gradient_max * j as f64 / (rows - 1) as f64;
                for ((o, e), &v) in row.iter_mut().zip(lut).zip(values) {
                    *o = self.classify(e.map(f64::from), v, g).map(|c| c as f32);
                }
            });
        out
    }
}

/// `base` and widget sums `(Σ αₖ cₖ, Σ αₖ)` as one emitter.
#[must_use]
pub fn combine(base: [f64; 4], rgb: [f64; 3], alpha: f64) -> [f64; 4] {
    if alpha <= 0.0 {
        return base;
    }
    let total = base[3] + alpha;
    let mean = |k: usize| (base[3] * base[k] + rgb[k]) / total;
    [mean(0), mean(1), mean(2), total.min(1.0)]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn widget(shape: WidgetShape) -> Widget {
        Widget {
            shape,
            value: [100.0, 200.0, 300.0, 500.0],
            gradient: [10.0, 50.0],
            color: [1.0, 0.5, 0.0],
            alpha: 0.4,
        }
    }

    #[test]
    fn a_trapezoid_ramps_over_the_value_inside_its_gradient_range() {
        let w = widget(WidgetShape::Trapezoid);
        assert_eq!(w.opacity(250.0, 30.0), 0.4);
        assert!((w.opacity(150.0, 30.0) - 0.2).abs() < 1e-12);
        assert!((w.opacity(400.0, 10.0) - 0.2).abs() < 1e-12);
        assert_eq!(w.opacity(250.0, 9.9), 0.0);
        assert_eq!(w.opacity(250.0, 50.1), 0.0);
        assert_eq!(w.opacity(99.0, 30.0), 0.0);
        assert_eq!(w.opacity(501.0, 30.0), 0.0);
    }

    #[test]
    fn a_triangle_widens_with_the_gradient() {
        let w = widget(WidgetShape::Triangle);
        // At g0 only [b, c] is in; at g1 the whole trapezoid.
        assert_eq!(w.opacity(150.0, 10.0), 0.0);
        assert_eq!(w.opacity(250.0, 10.0), 0.4);
        assert!((w.opacity(150.0, 50.0) - 0.2).abs() < 1e-12);
        // Halfway up, a' = 150: 175 is halfway up the ramp.
        assert!((w.opacity(175.0, 30.0) - 0.2).abs() < 1e-12);
    }

    #[test]
    fn contributions_add_as_one_emitter_and_gradients_clamp_at_the_top() {
        let mut tf = Tf2d {
            gradient_max: 40.0,
            widgets: vec![widget(WidgetShape::Trapezoid)],
        };
        let base = [0.0, 0.0, 1.0, 0.2];
        let c = tf.classify(base, 250.0, 30.0);
        assert!((c[3] - 0.6).abs() < 1e-12);
        assert!((c[0] - 0.4 / 0.6).abs() < 1e-12 && (c[2] - 0.2 / 0.6).abs() < 1e-12);
        // Above the top (40) the widget is seen at 40, inside its range.
        assert_eq!(tf.classify(base, 250.0, 1e6), c);
        tf.widgets.push(widget(WidgetShape::Trapezoid));
        tf.widgets.push(widget(WidgetShape::Trapezoid));
        assert_eq!(
            tf.classify(base, 250.0, 30.0)[3],
            1.0,
            "opacity clamps at 1"
        );
        assert_eq!(
            tf.classify(base, 0.0, 30.0),
            base,
            "no widget: the 1D value"
        );
    }

    #[test]
    fn invalid_widgets_are_refused_with_what_is_wrong() {
        let ok = Tf2d {
            gradient_max: 100.0,
            widgets: vec![widget(WidgetShape::Triangle)],
        };
        assert!(ok.validate().is_ok());
        let bad = |f: fn(&mut Widget)| {
            let mut t = ok.clone();
            f(&mut t.widgets[0]);
            t.validate().expect_err("invalid")
        };
        assert!(bad(|w| w.value = [3.0, 2.0, 4.0, 5.0]).contains("must not decrease"));
        assert!(bad(|w| w.gradient = [5.0, 5.0]).contains("gradient range"));
        assert!(bad(|w| w.alpha = 2.0).contains("opacity"));
        assert!(bad(|w| w.color[1] = -0.1).contains("colour"));
        assert!(bad(|w| w.value[0] = f64::NAN).contains("finite"));
        let mut t = ok.clone();
        t.gradient_max = 0.0;
        assert!(t.validate().expect_err("top").contains("gradient_max"));
    }
}
