//! Writing any [`HeightSource`] as a tiled GeoTIFF with internal overviews, in the
//! layout GDAL's COG driver writes (`gdal_translate -of COG`), one tile row at a time.
//!
//! Layout: the TIFF header, GDAL's structural-metadata block
//! (`LAYOUT=IFDS_BEFORE_DATA`, `BLOCK_ORDER=ROW_MAJOR`), then every IFD (full
//! resolution first, then the overviews from largest to smallest, `NewSubfileType` =
//! 1), then the tile data from the smallest overview up to full resolution, each level
//! row-major, each tile with GDAL's leader (its byte count) and trailer (its last 4
//! bytes repeated). Samples are f32 metres (`height + origin.y`), little-endian; BigTIFF when
//! the file could pass 4 GiB. The full-resolution IFD carries the same georeferencing
//! as [`Heightfield::to_geotiff_bytes`](crate::heightfield::Heightfield::to_geotiff_bytes)
//! (pixel size = spacing, sample (0, 0) at easting `origin.x`, northing `−origin.z`,
//! PixelIsPoint, metres).
//!
//! Memory: one row of tiles (plus their encoded bytes) at a time, whatever the raster's
//! size; the file is written to a temporary name and renamed when complete, so a
//! failed or interrupted write never leaves a half-written file under `path`.

use super::tiff_ifd::{encode_ifd, Value};
use super::{HeightSource, StreamError, TileKey};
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
    src: &dyn HeightSource,
    level: usize,
    offsets: &[u64],
    counts: &[u64],
    big: bool,
    compression: CogCompression,
) -> Vec<(u16, Value)> {
    let info = src.info();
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
        let s = info.spacing as f64;
        let o = info.origin;
        e.push((33550, Value::Double(vec![s, s, 0.0])));
        e.push((33922, Value::Double(vec![0.0, 0.0, 0.0, o.x, -o.z, 0.0])));
        // GeoKeys: projected model, PixelIsPoint, metres (horizontal and vertical).
        e.push((
            34735,
            Value::Short(vec![
                1, 1, 0, 4, 1024, 0, 1, 1, 1025, 0, 1, 2, 3076, 0, 1, 9001, 4099, 0, 1, 9001,
            ]),
        ));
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

/// Write every level of `src` to `path` as a tiled GeoTIFF with overviews (see the
/// module docs for the layout). Tiles of one row are read and encoded in parallel;
/// the first tile that fails to read aborts the write and leaves `path` untouched.
pub fn write_cog(
    src: &dyn HeightSource,
    path: &Path,
    opts: &CogOptions,
) -> Result<CogReport, StreamError> {
    let info = src.info().clone();
    let (tw, th) = (info.tile_width as usize, info.tile_height as usize);
    let tile_bytes = (tw * th * 4) as u64;
    let ntiles: Vec<u64> = info
        .levels
        .iter()
        .map(|l| l.tiles_x as u64 * l.tiles_z as u64)
        .collect();
    let total_tiles: u64 = ntiles.iter().sum();
    // Deflate can grow incompressible data by a few bytes per 16 KiB block.
    let data_bound = total_tiles * (tile_bytes + tile_bytes / 64 + 64 + 8);
    let big = opts.bigtiff || data_bound + (64 << 20) > u32::MAX as u64;
    let header_len: u64 = if big { 16 } else { 8 };
    let ghost = ghost_block();
    // The first IFD right after the ghost block (GDAL's validator checks the offset);
    // every IFD at an even offset, as TIFF requires.
    let first_ifd = (header_len + ghost.len() as u64).next_multiple_of(2);
    // IFD sizes depend only on their entries' counts, not the offsets' values.
    let mut ifd_at = Vec::with_capacity(info.levels.len());
    let mut at = first_ifd;
    for (level, &n) in ntiles.iter().enumerate() {
        ifd_at.push(at);
        let zeros = vec![0u64; n as usize];
        let len = encode_ifd(
            &entries(src, level, &zeros, &zeros, big, opts.compression),
            at,
            0,
            big,
        )
        .len() as u64;
        at = (at + len).next_multiple_of(2);
    }
    let data_start = at;

    let mut offsets: Vec<Vec<u64>> = ntiles.iter().map(|&n| vec![0; n as usize]).collect();
    let mut counts = offsets.clone();
    let mut file_bytes = 0;
    let io = |source| StreamError::Io {
        path: path.to_path_buf(),
        source,
    };
    write_atomic_with(path, |file| -> Result<(), StreamError> {
        let mut out = std::io::BufWriter::with_capacity(1 << 20, file);
        out.seek(SeekFrom::Start(data_start)).map_err(io)?;
        let mut pos = data_start;
        for level in (0..info.levels.len()).rev() {
            let l = info.levels[level];
            for tz in 0..l.tiles_z {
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
                    let n = bytes.len();
                    out.write_all(&(n as u32).to_le_bytes()).map_err(io)?;
                    offsets[level][i] = pos + 4;
                    counts[level][i] = n as u64;
                    out.write_all(bytes).map_err(io)?;
                    out.write_all(&bytes[n.saturating_sub(4)..]).map_err(io)?;
                    pos += n as u64 + 8;
                }
            }
        }
        if !big && pos > u32::MAX as u64 {
            return Err(StreamError::InvalidParameter(format!(
                "{pos} bytes do not fit a classic TIFF (internal size bound was wrong)"
            )));
        }
        file_bytes = pos;
        // Header, ghost block, IFDs.
        out.seek(SeekFrom::Start(0)).map_err(io)?;
        if big {
            out.write_all(b"II").map_err(io)?;
            out.write_all(&43u16.to_le_bytes()).map_err(io)?;
            out.write_all(&8u16.to_le_bytes()).map_err(io)?;
            out.write_all(&0u16.to_le_bytes()).map_err(io)?;
            out.write_all(&first_ifd.to_le_bytes()).map_err(io)?;
        } else {
            out.write_all(b"II").map_err(io)?;
            out.write_all(&42u16.to_le_bytes()).map_err(io)?;
            out.write_all(&(first_ifd as u32).to_le_bytes())
                .map_err(io)?;
        }
        out.write_all(&ghost).map_err(io)?;
        for level in 0..info.levels.len() {
            let next = ifd_at.get(level + 1).copied().unwrap_or(0);
            let bytes = encode_ifd(
                &entries(
                    src,
                    level,
                    &offsets[level],
                    &counts[level],
                    big,
                    opts.compression,
                ),
                ifd_at[level],
                next,
                big,
            );
            out.seek(SeekFrom::Start(ifd_at[level])).map_err(io)?;
            out.write_all(&bytes).map_err(io)?;
        }
        out.flush().map_err(io)?;
        Ok(())
    })?;
    Ok(CogReport {
        width: info.width,
        depth: info.depth,
        levels: info.levels.len() as u32,
        tiles: total_tiles,
        file_bytes,
        bigtiff: big,
    })
}
