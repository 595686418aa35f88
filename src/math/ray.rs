use glam::Vec3;

/// A ray `origin + t·dir` for `t` in `[t_min, t_max]`. `dir` need not be normalised;
/// `t` is measured in units of `dir` (metres when `dir` is unit length).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Start point.
    pub origin: Vec3,
    /// Direction (non-zero, finite).
    pub dir: Vec3,
    /// Smallest accepted `t` (≥ 0).
    pub t_min: f32,
    /// Largest accepted `t` (may be `f32::INFINITY`).
    pub t_max: f32,
}

/// Why a ray was rejected.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum RayError {
    /// Origin has a NaN or infinite component.
    #[error("ray origin is not finite")]
    Origin,
    /// Direction is zero or has a NaN or infinite component.
    #[error("ray direction must be finite and non-zero")]
    Direction,
    /// `t_min`/`t_max` are NaN, negative or `t_min > t_max`.
    #[error("ray interval must satisfy 0 <= t_min <= t_max")]
    Interval,
}

impl Ray {
    /// A ray over `[0, ∞)`, checked.
    pub fn new(origin: Vec3, dir: Vec3) -> Result<Self, RayError> {
        Self::with_interval(origin, dir, 0.0, f32::INFINITY)
    }

    /// A ray over `[t_min, t_max]`, checked.
    pub fn with_interval(
        origin: Vec3,
        dir: Vec3,
        t_min: f32,
        t_max: f32,
    ) -> Result<Self, RayError> {
        let r = Self {
            origin,
            dir,
            t_min,
            t_max,
        };
        r.validate()?;
        Ok(r)
    }

    /// Check the ray's numbers.
    pub fn validate(&self) -> Result<(), RayError> {
        if !self.origin.is_finite() {
            return Err(RayError::Origin);
        }
        if !self.dir.is_finite() || self.dir == Vec3::ZERO {
            return Err(RayError::Direction);
        }
        if !(self.t_min >= 0.0 && self.t_min <= self.t_max) || self.t_max.is_nan() {
            return Err(RayError::Interval);
        }
        Ok(())
    }

    /// The point at parameter `t`.
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.dir * t
    }
}
