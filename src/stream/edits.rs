//! Edits over a source: [`EditedSource`] keeps every tile an edit touched (on every
//! level) in memory over the unchanged source, and reads through it, so the page
//! cache, the picker and a save all see the edited terrain; the source itself is never
//! written.
//!
//! Overviews stay the decimated lattice: an edit of level-0 samples `R` sets level-`k`
//! sample `(i, j)` to the new level-0 sample `(i·2ᵏ, j·2ᵏ)` for every such sample in
//! `R`, patching the level-`k` tiles over `R` (one or a few per level). A GDAL file
//! whose overviews were averaged gets decimated samples where it was edited.
//!
//! Tiles are shared (`Arc`) and replaced, never written in place: a write returns the
//! tile states it replaced ([`TileState`]) and [`EditedSource::swap_tiles`] puts them
//! back, which is how the one undo history ([`crate::terrain::EditHistory`]) undoes
//! a streamed terrain's strokes exactly, on every level.
//!
//! Over a [`ResidentSource`] (the terrain's own heights in memory) there is no tile
//! layer: a write goes into the heightfield in place and returns the samples it
//! replaced ([`Replaced::Samples`]); the overviews, read from level 0, follow.

use super::source::pad_edges;
use super::{HeightSource, ResidentSource, SourceInfo, StreamError, TileKey, TileRead};
use crate::fast_hash::FastMap;
use crate::heightfield::SampleRect;
use std::sync::{Arc, RwLock};

type EditedTiles = FastMap<TileKey, Arc<[f32]>>;

/// Tiles with their samples, sorted by key.
pub(crate) type TileList = Vec<(TileKey, Arc<[f32]>)>;

/// One tile of the edit layer: its key and its samples there (`None`: not edited, the
/// source's samples show). What [`EditedSource::write_rect`] replaced, and what
/// [`EditedSource::swap_tiles`] exchanges.
pub type TileState = (TileKey, Option<Arc<[f32]>>);

/// What an [`EditedSource::write_rect`] replaced, for undo.
#[derive(Clone, Debug)]
pub enum Replaced {
    /// The edit-layer tiles it replaced (all levels), each with its state before
    /// ([`EditedSource::swap_tiles`] puts them back).
    Tiles(Vec<TileState>),
    /// The rectangle's level-0 samples before the write, row-major: the source is
    /// resident and was written in place.
    Samples(Vec<f32>),
}

/// What an [`EditedSource::write_rect`] did.
#[derive(Clone, Debug)]
pub struct Written {
    /// Every tile whose samples the write may have changed (all levels), sorted.
    pub keys: Vec<TileKey>,
    /// What it replaced.
    pub replaced: Replaced,
}

/// A source with edits on top. See the module docs.
pub struct EditedSource {
    base: Arc<dyn HeightSource>,
    /// The base, when it is resident: written in place, no tile layer.
    resident: Option<Arc<ResidentSource>>,
    info: SourceInfo,
    tiles: RwLock<EditedTiles>,
    /// The source's own samples of tiles that a save wrote over in place (read instead
    /// of the source, so the edit layer still means "the source as opened + edits" and
    /// undo past a save goes back to what was there).
    originals: RwLock<EditedTiles>,
}

impl EditedSource {
    /// `base` with no edits.
    pub fn new(base: Arc<dyn HeightSource>) -> Self {
        let info = base.info().clone();
        Self {
            base,
            resident: None,
            info,
            tiles: RwLock::new(FastMap::default()),
            originals: RwLock::new(FastMap::default()),
        }
    }

    /// Edits of a resident source, written into it in place.
    pub fn over_resident(src: Arc<ResidentSource>) -> Self {
        Self {
            resident: Some(src.clone()),
            ..Self::new(src)
        }
    }

    /// The resident source this layer writes in place, if it is over one.
    pub fn resident(&self) -> Option<&Arc<ResidentSource>> {
        self.resident.as_ref()
    }

    /// A copy of this source as it is now (the same base, the edited tiles shared):
    /// later edits of either do not show in the other. What a save on another thread
    /// writes while the terrain goes on being edited.
    pub fn frozen(&self) -> Self {
        if let Some(r) = &self.resident {
            // Written in place: the copy is a copy of the heights.
            let hf = r.heightfield().clone();
            if let Ok(copy) = ResidentSource::new(hf, self.info.tile_width) {
                return Self::over_resident(Arc::new(copy));
            }
        }
        Self {
            base: self.base.clone(),
            resident: None,
            info: self.info.clone(),
            tiles: RwLock::new(self.read().clone()),
            originals: RwLock::new(
                self.originals
                    .read()
                    .unwrap_or_else(|e| e.into_inner())
                    .clone(),
            ),
        }
    }

    /// The unedited source.
    pub fn base(&self) -> &Arc<dyn HeightSource> {
        &self.base
    }

    /// Tiles held edited (all levels).
    pub fn edited_tiles(&self) -> usize {
        self.read().len()
    }

    /// Bytes of the edited tiles.
    pub fn edited_bytes(&self) -> u64 {
        self.edited_tiles() as u64 * self.info.tile_samples() as u64 * 4
    }

    /// Exchange each state of `states` with the edit layer's state of its tile (the
    /// stored samples go in, the layer's come out: calling it twice is a no-op).
    /// Returns the keys whose samples changed, sorted.
    pub fn swap_tiles(&self, states: &mut [TileState]) -> Vec<TileKey> {
        let mut t = self.tiles.write().unwrap_or_else(|e| e.into_inner());
        let mut changed = Vec::with_capacity(states.len());
        for (k, s) in states.iter_mut() {
            let now = match s.take() {
                Some(v) => t.insert(*k, v),
                None => t.remove(k),
            };
            let same = match (&now, t.get(k)) {
                (Some(a), Some(b)) => Arc::ptr_eq(a, b),
                (None, None) => true,
                _ => false,
            };
            if !same {
                changed.push(*k);
            }
            *s = now;
        }
        changed.sort_unstable();
        changed
    }

    fn read(&self) -> std::sync::RwLockReadGuard<'_, EditedTiles> {
        self.tiles.read().unwrap_or_else(|e| e.into_inner())
    }

    /// The samples of tile `key` as edited (the edit layer's tile, or the source's).
    pub fn tile(&self, key: TileKey) -> Result<Arc<[f32]>, StreamError> {
        if let Some(t) = self.read().get(&key) {
            return Ok(t.clone());
        }
        self.base_tile(key)
    }

    /// The source's samples of `key` as opened (before any in-place save).
    fn base_tile(&self, key: TileKey) -> Result<Arc<[f32]>, StreamError> {
        if let Some(t) = self.original(key) {
            return Ok(t);
        }
        let mut buf = vec![0f32; self.info.tile_samples()];
        self.base.read_tile(key, &mut buf)?;
        Ok(buf.into())
    }

    /// The source's samples of `key` from before a save wrote over them, if it did.
    fn original(&self, key: TileKey) -> Option<Arc<[f32]>> {
        let o = self.originals.read().unwrap_or_else(|e| e.into_inner());
        o.get(&key).cloned()
    }

    /// The tiles whose samples now differ from `on_disk` (what the last in-place saves
    /// wrote, by tile; tiles not in it hold the source's samples), with their samples
    /// now: what an in-place save must write, sorted by key.
    pub(crate) fn dirty_against(&self, on_disk: &EditedTiles) -> Result<TileList, StreamError> {
        let tiles = self.read();
        let mut out: TileList = tiles
            .iter()
            .filter(|(k, t)| on_disk.get(k).is_none_or(|d| !Arc::ptr_eq(d, t)))
            .map(|(k, t)| (*k, t.clone()))
            .collect();
        // Saved tiles that an undo took back to the source's samples.
        for (k, d) in on_disk {
            if !tiles.contains_key(k) {
                let t = self.base_tile(*k)?;
                if !Arc::ptr_eq(d, &t) {
                    out.push((*k, t));
                }
            }
        }
        out.sort_unstable_by_key(|e| e.0);
        Ok(out)
    }

    /// Before `keys` are written over in the source's file: keep their source samples
    /// (read now, from the file as it still is).
    pub(crate) fn keep_originals(&self, keys: &[TileKey]) -> Result<(), StreamError> {
        let mut fresh = Vec::new();
        {
            let o = self.originals.read().unwrap_or_else(|e| e.into_inner());
            for &k in keys {
                if !o.contains_key(&k) {
                    let mut buf = vec![0f32; self.info.tile_samples()];
                    self.base.read_tile(k, &mut buf)?;
                    fresh.push((k, Arc::<[f32]>::from(buf)));
                }
            }
        }
        self.originals
            .write()
            .unwrap_or_else(|e| e.into_inner())
            .extend(fresh);
        Ok(())
    }

    /// Level-0 samples `rect` (inclusive), row-major.
    pub fn read_rect(&self, rect: SampleRect) -> Result<Vec<f32>, StreamError> {
        self.read_rect_via(rect, |_| None)
    }

    /// [`EditedSource::read_rect`], taking a tile from `first` where it has it (e.g.
    /// resident pages, which follow every edit).
    pub fn read_rect_via(
        &self,
        rect: SampleRect,
        mut first: impl FnMut(TileKey) -> Option<Arc<[f32]>>,
    ) -> Result<Vec<f32>, StreamError> {
        self.check(rect)?;
        if let Some(r) = &self.resident {
            let hf = r.heightfield();
            let mut out = Vec::with_capacity(rect.sample_count() as usize);
            for z in rect.z0..=rect.z1 {
                out.extend_from_slice(&hf.row(z)[rect.x0 as usize..=rect.x1 as usize]);
            }
            return Ok(out);
        }
        super::gather_rect(
            &self.info,
            (rect.x0, rect.z0, rect.x1, rect.z1),
            |tx, tz| {
                let key = TileKey { level: 0, tx, tz };
                match first(key) {
                    Some(t) => Ok(t),
                    None => self.tile(key),
                }
            },
        )
    }

    fn check(&self, r: SampleRect) -> Result<(), StreamError> {
        if r.x0 > r.x1 || r.z0 > r.z1 || r.x1 >= self.info.width || r.z1 >= self.info.depth {
            return Err(StreamError::InvalidRequest(format!(
                "samples {}..={} × {}..={} of a {}×{} source",
                r.x0, r.x1, r.z0, r.z1, self.info.width, self.info.depth
            )));
        }
        Ok(())
    }

    /// Set level-0 samples `rect` (inclusive) to `values` (row-major) and the
    /// overview samples on their lattice; returns every tile written and what the
    /// write replaced (for undo: the tiles' states, [`EditedSource::swap_tiles`], or
    /// over a resident source the rectangle's samples).
    /// Errors: a rectangle outside the source, a wrong number of values, non-finite
    /// values, or a tile of the source that cannot be read (nothing is changed then).
    pub fn write_rect(&self, rect: SampleRect, values: &[f32]) -> Result<Written, StreamError> {
        self.check(rect)?;
        if values.len() as u64 != rect.sample_count() {
            return Err(StreamError::InvalidParameter(format!(
                "{} values for {} samples",
                values.len(),
                rect.sample_count()
            )));
        }
        if values.iter().any(|v| !v.is_finite()) {
            return Err(StreamError::InvalidParameter(
                "edited heights must be finite".into(),
            ));
        }
        if let Some(r) = &self.resident {
            let mut old = values.to_vec();
            let mut hf = r.heightfield_mut();
            let (w, rw) = (hf.width() as usize, (rect.x1 - rect.x0 + 1) as usize);
            let heights = hf.heights_mut();
            for (i, z) in (rect.z0..=rect.z1).enumerate() {
                let at = z as usize * w + rect.x0 as usize;
                heights[at..at + rw].swap_with_slice(&mut old[i * rw..(i + 1) * rw]);
            }
            return Ok(Written {
                keys: self.tiles_over(rect),
                replaced: Replaced::Samples(old),
            });
        }
        let (tw, th) = (self.info.tile_width, self.info.tile_height);
        let w = rect.x1 - rect.x0 + 1;
        let mut new_tiles: Vec<(TileKey, Arc<[f32]>)> = Vec::new();
        for (level, (lx0, lz0, lx1, lz1)) in self.lattice(rect) {
            let l = self.info.levels[level];
            let step = 1u32 << level;
            for tz in lz0 / th..=lz1 / th {
                for tx in lx0 / tw..=lx1 / tw {
                    let key = TileKey {
                        level: level as u32,
                        tx,
                        tz,
                    };
                    // One copy of the tile, written in place (tiles are shared, never
                    // changed once published): of the edited or kept tile, else read
                    // from the source straight into the new tile.
                    let held = self
                        .read()
                        .get(&key)
                        .cloned()
                        .or_else(|| self.original(key));
                    let mut arc: Arc<[f32]> = match held {
                        Some(t) => Arc::from(&t[..]),
                        None => {
                            let mut a: Arc<[f32]> =
                                std::iter::repeat_n(0f32, self.info.tile_samples()).collect();
                            let buf = Arc::get_mut(&mut a).expect("a fresh tile is unique");
                            self.base.read_tile(key, buf)?;
                            a
                        }
                    };
                    let t = Arc::get_mut(&mut arc).expect("a fresh copy is unique");
                    let (ax, bx) = (lx0.max(tx * tw), lx1.min(tx * tw + tw - 1));
                    let (az, bz) = (lz0.max(tz * th), lz1.min(tz * th + th - 1));
                    for z in az..=bz {
                        let src = (z * step - rect.z0) * w;
                        let dst = (z - tz * th) * tw;
                        for x in ax..=bx {
                            t[(dst + x - tx * tw) as usize] =
                                values[(src + x * step - rect.x0) as usize];
                        }
                    }
                    let (vw, vh) = (
                        (l.width - tx * tw).min(tw) as usize,
                        (l.depth - tz * th).min(th) as usize,
                    );
                    pad_edges(t, tw as usize, th as usize, vw, vh);
                    new_tiles.push((key, arc));
                }
            }
        }
        let mut map = self.tiles.write().unwrap_or_else(|e| e.into_inner());
        let mut replaced: Vec<TileState> = new_tiles
            .into_iter()
            .map(|(k, t)| (k, map.insert(k, t)))
            .collect();
        replaced.sort_unstable_by_key(|e| e.0);
        Ok(Written {
            keys: replaced.iter().map(|t| t.0).collect(),
            replaced: Replaced::Tiles(replaced),
        })
    }

    /// Per level, the samples `(x0, z0, x1, z1)` (inclusive) of that level whose
    /// level-0 positions lie in `rect` (levels with none are left out).
    fn lattice(&self, rect: SampleRect) -> Vec<(usize, (u32, u32, u32, u32))> {
        let mut out = Vec::with_capacity(self.info.levels.len());
        for (level, l) in self.info.levels.iter().enumerate() {
            let step = 1u32 << level;
            let (lx0, lz0) = (rect.x0.div_ceil(step), rect.z0.div_ceil(step));
            let (lx1, lz1) = (
                (rect.x1 / step).min(l.width - 1),
                (rect.z1 / step).min(l.depth - 1),
            );
            if lx0 <= lx1 && lz0 <= lz1 {
                out.push((level, (lx0, lz0, lx1, lz1)));
            }
        }
        out
    }

    /// Every tile (all levels) holding a sample whose level-0 position lies in
    /// `rect`, sorted: what an edit of `rect` changes.
    pub fn tiles_over(&self, rect: SampleRect) -> Vec<TileKey> {
        let (tw, th) = (self.info.tile_width, self.info.tile_height);
        let mut keys = Vec::new();
        for (level, (lx0, lz0, lx1, lz1)) in self.lattice(rect) {
            for tz in lz0 / th..=lz1 / th {
                for tx in lx0 / tw..=lx1 / tw {
                    keys.push(TileKey {
                        level: level as u32,
                        tx,
                        tz,
                    });
                }
            }
        }
        keys.sort_unstable();
        keys
    }
}

impl HeightSource for EditedSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn is_resident(&self) -> bool {
        self.resident.is_some()
    }

    fn shared_tile(&self, key: TileKey) -> Option<Arc<[f32]>> {
        self.read()
            .get(&key)
            .cloned()
            .or_else(|| self.original(key))
    }

    fn read_tile(&self, key: TileKey, out: &mut [f32]) -> Result<TileRead, StreamError> {
        // The edit layer's tile, else the source's as opened (kept when a save wrote
        // over it), else the source.
        let held = self
            .read()
            .get(&key)
            .cloned()
            .or_else(|| self.original(key));
        if let Some(t) = held {
            super::source::check_buffer(&self.info, out)?;
            out.copy_from_slice(&t);
            return Ok(TileRead::default());
        }
        self.base.read_tile(key, out)
    }
}
