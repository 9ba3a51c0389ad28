//! The document the workstation edits, without a UI: the open volume and the state a preset or a
//! screenshot saves — render settings, method, camera, crosshair, window/level — and the undo
//! history of the render state. How each view frames it (zoom, pan, rulers, sampling) is the
//! view's own state, kept by the view. Presets are made from it and applied to it here, so the
//! workstation's "Save preset" and `voxview render --save-preset` write the same file.

use std::path::PathBuf;
use std::sync::Arc;

use crate::camera::OrbitCamera;
use crate::inspect::{self, Axis, WindowLevel};
use crate::method::Method;
use crate::render::RenderSettings;
use crate::transfer::preset::{self, DatasetRef, Finite, Positive, Preset, SliceSpec};
use crate::transfer::{Classification, TransferFunction};
use crate::volume::Volume;

/// The open volume and everything about how it is viewed.
#[derive(Debug, Clone)]
pub struct Document {
    pub volume: Arc<Volume>,
    /// Distinguishes volumes on the GPU.
    pub id: u64,
    /// Where it came from (a path or a phantom address).
    pub source: String,
    /// The DICOM series of `source` it is (as `LoadOptions::series`), when one was chosen.
    pub series: Option<String>,
    /// The volume of a 4D file it is (as `LoadOptions::timepoint`), when one was chosen.
    pub timepoint: Option<usize>,
    pub settings: RenderSettings,
    pub camera: OrbitCamera,
    pub method: Method,
    /// The voxel the three slice views go through.
    pub crosshair: [usize; 3],
    /// Window and level of the slice views.
    pub window: WindowLevel,
    /// How the slice views put a patient-placed volume on the screen.
    pub convention: inspect::Convention,
    /// The preset last applied or saved.
    pub preset_name: Option<String>,
    /// The voxels' fingerprint (computed on first use: it reads every voxel).
    fingerprint: std::sync::OnceLock<String>,
}

impl Document {
    /// A document for a new volume: the first preset made for it when there is one, else a
    /// transfer function from its histogram.
    #[must_use]
    pub fn new(
        volume: Arc<Volume>,
        id: u64,
        source: String,
        presets: &[(PathBuf, Preset)],
    ) -> Self {
        let d = volume.dims();
        let mut doc = Self {
            settings: RenderSettings::new(Classification::Lut(TransferFunction::from_histogram(
                volume.histogram(),
            ))),
            camera: OrbitCamera::default(),
            method: Method::Raycast,
            crosshair: [d[0] / 2, d[1] / 2, d[2] / 2],
            window: if let Some([level, window]) = volume.display_window() {
                WindowLevel { window, level }
            } else if inspect::looks_like_ct(&volume) {
                WindowLevel {
                    window: inspect::CT_WINDOWS[1].1,
                    level: inspect::CT_WINDOWS[1].2,
                }
            } else {
                WindowLevel::auto(volume.histogram())
            },
            convention: inspect::Convention::default(),
            preset_name: None,
            fingerprint: std::sync::OnceLock::new(),
            volume,
            id,
            source,
            series: None,
            timepoint: None,
        };
        doc.settings.shading.enabled = true;
        if let Some((_, p)) = presets.iter().find(|(_, p)| doc.made_for(p)) {
            doc.apply_preset(p);
        }
        doc
    }

    /// The content fingerprint of the volume's voxels.
    #[must_use]
    pub fn fingerprint(&self) -> &str {
        self.fingerprint
            .get_or_init(|| preset::fingerprint(&self.volume))
    }

    /// Whether a preset was made for this volume.
    #[must_use]
    pub fn made_for(&self, p: &Preset) -> bool {
        p.matches(&self.volume, || self.fingerprint().to_string())
    }

    /// Take the view state a preset describes (it was checked when parsed).
    pub fn apply_preset(&mut self, p: &Preset) {
        self.settings = p.settings();
        self.camera = p.camera();
        self.method = Some(p.method())
            .filter(|m| Method::VOLUME_GPU.contains(m))
            .unwrap_or(Method::Raycast);
        if let Some(s) = p.slices {
            self.window = WindowLevel {
                window: s.window.0,
                level: s.level.0,
            };
        }
        self.preset_name = Some(p.name.clone());
    }

    /// The whole view state as a preset named `name`, made for this volume.
    #[must_use]
    pub fn to_preset(&self, name: &str) -> Preset {
        let dataset = DatasetRef {
            name: self.volume.name.clone(),
            dims: self.volume.dims(),
            fingerprint: Some(self.fingerprint().to_string()),
        };
        let mut p = Preset::from_settings(
            name,
            self.method,
            &self.settings,
            &self.camera,
            Some(dataset),
        );
        p.slices = Some(SliceSpec {
            window: Positive(self.window.window),
            level: Finite(self.window.level),
        });
        p
    }

    /// Add a control point at `value` with the colour and opacity the TF has there; its index.
    pub fn add_tf_point(&mut self, value: f64) -> Result<usize, String> {
        match &mut self.settings.classification {
            Classification::Lut(tf) => Ok(tf.insert_point(value, None)),
            _ => Err(
                "the transfer function is a thesis TF: convert it to control points first".into(),
            ),
        }
    }

    /// Add an iso-surface layer at `value`, coloured by its place; false at the limit.
    pub fn add_iso_layer(&mut self, value: f64) -> bool {
        const COLOURS: [[f64; 3]; 4] = [
            [0.95, 0.9, 0.8],
            [0.9, 0.4, 0.3],
            [0.3, 0.6, 0.95],
            [0.4, 0.85, 0.4],
        ];
        let layers = &mut self.settings.layers;
        if layers.len() >= crate::transfer::MAX_LAYERS {
            return false;
        }
        layers.push(crate::transfer::IsoLayer {
            value,
            color: COLOURS[layers.len() % COLOURS.len()],
            opacity: 0.6,
        });
        true
    }

    /// The slice index a view of `axis` shows.
    #[must_use]
    pub fn slice_index(&self, axis: Axis) -> usize {
        self.crosshair[axis.normal()]
    }
}

/// What undo and redo restore: the render state, not the camera or the crosshair.
#[derive(Debug, Clone, PartialEq)]
pub struct Edit {
    pub settings: RenderSettings,
    pub method: Method,
    pub window: WindowLevel,
}

impl Edit {
    fn of(doc: &Document) -> Self {
        Self {
            settings: doc.settings.clone(),
            method: doc.method,
            window: doc.window,
        }
    }

    fn apply(self, doc: &mut Document) {
        doc.settings = self.settings;
        doc.method = self.method;
        doc.window = self.window;
    }
}

/// Most edits kept for undo.
const MAX_UNDO: usize = 200;

/// The undo and redo stacks. An edit is recorded once it is finished (no pointer button held),
/// so a whole drag is one step.
#[derive(Debug, Clone, Default)]
pub struct History {
    committed: Option<Edit>,
    undo: Vec<Edit>,
    redo: Vec<Edit>,
}

impl History {
    /// Record the document's state if it changed since the last record.
    pub fn record(&mut self, doc: &Document) {
        let now = Edit::of(doc);
        match &self.committed {
            Some(c) if *c == now => {}
            Some(c) => {
                self.undo.push(c.clone());
                if self.undo.len() > MAX_UNDO {
                    self.undo.remove(0);
                }
                self.redo.clear();
                self.committed = Some(now);
            }
            None => self.committed = Some(now),
        }
    }

    /// Forget everything (a new volume).
    pub fn reset(&mut self, doc: &Document) {
        *self = Self::default();
        self.committed = Some(Edit::of(doc));
    }

    /// Whether there is an edit to undo.
    #[must_use]
    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    /// Whether there is an edit to redo.
    #[must_use]
    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// Undo (`back`) or redo one edit; false when there is none.
    pub fn step(&mut self, doc: &mut Document, back: bool) -> bool {
        let (from, to) = if back {
            (&mut self.undo, &mut self.redo)
        } else {
            (&mut self.redo, &mut self.undo)
        };
        let Some(e) = from.pop() else {
            return false;
        };
        to.push(Edit::of(doc));
        self.committed = Some(e.clone());
        e.apply(doc);
        true
    }
}
