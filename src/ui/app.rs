//! The workstation app: the document (volume and view state), the dock layout, menus, the
//! status bar, presets and the frame loop.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use eframe::egui;
use egui_dock::{DockArea, DockState, NodeIndex, TabViewer};

use super::context::TabContext;
use super::files::Files;
use super::launch::{BUILT_IN, Launch};
use super::scene::{self, Gpu, RenderStats, SharedGpu};
use super::slices::SliceView;
use super::surface::SurfaceWatch;
use super::tab::{Status, Tab, fmt_value, slot};
use super::view3d::View3d;
use super::{compare, screenshot, tf_editor};
pub use crate::document::{Document, History};
use crate::gpu::GpuContext;
use crate::gpu::scene::RenderRequest;
use crate::inspect::Axis;
use crate::transfer::preset::{self, Preset};
use crate::volume::Volume;
use crate::volume::io::LoadOptions;

/// Every tab's own state.
pub struct Tabs {
    pub view3d: View3d,
    /// The axial, coronal and sagittal views, by slot.
    pub slices: [SliceView; 3],
    pub tf: tf_editor::TfEditor,
    pub compare: compare::Compare,
}

impl Tabs {
    /// The tabs for a new document.
    #[must_use]
    pub fn new(doc: &Document) -> Self {
        Self {
            view3d: View3d::default(),
            slices: [Axis::Axial, Axis::Coronal, Axis::Sagittal].map(SliceView::new),
            tf: tf_editor::TfEditor::new(doc),
            compare: compare::Compare::default(),
        }
    }
}

/// The workstation.
pub struct App {
    pub(super) gpu: Option<SharedGpu>,
    pub(super) doc: Document,
    pub(super) dock: DockState<Tab>,
    pub(super) next_id: u64,
    pub(super) presets_dir: PathBuf,
    pub(super) presets: Vec<(PathBuf, Preset)>,
    pub(super) files: Files,
    pub(super) status: Status,
    /// Errors shown in a window until dismissed.
    pub(super) errors: Vec<String>,
    /// The tabs, each with its own state.
    pub(super) tabs: Tabs,
    /// The TF editor's selected control point (the slice views add and select points).
    pub(super) tf_selected: Option<usize>,
    pub(super) shots: screenshot::Shots,
    /// The user is dragging something that changes the 3D image (coarse rendering).
    pub(super) interacting: bool,
    pub(super) interacting_last_frame: bool,
    /// Where each visible tab was drawn this frame (points).
    pub(super) tab_rects: Vec<(Tab, egui::Rect)>,
    pub(super) show_help: bool,
    pub(super) preset_name_edit: String,
    pub(super) ctx: egui::Context,
    /// Undo and redo of the render state (settings, method, window/level).
    pub(super) history: History,
    /// When the last frame started, and how long the one before took (ms).
    pub(super) frame_start: Option<std::time::Instant>,
    pub(super) last_frame_ms: f64,
    /// Where the workstation's state is remembered between runs.
    pub(super) session_file: Option<PathBuf>,
    /// What the 3D view ray casts by bricks, when the open volume is a store's overview level.
    pub(super) bricks_note: Option<String>,
    /// What the window's surface has been through (shared with the device's error handler),
    /// and the configuration it runs with (the first frame's).
    surface: Arc<SurfaceWatch>,
    surface_config: Option<eframe::egui_wgpu::SurfaceConfig>,
}

impl App {
    /// Make the app in eframe's creation context (its wgpu render state gives the device).
    pub fn new(cc: &eframe::CreationContext<'_>, launch: Launch) -> Self {
        // The window's background is the frame's clear (`clear_color`), not egui's panels.
        cc.egui_ctx
            .all_styles_mut(|s| s.visuals.panel_fill = egui::Color32::TRANSPARENT);
        let surface = Arc::new(SurfaceWatch::default());
        let gpu = cc.wgpu_render_state.as_ref().map(|rs| {
            let watch = surface.clone();
            rs.device
                .on_uncaptured_error(Arc::new(move |e: wgpu::Error| watch.on_error(e)));
            let ctx = GpuContext::from_device(
                Arc::new(rs.device.clone()),
                Arc::new(rs.queue.clone()),
                rs.adapter.get_info(),
            );
            let mut gpu = Gpu::new(ctx, rs.target_format);
            gpu.repaint = Some(cc.egui_ctx.clone());
            Arc::new(std::sync::Mutex::new(gpu))
        });
        let (presets, preset_errors) = load_presets(&launch.presets_dir);
        let mut errors = preset_errors;
        if gpu.is_none() {
            errors
                .push("no wgpu render state: the workstation needs eframe's wgpu renderer".into());
        }
        // What the last run left: the layout always; the volume and its view state when this
        // run names neither a volume nor a preset. A broken file is ignored, with a message.
        let restored = launch.session_file.as_deref().and_then(|path| {
            super::session::Session::load(path)
                .map_err(|e| errors.push(format!("the stored workstation state was ignored: {e}")))
                .ok()
                .flatten()
        });
        // The restored volume's own series and timepoint (the command line's options else).
        let mut load = launch.load.clone();
        let (restored_dock, restored_view) = match restored {
            Some(r) if launch.source.is_none() && launch.preset.is_none() => {
                load.series = r.series;
                load.timepoint = r.timepoint;
                (Some(r.dock), Some((r.source, r.preset)))
            }
            Some(r) => (Some(r.dock), None),
            None => (None, None),
        };
        // The volume to start on; the built-in one when the given file fails (its error shown).
        let source = launch
            .source
            .clone()
            .or_else(|| restored_view.as_ref().map(|(s, _)| s.clone()))
            .unwrap_or_else(|| BUILT_IN.to_string());
        let requested = source.clone();
        let mut store = None;
        let volume = match crate::volume::io::load_with_store(&source, &load) {
            Ok((v, s)) => {
                store = s;
                Ok((v, source.clone()))
            }
            Err(e) => {
                errors.push(format!("{e}"));
                crate::volume::io::load(BUILT_IN, &LoadOptions::default())
                    .map(|v| (v, BUILT_IN.to_string()))
            }
        };
        let (volume, source) = volume.unwrap_or_else(|e| {
            // The built-in phantom does not fail to generate; an empty voxel if it ever did.
            errors.push(format!("{e}"));
            (
                Volume::new(
                    "empty",
                    [1, 1, 1],
                    crate::volume::VoxelData::F32(vec![0.0]),
                    crate::volume::ValueMap::IDENTITY,
                    crate::volume::Placement::default(),
                ),
                "empty".into(),
            )
        });
        let mut doc = Document::new(Arc::new(volume), 1, source.clone(), &presets);
        if doc.source == requested {
            doc.series = load.series.clone();
            doc.timepoint = load.timepoint;
        }
        if let Some(g) = &gpu
            && let Err(e) = scene::lock(g).set_volume(doc.id, &doc.volume, None)
        {
            errors.push(format!("cannot upload the volume to the GPU: {e}"));
        }
        let mut files = Files::new(launch.recent_file.clone());
        files.max_bytes = launch.load.max_bytes;
        files.gpu = gpu.as_ref().map(|g| scene::lock(g).ctx.clone());
        if launch.source.is_some() && !source.starts_with("phantom:") {
            files.remember(&source);
        }
        let dock = if launch
            .automation
            .as_ref()
            .is_some_and(super::launch::Automation::all_visible)
        {
            all_visible_layout()
        } else {
            restored_dock.unwrap_or_else(default_layout)
        };
        let tabs = Tabs::new(&doc);
        let launch_preset = launch.preset.clone();
        let mut app = Self {
            gpu,
            preset_name_edit: doc
                .preset_name
                .clone()
                .unwrap_or_else(|| "my preset".into()),
            tabs,
            tf_selected: None,
            doc,
            dock,
            next_id: 2,
            presets_dir: launch.presets_dir,
            presets,
            files,
            status: Status::default(),
            errors,
            shots: screenshot::Shots::new(launch.screenshot_dir),
            interacting: false,
            interacting_last_frame: false,
            tab_rects: Vec::new(),
            show_help: false,
            ctx: cc.egui_ctx.clone(),
            frame_start: None,
            last_frame_ms: 0.0,
            history: History::default(),
            session_file: launch.session_file,
            bricks_note: None,
            surface,
            surface_config: None,
        };
        if let Some(note) = app.doc.volume.note() {
            app.status.text = format!("{}: {note}", app.doc.source);
        }
        if let Some(store) = store {
            app.attach_bricks(store);
        }
        if let Some(p) = &launch_preset {
            app.load_preset(p);
        }
        // The last run's view state, on the volume it was made for (not on the built-in volume
        // when that one failed to open).
        if let Some((s, p)) = restored_view
            && s == app.doc.source
        {
            app.doc.apply_preset(&p);
            app.preset_name_edit = p.name.clone();
            app.tabs.tf = tf_editor::TfEditor::new(&app.doc);
            app.history.reset(&app.doc);
        }
        app
    }

    /// Remember the layout, the volume and its view state for the next run (atomically; a
    /// failure is shown, the old file stays).
    pub fn save_session(&mut self) {
        let Some(path) = self.session_file.clone() else {
            return;
        };
        let session =
            self.doc
                .to_preset("last session")
                .to_toml()
                .map(|preset| super::session::Session {
                    version: super::session::SESSION_VERSION,
                    dock: self.dock.clone(),
                    source: self.doc.source.clone(),
                    series: self.doc.series.clone(),
                    timepoint: self.doc.timepoint,
                    preset,
                });
        if let Err(e) = session.and_then(|s| s.save(&path)) {
            self.errors
                .push(format!("cannot remember the workstation state: {e}"));
        }
    }

    /// The open document.
    #[must_use]
    pub fn document(&self) -> &Document {
        &self.doc
    }

    /// The open document, to change (the next frame shows the change).
    pub fn document_mut(&mut self) -> &mut Document {
        &mut self.doc
    }

    /// Rendering counters.
    #[must_use]
    pub fn render_stats(&self) -> RenderStats {
        scene::stats(self.gpu.as_ref())
    }

    /// The open volume's GPU scene counters, where there is a GPU.
    #[must_use]
    pub fn scene_stats(&self) -> Option<crate::gpu::scene::SceneStats> {
        scene::lock(self.gpu.as_ref()?).scene_stats()
    }

    /// The LUT the GPU holds now (entries over the volume's range), from the settings it was
    /// uploaded for; `None` before the first 3D rendering.
    #[must_use]
    pub fn gpu_lut(&self) -> Option<Vec<[f32; 4]>> {
        let g = scene::lock(self.gpu.as_ref()?);
        Some(
            g.classification()?
                .lut(self.doc.volume.range(), crate::gpu::classify::LUT_SIZE),
        )
    }

    /// Where a tab was drawn in the last frame (points), if visible.
    #[must_use]
    pub fn tab_rect(&self, tab: Tab) -> Option<egui::Rect> {
        self.tab_rects
            .iter()
            .find(|(t, _)| *t == tab)
            .map(|(_, r)| *r)
    }

    /// The value range the TF editor shows, when zoomed in.
    #[must_use]
    pub fn tf_view(&self) -> Option<[f64; 2]> {
        self.tabs.tf.view
    }

    /// Where the 3D image was drawn in the last frame (points).
    #[must_use]
    pub fn view3d_rect(&self) -> Option<egui::Rect> {
        self.tabs.view3d.rect
    }

    /// Where the slice image of `axis` was drawn in the last frame (points).
    #[must_use]
    pub fn slice_rect(&self, axis: Axis) -> Option<egui::Rect> {
        self.tabs.slices[slot(axis)].rect
    }

    /// Where the editor drew transfer-function control point `i` in the last frame.
    #[must_use]
    pub fn tf_point_pos(&self, i: usize) -> Option<egui::Pos2> {
        self.tabs.tf.point_pos(&self.doc, i)
    }

    /// Where the centre of 2D transfer function widget `i` was drawn in the last frame (the TF
    /// editor's value × gradient plot), if it was.
    #[must_use]
    pub fn tf2d_widget_pos(&self, i: usize) -> Option<egui::Pos2> {
        if !self.tabs.tf.two_d_plot {
            return None;
        }
        self.tabs.tf.two_d.widget_pos(&self.doc.settings.tf2d, i)
    }

    /// Whether the TF editor shows its value × gradient plot and its histogram is not built yet.
    #[must_use]
    pub fn gradient_histogram_building(&self) -> bool {
        self.tabs.tf.two_d_plot && self.tabs.tf.two_d.histogram().is_none()
    }

    /// Where handle `k` (value corner a, b, c or d) of 2D transfer function widget `i` was drawn
    /// in the last frame, if it was.
    #[must_use]
    pub fn tf2d_handle_pos(&self, i: usize, k: usize) -> Option<egui::Pos2> {
        if !self.tabs.tf.two_d_plot {
            return None;
        }
        self.tabs.tf.two_d.handle_pos(&self.doc.settings.tf2d, i, k)
    }

    /// The value × gradient histogram of the TF editor, once built.
    #[must_use]
    pub fn gradient_histogram(
        &self,
    ) -> Option<&crate::volume::gradient_histogram::GradientHistogram> {
        self.tabs.tf.two_d.histogram()
    }

    /// Undo the last finished edit of the render state; false when there is none.
    pub fn undo(&mut self) -> bool {
        self.history.record(&self.doc);
        self.history.step(&mut self.doc, true)
    }

    /// Redo the last undone edit; false when there is none.
    pub fn redo(&mut self) -> bool {
        self.history.step(&mut self.doc, false)
    }

    /// Start opening a file or phantom address (raw files ask for their layout first); the
    /// volume changes when the load succeeds.
    pub fn open(&mut self, source: &str) {
        self.files.open_guess(source.to_string());
    }

    /// The context a tab draws with, and the tabs.
    pub(super) fn context(&mut self) -> (TabContext<'_>, &mut Tabs) {
        (
            TabContext {
                doc: &mut self.doc,
                gpu: self.gpu.as_ref(),
                shots: &self.shots,
                status: &mut self.status,
                tf_selected: &mut self.tf_selected,
                interacting: &mut self.interacting,
                interacting_last_frame: self.interacting_last_frame,
                last_frame_ms: self.last_frame_ms,
            },
            &mut self.tabs,
        )
    }

    /// Start rendering every chosen method in the compare tab, in the background (and the
    /// reference after them when asked).
    pub fn run_compare(&mut self) {
        let (cx, tabs) = self.context();
        tabs.compare.run(&cx);
    }

    /// A slice view's own state (framing, sampling, ruler).
    #[must_use]
    pub fn slice_view(&self, axis: Axis) -> &SliceView {
        &self.tabs.slices[slot(axis)]
    }

    /// A slice view's own state, to change.
    pub fn slice_view_mut(&mut self, axis: Axis) -> &mut SliceView {
        &mut self.tabs.slices[slot(axis)]
    }

    /// Whether a volume is being loaded.
    #[must_use]
    pub fn loading(&self) -> bool {
        self.files.loading.is_some() || self.files.scanning.is_some()
    }

    /// Whether the open volume's gradient volume is being built beside the window (its 3D
    /// view shades with gradients computed on the fly meanwhile).
    #[must_use]
    pub fn gradients_coming(&self) -> bool {
        self.gpu
            .as_ref()
            .is_some_and(|g| scene::lock(g).gradients_coming())
    }

    /// The fraction of that gradient volume built, while it is built.
    #[must_use]
    pub fn gradients_progress(&self) -> Option<f32> {
        scene::lock(self.gpu.as_ref()?).gradients_progress()
    }

    /// How far the load under way is, once its loader knows how much there is to read.
    #[must_use]
    pub fn loading_progress(&self) -> Option<f32> {
        self.files.loading.as_ref()?.progress.fraction()
    }

    /// The status bar's message.
    #[must_use]
    pub fn status_text(&self) -> &str {
        &self.status.text
    }

    /// Open series `n` (0-based) from the DICOM series picker, as its Open button does.
    pub fn choose_series(&mut self, n: usize) {
        self.files.open_series(n);
    }

    /// The series the DICOM series picker offers (their labels), when it is open.
    #[must_use]
    pub fn series_offered(&self) -> Option<Vec<String>> {
        self.files.picker.as_ref().map(|p| {
            p.scan
                .series
                .iter()
                .map(|s| s.description.clone())
                .collect()
        })
    }

    /// Take a screenshot of a tab (the whole window for `None`) into the screenshot folder;
    /// written when the frame after next arrives.
    pub fn screenshot(&mut self, tab: Option<Tab>) {
        let rect = tab.and_then(|t| self.tab_rect(t));
        self.shots.request(&self.ctx, tab, rect);
    }

    /// The screenshots written so far.
    #[must_use]
    pub fn screenshots_written(&self) -> &[PathBuf] {
        &self.shots.written
    }

    /// The window surface's raced configurations and the errors of frames dropped for them.
    #[must_use]
    pub fn surface_counts(&self) -> (u64, u64) {
        self.surface.counts()
    }

    /// Screenshots written or failed so far.
    #[must_use]
    pub fn screenshots_done(&self) -> usize {
        self.shots.done
    }

    /// Write screenshots into `dir` from now on.
    pub fn set_screenshot_dir(&mut self, dir: PathBuf) {
        self.shots.dir = dir;
    }

    /// Take a screenshot of `rect` (the whole window for `None`) named `file_name`, with the
    /// state of `tab` embedded.
    pub fn screenshot_named(&self, tab: Option<Tab>, rect: Option<egui::Rect>, file_name: &str) {
        self.shots.request_named(&self.ctx, tab, rect, file_name);
    }

    /// Where each visible tab was drawn in the last frame (points).
    #[must_use]
    pub fn tab_rects(&self) -> &[(Tab, egui::Rect)] {
        &self.tab_rects
    }

    /// The compare tab's renders done and to do, while its methods render.
    #[must_use]
    pub fn compare_renders(&self) -> Option<(usize, usize)> {
        self.tabs.compare.renders()
    }

    /// The compare tab's finished images: each method's name and median time (ms).
    #[must_use]
    pub fn compare_shots(&self) -> Vec<(String, f64)> {
        self.tabs
            .compare
            .shots
            .iter()
            .map(|s| (s.name.clone(), s.ms))
            .collect()
    }

    /// The compare tab's finished image `i` (8-bit RGBA, opaque).
    #[must_use]
    pub fn compare_shot_image(&self, i: usize) -> Option<&[u8]> {
        self.tabs.compare.shots.get(i).map(|s| s.rgba.as_slice())
    }

    /// `req` rendered on the window's GPU and read back as 8-bit RGBA (opaque), with its wall
    /// time in milliseconds; `None` without a GPU or a volume.
    #[must_use]
    pub fn render_on_window_gpu(&self, req: &RenderRequest) -> Option<(Vec<u8>, f64)> {
        scene::lock(self.gpu.as_ref()?).render_rgba8(req)
    }

    /// Whether the compare tab is still working (its renders or its CPU reference).
    #[must_use]
    pub fn compare_busy(&self) -> bool {
        self.tabs.compare.busy()
    }

    /// Start the compare tab's time-against-error sweep of these methods (ray casting,
    /// view-aligned, object-aligned slicing) at `size`² (scripted runs and tests; the tab's
    /// "Sweep steps" button does the same with its own choices).
    pub fn run_sweep(&mut self, methods: [bool; 3], size: u32) {
        let (cx, tabs) = self.context();
        let c = &mut tabs.compare;
        c.methods = methods;
        c.size = size;
        let chosen = crate::method::Method::VOLUME_GPU
            .into_iter()
            .zip(methods)
            .filter(|(_, on)| *on)
            .map(|(m, _)| m)
            .collect();
        c.sweep.start(&cx, chosen, c.both_classifications, size);
    }

    /// Whether the sweep is still running.
    #[must_use]
    pub fn sweep_busy(&self) -> bool {
        self.tabs.compare.sweep.busy()
    }

    /// The last sweep's table as CSV (`voxview bench`'s columns), and its note (an error, a
    /// cancel); `None` before a sweep has finished.
    #[must_use]
    pub fn sweep_csv(&self) -> Option<String> {
        let s = &self.tabs.compare.sweep;
        (!s.rows.is_empty()).then(|| s.csv())
    }

    /// Render coarse as if the pointer were dragging the 3D view (scripted runs).
    pub fn set_dragging(&mut self, dragging: bool) {
        self.interacting_last_frame = dragging;
    }

    /// Refine full-quality 3D images across frames (the default), or render them in one shot.
    pub fn set_progressive(&mut self, on: bool) {
        if let Some(g) = &self.gpu {
            scene::lock(g).progressive = on;
        }
    }

    /// Ray cast a store's every level by bricks (the default, where the open volume is a
    /// store's overview level), or draw the loaded level alone.
    pub fn set_bricked(&mut self, on: bool) {
        if let Some(g) = &self.gpu {
            scene::lock(g).bricked = on;
        }
    }

    /// What the 3D view ray casts by bricks, when the open volume is a store's overview level.
    #[must_use]
    pub fn bricks_note(&self) -> Option<&str> {
        self.bricks_note.as_deref()
    }

    /// The adapter's name and the features the renderer got, if there is a GPU.
    #[must_use]
    pub fn adapter(&self) -> Option<String> {
        let g = scene::lock(self.gpu.as_ref()?);
        Some(format!(
            "{}; features {:?}",
            g.ctx.adapter_info.name, g.ctx.features
        ))
    }

    /// The messages of the error window.
    #[must_use]
    pub fn errors(&self) -> &[String] {
        &self.errors
    }

    /// Show a tab, making it the active one of its node.
    pub fn focus_tab(&mut self, tab: Tab) {
        if let Some(found) = self.dock.find_tab(&tab) {
            let _ = self.dock.set_active_tab(found);
        } else {
            self.dock.main_surface_mut().push_to_focused_leaf(tab);
        }
    }

    /// Ray cast the open volume's store by bricks from every level (the open volume is its
    /// overview level); where that cannot be, the 3D view draws the open level, with a message.
    fn attach_bricks(&mut self, store: crate::volume::io::zarr::Store) {
        self.bricks_note = None;
        let Some(g) = &self.gpu else {
            return;
        };
        let d = self.doc.volume.dims();
        let level = format!(
            "level {}×{}×{} loaded for the slice views and the other methods",
            d[0], d[1], d[2]
        );
        match scene::lock(g).set_bricks(self.doc.id, store) {
            Ok(note) => self.bricks_note = Some(format!("{note}; {level}")),
            Err(e) => self.errors.push(format!(
                "{}: the 3D view cannot ray cast every level by bricks ({e}); it draws the {level}",
                self.doc.source
            )),
        }
    }

    /// Replace the volume (from the loader, with its upload where it made one): all or
    /// nothing.
    pub(super) fn open_volume(
        &mut self,
        volume: Volume,
        store: Option<crate::volume::io::zarr::Store>,
        uploaded: Option<Result<crate::gpu::scene::VolumeScene, String>>,
        source: String,
    ) {
        let id = self.next_id;
        let volume = Arc::new(volume);
        if let Some(g) = &self.gpu
            && let Err(e) = scene::lock(g).set_volume(id, &volume, uploaded)
        {
            self.errors.push(format!(
                "{source}: cannot upload to the GPU: {e}; the open volume stays"
            ));
            return;
        }
        self.next_id += 1;
        if !source.starts_with("phantom:") {
            self.files.remember(&source);
        }
        let convention = self.doc.convention;
        self.doc = Document::new(volume, id, source.clone(), &self.presets);
        self.doc.convention = convention;
        self.history.reset(&self.doc);
        self.tabs = Tabs {
            view3d: std::mem::take(&mut self.tabs.view3d),
            ..Tabs::new(&self.doc)
        };
        self.tf_selected = None;
        self.status = Status {
            text: format!("opened {source}"),
            error: false,
        };
        if let Some(p) = &self.doc.preset_name {
            self.status.text += &format!(" with preset '{p}'");
            self.preset_name_edit = p.clone();
        }
        if let Some(note) = self.doc.volume.note() {
            self.status.text += &format!(": {note}");
        }
        self.bricks_note = None;
        if let Some(store) = store {
            self.attach_bricks(store);
        }
    }

    /// Apply a preset file: parsed completely before anything changes.
    pub fn load_preset(&mut self, path: &Path) {
        match Preset::load(path) {
            Ok(p) => {
                let note = if self.doc.made_for(&p) {
                    String::new()
                } else {
                    " (made for another dataset)".into()
                };
                self.doc.apply_preset(&p);
                self.preset_name_edit = p.name.clone();
                self.tabs.tf = tf_editor::TfEditor::new(&self.doc);
                self.tf_selected = None;
                self.status = Status {
                    text: format!("preset '{}' applied{note}", p.name),
                    error: false,
                };
            }
            Err(e) => self.errors.push(e.to_string()),
        }
    }

    /// Save the whole view state as a preset file (atomically).
    pub fn save_preset(&mut self, path: &Path) {
        let name = self.preset_name_edit.trim();
        let name = if name.is_empty() {
            path.file_stem()
                .map_or_else(|| "preset".into(), |s| s.to_string_lossy().into_owned())
        } else {
            name.to_string()
        };
        let p = self.doc.to_preset(&name);
        match p.save(path) {
            Ok(()) => {
                self.doc.preset_name = Some(name.clone());
                self.status = Status {
                    text: format!("preset '{name}' saved to {}", path.display()),
                    error: false,
                };
                let (presets, _) = load_presets(&self.presets_dir);
                self.presets = presets;
            }
            Err(e) => self
                .errors
                .push(format!("cannot save the preset {}: {e}", path.display())),
        }
    }

    /// Presets made for the open volume.
    pub(super) fn matching_presets(&self) -> Vec<(PathBuf, String)> {
        self.presets
            .iter()
            .filter(|(_, p)| self.doc.made_for(p))
            .map(|(f, p)| (f.clone(), p.name.clone()))
            .collect()
    }

    fn menu_bar(&mut self, ui: &mut egui::Ui) {
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                if ui
                    .add(egui::Button::new("Open…").shortcut_text("Ctrl+O"))
                    .clicked()
                {
                    self.files.pick_and_open();
                }
                if ui
                    .button("Open DICOM folder…")
                    .on_hover_text("A folder of DICOM files (searched recursively); several series open a picker")
                    .clicked()
                {
                    self.files.pick_folder_and_open();
                }
                if ui.button("Open path or phantom…").clicked() {
                    self.files.show_path_dialog = true;
                }
                ui.menu_button("Open phantom", |ui| {
                    for (name, addr) in [
                        ("Shepp–Logan head 128³", "phantom:shepp-logan:128"),
                        ("Marschner–Lobb 41³", "phantom:marschner-lobb:41"),
                        ("Gaussian blob 64³", "phantom:gaussian:64"),
                        ("Sphere 64³", "phantom:sphere:64"),
                    ] {
                        if ui.button(name).clicked() {
                            self.files.open(addr.to_string(), LoadOptions::default());
                        }
                    }
                });
                ui.menu_button("Open recent", |ui| {
                    if self.files.recent.is_empty() {
                        ui.label("(none)");
                    }
                    for r in self.files.recent.clone() {
                        if ui.button(&r).clicked() {
                            self.files.open_guess(r);
                        }
                    }
                });
                ui.separator();
                if ui.button("Load preset…").clicked()
                    && let Some(p) = rfd::FileDialog::new()
                        .add_filter("voxview preset", &["toml"])
                        .set_directory(&self.presets_dir)
                        .pick_file()
                {
                    self.load_preset(&p);
                }
                ui.menu_button("Presets for this dataset", |ui| {
                    let list = self.matching_presets();
                    if list.is_empty() {
                        ui.label("(none for this dataset)");
                    }
                    for (file, name) in list {
                        if ui.button(name).clicked() {
                            self.load_preset(&file);
                        }
                    }
                });
                ui.horizontal(|ui| {
                    ui.label("Preset name");
                    ui.text_edit_singleline(&mut self.preset_name_edit);
                });
                if ui.button("Save preset…").clicked()
                    && let Some(p) = rfd::FileDialog::new()
                        .add_filter("voxview preset", &["toml"])
                        .set_directory(&self.presets_dir)
                        .set_file_name(format!("{}.toml", slugify(&self.preset_name_edit)))
                        .save_file()
                {
                    self.save_preset(&p);
                }
                ui.separator();
                ui.menu_button("Screenshot", |ui| {
                    if ui.button("Whole window").clicked() {
                        self.shots.request(ui.ctx(), None, None);
                    }
                    for (tab, rect) in self.tab_rects.clone() {
                        if ui.button(tab.title()).clicked() {
                            self.shots.request(ui.ctx(), Some(tab), Some(rect));
                        }
                    }
                });
                ui.horizontal(|ui| {
                    ui.label("Screenshot folder");
                    let mut s = self.shots.dir.display().to_string();
                    if ui.text_edit_singleline(&mut s).changed() {
                        self.shots.dir = PathBuf::from(s);
                    }
                });
                ui.separator();
                if ui.button("Quit").clicked() {
                    ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
                }
            });
            ui.menu_button("Edit", |ui| {
                if ui
                    .add_enabled(
                        self.history.can_undo(),
                        egui::Button::new("Undo").shortcut_text("Ctrl+Z"),
                    )
                    .clicked()
                {
                    self.undo();
                }
                if ui
                    .add_enabled(
                        self.history.can_redo(),
                        egui::Button::new("Redo").shortcut_text("Ctrl+Shift+Z"),
                    )
                    .clicked()
                {
                    self.redo();
                }
            });
            ui.menu_button("View", |ui| {
                for tab in Tab::ALL {
                    if ui.button(format!("Show {}", tab.title())).clicked() {
                        self.focus_tab(tab);
                    }
                }
                ui.separator();
                if ui.button("Reset layout").clicked() {
                    self.dock = default_layout();
                }
                if ui.button("Layout with every tab visible").clicked() {
                    self.dock = all_visible_layout();
                }
                ui.checkbox(
                    &mut self.tabs.view3d.show_planes,
                    "Crosshair planes in the 3D view",
                );
                if let Some(g) = &self.gpu {
                    let mut g = scene::lock(g);
                    if g.has_bricks() {
                        ui.checkbox(
                            &mut g.bricked,
                            "Ray cast every level of the store by bricks (off: the loaded level)",
                        );
                    }
                }
                ui.separator();
                ui.label("Slice views of patient-placed scans");
                ui.radio_value(
                    &mut self.doc.convention,
                    crate::inspect::Convention::Radiological,
                    "Radiological (patient's left on the right)",
                );
                ui.radio_value(
                    &mut self.doc.convention,
                    crate::inspect::Convention::Neurological,
                    "Neurological (patient's left on the left)",
                );
            });
            ui.menu_button("Help", |ui| {
                if ui.button("Mouse and keys").clicked() {
                    self.show_help = true;
                }
            });
        });
    }

    fn status_bar(&mut self, ui: &mut egui::Ui) {
        let stats = self.render_stats();
        ui.horizontal(|ui| {
            let v = &self.doc.volume;
            let d = v.dims();
            let s = v.spacing();
            let [lo, hi] = v.range();
            ui.label(format!(
                "{}  {}×{}×{} {}  spacing {:.3}×{:.3}×{:.3} {}  range {} … {}",
                v.name,
                d[0],
                d[1],
                d[2],
                v.voxel_type().name(),
                s.x,
                s.y,
                s.z,
                v.placement().unit.suffix(),
                fmt_value(lo),
                fmt_value(hi)
            ));
            ui.separator();
            ui.label(format!(
                "{}: {}×{} in {:.1} ms ({} renders)",
                self.doc.method.label(),
                stats.last_size.0,
                stats.last_size.1,
                stats.last_ms,
                stats.renders
            ));
            if let Some(note) = &self.bricks_note {
                ui.separator();
                let bricked = self.gpu.as_ref().is_some_and(|g| scene::lock(g).bricked);
                let text = match stats.bricks {
                    Some(b) => {
                        if !b.settled {
                            ui.spinner();
                        }
                        format!(
                            "bricks {}/{} ({:.0} MiB GPU, {:.0} MiB decoded)",
                            b.resident,
                            b.wanted,
                            b.gpu_bytes as f64 / f64::from(1 << 20),
                            b.cpu_bytes as f64 / f64::from(1 << 20)
                        )
                    }
                    None if !bricked => "bricks off: the loaded level".into(),
                    None => format!(
                        "{} draws the loaded level (bricks are ray cast)",
                        self.doc.method.label()
                    ),
                };
                ui.label(text).on_hover_text(note);
                if let Some(e) = self
                    .gpu
                    .as_ref()
                    .and_then(|g| scene::lock(g).bricks_error())
                {
                    ui.colored_label(ui.visuals().error_fg_color, "bricks missing")
                        .on_hover_text(e);
                }
            }
            if let Some(l) = &self.files.loading {
                ui.separator();
                ui.spinner();
                let name = Path::new(&l.source)
                    .file_name()
                    .map_or_else(|| l.source.clone(), |n| n.to_string_lossy().into_owned());
                match l.progress.fraction() {
                    // Read; the loader is uploading it to the GPU.
                    _ if l.progress.is_read() => {
                        ui.label(format!("uploading {name}…"));
                    }
                    Some(f) => {
                        ui.add(
                            egui::ProgressBar::new(f)
                                .desired_width(140.0)
                                .text(format!("loading {name} {:.0} %", f * 100.0)),
                        );
                    }
                    None => {
                        ui.label(format!("loading {name}…"));
                    }
                }
                if ui
                    .button("Cancel")
                    .on_hover_text("Stop loading; the open volume stays")
                    .clicked()
                    && let Some(m) = self.files.cancel_loading()
                {
                    self.status = Status {
                        text: m,
                        error: false,
                    };
                }
            }
            if self.gradients_coming() {
                ui.separator();
                let f = self.gradients_progress().unwrap_or(0.0);
                ui.add(
                    egui::ProgressBar::new(f)
                        .desired_width(140.0)
                        .text(format!("gradient volume {:.0} %", f * 100.0)),
                )
                .on_hover_text(
                    "Building the volume of precomputed gradients in the background; until it \
                     is built, shading computes its gradients on the fly",
                );
            }
            if !self.status.text.is_empty() {
                ui.separator();
                let t = egui::RichText::new(&self.status.text);
                ui.label(if self.status.error {
                    t.color(ui.visuals().error_fg_color)
                } else {
                    t
                });
            }
        });
    }

    fn windows(&mut self, ctx: &egui::Context) {
        if !self.errors.is_empty() {
            let mut open = true;
            egui::Window::new("Errors")
                .open(&mut open)
                .collapsible(false)
                .show(ctx, |ui| {
                    for e in &self.errors {
                        ui.colored_label(ui.visuals().error_fg_color, e);
                    }
                    if ui.button("Dismiss").clicked() {
                        self.errors.clear();
                    }
                });
            if !open {
                self.errors.clear();
            }
        }
        if self.show_help {
            egui::Window::new("Mouse and keys")
                .open(&mut self.show_help)
                .show(ctx, |ui| {
                    egui::Grid::new("help").striped(true).show(ui, |ui| {
                        for (what, how) in HELP {
                            ui.label(*what);
                            ui.label(*how);
                            ui.end_row();
                        }
                    });
                });
        }
        self.files.dialogs(ctx);
    }
}

const HELP: &[(&str, &str)] = &[
    ("3D: orbit", "drag"),
    ("3D: pan", "right-drag, middle-drag or shift+drag"),
    ("3D: zoom", "wheel"),
    ("3D: reset camera", "double-click"),
    ("Slice: move crosshair", "click or drag"),
    ("Slice: measure a distance", "tick 'ruler', then drag"),
    (
        "Slice: next / previous slice",
        "wheel, ↑ ↓, Page Up / Page Down (±10), Home / End",
    ),
    (
        "Slice: window / level",
        "right-drag (across: window, up/down: level)",
    ),
    (
        "Slice: zoom / pan",
        "ctrl+wheel / middle-drag or shift+drag",
    ),
    ("Slice: add a TF point at a voxel's value", "right-click"),
    (
        "TF: add / move / delete a point",
        "double-click / drag / right-click or Delete",
    ),
    (
        "TF: move an iso layer",
        "drag its marker above the histogram",
    ),
    ("Open a file", "drop it on the window"),
];

fn slugify(s: &str) -> String {
    let out: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect();
    let t = out.trim_matches('-');
    if t.is_empty() {
        "preset".into()
    } else {
        t.to_string()
    }
}

/// Every preset under `dir` that parses, and a message for each that does not.
fn load_presets(dir: &Path) -> (Vec<(PathBuf, Preset)>, Vec<String>) {
    let Ok(files) = preset::find_files(dir) else {
        return (Vec::new(), Vec::new());
    };
    let mut ok = Vec::new();
    let mut bad = Vec::new();
    for f in files {
        match Preset::load(&f) {
            Ok(p) => ok.push((f, p)),
            Err(e) => bad.push(e.to_string()),
        }
    }
    (ok, bad)
}

/// 3D view (with Compare behind it) on the left above the TF editor; the three slice views
/// stacked on the right.
#[must_use]
pub fn default_layout() -> DockState<Tab> {
    let mut dock = DockState::new(vec![Tab::View3d, Tab::Compare]);
    let tree = dock.main_surface_mut();
    let [left, right] = tree.split_right(NodeIndex::root(), 0.66, vec![Tab::Slice(Axis::Axial)]);
    let [_, _] = tree.split_below(left, 0.68, vec![Tab::Transfer]);
    let [_, rest] = tree.split_below(right, 0.333, vec![Tab::Slice(Axis::Coronal)]);
    let [_, _] = tree.split_below(rest, 0.5, vec![Tab::Slice(Axis::Sagittal)]);
    dock
}

/// Like the default, with Compare beside the TF editor so every tab is visible at once.
#[must_use]
pub fn all_visible_layout() -> DockState<Tab> {
    let mut dock = DockState::new(vec![Tab::View3d]);
    let tree = dock.main_surface_mut();
    let [left, right] = tree.split_right(NodeIndex::root(), 0.66, vec![Tab::Slice(Axis::Axial)]);
    let [_, bottom] = tree.split_below(left, 0.68, vec![Tab::Transfer]);
    let [_, _] = tree.split_right(bottom, 0.6, vec![Tab::Compare]);
    let [_, rest] = tree.split_below(right, 0.333, vec![Tab::Slice(Axis::Coronal)]);
    let [_, _] = tree.split_below(rest, 0.5, vec![Tab::Slice(Axis::Sagittal)]);
    dock
}

/// Draws the tabs with the app's state.
struct Viewer<'a> {
    app: &'a mut App,
}

impl TabViewer for Viewer<'_> {
    type Tab = Tab;

    fn id(&mut self, tab: &mut Tab) -> egui::Id {
        egui::Id::unique(("voxview-tab", *tab))
    }

    fn title(&mut self, tab: &mut Tab) -> egui::WidgetText {
        match tab {
            Tab::Slice(a) => format!(
                "{} {}/{}",
                a.name(),
                self.app.doc.slice_index(*a) + 1,
                self.app.doc.volume.dims()[a.normal()]
            )
            .into(),
            t => t.title().into(),
        }
    }

    fn ui(&mut self, ui: &mut egui::Ui, tab: &mut Tab) {
        self.app.tab_rects.push((*tab, ui.max_rect()));
        let (mut cx, tabs) = self.app.context();
        match *tab {
            Tab::View3d => tabs.view3d.ui(ui, &mut cx),
            Tab::Slice(axis) => tabs.slices[slot(axis)].ui(ui, &mut cx),
            Tab::Transfer => tabs.tf.ui(ui, &mut cx),
            Tab::Compare => tabs.compare.ui(ui, &mut cx),
        }
    }

    fn scroll_bars(&self, tab: &Tab) -> [bool; 2] {
        match tab {
            Tab::Transfer | Tab::Compare => [false, true],
            _ => [false, false],
        }
    }

    fn is_closeable(&self, _tab: &Tab) -> bool {
        true
    }
}

/// The window's background for `visuals`' theme: its panel colour, painted by the frame's clear.
/// egui's panels and dock tabs are transparent (`App::new`): a software rasterizer shades every
/// pixel egui fills, and a clear costs next to nothing (on lavapipe the idle frame's fragment
/// shading was more than half of it, docs/PERFORMANCE.md).
fn background(visuals: &egui::Visuals) -> egui::Color32 {
    if visuals.dark_mode {
        egui::Visuals::dark().panel_fill
    } else {
        egui::Visuals::light().panel_fill
    }
}

impl eframe::App for App {
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        background(visuals).to_normalized_gamma_f32()
    }

    fn on_exit(&mut self) {
        self.save_session();
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        // A raced configuration of the window's surface: have egui configure it again.
        if let Some(current) = frame.wgpu_surface_config() {
            let wanted = *self.surface_config.get_or_insert(current);
            if let Some(config) = self.surface.config(wanted) {
                frame.set_wgpu_surface_config(config);
                ctx.request_repaint();
            }
        }
        let settings_before = self.doc.settings.clone();
        let now = std::time::Instant::now();
        if let Some(t) = self.frame_start {
            self.last_frame_ms = (now - t).as_secs_f64() * 1e3;
        }
        self.frame_start = Some(now);
        self.interacting = false;
        self.tab_rects.clear();
        self.tabs.view3d.rect = None;
        for v in &mut self.tabs.slices {
            v.rect = None;
        }
        if let Some(g) = &self.gpu {
            let mut g = scene::lock(g);
            if g.poll_gradients() {
                ctx.request_repaint();
            } else if g.gradients_coming() {
                ctx.request_repaint_after(std::time::Duration::from_millis(100));
            }
        }
        if let Some(((volume, store, uploaded), source, opts)) =
            self.files.poll(&ctx, &mut self.errors)
        {
            self.open_volume(volume, store, uploaded, source);
            self.doc.series = opts.series;
            self.doc.timepoint = opts.timepoint;
        }

        self.files.take_dropped(&ctx);
        if ctx.input_mut(|i| i.consume_key(egui::Modifiers::COMMAND, egui::Key::O)) {
            self.files.pick_and_open();
        }
        let (redo, undo) = ctx.input_mut(|i| {
            (
                i.consume_key(
                    egui::Modifiers::COMMAND | egui::Modifiers::SHIFT,
                    egui::Key::Z,
                ) || i.consume_key(egui::Modifiers::COMMAND, egui::Key::Y),
                i.consume_key(egui::Modifiers::COMMAND, egui::Key::Z),
            )
        });
        if undo {
            self.undo();
        } else if redo {
            self.redo();
        }
        if let Some(msg) = self.shots.poll(&ctx, &self.doc) {
            self.status = msg;
        }
        {
            let (cx, tabs) = self.context();
            tabs.compare.poll(&ctx, &cx);
        }
        egui::Panel::top("menu").show(ui, |ui| self.menu_bar(ui));
        egui::Panel::bottom("status").show(ui, |ui| self.status_bar(ui));
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| {
                let mut dock = std::mem::replace(&mut self.dock, DockState::new(Vec::new()));
                let mut style = egui_dock::Style::from_egui(ui.style().as_ref());
                style.tab.tab_body.bg_fill = egui::Color32::TRANSPARENT;
                DockArea::new(&mut dock)
                    .style(style)
                    .show_leaf_collapse_buttons(false)
                    .show_inside(ui, &mut Viewer { app: self });
                self.dock = dock;
            });
        self.windows(&ctx);
        self.files.drop_overlay(&ctx);

        // Edits made after the 3D view was drawn this frame show in the next one (a 3D view
        // behind another tab shows them when it is drawn again).
        if let Some(req) = &self.tabs.view3d.last_request
            && self.tabs.view3d.rect.is_some()
            && (req.render.settings != self.doc.settings
                || req.render.camera != self.doc.camera
                || req.render.method != self.doc.method
                || req.volume_id != self.doc.id)
        {
            ctx.request_repaint();
        }
        // Dragging any widget that changes the render settings (a value, a slider) renders
        // coarse too.
        if ctx.dragged_id().is_some() && self.doc.settings != settings_before {
            self.interacting = true;
        }
        // A coarse image is replaced by a full one once the interaction stops.
        if self.interacting || self.interacting_last_frame {
            ctx.request_repaint_after(std::time::Duration::from_millis(150));
        }
        self.interacting_last_frame = self.interacting;
        if !ctx.input(|i| i.pointer.any_down()) {
            self.history.record(&self.doc);
        }
    }
}
