//! Debug lines as plain data (terrain-local metres): LOD node boxes and a frustum. The
//! GPU renderer draws them; nothing here needs a GPU.

use super::map::level_color;
use crate::math::Frustum;
use crate::terrain::LodSelection;
use glam::{Mat4, Vec3};

/// One line segment, terrain-local metres, linear RGBA colour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DebugLine {
    /// Start.
    pub a: Vec3,
    /// End.
    pub b: Vec3,
    /// Colour (0..1 each).
    pub color: [f32; 4],
}

fn box_lines(lo: Vec3, hi: Vec3, color: [f32; 4], out: &mut Vec<DebugLine>) {
    let c = |i: usize| {
        Vec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    };
    for i in 0..8 {
        for bit in [1, 2, 4] {
            if i & bit == 0 {
                out.push(DebugLine {
                    a: c(i),
                    b: c(i | bit),
                    color,
                });
            }
        }
    }
}

/// The box of every selected node (min/max height, clipped to the terrain's `extent`
/// in metres), coloured by level as in the top-down map; appended to `out`.
pub fn node_box_lines(sel: &LodSelection, extent: (f32, f32), out: &mut Vec<DebugLine>) {
    for n in &sel.nodes {
        let [r, g, b] = level_color(n.id.level);
        let color = [r as f32 / 255.0, g as f32 / 255.0, b as f32 / 255.0, 1.0];
        let lo = Vec3::new(n.min_xz[0], n.min_height, n.min_xz[1]);
        let hi = Vec3::new(
            (n.min_xz[0] + n.size).min(extent.0),
            n.max_height,
            (n.min_xz[1] + n.size).min(extent.1),
        );
        box_lines(lo, hi, color, out);
    }
}

/// The 12 edges of the frustum of `view_proj` (terrain-local), appended to `out`.
pub fn frustum_lines(view_proj: Mat4, color: [f32; 4], out: &mut Vec<DebugLine>) {
    let c = Frustum::corners(view_proj);
    for i in 0..4 {
        let j = (i + 1) % 4;
        for (a, b) in [(c[i], c[j]), (c[i + 4], c[j + 4]), (c[i], c[i + 4])] {
            out.push(DebugLine { a, b, color });
        }
    }
}

/// A marker at world point `at` seen from `eye` (terrain origin `origin`): three red
/// axis lines, at least 4 m long and 1% of the distance (so it shows far away).
pub fn marker_lines(
    at: glam::DVec3,
    eye: glam::DVec3,
    origin: glam::DVec3,
    out: &mut Vec<DebugLine>,
) {
    let c = (at - origin).as_vec3();
    let s = 4.0f32.max((eye - at).length() as f32 * 0.01);
    for d in [Vec3::X, Vec3::Y, Vec3::Z] {
        out.push(DebugLine {
            a: c - d * s,
            b: c + d * s,
            color: [1.0, 0.1, 0.1, 1.0],
        });
    }
}

/// A brush ring: a circle of `radius` m around world `(x, z)` of `center`, each point
/// at `height(x, z)` (world metres), terrain origin `origin`; 64 segments, yellow.
pub fn ring_lines(
    center: glam::DVec3,
    radius: f64,
    origin: glam::DVec3,
    height: impl Fn(f64, f64) -> f64,
    out: &mut Vec<DebugLine>,
) {
    let n = 64;
    let at = |i: u32| {
        let a = i as f64 / n as f64 * std::f64::consts::TAU;
        let (x, z) = (center.x + radius * a.cos(), center.z + radius * a.sin());
        (glam::DVec3::new(x, height(x, z), z) - origin).as_vec3()
    };
    for i in 0..n {
        out.push(DebugLine {
            a: at(i),
            b: at(i + 1),
            color: [1.0, 0.85, 0.2, 1.0],
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_and_frustums_have_twelve_edges() {
        let mut out = Vec::new();
        box_lines(Vec3::ZERO, Vec3::ONE, [1.0; 4], &mut out);
        assert_eq!(out.len(), 12);
        for l in &out {
            // Every edge is axis-aligned with length 1.
            assert_eq!((l.b - l.a).length(), 1.0);
        }
        out.clear();
        let vp = Mat4::perspective_rh(1.0, 1.5, 0.5, 100.0) * Mat4::IDENTITY;
        frustum_lines(vp, [1.0; 4], &mut out);
        assert_eq!(out.len(), 12);
        assert!(out.iter().all(|l| l.a.is_finite() && l.b.is_finite()));
    }
}
