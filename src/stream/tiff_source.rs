//! [`TiffSource`]: a tiled GeoTIFF on disk (the ones [`super::write_cog`] writes and
//! the ones GDAL writes: COGs, or tiled GTiffs with internal overviews) read one tile
//! at a time with positioned reads, so any number of threads can read at once.
//!
//! GDAL's semantics: the first full-resolution IFD is level 0; reduced-resolution IFDs
//! (`NewSubfileType` bit 0) are overviews, sorted from largest to smallest and kept
//! while each halves the previous level (`⌈n / 2⌉`, as GDAL's overview factors 2, 4, 8
//! make them); masks (bit 2) are skipped. Sparse tiles (offset or byte count 0) are
//! NoData. NoData (GDAL's tag, cast to the band type) and NaN samples read as
//! [`TiffSourceOptions::fill`] and are counted.

use super::source::{level_info, pad_edges};
use super::tiff_ifd::TiffFile;
use super::{HeightSource, LevelInfo, SourceInfo, StreamError, TileKey, TileRead};
use crate::heightfield::{
    samples_from_bytes, undo_predictor, unit_metres, zstd_block, NoData, SampleType,
    COMPRESSION_ZSTD,
};
use glam::DVec3;
use std::io::Read;
use std::path::Path;

/// How to read a tiled GeoTIFF.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TiffSourceOptions {
    /// Sample spacing, metres. `None` (default): the file's pixel size (feet converted;
    /// degrees converted at the raster's centre latitude, with a warning); 1 m when it
    /// has none.
    pub spacing: Option<f32>,
    /// Metres per stored unit. `None` (default): from the vertical-units GeoKey, else 1.
    pub height_scale: Option<f32>,
    /// NoData value. `None` (default): GDAL's NoData tag, if any.
    pub nodata: Option<f64>,
    /// Height written for NoData samples and sparse tiles, metres (default 0).
    pub fill: f32,
    /// World position of sample (0, 0) at height 0 (default zero); heights are the
    /// file's elevations minus `origin.y`.
    pub origin: DVec3,
}

impl Default for TiffSourceOptions {
    fn default() -> Self {
        Self {
            spacing: None,
            height_scale: None,
            nodata: None,
            fill: 0.0,
            origin: DVec3::ZERO,
        }
    }
}

/// One level's IFD: where its tiles are and how they are coded.
#[derive(Clone, Debug)]
struct Image {
    offsets: Vec<u64>,
    counts: Vec<u64>,
    compression: u16,
    predictor: u16,
    sample: SampleType,
}

/// A tiled GeoTIFF read tile by tile. See the module docs.
pub struct TiffSource {
    tiff: TiffFile,
    info: SourceInfo,
    images: Vec<Image>,
    nodata: NoData,
    nodata_value: Option<f64>,
    height_scale: f64,
    fill: f32,
    origin_y: f64,
    warnings: Vec<String>,
}

/// Supported compressions by TIFF code, with their names.
fn compression_name(c: u16) -> Option<&'static str> {
    Some(match c {
        1 => "none",
        5 => "lzw",
        8 | 32946 => "deflate",
        32773 => "packbits",
        COMPRESSION_ZSTD => "zstd",
        _ => return None,
    })
}

impl TiffSource {
    /// Open `path` and read its structure (IFDs, tile tables); no tile is read yet.
    pub fn open(path: impl AsRef<Path>, opts: &TiffSourceOptions) -> Result<Self, StreamError> {
        let path = path.as_ref();
        let tiff = TiffFile::open(path)?;
        let fmt = |m: String| StreamError::Format {
            path: path.to_path_buf(),
            message: m,
        };
        let mut warnings = Vec::new();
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
        if !tiff.has(main, 322) || !tiff.has(main, 323) {
            return Err(fmt(
                "not tiled (strips): streaming reads tiled GeoTIFFs; convert it with \
                 `terrane generate --heightmap IN --out OUT.tif` or `gdal_translate -of COG`"
                    .into(),
            ));
        }
        let tw = tiff.int(main, 322)?.unwrap_or(0);
        let th = tiff.int(main, 323)?.unwrap_or(0);
        if !(1..=8192).contains(&tw) || !(1..=8192).contains(&th) {
            return Err(fmt(format!(
                "tiles of {tw}×{th} samples (expected 1 to 8192 per side)"
            )));
        }
        if tiff.has(main, 34264) {
            return Err(fmt(
                "a ModelTransformation (rotated or sheared raster) is not streamed; \
                 warp it north-up first (gdalwarp)"
                    .into(),
            ));
        }
        let image = |i: usize, iw: u64, ih: u64| -> Result<Image, StreamError> {
            let spp = tiff.int(i, 277)?.unwrap_or(1);
            let planar = tiff.int(i, 284)?.unwrap_or(1);
            if spp != 1 && planar != 2 {
                return Err(fmt(format!(
                    "{spp} bands interleaved in one tile: extract the elevation band first \
                     (gdal_translate -b 1)"
                )));
            }
            let bits = tiff.ints(i, 258)?.unwrap_or_else(|| vec![1]);
            let format = tiff.ints(i, 339)?.unwrap_or_else(|| vec![1]);
            let (b0, f0) = (bits[0], format[0]);
            let sample = u8::try_from(b0)
                .ok()
                .and_then(|b| SampleType::new(f0 as u16, b))
                .ok_or_else(|| {
                    fmt(format!(
                        "samples of {b0} bits in format {f0} (1 unsigned, 2 signed, 3 float)"
                    ))
                })?;
            let compression = tiff.int(i, 259)?.unwrap_or(1) as u16;
            if compression_name(compression).is_none() {
                return Err(fmt(format!(
                    "compression {compression} is not supported for streaming (none, LZW, \
                     Deflate, PackBits, ZSTD are); rewrite it with gdal_translate -co COMPRESS=DEFLATE"
                )));
            }
            let predictor = tiff.int(i, 317)?.unwrap_or(1) as u16;
            if !(1..=3).contains(&predictor) {
                return Err(fmt(format!("predictor {predictor} (supported: 1, 2, 3)")));
            }
            if tiff.int(i, 322)? != Some(tw) || tiff.int(i, 323)? != Some(th) {
                return Err(fmt(format!(
                    "an overview with tiles other than the full resolution's {tw}×{th}"
                )));
            }
            let n = iw.div_ceil(tw) * ih.div_ceil(th);
            let offsets = tiff.ints(i, 324)?.unwrap_or_default();
            let counts = tiff.ints(i, 325)?.unwrap_or_default();
            // Planar-separate bands: band 1's tiles come first.
            if (offsets.len() as u64) < n || (counts.len() as u64) < n {
                return Err(fmt(format!(
                    "a {iw}×{ih} image in {tw}×{th} tiles needs {n} tile offsets and byte counts; the file has {} and {}",
                    offsets.len(),
                    counts.len()
                )));
            }
            Ok(Image {
                offsets: offsets[..n as usize].to_vec(),
                counts: counts[..n as usize].to_vec(),
                compression,
                predictor,
                sample,
            })
        };
        let mut images = vec![image(main, w, h)?];
        let mut levels = vec![level_info(w as u32, h as u32, tw as u32, th as u32)];
        overviews.sort_by(|a, b| b.1.cmp(&a.1).then(b.2.cmp(&a.2)));
        for &(i, ow, oh) in &overviews {
            let prev: LevelInfo = *levels.last().unwrap();
            if prev.width == 1 && prev.depth == 1 {
                break;
            }
            if ow != prev.width.div_ceil(2) as u64 || oh != prev.depth.div_ceil(2) as u64 {
                warnings.push(format!(
                    "overview {ow}×{oh} does not halve {}×{}: it and the smaller ones are not used",
                    prev.width, prev.depth
                ));
                break;
            }
            match image(i, ow, oh) {
                Ok(img) => {
                    images.push(img);
                    levels.push(level_info(ow as u32, oh as u32, tw as u32, th as u32));
                }
                Err(e) => {
                    warnings.push(format!("overview {ow}×{oh} not used: {e}"));
                    break;
                }
            }
        }

        // Georeferencing: pixel size and units.
        let keys: Vec<(u64, u64)> = match tiff.ints(main, 34735)? {
            Some(d) if d.len() >= 4 => d[4..]
                .chunks_exact(4)
                .take(d[3] as usize)
                .filter(|e| e[1] == 0 && e[2] == 1)
                .map(|e| (e[0], e[3]))
                .collect(),
            _ => Vec::new(),
        };
        let key = |k: u64| keys.iter().find(|e| e.0 == k).map(|e| e.1);
        let scale = tiff.doubles(main, 33550)?;
        let tie = tiff.doubles(main, 33922)?;
        let spacing = match (opts.spacing, &scale) {
            (Some(s), _) => s,
            (None, Some(sc)) if sc.len() >= 2 && sc[0] > 0.0 && sc[0].is_finite() => {
                let (sx, sy) = (sc[0], sc[1]);
                let (mx, my) = if key(1024) == Some(2) {
                    // Geographic: degrees to metres at the centre latitude.
                    let lat0 = tie.as_ref().filter(|t| t.len() >= 6).map_or(0.0, |t| t[4]);
                    let lat = (lat0 - sy * h as f64 / 2.0).clamp(-89.0, 89.0).to_radians();
                    warnings.push(format!(
                        "geographic CRS: pixels of {sx}° × {sy}° taken as metres at latitude {:.3}°",
                        lat.to_degrees()
                    ));
                    (sx * 111_319.49 * lat.cos(), sy * 110_574.0)
                } else {
                    let u = key(3076).and_then(|c| unit_metres(c as u16)).unwrap_or(1.0);
                    (sx * u, sy * u)
                };
                if (mx - my).abs() > 1e-3 * mx {
                    warnings.push(format!(
                        "pixels are {mx:.4} × {my:.4} m: streamed with square {mx:.4} m spacing (rows not resampled)"
                    ));
                }
                mx as f32
            }
            _ => {
                warnings.push("no pixel size in the file: spacing 1 m".into());
                1.0
            }
        };
        if !(spacing.is_finite() && spacing > 0.0) {
            return Err(StreamError::InvalidParameter(format!(
                "spacing {spacing} m (must be finite and > 0)"
            )));
        }
        let height_scale = match opts.height_scale {
            Some(s) if s.is_finite() && s != 0.0 => s as f64,
            Some(s) => {
                return Err(StreamError::InvalidParameter(format!(
                    "height scale {s} (must be finite and non-zero)"
                )))
            }
            None => key(4099).and_then(|c| unit_metres(c as u16)).unwrap_or(1.0),
        };
        let nodata_value = match opts.nodata {
            Some(v) => Some(v),
            None => match tiff.ascii(main, 42113)? {
                Some(s) => s.trim().parse::<f64>().ok(),
                None => None,
            },
        };
        let info = SourceInfo {
            width: w as u32,
            depth: h as u32,
            tile_width: tw as u32,
            tile_height: th as u32,
            spacing,
            origin: opts.origin,
            levels,
        };
        Ok(Self {
            nodata: NoData::new(nodata_value, images[0].sample),
            nodata_value,
            tiff,
            info,
            images,
            height_scale,
            fill: opts.fill,
            origin_y: opts.origin.y,
            warnings,
        })
    }

    /// Remarks from opening the file (unit conversions, overviews not used).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The NoData value in use, if any.
    pub fn nodata_value(&self) -> Option<f64> {
        self.nodata_value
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

    /// Stored byte range `(offset, length)` of a tile (`None`: sparse).
    pub fn tile_range(&self, key: TileKey) -> Result<Option<(u64, u64)>, StreamError> {
        let l = self.info.check(key)?;
        let img = &self.images[key.level as usize];
        let i = key.tz as usize * l.tiles_x as usize + key.tx as usize;
        let (off, len) = (img.offsets[i], img.counts[i]);
        Ok((off != 0 && len != 0).then_some((off, len)))
    }

    fn decode(&self, key: TileKey, raw: &[u8], out: &mut [f32]) -> Result<u32, String> {
        let img = &self.images[key.level as usize];
        let (tw, th) = (
            self.info.tile_width as usize,
            self.info.tile_height as usize,
        );
        let bps = img.sample.bytes();
        let need = tw * th * bps;
        let mut data = match img.compression {
            1 => raw.to_vec(),
            8 | 32946 => {
                let mut v = Vec::with_capacity(need);
                flate2::read::ZlibDecoder::new(raw)
                    .take(need as u64)
                    .read_to_end(&mut v)
                    .map_err(|e| format!("Deflate: {e}"))?;
                v
            }
            5 => {
                let mut d = weezl::decode::Decoder::with_tiff_size_switch(weezl::BitOrder::Msb, 8);
                let mut v = Vec::with_capacity(need);
                let r = d.into_vec(&mut v).decode(raw);
                // LZW streams may end without an end code; what decoded is kept.
                if let Err(e) = r.status {
                    if v.len() < need {
                        return Err(format!("LZW: {e}"));
                    }
                }
                v.truncate(need);
                v
            }
            32773 => packbits(raw, need)?,
            COMPRESSION_ZSTD => zstd_block(raw, need)?,
            c => return Err(format!("compression {c}")),
        };
        if data.len() < need {
            return Err(format!(
                "decoded to {} bytes; a {tw}×{th} tile of {bps}-byte samples needs {need}",
                data.len()
            ));
        }
        data.truncate(need);
        undo_predictor(&mut data, img.predictor, tw, img.sample, self.tiff.little)?;
        let values = samples_from_bytes(&data, img.sample, self.tiff.little, img.predictor == 3);
        let mut nodata = 0;
        for (o, v) in out.iter_mut().zip(values) {
            if self.nodata.is_missing(v) || !v.is_finite() {
                *o = self.fill;
                nodata += 1;
            } else {
                *o = (v * self.height_scale - self.origin_y) as f32;
            }
        }
        Ok(nodata)
    }
}

/// Decode PackBits (TIFF compression 32773), at most `need` bytes.
fn packbits(raw: &[u8], need: usize) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(need);
    let mut i = 0;
    while i < raw.len() && out.len() < need {
        let n = raw[i] as i8;
        i += 1;
        if n >= 0 {
            let k = n as usize + 1;
            let lit = raw
                .get(i..i + k)
                .ok_or("PackBits: a literal run past the end")?;
            out.extend_from_slice(lit);
            i += k;
        } else if n != -128 {
            let b = *raw.get(i).ok_or("PackBits: a repeat past the end")?;
            out.extend(std::iter::repeat_n(b, 1 + (-(n as i32)) as usize));
            i += 1;
        }
    }
    out.truncate(need);
    Ok(out)
}

impl HeightSource for TiffSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn read_tile(&self, key: TileKey, out: &mut [f32]) -> Result<TileRead, StreamError> {
        let r = self.info.tile_rect(key, out)?;
        let tile_err = |message: String| StreamError::Tile {
            path: self.tiff.path.clone(),
            level: key.level,
            tx: key.tx,
            tz: key.tz,
            message,
        };
        let Some((off, len)) = self.tile_range(key)? else {
            out.fill(self.fill);
            return Ok(TileRead {
                nodata: out.len() as u32,
                sparse: true,
            });
        };
        let img = &self.images[key.level as usize];
        let raw_max = out.len() as u64 * img.sample.bytes() as u64;
        // A stored tile far larger than its samples could ever need is corrupt.
        if len > raw_max.saturating_mul(2) + (1 << 20) {
            return Err(tile_err(format!(
                "{len} stored bytes for a tile of at most {raw_max}"
            )));
        }
        let raw = self
            .tiff
            .bytes_at(off, len)
            .map_err(|e| tile_err(e.to_string()))?;
        let nodata = self.decode(key, &raw, out).map_err(tile_err)?;
        pad_edges(out, r.tw, r.th, r.w, r.h);
        Ok(TileRead {
            nodata,
            sparse: false,
        })
    }
}
