//! GeoTIFF elevation import through the `tiff` crate: single-band rasters of 8/16/32/64
//! bit signed or unsigned integers or 16/32/64-bit floats, in strips or tiles (sparse
//! ones too), uncompressed or LZW / Deflate / PackBits / ZSTD compressed (chunks are
//! read by [`super::tiff_chunks`]).
//!
//! Georeferencing read: ModelPixelScale + ModelTiepoint (or an axis-aligned
//! ModelTransformation) for the pixel size and origin, and from the GeoKey directory the
//! model type (projected / geographic), raster type (pixel is area / point), EPSG code,
//! linear units and vertical units. GDAL's NoData tag marks missing samples, compared in
//! the band's sample type as GDAL does.
//!
//! Orientation, as GDAL reads it: a raster whose rows run south (a negative y pixel
//! scale, or a ModelTransformation with a positive y term) is flipped so that row 0 is
//! the northern edge, and one whose columns run west is mirrored; the report says so.
//! A raster with no georeferencing, an identity transformation, or only ground control
//! points is read on a grid of 1 m (or the given spacing) with a warning.
//!
//! Conventions: raster row 0 (TIFF's first row, the northern edge of a north-up DEM) is
//! heightfield row 0 (z = 0), column 0 is x = 0; so +X is east and +Z is south, and Y
//! (up) is the elevation, which keeps the usual right-handed, Y-up frame.

use super::field::{check_size, check_spacing};
use super::fill::{fill_missing, Fill};
use super::tiff_chunks::{read_raster, SampleType, COMPRESSION_ZSTD};
use super::{Heightfield, HeightfieldError, DEFAULT_MAX_SAMPLES};
use glam::DVec3;
use std::io::Cursor;
use std::path::{Path, PathBuf};
use tiff::decoder::{Decoder, Limits};
use tiff::tags::Tag;
use tiff::ColorType;

/// How to read a GeoTIFF elevation raster.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeoTiffOptions {
    /// Sample spacing, metres. `None` (default): from the file's pixel size (converted
    /// from feet, or from degrees at the raster's centre latitude for a geographic CRS,
    /// with a warning); 1 m when the file has none.
    pub spacing: Option<f32>,
    /// Metres per stored unit. `None` (default): from the vertical-units GeoKey (feet
    /// and US survey feet are converted), else 1 (DEM values are metres).
    pub height_scale: Option<f32>,
    /// The NoData value. `None` (default): GDAL's NoData tag, if any. NaN samples in a
    /// float raster are always NoData.
    pub nodata: Option<f64>,
    /// How NoData samples are filled (default: nearest valid sample).
    pub fill: Fill,
    /// World position of sample (0, 0) at height 0 (default zero). See
    /// [`GeoTiffOptions::use_geo_origin`].
    pub origin: DVec3,
    /// Put sample (0, 0) at its model coordinates instead of `origin`: x = easting,
    /// z = −northing (projected CRSs in metres or feet only; ignored with a warning
    /// otherwise). Default false.
    pub use_geo_origin: bool,
    /// Largest accepted `width × depth`, checked against the header before decoding
    /// (default [`DEFAULT_MAX_SAMPLES`]).
    pub max_samples: u64,
}

impl Default for GeoTiffOptions {
    fn default() -> Self {
        Self {
            spacing: None,
            height_scale: None,
            nodata: None,
            fill: Fill::Nearest,
            origin: DVec3::ZERO,
            use_geo_origin: false,
            max_samples: DEFAULT_MAX_SAMPLES,
        }
    }
}

/// The file's coordinate reference system, as far as the GeoKeys say.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct GeoCrs {
    /// GTModelType: 1 projected, 2 geographic, 3 geocentric (`None`: not given).
    pub model_type: Option<u16>,
    /// EPSG code of the projected or geographic CRS, if given.
    pub epsg: Option<u16>,
    /// Whether the raster type is PixelIsPoint (samples at pixel corners' model
    /// coordinates) rather than the default PixelIsArea.
    pub pixel_is_point: bool,
}

/// What a GeoTIFF import found and did.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct GeoTiffReport {
    /// Sample type read, e.g. `"geotiff-i16"`, `"geotiff-f32"`.
    pub format: String,
    /// `"strips"` or `"tiles"`.
    pub layout: String,
    /// Compression, e.g. `"none"`, `"lzw"`, `"deflate"`, `"packbits"`.
    pub compression: String,
    /// Raster size, samples.
    pub width: u32,
    /// Raster rows.
    pub depth: u32,
    /// Pixel size in model units (x, y) from the tags, if present.
    pub pixel_size: Option<[f64; 2]>,
    /// Spacing used, metres.
    pub spacing: f32,
    /// Metres per stored unit used.
    pub height_scale: f32,
    /// Model coordinates (x, y: easting, northing or longitude, latitude) of the
    /// centre of sample (0, 0), if the file is georeferenced.
    pub geo_origin: Option<[f64; 2]>,
    /// CRS keys, if the file has a GeoKey directory.
    pub crs: Option<GeoCrs>,
    /// The NoData value used, if any.
    pub nodata_value: Option<f64>,
    /// Samples that were NoData (or NaN) and got filled.
    pub nodata_filled: u64,
    /// Rows were flipped: the file stores the southern edge first.
    pub rows_flipped: bool,
    /// Columns were mirrored: the file stores the eastern edge first.
    pub columns_flipped: bool,
    /// Strips or tiles absent from the file (sparse), read as NoData.
    pub sparse_chunks: u64,
    /// Non-fatal remarks.
    pub warnings: Vec<String>,
}

/// Heights beyond this magnitude (metres) are not plausible for a DEM (Everest is 8.8
/// km, the Mariana trench 11 km deep); the import warns about them.
pub const PLAUSIBLE_HEIGHT_M: f32 = 1e5;

fn tiff_err(e: tiff::TiffError) -> HeightfieldError {
    use tiff::TiffError as T;
    match e {
        T::UnsupportedError(u) => HeightfieldError::UnsupportedFormat(format!("TIFF: {u}")),
        T::LimitsExceeded => {
            HeightfieldError::Decode("TIFF: a decoding limit was exceeded (corrupt sizes?)".into())
        }
        other => HeightfieldError::Decode(format!("TIFF: {other}")),
    }
}

/// Metres per unit for an EPSG unit-of-measure code (linear units).
pub(crate) fn unit_metres(code: u16) -> Option<f64> {
    match code {
        9001 => Some(1.0),
        9002 => Some(0.3048),
        9003 => Some(1200.0 / 3937.0),
        9036 => Some(1000.0),
        _ => None,
    }
}

/// The GeoKey directory as (key, value) for keys stored inline (short values).
fn geokeys(dir: &[u64]) -> Vec<(u16, u16)> {
    if dir.len() < 4 {
        return Vec::new();
    }
    let n = dir[3] as usize;
    dir[4..]
        .chunks_exact(4)
        .take(n)
        .filter(|e| e[1] == 0 && e[2] == 1)
        .map(|e| (e[0] as u16, e[3] as u16))
        .collect()
}

impl Heightfield {
    /// Load a GeoTIFF file. See [`Heightfield::from_geotiff_bytes`].
    pub fn from_geotiff_path(
        path: impl AsRef<Path>,
        opts: &GeoTiffOptions,
    ) -> Result<(Self, GeoTiffReport), HeightfieldError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| HeightfieldError::Io {
            path: PathBuf::from(path),
            source,
        })?;
        Self::from_geotiff_bytes(&bytes, opts).map_err(|e| e.in_file(path))
    }

    /// Decode a single-band GeoTIFF elevation raster held in memory (first image of
    /// the file).
    ///
    /// * Heights: stored value × height scale (see [`GeoTiffOptions::height_scale`]).
    /// * NoData (GDAL's tag or [`GeoTiffOptions::nodata`]) and NaN samples are filled
    ///   as [`GeoTiffOptions::fill`] says and counted in the report.
    /// * Spacing from the pixel size; a raster with non-square pixels (after unit
    ///   conversion) is resampled along z (bilinear) to square spacing, with a warning.
    /// * The header's size is checked against `max_samples` before decoding.
    ///
    /// * Rows that run south are flipped (columns that run west mirrored), see the
    ///   module docs; sparse strips or tiles are NoData.
    ///
    /// Errors: corrupt or truncated data (naming the strip or tile), more than one
    /// band, palette or bit-packed samples, unsupported compression, a rotated or
    /// sheared transformation, every sample NoData, a non-finite height after scaling.
    pub fn from_geotiff_bytes(
        bytes: &[u8],
        opts: &GeoTiffOptions,
    ) -> Result<(Self, GeoTiffReport), HeightfieldError> {
        if let Some(s) = opts.spacing {
            check_spacing(s)?;
        }
        let mut dec = Decoder::new(Cursor::new(bytes)).map_err(tiff_err)?;
        let (w, h) = dec.dimensions().map_err(tiff_err)?;
        check_size(w as u64, h as u64, opts.max_samples)?;
        let mut rep = GeoTiffReport {
            width: w,
            depth: h,
            ..GeoTiffReport::default()
        };
        let bits = match dec.colortype().map_err(tiff_err)? {
            ColorType::Gray(b @ (8 | 16 | 32 | 64)) => b,
            ColorType::Gray(b) => {
                return Err(HeightfieldError::UnsupportedFormat(format!(
                    "{b}-bit samples; elevation rasters need 8, 16, 32 or 64 bits"
                )))
            }
            ColorType::Multiband { num_samples, .. } => {
                return Err(HeightfieldError::UnsupportedFormat(format!(
                    "{num_samples} bands; only single-band elevation rasters are supported"
                )))
            }
            other => {
                return Err(HeightfieldError::UnsupportedFormat(format!(
                    "{other:?} samples; only single-band elevation rasters are supported"
                )))
            }
        };
        let first_u16 = |dec: &mut Decoder<Cursor<&[u8]>>, tag, default| -> Result<u16, _> {
            Ok(match dec.find_tag(tag).map_err(tiff_err)? {
                Some(v) => v
                    .into_u16_vec()
                    .map_err(tiff_err)?
                    .first()
                    .copied()
                    .unwrap_or(default),
                None => default,
            })
        };
        let compression = first_u16(&mut dec, Tag::Compression, 1)?;
        let predictor = first_u16(&mut dec, Tag::Predictor, 1)?;
        let sample_format = first_u16(&mut dec, Tag::SampleFormat, 1)?;
        let ty = SampleType::new(sample_format, bits).ok_or_else(|| {
            HeightfieldError::UnsupportedFormat(format!(
                "TIFF sample format {sample_format} with {bits}-bit samples (supported: \
                 unsigned and signed integers, IEEE floats)"
            ))
        })?;
        rep.compression = match compression {
            1 => "none",
            5 => "lzw",
            8 | 32946 => "deflate",
            32773 => "packbits",
            COMPRESSION_ZSTD => "zstd",
            c => {
                return Err(HeightfieldError::UnsupportedFormat(format!(
                    "TIFF compression code {c} (supported: none, LZW, Deflate, PackBits, ZSTD)"
                )))
            }
        }
        .into();
        // (An uncompressed raster larger than the file is refused in `read_raster`, before
        // anything is allocated for it, counting only the chunks the file holds.)
        rep.layout = match dec.get_chunk_type() {
            tiff::decoder::ChunkType::Strip => "strips",
            tiff::decoder::ChunkType::Tile => "tiles",
        }
        .into();

        // Georeferencing.
        let doubles = |dec: &mut Decoder<Cursor<&[u8]>>, tag| -> Result<Option<Vec<f64>>, _> {
            dec.find_tag(tag)
                .map_err(tiff_err)?
                .map(|v| v.into_f64_vec().map_err(tiff_err))
                .transpose()
        };
        let scale = doubles(&mut dec, Tag::ModelPixelScaleTag)?;
        let tie = doubles(&mut dec, Tag::ModelTiepointTag)?;
        let transform = doubles(&mut dec, Tag::ModelTransformationTag)?;
        let keys = match dec.find_tag(Tag::GeoKeyDirectoryTag).map_err(tiff_err)? {
            Some(v) => Some(geokeys(&v.into_u64_vec().map_err(tiff_err)?)),
            None => None,
        };
        let key = |k: u16| keys.as_ref()?.iter().find(|e| e.0 == k).map(|e| e.1);
        if keys.is_some() {
            rep.crs = Some(GeoCrs {
                model_type: key(1024),
                epsg: key(3072).or(key(2048)).filter(|&c| c != 0 && c != 32767),
                pixel_is_point: key(1025) == Some(2),
            });
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        // (x per column, northing decrease per row, model x, model y of raster (0, 0)'s
        // corner): a north-up raster has both sizes positive.
        let mut geo: Option<(f64, f64, f64, f64)> = None;
        if let Some(s) = scale.as_deref().filter(|s| s.len() >= 2 && finite(s)) {
            let (ox, oy) = match tie.as_deref().filter(|t| t.len() >= 6 && finite(t)) {
                Some(t) => (t[3] - t[0] * s[0], t[4] + t[1] * s[1]),
                None => (0.0, 0.0),
            };
            geo = Some((s[0], s[1], ox, oy));
        } else if let Some(m) = transform.as_deref().filter(|m| m.len() >= 16 && finite(m)) {
            if m[1] != 0.0 || m[4] != 0.0 {
                return Err(HeightfieldError::UnsupportedFormat(
                    "a rotated or sheared ModelTransformation".into(),
                ));
            }
            let identity = m[0] == 1.0 && m[5] == 1.0 && m[3] == 0.0 && m[7] == 0.0;
            if identity {
                rep.warnings.push(
                    "identity ModelTransformation (no real georeferencing): read on a 1 m grid \
                     unless a spacing is given"
                        .into(),
                );
            } else {
                geo = Some((m[0], -m[5], m[3], m[7]));
            }
        } else if tie.as_deref().is_some_and(|t| t.len() >= 6) {
            rep.warnings.push(format!(
                "georeferenced by {} ground control points only: spacing assumed ({} m), \
                 no origin",
                tie.as_deref().map_or(0, |t| t.len() / 6),
                opts.spacing.unwrap_or(1.0)
            ));
        } else {
            rep.warnings.push(
                "no georeferencing (ModelPixelScale, ModelTiepoint or ModelTransformation): \
                 read on a 1 m grid unless a spacing is given"
                    .into(),
            );
        }
        let geographic = rep.crs.is_some_and(|c| c.model_type == Some(2));
        if let Some((sx, sy, ox, oy)) = geo {
            if sx == 0.0 || sy == 0.0 {
                return Err(HeightfieldError::UnsupportedFormat(format!(
                    "pixel size {sx} × {sy}: a zero pixel size cannot be a grid"
                )));
            }
            // Sample centres of PixelIsArea rasters sit half a pixel in from the corner.
            let half = if rep.crs.is_some_and(|c| c.pixel_is_point) {
                0.0
            } else {
                0.5
            };
            // Rows running south or columns running west are read flipped; the report
            // describes the raster as it will be (north-up, origin at the new first
            // sample): the centre of the stored raster's last row (column).
            rep.rows_flipped = sy < 0.0;
            rep.columns_flipped = sx < 0.0;
            let col0 = if rep.columns_flipped {
                w as f64 - 1.0 + half
            } else {
                half
            };
            let row0 = if rep.rows_flipped {
                h as f64 - 1.0 + half
            } else {
                half
            };
            if rep.rows_flipped {
                rep.warnings
                    .push("south-up raster (rows run south): rows flipped to north-up".into());
            }
            if rep.columns_flipped {
                rep.warnings
                    .push("columns run west: mirrored so that column 0 is the western edge".into());
            }
            rep.pixel_size = Some([sx.abs(), sy.abs()]);
            if tie.is_some() || transform.is_some() {
                rep.geo_origin = Some([ox + col0 * sx, oy - row0 * sy]);
            }
        }

        // Spacing in metres along x and z.
        let (mut sx_m, mut sz_m) = (1.0f64, 1.0f64);
        if let Some([sx, sy]) = rep.pixel_size {
            if geographic {
                let lat = rep
                    .geo_origin
                    .map(|o| (o[1] - sy * (h as f64 - 1.0) / 2.0).clamp(-89.9, 89.9))
                    .unwrap_or(0.0);
                // Equirectangular approximation on the WGS84 ellipsoid's mean radii.
                sx_m = sx * 111_320.0 * lat.to_radians().cos();
                sz_m = sy * 110_574.0;
                rep.warnings.push(format!(
                    "geographic CRS: pixel size {sx}° × {sy}° taken as {sx_m:.3} × {sz_m:.3} m at latitude {lat:.3}° (equirectangular approximation)"
                ));
            } else {
                let unit = match key(3076) {
                    Some(u) => unit_metres(u).unwrap_or_else(|| {
                        rep.warnings.push(format!(
                            "unknown linear unit code {u}; pixel size taken as metres"
                        ));
                        1.0
                    }),
                    None => 1.0,
                };
                sx_m = sx * unit;
                sz_m = sy * unit;
            }
        }
        let height_scale = match opts.height_scale {
            Some(s) => s,
            None => match key(4099) {
                Some(u) => unit_metres(u).unwrap_or_else(|| {
                    rep.warnings.push(format!(
                        "unknown vertical unit code {u}; heights taken as metres"
                    ));
                    1.0
                }) as f32,
                None => 1.0,
            },
        };
        if !height_scale.is_finite() {
            return Err(HeightfieldError::InvalidParameter(format!(
                "height scale {height_scale} is not finite"
            )));
        }
        rep.height_scale = height_scale;

        // NoData.
        let nodata = match opts.nodata {
            Some(v) => Some(v),
            None => match dec.find_tag(Tag::GdalNodata).map_err(tiff_err)? {
                Some(v) => {
                    let s = v.into_string().map_err(tiff_err)?;
                    let t = s.trim_matches(|c: char| c == '\0' || c.is_whitespace());
                    match t.to_ascii_lowercase().as_str() {
                        "nan" | "-nan" => Some(f64::NAN),
                        low => Some(low.parse::<f64>().map_err(|_| {
                            HeightfieldError::Decode(format!(
                                "GDAL NoData value {t:?} is not a number"
                            ))
                        })?),
                    }
                }
                None => None,
            },
        };
        rep.nodata_value = nodata;

        // Decode chunk by chunk, with the buffer limit set from the (checked) size.
        let samples = w as u64 * h as u64;
        let mut limits = Limits::default();
        limits.decoding_buffer_size = usize::try_from(samples.saturating_mul(8))
            .unwrap_or(usize::MAX)
            .saturating_add(1 << 20);
        let mut dec = dec.with_limits(limits);
        let raster = read_raster(&mut dec, bytes, (w, h), ty, compression, predictor, nodata)?;
        let (mut heights, mut valid) = (raster.heights, raster.valid);
        rep.sparse_chunks = raster.sparse_chunks;
        if raster.sparse_chunks > 0 {
            rep.warnings.push(format!(
                "{} {} absent from the file (sparse): read as NoData",
                raster.sparse_chunks,
                if rep.layout == "tiles" {
                    "tiles"
                } else {
                    "strips"
                }
            ));
        }
        rep.format = ty.name().into();
        // Reversing everything flips both axes; reversing each row then undoes the
        // column flip where only the rows were to be flipped (and vice versa).
        fn orient<T>(v: &mut [T], w: usize, rows: bool, columns: bool) {
            if rows {
                v.reverse();
            }
            if rows != columns {
                v.chunks_exact_mut(w).for_each(<[T]>::reverse);
            }
        }
        let (rf, cf) = (rep.rows_flipped, rep.columns_flipped);
        orient(&mut heights, w as usize, rf, cf);
        orient(&mut valid, w as usize, rf, cf);
        let (implausible, lo, hi) = heights.iter().zip(&valid).filter(|(_, ok)| **ok).fold(
            (0usize, f32::INFINITY, f32::NEG_INFINITY),
            |(n, lo, hi), (v, _)| {
                let m = *v * height_scale;
                (
                    n + (m.abs() > PLAUSIBLE_HEIGHT_M) as usize,
                    lo.min(m),
                    hi.max(m),
                )
            },
        );
        if implausible > 0 {
            rep.warnings.push(format!(
                "{implausible} samples are beyond ±{PLAUSIBLE_HEIGHT_M} m (heights {lo:e} .. {hi:e} m): \
                 not plausible for a DEM; is the NoData value right (--nodata) or the height \
                 scale (--height-scale)?"
            ));
        }
        rep.nodata_filled = fill_missing(
            &mut heights,
            &valid,
            w as usize,
            h as usize,
            // A fill value is in stored units, like the samples (scaled below).
            opts.fill,
        )?;
        for v in &mut heights {
            *v *= height_scale;
        }
        if let Some(index) = heights.iter().position(|v| !v.is_finite()) {
            return Err(HeightfieldError::NonFinite {
                index,
                x: (index % w as usize) as u32,
                z: (index / w as usize) as u32,
            });
        }

        // Square spacing: resample along z when the pixels are not square.
        let spacing = match opts.spacing {
            Some(s) => s,
            None => sx_m as f32,
        };
        check_spacing(spacing).map_err(|_| {
            HeightfieldError::InvalidParameter(format!(
                "pixel size {sx_m} m from the file is not usable as a spacing; pass one"
            ))
        })?;
        rep.spacing = spacing;
        let mut depth = h;
        if opts.spacing.is_none() && ((sz_m / sx_m) - 1.0).abs() > 1e-3 {
            let ratio = sz_m / sx_m;
            let new_depth = ((h as f64 - 1.0) * ratio).round() + 1.0;
            check_size(w as u64, new_depth.max(2.0) as u64, opts.max_samples)?;
            let nd = new_depth.max(2.0) as u32;
            let mut out = Vec::with_capacity(w as usize * nd as usize);
            for z in 0..nd {
                let fz = (z as f64 / ratio).min(h as f64 - 1.0);
                let z0 = (fz.floor() as u32).min(h - 2);
                let t = (fz - z0 as f64) as f32;
                let (r0, r1) = (
                    &heights[z0 as usize * w as usize..][..w as usize],
                    &heights[(z0 as usize + 1) * w as usize..][..w as usize],
                );
                out.extend(r0.iter().zip(r1).map(|(a, b)| a + (b - a) * t));
            }
            rep.warnings.push(format!(
                "pixels are {sx_m:.4} × {sz_m:.4} m: resampled {h} rows to {nd} (bilinear along z) for square {spacing} m spacing"
            ));
            heights = out;
            depth = nd;
        }

        let mut origin = opts.origin;
        if opts.use_geo_origin {
            match (rep.geo_origin, geographic) {
                (Some([x, y]), false) => {
                    let unit = key(3076).and_then(unit_metres).unwrap_or(1.0);
                    origin = DVec3::new(x * unit, opts.origin.y, -y * unit);
                }
                _ => rep.warnings.push(
                    "use_geo_origin needs a projected, georeferenced raster; origin left as given"
                        .into(),
                ),
            }
        }
        let hf = Heightfield::new(w, depth, spacing, origin, heights)?;
        Ok((hf, rep))
    }
}

impl Heightfield {
    /// Encode as a single-band 32-bit float GeoTIFF (Deflate, strips): elevations
    /// `height + origin.y` (f32 metres; exact when `origin.y` is 0), ModelPixelScale =
    /// spacing, and a ModelTiepoint
    /// putting sample (0, 0) at easting `origin.x`, northing `−origin.z`, PixelIsPoint,
    /// linear units metres (no CRS code: Terrane does not know one). Reading it back
    /// with [`GeoTiffOptions::use_geo_origin`] restores the same heightfield.
    pub fn to_geotiff_bytes(&self) -> Result<Vec<u8>, HeightfieldError> {
        use tiff::encoder::{colortype::Gray32Float, Compression, DeflateLevel, TiffEncoder};
        let enc_err = |e: tiff::TiffError| HeightfieldError::Decode(format!("TIFF encoder: {e}"));
        let mut buf = Cursor::new(Vec::new());
        {
            let mut enc = TiffEncoder::new(&mut buf)
                .map_err(enc_err)?
                .with_compression(Compression::Deflate(DeflateLevel::Balanced));
            let mut img = enc
                .new_image::<Gray32Float>(self.width(), self.depth())
                .map_err(enc_err)?;
            let s = self.spacing() as f64;
            let o = self.origin();
            let e = img.encoder();
            e.write_tag(Tag::ModelPixelScaleTag, &[s, s, 0.0][..])
                .map_err(enc_err)?;
            e.write_tag(Tag::ModelTiepointTag, &[0.0, 0.0, 0.0, o.x, -o.z, 0.0][..])
                .map_err(enc_err)?;
            // GeoKeys: projected model, PixelIsPoint, metres (horizontal and vertical).
            let keys: [u16; 20] = [
                1, 1, 0, 4, 1024, 0, 1, 1, 1025, 0, 1, 2, 3076, 0, 1, 9001, 4099, 0, 1, 9001,
            ];
            e.write_tag(Tag::GeoKeyDirectoryTag, &keys[..])
                .map_err(enc_err)?;
            let oy = o.y as f32;
            let elev: Vec<f32> = self.heights().iter().map(|h| h + oy).collect();
            img.write_data(&elev).map_err(enc_err)?;
        }
        Ok(buf.into_inner())
    }

    /// Write [`Heightfield::to_geotiff_bytes`] to a file.
    pub fn write_geotiff(&self, path: impl AsRef<Path>) -> Result<(), HeightfieldError> {
        let path = path.as_ref();
        super::atomic::write_atomic(path, &self.to_geotiff_bytes()?)
    }
}
