//! Props' structures against their peers and brute force, in the same run:
//!
//! * `knn_1m`: k-nearest (k = 1 and 8) on 10⁶ uniform 3D points, 10⁵ queries per
//!   iteration, one thread: Terrane's k-d tree against kiddo's `ImmutableKdTree`
//!   (adapters in `terrane::bench::peers`, shared with `terrane bench props --peers`).
//! * `lbvh_1m`: building a BVH over 10⁶ boxes (a herd of animals on a 4 km square), one
//!   thread: Terrane's LBVH rebuilt in place, its binned-SAH builder, obvhs 0.4's
//!   `build_bvh2` with `fastest_build` (in a one-thread pool).
//! * `cull_1m`: culling 10⁶ props (the default types scaled up on a 4097² terrain) along
//!   60 frames of the `bench lod` flight: the octree against testing every instance.
//!
//! `TERRANE_BENCH_POINTS` and `TERRANE_BENCH_SIZE` shrink the workload (CI's one pass
//! in test mode: the checks run, nothing is timed). Before timing, every contender's
//! answers are asserted equal to Terrane's.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::{UVec2, Vec2, Vec3};
use std::hint::black_box;
use std::num::NonZero;
use terrane::bench::peers::{hit_tolerance, obvhs_aabbs, Kiddo, ObvhsBoxes};
use terrane::bench::{flight_views, flyover_path, props_field};
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::math::Ray;
use terrane::props::{Herd, PropDrawList};
use terrane::rng::SplitMix64;
use terrane::spatial::bvh::{BoxBvh, BuildParams, Builder};
use terrane::spatial::{KdParams, KdTree, Neighbour};
use terrane::terrain::Terrain;

fn env(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Points, boxes and props: 10⁶ unless `TERRANE_BENCH_POINTS` says otherwise.
fn points() -> usize {
    env("TERRANE_BENCH_POINTS", 1_000_000)
}

fn one_thread() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
}

fn knn(c: &mut Criterion) {
    let n = points();
    let mut rng = SplitMix64::new(1);
    let mut v = || {
        Vec3::new(
            rng.range_f32(0.0, 1000.0),
            rng.range_f32(0.0, 1000.0),
            rng.range_f32(0.0, 1000.0),
        )
    };
    let pts: Vec<Vec3> = (0..n).map(|_| v()).collect();
    let queries: Vec<Vec3> = (0..(n / 10).max(1)).map(|_| v()).collect();
    let ours = KdTree::build(&pts, KdParams::default()).unwrap();
    let theirs = Kiddo::build(&pts).unwrap();
    let k8 = NonZero::new(8).unwrap();
    let mut out: Vec<Neighbour> = Vec::new();
    for q in &queries {
        ours.nearest(*q, 1, &mut out).unwrap();
        assert_eq!(out[0].dist_sq, theirs.nearest_one(*q).0, "k = 1 at {q}");
        ours.nearest(*q, 8, &mut out).unwrap();
        let mine: Vec<f32> = out.iter().map(|n| n.dist_sq).collect();
        assert_eq!(mine, theirs.nearest_n(*q, k8), "k = 8 at {q}");
    }
    let one = one_thread();
    let mut g = c.benchmark_group("knn_1m");
    g.sample_size(10);
    g.throughput(Throughput::Elements(queries.len() as u64));
    for k in [1usize, 8] {
        g.bench_function(format!("terrane_kdtree_k{k}"), |b| {
            b.iter(|| {
                one.install(|| {
                    let mut s = 0usize;
                    for q in &queries {
                        let _ = ours.nearest(*q, k, &mut out);
                        s += out.len();
                    }
                    black_box(s)
                })
            })
        });
        g.bench_function(format!("kiddo_k{k}"), |b| {
            b.iter(|| {
                one.install(|| {
                    let mut s = 0usize;
                    for q in &queries {
                        s += if k == 1 {
                            theirs.nearest_one(*q).1 as usize
                        } else {
                            theirs.nearest_n(*q, k8).len()
                        };
                    }
                    black_box(s)
                })
            })
        });
    }
    g.finish();
}

fn lbvh(c: &mut Criterion) {
    let n = points();
    let ground = |x: f32, z: f32| (x * 0.01).sin() * 30.0 + (z * 0.013).cos() * 20.0;
    let herd = Herd::new(n, Vec2::splat(4096.0), 3, ground).unwrap();
    let boxes = herd.boxes().to_vec();
    let aabbs = obvhs_aabbs(&boxes);
    let p = |builder| BuildParams {
        builder,
        max_leaf: 4,
        ..Default::default()
    };
    let mut lbvh = BoxBvh::build(&boxes, p(Builder::Lbvh)).unwrap();
    let mut binned = BoxBvh::build(&boxes, p(Builder::BinnedSah)).unwrap();
    lbvh.validate().unwrap();
    binned.validate().unwrap();
    let one = one_thread();
    let ob = one.install(|| ObvhsBoxes::build_fastest(&aabbs));
    assert_eq!(ob.primitive_count(), n);
    // The same closest boxes from the three trees, on rays down onto the herd (obvhs's
    // slab test may let a ray through a touching edge: `hit_tolerance`).
    let mut rng = SplitMix64::new(4);
    let rays = 2000;
    let mut differ = 0;
    for _ in 0..rays {
        let from = Vec3::new(
            rng.range_f32(0.0, 4096.0),
            400.0,
            rng.range_f32(0.0, 4096.0),
        );
        let to = Vec3::new(
            rng.range_f32(0.0, 4096.0),
            -60.0,
            rng.range_f32(0.0, 4096.0),
        );
        let ray = Ray::new(from, to - from).unwrap();
        let a = lbvh.closest_box(&ray).unwrap().map(|h| h.t);
        assert_eq!(a, binned.closest_box(&ray).unwrap().map(|h| h.t), "{ray:?}");
        differ += (a != ob.closest(&ray, &boxes)) as u64;
    }
    assert!(
        differ <= hit_tolerance(rays),
        "obvhs differs on {differ} of {rays} rays"
    );
    let mut g = c.benchmark_group("lbvh_1m");
    g.sample_size(10);
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("terrane_lbvh", |b| {
        b.iter(|| lbvh.rebuild(black_box(&boxes)).unwrap())
    });
    g.bench_function("terrane_binned_sah", |b| {
        b.iter(|| binned.rebuild(black_box(&boxes)).unwrap())
    });
    g.bench_function("obvhs_fastest_build", |b| {
        b.iter(|| one.install(|| black_box(ObvhsBoxes::build_fastest(&aabbs))))
    });
    g.finish();
}

fn cull(c: &mut Criterion) {
    let size = env("TERRANE_BENCH_SIZE", 4097) as u32;
    let hf = Heightfield::generate(&GenerateParams {
        amplitude: 600.0,
        feature_size: 2048.0,
        ..GenerateParams::new(size, size, 1)
    })
    .unwrap();
    let mut terrain = Terrain::new(hf.clone(), 32).unwrap();
    let (field, _, _) = props_field(&mut terrain, points(), 1).unwrap();
    let cams = flyover_path(
        &hf,
        60,
        UVec2::new(1920, 1080),
        60f32.to_radians(),
        40_000.0,
        1,
    );
    let views = flight_views(&hf, &cams);
    let (mut a, mut b) = (PropDrawList::default(), PropDrawList::default());
    for (f, eye) in &views {
        field.cull(f, *eye, &mut a);
        field.cull_brute_force(f, *eye, &mut b);
        assert!(
            a.lists == b.lists,
            "the octree's lists differ from the brute force's"
        );
    }
    let mut g = c.benchmark_group("cull_1m");
    g.sample_size(10);
    g.throughput(Throughput::Elements(views.len() as u64));
    g.bench_function("terrane_octree", |bn| {
        bn.iter(|| {
            for (f, eye) in &views {
                field.cull(f, *eye, &mut a);
            }
            black_box(a.len())
        })
    });
    g.bench_function("brute_force", |bn| {
        bn.iter(|| {
            for (f, eye) in &views {
                field.cull_brute_force(f, *eye, &mut b);
            }
            black_box(b.len())
        })
    });
    g.finish();
}

criterion_group!(benches, knn, lbvh, cull);
criterion_main!(benches);
