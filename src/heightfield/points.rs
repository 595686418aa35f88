//! Scattered elevation points to a grid: a Delaunay triangulation (`spade`) sampled at
//! every grid position by natural-neighbour (Sibson) or barycentric interpolation.
//!
//! Conventions: a point is `[x, y, h]`, x east, y north, h the height in metres. The
//! grid covers the points' bounding box (or given bounds) from its min x, with row 0
//! at max y (north) like a raster, so +Z runs south as in the GeoTIFF import; set
//! [`PointsOptions::north_up`] false for row 0 at min y instead. Grid positions outside
//! the convex hull of the points have no interpolant and are filled (nearest valid grid
//! sample by default) and counted.

use super::field::{check_size, check_spacing};
use super::fill::{fill_missing, Fill};
use super::{Heightfield, HeightfieldError, DEFAULT_MAX_SAMPLES};
use glam::DVec3;
use rayon::prelude::*;
use spade::handles::FixedVertexHandle;
use spade::{
    DelaunayTriangulation, FloatTriangulation, HasPosition, HintGenerator, Point2, Triangulation,
};
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How grid heights are interpolated from the triangulation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub enum Interpolation {
    /// Sibson's natural-neighbour interpolation: smooth except at the points, exact on
    /// planes. The default.
    #[default]
    NaturalNeighbor,
    /// Linear inside each Delaunay triangle: faster, creased along the edges, exact on
    /// planes.
    Barycentric,
}

/// How to grid scattered points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointsOptions {
    /// Grid spacing, metres (default 1).
    pub spacing: f32,
    /// Interpolation method (default natural neighbour).
    pub interpolation: Interpolation,
    /// How grid positions outside the points' convex hull are filled (default: the
    /// nearest grid sample inside it).
    pub outside: Fill,
    /// Grid extent `[min_x, min_y, max_x, max_y]` (default: the points' bounding box).
    /// Points outside it still shape the triangulation.
    pub bounds: Option<[f64; 4]>,
    /// Row 0 at max y (north, default) or at min y.
    pub north_up: bool,
    /// World position of sample (0, 0) at height 0 (default zero); see
    /// [`PointsOptions::use_geo_origin`].
    pub origin: DVec3,
    /// Put sample (0, 0) at its point coordinates instead: x = its x, z = −its y with
    /// `north_up` (+y otherwise). Default false.
    pub use_geo_origin: bool,
    /// Largest accepted `width × depth` (default [`DEFAULT_MAX_SAMPLES`]).
    pub max_samples: u64,
    /// Interpolation threads (0, the default: all available cores; at most 256 and one
    /// per row are used). The result does not depend on it.
    pub threads: usize,
}

impl Default for PointsOptions {
    fn default() -> Self {
        Self {
            spacing: 1.0,
            interpolation: Interpolation::NaturalNeighbor,
            outside: Fill::Nearest,
            bounds: None,
            north_up: true,
            origin: DVec3::ZERO,
            use_geo_origin: false,
            max_samples: DEFAULT_MAX_SAMPLES,
            threads: 0,
        }
    }
}

/// What gridding points found and did.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct PointsReport {
    /// Points given.
    pub points_in: u64,
    /// Points skipped because a coordinate or the height is NaN or infinite.
    pub non_finite_skipped: u64,
    /// Points skipped because they lie more than 10¹⁵ m from the grid (beyond what the
    /// triangulation's exact predicates accept).
    pub far_skipped: u64,
    /// Points at the exact (x, y) of an earlier point: merged into it, heights averaged.
    pub duplicates_merged: u64,
    /// Distinct points triangulated.
    pub points_used: u64,
    /// Triangles in the Delaunay triangulation.
    pub triangles: u64,
    /// Grid size.
    pub width: u32,
    /// Grid rows.
    pub depth: u32,
    /// Point coordinates (x, y) of sample (0, 0).
    pub geo_origin: [f64; 2],
    /// Grid samples outside the convex hull (filled as `outside` says).
    pub outside_hull: u64,
    /// The interpolation used.
    pub interpolation: Interpolation,
    /// Wall time to triangulate, ms.
    pub triangulate_ms: f64,
    /// Wall time to interpolate the grid (and fill), ms.
    pub interpolate_ms: f64,
}

/// How to read a text point file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PointsFormat {
    /// Zero-based columns of x, y and height (default `[0, 1, 2]`).
    pub columns: [usize; 3],
    /// Most points accepted (default 100 million), so a huge file is an error rather
    /// than an exhausted memory.
    pub max_points: u64,
}

impl Default for PointsFormat {
    fn default() -> Self {
        Self {
            columns: [0, 1, 2],
            max_points: 100_000_000,
        }
    }
}

/// Read `x, y, h` points from text: one point per line, fields separated by commas,
/// semicolons, tabs or spaces (whichever the line uses: a comma or semicolon if present,
/// else whitespace). Blank lines and lines starting with `#` are skipped, and so is a
/// first data line that is not numeric (a header). `nan` / `inf` parse (and are skipped
/// by [`Heightfield::from_points`], counted); anything else that is not a number is an
/// error naming the line.
pub fn read_points(
    reader: impl BufRead,
    format: &PointsFormat,
) -> Result<Vec<[f64; 3]>, HeightfieldError> {
    let mut out = Vec::new();
    let mut seen_data = false;
    let need = format.columns.iter().max().copied().unwrap_or(0);
    for (i, line) in reader.lines().enumerate() {
        let line_no = i as u64 + 1;
        let line = line.map_err(|e| HeightfieldError::Parse {
            line: line_no,
            message: e.to_string(),
        })?;
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = if t.contains(',') {
            t.split(',').map(str::trim).collect()
        } else if t.contains(';') {
            t.split(';').map(str::trim).collect()
        } else {
            t.split_whitespace().collect()
        };
        let parse = |c: usize| -> Result<f64, String> {
            let f = fields
                .get(c)
                .ok_or_else(|| format!("{} fields, column {c} needed", fields.len()))?;
            f.parse::<f64>()
                .map_err(|_| format!("column {c}: {f:?} is not a number"))
        };
        let p = (|| {
            Ok::<_, String>([
                parse(format.columns[0])?,
                parse(format.columns[1])?,
                parse(format.columns[2])?,
            ])
        })();
        match p {
            Ok(p) => {
                if out.len() as u64 >= format.max_points {
                    return Err(HeightfieldError::Parse {
                        line: line_no,
                        message: format!("more than {} points", format.max_points),
                    });
                }
                out.push(p);
                seen_data = true;
            }
            // A non-numeric first line is a header.
            Err(_) if !seen_data && fields.len() > need => seen_data = true,
            Err(message) => {
                return Err(HeightfieldError::Parse {
                    line: line_no,
                    message,
                })
            }
        }
    }
    Ok(out)
}

/// A triangulated point: position relative to the grid's min corner, metres.
struct Pt {
    x: f64,
    y: f64,
    h: f64,
}

impl HasPosition for Pt {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        Point2::new(self.x, self.y)
    }
}

thread_local! {
    /// The vertex the calling thread's last locate ended at.
    static LAST_VERTEX: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// Locate hints per thread: each interpolation thread walks from where its own last
/// query ended (its rows are contiguous), instead of from wherever another thread was,
/// which spade's shared last-used hint would give (measured: two threads were slower
/// than one with it). A stale index from another triangulation is allowed (spade
/// checks hints).
#[derive(Clone, Copy, Debug, Default)]
struct ThreadHint;

impl HintGenerator<f64> for ThreadHint {
    fn get_hint(&self, _: Point2<f64>) -> FixedVertexHandle {
        FixedVertexHandle::from_index(LAST_VERTEX.with(|c| c.get()))
    }
    fn notify_vertex_lookup(&self, vertex: FixedVertexHandle) {
        LAST_VERTEX.with(|c| c.set(vertex.index()));
    }
    fn notify_vertex_inserted(&mut self, vertex: FixedVertexHandle, _: Point2<f64>) {
        self.notify_vertex_lookup(vertex);
    }
    fn notify_vertex_removed(
        &mut self,
        _: Option<Point2<f64>>,
        _: FixedVertexHandle,
        _: Point2<f64>,
    ) {
        LAST_VERTEX.with(|c| c.set(0));
    }
    fn initialize_from_triangulation<TR, V>(_: &TR) -> Self
    where
        TR: Triangulation<Vertex = V>,
        V: HasPosition<Scalar = f64>,
    {
        ThreadHint
    }
}

type Tri = DelaunayTriangulation<Pt, (), (), (), ThreadHint>;

/// Coordinates within this of the grid are triangulated (spade's exact predicates take
/// magnitudes up to 2²⁰¹; this leaves room for their products).
const FAR: f64 = 1e15;

impl Heightfield {
    /// Read a text point file (see [`read_points`]) and grid it (see
    /// [`Heightfield::from_points`]).
    pub fn from_points_path(
        path: impl AsRef<Path>,
        format: &PointsFormat,
        opts: &PointsOptions,
    ) -> Result<(Self, PointsReport), HeightfieldError> {
        let path = path.as_ref();
        let file = std::fs::File::open(path).map_err(|source| HeightfieldError::Io {
            path: PathBuf::from(path),
            source,
        })?;
        let points = read_points(std::io::BufReader::new(file), format)?;
        Self::from_points(&points, opts)
    }

    /// Grid scattered `[x, y, h]` points (see the module docs for axes): Delaunay
    /// triangulation, then the chosen interpolation at every grid position.
    ///
    /// Points with a NaN or infinite value are skipped, points at the same (x, y) are
    /// merged (heights averaged), both counted in the report. Errors: fewer than three
    /// distinct usable points, all points on one line, a spacing or bounds that are not
    /// finite and positive, a grid over `max_samples` (checked before allocating), a
    /// non-finite fill value.
    pub fn from_points(
        points: &[[f64; 3]],
        opts: &PointsOptions,
    ) -> Result<(Self, PointsReport), HeightfieldError> {
        check_spacing(opts.spacing)?;
        let mut rep = PointsReport {
            points_in: points.len() as u64,
            interpolation: opts.interpolation,
            ..PointsReport::default()
        };
        let finite: Vec<[f64; 3]> = points
            .iter()
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .copied()
            .collect();
        rep.non_finite_skipped = rep.points_in - finite.len() as u64;
        let [x0, y0, x1, y1] = match opts.bounds {
            Some(b) => {
                if !(b.iter().all(|v| v.is_finite()) && b[0] < b[2] && b[1] < b[3]) {
                    return Err(HeightfieldError::InvalidParameter(format!(
                        "bounds {b:?} must be finite with min < max"
                    )));
                }
                b
            }
            None => {
                if finite.len() < 3 {
                    return Err(HeightfieldError::NoValidData(format!(
                        "{} finite points; at least three are needed",
                        finite.len()
                    )));
                }
                let mut b = [
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::NEG_INFINITY,
                ];
                for p in &finite {
                    b = [
                        b[0].min(p[0]),
                        b[1].min(p[1]),
                        b[2].max(p[0]),
                        b[3].max(p[1]),
                    ];
                }
                if !(b[0] < b[2] && b[1] < b[3]) {
                    return Err(HeightfieldError::NoValidData(
                        "all points lie on one line (no area to grid)".into(),
                    ));
                }
                b
            }
        };
        let s = opts.spacing as f64;
        // (A sample within 10⁻⁹ spacings of the far edge counts: rounding of hi − lo.)
        let cells = |lo: f64, hi: f64| ((hi - lo) / s + 1e-9).floor() + 1.0;
        let (w, d) = (cells(x0, x1), cells(y0, y1));
        if !(w.is_finite() && d.is_finite()) {
            return Err(HeightfieldError::InvalidParameter(format!(
                "spacing {s} m is too small for bounds {:?}",
                [x0, y0, x1, y1]
            )));
        }
        let (wu, du) = (w.min(u64::MAX as f64) as u64, d.min(u64::MAX as f64) as u64);
        check_size(wu, du, opts.max_samples)?;
        let (w, d) = (wu as u32, du as u32);
        rep.width = w;
        rep.depth = d;
        // Sample (0, 0)'s point coordinates; positions are taken relative to it.
        let (ox, oy) = (x0, if opts.north_up { y1 } else { y0 });
        rep.geo_origin = [ox, oy];

        // Relative coordinates (tiny magnitudes snapped to 0 for spade), far points
        // skipped, exact duplicates merged in a deterministic order.
        let snap = |v: f64| if v.abs() < 1e-30 { 0.0 } else { v };
        let mut rel: Vec<Pt> = Vec::with_capacity(finite.len());
        for p in &finite {
            let (x, y) = (snap(p[0] - ox), snap(p[1] - oy));
            if x.abs() > FAR || y.abs() > FAR {
                rep.far_skipped += 1;
                continue;
            }
            rel.push(Pt { x, y, h: p[2] });
        }
        rel.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        let mut merged: Vec<Pt> = Vec::with_capacity(rel.len());
        let mut count = 1.0f64;
        for p in rel {
            match merged.last_mut() {
                Some(q) if q.x == p.x && q.y == p.y => {
                    // Running mean of the merged heights.
                    count += 1.0;
                    q.h += (p.h - q.h) / count;
                    rep.duplicates_merged += 1;
                }
                _ => {
                    merged.push(p);
                    count = 1.0;
                }
            }
        }
        rep.points_used = merged.len() as u64;
        if merged.len() < 3 {
            return Err(HeightfieldError::NoValidData(format!(
                "{} distinct usable points; at least three are needed",
                merged.len()
            )));
        }
        let t0 = Instant::now();
        let tri = Tri::bulk_load(merged)
            .map_err(|e| HeightfieldError::InvalidParameter(format!("triangulation: {e:?}")))?;
        rep.triangulate_ms = t0.elapsed().as_secs_f64() * 1e3;
        if tri.num_inner_faces() == 0 {
            return Err(HeightfieldError::NoValidData(
                "all points lie on one line (no triangle to interpolate in)".into(),
            ));
        }
        rep.triangles = tri.num_inner_faces() as u64;
        // Nearly collinear points have triangles but almost no area: say so instead of
        // leaving every grid sample outside the hull.
        let hull: Vec<Point2<f64>> = tri.convex_hull().map(|e| e.from().position()).collect();
        let hull_area = 0.5
            * hull
                .iter()
                .zip(hull.iter().cycle().skip(1))
                .map(|(a, b)| a.x * b.y - b.x * a.y)
                .sum::<f64>()
                .abs();
        // Less than one grid cell, or under 0.01 % of the grid's area (a long survey
        // corridor 1 % as wide as long still passes).
        let box_area = (x1 - x0) * (y1 - y0);
        if hull_area < s * s || hull_area < 1e-4 * box_area {
            return Err(HeightfieldError::NoValidData(format!(
                "the {} points are nearly collinear: their convex hull covers {hull_area:.3e} m², \
                 {:.2e} of the {box_area:.3e} m² grid and {:.2e} grid cells of {s} m; \
                 nothing between them can be interpolated",
                rep.points_used,
                hull_area / box_area,
                hull_area / (s * s)
            )));
        }

        // Interpolate, rows split into bands across threads (each with its own
        // interpolator buffers; the triangulation is shared read-only).
        let t1 = Instant::now();
        let n = w as usize * d as usize;
        let mut heights = vec![0f32; n];
        let mut valid = vec![false; n];
        let threads = match opts.threads {
            0 => rayon::current_num_threads(),
            t => t,
        }
        .clamp(1, (d as usize).min(256));
        let rows_per = (d as usize).div_ceil(threads);
        let dir = if opts.north_up { -1.0 } else { 1.0 };
        let band = |z0: usize, hs: &mut [f32], ok: &mut [bool]| {
            let nn = tri.natural_neighbor();
            let bary = tri.barycentric();
            for (k, (hrow, okrow)) in hs
                .chunks_mut(w as usize)
                .zip(ok.chunks_mut(w as usize))
                .enumerate()
            {
                let y = dir * (z0 + k) as f64 * s;
                for (x, (h, ok)) in hrow.iter_mut().zip(okrow.iter_mut()).enumerate() {
                    let p = Point2::new(snap(x as f64 * s), snap(y));
                    let v = match opts.interpolation {
                        Interpolation::NaturalNeighbor => nn.interpolate(|v| v.data().h, p),
                        Interpolation::Barycentric => bary.interpolate(|v| v.data().h, p),
                    };
                    if let Some(v) = v {
                        *h = v as f32;
                        *ok = true;
                    }
                }
            }
        };
        // One band of rows per thread, each with its own interpolator buffers (the
        // triangulation is shared read-only); `opts.threads` sets the pool's size.
        let mut run = || {
            let chunk = rows_per * w as usize;
            heights
                .par_chunks_mut(chunk)
                .zip(valid.par_chunks_mut(chunk))
                .enumerate()
                .for_each(|(i, (hs, ok))| band(i * rows_per, hs, ok));
        };
        if opts.threads == 0 || opts.threads == rayon::current_num_threads() {
            run();
        } else {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .map_err(|e| HeightfieldError::InvalidParameter(format!("thread pool: {e}")))?
                .install(run);
        }
        if !valid.iter().any(|&v| v) {
            return Err(HeightfieldError::NoValidData(format!(
                "no grid sample at spacing {s} m lies inside the points' convex hull \
                 ({hull_area:.3e} m²: the points are nearly collinear or cover almost no area); \
                 use a finer spacing"
            )));
        }
        rep.outside_hull =
            fill_missing(&mut heights, &valid, w as usize, d as usize, opts.outside)?;
        rep.interpolate_ms = t1.elapsed().as_secs_f64() * 1e3;
        let mut origin = opts.origin;
        if opts.use_geo_origin {
            // z = −y with north up (z runs south), +y otherwise.
            origin = DVec3::new(ox, opts.origin.y, dir * oy);
        }
        let hf = Heightfield::new(w, d, opts.spacing, origin, heights)?;
        Ok((hf, rep))
    }
}
