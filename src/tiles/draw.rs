//! Draw lists: what a view of a map draws, as one flat list of textured quads
//! ([`TileQuad`]) in painter's order. The GPU tile pass uploads the list as instances
//! and the CPU renderer rasterises the same list, so both draw exactly the same thing.
//!
//! Order: layers bottom to top; in a tile layer, chunks by row then column and tiles
//! row by row (Tiled's right-down order, which is also the correct painter's order for
//! isometric maps and for tile images taller than the grid; on maps staggered along x,
//! each row's upper half-row first, as Tiled draws them); in an object layer, file
//! order or, when asked, by the sprite's bottom edge; an image layer's copies row by
//! row.
//!
//! Each layer is drawn shifted by [`TileMap::layer_shift`] (its offset and parallax)
//! with its opacity and tint; tiles are drawn at their tileset's `tile_offset`.
//!
//! One file on purpose: the scene ([`TileScene::prepare`]), its unindexed twin and the
//! brute-force reference ([`quads_in_range`]) build quads with the same few helpers
//! (placement, object and image quads, culling) and are tested against each other
//! quad for quad; splitting them would export those helpers only to keep them apart.

use super::map::{
    ChunkPos, DrawOrder, ImageLayer, Layer, MapObject, ObjectLayer, ObjectShape, Orientation,
    StaggerAxis, Tile, TileLayer, TileMap, TilePos, NO_TINT,
};
use super::tileset::{FillMode, TileRenderSize, Tileset};
use super::visible::{ChunkIndex, ChunkStats};
use crate::math::Aabb2;
use crate::spatial::BroadphaseError;
use glam::Vec2;

/// One textured quad: a tile image placed in the world, possibly stretched and
/// rotated. 40 bytes, `repr(C)` with no padding (`Pod`), uploaded as is by the GPU
/// passes (Terrane's and the Bevy plugin's).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct TileQuad {
    /// World position of the quad's top-left corner, map pixels (y down); the quad is
    /// rotated about this corner.
    pub pos: [f32; 2],
    /// Texel of the image's top-left corner in its atlas.
    pub src: [u16; 2],
    /// Image size, texels.
    pub size: [u16; 2],
    /// Index of the atlas (tileset) in the list the scene was built with.
    pub atlas: u16,
    /// [`FLIP_H`], [`FLIP_V`], [`FLIP_D`] bits.
    pub flags: u16,
    /// Opacity 0..1 (the layer's).
    pub opacity: f32,
    /// Size drawn, map pixels (the image's size for tiles: one texel per map pixel; a
    /// tile object's size for tile objects).
    pub dst: [f32; 2],
    /// Rotation about [`TileQuad::pos`], radians, clockwise on screen (y down).
    pub rotation: f32,
    /// Colour multiplied into each texel, RGBA8 ([`NO_TINT`]: none).
    pub tint: [u8; 4],
}

impl Default for TileQuad {
    fn default() -> Self {
        Self {
            pos: [0.0; 2],
            src: [0; 2],
            size: [0; 2],
            atlas: 0,
            flags: 0,
            opacity: 1.0,
            dst: [0.0; 2],
            rotation: 0.0,
            tint: NO_TINT,
        }
    }
}

/// [`TileQuad::flags`]: mirror left-right.
pub const FLIP_H: u16 = 1;
/// [`TileQuad::flags`]: mirror top-bottom.
pub const FLIP_V: u16 = 2;
/// [`TileQuad::flags`]: swap x and y (applied first, as in Tiled).
pub const FLIP_D: u16 = 4;

impl TileQuad {
    /// The world rectangle the quad covers (its rotated corners' bounding box).
    pub fn world_rect(&self) -> Aabb2 {
        let lo = Vec2::from(self.pos);
        let d = Vec2::from(self.dst);
        if self.rotation == 0.0 {
            return Aabb2::new(lo, lo + d);
        }
        let corners = self.corners();
        let (mut a, mut b) = (corners[0], corners[0]);
        for c in &corners[1..] {
            a = a.min(*c);
            b = b.max(*c);
        }
        Aabb2::new(a, b)
    }

    /// The four corners in world pixels: top-left, top-right, bottom-left,
    /// bottom-right of the image (before flips).
    pub fn corners(&self) -> [Vec2; 4] {
        let lo = Vec2::from(self.pos);
        let (s, c) = self.rotation.sin_cos();
        let r = |x: f32, y: f32| lo + Vec2::new(x * c - y * s, x * s + y * c);
        let (w, h) = (self.dst[0], self.dst[1]);
        [r(0.0, 0.0), r(w, 0.0), r(0.0, h), r(w, h)]
    }

    pub(super) fn translate(&mut self, by: [f32; 2]) {
        self.pos[0] += by[0];
        self.pos[1] += by[1];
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
    /// Object-layer quads emitted: tile objects and the baked images of shape, point
    /// and text objects (game sprites made with [`TileScene::sprite_quad`] are the
    /// caller's to count).
    pub sprites: u32,
    /// Image-layer quads emitted (one per visible copy of a repeated image).
    pub images: u32,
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
pub(super) fn touches(q: &TileQuad, view: &Aabb2) -> bool {
    let r = q.world_rect();
    r.min.x < view.max.x && view.min.x < r.max.x && r.min.y < view.max.y && view.min.y < r.max.y
}

/// `view` moved by `-by` (a layer's view in its own, unshifted, coordinates).
pub(super) fn unshift(view: &Aabb2, by: [f32; 2]) -> Aabb2 {
    let d = Vec2::from(by);
    Aabb2::new(view.min - d, view.max - d)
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

/// Where a `sw × sh` tile image of `set` is drawn in a tile layer's cell of the map's
/// `cell` size: its offset from the cell's top-left and the size drawn. At its own
/// size, bottom-aligned; at the grid's size when the set's `render_size` is
/// [`TileRenderSize::Grid`] (stretched, or fitted and centred); then `tile_offset`.
fn cell_placement(set: &Tileset, (sw, sh): (u32, u32), cell: (u32, u32)) -> ([f32; 2], [f32; 2]) {
    let (sw, sh) = (sw as u16 as f32, sh as u16 as f32);
    let (cw, ch) = (cell.0 as f32, cell.1 as f32);
    let (dx, dy, w, h) = match (set.render_size, set.fill_mode) {
        (TileRenderSize::Tile, _) => (0.0, ch - sh, sw, sh),
        (TileRenderSize::Grid, FillMode::Stretch) => (0.0, 0.0, cw, ch),
        (TileRenderSize::Grid, FillMode::PreserveAspectFit) => {
            let k = (cw / sw).min(ch / sh);
            let (w, h) = (sw * k, sh * k);
            ((cw - w) * 0.5, (ch - h) * 0.5, w, h)
        }
    };
    let off = set.tile_offset;
    ([dx + off[0] as f32, dy + off[1] as f32], [w, h])
}

/// The prototype of local tile `local` of `set` (shown at `time_ms`) in a map of
/// `cell`-sized tiles.
fn proto(set: &Tileset, atlas: u16, local: u32, cell: (u32, u32), time_ms: u64) -> Proto {
    match set.pixel_rect(set.frame_at(local, time_ms)) {
        Some((sx, sy, sw, sh)) => {
            let ([dx, dy], dst) = cell_placement(set, (sw, sh), cell);
            Proto {
                src: [sx as u16, sy as u16],
                size: [sw as u16, sh as u16],
                dst,
                atlas,
                dx,
                dy,
                valid: true,
                animated: set.is_animated(local),
            }
        }
        None => Proto::default(),
    }
}

/// The quad of `tile` drawn unstretched with its image's top-left at world `(x, y)`,
/// or `None` when the gid is in no tileset. `order` maps an atlas index in `sets` back
/// to the caller's.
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
        dst: [sw as f32, sh as f32],
        rotation: 0.0,
        tint: NO_TINT,
    })
}

/// The quad of tile object `o` showing `tile`, as Tiled draws it: the image stretched
/// to the object's size (its own size where the object's is 0), the tileset's
/// `tile_offset` applied in the object's frame, rotated about the object's anchor (the
/// tileset's `object_alignment`: by default bottom-left, bottom-centre on isometric
/// maps). In the layer's own coordinates.
fn object_quad(
    map: &TileMap,
    sets: &[Tileset],
    order: &[u16],
    o: &MapObject,
    tile: Tile,
    time_ms: u64,
) -> Option<TileQuad> {
    let (i, local) = lookup(sets, tile.gid)?;
    let set = &sets[i];
    let (sx, sy, sw, sh) = set.pixel_rect(set.frame_at(local, time_ms))?;
    let size = |v: f32, own: u32| {
        if v > 0.0 && v.is_finite() {
            v
        } else {
            own as f32
        }
    };
    let (w, h) = (size(o.width, sw), size(o.height, sh));
    let (ax, ay) = set
        .object_alignment
        .fraction(map.orientation == Orientation::Isometric);
    let fin = |v: f32| if v.is_finite() { v } else { 0.0 };
    // The object's position is its anchor; the model keeps the box's top-left.
    let anchor = Vec2::new(o.x + ax * fin(o.width), o.y + ay * fin(o.height));
    let local_tl = Vec2::new(
        -ax * w + set.tile_offset[0] as f32 * w / sw as f32,
        -ay * h + set.tile_offset[1] as f32 * h / sh as f32,
    );
    let rot = if o.rotation.is_finite() {
        o.rotation.to_radians()
    } else {
        0.0
    };
    let (s, c) = rot.sin_cos();
    let tl = anchor
        + Vec2::new(
            local_tl.x * c - local_tl.y * s,
            local_tl.x * s + local_tl.y * c,
        );
    if !(tl.is_finite() && w.is_finite() && h.is_finite()) {
        return None;
    }
    Some(TileQuad {
        pos: tl.to_array(),
        src: [sx as u16, sy as u16],
        size: [sw as u16, sh as u16],
        atlas: order[i],
        flags: flags_of(tile),
        opacity: 1.0,
        dst: [w, h],
        rotation: rot,
        tint: NO_TINT,
    })
}

/// The quads of object layer `l` that touch `view` (the layer's own coordinates), in
/// its draw order (file order, or by Tiled's y: [`DrawOrder`]): each visible tile
/// object's sprite (the layer's opacity and tint) and the baked images of its other
/// objects ([`ObjectLayer::art`], the layer's opacity; Tiled tints images, not
/// shapes). Returns how many tile objects' gids are in no tileset.
fn object_layer_quads(
    map: &TileMap,
    sets: &[Tileset],
    order: &[u16],
    l: &ObjectLayer,
    view: &Aabb2,
    time_ms: u64,
    out: &mut Vec<TileQuad>,
) -> u32 {
    let mut unknown = 0;
    let mut one = |i: usize, out: &mut Vec<TileQuad>| {
        let o = &l.objects[i];
        let lo = l.art.partition_point(|a| (a.object as usize) < i);
        let hi = lo + l.art[lo..].partition_point(|a| a.object as usize == i);
        for a in &l.art[lo..hi] {
            let Some(q) = quad_at(sets, order, Tile::new(a.gid), 0.0, 0.0, time_ms, l.opacity)
            else {
                continue;
            };
            let q = TileQuad {
                pos: a.pos,
                dst: a.dst,
                rotation: a.rotation,
                ..q
            };
            if touches(&q, view) {
                out.push(q);
            }
        }
        if let (ObjectShape::Tile(tile), true) = (&o.shape, o.visible) {
            match object_quad(map, sets, order, o, *tile, time_ms) {
                Some(q) if touches(&q, view) => out.push(TileQuad {
                    opacity: l.opacity,
                    tint: l.tint,
                    ..q
                }),
                Some(_) => {}
                None => unknown += 1,
            }
        }
    };
    match l.draw_order {
        DrawOrder::Index => (0..l.objects.len()).for_each(|i| one(i, out)),
        DrawOrder::TopDown => {
            // Tiled's y: a tile object's anchor, a shape's position (stable: ties keep
            // file order).
            let iso = map.orientation == Orientation::Isometric;
            let y = |o: &MapObject| match &o.shape {
                ObjectShape::Tile(t) => {
                    let ay = lookup(sets, t.gid)
                        .map_or(1.0, |(si, _)| sets[si].object_alignment.fraction(iso).1);
                    o.y + ay * if o.height.is_finite() { o.height } else { 0.0 }
                }
                _ => o.y,
            };
            let keys: Vec<f32> = l.objects.iter().map(y).collect();
            let mut idx: Vec<usize> = (0..l.objects.len()).collect();
            idx.sort_by(|&a, &b| keys[a].total_cmp(&keys[b]));
            idx.into_iter().for_each(|i| one(i, out));
        }
    }
    unknown
}

/// Most quads one image layer emits per frame (a tiny image repeated over a large
/// view draws only this many copies).
pub const MAX_IMAGE_COPIES: u64 = 1 << 16;

/// The quads of image layer `l` that touch `view` (the layer's own coordinates: the
/// image's top-left at the origin), row by row; `None` when its gid is in no tileset.
fn image_quads(
    sets: &[Tileset],
    order: &[u16],
    l: &ImageLayer,
    view: &Aabb2,
    time_ms: u64,
    out: &mut Vec<TileQuad>,
) -> Option<()> {
    let mut q = quad_at(sets, order, l.tile, 0.0, 0.0, time_ms, l.opacity)?;
    q.tint = l.tint;
    let (w, h) = (q.dst[0] as f64, q.dst[1] as f64);
    let range = |rep: bool, lo: f32, hi: f32, step: f64| -> (i64, i64) {
        if !rep {
            return (0, 0);
        }
        let a = (lo as f64 / step).floor().max(-1e9) as i64;
        let b = (hi as f64 / step).ceil().min(1e9) as i64;
        (a, b.max(a))
    };
    let (x0, x1) = range(l.repeat_x, view.min.x, view.max.x, w);
    let (y0, y1) = range(l.repeat_y, view.min.y, view.max.y, h);
    let mut budget = MAX_IMAGE_COPIES;
    for ky in y0..=y1 {
        for kx in x0..=x1 {
            let c = TileQuad {
                pos: [(kx as f64 * w) as f32, (ky as f64 * h) as f32],
                ..q
            };
            if touches(&c, view) {
                if budget == 0 {
                    return Some(());
                }
                budget -= 1;
                out.push(c);
            }
        }
    }
    Some(())
}

/// What a tile of one gid draws, looked up once per gid (animated gids are refreshed
/// each frame): the atlas rectangle, atlas index and the offset of its image from the
/// cell's top-left.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Proto {
    src: [u16; 2],
    size: [u16; 2],
    /// `size` as map pixels.
    dst: [f32; 2],
    atlas: u16,
    /// The tileset's x offset.
    dx: f32,
    /// `map.tile_height − image height` plus the tileset's y offset: images are
    /// bottom-aligned to the cell.
    dy: f32,
    pub(super) valid: bool,
    /// The tile has animation frames (its picture changes with time).
    pub(super) animated: bool,
}

/// Largest gid table kept (entries under 32 bytes); maps with larger gids use the sorted
/// tileset search per tile.
const MAX_GID_TABLE: u32 = 1 << 20;

/// How far tile images reach beyond their cell's box, pixels, on each side.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Reach {
    /// Left (x) and up (y).
    lo: Vec2,
    /// Right (x) and down (y).
    hi: Vec2,
}

impl Reach {
    fn of<'a>(sets: impl Iterator<Item = &'a Tileset>, map: &TileMap) -> Self {
        let (mw, mh) = (map.tile_width as f32, map.tile_height as f32);
        sets.fold(Reach::default(), |r, s| {
            let (ox, oy) = (s.tile_offset[0] as f32, s.tile_offset[1] as f32);
            let (w, h) = (s.tile_width as f32, s.tile_height as f32);
            // The image spans x in [ox, ox + w], y in [mh − h + oy, mh + oy].
            Reach {
                lo: r.lo.max(Vec2::new((-ox).max(0.0), (h - mh - oy).max(0.0))),
                hi: r.hi.max(Vec2::new((ox + w - mw).max(0.0), oy.max(0.0))),
            }
        })
    }

    pub(super) fn is_zero(&self) -> bool {
        self.lo == Vec2::ZERO && self.hi == Vec2::ZERO
    }
}

/// One visible chunk of a tile layer, ready to emit row by row: its tiles, its first
/// tile's position, and the rows and columns that can touch the view.
struct ChunkRun<'a> {
    tiles: &'a [Tile],
    base: (i64, i64),
    cols: (i64, i64),
    rows: (i64, i64),
}

impl<'a> ChunkRun<'a> {
    /// The run of chunk `c` of `layer` for `view` (the layer's own coordinates); for
    /// orthogonal maps only the rows and columns that can reach the view.
    fn new(
        map: &TileMap,
        layer: &'a TileLayer,
        c: ChunkPos,
        reach: Reach,
        view: &Aabb2,
    ) -> Option<Self> {
        let ch = layer.chunk(c)?;
        let n = layer.chunk_size() as i64;
        let (tw, th) = (map.tile_width as f32, map.tile_height as f32);
        let (bx, by) = (c.x as i64 * n, c.y as i64 * n);
        let (cols, rows) = match map.orientation {
            Orientation::Orthogonal => {
                // Columns x with x·tw − lo.x < max.x and (x + 1)·tw + hi.x > min.x; rows
                // likewise. Rounding can only widen the range by one; the border rows
                // and columns are tested exactly when emitted.
                let col = |x: f32| (x / tw).floor() as i64 - bx;
                let row = |y: f32| (y / th).floor() as i64 - by;
                (
                    (
                        col(view.min.x - reach.hi.x).clamp(0, n),
                        (col(view.max.x + reach.lo.x) + 1).clamp(0, n),
                    ),
                    (
                        row(view.min.y - reach.hi.y).clamp(0, n),
                        (row(view.max.y + reach.lo.y) + 1).clamp(0, n),
                    ),
                )
            }
            _ => ((0, n), (0, n)),
        };
        (cols.0 < cols.1 && rows.0 < rows.1).then_some(Self {
            tiles: ch.tiles(),
            base: (bx, by),
            cols,
            rows,
        })
    }
}

/// What every row of a layer's runs shares.
struct RowCtx<'a> {
    map: &'a TileMap,
    layer: &'a TileLayer,
    protos: &'a [Proto],
    fallback: &'a dyn Fn(Tile) -> Option<Proto>,
    view: &'a Aabb2,
    /// Whether every tile is tested against the view (images reach past their cells,
    /// or the map is not orthogonal); else only the border rows and columns.
    test_all: bool,
    /// The grid of a map staggered along x (rows are emitted in two passes).
    stagger_x: Option<super::stagger::Grid>,
}

/// Quads of row `r` of `run` (on maps staggered along x: of its unshifted columns in
/// pass 0, its shifted ones in pass 1) that touch the view.
fn run_row_quads(
    cx: &RowCtx,
    run: &ChunkRun,
    (r, pass): (i64, u32),
    out: &mut Vec<TileQuad>,
    stats: &mut DrawStats,
) {
    let (r0, r1) = run.rows;
    if !(r0..r1).contains(&r) {
        return;
    }
    let map = cx.map;
    let n = cx.layer.chunk_size() as usize;
    let (bx, by) = run.base;
    let (c0, c1) = run.cols;
    let row = &run.tiles[(r as usize * n)..((r as usize + 1) * n)];
    let edge_row = cx.test_all || r == r0 || r == r1 - 1;
    for col in c0..c1 {
        if let Some(g) = cx.stagger_x {
            if g.shifted(bx + col) != (pass == 1) {
                continue;
            }
        }
        let t = row[col as usize];
        if t.gid == 0 {
            continue;
        }
        let pr = match cx.protos.get(t.gid as usize) {
            Some(p) if p.valid => *p,
            _ => match (cx.protos.is_empty(), (cx.fallback)(t)) {
                (true, Some(p)) => p,
                _ => {
                    stats.unknown_gids += 1;
                    continue;
                }
            },
        };
        let q = tile_quad(map, cx.layer, &pr, t, bx + col, by + r);
        if (edge_row || col == c0 || col == c1 - 1) && !touches(&q, cx.view) {
            continue;
        }
        out.push(q);
        stats.tiles += 1;
    }
}

/// The quad of tile `t` (drawn as `pr`) at tile column `x`, row `y` of `layer`, in
/// the layer's own (unshifted) coordinates.
#[inline]
pub(super) fn tile_quad(
    map: &TileMap,
    layer: &TileLayer,
    pr: &Proto,
    t: Tile,
    x: i64,
    y: i64,
) -> TileQuad {
    let (wx, wy) = match map.orientation {
        Orientation::Orthogonal => (
            x as f32 * map.tile_width as f32,
            y as f32 * map.tile_height as f32,
        ),
        _ => map.tile_to_world(TilePos {
            x: x as i32,
            y: y as i32,
        }),
    };
    TileQuad {
        pos: [wx + pr.dx, wy + pr.dy],
        src: pr.src,
        size: pr.size,
        atlas: pr.atlas,
        flags: flags_of(t),
        opacity: layer.opacity,
        dst: pr.dst,
        rotation: 0.0,
        tint: layer.tint,
    }
}

/// World box a chunk's tile images can cover: its cells' boxes, widened by `reach`,
/// in pixels.
pub(super) fn chunk_box(map: &TileMap, n: u32, c: ChunkPos, reach: Reach) -> Aabb2 {
    let (tw, th) = (map.tile_width as f32, map.tile_height as f32);
    let (x0, y0) = (c.x as i64 * n as i64, c.y as i64 * n as i64);
    let (x1, y1) = (x0 + n as i64 - 1, y0 + n as i64 - 1);
    let (lo, hi) = match (map.orientation, map.stagger_grid()) {
        (_, Some(g)) => {
            let p = |x: i64, y: i64| TilePos {
                x: x as i32,
                y: y as i32,
            };
            let (a, b) = g.range_box(p(x0, y0), p(x1, y1));
            (
                Vec2::new(a.0 as f32, a.1 as f32),
                // (The map's own tile size may be one pixel over the grid's even one.)
                Vec2::new(b.0 as f32 + 1.0, b.1 as f32 + 1.0),
            )
        }
        (Orientation::Isometric, None) => {
            let half = Vec2::new(tw * 0.5, th * 0.5);
            let f = |x: i64, y: i64| Vec2::new((x - y) as f32, (x + y) as f32) * half;
            let (l, r, t, b) = (f(x0, y1), f(x1, y0), f(x0, y0), f(x1, y1));
            (Vec2::new(l.x, t.y), Vec2::new(r.x + tw, b.y + th))
        }
        _ => (
            Vec2::new(x0 as f32 * tw, y0 as f32 * th),
            Vec2::new((x1 + 1) as f32 * tw, (y1 + 1) as f32 * th),
        ),
    };
    Aabb2::new(lo - reach.lo, hi + reach.hi)
}

/// The chunks of `layer` whose box (see [`chunk_box`]) overlaps `view`, found without
/// an index: on orthogonal maps by walking the chunk range the view can reach (one
/// lookup per chunk position), else by testing every chunk.
fn chunks_in_view(
    map: &TileMap,
    layer: &TileLayer,
    reach: Reach,
    view: &Aabb2,
    out: &mut Vec<ChunkPos>,
) {
    out.clear();
    let n = layer.chunk_size();
    let hit = |c: ChunkPos| chunk_box(map, n, c, reach).overlaps(view);
    if map.orientation == Orientation::Orthogonal {
        let (cw, ch) = ((n * map.tile_width) as f32, (n * map.tile_height) as f32);
        let f = |v: f32, s: f32| ((v / s).floor() as i64).clamp(i32::MIN as i64, i32::MAX as i64);
        let (x0, x1) = (
            f(view.min.x - reach.hi.x, cw) - 1,
            f(view.max.x + reach.lo.x, cw) + 1,
        );
        let (y0, y1) = (
            f(view.min.y - reach.hi.y, ch) - 1,
            f(view.max.y + reach.lo.y, ch) + 1,
        );
        // A view wider than the layer: walking its chunks is the cheaper scan.
        let positions = (x1 - x0 + 1) as u64 * (y1 - y0 + 1) as u64;
        if positions <= layer.chunk_count() as u64 * 4 {
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let c = ChunkPos {
                        x: x as i32,
                        y: y as i32,
                    };
                    if layer.chunk(c).is_some() && hit(c) {
                        out.push(c);
                    }
                }
            }
            return;
        }
    }
    out.extend(layer.chunks().map(|(c, _)| c).filter(|&c| hit(c)));
}

/// A map ready to draw: its tilesets (sorted by gid) and one chunk index per tile
/// layer. [`TileScene::prepare`] fills a frame's draw list.
pub struct TileScene {
    /// The map. After changing a tile layer's chunks call [`TileScene::reindex`].
    pub map: TileMap,
    sets: Vec<Tileset>,
    /// `order[i]`: the caller's atlas index of `sets[i]`.
    order: Vec<u16>,
    pub(super) indices: Vec<Option<ChunkIndex>>,
    pub(super) reach: Reach,
    /// By gid (empty when the gids are too large for a table).
    pub(super) protos: Vec<Proto>,
    /// Unique over the process (a [`super::ChunkCache`] tells scenes apart by it).
    pub(super) id: u64,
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
        // An image layer's own tileset (one large tile) and the baked object images
        // are not drawn in tile layers: they must not widen every chunk's box.
        let images: Vec<u32> = map
            .layers
            .iter()
            .filter_map(|l| match l {
                Layer::Image(l) => Some(l.tile.gid),
                _ => None,
            })
            .collect();
        let reach = Reach::of(
            sets.iter()
                .filter(|s| s.name != super::object_art::OBJECT_ART_TILESET)
                .filter(|s| s.tile_count() > 1 || !images.iter().any(|&g| s.local(g).is_some())),
            &map,
        );
        let order: Vec<u16> = idx.iter().map(|&i| i as u16).collect();
        let cell = (map.tile_width, map.tile_height);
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
                    protos[gid as usize] = proto(set, order[si], local, cell, 0);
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
            id: super::map::next_stamp(),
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
                Layer::Objects(_) | Layer::Image(_) => Ok(None),
            })
            .collect::<Result<_, _>>()?;
        Ok(())
    }

    /// Tilesets sorted by `first_gid`.
    pub fn tilesets(&self) -> &[Tileset] {
        &self.sets
    }

    /// Chunk index stats of tile layer `i` (None for other layers).
    pub fn layer_stats(&self, i: usize) -> Option<ChunkStats> {
        self.indices.get(i)?.as_ref().map(|x| x.stats())
    }

    /// Replace `out` with the quads a view of world rectangle `view` (map pixels)
    /// draws at `time_ms` (animations), in painter's order. Parallax layers are placed
    /// for a camera centred on `view`.
    pub fn prepare(
        &mut self,
        view: Aabb2,
        time_ms: u64,
        out: &mut Vec<TileQuad>,
    ) -> Result<DrawStats, SceneError> {
        self.prepare_with(view, time_ms, out, true)
    }

    /// [`TileScene::prepare`] without the chunk index: each layer's chunks are found
    /// by walking the chunk range the view can reach (orthogonal maps) or by testing
    /// every chunk's box (other projections), then drawn by the same per-chunk code.
    /// The same list as `prepare`; the baseline `terrane bench tiles` times it against,
    /// so the ratio is the index's and nothing else's.
    pub fn prepare_unindexed(
        &mut self,
        view: Aabb2,
        time_ms: u64,
        out: &mut Vec<TileQuad>,
    ) -> Result<DrawStats, SceneError> {
        self.prepare_with(view, time_ms, out, false)
    }

    fn prepare_with(
        &mut self,
        view: Aabb2,
        time_ms: u64,
        out: &mut Vec<TileQuad>,
        indexed: bool,
    ) -> Result<DrawStats, SceneError> {
        out.clear();
        self.refresh_animations(time_ms);
        let mut stats = DrawStats::default();
        let mut vis = Vec::new();
        for li in 0..self.map.layers.len() {
            self.layer_into(li, &view, time_ms, indexed, out, &mut stats, &mut vis)?;
        }
        Ok(stats)
    }

    /// Point the animated gids' prototypes at their frame at `time_ms`.
    pub(super) fn refresh_animations(&mut self, time_ms: u64) {
        let cell = (self.map.tile_width, self.map.tile_height);
        for &(gid, si, local) in &self.animated {
            self.protos[gid as usize] = proto(&self.sets[si], self.order[si], local, cell, time_ms);
        }
    }

    /// Append layer `li`'s quads for `view` at `time_ms` to `out` (placed: the layer's
    /// offset and parallax applied), painter's order. `vis` is scratch.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn layer_into(
        &mut self,
        li: usize,
        view: &Aabb2,
        time_ms: u64,
        indexed: bool,
        out: &mut Vec<TileQuad>,
        stats: &mut DrawStats,
        vis: &mut Vec<ChunkPos>,
    ) -> Result<(), SceneError> {
        let cell = (self.map.tile_width, self.map.tile_height);
        let (sets, order) = (&self.sets, &self.order);
        let fallback = |t: Tile| {
            let (si, local) = lookup(sets, t.gid)?;
            Some(proto(&sets[si], order[si], local, cell, time_ms))
        };
        let centre = view.center().to_array();
        let layer = &self.map.layers[li];
        {
            let (offset, parallax) = layer.placement();
            let shift = self.map.layer_shift(offset, parallax, centre);
            let lview = unshift(view, shift);
            let start = out.len();
            match layer {
                Layer::Tiles(l) => {
                    let Some(Some(index)) = self.indices.get_mut(li) else {
                        return Ok(());
                    };
                    stats.chunks += index.stats().chunks;
                    stats.nodes += index.stats().nodes;
                    if !l.visible || l.opacity <= 0.0 {
                        return Ok(());
                    }
                    if indexed {
                        index.visible_into(lview, l, vis)?;
                    } else {
                        chunks_in_view(&self.map, l, self.reach, &lview, vis);
                    }
                    vis.sort_unstable_by_key(|c| (c.y, c.x));
                    stats.visible_chunks += vis.len() as u32;
                    // Chunk rows top to bottom; in each, tile rows across all its
                    // visible chunks (so the list is in the map's global row order:
                    // images that reach into a neighbouring chunk overlap correctly).
                    let n = l.chunk_size() as i64;
                    let cx = RowCtx {
                        map: &self.map,
                        layer: l,
                        protos: &self.protos,
                        fallback: &fallback,
                        view: &lview,
                        test_all: !self.reach.is_zero()
                            || self.map.orientation != Orientation::Orthogonal,
                        stagger_x: self
                            .map
                            .stagger_grid()
                            .filter(|g| g.stagger.axis == StaggerAxis::X),
                    };
                    let passes = 1 + cx.stagger_x.is_some() as u32;
                    let mut runs = Vec::new();
                    for group in vis.chunk_by(|a, b| a.y == b.y) {
                        runs.clear();
                        runs.extend(
                            group.iter().filter_map(|&c| {
                                ChunkRun::new(&self.map, l, c, self.reach, &lview)
                            }),
                        );
                        let first = runs.iter().map(|r| r.rows.0).min().unwrap_or(0);
                        let last = runs.iter().map(|r| r.rows.1).max().unwrap_or(0);
                        for r in first.max(0)..last.min(n) {
                            for pass in 0..passes {
                                for run in &runs {
                                    run_row_quads(&cx, run, (r, pass), out, stats);
                                }
                            }
                        }
                    }
                }
                Layer::Objects(l) => {
                    if !l.visible || l.opacity <= 0.0 {
                        return Ok(());
                    }
                    stats.unknown_gids +=
                        object_layer_quads(&self.map, sets, order, l, &lview, time_ms, out);
                    if self.sort_sprites_by_y {
                        sort_by_bottom(&mut out[start..]);
                    }
                    stats.sprites += (out.len() - start) as u32;
                }
                Layer::Image(l) => {
                    if !l.visible || l.opacity <= 0.0 {
                        return Ok(());
                    }
                    if image_quads(sets, order, l, &lview, time_ms, out).is_none() {
                        stats.unknown_gids += 1;
                    }
                    stats.images += (out.len() - start) as u32;
                }
            }
            for q in &mut out[start..] {
                q.translate(shift);
            }
        }
        Ok(())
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
    quads.sort_by(|a, b| a.world_rect().max.y.total_cmp(&b.world_rect().max.y));
}

/// Sort game sprites by layer, then by bottom edge within a layer (stable: equal keys
/// keep their order), and return the quads in that order in `out` (cleared first):
/// the sprite pass's "sorted by layer then y".
pub fn sort_sprites(sprites: &mut [(i32, TileQuad)], out: &mut Vec<TileQuad>) {
    sprites.sort_by(|(la, a), (lb, b)| {
        la.cmp(lb)
            .then(a.world_rect().max.y.total_cmp(&b.world_rect().max.y))
    });
    out.clear();
    out.extend(sprites.iter().map(|(_, q)| *q));
}

/// The brute-force draw list of `map` for `view`: every tile in the view's tile range
/// of each tile layer, no index, then object sprites in file order and image layers.
/// The reference [`TileScene::prepare`] is tested against, and what the CPU renderer
/// draws.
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
    // Rows are as little as half a tile apart (staggered maps).
    let step = (map.tile_height.min(map.tile_width) / 2).max(1);
    let extra = sets
        .iter()
        .map(|s| {
            let off = s.tile_offset[0].unsigned_abs() + s.tile_offset[1].unsigned_abs();
            (s.tile_height.max(s.tile_width).saturating_add(off)).div_ceil(step)
        })
        .max()
        .unwrap_or(1)
        .min(1 << 16) as i32
        * 2
        + 1;
    let mut stats = DrawStats::default();
    let cell = (map.tile_width, map.tile_height);
    let grid = map.stagger_grid();
    let stagger_x = grid.filter(|g| g.stagger.axis == StaggerAxis::X);
    let centre = view.center().to_array();
    for layer in &map.layers {
        let (offset, parallax) = layer.placement();
        let shift = map.layer_shift(offset, parallax, centre);
        let lview = unshift(&view, shift);
        let start = out.len();
        match layer {
            Layer::Tiles(l) => {
                if !l.visible || l.opacity <= 0.0 {
                    continue;
                }
                let (lo, hi) =
                    map.tile_range(lview.min.x, lview.min.y, lview.max.x, lview.max.y, extra);
                // (Both low ends widened too: an isometric tile's quad reaches past its
                // diamond, so a quad can touch the view when the diamond does not.)
                for ty in lo.y.saturating_sub(extra)..=hi.y {
                    for pass in 0..1 + stagger_x.is_some() as u32 {
                        for tx in lo.x.saturating_sub(extra)..=hi.x {
                            if let Some(g) = stagger_x {
                                if g.shifted(tx as i64) != (pass == 1) {
                                    continue;
                                }
                            }
                            let t = l.get(TilePos { x: tx, y: ty });
                            if t.is_empty() {
                                continue;
                            }
                            let Some((si, _)) = lookup(&sets, t.gid) else {
                                stats.unknown_gids += 1;
                                continue;
                            };
                            let (wx, wy) = map.tile_to_world(TilePos { x: tx, y: ty });
                            if let Some(mut q) =
                                quad_at(&sets, &order, t, wx, wy, time_ms, l.opacity)
                            {
                                // Images are bottom-aligned to the cell (each by its own
                                // height in an image collection), or drawn at the
                                // grid's size, then offset.
                                let size = (q.size[0] as u32, q.size[1] as u32);
                                let (d, dst) = cell_placement(&sets[si], size, cell);
                                q.pos = [q.pos[0] + d[0], q.pos[1] + d[1]];
                                q.dst = dst;
                                q.tint = l.tint;
                                if touches(&q, &lview) {
                                    out.push(q);
                                    stats.tiles += 1;
                                }
                            }
                        }
                    }
                }
            }
            Layer::Objects(l) => {
                if !l.visible || l.opacity <= 0.0 {
                    continue;
                }
                let start = out.len();
                stats.unknown_gids +=
                    object_layer_quads(map, &sets, &order, l, &lview, time_ms, out);
                stats.sprites += (out.len() - start) as u32;
            }
            Layer::Image(l) => {
                if !l.visible || l.opacity <= 0.0 {
                    continue;
                }
                // Every copy whose box touches the view, found by scanning outward
                // from the image (not by the scene's range arithmetic).
                let Some(q) = quad_at(&sets, &order, l.tile, 0.0, 0.0, time_ms, l.opacity) else {
                    stats.unknown_gids += 1;
                    continue;
                };
                let (w, h) = (q.dst[0], q.dst[1]);
                let span = |rep: bool, lo: f32, hi: f32, step: f32| -> Vec<i64> {
                    if !rep {
                        return vec![0];
                    }
                    let mut k = ((lo / step).floor() as f64).clamp(-1e9, 1e9) as i64 - 2;
                    while ((k + 1) as f32) * step <= lo {
                        k += 1;
                    }
                    let mut v = Vec::new();
                    while (k as f32) * step < hi && v.len() < 1 << 16 {
                        v.push(k);
                        k += 1;
                    }
                    v
                };
                let mut n = 0u64;
                'rows: for ky in span(l.repeat_y, lview.min.y, lview.max.y, h) {
                    for kx in span(l.repeat_x, lview.min.x, lview.max.x, w) {
                        let c = TileQuad {
                            pos: [(kx as f64 * w as f64) as f32, (ky as f64 * h as f64) as f32],
                            tint: l.tint,
                            ..q
                        };
                        if touches(&c, &lview) {
                            if n == MAX_IMAGE_COPIES {
                                break 'rows;
                            }
                            n += 1;
                            out.push(c);
                            stats.images += 1;
                        }
                    }
                }
            }
        }
        for q in &mut out[start..] {
            q.translate(shift);
        }
    }
    stats
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    type Key = (
        u32,
        u32,
        [u16; 2],
        [u16; 2],
        u16,
        u16,
        u32,
        [u32; 3],
        [u8; 4],
    );

    fn key(q: &TileQuad) -> Key {
        (
            q.pos[0].to_bits(),
            q.pos[1].to_bits(),
            q.src,
            q.size,
            q.atlas,
            q.flags,
            q.opacity.to_bits(),
            [q.dst[0].to_bits(), q.dst[1].to_bits(), q.rotation.to_bits()],
            q.tint,
        )
    }

    fn orientations() -> Vec<Orientation> {
        use crate::tiles::{Stagger, StaggerAxis};
        let mut v = vec![Orientation::Orthogonal, Orientation::Isometric];
        for axis in [StaggerAxis::X, StaggerAxis::Y] {
            for even in [false, true] {
                let stagger = Stagger { axis, even };
                v.push(Orientation::Staggered(stagger));
                v.push(Orientation::Hexagonal {
                    stagger,
                    side_length: 4,
                });
            }
        }
        v
    }

    /// A random map over two tilesets (one with tall and wide images), some tiles
    /// outside every set.
    fn random_map(rng: &mut SplitMix64, orientation: Orientation) -> (TileMap, Vec<Tileset>) {
        let mut map = TileMap::new(16, 8, 8).unwrap();
        map.orientation = orientation;
        let mut tall = Tileset::new("tall", 20, (24, 20), 1, 2, (100, 90)).unwrap();
        // Offsets in every direction across the random maps.
        tall.tile_offset = [
            rng.range_u32(0, 9) as i32 - 4,
            rng.range_u32(0, 9) as i32 - 4,
        ];
        // Drawn at the grid's size (stretched or fitted) in some maps.
        let (render, fill) = match rng.range_u32(0, 3) {
            0 => (TileRenderSize::Tile, FillMode::Stretch),
            1 => (TileRenderSize::Grid, FillMode::Stretch),
            _ => (TileRenderSize::Grid, FillMode::PreserveAspectFit),
        };
        tall.render_size = render;
        tall.fill_mode = fill;
        let sets = vec![
            tall,
            Tileset::new("base", 1, (16, 8), 0, 0, (64, 32)).unwrap(),
            Tileset::new("sky", 40, (48, 24), 0, 0, (48, 24)).unwrap(),
        ];
        map.parallax_origin = [rng.range_f32(-50.0, 50.0), rng.range_f32(-50.0, 50.0)];
        for li in 0..3 {
            let i = map.add_tile_layer(format!("l{li}"));
            let l = map.tile_layer_mut(i).unwrap();
            l.opacity = [1.0, 0.5, 0.25][li];
            if li == 1 {
                l.offset = [rng.range_f32(-40.0, 40.0), rng.range_f32(-40.0, 40.0)];
                l.tint = [200, 100, 50, 255];
            }
            if li == 2 {
                l.parallax = [0.5, 1.5];
            }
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
        let mut objects = crate::tiles::ObjectLayer::new(
            "o",
            (0..40)
                .map(|k| {
                    let (x, y) = (rng.range_f32(-500.0, 500.0), rng.range_f32(-500.0, 500.0));
                    let tile = Tile::new(rng.range_u32(1, 32));
                    let size = match k % 3 {
                        0 => (16.0, 16.0),
                        1 => (rng.range_f32(1.0, 90.0), rng.range_f32(1.0, 90.0)),
                        _ => (0.0, 0.0),
                    };
                    let mut o = MapObject::sprite(format!("s{k}"), tile, (x, y), size);
                    if k % 4 == 1 {
                        o.rotation = rng.range_f32(-360.0, 360.0);
                    }
                    o.visible = k % 9 != 0;
                    o
                })
                .collect(),
        );
        objects.offset = [7.0, -3.0];
        objects.opacity = 0.75;
        if rng.next_f64() < 0.5 {
            objects.draw_order = DrawOrder::TopDown;
        }
        // Baked images of shapes, interleaved with the sprites by object index.
        objects.art = (0..40)
            .step_by(5)
            .map(|k| crate::tiles::ArtQuad {
                object: k,
                gid: rng.range_u32(1, 17),
                pos: [rng.range_f32(-500.0, 500.0), rng.range_f32(-500.0, 500.0)],
                dst: [rng.range_f32(1.0, 200.0), rng.range_f32(1.0, 200.0)],
                rotation: if k % 2 == 0 {
                    0.0
                } else {
                    rng.range_f32(-3.0, 3.0)
                },
            })
            .collect();
        map.layers.push(Layer::Objects(objects));
        map.layers.push(Layer::Image(crate::tiles::ImageLayer {
            name: "sky".into(),
            visible: true,
            opacity: 0.6,
            offset: [rng.range_f32(-100.0, 100.0), rng.range_f32(-100.0, 100.0)],
            parallax: [0.25, 0.0],
            tint: [255, 255, 128, 200],
            tile: Tile::new(40),
            repeat_x: rng.next_f64() < 0.7,
            repeat_y: rng.next_f64() < 0.5,
        }));
        (map, sets)
    }

    #[test]
    fn scene_draws_exactly_the_brute_force_quads() {
        let mut rng = SplitMix64::new(77);
        for orientation in orientations() {
            let (map, sets) = random_map(&mut rng, orientation);
            let mut scene = TileScene::new(map.clone(), &sets).unwrap();
            let (mut got, mut want) = (Vec::new(), Vec::new());
            for _ in 0..150 {
                let c = Vec2::new(rng.range_f32(-1200.0, 1200.0), rng.range_f32(-900.0, 900.0));
                let half = Vec2::new(rng.range_f32(1.0, 600.0), rng.range_f32(1.0, 400.0));
                let view = Aabb2::new(c - half, c + half);
                let t = rng.range_u32(0, 5000) as u64;
                let s = scene.prepare(view, t, &mut got).unwrap();
                let mut plain = Vec::new();
                let su = scene.prepare_unindexed(view, t, &mut plain).unwrap();
                assert_eq!(plain, got, "{orientation:?}: the unindexed list differs");
                assert_eq!((su.tiles, su.visible_chunks), (s.tiles, s.visible_chunks));
                let r = quads_in_range(&map, &sets, view, t, &mut want);
                // The same quads in the same order (painter's order included).
                let a: Vec<_> = got.iter().map(key).collect();
                let b: Vec<_> = want.iter().map(key).collect();
                if a != b {
                    let only_a: Vec<_> = a.iter().filter(|x| !b.contains(x)).collect();
                    let only_b: Vec<_> = b.iter().filter(|x| !a.contains(x)).collect();
                    let at = a.iter().zip(&b).position(|(x, y)| x != y);
                    panic!(
                        "{orientation:?} view {view:?}: only in the scene {only_a:?}, only in the brute force {only_b:?}; first difference at {at:?} of {}/{}",
                        a.len(),
                        b.len()
                    );
                }
                assert_eq!(
                    (s.tiles, s.sprites, s.images),
                    (r.tiles, r.sprites, r.images)
                );
            }
        }
    }

    #[test]
    fn painter_order_by_rows_within_each_layer() {
        let mut rng = SplitMix64::new(3);
        for orientation in orientations().into_iter().skip(1) {
            let (map, mut sets) = random_map(&mut rng, orientation);
            // Images at their own size, bottom-aligned (the check below finds a tile's
            // column by its quad's left edge less the offset; fitted images move it).
            for s in &mut sets {
                s.render_size = TileRenderSize::Tile;
            }
            let mut scene = TileScene::new(map.clone(), &sets).unwrap();
            let mut got = Vec::new();
            let view = Aabb2::new(Vec2::splat(-2000.0), Vec2::splat(2000.0));
            scene.prepare(view, 0, &mut got).unwrap();
            // Every pair of overlapping quads of one layer is drawn in Tiled's order: the
            // one further down (larger x + y, the bottom of its footprint) later.
            // (Layer 0 shares opacity 1 with other layers; the other two are checked.)
            for layer_opacity in [0.5f32, 0.25] {
                let qs: Vec<&TileQuad> =
                    got.iter().filter(|q| q.opacity == layer_opacity).collect();
                for (i, a) in qs.iter().enumerate() {
                    for b in &qs[i + 1..] {
                        // The cell's bottom and left edge: the quad's, less its set's
                        // offset.
                        let off = |q: &TileQuad| sets[q.atlas as usize].tile_offset;
                        let bottom = |q: &TileQuad| q.pos[1] + q.dst[1] - off(q)[1] as f32;
                        let cell_x = |q: &TileQuad| q.pos[0] - off(q)[0] as f32;
                        if a.world_rect().overlaps(&b.world_rect())
                            && (cell_x(a) - cell_x(b)).abs() < 8.0
                        {
                            assert!(
                                bottom(a) <= bottom(b),
                                "{orientation:?}: {a:?} drawn before {b:?}"
                            );
                        }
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
