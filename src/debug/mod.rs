//! Renderer-agnostic debug output drawn with tiny-skia (no GPU): top-down pictures of a
//! LOD selection and of a 2D broadphase.

mod map;
mod sprites_map;

pub use map::{draw_lod_map, level_color, MapError, MapOptions};
pub use sprites_map::draw_broadphase_map;
