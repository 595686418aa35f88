//! CDLOD distance-range selection (Strugar 2010) with frustum culling in one depth-first
//! traversal.
//!
//! Level `k` is used within `range[k]` of the camera; `range[top] = view_distance` and
//! each finer range is the coarser one divided by `lod_ratio`. A node is subdivided when
//! its box reaches into the next finer range; children that are out of that range are
//! drawn by the parent as quadrants. Culling uses the node's min/max heights and plane
//! masks: below a node fully inside a plane that plane is not tested again.

use super::context::Rect;
use super::context::SelectCtx;
use super::quadtree::ChildBoxes;
use super::quadtree::{NodeId, MAX_LEVELS};
use super::selection::{LodSelection, LodSettings};
use crate::math::{frustum::ALL_PLANES, Aabb3, Containment, PlaneMask};
use glam::{Vec3, Vec4};

/// Per-level ranges and morph start/end distances (metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LodRanges {
    /// `range[k]`: farthest distance at which level `k` is drawn.
    pub range: [f32; MAX_LEVELS],
    /// `[start, end]` of the morph to level `k+1`; `end = range[k]`.
    pub morph: [[f32; 2]; MAX_LEVELS],
}

impl LodRanges {
    /// Ranges for `levels` levels.
    pub fn new(levels: u32, view_distance: f32, ratio: f32, morph_fraction: f32) -> Self {
        let mut range = [0f32; MAX_LEVELS];
        let mut morph = [[0f32; 2]; MAX_LEVELS];
        let top = levels as usize - 1;
        range[top] = view_distance;
        for k in (0..top).rev() {
            range[k] = range[k + 1] / ratio;
        }
        for k in 0..=top {
            let prev = if k == 0 { 0.0 } else { range[k - 1] };
            morph[k] = [range[k] - morph_fraction * (range[k] - prev), range[k]];
        }
        Self { range, morph }
    }
}

struct Ranges<'a, 'b> {
    ctx: &'a SelectCtx<'b>,
    r: LodRanges,
    /// `range[k]²`, compared with squared box distances.
    range_sq: [f32; MAX_LEVELS],
    out: &'a mut LodSelection,
}

#[derive(PartialEq)]
enum Outcome {
    OutOfRange,
    Culled,
    Handled,
}

pub(crate) fn select_ranges(
    ctx: &SelectCtx<'_>,
    camera_far: f32,
    s: &LodSettings,
    out: &mut LodSelection,
) {
    let tree = ctx.tree;
    let levels = tree.levels();
    let view = s.view_distance.unwrap_or(camera_far);
    let r = LodRanges::new(levels, view, s.lod_ratio, s.morph_fraction);
    // CDLOD needs each range to exceed the previous one by a node diagonal, or a node
    // subdivided for the finer range may reach past its own range.
    for k in 1..levels as usize {
        let side = tree.node_cells(k as u32) as f32 * tree.spacing();
        let ext = tree.level_max_extent(k as u32);
        let diag = (2.0 * side * side + ext * ext).sqrt();
        if r.range[k] - r.range[k - 1] < diag {
            out.stats.view_distance_too_small = true;
        }
    }
    let range_sq = r.range.map(|v| v * v);
    let mut st = Ranges {
        ctx,
        r,
        range_sq,
        out,
    };
    st.visit(tree.root(), ALL_PLANES);
}

impl Ranges<'_, '_> {
    /// The root (and any node reached alone): one box, the scalar tests.
    fn visit(&mut self, n: NodeId, mask: PlaneMask) -> Outcome {
        let ctx = self.ctx;
        let level = n.level as usize;
        let stats = &mut self.out.stats;
        stats.visited += 1;
        stats.visited_per_level[level] += 1;
        let rect = ctx.tree.cell_rect(n);
        let aabb = ctx.tree.aabb_of(n, rect);
        let mut child_mask = mask;
        if mask != 0 {
            let (c, m) = ctx.frustum.classify_masked(&aabb, mask);
            if c == Containment::Outside {
                stats.culled += 1;
                stats.culled_per_level[level] += 1;
                return Outcome::Culled;
            }
            child_mask = m;
        }
        let dist_sq = aabb.distance_squared_to_point(ctx.cam);
        if dist_sq > self.range_sq[level] {
            return Outcome::OutOfRange;
        }
        self.in_range(n, rect, &aabb, child_mask, dist_sq);
        Outcome::Handled
    }

    /// A node that is visible and within its level's range: subdivide it where it
    /// reaches into the next finer range, and draw the quadrants its children leave.
    fn in_range(
        &mut self,
        n: NodeId,
        rect: Rect,
        aabb: &Aabb3,
        child_mask: PlaneMask,
        dist_sq: f32,
    ) {
        let ctx = self.ctx;
        let level = n.level as usize;
        if !self.subdivides(level, dist_sq) {
            return self.draw_whole(n, rect, aabb, dist_sq);
        }
        let existing = ctx.existing_quadrants(n, rect);
        let draw = self.children(n, rect, existing, child_mask);
        if draw != 0 {
            let rho = ctx.pixel_error_at(n, dist_sq);
            ctx.push_node(n, rect, aabb, draw, self.r.morph[level], rho, self.out);
        }
    }

    /// Whether a node at `level`, in range and `dist_sq` m² from the camera, reaches
    /// into the next finer range (and so is subdivided). Written as "not beyond the
    /// range" so that a NaN distance subdivides, as it always has.
    #[inline(always)]
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    fn subdivides(&self, level: usize, dist_sq: f32) -> bool {
        level > 0 && !(dist_sq > self.range_sq[level - 1])
    }

    /// Draw `n` with all its existing quadrants: a node in range that is not
    /// subdivided. Inlined where the children are tested, so most selected nodes cost
    /// no recursive call.
    #[inline(always)]
    fn draw_whole(&mut self, n: NodeId, rect: Rect, aabb: &Aabb3, dist_sq: f32) {
        let ctx = self.ctx;
        let existing = ctx.existing_quadrants(n, rect);
        let rho = ctx.pixel_error_at(n, dist_sq);
        let morph = self.r.morph[n.level as usize];
        ctx.push_node(n, rect, aabb, existing, morph, rho, self.out);
    }

    /// Visit the existing children of `n` (quadrant bits `existing`): their four boxes
    /// are culled and measured against the camera in one SIMD pass
    /// ([`crate::math::Frustum::classify4_masked`], the same arithmetic as the scalar
    /// test), then each visible child within range is handled in quadrant order. Returns
    /// the quadrants `n` must draw itself (children out of the finer range).
    fn children(&mut self, n: NodeId, rect: Rect, existing: u8, mask: PlaneMask) -> u8 {
        let ctx = self.ctx;
        let tree = ctx.tree;
        let level = n.level as usize - 1;
        let kids = [0, 1, 2, 3].map(|q| n.child(q));
        let ChildBoxes { lo, hi, rects, .. } = tree.child_boxes(n, rect, existing);
        let count = existing.count_ones();
        let stats = &mut self.out.stats;
        stats.visited += count;
        stats.visited_per_level[level] += count;
        let (outside, masks) = if mask != 0 {
            ctx.frustum.classify4_masked(lo, hi, mask)
        } else {
            (0, [0; 4])
        };
        let culled = outside & existing as u32;
        stats.culled += culled.count_ones();
        stats.culled_per_level[level] += culled.count_ones();
        // Squared distance from the camera to each box, as `Aabb3::distance_squared_to_point`
        // computes it (x² + y² + z², left to right).
        let cam = [ctx.cam.x, ctx.cam.y, ctx.cam.z].map(Vec4::splat);
        let d = [0, 1, 2].map(|a| (lo[a] - cam[a]).max(cam[a] - hi[a]).max(Vec4::ZERO));
        let dist_sq = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).to_array();
        // Lanes as scalars once (a vector indexed by a variable goes through memory).
        let (lo, hi) = (lo.map(|v| v.to_array()), hi.map(|v| v.to_array()));
        let mut draw = 0u8;
        for q in 0..4 {
            if existing & (1 << q) == 0 || culled & (1 << q) != 0 {
                continue;
            }
            if dist_sq[q] > self.range_sq[level] {
                draw |= 1 << q;
                continue;
            }
            let b = Aabb3 {
                min: Vec3::new(lo[0][q], lo[1][q], lo[2][q]),
                max: Vec3::new(hi[0][q], hi[1][q], hi[2][q]),
            };
            if self.subdivides(level, dist_sq[q]) {
                self.in_range(kids[q], rects[q], &b, masks[q], dist_sq[q]);
            } else {
                self.draw_whole(kids[q], rects[q], &b, dist_sq[q]);
            }
        }
        draw
    }
}
