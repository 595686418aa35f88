use crate::heightfield::{
    Heightfield, HeightfieldError, Interpolation, Noise2, PointsOptions, PointsReport,
};
use crate::rng::SplitMix64;
use serde::Serialize;
use std::time::Instant;

/// The JSON `terrane bench import --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct ImportBenchReport {
    /// Random points gridded (plus the four corners of the square).
    pub points: usize,
    /// Grid samples per side.
    pub grid: u32,
    /// Grid spacing, metres.
    pub spacing: f32,
    /// Interpolation threads.
    pub threads: usize,
    /// Making the points (evaluating the surface), ms; not part of the import.
    pub generate_ms: f64,
    /// Natural-neighbour run.
    pub natural_neighbor: ImportRun,
    /// Barycentric run (same points).
    pub barycentric: ImportRun,
}

/// One `Heightfield::from_points` run.
#[derive(Clone, Debug, Serialize)]
pub struct ImportRun {
    /// Delaunay triangulation (spade bulk load), ms.
    pub triangulate_ms: f64,
    /// Interpolating every grid sample (and the hull fill), ms.
    pub interpolate_ms: f64,
    /// Whole call, ms (includes filtering, sorting and merging the points).
    pub total_ms: f64,
    /// Triangles.
    pub triangles: u64,
    /// Grid samples outside the hull (filled).
    pub outside_hull: u64,
    /// Largest |grid − surface| over samples at least 2 % of the side inside the
    /// boundary, metres.
    pub max_error_m: f64,
    /// RMS of the same, metres.
    pub rms_error_m: f64,
}

/// The benchmark's surface: four octaves of seeded gradient noise, ±~150 m, metres.
fn surface(noise: &Noise2, x: f64, y: f64) -> f64 {
    let mut h = 0.0;
    let (mut amp, mut freq) = (100.0, 1.0 / 900.0);
    for _ in 0..4 {
        h += amp * noise.sample(x * freq, y * freq) as f64;
        amp *= 0.5;
        freq *= 2.0;
    }
    h
}

/// Grid `points` random points of a procedural surface over a square of `grid` samples
/// per side at 1 m spacing (the four corners included, so the hull is the square),
/// once per interpolation, and measure time and error against the surface.
pub fn run_import_bench(
    points: usize,
    grid: u32,
    seed: u64,
    threads: usize,
) -> Result<ImportBenchReport, HeightfieldError> {
    let noise = Noise2::new(seed as u32);
    let side = (grid.max(2) - 1) as f64;
    let t0 = Instant::now();
    let mut rng = SplitMix64::new(seed);
    let mut pts: Vec<[f64; 3]> = [(0.0, 0.0), (side, 0.0), (0.0, side), (side, side)]
        .iter()
        .map(|&(x, y)| [x, y, surface(&noise, x, y)])
        .collect();
    for _ in 0..points {
        let (x, y) = (rng.range_f64(0.0, side), rng.range_f64(0.0, side));
        pts.push([x, y, surface(&noise, x, y)]);
    }
    let generate_ms = t0.elapsed().as_secs_f64() * 1e3;
    let run = |interpolation| -> Result<ImportRun, HeightfieldError> {
        let opts = PointsOptions {
            spacing: 1.0,
            interpolation,
            threads,
            ..PointsOptions::default()
        };
        let t = Instant::now();
        let (hf, rep): (Heightfield, PointsReport) = Heightfield::from_points(&pts, &opts)?;
        let total_ms = t.elapsed().as_secs_f64() * 1e3;
        let margin = (0.02 * side).ceil() as u32;
        let (mut max, mut sum, mut n) = (0.0f64, 0.0f64, 0u64);
        for z in margin..hf.depth().saturating_sub(margin) {
            for x in margin..hf.width().saturating_sub(margin) {
                // North up: row z is at y = side − z.
                let e = hf.get(x, z) as f64 - surface(&noise, x as f64, side - z as f64);
                max = max.max(e.abs());
                sum += e * e;
                n += 1;
            }
        }
        Ok(ImportRun {
            triangulate_ms: rep.triangulate_ms,
            interpolate_ms: rep.interpolate_ms,
            total_ms,
            triangles: rep.triangles,
            outside_hull: rep.outside_hull,
            max_error_m: max,
            rms_error_m: if n > 0 { (sum / n as f64).sqrt() } else { 0.0 },
        })
    };
    let natural_neighbor = run(Interpolation::NaturalNeighbor)?;
    let barycentric = run(Interpolation::Barycentric)?;
    Ok(ImportBenchReport {
        points,
        grid,
        spacing: 1.0,
        threads: match threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            t => t,
        },
        generate_ms,
        natural_neighbor,
        barycentric,
    })
}

impl std::fmt::Display for ImportBenchReport {
    /// The report as `terrane bench` prints it without `--json`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{} points to {}² samples, {} threads",
            self.points, self.grid, self.threads
        )?;
        for (name, x) in [
            ("natural neighbour", &self.natural_neighbor),
            ("barycentric", &self.barycentric),
        ] {
            writeln!(
            f,
            "{name}: triangulate {:.0} ms, interpolate {:.0} ms, total {:.0} ms, {} triangles, max error {:.3} m, rms {:.4} m",
                x.triangulate_ms, x.interpolate_ms, x.total_ms, x.triangles, x.max_error_m, x.rms_error_m
            )?;
        }
        Ok(())
    }
}
