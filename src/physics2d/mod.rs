//! Sprite physics in 2D: broadphases behind one interface.
//!
//! * [`Broadphase`]: insert / update / remove by [`Handle`], all overlapping pairs,
//!   region queries, ray casts and k-nearest queries, [`BroadphaseStats`], `validate`.
//! * [`SpatialHash`]: uniform cells in a hash map, for objects of similar size.
//! * [`LooseQuadtree`]: a loose quadtree, for mixed sizes.
//! * [`World`]: bodies (boxes, circles; dynamic, kinematic, static), solid tiles merged
//!   into rectangles ([`TileGrid`]), contacts with begin/end events, layers; stepped
//!   deterministically.
//!
//! Conventions: x right, y up, world units (metres by convention). Boxes are closed:
//! touching boxes overlap.

mod hash;
mod quadtree;
mod tiles;
mod types;
mod world;

pub use hash::{HashParams, SpatialHash, BLOCK};
pub use quadtree::{LooseQuadtree, QuadtreeParams};
pub use tiles::{TileError, TileGrid, TileRect};
pub use types::{Aabb2, Broadphase, BroadphaseError, BroadphaseStats, Handle, Ray2, RayHit2};
pub use world::{
    Body, BodyDesc, BodyHandle, BodyKind, Collider, ContactEvent, Shape, World, WorldError,
    WorldParams,
};
