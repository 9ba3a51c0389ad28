//! The workstation, driven headless with egui_kittest and rendered with wgpu (lavapipe here):
//! a snapshot of the whole app on the built-in volume, and the interactions that matter —
//! scrolling slices, dragging a TF point, clicking a crosshair, screenshots, presets, loading.

use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use voxview::inspect::{self, Axis};
use voxview::transfer::Classification;
use voxview::ui::{App, Launch, Tab};

const SIZE: egui::Vec2 = egui::vec2(1400.0, 900.0);

fn launch(source: Option<&str>, shots: &std::path::Path) -> Launch {
    let mut l = Launch::new(source.map(String::from));
    l.presets_dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("presets");
    l.screenshot_dir = shots.to_path_buf();
    l
}

fn harness_with(l: Launch) -> Harness<'static, App> {
    let mut h = Harness::builder()
        .with_size(SIZE)
        .with_pixels_per_point(1.0)
        .wgpu_setup(voxview::ui::wgpu_setup())
        // egui_dock's splitters carry no accessible names, so kittest's check cannot pass.
        .with_accessibility_check(false)
        .build_eframe(move |cc| App::new(cc, l));
    h.run();
    h
}

fn harness(shots: &std::path::Path) -> Harness<'static, App> {
    harness_with(launch(None, shots))
}

/// Step until a background load (or DICOM folder search) has finished, the volume's gradient
/// volume included.
fn wait_loaded(h: &mut Harness<'static, App>) {
    for _ in 0..400 {
        h.step();
        if !h.state().loading() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    // Drawn: the 3D view asks for its gradient volume when it draws, and is drawn again with
    // it.
    let _ = h.render().expect("render");
    finish_refinement(h);
    h.step();
    let _ = h.render().expect("render");
    h.run();
}

/// Step until no interaction is pending (the coarse image replaced by the full one) and the
/// full-quality image is refined to its last row, rendering each frame (kittest paints, and so
/// runs the GPU callbacks, only when asked to render).
fn settle(h: &mut Harness<'static, App>) {
    h.run();
    h.step();
    h.step();
    h.run();
    let _ = h.render().expect("render");
    finish_refinement(h);
    // The frame whose last band finished still drew the progress bar: one more.
    h.step();
    let _ = h.render().expect("render");
}

/// Step and render until the refinement under way, if any, has drawn its last band, and the
/// gradient volume being built beside the window, if any, has come and been drawn with.
fn finish_refinement(h: &mut Harness<'static, App>) {
    let busy = |h: &Harness<'static, App>| {
        let s = h.state().render_stats();
        s.refining.is_some() || s.compiling || h.state().gradients_coming()
    };
    let start = std::time::Instant::now();
    while busy(h) && start.elapsed() < std::time::Duration::from_secs(120) {
        h.step();
        let _ = h.render().expect("render");
        if h.state().gradients_coming() || h.state().render_stats().compiling {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }
    assert!(!busy(h), "the refinement did not finish");
}

/// Scroll the widget labelled `label` into view and click it, settling after each.
fn click_label(h: &mut Harness<'static, App>, label: &str) {
    h.get_by_label(label).scroll_to_me();
    settle(h);
    h.get_by_label(label).click();
    settle(h);
}

/// A primary drag from `start` in `n` moves of `step`, a frame each; where it ended.
fn drag_by(
    h: &mut Harness<'static, App>,
    start: egui::Pos2,
    step: egui::Vec2,
    n: usize,
) -> egui::Pos2 {
    h.hover_at(start);
    h.drag_at(start);
    h.step();
    let mut pos = start;
    for _ in 0..n {
        pos += step;
        h.hover_at(pos);
        h.step();
    }
    h.drop_at(pos);
    settle(h);
    pos
}

/// The pixels of `rect` (points = pixels here) of a rendered frame, RGB.
fn crop(img: &image::RgbaImage, rect: egui::Rect) -> Vec<u8> {
    let mut out = Vec::new();
    for y in rect.top() as u32..rect.bottom() as u32 {
        for x in rect.left() as u32..rect.right() as u32 {
            let p = img.get_pixel(x.min(img.width() - 1), y.min(img.height() - 1));
            out.extend_from_slice(&p.0[..3]);
        }
    }
    out
}

/// A mouse-wheel event of `lines` lines (positive: away from the user).
fn wheel(lines: f32, modifiers: egui::Modifiers) -> egui::Event {
    egui::Event::MouseWheel {
        unit: egui::MouseWheelUnit::Line,
        delta: egui::vec2(0.0, lines),
        phase: egui::TouchPhase::Move,
        modifiers,
        source: egui::MouseWheelSource::Wheel,
    }
}

fn mean_abs_diff(a: &[u8], b: &[u8]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| f64::from(x.abs_diff(*y)))
        .sum::<f64>()
        / a.len() as f64
}

#[test]
fn whole_app_snapshot_on_the_built_in_volume() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    settle(&mut h);
    let app = h.state();
    assert!(app.errors().is_empty(), "{:?}", app.errors());
    assert_eq!(app.document().source, voxview::ui::BUILT_IN);
    assert_eq!(
        app.document().preset_name.as_deref(),
        Some("Shepp-Logan features"),
        "the shipped preset for the built-in volume applies at start"
    );
    for tab in [
        Tab::View3d,
        Tab::Slice(Axis::Axial),
        Tab::Slice(Axis::Coronal),
        Tab::Slice(Axis::Sagittal),
        Tab::Transfer,
    ] {
        assert!(app.tab_rect(tab).is_some(), "{tab:?} is visible");
    }
    // The 3D image is rendered at the view's full size once nothing moves.
    let r = app.view3d_rect().expect("3D view drawn");
    let stats = app.render_stats();
    assert_eq!(
        stats.last_size,
        (r.width().round() as u32, r.height().round() as u32)
    );
    // Timings differ run to run: the status bar and the 3D view's timing line are masked.
    let status =
        egui::Rect::from_min_max(egui::pos2(0.0, SIZE.y - 26.0), egui::pos2(SIZE.x, SIZE.y));
    let timing = egui::Rect::from_min_max(
        egui::pos2(r.left(), r.bottom() - 22.0),
        egui::pos2(r.left() + 420.0, r.bottom()),
    );
    h.mask(status);
    h.mask(timing);
    // The window's background is its clear colour (`App::clear_color`); kittest clears to
    // transparent, so the snapshot holds what egui paints over a transparent background.
    h.snapshot_options(
        "workstation",
        &egui_kittest::SnapshotOptions::new().output_path(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/snapshots/workstation"),
        ),
    );
}

/// The window's background is the frame's clear, in the theme's panel colour: egui fills none
/// of the panels and tab bodies (a software rasterizer shades every pixel egui fills).
#[test]
fn panels_leave_the_background_to_the_clear() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    settle(&mut h);
    let img = h.render().expect("render");
    // kittest clears to transparent: a pixel egui did not fill keeps alpha 0.
    let p = img.get_pixel(img.width() - 4, img.height() - 6);
    assert_eq!(p.0[3], 0, "the status bar's empty end is not filled: {p:?}");
    let unfilled = img.pixels().filter(|p| p.0[3] == 0).count();
    let total = img.pixels().len();
    assert!(
        unfilled * 20 > total,
        "{unfilled} of {total} pixels are left to the clear"
    );
    // The 3D view's image is drawn over its whole area.
    let r3d = h.state().view3d_rect().expect("3D view");
    let c = r3d.center();
    assert_eq!(img.get_pixel(c.x as u32, c.y as u32).0[3], 255);
    for v in [egui::Visuals::dark(), egui::Visuals::light()] {
        assert_eq!(
            eframe::App::clear_color(h.state(), &v),
            v.panel_fill.to_normalized_gamma_f32(),
            "the window clears to the panel colour (dark mode {})",
            v.dark_mode
        );
    }
}

#[test]
fn an_unchanged_frame_renders_nothing_and_a_change_renders_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    settle(&mut h);
    let before = h.state().render_stats();
    for _ in 0..5 {
        h.step();
        let _ = h.render().expect("render");
    }
    assert_eq!(
        h.state().render_stats().renders,
        before.renders,
        "frames that changed nothing re-rendered the volume"
    );
    h.state_mut().document_mut().camera.azimuth_deg += 20.0;
    settle(&mut h);
    for _ in 0..3 {
        h.step();
        let _ = h.render().expect("render");
    }
    assert_eq!(
        h.state().render_stats().renders,
        before.renders + 1,
        "a change makes one finished image (refined in bands)"
    );
}

#[test]
fn scrolling_and_keys_change_the_slice_index() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    let axial = h
        .state()
        .tab_rect(Tab::Slice(Axis::Axial))
        .expect("axial view");
    let k0 = h.state().document().slice_index(Axis::Axial);
    h.hover_at(axial.center());
    h.event(wheel(3.0, egui::Modifiers::NONE));
    h.run();
    let k1 = h.state().document().slice_index(Axis::Axial);
    assert_eq!(k1, k0 + 3, "three wheel lines, three slices");
    let dims = h.state().document().volume.dims();
    assert!(
        h.query_by_label(&format!("Axial {}/{}", k1 + 1, dims[2]))
            .is_some(),
        "the tab shows the new slice index"
    );
    h.key_press(egui::Key::ArrowDown);
    h.run();
    h.key_press(egui::Key::PageDown);
    h.run();
    assert_eq!(h.state().document().slice_index(Axis::Axial), k1 - 11);
    h.key_press(egui::Key::End);
    h.run();
    assert_eq!(h.state().document().slice_index(Axis::Axial), dims[2] - 1);
    // Scrolling one view leaves the others where they were.
    assert_eq!(h.state().document().crosshair[0], dims[0] / 2);
    assert_eq!(h.state().document().crosshair[1], dims[1] / 2);
}

#[test]
fn dragging_a_tf_point_changes_the_lut_and_the_3d_image() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    settle(&mut h);
    let r3d = h.state().view3d_rect().expect("3D view");
    let before_img = crop(&h.render().expect("render"), r3d);
    let lut0 = h.state().gpu_lut().expect("a LUT on the GPU");
    // The Shepp-Logan preset's peak: value 0.3, opacity 0.6.
    let tf0 = match &h.state().document().settings.classification {
        Classification::Lut(tf) => tf.clone(),
        c => panic!("expected control points, got {c:?}"),
    };
    let i = tf0
        .points
        .iter()
        .position(|p| p.alpha > 0.5)
        .expect("the peak");
    let start = h.state().tf_point_pos(i).expect("point drawn");
    h.hover_at(start);
    h.drag_at(start);
    h.step();
    let mut pos = start;
    for _ in 0..6 {
        pos += egui::vec2(4.0, 12.0);
        h.hover_at(pos);
        h.step();
    }
    h.drop_at(pos);
    settle(&mut h);
    let tf1 = match &h.state().document().settings.classification {
        Classification::Lut(tf) => tf.clone(),
        c => panic!("expected control points, got {c:?}"),
    };
    let (p0, p1) = (tf0.points[i], tf1.points[i]);
    assert!(
        p1.value > p0.value,
        "dragged right: {} → {}",
        p0.value,
        p1.value
    );
    assert!(
        p1.alpha < p0.alpha - 0.05,
        "dragged down: {} → {}",
        p0.alpha,
        p1.alpha
    );
    assert!(
        tf1.points.windows(2).all(|w| w[0].value <= w[1].value),
        "points stay ordered"
    );
    let lut1 = h.state().gpu_lut().expect("LUT");
    let lut_change = lut0
        .iter()
        .zip(&lut1)
        .map(|(a, b)| (a[3] - b[3]).abs())
        .fold(0.0f32, f32::max);
    assert!(
        lut_change > 0.05,
        "LUT opacity changed by at most {lut_change}"
    );
    let after_img = crop(&h.render().expect("render"), r3d);
    let d = mean_abs_diff(&before_img, &after_img);
    assert!(d > 0.5, "3D image changed by {d:.3} levels on average");
    // Full quality again once the drag ended.
    let stats = h.state().render_stats();
    assert_eq!(
        stats.last_size,
        (r3d.width().round() as u32, r3d.height().round() as u32)
    );
}

#[test]
fn a_click_in_one_slice_view_moves_the_crosshair_in_the_other_two() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    settle(&mut h);
    let doc = h.state().document().clone();
    let dims = doc.volume.dims();
    let coronal = h
        .state()
        .tab_rect(Tab::Slice(Axis::Coronal))
        .expect("coronal");
    let coronal_before = crop(&h.render().expect("render"), coronal);
    // Click a voxel, found through the view's own map.
    let target = [dims[0] / 4, dims[1] / 3, doc.crosshair[2]];
    let img = h.state().slice_rect(Axis::Axial).expect("axial image");
    let map = h.state().slice_view(Axis::Axial).framing.view_map(
        Axis::Axial,
        dims,
        doc.volume.spacing(),
        [f64::from(img.width()), f64::from(img.height())],
    );
    let p = map.to_pixel(inspect::fraction_of(Axis::Axial, dims, target));
    let click = img.min + egui::vec2(p[0] as f32, p[1] as f32);
    h.hover_at(click);
    h.drag_at(click);
    h.step();
    h.drop_at(click);
    settle(&mut h);
    let c = h.state().document().crosshair;
    assert_eq!(c, target, "the crosshair is the clicked voxel");
    // Coronal shows slice j and sagittal slice i of the new crosshair.
    assert_eq!(h.state().document().slice_index(Axis::Coronal), c[1]);
    assert_eq!(h.state().document().slice_index(Axis::Sagittal), c[0]);
    assert!(
        h.query_by_label(&format!("Coronal {}/{}", c[1] + 1, dims[1]))
            .is_some()
            && h.query_by_label(&format!("Sagittal {}/{}", c[0] + 1, dims[0]))
                .is_some()
    );
    let coronal_after = crop(&h.render().expect("render"), coronal);
    let d = mean_abs_diff(&coronal_before, &coronal_after);
    assert!(
        d > 1.0,
        "the coronal view shows another slice (changed {d:.2} levels)"
    );
}

#[test]
fn a_screenshot_is_a_png_of_the_view_carrying_the_render_state() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    settle(&mut h);
    let r = h.state().tab_rect(Tab::Slice(Axis::Axial)).expect("axial");
    h.state_mut().screenshot(Some(Tab::Slice(Axis::Axial)));
    for _ in 0..4 {
        h.step();
    }
    h.run();
    let written = h.state().screenshots_written().to_vec();
    assert_eq!(written.len(), 1, "{written:?}");
    let (w, hgt, _) = voxview::metrics::read_png(&written[0]).expect("a PNG");
    assert_eq!(
        (w, hgt),
        (r.width().round() as u32, r.height().round() as u32)
    );
    let text = voxview::metrics::read_png_text(&written[0]).expect("text");
    let state = text
        .iter()
        .find(|(k, _)| k == voxview::ui::STATE_KEY)
        .map(|(_, t)| t.clone())
        .expect("render state chunk");
    let p = voxview::transfer::preset::Preset::parse(&state, &written[0]).expect("a valid preset");
    assert_eq!(p.settings(), h.state().document().settings);
    assert_eq!(p.camera(), h.state().document().camera);
    assert!(p.matches(&h.state().document().volume, || {
        voxview::transfer::preset::fingerprint(&h.state().document().volume)
    }));
}

#[test]
fn presets_save_and_load_the_whole_view_and_bad_ones_change_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    let path = dir.path().join("mine.toml");
    {
        let doc = h.state_mut().document_mut();
        doc.camera.azimuth_deg = 12.5;
        doc.settings.step = 0.75;
        doc.window.window = 0.4;
        doc.window.level = 0.25;
    }
    h.state_mut().save_preset(&path);
    let saved = h.state().document().clone();
    {
        let doc = h.state_mut().document_mut();
        doc.camera.azimuth_deg = -40.0;
        doc.settings.step = 2.0;
        doc.window.window = 1.0;
    }
    h.state_mut().load_preset(&path);
    let doc = h.state().document();
    assert_eq!(doc.camera, saved.camera);
    assert_eq!(doc.settings, saved.settings);
    assert_eq!(doc.window, saved.window);
    // A corrupt preset: an error, and nothing half-applied.
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "version = 1\nname = \"x\"\n[render]\nstep = -1\n").expect("write");
    let before = h.state().document().clone();
    h.state_mut().load_preset(&bad);
    assert!(
        h.state().errors().iter().any(|e| e.contains("bad.toml")),
        "{:?}",
        h.state().errors()
    );
    assert_eq!(h.state().document().settings, before.settings);
    assert_eq!(h.state().document().camera, before.camera);
}

#[test]
fn a_file_that_fails_to_load_keeps_the_open_volume_and_a_good_one_replaces_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    settle(&mut h);
    let id0 = h.state().document().id;
    let renders0 = h.state().render_stats().renders;
    let window_uploads = h.state().render_stats().window_uploads;
    assert_eq!(window_uploads, 1, "the volume the window starts with");
    let missing = dir.path().join("missing.nrrd");
    h.state_mut().open(&missing.display().to_string());
    wait_loaded(&mut h);
    assert!(
        h.state()
            .errors()
            .iter()
            .any(|e| e.contains("missing.nrrd") && e.contains("not found")),
        "{:?}",
        h.state().errors()
    );
    assert_eq!(h.state().document().id, id0, "the open volume stays");
    // A truncated file: its own error.
    let bad = dir.path().join("bad.nhdr");
    std::fs::write(
        &bad,
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\ndata file: nope.raw\n",
    )
    .expect("write");
    h.state_mut().open(&bad.display().to_string());
    wait_loaded(&mut h);
    assert_eq!(h.state().document().id, id0);
    assert!(
        h.state()
            .errors()
            .iter()
            .any(|e| e.contains("bad.nhdr") || e.contains("nope.raw"))
    );
    h.state_mut().open("phantom:sphere:24");
    wait_loaded(&mut h);
    settle(&mut h);
    let doc = h.state().document();
    assert_ne!(doc.id, id0);
    assert_eq!(doc.volume.dims(), [24, 24, 24]);
    assert_eq!(doc.crosshair, [12, 12, 12]);
    assert!(
        h.state().render_stats().renders > renders0,
        "the new volume is rendered"
    );
    assert_eq!(
        h.state().render_stats().window_uploads,
        window_uploads,
        "the loader's thread uploaded the new volume, not the window's"
    );
}

/// A volume opened while the document shades with precomputed gradients shows as soon as it is
/// uploaded: the loader builds its gradient volume afterwards (the status bar showing how far)
/// while the 3D view shades with gradients on the fly, then hands it over; the window builds
/// none itself, and the finished image is the one-shot image with the gradient volume.
#[test]
fn a_shaded_volume_shows_before_its_gradient_volume_and_is_redrawn_with_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    {
        let doc = h.state_mut().document_mut();
        doc.settings.shading.enabled = true;
        doc.settings.shading.gradients = voxview::render::Gradients::Precomputed;
    }
    settle(&mut h);
    // 128³: eight slabs of the gradient build beside the window.
    let drawn = |s: &App| s.render_stats().renders + s.render_stats().previews;
    let before = drawn(h.state());
    h.state_mut().open("phantom:sphere:128");
    let mut shown_meanwhile = false;
    for _ in 0..2000 {
        h.step();
        let _ = h.render().expect("render");
        let s = h.state();
        if s.document().volume.dims() == [128; 3] && s.gradients_coming() {
            shown_meanwhile |= drawn(s) > before;
        }
        if !s.loading() && !s.gradients_coming() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert_eq!(h.state().document().volume.dims(), [128; 3]);
    assert!(!h.state().gradients_coming(), "the gradient volume came");
    finish_refinement(&mut h);
    settle(&mut h);
    let stats = h.state().scene_stats().expect("a GPU scene");
    assert_eq!(
        (stats.gradient_builds, stats.gradients_installed),
        (0, 1),
        "the gradient volume built beside the window, none on its thread: {stats:?}"
    );
    let r = h.state().view3d_rect().expect("3D view");
    assert_refined_is_one_shot(&mut h, r);
    let stats = h.state().scene_stats().expect("a GPU scene");
    assert_eq!(stats.gradient_builds, 0, "the one-shot image used it too");
    // Whether a frame came between the swap and the gradient volume depends on this machine's
    // speed; say which path was taken.
    eprintln!("3D view drawn while the gradient volume was built: {shown_meanwhile}");
}

/// Turning shading on answers in the same frame: the 3D view draws with gradients on the fly
/// while the gradient volume is built beside the window (none on the window's thread), and the
/// finished image, drawn again with it, is the one-shot image.
#[test]
fn turning_shading_on_draws_at_once_and_the_gradient_volume_follows() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    h.state_mut().open("phantom:sphere:96");
    wait_loaded(&mut h);
    h.state_mut().document_mut().settings.shading.enabled = false;
    settle(&mut h);
    let installed = h
        .state()
        .scene_stats()
        .expect("a GPU scene")
        .gradients_installed;
    let drawn = |s: &App| s.render_stats().renders + s.render_stats().previews;
    let before = drawn(h.state());
    {
        let shading = &mut h.state_mut().document_mut().settings.shading;
        shading.enabled = true;
        shading.gradients = voxview::render::Gradients::Precomputed;
    }
    h.step();
    let _ = h.render().expect("render");
    assert!(
        drawn(h.state()) > before,
        "drawn in the frame that turned shading on"
    );
    assert!(
        h.state().gradients_coming(),
        "its gradient volume is being built"
    );
    let stats = h.state().scene_stats().expect("a GPU scene");
    assert_eq!(stats.gradient_builds, 0, "none on the window's thread");
    finish_refinement(&mut h);
    settle(&mut h);
    let stats = h.state().scene_stats().expect("a GPU scene");
    assert_eq!(
        (stats.gradient_builds, stats.gradients_installed),
        (0, installed + 1),
        "{stats:?}"
    );
    let r = h.state().view3d_rect().expect("3D view");
    assert_refined_is_one_shot(&mut h, r);
    let stats = h.state().scene_stats().expect("a GPU scene");
    assert_eq!(stats.gradient_builds, 0, "the one-shot image used it too");
}

/// A load shows how far it is and can be cancelled: a gzipped NRRD whose data arrives through a
/// pipe a little at a time (so the load is still under way whatever this machine's speed), its
/// fraction shown in the status bar; Cancel stops the loader (the pipe's writer sees it stop
/// reading) and the open volume stays.
#[test]
fn a_load_shows_its_progress_and_cancel_keeps_the_open_volume() {
    use std::io::Write;
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    settle(&mut h);
    let id0 = h.state().document().id;
    let pipe = dir.path().join("slow.raw.gz");
    let made = std::process::Command::new("mkfifo")
        .arg(&pipe)
        .status()
        .expect("mkfifo");
    assert!(made.success());
    let header = dir.path().join("slow.nhdr");
    std::fs::write(
        &header,
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 64 64 64\nencoding: gzip\ndata file: slow.raw.gz\n",
    )
    .expect("header");
    // Noise, so the stream stays about as long as the voxels.
    let mut state = 3u32;
    let voxels: Vec<u8> = (0..64 * 64 * 64)
        .map(|_| {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (state >> 24) as u8
        })
        .collect();
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    gz.write_all(&voxels).expect("gzip");
    let stream = gz.finish().expect("gzip");
    let writer = std::thread::spawn(move || {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .open(&pipe)
            .expect("open the pipe");
        for piece in stream.chunks(512) {
            if f.write_all(piece).is_err() {
                return false;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        true
    });
    h.state_mut().open(&header.display().to_string());
    let mut seen = None;
    for _ in 0..500 {
        h.step();
        if let Some(f) = h.state().loading_progress().filter(|&f| f > 0.01) {
            seen = Some(f);
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let f = seen.expect("the load reports a fraction");
    assert!(f < 1.0, "still loading: {f}");
    h.step();
    assert!(h.state().loading());
    h.get_by_label("Cancel").click();
    h.step();
    assert!(!h.state().loading(), "cancelled");
    assert!(
        h.state().status_text().contains("loading cancelled"),
        "{}",
        h.state().status_text()
    );
    assert!(
        !writer.join().expect("writer"),
        "the loader stopped reading the pipe"
    );
    for _ in 0..20 {
        h.step();
    }
    assert_eq!(h.state().document().id, id0, "the open volume stays");
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
}

#[test]
fn dragging_the_3d_view_orbits_coarse_and_ends_at_full_quality() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    settle(&mut h);
    let r = h.state().view3d_rect().expect("3D view");
    let full = (r.width().round() as u32, r.height().round() as u32);
    let az0 = h.state().document().camera.azimuth_deg;
    let start = r.center();
    h.hover_at(start);
    h.drag_at(start);
    h.step();
    let mut pos = start;
    for _ in 0..3 {
        pos += egui::vec2(25.0, 0.0);
        h.hover_at(pos);
        h.step();
    }
    let _ = h.render().expect("render");
    let during = h.state().render_stats().last_size;
    assert!(
        during.0 < full.0 && during.1 < full.1,
        "while dragging the image is coarse: {during:?} of {full:?}"
    );
    h.drop_at(pos);
    settle(&mut h);
    let az1 = h.state().document().camera.azimuth_deg;
    assert!(
        (az1 - az0).abs() > 10.0,
        "75 points of drag turned the camera {:.1}°",
        az1 - az0
    );
    assert_eq!(h.state().render_stats().last_size, full);
}

#[test]
fn right_drag_sets_window_level_and_ctrl_wheel_zooms_about_the_pointer() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    settle(&mut h);
    let img = h.state().slice_rect(Axis::Axial).expect("axial image");
    let wl0 = h.state().document().window;
    let p = img.center();
    let press = |h: &Harness<'static, App>, pressed: bool, pos: egui::Pos2| {
        h.event(egui::Event::PointerButton {
            pos,
            button: egui::PointerButton::Secondary,
            pressed,
            modifiers: egui::Modifiers::NONE,
        });
    };
    h.hover_at(p);
    press(&h, true, p);
    h.step();
    for i in 1..=4 {
        h.hover_at(p + egui::vec2(50.0 * i as f32, -20.0 * i as f32));
        h.step();
    }
    press(&h, false, p + egui::vec2(200.0, -80.0));
    h.run();
    let wl1 = h.state().document().window;
    assert!(
        wl1.window > wl0.window * 2.0,
        "{wl0:?} → {wl1:?}: dragging right widens"
    );
    assert!(
        wl1.level > wl0.level,
        "{wl0:?} → {wl1:?}: dragging up raises the level"
    );
    // Ctrl+wheel: the voxel under the pointer stays under it.
    let doc = h.state().document().clone();
    let dims = doc.volume.dims();
    let anchor = img.min + egui::vec2(img.width() * 0.3, img.height() * 0.6);
    let local = [
        f64::from(anchor.x - img.min.x),
        f64::from(anchor.y - img.min.y),
    ];
    let view = [f64::from(img.width()), f64::from(img.height())];
    let before = h
        .state()
        .slice_view(Axis::Axial)
        .framing
        .view_map(Axis::Axial, dims, doc.volume.spacing(), view)
        .to_fraction(local);
    h.hover_at(anchor);
    h.event_modifiers(
        wheel(4.0, egui::Modifiers::COMMAND),
        egui::Modifiers::COMMAND,
    );
    h.run();
    let doc = h.state().document().clone();
    let framing = h.state().slice_view(Axis::Axial).framing;
    assert!(framing.zoom > 1.5, "zoom {}", framing.zoom);
    assert_eq!(
        doc.crosshair[2],
        dims[2] / 2,
        "ctrl+wheel zooms, it does not scroll"
    );
    let after = framing
        .view_map(Axis::Axial, dims, doc.volume.spacing(), view)
        .to_fraction(local);
    assert!(
        (before[0] - after[0]).abs() < 1e-9 && (before[1] - after[1]).abs() < 1e-9,
        "{before:?} → {after:?}"
    );
}

#[test]
fn undo_and_redo_restore_finished_edits_of_the_render_state() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    let s0 = h.state().document().settings.clone();
    h.state_mut().document_mut().settings.step = 1.25;
    h.run();
    h.state_mut()
        .document_mut()
        .settings
        .layers
        .push(voxview::transfer::IsoLayer {
            value: 0.5,
            color: [1.0, 0.0, 0.0],
            opacity: 0.5,
        });
    h.run();
    let s2 = h.state().document().settings.clone();
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    h.run();
    assert_eq!(h.state().document().settings.step, 1.25);
    assert!(
        h.state().document().settings.layers.is_empty(),
        "the layer is undone"
    );
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    h.run();
    assert_eq!(h.state().document().settings, s0, "back to the start");
    assert!(!h.state_mut().undo(), "nothing more to undo");
    h.key_press_modifiers(
        egui::Modifiers::COMMAND | egui::Modifiers::SHIFT,
        egui::Key::Z,
    );
    h.run();
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Y);
    h.run();
    assert_eq!(h.state().document().settings, s2, "both redone");
    assert!(!h.state_mut().redo());
    // A new edit after an undo drops the redo history.
    assert!(h.state_mut().undo());
    h.state_mut().document_mut().settings.step = 2.0;
    h.run();
    assert!(!h.state_mut().redo());
}

#[test]
fn the_wheel_zooms_the_tf_value_axis_about_the_pointer() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    settle(&mut h);
    // A control point well inside the plot, and the value under a point of the plot.
    let p = h.state().tf_point_pos(2).expect("point");
    let before = h.state().tf_point_pos(3).expect("point");
    h.hover_at(p + egui::vec2(0.0, -30.0));
    h.event(wheel(3.0, egui::Modifiers::NONE));
    h.run();
    let range = h.state().document().volume.range();
    let view = h.state().tf_view().expect("zoomed");
    assert!(
        view[1] - view[0] < 0.9 * (range[1] - range[0]),
        "{view:?} of {range:?}"
    );
    let p2 = h.state().tf_point_pos(2).expect("point");
    assert!(
        (p2.x - p.x).abs() < 1.5,
        "the point under the pointer stays: {p:?} → {p2:?}"
    );
    let after = h.state().tf_point_pos(3).expect("point");
    assert!(
        (after.x - p.x).abs() > (before.x - p.x).abs() + 2.0,
        "other points move away from it: {before:?} → {after:?}"
    );
}

#[test]
fn degenerate_volumes_open_render_and_take_input_without_panicking() {
    let dir = tempfile::tempdir().expect("tempdir");
    for source in [
        "phantom:box:1",
        "phantom:sphere:3x1x1",
        "phantom:gaussian:1x7x2",
    ] {
        let mut h = harness_with(launch(Some(source), dir.path()));
        settle(&mut h);
        assert!(
            h.state().errors().is_empty(),
            "{source}: {:?}",
            h.state().errors()
        );
        assert_eq!(h.state().document().source, source);
        for tab in [
            Tab::Slice(Axis::Axial),
            Tab::Slice(Axis::Sagittal),
            Tab::Transfer,
        ] {
            let r = h.state().tab_rect(tab).expect("visible");
            h.hover_at(r.center());
            h.event(wheel(-2.0, egui::Modifiers::NONE));
            h.drag_at(r.center());
            h.step();
            h.hover_at(r.center() + egui::vec2(30.0, 10.0));
            h.step();
            h.drop_at(r.center() + egui::vec2(30.0, 10.0));
            h.run();
        }
        settle(&mut h);
        let d = h.state().document();
        let dims = d.volume.dims();
        assert!(
            (0..3).all(|i| d.crosshair[i] < dims[i]),
            "{source}: {:?}",
            d.crosshair
        );
    }
}

#[test]
fn the_ruler_measures_in_world_units_and_leaves_the_crosshair() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness_with(launch(Some("phantom:sphere:64x48x20"), dir.path()));
    settle(&mut h);
    h.state_mut().slice_view_mut(Axis::Coronal).measure = true; // coronal: x across, z up
    h.run();
    let doc = h.state().document().clone();
    let dims = doc.volume.dims();
    let img = h.state().slice_rect(Axis::Coronal).expect("coronal");
    let map = h.state().slice_view(Axis::Coronal).framing.view_map(
        Axis::Coronal,
        dims,
        doc.volume.spacing(),
        [f64::from(img.width()), f64::from(img.height())],
    );
    let at = |v: [usize; 3]| {
        let p = map.to_pixel(inspect::fraction_of(Axis::Coronal, dims, v));
        img.min + egui::vec2(p[0] as f32, p[1] as f32)
    };
    let (a, b) = ([10, doc.crosshair[1], 4], [40, doc.crosshair[1], 15]);
    h.hover_at(at(a));
    h.drag_at(at(a));
    h.step();
    h.hover_at(at(b));
    h.step();
    h.drop_at(at(b));
    h.run();
    let r = h
        .state()
        .slice_view(Axis::Coronal)
        .ruler
        .expect("a measurement");
    let sp = doc.volume.spacing();
    let want = (30.0 * sp.x).hypot(11.0 * sp.z);
    let got = inspect::length_mm(Axis::Coronal, dims, sp, r.from, r.to);
    // Pointer positions are whole points: within one point's worth of length.
    let one_point = map.scale[0] * inspect::slice_size_mm(Axis::Coronal, dims, sp)[0];
    assert!(
        (got - want).abs() <= 1.5 * one_point,
        "measured {got}, expected {want} (± {one_point})"
    );
    assert_eq!(
        h.state().document().crosshair,
        doc.crosshair,
        "the crosshair stays"
    );
}

#[test]
fn dragging_a_value_that_changes_the_rendering_renders_coarse() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    settle(&mut h);
    let full = h.state().render_stats().last_size;
    // The 3D toolbar's step field (a drag value showing "0.50 vx").
    let step = h
        .get(egui_kittest::kittest::by().value("0.50 vx"))
        .rect()
        .center();
    h.hover_at(step);
    h.drag_at(step);
    h.step();
    for i in 1..=4 {
        h.hover_at(step + egui::vec2(10.0 * i as f32, 0.0));
        h.step();
    }
    let _ = h.render().expect("render");
    let during = h.state().render_stats().last_size;
    assert!(
        h.state().document().settings.step > 0.5,
        "the drag changed the step"
    );
    assert!(
        during.0 < full.0,
        "while the value is dragged the image is coarse: {during:?} of {full:?}"
    );
    h.drop_at(step + egui::vec2(40.0, 0.0));
    settle(&mut h);
    assert_eq!(h.state().render_stats().last_size, full);
}

/// A full-quality image is refined in bands across frames; an input during the refinement is
/// answered in the next frame (the camera moves, a coarse image of the new view shows) and
/// abandons the refinement, which starts again when the input ends; the finished image is the
/// one-shot image of the same view, pixel for pixel on screen.
#[test]
fn an_input_during_refinement_is_answered_next_frame_and_restarts_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    // A fine step, shading and an iso layer: many bands at the kittest view's size.
    {
        let doc = h.state_mut().document_mut();
        doc.settings.step = 0.05;
        doc.settings.shading.enabled = true;
        doc.settings.layers.push(voxview::transfer::IsoLayer {
            value: 0.3,
            color: [0.9, 0.8, 0.7],
            opacity: 0.5,
        });
    }
    settle(&mut h);
    let r = h.state().view3d_rect().expect("3D view");
    let full = (r.width().round() as u32, r.height().round() as u32);
    h.state_mut().document_mut().camera.azimuth_deg += 15.0;
    h.step();
    let _ = h.render().expect("render");
    // The new view's first band waits, its preview shown, for the warmer to compile the view's
    // variant beside the window (how long depends on what else the machine runs): the frames
    // until it has.
    let start = std::time::Instant::now();
    while h.state().render_stats().compiling
        && h.state().render_stats().refining.is_none()
        && start.elapsed() < std::time::Duration::from_secs(120)
    {
        std::thread::sleep(std::time::Duration::from_millis(5));
        h.step();
        let _ = h.render().expect("render");
    }
    let first = h.state().render_stats();
    let Some((done, rows)) = first.refining else {
        panic!("a changed view at full quality is refined in bands: {first:?}");
    };
    assert!(
        done < rows,
        "one frame refines part of the image: {done}/{rows}"
    );
    assert_eq!(rows, full.1);
    // The next frame refines further, the rows already done stay done.
    h.step();
    let _ = h.render().expect("render");
    let second = h.state().render_stats();
    assert!(
        second.refining.is_some_and(|(d, _)| d > done) || second.renders > first.renders,
        "the refinement goes on: {second:?}"
    );
    // A drag now: answered in the very next frame by a coarse image of the turned view.
    let az0 = h.state().document().camera.azimuth_deg;
    let start = r.center();
    h.hover_at(start);
    h.drag_at(start);
    h.step();
    h.hover_at(start + egui::vec2(30.0, 0.0));
    h.step();
    let _ = h.render().expect("render");
    let dragged = h.state().render_stats();
    assert!(
        (h.state().document().camera.azimuth_deg - az0).abs() > 5.0,
        "the drag turned the camera"
    );
    assert!(
        dragged.last_size.0 < full.0 && dragged.refining.is_none(),
        "the drag's frame shows a coarse image and the refinement is abandoned: {dragged:?}"
    );
    assert_eq!(
        dragged.renders,
        second.renders + 1,
        "the abandoned refinement never finished an image; the coarse one did"
    );
    h.drop_at(start + egui::vec2(30.0, 0.0));
    settle(&mut h);
    let refined = h.state().render_stats();
    assert_eq!(refined.last_size, full);
    assert!(refined.bands > dragged.bands + 1, "refined again, in bands");
    assert_refined_is_one_shot(&mut h, r);
}

/// The 3D view `r` as refined now and as rendered in one shot (refinement off, the same view
/// after a detour): the same pixels, less the bottom strip where the render time is written.
fn assert_refined_is_one_shot(h: &mut Harness<'static, App>, r: egui::Rect) {
    let banded = h.render().expect("render");
    h.state_mut().set_progressive(false);
    h.state_mut().document_mut().camera.azimuth_deg += 1.0;
    settle(h);
    h.state_mut().document_mut().camera.azimuth_deg -= 1.0;
    settle(h);
    let one_shot = h.render().expect("render");
    let inner = egui::Rect::from_min_max(r.min, egui::pos2(r.max.x, r.max.y - 24.0)).shrink(2.0);
    assert!(
        crop(&banded, inner) == crop(&one_shot, inner),
        "the refined image is the one-shot image"
    );
}

/// Slicing is refined in bands as ray casting is: a changed view at full quality shows part of
/// its rows after one frame once the warmer has compiled the view's variant (its preview shown
/// until then), and the finished image is the one-shot image on screen.
#[test]
fn a_slicing_method_is_refined_in_bands_into_its_one_shot_image() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    {
        let doc = h.state_mut().document_mut();
        doc.method = voxview::method::Method::SliceView;
        doc.settings.step = 0.25;
        doc.settings.shading.enabled = true;
    }
    settle(&mut h);
    let r = h.state().view3d_rect().expect("3D view");
    let full = (r.width().round() as u32, r.height().round() as u32);
    h.state_mut().document_mut().camera.azimuth_deg += 15.0;
    // The first frames show the preview while the warmer draws the new view's first row on its
    // own device (its code compiled there; on a loaded machine that can outlast a frame).
    let mut first = h.state().render_stats();
    for _ in 0..4000 {
        h.step();
        let _ = h.render().expect("render");
        first = h.state().render_stats();
        if first.refining.is_some() || !first.compiling {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let Some((done, rows)) = first.refining else {
        panic!("a changed view at full quality is refined in bands: {first:?}");
    };
    assert!(
        done < rows && rows == full.1,
        "one frame refines part of the image: {done}/{rows}"
    );
    for _ in 0..400 {
        if h.state().render_stats().refining.is_none() {
            break;
        }
        h.step();
        let _ = h.render().expect("render");
    }
    settle(&mut h);
    let refined = h.state().render_stats();
    assert_eq!(refined.last_size, full);
    assert!(refined.bands > first.bands, "refined in bands: {refined:?}");
    assert_refined_is_one_shot(&mut h, r);
}

/// The layout, the last volume and its view state come back on the next start; a corrupted,
/// truncated or old-version stored state is ignored with a message naming the file, and the
/// workstation starts as on a first run; a volume named on the command line keeps its own view.
#[test]
fn the_workstation_remembers_its_state_and_ignores_a_broken_one() {
    let dir = tempfile::tempdir().expect("tempdir");
    let state = dir.path().join("state").join("workstation.json");
    let start = |source: Option<&str>| {
        let mut l = launch(source, dir.path());
        l.session_file = Some(state.clone());
        let mut h = harness_with(l);
        h.run();
        h
    };
    let mut h = start(None);
    let default_step = h.state().document().settings.step;
    assert!(
        h.state().tab_rect(Tab::View3d).is_some() && h.state().tab_rect(Tab::Compare).is_none(),
        "the default layout shows the 3D view over the compare tab"
    );
    {
        let doc = h.state_mut().document_mut();
        doc.settings.step = 0.77;
        doc.camera.azimuth_deg = 42.0;
        doc.settings.shading.enabled = !doc.settings.shading.enabled;
    }
    let shading = h.state().document().settings.shading.enabled;
    h.state_mut().focus_tab(Tab::Compare);
    h.run();
    h.state_mut().save_session();
    assert!(state.exists(), "the state is written");
    drop(h);

    let h = start(None);
    let doc = h.state().document();
    assert_eq!(doc.source, voxview::ui::BUILT_IN);
    assert!(
        (doc.settings.step - 0.77).abs() < 1e-12,
        "step {}",
        doc.settings.step
    );
    assert!((doc.camera.azimuth_deg - 42.0).abs() < 1e-9);
    assert_eq!(doc.settings.shading.enabled, shading);
    assert!(
        h.state().tab_rect(Tab::Compare).is_some() && h.state().tab_rect(Tab::View3d).is_none(),
        "the layout comes back with the compare tab in front"
    );
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
    drop(h);

    // A volume on the command line: the layout comes back, the view is that volume's own.
    let h = start(Some("phantom:sphere:24"));
    assert_eq!(h.state().document().source, "phantom:sphere:24");
    assert!((h.state().document().settings.step - 0.77).abs() > 1e-6);
    assert!(h.state().tab_rect(Tab::Compare).is_some());
    drop(h);

    let good = std::fs::read_to_string(&state).expect("state");
    for (what, text) in [
        ("corrupted", "{ this is not json".to_string()),
        ("truncated", good[..good.len() / 2].to_string()),
        (
            "old version",
            good.replacen("\"version\": 1", "\"version\": 0", 1),
        ),
        (
            "a bad view state",
            // The preset text is a JSON string: its line break is written "\n".
            good.replacen("version = 1", "version = 1\\nnonsense = [", 1),
        ),
    ] {
        assert_ne!(text, good, "{what}: the case changes the file");
        std::fs::write(&state, &text).expect("write");
        let h = start(None);
        let errors = h.state().errors();
        assert!(
            errors
                .iter()
                .any(|e| e.contains("stored workstation state was ignored")
                    && e.contains("workstation.json")),
            "{what}: {errors:?}"
        );
        assert_eq!(h.state().document().source, voxview::ui::BUILT_IN, "{what}");
        assert!(
            (h.state().document().settings.step - default_step).abs() < 1e-12,
            "{what}: nothing of it is applied"
        );
        assert!(
            h.state().tab_rect(Tab::View3d).is_some(),
            "{what}: the default layout"
        );
    }
}

/// The compare tab's CPU reference shows its progress and can be cancelled: the GPU shots stay.
#[test]
fn the_compare_reference_shows_progress_and_cancels() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    // A finer step than the default: the reference takes long enough to be seen working.
    h.state_mut().document_mut().settings.step = 0.2;
    h.state_mut().focus_tab(Tab::Compare);
    h.run();
    h.state_mut().run_compare();
    assert!(h.state().compare_busy(), "the methods render first");
    wait_compare_renders(&mut h);
    assert!(
        h.state().compare_busy(),
        "the reference is computed in the background"
    );
    h.step();
    h.step();
    // The checkbox, and the progress bar's "CPU reference N %".
    assert_eq!(
        h.query_all_by_label_contains("CPU reference").count(),
        2,
        "its progress is shown"
    );
    h.get_by_label("Cancel").click();
    h.step();
    assert!(!h.state().compare_busy(), "cancelled");
    h.step();
    assert!(h.query_by_label("Cancel").is_none());
}

/// The compare tab's sweep runs in the background (the window keeps drawing frames), and its
/// table is what `voxview bench` measures on the same settings: the same rows, the same errors
/// to the last digit (the same code, deterministic), times that are real medians.
#[test]
fn the_compare_sweep_matches_bench_and_runs_in_the_background() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    h.state_mut().focus_tab(Tab::Compare);
    h.run();
    h.state_mut().run_sweep([true, false, false], 128);
    assert!(h.state().sweep_busy());
    let mut frames = 0;
    while h.state().sweep_busy() && frames < 20_000 {
        h.step();
        frames += 1;
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert!(!h.state().sweep_busy(), "the sweep finished");
    assert!(frames > 3, "frames went on while it ran: {frames}");
    let csv = h.state().sweep_csv().expect("a table");
    // The same measurement by `voxview bench`'s code on its own device.
    let doc = h.state().document();
    let ctx = voxview::gpu::GpuContext::headless().expect("device");
    let job = voxview::bench::Job {
        name: &doc.volume.name,
        volume: &doc.volume,
        settings: &doc.settings,
        camera: &doc.camera,
    };
    let axes = voxview::bench::Axes {
        methods: &[voxview::method::Method::Raycast],
        sample_at: &[doc.settings.sample_at],
        classification: &[doc.settings.integration],
        sampling: &[doc.settings.sampling],
        gradients: &[doc.settings.shading.gradients],
        shading: &[doc.settings.shading.enabled],
        steps: &[2.0, 1.0, 0.5, 0.25],
    };
    let never = std::sync::atomic::AtomicBool::new(false);
    let rows = voxview::bench::run(&ctx, &job, &axes, (128, 128), 3, &mut |_, _, _| {}, &never)
        .expect("bench");
    let bench_csv = voxview::bench::csv(&rows);
    let cols = |text: &str, keep: &[usize]| -> Vec<Vec<String>> {
        text.lines()
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                keep.iter().map(|&k| f[k].to_string()).collect()
            })
            .collect()
    };
    let header: Vec<&str> = bench_csv
        .lines()
        .next()
        .expect("header")
        .split(',')
        .collect();
    let idx = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let same = [
        idx("method"),
        idx("step_voxels"),
        idx("samples"),
        idx("rmse_lsb"),
        idx("max_lsb"),
        idx("flip_mean"),
    ];
    assert_eq!(
        cols(&csv, &same),
        cols(&bench_csv, &same),
        "{csv}\n{bench_csv}"
    );
    let ms = idx("median_ms");
    for l in csv.lines().skip(1) {
        let t: f64 = l.split(',').nth(ms).expect("ms").parse().expect("number");
        assert!(t > 0.0 && t.is_finite(), "{l}");
    }
    assert_eq!(csv.lines().count(), 5, "a header and four steps");
}

#[test]
fn a_dicom_folder_with_two_series_opens_the_series_picker_and_loads_the_chosen_one() {
    use voxview::volume::io::dicom_export::{Export, write_series};
    use voxview::volume::io::{self, LoadOptions};
    let dir = tempfile::tempdir().expect("tempdir");
    let folder = dir.path().join("study");
    for (uid, number, name, source) in [
        ("1.2.3.9.1", 1, "sphere", "phantom:sphere:20"),
        ("1.2.3.9.2", 2, "blob", "phantom:gaussian:16"),
    ] {
        let v = io::load(source, &LoadOptions::default()).expect("phantom");
        let ex = Export {
            series_uid: uid.into(),
            series_number: number,
            description: name.into(),
            shuffle: Some(number as u64),
            ..Export::default()
        };
        write_series(&v, &folder, &ex).expect("write");
    }
    let mut h = harness(dir.path());
    settle(&mut h);
    let id0 = h.state().document().id;
    h.state_mut().open(&folder.display().to_string());
    wait_loaded(&mut h);
    assert_eq!(
        h.state().series_offered(),
        Some(vec!["sphere".to_string(), "blob".to_string()]),
        "{:?}",
        h.state().errors()
    );
    assert_eq!(
        h.state().document().id,
        id0,
        "nothing loads before a choice"
    );
    // The picker is a window with the series in it.
    let _ = h.get_by_label("Choose a DICOM series");
    h.state_mut().choose_series(1);
    wait_loaded(&mut h);
    settle(&mut h);
    assert_eq!(h.state().series_offered(), None);
    let doc = h.state().document();
    assert_ne!(doc.id, id0);
    assert_eq!(doc.volume.dims(), [16, 16, 16], "{:?}", h.state().errors());
}

#[test]
fn dragging_a_crop_edge_in_a_slice_view_cuts_the_3d_image() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    settle(&mut h);
    let r3d = h.state().view3d_rect().expect("3D view");
    let before_img = crop(&h.render().expect("render"), r3d);
    let doc = h.state().document().clone();
    assert!(doc.settings.crop.is_full());
    h.state_mut().slice_view_mut(Axis::Axial).crop_edit = true; // axial: x across, y down
    h.run();
    let dims = doc.volume.dims();
    let img = h.state().slice_rect(Axis::Axial).expect("axial");
    let map = h.state().slice_view(Axis::Axial).framing.view_map(
        Axis::Axial,
        dims,
        doc.volume.spacing(),
        [f64::from(img.width()), f64::from(img.height())],
    );
    let flip = inspect::view_flip(&doc.volume, Axis::Axial, doc.convention);
    let at = |f: [f64; 2]| {
        let p = map.to_pixel(flip.apply(f));
        img.min + egui::vec2(p[0] as f32, p[1] as f32)
    };
    // The box's right edge (x's upper end), dragged to the middle.
    let (start, end) = (at([1.0, 0.5]), at([0.5, 0.5]));
    h.hover_at(start);
    h.drag_at(start);
    h.step();
    let mut pos = start;
    for k in 1..=6 {
        pos = start + (end - start) * (k as f32 / 6.0);
        h.hover_at(pos);
        h.step();
    }
    h.drop_at(pos);
    settle(&mut h);
    let c = h.state().document().settings.crop;
    let one_point = map.scale[0];
    assert!(
        (c.hi[0] - 0.5).abs() <= 1.5 * one_point && c.lo == [0.0; 3] && c.hi[1..] == [1.0, 1.0],
        "crop after the drag: {c:?}"
    );
    assert_eq!(
        h.state().document().crosshair,
        doc.crosshair,
        "the crosshair stays"
    );
    let after_img = crop(&h.render().expect("render"), r3d);
    let d = mean_abs_diff(&before_img, &after_img);
    assert!(d > 0.5, "3D image changed by {d:.3} levels on average");
    // A drag away from every edge moves the crosshair, not the crop.
    let inside = at([0.25, 0.3]);
    h.hover_at(inside);
    h.drag_at(inside);
    h.step();
    h.hover_at(inside + egui::vec2(3.0, 3.0));
    h.step();
    h.drop_at(inside + egui::vec2(3.0, 3.0));
    h.run();
    assert_eq!(h.state().document().settings.crop, c, "the crop stays");
    assert_ne!(
        h.state().document().crosshair,
        doc.crosshair,
        "the crosshair moved"
    );
}

#[test]
fn clip_here_in_a_slice_view_cuts_the_3d_image_and_shows_the_plane_everywhere() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    settle(&mut h);
    let r3d = h.state().view3d_rect().expect("3D view");
    let before = h.render().expect("render");
    let doc = h.state().document().clone();
    assert!(doc.settings.clip.is_empty());
    // The coronal view's button: the "clip here" just above its image.
    let img = h.state().slice_rect(Axis::Coronal).expect("coronal");
    let buttons: Vec<egui::Rect> = h.get_all_by_label("clip here").map(|n| n.rect()).collect();
    assert_eq!(buttons.len(), 3, "one in each slice view");
    let mine = buttons
        .iter()
        .copied()
        .filter(|r| r.center().x >= img.left() && r.center().x <= img.right())
        .filter(|r| r.bottom() <= img.top() + 1.0)
        .min_by(|a, b| (img.top() - a.bottom()).total_cmp(&(img.top() - b.bottom())))
        .expect("the coronal view's button");
    h.get_all_by_label("clip here")
        .find(|n| n.rect() == mine)
        .expect("button")
        .click();
    settle(&mut h);
    let d = h.state().document().clone();
    assert_eq!(d.settings.clip.planes.len(), 1, "a plane was added");
    let plane = d.settings.clip.planes[0];
    let (n, off) = plane.unit();
    // Perpendicular to the coronal slices (volume y) through the crosshair's slice centre,
    // the side towards the camera cut away.
    let geo = voxview::render::BoxGeometry::of(&d.volume);
    let y = (d.crosshair[1] as f64 + 0.5) * geo.spacing.y - geo.half.y;
    assert!(
        n.x == 0.0 && n.z == 0.0 && (n.y.abs() - 1.0).abs() < 1e-12,
        "{plane:?}"
    );
    assert!((off - n.y * y).abs() < 1e-9, "{plane:?} at y = {y}");
    let eye = d.camera.frame(geo.radius(), 1, 1).eye;
    assert!(n.dot(eye) > off, "the camera's side is cut away");
    let after = h.render().expect("render");
    let diff = mean_abs_diff(&crop(&before, r3d), &crop(&after, r3d));
    assert!(
        diff > 0.5,
        "3D image changed by {diff:.3} levels on average"
    );
    // The plane is drawn: its face outlined in 3D, its line across the axial and sagittal
    // views (not in the coronal view, which lies in it).
    let colour = voxview::ui::CLIP_COLOUR;
    let count = |img: &image::RgbaImage, rect: egui::Rect| {
        crop(img, rect)
            .chunks(4)
            .filter(|p| {
                (i32::from(p[0]) - i32::from(colour.r())).abs() <= 8
                    && (i32::from(p[1]) - i32::from(colour.g())).abs() <= 8
                    && (i32::from(p[2]) - i32::from(colour.b())).abs() <= 8
            })
            .count()
    };
    for (name, rect) in [
        ("3D", r3d),
        ("axial", h.state().slice_rect(Axis::Axial).expect("axial")),
        (
            "sagittal",
            h.state().slice_rect(Axis::Sagittal).expect("sagittal"),
        ),
    ] {
        let (was, now) = (count(&before, rect), count(&after, rect));
        assert!(
            now > was + 20,
            "{name}: {was} → {now} plane-coloured pixels"
        );
    }
    let coronal = h.state().slice_rect(Axis::Coronal).expect("coronal");
    assert!(count(&after, coronal) <= count(&before, coronal) + 5);
    // Capping closes the cut: the cut face shows the values there (the default TF's opacity
    // is low, so the change is in the face's pixels, not everywhere).
    h.state_mut().document_mut().settings.clip.cap = true;
    settle(&mut h);
    let capped = h.render().expect("render");
    let changed = crop(&after, r3d)
        .chunks(4)
        .zip(crop(&capped, r3d).chunks(4))
        .filter(|(a, b)| (0..3).any(|k| a[k].abs_diff(b[k]) > 8))
        .count();
    eprintln!("capping changed {changed} pixels of the 3D view");
    assert!(
        changed > 300,
        "capping changed {changed} pixels of the 3D view"
    );
}

#[test]
fn adding_gradient_opacity_points_in_the_tf_editor_changes_the_3d_image() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    settle(&mut h);
    let r3d = h.state().view3d_rect().expect("3D view");
    let before = crop(&h.render().expect("render"), r3d);
    assert!(h.state().document().settings.gradient_opacity.is_off());
    // The section lies below the shading controls: scrolled into view first.
    for _ in 0..2 {
        h.get_by_label("Add point").scroll_to_me();
        settle(&mut h);
        h.get_by_label("Add point").click();
        settle(&mut h);
    }
    let g = h.state().document().settings.gradient_opacity.clone();
    assert_eq!(g.points.len(), 2, "{g:?}");
    assert_eq!((g.points[0].gradient, g.points[0].factor), (0.0, 0.0));
    assert!(
        g.points[1].gradient > 0.0 && g.points[1].factor == 1.0,
        "{g:?}"
    );
    let after = crop(&h.render().expect("render"), r3d);
    let d = mean_abs_diff(&before, &after);
    assert!(d > 0.2, "3D image changed by {d:.3} levels on average");
    h.get_by_label("Off").scroll_to_me();
    settle(&mut h);
    h.get_by_label("Off").click();
    settle(&mut h);
    assert!(h.state().document().settings.gradient_opacity.is_off());
}

/// A volume chosen within a file (a 4D NIfTI's second volume) comes back as that volume on the
/// next start, not as the file's first.
#[test]
fn the_workstation_remembers_which_volume_of_a_file_was_open() {
    let dir = tempfile::tempdir().expect("tempdir");
    let state = dir.path().join("workstation.json");
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/nifti/n1-4d.nii")
        .display()
        .to_string();
    let mut l = launch(Some(&file), dir.path());
    l.session_file = Some(state.clone());
    l.load.timepoint = Some(2);
    let mut h = harness_with(l);
    h.run();
    let first = h.state().document().volume.clone();
    assert_eq!(h.state().document().timepoint, Some(2));
    assert!(
        first.note().is_some_and(|n| n.contains("volume 2")),
        "{:?}",
        first.note()
    );
    h.state_mut().save_session();
    drop(h);

    let mut l = launch(None, dir.path());
    l.session_file = Some(state.clone());
    let mut h = harness_with(l);
    h.run();
    let doc = h.state().document();
    assert_eq!(doc.source, file);
    assert_eq!(doc.timepoint, Some(2), "the timepoint is remembered");
    assert_eq!(
        doc.volume.data(),
        first.data(),
        "the same volume of the file"
    );
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
}

#[test]
fn a_2d_tf_widget_added_and_dragged_in_the_tf_editor_changes_the_3d_image() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    settle(&mut h);
    let r3d = h.state().view3d_rect().expect("3D view");
    let plain = crop(&h.render().expect("render"), r3d);
    assert!(h.state().document().settings.tf2d.is_off());
    // The value × gradient plot: its histogram is built in the background once it is shown,
    // and a widget added after it spans the histogram's gradients (before it, a guess from the
    // value range; the test waits for it, so it sees one path).
    click_label(&mut h, "value × gradient");
    for _ in 0..400 {
        if h.state().gradient_histogram().is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
        h.step();
    }
    let hist = h.state().gradient_histogram().expect("histogram built");
    assert!(hist.gradient_top > 0.0 && hist.max_count > 0);
    let top = hist.gradient_top;
    click_label(&mut h, "Add triangle");
    let tf0 = h.state().document().settings.tf2d.clone();
    assert_eq!(tf0.widgets.len(), 1, "{tf0:?}");
    assert_eq!(
        tf0.gradient_max, top,
        "the plot's gradient axis is the histogram's"
    );
    let added = crop(&h.render().expect("render"), r3d);
    // The phantom's skull boundary, a thin shell: pixels changed by more than 8 levels.
    let changed = |a: &[u8], b: &[u8]| {
        a.chunks(3)
            .zip(b.chunks(3))
            .filter(|(p, q)| p.iter().zip(*q).any(|(x, y)| x.abs_diff(*y) > 8))
            .count()
    };
    let n_add = changed(&plain, &added);
    assert!(
        n_add > 100,
        "adding the widget changed {n_add} pixels of the 3D image"
    );
    // Drag the widget to the left, from the skull's boundary (values 0.35 … 0.65) to the
    // brain's and the ventricles' (0 … 0.3): its values move, the 3D image changes.
    let start = h.state().tf2d_widget_pos(0).expect("widget drawn");
    drag_by(&mut h, start, egui::vec2(-14.0, 0.0), 12);
    let tf1 = h.state().document().settings.tf2d.clone();
    let (w0, w1) = (tf0.widgets[0], tf1.widgets[0]);
    assert!(
        w1.value[1] < w0.value[1] - 0.2,
        "dragged left: {:?} → {:?}",
        w0.value,
        w1.value
    );
    assert!(
        (w1.value[3] - w1.value[0] - (w0.value[3] - w0.value[0])).abs() < 1e-9,
        "moved, not reshaped"
    );
    assert_eq!(
        w1.gradient, w0.gradient,
        "a horizontal drag keeps the gradient range"
    );
    let moved = crop(&h.render().expect("render"), r3d);
    let n_moved = changed(&added, &moved);
    eprintln!("2D TF: adding changed {n_add} pixels, dragging {n_moved}");
    assert!(
        n_moved > 1000,
        "dragging the widget changed {n_moved} pixels of the 3D image"
    );
    // The triangle's apex (b = c) drags as one: both move, the base stays.
    let apex = h.state().tf2d_handle_pos(0, 1).expect("apex drawn");
    drag_by(&mut h, apex, egui::vec2(6.0, 0.0), 4);
    let w2 = h.state().document().settings.tf2d.widgets[0];
    assert!(
        w2.value[1] > w1.value[1] && w2.value[1] == w2.value[2],
        "apex moved right as one: {:?} → {:?}",
        w1.value,
        w2.value
    );
    assert_eq!(
        (w2.value[0], w2.value[3]),
        (w1.value[0], w1.value[3]),
        "the base stays"
    );
    click_label(&mut h, "Remove widgets");
    assert!(h.state().document().settings.tf2d.is_off());
}

/// Step (a few milliseconds apart) until the compare tab's methods have rendered; the frames
/// stepped.
fn wait_compare_renders(h: &mut Harness<'static, App>) -> usize {
    let mut frames = 0;
    while h.state().compare_renders().is_some() && frames < 20_000 {
        h.step();
        frames += 1;
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert!(
        h.state().compare_renders().is_none(),
        "the renders finished"
    );
    frames
}

/// The compare tab renders its methods in the background (a warm-up and the timed runs of
/// each), so the window goes on drawing frames, with a progress bar; each image is the one the
/// window's own GPU makes of the same request, bit for bit; Cancel keeps the images made so far.
#[test]
fn the_compare_tab_renders_in_the_background_and_cancels() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(dir.path());
    h.state_mut().focus_tab(Tab::Compare);
    h.run();
    h.state_mut().run_compare();
    let (done, total) = h.state().compare_renders().expect("queued");
    assert_eq!(
        (done, total),
        (0, 3 * 6),
        "three methods, a warm-up and five timed runs each"
    );
    assert!(
        h.state().compare_shots().is_empty(),
        "nothing rendered in the call itself"
    );
    // Frames go on while the first method renders, and show the progress.
    let mut frames = 0;
    let mut progress_shown = false;
    while h.state().compare_shots().is_empty() && frames < 20_000 {
        h.step();
        frames += 1;
        progress_shown |= h.query_all_by_label_contains("rendering ").count() >= 1;
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert!(frames > 3, "frames went on while it rendered: {frames}");
    assert!(progress_shown, "its progress is shown");
    assert!(h.state().compare_busy(), "two methods still to render");
    h.get_by_label("Cancel").click();
    h.step();
    assert!(
        h.state().compare_renders().is_none() && !h.state().compare_busy(),
        "cancelled"
    );
    let shots = h.state().compare_shots();
    assert_eq!(shots.len(), 1, "the finished image stays");
    assert!(shots[0].1.is_finite() && shots[0].1 > 0.0, "{shots:?}");
    // Render again: every method, each the image the window's GPU renders of its request.
    h.state_mut().run_compare();
    let frames = wait_compare_renders(&mut h);
    assert!(frames > 3, "frames went on while it rendered: {frames}");
    assert_eq!(h.state().compare_shots().len(), 3);
    let doc = h.state().document();
    for (i, m) in voxview::method::Method::VOLUME_GPU.into_iter().enumerate() {
        let req = voxview::gpu::scene::RenderRequest::new(
            m,
            doc.settings.clone(),
            doc.camera,
            (256, 256),
        );
        let (window, _) = h.state().render_on_window_gpu(&req).expect("window render");
        let shot = h.state().compare_shot_image(i).expect("shot");
        assert!(window.iter().any(|&v| v > 40), "{m:?} shows something");
        assert!(
            shot == window.as_slice(),
            "{m:?}: the shot is the window's image"
        );
    }
}

/// An OME-Zarr store whose finest level does not fit the memory limit opens as its overview
/// level (the slice views, the histogram and the slicing methods draw it) and the 3D view ray
/// casts every level by bricks: they stream in over frames, the view settles with every wanted
/// brick resident at the finest level, the image refined in bands is the one-shot image pixel
/// for pixel, and it is not the overview's image; a slicing method draws the overview level.
#[test]
fn a_store_over_the_memory_limit_is_ray_cast_by_bricks_from_every_level() {
    use voxview::volume::io::{self, LoadOptions, zarr};
    let dir = tempfile::tempdir().expect("tempdir");
    let v = io::load("phantom:marschner-lobb:64", &LoadOptions::default()).expect("phantom");
    let store = dir.path().join("ml.zarr");
    let written = zarr::write(
        &v,
        &store,
        &zarr::WriteOptions {
            chunk: 16,
            ..zarr::WriteOptions::default()
        },
    )
    .expect("write the store");
    assert_eq!(written.levels.len(), 3, "64³, 32³, 16³");
    let mut l = launch(Some(store.to_str().expect("utf-8")), dir.path());
    // Level 0 (1 MiB of f32) does not fit; level 1 (128 KiB) does.
    l.load.max_bytes = 512 << 10;
    let mut h = harness_with(l);
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
    assert_eq!(h.state().document().volume.dims(), [32, 32, 32]);
    let note = h.state().bricks_note().expect("bricked").to_string();
    assert!(
        note.contains("3 levels") && note.contains("64×64×64"),
        "{note}"
    );
    // Stream until every wanted brick is resident and the full-quality image is refined.
    for _ in 0..2000 {
        h.step();
        let _ = h.render().expect("render");
        let s = h.state().render_stats();
        if s.bricks.is_some_and(|b| b.settled) && s.refining.is_none() && s.renders > 0 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    settle(&mut h);
    let stats = h.state().render_stats();
    let b = stats.bricks.expect("the 3D view ray casts bricks");
    assert!(
        b.wanted > 0 && b.resident == b.wanted && b.failed == 0 && b.over_budget == 0,
        "{b:?}"
    );
    assert!(
        (b.step_factor - 1.0).abs() < 1e-12,
        "the view reaches the finest level: {b:?}"
    );
    let r = h.state().view3d_rect().expect("3D view");
    assert_eq!(
        stats.last_size,
        (r.width().round() as u32, r.height().round() as u32)
    );
    let inner = egui::Rect::from_min_max(r.min, egui::pos2(r.max.x, r.max.y - 24.0)).shrink(2.0);
    let banded = crop(&h.render().expect("render"), inner);
    // The same view in one shot.
    h.state_mut().set_progressive(false);
    h.state_mut().document_mut().camera.azimuth_deg += 1.0;
    settle(&mut h);
    h.state_mut().document_mut().camera.azimuth_deg -= 1.0;
    settle(&mut h);
    let one_shot = crop(&h.render().expect("render"), inner);
    assert!(
        banded == one_shot,
        "the refined image is the one-shot image"
    );
    // The overview level alone: another image.
    h.state_mut().set_bricked(false);
    settle(&mut h);
    assert!(h.state().render_stats().bricks.is_none());
    let overview = crop(&h.render().expect("render"), inner);
    let differing = overview
        .chunks(3)
        .zip(banded.chunks(3))
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        differing > banded.len() / 3 / 100,
        "the overview level draws another image: {differing} pixels differ"
    );
    // The axial view, zoomed in, shows level 0 around the crosshair: the four level-0 voxels
    // inside the overview's voxel at the crosshair get their own greys, ordered as their values.
    {
        let sv = h.state_mut().slice_view_mut(Axis::Axial);
        sv.framing.zoom = 4.0;
        sv.nearest = true;
    }
    h.state_mut().document_mut().crosshair = [16, 16, 16];
    for _ in 0..2000 {
        h.step();
        let _ = h.render().expect("render");
        if h.state().render_stats().slice_details[0] == Some((0, true)) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    settle(&mut h);
    assert_eq!(
        h.state().render_stats().slice_details[0],
        Some((0, true)),
        "the axial view shows level 0"
    );
    let img = h.render().expect("render");
    let rect = h.state().slice_rect(Axis::Axial).expect("axial view");
    let map = h.state().slice_view(Axis::Axial).framing.view_map(
        Axis::Axial,
        [32, 32, 32],
        h.state().document().volume.spacing(),
        [f64::from(rect.width()), f64::from(rect.height())],
    );
    // The overview's slice 16 (of 32) is level 0's slice 33 (nearest to its centre, 32.5).
    let z0 = 33;
    let mut samples = Vec::new();
    for (x, y) in [(32, 32), (33, 32), (32, 33), (33, 33)] {
        let f = [(f64::from(x) + 0.5) / 64.0, (f64::from(y) + 0.5) / 64.0];
        let p = map.to_pixel(f);
        let px = img.get_pixel(
            (f64::from(rect.left()) + p[0]) as u32,
            (f64::from(rect.top()) + p[1]) as u32,
        );
        samples.push((v.value(x as usize, y as usize, z0), px.0[0]));
    }
    let greys: std::collections::BTreeSet<u8> = samples.iter().map(|s| s.1).collect();
    assert!(
        greys.len() > 1,
        "level 0's voxels differ on screen: {samples:?}"
    );
    for a in &samples {
        for b in &samples {
            if a.1 < b.1 {
                assert!(
                    a.0 < b.0,
                    "greys ordered as the level-0 values: {samples:?}"
                );
            }
        }
    }
    // A slicing method draws the overview level, bricks or not.
    h.state_mut().set_bricked(true);
    let before = h.state().render_stats().renders;
    h.state_mut().document_mut().method = voxview::method::Method::SliceView;
    settle(&mut h);
    let s = h.state().render_stats();
    assert!(s.renders > before && s.bricks.is_none(), "{s:?}");
}
