//! Opening volumes: the file dialog (rfd), a path dialog (which also takes phantom addresses),
//! the layout dialog for headerless raw files, recent files, drag and drop, and loading in the
//! background so the window stays responsive. A load that fails leaves the open volume alone.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, channel};

use eframe::egui;
use glam::DVec3;

use crate::gpu::GpuContext;
use crate::gpu::scene::VolumeScene;
use crate::gpu::texture;
use crate::volume::Volume;
use crate::volume::io::dicom::{self, Scan};
use crate::volume::io::zarr::Store;
use crate::volume::io::{self, Endian, LoadOptions, LoadProgress, RawSpec};

/// Most files kept in the recent list.
const MAX_RECENT: usize = 10;

/// A load in progress.
pub struct Loading {
    pub source: String,
    /// What it is loaded with (the series and timepoint are remembered with the volume).
    opts: LoadOptions,
    /// How far the loader is, and where Cancel asks it to stop.
    pub progress: Arc<LoadProgress>,
    rx: Receiver<Result<Loaded, String>>,
}

/// What the loader thread hands the window: the volume, its store where it is a multi-level
/// one (for bricks), and where the window has a device, the volume uploaded to it (its scene,
/// min–max grid and all) or why it could not be, so that the window's thread only swaps it in.
pub type Loaded = (Volume, Option<Store>, Option<Result<VolumeScene, String>>);

/// The raw-layout dialog's fields, as typed.
#[derive(Debug, Clone)]
pub struct RawDialog {
    pub path: String,
    pub dims: String,
    pub voxel_type: String,
    pub big_endian: bool,
    pub spacing: String,
    pub header_bytes: String,
    pub error: Option<String>,
}

impl RawDialog {
    fn new(path: String) -> Self {
        // A name like cranium_256x256x108_i16.raw tells the layout.
        let stem = Path::new(&path)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut dims = String::new();
        let mut voxel_type = "u8".to_string();
        for part in stem.split(['_', '-', '.']) {
            if part.split('x').count() == 3 && part.split('x').all(|n| n.parse::<usize>().is_ok()) {
                dims = part.to_string();
            }
            if RawSpec::parse_type(part).is_some() {
                voxel_type = part.to_string();
            }
        }
        Self {
            path,
            dims,
            voxel_type,
            big_endian: false,
            spacing: "1,1,1".into(),
            header_bytes: "0".into(),
            error: None,
        }
    }

    /// The load options the fields describe; the message names the bad field.
    pub fn options(&self) -> Result<LoadOptions, String> {
        let dims: [usize; 3] = io::parse_triple(&self.dims).ok_or_else(|| {
            format!(
                "dimensions '{}' are not three integers like 256x256x108",
                self.dims
            )
        })?;
        let ty = RawSpec::parse_type(self.voxel_type.trim()).ok_or_else(|| {
            format!(
                "voxel type '{}' is not one of u8 i8 u16 i16 u32 i32 f32 f64",
                self.voxel_type
            )
        })?;
        let spacing: [f64; 3] = io::parse_triple(&self.spacing).ok_or_else(|| {
            format!(
                "spacing '{}' is not three numbers like 0.9,0.9,1.5",
                self.spacing
            )
        })?;
        if !spacing.iter().all(|s| s.is_finite() && *s > 0.0) {
            return Err(format!(
                "spacing '{}': each value must be positive",
                self.spacing
            ));
        }
        let header_bytes: u64 =
            self.header_bytes.trim().parse().map_err(|_| {
                format!("header bytes '{}' is not a whole number", self.header_bytes)
            })?;
        Ok(LoadOptions {
            raw: Some(RawSpec {
                dims,
                ty,
                endian: if self.big_endian {
                    Endian::Big
                } else {
                    Endian::Little
                },
                spacing: Some(DVec3::from_array(spacing)),
                header_bytes,
            }),
            ..LoadOptions::default()
        })
    }
}

/// A DICOM folder being searched for its series, in the background.
pub struct Scanning {
    pub source: String,
    rx: Receiver<Result<Scan, String>>,
}

/// The series picker: a DICOM folder with more than one series.
pub struct SeriesPicker {
    pub source: String,
    pub scan: Scan,
    /// The chosen row (0-based).
    pub choice: usize,
}

/// Files, dialogs and the background loader.
pub struct Files {
    pub recent: Vec<String>,
    recent_file: Option<PathBuf>,
    pub loading: Option<Loading>,
    pub scanning: Option<Scanning>,
    pub picker: Option<SeriesPicker>,
    pub show_path_dialog: bool,
    pub path_edit: String,
    pub raw: Option<RawDialog>,
    /// The memory limit every load keeps to (`--max-mib`).
    pub max_bytes: u64,
    /// The window's device, which loads upload to (none without a GPU).
    pub gpu: Option<GpuContext>,
}

impl Files {
    #[must_use]
    pub fn new(recent_file: Option<PathBuf>) -> Self {
        let recent = recent_file
            .as_ref()
            .and_then(|f| std::fs::read_to_string(f).ok())
            .map(|t| {
                t.lines()
                    .map(str::trim)
                    .filter(|l| !l.is_empty())
                    .take(MAX_RECENT)
                    .map(String::from)
                    .collect()
            })
            .unwrap_or_default();
        Self {
            recent,
            recent_file,
            loading: None,
            scanning: None,
            picker: None,
            max_bytes: crate::volume::io::DEFAULT_MAX_BYTES,
            show_path_dialog: false,
            path_edit: String::new(),
            raw: None,
            gpu: None,
        }
    }

    /// Put a file at the top of the recent list (saved atomically; a failure to save is not
    /// worth interrupting the user for).
    pub fn remember(&mut self, source: &str) {
        self.recent.retain(|r| r != source);
        self.recent.insert(0, source.to_string());
        self.recent.truncate(MAX_RECENT);
        if let Some(f) = &self.recent_file {
            if let Some(dir) = f.parent() {
                let _ = std::fs::create_dir_all(dir);
            }
            let text = self.recent.join("\n") + "\n";
            let _ = io::write_atomic(f, |w| w.write_all(text.as_bytes()));
        }
    }

    /// The system file dialog; raw files then ask for their layout.
    pub fn pick_and_open(&mut self) {
        if let Some(p) = rfd::FileDialog::new()
            .add_filter(
                "Volumes",
                &[
                    "nrrd", "nhdr", "mhd", "mha", "nii", "gz", "hdr", "img", "dat", "den", "raw",
                    "dcm",
                ],
            )
            .add_filter("All files", &["*"])
            .pick_file()
        {
            self.open_guess(p.display().to_string());
        } else {
            // No dialog (no desktop portal) or cancelled: the path dialog always works.
            self.show_path_dialog = true;
        }
    }

    /// The system folder dialog, for a DICOM folder.
    pub fn pick_folder_and_open(&mut self) {
        if let Some(p) = rfd::FileDialog::new().pick_folder() {
            self.open_guess(p.display().to_string());
        } else {
            self.show_path_dialog = true;
        }
    }

    /// Open a path, asking for the layout first when it is a raw file and for the series when
    /// it is a DICOM folder (or DICOMDIR) with more than one; an OME-Zarr folder opens as a volume.
    pub fn open_guess(&mut self, source: String) {
        let path = Path::new(&source);
        if source.to_ascii_lowercase().ends_with(".raw") {
            self.raw = Some(RawDialog::new(source));
        } else if crate::volume::io::zarr::applies(path) {
            // An OME-Zarr store: the finest level that fits the memory limit.
            self.open(source, LoadOptions::default());
        } else if !source.starts_with("phantom:")
            && (path.is_dir()
                || path
                    .file_name()
                    .is_some_and(|n| n.eq_ignore_ascii_case("DICOMDIR")))
        {
            self.scan(source);
        } else {
            self.open(source, LoadOptions::default());
        }
    }

    /// Search a DICOM folder for its series in the background; one series opens at once, more
    /// show the picker.
    pub fn scan(&mut self, source: String) {
        let (tx, rx) = channel();
        let s = source.clone();
        std::thread::spawn(move || {
            let _ = tx.send(dicom::scan(Path::new(&s)).map_err(|e| e.to_string()));
        });
        self.picker = None;
        self.scanning = Some(Scanning { source, rx });
    }

    /// Open series `n` (0-based) of the picker's folder.
    pub fn open_series(&mut self, n: usize) {
        if let Some(p) = self.picker.take() {
            let opts = LoadOptions {
                series: Some((n + 1).to_string()),
                ..LoadOptions::default()
            };
            self.open(p.source, opts);
        }
    }

    /// A finished scan: one series loads, several open the picker, none is an error.
    fn poll_scan(&mut self, ctx: &egui::Context, errors: &mut Vec<String>) {
        let Some(scanning) = &self.scanning else {
            return;
        };
        match scanning.rx.try_recv() {
            Ok(Ok(scan)) => {
                let source = scanning.source.clone();
                self.scanning = None;
                match scan.series.len() {
                    0 => {
                        let mut m = format!("{source}: no DICOM image series found");
                        let ignored = scan.ignored_summary();
                        if !ignored.is_empty() {
                            m += &format!(" ({ignored})");
                        }
                        errors.push(m + "; the open volume stays");
                    }
                    1 => self.open(source, LoadOptions::default()),
                    _ => {
                        self.picker = Some(SeriesPicker {
                            source,
                            scan,
                            choice: 0,
                        });
                    }
                }
            }
            Ok(Err(e)) => {
                errors.push(format!("{e}; the open volume stays"));
                self.scanning = None;
            }
            Err(std::sync::mpsc::TryRecvError::Empty) => {
                ctx.request_repaint_after(std::time::Duration::from_millis(50));
            }
            Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                errors.push(format!("{}: the folder search stopped", scanning.source));
                self.scanning = None;
            }
        }
    }

    /// Start loading in the background. The loader's thread also uploads the volume to the
    /// window's device in slabs ([`texture::BESIDE_WINDOW`]) and hands it over (its gradient
    /// volume, where the 3D view shades from one, is built beside the window after the swap:
    /// [`super::scene::Gpu::render_3d`]).
    pub fn open(&mut self, source: String, opts: LoadOptions) {
        let opts = LoadOptions {
            max_bytes: self.max_bytes,
            ..opts
        };
        let (tx, rx) = channel();
        let s = source.clone();
        let gpu = self.gpu.clone();
        let progress = Arc::new(LoadProgress::default());
        let o = LoadOptions {
            progress: Some(progress.clone()),
            ..opts.clone()
        };
        std::thread::spawn(move || {
            let loaded = match io::load_with_store(&s, &o) {
                Ok((v, store)) => {
                    // A load cancelled meanwhile has nobody to receive it: no upload for it.
                    if let Some(p) = &o.progress {
                        if p.is_cancelled() {
                            return;
                        }
                        p.finish_reading();
                    }
                    let scene = gpu.map(|ctx| {
                        let scene = VolumeScene::paced(
                            &ctx,
                            &v,
                            texture::Precision::Exact,
                            texture::BESIDE_WINDOW,
                        );
                        ctx.flush();
                        scene
                    });
                    Ok((v, store, scene))
                }
                Err(e) => Err(e.to_string()),
            };
            // Nobody receives it when the load was cancelled or a newer one started.
            let _ = tx.send(loaded);
        });
        self.loading = Some(Loading {
            source,
            opts,
            progress,
            rx,
        });
    }

    /// Stop the load under way: the loader stops at its next count, what it read is dropped,
    /// and the open volume stays. What to tell the user.
    pub fn cancel_loading(&mut self) -> Option<String> {
        let l = self.loading.take()?;
        l.progress.cancel();
        Some(format!(
            "{}: loading cancelled; the open volume stays",
            l.source
        ))
    }

    /// A finished load: the volume, or its error pushed to `errors`.
    pub fn poll(
        &mut self,
        ctx: &egui::Context,
        errors: &mut Vec<String>,
    ) -> Option<(Loaded, String, LoadOptions)> {
        self.poll_scan(ctx, errors);
        let loading = self.loading.as_ref()?;
        match loading.rx.try_recv() {
            Ok(Ok(loaded)) => {
                let source = loading.source.clone();
                let opts = loading.opts.clone();
                self.loading = None;
                Some((loaded, source, opts))
            }
            Ok(Err(e)) => {
                errors.push(format!("{e}; the open volume stays"));
                self.loading = None;
                None
            }
            Err(std::sync::mpsc::TryRecvError::Empty) => {
                ctx.request_repaint_after(std::time::Duration::from_millis(50));
                None
            }
            Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                errors.push(format!("{}: the loader stopped", loading.source));
                self.loading = None;
                None
            }
        }
    }

    /// Files dropped on the window: the first one is opened.
    pub fn take_dropped(&mut self, ctx: &egui::Context) {
        let dropped = ctx.input(|i| i.raw.dropped_files.clone());
        if let Some(path) = dropped.first().map(|f| f.path().to_path_buf()) {
            self.open_guess(path.display().to_string());
        }
    }

    /// A hint while files hover over the window.
    pub fn drop_overlay(&self, ctx: &egui::Context) {
        if ctx.input(|i| i.raw.hovered_files.is_empty()) {
            return;
        }
        let painter = ctx.layer_painter(egui::LayerId::new(
            egui::Order::Foreground,
            egui::Id::unique("drop"),
        ));
        let rect = ctx.content_rect();
        painter.rect_filled(rect, 0.0, egui::Color32::from_black_alpha(160));
        painter.text(
            rect.center(),
            egui::Align2::CENTER_CENTER,
            "Drop a volume file or DICOM folder to open it",
            egui::FontId::proportional(24.0),
            egui::Color32::WHITE,
        );
    }

    /// The series picker window.
    fn series_dialog(&mut self, ctx: &egui::Context) {
        let Some(picker) = &mut self.picker else {
            return;
        };
        let mut open = true;
        let mut cancel = false;
        let mut go = None;
        egui::Window::new("Choose a DICOM series")
            .open(&mut open)
            .collapsible(false)
            .show(ctx, |ui| {
                ui.label(format!(
                    "{}: {} series",
                    picker.source,
                    picker.scan.series.len()
                ));
                egui::Grid::new("series")
                    .num_columns(5)
                    .striped(true)
                    .show(ui, |ui| {
                        for h in ["", "Modality", "Slices", "Dimensions", "Description"] {
                            ui.strong(h);
                        }
                        ui.end_row();
                        for (i, s) in picker.scan.series.iter().enumerate() {
                            let r =
                                ui.selectable_value(&mut picker.choice, i, format!("{}", i + 1));
                            if r.double_clicked() {
                                go = Some(i);
                            }
                            ui.label(&s.modality);
                            ui.label(s.slices.to_string());
                            let [x, y, z] = s.dims();
                            ui.label(format!("{x} × {y} × {z}"));
                            ui.label(&s.description).on_hover_text(s.label());
                            ui.end_row();
                        }
                    });
                let ignored = picker.scan.ignored_summary();
                if !ignored.is_empty() {
                    ui.small(ignored);
                }
                ui.horizontal(|ui| {
                    if ui.button("Open").clicked() {
                        go = Some(picker.choice);
                    }
                    if ui.button("Cancel").clicked() {
                        cancel = true;
                    }
                });
            });
        if let Some(n) = go {
            self.open_series(n);
        } else if !open || cancel {
            self.picker = None;
        }
    }

    /// The path, raw-layout and series dialogs.
    pub fn dialogs(&mut self, ctx: &egui::Context) {
        self.series_dialog(ctx);
        if self.show_path_dialog {
            let mut open = true;
            let mut go = false;
            egui::Window::new("Open path")
                .open(&mut open)
                .collapsible(false)
                .show(ctx, |ui| {
                    ui.label("A volume file, or phantom:NAME[:SIZE] (shepp-logan, marschner-lobb, gaussian, sphere, box)");
                    let r = ui.add(
                        egui::TextEdit::singleline(&mut self.path_edit)
                            .desired_width(420.0)
                            .hint_text("data/cranium.nhdr"),
                    );
                    if r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter)) {
                        go = true;
                    }
                    if ui.button("Open").clicked() {
                        go = true;
                    }
                });
            if go && !self.path_edit.trim().is_empty() {
                let p = self.path_edit.trim().to_string();
                self.show_path_dialog = false;
                self.open_guess(p);
            } else if !open {
                self.show_path_dialog = false;
            }
        }
        let mut close = false;
        let mut start = None;
        if let Some(raw) = &mut self.raw {
            egui::Window::new("Raw file layout")
                .collapsible(false)
                .show(ctx, |ui| {
                    ui.label(&raw.path);
                    egui::Grid::new("raw").num_columns(2).show(ui, |ui| {
                        ui.label("Dimensions");
                        ui.text_edit_singleline(&mut raw.dims);
                        ui.end_row();
                        ui.label("Voxel type");
                        egui::ComboBox::from_id_salt("raw-type")
                            .selected_text(raw.voxel_type.clone())
                            .show_ui(ui, |ui| {
                                for t in ["u8", "i8", "u16", "i16", "u32", "i32", "f32", "f64"] {
                                    ui.selectable_value(&mut raw.voxel_type, t.to_string(), t);
                                }
                            });
                        ui.end_row();
                        ui.label("Byte order");
                        ui.checkbox(&mut raw.big_endian, "big-endian");
                        ui.end_row();
                        ui.label("Spacing (mm)");
                        ui.text_edit_singleline(&mut raw.spacing);
                        ui.end_row();
                        ui.label("Header bytes");
                        ui.text_edit_singleline(&mut raw.header_bytes);
                        ui.end_row();
                    });
                    if let Some(e) = &raw.error {
                        ui.colored_label(ui.visuals().error_fg_color, e);
                    }
                    ui.horizontal(|ui| {
                        if ui.button("Load").clicked() {
                            match raw.options() {
                                Ok(o) => start = Some((raw.path.clone(), o)),
                                Err(e) => raw.error = Some(e),
                            }
                        }
                        if ui.button("Cancel").clicked() {
                            close = true;
                        }
                    });
                });
        }
        if let Some((p, o)) = start {
            self.raw = None;
            self.open(p, o);
        } else if close {
            self.raw = None;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_dialog_guesses_the_layout_from_the_name_and_names_bad_fields() {
        let d = RawDialog::new("data/cranium_256x256x108_i16.raw".into());
        assert_eq!(d.dims, "256x256x108");
        assert_eq!(d.voxel_type, "i16");
        let o = d.options().expect("valid");
        let raw = o.raw.expect("raw layout");
        assert_eq!(raw.dims, [256, 256, 108]);
        let mut bad = d.clone();
        bad.dims = "256x256".into();
        assert!(bad.options().expect_err("refused").contains("dimensions"));
        let mut bad = d.clone();
        bad.spacing = "1,0,1".into();
        assert!(bad.options().expect_err("refused").contains("spacing"));
        let mut bad = d;
        bad.header_bytes = "-3".into();
        assert!(bad.options().expect_err("refused").contains("header bytes"));
    }
}
