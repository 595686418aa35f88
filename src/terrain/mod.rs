//! Terrain LOD: the min/max/error quadtree, CDLOD distance-range and screen-space-error
//! selection with frustum culling, and brush edits with undo and redo.
//!
//! Typical use: build a [`Terrain`] once, then each frame call
//! [`Terrain::select_into`] with the camera and draw the returned nodes.

mod brush;
mod brute;
mod context;
pub mod draw;
mod edit;
mod error_metric;
mod history;
mod quadtree;
mod quadtree_source;
mod save;
mod select;
mod select_ranges;
mod select_sse;
mod selection;
mod sidecar;
mod sse_scratch;
#[allow(clippy::module_inception)]
mod terrain;

pub use brush::{Brush, BrushError, BrushKind};
pub use brute::{brute_force_leaf_lod, brute_force_leaf_sse};
pub use history::{EditHistory, HistoryStats, DEFAULT_HISTORY_BUDGET};
pub use quadtree::{NodeId, QuadTree, QuadTreeError, MAX_LEVELS};
pub use quadtree_source::{SourceBuildOptions, SourceBuildStats, SourceTreeError};
pub use save::{StreamSaveReport, WholeSave};
pub use select_ranges::LodRanges;
pub use selection::{LodError, LodMode, LodSelection, LodSettings, LodStats, SelectedNode};
pub use sidecar::{open_tree, sidecar_path, SidecarKey, TreeOpenReport};
pub use terrain::{StreamFrameStats, StreamOpenReport, StreamOptions, Terrain, TerrainError};
