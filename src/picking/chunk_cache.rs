//! The chunk cache of a paged [`super::TerrainPicker`]: where its chunks come from
//! (a source's level-0 tiles, memoised), its byte budget and its least-recently-used
//! order. The picker's paged operations are in `paged.rs`.

use crate::stream::{HeightSource, StreamError, TileKey};
use glam::Vec3;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

/// Counters of a picker's chunk residency. A picker built up front has every chunk
/// resident and loads none.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct ChunkCacheStats {
    /// Chunks built from the source since the picker was made.
    pub chunk_loads: u64,
    /// Time spent reading and building them, milliseconds.
    pub load_ms: f64,
    /// Chunks built now.
    pub resident_chunks: u64,
    /// Bytes of the built chunks.
    pub resident_bytes: u64,
    /// Chunks evicted.
    pub evicted: u64,
}

/// A memoised level-0 tile: when it was last used, and its samples.
type MemoTile = (u64, Arc<[f32]>);

/// Level-0 tiles kept for chunk builds (neighbouring chunks share them).
const TILE_MEMO: usize = 16;

/// The paged part of a [`super::TerrainPicker`]: its source, budget and LRU.
pub(crate) struct ChunkCache {
    pub(crate) src: Arc<dyn HeightSource>,
    pub(crate) budget_bytes: u64,
    /// TLAS boxes of the chunks (terrain-local, padded), from the quadtree.
    pub(crate) boxes: Vec<(Vec3, Vec3)>,
    /// Per chunk: last use and bytes (while built).
    pub(crate) last_used: Vec<u64>,
    pub(crate) bytes: Vec<u64>,
    /// The built chunks by (last use, chunk): the eviction order, O(log n).
    pub(crate) lru: BTreeSet<(u64, u32)>,
    pub(crate) cache_bytes: u64,
    pub(crate) clock: u64,
    pub(crate) stats: ChunkCacheStats,
    pub(crate) tiles: BTreeMap<(u32, u32), MemoTile>,
}

impl std::fmt::Debug for ChunkCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChunkCache")
            .field("budget_bytes", &self.budget_bytes)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl ChunkCache {
    /// Level-0 tile `(tx, tz)`, from the memo or the source.
    pub(crate) fn tile(&mut self, tx: u32, tz: u32) -> Result<Arc<[f32]>, StreamError> {
        self.clock += 1;
        if let Some(e) = self.tiles.get_mut(&(tx, tz)) {
            e.0 = self.clock;
            return Ok(e.1.clone());
        }
        let mut buf = vec![0f32; self.src.info().tile_samples()];
        self.src.read_tile(TileKey { level: 0, tx, tz }, &mut buf)?;
        let data: Arc<[f32]> = buf.into();
        if self.tiles.len() >= TILE_MEMO {
            let oldest = self.tiles.iter().min_by_key(|e| e.1 .0).map(|e| *e.0);
            if let Some(k) = oldest {
                self.tiles.remove(&k);
            }
        }
        self.tiles.insert((tx, tz), (self.clock, data.clone()));
        Ok(data)
    }
}
