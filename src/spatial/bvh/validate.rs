//! Structural checks and bottom-up refit.

use super::blas::Blas;
use super::node::BvhNode;
use super::params::BvhError;
use glam::Vec3;

impl Blas {
    /// Check every invariant: skip indices equal `i + subtree size`, inner nodes have two
    /// children (`i + 1` and `nodes[i + 1].skip`), every box contains its children and
    /// its leaf triangles, every triangle is in exactly one leaf, and the 4-wide form
    /// regroups exactly this tree.
    pub fn validate(&self) -> Result<(), String> {
        if self.nodes.is_empty() && !self.tris.is_empty() {
            return Err("triangles but no nodes".into());
        }
        let tris = &self.tris;
        validate_nodes(&self.nodes, tris.len(), |k| {
            tris[k]
                .iter()
                .fold(EMPTY, |(lo, hi), v| (lo.min(*v), hi.max(*v)))
        })?;
        let mut ids: Vec<u32> = self.tri_ids.clone();
        ids.sort_unstable();
        if ids.len() != tris.len() || ids.iter().enumerate().any(|(i, &id)| id as usize != i) {
            return Err("triangle ids are not a permutation".into());
        }
        if self.slots.len() != tris.len()
            || self
                .tri_ids
                .iter()
                .enumerate()
                .any(|(slot, &id)| self.slots[id as usize] as usize != slot)
        {
            return Err("slot table is not the inverse of the triangle ids".into());
        }
        self.wide
            .validate(&self.nodes)
            .map_err(|e| format!("wide form: {e}"))
    }

    /// Replace the triangles (same count and order as given to [`Blas::build`]) and
    /// refit every box bottom-up; the tree topology is kept. Errors when the count
    /// differs or a vertex is not finite.
    pub fn refit(&mut self, triangles: &[[Vec3; 3]]) -> Result<(), BvhError> {
        if triangles.len() != self.tris.len() {
            return Err(BvhError::Params("refit needs the same triangle count"));
        }
        if let Some(i) = triangles
            .iter()
            .position(|t| !t.iter().all(|v| v.is_finite()))
        {
            return Err(BvhError::NonFinite(i));
        }
        for (slot, &id) in self.tri_ids.iter().enumerate() {
            self.tris[slot] = triangles[id as usize];
        }
        self.refit_boxes();
        Ok(())
    }

    /// Replace some triangles, given as `(input index, vertices)`, and refit every box
    /// bottom-up (the topology is kept). Cheaper than [`Blas::refit`] when few
    /// triangles moved. Errors for an index out of range or a non-finite vertex (then
    /// nothing is changed).
    pub fn refit_some(&mut self, changed: &[(u32, [Vec3; 3])]) -> Result<(), BvhError> {
        for (k, (id, t)) in changed.iter().enumerate() {
            if *id as usize >= self.tris.len() {
                return Err(BvhError::Params("refit_some: triangle index out of range"));
            }
            if !t.iter().all(|v| v.is_finite()) {
                return Err(BvhError::NonFinite(k));
            }
        }
        for (id, t) in changed {
            self.tris[self.slots[*id as usize] as usize] = *t;
        }
        self.refit_boxes();
        Ok(())
    }

    fn refit_boxes(&mut self) {
        let tris = &self.tris;
        refit_nodes(&mut self.nodes, |first, count| {
            tris[first..first + count]
                .iter()
                .flatten()
                .fold(EMPTY, |(lo, hi), v| (lo.min(*v), hi.max(*v)))
        });
        self.wide.refit(&self.nodes);
    }
}

/// An empty box for folds.
pub(crate) const EMPTY: (Vec3, Vec3) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));

/// Recompute every box of a depth-first node array bottom-up, keeping the topology:
/// leaves from `leaf_bounds(first, count)`, inner nodes from their two children. Shared
/// by the BLAS refit and the picker's TLAS refit.
pub(crate) fn refit_nodes(
    nodes: &mut [BvhNode],
    leaf_bounds: impl Fn(usize, usize) -> (Vec3, Vec3),
) {
    for i in (0..nodes.len()).rev() {
        let (min, max) = if nodes[i].is_leaf() {
            let (first, count) = nodes[i].leaf_range();
            leaf_bounds(first, count)
        } else {
            let l = &nodes[i + 1];
            let r = &nodes[l.skip as usize];
            (l.min_v().min(r.min_v()), l.max_v().max(r.max_v()))
        };
        nodes[i].min = min.to_array();
        nodes[i].max = max.to_array();
    }
}

/// [`refit_nodes`] over primitives with boxes `boxes`, leaves listing primitive
/// indices in `order` (a TLAS over chunk boxes).
pub(crate) fn refit_over(nodes: &mut [BvhNode], order: &[u32], boxes: &[(Vec3, Vec3)]) {
    refit_nodes(nodes, |first, count| {
        order[first..first + count]
            .iter()
            .fold(EMPTY, |(a, b), &p| {
                (a.min(boxes[p as usize].0), b.max(boxes[p as usize].1))
            })
    });
}

/// Structural check of a depth-first node array over `prims` primitive slots: skip
/// indices equal `i + subtree size`, inner nodes have two children (`i + 1` and
/// `nodes[i + 1].skip`), every box contains its children and the boxes of its leaf
/// slots (`prim_box(slot)`), and every slot is in exactly one leaf. Shared by the BLAS
/// and the picker's TLAS.
pub(crate) fn validate_nodes(
    nodes: &[BvhNode],
    prims: usize,
    prim_box: impl Fn(usize) -> (Vec3, Vec3),
) -> Result<(), String> {
    let n = nodes.len();
    if n == 0 {
        return if prims == 0 {
            Ok(())
        } else {
            Err(format!("{prims} primitives but no nodes"))
        };
    }
    if nodes[0].skip as usize != n {
        return Err(format!("root skip {} != node count {n}", nodes[0].skip));
    }
    let mut seen = vec![false; prims];
    let contains = |amin: Vec3, amax: Vec3, bmin: Vec3, bmax: Vec3| {
        amin.cmple(bmin).all() && amax.cmpge(bmax).all()
    };
    for (i, node) in nodes.iter().enumerate() {
        let skip = node.skip as usize;
        if skip <= i || skip > n {
            return Err(format!("node {i}: skip {skip} out of range"));
        }
        if node.is_leaf() {
            if skip != i + 1 {
                return Err(format!("leaf {i}: skip {skip} != {}", i + 1));
            }
            let (first, count) = node.leaf_range();
            if count == 0 || first + count > prims {
                return Err(format!("leaf {i}: bad range {first}+{count}"));
            }
            for (k, seen) in seen.iter_mut().enumerate().skip(first).take(count) {
                if std::mem::replace(seen, true) {
                    return Err(format!("primitive slot {k} in two leaves"));
                }
                let (lo, hi) = prim_box(k);
                if !contains(node.min_v(), node.max_v(), lo, hi) {
                    return Err(format!("leaf {i} does not contain primitive slot {k}"));
                }
            }
        } else {
            let l = i + 1;
            if l >= skip {
                return Err(format!("inner {i} has no left child"));
            }
            let r = nodes[l].skip as usize;
            if r >= skip || nodes[r].skip as usize != skip {
                return Err(format!(
                    "inner {i}: right child {r} inconsistent with skip {skip}"
                ));
            }
            for c in [l, r] {
                let cn = &nodes[c];
                if !contains(node.min_v(), node.max_v(), cn.min_v(), cn.max_v()) {
                    return Err(format!("node {i} does not contain child {c}"));
                }
            }
        }
    }
    if let Some(k) = seen.iter().position(|s| !s) {
        return Err(format!("primitive slot {k} unreachable"));
    }
    Ok(())
}
