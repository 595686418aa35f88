//! The procedural meshes props are drawn (and picked) with: generated from the shape,
//! no art files. Low-poly, flat-shaded (each triangle its own three vertices and face
//! normal), in the instance's local frame: the foot at the origin, +Y up, metres at
//! scale 1, inside [`PropShape::extent`].

use super::types::PropShape;
use glam::Vec3;

/// Levels of detail with a mesh (the third level is a billboard).
pub const MESH_LODS: usize = 2;

/// A triangle list with per-vertex normals and colours (linear RGB).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PropMesh {
    /// Vertex positions, three per triangle.
    pub positions: Vec<[f32; 3]>,
    /// Unit face normals, one per vertex.
    pub normals: Vec<[f32; 3]>,
    /// Linear RGB colours, one per vertex.
    pub colors: Vec<[f32; 3]>,
}

impl PropMesh {
    /// Triangles.
    pub fn triangle_count(&self) -> usize {
        self.positions.len() / 3
    }
    /// The triangles as vertex triples (for a picking BLAS).
    pub fn triangles(&self) -> Vec<[Vec3; 3]> {
        self.positions
            .chunks_exact(3)
            .map(|t| [Vec3::from(t[0]), Vec3::from(t[1]), Vec3::from(t[2])])
            .collect()
    }

    fn tri(&mut self, a: Vec3, b: Vec3, c: Vec3, color: Vec3) {
        let n = (b - a).cross(c - a).normalize_or(Vec3::Y);
        for p in [a, b, c] {
            self.positions.push(p.to_array());
            self.normals.push(n.to_array());
            self.colors.push(color.to_array());
        }
    }

    /// A cone (or a frustum when `r_top > 0`) around +Y from `y0` to `y1`, sides only,
    /// and a bottom cap when `cap`; counter-clockwise seen from outside.
    fn cone(
        &mut self,
        (y0, y1): (f32, f32),
        (r0, r_top): (f32, f32),
        sides: u32,
        color: Vec3,
        cap: bool,
    ) {
        let at = |k: u32, r: f32, y: f32| {
            let a = k as f32 / sides as f32 * std::f32::consts::TAU;
            Vec3::new(a.cos() * r, y, -a.sin() * r)
        };
        for k in 0..sides {
            let (b0, b1) = (at(k, r0, y0), at(k + 1, r0, y0));
            let (t0, t1) = (at(k, r_top, y1), at(k + 1, r_top, y1));
            self.tri(b0, b1, t1, color);
            if r_top > 0.0 {
                self.tri(b0, t1, t0, color);
            }
            if cap {
                self.tri(Vec3::new(0.0, y0, 0.0), b1, b0, color * 0.8);
            }
        }
    }

    /// An icosphere of `level` subdivisions, squashed by `scale` and moved to
    /// `centre`, each vertex pushed in or out by up to `jitter` (seeded by `seed`).
    fn blob(&mut self, centre: Vec3, scale: Vec3, level: u32, jitter: f32, seed: u32, color: Vec3) {
        let (verts, faces) = icosphere(level);
        let verts: Vec<Vec3> = verts
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let h = hash(seed.wrapping_mul(2654435761) ^ (i as u32).wrapping_mul(40503));
                let r = 1.0 + jitter * (h as f32 / u32::MAX as f32 * 2.0 - 1.0);
                centre + *v * r * scale
            })
            .collect();
        for f in faces {
            // Shade faces a little by height for a less uniform look.
            let c = color * (0.85 + 0.15 * (verts[f[0]].y - centre.y).signum().max(0.0));
            self.tri(verts[f[0]], verts[f[1]], verts[f[2]], c);
        }
    }
}

/// A small integer hash (deterministic jitter).
fn hash(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^ (x >> 16)
}

/// Unit icosphere: vertices and counter-clockwise faces (seen from outside).
fn icosphere(level: u32) -> (Vec<Vec3>, Vec<[usize; 3]>) {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut v: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut f: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut mid = std::collections::HashMap::new();
        let mut m = |a: usize, b: usize, v: &mut Vec<Vec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push(((v[a] + v[b]) * 0.5).normalize());
                v.len() - 1
            })
        };
        let mut next = Vec::with_capacity(f.len() * 4);
        for [a, b, c] in f {
            let (ab, bc, ca) = (m(a, b, &mut v), m(b, c, &mut v), m(c, a, &mut v));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    (v, f)
}

/// The mesh of `shape` at level of detail `lod` (0: full, 1: simplified). Each fits
/// in [`PropShape::extent`].
pub fn prop_mesh(shape: PropShape, lod: usize) -> PropMesh {
    let mut m = PropMesh::default();
    let full = lod == 0;
    match shape {
        PropShape::Tree => {
            let bark = Vec3::new(0.30, 0.20, 0.12);
            let needles = Vec3::new(0.10, 0.30, 0.12);
            let sides = if full { 10 } else { 5 };
            m.cone((0.0, 2.2), (0.28, 0.2), sides.min(6), bark, false);
            let tiers: &[(f32, f32, f32)] = if full {
                &[(1.6, 5.0, 2.5), (3.2, 6.6, 1.9), (4.8, 8.0, 1.3)]
            } else {
                &[(1.6, 8.0, 2.5)]
            };
            for &(y0, y1, r) in tiers {
                m.cone((y0, y1), (r, 0.0), sides, needles, true);
            }
        }
        PropShape::Rock => {
            let stone = Vec3::new(0.45, 0.43, 0.40);
            m.blob(
                Vec3::new(0.0, 0.3, 0.0),
                Vec3::new(1.1, 0.55, 1.0),
                if full { 2 } else { 0 },
                0.07,
                7,
                stone,
            );
        }
        PropShape::Bush => {
            let leaf = Vec3::new(0.16, 0.36, 0.10);
            let blobs: &[(Vec3, f32)] = if full {
                &[
                    (Vec3::new(0.0, 0.6, 0.0), 0.6),
                    (Vec3::new(0.38, 0.45, 0.15), 0.45),
                    (Vec3::new(-0.3, 0.42, -0.25), 0.42),
                ]
            } else {
                &[(Vec3::new(0.0, 0.6, 0.0), 0.6)]
            };
            for (k, &(c, r)) in blobs.iter().enumerate() {
                m.blob(
                    c,
                    Vec3::splat(r),
                    if full { 1 } else { 0 },
                    0.1,
                    k as u32 + 3,
                    leaf,
                );
            }
        }
        PropShape::Animal => {
            let hide = Vec3::new(0.42, 0.30, 0.20);
            let level = if full { 1 } else { 0 };
            // Body, head (towards +X), and four legs as thin frustums.
            m.blob(
                Vec3::new(-0.05, 0.85, 0.0),
                Vec3::new(0.42, 0.22, 0.2),
                level,
                0.0,
                1,
                hide,
            );
            m.blob(
                Vec3::new(0.42, 1.1, 0.0),
                Vec3::new(0.14, 0.12, 0.1),
                level,
                0.0,
                2,
                hide * 0.8,
            );
            if full {
                for (x, z) in [(0.25, 0.12), (0.25, -0.12), (-0.3, 0.12), (-0.3, -0.12)] {
                    let base = m.positions.len();
                    m.cone((0.0, 0.7), (0.05, 0.04), 4, hide * 0.7, false);
                    for p in &mut m.positions[base..] {
                        p[0] += x;
                        p[2] += z;
                    }
                }
            }
        }
    }
    m
}

/// The outline of `shape`'s billboard as triangles in its plane: `(across, up)`
/// metres at scale 1 (across centred on the foot), inside [`PropShape::extent`].
pub fn billboard_outline(shape: PropShape) -> Vec<[f32; 2]> {
    let (lo, hi, r) = shape.extent();
    match shape {
        PropShape::Tree => {
            let t = 0.25;
            vec![
                // The crown, then the trunk under it.
                [-r, 1.6],
                [r, 1.6],
                [0.0, hi],
                [-t, lo],
                [t, lo],
                [t, 1.6],
                [-t, lo],
                [t, 1.6],
                [-t, 1.6],
            ]
        }
        _ => {
            // A squat octagon, fanned from its centre.
            let (cy, ry) = ((lo + hi) * 0.5, (hi - lo) * 0.5);
            let p = |k: u32| {
                let a = k as f32 / 8.0 * std::f32::consts::TAU;
                [a.cos() * r * 0.9, cy + a.sin() * ry]
            };
            (0..8).flat_map(|k| [[0.0, cy], p(k), p(k + 1)]).collect()
        }
    }
}

/// The flat colour of `shape`'s billboard (linear RGB), the mean of its mesh's.
pub fn billboard_color(shape: PropShape) -> [f32; 3] {
    let m = prop_mesh(shape, 1);
    let n = m.colors.len().max(1) as f32;
    let s = m.colors.iter().fold(Vec3::ZERO, |a, c| a + Vec3::from(*c));
    (s / n).to_array()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn meshes_fit_their_extent_and_simplify() {
        for shape in [
            PropShape::Tree,
            PropShape::Rock,
            PropShape::Bush,
            PropShape::Animal,
        ] {
            let (lo, hi, r) = shape.extent();
            let full = prop_mesh(shape, 0);
            let simple = prop_mesh(shape, 1);
            assert!(
                simple.triangle_count() * 2 <= full.triangle_count(),
                "{shape:?}"
            );
            assert!(simple.triangle_count() >= 4);
            for p in full.positions.iter().chain(&simple.positions) {
                let p = Vec3::from(*p);
                assert!(p.y >= lo - 1e-4 && p.y <= hi + 1e-4, "{shape:?} {p}");
                assert!(p.x.hypot(p.z) <= r + 1e-4, "{shape:?} {p}");
            }
            for n in &full.normals {
                assert!((Vec3::from(*n).length() - 1.0).abs() < 1e-4);
            }
            // Outward-facing: the mean normal points away from the axis on average.
            let out: f32 = full
                .positions
                .chunks_exact(3)
                .zip(full.normals.chunks_exact(3))
                .map(|(t, n)| {
                    let c = (Vec3::from(t[0]) + Vec3::from(t[1]) + Vec3::from(t[2])) / 3.0;
                    let axis = Vec3::new(0.0, c.y, 0.0);
                    let centre_y = (lo + hi) * 0.5;
                    (c - axis + Vec3::new(0.0, c.y - centre_y, 0.0)).dot(Vec3::from(n[0]))
                })
                .sum();
            assert!(out > 0.0, "{shape:?} faces inward");
        }
    }
}
