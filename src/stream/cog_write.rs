//! Writing any [`HeightSource`] as a tiled GeoTIFF with internal overviews, in the
//! layout GDAL's COG driver writes (`gdal_translate -of COG`), one tile row at a time.
//!
//! Layout: the TIFF header, GDAL's structural-metadata block
//! (`LAYOUT=IFDS_BEFORE_DATA`, `BLOCK_ORDER=ROW_MAJOR`), then every IFD (full
//! resolution first, then the overviews from largest to smallest, `NewSubfileType` =
//! 1), then the tile data from the smallest overview up to full resolution, each level
//! row-major, each tile with GDAL's leader (its byte count) and trailer (its last 4
//! bytes repeated). Samples are f32 metres (`height + origin.y`), little-endian; BigTIFF when
//! the file could pass 4 GiB. This is the one GeoTIFF writer: `Heightfield::save` to
//! `.tif`, the viewer's saves, `import` and `generate` all write through it, so every
//! `.tif` Terrane writes streams back.
//!
//! Georeferencing: the full-resolution IFD carries the source's [`GeoRef`]
//! ([`SourceInfo::geo`]): its GeoKey directory with the double and ASCII parameters
//! (the CRS, verbatim; vertical units set to metres, which is what is written), its
//! raster type, the grid's origin and pixel size in map units, and the NoData tag. A
//! source without one is written on a local metre grid ([`GeoRef::local`]: sample (0, 0)
//! at easting `origin.x`, northing `−origin.z`, PixelIsPoint).
//!
//! Memory: one row of tiles (plus their encoded bytes) at a time, whatever the raster's
//! size; the file is written to a temporary name and renamed when complete, so a
//! failed or interrupted write never leaves a half-written file under `path`.

use super::source::pad_edges;
use super::tiff_ifd::{encode_ifd, Value};
use super::{GeoRef, HeightSource, RowReader, SourceInfo, StreamError, TileKey};
use crate::heightfield::write_atomic_with;
use rayon::prelude::*;
use std::io::{Seek, SeekFrom, Write};
use std::path::Path;

/// Tile compression of [`write_cog`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CogCompression {
    /// Uncompressed tiles (default): the fastest to write and read, every tile the same
    /// size on disk.
    #[default]
    None,
    /// Deflate (zlib) with the floating-point predictor (3), as
    /// `gdal_translate -co COMPRESS=DEFLATE -co PREDICTOR=3` writes.
    Deflate,
}

impl CogCompression {
    /// Parse `none` or `deflate`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "none" => Some(Self::None),
            "deflate" => Some(Self::Deflate),
            _ => None,
        }
    }

    /// TIFF compression code.
    fn code(self) -> u16 {
        match self {
            Self::None => 1,
            Self::Deflate => 8,
        }
    }
}

/// Options of [`write_cog`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CogOptions {
    /// Tile compression (default none).
    pub compression: CogCompression,
    /// Write a BigTIFF (64-bit offsets) even when the file would fit a classic TIFF
    /// (default false: BigTIFF only when the file could pass 4 GiB, as GDAL's
    /// `BIGTIFF=IF_SAFER` does).
    pub bigtiff: bool,
}

/// What [`write_cog`] wrote.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct CogReport {
    /// Full-resolution samples along X.
    pub width: u32,
    /// Full-resolution samples along Z.
    pub depth: u32,
    /// Levels written (full resolution + overviews).
    pub levels: u32,
    /// Tiles written over all levels.
    pub tiles: u64,
    /// Size of the file, bytes.
    pub file_bytes: u64,
    /// Whether the file is a BigTIFF (64-bit offsets).
    pub bigtiff: bool,
    /// Level-0 elevations beyond ±[`PLAUSIBLE_HEIGHT_M`](super::PLAUSIBLE_HEIGHT_M)
    /// ([`convert_cog`] counts them, as a whole load does; 0 from the other writers).
    pub implausible_samples: u64,
}

/// GDAL's structural metadata: the COG layout this writer follows.
/// `BLOCK_LEADER`: each tile is preceded by its byte count (u32); `BLOCK_TRAILER`: its
/// last 4 bytes follow it again (GDAL's reader uses both to check a tile is whole).
const GHOST: &str = "LAYOUT=IFDS_BEFORE_DATA\nBLOCK_ORDER=ROW_MAJOR\nBLOCK_LEADER=SIZE_AS_UINT4\nBLOCK_TRAILER=LAST_4_BYTES_REPEATED\nKNOWN_INCOMPATIBLE_EDITION=NO\n";

/// The ghost block as GDAL writes it: a size line, then the metadata.
fn ghost_block() -> Vec<u8> {
    let mut g = format!("GDAL_STRUCTURAL_METADATA_SIZE={:06} bytes\n", GHOST.len()).into_bytes();
    g.extend(GHOST.as_bytes());
    g
}

/// The IFD entries of level `level` with its tile offsets and byte counts.
fn entries(
    info: &SourceInfo,
    level: usize,
    offsets: &[u64],
    counts: &[u64],
    big: bool,
    compression: CogCompression,
) -> Vec<(u16, Value)> {
    let l = info.levels[level];
    let arr = |v: &[u64]| {
        if big {
            Value::Long8(v.to_vec())
        } else {
            Value::Long(v.iter().map(|&x| x as u32).collect())
        }
    };
    let mut e = vec![
        (254, Value::Long(vec![u32::from(level > 0)])),
        (256, Value::Long(vec![l.width])),
        (257, Value::Long(vec![l.depth])),
        (258, Value::Short(vec![32])),
        (259, Value::Short(vec![compression.code()])),
        (262, Value::Short(vec![1])),
        (277, Value::Short(vec![1])),
        (284, Value::Short(vec![1])),
        (322, Value::Long(vec![info.tile_width])),
        (323, Value::Long(vec![info.tile_height])),
        (324, arr(offsets)),
        (325, arr(counts)),
        (339, Value::Short(vec![3])),
    ];
    if compression == CogCompression::Deflate {
        e.push((317, Value::Short(vec![3])));
    }
    if level == 0 {
        match &info.geo {
            Some(g) => e.extend(g.tiff_entries()),
            None => e.extend(GeoRef::local(info.spacing, info.origin).tiff_entries()),
        }
    }
    e
}

/// Encode one tile of f32 samples (little-endian; Deflate with predictor 3).
fn encode_tile(samples: &[f32], tw: usize, compression: CogCompression) -> Vec<u8> {
    match compression {
        CogCompression::None => samples.iter().flat_map(|v| v.to_le_bytes()).collect(),
        CogCompression::Deflate => {
            // Predictor 3: per row, the samples' bytes as planes (most significant
            // byte first), then byte differencing along the row.
            let mut buf = vec![0u8; samples.len() * 4];
            for (row, out) in samples.chunks_exact(tw).zip(buf.chunks_exact_mut(tw * 4)) {
                for (s, v) in row.iter().enumerate() {
                    for (b, byte) in v.to_be_bytes().iter().enumerate() {
                        out[b * tw + s] = *byte;
                    }
                }
                for i in (1..out.len()).rev() {
                    out[i] = out[i].wrapping_sub(out[i - 1]);
                }
            }
            let mut z = flate2::write::ZlibEncoder::new(
                Vec::with_capacity(buf.len() / 2),
                flate2::Compression::new(6),
            );
            z.write_all(&buf).expect("writing to a Vec cannot fail");
            z.finish().expect("writing to a Vec cannot fail")
        }
    }
}

/// Where the header, the IFDs and the data go.
struct Layout {
    big: bool,
    first_ifd: u64,
    ifd_at: Vec<u64>,
    data_start: u64,
    ntiles: Vec<u64>,
}

impl Layout {
    fn new(info: &SourceInfo, compression: CogCompression, bigtiff: bool) -> Self {
        let tile_bytes = info.tile_samples() as u64 * 4;
        let ntiles: Vec<u64> = info
            .levels
            .iter()
            .map(|l| l.tiles_x as u64 * l.tiles_z as u64)
            .collect();
        let total: u64 = ntiles.iter().sum();
        // Deflate can grow incompressible data by a few bytes per 16 KiB block.
        let data_bound = total * (tile_bytes + tile_bytes / 64 + 64 + 8);
        let big = bigtiff || data_bound + (64 << 20) > u32::MAX as u64;
        let header_len: u64 = if big { 16 } else { 8 };
        // The first IFD right after the ghost block (GDAL's validator checks the
        // offset); every IFD at an even offset, as TIFF requires.
        let first_ifd = (header_len + ghost_block().len() as u64).next_multiple_of(2);
        // IFD sizes depend only on their entries' counts, not the offsets' values.
        let mut ifd_at = Vec::with_capacity(info.levels.len());
        let mut at = first_ifd;
        for (level, &n) in ntiles.iter().enumerate() {
            ifd_at.push(at);
            let zeros = vec![0u64; n as usize];
            let len = encode_ifd(
                &entries(info, level, &zeros, &zeros, big, compression),
                at,
                0,
                big,
            )
            .len() as u64;
            at = (at + len).next_multiple_of(2);
        }
        Self {
            big,
            first_ifd,
            ifd_at,
            data_start: at,
            ntiles,
        }
    }

    /// What was written.
    fn report(&self, info: &SourceInfo, file_bytes: u64) -> CogReport {
        CogReport {
            width: info.width,
            depth: info.depth,
            levels: info.levels.len() as u32,
            tiles: self.ntiles.iter().sum(),
            file_bytes,
            bigtiff: self.big,
            implausible_samples: 0,
        }
    }

    /// Write the header, the ghost block and every IFD.
    fn write_head(
        &self,
        out: &mut (impl Write + Seek),
        info: &SourceInfo,
        offsets: &[Vec<u64>],
        counts: &[Vec<u64>],
        compression: CogCompression,
    ) -> std::io::Result<()> {
        out.seek(SeekFrom::Start(0))?;
        out.write_all(b"II")?;
        if self.big {
            out.write_all(&43u16.to_le_bytes())?;
            out.write_all(&8u16.to_le_bytes())?;
            out.write_all(&0u16.to_le_bytes())?;
            out.write_all(&self.first_ifd.to_le_bytes())?;
        } else {
            out.write_all(&42u16.to_le_bytes())?;
            out.write_all(&(self.first_ifd as u32).to_le_bytes())?;
        }
        out.write_all(&ghost_block())?;
        for level in 0..info.levels.len() {
            let next = self.ifd_at.get(level + 1).copied().unwrap_or(0);
            let bytes = encode_ifd(
                &entries(
                    info,
                    level,
                    &offsets[level],
                    &counts[level],
                    self.big,
                    compression,
                ),
                self.ifd_at[level],
                next,
                self.big,
            );
            out.seek(SeekFrom::Start(self.ifd_at[level]))?;
            out.write_all(&bytes)?;
        }
        Ok(())
    }
}

/// One tile with GDAL's leader (its byte count) and trailer (its last 4 bytes).
fn write_block(out: &mut impl Write, bytes: &[u8]) -> std::io::Result<()> {
    out.write_all(&(bytes.len() as u32).to_le_bytes())?;
    out.write_all(bytes)?;
    out.write_all(&bytes[bytes.len().saturating_sub(4)..])
}

/// Write every level of `src` to `path` as a tiled GeoTIFF with overviews (see the
/// module docs for the layout). Tiles of one row are read and encoded in parallel;
/// the first tile that fails to read aborts the write and leaves `path` untouched.
pub fn write_cog(
    src: &dyn HeightSource,
    path: &Path,
    opts: &CogOptions,
) -> Result<CogReport, StreamError> {
    let mut report = None;
    write_atomic_with(path, |file| -> Result<(), StreamError> {
        let mut out = std::io::BufWriter::with_capacity(1 << 20, file);
        report = Some(write_cog_to(src, &mut out, path, opts)?);
        out.flush().map_err(|source| StreamError::Io {
            path: path.to_path_buf(),
            source,
        })
    })?;
    Ok(report.expect("a successful write has a report"))
}

/// [`write_cog`] into any seekable output (a file, a `Cursor<Vec<u8>>`); `path` names
/// it in errors. Not atomic by itself.
pub fn write_cog_to(
    src: &dyn HeightSource,
    out: &mut (impl Write + Seek),
    path: &Path,
    opts: &CogOptions,
) -> Result<CogReport, StreamError> {
    let info = src.info().clone();
    let (tw, th) = (info.tile_width as usize, info.tile_height as usize);
    let lay = Layout::new(&info, opts.compression, opts.bigtiff);
    let mut offsets: Vec<Vec<u64>> = lay.ntiles.iter().map(|&n| vec![0; n as usize]).collect();
    let mut counts = offsets.clone();
    let io = |source| StreamError::Io {
        path: path.to_path_buf(),
        source,
    };
    out.seek(SeekFrom::Start(lay.data_start)).map_err(io)?;
    let mut pos = lay.data_start;
    let task = crate::progress::Task::new(
        format!("writing {} (tiles)", path.display()),
        lay.ntiles.iter().sum(),
    );
    for level in (0..info.levels.len()).rev() {
        let l = info.levels[level];
        for tz in 0..l.tiles_z {
            task.add(l.tiles_x as u64);
            let row: Vec<Vec<u8>> = (0..l.tiles_x)
                .into_par_iter()
                .map(|tx| {
                    let mut buf = vec![0f32; tw * th];
                    let key = TileKey {
                        level: level as u32,
                        tx,
                        tz,
                    };
                    src.read_tile(key, &mut buf)?;
                    let oy = info.origin.y as f32;
                    if oy != 0.0 {
                        buf.iter_mut().for_each(|h| *h += oy);
                    }
                    Ok(encode_tile(&buf, tw, opts.compression))
                })
                .collect::<Result<_, StreamError>>()?;
            for (tx, bytes) in row.iter().enumerate() {
                let i = tz as usize * l.tiles_x as usize + tx;
                offsets[level][i] = pos + 4;
                counts[level][i] = bytes.len() as u64;
                write_block(out, bytes).map_err(io)?;
                pos += bytes.len() as u64 + 8;
            }
        }
    }
    if !lay.big && pos > u32::MAX as u64 {
        return Err(StreamError::InvalidParameter(format!(
            "{pos} bytes do not fit a classic TIFF (internal size bound was wrong)"
        )));
    }
    lay.write_head(out, &info, &offsets, &counts, opts.compression)
        .map_err(io)?;
    Ok(lay.report(&info, pos))
}

/// Convert the full-resolution level of `src` (any tile size, its own overviews
/// ignored) to a tiled GeoTIFF with decimated overviews in square tiles of `tile`
/// samples, compressed as `opts` says, in one pass over its rows: the file
/// [`write_cog`] writes from the same heights in memory, byte for byte, without ever
/// holding the raster. Uncompressed tiles all have the same size, so each level's tiles
/// are written at offsets fixed in advance as soon as their rows are complete;
/// compressed tiles are spooled to a temporary file beside `path` in that order (removed
/// afterwards, error or not) and then laid out in [`write_cog`]'s order, so the spool
/// briefly needs as much disk as the output. Memory: a row of the source's tiles plus one
/// row of tiles per output level (for a 32769-wide raster in 256² tiles, about 100 MiB).
pub fn convert_cog(
    src: &dyn HeightSource,
    path: &Path,
    tile: u32,
    opts: &CogOptions,
) -> Result<CogReport, StreamError> {
    let si = src.info();
    let mut info = SourceInfo::new(si.width, si.depth, tile, si.spacing, si.origin)?;
    info.geo = si.geo.clone();
    let (tw, th) = (tile as usize, tile as usize);
    let compression = opts.compression;
    let fixed = compression == CogCompression::None;
    let block = (tw * th * 4) as u64 + 8;
    let lay = Layout::new(&info, compression, opts.bigtiff);
    // Data order as write_cog's: coarsest level first, tiles row-major. Uncompressed,
    // every offset is known now; compressed, once the spool holds every tile.
    let mut offsets: Vec<Vec<u64>> = lay.ntiles.iter().map(|&n| vec![0; n as usize]).collect();
    let mut counts = offsets.clone();
    let mut pos = lay.data_start;
    if fixed {
        for level in (0..info.levels.len()).rev() {
            for (o, c) in offsets[level].iter_mut().zip(counts[level].iter_mut()) {
                *o = pos + 4;
                *c = block - 8;
                pos += block;
            }
        }
    }
    let mut file_bytes = pos;
    let io = |source| StreamError::Io {
        path: path.to_path_buf(),
        source,
    };
    let oy = info.origin.y as f32;
    let mut implausible = 0u64;
    write_atomic_with(path, |file| -> Result<(), StreamError> {
        let mut out = std::io::BufWriter::with_capacity(1 << 20, file);
        // Compressed tiles, in the order they complete: (spool offset, bytes) by level.
        let mut spool = if fixed { None } else { Some(Spool::new(path)?) };
        let mut spans: Vec<Vec<(u64, u64)>> = lay
            .ntiles
            .iter()
            .map(|&n| vec![(0, 0); n as usize])
            .collect();
        // Per level: the row of tiles being filled (`th` rows of the level's width).
        let mut rows: Vec<Vec<f32>> = info
            .levels
            .iter()
            .map(|l| vec![0f32; th * l.width as usize])
            .collect();
        let mut rd = RowReader::new(src);
        let mut band = Vec::new();
        let w0 = info.width as usize;
        let mut z = 0u32;
        let task = crate::progress::Task::new(
            format!("converting to {} (rows)", path.display()),
            info.depth as u64,
        );
        while z < info.depth {
            let z1 = (z + th as u32 - 1).min(info.depth - 1);
            rd.rows(z, z1, &mut band)?;
            task.add((z1 - z + 1) as u64);
            for r in z..=z1 {
                let row0 = &band[(r - z) as usize * w0..][..w0];
                implausible += row0
                    .iter()
                    .filter(|&&v| (v + oy).abs() > super::PLAUSIBLE_HEIGHT_M)
                    .count() as u64;
                for (k, l) in info.levels.iter().enumerate() {
                    let step = 1u32 << k;
                    if r % step != 0 {
                        continue;
                    }
                    let j = r / step;
                    let lw = l.width as usize;
                    let dst = &mut rows[k][(j as usize % th) * lw..][..lw];
                    for (i, d) in dst.iter_mut().enumerate() {
                        *d = row0[i << k] + oy;
                    }
                    // The level's row of tiles is complete: write it.
                    if (j as usize % th) == th - 1 || j == l.depth - 1 {
                        let tz = j / th as u32;
                        let valid_rows = (j as usize % th) + 1;
                        let tiles: Vec<Vec<u8>> = (0..l.tiles_x)
                            .into_par_iter()
                            .map(|tx| {
                                let mut t = vec![0f32; tw * th];
                                let x0 = tx as usize * tw;
                                let n = tw.min(lw - x0);
                                for rr in 0..valid_rows {
                                    t[rr * tw..][..n]
                                        .copy_from_slice(&rows[k][rr * lw + x0..][..n]);
                                }
                                pad_edges(&mut t, tw, th, n, valid_rows);
                                encode_tile(&t, tw, compression)
                            })
                            .collect();
                        for (tx, bytes) in tiles.iter().enumerate() {
                            let i = tz as usize * l.tiles_x as usize + tx;
                            match spool.as_mut() {
                                Some(sp) => spans[k][i] = sp.push(bytes)?,
                                None => {
                                    out.seek(SeekFrom::Start(offsets[k][i] - 4)).map_err(io)?;
                                    write_block(&mut out, bytes).map_err(io)?;
                                }
                            }
                        }
                    }
                }
            }
            z = z1 + 1;
        }
        if let Some(mut sp) = spool {
            out.seek(SeekFrom::Start(pos)).map_err(io)?;
            let mut buf = Vec::new();
            for level in (0..info.levels.len()).rev() {
                for (i, &(at, len)) in spans[level].iter().enumerate() {
                    sp.read(at, len, &mut buf)?;
                    offsets[level][i] = pos + 4;
                    counts[level][i] = len;
                    write_block(&mut out, &buf).map_err(io)?;
                    pos += len + 8;
                }
            }
            if !lay.big && pos > u32::MAX as u64 {
                return Err(StreamError::InvalidParameter(format!(
                    "{pos} bytes do not fit a classic TIFF (internal size bound was wrong)"
                )));
            }
            file_bytes = pos;
        }
        lay.write_head(&mut out, &info, &offsets, &counts, compression)
            .map_err(io)?;
        out.flush().map_err(io)?;
        Ok(())
    })?;
    Ok(CogReport {
        implausible_samples: implausible,
        ..lay.report(&info, file_bytes)
    })
}

/// Compressed tiles of [`convert_cog`] on their way to the output: a temporary file
/// beside it, removed when dropped.
struct Spool {
    path: std::path::PathBuf,
    file: std::fs::File,
    len: u64,
}

impl Spool {
    fn new(out: &Path) -> Result<Self, StreamError> {
        let path = crate::heightfield::hidden_sibling(out, "spool")?;
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(&path)
            .map_err(|source| StreamError::Io {
                path: path.clone(),
                source,
            })?;
        Ok(Self { path, file, len: 0 })
    }

    fn io(&self) -> impl Fn(std::io::Error) -> StreamError + '_ {
        |source| StreamError::Io {
            path: self.path.clone(),
            source,
        }
    }

    /// Append `bytes`; where they went (offset, length).
    fn push(&mut self, bytes: &[u8]) -> Result<(u64, u64), StreamError> {
        let at = self.len;
        let r = self
            .file
            .seek(SeekFrom::Start(at))
            .and_then(|_| self.file.write_all(bytes));
        r.map_err(self.io())?;
        self.len += bytes.len() as u64;
        Ok((at, bytes.len() as u64))
    }

    /// The `len` bytes at `at` into `buf`.
    fn read(&mut self, at: u64, len: u64, buf: &mut Vec<u8>) -> Result<(), StreamError> {
        use std::io::Read;
        buf.resize(len as usize, 0);
        let r = self
            .file
            .seek(SeekFrom::Start(at))
            .and_then(|_| self.file.read_exact(buf));
        r.map_err(self.io())
    }
}

impl Drop for Spool {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}
