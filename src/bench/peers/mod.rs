//! Terrane against other crates on the same work (feature `peers`): the adapters the
//! criterion benches use, and the interleaved-rounds comparisons behind
//! `terrane bench pick --peers`, `terrane bench props --peers` and
//! `terrane bench sprites --peers`.
//!
//! Each comparison first checks the work: every picking peer's hit count must be within
//! [`hit_tolerance`] of Terrane's watertight count, and every broadphase's pair count
//! must equal the spatial hash's on every frame. A peer that disagrees is an error, not
//! a printed number.

mod pick;
mod props;
mod rounds;
mod sprites;

pub use pick::{
    bvh_shapes, obvhs_rays, terrain_soup, BvhCrate, BvhTri, Obvhs, ObvhsBvh2, ObvhsCwBvh,
    ObvhsPreset, ObvhsTree, ParryHeightField, TerraneSoup,
};
pub use props::{obvhs_aabbs, run_props_peers, Kiddo, ObvhsBoxes, PropsPeersReport};
pub use rounds::{interleave, Contender, PeerRatio, Timings};
pub use sprites::{Broccoli, Parry2d, Rstar, TerraneBroadphase};

use crate::bench::{pick_rays, SpriteScene};
use crate::heightfield::Heightfield;
use crate::picking::{PickerError, PickerParams, TerrainPicker};
use serde::Serialize;
use std::collections::BTreeMap;

/// Why a peer comparison did not produce ratios.
#[derive(Debug, thiserror::Error)]
pub enum PeersError {
    /// A peer did different work from Terrane.
    #[error("{peer} found {got} {what} where Terrane found {want} (allowed difference {tolerance}); the comparison would not be of the same work")]
    Disagree {
        /// The peer's key.
        peer: &'static str,
        /// What was counted (`hits`, `pairs on frame 3 of round 2`).
        what: String,
        /// The peer's count.
        got: u64,
        /// Terrane's count.
        want: u64,
        /// Largest difference allowed.
        tolerance: u64,
    },
    /// Fewer than one round, ray or box.
    #[error("{0}")]
    Params(&'static str),
    /// The picker could not be built.
    #[error(transparent)]
    Picker(#[from] PickerError),
    /// A contender could not be set up.
    #[error("{0}")]
    Setup(String),
}

/// The largest difference in hit count allowed between a peer and Terrane's watertight
/// picker over `rays` rays: 1 in 10 000 rays, at least 8. Ray–triangle tests that are
/// not watertight can let a ray through the edge two triangles share: on the bench's
/// rays that happens to about 20 per million, and to 3 of 500 nearly level rays in the
/// tests.
pub fn hit_tolerance(rays: usize) -> u64 {
    (rays as u64 / 10_000).max(8)
}

/// What `terrane bench pick --peers --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct PickPeersReport {
    /// Samples along X and Z.
    pub heightfield: [u32; 2],
    /// Triangles in the soup the peers get (the terrain's cells, two each).
    pub triangles: usize,
    /// Rays per run (every contender casts the whole batch on one thread).
    pub rays: usize,
    /// Interleaved rounds.
    pub rounds: usize,
    /// The obvhs preset both obvhs BVHs were built with.
    pub obvhs_preset: &'static str,
    /// Rays Terrane's terrain picker hits.
    pub terrane_hits: u64,
    /// Hits per contender (all within `hit_tolerance` of `terrane_hits`).
    pub hits: BTreeMap<&'static str, u64>,
    /// Largest hit-count difference allowed ([`hit_tolerance`]).
    pub hit_tolerance: u64,
    /// Terrain picking: each peer's time over the terrain picker's
    /// ([`TerrainPicker::closest_hit`], which reads cells from the height grid).
    pub peers: BTreeMap<&'static str, PeerRatio>,
    /// Triangle soup: each soup BVH's time over Terrane's mesh BLAS
    /// ([`crate::spatial::bvh::Blas::closest_hit_wide`]) on the same soup and rays.
    pub soup_peers: BTreeMap<&'static str, PeerRatio>,
}

/// Build every picking contender over `hf` and time them in `rounds` interleaved rounds
/// on `rays` seeded rays (the `bench pick` rays).
pub fn run_pick_peers(
    hf: &Heightfield,
    rays: usize,
    rounds: usize,
    preset: ObvhsPreset,
    seed: u64,
) -> Result<PickPeersReport, PeersError> {
    if rounds == 0 || rays == 0 {
        return Err(PeersError::Params("--rounds and --rays must be at least 1"));
    }
    let world_rays = pick_rays(hf, rays, seed);
    let soup = terrain_soup(hf);
    let mut picker = TerrainPicker::new(hf, PickerParams::default())?;
    let blas = TerraneSoup::build(&soup);
    let blas_rays = TerraneSoup::rays(&world_rays);
    let cw = ObvhsCwBvh::build(&soup, preset);
    let b2 = ObvhsBvh2::build(&soup, preset);
    let o_rays = obvhs_rays(&world_rays);
    let bv = BvhCrate::build(&soup, true);
    let bv_rays = BvhCrate::rays(&world_rays);
    let parry = ParryHeightField::new(hf);
    let parry_rays = parry.rays(&world_rays);
    let mut cs = vec![
        Contender::new("terrane", || {
            vec![world_rays
                .iter()
                .filter(|r| matches!(picker.closest_hit(r), Ok(Some(_))))
                .count() as u64]
        }),
        Contender::new("terrane_blas", || vec![blas.hits(&blas_rays)]),
        Contender::new("obvhs_cwbvh", || vec![cw.hits(&o_rays)]),
        Contender::new("obvhs_bvh2", || vec![b2.hits(&o_rays)]),
        Contender::new("bvh", || vec![bv.hits(&bv_rays)]),
        Contender::new("parry3d_heightfield", || vec![parry.hits(&parry_rays)]),
    ];
    let t = interleave(&mut cs, rounds);
    drop(cs);
    let want = t[0].counts[0][0];
    let tolerance = hit_tolerance(rays);
    let mut hits = BTreeMap::new();
    for c in &t {
        for counts in &c.counts {
            let got = counts[0];
            if got.abs_diff(want) > tolerance {
                return Err(PeersError::Disagree {
                    peer: c.name,
                    what: "hits".into(),
                    got,
                    want,
                    tolerance,
                });
            }
        }
        hits.insert(c.name, c.counts[0][0]);
    }
    let by = |name: &str| t.iter().find(|c| c.name == name).expect("contender");
    let mut peers = BTreeMap::new();
    for name in ["obvhs_cwbvh", "obvhs_bvh2", "bvh", "parry3d_heightfield"] {
        peers.insert(by(name).name, PeerRatio::of(by(name), &t[0]));
    }
    let mut soup_peers = BTreeMap::new();
    for name in ["obvhs_cwbvh", "obvhs_bvh2", "bvh"] {
        soup_peers.insert(by(name).name, PeerRatio::of(by(name), by("terrane_blas")));
    }
    Ok(PickPeersReport {
        heightfield: [hf.width(), hf.depth()],
        triangles: soup.len(),
        rays,
        rounds,
        obvhs_preset: preset.name(),
        terrane_hits: want,
        hits,
        hit_tolerance: tolerance,
        peers,
        soup_peers,
    })
}

/// What `terrane bench sprites --peers --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct SpritePeersReport {
    /// Boxes.
    pub count: usize,
    /// Frames per run (each contender moves its own copy of the scene through them).
    pub frames_per_round: usize,
    /// Interleaved rounds.
    pub rounds: usize,
    /// Pairs per frame, mean over every frame of every round (every contender found
    /// exactly these on every frame).
    pub pairs_per_frame: f64,
    /// Each peer's time over the spatial hash's (update every box + find all pairs).
    pub peers: BTreeMap<&'static str, PeerRatio>,
    /// Terrane's loose quadtree over its spatial hash, same rounds.
    pub terrane_quadtree: PeerRatio,
}

/// Run the moving-boxes frames through Terrane's two broadphases, broccoli, rstar and
/// parry2d in `rounds` interleaved rounds of `frames` frames each.
pub fn run_sprite_peers(
    count: usize,
    frames: usize,
    rounds: usize,
    seed: u64,
) -> Result<SpritePeersReport, PeersError> {
    if rounds == 0 || frames == 0 || count == 0 {
        return Err(PeersError::Params(
            "--rounds, --frames and --count must be at least 1",
        ));
    }
    let scene = SpriteScene::new(count, seed);
    // Each contender moves its own copy of the scene, so all see the same boxes on the
    // same frame.
    fn runner<'a>(
        name: &'static str,
        scene: &SpriteScene,
        frames: usize,
        mut frame: impl FnMut(&SpriteScene) -> u64 + 'a,
    ) -> Contender<'a> {
        let mut s = scene.clone();
        Contender::new(name, move || {
            (0..frames)
                .map(|_| {
                    s.step();
                    frame(&s)
                })
                .collect()
        })
    }
    let mut hash = TerraneBroadphase::hash(&scene);
    let mut quad = TerraneBroadphase::quadtree(&scene);
    let mut broccoli = Broccoli::new(count);
    let mut rstar = Rstar;
    let mut parry = Parry2d::new(&scene);
    let mut cs = vec![
        runner("terrane_hash", &scene, frames, |s| hash.frame(s)),
        runner("terrane_quadtree", &scene, frames, |s| quad.frame(s)),
        runner("broccoli", &scene, frames, |s| broccoli.frame(s)),
        runner("rstar", &scene, frames, |s| rstar.frame(s)),
        runner("parry2d", &scene, frames, |s| parry.frame(s)),
    ];
    let t = interleave(&mut cs, rounds);
    drop(cs);
    for c in &t[1..] {
        for (round, (got, want)) in c.counts.iter().zip(&t[0].counts).enumerate() {
            for (f, (&g, &w)) in got.iter().zip(want).enumerate() {
                if g != w {
                    return Err(PeersError::Disagree {
                        peer: c.name,
                        what: format!("pairs on frame {} of round {}", f + 1, round + 1),
                        got: g,
                        want: w,
                        tolerance: 0,
                    });
                }
            }
        }
    }
    let total: u64 = t[0].counts.iter().flatten().sum();
    let mut peers = BTreeMap::new();
    for c in &t[2..] {
        peers.insert(c.name, PeerRatio::of(c, &t[0]));
    }
    Ok(SpritePeersReport {
        count,
        frames_per_round: frames,
        rounds,
        pairs_per_frame: total as f64 / (frames * rounds) as f64,
        peers,
        terrane_quadtree: PeerRatio::of(&t[1], &t[0]),
    })
}

fn write_ratios(
    f: &mut std::fmt::Formatter<'_>,
    against: &str,
    m: &BTreeMap<&'static str, PeerRatio>,
) -> std::fmt::Result {
    for (name, r) in m {
        writeln!(
            f,
            "  {name:<20} {:.2}x (min {:.2}, max {:.2}) over {} rounds: {:.1} ms vs {against} {:.1} ms (medians)",
            r.ratio_median, r.ratio_min, r.ratio_max, r.rounds, r.peer_ms_median, r.terrane_ms_median
        )?;
    }
    Ok(())
}

impl std::fmt::Display for PickPeersReport {
    /// Ratios are peer time / Terrane time: above 1, Terrane is faster.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{}x{} terrain, {} triangles, {} rays per run, {} interleaved rounds; obvhs {}; hits {:?} (Terrane {}, allowed difference {})",
            self.heightfield[0], self.heightfield[1], self.triangles, self.rays, self.rounds, self.obvhs_preset, self.hits, self.terrane_hits, self.hit_tolerance
        )?;
        writeln!(f, "terrain picking, peer time / Terrane picker time:")?;
        write_ratios(f, "picker", &self.peers)?;
        writeln!(f, "triangle soup, peer time / Terrane mesh BLAS time:")?;
        write_ratios(f, "blas", &self.soup_peers)
    }
}

impl std::fmt::Display for SpritePeersReport {
    /// Ratios are peer time / spatial-hash time: above 1, Terrane is faster.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{} moving boxes, {:.0} pairs per frame (every contender agrees on every frame), {} frames per run, {} interleaved rounds; peer time / spatial hash time:",
            self.count, self.pairs_per_frame, self.frames_per_round, self.rounds
        )?;
        write_ratios(f, "hash", &self.peers)?;
        let mut q = BTreeMap::new();
        q.insert("terrane_quadtree", self.terrane_quadtree);
        write_ratios(f, "hash", &q)
    }
}
