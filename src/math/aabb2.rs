//! The closed 2D axis-aligned box shared by the broadphases, the tile engine and the
//! 2D world.

use super::Ray2;
use glam::Vec2;

/// Why a 2D box was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Aabb2Error {
    /// A corner is NaN or infinite.
    #[error("box has a NaN or infinite corner")]
    NonFinite,
    /// `min > max` on an axis.
    #[error("box has min > max")]
    Inverted,
}

/// A closed axis-aligned box in the 2D world (`min <= p <= max`), world units (metres
/// by convention; x right, y up). `repr(C)`: four `f32`s, `min.x, min.y, max.x, max.y`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct Aabb2 {
    /// Lower corner.
    pub min: Vec2,
    /// Upper corner.
    pub max: Vec2,
}

impl Aabb2 {
    /// The box `[min, max]` (not checked; see [`Aabb2::check`]).
    pub const fn new(min: Vec2, max: Vec2) -> Self {
        Self { min, max }
    }

    /// The box with centre `c` and half-extents `h`.
    pub fn from_center(c: Vec2, h: Vec2) -> Self {
        Self {
            min: c - h,
            max: c + h,
        }
    }

    /// `Ok` when both corners are finite and `min <= max` on both axes.
    pub fn check(&self) -> Result<(), Aabb2Error> {
        if !(self.min.is_finite() && self.max.is_finite()) {
            Err(Aabb2Error::NonFinite)
        } else if !(self.min.cmple(self.max).all()) {
            Err(Aabb2Error::Inverted)
        } else {
            Ok(())
        }
    }

    /// Whether the two closed boxes share a point (touching counts).
    #[inline(always)]
    pub fn overlaps(&self, o: &Aabb2) -> bool {
        self.min.x <= o.max.x
            && o.min.x <= self.max.x
            && self.min.y <= o.max.y
            && o.min.y <= self.max.y
    }

    /// Centre.
    pub fn center(&self) -> Vec2 {
        (self.min + self.max) * 0.5
    }

    /// Half-extents.
    pub fn half_extents(&self) -> Vec2 {
        (self.max - self.min) * 0.5
    }

    /// Smallest box containing both.
    pub fn union(&self, o: &Aabb2) -> Aabb2 {
        Aabb2 {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    /// Euclidean distance from `p` to the box (0 inside or on it).
    pub fn distance(&self, p: Vec2) -> f32 {
        let d = (self.min - p).max(p - self.max).max(Vec2::ZERO);
        d.length()
    }

    /// Where `ray` enters the closed box, within `[0, ray.max_t]`: `Some(0)` when it
    /// starts inside. Zero direction components are handled exactly (no `0·∞`).
    pub fn ray_entry(&self, ray: &Ray2) -> Option<f32> {
        self.ray_interval(ray).map(|(t0, _)| t0)
    }

    /// The `t` interval where `ray` is inside the closed box, within `[0, ray.max_t]`.
    pub fn ray_interval(&self, ray: &Ray2) -> Option<(f32, f32)> {
        let (mut t0, mut t1) = (0.0f32, ray.max_t);
        for a in 0..2 {
            let (o, d) = (ray.origin[a], ray.dir[a]);
            if d == 0.0 {
                if o < self.min[a] || o > self.max[a] {
                    return None;
                }
            } else {
                let inv = 1.0 / d;
                let (ta, tb) = ((self.min[a] - o) * inv, (self.max[a] - o) * inv);
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
            }
        }
        (t0 <= t1).then_some((t0, t1))
    }
}
