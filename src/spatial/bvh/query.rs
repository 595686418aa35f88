//! Box queries: the triangles that overlap an axis-aligned box.

use super::node::Blas;
use super::traverse::walk_boxes;
use crate::spatial::triangle_box::triangle_overlaps_box;
use glam::{DVec3, Vec3};

impl Blas {
    /// Input indices (as given to [`Blas::build`]) of the triangles that overlap the
    /// closed box `[min, max]` (exact test in f64), ascending. Empty when `min > max` on
    /// an axis or a bound is NaN.
    pub fn triangles_in_box(&self, min: Vec3, max: Vec3) -> Vec<u32> {
        let mut out = Vec::new();
        self.for_each_in_box(min, max, |id, _| out.push(id));
        out.sort_unstable();
        out
    }

    /// Call `f(input index, vertices)` for every triangle that overlaps `[min, max]`,
    /// in leaf order.
    pub(crate) fn for_each_in_box(&self, min: Vec3, max: Vec3, mut f: impl FnMut(u32, &[Vec3; 3])) {
        if !(min.cmple(max).all()) {
            return;
        }
        let (dmin, dmax) = (min.as_dvec3(), max.as_dvec3());
        walk_boxes(&self.nodes, min, max, |first, count| {
            for k in first..first + count {
                let t = &self.tris[k];
                let d: [DVec3; 3] = t.map(|v| v.as_dvec3());
                if triangle_overlaps_box(d, dmin, dmax) {
                    f(self.tri_ids[k], t);
                }
            }
        });
    }
}
