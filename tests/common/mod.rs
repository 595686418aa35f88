//! Helpers shared by the integration tests (brute-force references live here, apart
//! from the code they check).
#![allow(dead_code)]

use glam::{DMat4, DVec3, DVec4, Vec3};
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::rng::SplitMix64;
use terrane::terrain::{LodSelection, Terrain};
use terrane::Camera;

/// A random rough heightfield of the given size.
pub fn terrain(width: u32, depth: u32, seed: u64, leaf: u32) -> Terrain {
    let mut p = GenerateParams::new(width, depth, seed);
    p.amplitude = 120.0;
    p.feature_size = 200.0;
    p.spacing = 1.5;
    let hf = Heightfield::generate(&p).unwrap();
    Terrain::new(hf, leaf).unwrap()
}

/// A random camera over/around the terrain, looking somewhere random.
pub fn random_camera(t: &Terrain, rng: &mut SplitMix64) -> Camera {
    let hf = t.heightfield().unwrap();
    let (ex, ez) = hf.extent();
    let pos = DVec3::new(
        rng.range_f64(-0.3 * ex as f64, 1.3 * ex as f64),
        rng.range_f64(-20.0, 400.0),
        rng.range_f64(-0.3 * ez as f64, 1.3 * ez as f64),
    ) + hf.origin();
    let yaw = rng.range_f32(0.0, std::f32::consts::TAU);
    let pitch = rng.range_f32(-1.55, 0.6);
    let mut c = Camera::from_yaw_pitch(pos, yaw, pitch);
    c.fov_y = rng.range_f32(0.3, 1.6);
    c.viewport = glam::UVec2::new(rng.range_u32(64, 2000), rng.range_u32(64, 1200));
    c.near = rng.range_f32(0.1, 5.0);
    c.far = rng.range_f32(50.0, 3000.0);
    c
}

/// f64 frustum planes (unnormalised) of the camera relative to the terrain origin.
pub fn planes_f64(t: &Terrain, c: &Camera) -> [DVec4; 6] {
    let origin = t.heightfield().unwrap().origin();
    let eye = c.position - origin;
    let f = c.forward().as_dvec3();
    let u = c.up().as_dvec3();
    let view = DMat4::look_to_rh(eye, f, u);
    let proj = DMat4::perspective_rh(
        c.fov_y as f64,
        c.aspect() as f64,
        c.near as f64,
        c.far as f64,
    );
    let m = proj * view;
    let (r0, r1, r2, r3) = (m.row(0), m.row(1), m.row(2), m.row(3));
    [r3 + r0, r3 - r0, r3 + r1, r3 - r1, r2, r3 - r2]
}

/// Whether the box is fully outside one of the planes (exact f64 test).
pub fn box_outside(planes: &[DVec4; 6], min: DVec3, max: DVec3) -> bool {
    planes.iter().any(|p| {
        let n = p.truncate();
        let pv = DVec3::new(
            if n.x >= 0.0 { max.x } else { min.x },
            if n.y >= 0.0 { max.y } else { min.y },
            if n.z >= 0.0 { max.z } else { min.z },
        );
        n.dot(pv) + p.w < 0.0
    })
}

/// Box of cell (x, z): its XZ square and the min/max of its four corner samples.
pub fn cell_box(t: &Terrain, x: u32, z: u32) -> (DVec3, DVec3) {
    let hf = t.heightfield().unwrap();
    let s = hf.spacing() as f64;
    let hs = [
        hf.get(x, z),
        hf.get(x + 1, z),
        hf.get(x, z + 1),
        hf.get(x + 1, z + 1),
    ];
    let lo = hs.iter().cloned().fold(f32::INFINITY, f32::min) as f64;
    let hi = hs.iter().cloned().fold(f32::NEG_INFINITY, f32::max) as f64;
    (
        DVec3::new(x as f64 * s, lo, z as f64 * s),
        DVec3::new((x + 1) as f64 * s, hi, (z + 1) as f64 * s),
    )
}

pub fn dist_to_box(p: DVec3, min: DVec3, max: DVec3) -> f64 {
    (min - p).max(p - max).max(DVec3::ZERO).length()
}

/// For every cell, how many drawn quadrants cover it, and the level of the last one.
pub fn coverage(t: &Terrain, sel: &LodSelection) -> (Vec<u8>, Vec<u8>) {
    let tree = t.tree();
    let (cx, cz) = tree.cells();
    let mut count = vec![0u8; (cx * cz) as usize];
    let mut level = vec![u8::MAX; (cx * cz) as usize];
    for n in &sel.nodes {
        for (qx0, qz0, qx1, qz1) in quadrant_rects(t, n) {
            for z in qz0..qz1 {
                for x in qx0..qx1 {
                    let i = (z * cx + x) as usize;
                    count[i] = count[i].saturating_add(1);
                    level[i] = n.id.level;
                }
            }
        }
    }
    (count, level)
}

/// Cell rectangles `[x0, x1) × [z0, z1)` of the drawn quadrants of a node.
pub fn quadrant_rects(
    t: &Terrain,
    n: &terrane::terrain::SelectedNode,
) -> Vec<(u32, u32, u32, u32)> {
    let tree = t.tree();
    let (x0, z0, x1, z1) = tree.cell_rect(n.id);
    let half = tree.node_cells(n.id.level as u32) / 2;
    let mut v = Vec::new();
    for q in 0..4u8 {
        if n.quadrants & (1 << q) == 0 {
            continue;
        }
        let qx0 = x0 + (q & 1) as u32 * half;
        let qz0 = z0 + (q >> 1) as u32 * half;
        assert!(
            qx0 < x1 && qz0 < z1,
            "quadrant {q} of {:?} lies outside the terrain",
            n.id
        );
        v.push((qx0, qz0, (qx0 + half).min(x1), (qz0 + half).min(z1)));
    }
    v
}

/// Brute-force geometric error of a node: sample every heightfield point in the node
/// and compare with the node mesh evaluated independently (barycentric in f64).
pub fn brute_error(t: &Terrain, id: terrane::terrain::NodeId) -> f64 {
    let hf = t.heightfield().unwrap();
    let tree = t.tree();
    let (x0, z0, x1, z1) = tree.cell_rect(id);
    let step = 1u32 << id.level;
    let mut worst = 0f64;
    for z in z0..=z1 {
        for x in x0..=x1 {
            // Coarse cell containing (x, z): the last coarse vertex <= the sample, with the
            // far side clamped to the node edge.
            let mut xa = x0 + (x - x0) / step * step;
            let mut za = z0 + (z - z0) / step * step;
            if xa == x1 {
                xa = x0 + (x1 - 1 - x0) / step * step;
            }
            if za == z1 {
                za = z0 + (z1 - 1 - z0) / step * step;
            }
            let xb = (xa + step).min(x1);
            let zb = (za + step).min(z1);
            let p = |a: u32, b: u32| DVec3::new(a as f64, hf.get(a, b) as f64, b as f64);
            let (a, b, c) = {
                let u = (x - xa) as f64 / (xb - xa) as f64;
                let v = (z - za) as f64 / (zb - za) as f64;
                if u >= v {
                    (p(xa, za), p(xb, za), p(xb, zb))
                } else {
                    (p(xa, za), p(xa, zb), p(xb, zb))
                }
            };
            // Height of plane abc at (x, z).
            let n = (b - a).cross(c - a);
            let y = a.y - (n.x * (x as f64 - a.x) + n.z * (z as f64 - a.z)) / n.y;
            worst = worst.max((hf.get(x, z) as f64 - y).abs());
        }
    }
    worst
}

pub fn local_cam(t: &Terrain, c: &Camera) -> Vec3 {
    c.local_position(t.heightfield().unwrap().origin())
}

/// A headless GPU context (lavapipe preferred), or `None` with the reason printed;
/// panics instead when `TERRANE_REQUIRE_GPU=1` (CI), so GPU tests cannot skip there.
#[cfg(feature = "gpu")]
pub fn gpu() -> Option<terrane::render::GpuContext> {
    match terrane::render::GpuContext::headless(true) {
        Ok(ctx) => {
            eprintln!("adapter: {}", ctx.adapter_name());
            Some(ctx)
        }
        Err(e) => {
            if std::env::var("TERRANE_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("TERRANE_REQUIRE_GPU=1 but: {e}");
            }
            eprintln!("skipping: {e}");
            None
        }
    }
}

mod golden;
#[allow(unused_imports)]
pub use golden::{check_golden, compare_images, pixmap_rgba, Tolerance};

/// A closed box mesh (12 triangles, two a face) of half-size `h` around the origin.
pub fn box_mesh(h: Vec3) -> Vec<[Vec3; 3]> {
    let c = |sx: f32, sy: f32, sz: f32| Vec3::new(sx * h.x, sy * h.y, sz * h.z);
    let q = |a: Vec3, b: Vec3, cc: Vec3, d: Vec3| [[a, b, cc], [a, cc, d]];
    [
        q(
            c(-1., -1., -1.),
            c(1., -1., -1.),
            c(1., 1., -1.),
            c(-1., 1., -1.),
        ),
        q(
            c(-1., -1., 1.),
            c(1., -1., 1.),
            c(1., 1., 1.),
            c(-1., 1., 1.),
        ),
        q(
            c(-1., -1., -1.),
            c(-1., 1., -1.),
            c(-1., 1., 1.),
            c(-1., -1., 1.),
        ),
        q(
            c(1., -1., -1.),
            c(1., 1., -1.),
            c(1., 1., 1.),
            c(1., -1., 1.),
        ),
        q(
            c(-1., -1., -1.),
            c(1., -1., -1.),
            c(1., -1., 1.),
            c(-1., -1., 1.),
        ),
        q(
            c(-1., 1., -1.),
            c(1., 1., -1.),
            c(1., 1., 1.),
            c(-1., 1., 1.),
        ),
    ]
    .concat()
}

/// `bytes` with `n` bytes replaced, at xorshift-random places (state `s`), by bytes of
/// `alphabet`: the corruption loops' mutation.
pub fn mutate(bytes: &[u8], s: &mut u64, alphabet: &[u8], n: usize) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for _ in 0..n {
        *s ^= *s << 13;
        *s ^= *s >> 7;
        *s ^= *s << 17;
        let i = (*s % b.len() as u64) as usize;
        b[i] = alphabet[(*s >> 40) as usize % alphabet.len()];
    }
    b
}
