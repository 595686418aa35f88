//! The moving-sprites broadphase workload shared by `terrane bench sprites` and
//! `benches/broadphase.rs`.

use super::stats::Summary;
use crate::physics2d::{
    Aabb2, BodyDesc, Broadphase, BroadphaseError, BroadphaseStats, Handle, HashParams,
    LooseQuadtree, QuadtreeParams, Shape, SpatialHash, TileGrid, World, WorldError, WorldParams,
};
use crate::rng::SplitMix64;
use glam::Vec2;
use serde::Serialize;
use std::time::Instant;

/// `count` boxes with half-sizes uniform in [0.5, 2.0] (each axis) and centres uniform
/// in a square world of side 3·√count, each with a velocity uniform in [−0.2, 0.2]² world
/// units per frame; seeded.
#[derive(Clone, Debug)]
pub struct SpriteScene {
    /// Side of the square world `[0, side]²`.
    pub side: f32,
    /// Centres.
    pub centers: Vec<Vec2>,
    /// Half-extents.
    pub halves: Vec<Vec2>,
    /// Velocities, world units per frame.
    pub velocities: Vec<Vec2>,
}

impl SpriteScene {
    /// The seeded scene.
    pub fn new(count: usize, seed: u64) -> Self {
        let mut rng = SplitMix64::new(seed);
        let side = 3.0 * (count as f32).sqrt();
        let mut s = Self {
            side,
            centers: Vec::with_capacity(count),
            halves: Vec::with_capacity(count),
            velocities: Vec::with_capacity(count),
        };
        for _ in 0..count {
            s.centers.push(Vec2::new(
                rng.range_f32(0.0, side),
                rng.range_f32(0.0, side),
            ));
            s.halves
                .push(Vec2::new(rng.range_f32(0.5, 2.0), rng.range_f32(0.5, 2.0)));
            s.velocities.push(Vec2::new(
                rng.range_f32(-0.2, 0.2),
                rng.range_f32(-0.2, 0.2),
            ));
        }
        s
    }

    /// Box `i` now.
    pub fn aabb(&self, i: usize) -> Aabb2 {
        Aabb2::from_center(self.centers[i], self.halves[i])
    }

    /// Move every box by its velocity, bouncing off the world's edges.
    pub fn step(&mut self) {
        let side = self.side;
        for (c, v) in self.centers.iter_mut().zip(&mut self.velocities) {
            *c += *v;
            for a in 0..2 {
                if c[a] < 0.0 {
                    c[a] = -c[a];
                    v[a] = v[a].abs();
                } else if c[a] > side {
                    c[a] = 2.0 * side - c[a];
                    v[a] = -v[a].abs();
                }
            }
        }
    }
}

/// One backend's figures in [`SpritesBenchReport`].
#[derive(Clone, Copy, Debug, Serialize)]
pub struct BackendReport {
    /// Updating every moved box, ms per frame (median).
    pub update_ms_median: f64,
    /// Finding all pairs, ms per frame (median).
    pub pairs_ms_median: f64,
    /// Update plus all pairs, ms per frame (median of the per-frame sums).
    pub frame_ms_median: f64,
    /// Update plus pairs, ms per frame: median, p99, max.
    pub frame_ms: Summary,
    /// Bytes of the structure after the last frame.
    pub memory_bytes: u64,
    /// Counters after the last frame.
    pub stats: BroadphaseStats,
}

/// The JSON `terrane bench sprites --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct SpritesBenchReport {
    /// Boxes.
    pub count: usize,
    /// Frames timed.
    pub frames: usize,
    /// World side.
    pub world_side: f32,
    /// Overlapping pairs per frame (mean over the frames; both backends agree).
    pub pairs_per_frame: f64,
    /// With `--check` only (absent otherwise): whether both backends returned the
    /// brute-force pair set (every box against every other) on the first and the last
    /// frame, and the same set as each other on every frame.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub backends_agree: Option<bool>,
    /// Spatial hash (cell size 4).
    pub hash: BackendReport,
    /// Loose quadtree (loose factor 2).
    pub quadtree: BackendReport,
    /// [`World::step`] on the same boxes as dynamic bodies (no gravity, the scene's
    /// velocities, inside a wall of solid tiles; spatial hash), ms per step (median).
    pub world_step_ms_median: f64,
    /// Substeps the last world step took.
    pub world_substeps: u32,
    /// Contacts after the last world step.
    pub world_contacts: usize,
}

/// Run `frames` frames of the scene through one backend; returns its report and the
/// sorted pair list of every frame (for the agreement check).
fn run_backend<B: Broadphase>(
    mut bp: B,
    count: usize,
    frames: usize,
    seed: u64,
    keep_pairs: bool,
) -> (BackendReport, Vec<Vec<(u32, u32)>>, f64) {
    let mut scene = SpriteScene::new(count, seed);
    let handles: Vec<Handle> = (0..count)
        .map(|i| bp.insert(scene.aabb(i)).expect("finite boxes"))
        .collect();
    let (mut upd, mut prs, mut tot) = (Vec::new(), Vec::new(), Vec::new());
    let mut out = Vec::new();
    let mut all = Vec::new();
    let mut pair_sum = 0usize;
    for _ in 0..frames {
        scene.step();
        let t0 = Instant::now();
        for (i, &h) in handles.iter().enumerate() {
            bp.update(h, scene.aabb(i)).expect("live handle");
        }
        let t1 = Instant::now();
        bp.pairs(&mut out);
        let t2 = Instant::now();
        let (u, p) = ((t1 - t0).as_secs_f64() * 1e3, (t2 - t1).as_secs_f64() * 1e3);
        upd.push(u);
        prs.push(p);
        tot.push(u + p);
        pair_sum += out.len();
        if keep_pairs {
            let mut v: Vec<(u32, u32)> = out
                .iter()
                .map(|(a, b)| (a.index.min(b.index), a.index.max(b.index)))
                .collect();
            v.sort_unstable();
            all.push(v);
        }
    }
    let stats = bp.stats();
    (
        BackendReport {
            update_ms_median: Summary::of(&upd).median,
            pairs_ms_median: Summary::of(&prs).median,
            frame_ms_median: Summary::of(&tot).median,
            frame_ms: Summary::of(&tot),
            memory_bytes: stats.memory_bytes,
            stats,
        },
        all,
        pair_sum as f64 / frames.max(1) as f64,
    )
}

/// Run the sprites benchmark on both backends. `check` keeps every frame's pairs to
/// compare the backends (memory: pairs × frames).
pub fn run_sprites_bench(
    count: usize,
    frames: usize,
    seed: u64,
    check: bool,
) -> Result<SpritesBenchReport, BroadphaseError> {
    let hash = SpatialHash::new(HashParams::default())?;
    let side = 3.0 * (count as f32).sqrt();
    let quad = LooseQuadtree::new(QuadtreeParams {
        root_center: Vec2::splat(side * 0.5),
        root_half: (side * 0.5).max(1.0).log2().ceil().exp2(),
        ..QuadtreeParams::default()
    })?;
    let (h, hp, per_frame) = run_backend(hash, count, frames, seed, check);
    let (q, qp, _) = run_backend(quad, count, frames, seed, check);
    let agree = check.then(|| {
        // The O(n²) pair set on the first and last frame (the same scene replayed).
        let mut scene = SpriteScene::new(count, seed);
        let mut ok = hp == qp;
        for f in 0..frames {
            scene.step();
            if f == 0 || f + 1 == frames {
                let boxes: Vec<Aabb2> = (0..count).map(|i| scene.aabb(i)).collect();
                let mut brute = Vec::new();
                for i in 0..count {
                    for j in i + 1..count {
                        if boxes[i].overlaps(&boxes[j]) {
                            brute.push((i as u32, j as u32));
                        }
                    }
                }
                ok &= hp.get(f) == Some(&brute) && qp.get(f) == Some(&brute);
            }
        }
        ok
    });
    let (world_ms, substeps, contacts) = run_world(count, frames, seed)?;
    Ok(SpritesBenchReport {
        count,
        frames,
        world_side: side,
        pairs_per_frame: per_frame,
        backends_agree: agree,
        hash: h,
        quadtree: q,
        world_step_ms_median: world_ms,
        world_substeps: substeps,
        world_contacts: contacts,
    })
}

/// The scene's boxes as dynamic bodies in a world walled by solid tiles; returns the
/// median step time (ms), the last step's substeps and contacts.
fn run_world(count: usize, frames: usize, seed: u64) -> Result<(f64, u32, usize), BroadphaseError> {
    let scene = SpriteScene::new(count, seed);
    let dt = 1.0 / 60.0;
    let params = WorldParams {
        gravity: Vec2::ZERO,
        ..WorldParams::default()
    };
    let wrap = |e: WorldError| match e {
        WorldError::Broadphase(b) => b,
        _ => BroadphaseError::Params("world setup"),
    };
    let mut world = World::new(params, SpatialHash::new(HashParams::default())?).map_err(wrap)?;
    // A one-tile wall around the world, tiles of 4 units.
    let n = (scene.side / 4.0).ceil() as u32 + 2;
    let mut g = TileGrid::new(n, n, 4.0, Vec2::splat(-4.0));
    for k in 0..n {
        g.set(k, 0, true);
        g.set(k, n - 1, true);
        g.set(0, k, true);
        g.set(n - 1, k, true);
    }
    world.set_tiles(g).map_err(wrap)?;
    for i in 0..count {
        let mut d = BodyDesc::dynamic(
            Shape::Aabb {
                half: scene.halves[i],
            },
            scene.centers[i],
        );
        d.velocity = scene.velocities[i] / dt;
        world.add_body(d).map_err(wrap)?;
    }
    let mut t = Vec::with_capacity(frames);
    for _ in 0..frames {
        let t0 = Instant::now();
        world.step(dt).map_err(wrap)?;
        t.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    Ok((
        Summary::of(&t).median,
        world.last_substeps(),
        world.contacts().len(),
    ))
}

impl std::fmt::Display for SpritesBenchReport {
    /// The report as `terrane bench` prints it without `--json`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (name, b) in [("hash", &self.hash), ("quadtree", &self.quadtree)] {
            writeln!(
            f,
            "{name}: {} boxes, {:.0} pairs/frame: update {:.3} ms + pairs {:.3} ms = frame {:.3} ms (median of {} frames), {} bytes",
                self.count, self.pairs_per_frame, b.update_ms_median, b.pairs_ms_median, b.frame_ms_median, self.frames, b.memory_bytes
            )?;
        }
        writeln!(
            f,
            "world: step {:.3} ms (median), {} substeps, {} contacts",
            self.world_step_ms_median, self.world_substeps, self.world_contacts
        )?;
        Ok(())
    }
}
