//! 2D tile maps (core, no GPU): layered maps stored in chunks, tilesets with
//! half-texel-inset UVs and animations, solid tiles merged for the 2D world, and
//! visible-chunk selection through the 2D quadtree. Tile coordinates: x right, y down,
//! tile (0, 0) at the top-left; world units are pixels.
//!
//! In progress (issue 7): the CPU renderer and Tiled JSON import are here; TMX import,
//! the GPU tile pass, the 2D viewer mode and `terrane bench tiles` are not built yet.

mod collision;
pub mod demo;
mod map;
mod software;
mod tiled_json;
mod tileset;
mod visible;

pub use collision::solid_rects;
pub use map::{Chunk, ChunkPos, Layer, MapObject, Tile, TileLayer, TileMap, TileMapError, TilePos};
pub use software::{render_view, Atlas, TileRenderError, View2};
pub use tiled_json::{load_atlases, load_tiled_json, parse_tiled_json, TiledError, TiledMap};
pub use tileset::{Frame, Property, Tileset, TilesetError};
pub use visible::{ChunkIndex, ChunkStats};
