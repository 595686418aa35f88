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
    pub(crate) params: super::BuildParams,
    /// 4-wide traversal form derived from `nodes`.
    pub(crate) wide: super::wide::Wide,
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
pub(crate) fn sah_cost(nodes: &[BvhNode], p: &super::BuildParams) -> f32 {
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
