//! OME-Zarr: NGFF 0.4 multiscale images on Zarr v2 and 0.5 on Zarr v3, read through `zarrs` and
//! `ome_zarr_metadata`; a plain 3D Zarr array (no OME metadata) reads as one level.
//!
//! A store holds a pyramid of levels (`0` the finest). [`scan`] reads the metadata only: the axes,
//! each level's shape, chunks, data type, codecs and scale/translation. [`load`] reads one level
//! into a [`Volume`] — the finest that fits the memory limit unless `--level` says which — and, for
//! 4D/5D images, one time point (`--timepoint`) and one channel (`--channel`). Spatial units are
//! converted to millimetres; OME-Zarr has no patient orientation, so the volume has none unless
//! the store was written by [`write`], which keeps voxview's own placement (axes, origin, patient
//! frame, the stored-value map) in a `voxview` attribute of the root group.
//!
//! [`write`] makes an OME-Zarr 0.5 store: each level a Zarr v3 array `z, y, x` in chunks of
//! `chunk`³ voxels (zstd), the next level the 2 × 2 × 2 box mean of the one before (an axis of one
//! voxel is kept; at an odd edge the mean of the voxels present), down to a level that fits one
//! chunk; beside each level, `chunk_ranges/<level>` holds every chunk's minimum and maximum stored
//! value (shape `[cz, cy, cx, 2]`), so a reader can skip chunks that are empty under a transfer
//! function without reading them. Chunks that are all zero are not stored (Zarr's fill value).
//! The store is written beside its destination and renamed into place when complete.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{DMat3, DVec3};
use rayon::prelude::*;
use serde_json::{Value, json};
use zarrs::array::{Array, ArrayBuilder, DataType, data_type};
use zarrs::filesystem::FilesystemStore;
use zarrs::group::{Group, GroupBuilder};
use zarrs::storage::{ReadableStorage, ReadableStorageTraits, StoreKey};

use super::common::{
    DiskType, ErrorKind, LoadError, LoadOptions, LoadProgress, check_dims, display_name,
};
use crate::volume::{PatientFrame, Placement, SpacingUnit, ValueMap, Volume, VoxelData, VoxelType};

pub mod bricks;
mod http;

/// The name of voxview's own attribute in the root group.
const VOXVIEW_KEY: &str = "voxview";
/// Where the per-chunk ranges live, one array per level.
const RANGES_GROUP: &str = "chunk_ranges";

/// Whether `path` is a Zarr store: a folder with Zarr v3 or v2 metadata at its root, or an
/// `http://` (or `https://`) address.
#[must_use]
pub fn applies(path: &Path) -> bool {
    if is_url(&path.to_string_lossy()) {
        return true;
    }
    path.is_dir()
        && ["zarr.json", ".zgroup", ".zattrs", ".zarray"]
            .iter()
            .any(|f| path.join(f).is_file())
}

/// What an axis of the image is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisKind {
    Space,
    Time,
    Channel,
}

/// One axis of the multiscale image, in array order (slowest first).
#[derive(Debug, Clone)]
pub struct AxisInfo {
    pub name: String,
    pub kind: AxisKind,
    /// The unit as the store names it (`micrometer`, `millimeter`…).
    pub unit: Option<String>,
}

/// One resolution level.
#[derive(Debug, Clone)]
pub struct Level {
    /// The array's path in the store (`0`, `1`…).
    pub path: String,
    /// Array shape, in axis order.
    pub shape: Vec<u64>,
    /// The chunk shape (of chunk 0), in axis order.
    pub chunks: Vec<u64>,
    /// The Zarr data type's name.
    pub dtype: String,
    /// The voxel type it reads as, when it is one voxview keeps.
    pub voxel: Option<VoxelType>,
    /// Scale per axis (axis order), in the axes' units.
    pub scale: Vec<f64>,
    /// Translation per axis (axis order), in the axes' units.
    pub translation: Vec<f64>,
    /// The codecs (v3) or filters and compressor (v2), by name.
    pub codecs: Vec<String>,
    /// Whether the store holds this level's per-chunk ranges.
    pub has_ranges: bool,
}

impl Level {
    /// Bytes of one 3D volume of this level in memory.
    #[must_use]
    pub fn volume_bytes(&self, spatial: [usize; 3]) -> u128 {
        let size = self.voxel.map_or(4, VoxelType::size) as u128;
        spatial
            .iter()
            .map(|&a| u128::from(self.shape[a]))
            .product::<u128>()
            * size
    }
}

/// A store's metadata: its axes and levels.
#[derive(Debug, Clone)]
pub struct Store {
    pub path: PathBuf,
    /// `2` or `3`.
    pub zarr_format: u8,
    /// The OME-Zarr version (`0.4`, `0.5`), `None` for a plain array.
    pub ome_version: Option<String>,
    /// The multiscale image's name, if it has one.
    pub name: Option<String>,
    pub axes: Vec<AxisInfo>,
    pub levels: Vec<Level>,
    /// The axes (indices into `axes`) that are z, y, x, in that order.
    pub spatial: [usize; 3],
    /// Whether the store carries voxview's placement attribute.
    pub voxview_placement: bool,
    extra: Option<Extra>,
}

impl Store {
    /// Stored value → data value, as loaded levels have it (identity unless voxview wrote a
    /// value map).
    #[must_use]
    pub fn value_map(&self) -> ValueMap {
        self.extra.map_or(ValueMap::IDENTITY, |e| e.value_map)
    }

    /// The display window voxview recorded, if any.
    #[must_use]
    pub fn display_window(&self) -> Option<[f64; 2]> {
        self.extra.and_then(|e| e.display_window)
    }

    /// The grid dimensions `[nx, ny, nz]` of a level.
    #[must_use]
    pub fn dims(&self, level: usize) -> [usize; 3] {
        let s = &self.levels[level].shape;
        let [z, y, x] = self.spatial;
        [s[x] as usize, s[y] as usize, s[z] as usize]
    }

    /// Index of the time or channel axis, if the image has one.
    #[must_use]
    pub fn axis_of(&self, kind: AxisKind) -> Option<usize> {
        self.axes.iter().position(|a| a.kind == kind)
    }

    /// Length of the time or channel axis (1 when the image has none).
    #[must_use]
    pub fn count_of(&self, kind: AxisKind) -> u64 {
        self.axis_of(kind).map_or(1, |a| self.levels[0].shape[a])
    }
}

/// voxview's placement, kept beside the NGFF metadata (which has no rotation or patient frame).
#[derive(Debug, Clone, Copy)]
struct Extra {
    axes: DMat3,
    origin: DVec3,
    patient: PatientFrame,
    unit: Option<SpacingUnit>,
    value_map: ValueMap,
    display_window: Option<[f64; 2]>,
}

fn header(path: &Path, field: &str, message: impl Into<String>) -> LoadError {
    LoadError::header(path, None, field, message)
}

/// Whether a volume source names a store over HTTP.
#[must_use]
pub fn is_url(source: &str) -> bool {
    let s = source.to_ascii_lowercase();
    s.starts_with("http://") || s.starts_with("https://")
}

fn open_store(path: &Path) -> Result<ReadableStorage, LoadError> {
    let source = path.to_string_lossy();
    if is_url(&source) {
        return http::HttpStore::new(&source)
            .map(|s| Arc::new(s) as ReadableStorage)
            .map_err(|m| LoadError::new(path, ErrorKind::Unsupported(m)));
    }
    FilesystemStore::new(path)
        .map(|s| Arc::new(s) as ReadableStorage)
        .map_err(|e| {
            LoadError::new(
                path,
                ErrorKind::Unsupported(format!("cannot open the store: {e}")),
            )
        })
}

/// Millimetres per unit of an NGFF space unit; `None` for units that are not lengths.
fn mm_per_unit(unit: &str) -> Option<f64> {
    Some(match unit {
        "angstrom" => 1e-7,
        "picometer" => 1e-9,
        "nanometer" => 1e-6,
        "micrometer" => 1e-3,
        "millimeter" => 1.0,
        "centimeter" => 10.0,
        "decimeter" => 100.0,
        "meter" => 1e3,
        "kilometer" => 1e6,
        "inch" => 25.4,
        "foot" => 304.8,
        "yard" => 914.4,
        _ => return None,
    })
}

fn voxel_type_of(dt: &DataType) -> Option<VoxelType> {
    if *dt == data_type::uint8() {
        Some(VoxelType::U8)
    } else if *dt == data_type::uint16() {
        Some(VoxelType::U16)
    } else if *dt == data_type::int16() {
        Some(VoxelType::I16)
    } else if *dt == data_type::float32() {
        Some(VoxelType::F32)
    } else {
        None
    }
}

fn codec_names(meta: &Value) -> Vec<String> {
    let name = |v: &Value| {
        v.get("name")
            .or_else(|| v.get("id"))
            .and_then(Value::as_str)
            .map(str::to_owned)
    };
    let mut out = Vec::new();
    if let Some(codecs) = meta.get("codecs").and_then(Value::as_array) {
        for c in codecs {
            out.extend(name(c));
            // A sharded array: its inner codecs.
            if let Some(inner) = c.pointer("/configuration/codecs").and_then(Value::as_array) {
                out.extend(
                    inner
                        .iter()
                        .filter_map(|i| name(i).map(|n| format!("shard:{n}"))),
                );
            }
        }
    }
    if let Some(filters) = meta.get("filters").and_then(Value::as_array) {
        out.extend(filters.iter().filter_map(name));
    }
    if let Some(c) = meta.get("compressor").filter(|c| !c.is_null()) {
        out.extend(name(c));
    }
    out
}

fn open_array(
    path: &Path,
    store: &ReadableStorage,
    array_path: &str,
) -> Result<Array<dyn ReadableStorageTraits>, LoadError> {
    let key = if array_path.is_empty() {
        "/".to_owned()
    } else {
        format!("/{array_path}")
    };
    Array::open(store.clone(), &key).map_err(|e| {
        LoadError::new(
            path,
            ErrorKind::Unsupported(format!("array '{array_path}': {e}")),
        )
    })
}

/// Read a store's metadata (no voxels).
pub fn scan(path: &Path) -> Result<Store, LoadError> {
    let store = open_store(path)?;
    // A plain array at the root: one level, no units.
    let root_json = get(path, &store, "zarr.json")?;
    let v3_array = root_json
        .as_deref()
        .and_then(|b| serde_json::from_slice::<Value>(b).ok())
        .is_some_and(|v| v.get("node_type").and_then(Value::as_str) == Some("array"));
    let v2_array = root_json.is_none() && has(path, &store, ".zarray")?;
    if root_json.is_none()
        && !v2_array
        && !has(path, &store, ".zgroup")?
        && !has(path, &store, ".zattrs")?
    {
        return Err(LoadError::new(
            path,
            ErrorKind::UnknownFormat(
                "no Zarr store here (no zarr.json, .zgroup, .zattrs or .zarray at its root)".into(),
            ),
        ));
    }
    if v3_array || v2_array {
        let array = open_array(path, &store, "")?;
        let n = array.shape().len();
        if n != 3 {
            return Err(LoadError::new(
                path,
                ErrorKind::BadDimensions(format!(
                    "a Zarr array without OME metadata must have 3 dimensions (z, y, x); this one has {n}"
                )),
            ));
        }
        let axes = ["z", "y", "x"]
            .iter()
            .map(|n| AxisInfo {
                name: (*n).to_owned(),
                kind: AxisKind::Space,
                unit: None,
            })
            .collect();
        let level = level_of(
            path,
            &array,
            String::new(),
            vec![1.0; 3],
            vec![0.0; 3],
            false,
        )?;
        return Ok(Store {
            path: path.to_path_buf(),
            zarr_format: zarr_format(&array),
            ome_version: None,
            name: None,
            axes,
            levels: vec![level],
            spatial: [0, 1, 2],
            voxview_placement: false,
            extra: None,
        });
    }
    let group = Group::open(store.clone(), "/")
        .map_err(|e| header(path, "the root group's metadata", e.to_string()))?;
    let attrs = group.attributes().clone();
    let ome: ome_zarr_metadata::AnyOmeFields = serde_json::from_value(Value::Object(attrs.clone()))
        .map_err(|e| {
            header(
                path,
                "multiscales",
                format!("no OME-Zarr 0.4 or 0.5 multiscale metadata in the root group ({e})"),
            )
        })?;
    if let Err(e) = ome_zarr_metadata::Validate::validate(&ome) {
        return Err(header(
            path,
            "multiscales",
            format!("invalid OME-Zarr metadata: {e}"),
        ));
    }
    let version = ome.version();
    let multiscales: Vec<ome_zarr_metadata::v0_5::MultiscaleImage> = match ome {
        ome_zarr_metadata::AnyOmeFields::V0_4(a) => a
            .multiscales
            .unwrap_or_default()
            .into_iter()
            .map(Into::into)
            .collect(),
        ome_zarr_metadata::AnyOmeFields::V0_5(a) => a.multiscales.unwrap_or_default(),
    };
    let Some(ms) = multiscales.into_iter().next() else {
        return Err(header(
            path,
            "multiscales",
            "the root group holds no multiscale image (a plate, a well or labels only?)",
        ));
    };
    if ms.datasets.is_empty() {
        return Err(header(path, "multiscales.datasets", "no resolution levels"));
    }
    let axes: Vec<AxisInfo> = ms
        .axes
        .iter()
        .map(|a| {
            let kind = match a.r#type {
                Some(ome_zarr_metadata::v0_5::AxisType::Time) => AxisKind::Time,
                Some(ome_zarr_metadata::v0_5::AxisType::Channel) => AxisKind::Channel,
                Some(ome_zarr_metadata::v0_5::AxisType::Space) => AxisKind::Space,
                // No type (allowed in 0.4): go by the usual names.
                _ => match a.name.as_str() {
                    "t" => AxisKind::Time,
                    "c" => AxisKind::Channel,
                    _ => AxisKind::Space,
                },
            };
            let unit = a
                .unit
                .as_ref()
                .and_then(|u| serde_json::to_value(u).ok())
                .and_then(|v| v.as_str().map(str::to_owned));
            AxisInfo {
                name: a.name.clone(),
                kind,
                unit,
            }
        })
        .collect();
    let space: Vec<usize> = (0..axes.len())
        .filter(|&i| axes[i].kind == AxisKind::Space)
        .collect();
    if space.len() != 3 {
        return Err(header(
            path,
            "multiscales.axes",
            format!(
                "voxview renders 3D volumes; this image has {} spatial axes ({})",
                space.len(),
                axes.iter()
                    .map(|a| a.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    }
    for kind in [AxisKind::Time, AxisKind::Channel] {
        if axes.iter().filter(|a| a.kind == kind).count() > 1 {
            return Err(header(
                path,
                "multiscales.axes",
                format!("more than one {kind:?} axis"),
            ));
        }
    }
    // z, y, x by name when the names say so, else by position (the last is x).
    let by_name = ["z", "y", "x"].map(|n| space.iter().copied().find(|&i| axes[i].name == n));
    let spatial = match by_name {
        [Some(z), Some(y), Some(x)] => [z, y, x],
        _ => [space[0], space[1], space[2]],
    };
    // The same multiscale as JSON: scales and translations are read as f64 from it (the
    // metadata crate keeps f32).
    let raw_ms = attrs
        .get("ome")
        .unwrap_or(&Value::Object(attrs.clone()))
        .pointer("/multiscales/0")
        .cloned()
        .unwrap_or(Value::Null);
    let global = transforms(path, raw_ms.get("coordinateTransformations"), axes.len())?;
    let ranges_present = |p: &str| -> Result<bool, LoadError> {
        Ok(has(path, &store, &format!("{RANGES_GROUP}/{p}/zarr.json"))?
            || has(path, &store, &format!("{RANGES_GROUP}/{p}/.zarray"))?)
    };
    let mut levels = Vec::with_capacity(ms.datasets.len());
    for (k, ds) in ms.datasets.iter().enumerate() {
        let array = open_array(path, &store, &ds.path)?;
        if array.shape().len() != axes.len() {
            return Err(header(
                path,
                &format!("{}/shape", ds.path),
                format!(
                    "the array has {} dimensions, the axes {}",
                    array.shape().len(),
                    axes.len()
                ),
            ));
        }
        let raw = raw_ms.pointer(&format!("/datasets/{k}/coordinateTransformations"));
        let (s, t) = transforms(path, raw, axes.len())?;
        // Dataset transform first, then the multiscale's.
        let scale: Vec<f64> = s.iter().zip(&global.0).map(|(a, b)| a * b).collect();
        let translation: Vec<f64> = t
            .iter()
            .zip(&global.0)
            .zip(&global.1)
            .map(|((t, gs), gt)| t * gs + gt)
            .collect();
        levels.push(level_of(
            path,
            &array,
            ds.path.clone(),
            scale,
            translation,
            ranges_present(&ds.path)?,
        )?);
    }
    let extra = attrs.get(VOXVIEW_KEY).and_then(parse_extra);
    Ok(Store {
        path: path.to_path_buf(),
        zarr_format: if root_json.is_some() { 3 } else { 2 },
        ome_version: Some(version),
        name: ms.name.clone(),
        axes,
        levels,
        spatial,
        voxview_placement: extra.is_some(),
        extra,
    })
}

/// The bytes at `key`, `None` when the store has no such key.
fn get(path: &Path, store: &ReadableStorage, key: &str) -> Result<Option<Vec<u8>>, LoadError> {
    let k = StoreKey::new(key).map_err(|e| header(path, key, e.to_string()))?;
    store
        .get(&k)
        .map(|b| b.map(|b| b.to_vec()))
        .map_err(|e| storage_error(path, key, &e))
}

fn has(path: &Path, store: &ReadableStorage, key: &str) -> Result<bool, LoadError> {
    let k = StoreKey::new(key).map_err(|e| header(path, key, e.to_string()))?;
    store
        .size_key(&k)
        .map(|s| s.is_some())
        .map_err(|e| storage_error(path, key, &e))
}

/// A failure reading voxels: the store's (cannot read) or the data's (corrupt).
fn array_error(path: &Path, what: &str, e: zarrs::array::ArrayError) -> LoadError {
    use zarrs::array::ArrayError as A;
    let storage = match &e {
        A::StorageError(_) => true,
        A::CodecError(c) => matches!(c, zarrs::array::codec::api::CodecError::StorageError(_)),
        _ => false,
    };
    if storage {
        storage_error(path, what, &e)
    } else {
        LoadError::new(path, ErrorKind::Decompress(format!("{what}: {e}")))
    }
}

fn storage_error(path: &Path, what: &str, e: &dyn std::fmt::Display) -> LoadError {
    LoadError::io(path, std::io::Error::other(format!("{what}: {e}")))
}

fn zarr_format<T: ?Sized>(array: &Array<T>) -> u8 {
    match array.metadata() {
        zarrs::array::ArrayMetadata::V2(_) => 2,
        zarrs::array::ArrayMetadata::V3(_) => 3,
    }
}

fn level_of(
    path: &Path,
    array: &Array<dyn ReadableStorageTraits>,
    array_path: String,
    scale: Vec<f64>,
    translation: Vec<f64>,
    has_ranges: bool,
) -> Result<Level, LoadError> {
    let shape = array.shape().to_vec();
    let chunks = array
        .chunk_shape(&vec![0; shape.len()])
        .map(|c| c.iter().map(|n| n.get()).collect())
        .map_err(|e| header(path, &format!("{array_path}/chunks"), e.to_string()))?;
    let meta = serde_json::to_value(array.metadata()).unwrap_or(Value::Null);
    Ok(Level {
        path: array_path,
        shape,
        chunks,
        dtype: array
            .data_type()
            .to_string()
            .split(" / ")
            .next()
            .unwrap_or_default()
            .to_owned(),
        voxel: voxel_type_of(array.data_type()),
        scale,
        translation,
        codecs: codec_names(&meta),
        has_ranges,
    })
}

/// A list of NGFF coordinate transformations (JSON, read as f64) → (scale, translation) per axis.
fn transforms(
    path: &Path,
    list: Option<&Value>,
    n: usize,
) -> Result<(Vec<f64>, Vec<f64>), LoadError> {
    let mut scale = vec![1.0; n];
    let mut translation = vec![0.0; n];
    let bad = |m: String| header(path, "coordinateTransformations", m);
    let Some(list) = list else {
        return Ok((scale, translation));
    };
    let list = list.as_array().ok_or_else(|| bad("not a list".into()))?;
    for t in list {
        let kind = t.get("type").and_then(Value::as_str).unwrap_or("");
        let is_scale = match kind {
            "identity" => continue,
            "scale" => true,
            "translation" => false,
            other => return Err(bad(format!("unknown transformation type '{other}'"))),
        };
        let Some(values) = t.get(kind).and_then(Value::as_array) else {
            return Err(if t.get("path").is_some() {
                LoadError::new(
                    path,
                    ErrorKind::Unsupported(
                        "coordinate transformations stored in a binary file (\"path\")".into(),
                    ),
                )
            } else {
                bad(format!("a {kind} without values"))
            });
        };
        if values.len() != n {
            return Err(bad(format!("{} values for {n} axes", values.len())));
        }
        for (i, v) in values.iter().enumerate() {
            let v = v
                .as_f64()
                .filter(|v| v.is_finite() && (!is_scale || *v > 0.0));
            let Some(v) = v else {
                return Err(bad(format!(
                    "{kind} value {} is not a {} number",
                    values[i],
                    if is_scale { "positive" } else { "finite" }
                )));
            };
            if is_scale {
                scale[i] *= v;
                translation[i] *= v;
            } else {
                translation[i] += v;
            }
        }
    }
    Ok((scale, translation))
}

fn parse_extra(v: &Value) -> Option<Extra> {
    let vec3 = |v: &Value| -> Option<DVec3> {
        let a = v.as_array()?;
        (a.len() == 3).then_some(())?;
        let x: Vec<f64> = a.iter().map(Value::as_f64).collect::<Option<_>>()?;
        x.iter()
            .all(|c| c.is_finite())
            .then(|| DVec3::new(x[0], x[1], x[2]))
    };
    let cols = v.get("axes")?.as_array()?;
    (cols.len() == 3).then_some(())?;
    let axes = DMat3::from_cols(vec3(&cols[0])?, vec3(&cols[1])?, vec3(&cols[2])?);
    if (axes.determinant().abs() - 1.0).abs() > 1e-6 {
        return None;
    }
    let patient = match v.get("patient")?.as_str()? {
        "LPS" => PatientFrame::Lps,
        "RAS" => PatientFrame::Ras,
        _ => PatientFrame::Unknown,
    };
    let vm = v.get("value_map")?.as_array()?;
    let value_map = ValueMap {
        slope: vm.first()?.as_f64()?,
        intercept: vm.get(1)?.as_f64()?,
    };
    let display_window = v.get("display_window").and_then(|w| {
        let w = w.as_array()?;
        Some([w.first()?.as_f64()?, w.get(1)?.as_f64()?])
    });
    let unit = match v.get("unit").and_then(Value::as_str) {
        Some("millimetre") => Some(SpacingUnit::Millimetre),
        Some("unspecified") => Some(SpacingUnit::Unspecified),
        Some("phantom") => Some(SpacingUnit::Phantom),
        _ => None,
    };
    Some(Extra {
        axes,
        origin: vec3(v.get("origin")?)?,
        patient,
        unit,
        value_map,
        display_window,
    })
}

/// The longest side [`pick_level`] takes without `--level`: the 3D texture limit of wgpu's
/// default limits, so the level it picks can be rendered as one texture.
pub const DEFAULT_MAX_SIDE: usize = 2048;

/// Which level [`load`] reads: `--level`, else the finest whose volume fits the memory limit
/// and [`DEFAULT_MAX_SIDE`] a side.
pub fn pick_level(store: &Store, opts: &LoadOptions) -> Result<usize, LoadError> {
    let n = store.levels.len();
    if let Some(l) = opts.level {
        if l >= n {
            return Err(LoadError::new(
                &store.path,
                ErrorKind::Unsupported(format!(
                    "--level {l}: the store has {n} level{} (0 … {})",
                    if n == 1 { "" } else { "s" },
                    n - 1
                )),
            ));
        }
        return Ok(l);
    }
    Ok((0..n)
        .find(|&l| {
            store.levels[l].volume_bytes(store.spatial) <= u128::from(opts.max_bytes)
                && store.dims(l).iter().all(|&d| d <= DEFAULT_MAX_SIDE)
        })
        .unwrap_or(0))
}

fn pick_index(
    store: &Store,
    kind: AxisKind,
    chosen: Option<usize>,
    flag: &str,
) -> Result<Option<(usize, u64)>, LoadError> {
    let Some(axis) = store.axis_of(kind) else {
        if chosen.is_some_and(|c| c != 1) {
            return Err(LoadError::new(
                &store.path,
                ErrorKind::Unsupported(
                    format!("{flag}: the image has no {kind:?} axis").to_lowercase(),
                ),
            ));
        }
        return Ok(None);
    };
    let count = store.levels[0].shape[axis];
    let c = chosen.unwrap_or(1);
    if c == 0 || c as u64 > count {
        return Err(LoadError::new(
            &store.path,
            ErrorKind::Unsupported(format!("{flag} {c}: the image has {count} (1 … {count})")),
        ));
    }
    Ok(Some((axis, c as u64 - 1)))
}

/// Read one level (and time point and channel) of a store into a volume.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let store = scan(path)?;
    let level = pick_level(&store, opts)?;
    load_level(&store, level, opts)
}

/// The most bytes [`load_overview`] reads whole when the finest level does not fit: the
/// overview behind the slice views, the histogram and the methods other than ray casting.
pub const OVERVIEW_BYTES: u64 = 256 << 20;

/// What the workstation opens: the finest level when it fits the memory limit and a texture
/// ([`pick_level`]), else the finest level within [`OVERVIEW_BYTES`] (and the memory limit)
/// as the overview, with the store for bricked ray casting of every level. `--level` loads
/// that level alone.
pub fn load_overview(
    path: &Path,
    opts: &LoadOptions,
) -> Result<(Volume, Option<Store>), LoadError> {
    let store = scan(path)?;
    let fits = |l: usize, bytes: u64| {
        store.levels[l].volume_bytes(store.spatial) <= u128::from(bytes)
            && store.dims(l).iter().all(|&d| d <= DEFAULT_MAX_SIDE)
    };
    if opts.level.is_some() || fits(0, opts.max_bytes) || store.levels.len() == 1 {
        let level = pick_level(&store, opts)?;
        return Ok((load_level(&store, level, opts)?, None));
    }
    let bound = opts.max_bytes.min(OVERVIEW_BYTES);
    let level = (0..store.levels.len())
        .find(|&l| fits(l, bound))
        .unwrap_or(store.levels.len() - 1);
    let volume = load_level(&store, level, opts)?;
    Ok((volume, Some(store)))
}

/// Read level `level` of a scanned store.
pub fn load_level(store: &Store, level: usize, opts: &LoadOptions) -> Result<Volume, LoadError> {
    let path = store.path.as_path();
    let lv = &store.levels[level];
    let Some(voxel) = lv.voxel else {
        return Err(LoadError::new(
            path,
            ErrorKind::UnsupportedType(format!(
                "{} (level {}; voxview reads uint8, uint16, int16 and float32)",
                lv.dtype, lv.path
            )),
        ));
    };
    let t = pick_index(store, AxisKind::Time, opts.timepoint, "--timepoint")?;
    let c = pick_index(store, AxisKind::Channel, opts.channel, "--channel")?;
    let dims = store.dims(level);
    let count = check_dims(path, dims, DiskType::from(voxel), opts)?;
    let zarr_store = open_store(path)?;
    let array = open_array(path, &zarr_store, &lv.path)?;
    let mut ranges: Vec<std::ops::Range<u64>> = lv.shape.iter().map(|&n| 0..n).collect();
    for (axis, i) in [t, c].into_iter().flatten() {
        ranges[axis] = i..i + 1;
    }
    let progress = opts.progress.as_deref();
    let data = match voxel {
        VoxelType::U8 => VoxelData::U8(read_level(&array, &ranges, store, lv, progress)?),
        VoxelType::U16 => VoxelData::U16(read_level(&array, &ranges, store, lv, progress)?),
        VoxelType::I16 => VoxelData::I16(read_level(&array, &ranges, store, lv, progress)?),
        VoxelType::F32 => VoxelData::F32(read_level(&array, &ranges, store, lv, progress)?),
    };
    if data.len() != count {
        return Err(LoadError::new(
            path,
            ErrorKind::Truncated {
                expected: count as u64,
                found: data.len() as u64,
            },
        ));
    }
    let placement = placement_of(store, level);
    let (value_map, window) = store.extra.map_or((ValueMap::IDENTITY, None), |e| {
        (e.value_map, e.display_window)
    });
    let mut notes = Vec::new();
    if store.levels.len() > 1 {
        notes.push(format!(
            "level {} of {} ({}×{}×{}){}",
            level,
            store.levels.len(),
            dims[0],
            dims[1],
            dims[2],
            if opts.level.is_none() && level > 0 {
                let d0 = store.dims(0);
                format!(
                    "; level 0 ({}×{}×{}, {} MiB) is over the limit of {} MiB (--max-mib) or {DEFAULT_MAX_SIDE} a side; --level picks one",
                    d0[0],
                    d0[1],
                    d0[2],
                    lv_mib(store, 0),
                    opts.max_bytes >> 20
                )
            } else {
                String::new()
            }
        ));
    }
    if let Some((axis, i)) = t {
        notes.push(format!("time point {} of {}", i + 1, lv.shape[axis]));
    }
    if let Some((axis, i)) = c {
        notes.push(format!("channel {} of {}", i + 1, lv.shape[axis]));
    }
    if store.extra.is_none() {
        notes.push("OME-Zarr states no patient orientation".into());
    }
    let volume = Volume::new(display_name(path), dims, data, value_map, placement)
        .with_display_window(window);
    Ok(volume.with_note(notes.join("; ")))
}

/// One level's subset (time point and channel fixed), in voxview's order. Read in slabs of
/// whole chunks along the slowest spatial axis (C order, so the slabs follow one another), each
/// counted into `progress`, which can cancel the read between slabs.
fn read_level<T: zarrs::array::ElementOwned + Copy>(
    array: &Array<dyn ReadableStorageTraits>,
    ranges: &[std::ops::Range<u64>],
    store: &Store,
    level: &Level,
    progress: Option<&LoadProgress>,
) -> Result<Vec<T>, LoadError> {
    let path = store.path.as_path();
    let read = |e| array_error(path, &format!("level {}", level.path), e);
    let Some(p) = progress else {
        let data = array
            .retrieve_array_subset::<Vec<T>>(&ranges.to_vec())
            .map_err(read)?;
        return Ok(reorder(data, store, &level.shape));
    };
    let axis = *store.spatial.iter().min().expect("three spatial axes");
    let whole = ranges[axis].clone();
    let step = level.chunks.get(axis).copied().unwrap_or(1).max(1);
    let slabs: Vec<std::ops::Range<u64>> = (whole.start..whole.end)
        .step_by(step as usize)
        .map(|a| a..(a + step).min(whole.end))
        .collect();
    p.expect(slabs.len() as u64);
    let mut data = Vec::new();
    for slab in slabs {
        p.check(path)?;
        let mut r = ranges.to_vec();
        r[axis] = slab;
        data.extend(array.retrieve_array_subset::<Vec<T>>(&r).map_err(read)?);
        p.advance(path, 1)?;
    }
    Ok(reorder(data, store, &level.shape))
}

/// A whole array's values as f64.
fn read_f64<T: zarrs::array::ElementOwned + Into<f64>>(
    array: &Array<dyn ReadableStorageTraits>,
) -> Result<Vec<f64>, zarrs::array::ArrayError> {
    let all = array.subset_all();
    let v = array.retrieve_array_subset::<Vec<T>>(&all)?;
    Ok(v.into_iter().map(Into::into).collect())
}

fn lv_mib(store: &Store, level: usize) -> u128 {
    store.levels[level]
        .volume_bytes(store.spatial)
        .div_ceil(1 << 20)
}

/// The read subset (singleton time and channel axes included) in voxview's order: x fastest.
fn reorder<T: Copy>(data: Vec<T>, store: &Store, shape: &[u64]) -> Vec<T> {
    // The spatial axes in array order (slowest first), and which of z, y, x each is.
    let mut order: Vec<(usize, usize)> = store
        .spatial
        .iter()
        .enumerate()
        .map(|(zyx, &axis)| (axis, zyx))
        .collect();
    order.sort_unstable();
    if order.iter().map(|&(_, zyx)| zyx).eq([0, 1, 2]) {
        return data;
    }
    // Strides of the read block in array order (non-spatial axes have length 1).
    let lens: Vec<usize> = order.iter().map(|&(a, _)| shape[a] as usize).collect();
    let strides = [lens[1] * lens[2], lens[2], 1];
    // Stride in the read block of z, y, x.
    let mut s = [0usize; 3];
    for (k, &(_, zyx)) in order.iter().enumerate() {
        s[zyx] = strides[k];
    }
    let [nz, ny, nx] = store.spatial.map(|a| shape[a] as usize);
    let mut out = Vec::with_capacity(data.len());
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                out.push(data[z * s[0] + y * s[1] + x * s[2]]);
            }
        }
    }
    out
}

/// The placement of a level: NGFF scale and translation (converted to mm), or voxview's own.
/// The placement of a level as loaded (spacing in mm where the units say).
#[must_use]
pub fn placement_of(store: &Store, level: usize) -> Placement {
    let lv = &store.levels[level];
    let [z, y, x] = store.spatial;
    let units: Vec<Option<f64>> = [x, y, z]
        .iter()
        .map(|&a| store.axes[a].unit.as_deref().and_then(mm_per_unit))
        .collect();
    let known = units.iter().all(Option::is_some);
    let factor = |i: usize| if known { units[i].unwrap_or(1.0) } else { 1.0 };
    let spacing = DVec3::new(
        lv.scale[x] * factor(0),
        lv.scale[y] * factor(1),
        lv.scale[z] * factor(2),
    );
    let translation = DVec3::new(
        lv.translation[x] * factor(0),
        lv.translation[y] * factor(1),
        lv.translation[z] * factor(2),
    );
    let unit = if known {
        SpacingUnit::Millimetre
    } else {
        SpacingUnit::Unspecified
    };
    match store.extra {
        // voxview's placement: the stored origin is level 0's; a coarser level's first voxel is
        // the centre of its first block, offset along the axes by the level's translation.
        Some(e) => {
            let l0 = &store.levels[0];
            let shift = DVec3::new(
                (lv.translation[x] - l0.translation[x]) * factor(0),
                (lv.translation[y] - l0.translation[y]) * factor(1),
                (lv.translation[z] - l0.translation[z]) * factor(2),
            );
            Placement {
                spacing,
                origin: e.origin + e.axes * shift,
                axes: e.axes,
                // The NGFF unit when the store was edited to have one, else voxview's own.
                unit: if known { unit } else { e.unit.unwrap_or(unit) },
                patient: e.patient,
            }
        }
        None => Placement {
            spacing,
            origin: translation,
            axes: DMat3::IDENTITY,
            unit,
            patient: PatientFrame::Unknown,
        },
    }
}

/// How [`write`] lays out a store.
#[derive(Debug, Clone, Copy)]
pub struct WriteOptions {
    /// Chunk edge in voxels (16 … 512).
    pub chunk: u32,
    /// At most this many levels (1 = no pyramid); `None`: down to one chunk.
    pub max_levels: Option<usize>,
    /// zstd level (1 … 22).
    pub zstd_level: i32,
}

impl Default for WriteOptions {
    fn default() -> Self {
        Self {
            chunk: 64,
            max_levels: None,
            zstd_level: 3,
        }
    }
}

/// What [`write`] wrote: each level's dimensions `[nx, ny, nz]` and stored chunk count.
#[derive(Debug, Clone)]
pub struct Written {
    pub levels: Vec<([usize; 3], usize)>,
}

/// Voxel types the writer and the pyramid handle.
trait Sample:
    zarrs::array::ElementOwned
    + Into<zarrs::array::builder::ArrayBuilderFillValue>
    + Copy
    + Send
    + Sync
    + PartialOrd
    + 'static
{
    const ZERO: Self;
    /// A chunk range with no finite voxel (floats only): NaN.
    const NO_RANGE: Self;
    fn data_type() -> DataType;
    fn to_f64(self) -> f64;
    fn from_mean(sum: f64, n: usize) -> Self;
    fn is_finite_sample(self) -> bool;
    /// A stored value computed in f64 (already of the type's values).
    fn from_stored(v: f64) -> Self;
}

macro_rules! int_sample {
    ($t:ty, $dt:ident) => {
        impl Sample for $t {
            const ZERO: Self = 0;
            const NO_RANGE: Self = 0;
            fn data_type() -> DataType {
                data_type::$dt()
            }
            fn to_f64(self) -> f64 {
                f64::from(self)
            }
            fn from_mean(sum: f64, n: usize) -> Self {
                // Round half away from zero; the mean is within the type's range.
                (sum / n as f64).round() as $t
            }
            fn is_finite_sample(self) -> bool {
                true
            }
            fn from_stored(v: f64) -> Self {
                v as $t
            }
        }
    };
}
int_sample!(u8, uint8);
int_sample!(u16, uint16);
int_sample!(i16, int16);

impl Sample for f32 {
    const ZERO: Self = 0.0;
    const NO_RANGE: Self = f32::NAN;
    fn data_type() -> DataType {
        data_type::float32()
    }
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    fn from_mean(sum: f64, n: usize) -> Self {
        if n == 0 {
            f32::NAN
        } else {
            (sum / n as f64) as f32
        }
    }
    fn is_finite_sample(self) -> bool {
        self.is_finite()
    }
    fn from_stored(v: f64) -> Self {
        v as f32
    }
}

/// The number of levels a pyramid of `dims` in `chunk`-voxel chunks gets.
#[must_use]
pub fn level_count(dims: [usize; 3], opts: &WriteOptions) -> usize {
    let chunk = opts.chunk as usize;
    let mut d = dims;
    let mut n = 1;
    while d.iter().any(|&a| a > chunk) && opts.max_levels.is_none_or(|m| n < m) {
        d = d.map(|a| if a > 1 { a.div_ceil(2) } else { 1 });
        n += 1;
    }
    n
}

/// What a store records besides the voxels.
struct Meta<'a> {
    name: &'a str,
    dims: [usize; 3],
    placement: Placement,
    value_map: ValueMap,
    window: Option<[f64; 2]>,
}

/// Level 0's voxels of a block `[z0, y0, x0] + shape` (z, y, x; within the grid), x fastest.
type Fill<'a, T> = dyn Fn([u64; 3], [u64; 3]) -> Vec<T> + Sync + 'a;

fn check_options(opts: &WriteOptions) -> Result<(), String> {
    if !(16..=512).contains(&opts.chunk) || !opts.chunk.is_multiple_of(2) {
        return Err(format!(
            "chunk size {} is not an even number within 16 … 512",
            opts.chunk
        ));
    }
    if !(1..=22).contains(&opts.zstd_level) {
        return Err(format!(
            "zstd level {} is not within 1 … 22",
            opts.zstd_level
        ));
    }
    Ok(())
}

/// Write a store in a hidden folder beside `out`, renamed into place when complete; removed on
/// failure. `out` must not exist.
fn write_beside(
    out: &Path,
    write: impl FnOnce(&Path) -> Result<Written, String>,
) -> Result<Written, String> {
    if out.exists() {
        return Err(format!(
            "{}: already exists; voxview does not overwrite a store",
            out.display()
        ));
    }
    let name = out
        .file_name()
        .ok_or_else(|| format!("{}: the path has no name", out.display()))?;
    let dir = out.parent().filter(|p| !p.as_os_str().is_empty());
    let tmp_name = format!(".{}.tmp{}", name.to_string_lossy(), std::process::id());
    let tmp = dir.map_or_else(|| PathBuf::from(&tmp_name), |d| d.join(&tmp_name));
    let _ = std::fs::remove_dir_all(&tmp);
    let result = (|| {
        std::fs::create_dir(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
        let written = write(&tmp)?;
        std::fs::rename(&tmp, out).map_err(|e| format!("{}: {e}", out.display()))?;
        Ok(written)
    })();
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    result
}

/// Write `volume` as an OME-Zarr 0.5 store at `out` (which must not exist yet).
pub fn write(volume: &Volume, out: &Path, opts: &WriteOptions) -> Result<Written, String> {
    check_options(opts)?;
    let meta = Meta {
        name: &volume.name,
        dims: volume.dims(),
        placement: *volume.placement(),
        value_map: volume.value_map(),
        window: volume.display_window(),
    };
    fn block<T: Copy + Sync>(
        v: &[T],
        dims: [usize; 3],
    ) -> impl Fn([u64; 3], [u64; 3]) -> Vec<T> + Sync + '_ {
        move |[z0, y0, x0], [sz, sy, sx]| {
            let [nx, ny, _] = dims;
            let mut out = Vec::with_capacity((sz * sy * sx) as usize);
            for z in z0..z0 + sz {
                for y in y0..y0 + sy {
                    let row = x0 as usize + nx * (y as usize + ny * z as usize);
                    out.extend_from_slice(&v[row..row + sx as usize]);
                }
            }
            out
        }
    }
    let d = meta.dims;
    write_beside(out, |root| match volume.data() {
        VoxelData::U8(v) => write_levels(&meta, root, opts, &block(v, d)),
        VoxelData::U16(v) => write_levels(&meta, root, opts, &block(v, d)),
        VoxelData::I16(v) => write_levels(&meta, root, opts, &block(v, d)),
        VoxelData::F32(v) => write_levels(&meta, root, opts, &block(v, d)),
    })
}

/// Write a phantom as an OME-Zarr 0.5 store, chunk by chunk: the voxels are computed for each
/// chunk as it is written (the same values [`crate::volume::phantom::Phantom::sample`] gives), so
/// the whole grid is never in memory — for volumes larger than memory.
pub fn write_phantom(
    spec: &crate::volume::phantom::PhantomSpec,
    name: &str,
    out: &Path,
    opts: &WriteOptions,
) -> Result<Written, String> {
    use crate::volume::phantom::Phantom;
    check_options(opts)?;
    let meta = Meta {
        name,
        dims: spec.dims,
        placement: Phantom::placement(spec.dims),
        value_map: spec.phantom.value_map(spec.ty),
        window: None,
    };
    fn fill<T: Sample>(
        spec: &crate::volume::phantom::PhantomSpec,
    ) -> impl Fn([u64; 3], [u64; 3]) -> Vec<T> + Sync + '_ {
        move |[z0, y0, x0], [sz, sy, sx]| {
            let o = [x0, y0, z0].map(|v| v as usize);
            let n = [sx, sy, sz].map(|v| v as usize);
            spec.phantom
                .block(spec.dims, spec.ty, o, n)
                .into_iter()
                .map(T::from_stored)
                .collect()
        }
    }
    write_beside(out, |root| match spec.ty {
        VoxelType::U8 => write_levels::<u8>(&meta, root, opts, &fill(spec)),
        VoxelType::U16 => write_levels::<u16>(&meta, root, opts, &fill(spec)),
        VoxelType::I16 => write_levels::<i16>(&meta, root, opts, &fill(spec)),
        VoxelType::F32 => write_levels::<f32>(&meta, root, opts, &fill(spec)),
    })
}

/// One chunk of a level: level 0's from the fill, a coarser level's as the box mean of the
/// level before, read back from the store (chunk edges are even, so a 2 × 2 × 2 block never
/// straddles two chunks and the result is the whole grid's box mean). The voxels inside the
/// grid (z, y, x order, x fastest) and their extent.
fn chunk_values<T: Sample>(
    index: [u64; 3],
    cshape: [u64; 3],
    shape: [u64; 3],
    prev: Option<(&Array<FilesystemStore>, [u64; 3])>,
    fill: &Fill<'_, T>,
) -> Result<(Vec<T>, [u64; 3]), String> {
    let origin = [0, 1, 2].map(|a| index[a] * cshape[a]);
    let inside = [0, 1, 2].map(|a| cshape[a].min(shape[a] - origin[a]));
    let block: Vec<T> = match prev {
        None => fill(origin, inside),
        Some((array, pshape)) => {
            let f = [0, 1, 2].map(|a| if pshape[a] > 1 { 2 } else { 1 });
            let ranges: Vec<std::ops::Range<u64>> = (0..3)
                .map(|a| origin[a] * f[a]..((origin[a] + inside[a]) * f[a]).min(pshape[a]))
                .collect();
            let r = [0, 1, 2].map(|a| ranges[a].end - ranges[a].start);
            let src: Vec<T> = array
                .retrieve_array_subset::<Vec<T>>(&ranges)
                .map_err(|e| format!("reading back the level before: {e}"))?;
            let mut out = Vec::with_capacity((inside[0] * inside[1] * inside[2]) as usize);
            for oz in 0..inside[0] {
                for oy in 0..inside[1] {
                    for ox in 0..inside[2] {
                        let (mut sum, mut n) = (0.0, 0usize);
                        for z in oz * f[0]..(oz * f[0] + f[0]).min(r[0]) {
                            for y in oy * f[1]..(oy * f[1] + f[1]).min(r[1]) {
                                for x in ox * f[2]..(ox * f[2] + f[2]).min(r[2]) {
                                    let s = src[(x + r[2] * (y + r[1] * z)) as usize];
                                    if s.is_finite_sample() {
                                        sum += s.to_f64();
                                        n += 1;
                                    }
                                }
                            }
                        }
                        out.push(T::from_mean(sum, n));
                    }
                }
            }
            out
        }
    };
    Ok((block, inside))
}

/// A chunk's voxels inside the grid, padded with zeros to the full chunk shape.
fn pad<T: Sample>(block: Vec<T>, inside: [u64; 3], cshape: [u64; 3]) -> Vec<T> {
    if inside == cshape {
        return block;
    }
    let mut padded = vec![T::ZERO; (cshape[0] * cshape[1] * cshape[2]) as usize];
    for z in 0..inside[0] {
        for y in 0..inside[1] {
            let from = ((y + inside[1] * z) * inside[2]) as usize;
            let to = ((y + cshape[1] * z) * cshape[2]) as usize;
            padded[to..to + inside[2] as usize]
                .copy_from_slice(&block[from..from + inside[2] as usize]);
        }
    }
    padded
}

fn write_levels<T: Sample>(
    meta: &Meta<'_>,
    root: &Path,
    opts: &WriteOptions,
    fill: &Fill<'_, T>,
) -> Result<Written, String> {
    let e = |e: &dyn std::fmt::Display| format!("{}: {e}", root.display());
    let store = Arc::new(FilesystemStore::new(root).map_err(|x| e(&x))?);
    let p = meta.placement;
    let chunk = u64::from(opts.chunk);
    let n_levels = level_count(meta.dims, opts);
    let mut written = Written { levels: Vec::new() };
    let mut datasets = Vec::new();
    let mut dims = meta.dims;
    let mut scale = p.spacing;
    // Translation of the level's first voxel along the voxel axes, from level 0's.
    let mut offset = DVec3::ZERO;
    let identity_axes = p.axes.abs_diff_eq(DMat3::IDENTITY, 1e-12);
    let base = if identity_axes { p.origin } else { DVec3::ZERO };
    let mut prev: Option<(Array<FilesystemStore>, [u64; 3])> = None;
    for level in 0..n_levels {
        if level > 0 {
            let f = DVec3::new(
                if dims[0] > 1 { 2.0 } else { 1.0 },
                if dims[1] > 1 { 2.0 } else { 1.0 },
                if dims[2] > 1 { 2.0 } else { 1.0 },
            );
            offset += (f - DVec3::ONE) * 0.5 * scale;
            scale *= f;
            dims = dims.map(|d| if d > 1 { d.div_ceil(2) } else { 1 });
        }
        let [nx, ny, nz] = dims.map(|d| d as u64);
        let shape = [nz, ny, nx];
        let cshape = shape.map(|n| n.clamp(1, chunk));
        let array = ArrayBuilder::new(shape.to_vec(), cshape.to_vec(), T::data_type(), T::ZERO)
            .bytes_to_bytes_codecs(vec![Arc::new(zarrs::array::codec::ZstdCodec::new(
                opts.zstd_level,
                false,
            ))])
            .dimension_names(["z", "y", "x"].into())
            .build(store.clone(), &format!("/{level}"))
            .map_err(|x| e(&x))?;
        array.store_metadata().map_err(|x| e(&x))?;
        let grid = [0, 1, 2].map(|a| shape[a].div_ceil(cshape[a]));
        let n_chunks = (grid[0] * grid[1] * grid[2]) as usize;
        let prev_ref = prev.as_ref().map(|(a, s)| (a, *s));
        let ranges: Vec<(T, T, bool)> = (0..n_chunks)
            .into_par_iter()
            .map(|i| -> Result<(T, T, bool), String> {
                let i = i as u64;
                let index = [
                    i / (grid[1] * grid[2]),
                    (i / grid[2]) % grid[1],
                    i % grid[2],
                ];
                let (block, inside) = chunk_values(index, cshape, shape, prev_ref, fill)?;
                // The range and emptiness of the voxels inside the grid (the padding is zero).
                let (mut lo, mut hi, mut any) = (T::NO_RANGE, T::NO_RANGE, false);
                let mut nonzero = false;
                for &s in &block {
                    nonzero |= s != T::ZERO;
                    if s.is_finite_sample() {
                        if !any || s < lo {
                            lo = s;
                        }
                        if !any || s > hi {
                            hi = s;
                        }
                        any = true;
                    }
                }
                let block = pad(block, inside, cshape);
                if nonzero {
                    array.store_chunk(&index, block).map_err(|x| e(&x))?;
                }
                Ok((lo, hi, nonzero))
            })
            .collect::<Result<_, _>>()?;
        // Per-chunk [min, max] of the finite stored values (NaN for a float chunk with none).
        let mut flat = Vec::with_capacity(n_chunks * 2);
        let stored = ranges.iter().filter(|r| r.2).count();
        for (lo, hi, _) in ranges {
            flat.push(lo);
            flat.push(hi);
        }
        let rshape = vec![grid[0], grid[1], grid[2], 2];
        let ranges_array = ArrayBuilder::new(rshape.clone(), rshape, T::data_type(), T::ZERO)
            .dimension_names(["cz", "cy", "cx", "min_max"].into())
            .build(store.clone(), &format!("/{RANGES_GROUP}/{level}"))
            .map_err(|x| e(&x))?;
        ranges_array.store_metadata().map_err(|x| e(&x))?;
        ranges_array
            .store_chunk(&[0, 0, 0, 0], flat)
            .map_err(|x| e(&x))?;
        let t = base + offset;
        datasets.push(json!({
            "path": level.to_string(),
            "coordinateTransformations": [
                {"type": "scale", "scale": [scale.z, scale.y, scale.x]},
                {"type": "translation", "translation": [t.z, t.y, t.x]},
            ],
        }));
        written.levels.push((dims, stored));
        prev = Some((array, shape));
    }
    let mut ranges_group = GroupBuilder::new()
        .build(store.clone(), &format!("/{RANGES_GROUP}"))
        .map_err(|x| e(&x))?;
    ranges_group.attributes_mut().insert(
        "description".into(),
        json!("per chunk of each level: [min, max] of the finite stored values"),
    );
    ranges_group.store_metadata().map_err(|x| e(&x))?;
    let unit = match p.unit {
        SpacingUnit::Millimetre => Some("millimeter"),
        SpacingUnit::Unspecified | SpacingUnit::Phantom => None,
    };
    let axes: Vec<Value> = ["z", "y", "x"]
        .iter()
        .map(|n| match unit {
            Some(u) => json!({"name": n, "type": "space", "unit": u}),
            None => json!({"name": n, "type": "space"}),
        })
        .collect();
    let vm = meta.value_map;
    let mut voxview = json!({
        "version": 1,
        "axes": [p.axes.x_axis.to_array(), p.axes.y_axis.to_array(), p.axes.z_axis.to_array()],
        "origin": p.origin.to_array(),
        "patient": p.patient.name(),
        "unit": match p.unit {
            SpacingUnit::Millimetre => "millimetre",
            SpacingUnit::Unspecified => "unspecified",
            SpacingUnit::Phantom => "phantom",
        },
        "value_map": [vm.slope, vm.intercept],
    });
    if let Some(w) = meta.window {
        voxview["display_window"] = json!(w);
    }
    let ome = json!({
        "version": "0.5",
        "multiscales": [{
            "name": meta.name,
            "axes": axes,
            "datasets": datasets,
            "type": "mean",
            "metadata": {
                "description": "each level the 2x2x2 box mean of the one before (an axis of one voxel kept; an odd edge averages the voxels it has)",
                "chunk_ranges": RANGES_GROUP,
            },
        }],
    });
    // The metadata must read back as valid OME-Zarr 0.5.
    serde_json::from_value::<ome_zarr_metadata::v0_5::OmeFields>(ome.clone())
        .map_err(|x| format!("internal error: the OME metadata does not validate: {x}"))?;
    let mut group = GroupBuilder::new()
        .build(store.clone(), "/")
        .map_err(|x| e(&x))?;
    group.attributes_mut().insert("ome".into(), ome);
    group.attributes_mut().insert(VOXVIEW_KEY.into(), voxview);
    group.store_metadata().map_err(|x| e(&x))?;
    Ok(written)
}

/// A level's per-chunk value ranges.
#[derive(Debug, Clone)]
pub struct ChunkRanges {
    /// The chunk grid `[cz, cy, cx]`.
    pub grid: [u64; 3],
    /// `[min, max]` of each chunk's finite stored values, x fastest.
    pub ranges: Vec<[f64; 2]>,
}

/// The per-chunk ranges of a level's stored values, as the store records them; `None` when the
/// store has none.
pub fn chunk_ranges(store: &Store, level: usize) -> Result<Option<ChunkRanges>, LoadError> {
    let lv = &store.levels[level];
    if !lv.has_ranges {
        return Ok(None);
    }
    let path = store.path.as_path();
    let zs = open_store(path)?;
    let array = open_array(path, &zs, &format!("{RANGES_GROUP}/{}", lv.path))?;
    let shape = array.shape().to_vec();
    if shape.len() != 4 || shape[3] != 2 {
        return Err(header(
            path,
            &format!("{RANGES_GROUP}/{}", lv.path),
            format!("shape {shape:?} is not [cz, cy, cx, 2]"),
        ));
    }
    let read_err = |e| array_error(path, &format!("chunk ranges of level {}", lv.path), e);
    let values: Vec<f64> = match voxel_type_of(array.data_type()) {
        Some(VoxelType::U8) => read_f64::<u8>(&array),
        Some(VoxelType::U16) => read_f64::<u16>(&array),
        Some(VoxelType::I16) => read_f64::<i16>(&array),
        Some(VoxelType::F32) => read_f64::<f32>(&array),
        None => {
            return Err(LoadError::new(
                path,
                ErrorKind::UnsupportedType(array.data_type().to_string()),
            ));
        }
    }
    .map_err(read_err)?;
    let ranges = values.chunks_exact(2).map(|p| [p[0], p[1]]).collect();
    Ok(Some(ChunkRanges {
        grid: [shape[0], shape[1], shape[2]],
        ranges,
    }))
}
