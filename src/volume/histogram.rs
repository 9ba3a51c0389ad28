//! Histogram over a volume's full finite value range, in data units, computed once at load.
//!
//! Integer data is first counted exactly per stored value; when the span of stored values fits in
//! [`MAX_BINS`] every integer gets its own bin (so a u8 volume has at most 256 bins and CT in HU one
//! bin per HU up to 4096 HU of span), otherwise the exact counts are merged into `MAX_BINS` bins.
//! Float data is binned into `MAX_BINS` bins over `[min, max]`. NaN and ±Inf are counted apart and
//! excluded from the range, the bins and the statistics.

use rayon::prelude::*;

use super::voxels::{ValueMap, VoxelData};

/// Upper bound on the number of bins.
pub const MAX_BINS: usize = 4096;

/// Voxels per parallel work item.
const CHUNK: usize = 1 << 20;

/// Integer voxel types whose every value has a slot in a table of `TABLE` counts.
trait Counted: Copy + Send + Sync {
    /// The type's smallest value.
    const MIN: i32;
    /// Number of distinct values.
    const TABLE: usize;
    /// Slot of a value: `value - MIN`.
    fn slot(self) -> usize;
}

impl Counted for u8 {
    const MIN: i32 = 0;
    const TABLE: usize = 256;
    fn slot(self) -> usize {
        usize::from(self)
    }
}

impl Counted for u16 {
    const MIN: i32 = 0;
    const TABLE: usize = 65536;
    fn slot(self) -> usize {
        usize::from(self)
    }
}

impl Counted for i16 {
    const MIN: i32 = -32768;
    const TABLE: usize = 65536;
    fn slot(self) -> usize {
        usize::from(self.cast_unsigned() ^ 0x8000)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    /// Data value of the lower edge of bin 0.
    lo: f64,
    /// Width of a bin in data units (> 0).
    bin_width: f64,
    counts: Vec<u64>,
    min: f64,
    max: f64,
    finite: u64,
    mean: f64,
    std_dev: f64,
}

/// A few numbers that describe a histogram.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct HistogramSummary {
    pub bins: usize,
    pub bin_width: f64,
    pub mean: f64,
    pub std_dev: f64,
    pub p01: f64,
    pub p50: f64,
    pub p99: f64,
    /// Centre of the fullest bin.
    pub mode: f64,
}

impl Histogram {
    /// Compute the histogram of `data` in data units; also returns the number of non-finite voxels.
    #[must_use]
    pub fn compute(data: &VoxelData, map: ValueMap) -> (Self, usize) {
        match data {
            VoxelData::U8(v) => (Self::from_integers(v, map), 0),
            VoxelData::U16(v) => (Self::from_integers(v, map), 0),
            VoxelData::I16(v) => (Self::from_integers(v, map), 0),
            VoxelData::F32(v) => Self::from_floats(v, map),
        }
    }

    /// One pass: count every stored value in a table covering the whole type (256 or 65536
    /// entries), then take the range from the first and last occupied entries.
    fn from_integers<T: Counted>(v: &[T], map: ValueMap) -> Self {
        if v.is_empty() {
            return Self::empty();
        }
        let (type_min, table) = (T::MIN, T::TABLE);
        let counts: Vec<u64> = v
            .par_chunks(CHUNK)
            .fold(
                || vec![0u64; table],
                |mut acc, c| {
                    // u32 counts per chunk halve the table (cache) and cannot overflow.
                    let mut local = vec![0u32; table];
                    for &x in c {
                        local[x.slot()] += 1;
                    }
                    for (a, l) in acc.iter_mut().zip(local) {
                        *a += u64::from(l);
                    }
                    acc
                },
            )
            .reduce(
                || vec![0u64; table],
                |mut a, b| {
                    for (x, y) in a.iter_mut().zip(b) {
                        *x += y;
                    }
                    a
                },
            );
        let first = counts.iter().position(|&c| c > 0).unwrap_or(0);
        let last = counts.iter().rposition(|&c| c > 0).unwrap_or(0);
        let smin = type_min + first as i32;
        let smax = type_min + last as i32;
        let span = last - first + 1;
        let exact = counts[first..=last].to_vec();
        // Exact statistics from the per-value counts, in stored units, then mapped.
        let n = v.len() as f64;
        let mut sum = 0.0;
        for (i, &c) in exact.iter().enumerate() {
            sum += c as f64 * (smin as f64 + i as f64);
        }
        let mean_s = sum / n;
        let mut var = 0.0;
        for (i, &c) in exact.iter().enumerate() {
            let d = smin as f64 + i as f64 - mean_s;
            var += c as f64 * d * d;
        }
        let std_s = (var / n).sqrt();
        let (a, b) = (map.apply(f64::from(smin)), map.apply(f64::from(smax)));
        let (min, max) = (a.min(b), a.max(b));
        let step = map.slope.abs();
        // Bins in data units; a negative slope reverses the order of stored values.
        let ordered: Vec<u64> = if map.slope < 0.0 {
            exact.into_iter().rev().collect()
        } else {
            exact
        };
        let (counts, bin_width) = if span <= MAX_BINS {
            (ordered, step)
        } else {
            let per = span.div_ceil(MAX_BINS);
            let merged = ordered.chunks(per).map(|c| c.iter().sum()).collect();
            (merged, step * per as f64)
        };
        let bin_width = if bin_width > 0.0 { bin_width } else { 1.0 };
        Self {
            lo: min - 0.5 * step,
            bin_width,
            counts,
            min,
            max,
            finite: v.len() as u64,
            mean: map.apply(mean_s),
            std_dev: std_s * step,
        }
    }

    fn from_floats(v: &[f32], map: ValueMap) -> (Self, usize) {
        #[derive(Clone, Copy)]
        struct Acc {
            min: f64,
            max: f64,
            n: u64,
            bad: usize,
            sum: f64,
        }
        let id = Acc {
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            n: 0,
            bad: 0,
            sum: 0.0,
        };
        let acc = v
            .par_chunks(CHUNK)
            .map(|c| {
                let mut a = id;
                for &x in c {
                    let x = map.apply(f64::from(x));
                    if x.is_finite() {
                        a.min = a.min.min(x);
                        a.max = a.max.max(x);
                        a.n += 1;
                        a.sum += x;
                    } else {
                        a.bad += 1;
                    }
                }
                a
            })
            .reduce(
                || id,
                |a, b| Acc {
                    min: a.min.min(b.min),
                    max: a.max.max(b.max),
                    n: a.n + b.n,
                    bad: a.bad + b.bad,
                    sum: a.sum + b.sum,
                },
            );
        if acc.n == 0 {
            return (Self::empty(), acc.bad);
        }
        let mean = acc.sum / acc.n as f64;
        let width_total = acc.max - acc.min;
        let bins = if width_total > 0.0 { MAX_BINS } else { 1 };
        let bin_width = if width_total > 0.0 {
            width_total / bins as f64
        } else {
            1.0
        };
        let lo = if width_total > 0.0 {
            acc.min
        } else {
            acc.min - 0.5
        };
        let (counts, var) = v
            .par_chunks(CHUNK)
            .fold(
                || (vec![0u64; bins], 0.0f64),
                |(mut h, mut var), c| {
                    for &x in c {
                        let x = map.apply(f64::from(x));
                        if x.is_finite() {
                            let b = bin_of(x, lo, bin_width, bins);
                            h[b] += 1;
                            var += (x - mean) * (x - mean);
                        }
                    }
                    (h, var)
                },
            )
            .reduce(
                || (vec![0u64; bins], 0.0),
                |(mut a, va), (b, vb)| {
                    for (x, y) in a.iter_mut().zip(b) {
                        *x += y;
                    }
                    (a, va + vb)
                },
            );
        (
            Self {
                lo,
                bin_width,
                counts,
                min: acc.min,
                max: acc.max,
                finite: acc.n,
                mean,
                std_dev: (var / acc.n as f64).sqrt(),
            },
            acc.bad,
        )
    }

    fn empty() -> Self {
        Self {
            lo: -0.5,
            bin_width: 1.0,
            counts: vec![0],
            min: 0.0,
            max: 0.0,
            finite: 0,
            mean: 0.0,
            std_dev: 0.0,
        }
    }

    /// Counts per bin.
    #[must_use]
    pub fn counts(&self) -> &[u64] {
        &self.counts
    }

    /// Data value at the lower edge of bin `i`.
    #[must_use]
    pub fn bin_lower(&self, i: usize) -> f64 {
        (i as f64).mul_add(self.bin_width, self.lo)
    }

    /// Data value at the centre of bin `i`.
    #[must_use]
    pub fn bin_centre(&self, i: usize) -> f64 {
        self.bin_lower(i) + 0.5 * self.bin_width
    }

    #[must_use]
    pub fn bin_width(&self) -> f64 {
        self.bin_width
    }

    /// The bin that holds data value `x` (clamped to the histogram).
    #[must_use]
    pub fn bin_of(&self, x: f64) -> usize {
        bin_of(x, self.lo, self.bin_width, self.counts.len())
    }

    /// Smallest finite value.
    #[must_use]
    pub fn min(&self) -> f64 {
        self.min
    }

    /// Largest finite value.
    #[must_use]
    pub fn max(&self) -> f64 {
        self.max
    }

    /// Number of finite voxels counted.
    #[must_use]
    pub fn total(&self) -> u64 {
        self.finite
    }

    /// The value below which a fraction `q` (0..=1) of the voxels lie, to bin resolution
    /// (the centre of the bin where the cumulative count reaches `q`).
    #[must_use]
    pub fn quantile(&self, q: f64) -> f64 {
        if self.finite == 0 {
            return 0.0;
        }
        let target = (q.clamp(0.0, 1.0) * self.finite as f64).max(1.0);
        let mut acc = 0u64;
        for (i, &c) in self.counts.iter().enumerate() {
            acc += c;
            if acc as f64 >= target {
                return self.bin_centre(i).clamp(self.min, self.max);
            }
        }
        self.max
    }

    #[must_use]
    pub fn summary(&self) -> HistogramSummary {
        let mode_bin = self
            .counts
            .iter()
            .enumerate()
            .max_by_key(|&(i, &c)| (c, std::cmp::Reverse(i)))
            .map_or(0, |(i, _)| i);
        HistogramSummary {
            bins: self.counts.len(),
            bin_width: self.bin_width,
            mean: self.mean,
            std_dev: self.std_dev,
            p01: self.quantile(0.01),
            p50: self.quantile(0.5),
            p99: self.quantile(0.99),
            mode: self.bin_centre(mode_bin).clamp(self.min, self.max),
        }
    }
}

fn bin_of(x: f64, lo: f64, width: f64, bins: usize) -> usize {
    let b = ((x - lo) / width).floor();
    if b <= 0.0 {
        0
    } else {
        // Float-to-int casts saturate; the max value lands in the last bin.
        (b as usize).min(bins - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn u8_gets_one_bin_per_value() {
        let data = VoxelData::U8(vec![3, 3, 4, 10]);
        let (h, bad) = Histogram::compute(&data, ValueMap::IDENTITY);
        assert_eq!(bad, 0);
        assert_eq!(h.counts().len(), 8);
        assert_eq!(h.counts()[0], 2);
        assert_eq!(h.counts()[1], 1);
        assert_eq!(h.counts()[7], 1);
        assert_eq!((h.min(), h.max()), (3.0, 10.0));
        assert!((h.bin_centre(7) - 10.0).abs() < 1e-12);
        assert!((h.summary().mean - 5.0).abs() < 1e-12);
    }

    #[test]
    fn wide_i16_is_merged_and_keeps_every_voxel() {
        let v: Vec<i16> = (-20000..20000).step_by(7).collect();
        let n = v.len() as u64;
        let (h, _) = Histogram::compute(&VoxelData::I16(v), ValueMap::IDENTITY);
        assert!(h.counts().len() <= MAX_BINS);
        assert_eq!(h.counts().iter().sum::<u64>(), n);
        assert_eq!(h.total(), n);
    }

    #[test]
    fn slope_and_intercept_map_to_data_units() {
        let map = ValueMap {
            slope: -2.0,
            intercept: 100.0,
        };
        let (h, _) = Histogram::compute(&VoxelData::U16(vec![0, 1, 1, 5]), map);
        assert_eq!((h.min(), h.max()), (90.0, 100.0));
        // Highest data value (stored 0) is in the last bin.
        assert_eq!(h.counts()[h.bin_of(100.0)], 1);
        assert_eq!(h.counts()[h.bin_of(98.0)], 2);
        assert_eq!(h.counts()[h.bin_of(90.0)], 1);
    }

    #[test]
    fn floats_exclude_non_finite() {
        let v = vec![1.0, f32::NAN, 2.0, f32::INFINITY, f32::NEG_INFINITY, 3.0];
        let (h, bad) = Histogram::compute(&VoxelData::F32(v), ValueMap::IDENTITY);
        assert_eq!(bad, 3);
        assert_eq!(h.total(), 3);
        assert_eq!((h.min(), h.max()), (1.0, 3.0));
        assert_eq!(h.counts().iter().sum::<u64>(), 3);
        assert_eq!(h.counts()[MAX_BINS - 1], 1);
    }

    #[test]
    fn all_nan_gives_empty_range() {
        let (h, bad) = Histogram::compute(&VoxelData::F32(vec![f32::NAN; 4]), ValueMap::IDENTITY);
        assert_eq!(bad, 4);
        assert_eq!(h.total(), 0);
        assert_eq!((h.min(), h.max()), (0.0, 0.0));
    }

    #[test]
    fn quantiles_are_monotone() {
        let v: Vec<f32> = (0..10_000).map(|i| (i as f32).sqrt()).collect();
        let (h, _) = Histogram::compute(&VoxelData::F32(v), ValueMap::IDENTITY);
        let s = h.summary();
        assert!(s.p01 <= s.p50 && s.p50 <= s.p99);
        assert!((s.p50 - 5000f64.sqrt()).abs() < 2.0 * h.bin_width());
    }
}
