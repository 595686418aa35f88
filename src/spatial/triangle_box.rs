//! Exact triangle–box overlap by the separating axis theorem (Akenine-Möller, "Fast 3D
//! Triangle-Box Overlap Testing", 2001), in f64: the 3 box axes, the triangle's normal
//! and the 9 cross products of box axes and triangle edges. Closed sets: touching counts
//! as overlapping.

use glam::DVec3;

/// Whether the triangle `tri` and the closed box `[min, max]` share a point.
pub fn triangle_overlaps_box(tri: [DVec3; 3], min: DVec3, max: DVec3) -> bool {
    let c = (min + max) * 0.5;
    let h = (max - min) * 0.5;
    let v = tri.map(|p| p - c);
    // Box axes: the triangle's bounds against the box.
    let tmin = v[0].min(v[1]).min(v[2]);
    let tmax = v[0].max(v[1]).max(v[2]);
    if tmin.cmpgt(h).any() || tmax.cmplt(-h).any() {
        return false;
    }
    let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    // Edge cross products.
    for ei in e {
        for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
            let a = axis.cross(ei);
            if separates(a, &v, h) {
                return false;
            }
        }
    }
    // Triangle normal (skipped for a degenerate triangle: the other axes decide).
    let n = e[0].cross(e[1]);
    !separates(n, &v, h)
}

/// Whether `axis` separates the triangle `v` (box-centred) from the box of half-size `h`.
#[inline]
fn separates(axis: DVec3, v: &[DVec3; 3], h: DVec3) -> bool {
    if axis == DVec3::ZERO {
        return false;
    }
    let p = [axis.dot(v[0]), axis.dot(v[1]), axis.dot(v[2])];
    let r = h.dot(axis.abs());
    let lo = p[0].min(p[1]).min(p[2]);
    let hi = p[0].max(p[1]).max(p[2]);
    lo > r || hi < -r
}
