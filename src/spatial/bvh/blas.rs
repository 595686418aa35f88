//! The bottom-level BVH over a triangle soup: its storage and accessors (building is in
//! `build`, traversal in `traverse`, refit and checks in `validate`).

use super::node::{sah_cost, tree_depth, BvhNode};
use super::params::BuildParams;
use super::wide::Wide;
use glam::Vec3;

/// A bottom-level BVH over triangles, owning a copy of them in leaf order.
#[derive(Clone, Debug, Default)]
pub struct Blas {
    pub(crate) nodes: Vec<BvhNode>,
    /// Triangles in leaf order.
    pub(crate) tris: Vec<[Vec3; 3]>,
    /// For each triangle in leaf order, its index in the builder's input.
    pub(crate) tri_ids: Vec<u32>,
    /// For each input index, where the triangle is in leaf order (inverse of `tri_ids`).
    pub(crate) slots: Vec<u32>,
    /// SAH cost right after the last build.
    pub(crate) built_cost: f32,
    pub(crate) params: BuildParams,
    /// 4-wide traversal form derived from `nodes`.
    pub(crate) wide: Wide,
}

/// Closest hit found in a [`Blas`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlasHit {
    /// Ray parameter.
    pub t: f32,
    /// Barycentric weight of the triangle's second vertex.
    pub u: f32,
    /// Barycentric weight of the third vertex.
    pub v: f32,
    /// Index of the triangle in the input given to [`Blas::build`].
    pub triangle: u32,
    /// Where the triangle is stored in leaf order.
    pub(crate) slot: u32,
}

impl Blas {
    /// The node array (depth-first).
    pub fn nodes(&self) -> &[BvhNode] {
        &self.nodes
    }
    /// Levels of the binary tree (1 for a single leaf, 0 when empty).
    pub fn depth(&self) -> u32 {
        tree_depth(&self.nodes)
    }
    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.tris.len()
    }
    /// Bytes of nodes, triangles and ids.
    pub fn memory_bytes(&self) -> usize {
        self.nodes.len() * 32
            + self.tris.len() * 36
            + self.tri_ids.len() * 4
            + self.slots.len() * 4
            + self.wide.memory_bytes()
    }
    /// The vertices of the triangle a hit found (as stored now).
    pub fn hit_triangle(&self, hit: &BlasHit) -> [Vec3; 3] {
        self.tris[hit.slot as usize]
    }
    /// Root box, or `None` when empty.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        self.nodes.first().map(|n| (n.min_v(), n.max_v()))
    }
    /// SAH cost (traversal cost × Σ inner areas + intersection cost × Σ leaf area ×
    /// count, all divided by the root area). 0 for an empty tree.
    pub fn sah_cost(&self) -> f32 {
        sah_cost(&self.nodes, &self.params)
    }
    /// SAH cost right after the last build (compare with [`Blas::sah_cost`] after refits).
    pub fn built_sah_cost(&self) -> f32 {
        self.built_cost
    }
}
