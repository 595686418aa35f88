//! Import from PNG (8/16-bit gray, RGB/RGBA by luminance) and RAW (u16 LE, f32 LE);
//! export to 16-bit PNG.

use super::field::{check_size, check_spacing, DEFAULT_MAX_SAMPLES};
use super::{Heightfield, HeightfieldError};
use glam::DVec3;
use std::io::Cursor;
use std::path::{Path, PathBuf};

/// How to turn stored values into a [`Heightfield`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImportOptions {
    /// Sample spacing in metres (default 1).
    pub spacing: f32,
    /// Metres per unit of the stored value. Integer formats are first normalised to
    /// 0..=1 (value / 255 or / 65535); f32 RAW values are used as they are.
    /// `None` (default): 1000 m for integer formats (full white = 1000 m), 1 for f32.
    pub height_scale: Option<f32>,
    /// World position of sample (0, 0) at height 0.
    pub origin: DVec3,
    /// Largest accepted `width × depth`, checked against the header before allocating
    /// (default [`DEFAULT_MAX_SAMPLES`]).
    pub max_samples: u64,
}

impl Default for ImportOptions {
    fn default() -> Self {
        Self {
            spacing: 1.0,
            height_scale: None,
            origin: DVec3::ZERO,
            max_samples: DEFAULT_MAX_SAMPLES,
        }
    }
}

/// What a loader found besides the heights.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ImportReport {
    /// Format that was read, e.g. `"png-gray16"`, `"raw-f32"`.
    pub format: String,
    /// Non-fatal remarks (for example: a colour PNG converted by luminance).
    pub warnings: Vec<String>,
    /// The height range a Terrane 16-bit PNG carries (its [`PNG_MAPPING_KEY`] text
    /// chunk), used instead of a height scale when none was given.
    pub mapping: Option<[f32; 2]>,
}

/// The PNG `tEXt` keyword under which [`Heightfield::to_png16_bytes`] stores its height
/// mapping, `"MIN MAX"` in metres: a Terrane PNG reads back to the heights it was
/// written from (within 1/65535 of the range).
pub const PNG_MAPPING_KEY: &str = "terrane:height_range";

/// The mapping a PNG's text chunk holds, if it is a Terrane PNG.
fn png_mapping(bytes: &[u8]) -> Option<[f32; 2]> {
    let r = png::Decoder::new(Cursor::new(bytes)).read_info().ok()?;
    let t = r
        .info()
        .uncompressed_latin1_text
        .iter()
        .find(|t| t.keyword == PNG_MAPPING_KEY)?;
    let mut it = t.text.split_whitespace().map(|v| v.parse::<f32>());
    let (min, max) = (it.next()?.ok()?, it.next()?.ok()?);
    (min.is_finite() && max.is_finite() && max >= min && (max - min) < 1e9).then_some([min, max])
}

/// How a 16-bit PNG export mapped heights to pixel values:
/// `height = min + value / 65535 · (max - min)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PngExport {
    /// Height (metres, relative to origin.y) written as 0.
    pub min: f32,
    /// Height written as 65535.
    pub max: f32,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> HeightfieldError + '_ {
    move |source| HeightfieldError::Io {
        path: PathBuf::from(path),
        source,
    }
}

fn scale_or(opts: &ImportOptions, default: f32) -> Result<f32, HeightfieldError> {
    let s = opts.height_scale.unwrap_or(default);
    if !s.is_finite() {
        return Err(HeightfieldError::InvalidParameter(format!(
            "height scale {s} is not finite"
        )));
    }
    Ok(s)
}

impl Heightfield {
    /// Load a PNG file. See [`Heightfield::from_png_bytes`].
    pub fn from_png_path(
        path: impl AsRef<Path>,
        opts: &ImportOptions,
    ) -> Result<(Self, ImportReport), HeightfieldError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(io_err(path))?;
        Self::from_png_bytes(&bytes, opts)
    }

    /// Decode a PNG held in memory.
    ///
    /// * 8- and 16-bit grayscale (with or without alpha; alpha is ignored).
    /// * RGB/RGBA (8 or 16 bit) are converted by Rec. 709 luminance
    ///   (0.2126 R + 0.7152 G + 0.0722 B) and the report carries a warning.
    /// * The header's size is checked against `opts.max_samples` before any pixel buffer
    ///   is allocated.
    pub fn from_png_bytes(
        bytes: &[u8],
        opts: &ImportOptions,
    ) -> Result<(Self, ImportReport), HeightfieldError> {
        check_spacing(opts.spacing)?;
        let scale = scale_or(opts, 1000.0)?;
        let decode = |e: image::ImageError| HeightfieldError::Decode(e.to_string());
        let reader = image::ImageReader::with_format(Cursor::new(bytes), image::ImageFormat::Png);
        let (w, h) = reader.into_dimensions().map_err(decode)?;
        check_size(w as u64, h as u64, opts.max_samples)?;
        let mut reader =
            image::ImageReader::with_format(Cursor::new(bytes), image::ImageFormat::Png);
        let mut limits = image::Limits::default();
        // Decoded pixels may take up to 8 bytes each (RGBA16); allow that plus slack.
        limits.max_alloc = Some((w as u64 * h as u64).saturating_mul(8) + (1 << 20));
        reader.limits(limits);
        let img = reader.decode().map_err(decode)?;
        let mut report = ImportReport::default();
        // A Terrane PNG's own mapping, unless a scale was asked for.
        let mapping = match opts.height_scale {
            None if matches!(img, image::DynamicImage::ImageLuma16(_)) => png_mapping(bytes),
            _ => None,
        };
        report.mapping = mapping;
        use image::DynamicImage as D;
        let heights: Vec<f32> = match img {
            D::ImageLuma8(b) => {
                report.format = "png-gray8".into();
                b.into_raw()
                    .into_iter()
                    .map(|v| v as f32 / 255.0 * scale)
                    .collect()
            }
            D::ImageLumaA8(_) | D::ImageLumaA16(_) | D::ImageLuma16(_) => {
                let alpha = !matches!(img, D::ImageLuma16(_));
                report.format = if matches!(img, D::ImageLumaA8(_)) {
                    "png-gray8-alpha".into()
                } else if alpha {
                    "png-gray16-alpha".into()
                } else {
                    "png-gray16".into()
                };
                if alpha {
                    report
                        .warnings
                        .push("alpha channel ignored; heights come from the gray channel".into());
                }
                let b = img.into_luma16();
                match mapping {
                    Some([min, max]) => b
                        .into_raw()
                        .into_iter()
                        .map(|v| min + v as f32 / 65535.0 * (max - min))
                        .collect(),
                    None => b
                        .into_raw()
                        .into_iter()
                        .map(|v| v as f32 / 65535.0 * scale)
                        .collect(),
                }
            }
            D::ImageRgb8(_) | D::ImageRgba8(_) | D::ImageRgb16(_) | D::ImageRgba16(_) => {
                report.format = "png-color".into();
                report.warnings.push(
                    "colour PNG converted to heights by Rec. 709 luminance; save heightmaps as 16-bit grayscale to keep full precision"
                        .into(),
                );
                let b = img.into_rgb16();
                b.into_raw()
                    .chunks_exact(3)
                    .map(|p| {
                        let l = 0.2126 * p[0] as f32 + 0.7152 * p[1] as f32 + 0.0722 * p[2] as f32;
                        l / 65535.0 * scale
                    })
                    .collect()
            }
            other => {
                return Err(HeightfieldError::UnsupportedFormat(format!(
                    "{:?}",
                    other.color()
                )))
            }
        };
        Ok((Self::new(w, h, opts.spacing, opts.origin, heights)?, report))
    }

    /// Load a headerless RAW file of little-endian u16 samples, row-major, row 0 first.
    /// Values are normalised by 65535 then multiplied by the height scale.
    pub fn from_raw_u16_path(
        path: impl AsRef<Path>,
        width: u32,
        depth: u32,
        opts: &ImportOptions,
    ) -> Result<Self, HeightfieldError> {
        let path = path.as_ref();
        let bytes = read_checked(path, width, depth, 2, opts)?;
        Self::from_raw_u16_bytes(&bytes, width, depth, opts)
    }

    /// Decode RAW little-endian u16 samples held in memory.
    pub fn from_raw_u16_bytes(
        bytes: &[u8],
        width: u32,
        depth: u32,
        opts: &ImportOptions,
    ) -> Result<Self, HeightfieldError> {
        check_raw(bytes.len() as u64, width, depth, 2, opts)?;
        let scale = scale_or(opts, 1000.0)?;
        let heights = bytes
            .chunks_exact(2)
            .map(|c| u16::from_le_bytes([c[0], c[1]]) as f32 / 65535.0 * scale)
            .collect();
        Self::new(width, depth, opts.spacing, opts.origin, heights)
    }

    /// Load a headerless RAW file of little-endian f32 samples (metres × height scale),
    /// row-major, row 0 first. NaN or infinite samples are an error.
    pub fn from_raw_f32_path(
        path: impl AsRef<Path>,
        width: u32,
        depth: u32,
        opts: &ImportOptions,
    ) -> Result<Self, HeightfieldError> {
        let path = path.as_ref();
        let bytes = read_checked(path, width, depth, 4, opts)?;
        Self::from_raw_f32_bytes(&bytes, width, depth, opts)
    }

    /// Decode RAW little-endian f32 samples held in memory.
    pub fn from_raw_f32_bytes(
        bytes: &[u8],
        width: u32,
        depth: u32,
        opts: &ImportOptions,
    ) -> Result<Self, HeightfieldError> {
        check_raw(bytes.len() as u64, width, depth, 4, opts)?;
        let scale = scale_or(opts, 1.0)?;
        let heights = bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) * scale)
            .collect();
        Self::new(width, depth, opts.spacing, opts.origin, heights)
    }

    /// Encode as a 16-bit grayscale PNG, mapping the height range linearly to 0..=65535
    /// (a flat field writes all zeros). Returns the bytes and the mapping.
    pub fn to_png16_bytes(&self) -> Result<(Vec<u8>, PngExport), HeightfieldError> {
        let (px, mapping) = self.to_u16_samples();
        let err = |e: png::EncodingError| HeightfieldError::Decode(format!("PNG encoding: {e}"));
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width(), self.depth());
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::Sixteen);
            // The mapping travels with the file, so it reads back to these heights.
            enc.add_text_chunk(
                PNG_MAPPING_KEY.into(),
                format!("{:?} {:?}", mapping.min, mapping.max),
            )
            .map_err(err)?;
            let mut w = enc.write_header().map_err(err)?;
            let data: Vec<u8> = px.iter().flat_map(|v| v.to_be_bytes()).collect();
            w.write_image_data(&data).map_err(err)?;
            w.finish().map_err(err)?;
        }
        Ok((out, mapping))
    }

    /// The heights as u16 samples, the height range mapped linearly to 0..=65535 (a
    /// flat field gives all zeros), and that mapping: what 16-bit PNG and u16 RAW
    /// exports store.
    pub(crate) fn to_u16_samples(&self) -> (Vec<u16>, PngExport) {
        let (min, max) = self.height_range();
        let range = max - min;
        let px = self
            .heights()
            .iter()
            .map(|&h| {
                if range > 0.0 {
                    (((h - min) / range) * 65535.0).round().clamp(0.0, 65535.0) as u16
                } else {
                    0
                }
            })
            .collect();
        (px, PngExport { min, max })
    }

    /// Write a 16-bit grayscale PNG (see [`Heightfield::to_png16_bytes`]).
    pub fn write_png16(&self, path: impl AsRef<Path>) -> Result<PngExport, HeightfieldError> {
        let path = path.as_ref();
        let (bytes, map) = self.to_png16_bytes()?;
        super::atomic::write_atomic(path, &bytes)?;
        Ok(map)
    }
}

fn check_raw(
    len: u64,
    width: u32,
    depth: u32,
    bytes_per_sample: u64,
    opts: &ImportOptions,
) -> Result<(), HeightfieldError> {
    check_spacing(opts.spacing)?;
    let samples = check_size(width as u64, depth as u64, opts.max_samples)?;
    let expected = samples * bytes_per_sample;
    if len != expected {
        return Err(HeightfieldError::SizeMismatch {
            expected,
            actual: len,
        });
    }
    Ok(())
}

/// Check size and file length from metadata before reading the file.
fn read_checked(
    path: &Path,
    width: u32,
    depth: u32,
    bytes_per_sample: u64,
    opts: &ImportOptions,
) -> Result<Vec<u8>, HeightfieldError> {
    let len = std::fs::metadata(path).map_err(io_err(path))?.len();
    check_raw(len, width, depth, bytes_per_sample, opts)?;
    std::fs::read(path).map_err(io_err(path))
}
