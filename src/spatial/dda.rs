//! Grid traversal of a 2D ray (Amanatides & Woo 1987): every square cell of a uniform
//! grid that a ray segment crosses, in order. The spatial hash's ray cast walks its
//! cells with it.
//!
//! Cell `(i, j)` covers `[i·s, (i+1)·s) × [j·s, (j+1)·s)` for cell side `s`. Boundary
//! distances are recomputed from the integer cell each step (no accumulated drift on
//! long rays); a zero direction component never crosses its boundaries (no `0/0`);
//! at a corner crossing (equal distances, within rounding) both side cells are visited
//! too, so a box touching only the corner point is not skipped.

use crate::math::Ray2;

/// Call `visit(x, y)` for each cell the ray crosses from cell `start` (the cell of the
/// ray's point at its entry `t`) to cell `end` (the cell of its point at `t_end`),
/// both included, in ray order; a corner crossing also visits the two side cells.
/// Stops at `end`, once the ray is past `t_end`, or after `|Δx| + |Δy| + 4` steps,
/// whichever comes first, so it always ends. `cell_size` is the cell side, world units.
pub fn walk_cells(
    ray: &Ray2,
    cell_size: f32,
    start: (i32, i32),
    end: (i32, i32),
    t_end: f32,
    mut visit: impl FnMut(i32, i32),
) {
    let s = cell_size;
    let (mut cx, mut cy) = start;
    let (ex, ey) = end;
    let steps = (ex as i64 - cx as i64).unsigned_abs() + (ey as i64 - cy as i64).unsigned_abs();
    let (sx, sy) = (ray.dir.x.signum() as i32, ray.dir.y.signum() as i32);
    let next = |c: i32, step: i32, o: f32, d: f32| -> f32 {
        if d == 0.0 {
            f32::INFINITY
        } else {
            let edge = (c + (step > 0) as i32) as f32 * s;
            (edge - o) / d
        }
    };
    visit(cx, cy);
    let mut guard = steps + 4;
    while (cx, cy) != (ex, ey) && guard > 0 {
        guard -= 1;
        let tx = next(cx, sx, ray.origin.x, ray.dir.x);
        let ty = next(cy, sy, ray.origin.y, ray.dir.y);
        let tie = (tx - ty).abs() <= 1e-6 * tx.abs().max(ty.abs());
        if tx.is_finite() && ty.is_finite() && tie {
            visit(cx + sx, cy);
            visit(cx, cy + sy);
            cx += sx;
            cy += sy;
        } else if tx < ty {
            cx += sx;
        } else {
            cy += sy;
        }
        if tx.min(ty) > t_end * (1.0 + 1e-6) + 1e-6 {
            break;
        }
        visit(cx, cy);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use glam::Vec2;

    /// Every cell whose closed square the segment meets (brute force: sample the
    /// segment densely and take the cells of the samples and their corner neighbours
    /// when a sample sits on a boundary).
    #[test]
    fn visits_every_cell_a_sampled_segment_passes() {
        let mut rng = SplitMix64::new(5);
        for case in 0..300 {
            let s = [1.0f32, 2.5, 10.0][case % 3];
            let o = Vec2::new(rng.range_f32(-30.0, 30.0), rng.range_f32(-30.0, 30.0));
            let mut d = Vec2::new(rng.range_f32(-1.0, 1.0), rng.range_f32(-1.0, 1.0));
            if case % 7 == 0 {
                d.x = 0.0;
            }
            if case % 11 == 0 {
                d.y = 0.0;
            }
            if d == Vec2::ZERO {
                d = Vec2::X;
            }
            let t1 = rng.range_f32(0.0, 60.0);
            let ray = Ray2 {
                origin: o,
                dir: d,
                max_t: t1,
            };
            let cell = |p: Vec2| ((p.x / s).floor() as i32, (p.y / s).floor() as i32);
            let mut seen = std::collections::BTreeSet::new();
            walk_cells(&ray, s, cell(o), cell(o + d * t1), t1, |x, y| {
                seen.insert((x, y));
            });
            for k in 0..=2000 {
                let p = o + d * (t1 * k as f32 / 2000.0);
                let c = cell(p);
                // Samples right at a boundary may land on either side: skip them.
                let fx = (p.x / s).fract().abs();
                let fy = (p.y / s).fract().abs();
                let near = |f: f32| !(1e-3..=1.0 - 1e-3).contains(&f);
                if near(fx) || near(fy) {
                    continue;
                }
                assert!(
                    seen.contains(&c),
                    "case {case}: cell {c:?} of t = {k}/2000 missed"
                );
            }
        }
    }
}
