//! Picking: rays and boxes against the triangulated terrain and a game's own meshes
//! through one two-level BVH.
//!
//! The terrain is cut into square chunks (default 64×64 cells, at most 256). Each chunk
//! has a BLAS over its cells in **chunk-local** f32 coordinates (relative to the chunk's
//! f64 world origin), so picking 10⁶ m from the world origin is as precise as at the
//! origin. The chunk BLAS is built like a [`Blas`](crate::spatial::bvh::Blas) (binned
//! SAH, 32-byte depth-first nodes with skip indices) but its leaves are rectangles of
//! cells whose two triangles each are read from the chunk's heights, not stored, which
//! keeps a 1025² terrain's trees in a few megabytes. Mesh instances are BLASes of their own
//! under any invertible affine transform ([`TerrainPicker::add_instance`]). A top-level
//! BVH over the chunk and instance boxes (terrain-local f32, padded for the rounding of
//! the ray origin) finds what a ray can reach, nearest first.
//!
//! * [`TerrainPicker::closest_hit`] / [`closest_hits`](TerrainPicker::closest_hits) /
//!   [`any_hit`](TerrainPicker::any_hit): rays; errors for bad rays, `None` for a miss.
//! * [`TerrainPicker::triangles_in_box`] / [`chunks_in_box`](TerrainPicker::chunks_in_box):
//!   box queries (exact triangle–box test).
//! * [`TerrainPicker::update`] after a brush: refit the touched chunks (rebuild on SAH
//!   growth) and the TLAS; [`TerrainPicker::stats`] and
//!   [`chunk_stats`](TerrainPicker::chunk_stats) for the debug UI.
//! * One picker for every terrain: built up front from a heightfield
//!   ([`TerrainPicker::new`]), or paged over any source ([`TerrainPicker::paged`]:
//!   chunks built on demand from the source's tiles into a cache with a byte budget,
//!   the TLAS over chunk boxes from the quadtree); [`TerrainPicker::for_terrain`]
//!   chooses, and [`TerrainPicker::update_from`] follows the terrain's edits. Hits are
//!   the same either way.
//! * [`reference_hit`]: an f64 DDA over the heightfield's cells that shares no code with
//!   the BVH, for tests and `terrane bench pick`.

mod cast;
mod chunk_cache;
mod instances;
mod paged;
mod picker;
mod query;
mod reference;

pub use chunk_cache::ChunkCacheStats;
pub use paged::{PickError, DEFAULT_CHUNK_BUDGET};
pub use picker::{
    BoxHit, ChunkStats, InstanceId, PickHit, PickTarget, PickerError, PickerParams, PickerStats,
    TerrainPicker, Traversal, WorldRay,
};
pub use reference::{reference_hit, reference_hit_triangle};
