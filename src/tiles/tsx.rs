//! Tilesets read by the `tiled` crate (embedded in a TMX map, or `.tsx` files that a
//! TMX or a JSON map refers to) as [`Tileset`]s: grid atlases and image collections,
//! with tile properties and animations.

use super::map::{MapObject, ObjectShape, TextAlign, TextObject, TextVAlign};
use super::tiled_map::{collection_set, sub_rect, LoadedSet, TileImage, TiledError};
use super::tileset::{FillMode, Frame, ObjectAlignment, Property, TileRenderSize, Tileset};

/// A colour's red, green and blue.
pub(super) fn rgb(c: tiled::Color) -> [u8; 3] {
    [c.red, c.green, c.blue]
}

/// The `tiled` crate's object alignment as ours.
pub(super) fn alignment(a: tiled::ObjectAlignment) -> ObjectAlignment {
    use tiled::ObjectAlignment as T;
    match a {
        T::Unspecified => ObjectAlignment::Unspecified,
        T::TopLeft => ObjectAlignment::TopLeft,
        T::Top => ObjectAlignment::Top,
        T::TopRight => ObjectAlignment::TopRight,
        T::Left => ObjectAlignment::Left,
        T::Center => ObjectAlignment::Center,
        T::Right => ObjectAlignment::Right,
        T::BottomLeft => ObjectAlignment::BottomLeft,
        T::Bottom => ObjectAlignment::Bottom,
        T::BottomRight => ObjectAlignment::BottomRight,
    }
}

/// An object's size and shape as the model keeps it (tile objects as rectangles: a
/// collision shape never shows a tile).
pub(super) fn shape_of(s: &tiled::ObjectShape) -> ((f32, f32), ObjectShape) {
    let pts = |p: &[(f32, f32)]| p.iter().map(|&(a, b)| [a, b]).collect();
    match s {
        tiled::ObjectShape::Rect { width, height } => ((*width, *height), ObjectShape::Rect),
        tiled::ObjectShape::Ellipse { width, height } => ((*width, *height), ObjectShape::Ellipse),
        tiled::ObjectShape::Capsule { width, height } => ((*width, *height), ObjectShape::Capsule),
        tiled::ObjectShape::Polygon { points } => ((0.0, 0.0), ObjectShape::Polygon(pts(points))),
        tiled::ObjectShape::Polyline { points } => ((0.0, 0.0), ObjectShape::Polyline(pts(points))),
        tiled::ObjectShape::Point(..) => ((0.0, 0.0), ObjectShape::Point),
        t @ tiled::ObjectShape::Text { width, height, .. } => {
            ((*width, *height), ObjectShape::Text(text_object(t)))
        }
    }
}

/// A text shape the `tiled` crate read as a [`TextObject`] (its style kept).
pub(super) fn text_object(s: &tiled::ObjectShape) -> TextObject {
    let tiled::ObjectShape::Text {
        font_family,
        pixel_size,
        wrap,
        color,
        bold,
        italic,
        underline,
        strikeout,
        kerning,
        halign,
        valign,
        text,
        ..
    } = s
    else {
        return TextObject::new("");
    };
    TextObject {
        text: text.clone(),
        font_family: font_family.clone(),
        pixel_size: *pixel_size as f32,
        wrap: *wrap,
        color: [color.red, color.green, color.blue, color.alpha],
        bold: *bold,
        italic: *italic,
        underline: *underline,
        strikeout: *strikeout,
        kerning: *kerning,
        halign: match halign {
            tiled::HorizontalAlignment::Left => TextAlign::Left,
            tiled::HorizontalAlignment::Center => TextAlign::Center,
            tiled::HorizontalAlignment::Right => TextAlign::Right,
            tiled::HorizontalAlignment::Justify => TextAlign::Justify,
        },
        valign: match valign {
            tiled::VerticalAlignment::Top => TextVAlign::Top,
            tiled::VerticalAlignment::Center => TextVAlign::Center,
            tiled::VerticalAlignment::Bottom => TextVAlign::Bottom,
        },
    }
}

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
                    let size = (dim(img.width), dim(img.height));
                    let rect = t.image_rect.and_then(|r| {
                        sub_rect(
                            r.x as i64,
                            r.y as i64,
                            r.width as i64,
                            r.height as i64,
                            size,
                        )
                    });
                    let (w, h) = rect.map_or(size, |r| (r[2], r[3]));
                    let path = img.source.clone();
                    let transparent = img.transparent_colour.map(rgb);
                    Some((
                        TileImage {
                            id,
                            path,
                            rect,
                            transparent,
                        },
                        w,
                        h,
                    ))
                })
                .collect();
            collection_set(&ts.name, first_gid, tiles)?
        }
    };
    set.tile_offset = [ts.offset_x, ts.offset_y];
    set.object_alignment = alignment(ts.object_alignment);
    set.render_size = match ts.tile_render_size {
        tiled::TileRenderSize::Tile => TileRenderSize::Tile,
        tiled::TileRenderSize::Grid => TileRenderSize::Grid,
    };
    set.fill_mode = match ts.fill_mode {
        tiled::FillMode::Stretch => FillMode::Stretch,
        tiled::FillMode::PreserveAspectFit => FillMode::PreserveAspectFit,
    };
    set.transparent_color = ts
        .image
        .as_ref()
        .and_then(|i| i.transparent_colour)
        .map(rgb);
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
        if let Some(group) = &tile.collision {
            let shapes: Vec<MapObject> = group
                .object_data()
                .iter()
                .map(|o| {
                    let ((width, height), shape) = shape_of(&o.shape);
                    MapObject {
                        id: o.id(),
                        name: o.name.clone(),
                        class: o.user_type.clone(),
                        x: o.x,
                        y: o.y,
                        width,
                        height,
                        rotation: o.rotation,
                        visible: o.visible,
                        shape,
                    }
                })
                .collect();
            if !shapes.is_empty() {
                set.collision.insert(id, shapes);
            }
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
