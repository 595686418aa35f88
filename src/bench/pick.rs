use super::stats::Summary;
use crate::heightfield::Heightfield;
use crate::picking::{
    reference_hit_triangle, PickerError, PickerParams, TerrainPicker, Traversal, WorldRay,
};
use crate::rng::SplitMix64;
use crate::terrain::{Brush, BrushKind, Terrain};
use glam::{DVec2, DVec3};
use serde::Serialize;
use std::time::Instant;

/// The JSON `terrane bench pick --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct PickBenchReport {
    /// Samples along X and Z.
    pub heightfield: [u32; 2],
    /// Triangles over all chunks.
    pub triangles: u64,
    /// Chunks.
    pub chunks: u32,
    /// Picker construction (all BLASes, built on all cores, and the TLAS), milliseconds.
    pub build_ms: f64,
    /// Rays cast.
    pub rays: usize,
    /// Closest-hit rays per second with the default traversal, one thread.
    pub rays_per_s: f64,
    /// Rays that hit.
    pub hits: usize,
    /// Rays compared with the f64 DDA reference.
    pub checked: usize,
    /// Checked rays the reference hits and the picker misses.
    pub misses_vs_reference: usize,
    /// Checked rays the picker hits and the reference misses.
    pub extra_hits_vs_reference: usize,
    /// Checked rays where both hit at the same `t` but the picker's triangle does not
    /// contain the reference's hit point (a different triangle, not a shared-edge tie).
    pub triangle_mismatches: usize,
    /// Checked rays where both hit but `t` differs by more than a relative 1e-5.
    pub t_mismatches: usize,
    /// Picker update after a 20 m brush (refit of the touched chunks + TLAS), ms: the
    /// median over `edit_frames` frames, each applying the brush once (moving along a
    /// line through the terrain's centre).
    pub refit_ms: f64,
    /// Slowest of those updates, ms (includes any SAH-triggered rebuild).
    pub refit_ms_max: f64,
    /// Brush frames timed.
    pub edit_frames: usize,
    /// Chunk BLAS rebuilds triggered during those frames.
    pub edit_rebuilds: u64,
    /// Rays per second with stackless BLAS traversal.
    pub stackless_rays_per_s: f64,
    /// Rays per second with near-first stack BLAS traversal.
    pub stack_rays_per_s: f64,
    /// Rays per second with the 4-wide near-first traversal.
    pub wide_rays_per_s: f64,
}

/// Rays from random points 300–600 m above the terrain's base towards random points on
/// its ground plane (the base height), all over its extent.
pub fn pick_rays(hf: &Heightfield, count: usize, seed: u64) -> Vec<WorldRay> {
    let mut rng = SplitMix64::new(seed);
    let (ex, ez) = hf.extent();
    let o = hf.origin();
    let base = o.y + hf.height_range().0 as f64;
    (0..count)
        .map(|_| {
            let from = DVec3::new(
                o.x + rng.range_f64(0.0, ex as f64),
                base + rng.range_f64(300.0, 600.0),
                o.z + rng.range_f64(0.0, ez as f64),
            );
            let to = DVec3::new(
                o.x + rng.range_f64(0.0, ex as f64),
                base,
                o.z + rng.range_f64(0.0, ez as f64),
            );
            WorldRay {
                origin: from,
                dir: (to - from).as_vec3(),
                t_max: f32::INFINITY,
            }
        })
        .collect()
}

/// Build a picker over `hf` with `params`, cast `rays` seeded rays with each traversal,
/// compare the first `check` with the f64 reference, and time the update after a 20 m
/// brush.
pub fn run_pick_bench(
    hf: &Heightfield,
    params: PickerParams,
    rays: usize,
    check: usize,
    seed: u64,
) -> Result<PickBenchReport, PickerError> {
    let t0 = Instant::now();
    let mut picker = TerrainPicker::new(hf, params)?;
    let build_ms = t0.elapsed().as_secs_f64() * 1e3;
    let rays_v = pick_rays(hf, rays, seed);
    let time = |picker: &mut TerrainPicker| {
        let t0 = Instant::now();
        let hits = rays_v
            .iter()
            .filter(|r| matches!(picker.closest_hit(r), Ok(Some(_))))
            .count();
        (
            hits,
            rays_v.len() as f64 / t0.elapsed().as_secs_f64().max(1e-9),
        )
    };
    picker.set_traversal(Traversal::Stackless);
    let (_, stackless) = time(&mut picker);
    picker.set_traversal(Traversal::NearFirst);
    let (_, stack) = time(&mut picker);
    picker.set_traversal(Traversal::Wide);
    let (hits, wide) = time(&mut picker);
    let (mut misses, mut extra, mut mismatches, mut tri_mismatches) = (0, 0, 0, 0);
    let checked = check.min(rays_v.len());
    let (sp, o) = (hf.spacing() as f64, hf.origin());
    for r in &rays_v[..checked] {
        let want = reference_hit_triangle(hf, r.origin, r.dir.as_dvec3(), r.t_max as f64);
        let got = picker.closest_hit(r).ok().flatten();
        match (want, got) {
            (Some(_), None) => misses += 1,
            (None, Some(_)) => extra += 1,
            (Some((t, _)), Some(h)) if (h.t as f64 - t).abs() > 1e-5 * t.max(1.0) => {
                mismatches += 1
            }
            (Some((t, tri)), Some(h)) => {
                let got_tri = picker.triangle_cell(h.target, h.triangle);
                if got_tri != Some(tri) {
                    // A different id is a tie when the picker's triangle also holds
                    // the reference's hit point (on the edge two triangles share).
                    let p = r.origin + r.dir.as_dvec3() * t;
                    let (gx, gz) = ((p.x - o.x) / sp, (p.z - o.z) / sp);
                    let holds = got_tri.is_some_and(|(x, z, k)| {
                        let (u, v) = (gx - x as f64, gz - z as f64);
                        let e = 1e-4;
                        (-e..=1.0 + e).contains(&u)
                            && (-e..=1.0 + e).contains(&v)
                            && if k == 0 { u >= v - e } else { v >= u - e }
                    });
                    if !holds {
                        tri_mismatches += 1;
                    }
                }
            }
            _ => {}
        }
    }
    let mut terrain = Terrain::new(hf.clone(), 32).map_err(|_| PickerError::ChunkSize)?;
    let (ex, ez) = hf.extent();
    let o = hf.origin();
    let edit_frames = 100;
    let before = picker.stats().rebuilds;
    let mut times = Vec::with_capacity(edit_frames);
    for f in 0..edit_frames {
        let brush = Brush {
            kind: BrushKind::Raise,
            center: DVec2::new(
                o.x + ex as f64 * (0.3 + 0.4 * f as f64 / edit_frames as f64),
                o.z + ez as f64 / 2.0,
            ),
            radius: 20.0,
            strength: 2.0,
        };
        if let Ok(Some(r)) = terrain.apply_brush(&brush) {
            let t0 = Instant::now();
            let hf = terrain.heightfield().ok_or(PickerError::ChunkSize)?;
            picker.update(&hf, r)?;
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    let refit = Summary::of(&times);
    let s = picker.stats();
    Ok(PickBenchReport {
        heightfield: [hf.width(), hf.depth()],
        triangles: s.triangles,
        chunks: s.chunks,
        build_ms,
        rays: rays_v.len(),
        rays_per_s: wide,
        hits,
        checked,
        misses_vs_reference: misses,
        extra_hits_vs_reference: extra,
        triangle_mismatches: tri_mismatches,
        t_mismatches: mismatches,
        refit_ms: refit.median,
        refit_ms_max: refit.max,
        edit_frames: times.len(),
        edit_rebuilds: s.rebuilds - before,
        stackless_rays_per_s: stackless,
        stack_rays_per_s: stack,
        wide_rays_per_s: wide,
    })
}

impl std::fmt::Display for PickBenchReport {
    /// The report as `terrane bench` prints it without `--json`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{}x{}: {} triangles in {} chunks, build {:.0} ms; {:.3} M rays/s stackless, {:.3} M rays/s stack, {:.3} M rays/s wide; {} of {} hit; {} misses, {} extra hits, {} t mismatches and {} triangle mismatches vs the f64 reference over {} rays; update after a 20 m brush {:.3} ms median, {:.3} ms max over {} frames",
            self.heightfield[0], self.heightfield[1], self.triangles, self.chunks, self.build_ms,
            self.stackless_rays_per_s / 1e6, self.stack_rays_per_s / 1e6, self.wide_rays_per_s / 1e6, self.hits, self.rays,
            self.misses_vs_reference, self.extra_hits_vs_reference, self.t_mismatches, self.triangle_mismatches, self.checked, self.refit_ms, self.refit_ms_max, self.edit_frames
        )?;
        Ok(())
    }
}
