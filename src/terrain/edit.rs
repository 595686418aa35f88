//! Edits of a [`Terrain`]: brushes into the edit layer (every level's tiles and
//! the quadtree follow; a resident terrain's heights are written in place), undo and
//! redo through the one [`EditHistory`], what changed since the renderer and the
//! picker last asked, and the heights as one heightfield. Opening and the per-frame
//! step are `terrain.rs`; saves are `save.rs`.

use super::brush::{apply_window, footprint_on, read_rect, Brush, BrushKind, Footprint};
use super::history::{union, EditHistory, Patch};
use super::terrain::{Terrain, TerrainError};
use crate::heightfield::{Heightfield, SampleRect};
use crate::stream::{EditedSource, HeightSource, PageCache, Replaced, StreamError, TileKey};

/// Largest window of samples (4 MiB of f32) an edit reads to update a quadtree
/// level's errors exactly; coarser levels get a bound (see
/// `QuadTree::update_region_bounded`).
const EXACT_ERROR_WINDOW: u64 = 1 << 20;

/// Level-0 samples `r` of the edited source, from resident pages where there are
/// (they follow every edit: `PageCache::refresh`), else from the edit layer or the
/// source.
fn read_cached(
    cache: &mut PageCache,
    edits: &EditedSource,
    r: SampleRect,
) -> Result<Vec<f32>, StreamError> {
    edits.read_rect_via(r, |key| cache.get(key))
}

/// The largest `|a − b|` over two sample lists (how far an edit moved any sample).
fn max_change(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(a, b)| (a - b).abs())
        .fold(0f32, f32::max)
}

/// Level-0 samples of a source.
fn dims0(s: &EditedSource) -> (u32, u32) {
    (s.info().width, s.info().depth)
}

impl Terrain {
    /// Apply `b` to the terrain: the samples under it change (in place in a resident
    /// terrain's heights; in the edit layer over any other source, whose file is not
    /// written), every level's tiles over them follow (decimated), resident pages are
    /// refreshed, and the quadtree follows: exactly when the terrain is resident,
    /// else min/max exactly and errors conservatively
    /// ([`crate::terrain::QuadTree::update_region_bounded`]). Returns the level-0
    /// rectangle that may have changed (`None`: the brush misses the terrain); the
    /// picker and a renderer refresh from [`Terrain::take_changed_rects`] and
    /// [`Terrain::take_changed_pages`]. The heights are the same over every source.
    pub fn apply_brush(&mut self, b: &Brush) -> Result<Option<SampleRect>, TerrainError> {
        Ok(self.brush(b, false)?.map(|(r, _)| r))
    }

    /// [`Terrain::apply_brush`], keeping what it replaced in `history` (in its open
    /// stroke, or as a stroke of its own): a resident terrain's samples under the
    /// brush, or the edit-layer tiles, so that [`Terrain::undo`] restores them
    /// exactly on every level.
    pub fn apply_brush_recorded(
        &mut self,
        b: &Brush,
        history: &mut EditHistory,
    ) -> Result<Option<SampleRect>, TerrainError> {
        Ok(self.brush(b, true)?.map(|(r, replaced)| {
            match replaced {
                Replaced::Tiles(t) => history.record_tiles(r, t),
                Replaced::Samples(s) => history.record_samples(r, s),
            }
            r
        }))
    }

    /// Apply `b`; the rectangle and what the write replaced (for a resident terrain,
    /// the samples under it when `keep`, else nothing).
    fn brush(
        &mut self,
        b: &Brush,
        keep: bool,
    ) -> Result<Option<(SampleRect, Replaced)>, TerrainError> {
        let info = self.edits.info();
        let (dims, spacing) = ((info.width, info.depth), info.spacing);
        let Some((rect, cx, cz, rs)) = footprint_on(self.origin, spacing, dims, b)? else {
            return Ok(None);
        };
        let mut f = Footprint {
            rect,
            cx,
            cz,
            rs,
            target: 0.0,
        };
        let mut rr = read_rect(&f, dims);
        if let BrushKind::Flatten { target } = b.kind {
            // The height under the centre, from the cell around it.
            let cell = |c: f64, n: u32| (c.floor().max(0.0) as u32).min(n - 2);
            let (ix, iz) = (cell(cx, dims.0), cell(cz, dims.1));
            rr = SampleRect {
                x0: rr.x0.min(ix),
                z0: rr.z0.min(iz),
                x1: rr.x1.max(ix + 1),
                z1: rr.z1.max(iz + 1),
            };
            f.target = match target {
                Some(t) => t,
                None => {
                    let win = read_cached(&mut self.cache, &self.edits, rr)?;
                    let sp = spacing as f64;
                    let o =
                        self.origin + glam::DVec3::new(rr.x0 as f64 * sp, 0.0, rr.z0 as f64 * sp);
                    let hf =
                        Heightfield::new(rr.x1 - rr.x0 + 1, rr.z1 - rr.z0 + 1, spacing, o, win)
                            .map_err(|e| StreamError::InvalidParameter(e.to_string()))?;
                    hf.height_bilinear(
                        ((cx - rr.x0 as f64) * sp) as f32,
                        ((cz - rr.z0 as f64) * sp) as f32,
                    )
                }
            };
        }
        if let Some(res) = self.edits.resident().cloned() {
            // In place, as a plain heightfield is edited: the same arithmetic on the
            // whole grid gives the same samples as on a window of it.
            let old = {
                let mut hf = res.heightfield_mut();
                let w = hf.width() as usize;
                let mut old = Vec::new();
                if keep {
                    old.reserve(rect.sample_count() as usize);
                    for z in rect.z0..=rect.z1 {
                        old.extend_from_slice(&hf.row(z)[rect.x0 as usize..=rect.x1 as usize]);
                    }
                }
                apply_window(hf.heights_mut(), w, (0, 0), dims, &f, b);
                old
            };
            let keys = self.edits.tiles_over(rect);
            self.after_edit(rect, 0.0, keys)?;
            return Ok(Some((rect, Replaced::Samples(old))));
        }
        let stride = (rr.x1 - rr.x0 + 1) as usize;
        let mut win = read_cached(&mut self.cache, &self.edits, rr)?;
        let at = |x: u32, z: u32| (z - rr.z0) as usize * stride + (x - rr.x0) as usize;
        let before: Vec<f32> = (rect.z0..=rect.z1)
            .flat_map(|z| win[at(rect.x0, z)..=at(rect.x1, z)].to_vec())
            .collect();
        apply_window(&mut win, stride, (rr.x0, rr.z0), dims, &f, b);
        let after: Vec<f32> = (rect.z0..=rect.z1)
            .flat_map(|z| win[at(rect.x0, z)..=at(rect.x1, z)].to_vec())
            .collect();
        let delta = max_change(&before, &after);
        let written = self.edits.write_rect(rect, &after)?;
        self.after_edit(rect, delta, written.keys)?;
        Ok(Some((rect, written.replaced)))
    }

    /// Level 0 with the edits as one heightfield (the source's georeferencing kept),
    /// for a terrain of at most `max_samples` samples (e.g.
    /// [`crate::heightfield::DEFAULT_MAX_SAMPLES`]): saving in another format,
    /// rescaling, rebuilding the quadtree. Errors: a larger terrain (before anything
    /// is allocated), a tile that cannot be read.
    pub fn to_heightfield(&self, max_samples: u64) -> Result<Heightfield, TerrainError> {
        let info = self.edits.info();
        let (w, d) = (info.width, info.depth);
        if w as u64 * d as u64 > max_samples {
            return Err(StreamError::InvalidParameter(format!(
                "{w}×{d} samples is more than the {max_samples} a whole heightfield may hold here"
            ))
            .into());
        }
        let v = self.edits.read_rect(SampleRect {
            x0: 0,
            z0: 0,
            x1: w - 1,
            z1: d - 1,
        })?;
        let mut hf = Heightfield::new(w, d, info.spacing, info.origin, v)
            .map_err(|e| StreamError::InvalidParameter(e.to_string()))?;
        hf.set_geo(info.geo.clone());
        Ok(hf)
    }

    /// Whether there are edits the file does not have (since opening or the last
    /// [`Terrain::save`]).
    pub fn has_unsaved_edits(&self) -> bool {
        self.unsaved
    }

    /// Undo the last stroke of `history` (recorded by
    /// [`Terrain::apply_brush_recorded`]), exactly: every level's tiles go back
    /// to what they were, pages, the quadtree and the change lists follow. Returns the
    /// level-0 rectangle that changed (`None`: nothing to undo).
    pub fn undo(&mut self, history: &mut EditHistory) -> Result<Option<SampleRect>, TerrainError> {
        self.swap_stroke(history, false)
    }

    /// Redo the last undone stroke of `history`; see [`Terrain::undo`].
    pub fn redo(&mut self, history: &mut EditHistory) -> Result<Option<SampleRect>, TerrainError> {
        self.swap_stroke(history, true)
    }

    fn swap_stroke(
        &mut self,
        history: &mut EditHistory,
        redo: bool,
    ) -> Result<Option<SampleRect>, TerrainError> {
        let edits = self.edits.clone();
        let mut keys = Vec::new();
        // How far any sample moved bounds the quadtree's error update: each patch's
        // rectangle read before and after its swap (unbounded if a read fails: the
        // errors are then raised to the maximum, still conservative).
        let mut delta = 0f32;
        let swap = |p: &mut Patch| {
            let r = p.rect();
            if let Some(res) = edits.resident() {
                // In place; the quadtree's update is exact, no bound needed.
                if p.swap_samples(&mut res.heightfield_mut()) {
                    keys.extend(edits.tiles_over(r));
                }
                return;
            }
            let Some(t) = p.tiles_mut() else { return };
            let before = edits.read_rect(r);
            keys.extend(edits.swap_tiles(t));
            delta = match (before, edits.read_rect(r)) {
                (Ok(b), Ok(a)) => delta.max(max_change(&b, &a)),
                _ => f32::INFINITY,
            };
        };
        let rects = if redo {
            history.redo_with(swap)
        } else {
            history.undo_with(swap)
        };
        let Some(rect) = rects.into_iter().reduce(union) else {
            return Ok(None);
        };
        keys.sort_unstable();
        keys.dedup();
        self.after_edit(rect, delta, keys)?;
        Ok(Some(rect))
    }

    /// Follow an edit of `rect` (samples moved by at most `delta`) that changed
    /// `keys`: resident pages, the quadtree, the change lists.
    fn after_edit(
        &mut self,
        rect: SampleRect,
        delta: f32,
        keys: Vec<TileKey>,
    ) -> Result<(), TerrainError> {
        for &k in &keys {
            self.cache.refresh(k);
        }
        let edits = self.edits.clone();
        if let Some(res) = edits.resident() {
            self.tree.update_region(&res.heightfield(), rect);
            self.changed_pages.extend(keys);
            self.note_change(rect);
            return Ok(());
        }
        // Both closures read through the cache, one after the other.
        let cache = std::cell::RefCell::new(&mut self.cache);
        let tree = &mut self.tree;
        let cells = tree.node_cells(0);
        let (w, d) = dims0(&edits);
        tree.update_region_bounded(
            rect,
            delta,
            EXACT_ERROR_WINDOW,
            |n| {
                let (x0, z0) = (n.x * cells, n.z * cells);
                let r = SampleRect {
                    x0,
                    z0,
                    x1: (x0 + cells).min(w - 1),
                    z1: (z0 + cells).min(d - 1),
                };
                let v = read_cached(&mut cache.borrow_mut(), &edits, r)?;
                Ok::<_, StreamError>(
                    v.iter()
                        .fold([f32::INFINITY, f32::NEG_INFINITY], |[lo, hi], &h| {
                            [lo.min(h), hi.max(h)]
                        }),
                )
            },
            |r| read_cached(&mut cache.borrow_mut(), &edits, r),
        )?;
        self.changed_pages.extend(keys);
        self.note_change(rect);
        Ok(())
    }

    /// The change lists after an edit of `rect` (pages already appended).
    fn note_change(&mut self, rect: SampleRect) {
        if self.changed_pages.len() > 1 << 14 {
            self.changed_pages.sort_unstable();
            self.changed_pages.dedup();
        }
        self.changed_rects.push(rect);
        self.unsaved = true;
    }

    /// Pages whose samples changed since the last call (for a renderer's atlas; the
    /// streamed renderer takes them itself).
    pub fn take_changed_pages(&mut self) -> Vec<TileKey> {
        std::mem::take(&mut self.changed_pages)
    }

    /// Level-0 rectangles edited since the last call (for a picker:
    /// `TerrainPicker::update_from`).
    pub fn take_changed_rects(&mut self) -> Vec<SampleRect> {
        std::mem::take(&mut self.changed_rects)
    }
}
