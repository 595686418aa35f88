//! The one GeoTIFF reader, [`TiffSource`], and how it reads: decoding its chunks and
//! placing them in a region of a terrain level in terrain orientation (flipped and
//! resampled as the file needs), the one path of a whole-file load
//! ([`TiffSource::read_region`]) and of streaming ([`HeightSource::read_tile`]).
//! Opening a file (its structure, georeferencing and orientation, and what the module
//! docs there say it reads) is `tiff_source.rs`.

use super::georef::{GeoCrs, GeoRef};
use super::source::pad_edges;
use super::tiff_decode::NoData;
use super::tiff_decode::{decompress, samples_from_bytes, undo_predictor, SampleType};
use super::tiff_ifd::TiffFile;
use super::{HeightSource, SourceInfo, StreamError, TileKey, TileRead};
use crate::heightfield::push_pull::TopPyramid;
use crate::heightfield::Fill;
use rayon::prelude::*;
use std::sync::Arc;

/// What reading a GeoTIFF found (the same for a whole-file load and for streaming).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct GeoTiffReport {
    /// Sample type read, e.g. `"geotiff-i16"`, `"geotiff-f32"`.
    pub format: String,
    /// `"strips"` or `"tiles"`.
    pub layout: String,
    /// Compression, e.g. `"none"`, `"lzw"`, `"deflate"`, `"packbits"`, `"zstd"`.
    pub compression: String,
    /// Raster size in the file, samples.
    pub width: u32,
    /// Raster rows in the file (before any resampling).
    pub depth: u32,
    /// Pixel size in map units (x, y) from the tags, if present.
    pub pixel_size: Option<[f64; 2]>,
    /// Spacing used, metres.
    pub spacing: f32,
    /// Metres per stored unit used.
    pub height_scale: f32,
    /// Map coordinates (easting, northing or longitude, latitude) of the centre of
    /// terrain sample (0, 0), if the file is georeferenced.
    pub geo_origin: Option<[f64; 2]>,
    /// CRS keys, if the file has a GeoKey directory.
    pub crs: Option<GeoCrs>,
    /// The NoData value used, if any.
    pub nodata_value: Option<f64>,
    /// Samples that were NoData (or NaN) and got filled (whole-file loads).
    pub nodata_filled: u64,
    /// Rows were flipped: the file stores the southern edge first.
    pub rows_flipped: bool,
    /// Columns were mirrored: the file stores the eastern edge first.
    pub columns_flipped: bool,
    /// Terrain rows after resampling non-square pixels (`None`: not resampled).
    pub resampled_depth: Option<u32>,
    /// Strips or tiles of level 0 absent from the file (sparse), read as NoData.
    pub sparse_chunks: u64,
    /// Non-fatal remarks.
    pub warnings: Vec<String>,
}

/// A GeoTIFF read tile by tile or whole. See the module docs.
pub struct TiffSource {
    pub(super) tiff: TiffFile,
    pub(super) info: SourceInfo,
    pub(super) images: Vec<Image>,
    pub(super) orient: Orient,
    pub(super) nodata: NoData,
    pub(super) height_scale: f64,
    pub(super) fill: Fill,
    /// The push–pull fill's kept levels, built on the first tile with missing samples
    /// when `fill` is [`Fill::Nearest`] (`Err`: the message of why it could not be).
    pub(super) fill_kept_samples: u64,
    pub(super) pyramid: std::sync::OnceLock<Result<Arc<TopPyramid>, String>>,
    pub(super) origin_y: f64,
    pub(super) geo: Option<GeoRef>,
    pub(super) report: GeoTiffReport,
}

/// One level's IFD: where its chunks are and how they are coded.
pub(super) struct Image {
    /// Raster size in the file.
    pub(super) width: u32,
    pub(super) height: u32,
    /// Whether chunks are tiles (else strips).
    pub(super) tiled: bool,
    /// Chunk size: tile width × height, or raster width × rows per strip.
    pub(super) bw: u32,
    pub(super) bh: u32,
    /// Chunks per chunk row.
    pub(super) across: u32,
    pub(super) offsets: Vec<u64>,
    pub(super) counts: Vec<u64>,
    pub(super) compression: u16,
    pub(super) predictor: u16,
    pub(super) sample: SampleType,
}

impl Image {
    /// Chunk `i`'s first pixel and data extent (cropped to the raster).
    pub(super) fn rect(&self, i: u32) -> (u32, u32, u32, u32) {
        let (x, y) = ((i % self.across) * self.bw, (i / self.across) * self.bh);
        (
            x,
            y,
            self.bw.min(self.width - x),
            self.bh.min(self.height - y),
        )
    }

    pub(super) fn describe(&self, i: u32) -> String {
        let (x, y, w, h) = self.rect(i);
        format!(
            "{} {i} of {} (pixels x {}..{}, y {}..{})",
            if self.tiled { "tile" } else { "strip" },
            self.offsets.len(),
            x,
            x + w,
            y,
            y + h
        )
    }

    pub(super) fn is_sparse(&self, i: u32) -> bool {
        self.offsets[i as usize] == 0 || self.counts[i as usize] == 0
    }
}

/// How terrain samples map to the file's stored ones.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Orient {
    pub(super) flip_rows: bool,
    pub(super) flip_cols: bool,
    /// Terrain rows per file row (1: not resampled).
    pub(super) ratio: f64,
}

/// What a [`TiffSource::read_region`] found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct RegionRead {
    /// Samples of the region that are NoData (NaN in the output).
    pub missing: u64,
    /// Whether every chunk the region reads is sparse.
    pub all_sparse: bool,
}

impl TiffSource {
    /// Decode chunk `i` of `level` as heights (NaN where NoData); `None`: sparse.
    fn decode_chunk(&self, level: usize, i: u32) -> Result<Option<Vec<f32>>, String> {
        let img = &self.images[level];
        if img.is_sparse(i) {
            return Ok(None);
        }
        let at = |m: String| format!("{}: {m}", img.describe(i));
        let (off, len) = (img.offsets[i as usize], img.counts[i as usize]);
        let (_, _, _, rows) = img.rect(i);
        let stride = img.bw as usize;
        let bps = img.sample.bytes();
        let block_rows = if img.tiled { img.bh } else { rows } as usize;
        let max = stride * block_rows * bps;
        // A stored chunk far larger than its samples could ever need is corrupt.
        if len > (max as u64).saturating_mul(2) + (1 << 20) {
            return Err(at(format!(
                "{len} stored bytes for a chunk of at most {max}"
            )));
        }
        let raw = self.tiff.bytes_at(off, len).map_err(|e| match e {
            StreamError::Format { message, .. } => at(message),
            e => at(e.to_string()),
        })?;
        let mut data = decompress(&raw, img.compression, max).map_err(&at)?;
        // The last strip may hold fewer rows than rows-per-strip; a tile holds at least
        // the rows that lie inside the raster.
        let need = stride * rows as usize * bps;
        if data.len() < need {
            return Err(at(format!(
                "decoded to {} bytes; its {}×{} samples need {need}",
                data.len(),
                stride,
                rows
            )));
        }
        let got_rows = (data.len() / (stride * bps)).min(block_rows);
        data.truncate(got_rows * stride * bps);
        undo_predictor(
            &mut data,
            img.predictor,
            stride,
            img.sample,
            self.tiff.little,
        )
        .map_err(&at)?;
        let values = samples_from_bytes(&data, img.sample, self.tiff.little, img.predictor == 3);
        let (scale, oy) = (self.height_scale, self.origin_y);
        Ok(Some(
            values
                .into_iter()
                .map(|v| {
                    if self.nodata.is_missing(v) {
                        return f32::NAN;
                    }
                    let m = (v * scale - oy) as f32;
                    if m.is_finite() {
                        m
                    } else {
                        f32::NAN
                    }
                })
                .collect(),
        ))
    }

    /// Read the stored samples of `level` in columns `c0..c1`, rows `r0..r1` (file
    /// order), handing each run of one row to `put(row, first column, heights)`.
    /// Chunks are decoded in parallel, a band of them at a time. Returns whether every
    /// chunk was sparse.
    fn read_stored(
        &self,
        level: usize,
        (c0, c1): (u32, u32),
        (r0, r1): (u32, u32),
        mut put: impl FnMut(u32, u32, &[f32]),
    ) -> Result<bool, String> {
        let img = &self.images[level];
        let (cx0, cx1) = (c0 / img.bw, (c1 - 1) / img.bw);
        let (cy0, cy1) = (r0 / img.bh, (r1 - 1) / img.bh);
        let per_row = (cx1 - cx0 + 1) as usize;
        let band = (16 / per_row).max(1) as u32;
        let nan = vec![f32::NAN; img.bw as usize];
        let mut all_sparse = true;
        let mut cy = cy0;
        // Reading much of a large file (a whole-file load) is long work.
        let samples = (c1 - c0) as u64 * (r1 - r0) as u64;
        let task = (samples >= 1 << 24).then(|| {
            crate::progress::Task::new(
                format!("reading {} (rows)", self.tiff.path.display()),
                (r1 - r0) as u64,
            )
        });
        while cy <= cy1 {
            let cy_end = (cy + band - 1).min(cy1);
            let idx: Vec<u32> = (cy..=cy_end)
                .flat_map(|y| (cx0..=cx1).map(move |x| y * img.across + x))
                .collect();
            let decoded: Vec<Result<Option<Vec<f32>>, String>> = if idx.len() > 2 {
                idx.par_iter()
                    .map(|&i| self.decode_chunk(level, i))
                    .collect()
            } else {
                idx.iter().map(|&i| self.decode_chunk(level, i)).collect()
            };
            for (&i, d) in idx.iter().zip(decoded) {
                let d = d?;
                all_sparse &= d.is_none();
                let (x, y, w, h) = img.rect(i);
                let (a, b) = (x.max(c0), (x + w).min(c1));
                for row in y.max(r0)..(y + h).min(r1) {
                    let run = match &d {
                        Some(v) => {
                            &v[(row - y) as usize * img.bw as usize + (a - x) as usize..]
                                [..(b - a) as usize]
                        }
                        None => &nan[..(b - a) as usize],
                    };
                    put(row, a, run);
                }
            }
            if let Some(t) = &task {
                let rows = ((cy_end + 1) * img.bh).min(r1) - (cy * img.bh).max(r0);
                t.add(rows as u64);
            }
            cy = cy_end + 1;
        }
        Ok(all_sparse)
    }

    /// Read the `w × h` samples of terrain level `level` from `(x0, z0)` into `out`
    /// (rows of `stride` samples), in terrain orientation (flipped and resampled as the
    /// module docs say), NoData as NaN. Errors name the file, the level and the chunk.
    pub(crate) fn read_region(
        &self,
        level: u32,
        (x0, z0): (u32, u32),
        (w, h): (u32, u32),
        out: &mut [f32],
        stride: usize,
    ) -> Result<RegionRead, StreamError> {
        let err = |message: String| StreamError::Format {
            path: self.tiff.path.clone(),
            message: format!("level {level}: {message}"),
        };
        let l = *self
            .info
            .levels
            .get(level as usize)
            .ok_or_else(|| err(format!("no such level ({})", self.info.levels.len())))?;
        if w == 0
            || h == 0
            || x0 + w > l.width
            || z0 + h > l.depth
            || out.len() < (h as usize - 1) * stride + w as usize
        {
            return Err(StreamError::InvalidRequest(format!(
                "a {w}×{h} region at ({x0}, {z0}) of a {}×{} level into {} samples of stride {stride}",
                l.width,
                l.depth,
                out.len()
            )));
        }
        let img = &self.images[level as usize];
        let (iw, ih) = (img.width, img.height);
        let o = self.orient;
        let cols = if o.flip_cols {
            (iw - x0 - w, iw - x0)
        } else {
            (x0, x0 + w)
        };
        // Terrain column of stored column `c`, relative to x0.
        let col = |c: u32| (if o.flip_cols { iw - 1 - c } else { c } - x0) as usize;
        let all_sparse = if o.ratio == 1.0 {
            let rows = if o.flip_rows {
                (ih - z0 - h, ih - z0)
            } else {
                (z0, z0 + h)
            };
            self.read_stored(level as usize, cols, rows, |r, c, v| {
                let z = if o.flip_rows { ih - 1 - r } else { r } - z0;
                let base = z as usize * stride;
                if o.flip_cols {
                    for (k, &s) in v.iter().enumerate() {
                        out[base + col(c + k as u32)] = s;
                    }
                } else {
                    out[base + col(c)..][..v.len()].copy_from_slice(v);
                }
            })
            .map_err(err)?
        } else {
            // Terrain row z lies at north-up file row z / ratio, between rows r0(z) and
            // r0(z) + 1.
            let at = |z: u32| -> (u32, f32) {
                let fz = (z as f64 / o.ratio).min(ih as f64 - 1.0);
                let r = (fz.floor() as u32).min(ih.saturating_sub(2));
                (r, (fz - r as f64) as f32)
            };
            let n_lo = at(z0).0;
            let n_hi = (at(z0 + h - 1).0 + 1).min(ih - 1);
            let n_rows = (n_hi - n_lo + 1) as usize;
            let mut tmp = vec![f32::NAN; n_rows * w as usize];
            let rows = if o.flip_rows {
                (ih - 1 - n_hi, ih - n_lo)
            } else {
                (n_lo, n_hi + 1)
            };
            let sparse = self
                .read_stored(level as usize, cols, rows, |r, c, v| {
                    let n = if o.flip_rows { ih - 1 - r } else { r } - n_lo;
                    let base = n as usize * w as usize;
                    for (k, &s) in v.iter().enumerate() {
                        tmp[base + col(c + k as u32)] = s;
                    }
                })
                .map_err(err)?;
            for z in 0..h {
                let (r, t) = at(z0 + z);
                let a = &tmp[(r - n_lo) as usize * w as usize..][..w as usize];
                let b = if r < n_hi {
                    &tmp[(r + 1 - n_lo) as usize * w as usize..][..w as usize]
                } else {
                    a
                };
                let dst = &mut out[z as usize * stride..][..w as usize];
                for ((d, &a), &b) in dst.iter_mut().zip(a).zip(b) {
                    *d = if t == 0.0 { a } else { a + (b - a) * t };
                }
            }
            sparse
        };
        let missing = (0..h as usize)
            .map(|z| {
                out[z * stride..][..w as usize]
                    .iter()
                    .filter(|v| v.is_nan())
                    .count() as u64
            })
            .sum();
        Ok(RegionRead {
            missing,
            all_sparse,
        })
    }
}

impl TiffSource {
    /// Fill the NaNs of `out`'s `w × h` samples of `key`'s level at `(x0, z0)` as the
    /// options say: a constant, or the push–pull fill (exact on level 0, the same
    /// heights as a whole load's; an estimate from the kept levels on overviews).
    fn fill_tile(
        &self,
        key: TileKey,
        (x0, z0): (u32, u32),
        (w, h): (usize, usize),
        out: &mut [f32],
        stride: usize,
    ) -> Result<(), StreamError> {
        let tile_err = |message: String| StreamError::Tile {
            path: self.tiff.path.clone(),
            level: key.level,
            tx: key.tx,
            tz: key.tz,
            message,
        };
        let v = match self.fill {
            Fill::Value(v) => v,
            Fill::Nearest => {
                let top = self.pyramid().map_err(tile_err)?;
                if key.level == 0 {
                    let rect = [x0, z0, x0 + w as u32 - 1, z0 + h as u32 - 1];
                    return top
                        .fill_rect(rect, out, stride, |a, c, ww, dd| {
                            let mut buf = vec![0f32; ww as usize * dd as usize];
                            self.read_region(0, (a, c), (ww, dd), &mut buf, ww as usize)?;
                            Ok(buf)
                        })
                        .map_err(|e: StreamError| tile_err(format!("filling NoData: {e}")));
                }
                let s = 1u32 << key.level;
                for (j, row) in out.chunks_exact_mut(stride).take(h).enumerate() {
                    for (i, o) in row[..w].iter_mut().enumerate() {
                        if o.is_nan() {
                            *o = top.estimate(key.level, (x0 + i as u32) * s, (z0 + j as u32) * s);
                        }
                    }
                }
                return Ok(());
            }
        };
        for row in out.chunks_exact_mut(stride).take(h) {
            for o in &mut row[..w] {
                if o.is_nan() {
                    *o = v;
                }
            }
        }
        Ok(())
    }

    /// The push–pull fill's kept levels: built once, in one pass over level 0.
    fn pyramid(&self) -> Result<Arc<TopPyramid>, String> {
        self.pyramid
            .get_or_init(|| {
                let (w, d) = (self.info.width, self.info.depth);
                let k = TopPyramid::level_for(w, d, self.fill_kept_samples);
                let task = crate::progress::Task::new(
                    format!("filling NoData of {} (rows)", self.tiff.path.display()),
                    d as u64,
                );
                let built = TopPyramid::build(w, d, k, |z0, z1, buf| {
                    buf.resize(w as usize * (z1 - z0) as usize, 0.0);
                    self.read_region(0, (0, z0), (w, z1 - z0), buf, w as usize)?;
                    task.add((z1 - z0) as u64);
                    Ok::<_, StreamError>(())
                });
                drop(task);
                match built {
                    Ok(Some(t)) => Ok(Arc::new(t)),
                    Ok(None) => Err("every sample is NoData: nothing to fill from".into()),
                    Err(e) => Err(format!("filling NoData: {e}")),
                }
            })
            .clone()
    }
}

impl HeightSource for TiffSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn read_tile(&self, key: TileKey, out: &mut [f32]) -> Result<TileRead, StreamError> {
        let r = self.info.tile_rect(key, out)?;
        let read = self
            .read_region(
                key.level,
                (r.x0 as u32, r.z0 as u32),
                (r.w as u32, r.h as u32),
                out,
                r.tw,
            )
            .map_err(|e| StreamError::Tile {
                path: self.tiff.path.clone(),
                level: key.level,
                tx: key.tx,
                tz: key.tz,
                message: match e {
                    StreamError::Format { message, .. } => message,
                    e => e.to_string(),
                },
            })?;
        if read.missing > 0 {
            self.fill_tile(key, (r.x0 as u32, r.z0 as u32), (r.w, r.h), out, r.tw)?;
        }
        pad_edges(out, r.tw, r.th, r.w, r.h);
        Ok(TileRead {
            nodata: read.missing as u32,
            sparse: read.all_sparse,
        })
    }
}
