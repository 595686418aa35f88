//! Loading and saving a heightfield by its file extension: the one place that maps
//! extensions to formats, used by the CLI, the viewer and games alike.
//!
//! | extension | load | save |
//! |---|---|---|
//! | `png` | 8/16-bit grayscale (or colour by luminance) | 16-bit grayscale, range mapped to 0..=65535 |
//! | `tif`, `tiff` | GeoTIFF elevation (see [`GeoTiffOptions`]) | f32 GeoTIFF with its spacing and origin |
//! | `r16`, `raw` | headerless little-endian u16 (size from [`LoadOptions::raw_size`]) | the same, range mapped to 0..=65535 |
//! | `f32`, `r32` | headerless little-endian f32 metres | the same |
//! | `csv`, `txt`, `xyz`, `pts` | scattered points, gridded (see [`PointsOptions`]) | — |
//!
//! Saving is atomic: the bytes go to a temporary file beside the target, which is
//! flushed and synced, then renamed over the target; a failed save leaves the old
//! file as it was.

use super::atomic::write_atomic;
use super::field::DEFAULT_MAX_SAMPLES;
use super::fill::Fill;
use super::geotiff::GeoTiffOptions;
use super::io::{ImportOptions, PngExport};
use super::points::{Interpolation, PointsFormat, PointsOptions, PointsReport};
use super::GeoTiffReport;
use super::{Heightfield, HeightfieldError};
use glam::DVec3;
use std::path::Path;

/// A heightfield file format, chosen by extension ([`HeightFormat::of_path`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum HeightFormat {
    /// `.png`.
    Png,
    /// `.tif`, `.tiff`.
    GeoTiff,
    /// `.r16`, `.raw`: headerless little-endian u16.
    RawU16,
    /// `.f32`, `.r32`: headerless little-endian f32.
    RawF32,
    /// `.csv`, `.txt`, `.xyz`, `.pts`: scattered points (load only).
    Points,
}

/// The full-scale height an interactive tool picks for an integer heightmap whose
/// file does not say (PNG, u16 RAW), from the terrain's larger horizontal extent in
/// metres: a quarter of it, within 10..=4000 m, so a 257-sample map at 1 m becomes 64 m
/// hills rather than 1000 m needles. (The library's own default stays 1000 m.)
pub fn auto_height_scale(extent_m: f32) -> f32 {
    if extent_m.is_finite() {
        (extent_m * 0.25).clamp(10.0, 4000.0)
    } else {
        1000.0
    }
}

impl HeightFormat {
    /// Whether the format stores integer heights without a unit (PNG, u16 RAW): their
    /// metres come from a height scale.
    pub fn needs_height_scale(self) -> bool {
        matches!(self, HeightFormat::Png | HeightFormat::RawU16)
    }

    /// The format of `path` by its extension (case-insensitive), or an error naming
    /// the file and the extensions known.
    pub fn of_path(path: &Path) -> Result<Self, HeightfieldError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        Ok(match ext.as_str() {
            "png" => Self::Png,
            "tif" | "tiff" => Self::GeoTiff,
            "r16" | "raw" => Self::RawU16,
            "f32" | "r32" => Self::RawF32,
            "csv" | "txt" | "xyz" | "pts" => Self::Points,
            _ => {
                return Err(HeightfieldError::UnsupportedFormat(format!(
                    "{}: unknown heightmap extension (png; tif, tiff; r16, raw; f32, r32; \
                     csv, txt, xyz, pts for points)",
                    path.display()
                )))
            }
        })
    }
}

/// How [`Heightfield::load`] reads a file. Every field has a default that suits the
/// format; `None` means "the format's own default".
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoadOptions {
    /// Sample spacing, metres. `None`: 1 m, or the GeoTIFF's pixel size.
    pub spacing: Option<f32>,
    /// Metres per stored unit. `None`: 1000 m for full white in integer formats, 1 for
    /// f32 and GeoTIFF elevations.
    pub height_scale: Option<f32>,
    /// `(width, depth)` of a RAW file (RAW files have no header; required for them).
    pub raw_size: Option<(u32, u32)>,
    /// GeoTIFF NoData value overriding the file's tag.
    pub nodata: Option<f64>,
    /// How NoData samples (GeoTIFF) and grid samples outside the points' hull are
    /// filled (default: from the nearest valid sample).
    pub fill: Fill,
    /// Columns and separators of a point file.
    pub points_format: PointsFormat,
    /// Interpolation of scattered points (default natural neighbour).
    pub interpolation: Interpolation,
    /// World position of sample (0, 0) at height 0.
    pub origin: DVec3,
    /// Largest accepted `width × depth`, checked before allocating.
    pub max_samples: u64,
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            spacing: None,
            height_scale: None,
            raw_size: None,
            nodata: None,
            fill: Fill::Nearest,
            points_format: PointsFormat::default(),
            interpolation: Interpolation::NaturalNeighbor,
            origin: DVec3::ZERO,
            max_samples: DEFAULT_MAX_SAMPLES,
        }
    }
}

/// What [`Heightfield::load`] found besides the heights.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LoadReport {
    /// The format read.
    pub format: HeightFormat,
    /// Non-fatal remarks (a colour PNG read by luminance, GeoTIFF tags ignored, …).
    pub warnings: Vec<String>,
    /// Samples that were NoData (GeoTIFF) or outside the points' hull and were filled.
    pub filled: u64,
    /// The GeoTIFF reader's full report.
    pub geotiff: Option<GeoTiffReport>,
    /// The point gridder's full report.
    pub points: Option<PointsReport>,
    /// A Terrane 16-bit PNG's own height range (`[min, max]` metres), which it was
    /// read with instead of a height scale.
    pub png_mapping: Option<[f32; 2]>,
}

/// What [`Heightfield::save`] wrote.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SaveReport {
    /// The format written.
    pub format: HeightFormat,
    /// Bytes written.
    pub bytes: u64,
    /// For PNG and u16 RAW: the heights (metres, relative to origin.y) written as 0
    /// and as 65535.
    pub mapping: Option<[f32; 2]>,
}

impl Heightfield {
    /// Load a heightfield from `path`, the format chosen by its extension (see the
    /// module docs). Errors name the file ([`HeightfieldError::File`] wraps those that
    /// do not already).
    pub fn load(
        path: impl AsRef<Path>,
        opts: &LoadOptions,
    ) -> Result<(Self, LoadReport), HeightfieldError> {
        let path = path.as_ref();
        let format = HeightFormat::of_path(path)?;
        let import = ImportOptions {
            spacing: opts.spacing.unwrap_or(1.0),
            height_scale: opts.height_scale,
            origin: opts.origin,
            max_samples: opts.max_samples,
        };
        let mut report = LoadReport {
            format,
            warnings: Vec::new(),
            filled: 0,
            geotiff: None,
            points: None,
            png_mapping: None,
        };
        let raw_size = || {
            opts.raw_size.ok_or_else(|| {
                HeightfieldError::InvalidParameter(format!(
                    "{}: a RAW heightmap has no header; give its width and depth \
                     (terrane: --raw-width and --raw-depth)",
                    path.display()
                ))
            })
        };
        let hf = match format {
            HeightFormat::Png => {
                let (hf, rep) = Self::from_png_path(path, &import).map_err(|e| e.in_file(path))?;
                report.warnings = rep.warnings;
                report.png_mapping = rep.mapping;
                hf
            }
            HeightFormat::GeoTiff => {
                let g = GeoTiffOptions {
                    spacing: opts.spacing,
                    height_scale: opts.height_scale,
                    nodata: opts.nodata,
                    fill: opts.fill,
                    origin: opts.origin,
                    max_samples: Some(opts.max_samples),
                    ..GeoTiffOptions::default()
                };
                let (hf, rep) = Self::from_geotiff_path(path, &g)?;
                report.warnings = rep.warnings.clone();
                report.filled = rep.nodata_filled;
                report.geotiff = Some(rep);
                hf
            }
            HeightFormat::RawU16 => {
                let (w, d) = raw_size()?;
                Self::from_raw_u16_path(path, w, d, &import).map_err(|e| e.in_file(path))?
            }
            HeightFormat::RawF32 => {
                let (w, d) = raw_size()?;
                Self::from_raw_f32_path(path, w, d, &import).map_err(|e| e.in_file(path))?
            }
            HeightFormat::Points => {
                let p = PointsOptions {
                    spacing: opts.spacing.unwrap_or(1.0),
                    interpolation: opts.interpolation,
                    outside: opts.fill,
                    origin: opts.origin,
                    max_samples: opts.max_samples,
                    ..PointsOptions::default()
                };
                let (hf, rep) = Self::from_points_path(path, &opts.points_format, &p)
                    .map_err(|e| e.in_file(path))?;
                report.filled = rep.outside_hull;
                report.points = Some(rep);
                hf
            }
        };
        Ok((hf, report))
    }

    /// Save to `path` in the format its extension names (PNG, GeoTIFF, u16 or f32 RAW;
    /// see the module docs), atomically: a failed save leaves an existing file intact.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<SaveReport, HeightfieldError> {
        let path = path.as_ref();
        let format = HeightFormat::of_path(path)?;
        let (bytes, mapping) = match format {
            HeightFormat::Png => {
                let (b, PngExport { min, max }) = self.to_png16_bytes()?;
                (b, Some([min, max]))
            }
            HeightFormat::GeoTiff => {
                // The one GeoTIFF writer writes (atomically) straight to the file.
                let bytes = self.write_geotiff(path)?;
                return Ok(SaveReport {
                    format,
                    bytes,
                    mapping: None,
                });
            }
            HeightFormat::RawU16 => {
                let (px, PngExport { min, max }) = self.to_u16_samples();
                (
                    px.iter().flat_map(|v| v.to_le_bytes()).collect(),
                    Some([min, max]),
                )
            }
            HeightFormat::RawF32 => (
                self.heights()
                    .iter()
                    .flat_map(|h| h.to_le_bytes())
                    .collect(),
                None,
            ),
            HeightFormat::Points => {
                return Err(HeightfieldError::UnsupportedFormat(format!(
                    "{}: point files are an import format; save as png, tif, r16 or f32",
                    path.display()
                )))
            }
        };
        write_atomic(path, &bytes)?;
        Ok(SaveReport {
            format,
            bytes: bytes.len() as u64,
            mapping,
        })
    }
}
