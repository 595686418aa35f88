//! 2D tile maps (core, no GPU): layered maps stored in chunks, orthogonal or isometric;
//! tilesets with half-texel-inset UVs, properties and animations; solid tiles merged
//! for the 2D world; visible-chunk selection through the 2D quadtree; draw lists
//! ([`TileScene::prepare`] → [`TileQuad`]s) that the GPU pass (`render::TileRenderer`)
//! uploads and the CPU renderer ([`rasterize`], [`render_view`]) draws pixel-exact;
//! Tiled import from JSON (`.tmj`, serde_json) and TMX (`.tmx`, the `tiled` crate), both
//! behind feature `tiled`.
//!
//! Conventions: tile coordinates x right, y down, tile (0, 0) at the top-left; world
//! units are map pixels, y down. Isometric, staggered and hexagonal projections: see
//! [`Orientation`].

mod atlas_pack;
mod chunk_cache;
mod collision;
pub mod demo;
mod draw;
#[cfg(feature = "tiled")]
mod layer_data;
mod load;
mod map;
mod object_art;
mod object_outline;
mod objects;
mod pass;
mod software;
mod stagger;
#[cfg(feature = "tiled")]
mod template;
mod text;
mod tile;
#[cfg(feature = "tiled")]
mod tiled_json;
mod tiled_map;
mod tileset;
#[cfg(feature = "tiled")]
mod tmx;
#[cfg(feature = "tiled")]
mod tmx_fixup;
#[cfg(feature = "tiled")]
mod tsx;
mod visible;

pub use chunk_cache::{
    CachePlan, CacheStats, ChunkCache, PlanDraw, SlotUpload, DEFAULT_POOL_BYTES, MAX_SLOT_QUADS,
};
pub use collision::{map_colliders, map_solid_rects, solid_rects, MapColliders};
pub use draw::{
    quads_in_range, sort_by_bottom, sort_sprites, DrawStats, SceneError, TileQuad, TileScene,
    FLIP_D, FLIP_H, FLIP_V, MAX_IMAGE_COPIES,
};
pub use load::{load_map, open_map};
pub use map::{
    Chunk, ImageLayer, Layer, Orientation, Stagger, StaggerAxis, TileLayer, TileMap, TileMapError,
};
pub use object_art::{bake_objects, BakedObjects, ObjectStyle, ART_PAGE_SIDE, OBJECT_ART_TILESET};
pub use objects::{
    ArtQuad, DrawOrder, MapObject, ObjectLayer, ObjectShape, TextAlign, TextObject, TextVAlign,
    DEFAULT_OBJECT_COLOR,
};
pub use pass::{TileGlobals, TILES_WGSL};
pub use software::{rasterize, render_view, Atlas, TileRenderError, View2};
pub use text::{
    em_scale, is_embedded_family, layout_text, text_coverage, text_decorations, text_face,
    TextLayout, TextLine, EMBEDDED_FONT_FAMILY,
};
pub use tile::{ChunkPos, Tile, TilePos, NO_TINT};
#[cfg(feature = "tiled")]
pub use tiled_json::{load_tiled_json, parse_tiled_json};
pub use tiled_map::{load_atlases, TileImage, TiledError, TiledMap, MISSING_COLORS};
pub use tileset::{
    FillMode, Frame, ObjectAlignment, Property, TileRenderSize, Tileset, TilesetError,
};
#[cfg(feature = "tiled")]
pub use tmx::{load_tmx, parse_tmx};
pub use visible::{ChunkIndex, ChunkStats};
