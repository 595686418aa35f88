//! Closest-hit and any-hit traversal: stackless (skip indices) and near-first (stack).

use super::node::{Blas, BlasHit, BvhNode};
use crate::math::{Ray, RayError};
use crate::spatial::triangle::WatertightRay;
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

/// Stackless walk of a depth-first node array along skip indices: descend into a node
/// whose box the ray enters within `[t_min, *t_max]`, skip its subtree otherwise; `leaf`
/// may shrink `t_max` and returns true to stop. Shared by the BLAS and the picker's TLAS.
#[inline]
pub(crate) fn walk(
    nodes: &[BvhNode],
    br: &BoxRay,
    t_min: f32,
    t_max: &mut f32,
    mut leaf: impl FnMut(&BvhNode, &mut f32) -> bool,
) {
    let mut i = 0usize;
    while i < nodes.len() {
        let n = &nodes[i];
        let entered = br.enter(n, t_min, *t_max).is_some();
        if entered && !n.is_leaf() {
            i += 1;
            continue;
        }
        if entered && leaf(n, t_max) {
            return;
        }
        i = n.skip as usize;
    }
}

impl Blas {
    #[inline]
    fn leaf_hit(
        &self,
        n: &BvhNode,
        wr: &WatertightRay,
        t_min: f32,
        best: &mut Option<BlasHit>,
        t_max: &mut f32,
    ) {
        let (first, count) = n.leaf_range();
        for k in first..first + count {
            let [a, b, c] = self.tris[k];
            if let Some(h) = wr.intersect(a, b, c, t_min, *t_max) {
                let tri = self.tri_ids[k];
                // Equal t (a shared edge): keep the lower triangle id, deterministic.
                if h.t < *t_max || best.is_none_or(|b| tri < b.triangle) {
                    *t_max = h.t;
                    *best = Some(BlasHit {
                        t: h.t,
                        u: h.u,
                        v: h.v,
                        triangle: tri,
                        slot: k as u32,
                    });
                }
            }
        }
    }

    /// Closest hit of `ray` (stackless traversal along skip indices). `Ok(None)` when the
    /// ray misses; an error for a zero/NaN/infinite ray.
    pub fn closest_hit(&self, ray: &Ray) -> Result<Option<BlasHit>, RayError> {
        ray.validate()?;
        Ok(self.closest_stackless(ray))
    }

    /// Closest hit with a near-first traversal and an explicit stack (kept to compare
    /// against [`Blas::closest_hit`]); same results.
    pub fn closest_hit_stack(&self, ray: &Ray) -> Result<Option<BlasHit>, RayError> {
        ray.validate()?;
        Ok(self.closest_stack(ray))
    }

    /// Whether anything is hit within the ray's interval (occlusion test; stops at the
    /// first hit).
    pub fn any_hit(&self, ray: &Ray) -> Result<bool, RayError> {
        ray.validate()?;
        Ok(self.any(ray))
    }

    /// [`Blas::closest_hit`] for a ray already validated.
    pub(crate) fn closest_stackless(&self, ray: &Ray) -> Option<BlasHit> {
        let br = BoxRay::new(ray);
        let wr = WatertightRay::new(ray);
        let mut best = None;
        let mut t_max = ray.t_max;
        walk(&self.nodes, &br, ray.t_min, &mut t_max, |n, t_max| {
            self.leaf_hit(n, &wr, ray.t_min, &mut best, t_max);
            false
        });
        best
    }

    /// [`Blas::closest_hit_stack`] for a ray already validated.
    pub(crate) fn closest_stack(&self, ray: &Ray) -> Option<BlasHit> {
        if self.nodes.is_empty() {
            return None;
        }
        let br = BoxRay::new(ray);
        let wr = WatertightRay::new(ray);
        let mut best = None;
        let mut t_max = ray.t_max;
        let nodes = &self.nodes;
        let mut stack = [(0u32, 0f32); 64];
        let mut sp = 0usize;
        let t0 = br.enter(&nodes[0], ray.t_min, t_max)?;
        stack[0] = (0, t0);
        sp += 1;
        while sp > 0 {
            sp -= 1;
            let (i, t_enter) = stack[sp];
            if t_enter > t_max * FAR_SCALE {
                continue;
            }
            let n = &nodes[i as usize];
            if n.is_leaf() {
                self.leaf_hit(n, &wr, ray.t_min, &mut best, &mut t_max);
                continue;
            }
            let l = i + 1;
            let r = nodes[l as usize].skip;
            let tl = br.enter(&nodes[l as usize], ray.t_min, t_max);
            let tr = br.enter(&nodes[r as usize], ray.t_min, t_max);
            if sp + 2 > stack.len() {
                // Deeper than the stack: finish this ray without one (same result).
                return self.closest_stackless(ray);
            }
            match (tl, tr) {
                (Some(a), Some(b)) => {
                    // Push the far child first so the near one is popped next.
                    let (near, far) = if a <= b {
                        ((l, a), (r, b))
                    } else {
                        ((r, b), (l, a))
                    };
                    stack[sp] = far;
                    stack[sp + 1] = near;
                    sp += 2;
                }
                (Some(a), None) => {
                    stack[sp] = (l, a);
                    sp += 1;
                }
                (None, Some(b)) => {
                    stack[sp] = (r, b);
                    sp += 1;
                }
                (None, None) => {}
            }
        }
        best
    }

    /// [`Blas::any_hit`] for a ray already validated.
    pub(crate) fn any(&self, ray: &Ray) -> bool {
        let br = BoxRay::new(ray);
        let wr = WatertightRay::new(ray);
        let mut found = false;
        let mut t_max = ray.t_max;
        walk(&self.nodes, &br, ray.t_min, &mut t_max, |n, t_max| {
            let (first, count) = n.leaf_range();
            found = self.tris[first..first + count]
                .iter()
                .any(|[a, b, c]| wr.intersect(*a, *b, *c, ray.t_min, *t_max).is_some());
            found
        });
        found
    }
}
