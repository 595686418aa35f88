//! Every acceleration structure of the engine, and nothing else:
//!
//! * [`bvh`]: the bounding volume hierarchy over triangles ([`bvh::Blas`]: binned SAH,
//!   32-byte nodes, stackless and 4-wide traversals, refit), with a watertight
//!   ray–triangle test ([`triangle`]) and an exact triangle–box overlap test
//!   ([`triangle_box`]). The terrain picker's two-level BVH builds on it (`picking`).
//! * 2D broadphases behind one interface, [`Broadphase`]: insert / update / remove by
//!   [`Handle`], all overlapping pairs, region queries, ray casts, k-nearest queries,
//!   [`BroadphaseStats`], `validate`. [`SpatialHash`] (uniform cells in a hash map, for
//!   objects of similar size) and [`LooseQuadtree`] (for mixed sizes; the tile engine
//!   selects visible chunks with it).
//! * [`KdTree`]: a static, balanced k-d tree over 3D points (flat, leaf buckets) with
//!   exact k-nearest, radius and box queries, for props (issue 27).
//! * [`LooseOctree`]: a static loose octree over boxes (prop instances), flat and
//!   depth-first, culling against a frustum with hierarchical accept and sorting into
//!   distance LOD bands.
//! * [`bvh::BoxBvh`]: a BVH over boxes, rebuilt every frame by the linear builder for
//!   things that move.
//! * [`dda`]: the cells of a uniform grid that a 2D ray crosses.
//! * The generational slot arena behind every [`Handle`] (crate-internal `Slots`).
//! * [`rect_merge`]: set grid cells merged into disjoint rectangles (tile solids).
//!
//! Conventions: 3D structures are right-handed, Y up, metres; 2D structures use x right
//! and y in whichever direction the caller's world has (y up for the 2D world, y down
//! for tile maps), world units. Boxes are closed: touching boxes overlap.

mod broadphase;
pub mod bvh;
pub mod dda;
mod hash;
mod kdtree;
mod octree;
mod quadtree2d;
pub mod rect_merge;
mod slots;
pub mod triangle;
pub mod triangle_box;

pub use broadphase::{Broadphase, BroadphaseError, BroadphaseStats, RayHit2};
pub use hash::{HashParams, SpatialHash, BLOCK};
pub use kdtree::{KdError, KdParams, KdStats, KdTree, Neighbour};
pub use octree::{
    cull_brute_force, lod_band, CullStats, LooseOctree, OctNode, OctreeError, OctreeParams,
    OctreeStats,
};
pub use quadtree2d::{LooseQuadtree, QuadtreeParams};
pub use rect_merge::{merge_rects, TileRect};
pub use slots::Handle;
pub(crate) use slots::Slots;
