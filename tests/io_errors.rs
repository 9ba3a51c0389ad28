//! Bad input: every case gets an error that names the file and what is wrong; nothing panics and
//! nothing large is allocated before the header has been checked.

mod common;

use std::fs;
use std::path::{Path, PathBuf};

use voxview::volume::io::{self, DiskType, Endian, ErrorKind, LoadError, LoadOptions, RawSpec};
use voxview::volume::phantom;

fn load(path: &Path) -> Result<voxview::volume::Volume, LoadError> {
    io::load_path(path, &LoadOptions::default())
}

/// Load, expect an error, check it names the file and contains `words`; return it.
fn expect_err(path: &Path, words: &[&str]) -> LoadError {
    let err = match load(path) {
        Ok(_) => panic!("{} loaded but should not", path.display()),
        Err(e) => e,
    };
    let msg = err.to_string();
    let name = path.file_name().expect("name").to_string_lossy();
    assert!(
        msg.contains(&*name),
        "message does not name the file: {msg}"
    );
    for w in words {
        assert!(msg.contains(w), "message lacks '{w}': {msg}");
    }
    err
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    fs::write(&p, bytes).expect("write");
    p
}

fn nrrd(header: &str, payload: &[u8]) -> Vec<u8> {
    let mut b = header.as_bytes().to_vec();
    b.extend_from_slice(b"\n");
    b.extend_from_slice(payload);
    b
}

#[test]
fn missing_file() {
    let e = expect_err(Path::new("/nonexistent/scan.nrrd"), &["not found"]);
    assert!(matches!(e.kind, ErrorKind::Io(_)));
}

#[test]
fn unknown_format() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = write(dir.path(), "mystery.xyz", b"hello world, not a volume");
    let e = expect_err(&p, &["unknown format"]);
    assert!(matches!(e.kind, ErrorKind::UnknownFormat(_)));
    let p = write(dir.path(), "plain.raw", &[0u8; 8]);
    expect_err(&p, &["--dims"]);
}

#[test]
fn truncated_data() {
    let dir = tempfile::tempdir().expect("tempdir");
    let h = "NRRD0004\ntype: uint16\ndimension: 3\nsizes: 4 4 4\nendian: little\nencoding: raw\n";
    let p = write(dir.path(), "short.nrrd", &nrrd(h, &[0u8; 100]));
    let e = expect_err(&p, &["truncated", "128", "100"]);
    assert!(matches!(
        e.kind,
        ErrorKind::Truncated {
            expected: 128,
            found: 100
        }
    ));
    // The same in gzip: the stream holds fewer bytes than the header needs.
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut gz, &[0u8; 50]).expect("gz");
    let payload = gz.finish().expect("gz");
    let h = h.replace("encoding: raw", "encoding: gzip");
    let p = write(dir.path(), "short-gz.nrrd", &nrrd(&h, &payload));
    let e = expect_err(&p, &["truncated"]);
    assert!(matches!(
        e.kind,
        ErrorKind::Truncated {
            expected: 128,
            found: 50
        }
    ));
    // NIfTI with its data cut off.
    let v = phantom::from_spec("box:6").expect("phantom");
    let full = dir.path().join("full.nii");
    io::nifti::save(&v, &full).expect("save");
    let bytes = fs::read(&full).expect("read");
    let p = write(dir.path(), "cut.nii", &bytes[..bytes.len() - 10]);
    expect_err(&p, &["truncated"]);
    // A header cut inside its fixed part.
    let p = write(dir.path(), "hdr.nii", &bytes[..200]);
    expect_err(&p, &["shorter than"]);
}

#[test]
fn raw_dimensions_that_disagree_with_the_file_size() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = write(dir.path(), "vol.raw", &[0u8; 1000]);
    let spec = |dims| RawSpec {
        dims,
        ty: DiskType::U16,
        endian: Endian::Little,
        spacing: None,
        header_bytes: 0,
    };
    let opts = |dims| LoadOptions {
        raw: Some(spec(dims)),
        ..LoadOptions::default()
    };
    let e = io::load_path(&p, &opts([10, 10, 10])).expect_err("too small");
    assert!(
        matches!(
            e.kind,
            ErrorKind::Truncated {
                expected: 2000,
                found: 1000
            }
        ),
        "{e}"
    );
    let e = io::load_path(&p, &opts([10, 10, 4])).expect_err("too large");
    assert!(
        matches!(e.kind, ErrorKind::TrailingData { expected: 800 }),
        "{e}"
    );
    assert!(e.to_string().contains("vol.raw"));
    assert!(io::load_path(&p, &opts([10, 10, 5])).is_ok());
}

#[test]
fn zero_and_absurd_dimensions_are_refused_before_allocating() {
    let dir = tempfile::tempdir().expect("tempdir");
    let h0 = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 0 4\nencoding: raw\n";
    let p = write(dir.path(), "zero.nrrd", &nrrd(h0, &[]));
    let e = expect_err(&p, &["bad dimensions"]);
    assert!(matches!(e.kind, ErrorKind::BadDimensions(_)));
    let h = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 100000 4\nencoding: raw\n";
    let p = write(dir.path(), "huge-axis.nrrd", &nrrd(h, &[0; 16]));
    expect_err(&p, &["100000", "maximum"]);
    // 16000³ float voxels = 16 TB: refused by the memory limit, from a 100-byte file.
    let h = "NRRD0004\ntype: float\ndimension: 3\nsizes: 16000 16000 16000\nendian: little\nencoding: gzip\n";
    let p = write(dir.path(), "huge.nrrd", &nrrd(h, &[0x1f, 0x8b, 8, 0]));
    let e = expect_err(&p, &["limit", "refused before allocating"]);
    assert!(matches!(e.kind, ErrorKind::TooLarge { .. }));
    // NIfTI with a negative dimension.
    let v = phantom::from_spec("box:4").expect("phantom");
    let ok = dir.path().join("ok.nii");
    io::nifti::save(&v, &ok).expect("save");
    let mut b = fs::read(&ok).expect("read");
    b[44..46].copy_from_slice(&(-3i16).to_le_bytes());
    let p = write(dir.path(), "neg.nii", &b);
    expect_err(&p, &["dim[2] = -3"]);
    // A stated limit smaller than the volume.
    let e = io::load_path(
        &ok,
        &LoadOptions {
            max_bytes: 100,
            ..LoadOptions::default()
        },
    )
    .expect_err("over limit");
    assert!(
        matches!(e.kind, ErrorKind::TooLarge { limit: 100, .. }),
        "{e}"
    );
}

#[test]
fn unknown_voxel_types() {
    let dir = tempfile::tempdir().expect("tempdir");
    let h = "NRRD0004\ntype: complex\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n";
    let p = write(dir.path(), "complex.nrrd", &nrrd(h, &[0; 64]));
    let e = expect_err(&p, &["unsupported voxel type", "complex", "line 2"]);
    assert!(matches!(e.kind, ErrorKind::UnsupportedType(_)));
    let mhd = "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_LONG_LONG\nElementDataFile = LOCAL\n";
    let p = write(dir.path(), "ll.mha", mhd.as_bytes());
    expect_err(&p, &["unsupported voxel type", "MET_LONG_LONG"]);
    let v = phantom::from_spec("box:4").expect("phantom");
    let ok = dir.path().join("ok.nii");
    io::nifti::save(&v, &ok).expect("save");
    let mut b = fs::read(&ok).expect("read");
    b[70..72].copy_from_slice(&32i16.to_le_bytes());
    b[72..74].copy_from_slice(&64i16.to_le_bytes());
    let p = write(dir.path(), "cplx.nii", &b);
    expect_err(&p, &["complex64"]);
    let dat = "ObjectFileName: x.raw\nResolution: 2 2 2\nFormat: RGBA\n";
    let p = write(dir.path(), "rgba.dat", dat.as_bytes());
    expect_err(&p, &["RGBA"]);
}

#[test]
fn malformed_and_contradictory_headers() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "bad-sizes.nrrd",
            "NRRD0004\ntype: uint8\ndimension: 3\nsizes: a b c\nencoding: raw\n",
            &["line 4", "sizes"],
        ),
        (
            "count.nrrd",
            "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2\nencoding: raw\n",
            &["sizes", "2 sizes for dimension 3"],
        ),
        (
            "both.nrrd",
            "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\nspacings: 1 1 1\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n",
            &["contradicts"],
        ),
        (
            "noendian.nrrd",
            "NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n",
            &["endian", "missing"],
        ),
        (
            "negspace.nrrd",
            "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\nspacings: 1 -2 1\n",
            &["spacings", "positive"],
        ),
        (
            "magic.nrrd",
            "NRRX0004\ntype: uint8\n",
            &["line 1", "magic"],
        ),
        (
            "bz.nrrd",
            "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: bzip2\n",
            &["unsupported", "bzip2"],
        ),
    ];
    for (name, header, words) in cases {
        let p = write(dir.path(), name, &nrrd(header, &[0u8; 8]));
        expect_err(&p, words);
    }
    let mhd: &[(&str, &str, &[&str])] = &[
        (
            "nodims.mha",
            "ObjectType = Image\nNDims = 3\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n",
            &["DimSize", "missing"],
        ),
        (
            "spacing.mha",
            "NDims = 3\nDimSize = 2 2 2\nElementSpacing = 1 1\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n",
            &["ElementSpacing", "2 values"],
        ),
        (
            "msb.mha",
            "NDims = 3\nDimSize = 2 2 2\nElementByteOrderMSB = Maybe\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n",
            &["line 3", "True or False"],
        ),
        (
            "nofile.mha",
            "NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\n",
            &["ElementDataFile", "missing"],
        ),
    ];
    for (name, header, words) in mhd {
        let mut b = header.as_bytes().to_vec();
        if header.contains("LOCAL") {
            b.extend_from_slice(&[0u8; 8]);
        }
        let p = write(dir.path(), name, &b);
        expect_err(&p, words);
    }
    // QVIS: missing fields, and an object file that is not there.
    let p = write(
        dir.path(),
        "nores.dat",
        b"ObjectFileName: a.raw\nFormat: UCHAR\n",
    );
    expect_err(&p, &["Resolution", "missing"]);
    let p = write(
        dir.path(),
        "gone.dat",
        b"ObjectFileName: gone.raw\nResolution: 2 2 2\nFormat: UCHAR\n",
    );
    let e = load(&p).expect_err("missing object file");
    assert!(
        e.to_string().contains("gone.raw") && e.to_string().contains("not found"),
        "{e}"
    );
    // VolPack: dimensions that do not multiply to the stored voxel count.
    let v = phantom::from_spec("box:4:u8").expect("phantom");
    let ok = dir.path().join("ok.den");
    io::den::save(&v, &ok).expect("save");
    let mut b = fs::read(&ok).expect("read");
    b[50..52].copy_from_slice(&5i16.to_le_bytes());
    let p = write(dir.path(), "bad.den", &b);
    expect_err(&p, &["map_len", "do not multiply"]);
    // NIfTI: bitpix that contradicts the datatype.
    let v = phantom::from_spec("box:4").expect("phantom");
    let ok = dir.path().join("ok.nii");
    io::nifti::save(&v, &ok).expect("save");
    let mut b = fs::read(&ok).expect("read");
    b[72..74].copy_from_slice(&8i16.to_le_bytes());
    let p = write(dir.path(), "bitpix.nii", &b);
    expect_err(&p, &["bitpix", "contradicts"]);
    // A gzip-attached NRRD followed by more data than its header says.
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut gz, &[0u8; 9]).expect("gz");
    let payload = gz.finish().expect("gz");
    let h = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: gzip\n";
    let p = write(dir.path(), "long.nrrd", &nrrd(h, &payload));
    expect_err(&p, &["longer than the 8 bytes"]);
}

#[test]
fn corrupt_gzip() {
    let dir = tempfile::tempdir().expect("tempdir");
    let v = phantom::from_spec("marschner-lobb:16").expect("phantom");
    for name in ["c.nii.gz", "c.nrrd"] {
        let ok = dir.path().join(format!("ok-{name}"));
        if name.ends_with(".gz") {
            io::nifti::save(&v, &ok)
        } else {
            io::nrrd::save(&v, &ok, true)
        }
        .expect("save");
        let mut b = fs::read(&ok).expect("read");
        let mid = b.len() / 2;
        for x in &mut b[mid..mid + 64] {
            *x ^= 0x5a;
        }
        let p = write(dir.path(), name, &b);
        let e = expect_err(&p, &["corrupt"]);
        assert!(matches!(e.kind, ErrorKind::Decompress(_)), "{name}: {e}");
    }
}

#[test]
fn nan_and_inf_are_loaded_counted_and_excluded_from_the_range() {
    let dir = tempfile::tempdir().expect("tempdir");
    let vals = [
        1.5f32,
        f32::NAN,
        -2.0,
        f32::INFINITY,
        7.25,
        f32::NEG_INFINITY,
        0.0,
        3.0,
    ];
    let payload: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    let h = "NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: raw\n";
    let p = write(dir.path(), "nan.nrrd", &nrrd(h, &payload));
    let v = load(&p).expect("loads");
    assert_eq!(v.voxel_count(), 8);
    assert_eq!(v.non_finite_count(), 3);
    assert_eq!(v.range(), [-2.0, 7.25]);
    assert_eq!(v.histogram().total(), 5);
    assert_eq!(v.histogram().counts().iter().sum::<u64>(), 5);
}

/// A small deterministic generator for the mutation test.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        self.0 >> 33
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Mutated headers of every format (byte flips, digit changes, truncation) load or fail with an
/// error; none panics, and the memory limit keeps every attempt small.
#[test]
fn mutated_headers_never_panic() {
    let dir = tempfile::tempdir().expect("tempdir");
    let v8 = phantom::from_spec("sphere:6:u8").expect("phantom");
    let v16 = phantom::from_spec("gaussian:6:u16").expect("phantom");
    let vf = phantom::from_spec("marschner-lobb:6").expect("phantom");
    let mut seeds: Vec<(String, Vec<u8>)> = Vec::new();
    let mut add = |name: &str, save: &dyn Fn(&Path)| {
        let p = dir.path().join(name);
        save(&p);
        seeds.push((name.to_string(), fs::read(&p).expect("read")));
    };
    add("s.nrrd", &|p| io::nrrd::save(&vf, p, false).expect("save"));
    add("g.nrrd", &|p| io::nrrd::save(&v16, p, true).expect("save"));
    add("s.mha", &|p| {
        io::metaimage::save(&v16, p, false).expect("save")
    });
    add("z.mha", &|p| {
        io::metaimage::save(&vf, p, true).expect("save")
    });
    add("s.nii", &|p| io::nifti::save(&v16, p).expect("save"));
    add("s.nii.gz", &|p| io::nifti::save(&vf, p).expect("save"));
    add("s.den", &|p| io::den::save(&v8, p).expect("save"));
    // NIfTI-2, a 4D file and a .hdr/.img pair, as nibabel writes them.
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/nifti");
    for name in ["n2.nii", "n2-4d.nii", "pair1.hdr", "pair2.hdr"] {
        seeds.push((
            name.to_string(),
            fs::read(fixtures.join(name)).expect("fixture"),
        ));
    }
    for img in ["pair1.img", "pair2.img"] {
        fs::copy(fixtures.join(img), dir.path().join(format!("m-{img}"))).expect("copy");
    }
    let opts = LoadOptions {
        max_bytes: 1 << 20,
        ..LoadOptions::default()
    };
    let mut rng = Rng(7);
    let mut failures = 0;
    let mut loads = 0;
    for (name, seed) in &seeds {
        // Mutate within the header region (the first ~400 bytes) where the parsers work.
        // (NIfTI-2's header is 540 bytes.)
        let span = seed
            .len()
            .min(if name.starts_with("n2") { 560 } else { 400 });
        for _ in 0..300 {
            let mut b = seed.clone();
            match rng.below(4) {
                0 => {
                    let i = rng.below(span);
                    b[i] ^= 1 << rng.below(8);
                }
                1 => {
                    let i = rng.below(span);
                    b[i] = b"0123456789-. \n:="[rng.below(16)];
                }
                2 => b.truncate(rng.below(span)),
                _ => {
                    let i = rng.below(span);
                    b[i] = rng.next() as u8;
                }
            }
            let p = dir.path().join(format!("m-{name}"));
            fs::write(&p, &b).expect("write");
            match io::load_path(&p, &opts) {
                Ok(_) => loads += 1,
                Err(e) => {
                    failures += 1;
                    assert!(!e.to_string().is_empty());
                }
            }
        }
    }
    // Both outcomes occur: the mutations reach the parsers rather than all failing early.
    assert!(
        failures > 100 && loads > 100,
        "{failures} errors, {loads} loads"
    );
}

/// A load reports how far it is and stops when cancelled: the raw CT (.nhdr), the gzipped MRI
/// (.nii.gz), the CT as a DICOM series and an OME-Zarr store each end at 100 % when left alone,
/// and with an error that says "loading cancelled" (and no volume) when cancelled before they
/// read anything.
#[test]
fn a_load_reports_its_progress_and_a_cancelled_one_stops_with_a_clear_error() {
    use std::sync::Arc;
    use voxview::volume::io::LoadProgress;
    use voxview::volume::io::dicom_export::{Export, write_series};
    let data = common::data_dir();
    let dir = tempfile::tempdir().expect("tempdir");
    let ct = io::load_path(&data.join("cranium.nhdr"), &LoadOptions::default()).expect("ct");
    let series = dir.path().join("series");
    write_series(&ct, &series, &Export::default()).expect("dicom");
    let store = dir.path().join("ml.zarr");
    let ml = io::load("phantom:marschner-lobb:40", &LoadOptions::default()).expect("phantom");
    io::zarr::write(
        &ml,
        &store,
        &io::zarr::WriteOptions {
            chunk: 16,
            ..io::zarr::WriteOptions::default()
        },
    )
    .expect("zarr");
    for source in [
        data.join("cranium.nhdr"),
        data.join("ch2.nii.gz"),
        series,
        store,
    ] {
        let with = |p: &Arc<LoadProgress>| LoadOptions {
            progress: Some(p.clone()),
            ..LoadOptions::default()
        };
        let p = Arc::new(LoadProgress::default());
        assert_eq!(p.fraction(), None, "nothing known before the load");
        io::load(&source.to_string_lossy(), &with(&p)).expect("load");
        assert_eq!(p.fraction(), Some(1.0), "{}", source.display());
        let p = Arc::new(LoadProgress::default());
        p.cancel();
        let e = io::load(&source.to_string_lossy(), &with(&p)).expect_err("cancelled");
        assert!(
            matches!(e.kind, ErrorKind::Cancelled),
            "{}: {e}",
            source.display()
        );
        assert!(e.to_string().contains("loading cancelled"), "{e}");
    }
}
