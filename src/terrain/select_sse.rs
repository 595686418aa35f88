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
//! Per-node state lives in dense arrays indexed by [`QuadTree::node_index`] and stamped
//! with a frame counter, so nothing is cleared or hashed per frame.

use super::context::SelectCtx;
use super::quadtree::{NodeId, QuadTree};
use super::selection::{LodSelection, LodSettings, LodStats};
use crate::math::{frustum::ALL_PLANES, Aabb3, Containment, PlaneMask};
use glam::Vec3;
use std::collections::BinaryHeap;

const IN_CUT: u8 = 1;
const SPLIT: u8 = 2;

#[derive(Clone, Copy, Debug, Default)]
struct NodeState {
    rho: f32,
    /// `IN_CUT` or `SPLIT` (valid only when the stamp matches).
    state: u8,
    /// Planes the node still crosses (its children must test them).
    mask: PlaneMask,
    /// For split nodes: which children were visible (and so inserted).
    vis: u8,
}

/// Reusable allocations for SSE selection.
#[derive(Clone, Debug, Default)]
pub(crate) struct SseScratch {
    stamp: Vec<u32>,
    nodes: Vec<NodeState>,
    generation: u32,
    /// (ρ bits, !key): ρ ≥ 0 so its bits order like the value; ties pop the smaller key.
    heap: BinaryHeap<(u32, u64)>,
    count: usize,
}

impl SseScratch {
    fn begin(&mut self, tree: &QuadTree) {
        let n = tree.node_count();
        if self.stamp.len() != n {
            self.stamp = vec![0; n];
            self.nodes = vec![NodeState::default(); n];
            self.generation = 0;
        }
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.stamp.fill(0);
            self.generation = 1;
        }
        self.heap.clear();
        self.count = 0;
    }

    #[inline]
    fn get(&self, idx: usize) -> Option<&NodeState> {
        (self.stamp[idx] == self.generation).then(|| &self.nodes[idx])
    }

    #[inline]
    fn in_cut(&self, idx: usize) -> bool {
        self.get(idx).is_some_and(|s| s.state == IN_CUT)
    }
}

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
    sc.begin(tree);
    out.stats.node_budget = s.node_budget;
    let mut st = Sse {
        ctx,
        budget: s.node_budget,
        max_pixel_error: s.max_pixel_error,
        sc: &mut sc,
        stats: &mut out.stats,
    };
    let root = tree.root();
    if let Some((mask, aabb)) = st.classify(root, ALL_PLANES) {
        if st.budget == 0 {
            st.stats.budget_hit = true;
        } else {
            st.insert(root, mask, &aabb);
            // Only nodes above the error bound are queued, so the loop ends when the
            // queue is empty or the budget stops a split.
            while let Some((_, nk)) = st.sc.heap.pop() {
                let n = NodeId::from_key(!nk);
                if !st.sc.in_cut(tree.node_index(n)) {
                    continue; // split earlier as a forced neighbour
                }
                if !st.split(n) {
                    st.stats.budget_hit = true;
                    break;
                }
            }
        }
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
    if ns.state == SPLIT {
        for q in 0..4u8 {
            if ns.vis & (1 << q) != 0 {
                emit(ctx, sc, n.child(q), out);
            }
        }
        return;
    }
    let aabb = ctx.tree.node_aabb(n);
    let q = ctx.existing_quadrants(n);
    out.nodes
        .push(ctx.make_node(n, &aabb, q, [f32::INFINITY; 2], ns.rho));
    let stats = &mut out.stats;
    stats.selected += 1;
    stats.selected_per_level[n.level as usize] += 1;
    stats.triangles += ctx.triangles(n, q);
    stats.max_pixel_error = stats.max_pixel_error.max(ns.rho);
}

impl Sse<'_, '_> {
    /// Frustum-test a node; `None` when culled, else the planes it still crosses and
    /// its box.
    #[inline]
    fn classify(&mut self, n: NodeId, mask: PlaneMask) -> Option<(PlaneMask, Aabb3)> {
        let level = n.level as usize;
        self.stats.visited += 1;
        self.stats.visited_per_level[level] += 1;
        let aabb = self.ctx.tree.node_aabb(n);
        if mask == 0 {
            return Some((0, aabb));
        }
        let (c, m) = self.ctx.frustum.classify_masked(&aabb, mask);
        if c == Containment::Outside {
            self.stats.culled += 1;
            self.stats.culled_per_level[level] += 1;
            None
        } else {
            Some((m, aabb))
        }
    }

    fn insert(&mut self, n: NodeId, mask: PlaneMask, aabb: &Aabb3) {
        let tree = self.ctx.tree;
        let rho = self.ctx.pixel_error(n, aabb);
        let idx = tree.node_index(n);
        self.sc.stamp[idx] = self.sc.generation;
        self.sc.nodes[idx] = NodeState {
            rho,
            state: IN_CUT,
            mask,
            vis: 0,
        };
        self.sc.count += 1;
        if rho > self.max_pixel_error {
            self.sc.heap.push((rho.to_bits(), !n.key()));
        }
    }

    /// Split `n` (in the cut) into its visible children, first splitting coarser edge
    /// neighbours. Returns false, leaving `n` in the cut, when the budget forbids it.
    fn split(&mut self, n: NodeId) -> bool {
        if n.level == 0 {
            return false;
        }
        let tree = self.ctx.tree;
        let parent = n.parent();
        if (n.level as u32) + 1 < tree.levels() {
            let (dx, dz) = tree.level_dims(n.level as u32);
            let neighbours = [
                (n.x.wrapping_sub(1), n.z),
                (n.x + 1, n.z),
                (n.x, n.z.wrapping_sub(1)),
                (n.x, n.z + 1),
            ];
            for (x, z) in neighbours {
                if x >= dx || z >= dz {
                    continue;
                }
                let p = NodeId {
                    level: n.level,
                    x,
                    z,
                }
                .parent();
                if p != parent && self.sc.in_cut(tree.node_index(p)) && !self.split(p) {
                    return false;
                }
            }
        }
        let idx = tree.node_index(n);
        let mask = self.sc.nodes[idx].mask;
        let existing = self.ctx.existing_quadrants(n);
        let mut visible = [(NodeId::from_key(0), 0u8, Aabb3::new(Vec3::ZERO, Vec3::ZERO)); 4];
        let mut count = 0usize;
        let mut vis = 0u8;
        for q in 0..4u8 {
            if existing & (1 << q) != 0 {
                let c = n.child(q);
                if let Some((m, aabb)) = self.classify(c, mask) {
                    visible[count] = (c, m, aabb);
                    count += 1;
                    vis |= 1 << q;
                }
            }
        }
        if self.sc.count - 1 + count > self.budget as usize {
            return false;
        }
        self.sc.count -= 1;
        let ns = &mut self.sc.nodes[idx];
        ns.state = SPLIT;
        ns.vis = vis;
        for (c, m, aabb) in &visible[..count] {
            self.insert(*c, *m, aabb);
        }
        true
    }
}
