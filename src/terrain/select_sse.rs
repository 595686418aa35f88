//! Screen-space-error selection under a hard node budget.
//!
//! A best-first traversal: the current cut (the nodes that would be drawn) starts as the
//! root; the cut node with the largest projected error `ρ = ε·H / (2·d·tan(fov/2))` is
//! split into its children until every node is within `max_pixel_error` or a split
//! would exceed `node_budget`. Children are frustum-culled as they are created (with the
//! parent's plane mask), so culling and refinement are one traversal. Before a node is
//! split, any edge-neighbour one level coarser is split first, so neighbouring nodes
//! never differ by more than one level (a restricted quadtree).
//!
//! Per-node state lives in one dense array indexed by [`QuadTree::node_index`] and
//! stamped with a frame counter, so nothing is cleared or hashed per frame.
//!
//! When the budget is not reached, the order of refinement does not matter: the result
//! is the least set of splits closed under "split every node over the error bound" and
//! "split a coarser neighbour before its neighbour", which is unique. So a first pass
//! refines in stack order (O(1) per node); only when that pass runs into the budget is
//! the selection redone in largest-error-first order with a binary heap. Both passes
//! are deterministic functions of the inputs (no state carries over between frames).

use super::context::{Rect, SelectCtx};
use super::quadtree::{ChildBoxes, NodeId};
use super::selection::{LodSelection, LodSettings, LodStats};
use super::sse_scratch::{NodeState, SseScratch, IN_CUT, SPLIT};
use crate::math::{frustum::ALL_PLANES, Aabb3, Containment, PlaneMask};
use glam::Vec4;

/// A visible child found by `Sse::classify_children`: (node, planes it still crosses,
/// dense index, pixel error).
type VisibleChild = (NodeId, PlaneMask, usize, f32);

struct Sse<'a, 'b> {
    ctx: &'a SelectCtx<'b>,
    budget: u32,
    max_pixel_error: f32,
    sc: &'a mut SseScratch,
    stats: &'a mut LodStats,
}

pub(crate) fn select_sse(ctx: &SelectCtx<'_>, s: &LodSettings, out: &mut LodSelection) {
    let tree = ctx.tree;
    let mut sc = std::mem::take(&mut out.scratch);
    out.stats.node_budget = s.node_budget;
    let initial = out.stats;
    let root = tree.root();
    let mut visible = false;
    for use_heap in [false, true] {
        out.stats = initial;
        sc.begin(tree, use_heap);
        let mut st = Sse {
            ctx,
            budget: s.node_budget,
            max_pixel_error: s.max_pixel_error,
            sc: &mut sc,
            stats: &mut out.stats,
        };
        let Some((mask, aabb, idx)) = st.classify(root, ALL_PLANES) else {
            break;
        };
        visible = true;
        if st.budget == 0 {
            st.stats.budget_hit = true;
            break;
        }
        st.insert(root, idx, mask, &aabb);
        // Only nodes above the error bound are queued, so the loop ends when the queue
        // is empty or the budget stops a split.
        let mut hit = false;
        while let Some(key) = st.sc.pop() {
            let n = NodeId::from_key(key);
            if !st.sc.in_cut(tree.node_index(n)) {
                continue; // split earlier as a forced neighbour
            }
            if !st.split(n) {
                hit = true;
                break;
            }
        }
        if hit && use_heap {
            st.stats.budget_hit = true;
        }
        if !hit || use_heap {
            break;
        }
    }
    if visible && s.node_budget > 0 {
        out.nodes.reserve(sc.count);
        emit(ctx, &sc, root, out);
    }
    out.scratch = sc;
}

/// Depth-first output of the cut.
fn emit(ctx: &SelectCtx<'_>, sc: &SseScratch, n: NodeId, out: &mut LodSelection) {
    let Some(&ns) = sc.get(ctx.tree.node_index(n)) else {
        return;
    };
    if ns.state & 3 == SPLIT {
        for q in 0..4u8 {
            if ns.state & (16 << q) != 0 {
                emit(ctx, sc, n.child(q), out);
            }
        }
        return;
    }
    let rect = ctx.tree.cell_rect(n);
    let aabb = ctx.tree.aabb_of(n, rect);
    let q = ctx.existing_quadrants(n, rect);
    ctx.push_node(n, rect, &aabb, q, [f32::INFINITY; 2], ns.rho, out);
}

impl Sse<'_, '_> {
    /// Frustum-test a node; `None` when culled, else the planes it still crosses, its
    /// box and its dense index.
    #[inline]
    fn classify(&mut self, n: NodeId, mask: PlaneMask) -> Option<(PlaneMask, Aabb3, usize)> {
        let level = n.level as usize;
        self.stats.visited += 1;
        self.stats.visited_per_level[level] += 1;
        let tree = self.ctx.tree;
        let idx = tree.node_index(n);
        let aabb = tree.aabb_at(idx, tree.cell_rect(n));
        if mask == 0 {
            return Some((0, aabb, idx));
        }
        let (c, m) = self.ctx.frustum.classify_masked(&aabb, mask);
        if c == Containment::Outside {
            self.stats.culled += 1;
            self.stats.culled_per_level[level] += 1;
            None
        } else {
            Some((m, aabb, idx))
        }
    }

    #[inline]
    fn insert(&mut self, n: NodeId, idx: usize, mask: PlaneMask, aabb: &Aabb3) {
        let rho = self.ctx.pixel_error(n, aabb);
        self.insert_with(n, idx, mask, rho);
    }

    /// [`Sse::insert`] with the node's pixel error already computed.
    #[inline]
    fn insert_with(&mut self, n: NodeId, idx: usize, mask: PlaneMask, rho: f32) {
        self.sc.nodes[idx] = NodeState {
            rho,
            stamp: self.sc.generation,
            state: IN_CUT,
            mask,
        };
        self.sc.count += 1;
        if rho > self.max_pixel_error {
            if self.sc.use_heap {
                self.sc.heap.push((rho.to_bits(), !n.key()));
            } else {
                self.sc.stack.push(n.key());
            }
        }
    }

    /// Split `n` (in the cut) into its visible children, first splitting coarser edge
    /// neighbours. Returns false, leaving `n` in the cut, when the budget forbids it.
    fn split(&mut self, n: NodeId) -> bool {
        if n.level == 0 {
            return false;
        }
        let tree = self.ctx.tree;
        if (n.level as u32) + 1 < tree.levels() {
            // Of the four edge neighbours, two are siblings (same parent, never coarser);
            // only the ones across the parent's edges can be one level coarser.
            let (dx, dz) = tree.level_dims(n.level as u32);
            let nx = if n.x & 1 == 0 {
                n.x.wrapping_sub(1)
            } else {
                n.x + 1
            };
            let nz = if n.z & 1 == 0 {
                n.z.wrapping_sub(1)
            } else {
                n.z + 1
            };
            for (x, z) in [(nx, n.z), (n.x, nz)] {
                if x >= dx || z >= dz {
                    continue;
                }
                let p = NodeId {
                    level: n.level,
                    x,
                    z,
                }
                .parent();
                if self.sc.in_cut(tree.node_index(p)) && !self.split(p) {
                    return false;
                }
            }
        }
        let idx = tree.node_index(n);
        let mask = self.sc.nodes[idx].mask;
        let rect = tree.cell_rect(n);
        let existing = self.ctx.existing_quadrants(n, rect);
        let (visible, count, vis) = self.classify_children(n, rect, existing, mask);
        if self.sc.count - 1 + count > self.budget as usize {
            return false;
        }
        self.sc.count -= 1;
        self.sc.nodes[idx].state = SPLIT | vis << 4;
        for &(c, m, ci, rho) in &visible[..count] {
            self.insert_with(c, ci, m, rho);
        }
        true
    }

    /// Frustum-test the existing children of `n` (quadrant bits `existing`) in one SIMD
    /// pass ([`crate::math::Frustum::classify4_masked`], lane by lane the scalar test)
    /// and measure their projected errors. Returns the visible ones in quadrant order as
    /// (node, planes still crossed, dense index, pixel error), their count and their
    /// quadrant bits.
    #[inline]
    fn classify_children(
        &mut self,
        n: NodeId,
        rect: Rect,
        existing: u8,
        mask: PlaneMask,
    ) -> ([VisibleChild; 4], usize, u8) {
        let tree = self.ctx.tree;
        let level = n.level as usize - 1;
        let ChildBoxes { lo, hi, idx, .. } = tree.child_boxes(n, rect, existing);
        let n_existing = existing.count_ones();
        self.stats.visited += n_existing;
        self.stats.visited_per_level[level] += n_existing;
        let (outside, masks) = if mask != 0 {
            self.ctx.frustum.classify4_masked(lo, hi, mask)
        } else {
            (0, [0; 4])
        };
        let culled = outside & existing as u32;
        self.stats.culled += culled.count_ones();
        self.stats.culled_per_level[level] += culled.count_ones();
        // Squared camera–box distances as `Aabb3::distance_squared_to_point` computes them.
        let cam = self.ctx.cam;
        let cam = [cam.x, cam.y, cam.z].map(Vec4::splat);
        let d = [0, 1, 2].map(|a| (lo[a] - cam[a]).max(cam[a] - hi[a]).max(Vec4::ZERO));
        let dist_sq = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).to_array();
        let mut visible: [VisibleChild; 4] = [(n, 0, 0, 0.0); 4];
        let (mut count, mut vis) = (0usize, 0u8);
        for q in 0..4 {
            if existing & (1 << q) != 0 && culled & (1 << q) == 0 {
                let (c, ci) = (n.child(q as u8), idx[q]);
                let rho = self.ctx.pixel_error_at(c, dist_sq[q]);
                visible[count] = (c, masks[q], ci, rho);
                count += 1;
                vis |= 1 << q;
            }
        }
        (visible, count, vis)
    }
}
