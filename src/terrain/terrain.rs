use super::brush::{self, Brush, BrushError};
use super::context::SelectCtx;
use super::history::EditHistory;
use super::quadtree::{QuadTree, QuadTreeError};
use super::select_ranges::select_ranges;
use super::select_sse::select_sse;
use super::selection::{LodError, LodMode, LodSelection, LodSettings, LodStats};
use crate::heightfield::{Heightfield, SampleRect};
use crate::Camera;

/// A heightfield with its LOD quadtree: what a game keeps per terrain and asks each
/// frame for the nodes to draw.
#[derive(Clone, Debug)]
pub struct Terrain {
    hf: Heightfield,
    tree: QuadTree,
}

impl Terrain {
    /// Build the quadtree over `hf` with leaves of `leaf_size` cells (a power of two in
    /// 2..=256; 32 is a good default). The renderer draws every node as a
    /// `leaf_size × leaf_size` grid patch.
    pub fn new(hf: Heightfield, leaf_size: u32) -> Result<Self, QuadTreeError> {
        let tree = QuadTree::build(&hf, leaf_size)?;
        Ok(Self { hf, tree })
    }

    /// The heights.
    pub fn heightfield(&self) -> &Heightfield {
        &self.hf
    }

    /// The quadtree.
    pub fn tree(&self) -> &QuadTree {
        &self.tree
    }

    /// Select the nodes to draw for `camera` (a new allocation; see
    /// [`Terrain::select_into`] for the per-frame form).
    pub fn select(
        &self,
        camera: &Camera,
        settings: &LodSettings,
    ) -> Result<LodSelection, LodError> {
        let mut out = LodSelection::default();
        self.select_into(camera, settings, &mut out)?;
        Ok(out)
    }

    /// Select into `out`, reusing its allocations. On error `out` is left empty.
    pub fn select_into(
        &self,
        camera: &Camera,
        settings: &LodSettings,
        out: &mut LodSelection,
    ) -> Result<(), LodError> {
        self.tree
            .select_into(self.hf.origin(), camera, settings, out)
    }

    /// Apply a brush and update the quadtree along the touched nodes only. Returns the
    /// rectangle of samples that changed (`None`: the brush missed the terrain); the
    /// picker and the GPU height texture refresh from it.
    pub fn apply_brush(&mut self, b: &Brush) -> Result<Option<SampleRect>, BrushError> {
        let r = brush::apply(&mut self.hf, b)?;
        if let Some(r) = r {
            self.tree.update_region(&self.hf, r);
        }
        Ok(r)
    }

    /// [`Terrain::apply_brush`], keeping the changed samples' previous values in
    /// `history` (in its open stroke, or as a stroke of its own) so that
    /// [`Terrain::undo`] can restore them.
    pub fn apply_brush_recorded(
        &mut self,
        b: &Brush,
        history: &mut EditHistory,
    ) -> Result<Option<SampleRect>, BrushError> {
        let Some((rect, ..)) = brush::footprint(&self.hf, b)? else {
            return Ok(None);
        };
        history.record(&self.hf, rect);
        self.apply_brush(b)
    }

    /// Undo the last stroke of `history`, exactly; the quadtree follows. Returns the
    /// rectangles that changed (empty: nothing to undo), for the picker and renderer.
    pub fn undo(&mut self, history: &mut EditHistory) -> Vec<SampleRect> {
        let rects = history.undo(&mut self.hf);
        for r in &rects {
            self.tree.update_region(&self.hf, *r);
        }
        rects
    }

    /// Redo the last undone stroke of `history`; see [`Terrain::undo`].
    pub fn redo(&mut self, history: &mut EditHistory) -> Vec<SampleRect> {
        let rects = history.redo(&mut self.hf);
        for r in &rects {
            self.tree.update_region(&self.hf, *r);
        }
        rects
    }

    /// Take the heightfield back.
    pub fn into_heightfield(self) -> Heightfield {
        self.hf
    }
}

impl QuadTree {
    /// Select the nodes to draw for `camera` from the tree alone (no heights needed):
    /// what [`Terrain::select_into`] does, for a terrain whose heights are streamed.
    /// `origin` is the world position of sample (0, 0). On error `out` is left empty.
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
