//! A BLAS over a regular height grid (one terrain chunk).
//!
//! The primitives are the grid's cells, two triangles each, split exactly as the
//! heightfield is drawn: `(x,z),(x+1,z),(x+1,z+1)` and `(x,z),(x+1,z+1),(x,z+1)`. The
//! tree is built by the same binned SAH as [`Blas`](super::Blas), splitting across x and
//! z only, so every leaf is a rectangle of cells. Triangles are not stored: a leaf test
//! reads the cells' heights and runs the same watertight test on the cells of its
//! rectangle that the ray's footprint can cross (row by row, each row's column range
//! widened by a bound on the f32 rounding, so no cell the exact ray crosses is skipped).
//! That is about 25 bytes per cell instead of about 110 for a stored triangle soup, so
//! the whole 1025² terrain's trees fit in a few megabytes of cache.
//!
//! This file is over 800 lines on purpose: the build, the three traversals and the
//! refit share the leaf encoding and the rounding bounds that make the cell walk exact,
//! and keeping them side by side is what keeps them in step.

use super::blas::BlasHit;
use super::build::build_tree_on;
use super::grid_wide::{CellDir, CellRay, CellRect, GridWide};
use super::node::{sah_cost, tree_depth, BvhNode};
use super::params::{BuildParams, BvhError};
use super::query::outward_f32;
use super::ray::BoxRay;
use super::traverse::{walk, walk_binary, walk_boxes};
use super::validate::{refit_nodes, validate_nodes};
use super::wide::walk_lanes;
use crate::math::Ray;
use crate::spatial::triangle::WatertightRay;
use crate::spatial::triangle_box::triangle_overlaps_box;
use glam::{DVec3, Vec3};

/// Largest grid side in cells (the wide form stores cell coordinates in bytes).
pub(crate) const MAX_GRID_SIDE: u32 = 256;

/// A BLAS over a `w × h`-cell height grid in a local f32 frame.
#[derive(Clone, Debug, Default)]
pub(crate) struct GridBlas {
    w: u32,
    h: u32,
    /// Vertex x of each column `0..=w`.
    xs: Vec<f32>,
    /// Vertex z of each row `0..=h`.
    zs: Vec<f32>,
    /// Vertex heights, `(w + 1) × (h + 1)`, row by row.
    ys: Vec<f32>,
    /// Column and row per unit x and z (the grid is uniform).
    inv_step: [f32; 2],
    nodes: Vec<BvhNode>,
    /// Cells in leaf order, `x | z << 16`, ascending within each leaf (so a leaf's first
    /// and last cells are the corners of its rectangle).
    cells: Vec<u32>,
    wide: GridWide,
    params: BuildParams,
    built_cost: f32,
    /// Largest coordinate magnitude in the root box (for the rounding slack).
    extent: f32,
}

/// A leaf's cell rectangle `[x0, x1) × [z0, z1)`.
#[derive(Clone, Copy, Debug)]
struct Rect {
    x0: u32,
    z0: u32,
    x1: u32,
    z1: u32,
}

/// Shrink `[t0, t1]` to where `o + d·t` lies in `[a, b]` (`inv` = 1/d, unused when
/// `d == 0`); false when nothing is left.
#[inline(always)]
fn clip(o: f32, d: f32, inv: f32, a: f32, b: f32, t0: &mut f32, t1: &mut f32) -> bool {
    if d == 0.0 {
        return o >= a && o <= b && *t0 <= *t1;
    }
    let (ta, tb) = ((a - o) * inv, (b - o) * inv);
    *t0 = max(*t0, min(ta, tb));
    *t1 = min(*t1, max(ta, tb));
    *t0 <= *t1
}

/// The range of `o + d·t` over `[t0, t1]` (both finite unless `d == 0`).
#[inline(always)]
fn span(o: f32, d: f32, t0: f32, t1: f32) -> (f32, f32) {
    if d == 0.0 {
        return (o, o);
    }
    let (a, b) = (o + d * t0, o + d * t1);
    (min(a, b), max(a, b))
}

/// Minimum of two values that are never NaN here (one `minss`, unlike `f32::min`).
#[inline(always)]
fn min(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// Maximum of two values that are never NaN here.
#[inline(always)]
fn max(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

impl GridBlas {
    /// Build over a grid with vertex columns at `xs` (`w + 1`) and rows at `zs`
    /// (`h + 1`), both starting at 0 and `spacing` metres apart (within a relative
    /// 1e-3), and heights `ys` (`(w + 1) × (h + 1)`, row by row). `params.max_leaf`
    /// counts cells (at most 64).
    pub(crate) fn build(
        xs: Vec<f32>,
        zs: Vec<f32>,
        ys: Vec<f32>,
        spacing: f32,
        params: BuildParams,
    ) -> Result<Self, BvhError> {
        params.check()?;
        if params.max_leaf > 64 {
            return Err(BvhError::Params("a height grid's max_leaf must be <= 64"));
        }
        let (w, h) = (xs.len().saturating_sub(1), zs.len().saturating_sub(1));
        if w == 0 || h == 0 || w.max(h) > MAX_GRID_SIDE as usize {
            return Err(BvhError::Params("height grid sides must be 1..=256 cells"));
        }
        if ys.len() != (w + 1) * (h + 1) {
            return Err(BvhError::Params(
                "height grid needs (w + 1) × (h + 1) heights",
            ));
        }
        let uniform = |v: &[f32]| {
            v[0] == 0.0
                && v.windows(2).all(|p| p[0] < p[1])
                && v.iter()
                    .enumerate()
                    .all(|(i, &x)| (x - i as f32 * spacing).abs() <= spacing * 1e-3)
        };
        if !(spacing.is_finite()
            && spacing > 0.0
            && xs.iter().chain(&zs).all(|v| v.is_finite())
            && uniform(&xs)
            && uniform(&zs))
        {
            return Err(BvhError::Params(
                "height grid columns and rows must start at 0, `spacing` apart",
            ));
        }
        if let Some(i) = ys.iter().position(|y| !y.is_finite()) {
            return Err(BvhError::NonFinite(i));
        }
        let inv_step = [1.0 / spacing; 2];
        let mut g = GridBlas {
            w: w as u32,
            h: h as u32,
            xs,
            zs,
            ys,
            inv_step,
            params,
            ..Self::default()
        };
        let all: Vec<u32> = (0..h as u32)
            .flat_map(|z| (0..w as u32).map(move |x| x | z << 16))
            .collect();
        let (nodes, order) = build_tree_on(
            all.iter().map(|&c| g.cell_box(c)),
            &params,
            [true, false, true],
        );
        g.cells = order.iter().map(|&i| all[i as usize]).collect();
        for n in nodes.iter().filter(|n| n.is_leaf()) {
            let (first, count) = n.leaf_range();
            g.cells[first..first + count].sort_unstable_by_key(|&c| (c >> 16, c & 0xFFFF));
        }
        let rects = GridWide::binary_rects(&nodes, |first, count| {
            let r = g.leaf_rect(first, count);
            CellRect {
                x0: r.x0,
                z0: r.z0,
                x1: r.x1 - 1,
                z1: r.z1 - 1,
            }
        });
        g.wide = GridWide::from_binary(&nodes, &rects)
            .ok_or(BvhError::Params("height grid too large for its wide form"))?;
        g.nodes = nodes;
        g.extent = g.root_extent();
        g.built_cost = g.sah_cost();
        Ok(g)
    }

    /// The binary node array.
    pub(crate) fn nodes(&self) -> &[BvhNode] {
        &self.nodes
    }

    /// Levels of the binary tree.
    pub(crate) fn depth(&self) -> u32 {
        tree_depth(&self.nodes)
    }

    /// Triangles (two per cell).
    pub(crate) fn triangle_count(&self) -> usize {
        self.cells.len() * 2
    }

    /// Bytes of nodes, wide form, cell order and vertex data.
    pub(crate) fn memory_bytes(&self) -> usize {
        self.nodes.len() * 32
            + self.wide.memory_bytes()
            + (self.cells.len() + self.xs.len() + self.zs.len() + self.ys.len()) * 4
    }

    /// Root box.
    pub(crate) fn bounds(&self) -> Option<(Vec3, Vec3)> {
        self.nodes.first().map(|n| (n.min_v(), n.max_v()))
    }

    fn root_extent(&self) -> f32 {
        self.bounds()
            .map_or(0.0, |(lo, hi)| lo.abs().max(hi.abs()).max_element())
    }

    /// SAH cost now (leaf cost counts cells).
    pub(crate) fn sah_cost(&self) -> f32 {
        sah_cost(&self.nodes, &self.params)
    }

    /// SAH cost after the build.
    pub(crate) fn built_sah_cost(&self) -> f32 {
        self.built_cost
    }

    #[inline(always)]
    fn y(&self, x: u32, z: u32) -> f32 {
        self.ys[(z * (self.w + 1) + x) as usize]
    }

    /// Vertex `(x, z)` of the grid.
    #[inline(always)]
    fn vertex(&self, x: u32, z: u32) -> Vec3 {
        Vec3::new(self.xs[x as usize], self.y(x, z), self.zs[z as usize])
    }

    /// The two triangles of cell `(x, z)`.
    #[inline(always)]
    fn cell_triangles(&self, x: u32, z: u32) -> [[Vec3; 3]; 2] {
        let (a, b) = (self.vertex(x, z), self.vertex(x + 1, z));
        let (c, d) = (self.vertex(x + 1, z + 1), self.vertex(x, z + 1));
        [[a, b, c], [a, c, d]]
    }

    /// Vertices of triangle `id` (`2 · (z · w + x) + k`).
    pub(crate) fn triangle(&self, id: u32) -> [Vec3; 3] {
        let cell = id / 2;
        self.cell_triangles(cell % self.w, cell / self.w)[(id % 2) as usize]
    }

    fn cell_box(&self, c: u32) -> (Vec3, Vec3) {
        self.rect_box(Rect {
            x0: c & 0xFFFF,
            z0: c >> 16,
            x1: (c & 0xFFFF) + 1,
            z1: (c >> 16) + 1,
        })
    }

    /// Box of the vertices of a cell rectangle.
    fn rect_box(&self, r: Rect) -> (Vec3, Vec3) {
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for z in r.z0..=r.z1 {
            let row = (z * (self.w + 1)) as usize;
            for &y in &self.ys[row + r.x0 as usize..=row + r.x1 as usize] {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
        (
            Vec3::new(self.xs[r.x0 as usize], lo, self.zs[r.z0 as usize]),
            Vec3::new(self.xs[r.x1 as usize], hi, self.zs[r.z1 as usize]),
        )
    }

    #[inline(always)]
    fn leaf_rect(&self, first: usize, count: usize) -> Rect {
        let (a, b) = (self.cells[first], self.cells[first + count - 1]);
        Rect {
            x0: a & 0xFFFF,
            z0: a >> 16,
            x1: (b & 0xFFFF) + 1,
            z1: (b >> 16) + 1,
        }
    }

    /// Test the cells of leaf rectangle `r` that the ray can cross within
    /// `[t_min, *t_max]`, rows and columns in the ray's order: a cell is skipped when its
    /// footprint (widened by the slack) is not crossed or the ray passes wholly above or
    /// below its four heights there; the others get the watertight test of both
    /// triangles. Closest hit (`ANY = false`): keeps the nearest in `best` (lower
    /// triangle id at equal `t`), shrinking `t_max`. `ANY`: returns true at the first hit.
    #[inline(always)]
    fn leaf_scan<const ANY: bool>(
        &self,
        r: Rect,
        q: &GridRay,
        t_min: f32,
        best: &mut Option<BlasHit>,
        t_max: &mut f32,
    ) -> bool {
        let (o, d, inv, s) = (q.org, q.dir.dir, q.dir.inv, q.slack);
        let (xs, zs) = (&self.xs, &self.zs);
        let (mut t0, mut t1) = (t_min, *t_max);
        if !clip(
            o.x,
            d.x,
            inv.x,
            xs[r.x0 as usize] - s,
            xs[r.x1 as usize] + s,
            &mut t0,
            &mut t1,
        ) || !clip(
            o.z,
            d.z,
            inv.z,
            zs[r.z0 as usize] - s,
            zs[r.z1 as usize] + s,
            &mut t0,
            &mut t1,
        ) {
            return false;
        }
        // Truncation is floor for v >= 0; `as` saturates (negative and NaN to 0); the
        // clamp keeps the cell inside the rectangle.
        let cell_of = |v: f32, inv_step: f32, lo: u32, hi: u32| -> u32 {
            ((v * inv_step) as u32).clamp(lo, hi - 1)
        };
        let (za, zb) = span(o.z, d.z, t0, t1);
        let r0 = cell_of(za - s, self.inv_step[1], r.z0, r.z1);
        let r1 = cell_of(zb + s, self.inv_step[1], r.z0, r.z1);
        let row = self.w + 1;
        for i in 0..=r1 - r0 {
            let z = if d.z < 0.0 { r1 - i } else { r0 + i };
            let (mut ta, mut tb) = (t0, min(t1, *t_max));
            if !clip(
                o.z,
                d.z,
                inv.z,
                zs[z as usize] - s,
                zs[z as usize + 1] + s,
                &mut ta,
                &mut tb,
            ) {
                continue;
            }
            let (xa, xb) = span(o.x, d.x, ta, tb);
            let c0 = cell_of(xa - s, self.inv_step[0], r.x0, r.x1);
            let c1 = cell_of(xb + s, self.inv_step[0], r.x0, r.x1);
            let (za, zb) = (zs[z as usize], zs[z as usize + 1]);
            for j in 0..=c1 - c0 {
                let x = if d.x < 0.0 { c1 - j } else { c0 + j };
                let (mut tc0, mut tc1) = (ta, min(tb, *t_max));
                let (xa, xb) = (xs[x as usize], xs[x as usize + 1]);
                if !clip(o.x, d.x, inv.x, xa - s, xb + s, &mut tc0, &mut tc1) {
                    continue;
                }
                let i00 = (z * row + x) as usize;
                let (y00, y10) = (self.ys[i00], self.ys[i00 + 1]);
                let (y01, y11) = (self.ys[i00 + row as usize], self.ys[i00 + row as usize + 1]);
                let (ya, yb) = span(o.y, d.y, tc0, tc1);
                if ya > max(max(y00, y10), max(y01, y11)) + s
                    || yb < min(min(y00, y10), min(y01, y11)) - s
                {
                    continue;
                }
                let (a, b) = (Vec3::new(xa, y00, za), Vec3::new(xb, y10, za));
                let (c, dd) = (Vec3::new(xb, y11, zb), Vec3::new(xa, y01, zb));
                for (k, (v1, v2)) in [(b, c), (c, dd)].into_iter().enumerate() {
                    if let Some(h) = q.wt.intersect(a, v1, v2, t_min, *t_max) {
                        if ANY {
                            return true;
                        }
                        let tri = 2 * (z * self.w + x) + k as u32;
                        // Equal t (a shared edge): keep the lower triangle id.
                        if h.t < *t_max || best.is_none_or(|b| tri < b.triangle) {
                            *t_max = h.t;
                            *best = Some(BlasHit {
                                t: h.t,
                                u: h.u,
                                v: h.v,
                                triangle: tri,
                                slot: tri,
                            });
                        }
                    }
                }
            }
        }
        false
    }

    /// Closest hit of `ray` (in this grid's frame; `dir` made from its direction with
    /// this grid's spacing) along skip indices, or near-first with a stack.
    pub(crate) fn closest_binary(
        &self,
        ray: &Ray,
        dir: &GridDir,
        near_first: bool,
    ) -> Option<BlasHit> {
        let q = GridRay::new(ray, dir, self);
        let br = BoxRay::new(ray);
        let mut best = None;
        let mut t_max = ray.t_max;
        let mut leaf = |n: &BvhNode, t_max: &mut f32| {
            let (first, count) = n.leaf_range();
            let r = self.leaf_rect(first, count);
            self.leaf_scan::<false>(r, &q, ray.t_min, &mut best, t_max);
            false
        };
        walk_binary(
            &self.nodes,
            &br,
            ray.t_min,
            &mut t_max,
            near_first,
            &mut leaf,
        );
        best
    }

    /// Closest hit through the 4-wide form (same contract as [`GridBlas::closest_binary`]).
    #[inline]
    pub(crate) fn closest_wide(&self, ray: &Ray, dir: &GridDir) -> Option<BlasHit> {
        let q = GridRay::new(ray, dir, self);
        let mut best = None;
        let mut t_max = ray.t_max;
        let cr = CellRay::new(ray.origin, &dir.cell, self.inv_step, q.slack);
        walk_lanes(
            self.wide.nodes(),
            &cr,
            ray.t_min,
            &mut t_max,
            &mut |code, t_max| {
                let r = CellRect::unpack(code);
                let rect = Rect {
                    x0: r.x0,
                    z0: r.z0,
                    x1: r.x1 + 1,
                    z1: r.z1 + 1,
                };
                self.leaf_scan::<false>(rect, &q, ray.t_min, &mut best, t_max);
                false
            },
            // Prefetching a leaf's height rows measured no faster.
            |_| {},
        );
        best
    }

    /// Whether anything is hit within the ray's interval (stops at the first hit).
    pub(crate) fn any(&self, ray: &Ray, dir: &GridDir) -> bool {
        let q = GridRay::new(ray, dir, self);
        let br = BoxRay::new(ray);
        let mut t_max = ray.t_max;
        let mut none = None;
        walk(
            &self.nodes,
            0,
            &br,
            ray.t_min,
            &mut t_max,
            &mut |n, t_max| {
                let (first, count) = n.leaf_range();
                let r = self.leaf_rect(first, count);
                self.leaf_scan::<true>(r, &q, ray.t_min, &mut none, t_max)
            },
        )
    }

    /// Call `f(triangle id, vertices)` for every triangle that overlaps the f64 box
    /// `[min, max]` (exact test), in leaf order.
    pub(crate) fn for_each_in_box(
        &self,
        min: DVec3,
        max: DVec3,
        mut f: impl FnMut(u32, &[Vec3; 3]),
    ) {
        let (cmin, cmax) = outward_f32(min, max);
        if !(cmin.cmple(cmax).all()) {
            return;
        }
        walk_boxes(&self.nodes, cmin, cmax, |first, count| {
            let r = self.leaf_rect(first, count);
            for z in r.z0..r.z1 {
                if self.zs[z as usize] > cmax.z || self.zs[z as usize + 1] < cmin.z {
                    continue;
                }
                for x in r.x0..r.x1 {
                    if self.xs[x as usize] > cmax.x || self.xs[x as usize + 1] < cmin.x {
                        continue;
                    }
                    for (k, t) in self.cell_triangles(x, z).iter().enumerate() {
                        if triangle_overlaps_box(t.map(|v| v.as_dvec3()), min, max) {
                            f(2 * (z * self.w + x) + k as u32, t);
                        }
                    }
                }
            }
        });
    }

    /// Set the heights of the samples `[x0, x1] × [z0, z1]` (grid vertex coordinates,
    /// inclusive, clamped to the grid) from `height(x, z)` and refit every box
    /// bottom-up (the topology is kept). Errors for a non-finite height (then nothing is
    /// changed).
    pub(crate) fn set_heights(
        &mut self,
        (x0, z0, x1, z1): (u32, u32, u32, u32),
        height: impl Fn(u32, u32) -> f32,
    ) -> Result<(), BvhError> {
        let (x1, z1) = (x1.min(self.w), z1.min(self.h));
        let rows = z0..=z1;
        for z in rows.clone() {
            for x in x0..=x1 {
                if !height(x, z).is_finite() {
                    return Err(BvhError::NonFinite((z * (self.w + 1) + x) as usize));
                }
            }
        }
        for z in rows {
            for x in x0..=x1 {
                self.ys[(z * (self.w + 1) + x) as usize] = height(x, z);
            }
        }
        let mut nodes = std::mem::take(&mut self.nodes);
        let this = &*self;
        refit_nodes(&mut nodes, |first, count| {
            this.rect_box(this.leaf_rect(first, count))
        });
        self.nodes = nodes;
        self.extent = self.root_extent();
        self.wide.refit(&self.nodes);
        Ok(())
    }

    /// Check the tree (see [`validate_nodes`]), that the leaves hold every cell once as
    /// a rectangle in row order, and the wide form.
    pub(crate) fn validate(&self) -> Result<(), String> {
        let (w, h) = (self.w, self.h);
        if self.cells.len() != (w * h) as usize || self.ys.len() != ((w + 1) * (h + 1)) as usize {
            return Err("grid sizes inconsistent".into());
        }
        if self.cells.iter().any(|&c| c & 0xFFFF >= w || c >> 16 >= h) {
            return Err("cell outside the grid".into());
        }
        validate_nodes(&self.nodes, self.cells.len(), |k| {
            self.cell_box(self.cells[k])
        })?;
        for (i, n) in self.nodes.iter().enumerate().filter(|(_, n)| n.is_leaf()) {
            let (first, count) = n.leaf_range();
            let r = self.leaf_rect(first, count);
            let want = (r.z0..r.z1).flat_map(|z| (r.x0..r.x1).map(move |x| x | z << 16));
            if r.x1 <= r.x0
                || r.z1 <= r.z0
                || !want.eq(self.cells[first..first + count].iter().copied())
            {
                return Err(format!("leaf {i}: cells are not a rectangle in row order"));
            }
            let (lo, hi) = self.rect_box(r);
            let (nlo, nhi) = (n.min_v(), n.max_v());
            if !(nlo.cmple(lo).all() && nhi.cmpge(hi).all()) {
                return Err(format!("leaf {i} does not contain its cells"));
            }
        }
        self.wide
            .validate(&self.nodes, &self.xs, &self.zs)
            .map_err(|e| format!("wide form: {e}"))
    }
}

/// Direction-only constants of a ray for height grids of one spacing: made once per
/// ray and shared by every grid (chunk) it visits, whose frames differ by translation.
#[derive(Clone, Copy, Debug)]
pub(crate) struct GridDir {
    dir: Vec3,
    /// 1/dir (infinite in zero lanes, where it is never used).
    inv: Vec3,
    /// The watertight test's constants (origin set per grid).
    wt: WatertightRay,
    /// The direction in cell units for the wide nodes' test.
    cell: CellDir,
}

impl GridDir {
    /// For a valid ray direction and grids `spacing` metres per cell.
    pub(crate) fn new(ray: &Ray, spacing: f32) -> Self {
        Self {
            dir: ray.dir,
            inv: ray.dir.recip(),
            wt: WatertightRay::new(ray),
            cell: CellDir::new(ray.dir, [1.0 / spacing; 2]),
        }
    }
}

/// Per-grid constants: the ray's origin in the grid's frame and the rounding slack.
struct GridRay<'a> {
    org: Vec3,
    dir: &'a GridDir,
    /// Metres by which cell bounds are widened: a bound on the f32 rounding of points
    /// `org + dir·t` within the grid's box, with a wide margin.
    slack: f32,
    wt: WatertightRay,
}

impl<'a> GridRay<'a> {
    #[inline(always)]
    fn new(ray: &Ray, dir: &'a GridDir, g: &GridBlas) -> Self {
        let ext = g.extent;
        Self {
            org: ray.origin,
            dir,
            slack: (ray.origin.abs().max_element() + ext) * 1e-6 + 1e-6,
            wt: dir.wt.with_origin(ray.origin),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// A `w × h` grid with spacing `sp` and rough heights.
    fn grid(rng: &mut SplitMix64, w: u32, h: u32, sp: f32, leaf: u32) -> GridBlas {
        let xs = (0..=w).map(|i| i as f32 * sp).collect();
        let zs = (0..=h).map(|i| i as f32 * sp).collect();
        let ys = (0..(w + 1) * (h + 1))
            .map(|_| {
                // Flat patches (shared heights) and rough ones.
                if rng.next_f64() < 0.3 {
                    2.0
                } else {
                    rng.range_f32(-3.0, 6.0)
                }
            })
            .collect();
        let params = BuildParams {
            max_leaf: leaf,
            ..BuildParams::default()
        };
        GridBlas::build(xs, zs, ys, sp, params).unwrap()
    }

    /// Closest hit over every triangle with the same watertight test (lowest id at
    /// equal t): what the accelerated walks must return exactly.
    fn brute(g: &GridBlas, ray: &Ray) -> Option<(f32, u32)> {
        let wt = WatertightRay::new(ray);
        let mut best: Option<(f32, u32)> = None;
        for id in 0..g.triangle_count() as u32 {
            let [a, b, c] = g.triangle(id);
            if let Some(h) = wt.intersect(a, b, c, ray.t_min, ray.t_max) {
                if best.is_none_or(|(t, _)| h.t < t) {
                    best = Some((h.t, id));
                }
            }
        }
        best
    }

    fn rays(rng: &mut SplitMix64, g: &GridBlas, n: usize) -> Vec<Ray> {
        let (ex, ez) = (g.xs[g.w as usize], g.zs[g.h as usize]);
        let sp = g.xs[1];
        let mut v = Vec::new();
        for i in 0..n {
            let (o, d) = match i % 6 {
                // From above towards a random point.
                0 => {
                    let o = Vec3::new(
                        rng.range_f32(-5.0, ex + 5.0),
                        rng.range_f32(8.0, 40.0),
                        rng.range_f32(-5.0, ez + 5.0),
                    );
                    let to = Vec3::new(rng.range_f32(0.0, ex), 0.0, rng.range_f32(0.0, ez));
                    (o, to - o)
                }
                // Grazing, nearly horizontal.
                1 => {
                    let o = Vec3::new(-2.0, rng.range_f32(-1.0, 5.0), rng.range_f32(0.0, ez));
                    (
                        o,
                        Vec3::new(1.0, rng.range_f32(-0.05, 0.02), rng.range_f32(-0.5, 0.5)),
                    )
                }
                // Vertical through a grid vertex or along a cell edge.
                2 => {
                    let x = rng.range_u32(0, g.w + 1) as f32 * sp;
                    let z = if rng.next_f64() < 0.5 {
                        rng.range_u32(0, g.h + 1) as f32 * sp
                    } else {
                        rng.range_f32(0.0, ez)
                    };
                    (Vec3::new(x, 50.0, z), Vec3::NEG_Y)
                }
                // In a vertical plane along a grid line (x or z constant), descending.
                3 => {
                    let down = -rng.range_f32(0.2, 2.0);
                    if rng.next_f64() < 0.5 {
                        let x = rng.range_u32(0, g.w + 1) as f32 * sp;
                        (Vec3::new(x, 20.0, -3.0), Vec3::new(0.0, down, 1.0))
                    } else {
                        let z = rng.range_u32(0, g.h + 1) as f32 * sp;
                        (Vec3::new(ex + 3.0, 20.0, z), Vec3::new(-1.0, down, 0.0))
                    }
                }
                // Along a cell diagonal through vertices.
                4 => {
                    let z = rng.range_u32(0, g.h) as f32 * sp;
                    (
                        Vec3::new(-sp, 10.0, z - sp),
                        Vec3::new(sp, -rng.range_f32(0.1, 1.5), sp),
                    )
                }
                // Starting below the surface, any direction.
                _ => {
                    let o = Vec3::new(rng.range_f32(0.0, ex), -1.0, rng.range_f32(0.0, ez));
                    let d = Vec3::new(
                        rng.range_f32(-1.0, 1.0),
                        rng.range_f32(-0.2, 1.0),
                        rng.range_f32(-1.0, 1.0),
                    );
                    (o, d)
                }
            };
            let t_max = if i % 5 == 0 {
                rng.range_f32(0.5, 30.0)
            } else {
                f32::INFINITY
            };
            if let Ok(r) = Ray::with_interval(o, d, 0.0, t_max) {
                v.push(r);
            }
        }
        v
    }

    fn check(g: &GridBlas, rays: &[Ray], sp: f32) -> usize {
        let mut hits = 0;
        for r in rays {
            let want = brute(g, r);
            let dir = GridDir::new(r, sp);
            let key = |h: Option<BlasHit>| h.map(|h| (h.t, h.triangle));
            assert_eq!(key(g.closest_wide(r, &dir)), want, "wide {r:?}");
            assert_eq!(
                key(g.closest_binary(r, &dir, false)),
                want,
                "stackless {r:?}"
            );
            assert_eq!(key(g.closest_binary(r, &dir, true)), want, "stack {r:?}");
            assert_eq!(g.any(r, &dir), want.is_some(), "any {r:?}");
            hits += want.is_some() as usize;
        }
        hits
    }

    #[test]
    fn walks_equal_brute_force_exactly() {
        let mut rng = SplitMix64::new(21);
        let mut hits = 0;
        for (w, h, sp, leaf) in [
            (1, 1, 1.0, 1),
            (7, 3, 0.5, 1),
            (16, 16, 1.0, 4),
            (33, 20, 2.0, 7),
            (64, 64, 1.0, 32),
            (40, 9, 0.25, 64),
        ] {
            let g = grid(&mut rng, w, h, sp, leaf);
            g.validate().unwrap();
            let rays = rays(&mut rng, &g, 600);
            hits += check(&g, &rays, sp);
        }
        assert!(hits > 1500, "{hits}");
    }

    #[test]
    fn edits_refit_and_match_brute_force() {
        let mut rng = SplitMix64::new(22);
        let mut g = grid(&mut rng, 48, 40, 1.0, 16);
        let built = g.sah_cost();
        for _ in 0..20 {
            let (x0, z0) = (rng.range_u32(0, 49), rng.range_u32(0, 41));
            let (x1, z1) = (x0 + rng.range_u32(0, 10), z0 + rng.range_u32(0, 10));
            let bump = rng.range_f32(-8.0, 12.0);
            g.set_heights((x0, z0, x1, z1), |x, z| bump + (x + z) as f32 * 0.1)
                .unwrap();
            g.validate().unwrap();
            let rays = rays(&mut rng, &g, 60);
            check(&g, &rays, 1.0);
        }
        assert!(g.sah_cost() != built);
        // A NaN height is refused and changes nothing.
        let before = g.ys.clone();
        assert!(g.set_heights((0, 0, 5, 5), |_, _| f32::NAN).is_err());
        assert_eq!(g.ys, before);
        g.validate().unwrap();
    }

    #[test]
    fn validate_catches_damage() {
        let mut rng = SplitMix64::new(23);
        let g = grid(&mut rng, 20, 20, 1.0, 8);
        g.validate().unwrap();
        // A height raised without a refit leaves its leaf box short.
        let mut bad = g.clone();
        bad.ys[30] += 100.0;
        assert!(bad.validate().is_err());
        // A shrunken node box.
        let mut bad = g.clone();
        let leaf = bad.nodes.iter().position(|n| n.is_leaf()).unwrap();
        bad.nodes[leaf].max[1] -= 1.0;
        assert!(bad.validate().is_err());
        // Two leaves' cells swapped: no longer rectangles in row order.
        let mut bad = g.clone();
        let n = bad.cells.len();
        bad.cells.swap(0, n - 1);
        assert!(bad.validate().is_err());
        // A binary node widened inside its parent (still a valid binary tree), so the
        // wide form's copy of its height range is stale.
        let mut bad = g.clone();
        let root = bad.nodes[0];
        let i = (1..bad.nodes.len())
            .find(|&i| bad.nodes[i].min[1] > root.min[1] || bad.nodes[i].max[1] < root.max[1])
            .unwrap();
        bad.nodes[i].min[1] = root.min[1];
        bad.nodes[i].max[1] = root.max[1];
        let err = bad.validate().unwrap_err();
        assert!(err.contains("wide form"), "{err}");
    }

    #[test]
    fn bad_grids_are_errors() {
        let p = BuildParams::default();
        let line = |n: u32, sp: f32| (0..=n).map(|i| i as f32 * sp).collect::<Vec<_>>();
        let ys = |w: u32, h: u32| vec![0.0; ((w + 1) * (h + 1)) as usize];
        assert!(GridBlas::build(line(4, 1.0), line(4, 1.0), ys(4, 4), 1.0, p).is_ok());
        // Empty, too large, wrong height count, non-uniform, NaN height, bad leaf.
        assert!(GridBlas::build(vec![0.0], line(4, 1.0), vec![0.0; 5], 1.0, p).is_err());
        assert!(GridBlas::build(line(257, 1.0), line(1, 1.0), ys(257, 1), 1.0, p).is_err());
        assert!(GridBlas::build(line(4, 1.0), line(4, 1.0), ys(4, 3), 1.0, p).is_err());
        assert!(GridBlas::build(line(4, 1.0), line(4, 2.0), ys(4, 4), 1.0, p).is_err());
        let mut nan = ys(4, 4);
        nan[7] = f32::NAN;
        assert!(GridBlas::build(line(4, 1.0), line(4, 1.0), nan, 1.0, p).is_err());
        let big_leaf = BuildParams { max_leaf: 65, ..p };
        assert!(GridBlas::build(line(4, 1.0), line(4, 1.0), ys(4, 4), 1.0, big_leaf).is_err());
        // The largest grid builds (one byte per cell coordinate in the wide form).
        let g = GridBlas::build(line(256, 1.0), line(256, 1.0), ys(256, 256), 1.0, p).unwrap();
        g.validate().unwrap();
    }
}
