//! The dock's tabs and what every tab shares that needs no state: the tab names, the slice
//! views' slots, the status message, number formatting.

use crate::inspect::Axis;

/// The dock tabs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Tab {
    View3d,
    Slice(Axis),
    Transfer,
    Compare,
}

impl Tab {
    pub const ALL: [Self; 6] = [
        Self::View3d,
        Self::Slice(Axis::Axial),
        Self::Slice(Axis::Coronal),
        Self::Slice(Axis::Sagittal),
        Self::Transfer,
        Self::Compare,
    ];

    #[must_use]
    pub fn title(self) -> &'static str {
        match self {
            Self::View3d => "3D view",
            Self::Slice(a) => a.name(),
            Self::Transfer => "Transfer function",
            Self::Compare => "Compare",
        }
    }

    /// A file-name form of the title.
    #[must_use]
    pub fn slug(self) -> &'static str {
        match self {
            Self::View3d => "3d-view",
            Self::Slice(Axis::Axial) => "axial",
            Self::Slice(Axis::Coronal) => "coronal",
            Self::Slice(Axis::Sagittal) => "sagittal",
            Self::Transfer => "transfer-function",
            Self::Compare => "compare",
        }
    }
}

/// Index of a slice axis among the three views.
#[must_use]
pub fn slot(axis: Axis) -> usize {
    match axis {
        Axis::Axial => 0,
        Axis::Coronal => 1,
        Axis::Sagittal => 2,
    }
}

/// A message in the status bar.
#[derive(Debug, Clone, Default)]
pub struct Status {
    pub text: String,
    pub error: bool,
}

/// Value with a sensible number of digits.
#[must_use]
pub fn fmt_value(v: f64) -> String {
    if v == v.trunc() && v.abs() < 1e9 {
        format!("{v:.0}")
    } else if v.abs() >= 100.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.4}")
    }
}
