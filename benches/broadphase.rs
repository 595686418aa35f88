//! Moving boxes, one frame per iteration (move every box, update the structure, find
//! all overlapping pairs): Terrane's spatial hash and loose quadtree against broccoli
//! 6.3, rstar 0.14 and parry2d 0.31's BVH, on the `terrane bench sprites` workload, in
//! the same run. Groups `moving_10k` and `moving_100k`; functions `terrane_hash`,
//! `terrane_quadtree`, `broccoli`, `rstar`, `parry2d`. Read the ratios from criterion's
//! `estimates.json` files; `terrane bench sprites --peers` gives them from interleaved
//! rounds. The adapters are `terrane::bench::peers` (each one's doc says how its crate
//! follows moving boxes: the incremental ones are updated, broccoli and rstar rebuilt
//! each frame, parry2d's BVH updated and refit as rapier does). All run on one thread.
//!
//! Before timing, every structure's pair count is asserted equal to the spatial hash's
//! on each of the first 10 frames.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use terrane::bench::peers::{Broccoli, Parry2d, Rstar, TerraneBroadphase};
use terrane::bench::SpriteScene;

/// A contender that keeps its own state and its own copy of the scene.
type Frame = Box<dyn FnMut() -> u64>;

fn contenders(count: usize) -> Vec<(&'static str, Frame)> {
    let scene = SpriteScene::new(count, 1);
    let with = |mut f: Box<dyn FnMut(&SpriteScene) -> u64>| -> Frame {
        let mut s = scene.clone();
        Box::new(move || {
            s.step();
            f(&s)
        })
    };
    let mut hash = TerraneBroadphase::hash(&scene);
    let mut quad = TerraneBroadphase::quadtree(&scene);
    let mut broccoli = Broccoli::new(count);
    let mut rstar = Rstar;
    let mut parry = Parry2d::new(&scene);
    vec![
        ("terrane_hash", with(Box::new(move |s| hash.frame(s)))),
        ("terrane_quadtree", with(Box::new(move |s| quad.frame(s)))),
        ("broccoli", with(Box::new(move |s| broccoli.frame(s)))),
        ("rstar", with(Box::new(move |s| rstar.frame(s)))),
        ("parry2d", with(Box::new(move |s| parry.frame(s)))),
    ]
}

/// Every structure finds the spatial hash's pair count on each of the first 10 frames.
fn same_work(count: usize) {
    let mut cs = contenders(count);
    for frame in 1..=10 {
        let want = (cs[0].1)();
        for (name, f) in &mut cs[1..] {
            let got = f();
            assert_eq!(got, want, "{name}: pairs on frame {frame} of {count} boxes");
        }
    }
}

fn group(c: &mut Criterion, name: &str, count: usize) {
    let mut g = c.benchmark_group(name);
    g.sample_size(20);
    for (f_name, mut f) in contenders(count) {
        g.bench_function(f_name, |b| b.iter(|| black_box(f())));
    }
    g.finish();
}

fn benches(c: &mut Criterion) {
    same_work(10_000);
    same_work(100_000);
    group(c, "moving_10k", 10_000);
    group(c, "moving_100k", 100_000);
}

criterion_group!(broadphase, benches);
criterion_main!(broadphase);
