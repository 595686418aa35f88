//! Selection settings, output and statistics (plain data shared by the renderer, the
//! debug UI and the benchmark).

use super::quadtree::{NodeId, MAX_LEVELS};
use crate::CameraError;

/// Which LOD policy a selection uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LodMode {
    /// CDLOD distance ranges with vertex morphing (Strugar 2010).
    #[default]
    Ranges,
    /// Screen-space error refinement under a hard node budget.
    ScreenSpaceError,
}

impl LodMode {
    /// `"ranges"` or `"sse"`.
    pub fn name(&self) -> &'static str {
        match self {
            LodMode::Ranges => "ranges",
            LodMode::ScreenSpaceError => "sse",
        }
    }
}

/// Knobs of a selection. Every field has a default; each mode reads its own fields.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LodSettings {
    /// Policy (default [`LodMode::Ranges`]).
    pub mode: LodMode,
    /// Ranges: distance (metres) of the coarsest level's range; nothing farther is
    /// selected. `None` (default) uses the camera's far plane.
    pub view_distance: Option<f32>,
    /// Ranges: each level's range is `ratio` times the next finer one (default 2, > 1).
    pub lod_ratio: f32,
    /// Ranges: fraction of each level's range (measured from the previous range) over
    /// which vertices morph to the coarser level (default 0.2, in (0, 1]).
    pub morph_fraction: f32,
    /// SSE: largest projected error in pixels a selected node may have (default 1).
    pub max_pixel_error: f32,
    /// SSE: most nodes a selection may contain (default 4096). Never exceeded.
    pub node_budget: u32,
}

impl Default for LodSettings {
    fn default() -> Self {
        Self {
            mode: LodMode::Ranges,
            view_distance: None,
            lod_ratio: 2.0,
            morph_fraction: 0.2,
            max_pixel_error: 1.0,
            node_budget: 4096,
        }
    }
}

impl LodSettings {
    /// Screen-space-error settings with the given error and budget.
    pub fn sse(max_pixel_error: f32, node_budget: u32) -> Self {
        Self {
            mode: LodMode::ScreenSpaceError,
            max_pixel_error,
            node_budget,
            ..Self::default()
        }
    }
}

/// Why a selection cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LodError {
    /// The camera is unusable.
    #[error(transparent)]
    Camera(#[from] CameraError),
    /// A setting is out of range.
    #[error("invalid LOD setting: {0}")]
    Setting(String),
}

/// One node to draw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SelectedNode {
    /// Which node (level 0 = leaf = finest).
    pub id: NodeId,
    /// Quadrants to draw: bit `q` set draws child quadrant `q` (bit 0 of `q`: +X half,
    /// bit 1: +Z half), i.e. 1 = (−X,−Z), 2 = (+X,−Z), 4 = (−X,+Z), 8 = (+X,+Z).
    /// Quadrants outside the heightfield are never set.
    pub quadrants: u8,
    /// Terrain-local X and Z of the node's min corner, metres.
    pub min_xz: [f32; 2],
    /// Unclipped side length of the node, metres (`leaf_size · 2^level · spacing`).
    pub size: f32,
    /// Smallest / largest height in the node, metres.
    pub min_height: f32,
    /// Largest height in the node, metres.
    pub max_height: f32,
    /// Distance (metres, from the camera to a vertex) where morphing to the next coarser
    /// level starts and where it is complete. SSE mode: both `f32::INFINITY` (no morph).
    pub morph: [f32; 2],
    /// The node's geometric error projected to pixels (`ε·H / (2·d·tan(fov/2))`, d the
    /// distance from the camera to the node's box).
    pub pixel_error: f32,
}

/// What a selection cost and produced. `Copy`, so the UI and benchmarks can keep
/// histories of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LodStats {
    /// Mode used.
    pub mode: LodMode,
    /// Levels in the tree.
    pub levels: u32,
    /// Nodes visited (bounding box examined).
    pub visited: u32,
    /// Nodes rejected by the frustum.
    pub culled: u32,
    /// Nodes in the selection.
    pub selected: u32,
    /// Per level (index 0 = leaves): visited nodes.
    pub visited_per_level: [u32; MAX_LEVELS],
    /// Per level: culled nodes.
    pub culled_per_level: [u32; MAX_LEVELS],
    /// Per level: selected nodes.
    pub selected_per_level: [u32; MAX_LEVELS],
    /// Triangles drawn if each node is a `leaf_size × leaf_size` grid patch (two
    /// triangles per quad), counting only drawn quadrants and clipping at the edges.
    pub triangles: u64,
    /// Largest projected error of a selected node, pixels (0 when nothing is selected).
    pub max_pixel_error: f32,
    /// Node budget in force (`u32::MAX` in ranges mode: no budget).
    pub node_budget: u32,
    /// SSE: the budget stopped refinement before every node met `max_pixel_error`.
    pub budget_hit: bool,
    /// Ranges: some level's range is closer to the next one than a node diagonal, so
    /// morphs can be cut short and seams may appear (raise the view distance or ratio).
    pub view_distance_too_small: bool,
}

impl Default for LodStats {
    fn default() -> Self {
        Self {
            mode: LodMode::Ranges,
            levels: 0,
            visited: 0,
            culled: 0,
            selected: 0,
            visited_per_level: [0; MAX_LEVELS],
            culled_per_level: [0; MAX_LEVELS],
            selected_per_level: [0; MAX_LEVELS],
            triangles: 0,
            max_pixel_error: 0.0,
            node_budget: u32::MAX,
            budget_hit: false,
            view_distance_too_small: false,
        }
    }
}

/// The result of a selection: nodes to draw and what it cost. Reuse one value across
/// frames with [`super::Terrain::select_into`] to avoid allocations.
#[derive(Clone, Debug, Default)]
pub struct LodSelection {
    /// Nodes to draw, in a deterministic depth-first order (children in quadrant order
    /// 0..4; in ranges mode a partial node follows its selected children).
    pub nodes: Vec<SelectedNode>,
    /// Statistics.
    pub stats: LodStats,
    pub(crate) scratch: super::sse_scratch::SseScratch,
}

impl PartialEq for LodSelection {
    fn eq(&self, o: &Self) -> bool {
        self.nodes == o.nodes && self.stats == o.stats
    }
}
