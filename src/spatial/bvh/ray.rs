//! The slab test's per-ray constants, shared by the binary and wide traversals.

use super::node::BvhNode;
use crate::math::Ray;
use glam::Vec3;

/// Per-ray constants of the slab test.
pub(crate) struct BoxRay {
    org: Vec3,
    inv: Vec3,
    /// Lanes where the direction is exactly zero: the ray is inside that slab for all
    /// `t` or never, decided by the origin alone (no `0 · ∞`).
    zero: glam::BVec3,
    any_zero: bool,
}

/// `1 + 2γ₃` (Ize 2013): scaling the far distance by it keeps the slab test
/// conservative under f32 rounding, so no box that the exact ray touches is skipped.
pub(crate) const FAR_SCALE: f32 = 1.0 + 2.0 * (3.0 * f32::EPSILON / (1.0 - 3.0 * f32::EPSILON));

impl BoxRay {
    pub(crate) fn new(ray: &Ray) -> Self {
        let zero = ray.dir.cmpeq(Vec3::ZERO);
        Self {
            org: ray.origin,
            inv: Vec3::select(zero, Vec3::ZERO, ray.dir.recip()),
            zero,
            any_zero: zero.any(),
        }
    }

    /// Origin, reciprocal direction (0 in zero lanes) and the zero lanes.
    pub(crate) fn parts(&self) -> (Vec3, Vec3, glam::BVec3) {
        (self.org, self.inv, self.zero)
    }

    /// Entry distance into the node's box within `[t_min, t_max]`, if any.
    #[inline]
    pub(crate) fn enter(&self, n: &BvhNode, t_min: f32, t_max: f32) -> Option<f32> {
        let (bmin, bmax) = (n.min_v(), n.max_v());
        let t1 = (bmin - self.org) * self.inv;
        let t2 = (bmax - self.org) * self.inv;
        let mut lo = t1.min(t2);
        let mut hi = t1.max(t2);
        if self.any_zero {
            let inside = self.org.cmpge(bmin) & self.org.cmple(bmax);
            if (self.zero & !inside).any() {
                return None;
            }
            lo = Vec3::select(self.zero, Vec3::NEG_INFINITY, lo);
            hi = Vec3::select(self.zero, Vec3::INFINITY, hi);
        }
        let near = lo.max_element().max(t_min);
        let far = hi.min_element().min(t_max) * FAR_SCALE;
        (near <= far).then_some(near)
    }
}
