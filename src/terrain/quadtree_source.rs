//! Building the quadtree from a [`HeightSource`] band by band, never holding the whole
//! raster: the same tree as [`QuadTree::build`] on the same heights, bit for bit.
//!
//! The raster is read in bands of `B` cell rows (a power of two, a multiple of the leaf
//! size), each band holding its `B + 1` sample rows (the last row is shared with the
//! next band). A coarse cell of level `k` spans `2ᵏ` rows:
//!
//! * levels with `2ᵏ ≤ B` have every cell inside one band, and are scanned there (the
//!   first pass), with the leaves' min/max;
//! * coarser levels (only on rasters wider than about `B · leaf` samples) have cells
//!   that cross bands. Their corners lie on the `2ᴷ` lattice (`2ᴷ > B`), a few rows the
//!   first pass keeps; a second pass scans every cell's rows band by band with the
//!   corners known, and keeps each cell's maximum.
//!
//! Node errors take the maximum over the node's coarse cells in row-major order with
//! the first maximum winning, as [`QuadTree::build`] does, so the trees compare equal.

use super::error_metric::cell_error_rows;
use super::quadtree::{NodeId, QuadTree, QuadTreeError};
use crate::stream::{HeightSource, RowReader, StreamError};
use rayon::prelude::*;
use std::collections::BTreeMap;

/// Options of [`QuadTree::build_from_source`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SourceBuildOptions {
    /// Most bytes for the band of rows held at once (default 192 MiB); the band is the
    /// largest power of two of cell rows (at least the leaf size, at most 4096) whose
    /// `B + 1` rows fit. Wider bands mean fewer levels need the second pass.
    pub max_band_bytes: u64,
}

impl Default for SourceBuildOptions {
    fn default() -> Self {
        Self {
            max_band_bytes: 192 << 20,
        }
    }
}

/// What a streamed build did.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct SourceBuildStats {
    /// Cell rows per band.
    pub band_rows: u32,
    /// Passes over the raster (1, or 2 when some levels' cells cross bands).
    pub passes: u32,
    /// Level-0 tiles read over all passes.
    pub tiles_read: u64,
    /// Samples the source reported as NoData (filled by the source).
    pub nodata_samples: u64,
    /// Largest band plus tile-row buffers held, bytes.
    pub buffer_bytes: u64,
}

/// Why a streamed build failed.
#[derive(Debug, thiserror::Error)]
pub enum SourceTreeError {
    /// The tree's shape (leaf size, levels).
    #[error(transparent)]
    Tree(#[from] QuadTreeError),
    /// A tile could not be read.
    #[error(transparent)]
    Source(#[from] StreamError),
}

/// A node's running error: the largest cell error and the first cell (row-major) that
/// attains it.
#[derive(Clone, Copy, Default)]
struct Worst {
    e: f32,
    cell: u16,
}

impl QuadTree {
    /// Build the tree over level 0 of `src` (leaves of `leaf_size` cells), reading it
    /// band by band (see the module docs): equal to [`QuadTree::build`] on the same
    /// heights, with memory bounded by `opts.max_band_bytes` plus a row of tiles.
    pub fn build_from_source(
        src: &dyn HeightSource,
        leaf_size: u32,
        opts: &SourceBuildOptions,
    ) -> Result<(Self, SourceBuildStats), SourceTreeError> {
        let info = src.info().clone();
        let (w, d) = (info.width, info.depth);
        let mut t = QuadTree::layout((w - 1, d - 1), info.spacing, leaf_size)?;
        let cells = t.cells();
        let row_bytes = w as u64 * 4;
        let mut band = leaf_size.max(16);
        while band < 4096 && (2 * band as u64 + 1) * row_bytes <= opts.max_band_bytes {
            band *= 2;
        }
        // Levels whose cells fit in a band, and the first that does not.
        let split = (1..t.levels())
            .find(|&k| (1u32 << k) > band)
            .unwrap_or(t.levels());
        let mut rd = RowReader::new(src);
        let mut worst: Vec<Vec<Worst>> = (0..t.levels())
            .map(|k| {
                let (nx, nz) = t.level_dims(k);
                vec![Worst::default(); if k == 0 { 0 } else { (nx * nz) as usize }]
            })
            .collect();
        // Rows on the `2^split` lattice (and the last row), for the second pass.
        let lattice = 1u32 << split.min(31);
        let mut lattice_rows: BTreeMap<u32, Vec<f32>> = BTreeMap::new();
        let mut buf = Vec::new();
        let bands = cells.1.div_ceil(band);
        let mut ext0 = 0f32;

        let task = crate::progress::Task::new("building the quadtree (rows read)", cells.1 as u64);
        for b in 0..bands {
            let z_lo = b * band;
            let z_hi = (z_lo + band).min(cells.1);
            rd.rows(z_lo, z_hi, &mut buf)?;
            task.add((z_hi - z_lo) as u64);
            let wu = w as usize;
            let row = |z: u32| &buf[(z - z_lo) as usize * wu..][..wu];
            if split < t.levels() {
                for z in z_lo..=z_hi {
                    if (z % lattice == 0 || z == cells.1) && !lattice_rows.contains_key(&z) {
                        lattice_rows.insert(z, row(z).to_vec());
                    }
                }
            }
            // Leaves whose first row is in the band.
            let (lx, lz) = t.level_dims(0);
            for j in (z_lo / leaf_size)..((z_lo + band) / leaf_size).min(lz) {
                let tree = &t;
                let mm: Vec<[f32; 2]> = (0..lx)
                    .into_par_iter()
                    .map(|i| {
                        tree.leaf_min_max(
                            NodeId {
                                level: 0,
                                x: i,
                                z: j,
                            },
                            row,
                        )
                    })
                    .collect();
                for (i, m) in mm.into_iter().enumerate() {
                    let idx = t.node_index(NodeId {
                        level: 0,
                        x: i as u32,
                        z: j,
                    });
                    t.minmax[idx] = m;
                    ext0 = ext0.max(m[1] - m[0]);
                }
            }
            // Levels whose cells lie inside the band: cells whose first row is in it.
            let tree = &t;
            worst
                .par_iter_mut()
                .enumerate()
                .filter(|(k, _)| *k >= 1 && (*k as u32) < split)
                .for_each(|(k, acc)| {
                    band_errors(tree, k as u32, (z_lo, z_lo + band), row, acc);
                });
        }
        t.level_max_extent[0] = ext0;

        let mut passes = 1;
        if split < t.levels() {
            passes = 2;
            // Per coarse level, every cell's running maximum, on the level's global
            // cell grid.
            let mut cell_max: Vec<(u32, Vec<f32>)> = (split..t.levels())
                .map(|k| {
                    let step = 1u32 << k;
                    let gx = cells.0.div_ceil(step);
                    let gz = cells.1.div_ceil(step);
                    (k, vec![0f32; gx as usize * gz as usize])
                })
                .collect();
            for b in 0..bands {
                // Rows owned by this band: [z_lo, z_own), the last band owning the last row.
                let z_lo = b * band;
                let z_own = if b + 1 == bands {
                    cells.1
                } else {
                    z_lo + band - 1
                };
                rd.rows(z_lo, z_own, &mut buf)?;
                let wu = w as usize;
                let row = |z: u32| &buf[(z - z_lo) as usize * wu..][..wu];
                let lat = |x: u32, z: u32| lattice_rows[&z][x as usize];
                cell_max.par_iter_mut().for_each(|(k, acc)| {
                    let step = 1u32 << *k;
                    let gx = cells.0.div_ceil(step);
                    let gz = cells.1.div_ceil(step);
                    // Global coarse cells whose closed row range meets [z_lo, z_own].
                    let gj0 = z_lo.saturating_sub(1) / step;
                    let gj1 = (z_own / step).min(gz - 1);
                    for gj in gj0..=gj1 {
                        let za = gj * step;
                        let zb = (za + step).min(cells.1);
                        let (s0, s1) = (za.max(z_lo), zb.min(z_own));
                        if s0 > s1 {
                            continue;
                        }
                        for gi in 0..gx {
                            let xa = gi * step;
                            let xb = (xa + step).min(cells.0);
                            let corners = [lat(xa, za), lat(xb, za), lat(xa, zb), lat(xb, zb)];
                            let e = cell_error_rows(
                                corners,
                                (xa, za, xb, zb),
                                (xa, s0, xb, s1),
                                0,
                                row,
                            );
                            let m = &mut acc[(gj * gx + gi) as usize];
                            *m = m.max(e);
                        }
                    }
                });
            }
            // Node errors from their cells, row-major, first maximum wins.
            for (k, acc) in &cell_max {
                let step = 1u32 << *k;
                let gx = cells.0.div_ceil(step);
                let (nx, nz) = t.level_dims(*k);
                let ws = &mut worst[*k as usize];
                for j in 0..nz {
                    for i in 0..nx {
                        let n = NodeId {
                            level: *k as u8,
                            x: i,
                            z: j,
                        };
                        let (x0, z0, x1, z1) = t.cell_rect(n);
                        let (cx, cz) = ((x1 - x0).div_ceil(step), (z1 - z0).div_ceil(step));
                        let mut best = Worst::default();
                        for cj in 0..cz {
                            for ci in 0..cx {
                                let g = (z0 / step + cj) * gx + x0 / step + ci;
                                let e = acc[g as usize];
                                if e > best.e {
                                    best = Worst {
                                        e,
                                        cell: (cj * leaf_size + ci) as u16,
                                    };
                                }
                            }
                        }
                        ws[(j * nx + i) as usize] = best;
                    }
                }
            }
        }

        // Coarser min/max from the leaves; errors into the tree's arrays.
        for k in 1..t.levels() {
            let (nx, nz) = t.level_dims(k);
            t.min_max_from_children(k, (0, 0, nx - 1, nz - 1));
            let off = t.err_offset[k as usize];
            for (g, wv) in worst[k as usize].iter().enumerate() {
                t.error[off + g] = wv.e;
                t.error_cell[off + g] = wv.cell;
            }
        }
        let th = info.tile_height as u64;
        let stats = SourceBuildStats {
            band_rows: band,
            passes,
            tiles_read: rd.tiles_read,
            nodata_samples: rd.nodata,
            buffer_bytes: (band as u64 + 1) * row_bytes + th * row_bytes,
        };
        Ok((t, stats))
    }
}

/// Level `k`'s coarse cells whose first row is in `[z_lo, z_end)`, all of whose rows
/// are in the band (`2ᵏ ≤ band`), folded into the nodes' running errors in row-major
/// order.
fn band_errors<'a>(
    t: &QuadTree,
    k: u32,
    (z_lo, z_end): (u32, u32),
    row: impl Fn(u32) -> &'a [f32] + Sync + Copy,
    acc: &mut [Worst],
) {
    let step = 1u32 << k;
    let s = t.node_cells(k);
    let (nx, nz) = t.level_dims(k);
    let leaf = t.leaf_size();
    let j0 = z_lo / s;
    let j1 = ((z_end - 1) / s).min(nz - 1);
    for j in j0..=j1 {
        acc[(j * nx) as usize..][..nx as usize]
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, best)| {
                let n = NodeId {
                    level: k as u8,
                    x: i as u32,
                    z: j,
                };
                let (x0, z0, x1, z1) = t.cell_rect(n);
                let cx = (x1 - x0).div_ceil(step);
                let cz = (z1 - z0).div_ceil(step);
                // Cells with za = z0 + cj·step in [z_lo, z_end).
                let cj0 = z_lo.saturating_sub(z0).div_ceil(step);
                let cj1 = z_end.saturating_sub(z0).div_ceil(step).min(cz);
                for cj in cj0..cj1 {
                    let za = z0 + cj * step;
                    let zb = (za + step).min(z1);
                    for ci in 0..cx {
                        let xa = x0 + ci * step;
                        let xb = (xa + step).min(x1);
                        let (ra, rb) = (row(za), row(zb));
                        let corners = [
                            ra[xa as usize],
                            ra[xb as usize],
                            rb[xa as usize],
                            rb[xb as usize],
                        ];
                        let e =
                            cell_error_rows(corners, (xa, za, xb, zb), (xa, za, xb, zb), 0, row);
                        if e > best.e {
                            *best = Worst {
                                e,
                                cell: (cj * leaf + ci) as u16,
                            };
                        }
                    }
                }
            });
    }
}
