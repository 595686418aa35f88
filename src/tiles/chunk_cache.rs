//! Tile-layer chunks kept on the GPU between frames: [`ChunkCache`] decides which
//! chunk lives in which slot of a GPU pool, and [`TileScene::prepare_cached`] turns a
//! view into a [`CachePlan`]: the chunks to upload this frame (only those that just
//! became visible or changed), the draws in painter's order (slot ranges of the pool,
//! and ranges of a small per-frame list), and that per-frame list (animated tiles,
//! object sprites, image layers, and the layers that cannot be cached). The GPU pass
//! (`render::TileRenderer::prepare_plan`) executes a plan; this file needs no GPU.
//!
//! A tile layer is cached when its tiles cannot overlap (an orthogonal map whose
//! tileset images fit their cells: then the order of a layer's tiles does not change a
//! pixel, so drawing it chunk by chunk gives the pixels of the row-ordered list
//! [`TileScene::prepare`] builds), its placement does not move with the camera
//! (parallax 1), and its chunks fit a slot ([`MAX_SLOT_QUADS`]). Other layers are
//! rebuilt each frame as before. A cached chunk's quads are exactly `prepare`'s
//! quads for its tiles (the same code makes them), all of its tiles, not only the
//! visible ones: the GPU clips the rest.
//!
//! A slot is reused when its chunk's [`super::Chunk::stamp`] (changed by every
//! `TileLayer::set`), the layer's opacity, tint and offset and the scene are the ones
//! it was built for; otherwise the chunk is rebuilt and uploaded again.

use super::draw::{tile_quad, unshift, DrawStats, SceneError, TileQuad, TileScene};
use super::map::{ChunkPos, Layer, Orientation, TileLayer};
use crate::math::Aabb2;
use std::collections::HashMap;

/// Largest chunk a slot holds, tiles (a 256² chunk); layers with larger chunks are
/// drawn from the per-frame list.
pub const MAX_SLOT_QUADS: u32 = 65_536;

/// Default GPU memory of the pool, bytes (64 MiB: 6 553 slots of 16² tiles).
pub const DEFAULT_POOL_BYTES: u64 = 64 << 20;

/// One upload of a plan: `count` quads from `CachePlan::upload_quads[first..]` go to
/// the pool at quad `slot · slot_quads`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SlotUpload {
    /// Pool slot.
    pub slot: u32,
    /// First quad in [`CachePlan::upload_quads`].
    pub first: u32,
    /// Quads.
    pub count: u32,
}

/// One draw of a plan, in painter's order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PlanDraw {
    /// The pool slots `CachePlan::slot_draws[range]`, each `(slot, quads)`.
    Slots(std::ops::Range<u32>),
    /// Quads `CachePlan::dynamic[range]`.
    Dynamic(std::ops::Range<u32>),
}

/// What [`TileScene::prepare_cached`] did this frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct CacheStats {
    /// Visible chunks drawn from the pool.
    pub cached_chunks: u32,
    /// Of those, chunks built and uploaded this frame.
    pub uploaded_chunks: u32,
    /// Quads uploaded this frame.
    pub uploaded_quads: u32,
    /// Slots taken from chunks not drawn this frame (least recently drawn first).
    pub evicted_chunks: u32,
    /// Quads drawn from the pool.
    pub cached_quads: u32,
    /// Quads in the per-frame list.
    pub dynamic_quads: u32,
    /// Draws of the plan (each a slot range or a per-frame range).
    pub draws: u32,
    /// Slots in use / in the pool.
    pub slots_used: u32,
    /// Pool size, slots.
    pub slots: u32,
}

/// A frame's work for the GPU pass; reuse one between frames.
#[derive(Clone, Debug, Default)]
pub struct CachePlan {
    /// Quads per slot.
    pub slot_quads: u32,
    /// Slots the pool must have (it grows, never shrinks; growing keeps every slot's
    /// contents).
    pub pool_slots: u32,
    /// Chunks to write into the pool before drawing.
    pub uploads: Vec<SlotUpload>,
    /// The quads of `uploads`.
    pub upload_quads: Vec<TileQuad>,
    /// `(slot, quads)` of the slot draws.
    pub slot_draws: Vec<(u32, u32)>,
    /// The per-frame quads.
    pub dynamic: Vec<TileQuad>,
    /// The draws, in painter's order.
    pub draws: Vec<PlanDraw>,
    /// The frame's draw-list figures (as [`TileScene::prepare`] counts them; `tiles`
    /// counts every quad drawn from a cached chunk, not only the visible ones).
    pub stats: DrawStats,
    /// The cache's figures.
    pub cache: CacheStats,
}

impl CachePlan {
    fn clear(&mut self) {
        self.uploads.clear();
        self.upload_quads.clear();
        self.slot_draws.clear();
        self.dynamic.clear();
        self.draws.clear();
        self.stats = DrawStats::default();
        self.cache = CacheStats::default();
    }

    /// Every quad the plan draws, in draw order (slot contents as `pool` holds them):
    /// for tests and for a renderer without a pool.
    pub fn quads(&self, pool: &[TileQuad]) -> Vec<TileQuad> {
        let mut v = Vec::new();
        for d in &self.draws {
            match d {
                PlanDraw::Slots(r) => {
                    for &(slot, n) in &self.slot_draws[r.start as usize..r.end as usize] {
                        let at = (slot * self.slot_quads) as usize;
                        v.extend_from_slice(&pool[at..at + n as usize]);
                    }
                }
                PlanDraw::Dynamic(r) => {
                    v.extend_from_slice(&self.dynamic[r.start as usize..r.end as usize])
                }
            }
        }
        v
    }

    /// Apply the plan's uploads to a CPU copy of the pool (grown as needed): what the
    /// GPU pass does with them.
    pub fn apply_uploads(&self, pool: &mut Vec<TileQuad>) {
        let need = (self.pool_slots * self.slot_quads) as usize;
        if pool.len() < need {
            let zero = TileQuad {
                pos: [0.0; 2],
                src: [0; 2],
                size: [0; 2],
                atlas: 0,
                flags: 0,
                opacity: 0.0,
                dst: [0.0; 2],
                rotation: 0.0,
                tint: [0; 4],
            };
            pool.resize(need, zero);
        }
        for u in &self.uploads {
            let at = (u.slot * self.slot_quads) as usize;
            let src = &self.upload_quads[u.first as usize..(u.first + u.count) as usize];
            pool[at..at + src.len()].copy_from_slice(src);
        }
    }
}

/// What a slot holds, and for what.
#[derive(Clone, Debug, Default)]
struct Slot {
    key: Option<(u32, ChunkPos)>,
    /// Chunk stamp, layer opacity bits, tint and offset bits it was built with.
    look: (u64, u32, [u8; 4], [u32; 2]),
    count: u32,
    last_used: u64,
    /// Animated tiles of the chunk: (column, row, tile), drawn per frame.
    animated: Vec<(i64, i64, super::map::Tile)>,
}

/// Which tile-layer chunk is in which slot of the GPU pool, with least-recently-drawn
/// eviction under a memory budget. One cache per scene and renderer (a cache given
/// another scene starts over).
#[derive(Clone, Debug)]
pub struct ChunkCache {
    budget_bytes: u64,
    scene: u64,
    slot_quads: u32,
    slots: Vec<Slot>,
    by_key: HashMap<(u32, ChunkPos), u32>,
    free: Vec<u32>,
    frame: u64,
}

impl Default for ChunkCache {
    fn default() -> Self {
        Self::new(DEFAULT_POOL_BYTES)
    }
}

impl ChunkCache {
    /// A cache whose pool may use up to `budget_bytes` of GPU memory (40 bytes per quad;
    /// at least one slot). When a frame sees more cacheable chunks than the pool holds,
    /// the rest are drawn from the per-frame list.
    pub fn new(budget_bytes: u64) -> Self {
        Self {
            budget_bytes,
            scene: 0,
            slot_quads: 0,
            slots: Vec::new(),
            by_key: HashMap::new(),
            free: Vec::new(),
            frame: 0,
        }
    }

    /// Forget every slot (the next frame uploads what it draws).
    pub fn clear(&mut self) {
        self.slots.clear();
        self.by_key.clear();
        self.free.clear();
        self.slot_quads = 0;
    }

    /// Slots the budget allows.
    fn max_slots(&self) -> u32 {
        let per = self.slot_quads.max(1) as u64 * std::mem::size_of::<TileQuad>() as u64;
        (self.budget_bytes / per).clamp(1, u32::MAX as u64) as u32
    }

    /// The slot of `key` if it holds `look`, marking it drawn this frame.
    fn hit(&mut self, key: (u32, ChunkPos), look: (u64, u32, [u8; 4], [u32; 2])) -> Option<u32> {
        let &s = self.by_key.get(&key)?;
        let slot = &mut self.slots[s as usize];
        if slot.look != look {
            return None;
        }
        slot.last_used = self.frame;
        Some(s)
    }

    /// A slot for `key` (its old slot, a free one, a new one within the budget, or the
    /// least recently drawn one not drawn this frame); None when every slot is drawn
    /// this frame and the budget is spent. Returns the slot and whether it evicted.
    fn take(&mut self, key: (u32, ChunkPos)) -> Option<(u32, bool)> {
        if let Some(&s) = self.by_key.get(&key) {
            return Some((s, false));
        }
        let (s, evicted) = if let Some(s) = self.free.pop() {
            (s, false)
        } else if (self.slots.len() as u32) < self.max_slots() {
            self.slots.push(Slot::default());
            (self.slots.len() as u32 - 1, false)
        } else {
            let (i, _) = self
                .slots
                .iter()
                .enumerate()
                .filter(|(_, s)| s.last_used < self.frame)
                .min_by_key(|(_, s)| s.last_used)?;
            (i as u32, true)
        };
        if let Some(old) = self.slots[s as usize].key.take() {
            self.by_key.remove(&old);
        }
        self.by_key.insert(key, s);
        Some((s, evicted))
    }
}

/// Whether layer `l` of `scene` can be drawn from the pool.
fn cacheable(scene: &TileScene, l: &TileLayer) -> bool {
    scene.map.orientation == Orientation::Orthogonal
        && scene.reach.is_zero()
        && !scene.protos.is_empty()
        && l.parallax == [1.0, 1.0]
        && l.chunk_size() as u64 * l.chunk_size() as u64 <= MAX_SLOT_QUADS as u64
}

impl TileScene {
    /// [`TileScene::prepare`] for a renderer that keeps chunks on the GPU: fill `plan`
    /// with this frame's uploads, draws and per-frame quads for `view` at `time_ms`,
    /// with `cache` saying what the pool already holds. Drawn in order, the plan gives
    /// the pixels of `prepare`'s list (see the module docs for when a layer is cached).
    pub fn prepare_cached(
        &mut self,
        cache: &mut ChunkCache,
        view: Aabb2,
        time_ms: u64,
        plan: &mut CachePlan,
    ) -> Result<DrawStats, SceneError> {
        plan.clear();
        if cache.scene != self.id {
            cache.clear();
            cache.scene = self.id;
        }
        let slot_quads = self
            .map
            .layers
            .iter()
            .filter_map(|l| match l {
                Layer::Tiles(t) if cacheable(self, t) => Some(t.chunk_size().pow(2)),
                _ => None,
            })
            .max()
            .unwrap_or(1);
        if slot_quads > cache.slot_quads {
            // A layer with larger chunks appeared: start the pool over at the new size.
            cache.clear();
            cache.slot_quads = slot_quads;
        }
        cache.frame += 1;
        plan.slot_quads = cache.slot_quads;
        self.refresh_animations(time_ms);
        let mut stats = DrawStats::default();
        let mut vis = Vec::new();
        let centre = view.center().to_array();
        for li in 0..self.map.layers.len() {
            let cached = matches!(&self.map.layers[li], Layer::Tiles(t) if cacheable(self, t));
            if !cached {
                let start = plan.dynamic.len() as u32;
                self.layer_into(
                    li,
                    &view,
                    time_ms,
                    true,
                    &mut plan.dynamic,
                    &mut stats,
                    &mut vis,
                )?;
                let end = plan.dynamic.len() as u32;
                if end > start {
                    plan.draws.push(PlanDraw::Dynamic(start..end));
                }
                continue;
            }
            let Layer::Tiles(l) = &self.map.layers[li] else {
                unreachable!("checked above")
            };
            let Some(Some(index)) = self.indices.get_mut(li) else {
                continue;
            };
            stats.chunks += index.stats().chunks;
            stats.nodes += index.stats().nodes;
            if !l.visible || l.opacity <= 0.0 {
                continue;
            }
            let (offset, parallax) = self.map.layers[li].placement();
            let shift = self.map.layer_shift(offset, parallax, centre);
            let lview = unshift(&view, shift);
            index.visible_into(lview, l, &mut vis)?;
            vis.sort_unstable_by_key(|c| (c.y, c.x));
            stats.visible_chunks += vis.len() as u32;
            let look_of = |stamp: u64| {
                (
                    stamp,
                    l.opacity.to_bits(),
                    l.tint,
                    [shift[0].to_bits(), shift[1].to_bits()],
                )
            };
            let first_draw = plan.slot_draws.len() as u32;
            let dyn_start = plan.dynamic.len() as u32;
            let n = l.chunk_size() as i64;
            for &c in vis.iter() {
                let Some(ch) = l.chunk(c) else { continue };
                let key = (li as u32, c);
                let look = look_of(ch.stamp());
                let slot = match cache.hit(key, look) {
                    Some(s) => s,
                    None => match cache.take(key) {
                        Some((s, evicted)) => {
                            plan.cache.evicted_chunks += evicted as u32;
                            // Build the chunk's still tiles into the upload list.
                            let first = plan.upload_quads.len() as u32;
                            let sl = &mut cache.slots[s as usize];
                            sl.animated.clear();
                            let (bx, by) = (c.x as i64 * n, c.y as i64 * n);
                            for (i, &t) in ch.tiles().iter().enumerate() {
                                if t.gid == 0 {
                                    continue;
                                }
                                let (x, y) = (bx + i as i64 % n, by + i as i64 / n);
                                match self.protos.get(t.gid as usize) {
                                    Some(p) if p.valid && p.animated => sl.animated.push((x, y, t)),
                                    Some(p) if p.valid => {
                                        let mut q = tile_quad(&self.map, l, p, t, x, y);
                                        q.translate(shift);
                                        plan.upload_quads.push(q);
                                    }
                                    _ => stats.unknown_gids += 1,
                                }
                            }
                            let count = plan.upload_quads.len() as u32 - first;
                            sl.key = Some(key);
                            sl.look = look;
                            sl.count = count;
                            sl.last_used = cache.frame;
                            plan.uploads.push(SlotUpload {
                                slot: s,
                                first,
                                count,
                            });
                            plan.cache.uploaded_chunks += 1;
                            plan.cache.uploaded_quads += count;
                            s
                        }
                        None => {
                            // The pool is full of chunks drawn this frame: this one
                            // goes through the per-frame list.
                            for (i, &t) in ch.tiles().iter().enumerate() {
                                let Some(p) = self.protos.get(t.gid as usize).filter(|p| p.valid)
                                else {
                                    stats.unknown_gids += (t.gid != 0) as u32;
                                    continue;
                                };
                                let (x, y) =
                                    (c.x as i64 * n + i as i64 % n, c.y as i64 * n + i as i64 / n);
                                let mut q = tile_quad(&self.map, l, p, t, x, y);
                                q.translate(shift);
                                plan.dynamic.push(q);
                                stats.tiles += 1;
                            }
                            continue;
                        }
                    },
                };
                let sl = &cache.slots[slot as usize];
                plan.cache.cached_chunks += 1;
                plan.cache.cached_quads += sl.count;
                stats.tiles += sl.count;
                if sl.count > 0 {
                    plan.slot_draws.push((slot, sl.count));
                }
                for &(x, y, t) in &sl.animated {
                    let p = &self.protos[t.gid as usize];
                    let mut q = tile_quad(&self.map, l, p, t, x, y);
                    q.translate(shift);
                    plan.dynamic.push(q);
                    stats.tiles += 1;
                }
            }
            let last_draw = plan.slot_draws.len() as u32;
            if last_draw > first_draw {
                plan.draws.push(PlanDraw::Slots(first_draw..last_draw));
            }
            let dyn_end = plan.dynamic.len() as u32;
            if dyn_end > dyn_start {
                plan.draws.push(PlanDraw::Dynamic(dyn_start..dyn_end));
            }
        }
        plan.pool_slots = cache.slots.len() as u32;
        plan.stats = stats;
        plan.cache.dynamic_quads = plan.dynamic.len() as u32;
        plan.cache.draws = plan.draws.len() as u32;
        plan.cache.slots = cache.slots.len() as u32;
        plan.cache.slots_used = cache.by_key.len() as u32;
        Ok(stats)
    }
}
