//! A BVH over axis-aligned boxes (props, moving instances), built by either builder and
//! rebuilt in place.

use super::lbvh::{build_lbvh, LbvhScratch};
use super::node::{sah_cost, tree_depth, BvhNode};
use super::params::{BuildParams, Builder, BvhError};
use super::ray::BoxRay;
use super::traverse::{walk_boxes, walk_near_first};
use super::validate::{refit_nodes, validate_nodes, EMPTY};
use crate::math::{Aabb3, Ray, RayError};

/// A bounding volume hierarchy over boxes: the same 32-byte depth-first nodes as
/// [`Blas`](super::Blas), built with binned SAH or as an LBVH ([`BuildParams::builder`]).
/// Boxes are kept in leaf order. [`BoxBvh::rebuild`] reuses every buffer, so a set that
/// moves every frame is rebuilt without allocating once warm.
///
/// Ids are the boxes' indices in the slice last given to [`BoxBvh::build`] or
/// [`BoxBvh::rebuild`].
#[derive(Clone, Debug, Default)]
pub struct BoxBvh {
    nodes: Vec<BvhNode>,
    /// Slot (leaf order) → box id.
    ids: Vec<u32>,
    /// Boxes in leaf order.
    boxes: Vec<Aabb3>,
    params: BuildParams,
    scratch: LbvhScratch,
}

/// The closest box a ray enters ([`BoxBvh::closest_box`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoxRayHit {
    /// The box's id.
    pub id: u32,
    /// Ray parameter where the ray enters the box (its `t_min` when it starts inside).
    pub t: f32,
}

impl BoxBvh {
    /// Build over `boxes` with `params` (`max_leaf` boxes per leaf; for
    /// [`Builder::BinnedSah`] also `bins` and the costs). Errors for bad parameters, a
    /// box that is not finite or has `min > max`, or 2²⁴ boxes or more.
    pub fn build(boxes: &[Aabb3], params: BuildParams) -> Result<Self, BvhError> {
        let mut bvh = BoxBvh {
            params,
            ..BoxBvh::default()
        };
        bvh.rebuild(boxes)?;
        Ok(bvh)
    }

    /// Build again over `boxes` (any count) with the same parameters, reusing the
    /// buffers. On error the tree is left empty.
    pub fn rebuild(&mut self, boxes: &[Aabb3]) -> Result<(), BvhError> {
        self.nodes.clear();
        self.ids.clear();
        self.boxes.clear();
        self.params.check()?;
        if boxes.len() >= 1 << 24 {
            return Err(BvhError::TooMany(boxes.len()));
        }
        if let Some(i) = boxes.iter().position(|b| !b.is_valid()) {
            return Err(BvhError::BadBox(i));
        }
        let bound = |i: usize| (boxes[i].min, boxes[i].max);
        match self.params.builder {
            Builder::Lbvh => {
                build_lbvh(
                    boxes.len(),
                    bound,
                    self.params.max_leaf,
                    &mut self.scratch,
                    &mut self.nodes,
                    &mut self.ids,
                );
                // Gather in leaf order once, then fit the boxes reading them in order.
                self.boxes
                    .extend(self.ids.iter().map(|&i| boxes[i as usize]));
                let leaf = &self.boxes;
                refit_nodes(&mut self.nodes, |first, count| {
                    leaf[first..first + count]
                        .iter()
                        .fold(EMPTY, |(a, b), x| (a.min(x.min), b.max(x.max)))
                });
            }
            Builder::BinnedSah => {
                let (nodes, ids) = super::build_tree((0..boxes.len()).map(bound), &self.params);
                self.nodes = nodes;
                self.ids = ids;
                self.boxes
                    .extend(self.ids.iter().map(|&i| boxes[i as usize]));
            }
        }
        Ok(())
    }

    /// The node array (depth-first, skip indices).
    pub fn nodes(&self) -> &[BvhNode] {
        &self.nodes
    }
    /// Number of boxes.
    pub fn len(&self) -> usize {
        self.boxes.len()
    }
    /// Whether there are no boxes.
    pub fn is_empty(&self) -> bool {
        self.boxes.is_empty()
    }
    /// The parameters it is built with.
    pub fn params(&self) -> BuildParams {
        self.params
    }
    /// Levels of the tree (1 for one leaf, 0 when empty).
    pub fn depth(&self) -> u32 {
        tree_depth(&self.nodes)
    }
    /// SAH cost, as [`Blas::sah_cost`](super::Blas::sah_cost) (boxes as primitives).
    pub fn sah_cost(&self) -> f32 {
        sah_cost(&self.nodes, &self.params)
    }
    /// Heap bytes held (nodes, ids, boxes and the builder's scratch), capacities.
    pub fn memory_bytes(&self) -> usize {
        self.nodes.capacity() * 32
            + self.ids.capacity() * 4
            + self.boxes.capacity() * 24
            + self.scratch.memory_bytes()
    }

    /// Check every invariant: the node structure (as [`Blas::validate`](super::Blas)),
    /// every box in exactly one leaf, inside its leaf's box, and the ids a permutation.
    pub fn validate(&self) -> Result<(), String> {
        validate_nodes(&self.nodes, self.boxes.len(), |k| {
            (self.boxes[k].min, self.boxes[k].max)
        })?;
        let mut seen = vec![false; self.ids.len()];
        for &id in &self.ids {
            match seen.get_mut(id as usize) {
                Some(s) if !*s => *s = true,
                _ => return Err(format!("box id {id} repeated or out of range")),
            }
        }
        Ok(())
    }

    /// Ids of the boxes overlapping `query` (closed), ascending, into `out` (cleared).
    pub fn in_box(&self, query: &Aabb3, out: &mut Vec<u32>) {
        out.clear();
        walk_boxes(&self.nodes, query.min, query.max, |first, count| {
            for k in first..first + count {
                let b = &self.boxes[k];
                if b.min.cmple(query.max).all() && b.max.cmpge(query.min).all() {
                    out.push(self.ids[k]);
                }
            }
        });
        out.sort_unstable();
    }

    /// The closest primitive along `ray` (within its interval): `hit(id, ray, t_max)`
    /// tests the primitive whose box the ray reaches and returns its `t` when it is hit
    /// at or before `t_max`. Near-first traversal. Of equal `t`, the smaller id wins.
    /// Errors for a bad ray.
    pub fn closest_hit(
        &self,
        ray: &Ray,
        mut hit: impl FnMut(u32, &Ray, f32) -> Option<f32>,
    ) -> Result<Option<BoxRayHit>, RayError> {
        self.closest_slot(ray, |_, id, t_max| hit(id, ray, t_max))
    }

    /// The box the ray enters first, the boxes themselves being the primitives (entry
    /// by [`ray_box_entry`]). See [`BoxBvh::closest_hit`].
    pub fn closest_box(&self, ray: &Ray) -> Result<Option<BoxRayHit>, RayError> {
        let br = BoxRay::new(ray);
        self.closest_slot(ray, |slot, _, t_max| {
            entry(&br, &self.boxes[slot], ray.t_min, t_max)
        })
    }

    fn closest_slot(
        &self,
        ray: &Ray,
        mut hit: impl FnMut(usize, u32, f32) -> Option<f32>,
    ) -> Result<Option<BoxRayHit>, RayError> {
        ray.validate()?;
        let br = BoxRay::new(ray);
        let mut best: Option<BoxRayHit> = None;
        let mut t_max = ray.t_max;
        walk_near_first(&self.nodes, &br, ray.t_min, &mut t_max, &mut |n, t_max| {
            let (first, count) = n.leaf_range();
            for k in first..first + count {
                let id = self.ids[k];
                if let Some(t) = hit(k, id, *t_max) {
                    let closer = match best {
                        None => t <= *t_max,
                        Some(b) => t < b.t || (t == b.t && id < b.id),
                    };
                    if closer {
                        *t_max = t;
                        best = Some(BoxRayHit { id, t });
                    }
                }
            }
            false
        });
        Ok(best)
    }
}

/// Where `ray` enters the closed box `b` within its interval: the traversal's slab test
/// (conservative in f32), kept only at or before `t_max`. A brute-force loop over boxes
/// with it gives exactly [`BoxBvh::closest_box`]'s answer. `None` for a bad ray.
pub fn ray_box_entry(ray: &Ray, b: &Aabb3) -> Option<f32> {
    ray.validate().ok()?;
    entry(&BoxRay::new(ray), b, ray.t_min, ray.t_max)
}

#[inline]
fn entry(br: &BoxRay, b: &Aabb3, t_min: f32, t_max: f32) -> Option<f32> {
    let n = BvhNode {
        min: b.min.to_array(),
        skip: 0,
        max: b.max.to_array(),
        prims: 0,
    };
    br.enter(&n, t_min, t_max).filter(|&t| t <= t_max)
}
