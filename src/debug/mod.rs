//! Renderer-agnostic debug output: top-down pictures of a LOD selection and of a 2D
//! broadphase drawn with tiny-skia (no GPU), with legends and scale bars, and debug
//! lines as plain data.

mod legend;
mod lines;
mod map;
mod sprites_map;

pub use legend::{draw_legend, draw_scale_bar, draw_text, round_length, text_width};
pub use lines::{frustum_lines, marker_lines, node_box_lines, ring_lines, DebugLine};
pub use map::{draw_lod_map, level_color, MapError, MapOptions};
pub use sprites_map::draw_broadphase_map;
