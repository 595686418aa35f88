//! The cell map: object-index blocks chained per cell in one slab, and the map from
//! 4×4-cell chunks to their cells' head blocks (one cache line per chunk).

use super::{BLOCK, NONE};
use crate::fast_hash::FastMap;

/// Integer cell rectangle, inclusive.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Range {
    pub(super) x0: i32,
    pub(super) y0: i32,
    pub(super) x1: i32,
    pub(super) y1: i32,
}

impl Range {
    pub(super) fn count(&self) -> u64 {
        (self.x1 as i64 - self.x0 as i64 + 1) as u64 * (self.y1 as i64 - self.y0 as i64 + 1) as u64
    }
    #[inline(always)]
    pub(super) fn contains(&self, x: i32, y: i32) -> bool {
        x >= self.x0 && x <= self.x1 && y >= self.y0 && y <= self.y1
    }
}

#[repr(C, align(64))]
#[derive(Clone, Debug)]
pub(super) struct Block {
    pub(super) ids: [u32; BLOCK],
    pub(super) key: (i32, i32),
    pub(super) len: u16,
    /// Whether this is a cell's first block (the map points at it).
    pub(super) head: bool,
    pub(super) live: bool,
    /// Next block of the same cell, or `NONE`.
    pub(super) next: u32,
    /// Last block of the chain (valid in the head block).
    pub(super) tail: u32,
}

type ChunkMap = FastMap<(i32, i32), u32>;

/// Cells per chunk side in [`CellIndex`].
pub(super) const CHUNK: i32 = 4;

/// The head blocks of a 4×4-cell chunk, by `x + 4·y` within it (`NONE`: empty cell);
/// one cache line.
#[repr(C, align(64))]
#[derive(Clone, Debug)]
pub(super) struct Chunk {
    pub(super) heads: [u32; (CHUNK * CHUNK) as usize],
}

/// Cell → head block: a hash map of 4×4-cell chunks, each one cache line of head
/// indices. Its map is 16× smaller than one of cells (it stays in cache even for 10⁵
/// objects), and a move's neighbouring cells share a chunk. Empty chunks are freed: an
/// occupied chunk costs 64 bytes, an empty one nothing.
#[derive(Clone, Debug, Default)]
pub(super) struct CellIndex {
    pub(super) map: ChunkMap,
    pub(super) chunks: Vec<Chunk>,
    pub(super) free: Vec<u32>,
    /// Occupied cells.
    pub(super) cells: usize,
    /// Chunk-coordinate bounds of every chunk ever made (grows only; bounds ray and
    /// nearest-neighbour walks), or `None` before the first.
    pub(super) extent: Option<Range>,
}

impl CellIndex {
    /// Chunk key and slot within the chunk of cell `key` (floor division: coordinates
    /// are within ±2³⁰).
    #[inline(always)]
    pub(super) fn split(key: (i32, i32)) -> ((i32, i32), usize) {
        (
            (key.0 >> 2, key.1 >> 2),
            ((key.0 & (CHUNK - 1)) | (key.1 & (CHUNK - 1)) << 2) as usize,
        )
    }

    /// Head block of cell `key`, if occupied.
    #[inline(always)]
    pub(super) fn get(&self, key: (i32, i32)) -> Option<u32> {
        let (c, k) = Self::split(key);
        let h = self.chunks[*self.map.get(&c)? as usize].heads[k];
        (h != NONE).then_some(h)
    }

    /// Make `head` the head block of empty cell `key`.
    pub(super) fn insert(&mut self, key: (i32, i32), head: u32) {
        let (c, k) = Self::split(key);
        let ci = match self.map.get(&c) {
            Some(&ci) => ci,
            None => {
                let chunk = Chunk {
                    heads: [NONE; (CHUNK * CHUNK) as usize],
                };
                let ci = match self.free.pop() {
                    Some(ci) => {
                        self.chunks[ci as usize] = chunk;
                        ci
                    }
                    None => {
                        self.chunks.push(chunk);
                        self.chunks.len() as u32 - 1
                    }
                };
                self.map.insert(c, ci);
                let e = self.extent.get_or_insert(Range {
                    x0: c.0,
                    y0: c.1,
                    x1: c.0,
                    y1: c.1,
                });
                e.x0 = e.x0.min(c.0);
                e.y0 = e.y0.min(c.1);
                e.x1 = e.x1.max(c.0);
                e.y1 = e.y1.max(c.1);
                ci
            }
        };
        debug_assert_eq!(self.chunks[ci as usize].heads[k], NONE);
        self.chunks[ci as usize].heads[k] = head;
        self.cells += 1;
    }

    /// Mark occupied cell `key` empty (freeing its chunk when that empties).
    pub(super) fn remove(&mut self, key: (i32, i32)) {
        let (c, k) = Self::split(key);
        let ci = self.map[&c];
        let chunk = &mut self.chunks[ci as usize];
        debug_assert_ne!(chunk.heads[k], NONE);
        chunk.heads[k] = NONE;
        self.cells -= 1;
        if chunk.heads.iter().all(|&h| h == NONE) {
            self.map.remove(&c);
            self.free.push(ci);
        }
    }

    /// Occupied cells.
    pub(super) fn len(&self) -> usize {
        self.cells
    }

    /// Every occupied cell and its head block, in a deterministic order.
    pub(super) fn for_each(&self, mut f: impl FnMut((i32, i32), u32)) {
        let mut keys: Vec<((i32, i32), u32)> = self.map.iter().map(|(&c, &i)| (c, i)).collect();
        keys.sort_unstable();
        for (c, ci) in keys {
            for (k, &h) in self.chunks[ci as usize].heads.iter().enumerate() {
                if h != NONE {
                    let k = k as i32;
                    f((c.0 * CHUNK + (k & (CHUNK - 1)), c.1 * CHUNK + (k >> 2)), h);
                }
            }
        }
    }

    /// Cell range covering every cell ever occupied (grows only), or `None` before
    /// the first.
    pub(super) fn extent(&self) -> Option<Range> {
        self.extent.map(|e| Range {
            x0: e.x0 * CHUNK,
            y0: e.y0 * CHUNK,
            x1: e.x1 * CHUNK + (CHUNK - 1),
            y1: e.y1 * CHUNK + (CHUNK - 1),
        })
    }

    /// Occupied chunks.
    pub(super) fn chunks(&self) -> usize {
        self.map.len()
    }

    pub(super) fn memory_bytes(&self) -> usize {
        self.map.capacity() * 16 + self.chunks.capacity() * 64 + self.free.capacity() * 4
    }
}
