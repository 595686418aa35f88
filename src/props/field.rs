//! The props of one terrain: chunks generated from the seed and the ground, kept while
//! their pages are resident, regenerated after edits, culled every frame.

use super::ground::{chunk_span, chunk_tiles, Ground};
use super::scatter::{scatter_type, ChunkFrame, ScatterScratch};
use super::types::{PropError, PropInstance, PropParams};
use crate::heightfield::SampleRect;
use crate::math::{Aabb3, Frustum};
use crate::spatial::{
    CullStats, KdParams, KdTree, LooseOctree, Neighbour, OctreeParams, OctreeStats,
};
use crate::stream::SourceInfo;
use crate::terrain::Terrain;
use glam::Vec3;
use rayon::prelude::*;
use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

/// The props of one level-0 tile.
#[derive(Clone, Debug)]
pub struct PropChunk {
    /// Tile column.
    pub tx: u32,
    /// Tile row.
    pub tz: u32,
    /// Terrain-local corner the instances' positions are relative to (y = 0: the
    /// terrain origin's height), metres.
    pub origin: Vec3,
    /// Instances, by type; within a type in the order of its octree.
    pub instances: Vec<PropInstance>,
    /// For each type, its instances `start..end`.
    pub ranges: Vec<(u32, u32)>,
    /// For each type, the octree over its instances' boxes (terrain-local).
    octrees: Vec<LooseOctree>,
    /// A k-d tree over every instance's position (terrain-local; ids index
    /// `instances`).
    kd: KdTree,
    /// The box of those positions (`None`: no instances).
    kd_box: Option<Aabb3>,
    /// Time its octrees took to build, milliseconds.
    octree_ms: f64,
    /// A number no other generation of any chunk of this field had (a regenerated
    /// chunk gets a new one).
    generation: u64,
    /// The chunk's square in x/z (terrain-local metres): min and max corners.
    square: (glam::Vec2, glam::Vec2),
    /// The heights it was generated on (what things that move stand on).
    ground: Ground,
}

impl PropChunk {
    /// Its generation: changes whenever the chunk is generated again.
    pub fn generation(&self) -> u64 {
        self.generation
    }
    /// Distance in x/z from `p` (terrain-local) to the chunk's square, metres.
    pub fn square_distance(&self, p: Vec3) -> f32 {
        let q = glam::Vec2::new(p.x, p.z);
        (self.square.0 - q)
            .max(q - self.square.1)
            .max(glam::Vec2::ZERO)
            .length()
    }
    /// Box of the instances' positions (terrain-local), `None` when empty.
    fn positions_box(points: &[Vec3]) -> Option<Aabb3> {
        let (&first, rest) = points.split_first()?;
        let (lo, hi) = rest
            .iter()
            .fold((first, first), |(a, b), p| (a.min(*p), b.max(*p)));
        Some(Aabb3 { min: lo, max: hi })
    }
    /// The octree of type `kind`.
    pub fn octree(&self, kind: usize) -> &LooseOctree {
        &self.octrees[kind]
    }
    /// Heap bytes (instances and octrees).
    pub fn memory_bytes(&self) -> u64 {
        (self.instances.capacity() * std::mem::size_of::<PropInstance>()) as u64
            + self.octrees.iter().map(|o| o.stats().bytes).sum::<u64>()
            + self.kd.stats().bytes
            + self.ground.memory_bytes()
    }
}

/// One instance to draw: terrain-local position of its foot (m), yaw (rad), scale.
/// `repr(C)`, 20 bytes, ready to upload as an instance buffer.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DrawInstance {
    /// Terrain-local position of the foot, metres.
    pub pos: [f32; 3],
    /// Rotation about +Y, radians.
    pub yaw: f32,
    /// Uniform scale.
    pub scale: f32,
}

/// The output of [`PropField::cull`]: for each type, one list per LOD (full mesh,
/// simplified mesh, billboard). Lists are cleared and refilled each call (capacity is
/// kept); their order is deterministic (chunks by row and column, then octree order).
#[derive(Clone, Debug, Default)]
pub struct PropDrawList {
    /// `lists[type][lod]`.
    pub lists: Vec<[Vec<DrawInstance>; 3]>,
    slots: [Vec<u32>; 3],
}

impl PropDrawList {
    /// Empty lists for `types` types (capacities kept).
    fn reset(&mut self, types: usize) {
        self.lists.resize_with(types, Default::default);
        self.lists.truncate(types);
        for l in self.lists.iter_mut().flatten() {
            l.clear();
        }
    }

    /// Instances in every list.
    pub fn len(&self) -> usize {
        self.lists.iter().flatten().map(Vec::len).sum()
    }
    /// Whether nothing is drawn.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Instances per LOD, summed over types.
    pub fn per_lod(&self) -> [u64; 3] {
        let mut n = [0u64; 3];
        for l in &self.lists {
            for (k, v) in l.iter().enumerate() {
                n[k] += v.len() as u64;
            }
        }
        n
    }
}

/// One answer of [`PropField::nearest`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PropHit {
    /// Chunk (tile column, row).
    pub chunk: (u32, u32),
    /// Index in the chunk's [`PropChunk::instances`].
    pub index: u32,
    /// The instance's type.
    pub kind: u16,
    /// Terrain-local position of its foot.
    pub pos: Vec3,
    /// Squared distance to the query, m².
    pub dist_sq: f32,
}

/// What one [`PropField::update`] or [`PropField::generate_all`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct PropUpdateStats {
    /// Chunks generated (new or after an edit).
    pub generated: u32,
    /// Chunks dropped (out of range or their pages gone).
    pub dropped: u32,
    /// Chunks wanted but waiting for pages.
    pub waiting: u32,
    /// Page requests queued.
    pub requested: u32,
    /// Chunks held after the update.
    pub chunks: u32,
    /// Instances held after the update.
    pub instances: u64,
    /// Time generating (scatter, octrees and k-d trees, on all threads), wall
    /// milliseconds.
    pub generate_ms: f64,
    /// Of which building the octrees, milliseconds summed over chunks (CPU time on
    /// whichever thread built each).
    pub octree_ms: f64,
}

/// What one [`PropField::cull`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct PropCullStats {
    /// Octree counters summed over chunks and types.
    pub octree: CullStats,
    /// Instances drawn per LOD (full, simplified, billboard).
    pub drawn: [u64; 3],
    /// Time, microseconds.
    pub us: f64,
}

/// The props of a terrain. See the module docs of [`crate::props`].
pub struct PropField {
    params: PropParams,
    octree: OctreeParams,
    info: SourceInfo,
    chunks: BTreeMap<(u32, u32), PropChunk>,
    /// Chunks whose ground changed since they were generated.
    dirty: BTreeSet<(u32, u32)>,
    /// Chunks generated so far (the next chunk's generation).
    generations: u64,
}

impl PropField {
    /// Props for a terrain with `params` (checked). Nothing is generated yet.
    pub fn new(params: PropParams, terrain: &Terrain) -> Result<Self, PropError> {
        params.validate()?;
        Ok(Self {
            params,
            octree: OctreeParams::default(),
            info: terrain.cache().source().info().clone(),
            chunks: BTreeMap::new(),
            dirty: BTreeSet::new(),
            generations: 0,
        })
    }

    /// World position of the terrain origin the positions are relative to.
    pub fn terrain_origin(&self) -> glam::DVec3 {
        self.info.origin
    }
    /// The parameters.
    pub fn params(&self) -> &PropParams {
        &self.params
    }
    /// The chunks held, by row and column... in `(tx, tz)` order.
    pub fn chunks(&self) -> impl Iterator<Item = &PropChunk> {
        self.chunks.values()
    }
    /// The chunk of tile `(tx, tz)`, if generated.
    pub fn chunk(&self, tx: u32, tz: u32) -> Option<&PropChunk> {
        self.chunks.get(&(tx, tz))
    }
    /// Instances held.
    pub fn instance_count(&self) -> u64 {
        self.chunks.values().map(|c| c.instances.len() as u64).sum()
    }
    /// Heap bytes of every chunk.
    pub fn memory_bytes(&self) -> u64 {
        self.chunks.values().map(PropChunk::memory_bytes).sum()
    }
    /// The octrees' counts and bytes, summed.
    pub fn octree_stats(&self) -> OctreeStats {
        let mut s = OctreeStats::default();
        for o in self.chunks.values().flat_map(|c| c.octrees.iter()) {
            let t = o.stats();
            s.items += t.items;
            s.nodes += t.nodes;
            s.depth = s.depth.max(t.depth);
            s.bytes += t.bytes;
        }
        s
    }

    /// Every instance held in terrain-local coordinates, with its type, in a stable
    /// order (chunk, type, octree order): for tests and exports.
    pub fn world_instances(&self) -> Vec<(u16, Vec3, f32, f32)> {
        self.chunks
            .values()
            .flat_map(|c| {
                c.instances
                    .iter()
                    .map(|p| (p.kind, c.origin + Vec3::from(p.pos), p.yaw, p.scale))
            })
            .collect()
    }

    /// The `k` instances held nearest to `q` (terrain-local), by `(distance², chunk,
    /// index)`: each chunk's k-d tree, chunks visited nearest first and skipped once
    /// farther than the k-th answer. Exact.
    pub fn nearest(&self, q: Vec3, k: usize, out: &mut Vec<PropHit>) {
        out.clear();
        if k == 0 || !q.is_finite() {
            return;
        }
        let mut order: Vec<(f32, &PropChunk)> = self
            .chunks
            .values()
            .filter_map(|c| c.kd_box.map(|b| (b.distance_squared_to_point(q), c)))
            .collect();
        order.sort_by(|a, b| {
            a.0.total_cmp(&b.0)
                .then((a.1.tx, a.1.tz).cmp(&(b.1.tx, b.1.tz)))
        });
        let mut found: Vec<Neighbour> = Vec::new();
        let key = |h: &PropHit| (h.dist_sq, h.chunk.1, h.chunk.0, h.index);
        for (d, c) in order {
            if out.len() == k && d > out[k - 1].dist_sq {
                break;
            }
            if c.kd.nearest(q, k, &mut found).is_err() {
                continue;
            }
            for n in &found {
                let p = &c.instances[n.id as usize];
                out.push(PropHit {
                    chunk: (c.tx, c.tz),
                    index: n.id,
                    kind: p.kind,
                    pos: c.origin + Vec3::from(p.pos),
                    dist_sq: n.dist_sq,
                });
            }
            out.sort_by(|a, b| {
                let (ka, kb) = (key(a), key(b));
                ka.0.total_cmp(&kb.0)
                    .then((ka.1, ka.2, ka.3).cmp(&(kb.1, kb.2, kb.3)))
            });
            out.truncate(k);
        }
    }

    /// The height (terrain-local) of the drawn ground at `(x, z)` (terrain-local
    /// metres), read from the held chunk there: the surface the props stand on, on a
    /// terrain of any size. `None` where no chunk is held.
    pub fn height_at(&self, x: f32, z: f32) -> Option<f32> {
        let i = &self.info;
        let (ci, cj, fx, fz) = super::ground::cell_of(x, z, i.spacing, i.width, i.depth)?;
        let c = self.chunks.get(&(ci / i.tile_width, cj / i.tile_height))?;
        c.ground
            .has_cell(ci, cj)
            .then(|| c.ground.height_slope(ci, cj, fx, fz, i.spacing).0)
    }

    /// Tile grid of level 0.
    fn tiles(&self) -> (u32, u32) {
        (self.info.levels[0].tiles_x, self.info.levels[0].tiles_z)
    }

    /// Mark the chunks whose ground includes samples of `rect` (a brush's rectangle,
    /// level 0) for regeneration at the next update.
    pub fn edited(&mut self, rect: SampleRect) {
        let (t_w, t_h) = (self.info.tile_width, self.info.tile_height);
        let (nx, nz) = self.tiles();
        // A chunk's ground reaches one sample into the next tile.
        let tx0 = rect.x0.saturating_sub(1) / t_w;
        let tz0 = rect.z0.saturating_sub(1) / t_h;
        for tz in tz0..=(rect.z1 / t_h).min(nz - 1) {
            for tx in tx0..=(rect.x1 / t_w).min(nx - 1) {
                if self.chunks.contains_key(&(tx, tz)) {
                    self.dirty.insert((tx, tz));
                }
            }
        }
    }

    /// Generate every chunk whose pages are resident now (every chunk of a terrain in
    /// memory), in parallel. Replaces what was held.
    pub fn generate_all(&mut self, terrain: &mut Terrain) -> Result<PropUpdateStats, PropError> {
        let (nx, nz) = self.tiles();
        let want: Vec<(u32, u32)> = (0..nz).flat_map(|z| (0..nx).map(move |x| (x, z))).collect();
        self.chunks.clear();
        self.dirty.clear();
        let mut st = PropUpdateStats::default();
        self.generate(terrain, &want, &mut st)?;
        st.chunks = self.chunks.len() as u32;
        st.instances = self.instance_count();
        Ok(st)
    }

    /// One frame: keep the chunks within the generation radius of `eye` (terrain-local,
    /// metres; x/z distance to the chunk), drop those beyond 1.25 times it or whose
    /// pages were evicted, ask for the pages of missing ones, and generate at most
    /// `chunks_per_frame` chunks, nearest first (edited chunks before new ones).
    pub fn update(
        &mut self,
        terrain: &mut Terrain,
        eye: Vec3,
    ) -> Result<PropUpdateStats, PropError> {
        let mut st = PropUpdateStats::default();
        let radius = self.params.generation_radius();
        let (t_w, t_h) = (self.info.tile_width, self.info.tile_height);
        let s = self.info.spacing;
        let dist = |tx: u32, tz: u32| {
            let (i0, i1) = chunk_span(tx, t_w, self.info.width);
            let (j0, j1) = chunk_span(tz, t_h, self.info.depth);
            let b = Aabb3 {
                min: Vec3::new(i0 as f32 * s, eye.y, j0 as f32 * s),
                max: Vec3::new(i1 as f32 * s, eye.y, j1 as f32 * s),
            };
            b.distance_to_point(eye)
        };
        // Drop.
        let cache = terrain.cache_mut();
        let info = &self.info;
        let before = self.chunks.len();
        self.chunks.retain(|&(tx, tz), _| {
            dist(tx, tz) <= radius * 1.25
                && chunk_tiles(info, tx, tz)
                    .iter()
                    .all(|k| cache.is_resident(*k))
        });
        st.dropped = (before - self.chunks.len()) as u32;
        self.dirty.retain(|k| self.chunks.contains_key(k));
        // Keep the held chunks' pages.
        for &(tx, tz) in self.chunks.keys() {
            for k in chunk_tiles(info, tx, tz) {
                cache.touch(k);
            }
        }
        // Wanted chunks in range, nearest first.
        let (nx, nz) = (info.levels[0].tiles_x, info.levels[0].tiles_z);
        let reach_x = (radius / (t_w as f32 * s)).ceil() as i64 + 1;
        let reach_z = (radius / (t_h as f32 * s)).ceil() as i64 + 1;
        let (ex, ez) = (
            (eye.x / (t_w as f32 * s)).floor() as i64,
            (eye.z / (t_h as f32 * s)).floor() as i64,
        );
        let mut want: Vec<(f32, (u32, u32))> = Vec::new();
        for tz in (ez - reach_z).max(0)..=(ez + reach_z).min(nz as i64 - 1) {
            for tx in (ex - reach_x).max(0)..=(ex + reach_x).min(nx as i64 - 1) {
                let (tx, tz) = (tx as u32, tz as u32);
                let d = dist(tx, tz);
                if d <= radius && !self.chunks.contains_key(&(tx, tz)) {
                    want.push((d, (tx, tz)));
                }
            }
        }
        want.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut ready: Vec<(u32, u32)> = self.dirty.iter().copied().collect();
        for (_, key) in want {
            let tiles = chunk_tiles(info, key.0, key.1);
            if tiles.iter().all(|k| cache.is_resident(*k)) {
                ready.push(key);
            } else {
                st.waiting += 1;
                for k in tiles {
                    st.requested += cache.request(k) as u32;
                }
            }
        }
        ready.truncate(self.params.chunks_per_frame);
        if !ready.is_empty() {
            for k in &ready {
                self.dirty.remove(k);
            }
            self.generate(terrain, &ready, &mut st)?;
        }
        st.chunks = self.chunks.len() as u32;
        st.instances = self.instance_count();
        Ok(st)
    }

    /// Generate `keys` (their pages must be resident; chunks whose pages are not are
    /// skipped) and store them.
    fn generate(
        &mut self,
        terrain: &mut Terrain,
        keys: &[(u32, u32)],
        st: &mut PropUpdateStats,
    ) -> Result<(), PropError> {
        let start = Instant::now();
        let cache = terrain.cache_mut();
        let info = &self.info;
        // Gather grounds on this thread (the cache is not shared), scatter in parallel.
        let grounds: Vec<((u32, u32), Ground)> = keys
            .iter()
            .filter_map(|&(tx, tz)| {
                Ground::gather(info, tx, tz, |k| cache.get(k)).map(|g| ((tx, tz), g))
            })
            .collect();
        let origin_y = info.origin.y;
        let params = &self.params;
        let oct = self.octree;
        let built: Vec<Result<PropChunk, PropError>> = grounds
            .into_par_iter()
            .map(|((tx, tz), g)| build_chunk(params, oct, info, origin_y, tx, tz, g))
            .collect();
        for c in built {
            let mut c = c?;
            c.generation = self.generations;
            self.generations += 1;
            st.generated += 1;
            st.octree_ms += c.octree_ms;
            self.chunks.insert((c.tx, c.tz), c);
        }
        st.generate_ms += start.elapsed().as_secs_f64() * 1e3;
        Ok(())
    }

    /// Cull every chunk's octrees against `frustum` (terrain-local, as
    /// [`Frustum::from_view_projection`] of `camera.view_projection(terrain origin)`)
    /// and sort into each type's LOD bands by distance from `eye` (terrain-local).
    pub fn cull(&self, frustum: &Frustum, eye: Vec3, out: &mut PropDrawList) -> PropCullStats {
        let start = Instant::now();
        out.reset(self.params.types.len());
        let mut st = PropCullStats::default();
        for c in self.chunks.values() {
            for (kind, t) in self.params.types.iter().enumerate() {
                let bands = t.lod_bands_sq();
                for s in out.slots.iter_mut() {
                    s.clear();
                }
                let (first, _) = c.ranges[kind];
                c.octrees[kind].cull(frustum, eye, &bands, first, &mut out.slots, &mut st.octree);
                for (lod, slots) in out.slots.iter().enumerate() {
                    let dst = &mut out.lists[kind][lod];
                    dst.extend(slots.iter().map(|&k| {
                        let p = &c.instances[k as usize];
                        DrawInstance {
                            pos: (c.origin + Vec3::from(p.pos)).to_array(),
                            yaw: p.yaw,
                            scale: p.scale,
                        }
                    }));
                }
            }
        }
        st.drawn = out.per_lod();
        st.us = start.elapsed().as_secs_f64() * 1e6;
        st
    }

    /// The brute-force cull [`PropField::cull`] is measured and tested against: every
    /// instance's box against all six planes, then its band; the same lists in the same
    /// order.
    pub fn cull_brute_force(&self, frustum: &Frustum, eye: Vec3, out: &mut PropDrawList) -> f64 {
        let start = Instant::now();
        out.reset(self.params.types.len());
        for c in self.chunks.values() {
            for (kind, t) in self.params.types.iter().enumerate() {
                let bands = t.lod_bands_sq();
                let (a, b) = c.ranges[kind];
                for p in &c.instances[a as usize..b as usize] {
                    let pos = c.origin + Vec3::from(p.pos);
                    let bx = t.bounds(pos, p.scale);
                    if frustum.classify(&bx) == crate::math::Containment::Outside {
                        continue;
                    }
                    let band =
                        crate::spatial::lod_band((bx.center() - eye).length_squared(), &bands);
                    if band < 3 {
                        out.lists[kind][band].push(DrawInstance {
                            pos: pos.to_array(),
                            yaw: p.yaw,
                            scale: p.scale,
                        });
                    }
                }
            }
        }
        start.elapsed().as_secs_f64() * 1e6
    }

    /// Check every chunk: ranges tile its instances by type, every octree validates
    /// and indexes its own type's instances, whose boxes it holds.
    pub fn validate(&self) -> Result<(), String> {
        for c in self.chunks.values() {
            let mut next = 0;
            for (kind, &(a, b)) in c.ranges.iter().enumerate() {
                if a != next || b < a {
                    return Err(format!(
                        "chunk ({}, {}): type {kind} range {a}..{b}",
                        c.tx, c.tz
                    ));
                }
                next = b;
                let o = &c.octrees[kind];
                o.validate()
                    .map_err(|e| format!("chunk ({}, {}) type {kind}: {e}", c.tx, c.tz))?;
                if o.len() != (b - a) as usize {
                    return Err(format!(
                        "chunk ({}, {}) type {kind}: octree size",
                        c.tx, c.tz
                    ));
                }
                for (slot, &id) in o.ids().iter().enumerate() {
                    if id as usize != slot {
                        return Err(format!(
                            "chunk ({}, {}): instances not in octree order",
                            c.tx, c.tz
                        ));
                    }
                    if c.instances[a as usize + slot].kind as usize != kind {
                        return Err(format!(
                            "chunk ({}, {}): a type-{kind} slot holds another type",
                            c.tx, c.tz
                        ));
                    }
                }
            }
            if next as usize != c.instances.len() {
                return Err(format!("chunk ({}, {}): ranges end at {next}", c.tx, c.tz));
            }
        }
        Ok(())
    }
}

/// Scatter every type over one chunk and build its octrees.
fn build_chunk(
    params: &PropParams,
    oct: OctreeParams,
    info: &SourceInfo,
    origin_y: f64,
    tx: u32,
    tz: u32,
    g: Ground,
) -> Result<PropChunk, PropError> {
    let (i0, i1) = chunk_span(tx, info.tile_width, info.width);
    let (j0, j1) = chunk_span(tz, info.tile_height, info.depth);
    let f = ChunkFrame {
        tx,
        tz,
        ci0: i0,
        ci1: i1,
        cj0: j0,
        cj1: j1,
        width: info.width,
        depth: info.depth,
        spacing: info.spacing,
        origin_y,
    };
    let origin = Vec3::new(i0 as f32 * info.spacing, 0.0, j0 as f32 * info.spacing);
    let mut sc = ScatterScratch::default();
    let mut instances = Vec::new();
    let mut ranges = Vec::with_capacity(params.types.len());
    let mut octrees = Vec::with_capacity(params.types.len());
    let mut scratch = Vec::new();
    let mut boxes = Vec::new();
    let mut octree_ms = 0.0;
    for (kind, t) in params.types.iter().enumerate() {
        scratch.clear();
        scatter_type(params.seed, kind as u16, t, &f, &g, &mut sc, &mut scratch)?;
        boxes.clear();
        boxes.extend(
            scratch
                .iter()
                .map(|p| t.bounds(origin + Vec3::from(p.pos), p.scale)),
        );
        let t0 = Instant::now();
        let tree = LooseOctree::build(&boxes, oct).map_err(|e| PropError::Params(e.to_string()))?;
        octree_ms += t0.elapsed().as_secs_f64() * 1e3;
        let start = instances.len() as u32;
        instances.extend(tree.ids().iter().map(|&i| scratch[i as usize]));
        ranges.push((start, instances.len() as u32));
        // The octree's ids are now the identity over the reordered instances.
        octrees.push(tree.identity_order());
    }
    let points: Vec<Vec3> = instances
        .iter()
        .map(|p| origin + Vec3::from(p.pos))
        .collect();
    let kd_box = PropChunk::positions_box(&points);
    let kd = KdTree::build(&points, KdParams::default())
        .map_err(|e| PropError::Params(e.to_string()))?;
    Ok(PropChunk {
        tx,
        tz,
        origin,
        instances,
        ranges,
        octrees,
        kd,
        kd_box,
        octree_ms,
        generation: 0,
        square: (
            glam::Vec2::new(origin.x, origin.z),
            glam::Vec2::new(i1 as f32 * info.spacing, j1 as f32 * info.spacing),
        ),
        ground: g,
    })
}
