//! Exact picking on a streamed terrain: a TLAS over the chunk boxes (from the
//! quadtree's min/max, always resident), and each chunk's BLAS built on demand from the
//! source's full-resolution tiles into a cache with a byte budget. A pick that reaches
//! a chunk not in the cache reads and builds it before it answers (the latency the
//! stats and `bench stream` report).
//!
//! Chunks, triangles and hits are the in-memory [`TerrainPicker`]'s: the same chunk
//! grid, each chunk's BLAS built by a one-chunk picker over the same samples, so a hit
//! equals the in-memory picker's (chunk, triangle, `t`).

use super::picker::{pad, PickHit, PickTarget, PickerError, PickerParams, TerrainPicker, WorldRay};
use crate::heightfield::{Heightfield, HeightfieldError, SampleRect};
use crate::math::{Ray, RayError};
use crate::spatial::bvh::{build_tree, refit_over, walk_near_first, BoxRay, BuildParams, BvhNode};
use crate::stream::{gather_rect, HeightSource, StreamError, TileKey};
use crate::terrain::{NodeId, QuadTree};
use glam::{DVec3, Vec3};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::sync::Arc;
use std::time::Instant;

/// Options of a [`StreamPicker`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StreamPickerOptions {
    /// Chunk and BLAS parameters (as [`TerrainPicker`]'s).
    pub params: PickerParams,
    /// Most bytes of cached chunk BLASes (default 128 MiB).
    pub budget_bytes: u64,
}

impl Default for StreamPickerOptions {
    fn default() -> Self {
        Self {
            params: PickerParams::default(),
            budget_bytes: 128 << 20,
        }
    }
}

/// Counters of a [`StreamPicker`].
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct StreamPickStats {
    /// Chunks built from the source since the picker was made.
    pub chunk_loads: u64,
    /// Time spent reading and building them, milliseconds.
    pub load_ms: f64,
    /// Chunks in the cache now.
    pub resident_chunks: u64,
    /// Bytes of the cached chunks.
    pub resident_bytes: u64,
    /// Chunks evicted.
    pub evicted: u64,
}

/// Why a streamed pick failed.
#[derive(Debug, thiserror::Error)]
pub enum StreamPickError {
    /// A bad ray (non-finite origin, zero direction, …).
    #[error(transparent)]
    Ray(#[from] RayError),
    /// A tile under a chunk the ray reaches could not be read.
    #[error(transparent)]
    Source(#[from] StreamError),
    /// Building the chunk.
    #[error(transparent)]
    Picker(#[from] PickerError),
    /// The chunk's samples.
    #[error(transparent)]
    Heightfield(#[from] HeightfieldError),
}

struct Cached {
    picker: Arc<TerrainPicker>,
    bytes: u64,
    last_used: u64,
}

/// Picking on a streamed terrain. See the module docs.
pub struct StreamPicker {
    src: Arc<dyn HeightSource>,
    opts: StreamPickerOptions,
    chunks_x: u32,
    cells: (u32, u32),
    spacing: f32,
    origin: DVec3,
    tlas: Vec<BvhNode>,
    tlas_order: Vec<u32>,
    /// Chunk boxes (terrain-local, padded), by chunk index.
    boxes: Vec<(Vec3, Vec3)>,
    cache: HashMap<u32, Cached>,
    /// The cached chunks by (last use, chunk): the eviction order, O(log n) per
    /// eviction rather than a scan; and their bytes in all.
    lru: BTreeSet<(u64, u32)>,
    cache_bytes: u64,
    clock: u64,
    stats: StreamPickStats,
    /// Recently read level-0 tiles (neighbouring chunks share them).
    tiles: BTreeMap<(u32, u32), MemoTile>,
}

/// A memoised level-0 tile: when it was last used, and its samples.
type MemoTile = (u64, Arc<[f32]>);

/// Level-0 tiles kept for chunk builds.
const TILE_MEMO: usize = 16;

impl StreamPicker {
    /// A picker over `src` whose chunk boxes come from `tree` (the quadtree of the same
    /// source).
    pub fn new(
        src: Arc<dyn HeightSource>,
        tree: &QuadTree,
        opts: StreamPickerOptions,
    ) -> Result<Self, PickerError> {
        let c = opts.params.chunk_cells;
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
        let tlas_params = BuildParams {
            max_leaf: 1,
            ..opts.params.bvh
        };
        let (tlas, tlas_order) = build_tree(boxes.iter().map(|&(a, b)| (a, b)), &tlas_params);
        Ok(Self {
            src,
            opts,
            chunks_x,
            cells,
            spacing: s,
            origin: info.origin,
            tlas,
            tlas_order,
            boxes,
            cache: HashMap::new(),
            lru: BTreeSet::new(),
            cache_bytes: 0,
            clock: 0,
            stats: StreamPickStats::default(),
            tiles: BTreeMap::new(),
        })
    }

    /// The samples in `r` changed (an edit of the source it reads, e.g.
    /// `Terrain::apply_brush`) and `tree` follows them: the chunks over `r` are
    /// dropped (rebuilt from the source when next reached), their boxes recomputed from
    /// `tree` and the TLAS refitted.
    pub fn update_region(&mut self, tree: &QuadTree, r: SampleRect) {
        let c = self.opts.params.chunk_cells;
        let (cx, cz) = self.chunk_grid();
        // Chunks whose closed sample ranges meet `r` (a chunk's last column is the
        // next one's first).
        let lo = |v: u32| v.saturating_sub(1) / c;
        let (i0, j0) = (lo(r.x0), lo(r.z0));
        let (i1, j1) = ((r.x1 / c).min(cx - 1), (r.z1 / c).min(cz - 1));
        for j in j0..=j1 {
            for i in i0..=i1 {
                let p = j * self.chunks_x + i;
                self.drop_chunk(p);
                self.boxes[p as usize] = chunk_box(tree, c, self.spacing, (i, j));
            }
        }
        let (tw, th) = (self.src.info().tile_width, self.src.info().tile_height);
        self.tiles.retain(|&(tx, tz), _| {
            let (x0, z0) = (tx * tw, tz * th);
            x0 + tw <= r.x0 || x0 > r.x1 || z0 + th <= r.z0 || z0 > r.z1
        });
        refit_over(&mut self.tlas, &self.tlas_order, &self.boxes);
    }

    /// Counters now.
    pub fn stats(&self) -> StreamPickStats {
        StreamPickStats {
            resident_chunks: self.cache.len() as u64,
            resident_bytes: self.cache_bytes,
            ..self.stats
        }
    }

    /// Whether chunk `(i, j)`'s BLAS is cached.
    pub fn is_resident(&self, chunk: (u32, u32)) -> bool {
        self.cache
            .contains_key(&(chunk.1 * self.chunks_x + chunk.0))
    }

    /// Chunk grid (columns, rows).
    pub fn chunk_grid(&self) -> (u32, u32) {
        let c = self.opts.params.chunk_cells;
        (self.cells.0.div_ceil(c), self.cells.1.div_ceil(c))
    }

    /// Forget cached chunk `p` (if cached).
    fn drop_chunk(&mut self, p: u32) {
        if let Some(c) = self.cache.remove(&p) {
            self.lru.remove(&(c.last_used, p));
            self.cache_bytes -= c.bytes;
        }
    }

    /// Level-0 tile `(tx, tz)`, from the memo or the source.
    fn tile(&mut self, tx: u32, tz: u32) -> Result<Arc<[f32]>, StreamError> {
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

    /// Build chunk `p` from the source: its samples into a small heightfield, and a
    /// one-chunk picker over it.
    fn load(&mut self, p: u32) -> Result<Arc<TerrainPicker>, StreamPickError> {
        let start = Instant::now();
        let c = self.opts.params.chunk_cells;
        let (i, j) = (p % self.chunks_x, p / self.chunks_x);
        let (x0, z0) = (i * c, j * c);
        let (x1, z1) = (
            ((i + 1) * c).min(self.cells.0),
            ((j + 1) * c).min(self.cells.1),
        );
        let info = self.src.info().clone();
        let h = gather_rect(&info, (x0, z0, x1, z1), |tx, tz| self.tile(tx, tz))?;
        let (w, d) = (x1 - x0 + 1, z1 - z0 + 1);
        let s = self.spacing as f64;
        let origin = self.origin + DVec3::new(x0 as f64 * s, 0.0, z0 as f64 * s);
        let hf = Heightfield::new(w, d, self.spacing, origin, h)?;
        let picker = TerrainPicker::new(
            &hf,
            PickerParams {
                chunk_cells: c,
                ..self.opts.params
            },
        )?;
        let bytes = picker.stats().memory_bytes + (w * d) as u64 * 4;
        let picker = Arc::new(picker);
        // Evict least recently used chunks to make room.
        while !self.cache.is_empty() && self.cache_bytes + bytes > self.opts.budget_bytes {
            let (_, victim) = *self
                .lru
                .first()
                .expect("the order holds every cached chunk");
            self.drop_chunk(victim);
            self.stats.evicted += 1;
        }
        self.drop_chunk(p);
        self.cache.insert(
            p,
            Cached {
                picker: picker.clone(),
                bytes,
                last_used: self.clock,
            },
        );
        self.lru.insert((self.clock, p));
        self.cache_bytes += bytes;
        self.stats.chunk_loads += 1;
        self.stats.load_ms += start.elapsed().as_secs_f64() * 1e3;
        Ok(picker)
    }

    fn chunk(&mut self, p: u32) -> Result<Arc<TerrainPicker>, StreamPickError> {
        self.clock += 1;
        if let Some(c) = self.cache.get_mut(&p) {
            self.lru.remove(&(c.last_used, p));
            self.lru.insert((self.clock, p));
            c.last_used = self.clock;
            return Ok(c.picker.clone());
        }
        self.load(p)
    }

    /// Closest hit of `ray` on the terrain, or `None`; loads the chunks the ray reaches
    /// that are not cached. Errors for a bad ray or an unreadable tile under a reached
    /// chunk. At equal `t` the chunk with the lower index wins (as in
    /// [`TerrainPicker::closest_hit`]).
    pub fn closest_hit(&mut self, ray: &WorldRay) -> Result<Option<PickHit>, StreamPickError> {
        if !ray.origin.is_finite() {
            return Err(RayError::Origin.into());
        }
        let local = (ray.origin - self.origin).as_vec3();
        let tray = Ray::with_interval(local, ray.dir, 0.0, ray.t_max)?;
        let br = BoxRay::new(&tray);
        let mut t_max = tray.t_max;
        let mut best: Option<(PickHit, u32)> = None;
        let mut err = None;
        let tlas = std::mem::take(&mut self.tlas);
        let order = std::mem::take(&mut self.tlas_order);
        walk_near_first(&tlas, &br, 0.0, &mut t_max, &mut |n, t_max| {
            let (first, count) = ((n.prims & 0x00FF_FFFF) as usize, (n.prims >> 24) as usize);
            for &p in &order[first..first + count] {
                let chunk = match self.chunk(p) {
                    Ok(c) => c,
                    Err(e) => {
                        err = Some(e);
                        return true;
                    }
                };
                let r = WorldRay {
                    t_max: *t_max,
                    ..*ray
                };
                match chunk.closest_hit(&r) {
                    Ok(Some(mut h)) => {
                        if best.is_none_or(|(b, bp)| h.t < b.t || (h.t == b.t && p < bp)) {
                            h.target = PickTarget::Terrain {
                                chunk: (p % self.chunks_x, p / self.chunks_x),
                            };
                            *t_max = h.t;
                            best = Some((h, p));
                        }
                    }
                    Ok(None) => {}
                    Err(e) => {
                        err = Some(e.into());
                        return true;
                    }
                }
            }
            false
        });
        self.tlas = tlas;
        self.tlas_order = order;
        match err {
            Some(e) => Err(e),
            None => Ok(best.map(|b| b.0)),
        }
    }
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
