//! `terrane bench props`: scatter a target number of props over a terrain, cull them
//! along the `bench lod` flight (octree against brute force, lists checked equal), the
//! k-d tree's k-nearest rate (checked against a sort), and the moving herd's LBVH
//! rebuild (against binned SAH on the same boxes: build time, SAH cost, rays/s, the
//! same closest boxes).

use super::camera_path::flyover_path;
use super::stats::Summary;
use crate::heightfield::Heightfield;
use crate::math::{Frustum, Ray};
use crate::props::{Herd, PropDrawList, PropError, PropField, PropParams};
use crate::rng::SplitMix64;
use crate::spatial::bvh::{BoxBvh, BuildParams, Builder};
use crate::spatial::{KdParams, KdTree, Neighbour};
use crate::terrain::Terrain;
use glam::{UVec2, Vec2, Vec3};
use serde::Serialize;
use std::time::Instant;

/// What to run.
#[derive(Clone, Debug)]
pub struct PropsBenchConfig {
    /// Instances to aim for (the default types' densities are scaled to it, and their
    /// spacings by the inverse square root, so the blue-noise fill stays the same).
    pub count: usize,
    /// Moving props (the herd).
    pub moving: usize,
    /// Frames of the flight (the `bench lod` path) and of the herd.
    pub frames: usize,
    /// Viewport, pixels.
    pub viewport: UVec2,
    /// Vertical field of view, radians.
    pub fov_y: f32,
    /// Far plane, metres.
    pub far: f32,
    /// Seed of the props, the flight, the queries and the herd.
    pub seed: u64,
    /// k-nearest queries timed for each k.
    pub knn_queries: usize,
    /// Of which compared with a sort of all instances.
    pub knn_check: usize,
}

/// The octree numbers of the report.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct OctreeReport {
    /// Octree builds summed over chunks and types, milliseconds (part of `scatter_ms`).
    pub build_ms: f64,
    /// Heap bytes of every octree.
    pub bytes: u64,
    /// Nodes of every octree.
    pub nodes: u32,
    /// Deepest level.
    pub depth: u32,
}

/// The k-d tree numbers: one tree over every instance's position.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct KdReport {
    /// Points.
    pub points: u32,
    /// Build, milliseconds, one thread.
    pub build_ms: f64,
    /// Heap bytes.
    pub bytes: u64,
}

/// k-nearest rates, queries per second.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct KnnRates {
    /// k = 1.
    pub k1: f64,
    /// k = 8.
    pub k8: f64,
}

/// The herd's BVH numbers.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct LbvhReport {
    /// Boxes (animals).
    pub boxes: u32,
    /// Rebuilds timed (one per frame).
    pub frames: usize,
    /// LBVH rebuild in place, milliseconds: median, p99, max over frames; one thread.
    pub build_ms: Summary,
    /// Binned SAH build over the last frame's boxes, milliseconds, one thread.
    pub binned_build_ms: f64,
    /// LBVH SAH cost over binned SAH's on the same boxes (above 1: the LBVH is worse).
    pub sah_ratio_vs_binned: f64,
    /// Closest-box rays per second through the LBVH, one thread.
    pub lbvh_rays_per_s: f64,
    /// The same rays through the binned-SAH tree.
    pub binned_rays_per_s: f64,
    /// Rays cast (each tree's answers checked equal).
    pub rays: usize,
}

/// The JSON `terrane bench props --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct PropsBenchReport {
    /// Samples along X and Z.
    pub heightfield: [u32; 2],
    /// The count asked for.
    pub target: usize,
    /// Instances placed.
    pub instances: u64,
    /// Rayon threads the scatter ran on.
    pub threads: usize,
    /// Generating every chunk (scatter, octrees, k-d trees), wall milliseconds.
    pub scatter_ms: f64,
    /// Octrees.
    pub octree: OctreeReport,
    /// Flight frames culled.
    pub frames: usize,
    /// Octree cull into the per-(type, LOD) draw lists, microseconds per frame.
    pub cull_us: Summary,
    /// Brute-force cull into the same lists, microseconds per frame.
    pub brute_cull_us: Summary,
    /// Median brute-force time over median octree time.
    pub cull_speedup: f64,
    /// Frames whose lists differed from the brute force's (the run fails unless 0).
    pub cull_mismatches: usize,
    /// Mean instances drawn per frame, per LOD (mesh, simplified, billboard).
    pub drawn: [f64; 3],
    /// Median octree nodes visited / taken whole / dropped whole per frame.
    pub nodes_visited: f64,
    /// See `nodes_visited`.
    pub nodes_accepted: f64,
    /// See `nodes_visited`.
    pub nodes_culled: f64,
    /// The k-d tree over all instances.
    pub kdtree: KdReport,
    /// k-nearest queries per second, one thread.
    pub knn_per_s: KnnRates,
    /// Queries (k = 8) compared with a sort of every instance; all equal or the run fails.
    pub knn_checked: usize,
    /// The moving herd.
    pub lbvh: LbvhReport,
}

/// Why the bench failed.
#[derive(Debug, thiserror::Error)]
pub enum PropsBenchError {
    /// Building the terrain or the props.
    #[error(transparent)]
    Props(#[from] PropError),
    /// A check failed: the accelerated answer differs from the brute force's.
    #[error("{0}")]
    Check(String),
    /// Bad numbers.
    #[error("{0}")]
    Params(String),
}

/// The default types scaled to about `count` instances on `terrain` (densities × f,
/// spacings ÷ √f), generated; with the generation's wall time and its octrees' summed
/// build time (milliseconds). The props of `bench props` and the criterion benches.
pub fn props_field(
    terrain: &mut Terrain,
    count: usize,
    seed: u64,
) -> Result<(PropField, f64, f64), PropsBenchError> {
    let base = PropParams {
        seed,
        ..Default::default()
    };
    // A first pass at a quarter of the default densities gives the terrain's yield.
    let probe = base.scaled(0.25);
    let mut p = PropField::new(probe, terrain)?;
    let n0 = p.generate_all(terrain)?.instances.max(1) as f64;
    let f = (count as f64 / (n0 * 4.0)).max(1e-6) as f32;
    let mut p = PropField::new(base.scaled(f), terrain)?;
    let t0 = Instant::now();
    let st = p.generate_all(terrain)?;
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    Ok((p, ms, st.octree_ms))
}

/// Each camera's frustum (terrain-local) and eye.
pub fn flight_views(hf: &Heightfield, cams: &[crate::Camera]) -> Vec<(Frustum, Vec3)> {
    cams.iter()
        .map(|c| {
            (
                Frustum::from_view_projection(c.view_projection(hf.origin())),
                c.local_position(hf.origin()),
            )
        })
        .collect()
}

/// `n` seeded rays from 50–300 m above the terrain's highest point down to random
/// points at its lowest height, over its extent (terrain-local): the herd's rays.
pub fn herd_rays(hf: &Heightfield, n: usize, seed: u64) -> Vec<Ray> {
    let mut rng = SplitMix64::new(seed);
    let (ex, ez) = hf.extent();
    let (lo, hi) = hf.height_range();
    (0..n)
        .map(|_| {
            let from = Vec3::new(
                rng.range_f32(0.0, ex),
                hi + rng.range_f32(50.0, 300.0),
                rng.range_f32(0.0, ez),
            );
            let to = Vec3::new(rng.range_f32(0.0, ex), lo, rng.range_f32(0.0, ez));
            Ray::new(from, to - from).expect("finite rays")
        })
        .collect()
}

/// Run the bench on `hf`.
pub fn run_props_bench(
    hf: &Heightfield,
    cfg: &PropsBenchConfig,
) -> Result<PropsBenchReport, PropsBenchError> {
    if cfg.frames == 0 || cfg.count == 0 {
        return Err(PropsBenchError::Params(
            "--frames and --count must be at least 1".into(),
        ));
    }
    let mut terrain =
        Terrain::new(hf.clone(), 32).map_err(|e| PropsBenchError::Params(e.to_string()))?;
    let (field, scatter_ms, octree_ms) = props_field(&mut terrain, cfg.count, cfg.seed)?;
    let os = field.octree_stats();
    // Cull along the flight.
    let cams = flyover_path(hf, cfg.frames, cfg.viewport, cfg.fov_y, cfg.far, cfg.seed);
    let (mut fast, mut brute) = (PropDrawList::default(), PropDrawList::default());
    let (mut t_fast, mut t_brute) = (Vec::new(), Vec::new());
    let (mut visited, mut accepted, mut culled) = (Vec::new(), Vec::new(), Vec::new());
    let mut drawn = [0f64; 3];
    let mut mismatches = 0;
    for (f, eye) in flight_views(hf, &cams) {
        let st = field.cull(&f, eye, &mut fast);
        t_fast.push(st.us);
        t_brute.push(field.cull_brute_force(&f, eye, &mut brute));
        if fast.lists != brute.lists {
            mismatches += 1;
        }
        visited.push(st.octree.visited as f64);
        accepted.push(st.octree.accepted as f64);
        culled.push(st.octree.culled as f64);
        for (d, n) in drawn.iter_mut().zip(st.drawn) {
            *d += n as f64 / cams.len() as f64;
        }
    }
    if mismatches > 0 {
        return Err(PropsBenchError::Check(format!(
            "the octree's draw lists differ from the brute force's on {mismatches} of {} frames",
            cams.len()
        )));
    }
    let (cull_us, brute_cull_us) = (Summary::of(&t_fast), Summary::of(&t_brute));
    // k-d tree over every instance.
    let points: Vec<Vec3> = field.world_instances().iter().map(|p| p.1).collect();
    let t0 = Instant::now();
    let kd = KdTree::build(&points, KdParams::default())
        .map_err(|e| PropsBenchError::Params(e.to_string()))?;
    let kd_ms = t0.elapsed().as_secs_f64() * 1e3;
    let queries = knn_queries(hf, cfg.knn_queries.max(1), cfg.seed);
    let mut out: Vec<Neighbour> = Vec::new();
    let mut rate = |k: usize| {
        let t0 = Instant::now();
        let mut sum = 0u64;
        for q in &queries {
            let _ = kd.nearest(*q, k, &mut out);
            sum += out.len() as u64;
        }
        std::hint::black_box(sum);
        queries.len() as f64 / t0.elapsed().as_secs_f64().max(1e-9)
    };
    let (k1, k8) = (rate(1), rate(8));
    let checked = cfg.knn_check.min(queries.len());
    for q in &queries[..checked] {
        kd.nearest(*q, 8, &mut out)
            .map_err(|e| PropsBenchError::Params(e.to_string()))?;
        let mut all: Vec<(f32, u32)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| ((*p - *q).length_squared(), i as u32))
            .collect();
        let k = 8.min(all.len());
        all.select_nth_unstable_by(k.saturating_sub(1), |a, b| {
            a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
        });
        all.truncate(k);
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let got: Vec<(f32, u32)> = out.iter().map(|n| (n.dist_sq, n.id)).collect();
        if got != all {
            return Err(PropsBenchError::Check(format!(
                "k-d tree's 8 nearest to {q} differ from a sort: {got:?} vs {all:?}"
            )));
        }
    }
    let lbvh = run_herd(hf, cfg)?;
    Ok(PropsBenchReport {
        heightfield: [hf.width(), hf.depth()],
        target: cfg.count,
        instances: field.instance_count(),
        threads: rayon::current_num_threads(),
        scatter_ms,
        octree: OctreeReport {
            build_ms: octree_ms,
            bytes: os.bytes,
            nodes: os.nodes,
            depth: os.depth,
        },
        frames: cams.len(),
        cull_speedup: brute_cull_us.median / cull_us.median.max(1e-9),
        cull_us,
        brute_cull_us,
        cull_mismatches: mismatches,
        drawn,
        nodes_visited: Summary::of(&visited).median,
        nodes_accepted: Summary::of(&accepted).median,
        nodes_culled: Summary::of(&culled).median,
        kdtree: KdReport {
            points: points.len() as u32,
            build_ms: kd_ms,
            bytes: kd.stats().bytes,
        },
        knn_per_s: KnnRates { k1, k8 },
        knn_checked: checked,
        lbvh,
    })
}

/// Points 1.5 m above the ground at seeded places (a player's eye over the terrain).
pub fn knn_queries(hf: &Heightfield, n: usize, seed: u64) -> Vec<Vec3> {
    let mut rng = SplitMix64::new(seed ^ 0x6b6e6e);
    let (ex, ez) = hf.extent();
    (0..n)
        .map(|_| {
            let (x, z) = (rng.range_f32(0.0, ex), rng.range_f32(0.0, ez));
            Vec3::new(x, hf.height_triangulated(x, z) + 1.5, z)
        })
        .collect()
}

/// The herd: `frames` steps of 1/30 s, each rebuilding its LBVH; then binned SAH on the
/// last boxes, and the same rays through both.
fn run_herd(hf: &Heightfield, cfg: &PropsBenchConfig) -> Result<LbvhReport, PropsBenchError> {
    let (ex, ez) = hf.extent();
    let ground = |x: f32, z: f32| hf.height_triangulated(x, z);
    let mut herd = Herd::new(cfg.moving, Vec2::new(ex, ez), cfg.seed, ground)
        .map_err(|e| PropsBenchError::Params(e.to_string()))?;
    let mut times = Vec::with_capacity(cfg.frames);
    for _ in 0..cfg.frames {
        let st = herd
            .step(1.0 / 30.0, ground)
            .map_err(|e| PropsBenchError::Params(e.to_string()))?;
        times.push(st.rebuild_ms);
    }
    let params = BuildParams {
        builder: Builder::BinnedSah,
        max_leaf: 4,
        ..Default::default()
    };
    let t0 = Instant::now();
    let binned =
        BoxBvh::build(herd.boxes(), params).map_err(|e| PropsBenchError::Params(e.to_string()))?;
    let binned_ms = t0.elapsed().as_secs_f64() * 1e3;
    let lbvh = herd.bvh();
    let rays = herd_rays(hf, 100_000, cfg.seed ^ 0x7261);
    let trace = |b: &BoxBvh| {
        let t0 = Instant::now();
        let hits: Vec<Option<(u32, f32)>> = rays
            .iter()
            .map(|r| b.closest_box(r).ok().flatten().map(|h| (h.id, h.t)))
            .collect();
        (
            hits,
            rays.len() as f64 / t0.elapsed().as_secs_f64().max(1e-9),
        )
    };
    let (a, lbvh_rate) = trace(lbvh);
    let (b, binned_rate) = trace(&binned);
    if a != b {
        let n = a.iter().zip(&b).filter(|(x, y)| x != y).count();
        return Err(PropsBenchError::Check(format!(
            "the LBVH and the binned-SAH tree answer {n} of {} rays differently",
            rays.len()
        )));
    }
    Ok(LbvhReport {
        boxes: herd.boxes().len() as u32,
        frames: times.len(),
        build_ms: Summary::of(&times),
        binned_build_ms: binned_ms,
        sah_ratio_vs_binned: lbvh.sah_cost() as f64 / (binned.sah_cost() as f64).max(1e-12),
        lbvh_rays_per_s: lbvh_rate,
        binned_rays_per_s: binned_rate,
        rays: rays.len(),
    })
}

impl std::fmt::Display for PropsBenchReport {
    /// The report as `terrane bench props` prints it without `--json`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{}x{}: {} instances (asked {}) scattered in {:.0} ms on {} threads; octrees {} nodes, {:.1} MB, built in {:.0} ms (summed over chunks)",
            self.heightfield[0], self.heightfield[1], self.instances, self.target, self.scatter_ms, self.threads,
            self.octree.nodes, self.octree.bytes as f64 / 1e6, self.octree.build_ms
        )?;
        writeln!(
            f,
            "cull over {} flight frames: {:.0} µs median ({:.0} p99), brute force {:.0} µs median: {:.1}×; drawn per frame {:.0} mesh, {:.0} simplified, {:.0} billboards; lists equal to the brute force's on every frame",
            self.frames, self.cull_us.median, self.cull_us.p99, self.brute_cull_us.median, self.cull_speedup,
            self.drawn[0], self.drawn[1], self.drawn[2]
        )?;
        writeln!(
            f,
            "k-d tree over {} points: built in {:.0} ms, {:.1} MB; {:.2} M k=1 and {:.2} M k=8 queries/s; {} queries equal to a sort",
            self.kdtree.points, self.kdtree.build_ms, self.kdtree.bytes as f64 / 1e6,
            self.knn_per_s.k1 / 1e6, self.knn_per_s.k8 / 1e6, self.knn_checked
        )?;
        let l = &self.lbvh;
        writeln!(
            f,
            "herd of {} moving boxes: LBVH rebuild {:.2} ms median ({:.2} p99) over {} frames; binned SAH {:.1} ms; SAH cost {:.3}× binned's; {:.2} M rays/s LBVH vs {:.2} M rays/s binned (same {} answers)",
            l.boxes, l.build_ms.median, l.build_ms.p99, l.frames, l.binned_build_ms, l.sah_ratio_vs_binned,
            l.lbvh_rays_per_s / 1e6, l.binned_rays_per_s / 1e6, l.rays
        )
    }
}
