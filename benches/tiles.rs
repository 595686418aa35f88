//! Criterion benches for tile maps on the `terrane bench tiles` map (4096² tiles of
//! 16 px, 3 layers): one frame's visible-chunk selection and its whole draw list
//! (selection + instance building) for a 1920×1080 view at zoom 1 and 1/4, and the
//! same list built without the chunk index. Each iteration is one frame at one of 16
//! fixed camera positions, in turn.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use glam::Vec2;
use std::hint::black_box;
use terrane::bench::tiles_bench_map;
use terrane::physics2d::Aabb2;
use terrane::tiles::{ChunkIndex, Layer, TileScene};

fn frames(c: &mut Criterion) {
    let (map, sets) = tiles_bench_map(4096, 1);
    let mut scene = TileScene::new(map.clone(), &sets).unwrap();
    let mut indices: Vec<(usize, ChunkIndex)> = map
        .layers
        .iter()
        .enumerate()
        .filter_map(|(i, l)| match l {
            Layer::Tiles(l) => Some((i, ChunkIndex::new(l, 16, 16).unwrap())),
            _ => None,
        })
        .collect();
    let world = 4096.0 * 16.0;
    let mut g = c.benchmark_group("tiles_frame");
    for zoom in [1.0f32, 0.25] {
        let view = Vec2::new(1920.0, 1080.0) / zoom;
        let views: Vec<Aabb2> = (0..16)
            .map(|i| {
                let lo = Vec2::new(
                    (world - view.x) * (i as f32 / 16.0),
                    (world - view.y) * ((i * 7 % 16) as f32 / 16.0),
                );
                Aabb2::new(lo, lo + view)
            })
            .collect();
        let mut k = 0usize;
        let mut vis = Vec::new();
        g.bench_function(BenchmarkId::new("select", zoom), |b| {
            b.iter(|| {
                k = (k + 1) % views.len();
                for (li, idx) in &mut indices {
                    let Layer::Tiles(l) = &map.layers[*li] else {
                        continue;
                    };
                    idx.visible_into(views[k], l, &mut vis).unwrap();
                    black_box(vis.len());
                }
            })
        });
        let mut quads = Vec::new();
        g.bench_function(BenchmarkId::new("prepare", zoom), |b| {
            b.iter(|| {
                k = (k + 1) % views.len();
                black_box(scene.prepare(views[k], 0, &mut quads).unwrap());
            })
        });
        g.bench_function(BenchmarkId::new("no_index_baseline", zoom), |b| {
            b.iter(|| {
                k = (k + 1) % views.len();
                black_box(scene.prepare_unindexed(views[k], 0, &mut quads).unwrap());
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = frames
}
criterion_main!(benches);
