//! The props peers on `bench props`'s work: kiddo 6's `ImmutableKdTree` (the tree its
//! README recommends for points known up front; `nearest_one` and `nearest_n` through
//! its query builder, squared Euclidean distance, one thread) against Terrane's k-d
//! tree; obvhs 0.4's `build_bvh2` with `BvhBuildParams::fastest_build()` (PLOC) over
//! the herd's boxes, in a one-thread pool, against Terrane's LBVH and binned-SAH
//! builders; the brute-force cull against the octree. Every answer is checked before
//! any ratio is printed.

use super::rounds::{interleave, Contender, PeerRatio};
use super::{hit_tolerance, PeersError};
use crate::bench::props_field;
use crate::bench::{flight_views, flyover_path, herd_rays, knn_queries, PropsBenchConfig};
use crate::heightfield::Heightfield;
use crate::math::{Aabb3, Ray};
use crate::props::{Herd, PropDrawList};
use crate::spatial::bvh::{ray_box_entry, BoxBvh, BuildParams, Builder};
use crate::spatial::{KdParams, KdTree, Neighbour};
use crate::terrain::Terrain;
use glam::{Vec2, Vec3};
use glam_obvhs::Vec3A as OVec3A;
use serde::Serialize;
use std::num::NonZero;
use std::time::Duration;

/// kiddo's immutable tree over 3D f32 points (ids are `u32` indices).
pub struct Kiddo {
    tree: kiddo::ImmutableKdTree<f32, 3>,
}

impl Kiddo {
    /// `ImmutableKdTree::new_from_slice` over the points.
    pub fn build(points: &[Vec3]) -> Result<Self, PeersError> {
        let pts: Vec<[f32; 3]> = points.iter().map(|p| p.to_array()).collect();
        let tree = kiddo::ImmutableKdTree::new_from_slice(&pts)
            .map_err(|e| PeersError::Setup(format!("kiddo: {e:?}")))?;
        Ok(Self { tree })
    }
    /// Squared distance and item of the nearest point.
    #[inline]
    pub fn nearest_one(&self, q: Vec3) -> (f32, u32) {
        let r = self
            .tree
            .query(&q.to_array())
            .nearest_one::<kiddo::SquaredEuclidean<f32>>()
            .execute();
        (r.distance, r.item)
    }
    /// Squared distances of the `k` nearest, ascending.
    #[inline]
    pub fn nearest_n(&self, q: Vec3, k: NonZero<usize>) -> Vec<f32> {
        self.tree
            .query(&q.to_array())
            .nearest_n::<kiddo::SquaredEuclidean<f32>>(k)
            .execute()
            .iter()
            .map(|r| r.distance)
            .collect()
    }
}

/// obvhs's Bvh2 over boxes, built with `build_bvh2` and a preset.
pub struct ObvhsBoxes {
    bvh: obvhs::bvh2::Bvh2,
}

/// Boxes as obvhs AABBs.
pub fn obvhs_aabbs(boxes: &[Aabb3]) -> Vec<obvhs::aabb::Aabb> {
    let c = |v: Vec3| OVec3A::new(v.x, v.y, v.z);
    boxes
        .iter()
        .map(|b| obvhs::aabb::Aabb {
            min: c(b.min),
            max: c(b.max),
        })
        .collect()
}

impl ObvhsBoxes {
    /// `build_bvh2(aabbs, BvhBuildParams::fastest_build())`.
    pub fn build_fastest(aabbs: &[obvhs::aabb::Aabb]) -> Self {
        Self {
            bvh: obvhs::bvh2::builder::build_bvh2(
                aabbs,
                obvhs::BvhBuildParams::fastest_build(),
                &mut Duration::default(),
            ),
        }
    }
    /// Primitives referenced by the tree.
    pub fn primitive_count(&self) -> usize {
        self.bvh.primitive_indices.len()
    }
    /// The closest box entry along `ray` (Terrane's slab test on each box obvhs
    /// reaches), `None` for a miss.
    pub fn closest(&self, ray: &Ray, boxes: &[Aabb3]) -> Option<f32> {
        let c = |v: Vec3| OVec3A::new(v.x, v.y, v.z);
        let o = obvhs::ray::Ray::new(c(ray.origin), c(ray.dir), ray.t_min, ray.t_max);
        let mut hit = obvhs::ray::RayHit::none();
        let order = &self.bvh.primitive_indices;
        self.bvh
            .ray_traverse(o, &mut hit, |r, slot| {
                let b = &boxes[order[slot] as usize];
                let rr = Ray {
                    t_max: r.tmax,
                    ..*ray
                };
                ray_box_entry(&rr, b).unwrap_or(f32::INFINITY)
            })
            .then_some(hit.t)
    }
}

/// What `terrane bench props --peers --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct PropsPeersReport {
    /// Static props.
    pub instances: u64,
    /// Moving boxes.
    pub moving: usize,
    /// Interleaved rounds.
    pub rounds: usize,
    /// Threads every contender ran on.
    pub threads: usize,
    /// k-nearest queries per run.
    pub knn_queries: usize,
    /// kiddo's time over Terrane's k-d tree, k = 1.
    pub knn_k1_kiddo: PeerRatio,
    /// The same, k = 8.
    pub knn_k8_kiddo: PeerRatio,
    /// obvhs `fastest_build` over Terrane's LBVH rebuild, same boxes.
    pub lbvh_obvhs_fastest: PeerRatio,
    /// Terrane's binned-SAH build over its LBVH rebuild, same boxes.
    pub lbvh_binned_sah: PeerRatio,
    /// Rays whose closest box obvhs's tree and Terrane's LBVH were compared on.
    pub lbvh_rays_checked: usize,
    /// Flight frames culled per run.
    pub cull_frames: usize,
    /// Brute-force cull's time over the octree's, same frames, same lists.
    pub cull_brute_force: PeerRatio,
}

/// Run the props comparisons in `rounds` interleaved rounds, all on one thread.
pub fn run_props_peers(
    hf: &Heightfield,
    cfg: &PropsBenchConfig,
    rounds: usize,
) -> Result<PropsPeersReport, PeersError> {
    if rounds == 0 || cfg.frames == 0 || cfg.knn_queries == 0 || cfg.moving == 0 {
        return Err(PeersError::Params(
            "--rounds, --frames, --knn-queries and --moving must be at least 1",
        ));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| PeersError::Setup(e.to_string()))?;
    let setup = |e: &dyn std::fmt::Display| PeersError::Setup(e.to_string());
    // The props (scattered on all cores; the comparisons then run on one).
    let mut terrain = Terrain::new(hf.clone(), 32).map_err(|e| setup(&e))?;
    let (field, _, _) = props_field(&mut terrain, cfg.count, cfg.seed).map_err(|e| setup(&e))?;
    pool.install(|| {
        // k-nearest.
        let points: Vec<Vec3> = field.world_instances().iter().map(|p| p.1).collect();
        let ours = KdTree::build(&points, KdParams::default()).map_err(|e| setup(&e))?;
        let theirs = Kiddo::build(&points)?;
        let queries = knn_queries(hf, cfg.knn_queries, cfg.seed);
        let k8 = NonZero::new(8).expect("8");
        let mut out: Vec<Neighbour> = Vec::new();
        for (i, q) in queries.iter().enumerate() {
            ours.nearest(*q, 1, &mut out).map_err(|e| setup(&e))?;
            let (d, _) = theirs.nearest_one(*q);
            let mine = out.first().map_or(f32::INFINITY, |n| n.dist_sq);
            ours.nearest(*q, 8, &mut out).map_err(|e| setup(&e))?;
            let theirs8 = theirs.nearest_n(*q, k8);
            let mine8: Vec<f32> = out.iter().map(|n| n.dist_sq).collect();
            if d != mine || theirs8 != mine8 {
                return Err(PeersError::Disagree {
                    peer: "kiddo",
                    what: format!(
                        "nearest distances of query {i} ({d} vs {mine}, {theirs8:?} vs {mine8:?})"
                    ),
                    got: 1,
                    want: 0,
                    tolerance: 0,
                });
            }
        }
        let mut o1 = Vec::new();
        let mut o8 = Vec::new();
        let mut cs = vec![
            Contender::new("terrane_k1", || {
                let mut n = 0u64;
                for q in &queries {
                    let _ = ours.nearest(*q, 1, &mut o1);
                    n += o1.len() as u64;
                }
                vec![n]
            }),
            Contender::new("kiddo_k1", || {
                let mut n = 0u64;
                for q in &queries {
                    n += (theirs.nearest_one(*q).0.is_finite()) as u64;
                }
                vec![n]
            }),
            Contender::new("terrane_k8", || {
                let mut n = 0u64;
                for q in &queries {
                    let _ = ours.nearest(*q, 8, &mut o8);
                    n += o8.len() as u64;
                }
                vec![n]
            }),
            Contender::new("kiddo_k8", || {
                let mut n = 0u64;
                for q in &queries {
                    n += theirs.nearest_n(*q, k8).len() as u64;
                }
                vec![n]
            }),
        ];
        let t = interleave(&mut cs, rounds);
        drop(cs);
        check_counts(&t[0], &t[1], "kiddo", "results, k = 1")?;
        check_counts(&t[2], &t[3], "kiddo", "results, k = 8")?;
        let knn_k1_kiddo = PeerRatio::of(&t[1], &t[0]);
        let knn_k8_kiddo = PeerRatio::of(&t[3], &t[2]);

        // Builds over the herd's boxes after a few steps.
        let (ex, ez) = hf.extent();
        let ground = |x: f32, z: f32| hf.height_triangulated(x, z);
        let mut herd =
            Herd::new(cfg.moving, Vec2::new(ex, ez), cfg.seed, ground).map_err(|e| setup(&e))?;
        for _ in 0..5 {
            herd.step(1.0 / 30.0, ground).map_err(|e| setup(&e))?;
        }
        let boxes = herd.boxes().to_vec();
        let aabbs = obvhs_aabbs(&boxes);
        let lb = |builder| BuildParams {
            builder,
            max_leaf: 4,
            ..Default::default()
        };
        let mut lbvh = BoxBvh::build(&boxes, lb(Builder::Lbvh)).map_err(|e| setup(&e))?;
        let mut binned = BoxBvh::build(&boxes, lb(Builder::BinnedSah)).map_err(|e| setup(&e))?;
        let ob = ObvhsBoxes::build_fastest(&aabbs);
        if ob.primitive_count() != boxes.len() {
            return Err(PeersError::Disagree {
                peer: "obvhs_fastest_build",
                what: "primitives in the tree".into(),
                got: ob.primitive_count() as u64,
                want: boxes.len() as u64,
                tolerance: 0,
            });
        }
        let rays = herd_rays(hf, 2000, cfg.seed ^ 0x0b);
        let mut differ = 0u64;
        for r in &rays {
            let a = lbvh.closest_box(r).ok().flatten().map(|h| h.t);
            let b = ob.closest(r, &boxes);
            let c = binned.closest_box(r).ok().flatten().map(|h| h.t);
            if a != c {
                return Err(PeersError::Disagree {
                    peer: "terrane_binned_sah",
                    what: format!("closest box along {r:?}"),
                    got: 1,
                    want: 0,
                    tolerance: 0,
                });
            }
            differ += (a != b) as u64;
        }
        let tol = hit_tolerance(rays.len());
        if differ > tol {
            return Err(PeersError::Disagree {
                peer: "obvhs_fastest_build",
                what: format!("closest boxes differing on {} rays", rays.len()),
                got: differ,
                want: 0,
                tolerance: tol,
            });
        }
        let mut cs = vec![
            Contender::new("terrane_lbvh", || {
                let _ = lbvh.rebuild(&boxes);
                vec![lbvh.len() as u64]
            }),
            Contender::new("terrane_binned_sah", || {
                let _ = binned.rebuild(&boxes);
                vec![binned.len() as u64]
            }),
            Contender::new("obvhs_fastest_build", || {
                vec![ObvhsBoxes::build_fastest(&aabbs).primitive_count() as u64]
            }),
        ];
        let t = interleave(&mut cs, rounds);
        drop(cs);
        check_counts(&t[0], &t[1], "terrane_binned_sah", "boxes")?;
        check_counts(&t[0], &t[2], "obvhs_fastest_build", "boxes")?;
        let lbvh_binned_sah = PeerRatio::of(&t[1], &t[0]);
        let lbvh_obvhs_fastest = PeerRatio::of(&t[2], &t[0]);

        // Culling along the flight.
        let cams = flyover_path(hf, cfg.frames, cfg.viewport, cfg.fov_y, cfg.far, cfg.seed);
        let views = flight_views(hf, &cams);
        let (mut a, mut b) = (PropDrawList::default(), PropDrawList::default());
        for (i, (f, eye)) in views.iter().enumerate() {
            field.cull(f, *eye, &mut a);
            field.cull_brute_force(f, *eye, &mut b);
            if a.lists != b.lists {
                return Err(PeersError::Disagree {
                    peer: "brute_force_cull",
                    what: format!("draw lists of frame {i}"),
                    got: b.len() as u64,
                    want: a.len() as u64,
                    tolerance: 0,
                });
            }
        }
        let mut cs = vec![
            Contender::new("terrane_octree", || {
                views
                    .iter()
                    .map(|(f, eye)| {
                        field.cull(f, *eye, &mut a);
                        a.len() as u64
                    })
                    .collect()
            }),
            Contender::new("brute_force", || {
                views
                    .iter()
                    .map(|(f, eye)| {
                        field.cull_brute_force(f, *eye, &mut b);
                        b.len() as u64
                    })
                    .collect()
            }),
        ];
        let t = interleave(&mut cs, rounds);
        drop(cs);
        check_counts(&t[0], &t[1], "brute_force", "instances drawn")?;
        Ok(PropsPeersReport {
            instances: field.instance_count(),
            moving: cfg.moving,
            rounds,
            threads: rayon::current_num_threads(),
            knn_queries: queries.len(),
            knn_k1_kiddo,
            knn_k8_kiddo,
            lbvh_obvhs_fastest,
            lbvh_binned_sah,
            lbvh_rays_checked: rays.len(),
            cull_frames: views.len(),
            cull_brute_force: PeerRatio::of(&t[1], &t[0]),
        })
    })
}

/// Every round's counts of `peer` equal Terrane's.
fn check_counts(
    terrane: &super::Timings,
    peer: &super::Timings,
    name: &'static str,
    what: &str,
) -> Result<(), PeersError> {
    for (r, (a, b)) in terrane.counts.iter().zip(&peer.counts).enumerate() {
        if a != b {
            return Err(PeersError::Disagree {
                peer: name,
                what: format!("{what} in round {r}"),
                got: b.iter().sum(),
                want: a.iter().sum(),
                tolerance: 0,
            });
        }
    }
    Ok(())
}

impl std::fmt::Display for PropsPeersReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let line = |f: &mut std::fmt::Formatter<'_>, what: &str, r: &PeerRatio| {
            writeln!(
                f,
                "  {what}: {:.2}× (rounds {:.2}–{:.2}; {:.2} ms vs Terrane {:.2} ms, medians)",
                r.ratio_median, r.ratio_min, r.ratio_max, r.peer_ms_median, r.terrane_ms_median
            )
        };
        writeln!(
            f,
            "{} props, {} moving boxes, {} interleaved rounds on {} thread(s); ratio = peer time / Terrane time, answers checked",
            self.instances, self.moving, self.rounds, self.threads
        )?;
        line(
            f,
            &format!("kiddo, {} k=1 queries", self.knn_queries),
            &self.knn_k1_kiddo,
        )?;
        line(
            f,
            &format!("kiddo, {} k=8 queries", self.knn_queries),
            &self.knn_k8_kiddo,
        )?;
        line(
            f,
            "obvhs fastest_build vs Terrane's LBVH",
            &self.lbvh_obvhs_fastest,
        )?;
        line(f, "Terrane's binned SAH vs its LBVH", &self.lbvh_binned_sah)?;
        line(
            f,
            &format!(
                "brute-force cull vs the octree, {} frames",
                self.cull_frames
            ),
            &self.cull_brute_force,
        )
    }
}
