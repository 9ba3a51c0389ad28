//! Command-line pieces shared by subcommands: how a volume is named and, for raw files, laid out.

use clap::Args;
use glam::DVec3;

use crate::volume::Volume;
use crate::volume::io::{self, Endian, LoadError, LoadOptions, RawSpec};

/// The layout of raw files and the memory limit, for any command that loads a volume.
#[derive(Debug, Clone, Args)]
pub struct LayoutArgs {
    /// Raw files: dimensions, e.g. 256x256x108
    #[arg(long, value_name = "XxYxZ")]
    pub dims: Option<String>,
    /// Raw files: voxel type (u8 i8 u16 i16 u32 i32 f32 f64)
    #[arg(long = "type", value_name = "TYPE")]
    pub voxel_type: Option<String>,
    /// Raw files: byte order
    #[arg(long, value_name = "little|big", default_value = "little")]
    pub endian: String,
    /// Raw files: voxel spacing in mm, e.g. 0.957,0.957,1.5
    #[arg(long, value_name = "X,Y,Z")]
    pub spacing: Option<String>,
    /// Raw files: bytes to skip before the voxels
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub header_bytes: u64,
    /// DICOM folders: which series to load, N (as `info` lists them) or a Series Instance UID
    #[arg(long, value_name = "N|UID")]
    pub series: Option<String>,
    /// 4D NIfTI files and OME-Zarr images: which time point to load, from 1 (default: the first)
    #[arg(long, value_name = "N")]
    pub timepoint: Option<usize>,
    /// OME-Zarr: the resolution level, 0 the finest (default: the finest that fits --max-mib; the workstation opens a store whose finest level does not fit at its finest level within 256 MiB, and its 3D view ray casts every level by bricks)
    #[arg(long, value_name = "N")]
    pub level: Option<usize>,
    /// OME-Zarr: which channel to load, from 1 (default: the first)
    #[arg(long, value_name = "N")]
    pub channel: Option<usize>,
    /// Refuse volumes that need more memory than this many MiB
    #[arg(long, value_name = "MiB", default_value_t = io::DEFAULT_MAX_BYTES >> 20)]
    pub max_mib: u64,
}

impl LayoutArgs {
    /// The load options these arguments describe; an error names the bad flag.
    pub fn options(&self) -> Result<LoadOptions, String> {
        let raw_flags = self.dims.is_some() || self.voxel_type.is_some() || self.spacing.is_some();
        let raw = if raw_flags {
            let dims = self
                .dims
                .as_deref()
                .ok_or("--type and --spacing describe a raw file, which also needs --dims")?;
            let dims: [usize; 3] = io::parse_triple(dims)
                .ok_or_else(|| format!("--dims '{dims}' is not three integers like 256x256x108"))?;
            let ty = self
                .voxel_type
                .as_deref()
                .ok_or("a raw file needs --type (u8 i8 u16 i16 u32 i32 f32 f64)")?;
            let ty = RawSpec::parse_type(ty).ok_or_else(|| {
                format!("--type '{ty}' is not one of u8 i8 u16 i16 u32 i32 f32 f64")
            })?;
            let endian = match self.endian.as_str() {
                "little" | "le" => Endian::Little,
                "big" | "be" => Endian::Big,
                e => return Err(format!("--endian '{e}' is not little or big")),
            };
            let spacing = match &self.spacing {
                None => None,
                Some(s) => {
                    let v: [f64; 3] = io::parse_triple(s).ok_or_else(|| {
                        format!("--spacing '{s}' is not three numbers like 0.9,0.9,1.5")
                    })?;
                    if !v.iter().all(|x| x.is_finite() && *x > 0.0) {
                        return Err(format!("--spacing '{s}': each value must be positive"));
                    }
                    Some(DVec3::from_array(v))
                }
            };
            Some(RawSpec {
                dims,
                ty,
                endian,
                spacing,
                header_bytes: self.header_bytes,
            })
        } else {
            None
        };
        Ok(LoadOptions {
            max_bytes: self.max_mib.saturating_mul(1 << 20),
            raw,
            series: self.series.clone(),
            timepoint: self.timepoint,
            level: self.level,
            channel: self.channel,
            progress: None,
        })
    }

    /// Load a volume file or phantom address with these options.
    pub fn load(&self, source: &str) -> anyhow::Result<Volume> {
        let opts = self.options().map_err(anyhow::Error::msg)?;
        let volume = io::load(source, &opts).map_err(|e: LoadError| anyhow::Error::new(e))?;
        if let Some(note) = volume.note() {
            eprintln!("{source}: {note}");
        }
        Ok(volume)
    }
}

/// A volume given as the positional argument.
#[derive(Debug, Clone, Args)]
pub struct VolumeArgs {
    /// Volume file (.nrrd .nhdr .mhd .mha .nii .nii.gz .dat .den .raw), a DICOM folder, DICOMDIR
    /// or .dcm file, or phantom:NAME[:SIZE[:TYPE]]
    pub volume: String,
    #[command(flatten)]
    pub layout: LayoutArgs,
}

impl VolumeArgs {
    /// Load the volume.
    pub fn load(&self) -> anyhow::Result<Volume> {
        self.layout.load(&self.volume)
    }
}

/// Parse `WxH` (each 1…16384).
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once('x')
        .ok_or_else(|| format!("size '{s}' is not WxH, e.g. 512x512"))?;
    let parse = |v: &str| {
        v.parse::<u32>()
            .ok()
            .filter(|n| (1..=16384).contains(n))
            .ok_or_else(|| format!("size '{s}': each side must be 1…16384"))
    };
    Ok((parse(w)?, parse(h)?))
}

/// Methods on the command line: their names, each with its line of help.
impl clap::ValueEnum for crate::method::Method {
    fn value_variants<'a>() -> &'a [Self] {
        Self::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.name()).help(self.help()))
    }
}

/// Segment lengths on the command line.
impl clap::ValueEnum for crate::render::Sampling {
    fn value_variants<'a>() -> &'a [Self] {
        &Self::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(
            clap::builder::PossibleValue::new(self.name()).help(match self {
                Self::Fixed => "every segment one step long",
                Self::Adaptive => {
                    "segments of up to 64 steps where the cells bound the classification's change"
                }
                Self::Refined => {
                    "one step, and sevenths of it where a segment or the next is visible (surfaces)"
                }
            }),
        )
    }
}

/// Sample positions on the command line.
impl clap::ValueEnum for crate::render::SampleAt {
    fn value_variants<'a>() -> &'a [Self] {
        &Self::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(
            clap::builder::PossibleValue::new(self.name()).help(match self {
                Self::Start => "each segment at its start: the left Riemann sum, first order",
                Self::Mid => "each segment at its midpoint: second order",
            }),
        )
    }
}

/// Classifications on the command line.
impl clap::ValueEnum for crate::render::Integration {
    fn value_variants<'a>() -> &'a [Self] {
        &Self::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(
            clap::builder::PossibleValue::new(self.name()).help(match self {
                Self::Post => "each segment classified at its one sample",
                Self::Pre => {
                    "each segment's classification integrated, value linear between its ends"
                }
            }),
        )
    }
}

/// Gradient sources on the command line.
impl clap::ValueEnum for crate::render::Gradients {
    fn value_variants<'a>() -> &'a [Self] {
        &Self::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(
            clap::builder::PossibleValue::new(self.name()).help(match self {
                Self::OnTheFly => "central differences at every sample (six more samples)",
                Self::Precomputed => {
                    "central differences once per voxel, interpolated (one more sample)"
                }
            }),
        )
    }
}
