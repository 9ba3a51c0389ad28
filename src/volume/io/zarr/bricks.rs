//! Bricks of an OME-Zarr level fetched lazily, in background threads, within a memory budget.
//!
//! A brick is one chunk of a level (its voxels inside the grid, in the stored type). `request`
//! queues a brick for the worker threads; `get` returns it once it is resident; `wait` does both
//! and blocks until it arrives or fails. Resident bricks are kept least-recently-used first out:
//! after every insertion the oldest are evicted until the resident bytes are within the budget,
//! so resident memory never exceeds it (bricks being decoded add at most one brick per thread).
//! A brick that cannot be read stays failed with its error, so it is not fetched again and again.
//! The per-chunk value ranges the store records (`chunk_range`) tell a renderer which bricks are
//! empty under a transfer function before any is read.

use std::collections::{HashMap, VecDeque};
use std::path::Path;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use zarrs::array::Array;
use zarrs::storage::ReadableStorageTraits;

use super::{ChunkRanges, Store, array_error, chunk_ranges, open_array, open_store};
use crate::volume::io::{ErrorKind, LoadError};
use crate::volume::{VoxelData, VoxelType};

/// A brick: level and chunk index `[cz, cy, cx]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BrickKey {
    pub level: usize,
    pub chunk: [u64; 3],
}

/// A resident brick.
#[derive(Debug)]
pub struct Brick {
    /// The level's voxel (x, y, z) of the brick's first voxel.
    pub origin: [usize; 3],
    /// Its size in voxels (x, y, z): the chunk, cut by the grid's edge.
    pub dims: [usize; 3],
    /// Its voxels, x fastest, in the stored type.
    pub data: VoxelData,
}

impl Brick {
    fn bytes(&self) -> u64 {
        (self.data.len() * self.data.voxel_type().size()) as u64
    }
}

enum Slot {
    Pending,
    Ready { brick: Arc<Brick>, used: u64 },
    Failed(String),
}

#[derive(Default)]
struct Inner {
    slots: HashMap<BrickKey, Slot>,
    queue: VecDeque<BrickKey>,
    bytes: u64,
    high_water: u64,
    tick: u64,
    closed: bool,
}

struct Shared {
    inner: Mutex<Inner>,
    changed: Condvar,
    budget: u64,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Inner> {
        // A worker that panicked cannot leave the map inconsistent (every update is one
        // statement under the lock), so a poisoned lock is still usable.
        self.inner
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

/// Lazily fetched bricks of one store (one time point and channel).
pub struct BrickCache {
    store: Arc<Store>,
    ranges: Vec<Option<ChunkRanges>>,
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
}

impl BrickCache {
    /// Open a scanned store's bricks with `budget` bytes of resident memory and `threads`
    /// fetching threads. The budget must hold the largest brick.
    pub fn open(store: Store, budget: u64, threads: usize) -> Result<Self, LoadError> {
        let path = store.path.clone();
        let fail = |m: String| LoadError::new(&path, ErrorKind::Unsupported(m));
        if store.axes.len() != 3 || store.spatial != [0, 1, 2] {
            return Err(fail(
                "bricks are read from 3D images with axes z, y, x in that order".into(),
            ));
        }
        let mut largest = 0u64;
        for (i, l) in store.levels.iter().enumerate() {
            let Some(t) = l.voxel else {
                return Err(fail(format!(
                    "level {i} is {}, not a voxel type voxview keeps",
                    l.dtype
                )));
            };
            largest = largest.max(l.chunks.iter().product::<u64>() * t.size() as u64);
        }
        if budget < largest {
            return Err(fail(format!(
                "a budget of {budget} bytes does not hold one brick ({largest} bytes)"
            )));
        }
        let ranges = (0..store.levels.len())
            .map(|l| chunk_ranges(&store, l))
            .collect::<Result<_, _>>()?;
        let store = Arc::new(store);
        let shared = Arc::new(Shared {
            inner: Mutex::new(Inner::default()),
            changed: Condvar::new(),
            budget,
        });
        let workers = (0..threads.max(1))
            .map(|_| {
                let (store, shared) = (store.clone(), shared.clone());
                std::thread::spawn(move || work(&store, &shared))
            })
            .collect();
        Ok(Self {
            store,
            ranges,
            shared,
            workers,
        })
    }

    /// The store's metadata.
    #[must_use]
    pub fn store(&self) -> &Store {
        &self.store
    }

    /// The chunk grid `[cz, cy, cx]` of a level.
    #[must_use]
    pub fn grid(&self, level: usize) -> [u64; 3] {
        let l = &self.store.levels[level];
        [0, 1, 2].map(|a| l.shape[a].div_ceil(l.chunks[a]))
    }

    /// The `[min, max]` stored values of a brick, as the store records them (no read).
    #[must_use]
    pub fn chunk_range(&self, key: BrickKey) -> Option<[f64; 2]> {
        let r = self.ranges.get(key.level)?.as_ref()?;
        let [_, gy, gx] = r.grid;
        let [cz, cy, cx] = key.chunk;
        r.ranges.get((cx + gx * (cy + gy * cz)) as usize).copied()
    }

    /// Queue a brick for fetching, unless it is resident, queued or failed.
    pub fn request(&self, key: BrickKey) {
        let mut inner = self.shared.lock();
        if inner.slots.contains_key(&key) {
            return;
        }
        inner.slots.insert(key, Slot::Pending);
        inner.queue.push_back(key);
        self.shared.changed.notify_all();
    }

    /// A resident brick (marked as just used), its error if it failed, `None` if not yet here.
    pub fn get(&self, key: BrickKey) -> Option<Result<Arc<Brick>, String>> {
        let mut inner = self.shared.lock();
        inner.tick += 1;
        let tick = inner.tick;
        match inner.slots.get_mut(&key)? {
            Slot::Pending => None,
            Slot::Ready { brick, used } => {
                *used = tick;
                Some(Ok(brick.clone()))
            }
            Slot::Failed(e) => Some(Err(e.clone())),
        }
    }

    /// Request a brick and block until it is resident or has failed (an evicted brick is
    /// fetched again), at most `timeout`.
    pub fn wait(&self, key: BrickKey, timeout: Duration) -> Result<Arc<Brick>, String> {
        let deadline = Instant::now() + timeout;
        loop {
            self.request(key);
            if let Some(r) = self.get(key) {
                return r;
            }
            let inner = self.shared.lock();
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(format!("brick {key:?} did not arrive within {timeout:?}"));
            }
            let pending = matches!(inner.slots.get(&key), Some(Slot::Pending));
            if pending {
                let _ = self.shared.changed.wait_timeout(inner, left);
            }
        }
    }

    /// Bytes of resident bricks now, and the most there have been.
    #[must_use]
    pub fn resident_bytes(&self) -> (u64, u64) {
        let inner = self.shared.lock();
        (inner.bytes, inner.high_water)
    }

    /// The memory budget.
    #[must_use]
    pub fn budget(&self) -> u64 {
        self.shared.budget
    }
}

impl Drop for BrickCache {
    fn drop(&mut self) {
        self.shared.lock().closed = true;
        self.shared.changed.notify_all();
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

/// A worker: take queued bricks, read them, insert them and evict the least recently used.
fn work(store: &Store, shared: &Shared) {
    let mut arrays: Vec<Option<Array<dyn ReadableStorageTraits>>> =
        (0..store.levels.len()).map(|_| None).collect();
    loop {
        let key = {
            let mut inner = shared.lock();
            loop {
                if inner.closed {
                    return;
                }
                if let Some(k) = inner.queue.pop_front() {
                    break k;
                }
                inner = shared
                    .changed
                    .wait(inner)
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
            }
        };
        let result = read_brick(store, &mut arrays, key);
        let mut inner = shared.lock();
        match result {
            Ok(brick) => {
                inner.tick += 1;
                let used = inner.tick;
                inner.bytes += brick.bytes();
                inner.slots.insert(
                    key,
                    Slot::Ready {
                        brick: Arc::new(brick),
                        used,
                    },
                );
                while inner.bytes > shared.budget {
                    let oldest = inner
                        .slots
                        .iter()
                        .filter_map(|(k, s)| match s {
                            Slot::Ready { used, .. } if *k != key => Some((*used, *k)),
                            _ => None,
                        })
                        .min_by_key(|&(used, _)| used);
                    let Some((_, k)) = oldest else { break };
                    if let Some(Slot::Ready { brick, .. }) = inner.slots.remove(&k) {
                        inner.bytes -= brick.bytes();
                    }
                }
                inner.high_water = inner.high_water.max(inner.bytes);
            }
            Err(e) => {
                inner.slots.insert(key, Slot::Failed(e));
            }
        }
        shared.changed.notify_all();
    }
}

fn read_brick(
    store: &Store,
    arrays: &mut [Option<Array<dyn ReadableStorageTraits>>],
    key: BrickKey,
) -> Result<Brick, String> {
    let path: &Path = &store.path;
    let lv = store
        .levels
        .get(key.level)
        .ok_or_else(|| format!("no level {}", key.level))?;
    if arrays[key.level].is_none() {
        let s = open_store(path).map_err(|e| e.to_string())?;
        arrays[key.level] = Some(open_array(path, &s, &lv.path).map_err(|e| e.to_string())?);
    }
    let Some(array) = arrays[key.level].as_ref() else {
        return Err("the level's array did not open".into());
    };
    let subset = array
        .chunk_subset_bounded(&key.chunk)
        .map_err(|e| format!("brick {key:?}: {e}"))?;
    let start = subset.start().to_vec();
    let shape = subset.shape().to_vec();
    let what = format!("level {} brick {:?}", lv.path, key.chunk);
    let err = |e| array_error(path, &what, e).to_string();
    let data = match lv.voxel {
        Some(VoxelType::U8) => VoxelData::U8(array.retrieve_array_subset(&subset).map_err(err)?),
        Some(VoxelType::U16) => VoxelData::U16(array.retrieve_array_subset(&subset).map_err(err)?),
        Some(VoxelType::I16) => VoxelData::I16(array.retrieve_array_subset(&subset).map_err(err)?),
        Some(VoxelType::F32) => VoxelData::F32(array.retrieve_array_subset(&subset).map_err(err)?),
        None => {
            return Err(format!(
                "{what}: {} is not a voxel type voxview keeps",
                lv.dtype
            ));
        }
    };
    Ok(Brick {
        origin: [start[2] as usize, start[1] as usize, start[0] as usize],
        dims: [shape[2] as usize, shape[1] as usize, shape[0] as usize],
        data,
    })
}
