//! Classification: mapping data values to emission colour and opacity.
//!
//! A [`TransferFunction`] is piecewise linear between control points in data units (constant
//! beyond the first and last point). Opacity is "per voxel": the opacity of a slab one voxel
//! (the smallest spacing) thick; renderers correct it for their step length Δ as
//! α′ = 1 − (1 − α)^(Δ / voxel) ([`segment_opacity`]).
//!
//! The thesis's three simple transfer functions are here too (on the value normalized to the
//! volume's range, s ∈ [0, 1]): Eq. 4.7 `s × colour`, the graph of Fig. 4.6 (colour bands with a
//! separately assigned opacity ramp), and Eq. 4.8 `(s − 0.3) × 2 × colour`. Every classification
//! becomes a LUT for the GPU; the CPU reference evaluates it exactly.

pub mod import;
pub mod preintegrate;
pub mod preset;
pub mod tf2d;

pub use tf2d::Tf2d;

use serde::{Deserialize, Serialize};

/// The opacity of a segment `len` voxels long through a value whose opacity per voxel is
/// `alpha`: α′ = 1 − (1 − α)^len, opacity 1 kept opaque. The one place of the step rule (the GPU's
/// LUT, the CPU reference and pre-integration's tables use it).
#[must_use]
pub fn segment_opacity(alpha: f64, len: f64) -> f64 {
    if alpha >= 1.0 {
        1.0
    } else {
        -(len * (-alpha).ln_1p()).exp_m1()
    }
}

/// One control point: a data value, an emission colour (linear RGB, 0…1) and an opacity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ControlPoint {
    pub value: f64,
    pub color: [f64; 3],
    pub alpha: f64,
}

/// At most this many points in a gradient-opacity curve.
pub const MAX_GRADIENT_POINTS: usize = 8;

/// One point of a gradient-opacity curve: the factor at a gradient magnitude.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GradientPoint {
    /// |∇f| in data units per world unit (HU per mm for a CT in mm).
    pub gradient: f64,
    /// The factor on the opacity, 0…1.
    pub factor: f64,
}

/// Gradient-magnitude opacity, as Slicer's and VTK's gradient opacity: a piecewise-linear factor
/// over |∇f| (constant beyond the first and last points; where two points share a gradient, the
/// later one holds from there on) that multiplies each sample's opacity after its length
/// correction (a pre-integrated segment's opacity and colour alike), with the gradient shading
/// uses (`Shading::gradient_step`, `Shading::gradients`). No points: off (factor 1). Iso layers
/// keep their own opacity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct GradientOpacity {
    /// Sorted by gradient.
    pub points: Vec<GradientPoint>,
}

impl GradientOpacity {
    /// Off: no points.
    #[must_use]
    pub fn is_off(&self) -> bool {
        self.points.is_empty()
    }

    /// Build from points; sorts them (stably: points at one gradient keep their order) and
    /// checks every number.
    pub fn new(mut points: Vec<GradientPoint>) -> Result<Self, String> {
        let g = Self {
            points: {
                points.sort_by(|a, b| a.gradient.total_cmp(&b.gradient));
                points
            },
        };
        g.validate()?;
        Ok(g)
    }

    /// At most [`MAX_GRADIENT_POINTS`], gradients finite and ≥ 0 in order, factors in 0…1.
    pub fn validate(&self) -> Result<(), String> {
        if self.points.len() > MAX_GRADIENT_POINTS {
            return Err(format!(
                "at most {MAX_GRADIENT_POINTS} gradient opacity points, got {}",
                self.points.len()
            ));
        }
        for (i, p) in self.points.iter().enumerate() {
            if !(p.gradient.is_finite() && p.gradient >= 0.0) {
                return Err(format!(
                    "gradient opacity point {}: gradient {} must be finite and ≥ 0",
                    i + 1,
                    p.gradient
                ));
            }
            if !(0.0..=1.0).contains(&p.factor) {
                return Err(format!(
                    "gradient opacity point {}: factor {} is not in [0, 1]",
                    i + 1,
                    p.factor
                ));
            }
            if i > 0 && p.gradient < self.points[i - 1].gradient {
                return Err(format!(
                    "gradient opacity point {}: gradients must not decrease",
                    i + 1
                ));
            }
        }
        Ok(())
    }

    /// Whether the curve is 1 everywhere (off, or every factor 1): it changes nothing.
    #[must_use]
    pub fn is_identity(&self) -> bool {
        self.points.iter().all(|p| p.factor == 1.0)
    }

    /// The factor at gradient magnitude `g` (1 when off); the GPU's rule
    /// (`shaders/common/shading.wgsl` `gradient_factor`).
    #[must_use]
    pub fn eval(&self, g: f64) -> f64 {
        let Some(first) = self.points.first() else {
            return 1.0;
        };
        let mut f = first.factor;
        for w in self.points.windows(2) {
            let (a, b) = (w[0], w[1]);
            if g >= b.gradient {
                f = b.factor;
                continue;
            }
            if g > a.gradient {
                f = a.factor + (b.factor - a.factor) * (g - a.gradient) / (b.gradient - a.gradient);
            }
            break;
        }
        f
    }
}

/// Piecewise-linear colour and opacity over data values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TransferFunction {
    /// Sorted by value.
    pub points: Vec<ControlPoint>,
}

impl TransferFunction {
    /// Build from points; sorts them and checks every number.
    pub fn new(mut points: Vec<ControlPoint>) -> Result<Self, String> {
        for (i, p) in points.iter().enumerate() {
            if !p.value.is_finite() {
                return Err(format!("control point {i}: value must be finite"));
            }
            if !(0.0..=1.0).contains(&p.alpha) {
                return Err(format!(
                    "control point {i}: opacity {} is not in [0, 1]",
                    p.alpha
                ));
            }
            if p.color.iter().any(|c| !(0.0..=1.0).contains(c)) {
                return Err(format!(
                    "control point {i}: colour {:?} is not in [0, 1]",
                    p.color
                ));
            }
        }
        points.sort_by(|a, b| a.value.total_cmp(&b.value));
        Ok(Self { points })
    }

    /// A grey ramp from transparent at `lo` to `alpha` at `hi`.
    #[must_use]
    pub fn ramp(lo: f64, hi: f64, alpha: f64) -> Self {
        Self {
            points: vec![
                ControlPoint {
                    value: lo,
                    color: [1.0; 3],
                    alpha: 0.0,
                },
                ControlPoint {
                    value: hi,
                    color: [1.0; 3],
                    alpha,
                },
            ],
        }
    }

    /// A default for a volume never seen before, from its histogram: transparent up to half a
    /// standard deviation above the mean (air, background, most soft tissue in CT), rising through
    /// a warm colour to nearly white and 0.15 opacity per voxel at the 99.5th percentile.
    #[must_use]
    pub fn from_histogram(h: &crate::volume::Histogram) -> Self {
        let s = h.summary();
        let hi = h.quantile(0.995).max(h.min());
        let mut lo = (s.mean + 0.5 * s.std_dev).min(hi);
        if lo >= hi {
            lo = h.min();
        }
        let mid = 0.5 * (lo + hi);
        Self {
            points: vec![
                ControlPoint {
                    value: lo,
                    color: [0.8, 0.3, 0.2],
                    alpha: 0.0,
                },
                ControlPoint {
                    value: mid,
                    color: [0.95, 0.7, 0.5],
                    alpha: 0.03,
                },
                ControlPoint {
                    value: hi,
                    color: [1.0, 1.0, 0.95],
                    alpha: 0.15,
                },
            ],
        }
    }

    /// Insert a control point at `value` with the colour the function has there and opacity
    /// `alpha` (the function's own there when `None`; 0.1 in an empty function), after any points
    /// at the same value. Returns its index.
    pub fn insert_point(&mut self, value: f64, alpha: Option<f64>) -> usize {
        let [r, g, b, a] = self.eval(value);
        let alpha = alpha.unwrap_or(if self.points.is_empty() { 0.1 } else { a });
        let i = self.points.partition_point(|p| p.value <= value);
        self.points.insert(
            i,
            ControlPoint {
                value,
                color: [r, g, b],
                alpha,
            },
        );
        i
    }

    /// Colour and opacity at a data value.
    #[must_use]
    pub fn eval(&self, v: f64) -> [f64; 4] {
        let pts = &self.points;
        let Some(first) = pts.first() else {
            return [0.0; 4];
        };
        let rgba = |p: &ControlPoint| [p.color[0], p.color[1], p.color[2], p.alpha];
        if v <= first.value {
            return rgba(first);
        }
        let last = pts[pts.len() - 1];
        if v >= last.value {
            return rgba(&last);
        }
        // First point with value > v (exists since v < last.value).
        let k = pts.partition_point(|p| p.value <= v);
        let (a, b) = (pts[k - 1], pts[k]);
        let w = if b.value > a.value {
            (v - a.value) / (b.value - a.value)
        } else {
            1.0
        };
        let (ca, cb) = (rgba(&a), rgba(&b));
        std::array::from_fn(|i| ca[i] + (cb[i] - ca[i]) * w)
    }
}

impl TransferFunction {
    /// The one-sided limit at `v`: from below (`left`) or from above. They differ only at a jump,
    /// two points at one value (where [`Self::eval`] gives one of them: the first point's at the
    /// first value, else the last one's).
    #[must_use]
    pub fn eval_side(&self, v: f64, left: bool) -> [f64; 4] {
        let mut at = self.points.iter().filter(|p| p.value == v);
        let p = if left { at.next() } else { at.next_back() };
        p.map_or_else(
            || self.eval(v),
            |p| [p.color[0], p.color[1], p.color[2], p.alpha],
        )
    }
}

/// How samples are classified.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Classification {
    /// The 1D transfer function from control points (data units).
    Lut(TransferFunction),
    /// Thesis Eq. 4.7: RGBA = s × colour.
    ThesisScaled { color: [f64; 4] },
    /// Thesis Fig. 4.6: colour bands over s, with an opacity ramp assigned separately.
    ThesisGraph,
    /// Thesis Eq. 4.8: RGBA = clamp((s − 0.3) × 2) × colour, keeping s in 0.3…0.5 and above.
    ThesisWindow { color: [f64; 4] },
    /// Pure absorption and emission proportional to the value: extinction `density × s` per
    /// voxel, so α = 1 − exp(−density × s), with one colour (an X-ray-like projection; the
    /// classification whose integral has a closed form for smooth fields).
    Absorption { color: [f64; 3], density: f64 },
}

impl Classification {
    /// Whether every value is fully transparent (a TF without points, or whose points all have
    /// opacity 0: iso layers alone). Renderers then skip classifying samples.
    #[must_use]
    pub fn transparent(&self) -> bool {
        matches!(self, Self::Lut(tf) if tf.points.iter().all(|p| p.alpha == 0.0))
    }

    /// Colour and opacity of data value `v` for a volume whose range is `range`.
    #[must_use]
    pub fn eval(&self, v: f64, range: [f64; 2]) -> [f64; 4] {
        let s = normalized(v, range);
        match self {
            Self::Lut(tf) => tf.eval(v),
            Self::ThesisScaled { color } => color.map(|c| (c * s).clamp(0.0, 1.0)),
            Self::ThesisGraph => thesis_graph(s),
            Self::ThesisWindow { color } => {
                let k = ((s - 0.3) * 2.0).clamp(0.0, 1.0);
                color.map(|c| (c * k).clamp(0.0, 1.0))
            }
            Self::Absorption { color, density } => {
                [color[0], color[1], color[2], 1.0 - (-density * s).exp()]
            }
        }
    }

    /// [`Self::eval`] as a one-sided limit (see [`TransferFunction::eval_side`]; the other
    /// classifications are continuous).
    #[must_use]
    pub fn eval_side(&self, v: f64, range: [f64; 2], left: bool) -> [f64; 4] {
        match self {
            Self::Lut(tf) => tf.eval_side(v, left),
            _ => self.eval(v, range),
        }
    }

    /// `n` LUT entries covering the volume's range: entry i holds the classification of
    /// `lo + i (hi − lo) / (n − 1)`.
    #[must_use]
    pub fn lut(&self, range: [f64; 2], n: usize) -> Vec<[f32; 4]> {
        let n = n.max(2);
        (0..n)
            .map(|i| {
                let v = range[0] + (range[1] - range[0]) * i as f64 / (n - 1) as f64;
                self.eval(v, range).map(|c| c as f32)
            })
            .collect()
    }

    /// Whether no value has any opacity (the image is the background).
    #[must_use]
    pub fn is_transparent(&self, range: [f64; 2]) -> bool {
        match self {
            Self::Lut(tf) => tf.points.iter().all(|p| p.alpha == 0.0),
            _ => self.lut(range, 4096).iter().all(|e| e[3] == 0.0),
        }
    }
}

fn normalized(v: f64, [lo, hi]: [f64; 2]) -> f64 {
    if hi > lo {
        ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// Fig. 4.6: blue → green → yellow → red bands over s; opacity rises linearly from s = 0.1.
fn thesis_graph(s: f64) -> [f64; 4] {
    let stops = [
        (0.0, [0.0, 0.0, 1.0]),
        (0.33, [0.0, 1.0, 0.0]),
        (0.66, [1.0, 1.0, 0.0]),
        (1.0, [1.0, 0.0, 0.0]),
    ];
    let k = stops
        .partition_point(|(x, _)| *x <= s)
        .clamp(1, stops.len() - 1);
    let ((x0, c0), (x1, c1)) = (stops[k - 1], stops[k]);
    let w = ((s - x0) / (x1 - x0)).clamp(0.0, 1.0);
    let alpha = ((s - 0.1) / 0.9).clamp(0.0, 1.0);
    [
        c0[0] + (c1[0] - c0[0]) * w,
        c0[1] + (c1[1] - c0[1]) * w,
        c0[2] + (c1[2] - c0[2]) * w,
        alpha,
    ]
}

/// An iso-surface layer: a data value, a colour and an opacity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IsoLayer {
    pub value: f64,
    pub color: [f64; 3],
    pub opacity: f64,
}

/// Most iso layers in one render.
pub const MAX_LAYERS: usize = 4;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inserted_points_keep_the_function_and_the_order() {
        let mut tf = TransferFunction::ramp(0.0, 10.0, 0.5);
        let before = tf.eval(4.0);
        let i = tf.insert_point(4.0, None);
        assert_eq!(i, 1);
        assert_eq!(
            tf.eval(4.0),
            before,
            "colour and opacity unchanged where inserted"
        );
        assert_eq!(
            tf.eval(7.0),
            TransferFunction::ramp(0.0, 10.0, 0.5).eval(7.0)
        );
        let j = tf.insert_point(4.0, Some(0.9));
        assert_eq!(j, 2, "after the point at the same value");
        assert_eq!(tf.points[j].alpha, 0.9);
        let mut empty = TransferFunction::default();
        assert_eq!(empty.insert_point(1.0, None), 0);
        assert_eq!(empty.points[0].alpha, 0.1);
    }

    #[test]
    fn piecewise_linear_and_constant_beyond_the_ends() {
        let tf = TransferFunction::new(vec![
            ControlPoint {
                value: 100.0,
                color: [1.0, 0.0, 0.0],
                alpha: 0.2,
            },
            ControlPoint {
                value: 0.0,
                color: [0.0, 0.0, 1.0],
                alpha: 0.0,
            },
        ])
        .expect("valid");
        assert_eq!(tf.eval(-5.0), [0.0, 0.0, 1.0, 0.0]);
        assert_eq!(tf.eval(500.0), [1.0, 0.0, 0.0, 0.2]);
        let m = tf.eval(25.0);
        assert!(
            (m[0] - 0.25).abs() < 1e-12
                && (m[2] - 0.75).abs() < 1e-12
                && (m[3] - 0.05).abs() < 1e-12
        );
    }

    #[test]
    fn invalid_points_are_refused() {
        let p = |alpha| ControlPoint {
            value: 0.0,
            color: [0.5; 3],
            alpha,
        };
        assert!(TransferFunction::new(vec![p(1.5)]).is_err());
        assert!(
            TransferFunction::new(vec![ControlPoint {
                value: f64::NAN,
                ..p(0.1)
            }])
            .is_err()
        );
    }

    #[test]
    fn lut_samples_the_range_end_to_end() {
        let c = Classification::Lut(TransferFunction::ramp(0.0, 10.0, 1.0));
        let lut = c.lut([0.0, 10.0], 11);
        assert_eq!(lut.len(), 11);
        assert!((lut[5][3] - 0.5).abs() < 1e-6);
        assert_eq!(lut[10][3], 1.0);
    }

    #[test]
    fn thesis_window_keeps_only_values_above_0_3() {
        let c = Classification::ThesisWindow { color: [1.0; 4] };
        assert_eq!(c.eval(0.2, [0.0, 1.0])[3], 0.0);
        assert!((c.eval(0.4, [0.0, 1.0])[3] - 0.2).abs() < 1e-12);
        assert_eq!(c.eval(0.9, [0.0, 1.0])[3], 1.0);
    }
}
