//! The brute-force reference the benchmark compares against: every leaf node tested on
//! its own against the frustum and given its level by distance, with no hierarchy.

use super::quadtree::{NodeId, QuadTree};
use super::select_ranges::LodRanges;
use crate::math::{Containment, Frustum};
use glam::Vec3;

/// For every leaf (row-major), write the level it would be drawn at (`0..levels`), or
/// `u8::MAX` when culled or beyond the view distance. Returns the number of visible
/// leaves. `out` is reused between calls.
pub fn brute_force_leaf_lod(
    tree: &QuadTree,
    frustum: &Frustum,
    cam: Vec3,
    ranges: &LodRanges,
    out: &mut Vec<u8>,
) -> usize {
    let (nx, nz) = tree.level_dims(0);
    out.clear();
    out.reserve(nx as usize * nz as usize);
    let levels = tree.levels() as usize;
    let mut visible = 0;
    for z in 0..nz {
        for x in 0..nx {
            let n = NodeId { level: 0, x, z };
            let aabb = tree.node_aabb(n);
            let mut lod = u8::MAX;
            if frustum.classify(&aabb) != Containment::Outside {
                let d = aabb.distance_to_point(cam);
                if let Some(k) = ranges.range[..levels].iter().position(|&r| d <= r) {
                    lod = k as u8;
                    visible += 1;
                }
            }
            out.push(lod);
        }
    }
    visible
}
