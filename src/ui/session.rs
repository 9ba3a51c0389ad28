//! What the workstation remembers between runs: the dock layout (tabs, splits and their sizes),
//! the last volume, and its view state (the render state as a preset: TF, iso layers, shading,
//! method, step, camera, window/level). Written atomically when the window closes; read at the
//! next start. A file that cannot be read, is broken or is of another version is ignored with a
//! message naming the file and what is wrong; nothing of it is applied.

use std::path::{Path, PathBuf};

use egui_dock::DockState;
use serde::{Deserialize, Serialize};

use super::tab::Tab;
use crate::transfer::preset::Preset;

/// The version of the stored state this build writes and reads.
pub const SESSION_VERSION: u32 = 1;

/// The stored state.
#[derive(Serialize, Deserialize)]
pub struct Session {
    pub version: u32,
    pub dock: DockState<Tab>,
    /// The last volume: a file path or a phantom address.
    pub source: String,
    /// Its DICOM series and 4D timepoint, when chosen (absent in older files: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub series: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timepoint: Option<usize>,
    /// The view state of that volume, as preset TOML (read like any preset file).
    pub preset: String,
}

/// `$XDG_CONFIG_HOME/voxview/workstation.json`, else `~/.config/voxview/workstation.json`.
#[must_use]
pub fn default_path() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CONFIG_HOME")
        .map(PathBuf::from)
        .filter(|p| p.is_absolute())
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))?;
    Some(base.join("voxview").join("workstation.json"))
}

/// A restored state: the layout, the volume, and its view state already parsed.
pub struct Restored {
    pub dock: DockState<Tab>,
    pub source: String,
    pub series: Option<String>,
    pub timepoint: Option<usize>,
    pub preset: Preset,
}

impl Session {
    /// Read the stored state: `Ok(None)` when there is none yet; an error naming the file and
    /// what is wrong when it cannot be used (the whole of it is then ignored).
    pub fn load(path: &Path) -> Result<Option<Restored>, String> {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(format!("{}: {e}", path.display())),
        };
        // The version first, so an old or newer file says so rather than failing on a field.
        let version = serde_json::from_str::<serde_json::Value>(&text)
            .map_err(|e| format!("{}: not JSON: {e}", path.display()))?
            .get("version")
            .and_then(serde_json::Value::as_u64);
        if version != Some(u64::from(SESSION_VERSION)) {
            return Err(format!(
                "{}: version {} (this build reads version {SESSION_VERSION})",
                path.display(),
                version.map_or_else(|| "missing".to_string(), |v| v.to_string())
            ));
        }
        let s: Self =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        if s.dock.iter_all_tabs().next().is_none() {
            return Err(format!("{}: the layout has no tabs", path.display()));
        }
        let preset = Preset::parse(&s.preset, path)
            .map_err(|e| format!("{}: its view state: {e}", path.display()))?;
        Ok(Some(Restored {
            dock: s.dock,
            source: s.source,
            series: s.series,
            timepoint: s.timepoint,
            preset,
        }))
    }

    /// Write the state atomically (the old file stays whole if writing fails).
    pub fn save(&self, path: &Path) -> Result<(), String> {
        let text = serde_json::to_string_pretty(self).map_err(|e| e.to_string())?;
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        crate::volume::io::write_atomic(path, |w| w.write_all(text.as_bytes()))
            .map_err(|e| format!("{}: {e}", path.display()))
    }
}
