//! The 2D ray of the broadphases and the 2D world.

use super::RayError;
use glam::Vec2;

/// A 2D ray `origin + t · dir`, `t` in `[0, max_t]` (units of `dir`; it need not be unit
/// length).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray2 {
    /// Start.
    pub origin: Vec2,
    /// Direction (finite, not zero).
    pub dir: Vec2,
    /// Largest `t` (`f32::INFINITY` for none).
    pub max_t: f32,
}

impl Ray2 {
    /// Check the ray: finite origin, finite non-zero direction, `max_t >= 0` and not NaN.
    pub fn check(&self) -> Result<(), RayError> {
        if !self.origin.is_finite() {
            return Err(RayError::Origin);
        }
        if !self.dir.is_finite() || self.dir == Vec2::ZERO {
            return Err(RayError::Direction);
        }
        if self.max_t.is_nan() || self.max_t < 0.0 {
            return Err(RayError::Interval);
        }
        Ok(())
    }
}
