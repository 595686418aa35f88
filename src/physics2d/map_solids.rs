//! From a tile map to the world: the map's solid tiles, merged into rectangles, become
//! static boxes.

use super::world::{BodyDesc, BodyHandle, BodyKind, Shape, World, WorldError};
use crate::math::Aabb2;
use crate::spatial::Broadphase;
use crate::tiles::{TileMap, Tileset};

pub use crate::tiles::map_solid_rects;

/// Add one static box body to `world` for each rectangle of `map`'s solid tiles (tiles
/// whose tileset gives them the boolean `property`, usually `"solid"`; see
/// [`map_solid_rects`]), in map pixels (y down: give the world +y gravity). Returns the
/// new bodies' handles and their boxes, in the same deterministic order.
pub fn add_map_solids<B: Broadphase>(
    world: &mut World<B>,
    map: &TileMap,
    tilesets: &[Tileset],
    property: &str,
) -> Result<Vec<(BodyHandle, Aabb2)>, WorldError> {
    let rects = map_solid_rects(map, tilesets, property);
    let mut out = Vec::with_capacity(rects.len());
    for r in rects {
        let desc = BodyDesc {
            kind: BodyKind::Static,
            ..BodyDesc::dynamic(
                Shape::Aabb {
                    half: (r.max - r.min) * 0.5,
                },
                r.center(),
            )
        };
        out.push((world.add_body(desc)?, r));
    }
    Ok(out)
}
