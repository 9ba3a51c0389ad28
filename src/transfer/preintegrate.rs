//! Pre-integrated classification (Engel, Kraus, Ertl 2001): a ray segment is classified as a
//! whole, from its front and back values, assuming the value varies linearly between them,
//! instead of from one sample.
//!
//! The model is the post-classified one's (`crate::render`): a value v has opacity α(v) per
//! voxel, i.e. extinction τ(v) = −ln(1 − α(v)) per voxel, and emits colour c(v) in proportion to
//! its extinction. A segment of length L voxels from value f to value b has
//!
//! ```text
//! T(x) = ∫₀ˣ τ(v(y)) dy,   α = 1 − e^{−T(L)},   C = ∫₀ᴸ c(v(x)) τ(v(x)) e^{−T(x)} dx
//! ```
//!
//! (premultiplied colour C). [`segment`] evaluates this exactly for the CPU reference: the value
//! interval is cut where the classification bends ([`breakpoints`]); on each piece α and c are
//! linear, T has a closed form, and integrating by parts, ∫ c τ e^{−T} = [−c e^{−T}] +
//! c′ ∫ e^{−T}, leaves a smooth integrand for Gauss–Legendre quadrature.
//!
//! [`PreTable`] is what the GPU looks up: `size` × `size` entries for segments of the nominal
//! step between the table's nodes (front value along x, back value along y), filtered
//! bilinearly. Built in O(size²): the value range between two nodes is a *cell*; its mean
//! extinction is exact (closed form) and its colour the extinction-weighted mean, so a segment
//! crossing k cells is k uniform sub-segments of length L/k, composited front to back with a
//! sliding window (prefix and suffix composites in blocks of k; no subtraction, so opacities
//! near 1 stay exact). Opacity is exact at the nodes; colour is exact where the colour is
//! constant over each cell. A segment of another length L′ (the last one of a ray) scales the
//! optical depth, which is exact for opacity: α′ = 1 − (1 − α)^{L′/L}, and keeps the segment's
//! mean colour, C′ = C α′/α.

use rayon::prelude::*;

use super::{Classification, segment_opacity};
use crate::volume::{Volume, VoxelType};

/// Most nodes along each axis of a table (1024² entries, 16 MiB in f32 RGBA).
pub const MAX_TABLE: usize = 1024;

/// The table size for a volume: one node per stored value for integer data with at most
/// [`MAX_TABLE`] distinct values in its range (8-bit data: one row per value), else
/// [`MAX_TABLE`] nodes over the range.
#[must_use]
pub fn table_size(volume: &Volume) -> usize {
    table_size_for(
        volume.voxel_type(),
        volume.range(),
        volume.value_map().slope,
    )
}

/// [`table_size`] for a volume of type `ty`, data range `range` and value-map slope `slope`
/// (a volume not loaded whole: a bricked store).
#[must_use]
pub fn table_size_for(ty: VoxelType, range: [f64; 2], slope: f64) -> usize {
    let [lo, hi] = range;
    let slope = slope.abs();
    match ty {
        VoxelType::F32 => MAX_TABLE,
        _ if slope > 0.0 => {
            let values = ((hi - lo) / slope).round() + 1.0;
            if values.is_finite() {
                (values as usize).clamp(2, MAX_TABLE)
            } else {
                MAX_TABLE
            }
        }
        _ => MAX_TABLE,
    }
}

/// Data values (sorted, in `range`, its ends included) between which the classification's colour
/// and opacity are linear: exactly for transfer functions and the thesis's three, to within
/// about 1e-6 for the absorption model (whose opacity curves; its range is cut in 256).
#[must_use]
pub fn breakpoints(c: &Classification, range: [f64; 2]) -> Vec<f64> {
    let [lo, hi] = range;
    let at = |s: f64| lo + s * (hi - lo);
    // Where a channel c·k(s) reaches 1 and is clamped, k(s) = a + b s.
    let clamps = |colour: &[f64], a: f64, b: f64| -> Vec<f64> {
        colour
            .iter()
            .filter(|&&ch| ch > 1.0)
            .map(|&ch| (1.0 / ch - a) / b)
            .collect()
    };
    let mut s: Vec<f64> = match c {
        Classification::Lut(tf) => tf.points.iter().map(|p| p.value).collect(),
        Classification::ThesisScaled { color } => {
            clamps(color, 0.0, 1.0).into_iter().map(at).collect()
        }
        Classification::ThesisGraph => [0.1, 0.33, 0.66].map(at).to_vec(),
        Classification::ThesisWindow { color } => {
            let mut v = vec![0.3, 0.8];
            v.extend(clamps(color, -0.6, 2.0));
            v.into_iter().map(at).collect()
        }
        Classification::Absorption { .. } => (1..256).map(|i| at(f64::from(i) / 256.0)).collect(),
    };
    s.extend([lo, hi]);
    s.retain(|v| v.is_finite() && *v >= lo && *v <= hi);
    s.sort_by(f64::total_cmp);
    s.dedup();
    s
}

/// The mean of −ln(1 − α) for α uniform on [a, b] (0 ≤ a, b ≤ 1): a piece's optical depth per
/// voxel. Infinite only when the whole interval is opaque.
#[must_use]
pub fn mean_extinction(a: f64, b: f64) -> f64 {
    let (lo, hi) = (a.min(b), a.max(b));
    if lo >= 1.0 {
        return f64::INFINITY;
    }
    let d = hi - lo;
    let m = 0.5 * (lo + hi);
    if d <= 1e-4 * (1.0 - m) {
        // −ln(1 − m) plus the curvature term (the next one is O(d⁴)).
        let u = 1.0 - m;
        return -(-m).ln_1p() + d * d / (24.0 * u * u);
    }
    // ∫ −ln u du = −(u ln u − u), u = 1 − α.
    let g = |alpha: f64| {
        let u = 1.0 - alpha;
        if u > 0.0 {
            u * (-alpha).ln_1p() - u
        } else {
            0.0
        }
    };
    // u runs from 1 − lo down to 1 − hi as α rises.
    (g(hi) - g(lo)) / d
}

/// Gauss–Legendre nodes and weights on [−1, 1], 8 points.
const GL8: [(f64, f64); 8] = [
    (-0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
    (-0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (-0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (-0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
];

/// ∫ₐᵇ f by 8-point Gauss–Legendre on `m` equal parts.
fn quadrature(a: f64, b: f64, m: usize, f: impl Fn(f64) -> f64) -> f64 {
    let h = (b - a) / m as f64;
    (0..m)
        .map(|i| {
            let c = a + (i as f64 + 0.5) * h;
            GL8.iter()
                .map(|&(x, w)| w * f(c + 0.5 * h * x))
                .sum::<f64>()
                * 0.5
                * h
        })
        .sum()
}

/// Premultiplied colour and opacity of a piece `len` voxels long over which opacity per voxel
/// and colour are linear (a0 → a1, c0 → c1), exactly (see the module docs).
#[must_use]
pub fn piece(a0: f64, a1: f64, c0: [f64; 3], c1: [f64; 3], len: f64) -> [f64; 4] {
    if (a0 <= 0.0 && a1 <= 0.0) || len <= 0.0 {
        return [0.0; 4];
    }
    if a0 >= 1.0 && a1 >= 1.0 {
        // Opaque from the entry on.
        return [c0[0], c0[1], c0[2], 1.0];
    }
    // Optical depth from the start to x.
    let depth = |x: f64| {
        if x <= 0.0 {
            0.0
        } else {
            x * mean_extinction(a0, a0 + (a1 - a0) * x / len)
        }
    };
    let end = (-depth(len)).exp();
    let colour_varies = c0 != c1;
    let integral = if colour_varies {
        // Parts small enough that e^{−T} changes by at most e^{−1/2} across one.
        let m = ((depth(len) / 0.5).ceil() as usize).clamp(1, 256);
        quadrature(0.0, len, m, |x| (-depth(x)).exp())
    } else {
        0.0
    };
    let mut out = [0.0, 0.0, 0.0, 1.0 - end];
    for k in 0..3 {
        out[k] = c0[k] - c1[k] * end + (c1[k] - c0[k]) / len * integral;
    }
    out
}

/// `front` over `back`, premultiplied.
#[must_use]
pub fn over(front: [f64; 4], back: [f64; 4]) -> [f64; 4] {
    let t = 1.0 - front[3];
    std::array::from_fn(|k| front[k] + t * back[k])
}

/// The exact segment integral (module docs): premultiplied colour and opacity of a segment
/// `len` voxels long whose value runs linearly from `front` to `back`; `bends` from
/// [`breakpoints`].
#[must_use]
pub fn segment(
    c: &Classification,
    range: [f64; 2],
    bends: &[f64],
    front: f64,
    back: f64,
    len: f64,
) -> [f64; 4] {
    let rgba = |v: f64| c.eval(v, range);
    if front == back || len <= 0.0 {
        let e = rgba(front);
        let a = segment_opacity(e[3], len);
        return [e[0] * a, e[1] * a, e[2] * a, a];
    }
    let (lo, hi) = (front.min(back), front.max(back));
    let mut cuts: Vec<f64> = bends
        .iter()
        .copied()
        .filter(|&v| v > lo && v < hi)
        .collect();
    if back < front {
        cuts.reverse();
    }
    let per_value = len / (back - front).abs();
    // Each piece takes the one-sided limits from inside it (they differ at a jump of the TF).
    let rising = back > front;
    let inner = |v: f64, at_start: bool| c.eval_side(v, range, at_start != rising);
    let mut acc = [0.0; 4];
    let mut s0 = front;
    for s1 in cuts.into_iter().chain(std::iter::once(back)) {
        let (e0, e1) = (inner(s0, true), inner(s1, false));
        let p = piece(
            e0[3],
            e1[3],
            [e0[0], e0[1], e0[2]],
            [e1[0], e1[1], e1[2]],
            (s1 - s0).abs() * per_value,
        );
        acc = over(acc, p);
        if acc[3] >= 1.0 {
            break;
        }
        s0 = s1;
    }
    acc
}

/// The table the GPU looks up (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct PreTable {
    /// Nodes per axis.
    pub size: usize,
    /// The segment length (voxels) the entries are for.
    pub step: f64,
    /// Data values of the first and last node.
    pub domain: [f64; 2],
    /// Premultiplied RGB and opacity; entry (front i, back j) at `i + size · j`.
    pub entries: Vec<[f32; 4]>,
    /// Per node: whether any entry filtering at that node can touch has opacity (the node's own
    /// value, or the cell above it). Skipping's occupancy uses it.
    pub visible: Vec<bool>,
}

/// A cell between two nodes: mean extinction per voxel and extinction-weighted colour.
#[derive(Debug, Clone, Copy)]
struct Cell {
    tau: f64,
    color: [f64; 3],
}

impl Cell {
    fn of(c: &Classification, range: [f64; 2], bends: &[f64], a: f64, b: f64) -> Self {
        let rgba = |v: f64| c.eval(v, range);
        if b <= a {
            // A one-value range: the cell is that value.
            let e = rgba(a);
            return Self {
                tau: if e[3] >= 1.0 {
                    f64::INFINITY
                } else {
                    -(-e[3]).ln_1p()
                },
                color: [e[0], e[1], e[2]],
            };
        }
        let mut pieces: Vec<f64> = vec![a];
        pieces.extend(bends.iter().copied().filter(|&v| v > a && v < b));
        pieces.push(b);
        // Colour integrals: extinction-weighted, plain, and plain over the opaque pieces.
        let (mut depth, mut weighted, mut plain) = (0.0, [0.0; 3], [0.0; 3]);
        let (mut opaque, mut opaque_width) = ([0.0; 3], 0.0);
        for w in pieces.windows(2) {
            let (s0, s1) = (w[0], w[1]);
            // The limits from inside the piece (they differ at a jump of the TF).
            let (e0, e1) = (c.eval_side(s0, range, false), c.eval_side(s1, range, true));
            let width = s1 - s0;
            let tau = mean_extinction(e0[3], e1[3]);
            if tau.is_infinite() {
                opaque_width += width;
                for k in 0..3 {
                    opaque[k] += 0.5 * (e0[k] + e1[k]) * width;
                }
            }
            depth += tau * width;
            for k in 0..3 {
                plain[k] += 0.5 * (e0[k] + e1[k]) * width;
                // ∫ c τ over the piece (τ = −ln(1 − α) of the linear α).
                weighted[k] += quadrature(s0, s1, 1, |s| {
                    let e = rgba(s);
                    let t = if e[3] >= 1.0 { 0.0 } else { -(-e[3]).ln_1p() };
                    e[k] * t
                });
            }
        }
        let span = b - a;
        // A cell with an opaque piece shows that piece's colour (it hides the rest).
        let color = if opaque_width > 0.0 {
            opaque.map(|p| p / opaque_width)
        } else if depth > 0.0 && depth.is_finite() {
            weighted.map(|w| (w / depth).clamp(0.0, 1.0))
        } else {
            plain.map(|p| p / span)
        };
        Self {
            tau: depth / span,
            color,
        }
    }

    /// Colour and opacity of a traversal `len` voxels long.
    fn over_length(&self, len: f64) -> [f64; 4] {
        let a = if self.tau.is_infinite() {
            1.0
        } else {
            -(-self.tau * len).exp_m1()
        };
        [self.color[0] * a, self.color[1] * a, self.color[2] * a, a]
    }
}

impl PreTable {
    /// The table of `size` nodes over `range` (the volume's) for segments of `step` voxels.
    #[must_use]
    pub fn build(c: &Classification, range: [f64; 2], size: usize, step: f64) -> Self {
        let size = size.max(2);
        let [lo, hi] = range;
        let node = |k: usize| lo + (hi - lo) * k as f64 / (size - 1) as f64;
        let bends = breakpoints(c, range);
        // Cells of a sub-grid, `sub` per node interval, so that colour changing within a node
        // interval is attenuated in order (the error of a cell's mean colour shrinks with it).
        let sub = (MAX_TABLE / size).clamp(1, 8);
        let cells: Vec<Cell> = (0..(size - 1) * sub)
            .into_par_iter()
            .map(|m| {
                let v = |q: usize| lo + (hi - lo) * q as f64 / ((size - 1) * sub) as f64;
                Cell::of(c, range, &bends, v(m), v(m + 1))
            })
            .collect();
        let mut entries = vec![[0.0f32; 4]; size * size];
        for k in 0..size {
            let e = c.eval(node(k), range);
            let a = segment_opacity(e[3], step);
            entries[k + size * k] = [e[0] * a, e[1] * a, e[2] * a, a].map(|x| x as f32);
        }
        // Segments from node i to node i + k cross k · sub cells, rising (front i, back i + k)
        // and falling (front i + k, back i), for every k at once.
        let diagonals: Vec<(usize, Runs)> = (1..size)
            .into_par_iter()
            .map(|k| (k, windows(&cells, k * sub, sub, step / (k * sub) as f64)))
            .collect();
        for (k, (up, down)) in diagonals {
            for i in 0..size - k {
                entries[i + size * (i + k)] = up[i];
                entries[(i + k) + size * i] = down[i];
            }
        }
        let visible = (0..size)
            .map(|k| {
                entries[k + size * k][3] > 0.0
                    || (k + 1 < size && cells[k * sub..(k + 1) * sub].iter().any(|c| c.tau > 0.0))
            })
            .collect();
        Self {
            size,
            step,
            domain: range,
            entries,
            visible,
        }
    }

    /// The entry at continuous node coordinates, filtered bilinearly as the GPU samples it.
    #[must_use]
    pub fn lookup(&self, front: f64, back: f64) -> [f64; 4] {
        let n = self.size;
        let [lo, hi] = self.domain;
        let coord = |v: f64| {
            if hi > lo {
                ((v - lo) / (hi - lo)).clamp(0.0, 1.0) * (n - 1) as f64
            } else {
                0.0
            }
        };
        let (x, y) = (coord(front), coord(back));
        let (x0, y0) = (
            (x.floor() as usize).min(n - 2),
            (y.floor() as usize).min(n - 2),
        );
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let e = |i: usize, j: usize| self.entries[i + n * j].map(f64::from);
        let lerp = |a: [f64; 4], b: [f64; 4], t: f64| -> [f64; 4] {
            std::array::from_fn(|k| a[k] + (b[k] - a[k]) * t)
        };
        lerp(
            lerp(e(x0, y0), e(x0 + 1, y0), fx),
            lerp(e(x0, y0 + 1), e(x0 + 1, y0 + 1), fx),
            fy,
        )
    }
}

/// Rising and falling composites of runs of cells.
type Runs = (Vec<[f32; 4]>, Vec<[f32; 4]>);

/// Composites of runs of `k` consecutive cells, each traversed over `len` voxels: rising
/// (cell i first) and falling (cell i + k − 1 first), for i = 0, `every`, 2 `every`, … A run
/// spans at most two blocks of k cells: the suffix of one over the prefix of the next.
fn windows(cells: &[Cell], k: usize, every: usize, len: f64) -> Runs {
    let n = cells.len();
    let own: Vec<[f64; 4]> = cells.iter().map(|c| c.over_length(len)).collect();
    // Within each block [b k, (b + 1) k): rising prefix/suffix, falling prefix/suffix.
    let (mut pre, mut suf, mut rpre, mut rsuf) =
        (own.clone(), own.clone(), own.clone(), own.clone());
    for m in 0..n {
        if m % k != 0 {
            pre[m] = over(pre[m - 1], own[m]);
            rpre[m] = over(own[m], rpre[m - 1]);
        }
    }
    for m in (0..n).rev() {
        if (m + 1) % k != 0 && m + 1 < n {
            suf[m] = over(own[m], suf[m + 1]);
            rsuf[m] = over(rsuf[m + 1], own[m]);
        }
    }
    let count = n + 1 - k;
    let mut up = Vec::with_capacity(count);
    let mut down = Vec::with_capacity(count);
    for i in (0..count).step_by(every) {
        let j = i + k - 1;
        let (u, d) = if i % k == 0 {
            (pre[j], rpre[j])
        } else {
            (over(suf[i], pre[j]), over(rpre[j], rsuf[i]))
        };
        up.push(u.map(|x| x as f32));
        down.push(d.map(|x| x as f32));
    }
    (up, down)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transfer::{ControlPoint, TransferFunction};

    fn tf(points: &[(f64, [f64; 3], f64)]) -> Classification {
        Classification::Lut(
            TransferFunction::new(
                points
                    .iter()
                    .map(|&(value, color, alpha)| ControlPoint {
                        value,
                        color,
                        alpha,
                    })
                    .collect(),
            )
            .expect("valid"),
        )
    }

    /// Front-to-back compositing of `n` equal sub-segments, each sampled at its middle: the
    /// Riemann limit the exact integral must agree with.
    fn riemann(
        c: &Classification,
        range: [f64; 2],
        f: f64,
        b: f64,
        len: f64,
        n: usize,
    ) -> [f64; 4] {
        let dl = len / n as f64;
        let mut acc = [0.0; 4];
        for i in 0..n {
            let v = f + (b - f) * (i as f64 + 0.5) / n as f64;
            let e = c.eval(v, range);
            let a = segment_opacity(e[3], dl);
            acc = over(acc, [e[0] * a, e[1] * a, e[2] * a, a]);
        }
        acc
    }

    #[test]
    fn the_exact_segment_matches_the_riemann_limit() {
        let c = tf(&[
            (10.0, [0.2, 0.4, 1.0], 0.0),
            (40.0, [1.0, 0.5, 0.0], 0.6),
            (60.0, [0.9, 0.9, 0.2], 0.95),
            (80.0, [0.1, 1.0, 0.3], 0.1),
        ]);
        let range = [0.0, 100.0];
        let bends = breakpoints(&c, range);
        for (f, b, len) in [
            (0.0, 100.0, 2.0),
            (90.0, 5.0, 0.7),
            (45.0, 46.0, 1.0),
            (30.0, 70.0, 8.0),
        ] {
            let exact = segment(&c, range, &bends, f, b, len);
            let fine = riemann(&c, range, f, b, len, 400_000);
            for k in 0..4 {
                assert!(
                    (exact[k] - fine[k]).abs() < 1e-6,
                    "{f}→{b} over {len}: {exact:?} vs {fine:?}"
                );
            }
        }
    }

    #[test]
    fn a_linear_opacity_ramp_has_a_closed_form() {
        // Constant colour, α linear in the value: α_seg = 1 − exp(−L · mean −ln(1 − α)),
        // where ∫ −ln u du = u − u ln u.
        let c = tf(&[(0.0, [0.5; 3], 0.0), (255.0, [0.5; 3], 0.9)]);
        let range = [0.0, 255.0];
        let (f, b, len) = (51.0, 204.0, 1.5);
        let (a0, a1) = (0.9 * f / 255.0, 0.9 * b / 255.0);
        let (u0, u1) = (1.0f64 - a0, 1.0f64 - a1);
        let depth = len * ((u0 - u0 * u0.ln()) - (u1 - u1 * u1.ln())) / (u0 - u1);
        let alpha = 1.0 - (-depth).exp();
        let exact = segment(&c, range, &breakpoints(&c, range), f, b, len);
        assert!((exact[3] - alpha).abs() < 1e-12, "{exact:?} vs {alpha}");
        assert!((exact[0] - 0.5 * alpha).abs() < 1e-12);
        // The table at its nodes (one per 8-bit value) within 1e-5.
        let table = PreTable::build(&c, range, 256, len);
        let e = table.lookup(f, b);
        assert!((e[3] - alpha).abs() < 1e-5, "table {e:?} vs {alpha}");
        assert!((e[0] - 0.5 * alpha).abs() < 1e-5);
        let back = table.lookup(b, f);
        assert!((back[3] - alpha).abs() < 1e-5, "falling {back:?}");
    }

    #[test]
    fn the_table_agrees_with_the_exact_integral_at_its_nodes() {
        let c = tf(&[
            (20.0, [0.0, 0.0, 1.0], 0.0),
            (100.0, [1.0, 0.0, 0.0], 0.7),
            (101.0, [1.0, 1.0, 1.0], 1.0),
            (180.0, [0.0, 1.0, 0.0], 0.05),
        ]);
        let range = [0.0, 255.0];
        let bends = breakpoints(&c, range);
        let table = PreTable::build(&c, range, 256, 1.0);
        let mut worst = 0.0f64;
        for (f, b) in [
            (0, 255),
            (255, 0),
            (30, 90),
            (99, 103),
            (150, 149),
            (7, 7),
            (120, 60),
        ] {
            let (f, b) = (f64::from(f), f64::from(b));
            let exact = segment(&c, range, &bends, f, b, 1.0);
            let t = table.lookup(f, b);
            assert!(
                (exact[3] - t[3]).abs() < 1e-5,
                "{f}→{b}: opacity {t:?} vs {exact:?}"
            );
            for k in 0..3 {
                worst = worst.max((exact[k] - t[k]).abs());
            }
        }
        // Colour is the cells' extinction-weighted mean: within half an 8-bit step here.
        assert!(worst < 0.5 / 255.0, "colour {worst}");
    }

    #[test]
    fn a_shorter_segment_scales_optical_depth_exactly() {
        let c = tf(&[(0.0, [1.0; 3], 0.0), (1.0, [1.0; 3], 0.8)]);
        let bends = breakpoints(&c, [0.0, 1.0]);
        let full = segment(&c, [0.0, 1.0], &bends, 0.2, 0.9, 2.0);
        let short = segment(&c, [0.0, 1.0], &bends, 0.2, 0.9, 0.5);
        let scaled = 1.0 - (1.0 - full[3]).powf(0.25);
        assert!((short[3] - scaled).abs() < 1e-12);
    }

    #[test]
    fn extreme_tables_stay_finite_and_bounded() {
        let step_tf = tf(&[(0.5, [1.0; 3], 0.0), (0.5, [0.3, 0.6, 0.9], 1.0)]);
        for (c, step) in [
            (step_tf.clone(), 1e-6),
            (step_tf, 1e3),
            (tf(&[(0.0, [1.0; 3], 0.999_999), (1.0, [0.0; 3], 1.0)]), 1.0),
            (
                Classification::Absorption {
                    color: [1.0; 3],
                    density: 50.0,
                },
                7.0,
            ),
            (Classification::ThesisGraph, 0.01),
        ] {
            let t = PreTable::build(&c, [0.0, 1.0], 64, step);
            for e in &t.entries {
                assert!(
                    e.iter()
                        .all(|x| x.is_finite() && (0.0..=1.0 + 1e-6).contains(x)),
                    "{e:?}"
                );
                assert!(e[0] <= e[3] + 1e-6);
            }
            let bends = breakpoints(&c, [0.0, 1.0]);
            for (f, b) in [(0.0, 1.0), (1.0, 0.0), (0.5, 0.5), (0.49, 0.51)] {
                let s = segment(&c, [0.0, 1.0], &bends, f, b, step);
                assert!(
                    s.iter()
                        .all(|x| x.is_finite() && (0.0..=1.0 + 1e-9).contains(x)),
                    "{s:?}"
                );
            }
        }
    }

    #[test]
    fn a_jump_of_the_tf_is_taken_from_inside_each_piece() {
        // Opacity jumps from 0 to 1 at 105: a segment reaching past it is opaque with the colour
        // above the jump, from either side; one below it is transparent.
        let c = tf(&[(105.0, [1.0; 3], 0.0), (105.0, [0.2, 0.6, 1.0], 1.0)]);
        let range = [0.0, 210.0];
        let bends = breakpoints(&c, range);
        for (f, b) in [(90.0, 120.0), (120.0, 90.0), (110.0, 120.0)] {
            assert_eq!(
                segment(&c, range, &bends, f, b, 0.7),
                [0.2, 0.6, 1.0, 1.0],
                "{f}→{b}"
            );
        }
        assert_eq!(segment(&c, range, &bends, 100.0, 104.0, 0.7), [0.0; 4]);
    }

    #[test]
    fn a_one_value_range_is_one_constant_segment() {
        let c = tf(&[(0.0, [1.0; 3], 0.5)]);
        let t = PreTable::build(&c, [3.0, 3.0], 2, 1.0);
        assert!(t.entries.iter().all(|e| (e[3] - 0.5).abs() < 1e-6));
        let s = segment(&c, [3.0, 3.0], &breakpoints(&c, [3.0, 3.0]), 3.0, 3.0, 1.0);
        assert!((s[3] - 0.5).abs() < 1e-12);
    }
}
