//! Terrain picking against an f64 reference that shares no code with the BVH: every
//! cell's two triangles tested in f64 (Möller–Trumbore), closest t.

mod common;

use glam::{DAffine3, DMat3, DQuat, DVec2, DVec3, Vec3};
use std::sync::Arc;
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::picking::{
    BoxHit, InstanceId, PickError, PickTarget, PickerError, PickerParams, TerrainPicker, Traversal,
    WorldRay,
};
use terrane::rng::SplitMix64;
use terrane::spatial::bvh::{Blas, BuildParams, Builder};
use terrane::spatial::triangle_box::triangle_overlaps_box;
use terrane::terrain::{Brush, BrushKind, Terrain};

/// Closest f64 hit over all cells; `eps` widens the triangles (barycentric slack).
fn reference(hf: &Heightfield, o: DVec3, d: DVec3, t_max: f64, eps: f64) -> Option<f64> {
    let sp = hf.spacing() as f64;
    let org = hf.origin();
    let p = |x: u32, z: u32| {
        DVec3::new(
            org.x + x as f64 * sp,
            org.y + hf.get(x, z) as f64,
            org.z + z as f64 * sp,
        )
    };
    let mut best: Option<f64> = None;
    for z in 0..hf.depth() - 1 {
        for x in 0..hf.width() - 1 {
            for tri in [
                [p(x, z), p(x + 1, z), p(x + 1, z + 1)],
                [p(x, z), p(x + 1, z + 1), p(x, z + 1)],
            ] {
                if let Some(t) = tri_t(o, d, tri, t_max, eps) {
                    if best.is_none_or(|bt| t < bt) {
                        best = Some(t);
                    }
                }
            }
        }
    }
    best
}

fn check(hf: &Heightfield, picker: &mut TerrainPicker, ray: WorldRay) -> bool {
    let d = ray.dir.as_dvec3();
    let t_max = ray.t_max as f64;
    let got = picker.closest_hit(&ray).unwrap();
    // The DDA reference (used by `bench pick`) agrees with the all-cells reference.
    let dda = terrane::picking::reference_hit(hf, ray.origin, d, t_max);
    let all = reference(hf, ray.origin, d, t_max, 0.0);
    assert_eq!(
        dda.is_some(),
        all.is_some(),
        "DDA {dda:?} vs all cells {all:?} for {ray:?}"
    );
    if let (Some(a), Some(b)) = (dda, all) {
        assert!(
            (a - b).abs() <= 1e-9 * b.max(1.0),
            "DDA {a} vs all cells {b}"
        );
    }
    match reference(hf, ray.origin, d, t_max, 0.0) {
        Some(t_ref) => {
            let h = got
                .unwrap_or_else(|| panic!("reference hits at t={t_ref}, picker missed: {ray:?}"));
            let tol = 1e-5 * t_ref.max(1.0) + 1e-4;
            if (h.t as f64 - t_ref).abs() > tol {
                // The f32 test may pick a triangle the f64 one rejects by a hair at an
                // edge: accept only if that hit is real under a tiny slack.
                let loose = reference(hf, ray.origin, d, t_max, 1e-5).unwrap();
                assert!(
                    (h.t as f64 - loose).abs() <= tol,
                    "t {} vs reference {t_ref} (loose {loose}) {ray:?}",
                    h.t
                );
            }
            // Position agrees with origin + t·dir.
            let p = ray.origin + d * h.t as f64;
            assert!(
                (h.position - p).length() <= 1e-3 + 1e-6 * (h.t as f64 * d.length()),
                "{:?} vs {p}",
                h.position
            );
            let s: f32 = h.barycentric.iter().sum();
            assert!((s - 1.0).abs() < 1e-4 && h.normal.y >= 0.0);
            true
        }
        None => {
            if let Some(h) = got {
                let loose = reference(hf, ray.origin, d, t_max, 1e-5);
                assert!(
                    loose.is_some_and(|t| (t - h.t as f64).abs() < 1e-3),
                    "picker hit at {} where the reference misses: {ray:?}",
                    h.t
                );
            }
            false
        }
    }
}

fn picker_for(hf: &Heightfield, chunk_cells: u32) -> TerrainPicker {
    TerrainPicker::new(
        hf,
        PickerParams {
            chunk_cells,
            ..Default::default()
        },
    )
    .unwrap()
}

fn terrain(w: u32, d: u32, seed: u64, origin: DVec3) -> Heightfield {
    let mut p = GenerateParams::new(w, d, seed);
    p.amplitude = 40.0;
    p.feature_size = 60.0;
    p.spacing = 1.25;
    p.origin = origin;
    Heightfield::generate(&p).unwrap()
}

fn ray_cases(hf: &Heightfield, rng: &mut SplitMix64, n: usize) -> Vec<WorldRay> {
    let o = hf.origin();
    let (ex, ez) = hf.extent();
    let (ex, ez) = (ex as f64, ez as f64);
    let sp = hf.spacing() as f64;
    let (lo, hi) = hf.height_range();
    let mut v = Vec::new();
    for i in 0..n {
        let ground = DVec3::new(
            rng.range_f64(-5.0, ex + 5.0),
            lo as f64,
            rng.range_f64(-5.0, ez + 5.0),
        );
        let ray = match i % 7 {
            // From well above towards the ground.
            0 | 1 => {
                let from = DVec3::new(
                    rng.range_f64(-20.0, ex + 20.0),
                    hi as f64 + rng.range_f64(5.0, 80.0),
                    rng.range_f64(-20.0, ez + 20.0),
                );
                (from, ground - from, f32::INFINITY)
            }
            // Grazing: shallow slope.
            2 => {
                let from = DVec3::new(
                    rng.range_f64(-10.0, ex),
                    hi as f64 + 1.0,
                    rng.range_f64(-10.0, ez),
                );
                let dir = DVec3::new(
                    rng.range_f64(-1.0, 1.0),
                    -rng.range_f64(0.001, 0.05),
                    rng.range_f64(-1.0, 1.0),
                );
                (from, dir, f32::INFINITY)
            }
            // Vertical through vertices or cell edges.
            3 => {
                let x = rng.range_u32(0, (ex / sp) as u32) as f64 * sp
                    + if rng.range_u32(0, 1) == 0 {
                        0.0
                    } else {
                        0.5 * sp
                    };
                let z = rng.range_u32(0, (ez / sp) as u32) as f64 * sp;
                (
                    DVec3::new(x, hi as f64 + 10.0, z),
                    DVec3::NEG_Y,
                    f32::INFINITY,
                )
            }
            // Along a grid line, horizontal, at a random height.
            4 => {
                let z = rng.range_u32(0, (ez / sp) as u32) as f64 * sp;
                (
                    DVec3::new(-3.0, rng.range_f64(lo as f64, hi as f64), z),
                    DVec3::X,
                    f32::INFINITY,
                )
            }
            // Starting below the surface, pointing anywhere.
            5 => {
                let x = rng.range_f64(0.0, ex);
                let z = rng.range_f64(0.0, ez);
                let from = DVec3::new(x, lo as f64 - 2.0, z);
                let dir = DVec3::new(
                    rng.range_f64(-1.0, 1.0),
                    rng.range_f64(-0.2, 1.0),
                    rng.range_f64(-1.0, 1.0),
                );
                (from, dir, f32::INFINITY)
            }
            // Short segments.
            _ => {
                let from = DVec3::new(
                    rng.range_f64(0.0, ex),
                    hi as f64 + 5.0,
                    rng.range_f64(0.0, ez),
                );
                let dir = (ground - from).normalize();
                (from, dir, rng.range_f32(1.0, 120.0))
            }
        };
        let (from, dir, t_max) = ray;
        if dir.length() > 0.0 {
            v.push(WorldRay {
                origin: from + DVec3::new(o.x, 0.0, o.z),
                dir: dir.as_vec3(),
                t_max,
            });
        }
    }
    v
}

#[test]
fn picks_match_f64_reference() {
    let mut rng = SplitMix64::new(9);
    let mut hits = 0;
    for (w, d, chunk) in [(97, 61, 16), (65, 65, 64), (40, 130, 7), (2, 2, 64)] {
        let hf = terrain(w, d, rng.next_u64(), DVec3::ZERO);
        let mut picker = TerrainPicker::new(
            &hf,
            PickerParams {
                chunk_cells: chunk,
                ..Default::default()
            },
        )
        .unwrap();
        picker.validate().unwrap();
        let rays = ray_cases(&hf, &mut rng, 700);
        let batch = picker.closest_hits(&rays);
        for (ray, b) in rays.iter().zip(batch) {
            let hit = check(&hf, &mut picker, *ray);
            hits += hit as usize;
            assert_eq!(b.unwrap(), picker.closest_hit(ray).unwrap());
            assert_eq!(
                picker.any_hit(ray).unwrap(),
                picker.closest_hit(ray).unwrap().is_some()
            );
        }
    }
    assert!(hits > 800, "{hits}");
}

/// For every chunk and leaf size, the three traversals give exactly the same hits
/// (same `t`, chunk and triangle); every configuration matches the f64 reference, and
/// they agree with each other up to the f32 rounding of their different chunk frames.
/// Bad sizes are errors.
#[test]
fn traversals_chunks_and_leaves_agree() {
    let mut rng = SplitMix64::new(12);
    let hf = terrain(150, 77, 5, DVec3::new(-40.0, 3.0, 17.0));
    let rays = ray_cases(&hf, &mut rng, 300);
    let mut first: Option<Vec<Option<f32>>> = None;
    for (chunk, leaf, bins) in [
        (64, 32, 16),
        (256, 64, 8),
        (1, 1, 2),
        (13, 5, 16),
        (100, 16, 32),
    ] {
        let mut params = PickerParams {
            chunk_cells: chunk,
            ..Default::default()
        };
        params.bvh.max_leaf = leaf;
        params.bvh.bins = bins;
        let mut picker = TerrainPicker::new(&hf, params).unwrap();
        picker.validate().unwrap();
        let hits = |p: &mut TerrainPicker| -> Vec<_> {
            rays.iter()
                .map(|r| {
                    p.closest_hit(r)
                        .unwrap()
                        .map(|h| (h.t, h.target, h.triangle))
                })
                .collect()
        };
        let wide = hits(&mut picker);
        for how in [Traversal::NearFirst, Traversal::Stackless] {
            picker.set_traversal(how);
            assert_eq!(hits(&mut picker), wide, "chunk {chunk} leaf {leaf} {how:?}");
        }
        picker.set_traversal(Traversal::Wide);
        for r in &rays {
            check(&hf, &mut picker, *r);
        }
        let ts: Vec<Option<f32>> = wide.iter().map(|h| h.map(|h| h.0)).collect();
        match &first {
            None => first = Some(ts),
            Some(f) => {
                for (a, b) in f.iter().zip(&ts) {
                    assert_eq!(a.is_some(), b.is_some(), "chunk {chunk} leaf {leaf}");
                    if let (Some(a), Some(b)) = (a, b) {
                        assert!((a - b).abs() <= 1e-5 * a.max(1.0), "{a} vs {b}");
                    }
                }
            }
        }
    }
    assert!(first.unwrap().iter().filter(|h| h.is_some()).count() > 150);
    for (chunk, leaf) in [(257, 8), (64, 65), (64, 0)] {
        let mut params = PickerParams {
            chunk_cells: chunk,
            ..Default::default()
        };
        params.bvh.max_leaf = leaf;
        assert!(TerrainPicker::new(&hf, params).is_err(), "{chunk} {leaf}");
    }
}

#[test]
fn far_from_origin_is_as_precise() {
    let mut rng = SplitMix64::new(10);
    let far = DVec3::new(1.0e6, 250.0, -1.0e6);
    let hf = terrain(81, 81, 3, far);
    let mut picker = picker_for(&hf, 32);
    let mut hits = 0;
    for ray in ray_cases(&hf, &mut rng, 500) {
        let mut ray = ray;
        ray.origin.y += far.y;
        hits += check(&hf, &mut picker, ray) as usize;
    }
    assert!(hits > 150, "{hits}");
}

#[test]
fn edits_refit_and_stay_exact() {
    let mut rng = SplitMix64::new(11);
    let hf = terrain(97, 97, 4, DVec3::ZERO);
    let mut picker = picker_for(&hf, 16);
    let mut t = Terrain::new(hf, 8).unwrap();
    for i in 0..25 {
        let b = Brush {
            kind: if i % 3 == 2 {
                BrushKind::Lower
            } else {
                BrushKind::Raise
            },
            center: DVec2::new(rng.range_f64(0.0, 120.0), rng.range_f64(0.0, 120.0)),
            radius: rng.range_f32(2.0, 20.0),
            strength: rng.range_f32(1.0, 15.0),
        };
        if let Some(r) = t.apply_brush(&b).unwrap() {
            assert!(picker.update(&t.heightfield().unwrap(), r).unwrap() >= 1);
        }
        picker.validate().unwrap();
        for ray in ray_cases(&t.heightfield().unwrap(), &mut rng, 40) {
            check(&t.heightfield().unwrap(), &mut picker, ray);
            // The binary walks see the same refitted trees.
            let wide = picker.closest_hit(&ray).unwrap();
            for how in [Traversal::Stackless, Traversal::NearFirst, Traversal::Wide] {
                picker.set_traversal(how);
                assert_eq!(picker.closest_hit(&ray).unwrap(), wide, "{how:?}");
            }
        }
    }
    let s = picker.stats();
    assert!(s.refits >= 25 && s.chunks == 36 && s.triangles == 96 * 96 * 2);
}

#[test]
fn bad_rays_are_errors() {
    let hf = terrain(17, 17, 1, DVec3::ZERO);
    let mut picker = TerrainPicker::new(&hf, PickerParams::default()).unwrap();
    for (o, d, t) in [
        (DVec3::ZERO, Vec3::ZERO, f32::INFINITY),
        (DVec3::new(f64::NAN, 0.0, 0.0), Vec3::Y, f32::INFINITY),
        (DVec3::new(f64::INFINITY, 0.0, 0.0), Vec3::Y, f32::INFINITY),
        (DVec3::ZERO, Vec3::new(f32::NAN, -1.0, 0.0), f32::INFINITY),
        (
            DVec3::ZERO,
            Vec3::new(0.0, f32::NEG_INFINITY, 0.0),
            f32::INFINITY,
        ),
        (DVec3::ZERO, Vec3::NEG_Y, f32::NAN),
        (DVec3::ZERO, Vec3::NEG_Y, -1.0),
    ] {
        assert!(picker
            .closest_hit(&WorldRay {
                origin: o,
                dir: d,
                t_max: t
            })
            .is_err());
    }
    assert!(TerrainPicker::new(
        &hf,
        PickerParams {
            chunk_cells: 0,
            ..Default::default()
        }
    )
    .is_err());
}

/// f64 Möller–Trumbore (no culling): `t` of the hit within `[0, t_max]`; `eps` widens
/// the triangle (barycentric slack).
fn tri_t(o: DVec3, d: DVec3, [a, b, c]: [DVec3; 3], t_max: f64, eps: f64) -> Option<f64> {
    let (e1, e2) = (b - a, c - a);
    let pv = d.cross(e2);
    let det = e1.dot(pv);
    if det.abs() < 1e-300 {
        return None;
    }
    let tv = o - a;
    let u = tv.dot(pv) / det;
    let qv = tv.cross(e1);
    let v = d.dot(qv) / det;
    let t = e2.dot(qv) / det;
    (u >= -eps && v >= -eps && u + v <= 1.0 + eps && t >= 0.0 && t <= t_max).then_some(t)
}

/// A closed box mesh (12 triangles) of half-size `h` around the local origin, plus a
/// random soup inside it.
fn mesh(rng: &mut SplitMix64, h: Vec3) -> Vec<[Vec3; 3]> {
    let mut t = common::box_mesh(h);
    for _ in 0..20 {
        let p = Vec3::new(
            rng.range_f32(-0.8, 0.8) * h.x,
            rng.range_f32(-0.8, 0.8) * h.y,
            rng.range_f32(-0.8, 0.8) * h.z,
        );
        let j = |rng: &mut SplitMix64| {
            p + Vec3::new(
                rng.range_f32(-0.2, 0.2) * h.x,
                rng.range_f32(-0.2, 0.2) * h.y,
                rng.range_f32(-0.2, 0.2) * h.z,
            )
        };
        t.push([j(rng), j(rng), j(rng)]);
    }
    t
}

fn random_transform(rng: &mut SplitMix64, at: DVec3) -> DAffine3 {
    let rot = DQuat::from_euler(
        glam::EulerRot::YXZ,
        rng.range_f64(-3.1, 3.1),
        rng.range_f64(-0.6, 0.6),
        rng.range_f64(-0.6, 0.6),
    );
    let scale = DVec3::new(
        rng.range_f64(0.5, 3.0),
        rng.range_f64(0.5, 3.0),
        rng.range_f64(0.5, 3.0),
    );
    let shear = DMat3::from_cols(
        DVec3::X,
        DVec3::new(rng.range_f64(-0.3, 0.3), 1.0, 0.0),
        DVec3::Z,
    );
    DAffine3::from_mat3_translation(
        DMat3::from_quat(rot) * shear * DMat3::from_diagonal(scale),
        at,
    )
}

/// Brute force over the heightfield cells and every instance triangle (world f64).
fn brute_scene(
    hf: &Heightfield,
    inst: &[(InstanceId, Vec<[Vec3; 3]>, DAffine3)],
    ray: &WorldRay,
) -> Option<(f64, PickTarget)> {
    let d = ray.dir.as_dvec3();
    let mut best = reference(hf, ray.origin, d, ray.t_max as f64, 0.0).map(|t| {
        (
            t,
            PickTarget::Terrain {
                chunk: (u32::MAX, u32::MAX),
            },
        )
    });
    for (id, tris, xf) in inst {
        for t in tris {
            let w = t.map(|v| xf.transform_point3(v.as_dvec3()));
            if let Some(t) = tri_t(ray.origin, d, w, ray.t_max as f64, 0.0) {
                if best.is_none_or(|(bt, _)| t < bt) {
                    best = Some((t, PickTarget::Instance(*id)));
                }
            }
        }
    }
    best
}

#[test]
fn instances_pick_like_brute_force() {
    let mut rng = SplitMix64::new(21);
    let hf = terrain(65, 65, 7, DVec3::ZERO);
    let mut picker = picker_for(&hf, 16);
    // The same scene under a TLAS rebuilt by the linear builder answers the same.
    let mut linear = TerrainPicker::new(
        &hf,
        PickerParams {
            chunk_cells: 16,
            tlas_builder: Builder::Lbvh,
            ..Default::default()
        },
    )
    .unwrap();
    let (lo, hi) = hf.height_range();
    let mut scene = Vec::new();
    for k in 0..6 {
        let tris = mesh(&mut rng, Vec3::new(3.0, 2.0 + k as f32, 4.0));
        let blas = Arc::new(Blas::build(&tris, BuildParams::default()).unwrap());
        let at = DVec3::new(
            rng.range_f64(5.0, 75.0),
            rng.range_f64(lo as f64, hi as f64 + 5.0),
            rng.range_f64(5.0, 75.0),
        );
        let xf = random_transform(&mut rng, at);
        let id = picker.add_instance(blas.clone(), xf).unwrap();
        assert_eq!(linear.add_instance(blas, xf).unwrap(), id);
        scene.push((id, tris, xf));
        picker.validate().unwrap();
        linear.validate().unwrap();
    }
    assert_eq!(picker.stats().instances, 6);
    let mut hits_on_instances = 0;
    for round in 0..3 {
        for i in 0..900 {
            let ray = if i % 2 == 0 {
                // Aimed at an instance.
                let (_, _, xf) = &scene[rng.range_u32(0, scene.len() as u32 - 1) as usize];
                let target = xf.translation
                    + DVec3::new(
                        rng.range_f64(-3.0, 3.0),
                        rng.range_f64(-3.0, 3.0),
                        rng.range_f64(-3.0, 3.0),
                    );
                let from = DVec3::new(
                    rng.range_f64(-20.0, 100.0),
                    hi as f64 + rng.range_f64(1.0, 60.0),
                    rng.range_f64(-20.0, 100.0),
                );
                WorldRay {
                    origin: from,
                    dir: (target - from).as_vec3(),
                    t_max: f32::INFINITY,
                }
            } else {
                ray_cases(&hf, &mut rng, 1)[0]
            };
            let want = brute_scene(&hf, &scene, &ray);
            let got = picker.closest_hit(&ray).unwrap();
            let by_linear = linear.closest_hit(&ray).unwrap();
            assert_eq!(by_linear.map(|h| h.t), got.map(|h| h.t), "{ray:?}");
            match (want, got) {
                (None, None) => {}
                (Some((t, target)), Some(h)) => {
                    let tol = 1e-5 * t.max(1.0) + 1e-4;
                    assert!(
                        (h.t as f64 - t).abs() <= tol,
                        "t {} vs brute {t} ({target:?} vs {:?}) {ray:?}",
                        h.t,
                        h.target
                    );
                    if let PickTarget::Instance(id) = target {
                        hits_on_instances += 1;
                        if (h.t as f64 - t).abs() < 1e-9 * t {
                            assert_eq!(h.target, PickTarget::Instance(id));
                        }
                        let p = ray.origin + ray.dir.as_dvec3() * h.t as f64;
                        assert!((h.position - p).length() < 1e-3 * (1.0 + t));
                        assert!(h.normal.dot(ray.dir) <= 0.0);
                        assert!((h.normal.length() - 1.0).abs() < 1e-4);
                    }
                }
                (w, g) => {
                    // Only a hair's-breadth edge case may differ: widen the check.
                    let loose =
                        reference(&hf, ray.origin, ray.dir.as_dvec3(), ray.t_max as f64, 1e-5);
                    assert!(
                        w.is_none()
                            && g.is_some_and(
                                |h| loose.is_some_and(|l| (l - h.t as f64).abs() < 1e-3)
                            ),
                        "brute {w:?} vs picker {g:?} for {ray:?}"
                    );
                }
            }
            assert_eq!(picker.any_hit(&ray).unwrap(), got.is_some());
        }
        // Move one instance, remove another, then check again.
        let k = round % scene.len();
        let xf = random_transform(
            &mut rng,
            scene[k].2.translation + DVec3::new(4.0, 1.0, -3.0),
        );
        picker.set_instance_transform(scene[k].0, xf).unwrap();
        linear.set_instance_transform(scene[k].0, xf).unwrap();
        scene[k].2 = xf;
        let gone = scene.remove((k + 1) % scene.len());
        picker.remove_instance(gone.0).unwrap();
        linear.remove_instance(gone.0).unwrap();
        linear.validate().unwrap();
        assert_eq!(
            picker.remove_instance(gone.0),
            Err(PickerError::UnknownInstance(gone.0))
        );
        picker.validate().unwrap();
    }
    assert!(hits_on_instances > 500, "{hits_on_instances}");
    // Bad instances.
    let blas = Arc::new(Blas::build(&mesh(&mut rng, Vec3::ONE), BuildParams::default()).unwrap());
    let singular = DAffine3::from_mat3(DMat3::from_diagonal(DVec3::new(1.0, 0.0, 1.0)));
    let nan = DAffine3::from_translation(DVec3::new(f64::NAN, 0.0, 0.0));
    for xf in [singular, nan] {
        assert_eq!(
            picker.add_instance(blas.clone(), xf),
            Err(PickerError::Transform)
        );
    }
    let empty = Arc::new(Blas::build(&[], BuildParams::default()).unwrap());
    assert_eq!(
        picker.add_instance(empty, DAffine3::IDENTITY),
        Err(PickerError::EmptyMesh)
    );
    picker.validate().unwrap();
}

#[test]
fn box_queries_match_brute_force() {
    let mut rng = SplitMix64::new(22);
    let hf = terrain(50, 41, 8, DVec3::ZERO);
    let c = 16;
    let mut picker = TerrainPicker::new(
        &hf,
        PickerParams {
            chunk_cells: c,
            ..Default::default()
        },
    )
    .unwrap();
    let tris = mesh(&mut rng, Vec3::new(2.0, 3.0, 2.5));
    let blas = Arc::new(Blas::build(&tris, BuildParams::default()).unwrap());
    let (lo, hi) = hf.height_range();
    let xf = random_transform(&mut rng, DVec3::new(30.0, (lo + hi) as f64 / 2.0, 25.0));
    let id = picker.add_instance(blas, xf).unwrap();
    let sp = hf.spacing() as f64;
    let p = |x: u32, z: u32| DVec3::new(x as f64 * sp, hf.get(x, z) as f64, z as f64 * sp);
    let mut found = 0;
    let mut on_instance = 0;
    for q in 0..400 {
        let centre = if q % 2 == 0 {
            xf.translation
                + DVec3::new(
                    rng.range_f64(-6.0, 6.0),
                    rng.range_f64(-6.0, 6.0),
                    rng.range_f64(-6.0, 6.0),
                )
        } else {
            DVec3::new(
                rng.range_f64(-5.0, 70.0),
                rng.range_f64(lo as f64 - 5.0, hi as f64 + 5.0),
                rng.range_f64(-5.0, 60.0),
            )
        };
        let h = DVec3::new(
            rng.range_f64(0.0, 9.0),
            rng.range_f64(0.0, 9.0),
            rng.range_f64(0.0, 9.0),
        );
        let (min, max) = (centre - h, centre + h);
        let mut want = Vec::new();
        for z in 0..hf.depth() - 1 {
            for x in 0..hf.width() - 1 {
                let chunk = (x / c, z / c);
                // The last column's chunks are narrower.
                let w = c.min(hf.width() - 1 - chunk.0 * c);
                let local = 2 * ((z % c) * w + x % c);
                for (k, t) in [
                    [p(x, z), p(x + 1, z), p(x + 1, z + 1)],
                    [p(x, z), p(x + 1, z + 1), p(x, z + 1)],
                ]
                .into_iter()
                .enumerate()
                {
                    if triangle_overlaps_box(t, min, max) {
                        let target = PickTarget::Terrain { chunk };
                        let triangle = local + k as u32;
                        assert_eq!(
                            picker.triangle_cell(target, triangle),
                            Some((x, z, k as u32))
                        );
                        want.push(BoxHit { target, triangle });
                    }
                }
            }
        }
        for (i, t) in tris.iter().enumerate() {
            let w = t.map(|v| xf.transform_point3(v.as_dvec3()));
            if triangle_overlaps_box(w, min, max) {
                want.push(BoxHit {
                    target: PickTarget::Instance(id),
                    triangle: i as u32,
                });
                on_instance += 1;
            }
        }
        want.sort_unstable();
        assert_eq!(
            picker.triangles_in_box(min, max).unwrap(),
            want,
            "{min} {max}"
        );
        found += want.len();
        // Chunks: exact bounds of each chunk's samples.
        let (gx, gz) = picker.chunk_grid();
        let mut chunks = Vec::new();
        for j in 0..gz {
            for i in 0..gx {
                let (x0, z0) = (i * c, j * c);
                let (x1, z1) = ((x0 + c).min(hf.width() - 1), (z0 + c).min(hf.depth() - 1));
                let (mut ylo, mut yhi) = (f64::INFINITY, f64::NEG_INFINITY);
                for z in z0..=z1 {
                    for x in x0..=x1 {
                        ylo = ylo.min(hf.get(x, z) as f64);
                        yhi = yhi.max(hf.get(x, z) as f64);
                    }
                }
                let blo = DVec3::new(x0 as f64 * sp, ylo, z0 as f64 * sp);
                let bhi = DVec3::new(x1 as f64 * sp, yhi, z1 as f64 * sp);
                if blo.cmple(max).all() && bhi.cmpge(min).all() {
                    chunks.push((i, j));
                }
            }
        }
        assert_eq!(picker.chunks_in_box(min, max).unwrap(), chunks);
    }
    assert!(found > 1000 && on_instance > 1000, "{found} {on_instance}");
    for (a, b) in [
        (DVec3::ONE, DVec3::ZERO),
        (DVec3::splat(f64::NAN), DVec3::ONE),
        (DVec3::ZERO, DVec3::splat(f64::INFINITY)),
    ] {
        assert!(matches!(
            picker.triangles_in_box(a, b),
            Err(PickError::Picker(PickerError::InvalidBox))
        ));
        assert!(matches!(
            picker.chunks_in_box(a, b),
            Err(PickError::Picker(PickerError::InvalidBox))
        ));
    }
    // Box queries follow edits.
    let mut t = Terrain::new(hf, 8).unwrap();
    let brush = Brush {
        kind: BrushKind::Raise,
        center: DVec2::new(20.0, 20.0),
        radius: 10.0,
        strength: 30.0,
    };
    let r = t.apply_brush(&brush).unwrap().unwrap();
    picker.update(&t.heightfield().unwrap(), r).unwrap();
    let h = t.heightfield().unwrap().height_at_world(20.0, 20.0);
    assert!(
        h > hi as f64,
        "the brush raised the peak above the old maximum"
    );
    let on = DVec3::new(20.0, h, 20.0);
    let above = on + DVec3::new(0.0, 5.0, 0.0);
    let e = DVec3::splat(0.5);
    assert!(!picker.triangles_in_box(on - e, on + e).unwrap().is_empty());
    assert!(picker
        .triangles_in_box(above - e, above + e)
        .unwrap()
        .is_empty());
}

#[test]
fn chunk_stats_follow_edits() {
    let mut rng = SplitMix64::new(23);
    let hf = terrain(97, 97, 5, DVec3::ZERO);
    let mut picker = TerrainPicker::new(
        &hf,
        PickerParams {
            chunk_cells: 32,
            rebuild_ratio: 1.05,
            ..Default::default()
        },
    )
    .unwrap();
    let mut t = Terrain::new(hf, 8).unwrap();
    let mut expected = vec![0u32; 9];
    for _ in 0..30 {
        let b = Brush {
            kind: BrushKind::Raise,
            center: DVec2::new(rng.range_f64(0.0, 120.0), rng.range_f64(0.0, 120.0)),
            radius: rng.range_f32(2.0, 15.0),
            strength: rng.range_f32(5.0, 40.0),
        };
        if let Some(r) = t.apply_brush(&b).unwrap() {
            let before: Vec<u32> = picker.chunk_stats().iter().map(|s| s.refits).collect();
            picker.update(&t.heightfield().unwrap(), r).unwrap();
            for (k, s) in picker.chunk_stats().iter().enumerate() {
                expected[k] += s.refits - before[k];
                assert!(s.refits - before[k] <= 1);
            }
        }
        picker.validate().unwrap();
    }
    let cs = picker.chunk_stats();
    let s = picker.stats();
    assert_eq!(cs.len(), 9);
    assert_eq!(cs.iter().map(|c| c.refits as u64).sum::<u64>(), s.refits);
    assert_eq!(
        cs.iter().map(|c| c.rebuilds as u64).sum::<u64>(),
        s.rebuilds
    );
    assert!(
        s.rebuilds > 0,
        "a 1.05 threshold with big brushes must rebuild"
    );
    assert_eq!(cs.iter().map(|c| c.refits).collect::<Vec<_>>(), expected);
    for c in &cs {
        assert_eq!(c.triangles, 32 * 32 * 2);
        assert!(c.depth >= 1 && c.nodes >= 1);
        // Right after a rebuild the ratio resets; otherwise it stays under the threshold.
        assert!(c.sah_cost <= c.built_sah_cost * 1.05 + 1e-3, "{c:?}");
    }
    assert_eq!(s.blas_nodes, cs.iter().map(|c| c.nodes as u64).sum::<u64>());
    assert!(
        s.tlas_nodes == 17 && s.tlas_depth >= 4 && s.memory_bytes > 0,
        "{s:?}"
    );
}
