//! The 32-byte flat node of every binary BVH here, and measures over a node array.

use super::params::BuildParams;
use glam::Vec3;

/// One BVH node, 32 bytes:
///
/// | bytes | field | meaning |
/// |---|---|---|
/// | 0..12 | `min` | box minimum (f32 × 3) |
/// | 12..16 | `skip` | index of the node after this subtree (escape index) |
/// | 16..28 | `max` | box maximum (f32 × 3) |
/// | 28..32 | `prims` | 0 for an inner node; for a leaf `count << 24 | first` |
///
/// Inner nodes always have two children: `i + 1` and `nodes[i + 1].skip`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BvhNode {
    /// Box minimum.
    pub min: [f32; 3],
    /// Escape index: the next node in depth-first order after this subtree.
    pub skip: u32,
    /// Box maximum.
    pub max: [f32; 3],
    /// Leaf primitives (`count << 24 | first`), 0 for inner nodes.
    pub prims: u32,
}

impl BvhNode {
    /// Whether this is a leaf.
    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.prims != 0
    }
    /// First primitive and count of a leaf.
    #[inline]
    pub fn leaf_range(&self) -> (usize, usize) {
        (
            (self.prims & 0x00FF_FFFF) as usize,
            (self.prims >> 24) as usize,
        )
    }
    /// Box minimum as a vector.
    #[inline]
    pub fn min_v(&self) -> Vec3 {
        Vec3::from(self.min)
    }
    /// Box maximum as a vector.
    #[inline]
    pub fn max_v(&self) -> Vec3 {
        Vec3::from(self.max)
    }
    /// Surface area of the box (0 for an empty/flat-degenerate box).
    #[inline]
    pub fn area(&self) -> f32 {
        let d = (self.max_v() - self.min_v()).max(Vec3::ZERO);
        2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
    }
}

/// Levels of a depth-first node array (children follow their parents).
pub(crate) fn tree_depth(nodes: &[BvhNode]) -> u32 {
    let mut depth = vec![0u32; nodes.len()];
    let mut max = 0;
    for i in 0..nodes.len() {
        let d = if i == 0 { 1 } else { depth[i] };
        max = max.max(d);
        if !nodes[i].is_leaf() {
            depth[i + 1] = d + 1;
            depth[nodes[i + 1].skip as usize] = d + 1;
        }
    }
    max
}

/// SAH cost of a node array (traversal cost × Σ inner areas + intersection cost × Σ leaf
/// area × primitive count, over the root area); 0 for an empty or flat tree.
pub(crate) fn sah_cost(nodes: &[BvhNode], p: &BuildParams) -> f32 {
    let Some(root) = nodes.first() else {
        return 0.0;
    };
    let ra = root.area();
    if ra <= 0.0 {
        return 0.0;
    }
    nodes
        .iter()
        .map(|n| {
            if n.is_leaf() {
                p.intersect_cost * n.area() * n.leaf_range().1 as f32
            } else {
                p.traversal_cost * n.area()
            }
        })
        .sum::<f32>()
        / ra
}
