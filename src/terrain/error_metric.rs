//! Geometric error of a coarse mesh against the full-resolution samples.
//!
//! A node at level `k` is drawn as a grid whose vertices are every `2^k`-th sample
//! (clamped to the heightfield's last row/column); each coarse cell is split along its
//! `(xa, za)`–`(xb, zb)` diagonal like the full-resolution cells. The error of a coarse
//! cell is the largest `|h(sample) − mesh(sample)|` over the samples in the closed cell.
//! Between samples both surfaces are piecewise linear on a common refinement whose
//! vertices are the samples (the coarse edges run along fine edges and diagonals), so
//! the maximum over samples is the maximum over the whole surface.

use crate::heightfield::{Heightfield, SampleRect};

/// Call `f(ci, cj, xa, za, xb, zb)` for each coarse cell of a node with cell rectangle
/// `(x0, z0, x1, z1)` at `level`: `(ci, cj)` is the coarse cell's index in the node,
/// `[xa, xb] × [za, zb]` its closed sample range. With `only`, just the cells whose
/// samples intersect that rectangle.
pub(crate) fn for_each_coarse_cell(
    (x0, z0, x1, z1): (u32, u32, u32, u32),
    level: u32,
    only: Option<SampleRect>,
    mut f: impl FnMut(u32, u32, u32, u32, u32, u32),
) {
    let step = 1u32 << level;
    let nx = (x1 - x0).div_ceil(step);
    let nz = (z1 - z0).div_ceil(step);
    let range = |a0: u32, n: u32, lo: u32, hi: u32| -> (u32, u32) {
        // Cells c with a0 + c·step <= hi and min(a0 + (c+1)·step, end) >= lo.
        if hi < a0 {
            return (1, 0);
        }
        let c_hi = ((hi - a0) / step).min(n - 1);
        let c_lo = if lo <= a0 {
            0
        } else {
            (lo - a0).div_ceil(step) - 1
        };
        (c_lo, c_hi)
    };
    let ((ci0, ci1), (cj0, cj1)) = match only {
        None => ((0, nx - 1), (0, nz - 1)),
        Some(r) => (range(x0, nx, r.x0, r.x1), range(z0, nz, r.z0, r.z1)),
    };
    if ci0 > ci1 || cj0 > cj1 {
        return;
    }
    for cj in cj0..=cj1 {
        let za = z0 + cj * step;
        let zb = (za + step).min(z1);
        for ci in ci0..=ci1 {
            let xa = x0 + ci * step;
            let xb = (xa + step).min(x1);
            f(ci, cj, xa, za, xb, zb);
        }
    }
}

/// Samples by grid position: a whole heightfield, or a window of one.
pub(crate) trait Samples {
    /// Sample `(x, z)` (grid coordinates).
    fn at(&self, x: u32, z: u32) -> f32;
    /// Row `z` from sample [`Samples::x_offset`] on.
    fn row_from(&self, z: u32) -> &[f32];
    /// Grid column of `row_from(z)[0]`.
    fn x_offset(&self) -> u32;
}

impl Samples for Heightfield {
    fn at(&self, x: u32, z: u32) -> f32 {
        self.get(x, z)
    }
    fn row_from(&self, z: u32) -> &[f32] {
        self.row(z)
    }
    fn x_offset(&self) -> u32 {
        0
    }
}

/// Samples `[x0, x0 + w) × [z0, …)` of a grid, row-major.
pub(crate) struct Window<'a> {
    pub x0: u32,
    pub z0: u32,
    pub w: u32,
    pub data: &'a [f32],
}

impl Samples for Window<'_> {
    fn at(&self, x: u32, z: u32) -> f32 {
        self.data[((z - self.z0) * self.w + x - self.x0) as usize]
    }
    fn row_from(&self, z: u32) -> &[f32] {
        &self.data[((z - self.z0) * self.w) as usize..][..self.w as usize]
    }
    fn x_offset(&self) -> u32 {
        self.x0
    }
}

/// Largest vertical distance (metres) between the samples of the closed cell
/// `[xa, xb] × [za, zb]` and the two triangles through its corners.
pub(crate) fn cell_error(hf: &impl Samples, xa: u32, za: u32, xb: u32, zb: u32) -> f32 {
    cell_error_in(hf, (xa, za, xb, zb), (xa, za, xb, zb))
}

/// As [`cell_error`], over the samples of `sub` only (a sub-rectangle of the cell).
/// The per-sample arithmetic is the same as for the whole cell, so the values agree
/// bit for bit with a full scan.
pub(crate) fn cell_error_in(
    hf: &impl Samples,
    (xa, za, xb, zb): (u32, u32, u32, u32),
    sub: (u32, u32, u32, u32),
) -> f32 {
    let corners = [hf.at(xa, za), hf.at(xb, za), hf.at(xa, zb), hf.at(xb, zb)];
    let off = hf.x_offset();
    cell_error_rows(corners, (xa, za, xb, zb), sub, off, |z| hf.row_from(z))
}

/// As [`cell_error_in`], with the cell's corner heights `[h(xa, za), h(xb, za),
/// h(xa, zb), h(xb, zb)]` given and the samples of row `z` from `row(z)` (index `i` is
/// sample `x_off + i`): the streamed quadtree build scans a cell's rows band by band
/// with this, and gets the same values bit for bit.
pub(crate) fn cell_error_rows<'a>(
    [h00, h10, h01, h11]: [f32; 4],
    (xa, za, xb, zb): (u32, u32, u32, u32),
    (sx0, sz0, sx1, sz1): (u32, u32, u32, u32),
    x_off: u32,
    row: impl Fn(u32) -> &'a [f32],
) -> f32 {
    let inv_w = 1.0 / (xb - xa) as f32;
    let inv_d = 1.0 / (zb - za) as f32;
    let mut err = 0f32;
    for z in sz0..=sz1 {
        let v = (z - za) as f32 * inv_d;
        let row = &row(z)[(sx0 - x_off) as usize..=(sx1 - x_off) as usize];
        for (i, &h) in row.iter().enumerate() {
            let u = (sx0 - xa + i as u32) as f32 * inv_w;
            let p = if u >= v {
                h00 + (h10 - h00) * u + (h11 - h10) * v
            } else {
                h00 + (h01 - h00) * v + (h11 - h01) * u
            };
            err = err.max((h - p).abs());
        }
    }
    err
}
