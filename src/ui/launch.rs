//! How the workstation starts: the volume, the presets folder, the recent-files list, and
//! whether a script drives it.

use std::path::{Path, PathBuf};

use crate::volume::io::LoadOptions;

/// How the workstation starts.
#[derive(Debug, Clone)]
pub struct Launch {
    /// A volume file or phantom address; the built-in phantom when `None`.
    pub source: Option<String>,
    /// Options for loading `source` (raw layout, memory limit).
    pub load: LoadOptions,
    /// Where shipped and saved presets are looked for.
    pub presets_dir: PathBuf,
    /// The recent-files list; `None` keeps no list.
    pub recent_file: Option<PathBuf>,
    /// Where screenshots go.
    pub screenshot_dir: PathBuf,
    /// A scripted run instead of an interactive one.
    pub automation: Option<Automation>,
    /// Window size in points.
    pub window_size: Option<[f32; 2]>,
    /// A preset to apply after opening.
    pub preset: Option<PathBuf>,
    /// Where the layout, the last volume and its view state are remembered between runs
    /// (`super::session`); `None` remembers nothing.
    pub session_file: Option<PathBuf>,
}

/// The built-in volume: the 3D Shepp–Logan head phantom, generated at start.
pub const BUILT_IN: &str = "phantom:shepp-logan:128";

impl Launch {
    /// Start on `source` (or the built-in volume) with the defaults for everything else.
    #[must_use]
    pub fn new(source: Option<String>) -> Self {
        Self {
            source,
            load: LoadOptions::default(),
            presets_dir: default_presets_dir(),
            recent_file: None,
            screenshot_dir: PathBuf::from("."),
            automation: None,
            window_size: None,
            preset: None,
            session_file: None,
        }
    }
}

/// `presets/` in the working directory if there is one, else the one in the source tree this
/// program was built from.
#[must_use]
pub fn default_presets_dir() -> PathBuf {
    let here = PathBuf::from("presets");
    if here.is_dir() {
        here
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("presets")
    }
}

/// What a scripted run does.
#[derive(Debug, Clone)]
pub enum Automation {
    /// Write `workstation.png` and one PNG per tab into `dir`, then close.
    Screenshots { dir: PathBuf },
    /// Time `frames` frames in each phase, print a summary, write CSV to `out`, then close.
    Bench {
        frames: usize,
        out: Option<PathBuf>,
        /// The 3D image size the window is adjusted to (pixels).
        target: (u32, u32),
    },
    /// Resize the window `resizes` times, each while another thread submits work to the device
    /// (as a loader's upload does), then write a screenshot of the window named
    /// `resize-stress.png` into `dir`, print what the surface went through and close.
    ResizeStress { resizes: u32, dir: PathBuf },
}

impl Automation {
    /// Whether the run wants every tab on screen (the benchmark does).
    #[must_use]
    pub fn all_visible(&self) -> bool {
        matches!(self, Self::Bench { .. })
    }
}
