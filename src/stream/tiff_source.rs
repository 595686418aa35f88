//! Opening a GeoTIFF as a [`TiffSource`], the one GeoTIFF reader (the reader itself,
//! which reads chunks into terrain regions and tiles, is `tiff_region.rs`). It serves a whole-file load
//! ([`Heightfield::from_geotiff_path`](crate::heightfield::Heightfield::from_geotiff_path)
//! reads level 0 through [`TiffSource::read_region`]) and streaming (one tile of one
//! level at a time, [`HeightSource::read_tile`](super::HeightSource::read_tile)) with the same rules, so a file is the
//! same terrain either way. Reads are positioned (no shared cursor), so any number of
//! threads can read at once.
//!
//! What it reads, as GDAL does:
//! * **Layout**: tiles or strips (a terrain tile is read through the chunks that cover
//!   it), classic TIFF or BigTIFF, either byte order; single-band rasters of 8/16/32/64
//!   bit integers or 16/32/64-bit floats; uncompressed, LZW, Deflate, PackBits or ZSTD
//!   with the horizontal (2) or floating-point (3) predictor.
//! * **Levels**: the first full-resolution IFD is level 0; reduced-resolution IFDs
//!   (`NewSubfileType` bit 0) are overviews, sorted from largest to smallest and kept
//!   while each halves the previous level (`⌈n / 2⌉`, as GDAL's overview factors 2, 4, 8
//!   make them); masks (bit 2) are skipped.
//! * **NoData**: GDAL's tag (or the option) cast to the band type before comparing; NaN
//!   and infinite samples are NoData too; sparse chunks (offset or byte count 0) are
//!   NoData. [`TiffSource::read_region`] returns them as NaN, [`HeightSource::read_tile`](super::HeightSource::read_tile)
//!   filled as [`TiffSourceOptions::fill`] says (by default the push–pull fill, the
//!   same heights as a whole load's).
//! * **Georeferencing**: ModelPixelScale + ModelTiepoint, or an axis-aligned
//!   ModelTransformation (rotated or sheared ones are refused); the GeoKeys' model type,
//!   raster type (PixelIsArea / PixelIsPoint), EPSG code, linear and vertical units.
//!   Everything is kept in a [`GeoRef`] that every writer carries on.
//! * **Orientation**: a raster whose rows run south (a negative y pixel scale, or a
//!   transformation with a positive y term) is flipped so that row 0 is the northern
//!   edge, and one whose columns run west is mirrored.
//! * **Non-square pixels** (after unit conversion; degrees of a geographic CRS become
//!   metres at the raster's centre latitude) are resampled along z (bilinear between
//!   the two nearest rows) to square spacing, on every level alike.
//!
//! Conventions: terrain row 0 is the raster's northern edge (z = 0), column 0 its
//! western edge (x = 0), so +X is east and +Z is south; heights are the file's
//! elevations × the height scale, minus `origin.y` (metres relative to the origin).

use super::georef::{key, tag, unit_metres, GeoRef};
use super::source::level_info;
use super::tiff_decode::{compression_name, NoData, SampleType};
use super::tiff_ifd::TiffFile;
use super::tiff_region::{GeoTiffReport, TiffSource};
use super::tiff_region::{Image, Orient};
use super::{LevelInfo, SourceInfo, StreamError};
use crate::heightfield::{check_size, Fill};
use glam::DVec3;
use std::path::Path;

/// How to read a GeoTIFF, whole ([`Heightfield::from_geotiff_path`](crate::heightfield::Heightfield::from_geotiff_path),
/// which calls these `GeoTiffOptions`) or streamed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TiffSourceOptions {
    /// Sample spacing, metres. `None` (default): the file's pixel size (feet converted;
    /// degrees converted at the raster's centre latitude, with a warning); 1 m when it
    /// has none. A given spacing also turns off the resampling of non-square pixels.
    pub spacing: Option<f32>,
    /// Metres per stored unit. `None` (default): from the vertical-units GeoKey, else 1.
    pub height_scale: Option<f32>,
    /// NoData value. `None` (default): GDAL's NoData tag, if any.
    pub nodata: Option<f64>,
    /// How NoData samples and sparse chunks are filled, by a whole load and by
    /// [`HeightSource::read_tile`](super::HeightSource::read_tile) alike (default
    /// [`Fill::Nearest`], the push–pull fill: level-0 tiles get the heights a whole load
    /// gets, sample for sample; a streamed file's first tile with NoData makes one pass
    /// over level 0 to build the fill's coarse levels. A `Fill::Value` is a height in
    /// metres relative to `origin.y`).
    pub fill: Fill,
    /// Most samples of the push–pull fill's coarse level that is kept whole in memory
    /// (default 2²² = 16 MiB of f32): the finest level that fits is kept, the finer
    /// ones are computed per tile from a window around it. Memory and time change with
    /// it, the heights never do.
    pub fill_kept_samples: u64,
    /// World position of sample (0, 0) at height 0 (default zero); heights are the
    /// file's elevations minus `origin.y`.
    pub origin: DVec3,
    /// Put sample (0, 0) at its map coordinates instead of `origin.x`/`origin.z`:
    /// x = easting, z = −northing, in metres (projected CRSs only; ignored with a
    /// warning otherwise). Default false.
    pub use_geo_origin: bool,
    /// Largest accepted terrain `width × depth` (after resampling), checked against the
    /// header before anything is allocated. `None` (default): no limit when streaming
    /// (it holds no raster), [`DEFAULT_MAX_SAMPLES`](crate::heightfield::DEFAULT_MAX_SAMPLES)
    /// for a whole load ([`Heightfield::from_geotiff_path`](crate::heightfield::Heightfield::from_geotiff_path)).
    pub max_samples: Option<u64>,
}

impl Default for TiffSourceOptions {
    fn default() -> Self {
        Self {
            spacing: None,
            height_scale: None,
            nodata: None,
            fill: Fill::Nearest,
            fill_kept_samples: 1 << 22,
            origin: DVec3::ZERO,
            use_geo_origin: false,
            max_samples: None,
        }
    }
}

/// How a file takes in-place writes ([`TiffSource::in_place_layout`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InPlaceLayout {
    /// Byte offset of each tile's samples, per level: `[level][tz · tiles_x + tx]`.
    pub offsets: Vec<Vec<u64>>,
    /// Whether each tile is followed by a copy of its last 4 bytes (GDAL's COG block
    /// trailer), which a write must keep.
    pub trailer: bool,
}

/// GDAL's structural metadata line for tile trailers.
const GHOST_TRAILER: &[u8] = b"BLOCK_TRAILER=LAST_4_BYTES_REPEATED";

/// Heights beyond this magnitude (metres) are not plausible for a DEM (Everest is 8.8
/// km, the Mariana trench 11 km deep); a whole-file load warns about them.
pub const PLAUSIBLE_HEIGHT_M: f32 = 1e5;

/// The warning for `count` samples beyond ±[`PLAUSIBLE_HEIGHT_M`] (elevations `lo ..
/// hi` m when known), as every path that reads a whole raster gives it: the whole load,
/// a streamed conversion and a streamed open (from the quadtree's range). `None` when
/// there are none.
pub fn implausible_heights(count: Option<u64>, range: Option<(f32, f32)>) -> Option<String> {
    if count == Some(0) {
        return None;
    }
    if count.is_none()
        && range
            .is_none_or(|(lo, hi)| lo.abs() <= PLAUSIBLE_HEIGHT_M && hi.abs() <= PLAUSIBLE_HEIGHT_M)
    {
        return None;
    }
    let n = count.map_or_else(|| "some".to_string(), |c| c.to_string());
    let r = range.map_or_else(String::new, |(lo, hi)| {
        format!(" (heights {lo:e} .. {hi:e} m)")
    });
    Some(format!(
        "{n} samples are beyond ±{PLAUSIBLE_HEIGHT_M} m{r}: not plausible for a DEM; is the \
         NoData value right (--nodata) or the height scale (--height-scale)?"
    ))
}

impl TiffSource {
    /// Open `path` and read its structure (IFDs, chunk tables, georeferencing); no
    /// sample is read yet.
    pub fn open(path: impl AsRef<Path>, opts: &TiffSourceOptions) -> Result<Self, StreamError> {
        let path = path.as_ref();
        // An interrupted in-place save is finished (or discarded) first.
        let replayed = super::journal::recover(path)?;
        let mut s = Self::from_tiff(TiffFile::open(path)?, opts)?;
        if let Some(n) = replayed {
            s.report.warnings.push(format!(
                "an interrupted save was finished from its journal ({n} tiles written); the quadtree is rebuilt"
            ));
        }
        Ok(s)
    }

    /// Where each terrain tile's samples lie in the file, when the file can take edits
    /// in place: every level tiled in the terrain's tile size, uncompressed
    /// little-endian f32, no tile sparse, nothing flipped or resampled, heights stored
    /// in metres (`None` otherwise: such a file is rewritten whole).
    pub fn in_place_layout(&self) -> Option<InPlaceLayout> {
        let o = self.orient;
        if !self.tiff.little || o.flip_rows || o.flip_cols || o.ratio != 1.0 {
            return None;
        }
        if self.height_scale != 1.0 || !matches!(self.tiff.file, super::tiff_ifd::Backing::File(_))
        {
            return None;
        }
        let bytes = self.info.tile_samples() as u64 * 4;
        let mut out = Vec::with_capacity(self.images.len());
        for img in &self.images {
            let ok = img.tiled
                && img.bw == self.info.tile_width
                && img.bh == self.info.tile_height
                && img.compression == 1
                && img.predictor == 1
                && img.sample == SampleType::F32
                && img.counts.iter().all(|&c| c == bytes)
                && img.offsets.iter().all(|&o| o != 0);
            if !ok {
                return None;
            }
            out.push(img.offsets.clone());
        }
        // GDAL's COG layout (Terrane's own files) repeats each tile's last 4 bytes
        // after it; GDAL checks them, so an in-place write rewrites them too.
        let head = self.tiff.bytes_at(0, self.tiff.len.min(4096)).ok()?;
        let trailer = head
            .windows(GHOST_TRAILER.len())
            .any(|w| w == GHOST_TRAILER);
        Some(InPlaceLayout {
            offsets: out,
            trailer,
        })
    }

    /// [`TiffSource::open`] on a file held in memory (`name` names it in errors).
    pub fn from_bytes(
        bytes: &[u8],
        name: &Path,
        opts: &TiffSourceOptions,
    ) -> Result<Self, StreamError> {
        Self::from_tiff(TiffFile::from_bytes(bytes, name)?, opts)
    }

    fn from_tiff(tiff: TiffFile, opts: &TiffSourceOptions) -> Result<Self, StreamError> {
        let path = tiff.path.clone();
        let fmt = |m: String| StreamError::Format {
            path: path.clone(),
            message: m,
        };
        let unsupported = |m: String| StreamError::Unsupported {
            path: path.clone(),
            message: m,
        };
        let mut rep = GeoTiffReport::default();
        // (ifd index, width, height) of every image that is not a mask.
        let mut full = None;
        let mut overviews = Vec::new();
        for i in 0..tiff.ifds.len() {
            let sub = tiff.int(i, 254)?.unwrap_or(0);
            if sub & 4 != 0 || tiff.int(i, 262)? == Some(4) {
                continue;
            }
            let w = tiff.int(i, 256)?.unwrap_or(0);
            let h = tiff.int(i, 257)?.unwrap_or(0);
            if sub & 1 == 0 {
                if full.is_none() {
                    full = Some((i, w, h));
                }
            } else {
                overviews.push((i, w, h));
            }
        }
        let (main, w, h) = full.ok_or_else(|| fmt("no full-resolution image".into()))?;
        if w < 2 || h < 2 || w > u32::MAX as u64 || h > u32::MAX as u64 {
            return Err(fmt(format!(
                "a {w}×{h} raster: both sizes must be 2 to 2³²−1"
            )));
        }
        check_size(w, h, opts.max_samples.unwrap_or(u64::MAX))?;
        let (w, h) = (w as u32, h as u32);
        rep.width = w;
        rep.depth = h;
        let file_len = tiff.len;
        let image = |i: usize, iw: u32, ih: u32| -> Result<Image, StreamError> {
            let spp = tiff.int(i, 277)?.unwrap_or(1);
            if spp != 1 {
                return Err(unsupported(format!(
                    "{spp} bands; only single-band elevation rasters are supported (extract \
                     the elevation band first: gdal_translate -b 1)"
                )));
            }
            match tiff.int(i, 262)? {
                Some(2) => return Err(unsupported("an RGB image, not an elevation raster".into())),
                Some(3) => {
                    return Err(unsupported(
                        "a palette (colour-mapped) image, not an elevation raster".into(),
                    ))
                }
                Some(6) => {
                    return Err(unsupported("a YCbCr image, not an elevation raster".into()))
                }
                _ => {}
            }
            let bits = tiff.ints(i, 258)?.unwrap_or_else(|| vec![1]);
            let format = tiff.ints(i, 339)?.unwrap_or_else(|| vec![1]);
            let (b0, f0) = (bits.first().copied().unwrap_or(1), format[0]);
            let sample = u8::try_from(b0)
                .ok()
                .and_then(|b| SampleType::new(f0 as u16, b))
                .ok_or_else(|| {
                    unsupported(format!(
                        "{b0}-bit samples in sample format {f0}; elevation rasters need 8, 16, \
                         32 or 64-bit integers (formats 1, 2) or 16, 32, 64-bit floats (3)"
                    ))
                })?;
            let compression = tiff.int(i, 259)?.unwrap_or(1) as u16;
            if compression_name(compression).is_none() {
                return Err(unsupported(format!(
                    "TIFF compression code {compression} (supported: none, LZW, Deflate, \
                     PackBits, ZSTD); rewrite it with gdal_translate -co COMPRESS=DEFLATE"
                )));
            }
            let predictor = tiff.int(i, 317)?.unwrap_or(1) as u16;
            if !(1..=3).contains(&predictor) {
                return Err(unsupported(format!(
                    "predictor {predictor} (supported: 1, 2, 3)"
                )));
            }
            let tiled = tiff.has(i, 322) || tiff.has(i, 324);
            let (bw, bh) = if tiled {
                let tw = tiff.int(i, 322)?.unwrap_or(0);
                let th = tiff.int(i, 323)?.unwrap_or(0);
                if !(1..=65536).contains(&tw) || !(1..=65536).contains(&th) {
                    return Err(fmt(format!(
                        "tiles of {tw}×{th} samples (expected 1 to 65536 per side)"
                    )));
                }
                (tw as u32, th as u32)
            } else {
                let rps = tiff.int(i, 278)?.unwrap_or(u32::MAX as u64);
                if rps == 0 {
                    return Err(fmt("0 rows per strip".into()));
                }
                (iw, rps.min(ih as u64) as u32)
            };
            // A chunk far larger than the raster is a corrupt header, not a reason to
            // allocate.
            let block = bw as u64 * bh as u64 * sample.bytes() as u64;
            let limit =
                (iw as u64 * ih as u64 * sample.bytes() as u64).saturating_mul(4) + (64 << 20);
            if block > limit {
                return Err(fmt(format!(
                    "chunks of {bw}×{bh} samples for a {iw}×{ih} raster"
                )));
            }
            let across = iw.div_ceil(bw);
            let n = across as u64 * ih.div_ceil(bh) as u64;
            let (off_tag, count_tag) = if tiled { (324, 325) } else { (273, 279) };
            let kind = if tiled { "tile" } else { "strip" };
            let offsets = tiff.ints(i, off_tag)?.unwrap_or_default();
            let counts = tiff.ints(i, count_tag)?.unwrap_or_default();
            // Planar-separate bands would have band 1's chunks first; there is one band.
            if (offsets.len() as u64) < n || (counts.len() as u64) < n {
                return Err(fmt(format!(
                    "a {iw}×{ih} raster in {kind}s of {bw}×{bh} needs {n} {kind} offsets and byte counts; the file has {} and {}",
                    offsets.len(),
                    counts.len()
                )));
            }
            let img = Image {
                width: iw,
                height: ih,
                tiled,
                bw,
                bh,
                across,
                offsets: offsets[..n as usize].to_vec(),
                counts: counts[..n as usize].to_vec(),
                compression,
                predictor,
                sample,
            };
            // An uncompressed raster cannot be larger than the file: refuse a corrupt
            // size before anything is allocated for it (sparse chunks take no room).
            if compression == 1 {
                let need: u64 = (0..n as u32)
                    .filter(|&c| !img.is_sparse(c))
                    .map(|c| {
                        let (_, _, _, rh) = img.rect(c);
                        let rows = if tiled { bh } else { rh };
                        let stride = if tiled { bw } else { iw };
                        stride as u64 * rows as u64 * sample.bytes() as u64
                    })
                    .sum();
                if need > file_len {
                    return Err(fmt(format!(
                        "a {iw}×{ih} raster of {}-byte samples needs {need} bytes in its {kind}s; the file has {file_len}",
                        sample.bytes()
                    )));
                }
            }
            Ok(img)
        };
        let mut images = vec![image(main, w, h)?];
        rep.format = images[0].sample.name().into();
        rep.layout = if images[0].tiled { "tiles" } else { "strips" }.into();
        rep.compression = compression_name(images[0].compression)
            .unwrap_or("unknown")
            .into();
        rep.sparse_chunks = (0..images[0].offsets.len() as u32)
            .filter(|&c| images[0].is_sparse(c))
            .count() as u64;
        if rep.sparse_chunks > 0 {
            rep.warnings.push(format!(
                "{} {} absent from the file (sparse): read as NoData",
                rep.sparse_chunks,
                if images[0].tiled { "tiles" } else { "strips" }
            ));
        }
        overviews.sort_by(|a, b| b.1.cmp(&a.1).then(b.2.cmp(&a.2)));
        for &(i, ow, oh) in &overviews {
            let prev = images.last().unwrap();
            let (pw, ph) = (prev.width, prev.height);
            if pw == 1 && ph == 1 {
                break;
            }
            if ow != pw.div_ceil(2) as u64 || oh != ph.div_ceil(2) as u64 {
                rep.warnings.push(format!(
                    "overview {ow}×{oh} does not halve {pw}×{ph}: it and the smaller ones are not used"
                ));
                break;
            }
            match image(i, ow as u32, oh as u32) {
                Ok(img) => images.push(img),
                Err(e) => {
                    rep.warnings
                        .push(format!("overview {ow}×{oh} not used: {e}"));
                    break;
                }
            }
        }

        // Georeferencing.
        let keys = tiff
            .ints(main, tag::GEO_KEY_DIRECTORY)?
            .map(|d| GeoRef::parse_keys(&d));
        let mut geo = GeoRef {
            keys: keys.clone().unwrap_or_default(),
            doubles: tiff
                .doubles(main, tag::GEO_DOUBLE_PARAMS)
                .ok()
                .flatten()
                .unwrap_or_default(),
            ascii: tiff
                .ascii(main, tag::GEO_ASCII_PARAMS)
                .ok()
                .flatten()
                .unwrap_or_default(),
            origin: [0.0; 2],
            pixel: [1.0; 2],
            nodata: None,
        };
        if keys.is_some() {
            rep.crs = Some(geo.crs());
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let scale = tiff.doubles(main, tag::MODEL_PIXEL_SCALE)?;
        let tie = tiff.doubles(main, tag::MODEL_TIEPOINT)?;
        let transform = tiff.doubles(main, tag::MODEL_TRANSFORMATION)?;
        // (x per column, northing decrease per row, map x, map y of raster (0, 0)'s
        // corner): a north-up raster has both sizes positive.
        let mut grid: Option<(f64, f64, f64, f64)> = None;
        let mut located = false;
        if let Some(s) = scale.as_deref().filter(|s| s.len() >= 2 && finite(s)) {
            let (ox, oy) = match tie.as_deref().filter(|t| t.len() >= 6 && finite(t)) {
                Some(t) => {
                    located = true;
                    (t[3] - t[0] * s[0], t[4] + t[1] * s[1])
                }
                None => (0.0, 0.0),
            };
            grid = Some((s[0], s[1], ox, oy));
        } else if let Some(m) = transform.as_deref().filter(|m| m.len() >= 16 && finite(m)) {
            if m[1] != 0.0 || m[4] != 0.0 {
                return Err(unsupported(
                    "a rotated or sheared ModelTransformation; warp it north-up first (gdalwarp)"
                        .into(),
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
                located = true;
                grid = Some((m[0], -m[5], m[3], m[7]));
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
        let geographic = geo.is_geographic();
        let mut orient = Orient {
            flip_rows: false,
            flip_cols: false,
            ratio: 1.0,
        };
        if let Some((sx, sy, ox, oy)) = grid {
            if sx == 0.0 || sy == 0.0 {
                return Err(fmt(format!(
                    "pixel size {sx} × {sy}: a zero pixel size cannot be a grid"
                )));
            }
            // Sample centres of PixelIsArea rasters sit half a pixel in from the corner.
            let half = if geo.crs().pixel_is_point { 0.0 } else { 0.5 };
            // Rows running south or columns running west are read flipped; the
            // georeferencing describes the raster as it will be (north-up, origin at
            // the new first sample: the centre of the stored raster's last row or
            // column).
            orient.flip_rows = sy < 0.0;
            orient.flip_cols = sx < 0.0;
            let col0 = if orient.flip_cols {
                w as f64 - 1.0 + half
            } else {
                half
            };
            let row0 = if orient.flip_rows {
                h as f64 - 1.0 + half
            } else {
                half
            };
            if orient.flip_rows {
                rep.warnings
                    .push("south-up raster (rows run south): rows flipped to north-up".into());
            }
            if orient.flip_cols {
                rep.warnings
                    .push("columns run west: mirrored so that column 0 is the western edge".into());
            }
            rep.rows_flipped = orient.flip_rows;
            rep.columns_flipped = orient.flip_cols;
            rep.pixel_size = Some([sx.abs(), sy.abs()]);
            geo.origin = [ox + col0 * sx, oy - row0 * sy];
            geo.pixel = [sx.abs(), sy.abs()];
            if located {
                rep.geo_origin = Some(geo.origin);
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
                let unit = match geo.key(key::PROJ_LINEAR_UNITS) {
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
            Some(s) if s.is_finite() && s != 0.0 => s,
            Some(s) => {
                return Err(StreamError::InvalidParameter(format!(
                    "height scale {s} (must be finite and non-zero)"
                )))
            }
            None => match geo.key(key::VERTICAL_UNITS) {
                Some(u) => unit_metres(u).unwrap_or_else(|| {
                    rep.warnings.push(format!(
                        "unknown vertical unit code {u}; heights taken as metres"
                    ));
                    1.0
                }) as f32,
                None => 1.0,
            },
        };
        rep.height_scale = height_scale;

        // NoData: GDAL writes it as text.
        let nodata_text = tiff.ascii(main, tag::GDAL_NODATA)?;
        let nodata_value = match opts.nodata {
            Some(v) => Some(v),
            None => match &nodata_text {
                Some(s) => {
                    let t = s.trim_matches(|c: char| c == '\0' || c.is_whitespace());
                    match t.to_ascii_lowercase().as_str() {
                        "nan" | "-nan" => Some(f64::NAN),
                        low => Some(low.parse::<f64>().map_err(|_| {
                            fmt(format!("GDAL NoData value {t:?} is not a number"))
                        })?),
                    }
                }
                None => None,
            },
        };
        rep.nodata_value = nodata_value;
        geo.nodata = match opts.nodata {
            Some(v) => Some(v.to_string()),
            None => nodata_text,
        };

        // Square spacing: resample along z when the pixels are not square.
        let spacing = opts.spacing.unwrap_or(sx_m as f32);
        if !(spacing.is_finite() && spacing > 0.0) {
            return Err(StreamError::InvalidParameter(format!(
                "pixel size {sx_m} m from the file is not usable as a spacing; pass one"
            )));
        }
        rep.spacing = spacing;
        let mut depth = h;
        if opts.spacing.is_none() && ((sz_m / sx_m) - 1.0).abs() > 1e-3 {
            let ratio = sz_m / sx_m;
            let nd = (((h as f64 - 1.0) * ratio).round() + 1.0).max(2.0);
            if nd > u32::MAX as f64 {
                return Err(fmt(format!(
                    "pixels of {sx_m} × {sz_m} m would resample {h} rows to {nd}"
                )));
            }
            check_size(w as u64, nd as u64, opts.max_samples.unwrap_or(u64::MAX))?;
            depth = nd as u32;
            orient.ratio = ratio;
            geo.pixel[1] /= ratio;
            rep.resampled_depth = Some(depth);
            rep.warnings.push(format!(
                "pixels are {sx_m:.4} × {sz_m:.4} m: resampled {h} rows to {depth} (bilinear along z) for square {spacing} m spacing"
            ));
        }

        let mut origin = opts.origin;
        if opts.use_geo_origin {
            match (rep.geo_origin, geo.linear_unit_metres()) {
                (Some([x, y]), Some(unit)) => {
                    origin = DVec3::new(x * unit, opts.origin.y, -y * unit);
                }
                _ => rep.warnings.push(
                    "use_geo_origin needs a projected, georeferenced raster; origin left as given"
                        .into(),
                ),
            }
        }
        if !origin.is_finite() {
            return Err(StreamError::InvalidParameter(format!(
                "origin {origin} is not finite"
            )));
        }

        // Terrain levels: columns as in the file, rows resampled; each level halves the
        // previous one, as the file's overviews do.
        // Terrain tiles (the pages of streaming) are the file's tiles, at most 1024² (a
        // page is a buffer of its own; larger file tiles are read through, as strips
        // are); strip files get 256² tiles.
        let (tw, th) = if images[0].tiled {
            (images[0].bw.min(1024), images[0].bh.min(1024))
        } else {
            (256, 256)
        };
        let mut levels: Vec<LevelInfo> = Vec::with_capacity(images.len());
        let mut d = depth;
        for img in &images {
            levels.push(level_info(img.width, d, tw, th));
            d = d.div_ceil(2);
        }
        let info = SourceInfo {
            width: w,
            depth,
            tile_width: tw,
            tile_height: th,
            spacing,
            origin,
            levels,
            geo: (located || keys.is_some()).then(|| std::sync::Arc::new(geo.clone())),
        };
        Ok(Self {
            nodata: NoData::new(nodata_value, images[0].sample),
            tiff,
            info,
            images,
            orient,
            height_scale: height_scale as f64,
            fill: opts.fill,
            fill_kept_samples: opts.fill_kept_samples,
            pyramid: std::sync::OnceLock::new(),
            origin_y: opts.origin.y,
            geo: (located || keys.is_some()).then_some(geo),
            report: rep,
        })
    }

    /// What opening the file found (the georeferencing, orientation and remarks).
    pub fn report(&self) -> &GeoTiffReport {
        &self.report
    }

    /// Remarks from opening the file (unit conversions, flips, overviews not used).
    pub fn warnings(&self) -> &[String] {
        &self.report.warnings
    }

    /// The file's georeferencing, in terrain orientation (see [`GeoRef`]).
    pub fn geo(&self) -> Option<&GeoRef> {
        self.geo.as_ref()
    }

    /// The NoData value in use, if any.
    pub fn nodata_value(&self) -> Option<f64> {
        self.report.nodata_value
    }

    /// Whether the file is a BigTIFF.
    pub fn is_bigtiff(&self) -> bool {
        self.tiff.big
    }

    /// The file's size, bytes.
    pub fn file_bytes(&self) -> u64 {
        self.tiff.len
    }

    /// The stored compression name of level 0 (`none`, `deflate`, `lzw`, ...).
    pub fn compression(&self) -> &'static str {
        compression_name(self.images[0].compression).unwrap_or("unknown")
    }
}
