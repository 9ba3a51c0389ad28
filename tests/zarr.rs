//! OME-Zarr: what `convert` writes reads back identical (voxels, placement, value map), its
//! pyramid is the documented box mean with exact per-chunk ranges, zarr-python (the reference
//! implementation, installed by scripts/test.sh into data/python) reads the same shapes, scales
//! and values, voxview reads what zarr-python writes (NGFF 0.4 on Zarr v2 with Blosc, 0.5 on
//! Zarr v3 with sharding, 5D with channels), and broken stores are clear errors, never a panic.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use common::http::{Serve, serve};
use common::{Rng, data, data_dir, root};
use glam::DVec3;
use voxview::volume::io::zarr::{self, WriteOptions};
use voxview::volume::io::{self, LoadOptions};
use voxview::volume::{Placement, SpacingUnit, ValueMap, Volume, VoxelData};

fn load(path: &Path, opts: &LoadOptions) -> Result<Volume, io::LoadError> {
    io::load(&path.to_string_lossy(), opts)
}

fn level(n: usize) -> LoadOptions {
    LoadOptions {
        level: Some(n),
        ..LoadOptions::default()
    }
}

/// Run scripts/zarr-crosscheck.py with the zarr-python that scripts/test.sh installs.
fn python(args: &[&str]) {
    let out = Command::new("python3")
        .arg(root().join("scripts/zarr-crosscheck.py"))
        .args(args)
        .env("PYTHONPATH", data_dir().join("python"))
        .env("PYTHONWARNINGS", "ignore")
        .output()
        .expect("python3 not found");
    assert!(
        out.status.success(),
        "zarr-crosscheck.py {args:?} failed (scripts/test.sh installs zarr-python into data/python): {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn assert_same_placement(a: &Placement, b: &Placement, what: &str) {
    let close =
        |x: DVec3, y: DVec3| (x - y).abs().max_element() <= 1e-9 * (1.0 + y.abs().max_element());
    assert!(
        close(a.spacing, b.spacing),
        "{what}: spacing {} vs {}",
        a.spacing,
        b.spacing
    );
    assert!(
        close(a.origin, b.origin),
        "{what}: origin {} vs {}",
        a.origin,
        b.origin
    );
    assert!(
        a.axes.abs_diff_eq(b.axes, 1e-12),
        "{what}: axes {} vs {}",
        a.axes,
        b.axes
    );
    assert_eq!(a.unit, b.unit, "{what}: unit");
    assert_eq!(a.patient, b.patient, "{what}: patient frame");
}

/// Every real scan (i16 CT with LPS placement and a display window, u8 MRI, RAS NIfTI with flipped
/// axes, a scaled NIfTI) and a float phantom read back from OME-Zarr exactly as they went in.
#[test]
fn converted_volumes_read_back_identical() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut sources: Vec<String> = [
        "cranium.nhdr",
        "brainsmall.den",
        "ch2.nii.gz",
        "KmeansTest_T1UCharRaw.nii.gz",
    ]
    .iter()
    .map(|n| data(n))
    .collect();
    sources.push("phantom:marschner-lobb:33".into());
    for src in &sources {
        let v = io::load(src, &LoadOptions::default()).expect("load");
        let out = dir
            .path()
            .join(format!("{}.zarr", v.name.replace(':', "_")));
        zarr::write(&v, &out, &WriteOptions::default()).expect("write");
        let back = load(&out, &level(0)).expect("read back");
        assert_eq!(back.dims(), v.dims(), "{src}");
        assert_eq!(back.data(), v.data(), "{src}: voxels");
        assert_eq!(back.value_map(), v.value_map(), "{src}: value map");
        assert_eq!(back.display_window(), v.display_window(), "{src}: window");
        assert_same_placement(back.placement(), v.placement(), src);
        // Without --level the finest level is read when it fits.
        let default = load(&out, &LoadOptions::default()).expect("default level");
        assert_eq!(default.data(), v.data(), "{src}: default level");
    }
}

/// The 2×2×2 box mean, computed here independently in f64 (an axis of one voxel kept, an odd
/// edge the mean of the voxels it has), rounded half away from zero for integers.
fn box_mean(v: &[f64], d: [usize; 3]) -> (Vec<f64>, [usize; 3]) {
    let f = d.map(|n| if n > 1 { 2 } else { 1 });
    let o = [0, 1, 2].map(|a| d[a].div_ceil(f[a]));
    let mut out = Vec::new();
    for z in 0..o[2] {
        for y in 0..o[1] {
            for x in 0..o[0] {
                let mut acc = Vec::new();
                for zz in z * f[2]..(z * f[2] + f[2]).min(d[2]) {
                    for yy in y * f[1]..(y * f[1] + f[1]).min(d[1]) {
                        for xx in x * f[0]..(x * f[0] + f[0]).min(d[0]) {
                            acc.push(v[xx + d[0] * (yy + d[1] * zz)]);
                        }
                    }
                }
                out.push(acc.iter().sum::<f64>() / acc.len() as f64);
            }
        }
    }
    (out, o)
}

fn as_f64(d: &VoxelData) -> Vec<f64> {
    (0..d.len()).map(|i| d.get_f64(i)).collect()
}

#[test]
fn pyramid_is_the_box_mean_with_exact_chunk_ranges() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut rng = Rng(7);
    for (name, dims) in [("odd", [37, 23, 19]), ("flat", [41, 18, 1])] {
        let n: usize = dims.iter().product();
        // Values with a zero region (chunks there are not stored) and a ramp elsewhere.
        let vals: Vec<u16> = (0..n)
            .map(|i| {
                let x = i % dims[0];
                if x < 16 {
                    0
                } else {
                    (rng.f() * 4000.0) as u16 + (i % 97) as u16
                }
            })
            .collect();
        let spacing = DVec3::new(0.4, 0.7, 1.1);
        let v = Volume::new(
            name,
            dims,
            VoxelData::U16(vals),
            ValueMap {
                slope: 0.5,
                intercept: -100.0,
            },
            Placement {
                origin: DVec3::new(-3.0, 5.0, 7.5),
                ..Placement::with_spacing(spacing)
            },
        );
        let out = dir.path().join(format!("{name}.zarr"));
        let opts = WriteOptions {
            chunk: 16,
            ..WriteOptions::default()
        };
        let written = zarr::write(&v, &out, &opts).expect("write");
        let store = zarr::scan(&out).expect("scan");
        let expected_levels = zarr::level_count(dims, &opts);
        assert_eq!(store.levels.len(), expected_levels, "{name}");
        assert!(expected_levels >= 3, "{name}: {expected_levels} levels");
        let mut expect = as_f64(v.data());
        let mut d = dims;
        let mut spacing_l = spacing;
        let mut origin_l = v.placement().origin;
        for l in 0..store.levels.len() {
            if l > 0 {
                let f = DVec3::from_array(d.map(|n| if n > 1 { 2.0 } else { 1.0 }));
                origin_l += (f - DVec3::ONE) * 0.5 * spacing_l;
                spacing_l *= f;
                let (m, nd) = box_mean(&expect, d);
                expect = m.iter().map(|x| x.round()).collect();
                d = nd;
            }
            let got = load(&out, &level(l)).expect("level");
            assert_eq!(got.dims(), d, "{name} level {l}");
            assert_eq!(as_f64(got.data()), expect, "{name} level {l}: voxels");
            assert_eq!(got.value_map(), v.value_map(), "{name} level {l}");
            let p = got.placement();
            assert!(
                (p.spacing - spacing_l).abs().max_element() < 1e-12,
                "{name} {l}: {}",
                p.spacing
            );
            assert!(
                (p.origin - origin_l).abs().max_element() < 1e-12,
                "{name} {l}: {}",
                p.origin
            );
            // Every chunk's recorded range is the min and max of its voxels.
            let zarr::ChunkRanges { grid, ranges } = zarr::chunk_ranges(&store, l)
                .expect("ranges")
                .expect("present");
            let c = 16usize;
            assert_eq!(
                grid,
                [d[2].div_ceil(c), d[1].div_ceil(c), d[0].div_ceil(c)].map(|g| g as u64)
            );
            let mut stored = 0;
            for cz in 0..grid[0] as usize {
                for cy in 0..grid[1] as usize {
                    for cx in 0..grid[2] as usize {
                        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                        for z in cz * c..((cz + 1) * c).min(d[2]) {
                            for y in cy * c..((cy + 1) * c).min(d[1]) {
                                for x in cx * c..((cx + 1) * c).min(d[0]) {
                                    let s = expect[x + d[0] * (y + d[1] * z)];
                                    lo = lo.min(s);
                                    hi = hi.max(s);
                                }
                            }
                        }
                        let r = ranges[cx + grid[2] as usize * (cy + grid[1] as usize * cz)];
                        assert_eq!(r, [lo, hi], "{name} level {l} chunk {cz},{cy},{cx}");
                        stored += usize::from(hi != 0.0);
                    }
                }
            }
            assert_eq!(
                written.levels[l].1, stored,
                "{name} level {l}: stored chunks"
            );
        }
    }
}

fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).expect("json")).expect("parse")
}

/// zarr-python reads each level of the stores voxview writes with the same shape, type, scale,
/// translation and values, and the chunk ranges too.
#[test]
fn zarr_python_reads_what_voxview_writes() {
    let dir = tempfile::tempdir().expect("tmp");
    let ct = io::load(&data("cranium.nhdr"), &LoadOptions::default()).expect("ct");
    let f32_phantom =
        io::load("phantom:shepp-logan:40:f32", &LoadOptions::default()).expect("phantom");
    for (v, chunk) in [(&ct, 64), (&f32_phantom, 16)] {
        let store_path = dir
            .path()
            .join(format!("{}.zarr", v.name.replace(':', "_")));
        zarr::write(
            v,
            &store_path,
            &WriteOptions {
                chunk,
                ..WriteOptions::default()
            },
        )
        .expect("write");
        let dump = dir.path().join(format!("dump-{chunk}"));
        python(&[
            "dump",
            &store_path.to_string_lossy(),
            &dump.to_string_lossy(),
        ]);
        let j = read_json(&dump.join("levels.json"));
        assert_eq!(j["version"], "0.5");
        let store = zarr::scan(&store_path).expect("scan");
        let levels = j["levels"].as_array().expect("levels");
        assert_eq!(levels.len(), store.levels.len(), "{}", v.name);
        for (l, e) in levels.iter().enumerate() {
            let got = load(&store_path, &level(l)).expect("level");
            let [nx, ny, nz] = got.dims();
            assert_eq!(
                e["shape"],
                serde_json::json!([nz, ny, nx]),
                "{} level {l}",
                v.name
            );
            let dtype = match got.data() {
                VoxelData::U8(_) => "u1",
                VoxelData::U16(_) => "u2",
                VoxelData::I16(_) => "i2",
                VoxelData::F32(_) => "f4",
            };
            assert_eq!(e["dtype"], dtype, "{} level {l}", v.name);
            let s = got.spacing();
            let scale: Vec<f64> = serde_json::from_value(e["scale"].clone()).expect("scale");
            assert_eq!(scale, vec![s.z, s.y, s.x], "{} level {l}: scale", v.name);
            let o = got.placement().origin;
            let t: Vec<f64> = serde_json::from_value(e["translation"].clone()).expect("t");
            // voxview's volumes here have identity axes: the translation is the first voxel.
            assert!(
                (DVec3::new(t[2], t[1], t[0]) - o).abs().max_element() < 1e-9,
                "{} level {l}: translation {t:?} vs origin {o}",
                v.name
            );
            let raw = std::fs::read(dump.join(format!("{l}.raw"))).expect("raw");
            assert!(
                raw == got.data().to_le_bytes(),
                "{} level {l}: voxels differ",
                v.name
            );
            let ranges = zarr::chunk_ranges(&store, l)
                .expect("ranges")
                .expect("present")
                .ranges;
            let py = std::fs::read(dump.join(format!("ranges-{l}.raw"))).expect("ranges raw");
            let size = py.len() / (ranges.len() * 2);
            let decode = |b: &[u8]| -> f64 {
                match size {
                    2 if dtype == "i2" => f64::from(i16::from_le_bytes([b[0], b[1]])),
                    2 => f64::from(u16::from_le_bytes([b[0], b[1]])),
                    4 => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                    _ => f64::from(b[0]),
                }
            };
            let py: Vec<f64> = py.chunks_exact(size).map(decode).collect();
            let ours: Vec<f64> = ranges.iter().flatten().copied().collect();
            assert_eq!(py, ours, "{} level {l}: chunk ranges", v.name);
        }
    }
}

/// A deterministic u16 field `z, y, x` as little-endian bytes (C order), and its values in
/// voxview's order (x fastest: the same order).
fn field(shape: [usize; 3]) -> Vec<u16> {
    let [nz, ny, nx] = shape;
    let mut v = Vec::with_capacity(nz * ny * nx);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                v.push(((z * 7 + y * 3 + x * 11) % 251) as u16 * 13);
            }
        }
    }
    v
}

fn write_python_store(dir: &Path, name: &str, extra: &[&str]) -> (PathBuf, Vec<u16>) {
    let shape = [21, 34, 27];
    let vals = field(shape);
    let raw = dir.join(format!("{name}.raw"));
    std::fs::write(
        &raw,
        vals.iter()
            .flat_map(|v| v.to_le_bytes())
            .collect::<Vec<u8>>(),
    )
    .expect("raw");
    let store = dir.join(format!("{name}.zarr"));
    let mut args = vec![
        "write",
        store.to_str().expect("utf8"),
        raw.to_str().expect("utf8"),
        "--shape",
        "21,34,27",
        "--dtype",
        "u2",
        "--scale",
        "2,0.5,0.25",
        "--translation",
        "10,20,30",
        "--levels",
        "2",
    ];
    args.extend_from_slice(extra);
    python(&args);
    (store, vals)
}

/// voxview reads stores zarr-python writes: NGFF 0.4 on Zarr v2 (Blosc lz4, "/" chunk keys, 5D
/// with two channels) and 0.5 on Zarr v3 (zstd in 2×2×2-chunk shards), every level, µm → mm.
#[test]
fn voxview_reads_what_zarr_python_writes() {
    let dir = tempfile::tempdir().expect("tmp");
    for (name, extra) in [
        ("v2", vec!["--format", "2", "--channels", "2"]),
        ("v3", vec!["--format", "3", "--shard"]),
    ] {
        let (store, vals) = write_python_store(dir.path(), name, &extra);
        let s = zarr::scan(&store).expect("scan");
        assert_eq!(s.zarr_format, if name == "v2" { 2 } else { 3 });
        assert_eq!(
            s.ome_version.as_deref(),
            Some(if name == "v2" { "0.4" } else { "0.5" })
        );
        let v = load(&store, &level(0)).expect("level 0");
        assert_eq!(v.dims(), [27, 34, 21], "{name}");
        assert_eq!(v.data(), &VoxelData::U16(vals.clone()), "{name}: voxels");
        let p = v.placement();
        assert_eq!(p.unit, SpacingUnit::Millimetre);
        assert!(
            (p.spacing - DVec3::new(0.25e-3, 0.5e-3, 2e-3))
                .abs()
                .max_element()
                < 1e-15,
            "{name}: {}",
            p.spacing
        );
        assert!(
            (p.origin - DVec3::new(30e-3, 20e-3, 10e-3))
                .abs()
                .max_element()
                < 1e-15,
            "{name}: {}",
            p.origin
        );
        // Level 1: every other voxel (the script decimates, so it is exact).
        let l1 = load(&store, &level(1)).expect("level 1");
        assert_eq!(l1.dims(), [14, 17, 11], "{name}");
        let expect: Vec<u16> = (0..11)
            .flat_map(|z| (0..17).flat_map(move |y| (0..14).map(move |x| (z, y, x))))
            .map(|(z, y, x)| vals[2 * x + 27 * (2 * y + 34 * 2 * z)])
            .collect();
        assert_eq!(l1.data(), &VoxelData::U16(expect), "{name}: level 1");
        assert!((l1.spacing() - 2.0 * p.spacing).abs().max_element() < 1e-15);
        if name == "v2" {
            let c2 = load(
                &store,
                &LoadOptions {
                    channel: Some(2),
                    ..level(0)
                },
            )
            .expect("channel 2");
            let plus1: Vec<u16> = vals.iter().map(|v| v + 1).collect();
            assert_eq!(c2.data(), &VoxelData::U16(plus1), "channel 2");
            let e = load(
                &store,
                &LoadOptions {
                    channel: Some(3),
                    ..LoadOptions::default()
                },
            )
            .expect_err("channel 3 of 2");
            assert!(
                e.to_string().contains("--channel 3") && e.to_string().contains("2"),
                "{e}"
            );
        } else {
            let e = load(
                &store,
                &LoadOptions {
                    channel: Some(2),
                    ..LoadOptions::default()
                },
            )
            .expect_err("no channel axis");
            assert!(e.to_string().contains("no channel axis"), "{e}");
        }
    }
}

fn small_store(dir: &Path, name: &str) -> (PathBuf, Volume) {
    let v = io::load("phantom:marschner-lobb:40", &LoadOptions::default()).expect("phantom");
    let out = dir.join(format!("{name}.zarr"));
    zarr::write(
        &v,
        &out,
        &WriteOptions {
            chunk: 16,
            ..WriteOptions::default()
        },
    )
    .expect("write");
    (out, v)
}

fn edit_json(path: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let mut j = read_json(path);
    f(&mut j);
    std::fs::write(path, serde_json::to_vec(&j).expect("ser")).expect("write");
}

#[test]
fn broken_stores_are_clear_errors() {
    let dir = tempfile::tempdir().expect("tmp");
    let err = |p: &Path, opts: &LoadOptions| load(p, opts).expect_err("must fail").to_string();

    // A missing chunk: the region reads as the fill value (zero), the rest is intact.
    let (s, v) = small_store(dir.path(), "missing");
    std::fs::remove_file(s.join("0/c/1/1/1")).expect("chunk 1,1,1 exists");
    let got = load(&s, &level(0)).expect("a missing chunk is the fill value");
    let d = v.dims();
    for z in 0..d[2] {
        for y in 0..d[1] {
            for x in 0..d[0] {
                let i = v.index(x, y, z);
                let inside =
                    (16..32).contains(&x) && (16..32).contains(&y) && (16..32).contains(&z);
                let want = if inside { 0.0 } else { v.data().get_f64(i) };
                assert_eq!(got.data().get_f64(i), want, "voxel {x},{y},{z}");
            }
        }
    }

    // A truncated chunk.
    let (s, _) = small_store(dir.path(), "truncated");
    let chunk = s.join("0/c/1/1/1");
    let bytes = std::fs::read(&chunk).expect("chunk");
    std::fs::write(&chunk, &bytes[..bytes.len() / 2]).expect("truncate");
    let e = err(&s, &level(0));
    assert!(e.contains("level 0"), "{e}");

    // zarr.json that is not JSON; without OME metadata; with 2 spatial axes.
    let (s, _) = small_store(dir.path(), "garbage");
    std::fs::write(s.join("zarr.json"), b"{ not json").expect("write");
    let e = err(&s, &LoadOptions::default());
    assert!(e.contains("garbage.zarr"), "{e}");
    let (s, _) = small_store(dir.path(), "no-ome");
    edit_json(&s.join("zarr.json"), |j| {
        j["attributes"]
            .as_object_mut()
            .expect("attrs")
            .remove("ome");
    });
    let e = err(&s, &LoadOptions::default());
    assert!(e.contains("multiscale"), "{e}");
    let (s, _) = small_store(dir.path(), "2d");
    edit_json(&s.join("zarr.json"), |j| {
        j["attributes"]["ome"]["multiscales"][0]["axes"][0]["type"] = "channel".into();
        j["attributes"]["ome"]["multiscales"][0]["axes"][0]["name"] = "c".into();
    });
    let e = err(&s, &LoadOptions::default());
    assert!(e.contains("2 spatial axes"), "{e}");

    // An unsupported codec, named; an unsupported data type, named.
    let (s, _) = small_store(dir.path(), "codec");
    edit_json(&s.join("0/zarr.json"), |j| {
        j["codecs"][1]["name"] = "lzma-from-the-future".into();
    });
    let e = err(&s, &level(0));
    assert!(e.contains("lzma-from-the-future"), "{e}");
    let (s, _) = small_store(dir.path(), "dtype");
    edit_json(&s.join("0/zarr.json"), |j| {
        j["data_type"] = "float64".into();
        j["fill_value"] = 0.0.into();
    });
    let e = err(&s, &level(0));
    assert!(e.contains("float64"), "{e}");

    // Levels, time points and channels that are not there.
    let (s, _) = small_store(dir.path(), "flags");
    let e = err(&s, &level(9));
    assert!(e.contains("--level 9") && e.contains("levels"), "{e}");
    let e = err(
        &s,
        &LoadOptions {
            timepoint: Some(2),
            ..LoadOptions::default()
        },
    );
    assert!(e.contains("no time axis"), "{e}");

    // The writer never overwrites, and a failed write leaves nothing behind.
    let v = io::load("phantom:box:8", &LoadOptions::default()).expect("box");
    let e = zarr::write(&v, &s, &WriteOptions::default()).expect_err("exists");
    assert!(e.contains("already exists"), "{e}");
    let bad = dir.path().join("no-such-dir/out.zarr");
    assert!(zarr::write(&v, &bad, &WriteOptions::default()).is_err());
    assert!(!dir.path().join("no-such-dir").exists());
    let e = zarr::write(
        &v,
        &dir.path().join("chunk.zarr"),
        &WriteOptions {
            chunk: 8,
            ..WriteOptions::default()
        },
    )
    .expect_err("chunk 8");
    assert!(e.contains("chunk size 8"), "{e}");
}

/// Random byte mutations of the root and level metadata: every load returns (a volume or an
/// error), none panics, and both outcomes occur.
#[test]
fn mutated_metadata_never_panics() {
    let dir = tempfile::tempdir().expect("tmp");
    let (s, _) = small_store(dir.path(), "mutate");
    let files = [s.join("zarr.json"), s.join("0/zarr.json")];
    let originals: Vec<Vec<u8>> = files
        .iter()
        .map(|f| std::fs::read(f).expect("read"))
        .collect();
    let mut rng = Rng(11);
    let (mut ok, mut failed) = (0, 0);
    for round in 0..300 {
        let which = round % 2;
        let mut bytes = originals[which].clone();
        for _ in 0..1 + (rng.f() * 4.0) as usize {
            let i = (rng.f() * bytes.len() as f64) as usize % bytes.len();
            // Digits, quotes, brackets and letters reach the parsers more often than noise.
            let alphabet = b"0123456789-.e\"[]{},:abcxyz ";
            bytes[i] = alphabet[(rng.f() * alphabet.len() as f64) as usize % alphabet.len()];
        }
        std::fs::write(&files[which], &bytes).expect("write");
        match load(&s, &level(0)) {
            Ok(v) => {
                ok += 1;
                assert!(v.voxel_count() > 0);
            }
            Err(e) => {
                failed += 1;
                assert!(!e.to_string().is_empty());
            }
        }
        std::fs::write(&files[which], &originals[which]).expect("restore");
    }
    assert!(ok > 0 && failed > 0, "ok {ok}, failed {failed}");
}

/// The same stores over HTTP from 127.0.0.1 read as from disk (voxview's CT store, and
/// zarr-python's sharded v3 store, read through range requests); a server that drops the
/// connection or cuts a chunk short, a store that is not there, and https are clear errors.
#[test]
fn stores_over_http_read_as_from_disk_and_failures_are_errors() {
    let dir = tempfile::tempdir().expect("tmp");
    let ct = io::load(&data("cranium.nhdr"), &LoadOptions::default()).expect("ct");
    zarr::write(&ct, &dir.path().join("ct.zarr"), &WriteOptions::default()).expect("write");
    let (sharded, _) = write_python_store(dir.path(), "sharded", &["--format", "3", "--shard"]);
    let url = serve(dir.path().to_path_buf(), Serve::Files);
    for (name, local) in [
        ("ct.zarr", dir.path().join("ct.zarr")),
        ("sharded.zarr", sharded),
    ] {
        for l in 0..2 {
            let disk = load(&local, &level(l)).expect("disk");
            let remote = io::load(&format!("{url}/{name}"), &level(l)).expect("http");
            assert_eq!(remote.dims(), disk.dims(), "{name} {l}");
            assert!(
                remote.data() == disk.data(),
                "{name} level {l}: voxels differ over HTTP"
            );
            assert_same_placement(remote.placement(), disk.placement(), name);
            assert_eq!(remote.value_map(), disk.value_map());
        }
    }
    let e = io::load(&format!("{url}/absent.zarr"), &LoadOptions::default())
        .expect_err("absent")
        .to_string();
    assert!(e.contains("no Zarr store here"), "{e}");
    let e = io::load("https://127.0.0.1:1/x.zarr", &LoadOptions::default())
        .expect_err("https")
        .to_string();
    assert!(e.contains("https is not supported"), "{e}");

    for mode in [Serve::DropChunks, Serve::TruncateChunks] {
        let url = serve(dir.path().to_path_buf(), mode);
        let t0 = std::time::Instant::now();
        // The metadata reads; the voxels do not, and the error says where.
        let store = zarr::scan(Path::new(&format!("{url}/ct.zarr"))).expect("metadata");
        assert_eq!(store.levels.len(), 3);
        let e = io::load(&format!("{url}/ct.zarr"), &level(0))
            .expect_err("chunks fail")
            .to_string();
        assert!(e.contains("level 0") && e.contains("GET"), "{e}");
        assert!(t0.elapsed().as_secs() < 20, "took {:?}", t0.elapsed());
    }
}

/// A phantom written chunk by chunk (never whole in memory) is the same store as the sampled
/// phantom written from memory: every level's voxels, geometry and chunk ranges.
#[test]
fn phantoms_written_chunk_by_chunk_equal_the_sampled_volume() {
    let dir = tempfile::tempdir().expect("tmp");
    for (addr, dims) in [
        ("octaves:45x38x33:u16", [45, 38, 33]),
        ("marschner-lobb:40x40x17", [40, 40, 17]),
    ] {
        let spec = voxview::volume::phantom::parse_spec(addr).expect("spec");
        let opts = WriteOptions {
            chunk: 16,
            ..WriteOptions::default()
        };
        let streamed = dir.path().join(format!("{}-streamed.zarr", &addr[..6]));
        zarr::write_phantom(&spec, &format!("phantom:{addr}"), &streamed, &opts).expect("stream");
        let sampled = spec.sample(&format!("phantom:{addr}"));
        assert_eq!(sampled.dims(), dims);
        let from_memory = dir.path().join(format!("{}-memory.zarr", &addr[..6]));
        zarr::write(&sampled, &from_memory, &opts).expect("write");
        let (a, b) = (
            zarr::scan(&streamed).expect("scan"),
            zarr::scan(&from_memory).expect("scan"),
        );
        assert_eq!(a.levels.len(), b.levels.len());
        for l in 0..a.levels.len() {
            let (va, vb) = (
                load(&streamed, &level(l)).expect("a"),
                load(&from_memory, &level(l)).expect("b"),
            );
            assert!(va.data() == vb.data(), "{addr} level {l}: voxels differ");
            assert_same_placement(va.placement(), vb.placement(), addr);
            assert_eq!(va.value_map(), vb.value_map());
            let (ra, rb) = (
                zarr::chunk_ranges(&a, l)
                    .expect("ra")
                    .expect("present")
                    .ranges,
                zarr::chunk_ranges(&b, l)
                    .expect("rb")
                    .expect("present")
                    .ranges,
            );
            assert_eq!(ra, rb, "{addr} level {l}: chunk ranges");
        }
        assert!(load(&streamed, &level(0)).expect("l0").data() == sampled.data());
    }
}

/// Without `--level`, a store whose finest level is longer than 2048 a side (more than one 3D
/// texture takes) opens at the finest level that is not, and says so; `--level 0` still reads it.
#[test]
fn the_default_level_fits_one_texture() {
    let dir = tempfile::tempdir().expect("tmp");
    let spec =
        voxview::volume::phantom::parse_spec_up_to("gaussian:2100x6x5:u8", 4096).expect("spec");
    let out = dir.path().join("long.zarr");
    zarr::write_phantom(&spec, "long", &out, &WriteOptions::default()).expect("write");
    let got = load(&out, &LoadOptions::default()).expect("default");
    assert_eq!(got.dims(), [1050, 3, 3]);
    assert!(
        got.note()
            .is_some_and(|n| n.contains("level 1 of") && n.contains("2048 a side")),
        "{:?}",
        got.note()
    );
    assert_eq!(load(&out, &level(0)).expect("level 0").dims(), [2100, 6, 5]);
}

/// Bricks fetched in background threads are the level's voxels, resident memory never exceeds
/// the budget, the least recently used brick goes first, a brick that cannot be read fails with
/// its error (and stays failed), and a budget below one brick is refused.
#[test]
fn bricks_arrive_lazily_within_the_memory_budget() {
    use voxview::volume::io::zarr::bricks::{BrickCache, BrickKey};
    let dir = tempfile::tempdir().expect("tmp");
    let (s, v) = small_store(dir.path(), "bricks");
    let full = 16 * 16 * 16 * 4u64;
    let cache = BrickCache::open(zarr::scan(&s).expect("scan"), 3 * full, 2).expect("open");
    assert!(BrickCache::open(zarr::scan(&s).expect("scan"), full - 1, 1).is_err());
    let t = Duration::from_secs(20);
    let [gz, gy, gx] = cache.grid(0);
    assert_eq!([gz, gy, gx], [3, 3, 3]);
    for cz in 0..gz {
        for cy in 0..gy {
            for cx in 0..gx {
                let key = BrickKey {
                    level: 0,
                    chunk: [cz, cy, cx],
                };
                let b = cache.wait(key, t).expect("brick");
                let [ox, oy, oz] = b.origin;
                assert_eq!([ox, oy, oz], [cx, cy, cz].map(|c| c as usize * 16));
                let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                for z in 0..b.dims[2] {
                    for y in 0..b.dims[1] {
                        for x in 0..b.dims[0] {
                            let got = b.data.get_f64(x + b.dims[0] * (y + b.dims[1] * z));
                            let want = v.data().get_f64(v.index(ox + x, oy + y, oz + z));
                            assert_eq!(got, want, "brick {key:?} voxel {x},{y},{z}");
                            lo = lo.min(want);
                            hi = hi.max(want);
                        }
                    }
                }
                assert_eq!(cache.chunk_range(key), Some([lo, hi]), "{key:?}");
                let (now, high) = cache.resident_bytes();
                assert!(
                    now <= cache.budget() && high <= cache.budget(),
                    "{now} {high}"
                );
            }
        }
    }
    // Least recently used first out: A, B, C resident (the budget), A used again, D evicts B.
    let key = |c: [u64; 3]| BrickKey { level: 0, chunk: c };
    let (a, b, c, d) = (
        key([0, 0, 0]),
        key([0, 0, 1]),
        key([0, 1, 0]),
        key([1, 0, 0]),
    );
    for k in [a, b, c] {
        cache.wait(k, t).expect("brick");
    }
    assert!(cache.get(a).is_some());
    cache.wait(d, t).expect("brick");
    assert!(cache.get(b).is_none(), "B should have been evicted");
    for k in [a, c, d] {
        assert!(
            matches!(cache.get(k), Some(Ok(_))),
            "{k:?} should be resident"
        );
    }
    // Coarser levels come from the same cache.
    let l1 = load(&s, &level(1)).expect("level 1");
    let b1 = cache
        .wait(
            BrickKey {
                level: 1,
                chunk: [0, 0, 0],
            },
            t,
        )
        .expect("level 1 brick");
    assert_eq!(b1.data.get_f64(0), l1.data().get_f64(0));

    // A truncated chunk: an error naming the brick, every time, without a new fetch.
    let chunk = s.join("0/c/2/2/2");
    let bytes = std::fs::read(&chunk).expect("chunk");
    std::fs::write(&chunk, &bytes[..bytes.len() / 3]).expect("truncate");
    let broken = BrickCache::open(zarr::scan(&s).expect("scan"), 3 * full, 1).expect("open");
    let k = key([2, 2, 2]);
    let e = broken.wait(k, t).expect_err("truncated");
    assert!(e.contains("brick [2, 2, 2]"), "{e}");
    assert_eq!(broken.get(k).map(|r| r.is_err()), Some(true));
}
