use super::stats::Summary;
use crate::rng::SplitMix64;
use crate::stream::{HeightSource, MemorySource, StreamError};
use crate::terrain::{Brush, BrushKind, StreamOptions, Terrain, TerrainError};
use glam::DVec2;
use serde::Serialize;
use std::sync::Arc;
use std::time::Instant;

/// The JSON `terrane bench edit --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct EditBenchReport {
    /// Samples along X and Z.
    pub heightfield: [u32; 2],
    /// Brush radius, metres.
    pub radius: f32,
    /// Brushes applied.
    pub edits: usize,
    /// Wall time of one brush application on the resident terrain (`Terrain::new`:
    /// heights written in place) including the quadtree update, microseconds.
    pub edit_us: Summary,
    /// The same brushes on the same heights paged from a source (a
    /// `MemorySource`, read like a file: the edit layer's tiles on every level, the
    /// page cache's refresh and the quadtree's bounded update), microseconds: what
    /// a dab costs a streamed terrain, without the disk.
    pub paged_us: Summary,
    /// `paged_us.median / edit_us.median`.
    pub paged_over_resident: f64,
}

/// Apply `count` brushes of `radius` metres at seeded random positions (alternating
/// raise and lower by 5 m) and time each one with its quadtree update: on `terrain`
/// (resident) and then on the same heights paged from a source.
pub fn run_edit_bench(
    terrain: &mut Terrain,
    radius: f32,
    count: usize,
    seed: u64,
) -> Result<EditBenchReport, TerrainError> {
    let mut rng = SplitMix64::new(seed);
    let hf = terrain.heightfield().ok_or_else(|| {
        StreamError::InvalidParameter("the edit benchmark needs a resident terrain".into())
    })?;
    let (ex, ez) = hf.extent();
    let o = hf.origin();
    let dims = [hf.width(), hf.depth()];
    let src = MemorySource::new(Arc::new(hf.clone()), 256)?;
    drop(hf);
    let opts = StreamOptions {
        leaf_size: terrain.tree().leaf_size(),
        ..StreamOptions::default()
    };
    let mut paged = Terrain::from_source(Arc::new(src), terrain.tree().clone(), &opts)?;
    let brushes: Vec<Brush> = (0..count)
        .map(|i| Brush {
            kind: if i % 2 == 0 {
                BrushKind::Raise
            } else {
                BrushKind::Lower
            },
            center: DVec2::new(
                o.x + rng.range_f64(0.0, ex as f64),
                o.z + rng.range_f64(0.0, ez as f64),
            ),
            radius,
            strength: 5.0,
        })
        .collect();
    // One terrain after the other (not alternating brush by brush, where each would
    // run in the caches the other one left).
    let time = |t: &mut Terrain| -> Result<Vec<f64>, TerrainError> {
        let mut us = Vec::with_capacity(count);
        for b in &brushes {
            let t0 = Instant::now();
            t.apply_brush(b)?;
            us.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        Ok(us)
    };
    let t = time(terrain)?;
    let tp = time(&mut paged)?;
    // The same work: both terrains hold the same heights at the end.
    let want = terrain.to_heightfield(u64::MAX)?;
    let got = paged.to_heightfield(u64::MAX)?;
    if got.heights() != want.heights() || paged.edits().info().width != want.width() {
        return Err(StreamError::InvalidParameter(
            "the paged terrain's heights differ from the resident terrain's".into(),
        )
        .into());
    }
    let (edit_us, paged_us) = (Summary::of(&t), Summary::of(&tp));
    Ok(EditBenchReport {
        heightfield: dims,
        radius,
        edits: count,
        paged_over_resident: paged_us.median / edit_us.median,
        edit_us,
        paged_us,
    })
}

impl std::fmt::Display for EditBenchReport {
    /// The report as `terrane bench` prints it without `--json`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{}x{}: {} brushes of {} m with quadtree update: median {:.1} us, p99 {:.1} us, max {:.1} us; paged from a source: median {:.1} us, p99 {:.1} us ({:.2}x)",
            self.heightfield[0], self.heightfield[1], self.edits, self.radius, self.edit_us.median, self.edit_us.p99, self.edit_us.max,
            self.paged_us.median, self.paged_us.p99, self.paged_over_resident
        )?;
        Ok(())
    }
}
