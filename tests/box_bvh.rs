//! The box BVH (both builders) against brute force: every box query and closest box
//! equals testing every box; trees validate after every (re)build; bad input errors.

use glam::Vec3;
use terrane::math::{Aabb3, Ray};
use terrane::rng::SplitMix64;
use terrane::spatial::bvh::{ray_box_entry, BoxBvh, BuildParams, Builder, BvhError};

fn v3(rng: &mut SplitMix64, lo: f32, hi: f32) -> Vec3 {
    Vec3::new(
        rng.range_f32(lo, hi),
        rng.range_f32(lo, hi),
        rng.range_f32(lo, hi),
    )
}

/// Boxes spread like props: wide in x/z, thin in y, some identical, some flat.
fn boxes(rng: &mut SplitMix64, n: usize) -> Vec<Aabb3> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        if i % 17 == 5 && i > 0 {
            out.push(out[i - 1]); // exact duplicates share a Morton code
            continue;
        }
        let c = Vec3::new(
            rng.range_f32(-500.0, 500.0),
            rng.range_f32(-20.0, 40.0),
            rng.range_f32(-500.0, 500.0),
        );
        let mut h = v3(rng, 0.0, 6.0);
        if i % 11 == 3 {
            h.y = 0.0;
        }
        out.push(Aabb3::new(c - h, c + h));
    }
    out
}

fn brute_box(boxes: &[Aabb3], q: &Aabb3) -> Vec<u32> {
    (0..boxes.len() as u32)
        .filter(|&i| {
            let b = &boxes[i as usize];
            b.min.cmple(q.max).all() && b.max.cmpge(q.min).all()
        })
        .collect()
}

fn brute_ray(boxes: &[Aabb3], ray: &Ray) -> Option<(u32, f32)> {
    let mut best: Option<(u32, f32)> = None;
    for (i, b) in boxes.iter().enumerate() {
        if let Some(t) = ray_box_entry(ray, b) {
            if best.is_none_or(|(_, bt)| t < bt) {
                best = Some((i as u32, t));
            }
        }
    }
    best
}

fn params(builder: Builder, max_leaf: u32) -> BuildParams {
    BuildParams {
        builder,
        max_leaf,
        ..Default::default()
    }
}

#[test]
fn queries_equal_brute_force_for_both_builders() {
    let mut rng = SplitMix64::new(41);
    let mut hits = 0;
    let mut found = 0;
    for n in [0usize, 1, 2, 3, 9, 100, 2500] {
        let set = boxes(&mut rng, n);
        for p in [
            params(Builder::Lbvh, 1),
            params(Builder::Lbvh, 4),
            params(Builder::Lbvh, 255),
            params(Builder::BinnedSah, 4),
        ] {
            let bvh = BoxBvh::build(&set, p).unwrap();
            bvh.validate().unwrap();
            assert_eq!(bvh.len(), n);
            let mut out = Vec::new();
            for _ in 0..100 {
                let c = Vec3::new(
                    rng.range_f32(-550.0, 550.0),
                    rng.range_f32(-30.0, 50.0),
                    rng.range_f32(-550.0, 550.0),
                );
                let q = Aabb3::new(c - v3(&mut rng, 0.0, 60.0), c + v3(&mut rng, 0.0, 60.0));
                bvh.in_box(&q, &mut out);
                let want = brute_box(&set, &q);
                assert_eq!(out, want, "{p:?} n={n} {q:?}");
                found += want.len();
                // Rays from anywhere, toward a box or anywhere.
                let o = v3(&mut rng, -700.0, 700.0);
                let target = if n > 0 && rng.range_u32(0, 2) == 0 {
                    set[rng.range_u32(0, n as u32 - 1) as usize].center()
                } else {
                    v3(&mut rng, -500.0, 500.0)
                };
                let dir = target - o;
                if dir == Vec3::ZERO {
                    continue;
                }
                let ray = Ray::new(o, dir).unwrap();
                let got = bvh.closest_box(&ray).unwrap().map(|h| (h.id, h.t));
                let want = brute_ray(&set, &ray);
                assert_eq!(got, want, "{p:?} n={n} {ray:?}");
                hits += want.is_some() as usize;
            }
        }
    }
    assert!(hits > 500, "too few hits to mean anything: {hits}");
    assert!(found > 500, "too few boxes found: {found}");
}

#[test]
fn axis_aligned_rays_and_shared_faces() {
    // A lattice of touching unit boxes; rays along the axes through faces, edges and
    // corners: the closest box must be the brute force's (smaller id at equal t).
    let mut set = Vec::new();
    for x in 0..12 {
        for z in 0..12 {
            let lo = Vec3::new(x as f32, 0.0, z as f32);
            set.push(Aabb3::new(lo, lo + Vec3::ONE));
        }
    }
    for p in [params(Builder::Lbvh, 2), params(Builder::BinnedSah, 2)] {
        let bvh = BoxBvh::build(&set, p).unwrap();
        bvh.validate().unwrap();
        for i in 0..=24 {
            let x = i as f32 * 0.5;
            for ray in [
                Ray::new(Vec3::new(x, 0.5, -3.0), Vec3::Z).unwrap(),
                Ray::new(Vec3::new(x, 1.0, 20.0), Vec3::NEG_Z).unwrap(),
                Ray::new(Vec3::new(x, 9.0, x), Vec3::NEG_Y).unwrap(),
                Ray::new(Vec3::new(-1.0, 0.5, x), Vec3::new(1.0, 0.0, 1.0)).unwrap(),
            ] {
                let got = bvh.closest_box(&ray).unwrap().map(|h| (h.id, h.t));
                assert_eq!(got, brute_ray(&set, &ray), "{p:?} {ray:?}");
            }
        }
    }
}

#[test]
fn rebuild_in_place_follows_moving_boxes() {
    let mut rng = SplitMix64::new(5);
    let mut set = boxes(&mut rng, 3000);
    let mut bvh = BoxBvh::build(&set, params(Builder::Lbvh, 4)).unwrap();
    let mut out = Vec::new();
    for frame in 0..6 {
        for b in set.iter_mut() {
            let d = v3(&mut rng, -8.0, 8.0);
            *b = Aabb3::new(b.min + d, b.max + d);
        }
        if frame == 3 {
            set.truncate(1000); // the count may change between frames
        }
        bvh.rebuild(&set).unwrap();
        bvh.validate().unwrap();
        assert_eq!(bvh.len(), set.len());
        let q = Aabb3::new(
            Vec3::new(-100.0, -50.0, -100.0),
            Vec3::new(80.0, 50.0, 60.0),
        );
        bvh.in_box(&q, &mut out);
        assert_eq!(out, brute_box(&set, &q));
    }
}

#[test]
fn lbvh_of_coincident_boxes_is_balanced() {
    // All centres equal: the codes tie and the index decides, so the tree stays
    // logarithmic instead of degenerating into a list.
    let set = vec![Aabb3::new(Vec3::ZERO, Vec3::ONE); 4096];
    let bvh = BoxBvh::build(&set, params(Builder::Lbvh, 1)).unwrap();
    bvh.validate().unwrap();
    assert_eq!(bvh.depth(), 13);
    let ray = Ray::new(Vec3::new(0.5, 5.0, 0.5), Vec3::NEG_Y).unwrap();
    let hit = bvh.closest_box(&ray).unwrap().unwrap();
    assert_eq!((hit.id, hit.t), (0, 4.0));
}

#[test]
fn lbvh_quality_is_bounded_against_binned_sah() {
    // Not a performance claim: a sanity bound that catches a broken split (a
    // sorted-order list or random splits cost many times more).
    let mut rng = SplitMix64::new(9);
    let set = boxes(&mut rng, 20_000);
    let sah = BoxBvh::build(&set, params(Builder::BinnedSah, 4)).unwrap();
    let lbvh = BoxBvh::build(&set, params(Builder::Lbvh, 4)).unwrap();
    let ratio = lbvh.sah_cost() / sah.sah_cost();
    assert!((0.9..1.5).contains(&ratio), "LBVH/SAH cost {ratio}");
}

#[test]
fn bad_input_is_an_error() {
    let ok = Aabb3::new(Vec3::ZERO, Vec3::ONE);
    let nan = Aabb3 {
        min: Vec3::new(f32::NAN, 0.0, 0.0),
        max: Vec3::ONE,
    };
    let inverted = Aabb3 {
        min: Vec3::ONE,
        max: Vec3::ZERO,
    };
    let inf = Aabb3 {
        min: Vec3::ZERO,
        max: Vec3::new(0.0, f32::INFINITY, 0.0),
    };
    for builder in [Builder::Lbvh, Builder::BinnedSah] {
        for (bad, at) in [(nan, 1), (inverted, 1), (inf, 1)] {
            let err = BoxBvh::build(&[ok, bad], params(builder, 4)).unwrap_err();
            assert_eq!(err, BvhError::BadBox(at));
        }
        assert!(BoxBvh::build(&[ok], params(builder, 0)).is_err());
        let empty = BoxBvh::build(&[], params(builder, 4)).unwrap();
        empty.validate().unwrap();
        let ray = Ray::new(Vec3::ZERO, Vec3::X).unwrap();
        assert_eq!(empty.closest_box(&ray).unwrap(), None);
        // A failed rebuild leaves an empty, valid tree.
        let mut bvh = BoxBvh::build(&[ok, ok], params(builder, 4)).unwrap();
        assert!(bvh.rebuild(&[nan]).is_err());
        bvh.validate().unwrap();
        assert!(bvh.is_empty());
        let zero = Ray {
            origin: Vec3::ZERO,
            dir: Vec3::ZERO,
            t_min: 0.0,
            t_max: 1.0,
        };
        assert!(bvh.closest_box(&zero).is_err());
        assert_eq!(ray_box_entry(&zero, &ok), None);
    }
}
