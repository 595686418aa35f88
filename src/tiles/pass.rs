//! What a GPU tile pass needs that is not GPU code, shared by Terrane's pass
//! (`render::TileRenderer`) and the Bevy plugin's: the shader and its uniform.

use super::software::View2;
use bytemuck::{Pod, Zeroable};

/// WGSL of the tile pass (`shaders/tiles.wgsl`): one instanced 4-vertex strip per
/// [`super::TileQuad`], texels fetched from a texture array of atlases (layer = the
/// quad's atlas index), straight alpha out.
pub const TILES_WGSL: &str = include_str!("../../shaders/tiles.wgsl");

/// The tile pass's uniform (`Globals` in tiles.wgsl), 32 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct TileGlobals {
    /// World point at the target's top-left, map pixels (y down).
    pub origin: [f32; 2],
    /// Screen pixels per map pixel.
    pub zoom: f32,
    _pad: f32,
    /// Target size, pixels.
    pub target: [f32; 2],
    _pad2: [f32; 2],
}

impl TileGlobals {
    /// The uniform for `view` on a `width × height` target; an error for a zoom that is
    /// not finite and positive or a non-finite origin.
    pub fn new(view: View2, (width, height): (u32, u32)) -> Result<Self, String> {
        if !(view.zoom > 0.0 && view.zoom.is_finite() && view.x.is_finite() && view.y.is_finite()) {
            return Err(format!("bad 2D camera {view:?}"));
        }
        Ok(Self {
            origin: [view.x, view.y],
            zoom: view.zoom,
            _pad: 0.0,
            target: [width.max(1) as f32, height.max(1) as f32],
            _pad2: [0.0; 2],
        })
    }
}
