//! The one terrain type, over any [`HeightSource`]: the quadtree (always in memory;
//! for a file, from its sidecar), a [`PageCache`] of the source's tiles, the edit
//! layer, and the per-frame step that selects, asks for the missing pages and draws
//! every node whose pages are not resident from its nearest resident ancestor, so a
//! frame never waits for I/O and never has a hole.
//!
//! A heightfield in memory ([`Terrain::new`]) is the fully resident case: its source is
//! a [`ResidentSource`], which the page cache passes reads through to (no page is
//! copied) and which edits write in place; every frame is its selection.
//!
//! Which pages a node needs: a node of tree level `k` is a grid of every `2ᵏ`-th
//! sample, i.e. source level `s = min(k, coarsest)`; it needs the level-`s` tiles under
//! its samples plus a two-sample border (normals, and the coarser level's normals it
//! morphs into, whose neighbours are two samples away).
//!
//! Fallback: a non-resident node is replaced by the quadrant of its nearest resident
//! ancestor that contains it; every other selected region inside that quadrant is
//! dropped (the ancestor draws it), so the drawn regions still tile the selected area
//! without overlaps. `max_fallback_levels` is how many levels coarser than selected the
//! worst replacement is.
//!
//! This file opens the terrain and runs the frame step; its edits (brushes, undo, what
//! changed) are `edit.rs`, its saves `save.rs`.

use super::brush::BrushError;
use super::context::SelectCtx;
use super::quadtree::QuadTreeError;
use super::quadtree::{NodeId, QuadTree};
use super::quadtree_source::{SourceBuildOptions, SourceTreeError};
use super::select_ranges::LodRanges;
use super::selection::{LodError, LodMode, LodSelection, LodSettings, LodStats};
use super::sidecar::{open_tree, TreeOpenReport};
use crate::fast_hash::{FastMap, FastSet};
use crate::heightfield::{Heightfield, SampleRect};
use crate::stream::{
    EditedSource, HeightSource, HeightsRef, InPlaceLayout, PageCache, PageCacheOptions, PageStats,
    ResidentSource, StreamError, TiffSource, TiffSourceOptions, TileKey,
};
use crate::Camera;
use glam::DVec3;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Slots of the per-frame table of tiles already found resident.
const SEEN_SLOTS: usize = 256;

/// Options of a [`Terrain`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StreamOptions {
    /// Cells per quadtree leaf (power of two, 2..=256; default 32).
    pub leaf_size: u32,
    /// The page cache (budget, pinned levels, loaders).
    pub cache: PageCacheOptions,
    /// Most loaded pages taken in per frame (the upload budget; default 16).
    pub loads_per_frame: usize,
    /// The quadtree build when the sidecar is missing or stale.
    pub build: SourceBuildOptions,
}

impl Default for StreamOptions {
    fn default() -> Self {
        Self {
            leaf_size: 32,
            cache: PageCacheOptions::default(),
            loads_per_frame: 16,
            build: SourceBuildOptions::default(),
        }
    }
}

/// What one [`Terrain::frame`] did. `Copy`, for histories.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct StreamFrameStats {
    /// Nodes the LOD selection chose.
    pub selected: u32,
    /// Nodes drawn after fallback.
    pub drawn: u32,
    /// Selected nodes whose pages were not resident (drawn from an ancestor).
    pub fallback_nodes: u32,
    /// Largest number of levels between a selected node and the ancestor drawn for it.
    pub max_fallback_levels: u32,
    /// Selected nodes with no resident ancestor at all (a hole; 0 while the coarsest
    /// level is pinned).
    pub holes: u32,
    /// Pages taken in this frame.
    pub loads: u32,
    /// Page requests queued this frame.
    pub requested: u32,
    /// LOD selection time, microseconds.
    pub select_us: f64,
    /// Whole step (selection, residency, fallback), microseconds.
    pub frame_us: f64,
    /// The cache's counters after the frame.
    pub pages: PageStats,
}

/// Why a terrain could not be made, opened, flown or edited.
#[derive(Debug, thiserror::Error)]
pub enum TerrainError {
    /// Building the quadtree of a heightfield.
    #[error(transparent)]
    QuadTree(#[from] QuadTreeError),
    /// Reading the source.
    #[error(transparent)]
    Source(#[from] StreamError),
    /// Building or loading its quadtree.
    #[error(transparent)]
    Tree(#[from] SourceTreeError),
    /// The camera or LOD settings of a frame.
    #[error(transparent)]
    Lod(#[from] LodError),
    /// A brush that is not valid.
    #[error(transparent)]
    Brush(#[from] BrushError),
}

/// What [`Terrain::open`] did.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct StreamOpenReport {
    /// How the quadtree was obtained.
    pub tree: TreeOpenReport,
    /// Remarks from opening the source.
    pub warnings: Vec<String>,
    /// Time to open (source, tree, pinned pages), milliseconds.
    pub ms: f64,
}

/// A terrain: heights from any source, its quadtree, residency, edits and saves. See
/// the module docs.
pub struct Terrain {
    pub(super) tree: QuadTree,
    pub(super) cache: PageCache,
    /// The source with the edits over it (what the cache reads).
    pub(super) edits: Arc<EditedSource>,
    /// Pages whose samples changed since the last [`Terrain::take_changed_pages`].
    pub(super) changed_pages: Vec<TileKey>,
    /// Level-0 rectangles edited since the last [`Terrain::take_changed_rects`].
    pub(super) changed_rects: Vec<SampleRect>,
    /// Edits since opening or the last save.
    pub(super) unsaved: bool,
    pub(super) opts: StreamOptions,
    pub(super) origin: DVec3,
    pub(super) coarsest: u32,
    pub(super) selected: LodSelection,
    pub(super) tiles: Vec<TileKey>,
    /// Per-frame residency of nodes already checked.
    pub(super) memo: FastMap<NodeId, bool>,
    /// Tiles found resident this frame: `(frame, tile)` by a hash of the tile.
    pub(super) seen: Vec<(u64, TileKey)>,
    /// Samples per source level (width, depth), and tile size.
    pub(super) level_dims: Vec<(u32, u32)>,
    pub(super) tile_dims: (u32, u32),
    /// Largest geometric error of a node drawn in fallback last frame, metres.
    pub(super) fallback_error: f32,
    /// The file opened (canonical path) and where its tiles are, when it takes saves
    /// in place ([`TiffSource::in_place_layout`]).
    pub(super) file: Option<(PathBuf, InPlaceLayout)>,
    /// What in-place saves last wrote, by tile (other tiles hold the source's samples).
    pub(super) on_disk: FastMap<TileKey, Arc<[f32]>>,
}

impl Terrain {
    /// Open a tiled GeoTIFF: its quadtree from the sidecar (built and saved when
    /// missing or stale), and its pinned levels.
    pub fn open(
        path: impl AsRef<Path>,
        tiff: &TiffSourceOptions,
        opts: &StreamOptions,
    ) -> Result<(Self, StreamOpenReport), TerrainError> {
        let start = Instant::now();
        let path = path.as_ref();
        let src = TiffSource::open(path, tiff)?;
        let mut warnings = src.warnings().to_vec();
        let (tree, tree_rep) = open_tree(path, &src, opts.leaf_size, &opts.build)?;
        // The whole load's warning for implausible heights, from the tree's range.
        let [lo, hi] = tree.min_max(tree.root());
        let oy = src.info().origin.y as f32;
        warnings.extend(crate::stream::implausible_heights(
            None,
            Some((lo + oy, hi + oy)),
        ));
        let in_place = src
            .in_place_layout()
            .and_then(|o| Some((path.canonicalize().ok()?, o)));
        let mut t = Self::from_source(Arc::new(src), tree, opts)?;
        t.file = in_place;
        Ok((
            t,
            StreamOpenReport {
                tree: tree_rep,
                warnings,
                ms: start.elapsed().as_secs_f64() * 1e3,
            },
        ))
    }

    /// The terrain of a heightfield in memory, with a quadtree of `leaf_size`-cell
    /// leaves (a power of two in 2..=256; 32 is a good default: the renderer draws
    /// every node as a `leaf_size × leaf_size` grid patch). Fully resident: see
    /// [`Terrain::resident`].
    pub fn new(hf: Heightfield, leaf_size: u32) -> Result<Self, TerrainError> {
        let tree = QuadTree::build(&hf, leaf_size)?;
        Ok(Self::resident(hf, tree, &StreamOptions::default())?)
    }

    /// `hf` with its quadtree `tree` (built by [`QuadTree::build`], or loaded) as a
    /// fully resident terrain: a [`ResidentSource`] of 256² pages that edits write in
    /// place, under a page cache that holds no copies (every page resident, no loads),
    /// so no frame falls back. `opts`' leaf size is the tree's; its cache options are
    /// not used.
    pub fn resident(
        hf: Heightfield,
        tree: QuadTree,
        opts: &StreamOptions,
    ) -> Result<Self, StreamError> {
        let src = Arc::new(ResidentSource::new(hf, 256)?);
        let mut opts = *opts;
        opts.leaf_size = tree.leaf_size();
        Self::with_edits(Arc::new(EditedSource::over_resident(src)), tree, &opts)
    }

    /// A terrain over any source with its quadtree (built by
    /// [`QuadTree::build_from_source`] or loaded from a sidecar); its tiles are paged
    /// in as frames need them and edits are held in an edit layer over it.
    pub fn from_source(
        src: Arc<dyn HeightSource>,
        tree: QuadTree,
        opts: &StreamOptions,
    ) -> Result<Self, StreamError> {
        Self::with_edits(Arc::new(EditedSource::new(src)), tree, opts)
    }

    /// The one constructor: `edits` (a source under its edit layer) with `tree`.
    fn with_edits(
        edits: Arc<EditedSource>,
        tree: QuadTree,
        opts: &StreamOptions,
    ) -> Result<Self, StreamError> {
        let info = edits.info().clone();
        if tree.cells() != (info.width - 1, info.depth - 1) || tree.spacing() != info.spacing {
            return Err(StreamError::InvalidParameter(format!(
                "a quadtree of {:?} cells at {} m for a {}×{} source at {} m",
                tree.cells(),
                tree.spacing(),
                info.width,
                info.depth,
                info.spacing
            )));
        }
        let cache = PageCache::new(edits.clone(), opts.cache)?;
        Ok(Self {
            tree,
            cache,
            edits,
            changed_pages: Vec::new(),
            changed_rects: Vec::new(),
            unsaved: false,
            opts: *opts,
            origin: info.origin,
            coarsest: info.levels.len() as u32 - 1,
            selected: LodSelection::default(),
            tiles: Vec::new(),
            memo: FastMap::default(),
            seen: vec![
                (
                    u64::MAX,
                    TileKey {
                        level: 0,
                        tx: 0,
                        tz: 0
                    }
                );
                SEEN_SLOTS
            ],
            level_dims: info.levels.iter().map(|l| (l.width, l.depth)).collect(),
            tile_dims: (info.tile_width, info.tile_height),
            fallback_error: 0.0,
            file: None,
            on_disk: FastMap::default(),
        })
    }

    /// The quadtree.
    pub fn tree(&self) -> &QuadTree {
        &self.tree
    }

    /// The heights, when the terrain is resident ([`Terrain::new`],
    /// [`Terrain::resident`]): a read lock on them, edits included. `None` for a
    /// terrain paged from a source (read it with [`Terrain::to_heightfield`] or
    /// through [`Terrain::edits`]).
    pub fn heightfield(&self) -> Option<HeightsRef<'_>> {
        self.edits.resident().map(|r| r.heightfield())
    }

    /// Select the nodes to draw for `camera` from the quadtree alone (a new
    /// allocation; see [`Terrain::select_into`]).
    pub fn select(
        &self,
        camera: &Camera,
        settings: &LodSettings,
    ) -> Result<LodSelection, LodError> {
        let mut out = LodSelection::default();
        self.select_into(camera, settings, &mut out)?;
        Ok(out)
    }

    /// Select into `out` from the quadtree alone, reusing its allocations: the
    /// selection a frame starts from. For a resident terrain it is what
    /// [`Terrain::frame`] draws; a paged one's frame also replaces the nodes whose
    /// pages are missing. On error `out` is left empty.
    pub fn select_into(
        &self,
        camera: &Camera,
        settings: &LodSettings,
        out: &mut LodSelection,
    ) -> Result<(), LodError> {
        self.tree.select_into(self.origin, camera, settings, out)
    }

    /// The source with this terrain's edits over it (what the cache, a picker and a
    /// save read).
    pub fn edits(&self) -> &Arc<EditedSource> {
        &self.edits
    }

    /// Whether the edit layer holds any edited tile (since opening, or until every
    /// edit is undone). Always false for a resident terrain, whose edits are written
    /// into its heights (see [`Terrain::has_unsaved_edits`]).
    pub fn is_edited(&self) -> bool {
        self.edits.edited_tiles() > 0
    }

    /// The page cache.
    pub fn cache(&self) -> &PageCache {
        &self.cache
    }

    /// The page cache, mutable (e.g. [`PageCache::wait_idle`]).
    pub fn cache_mut(&mut self) -> &mut PageCache {
        &mut self.cache
    }

    /// World position of sample (0, 0).
    pub fn origin(&self) -> DVec3 {
        self.origin
    }

    /// The selection of the last frame before fallback.
    pub fn last_selection(&self) -> &LodSelection {
        &self.selected
    }

    /// The largest geometric error (metres) of a node the last frame drew in place of
    /// finer ones (0 when nothing fell back): how far its mesh and its finer
    /// neighbours' can part. The renderer hangs skirts on every node of a frame where
    /// it is above 0.
    pub fn fallback_error(&self) -> f32 {
        self.fallback_error
    }

    /// The source level that holds the samples of tree level `k`.
    pub fn source_level(&self, k: u32) -> u32 {
        k.min(self.coarsest)
    }

    /// The tiles node `n` needs (its samples at [`Terrain::source_level`] plus
    /// a two-sample border), appended to `out`.
    pub fn node_tiles(&self, n: NodeId, out: &mut Vec<TileKey>) {
        let s = self.source_level(n.level as u32);
        let (lw, ld) = self.level_dims[s as usize];
        let (tw, th) = self.tile_dims;
        let (x0, z0, x1, z1) = self.tree.cell_rect(n);
        let lo = |v: u32| (v >> s).saturating_sub(2);
        let hi = |v: u32, n: u32| ((v.div_ceil(1 << s)) + 2).min(n - 1);
        let (ax, bx) = (lo(x0), hi(x1, lw));
        let (az, bz) = (lo(z0), hi(z1, ld));
        for tz in az / th..=bz / th {
            for tx in ax / tw..=bx / tw {
                out.push(TileKey { level: s, tx, tz });
            }
        }
    }

    /// Every page the nodes of `sel` (a frame's output) read, sorted, each once: what a
    /// renderer places in its [`crate::stream::PageAtlas`] for the frame.
    pub fn frame_pages(&self, sel: &LodSelection, out: &mut Vec<TileKey>) {
        out.clear();
        for sn in &sel.nodes {
            self.node_tiles(sn.id, out);
        }
        out.sort_unstable();
        out.dedup();
    }

    /// Whether every tile of `n` is resident; marks them used this frame. Memoized per
    /// frame (ancestors are asked for by many nodes).
    fn node_resident(&mut self, n: NodeId) -> bool {
        if let Some(&r) = self.memo.get(&n) {
            return r;
        }
        let r = self.resident_uncached(n);
        self.memo.insert(n, r);
        r
    }

    fn resident_uncached(&mut self, n: NodeId) -> bool {
        let mut tiles = std::mem::take(&mut self.tiles);
        tiles.clear();
        self.node_tiles(n, &mut tiles);
        let frame = self.cache.frame();
        let mut all = true;
        for &t in &tiles {
            // Neighbouring nodes (the selection's order is depth-first) mostly share
            // tiles: a tile found resident this frame is remembered in a small
            // direct-mapped table and not looked up again.
            let h = (t.tx.wrapping_mul(0x9e37_79b9) ^ t.tz.wrapping_mul(0x85eb_ca6b) ^ t.level)
                as usize
                % SEEN_SLOTS;
            if self.seen[h] == (frame, t) {
                continue;
            }
            let r = self.cache.touch(t);
            if r {
                self.seen[h] = (frame, t);
            }
            all &= r;
        }
        self.tiles = tiles;
        all
    }

    /// Queue the missing tiles of `n`; returns how many requests were queued.
    fn request(&mut self, n: NodeId) -> u32 {
        let mut tiles = std::mem::take(&mut self.tiles);
        tiles.clear();
        self.node_tiles(n, &mut tiles);
        let mut q = 0;
        for &t in &tiles {
            q += self.cache.request(t) as u32;
        }
        self.tiles = tiles;
        q
    }

    /// Replace the non-resident nodes of `sel` by the quadrants of their resident
    /// ancestors in `targets` (see the module docs); writes `out` and its stats.
    fn apply_fallback(
        &mut self,
        sel: &LodSelection,
        keep: &[usize],
        targets: &mut [(NodeId, u8)],
        camera: &Camera,
        settings: &LodSettings,
        out: &mut LodSelection,
    ) -> Result<(), LodError> {
        // Accept fallback regions coarsest first; a region inside an accepted one is
        // already drawn. Regions are at most `coarsest` levels up.
        targets.sort_by(|a, b| b.0.level.cmp(&a.0.level).then(a.cmp(b)));
        let coarsest = targets[0].0.level - 1;
        let mut regions: FastSet<NodeId> = FastSet::default();
        let covered = |regions: &FastSet<NodeId>, mut r: NodeId| loop {
            if regions.contains(&r) {
                return true;
            }
            if r.level >= coarsest {
                return false;
            }
            r = r.parent();
        };
        let mut extra: BTreeMap<NodeId, u8> = BTreeMap::new();
        for &(a, q) in targets.iter() {
            let region = a.child(q);
            if covered(&regions, region) {
                continue;
            }
            regions.insert(region);
            *extra.entry(a).or_default() |= 1 << q;
        }

        out.nodes.clear();
        out.stats = LodStats {
            selected: 0,
            selected_per_level: Default::default(),
            triangles: 0,
            max_pixel_error: 0.0,
            ..sel.stats
        };
        let ctx = SelectCtx::new(&self.tree, self.origin, camera, settings)?;
        for &i in keep {
            let sn = sel.nodes[i];
            let n = sn.id;
            let mut mask = 0u8;
            for q in 0..4u8 {
                if sn.quadrants & (1 << q) == 0 {
                    continue;
                }
                // A leaf's quarters are inside a region exactly when the leaf is.
                let r = if n.level == 0 { n } else { n.child(q) };
                if !covered(&regions, r) {
                    mask |= 1 << q;
                }
            }
            mask |= extra.remove(&n).unwrap_or(0);
            if mask != 0 {
                let rect = self.tree.cell_rect(n);
                let aabb = self.tree.aabb_of(n, rect);
                ctx.push_node(n, rect, &aabb, mask, sn.morph, sn.pixel_error, out);
            }
        }
        let morph = |k: u32| match settings.mode {
            LodMode::ScreenSpaceError => [f32::INFINITY; 2],
            LodMode::Ranges => {
                let view = settings.view_distance.unwrap_or(camera.far);
                LodRanges::new(
                    self.tree.levels(),
                    view,
                    settings.lod_ratio,
                    settings.morph_fraction,
                )
                .morph[k as usize]
            }
        };
        for (a, mask) in extra {
            self.fallback_error = self.fallback_error.max(self.tree.error(a));
            let rect = self.tree.cell_rect(a);
            let aabb = self.tree.aabb_of(a, rect);
            let pe = ctx.pixel_error(a, &aabb);
            ctx.push_node(a, rect, &aabb, mask, morph(a.level as u32), pe, out);
        }
        Ok(())
    }

    /// One frame: select for `camera`, take in finished loads (at most
    /// `loads_per_frame`), request what is missing (coarser levels first) and write the
    /// nodes to draw to `out`: the selection with every non-resident node replaced by
    /// its nearest resident ancestor. `out.stats` counts the drawn nodes (selected,
    /// per level, triangles). Never blocks on I/O.
    pub fn frame(
        &mut self,
        camera: &Camera,
        settings: &LodSettings,
        out: &mut LodSelection,
    ) -> Result<StreamFrameStats, LodError> {
        let start = Instant::now();
        self.cache.begin_frame();
        self.memo.clear();
        self.fallback_error = 0.0;
        let mut sel = std::mem::take(&mut self.selected);
        let r = self
            .tree
            .select_into(self.origin, camera, settings, &mut sel);
        let select_us = start.elapsed().as_secs_f64() * 1e6;
        if let Err(e) = r {
            self.selected = sel;
            out.nodes.clear();
            return Err(e);
        }
        let loads = self.cache.poll(self.opts.loads_per_frame) as u32;
        let mut st = StreamFrameStats {
            selected: sel.nodes.len() as u32,
            select_us,
            loads,
            ..Default::default()
        };
        if self.cache.passes_through() {
            // Resident: every page is there; the frame is the selection.
            out.nodes.clone_from(&sel.nodes);
            out.stats = sel.stats;
            self.selected = sel;
            st.drawn = out.nodes.len() as u32;
            st.pages = self.cache.stats();
            st.frame_us = start.elapsed().as_secs_f64() * 1e6;
            return Ok(st);
        }
        // Residency per selected node; fallback targets (ancestor, quadrant).
        let mut keep = Vec::with_capacity(sel.nodes.len());
        let mut targets: Vec<(NodeId, u8)> = Vec::new();
        let mut wants: Vec<NodeId> = Vec::new();
        let top = self.tree.levels() - 1;
        for (i, sn) in sel.nodes.iter().enumerate() {
            let n = sn.id;
            // Selected nodes are distinct: no memo for them, only for ancestors.
            if self.resident_uncached(n) {
                keep.push(i);
                continue;
            }
            st.fallback_nodes += 1;
            wants.push(n);
            let mut a = n;
            let mut found = None;
            while (a.level as u32) < top {
                let child = a;
                a = a.parent();
                if self.node_resident(a) {
                    found = Some((a, ((child.x & 1) | ((child.z & 1) << 1)) as u8));
                    break;
                }
                wants.push(a);
            }
            match found {
                Some((a, q)) => {
                    st.max_fallback_levels = st.max_fallback_levels.max((a.level - n.level) as u32);
                    targets.push((a, q));
                }
                None => st.holes += 1,
            }
        }
        // Requests: coarser levels first (they shrink the fallback soonest).
        wants.sort_by(|a, b| b.level.cmp(&a.level).then(a.cmp(b)));
        wants.dedup();
        for n in wants {
            st.requested += self.request(n);
        }

        if targets.is_empty() {
            // Everything resident: the selection as it is.
            out.nodes.clone_from(&sel.nodes);
            out.stats = sel.stats;
        } else {
            self.apply_fallback(&sel, &keep, &mut targets, camera, settings, out)?;
        }
        self.selected = sel;
        st.drawn = out.nodes.len() as u32;
        st.pages = self.cache.stats();
        st.frame_us = start.elapsed().as_secs_f64() * 1e6;
        Ok(st)
    }
}
