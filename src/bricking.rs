//! Bricked multi-resolution volumes: the geometry of a store's levels cut into bricks, and which
//! bricks a view needs ([`BrickGrid::plan`]). No GPU here: `src/gpu/bricked.rs` holds the
//! bricks this module picks.
//!
//! Coordinates: a level's voxel coordinate `u` (voxel `i`'s centre at `u = i`) relates to the
//! finest level's by `u₀ = factor · u + offset` per axis, taken from the levels' scale and
//! translation (for voxview's 2×2×2 box-mean pyramid, factor 2ˡ and offset (2ˡ − 1) / 2). Render
//! space is the finest level's box centred on the origin, as for a loaded volume.
//!
//! A brick of level `l` is one chunk: voxels `b·B … b·B + B − 1` per axis. It serves the samples
//! whose clamped level coordinate lies in `[b·B, b·B + B)`; their trilinear footprints reach voxel
//! `b·B + B`, the first voxel of the next brick (the apron the pool stores with each brick).
//!
//! **Level of detail.** A brick is refined into the bricks of the next finer level covering it
//! while one of its voxels covers more than `lod_pixels` pixels on the screen where the brick is
//! nearest to the eye (perspective), or anywhere (orthographic); bricks outside the view or the
//! crop box are culled. Every brick visited on the way down is kept, coarsest first, so a region
//! whose fine bricks have not arrived yet is drawn from a coarser one.
//!
//! **Empty bricks.** A brick is empty under the current settings when nothing in the value range
//! of its 3×3×3 brick neighbourhood (the store's per-chunk ranges, hulled) is visible: no TF
//! opacity (pre-integrated: no table entry between two of its values) and no iso value. Such a
//! brick is never loaded; its samples stand in for its values with a value inside that range.
//! The image is the same as with the brick's data as long as a step and the gradient's reach
//! stay under a brick less two voxels: a sample with opacity, its gradient samples, an iso
//! crossing's bracket and a pre-integrated segment then all lie in bricks whose neighbourhood
//! range holds the visible value, so never in an empty one ([`BrickGrid::skipping_is_exact`]).

use glam::DVec3;

use crate::camera::CameraFrame;
use crate::render::BoxGeometry;

/// Page-table state: no level holds the region yet.
pub const PAGE_MISSING: f32 = 0.0;
/// Page-table state: the region is empty under the current settings (a stand-in value follows).
pub const PAGE_EMPTY: f32 = 1.0;
/// Page-table state: a level is resident there (the texel mapping follows).
pub const PAGE_RESIDENT: f32 = 2.0;

/// Levels a pool samples (the finest ones of a deeper pyramid).
pub const MAX_LEVELS: usize = 8;

/// One level's bricks.
#[derive(Debug, Clone, PartialEq)]
pub struct LevelGeometry {
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// Brick side along x, y, z (the chunk).
    pub brick: [usize; 3],
    /// Bricks along x, y, z.
    pub grid: [usize; 3],
    /// `u₀ = factor · u + offset`.
    pub factor: DVec3,
    pub offset: DVec3,
}

impl LevelGeometry {
    #[must_use]
    pub fn new(dims: [usize; 3], brick: [usize; 3], factor: DVec3, offset: DVec3) -> Self {
        Self {
            dims,
            brick,
            grid: [0, 1, 2].map(|a| dims[a].div_ceil(brick[a].max(1))),
            factor,
            offset,
        }
    }

    /// Bricks in the level.
    #[must_use]
    pub fn count(&self) -> usize {
        self.grid.iter().product()
    }

    /// Index of brick `b` (x fastest).
    #[must_use]
    pub fn index(&self, b: [usize; 3]) -> usize {
        b[0] + self.grid[0] * (b[1] + self.grid[1] * b[2])
    }

    /// Brick of index `i`.
    #[must_use]
    pub fn brick_of(&self, i: usize) -> [usize; 3] {
        let [gx, gy, _] = self.grid;
        [i % gx, (i / gx) % gy, i / (gx * gy)]
    }
}

/// A brick: level and brick coordinates (x, y, z).
pub type BrickAt = (usize, [usize; 3]);

/// The levels of a bricked volume.
#[derive(Debug, Clone, PartialEq)]
pub struct BrickGrid {
    pub levels: Vec<LevelGeometry>,
    /// The finest level's box.
    pub geometry: BoxGeometry,
}

/// What a view sees: the camera's frame for the image size, and the crop box in render space.
#[derive(Debug, Clone, Copy)]
pub struct View {
    pub frame: CameraFrame,
    pub height: u32,
    pub crop: (DVec3, DVec3),
}

impl BrickGrid {
    /// Levels finest first; at most [`MAX_LEVELS`] are kept.
    pub fn new(mut levels: Vec<LevelGeometry>, spacing: DVec3) -> Result<Self, String> {
        let Some(first) = levels.first() else {
            return Err("a bricked volume needs at least one level".into());
        };
        if levels
            .iter()
            .any(|l| l.dims.contains(&0) || l.brick.contains(&0))
        {
            return Err("a level has no voxels or an empty brick".into());
        }
        if levels.iter().any(|l| {
            !(l.factor.min_element() > 0.0 && l.factor.is_finite() && l.offset.is_finite())
        }) {
            return Err("a level's scale is not a positive multiple of the finest level's".into());
        }
        let geometry = BoxGeometry::new(first.dims, spacing);
        levels.truncate(MAX_LEVELS);
        Ok(Self { levels, geometry })
    }

    /// The levels of an OME-Zarr store (3D, axes z, y, x), each chunk a brick; spacing from the
    /// finest level's scale, in the units a loaded level would have.
    pub fn of_store(store: &crate::volume::io::zarr::Store) -> Result<Self, String> {
        let [z, y, x] = store.spatial;
        let axes = [x, y, z];
        let l0 = &store.levels[0];
        let levels = (0..store.levels.len())
            .map(|l| {
                let lv = &store.levels[l];
                let factor = DVec3::from_array(axes.map(|a| lv.scale[a] / l0.scale[a]));
                let offset = DVec3::from_array(
                    axes.map(|a| (lv.translation[a] - l0.translation[a]) / l0.scale[a]),
                );
                LevelGeometry::new(
                    store.dims(l),
                    axes.map(|a| lv.chunks[a] as usize),
                    factor,
                    offset,
                )
            })
            .collect();
        let spacing = crate::volume::io::zarr::placement_of(store, 0).spacing;
        Self::new(levels, spacing).map_err(|e| format!("{}: {e}", store.path.display()))
    }

    /// The region of finest-level voxel coordinates holding every sample brick `b` of level `l`
    /// serves (clamped level coordinates `b·B … b·B + B`, from half a voxel before its first
    /// voxel; the level's last voxel reaches half a voxel past it).
    #[must_use]
    pub fn finest_region(&self, l: usize, b: [usize; 3]) -> (DVec3, DVec3) {
        let lv = &self.levels[l];
        let lo = DVec3::from_array([0, 1, 2].map(|a| (b[a] * lv.brick[a]) as f64 - 0.5));
        let hi = DVec3::from_array(
            [0, 1, 2].map(|a| (((b[a] + 1) * lv.brick[a]) as f64).min(lv.dims[a] as f64 - 0.5)),
        );
        (lv.factor * lo + lv.offset, lv.factor * hi + lv.offset)
    }

    /// The brick of level `l` whose slot (the brick with a one-voxel apron on every side) holds
    /// the trilinear footprint of every sample in finest-level brick `b0`, where one does: a
    /// sample there is taken from level `l` through that brick alone. `None` where the region
    /// straddles two bricks of the level by more than the apron.
    #[must_use]
    pub fn cover(&self, l: usize, b0: [usize; 3]) -> Option<[usize; 3]> {
        let l0 = &self.levels[0];
        let lv = &self.levels[l];
        let mut out = [0; 3];
        for a in 0..3 {
            let start = (b0[a] * l0.brick[a]) as f64;
            // Finest coordinates of the samples brick b0 serves: from half a voxel before the
            // volume (for the first brick) to the next brick, or half a voxel past the last voxel.
            let lo = if b0[a] == 0 { -0.5 } else { start };
            let hi = ((b0[a] + 1) * l0.brick[a]).min(l0.dims[a]) as f64
                - if b0[a] + 1 == l0.grid[a] { 0.5 } else { 0.0 };
            let top = lv.dims[a] as f64 - 1.0;
            let to = |u: f64| ((u - lv.offset[a]) / lv.factor[a]).clamp(0.0, top);
            let (ulo, uhi) = (to(lo), to(hi));
            let b = lv.brick[a] as f64;
            let c = ((0.5 * (ulo + uhi) / b).floor() as usize).min(lv.grid[a] - 1);
            let first = c as f64 * b;
            let last_brick = c + 1 == lv.grid[a];
            if ulo < first - 1.0 || (!last_brick && uhi.ceil() > first + b) {
                return None;
            }
            out[a] = c;
        }
        Some(out)
    }

    /// The render-space box of brick `b` of level `l` (its region, clamped to the volume's box).
    #[must_use]
    pub fn bounds(&self, l: usize, b: [usize; 3]) -> (DVec3, DVec3) {
        let (lo, hi) = self.finest_region(l, b);
        let s = self.geometry.spacing;
        let half = self.geometry.half;
        let to = |u: DVec3| ((u + 0.5) * s - half).clamp(-half, half);
        (to(lo), to(hi))
    }

    /// The bricks of level `l` overlapping a finest-level region.
    fn bricks_over(&self, l: usize, lo: DVec3, hi: DVec3) -> [std::ops::Range<usize>; 3] {
        let lv = &self.levels[l];
        let (a, b) = ((lo - lv.offset) / lv.factor, (hi - lv.offset) / lv.factor);
        [0, 1, 2].map(|k| {
            let top = lv.dims[k] as f64 - 1.0;
            let first = (a[k].clamp(0.0, top) / lv.brick[k] as f64).floor() as usize;
            let last = (b[k].clamp(0.0, top) / lv.brick[k] as f64).floor() as usize;
            first.min(lv.grid[k] - 1)..last.min(lv.grid[k] - 1) + 1
        })
    }

    /// Pixels one voxel of level `l` covers at brick `b` where it is nearest the eye; `None` if
    /// the brick is outside the view or crosses the eye's plane (then it is refined fully).
    #[must_use]
    pub fn footprint(&self, view: &View, l: usize, b: [usize; 3]) -> Option<f64> {
        let (lo, hi) = self.bounds(l, b);
        let (clo, chi) = view.crop;
        if (0..3).any(|k| hi[k] < clo[k] || lo[k] > chi[k]) {
            return None;
        }
        let f = &view.frame;
        let (r2, u2) = (f.right.length_squared(), f.up.length_squared());
        let mut depth = f64::INFINITY;
        let (mut left, mut right, mut below, mut above) = (true, true, true, true);
        let mut behind = false;
        for c in 0..8 {
            let p = DVec3::new(
                if c & 1 == 0 { lo.x } else { hi.x },
                if c & 2 == 0 { lo.y } else { hi.y },
                if c & 4 == 0 { lo.z } else { hi.z },
            );
            let d = p - f.eye;
            let z = d.dot(f.forward);
            let (mut x, mut y) = (d.dot(f.right) / r2, d.dot(f.up) / u2);
            if !f.orthographic {
                if z <= 0.0 {
                    behind = true;
                    continue;
                }
                (x, y) = (x / z, y / z);
            }
            depth = depth.min(z);
            left &= x < -1.0;
            right &= x > 1.0;
            below &= y < -1.0;
            above &= y > 1.0;
        }
        if !behind && (left || right || below || above) {
            return None;
        }
        let voxel = (self.levels[l].factor * self.geometry.spacing).max_element();
        let world_per_pixel = if f.orthographic {
            2.0 * u2.sqrt() / f64::from(view.height.max(1))
        } else if behind || depth <= 0.0 {
            return Some(f64::INFINITY);
        } else {
            2.0 * u2.sqrt() * depth / f64::from(view.height.max(1))
        };
        Some(voxel / world_per_pixel)
    }

    /// The bricks a view needs, coarsest level first and nearest first within a level: every
    /// brick in view whose parent is refined (the coarsest level's all are), less the empty ones
    /// (`empty(level, index)`). A brick is refined while a voxel of it covers more than
    /// `lod_pixels` pixels (0: down to the finest level everywhere in view).
    #[must_use]
    pub fn plan(
        &self,
        view: &View,
        lod_pixels: f64,
        empty: impl Fn(usize, usize) -> bool,
    ) -> Vec<BrickAt> {
        let top = self.levels.len() - 1;
        let mut out = Vec::new();
        let lv = &self.levels[top];
        let mut current: Vec<[usize; 3]> = (0..lv.count()).map(|i| lv.brick_of(i)).collect();
        for l in (0..=top).rev() {
            let lv = &self.levels[l];
            let mut seen = vec![false; if l > 0 { self.levels[l - 1].count() } else { 0 }];
            let mut next = Vec::new();
            let mut here: Vec<(f64, [usize; 3])> = Vec::new();
            for &b in &current {
                let Some(px) = self.footprint(view, l, b) else {
                    continue;
                };
                if !empty(l, lv.index(b)) {
                    here.push((px, b));
                }
                if l > 0 && px > lod_pixels {
                    let (lo, hi) = self.finest_region(l, b);
                    let [rx, ry, rz] = self.bricks_over(l - 1, lo, hi);
                    let child = &self.levels[l - 1];
                    for z in rz {
                        for y in ry.clone() {
                            for x in rx.clone() {
                                let i = child.index([x, y, z]);
                                if !seen[i] {
                                    seen[i] = true;
                                    next.push([x, y, z]);
                                }
                            }
                        }
                    }
                }
            }
            // Nearest (largest footprint) first.
            here.sort_by(|a, b| b.0.total_cmp(&a.0));
            out.extend(here.into_iter().map(|(_, b)| (l, b)));
            current = next;
        }
        out
    }

    /// Whether empty bricks can be left out without changing the image: the step and the
    /// gradient's reach (voxels of the level sampled) stay under the smallest brick side less two.
    #[must_use]
    pub fn skipping_is_exact(&self, step_voxels: f64, gradient_step_voxels: f64) -> bool {
        let smallest = self.levels.iter().flat_map(|l| l.brick).min().unwrap_or(0) as f64;
        step_voxels.max(gradient_step_voxels) + 2.0 <= smallest
    }

    /// Per brick of level `l` (x fastest): the hull of the ranges of its 3×3×3 neighbourhood,
    /// from per-brick ranges (`NaN` ends for a brick with no finite value).
    #[must_use]
    pub fn neighbourhood_ranges(&self, l: usize, ranges: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let lv = &self.levels[l];
        let g = lv.grid;
        let mut out = Vec::with_capacity(lv.count());
        for i in 0..lv.count() {
            let b = lv.brick_of(i);
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for z in b[2].saturating_sub(1)..(b[2] + 2).min(g[2]) {
                for y in b[1].saturating_sub(1)..(b[1] + 2).min(g[1]) {
                    for x in b[0].saturating_sub(1)..(b[0] + 2).min(g[0]) {
                        let [a, c] = ranges[lv.index([x, y, z])];
                        if a.is_finite() && c.is_finite() {
                            lo = lo.min(a);
                            hi = hi.max(c);
                        }
                    }
                }
            }
            out.push(if lo > hi { [f64::NAN; 2] } else { [lo, hi] });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::OrbitCamera;

    /// A 256³ volume in 64³ bricks with a box-mean pyramid down to one brick.
    fn grid() -> BrickGrid {
        let levels = (0..3)
            .map(|l| {
                let f = f64::from(1u32 << l);
                LevelGeometry::new(
                    [256 >> l; 3],
                    [64; 3],
                    DVec3::splat(f),
                    DVec3::splat((f - 1.0) / 2.0),
                )
            })
            .collect();
        BrickGrid::new(levels, DVec3::ONE).expect("grid")
    }

    fn view(g: &BrickGrid, camera: &OrbitCamera, size: u32) -> View {
        View {
            frame: camera.frame(g.geometry.radius(), size, size),
            height: size,
            crop: (-g.geometry.half, g.geometry.half),
        }
    }

    #[test]
    fn a_level_region_maps_onto_the_finest_voxels_it_averages() {
        let g = grid();
        // Level 1 brick 0 holds level-1 voxels 0…63, the means of finest voxels 0…127, and
        // serves level-1 coordinates up to 64 (the apron voxel): finest 2 · 64 + 0.5.
        let (lo, hi) = g.finest_region(1, [0, 0, 0]);
        assert_eq!(lo, DVec3::splat(-0.5));
        assert_eq!(hi, DVec3::splat(2.0 * 64.0 + 0.5));
        // The last brick of a level ends at the volume's edge.
        let (_, hi) = g.finest_region(0, [3, 3, 3]);
        assert_eq!(hi, DVec3::splat(255.5));
        let (lo, hi) = g.bounds(0, [3, 3, 3]);
        assert_eq!((lo, hi), (DVec3::splat(64.0), DVec3::splat(128.0)));
    }

    #[test]
    fn every_finest_brick_is_covered_by_one_brick_of_each_level() {
        let g = grid();
        for l in 0..3 {
            for i in 0..g.levels[0].count() {
                let b0 = g.levels[0].brick_of(i);
                let c = g.cover(l, b0).expect("covered");
                assert_eq!(c, b0.map(|b| b >> l), "level {l} brick {b0:?}");
            }
        }
        // A level whose offset puts a region across two bricks by more than the apron.
        let mut odd = g.clone();
        odd.levels[1].offset = DVec3::splat(-4.0);
        assert_eq!(odd.cover(1, [1, 0, 0]), None);
    }

    #[test]
    fn plan_refines_by_footprint_and_lists_coarse_first() {
        let g = grid();
        let cam = OrbitCamera::default();
        // A small image: a finest voxel covers well under a pixel, the coarsest level suffices.
        let small = g.plan(&view(&g, &cam, 32), 1.0, |_, _| false);
        assert_eq!(small, vec![(2, [0, 0, 0])]);
        // lod 0: every brick of every level in view, coarsest first.
        let all = g.plan(&view(&g, &cam, 512), 0.0, |_, _| false);
        assert_eq!(all.len(), 1 + 8 + 64);
        assert!(all.windows(2).all(|w| w[0].0 >= w[1].0));
        // A large image reaches the finest level.
        let big = g.plan(&view(&g, &cam, 2048), 1.0, |_, _| false);
        assert!(big.iter().any(|b| b.0 == 0), "{big:?}");
        // Empty bricks are left out but their children still visited.
        let some = g.plan(&view(&g, &cam, 512), 0.0, |l, _| l == 1);
        assert_eq!(some.len(), 1 + 64);
    }

    #[test]
    fn bricks_outside_the_view_or_the_crop_are_culled() {
        let g = grid();
        let mut cam = OrbitCamera::default();
        cam.distance *= 0.35;
        let near = g.plan(&view(&g, &cam, 512), 0.0, |_, _| false);
        let full = g.plan(&view(&g, &OrbitCamera::default(), 512), 0.0, |_, _| false);
        assert!(near.len() < full.len(), "{} / {}", near.len(), full.len());
        let mut v = view(&g, &OrbitCamera::default(), 512);
        v.crop = (-g.geometry.half, DVec3::new(-60.0, 128.0, 128.0));
        let cropped = g.plan(&v, 0.0, |_, _| false);
        assert!(cropped.iter().filter(|b| b.0 == 0).all(|b| b.1[0] <= 1));
        assert_eq!(cropped.iter().filter(|b| b.0 == 0).count(), 2 * 16);
    }

    #[test]
    fn neighbourhood_ranges_hull_the_surrounding_bricks() {
        let g = grid();
        let mut r = vec![[0.0, 0.0]; 64];
        r[g.levels[0].index([1, 1, 1])] = [5.0, 9.0];
        r[g.levels[0].index([3, 3, 3])] = [f64::NAN; 2];
        let n = g.neighbourhood_ranges(0, &r);
        assert_eq!(n[g.levels[0].index([0, 0, 0])], [0.0, 9.0]);
        assert_eq!(n[g.levels[0].index([2, 2, 2])], [0.0, 9.0]);
        assert_eq!(n[g.levels[0].index([3, 3, 3])], [0.0, 0.0]);
        assert_eq!(n[g.levels[0].index([3, 0, 0])], [0.0, 0.0]);
        assert!(g.skipping_is_exact(1.0, 1.0));
        assert!(!g.skipping_is_exact(63.0, 1.0));
    }
}
