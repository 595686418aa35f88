//! Picking on a 1025² procedural terrain (2 097 152 triangles), every contender on the
//! same triangles and the same batch of rays (the `terrane bench pick` workload), in the
//! same run. The adapters are `terrane::bench::peers` (shared with
//! `terrane bench pick --peers`); each one's doc says how its crate is used.
//!
//! * `pick_1025`: Terrane's terrain picker (reads cells from the height grid) against
//!   obvhs 0.4 CwBvh and Bvh2 (preset [`TRAVERSAL_PRESET`], triangles reordered to the
//!   BVH's order), bvh 0.13 (nearest-first iterator, early exit) and parry3d 0.31's
//!   `HeightField`. Each iteration casts the whole batch on one thread.
//! * `pick_soup`: Terrane's general mesh BLAS (`spatial::bvh::Blas`, 4-wide traversal)
//!   against the same soup BVHs, on the same soup and rays.
//! * `build_1025`: builds at one thread (`*_1t`, inside a one-thread rayon pool) and on
//!   all cores (`*_mt`: Terrane's and obvhs's rayon builds, bvh's `build_par`); obvhs
//!   with its fastest preset (`fastest_build`).
//!
//! `TERRANE_BENCH_SIZE` and `TERRANE_BENCH_RAYS` shrink the workload (CI's one pass in
//! test mode: the checks run, nothing is timed).
//!
//! Before timing, every contender's hit count is asserted within
//! `peers::hit_tolerance` of the terrain picker's. Read the ratios from criterion's
//! `estimates.json`; `terrane bench pick --peers` gives them from interleaved rounds.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::hint::black_box;
use terrane::bench::peers::{
    hit_tolerance, obvhs_rays, terrain_soup, BvhCrate, ObvhsBvh2, ObvhsCwBvh, ObvhsPreset,
    ParryHeightField, TerraneSoup,
};
use terrane::bench::pick_rays;
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::picking::{PickerParams, TerrainPicker};

/// The obvhs preset of the traversal rows: the best-traversing one measured on this
/// workload (see docs/BENCHMARKS.md).
const TRAVERSAL_PRESET: ObvhsPreset = ObvhsPreset::Slow;

/// Rays per batch: the `terrane bench pick` default (1 000 000) unless
/// `TERRANE_BENCH_RAYS` says otherwise (a small batch stays in cache and measures
/// compute rather than the memory traffic of a real picking load).
fn ray_count() -> usize {
    std::env::var("TERRANE_BENCH_RAYS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1_000_000)
}

/// Samples a side: 1025 unless `TERRANE_BENCH_SIZE` says otherwise (CI runs the
/// benches once in test mode on a small terrain: the work checks, not the timings).
fn size() -> u32 {
    std::env::var("TERRANE_BENCH_SIZE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1025)
}

fn terrain() -> Heightfield {
    Heightfield::generate(&GenerateParams::new(size(), size(), 1)).unwrap()
}

fn pick(c: &mut Criterion) {
    let hf = terrain();
    let soup = terrain_soup(&hf);
    let n_rays = ray_count();
    let rays = pick_rays(&hf, n_rays, 1);

    let mut picker = TerrainPicker::new(&hf, PickerParams::default()).unwrap();
    let mut terrane = || {
        rays.iter()
            .filter(|r| matches!(picker.closest_hit(r), Ok(Some(_))))
            .count() as u64
    };
    let blas = TerraneSoup::build(&soup);
    let blas_rays = TerraneSoup::rays(&rays);
    let cw = ObvhsCwBvh::build(&soup, TRAVERSAL_PRESET);
    let b2 = ObvhsBvh2::build(&soup, TRAVERSAL_PRESET);
    let orays = obvhs_rays(&rays);
    let bv = BvhCrate::build(&soup, true);
    let brays = BvhCrate::rays(&rays);
    let parry = ParryHeightField::new(&hf);
    let prays = parry.rays(&rays);

    // Same work: every contender hits the picker's rays, up to the stated tolerance
    // (non-watertight tests can let a ray through an edge two triangles share).
    let want = terrane();
    for (name, got) in [
        ("terrane_blas", blas.hits(&blas_rays)),
        ("obvhs_cwbvh", cw.hits(&orays)),
        ("obvhs_bvh2", b2.hits(&orays)),
        ("bvh", bv.hits(&brays)),
        ("parry3d_heightfield", parry.hits(&prays)),
    ] {
        assert!(
            got.abs_diff(want) <= hit_tolerance(n_rays),
            "{name} hit {got} of {n_rays} rays, the picker {want}"
        );
    }

    let mut g = c.benchmark_group(format!("pick_{}", size()));
    g.sample_size(10);
    g.throughput(Throughput::Elements(n_rays as u64));
    g.bench_function("terrane", |b| b.iter(&mut terrane));
    g.bench_function("obvhs_cwbvh", |b| b.iter(|| cw.hits(&orays)));
    g.bench_function("obvhs_bvh2", |b| b.iter(|| b2.hits(&orays)));
    g.bench_function("bvh", |b| b.iter(|| bv.hits(&brays)));
    g.bench_function("parry3d_heightfield", |b| b.iter(|| parry.hits(&prays)));
    g.finish();

    let mut g = c.benchmark_group("pick_soup");
    g.sample_size(10);
    g.throughput(Throughput::Elements(n_rays as u64));
    g.bench_function("terrane_blas", |b| b.iter(|| blas.hits(&blas_rays)));
    g.bench_function("obvhs_cwbvh", |b| b.iter(|| cw.hits(&orays)));
    g.bench_function("obvhs_bvh2", |b| b.iter(|| b2.hits(&orays)));
    g.finish();
}

fn build(c: &mut Criterion) {
    let hf = terrain();
    let soup = terrain_soup(&hf);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let fastest = ObvhsPreset::Fastest;
    let mut g = c.benchmark_group(format!("build_{}", size()));
    g.sample_size(10);
    g.bench_function("terrane_1t", |b| {
        b.iter(|| one.install(|| black_box(TerrainPicker::new(&hf, PickerParams::default()))))
    });
    g.bench_function("terrane_blas_1t", |b| {
        b.iter(|| one.install(|| black_box(TerraneSoup::build(&soup))))
    });
    g.bench_function("obvhs_cwbvh_1t", |b| {
        b.iter(|| one.install(|| black_box(ObvhsCwBvh::build(&soup, fastest))))
    });
    g.bench_function("obvhs_bvh2_1t", |b| {
        b.iter(|| one.install(|| black_box(ObvhsBvh2::build(&soup, fastest))))
    });
    g.bench_function("bvh_1t", |b| {
        b.iter(|| black_box(BvhCrate::build(&soup, false)))
    });
    g.bench_function("terrane_mt", |b| {
        b.iter(|| black_box(TerrainPicker::new(&hf, PickerParams::default())))
    });
    g.bench_function("obvhs_cwbvh_mt", |b| {
        b.iter(|| black_box(ObvhsCwBvh::build(&soup, fastest)))
    });
    g.bench_function("bvh_mt", |b| {
        b.iter(|| black_box(BvhCrate::build(&soup, true)))
    });
    g.finish();
}

criterion_group!(benches, pick, build);
criterion_main!(benches);
