//! The joint histogram of value and gradient magnitude (value × |∇f|), the backdrop of the 2D
//! transfer function's editor (Kniss, Kindlmann and Hansen 2002): materials are blobs at zero
//! gradient, the boundaries between two of them arches over the values between.
//!
//! Gradients are central differences at voxel centres in data units per world unit, the
//! neighbour beyond a face clamped to the face voxel as the GPU's texture is; voxels with a
//! non-finite value or neighbour are left out. The gradient axis runs from 0 to the 99.9th
//! percentile of the magnitudes, so a few extreme edges do not squeeze the rest into one row;
//! larger magnitudes count in the top row. Integer voxels with fewer distinct steps than
//! `VALUE_BINS` get one bin per step (a bin narrower than a step would stay empty and draw as a
//! stripe).

use super::Volume;

/// Bins along the value axis.
pub const VALUE_BINS: usize = 256;
/// Bins along the gradient axis.
pub const GRADIENT_BINS: usize = 128;

/// Counts over value × gradient magnitude.
#[derive(Debug, Clone, PartialEq)]
pub struct GradientHistogram {
    /// The value axis (the volume's range, half a step wider at each end with a bin per step).
    pub values: [f64; 2],
    /// Bins along the value axis (at most `VALUE_BINS`).
    pub value_bins: usize,
    /// The top of the gradient axis (data units per world unit), > 0.
    pub gradient_top: f64,
    /// Row-major: gradient bin j, value bin i at `j * value_bins + i`.
    pub counts: Vec<u32>,
    /// The largest count.
    pub max_count: u32,
}

impl GradientHistogram {
    /// Build the histogram of a volume (a pass over every voxel and its six neighbours).
    #[must_use]
    pub fn build(volume: &Volume) -> Self {
        let dims = volume.dims();
        let [lo, hi] = volume.range();
        let step = volume.value_map().slope.abs();
        let steps = if step > 0.0 {
            (hi - lo) / step
        } else {
            f64::INFINITY
        };
        let (values, value_bins) = if volume.voxel_type() != super::VoxelType::F32
            && steps.is_finite()
            && steps + 1.0 <= VALUE_BINS as f64
        {
            let half = 0.5 * step.max(f64::MIN_POSITIVE);
            ([lo - half, hi + half], steps.round() as usize + 1)
        } else {
            ([lo, hi], VALUE_BINS)
        };
        let spacing = volume.spacing();
        let n = volume.voxel_count();
        let mut pairs: Vec<(f32, f32)> = Vec::with_capacity(n);
        let at = |x: usize, y: usize, z: usize| volume.value(x, y, z);
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    let v = at(x, y, z);
                    let d = |lo: f64, hi: f64, h: f64| (hi - lo) / (2.0 * h);
                    let gx = d(
                        at(x.saturating_sub(1), y, z),
                        at((x + 1).min(dims[0] - 1), y, z),
                        spacing.x,
                    );
                    let gy = d(
                        at(x, y.saturating_sub(1), z),
                        at(x, (y + 1).min(dims[1] - 1), z),
                        spacing.y,
                    );
                    let gz = d(
                        at(x, y, z.saturating_sub(1)),
                        at(x, y, (z + 1).min(dims[2] - 1)),
                        spacing.z,
                    );
                    let g = (gx * gx + gy * gy + gz * gz).sqrt();
                    if v.is_finite() && g.is_finite() {
                        pairs.push((v as f32, g as f32));
                    }
                }
            }
        }
        let mut mags: Vec<f32> = pairs.iter().map(|p| p.1).collect();
        let top = if mags.is_empty() {
            0.0
        } else {
            let k = ((mags.len() - 1) as f64 * 0.999).round() as usize;
            f64::from(*mags.select_nth_unstable_by(k, f32::total_cmp).1)
        };
        let gradient_top = if top > 0.0 { top } else { 1.0 };
        let mut h = Self {
            values,
            value_bins,
            gradient_top,
            counts: vec![0u32; value_bins * GRADIENT_BINS],
            max_count: 0,
        };
        for (v, g) in pairs {
            let (i, j) = h.bin(f64::from(v), f64::from(g));
            h.counts[j * value_bins + i] += 1;
        }
        h.max_count = h.counts.iter().copied().max().unwrap_or(0);
        h
    }

    /// The bin of (v, g), clamped to the axes.
    fn bin(&self, v: f64, g: f64) -> (usize, usize) {
        let span = self.values[1] - self.values[0];
        let n = self.value_bins;
        let i = if span > 0.0 {
            (((v - self.values[0]) / span * n as f64).max(0.0) as usize).min(n - 1)
        } else {
            0
        };
        let j = ((g / self.gradient_top * GRADIENT_BINS as f64).max(0.0) as usize)
            .min(GRADIENT_BINS - 1);
        (i, j)
    }

    /// The count of the bin holding (v, g); 0 outside the axes.
    #[must_use]
    pub fn at(&self, v: f64, g: f64) -> u32 {
        if !(g >= 0.0 && g <= self.gradient_top && v >= self.values[0] && v <= self.values[1]) {
            return 0;
        }
        let (i, j) = self.bin(v, g);
        self.counts[j * self.value_bins + i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::{Placement, ValueMap, VoxelData};
    use glam::DVec3;

    #[test]
    fn a_ramp_falls_in_one_gradient_row_and_spreads_along_the_values() {
        // f = 3 x (x in voxels, spacing 1.5 mm): 2 per mm inside, half that at the two x faces.
        let n = [64usize, 4, 4];
        let data: Vec<f32> = (0..n[0] * n[1] * n[2])
            .map(|i| (3 * (i % n[0])) as f32)
            .collect();
        let v = Volume::new(
            "ramp",
            n,
            VoxelData::F32(data),
            ValueMap::IDENTITY,
            Placement::with_spacing(DVec3::splat(1.5)),
        );
        let h = GradientHistogram::build(&v);
        assert_eq!(
            h.gradient_top, 2.0,
            "the 99.9th percentile is the inner slope"
        );
        let total: u32 = h.counts.iter().sum();
        assert_eq!(total as usize, v.voxel_count());
        // Every inner voxel in the top row; the face voxels (slope 1) in the middle row.
        assert_eq!(h.value_bins, VALUE_BINS, "f32: the fixed bins");
        let row = |j: usize| -> u32 { h.counts[j * VALUE_BINS..(j + 1) * VALUE_BINS].iter().sum() };
        assert_eq!(row(GRADIENT_BINS - 1) as usize, 62 * 16);
        assert_eq!(row(GRADIENT_BINS / 2) as usize, 2 * 16);
        assert_eq!(
            h.at(90.0, 2.0),
            h.counts[(GRADIENT_BINS - 1) * VALUE_BINS + 121]
        );
        assert_eq!(h.at(90.0, 2.5), 0, "above the top");
        // Values spread evenly: 64 voxel columns over 256 bins.
        let used = (0..VALUE_BINS)
            .filter(|&i| (0..GRADIENT_BINS).any(|j| h.counts[j * VALUE_BINS + i] > 0))
            .count();
        assert_eq!(used, 64);
    }

    #[test]
    fn integer_voxels_get_a_bin_per_step_and_no_empty_stripes() {
        // u8 values 0 … 199 along x: 200 steps, 200 bins, every one used.
        let n = [200usize, 3, 3];
        let data: Vec<u8> = (0..n[0] * n[1] * n[2]).map(|i| (i % n[0]) as u8).collect();
        let v = Volume::new(
            "u8 ramp",
            n,
            VoxelData::U8(data),
            ValueMap::IDENTITY,
            Placement::with_spacing(DVec3::ONE),
        );
        let h = GradientHistogram::build(&v);
        assert_eq!(h.value_bins, 200);
        assert_eq!(h.values, [-0.5, 199.5]);
        let empty = (0..h.value_bins)
            .filter(|&i| (0..GRADIENT_BINS).all(|j| h.counts[j * h.value_bins + i] == 0))
            .count();
        assert_eq!(empty, 0);
        assert_eq!(
            h.at(17.0, 1.0),
            9,
            "the 3 × 3 voxels of value 17, gradient 1"
        );
    }
}
