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

/// A slice view's detail: a rectangle of one level's voxels on one of its slices, read from
/// that level's bricks and shown over the overview (the level loaded whole).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SliceDetail {
    pub level: usize,
    /// The voxel axes across and down the view, and the normal.
    pub axes: [usize; 3],
    /// The level's slice along the normal.
    pub slice: usize,
    /// The level's voxels along the across and down axes: `lo[k] .. hi[k]`.
    pub lo: [usize; 2],
    pub hi: [usize; 2],
}

impl SliceDetail {
    /// Voxels across and down.
    #[must_use]
    pub fn size(&self) -> [usize; 2] {
        [self.hi[0] - self.lo[0], self.hi[1] - self.lo[1]]
    }

    /// Its voxels as a texture's dimensions (x, y, z): the across and down sizes on their
    /// axes, one along the normal.
    #[must_use]
    pub fn dims(&self) -> [usize; 3] {
        let mut d = [1; 3];
        let s = self.size();
        d[self.axes[0]] = s[0];
        d[self.axes[1]] = s[1];
        d
    }
}

/// What a slice view shows of its slice, in texture coordinates of the level it draws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SliceViewport {
    /// The slice along the normal.
    pub t_slice: f64,
    /// The range shown across and down.
    pub visible: [[f64; 2]; 2],
    /// Pixels across and down.
    pub view_px: [f64; 2],
    /// The crosshair across and down: a detail is centred on it.
    pub focus: [f64; 2],
}

impl BrickGrid {
    /// Level `to`'s voxel coordinate (voxel centres at integers) of texture coordinate `t`
    /// (0 … 1 over the volume) of level `from` along `axis`.
    #[must_use]
    pub fn level_coordinate(&self, from: usize, to: usize, axis: usize, t: f64) -> f64 {
        let (f, g) = (&self.levels[from], &self.levels[to]);
        let u = t * f.dims[axis] as f64 - 0.5;
        (f.factor[axis] * u + f.offset[axis] - g.offset[axis]) / g.factor[axis]
    }

    /// The detail a slice view of level `overview` (voxel axes across, down and the normal:
    /// `axes`) shows: on its slice, the finest level whose voxels cover at least a pixel
    /// where the view shows its visible range, over the visible voxels — at most `max_side`
    /// a side, centred on the crosshair. `None` where the overview is that level or finer, or
    /// nothing of the slice is visible.
    #[must_use]
    pub fn slice_detail(
        &self,
        overview: usize,
        axes: [usize; 3],
        view: &SliceViewport,
        max_side: usize,
    ) -> Option<SliceDetail> {
        let SliceViewport {
            t_slice,
            visible,
            view_px,
            focus,
        } = *view;
        let lo_t = visible.map(|v| v[0].min(v[1]).max(0.0));
        let hi_t = visible.map(|v| v[0].max(v[1]).min(1.0));
        if (0..2).any(|k| hi_t[k] <= lo_t[k] || view_px[k] < 1.0) || max_side == 0 {
            return None;
        }
        // Voxels of level l over the visible range, per pixel; the finest level with at most
        // one a pixel.
        let per_px = |l: usize, k: usize| {
            let a = axes[k];
            (self.level_coordinate(overview, l, a, hi_t[k])
                - self.level_coordinate(overview, l, a, lo_t[k]))
                / view_px[k]
        };
        let level = (0..self.levels.len().min(overview + 1))
            .find(|&l| (0..2).all(|k| per_px(l, k) <= 1.0))
            .unwrap_or(overview);
        if level >= overview {
            return None;
        }
        let lv = &self.levels[level];
        let n = axes[2];
        let slice = self
            .level_coordinate(overview, level, n, t_slice)
            .round()
            .clamp(0.0, lv.dims[n] as f64 - 1.0) as usize;
        let mut lo = [0; 2];
        let mut hi = [0; 2];
        for k in 0..2 {
            let a = axes[k];
            let top = lv.dims[a];
            let to = |t: f64| self.level_coordinate(overview, level, a, t);
            // The voxels whose footprint meets the visible range.
            let first = (to(lo_t[k]) - 0.5).floor().clamp(0.0, top as f64) as usize;
            let last = ((to(hi_t[k]) + 0.5).ceil().max(0.0) as usize + 1).min(top);
            let (mut a0, mut a1) = (first, last.max(first + 1).min(top));
            if a1 - a0 > max_side {
                let c = to(focus[k]).round().clamp(0.0, top as f64 - 1.0) as usize;
                a0 = c.saturating_sub(max_side / 2).clamp(a0, a1 - max_side);
                a1 = a0 + max_side;
            }
            if a1 <= a0 {
                return None;
            }
            lo[k] = a0;
            hi[k] = a1;
        }
        Some(SliceDetail {
            level,
            axes,
            slice,
            lo,
            hi,
        })
    }

    /// The bricks (x, y, z) of its level that hold a slice detail's voxels.
    #[must_use]
    pub fn slice_detail_bricks(&self, d: &SliceDetail) -> Vec<[usize; 3]> {
        let lv = &self.levels[d.level];
        let mut range = [0..1, 0..1, 0..1];
        for k in 0..2 {
            let a = d.axes[k];
            range[a] = d.lo[k] / lv.brick[a]..(d.hi[k] - 1) / lv.brick[a] + 1;
        }
        let n = d.axes[2];
        range[n] = d.slice / lv.brick[n]..d.slice / lv.brick[n] + 1;
        let mut out = Vec::new();
        for z in range[2].clone() {
            for y in range[1].clone() {
                for x in range[0].clone() {
                    out.push([x, y, z]);
                }
            }
        }
        out
    }

    /// The affine map from texture coordinates of level `overview` to those of a slice
    /// detail, across and down: `d = t · scale + offset` (0 … 1 over the detail's voxels).
    #[must_use]
    pub fn slice_detail_map(&self, overview: usize, d: &SliceDetail) -> ([f64; 2], [f64; 2]) {
        let size = d.size();
        let mut scale = [0.0; 2];
        let mut offset = [0.0; 2];
        for k in 0..2 {
            let a = d.axes[k];
            let u0 = self.level_coordinate(overview, d.level, a, 0.0);
            let u1 = self.level_coordinate(overview, d.level, a, 1.0);
            let w = size[k] as f64;
            // Level coordinate u → detail texture coordinate (u − lo + 0.5) / w.
            scale[k] = (u1 - u0) / w;
            offset[k] = (u0 - d.lo[k] as f64 + 0.5) / w;
        }
        (scale, offset)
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

    /// A slice view zoomed in on the overview (level 2) gets the finest level whose voxels
    /// cover a pixel, over the visible voxels, capped around the crosshair; zoomed out, none.
    #[test]
    fn slice_details_take_the_level_a_pixel_resolves_around_the_crosshair() {
        let g = grid();
        let axes = [0, 1, 2];
        let vp = |t_slice, visible, view_px, focus| SliceViewport {
            t_slice,
            visible,
            view_px,
            focus,
        };
        // The whole slice on 64 pixels: level 2 (64 voxels) is the overview itself.
        let whole = [[0.0, 1.0]; 2];
        assert_eq!(
            g.slice_detail(2, axes, &vp(0.5, whole, [64.0; 2], [0.5; 2]), 512),
            None
        );
        // On 256 pixels: level 0, every voxel (256 a side).
        let d = g
            .slice_detail(2, axes, &vp(32.5 / 64.0, whole, [256.0; 2], [0.5; 2]), 512)
            .expect("detail");
        assert_eq!((d.level, d.lo, d.hi), (0, [0, 0], [256, 256]));
        // The overview's slice 32 of 64 (texture 32.5/64) is level 0's slice 130 (its four
        // voxels 128…131, centred at 129.5, rounded to the nearer).
        assert_eq!(d.slice, 130);
        assert_eq!(g.slice_detail_bricks(&d).len(), 16);
        // On 128 pixels: level 1.
        let d = g
            .slice_detail(2, axes, &vp(0.5, whole, [128.0; 2], [0.5; 2]), 512)
            .expect("detail");
        assert_eq!((d.level, d.hi), (1, [128, 128]));
        // Zoomed on a quarter of the slice, 100 pixels: level 0 over that quarter (with a
        // voxel's margin), capped to 40 voxels around the crosshair.
        let d = g
            .slice_detail(
                2,
                axes,
                &vp(0.5, [[0.5, 0.75], [0.25, 0.5]], [100.0; 2], [0.6, 0.4]),
                40,
            )
            .expect("detail");
        assert_eq!(d.level, 0);
        assert_eq!(d.size(), [40, 40]);
        let c = [0.6 * 256.0 - 0.5, 0.4 * 256.0 - 0.5];
        for (lo, c) in d.lo.iter().zip(c) {
            assert!((*lo as f64 - (c - 20.0)).abs() <= 1.0, "{d:?}");
        }
        // The map puts the detail's voxel centres where the overview has them.
        let (scale, offset) = g.slice_detail_map(2, &d);
        for (k, (s, o)) in scale.iter().zip(offset).enumerate() {
            let t = (d.lo[k] as f64 + 0.5) / 256.0;
            let first = t * s + o;
            assert!((first - 0.5 / 40.0).abs() < 1e-12, "{first}");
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
