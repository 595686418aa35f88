//! The linear BVH builder (LBVH, Karras 2012): primitives sorted along a Morton curve,
//! the hierarchy read off the sorted codes, boxes fitted bottom-up. It emits the same
//! depth-first [`BvhNode`] array as the binned-SAH builder, so every traversal, refit
//! and check of the binary BVH works on it unchanged.
//!
//! 1. **Codes.** Each primitive's box centre, normalised in the cube around all centres
//!    (one scale for the three axes, so cells are cubes), is quantised to 10 bits per axis and interleaved into a 30-bit Morton code. The key
//!    is `code << 32 | index`: equal codes are told apart by the primitive's index, as
//!    Karras' augmented codes are, so every key is unique.
//! 2. **Sort.** A least-significant-digit radix sort of the keys on the code bits, three
//!    passes of 10 bits (the input is in index order and the sort is stable, so the
//!    keys come out sorted as whole 64-bit numbers).
//! 3. **Hierarchy.** Karras' hierarchy: every node covers a range of sorted keys and is
//!    split where the highest bit that differs between its first and last key changes
//!    (`δ` in the paper: the longest common prefix). Karras finds each internal node's
//!    range and split independently, for a GPU thread per node; on a CPU core the
//!    ranges are known top-down (the root is everything, a split gives the children's
//!    ranges), so only the split is searched, by the same binary search over the common
//!    prefix, and the nodes come out depth-first with skip indices. A range of at most
//!    `max_leaf` primitives becomes one leaf (Karras' leaves hold one).
//! 4. **Boxes.** Fitted bottom-up over the depth-first array (the refit every binary
//!    BVH here shares), by the caller, from the primitives gathered in leaf order, so
//!    the fit reads them sequentially.
//!
//! Cost: O(n) for codes, sort and boxes, O(n/max_leaf · log n) for the splits; one
//! thread, deterministic. Quality is below binned SAH (the curve ignores box sizes):
//! `terrane bench props` reports the SAH ratio.

use super::node::BvhNode;
#[cfg(doc)]
use super::validate::refit_nodes;
use glam::Vec3;

/// Bits per axis of the Morton code.
const AXIS_BITS: u32 = 10;
/// Bits per radix pass (three passes cover the 30 code bits).
const RADIX_BITS: u32 = 10;

/// Buffers kept between builds, so a per-frame rebuild allocates nothing once warm.
#[derive(Clone, Debug, Default)]
pub(crate) struct LbvhScratch {
    keys: Vec<u64>,
    tmp: Vec<u64>,
    stack: Vec<(u32, u32)>,
}

impl LbvhScratch {
    pub(crate) fn memory_bytes(&self) -> usize {
        (self.keys.capacity() + self.tmp.capacity()) * 8 + self.stack.capacity() * 8
    }
}

/// Spread the low 10 bits of `v` to every third bit.
#[inline]
fn part1by2(v: u32) -> u32 {
    let mut x = v & 0x3ff;
    x = (x | (x << 16)) & 0x0300_00ff;
    x = (x | (x << 8)) & 0x0300_f00f;
    x = (x | (x << 4)) & 0x030c_30c3;
    x = (x | (x << 2)) & 0x0924_9249;
    x
}

/// The 30-bit Morton code of `p` quantised in `[lo, lo + 1/scale]` (x in the lowest bit
/// of each triple).
#[inline]
fn morton(p: Vec3, lo: Vec3, scale: Vec3) -> u32 {
    let max = ((1u32 << AXIS_BITS) - 1) as f32;
    let q = ((p - lo) * scale).clamp(Vec3::ZERO, Vec3::splat(max));
    part1by2(q.x as u32) | (part1by2(q.y as u32) << 1) | (part1by2(q.z as u32) << 2)
}

/// Build the hierarchy of a depth-first node array over `n` primitives, `bound(i)`
/// giving primitive `i`'s box (finite, fewer than 2²⁴: checked by the caller), with
/// leaves of at most `max_leaf` (1..=255) primitives. Writes the nodes (boxes not yet
/// fitted: the caller fits them, step 4, with [`refit_nodes`] over the primitives in
/// leaf order, which it usually gathers anyway) and the leaf order of the primitives
/// (slot → input index) into `nodes` and `order`, reusing their allocations and
/// `scratch`'s.
pub(crate) fn build_lbvh(
    n: usize,
    bound: impl Fn(usize) -> (Vec3, Vec3),
    max_leaf: u32,
    scratch: &mut LbvhScratch,
    nodes: &mut Vec<BvhNode>,
    order: &mut Vec<u32>,
) {
    nodes.clear();
    order.clear();
    if n == 0 {
        return;
    }
    // 1. Codes.
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for i in 0..n {
        let (a, b) = bound(i);
        let c = (a + b) * 0.5;
        lo = lo.min(c);
        hi = hi.max(c);
    }
    // One scale on all three axes (the centres' cube, not their box), so the curve's
    // cells are cubes: a flat spread (props on a terrain, thin in y) is split across
    // x and z first instead of spending a third of the levels on its thin axis.
    let extent = (hi - lo).max_element();
    let cells = (1u32 << AXIS_BITS) as f32;
    let scale = Vec3::splat(if extent > 0.0 { cells / extent } else { 0.0 });
    let keys = &mut scratch.keys;
    keys.clear();
    keys.extend((0..n).map(|i| {
        let (a, b) = bound(i);
        ((morton((a + b) * 0.5, lo, scale) as u64) << 32) | i as u64
    }));
    // 2. Sort.
    radix_sort_codes(keys, &mut scratch.tmp);
    order.extend(keys.iter().map(|k| *k as u32));
    // 3. Hierarchy, depth-first: pop a range, emit its node, push right then left.
    let stack = &mut scratch.stack;
    stack.clear();
    stack.push((0, n as u32 - 1));
    nodes.reserve(2 * n.div_ceil(max_leaf as usize));
    while let Some((first, last)) = stack.pop() {
        let count = last - first + 1;
        if count <= max_leaf {
            nodes.push(BvhNode {
                min: [0.0; 3],
                skip: 0,
                max: [0.0; 3],
                prims: (count << 24) | first,
            });
            continue;
        }
        nodes.push(BvhNode {
            min: [0.0; 3],
            skip: 0,
            max: [0.0; 3],
            prims: 0,
        });
        let split = find_split(keys, first, last);
        stack.push((split + 1, last));
        stack.push((first, split));
    }
    // Skip indices from subtree sizes (children after parents: walk backwards).
    let mut size = std::mem::take(&mut scratch.tmp);
    size.clear();
    size.resize(nodes.len(), 0);
    for i in (0..nodes.len()).rev() {
        size[i] = if nodes[i].is_leaf() {
            1
        } else {
            let l = i + 1;
            let r = l + size[l] as usize;
            1 + size[l] + size[r]
        };
        nodes[i].skip = (i as u64 + size[i]) as u32;
    }
    scratch.tmp = size;
}

/// Sort `keys` (`code << 32 | index`, codes of 30 bits) by code, stably, with three
/// 10-bit counting passes (one histogram pass for all three digits). `tmp` is scratch.
fn radix_sort_codes(keys: &mut Vec<u64>, tmp: &mut Vec<u64>) {
    const BUCKETS: usize = 1 << RADIX_BITS;
    const PASSES: usize = (3 * AXIS_BITS).div_ceil(RADIX_BITS) as usize;
    let mut hist = vec![[0u32; BUCKETS]; PASSES];
    for k in keys.iter() {
        let code = (*k >> 32) as u32;
        for (p, h) in hist.iter_mut().enumerate() {
            h[((code >> (p as u32 * RADIX_BITS)) as usize) & (BUCKETS - 1)] += 1;
        }
    }
    tmp.clear();
    tmp.resize(keys.len(), 0);
    for (p, h) in hist.iter_mut().enumerate() {
        // A digit every key shares leaves the order as it is.
        if h.iter().any(|&c| c as usize == keys.len()) {
            continue;
        }
        let mut sum = 0u32;
        for c in h.iter_mut() {
            let v = *c;
            *c = sum;
            sum += v;
        }
        let shift = 32 + p as u32 * RADIX_BITS;
        for k in keys.iter() {
            let d = ((*k >> shift) as usize) & (BUCKETS - 1);
            tmp[h[d] as usize] = *k;
            h[d] += 1;
        }
        std::mem::swap(keys, tmp);
    }
}

/// The last index of the left half of the sorted range `first..=last` (first < last):
/// the last key that shares more leading bits with `keys[first]` than `keys[last]`
/// does. Keys are unique, so the split always leaves both halves non-empty.
#[inline]
fn find_split(keys: &[u64], first: u32, last: u32) -> u32 {
    let kf = keys[first as usize];
    let common = (kf ^ keys[last as usize]).leading_zeros();
    let mut split = first;
    let mut step = last - first;
    // Branch-free steps: which way a step goes is a coin flip for the predictor.
    loop {
        step = step.div_ceil(2);
        let next = (split + step).min(last);
        let take = (next < last) & ((kf ^ keys[next as usize]).leading_zeros() > common);
        split += step * take as u32;
        if step <= 1 {
            return split;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn part1by2_interleaves() {
        assert_eq!(part1by2(0b1), 0b1);
        assert_eq!(part1by2(0b11), 0b1001);
        assert_eq!(part1by2(0x3ff), 0x0924_9249);
        let lo = Vec3::ZERO;
        let s = Vec3::ONE;
        assert_eq!(morton(Vec3::new(1.0, 0.0, 0.0), lo, s), 0b001);
        assert_eq!(morton(Vec3::new(0.0, 1.0, 0.0), lo, s), 0b010);
        assert_eq!(morton(Vec3::new(0.0, 0.0, 1.0), lo, s), 0b100);
        // Clamped at both ends.
        assert_eq!(morton(Vec3::splat(5000.0), lo, s), (1 << 30) - 1);
        assert_eq!(morton(Vec3::splat(-1.0), lo, s), 0);
    }

    #[test]
    fn radix_sort_equals_sort() {
        let mut rng = crate::rng::SplitMix64::new(7);
        for n in [0usize, 1, 2, 100, 5000] {
            let mut keys: Vec<u64> = (0..n)
                .map(|i| ((rng.next_u64() >> 34) << 32) | i as u64)
                .collect();
            // Some equal codes.
            for i in (1..n).step_by(3) {
                keys[i] = (keys[i - 1] & !0xffff_ffff) | i as u64;
            }
            let mut want = keys.clone();
            want.sort_unstable();
            let mut tmp = Vec::new();
            radix_sort_codes(&mut keys, &mut tmp);
            assert_eq!(keys, want, "n = {n}");
        }
    }

    #[test]
    fn split_is_the_highest_differing_bit() {
        let mut rng = crate::rng::SplitMix64::new(3);
        let mut keys: Vec<u64> = (0..300)
            .map(|i| ((rng.next_u64() & 0xff) << 32) | i)
            .collect();
        keys.sort_unstable();
        for first in (0..299u32).step_by(7) {
            for last in (first + 1..300).step_by(11) {
                let s = find_split(&keys, first, last);
                let bit = 63 - (keys[first as usize] ^ keys[last as usize]).leading_zeros();
                // Brute force: the last key whose `bit` equals the first key's.
                let want = (first..=last)
                    .rev()
                    .find(|&k| (keys[k as usize] >> bit) & 1 == (keys[first as usize] >> bit) & 1)
                    .unwrap();
                assert_eq!(s, want, "{first}..={last}");
            }
        }
    }
}
