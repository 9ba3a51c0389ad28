//! Preset files: the project's one description of a rendering, used by the command line and the
//! workstation alike. TOML, `version = 1`, documented in docs/PRESETS.md.
//!
//! Loading is all or nothing: the file is parsed and every value checked into a [`Preset`]
//! before anything uses it. Errors name the file, the line and column, and the field. Saving is
//! atomic (a temporary file, then a rename).

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer, Serialize};

use super::{Classification, ControlPoint, GradientOpacity, IsoLayer, Tf2d, TransferFunction};
use crate::camera::OrbitCamera;
use crate::method::Method;
use crate::render::{
    BlendMode, Clip, Crop, DEFAULT_MAX_STEPS, Gradients, Integration, RenderSettings, SampleAt,
    Sampling, Shading,
};
use crate::volume::Volume;

/// The newest preset format version this program reads and writes: 2 adds
/// `[gradient_opacity]`, 3 the 2D transfer function `[tf2d]`. A preset is written as the oldest
/// version that holds it (version 1 without either), which earlier programs read.
pub const VERSION: u32 = 3;

/// The version a preset with this gradient opacity and 2D transfer function is written as.
#[must_use]
pub fn version_for(gradient_opacity: &GradientOpacity, tf2d: &Tf2d) -> u32 {
    if !tf2d.is_off() {
        3
    } else if !gradient_opacity.is_off() {
        2
    } else {
        1
    }
}

/// A number in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(transparent)]
pub struct Unit(pub f64);

impl<'de> Deserialize<'de> for Unit {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = f64::deserialize(d)?;
        if (0.0..=1.0).contains(&v) {
            Ok(Self(v))
        } else {
            Err(serde::de::Error::custom(format!(
                "must be in [0, 1], got {v}"
            )))
        }
    }
}

/// A finite number greater than zero.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(transparent)]
pub struct Positive(pub f64);

impl<'de> Deserialize<'de> for Positive {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = f64::deserialize(d)?;
        if v.is_finite() && v > 0.0 {
            Ok(Self(v))
        } else {
            Err(serde::de::Error::custom(format!(
                "must be a positive number, got {v}"
            )))
        }
    }
}

/// A finite number.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
#[serde(transparent)]
pub struct Finite(pub f64);

impl<'de> Deserialize<'de> for Finite {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = f64::deserialize(d)?;
        if v.is_finite() {
            Ok(Self(v))
        } else {
            Err(serde::de::Error::custom(format!(
                "must be a finite number, got {v}"
            )))
        }
    }
}

/// Which dataset a preset was made for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetRef {
    pub name: String,
    pub dims: [usize; 3],
    /// `fnv1a64:<hex>` of the stored voxels (see [`fingerprint`]); optional.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingerprint: Option<String>,
}

/// One control point of the transfer function.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointSpec {
    pub value: Finite,
    /// Linear RGB; taken from the colormap when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub color: Option<[Unit; 3]>,
    pub alpha: Unit,
}

/// The classification of a preset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TfSpec {
    /// `lut` (control points), `none`, `thesis-scaled`, `thesis-graph`, `thesis-window`,
    /// `absorption`.
    #[serde(default = "default_kind")]
    pub kind: String,
    /// A named colormap colouring points that have no colour: see [`colormap`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub colormap: Option<String>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<PointSpec>,
    /// For the thesis TFs and absorption: RGBA (thesis) or RGB (absorption) colour.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub color: Option<Vec<Unit>>,
    /// For `absorption`: extinction per voxel at the top of the range.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<Positive>,
}

fn default_kind() -> String {
    "lut".into()
}

/// An iso-surface layer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerSpec {
    pub value: Finite,
    pub color: [Unit; 3],
    pub opacity: Unit,
}

/// Blinn–Phong parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShadingSpec {
    pub enabled: bool,
    pub ambient: Unit,
    pub diffuse: Unit,
    pub specular: Unit,
    pub shininess: Positive,
    pub gradient_step: Positive,
    /// `on-the-fly` (central differences at each sample) or `precomputed` (once per voxel).
    pub gradients: Gradients,
}

impl Default for ShadingSpec {
    fn default() -> Self {
        let s = Shading::default();
        Self {
            enabled: s.enabled,
            ambient: Unit(s.ambient),
            diffuse: Unit(s.diffuse),
            specular: Unit(s.specular),
            shininess: Positive(s.shininess),
            gradient_step: Positive(s.gradient_step),
            gradients: s.gradients,
        }
    }
}

/// How the image is made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RenderSpec {
    /// A [`Method`] name: `raycast`, `reference`, `slice-object` or `slice-view`.
    pub method: String,
    pub blend: BlendMode,
    /// Step in voxels.
    pub step: Positive,
    /// Where each segment is sampled: `mid` (second order, the default) or `start`.
    pub sample_at: SampleAt,
    /// `post` (each segment classified at its sample, the default) or `pre` (pre-integrated).
    #[serde(skip_serializing_if = "is_post")]
    pub classification: Integration,
    /// `fixed` segments (the default), `adaptive` or `refined` ones (ray casting,
    /// post-classified).
    #[serde(skip_serializing_if = "is_fixed")]
    pub sampling: Sampling,
    pub jitter: bool,
    pub early_termination: bool,
    pub background: [Unit; 3],
    /// The crop box, `lo` and `hi` per axis as fractions of the box; absent: the whole box.
    #[serde(skip_serializing_if = "Crop::is_full")]
    pub crop: Crop,
    /// Clip planes (`normal`, `d`: keeps n·p ≤ d in render space) and `cap`; absent: none.
    #[serde(skip_serializing_if = "is_no_clip")]
    pub clip: Clip,
}

fn is_no_clip(c: &Clip) -> bool {
    *c == Clip::default()
}

fn is_fixed(s: &Sampling) -> bool {
    *s == Sampling::Fixed
}

fn is_post(i: &Integration) -> bool {
    *i == Integration::Post
}

impl Default for RenderSpec {
    fn default() -> Self {
        Self {
            method: Method::Raycast.name().into(),
            blend: BlendMode::Composite,
            step: Positive(0.5),
            sample_at: SampleAt::Mid,
            classification: Integration::Post,
            sampling: Sampling::Fixed,
            jitter: true,
            early_termination: true,
            background: [Unit(0.0); 3],
            crop: Crop::FULL,
            clip: Clip::default(),
        }
    }
}

/// Window and level of the slice views, in data units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SliceSpec {
    pub window: Positive,
    pub level: Finite,
}

/// The camera, validated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraSpec {
    pub azimuth_deg: Finite,
    pub elevation_deg: Finite,
    pub distance: Positive,
    pub target: [Finite; 3],
    pub fov_y_deg: Positive,
    pub orthographic: bool,
}

impl Default for CameraSpec {
    fn default() -> Self {
        Self::from(&OrbitCamera::default())
    }
}

impl From<&OrbitCamera> for CameraSpec {
    fn from(c: &OrbitCamera) -> Self {
        Self {
            azimuth_deg: Finite(c.azimuth_deg),
            elevation_deg: Finite(c.elevation_deg),
            distance: Positive(c.distance),
            target: c.target.map(Finite),
            fov_y_deg: Positive(c.fov_y_deg),
            orthographic: c.orthographic,
        }
    }
}

/// A preset file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    pub version: u32,
    pub name: String,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dataset: Option<DatasetRef>,
    #[serde(default)]
    pub render: RenderSpec,
    pub transfer: TfSpec,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub layers: Vec<LayerSpec>,
    #[serde(default)]
    pub shading: ShadingSpec,
    #[serde(default)]
    pub camera: CameraSpec,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slices: Option<SliceSpec>,
    /// Gradient-magnitude opacity (version 2); absent: off (not written then).
    #[serde(default, skip_serializing_if = "GradientOpacity::is_off")]
    pub gradient_opacity: GradientOpacity,
    /// The 2D transfer function (version 3); absent: off (not written then).
    #[serde(default, skip_serializing_if = "Tf2d::is_off")]
    pub tf2d: Tf2d,
}

/// A preset that could not be read, naming the file and what is wrong.
#[derive(Debug)]
pub struct PresetError {
    pub path: PathBuf,
    pub message: String,
}

impl fmt::Display for PresetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.message)
    }
}

impl std::error::Error for PresetError {}

/// Names of the built-in colormaps.
pub const COLORMAPS: [&str; 5] = ["grey", "bone", "hot", "cool-warm", "flesh"];

/// A colormap at t ∈ [0, 1], linear RGB.
#[must_use]
pub fn colormap(name: &str, t: f64) -> Option<[f64; 3]> {
    let stops: &[(f64, [f64; 3])] = match name {
        "grey" => &[(0.0, [0.0; 3]), (1.0, [1.0; 3])],
        "bone" => &[
            (0.0, [0.0, 0.0, 0.0]),
            (0.375, [0.32, 0.32, 0.45]),
            (0.75, [0.65, 0.78, 0.78]),
            (1.0, [1.0, 1.0, 1.0]),
        ],
        "hot" => &[
            (0.0, [0.04, 0.0, 0.0]),
            (0.37, [1.0, 0.0, 0.0]),
            (0.75, [1.0, 1.0, 0.0]),
            (1.0, [1.0, 1.0, 1.0]),
        ],
        "cool-warm" => &[
            (0.0, [0.23, 0.3, 0.75]),
            (0.5, [0.87, 0.87, 0.87]),
            (1.0, [0.71, 0.02, 0.15]),
        ],
        "flesh" => &[
            (0.0, [0.55, 0.25, 0.15]),
            (0.5, [0.9, 0.6, 0.45]),
            (1.0, [1.0, 0.95, 0.9]),
        ],
        _ => return None,
    };
    let t = t.clamp(0.0, 1.0);
    let k = stops
        .partition_point(|(x, _)| *x <= t)
        .clamp(1, stops.len() - 1);
    let ((x0, c0), (x1, c1)) = (stops[k - 1], stops[k]);
    let w = if x1 > x0 {
        ((t - x0) / (x1 - x0)).clamp(0.0, 1.0)
    } else {
        1.0
    };
    Some(std::array::from_fn(|i| c0[i] + (c1[i] - c0[i]) * w))
}

/// A content fingerprint of a volume's stored voxels: FNV-1a, 64 bits, over the little-endian
/// bytes (the same for a scan in any container format).
#[must_use]
pub fn fingerprint(volume: &Volume) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in volume.data().to_le_bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("fnv1a64:{h:016x}")
}

impl Preset {
    /// Parse and check preset text; `path` names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, PresetError> {
        let err = |message: String| PresetError {
            path: path.to_path_buf(),
            message,
        };
        // The version first, so a newer file is refused with its own message.
        if let Ok(table) = text.parse::<toml::Table>() {
            match table.get("version") {
                Some(toml::Value::Integer(v)) if *v > i64::from(VERSION) => {
                    return Err(err(format!(
                        "preset version {v} is newer than this program, which reads version {VERSION}; update voxview"
                    )));
                }
                Some(toml::Value::Integer(v)) if *v < 1 => {
                    return Err(err(format!("field 'version': {v} is not a preset version")));
                }
                None => return Err(err("field 'version' is missing (version = 1)".into())),
                _ => {}
            }
        }
        let preset: Self = toml::from_str(text).map_err(|e| err(describe(&e, text)))?;
        preset.check().map_err(err)?;
        Ok(preset)
    }

    /// Read a preset file.
    pub fn load(path: &Path) -> Result<Self, PresetError> {
        let text = std::fs::read_to_string(path).map_err(|e| PresetError {
            path: path.to_path_buf(),
            message: if e.kind() == std::io::ErrorKind::NotFound {
                "file not found".into()
            } else {
                format!("cannot read: {e}")
            },
        })?;
        Self::parse(&text, path)
    }

    /// The preset as the text of a preset file.
    pub fn to_toml(&self) -> Result<String, String> {
        toml::to_string(self).map_err(|e| e.to_string())
    }

    /// Write the preset atomically.
    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        let text = self
            .to_toml()
            .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))?;
        crate::volume::io::write_atomic(path, |w| w.write_all(text.as_bytes()))
    }

    /// Checks that span fields (the field-level ones are done while parsing).
    fn check(&self) -> Result<(), String> {
        self.classification()?;
        self.gradient_opacity
            .validate()
            .map_err(|m| format!("field 'gradient_opacity': {m}"))?;
        if self.version < 2 && !self.gradient_opacity.is_off() {
            return Err(
                "field 'gradient_opacity' needs version = 2 (version 1 has no gradient opacity)"
                    .into(),
            );
        }
        self.tf2d
            .validate()
            .map_err(|m| format!("field 'tf2d': {m}"))?;
        if self.version < 3 && !self.tf2d.is_off() {
            return Err(
                "field 'tf2d' needs version = 3 (versions 1 and 2 have no 2D transfer function)"
                    .into(),
            );
        }
        if !self.tf2d.is_off() && self.render.classification == Integration::Pre {
            return Err(
                "field 'render.classification': \"pre\" takes a 1D transfer function; \
                        with 'tf2d' use \"post\""
                    .into(),
            );
        }
        if self.layers.len() > super::MAX_LAYERS {
            return Err(format!(
                "field 'layers': at most {} iso layers, got {}",
                super::MAX_LAYERS,
                self.layers.len()
            ));
        }
        if !Method::parse(&self.render.method).is_some_and(|m| Method::IN_PRESETS.contains(&m)) {
            return Err(format!(
                "field 'render.method': '{}' is not {}",
                self.render.method,
                Method::names(&Method::IN_PRESETS)
            ));
        }
        self.render
            .crop
            .validate()
            .map_err(|m| format!("field 'render.crop': {m}"))?;
        self.render
            .clip
            .validate()
            .map_err(|m| format!("field 'render.clip': {m}"))?;
        Ok(())
    }

    /// The method this preset renders with (checked at load).
    #[must_use]
    pub fn method(&self) -> Method {
        Method::parse(&self.render.method).unwrap_or(Method::Raycast)
    }

    /// The classification this preset describes.
    pub fn classification(&self) -> Result<Classification, String> {
        let t = &self.transfer;
        let color = |n: usize| -> Result<Vec<f64>, String> {
            let c = t.color.as_ref().ok_or_else(|| {
                format!("field 'transfer.color': kind '{}' needs a colour", t.kind)
            })?;
            if c.len() == n {
                Ok(c.iter().map(|u| u.0).collect())
            } else {
                Err(format!(
                    "field 'transfer.color': {} values, expected {n}",
                    c.len()
                ))
            }
        };
        Ok(match t.kind.as_str() {
            "lut" => {
                if t.points.is_empty() {
                    return Err(
                        "field 'transfer.points': a 'lut' transfer function needs points".into(),
                    );
                }
                if let Some(m) = t.colormap.as_ref().filter(|m| colormap(m, 0.0).is_none()) {
                    return Err(format!(
                        "field 'transfer.colormap': unknown colormap '{m}' (known: {})",
                        COLORMAPS.join(", ")
                    ));
                }
                let lo = t
                    .points
                    .iter()
                    .map(|p| p.value.0)
                    .fold(f64::INFINITY, f64::min);
                let hi = t
                    .points
                    .iter()
                    .map(|p| p.value.0)
                    .fold(f64::NEG_INFINITY, f64::max);
                let mut pts = Vec::with_capacity(t.points.len());
                for (i, p) in t.points.iter().enumerate() {
                    let color = match (p.color, &t.colormap) {
                        (Some(c), _) => c.map(|u| u.0),
                        (None, Some(m)) => {
                            let u = if hi > lo {
                                (p.value.0 - lo) / (hi - lo)
                            } else {
                                0.0
                            };
                            colormap(m, u).unwrap_or([1.0; 3])
                        }
                        (None, None) => {
                            return Err(format!(
                                "field 'transfer.points[{i}].color': missing, and no colormap is given"
                            ));
                        }
                    };
                    pts.push(ControlPoint {
                        value: p.value.0,
                        color,
                        alpha: p.alpha.0,
                    });
                }
                Classification::Lut(TransferFunction::new(pts)?)
            }
            "none" => Classification::Lut(TransferFunction::default()),
            "thesis-scaled" => {
                let c = color(4)?;
                Classification::ThesisScaled {
                    color: [c[0], c[1], c[2], c[3]],
                }
            }
            "thesis-graph" => Classification::ThesisGraph,
            "thesis-window" => {
                let c = color(4)?;
                Classification::ThesisWindow {
                    color: [c[0], c[1], c[2], c[3]],
                }
            }
            "absorption" => {
                let c = color(3)?;
                let density = t
                    .density
                    .ok_or("field 'transfer.density': 'absorption' needs a density")?;
                Classification::Absorption {
                    color: [c[0], c[1], c[2]],
                    density: density.0,
                }
            }
            other => {
                return Err(format!(
                    "field 'transfer.kind': '{other}' is not lut, none, thesis-scaled, thesis-graph, thesis-window or absorption"
                ));
            }
        })
    }

    /// The render settings this preset describes.
    ///
    /// # Panics
    /// Never for a preset from [`Preset::parse`] (its classification was checked there).
    #[must_use]
    pub fn settings(&self) -> RenderSettings {
        let classification = self
            .classification()
            .unwrap_or_else(|_| Classification::Lut(TransferFunction::default()));
        let s = &self.shading;
        RenderSettings {
            classification,
            layers: self
                .layers
                .iter()
                .map(|l| IsoLayer {
                    value: l.value.0,
                    color: l.color.map(|u| u.0),
                    opacity: l.opacity.0,
                })
                .collect(),
            shading: Shading {
                enabled: s.enabled,
                ambient: s.ambient.0,
                diffuse: s.diffuse.0,
                specular: s.specular.0,
                shininess: s.shininess.0,
                gradient_step: s.gradient_step.0,
                gradients: s.gradients,
            },
            blend: self.render.blend,
            step: self.render.step.0,
            sample_at: self.render.sample_at,
            integration: self.render.classification,
            sampling: self.render.sampling,
            jitter: self.render.jitter,
            early_termination: self.render.early_termination,
            max_steps: DEFAULT_MAX_STEPS,
            background: self.render.background.map(|u| u.0),
            crop: self.render.crop,
            clip: self.render.clip.clone(),
            gradient_opacity: self.gradient_opacity.clone(),
            tf2d: self.tf2d.clone(),
        }
    }

    /// A preset that describes these settings and camera.
    #[must_use]
    pub fn from_settings(
        name: &str,
        method: Method,
        settings: &RenderSettings,
        camera: &OrbitCamera,
        dataset: Option<DatasetRef>,
    ) -> Self {
        let unit3 = |c: [f64; 3]| c.map(|v| Unit(v.clamp(0.0, 1.0)));
        let transfer = match &settings.classification {
            Classification::Lut(tf) if tf.points.is_empty() => TfSpec {
                kind: "none".into(),
                colormap: None,
                points: Vec::new(),
                color: None,
                density: None,
            },
            Classification::Lut(tf) => TfSpec {
                kind: "lut".into(),
                colormap: None,
                points: tf
                    .points
                    .iter()
                    .map(|p| PointSpec {
                        value: Finite(p.value),
                        color: Some(unit3(p.color)),
                        alpha: Unit(p.alpha),
                    })
                    .collect(),
                color: None,
                density: None,
            },
            Classification::ThesisScaled { color } | Classification::ThesisWindow { color } => {
                TfSpec {
                    kind: if matches!(settings.classification, Classification::ThesisScaled { .. })
                    {
                        "thesis-scaled".into()
                    } else {
                        "thesis-window".into()
                    },
                    colormap: None,
                    points: Vec::new(),
                    color: Some(color.iter().map(|&c| Unit(c)).collect()),
                    density: None,
                }
            }
            Classification::ThesisGraph => TfSpec {
                kind: "thesis-graph".into(),
                colormap: None,
                points: Vec::new(),
                color: None,
                density: None,
            },
            Classification::Absorption { color, density } => TfSpec {
                kind: "absorption".into(),
                colormap: None,
                points: Vec::new(),
                color: Some(color.iter().map(|&c| Unit(c)).collect()),
                density: Some(Positive(*density)),
            },
        };
        let sh = &settings.shading;
        Self {
            version: version_for(&settings.gradient_opacity, &settings.tf2d),
            name: name.to_string(),
            description: String::new(),
            dataset,
            render: RenderSpec {
                method: method.name().to_string(),
                blend: settings.blend,
                step: Positive(settings.step),
                sample_at: settings.sample_at,
                // A 2D transfer function is post-classified (and `pre` with it is refused).
                classification: if settings.tf2d.is_off() {
                    settings.integration
                } else {
                    Integration::Post
                },
                sampling: settings.sampling,
                jitter: settings.jitter,
                early_termination: settings.early_termination,
                background: unit3(settings.background),
                crop: settings.crop,
                clip: settings.clip.clone(),
            },
            transfer,
            layers: settings
                .layers
                .iter()
                .map(|l| LayerSpec {
                    value: Finite(l.value),
                    color: unit3(l.color),
                    opacity: Unit(l.opacity),
                })
                .collect(),
            shading: ShadingSpec {
                enabled: sh.enabled,
                ambient: Unit(sh.ambient.clamp(0.0, 1.0)),
                diffuse: Unit(sh.diffuse.clamp(0.0, 1.0)),
                specular: Unit(sh.specular.clamp(0.0, 1.0)),
                shininess: Positive(sh.shininess),
                gradient_step: Positive(sh.gradient_step),
                gradients: sh.gradients,
            },
            camera: CameraSpec::from(camera),
            slices: None,
            gradient_opacity: settings.gradient_opacity.clone(),
            tf2d: settings.tf2d.clone(),
        }
    }

    /// The camera this preset describes.
    #[must_use]
    pub fn camera(&self) -> OrbitCamera {
        let c = &self.camera;
        OrbitCamera {
            azimuth_deg: c.azimuth_deg.0,
            elevation_deg: c.elevation_deg.0,
            distance: c.distance.0,
            target: c.target.map(|f| f.0),
            fov_y_deg: c.fov_y_deg.0,
            orthographic: c.orthographic,
        }
    }

    /// Whether the preset was made for this volume: the same dimensions, and the same content
    /// fingerprint when the preset has one.
    #[must_use]
    pub fn matches(&self, volume: &Volume, fingerprint_of: impl FnOnce() -> String) -> bool {
        match &self.dataset {
            None => false,
            Some(d) => {
                d.dims == volume.dims()
                    && d.fingerprint
                        .as_ref()
                        .is_none_or(|f| *f == fingerprint_of())
            }
        }
    }
}

/// The preset files (`*.toml`) under `dir`, recursively, sorted; an unreadable folder is an
/// error naming it.
pub fn find_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let entries = std::fs::read_dir(&d).map_err(|e| {
            std::io::Error::new(e.kind(), format!("cannot list {}: {e}", d.display()))
        })?;
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "toml") {
                files.push(p);
            }
        }
    }
    files.sort();
    Ok(files)
}

/// A toml error as "line L, column C: field 'F': message".
fn describe(e: &toml::de::Error, text: &str) -> String {
    let msg = e.message().trim().to_string();
    let Some(span) = e.span() else {
        return msg;
    };
    let before = &text[..span.start.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let col = before.len() - line_start + 1;
    // The key nearest before the error on its line (inline tables hold several).
    let prefix = &text[line_start..span.start.min(text.len())];
    let key = prefix.rfind('=').and_then(|eq| {
        prefix[..eq]
            .trim_end()
            .rsplit(|c: char| !(c.is_alphanumeric() || c == '_' || c == '-'))
            .next()
            .filter(|k| !k.is_empty())
    });
    match key {
        Some(k) => format!("line {line}, column {col}: field '{k}': {msg}"),
        None => {
            let src = text.lines().nth(line - 1).unwrap_or("").trim();
            format!("line {line}, column {col}: {msg} (at `{src}`)")
        }
    }
}
