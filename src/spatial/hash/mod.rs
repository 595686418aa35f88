//! A uniform spatial hash: square cells in a hash map, each object in every cell its box
//! overlaps. Best when objects are of similar size (cell size ≈ 3–5× the common size,
//! see [`HashParams::cell_size`]).
//!
//! Layout, for speed with thousands of moving objects:
//! * every object's box sits in one dense array by index (its cell range is computed
//!   from it, not stored): a move that stays in the same cells (most moves) is one
//!   write there and no hash lookup;
//! * a cell holds object indices only, in one-cache-line blocks of [`BLOCK`], chained
//!   when it holds more; blocks sit in one slab, so the all-pairs pass streams through
//!   memory; a move into or out of a cell appends or swap-removes there (no
//!   back-pointers to fix);
//! * the cell map is keyed by 4×4-cell chunks whose head indices fill one cache line,
//!   so the map stays in cache and a move's cells usually share one lookup;
//! * a pair is reported by the one cell that holds the lower-left corner of the two
//!   boxes' intersection (from their integer cell ranges), so it is found once without
//!   a visited set;
//! * overlap tests run four boxes per SSE2 step on a `[min, −max]` box form (one
//!   compare per box); a cell's pairs are written out branch-free (left-packed
//!   candidate stores), so emission costs no mispredicted loop exits.
//!
//! Objects spanning more than `max_cells_per_object` cells go to an oversize list and
//! are tested against everything instead (never an unbounded cell loop). Cell
//! coordinates saturate at ±2³⁰, so objects far outside any expected world still work.

mod cells;
mod pairs;
mod query;
mod validate;

use super::broadphase::{Broadphase, BroadphaseError, BroadphaseStats, Handle, RayHit2};
use super::slots::Slots;
use crate::math::{Aabb2, Ray2};
use cells::{Block, CellIndex, Range};
use glam::Vec2;

/// Object indices per cell block (one 64-byte line with the block header).
pub const BLOCK: usize = 11;
const NONE: u32 = u32::MAX;
/// Entries are `index | flags << 30`; flag bit 0: the object's cell range starts in
/// this cell's column, bit 1: in its row. The pair pass uses them to test only the
/// pairs a cell reports (see [`SpatialHash::pairs`]).
const ID_MASK: u32 = (1 << 30) - 1;
const COORD_LIMIT: f32 = (1u32 << 30) as f32;

/// Spatial hash knobs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HashParams {
    /// Cell side, world units (default 10: about 4× the width of a common object;
    /// measured best for boxes 1–4 units wide, see the README). Larger cells mean
    /// fewer cell changes per move and more pair tests per cell.
    pub cell_size: f32,
    /// Objects spanning more cells than this go to the oversize list (default 64).
    pub max_cells_per_object: u32,
}

impl Default for HashParams {
    fn default() -> Self {
        Self {
            cell_size: 10.0,
            max_cells_per_object: 64,
        }
    }
}

/// The box of a removed slot (NaN: no live box has it; boxes are checked finite).
const DEAD: Aabb2 = Aabb2 {
    min: Vec2::NAN,
    max: Vec2::NAN,
};

/// Cold per-object data.
#[derive(Clone, Debug)]
struct Obj {
    /// Index in the oversize list, or `NONE`.
    oversize: u32,
}

/// A uniform-grid spatial hash broadphase (see the module docs).
#[derive(Clone, Debug)]
pub struct SpatialHash {
    params: HashParams,
    inv_cell: f32,
    objs: Slots<Obj>,
    /// Box of every slot, by index (16 bytes each: the array pair tests gather from,
    /// small enough to stay in L2 for 10⁵ objects).
    boxes: Vec<Aabb2>,
    /// Generation of every slot, by index (to make handles without touching `objs`).
    gens: Vec<u32>,
    blocks: Vec<Block>,
    free_blocks: Vec<u32>,
    cells: CellIndex,
    /// Oversize objects (slot indices).
    oversize: Vec<u32>,
    last_pairs: u32,
    /// Reused buffer.
    heads: Vec<u32>,
}

/// `floor(v · inv)` clamped to ±2³⁰ (without a libm call: x86-64's baseline has no
/// SSE4.1 rounding instruction).
#[inline(always)]
fn cell_of(v: f32, inv: f32) -> i32 {
    let x = v * inv;
    // Plain comparisons (one min/max instruction each; `f32::clamp` adds NaN and
    // argument checks). `x` is never NaN: boxes are finite and `inv` positive.
    #[allow(clippy::manual_clamp)]
    let x = if x < -COORD_LIMIT {
        -COORD_LIMIT
    } else if x > COORD_LIMIT {
        COORD_LIMIT
    } else {
        x
    };
    // SAFETY: `x` is finite and within ±2³⁰ here, so the truncation is in range
    // (`as i32` would add saturation and NaN checks on this hot path).
    let i: i32 = unsafe { x.to_int_unchecked() };
    i - ((i as f32) > x) as i32
}

impl SpatialHash {
    /// An empty hash; errors for a cell size that is not finite and positive or a zero
    /// cell limit.
    pub fn new(params: HashParams) -> Result<Self, BroadphaseError> {
        if !(params.cell_size.is_finite() && params.cell_size > 0.0) {
            return Err(BroadphaseError::Params("cell_size must be finite and > 0"));
        }
        if params.max_cells_per_object == 0 {
            return Err(BroadphaseError::Params("max_cells_per_object must be >= 1"));
        }
        Ok(Self {
            params,
            inv_cell: 1.0 / params.cell_size,
            objs: Slots::default(),
            boxes: Vec::new(),
            gens: Vec::new(),
            blocks: Vec::new(),
            free_blocks: Vec::new(),
            cells: CellIndex::default(),
            oversize: Vec::new(),
            last_pairs: 0,
            heads: Vec::new(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> HashParams {
        self.params
    }

    #[inline(always)]
    fn cell(&self, v: f32) -> i32 {
        cell_of(v, self.inv_cell)
    }

    #[inline(always)]
    fn range(&self, b: &Aabb2) -> Range {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline. The four lanes are the box's
        // corners times the inverse cell size, clamped to ±2³⁰ (finite boxes, so no
        // NaN), so the truncating conversion is in range; the result is `cell_of` on
        // each lane (truncate, then subtract 1 where that rounded up).
        unsafe {
            use std::arch::x86_64::*;
            let v = _mm_mul_ps(
                _mm_set_ps(b.max.y, b.max.x, b.min.y, b.min.x),
                _mm_set1_ps(self.inv_cell),
            );
            let v = _mm_min_ps(
                _mm_max_ps(v, _mm_set1_ps(-COORD_LIMIT)),
                _mm_set1_ps(COORD_LIMIT),
            );
            let t = _mm_cvttps_epi32(v);
            let up = _mm_castps_si128(_mm_cmpgt_ps(_mm_cvtepi32_ps(t), v));
            let r: [i32; 4] = std::mem::transmute(_mm_add_epi32(t, up));
            Range {
                x0: r[0],
                y0: r[1],
                x1: r[2],
                y1: r[3],
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        Range {
            x0: self.cell(b.min.x),
            y0: self.cell(b.min.y),
            x1: self.cell(b.max.x),
            y1: self.cell(b.max.y),
        }
    }

    fn fits_cells(&self, r: &Range) -> bool {
        r.count() <= self.params.max_cells_per_object as u64
    }

    fn alloc_block(&mut self, key: (i32, i32), head: bool) -> u32 {
        let b = Block {
            ids: [0; BLOCK],
            key,
            len: 0,
            head,
            live: true,
            next: NONE,
            tail: NONE,
        };
        if let Some(i) = self.free_blocks.pop() {
            self.blocks[i as usize] = b;
            i
        } else {
            self.blocks.push(b);
            self.blocks.len() as u32 - 1
        }
    }

    /// Cell range of live object `id` (of its current box).
    #[inline(always)]
    fn range_of(&self, id: u32) -> Range {
        self.range(&self.boxes[id as usize])
    }

    /// The entry word of object `id` in cell `key` (its current range's flags).
    #[inline(always)]
    fn tag(&self, key: (i32, i32), id: u32) -> u32 {
        let r = &self.range_of(id);
        id | ((r.x0 == key.0) as u32) << 30 | ((r.y0 == key.1) as u32) << 31
    }

    /// Append object `id` to cell `key`.
    fn push_entry(&mut self, key: (i32, i32), id: u32) {
        let word = self.tag(key, id);
        let head = match self.cells.get(key) {
            Some(h) => h,
            None => {
                let h = self.alloc_block(key, true);
                self.blocks[h as usize].tail = h;
                self.cells.insert(key, h);
                h
            }
        };
        let mut tail = self.blocks[head as usize].tail;
        if self.blocks[tail as usize].len as usize == BLOCK {
            let nb = self.alloc_block(key, false);
            self.blocks[tail as usize].next = nb;
            self.blocks[head as usize].tail = nb;
            tail = nb;
        }
        let b = &mut self.blocks[tail as usize];
        b.ids[b.len as usize] = word;
        b.len += 1;
    }

    /// Rewrite object `id`'s entry word in cell `key` (its range's start changed).
    fn retag_entry(&mut self, key: (i32, i32), id: u32) {
        let word = self.tag(key, id);
        let mut b = self.cells.get(key).expect("occupied cell");
        while b != NONE {
            let blk = &mut self.blocks[b as usize];
            if let Some(e) = blk.ids[..blk.len as usize]
                .iter_mut()
                .find(|e| **e & ID_MASK == id)
            {
                *e = word;
                return;
            }
            b = blk.next;
        }
        unreachable!("object {id} not in cell {key:?}");
    }

    /// Remove object `id` from cell `key`: the cell's last entry moves into its place;
    /// empty blocks are freed.
    fn remove_entry(&mut self, key: (i32, i32), id: u32) {
        let head = self.cells.get(key).expect("occupied cell");
        let tail = self.blocks[head as usize].tail;
        let mut b = head;
        let slot = loop {
            let blk = &self.blocks[b as usize];
            if let Some(k) = blk.ids[..blk.len as usize]
                .iter()
                .position(|&x| x & ID_MASK == id)
            {
                break k;
            }
            b = blk.next;
            assert!(b != NONE, "object {id} not in cell {key:?}");
        };
        let last = self.blocks[tail as usize].len as usize - 1;
        let moved = self.blocks[tail as usize].ids[last];
        self.blocks[b as usize].ids[slot] = moved;
        self.blocks[tail as usize].len -= 1;
        if self.blocks[tail as usize].len == 0 {
            if tail == head {
                self.cells.remove(key);
                self.blocks[head as usize].live = false;
                self.free_blocks.push(head);
            } else {
                let mut p = head;
                while self.blocks[p as usize].next != tail {
                    p = self.blocks[p as usize].next;
                }
                self.blocks[p as usize].next = NONE;
                self.blocks[head as usize].tail = p;
                self.blocks[tail as usize].live = false;
                self.free_blocks.push(tail);
            }
        }
    }

    /// Put object `id` (its box already set, with cell range `range`) into its cells
    /// or the oversize list.
    fn place(&mut self, id: u32, range: Range) {
        if !self.fits_cells(&range) {
            let pos = self.oversize.len() as u32;
            self.oversize.push(id);
            self.obj_mut(id).oversize = pos;
            return;
        }
        for y in range.y0..=range.y1 {
            for x in range.x0..=range.x1 {
                self.push_entry((x, y), id);
            }
        }
    }

    /// Take object `id` out of its cells (those of `range`, where it was placed) or
    /// the oversize list.
    fn unplace(&mut self, id: u32, range: Range) {
        let over = std::mem::replace(&mut self.obj_mut(id).oversize, NONE);
        if over != NONE {
            self.oversize.swap_remove(over as usize);
            if let Some(&m) = self.oversize.get(over as usize) {
                self.obj_mut(m).oversize = over;
            }
            return;
        }
        for y in range.y0..=range.y1 {
            for x in range.x0..=range.x1 {
                self.remove_entry((x, y), id);
            }
        }
    }

    fn obj_mut(&mut self, id: u32) -> &mut Obj {
        self.objs.items[id as usize].value.as_mut().expect("live")
    }

    /// The slow part of a move: object `id`'s cell range goes from `old` to `range`
    /// (its box is already the new one).
    #[inline(never)]
    fn change_cells(&mut self, id: u32, old: Range, range: Range) {
        // Oversize exactly when the range does not fit (see `place`).
        if !self.fits_cells(&old) || !self.fits_cells(&range) {
            self.unplace(id, old);
            self.place(id, range);
        } else {
            self.move_cells(id, old, range);
        }
    }

    /// Move object `id` from the cells of `old` to those of `new` (both within the cell
    /// limit), touching only the cells that differ: most moves cross one cell edge.
    fn move_cells(&mut self, id: u32, old: Range, new: Range) {
        for y in old.y0..=old.y1 {
            for x in old.x0..=old.x1 {
                if !new.contains(x, y) {
                    self.remove_entry((x, y), id);
                }
            }
        }
        for y in new.y0..=new.y1 {
            for x in new.x0..=new.x1 {
                if !old.contains(x, y) {
                    self.push_entry((x, y), id);
                } else if ((x == old.x0) != (x == new.x0)) || ((y == old.y0) != (y == new.y0)) {
                    self.retag_entry((x, y), id);
                }
            }
        }
    }

    /// World box of every cell ever occupied (grows only; bounds ray walks), or
    /// `None` before the first (oversize objects are tested directly).
    fn bounds(&self) -> Option<Aabb2> {
        // The cells at the ±2³⁰ coordinate limit hold everything beyond it: unbounded.
        let s = self.params.cell_size;
        let lo = |c: i32| {
            if c <= -(1 << 30) {
                -f32::MAX
            } else {
                (c as f32 * s).max(-f32::MAX)
            }
        };
        let hi = |c: i32| {
            if c >= 1 << 30 {
                f32::MAX
            } else {
                ((c as f32 + 1.0) * s).min(f32::MAX)
            }
        };
        self.cells
            .extent()
            .map(|e| Aabb2::new(Vec2::new(lo(e.x0), lo(e.y0)), Vec2::new(hi(e.x1), hi(e.y1))))
    }

    /// The head blocks of the cells in `r` that exist (looked up when `r` is small,
    /// scanned otherwise), in a deterministic order.
    fn cells_in(&self, r: Range, mut f: impl FnMut(u32)) {
        let occupied = self.cells.len() as u64;
        if r.count() <= occupied.saturating_mul(2) {
            for y in r.y0..=r.y1 {
                for x in r.x0..=r.x1 {
                    if let Some(h) = self.cells.get((x, y)) {
                        f(h);
                    }
                }
            }
        } else {
            for (i, b) in self.blocks.iter().enumerate() {
                if b.live && b.head && r.contains(b.key.0, b.key.1) {
                    f(i as u32);
                }
            }
        }
    }

    /// Every entry of the cell whose head block is `h`.
    fn for_entries(&self, h: u32, mut f: impl FnMut(u32, &Aabb2)) {
        let mut b = h;
        while b != NONE {
            let blk = &self.blocks[b as usize];
            for &e in &blk.ids[..blk.len as usize] {
                let id = e & ID_MASK;
                f(id, &self.boxes[id as usize]);
            }
            b = blk.next;
        }
    }

    fn live_box(&self, id: u32) -> Aabb2 {
        self.boxes[id as usize]
    }

    /// Handle of live slot `i` (from the dense generation array).
    #[inline(always)]
    fn handle(&self, i: u32) -> Handle {
        Handle {
            index: i,
            generation: self.gens[i as usize],
        }
    }
}

impl Broadphase for SpatialHash {
    fn insert(&mut self, aabb: Aabb2) -> Result<Handle, BroadphaseError> {
        aabb.check()?;
        let range = self.range(&aabb);
        if self.objs.len() as u32 >= ID_MASK {
            return Err(BroadphaseError::Full);
        }
        let h = self
            .objs
            .insert(Obj { oversize: NONE })
            .ok_or(BroadphaseError::Full)?;
        let i = h.index as usize;
        if self.boxes.len() <= i {
            self.boxes.resize(i + 1, aabb);
            self.gens.resize(i + 1, 0);
        }
        self.boxes[i] = aabb;
        self.gens[i] = h.generation;
        self.place(h.index, range);
        Ok(h)
    }

    #[inline]
    fn update(&mut self, h: Handle, aabb: Aabb2) -> Result<(), BroadphaseError> {
        aabb.check()?;
        let range = self.range(&aabb);
        // Live iff the generation mirror matches and the box is not the removed
        // marker (the dense arrays only: this runs for every object every frame). The
        // old cell range comes from the old box, read from the line the write needs.
        let i = h.index as usize;
        if self.gens.get(i) != Some(&h.generation) || self.boxes[i].min.x.is_nan() {
            return Err(BroadphaseError::UnknownHandle);
        }
        let old = self.range(&self.boxes[i]);
        self.boxes[i] = aabb;
        if old != range {
            self.change_cells(h.index, old, range);
        }
        Ok(())
    }

    fn remove(&mut self, h: Handle) -> Result<(), BroadphaseError> {
        if self.objs.get(h).is_none() {
            return Err(BroadphaseError::UnknownHandle);
        }
        self.unplace(h.index, self.range_of(h.index));
        self.objs.remove(h);
        self.gens[h.index as usize] = self.objs.items[h.index as usize].generation;
        self.boxes[h.index as usize] = DEAD;
        Ok(())
    }

    fn get(&self, h: Handle) -> Option<Aabb2> {
        self.objs.get(h).map(|_| self.boxes[h.index as usize])
    }

    fn len(&self) -> usize {
        self.objs.len()
    }

    fn pairs(&mut self, out: &mut Vec<(Handle, Handle)>) {
        self.all_pairs(out)
    }

    fn query(&self, region: Aabb2, out: &mut Vec<Handle>) -> Result<(), BroadphaseError> {
        self.query_region(region, out)
    }

    fn raycast(&self, ray: &Ray2, out: &mut Vec<RayHit2>) -> Result<(), BroadphaseError> {
        self.raycast_cells(ray, out)
    }

    fn nearest(
        &self,
        p: Vec2,
        k: usize,
        out: &mut Vec<(Handle, f32)>,
    ) -> Result<(), BroadphaseError> {
        self.nearest_k(p, k, out)
    }

    fn for_each_region(&self, f: &mut dyn FnMut(Aabb2, u32)) {
        self.regions(f)
    }

    fn stats(&self) -> BroadphaseStats {
        self.counters()
    }

    fn validate(&self) -> Result<(), String> {
        self.check_invariants()
    }
}
