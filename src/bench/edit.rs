use super::stats::Summary;
use crate::rng::SplitMix64;
use crate::terrain::{Brush, BrushError, BrushKind, Terrain};
use glam::DVec2;
use serde::Serialize;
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
    /// Wall time of one brush application including the quadtree update, microseconds.
    pub edit_us: Summary,
}

/// Apply `count` brushes of `radius` metres at seeded random positions (alternating
/// raise and lower by 5 m) and time each one with its quadtree update.
pub fn run_edit_bench(
    terrain: &mut Terrain,
    radius: f32,
    count: usize,
    seed: u64,
) -> Result<EditBenchReport, BrushError> {
    let mut rng = SplitMix64::new(seed);
    let hf = terrain.heightfield();
    let (ex, ez) = hf.extent();
    let o = hf.origin();
    let dims = [hf.width(), hf.depth()];
    let mut t = Vec::with_capacity(count);
    for i in 0..count {
        let b = Brush {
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
        };
        let t0 = Instant::now();
        terrain.apply_brush(&b)?;
        t.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    Ok(EditBenchReport {
        heightfield: dims,
        radius,
        edits: count,
        edit_us: Summary::of(&t),
    })
}

impl std::fmt::Display for EditBenchReport {
    /// The report as `terrane bench` prints it without `--json`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{}x{}: {} brushes of {} m with quadtree update: median {:.1} us, p99 {:.1} us, max {:.1} us",
            self.heightfield[0], self.heightfield[1], self.edits, self.radius, self.edit_us.median, self.edit_us.p99, self.edit_us.max
        )?;
        Ok(())
    }
}
