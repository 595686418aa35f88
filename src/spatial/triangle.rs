//! Watertight ray–triangle intersection (Woop, Benthin & Wald, "Watertight Ray/Triangle
//! Intersection", JCGT 2013).
//!
//! The ray is transformed so that it runs along +Z from the origin (a permutation of
//! axes plus a shear); the 2D edge functions of the triangle are then evaluated at the
//! origin, in double precision when one of them is exactly zero. Rays through a shared
//! edge or vertex of a closed mesh therefore hit at least one of the triangles there
//! (never none); both may report the hit, at the same `t`.

use crate::math::Ray;
use glam::Vec3;

/// Per-ray constants of the watertight test.
#[derive(Clone, Copy, Debug)]
pub struct WatertightRay {
    org: Vec3,
    /// The ray frame's axes as rows: a point `p` relative to the origin maps to
    /// `(p·mx, p·my, p·mz)` = `(p[kx] − sx·p[kz], p[ky] − sy·p[kz], sz·p[kz])`. Each row
    /// has one or two non-zero entries, so the dot products round exactly as the
    /// permuted expressions do (adding a zero term is exact), with no per-vertex
    /// indexing by the permutation.
    mx: Vec3,
    my: Vec3,
    mz: Vec3,
}

/// A ray–triangle hit: `t` along the ray and the barycentric weights of the second and
/// third vertex (`point = (1 − u − v)·v0 + u·v1 + v·v2`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleHit {
    /// Ray parameter of the hit.
    pub t: f32,
    /// Weight of `v1`.
    pub u: f32,
    /// Weight of `v2`.
    pub v: f32,
}

impl WatertightRay {
    /// Precompute for `ray` (which must be valid: see [`Ray::validate`]).
    pub fn new(ray: &Ray) -> Self {
        let d = ray.dir;
        let a = d.abs();
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let row = |k: usize, s: f32| {
            let mut m = Vec3::ZERO;
            m[kz] = s;
            if k != kz {
                m[k] = 1.0;
            }
            m
        };
        Self {
            org: ray.origin,
            mx: row(kx, -(d[kx] / d[kz])),
            my: row(ky, -(d[ky] / d[kz])),
            mz: row(kz, 1.0 / d[kz]),
        }
    }

    /// `p − org` in the ray's frame (x, y across the ray; z along it, unscaled by the
    /// edge functions' determinant).
    #[inline(always)]
    fn frame(&self, p: Vec3) -> (f32, f32, f32) {
        let a = p - self.org;
        let dot = |m: Vec3| a.x * m.x + a.y * m.y + a.z * m.z;
        (dot(self.mx), dot(self.my), dot(self.mz))
    }

    /// The same ray constants for a ray with the same direction from `org`.
    #[inline(always)]
    pub fn with_origin(&self, org: Vec3) -> Self {
        Self { org, ..*self }
    }

    /// Intersect the triangle `(v0, v1, v2)`; hits with `t` outside `[t_min, t_max]` are
    /// rejected. Both windings are hit (no back-face culling).
    #[inline]
    pub fn intersect(
        &self,
        v0: Vec3,
        v1: Vec3,
        v2: Vec3,
        t_min: f32,
        t_max: f32,
    ) -> Option<TriangleHit> {
        let (ax, ay, az) = self.frame(v0);
        let (bx, by, bz) = self.frame(v1);
        let (cx, cy, cz) = self.frame(v2);
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        if u == 0.0 || v == 0.0 || w == 0.0 {
            let (ax, ay, bx, by, cx, cy) = (
                ax as f64, ay as f64, bx as f64, by as f64, cx as f64, cy as f64,
            );
            u = (cx * by - cy * bx) as f32;
            v = (ax * cy - ay * cx) as f32;
            w = (bx * ay - by * ax) as f32;
        }
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let t = (u * az + v * bz + w * cz) / det;
        if !(t >= t_min && t <= t_max) {
            return None;
        }
        Some(TriangleHit {
            t,
            u: v / det,
            v: w / det,
        })
    }
}
