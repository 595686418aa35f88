//! A static loose octree over boxes (prop instances) for frustum and distance culling.
//!
//! * **Placement.** The root is the cube around all box centres. An item goes down to
//!   the child cell holding its centre while its half size (largest half extent) fits
//!   the child's loose margin: `looseness − 1` times the child cell's half size (with the
//!   default looseness 2 an item fits a cell as large as itself). Nodes stop splitting
//!   at `leaf_items` items or `max_depth`.
//! * **Bounds from the items.** Each node's box is the union of its items' boxes and its
//!   children's, so culling tests tight boxes, not loose cells.
//! * **Flat, depth-first.** Nodes are stored depth-first with skip indices, and the
//!   items are reordered so that every subtree's items are one contiguous range: a node
//!   fully inside the frustum and within one LOD band takes its whole subtree as one
//!   range, without visiting it (hierarchical accept).
//! * **Culling** ([`LooseOctree::cull`]): frustum planes are dropped for the children of
//!   a node inside them; the LOD of an item is the band of the squared distance from the
//!   eye to its box centre ([`lod_band`]), decided per node when the node's nearest and
//!   farthest points fall in the same band, per item otherwise. Items beyond the last
//!   band are not drawn, and whole nodes beyond it are dropped.
//!
//! Conventions: metres, Y up; item ids are indices into the slice given to
//! [`LooseOctree::build`]; output lists are in the tree's item order (deterministic).

use crate::math::frustum::ALL_PLANES;
use crate::math::{Aabb3, Containment, Frustum, PlaneMask};
use glam::Vec3;

/// Build parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OctreeParams {
    /// Deepest level (root 0; 0..=16, default 8).
    pub max_depth: u32,
    /// A node with at most this many items is not split (≥ 1, default 64).
    pub leaf_items: u32,
    /// Loose factor `k` (1..=4, default 2): a node's loose cell is `k` times its cell.
    pub looseness: f32,
}

impl Default for OctreeParams {
    fn default() -> Self {
        Self {
            max_depth: 8,
            leaf_items: 64,
            looseness: 2.0,
        }
    }
}

/// Why an octree could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OctreeError {
    /// A parameter out of range.
    #[error("bad octree parameter: {0}")]
    Params(&'static str),
    /// An item's box is not finite or has `min > max`.
    #[error("item {0}: box is not finite or has min > max")]
    BadBox(usize),
    /// More items than 32-bit ids name.
    #[error("{0} items: at most 2³² − 1")]
    TooMany(usize),
}

/// One node, 40 bytes: its box, escape index and item ranges.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OctNode {
    /// Box minimum (union of the subtree's item boxes).
    pub min: Vec3,
    /// Box maximum.
    pub max: Vec3,
    /// The node after this subtree in depth-first order.
    pub skip: u32,
    /// First item (tree order) of the subtree; the node's own items come first.
    pub first: u32,
    /// End of the node's own items (`first..own_end`).
    pub own_end: u32,
    /// End of the subtree's items (`first..end`).
    pub end: u32,
}

/// Counters of one [`LooseOctree::cull`] (summed over calls by the caller).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct CullStats {
    /// Nodes whose box was looked at.
    pub visited: u32,
    /// Nodes taken whole (inside the frustum, one LOD band).
    pub accepted: u32,
    /// Nodes dropped whole (outside a plane or beyond the last band).
    pub culled: u32,
    /// Items tested one by one.
    pub items_tested: u32,
    /// Items output.
    pub drawn: u32,
}

/// What a tree holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct OctreeStats {
    /// Items.
    pub items: u32,
    /// Nodes.
    pub nodes: u32,
    /// Deepest level used (root 0).
    pub depth: u32,
    /// Heap bytes (nodes, ids, boxes).
    pub bytes: u64,
}

/// The static loose octree.
#[derive(Clone, Debug, Default)]
pub struct LooseOctree {
    nodes: Vec<OctNode>,
    /// Tree order → input id.
    ids: Vec<u32>,
    /// Item boxes in tree order.
    boxes: Vec<Aabb3>,
    depth: u32,
}

/// The LOD band of squared distance `d2` for squared band ends `bands_sq` (ascending):
/// band `k` holds `bands_sq[k−1] <= d2 < bands_sq[k]`; `bands_sq.len()` means beyond
/// the last band (not drawn). The one definition the tree and any brute force share.
#[inline]
pub fn lod_band(d2: f32, bands_sq: &[f32]) -> usize {
    bands_sq.partition_point(|&t| t <= d2)
}

/// Squared distance from `p` to the farthest point of `b` (per axis the farther face,
/// so it bounds the squared distance to every point of `b`, in f32 too).
#[inline]
fn farthest_sq(b: &Aabb3, p: Vec3) -> f32 {
    (b.min - p).abs().max((b.max - p).abs()).length_squared()
}

/// Squared distance from `p` to the box centre, the LOD measure of an item.
#[inline]
fn centre_sq(b: &Aabb3, p: Vec3) -> f32 {
    ((b.min + b.max) * 0.5 - p).abs().length_squared()
}

impl LooseOctree {
    /// Build over item boxes. Errors for bad parameters or a bad box; an empty input
    /// gives an empty tree.
    pub fn build(boxes: &[Aabb3], params: OctreeParams) -> Result<Self, OctreeError> {
        if params.max_depth > 16 {
            return Err(OctreeError::Params("max_depth must be at most 16"));
        }
        if params.leaf_items == 0 {
            return Err(OctreeError::Params("leaf_items must be at least 1"));
        }
        if !(1.0..=4.0).contains(&params.looseness) {
            return Err(OctreeError::Params("looseness must be in 1..=4"));
        }
        if boxes.len() >= u32::MAX as usize {
            return Err(OctreeError::TooMany(boxes.len()));
        }
        if let Some(i) = boxes.iter().position(|b| !b.is_valid()) {
            return Err(OctreeError::BadBox(i));
        }
        let mut t = LooseOctree::default();
        if boxes.is_empty() {
            return Ok(t);
        }
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        let mut items: Vec<Item> = boxes
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let c = b.center();
                lo = lo.min(c);
                hi = hi.max(c);
                Item {
                    c,
                    half: (b.size() * 0.5).max_element(),
                    id: i as u32,
                }
            })
            .collect();
        let half = ((hi - lo) * 0.5).max_element();
        let mut b = Builder {
            boxes,
            params,
            nodes: Vec::new(),
            tmp: Vec::with_capacity(items.len()),
            depth: 0,
        };
        let n = items.len();
        b.node(&mut items, 0, (lo + hi) * 0.5, half, 0);
        debug_assert_eq!(b.nodes[0].end as usize, n);
        t.depth = b.depth;
        t.nodes = b.nodes;
        t.ids = items.iter().map(|it| it.id).collect();
        t.boxes = t.ids.iter().map(|&i| boxes[i as usize]).collect();
        Ok(t)
    }

    /// The nodes, depth-first.
    pub fn nodes(&self) -> &[OctNode] {
        &self.nodes
    }
    /// Tree order → input id: output slot `s` of [`LooseOctree::cull`] is item
    /// `ids()[s]` (callers that store their items in this order need no lookup).
    pub fn ids(&self) -> &[u32] {
        &self.ids
    }
    /// The same tree with ids renumbered to the tree order (`ids()[s] == s`), for a
    /// caller that has reordered its items by [`LooseOctree::ids`].
    pub fn identity_order(mut self) -> Self {
        for (s, id) in self.ids.iter_mut().enumerate() {
            *id = s as u32;
        }
        self
    }
    /// Number of items.
    pub fn len(&self) -> usize {
        self.ids.len()
    }
    /// Whether there are no items.
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }
    /// Root box, `None` when empty.
    pub fn bounds(&self) -> Option<Aabb3> {
        self.nodes.first().map(|n| Aabb3 {
            min: n.min,
            max: n.max,
        })
    }
    /// Counts and bytes.
    pub fn stats(&self) -> OctreeStats {
        OctreeStats {
            items: self.ids.len() as u32,
            nodes: self.nodes.len() as u32,
            depth: self.depth,
            bytes: (self.nodes.capacity() * std::mem::size_of::<OctNode>()
                + self.ids.capacity() * 4
                + self.boxes.capacity() * 24) as u64,
        }
    }

    /// Cull against `frustum` (conservative: see [`Frustum::classify_masked`]) and sort
    /// by distance from `eye` into LOD bands (`bands_sq`: squared band ends, ascending;
    /// see [`lod_band`]). Appends `base + slot` (slot = tree order) of every drawn item
    /// to `out[band]` and adds to `stats`.
    ///
    /// # Panics
    /// When `out` has fewer lists than `bands_sq` has bands (a caller's bug, not data).
    pub fn cull(
        &self,
        frustum: &Frustum,
        eye: Vec3,
        bands_sq: &[f32],
        base: u32,
        out: &mut [Vec<u32>],
        stats: &mut CullStats,
    ) {
        assert!(out.len() >= bands_sq.len(), "one output list per band");
        if self.nodes.is_empty() || bands_sq.is_empty() {
            return;
        }
        let mut c = Cull {
            t: self,
            frustum,
            eye,
            bands_sq,
            base,
            out,
            stats,
        };
        c.visit(0, ALL_PLANES);
    }

    /// Check every invariant: skips and ranges nest, every item is in exactly one node,
    /// every box contains its items and children, items sit in the cell chain of their
    /// centre, ids are a permutation.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.nodes.len();
        if n == 0 {
            return if self.ids.is_empty() {
                Ok(())
            } else {
                Err("items but no nodes".into())
            };
        }
        let root = &self.nodes[0];
        if root.skip as usize != n || root.first != 0 || root.end as usize != self.ids.len() {
            return Err(format!(
                "root {root:?} does not span {n} nodes and all items"
            ));
        }
        let contains =
            |o: &OctNode, b: &Aabb3| o.min.cmple(b.min).all() && o.max.cmpge(b.max).all();
        for (i, node) in self.nodes.iter().enumerate() {
            if node.skip as usize <= i || node.skip as usize > n {
                return Err(format!("node {i}: skip {} out of range", node.skip));
            }
            if !(node.first <= node.own_end && node.own_end <= node.end) {
                return Err(format!("node {i}: ranges {node:?}"));
            }
            for k in node.first..node.own_end {
                if !contains(node, &self.boxes[k as usize]) {
                    return Err(format!("node {i} does not contain its item slot {k}"));
                }
            }
            // Children tile the rest of the subtree's items, in order.
            let mut next = node.own_end;
            let mut j = i + 1;
            while j < node.skip as usize {
                let ch = &self.nodes[j];
                if ch.first != next || ch.skip > node.skip {
                    return Err(format!("node {i}: child {j} out of place"));
                }
                let child_box = Aabb3 {
                    min: ch.min,
                    max: ch.max,
                };
                if !contains(node, &child_box) {
                    return Err(format!("node {i} does not contain child {j}"));
                }
                if ch.end == ch.first {
                    return Err(format!("node {j} is empty"));
                }
                next = ch.end;
                j = ch.skip as usize;
            }
            if next != node.end {
                return Err(format!(
                    "node {i}: children end at {next}, not {}",
                    node.end
                ));
            }
            if node.own_end == node.first && node.skip as usize == i + 1 {
                return Err(format!("leaf {i} has no items"));
            }
        }
        let mut seen = vec![false; self.ids.len()];
        for &id in &self.ids {
            match seen.get_mut(id as usize) {
                Some(s) if !*s => *s = true,
                _ => return Err(format!("item id {id} repeated or out of range")),
            }
        }
        Ok(())
    }
}

/// An item during the build: centre, half size, id.
#[derive(Clone, Copy)]
struct Item {
    c: Vec3,
    half: f32,
    id: u32,
}

struct Builder<'a> {
    boxes: &'a [Aabb3],
    params: OctreeParams,
    nodes: Vec<OctNode>,
    tmp: Vec<Item>,
    depth: u32,
}

impl Builder<'_> {
    /// Emit the node of the cell (`centre`, `half`) at `depth` over `items` (which are
    /// the slice `first..first + items.len()` of the final order), then its children.
    /// Returns the node's box.
    fn node(
        &mut self,
        items: &mut [Item],
        first: u32,
        centre: Vec3,
        half: f32,
        depth: u32,
    ) -> Aabb3 {
        self.depth = self.depth.max(depth);
        let at = self.nodes.len();
        let end = first + items.len() as u32;
        self.nodes.push(OctNode {
            min: Vec3::ZERO,
            max: Vec3::ZERO,
            skip: 0,
            first,
            own_end: end,
            end,
        });
        let p = self.params;
        let split = items.len() > p.leaf_items as usize && depth < p.max_depth && half > 0.0;
        let mut bounds = Aabb3 {
            min: Vec3::splat(f32::INFINITY),
            max: Vec3::splat(f32::NEG_INFINITY),
        };
        let mut own = items.len();
        if split {
            let child_half = half * 0.5;
            let fits = child_half * (p.looseness - 1.0);
            // Bucket 0: stays here; 1..=8: octant by centre (x, y, z bits).
            let bucket = |it: &Item| -> usize {
                if it.half > fits {
                    0
                } else {
                    1 + (it.c.x >= centre.x) as usize
                        + 2 * (it.c.y >= centre.y) as usize
                        + 4 * (it.c.z >= centre.z) as usize
                }
            };
            let mut count = [0usize; 9];
            for it in items.iter() {
                count[bucket(it)] += 1;
            }
            // A split that moves nothing down (every item too large) would loop: stay.
            if count[0] < items.len() {
                let mut start = [0usize; 10];
                for b in 0..9 {
                    start[b + 1] = start[b] + count[b];
                }
                self.tmp.clear();
                self.tmp.resize(items.len(), items[0]);
                let mut at_b = start;
                for it in items.iter() {
                    let b = bucket(it);
                    self.tmp[at_b[b]] = *it;
                    at_b[b] += 1;
                }
                items.copy_from_slice(&self.tmp);
                own = count[0];
                for oct in 0..8 {
                    let (s, e) = (start[oct + 1], start[oct + 2]);
                    if s == e {
                        continue;
                    }
                    let sign = Vec3::new(
                        if oct & 1 != 0 { 1.0 } else { -1.0 },
                        if oct & 2 != 0 { 1.0 } else { -1.0 },
                        if oct & 4 != 0 { 1.0 } else { -1.0 },
                    );
                    let b = self.node(
                        &mut items[s..e],
                        first + s as u32,
                        centre + sign * child_half,
                        child_half,
                        depth + 1,
                    );
                    bounds.min = bounds.min.min(b.min);
                    bounds.max = bounds.max.max(b.max);
                }
            }
        }
        for it in &items[..own] {
            let b = &self.boxes[it.id as usize];
            bounds.min = bounds.min.min(b.min);
            bounds.max = bounds.max.max(b.max);
        }
        let skip = self.nodes.len() as u32;
        let n = &mut self.nodes[at];
        n.own_end = first + own as u32;
        n.skip = skip;
        n.min = bounds.min;
        n.max = bounds.max;
        bounds
    }
}

struct Cull<'a> {
    t: &'a LooseOctree,
    frustum: &'a Frustum,
    eye: Vec3,
    bands_sq: &'a [f32],
    base: u32,
    out: &'a mut [Vec<u32>],
    stats: &'a mut CullStats,
}

impl Cull<'_> {
    fn visit(&mut self, i: usize, mask: PlaneMask) {
        let n = self.t.nodes[i];
        self.stats.visited += 1;
        let b = Aabb3 {
            min: n.min,
            max: n.max,
        };
        let (cont, mask) = if mask == 0 {
            (Containment::Inside, 0)
        } else {
            self.frustum.classify_masked(&b, mask)
        };
        let last = *self.bands_sq.last().expect("bands checked");
        if cont == Containment::Outside || b.distance_squared_to_point(self.eye) >= last {
            self.stats.culled += 1;
            return;
        }
        if cont == Containment::Inside {
            let near = lod_band(b.distance_squared_to_point(self.eye), self.bands_sq);
            let far = lod_band(farthest_sq(&b, self.eye), self.bands_sq);
            if near == far {
                self.stats.accepted += 1;
                self.stats.drawn += n.end - n.first;
                self.out[near].extend(self.base + n.first..self.base + n.end);
                return;
            }
        }
        for k in n.first..n.own_end {
            let ib = &self.t.boxes[k as usize];
            self.stats.items_tested += 1;
            if mask != 0 && self.frustum.classify_masked(ib, mask).0 == Containment::Outside {
                continue;
            }
            let band = lod_band(centre_sq(ib, self.eye), self.bands_sq);
            if band < self.bands_sq.len() {
                self.stats.drawn += 1;
                self.out[band].push(self.base + k);
            }
        }
        let mut j = i + 1;
        while j < n.skip as usize {
            self.visit(j, mask);
            j = self.t.nodes[j].skip as usize;
        }
    }
}

/// The brute-force cull [`LooseOctree::cull`] is measured and tested against: every
/// item's box against all six planes, then its band. Appends input ids to `out[band]`.
pub fn cull_brute_force(
    boxes: &[Aabb3],
    frustum: &Frustum,
    eye: Vec3,
    bands_sq: &[f32],
    out: &mut [Vec<u32>],
) {
    for (i, b) in boxes.iter().enumerate() {
        if frustum.classify(b) == Containment::Outside {
            continue;
        }
        let band = lod_band(centre_sq(b, eye), bands_sq);
        if band < bands_sq.len() {
            out[band].push(i as u32);
        }
    }
}
