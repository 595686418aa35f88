//! Draw lists: what a view of a map draws, as one flat list of textured quads
//! ([`TileQuad`]) in painter's order. The GPU tile pass uploads the list as instances
//! and the CPU renderer rasterises the same list, so both draw exactly the same thing.
//!
//! Order: layers bottom to top; in a tile layer, chunks by row then column and tiles
//! row by row (Tiled's right-down order, which is also the correct painter's order for
//! isometric maps and for tile images taller than the grid); in an object layer, file
//! order or, when asked, by the sprite's bottom edge.

use super::map::{ChunkPos, Layer, ObjectShape, Orientation, Tile, TileLayer, TileMap, TilePos};
use super::tileset::Tileset;
use super::visible::{ChunkIndex, ChunkStats};
use crate::math::Aabb2;
use crate::spatial::BroadphaseError;
use glam::Vec2;

/// One textured quad: a tile image placed in the world. 24 bytes, `repr(C)`, uploaded
/// as is by the GPU pass.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TileQuad {
    /// World position of the image's top-left corner, map pixels (y down).
    pub pos: [f32; 2],
    /// Texel of the image's top-left corner in its atlas.
    pub src: [u16; 2],
    /// Image size, texels (= map pixels: tiles are drawn one texel per map pixel).
    pub size: [u16; 2],
    /// Index of the atlas (tileset) in the list the scene was built with.
    pub atlas: u16,
    /// [`FLIP_H`], [`FLIP_V`], [`FLIP_D`] bits.
    pub flags: u16,
    /// Opacity 0..1 (the layer's).
    pub opacity: f32,
}

/// [`TileQuad::flags`]: mirror left-right.
pub const FLIP_H: u16 = 1;
/// [`TileQuad::flags`]: mirror top-bottom.
pub const FLIP_V: u16 = 2;
/// [`TileQuad::flags`]: swap x and y (applied first, as in Tiled).
pub const FLIP_D: u16 = 4;

impl TileQuad {
    /// The world rectangle the quad covers.
    pub fn world_rect(&self) -> Aabb2 {
        let lo = Vec2::from(self.pos);
        Aabb2::new(lo, lo + Vec2::new(self.size[0] as f32, self.size[1] as f32))
    }
}

/// What one prepared frame holds (for the budget panel and `terrane bench tiles`).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct DrawStats {
    /// Non-empty chunks over all tile layers.
    pub chunks: u32,
    /// Chunks the view selected, all layers.
    pub visible_chunks: u32,
    /// Tile quads emitted.
    pub tiles: u32,
    /// Object-layer sprite quads emitted (game sprites made with
    /// [`TileScene::sprite_quad`] are the caller's to count).
    pub sprites: u32,
    /// Quadtree nodes of the chunk indices.
    pub nodes: u32,
    /// Visible tiles skipped because their gid is in no tileset.
    pub unknown_gids: u32,
}

/// Why a scene could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    /// An atlas or tile too large for 16-bit texel coordinates, or tilesets whose gid
    /// ranges overlap.
    #[error("tileset {name}: {message}")]
    Tileset {
        /// The tileset.
        name: String,
        /// Why.
        message: String,
    },
    /// The chunk index refused a layer.
    #[error("chunk index: {0}")]
    Index(#[from] BroadphaseError),
    /// A parameter out of range.
    #[error("bad parameter: {0}")]
    Params(String),
}

/// Whether quad `q` covers part of `view` with positive area (a quad that only
/// touches the view's edge draws no pixel of it).
#[inline]
fn touches(q: &TileQuad, view: &Aabb2) -> bool {
    let r = q.world_rect();
    r.min.x < view.max.x && view.min.x < r.max.x && r.min.y < view.max.y && view.min.y < r.max.y
}

/// Find the tileset of `gid` (sets sorted by `first_gid`).
fn lookup(sets: &[Tileset], gid: u32) -> Option<(usize, u32)> {
    let i = sets
        .partition_point(|s| s.first_gid <= gid)
        .checked_sub(1)?;
    sets[i].local(gid).map(|l| (i, l))
}

#[inline]
fn flags_of(t: Tile) -> u16 {
    (t.flip_h as u16 * FLIP_H) | (t.flip_v as u16 * FLIP_V) | (t.flip_d as u16 * FLIP_D)
}

/// The prototype of local tile `local` of `set` (shown at `time_ms`).
fn proto(set: &Tileset, atlas: u16, local: u32, map_th: u32, time_ms: u64) -> Proto {
    match set.pixel_rect(set.frame_at(local, time_ms)) {
        Some((sx, sy, sw, sh)) => Proto {
            src: [sx as u16, sy as u16],
            size: [sw as u16, sh as u16],
            atlas,
            dy: map_th as f32 - sh as f32,
            valid: true,
        },
        None => Proto::default(),
    }
}

/// The quad of `tile` drawn with its image's top-left at world `(x, y)`, or `None` when
/// the gid is in no tileset. `order` maps an atlas index in `sets` back to the caller's.
fn quad_at(
    sets: &[Tileset],
    order: &[u16],
    t: Tile,
    x: f32,
    y: f32,
    time_ms: u64,
    opacity: f32,
) -> Option<TileQuad> {
    let (i, local) = lookup(sets, t.gid)?;
    let set = &sets[i];
    let (sx, sy, sw, sh) = set.pixel_rect(set.frame_at(local, time_ms))?;
    Some(TileQuad {
        pos: [x, y],
        src: [sx as u16, sy as u16],
        size: [sw as u16, sh as u16],
        atlas: order[i],
        flags: flags_of(t),
        opacity,
    })
}

/// What a tile of one gid draws, looked up once per gid (animated gids are refreshed
/// each frame): the atlas rectangle, atlas index and the vertical offset of its image.
#[derive(Clone, Copy, Debug, Default)]
struct Proto {
    src: [u16; 2],
    size: [u16; 2],
    atlas: u16,
    /// `map.tile_height − image height`: images are bottom-aligned to the footprint.
    dy: f32,
    valid: bool,
}

/// Largest gid table kept (entries of 20 bytes); maps with larger gids use the sorted
/// tileset search per tile.
const MAX_GID_TABLE: u32 = 1 << 20;

/// Quads of the tiles of chunk `c` of `layer` that touch `view`, row by row. For
/// orthogonal maps only the chunk's rows and columns that can reach the view are
/// visited.
#[allow(clippy::too_many_arguments)]
fn chunk_quads(
    map: &TileMap,
    layer: &TileLayer,
    c: ChunkPos,
    protos: &[Proto],
    fallback: &dyn Fn(Tile) -> Option<Proto>,
    reach: Vec2,
    view: &Aabb2,
    out: &mut Vec<TileQuad>,
    stats: &mut DrawStats,
) {
    let Some(ch) = layer.chunk(c) else { return };
    let n = layer.chunk_size();
    let (tw, th) = (map.tile_width as f32, map.tile_height as f32);
    let (bx, by) = (c.x as i64 * n as i64, c.y as i64 * n as i64);
    // Rows and columns of this chunk that can touch the view (orthogonal maps).
    let (c0, c1, r0, r1) = match map.orientation {
        Orientation::Orthogonal => {
            // Columns x with x·tw < max.x and x·tw + w > min.x; rows likewise (images
            // reach `reach` further right and up). Rounding can only widen the range by
            // one; the border rows and columns are tested exactly below.
            let col = |x: f32| (x / tw).floor() as i64 - bx;
            let row = |y: f32| (y / th).floor() as i64 - by;
            (
                col(view.min.x - reach.x).clamp(0, n as i64),
                (col(view.max.x) + 1).clamp(0, n as i64),
                row(view.min.y).clamp(0, n as i64),
                (row(view.max.y + reach.y) + 1).clamp(0, n as i64),
            )
        }
        Orientation::Isometric => (0, n as i64, 0, n as i64),
    };
    let tiles = ch.tiles();
    // Tiles strictly inside the visited rows and columns always touch the view when
    // images match the grid (no reach); only the border rows and columns are tested.
    let test_all = reach != Vec2::ZERO || map.orientation != Orientation::Orthogonal;
    for r in r0..r1 {
        let row = &tiles[(r as usize * n as usize)..((r as usize + 1) * n as usize)];
        let edge_row = test_all || r == r0 || r == r1 - 1;
        for col in c0..c1 {
            let t = row[col as usize];
            if t.gid == 0 {
                continue;
            }
            let pr = match protos.get(t.gid as usize) {
                Some(p) if p.valid => *p,
                _ => match (protos.is_empty(), fallback(t)) {
                    (true, Some(p)) => p,
                    _ => {
                        stats.unknown_gids += 1;
                        continue;
                    }
                },
            };
            let (wx, wy) = match map.orientation {
                Orientation::Orthogonal => ((bx + col) as f32 * tw, (by + r) as f32 * th),
                Orientation::Isometric => map.tile_to_world(TilePos {
                    x: (bx + col) as i32,
                    y: (by + r) as i32,
                }),
            };
            let q = TileQuad {
                pos: [wx, wy + pr.dy],
                src: pr.src,
                size: pr.size,
                atlas: pr.atlas,
                flags: flags_of(t),
                opacity: layer.opacity,
            };
            if (edge_row || col == c0 || col == c1 - 1) && !touches(&q, view) {
                continue;
            }
            out.push(q);
            stats.tiles += 1;
        }
    }
}

/// World box a chunk's tile images can cover: its footprint, widened by `reach`
/// (how far images taller or wider than the grid extend up and right), in pixels.
fn chunk_box(map: &TileMap, n: u32, c: ChunkPos, reach: Vec2) -> Aabb2 {
    let (tw, th) = (map.tile_width as f32, map.tile_height as f32);
    let (x0, y0) = (c.x as i64 * n as i64, c.y as i64 * n as i64);
    let (x1, y1) = (x0 + n as i64 - 1, y0 + n as i64 - 1);
    let (lo, hi) = match map.orientation {
        Orientation::Orthogonal => (
            Vec2::new(x0 as f32 * tw, y0 as f32 * th),
            Vec2::new((x1 + 1) as f32 * tw, (y1 + 1) as f32 * th),
        ),
        Orientation::Isometric => {
            let half = Vec2::new(tw * 0.5, th * 0.5);
            let f = |x: i64, y: i64| Vec2::new((x - y) as f32, (x + y) as f32) * half;
            let (l, r, t, b) = (f(x0, y1), f(x1, y0), f(x0, y0), f(x1, y1));
            (Vec2::new(l.x, t.y), Vec2::new(r.x + tw, b.y + th))
        }
    };
    Aabb2::new(
        Vec2::new(lo.x, lo.y - reach.y),
        Vec2::new(hi.x + reach.x, hi.y),
    )
}

/// A map ready to draw: its tilesets (sorted by gid) and one chunk index per tile
/// layer. [`TileScene::prepare`] fills a frame's draw list.
pub struct TileScene {
    /// The map. After changing a tile layer's chunks call [`TileScene::reindex`].
    pub map: TileMap,
    sets: Vec<Tileset>,
    /// `order[i]`: the caller's atlas index of `sets[i]`.
    order: Vec<u16>,
    indices: Vec<Option<ChunkIndex>>,
    reach: Vec2,
    /// By gid (empty when the gids are too large for a table).
    protos: Vec<Proto>,
    /// Animated gids: `(gid, set index, local id)`.
    animated: Vec<(u32, usize, u32)>,
    /// Sort object-layer sprites by their bottom edge (y) instead of file order.
    pub sort_sprites_by_y: bool,
}

impl TileScene {
    /// A scene over `map` drawn with `tilesets` (atlas `i` of every quad is
    /// `tilesets[i]`). Errors on atlases over 65 535 pixels or overlapping gid ranges.
    pub fn new(map: TileMap, tilesets: &[Tileset]) -> Result<Self, SceneError> {
        let mut idx: Vec<usize> = (0..tilesets.len()).collect();
        idx.sort_by_key(|&i| tilesets[i].first_gid);
        if tilesets.len() > u16::MAX as usize {
            return Err(SceneError::Tileset {
                name: String::new(),
                message: "more than 65 535 tilesets".into(),
            });
        }
        let sets: Vec<Tileset> = idx.iter().map(|&i| tilesets[i].clone()).collect();
        for (k, s) in sets.iter().enumerate() {
            if s.image_width > u16::MAX as u32 || s.image_height > u16::MAX as u32 {
                return Err(SceneError::Tileset {
                    name: s.name.clone(),
                    message: format!(
                        "atlas {}×{} is over 65 535 pixels",
                        s.image_width, s.image_height
                    ),
                });
            }
            if let Some(next) = sets.get(k + 1) {
                if (s.first_gid as u64 + s.tile_count() as u64) > next.first_gid as u64 {
                    return Err(SceneError::Tileset {
                        name: s.name.clone(),
                        message: format!("its gids overlap tileset {}", next.name),
                    });
                }
            }
        }
        let reach = sets.iter().fold(Vec2::ZERO, |r, s| {
            r.max(Vec2::new(
                s.tile_width.saturating_sub(map.tile_width) as f32,
                s.tile_height.saturating_sub(map.tile_height) as f32,
            ))
        });
        let order: Vec<u16> = idx.iter().map(|&i| i as u16).collect();
        let th = map.tile_height;
        let max_gid = sets
            .iter()
            .map(|s| s.first_gid as u64 + s.tile_count() as u64)
            .max()
            .unwrap_or(0);
        let mut protos = Vec::new();
        let mut animated = Vec::new();
        if max_gid <= MAX_GID_TABLE as u64 {
            protos = vec![Proto::default(); max_gid as usize + 1];
            for (si, set) in sets.iter().enumerate() {
                for local in 0..set.tile_count() {
                    let gid = set.first_gid + local;
                    protos[gid as usize] = proto(set, order[si], local, th, 0);
                    if set.is_animated(local) {
                        animated.push((gid, si, local));
                    }
                }
            }
        }
        let mut scene = Self {
            map,
            order,
            sets,
            indices: Vec::new(),
            reach,
            protos,
            animated,
            sort_sprites_by_y: false,
        };
        scene.reindex()?;
        Ok(scene)
    }

    /// Rebuild the chunk indices (after tile layers gained or lost chunks).
    pub fn reindex(&mut self) -> Result<(), SceneError> {
        self.indices = self
            .map
            .layers
            .iter()
            .map(|l| match l {
                Layer::Tiles(t) => {
                    let n = t.chunk_size();
                    let boxes: Vec<(ChunkPos, Aabb2)> = t
                        .chunks()
                        .map(|(c, _)| (c, chunk_box(&self.map, n, c, self.reach)))
                        .collect();
                    ChunkIndex::from_boxes(&boxes).map(Some)
                }
                Layer::Objects { .. } => Ok(None),
            })
            .collect::<Result<_, _>>()?;
        Ok(())
    }

    /// Tilesets sorted by `first_gid`.
    pub fn tilesets(&self) -> &[Tileset] {
        &self.sets
    }

    /// Chunk index stats of tile layer `i` (None for object layers).
    pub fn layer_stats(&self, i: usize) -> Option<ChunkStats> {
        self.indices.get(i)?.as_ref().map(|x| x.stats())
    }

    /// Replace `out` with the quads a view of world rectangle `view` (map pixels)
    /// draws at `time_ms` (animations), in painter's order.
    pub fn prepare(
        &mut self,
        view: Aabb2,
        time_ms: u64,
        out: &mut Vec<TileQuad>,
    ) -> Result<DrawStats, SceneError> {
        out.clear();
        let th = self.map.tile_height;
        for &(gid, si, local) in &self.animated {
            self.protos[gid as usize] = proto(&self.sets[si], self.order[si], local, th, time_ms);
        }
        let (sets, order) = (&self.sets, &self.order);
        let fallback = |t: Tile| {
            let (si, local) = lookup(sets, t.gid)?;
            Some(proto(&sets[si], order[si], local, th, time_ms))
        };
        let mut stats = DrawStats::default();
        let mut vis = Vec::new();
        for (li, layer) in self.map.layers.iter().enumerate() {
            match layer {
                Layer::Tiles(l) => {
                    let Some(Some(index)) = self.indices.get_mut(li) else {
                        continue;
                    };
                    stats.chunks += index.stats().chunks;
                    stats.nodes += index.stats().nodes;
                    if !l.visible || l.opacity <= 0.0 {
                        continue;
                    }
                    index.visible_into(view, l, &mut vis)?;
                    vis.sort_unstable_by_key(|c| (c.y, c.x));
                    stats.visible_chunks += vis.len() as u32;
                    for &c in &vis {
                        chunk_quads(
                            &self.map,
                            l,
                            c,
                            &self.protos,
                            &fallback,
                            self.reach,
                            &view,
                            out,
                            &mut stats,
                        );
                    }
                }
                Layer::Objects { objects, .. } => {
                    let start = out.len();
                    for o in objects {
                        if let (ObjectShape::Tile(tile), true) = (&o.shape, o.visible) {
                            match quad_at(&self.sets, &self.order, *tile, o.x, o.y, time_ms, 1.0) {
                                Some(q) if touches(&q, &view) => out.push(q),
                                Some(_) => {}
                                None => stats.unknown_gids += 1,
                            }
                        }
                    }
                    if self.sort_sprites_by_y {
                        sort_by_bottom(&mut out[start..]);
                    }
                    stats.sprites += (out.len() - start) as u32;
                }
            }
        }
        Ok(stats)
    }

    /// The quad of a sprite showing `tile` with its image's top-left at world `(x, y)`
    /// (None when the gid is in no tileset); for game sprites drawn over the map.
    pub fn sprite_quad(&self, tile: Tile, x: f32, y: f32, time_ms: u64) -> Option<TileQuad> {
        quad_at(&self.sets, &self.order, tile, x, y, time_ms, 1.0)
    }
}

/// Sort quads by their bottom edge, stable (equal bottoms keep their order): the
/// usual "sort by y" for top-down sprites.
pub fn sort_by_bottom(quads: &mut [TileQuad]) {
    quads.sort_by(|a, b| (a.pos[1] + a.size[1] as f32).total_cmp(&(b.pos[1] + b.size[1] as f32)));
}

/// Sort game sprites by layer, then by bottom edge within a layer (stable: equal keys
/// keep their order), and return the quads in that order in `out` (cleared first):
/// the sprite pass's "sorted by layer then y".
pub fn sort_sprites(sprites: &mut [(i32, TileQuad)], out: &mut Vec<TileQuad>) {
    sprites.sort_by(|(la, a), (lb, b)| {
        la.cmp(lb)
            .then((a.pos[1] + a.size[1] as f32).total_cmp(&(b.pos[1] + b.size[1] as f32)))
    });
    out.clear();
    out.extend(sprites.iter().map(|(_, q)| *q));
}

/// The brute-force draw list of `map`'s tile layers for `view`: every tile in the
/// view's tile range, no index. The reference [`TileScene::prepare`] is tested against,
/// and what the CPU renderer draws. Object-layer sprites are included in file order.
pub fn quads_in_range(
    map: &TileMap,
    tilesets: &[Tileset],
    view: Aabb2,
    time_ms: u64,
    out: &mut Vec<TileQuad>,
) -> DrawStats {
    out.clear();
    let mut idx: Vec<usize> = (0..tilesets.len()).collect();
    idx.sort_by_key(|&i| tilesets[i].first_gid);
    let sets: Vec<Tileset> = idx.iter().map(|&i| tilesets[i].clone()).collect();
    let order: Vec<u16> = idx.iter().map(|&i| i as u16).collect();
    let extra = sets
        .iter()
        .map(|s| {
            s.tile_height
                .max(s.tile_width)
                .div_ceil(map.tile_height.min(map.tile_width))
        })
        .max()
        .unwrap_or(1) as i32
        * 2
        + 1;
    let (lo, hi) = map.tile_range(view.min.x, view.min.y, view.max.x, view.max.y, extra);
    let mut stats = DrawStats::default();
    let th = map.tile_height as f32;
    for layer in &map.layers {
        match layer {
            Layer::Tiles(l) => {
                if !l.visible || l.opacity <= 0.0 {
                    continue;
                }
                // (Both low ends widened too: an isometric tile's quad reaches past its
                // diamond, so a quad can touch the view when the diamond does not.)
                for ty in lo.y.saturating_sub(extra)..=hi.y {
                    for tx in lo.x.saturating_sub(extra)..=hi.x {
                        let t = l.get(TilePos { x: tx, y: ty });
                        if t.is_empty() {
                            continue;
                        }
                        if lookup(&sets, t.gid).is_none() {
                            stats.unknown_gids += 1;
                            continue;
                        }
                        let (wx, wy) = map.tile_to_world(TilePos { x: tx, y: ty });
                        if let Some(mut q) = quad_at(&sets, &order, t, wx, wy, time_ms, l.opacity) {
                            // Images are bottom-aligned to the footprint (each by its own
                            // height in an image collection).
                            q.pos[1] += th - q.size[1] as f32;
                            if touches(&q, &view) {
                                out.push(q);
                                stats.tiles += 1;
                            }
                        }
                    }
                }
            }
            Layer::Objects { objects, .. } => {
                for o in objects {
                    if let (ObjectShape::Tile(tile), true) = (&o.shape, o.visible) {
                        if let Some(q) = quad_at(&sets, &order, *tile, o.x, o.y, time_ms, 1.0) {
                            if touches(&q, &view) {
                                out.push(q);
                                stats.sprites += 1;
                            }
                        }
                    }
                }
            }
        }
    }
    stats
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn key(q: &TileQuad) -> (u32, u32, [u16; 2], [u16; 2], u16, u16, u32) {
        (
            q.pos[0].to_bits(),
            q.pos[1].to_bits(),
            q.src,
            q.size,
            q.atlas,
            q.flags,
            q.opacity.to_bits(),
        )
    }

    /// A random map over two tilesets (one with tall and wide images), some tiles
    /// outside every set.
    fn random_map(rng: &mut SplitMix64, orientation: Orientation) -> (TileMap, Vec<Tileset>) {
        let mut map = TileMap::new(16, 8, 8).unwrap();
        map.orientation = orientation;
        let sets = vec![
            Tileset::new("tall", 20, (24, 20), 1, 2, (100, 90)).unwrap(),
            Tileset::new("base", 1, (16, 8), 0, 0, (64, 32)).unwrap(),
        ];
        for li in 0..3 {
            let i = map.add_tile_layer(format!("l{li}"));
            let l = map.tile_layer_mut(i).unwrap();
            l.opacity = [1.0, 0.5, 0.25][li];
            for _ in 0..800 {
                let p = TilePos {
                    x: rng.range_u32(0, 120) as i32 - 60,
                    y: rng.range_u32(0, 120) as i32 - 60,
                };
                let gid = match rng.range_u32(0, 10) {
                    0 => 999,
                    1..=3 => rng.range_u32(20, 32),
                    _ => rng.range_u32(1, 17),
                };
                l.set(
                    p,
                    Tile {
                        gid,
                        flip_h: rng.next_f64() < 0.3,
                        flip_v: rng.next_f64() < 0.3,
                        flip_d: false,
                    },
                );
            }
        }
        map.layers.push(Layer::Objects {
            name: "o".into(),
            objects: (0..40)
                .map(|k| {
                    let (x, y) = (rng.range_f32(-500.0, 500.0), rng.range_f32(-500.0, 500.0));
                    let tile = Tile::new(rng.range_u32(1, 17));
                    crate::tiles::MapObject::sprite(format!("s{k}"), tile, (x, y), (16.0, 16.0))
                })
                .collect(),
        });
        (map, sets)
    }

    #[test]
    fn scene_draws_exactly_the_brute_force_quads() {
        let mut rng = SplitMix64::new(77);
        for orientation in [Orientation::Orthogonal, Orientation::Isometric] {
            let (map, sets) = random_map(&mut rng, orientation);
            let mut scene = TileScene::new(map.clone(), &sets).unwrap();
            let (mut got, mut want) = (Vec::new(), Vec::new());
            for _ in 0..150 {
                let c = Vec2::new(rng.range_f32(-1200.0, 1200.0), rng.range_f32(-900.0, 900.0));
                let half = Vec2::new(rng.range_f32(1.0, 600.0), rng.range_f32(1.0, 400.0));
                let view = Aabb2::new(c - half, c + half);
                let t = rng.range_u32(0, 5000) as u64;
                let s = scene.prepare(view, t, &mut got).unwrap();
                let r = quads_in_range(&map, &sets, view, t, &mut want);
                let mut a: Vec<_> = got.iter().map(key).collect();
                let mut b: Vec<_> = want.iter().map(key).collect();
                a.sort_unstable();
                b.sort_unstable();
                if a != b {
                    let only_a: Vec<_> = a.iter().filter(|x| !b.contains(x)).collect();
                    let only_b: Vec<_> = b.iter().filter(|x| !a.contains(x)).collect();
                    panic!(
                        "{orientation:?} view {view:?}: only in the scene {only_a:?}, only in the brute force {only_b:?}"
                    );
                }
                assert_eq!((s.tiles, s.sprites), (r.tiles, r.sprites));
            }
        }
    }

    #[test]
    fn painter_order_by_rows_within_each_layer() {
        let mut rng = SplitMix64::new(3);
        let (map, sets) = random_map(&mut rng, Orientation::Isometric);
        let mut scene = TileScene::new(map.clone(), &sets).unwrap();
        let mut got = Vec::new();
        let view = Aabb2::new(Vec2::splat(-2000.0), Vec2::splat(2000.0));
        scene.prepare(view, 0, &mut got).unwrap();
        // Every pair of overlapping quads of one layer is drawn in Tiled's order: the
        // one further down (larger x + y, the bottom of its footprint) later.
        // (Layer 0 shares opacity 1 with the object sprites; the other two are checked.)
        for layer_opacity in [0.5f32, 0.25] {
            let qs: Vec<&TileQuad> = got.iter().filter(|q| q.opacity == layer_opacity).collect();
            for (i, a) in qs.iter().enumerate() {
                for b in &qs[i + 1..] {
                    let bottom = |q: &TileQuad| q.pos[1] + q.size[1] as f32;
                    if a.world_rect().overlaps(&b.world_rect()) && (a.pos[0] - b.pos[0]).abs() < 8.0
                    {
                        assert!(bottom(a) <= bottom(b), "{a:?} drawn before {b:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn bad_tilesets_are_refused_and_sprites_sort_by_bottom() {
        let map = TileMap::new(8, 8, 8).unwrap();
        let a = Tileset::new("a", 1, (8, 8), 0, 0, (32, 32)).unwrap();
        let b = Tileset::new("b", 10, (8, 8), 0, 0, (32, 32)).unwrap();
        assert!(matches!(
            TileScene::new(map.clone(), &[a.clone(), b]),
            Err(SceneError::Tileset { .. })
        ));
        let big = Tileset::new("big", 100, (8, 8), 0, 0, (70000, 8)).unwrap();
        assert!(TileScene::new(map.clone(), &[a.clone(), big]).is_err());
        let s = TileScene::new(map, &[a]).unwrap();
        let mut qs: Vec<TileQuad> = [30.0, 10.0, 20.0, 10.0]
            .iter()
            .enumerate()
            .map(|(i, &y)| TileQuad {
                opacity: i as f32,
                ..s.sprite_quad(Tile::new(1), 0.0, y, 0).unwrap()
            })
            .collect();
        sort_by_bottom(&mut qs);
        let order: Vec<f32> = qs.iter().map(|q| q.opacity).collect();
        assert_eq!(order, vec![1.0, 3.0, 2.0, 0.0]);
        // By layer first, then bottom edge, stable.
        let mut layered: Vec<(i32, TileQuad)> = qs
            .iter()
            .enumerate()
            .map(|(i, q)| (if i % 2 == 0 { 1 } else { -1 }, *q))
            .collect();
        let mut out = Vec::new();
        sort_sprites(&mut layered, &mut out);
        let order: Vec<f32> = out.iter().map(|q| q.opacity).collect();
        assert_eq!(order, vec![3.0, 0.0, 1.0, 2.0]);
        assert!(s.sprite_quad(Tile::new(17), 0.0, 0.0, 0).is_none());
    }
}
