//! CDLOD distance-range selection (Strugar 2010) with frustum culling in one depth-first
//! traversal.
//!
//! Level `k` is used within `range[k]` of the camera; `range[top] = view_distance` and
//! each finer range is the coarser one divided by `lod_ratio`. A node is subdivided when
//! its box reaches into the next finer range; children that are out of that range are
//! drawn by the parent as quadrants. Culling uses the node's min/max heights and plane
//! masks: below a node fully inside a plane that plane is not tested again.

use super::context::SelectCtx;
use super::quadtree::{NodeId, MAX_LEVELS};
use super::selection::{LodSelection, LodSettings};
use crate::math::{frustum::ALL_PLANES, Containment, PlaneMask};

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
        let existing = ctx.existing_quadrants(n, rect);
        let draw = if level == 0 || dist_sq > self.range_sq[level - 1] {
            existing
        } else {
            let mut draw = 0u8;
            for q in 0..4u8 {
                if existing & (1 << q) != 0
                    && self.visit(n.child(q), child_mask) == Outcome::OutOfRange
                {
                    draw |= 1 << q;
                }
            }
            draw
        };
        if draw != 0 {
            let rho = ctx.pixel_error_at(n, dist_sq);
            ctx.push_node(n, rect, &aabb, draw, self.r.morph[level], rho, self.out);
        }
        Outcome::Handled
    }
}
