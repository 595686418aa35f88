//! Geometry primitives shared by every core module: axis-aligned boxes, planes and
//! view frustums.
//!
//! Conventions: right-handed, **Y up**, metres. Boxes are closed (`min <= p <= max`).

mod aabb;
pub(crate) mod frustum;

pub use aabb::Aabb3;
pub use frustum::{Containment, Frustum, Plane, PlaneMask};
