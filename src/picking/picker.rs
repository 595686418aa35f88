use crate::heightfield::{Heightfield, SampleRect};
use crate::math::{Ray, RayError};
use crate::spatial::bvh::{
    build_tree, refit_nodes, walk, walk_near_first, Blas, BlasHit, BoxRay, BuildParams, BvhError,
    BvhNode, EMPTY,
};
use glam::{DVec3, Vec3};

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

/// A terrain hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PickHit {
    /// Ray parameter.
    pub t: f32,
    /// World position of the hit (f64).
    pub position: DVec3,
    /// Unit geometric normal of the hit triangle, facing up (+Y side).
    pub normal: Vec3,
    /// Chunk column and row.
    pub chunk: (u32, u32),
    /// Triangle within the chunk: `2 · (local_z · chunk_cells + local_x) + k`, `k = 0`
    /// for the `(x,z),(x+1,z),(x+1,z+1)` half of the cell, 1 for the other.
    pub triangle: u32,
    /// Barycentric weights of the triangle's three vertices.
    pub barycentric: [f32; 3],
}

/// Picker knobs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PickerParams {
    /// Cells per chunk side (default 64, 1..=1024).
    pub chunk_cells: u32,
    /// BLAS builder parameters.
    pub bvh: BuildParams,
    /// Rebuild a chunk's BLAS when refits grew its SAH cost past this multiple of the
    /// cost after its last build (default 1.3).
    pub rebuild_ratio: f32,
    /// How closest-hit queries walk the chunk BLASes (default [`Traversal::Wide`], the
    /// fastest here; `terrane bench pick` measures all three).
    pub traversal: Traversal,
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
            bvh: BuildParams::default(),
            rebuild_ratio: 1.3,
            traversal: Traversal::default(),
        }
    }
}

/// Counters for the debug UI and benchmarks.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PickerStats {
    /// Chunks.
    pub chunks: u32,
    /// Triangles over all chunks.
    pub triangles: u64,
    /// BLAS refits since construction.
    pub refits: u64,
    /// BLAS rebuilds triggered by SAH degradation.
    pub rebuilds: u64,
    /// Largest current/built SAH cost ratio over the chunks.
    pub worst_sah_ratio: f32,
}

#[derive(Clone, Debug)]
struct Chunk {
    blas: Blas,
    /// World origin of the chunk-local frame.
    origin: DVec3,
    /// Cell rectangle `[x0, x1) × [z0, z1)`.
    cells: (u32, u32, u32, u32),
    /// Current SAH cost / cost after the last build.
    sah_ratio: f32,
}

/// Closest-hit ray casts against a heightfield's triangulated surface.
#[derive(Clone, Debug)]
pub struct TerrainPicker {
    params: PickerParams,
    chunks_x: u32,
    chunks_z: u32,
    chunks: Vec<Chunk>,
    tlas: Vec<BvhNode>,
    /// Chunk index for each TLAS leaf slot.
    tlas_order: Vec<u32>,
    terrain_origin: DVec3,
    stats: PickerStats,
}

/// Why a picker could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PickerError {
    /// Chunk size out of range.
    #[error("chunk_cells must be in 1..=1024")]
    ChunkSize,
    /// A BVH could not be built.
    #[error(transparent)]
    Bvh(#[from] BvhError),
}

fn chunk_triangles(
    hf: &Heightfield,
    (x0, z0, x1, z1): (u32, u32, u32, u32),
    origin: DVec3,
) -> Vec<[Vec3; 3]> {
    let sp = hf.spacing() as f64;
    let o = hf.origin();
    let p = |x: u32, z: u32| {
        (DVec3::new(
            o.x + x as f64 * sp,
            o.y + hf.get(x, z) as f64,
            o.z + z as f64 * sp,
        ) - origin)
            .as_vec3()
    };
    let mut v = Vec::with_capacity(((x1 - x0) * (z1 - z0) * 2) as usize);
    for z in z0..z1 {
        for x in x0..x1 {
            v.push([p(x, z), p(x + 1, z), p(x + 1, z + 1)]);
            v.push([p(x, z), p(x + 1, z + 1), p(x, z + 1)]);
        }
    }
    v
}

impl TerrainPicker {
    /// Build chunk BLASes and the TLAS over `hf`.
    pub fn new(hf: &Heightfield, params: PickerParams) -> Result<Self, PickerError> {
        if !(1..=1024).contains(&params.chunk_cells) {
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
        // Chunks are independent: build them on all cores (same result on any count).
        let threads = std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .min(specs.len().max(1));
        let per = specs.len().div_ceil(threads).max(1);
        let built: Vec<Result<Vec<Chunk>, BvhError>> = std::thread::scope(|s| {
            let handles: Vec<_> = specs
                .chunks(per)
                .map(|part| {
                    s.spawn(move || {
                        part.iter()
                            .map(|&(cells, origin)| {
                                Ok(Chunk {
                                    blas: Blas::build(
                                        &chunk_triangles(hf, cells, origin),
                                        params.bvh,
                                    )?,
                                    origin,
                                    cells,
                                    sah_ratio: 1.0,
                                })
                            })
                            .collect()
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("chunk build thread"))
                .collect()
        });
        let mut chunks = Vec::with_capacity(specs.len());
        for part in built {
            chunks.extend(part?);
        }
        let mut p = Self {
            params,
            chunks_x,
            chunks_z,
            chunks,
            tlas: Vec::new(),
            tlas_order: Vec::new(),
            terrain_origin: hf.origin(),
            stats: PickerStats::default(),
        };
        let tlas_params = BuildParams {
            max_leaf: 1,
            ..params.bvh
        };
        let (nodes, order) = build_tree(p.chunk_boxes().into_iter(), &tlas_params);
        p.tlas = nodes;
        p.tlas_order = order;
        p.stats.chunks = p.chunks.len() as u32;
        p.stats.triangles = p
            .chunks
            .iter()
            .map(|c| c.blas.triangle_count() as u64)
            .sum();
        p.stats.worst_sah_ratio = 1.0;
        Ok(p)
    }

    /// Switch the BLAS traversal (see [`PickerParams::traversal`]).
    pub fn set_traversal(&mut self, t: Traversal) {
        self.params.traversal = t;
    }

    /// Counters.
    pub fn stats(&self) -> PickerStats {
        self.stats
    }

    /// Chunk boxes in terrain-local f32, padded by a relative 1e-6 of their distance
    /// from the terrain origin (plus 1 mm) so the f32 rounding of a ray origin there
    /// cannot make the TLAS skip a chunk that the exact ray reaches.
    fn chunk_boxes(&self) -> Vec<(Vec3, Vec3)> {
        self.chunks
            .iter()
            .map(|c| {
                let (lo, hi) = c.blas.bounds().expect("chunks have triangles");
                let off = (c.origin - self.terrain_origin).as_vec3();
                let (lo, hi) = (lo + off, hi + off);
                let pad = Vec3::splat(1e-3) + lo.abs().max(hi.abs()) * 1e-6;
                (lo - pad, hi + pad)
            })
            .collect()
    }

    /// The ray in terrain-local f32, checked.
    fn local_ray(&self, ray: &WorldRay) -> Result<Ray, RayError> {
        if !ray.origin.is_finite() {
            return Err(RayError::Origin);
        }
        let local = (ray.origin - self.terrain_origin).as_vec3();
        Ray::with_interval(local, ray.dir, 0.0, ray.t_max)
    }

    /// Walk the TLAS; `visit(chunk index, chunk-local ray)` is called for every chunk
    /// whose box the ray reaches within the current `t_max` and may shrink it (through
    /// the ray's `t_max`) or return true to stop.
    fn walk_chunks(
        &self,
        ray: &WorldRay,
        tray: &Ray,
        near_first: bool,
        mut visit: impl FnMut(u32, &Ray, &mut f32) -> bool,
    ) {
        let br = BoxRay::new(tray);
        let mut t_max = tray.t_max;
        let mut leaf = |n: &BvhNode, t_max: &mut f32| {
            let (first, count) = n.leaf_range();
            for &ci in &self.tlas_order[first..first + count] {
                let c = &self.chunks[ci as usize];
                let cray = Ray {
                    origin: (ray.origin - c.origin).as_vec3(),
                    t_max: *t_max,
                    ..*tray
                };
                if visit(ci, &cray, t_max) {
                    return true;
                }
            }
            false
        };
        if near_first {
            walk_near_first(&self.tlas, &br, 0.0, &mut t_max, &mut leaf);
        } else {
            walk(&self.tlas, 0, &br, 0.0, &mut t_max, &mut leaf);
        }
    }

    /// Closest hit of `ray` on the terrain surface, or `None`. Errors for a non-finite
    /// origin, a zero/non-finite direction or a NaN/negative `t_max`.
    pub fn closest_hit(&self, ray: &WorldRay) -> Result<Option<PickHit>, RayError> {
        let tray = self.local_ray(ray)?;
        let mut best: Option<(BlasHit, u32)> = None;
        self.walk_chunks(ray, &tray, true, |ci, cray, t_max| {
            let blas = &self.chunks[ci as usize].blas;
            let hit = match self.params.traversal {
                Traversal::Stackless => blas.closest_stackless(cray),
                Traversal::NearFirst => blas.closest_stack(cray),
                Traversal::Wide => blas.closest_wide(cray),
            };
            if let Some(h) = hit {
                if best.is_none_or(|(b, bc)| h.t < b.t || (h.t == b.t && ci < bc)) {
                    *t_max = h.t;
                    best = Some((h, ci));
                }
            }
            false
        });
        Ok(best.map(|(h, ci)| self.make_hit(h, ci)))
    }

    /// [`TerrainPicker::closest_hit`] for each ray, in order.
    pub fn closest_hits(&self, rays: &[WorldRay]) -> Vec<Result<Option<PickHit>, RayError>> {
        rays.iter().map(|r| self.closest_hit(r)).collect()
    }

    /// Whether the ray hits the terrain anywhere in `[0, t_max]` (occlusion; stops at the
    /// first hit found).
    pub fn any_hit(&self, ray: &WorldRay) -> Result<bool, RayError> {
        let tray = self.local_ray(ray)?;
        let mut found = false;
        self.walk_chunks(ray, &tray, false, |ci, cray, _| {
            found = self.chunks[ci as usize].blas.any(cray);
            found
        });
        Ok(found)
    }

    fn make_hit(&self, h: BlasHit, ci: u32) -> PickHit {
        let c = &self.chunks[ci as usize];
        let tri = c.blas.hit_triangle(&h);
        let mut normal = (tri[1] - tri[0])
            .cross(tri[2] - tri[0])
            .normalize_or(Vec3::Y);
        if normal.y < 0.0 {
            normal = -normal;
        }
        // Position from the barycentric weights in chunk-local f32, then into f64.
        let w = 1.0 - h.u - h.v;
        let local = tri[0] * w + tri[1] * h.u + tri[2] * h.v;
        PickHit {
            t: h.t,
            position: c.origin + local.as_dvec3(),
            normal,
            chunk: (ci % self.chunks_x, ci / self.chunks_x),
            triangle: h.triangle,
            barycentric: [w, h.u, h.v],
        }
    }

    /// Bring the picker up to date after the heights in `rect` changed (the rectangle a
    /// brush returns): refit the BLAS of every chunk that uses those samples (rebuilding
    /// it when its SAH cost grew past `rebuild_ratio` × its built cost), then refit the
    /// TLAS. Returns the number of chunks touched.
    pub fn update(&mut self, hf: &Heightfield, rect: SampleRect) -> Result<usize, PickerError> {
        let c = self.params.chunk_cells;
        // Chunk i uses samples [i·c, (i+1)·c].
        let lo = |v: u32| if v == 0 { 0 } else { (v - 1) / c };
        let (i0, j0) = (lo(rect.x0), lo(rect.z0));
        let (i1, j1) = (
            (rect.x1 / c).min(self.chunks_x - 1),
            (rect.z1 / c).min(self.chunks_z - 1),
        );
        let mut touched = 0;
        for j in j0..=j1 {
            for i in i0..=i1 {
                let ch = &mut self.chunks[(j * self.chunks_x + i) as usize];
                let tris = chunk_triangles(hf, ch.cells, ch.origin);
                ch.blas.refit(&tris)?;
                self.stats.refits += 1;
                ch.sah_ratio = ch.blas.sah_cost() / ch.blas.built_sah_cost().max(f32::MIN_POSITIVE);
                if ch.sah_ratio > self.params.rebuild_ratio {
                    ch.blas = Blas::build(&tris, self.params.bvh)?;
                    ch.sah_ratio = 1.0;
                    self.stats.rebuilds += 1;
                }
                touched += 1;
            }
        }
        // Refit the TLAS bottom-up from the chunk boxes.
        let boxes = self.chunk_boxes();
        let order = &self.tlas_order;
        refit_nodes(&mut self.tlas, |first, count| {
            order[first..first + count]
                .iter()
                .fold(EMPTY, |(a, b), &ci| {
                    (a.min(boxes[ci as usize].0), b.max(boxes[ci as usize].1))
                })
        });
        self.stats.worst_sah_ratio = self.chunks.iter().map(|c| c.sah_ratio).fold(0.0, f32::max);
        Ok(touched)
    }

    /// Check every chunk BLAS and that the TLAS boxes contain the chunk boxes.
    pub fn validate(&self) -> Result<(), String> {
        for (i, c) in self.chunks.iter().enumerate() {
            c.blas.validate().map_err(|e| format!("chunk {i}: {e}"))?;
        }
        let boxes = self.chunk_boxes();
        let mut seen = vec![false; self.chunks.len()];
        for (k, n) in self.tlas.iter().enumerate() {
            if n.is_leaf() {
                let (first, count) = n.leaf_range();
                for &ci in &self.tlas_order[first..first + count] {
                    let (lo, hi) = boxes[ci as usize];
                    if !(n.min_v().cmple(lo).all() && n.max_v().cmpge(hi).all()) {
                        return Err(format!("TLAS leaf {k} does not contain chunk {ci}"));
                    }
                    if std::mem::replace(&mut seen[ci as usize], true) {
                        return Err(format!("chunk {ci} twice in the TLAS"));
                    }
                }
            }
        }
        if seen.iter().any(|s| !s) {
            return Err("a chunk is missing from the TLAS".into());
        }
        Ok(())
    }
}
