//! Chunk residency of a paged [`TerrainPicker`]: the TLAS over chunk boxes from the
//! quadtree's min/max (always there), and each chunk's BLAS built on demand from the
//! source's full-resolution tiles into a least-recently-used cache with a byte budget.
//! A pick that reaches a chunk not built reads and builds it before it answers.
//!
//! A chunk's vertices are computed from the same samples by the same arithmetic as
//! when the whole heightfield is in memory, so a paged picker's hits equal a resident
//! one's exactly (chunk, triangle, `t`).

use super::chunk_cache::{ChunkCache, ChunkCacheStats};
use super::picker::{chunk_blas_with, pad, Chunk, PickerError, PickerParams, TerrainPicker};
use crate::heightfield::{HeightfieldError, SampleRect};
use crate::math::RayError;
use crate::stream::{gather_rect, HeightSource, StreamError};
use crate::terrain::{NodeId, QuadTree, Terrain};
use glam::Vec3;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::time::Instant;

/// Default byte budget of a paged picker's chunk BLASes (128 MiB).
pub const DEFAULT_CHUNK_BUDGET: u64 = 128 << 20;

/// Why a pick or a query failed.
#[derive(Debug, thiserror::Error)]
pub enum PickError {
    /// A bad ray (non-finite origin, zero direction, …).
    #[error(transparent)]
    Ray(#[from] RayError),
    /// A tile under a chunk the ray or box reaches could not be read.
    #[error(transparent)]
    Source(#[from] StreamError),
    /// Building the chunk, or a bad query box.
    #[error(transparent)]
    Picker(#[from] PickerError),
    /// The chunk's samples.
    #[error(transparent)]
    Heightfield(#[from] HeightfieldError),
}

/// The padded box of chunk `(i, j)` (`c` cells a side, spacing `s`) from the quadtree's
/// leaves whose closed sample ranges cover the chunk's.
fn chunk_box(tree: &QuadTree, c: u32, s: f32, (i, j): (u32, u32)) -> (Vec3, Vec3) {
    let cells = tree.cells();
    let leaf = tree.leaf_size();
    let (x0, z0) = (i * c, j * c);
    let (x1, z1) = (((i + 1) * c).min(cells.0), ((j + 1) * c).min(cells.1));
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for lz in z0 / leaf..=(z1 - 1) / leaf {
        for lx in x0 / leaf..=(x1 - 1) / leaf {
            let [a, b] = tree.min_max(NodeId {
                level: 0,
                x: lx,
                z: lz,
            });
            lo = lo.min(a);
            hi = hi.max(b);
        }
    }
    pad(
        Vec3::new(x0 as f32 * s, lo, z0 as f32 * s),
        Vec3::new(x1 as f32 * s, hi, z1 as f32 * s),
    )
}

impl TerrainPicker {
    /// The picker of `terrain`: built up front when the terrain is resident and its
    /// chunks fit `budget_bytes` (estimated from its first chunk), else paged over the
    /// terrain's edited source with that budget ([`TerrainPicker::paged`]). Hits are the
    /// same either way.
    pub fn for_terrain(
        terrain: &Terrain,
        params: PickerParams,
        budget_bytes: u64,
    ) -> Result<Self, PickerError> {
        if let Some(hf) = terrain.heightfield() {
            if !(1..=256).contains(&params.chunk_cells) {
                return Err(PickerError::ChunkSize);
            }
            let c = params.chunk_cells;
            let (cx, cz) = (hf.width() - 1, hf.depth() - 1);
            let first = super::picker::chunk_blas(
                &hf,
                (0, 0, c.min(cx), c.min(cz)),
                hf.origin(),
                params.bvh,
            )?;
            let n = cx.div_ceil(c) as u64 * cz.div_ceil(c) as u64;
            if first.memory_bytes() as u64 * n <= budget_bytes {
                return Self::new(&hf, params);
            }
        }
        Self::paged(
            terrain.edits().clone(),
            terrain.tree(),
            params,
            budget_bytes,
        )
    }

    /// A paged picker over `src` whose chunk boxes come from `tree` (the quadtree of
    /// the same source): chunks are built when a ray or box first reaches them, and the
    /// least recently used are dropped past `budget_bytes`.
    pub fn paged(
        src: Arc<dyn HeightSource>,
        tree: &QuadTree,
        params: PickerParams,
        budget_bytes: u64,
    ) -> Result<Self, PickerError> {
        let c = params.chunk_cells;
        if !(1..=256).contains(&c) {
            return Err(PickerError::ChunkSize);
        }
        let info = src.info().clone();
        let cells = tree.cells();
        let (chunks_x, chunks_z) = (cells.0.div_ceil(c), cells.1.div_ceil(c));
        let s = info.spacing;
        let mut boxes = Vec::with_capacity((chunks_x * chunks_z) as usize);
        for j in 0..chunks_z {
            for i in 0..chunks_x {
                boxes.push(chunk_box(tree, c, s, (i, j)));
            }
        }
        let n = boxes.len();
        let paged = ChunkCache {
            src,
            budget_bytes,
            boxes,
            last_used: vec![0; n],
            bytes: vec![0; n],
            lru: BTreeSet::new(),
            cache_bytes: 0,
            clock: 0,
            stats: ChunkCacheStats::default(),
            tiles: BTreeMap::new(),
        };
        Ok(Self::with_chunks(
            params,
            (chunks_x, chunks_z),
            cells,
            (0..n).map(|_| None).collect(),
            s,
            info.origin,
            Some(Box::new(paged)),
        ))
    }

    /// Whether the picker builds its chunks on demand.
    pub fn is_paged(&self) -> bool {
        self.paged.is_some()
    }

    /// Whether chunk `(i, j)`'s BLAS is built.
    pub fn is_resident(&self, (i, j): (u32, u32)) -> bool {
        i < self.chunks_x
            && self
                .chunks
                .get((j * self.chunks_x + i) as usize)
                .is_some_and(|c| c.is_some())
    }

    /// Chunk residency counters (a picker built up front: every chunk, no loads).
    pub fn cache_stats(&self) -> ChunkCacheStats {
        match &self.paged {
            Some(p) => ChunkCacheStats {
                resident_chunks: p.lru.len() as u64,
                resident_bytes: p.cache_bytes,
                ..p.stats
            },
            None => ChunkCacheStats {
                resident_chunks: self.chunks.len() as u64,
                resident_bytes: self.stats().memory_bytes,
                ..ChunkCacheStats::default()
            },
        }
    }

    /// Follow an edit of `terrain`'s samples in `rect` (what
    /// [`Terrain::take_changed_rects`] returns): a picker built up front refits the
    /// touched chunks from the heights ([`TerrainPicker::update`]); a paged one drops
    /// them (rebuilt when next reached) and takes their boxes from the quadtree. Then
    /// the TLAS is refitted. Returns the chunks touched.
    pub fn update_from(&mut self, terrain: &Terrain, rect: SampleRect) -> Result<usize, PickError> {
        if self.paged.is_none() {
            let hf = terrain.heightfield().ok_or_else(|| {
                StreamError::InvalidParameter(
                    "a picker built up front follows a resident terrain".into(),
                )
            })?;
            return Ok(self.update(&hf, rect)?);
        }
        let c = self.params.chunk_cells;
        let (i0, j0, i1, j1) = self.chunks_over(rect);
        let tree = terrain.tree();
        let s = self.spacing;
        let mut touched = 0;
        for j in j0..=j1 {
            for i in i0..=i1 {
                let p = j * self.chunks_x + i;
                self.drop_chunk(p);
                let paged = self.paged.as_mut().expect("paged");
                paged.boxes[p as usize] = chunk_box(tree, c, s, (i, j));
                touched += 1;
            }
        }
        let paged = self.paged.as_mut().expect("paged");
        let info = paged.src.info();
        let (tw, th) = (info.tile_width, info.tile_height);
        paged.tiles.retain(|&(tx, tz), _| {
            let (x0, z0) = (tx * tw, tz * th);
            x0 + tw <= rect.x0 || x0 > rect.x1 || z0 + th <= rect.z0 || z0 > rect.z1
        });
        self.refit_tlas();
        Ok(touched)
    }

    /// Forget built chunk `p` of a paged picker (if built).
    fn drop_chunk(&mut self, p: u32) {
        let Some(paged) = self.paged.as_mut() else {
            return;
        };
        if self.chunks[p as usize].take().is_some() {
            paged.lru.remove(&(paged.last_used[p as usize], p));
            paged.cache_bytes -= paged.bytes[p as usize];
            paged.bytes[p as usize] = 0;
        }
    }

    /// Mark the built chunks among TLAS primitives `ps` used now (a paged picker's
    /// eviction order; instances are skipped).
    pub(crate) fn touch(&mut self, ps: &[u32]) {
        let Some(paged) = self.paged.as_mut() else {
            return;
        };
        for &p in ps {
            if let Some(Some(_)) = self.chunks.get(p as usize) {
                paged.clock += 1;
                let last = &mut paged.last_used[p as usize];
                paged.lru.remove(&(*last, p));
                *last = paged.clock;
                paged.lru.insert((*last, p));
            }
        }
    }

    /// Build chunk `p` of a paged picker from its source, evicting the least recently
    /// used chunks past the budget but not those in `pinned` (the chunks the query
    /// that asks already used; past the budget when only they are left).
    pub(crate) fn load_chunk(&mut self, p: u32, pinned: &[u32]) -> Result<(), PickError> {
        let start = Instant::now();
        let (cells, origin) = self.chunk_frame(p);
        let paged = self.paged.as_mut().ok_or_else(|| {
            StreamError::InvalidParameter("chunk not built in a resident picker".into())
        })?;
        let (x0, z0, x1, z1) = cells;
        let info = paged.src.info().clone();
        let h = gather_rect(&info, (x0, z0, x1, z1), |tx, tz| paged.tile(tx, tz))?;
        let w = x1 - x0 + 1;
        let sample = |x: u32, z: u32| h[((z - z0) * w + (x - x0)) as usize];
        let blas = chunk_blas_with(
            sample,
            info.origin,
            info.spacing,
            cells,
            origin,
            self.params.bvh,
        )
        .map_err(PickerError::from)?;
        let bytes = blas.memory_bytes() as u64;
        // Evict least recently used chunks to make room.
        while paged.cache_bytes + bytes > paged.budget_bytes {
            let Some(&(_, victim)) = paged.lru.iter().find(|e| !pinned.contains(&e.1)) else {
                break;
            };
            paged
                .lru
                .remove(&(paged.last_used[victim as usize], victim));
            paged.cache_bytes -= paged.bytes[victim as usize];
            paged.bytes[victim as usize] = 0;
            self.chunks[victim as usize] = None;
            paged.stats.evicted += 1;
        }
        paged.clock += 1;
        paged.last_used[p as usize] = paged.clock;
        paged.bytes[p as usize] = bytes;
        paged.lru.insert((paged.clock, p));
        paged.cache_bytes += bytes;
        paged.stats.chunk_loads += 1;
        self.chunks[p as usize] = Some(Chunk::new(blas, origin, cells));
        let paged = self.paged.as_mut().expect("paged");
        paged.stats.load_ms += start.elapsed().as_secs_f64() * 1e3;
        Ok(())
    }
}
