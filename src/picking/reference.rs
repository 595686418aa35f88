//! An f64 reference for terrain ray casts that shares no code with the BVH: a 2D DDA
//! (Amanatides & Woo) over the heightfield cells along the ray's XZ projection, testing
//! both triangles of every cell in a 3×3 neighbourhood of each visited cell in f64
//! (Möller–Trumbore, edges inclusive). For tests and `terrane bench pick`.

use crate::heightfield::Heightfield;
use glam::DVec3;

/// Closest `t` of the ray `origin + t·dir`, `t ∈ [0, t_max]`, on the triangulated
/// heightfield, or `None`. `dir` must be non-zero and finite.
pub fn reference_hit(hf: &Heightfield, origin: DVec3, dir: DVec3, t_max: f64) -> Option<f64> {
    reference_hit_triangle(hf, origin, dir, t_max).map(|h| h.0)
}

/// [`reference_hit`] with the triangle hit: `(t, (cell x, cell z, k))`, `k = 0` for the
/// `(x,z),(x+1,z),(x+1,z+1)` half of the cell and 1 for the other (the picker's
/// [`crate::picking::TerrainPicker::triangle_cell`] convention). On a shared edge, the
/// first triangle found at the smallest `t`.
pub fn reference_hit_triangle(
    hf: &Heightfield,
    origin: DVec3,
    dir: DVec3,
    t_max: f64,
) -> Option<(f64, (u32, u32, u32))> {
    let sp = hf.spacing() as f64;
    let o = hf.origin();
    let (w, d) = (hf.width() as i64, hf.depth() as i64);
    // Grid coordinates: cells are unit squares, the ray's t is unchanged.
    let g = DVec3::new((origin.x - o.x) / sp, origin.y - o.y, (origin.z - o.z) / sp);
    let gd = DVec3::new(dir.x / sp, dir.y, dir.z / sp);
    // Clip to the grid rectangle and the height range.
    let (lo, hi) = hf.height_range();
    let mut t0 = 0f64;
    let mut t1 = t_max;
    for (p, v, a, b) in [
        (g.x, gd.x, 0.0, (w - 1) as f64),
        (g.z, gd.z, 0.0, (d - 1) as f64),
        (g.y, gd.y, lo as f64, hi as f64),
    ] {
        if v == 0.0 {
            if p < a || p > b {
                return None;
            }
        } else {
            let (ta, tb) = ((a - p) / v, (b - p) / v);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
    }
    // A little slack so hits on the clip boundary are not lost to rounding.
    let slack = 1e-9 * (1.0 + t1.abs().min(1e12));
    if t0 > t1 + slack {
        return None;
    }
    let cell_of = |t: f64| {
        let p = g + gd * t;
        (
            (p.x.floor() as i64).clamp(0, w - 2),
            (p.z.floor() as i64).clamp(0, d - 2),
        )
    };
    let (mut cx, mut cz) = cell_of(t0);
    let (sx, sz) = (gd.x.signum() as i64, gd.z.signum() as i64);
    // t at which the ray crosses the next cell boundary, from the integer index each
    // time (no accumulated t_max += t_delta).
    let next = |c: i64, p: f64, v: f64| -> f64 {
        if v > 0.0 {
            ((c + 1) as f64 - p) / v
        } else if v < 0.0 {
            (c as f64 - p) / v
        } else {
            f64::INFINITY
        }
    };
    let mut best: Option<(f64, (u32, u32, u32))> = None;
    let steps = (w + d + 4) as usize;
    for _ in 0..steps {
        for z in (cz - 1).max(0)..=(cz + 1).min(d - 2) {
            for x in (cx - 1).max(0)..=(cx + 1).min(w - 2) {
                for (t, k) in cell_hits(hf, x as u32, z as u32, origin, dir, t_max) {
                    if best.is_none_or(|b| t < b.0) {
                        best = Some((t, (x as u32, z as u32, k)));
                    }
                }
            }
        }
        let tx = next(cx, g.x, gd.x);
        let tz = next(cz, g.z, gd.z);
        let t_exit = tx.min(tz);
        if best.is_some_and(|b| b.0 <= t_exit) || t_exit > t1 + slack {
            break;
        }
        if tx <= tz {
            cx += sx;
        }
        if tz <= tx {
            cz += sz;
        }
        if cx < 0 || cz < 0 || cx > w - 2 || cz > d - 2 {
            break;
        }
    }
    best
}

/// The two triangles of cell `(x, z)` (split along `(x,z)`–`(x+1,z+1)`), f64 hits with
/// the triangle's `k`.
fn cell_hits(
    hf: &Heightfield,
    x: u32,
    z: u32,
    o: DVec3,
    d: DVec3,
    t_max: f64,
) -> impl Iterator<Item = (f64, u32)> {
    let sp = hf.spacing() as f64;
    let org = hf.origin();
    let p = |x: u32, z: u32| {
        DVec3::new(
            org.x + x as f64 * sp,
            org.y + hf.get(x, z) as f64,
            org.z + z as f64 * sp,
        )
    };
    let (a, b, c, e) = (p(x, z), p(x + 1, z), p(x + 1, z + 1), p(x, z + 1));
    [[a, b, c], [a, c, e]]
        .into_iter()
        .zip(0u32..)
        .filter_map(move |([v0, v1, v2], k)| {
            let e1 = v1 - v0;
            let e2 = v2 - v0;
            let pv = d.cross(e2);
            let det = e1.dot(pv);
            if det == 0.0 {
                return None;
            }
            let tv = o - v0;
            let u = tv.dot(pv) / det;
            let qv = tv.cross(e1);
            let v = d.dot(qv) / det;
            let t = e2.dot(qv) / det;
            (u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t >= 0.0 && t <= t_max).then_some((t, k))
        })
}
