//! Seeded blue-noise placement of one chunk's props: a Poisson-disc set made by dart
//! throwing with priorities (Matérn's type-II hard-core process), which is local, so a
//! chunk is computed from its own neighbourhood alone.
//!
//! Per prop type, with target intensity `λ` (per m²) and spacing `r`:
//!
//! 1. **Candidates.** The plane is cut into square cells of side `c = max(r, √(4/λ₀))`,
//!    anchored at the terrain origin. Cell `(i, j)` holds a Poisson number of candidates
//!    of mean `λ₀c²`, uniform in the cell, each with a random priority, yaw and scale,
//!    all from a generator seeded by `(seed, type, i, j)` alone.
//! 2. **Spacing.** A candidate is kept when no candidate of higher priority lies closer
//!    than `r` (the 3×3 cells around it hold every such one, as `c ≥ r`). Two kept
//!    candidates are therefore at least `r` apart, and whether a candidate is kept
//!    depends only on the candidates within `r` of it. A kept fraction of
//!    `(1 − e^{−λ₀πr²}) / (λ₀πr²)` gives the target when `λ₀ = −ln(1 − λπr²) / (πr²)`,
//!    so up to `1 / (πr²)` is reachable.
//! 3. **Rules.** A kept candidate stays where the ground's world height and slope are
//!    in the type's ranges (after spacing, so the density inside an allowed region is
//!    the target, and a chunk never reads its neighbours' ground).
//!
//! A chunk takes the candidates whose cell of the height grid is its own; every value
//! is computed from global indices, so the result does not depend on how the terrain
//! is tiled, on the thread count, or on which chunks are resident. Spacing is tested
//! with a uniform grid of cells of side `c ≥ r`; the k-d tree does not pay here.

use super::ground::{cell_of, Ground};
use super::types::{PropError, PropInstance, PropType};
use crate::rng::SplitMix64;

/// A candidate: terrain-local position, priority and its draws.
#[derive(Clone, Copy)]
struct Cand {
    x: f32,
    z: f32,
    prio: u64,
    yaw: f32,
    scale: f32,
}

/// The candidate intensity (per m²) and cell side (m) of a type; `None` for density 0.
pub(crate) fn candidate_grid(t: &PropType) -> Option<(f64, f64)> {
    let target = t.density as f64 / 1e4;
    if target <= 0.0 {
        return None;
    }
    let r = t.spacing as f64;
    let area = std::f64::consts::PI * r * r;
    let lambda = if area > 0.0 {
        -(1.0 - target * area).ln() / area
    } else {
        target
    };
    Some((lambda, r.max((4.0 / lambda).sqrt())))
}

/// Mix the seed, type and cell into one generator seed.
#[inline]
fn cell_seed(seed: u64, kind: u16, i: i64, j: i64) -> u64 {
    let mut s = SplitMix64::new(seed ^ ((kind as u64) << 48));
    let a = s.next_u64() ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    let mut s = SplitMix64::new(a);
    s.next_u64() ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
}

/// The candidates of cell `(i, j)`, appended to `out`.
fn cell_candidates(
    seed: u64,
    kind: u16,
    t: &PropType,
    (i, j): (i64, i64),
    mean: f64,
    c: f64,
    out: &mut Vec<Cand>,
) {
    let mut rng = SplitMix64::new(cell_seed(seed, kind, i, j));
    // Knuth's Poisson draw (the mean is at most a few); capped so it always ends.
    let limit = (-mean).exp();
    let mut p = rng.next_f64();
    let mut n = 0;
    while p > limit && n < 64 {
        p *= rng.next_f64();
        n += 1;
    }
    for _ in 0..n {
        let x = ((i as f64 + rng.next_f64()) * c) as f32;
        let z = ((j as f64 + rng.next_f64()) * c) as f32;
        let prio = rng.next_u64();
        let yaw = (rng.next_f64() * std::f64::consts::TAU) as f32;
        let scale = t.scale[0] + (t.scale[1] - t.scale[0]) * rng.next_f64() as f32;
        out.push(Cand {
            x,
            z,
            prio,
            yaw: if yaw >= std::f32::consts::TAU {
                0.0
            } else {
                yaw
            },
            scale,
        });
    }
}

/// Buffers reused across types and chunks.
#[derive(Default)]
pub(crate) struct ScatterScratch {
    cands: Vec<Cand>,
    cell_start: Vec<u32>,
}

/// Where a chunk is: its level-0 cell range and the terrain's numbers.
pub(crate) struct ChunkFrame {
    /// Chunk column and row (level-0 tile).
    pub tx: u32,
    pub tz: u32,
    /// Cells `[ci0, ci1) × [cj0, cj1)` of the height grid the chunk owns.
    pub ci0: u32,
    pub ci1: u32,
    pub cj0: u32,
    pub cj1: u32,
    /// Level-0 samples of the terrain and their spacing (m).
    pub width: u32,
    pub depth: u32,
    pub spacing: f32,
    /// World height of the terrain origin (m): rules read `origin_y + height`.
    pub origin_y: f64,
}

/// Scatter type `kind` over chunk `f` (its ground `g`), appending instances with
/// positions relative to the chunk's corner `(ci0·s, 0, cj0·s)`.
pub(crate) fn scatter_type(
    seed: u64,
    kind: u16,
    t: &PropType,
    f: &ChunkFrame,
    g: &Ground,
    scratch: &mut ScatterScratch,
    out: &mut Vec<PropInstance>,
) -> Result<(), PropError> {
    let ScatterScratch { cands, cell_start } = scratch;
    let Some((lambda, c)) = candidate_grid(t) else {
        return Ok(());
    };
    if f.ci0 >= f.ci1 || f.cj0 >= f.cj1 {
        return Ok(());
    }
    let s = f.spacing as f64;
    let r = t.spacing as f64;
    // Candidate cells covering the chunk's extent grown by r.
    let (x0, x1) = (f.ci0 as f64 * s - r, f.ci1 as f64 * s + r);
    let (z0, z1) = (f.cj0 as f64 * s - r, f.cj1 as f64 * s + r);
    let (gi0, gi1) = ((x0 / c).floor() as i64, (x1 / c).floor() as i64);
    let (gj0, gj1) = ((z0 / c).floor() as i64, (z1 / c).floor() as i64);
    let (nw, nd) = ((gi1 - gi0 + 1) as usize, (gj1 - gj0 + 1) as usize);
    let expected = lambda * c * c * (nw * nd) as f64;
    if expected > (1u64 << 26) as f64 {
        return Err(PropError::TooMany {
            tx: f.tx,
            tz: f.tz,
            name: t.name.clone(),
            count: expected as usize,
        });
    }
    let mean = lambda * c * c;
    cands.clear();
    cell_start.clear();
    for gj in gj0..=gj1 {
        for gi in gi0..=gi1 {
            cell_start.push(cands.len() as u32);
            cell_candidates(seed, kind, t, (gi, gj), mean, c, cands);
        }
    }
    cell_start.push(cands.len() as u32);
    let r2 = t.spacing * t.spacing;
    let (ox, oz) = (f.ci0 as f32 * f.spacing, f.cj0 as f32 * f.spacing);
    let first = out.len();
    for cj in 0..nd {
        for ci in 0..nw {
            let cell = cj * nw + ci;
            for k in cell_start[cell]..cell_start[cell + 1] {
                let a = cands[k as usize];
                // Owned by this chunk: its height-grid cell is one of the chunk's.
                let Some((i, j, fx, fz)) = cell_of(a.x, a.z, f.spacing, f.width, f.depth) else {
                    continue;
                };
                if i < f.ci0 || i >= f.ci1 || j < f.cj0 || j >= f.cj1 {
                    continue;
                }
                // Spacing: no higher-priority candidate within r.
                let mut kept = true;
                if r2 > 0.0 {
                    'near: for nj in cj.saturating_sub(1)..(cj + 2).min(nd) {
                        for ni in ci.saturating_sub(1)..(ci + 2).min(nw) {
                            let nc = nj * nw + ni;
                            for m in cell_start[nc]..cell_start[nc + 1] {
                                if m == k {
                                    continue;
                                }
                                let b = cands[m as usize];
                                let (dx, dz) = (a.x - b.x, a.z - b.z);
                                if dx * dx + dz * dz < r2 && (b.prio, nc, m) > (a.prio, cell, k) {
                                    kept = false;
                                    break 'near;
                                }
                            }
                        }
                    }
                }
                if !kept {
                    continue;
                }
                let (h, slope) = g.height_slope(i, j, fx, fz, f.spacing);
                let world = (f.origin_y + h as f64) as f32;
                if !(world >= t.height[0] && world <= t.height[1]) {
                    continue;
                }
                if !(slope >= t.slope[0] && slope <= t.slope[1]) {
                    continue;
                }
                out.push(PropInstance {
                    kind,
                    pos: [a.x - ox, h, a.z - oz],
                    yaw: a.yaw,
                    scale: a.scale,
                });
            }
        }
    }
    if out.len() - first >= 1 << 24 {
        return Err(PropError::TooMany {
            tx: f.tx,
            tz: f.tz,
            name: t.name.clone(),
            count: out.len() - first,
        });
    }
    Ok(())
}
