//! The LOD selection from the quadtree alone (no heights needed): ranges or screen-space
//! error, with frustum culling, in one traversal.

use super::context::SelectCtx;
use super::quadtree::QuadTree;
use super::select_ranges::select_ranges;
use super::select_sse::select_sse;
use super::selection::{LodError, LodMode, LodSelection, LodSettings, LodStats};
use crate::Camera;

impl QuadTree {
    /// Select the nodes to draw for `camera` from the tree alone: what
    /// [`crate::terrain::Terrain::select_into`] does. `origin` is the world position
    /// of sample (0, 0). On error `out` is left empty.
    pub fn select_into(
        &self,
        origin: glam::DVec3,
        camera: &Camera,
        settings: &LodSettings,
        out: &mut LodSelection,
    ) -> Result<(), LodError> {
        out.nodes.clear();
        out.stats = LodStats {
            mode: settings.mode,
            levels: self.levels(),
            ..LodStats::default()
        };
        let ctx = SelectCtx::new(self, origin, camera, settings)?;
        match settings.mode {
            LodMode::Ranges => select_ranges(&ctx, camera.far, settings, out),
            LodMode::ScreenSpaceError => select_sse(&ctx, settings, out),
        }
        Ok(())
    }
}
