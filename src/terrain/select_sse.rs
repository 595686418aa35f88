//! Screen-space-error selection under a hard node budget.
//!
//! A best-first traversal: the current cut (the nodes that would be drawn) starts as the
//! root; the cut node with the largest projected error `ρ = ε·H / (2·d·tan(fov/2))` is
//! split into its children until every node is within `max_pixel_error` or a split
//! would exceed `node_budget`. Children are frustum-culled as they are created (with the
//! parent's plane mask), so culling and refinement are one traversal. Before a node is
//! split, any edge-neighbour one level coarser is split first, so neighbouring nodes
//! never differ by more than one level (a restricted quadtree).

use super::context::SelectCtx;
use super::quadtree::NodeId;
use super::selection::{LodSelection, LodSettings};
use crate::math::{frustum::ALL_PLANES, Containment, PlaneMask};
use std::collections::{BinaryHeap, HashMap};
use std::hash::{BuildHasherDefault, Hasher};

/// A fast deterministic hasher for packed node keys.
#[derive(Default, Clone, Copy)]
pub(crate) struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(5) ^ b as u64).wrapping_mul(0x517C_C1B7_2722_0A95);
        }
    }
    fn write_u64(&mut self, k: u64) {
        let h = (k ^ (k >> 29)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        self.0 = h ^ (h >> 32);
    }
}

#[derive(Clone, Copy, Debug)]
struct CutEntry {
    /// Planes the node still crosses (its children must test them).
    mask: PlaneMask,
    rho: f32,
}

/// Reusable allocations for SSE selection.
#[derive(Clone, Debug, Default)]
pub(crate) struct SseScratch {
    cut: HashMap<u64, CutEntry, BuildHasherDefault<KeyHasher>>,
    /// (ρ bits, !key): ρ ≥ 0 so its bits order like the value; ties pop the smaller key.
    heap: BinaryHeap<(u32, u64)>,
    keys: Vec<u64>,
}

struct Sse<'a, 'b> {
    ctx: &'a SelectCtx<'b>,
    budget: u32,
    sc: &'a mut SseScratch,
    out_stats: &'a mut super::selection::LodStats,
}

pub(crate) fn select_sse(ctx: &SelectCtx<'_>, s: &LodSettings, out: &mut LodSelection) {
    let mut sc = std::mem::take(&mut out.scratch);
    sc.cut.clear();
    sc.heap.clear();
    out.stats.node_budget = s.node_budget;
    let mut st = Sse {
        ctx,
        budget: s.node_budget,
        sc: &mut sc,
        out_stats: &mut out.stats,
    };
    let root = ctx.tree.root();
    if let Some(mask) = st.classify(root, ALL_PLANES) {
        if st.budget == 0 {
            st.out_stats.budget_hit = true;
        } else {
            st.insert(root, mask);
            while let Some((bits, nk)) = st.sc.heap.pop() {
                let key = !nk;
                if !st.sc.cut.contains_key(&key) {
                    continue; // split earlier as a forced neighbour
                }
                if f32::from_bits(bits) <= s.max_pixel_error {
                    break;
                }
                if !st.split(NodeId::from_key(key)) {
                    st.out_stats.budget_hit = true;
                    break;
                }
            }
        }
    }
    // Emit in key order: coarse levels first, then row, then column.
    sc.keys.clear();
    sc.keys.extend(sc.cut.keys().copied());
    sc.keys.sort_unstable_by(|a, b| b.cmp(a));
    out.nodes.reserve(sc.keys.len());
    for &key in &sc.keys {
        let n = NodeId::from_key(key);
        let e = sc.cut[&key];
        let aabb = ctx.tree.node_aabb(n);
        let q = ctx.existing_quadrants(n);
        out.nodes
            .push(ctx.make_node(n, &aabb, q, [f32::INFINITY; 2], e.rho));
        let stats = &mut out.stats;
        stats.selected += 1;
        stats.selected_per_level[n.level as usize] += 1;
        stats.triangles += ctx.triangles(n, q);
        stats.max_pixel_error = stats.max_pixel_error.max(e.rho);
    }
    out.scratch = sc;
}

impl Sse<'_, '_> {
    /// Frustum-test a node; `None` when culled, else the planes it still crosses.
    fn classify(&mut self, n: NodeId, mask: PlaneMask) -> Option<PlaneMask> {
        let level = n.level as usize;
        self.out_stats.visited += 1;
        self.out_stats.visited_per_level[level] += 1;
        if mask == 0 {
            return Some(0);
        }
        let (c, m) = self
            .ctx
            .frustum
            .classify_masked(&self.ctx.tree.node_aabb(n), mask);
        if c == Containment::Outside {
            self.out_stats.culled += 1;
            self.out_stats.culled_per_level[level] += 1;
            None
        } else {
            Some(m)
        }
    }

    fn insert(&mut self, n: NodeId, mask: PlaneMask) {
        let rho = self.ctx.pixel_error(n, &self.ctx.tree.node_aabb(n));
        let key = n.key();
        self.sc.cut.insert(key, CutEntry { mask, rho });
        self.sc.heap.push((rho.to_bits(), !key));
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
                if p != parent && self.sc.cut.contains_key(&p.key()) && !self.split(p) {
                    return false;
                }
            }
        }
        let mask = self.sc.cut[&n.key()].mask;
        let existing = self.ctx.existing_quadrants(n);
        let mut visible = [(NodeId::from_key(0), 0u8); 4];
        let mut count = 0usize;
        for q in 0..4u8 {
            if existing & (1 << q) != 0 {
                let c = n.child(q);
                if let Some(m) = self.classify(c, mask) {
                    visible[count] = (c, m);
                    count += 1;
                }
            }
        }
        if self.sc.cut.len() - 1 + count > self.budget as usize {
            return false;
        }
        self.sc.cut.remove(&n.key());
        for &(c, m) in &visible[..count] {
            self.insert(c, m);
        }
        true
    }
}
