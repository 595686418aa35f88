//! Spatial acceleration structures: a bounding volume hierarchy over triangles
//! ([`bvh::Blas`]) with a watertight ray–triangle test ([`triangle`]) and an exact
//! triangle–box overlap test ([`triangle_box`]). The terrain picker's two-level BVH
//! builds on these (`picking`); the 2D broadphases live in [`crate::physics2d`].

pub mod bvh;
pub mod triangle;
pub mod triangle_box;
