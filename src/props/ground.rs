//! The heights under one prop chunk, gathered from the terrain's resident pages, and
//! the ground the rules read from them (bilinear height, slope).
//!
//! A chunk is a level-0 tile: tile `(tx, tz)` of `T × T` samples owns the cells whose
//! lower corner sample is in it, so its ground is the tile's samples plus the first
//! column and row of the next tiles. Every number is computed from global sample
//! indices, so the ground is the same however the source is tiled.

use crate::stream::{SourceInfo, TileKey};
use std::sync::Arc;

/// The samples `i0..i0 + w`, `j0..j0 + d` of level 0 (metres relative to the terrain
/// origin's height).
#[derive(Clone, Debug)]
pub(crate) struct Ground {
    i0: u32,
    j0: u32,
    w: u32,
    d: u32,
    heights: Vec<f32>,
}

/// The cell under a terrain-local point: sample indices of its lower corner and the
/// fractions, or `None` outside the terrain.
#[inline]
pub(crate) fn cell_of(
    x: f32,
    z: f32,
    spacing: f32,
    width: u32,
    depth: u32,
) -> Option<(u32, u32, f32, f32)> {
    let gx = x / spacing;
    let gz = z / spacing;
    let (fi, fj) = (gx.floor(), gz.floor());
    if !(fi >= 0.0 && fj >= 0.0 && fi < (width - 1) as f32 && fj < (depth - 1) as f32) {
        return None;
    }
    Some((fi as u32, fj as u32, gx - fi, gz - fj))
}

/// The level-0 sample span `[first, last]` a chunk's ground covers along one axis:
/// `n` samples, tiles of `t`.
pub(crate) fn chunk_span(k: u32, t: u32, n: u32) -> (u32, u32) {
    let first = k * t;
    (first, ((k + 1) * t).min(n - 1))
}

/// The level-0 tiles chunk `(tx, tz)` needs: its own and, where its span reaches into
/// them, the next ones along x, z and both.
pub(crate) fn chunk_tiles(info: &SourceInfo, tx: u32, tz: u32) -> Vec<TileKey> {
    let (t_w, t_h) = (info.tile_width, info.tile_height);
    let (_, x1) = chunk_span(tx, t_w, info.width);
    let (_, z1) = chunk_span(tz, t_h, info.depth);
    let mut out = Vec::with_capacity(4);
    for ttz in tz..=z1 / t_h {
        for ttx in tx..=x1 / t_w {
            out.push(TileKey {
                level: 0,
                tx: ttx,
                tz: ttz,
            });
        }
    }
    out
}

impl Ground {
    /// Gather chunk `(tx, tz)`'s samples with `get` (a resident page's samples, row
    /// major, `tile_width × tile_height`); `None` when a page is missing.
    pub(crate) fn gather(
        info: &SourceInfo,
        tx: u32,
        tz: u32,
        mut get: impl FnMut(TileKey) -> Option<Arc<[f32]>>,
    ) -> Option<Ground> {
        let (t_w, t_h) = (info.tile_width, info.tile_height);
        let (i0, i1) = chunk_span(tx, t_w, info.width);
        let (j0, j1) = chunk_span(tz, t_h, info.depth);
        let (w, d) = (i1 - i0 + 1, j1 - j0 + 1);
        let mut heights = vec![0f32; (w * d) as usize];
        for key in chunk_tiles(info, tx, tz) {
            let page = get(key)?;
            let (px0, pz0) = (key.tx * t_w, key.tz * t_h);
            let xs = i0.max(px0)..=i1.min(px0 + t_w - 1);
            for j in j0.max(pz0)..=j1.min(pz0 + t_h - 1) {
                let src = ((j - pz0) * t_w) as usize;
                let dst = ((j - j0) * w) as usize;
                for i in xs.clone() {
                    heights[dst + (i - i0) as usize] = page[src + (i - px0) as usize];
                }
            }
        }
        Some(Ground {
            i0,
            j0,
            w,
            d,
            heights,
        })
    }

    /// Heap bytes.
    pub(crate) fn memory_bytes(&self) -> u64 {
        (self.heights.capacity() * 4) as u64
    }

    /// Whether cell `(i, j)` is one of this ground's.
    pub(crate) fn has_cell(&self, i: u32, j: u32) -> bool {
        i >= self.i0 && j >= self.j0 && i + 1 < self.i0 + self.w && j + 1 < self.j0 + self.d
    }

    #[inline]
    fn at(&self, i: u32, j: u32) -> f32 {
        debug_assert!(i >= self.i0 && j >= self.j0 && i - self.i0 < self.w && j - self.j0 < self.d);
        self.heights[((j - self.j0) * self.w + (i - self.i0)) as usize]
    }

    /// Height (relative to the terrain origin) of the triangulated surface the
    /// renderer draws (diagonal from sample `(i, j)` to `(i+1, j+1)`, as
    /// `Heightfield::height_triangulated`), and the slope in degrees of the bilinear
    /// surface (smooth across the diagonal), in cell `(i, j)` at fractions `(fx, fz)`;
    /// the cell must be the chunk's.
    #[inline]
    pub(crate) fn height_slope(
        &self,
        i: u32,
        j: u32,
        fx: f32,
        fz: f32,
        spacing: f32,
    ) -> (f32, f32) {
        let h00 = self.at(i, j);
        let h10 = self.at(i + 1, j);
        let h01 = self.at(i, j + 1);
        let h11 = self.at(i + 1, j + 1);
        let h = if fx >= fz {
            h00 + (h10 - h00) * fx + (h11 - h10) * fz
        } else {
            h00 + (h01 - h00) * fz + (h11 - h01) * fx
        };
        let dhdx = ((h10 - h00) * (1.0 - fz) + (h11 - h01) * fz) / spacing;
        let dhdz = ((h01 - h00) * (1.0 - fx) + (h11 - h10) * fx) / spacing;
        (h, dhdx.hypot(dhdz).atan().to_degrees())
    }
}
