//! Ray casts through the TLAS into chunk and instance BLASes.

use super::paged::PickError;
use super::picker::{PickHit, PickTarget, TerrainPicker, Traversal, WorldRay};
use crate::math::{Ray, RayError};
use crate::spatial::bvh::{walk, walk_near_first, Blas, BlasHit, BoxRay, GridBlas, GridDir};

/// A TLAS primitive's tree: a terrain chunk's height-grid BLAS or an instance's mesh.
#[derive(Clone, Copy)]
enum Tree<'a> {
    Chunk(&'a GridBlas),
    Mesh(&'a Blas),
    /// A chunk of a paged picker that is not built: the cast stops and asks for it.
    Missing,
}

/// Chunks a paged picker's cast may evict while it loads: at most this many are kept
/// from eviction for one query (beyond, the budget is exceeded for that query).
const MAX_PINNED: usize = 4096;
use glam::Vec3;

impl TerrainPicker {
    /// The ray in terrain-local f32 (the TLAS frame), checked.
    fn local_ray(&self, ray: &WorldRay) -> Result<Ray, RayError> {
        if !ray.origin.is_finite() {
            return Err(RayError::Origin);
        }
        let local = (ray.origin - self.terrain_origin).as_vec3();
        Ray::with_interval(local, ray.dir, 0.0, ray.t_max)
    }

    /// Primitive `p`'s tree and the ray in its local frame (`None` when the instance
    /// transform maps the ray out of f32 range: it cannot hit then).
    #[inline]
    fn prim_ray(&self, p: u32, ray: &WorldRay, tray: &Ray, t_max: f32) -> Option<(Tree<'_>, Ray)> {
        if (p as usize) < self.chunks.len() {
            let Some(c) = &self.chunks[p as usize] else {
                return Some((Tree::Missing, *tray));
            };
            let origin = (ray.origin - c.origin).as_vec3();
            return Some((
                Tree::Chunk(&c.blas),
                Ray {
                    origin,
                    t_max,
                    ..*tray
                },
            ));
        }
        let inst = &self.instances[p as usize - self.chunks.len()];
        let o = inst.local_from_world.transform_point3(ray.origin).as_vec3();
        let d = inst
            .local_from_world
            .transform_vector3(ray.dir.as_dvec3())
            .as_vec3();
        // t is preserved by an affine map, so the interval carries over unchanged.
        Ray::with_interval(o, d, 0.0, t_max)
            .ok()
            .map(|r| (Tree::Mesh(&inst.blas), r))
    }

    /// Walk the TLAS with `how`; `visit(primitive, its tree, local ray, t_max)` is called
    /// for every chunk or instance whose box the ray reaches within the current `t_max`
    /// (nearest box first for the near-first walks); it may shrink `t_max` or return
    /// true to stop.
    fn walk_prims(
        &self,
        ray: &WorldRay,
        tray: &Ray,
        how: Traversal,
        mut visit: impl FnMut(u32, Tree<'_>, &Ray, &mut f32) -> bool,
    ) {
        let br = BoxRay::new(tray);
        let mut t_max = tray.t_max;
        let mut leaf = |prims: u32, t_max: &mut f32| {
            let (first, count) = ((prims & 0x00FF_FFFF) as usize, (prims >> 24) as usize);
            for &p in &self.tlas_order[first..first + count] {
                if let Some((tree, r)) = self.prim_ray(p, ray, tray, *t_max) {
                    if visit(p, tree, &r, t_max) {
                        return true;
                    }
                }
            }
            false
        };
        match how {
            Traversal::Stackless => {
                walk(&self.tlas, 0, &br, 0.0, &mut t_max, &mut |n, t| {
                    leaf(n.prims, t)
                });
            }
            Traversal::NearFirst => {
                walk_near_first(&self.tlas, &br, 0.0, &mut t_max, &mut |n, t| {
                    leaf(n.prims, t)
                });
            }
            Traversal::Wide => {
                self.tlas_wide.walk(&br, 0.0, &mut t_max, &mut leaf, |_| {});
            }
        }
    }

    /// Closest hit of `ray` on the terrain surface or an instance, or `None`. Errors for
    /// a non-finite origin, a zero/non-finite direction or a NaN/negative `t_max`, and
    /// (a paged picker) a tile under a reached chunk that cannot be read. At equal `t` (a
    /// ray through a shared edge or vertex) exactly one triangle is reported: the chunk
    /// or instance added first, then the lowest triangle index. A paged picker builds
    /// the chunks the ray reaches that are not built (nearest first, until the hit).
    pub fn closest_hit(&mut self, ray: &WorldRay) -> Result<Option<PickHit>, PickError> {
        self.closest_hit_of(ray, false)
    }

    /// [`TerrainPicker::closest_hit`] on the terrain alone, through any instances (a
    /// brush paints the ground under a tree, not the tree).
    pub fn closest_terrain_hit(&mut self, ray: &WorldRay) -> Result<Option<PickHit>, PickError> {
        self.closest_hit_of(ray, true)
    }

    fn closest_hit_of(
        &mut self,
        ray: &WorldRay,
        terrain_only: bool,
    ) -> Result<Option<PickHit>, PickError> {
        let tray = self.local_ray(ray)?;
        if self.paged.is_none() {
            // Every chunk is built: one cast.
            let hit = self.cast_closest(ray, &tray, &mut Vec::new(), terrain_only);
            return Ok(hit.expect("a picker built up front has every chunk"));
        }
        self.with_chunks_loaded(|p, seen| p.cast_closest(ray, &tray, seen, terrain_only))
    }

    /// Run `cast` (which returns the first chunk it reached unbuilt, or its answer)
    /// until it needs no chunk: each missing chunk is built, without evicting those
    /// this query already used.
    fn with_chunks_loaded<T>(
        &mut self,
        mut cast: impl FnMut(&Self, &mut Vec<u32>) -> Result<T, u32>,
    ) -> Result<T, PickError> {
        let mut seen = Vec::new();
        loop {
            match cast(self, &mut seen) {
                Ok(v) => {
                    self.touch(&seen);
                    return Ok(v);
                }
                Err(p) => {
                    seen.truncate(MAX_PINNED);
                    self.load_chunk(p, &seen)?;
                    seen.push(p);
                }
            }
        }
    }

    /// The closest hit over built chunks (and instances unless `terrain_only`), or the
    /// first chunk reached that is not built. A paged picker appends the chunks it
    /// visits to `seen`.
    fn cast_closest(
        &self,
        ray: &WorldRay,
        tray: &Ray,
        seen: &mut Vec<u32>,
        terrain_only: bool,
    ) -> Result<Option<PickHit>, u32> {
        let mut best: Option<(BlasHit, u32)> = None;
        let mut missing = None;
        let track = self.paged.is_some();
        let traversal = self.params.traversal;
        // Chunk frames differ by translation only: direction constants are shared.
        let gdir = GridDir::new(tray, self.spacing);
        self.walk_prims(ray, tray, traversal, |p, tree, r, t_max| {
            let hit = match (tree, traversal) {
                (Tree::Missing, _) => {
                    missing = Some(p);
                    return true;
                }
                (Tree::Mesh(_), _) if terrain_only => return false,
                (Tree::Chunk(g), Traversal::Stackless) => g.closest_binary(r, &gdir, false),
                (Tree::Chunk(g), Traversal::NearFirst) => g.closest_binary(r, &gdir, true),
                (Tree::Chunk(g), Traversal::Wide) => g.closest_wide(r, &gdir),
                (Tree::Mesh(b), Traversal::Stackless) => b.closest_stackless(r),
                (Tree::Mesh(b), Traversal::NearFirst) => b.closest_stack(r),
                (Tree::Mesh(b), Traversal::Wide) => b.closest_wide(r),
            };
            if track {
                seen.push(p);
            }
            if let Some(h) = hit {
                if best.is_none_or(|(b, bp)| h.t < b.t || (h.t == b.t && p < bp)) {
                    *t_max = h.t;
                    best = Some((h, p));
                }
            }
            false
        });
        if let Some(p) = missing {
            return Err(p);
        }
        Ok(best.map(|(h, p)| self.make_hit(ray, h, p)))
    }

    /// [`TerrainPicker::closest_hit`] for each ray, in order.
    pub fn closest_hits(&mut self, rays: &[WorldRay]) -> Vec<Result<Option<PickHit>, PickError>> {
        rays.iter().map(|r| self.closest_hit(r)).collect()
    }

    /// Whether the ray hits the terrain or an instance anywhere in `[0, t_max]`
    /// (occlusion; stops at the first hit found). Errors as
    /// [`TerrainPicker::closest_hit`].
    pub fn any_hit(&mut self, ray: &WorldRay) -> Result<bool, PickError> {
        let tray = self.local_ray(ray)?;
        if self.paged.is_none() {
            let hit = self.cast_any(ray, &tray, &mut Vec::new());
            return Ok(hit.expect("a picker built up front has every chunk"));
        }
        self.with_chunks_loaded(|p, seen| p.cast_any(ray, &tray, seen))
    }

    fn cast_any(&self, ray: &WorldRay, tray: &Ray, seen: &mut Vec<u32>) -> Result<bool, u32> {
        let mut found = false;
        let mut missing = None;
        let track = self.paged.is_some();
        let gdir = GridDir::new(tray, self.spacing);
        self.walk_prims(ray, tray, Traversal::Stackless, |p, tree, r, _| {
            found = match tree {
                Tree::Missing => {
                    missing = Some(p);
                    return true;
                }
                Tree::Chunk(g) => g.any(r, &gdir),
                Tree::Mesh(b) => b.any(r),
            };
            if track {
                seen.push(p);
            }
            found
        });
        match missing {
            Some(p) => Err(p),
            None => Ok(found),
        }
    }

    fn make_hit(&self, ray: &WorldRay, h: BlasHit, p: u32) -> PickHit {
        let w = 1.0 - h.u - h.v;
        if let Some(Some(c)) = self.chunks.get(p as usize) {
            let tri = c.blas.triangle(h.triangle);
            let mut normal = (tri[1] - tri[0])
                .cross(tri[2] - tri[0])
                .normalize_or(Vec3::Y);
            if normal.y < 0.0 {
                normal = -normal;
            }
            // Position from the barycentric weights in chunk-local f32, then into f64.
            let local = tri[0] * w + tri[1] * h.u + tri[2] * h.v;
            return PickHit {
                t: h.t,
                position: c.origin + local.as_dvec3(),
                normal,
                target: PickTarget::Terrain {
                    chunk: self.chunk_coords(p),
                },
                triangle: h.triangle,
                barycentric: [w, h.u, h.v],
            };
        }
        let inst = &self.instances[p as usize - self.chunks.len()];
        let tri = inst.blas.hit_triangle(&h).map(|v| v.as_dvec3());
        let local = tri[0] * w as f64 + tri[1] * h.u as f64 + tri[2] * h.v as f64;
        // Normals transform by the inverse transpose of the linear part.
        let n_local = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
        let mut normal = (inst.local_from_world.matrix3.transpose() * n_local)
            .as_vec3()
            .normalize_or(Vec3::Y);
        if normal.dot(ray.dir) > 0.0 {
            normal = -normal;
        }
        PickHit {
            t: h.t,
            position: inst.world_from_local.transform_point3(local),
            normal,
            target: PickTarget::Instance(inst.id),
            triangle: h.triangle,
            barycentric: [w, h.u, h.v],
        }
    }
}
