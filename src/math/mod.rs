//! Geometry primitives shared by every core module: 3D and 2D axis-aligned boxes,
//! planes, view frustums, 3D and 2D rays.
//!
//! Conventions: right-handed, **Y up**, metres. Boxes are closed (`min <= p <= max`).

mod aabb;
mod aabb2;
pub(crate) mod frustum;
mod ray;
mod ray2;

pub use aabb::Aabb3;
pub use aabb2::{Aabb2, Aabb2Error};
pub use frustum::{Containment, Frustum, Plane, PlaneMask};
pub use ray::{Ray, RayError};
pub use ray2::Ray2;
