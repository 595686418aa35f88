//! A loose quadtree (Ulrich 2000): every object sits in exactly one node, the deepest
//! whose *loose* bounds (the node's square scaled by the loose factor) contain it; a
//! node is chosen by the object's size and centre, so objects of any size mix without
//! being split across nodes. Best for mixed sizes.
//!
//! The root grows (doubles towards the object) when something lands outside it, so
//! there is no fixed world; nodes deeper than needed are never made, and empty nodes are
//! freed. All pairs come from one dual traversal of the tree (a node's own objects,
//! its objects against each child subtree, and sibling subtrees against each other,
//! pruned wherever loose bounds do not meet), so each pair is found exactly once.

use super::broadphase::{
    nearest_start, set_nearest, sort_hits, Broadphase, BroadphaseError, BroadphaseStats, Handle,
    RayHit2,
};
use super::slots::Slots;
use crate::math::{Aabb2, Ray2};
use glam::Vec2;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

const NONE: u32 = u32::MAX;
/// The root stops growing at this half-size; anything beyond stays in the root.
const MAX_HALF: f32 = 8.5e37;

/// Loose quadtree knobs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuadtreeParams {
    /// Loose factor `k` in `(1, 4]` (default 2): a node's loose bounds are its square
    /// scaled by `k` about its centre, and an object of half-extent `e` fits a node of
    /// half-size `h` when `e <= (k − 1)·h`.
    pub loose: f32,
    /// Smallest node half-size, world units (default 0.5); tiny and zero-size objects
    /// stop there.
    pub min_half: f32,
    /// Initial root square (default centre 0, half-size 512); it grows as needed.
    pub root_center: Vec2,
    /// Initial root half-size.
    pub root_half: f32,
}

impl Default for QuadtreeParams {
    fn default() -> Self {
        Self {
            loose: 2.0,
            min_half: 0.5,
            root_center: Vec2::ZERO,
            root_half: 512.0,
        }
    }
}

#[derive(Clone, Debug)]
struct Node {
    center: Vec2,
    half: f32,
    depth: u32,
    parent: u32,
    children: [u32; 4],
    objs: Vec<u32>,
    /// Objects in this node's subtree.
    count: u32,
    live: bool,
}

#[derive(Clone, Debug)]
struct QObj {
    aabb: Aabb2,
    node: u32,
    pos: u32,
}

/// A loose quadtree broadphase (see the module docs).
#[derive(Clone, Debug)]
pub struct LooseQuadtree {
    params: QuadtreeParams,
    objs: Slots<QObj>,
    nodes: Vec<Node>,
    free_nodes: Vec<u32>,
    root: u32,
    last_pairs: u32,
}

/// Quadrant of `p` about `c`: bit 0 = +x half, bit 1 = +y half.
#[inline(always)]
fn quadrant(c: Vec2, p: Vec2) -> usize {
    (p.x >= c.x) as usize | (((p.y >= c.y) as usize) << 1)
}

impl LooseQuadtree {
    /// An empty tree; errors for a loose factor outside `(1, 4]` or a non-finite or
    /// non-positive size.
    pub fn new(params: QuadtreeParams) -> Result<Self, BroadphaseError> {
        if !(params.loose > 1.0 && params.loose <= 4.0) {
            return Err(BroadphaseError::Params("loose factor must be in (1, 4]"));
        }
        if !(params.min_half.is_finite() && params.min_half > 0.0) {
            return Err(BroadphaseError::Params("min_half must be finite and > 0"));
        }
        if !(params.root_half.is_finite()
            && params.root_half >= params.min_half
            && params.root_half <= MAX_HALF
            && params.root_center.is_finite())
        {
            return Err(BroadphaseError::Params(
                "root square must be finite, >= min_half",
            ));
        }
        let mut t = Self {
            params,
            objs: Slots::default(),
            nodes: Vec::new(),
            free_nodes: Vec::new(),
            root: 0,
            last_pairs: 0,
        };
        t.root = t.alloc(params.root_center, params.root_half, 0, NONE);
        Ok(t)
    }

    fn alloc(&mut self, center: Vec2, half: f32, depth: u32, parent: u32) -> u32 {
        let n = Node {
            center,
            half,
            depth,
            parent,
            children: [NONE; 4],
            objs: Vec::new(),
            count: 0,
            live: true,
        };
        if let Some(i) = self.free_nodes.pop() {
            self.nodes[i as usize] = n;
            i
        } else {
            self.nodes.push(n);
            self.nodes.len() as u32 - 1
        }
    }

    /// Loose bounds of node `n`.
    fn loose(&self, n: &Node) -> Aabb2 {
        Aabb2::from_center(n.center, Vec2::splat(n.half * self.params.loose))
    }

    fn in_cell(n: &Node, p: Vec2) -> bool {
        (p - n.center).abs().max_element() <= n.half
    }

    /// Whether an object of half-extent `e` fits a node of half-size `h`.
    fn fits(&self, e: f32, h: f32) -> bool {
        e <= (self.params.loose - 1.0) * h
    }

    /// Grow the root until it holds centre `c` with half-extent `e` (or stops growing).
    fn grow_for(&mut self, c: Vec2, e: f32) {
        loop {
            let r = &self.nodes[self.root as usize];
            if (Self::in_cell(r, c) && self.fits(e, r.half)) || r.half * 2.0 > MAX_HALF {
                return;
            }
            // New root twice the size, with the old root as the quadrant towards `c`
            // away from it.
            let (oc, oh) = (r.center, r.half);
            let dir = Vec2::new(
                if c.x >= oc.x { 1.0 } else { -1.0 },
                if c.y >= oc.y { 1.0 } else { -1.0 },
            );
            let nc = oc + dir * oh;
            let old = self.root;
            let count = r.count;
            let nr = self.alloc(nc, oh * 2.0, 0, NONE);
            self.root = nr;
            if count == 0 {
                // Nothing below: no empty subtree is kept.
                self.free_subtree(old);
                continue;
            }
            self.nodes[nr as usize].count = count;
            self.nodes[nr as usize].children[quadrant(nc, oc)] = old;
            self.nodes[old as usize].parent = nr;
            // Depths below shift by one.
            let mut stack = vec![old];
            while let Some(i) = stack.pop() {
                self.nodes[i as usize].depth += 1;
                stack.extend(
                    self.nodes[i as usize]
                        .children
                        .iter()
                        .copied()
                        .filter(|&c| c != NONE),
                );
            }
        }
    }

    /// Centre of child `q` of node `n`.
    fn child_center(n: &Node, q: usize) -> Vec2 {
        let ch = n.half * 0.5;
        n.center
            + Vec2::new(
                if q & 1 != 0 { ch } else { -ch },
                if q & 2 != 0 { ch } else { -ch },
            )
    }

    /// The child of `n` an object (centre `c`, half-extent `e`) should descend into:
    /// when it fits the child's size and the child's cell holds `c` (checked on the
    /// child's own rounded centre, so descent and [`Self::must_move`] always agree).
    fn wants_child(&self, n: &Node, c: Vec2, e: f32) -> Option<usize> {
        let ch = n.half * 0.5;
        if !(ch >= self.params.min_half && self.fits(e, ch)) {
            return None;
        }
        let q = quadrant(n.center, c);
        let cc = Self::child_center(n, q);
        ((c - cc).abs().max_element() <= ch).then_some(q)
    }

    /// The node an object with box `b` belongs in (made if needed).
    fn target(&mut self, b: &Aabb2) -> u32 {
        let (c, e) = (b.center(), b.half_extents().max_element());
        self.grow_for(c, e);
        let mut n = self.root;
        loop {
            let Some(q) = self.wants_child(&self.nodes[n as usize], c, e) else {
                return n;
            };
            let mut child = self.nodes[n as usize].children[q];
            if child == NONE {
                let nd = &self.nodes[n as usize];
                let (cc, ch, depth) = (Self::child_center(nd, q), nd.half * 0.5, nd.depth + 1);
                child = self.alloc(cc, ch, depth, n);
                self.nodes[n as usize].children[q] = child;
            }
            n = child;
        }
    }

    /// Whether object box `b` must leave node `n` (its centre left the cell, it no
    /// longer fits, or it would now descend into a child).
    fn must_move(&self, n: u32, b: &Aabb2) -> bool {
        let nd = &self.nodes[n as usize];
        let (c, e) = (b.center(), b.half_extents().max_element());
        if self.wants_child(nd, c, e).is_some() {
            return true;
        }
        let at_root_limit = n == self.root && nd.half * 2.0 > MAX_HALF;
        !at_root_limit && (!Self::in_cell(nd, c) || !self.fits(e, nd.half))
    }

    fn link(&mut self, id: u32, n: u32) {
        let pos = self.nodes[n as usize].objs.len() as u32;
        self.nodes[n as usize].objs.push(id);
        let o = self.objs.items[id as usize].value.as_mut().expect("live");
        o.node = n;
        o.pos = pos;
        let mut a = n;
        while a != NONE {
            self.nodes[a as usize].count += 1;
            a = self.nodes[a as usize].parent;
        }
    }

    fn unlink(&mut self, id: u32) {
        let (n, pos) = {
            let o = self.objs.items[id as usize].value.as_ref().expect("live");
            (o.node, o.pos)
        };
        let objs = &mut self.nodes[n as usize].objs;
        objs.swap_remove(pos as usize);
        if let Some(&m) = objs.get(pos as usize) {
            self.objs.items[m as usize]
                .value
                .as_mut()
                .expect("live")
                .pos = pos;
        }
        let mut a = n;
        while a != NONE {
            self.nodes[a as usize].count -= 1;
            let p = self.nodes[a as usize].parent;
            if self.nodes[a as usize].count == 0 && a != self.root {
                // Free the emptied subtree root (its children are empty and freed).
                self.free_subtree(a);
                let q = self.nodes[p as usize]
                    .children
                    .iter()
                    .position(|&c| c == a)
                    .expect("child");
                self.nodes[p as usize].children[q] = NONE;
            }
            a = p;
        }
    }

    fn free_subtree(&mut self, n: u32) {
        let mut stack = vec![n];
        while let Some(i) = stack.pop() {
            let nd = &mut self.nodes[i as usize];
            if !nd.live {
                continue;
            }
            nd.live = false;
            nd.objs = Vec::new();
            stack.extend(nd.children.iter().copied().filter(|&c| c != NONE));
            self.free_nodes.push(i);
        }
    }

    /// Visit every node whose loose bounds pass `hit` and whose subtree is not empty,
    /// depth first (children in quadrant order).
    fn walk(&self, hit: impl FnMut(&Aabb2, &Node) -> bool, mut visit: impl FnMut(&Node)) {
        let mut stack = Vec::new();
        self.walk_with(&mut stack, hit, |_, n| visit(n));
    }

    /// [`Self::walk`] with a caller's stack; `visit` also gets the node index.
    fn walk_with(
        &self,
        stack: &mut Vec<u32>,
        mut hit: impl FnMut(&Aabb2, &Node) -> bool,
        mut visit: impl FnMut(u32, &Node),
    ) {
        stack.clear();
        stack.push(self.root);
        while let Some(i) = stack.pop() {
            let n = &self.nodes[i as usize];
            if n.count == 0 || !hit(&self.loose(n), n) {
                continue;
            }
            visit(i, n);
            for &c in n.children.iter().rev() {
                if c != NONE {
                    stack.push(c);
                }
            }
        }
    }

    fn live(&self, id: u32) -> &QObj {
        self.objs.items[id as usize].value.as_ref().expect("live")
    }

    /// Loose bounds of the root, widened to everything stored there (objects beyond the
    /// largest root).
    fn root_reach(&self, n: &Node) -> Aabb2 {
        let mut b = self.loose(n);
        if n.parent == NONE {
            for &id in &n.objs {
                b = b.union(&self.live(id).aabb);
            }
        }
        b
    }
}

/// All-pairs by a dual traversal of the tree (every pair once, pruned by loose bounds:
/// a subtree's objects all lie inside its root's loose bounds).
impl LooseQuadtree {
    fn children_of(&self, n: u32) -> impl Iterator<Item = u32> + '_ {
        self.nodes[n as usize]
            .children
            .iter()
            .copied()
            .filter(move |&c| c != NONE && self.nodes[c as usize].count > 0)
    }

    fn union_of(&self, objs: &[u32]) -> Option<Aabb2> {
        objs.iter()
            .map(|&a| self.live(a).aabb)
            .reduce(|x, y| x.union(&y))
    }

    fn test_sets(&self, a: &[u32], b: &[u32], raw: &mut Vec<(u32, u32)>) {
        for &x in a {
            let bx = self.live(x).aabb;
            for &y in b {
                if bx.overlaps(&self.live(y).aabb) {
                    raw.push((x, y));
                }
            }
        }
    }

    /// Every pair inside the subtree of `n`.
    fn join(&self, n: u32, raw: &mut Vec<(u32, u32)>) {
        let objs = &self.nodes[n as usize].objs;
        for (i, &x) in objs.iter().enumerate() {
            let bx = self.live(x).aabb;
            for &y in &objs[i + 1..] {
                if bx.overlaps(&self.live(y).aabb) {
                    raw.push((x, y));
                }
            }
        }
        let kids: Vec<u32> = self.children_of(n).collect();
        if let Some(u) = self.union_of(objs) {
            for &c in &kids {
                self.objs_vs_subtree(objs, &u, c, raw);
            }
        }
        for (i, &c) in kids.iter().enumerate() {
            self.join(c, raw);
            for &d in &kids[i + 1..] {
                self.cross(c, d, raw);
            }
        }
    }

    /// Every pair between `objs` (boxes within `u`) and the subtree of `m`.
    fn objs_vs_subtree(&self, objs: &[u32], u: &Aabb2, m: u32, raw: &mut Vec<(u32, u32)>) {
        let mn = &self.nodes[m as usize];
        if !self.loose(mn).overlaps(u) {
            return;
        }
        self.test_sets(objs, &mn.objs, raw);
        for c in self.children_of(m) {
            self.objs_vs_subtree(objs, u, c, raw);
        }
    }

    /// Every pair between the disjoint subtrees of `a` and `b`.
    fn cross(&self, a: u32, b: u32, raw: &mut Vec<(u32, u32)>) {
        let (an, bn) = (&self.nodes[a as usize], &self.nodes[b as usize]);
        if !self.loose(an).overlaps(&self.loose(bn)) {
            return;
        }
        self.test_sets(&an.objs, &bn.objs, raw);
        if let Some(u) = self.union_of(&an.objs) {
            for c in self.children_of(b) {
                self.objs_vs_subtree(&an.objs, &u, c, raw);
            }
        }
        if let Some(u) = self.union_of(&bn.objs) {
            for c in self.children_of(a) {
                self.objs_vs_subtree(&bn.objs, &u, c, raw);
            }
        }
        let (ka, kb): (Vec<u32>, Vec<u32>) =
            (self.children_of(a).collect(), self.children_of(b).collect());
        for &ca in &ka {
            for &cb in &kb {
                self.cross(ca, cb, raw);
            }
        }
    }
}

impl Broadphase for LooseQuadtree {
    fn insert(&mut self, aabb: Aabb2) -> Result<Handle, BroadphaseError> {
        aabb.check()?;
        let h = self
            .objs
            .insert(QObj {
                aabb,
                node: NONE,
                pos: 0,
            })
            .ok_or(BroadphaseError::Full)?;
        let n = self.target(&aabb);
        self.link(h.index, n);
        Ok(h)
    }

    fn update(&mut self, h: Handle, aabb: Aabb2) -> Result<(), BroadphaseError> {
        aabb.check()?;
        let o = self.objs.get_mut(h).ok_or(BroadphaseError::UnknownHandle)?;
        o.aabb = aabb;
        let n = o.node;
        if self.must_move(n, &aabb) {
            self.unlink(h.index);
            let t = self.target(&aabb);
            self.link(h.index, t);
        }
        Ok(())
    }

    fn remove(&mut self, h: Handle) -> Result<(), BroadphaseError> {
        if self.objs.get(h).is_none() {
            return Err(BroadphaseError::UnknownHandle);
        }
        self.unlink(h.index);
        self.objs.remove(h);
        Ok(())
    }

    fn get(&self, h: Handle) -> Option<Aabb2> {
        self.objs.get(h).map(|o| o.aabb)
    }

    fn len(&self) -> usize {
        self.objs.len()
    }

    fn pairs(&mut self, out: &mut Vec<(Handle, Handle)>) {
        out.clear();
        let mut raw = Vec::new();
        self.join(self.root, &mut raw);
        out.extend(raw.iter().map(|&(a, b)| {
            let (x, y) = if a < b { (a, b) } else { (b, a) };
            (self.objs.handle(x), self.objs.handle(y))
        }));
        self.last_pairs = out.len() as u32;
    }

    fn query(&self, region: Aabb2, out: &mut Vec<Handle>) -> Result<(), BroadphaseError> {
        region.check()?;
        out.clear();
        let mut ids = Vec::new();
        let rr = self.root_reach(&self.nodes[self.root as usize]);
        self.walk(
            |loose, n| {
                if n.parent == NONE {
                    rr.overlaps(&region)
                } else {
                    loose.overlaps(&region)
                }
            },
            |n| {
                for &b in &n.objs {
                    if self.live(b).aabb.overlaps(&region) {
                        ids.push(b);
                    }
                }
            },
        );
        ids.sort_unstable();
        out.extend(ids.iter().map(|&i| self.objs.handle(i)));
        Ok(())
    }

    fn raycast(&self, ray: &Ray2, out: &mut Vec<RayHit2>) -> Result<(), BroadphaseError> {
        ray.check()?;
        out.clear();
        let rr = self.root_reach(&self.nodes[self.root as usize]);
        self.walk(
            |loose, n| {
                (if n.parent == NONE { &rr } else { loose })
                    .ray_interval(ray)
                    .is_some()
            },
            |n| {
                for &b in &n.objs {
                    if let Some(t) = self.live(b).aabb.ray_entry(ray) {
                        out.push(RayHit2 {
                            handle: self.objs.handle(b),
                            t,
                        });
                    }
                }
            },
        );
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
        // Best-first over nodes by the distance to their (root: widened) loose bounds.
        #[derive(PartialEq)]
        struct Item(f32, u32);
        impl Eq for Item {}
        impl PartialOrd for Item {
            fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
                Some(self.cmp(o))
            }
        }
        impl Ord for Item {
            fn cmp(&self, o: &Self) -> Ordering {
                o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
            }
        }
        let mut heap = BinaryHeap::new();
        let root = &self.nodes[self.root as usize];
        heap.push(Item(self.root_reach(root).distance(p), self.root));
        let mut best: Vec<(u32, f32)> = Vec::new();
        let mut kth = f32::INFINITY;
        while let Some(Item(d, i)) = heap.pop() {
            if d > kth {
                break;
            }
            let n = &self.nodes[i as usize];
            for &b in &n.objs {
                best.push((b, self.live(b).aabb.distance(p)));
            }
            if best.len() >= k {
                best.sort_unstable_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
                best.truncate(k);
                kth = best[k - 1].1;
            }
            for &c in &n.children {
                if c != NONE && self.nodes[c as usize].count > 0 {
                    let cd = self.loose(&self.nodes[c as usize]).distance(p);
                    if cd <= kth {
                        heap.push(Item(cd, c));
                    }
                }
            }
        }
        set_nearest(out, best.iter().map(|&(i, d)| (self.objs.handle(i), d)), k);
        Ok(())
    }

    fn for_each_region(&self, f: &mut dyn FnMut(Aabb2, u32)) {
        self.walk(
            |_, _| true,
            |n| {
                f(
                    Aabb2::from_center(n.center, Vec2::splat(n.half)),
                    n.objs.len() as u32,
                )
            },
        );
    }

    fn stats(&self) -> BroadphaseStats {
        let live: Vec<&Node> = self.nodes.iter().filter(|n| n.live).collect();
        let used = live.iter().filter(|n| !n.objs.is_empty()).count() as u32;
        let max = live.iter().map(|n| n.objs.len() as u32).max().unwrap_or(0);
        let depth = live.iter().map(|n| n.depth).max().unwrap_or(0);
        BroadphaseStats {
            objects: self.objs.len() as u32,
            cells: live.len() as u32,
            max_per_cell: max,
            mean_per_cell: if used > 0 {
                self.objs.len() as f32 / used as f32
            } else {
                0.0
            },
            oversize: 0,
            depth,
            pairs: self.last_pairs,
            memory_bytes: (self.objs.memory_bytes()
                + self.nodes.capacity() * std::mem::size_of::<Node>()
                + live.iter().map(|n| n.objs.capacity() * 4).sum::<usize>()
                + self.free_nodes.capacity() * 4) as u64,
        }
    }

    fn validate(&self) -> Result<(), String> {
        let root = &self.nodes[self.root as usize];
        if !root.live || root.parent != NONE || root.depth != 0 {
            return Err("bad root".into());
        }
        // Every object: in exactly one node (its own slot there), whose cell holds its
        // centre and whose loose bounds hold its box, and no child would hold it.
        let mut seen = 0usize;
        for (i, o) in self.objs.iter() {
            let Some(n) = self.nodes.get(o.node as usize).filter(|n| n.live) else {
                return Err(format!("object {i}: in a dead node"));
            };
            if n.objs.get(o.pos as usize) != Some(&i) {
                return Err(format!("object {i}: node slot mismatch"));
            }
            if self.must_move(o.node, &o.aabb) {
                return Err(format!(
                    "object {i}: not in the deepest node that loosely holds it"
                ));
            }
            let beyond = o.node == self.root && root.half * 2.0 > MAX_HALF;
            // Loose bounds, widened by the f32 rounding of node centres far from 0.
            let lo = self.loose(n);
            let tol = Vec2::splat(lo.min.abs().max(lo.max.abs()).max_element() * 4e-7);
            let (lmin, lmax) = (lo.min - tol, lo.max + tol);
            let inside = lmin.cmple(o.aabb.min).all() && lmax.cmpge(o.aabb.max).all();
            if !(beyond || inside) {
                return Err(format!("object {i}: outside its node's loose bounds"));
            }
            seen += 1;
        }
        // Nodes: geometry, parent links, counts equal to the objects below; no empty
        // non-root subtree kept; every object slot is a live object.
        let mut reach = 0usize;
        let mut stack = vec![self.root];
        let mut counts = vec![0u32; self.nodes.len()];
        let mut post = Vec::new();
        while let Some(i) = stack.pop() {
            let n = &self.nodes[i as usize];
            if !n.live {
                return Err(format!("node {i}: dead node linked"));
            }
            post.push(i);
            for &id in &n.objs {
                let ok = self
                    .objs
                    .items
                    .get(id as usize)
                    .and_then(|s| s.value.as_ref())
                    .is_some_and(|o| o.node == i);
                if !ok {
                    return Err(format!("node {i}: stale object {id}"));
                }
            }
            reach += n.objs.len();
            for (q, &c) in n.children.iter().enumerate() {
                if c == NONE {
                    continue;
                }
                let cn = &self.nodes[c as usize];
                let h = n.half * 0.5;
                let want = Self::child_center(n, q);
                let tol = want.abs().max_element() * 4e-7;
                if cn.parent != i
                    || cn.depth != n.depth + 1
                    || cn.half != h
                    || (cn.center - want).abs().max_element() > tol
                {
                    return Err(format!("node {c}: wrong geometry or links under {i}"));
                }
                stack.push(c);
            }
        }
        for &i in post.iter().rev() {
            let n = &self.nodes[i as usize];
            let below: u32 = n
                .children
                .iter()
                .filter(|&&c| c != NONE)
                .map(|&c| counts[c as usize])
                .sum();
            counts[i as usize] = below + n.objs.len() as u32;
            if counts[i as usize] != n.count {
                return Err(format!(
                    "node {i}: count {} but {} objects below",
                    n.count, counts[i as usize]
                ));
            }
            if n.count == 0 && i != self.root {
                return Err(format!("node {i}: empty subtree kept"));
            }
        }
        if reach != seen || seen != self.objs.len() {
            return Err(format!("{reach} objects in nodes, {seen} live"));
        }
        let live = self.nodes.iter().filter(|n| n.live).count();
        if live != post.len() || live + self.free_nodes.len() != self.nodes.len() {
            return Err("node free list inconsistent".into());
        }
        Ok(())
    }
}
