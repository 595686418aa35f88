//! Sprite physics in 2D: broadphases behind one interface.
//!
//! * [`Broadphase`]: insert / update / remove by [`Handle`], all overlapping pairs,
//!   region queries, ray casts and k-nearest queries, [`BroadphaseStats`], `validate`.
//! * [`SpatialHash`]: uniform cells in a hash map, for objects of similar size.
//! * [`LooseQuadtree`]: a loose quadtree, for mixed sizes.
//!
//! Conventions: x right, y up, world units (metres by convention). Boxes are closed:
//! touching boxes overlap.

mod hash;
mod quadtree;
mod types;

pub use hash::{HashParams, SpatialHash, BLOCK};
pub use quadtree::{LooseQuadtree, QuadtreeParams};
pub use types::{Aabb2, Broadphase, BroadphaseError, BroadphaseStats, Handle, Ray2, RayHit2};
