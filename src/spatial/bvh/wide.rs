//! A 4-wide traversal form of a binary node array (Wald et al. 2008's BVH4 "collapse").
//!
//! The binary tree stays the canonical structure (built, refitted and validated); this
//! form is derived from it: every wide node holds the boxes of up to four binary nodes
//! side by side (structure of arrays, one 128-byte node on two cache lines), so one
//! SIMD slab test checks four boxes and a ray walks about half as many levels. The
//! collapse always opens the inner child with the largest surface area first. A refit
//! copies the boxes again from the binary nodes each slot came from.

use super::node::BvhNode;
use super::ray::{BoxRay, FAR_SCALE};
use crate::hint::prefetch;
use glam::{BVec4A, Vec3, Vec4};
use std::mem::MaybeUninit;

/// What a slot of a [`WideNode`] holds.
pub(crate) const EMPTY_SLOT: u32 = 0;
pub(crate) const INNER_SLOT: u32 = 1;
pub(crate) const LEAF_SLOT: u32 = 2;

/// Four child boxes in SIMD lanes, with what each child is.
#[repr(C, align(64))]
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct WideNode {
    lo: [Vec4; 3],
    hi: [Vec4; 3],
    /// Inner slot: index of the wide node; leaf slot: the binary leaf's `prims`.
    child: [u32; 4],
    kind: [u32; 4],
}

/// The wide form of one binary node array.
#[derive(Clone, Debug, Default)]
pub(crate) struct Wide {
    nodes: Vec<WideNode>,
    /// For each wide node and slot, the binary node it copies (for refits and checks).
    src: Vec<[u32; 4]>,
}

impl Wide {
    /// Collapse `bin` (depth-first, two children per inner node) into 4-wide nodes.
    pub(crate) fn from_binary(bin: &[BvhNode]) -> Self {
        let mut w = Wide::default();
        if bin.is_empty() {
            return w;
        }
        if bin[0].is_leaf() {
            // A one-leaf tree: a wide root with that leaf in slot 0.
            w.push(bin, &[0]);
            return w;
        }
        // Each wide node is created for a binary inner node and filled with up to four
        // of its descendants; inner descendants get wide nodes of their own (pre-order,
        // so parents come before children).
        let mut todo = vec![(0u32, 0usize)]; // (binary inner node, wide node index)
        w.nodes.push(Self::blank());
        w.src.push([u32::MAX; 4]);
        while let Some((b, at)) = todo.pop() {
            let mut slots = [0u32; 4];
            slots[..2].copy_from_slice(&children(bin, b as usize));
            let mut n = 2;
            while n < 4 {
                // Open the inner slot with the largest area.
                let Some(k) = (0..n)
                    .filter(|&k| !bin[slots[k] as usize].is_leaf())
                    .max_by(|&a, &b| {
                        bin[slots[a] as usize]
                            .area()
                            .total_cmp(&bin[slots[b] as usize].area())
                    })
                else {
                    break;
                };
                let [l, r] = children(bin, slots[k] as usize);
                slots[k] = l;
                slots[n] = r;
                n += 1;
            }
            let slots = &mut slots[..n];
            slots.sort_unstable();
            let mut node = Self::blank();
            let mut src = [u32::MAX; 4];
            for (k, &s) in slots.iter().enumerate() {
                let bn = &bin[s as usize];
                src[k] = s;
                if bn.is_leaf() {
                    node.kind[k] = LEAF_SLOT;
                    node.child[k] = bn.prims;
                } else {
                    node.kind[k] = INNER_SLOT;
                    node.child[k] = w.nodes.len() as u32;
                    todo.push((s, w.nodes.len()));
                    w.nodes.push(Self::blank());
                    w.src.push([u32::MAX; 4]);
                }
            }
            w.nodes[at] = node;
            w.src[at] = src;
        }
        w.refit(bin);
        w
    }

    fn blank() -> WideNode {
        WideNode {
            lo: [Vec4::INFINITY; 3],
            hi: [Vec4::NEG_INFINITY; 3],
            child: [0; 4],
            kind: [EMPTY_SLOT; 4],
        }
    }

    fn push(&mut self, bin: &[BvhNode], slots: &[u32]) {
        let mut node = Self::blank();
        let mut src = [u32::MAX; 4];
        for (k, &s) in slots.iter().enumerate() {
            node.kind[k] = LEAF_SLOT;
            node.child[k] = bin[s as usize].prims;
            src[k] = s;
        }
        self.nodes.push(node);
        self.src.push(src);
        self.refit(bin);
    }

    /// Copy every slot's box from its binary node again (after a binary refit).
    pub(crate) fn refit(&mut self, bin: &[BvhNode]) {
        for (node, src) in self.nodes.iter_mut().zip(&self.src) {
            for (k, &s) in src.iter().enumerate() {
                if s == u32::MAX {
                    continue;
                }
                let n = &bin[s as usize];
                for a in 0..3 {
                    node.lo[a][k] = n.min[a];
                    node.hi[a][k] = n.max[a];
                }
            }
        }
    }

    /// Bytes of the wide nodes and their source table.
    pub(crate) fn memory_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<WideNode>() + self.src.len() * 16
    }

    /// Check that the wide form is the binary tree regrouped: every binary leaf is
    /// reached exactly once, every slot's box equals its binary node's box, and every
    /// wide node's slots lie inside the binary subtree of the node that created it.
    pub(crate) fn validate(&self, bin: &[BvhNode]) -> Result<(), String> {
        validate_collapse(
            bin,
            self.nodes.len(),
            |i| (self.nodes[i].kind, self.nodes[i].child, self.src[i]),
            |i, k, n| {
                let node = &self.nodes[i];
                for a in 0..3 {
                    if node.lo[a][k] != n.min[a] || node.hi[a][k] != n.max[a] {
                        return Err(format!("wide node {i} slot {k}: box differs"));
                    }
                }
                if node.kind[k] == LEAF_SLOT && node.child[k] != n.prims {
                    return Err(format!("wide node {i} slot {k}: not its binary leaf"));
                }
                Ok(())
            },
        )
    }

    /// Near-first walk (see [`walk_lanes`]).
    #[inline]
    pub(crate) fn walk(
        &self,
        br: &BoxRay,
        t_min: f32,
        t_max: &mut f32,
        leaf: &mut impl FnMut(u32, &mut f32) -> bool,
        fetch_leaf: impl Fn(u32),
    ) -> bool {
        walk_lanes(
            &self.nodes,
            &WideRay::new(br),
            t_min,
            t_max,
            leaf,
            fetch_leaf,
        )
    }

    /// The wide nodes and, per node and slot, the binary node it copies.
    pub(crate) fn parts(&self) -> (&[WideNode], &[[u32; 4]]) {
        (&self.nodes, &self.src)
    }
}

/// A node with four child slots tested at once (a [`WideNode`], or a layout derived
/// from one).
pub(crate) trait Lanes {
    /// Per-ray constants of the four-box test.
    type Ray;
    /// Bitmask of the slots the ray enters within `[t_min, t_max]`, and where.
    fn enter(&self, ray: &Self::Ray, t_min: f32, t_max: f32) -> (u32, [f32; 4]);
    /// Slot `k`'s kind (`INNER_SLOT` or `LEAF_SLOT` for entered slots) and child: the
    /// node index of an inner slot, the leaf code handed to `leaf` for a leaf slot.
    fn child(&self, k: usize) -> (u32, u32);
}

impl Lanes for WideNode {
    type Ray = WideRay;
    #[inline(always)]
    fn enter(&self, ray: &WideRay, t_min: f32, t_max: f32) -> (u32, [f32; 4]) {
        let (mask, near) = ray.enter4(self, t_min, t_max);
        (mask.bitmask(), near.to_array())
    }
    #[inline(always)]
    fn child(&self, k: usize) -> (u32, u32) {
        (self.kind[k], self.child[k])
    }
}

/// Near-first walk of a wide node array from node 0: at every node the up to four
/// children the ray enters are visited in order of entry distance; a child entered
/// beyond the current `t_max` is dropped. `leaf(code, t_max)` gets a leaf slot's code,
/// may shrink `t_max` and returns true to stop (then the walk returns true);
/// `fetch_leaf(code)` is called when a leaf is first entered, to prefetch its data.
#[inline(always)]
pub(crate) fn walk_lanes<N: Lanes>(
    nodes: &[N],
    ray: &N::Ray,
    t_min: f32,
    t_max: &mut f32,
    leaf: &mut impl FnMut(u32, &mut f32) -> bool,
    fetch_leaf: impl Fn(u32),
) -> bool {
    if nodes.is_empty() {
        return false;
    }
    // Deferred entries: (child, kind, entry t), near entries on top. A tree deeper
    // than the fixed stack spills its oldest entries to the heap (never for the
    // terrain). The nearest entered child is visited next without a stack round trip.
    // Uninitialised: entries below `sp` are always written before they are read (a
    // zeroed 384-byte array cost more per chunk walk than the rest of its setup).
    let mut stack = [MaybeUninit::<(u32, u32, f32)>::uninit(); 32];
    let mut spill: Vec<(u32, u32, f32)> = Vec::new();
    let mut sp = 0usize;
    let mut next = Some((0u32, INNER_SLOT));
    loop {
        let (c, kind) = match next.take() {
            Some(e) => e,
            None => {
                let (c, kind, t_enter) = if sp > 0 {
                    sp -= 1;
                    // SAFETY: every entry below `sp` was written by a push.
                    unsafe { stack[sp].assume_init() }
                } else if let Some(e) = spill.pop() {
                    e
                } else {
                    break;
                };
                if t_enter > *t_max * FAR_SCALE {
                    continue;
                }
                (c, kind)
            }
        };
        if kind == LEAF_SLOT {
            if leaf(c, t_max) {
                return true;
            }
            continue;
        }
        let node = &nodes[c as usize];
        let (mut bits, near) = node.enter(ray, t_min, *t_max);
        if bits == 0 {
            continue;
        }
        if bits & (bits - 1) == 0 {
            // One child entered: go straight on.
            let (kind, child) = node.child(bits.trailing_zeros() as usize);
            if kind == LEAF_SLOT {
                fetch_leaf(child);
            }
            next = Some((child, kind));
            continue;
        }
        // Several: collect them, visit the nearest next, defer the others far to near.
        let mut hits = [(0u32, 0u32, 0f32); 4];
        let mut n = 0;
        while bits != 0 {
            let k = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let (kind, child) = node.child(k);
            if kind == INNER_SLOT {
                let p = nodes.as_ptr().wrapping_add(child as usize) as *const u8;
                for line in (0..std::mem::size_of::<N>()).step_by(64) {
                    prefetch(p.wrapping_add(line));
                }
            } else {
                fetch_leaf(child);
            }
            hits[n] = (child, kind, near[k]);
            n += 1;
        }
        let hits = &mut hits[..n];
        // Insertion sort, descending by entry t (n ≤ 4): the nearest ends up last.
        for a in 1..hits.len() {
            let mut b = a;
            while b > 0 && hits[b - 1].2 < hits[b].2 {
                hits.swap(b - 1, b);
                b -= 1;
            }
        }
        if sp + 4 > stack.len() {
            // SAFETY: as above, the entries below `sp` were written.
            spill.extend(stack[..sp].iter().map(|e| unsafe { e.assume_init() }));
            sp = 0;
        }
        let (nearest, rest) = hits.split_last().expect("two or more entries");
        // One entry at a time: a variable-length slice copy would call memcpy.
        for &e in rest {
            stack[sp] = MaybeUninit::new(e);
            sp += 1;
        }
        next = Some((nearest.0, nearest.1));
    }
    false
}

/// Check a collapse of the binary tree `bin` into `count` wide nodes, given per node
/// its slots' kinds, children and binary sources: every binary leaf is reached exactly
/// once, every wide node exactly once from node 0, children come after parents, and a
/// child's slots lie inside the binary subtree of the slot that points at it.
/// `check_slot(node, slot, binary node)` checks a used slot's own data.
pub(crate) fn validate_collapse(
    bin: &[BvhNode],
    count: usize,
    slots: impl Fn(usize) -> ([u32; 4], [u32; 4], [u32; 4]),
    check_slot: impl Fn(usize, usize, &BvhNode) -> Result<(), String>,
) -> Result<(), String> {
    if bin.is_empty() {
        return if count == 0 {
            Ok(())
        } else {
            Err("wide nodes without a binary tree".into())
        };
    }
    let mut seen = vec![false; bin.len()];
    let mut stack = vec![0u32];
    let mut reached = vec![false; count];
    while let Some(i) = stack.pop() {
        let i = i as usize;
        if std::mem::replace(&mut reached[i], true) {
            return Err(format!("wide node {i} reached twice"));
        }
        let (kinds, childs, src) = slots(i);
        for (k, &s) in src.iter().enumerate() {
            match kinds[k] {
                EMPTY_SLOT => continue,
                INNER_SLOT | LEAF_SLOT => {}
                other => return Err(format!("wide node {i}: slot kind {other}")),
            }
            let s = s as usize;
            let Some(n) = bin.get(s) else {
                return Err(format!("wide node {i}: slot {k} source {s} out of range"));
            };
            check_slot(i, k, n)?;
            if kinds[k] == LEAF_SLOT {
                if !n.is_leaf() {
                    return Err(format!("wide node {i} slot {k}: {s} is not a leaf"));
                }
                if std::mem::replace(&mut seen[s], true) {
                    return Err(format!("binary leaf {s} in two wide slots"));
                }
            } else {
                if n.is_leaf() {
                    return Err(format!("wide node {i} slot {k}: {s} is a leaf"));
                }
                let c = childs[k] as usize;
                if c >= count || c <= i {
                    return Err(format!("wide node {i} slot {k}: child {c} out of order"));
                }
                // The child's slots must be descendants of `s`.
                let end = n.skip;
                if slots(c)
                    .2
                    .iter()
                    .any(|&d| d != u32::MAX && (d <= s as u32 || d >= end))
                {
                    return Err(format!("wide node {c}: slot outside binary node {s}"));
                }
                stack.push(c as u32);
            }
        }
    }
    if let Some(i) = reached.iter().position(|r| !r) {
        return Err(format!("wide node {i} unreachable"));
    }
    if let Some(s) = (0..bin.len()).find(|&s| bin[s].is_leaf() && !seen[s]) {
        return Err(format!("binary leaf {s} not in the wide form"));
    }
    Ok(())
}

/// The two binary children of inner node `i`.
fn children(bin: &[BvhNode], i: usize) -> [u32; 2] {
    let l = i + 1;
    [l as u32, bin[l].skip]
}

/// Per-ray constants of the 4-wide slab test, splatted across lanes (one test for both
/// 4-wide node layouts: [`WideNode`] and the height-grid nodes).
pub(crate) struct WideRay {
    org: [Vec4; 3],
    inv: [Vec4; 3],
    zero: [bool; 3],
    /// Any zero lane: one per-ray branch picks the slab test with the zero lanes'
    /// origin test; the common case runs three slabs with no branch.
    any_zero: bool,
}

impl WideRay {
    pub(crate) fn new(br: &BoxRay) -> Self {
        let (o, inv, zero) = br.parts();
        Self::from_parts(o, inv, [zero.x, zero.y, zero.z])
    }

    /// From an origin, the reciprocal direction and its zero lanes (where `inv` is
    /// unused), in whatever units the boxes are.
    #[inline(always)]
    pub(crate) fn from_parts(o: Vec3, inv: Vec3, zero: [bool; 3]) -> Self {
        Self {
            org: [Vec4::splat(o.x), Vec4::splat(o.y), Vec4::splat(o.z)],
            inv: [Vec4::splat(inv.x), Vec4::splat(inv.y), Vec4::splat(inv.z)],
            zero,
            any_zero: zero.contains(&true),
        }
    }

    /// Which of the four boxes `lo`/`hi` (per axis, four lanes) the ray enters within
    /// `[t_min, t_max]`, and where: the conservative test of [`BoxRay::enter`], four
    /// boxes at once. Boxes with `lo = +∞` and `hi = −∞` never pass.
    #[inline(always)]
    pub(crate) fn slabs(
        &self,
        lo: &[Vec4; 3],
        hi: &[Vec4; 3],
        t_min: f32,
        t_max: f32,
    ) -> (BVec4A, Vec4) {
        let mut near = Vec4::splat(t_min);
        let mut far = Vec4::splat(t_max);
        let mut inside = BVec4A::splat(true);
        if self.any_zero {
            for a in 0..3 {
                if self.zero[a] {
                    // Parallel to this slab: inside it for all t or never.
                    inside &= self.org[a].cmpge(lo[a]) & self.org[a].cmple(hi[a]);
                } else {
                    let t1 = (lo[a] - self.org[a]) * self.inv[a];
                    let t2 = (hi[a] - self.org[a]) * self.inv[a];
                    near = near.max(t1.min(t2));
                    far = far.min(t1.max(t2));
                }
            }
        } else {
            for a in 0..3 {
                let t1 = (lo[a] - self.org[a]) * self.inv[a];
                let t2 = (hi[a] - self.org[a]) * self.inv[a];
                near = near.max(t1.min(t2));
                far = far.min(t1.max(t2));
            }
        }
        (near.cmple(far * FAR_SCALE) & inside, near)
    }

    /// [`WideRay::slabs`] on a [`WideNode`]; empty slots (inverted boxes) never pass.
    #[inline(always)]
    fn enter4(&self, n: &WideNode, t_min: f32, t_max: f32) -> (BVec4A, Vec4) {
        let (mask, near) = self.slabs(&n.lo, &n.hi, t_min, t_max);
        // Empty slots: lo = +inf, hi = -inf; with a zero lane `inside` is false, and
        // otherwise t1, t2 are ±inf with near = +inf or far = -inf.
        (mask & n.lo[0].cmple(n.hi[0]), near)
    }
}
