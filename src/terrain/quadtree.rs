//! The implicit min/max/error quadtree over a heightfield.
//!
//! Level 0 holds the leaves (`leaf_size` cells on a side); level `levels-1` is the root.
//! A node at level `k` covers `leaf_size · 2^k` cells on a side, starting at cell
//! `(i · S, j · S)` with `S = leaf_size · 2^k`. The tree covers the next power-of-two
//! domain and clips: nodes that start outside the heightfield do not exist, nodes that
//! cross its far edge are clipped to it.
//!
//! Storage is implicit, one array per level like a mip pyramid:
//! * `minmax`: `[min, max]` f32 height of every node's samples (closed range, so the
//!   border samples shared with neighbours count for both) — 8 bytes per node;
//! * `error` + `error_cell`: for levels ≥ 1, the node's geometric error (f32 metres) and
//!   which of its coarse cells attains it (u16) — 6 bytes per node. Leaves are drawn at
//!   full resolution, so their error is 0 and not stored.
//!
//! For 16385² samples and 32-cell leaves that is 349 525 nodes and 3.2 MiB.

use super::error_metric::{cell_error, cell_error_in, for_each_coarse_cell, Samples, Window};
use crate::heightfield::{Heightfield, SampleRect};
use crate::math::Aabb3;
use glam::{Vec3, Vec4};
use rayon::prelude::*;

/// Most levels a tree may have.
pub const MAX_LEVELS: usize = 24;

/// Per-level tables have this many slots (a power of two ≥ [`MAX_LEVELS`]) so that a
/// level index masked with `LEVEL_SLOTS - 1` needs no bounds check on the hot paths.
const LEVEL_SLOTS: usize = 32;

#[inline(always)]
fn slot(level: u32) -> usize {
    level as usize & (LEVEL_SLOTS - 1)
}

/// The four children of a node for a four-wide test ([`QuadTree::child_boxes`]).
pub(crate) struct ChildBoxes {
    /// Box minima along x, y, z; lane `q` is child `q`.
    pub lo: [Vec4; 3],
    /// Box maxima along x, y, z.
    pub hi: [Vec4; 3],
    /// Cell rectangles.
    pub rects: [(u32, u32, u32, u32); 4],
    /// Dense indices (meaningful for the children that exist).
    pub idx: [usize; 4],
}

/// Identifies one node: its level and its index within the level.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId {
    /// 0 = leaf.
    pub level: u8,
    /// Column index within the level.
    pub x: u32,
    /// Row index within the level.
    pub z: u32,
}

impl NodeId {
    /// Packed into a u64 (level in the top byte), ordering by level, then z, then x.
    #[inline]
    pub fn key(&self) -> u64 {
        ((self.level as u64) << 56) | ((self.z as u64) << 28) | self.x as u64
    }
    /// Inverse of [`NodeId::key`].
    #[inline]
    pub fn from_key(k: u64) -> Self {
        Self {
            level: (k >> 56) as u8,
            z: ((k >> 28) & 0x0FFF_FFFF) as u32,
            x: (k & 0x0FFF_FFFF) as u32,
        }
    }
    /// The node one level up that contains this one.
    #[inline]
    pub fn parent(&self) -> NodeId {
        NodeId {
            level: self.level + 1,
            x: self.x / 2,
            z: self.z / 2,
        }
    }
    /// Child in quadrant `q` (bit 0: +X half, bit 1: +Z half). Level must be ≥ 1.
    #[inline]
    pub fn child(&self, q: u8) -> NodeId {
        NodeId {
            level: self.level - 1,
            x: self.x * 2 + (q & 1) as u32,
            z: self.z * 2 + (q >> 1) as u32,
        }
    }
}

/// Why a quadtree cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QuadTreeError {
    /// `leaf_size` must be a power of two in 2..=256.
    #[error("leaf size {0} must be a power of two between 2 and 256")]
    LeafSize(u32),
    /// More than 2²⁸ leaves along one axis (node ids pack indices in 28 bits).
    #[error("heightfield needs {0} leaves along one axis, more than 2^28; use a larger leaf size")]
    TooManyLeaves(u64),
    /// The heightfield needs more levels than [`MAX_LEVELS`].
    #[error("heightfield needs {0} quadtree levels, more than the maximum {MAX_LEVELS}; use a larger leaf size")]
    TooManyLevels(u32),
}

/// Implicit quadtree with per-node min/max heights and geometric error.
#[derive(Clone, Debug, PartialEq)]
pub struct QuadTree {
    leaf_size: u32,
    levels: u32,
    /// Cells along X / Z (`width - 1`, `depth - 1`).
    cells: (u32, u32),
    spacing: f32,
    /// Nodes along X / Z per level.
    pub(super) dims: [(u32, u32); LEVEL_SLOTS],
    /// Start of each level in `minmax`.
    pub(super) mm_offset: [usize; LEVEL_SLOTS],
    /// Start of each level (≥ 1) in `error`; index 0 unused.
    pub(super) err_offset: [usize; LEVEL_SLOTS],
    pub(super) minmax: Vec<[f32; 2]>,
    pub(super) error: Vec<f32>,
    pub(super) error_cell: Vec<u16>,
    /// Per level, the largest node box height seen (an upper bound after edits).
    pub(super) level_max_extent: Vec<f32>,
}

impl QuadTree {
    /// Build the tree over `hf` with leaves of `leaf_size` cells (a power of two, 2..=256;
    /// 32 is a good default). Uses all cores for the error pass.
    pub fn build(hf: &Heightfield, leaf_size: u32) -> Result<Self, QuadTreeError> {
        let mut t = Self::layout((hf.width() - 1, hf.depth() - 1), hf.spacing(), leaf_size)?;
        t.update_region(hf, hf.full_rect());
        Ok(t)
    }

    /// The tree's shape for `cells` (along X, Z) with every array zeroed.
    pub(super) fn layout(
        cells: (u32, u32),
        spacing: f32,
        leaf_size: u32,
    ) -> Result<Self, QuadTreeError> {
        if !(2..=256).contains(&leaf_size) || !leaf_size.is_power_of_two() {
            return Err(QuadTreeError::LeafSize(leaf_size));
        }
        let span = cells.0.max(cells.1) as u64;
        let mut levels = 1u32;
        while (leaf_size as u64) << (levels - 1) < span {
            levels += 1;
        }
        if levels as usize > MAX_LEVELS {
            return Err(QuadTreeError::TooManyLevels(levels));
        }
        let leaves = span.div_ceil(leaf_size as u64);
        if leaves > 1 << 28 {
            return Err(QuadTreeError::TooManyLeaves(leaves));
        }
        let mut dims = [(0, 0); LEVEL_SLOTS];
        let mut mm_offset = [0; LEVEL_SLOTS];
        let mut err_offset = [0; LEVEL_SLOTS];
        let (mut mm_total, mut err_total) = (0usize, 0usize);
        for k in 0..levels {
            let s = (leaf_size as u64) << k;
            let d = (
                (cells.0 as u64).div_ceil(s) as u32,
                (cells.1 as u64).div_ceil(s) as u32,
            );
            dims[k as usize] = d;
            mm_offset[k as usize] = mm_total;
            mm_total += d.0 as usize * d.1 as usize;
            if k >= 1 {
                err_offset[k as usize] = err_total;
                err_total += d.0 as usize * d.1 as usize;
            }
        }
        Ok(Self {
            leaf_size,
            levels,
            cells,
            spacing,
            dims,
            mm_offset,
            err_offset,
            minmax: vec![[0.0; 2]; mm_total],
            error: vec![0.0; err_total],
            error_cell: vec![0; err_total],
            level_max_extent: vec![0.0; levels as usize],
        })
    }

    /// Cells on a side of a leaf.
    pub fn leaf_size(&self) -> u32 {
        self.leaf_size
    }
    /// Number of levels (root level is `levels() - 1`).
    pub fn levels(&self) -> u32 {
        self.levels
    }
    /// Sample spacing of the heightfield, metres.
    pub fn spacing(&self) -> f32 {
        self.spacing
    }
    /// Cells along X and Z.
    pub fn cells(&self) -> (u32, u32) {
        self.cells
    }
    /// Nodes along X and Z at `level`.
    pub fn level_dims(&self, level: u32) -> (u32, u32) {
        self.dims[slot(level)]
    }
    /// Total number of nodes over all levels.
    pub fn node_count(&self) -> usize {
        self.minmax.len()
    }
    /// The root node.
    pub fn root(&self) -> NodeId {
        NodeId {
            level: (self.levels - 1) as u8,
            x: 0,
            z: 0,
        }
    }
    /// Bytes used by the node arrays (min/max, error, error cell), not counting the
    /// small per-level tables.
    pub fn memory_bytes(&self) -> usize {
        self.minmax.len() * 8 + self.error.len() * 4 + self.error_cell.len() * 2
    }
    /// Every node of `level`, row by row (z outer, x inner).
    pub fn level_nodes(&self, level: u32) -> impl Iterator<Item = NodeId> + '_ {
        let (nx, nz) = self.dims[slot(level)];
        (0..nz).flat_map(move |z| {
            (0..nx).map(move |x| NodeId {
                level: level as u8,
                x,
                z,
            })
        })
    }
    /// Every node of the tree, leaves first, each level row by row.
    pub fn nodes(&self) -> impl Iterator<Item = NodeId> + '_ {
        (0..self.levels).flat_map(move |k| self.level_nodes(k))
    }
    /// Whether `n` is a node of this tree.
    #[inline]
    pub fn exists(&self, n: NodeId) -> bool {
        (n.level as u32) < self.levels && {
            let d = self.dims[slot(n.level as u32)];
            n.x < d.0 && n.z < d.1
        }
    }
    /// Side length of a node at `level`, in cells (unclipped).
    #[inline]
    pub fn node_cells(&self, level: u32) -> u32 {
        self.leaf_size << level
    }
    /// Cell rectangle `[x0, x1) × [z0, z1)` of a node, clipped to the heightfield.
    #[inline]
    pub fn cell_rect(&self, n: NodeId) -> (u32, u32, u32, u32) {
        let s = self.node_cells(n.level as u32) as u64;
        let x0 = n.x as u64 * s;
        let z0 = n.z as u64 * s;
        (
            x0 as u32,
            z0 as u32,
            (x0 + s).min(self.cells.0 as u64) as u32,
            (z0 + s).min(self.cells.1 as u64) as u32,
        )
    }
    /// Dense index of a node over all levels, `0..node_count()`.
    #[inline]
    pub fn node_index(&self, n: NodeId) -> usize {
        let d = self.dims[slot(n.level as u32)];
        self.mm_offset[slot(n.level as u32)] + (n.z * d.0 + n.x) as usize
    }
    /// `[min, max]` height of a node's samples, metres.
    #[inline]
    pub fn min_max(&self, n: NodeId) -> [f32; 2] {
        self.minmax[self.node_index(n)]
    }
    /// Geometric error of a node in metres: the largest vertical distance between a
    /// heightfield sample inside the node and the node's mesh (a grid of `leaf_size`
    /// quads per side, i.e. every `2^level`-th sample, cells split along the
    /// `(x, z)`–`(x+1, z+1)` diagonal). 0 for leaves.
    #[inline]
    pub fn error(&self, n: NodeId) -> f32 {
        if n.level == 0 {
            return 0.0;
        }
        let d = self.dims[slot(n.level as u32)];
        self.error[self.err_offset[slot(n.level as u32)] + (n.z * d.0 + n.x) as usize]
    }
    /// Terrain-local bounding box of a node (metres, relative to the heightfield origin).
    #[inline]
    pub fn node_aabb(&self, n: NodeId) -> Aabb3 {
        self.aabb_of(n, self.cell_rect(n))
    }
    /// As [`QuadTree::node_aabb`], with the node's [`QuadTree::cell_rect`] given.
    #[inline]
    pub(crate) fn aabb_of(&self, n: NodeId, rect: (u32, u32, u32, u32)) -> Aabb3 {
        self.aabb_at(self.node_index(n), rect)
    }
    /// Box of the node with dense index `idx` and cell rectangle `rect`.
    #[inline]
    pub(crate) fn aabb_at(&self, idx: usize, (x0, z0, x1, z1): (u32, u32, u32, u32)) -> Aabb3 {
        let [lo, hi] = self.minmax[idx];
        let s = self.spacing;
        Aabb3 {
            min: Vec3::new(x0 as f32 * s, lo, z0 as f32 * s),
            max: Vec3::new(x1 as f32 * s, hi, z1 as f32 * s),
        }
    }
    /// The boxes, cell rectangles and dense indices of the children of `n` (cell
    /// rectangle `rect`) whose quadrant bits are set in `existing`, for a four-wide
    /// test: lane `q` of `lo`/`hi` is child `q`'s box (x, y, z minima and maxima;
    /// zero for a child that does not exist). When all four exist (every node off the
    /// far borders) nothing goes through memory lane by lane: the x and z bounds come
    /// from the parent's rectangle (a child's [`QuadTree::cell_rect`] is clipped at the
    /// same border) and the heights from two 16-byte rows of the children's level
    /// (siblings are adjacent there). Bit for bit [`QuadTree::aabb_of`] of each child.
    #[inline]
    pub(crate) fn child_boxes(
        &self,
        n: NodeId,
        (x0, z0, x1, z1): (u32, u32, u32, u32),
        existing: u8,
    ) -> ChildBoxes {
        let level = n.level as u32 - 1;
        let i = self.node_index(n.child(0));
        let row = self.dims[slot(level)].0 as usize;
        let idx = [i, i + 1, i + row, i + row + 1];
        if existing != 0b1111 {
            let mut rects = [(0u32, 0u32, 0u32, 0u32); 4];
            let (mut lo, mut hi) = ([[0f32; 4]; 3], [[0f32; 4]; 3]);
            for q in 0..4 {
                if existing & (1 << q) == 0 {
                    continue;
                }
                let r = self.cell_rect(n.child(q as u8));
                let b = self.aabb_at(idx[q], r);
                rects[q] = r;
                for a in 0..3 {
                    lo[a][q] = b.min[a];
                    hi[a][q] = b.max[a];
                }
            }
            return ChildBoxes {
                lo: lo.map(Vec4::from_array),
                hi: hi.map(Vec4::from_array),
                rects,
                idx,
            };
        }
        let half = self.node_cells(level);
        let (xm, zm) = (x0 + half, z0 + half);
        let top = &self.minmax[i..i + 2];
        let bottom = &self.minmax[i + row..i + row + 2];
        let s = self.spacing;
        let (fx0, fxm, fx1) = (x0 as f32 * s, xm as f32 * s, x1 as f32 * s);
        let (fz0, fzm, fz1) = (z0 as f32 * s, zm as f32 * s, z1 as f32 * s);
        ChildBoxes {
            lo: [
                Vec4::new(fx0, fxm, fx0, fxm),
                Vec4::new(top[0][0], top[1][0], bottom[0][0], bottom[1][0]),
                Vec4::new(fz0, fz0, fzm, fzm),
            ],
            hi: [
                Vec4::new(fxm, fx1, fxm, fx1),
                Vec4::new(top[0][1], top[1][1], bottom[0][1], bottom[1][1]),
                Vec4::new(fzm, fzm, fz1, fz1),
            ],
            rects: [
                (x0, z0, xm, zm),
                (xm, z0, x1, zm),
                (x0, zm, xm, z1),
                (xm, zm, x1, z1),
            ],
            idx,
        }
    }

    /// Largest node box height (`max - min`) at `level`, metres. After edits this is an
    /// upper bound (it only grows until the tree is rebuilt).
    pub fn level_max_extent(&self, level: u32) -> f32 {
        self.level_max_extent[level as usize]
    }

    /// Range of node indices at `level` whose closed sample range touches `r`.
    fn touched(&self, level: u32, r: SampleRect) -> (u32, u32, u32, u32) {
        let s = self.node_cells(level);
        let d = self.dims[slot(level)];
        let lo = |v: u32| if v == 0 { 0 } else { (v - 1) / s };
        (
            lo(r.x0),
            lo(r.z0),
            (r.x1 / s).min(d.0 - 1),
            (r.z1 / s).min(d.1 - 1),
        )
    }

    /// Recompute min/max and error of every node whose samples intersect `r` (after the
    /// heights in `r` changed). Work is proportional to the touched nodes: leaves and
    /// min/max are recomputed directly; a node's error rescans only the coarse cells
    /// that touch `r`, unless the cell that held its maximum changed and is now below
    /// the old maximum, in which case the node is rescanned.
    pub fn update_region(&mut self, hf: &Heightfield, r: SampleRect) {
        let full = r == hf.full_rect();
        // Leaves: min/max from samples.
        let rows = |z: u32| hf.row(z);
        let _: Result<(), ()> = self.set_leaves(r, |t, n| Ok(t.leaf_min_max(n, rows)));
        for k in 1..self.levels {
            let (i0, j0, i1, j1) = self.touched(k, r);
            self.min_max_from_children(k, (i0, j0, i1, j1));
            self.update_errors(hf, k, (i0, j0, i1, j1), if full { None } else { Some(r) });
        }
    }

    /// After the samples in `r` changed by at most `delta` metres each, without the
    /// whole heightfield at hand (a streamed terrain): leaves' min/max exactly from
    /// `leaf(n)`, min/max up from the children, and errors from the coarse cells that
    /// touch `r`, read with `read(rect)` (level-0 samples, row-major) while that window
    /// holds at most `max_window` samples. A node whose maximum cell was touched and
    /// went down keeps its old error, and levels whose window is larger get their
    /// errors raised by `2·delta` (the mesh's vertices and the samples under it each
    /// moved by at most `delta`): upper bounds, so selection stays conservative (it may
    /// refine a little more than an exact rescan), never coarser than the data allow.
    pub(crate) fn update_region_bounded<E>(
        &mut self,
        r: SampleRect,
        delta: f32,
        max_window: u64,
        mut leaf: impl FnMut(NodeId) -> Result<[f32; 2], E>,
        mut read: impl FnMut(SampleRect) -> Result<Vec<f32>, E>,
    ) -> Result<(), E> {
        self.set_leaves(r, |_, n| leaf(n))?;
        let grow = if delta.is_finite() {
            2.0 * delta.max(0.0)
        } else {
            f32::MAX
        };
        let (cw, cd) = self.cells;
        for k in 1..self.levels {
            let (i0, j0, i1, j1) = self.touched(k, r);
            self.min_max_from_children(k, (i0, j0, i1, j1));
            let d = self.dims[slot(k)];
            let off = self.err_offset[slot(k)];
            // The closed sample ranges of the level's coarse cells that touch `r`
            // (cells lie on the 2^k lattice).
            let s = 1u32 << k;
            let win = SampleRect {
                x0: (r.x0.div_ceil(s).saturating_sub(1) * s).min(cw),
                z0: (r.z0.div_ceil(s).saturating_sub(1) * s).min(cd),
                x1: ((r.x1 / s + 1) * s).min(cw),
                z1: ((r.z1 / s + 1) * s).min(cd),
            };
            let exact = win.sample_count() <= max_window;
            let data = if exact { read(win)? } else { Vec::new() };
            let w = Window {
                x0: win.x0,
                z0: win.z0,
                w: win.x1 - win.x0 + 1,
                data: &data,
            };
            for j in j0..=j1 {
                for i in i0..=i1 {
                    let idx = off + (j * d.0 + i) as usize;
                    if !exact {
                        self.error[idx] = (self.error[idx] + grow).min(f32::MAX);
                        continue;
                    }
                    let n = NodeId {
                        level: k as u8,
                        x: i,
                        z: j,
                    };
                    let (old, old_cell) = (self.error[idx], self.error_cell[idx]);
                    let (e, c) = self.scan_node(&w, n, Some(r));
                    // As `update_errors`, except where the maximum cell was touched and
                    // went down: the old maximum stands instead of a whole-node rescan
                    // (an upper bound: every other cell's error is at most it).
                    let (e, c) = if e >= old { (e, c) } else { (old, old_cell) };
                    self.error[idx] = e;
                    self.error_cell[idx] = c;
                }
            }
        }
        Ok(())
    }

    /// Min/max of the leaves touching `r` from `leaf(tree, n)`, and level 0's largest
    /// extent.
    fn set_leaves<E>(
        &mut self,
        r: SampleRect,
        mut leaf: impl FnMut(&Self, NodeId) -> Result<[f32; 2], E>,
    ) -> Result<(), E> {
        let (i0, j0, i1, j1) = self.touched(0, r);
        let mut ext = self.level_max_extent[0];
        for j in j0..=j1 {
            for i in i0..=i1 {
                let n = NodeId {
                    level: 0,
                    x: i,
                    z: j,
                };
                let [lo, hi] = leaf(self, n)?;
                let idx = self.node_index(n);
                self.minmax[idx] = [lo, hi];
                ext = ext.max(hi - lo);
            }
        }
        self.level_max_extent[0] = ext;
        Ok(())
    }

    /// `[min, max]` of a leaf's samples (closed range), rows from `row(z)`.
    pub(super) fn leaf_min_max<'a>(&self, n: NodeId, row: impl Fn(u32) -> &'a [f32]) -> [f32; 2] {
        let (x0, z0, x1, z1) = self.cell_rect(n);
        let mut lo = f32::INFINITY;
        let mut hi = f32::NEG_INFINITY;
        for z in z0..=z1 {
            for &h in &row(z)[x0 as usize..=x1 as usize] {
                lo = lo.min(h);
                hi = hi.max(h);
            }
        }
        [lo, hi]
    }

    /// Min/max of level `k`'s nodes in the index range from their children, and the
    /// level's largest extent.
    pub(super) fn min_max_from_children(&mut self, k: u32, (i0, j0, i1, j1): (u32, u32, u32, u32)) {
        let mut ext = self.level_max_extent[k as usize];
        for j in j0..=j1 {
            for i in i0..=i1 {
                let n = NodeId {
                    level: k as u8,
                    x: i,
                    z: j,
                };
                let mut lo = f32::INFINITY;
                let mut hi = f32::NEG_INFINITY;
                for q in 0..4 {
                    let c = n.child(q);
                    if self.exists(c) {
                        let [a, b] = self.min_max(c);
                        lo = lo.min(a);
                        hi = hi.max(b);
                    }
                }
                let idx = self.node_index(n);
                self.minmax[idx] = [lo, hi];
                ext = ext.max(hi - lo);
            }
        }
        self.level_max_extent[k as usize] = ext;
    }

    /// Error pass for level `k` over the node index range; `changed == None` rescans
    /// every node fully (build), in parallel row bands.
    fn update_errors(
        &mut self,
        hf: &Heightfield,
        k: u32,
        (i0, j0, i1, j1): (u32, u32, u32, u32),
        changed: Option<SampleRect>,
    ) {
        let d = self.dims[k as usize];
        let off = self.err_offset[k as usize];
        let this = &*self;
        match changed {
            None => {
                let nodes = d.0 as usize * d.1 as usize;
                let mut err = vec![(0f32, 0u16); nodes];
                // Rows in parallel; each node's error depends only on the heights.
                err.par_chunks_mut(d.0 as usize)
                    .enumerate()
                    .for_each(|(z, row)| {
                        for (x, out) in row.iter_mut().enumerate() {
                            let n = NodeId {
                                level: k as u8,
                                x: x as u32,
                                z: z as u32,
                            };
                            *out = this.scan_node(hf, n, None);
                        }
                    });
                for (g, (e, c)) in err.into_iter().enumerate() {
                    self.error[off + g] = e;
                    self.error_cell[off + g] = c;
                }
            }
            Some(r) => {
                for j in j0..=j1 {
                    for i in i0..=i1 {
                        let n = NodeId {
                            level: k as u8,
                            x: i,
                            z: j,
                        };
                        let idx = off + (j * d.0 + i) as usize;
                        let old_cell = self.error_cell[idx];
                        let old = self.error[idx];
                        let (e, c) = self.scan_node(hf, n, Some(r));
                        // Untouched cells and unchanged samples keep their deviations, all
                        // ≤ `old`; `e` covers every changed deviation. If the cell that held
                        // `old` was touched and `e < old`, the new maximum is unknown:
                        // rescan the node.
                        let (e, c) = if e >= old {
                            (e, c)
                        } else if self.cell_touches(n, old_cell, r) {
                            self.scan_node(hf, n, None)
                        } else {
                            (old, old_cell)
                        };
                        self.error[idx] = e;
                        self.error_cell[idx] = c;
                    }
                }
            }
        }
    }

    /// Whether coarse cell number `cell` of node `n` has a sample inside `r`.
    fn cell_touches(&self, n: NodeId, cell: u16, r: SampleRect) -> bool {
        let (x0, z0, x1, z1) = self.cell_rect(n);
        let step = 1u32 << n.level;
        let ci = cell as u32 % self.leaf_size;
        let cj = cell as u32 / self.leaf_size;
        let xa = x0 + ci * step;
        let za = z0 + cj * step;
        let xb = (xa + step).min(x1);
        let zb = (za + step).min(z1);
        xa <= r.x1 && xb >= r.x0 && za <= r.z1 && zb >= r.z0
    }

    /// Max error over the node's coarse cells, and the index of the cell that attains it.
    ///
    /// With `only = Some(r)` (after the samples in `r` changed), just the cells touching
    /// `r`; a cell whose corners are all outside `r` keeps its triangles, so only its
    /// samples inside `r` are rescanned. The result is then the maximum over the changed
    /// samples' deviations in such cells and over all samples of the other touched cells;
    /// [`QuadTree::update_errors`] combines it with the node's old error.
    fn scan_node(&self, hf: &impl Samples, n: NodeId, only: Option<SampleRect>) -> (f32, u16) {
        let rect = self.cell_rect(n);
        let mut best = (0f32, 0u16);
        for_each_coarse_cell(rect, n.level as u32, only, |ci, cj, xa, za, xb, zb| {
            let e = match only {
                Some(r) => {
                    let inside = |x: u32, z: u32| x >= r.x0 && x <= r.x1 && z >= r.z0 && z <= r.z1;
                    if inside(xa, za) || inside(xb, za) || inside(xa, zb) || inside(xb, zb) {
                        cell_error(hf, xa, za, xb, zb)
                    } else {
                        let sub = (xa.max(r.x0), za.max(r.z0), xb.min(r.x1), zb.min(r.z1));
                        cell_error_in(hf, (xa, za, xb, zb), sub)
                    }
                }
                None => cell_error(hf, xa, za, xb, zb),
            };
            if e > best.0 {
                best = (e, (cj * self.leaf_size + ci) as u16);
            }
        });
        best
    }

    /// Check the tree against its heightfield from scratch: every node's min/max equals
    /// the min/max of its samples, parents contain their children, errors equal a full
    /// rescan. O(samples × levels); for tests and debugging.
    pub fn validate(&self, hf: &Heightfield) -> Result<(), String> {
        if (hf.width() - 1, hf.depth() - 1) != self.cells {
            return Err("heightfield size changed".into());
        }
        for n in self.nodes() {
            let (x0, z0, x1, z1) = self.cell_rect(n);
            if x0 >= x1 || z0 >= z1 {
                return Err(format!("{n:?} is empty"));
            }
            let mut lo = f32::INFINITY;
            let mut hi = f32::NEG_INFINITY;
            for z in z0..=z1 {
                for x in x0..=x1 {
                    lo = lo.min(hf.get(x, z));
                    hi = hi.max(hf.get(x, z));
                }
            }
            if self.min_max(n) != [lo, hi] {
                return Err(format!(
                    "{n:?} min/max {:?} != samples {:?}",
                    self.min_max(n),
                    [lo, hi]
                ));
            }
            if n.level >= 1 {
                let (e, _) = self.scan_node(hf, n, None);
                if e != self.error(n) {
                    return Err(format!("{n:?} error {} != rescan {e}", self.error(n)));
                }
            }
        }
        Ok(())
    }
}
