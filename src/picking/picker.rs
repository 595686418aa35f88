use crate::heightfield::{Heightfield, SampleRect};
use crate::spatial::bvh::{
    build_nodes, outward_f32, refit_over, tree_depth, validate_nodes, Blas, BuildParams, Builder,
    BvhError, BvhNode, GridBlas, Wide,
};
use glam::{DAffine3, DVec3, Vec3};
use rayon::prelude::*;
use std::sync::Arc;

/// A ray in world space: f64 origin, f32 direction (need not be unit length; `t` is in
/// units of `dir`), interval `[0, t_max]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldRay {
    /// Start, world metres.
    pub origin: DVec3,
    /// Direction (finite, non-zero).
    pub dir: Vec3,
    /// Largest accepted `t` (`f32::INFINITY` for none).
    pub t_max: f32,
}

/// What a ray or box query found: a terrain chunk or a mesh instance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PickTarget {
    /// Terrain chunk (column, row).
    Terrain {
        /// Chunk column and row.
        chunk: (u32, u32),
    },
    /// A mesh instance added with [`TerrainPicker::add_instance`].
    Instance(InstanceId),
}

/// Handle of a mesh instance in a [`TerrainPicker`] (stable until removed; never reused).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct InstanceId(pub(crate) u32);

impl InstanceId {
    /// The number behind the handle (ascending in the order instances were added).
    pub fn get(self) -> u32 {
        self.0
    }
}

/// A ray hit on the terrain or on an instance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PickHit {
    /// Ray parameter (world units of `dir`).
    pub t: f32,
    /// World position of the hit (f64).
    pub position: DVec3,
    /// Unit geometric normal of the hit triangle in world space: facing up (+Y side) on
    /// the terrain, facing the ray (against `dir`) on an instance.
    pub normal: Vec3,
    /// What was hit.
    pub target: PickTarget,
    /// Triangle index. Terrain: within the chunk, `2 · (local_z · w + local_x) + k`,
    /// where `w` is the chunk's width in cells (`chunk_cells`, less in the last column
    /// of a terrain whose cells do not divide evenly), `k = 0` for the
    /// `(x,z),(x+1,z),(x+1,z+1)` half of the cell and 1 for the other; see
    /// [`TerrainPicker::triangle_cell`]. Instance: the index in the triangles its
    /// [`Blas`] was built from.
    pub triangle: u32,
    /// Barycentric weights of the triangle's three vertices.
    pub barycentric: [f32; 3],
}

/// A triangle that overlaps a query box.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BoxHit {
    /// Chunk or instance.
    pub target: PickTarget,
    /// Triangle index, numbered as in [`PickHit::triangle`].
    pub triangle: u32,
}

/// Picker knobs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PickerParams {
    /// Cells per chunk side (default 64, 1..=256).
    pub chunk_cells: u32,
    /// Chunk BLAS builder parameters. A chunk's primitives are its cells (two triangles
    /// each), so `max_leaf` counts cells here (1..=64, default 32); `bins`, the costs
    /// as for [`Blas`]. Instance meshes bring their own [`Blas`].
    pub bvh: BuildParams,
    /// Rebuild a chunk's BLAS when refits grew its SAH cost past this multiple of the
    /// cost after its last build (default 1.3).
    pub rebuild_ratio: f32,
    /// How closest-hit queries walk the chunk BLASes (default [`Traversal::Wide`], the
    /// fastest here; `terrane bench pick` measures all three).
    pub traversal: Traversal,
    /// How the top-level BVH over chunks and instances is built (default
    /// [`Builder::BinnedSah`]); [`Builder::Lbvh`] rebuilds faster when many instances
    /// move every frame.
    pub tlas_builder: Builder,
}

/// BLAS traversal used by [`TerrainPicker::closest_hit`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Traversal {
    /// Along skip indices, no stack, children in build order.
    Stackless,
    /// Binary nodes near-first with a stack.
    NearFirst,
    /// The 4-wide form near-first (four boxes per SIMD test).
    #[default]
    Wide,
}

impl Default for PickerParams {
    fn default() -> Self {
        Self {
            chunk_cells: 64,
            bvh: BuildParams {
                max_leaf: 32,
                ..BuildParams::default()
            },
            rebuild_ratio: 1.3,
            traversal: Traversal::default(),
            tlas_builder: Builder::BinnedSah,
        }
    }
}

/// Counters for the debug UI and benchmarks.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PickerStats {
    /// Terrain chunks.
    pub chunks: u32,
    /// Mesh instances.
    pub instances: u32,
    /// Terrain triangles over all chunks.
    pub triangles: u64,
    /// Chunk BLAS refits since construction.
    pub refits: u64,
    /// Chunk BLAS rebuilds triggered by SAH degradation since construction.
    pub rebuilds: u64,
    /// Largest current/built SAH cost ratio over the chunks.
    pub worst_sah_ratio: f32,
    /// TLAS nodes (32 bytes each).
    pub tlas_nodes: u32,
    /// TLAS levels.
    pub tlas_depth: u32,
    /// Binary BLAS nodes over all chunks.
    pub blas_nodes: u64,
    /// Deepest chunk BLAS (levels).
    pub blas_depth: u32,
    /// Bytes of all chunk BLASes (binary and wide nodes, cell order, vertex heights and
    /// coordinates) and the TLAS; instance meshes are shared with the caller and not
    /// counted.
    pub memory_bytes: u64,
}

/// One chunk's BLAS, for the debug UI.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChunkStats {
    /// Chunk column and row.
    pub chunk: (u32, u32),
    /// Triangles.
    pub triangles: u32,
    /// Binary nodes.
    pub nodes: u32,
    /// Levels.
    pub depth: u32,
    /// SAH cost now (see [`Blas::sah_cost`]).
    pub sah_cost: f32,
    /// SAH cost after the last (re)build.
    pub built_sah_cost: f32,
    /// Refits since construction.
    pub refits: u32,
    /// Rebuilds since construction.
    pub rebuilds: u32,
}

#[derive(Clone, Debug)]
pub(crate) struct Chunk {
    pub(crate) blas: GridBlas,
    /// World origin of the chunk-local frame.
    pub(crate) origin: DVec3,
    /// Cell rectangle `[x0, x1) × [z0, z1)`.
    pub(crate) cells: (u32, u32, u32, u32),
    /// Current SAH cost / cost after the last build.
    sah_ratio: f32,
    refits: u32,
    rebuilds: u32,
    /// BLAS levels (kept with the BLAS: refits do not change it).
    depth: u32,
}

impl Chunk {
    /// A chunk just built.
    pub(crate) fn new(blas: GridBlas, origin: DVec3, cells: (u32, u32, u32, u32)) -> Self {
        Self {
            depth: blas.depth(),
            blas,
            origin,
            cells,
            sah_ratio: 1.0,
            refits: 0,
            rebuilds: 0,
        }
    }
}

/// A mesh placed in the picker's scene.
#[derive(Clone, Debug)]
pub(crate) struct Instance {
    pub(crate) id: InstanceId,
    pub(crate) blas: Arc<Blas>,
    pub(crate) world_from_local: DAffine3,
    pub(crate) local_from_world: DAffine3,
}

/// Closest-hit ray casts and box queries against a terrain's triangulated surface and
/// any mesh instances placed next to it, through one two-level BVH. The one picker of
/// every terrain: built up front from a heightfield ([`TerrainPicker::new`]), or paged
/// over any source with chunks built on demand ([`TerrainPicker::paged`]);
/// [`TerrainPicker::for_terrain`] chooses.
#[derive(Debug)]
pub struct TerrainPicker {
    pub(crate) params: PickerParams,
    pub(crate) chunks_x: u32,
    pub(crate) chunks_z: u32,
    /// Terrain cells (columns, rows).
    pub(crate) cells: (u32, u32),
    /// By chunk index (row-major); `None`: not built (a paged picker).
    pub(crate) chunks: Vec<Option<Chunk>>,
    /// Chunk residency of a paged picker (`None`: every chunk built up front).
    pub(crate) paged: Option<Box<super::chunk_cache::ChunkCache>>,
    pub(crate) instances: Vec<Instance>,
    pub(crate) next_instance: u32,
    /// TLAS over primitives `0..chunks.len()` (chunks) then the instances in order.
    pub(crate) tlas: Vec<BvhNode>,
    /// Primitive index for each TLAS leaf slot.
    pub(crate) tlas_order: Vec<u32>,
    /// 4-wide form of the TLAS (closest-hit walks with [`Traversal::Wide`]).
    pub(crate) tlas_wide: Wide,
    /// Heightfield sample spacing, metres.
    pub(crate) spacing: f32,
    /// Frame of the TLAS (terrain-local f32).
    pub(crate) terrain_origin: DVec3,
    stats: PickerStats,
}

/// Why a picker could not be built or changed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PickerError {
    /// Chunk size out of range.
    #[error("chunk_cells must be in 1..=256")]
    ChunkSize,
    /// A BVH could not be built.
    #[error(transparent)]
    Bvh(#[from] BvhError),
    /// An instance transform has a NaN/infinite entry or cannot be inverted.
    #[error("instance transform must be finite and invertible")]
    Transform,
    /// An instance mesh has no triangles.
    #[error("instance mesh has no triangles")]
    EmptyMesh,
    /// No instance with this id (removed, or from another picker).
    #[error("no instance {0:?}")]
    UnknownInstance(InstanceId),
    /// All 2³² instance ids have been handed out.
    #[error("instance ids exhausted")]
    TooManyInstances,
    /// A query box has a NaN/infinite bound or `min > max` on an axis.
    #[error("query box must be finite with min <= max")]
    InvalidBox,
}

/// Vertex `(x, z)` of a grid with sample (0, 0) at `o`, `sp` metres apart, height `h`,
/// in the frame at `origin` (f32 after an f64 subtraction). Every picker computes its
/// vertices here, so a chunk built from a heightfield and one built from a source's
/// tiles are the same to the bit.
#[inline]
fn vertex_at(o: DVec3, sp: f32, x: u32, z: u32, h: f32, origin: DVec3) -> Vec3 {
    let sp = sp as f64;
    (DVec3::new(o.x + x as f64 * sp, o.y + h as f64, o.z + z as f64 * sp) - origin).as_vec3()
}

/// Vertex `(x, z)` of `hf` in the frame at `origin`.
#[inline]
fn vertex(hf: &Heightfield, x: u32, z: u32, origin: DVec3) -> Vec3 {
    vertex_at(hf.origin(), hf.spacing(), x, z, hf.get(x, z), origin)
}

/// The BLAS of the chunk with cells `[x0, x1) × [z0, z1)` of a grid with sample (0, 0)
/// at `o`, `sp` metres apart, heights `h(x, z)` (grid coordinates), vertices in the
/// frame at `origin`.
pub(crate) fn chunk_blas_with(
    h: impl Fn(u32, u32) -> f32,
    o: DVec3,
    sp: f32,
    (x0, z0, x1, z1): (u32, u32, u32, u32),
    origin: DVec3,
    params: BuildParams,
) -> Result<GridBlas, BvhError> {
    let xs = (x0..=x1)
        .map(|x| vertex_at(o, sp, x, z0, 0.0, origin).x)
        .collect();
    let zs = (z0..=z1)
        .map(|z| vertex_at(o, sp, x0, z, 0.0, origin).z)
        .collect();
    let ys = (z0..=z1)
        .flat_map(|z| (x0..=x1).map(move |x| (z, x)))
        .map(|(z, x)| vertex_at(o, sp, x, z, h(x, z), origin).y)
        .collect();
    GridBlas::build(xs, zs, ys, sp, params)
}

/// [`chunk_blas_with`] over `hf`.
pub(crate) fn chunk_blas(
    hf: &Heightfield,
    cells: (u32, u32, u32, u32),
    origin: DVec3,
    params: BuildParams,
) -> Result<GridBlas, BvhError> {
    chunk_blas_with(
        |x, z| hf.get(x, z),
        hf.origin(),
        hf.spacing(),
        cells,
        origin,
        params,
    )
}

/// The box around the eight corners of `[min, max]` mapped by `xf`, minus `shift`.
pub(crate) fn transformed_box(
    xf: &DAffine3,
    min: DVec3,
    max: DVec3,
    shift: DVec3,
) -> (DVec3, DVec3) {
    (0..8).fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), k| {
        let corner = DVec3::select(
            glam::BVec3::new(k & 1 != 0, k & 2 != 0, k & 4 != 0),
            max,
            min,
        );
        let w = xf.transform_point3(corner) - shift;
        (lo.min(w), hi.max(w))
    })
}

/// Pad a terrain-local f32 box by a relative 1e-6 of its distance from the frame
/// origin (plus 1 mm), so the f32 rounding of a ray origin there cannot make the TLAS
/// skip a primitive that the exact ray reaches.
pub(crate) fn pad(lo: Vec3, hi: Vec3) -> (Vec3, Vec3) {
    let p = Vec3::splat(1e-3) + lo.abs().max(hi.abs()) * 1e-6;
    (lo - p, hi + p)
}

impl TerrainPicker {
    /// Build chunk BLASes and the TLAS over `hf`.
    pub fn new(hf: &Heightfield, params: PickerParams) -> Result<Self, PickerError> {
        if !(1..=256).contains(&params.chunk_cells) {
            return Err(PickerError::ChunkSize);
        }
        let c = params.chunk_cells;
        let (cx, cz) = (hf.width() - 1, hf.depth() - 1);
        let (chunks_x, chunks_z) = (cx.div_ceil(c), cz.div_ceil(c));
        let sp = hf.spacing() as f64;
        let specs: Vec<((u32, u32, u32, u32), DVec3)> = (0..chunks_z)
            .flat_map(|j| (0..chunks_x).map(move |i| (i, j)))
            .map(|(i, j)| {
                let cells = (i * c, j * c, ((i + 1) * c).min(cx), ((j + 1) * c).min(cz));
                let origin =
                    hf.origin() + DVec3::new(cells.0 as f64 * sp, 0.0, cells.1 as f64 * sp);
                (cells, origin)
            })
            .collect();
        // Chunks are independent: build them on all cores (rayon keeps the order, so
        // the result is the same on any thread count).
        let chunks: Vec<Option<Chunk>> = specs
            .par_iter()
            .map(|&(cells, origin)| {
                let blas = chunk_blas(hf, cells, origin, params.bvh)?;
                Ok(Some(Chunk::new(blas, origin, cells)))
            })
            .collect::<Result<_, BvhError>>()?;
        Ok(Self::with_chunks(
            params,
            (chunks_x, chunks_z),
            (cx, cz),
            chunks,
            hf.spacing(),
            hf.origin(),
            None,
        ))
    }

    /// A picker over `chunks` (by index, row-major) and its TLAS.
    pub(crate) fn with_chunks(
        params: PickerParams,
        (chunks_x, chunks_z): (u32, u32),
        cells: (u32, u32),
        chunks: Vec<Option<Chunk>>,
        spacing: f32,
        terrain_origin: DVec3,
        paged: Option<Box<super::chunk_cache::ChunkCache>>,
    ) -> Self {
        let mut p = Self {
            params,
            chunks_x,
            chunks_z,
            cells,
            chunks,
            paged,
            instances: Vec::new(),
            next_instance: 0,
            tlas: Vec::new(),
            tlas_order: Vec::new(),
            tlas_wide: Wide::default(),
            spacing,
            terrain_origin,
            stats: PickerStats::default(),
        };
        p.rebuild_tlas();
        p
    }

    /// The chunks (columns `i0..=i1`, rows `j0..=j1`) that use a sample of `rect`: chunk
    /// `i` uses samples `[i·c, (i+1)·c]`, so a chunk's last column is the next one's first.
    pub(crate) fn chunks_over(&self, rect: SampleRect) -> (u32, u32, u32, u32) {
        let c = self.params.chunk_cells;
        let lo = |v: u32| v.saturating_sub(1) / c;
        (
            lo(rect.x0),
            lo(rect.z0),
            (rect.x1 / c).min(self.chunks_x - 1),
            (rect.z1 / c).min(self.chunks_z - 1),
        )
    }

    /// Cells `[x0, x1) × [z0, z1)` of chunk `p` and the world origin of its frame.
    pub(crate) fn chunk_frame(&self, p: u32) -> ((u32, u32, u32, u32), DVec3) {
        let c = self.params.chunk_cells;
        let (i, j) = self.chunk_coords(p);
        let cells = (
            i * c,
            j * c,
            ((i + 1) * c).min(self.cells.0),
            ((j + 1) * c).min(self.cells.1),
        );
        let sp = self.spacing as f64;
        let origin =
            self.terrain_origin + DVec3::new(cells.0 as f64 * sp, 0.0, cells.1 as f64 * sp);
        (cells, origin)
    }

    /// Switch the BLAS traversal (see [`PickerParams::traversal`]).
    pub fn set_traversal(&mut self, t: Traversal) {
        self.params.traversal = t;
    }

    /// Counters (of the built chunks, for a paged picker).
    pub fn stats(&self) -> PickerStats {
        self.stats
    }

    /// Per-chunk BLAS figures of the built chunks, row by row.
    pub fn chunk_stats(&self) -> Vec<ChunkStats> {
        self.chunks
            .iter()
            .enumerate()
            .filter_map(|(i, c)| Some((i, c.as_ref()?)))
            .map(|(i, c)| ChunkStats {
                chunk: self.chunk_coords(i as u32),
                triangles: c.blas.triangle_count() as u32,
                nodes: c.blas.nodes().len() as u32,
                depth: c.depth,
                sah_cost: c.blas.sah_cost(),
                built_sah_cost: c.blas.built_sah_cost(),
                refits: c.refits,
                rebuilds: c.rebuilds,
            })
            .collect()
    }

    /// Chunks in columns and rows.
    pub fn chunk_grid(&self) -> (u32, u32) {
        (self.chunks_x, self.chunks_z)
    }

    /// The heightfield cell `(x, z)` and half (`0` or `1`, as in [`PickHit::triangle`])
    /// of a terrain triangle; `None` for an instance or an index out of range.
    pub fn triangle_cell(&self, target: PickTarget, triangle: u32) -> Option<(u32, u32, u32)> {
        let PickTarget::Terrain { chunk: (i, j) } = target else {
            return None;
        };
        if i >= self.chunks_x || j >= self.chunks_z {
            return None;
        }
        let ((x0, z0, x1, z1), _) = self.chunk_frame(j * self.chunks_x + i);
        let w = x1 - x0;
        let cell = triangle / 2;
        (cell < w * (z1 - z0)).then(|| (x0 + cell % w, z0 + cell / w, triangle % 2))
    }

    /// A fresh instance id (ids are never reused).
    pub(crate) fn take_instance_id(&mut self) -> Result<u32, PickerError> {
        let id = self.next_instance;
        self.next_instance = id.checked_add(1).ok_or(PickerError::TooManyInstances)?;
        Ok(id)
    }

    pub(crate) fn chunk_coords(&self, ci: u32) -> (u32, u32) {
        (ci % self.chunks_x, ci / self.chunks_x)
    }

    /// TLAS box of primitive `p` (chunk or instance) in terrain-local f32, padded.
    fn prim_box(&self, p: usize) -> (Vec3, Vec3) {
        if p < self.chunks.len() {
            if let Some(paged) = &self.paged {
                return paged.boxes[p];
            }
            let c = self.chunks[p]
                .as_ref()
                .expect("a resident picker's chunks are built");
            let (lo, hi) = c.blas.bounds().expect("chunks have triangles");
            let off = (c.origin - self.terrain_origin).as_vec3();
            pad(lo + off, hi + off)
        } else {
            let inst = &self.instances[p - self.chunks.len()];
            let (lo, hi) = inst.blas.bounds().expect("instances have triangles");
            let (wlo, whi) = transformed_box(
                &inst.world_from_local,
                lo.as_dvec3(),
                hi.as_dvec3(),
                self.terrain_origin,
            );
            let (lo, hi) = outward_f32(wlo, whi);
            pad(lo, hi)
        }
    }

    fn prim_boxes(&self) -> Vec<(Vec3, Vec3)> {
        (0..self.chunks.len() + self.instances.len())
            .map(|p| self.prim_box(p))
            .collect()
    }

    /// Build the TLAS again over all chunks and instances (one primitive per leaf).
    pub(crate) fn rebuild_tlas(&mut self) {
        let tlas_params = BuildParams {
            max_leaf: 1,
            builder: self.params.tlas_builder,
            ..self.params.bvh
        };
        let (nodes, order) = build_nodes(&self.prim_boxes(), &tlas_params);
        self.tlas_wide = Wide::from_binary(&nodes);
        self.tlas = nodes;
        self.tlas_order = order;
        self.refresh_stats();
    }

    fn refresh_stats(&mut self) {
        let s = &mut self.stats;
        s.chunks = self.chunks.len() as u32;
        s.instances = self.instances.len() as u32;
        let built = || self.chunks.iter().flatten();
        s.triangles = built().map(|c| c.blas.triangle_count() as u64).sum();
        s.worst_sah_ratio = built().map(|c| c.sah_ratio).fold(0.0, f32::max);
        s.tlas_nodes = self.tlas.len() as u32;
        s.tlas_depth = tree_depth(&self.tlas);
        s.blas_nodes = built().map(|c| c.blas.nodes().len() as u64).sum();
        s.blas_depth = built().map(|c| c.depth).max().unwrap_or(0);
        s.memory_bytes = built().map(|c| c.blas.memory_bytes() as u64).sum::<u64>()
            + self.tlas.len() as u64 * 32
            + self.tlas_wide.memory_bytes() as u64
            + self.tlas_order.len() as u64 * 4;
    }

    /// Bring the picker up to date after the heights in `rect` changed (the rectangle a
    /// brush returns): refit the BLAS of every built chunk that uses those samples
    /// (rebuilding it when its SAH cost grew past `rebuild_ratio` × its built cost), then
    /// refit the TLAS. Returns the number of chunks touched. `hf` must be the heightfield
    /// the picker was built from (same size), edited. A paged picker follows its
    /// terrain with [`TerrainPicker::update_from`].
    pub fn update(&mut self, hf: &Heightfield, rect: SampleRect) -> Result<usize, PickerError> {
        let (i0, j0, i1, j1) = self.chunks_over(rect);
        let mut touched = 0;
        for j in j0..=j1 {
            for i in i0..=i1 {
                let Some(ch) = &mut self.chunks[(j * self.chunks_x + i) as usize] else {
                    continue;
                };
                // Cells that use a changed sample: x in [x0 - 1, x1], within the chunk.
                let (cx0, cz0, cx1, cz1) = ch.cells;
                let (ax0, ax1) = (rect.x0.saturating_sub(1).max(cx0), (rect.x1 + 1).min(cx1));
                let (az0, az1) = (rect.z0.saturating_sub(1).max(cz0), (rect.z1 + 1).min(cz1));
                if ax0 >= ax1 || az0 >= az1 {
                    continue;
                }
                // Samples of those cells, in chunk-local grid coordinates.
                let local = (ax0 - cx0, az0 - cz0, ax1 - cx0, az1 - cz0);
                let origin = ch.origin;
                ch.blas
                    .set_heights(local, |x, z| vertex(hf, cx0 + x, cz0 + z, origin).y)?;
                ch.refits += 1;
                self.stats.refits += 1;
                ch.sah_ratio = ch.blas.sah_cost() / ch.blas.built_sah_cost().max(f32::MIN_POSITIVE);
                if ch.sah_ratio > self.params.rebuild_ratio {
                    ch.blas = chunk_blas(hf, ch.cells, ch.origin, self.params.bvh)?;
                    ch.depth = ch.blas.depth();
                    ch.sah_ratio = 1.0;
                    ch.rebuilds += 1;
                    self.stats.rebuilds += 1;
                }
                touched += 1;
            }
        }
        self.refit_tlas();
        Ok(touched)
    }

    /// Refit the TLAS bottom-up from the primitive boxes (topology kept).
    pub(crate) fn refit_tlas(&mut self) {
        let boxes = self.prim_boxes();
        refit_over(&mut self.tlas, &self.tlas_order, &boxes);
        self.tlas_wide.refit(&self.tlas);
        self.refresh_stats();
    }

    /// Check every chunk and instance BLAS, the TLAS structure, and that every TLAS leaf
    /// contains its primitive's box and every primitive is in exactly one leaf.
    pub fn validate(&self) -> Result<(), String> {
        for (i, c) in self.chunks.iter().enumerate() {
            let Some(c) = c else { continue };
            c.blas.validate().map_err(|e| format!("chunk {i}: {e}"))?;
        }
        for inst in &self.instances {
            inst.blas
                .validate()
                .map_err(|e| format!("instance {:?}: {e}", inst.id))?;
        }
        let boxes = self.prim_boxes();
        let mut ids: Vec<u32> = self.tlas_order.clone();
        ids.sort_unstable();
        if ids.len() != boxes.len() || ids.iter().enumerate().any(|(i, &p)| p as usize != i) {
            return Err("TLAS primitives are not the chunks and instances".into());
        }
        validate_nodes(&self.tlas, boxes.len(), |slot| {
            boxes[self.tlas_order[slot] as usize]
        })
        .map_err(|e| format!("TLAS: {e}"))?;
        self.tlas_wide
            .validate(&self.tlas)
            .map_err(|e| format!("TLAS wide form: {e}"))
    }
}
