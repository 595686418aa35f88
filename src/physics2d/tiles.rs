//! Solid tiles merged into rectangles, so bodies slide along a floor of many tiles as
//! along one box (no snagging on the seams between tiles) and the broadphase holds a
//! few rectangles instead of every tile.

use crate::math::Aabb2;
use crate::spatial::{merge_rects, TileRect};
use glam::Vec2;

/// A grid of solid and empty tiles: `width × height` tiles of `tile_size` world units,
/// tile `(0, 0)` with its lower-left corner at `origin`, rows going up (+y).
#[derive(Clone, Debug, PartialEq)]
pub struct TileGrid {
    /// Tiles per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Tile side, world units.
    pub tile_size: f32,
    /// World position of tile (0, 0)'s lower-left corner.
    pub origin: Vec2,
    /// Row by row from the bottom: `solid[y · width + x]`.
    pub solid: Vec<bool>,
}

/// Why a tile grid was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TileError {
    /// `solid.len() != width · height`.
    #[error("tile grid has {got} cells, expected {width} × {height}")]
    Size {
        /// Cells given.
        got: usize,
        /// Tiles per row.
        width: u32,
        /// Rows.
        height: u32,
    },
    /// Tile size not finite and positive, or origin not finite.
    #[error("tile size must be finite and > 0 and the origin finite")]
    Geometry,
}

impl TileGrid {
    /// An empty grid.
    pub fn new(width: u32, height: u32, tile_size: f32, origin: Vec2) -> Self {
        Self {
            width,
            height,
            tile_size,
            origin,
            solid: vec![false; width as usize * height as usize],
        }
    }

    /// Check sizes and geometry.
    pub fn check(&self) -> Result<(), TileError> {
        if self.solid.len() as u64 != self.width as u64 * self.height as u64 {
            return Err(TileError::Size {
                got: self.solid.len(),
                width: self.width,
                height: self.height,
            });
        }
        if !(self.tile_size.is_finite() && self.tile_size > 0.0 && self.origin.is_finite()) {
            return Err(TileError::Geometry);
        }
        Ok(())
    }

    /// Whether tile `(x, y)` is solid (false outside the grid).
    pub fn is_solid(&self, x: u32, y: u32) -> bool {
        x < self.width && y < self.height && self.solid[(y * self.width + x) as usize]
    }

    /// Set tile `(x, y)` (ignored outside the grid).
    pub fn set(&mut self, x: u32, y: u32, solid: bool) {
        if x < self.width && y < self.height {
            self.solid[(y * self.width + x) as usize] = solid;
        }
    }

    /// The solid tiles as disjoint rectangles (see [`merge_rects`]).
    pub fn merged(&self) -> Vec<TileRect> {
        merge_rects(self.width, self.height, |x, y| self.is_solid(x, y))
    }

    /// World box of a tile rectangle.
    pub fn rect_box(&self, r: &TileRect) -> Aabb2 {
        let s = self.tile_size;
        Aabb2::new(
            self.origin + Vec2::new(r.x0 as f32, r.y0 as f32) * s,
            self.origin + Vec2::new(r.x1 as f32, r.y1 as f32) * s,
        )
    }
}
