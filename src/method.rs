//! The rendering methods: one enum for the command line, `bench`, presets and the workstation,
//! parsed and printed here and nowhere else; the `methods!` table below is the one list of them.
//! Which GPU code renders a method is registered in `gpu::scene` (one arm); what a method needs
//! besides the shared settings is in [`MethodOptions`].

use std::fmt;
use std::str::FromStr;

/// The enum, its list and its names from one table: a method is one line here.
macro_rules! methods {
    ($($(#[$doc:meta])* $variant:ident => ($name:literal, $label:literal, $help:literal),)*) => {
        /// A way to render a volume.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum Method {
            $($(#[$doc])* $variant,)*
        }

        impl Method {
            /// Every method.
            pub const ALL: &[Self] = &[$(Self::$variant,)*];

            /// What is said of the method: its names and help.
            #[must_use]
            pub fn info(self) -> MethodInfo {
                match self {
                    $(Self::$variant => MethodInfo {
                        name: $name,
                        label: $label,
                        help: $help,
                    },)*
                }
            }
        }
    };
}

methods! {
    /// Single-pass GPU ray casting.
    Raycast => ("raycast", "Ray casting", "Single-pass GPU ray casting"),
    /// View-aligned texture slicing.
    SliceView => (
        "slice-view",
        "View-aligned slicing",
        "View-aligned texture slicing (slice distance = --step)"
    ),
    /// Object-aligned texture slicing.
    SliceObject => (
        "slice-object",
        "Object-aligned slicing",
        "Object-aligned texture slicing (slice distance = --step)"
    ),
    /// One textured slice through the volume ([`MethodOptions::plane`]).
    SliceSingle => (
        "slice-single",
        "Single slice",
        "One textured slice (--slice-axis, --slice-position)"
    ),
    /// The f64 CPU reference renderer (trilinear sampling).
    Reference => (
        "reference",
        "CPU reference (f64)",
        "The f64 CPU reference renderer (trilinear sampling)"
    ),
}

impl Method {
    /// The GPU methods that render the whole volume: the workstation's 3D view and `bench`.
    pub const VOLUME_GPU: [Self; 3] = [Self::Raycast, Self::SliceView, Self::SliceObject];

    /// The methods a preset file may name.
    pub const IN_PRESETS: [Self; 4] = [
        Self::Raycast,
        Self::Reference,
        Self::SliceObject,
        Self::SliceView,
    ];

    /// The name on the command line and in preset files.
    #[must_use]
    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// The name people read (menus, tables).
    #[must_use]
    pub fn label(self) -> &'static str {
        self.info().label
    }

    /// One line of help.
    #[must_use]
    pub fn help(self) -> &'static str {
        self.info().help
    }

    /// The method of a name.
    #[must_use]
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|m| m.name() == s)
    }

    /// `a, b or c` of the names in `list`, for error messages.
    #[must_use]
    pub fn names(list: &[Self]) -> String {
        let names: Vec<&str> = list.iter().map(|m| m.name()).collect();
        match names.split_last() {
            None => String::new(),
            Some((last, [])) => (*last).to_string(),
            Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        }
    }
}

/// A method's names and help.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MethodInfo {
    /// On the command line and in preset files.
    pub name: &'static str,
    /// In menus and tables.
    pub label: &'static str,
    pub help: &'static str,
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::parse(s).ok_or_else(|| format!("'{s}' is not {}", Self::names(Self::ALL)))
    }
}

/// A plane through the volume: unit-less normal in render space (need not be unit) and signed
/// distance from the centre in world units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    pub normal: [f64; 3],
    pub offset: f64,
}

/// What a method needs besides the shared render settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MethodOptions {
    /// Skip empty space (exact: the image is the same either way).
    pub skip: bool,
    /// Slicing: correct opacity for each ray's real path between slices.
    pub correct_path: bool,
    /// The single slice's plane.
    pub plane: Plane,
    /// Ray casting with iso layers: march to the first crossing in a loop without the iso
    /// code, then on with it (exact: the image is the same either way).
    pub iso_split: bool,
    /// Ray casting on a CPU adapter: a dispatch's rows of workgroups in a stride across the
    /// band, not top to bottom (exact: the image is the same either way). lavapipe hands each
    /// of its threads an equal run of a dispatch's workgroups, so the thread given the rows of
    /// background waits for the one given the head (docs/PERFORMANCE.md, "Workgroup rows in a
    /// stride").
    pub spread_rows: bool,
}

impl Default for MethodOptions {
    fn default() -> Self {
        Self {
            skip: true,
            correct_path: false,
            plane: Plane {
                normal: [0.0, 0.0, 1.0],
                offset: 0.0,
            },
            iso_split: true,
            spread_rows: true,
        }
    }
}

/// How much a rendering may be simplified to keep a window responsive.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Quality {
    /// As asked.
    #[default]
    Full,
    /// While the user drags: `scale` of the resolution (0 < scale ≤ 1), and a longer step —
    /// samples along a ray thin out with the pixels — twice the step down to a scale of 0.35,
    /// four times below (few distinct steps, so few classification uploads).
    Coarse { scale: f32 },
}

impl Quality {
    /// The image size and the step (voxels) a rendering of `size` at `step` uses.
    #[must_use]
    pub fn apply(self, size: (u32, u32), step: f64) -> ((u32, u32), f64) {
        match self {
            Self::Full => (size, step),
            Self::Coarse { scale } => {
                let scaled = |n: u32| ((n as f32 * scale).round() as u32).max(1);
                let k = if scale > 0.35 { 2.0 } else { 4.0 };
                ((scaled(size.0), scaled(size.1)), step * k)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for &m in Method::ALL {
            assert_eq!(Method::parse(m.name()), Some(m));
            assert_eq!(m.to_string().parse::<Method>(), Ok(m));
        }
        assert!("splat".parse::<Method>().is_err());
        assert_eq!(
            Method::names(&Method::VOLUME_GPU),
            "raycast, slice-view or slice-object"
        );
    }

    #[test]
    fn coarse_quality_lowers_the_resolution_and_lengthens_the_step() {
        assert_eq!(Quality::Full.apply((300, 200), 0.5), ((300, 200), 0.5));
        assert_eq!(
            Quality::Coarse { scale: 0.5 }.apply((300, 200), 0.5),
            ((150, 100), 1.0)
        );
        assert_eq!(
            Quality::Coarse { scale: 0.125 }.apply((300, 3), 0.5),
            ((38, 1), 2.0)
        );
    }
}
