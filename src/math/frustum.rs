use super::Aabb3;
use glam::{DMat4, DVec4, Mat4, Vec3, Vec4};

/// A plane `n·p + d = 0`; points with `n·p + d >= 0` are on the inner side.
/// `n` is unit length for planes made by [`Frustum`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// Unit normal, pointing into the frustum.
    pub normal: Vec3,
    /// Offset: `n·p + d` is the signed distance of `p` in metres.
    pub d: f32,
}

impl Plane {
    /// Signed distance of `p` from the plane (positive inside).
    pub fn signed_distance(&self, p: Vec3) -> f32 {
        self.normal.dot(p) + self.d
    }
}

/// Where a box lies relative to a frustum.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Containment {
    /// Fully outside at least one plane: nothing of the box can be visible.
    Outside,
    /// Crosses at least one plane (may or may not actually touch the frustum volume).
    Intersecting,
    /// Fully inside all six planes.
    Inside,
}

/// Bit set of frustum planes still to test (bit `i` = plane `i`). A child of a node that
/// is fully inside plane `i` need not test plane `i` again.
pub type PlaneMask = u8;

/// The six planes of a view frustum, extracted from a view-projection matrix
/// (Gribb & Hartmann) for wgpu/D3D clip space (`-w <= x,y <= w`, `0 <= z <= w`).
///
/// Plane order: left, right, bottom, top, near, far. Box tests are conservative: a box
/// is reported [`Containment::Outside`] only when it lies fully outside one plane by
/// more than a small tolerance, so float rounding never drops a visible box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frustum {
    /// Inward-facing unit planes: left, right, bottom, top, near, far.
    pub planes: [Plane; 6],
}

/// Mask with all six planes set.
pub const ALL_PLANES: PlaneMask = 0b11_1111;

impl Frustum {
    /// Extract the planes of `view_proj` (world → clip, depth range 0..1).
    ///
    /// The extraction runs in f64 so that a far/near ratio of 10⁶ still gives
    /// well-conditioned planes; the result is stored in f32.
    pub fn from_view_projection(view_proj: Mat4) -> Self {
        Self::from_view_projection_f64(view_proj.as_dmat4())
    }

    /// As [`Frustum::from_view_projection`], from an f64 matrix.
    pub fn from_view_projection_f64(m: DMat4) -> Self {
        let r0 = m.row(0);
        let r1 = m.row(1);
        let r2 = m.row(2);
        let r3 = m.row(3);
        let raw: [DVec4; 6] = [r3 + r0, r3 - r0, r3 + r1, r3 - r1, r2, r3 - r2];
        let planes = raw.map(|p| {
            let len = p.truncate().length();
            let p = if len > 0.0 { p / len } else { p };
            let v: Vec4 = p.as_vec4();
            Plane {
                normal: v.truncate(),
                d: v.w,
            }
        });
        Self { planes }
    }

    /// Classify `aabb` against the planes in `mask`. Returns the containment and the mask
    /// of planes that the box still crosses (children need to test only those).
    ///
    /// Centre/extent form: with `c` the box centre and `e` its half size, the box is
    /// outside plane `i` when `n·c + d + |n|·e < -tol` and inside when
    /// `n·c + d - |n|·e ≥ 0`, with `tol = 1e-5 · (|d| + max|box coordinate|) + 1e-6`
    /// metres, which covers the f32 rounding of the test: a box touching the frustum is
    /// never reported outside.
    #[inline(always)]
    pub fn classify_masked(&self, aabb: &Aabb3, mask: PlaneMask) -> (Containment, PlaneMask) {
        let c = (aabb.min + aabb.max) * 0.5;
        let e = (aabb.max - aabb.min) * 0.5;
        let mut out_mask = 0;
        for (i, plane) in self.planes.iter().enumerate() {
            let bit = 1u8 << i;
            if mask & bit == 0 {
                continue;
            }
            let dist = plane.normal.dot(c) + plane.d;
            let r = plane.normal.abs().dot(e);
            if dist + r < 0.0 {
                let scale = aabb.min.abs().max(aabb.max.abs()).max_element();
                if dist + r < -(1e-5 * (plane.d.abs() + scale) + 1e-6) {
                    return (Containment::Outside, 0);
                }
            }
            if dist - r < 0.0 {
                out_mask |= bit;
            }
        }
        if out_mask == 0 {
            (Containment::Inside, 0)
        } else {
            (Containment::Intersecting, out_mask)
        }
    }

    /// [`Frustum::classify_masked`] for four boxes at once, in SIMD lanes: box `k` is
    /// `lo[axis][k]..hi[axis][k]`. Returns the bitmask of the boxes outside (bit `k`) and,
    /// for each box not outside, the mask of planes it still crosses (0 when inside).
    /// Lane by lane the same arithmetic in the same order as the scalar test, so the
    /// results are identical to calling it on each box.
    #[inline(always)]
    pub fn classify4_masked(
        &self,
        lo: [Vec4; 3],
        hi: [Vec4; 3],
        mask: PlaneMask,
    ) -> (u32, [PlaneMask; 4]) {
        let half = Vec4::splat(0.5);
        let c = [0, 1, 2].map(|a| (lo[a] + hi[a]) * half);
        let e = [0, 1, 2].map(|a| (hi[a] - lo[a]) * half);
        let m = [0, 1, 2].map(|a| lo[a].abs().max(hi[a].abs()));
        // glam's `max_element` is `max(x, max(y, z))`; `max` is exact, so lanes agree.
        let scale = m[0].max(m[1].max(m[2]));
        let mut outside = 0u32;
        let mut crossing = [0u32; 4];
        for (i, plane) in self.planes.iter().enumerate() {
            let bit = 1u8 << i;
            if mask & bit == 0 {
                continue;
            }
            let n = plane.normal;
            let an = n.abs();
            let dist = Vec4::splat(n.x) * c[0]
                + Vec4::splat(n.y) * c[1]
                + Vec4::splat(n.z) * c[2]
                + Vec4::splat(plane.d);
            let r = Vec4::splat(an.x) * e[0] + Vec4::splat(an.y) * e[1] + Vec4::splat(an.z) * e[2];
            let tol = (Vec4::splat(plane.d.abs()) + scale) * Vec4::splat(1e-5) + Vec4::splat(1e-6);
            outside |= (dist + r).cmplt(-tol).bitmask();
            let part = (dist - r).cmplt(Vec4::ZERO).bitmask();
            for (k, cr) in crossing.iter_mut().enumerate() {
                *cr |= ((part >> k) & 1) << i;
            }
        }
        let masks = [0, 1, 2, 3].map(|k| {
            if outside & (1 << k) != 0 {
                0
            } else {
                crossing[k] as PlaneMask
            }
        });
        (outside, masks)
    }

    /// Classify `aabb` against all six planes.
    #[inline(always)]
    pub fn classify(&self, aabb: &Aabb3) -> Containment {
        self.classify_masked(aabb, ALL_PLANES).0
    }

    /// The eight corners of the frustum volume for `view_proj` (near face then far face,
    /// each in the order (-1,-1), (1,-1), (1,1), (-1,1) in NDC x,y). Used for debug drawing.
    pub fn corners(view_proj: Mat4) -> [Vec3; 8] {
        let inv = view_proj.as_dmat4().inverse();
        let mut out = [Vec3::ZERO; 8];
        let xy = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
        for (zi, z) in [0.0, 1.0].into_iter().enumerate() {
            for (i, (x, y)) in xy.iter().enumerate() {
                let p = inv * DVec4::new(*x, *y, z, 1.0);
                out[zi * 4 + i] = (p.truncate() / p.w).as_vec3();
            }
        }
        out
    }
}
