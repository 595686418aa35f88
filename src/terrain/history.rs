//! Undo and redo of terrain edits, per stroke, within a memory budget: one history
//! for every terrain, resident or streamed.
//!
//! A stroke (press to release in the viewer) is a list of patches:
//! - on a resident [`crate::terrain::Terrain`] (heights written in place), one per
//!   brush application: the rectangle it may have changed and that rectangle's
//!   samples before it;
//! - on a terrain paged from a source (edits in an edit layer), one per stroke: every
//!   edit-layer tile (all levels) the stroke wrote, as it was before the stroke's
//!   first write to it ([`crate::stream::TileState`]: shared samples, or "not
//!   edited").
//!
//! Undo swaps each patch's contents with the terrain's, last patch first; the patch
//! then holds what the edit wrote, so redo is the same swap, first patch first. Both
//! are exact (bit for bit, on every level of a streamed terrain), whatever the
//! patches' overlaps. The budget counts the samples the patches hold (a streamed
//! patch's tiles at their full size); the oldest strokes are dropped first.

use crate::fast_hash::FastMap;
use crate::heightfield::{Heightfield, SampleRect};
use crate::stream::{TileKey, TileState};
use std::collections::VecDeque;

/// Default memory budget of an [`EditHistory`]: 256 MiB.
pub const DEFAULT_HISTORY_BUDGET: usize = 256 << 20;

/// What one patch holds.
#[derive(Clone, Debug)]
pub(crate) enum Patch {
    /// A heightfield rectangle's samples (row-major).
    Samples { rect: SampleRect, samples: Vec<f32> },
    /// Edit-layer tiles, at most one state per key, and the level-0 rectangle their
    /// writes covered.
    Tiles {
        rect: SampleRect,
        tiles: Vec<TileState>,
        /// Index in `tiles` by key (while the stroke is open).
        index: FastMap<TileKey, usize>,
    },
}

impl Patch {
    fn bytes(&self) -> usize {
        let held = match self {
            Patch::Samples { samples, .. } => samples.len() * 4,
            Patch::Tiles { tiles, .. } => tiles
                .iter()
                .map(|(_, t)| t.as_ref().map_or(0, |t| t.len() * 4) + 32)
                .sum(),
        };
        held + std::mem::size_of::<Self>()
    }

    /// The level-0 samples the patch covers.
    pub(crate) fn rect(&self) -> SampleRect {
        match self {
            Patch::Samples { rect, .. } | Patch::Tiles { rect, .. } => *rect,
        }
    }

    /// Exchange a samples patch with `hf`'s samples in its rectangle; `false` (and
    /// nothing changed) for a tiles patch or a rectangle outside `hf`.
    pub(crate) fn swap_samples(&mut self, hf: &mut Heightfield) -> bool {
        let Patch::Samples { rect: r, samples } = self else {
            return false;
        };
        if r.x1 >= hf.width() || r.z1 >= hf.depth() {
            return false;
        }
        let w = hf.width() as usize;
        let rw = (r.x1 - r.x0 + 1) as usize;
        let heights = hf.heights_mut();
        for (i, z) in (r.z0..=r.z1).enumerate() {
            let at = z as usize * w + r.x0 as usize;
            heights[at..at + rw].swap_with_slice(&mut samples[i * rw..(i + 1) * rw]);
        }
        true
    }

    /// The states of a tiles patch (to swap with the edit layer's), `None` for a
    /// samples patch.
    pub(crate) fn tiles_mut(&mut self) -> Option<&mut [TileState]> {
        match self {
            Patch::Tiles { tiles, .. } => Some(tiles),
            Patch::Samples { .. } => None,
        }
    }
}

#[derive(Clone, Debug, Default)]
struct Stroke {
    patches: Vec<Patch>,
    bytes: usize,
}

/// What an [`EditHistory`] holds (for the panel and the scripted-run report).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct HistoryStats {
    /// Strokes that can be undone.
    pub undo_depth: u32,
    /// Strokes that can be redone.
    pub redo_depth: u32,
    /// Bytes held by both stacks.
    pub used_bytes: u64,
    /// The budget, bytes.
    pub budget_bytes: u64,
    /// Strokes dropped (oldest first) to stay within the budget, since the start.
    pub dropped: u32,
}

/// Undo/redo stacks of terrain edits (see the module docs). Record edits with
/// [`crate::terrain::Terrain::apply_brush_recorded`]; undo and redo with
/// [`crate::terrain::Terrain::undo`] / [`crate::terrain::Terrain::redo`].
#[derive(Clone, Debug)]
pub struct EditHistory {
    undo: VecDeque<Stroke>,
    redo: Vec<Stroke>,
    open: Option<Stroke>,
    used: usize,
    budget: usize,
    dropped: u32,
}

impl Default for EditHistory {
    fn default() -> Self {
        Self::new(DEFAULT_HISTORY_BUDGET)
    }
}

impl EditHistory {
    /// Empty stacks holding at most `budget_bytes` (the oldest strokes are dropped
    /// beyond it; a single stroke larger than the budget cannot be undone).
    pub fn new(budget_bytes: usize) -> Self {
        Self {
            undo: VecDeque::new(),
            redo: Vec::new(),
            open: None,
            used: 0,
            budget: budget_bytes,
            dropped: 0,
        }
    }

    /// Start a stroke: the edits recorded until [`EditHistory::end_stroke`] undo as
    /// one. (A recorded edit outside a stroke is a stroke of its own.)
    pub fn begin_stroke(&mut self) {
        self.end_stroke();
        self.open = Some(Stroke::default());
    }

    /// Finish the open stroke (nothing when none is open or it recorded nothing).
    /// Returns whether a stroke was added to the undo stack.
    pub fn end_stroke(&mut self) -> bool {
        let Some(mut s) = self.open.take() else {
            return false;
        };
        if s.patches.is_empty() {
            return false;
        }
        for p in &mut s.patches {
            if let Patch::Tiles { index, .. } = p {
                *index = FastMap::default();
            }
        }
        self.used += s.bytes;
        self.undo.push_back(s);
        self.trim();
        true
    }

    /// Whether a stroke is open.
    pub fn in_stroke(&self) -> bool {
        self.open.is_some()
    }

    fn trim(&mut self) {
        while self.used > self.budget {
            let old = if let Some(s) = self.undo.pop_front() {
                s
            } else if !self.redo.is_empty() {
                self.redo.remove(0)
            } else {
                break;
            };
            self.used -= old.bytes;
            self.dropped += 1;
        }
    }

    /// A swapped stroke's bytes again (a streamed stroke's tiles may now hold samples
    /// where they held "not edited", or the reverse).
    fn recount(&mut self, s: &mut Stroke) {
        let bytes: usize = s.patches.iter().map(Patch::bytes).sum();
        self.used = self.used - s.bytes + bytes;
        s.bytes = bytes;
    }

    /// A new edit: the redo stack goes.
    fn clear_redo(&mut self) {
        for s in self.redo.drain(..) {
            self.used -= s.bytes;
        }
    }

    /// Keep `samples`, `rect`'s samples (row-major) before an edit of a resident
    /// terrain changed them (a new edit also clears the redo stack).
    pub(crate) fn record_samples(&mut self, rect: SampleRect, samples: Vec<f32>) {
        self.clear_redo();
        let p = Patch::Samples { rect, samples };
        let standalone = self.open.is_none();
        let s = self.open.get_or_insert_with(Stroke::default);
        s.bytes += p.bytes();
        s.patches.push(p);
        if standalone {
            self.end_stroke();
        }
    }

    /// Keep the edit-layer states that a write over `rect` replaced (what
    /// [`crate::stream::EditedSource::write_rect`] returned): a tile's first state in
    /// the open stroke is kept, later ones are the stroke's own writes.
    pub(crate) fn record_tiles(&mut self, rect: SampleRect, replaced: Vec<TileState>) {
        self.clear_redo();
        let standalone = self.open.is_none();
        let s = self.open.get_or_insert_with(Stroke::default);
        if !matches!(s.patches.last(), Some(Patch::Tiles { .. })) {
            s.patches.push(Patch::Tiles {
                rect,
                tiles: Vec::new(),
                index: FastMap::default(),
            });
            s.bytes += std::mem::size_of::<Patch>();
        }
        let Some(Patch::Tiles {
            rect: pr,
            tiles,
            index,
        }) = s.patches.last_mut()
        else {
            unreachable!("a tiles patch was just pushed")
        };
        *pr = union(*pr, rect);
        for (k, t) in replaced {
            if index.contains_key(&k) {
                continue;
            }
            s.bytes += t.as_ref().map_or(0, |t| t.len() * 4) + 32;
            index.insert(k, tiles.len());
            tiles.push((k, t));
        }
        if standalone {
            self.end_stroke();
        }
    }

    /// Undo the last stroke (an open stroke is finished first): `swap` exchanges each
    /// patch with the terrain, last patch first. Returns the stroke's patches' rectangles
    /// (empty: nothing to undo).
    pub(crate) fn undo_with(&mut self, mut swap: impl FnMut(&mut Patch)) -> Vec<SampleRect> {
        self.end_stroke();
        let Some(mut s) = self.undo.pop_back() else {
            return Vec::new();
        };
        for p in s.patches.iter_mut().rev() {
            swap(p);
        }
        self.recount(&mut s);
        let rects = s.patches.iter().map(Patch::rect).collect();
        self.redo.push(s);
        self.trim();
        rects
    }

    /// Redo the last undone stroke; see [`EditHistory::undo_with`] (first patch first).
    pub(crate) fn redo_with(&mut self, mut swap: impl FnMut(&mut Patch)) -> Vec<SampleRect> {
        self.end_stroke();
        let Some(mut s) = self.redo.pop() else {
            return Vec::new();
        };
        for p in s.patches.iter_mut() {
            swap(p);
        }
        self.recount(&mut s);
        let rects = s.patches.iter().map(Patch::rect).collect();
        self.undo.push_back(s);
        self.trim();
        rects
    }

    /// Forget everything (a new terrain).
    pub fn clear(&mut self) {
        self.undo.clear();
        self.redo.clear();
        self.open = None;
        self.used = 0;
    }

    /// Depths, bytes held and the budget.
    pub fn stats(&self) -> HistoryStats {
        HistoryStats {
            undo_depth: self.undo.len() as u32
                + self.open.as_ref().is_some_and(|s| !s.patches.is_empty()) as u32,
            redo_depth: self.redo.len() as u32,
            used_bytes: (self.used + self.open.as_ref().map_or(0, |s| s.bytes)) as u64,
            budget_bytes: self.budget as u64,
            dropped: self.dropped,
        }
    }
}

/// The union of two sample rectangles.
pub(crate) fn union(a: SampleRect, b: SampleRect) -> SampleRect {
    SampleRect {
        x0: a.x0.min(b.x0),
        z0: a.z0.min(b.z0),
        x1: a.x1.max(b.x1),
        z1: a.z1.max(b.z1),
    }
}
