//! Closest-hit and any-hit traversal: stackless (skip indices) and near-first (stack).

use super::blas::{Blas, BlasHit};
use super::node::BvhNode;
use super::ray::{BoxRay, FAR_SCALE};
use crate::hint::prefetch;
use crate::math::{Ray, RayError};
use crate::spatial::triangle::WatertightRay;
use glam::Vec3;

/// Stackless walk of the subtree of node `root` of a depth-first node array along skip
/// indices: descend into a node whose box the ray enters within `[t_min, *t_max]`, skip
/// its subtree otherwise; `leaf` may shrink `t_max` and returns true to stop (then the
/// walk returns true). Shared by the BLAS and the picker's TLAS.
#[inline]
pub(crate) fn walk(
    nodes: &[BvhNode],
    root: usize,
    br: &BoxRay,
    t_min: f32,
    t_max: &mut f32,
    leaf: &mut impl FnMut(&BvhNode, &mut f32) -> bool,
) -> bool {
    let Some(end) = nodes.get(root).map(|n| n.skip as usize) else {
        return false;
    };
    let mut i = root;
    while i < end {
        let n = &nodes[i];
        let entered = br.enter(n, t_min, *t_max).is_some();
        if entered && !n.is_leaf() {
            i += 1;
            continue;
        }
        if entered && leaf(n, t_max) {
            return true;
        }
        i = n.skip as usize;
    }
    false
}

/// Stackless walk over the nodes whose (closed) boxes overlap `[min, max]`, calling
/// `leaf(first, count)` for every such leaf in depth-first order.
pub(crate) fn walk_boxes(
    nodes: &[BvhNode],
    min: Vec3,
    max: Vec3,
    mut leaf: impl FnMut(usize, usize),
) {
    let mut i = 0usize;
    while i < nodes.len() {
        let n = &nodes[i];
        let overlaps = n.min_v().cmple(max).all() && n.max_v().cmpge(min).all();
        if overlaps && !n.is_leaf() {
            i += 1;
            continue;
        }
        if overlaps {
            let (first, count) = n.leaf_range();
            leaf(first, count);
        }
        i = n.skip as usize;
    }
}

/// Near-first walk with an explicit stack: of the two children the ray enters, the one
/// entered first is visited first, and a node whose entry lies beyond the current
/// `t_max` is dropped, so closest-hit searches stop early. Same contract as [`walk`];
/// a subtree deeper than the fixed stack is finished with the stackless walk.
#[inline]
pub(crate) fn walk_near_first(
    nodes: &[BvhNode],
    br: &BoxRay,
    t_min: f32,
    t_max: &mut f32,
    leaf: &mut impl FnMut(&BvhNode, &mut f32) -> bool,
) -> bool {
    let Some(t0) = nodes.first().and_then(|n| br.enter(n, t_min, *t_max)) else {
        return false;
    };
    let mut stack = [(0u32, 0f32); 64];
    stack[0] = (0, t0);
    let mut sp = 1usize;
    while sp > 0 {
        sp -= 1;
        let (i, t_enter) = stack[sp];
        if t_enter > *t_max * FAR_SCALE {
            continue;
        }
        let n = &nodes[i as usize];
        if n.is_leaf() {
            if leaf(n, t_max) {
                return true;
            }
            continue;
        }
        if sp + 2 > stack.len() {
            if walk(nodes, i as usize, br, t_min, t_max, leaf) {
                return true;
            }
            continue;
        }
        let l = i + 1;
        let r = nodes[l as usize].skip;
        let tl = br.enter(&nodes[l as usize], t_min, *t_max);
        let tr = br.enter(&nodes[r as usize], t_min, *t_max);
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
    false
}

/// Walk a depth-first node array from the root with either binary walk: near-first
/// with a stack, or stackless along skip indices (same contract as [`walk`]).
#[inline]
pub(crate) fn walk_binary(
    nodes: &[BvhNode],
    br: &BoxRay,
    t_min: f32,
    t_max: &mut f32,
    near_first: bool,
    leaf: &mut impl FnMut(&BvhNode, &mut f32) -> bool,
) -> bool {
    if near_first {
        walk_near_first(nodes, br, t_min, t_max, leaf)
    } else {
        walk(nodes, 0, br, t_min, t_max, leaf)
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
        self.leaf_prims(n.prims, wr, t_min, best, t_max)
    }

    #[inline]
    fn leaf_prims(
        &self,
        prims: u32,
        wr: &WatertightRay,
        t_min: f32,
        best: &mut Option<BlasHit>,
        t_max: &mut f32,
    ) {
        let (first, count) = ((prims & 0x00FF_FFFF) as usize, (prims >> 24) as usize);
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
        self.closest_with(ray, false)
    }

    /// [`Blas::closest_hit_stack`] for a ray already validated.
    pub(crate) fn closest_stack(&self, ray: &Ray) -> Option<BlasHit> {
        self.closest_with(ray, true)
    }

    #[inline]
    fn closest_with(&self, ray: &Ray, near_first: bool) -> Option<BlasHit> {
        let br = BoxRay::new(ray);
        let wr = WatertightRay::new(ray);
        let mut best = None;
        let mut t_max = ray.t_max;
        let mut leaf = |n: &BvhNode, t_max: &mut f32| {
            self.leaf_hit(n, &wr, ray.t_min, &mut best, t_max);
            false
        };
        walk_binary(
            &self.nodes,
            &br,
            ray.t_min,
            &mut t_max,
            near_first,
            &mut leaf,
        );
        best
    }

    /// Closest hit through the 4-wide form of the tree (near-first, four boxes per SIMD
    /// test); same results as [`Blas::closest_hit`].
    pub fn closest_hit_wide(&self, ray: &Ray) -> Result<Option<BlasHit>, RayError> {
        ray.validate()?;
        Ok(self.closest_wide(ray))
    }

    /// [`Blas::closest_hit_wide`] for a ray already validated.
    #[inline]
    pub(crate) fn closest_wide(&self, ray: &Ray) -> Option<BlasHit> {
        let br = BoxRay::new(ray);
        let wr = WatertightRay::new(ray);
        let mut best = None;
        let mut t_max = ray.t_max;
        let tris = self.tris.as_ptr() as *const u8;
        self.wide.walk(
            &br,
            ray.t_min,
            &mut t_max,
            &mut |prims, t_max| {
                self.leaf_prims(prims, &wr, ray.t_min, &mut best, t_max);
                false
            },
            |prims| {
                let (first, count) = ((prims & 0x00FF_FFFF) as usize, (prims >> 24) as usize);
                let start = tris.wrapping_add(first * 36);
                for line in (0..count * 36).step_by(64) {
                    prefetch(start.wrapping_add(line));
                }
                prefetch(start.wrapping_add(count * 36 - 1));
            },
        );
        best
    }

    /// [`Blas::any_hit`] for a ray already validated.
    pub(crate) fn any(&self, ray: &Ray) -> bool {
        let br = BoxRay::new(ray);
        let wr = WatertightRay::new(ray);
        let mut t_max = ray.t_max;
        walk(
            &self.nodes,
            0,
            &br,
            ray.t_min,
            &mut t_max,
            &mut |n, t_max| {
                let (first, count) = n.leaf_range();
                self.tris[first..first + count]
                    .iter()
                    .any(|[a, b, c]| wr.intersect(*a, *b, *c, ray.t_min, *t_max).is_some())
            },
        )
    }
}
