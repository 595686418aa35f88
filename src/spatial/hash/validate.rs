//! Debug regions, counters and the invariant check.

use super::cells::{Block, CellIndex};
use super::{SpatialHash, BLOCK, ID_MASK, NONE};
use crate::math::Aabb2;
use crate::spatial::BroadphaseStats;
use glam::Vec2;

impl SpatialHash {
    /// [`Broadphase::for_each_region`](crate::spatial::Broadphase::for_each_region).
    pub(super) fn regions(&self, f: &mut dyn FnMut(Aabb2, u32)) {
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

    /// [`Broadphase::stats`](crate::spatial::Broadphase::stats).
    pub(super) fn counters(&self) -> BroadphaseStats {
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

    /// [`Broadphase::validate`](crate::spatial::Broadphase::validate).
    pub(super) fn check_invariants(&self) -> Result<(), String> {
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
