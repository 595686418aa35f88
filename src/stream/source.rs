//! The [`HeightSource`] trait (read one tile of one level) and its in-memory and
//! procedural implementations.

use super::{GeoRef, StreamError};
use crate::heightfield::{GenerateParams, Generator, Heightfield};
use glam::DVec3;
use std::sync::Arc;

/// One tile of one level: tile `(tx, tz)` of level `level` covers that level's samples
/// `x ∈ [tx·tile_width, (tx+1)·tile_width)`, `z ∈ [tz·tile_height, (tz+1)·tile_height)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TileKey {
    /// Level: 0 is full resolution, level `k` has `⌈n / 2ᵏ⌉` samples per axis.
    pub level: u32,
    /// Tile column (along X).
    pub tx: u32,
    /// Tile row (along Z).
    pub tz: u32,
}

/// Size of one level of a source.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LevelInfo {
    /// Samples along X.
    pub width: u32,
    /// Samples along Z.
    pub depth: u32,
    /// Tiles along X (`⌈width / tile_width⌉`).
    pub tiles_x: u32,
    /// Tiles along Z.
    pub tiles_z: u32,
}

/// What a [`HeightSource`] holds.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceInfo {
    /// Full-resolution samples along X.
    pub width: u32,
    /// Full-resolution samples along Z (rows; row 0 at the smallest Z).
    pub depth: u32,
    /// Samples per tile along X.
    pub tile_width: u32,
    /// Samples per tile along Z.
    pub tile_height: u32,
    /// Sample spacing of level 0, metres (level `k`: `spacing · 2ᵏ`).
    pub spacing: f32,
    /// World position of sample (0, 0) at height 0, metres.
    pub origin: DVec3,
    /// Levels, finest (0) first; each halves the previous one (rounding up).
    pub levels: Vec<LevelInfo>,
    /// Where the samples sit in a map (CRS, origin, pixel size), if the source says;
    /// every GeoTIFF written from this source carries it.
    pub geo: Option<Arc<GeoRef>>,
}

impl SourceInfo {
    /// The layout of a `width × depth` source in square tiles of `tile` samples with
    /// overviews down to the first level that fits in one tile.
    pub fn new(
        width: u32,
        depth: u32,
        tile: u32,
        spacing: f32,
        origin: DVec3,
    ) -> Result<Self, StreamError> {
        if width < 2 || depth < 2 {
            return Err(StreamError::InvalidParameter(format!(
                "a {width}×{depth} source: both sizes must be at least 2"
            )));
        }
        if !(16..=4096).contains(&tile) || !tile.is_multiple_of(16) {
            return Err(StreamError::InvalidParameter(format!(
                "tile size {tile}: use a multiple of 16 from 16 to 4096 (TIFF tiles)"
            )));
        }
        if !(spacing.is_finite() && spacing > 0.0 && origin.is_finite()) {
            return Err(StreamError::InvalidParameter(format!(
                "spacing {spacing} m and origin {origin}: spacing must be finite and > 0, origin finite"
            )));
        }
        let mut levels = vec![level_info(width, depth, tile, tile)];
        let (mut w, mut d) = (width, depth);
        while w > tile || d > tile {
            w = w.div_ceil(2);
            d = d.div_ceil(2);
            levels.push(level_info(w, d, tile, tile));
        }
        Ok(Self {
            width,
            depth,
            tile_width: tile,
            tile_height: tile,
            spacing,
            origin,
            levels,
            geo: None,
        })
    }

    /// The tiles of `level`, row by row (none for a level the source does not have).
    pub fn level_keys(&self, level: u32) -> impl Iterator<Item = TileKey> {
        let (nx, nz) = self
            .levels
            .get(level as usize)
            .map_or((0, 0), |l| (l.tiles_x, l.tiles_z));
        (0..nz).flat_map(move |tz| (0..nx).map(move |tx| TileKey { level, tx, tz }))
    }

    /// Every tile of every level, finest level first, each row by row.
    pub fn all_keys(&self) -> impl Iterator<Item = TileKey> + '_ {
        (0..self.levels.len() as u32).flat_map(|l| self.level_keys(l))
    }

    /// Samples in one tile buffer (`tile_width × tile_height`).
    pub fn tile_samples(&self) -> usize {
        self.tile_width as usize * self.tile_height as usize
    }

    /// Check that `key` names a tile of this source.
    pub fn check(&self, key: TileKey) -> Result<LevelInfo, StreamError> {
        let l = self.levels.get(key.level as usize).ok_or_else(|| {
            StreamError::InvalidRequest(format!(
                "level {} of a source with {} levels",
                key.level,
                self.levels.len()
            ))
        })?;
        if key.tx >= l.tiles_x || key.tz >= l.tiles_z {
            return Err(StreamError::InvalidRequest(format!(
                "tile ({}, {}) of level {} which has {}×{} tiles",
                key.tx, key.tz, key.level, l.tiles_x, l.tiles_z
            )));
        }
        Ok(*l)
    }
}

/// Where a tile lies in its level: its first sample, how much of it holds data (less
/// than the tile at the right and bottom edges) and the tile's size, samples.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TileRect {
    pub x0: usize,
    pub z0: usize,
    pub w: usize,
    pub h: usize,
    pub tw: usize,
    pub th: usize,
}

impl SourceInfo {
    /// Check `key` and the length of `out` (as every [`HeightSource::read_tile`] must),
    /// and place the tile.
    pub(crate) fn tile_rect(&self, key: TileKey, out: &[f32]) -> Result<TileRect, StreamError> {
        let l = self.check(key)?;
        check_buffer(self, out)?;
        let (tw, th) = (self.tile_width as usize, self.tile_height as usize);
        let (x0, z0) = (key.tx as usize * tw, key.tz as usize * th);
        Ok(TileRect {
            x0,
            z0,
            w: tw.min(l.width as usize - x0),
            h: th.min(l.depth as usize - z0),
            tw,
            th,
        })
    }
}

/// A level's tile counts for its size.
pub(crate) fn level_info(width: u32, depth: u32, tw: u32, th: u32) -> LevelInfo {
    LevelInfo {
        width,
        depth,
        tiles_x: width.div_ceil(tw),
        tiles_z: depth.div_ceil(th),
    }
}

/// What one [`HeightSource::read_tile`] found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TileRead {
    /// Samples that were NoData (or NaN) in the source and were written as the
    /// source's fill value.
    pub nodata: u32,
    /// The tile is absent from the file (sparse): every sample is the fill value.
    pub sparse: bool,
}

/// Heights stored in tiles of levels, read one tile at a time: a tiled GeoTIFF on disk
/// ([`super::TiffSource`]), a heightfield in memory ([`MemorySource`]), the procedural
/// generator ([`GeneratedSource`]), or a game's own storage (pak files, network).
///
/// `read_tile` may be called from several threads at once.
pub trait HeightSource: Send + Sync {
    /// Sizes, tiling, spacing and levels.
    fn info(&self) -> &SourceInfo;

    /// Fill `out` (`tile_width × tile_height` samples, row-major, row 0 at the tile's
    /// smallest Z) with the heights of tile `key`, metres relative to `origin.y`.
    /// Samples past the level's right or bottom edge repeat the last column or row.
    fn read_tile(&self, key: TileKey, out: &mut [f32]) -> Result<TileRead, StreamError>;

    /// Whether the source is the terrain's own memory, which edits write in place (a
    /// [`super::ResidentSource`], or an edit layer over one): a page cache over it
    /// holds no copies and loads nothing (every page is resident), and a renderer
    /// keeps all its pages in its atlas. Default false (a file, a generator, or a
    /// [`MemorySource`], which is read like a file).
    fn is_resident(&self) -> bool {
        false
    }

    /// Tile `key` as shared samples, when the source holds it so (padded as
    /// [`HeightSource::read_tile`] pads it): a cache can keep them without a copy.
    /// Default `None` (read it with `read_tile`).
    fn shared_tile(&self, key: TileKey) -> Option<std::sync::Arc<[f32]>> {
        let _ = key;
        None
    }
}

/// Check a tile buffer's length.
pub(crate) fn check_buffer(info: &SourceInfo, out: &[f32]) -> Result<(), StreamError> {
    if out.len() != info.tile_samples() {
        return Err(StreamError::InvalidRequest(format!(
            "a tile buffer of {} samples; tiles are {}×{}",
            out.len(),
            info.tile_width,
            info.tile_height
        )));
    }
    Ok(())
}

/// Repeat the last valid column and row of a tile whose data covers only `w × h` of
/// its `tw × th` samples (edge tiles).
pub(crate) fn pad_edges(out: &mut [f32], tw: usize, th: usize, w: usize, h: usize) {
    if w == 0 || h == 0 {
        return;
    }
    for row in out.chunks_exact_mut(tw).take(h) {
        let last = row[w - 1];
        row[w..].fill(last);
    }
    for z in h..th {
        out.copy_within((h - 1) * tw..h * tw, z * tw);
    }
}

/// A heightfield in memory seen as tiles, read like a file (a page cache copies its
/// pages; edits go to an edit layer over it); level `k` sample `(i, j)` is level-0 sample
/// `(i·2ᵏ, j·2ᵏ)` (decimation: the vertex lattice of a coarser quadtree level; level
/// `k` has `⌈n / 2ᵏ⌉` samples, so its last one is at most `n − 1`).
///
/// `H` is how the heightfield is held: shared (`Arc<Heightfield>`, the default) or
/// borrowed (`&Heightfield`, e.g. to save one without copying it).
#[derive(Clone, Debug)]
pub struct MemorySource<H = Arc<Heightfield>> {
    hf: H,
    info: SourceInfo,
}

impl<H: std::ops::Deref<Target = Heightfield> + Send + Sync> MemorySource<H> {
    /// `hf` in square tiles of `tile` samples (a multiple of 16, e.g. 256).
    pub fn new(hf: H, tile: u32) -> Result<Self, StreamError> {
        let mut info = SourceInfo::new(hf.width(), hf.depth(), tile, hf.spacing(), hf.origin())?;
        info.geo = hf.geo().cloned();
        Ok(Self { hf, info })
    }

    /// The heightfield.
    pub fn heightfield(&self) -> &H {
        &self.hf
    }
}

impl<H: std::ops::Deref<Target = Heightfield> + Send + Sync> HeightSource for MemorySource<H> {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn read_tile(&self, key: TileKey, out: &mut [f32]) -> Result<TileRead, StreamError> {
        read_decimated(&self.hf, &self.info, key, out)
    }
}

/// Tile `key` of `hf` seen as `info`'s levels (level `k` sample `(i, j)` is level-0
/// sample `(i·2ᵏ, j·2ᵏ)`), padded past the edges: the read of every in-memory source.
pub(crate) fn read_decimated(
    hf: &Heightfield,
    info: &SourceInfo,
    key: TileKey,
    out: &mut [f32],
) -> Result<TileRead, StreamError> {
    let TileRect {
        x0,
        z0,
        w,
        h,
        tw,
        th,
    } = info.tile_rect(key, out)?;
    let step = 1usize << key.level;
    let fw = hf.width() as usize;
    let heights = hf.heights();
    for r in 0..h {
        let src = &heights[(z0 + r) * step * fw..][..fw];
        let dst = &mut out[r * tw..][..w];
        for (c, d) in dst.iter_mut().enumerate() {
            *d = src[(x0 + c) * step];
        }
    }
    pad_edges(out, tw, th, w, h);
    Ok(TileRead::default())
}

/// The procedural terrain of [`Heightfield::generate`], computed tile by tile (never
/// whole): level 0 equals `Heightfield::generate` bit for bit, and level `k` sample
/// `(i, j)` is the generator at `(i·2ᵏ, j·2ᵏ)`.
pub struct GeneratedSource {
    gen: Generator,
    info: SourceInfo,
}

impl GeneratedSource {
    /// The terrain of `p` (its `max_samples` is ignored: nothing is held in memory) in
    /// square tiles of `tile` samples.
    pub fn new(p: &GenerateParams, tile: u32) -> Result<Self, StreamError> {
        let info = SourceInfo::new(p.width, p.depth, tile, p.spacing, p.origin)?;
        Ok(Self {
            gen: Generator::new(p)?,
            info,
        })
    }
}

impl HeightSource for GeneratedSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn read_tile(&self, key: TileKey, out: &mut [f32]) -> Result<TileRead, StreamError> {
        let TileRect {
            x0,
            z0,
            w,
            h,
            tw,
            th,
        } = self.info.tile_rect(key, out)?;
        let (x0, z0) = (x0 as u64, z0 as u64);
        let step = 1u64 << key.level;
        // Level k has ⌈n / 2ᵏ⌉ samples, so its last one, (⌈n / 2ᵏ⌉ − 1)·2ᵏ, is at
        // most n − 1: no clamping.
        for r in 0..h {
            let z = (z0 + r as u64) * step;
            self.gen.fill(&mut out[r * tw..][..w], x0 * step, z, step);
        }
        pad_edges(out, tw, th, w, h);
        Ok(TileRead::default())
    }
}
