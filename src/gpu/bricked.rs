//! Bricked multi-resolution ray casting of an OME-Zarr store that need not fit one texture or the
//! GPU: [`BrickedScene`] streams the bricks a view needs ([`crate::bricking::BrickGrid::plan`])
//! from a [`BrickCache`] (background threads, a CPU memory budget) into a brick pool — one 3D
//! texture of slots, each a brick plus a one-voxel apron on every side — within a GPU memory
//! budget, evicting the least recently used bricks the view no longer needs, and ray casts it
//! through a page table over the finest level's bricks that names, for each, the finest level
//! resident there (`shaders/common/bricks.wgsl`: one lookup a sample). Each [`BrickedScene::render`] uploads what has
//! arrived since the last (at most `upload_per_frame` bytes) and renders with it: the image
//! refines as bricks stream in, drawn from coarser levels until the finer ones are resident.
//!
//! A brick that cannot be read (a missing or truncated chunk, a dropped connection) stays out:
//! its region is drawn from the coarser level, or missing (the texture value of the range's low
//! end) where no level holds it, and [`BrickStats::first_error`] says why.

use std::collections::HashMap;

use super::GpuContext;
use super::classify::{ClassTable, Classifier};
use super::occupancy::{Occupancy, OccupancyKey, cell_occupancy};
use super::params::wgsl_struct;
use super::raycast::Raycaster;
use super::renderer::{BrickBuffers, Frame, MethodRenderer};
use super::scene::RenderRequest;
use super::texture::{Encoding, Precision, VolumeTexture};
use crate::bricking::{
    BrickAt, BrickGrid, LevelGeometry, MAX_LEVELS, PAGE_EMPTY, PAGE_MISSING, PAGE_RESIDENT, View,
};
use crate::camera::OrbitCamera;
use crate::method::Method;
use crate::render::{BlendMode, Crop, Gradients, RenderSettings};
use crate::skipping::MinMaxGrid;
use crate::volume::io::zarr::Store;
use crate::volume::io::zarr::bricks::{Brick, BrickCache, BrickKey};

/// Budgets and level of detail of a bricked scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrickedOptions {
    /// Bytes of the brick pool on the GPU.
    pub gpu_budget: u64,
    /// Bytes of decoded bricks kept in memory.
    pub cpu_budget: u64,
    /// Threads fetching and decoding bricks.
    pub threads: usize,
    /// A brick is refined while one of its voxels covers more than this many pixels (0: the
    /// finest level everywhere in view).
    pub lod_pixels: f64,
    /// Bytes uploaded to the pool by one rendering at most (the rest by the next ones).
    pub upload_per_frame: u64,
}

impl Default for BrickedOptions {
    fn default() -> Self {
        Self {
            gpu_budget: 512 << 20,
            cpu_budget: 1024 << 20,
            threads: std::thread::available_parallelism().map_or(2, usize::from),
            lod_pixels: 1.0,
            upload_per_frame: 64 << 20,
        }
    }
}

/// Counters and high-water marks of a bricked scene.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BrickStats {
    /// Bricks the current view needs (not empty, in view, at their level of detail).
    pub wanted: usize,
    /// Of those, the ones the pool holds.
    pub resident: usize,
    /// Of those, the ones that could not be read.
    pub failed: usize,
    /// Bricks left out as empty under the current settings (all levels).
    pub empty: usize,
    /// Wanted bricks the pool has no room for (the budget is too small for the view).
    pub over_budget: usize,
    pub uploads: u64,
    pub evictions: u64,
    /// Bytes the scene holds on the GPU (pool, page table, occupancy, parameters), and the
    /// most it held.
    pub gpu_bytes: u64,
    pub gpu_high_water: u64,
    /// Bytes of decoded bricks in memory now, and the most there were.
    pub cpu_bytes: u64,
    pub cpu_high_water: u64,
    /// The first brick that could not be read, and why.
    pub first_error: Option<String>,
    /// Every wanted brick of the coarsest level in view is resident (or failed): the whole view
    /// is drawn, at some level.
    pub coarse_complete: bool,
    /// The step's unit in finest-level voxels: the scale of the finest level the view wants
    /// (1 when it reaches the finest level).
    pub step_factor: f64,
}

impl BrickStats {
    /// Every wanted brick the pool has room for is resident or failed: streaming more will not
    /// change the image until the view or the settings change.
    #[must_use]
    pub fn settled(&self) -> bool {
        self.resident + self.failed + self.over_budget == self.wanted
    }

    /// Settled, and the pool had room for every wanted brick: the view at full detail.
    #[must_use]
    pub fn complete(&self) -> bool {
        self.settled() && self.over_budget == 0
    }
}

wgsl_struct! {
    /// The pool's description (`Bricking` in `shaders/common/bricks.wgsl`).
    pub struct GpuBricking {
        pub top: [f32; 3],
        pub missing: f32,
        pub brick: [f32; 3],
        pub pad0: u32,
        pub grid: [u32; 3],
        pub pad1: u32,
        pub inv_pool: [f32; 3],
        pub pad2: u32,
    }
}

/// What the plan was made for.
#[derive(Debug, Clone, PartialEq)]
struct PlanKey {
    camera: OrbitCamera,
    size: (u32, u32),
    crop: Crop,
    empty_version: u64,
}

/// A store's bricks on the GPU and what ray casting them needs.
pub struct BrickedScene {
    ctx: GpuContext,
    cache: BrickCache,
    /// Decoded bricks the CPU budget holds.
    cache_bricks: usize,
    /// The step's unit in finest-level voxels ([`BrickStats::step_factor`]).
    step_factor: f64,
    /// The finest level the view wants: the page table draws no finer one.
    finest_drawn: usize,
    pub grid: BrickGrid,
    opts: BrickedOptions,
    encoding: Encoding,
    pool: VolumeTexture,
    slot_side: [usize; 3],
    slots: [usize; 3],
    slot_of: HashMap<BrickAt, usize>,
    /// Per level, per brick: its slot, if resident.
    resident: Vec<Vec<Option<u32>>>,
    /// Per level, per finest-level brick: the level's brick covering it (`BrickGrid::cover`).
    cover: Vec<Vec<Option<usize>>>,
    /// Per slot: the brick it holds and when it was last wanted.
    holder: Vec<Option<(BrickAt, u64)>>,
    free: Vec<usize>,
    /// Per level, per brick: the stored range of its 3×3×3 neighbourhood (`None`: the store
    /// records no ranges for the level).
    neighbourhood: Vec<Option<Vec<[f64; 2]>>>,
    /// Per level, per brick: the stand-in texture value of an empty brick.
    empty: Vec<Vec<Option<f32>>>,
    empty_key: Option<(OccupancyKey, u64, u64)>,
    empty_version: u64,
    pages: Vec<[[f32; 4]; 2]>,
    pages_buf: wgpu::Buffer,
    info_buf: wgpu::Buffer,
    pages_dirty: bool,
    plan: Vec<BrickAt>,
    plan_key: Option<PlanKey>,
    failed: HashMap<BrickAt, String>,
    tick: u64,
    classifier: Classifier,
    class: Option<ClassTable>,
    /// No skipping (`--no-skip`, or bricks that are not cubes).
    occupancy: Occupancy,
    /// Skipping by bricks: one texel a finest-level brick, 0 where the page table says empty.
    brick_occupancy: Option<Occupancy>,
    no_gradients: wgpu::TextureView,
    raycaster: Raycaster,
    /// The volume's value range in data units (from the finest level's chunk ranges).
    pub range: [f64; 2],
    pre_size: usize,
    pub stats: BrickStats,
    /// What the user should know about this store's rendering (ranges estimated, levels left).
    pub notes: Vec<String>,
}

impl std::fmt::Debug for BrickedScene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BrickedScene")
            .field("levels", &self.grid.levels.len())
            .field("slots", &self.slots)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

/// A brick and its 26 neighbours, as [`BrickedScene::parts`] gathers them.
type Parts = [Option<std::sync::Arc<Brick>>; 27];

fn f3(v: glam::DVec3) -> [f32; 3] {
    v.as_vec3().to_array()
}

/// Slots per axis of a pool: at least `want` slots where the budget's `most` and the texture's
/// `per_axis` limits allow (else as many as they allow), never more than `most`; the fewest
/// slots past `want`, then the most nearly cubic.
fn pool_shape(want: usize, most: usize, per_axis: [usize; 3]) -> [usize; 3] {
    let mut best = ([1, 1, 1], (1usize, usize::MAX, usize::MAX));
    for sx in 1..=per_axis[0].min(want) {
        for sy in 1..=per_axis[1].min(want.div_ceil(sx)) {
            let sz = want.div_ceil(sx * sy).min(per_axis[2]);
            let mut n = sx * sy * sz;
            let mut shape = [sx, sy, sz];
            if n > most {
                // Fewer layers, to stay within the budget.
                let z = (most / (sx * sy)).min(per_axis[2]);
                if z == 0 {
                    continue;
                }
                shape[2] = z;
                n = sx * sy * z;
            }
            // Rank: the slots that count (up to `want`) first, then fewer in all, then the
            // longest side.
            let key = (
                n.min(want),
                usize::MAX - n,
                usize::MAX - sx.max(sy).max(shape[2]),
            );
            if key > best.1 {
                best = (shape, key);
            }
        }
    }
    best.0
}

impl BrickedScene {
    /// Open a scanned store (3D, axes z, y, x) for bricked ray casting.
    pub fn open(ctx: &GpuContext, store: Store, opts: BrickedOptions) -> Result<Self, String> {
        let grid = BrickGrid::of_store(&store)?;
        let mut notes = Vec::new();
        if store.levels.len() > MAX_LEVELS {
            notes.push(format!(
                "the store has {} levels; the {MAX_LEVELS} finest are rendered",
                store.levels.len()
            ));
        }
        let ty = store.levels[0].voxel.ok_or_else(|| {
            format!(
                "{}: level 0 is {}, not a voxel type voxview reads",
                store.path.display(),
                store.levels[0].dtype
            )
        })?;
        if store.levels[..grid.levels.len()]
            .iter()
            .any(|l| l.voxel != Some(ty))
        {
            return Err(format!(
                "{}: the levels do not all have level 0's type",
                store.path.display()
            ));
        }
        let encoding = Encoding::exact(ctx, ty, Precision::Exact).ok_or_else(|| {
            "this GPU has neither 16-bit normalized nor filterable 32-bit float textures, which a brick pool needs".to_string()
        })?;
        let map = store.value_map();
        // A brick's slot is assembled from its 27-brick neighbourhood, all resident at once in
        // the cache; twice that leaves room for the next bricks' fetches.
        let brick_bytes = store.levels[..grid.levels.len()]
            .iter()
            .map(|l| l.chunks.iter().product::<u64>() * ty.size() as u64)
            .max()
            .unwrap_or(1)
            .max(1);
        let cache_bricks = (opts.cpu_budget / brick_bytes) as usize;
        if cache_bricks < 2 * 27 {
            return Err(format!(
                "a CPU budget of {:.1} MiB holds {cache_bricks} decoded bricks; assembling one needs its 27 neighbours at once, and streaming twice that: at least {:.1} MiB",
                opts.cpu_budget as f64 / f64::from(1u32 << 20),
                (2 * 27 * brick_bytes) as f64 / f64::from(1u32 << 20)
            ));
        }
        let cache =
            BrickCache::open(store, opts.cpu_budget, opts.threads).map_err(|e| e.to_string())?;
        let grid_levels = grid.levels.len();
        // Per-brick stored ranges where the store has them.
        let per_level: Vec<Option<Vec<[f64; 2]>>> = (0..grid_levels)
            .map(|l| {
                let lv = &grid.levels[l];
                (0..lv.count())
                    .map(|i| {
                        let [x, y, z] = lv.brick_of(i);
                        cache.chunk_range(BrickKey {
                            level: l,
                            chunk: [z as u64, y as u64, x as u64],
                        })
                    })
                    .collect::<Option<Vec<_>>>()
            })
            .collect();
        let stored_range = match &per_level[0] {
            Some(r) => r
                .iter()
                .filter(|r| r[0].is_finite() && r[1].is_finite())
                .fold(None, |acc: Option<[f64; 2]>, r| {
                    Some(acc.map_or(*r, |a| [a[0].min(r[0]), a[1].max(r[1])]))
                })
                .unwrap_or([0.0, 0.0]),
            None => {
                notes.push(
                    "the store records no per-chunk value ranges: the value range is the stored type's, and no brick is known to be empty (voxview convert writes them)".into(),
                );
                match ty {
                    crate::volume::VoxelType::U8 => [0.0, 255.0],
                    crate::volume::VoxelType::U16 => [0.0, 65535.0],
                    crate::volume::VoxelType::I16 => [-32768.0, 32767.0],
                    crate::volume::VoxelType::F32 => [0.0, 1.0],
                }
            }
        };
        let range = {
            let (a, b) = (map.apply(stored_range[0]), map.apply(stored_range[1]));
            [a.min(b), a.max(b)]
        };
        let neighbourhood: Vec<_> = per_level
            .iter()
            .enumerate()
            .map(|(l, r)| r.as_ref().map(|r| grid.neighbourhood_ranges(l, r)))
            .collect();

        // The pool: slots of the largest brick plus its apron, as many as the budget holds
        // beside the page table and parameters (and no more than the store has bricks).
        let slot_side =
            [0, 1, 2].map(|a| grid.levels.iter().map(|l| l.brick[a]).max().unwrap_or(1) + 2);
        let slot_bytes = slot_side.iter().product::<usize>() * encoding.texel_bytes();
        let limit = ctx.device.limits().max_texture_dimension_3d as usize;
        let per_axis = slot_side.map(|s| (limit / s).max(1));
        let tables = Self::table_bytes(&grid);
        let n = (opts.gpu_budget.saturating_sub(tables) / slot_bytes as u64) as usize;
        if n == 0 {
            return Err(format!(
                "a GPU budget of {:.1} MiB does not hold one brick ({:.1} MiB) beside the page table ({:.1} MiB)",
                opts.gpu_budget as f64 / f64::from(1u32 << 20),
                slot_bytes as f64 / f64::from(1u32 << 20),
                tables as f64 / f64::from(1u32 << 20)
            ));
        }
        let want = n.min(grid.levels.iter().map(LevelGeometry::count).sum());
        let slots = pool_shape(want, n, per_axis);
        let [sx, sy, sz] = slots;
        let pool_dims = [0, 1, 2].map(|a| (slots[a] * slot_side[a]) as u32);
        let pool = VolumeTexture::blank(ctx, "brick pool", pool_dims, encoding, map);
        let slot_count = sx * sy * sz;

        let total = grid.levels[0].count();
        let pages = vec![[[0.0, 0.0, 0.0, PAGE_MISSING], [0.0; 4]]; total];
        let cover: Vec<Vec<Option<usize>>> = (0..grid_levels)
            .map(|l| {
                (0..total)
                    .map(|i| {
                        grid.cover(l, grid.levels[0].brick_of(i))
                            .map(|c| grid.levels[l].index(c))
                    })
                    .collect()
            })
            .collect();
        let device = &ctx.device;
        let pages_buf = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("brick pages"),
            size: (total.max(1) * 32) as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let info_buf = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("bricking"),
            size: std::mem::size_of::<GpuBricking>() as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let classifier = Classifier::new(ctx);
        let finest_brick = grid.levels[0].brick;
        let raycaster = Raycaster::bricked(ctx, &classifier.layout, finest_brick[0] as f64);
        let gpu_bytes = (slot_count * slot_bytes) as u64
            + pages_buf.size()
            + info_buf.size()
            + grid.levels[0].count() as u64;
        let empty = grid.levels.iter().map(|l| vec![None; l.count()]).collect();
        let resident = grid.levels.iter().map(|l| vec![None; l.count()]).collect();
        let scene = Self {
            ctx: ctx.clone(),
            cache,
            cache_bricks,
            step_factor: 1.0,
            finest_drawn: 0,
            opts,
            encoding,
            pool,
            slot_side,
            slots,
            slot_of: HashMap::new(),
            resident,
            cover,
            holder: vec![None; slot_count],
            free: (0..slot_count).rev().collect(),
            neighbourhood,
            empty,
            empty_key: None,
            empty_version: 0,
            pages,
            pages_buf,
            info_buf,
            pages_dirty: true,
            plan: Vec::new(),
            plan_key: None,
            failed: HashMap::new(),
            tick: 0,
            classifier,
            class: None,
            occupancy: Occupancy::none(ctx),
            brick_occupancy: None,
            no_gradients: super::gradients::placeholder(ctx),
            raycaster,
            range,
            pre_size: crate::transfer::preintegrate::table_size_for(ty, range, map.slope),
            stats: BrickStats {
                gpu_bytes,
                gpu_high_water: gpu_bytes,
                step_factor: 1.0,
                ..BrickStats::default()
            },
            notes,
            grid,
        };
        scene.write_info();
        Ok(scene)
    }

    /// The store rendered.
    #[must_use]
    pub fn store(&self) -> &Store {
        self.cache.store()
    }

    /// Slots the pool has.
    #[must_use]
    pub fn capacity(&self) -> usize {
        self.holder.len()
    }

    /// Bytes of one slot of the pool (a brick and its apron).
    #[must_use]
    pub fn slot_bytes(&self) -> u64 {
        (self.slot_side.iter().product::<usize>() * self.encoding.texel_bytes()) as u64
    }

    /// Bytes of the page table and the pool's parameters for a grid (counted in the budget).
    fn table_bytes(grid: &BrickGrid) -> u64 {
        // A page entry and an occupancy byte a finest brick.
        (grid.levels[0].count() * (std::mem::size_of::<[[f32; 4]; 2]>() + 1)
            + std::mem::size_of::<GpuBricking>()) as u64
    }

    /// The options the scene was opened with.
    #[must_use]
    pub fn options(&self) -> BrickedOptions {
        self.opts
    }

    fn write_info(&self) {
        let l0 = &self.grid.levels[0];
        let pool = [0, 1, 2].map(|a| (self.slots[a] * self.slot_side[a]) as f32);
        let info = GpuBricking {
            top: l0.dims.map(|d| d as f32 - 1.0),
            missing: self.pool.texture_from_data(self.range[0]) as f32,
            brick: l0.brick.map(|b| b as f32),
            grid: l0.grid.map(|g| g as u32),
            inv_pool: pool.map(|p| 1.0 / p),
            ..bytemuck::Zeroable::zeroed()
        };
        self.ctx
            .queue
            .write_buffer(&self.info_buf, 0, bytemuck::bytes_of(&info));
    }

    /// The page entry of finest-level brick `i`: the finest level resident or empty there.
    /// Resident: the pool texel of finest-level voxel coordinate u₀ is `u₀ · k + d`, where the
    /// level's coordinate is u = (u₀ − offset) / factor and slot texel t holds the level's voxel
    /// `c·B − 1 + t` of its brick c: k = 1 / factor, d = slot·S − offset·k − c·B + 1 (and + ½
    /// for texel centres).
    fn entry(&self, i: usize) -> [[f32; 4]; 2] {
        for l in self.finest_drawn..self.grid.levels.len() {
            let Some(c) = self.cover[l][i] else {
                continue;
            };
            if let Some(s) = self.resident[l][c] {
                let lv = &self.grid.levels[l];
                let [px, py, _] = self.slots;
                let s = s as usize;
                let slot = [s % px, (s / px) % py, s / (px * py)];
                let brick = lv.brick_of(c);
                let k = 1.0 / lv.factor;
                let d = glam::DVec3::from_array([0, 1, 2].map(|a| {
                    (slot[a] * self.slot_side[a]) as f64 - (brick[a] * lv.brick[a]) as f64 + 1.5
                })) - lv.offset * k;
                let (k, d) = (f3(k), f3(d));
                return [[k[0], k[1], k[2], PAGE_RESIDENT], [d[0], d[1], d[2], 0.0]];
            }
            if let Some(v) = self.empty[l][c] {
                return [[0.0, 0.0, 0.0, PAGE_EMPTY], [0.0, 0.0, 0.0, v]];
            }
        }
        [[0.0, 0.0, 0.0, PAGE_MISSING], [0.0; 4]]
    }

    /// Mark the page table for rebuilding (a brick arrived or left, emptiness changed).
    fn set_page(&mut self, at: BrickAt) {
        let (l, b) = at;
        let i = self.grid.levels[l].index(b);
        self.resident[l][i] = self.slot_of.get(&at).map(|&s| s as u32);
        self.pages_dirty = true;
    }

    fn rebuild_pages(&mut self) {
        for i in 0..self.pages.len() {
            self.pages[i] = self.entry(i);
        }
        // Skipping by bricks: the ray caster's cells are cubes, so only for cubic bricks.
        let [bx, by, bz] = self.grid.levels[0].brick;
        if bx == by && by == bz {
            let occ: Vec<u8> = self
                .pages
                .iter()
                .map(|p| u8::from(p[0][3] != PAGE_EMPTY))
                .collect();
            let cells = self.grid.levels[0].grid.map(|n| n as u32);
            self.brick_occupancy = Some(Occupancy::of_cells(&self.ctx, cells, &occ));
        }
    }

    /// Recompute which bricks are empty when what emptiness depends on has changed.
    fn update_empty(&mut self, settings: &RenderSettings) {
        let step = settings.step;
        let grad = settings.shading.gradient_step;
        let key = OccupancyKey::of(settings, true);
        if self
            .empty_key
            .as_ref()
            .is_some_and(|(k, s, g)| *k == key && *s == step.to_bits() && *g == grad.to_bits())
        {
            return;
        }
        // In the voxels of any level drawn (the finest wanted or coarser), the step is at most
        // the request's.
        let exact =
            settings.blend == BlendMode::Composite && self.grid.skipping_is_exact(step, grad);
        let mut count = 0;
        for l in 0..self.grid.levels.len() {
            let lv = &self.grid.levels[l];
            let flags = match (&self.neighbourhood[l], exact) {
                (Some(ranges), true) => {
                    let mm = MinMaxGrid {
                        cells: lv.grid,
                        ranges: ranges.clone(),
                        slopes: Vec::new(),
                    };
                    let occ =
                        cell_occupancy(settings, &self.pool, self.range, &mm, self.class.as_ref());
                    occ.iter()
                        .zip(ranges)
                        .map(|(&o, r)| {
                            (o == 0).then(|| {
                                let lo = if r[0].is_finite() { r[0] } else { 0.0 };
                                ((lo - self.pool.bias) / self.pool.scale) as f32
                            })
                        })
                        .collect()
                }
                _ => vec![None; lv.count()],
            };
            count += flags.iter().filter(|f| f.is_some()).count();
            self.empty[l] = flags;
        }
        self.stats.empty = count;
        self.pages_dirty = true;
        self.empty_key = Some((key, step.to_bits(), grad.to_bits()));
        self.empty_version += 1;
    }

    fn key(at: BrickAt) -> BrickKey {
        let (l, [x, y, z]) = at;
        BrickKey {
            level: l,
            chunk: [z as u64, y as u64, x as u64],
        }
    }

    /// The brick and its 26 neighbours (x fastest, offsets −1, 0, 1; `None` past the grid's
    /// edge or where a neighbour cannot be read), once all have arrived; `Err` when the brick
    /// itself failed. Each missing one is requested while `allowance` lasts (one each).
    fn parts(&self, at: BrickAt, allowance: &mut usize) -> Option<Result<Parts, String>> {
        let (l, b) = at;
        let g = self.grid.levels[l].grid;
        let mut out: Parts = Default::default();
        let mut ready = true;
        for (i, part) in out.iter_mut().enumerate() {
            let d = [i % 3, (i / 3) % 3, i / 9];
            let n = [0, 1, 2].map(|a| (b[a] + d[a]).wrapping_sub(1));
            if (0..3).any(|a| n[a] >= g[a]) {
                continue;
            }
            let key = Self::key((l, n));
            match self.cache.get(key) {
                Some(Ok(brick)) => *part = Some(brick),
                Some(Err(e)) if i == 13 => return Some(Err(e)),
                Some(Err(_)) => {}
                None => {
                    if *allowance > 0 {
                        *allowance -= 1;
                        self.cache.request(key);
                    }
                    ready = false;
                }
            }
        }
        ready.then_some(Ok(out))
    }

    /// The slot texels of a brick from its parts: the brick's voxels and its apron, the edge
    /// voxel repeated past the volume's edge (and in place of a neighbour that cannot be read).
    fn assemble(&self, at: BrickAt, parts: &Parts) -> Vec<u8> {
        let (l, b) = at;
        let lv = &self.grid.levels[l];
        let [sx, sy, sz] = self.slot_side;
        let mut out = Vec::with_capacity(sx * sy * sz * self.encoding.texel_bytes());
        // Per axis and slot texel: the level voxel it holds, clamped to the volume, as (part
        // offset 0/1/2, voxel within that part).
        let axis = |a: usize, s: usize| -> Vec<(usize, usize)> {
            let first = b[a] * lv.brick[a];
            (0..s)
                .map(|t| {
                    let g = (first + t.min(lv.brick[a] + 1))
                        .saturating_sub(1)
                        .min(lv.dims[a] - 1);
                    if g < first {
                        (0, lv.brick[a] - 1)
                    } else if g >= first + lv.brick[a] {
                        (2, g - first - lv.brick[a])
                    } else {
                        (1, g - first)
                    }
                })
                .collect()
        };
        let (ax, ay, az) = (axis(0, sx), axis(1, sy), axis(2, sz));
        for &(pz, z) in &az {
            for &(py, y) in &ay {
                for &(px, x) in &ax {
                    let i = px + 3 * py + 9 * pz;
                    let (brick, v) = match &parts[i] {
                        Some(p) => (p.as_ref(), [x, y, z]),
                        // A neighbour that cannot be read: the brick's own nearest voxel.
                        None => {
                            let own = parts[13].as_ref().expect("the brick itself is present");
                            let near = |p: usize, v: usize, n: usize| match p {
                                0 => 0,
                                2 => n - 1,
                                _ => v,
                            };
                            (
                                own.as_ref(),
                                [
                                    near(px, x, own.dims[0]),
                                    near(py, y, own.dims[1]),
                                    near(pz, z, own.dims[2]),
                                ],
                            )
                        }
                    };
                    let idx = v[0] + brick.dims[0] * (v[1] + brick.dims[1] * v[2]);
                    self.encoding.push(&brick.data, idx, &mut out);
                }
            }
        }
        out
    }

    fn upload(&mut self, at: BrickAt, slot: usize, texels: &[u8]) {
        let [px, py, _] = self.slots;
        let s = [slot % px, (slot / px) % py, slot / (px * py)];
        let origin = [0, 1, 2].map(|a| (s[a] * self.slot_side[a]) as u32);
        let [sx, sy, sz] = self.slot_side.map(|s| s as u32);
        self.ctx.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &self.pool.texture,
                mip_level: 0,
                origin: wgpu::Origin3d {
                    x: origin[0],
                    y: origin[1],
                    z: origin[2],
                },
                aspect: wgpu::TextureAspect::All,
            },
            texels,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(sx * self.encoding.texel_bytes() as u32),
                rows_per_image: Some(sy),
            },
            wgpu::Extent3d {
                width: sx,
                height: sy,
                depth_or_array_layers: sz,
            },
        );
        self.slot_of.insert(at, slot);
        self.holder[slot] = Some((at, self.tick));
        self.set_page(at);
        self.stats.uploads += 1;
    }

    /// A free slot, or the least recently wanted one that the current view does not want.
    fn take_slot(&mut self) -> Option<usize> {
        if let Some(s) = self.free.pop() {
            return Some(s);
        }
        let tick = self.tick;
        let (slot, at) = self
            .holder
            .iter()
            .enumerate()
            .filter_map(|(i, h)| h.filter(|h| h.1 < tick).map(|h| (i, h)))
            .min_by_key(|(_, h)| h.1)
            .map(|(i, h)| (i, h.0))?;
        self.slot_of.remove(&at);
        self.holder[slot] = None;
        self.set_page(at);
        self.stats.evictions += 1;
        Some(slot)
    }

    /// Upload what has arrived of the planned bricks, in plan order, up to `max_bytes`.
    fn stream(&mut self, max_bytes: u64) {
        self.tick += 1;
        let tick = self.tick;
        let take = self.plan.len().min(self.holder.len());
        for &at in &self.plan[..take] {
            if let Some(&s) = self.slot_of.get(&at)
                && let Some(h) = self.holder[s].as_mut()
            {
                h.1 = tick;
            }
        }
        let mut sent = 0u64;
        // Bricks requested (or in flight) in this pass at most: half the cache, so what a pass
        // asks for does not evict the neighbourhoods it is assembling.
        let mut allowance = self.cache_bricks / 2;
        let plan: Vec<BrickAt> = self.plan[..take].to_vec();
        // The coarsest level with a planned brick still arriving: finer bricks wait for it
        // (fetched meanwhile), so the view fills coarse first, whatever arrives first.
        let mut arriving: Option<usize> = None;
        for at in plan {
            if self.slot_of.contains_key(&at) || self.failed.contains_key(&at) {
                continue;
            }
            match self.parts(at, &mut allowance) {
                None => {
                    arriving = Some(arriving.map_or(at.0, |l| l.max(at.0)));
                    continue;
                }
                Some(Ok(_)) if arriving.is_some_and(|l| at.0 < l) => continue,
                Some(Err(e)) => {
                    if self.stats.first_error.is_none() {
                        self.stats.first_error = Some(e.clone());
                    }
                    self.failed.insert(at, e);
                    continue;
                }
                Some(Ok(parts)) => {
                    if sent >= max_bytes {
                        continue;
                    }
                    let Some(slot) = self.take_slot() else {
                        break;
                    };
                    let texels = self.assemble(at, &parts);
                    sent += texels.len() as u64;
                    self.upload(at, slot, &texels);
                }
            }
        }
        if sent > 0 {
            // Hand the uploads to the GPU now: until a submission, each one's staging copy
            // stays in memory beside the pool and the decoded brick.
            self.ctx.queue.submit(std::iter::empty());
            let _ = self.ctx.device.poll(wgpu::PollType::wait_indefinitely());
        }
        let planned = &self.plan[..take];
        self.stats.wanted = self.plan.len();
        self.stats.over_budget = self.plan.len() - take;
        self.stats.resident = planned
            .iter()
            .filter(|a| self.slot_of.contains_key(a))
            .count();
        self.stats.failed = planned
            .iter()
            .filter(|a| self.failed.contains_key(a))
            .count();
        let coarsest = planned.first().map(|a| a.0);
        self.stats.coarse_complete = planned
            .iter()
            .filter(|a| Some(a.0) == coarsest)
            .all(|a| self.slot_of.contains_key(a) || self.failed.contains_key(a));
        let (now, high) = self.cache.resident_bytes();
        self.stats.cpu_bytes = now;
        self.stats.cpu_high_water = high;
    }

    /// Plan the bricks a request's view needs and upload what has arrived of them (at most
    /// `upload_per_frame` bytes); [`BrickedScene::stats`] then says how complete the view is.
    /// `true` when the pool or the page table changed (a new rendering would differ).
    pub fn prepare(&mut self, req: &RenderRequest) -> Result<bool, String> {
        if req.method != Method::Raycast {
            return Err(format!(
                "a bricked volume is ray cast; {} needs the volume in one texture (--level picks a level that fits)",
                req.method.label()
            ));
        }
        let (size, settings) = self.resolved_at(req, 1.0)?;
        let geometry = self.grid.geometry;
        if self.class.is_none() {
            self.refresh_class(&settings);
        }
        self.update_empty(&settings);
        let key = PlanKey {
            camera: req.camera,
            size,
            crop: settings.crop,
            empty_version: self.empty_version,
        };
        if self.plan_key.as_ref() != Some(&key) {
            let view = View {
                frame: req.camera.frame(geometry.radius(), size.0, size.1),
                height: size.1,
                crop: geometry.crop_bounds(&settings.crop),
            };
            let empty = &self.empty;
            self.plan = self
                .grid
                .plan(&view, self.opts.lod_pixels, |l, i| empty[l][i].is_some());
            self.plan_key = Some(key);
            // Draw no finer than the finest wanted level (a finer brick still resident from an
            // earlier view stays unused, so the image depends on the view alone), and sample
            // at its voxel: a finer step would resolve nothing that level holds.
            let finest = self.plan.iter().map(|&(l, _)| l).min().unwrap_or(0);
            if finest != self.finest_drawn {
                self.finest_drawn = finest;
                self.pages_dirty = true;
            }
            self.step_factor = self.grid.levels[finest].factor.min_element().max(1.0);
            self.stats.step_factor = self.step_factor;
        }
        let (_, scaled) = self.resolved(req)?;
        self.refresh_class(&scaled);
        self.stream(self.opts.upload_per_frame);
        let changed = self.pages_dirty;
        if self.pages_dirty {
            self.rebuild_pages();
            self.ctx
                .queue
                .write_buffer(&self.pages_buf, 0, bytemuck::cast_slice(&self.pages));
            self.pages_dirty = false;
        }
        Ok(changed)
    }

    /// The size and settings a request renders with: a pool has no gradient volume, so
    /// shading takes central differences through the page table; the step is in voxels of
    /// the finest level the view wants ([`BrickStats::step_factor`] finest voxels each).
    fn resolved(&self, req: &RenderRequest) -> Result<((u32, u32), RenderSettings), String> {
        self.resolved_at(req, self.step_factor)
    }

    fn resolved_at(
        &self,
        req: &RenderRequest,
        step_factor: f64,
    ) -> Result<((u32, u32), RenderSettings), String> {
        let (size, mut settings) = req.resolved();
        if size.0 == 0 || size.1 == 0 {
            return Err(format!("image size {}×{} is empty", size.0, size.1));
        }
        settings.shading.gradients = Gradients::OnTheFly;
        settings.step *= step_factor;
        Ok((size, settings))
    }

    /// Build the classification table again if the settings changed what it holds.
    fn refresh_class(&mut self, settings: &RenderSettings) {
        let geometry = self.grid.geometry;
        if self
            .class
            .as_ref()
            .is_none_or(|c| !c.key.matches(settings, &geometry))
        {
            self.class = Some(self.classifier.table(
                &self.ctx,
                settings,
                &self.pool,
                self.range,
                &geometry,
                self.pre_size,
            ));
        }
    }

    /// Ray cast a request with the bricks resident now (after [`BrickedScene::prepare`] for
    /// the same request); submitted, not waited for.
    pub fn draw(&self, req: &RenderRequest) -> Result<(wgpu::Texture, (u32, u32)), String> {
        self.with_frame(req, |raycaster, frame| raycaster.render(frame))
    }

    /// Rows `rows` of [`BrickedScene::draw`]'s image into `target` (a
    /// [`super::renderer::band_target`] of the request's size), each pixel as `draw` makes it
    /// while the pool and page table stay as they are (no [`BrickedScene::prepare`] between
    /// the bands): an image drawn in bands ends as the one-shot image.
    pub fn draw_rows(
        &self,
        req: &RenderRequest,
        target: &wgpu::Texture,
        rows: std::ops::Range<u32>,
    ) -> Result<bool, String> {
        let (size, _) = self.resolved(req)?;
        super::renderer::check_band_target(target, size)?;
        self.with_frame(req, |raycaster, frame| {
            raycaster.render_rows(frame, target, rows)
        })
        .map(|(done, _)| done)
    }

    /// Run `f` on the ray caster and the frame of `req` over the pool as it is.
    fn with_frame<R>(
        &self,
        req: &RenderRequest,
        f: impl FnOnce(&Raycaster, &Frame<'_>) -> R,
    ) -> Result<(R, (u32, u32)), String> {
        let (size, settings) = self.resolved(req)?;
        let Some(class) = self.class.as_ref() else {
            return Err("prepare the request before drawing it".into());
        };
        let frame = Frame {
            ctx: &self.ctx,
            volume: &self.pool,
            geometry: &self.grid.geometry,
            range: self.range,
            camera: &req.camera,
            settings: &settings,
            size,
            class,
            occupancy: match &self.brick_occupancy {
                Some(o) if req.options.skip => o,
                _ => &self.occupancy,
            },
            gradients: &self.no_gradients,
            gradient_values: false,
            options: &req.options,
            bricks: Some(BrickBuffers {
                pages: &self.pages_buf,
                info: &self.info_buf,
            }),
            transient: matches!(req.quality, crate::method::Quality::Coarse { .. }),
        };
        Ok((f(&self.raycaster, &frame), size))
    }

    /// [`BrickedScene::prepare`] and [`BrickedScene::draw`]: one frame of a refining view.
    pub fn render(&mut self, req: &RenderRequest) -> Result<(wgpu::Texture, (u32, u32)), String> {
        self.prepare(req)?;
        self.draw(req)
    }

    /// Stream until the view is settled ([`BrickStats::settled`]), waiting `poll` between
    /// uploads, at most `timeout`; then render: the image and whether it settled.
    pub fn render_complete(
        &mut self,
        req: &RenderRequest,
        poll: std::time::Duration,
        timeout: std::time::Duration,
    ) -> Result<(super::image::GpuImage, bool), String> {
        let start = std::time::Instant::now();
        loop {
            self.prepare(req)?;
            if self.stats.settled() || start.elapsed() >= timeout {
                break;
            }
            std::thread::sleep(poll);
        }
        let (tex, size) = self.draw(req)?;
        Ok((
            super::image::GpuImage::read(&self.ctx, &tex, size),
            self.stats.settled(),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::pool_shape;

    /// A pool holds at least the slots wanted when the budget allows, never more than the budget.
    #[test]
    fn pool_shapes_hold_what_is_wanted_within_the_budget() {
        let big = [1024; 3];
        for most in 1..400 {
            for want in 1..=most {
                let n: usize = pool_shape(want, most, big).iter().product();
                assert!(n >= want && n <= most, "want {want}, most {most}: {n}");
            }
        }
        // The texture's limit caps an axis: fewer slots than wanted, never more than the budget.
        let n: usize = pool_shape(1000, 1000, [4, 4, 4]).iter().product();
        assert_eq!(n, 64);
    }
}
