//! The all-pairs pass and its SIMD kernels: four boxes per SSE2 compare on a
//! `[min, −max]` form, branch-free left-packed emission, and a dense path for small
//! cells.

use super::{SpatialHash, BLOCK, ID_MASK, NONE};
use crate::hint::prefetch;
use crate::math::Aabb2;
use crate::spatial::Handle;

/// Blocks a cell may have to use the fixed-array pair path.
pub(super) const SMALL_BLOCKS: usize = 4;
/// Entries a cell may have to use the fixed-array pair path.
pub(super) const SMALL: usize = SMALL_BLOCKS * BLOCK;
/// Pairs a small cell can report, plus the three slots a four-lane store may write
/// past the last.
pub(super) const SMALL_PAIRS: usize = SMALL * (SMALL - 1) / 2 + 3;

/// Bit positions of each 4-bit mask, left-packed into 16-bit lanes (unused lanes 0).
pub(super) const LEFT_PACK: [u64; 16] = {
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
pub(super) const POP4: [u8; 16] = [0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4];

/// Scratch for [`small_cell_pairs`], reused across cells.
pub(super) struct SmallScratch {
    pub(super) words: [u32; SMALL],
    /// Object indices by local position (256 so a `u8` position needs no check).
    pub(super) ids: [u32; 256],
    pub(super) es: [SBox; SMALL + 3],
    /// Reported pairs as local positions `i << 8 | j`.
    pub(super) pairs: [u16; SMALL_PAIRS],
}

impl SmallScratch {
    pub(super) fn new() -> Box<Self> {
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
pub(super) fn compact_overlaps(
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
pub(super) fn small_cell_pairs(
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
pub(super) struct SBox([f32; 4]);

// `SBox::new` loads an `Aabb2` as four packed `f32`s.
const _: () = assert!(std::mem::size_of::<Aabb2>() == 16);

impl SBox {
    /// Padding after a cell's boxes: overlaps nothing (`min = +∞`).
    const NEVER: SBox = SBox([f32::INFINITY; 4]);

    #[inline(always)]
    pub(super) fn new(b: &Aabb2) -> Self {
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
    pub(super) fn probe(&self) -> [f32; 4] {
        let v = self.0;
        [-v[2], -v[3], -v[0], -v[1]]
    }
}

/// Readable boxes `overlap_mask` needs for `len` tested ones (it tests four at a time).
#[inline(always)]
pub(super) fn padded(len: usize) -> usize {
    len.next_multiple_of(4)
}

/// Bit `q` set when `a` overlaps `bs[q]`, for the four boxes of `bs`, without
/// branches.
#[inline(always)]
pub(super) fn overlap4(a: &SBox, bs: &[SBox]) -> u32 {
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
pub(super) fn overlap_mask(a: &SBox, bs: &[SBox], len: usize) -> u64 {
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
pub(super) fn ordered_handles(a: u32, b: u32, handle: &impl Fn(u32) -> Handle) -> (Handle, Handle) {
    let (x, y) = ordered(a, b);
    (handle(x), handle(y))
}

#[inline(always)]
pub(super) fn ordered(a: u32, b: u32) -> (u32, u32) {
    if a < b {
        (a, b)
    } else {
        (b, a)
    }
}

impl SpatialHash {
    /// [`Broadphase::pairs`](crate::spatial::Broadphase::pairs).
    pub(super) fn all_pairs(&mut self, out: &mut Vec<(Handle, Handle)>) {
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
}
