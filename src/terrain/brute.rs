//! The brute-force baselines the LOD benchmark compares against, one per selection mode:
//! every leaf node tested on its own against the frustum and given its level by distance
//! (ranges) or by the projected error of the nodes over it (screen-space error), with no
//! hierarchy.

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

/// The screen-space-error counterpart of [`brute_force_leaf_lod`]: every leaf
/// (row-major) tested on its own against the frustum and, when visible, given the
/// coarsest level whose node over it projects its geometric error to at most
/// `max_pixel_error` pixels (`ε·pixel_scale / d`, d the camera–box distance, as the
/// selection computes it; [`crate::Camera::pixel_scale`]), searched from the root down
/// with no hierarchy shared between leaves, no node budget and no neighbour balancing.
/// Writes `u8::MAX` for culled leaves; returns the number of visible leaves.
pub fn brute_force_leaf_sse(
    tree: &QuadTree,
    frustum: &Frustum,
    cam: Vec3,
    pixel_scale: f32,
    max_pixel_error: f32,
    out: &mut Vec<u8>,
) -> usize {
    let (nx, nz) = tree.level_dims(0);
    out.clear();
    out.reserve(nx as usize * nz as usize);
    let top = tree.levels() - 1;
    let mut visible = 0;
    for z in 0..nz {
        for x in 0..nx {
            let leaf = NodeId { level: 0, x, z };
            let mut lod = u8::MAX;
            if frustum.classify(&tree.node_aabb(leaf)) != Containment::Outside {
                visible += 1;
                lod = 0;
                for k in (1..=top).rev() {
                    let n = NodeId {
                        level: k as u8,
                        x: x >> k,
                        z: z >> k,
                    };
                    let e = tree.error(n);
                    let d = tree.node_aabb(n).distance_to_point(cam);
                    let px = if e == 0.0 {
                        0.0
                    } else if d > 0.0 {
                        e * pixel_scale / d
                    } else {
                        f32::INFINITY
                    };
                    if px <= max_pixel_error {
                        lod = k as u8;
                        break;
                    }
                }
            }
            out.push(lod);
        }
    }
    visible
}
