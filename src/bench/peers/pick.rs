//! The picking peers on Terrane's `bench pick` workload: the same 1025² terrain as a
//! triangle soup (same diagonal split) and the same rays, for obvhs 0.4 (CwBvh and Bvh2),
//! bvh 0.13 and parry3d 0.31's `HeightField`. Each adapter is written the way its crate's
//! docs recommend; the doc comment of each says how.

use crate::heightfield::Heightfield;
use crate::math::Ray;
use crate::picking::WorldRay;
use crate::spatial::bvh::{Blas, BuildParams};
use glam::Vec3;
use glam_obvhs::Vec3A as OVec3A;
use nalgebra::{Point3, Vector3};
use std::time::Duration;

/// The heightfield's triangles in world space, the picker's split: (x,z),(x+1,z),(x+1,z+1)
/// and (x,z),(x+1,z+1),(x,z+1), row by row.
pub fn terrain_soup(hf: &Heightfield) -> Vec<[Vec3; 3]> {
    let sp = hf.spacing();
    let o = hf.origin().as_vec3();
    let p = |x: u32, z: u32| o + Vec3::new(x as f32 * sp, hf.get(x, z), z as f32 * sp);
    let mut v = Vec::with_capacity(((hf.width() - 1) * (hf.depth() - 1) * 2) as usize);
    for z in 0..hf.depth() - 1 {
        for x in 0..hf.width() - 1 {
            v.push([p(x, z), p(x + 1, z), p(x + 1, z + 1)]);
            v.push([p(x, z), p(x + 1, z + 1), p(x, z + 1)]);
        }
    }
    v
}

/// An obvhs build preset (`obvhs::BvhBuildParams::*_build()`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObvhsPreset {
    /// `fastest_build`.
    Fastest,
    /// `very_fast_build`.
    VeryFast,
    /// `fast_build`.
    Fast,
    /// `medium_build`.
    Medium,
    /// `slow_build`.
    Slow,
    /// `very_slow_build`.
    VerySlow,
}

impl ObvhsPreset {
    /// Every preset, fastest build first.
    pub const ALL: [ObvhsPreset; 6] = [
        Self::Fastest,
        Self::VeryFast,
        Self::Fast,
        Self::Medium,
        Self::Slow,
        Self::VerySlow,
    ];

    /// The obvhs parameters.
    pub fn params(self) -> obvhs::BvhBuildParams {
        use obvhs::BvhBuildParams as P;
        match self {
            Self::Fastest => P::fastest_build(),
            Self::VeryFast => P::very_fast_build(),
            Self::Fast => P::fast_build(),
            Self::Medium => P::medium_build(),
            Self::Slow => P::slow_build(),
            Self::VerySlow => P::very_slow_build(),
        }
    }

    /// The preset's function name in obvhs.
    pub fn name(self) -> &'static str {
        match self {
            Self::Fastest => "fastest_build",
            Self::VeryFast => "very_fast_build",
            Self::Fast => "fast_build",
            Self::Medium => "medium_build",
            Self::Slow => "slow_build",
            Self::VerySlow => "very_slow_build",
        }
    }

    /// Parse `fastest`, `very-fast`, `fast`, `medium`, `slow` or `very-slow` (a trailing
    /// `_build`/`-build` and underscores are accepted too).
    pub fn parse(s: &str) -> Option<Self> {
        let s = s.trim().to_ascii_lowercase().replace('_', "-");
        let s = s.strip_suffix("-build").unwrap_or(&s);
        Some(match s {
            "fastest" => Self::Fastest,
            "very-fast" => Self::VeryFast,
            "fast" => Self::Fast,
            "medium" => Self::Medium,
            "slow" => Self::Slow,
            "very-slow" => Self::VerySlow,
            _ => return None,
        })
    }
}

/// obvhs triangles and rays.
fn obvhs_tri(t: &[Vec3; 3]) -> obvhs::triangle::Triangle {
    let c = |v: Vec3| OVec3A::new(v.x, v.y, v.z);
    obvhs::triangle::Triangle {
        v0: c(t[0]),
        v1: c(t[1]),
        v2: c(t[2]),
    }
}

fn obvhs_ray(r: &WorldRay) -> obvhs::ray::Ray {
    let o = r.origin.as_vec3();
    obvhs::ray::Ray::new_inf(
        OVec3A::new(o.x, o.y, o.z),
        OVec3A::new(r.dir.x, r.dir.y, r.dir.z),
    )
}

/// An obvhs BVH ([`obvhs::cwbvh::CwBvh`] or [`obvhs::bvh2::Bvh2`]) with its triangles
/// reordered to the BVH's primitive order (as obvhs's `cornell_box_cwbvh` example does),
/// so each test reads `tris[id]` with no indirection.
pub struct Obvhs<B> {
    bvh: B,
    tris: Vec<obvhs::triangle::Triangle>,
}

/// obvhs's CwBvh (8-wide compressed nodes), built with `build_cwbvh_from_tris`.
pub type ObvhsCwBvh = Obvhs<obvhs::cwbvh::CwBvh>;
/// obvhs's Bvh2 (binary), built with `build_bvh2_from_tris`.
pub type ObvhsBvh2 = Obvhs<obvhs::bvh2::Bvh2>;

/// What both obvhs BVHs offer: their builder from triangles, the primitive order, and
/// closest-hit traversal (`ray_traverse`).
pub trait ObvhsTree: Sized {
    /// `build_*_from_tris` with `preset`.
    fn build(tris: &[obvhs::triangle::Triangle], preset: ObvhsPreset) -> Self;
    /// The BVH's primitive order (`primitive_indices`).
    fn order(&self) -> &[u32];
    /// `ray_traverse` with a closure intersecting primitive `id`.
    fn traverse(
        &self,
        ray: obvhs::ray::Ray,
        hit: &mut obvhs::ray::RayHit,
        f: impl FnMut(&obvhs::ray::Ray, usize) -> f32,
    ) -> bool;
}

impl ObvhsTree for obvhs::cwbvh::CwBvh {
    fn build(tris: &[obvhs::triangle::Triangle], preset: ObvhsPreset) -> Self {
        obvhs::cwbvh::builder::build_cwbvh_from_tris(
            tris,
            preset.params(),
            &mut Duration::default(),
        )
    }
    fn order(&self) -> &[u32] {
        &self.primitive_indices
    }
    #[inline(always)]
    fn traverse(
        &self,
        ray: obvhs::ray::Ray,
        hit: &mut obvhs::ray::RayHit,
        f: impl FnMut(&obvhs::ray::Ray, usize) -> f32,
    ) -> bool {
        self.ray_traverse(ray, hit, f)
    }
}

impl ObvhsTree for obvhs::bvh2::Bvh2 {
    fn build(tris: &[obvhs::triangle::Triangle], preset: ObvhsPreset) -> Self {
        obvhs::bvh2::builder::build_bvh2_from_tris(tris, preset.params(), &mut Duration::default())
    }
    fn order(&self) -> &[u32] {
        &self.primitive_indices
    }
    #[inline(always)]
    fn traverse(
        &self,
        ray: obvhs::ray::Ray,
        hit: &mut obvhs::ray::RayHit,
        f: impl FnMut(&obvhs::ray::Ray, usize) -> f32,
    ) -> bool {
        self.ray_traverse(ray, hit, f)
    }
}

impl<B: ObvhsTree> Obvhs<B> {
    /// Build over `soup` with `preset`, then reorder the triangles.
    pub fn build(soup: &[[Vec3; 3]], preset: ObvhsPreset) -> Self {
        let tris: Vec<_> = soup.iter().map(obvhs_tri).collect();
        let bvh = B::build(&tris, preset);
        let tris = bvh.order().iter().map(|&i| tris[i as usize]).collect();
        Self { bvh, tris }
    }

    /// Rays that hit, closest-hit traversal.
    pub fn hits(&self, rays: &[obvhs::ray::Ray]) -> u64 {
        rays.iter()
            .filter(|r| {
                let mut hit = obvhs::ray::RayHit::none();
                self.bvh
                    .traverse(**r, &mut hit, |ray, id| self.tris[id].intersect(ray))
            })
            .count() as u64
    }
}

/// A triangle for the bvh crate, with its box cached for the nearest-first early exit.
/// The crate's Möller–Trumbore culls back faces, and terrain triangles face down in the
/// soup's winding, so they are stored as (a, c, b).
pub struct BvhTri {
    a: Point3<f32>,
    b: Point3<f32>,
    c: Point3<f32>,
    aabb: bvh::aabb::Aabb<f32, 3>,
    node: usize,
}

impl bvh::aabb::Bounded<f32, 3> for BvhTri {
    fn aabb(&self) -> bvh::aabb::Aabb<f32, 3> {
        self.aabb
    }
}

impl bvh::bounding_hierarchy::BHShape<f32, 3> for BvhTri {
    fn set_bh_node_index(&mut self, i: usize) {
        self.node = i;
    }
    fn bh_node_index(&self) -> usize {
        self.node
    }
}

/// The soup as bvh-crate shapes.
pub fn bvh_shapes(soup: &[[Vec3; 3]]) -> Vec<BvhTri> {
    let p = |v: Vec3| Point3::new(v.x, v.y, v.z);
    soup.iter()
        .map(|t| {
            let (a, b, c) = (p(t[0]), p(t[2]), p(t[1]));
            BvhTri {
                a,
                b,
                c,
                aabb: bvh::aabb::Aabb::with_bounds(a.inf(&b).inf(&c), a.sup(&b).sup(&c)),
                node: 0,
            }
        })
        .collect()
}

/// bvh 0.13's `Bvh`, queried with its nearest-first iterator
/// (`nearest_traverse_iterator`, shapes in order of where the ray enters their boxes)
/// and stopped at the first shape whose box the ray enters beyond the best hit so far:
/// the closest-hit use its docs describe.
pub struct BvhCrate {
    bvh: bvh::bvh::Bvh<f32, 3>,
    shapes: Vec<BvhTri>,
}

impl BvhCrate {
    /// Build over `soup` on one thread (`Bvh::build`) or with the crate's rayon build
    /// (`Bvh::build_par`).
    pub fn build(soup: &[[Vec3; 3]], parallel: bool) -> Self {
        use bvh::bounding_hierarchy::BoundingHierarchy;
        let mut shapes = bvh_shapes(soup);
        let bvh = if parallel {
            bvh::bvh::Bvh::build_par(&mut shapes)
        } else {
            bvh::bvh::Bvh::build(&mut shapes)
        };
        Self { bvh, shapes }
    }

    /// The rays in the crate's type.
    pub fn rays(rays: &[WorldRay]) -> Vec<bvh::ray::Ray<f32, 3>> {
        rays.iter()
            .map(|r| {
                let o = r.origin.as_vec3();
                bvh::ray::Ray::new(
                    Point3::new(o.x, o.y, o.z),
                    Vector3::new(r.dir.x, r.dir.y, r.dir.z),
                )
            })
            .collect()
    }

    /// Distance to the closest hit of `r`, if any.
    pub fn closest(&self, r: &bvh::ray::Ray<f32, 3>) -> Option<f32> {
        let mut best = f32::INFINITY;
        for s in self.bvh.nearest_traverse_iterator(r, &self.shapes) {
            match r.intersection_slice_for_aabb(&s.aabb) {
                Some((entry, _)) if entry > best => break,
                _ => {}
            }
            best = best.min(r.intersects_triangle(&s.a, &s.b, &s.c).distance);
        }
        best.is_finite().then_some(best)
    }

    /// Rays that hit.
    pub fn hits(&self, rays: &[bvh::ray::Ray<f32, 3>]) -> u64 {
        rays.iter().filter(|r| self.closest(r).is_some()).count() as u64
    }
}

/// parry3d 0.31's `HeightField` over the same heights and cell split (every cell marked
/// `ZIGZAG_SUBDIVISION`, parry's name for the (x,z)–(x+1,z+1) diagonal), ray cast with
/// `RayCast::cast_local_ray` (its cell-walking heightfield cast).
pub struct ParryHeightField {
    hf: parry3d::shape::HeightField,
    /// World position of the parry field's centre (its local origin).
    center: Vec3,
}

impl ParryHeightField {
    /// Build from `hf`.
    pub fn new(hf: &Heightfield) -> Self {
        use parry3d::shape::HeightFieldCellStatus;
        let (w, d) = (hf.width() as usize, hf.depth() as usize);
        // Row index along z, column along x.
        let heights = parry3d::utils::Array2::from_fn(d, w, |i, j| hf.get(j as u32, i as u32));
        let (ex, ez) = hf.extent();
        let mut field =
            parry3d::shape::HeightField::new(heights, parry3d::math::Vector::new(ex, 1.0, ez));
        for i in 0..d - 1 {
            for j in 0..w - 1 {
                field.set_cell_status(i, j, HeightFieldCellStatus::ZIGZAG_SUBDIVISION);
            }
        }
        let o = hf.origin().as_vec3();
        Self {
            hf: field,
            center: o + Vec3::new(ex * 0.5, 0.0, ez * 0.5),
        }
    }

    /// The rays in the field's local frame.
    pub fn rays(&self, rays: &[WorldRay]) -> Vec<parry3d::query::Ray> {
        rays.iter()
            .map(|r| {
                let o = r.origin.as_vec3() - self.center;
                parry3d::query::Ray::new(
                    parry3d::math::Vector::new(o.x, o.y, o.z),
                    parry3d::math::Vector::new(r.dir.x, r.dir.y, r.dir.z),
                )
            })
            .collect()
    }

    /// Rays that hit.
    pub fn hits(&self, rays: &[parry3d::query::Ray]) -> u64 {
        use parry3d::query::RayCast;
        rays.iter()
            .filter(|r| self.hf.cast_local_ray(r, f32::MAX, true).is_some())
            .count() as u64
    }
}

/// Terrane's general triangle-mesh BLAS ([`Blas`], the one game meshes use) over a soup,
/// 4-wide traversal ([`Blas::closest_hit_wide`]).
pub struct TerraneSoup {
    blas: Blas,
}

impl TerraneSoup {
    /// Build over `soup` with the default parameters.
    pub fn build(soup: &[[Vec3; 3]]) -> Self {
        Self {
            blas: Blas::build(soup, BuildParams::default()).expect("finite soup"),
        }
    }

    /// The rays in the BLAS's type (rays with a zero direction are dropped; the bench's
    /// rays have none).
    pub fn rays(rays: &[WorldRay]) -> Vec<Ray> {
        rays.iter()
            .filter_map(|r| Ray::new(r.origin.as_vec3(), r.dir).ok())
            .collect()
    }

    /// Rays that hit.
    pub fn hits(&self, rays: &[Ray]) -> u64 {
        rays.iter()
            .filter(|r| matches!(self.blas.closest_hit_wide(r), Ok(Some(_))))
            .count() as u64
    }
}

/// obvhs's rays for `rays`.
pub fn obvhs_rays(rays: &[WorldRay]) -> Vec<obvhs::ray::Ray> {
    rays.iter().map(obvhs_ray).collect()
}
