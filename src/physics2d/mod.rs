//! The deterministic 2D world: bodies (boxes, circles; dynamic, kinematic, static),
//! contacts with begin/end events, collision layers, solid tiles merged into
//! rectangles ([`TileGrid`]), stepped deterministically ([`World::step`]); and the glue
//! from a tile map's solid tiles to static bodies ([`add_map_solids`]).
//!
//! The world is generic over its broadphase: any [`Broadphase`] of [`crate::spatial`]
//! ([`SpatialHash`], [`LooseQuadtree`]) or a game's own. Those structures and the 2D
//! primitives ([`Aabb2`], [`Ray2`]) live in `spatial` and `math`; they are re-exported
//! here so that a game using the world needs one import.
//!
//! Conventions: x right, y up, world units (metres by convention); a tile map's world
//! is y down, so give the world +y gravity there. Boxes are closed: touching boxes
//! overlap.

mod map_solids;
mod tiles;
mod world;

pub use crate::math::{Aabb2, Aabb2Error, Ray2};
pub use crate::spatial::{
    Broadphase, BroadphaseError, BroadphaseStats, Handle, HashParams, LooseQuadtree,
    QuadtreeParams, RayHit2, SpatialHash, TileRect, BLOCK,
};
pub use map_solids::{add_map_solids, map_colliders, map_solid_rects};
pub use tiles::{TileError, TileGrid};
pub use world::{
    Body, BodyDesc, BodyHandle, BodyKind, Collider, ContactEvent, Shape, World, WorldError,
    WorldParams,
};
