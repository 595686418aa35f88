//! Tilesets read by the `tiled` crate (embedded in a TMX map, or `.tsx` files that a
//! TMX or a JSON map refers to) as [`Tileset`]s: grid atlases and image collections,
//! with tile properties and animations.

use super::tiled_map::{collection_set, LoadedSet, TiledError};
use super::tileset::{Frame, Property, Tileset};

/// A tileset the `tiled` crate read (from a TMX map or a `.tsx` file) as a [`Tileset`]
/// whose local tile 0 has global id `first_gid`, with its image path.
pub(super) fn tileset_from_tiled(
    ts: &tiled::Tileset,
    first_gid: u32,
) -> Result<LoadedSet, TiledError> {
    let invalid = |e: super::tileset::TilesetError| {
        TiledError::Invalid(format!("tileset {:?}: {e}", ts.name))
    };
    let dim = |v: i32| u32::try_from(v).unwrap_or(0);
    let (mut set, image, tile_images) = match &ts.image {
        Some(img) => (
            Tileset::new(
                ts.name.clone(),
                first_gid,
                (ts.tile_width, ts.tile_height),
                ts.margin,
                ts.spacing,
                (dim(img.width), dim(img.height)),
            )
            .map_err(invalid)?
            .with_grid(Some(ts.columns), Some(ts.tilecount))
            .0,
            img.source.clone(),
            Vec::new(),
        ),
        None => {
            // An image collection: one image per tile, packed into one atlas.
            let tiles = ts
                .tiles()
                .filter_map(|(id, t)| {
                    let img = t.image.as_ref()?;
                    Some((id, img.source.clone(), dim(img.width), dim(img.height)))
                })
                .collect();
            collection_set(&ts.name, first_gid, tiles)?
        }
    };
    set.tile_offset = [ts.offset_x, ts.offset_y];
    for (id, tile) in ts.tiles() {
        for (name, v) in &tile.properties {
            let p = match v {
                tiled::PropertyValue::BoolValue(b) => Property::Bool(*b),
                tiled::PropertyValue::IntValue(i) => Property::Int(*i as i64),
                tiled::PropertyValue::FloatValue(f) => Property::Float(*f as f64),
                tiled::PropertyValue::StringValue(s) | tiled::PropertyValue::FileValue(s) => {
                    Property::Str(s.clone())
                }
                other => Property::Str(format!("{other:?}")),
            };
            set.properties
                .entry(id)
                .or_default()
                .insert(name.clone(), p);
        }
        if let Some(anim) = &tile.animation {
            let frames = anim
                .iter()
                .map(|f| Frame {
                    tile: f.tile_id,
                    duration_ms: f.duration,
                })
                .collect();
            set.set_animation(id, frames)
                .map_err(|e| TiledError::Invalid(format!("tileset {:?}: {e}", ts.name)))?;
        }
    }
    Ok((set, image, tile_images))
}
