use glam::Vec3;

/// A closed axis-aligned box, `min <= max` on every axis (in metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb3 {
    /// Smallest corner.
    pub min: Vec3,
    /// Largest corner.
    pub max: Vec3,
}

impl Aabb3 {
    /// A box from its two corners; the corners are sorted per axis.
    pub fn new(a: Vec3, b: Vec3) -> Self {
        Self {
            min: a.min(b),
            max: a.max(b),
        }
    }

    /// Whether both corners are finite and `min <= max` on every axis (what every
    /// structure built over boxes requires).
    #[inline]
    pub fn is_valid(&self) -> bool {
        self.min.is_finite() && self.max.is_finite() && self.min.cmple(self.max).all()
    }

    /// Centre of the box.
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Full extent (`max - min`) per axis.
    pub fn size(&self) -> Vec3 {
        self.max - self.min
    }

    /// Euclidean distance from `p` to the closest point of the box; 0 when `p` is inside.
    #[inline]
    pub fn distance_to_point(&self, p: Vec3) -> f32 {
        self.distance_squared_to_point(p).sqrt()
    }

    /// Squared distance from `p` to the closest point of the box.
    #[inline]
    pub fn distance_squared_to_point(&self, p: Vec3) -> f32 {
        (self.min - p)
            .max(p - self.max)
            .max(Vec3::ZERO)
            .length_squared()
    }

    /// Whether the box intersects the closed ball of `radius` around `center`.
    #[inline]
    pub fn intersects_sphere(&self, center: Vec3, radius: f32) -> bool {
        self.distance_squared_to_point(center) <= radius * radius
    }

    /// Whether `p` lies in the closed box.
    pub fn contains_point(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }
}
