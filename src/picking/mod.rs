//! Terrain picking: rays against the triangulated heightfield through a two-level BVH.
//!
//! The terrain is cut into square chunks (default 64×64 cells). Each chunk has a
//! [`Blas`] over its triangles in **chunk-local** f32 coordinates (relative to the
//! chunk's f64 world origin), so picking 10⁶ m from the world origin is as precise as at
//! the origin. A top-level BVH over the chunk boxes (terrain-local, padded for the f32
//! rounding of the ray origin) finds the chunks a ray can reach.
//!
//! Status (issue 3, in progress): closest hit (single and batch), any hit, refit after
//! edits with rebuild on SAH degradation, an f64 DDA reference. Not yet: arbitrary
//! affine instances in the TLAS, AABB queries, the comparison with other BVH crates.

mod picker;
mod reference;

pub use picker::{
    PickHit, PickerError, PickerParams, PickerStats, TerrainPicker, Traversal, WorldRay,
};
pub use reference::reference_hit;
