//! GeoTIFF elevation files as whole heightfields: loading is the fully resident case
//! of the one GeoTIFF reader ([`TiffSource`], which streaming reads tile by tile), so a
//! file is the same terrain loaded or streamed; saving goes through the one writer
//! ([`write_cog_to`]: tiled, with overviews, the source's georeferencing kept), so every
//! `.tif` Terrane writes streams back.
//!
//! Conventions: raster row 0 of a north-up DEM (its northern edge) is heightfield row
//! 0 (z = 0), column 0 is x = 0; so +X is east and +Z is south, and Y (up) is the
//! elevation, which keeps the usual right-handed, Y-up frame. South-up and west-running
//! rasters are flipped to that orientation by the reader.

use super::field::check_spacing;
use super::fill::fill_missing;
use super::{Heightfield, HeightfieldError, DEFAULT_MAX_SAMPLES};
use crate::stream::{
    write_cog_to, CogCompression, CogOptions, GeoTiffReport, HeightSource, MemorySource,
    TiffSource, TiffSourceOptions, PLAUSIBLE_HEIGHT_M,
};
use std::io::Cursor;
use std::path::Path;

/// How to read a GeoTIFF elevation raster, whole or streamed: the one reader's
/// options ([`TiffSourceOptions`]; its `max_samples` of `None` is
/// [`DEFAULT_MAX_SAMPLES`] for a whole load).
pub type GeoTiffOptions = TiffSourceOptions;

/// `opts` with a whole load's sample limit.
fn whole_load(opts: &GeoTiffOptions) -> TiffSourceOptions {
    TiffSourceOptions {
        max_samples: Some(opts.max_samples.unwrap_or(DEFAULT_MAX_SAMPLES)),
        ..*opts
    }
}

impl Heightfield {
    /// Load a GeoTIFF file. See [`Heightfield::from_geotiff_bytes`].
    pub fn from_geotiff_path(
        path: impl AsRef<Path>,
        opts: &GeoTiffOptions,
    ) -> Result<(Self, GeoTiffReport), HeightfieldError> {
        let path = path.as_ref();
        if let Some(s) = opts.spacing {
            check_spacing(s)?;
        }
        let src = TiffSource::open(path, &whole_load(opts))
            .map_err(|e| e.into_heightfield_error().in_file(path))?;
        Self::from_tiff_source(&src, opts).map_err(|e| e.in_file(path))
    }

    /// Decode a single-band GeoTIFF elevation raster held in memory (first image of
    /// the file), with the rules of the one reader ([`TiffSource`]'s module docs):
    ///
    /// * Heights: stored value × height scale (see [`GeoTiffOptions::height_scale`])
    ///   minus `origin.y`.
    /// * NoData (GDAL's tag or [`GeoTiffOptions::nodata`]), NaN and infinite samples
    ///   and sparse chunks are filled as [`GeoTiffOptions::fill`] says and counted in
    ///   the report.
    /// * Spacing from the pixel size; a raster with non-square pixels (after unit
    ///   conversion) is resampled along z (bilinear) to square spacing, with a warning.
    /// * The header's size is checked against `max_samples` (default
    ///   [`DEFAULT_MAX_SAMPLES`]) before decoding.
    /// * Rows that run south are flipped (columns that run west mirrored).
    /// * The georeferencing is kept ([`Heightfield::geo`]), in the heightfield's
    ///   orientation and sample positions, for saving back.
    ///
    /// Errors: corrupt or truncated data (naming the strip or tile), more than one
    /// band, palette or bit-packed samples, unsupported compression, a rotated or
    /// sheared transformation, every sample NoData.
    pub fn from_geotiff_bytes(
        bytes: &[u8],
        opts: &GeoTiffOptions,
    ) -> Result<(Self, GeoTiffReport), HeightfieldError> {
        if let Some(s) = opts.spacing {
            check_spacing(s)?;
        }
        let src = TiffSource::from_bytes(bytes, Path::new("<memory>"), &whole_load(opts))
            .map_err(|e| e.into_heightfield_error())?;
        Self::from_tiff_source(&src, opts)
    }

    /// Level 0 of `src`, whole, filled as `opts.fill` says.
    fn from_tiff_source(
        src: &TiffSource,
        opts: &GeoTiffOptions,
    ) -> Result<(Self, GeoTiffReport), HeightfieldError> {
        let mut rep = src.report().clone();
        let info = src.info();
        let (w, d) = (info.width, info.depth);
        let mut heights = vec![0f32; w as usize * d as usize];
        let read = src
            .read_region(0, (0, 0), (w, d), &mut heights, w as usize)
            .map_err(|e| e.into_heightfield_error())?;
        let valid: Vec<bool> = heights.iter().map(|v| !v.is_nan()).collect();
        let (implausible, lo, hi) = heights.iter().filter(|v| !v.is_nan()).fold(
            (0usize, f32::INFINITY, f32::NEG_INFINITY),
            |(n, lo, hi), &m| {
                let e = m + opts.origin.y as f32;
                (
                    n + (e.abs() > PLAUSIBLE_HEIGHT_M) as usize,
                    lo.min(e),
                    hi.max(e),
                )
            },
        );
        if let Some(w) =
            crate::stream::implausible_heights(Some(implausible as u64), Some((lo, hi)))
        {
            rep.warnings.push(w);
        }
        if read.missing > 0 {
            rep.nodata_filled =
                fill_missing(&mut heights, &valid, w as usize, d as usize, opts.fill)?;
        }
        let mut hf = Heightfield::new(w, d, info.spacing, info.origin, heights)?;
        hf.set_geo(info.geo.clone());
        Ok((hf, rep))
    }
}

impl Heightfield {
    /// Encode as a GeoTIFF through the one writer ([`write_cog_to`]): single-band f32
    /// elevations `height + origin.y` (metres; exact when `origin.y` is 0) in 256² tiles
    /// with decimated overviews, Deflate with the floating-point predictor. The
    /// georeferencing is [`Heightfield::geo`] when the heightfield has one (the source's
    /// CRS and sample positions), else a local metre grid: sample (0, 0) at easting
    /// `origin.x`, northing `−origin.z`, PixelIsPoint. Reading it back (with
    /// [`GeoTiffOptions::use_geo_origin`] for the local grid) restores the same heights.
    pub fn to_geotiff_bytes(&self) -> Result<Vec<u8>, HeightfieldError> {
        let mut out = Cursor::new(Vec::new());
        let src = MemorySource::new(self, 256).map_err(|e| e.into_heightfield_error())?;
        write_cog_to(&src, &mut out, Path::new("<memory>"), &Self::tif_options())
            .map_err(|e| e.into_heightfield_error())?;
        Ok(out.into_inner())
    }

    /// Write [`Heightfield::to_geotiff_bytes`]'s file to `path`, atomically and without
    /// holding the encoded file in memory.
    pub fn write_geotiff(&self, path: impl AsRef<Path>) -> Result<u64, HeightfieldError> {
        let path = path.as_ref();
        let src = MemorySource::new(self, 256).map_err(|e| e.into_heightfield_error())?;
        let rep = crate::stream::write_cog(&src, path, &Self::tif_options())
            .map_err(|e| e.into_heightfield_error().in_file(path))?;
        Ok(rep.file_bytes)
    }

    fn tif_options() -> CogOptions {
        CogOptions {
            compression: CogCompression::Deflate,
            bigtiff: false,
        }
    }
}
