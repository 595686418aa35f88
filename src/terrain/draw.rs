//! What the terrain pass draws, for every renderer of it: Terrane's own wgpu renderer
//! (`render::TerrainRenderer`) and the Bevy plugin (`terrane_bevy`) build their frames
//! from these, so the same terrain, camera and selection give the same instances, page
//! table and vertex positions on both.
//!
//! - [`PatchMesh`]: the one mesh, a quarter patch of grid vertices with its triangles,
//!   wireframe lines and skirt.
//! - [`PatchInstance`]: one drawn node quadrant (the instance record), built from a
//!   selection by [`patch_instances`].
//! - [`AtlasLayout`]: where a page slot lives in a 2D-array texture of page cells, and
//!   the packed page-table entry the shader reads.
//! - [`place_pages`]: a frame's pages placed in a [`PageAtlas`], uploads handed to the
//!   caller (a GPU write, or a copy into a render world).
//! - [`DrawGlobals`] and [`level_records`]: the uniforms of
//!   [`TERRAIN_VERTEX_WGSL`], the shared vertex stage (page fetches, morphing,
//!   normals, skirts).

use super::{LodSelection, SelectedNode, Terrain};
use crate::stream::{PageAtlas, PageCache, Placed, SourceInfo, TileKey};
use bytemuck::{Pod, Zeroable};
use std::sync::Arc;

/// The terrain pass's shared vertex stage (`shaders/terrain_vertex.wgsl`): the
/// `Globals`, `Levels`, `VsIn` and `VsOut` structs, the page fetches and
/// `terrain_vertex`. A host declares the bindings it reads (`g`, `atlas`, `table`,
/// `levels`, `light_atlas`) in its own groups and adds its entry points; WGSL's
/// module-scope declarations may come in any order, so the host's source and this one
/// are simply joined.
pub const TERRAIN_VERTEX_WGSL: &str = include_str!("../../shaders/terrain_vertex.wgsl");

/// Most levels a paged source may have (the shader's uniform array).
pub const MAX_DRAW_LEVELS: usize = 32;

/// Flag on a grid vertex's X: a skirt vertex, hanging below the edge vertex at the
/// grid position in the low 16 bits.
pub const SKIRT_FLAG: u32 = 1 << 16;

/// The quarter-patch mesh: `(n+1)²` grid vertices `[x, z]`, triangles split along the
/// `(x, z)–(x+1, z+1)` diagonal like the heightfield, the triangle edges as lines, and
/// the skirt: a copy of each edge vertex (flagged [`SKIRT_FLAG`]) and two triangles per
/// edge segment hanging from it, drawn for nodes that can meet T-junctions.
#[derive(Clone, Debug, PartialEq)]
pub struct PatchMesh {
    /// Grid vertices (`[x | flags, z]`), the grid's first, then the skirt's.
    pub vertices: Vec<[u32; 2]>,
    /// Triangle list over the grid vertices.
    pub triangles: Vec<u32>,
    /// Line list of every triangle edge once (the wireframe).
    pub lines: Vec<u32>,
    /// Triangle list of the skirt.
    pub skirt: Vec<u32>,
}

impl PatchMesh {
    /// The quarter patch of `n × n` quads (`n` = leaf size / 2: four instances draw a
    /// node's `leaf × leaf` grid).
    pub fn quarter(n: u32) -> Self {
        let v = |x: u32, z: u32| z * (n + 1) + x;
        let mut vertices: Vec<[u32; 2]> =
            (0..=n).flat_map(|z| (0..=n).map(move |x| [x, z])).collect();
        let mut triangles = Vec::with_capacity(6 * (n * n) as usize);
        let mut lines = Vec::new();
        for z in 0..n {
            for x in 0..n {
                let (a, b, c, d) = (v(x, z), v(x + 1, z), v(x, z + 1), v(x + 1, z + 1));
                triangles.extend_from_slice(&[a, d, b, a, c, d]);
                lines.extend_from_slice(&[a, b, a, c, a, d]);
            }
        }
        for i in 0..n {
            lines.extend_from_slice(&[v(n, i), v(n, i + 1), v(i, n), v(i + 1, n)]);
        }
        let mut skirt = Vec::with_capacity(4 * 6 * n as usize);
        let edges: [&dyn Fn(u32) -> (u32, u32); 4] =
            [&|i| (i, 0), &|i| (i, n), &|i| (0, i), &|i| (n, i)];
        for e in edges {
            let first = vertices.len() as u32;
            for i in 0..=n {
                let (x, z) = e(i);
                vertices.push([x | SKIRT_FLAG, z]);
            }
            for i in 0..n {
                let (a, b) = (e(i), e(i + 1));
                let (a, b) = (v(a.0, a.1), v(b.0, b.1));
                let (sa, sb) = (first + i, first + i + 1);
                skirt.extend_from_slice(&[a, b, sb, a, sb, sa]);
            }
        }
        Self {
            vertices,
            triangles,
            lines,
            skirt,
        }
    }
}

/// One drawn node quadrant: the terrain pass's instance record (32 bytes, `VsIn`'s
/// locations 1–5 in `terrain_vertex.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable, Debug, PartialEq)]
pub struct PatchInstance {
    /// Level-0 sample of the node's min corner (x, z).
    pub node_sample: [u32; 2],
    /// This quadrant's offset within the node's patch, in patch quads.
    pub quadrant: [u32; 2],
    /// Morph start and end distances (m); `f32::MAX` both: no morphing.
    pub morph: [f32; 2],
    /// The node's tree level (a patch quad spans `2^level` samples).
    pub level: u32,
    /// Height (terrain-local m) the node's skirt hangs down to; `f32::MAX`: none.
    pub skirt_floor: f32,
}

/// What [`patch_instances`] needs of the terrain and the look.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PatchParams {
    /// Cells per quadtree leaf.
    pub leaf_size: u32,
    /// Level-0 samples along X and Z.
    pub dims: [u32; 2],
    /// Level-0 sample spacing, metres.
    pub spacing: f32,
    /// Lowest and highest height, terrain-local metres.
    pub height_range: (f32, f32),
    /// Hang an apron under the terrain's outer border, down to below its lowest
    /// height, so the edge never shows sky beneath it (Terrane's game look, the Bevy
    /// plugin).
    pub apron: bool,
}

impl PatchParams {
    /// The parameters of `t` (its tree's leaf size, size, spacing and height range).
    pub fn of(t: &Terrain, apron: bool) -> Self {
        let info = t.cache().source().info();
        let [lo, hi] = t.tree().min_max(t.tree().root());
        Self {
            leaf_size: t.tree().leaf_size(),
            dims: [info.width, info.depth],
            spacing: info.spacing,
            height_range: (lo, hi),
            apron,
        }
    }
}

/// This frame's instances from the drawn nodes, into `out` (cleared first); returns
/// whether some instance has a skirt. Skirts: on every node when `skirt_all` (a frame
/// with fallback nodes, see [`Terrain::fallback_error`]), else on the nodes that do not
/// morph (SSE mode), whose level changes leave T-junctions, and on border nodes with
/// [`PatchParams::apron`]. A skirt hangs each edge vertex down to the node's lowest
/// sample, which closes every crack: where two nodes share an edge, each one's edge
/// heights are samples of that edge or interpolations of them, so they lie within the
/// other node's height range.
pub fn patch_instances<'a>(
    nodes: impl Iterator<Item = &'a SelectedNode>,
    p: &PatchParams,
    skirt_all: bool,
    out: &mut Vec<PatchInstance>,
) -> bool {
    let half = p.leaf_size / 2;
    out.clear();
    let mut skirts = false;
    let apron = p.apron.then(|| {
        let (lo, hi) = p.height_range;
        lo - ((hi - lo) * 0.08).max(p.spacing * 8.0)
    });
    for n in nodes {
        let cells = p.leaf_size << n.id.level;
        let node_sample = [n.id.x * cells, n.id.z * cells];
        let border = node_sample[0] == 0
            || node_sample[1] == 0
            || node_sample[0] + cells >= p.dims[0] - 1
            || node_sample[1] + cells >= p.dims[1] - 1;
        let skirt = skirt_all || !n.morph[0].is_finite() || (border && apron.is_some());
        skirts |= skirt;
        let skirt_floor = match (border, apron) {
            (true, Some(a)) => a,
            _ if skirt => n.min_height,
            _ => f32::MAX,
        };
        for q in 0..4u32 {
            if n.quadrants & (1 << q) == 0 {
                continue;
            }
            out.push(PatchInstance {
                node_sample,
                quadrant: [(q & 1) * half, (q >> 1) * half],
                morph: if n.morph[0].is_finite() {
                    n.morph
                } else {
                    [f32::MAX, f32::MAX]
                },
                level: n.id.level as u32,
                skirt_floor,
            });
        }
    }
    skirts
}

/// Where page slots live in a 2D-array texture: slot `s` in layer `s / per_layer`, at
/// page cell `c = s % per_layer`, i.e. texels `[(c % cols)·tile.0, …)` ×
/// `[(c / cols)·tile.1, …)`. The page table holds that placement packed (cell column
/// in bits 0–9, cell row in bits 10–19, layer in bits 20–31; `u32::MAX` for no slot),
/// so a fetch does no division for it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AtlasLayout {
    /// Samples per page along X and Z.
    pub tile: (u32, u32),
    /// Page cells per row of a layer.
    pub cols: u32,
    /// Rows of page cells per layer.
    pub rows: u32,
    /// Page cells per layer.
    pub per_layer: u32,
    /// Layers.
    pub layers: u32,
}

impl AtlasLayout {
    /// The layout of `slots` pages of `tile` samples in layers of at most `max_side`
    /// texels a side and at most `max_layers` layers (a device's limits).
    ///
    /// Errors (as text naming the sizes): a tile wider than `max_side`, more slots
    /// than the layers hold.
    pub fn new(
        tile: (u32, u32),
        slots: u32,
        max_side: u32,
        max_layers: u32,
    ) -> Result<Self, String> {
        let (tw, th) = tile;
        if tw == 0 || th == 0 || tw > max_side || th > max_side {
            return Err(format!(
                "{tw}×{th} tiles exceed this device's {max_side}-texel texture side"
            ));
        }
        let slots = slots.max(1);
        // At most 1024 page cells per side and 4095 layers (the packed table entry).
        let (max_cols, max_rows) = ((max_side / tw).min(1024), (max_side / th).min(1024));
        let cols = max_cols.min(slots);
        let rows = max_rows.min(slots.div_ceil(cols));
        let per_layer = cols * rows;
        let layers = slots.div_ceil(per_layer);
        if layers > max_layers.min(4095) {
            return Err(format!(
                "{slots} pages of {tw}×{th} need {layers} texture layers; this device has {}",
                max_layers.min(4095)
            ));
        }
        Ok(Self {
            tile,
            cols,
            rows,
            per_layer,
            layers,
        })
    }

    /// Texture size: width, height, layers.
    pub fn extent(&self) -> [u32; 3] {
        [
            self.cols * self.tile.0,
            self.rows * self.tile.1,
            self.layers,
        ]
    }

    /// Texel origin (x, y) and layer of `slot`.
    pub fn slot_origin(&self, slot: u32) -> [u32; 3] {
        let c = slot % self.per_layer;
        [
            (c % self.cols) * self.tile.0,
            (c / self.cols) * self.tile.1,
            slot / self.per_layer,
        ]
    }

    /// The page-table entry of `slot` (see the type's docs); `PageAtlas::ABSENT`
    /// stays `u32::MAX`.
    pub fn packed(&self, slot: u32) -> u32 {
        if slot == PageAtlas::ABSENT {
            return u32::MAX;
        }
        let c = slot % self.per_layer;
        (c % self.cols) | ((c / self.cols) << 10) | ((slot / self.per_layer) << 20)
    }

    /// The packed entries of `atlas`'s table in `range` (what changed, see
    /// [`PageAtlas::take_changed`]).
    pub fn packed_table(&self, atlas: &PageAtlas, range: std::ops::Range<usize>) -> Vec<u32> {
        atlas.table()[range]
            .iter()
            .map(|&s| self.packed(s))
            .collect()
    }
}

/// One source level as the shader reads it: its first entry in the page table, tiles
/// along X, samples along X and Z.
pub fn level_records(info: &SourceInfo, atlas: &PageAtlas) -> [[u32; 4]; MAX_DRAW_LEVELS] {
    let mut lv = [[0u32; 4]; MAX_DRAW_LEVELS];
    for ((g, l), &off) in lv.iter_mut().zip(&info.levels).zip(atlas.level_offsets()) {
        *g = [off, l.tiles_x, l.width, l.depth];
    }
    lv
}

/// The uniforms of `terrain_vertex.wgsl` (`Globals`; 160 bytes). Positions are
/// terrain-local metres (sample (0, 0) at the origin, height 0 at `origin.y`).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable, Debug, PartialEq)]
pub struct DrawGlobals {
    /// Clip from terrain-local (column-major).
    pub view_proj: [[f32; 4]; 4],
    /// xyz: the camera the morph distances are measured from, terrain-local.
    pub camera: [f32; 4],
    /// xyz: unit vector towards the light of the debug look.
    pub light: [f32; 4],
    /// x: sample spacing (m), y: lowest height, z: highest height, w: morph on (1).
    pub params: [f32; 4],
    /// x, y: level-0 samples along X and Z; z: debug mode (0 shaded, 1 LOD colours);
    /// w: the coarsest source level.
    pub dims: [u32; 4],
    /// x, y: samples per page along X and Z; z, w: their log2 when both are powers of
    /// two (0: not).
    pub pages: [u32; 4],
    /// x: pixels per metre at 1 m; y: quarter-patch side in grid quads; z: wireframe
    /// fade (1 on); w: unused.
    pub extra: [f32; 4],
}

impl DrawGlobals {
    /// The `pages` field for pages of `tile` samples.
    pub fn page_dims(tile: (u32, u32)) -> [u32; 4] {
        let log2 = |v: u32| {
            if v.is_power_of_two() {
                v.trailing_zeros()
            } else {
                0
            }
        };
        [tile.0, tile.1, log2(tile.0), log2(tile.1)]
    }
}

/// What [`place_pages`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PagePlacement {
    /// Pages the drawn nodes read.
    pub pages: u32,
    /// Pages given a slot and handed to the upload callback.
    pub uploads: u32,
    /// Pages with no slot (atlas full) or no data; their nodes are not drawable.
    pub missing: u32,
}

/// Place the pages of `drawn` (the nodes [`Terrain::frame`] wrote) in `atlas` for a
/// frame: coarsest first, so if the atlas is too small the fine pages are the ones left
/// out. A page not in its slot yet is read from `t`'s cache and handed to `upload`
/// (slot, key, samples, the cache for neighbour reads); one the cache cannot give is
/// dropped and counted missing. `list` is scratch (the frame's page list).
pub fn place_pages(
    atlas: &mut PageAtlas,
    t: &mut Terrain,
    drawn: &LodSelection,
    list: &mut Vec<TileKey>,
    mut upload: impl FnMut(u32, TileKey, &Arc<[f32]>, &mut PageCache),
) -> PagePlacement {
    t.frame_pages(drawn, list);
    let mut pf = PagePlacement {
        pages: list.len() as u32,
        ..Default::default()
    };
    atlas.begin_frame();
    for &key in list.iter().rev() {
        match atlas.place(key) {
            Placed::Resident(_) => {}
            Placed::Upload(slot) => match t.cache_mut().get(key) {
                Some(data) => {
                    upload(slot, key, &data, t.cache_mut());
                    pf.uploads += 1;
                }
                None => {
                    atlas.remove(key);
                    pf.missing += 1;
                }
            },
            Placed::Full => pf.missing += 1,
        }
    }
    pf
}

/// Whether each of `nodes` has every page it reads in `atlas` (after a
/// [`place_pages`] that had pages missing): the nodes to draw.
pub fn drawable_nodes(t: &Terrain, atlas: &PageAtlas, nodes: &[SelectedNode]) -> Vec<bool> {
    let mut tiles = Vec::new();
    nodes
        .iter()
        .map(|n| {
            tiles.clear();
            t.node_tiles(n.id, &mut tiles);
            tiles.iter().all(|&k| atlas.slot(k).is_some())
        })
        .collect()
}

/// The instances of `nodes` (this frame's drawn nodes) into `out`, leaving out the nodes
/// whose pages have no slot when `placed` says some are missing ([`drawable_nodes`]);
/// returns whether some instance has a skirt (see [`patch_instances`]) and how many
/// nodes were left out.
pub fn drawn_instances(
    t: &Terrain,
    atlas: &PageAtlas,
    nodes: &[SelectedNode],
    placed: &PagePlacement,
    p: &PatchParams,
    skirt_all: bool,
    out: &mut Vec<PatchInstance>,
) -> (bool, u32) {
    if placed.missing == 0 {
        return (patch_instances(nodes.iter(), p, skirt_all, out), 0);
    }
    let ok = drawable_nodes(t, atlas, nodes);
    let skipped = ok.iter().filter(|&&o| !o).count() as u32;
    let kept = nodes.iter().zip(&ok).filter(|(_, &o)| o).map(|(n, _)| n);
    (patch_instances(kept, p, skirt_all, out), skipped)
}

/// Slots of a page atlas of at most `atlas_bytes` for the pages of `info` (never more
/// than the source has); an error naming the sizes when that is under 16 pages (or
/// under all of them, for a source with fewer).
pub fn atlas_slots(info: &SourceInfo, atlas_bytes: u64) -> Result<u32, String> {
    let total: u64 = info
        .levels
        .iter()
        .map(|l| l.tiles_x as u64 * l.tiles_z as u64)
        .sum();
    let page_bytes = info.tile_samples() as u64 * 4;
    let slots = (atlas_bytes / page_bytes.max(1)).min(total);
    if slots < 16.min(total) {
        return Err(format!(
            "a page atlas of {atlas_bytes} bytes holds {slots} pages of {page_bytes} bytes: \
             give it at least 16"
        ));
    }
    u32::try_from(slots).map_err(|_| format!("a page atlas of {slots} pages is too many"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quarter_patch_mesh() {
        for n in [1u32, 2, 8, 16] {
            let m = PatchMesh::quarter(n);
            let (v, t, l, sk) = (&m.vertices, &m.triangles, &m.lines, &m.skirt);
            let grid = ((n + 1) * (n + 1)) as usize;
            assert_eq!(v.len(), grid + 4 * (n + 1) as usize);
            assert!(v[..grid].iter().all(|g| g[0] & SKIRT_FLAG == 0));
            assert!(v[grid..].iter().all(|g| g[0] & SKIRT_FLAG != 0));
            // Every skirt triangle joins one edge segment to its copy below.
            assert_eq!(sk.len() as u32, 4 * 6 * n);
            for tri in sk.chunks(3) {
                let below = tri.iter().filter(|&&i| i as usize >= grid).count();
                assert!(below == 1 || below == 2, "{tri:?}");
                for &i in tri {
                    let [x, z] = v[i as usize];
                    let x = x & !SKIRT_FLAG;
                    assert!(x == 0 || x == n || z == 0 || z == n, "{tri:?}");
                }
            }
            assert!(sk.iter().all(|&i| (i as usize) < v.len()));
            assert_eq!(t.len() as u32, 6 * n * n);
            // Edges: 3 per quad plus the far borders; each drawn once.
            assert_eq!(l.len() as u32, 2 * (3 * n * n + 2 * n));
            let mut edges: Vec<(u32, u32)> = l
                .chunks(2)
                .map(|e| (e[0].min(e[1]), e[0].max(e[1])))
                .collect();
            edges.sort_unstable();
            let before = edges.len();
            edges.dedup();
            assert_eq!(edges.len(), before, "n = {n}: an edge twice");
            assert!(t.iter().chain(l).all(|&i| (i as usize) < grid));
        }
    }

    #[test]
    fn atlas_layout_packs_every_slot_once() {
        let l = AtlasLayout::new((64, 32), 37, 256, 8).unwrap();
        assert_eq!((l.cols, l.rows, l.per_layer, l.layers), (4, 8, 32, 2));
        let mut seen = std::collections::HashSet::new();
        for s in 0..37 {
            let [x, y, z] = l.slot_origin(s);
            assert!(x + 64 <= 256 && y + 32 <= 256 && z < 2);
            let e = l.packed(s);
            assert_eq!(
                [(e & 1023) * 64, ((e >> 10) & 1023) * 32, e >> 20],
                [x, y, z]
            );
            assert!(seen.insert(e));
        }
        assert_eq!(l.packed(PageAtlas::ABSENT), u32::MAX);
        assert!(AtlasLayout::new((512, 512), 4, 256, 8).is_err());
        assert!(AtlasLayout::new((64, 64), 1000, 256, 8).is_err());
    }
}
