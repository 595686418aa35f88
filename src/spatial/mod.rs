//! Spatial acceleration structures. So far: a bounding volume hierarchy over triangles
//! ([`bvh::Blas`]) with a watertight ray–triangle test ([`triangle`]). The TLAS, the
//! terrain picker and the 2D structures build on these (issues 3 and 4).

pub mod bvh;
pub mod triangle;
