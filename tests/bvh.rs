//! BLAS against brute force: every closest hit equals the brute-force closest hit over
//! all triangles, for random soups, flat grids, degenerate input and after refits.

use glam::{DVec3, Vec3};
use terrane::math::Ray;
use terrane::rng::SplitMix64;
use terrane::spatial::bvh::{Blas, BuildParams, Builder, BvhError, BvhNode};
use terrane::spatial::triangle::WatertightRay;

fn v3(rng: &mut SplitMix64, lo: f32, hi: f32) -> Vec3 {
    Vec3::new(
        rng.range_f32(lo, hi),
        rng.range_f32(lo, hi),
        rng.range_f32(lo, hi),
    )
}

fn soup(rng: &mut SplitMix64, n: usize) -> Vec<[Vec3; 3]> {
    (0..n)
        .map(|_| {
            let c = v3(rng, -50.0, 50.0);
            let s = rng.range_f32(0.1, 8.0);
            [c + v3(rng, -s, s), c + v3(rng, -s, s), c + v3(rng, -s, s)]
        })
        .collect()
}

/// Brute force with the same triangle test: smallest t, ties to the lower index.
fn brute(tris: &[[Vec3; 3]], ray: &Ray) -> Option<(f32, u32)> {
    let wr = WatertightRay::new(ray);
    let mut best: Option<(f32, u32)> = None;
    for (i, t) in tris.iter().enumerate() {
        if let Some(h) = wr.intersect(t[0], t[1], t[2], ray.t_min, ray.t_max) {
            if best.is_none_or(|(bt, _)| h.t < bt) {
                best = Some((h.t, i as u32));
            }
        }
    }
    best
}

fn random_ray(rng: &mut SplitMix64, tris: &[[Vec3; 3]]) -> Ray {
    let o = v3(rng, -80.0, 80.0);
    // Half of the rays aim at a triangle's centroid, so soups get hit often.
    let target = if !tris.is_empty() && rng.range_u32(0, 1) == 0 {
        let t = tris[rng.range_u32(0, tris.len() as u32 - 1) as usize];
        (t[0] + t[1] + t[2]) / 3.0
    } else {
        v3(rng, -40.0, 40.0)
    };
    let mut d = target - o;
    if rng.range_u32(0, 4) == 0 {
        // Axis-parallel rays (zero direction components).
        let axis = rng.range_u32(0, 2) as usize;
        let mut a = Vec3::ZERO;
        a[axis] = if d[axis] >= 0.0 { 1.0 } else { -1.0 };
        d = a;
    }
    let t_max = if rng.range_u32(0, 3) == 0 {
        rng.range_f32(1.0, 200.0)
    } else {
        f32::INFINITY
    };
    Ray::with_interval(o, d, 0.0, t_max).unwrap()
}

fn check_all(blas: &Blas, tris: &[[Vec3; 3]], rng: &mut SplitMix64, rays: usize) -> usize {
    blas.validate().unwrap();
    let mut hits = 0;
    for _ in 0..rays {
        let ray = random_ray(rng, tris);
        let want = brute(tris, &ray);
        let a = blas.closest_hit(&ray).unwrap().map(|h| (h.t, h.triangle));
        let b = blas
            .closest_hit_stack(&ray)
            .unwrap()
            .map(|h| (h.t, h.triangle));
        assert_eq!(a, want, "stackless vs brute force for {ray:?}");
        assert_eq!(b, want, "stack vs brute force for {ray:?}");
        let w = blas
            .closest_hit_wide(&ray)
            .unwrap()
            .map(|h| (h.t, h.triangle));
        assert_eq!(w, want, "wide vs brute force for {ray:?}");
        assert_eq!(blas.any_hit(&ray).unwrap(), want.is_some());
        hits += want.is_some() as usize;
    }
    hits
}

#[test]
fn node_is_32_bytes() {
    assert_eq!(std::mem::size_of::<BvhNode>(), 32);
}

#[test]
fn random_soups_match_brute_force() {
    let mut rng = SplitMix64::new(1);
    let mut total_hits = 0;
    for n in [0, 1, 2, 3, 7, 64, 500, 3000] {
        for params in [
            BuildParams::default(),
            BuildParams {
                bins: 2,
                max_leaf: 1,
                ..Default::default()
            },
            BuildParams {
                bins: 64,
                max_leaf: 255,
                ..Default::default()
            },
            // The linear builder: same nodes, same traversals, same answers.
            BuildParams {
                builder: Builder::Lbvh,
                ..Default::default()
            },
            BuildParams {
                builder: Builder::Lbvh,
                max_leaf: 1,
                ..Default::default()
            },
        ] {
            let tris = soup(&mut rng, n);
            let blas = Blas::build(&tris, params).unwrap();
            assert_eq!(blas.triangle_count(), n);
            total_hits += check_all(&blas, &tris, &mut rng, 150);
        }
    }
    assert!(
        total_hits > 1500,
        "too few hits to mean anything: {total_hits}"
    );
}

#[test]
fn refit_keeps_results_exact() {
    let mut rng = SplitMix64::new(2);
    let mut tris = soup(&mut rng, 800);
    let mut blas = Blas::build(&tris, BuildParams::default()).unwrap();
    let c0 = blas.sah_cost();
    assert_eq!(c0, blas.built_sah_cost());
    for step in 0..5 {
        for t in tris.iter_mut() {
            let d = v3(&mut rng, -3.0, 3.0) * (step + 1) as f32;
            for v in t.iter_mut() {
                *v += d + v3(&mut rng, -0.5, 0.5);
            }
        }
        blas.refit(&tris).unwrap();
        check_all(&blas, &tris, &mut rng, 200);
    }
    assert!(
        blas.sah_cost() > c0,
        "random motion should degrade the tree"
    );
    assert!(blas.refit(&tris[..10]).is_err());
    let mut bad = tris.clone();
    bad[3][1].x = f32::NAN;
    assert_eq!(blas.refit(&bad), Err(BvhError::NonFinite(3)));
}

/// A flat grid of `n × n` cells, two triangles each, split like terrain cells.
fn grid(n: u32, y: impl Fn(u32, u32) -> f32) -> Vec<[Vec3; 3]> {
    let p = |x: u32, z: u32| Vec3::new(x as f32, y(x, z), z as f32);
    let mut v = Vec::new();
    for z in 0..n {
        for x in 0..n {
            v.push([p(x, z), p(x + 1, z), p(x + 1, z + 1)]);
            v.push([p(x, z), p(x + 1, z + 1), p(x, z + 1)]);
        }
    }
    v
}

#[test]
fn flat_grid_is_watertight_at_edges_and_vertices() {
    let bumpy = |x: u32, z: u32| ((x * 7 + z * 3) % 5) as f32 * 0.3;
    for (tris, h) in [
        (grid(32, |_, _| 0.0), (|_, _| 0.0) as fn(u32, u32) -> f32),
        (grid(32, bumpy), bumpy as fn(u32, u32) -> f32),
    ] {
        let blas = Blas::build(&tris, BuildParams::default()).unwrap();
        blas.validate().unwrap();
        let mut rng = SplitMix64::new(3);
        let mut checked = 0;
        // Rays aimed at every vertex, edge midpoint and cell-diagonal midpoint (all on
        // shared edges): the surface point is the mean of the edge's end heights.
        for z2 in 1..64u32 {
            for x2 in 1..64u32 {
                let (x0, z0) = (x2 / 2, z2 / 2);
                let (x1, z1) = (x0 + x2 % 2, z0 + z2 % 2);
                let y = 0.5 * (h(x0, z0) + h(x1, z1));
                let target = Vec3::new(x2 as f32 * 0.5, y, z2 as f32 * 0.5);
                for dir in [
                    Vec3::NEG_Y,
                    Vec3::new(0.3, -1.0, 0.2),
                    Vec3::new(-1.0, -0.7, 0.0),
                ] {
                    let ray = Ray::new(target - dir * 10.0, dir).unwrap();
                    let hit = blas.closest_hit(&ray).unwrap();
                    let want = brute(&tris, &ray);
                    assert!(
                        want.is_some(),
                        "watertight test missed at {target} dir {dir}"
                    );
                    assert_eq!(hit.map(|h| (h.t, h.triangle)), want);
                    checked += 1;
                }
            }
        }
        // Grazing rays along grid lines, just above and exactly in the plane.
        for _ in 0..200 {
            let z = rng.range_u32(0, 32) as f32;
            let ray = Ray::new(Vec3::new(-5.0, 0.0, z), Vec3::X).unwrap();
            assert_eq!(
                blas.closest_hit(&ray).unwrap().map(|h| (h.t, h.triangle)),
                brute(&tris, &ray)
            );
        }
        assert!(checked > 10_000);
    }
}

#[test]
fn degenerate_and_bad_input() {
    // All triangles identical / zero-area / collinear: build, validate, no panic.
    let p = Vec3::new(1.0, 2.0, 3.0);
    for tris in [
        vec![[p, p, p]; 100],
        vec![[p, p + Vec3::X, p + 2.0 * Vec3::X]; 37],
        (0..300)
            .map(|i| {
                [
                    Vec3::splat(i as f32),
                    Vec3::splat(i as f32),
                    Vec3::splat(i as f32 + 1.0),
                ]
            })
            .collect(),
    ] {
        let blas = Blas::build(&tris, BuildParams::default()).unwrap();
        blas.validate().unwrap();
        let ray = Ray::new(Vec3::new(0.0, 10.0, 0.0), Vec3::new(0.1, -1.0, 0.3)).unwrap();
        assert_eq!(
            blas.closest_hit(&ray).unwrap().map(|h| (h.t, h.triangle)),
            brute(&tris, &ray)
        );
    }
    let mut tris = grid(4, |_, _| 0.0);
    tris[5][2].y = f32::INFINITY;
    assert_eq!(
        Blas::build(&tris, BuildParams::default()).unwrap_err(),
        BvhError::NonFinite(5)
    );
    for p in [
        BuildParams {
            bins: 1,
            ..Default::default()
        },
        BuildParams {
            max_leaf: 0,
            ..Default::default()
        },
        BuildParams {
            max_leaf: 256,
            ..Default::default()
        },
        BuildParams {
            intersect_cost: 0.0,
            ..Default::default()
        },
        BuildParams {
            traversal_cost: f32::NAN,
            ..Default::default()
        },
    ] {
        assert!(
            Blas::build(&grid(2, |_, _| 0.0), p).is_err(),
            "{p:?} accepted"
        );
    }
    // Bad rays are errors, not panics.
    for (o, d) in [
        (Vec3::ZERO, Vec3::ZERO),
        (Vec3::ZERO, Vec3::new(f32::NAN, 1.0, 0.0)),
        (Vec3::ZERO, Vec3::new(f32::INFINITY, 1.0, 0.0)),
        (Vec3::splat(f32::NAN), Vec3::Y),
    ] {
        assert!(Ray::new(o, d).is_err());
        let r = Ray {
            origin: o,
            dir: d,
            t_min: 0.0,
            t_max: 1.0,
        };
        let blas = Blas::build(&grid(2, |_, _| 0.0), BuildParams::default()).unwrap();
        assert!(
            blas.closest_hit(&r).is_err()
                && blas.closest_hit_stack(&r).is_err()
                && blas.any_hit(&r).is_err()
        );
    }
    assert!(Ray::with_interval(Vec3::ZERO, Vec3::Y, 2.0, 1.0).is_err());
    assert!(Ray::with_interval(Vec3::ZERO, Vec3::Y, -1.0, 1.0).is_err());
}

/// The watertight test agrees with an independent f64 Möller–Trumbore on clear hits.
#[test]
fn watertight_matches_f64_reference() {
    let mut rng = SplitMix64::new(4);
    let mut compared = 0;
    for _ in 0..20_000 {
        let t = [
            v3(&mut rng, -10.0, 10.0),
            v3(&mut rng, -10.0, 10.0),
            v3(&mut rng, -10.0, 10.0),
        ];
        let o = v3(&mut rng, -30.0, 30.0);
        let d = v3(&mut rng, -10.0, 10.0) - o;
        let Ok(ray) = Ray::new(o, d) else { continue };
        let ours = WatertightRay::new(&ray).intersect(t[0], t[1], t[2], 0.0, f32::INFINITY);
        // f64 Möller–Trumbore.
        let (p0, p1, p2) = (t[0].as_dvec3(), t[1].as_dvec3(), t[2].as_dvec3());
        let (od, dd) = (o.as_dvec3(), d.as_dvec3());
        let e1 = p1 - p0;
        let e2 = p2 - p0;
        let pv = dd.cross(e2);
        let det = e1.dot(pv);
        if det.abs() < 1e-9 {
            continue;
        }
        let tv: DVec3 = od - p0;
        let u = tv.dot(pv) / det;
        let qv = tv.cross(e1);
        let v = dd.dot(qv) / det;
        let tt = e2.dot(qv) / det;
        let margin = 1e-4;
        let clear_hit = u > margin && v > margin && u + v < 1.0 - margin && tt > margin;
        let clear_miss = u < -margin || v < -margin || u + v > 1.0 + margin || tt < -margin;
        if clear_hit {
            let h = ours.expect("reference hits clearly, watertight test missed");
            assert!(
                ((h.t as f64) - tt).abs() <= 1e-4 * tt.max(1.0),
                "t {} vs {tt}",
                h.t
            );
            assert!(((h.u as f64) - u).abs() < 1e-3 && ((h.v as f64) - v).abs() < 1e-3);
            compared += 1;
        } else if clear_miss {
            assert!(
                ours.is_none(),
                "reference misses clearly, watertight test hit"
            );
        }
    }
    assert!(compared > 500, "{compared}");
}

#[test]
fn very_deep_trees_stay_exact() {
    // Triangles at exponentially growing distances make binned SAH peel off one or two
    // at a time: a tree deeper than the traversal's fixed stacks.
    let tris: Vec<[Vec3; 3]> = (0..220)
        .map(|i| {
            let x = 1.45f32.powi(i);
            let s = x * 0.1;
            [
                Vec3::new(x, -s, -s),
                Vec3::new(x, s, -s),
                Vec3::new(x, 0.0, s),
            ]
        })
        .collect();
    let blas = Blas::build(&tris, BuildParams::default()).unwrap();
    assert!(blas.depth() > 64, "depth {}", blas.depth());
    let mut rng = SplitMix64::new(8);
    for i in 0..300 {
        // Rays along -X from beyond the farthest triangle hit every triangle's plane.
        let k = rng.range_u32(0, 219) as i32;
        let x = 1.45f32.powi(k);
        let o = Vec3::new(
            if i % 2 == 0 { 1e38 } else { x * 1.2 },
            rng.range_f32(-0.05, 0.05) * x,
            rng.range_f32(-0.05, 0.05) * x,
        );
        let ray = if i % 3 == 2 {
            // Through every box's corner region and no triangle: a full traversal.
            let d = Vec3::new(
                1.0,
                rng.range_f32(0.085, 0.095),
                rng.range_f32(0.085, 0.095),
            );
            Ray::new(Vec3::ZERO, d).unwrap()
        } else {
            Ray::new(o, Vec3::NEG_X).unwrap()
        };
        let want = brute(&tris, &ray);
        for got in [
            blas.closest_hit(&ray).unwrap(),
            blas.closest_hit_stack(&ray).unwrap(),
            blas.closest_hit_wide(&ray).unwrap(),
        ] {
            assert_eq!(got.map(|h| (h.t, h.triangle)), want, "{ray:?}");
        }
    }
    blas.validate().unwrap();
}

/// Independent overlap reference: clip the triangle by the box's six half-spaces
/// (Sutherland–Hodgman in f64); they overlap when something is left.
fn clip_overlaps(tri: [DVec3; 3], min: DVec3, max: DVec3) -> bool {
    let mut poly: Vec<DVec3> = tri.to_vec();
    for axis in 0..3 {
        for (bound, keep_below) in [(min[axis], false), (max[axis], true)] {
            let inside = |p: &DVec3| {
                if keep_below {
                    p[axis] <= bound
                } else {
                    p[axis] >= bound
                }
            };
            let mut out = Vec::new();
            for k in 0..poly.len() {
                let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
                match (inside(&a), inside(&b)) {
                    (true, true) => out.push(b),
                    (true, false) | (false, true) => {
                        let t = (bound - a[axis]) / (b[axis] - a[axis]);
                        let mut p = a + (b - a) * t;
                        p[axis] = bound;
                        out.push(p);
                        if inside(&b) {
                            out.push(b);
                        }
                    }
                    (false, false) => {}
                }
            }
            poly = out;
            if poly.is_empty() {
                return false;
            }
        }
    }
    true
}

#[test]
fn box_queries_match_brute_force() {
    use terrane::spatial::triangle_box::triangle_overlaps_box;
    let mut rng = SplitMix64::new(12);
    let mut agree = 0;
    // The SAT test against the clipping reference (random, so never exactly touching).
    for _ in 0..20_000 {
        let tri = [0; 3].map(|_| v3(&mut rng, -10.0, 10.0).as_dvec3());
        let c = v3(&mut rng, -10.0, 10.0).as_dvec3();
        let h = v3(&mut rng, 0.1, 6.0).as_dvec3();
        let (min, max) = (c - h, c + h);
        assert_eq!(
            triangle_overlaps_box(tri, min, max),
            clip_overlaps(tri, min, max),
            "{tri:?} {min} {max}"
        );
        agree += triangle_overlaps_box(tri, min, max) as usize;
    }
    assert!(agree > 2000, "{agree}");
    // The BVH query against testing every triangle.
    let tris = soup(&mut rng, 2000);
    let lbvh = Blas::build(
        &tris,
        BuildParams {
            builder: Builder::Lbvh,
            ..Default::default()
        },
    )
    .unwrap();
    lbvh.validate().unwrap();
    let blas = Blas::build(&tris, BuildParams::default()).unwrap();
    let mut found = 0;
    for _ in 0..300 {
        let c = v3(&mut rng, -60.0, 60.0);
        let h = v3(&mut rng, 0.0, 15.0);
        let (min, max) = (c - h, c + h);
        let want: Vec<u32> = (0..tris.len() as u32)
            .filter(|&i| {
                let t = tris[i as usize].map(|v| v.as_dvec3());
                triangle_overlaps_box(t, min.as_dvec3(), max.as_dvec3())
            })
            .collect();
        assert_eq!(blas.triangles_in_box(min, max), want);
        assert_eq!(lbvh.triangles_in_box(min, max), want);
        found += want.len();
    }
    assert!(found > 300, "{found}");
    assert!(blas.triangles_in_box(Vec3::ONE, Vec3::ZERO).is_empty());
    assert!(blas
        .triangles_in_box(Vec3::splat(f32::NAN), Vec3::ONE)
        .is_empty());
}

#[test]
fn partial_refit_equals_full_refit() {
    let mut rng = SplitMix64::new(13);
    let mut tris = soup(&mut rng, 600);
    let mut a = Blas::build(&tris, BuildParams::default()).unwrap();
    let mut b = a.clone();
    for _ in 0..20 {
        let mut changed = Vec::new();
        for _ in 0..rng.range_u32(1, 40) {
            let id = rng.range_u32(0, 599);
            let d = v3(&mut rng, -4.0, 4.0);
            let t = tris[id as usize].map(|v| v + d);
            tris[id as usize] = t;
            changed.push((id, t));
        }
        a.refit_some(&changed).unwrap();
        b.refit(&tris).unwrap();
        a.validate().unwrap();
        assert_eq!(a.nodes(), b.nodes());
        check_all(&a, &tris, &mut rng, 30);
    }
    let nodes = a.nodes().to_vec();
    assert!(a.refit_some(&[(600, tris[0])]).is_err());
    let mut bad = tris[1];
    bad[0].y = f32::INFINITY;
    assert!(a.refit_some(&[(0, tris[0]), (1, bad)]).is_err());
    assert_eq!(a.nodes(), &nodes[..], "a failed refit changes nothing");
}
