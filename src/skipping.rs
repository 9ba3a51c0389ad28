//! Exact empty-space skipping: a min–max macrocell grid built once per volume, and per-cell
//! occupancy rebuilt whenever the transfer function or the iso layers change.
//!
//! A cell covers `CELL³` voxels; its range is taken over the cell plus a one-voxel apron, so it
//! bounds every trilinear sample whose position lies in the cell. A cell is empty when no value in
//! its range has any opacity (checked in O(1) with a prefix count over the LUT entries, including
//! the neighbours that linear filtering mixes in) and no iso layer's value lies in its range. Rays
//! leap over empty cells; the image is the same as without skipping.
//!
//! The same cells bound how fast the classification can change along a ray, for adaptive
//! sampling ([`StepGrid`]): each cell also keeps the largest difference between neighbouring
//! voxels along each axis, which bounds the trilinear interpolant's gradient in it.

use rayon::prelude::*;

use crate::volume::{ValueMap, Volume, VoxelData};

/// Voxels per cell side.
pub const CELL: usize = 8;

/// The min–max grid of a volume, in stored values.
#[derive(Debug, Clone, PartialEq)]
pub struct MinMaxGrid {
    /// Cells along x, y, z.
    pub cells: [usize; 3],
    /// Per cell (x fastest): smallest and largest stored value over the cell and its apron.
    pub ranges: Vec<[f64; 2]>,
    /// Per cell: the largest |difference| of stored values between voxels neighbouring along
    /// x, y and z over the cell and its apron (infinite where a voxel is not finite): a bound
    /// on the trilinear interpolant's partial derivatives, per voxel, anywhere in the cell.
    /// Empty when not built (a brick level's grid).
    pub slopes: Vec<[f64; 3]>,
}

impl MinMaxGrid {
    /// Build the grid (once per volume; the cells in parallel).
    #[must_use]
    pub fn build(volume: &Volume) -> Self {
        let dims = volume.dims();
        let cells = dims.map(|n| n.div_ceil(CELL));
        let per_cell: Vec<([f64; 2], [f64; 3])> = (0..cells.iter().product::<usize>())
            .into_par_iter()
            .map(|i| {
                let (cx, cy, cz) = (
                    i % cells[0],
                    (i / cells[0]) % cells[1],
                    i / (cells[0] * cells[1]),
                );
                cell_range_and_slopes(volume, [cx, cy, cz])
            })
            .collect();
        let (ranges, slopes) = per_cell.into_iter().unzip();
        Self {
            cells,
            ranges,
            slopes,
        }
    }

    /// Occupancy per cell (1 = must be sampled) for a LUT over the volume's range.
    ///
    /// `to_lut(stored)` maps a stored value to its continuous LUT coordinate in
    /// `[0, lut_alpha.len() − 1]` (clamped by the caller's mapping or here); `iso_stored` are the
    /// iso layers' values in stored units.
    #[must_use]
    pub fn occupancy(
        &self,
        lut_alpha: &[f32],
        to_lut: impl Fn(f64) -> f64,
        iso_stored: &[f64],
    ) -> Vec<u8> {
        let n = lut_alpha.len();
        // prefix[i] = number of entries with opacity among the first i.
        let mut prefix = vec![0u32; n + 1];
        for (i, &a) in lut_alpha.iter().enumerate() {
            prefix[i + 1] = prefix[i] + u32::from(a > 0.0);
        }
        let last = (n - 1) as f64;
        self.ranges
            .iter()
            .map(|&[lo, hi]| {
                if lo.is_nan() {
                    return 0;
                }
                let (a, b) = (to_lut(lo), to_lut(hi));
                let (a, b) = (a.min(b).clamp(0.0, last), a.max(b).clamp(0.0, last));
                // Linear filtering mixes the entries on both sides of a coordinate.
                let (i0, i1) = (a.floor() as usize, (b.ceil() as usize).min(n - 1));
                let lit = prefix[i1 + 1] - prefix[i0] > 0;
                let iso = iso_stored.iter().any(|&v| v >= lo && v <= hi);
                u8::from(lit || iso)
            })
            .collect()
    }
}

/// The longest adaptive segment, in steps.
pub const MAX_MULTIPLIER: u32 = 64;

/// Entries of the classification table the adaptive bound reads (over the value range): as many
/// as the GPU's lookup table, so a cell is empty for both alike.
const BOUND_TABLE: usize = 4096;

/// A [`StepGrid`] cell with nothing visible and no iso value: rays leap over it.
pub const EMPTY: u8 = 0x80;

/// Adaptive sampling's segment lengths: per macrocell, the number of steps (a power of two, 1 to
/// [`MAX_MULTIPLIER`]) a segment starting in the cell may span.
///
/// A cell's multiplier m is the largest with m·Δ ≤ [`CELL`] voxels and
/// K·R·mΔ/2 + S ≤ [`crate::render::ADAPTIVE_TOLERANCE`], where R bounds how fast the classified
/// contribution (opacity per voxel, and opacity × colour) changes per voxel of path in the cell
/// (the table's steepest slope over the cell's value range times the bound on the interpolant's
/// gradient there), so no point of a segment sampled at its middle is more than R·mΔ/2 from the
/// sample; with shading K = ka + kd + ks and S = α_max (kd + ks) (the normal is not bounded), else
/// K = 1, S = 0. A cell holding an iso value takes 1. Then each cell takes the smallest
/// multiplier of its 27 neighbours, so a segment (at most a cell long) from any point of the cell
/// stays where its bound holds. A cell with nothing visible and no iso value is [`EMPTY`]: from a
/// segment starting in it a ray leaps to the first one-step segment whose sample lies past the
/// cell (the samples leapt lie in the cell and are transparent), as the skipping ray caster
/// leaps.
#[derive(Debug, Clone, PartialEq)]
pub struct StepGrid {
    pub cells: [usize; 3],
    pub multipliers: Vec<u8>,
}

impl StepGrid {
    /// The multipliers of a volume for these settings (its min–max grid built here).
    #[must_use]
    pub fn of_volume(volume: &Volume, settings: &crate::render::RenderSettings) -> Self {
        Self::build(
            &MinMaxGrid::build(volume),
            volume.range(),
            volume.value_map(),
            volume.spacing(),
            settings,
        )
    }

    /// The multipliers of `grid` for these settings, the volume's value range (data units),
    /// value map (stored → data) and spacing given; all 1 where adaptive sampling does not
    /// apply ([`crate::render::RenderSettings::adaptive`]).
    #[must_use]
    pub fn build(
        grid: &MinMaxGrid,
        range: [f64; 2],
        map: ValueMap,
        spacing: glam::DVec3,
        settings: &crate::render::RenderSettings,
    ) -> Self {
        let n = grid.ranges.len();
        if !settings.adaptive() || grid.slopes.len() != n {
            return Self {
                cells: grid.cells,
                multipliers: vec![1; n],
            };
        }
        let table: Vec<[f64; 4]> = settings
            .classification
            .lut(range, BOUND_TABLE)
            .iter()
            .map(|e| {
                let a = f64::from(e[3]);
                [
                    a,
                    a * f64::from(e[0]),
                    a * f64::from(e[1]),
                    a * f64::from(e[2]),
                ]
            })
            .collect();
        let spacing = spacing / spacing.min_element();
        let width = (range[1] - range[0]) / (BOUND_TABLE - 1) as f64;
        let last = (BOUND_TABLE - 1) as f64;
        let sh = &settings.shading;
        let (k, s_factor) = if sh.enabled {
            (
                sh.ambient + sh.diffuse + sh.specular,
                sh.diffuse + sh.specular,
            )
        } else {
            (1.0, 0.0)
        };
        let step = settings.step;
        let tol = crate::render::ADAPTIVE_TOLERANCE;
        let longest = |ok: &dyn Fn(f64) -> bool| {
            let mut m = 1u32;
            while m < MAX_MULTIPLIER
                && f64::from(2 * m) * step <= CELL as f64
                && ok(f64::from(2 * m) * step)
            {
                m *= 2;
            }
            m
        };
        // (multiplier, nothing visible) per cell.
        let own: Vec<(u32, bool)> = grid
            .ranges
            .iter()
            .zip(&grid.slopes)
            .map(|(&[lo, hi], slope)| {
                if lo.is_nan() {
                    return (longest(&|_| true), true);
                }
                let (a, b) = (map.apply(lo), map.apply(hi));
                let (dlo, dhi) = (a.min(b), a.max(b));
                if settings
                    .layers
                    .iter()
                    .any(|l| l.value >= dlo && l.value <= dhi)
                {
                    return (1, false);
                }
                let coord = |d: f64| {
                    if width > 0.0 {
                        ((d - range[0]) / width).clamp(0.0, last)
                    } else {
                        0.0
                    }
                };
                // Linear filtering mixes the entries on both sides of a coordinate.
                let (i0, i1) = (
                    coord(dlo).floor() as usize,
                    (coord(dhi).ceil() as usize).min(BOUND_TABLE - 1),
                );
                let alpha_max = table[i0..=i1].iter().map(|q| q[0]).fold(0.0, f64::max);
                if alpha_max == 0.0 {
                    return (longest(&|_| true), true);
                }
                let rate_per_value = if width > 0.0 {
                    table[i0..=i1]
                        .windows(2)
                        .map(|w| {
                            (0..4)
                                .map(|c| (w[1][c] - w[0][c]).abs())
                                .fold(0.0, f64::max)
                        })
                        .fold(0.0, f64::max)
                        / width
                } else {
                    0.0
                };
                // |∇f| in data units per voxel of the smallest spacing.
                let g = map.slope.abs()
                    * (0..3)
                        .map(|i| (slope[i] / spacing[i]).powi(2))
                        .sum::<f64>()
                        .sqrt();
                let rate = if rate_per_value == 0.0 {
                    0.0
                } else {
                    rate_per_value * g
                };
                if !rate.is_finite() {
                    return (1, false);
                }
                let shaded = alpha_max * s_factor;
                (longest(&|h| k * rate * h / 2.0 + shaded <= tol), false)
            })
            .collect();
        let [nx, ny, nz] = grid.cells;
        let mut multipliers = Vec::with_capacity(n);
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    let mut m = u32::MAX;
                    for zz in z.saturating_sub(1)..(z + 2).min(nz) {
                        for yy in y.saturating_sub(1)..(y + 2).min(ny) {
                            for xx in x.saturating_sub(1)..(x + 2).min(nx) {
                                m = m.min(own[xx + nx * (yy + ny * zz)].0);
                            }
                        }
                    }
                    let empty = own[x + nx * (y + ny * z)].1;
                    multipliers.push(if empty { EMPTY } else { m as u8 });
                }
            }
        }
        Self {
            cells: grid.cells,
            multipliers,
        }
    }

    /// The cell whose trilinear footprint holds `p` (render space), as the GPU looks it up
    /// (`cell_of` in shaders/raycast.wgsl), and its byte: a multiplier, or [`EMPTY`].
    #[must_use]
    pub fn at(&self, geometry: &crate::render::BoxGeometry, p: glam::DVec3) -> ([usize; 3], u8) {
        let v = (p + geometry.half) / geometry.spacing - 0.5;
        let cell = |v: f64, a: usize| {
            let n = geometry.dims[a] as f64;
            ((v.clamp(0.0, n - 1.0).floor() / CELL as f64).floor() as usize).min(self.cells[a] - 1)
        };
        let c = [cell(v.x, 0), cell(v.y, 1), cell(v.z, 2)];
        (
            c,
            self.multipliers[c[0] + self.cells[0] * (c[1] + self.cells[1] * c[2])],
        )
    }

    /// Where a ray (render space) leaves cell `c`'s footprint region (`cell_exit` in
    /// shaders/raycast.wgsl).
    #[must_use]
    pub fn exit(
        geometry: &crate::render::BoxGeometry,
        c: [usize; 3],
        origin: glam::DVec3,
        dir: glam::DVec3,
    ) -> f64 {
        let c = glam::DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64);
        let cell = CELL as f64;
        let lo = (c * cell + 0.5) * geometry.spacing - geometry.half;
        let hi = ((c + 1.0) * cell + 0.5) * geometry.spacing - geometry.half;
        let eps = 1e-12;
        let d = dir.to_array().map(|d| {
            if d.abs() < eps {
                if d < 0.0 { -eps } else { eps }
            } else {
                d
            }
        });
        let inv = glam::DVec3::from_array(d).recip();
        let tmax = ((lo - origin) * inv).max((hi - origin) * inv);
        tmax.min_element()
    }

    /// The segment starting at index `i` of a ray cut into `n` segments of `dt` from `t0`
    /// (src/render.rs), its sample at `offset` ([`crate::render::sample_offset`]): its steps m
    /// (a power of two, aligned: i is a multiple of m), and, when it starts in an [`EMPTY`] cell
    /// and its one-step sample lies in the cell, the index to go on from: the first segment
    /// whose one-step sample lies past the cell (m is then 1).
    #[must_use]
    #[allow(clippy::too_many_arguments)]
    pub fn segment(
        &self,
        geometry: &crate::render::BoxGeometry,
        origin: glam::DVec3,
        dir: glam::DVec3,
        t0: f64,
        dt: f64,
        n: u32,
        i: u32,
        offset: f64,
    ) -> (u32, Option<u32>) {
        let (c, byte) = self.at(geometry, origin + dir * (t0 + f64::from(i) * dt));
        if byte == EMPTY {
            let next = ((Self::exit(geometry, c, origin, dir) - t0) / dt - offset)
                .ceil()
                .min(f64::from(n));
            return (1, (next >= f64::from(i) + 1.0).then_some(next as u32));
        }
        (u32::from(byte).min(1 << i.trailing_zeros().min(31)), None)
    }

    /// Whether any segment is lengthened.
    #[must_use]
    pub fn lengthens(&self) -> bool {
        self.multipliers.iter().any(|&m| m > 1 && m != EMPTY)
    }
}

/// Cell `c`'s range of finite stored values over the cell and its one-voxel apron (NaN, NaN where
/// none is finite), and its largest neighbour differences along x, y, z over the same voxels
/// (infinite where one is not finite).
fn cell_range_and_slopes(volume: &Volume, c: [usize; 3]) -> ([f64; 2], [f64; 3]) {
    let dims = volume.dims();
    match volume.data() {
        VoxelData::U8(v) => cell_of(v, dims, c),
        VoxelData::U16(v) => cell_of(v, dims, c),
        VoxelData::I16(v) => cell_of(v, dims, c),
        VoxelData::F32(v) => cell_of(v, dims, c),
    }
}

/// [`cell_range_and_slopes`] on the stored values, a row of the cell's span at a time.
fn cell_of<T: Copy + Into<f64>>(
    data: &[T],
    dims: [usize; 3],
    c: [usize; 3],
) -> ([f64; 2], [f64; 3]) {
    let span = |c: usize, n: usize| {
        let lo = (c * CELL).saturating_sub(1);
        let hi = ((c + 1) * CELL + 1).min(n);
        lo..hi
    };
    let (sx, sy, sz) = (
        span(c[0], dims[0]),
        span(c[1], dims[1]),
        span(c[2], dims[2]),
    );
    let row = |y: usize, z: usize| {
        let at = dims[0] * (y + dims[1] * z);
        &data[at + sx.start..at + sx.end]
    };
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut slope = [0.0f64; 3];
    // A non-finite voxel bounds nothing.
    let widen = |s: &mut f64, d: f64| *s = if d.is_nan() { f64::INFINITY } else { s.max(d) };
    for z in sz.clone() {
        for y in sy.clone() {
            let here = row(y, z);
            // The next rows along y and z, where they lie in the span.
            let next_y = (y + 1 < sy.end).then(|| row(y + 1, z));
            let next_z = (z + 1 < sz.end).then(|| row(y, z + 1));
            for (x, &a) in here.iter().enumerate() {
                let a: f64 = a.into();
                if a.is_finite() {
                    lo = lo.min(a);
                    hi = hi.max(a);
                }
                if let Some(&b) = here.get(x + 1) {
                    widen(&mut slope[0], (b.into() - a).abs());
                }
                if let Some(r) = next_y {
                    widen(&mut slope[1], (r[x].into() - a).abs());
                }
                if let Some(r) = next_z {
                    widen(&mut slope[2], (r[x].into() - a).abs());
                }
            }
        }
    }
    if lo > hi {
        // All non-finite: an empty range that nothing classifies.
        (lo, hi) = (f64::NAN, f64::NAN);
    }
    ([lo, hi], slope)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::{Placement, ValueMap, VoxelData};

    #[test]
    fn ranges_include_the_apron_and_occupancy_follows_the_lut() {
        // 16 × 8 × 8: two cells along x; a bright voxel at x = 8 (first of the second cell).
        let mut v = vec![0u8; 16 * 8 * 8];
        v[8] = 200;
        let vol = Volume::new(
            "t",
            [16, 8, 8],
            VoxelData::U8(v),
            ValueMap::IDENTITY,
            Placement::default(),
        );
        let g = MinMaxGrid::build(&vol);
        assert_eq!(g.cells, [2, 1, 1]);
        // The apron puts x = 8 into the first cell's range too.
        assert_eq!(g.ranges, vec![[0.0, 200.0], [0.0, 200.0]]);
        let mut lut = vec![0.0f32; 256];
        lut[200] = 0.5;
        let occ = g.occupancy(&lut, |s| s, &[]);
        assert_eq!(occ, vec![1, 1]);
        let lut = vec![0.0f32; 256];
        assert_eq!(g.occupancy(&lut, |s| s, &[]), vec![0, 0]);
        assert_eq!(g.occupancy(&lut, |s| s, &[100.0]), vec![1, 1]);
        assert_eq!(g.occupancy(&lut, |s| s, &[250.0]), vec![0, 0]);
    }

    /// The grid, built a row at a time, in parallel, against every voxel of every cell's span
    /// read one by one: ranges and neighbour differences, on sizes that are no multiple of a
    /// cell, with NaN and infinite voxels.
    #[test]
    fn the_grid_is_every_cells_span_read_voxel_by_voxel() {
        let dims = [19, 10, 13];
        let n = dims.iter().product::<usize>();
        let mut seed = 7u32;
        let mut next = || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            seed >> 8
        };
        let mut f: Vec<f32> = (0..n)
            .map(|_| (next() % 1000) as f32 * 0.25 - 40.0)
            .collect();
        f[5] = f32::NAN;
        f[300] = f32::INFINITY;
        f[1000] = f32::NEG_INFINITY;
        // A cell with nothing finite: x 16..19, y 8..10, z 8..13 and its apron.
        for z in 7..13 {
            for y in 7..10 {
                for x in 15..19 {
                    f[x + 19 * (y + 10 * z)] = f32::NAN;
                }
            }
        }
        let u: Vec<u16> = (0..n).map(|_| (next() % 65_536) as u16).collect();
        for data in [VoxelData::F32(f), VoxelData::U16(u)] {
            let vol = Volume::new("t", dims, data, ValueMap::IDENTITY, Placement::default());
            let g = MinMaxGrid::build(&vol);
            assert_eq!(g.cells, [3, 2, 2]);
            let d = vol.data();
            let at = |x: usize, y: usize, z: usize| d.get_f64(x + 19 * (y + 10 * z));
            let mut i = 0;
            for cz in 0..2 {
                for cy in 0..2 {
                    for cx in 0..3 {
                        let span = |c: usize, n: usize| {
                            (c * 8).saturating_sub(1)..((c + 1) * 8 + 1).min(n)
                        };
                        let (sx, sy, sz) = (span(cx, 19), span(cy, 10), span(cz, 13));
                        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                        let mut slope = [0.0f64; 3];
                        for z in sz.clone() {
                            for y in sy.clone() {
                                for x in sx.clone() {
                                    let v = at(x, y, z);
                                    if v.is_finite() {
                                        lo = lo.min(v);
                                        hi = hi.max(v);
                                    }
                                    let pairs = [
                                        (x + 1 < sx.end).then(|| at(x + 1, y, z)),
                                        (y + 1 < sy.end).then(|| at(x, y + 1, z)),
                                        (z + 1 < sz.end).then(|| at(x, y, z + 1)),
                                    ];
                                    for (a, w) in pairs.into_iter().enumerate() {
                                        if let Some(w) = w {
                                            let diff = (w - v).abs();
                                            slope[a] = if diff.is_nan() {
                                                f64::INFINITY
                                            } else {
                                                slope[a].max(diff)
                                            };
                                        }
                                    }
                                }
                            }
                        }
                        let range = if lo > hi { [f64::NAN; 2] } else { [lo, hi] };
                        let same = |a: f64, b: f64| a == b || (a.is_nan() && b.is_nan());
                        assert!(
                            same(g.ranges[i][0], range[0]) && same(g.ranges[i][1], range[1]),
                            "cell {i}: range {:?}, voxel by voxel {range:?}",
                            g.ranges[i]
                        );
                        assert_eq!(g.slopes[i], slope, "cell {i}: neighbour differences");
                        i += 1;
                    }
                }
            }
            if let VoxelData::F32(_) = d {
                // The all-NaN cell, and infinite differences beside the infinite voxels.
                assert!(g.ranges[11][0].is_nan());
                assert!(g.slopes[0].iter().any(|s| s.is_infinite()));
            }
        }
    }

    #[test]
    fn a_neighbouring_lut_entry_counts() {
        let vol = Volume::new(
            "t",
            [4, 4, 4],
            VoxelData::U8(vec![10; 64]),
            ValueMap::IDENTITY,
            Placement::default(),
        );
        let g = MinMaxGrid::build(&vol);
        let mut lut = vec![0.0f32; 256];
        lut[11] = 0.1; // linear filtering at 10.4 mixes entry 11 in
        assert_eq!(g.occupancy(&lut, |s| s + 0.4, &[]), vec![1]);
        assert_eq!(g.occupancy(&lut, |s| s - 0.4, &[]), vec![0]);
    }

    /// The stated bound: along a segment of m steps from any point of a cell, in any
    /// direction, no point classifies (opacity, and opacity × colour) more than the tolerance
    /// away from the segment's middle.
    #[test]
    fn no_point_of_a_long_segment_classifies_beyond_the_tolerance_from_its_middle() {
        use crate::cpu::{Sampler, Trilinear};
        use crate::render::{ADAPTIVE_TOLERANCE, BoxGeometry, RenderSettings, Sampling};
        use crate::transfer::{Classification, TransferFunction};
        let v = crate::volume::phantom::from_spec("gaussian:40").expect("phantom");
        let range = v.range();
        let mut s = RenderSettings::new(Classification::Lut(TransferFunction::ramp(
            range[0], range[1], 0.03,
        )));
        s.sampling = Sampling::Adaptive;
        s.step = 0.25;
        let steps = StepGrid::of_volume(&v, &s);
        assert!(steps.lengthens(), "no cell lengthens");
        let geo = BoxGeometry::of(&v);
        let sampler = Trilinear::new(&v);
        let q = |p: glam::DVec3| {
            let c = s.classification.eval(sampler.value(p), range);
            [c[3], c[3] * c[0], c[3] * c[1], c[3] * c[2]]
        };
        let mut seed = 0x1234_5678_u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut checked, mut worst) = (0, 0.0f64);
        for _ in 0..4000 {
            let p = geo.half
                * glam::DVec3::new(2.0 * rnd() - 1.0, 2.0 * rnd() - 1.0, 2.0 * rnd() - 1.0);
            let (_, m) = steps.at(&geo, p);
            if m <= 1 || m == EMPTY {
                continue;
            }
            let dir = glam::DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize();
            let len = f64::from(m) * s.step * geo.voxel();
            let mid = q(p + dir * len / 2.0);
            for k in 0..=32 {
                let x = p + dir * len * f64::from(k) / 32.0;
                let d = q(x)
                    .iter()
                    .zip(&mid)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                worst = worst.max(d);
            }
            checked += 1;
        }
        eprintln!(
            "{checked} long segments, largest deviation {worst:.6} (tolerance {ADAPTIVE_TOLERANCE:.6})"
        );
        assert!(checked > 500, "{checked} segments checked");
        assert!(worst <= ADAPTIVE_TOLERANCE, "{worst}");
    }

    #[test]
    fn iso_cells_and_their_neighbours_take_one_step_and_empty_cells_are_marked() {
        use crate::render::{RenderSettings, Sampling};
        use crate::transfer::{Classification, IsoLayer, TransferFunction};
        // 32 × 8 × 8: values rise along x from 0 to 31; four cells along x.
        let v = Volume::new(
            "t",
            [32, 8, 8],
            VoxelData::U8((0..32 * 8 * 8).map(|i| (i % 32) as u8).collect()),
            ValueMap::IDENTITY,
            Placement::default(),
        );
        // Transparent below 20, an iso value at 28: cells 0 and 1 hold nothing visible, cell 3
        // the iso value.
        let mut s =
            RenderSettings::new(Classification::Lut(TransferFunction::ramp(20.0, 31.0, 0.5)));
        s.sampling = Sampling::Adaptive;
        s.layers = vec![IsoLayer {
            value: 28.0,
            color: [1.0; 3],
            opacity: 0.5,
        }];
        let g = StepGrid::of_volume(&v, &s);
        assert_eq!(g.cells, [4, 1, 1]);
        assert_eq!(g.multipliers[0], EMPTY);
        assert_eq!(g.multipliers[1], EMPTY);
        // Cell 2 (15 … 24 with its apron) is visible, holds no iso value, and neighbours cell 3.
        assert_eq!(&g.multipliers[2..], &[1, 1]);
        // Fixed sampling: all one step.
        s.sampling = Sampling::Fixed;
        assert!(
            StepGrid::of_volume(&v, &s)
                .multipliers
                .iter()
                .all(|&m| m == 1)
        );
    }
}
