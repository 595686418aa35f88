//! A uniform spatial hash: square cells in a hash map, each object in every cell its box
//! overlaps. Best when objects are of similar size (cell size ≈ the common size).
//!
//! Layout, for speed with thousands of moving objects:
//! * a cell's entries (box copy + object index) live in fixed blocks of
//!   [`BLOCK`] entries, chained when a cell holds more; blocks sit in one slab, so the
//!   all-pairs pass streams through memory instead of chasing per-cell allocations;
//! * every object keeps where its entries are, so a move that stays in the same cells
//!   (most moves) is a few box writes and no hash lookup;
//! * a pair is reported by the one cell that holds the lower-left corner of the two
//!   boxes' intersection, so it is found once without a visited set.
//!
//! Objects spanning more than `max_cells_per_object` cells go to an oversize list and
//! are tested against everything instead (never an unbounded cell loop). Cell
//! coordinates saturate at ±2³⁰, so objects far outside any expected world still work.

use super::types::{
    sort_hits, sort_nearest, Aabb2, Broadphase, BroadphaseError, BroadphaseStats, Handle, Ray2,
    RayHit2, Slots,
};
use glam::Vec2;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// Entries per cell block.
pub const BLOCK: usize = 8;
const NONE: u32 = u32::MAX;
const COORD_LIMIT: f32 = (1u32 << 30) as f32;

/// Spatial hash knobs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HashParams {
    /// Cell side, world units (default 4; about the size of a common object).
    pub cell_size: f32,
    /// Objects spanning more cells than this go to the oversize list (default 64).
    pub max_cells_per_object: u32,
}

impl Default for HashParams {
    fn default() -> Self {
        Self {
            cell_size: 4.0,
            max_cells_per_object: 64,
        }
    }
}

/// Integer cell rectangle, inclusive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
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
}

/// Where one entry of an object is: block and slot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Ref {
    block: u32,
    slot: u32,
}

#[derive(Clone, Debug)]
struct Obj {
    aabb: Aabb2,
    range: Range,
    /// Entry locations, one per cell of `range` (row by row); empty when oversize.
    refs: Vec<Ref>,
    /// Index in the oversize list, or `NONE`.
    oversize: u32,
}

#[repr(C, align(64))]
#[derive(Clone, Debug)]
struct Block {
    boxes: [Aabb2; BLOCK],
    ids: [u32; BLOCK],
    key: (i32, i32),
    len: u32,
    /// Next block of the same cell, or `NONE`.
    next: u32,
    /// Last block of the chain (valid in the head block).
    tail: u32,
    /// Whether this is a cell's first block (the map points at it).
    head: bool,
    live: bool,
}

/// FxHash-style hasher: fast, and deterministic (no random seed), so iteration-free use
/// of the map keeps results independent of the process.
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

type CellMap = HashMap<(i32, i32), u32, BuildHasherDefault<CellHasher>>;

/// A uniform-grid spatial hash broadphase (see the module docs).
#[derive(Clone, Debug)]
pub struct SpatialHash {
    params: HashParams,
    inv_cell: f32,
    objs: Slots<Obj>,
    blocks: Vec<Block>,
    free_blocks: Vec<u32>,
    map: CellMap,
    /// Oversize objects (slot indices).
    oversize: Vec<u32>,
    /// Union of every box ever inserted or moved to (grows only; bounds ray walks).
    bounds: Option<Aabb2>,
    last_pairs: u32,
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
            blocks: Vec::new(),
            free_blocks: Vec::new(),
            map: CellMap::default(),
            oversize: Vec::new(),
            bounds: None,
            last_pairs: 0,
        })
    }

    /// The parameters.
    pub fn params(&self) -> HashParams {
        self.params
    }

    #[inline(always)]
    fn cell(&self, v: f32) -> i32 {
        (v * self.inv_cell).floor().clamp(-COORD_LIMIT, COORD_LIMIT) as i32
    }

    #[inline(always)]
    fn range(&self, b: &Aabb2) -> Range {
        Range {
            x0: self.cell(b.min.x),
            y0: self.cell(b.min.y),
            x1: self.cell(b.max.x),
            y1: self.cell(b.max.y),
        }
    }

    fn alloc_block(&mut self, key: (i32, i32), head: bool) -> u32 {
        let b = Block {
            boxes: [Aabb2::new(Vec2::ZERO, Vec2::ZERO); BLOCK],
            ids: [0; BLOCK],
            key,
            len: 0,
            next: NONE,
            tail: NONE,
            head,
            live: true,
        };
        if let Some(i) = self.free_blocks.pop() {
            self.blocks[i as usize] = b;
            i
        } else {
            self.blocks.push(b);
            self.blocks.len() as u32 - 1
        }
    }

    /// Append object `id` to cell `key`; returns where.
    fn push_entry(&mut self, key: (i32, i32), id: u32, aabb: Aabb2) -> Ref {
        let head = match self.map.get(&key) {
            Some(&h) => h,
            None => {
                let h = self.alloc_block(key, true);
                self.blocks[h as usize].tail = h;
                self.map.insert(key, h);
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
        let slot = b.len;
        b.boxes[slot as usize] = aabb;
        b.ids[slot as usize] = id;
        b.len += 1;
        Ref { block: tail, slot }
    }

    /// Remove the entry at `r` (of object `id`) from its cell: the cell's last entry
    /// moves into the hole (its owner's ref is updated); empty blocks are freed.
    fn remove_entry(&mut self, r: Ref) {
        let key = self.blocks[r.block as usize].key;
        let head = self.map[&key];
        let tail = self.blocks[head as usize].tail;
        let last = self.blocks[tail as usize].len - 1;
        if (tail, last) != (r.block, r.slot) {
            let (mb, mid) = {
                let t = &self.blocks[tail as usize];
                (t.boxes[last as usize], t.ids[last as usize])
            };
            let b = &mut self.blocks[r.block as usize];
            b.boxes[r.slot as usize] = mb;
            b.ids[r.slot as usize] = mid;
            let moved = self.objs.items[mid as usize]
                .value
                .as_mut()
                .expect("entry of a live object");
            let from = Ref {
                block: tail,
                slot: last,
            };
            let k = moved
                .refs
                .iter()
                .position(|x| *x == from)
                .expect("moved entry is referenced");
            moved.refs[k] = r;
        }
        self.blocks[tail as usize].len -= 1;
        if self.blocks[tail as usize].len == 0 {
            if tail == head {
                self.map.remove(&key);
                self.blocks[head as usize].live = false;
                self.free_blocks.push(head);
            } else {
                // Unlink the tail: find its predecessor.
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

    /// Put object `id` (whose `aabb` and `range` are set, with no entries) into its
    /// cells or the oversize list.
    fn place(&mut self, id: u32) {
        let (aabb, range) = {
            let o = self.objs.items[id as usize].value.as_ref().expect("live");
            (o.aabb, o.range)
        };
        if range.count() > self.params.max_cells_per_object as u64 {
            let pos = self.oversize.len() as u32;
            self.oversize.push(id);
            self.objs.items[id as usize]
                .value
                .as_mut()
                .expect("live")
                .oversize = pos;
            return;
        }
        let mut refs = Vec::with_capacity(range.count() as usize);
        for y in range.y0..=range.y1 {
            for x in range.x0..=range.x1 {
                refs.push(self.push_entry((x, y), id, aabb));
            }
        }
        self.objs.items[id as usize]
            .value
            .as_mut()
            .expect("live")
            .refs = refs;
    }

    /// Take object `id` out of its cells or the oversize list.
    fn unplace(&mut self, id: u32) {
        let (refs, over) = {
            let o = self.objs.items[id as usize].value.as_mut().expect("live");
            (
                std::mem::take(&mut o.refs),
                std::mem::replace(&mut o.oversize, NONE),
            )
        };
        if over != NONE {
            self.oversize.swap_remove(over as usize);
            if let Some(&m) = self.oversize.get(over as usize) {
                self.objs.items[m as usize]
                    .value
                    .as_mut()
                    .expect("live")
                    .oversize = over;
            }
            return;
        }
        // An object has one entry per cell, so the entry `remove_entry` moves into a
        // hole always belongs to another object: our remaining refs stay valid.
        for r in refs {
            self.remove_entry(r);
        }
    }

    fn grow_bounds(&mut self, b: &Aabb2) {
        self.bounds = Some(self.bounds.map_or(*b, |u| u.union(b)));
    }

    /// The head blocks of the cells in `r` that exist (looked up when `r` is small,
    /// scanned otherwise), in a deterministic order.
    fn cells_in(&self, r: Range, mut f: impl FnMut(u32)) {
        let occupied = self.map.len() as u64;
        if r.count() <= occupied.saturating_mul(2) {
            for y in r.y0..=r.y1 {
                for x in r.x0..=r.x1 {
                    if let Some(&h) = self.map.get(&(x, y)) {
                        f(h);
                    }
                }
            }
        } else {
            for (i, b) in self.blocks.iter().enumerate() {
                if b.live && b.head {
                    let (x, y) = b.key;
                    if x >= r.x0 && x <= r.x1 && y >= r.y0 && y <= r.y1 {
                        f(i as u32);
                    }
                }
            }
        }
    }

    /// Every entry of the cell whose head block is `h`.
    fn for_entries(&self, h: u32, mut f: impl FnMut(u32, &Aabb2)) {
        let mut b = h;
        while b != NONE {
            let blk = &self.blocks[b as usize];
            for k in 0..blk.len as usize {
                f(blk.ids[k], &blk.boxes[k]);
            }
            b = blk.next;
        }
    }

    fn live_box(&self, id: u32) -> Aabb2 {
        self.objs.items[id as usize]
            .value
            .as_ref()
            .expect("live")
            .aabb
    }
}

#[inline(always)]
fn ordered(a: u32, b: u32) -> (u32, u32) {
    if a < b {
        (a, b)
    } else {
        (b, a)
    }
}

impl Broadphase for SpatialHash {
    fn insert(&mut self, aabb: Aabb2) -> Result<Handle, BroadphaseError> {
        aabb.check()?;
        let range = self.range(&aabb);
        let h = self.objs.insert(Obj {
            aabb,
            range,
            refs: Vec::new(),
            oversize: NONE,
        })?;
        self.place(h.index);
        self.grow_bounds(&aabb);
        Ok(h)
    }

    fn update(&mut self, h: Handle, aabb: Aabb2) -> Result<(), BroadphaseError> {
        aabb.check()?;
        let range = self.range(&aabb);
        let o = self.objs.get_mut(h).ok_or(BroadphaseError::UnknownHandle)?;
        o.aabb = aabb;
        if o.range == range {
            // Same cells: rewrite the box copies in place.
            for r in &o.refs {
                self.blocks[r.block as usize].boxes[r.slot as usize] = aabb;
            }
        } else {
            self.unplace(h.index);
            self.objs.items[h.index as usize]
                .value
                .as_mut()
                .expect("live")
                .range = range;
            self.place(h.index);
        }
        self.grow_bounds(&aabb);
        Ok(())
    }

    fn remove(&mut self, h: Handle) -> Result<(), BroadphaseError> {
        if self.objs.get(h).is_none() {
            return Err(BroadphaseError::UnknownHandle);
        }
        self.unplace(h.index);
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
        let inv = self.inv_cell;
        let cell = |v: f32| (v * inv).floor().clamp(-COORD_LIMIT, COORD_LIMIT) as i32;
        let mut raw: Vec<(u32, u32)> = Vec::new();
        for h in 0..self.blocks.len() {
            let head = &self.blocks[h];
            if !(head.live && head.head) {
                continue;
            }
            let key = head.key;
            // Pairs inside each block, then between a block and the later ones.
            let mut b = h as u32;
            while b != NONE {
                let blk = &self.blocks[b as usize];
                let n = blk.len as usize;
                for i in 0..n {
                    let bi = blk.boxes[i];
                    let test = |bj: &Aabb2, j: u32, raw: &mut Vec<(u32, u32)>| {
                        if bi.overlaps(bj)
                            && cell(bi.min.x.max(bj.min.x)) == key.0
                            && cell(bi.min.y.max(bj.min.y)) == key.1
                        {
                            raw.push(ordered(blk.ids[i], j));
                        }
                    };
                    for j in i + 1..n {
                        test(&blk.boxes[j], blk.ids[j], &mut raw);
                    }
                    let mut c = blk.next;
                    while c != NONE {
                        let cb = &self.blocks[c as usize];
                        for j in 0..cb.len as usize {
                            test(&cb.boxes[j], cb.ids[j], &mut raw);
                        }
                        c = cb.next;
                    }
                }
                b = blk.next;
            }
        }
        // Oversize objects against everything (each oversize pair once).
        for (k, &a) in self.oversize.iter().enumerate() {
            let ba = self.live_box(a);
            for (i, o) in self.objs.iter() {
                if i == a || (o.oversize != NONE && (o.oversize as usize) < k) {
                    continue;
                }
                if ba.overlaps(&o.aabb) {
                    raw.push(ordered(a, i));
                }
            }
        }
        out.extend(
            raw.iter()
                .map(|&(a, b)| (self.objs.handle(a), self.objs.handle(b))),
        );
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
                let r = self.objs.items[id as usize]
                    .value
                    .as_ref()
                    .expect("live")
                    .range;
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
        out.extend(ids.iter().map(|&i| self.objs.handle(i)));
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
        if let Some((t0, t1)) = self.bounds.and_then(|b| ray_interval(&b, ray)) {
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
            if steps > (self.objs.len() + self.map.len()) as u64 {
                // A walk longer than testing everything: test everything.
                for (i, o) in self.objs.iter() {
                    if o.oversize == NONE {
                        if let Some(t) = o.aabb.ray_entry(ray) {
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
                    if let Some(&h) = self.map.get(&(x, y)) {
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
            handle: self.objs.handle(i),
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
        if !p.is_finite() {
            return Err(BroadphaseError::NonFinite);
        }
        out.clear();
        if k == 0 || self.objs.len() == 0 {
            return Ok(());
        }
        let mut cand: Vec<(u32, f32)> = self
            .oversize
            .iter()
            .map(|&a| (a, self.live_box(a).distance(p)))
            .collect();
        let s = self.params.cell_size;
        let (px, py) = (self.cell(p.x), self.cell(p.y));
        let bounds = self.bounds.expect("objects exist");
        let br = self.range(&bounds);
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
        let mut scanned_all = false;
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
            if visited > (self.objs.len() + self.map.len()) as u64 * 2 {
                // Rings cost more than a scan: scan everything instead.
                cand.clear();
                for (i, o) in self.objs.iter() {
                    cand.push((i, o.aabb.distance(p)));
                }
                scanned_all = true;
                break;
            }
            let mut look = |x: i64, y: i64| {
                if x.abs() > COORD_LIMIT as i64 || y.abs() > COORD_LIMIT as i64 {
                    return;
                }
                if let Some(&h) = self.map.get(&(x as i32, y as i32)) {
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
        let _ = scanned_all;
        cand.sort_unstable_by_key(|c| c.0);
        cand.dedup_by_key(|c| c.0);
        let mut v: Vec<(Handle, f32)> = cand
            .iter()
            .map(|&(i, d)| (self.objs.handle(i), d))
            .collect();
        sort_nearest(&mut v, k);
        *out = v;
        Ok(())
    }

    fn stats(&self) -> BroadphaseStats {
        let mut max = 0u32;
        let mut total = 0u64;
        for (&_, &h) in &self.map {
            let mut n = 0u32;
            let mut b = h;
            while b != NONE {
                n += self.blocks[b as usize].len;
                b = self.blocks[b as usize].next;
            }
            max = max.max(n);
            total += n as u64;
        }
        let cells = self.map.len() as u32;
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
                + self
                    .objs
                    .iter()
                    .map(|(_, o)| o.refs.capacity() * 8)
                    .sum::<usize>()
                + self.blocks.capacity() * std::mem::size_of::<Block>()
                + self.free_blocks.capacity() * 4
                + self.map.capacity() * 16
                + self.oversize.capacity() * 4) as u64,
        }
    }

    fn validate(&self) -> Result<(), String> {
        // Every live object: in exactly the cells of its box (box copies equal), or in
        // the oversize list; refs point at its own entries.
        let mut entries_expected = 0usize;
        for (i, o) in self.objs.iter() {
            if o.range != self.range(&o.aabb) {
                return Err(format!("object {i}: stale cell range"));
            }
            if o.range.count() > self.params.max_cells_per_object as u64 {
                if o.oversize == NONE || self.oversize.get(o.oversize as usize) != Some(&i) {
                    return Err(format!("object {i}: should be in the oversize list"));
                }
                if !o.refs.is_empty() {
                    return Err(format!("oversize object {i} has cell entries"));
                }
                continue;
            }
            if o.oversize != NONE {
                return Err(format!("object {i}: in the oversize list but fits cells"));
            }
            if o.refs.len() as u64 != o.range.count() {
                return Err(format!(
                    "object {i}: {} entries for {} cells",
                    o.refs.len(),
                    o.range.count()
                ));
            }
            let mut k = 0;
            for y in o.range.y0..=o.range.y1 {
                for x in o.range.x0..=o.range.x1 {
                    let r = o.refs[k];
                    k += 1;
                    let Some(b) = self.blocks.get(r.block as usize) else {
                        return Err(format!("object {i}: ref to missing block"));
                    };
                    if !b.live || b.key != (x, y) || r.slot >= b.len {
                        return Err(format!("object {i}: ref not in cell ({x}, {y})"));
                    }
                    if b.ids[r.slot as usize] != i || b.boxes[r.slot as usize] != o.aabb {
                        return Err(format!("object {i}: entry in ({x}, {y}) is not its own"));
                    }
                    // The block must belong to the chain of its cell.
                    let head = *self
                        .map
                        .get(&(x, y))
                        .ok_or(format!("cell ({x}, {y}) not in the map"))?;
                    let mut c = head;
                    while c != NONE && c != r.block {
                        c = self.blocks[c as usize].next;
                    }
                    if c == NONE {
                        return Err(format!("object {i}: block not in cell ({x}, {y})'s chain"));
                    }
                }
            }
            entries_expected += o.refs.len();
        }
        // No stale entries: the chains hold exactly the expected number, no empty
        // cells, chains consistent.
        let mut entries = 0usize;
        for (&key, &h) in &self.map {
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
                entries += blk.len as usize;
                last = b;
                b = blk.next;
            }
            if hb.tail != last {
                return Err(format!("cell {key:?}: tail pointer wrong"));
            }
        }
        if entries != entries_expected {
            return Err(format!(
                "{entries} entries in cells, {entries_expected} expected (stale entries)"
            ));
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

/// The `t` interval where the ray is inside the closed box, within `[0, max_t]`.
pub(crate) fn ray_interval(b: &Aabb2, ray: &Ray2) -> Option<(f32, f32)> {
    let (mut t0, mut t1) = (0.0f32, ray.max_t);
    for a in 0..2 {
        let (o, d) = (ray.origin[a], ray.dir[a]);
        if d == 0.0 {
            if o < b.min[a] || o > b.max[a] {
                return None;
            }
        } else {
            let inv = 1.0 / d;
            let (ta, tb) = ((b.min[a] - o) * inv, (b.max[a] - o) * inv);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
    }
    (t0 <= t1).then_some((t0, t1))
}
