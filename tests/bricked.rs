//! Bricked multi-resolution ray casting (`voxview::gpu::bricked`): with every brick resident it
//! is the unbricked image of the same volume (the CT and Colin27 converted to OME-Zarr, TF, iso
//! layers, shading); under a budget that forces eviction it still completes; the image refines
//! from the coarsest level, which is that level's own rendering; a volume wider than a texture
//! and larger than the budget renders like the f64 reference; over HTTP it is the same image;
//! unreadable chunks and servers are reported and drawn around, never a panic or a hang.

mod common;

use std::path::{Path, PathBuf};
use std::time::Duration;

use common::http::{Serve, serve};
use common::{ctx, lsb, preset_cases, reference};
use voxview::camera::OrbitCamera;
use voxview::gpu::bricked::{BrickedOptions, BrickedScene};
use voxview::gpu::image::GpuImage;
use voxview::gpu::scene::{RenderRequest, VolumeScene};
use voxview::method::Method;
use voxview::render::{Crop, Gradients, RenderSettings};
use voxview::volume::Volume;
use voxview::volume::io::zarr::{self, WriteOptions};

const SIZE: (u32, u32) = (128, 128);
const WAIT: Duration = Duration::from_secs(120);

fn write_store(dir: &Path, name: &str, v: &Volume, chunk: u32) -> PathBuf {
    let out = dir.join(format!("{name}.zarr"));
    zarr::write(
        v,
        &out,
        &WriteOptions {
            chunk,
            ..WriteOptions::default()
        },
    )
    .expect("write the store");
    out
}

fn open(store: &str, opts: BrickedOptions) -> BrickedScene {
    let s = zarr::scan(Path::new(store)).expect("scan the store");
    BrickedScene::open(ctx(), s, opts).expect("open the bricked scene")
}

fn request(settings: &RenderSettings, cam: &OrbitCamera) -> RenderRequest {
    RenderRequest::new(Method::Raycast, settings.clone(), *cam, SIZE)
}

/// The unbricked image with the gradients a pool takes (central differences at each sample).
fn unbricked(v: &Volume, settings: &RenderSettings, cam: &OrbitCamera) -> GpuImage {
    let mut s = settings.clone();
    s.shading.gradients = Gradients::OnTheFly;
    VolumeScene::new(ctx(), v)
        .expect("upload")
        .render_image(&request(&s, cam))
        .expect("render")
}

/// Stream until the view settles; the image.
fn settle(scene: &mut BrickedScene, req: &RenderRequest, what: &str) -> GpuImage {
    let (img, settled) = scene
        .render_complete(req, Duration::from_millis(2), WAIT)
        .expect("render");
    assert!(
        settled,
        "{what}: not settled in {WAIT:?}: {:?}",
        scene.stats
    );
    img
}

/// RMSE and max difference in 8-bit steps.
fn diff(a: &GpuImage, b: &GpuImage) -> (f64, f64) {
    let a: Vec<[f64; 4]> = a.pixels.iter().map(|p| p.map(f64::from)).collect();
    lsb(&a, &b.pixels)
}

fn lit(img: &GpuImage) -> usize {
    img.pixels.iter().filter(|p| p[3] > 0.05).count()
}

/// With every brick of the view resident at the finest level, bricked ray casting is the
/// unbricked image: the CT (i16, 64³ chunks, three levels) with its bone TF and its two iso
/// layers, Colin27 (RAS, flipped axes) with its shaded iso layers, Colin27 with a histogram TF;
/// and the CT in 16³ bricks, a fifth of them empty under the bone TF.
#[test]
fn every_brick_resident_is_the_unbricked_image() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut cases = preset_cases(&[
        "cranium/ct-bone.toml",
        "cranium/two-iso-surfaces.toml",
        "ch2/mri-head.toml",
    ]);
    cases.extend(
        common::tf_cases()
            .into_iter()
            .filter(|c| c.3 == "ch2/mri-head.toml")
            .map(|(v, s, c, _)| (v, s, c, "ch2/mri-head.toml with a histogram TF")),
    );
    let mut stores: Vec<(String, String)> = Vec::new();
    for (v, settings, cam, name) in &cases {
        let store = match stores.iter().find(|(n, _)| *n == v.name) {
            Some((_, s)) => s.clone(),
            None => {
                let s = write_store(dir.path(), &format!("s{}", stores.len()), v, 64);
                let s = s.to_string_lossy().into_owned();
                stores.push((v.name.clone(), s.clone()));
                s
            }
        };
        let opts = BrickedOptions {
            lod_pixels: 0.0,
            ..BrickedOptions::default()
        };
        let mut scene = open(&store, opts);
        let img = settle(&mut scene, &request(settings, cam), name);
        let st = &scene.stats;
        assert!(
            st.complete() && st.evictions == 0 && st.failed == 0,
            "{name}: {st:?}"
        );
        assert!(st.gpu_high_water <= opts.gpu_budget, "{name}: {st:?}");
        let truth = unbricked(v, settings, cam);
        let (rmse, max) = diff(&truth, &img);
        eprintln!(
            "{name}: RMSE {rmse:.4} LSB, max {max:.1} ({} bricks, {} empty, {} lit pixels)",
            st.wanted,
            st.empty,
            lit(&truth)
        );
        assert!(lit(&truth) > 1000, "{name}: {} lit pixels", lit(&truth));
        assert!(
            rmse <= 0.5,
            "{name}: RMSE {rmse} LSB against the unbricked image"
        );
    }
    // 16³ bricks of the CT: a fifth are empty under the bone TF (their 3×3×3 neighbourhood
    // holds no bone), never read, leapt over by the rays, and the image is the same.
    let (v, settings, cam, _) = &cases[0];
    let store = write_store(dir.path(), "ct16", v, 16);
    let mut scene = open(
        &store.to_string_lossy(),
        BrickedOptions {
            lod_pixels: 0.0,
            ..BrickedOptions::default()
        },
    );
    let img = settle(&mut scene, &request(settings, cam), "CT, 16³ bricks");
    let st = &scene.stats;
    let total: usize = scene.grid.levels.iter().map(|l| l.count()).sum();
    let (rmse, max) = diff(&unbricked(v, settings, cam), &img);
    eprintln!(
        "CT bone, 16³ bricks: {} of {total} empty, {} uploaded; RMSE {rmse:.4} LSB, max {max:.1}",
        st.empty, st.uploads
    );
    assert!(st.complete(), "{st:?}");
    assert!(
        st.empty * 10 > total,
        "{} of {total} bricks empty",
        st.empty
    );
    assert!(
        st.uploads as usize + st.empty <= total,
        "an empty brick was uploaded: {st:?}"
    );
    assert!(rmse <= 0.5, "16³ bricks: RMSE {rmse} LSB");
    // The ray caster leaps over the empty bricks; without leaping, the same image.
    let mut all = request(settings, cam);
    all.options.skip = false;
    let (rmse, max) = diff(
        &img,
        &settle(&mut scene, &all, "CT, 16³ bricks, no skipping"),
    );
    assert!(
        rmse == 0.0 && max == 0.0,
        "skipping changed the image: {rmse} LSB, max {max}"
    );
}

/// A pool of 20 slots, less than the CT's 37 bricks: each half of the head (a crop; 19 bricks of
/// the three levels) is drawn at full detail after the other half's bricks are evicted, and
/// equals its unbricked image each time, also on the way back.
#[test]
fn a_budget_that_forces_eviction_still_completes() {
    let dir = tempfile::tempdir().expect("tmp");
    let (v, mut settings, cam, _) = preset_cases(&["cranium/ct-bone.toml"]).remove(0);
    let store = write_store(dir.path(), "ct", &v, 64);
    let store = store.to_string_lossy().into_owned();
    let probe = open(&store, BrickedOptions::default());
    let opts = BrickedOptions {
        gpu_budget: 20 * probe.slot_bytes() + (64 << 10),
        lod_pixels: 0.0,
        ..BrickedOptions::default()
    };
    drop(probe);
    let mut scene = open(&store, opts);
    assert_eq!(scene.capacity(), 20);
    let halves = [
        Crop {
            lo: [0.0, 0.0, 0.0],
            hi: [0.49, 1.0, 1.0],
        },
        Crop {
            lo: [0.51, 0.0, 0.0],
            hi: [1.0, 1.0, 1.0],
        },
    ];
    let mut evictions = Vec::new();
    for (k, crop) in [halves[0], halves[1], halves[0]].into_iter().enumerate() {
        settings.crop = crop;
        let img = settle(&mut scene, &request(&settings, &cam), "half");
        let st = scene.stats.clone();
        assert!(st.complete(), "view {k}: {st:?}");
        assert!(
            st.gpu_high_water <= opts.gpu_budget,
            "view {k}: {} bytes over the budget {}",
            st.gpu_high_water,
            opts.gpu_budget
        );
        let (rmse, max) = diff(&unbricked(&v, &settings, &cam), &img);
        eprintln!(
            "view {k}: {} bricks wanted, {} evictions so far, RMSE {rmse:.4} LSB, max {max:.1}",
            st.wanted, st.evictions
        );
        assert!(rmse <= 0.5, "view {k}: RMSE {rmse} LSB");
        evictions.push(st.evictions);
    }
    assert!(
        evictions[0] == 0 && evictions[1] > 0 && evictions[2] > evictions[1],
        "evictions after each view: {evictions:?}"
    );
}

/// A level loaded whole, ray cast in the finest level's box (the same world step, opacity
/// correction and gradient reach as the pool, whose voxel is the finest level's).
fn level_image(
    level: &Volume,
    finest: &Volume,
    settings: &RenderSettings,
    cam: &OrbitCamera,
) -> GpuImage {
    use voxview::gpu::classify::Classifier;
    use voxview::gpu::occupancy::Occupancy;
    use voxview::gpu::raycast::Raycaster;
    use voxview::gpu::renderer::{Frame, MethodRenderer};
    let ctx = ctx();
    let mut s = settings.clone();
    s.shading.gradients = Gradients::OnTheFly;
    let scene = VolumeScene::new(ctx, level).expect("upload");
    let geometry = voxview::render::BoxGeometry::of(finest);
    let classifier = Classifier::new(ctx);
    let class = classifier.table(ctx, &s, &scene.texture, finest.range(), &geometry, 2);
    let frame = Frame {
        ctx,
        volume: &scene.texture,
        geometry: &geometry,
        range: finest.range(),
        camera: cam,
        settings: &s,
        size: SIZE,
        class: &class,
        occupancy: &Occupancy::none(ctx),
        gradients: &voxview::gpu::gradients::placeholder(ctx),
        gradient_values: false,
        options: &voxview::method::MethodOptions {
            skip: false,
            ..voxview::method::MethodOptions::default()
        },
        bricks: None,
        transient: false,
    };
    let tex = Raycaster::new(ctx, &classifier.layout).render(&frame);
    GpuImage::read(ctx, &tex, SIZE)
}

/// One brick uploaded a frame: the first image is the coarsest level alone, and it is that
/// level's own rendering in the same box; later frames refine it to the finest image.
#[test]
fn the_image_refines_from_the_coarsest_level() {
    let dir = tempfile::tempdir().expect("tmp");
    let (v, settings, cam, _) = preset_cases(&["cranium/ct-bone.toml"]).remove(0);
    let path = write_store(dir.path(), "ct", &v, 64);
    let store = path.to_string_lossy().into_owned();
    let mut scene = open(
        &store,
        BrickedOptions {
            upload_per_frame: 1,
            lod_pixels: 0.0,
            ..BrickedOptions::default()
        },
    );
    let req = request(&settings, &cam);
    let t0 = std::time::Instant::now();
    let (mut frames, mut first) = (0, None);
    let last = loop {
        let (tex, size) = scene.render(&req).expect("render");
        frames += 1;
        let img = GpuImage::read(ctx(), &tex, size);
        if first.is_none() && scene.stats.coarse_complete {
            assert_eq!(scene.stats.resident, 1, "{:?}", scene.stats);
            first = Some(img.clone());
        }
        if scene.stats.settled() {
            break img;
        }
        assert!(t0.elapsed() < WAIT, "not settled: {:?}", scene.stats);
        std::thread::sleep(Duration::from_millis(2));
    };
    let first = first.expect("a coarse image");
    let wanted = scene.stats.wanted;
    assert!(frames > wanted, "{frames} frames for {wanted} bricks");

    let coarsest = scene.grid.levels.len() - 1;
    let lv = zarr::load_level(
        &zarr::scan(&path).expect("scan"),
        coarsest,
        &voxview::volume::io::LoadOptions::default(),
    )
    .expect("the coarsest level");
    let (coarse_rmse, coarse_max) = diff(&level_image(&lv, &v, &settings, &cam), &first);
    let (fine_rmse, _) = diff(&unbricked(&v, &settings, &cam), &last);
    let (refined, _) = diff(&first, &last);
    eprintln!(
        "{frames} frames; first image against level {coarsest} alone: RMSE {coarse_rmse:.4} LSB (max {coarse_max:.1}); last against the finest: {fine_rmse:.4}; first against last {refined:.2}"
    );
    assert!(coarse_rmse <= 0.5, "coarse image: RMSE {coarse_rmse} LSB");
    assert!(fine_rmse <= 0.5, "refined image: RMSE {fine_rmse} LSB");
    assert!(refined > 2.0, "the levels differ by only {refined} LSB");
}

/// A phantom 2304 voxels along x (over the 2048 a texture holds) in a store, rendered at the
/// finest level through a thin crop with GPU and CPU budgets of a half and three quarters of the
/// finest level: within them, and like the f64 reference of the whole volume. The whole volume, over the budget,
/// settles within both budgets.
#[test]
fn a_volume_wider_than_a_texture_renders_within_its_budgets() {
    let dir = tempfile::tempdir().expect("tmp");
    let addr = "octaves:2304x40x36:u16";
    let spec = voxview::volume::phantom::parse_spec_up_to(addr, 4096).expect("spec");
    let path = dir.path().join("wide.zarr");
    zarr::write_phantom(
        &spec,
        "wide",
        &path,
        &WriteOptions {
            chunk: 32,
            ..WriteOptions::default()
        },
    )
    .expect("write the phantom");
    let store = path.to_string_lossy().into_owned();
    // In memory for the reference (the sampler holds any size; `phantom:` addresses stop at
    // 2048 a side).
    let v = spec.sample("wide");
    let finest = (2304 * 40 * 36 * 2) as u64;
    let opts = BrickedOptions {
        gpu_budget: finest / 2,
        cpu_budget: finest * 3 / 4,
        lod_pixels: 0.0,
        ..BrickedOptions::default()
    };
    let mut scene = open(&store, opts);
    let mut settings = RenderSettings::new(voxview::transfer::Classification::Lut(
        voxview::transfer::TransferFunction::from_histogram(v.histogram()),
    ));
    settings.crop = Crop {
        lo: [0.46, 0.0, 0.0],
        hi: [0.54, 1.0, 1.0],
    };
    settings.jitter = false;
    settings.step = 0.5;
    let cam = OrbitCamera {
        distance: 0.04,
        orthographic: true,
        elevation_deg: 30.0,
        ..OrbitCamera::default()
    };
    let img = settle(&mut scene, &request(&settings, &cam), "wide, cropped");
    let st = scene.stats.clone();
    assert!(st.complete(), "{st:?}");
    assert!(
        st.gpu_high_water <= opts.gpu_budget && st.cpu_high_water <= opts.cpu_budget,
        "{st:?}"
    );
    let truth = reference(&v, &settings, &cam, SIZE);
    let (rmse, max) = lsb(&truth.pixels, &img.pixels);
    let shown = truth.pixels.iter().filter(|p| p[3] > 0.05).count();
    eprintln!(
        "wide, cropped: {} bricks, RMSE {rmse:.4} LSB against the reference, max {max:.1}, {shown} lit",
        st.wanted
    );
    assert!(shown > 2000, "{shown} lit pixels");
    assert!(rmse <= 1.0, "RMSE {rmse} LSB against the reference");

    // The whole volume: its finest level at 40 voxels over 128 pixels of height is wanted
    // everywhere, over the budget: the pool fills coarsest first, settles, stays within both
    // budgets, and draws the whole view.
    let mut scene = open(
        &store,
        BrickedOptions {
            lod_pixels: 1.0,
            ..opts
        },
    );
    settings.crop = Crop::FULL;
    let req = request(&settings, &OrbitCamera::default());
    let img = settle(&mut scene, &req, "wide");
    let st = scene.stats.clone();
    assert!(st.over_budget > 0 && st.coarse_complete, "{st:?}");
    assert!(
        st.gpu_high_water <= opts.gpu_budget && st.cpu_high_water <= opts.cpu_budget,
        "{st:?}"
    );
    // Against the view at full detail (a budget that holds it): no region left out (a brick
    // missing at every level would leave a hole); the coarser levels' rim differs by a few
    // per cent of the pixels.
    let mut roomy = open(
        &store,
        BrickedOptions {
            lod_pixels: 1.0,
            ..BrickedOptions::default()
        },
    );
    let full = settle(&mut roomy, &req, "wide, roomy");
    assert!(roomy.stats.complete(), "{:?}", roomy.stats);
    let (rmse, max) = diff(&full, &img);
    let drawn = |i: &GpuImage| i.pixels.iter().filter(|p| p[3] > 0.0).count();
    eprintln!(
        "wide, whole: {} of {} bricks resident; against full detail RMSE {rmse:.2} LSB, max {max:.0}; {} and {} pixels drawn",
        st.resident,
        st.wanted,
        drawn(&img),
        drawn(&full)
    );
    assert!(
        drawn(&full) > 2000 && drawn(&img).abs_diff(drawn(&full)) * 10 <= drawn(&full),
        "{} drawn, {} at full detail",
        drawn(&img),
        drawn(&full)
    );
}

/// The CT store served from 127.0.0.1 renders the same image as from disk (up to the rounding
/// of texel coordinates in other slots). A server that drops
/// every chunk request or cuts chunks short fails at opening (the chunk ranges do not read),
/// saying which request; one that fails only the voxels' chunks is reported brick by brick and
/// drawn as missing. Each within seconds.
#[test]
fn over_http_the_same_image_and_failures_are_reported() {
    let dir = tempfile::tempdir().expect("tmp");
    let (v, settings, cam, _) = preset_cases(&["cranium/ct-bone.toml"]).remove(0);
    write_store(dir.path(), "ct", &v, 64);
    let req = request(&settings, &cam);
    let local = dir.path().join("ct.zarr").to_string_lossy().into_owned();
    let disk = settle(&mut open(&local, BrickedOptions::default()), &req, "disk");
    let url = serve(dir.path().to_path_buf(), Serve::Files);
    let mut remote = open(&format!("{url}/ct.zarr"), BrickedOptions::default());
    let http = settle(&mut remote, &req, "http");
    assert!(remote.stats.complete(), "{:?}", remote.stats);
    // Bricks arrive in another order, so into other slots: the texel coordinates round
    // differently, nothing else changes.
    let (rmse, max) = diff(&disk, &http);
    eprintln!("over HTTP against disk: RMSE {rmse:.4} LSB, max {max:.1}");
    assert!(
        rmse <= 0.1,
        "over HTTP: RMSE {rmse} LSB against the store on disk"
    );

    for mode in [Serve::DropChunks, Serve::TruncateChunks] {
        let url = serve(dir.path().to_path_buf(), mode);
        let t0 = std::time::Instant::now();
        let s = zarr::scan(Path::new(&format!("{url}/ct.zarr"))).expect("the metadata reads");
        let e = BrickedScene::open(ctx(), s, BrickedOptions::default())
            .expect_err("no chunk reads")
            .to_string();
        assert!(e.contains("chunk ranges") && e.contains("GET"), "{e}");
        assert!(t0.elapsed() < Duration::from_secs(30), "{:?}", t0.elapsed());
    }
    let url = serve(dir.path().to_path_buf(), Serve::DropVoxelChunks);
    let t0 = std::time::Instant::now();
    let mut scene = open(&format!("{url}/ct.zarr"), BrickedOptions::default());
    let img = settle(&mut scene, &req, "failing server");
    let st = &scene.stats;
    let e = st.first_error.clone().unwrap_or_default();
    eprintln!(
        "{:?}: {} of {} failed: {e}",
        t0.elapsed(),
        st.failed,
        st.wanted
    );
    assert!(st.failed == st.wanted && st.resident == 0, "{st:?}");
    assert!(e.contains("GET"), "{e}");
    assert_eq!(lit(&img), 0, "nothing can be drawn");
    assert!(t0.elapsed() < Duration::from_secs(60), "{:?}", t0.elapsed());
}

/// A truncated chunk on disk: that brick fails with an error naming it, its region is drawn
/// from the coarser level, the rest is the full image.
#[test]
fn an_unreadable_chunk_is_drawn_from_the_coarser_level() {
    let dir = tempfile::tempdir().expect("tmp");
    let (v, settings, cam, _) = preset_cases(&["cranium/ct-bone.toml"]).remove(0);
    let path = write_store(dir.path(), "ct", &v, 64);
    let store = path.to_string_lossy().into_owned();
    let req = request(&settings, &cam);
    let opts = BrickedOptions {
        lod_pixels: 0.0,
        ..BrickedOptions::default()
    };
    let full = settle(&mut open(&store, opts), &req, "intact");
    // A brick at the top of the skull, in the middle of the view.
    let chunk = path.join("0/c/1/1/1");
    let bytes = std::fs::read(&chunk).expect("the chunk");
    std::fs::write(&chunk, &bytes[..bytes.len() / 2]).expect("truncate");
    let mut scene = open(&store, opts);
    let img = settle(&mut scene, &req, "truncated");
    let st = &scene.stats;
    let e = st.first_error.clone().unwrap_or_default();
    assert_eq!(st.failed, 1, "{st:?}");
    assert!(e.contains("level 0 brick [1, 1, 1]"), "{e}");
    let (rmse, _) = diff(&full, &img);
    let changed = full
        .pixels
        .iter()
        .zip(&img.pixels)
        .filter(|(a, b)| (0..3).any(|k| (a[k] - b[k]).abs() > 1.0 / 255.0))
        .count();
    eprintln!("truncated chunk: {e}; RMSE {rmse:.3} LSB, {changed} pixels changed");
    assert!(
        changed > 0 && changed < full.pixels.len() / 4,
        "{changed} pixels changed"
    );
    assert!(lit(&img) >= lit(&full) * 9 / 10, "the region is drawn");
}

/// A GPU budget that does not hold one brick, or a CPU budget that does not hold two brick
/// neighbourhoods (27 bricks each, all needed to assemble one slot), is refused, saying so.
#[test]
fn budgets_too_small_to_stream_are_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    let (v, _, _, _) = preset_cases(&["cranium/ct-bone.toml"]).remove(0);
    let path = write_store(dir.path(), "ct", &v, 64);
    let refuse = |opts: BrickedOptions| {
        BrickedScene::open(ctx(), zarr::scan(&path).expect("scan"), opts)
            .expect_err("refused")
            .to_string()
    };
    let e = refuse(BrickedOptions {
        gpu_budget: 256 << 10,
        ..BrickedOptions::default()
    });
    assert!(e.contains("does not hold one brick"), "{e}");
    // 64³ i16 bricks of 512 KiB: 20 MiB hold 40, under the 54 needed.
    let e = refuse(BrickedOptions {
        cpu_budget: 20 << 20,
        ..BrickedOptions::default()
    });
    assert!(
        e.contains("27 neighbours") && e.contains("at least 27.0 MiB"),
        "{e}"
    );
    BrickedScene::open(
        ctx(),
        zarr::scan(&path).expect("scan"),
        BrickedOptions {
            cpu_budget: 27 << 20,
            ..BrickedOptions::default()
        },
    )
    .expect("27 MiB hold 54 bricks");
}

/// A view that wants no level finer than the coarsest (the CT far away) samples at that level's
/// voxel: the step is the request's in its voxels (four of the finest), and the image is that
/// level's own rendering at that step. A finer brick left from a nearer view is not drawn.
#[test]
fn a_distant_view_samples_at_the_voxel_of_the_level_it_wants() {
    let dir = tempfile::tempdir().expect("tmp");
    let (v, settings, mut cam, _) = preset_cases(&["cranium/ct-bone.toml"]).remove(0);
    let path = write_store(dir.path(), "ct", &v, 64);
    let store = path.to_string_lossy().into_owned();
    let mut scene = open(&store, BrickedOptions::default());
    // Near first: finer levels become resident.
    let near = settle(&mut scene, &request(&settings, &cam), "near");
    assert!(scene.stats.step_factor < 4.0, "{:?}", scene.stats);
    assert!(lit(&near) > 1000);
    cam.distance *= 3.0;
    let far = settle(&mut scene, &request(&settings, &cam), "far");
    let coarsest = scene.grid.levels.len() - 1;
    assert_eq!(scene.stats.step_factor, 4.0, "{:?}", scene.stats);
    let lv = zarr::load_level(
        &zarr::scan(&path).expect("scan"),
        coarsest,
        &voxview::volume::io::LoadOptions::default(),
    )
    .expect("the coarsest level");
    let mut s = settings.clone();
    s.step *= 4.0;
    let truth = level_image(&lv, &v, &s, &cam);
    let (rmse, max) = diff(&truth, &far);
    eprintln!(
        "far: step {} finest voxels, RMSE {rmse:.4} LSB against level {coarsest} alone (max {max:.1}), {} lit",
        s.step,
        lit(&truth)
    );
    assert!(lit(&truth) > 200, "{} lit pixels", lit(&truth));
    assert!(rmse <= 0.5, "RMSE {rmse} LSB against the coarsest level");
}
