//! Picking on a 1025² procedural terrain (2 097 152 triangles): Terrane's chunked
//! two-level BVH against obvhs 0.4 (CwBvh, and Bvh2 with its fastest build) and bvh 0.13,
//! all on the same triangles and the same batch of rays (the `terrane bench pick`
//! workload), in the same run. Read the ratios from criterion's `estimates.json`:
//! groups `pick_1025` and `build_1025`, functions `terrane`, `obvhs_cwbvh`, `obvhs_bvh2`,
//! `bvh`. Each `pick_1025` iteration casts the whole batch on one thread and counts hits.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::Vec3;
use glam_obvhs::Vec3A as OVec3A;
use nalgebra::{Point3, Vector3};
use std::hint::black_box;
use std::time::Duration;
use terrane::bench::pick_rays;
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::picking::{PickerParams, TerrainPicker, WorldRay};

/// Rays per batch: the `terrane bench pick` default (1 000 000) unless
/// `TERRANE_BENCH_RAYS` says otherwise (a small batch stays in cache and measures
/// compute rather than the memory traffic of a real picking load).
fn ray_count() -> usize {
    std::env::var("TERRANE_BENCH_RAYS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1_000_000)
}

fn terrain() -> Heightfield {
    Heightfield::generate(&GenerateParams::new(1025, 1025, 1)).unwrap()
}

/// The picker's triangles in world space (origin is zero here), same split as the
/// heightfield: (x,z),(x+1,z),(x+1,z+1) and (x,z),(x+1,z+1),(x,z+1).
fn triangles(hf: &Heightfield) -> Vec<[Vec3; 3]> {
    let sp = hf.spacing();
    let p = |x: u32, z: u32| Vec3::new(x as f32 * sp, hf.get(x, z), z as f32 * sp);
    let mut v = Vec::with_capacity(((hf.width() - 1) * (hf.depth() - 1) * 2) as usize);
    for z in 0..hf.depth() - 1 {
        for x in 0..hf.width() - 1 {
            v.push([p(x, z), p(x + 1, z), p(x + 1, z + 1)]);
            v.push([p(x, z), p(x + 1, z + 1), p(x, z + 1)]);
        }
    }
    v
}

fn obvhs_tris(t: &[[Vec3; 3]]) -> Vec<obvhs::triangle::Triangle> {
    let c = |v: Vec3| OVec3A::new(v.x, v.y, v.z);
    t.iter()
        .map(|t| obvhs::triangle::Triangle {
            v0: c(t[0]),
            v1: c(t[1]),
            v2: c(t[2]),
        })
        .collect()
}

fn obvhs_ray(r: &WorldRay) -> obvhs::ray::Ray {
    let o = r.origin.as_vec3();
    obvhs::ray::Ray::new_inf(
        OVec3A::new(o.x, o.y, o.z),
        OVec3A::new(r.dir.x, r.dir.y, r.dir.z),
    )
}

/// A triangle for the bvh crate. Its Möller–Trumbore culls back faces, and terrain
/// triangles face down in this winding, so they are stored as (a, c, b).
struct BvhTri {
    a: Point3<f32>,
    b: Point3<f32>,
    c: Point3<f32>,
    node: usize,
}

impl bvh::aabb::Bounded<f32, 3> for BvhTri {
    fn aabb(&self) -> bvh::aabb::Aabb<f32, 3> {
        bvh::aabb::Aabb::with_bounds(
            self.a.inf(&self.b).inf(&self.c),
            self.a.sup(&self.b).sup(&self.c),
        )
    }
}

impl bvh::bounding_hierarchy::BHShape<f32, 3> for BvhTri {
    fn set_bh_node_index(&mut self, i: usize) {
        self.node = i;
    }
    fn bh_node_index(&self) -> usize {
        self.node
    }
}

fn bvh_tris(t: &[[Vec3; 3]]) -> Vec<BvhTri> {
    let p = |v: Vec3| Point3::new(v.x, v.y, v.z);
    t.iter()
        .map(|t| BvhTri {
            a: p(t[0]),
            b: p(t[2]),
            c: p(t[1]),
            node: 0,
        })
        .collect()
}

fn pick(c: &mut Criterion) {
    let hf = terrain();
    let tris = triangles(&hf);
    let n_rays = ray_count();
    let rays = pick_rays(&hf, n_rays, 1);
    let mut g = c.benchmark_group("pick_1025");
    g.sample_size(10);
    g.throughput(Throughput::Elements(n_rays as u64));

    // One closure per implementation, each casting the whole batch and counting hits.
    let picker = TerrainPicker::new(&hf, PickerParams::default()).unwrap();
    let terrane = || {
        rays.iter()
            .filter(|r| matches!(picker.closest_hit(r), Ok(Some(_))))
            .count()
    };

    let otris = obvhs_tris(&tris);
    let orays: Vec<_> = rays.iter().map(obvhs_ray).collect();
    let cw = obvhs::cwbvh::builder::build_cwbvh_from_tris(
        &otris,
        obvhs::BvhBuildParams::medium_build(),
        &mut Duration::default(),
    );
    let obvhs_cwbvh = || {
        orays
            .iter()
            .filter(|r| {
                let mut hit = obvhs::ray::RayHit::none();
                cw.ray_traverse(**r, &mut hit, |ray, id| {
                    otris[cw.primitive_indices[id] as usize].intersect(ray)
                })
            })
            .count()
    };
    let b2 = obvhs::bvh2::builder::build_bvh2_from_tris(
        &otris,
        obvhs::BvhBuildParams::fastest_build(),
        &mut Duration::default(),
    );
    let obvhs_bvh2 = || {
        orays
            .iter()
            .filter(|r| {
                let mut hit = obvhs::ray::RayHit::none();
                b2.ray_traverse(**r, &mut hit, |ray, id| {
                    otris[b2.primitive_indices[id] as usize].intersect(ray)
                })
            })
            .count()
    };

    let mut shapes = bvh_tris(&tris);
    let bv = bvh::bvh::Bvh::build(&mut shapes);
    let brays: Vec<_> = rays
        .iter()
        .map(|r| {
            let o = r.origin.as_vec3();
            bvh::ray::Ray::new(
                Point3::new(o.x, o.y, o.z),
                Vector3::new(r.dir.x, r.dir.y, r.dir.z),
            )
        })
        .collect();
    let bvh_crate = || {
        brays
            .iter()
            .filter(|r| {
                bv.traverse(*r, &shapes)
                    .iter()
                    .map(|s| r.intersects_triangle(&s.a, &s.b, &s.c).distance)
                    .fold(f32::INFINITY, f32::min)
                    .is_finite()
            })
            .count()
    };

    // Same work check: every implementation hits (almost) the same rays; the
    // non-watertight tests can miss a ray through a shared edge.
    eprintln!(
        "hits of {n_rays} rays: terrane {}, obvhs_cwbvh {}, obvhs_bvh2 {}, bvh {}",
        terrane(),
        obvhs_cwbvh(),
        obvhs_bvh2(),
        bvh_crate()
    );
    g.bench_function("terrane", |b| b.iter(terrane));
    g.bench_function("obvhs_cwbvh", |b| b.iter(obvhs_cwbvh));
    g.bench_function("obvhs_bvh2", |b| b.iter(obvhs_bvh2));
    g.bench_function("bvh", |b| b.iter(bvh_crate));
    g.finish();
}

fn build(c: &mut Criterion) {
    let hf = terrain();
    let tris = triangles(&hf);
    let otris = obvhs_tris(&tris);
    let mut g = c.benchmark_group("build_1025");
    g.sample_size(10);
    g.bench_function("terrane", |b| {
        b.iter(|| black_box(TerrainPicker::new(&hf, PickerParams::default()).unwrap()))
    });
    g.bench_function("obvhs_cwbvh", |b| {
        b.iter(|| {
            black_box(obvhs::cwbvh::builder::build_cwbvh_from_tris(
                &otris,
                obvhs::BvhBuildParams::medium_build(),
                &mut Duration::default(),
            ))
        })
    });
    g.bench_function("obvhs_bvh2", |b| {
        b.iter(|| {
            black_box(obvhs::bvh2::builder::build_bvh2_from_tris(
                &otris,
                obvhs::BvhBuildParams::fastest_build(),
                &mut Duration::default(),
            ))
        })
    });
    g.bench_function("bvh", |b| {
        b.iter(|| {
            let mut shapes = bvh_tris(&tris);
            black_box(bvh::bvh::Bvh::build(&mut shapes))
        })
    });
    g.finish();
}

criterion_group!(benches, pick, build);
criterion_main!(benches);
