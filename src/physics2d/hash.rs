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

use super::types::{
    nearest_start, set_nearest, sort_hits, Aabb2, Broadphase, BroadphaseError, BroadphaseStats,
    Handle, Ray2, RayHit2, Slots,
};
use crate::spatial::bvh::prefetch;
use glam::Vec2;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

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

/// Integer cell rectangle, inclusive.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Range {
    x0: i32,
    y0: i32,
    x1: i32,
    y1: i32,
}

impl Range {
    fn count(&self) -> u64 {
        (self.x1 as i64 - self.x0 as i64 + 1) as u64 * (self.y1 as i64 - self.y0 as i64 + 1) as u64
    }
    #[inline(always)]
    fn contains(&self, x: i32, y: i32) -> bool {
        x >= self.x0 && x <= self.x1 && y >= self.y0 && y <= self.y1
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

#[repr(C, align(64))]
#[derive(Clone, Debug)]
struct Block {
    ids: [u32; BLOCK],
    key: (i32, i32),
    len: u16,
    /// Whether this is a cell's first block (the map points at it).
    head: bool,
    live: bool,
    /// Next block of the same cell, or `NONE`.
    next: u32,
    /// Last block of the chain (valid in the head block).
    tail: u32,
}

/// FxHash-style hasher: fast, and deterministic (no random seed), so results never
/// depend on the process.
#[derive(Default, Clone, Copy)]
struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_i32(&mut self, v: i32) {
        self.write_u64(v as u32 as u64);
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

type ChunkMap = HashMap<(i32, i32), u32, BuildHasherDefault<CellHasher>>;

/// Cells per chunk side in [`CellIndex`].
const CHUNK: i32 = 4;

/// The head blocks of a 4×4-cell chunk, by `x + 4·y` within it (`NONE`: empty cell);
/// one cache line.
#[repr(C, align(64))]
#[derive(Clone, Debug)]
struct Chunk {
    heads: [u32; (CHUNK * CHUNK) as usize],
}

/// Cell → head block: a hash map of 4×4-cell chunks, each one cache line of head
/// indices. Its map is 16× smaller than one of cells (it stays in cache even for 10⁵
/// objects), and a move's neighbouring cells share a chunk. Empty chunks are freed: an
/// occupied chunk costs 64 bytes, an empty one nothing.
#[derive(Clone, Debug, Default)]
struct CellIndex {
    map: ChunkMap,
    chunks: Vec<Chunk>,
    free: Vec<u32>,
    /// Occupied cells.
    cells: usize,
    /// Chunk-coordinate bounds of every chunk ever made (grows only; bounds ray and
    /// nearest-neighbour walks), or `None` before the first.
    extent: Option<Range>,
}

impl CellIndex {
    /// Chunk key and slot within the chunk of cell `key` (floor division: coordinates
    /// are within ±2³⁰).
    #[inline(always)]
    fn split(key: (i32, i32)) -> ((i32, i32), usize) {
        (
            (key.0 >> 2, key.1 >> 2),
            ((key.0 & (CHUNK - 1)) | (key.1 & (CHUNK - 1)) << 2) as usize,
        )
    }

    /// Head block of cell `key`, if occupied.
    #[inline(always)]
    fn get(&self, key: (i32, i32)) -> Option<u32> {
        let (c, k) = Self::split(key);
        let h = self.chunks[*self.map.get(&c)? as usize].heads[k];
        (h != NONE).then_some(h)
    }

    /// Make `head` the head block of empty cell `key`.
    fn insert(&mut self, key: (i32, i32), head: u32) {
        let (c, k) = Self::split(key);
        let ci = match self.map.get(&c) {
            Some(&ci) => ci,
            None => {
                let chunk = Chunk {
                    heads: [NONE; (CHUNK * CHUNK) as usize],
                };
                let ci = match self.free.pop() {
                    Some(ci) => {
                        self.chunks[ci as usize] = chunk;
                        ci
                    }
                    None => {
                        self.chunks.push(chunk);
                        self.chunks.len() as u32 - 1
                    }
                };
                self.map.insert(c, ci);
                let e = self.extent.get_or_insert(Range {
                    x0: c.0,
                    y0: c.1,
                    x1: c.0,
                    y1: c.1,
                });
                e.x0 = e.x0.min(c.0);
                e.y0 = e.y0.min(c.1);
                e.x1 = e.x1.max(c.0);
                e.y1 = e.y1.max(c.1);
                ci
            }
        };
        debug_assert_eq!(self.chunks[ci as usize].heads[k], NONE);
        self.chunks[ci as usize].heads[k] = head;
        self.cells += 1;
    }

    /// Mark occupied cell `key` empty (freeing its chunk when that empties).
    fn remove(&mut self, key: (i32, i32)) {
        let (c, k) = Self::split(key);
        let ci = self.map[&c];
        let chunk = &mut self.chunks[ci as usize];
        debug_assert_ne!(chunk.heads[k], NONE);
        chunk.heads[k] = NONE;
        self.cells -= 1;
        if chunk.heads.iter().all(|&h| h == NONE) {
            self.map.remove(&c);
            self.free.push(ci);
        }
    }

    /// Occupied cells.
    fn len(&self) -> usize {
        self.cells
    }

    /// Every occupied cell and its head block, in a deterministic order.
    fn for_each(&self, mut f: impl FnMut((i32, i32), u32)) {
        let mut keys: Vec<((i32, i32), u32)> = self.map.iter().map(|(&c, &i)| (c, i)).collect();
        keys.sort_unstable();
        for (c, ci) in keys {
            for (k, &h) in self.chunks[ci as usize].heads.iter().enumerate() {
                if h != NONE {
                    let k = k as i32;
                    f((c.0 * CHUNK + (k & (CHUNK - 1)), c.1 * CHUNK + (k >> 2)), h);
                }
            }
        }
    }

    /// Cell range covering every cell ever occupied (grows only), or `None` before
    /// the first.
    fn extent(&self) -> Option<Range> {
        self.extent.map(|e| Range {
            x0: e.x0 * CHUNK,
            y0: e.y0 * CHUNK,
            x1: e.x1 * CHUNK + (CHUNK - 1),
            y1: e.y1 * CHUNK + (CHUNK - 1),
        })
    }

    /// Occupied chunks.
    fn chunks(&self) -> usize {
        self.map.len()
    }

    fn memory_bytes(&self) -> usize {
        self.map.capacity() * 16 + self.chunks.capacity() * 64 + self.free.capacity() * 4
    }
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

/// Blocks a cell may have to use the fixed-array pair path.
const SMALL_BLOCKS: usize = 4;
/// Entries a cell may have to use the fixed-array pair path.
const SMALL: usize = SMALL_BLOCKS * BLOCK;
/// Pairs a small cell can report, plus the three slots a four-lane store may write
/// past the last.
const SMALL_PAIRS: usize = SMALL * (SMALL - 1) / 2 + 3;

/// Bit positions of each 4-bit mask, left-packed into 16-bit lanes (unused lanes 0).
const LEFT_PACK: [u64; 16] = {
    let mut t = [0u64; 16];
    let mut m = 0;
    while m < 16 {
        let (mut lane, mut q) = (0, 0);
        while q < 4 {
            if m & (1 << q) != 0 {
                t[m] |= (q as u64) << (16 * lane);
                lane += 1;
            }
            q += 1;
        }
        m += 1;
    }
    t
};

/// Set bits of each 4-bit mask (x86-64's baseline has no popcount instruction).
const POP4: [u8; 16] = [0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4];

/// Scratch for [`small_cell_pairs`], reused across cells.
struct SmallScratch {
    words: [u32; SMALL],
    /// Object indices by local position (256 so a `u8` position needs no check).
    ids: [u32; 256],
    es: [SBox; SMALL + 3],
    /// Reported pairs as local positions `i << 8 | j`.
    pairs: [u16; SMALL_PAIRS],
}

impl SmallScratch {
    fn new() -> Box<Self> {
        Box::new(Self {
            words: [0; SMALL],
            ids: [0; 256],
            es: [SBox::NEVER; SMALL + 3],
            pairs: [0; SMALL_PAIRS],
        })
    }
}

/// Appends to `pairs` (from `*pos`) `i << 8 | (j0 + k)` for every `k < len` where `a`
/// overlaps `bs[k]`; `bs` holds at least [`padded`]`(len)` boxes and `pairs` at least
/// `*pos + len + 3` slots. Four boxes per step, branch-free: each step stores four
/// left-packed candidates and advances `*pos` by the number of hits, so emission costs
/// no mispredicted loop exits.
#[inline(always)]
fn compact_overlaps(
    a: &SBox,
    bs: &[SBox],
    len: usize,
    i: usize,
    j0: usize,
    pairs: &mut [u16],
    pos: &mut usize,
) {
    debug_assert!(i < 256 && j0 + padded(len) <= 256);
    let groups = padded(len) / 4;
    assert!(groups * 4 <= bs.len() && *pos + len + 3 <= pairs.len());
    let lanes = ((i << 8 | j0) as u64) * 0x0001_0001_0001_0001;
    for q in 0..groups {
        let mut hits = overlap4(a, &bs[4 * q..4 * q + 4]);
        let rest = len - 4 * q;
        if rest < 4 {
            hits &= (1 << rest) - 1;
        }
        let v = LEFT_PACK[hits as usize] + lanes + (4 * q as u64) * 0x0001_0001_0001_0001;
        let at = *pos;
        pairs[at..at + 4].copy_from_slice(&[
            v as u16,
            (v >> 16) as u16,
            (v >> 32) as u16,
            (v >> 48) as u16,
        ]);
        *pos = at + POP4[hits as usize] as usize;
    }
}

/// The pairs a cell of at most [`SMALL`] entries reports (its entry words in
/// `sc.words[..n]`), laid out as [H, X, Y, Z] in fixed local arrays: H against every
/// later entry, X against Y; `f` gets the object indices of each.
#[inline(always)]
fn small_cell_pairs(
    n: usize,
    boxes: &[Aabb2],
    sc: &mut SmallScratch,
    f: &mut impl FnMut(u32, u32),
) {
    let words = &sc.words[..n];
    let mut count = [0usize; 4];
    for &e in words {
        count[(3 - (e >> 30)) as usize] += 1;
    }
    let (x0, y0) = (count[0], count[0] + count[1]);
    let y1 = y0 + count[2];
    let mut at = [0, x0, y0, y1];
    for &e in words {
        let g = (3 - (e >> 30)) as usize;
        let id = e & ID_MASK;
        let k = at[g];
        sc.ids[k] = id;
        sc.es[k] = SBox::new(&boxes[id as usize]);
        at[g] = k + 1;
    }
    let mut pos = 0;
    for i in 0..x0 {
        compact_overlaps(
            &sc.es[i],
            &sc.es[i + 1..],
            n - i - 1,
            i,
            i + 1,
            &mut sc.pairs,
            &mut pos,
        );
    }
    if y1 > y0 {
        for i in x0..y0 {
            compact_overlaps(
                &sc.es[i],
                &sc.es[y0..],
                y1 - y0,
                i,
                y0,
                &mut sc.pairs,
                &mut pos,
            );
        }
    }
    for &p in &sc.pairs[..pos] {
        f(sc.ids[(p >> 8) as usize], sc.ids[(p & 0xff) as usize]);
    }
}

/// A box in the pair pass's test form `[min.x, min.y, −max.x, −max.y]`: `a` and `b`
/// overlap iff every lane of `b` is ≤ the same lane of [`SBox::probe`]`(a)`, one
/// four-lane compare.
#[repr(C, align(16))]
#[derive(Clone, Copy, Debug)]
struct SBox([f32; 4]);

// `SBox::new` loads an `Aabb2` as four packed `f32`s.
const _: () = assert!(std::mem::size_of::<Aabb2>() == 16);

impl SBox {
    /// Padding after a cell's boxes: overlaps nothing (`min = +∞`).
    const NEVER: SBox = SBox([f32::INFINITY; 4]);

    #[inline(always)]
    fn new(b: &Aabb2) -> Self {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline; `Aabb2` is four `f32`s
        // (`min.x, min.y, max.x, max.y`, `repr(C)`), read unaligned.
        unsafe {
            use std::arch::x86_64::*;
            let v = _mm_loadu_ps(b as *const Aabb2 as *const f32);
            let sign = _mm_set_ps(-0.0, -0.0, 0.0, 0.0);
            std::mem::transmute::<__m128, SBox>(_mm_xor_ps(v, sign))
        }
        #[cfg(not(target_arch = "x86_64"))]
        SBox([b.min.x, b.min.y, -b.max.x, -b.max.y])
    }

    /// `[max.x, max.y, −min.x, −min.y]`.
    #[inline(always)]
    fn probe(&self) -> [f32; 4] {
        let v = self.0;
        [-v[2], -v[3], -v[0], -v[1]]
    }
}

/// Readable boxes `overlap_mask` needs for `len` tested ones (it tests four at a time).
#[inline(always)]
fn padded(len: usize) -> usize {
    len.next_multiple_of(4)
}

/// Bit `q` set when `a` overlaps `bs[q]`, for the four boxes of `bs`, without
/// branches.
#[inline(always)]
fn overlap4(a: &SBox, bs: &[SBox]) -> u32 {
    let bs: &[SBox; 4] = bs.try_into().expect("four boxes");
    let p = a.probe();
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE2 is part of the x86-64 baseline; each load reads one whole 16-aligned
    // `SBox` of `bs`.
    unsafe {
        use std::arch::x86_64::*;
        let pv = _mm_loadu_ps(p.as_ptr());
        let c = |q: usize| _mm_castps_si128(_mm_cmple_ps(_mm_load_ps(bs[q].0.as_ptr()), pv));
        // Lane masks of the four boxes, packed to one byte per lane: box q's four bytes
        // form 32-bit lane q, all ones iff every lane compare held.
        let bytes = _mm_packs_epi16(_mm_packs_epi32(c(0), c(1)), _mm_packs_epi32(c(2), c(3)));
        _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(bytes, _mm_set1_epi32(-1)))) as u32
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let mut m = 0;
        for (q, b) in bs.iter().enumerate() {
            let hit = (b.0[0] <= p[0]) & (b.0[1] <= p[1]) & (b.0[2] <= p[2]) & (b.0[3] <= p[3]);
            m |= (hit as u32) << q;
        }
        m
    }
}

/// Bit `k` set when `a` overlaps `bs[k]`, for `k < len ≤ 64`; `bs` holds at least
/// [`padded`]`(len)` boxes. Four boxes per step, without branches.
#[inline(always)]
fn overlap_mask(a: &SBox, bs: &[SBox], len: usize) -> u64 {
    assert!(len <= 64 && padded(len) <= bs.len());
    let mut mask = 0u64;
    for q in 0..padded(len) / 4 {
        mask |= (overlap4(a, &bs[4 * q..4 * q + 4]) as u64) << (4 * q);
    }
    if len < 64 {
        mask &= (1u64 << len) - 1;
    }
    mask
}

#[inline(always)]
fn ordered_handles(a: u32, b: u32, handle: &impl Fn(u32) -> Handle) -> (Handle, Handle) {
    let (x, y) = ordered(a, b);
    (handle(x), handle(y))
}

#[inline(always)]
fn ordered(a: u32, b: u32) -> (u32, u32) {
    if a < b {
        (a, b)
    } else {
        (b, a)
    }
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
        let h = self.objs.insert(Obj { oversize: NONE })?;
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
        out.clear();
        let boxes = &self.boxes;
        let gens = &self.gens;
        let handle = |i: u32| Handle {
            index: i,
            generation: gens[i as usize],
        };
        let mut heads = std::mem::take(&mut self.heads);
        heads.clear();
        heads.extend(
            self.blocks
                .iter()
                .enumerate()
                .filter(|(_, b)| b.live && b.head)
                .map(|(i, _)| i as u32),
        );
        // Entries are gathered by object index: start loading a cell's boxes four
        // cells ahead so the gathers overlap instead of waiting one by one.
        const AHEAD: usize = 4;
        let fetch = |h: u32| {
            let mut c = h;
            while c != NONE {
                let b = &self.blocks[c as usize];
                for &i in &b.ids[..b.len as usize] {
                    let i = (i & ID_MASK) as usize;
                    prefetch(boxes.as_ptr().wrapping_add(i) as *const u8);
                }
                c = b.next;
            }
        };
        for &h in heads.iter().take(AHEAD) {
            fetch(h);
        }
        // Each cell's entries by flags: H starts here on both axes (the object's home
        // cell), X only in this column, Y only in this row, Z in neither. A pair's
        // intersection's lower-left corner lies in this cell iff, on each axis, one of
        // the two starts here (both ranges hold the cell, and floor is monotonic): so
        // only H×H, H×(X ∪ Y ∪ Z) and X×Y are tested, each pair in exactly one cell.
        // Scratch, grown to the largest cell (only the first `n` entries are used).
        let mut ids: Vec<u32> = vec![0; 64];
        let mut es: Vec<SBox> = Vec::new();
        let mut sc = SmallScratch::new();
        for (k, &hi) in heads.iter().enumerate() {
            if let Some(&n) = heads.get(k + AHEAD) {
                fetch(n);
            }
            // Most cells fit a few blocks: copy them whole (fixed-size copies, no
            // memcpy call; only `n` entries are used) into fixed local arrays.
            let mut n = 0;
            let mut c = hi;
            for _ in 0..SMALL_BLOCKS {
                if c == NONE {
                    break;
                }
                let b = &self.blocks[c as usize];
                sc.words[n..n + BLOCK].copy_from_slice(&b.ids);
                n += b.len as usize;
                c = b.next;
            }
            if c == NONE {
                small_cell_pairs(n, boxes, &mut sc, &mut |a, b| {
                    out.push(ordered_handles(a, b, &handle))
                });
                continue;
            }
            // Lay the cell's entries out as [H, X, Y, Z] (counting sort by flags).
            let mut count = [0usize; 4];
            let mut c = hi;
            while c != NONE {
                let cb = &self.blocks[c as usize];
                for &e in &cb.ids[..cb.len as usize] {
                    count[(3 - (e >> 30)) as usize] += 1;
                }
                c = cb.next;
            }
            let n = count.iter().sum();
            let (x0, y0, y1) = (
                count[0],
                count[0] + count[1],
                count[0] + count[1] + count[2],
            );
            let mut at = [0, x0, y0, y1];
            ids.clear();
            ids.resize(n, 0);
            es.clear();
            // Three more readable boxes: `overlap_mask` tests four at a time.
            es.resize(n + 3, SBox::NEVER);
            let mut c = hi;
            while c != NONE {
                let cb = &self.blocks[c as usize];
                for &e in &cb.ids[..cb.len as usize] {
                    let id = e & ID_MASK;
                    let g = (3 - (e >> 30)) as usize;
                    ids[at[g]] = id;
                    es[at[g]] = SBox::new(&boxes[id as usize]);
                    at[g] += 1;
                }
                c = cb.next;
            }
            // H entries against every later entry (H, X, Y, Z); X entries against Y.
            for i in 0..y0 {
                let (lo, hi_j) = if i < x0 { (i + 1, n) } else { (y0, y1) };
                for base in (lo..hi_j).step_by(64) {
                    let len = (hi_j - base).min(64);
                    let mut mask = overlap_mask(&es[i], &es[base..], len);
                    while mask != 0 {
                        let j = base + mask.trailing_zeros() as usize;
                        mask &= mask - 1;
                        out.push(ordered_handles(ids[i], ids[j], &handle));
                    }
                }
            }
        }
        // Oversize objects against everything (each oversize pair once).
        for (k, &a) in self.oversize.iter().enumerate() {
            let ba = boxes[a as usize];
            for (i, o) in self.objs.iter() {
                if i == a || (o.oversize != NONE && (o.oversize as usize) < k) {
                    continue;
                }
                if ba.overlaps(&boxes[i as usize]) {
                    let (x, y) = ordered(a, i);
                    out.push((handle(x), handle(y)));
                }
            }
        }
        self.heads = heads;
        self.last_pairs = out.len() as u32;
    }

    fn query(&self, region: Aabb2, out: &mut Vec<Handle>) -> Result<(), BroadphaseError> {
        region.check()?;
        out.clear();
        let q = self.range(&region);
        let mut ids = Vec::new();
        self.cells_in(q, |h| {
            let key = self.blocks[h as usize].key;
            self.for_entries(h, |id, b| {
                if !b.overlaps(&region) {
                    return;
                }
                // Report from the first cell of (object range ∩ query range) only.
                let r = self.range_of(id);
                if key == (r.x0.max(q.x0), r.y0.max(q.y0)) {
                    ids.push(id);
                }
            });
        });
        for &a in &self.oversize {
            if self.live_box(a).overlaps(&region) {
                ids.push(a);
            }
        }
        ids.sort_unstable();
        out.extend(ids.iter().map(|&i| self.handle(i)));
        Ok(())
    }

    fn raycast(&self, ray: &Ray2, out: &mut Vec<RayHit2>) -> Result<(), BroadphaseError> {
        ray.check()?;
        out.clear();
        let mut hits: Vec<(u32, f32)> = Vec::new();
        for &a in &self.oversize {
            if let Some(t) = self.live_box(a).ray_entry(ray) {
                hits.push((a, t));
            }
        }
        // Clip the ray to the bounds of everything (so infinite rays end).
        if let Some((t0, t1)) = self.bounds().and_then(|b| b.ray_interval(ray)) {
            let s = self.params.cell_size;
            let p0 = ray.origin + ray.dir * t0;
            let p1 = ray.origin + ray.dir * t1;
            let (mut cx, mut cy) = (self.cell(p0.x), self.cell(p0.y));
            let (ex, ey) = (self.cell(p1.x), self.cell(p1.y));
            let steps =
                (ex as i64 - cx as i64).unsigned_abs() + (ey as i64 - cy as i64).unsigned_abs();
            let visit = |h: u32, hits: &mut Vec<(u32, f32)>| {
                self.for_entries(h, |id, b| {
                    if let Some(t) = b.ray_entry(ray) {
                        hits.push((id, t));
                    }
                });
            };
            if steps > (self.objs.len() + self.cells.len()) as u64 {
                // A walk longer than testing everything: test everything.
                for (i, o) in self.objs.iter() {
                    if o.oversize == NONE {
                        if let Some(t) = self.boxes[i as usize].ray_entry(ray) {
                            hits.push((i, t));
                        }
                    }
                }
            } else {
                // 2D DDA (Amanatides & Woo). Boundary distances are recomputed from the
                // integer cell each step (no accumulated drift); at a corner crossing
                // (equal distances, within rounding) both side cells are visited too, so
                // a box touching only the corner point is not skipped.
                let (sx, sy) = (ray.dir.x.signum() as i32, ray.dir.y.signum() as i32);
                let next = |c: i32, step: i32, o: f32, d: f32| -> f32 {
                    if d == 0.0 {
                        f32::INFINITY
                    } else {
                        let edge = (c + (step > 0) as i32) as f32 * s;
                        (edge - o) / d
                    }
                };
                let look = |x: i32, y: i32, hits: &mut Vec<(u32, f32)>| {
                    if let Some(h) = self.cells.get((x, y)) {
                        visit(h, hits);
                    }
                };
                look(cx, cy, &mut hits);
                let mut guard = steps + 4;
                while (cx, cy) != (ex, ey) && guard > 0 {
                    guard -= 1;
                    let tx = next(cx, sx, ray.origin.x, ray.dir.x);
                    let ty = next(cy, sy, ray.origin.y, ray.dir.y);
                    let tie = (tx - ty).abs() <= 1e-6 * tx.abs().max(ty.abs());
                    if tx.is_finite() && ty.is_finite() && tie {
                        look(cx + sx, cy, &mut hits);
                        look(cx, cy + sy, &mut hits);
                        cx += sx;
                        cy += sy;
                    } else if tx < ty {
                        cx += sx;
                    } else {
                        cy += sy;
                    }
                    if tx.min(ty) > t1 * (1.0 + 1e-6) + 1e-6 {
                        break;
                    }
                    look(cx, cy, &mut hits);
                }
            }
        }
        hits.sort_unstable_by_key(|h| h.0);
        hits.dedup_by_key(|h| h.0);
        out.extend(hits.iter().map(|&(i, t)| RayHit2 {
            handle: self.handle(i),
            t,
        }));
        sort_hits(out);
        Ok(())
    }

    fn nearest(
        &self,
        p: Vec2,
        k: usize,
        out: &mut Vec<(Handle, f32)>,
    ) -> Result<(), BroadphaseError> {
        if !nearest_start(p, k, self.objs.len(), out)? {
            return Ok(());
        }
        let mut cand: Vec<(u32, f32)> = self
            .oversize
            .iter()
            .map(|&a| (a, self.live_box(a).distance(p)))
            .collect();
        let s = self.params.cell_size;
        let (px, py) = (self.cell(p.x), self.cell(p.y));
        let br = self.cells.extent().unwrap_or(Range {
            x0: px,
            y0: py,
            x1: px,
            y1: py,
        });
        // Rings of cells around p's cell; ring r's cells are at least (r − 1)·s away.
        let max_r = [
            (px as i64 - br.x0 as i64).abs(),
            (br.x1 as i64 - px as i64).abs(),
            (py as i64 - br.y0 as i64).abs(),
            (br.y1 as i64 - py as i64).abs(),
        ]
        .into_iter()
        .max()
        .unwrap_or(0);
        let mut visited: u64 = 0;
        let mut r: i64 = 0;
        loop {
            // Enough candidates and the next ring cannot be nearer: done.
            // An object spanning several cells is found once per cell: count it once.
            cand.sort_unstable_by_key(|c| c.0);
            cand.dedup_by_key(|c| c.0);
            if cand.len() >= k {
                let mut d: Vec<f32> = cand.iter().map(|c| c.1).collect();
                d.sort_unstable_by(f32::total_cmp);
                if d[k - 1] < (r - 1).max(0) as f32 * s {
                    break;
                }
            }
            if r > max_r {
                break;
            }
            let ring = if r == 0 { 1 } else { 8 * r as u64 };
            visited += ring;
            if visited > (self.objs.len() + self.cells.len()) as u64 * 2 {
                // Rings cost more than a scan: scan everything instead.
                cand.clear();
                for (i, _) in self.objs.iter() {
                    cand.push((i, self.boxes[i as usize].distance(p)));
                }
                break;
            }
            let mut look = |x: i64, y: i64| {
                if x.abs() > COORD_LIMIT as i64 || y.abs() > COORD_LIMIT as i64 {
                    return;
                }
                if let Some(h) = self.cells.get((x as i32, y as i32)) {
                    self.for_entries(h, |id, b| cand.push((id, b.distance(p))));
                }
            };
            let (cx, cy) = (px as i64, py as i64);
            if r == 0 {
                look(cx, cy);
            } else {
                for x in cx - r..=cx + r {
                    look(x, cy - r);
                    look(x, cy + r);
                }
                for y in cy - r + 1..=cy + r - 1 {
                    look(cx - r, y);
                    look(cx + r, y);
                }
            }
            r += 1;
        }
        cand.sort_unstable_by_key(|c| c.0);
        cand.dedup_by_key(|c| c.0);
        set_nearest(out, cand.iter().map(|&(i, d)| (self.handle(i), d)), k);
        Ok(())
    }

    fn for_each_region(&self, f: &mut dyn FnMut(Aabb2, u32)) {
        let s = self.params.cell_size;
        for (i, b) in self.blocks.iter().enumerate() {
            if b.live && b.head {
                let mut n = 0u32;
                self.for_entries(i as u32, |_, _| n += 1);
                let lo = Vec2::new(b.key.0 as f32, b.key.1 as f32) * s;
                f(Aabb2::new(lo, lo + Vec2::splat(s)), n);
            }
        }
    }

    fn stats(&self) -> BroadphaseStats {
        let mut max = 0u32;
        let mut total = 0u64;
        self.cells.for_each(|_, h| {
            let mut n = 0u32;
            let mut b = h;
            while b != NONE {
                n += self.blocks[b as usize].len as u32;
                b = self.blocks[b as usize].next;
            }
            max = max.max(n);
            total += n as u64;
        });
        let cells = self.cells.len() as u32;
        BroadphaseStats {
            objects: self.objs.len() as u32,
            cells,
            max_per_cell: max,
            mean_per_cell: if cells > 0 {
                total as f32 / cells as f32
            } else {
                0.0
            },
            oversize: self.oversize.len() as u32,
            depth: 0,
            pairs: self.last_pairs,
            memory_bytes: (self.objs.memory_bytes()
                + self.boxes.capacity() * 16
                + self.gens.capacity() * 4
                + self.blocks.capacity() * std::mem::size_of::<Block>()
                + self.free_blocks.capacity() * 4
                + self.cells.memory_bytes()
                + self.oversize.capacity() * 4
                + self.heads.capacity() * 4) as u64,
        }
    }

    fn validate(&self) -> Result<(), String> {
        // Every live object is in every cell of its box's range exactly once, or in the
        // oversize list.
        let mut expected = 0u64;
        for (i, slot) in self.objs.items.iter().enumerate() {
            if slot.value.is_none()
                && (!self.boxes[i].min.x.is_nan() || self.gens[i] != slot.generation)
            {
                return Err(format!("removed slot {i}: stale mirror"));
            }
        }
        for (i, o) in self.objs.iter() {
            let range = self.range_of(i);
            if self.gens[i as usize] != self.objs.items[i as usize].generation {
                return Err(format!("object {i}: stale generation mirror"));
            }
            if !self.fits_cells(&range) {
                if o.oversize == NONE || self.oversize.get(o.oversize as usize) != Some(&i) {
                    return Err(format!("object {i}: should be in the oversize list"));
                }
                continue;
            }
            if o.oversize != NONE {
                return Err(format!("object {i}: in the oversize list but fits cells"));
            }
            for y in range.y0..=range.y1 {
                for x in range.x0..=range.x1 {
                    let Some(head) = self.cells.get((x, y)) else {
                        return Err(format!("object {i}: cell ({x}, {y}) missing"));
                    };
                    let mut n = 0;
                    self.for_entries(head, |id, _| n += (id == i) as u32);
                    if n != 1 {
                        return Err(format!("object {i}: {n} entries in cell ({x}, {y})"));
                    }
                }
            }
            expected += range.count();
        }
        // No stale entries: every entry is a live object whose range holds the cell,
        // chains are consistent, no empty cell is kept.
        let mut entries = 0u64;
        let mut cells = Vec::new();
        self.cells.for_each(|key, h| cells.push((key, h)));
        if cells.len() != self.cells.len() {
            return Err("occupied cell count wrong".into());
        }
        if cells
            .iter()
            .map(|c| CellIndex::split(c.0).0)
            .collect::<std::collections::BTreeSet<_>>()
            .len()
            != self.cells.chunks()
        {
            return Err("an empty chunk is kept".into());
        }
        if self.cells.chunks() + self.cells.free.len() != self.cells.chunks.len() {
            return Err("chunk free list inconsistent".into());
        }
        for (key, h) in cells {
            let hb = &self.blocks[h as usize];
            if !(hb.live && hb.head && hb.key == key) {
                return Err(format!("cell {key:?}: bad head block"));
            }
            let mut b = h;
            let mut last = h;
            while b != NONE {
                let blk = &self.blocks[b as usize];
                if !blk.live || blk.key != key || blk.len == 0 || (b != h && blk.head) {
                    return Err(format!("cell {key:?}: bad chain block {b}"));
                }
                if blk.next != NONE && (blk.len as usize) < BLOCK {
                    return Err(format!("cell {key:?}: a non-tail block is not full"));
                }
                for &e in &blk.ids[..blk.len as usize] {
                    let id = e & ID_MASK;
                    let live = self
                        .objs
                        .items
                        .get(id as usize)
                        .is_some_and(|s| s.value.is_some());
                    if !live || !self.range_of(id).contains(key.0, key.1) {
                        return Err(format!("cell {key:?}: stale entry {id}"));
                    }
                    if e != self.tag(key, id) {
                        return Err(format!("cell {key:?}: entry {id} has stale flags"));
                    }
                }
                entries += blk.len as u64;
                last = b;
                b = blk.next;
            }
            if hb.tail != last {
                return Err(format!("cell {key:?}: tail pointer wrong"));
            }
        }
        if entries != expected {
            return Err(format!("{entries} entries in cells, {expected} expected"));
        }
        let live_blocks = self.blocks.iter().filter(|b| b.live).count();
        if live_blocks + self.free_blocks.len() != self.blocks.len() {
            return Err("block free list inconsistent".into());
        }
        for (k, &a) in self.oversize.iter().enumerate() {
            let ok = self
                .objs
                .items
                .get(a as usize)
                .and_then(|s| s.value.as_ref())
                .is_some_and(|o| o.oversize as usize == k);
            if !ok {
                return Err(format!("oversize entry {k} stale"));
            }
        }
        Ok(())
    }
}
