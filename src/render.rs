//! What a rendering is, independent of who renders it: the settings every method shares, and the
//! geometry of the volume's box in render space. The CPU reference and every GPU method read the
//! same [`RenderSettings`] and follow the same rules, written down here once:
//!
//! - Render space is the volume's box, axis-aligned and centred on the origin, in world units:
//!   half-extents `dims × spacing / 2`. Voxel (i, j, k) has its centre at
//!   `(i + 0.5) × spacing − half`; texture coordinate u = (p + half) / (2 half).
//! - The ray is clipped to the box — the crop box ([`Crop`]) when one is set — to the kept side
//!   of each clip plane ([`Clip`], [`ray_span`]), and to t ≥ 0 (the camera may be inside). The
//!   interval
//!   [t0, t1] is cut into n = ⌈(t1 − t0)/Δ⌉ segments of length Δ (the last one shorter); if n
//!   exceeds `max_steps`, Δ grows to (t1 − t0)/`max_steps`. Segment i, [aᵢ, aᵢ + Lᵢ] with
//!   aᵢ = t0 + iΔ and Lᵢ = min(aᵢ + Δ, t1) − aᵢ, is sampled once ([`SampleAt`]): at its
//!   midpoint aᵢ + Lᵢ/2 (the midpoint rule, second order; the default), or at
//!   t0 + (i + j)Δ clamped to t1 (`start`: the left Riemann sum, first order). Jitter moves the
//!   sample within its segment by a per-pixel offset ([`sample_offset`]). The segment's opacity
//!   is corrected for its real length: α′ = 1 − (1 − α)^(Lᵢ / voxel).
//! - Adaptive sampling ([`Sampling::Adaptive`], midpoint samples, post-classified compositing
//!   with the 1D classification): a segment starting at aₖ = t0 + kΔ spans m = 2ʲ steps, m the
//!   multiplier of the macrocell holding aₖ ([`crate::skipping::StepGrid`]), halved until k is a
//!   multiple of m, so segments are aligned and a run of one-step segments is the fixed rule's;
//!   its length is Lₖ = min(aₖ + mΔ, t1) − aₖ and it is sampled at aₖ + offset · Lₖ. From a segment
//!   starting in a cell with nothing visible and no iso value the ray leaps to the first
//!   one-step segment whose sample lies past the cell (the samples leapt lie in the cell and are
//!   transparent; with iso layers the leap's last sample is taken, so brackets stay one step).
//! - Pre-integrated classification ([`Integration::Pre`], compositing only): the samples are
//!   the segments' ends, aᵢ and aᵢ + Lᵢ (t0 and t1 included; `sample_at` and jitter do not
//!   apply), and segment i contributes the integral of the classification along it with the
//!   value linear between them (`crate::transfer::preintegrate`; the reference exactly, the GPU
//!   from a table for the nominal step, a shorter segment scaling its optical depth). Shading
//!   uses the gradient at the segment's middle; iso hits inside a segment are composited before
//!   it.
//! - Front-to-back compositing with premultiplied colour: C += (1 − A) α′ c; A += (1 − A) α′;
//!   stop when A ≥ 1 − 0.5/255 (early termination, switchable). The background shows through:
//!   pixel = C + (1 − A) · background.
//! - Iso layers: between consecutive samples on opposite sides of the iso value (a value equal to
//!   it counts as above, so a crossing exactly at a sample is found once), the hit is refined
//!   by [`ISO_REFINEMENTS`] Illinois steps (regula falsi on the bracket's values, an end kept
//!   twice in a row having its value halved) and composited (shaded, with the layer's opacity) before the later sample.
//!   With midpoint samples the entry t0 and the exit t1 are tested too (t0 against the first
//!   sample, the last sample against t1 unless the ray terminated early), so no part of the ray
//!   goes untested.
//! - Gradient opacity ([`GradientOpacity`], compositing): each sample's corrected opacity
//!   (each pre-integrated segment's opacity and premultiplied colour) times the curve's factor
//!   at |∇f| in data units per world unit, ∇f the gradient shading uses at the sample (at the
//!   segment's middle when pre-integrated); a cap's opacity likewise.
//! - Shading (Blinn–Phong, headlight, two-sided): c · (ka + kd |n·l|) + ks |n·h|^shininess,
//!   with the gradient from central differences of step h voxels (or the analytic gradient in the
//!   reference) at the sample, or ([`Gradients::Precomputed`]) those of the eight voxel centres
//!   around it, interpolated trilinearly. A gradient below 1e-5 (normalized value per voxel) is not normalized: the sample is
//!   shaded as facing the light, c · (ka + kd).
//! - MIP / MinIP / average: the maximum, minimum or length-weighted mean of the value over the
//!   samples, classified, and composited once over the background.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::transfer::{Classification, GradientOpacity, IsoLayer, MAX_LAYERS, Tf2d};
use crate::volume::Volume;

/// How samples along a ray combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum BlendMode {
    #[default]
    Composite,
    Maximum,
    Minimum,
    Average,
}

impl BlendMode {
    #[must_use]
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "composite" => Self::Composite,
            "mip" | "maximum" => Self::Maximum,
            "minip" | "minimum" => Self::Minimum,
            "average" | "mean" => Self::Average,
            _ => return None,
        })
    }
}

/// Where in its segment each sample is taken (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SampleAt {
    /// At the segment's start, t0 + (i + j)Δ: the left Riemann sum, first order.
    Start,
    /// At the segment's midpoint, the shorter last segment included: second order.
    #[default]
    Mid,
}

impl SampleAt {
    pub const ALL: [Self; 2] = [Self::Start, Self::Mid];

    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Start => "start",
            Self::Mid => "mid",
        }
    }

    #[must_use]
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == s)
    }
}

/// With jitter and midpoint samples, the per-pixel offset spans this fraction of the segment,
/// centred on the midpoint (1: anywhere in the segment, stratified sampling).
pub const MID_JITTER_SPREAD: f64 = 1.0;

/// The sample's offset within its segment, as a fraction of the segment: `j` the pixel's jitter
/// in [0, 1), or `None` in deterministic mode. For [`SampleAt::Start`] it scales Δ; for
/// [`SampleAt::Mid`] the segment's real length.
#[must_use]
pub fn sample_offset(at: SampleAt, j: Option<f64>) -> f64 {
    match (at, j) {
        (SampleAt::Start, j) => j.unwrap_or(0.0),
        (SampleAt::Mid, None) => 0.5,
        (SampleAt::Mid, Some(j)) => 0.5 + MID_JITTER_SPREAD * (j - 0.5),
    }
}

/// Where the sample of segment `i` lies on [t0, t1] cut into segments of `dt`, for an offset from
/// [`sample_offset`].
#[must_use]
pub fn sample_t(at: SampleAt, t0: f64, t1: f64, dt: f64, i: u32, offset: f64) -> f64 {
    match at {
        SampleAt::Start => (t0 + (f64::from(i) + offset) * dt).min(t1),
        SampleAt::Mid => {
            let a = t0 + f64::from(i) * dt;
            a + offset * ((a + dt).min(t1) - a)
        }
    }
}

/// How a segment is classified.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Integration {
    /// Post-classification: the segment takes the classification of its one sample.
    #[default]
    Post,
    /// Pre-integrated classification (`crate::transfer::preintegrate`): the segment takes the
    /// integral of the classification along it, the value linear between its front and back
    /// samples. Compositing only (MIP, MinIP and average classify one value).
    Pre,
}

impl Integration {
    pub const ALL: [Self; 2] = [Self::Post, Self::Pre];

    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Post => "post",
            Self::Pre => "pre",
        }
    }

    #[must_use]
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == s)
    }
}

/// How long each segment is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Sampling {
    /// Every segment is one step Δ long (the last one shorter).
    #[default]
    Fixed,
    /// A segment spans 2ᵏ steps where the macrocells around its start bound the change of the
    /// classification along it ([`crate::skipping::StepGrid`]): long segments where the
    /// classified value cannot change by more than [`ADAPTIVE_TOLERANCE`] from the sample, one
    /// step at boundaries. Ray casting of post-classified compositing; elsewhere it is fixed.
    Adaptive,
    /// One step, and [`REFINE_STEPS`] sub-segments where the segment's or the next segment's
    /// sample has an opacity over one step above [`REFINE_OPACITY`] while the ray's opacity is
    /// below [`REFINE_BELOW_ALPHA`]: each sub-segment sampled at its middle (with jitter, at the
    /// place in it that puts the segment's own sample in its sub-segment) and shaded there, so
    /// the colour of a surface is taken near where its light comes from, not up to a step
    /// behind it. A 2D transfer function classifies each sub-segment with its own gradient, and
    /// gradient opacity scales each by its own gradient's factor (the opacity that decides
    /// whether a segment is refined is the composited one, the factor's included). Ray casting of
    /// post-classified compositing with no iso layers; elsewhere it is fixed
    /// ([`RenderSettings::refined`]).
    Refined,
}

/// Sub-segments of a refined segment ([`Sampling::Refined`]): odd, so that with the
/// deterministic offset (the middle) the segment's own sample is the middle sub-segment's, and
/// every sub-segment is sampled at its middle.
pub const REFINE_STEPS: u32 = 7;
const _: () = assert!(REFINE_STEPS % 2 == 1);

/// The opacity over one step of a segment's sample above which [`Sampling::Refined`] takes
/// sub-segments in it and in the segment before it.
pub const REFINE_OPACITY: f64 = 0.01;

/// The ray's opacity from which [`Sampling::Refined`] takes no more sub-segments: what lies
/// behind adds at most 5 % of the light (CT bone, 256², one step, eight sub-segments: 0.82 LSB
/// from the integral against 0.81 refining to the end, with a third fewer segments refined).
pub const REFINE_BELOW_ALPHA: f64 = 0.95;

impl Sampling {
    pub const ALL: [Self; 3] = [Self::Fixed, Self::Adaptive, Self::Refined];

    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Fixed => "fixed",
            Self::Adaptive => "adaptive",
            Self::Refined => "refined",
        }
    }

    #[must_use]
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == s)
    }
}

/// Adaptive sampling's bound: along a lengthened segment no point's classified contribution
/// (opacity per voxel, and opacity × colour, shaded or not) differs from the segment sample's
/// by more than this.
pub const ADAPTIVE_TOLERANCE: f64 = 0.5 / 255.0;

/// Where shading's gradients come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Gradients {
    /// Central differences at every sample (six more samples each).
    OnTheFly,
    /// Central differences once per voxel centre, interpolated trilinearly at the sample (one
    /// more sample each; on the GPU a gradient texture built when shading needs it). The
    /// default: on the CT bone preset it renders the same image (RMSE 0.1 LSB from on-the-fly)
    /// 1.4–1.5× faster once built (docs/PERFORMANCE.md).
    #[default]
    Precomputed,
}

impl Gradients {
    pub const ALL: [Self; 2] = [Self::OnTheFly, Self::Precomputed];

    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::OnTheFly => "on-the-fly",
            Self::Precomputed => "precomputed",
        }
    }

    #[must_use]
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|g| g.name() == s)
    }
}

/// Blinn–Phong parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Shading {
    pub enabled: bool,
    pub ambient: f64,
    pub diffuse: f64,
    pub specular: f64,
    pub shininess: f64,
    /// Central-difference step h in voxels.
    pub gradient_step: f64,
    pub gradients: Gradients,
}

impl Default for Shading {
    fn default() -> Self {
        Self {
            enabled: false,
            ambient: 0.3,
            diffuse: 0.7,
            specular: 0.3,
            shininess: 32.0,
            gradient_step: 1.0,
            gradients: Gradients::Precomputed,
        }
    }
}

/// Everything about a rendering except the volume and the camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RenderSettings {
    pub classification: Classification,
    pub layers: Vec<IsoLayer>,
    pub shading: Shading,
    pub blend: BlendMode,
    /// Step between samples in voxels (of the smallest spacing).
    pub step: f64,
    /// Where in its segment each sample is taken (post-classification).
    pub sample_at: SampleAt,
    /// Post-classified samples or pre-integrated segments.
    #[serde(default)]
    pub integration: Integration,
    /// Fixed or adaptive segment lengths.
    #[serde(default)]
    pub sampling: Sampling,
    pub jitter: bool,
    pub early_termination: bool,
    /// Bound on samples per ray.
    pub max_steps: u32,
    /// Linear RGB behind the volume.
    pub background: [f64; 3],
    /// The part of the box that is rendered.
    #[serde(default)]
    pub crop: Crop,
    /// Clip planes, and whether their cut faces are capped.
    #[serde(default)]
    pub clip: Clip,
    /// Gradient-magnitude opacity (compositing only; off by default).
    #[serde(default)]
    pub gradient_opacity: GradientOpacity,
    /// The 2D transfer function over (value, |∇f|), added to the classification of composited
    /// samples (off by default).
    #[serde(default)]
    pub tf2d: Tf2d,
}

/// At most this many clip planes.
pub const MAX_CLIP_PLANES: usize = 6;

/// A clip plane in render space: keeps the half-space n·p ≤ d (`normal` need not be unit; the
/// plane is n/|n| · p = d/|n|). Rays are clipped to the kept side as to the box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClipPlane {
    pub normal: [f64; 3],
    pub d: f64,
}

impl ClipPlane {
    /// `NX,NY,NZ,D`; the message names what is wrong.
    pub fn parse(s: &str) -> Result<Self, String> {
        let v: Vec<f64> = s
            .split(',')
            .map(|t| t.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| format!("clip plane '{s}' is not four numbers like 0,0,1,0"))?;
        let [x, y, z, d] = v[..] else {
            return Err(format!(
                "clip plane '{s}' has {} numbers; it needs four, NX,NY,NZ,D",
                v.len()
            ));
        };
        let p = Self {
            normal: [x, y, z],
            d,
        };
        p.validate()?;
        Ok(p)
    }

    /// A finite, non-zero normal and a finite offset.
    pub fn validate(&self) -> Result<(), String> {
        let n = DVec3::from_array(self.normal);
        if !(n.is_finite() && self.d.is_finite()) {
            return Err(format!(
                "clip plane {:?}, d = {}: every number must be finite",
                self.normal, self.d
            ));
        }
        if n.length() < 1e-12 {
            return Err(format!(
                "clip plane {:?}: the normal must not be zero",
                self.normal
            ));
        }
        Ok(())
    }

    /// The unit normal and the offset along it.
    #[must_use]
    pub fn unit(&self) -> (DVec3, f64) {
        let n = DVec3::from_array(self.normal);
        let len = n.length();
        (n / len, self.d / len)
    }

    /// The plane through `point` with unit normal `normal`, keeping the side it points away from.
    #[must_use]
    pub fn through(point: DVec3, normal: DVec3) -> Self {
        let n = normal.normalize_or(DVec3::Z);
        Self {
            normal: n.to_array(),
            d: n.dot(point),
        }
    }
}

/// Clip planes and capping: with `cap`, where a ray enters the kept part through a clip plane
/// (not through the box or the crop box) the cut face is drawn as a surface before the volume
/// behind it (compositing only): the innermost iso layer containing the point (the one with the
/// largest value at or below the point's value) with its colour and opacity, then the
/// classification of the point's value (its colour, its opacity as a surface's), each shaded
/// with the plane's normal when shading is on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Clip {
    #[serde(default)]
    pub planes: Vec<ClipPlane>,
    #[serde(default)]
    pub cap: bool,
}

impl Clip {
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.planes.is_empty()
    }

    pub fn validate(&self) -> Result<(), String> {
        if self.planes.len() > MAX_CLIP_PLANES {
            return Err(format!(
                "at most {MAX_CLIP_PLANES} clip planes, got {}",
                self.planes.len()
            ));
        }
        for (i, p) in self.planes.iter().enumerate() {
            p.validate()
                .map_err(|m| format!("clip plane {}: {m}", i + 1))?;
        }
        Ok(())
    }
}

/// Where a ray is rendered: [t0, t1] inside the box, the crop box and the clip planes, and the
/// clip plane it enters through (the cut face a cap draws), if it enters through one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Span {
    pub t0: f64,
    pub t1: f64,
    pub entry_plane: Option<usize>,
}

/// The span of a ray inside the crop box of `geo` and the clip planes; `None` when nothing of it
/// is kept. A plane the ray runs parallel to (|n·d| < 1e-12) keeps all or nothing of it.
#[must_use]
pub fn ray_span(
    geo: &BoxGeometry,
    crop: &Crop,
    clip: &Clip,
    origin: DVec3,
    dir: DVec3,
) -> Option<Span> {
    let (lo, hi) = geo.crop_bounds(crop);
    let (mut t0, mut t1) = ray_aabb(origin, dir, lo, hi)?;
    let mut entry_plane = None;
    for (k, p) in clip.planes.iter().enumerate() {
        let (n, d) = p.unit();
        let denom = n.dot(dir);
        let num = d - n.dot(origin);
        if denom.abs() < 1e-12 {
            if num < 0.0 {
                return None;
            }
            continue;
        }
        let t = num / denom;
        if denom < 0.0 {
            if t > t0 {
                t0 = t;
                entry_plane = Some(k);
            }
        } else {
            t1 = t1.min(t);
        }
    }
    (t1 > t0).then_some(Span {
        t0,
        t1,
        entry_plane,
    })
}

/// An axis-aligned crop box: per volume axis, the kept interval as fractions of the box (0 the
/// first voxel's outer face, 1 the last one's). Rays are clipped to it exactly as to the box, so
/// what lies outside is never sampled; the full box, the default, renders bit for bit as no crop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Crop {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
}

impl Default for Crop {
    fn default() -> Self {
        Self::FULL
    }
}

impl Crop {
    pub const FULL: Self = Self {
        lo: [0.0; 3],
        hi: [1.0; 3],
    };

    #[must_use]
    pub fn is_full(&self) -> bool {
        *self == Self::FULL
    }

    /// `X0,X1,Y0,Y1,Z0,Z1`, fractions of each axis; the message names what is wrong.
    pub fn parse(s: &str) -> Result<Self, String> {
        let v: Vec<f64> = s
            .split(',')
            .map(|t| t.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| format!("crop '{s}' is not six numbers like 0,1,0,1,0.5,1"))?;
        let [x0, x1, y0, y1, z0, z1] = v[..] else {
            return Err(format!(
                "crop '{s}' has {} numbers; it needs six, X0,X1,Y0,Y1,Z0,Z1",
                v.len()
            ));
        };
        let c = Self {
            lo: [x0, y0, z0],
            hi: [x1, y1, z1],
        };
        c.validate()?;
        Ok(c)
    }

    /// Each axis's interval inside [0, 1] and not empty.
    pub fn validate(&self) -> Result<(), String> {
        for (a, name) in ["x", "y", "z"].iter().enumerate() {
            let (lo, hi) = (self.lo[a], self.hi[a]);
            if !(lo.is_finite() && hi.is_finite() && (0.0..=1.0).contains(&lo) && hi <= 1.0) {
                return Err(format!(
                    "crop along {name}: {lo} … {hi} must lie within 0 … 1 (fractions of the axis)"
                ));
            }
            if hi <= lo {
                return Err(format!(
                    "crop along {name}: {lo} … {hi} keeps nothing (the second must be larger)"
                ));
            }
        }
        Ok(())
    }
}

impl RenderSettings {
    /// Whether gradient opacity applies: a curve is set, and compositing.
    #[must_use]
    pub fn gradient_opacity_on(&self) -> bool {
        !self.gradient_opacity.is_off() && self.blend == BlendMode::Composite
    }

    /// Whether the 2D transfer function classifies samples: it has widgets, and compositing (MIP,
    /// MinIP and average classify their one value with the 1D classification).
    #[must_use]
    pub fn tf2d_on(&self) -> bool {
        !self.tf2d.is_off() && self.blend == BlendMode::Composite
    }

    /// Whether samples need the gradient: shading, gradient opacity or the 2D transfer function.
    #[must_use]
    pub fn needs_gradients(&self) -> bool {
        self.shading.enabled || self.gradient_opacity_on() || self.tf2d_on()
    }

    /// Whether segments are adaptive: asked for, with midpoint samples (a long segment sampled
    /// at its start would carry the first-order rule's bias m times as far), and post-classified
    /// compositing with the 1D classification (a 2D transfer function or gradient opacity
    /// depends on gradients, which the cells do not bound).
    #[must_use]
    pub fn adaptive(&self) -> bool {
        self.sampling == Sampling::Adaptive && self.midpoint_1d_compositing()
    }

    /// Whether segments are refined ([`Sampling::Refined`]): asked for, with midpoint samples,
    /// post-classified compositing, and no iso layers (whose crossings are bracketed by
    /// one-step sample pairs); a 2D transfer function and gradient opacity apply per
    /// sub-segment.
    #[must_use]
    pub fn refined(&self) -> bool {
        self.sampling == Sampling::Refined && self.midpoint_compositing() && self.layers.is_empty()
    }

    /// Midpoint samples and post-classified compositing with the 1D classification: where
    /// adaptive segments apply.
    fn midpoint_1d_compositing(&self) -> bool {
        self.midpoint_compositing() && !self.tf2d_on() && !self.gradient_opacity_on()
    }

    /// Midpoint samples and post-classified compositing.
    fn midpoint_compositing(&self) -> bool {
        self.sample_at == SampleAt::Mid
            && self.blend == BlendMode::Composite
            && self.integration == Integration::Post
    }

    /// Whether segments are pre-integrated: asked for, and compositing, without a 2D transfer
    /// function (whose samples are classified one by one; [`Self::validate`] refuses the pair).
    #[must_use]
    pub fn pre_integrated(&self) -> bool {
        self.integration == Integration::Pre
            && self.blend == BlendMode::Composite
            && !self.tf2d_on()
    }

    /// The classification of a composited sample of value `v` and gradient magnitude `g` (data
    /// units per world unit) in a volume of range `range`: the 1D classification, with the 2D
    /// transfer function's widgets when it is on.
    #[must_use]
    pub fn classify(&self, v: f64, g: f64, range: [f64; 2]) -> [f64; 4] {
        let base = self.classification.eval(v, range);
        if self.tf2d_on() {
            self.tf2d.classify(base, v, g)
        } else {
            base
        }
    }
}

/// Default bound on samples per ray.
pub const DEFAULT_MAX_STEPS: u32 = 16_384;

/// Opacity at which a ray stops: less than half an 8-bit step of light is left.
pub const TERMINATION_ALPHA: f64 = 1.0 - 0.5 / 255.0;

/// Illinois (modified regula falsi) steps that refine an iso-surface hit.
pub const ISO_REFINEMENTS: u32 = 4;

/// Gradients shorter than this (normalized value per voxel) are not normalized.
pub const MIN_GRADIENT: f64 = 1e-5;

impl RenderSettings {
    /// Settings with a classification and the defaults for the rest.
    #[must_use]
    pub fn new(classification: Classification) -> Self {
        Self {
            classification,
            layers: Vec::new(),
            shading: Shading::default(),
            blend: BlendMode::Composite,
            step: 0.5,
            sample_at: SampleAt::Mid,
            integration: Integration::Post,
            sampling: Sampling::Fixed,
            jitter: true,
            early_termination: true,
            max_steps: DEFAULT_MAX_STEPS,
            background: [0.0; 3],
            crop: Crop::FULL,
            clip: Clip::default(),
            gradient_opacity: GradientOpacity::default(),
            tf2d: Tf2d::default(),
        }
    }

    /// Check every number; the message names the bad setting.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.step.is_finite() && self.step > 0.0) {
            return Err(format!(
                "step must be a positive number of voxels, got {}",
                self.step
            ));
        }
        if self.max_steps == 0 {
            return Err("max steps must be at least 1".into());
        }
        if self.layers.len() > MAX_LAYERS {
            return Err(format!(
                "at most {MAX_LAYERS} iso layers, got {}",
                self.layers.len()
            ));
        }
        for (i, l) in self.layers.iter().enumerate() {
            if !l.value.is_finite() || !(0.0..=1.0).contains(&l.opacity) {
                return Err(format!(
                    "iso layer {i}: value must be finite and opacity in [0, 1]"
                ));
            }
        }
        let s = &self.shading;
        if !(s.gradient_step.is_finite() && s.gradient_step > 0.0) {
            return Err(format!(
                "gradient step must be positive, got {}",
                s.gradient_step
            ));
        }
        if [s.ambient, s.diffuse, s.specular, s.shininess]
            .iter()
            .any(|v| !v.is_finite() || *v < 0.0)
        {
            return Err("shading coefficients must be finite and non-negative".into());
        }
        self.crop.validate()?;
        self.clip.validate()?;
        self.gradient_opacity.validate()?;
        self.tf2d
            .validate()
            .map_err(|m| format!("2D transfer function: {m}"))?;
        if self.integration == Integration::Pre && !self.tf2d.is_off() {
            return Err(
                "pre-integrated segments take a 1D transfer function; with a 2D transfer \
                        function use post-classified samples (integration = post)"
                    .into(),
            );
        }
        Ok(())
    }
}

/// The box of a volume in render space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxGeometry {
    pub dims: [usize; 3],
    pub spacing: DVec3,
    /// Half-extents of the box.
    pub half: DVec3,
}

impl BoxGeometry {
    #[must_use]
    pub fn new(dims: [usize; 3], spacing: DVec3) -> Self {
        let n = DVec3::new(dims[0] as f64, dims[1] as f64, dims[2] as f64);
        Self {
            dims,
            spacing,
            half: n * spacing * 0.5,
        }
    }

    #[must_use]
    pub fn of(volume: &Volume) -> Self {
        Self::new(volume.dims(), volume.spacing())
    }

    /// Radius of the bounding sphere.
    #[must_use]
    pub fn radius(&self) -> f64 {
        self.half.length()
    }

    /// Length of one voxel step: the smallest spacing.
    #[must_use]
    pub fn voxel(&self) -> f64 {
        self.spacing.min_element()
    }

    /// The crop box in render space, `(lo, hi)`; the box itself, bit for bit, for the full crop.
    #[must_use]
    pub fn crop_bounds(&self, crop: &Crop) -> (DVec3, DVec3) {
        let size = 2.0 * self.half;
        (
            -self.half + size * DVec3::from_array(crop.lo),
            -self.half + size * DVec3::from_array(crop.hi),
        )
    }

    /// Continuous voxel coordinate (voxel centres at integers) of a render-space point.
    #[must_use]
    pub fn voxel_from_render(&self, p: DVec3) -> DVec3 {
        (p + self.half) / self.spacing - DVec3::splat(0.5)
    }
}

/// Entry and exit of a ray through an axis-aligned box centred on the origin, clipped to t ≥ 0;
/// `None` when the ray misses. Direction components near zero are replaced by a tiny value of
/// the same sign, so no division by zero occurs (the slab test stays finite).
#[must_use]
pub fn ray_box(origin: DVec3, dir: DVec3, half: DVec3) -> Option<(f64, f64)> {
    ray_aabb(origin, dir, -half, half)
}

/// Entry and exit of a ray through the axis-aligned box `[lo, hi]`, as [`ray_box`].
#[must_use]
pub fn ray_aabb(origin: DVec3, dir: DVec3, lo: DVec3, hi: DVec3) -> Option<(f64, f64)> {
    const EPS: f64 = 1e-12;
    let safe = |d: f64| {
        if d.abs() < EPS {
            if d < 0.0 { -EPS } else { EPS }
        } else {
            d
        }
    };
    let inv = DVec3::new(1.0 / safe(dir.x), 1.0 / safe(dir.y), 1.0 / safe(dir.z));
    let ta = (lo - origin) * inv;
    let tb = (hi - origin) * inv;
    let t0 = ta.min(tb).max_element().max(0.0);
    let t1 = ta.max(tb).min_element();
    (t1 > t0).then_some((t0, t1))
}

/// The segmentation of [t0, t1] described in the module docs: (number of segments, step).
#[must_use]
pub fn segments(t0: f64, t1: f64, step: f64, max_steps: u32) -> (u32, f64) {
    let len = t1 - t0;
    let n = (len / step).ceil();
    if n > f64::from(max_steps) {
        (max_steps, len / f64::from(max_steps))
    } else {
        // At least one segment for a non-empty interval.
        ((n as u32).max(1), step)
    }
}

/// Deterministic per-pixel jitter in [0, 1): an interleaved-gradient blue-noise-like pattern
/// (Jimenez 2014); the GPU evaluates the same formula in f32.
#[must_use]
pub fn jitter(x: u32, y: u32) -> f64 {
    let v = 52.982_918_9 * (0.067_110_56 * f64::from(x) + 0.005_837_15 * f64::from(y)).fract();
    v.fract()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_box_handles_axis_aligned_inside_and_missing_rays() {
        let h = DVec3::ONE;
        let (t0, t1) = ray_box(DVec3::new(0.0, -5.0, 0.0), DVec3::Y, h).expect("hit");
        assert!((t0 - 4.0).abs() < 1e-12 && (t1 - 6.0).abs() < 1e-12);
        let (t0, t1) = ray_box(DVec3::ZERO, DVec3::X, h).expect("inside");
        assert!(t0 == 0.0 && (t1 - 1.0).abs() < 1e-12);
        assert!(ray_box(DVec3::new(0.0, 2.0, -5.0), DVec3::Z, h).is_none());
        assert!(
            ray_box(DVec3::new(0.0, 0.0, 5.0), DVec3::Z, h).is_none(),
            "pointing away"
        );
    }

    #[test]
    fn segments_tile_the_interval_and_respect_the_bound() {
        let (n, dt) = segments(0.0, 1.0, 0.3, 100);
        assert_eq!((n, dt), (4, 0.3));
        let (n, dt) = segments(0.0, 1.0, 1e-9, 1000);
        assert_eq!(n, 1000);
        assert!((dt - 1e-3).abs() < 1e-15);
    }

    #[test]
    fn jitter_is_in_unit_interval() {
        for x in 0..64 {
            for y in 0..64 {
                let j = jitter(x, y);
                assert!((0.0..1.0).contains(&j));
            }
        }
    }
}
