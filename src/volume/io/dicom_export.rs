//! Writing a volume as a DICOM series: one CT (or MR) Image Storage file per slice, or one
//! Enhanced CT object with every slice a frame. The DICOM reader's tests and the cross-check
//! against `dcm2niix` (`tests/dicom.rs`) build their series with it, including the
//! variants real exports have: files in shuffled order under meaningless names, a different
//! rescale for every slice, an oblique orientation, a missing slice, a gantry tilt, MONOCHROME1,
//! implicit VR, JPEG Lossless ([`super::jpeg_lossless`]) and JPEG Baseline.
//!
//! Voxels are written as stored integers `(v − intercept) / slope` (the slope and intercept of
//! each slice chosen so that the integers are exact); the volume's placement becomes Image
//! Position/Orientation (Patient), read as LPS millimetres.

use std::path::{Path, PathBuf};

use dicom_core::value::{DataSetSequence, PixelFragmentSequence};
use dicom_core::{DataElement, PrimitiveValue, Tag, VR};
use dicom_dictionary_std::{tags, uids};
use dicom_object::{FileMetaTableBuilder, InMemDicomObject};
use glam::{DMat3, DVec3};

use crate::volume::Volume;

/// How the pixel data is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    /// Native 16-bit words.
    None,
    /// JPEG Lossless, first-order prediction (1.2.840.10008.1.2.4.70), 16-bit samples.
    JpegLossless,
    /// JPEG Baseline (1.2.840.10008.1.2.4.50) at this quality (1–100), 8-bit samples: every
    /// stored value must fit 0–255. Lossy.
    JpegBaseline(u8),
}

impl Compression {
    fn bits(self) -> u16 {
        if matches!(self, Self::JpegBaseline(_)) {
            8
        } else {
            16
        }
    }
}

/// How to write the series.
#[derive(Debug, Clone)]
pub struct Export {
    /// Series Instance UID (also the root of every other UID).
    pub series_uid: String,
    pub description: String,
    pub series_number: i32,
    /// "CT" or "MR".
    pub modality: String,
    /// Give each slice its own Rescale Slope/Intercept (cycling through a few exact pairs).
    pub vary_rescale: bool,
    /// Shuffle the order of files and Instance Numbers with this seed (names are random too).
    pub shuffle: Option<u64>,
    /// Rotate the volume's axes (and origin about the volume's centre) by this rotation.
    pub rotation: DMat3,
    /// Leave out this slice (0-based, in volume order).
    pub drop_slice: Option<usize>,
    /// Offset each slice along the row direction by `tan(tilt) × distance along the stack`.
    pub tilt_degrees: f64,
    /// Store MONOCHROME1 (inverted values).
    pub monochrome1: bool,
    /// Implicit VR little endian instead of explicit.
    pub implicit: bool,
    /// How the pixels are stored: native, or one JPEG fragment a frame.
    pub compression: Compression,
    /// One Enhanced CT multi-frame object instead of one file per slice.
    pub multi_frame: bool,
    /// Window Center/Width to write.
    pub window: Option<[f64; 2]>,
}

impl Default for Export {
    fn default() -> Self {
        Self {
            series_uid: "1.2.826.0.1.3680043.10.1361.1".into(),
            description: "voxview export".into(),
            series_number: 1,
            modality: "CT".into(),
            vary_rescale: false,
            shuffle: None,
            rotation: DMat3::IDENTITY,
            drop_slice: None,
            tilt_degrees: 0.0,
            monochrome1: false,
            implicit: false,
            compression: Compression::None,
            multi_frame: false,
            window: None,
        }
    }
}

/// The (slope, intercept offset below the minimum) pairs `vary_rescale` cycles through: every
/// integer value stays an exact integer stored value.
const RESCALES: [(f64, f64); 4] = [(1.0, 0.0), (0.5, 10.0), (1.0, 1000.0), (0.25, 24.0)];

/// A small deterministic generator (splitmix64) for the shuffle.
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn ds(values: &[f64]) -> PrimitiveValue {
    PrimitiveValue::Strs(values.iter().map(|v| format_ds(*v)).collect())
}

/// A Decimal String of at most 16 characters that reads back as close to `v` as fits.
fn format_ds(v: f64) -> String {
    for precision in (0..=12).rev() {
        let s = format!("{v:.precision$}");
        let s = if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
        if s.len() <= 16 {
            return if s == "-0" { "0".into() } else { s };
        }
    }
    format!("{v:.6e}")
}

fn put(obj: &mut InMemDicomObject, tag: Tag, vr: VR, value: PrimitiveValue) {
    obj.put(DataElement::new(tag, vr, value));
}

fn put_str(obj: &mut InMemDicomObject, tag: Tag, vr: VR, s: &str) {
    put(obj, tag, vr, PrimitiveValue::from(s));
}

fn sequence(obj: &mut InMemDicomObject, tag: Tag, items: Vec<InMemDicomObject>) {
    obj.put(DataElement::new(tag, VR::SQ, DataSetSequence::from(items)));
}

/// Write `volume` as a series into `dir` (created if missing). Returns the files written.
pub fn write_series(volume: &Volume, dir: &Path, ex: &Export) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let [nx, ny, nz] = volume.dims();
    let p = volume.placement();
    let axes = ex.rotation * p.axes;
    let centre =
        p.origin + p.axes * (p.spacing * DVec3::new(nx as f64, ny as f64, nz as f64) / 2.0);
    let origin = centre + ex.rotation * (p.origin - centre);
    let (row, col, normal) = (axes.x_axis, axes.y_axis, axes.z_axis);
    let (lo, hi) = (volume.range()[0], volume.range()[1]);
    let tilt = ex.tilt_degrees.to_radians().tan();
    let mut slices: Vec<usize> = (0..nz).filter(|&z| Some(z) != ex.drop_slice).collect();
    let mut names: Vec<String> = (0..slices.len()).map(|i| format!("IM{i:05}")).collect();
    if let Some(seed) = ex.shuffle {
        let mut s = seed;
        for i in (1..slices.len()).rev() {
            let j = (splitmix(&mut s) % (i as u64 + 1)) as usize;
            slices.swap(i, j);
        }
        for n in &mut names {
            *n = format!("{:016x}", splitmix(&mut s));
        }
    }
    let position = |z: usize| {
        let along = z as f64 * p.spacing.z;
        origin + normal * along + row * (along * tilt)
    };
    // Stored values of a slice and its rescale; a value that does not fit 16 bits is an error.
    let stored = |z: usize| -> Result<(Vec<u16>, f64, f64), String> {
        let base = lo.floor();
        let (slope, intercept) = if ex.vary_rescale {
            let (s, below) = RESCALES[z % RESCALES.len()];
            if (hi - base + below) / s <= 65535.0 {
                (s, base - below)
            } else {
                (1.0, base)
            }
        } else {
            (1.0, base)
        };
        let mut out = Vec::with_capacity(nx * ny);
        for y in 0..ny {
            for x in 0..nx {
                let mut v = volume.value(x, y, z);
                if ex.monochrome1 {
                    v = lo + hi - v;
                }
                let s = ((v - intercept) / slope).round();
                if !(0.0..=65535.0).contains(&s) {
                    return Err(format!(
                        "voxel ({x}, {y}, {z}) = {v} does not fit 16-bit storage with slope \
                         {slope} and intercept {intercept}"
                    ));
                }
                out.push(s as u16);
            }
        }
        Ok((out, slope, intercept))
    };
    let uid = |suffix: &str| format!("{}.{suffix}", ex.series_uid);
    let study_uid = uid("100");
    let frame_uid = uid("200");
    let sop_class = if ex.multi_frame {
        uids::ENHANCED_CT_IMAGE_STORAGE
    } else if ex.modality == "MR" {
        uids::MR_IMAGE_STORAGE
    } else {
        uids::CT_IMAGE_STORAGE
    };
    let common = |obj: &mut InMemDicomObject, sop_uid: &str| {
        put_str(obj, tags::SOP_CLASS_UID, VR::UI, sop_class);
        put_str(obj, tags::SOP_INSTANCE_UID, VR::UI, sop_uid);
        put_str(obj, tags::STUDY_INSTANCE_UID, VR::UI, &study_uid);
        put_str(obj, tags::SERIES_INSTANCE_UID, VR::UI, &ex.series_uid);
        put_str(obj, tags::FRAME_OF_REFERENCE_UID, VR::UI, &frame_uid);
        put_str(obj, tags::MODALITY, VR::CS, &ex.modality);
        put_str(obj, tags::PATIENT_NAME, VR::PN, "Phantom^Voxview");
        put_str(obj, tags::PATIENT_ID, VR::LO, "VOXVIEW");
        put_str(obj, tags::SERIES_DESCRIPTION, VR::LO, &ex.description);
        put(
            obj,
            tags::SERIES_NUMBER,
            VR::IS,
            PrimitiveValue::from(ex.series_number.to_string()),
        );
        put(obj, tags::ROWS, VR::US, PrimitiveValue::from(ny as u16));
        put(obj, tags::COLUMNS, VR::US, PrimitiveValue::from(nx as u16));
        put(
            obj,
            tags::SAMPLES_PER_PIXEL,
            VR::US,
            PrimitiveValue::from(1u16),
        );
        put_str(
            obj,
            tags::PHOTOMETRIC_INTERPRETATION,
            VR::CS,
            if ex.monochrome1 {
                "MONOCHROME1"
            } else {
                "MONOCHROME2"
            },
        );
        let bits = ex.compression.bits();
        put(
            obj,
            tags::BITS_ALLOCATED,
            VR::US,
            PrimitiveValue::from(bits),
        );
        put(obj, tags::BITS_STORED, VR::US, PrimitiveValue::from(bits));
        put(obj, tags::HIGH_BIT, VR::US, PrimitiveValue::from(bits - 1));
        put(
            obj,
            tags::PIXEL_REPRESENTATION,
            VR::US,
            PrimitiveValue::from(0u16),
        );
        if let Some([c, w]) = ex.window {
            put(obj, tags::WINDOW_CENTER, VR::DS, ds(&[c]));
            put(obj, tags::WINDOW_WIDTH, VR::DS, ds(&[w]));
        }
        if ex.tilt_degrees != 0.0 {
            put(
                obj,
                tags::GANTRY_DETECTOR_TILT,
                VR::DS,
                ds(&[ex.tilt_degrees]),
            );
        }
    };
    let orientation = [row.x, row.y, row.z, col.x, col.y, col.z];
    let pixel_spacing = [p.spacing.y, p.spacing.x];
    let write = |obj: InMemDicomObject, sop_uid: &str, name: &str| -> Result<PathBuf, String> {
        let ts = if ex.compression == Compression::JpegLossless {
            uids::JPEG_LOSSLESS_SV1
        } else if matches!(ex.compression, Compression::JpegBaseline(_)) {
            uids::JPEG_BASELINE8_BIT
        } else if ex.implicit {
            uids::IMPLICIT_VR_LITTLE_ENDIAN
        } else {
            uids::EXPLICIT_VR_LITTLE_ENDIAN
        };
        let meta = FileMetaTableBuilder::new()
            .transfer_syntax(ts)
            .media_storage_sop_class_uid(sop_class)
            .media_storage_sop_instance_uid(sop_uid);
        let file = obj.with_meta(meta).map_err(|e| e.to_string())?;
        let path = dir.join(name);
        file.write_to_file(&path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(path)
    };
    let mut written = Vec::new();
    if ex.multi_frame {
        let mut obj = InMemDicomObject::new_empty();
        let sop_uid = uid("1");
        common(&mut obj, &sop_uid);
        put(
            &mut obj,
            tags::NUMBER_OF_FRAMES,
            VR::IS,
            PrimitiveValue::from(slices.len().to_string()),
        );
        let mut shared = InMemDicomObject::new_empty();
        let mut measures = InMemDicomObject::new_empty();
        put(
            &mut measures,
            tags::PIXEL_SPACING,
            VR::DS,
            ds(&pixel_spacing),
        );
        put(
            &mut measures,
            tags::SLICE_THICKNESS,
            VR::DS,
            ds(&[p.spacing.z]),
        );
        sequence(&mut shared, tags::PIXEL_MEASURES_SEQUENCE, vec![measures]);
        let mut plane = InMemDicomObject::new_empty();
        put(
            &mut plane,
            tags::IMAGE_ORIENTATION_PATIENT,
            VR::DS,
            ds(&orientation),
        );
        sequence(&mut shared, tags::PLANE_ORIENTATION_SEQUENCE, vec![plane]);
        sequence(
            &mut obj,
            tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE,
            vec![shared],
        );
        let mut frames = Vec::new();
        let mut pixels = Vec::new();
        for &z in &slices {
            let (values, slope, intercept) = stored(z)?;
            pixels.extend(values);
            let mut item = InMemDicomObject::new_empty();
            let mut pos = InMemDicomObject::new_empty();
            put(
                &mut pos,
                tags::IMAGE_POSITION_PATIENT,
                VR::DS,
                ds(&position(z).to_array()),
            );
            sequence(&mut item, tags::PLANE_POSITION_SEQUENCE, vec![pos]);
            let mut pvt = InMemDicomObject::new_empty();
            put(&mut pvt, tags::RESCALE_SLOPE, VR::DS, ds(&[slope]));
            put(&mut pvt, tags::RESCALE_INTERCEPT, VR::DS, ds(&[intercept]));
            put_str(&mut pvt, tags::RESCALE_TYPE, VR::LO, "HU");
            sequence(
                &mut item,
                tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE,
                vec![pvt],
            );
            frames.push(item);
        }
        sequence(&mut obj, tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE, frames);
        obj.put(pixel_data(pixels, nx, ny, ex.compression)?);
        written.push(write(obj, &sop_uid, &names[0])?);
        return Ok(written);
    }
    for (i, &z) in slices.iter().enumerate() {
        let (values, slope, intercept) = stored(z)?;
        let mut obj = InMemDicomObject::new_empty();
        let sop_uid = uid(&format!("{}", 1000 + z));
        common(&mut obj, &sop_uid);
        // Instance numbers follow the shuffled file order, not the anatomy.
        put(
            &mut obj,
            tags::INSTANCE_NUMBER,
            VR::IS,
            PrimitiveValue::from((i + 1).to_string()),
        );
        put(
            &mut obj,
            tags::IMAGE_POSITION_PATIENT,
            VR::DS,
            ds(&position(z).to_array()),
        );
        put(
            &mut obj,
            tags::IMAGE_ORIENTATION_PATIENT,
            VR::DS,
            ds(&orientation),
        );
        put(&mut obj, tags::PIXEL_SPACING, VR::DS, ds(&pixel_spacing));
        put(&mut obj, tags::SLICE_THICKNESS, VR::DS, ds(&[p.spacing.z]));
        put(&mut obj, tags::RESCALE_SLOPE, VR::DS, ds(&[slope]));
        put(&mut obj, tags::RESCALE_INTERCEPT, VR::DS, ds(&[intercept]));
        obj.put(pixel_data(values, nx, ny, ex.compression)?);
        written.push(write(obj, &sop_uid, &names[i])?);
    }
    Ok(written)
}

/// The Pixel Data element of `frames` (`nx` × `ny` each, one after another): native 16-bit
/// words, or one JPEG fragment a frame (an empty offset table; fragments padded to an even
/// length). JPEG Baseline needs every value within 8 bits.
fn pixel_data(
    frames: Vec<u16>,
    nx: usize,
    ny: usize,
    compression: Compression,
) -> Result<DataElement<InMemDicomObject>, String> {
    let encode = |f: &[u16]| -> Result<Vec<u8>, String> {
        Ok(match compression {
            Compression::None => unreachable!("native pixels are not encoded"),
            Compression::JpegLossless => super::jpeg_lossless::encode(f, nx, ny),
            Compression::JpegBaseline(quality) => {
                let grey: Vec<u8> = f
                    .iter()
                    .map(|&v| u8::try_from(v))
                    .collect::<Result<_, _>>()
                    .map_err(|_| "JPEG Baseline stores 8 bits: a value is over 255".to_string())?;
                let mut out = Vec::new();
                image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality)
                    .encode(&grey, nx as u32, ny as u32, image::ExtendedColorType::L8)
                    .map_err(|e| format!("JPEG encoder: {e}"))?;
                out
            }
        })
    };
    if compression == Compression::None {
        return Ok(DataElement::new(
            tags::PIXEL_DATA,
            VR::OW,
            PrimitiveValue::U16(frames.into()),
        ));
    }
    let fragments = frames
        .chunks_exact(nx * ny)
        .map(|f| {
            let mut bytes = encode(f)?;
            if bytes.len() % 2 == 1 {
                bytes.push(0);
            }
            Ok(bytes)
        })
        .collect::<Result<Vec<Vec<u8>>, String>>()?;
    Ok(DataElement::new(
        tags::PIXEL_DATA,
        VR::OB,
        PixelFragmentSequence::new(Vec::<u32>::new(), fragments),
    ))
}
