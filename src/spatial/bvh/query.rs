//! Box queries: the triangles that overlap an axis-aligned box.

use super::blas::Blas;
use super::traverse::walk_boxes;
use crate::spatial::triangle_box::triangle_overlaps_box;
use glam::{DVec3, Vec3};

impl Blas {
    /// Input indices (as given to [`Blas::build`]) of the triangles that overlap the
    /// closed box `[min, max]` (exact test in f64), ascending. Empty when `min > max` on
    /// an axis or a bound is NaN.
    pub fn triangles_in_box(&self, min: Vec3, max: Vec3) -> Vec<u32> {
        let mut out = Vec::new();
        self.for_each_in_box(min.as_dvec3(), max.as_dvec3(), |id, _| out.push(id));
        out.sort_unstable();
        out
    }

    /// Call `f(input index, vertices)` for every triangle that overlaps the f64 box
    /// `[min, max]` (exact test), in leaf order.
    pub(crate) fn for_each_in_box(
        &self,
        min: DVec3,
        max: DVec3,
        mut f: impl FnMut(u32, &[Vec3; 3]),
    ) {
        let (cmin, cmax) = outward_f32(min, max);
        self.for_each_candidate(cmin, cmax, |id, t| {
            if triangle_overlaps_box(t.map(|v| v.as_dvec3()), min, max) {
                f(id, t);
            }
        });
    }

    /// Call `f(input index, vertices)` for every triangle in a leaf whose box overlaps
    /// `[min, max]` (a superset of the overlapping triangles; callers test exactly).
    pub(crate) fn for_each_candidate(
        &self,
        min: Vec3,
        max: Vec3,
        mut f: impl FnMut(u32, &[Vec3; 3]),
    ) {
        if !(min.cmple(max).all()) {
            return;
        }
        walk_boxes(&self.nodes, min, max, |first, count| {
            for k in first..first + count {
                f(self.tri_ids[k], &self.tris[k]);
            }
        });
    }
}

/// An f32 box containing the f64 box `[min, max]` (each bound rounded outward).
pub(crate) fn outward_f32(min: DVec3, max: DVec3) -> (Vec3, Vec3) {
    let lo = |v: f64| {
        let f = v as f32;
        if (f as f64) > v {
            f.next_down()
        } else {
            f
        }
    };
    let hi = |v: f64| {
        let f = v as f32;
        if (f as f64) < v {
            f.next_up()
        } else {
            f
        }
    };
    (
        Vec3::new(lo(min.x), lo(min.y), lo(min.z)),
        Vec3::new(hi(max.x), hi(max.y), hi(max.z)),
    )
}
