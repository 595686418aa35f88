//! Criterion benches: LOD selection in both modes and frustum culling, on a 4097²
//! procedural terrain along the same flyover path as `terrane bench lod`.
//! Each iteration selects once for each of the 64 path cameras; divide by 64 for the
//! per-frame time.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use glam::UVec2;
use std::hint::black_box;
use terrane::bench::flyover_path;
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::math::{Containment, Frustum};
use terrane::terrain::{brute_force_leaf_lod, LodRanges, LodSelection, LodSettings, Terrain};

fn setup() -> (Terrain, Vec<terrane::Camera>) {
    let hf = Heightfield::generate(&GenerateParams::new(4097, 4097, 1)).unwrap();
    let cams = flyover_path(
        &hf,
        64,
        UVec2::new(1920, 1080),
        60f32.to_radians(),
        40_000.0,
        1,
    );
    (Terrain::new(hf, 32).unwrap(), cams)
}

fn selection(c: &mut Criterion) {
    let (t, cams) = setup();
    let mut g = c.benchmark_group("lod_select");
    g.throughput(Throughput::Elements(cams.len() as u64));
    for (name, s) in [
        ("ranges", LodSettings::default()),
        ("sse_1px_4096", LodSettings::sse(1.0, 4096)),
        ("sse_1px_256", LodSettings::sse(1.0, 256)),
    ] {
        let mut sel = LodSelection::default();
        g.bench_with_input(BenchmarkId::from_parameter(name), &s, |b, s| {
            b.iter(|| {
                for cam in &cams {
                    t.select_into(cam, s, &mut sel).unwrap();
                    black_box(sel.nodes.len());
                }
            })
        });
    }
    g.finish();
}

fn culling(c: &mut Criterion) {
    let (t, cams) = setup();
    let tree = t.tree();
    let boxes: Vec<_> = tree.level_nodes(0).map(|n| tree.node_aabb(n)).collect();
    let origin = t.heightfield().unwrap().origin();
    let frusta: Vec<Frustum> = cams
        .iter()
        .map(|c| Frustum::from_view_projection(c.view_projection(origin)))
        .collect();
    let mut g = c.benchmark_group("frustum");
    g.throughput(Throughput::Elements((boxes.len() * frusta.len()) as u64));
    g.bench_function("classify_all_leaf_boxes", |b| {
        b.iter(|| {
            let mut visible = 0usize;
            for f in &frusta {
                for bx in &boxes {
                    visible += (f.classify(bx) != Containment::Outside) as usize;
                }
            }
            black_box(visible)
        })
    });
    let mut out = Vec::new();
    g.bench_function("brute_force_leaf_lod", |b| {
        b.iter(|| {
            let mut visible = 0usize;
            for (f, cam) in frusta.iter().zip(&cams) {
                let r = LodRanges::new(tree.levels(), cam.far, 2.0, 0.2);
                visible += brute_force_leaf_lod(tree, f, cam.local_position(origin), &r, &mut out);
            }
            black_box(visible)
        })
    });
    g.finish();
}

fn edits(c: &mut Criterion) {
    use glam::DVec2;
    use terrane::terrain::{Brush, BrushKind};
    let hf = Heightfield::generate(&GenerateParams::new(1025, 1025, 1)).unwrap();
    let mut t = Terrain::new(hf, 32).unwrap();
    let mut g = c.benchmark_group("edit_1025");
    // A 20 m brush moving along a circle, alternating raise and lower so the terrain
    // stays bounded; each iteration is one brush application plus the quadtree update.
    let mut i = 0u64;
    for (name, radius) in [("brush_20m", 20.0f32), ("brush_100m", 100.0)] {
        g.bench_function(name, |b| {
            b.iter(|| {
                i += 1;
                let a = i as f64 * 0.01;
                let brush = Brush {
                    kind: if i.is_multiple_of(2) {
                        BrushKind::Raise
                    } else {
                        BrushKind::Lower
                    },
                    center: DVec2::new(512.0 + 300.0 * a.cos(), 512.0 + 300.0 * a.sin()),
                    radius,
                    strength: 0.5,
                };
                black_box(t.apply_brush(&brush).unwrap())
            })
        });
    }
    g.finish();
}

criterion_group!(benches, selection, culling, edits);
criterion_main!(benches);
