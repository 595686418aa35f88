//! Geometry primitives shared by every core module: axis-aligned boxes, planes, view
//! frustums and rays.
//!
//! Conventions: right-handed, **Y up**, metres. Boxes are closed (`min <= p <= max`).

mod aabb;
pub(crate) mod frustum;
mod ray;

pub use aabb::Aabb3;
pub use frustum::{Containment, Frustum, Plane, PlaneMask};
pub use ray::{Ray, RayError};
