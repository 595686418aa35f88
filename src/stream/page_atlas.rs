//! Which resident page lives in which slot of a GPU page atlas, and the indirection
//! table a shader reads to find it: the CPU half of drawing a streamed terrain without
//! one texture per terrain (the renderer uploads what [`PageAtlas::place`] says and
//! the table).
//!
//! The atlas has a fixed number of slots. A frame places the pages its drawn nodes use;
//! a page not yet in a slot takes a free one or the least recently used slot not used
//! this frame (never one in use: the frame's draws read it). The table has one `u32`
//! per tile of every level, laid out level by level, row-major: the slot, or
//! [`PageAtlas::ABSENT`].

use super::{SourceInfo, TileKey};
use crate::fast_hash::FastMap;
use std::collections::BTreeSet;

/// Where pages live in the atlas. See the module docs.
#[derive(Clone, Debug)]
pub struct PageAtlas {
    slot_of: FastMap<TileKey, u32>,
    key_of: Vec<Option<TileKey>>,
    last_used: Vec<u64>,
    /// Empty slots, smallest first.
    free: BTreeSet<u32>,
    /// Occupied slots by (last frame used, slot): the eviction order, so a placement
    /// is O(log n) rather than a scan of the slots.
    lru: BTreeSet<(u64, u32)>,
    frame: u64,
    level_offset: Vec<u32>,
    level_tiles: Vec<(u32, u32)>,
    table: Vec<u32>,
    /// Table entries changed since the last [`PageAtlas::take_changed`]: `lo..hi`.
    changed: Option<(usize, usize)>,
}

/// What [`PageAtlas::place`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Placed {
    /// The page was already in this slot.
    Resident(u32),
    /// The page was given this slot: upload its samples there.
    Upload(u32),
    /// Every slot is used by this frame: the page has no slot (draw its node from an
    /// ancestor, or give the atlas more slots).
    Full,
}

impl PageAtlas {
    /// Table entry of a tile that has no slot.
    pub const ABSENT: u32 = u32::MAX;

    /// An atlas of `slots` pages for `info`'s levels and tiles.
    pub fn new(info: &SourceInfo, slots: u32) -> Self {
        let mut level_offset = Vec::with_capacity(info.levels.len());
        let mut level_tiles = Vec::with_capacity(info.levels.len());
        let mut n = 0u32;
        for l in &info.levels {
            level_offset.push(n);
            level_tiles.push((l.tiles_x, l.tiles_z));
            n += l.tiles_x * l.tiles_z;
        }
        Self {
            slot_of: FastMap::default(),
            key_of: vec![None; slots as usize],
            last_used: vec![0; slots as usize],
            free: (0..slots).collect(),
            lru: BTreeSet::new(),
            frame: 0,
            level_offset,
            level_tiles,
            table: vec![Self::ABSENT; n as usize],
            changed: (n > 0).then_some((0, n as usize)),
        }
    }

    /// Slots in the atlas.
    pub fn slots(&self) -> u32 {
        self.key_of.len() as u32
    }

    /// Start a frame (pages placed from now on are in use until the next one).
    pub fn begin_frame(&mut self) {
        self.frame += 1;
    }

    /// Index of `key` in [`PageAtlas::table`] (`None`: not a tile of the source).
    pub fn table_index(&self, key: TileKey) -> Option<usize> {
        let (tx, tz) = *self.level_tiles.get(key.level as usize)?;
        if key.tx >= tx || key.tz >= tz {
            return None;
        }
        Some((self.level_offset[key.level as usize] + key.tz * tx + key.tx) as usize)
    }

    /// Start of each level in the table (for the shader's uniforms).
    pub fn level_offsets(&self) -> &[u32] {
        &self.level_offset
    }

    /// The indirection table: per tile of every level, its slot or
    /// [`PageAtlas::ABSENT`].
    pub fn table(&self) -> &[u32] {
        &self.table
    }

    /// The range of table entries that changed since the last call (all of them
    /// after [`PageAtlas::new`]), or `None`: what to upload.
    pub fn take_changed(&mut self) -> Option<std::ops::Range<usize>> {
        self.changed.take().map(|(lo, hi)| lo..hi)
    }

    fn set_entry(&mut self, i: usize, v: u32) {
        self.table[i] = v;
        self.changed = Some(match self.changed {
            Some((lo, hi)) => (lo.min(i), hi.max(i + 1)),
            None => (i, i + 1),
        });
    }

    /// The slot of `key`, if it has one.
    pub fn slot(&self, key: TileKey) -> Option<u32> {
        self.slot_of.get(&key).copied()
    }

    /// Give `key` a slot for this frame (see [`Placed`]).
    pub fn place(&mut self, key: TileKey) -> Placed {
        let Some(ti) = self.table_index(key) else {
            return Placed::Full;
        };
        if let Some(&s) = self.slot_of.get(&key) {
            self.mark_used(s);
            return Placed::Resident(s);
        }
        // A free slot, else the least recently used one not used this frame.
        let slot = match self.free.pop_first() {
            Some(s) => s as usize,
            None => {
                let Some(&(used, v)) = self.lru.first() else {
                    return Placed::Full;
                };
                if used >= self.frame {
                    return Placed::Full;
                }
                self.lru.remove(&(used, v));
                let v = v as usize;
                let old = self.key_of[v]
                    .take()
                    .expect("a full atlas has no empty slot");
                self.slot_of.remove(&old);
                let oi = self.table_index(old).expect("placed keys are tiles");
                self.set_entry(oi, Self::ABSENT);
                v
            }
        };
        self.key_of[slot] = Some(key);
        self.slot_of.insert(key, slot as u32);
        self.last_used[slot] = self.frame;
        self.lru.insert((self.frame, slot as u32));
        self.set_entry(ti, slot as u32);
        Placed::Upload(slot as u32)
    }

    /// Mark occupied slot `s` used this frame.
    fn mark_used(&mut self, s: u32) {
        let used = &mut self.last_used[s as usize];
        if *used != self.frame {
            self.lru.remove(&(*used, s));
            self.lru.insert((self.frame, s));
            *used = self.frame;
        }
    }

    /// Drop `key`'s slot (its page was evicted on the CPU side or failed).
    pub fn remove(&mut self, key: TileKey) {
        if let Some(s) = self.slot_of.remove(&key) {
            self.key_of[s as usize] = None;
            self.lru.remove(&(self.last_used[s as usize], s));
            self.free.insert(s);
            if let Some(i) = self.table_index(key) {
                self.set_entry(i, Self::ABSENT);
            }
        }
    }

    /// Check every invariant: slots and keys are a bijection, the table says exactly
    /// that, no slot is used twice. For tests.
    pub fn validate(&self) -> Result<(), String> {
        let occupied = self.key_of.iter().filter(|k| k.is_some()).count();
        if self.lru.len() != occupied || self.free.len() + occupied != self.key_of.len() {
            return Err(format!(
                "{} slots in the eviction order and {} free for {occupied} occupied of {}",
                self.lru.len(),
                self.free.len(),
                self.key_of.len()
            ));
        }
        for &(used, s) in &self.lru {
            if self.key_of[s as usize].is_none() || self.last_used[s as usize] != used {
                return Err(format!(
                    "slot {s} is in the eviction order as used at {used}"
                ));
            }
        }
        if let Some(s) = self
            .free
            .iter()
            .find(|&&s| self.key_of[s as usize].is_some())
        {
            return Err(format!("slot {s} is free and occupied"));
        }
        let mut seen = 0;
        for (s, k) in self.key_of.iter().enumerate() {
            if let Some(k) = k {
                seen += 1;
                if self.slot_of.get(k) != Some(&(s as u32)) {
                    return Err(format!("slot {s} holds {k:?}, which maps elsewhere"));
                }
                let i = self.table_index(*k).ok_or(format!("{k:?} is not a tile"))?;
                if self.table[i] != s as u32 {
                    return Err(format!(
                        "table says {} for {k:?} in slot {s}",
                        self.table[i]
                    ));
                }
            }
        }
        if seen != self.slot_of.len() {
            return Err(format!(
                "{} keys mapped, {seen} slots used",
                self.slot_of.len()
            ));
        }
        let set = self.table.iter().filter(|&&v| v != Self::ABSENT).count();
        if set != seen {
            return Err(format!("{set} table entries set, {seen} slots used"));
        }
        Ok(())
    }
}
