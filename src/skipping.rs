//! Exact empty-space skipping: a min–max macrocell grid built once per volume, and per-cell
//! occupancy rebuilt whenever the transfer function or the iso layers change.
//!
//! A cell covers `CELL³` voxels; its range is taken over the cell plus a one-voxel apron, so it
//! bounds every trilinear sample whose position lies in the cell. A cell is empty when no value in
//! its range has any opacity (checked in O(1) with a prefix count over the LUT entries, including
//! the neighbours that linear filtering mixes in) and no iso layer's value lies in its range. Rays
//! leap over empty cells; the image is the same as without skipping.

use crate::volume::Volume;

/// Voxels per cell side.
pub const CELL: usize = 8;

/// The min–max grid of a volume, in stored values.
#[derive(Debug, Clone, PartialEq)]
pub struct MinMaxGrid {
    /// Cells along x, y, z.
    pub cells: [usize; 3],
    /// Per cell (x fastest): smallest and largest stored value over the cell and its apron.
    pub ranges: Vec<[f64; 2]>,
}

impl MinMaxGrid {
    /// Build the grid (once per volume).
    #[must_use]
    pub fn build(volume: &Volume) -> Self {
        let dims = volume.dims();
        let cells = dims.map(|n| n.div_ceil(CELL));
        let data = volume.data();
        let idx = |x: usize, y: usize, z: usize| x + dims[0] * (y + dims[1] * z);
        let mut ranges = Vec::with_capacity(cells.iter().product());
        for cz in 0..cells[2] {
            for cy in 0..cells[1] {
                for cx in 0..cells[0] {
                    let span = |c: usize, n: usize| {
                        let lo = (c * CELL).saturating_sub(1);
                        let hi = ((c + 1) * CELL + 1).min(n);
                        lo..hi
                    };
                    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                    for z in span(cz, dims[2]) {
                        for y in span(cy, dims[1]) {
                            for x in span(cx, dims[0]) {
                                let v = data.get_f64(idx(x, y, z));
                                if v.is_finite() {
                                    lo = lo.min(v);
                                    hi = hi.max(v);
                                }
                            }
                        }
                    }
                    if lo > hi {
                        // All non-finite: an empty range that nothing classifies.
                        (lo, hi) = (f64::NAN, f64::NAN);
                    }
                    ranges.push([lo, hi]);
                }
            }
        }
        Self { cells, ranges }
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
}
