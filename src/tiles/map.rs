//! Layered, chunked tile maps: tile layers stored in fixed-size square chunks (only
//! chunks holding a tile exist, so huge or sparse maps cost what they hold) and object
//! layers of Tiled's objects (tiles, rectangles, ellipses, capsules, points, polygons,
//! polylines, text).

use std::collections::BTreeMap;

// The cells and the objects have files of their own; the map's layers hold both.
pub use super::objects::{
    ArtQuad, DrawOrder, MapObject, ObjectLayer, ObjectShape, TextAlign, TextObject, TextVAlign,
};
pub use super::tile::{ChunkPos, Tile, TilePos, NO_TINT};

/// A square block of `size × size` tiles, row-major (y down).
#[derive(Clone, Debug)]
pub struct Chunk {
    tiles: Vec<Tile>,
    filled: u32,
    /// Changes whenever a tile of this chunk is set (see [`Chunk::stamp`]).
    stamp: u64,
}

/// Chunks compare by their tiles (the stamp says when, not what).
impl PartialEq for Chunk {
    fn eq(&self, other: &Self) -> bool {
        self.tiles == other.tiles
    }
}

/// The source of chunk stamps: one counter for the process, so no two chunk states
/// (in any layer or map) share a stamp.
pub(crate) fn next_stamp() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(1);
    NEXT.fetch_add(1, Ordering::Relaxed)
}

impl Chunk {
    /// A value that changes every time a tile of the chunk is set, unique over the
    /// process: caches of a chunk's quads (e.g. [`crate::tiles::ChunkCache`]) compare it
    /// to know when to rebuild. A clone keeps its stamp (same tiles).
    pub fn stamp(&self) -> u64 {
        self.stamp
    }
    /// The tile at `(x, y)` within the chunk.
    pub fn get(&self, size: u32, x: u32, y: u32) -> Tile {
        self.tiles[(y * size + x) as usize]
    }
    /// Non-empty tiles in the chunk.
    pub fn filled(&self) -> u32 {
        self.filled
    }
    /// All tiles, row-major.
    pub fn tiles(&self) -> &[Tile] {
        &self.tiles
    }
}

/// A layer of tiles in chunks.
#[derive(Clone, Debug, PartialEq)]
pub struct TileLayer {
    /// Name (from the editor).
    pub name: String,
    /// Drawn at all.
    pub visible: bool,
    /// Opacity 0..1.
    pub opacity: f32,
    /// Drawing offset, map pixels (Tiled's `offsetx`/`offsety`, summed over groups).
    pub offset: [f32; 2],
    /// Parallax factor per axis (1: moves with the map; 0: fixed to the camera); see
    /// [`TileMap::layer_shift`].
    pub parallax: [f32; 2],
    /// Colour multiplied into every texel, RGBA8 (Tiled's `tintcolor`); [`NO_TINT`]
    /// when unset.
    pub tint: [u8; 4],
    chunk_size: u32,
    chunks: BTreeMap<ChunkPos, Chunk>,
}

/// A layer showing one image (Tiled's image layer), optionally repeated.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageLayer {
    /// Name.
    pub name: String,
    /// Drawn at all.
    pub visible: bool,
    /// Opacity 0..1.
    pub opacity: f32,
    /// The image's top-left, map pixels (Tiled's layer offset).
    pub offset: [f32; 2],
    /// Parallax factor per axis (see [`TileMap::layer_shift`]).
    pub parallax: [f32; 2],
    /// Tint, RGBA8.
    pub tint: [u8; 4],
    /// The image, as a tile: the importers give each image layer a one-tile tileset.
    pub tile: Tile,
    /// Repeated along x to fill the view (Tiled's `repeatx`).
    pub repeat_x: bool,
    /// Repeated along y (Tiled's `repeaty`).
    pub repeat_y: bool,
}

/// A map layer.
#[derive(Clone, Debug, PartialEq)]
pub enum Layer {
    /// Tiles.
    Tiles(TileLayer),
    /// Objects.
    Objects(ObjectLayer),
    /// One image.
    Image(ImageLayer),
}

impl Layer {
    /// The layer's name.
    pub fn name(&self) -> &str {
        match self {
            Layer::Tiles(l) => &l.name,
            Layer::Objects(l) => &l.name,
            Layer::Image(l) => &l.name,
        }
    }

    /// `(offset, parallax)` of the layer.
    pub fn placement(&self) -> ([f32; 2], [f32; 2]) {
        match self {
            Layer::Tiles(l) => (l.offset, l.parallax),
            Layer::Objects(l) => (l.offset, l.parallax),
            Layer::Image(l) => (l.offset, l.parallax),
        }
    }
}

/// Why a map operation was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TileMapError {
    /// Chunk size 0 or above 1024, or a zero tile size.
    #[error("invalid map geometry: {0}")]
    Geometry(String),
    /// No such layer, or not a tile layer.
    #[error("layer {0} is not a tile layer of this map")]
    NoTileLayer(usize),
}

/// Floor division and remainder for chunk addressing.
fn split(v: i32, size: u32) -> (i32, u32) {
    let s = size as i64;
    let c = (v as i64).div_euclid(s);
    (c as i32, (v as i64 - c * s) as u32)
}

impl TileLayer {
    /// An empty layer with chunks of `chunk_size²` tiles.
    pub fn new(name: impl Into<String>, chunk_size: u32) -> Self {
        Self {
            name: name.into(),
            visible: true,
            opacity: 1.0,
            offset: [0.0; 2],
            parallax: [1.0; 2],
            tint: NO_TINT,
            chunk_size,
            chunks: BTreeMap::new(),
        }
    }

    /// Chunk side, tiles.
    pub fn chunk_size(&self) -> u32 {
        self.chunk_size
    }

    /// The chunk holding `p`, and `p`'s position in it.
    pub fn chunk_of(&self, p: TilePos) -> (ChunkPos, u32, u32) {
        let (cx, lx) = split(p.x, self.chunk_size);
        let (cy, ly) = split(p.y, self.chunk_size);
        (ChunkPos { x: cx, y: cy }, lx, ly)
    }

    /// The tile at `p` (empty where nothing was set).
    pub fn get(&self, p: TilePos) -> Tile {
        let (c, x, y) = self.chunk_of(p);
        self.chunks
            .get(&c)
            .map_or(Tile::default(), |ch| ch.get(self.chunk_size, x, y))
    }

    /// Set the tile at `p`; setting an empty tile frees a chunk that becomes empty.
    pub fn set(&mut self, p: TilePos, t: Tile) {
        let (c, x, y) = self.chunk_of(p);
        let n = self.chunk_size;
        if t.is_empty() && !self.chunks.contains_key(&c) {
            return;
        }
        let ch = self.chunks.entry(c).or_insert_with(|| Chunk {
            tiles: vec![Tile::default(); (n * n) as usize],
            filled: 0,
            stamp: 0,
        });
        ch.stamp = next_stamp();
        let slot = &mut ch.tiles[(y * n + x) as usize];
        ch.filled = ch.filled + (!t.is_empty()) as u32 - (!slot.is_empty()) as u32;
        *slot = t;
        if ch.filled == 0 {
            self.chunks.remove(&c);
        }
    }

    /// The chunks that hold tiles, in (y, x)… order of `ChunkPos` (deterministic).
    pub fn chunks(&self) -> impl Iterator<Item = (ChunkPos, &Chunk)> {
        self.chunks.iter().map(|(p, c)| (*p, c))
    }

    /// How many chunks hold tiles.
    pub fn chunk_count(&self) -> usize {
        self.chunks.len()
    }

    /// Chunk at `c`, if it holds tiles.
    pub fn chunk(&self, c: ChunkPos) -> Option<&Chunk> {
        self.chunks.get(&c)
    }

    /// Every non-empty tile with its position, chunk by chunk.
    pub fn tiles(&self) -> impl Iterator<Item = (TilePos, Tile)> + '_ {
        let n = self.chunk_size as i32;
        self.chunks.iter().flat_map(move |(c, ch)| {
            ch.tiles
                .iter()
                .enumerate()
                .filter(|(_, t)| !t.is_empty())
                .map(move |(i, t)| {
                    let (x, y) = (i as i32 % n, i as i32 / n);
                    (
                        TilePos {
                            x: c.x * n + x,
                            y: c.y * n + y,
                        },
                        *t,
                    )
                })
        })
    }

    /// Bytes held by chunks (4 bytes of id + flags per tile slot, plus the map).
    pub fn memory_bytes(&self) -> usize {
        self.chunks.len()
            * (self.chunk_size * self.chunk_size) as usize
            * std::mem::size_of::<Tile>()
            + self.chunks.len() * 48
    }
}

/// Which axis is staggered.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum StaggerAxis {
    /// Every other column is shifted down by half a row (Tiled `staggeraxis="x"`).
    X,
    /// Every other row is shifted right by half a column (Tiled `staggeraxis="y"`).
    #[default]
    Y,
}

/// The stagger of a staggered or hexagonal map.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Stagger {
    /// The staggered axis.
    pub axis: StaggerAxis,
    /// The shifted rows or columns are the even ones (Tiled `staggerindex="even"`);
    /// `false`: the odd ones (`"odd"`, Tiled's default).
    pub even: bool,
}

/// How tile coordinates project to world pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Orientation {
    /// Tile `(x, y)` covers world `[x·w, (x+1)·w) × [y·h, (y+1)·h)`.
    #[default]
    Orthogonal,
    /// Diamond tiles: the tile x axis runs right-down, the tile y axis left-down. Tile
    /// `(x, y)`'s footprint is the diamond inscribed in the `w × h` box whose top-left is
    /// world `((x − y)·w/2, (x + y)·h/2)`, so tile (0, 0)'s top vertex is at `(w/2, 0)`.
    /// (Tiled shifts its maps right by `map_height·w/2`; the importers remove that shift.)
    Isometric,
    /// Tiled's staggered isometric: diamond tiles in rows (or columns) where every
    /// other one is shifted by half a tile; tile `(x, y)`'s box is placed as Tiled
    /// places it (see `tiles/stagger.rs`). Tile sizes are rounded down to even pixels,
    /// as Tiled does.
    Staggered(Stagger),
    /// Tiled's hexagonal maps: like [`Orientation::Staggered`] with hexagons whose
    /// sides along the staggered axis are `side_length` pixels long.
    Hexagonal {
        /// The stagger.
        stagger: Stagger,
        /// Tiled's `hexsidelength`, pixels.
        side_length: u32,
    },
}

/// A map: tile size in pixels, layers bottom to top.
#[derive(Clone, Debug, PartialEq)]
pub struct TileMap {
    /// Projection of tile coordinates to world pixels.
    pub orientation: Orientation,
    /// Tile width, pixels (world units).
    pub tile_width: u32,
    /// Tile height, pixels.
    pub tile_height: u32,
    /// Chunk side for new tile layers, tiles (default 32).
    pub chunk_size: u32,
    /// The world point (map pixels) where parallax layers sit where the file puts them
    /// (Tiled's `parallaxoriginx/y`); see [`TileMap::layer_shift`].
    pub parallax_origin: [f32; 2],
    /// Layers, bottom to top.
    pub layers: Vec<Layer>,
}

impl TileMap {
    /// An empty map of `tile_width × tile_height` pixel tiles with `chunk_size²` chunks.
    pub fn new(tile_width: u32, tile_height: u32, chunk_size: u32) -> Result<Self, TileMapError> {
        if tile_width == 0 || tile_height == 0 {
            return Err(TileMapError::Geometry(
                "tile size must be at least 1×1 pixels".into(),
            ));
        }
        if !(1..=1024).contains(&chunk_size) {
            return Err(TileMapError::Geometry(format!(
                "chunk size {chunk_size} must be 1..=1024"
            )));
        }
        Ok(Self {
            orientation: Orientation::Orthogonal,
            tile_width,
            tile_height,
            chunk_size,
            parallax_origin: [0.0; 2],
            layers: Vec::new(),
        })
    }

    /// How far a layer with `offset` and `parallax` is drawn from where its tiles are,
    /// when the view's centre is at `view_centre` (map pixels): Tiled's
    /// `offset + (1 − parallax)·(view_centre − parallax_origin)`, so a layer with
    /// parallax 0.5 moves half as fast as the map and one with parallax 0 stays put.
    pub fn layer_shift(
        &self,
        offset: [f32; 2],
        parallax: [f32; 2],
        view_centre: [f32; 2],
    ) -> [f32; 2] {
        let f = |i: usize| {
            let s = offset[i] + (1.0 - parallax[i]) * (view_centre[i] - self.parallax_origin[i]);
            if s.is_finite() {
                s
            } else {
                0.0
            }
        };
        [f(0), f(1)]
    }

    /// Add an empty tile layer; returns its index.
    pub fn add_tile_layer(&mut self, name: impl Into<String>) -> usize {
        self.layers
            .push(Layer::Tiles(TileLayer::new(name, self.chunk_size)));
        self.layers.len() - 1
    }

    /// Tile layer `i`.
    pub fn tile_layer(&self, i: usize) -> Result<&TileLayer, TileMapError> {
        match self.layers.get(i) {
            Some(Layer::Tiles(l)) => Ok(l),
            _ => Err(TileMapError::NoTileLayer(i)),
        }
    }

    /// Tile layer `i`, mutably.
    pub fn tile_layer_mut(&mut self, i: usize) -> Result<&mut TileLayer, TileMapError> {
        match self.layers.get_mut(i) {
            Some(Layer::Tiles(l)) => Ok(l),
            _ => Err(TileMapError::NoTileLayer(i)),
        }
    }

    /// The tile whose footprint contains world point `(x, y)` (pixels, y down); for
    /// isometric maps, the diamond containing it.
    pub fn world_to_tile(&self, x: f32, y: f32) -> TilePos {
        let f = |v: f32| v.floor().clamp(i32::MIN as f32, i32::MAX as f32) as i32;
        let (tw, th) = (self.tile_width as f32, self.tile_height as f32);
        match self.orientation {
            Orientation::Orthogonal => TilePos {
                x: f(x / tw),
                y: f(y / th),
            },
            Orientation::Isometric => {
                let a = (x - tw * 0.5) / tw;
                let b = y / th;
                TilePos {
                    x: f(b + a),
                    y: f(b - a),
                }
            }
            Orientation::Staggered(_) | Orientation::Hexagonal { .. } => {
                let g = self.stagger_grid().expect("staggered");
                if !(x.is_finite() && y.is_finite()) {
                    return TilePos::default();
                }
                g.world_to_tile(x as f64, y as f64)
            }
        }
    }

    /// World position (pixels, y down) of the top-left corner of tile `p`'s `w × h`
    /// footprint box (see [`Orientation`]).
    #[inline]
    pub fn tile_to_world(&self, p: TilePos) -> (f32, f32) {
        let (tw, th) = (self.tile_width as f32, self.tile_height as f32);
        match self.orientation {
            Orientation::Orthogonal => (p.x as f32 * tw, p.y as f32 * th),
            Orientation::Isometric => {
                let (x, y) = (p.x as f64, p.y as f64);
                (
                    ((x - y) * tw as f64 * 0.5) as f32,
                    ((x + y) * th as f64 * 0.5) as f32,
                )
            }
            Orientation::Staggered(_) | Orientation::Hexagonal { .. } => {
                let (x, y) = self.stagger_grid().expect("staggered").tile_to_world(p);
                (x as f32, y as f32)
            }
        }
    }

    /// The inclusive tile range whose footprints can touch the world rectangle
    /// `[x0, x1] × [y0, y1]`, widened by `extra_rows` tile rows below (for tile images
    /// taller than the grid, which are drawn bottom-aligned and reach up). For isometric
    /// maps this is the tile-space bounding box of the rectangle's corners.
    pub fn tile_range(
        &self,
        x0: f32,
        y0: f32,
        x1: f32,
        y1: f32,
        extra_rows: i32,
    ) -> (TilePos, TilePos) {
        match self.orientation {
            Orientation::Orthogonal => {
                let a = self.world_to_tile(x0, y0);
                let b = self.world_to_tile(x1, y1);
                (
                    a,
                    TilePos {
                        x: b.x,
                        y: b.y.saturating_add(extra_rows),
                    },
                )
            }
            Orientation::Isometric => {
                let c = [
                    self.world_to_tile(x0, y0),
                    self.world_to_tile(x1, y0),
                    self.world_to_tile(x0, y1),
                    self.world_to_tile(x1, y1),
                ];
                let lo = TilePos {
                    x: c.iter().map(|p| p.x).min().unwrap_or(0),
                    y: c.iter().map(|p| p.y).min().unwrap_or(0),
                };
                let hi = TilePos {
                    x: c.iter()
                        .map(|p| p.x)
                        .max()
                        .unwrap_or(0)
                        .saturating_add(extra_rows),
                    y: c.iter()
                        .map(|p| p.y)
                        .max()
                        .unwrap_or(0)
                        .saturating_add(extra_rows),
                };
                (lo, hi)
            }
            Orientation::Staggered(_) | Orientation::Hexagonal { .. } => {
                let g = self.stagger_grid().expect("staggered");
                let ok = |v: f32| if v.is_finite() { v as f64 } else { 0.0 };
                let (lo, hi) = g.tile_range(ok(x0), ok(y0), ok(x1), ok(y1));
                (
                    lo,
                    TilePos {
                        x: hi.x,
                        y: hi.y.saturating_add(extra_rows),
                    },
                )
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use std::collections::HashMap;

    #[test]
    fn chunked_layers_match_a_plain_map() {
        let mut rng = SplitMix64::new(5);
        let mut layer = TileLayer::new("ground", 8);
        let mut plain: HashMap<TilePos, Tile> = HashMap::new();
        for step in 0..5000 {
            let p = TilePos {
                x: rng.range_u32(0, 80) as i32 - 40,
                y: rng.range_u32(0, 80) as i32 - 40,
            };
            let t = if step % 3 == 0 {
                Tile::default()
            } else {
                Tile::new(rng.range_u32(1, 9))
            };
            layer.set(p, t);
            if t.is_empty() {
                plain.remove(&p);
            } else {
                plain.insert(p, t);
            }
        }
        for (p, t) in &plain {
            assert_eq!(layer.get(*p), *t);
        }
        let listed: HashMap<TilePos, Tile> = layer.tiles().collect();
        assert_eq!(listed, plain);
        // No chunk is kept empty, and each chunk's count is right.
        for (c, ch) in layer.chunks() {
            assert!(ch.filled() > 0, "{c:?} kept empty");
            assert_eq!(
                ch.filled() as usize,
                ch.tiles().iter().filter(|t| !t.is_empty()).count()
            );
        }
        // Clearing everything frees every chunk.
        for p in plain.keys() {
            layer.set(*p, Tile::default());
        }
        assert_eq!(layer.chunks().count(), 0);
        assert_eq!(layer.memory_bytes(), 0);
    }

    #[test]
    fn world_and_tile_conversions() {
        let m = TileMap::new(16, 8, 32).unwrap();
        assert_eq!(m.world_to_tile(0.0, 0.0), TilePos { x: 0, y: 0 });
        assert_eq!(m.world_to_tile(-0.5, 7.99), TilePos { x: -1, y: 0 });
        assert_eq!(m.world_to_tile(33.0, -8.0), TilePos { x: 2, y: -1 });
        assert_eq!(m.tile_to_world(TilePos { x: -2, y: 3 }), (-32.0, 24.0));
        // Isometric: every tile's diamond centre maps back to the tile, and points just
        // inside each vertex too.
        let mut iso = TileMap::new(32, 16, 32).unwrap();
        iso.orientation = Orientation::Isometric;
        for ty in -5..5 {
            for tx in -5..5 {
                let p = TilePos { x: tx, y: ty };
                let (x, y) = iso.tile_to_world(p);
                assert_eq!(iso.world_to_tile(x + 16.0, y + 8.0), p);
                for (dx, dy) in [(16.0, 0.5), (16.0, 15.5), (1.0, 8.0), (31.0, 8.0)] {
                    assert_eq!(iso.world_to_tile(x + dx, y + dy), p, "{p:?} {dx},{dy}");
                }
            }
        }
        assert_eq!(iso.world_to_tile(1.0, 1.0), TilePos { x: -1, y: 0 });
        assert!(TileMap::new(0, 8, 32).is_err());
        assert!(TileMap::new(8, 8, 0).is_err());
        let mut m = m;
        let i = m.add_tile_layer("a");
        m.layers.push(Layer::Objects(ObjectLayer::new("o", vec![])));
        assert!(m.tile_layer(i).is_ok());
        assert_eq!(m.tile_layer(1), Err(TileMapError::NoTileLayer(1)));
        assert_eq!(split(-1, 32), (-1, 31));
        assert_eq!(split(i32::MIN, 32), (i32::MIN / 32, 0));
    }
}
