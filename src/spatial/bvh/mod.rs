//! A bounding volume hierarchy over a triangle soup (the bottom level of picking).
//!
//! * Built with binned SAH ([`BuildParams`]: bins, leaf size, cost constants), or as a
//!   linear BVH (Karras 2012, [`Builder::Lbvh`]) for sets rebuilt every frame.
//! * Nodes are 32 bytes ([`BvhNode`]) in one flat array in depth-first order: the left
//!   child of node `i` is `i + 1`, and every node stores its **skip** (escape) index,
//!   the node after its subtree, so closest-hit traversal needs no stack
//!   ([`Blas::closest_hit`]). A near-first stack traversal is kept for comparison
//!   ([`Blas::closest_hit_stack`]), and a 4-wide form collapsed from the binary tree
//!   (SIMD slab test of four children at once, near-first) is the fastest here
//!   ([`Blas::closest_hit_wide`]).
//! * [`Blas::refit`] updates boxes bottom-up after vertices move; [`Blas::sah_cost`]
//!   measures tree quality so callers can rebuild when refits degrade it.
//! * [`BoxBvh`]: the same nodes over boxes (props, moving instances), rebuilt in place
//!   every frame without allocating; box and ray queries.
//! * [`Blas::triangles_in_box`] finds the triangles overlapping a box (exact SAT test).
//! * [`Blas::validate`] checks every invariant; tests call it after each build/refit.
//! * The picker's terrain chunks use a height-grid variant (crate-internal `GridBlas`):
//!   cells as primitives, x/z-only splits so leaves are cell rectangles, triangles read
//!   from the heights, and a 64-byte 4-wide form.

mod blas;
mod boxes;
mod build;
mod grid;
mod grid_wide;
mod lbvh;
mod node;
mod params;
mod query;
mod ray;
mod traverse;
mod validate;
mod wide;

pub use blas::{Blas, BlasHit};
pub use boxes::{ray_box_entry, BoxBvh, BoxRayHit};
pub use node::BvhNode;
pub use params::{BuildParams, Builder, BvhError};

pub(crate) use build::{build_nodes, build_tree};
pub(crate) use grid::{GridBlas, GridDir};
pub(crate) use node::tree_depth;
pub(crate) use query::outward_f32;
pub(crate) use ray::BoxRay;
pub(crate) use traverse::{walk, walk_boxes, walk_near_first};
pub(crate) use validate::{refit_over, validate_nodes};
pub(crate) use wide::Wide;
