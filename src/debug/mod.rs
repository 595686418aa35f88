//! Renderer-agnostic debug output: top-down pictures of a LOD selection drawn with
//! tiny-skia (no GPU).

mod map;

pub use map::{draw_lod_map, level_color, MapError, MapOptions};
