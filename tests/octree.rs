//! The loose octree against brute force: culling is conservative against an f64 plane
//! test, LOD bands equal the per-item definition, the drawn set equals the brute-force
//! cull except within rounding of a plane; `validate()` after every build; bad input.

use glam::{DMat4, DVec3, DVec4, Vec3};
use terrane::camera::Camera;
use terrane::math::{Aabb3, Frustum};
use terrane::rng::SplitMix64;
use terrane::spatial::{cull_brute_force, lod_band, CullStats, LooseOctree, OctreeParams};

/// Props-like boxes on a wavy ground: mostly small, a few large, some duplicates.
fn props(rng: &mut SplitMix64, n: usize, extent: f32) -> Vec<Aabb3> {
    (0..n)
        .map(|i| {
            let x = rng.range_f32(-extent, extent);
            let z = rng.range_f32(-extent, extent);
            let y = (x * 0.01).sin() * 30.0 + (z * 0.013).cos() * 20.0;
            let r = if i % 50 == 0 {
                rng.range_f32(5.0, 40.0)
            } else {
                rng.range_f32(0.2, 4.0)
            };
            let h = rng.range_f32(0.5, 3.0) * r;
            Aabb3::new(Vec3::new(x - r, y, z - r), Vec3::new(x + r, y + h, z + r))
        })
        .collect()
}

fn camera(rng: &mut SplitMix64, extent: f32) -> Camera {
    let p = DVec3::new(
        rng.range_f64(-1.2, 1.2) * extent as f64,
        rng.range_f64(-40.0, 400.0),
        rng.range_f64(-1.2, 1.2) * extent as f64,
    );
    let t = DVec3::new(
        rng.range_f64(-1.0, 1.0) * extent as f64,
        rng.range_f64(-50.0, 50.0),
        rng.range_f64(-1.0, 1.0) * extent as f64,
    );
    let mut c = Camera::look_at(p, t, Vec3::Y);
    c.fov_y = rng.range_f32(0.3, 1.8);
    c.near = rng.range_f32(0.1, 5.0);
    c.far = rng.range_f32(200.0, 6000.0);
    c
}

/// f64 planes of the same matrix, and the signed margin of a box against the
/// frustum: the smallest over planes of `n·c + d + |n|·e` (≥ 0: not outside any plane).
fn margin(m: DMat4, b: &Aabb3) -> f64 {
    let rows = [m.row(0), m.row(1), m.row(2), m.row(3)];
    let raw: [DVec4; 6] = [
        rows[3] + rows[0],
        rows[3] - rows[0],
        rows[3] + rows[1],
        rows[3] - rows[1],
        rows[2],
        rows[3] - rows[2],
    ];
    let c = ((b.min + b.max) * 0.5).as_dvec3();
    let e = ((b.max - b.min) * 0.5).as_dvec3();
    raw.iter()
        .map(|p| {
            let n = p.truncate();
            let len = n.length();
            (n.dot(c) + p.w + n.abs().dot(e)) / len
        })
        .fold(f64::INFINITY, f64::min)
}

fn bands_for(rng: &mut SplitMix64) -> Vec<f32> {
    let a = rng.range_f32(20.0, 200.0);
    let b = a + rng.range_f32(10.0, 600.0);
    let c = b + rng.range_f32(10.0, 2000.0);
    vec![a * a, b * b, c * c]
}

#[test]
fn culling_is_conservative_and_lods_exact() {
    let mut rng = SplitMix64::new(77);
    let mut drawn_total = 0usize;
    let mut accepted_total = 0u32;
    for (n, params) in [
        (0usize, OctreeParams::default()),
        (1, OctreeParams::default()),
        (500, OctreeParams::default()),
        (
            6000,
            OctreeParams {
                leaf_items: 4,
                max_depth: 12,
                ..Default::default()
            },
        ),
        (
            6000,
            OctreeParams {
                looseness: 1.0,
                ..Default::default()
            },
        ),
        (
            20_000,
            OctreeParams {
                leaf_items: 16,
                looseness: 3.0,
                ..Default::default()
            },
        ),
    ] {
        let extent = 2000.0;
        let boxes = props(&mut rng, n, extent);
        let tree = LooseOctree::build(&boxes, params).unwrap();
        tree.validate().unwrap();
        assert_eq!(tree.len(), n);
        for _ in 0..25 {
            let cam = camera(&mut rng, extent);
            let vp = cam.view_projection(DVec3::ZERO);
            let frustum = Frustum::from_view_projection(vp);
            let eye = cam.position.as_vec3();
            let bands = bands_for(&mut rng);
            let mut out = vec![Vec::new(); 3];
            let mut stats = CullStats::default();
            tree.cull(&frustum, eye, &bands, 0, &mut out, &mut stats);
            let mut got = vec![usize::MAX; n];
            for (band, list) in out.iter().enumerate() {
                for &slot in list {
                    let id = tree.ids()[slot as usize] as usize;
                    assert_eq!(got[id], usize::MAX, "item {id} output twice");
                    got[id] = band;
                }
            }
            assert_eq!(
                stats.drawn as usize,
                got.iter().filter(|&&b| b != usize::MAX).count()
            );
            let vp64 = vp.as_dmat4();
            let mut brute = vec![Vec::new(); 3];
            cull_brute_force(&boxes, &frustum, eye, &bands, &mut brute);
            let mut want = vec![usize::MAX; n];
            for (band, list) in brute.iter().enumerate() {
                for &id in list {
                    want[id as usize] = band;
                }
            }
            for (id, b) in boxes.iter().enumerate() {
                let c = (b.min + b.max) * 0.5;
                let band = lod_band((c - eye).length_squared(), &bands);
                let m = margin(vp64, b);
                let scale = b.min.abs().max(b.max.abs()).max_element() as f64 + 1.0;
                if m >= 0.0 && band < 3 {
                    // Visible by the f64 test: drawn, in its band.
                    assert_eq!(got[id], band, "visible item {id} (margin {m}) dropped");
                }
                if got[id] != usize::MAX {
                    assert!(m > -1e-4 * scale, "item {id} drawn {m} m outside");
                    assert_eq!(got[id], band, "item {id} in the wrong band");
                }
                // Against the f32 brute force: equal unless within rounding of a plane.
                if got[id] != want[id] {
                    assert!(
                        m.abs() < 1e-4 * scale,
                        "item {id}: {} vs brute {}",
                        got[id],
                        want[id]
                    );
                }
            }
            drawn_total += stats.drawn as usize;
            accepted_total += stats.accepted;
        }
    }
    assert!(
        drawn_total > 10_000,
        "too little drawn to mean anything: {drawn_total}"
    );
    assert!(
        accepted_total > 100,
        "hierarchical accept never used: {accepted_total}"
    );
}

#[test]
fn clustered_and_coincident_items_stay_bounded() {
    // Everything at one point: the depth bound and the empty-split guard end the build.
    let one = Aabb3::new(Vec3::splat(3.0), Vec3::splat(4.0));
    let tree = LooseOctree::build(&vec![one; 1000], OctreeParams::default()).unwrap();
    tree.validate().unwrap();
    assert!(tree.stats().nodes <= 1 + 8 * 16, "{:?}", tree.stats());
    // Items larger than the root cell stay at the root.
    let mut rng = SplitMix64::new(3);
    let mut boxes = props(&mut rng, 300, 10.0);
    boxes.push(Aabb3::new(Vec3::splat(-1e4), Vec3::splat(1e4)));
    let tree = LooseOctree::build(
        &boxes,
        OctreeParams {
            leaf_items: 2,
            ..Default::default()
        },
    )
    .unwrap();
    tree.validate().unwrap();
    let root = tree.nodes()[0];
    let at_root: Vec<u32> = (root.first..root.own_end)
        .map(|s| tree.ids()[s as usize])
        .collect();
    assert!(at_root.contains(&300), "{at_root:?}");
    assert!(tree.stats().depth <= 8);
}

#[test]
fn bad_input_is_an_error() {
    let ok = Aabb3::new(Vec3::ZERO, Vec3::ONE);
    let nan = Aabb3 {
        min: Vec3::splat(f32::NAN),
        max: Vec3::ONE,
    };
    let inverted = Aabb3 {
        min: Vec3::ONE,
        max: Vec3::ZERO,
    };
    for bad in [nan, inverted] {
        assert!(LooseOctree::build(&[ok, bad], OctreeParams::default()).is_err());
    }
    for p in [
        OctreeParams {
            max_depth: 17,
            ..Default::default()
        },
        OctreeParams {
            leaf_items: 0,
            ..Default::default()
        },
        OctreeParams {
            looseness: 0.5,
            ..Default::default()
        },
        OctreeParams {
            looseness: f32::NAN,
            ..Default::default()
        },
    ] {
        assert!(LooseOctree::build(&[ok], p).is_err(), "{p:?}");
    }
    let empty = LooseOctree::build(&[], OctreeParams::default()).unwrap();
    empty.validate().unwrap();
    let f = Frustum::from_view_projection(Camera::default().view_projection(DVec3::ZERO));
    let mut out = vec![Vec::new(); 2];
    let mut stats = CullStats::default();
    empty.cull(&f, Vec3::ZERO, &[100.0, 400.0], 0, &mut out, &mut stats);
    assert!(out.iter().all(|l| l.is_empty()));
    // No bands: nothing drawn, no panic.
    let tree = LooseOctree::build(&[ok], OctreeParams::default()).unwrap();
    tree.cull(&f, Vec3::ZERO, &[], 0, &mut out, &mut stats);
    assert_eq!(stats.drawn, 0);
}
