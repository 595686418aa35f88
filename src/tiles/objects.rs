//! What an object layer holds: Tiled's objects as data ([`MapObject`],
//! [`ObjectShape`], text with its style in [`TextObject`]), the layer itself
//! ([`ObjectLayer`]: colour, draw order) and the quads its shapes are drawn with once
//! baked ([`ArtQuad`]).

use super::tile::{Tile, NO_TINT};

/// What an object on an object layer is: Tiled's shapes, kept as data so that a game
/// can turn them into colliders, triggers or spawn points.
///
/// Sizes and vertices are in map pixels, relative to the object's position
/// ([`MapObject::x`], [`MapObject::y`]), before its rotation. On isometric maps they are
/// in Tiled's object space (not projected); only the position is converted.
#[derive(Clone, Debug, PartialEq)]
pub enum ObjectShape {
    /// A tile drawn as a sprite, stretched to the object's `width × height` (the image's
    /// own size where those are 0) and rotated about Tiled's anchor (see
    /// [`MapObject::rotation`]); the object's position is the unrotated image's top-left.
    Tile(Tile),
    /// A rectangle, `width × height` from the position (its top-left).
    Rect,
    /// An ellipse inscribed in the `width × height` box.
    Ellipse,
    /// A capsule (a stadium: a rectangle with round ends along its longer side)
    /// inscribed in the `width × height` box.
    Capsule,
    /// A point (size 0).
    Point,
    /// A closed polygon; vertices relative to the position.
    Polygon(Vec<[f32; 2]>),
    /// An open polyline; vertices relative to the position.
    Polyline(Vec<[f32; 2]>),
    /// Text laid out in the `width × height` box, with its style.
    Text(TextObject),
}

/// Horizontal alignment of a text object's lines in its box (Tiled's `halign`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TextAlign {
    /// Lines start at the box's left edge (Tiled's default).
    #[default]
    Left,
    /// Lines are centred.
    Center,
    /// Lines end at the box's right edge.
    Right,
    /// Wrapped lines fill the box's width (the extra space shared between words);
    /// a paragraph's last line is left-aligned.
    Justify,
}

/// Vertical alignment of a text object's lines in its box (Tiled's `valign`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TextVAlign {
    /// From the box's top (Tiled's default).
    #[default]
    Top,
    /// Centred.
    Center,
    /// Ending at the box's bottom.
    Bottom,
}

/// A text object's text and style (Tiled's `<text>` element; the defaults are Tiled's).
#[derive(Clone, Debug, PartialEq)]
pub struct TextObject {
    /// The text; `\n` starts a new line.
    pub text: String,
    /// Font family as Tiled names it (`"sans-serif"` by default). Terrane draws with
    /// its embedded DejaVu Sans; another family falls back to it with a warning.
    pub font_family: String,
    /// Font size: the em, in map pixels (Tiled's `pixelsize`, 16 by default).
    pub pixel_size: f32,
    /// Break lines at word boundaries (anywhere inside a word too long for the box) to
    /// fit the box's width.
    pub wrap: bool,
    /// Colour, RGBA8 (black by default).
    pub color: [u8; 4],
    /// Bold face.
    pub bold: bool,
    /// Italic (oblique) face.
    pub italic: bool,
    /// A line under each line of text.
    pub underline: bool,
    /// A line through each line of text.
    pub strikeout: bool,
    /// Apply the font's kerning (on by default).
    pub kerning: bool,
    /// Horizontal alignment.
    pub halign: TextAlign,
    /// Vertical alignment.
    pub valign: TextVAlign,
}

impl TextObject {
    /// `text` in Tiled's default style.
    pub fn new(text: impl Into<String>) -> Self {
        Self {
            text: text.into(),
            font_family: "sans-serif".into(),
            pixel_size: 16.0,
            wrap: false,
            color: [0, 0, 0, 255],
            bold: false,
            italic: false,
            underline: false,
            strikeout: false,
            kerning: true,
            halign: TextAlign::Left,
            valign: TextVAlign::Top,
        }
    }
}

impl ObjectShape {
    /// Tiled's name of the shape (`"tile"`, `"rectangle"`, `"ellipse"`, `"capsule"`,
    /// `"point"`, `"polygon"`, `"polyline"`, `"text"`).
    pub fn kind(&self) -> &'static str {
        match self {
            ObjectShape::Tile(_) => "tile",
            ObjectShape::Rect => "rectangle",
            ObjectShape::Ellipse => "ellipse",
            ObjectShape::Capsule => "capsule",
            ObjectShape::Point => "point",
            ObjectShape::Polygon(_) => "polygon",
            ObjectShape::Polyline(_) => "polyline",
            ObjectShape::Text(_) => "text",
        }
    }
}

/// Something placed on an object layer, in map pixels (y down).
#[derive(Clone, Debug, PartialEq)]
pub struct MapObject {
    /// Tiled's object id (0 when the file has none).
    pub id: u32,
    /// Name.
    pub name: String,
    /// Tiled's class (`type` in older files), empty when unset.
    pub class: String,
    /// Left of the object's box (the image's left for a tile object), world pixels.
    pub x: f32,
    /// Top of the object's box (the image's top for a tile object), world pixels.
    pub y: f32,
    /// Width, pixels (0 for points, polygons and polylines).
    pub width: f32,
    /// Height, pixels.
    pub height: f32,
    /// Rotation, degrees clockwise, about Tiled's anchor: the top-left for shapes, the
    /// bottom-left of a tile object (bottom-centre on isometric maps).
    pub rotation: f32,
    /// Shown in Tiled.
    pub visible: bool,
    /// What the object is.
    pub shape: ObjectShape,
}

impl MapObject {
    /// A tile object (a sprite) whose image's top-left is at `(x, y)`, drawn
    /// `width × height` pixels (see [`ObjectShape::Tile`]).
    pub fn sprite(
        name: impl Into<String>,
        tile: Tile,
        (x, y): (f32, f32),
        (width, height): (f32, f32),
    ) -> Self {
        Self {
            id: 0,
            name: name.into(),
            class: String::new(),
            x,
            y,
            width,
            height,
            rotation: 0.0,
            visible: true,
            shape: ObjectShape::Tile(tile),
        }
    }

    /// The tile, for a tile object.
    pub fn tile(&self) -> Option<Tile> {
        match self.shape {
            ObjectShape::Tile(t) => Some(t),
            _ => None,
        }
    }
}

/// A layer of objects (Tiled's object group).
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectLayer {
    /// Name.
    pub name: String,
    /// Drawn at all (hidden layers' objects are still data for the game).
    pub visible: bool,
    /// Opacity 0..1 of its tile objects.
    pub opacity: f32,
    /// Drawing offset, map pixels.
    pub offset: [f32; 2],
    /// Parallax factor per axis (see [`TileMap::layer_shift`]).
    pub parallax: [f32; 2],
    /// Tint of its tile objects, RGBA8.
    pub tint: [u8; 4],
    /// The colour its shapes are drawn in, RGBA8 (Tiled's layer `color`;
    /// [`DEFAULT_OBJECT_COLOR`] when unset).
    pub color: [u8; 4],
    /// The objects, in file order.
    pub objects: Vec<MapObject>,
    /// The order its objects are drawn in (Tiled's `draworder`).
    pub draw_order: DrawOrder,
    /// How its shape, point and text objects are drawn: quads showing images baked by
    /// [`crate::tiles::bake_objects`], by object index; empty until then (only tile
    /// objects are drawn). Derived data: rebake after changing the objects.
    pub art: Vec<ArtQuad>,
}

/// The order an object layer's objects are drawn in (Tiled's `draworder`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DrawOrder {
    /// Sorted by their y, top first (Tiled's default, `topdown`): a shape's top, a tile
    /// object's anchor (by default its bottom); equal ys keep file order.
    #[default]
    TopDown,
    /// In file order (`index`), as arranged in the editor.
    Index,
}

/// Tiled's colour for objects on a layer that names none (`Qt::gray`, `#a0a0a4`).
pub const DEFAULT_OBJECT_COLOR: [u8; 4] = [160, 160, 164, 255];

/// One quad of a non-tile object's baked image (see [`ObjectLayer::art`]), in the
/// layer's own coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArtQuad {
    /// Index of the object in [`ObjectLayer::objects`] (quads are sorted by it, so
    /// they are drawn in file order among the tile objects).
    pub object: u32,
    /// Global id of the baked image (a tile of the object-art tileset).
    pub gid: u32,
    /// World position of the image's top-left, map pixels; the quad rotates about it.
    pub pos: [f32; 2],
    /// Size drawn, map pixels.
    pub dst: [f32; 2],
    /// Rotation about `pos`, radians, clockwise on screen.
    pub rotation: f32,
}

impl ObjectLayer {
    /// A visible, untinted layer of `objects`, drawn in their order.
    pub fn new(name: impl Into<String>, objects: Vec<MapObject>) -> Self {
        Self {
            name: name.into(),
            visible: true,
            opacity: 1.0,
            offset: [0.0; 2],
            parallax: [1.0; 2],
            tint: NO_TINT,
            color: DEFAULT_OBJECT_COLOR,
            objects,
            draw_order: DrawOrder::Index,
            art: Vec::new(),
        }
    }
}
