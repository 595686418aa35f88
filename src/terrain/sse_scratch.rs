//! Reusable per-node state of the screen-space-error selection, kept inside each
//! [`LodSelection`](super::LodSelection) so a frame allocates nothing.

use super::quadtree::QuadTree;
use crate::math::PlaneMask;
use std::collections::BinaryHeap;

pub(super) const IN_CUT: u8 = 1;
pub(super) const SPLIT: u8 = 2;

/// 8 bytes per node, so a lookup touches one cache line.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct NodeState {
    pub(super) rho: f32,
    /// Selection pass that wrote this entry; other values mean "untouched".
    pub(super) stamp: u16,
    /// `IN_CUT` or `SPLIT`, and for split nodes the visible children in bits 4..8.
    pub(super) state: u8,
    /// Planes the node still crosses (its children must test them).
    pub(super) mask: PlaneMask,
}

/// Reusable allocations for SSE selection.
#[derive(Clone, Debug, Default)]
pub(crate) struct SseScratch {
    pub(super) nodes: Vec<NodeState>,
    pub(super) generation: u16,
    /// Heap pass: (ρ bits, !key). ρ ≥ 0 so its bits order like the value; ties pop the
    /// smaller key.
    pub(super) heap: BinaryHeap<(u32, u64)>,
    /// Stack pass: node keys.
    pub(super) stack: Vec<u64>,
    pub(super) use_heap: bool,
    pub(super) count: usize,
}

impl SseScratch {
    pub(super) fn begin(&mut self, tree: &QuadTree, use_heap: bool) {
        let n = tree.node_count();
        if self.nodes.len() != n {
            self.nodes = vec![NodeState::default(); n];
            self.generation = 0;
        }
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.nodes.fill(NodeState::default());
            self.generation = 1;
        }
        self.heap.clear();
        self.stack.clear();
        self.use_heap = use_heap;
        self.count = 0;
    }

    #[inline]
    pub(super) fn get(&self, idx: usize) -> Option<&NodeState> {
        let n = &self.nodes[idx];
        (n.stamp == self.generation).then_some(n)
    }

    #[inline]
    pub(super) fn pop(&mut self) -> Option<u64> {
        if self.use_heap {
            self.heap.pop().map(|(_, nk)| !nk)
        } else {
            self.stack.pop()
        }
    }

    #[inline]
    pub(super) fn in_cut(&self, idx: usize) -> bool {
        self.get(idx).is_some_and(|s| s.state & 3 == IN_CUT)
    }
}
