//! Per-selection state shared by both policies: the camera in terrain-local space, the
//! frustum, and helpers that turn a node into a [`SelectedNode`].

use super::quadtree::{NodeId, QuadTree};
use super::selection::{LodError, LodSelection, LodSettings, SelectedNode};
use crate::math::{Aabb3, Frustum};
use crate::Camera;
use glam::{DVec3, Vec3};

pub(crate) struct SelectCtx<'a> {
    pub tree: &'a QuadTree,
    pub frustum: Frustum,
    /// Camera position relative to the terrain origin.
    pub cam: Vec3,
    /// `H / (2 tan(fov/2))`.
    pub pixel_scale: f32,
}

impl<'a> SelectCtx<'a> {
    pub fn new(
        tree: &'a QuadTree,
        origin: DVec3,
        camera: &Camera,
        settings: &LodSettings,
    ) -> Result<Self, LodError> {
        camera.validate()?;
        let bad = |m: &str| Err(LodError::Setting(m.into()));
        if !(settings.lod_ratio.is_finite() && settings.lod_ratio > 1.0) {
            return bad("lod_ratio must be finite and > 1");
        }
        if !(settings.morph_fraction > 0.0 && settings.morph_fraction <= 1.0) {
            return bad("morph_fraction must be in (0, 1]");
        }
        if let Some(v) = settings.view_distance {
            if !(v.is_finite() && v > 0.0) {
                return bad("view_distance must be finite and > 0");
            }
        }
        if !(settings.max_pixel_error.is_finite() && settings.max_pixel_error >= 0.0) {
            return bad("max_pixel_error must be finite and >= 0");
        }
        Ok(Self {
            tree,
            frustum: Frustum::from_view_projection(camera.view_projection(origin)),
            cam: camera.local_position(origin),
            pixel_scale: camera.pixel_scale(),
        })
    }

    /// Projected error of a node in pixels; infinite when the camera is inside a box
    /// with non-zero error.
    #[inline]
    pub fn pixel_error(&self, n: NodeId, aabb: &Aabb3) -> f32 {
        self.pixel_error_at(n, aabb.distance_squared_to_point(self.cam))
    }

    /// As [`SelectCtx::pixel_error`], from the squared camera–box distance.
    #[inline]
    pub fn pixel_error_at(&self, n: NodeId, dist_sq: f32) -> f32 {
        let e = self.tree.error(n);
        if e == 0.0 {
            return 0.0;
        }
        let d = dist_sq.sqrt();
        if d <= 0.0 {
            f32::INFINITY
        } else {
            e * self.pixel_scale / d
        }
    }

    /// Quadrant mask of the children of `n` that exist (all four for leaves, which are
    /// drawn as four quarter patches, clipped like any node). `rect` is the node's
    /// [`QuadTree::cell_rect`].
    #[inline]
    pub fn existing_quadrants(&self, n: NodeId, (x0, z0, x1, z1): Rect) -> u8 {
        let half = self.tree.node_cells(n.level as u32) / 2;
        let has_x = x0 + half < x1;
        let has_z = z0 + half < z1;
        1 | (has_x as u8) << 1 | (has_z as u8) << 2 | ((has_x && has_z) as u8) << 3
    }

    /// Triangles of the drawn quadrants of `n`.
    #[inline]
    pub(crate) fn triangles(&self, n: NodeId, (x0, z0, x1, z1): Rect, quadrants: u8) -> u64 {
        let t = self.tree;
        let full = t.node_cells(n.level as u32);
        if x1 - x0 == full && z1 - z0 == full {
            // Unclipped: each quadrant is (leaf_size/2)² quads.
            let h = (t.leaf_size() / 2) as u64;
            return 2 * h * h * quadrants.count_ones() as u64;
        }
        let half = full / 2;
        let step = 1u32 << n.level;
        let mut tris = 0u64;
        for q in 0..4u8 {
            if quadrants & (1 << q) == 0 {
                continue;
            }
            let qx0 = x0 + (q & 1) as u32 * half;
            let qz0 = z0 + (q >> 1) as u32 * half;
            let w = (qx0 + half).min(x1).saturating_sub(qx0);
            let d = (qz0 + half).min(z1).saturating_sub(qz0);
            tris += 2 * w.div_ceil(step) as u64 * d.div_ceil(step) as u64;
        }
        tris
    }

    /// Append a node to the selection and count it in the stats.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn push_node(
        &self,
        n: NodeId,
        rect: Rect,
        aabb: &Aabb3,
        quadrants: u8,
        morph: [f32; 2],
        pixel_error: f32,
        out: &mut LodSelection,
    ) {
        let t = self.tree;
        out.nodes.push(SelectedNode {
            id: n,
            quadrants,
            min_xz: [aabb.min.x, aabb.min.z],
            size: t.node_cells(n.level as u32) as f32 * t.spacing(),
            min_height: aabb.min.y,
            max_height: aabb.max.y,
            morph,
            pixel_error,
        });
        let stats = &mut out.stats;
        stats.selected += 1;
        stats.selected_per_level[n.level as usize] += 1;
        stats.triangles += self.triangles(n, rect, quadrants);
        stats.max_pixel_error = stats.max_pixel_error.max(pixel_error);
    }
}

/// A node's cell rectangle `(x0, z0, x1, z1)`, see [`QuadTree::cell_rect`].
pub(crate) type Rect = (u32, u32, u32, u32);
