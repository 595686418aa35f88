//! From a tile map to the world: the map's solid tiles, merged into rectangles, and
//! its tiles' collision shapes become static bodies.

use super::world::{BodyDesc, BodyHandle, BodyKind, Shape, World, WorldError};
use crate::math::Aabb2;
use crate::spatial::Broadphase;
use crate::tiles::{TileMap, Tileset};

pub use crate::tiles::{map_colliders, map_solid_rects};

/// Add one static body to `world` for each collider of `map`
/// ([`crate::tiles::map_colliders`]: merged full-tile solids, whose tileset gives them
/// the boolean `property`, usually `"solid"`, and per-tile collision shapes from the
/// tilesets), in map pixels (y down: give the world +y gravity): boxes, then circles.
/// Returns the new bodies' handles and their bounding boxes, in the same deterministic
/// order.
pub fn add_map_solids<B: Broadphase>(
    world: &mut World<B>,
    map: &TileMap,
    tilesets: &[Tileset],
    property: &str,
) -> Result<Vec<(BodyHandle, Aabb2)>, WorldError> {
    let c = map_colliders(map, tilesets, property);
    let mut out = Vec::with_capacity(c.rects.len() + c.circles.len());
    let mut add = |shape: Shape, centre: glam::Vec2, r: Aabb2| -> Result<(), WorldError> {
        let desc = BodyDesc {
            kind: BodyKind::Static,
            ..BodyDesc::dynamic(shape, centre)
        };
        out.push((world.add_body(desc)?, r));
        Ok(())
    };
    for r in c.rects {
        add(
            Shape::Aabb {
                half: (r.max - r.min) * 0.5,
            },
            r.center(),
            r,
        )?;
    }
    for (centre, radius) in c.circles {
        let half = glam::Vec2::splat(radius);
        add(
            Shape::Circle { radius },
            centre,
            Aabb2::new(centre - half, centre + half),
        )?;
    }
    Ok(out)
}
