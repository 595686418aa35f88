//! Terrain picking against an f64 reference that shares no code with the BVH: every
//! cell's two triangles tested in f64 (Möller–Trumbore), closest t.

use glam::{DVec2, DVec3, Vec3};
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::picking::{PickerParams, TerrainPicker, WorldRay};
use terrane::rng::SplitMix64;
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
            for [a, b, c] in [
                [p(x, z), p(x + 1, z), p(x + 1, z + 1)],
                [p(x, z), p(x + 1, z + 1), p(x, z + 1)],
            ] {
                let e1 = b - a;
                let e2 = c - a;
                let pv = d.cross(e2);
                let det = e1.dot(pv);
                if det.abs() < 1e-300 {
                    continue;
                }
                let tv = o - a;
                let u = tv.dot(pv) / det;
                let qv = tv.cross(e1);
                let v = d.dot(qv) / det;
                let t = e2.dot(qv) / det;
                if u >= -eps
                    && v >= -eps
                    && u + v <= 1.0 + eps
                    && t >= 0.0
                    && t <= t_max
                    && best.is_none_or(|bt| t < bt)
                {
                    best = Some(t);
                }
            }
        }
    }
    best
}

fn check(hf: &Heightfield, picker: &TerrainPicker, ray: WorldRay) -> bool {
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
        let picker = TerrainPicker::new(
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
            let hit = check(&hf, &picker, *ray);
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

#[test]
fn far_from_origin_is_as_precise() {
    let mut rng = SplitMix64::new(10);
    let far = DVec3::new(1.0e6, 250.0, -1.0e6);
    let hf = terrain(81, 81, 3, far);
    let picker = TerrainPicker::new(
        &hf,
        PickerParams {
            chunk_cells: 32,
            ..Default::default()
        },
    )
    .unwrap();
    let mut hits = 0;
    for ray in ray_cases(&hf, &mut rng, 500) {
        let mut ray = ray;
        ray.origin.y += far.y;
        hits += check(&hf, &picker, ray) as usize;
    }
    assert!(hits > 150, "{hits}");
}

#[test]
fn edits_refit_and_stay_exact() {
    let mut rng = SplitMix64::new(11);
    let hf = terrain(97, 97, 4, DVec3::ZERO);
    let mut picker = TerrainPicker::new(
        &hf,
        PickerParams {
            chunk_cells: 16,
            ..Default::default()
        },
    )
    .unwrap();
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
            assert!(picker.update(t.heightfield(), r).unwrap() >= 1);
        }
        picker.validate().unwrap();
        for ray in ray_cases(t.heightfield(), &mut rng, 40) {
            check(t.heightfield(), &picker, ray);
        }
    }
    let s = picker.stats();
    assert!(s.refits >= 25 && s.chunks == 36 && s.triangles == 96 * 96 * 2);
}

#[test]
fn bad_rays_are_errors() {
    let hf = terrain(17, 17, 1, DVec3::ZERO);
    let picker = TerrainPicker::new(&hf, PickerParams::default()).unwrap();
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
