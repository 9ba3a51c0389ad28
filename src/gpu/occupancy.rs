//! Exact empty-space skipping on the GPU: the per-macrocell occupancy of the volume's min–max
//! grid (`src/skipping.rs`) under a classification and its iso layers, as an `R8Uint` 3D texture
//! for the ray caster and on the CPU for the slicing methods to drop empty slices.

use super::GpuContext;
use super::classify::{ClassTable, LUT_SIZE, TF2D_COLUMNS};
use super::texture::VolumeTexture;
use crate::render::{BlendMode, RenderSettings};
use crate::skipping::{MinMaxGrid, StepGrid};
use crate::transfer::{Classification, IsoLayer, Tf2d};

/// What an occupancy depends on (besides the volume): the classification, the iso layers and
/// whether segments are pre-integrated (then the table's entries decide, and its step);
/// `None` when nothing is skipped (skipping off, or a blend mode that sees every sample).
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyKey(pub Option<OccupancyInputs>);

/// What an occupancy depends on: the classification, the iso layers, the pre-integration
/// table's step (f64 bits), the 2D transfer function and adaptive sampling's inputs, when they
/// apply.
pub type OccupancyInputs = (
    Classification,
    Vec<IsoLayer>,
    Option<u64>,
    Option<Tf2d>,
    Option<AdaptiveInputs>,
);

/// What adaptive sampling's multipliers depend on besides the classification and iso layers
/// (f64 bits): the step, and shading's on/off, ambient, diffuse and specular factors.
pub type AdaptiveInputs = [u64; 5];

impl OccupancyKey {
    #[must_use]
    pub fn of(settings: &RenderSettings, skip: bool) -> Self {
        Self(Self::skips(settings, skip).then(|| {
            (
                settings.classification.clone(),
                settings.layers.clone(),
                Self::pre_step(settings),
                settings.tf2d_on().then(|| settings.tf2d.clone()),
                Self::adaptive(settings),
            )
        }))
    }

    /// Adaptive sampling's inputs, if it applies.
    fn adaptive(settings: &RenderSettings) -> Option<AdaptiveInputs> {
        let sh = &settings.shading;
        settings.adaptive().then(|| {
            [
                settings.step.to_bits(),
                u64::from(sh.enabled),
                sh.ambient.to_bits(),
                sh.diffuse.to_bits(),
                sh.specular.to_bits(),
            ]
        })
    }

    /// The step of the pre-integration table, if segments are pre-integrated.
    fn pre_step(settings: &RenderSettings) -> Option<u64> {
        settings.pre_integrated().then(|| settings.step.to_bits())
    }

    /// Whether cells are looked up with these settings: anything skipped, or adaptive segments.
    fn skips(settings: &RenderSettings, skip: bool) -> bool {
        (skip && settings.blend == BlendMode::Composite) || settings.adaptive()
    }

    /// Whether an occupancy of this key serves these settings (`*self == Self::of(…)`, without
    /// cloning).
    #[must_use]
    pub fn matches(&self, settings: &RenderSettings, skip: bool) -> bool {
        match &self.0 {
            None => !Self::skips(settings, skip),
            Some((c, layers, pre, tf2d, adaptive)) => {
                Self::skips(settings, skip)
                    && *c == settings.classification
                    && *layers == settings.layers
                    && *pre == Self::pre_step(settings)
                    && match tf2d {
                        Some(t) => settings.tf2d_on() && *t == settings.tf2d,
                        None => !settings.tf2d_on(),
                    }
                    && *adaptive == Self::adaptive(settings)
            }
        }
    }
}

/// The occupancy of every macrocell, or "everything occupied" when not skipping.
#[derive(Debug)]
pub struct Occupancy {
    pub key: OccupancyKey,
    /// Per-cell occupancy (R8Uint, 1×1×1 "occupied" when not skipping).
    pub view: wgpu::TextureView,
    /// Whether the ray caster leaps over empty cells.
    pub skip: bool,
    /// Whether the texture holds adaptive sampling's multipliers
    /// ([`crate::skipping::StepGrid`]) instead: the ray caster then takes segments of that many
    /// steps and leaps over nothing.
    pub adaptive: bool,
    /// The occupancy on the CPU (cells along x, y, z; one byte a cell), for the slicing
    /// methods to drop slices that only cross empty cells.
    pub cells: Option<([usize; 3], Vec<u8>)>,
}

/// Per-cell occupancy of `grid` (1 = sample it) for a classification and iso layers, as the
/// skipping ray caster uses it; computed on the CPU. With pre-integrated segments (`pre`, the
/// table), a cell is empty when no table entry between its values has opacity: then a segment
/// with both ends in it, or in neighbouring empty cells (whose ranges overlap), is transparent.
/// With the 2D transfer function, a value column is visible when any gradient row of its table
/// is. `class`: the classification table of these settings, whose tables are read (built here
/// when `None`).
#[must_use]
pub fn cell_occupancy(
    settings: &RenderSettings,
    volume: &VolumeTexture,
    range: [f64; 2],
    grid: &MinMaxGrid,
    class: Option<&ClassTable>,
) -> Vec<u8> {
    let pre = class.and_then(|c| c.pre.as_ref());
    let tf2d = match class.and_then(|c| c.tf2d.as_deref()) {
        Some(t) => Some(std::borrow::Cow::Borrowed(t)),
        None => super::classify::tf2d_entries(settings, range).map(std::borrow::Cow::Owned),
    };
    let alphas: Vec<f32> = match (pre, tf2d) {
        (Some(t), _) => t.visible.iter().map(|&v| f32::from(u8::from(v))).collect(),
        // The 2D table: a value column is visible when any of its gradient rows is (a cell's
        // gradients are not bounded, its values are).
        (None, Some(t)) => (0..TF2D_COLUMNS)
            .map(|i| {
                t.iter()
                    .skip(i)
                    .step_by(TF2D_COLUMNS)
                    .map(|e| e[3])
                    .fold(0.0, f32::max)
            })
            .collect(),
        (None, None) => settings
            .classification
            .lut(range, LUT_SIZE)
            .iter()
            .map(|e| e[3])
            .collect(),
    };
    let (t_lo, t_hi) = (
        volume.texture_from_data(range[0]),
        volume.texture_from_data(range[1]),
    );
    let last = (alphas.len() - 1) as f64;
    // Stored value → texture value → LUT coordinate.
    let to_lut = |stored: f64| {
        let t = (stored - volume.bias) / volume.scale;
        if t_hi > t_lo {
            (t - t_lo) / (t_hi - t_lo) * last
        } else {
            0.0
        }
    };
    let iso: Vec<f64> = settings
        .layers
        .iter()
        .map(|l| (l.value - volume.intercept) / volume.slope)
        .collect();
    grid.occupancy(&alphas, to_lut, &iso)
}

impl Occupancy {
    /// "Everything occupied": no macrocell skipping (a brick pool skips by bricks instead).
    #[must_use]
    pub fn none(ctx: &GpuContext) -> Self {
        Self {
            key: OccupancyKey(None),
            view: texture(ctx, [1, 1, 1], &[1]),
            skip: false,
            adaptive: false,
            cells: None,
        }
    }

    /// Skipping by given cells (`cells` along x, y, z; one byte a cell, 0 empty): a brick pool's
    /// bricks, from its page table.
    #[must_use]
    pub fn of_cells(ctx: &GpuContext, cells: [u32; 3], occ: &[u8]) -> Self {
        Self {
            key: OccupancyKey(None),
            view: texture(ctx, cells, occ),
            skip: true,
            adaptive: false,
            cells: None,
        }
    }

    /// The occupancy for these settings (skipping applies to compositing; MIP, MinIP and
    /// average sample everything).
    #[must_use]
    #[allow(clippy::too_many_arguments)] // the volume's parts the cells are classified with
    pub fn build(
        ctx: &GpuContext,
        settings: &RenderSettings,
        skip: bool,
        volume: &VolumeTexture,
        range: [f64; 2],
        spacing: glam::DVec3,
        grid: &MinMaxGrid,
        class: Option<&ClassTable>,
    ) -> Self {
        let key = OccupancyKey::of(settings, skip);
        if key.0.is_none() {
            return Self {
                key,
                view: texture(ctx, [1, 1, 1], &[1]),
                skip: false,
                adaptive: false,
                cells: None,
            };
        }
        let dims = grid.cells.map(|c| c as u32);
        // The slicing methods drop slices by the occupancy when skipping.
        let occ = (skip && settings.blend == BlendMode::Composite)
            .then(|| cell_occupancy(settings, volume, range, grid, class))
            // Nothing to leap over (a dense scene): no cell lookups at every sample either.
            .filter(|occ| occ.contains(&0));
        let cells = occ.clone().map(|occ| (grid.cells, occ));
        if settings.adaptive() {
            let map = crate::volume::ValueMap {
                slope: volume.slope,
                intercept: volume.intercept,
            };
            let steps = StepGrid::build(grid, range, map, spacing, settings);
            // Where no cell lengthens a segment the rule is the fixed one with skipping's
            // leaps: the same image (tests/gpu_raycast.rs), drawn by the fixed path, which
            // makes no cell lookups where nothing is empty.
            if steps.lengthens() {
                return Self {
                    key,
                    view: texture(ctx, dims, &steps.multipliers),
                    skip: false,
                    adaptive: true,
                    cells,
                };
            }
        }
        match occ {
            Some(occ) => Self {
                key,
                view: texture(ctx, dims, &occ),
                skip: true,
                adaptive: false,
                cells,
            },
            None => Self {
                key,
                view: texture(ctx, [1, 1, 1], &[1]),
                skip: false,
                adaptive: false,
                cells: None,
            },
        }
    }
}

/// A `R8Uint` 3D texture of per-cell occupancy.
fn texture(ctx: &GpuContext, cells: [u32; 3], occ: &[u8]) -> wgpu::TextureView {
    super::image::texture_with_data(
        ctx,
        "occupancy",
        cells,
        wgpu::TextureDimension::D3,
        wgpu::TextureFormat::R8Uint,
        occ,
    )
    .create_view(&wgpu::TextureViewDescriptor::default())
}
