//! Undo and redo of terrain edits, per stroke, within a memory budget.
//!
//! A stroke (press to release in the viewer) is a list of patches, one per brush
//! application: the rectangle it may have changed and that rectangle's samples before
//! it. Undo swaps each patch's samples with the terrain's, last patch first; the patch
//! then holds the samples after the edit, so redo is the same swap, first patch first.
//! Both are exact (bit for bit), whatever the patches' overlaps.

use crate::heightfield::{Heightfield, SampleRect};
use std::collections::VecDeque;

/// Default memory budget of an [`EditHistory`]: 256 MiB.
pub const DEFAULT_HISTORY_BUDGET: usize = 256 << 20;

/// One brush application's rectangle and the samples it held.
#[derive(Clone, Debug)]
struct Patch {
    rect: SampleRect,
    samples: Vec<f32>,
}

impl Patch {
    fn bytes(&self) -> usize {
        self.samples.len() * 4 + std::mem::size_of::<Self>()
    }

    /// Exchange the patch's samples with `hf`'s in its rectangle.
    fn swap(&mut self, hf: &mut Heightfield) {
        let w = hf.width() as usize;
        let r = self.rect;
        let rw = (r.x1 - r.x0 + 1) as usize;
        let heights = hf.heights_mut();
        for (i, z) in (r.z0..=r.z1).enumerate() {
            let at = z as usize * w + r.x0 as usize;
            heights[at..at + rw].swap_with_slice(&mut self.samples[i * rw..(i + 1) * rw]);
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
    pub fn end_stroke(&mut self) {
        if let Some(s) = self.open.take() {
            if !s.patches.is_empty() {
                self.used += s.bytes;
                self.undo.push_back(s);
                self.trim();
            }
        }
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

    /// Keep `rect`'s samples of `hf` before an edit changes them (a new edit also
    /// clears the redo stack).
    pub(crate) fn record(&mut self, hf: &Heightfield, rect: SampleRect) {
        for s in self.redo.drain(..) {
            self.used -= s.bytes;
        }
        let mut samples = Vec::with_capacity(rect.sample_count() as usize);
        for z in rect.z0..=rect.z1 {
            samples.extend_from_slice(&hf.row(z)[rect.x0 as usize..=rect.x1 as usize]);
        }
        let p = Patch { rect, samples };
        let standalone = self.open.is_none();
        let s = self.open.get_or_insert_with(Stroke::default);
        s.bytes += p.bytes();
        s.patches.push(p);
        if standalone {
            self.end_stroke();
        }
    }

    /// Undo the last stroke on `hf` (an open stroke is finished first); returns the
    /// rectangles that changed, empty when there is nothing to undo.
    pub(crate) fn undo(&mut self, hf: &mut Heightfield) -> Vec<SampleRect> {
        self.end_stroke();
        let Some(mut s) = self.undo.pop_back() else {
            return Vec::new();
        };
        for p in s.patches.iter_mut().rev() {
            p.swap(hf);
        }
        let rects = s.patches.iter().map(|p| p.rect).collect();
        self.redo.push(s);
        rects
    }

    /// Redo the last undone stroke on `hf`; returns the rectangles that changed.
    pub(crate) fn redo(&mut self, hf: &mut Heightfield) -> Vec<SampleRect> {
        self.end_stroke();
        let Some(mut s) = self.redo.pop() else {
            return Vec::new();
        };
        for p in s.patches.iter_mut() {
            p.swap(hf);
        }
        let rects = s.patches.iter().map(|p| p.rect).collect();
        self.undo.push_back(s);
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
