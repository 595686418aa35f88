//! Binned SAH builder (Wald 2007), iterative, emitting nodes in depth-first order, and
//! the dispatch between it and the linear builder (`lbvh`).

use super::blas::Blas;
use super::lbvh::{build_lbvh, LbvhScratch};
use super::node::BvhNode;
use super::params::{BuildParams, Builder, BvhError};
use super::wide::Wide;
use glam::{Vec3, Vec3A};

/// SIMD-width bounds (glam's `Vec3A` is a 16-byte SSE register on x86-64).
#[derive(Clone, Copy)]
struct Bounds {
    min: Vec3A,
    max: Vec3A,
}

impl Bounds {
    const EMPTY: Bounds = Bounds {
        min: Vec3A::splat(f32::INFINITY),
        max: Vec3A::splat(f32::NEG_INFINITY),
    };
    #[inline]
    fn grow(&mut self, o: &Bounds) {
        self.min = self.min.min(o.min);
        self.max = self.max.max(o.max);
    }
    #[inline]
    fn grow_point(&mut self, p: Vec3A) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }
    #[inline]
    fn area(&self) -> f32 {
        let d = (self.max - self.min).max(Vec3A::ZERO);
        2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
    }
}

impl Blas {
    /// Build over `triangles` (any soup: shared or unshared vertices, degenerate and
    /// coplanar triangles allowed). An empty input gives an empty tree that never hits.
    pub fn build(triangles: &[[Vec3; 3]], params: BuildParams) -> Result<Self, BvhError> {
        params.check()?;
        if triangles.len() >= 1 << 24 {
            return Err(BvhError::TooManyTriangles(triangles.len()));
        }
        if let Some(i) = triangles
            .iter()
            .position(|t| !t.iter().all(|v| v.is_finite()))
        {
            return Err(BvhError::NonFinite(i));
        }
        let mut blas = Blas {
            params,
            ..Blas::default()
        };
        let bounds: Vec<(Vec3, Vec3)> = triangles
            .iter()
            .map(|t| (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2])))
            .collect();
        let (nodes, order) = build_nodes(&bounds, &params);
        blas.tris = order.iter().map(|&i| triangles[i as usize]).collect();
        blas.slots = vec![0; order.len()];
        for (slot, &id) in order.iter().enumerate() {
            blas.slots[id as usize] = slot as u32;
        }
        blas.tri_ids = order;
        blas.wide = Wide::from_binary(&nodes);
        blas.nodes = nodes;
        blas.built_cost = blas.sah_cost();
        Ok(blas)
    }
}

/// Build the node array over primitive boxes (finite, checked by the caller; fewer than
/// 2²⁴) with the builder `params` names. Returns the nodes and the primitive order of
/// the leaves (slot → input index).
pub(crate) fn build_nodes(
    bounds: &[(Vec3, Vec3)],
    params: &BuildParams,
) -> (Vec<BvhNode>, Vec<u32>) {
    match params.builder {
        Builder::BinnedSah => build_tree(bounds.iter().copied(), params),
        Builder::Lbvh => {
            let (mut nodes, mut order) = (Vec::new(), Vec::new());
            build_lbvh(
                bounds.len(),
                |i| bounds[i],
                params.max_leaf,
                &mut LbvhScratch::default(),
                &mut nodes,
                &mut order,
            );
            super::validate::refit_over(&mut nodes, &order, bounds);
            (nodes, order)
        }
    }
}

/// Build the node array over primitives given by their boxes with binned SAH (finite,
/// checked by the caller; fewer than 2²⁴). Returns the nodes and the primitive order of
/// the leaves.
pub(crate) fn build_tree(
    prim_bounds: impl Iterator<Item = (Vec3, Vec3)>,
    params: &BuildParams,
) -> (Vec<BvhNode>, Vec<u32>) {
    build_tree_on(prim_bounds, params, [true; 3])
}

/// [`build_tree`] splitting only across the axes where `axes` is true (the height-grid
/// BLAS splits across x and z only, so that its leaves are rectangles of cells).
pub(crate) fn build_tree_on(
    prim_bounds: impl Iterator<Item = (Vec3, Vec3)>,
    params: &BuildParams,
    axes: [bool; 3],
) -> (Vec<BvhNode>, Vec<u32>) {
    // Primitive references are partitioned in place, so every pass over a node's range
    // reads memory sequentially.
    let mut refs: Vec<PrimRef> = prim_bounds
        .enumerate()
        .map(|(i, (min, max))| {
            let (min, max) = (Vec3A::from(min), Vec3A::from(max));
            PrimRef {
                b: Bounds { min, max },
                c: (min + max) * 0.5,
                id: i as u32,
            }
        })
        .collect();
    let n = refs.len();
    if n == 0 {
        return (Vec::new(), Vec::new());
    }
    let mut nodes: Vec<BvhNode> = Vec::with_capacity(2 * n.div_ceil(params.max_leaf as usize));
    let bins = params.bins as usize;
    // Depth-first, iterative: pop a range, emit its node, push right then left.
    let mut stack: Vec<(usize, usize)> = vec![(0, n)];
    while let Some((start, end)) = stack.pop() {
        let mut nb = Bounds::EMPTY;
        let mut cb = Bounds::EMPTY;
        for r in &refs[start..end] {
            nb.grow(&r.b);
            cb.grow_point(r.c);
        }
        let count = end - start;
        let node_at = nodes.len();
        nodes.push(BvhNode {
            min: nb.min.to_array(),
            skip: 0,
            max: nb.max.to_array(),
            prims: 0,
        });
        let split = if count <= params.max_leaf as usize {
            None
        } else {
            Some(split_range(&mut refs[start..end], &cb, bins, params, axes).unwrap_or(count / 2))
        };
        match split {
            None => nodes[node_at].prims = ((count as u32) << 24) | start as u32,
            Some(mid) => {
                stack.push((start + mid, end));
                stack.push((start, start + mid));
            }
        }
    }
    // Skip indices: subtree sizes, children after parents, so walk backwards.
    let mut size = vec![0u32; nodes.len()];
    for i in (0..nodes.len()).rev() {
        size[i] = if nodes[i].is_leaf() {
            1
        } else {
            let l = i + 1;
            let r = l + size[l] as usize;
            1 + size[l] + size[r]
        };
        nodes[i].skip = i as u32 + size[i];
    }
    (nodes, refs.iter().map(|r| r.id).collect())
}

/// A triangle's box, centroid and input index, moved around during the build.
#[derive(Clone, Copy)]
struct PrimRef {
    b: Bounds,
    c: Vec3A,
    id: u32,
}

/// Choose the best binned-SAH split of `refs` and partition it; returns the size of the
/// left part (1..len), or `None` when all centroids coincide (caller splits by count).
fn split_range(
    refs: &mut [PrimRef],
    cb: &Bounds,
    bins: usize,
    p: &BuildParams,
    axes: [bool; 3],
) -> Option<usize> {
    let extent = cb.max - cb.min;
    let mut best: Option<(f32, usize, usize)> = None; // (cost, axis, split bin)
    let scale = Vec3A::select(
        extent.cmpgt(Vec3A::ZERO),
        Vec3A::splat(bins as f32) / extent,
        Vec3A::ZERO,
    );
    // Bin all three axes in one pass over the primitives.
    let mut bb = [[Bounds::EMPTY; 64]; 3];
    let mut bc = [[0u32; 64]; 3];
    for r in refs.iter() {
        let f = (r.c - cb.min) * scale;
        for axis in 0..3 {
            let b = (f[axis] as usize).min(bins - 1);
            bb[axis][b].grow(&r.b);
            bc[axis][b] += 1;
        }
    }
    for axis in 0..3 {
        if !axes[axis] || extent[axis].is_nan() || extent[axis] <= 0.0 {
            continue;
        }
        let (bb, bc) = (&bb[axis], &bc[axis]);
        // Sweep: left areas/counts for planes 1..bins.
        let mut left_area = [0f32; 64];
        let mut left_count = [0u32; 64];
        let mut acc = Bounds::EMPTY;
        let mut cnt = 0;
        for b in 0..bins - 1 {
            acc.grow(&bb[b]);
            cnt += bc[b];
            left_area[b] = acc.area();
            left_count[b] = cnt;
        }
        let mut acc = Bounds::EMPTY;
        let mut cnt = 0;
        for b in (1..bins).rev() {
            acc.grow(&bb[b]);
            cnt += bc[b];
            let (lc, rc) = (left_count[b - 1], cnt);
            if lc == 0 || rc == 0 {
                continue;
            }
            let cost = p.traversal_cost
                + p.intersect_cost * (left_area[b - 1] * lc as f32 + acc.area() * rc as f32);
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, axis, b));
            }
        }
    }
    let (_, axis, split) = best?;
    let in_left =
        |r: &PrimRef| ((((r.c[axis] - cb.min[axis]) * scale[axis]) as usize).min(bins - 1)) < split;
    // In-place partition.
    let mut l = 0;
    for k in 0..refs.len() {
        if in_left(&refs[k]) {
            refs.swap(l, k);
            l += 1;
        }
    }
    (l > 0 && l < refs.len()).then_some(l)
}
