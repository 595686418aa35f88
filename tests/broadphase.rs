//! Both 2D broadphases against brute force on seeded random scenes: pairs after every
//! update frame equal the O(n²) set, region queries, ray casts and k-nearest equal
//! testing every box, and `validate` holds after every mutation.

use glam::Vec2;
use terrane::physics2d::{
    Aabb2, Broadphase, BroadphaseError, Handle, HashParams, LooseQuadtree, QuadtreeParams, Ray2,
    RayHit2, SpatialHash,
};
use terrane::rng::SplitMix64;

/// Live objects as the test tracks them.
struct Scene {
    objs: Vec<(Handle, Aabb2)>,
}

impl Scene {
    fn pairs(&self) -> Vec<(u32, u32)> {
        let mut v = Vec::new();
        for (i, (ha, a)) in self.objs.iter().enumerate() {
            for (hb, b) in &self.objs[i + 1..] {
                if a.overlaps(b) {
                    let (x, y) = (ha.index.min(hb.index), ha.index.max(hb.index));
                    v.push((x, y));
                }
            }
        }
        v.sort_unstable();
        v
    }
    fn query(&self, r: &Aabb2) -> Vec<Handle> {
        let mut v: Vec<Handle> = self
            .objs
            .iter()
            .filter(|(_, b)| b.overlaps(r))
            .map(|(h, _)| *h)
            .collect();
        v.sort_unstable_by_key(|h| h.index);
        v
    }
    fn ray(&self, ray: &Ray2) -> Vec<RayHit2> {
        let mut v: Vec<RayHit2> = self
            .objs
            .iter()
            .filter_map(|(h, b)| b.ray_entry(ray).map(|t| RayHit2 { handle: *h, t }))
            .collect();
        v.sort_unstable_by(|a, b| {
            a.t.total_cmp(&b.t)
                .then(a.handle.index.cmp(&b.handle.index))
        });
        v
    }
    fn nearest(&self, p: Vec2, k: usize) -> Vec<(Handle, f32)> {
        let mut v: Vec<(Handle, f32)> =
            self.objs.iter().map(|(h, b)| (*h, b.distance(p))).collect();
        v.sort_unstable_by(|a, b| a.1.total_cmp(&b.1).then(a.0.index.cmp(&b.0.index)));
        v.truncate(k);
        v
    }
}

/// A random box: mostly small, some large, some zero-size, some far away.
fn random_box(rng: &mut SplitMix64, world: f32, mixed: bool) -> Aabb2 {
    let r = rng.next_f64();
    let c = Vec2::new(rng.range_f32(0.0, world), rng.range_f32(0.0, world));
    let h = if !mixed {
        Vec2::new(rng.range_f32(0.5, 2.0), rng.range_f32(0.5, 2.0))
    } else if r < 0.1 {
        Vec2::ZERO
    } else if r < 0.15 {
        Vec2::new(rng.range_f32(20.0, 200.0), rng.range_f32(5.0, 80.0))
    } else {
        Vec2::new(rng.range_f32(0.05, 3.0), rng.range_f32(0.05, 3.0))
    };
    Aabb2::from_center(c, h)
}

fn sorted_pairs(bp: &mut impl Broadphase) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    bp.pairs(&mut out);
    let mut v: Vec<(u32, u32)> = out
        .iter()
        .map(|(a, b)| {
            assert!(a.index < b.index, "pair not ordered");
            (a.index, b.index)
        })
        .collect();
    let n = v.len();
    v.sort_unstable();
    v.dedup();
    assert_eq!(v.len(), n, "a pair was reported twice");
    assert_eq!(bp.stats().pairs as usize, n);
    v
}

fn check_queries(bp: &impl Broadphase, scene: &Scene, rng: &mut SplitMix64, world: f32, cell: f32) {
    let mut out = Vec::new();
    for _ in 0..20 {
        let c = Vec2::new(
            rng.range_f32(-10.0, world + 10.0),
            rng.range_f32(-10.0, world + 10.0),
        );
        let h = Vec2::new(
            rng.range_f32(0.0, world * 0.2),
            rng.range_f32(0.0, world * 0.2),
        );
        let r = Aabb2::from_center(c, h);
        bp.query(r, &mut out).unwrap();
        assert_eq!(out, scene.query(&r), "region {r:?}");
    }
    let mut hits = Vec::new();
    for i in 0..20 {
        let o = match i % 4 {
            // Exactly on a cell boundary (both axes).
            0 => Vec2::new(
                (rng.range_u32(0, 20) as f32) * cell,
                (rng.range_u32(0, 20) as f32) * cell,
            ),
            _ => Vec2::new(
                rng.range_f32(-20.0, world + 20.0),
                rng.range_f32(-20.0, world + 20.0),
            ),
        };
        let d = match i % 5 {
            0 => Vec2::new(1.0, 0.0),
            1 => Vec2::new(0.0, -1.0),
            2 => Vec2::new(1.0, 1.0),
            _ => Vec2::new(rng.range_f32(-1.0, 1.0), rng.range_f32(-1.0, 1.0)),
        };
        if d == Vec2::ZERO {
            continue;
        }
        let max_t = if i % 3 == 0 {
            f32::INFINITY
        } else {
            rng.range_f32(0.0, world)
        };
        let ray = Ray2 {
            origin: o,
            dir: d,
            max_t,
        };
        bp.raycast(&ray, &mut hits).unwrap();
        assert_eq!(hits, scene.ray(&ray), "ray {ray:?}");
    }
    let mut near = Vec::new();
    for k in [1usize, 3, 10] {
        let p = Vec2::new(
            rng.range_f32(-50.0, world + 50.0),
            rng.range_f32(-50.0, world + 50.0),
        );
        bp.nearest(p, k, &mut near).unwrap();
        assert_eq!(near, scene.nearest(p, k), "nearest {k} of {p}");
    }
}

fn exercise<B: Broadphase>(mut bp: B, seed: u64, n: usize, world: f32, mixed: bool, cell: f32) {
    let mut rng = SplitMix64::new(seed);
    let mut scene = Scene { objs: Vec::new() };
    for _ in 0..n {
        let b = random_box(&mut rng, world, mixed);
        let h = bp.insert(b).unwrap();
        scene.objs.push((h, b));
    }
    bp.validate().unwrap();
    let mut vel: Vec<Vec2> = (0..n)
        .map(|_| Vec2::new(rng.range_f32(-1.5, 1.5), rng.range_f32(-1.5, 1.5)))
        .collect();
    for frame in 0..25 {
        // Move everything; every few frames remove and add some, resize a few.
        for (i, (h, b)) in scene.objs.iter_mut().enumerate() {
            let v = vel[i % vel.len()];
            let mut nb = Aabb2::new(b.min + v, b.max + v);
            if rng.next_f64() < 0.05 {
                let c = nb.center();
                nb = Aabb2::from_center(c, nb.half_extents() * rng.range_f32(0.2, 3.0));
            }
            bp.update(*h, nb).unwrap();
            *b = nb;
        }
        if frame % 4 == 1 {
            for _ in 0..n / 10 {
                if scene.objs.is_empty() {
                    break;
                }
                let k = rng.range_u32(0, scene.objs.len() as u32 - 1) as usize;
                let (h, _) = scene.objs.swap_remove(k);
                bp.remove(h).unwrap();
                assert_eq!(bp.remove(h), Err(BroadphaseError::UnknownHandle));
                assert!(bp.get(h).is_none());
                assert!(bp.update(h, Aabb2::new(Vec2::ZERO, Vec2::ONE)).is_err());
            }
            for _ in 0..n / 10 {
                let b = random_box(&mut rng, world, mixed);
                let h = bp.insert(b).unwrap();
                scene.objs.push((h, b));
            }
            vel.push(Vec2::new(rng.range_f32(-1.0, 1.0), 0.0));
        }
        bp.validate()
            .unwrap_or_else(|e| panic!("frame {frame}: {e}"));
        assert_eq!(bp.len(), scene.objs.len());
        assert_eq!(sorted_pairs(&mut bp), scene.pairs(), "frame {frame}");
        if frame % 5 == 0 {
            check_queries(&bp, &scene, &mut rng, world, cell);
        }
    }
}

fn hash(cell: f32) -> SpatialHash {
    SpatialHash::new(HashParams {
        cell_size: cell,
        ..Default::default()
    })
    .unwrap()
}

#[test]
fn hash_matches_brute_force() {
    exercise(hash(4.0), 1, 400, 120.0, false, 4.0);
    exercise(hash(2.0), 2, 300, 60.0, true, 2.0);
    // Cells much smaller than the boxes (oversize list in use) and much larger.
    exercise(hash(0.3), 3, 150, 40.0, true, 0.3);
    exercise(hash(50.0), 4, 200, 100.0, true, 50.0);
    exercise(hash(4.0), 10, 2500, 150.0, false, 4.0);
    // The default cell and a larger one at the benchmark's density: cells of one to
    // four blocks (the fixed-array path) and longer chains.
    exercise(
        SpatialHash::new(HashParams::default()).unwrap(),
        11,
        2500,
        150.0,
        false,
        10.0,
    );
    exercise(hash(16.0), 12, 2500, 150.0, false, 16.0);
}

#[test]
fn quadtree_matches_brute_force() {
    exercise(
        LooseQuadtree::new(QuadtreeParams::default()).unwrap(),
        5,
        400,
        120.0,
        false,
        4.0,
    );
    exercise(
        LooseQuadtree::new(QuadtreeParams::default()).unwrap(),
        6,
        300,
        60.0,
        true,
        1.0,
    );
    // A small root that must grow, a loose factor of 1.5, tiny nodes.
    let p = QuadtreeParams {
        loose: 1.5,
        min_half: 0.1,
        root_center: Vec2::new(-3.0, 7.0),
        root_half: 2.0,
    };
    exercise(LooseQuadtree::new(p).unwrap(), 7, 300, 200.0, true, 1.0);
    exercise(
        LooseQuadtree::new(QuadtreeParams::default()).unwrap(),
        11,
        2500,
        150.0,
        false,
        4.0,
    );
}

/// Objects far outside any world, huge and zero-size objects, many at one point.
fn extremes<B: Broadphase>(mut bp: B) {
    let mut scene = Scene { objs: Vec::new() };
    let mut add = |bp: &mut B, b: Aabb2| {
        let h = bp.insert(b).unwrap();
        scene.objs.push((h, b));
    };
    for i in 0..50 {
        add(&mut bp, Aabb2::from_center(Vec2::splat(5.0), Vec2::ZERO));
        add(
            &mut bp,
            Aabb2::from_center(Vec2::new(i as f32, 0.0), Vec2::splat(0.5)),
        );
    }
    add(&mut bp, Aabb2::new(Vec2::splat(-1e6), Vec2::splat(1e6)));
    add(
        &mut bp,
        Aabb2::from_center(Vec2::new(3e30, -2e30), Vec2::splat(1.0)),
    );
    add(
        &mut bp,
        Aabb2::from_center(Vec2::new(3e30, -2e30), Vec2::splat(1e25)),
    );
    add(&mut bp, Aabb2::new(Vec2::splat(-3e38), Vec2::splat(3e38)));
    add(
        &mut bp,
        Aabb2::from_center(Vec2::new(-1e9, 1e9), Vec2::ZERO),
    );
    bp.validate().unwrap();
    assert_eq!(sorted_pairs(&mut bp), scene.pairs());
    let mut rng = SplitMix64::new(8);
    check_queries(&bp, &scene, &mut rng, 60.0, 1.0);
    let mut hits = Vec::new();
    let far = Ray2 {
        origin: Vec2::new(-1e30, -2e30),
        dir: Vec2::new(1.0, 0.0),
        max_t: f32::INFINITY,
    };
    bp.raycast(&far, &mut hits).unwrap();
    assert_eq!(hits, scene.ray(&far));
    // Bad input is refused.
    assert_eq!(
        bp.insert(Aabb2::new(Vec2::new(f32::NAN, 0.0), Vec2::ONE)),
        Err(BroadphaseError::NonFinite)
    );
    assert_eq!(
        bp.insert(Aabb2::new(Vec2::ZERO, Vec2::splat(f32::INFINITY))),
        Err(BroadphaseError::NonFinite)
    );
    assert_eq!(
        bp.insert(Aabb2::new(Vec2::ONE, Vec2::ZERO)),
        Err(BroadphaseError::Inverted)
    );
    let h = scene.objs[0].0;
    assert!(bp
        .update(h, Aabb2::new(Vec2::ZERO, Vec2::splat(f32::NAN)))
        .is_err());
    for ray in [
        Ray2 {
            origin: Vec2::ZERO,
            dir: Vec2::ZERO,
            max_t: 1.0,
        },
        Ray2 {
            origin: Vec2::splat(f32::NAN),
            dir: Vec2::X,
            max_t: 1.0,
        },
        Ray2 {
            origin: Vec2::ZERO,
            dir: Vec2::X,
            max_t: f32::NAN,
        },
        Ray2 {
            origin: Vec2::ZERO,
            dir: Vec2::X,
            max_t: -1.0,
        },
    ] {
        assert_eq!(bp.raycast(&ray, &mut hits), Err(BroadphaseError::BadRay));
    }
    let mut out = Vec::new();
    assert!(bp
        .query(Aabb2::new(Vec2::ONE, Vec2::ZERO), &mut out)
        .is_err());
    let mut near = Vec::new();
    assert!(bp.nearest(Vec2::splat(f32::NAN), 3, &mut near).is_err());
    bp.validate().unwrap();
}

#[test]
fn extremes_work() {
    extremes(hash(1.0));
    extremes(LooseQuadtree::new(QuadtreeParams::default()).unwrap());
}

#[test]
fn empty_and_params() {
    let mut h = hash(1.0);
    let mut out = Vec::new();
    h.pairs(&mut out);
    assert!(out.is_empty());
    let mut hits = Vec::new();
    h.raycast(
        &Ray2 {
            origin: Vec2::ZERO,
            dir: Vec2::X,
            max_t: f32::INFINITY,
        },
        &mut hits,
    )
    .unwrap();
    assert!(hits.is_empty());
    let mut near = Vec::new();
    h.nearest(Vec2::ZERO, 5, &mut near).unwrap();
    assert!(near.is_empty());
    h.validate().unwrap();
    assert!(SpatialHash::new(HashParams {
        cell_size: 0.0,
        ..Default::default()
    })
    .is_err());
    assert!(SpatialHash::new(HashParams {
        cell_size: f32::NAN,
        ..Default::default()
    })
    .is_err());
    assert!(LooseQuadtree::new(QuadtreeParams {
        loose: 1.0,
        ..Default::default()
    })
    .is_err());
    assert!(LooseQuadtree::new(QuadtreeParams {
        min_half: 0.0,
        ..Default::default()
    })
    .is_err());
    let q = LooseQuadtree::new(QuadtreeParams::default()).unwrap();
    q.validate().unwrap();
    assert_eq!(q.stats().objects, 0);
}

/// The same operations give the same pair order, run after run.
#[test]
fn pair_order_is_deterministic() {
    let run = || {
        let mut bp = hash(4.0);
        let mut rng = SplitMix64::new(9);
        let hs: Vec<Handle> = (0..500)
            .map(|_| bp.insert(random_box(&mut rng, 80.0, false)).unwrap())
            .collect();
        for h in &hs {
            let b = bp.get(*h).unwrap();
            bp.update(*h, Aabb2::new(b.min + Vec2::X, b.max + Vec2::X))
                .unwrap();
        }
        let mut out = Vec::new();
        bp.pairs(&mut out);
        out
    };
    assert_eq!(run(), run());
}

#[test]
fn broadphase_pictures_draw() {
    use terrane::debug::draw_broadphase_map;
    let mut rng = SplitMix64::new(12);
    let boxes: Vec<Aabb2> = (0..200).map(|_| random_box(&mut rng, 50.0, true)).collect();
    let view = Aabb2::new(Vec2::ZERO, Vec2::splat(50.0));
    let mut h = hash(2.0);
    let mut q = LooseQuadtree::new(QuadtreeParams::default()).unwrap();
    for b in &boxes {
        h.insert(*b).unwrap();
        q.insert(*b).unwrap();
    }
    for bp in [&h as &dyn Broadphase, &q as &dyn Broadphase] {
        let mut regions = 0;
        bp.for_each_region(&mut |_, n| regions += (n > 0) as u32);
        assert!(regions > 0);
        let pm = draw_broadphase_map(bp, &boxes, view, 128).unwrap();
        assert_eq!((pm.width(), pm.height()), (128, 128));
        // Some pixels carry the box colour.
        assert!(pm.pixels().iter().any(|p| p.red() > 150 && p.blue() < 120));
        assert!(draw_broadphase_map(bp, &boxes, view, 8).is_err());
    }
    assert_eq!(h.stats().cells as usize, {
        let mut n = 0;
        h.for_each_region(&mut |_, _| n += 1);
        n
    });
}
