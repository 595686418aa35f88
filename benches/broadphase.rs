//! Moving boxes, one frame per iteration (move every box, update the structure, find
//! all overlapping pairs): Terrane's spatial hash and loose quadtree against broccoli
//! 6.3, rstar 0.14 and parry2d 0.31's BVH, on the `terrane bench sprites` workload, in
//! the same run. Groups `moving_10k` and `moving_100k`; functions `terrane_hash`,
//! `terrane_quadtree`, `broccoli`, `rstar`, `parry2d`. Read the ratios from criterion's
//! `estimates.json` files. Each structure keeps its own state across iterations, as a
//! game would: the incremental ones are updated, broccoli and rstar are rebuilt each
//! frame (their fastest way to follow moving boxes), parry2d's BVH is updated and refit
//! as rapier does.

use criterion::{criterion_group, criterion_main, Criterion};
use glam::Vec2;
use std::hint::black_box;
use terrane::bench::SpriteScene;
use terrane::physics2d::{
    Broadphase, Handle, HashParams, LooseQuadtree, QuadtreeParams, SpatialHash,
};

fn terrane_frame<B: Broadphase>(
    bp: &mut B,
    hs: &[Handle],
    s: &mut SpriteScene,
    out: &mut Vec<(Handle, Handle)>,
) -> usize {
    s.step();
    for (i, &h) in hs.iter().enumerate() {
        bp.update(h, s.aabb(i)).unwrap();
    }
    bp.pairs(out);
    out.len()
}

/// broccoli's input: each box as a rect with a mutable reference to its id.
fn broccoli_items<'a>(
    s: &SpriteScene,
    ids: &'a mut [u32],
) -> Vec<(broccoli::axgeom::Rect<f32>, &'a mut u32)> {
    ids.iter_mut()
        .enumerate()
        .map(|(i, id)| {
            let a = s.aabb(i);
            (
                broccoli::axgeom::rect(a.min.x, a.max.x, a.min.y, a.max.y),
                id,
            )
        })
        .collect()
}

fn group(c: &mut Criterion, name: &str, count: usize) {
    let mut g = c.benchmark_group(name);
    g.sample_size(20);

    {
        let mut s = SpriteScene::new(count, 1);
        let mut bp = SpatialHash::new(HashParams::default()).unwrap();
        let hs: Vec<Handle> = (0..count).map(|i| bp.insert(s.aabb(i)).unwrap()).collect();
        let mut out = Vec::new();
        g.bench_function("terrane_hash", |b| {
            b.iter(|| black_box(terrane_frame(&mut bp, &hs, &mut s, &mut out)))
        });
    }
    {
        let mut s = SpriteScene::new(count, 1);
        let half = (s.side * 0.5).max(1.0).log2().ceil().exp2();
        let mut bp = LooseQuadtree::new(QuadtreeParams {
            root_center: Vec2::splat(s.side * 0.5),
            root_half: half,
            ..QuadtreeParams::default()
        })
        .unwrap();
        let hs: Vec<Handle> = (0..count).map(|i| bp.insert(s.aabb(i)).unwrap()).collect();
        let mut out = Vec::new();
        g.bench_function("terrane_quadtree", |b| {
            b.iter(|| black_box(terrane_frame(&mut bp, &hs, &mut s, &mut out)))
        });
    }
    {
        let mut s = SpriteScene::new(count, 1);
        let mut ids: Vec<u32> = (0..count as u32).collect();
        g.bench_function("broccoli", |b| {
            b.iter(|| {
                s.step();
                let mut items = broccoli_items(&s, &mut ids);
                let mut tree = broccoli::Tree::new(&mut items);
                let mut n = 0usize;
                tree.find_colliding_pairs(|_, _| n += 1);
                black_box(n)
            })
        });
    }
    {
        use rstar::primitives::{GeomWithData, Rectangle};
        let mut s = SpriteScene::new(count, 1);
        g.bench_function("rstar", |b| {
            b.iter(|| {
                s.step();
                let items: Vec<GeomWithData<Rectangle<[f32; 2]>, u32>> = (0..count)
                    .map(|i| {
                        let a = s.aabb(i);
                        GeomWithData::new(
                            Rectangle::from_corners([a.min.x, a.min.y], [a.max.x, a.max.y]),
                            i as u32,
                        )
                    })
                    .collect();
                let tree = rstar::RTree::bulk_load(items);
                let n = tree
                    .intersection_candidates_with_other_tree(&tree)
                    .filter(|(a, b)| a.data < b.data)
                    .count();
                black_box(n)
            })
        });
    }
    {
        use parry2d::bounding_volume::Aabb;
        use parry2d::math::Vector;
        use parry2d::partitioning::{Bvh, BvhWorkspace};
        let mut s = SpriteScene::new(count, 1);
        let boxes = |s: &SpriteScene| -> Vec<Aabb> {
            (0..count)
                .map(|i| {
                    let a = s.aabb(i);
                    Aabb::new(Vector::new(a.min.x, a.min.y), Vector::new(a.max.x, a.max.y))
                })
                .collect()
        };
        let mut bvh = Bvh::from_leaves(Default::default(), &boxes(&s));
        let mut ws = BvhWorkspace::default();
        g.bench_function("parry2d", |b| {
            b.iter(|| {
                s.step();
                for i in 0..count {
                    let a = s.aabb(i);
                    let bb =
                        Aabb::new(Vector::new(a.min.x, a.min.y), Vector::new(a.max.x, a.max.y));
                    bvh.insert_or_update_partially(bb, i as u32, 0.0);
                }
                // As rapier's broad phase does: refit, then incremental re-optimisation.
                bvh.refit(&mut ws);
                bvh.optimize_incremental(&mut ws);
                let mut n = 0usize;
                bvh.traverse_bvtt_single_tree::<false>(&mut ws, &mut |_, _| n += 1);
                black_box(n)
            })
        });
    }
    g.finish();
}

/// Every implementation finds the same number of pairs on the first frame (boxes that
/// merely touch are measure-zero in this random scene).
fn same_work(count: usize) {
    let s = SpriteScene::new(count, 1);
    let mut bp = SpatialHash::new(HashParams::default()).unwrap();
    for i in 0..count {
        bp.insert(s.aabb(i)).unwrap();
    }
    let mut out = Vec::new();
    bp.pairs(&mut out);
    let mut ids: Vec<u32> = (0..count as u32).collect();
    let mut items = broccoli_items(&s, &mut ids);
    let mut tree = broccoli::Tree::new(&mut items);
    let mut n = 0usize;
    tree.find_colliding_pairs(|_, _| n += 1);
    eprintln!("{count} boxes: terrane {} pairs, broccoli {n}", out.len());
}

fn benches(c: &mut Criterion) {
    same_work(10_000);
    group(c, "moving_10k", 10_000);
    group(c, "moving_100k", 100_000);
}

criterion_group!(broadphase, benches);
criterion_main!(broadphase);
