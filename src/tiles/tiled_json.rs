//! Tiled JSON (`.tmj`) import with serde: orthogonal, isometric, staggered and
//! hexagonal maps, finite or infinite (chunked) tile layers with CSV-style data, object
//! layers (tile objects as sprites, points, rectangles, ellipses, capsules, polygons,
//! polylines, text), image layers, groups (offsets, opacity, tint and parallax
//! combined down the tree), object templates (`.tj` and `.tx`), embedded tilesets with
//! tile offsets, properties, animations and collision shapes. Unknown layer types and
//! templates that cannot be read are skipped with a warning in [`TiledMap::warnings`];
//! what cannot be read at all is an error naming it (oblique maps). Layer data: CSV
//! arrays or base64 (none, zlib, gzip, zstd). External tilesets: `.tsj`/`.json` and
//! `.tsx`, paths relative to the map.
//!
//! One file for one format: the map, its layers and objects, embedded and `.tsj`
//! tilesets and the `.tsj` → TSX conversion for TMX maps all read the same serde
//! model of Tiled JSON (`JMap`, `JLayer`, `JTileset`, …); templates live in
//! `template.rs`, layer data decoding in `layer_data.rs`.

use super::layer_data::decode_gids;
use super::map::{
    DrawOrder, Layer, MapObject, ObjectShape, Orientation, Stagger, StaggerAxis, TextAlign,
    TextObject, TextVAlign, Tile, TileLayer, TileMap, TilePos,
};
use super::tiled_map::{
    atlas_size, collection_set, image_layer_set, parse_color, sub_rect, tiled_object_to_world,
    Inherit, LoadedSet, TileImage, TiledError, TiledMap, MAX_LAYER_TILES,
};
use super::tileset::{FillMode, Frame, ObjectAlignment, Property, TileRenderSize, Tileset};
use serde::Deserialize;
use std::path::Path;

#[derive(Deserialize)]
struct JMap {
    #[serde(default = "orthogonal")]
    orientation: String,
    tilewidth: u32,
    tileheight: u32,
    #[serde(default)]
    infinite: bool,
    #[serde(default)]
    layers: Vec<JLayer>,
    #[serde(default)]
    tilesets: Vec<JTileset>,
    staggeraxis: Option<String>,
    staggerindex: Option<String>,
    #[serde(default)]
    hexsidelength: i64,
    #[serde(default)]
    parallaxoriginx: f32,
    #[serde(default)]
    parallaxoriginy: f32,
}

fn orthogonal() -> String {
    "orthogonal".into()
}

#[derive(Deserialize)]
struct JLayer {
    #[serde(rename = "type")]
    kind: String,
    #[serde(default)]
    name: String,
    #[serde(default = "yes")]
    visible: bool,
    #[serde(default = "one")]
    opacity: f32,
    #[serde(default)]
    width: u32,
    #[serde(default)]
    height: u32,
    #[serde(default)]
    x: i32,
    #[serde(default)]
    y: i32,
    data: Option<serde_json::Value>,
    encoding: Option<String>,
    compression: Option<String>,
    chunks: Option<Vec<JChunk>>,
    #[serde(default)]
    objects: Vec<serde_json::Value>,
    #[serde(default)]
    layers: Vec<JLayer>,
    #[serde(default)]
    offsetx: f32,
    #[serde(default)]
    offsety: f32,
    #[serde(default = "one")]
    parallaxx: f32,
    #[serde(default = "one")]
    parallaxy: f32,
    tintcolor: Option<String>,
    /// An object layer's colour.
    color: Option<String>,
    /// An object layer's `"topdown"` (default) or `"index"`.
    draworder: Option<String>,
    /// An image layer's transparent colour.
    transparentcolor: Option<String>,
    /// An image layer's image.
    image: Option<String>,
    #[serde(default)]
    imagewidth: u32,
    #[serde(default)]
    imageheight: u32,
    #[serde(default)]
    repeatx: bool,
    #[serde(default)]
    repeaty: bool,
}

fn yes() -> bool {
    true
}
fn one() -> f32 {
    1.0
}

#[derive(Deserialize)]
struct JChunk {
    x: i32,
    y: i32,
    width: u32,
    height: u32,
    data: serde_json::Value,
}

#[derive(Deserialize)]
struct JObject {
    #[serde(default)]
    id: u32,
    #[serde(default)]
    name: String,
    #[serde(default, alias = "type")]
    class: String,
    #[serde(default)]
    x: f32,
    #[serde(default)]
    y: f32,
    #[serde(default)]
    width: f32,
    #[serde(default)]
    height: f32,
    #[serde(default)]
    rotation: f32,
    #[serde(default = "yes")]
    visible: bool,
    gid: Option<u32>,
    #[serde(default)]
    point: bool,
    #[serde(default)]
    ellipse: bool,
    #[serde(default)]
    capsule: bool,
    polygon: Option<Vec<JPoint>>,
    polyline: Option<Vec<JPoint>>,
    text: Option<JText>,
}

#[derive(Deserialize)]
struct JPoint {
    x: f32,
    y: f32,
}

#[derive(Deserialize)]
struct JText {
    #[serde(default)]
    text: String,
    #[serde(default = "sans")]
    fontfamily: String,
    #[serde(default = "sixteen")]
    pixelsize: f32,
    #[serde(default)]
    wrap: bool,
    color: Option<String>,
    #[serde(default)]
    bold: bool,
    #[serde(default)]
    italic: bool,
    #[serde(default)]
    underline: bool,
    #[serde(default)]
    strikeout: bool,
    #[serde(default = "yes")]
    kerning: bool,
    #[serde(default)]
    halign: String,
    #[serde(default)]
    valign: String,
}

fn sans() -> String {
    "sans-serif".into()
}
fn sixteen() -> f32 {
    16.0
}

impl JText {
    /// As the model keeps it (unknown alignments and colours: Tiled's defaults).
    fn to_object(&self) -> TextObject {
        let d = TextObject::new(self.text.clone());
        TextObject {
            font_family: self.fontfamily.clone(),
            pixel_size: if self.pixelsize.is_finite() && self.pixelsize > 0.0 {
                self.pixelsize
            } else {
                d.pixel_size
            },
            wrap: self.wrap,
            color: self
                .color
                .as_deref()
                .and_then(parse_color)
                .unwrap_or(d.color),
            bold: self.bold,
            italic: self.italic,
            underline: self.underline,
            strikeout: self.strikeout,
            kerning: self.kerning,
            halign: match self.halign.as_str() {
                "center" => TextAlign::Center,
                "right" => TextAlign::Right,
                "justify" => TextAlign::Justify,
                _ => TextAlign::Left,
            },
            valign: match self.valign.as_str() {
                "center" => TextVAlign::Center,
                "bottom" => TextVAlign::Bottom,
                _ => TextVAlign::Top,
            },
            ..d
        }
    }
}

#[derive(Deserialize)]
struct JTileset {
    /// Absent in a tileset file (`.tsj`); the map's entry gives it.
    #[serde(default)]
    firstgid: u32,
    source: Option<String>,
    #[serde(default)]
    name: String,
    image: Option<String>,
    #[serde(default)]
    imagewidth: u32,
    #[serde(default)]
    imageheight: u32,
    #[serde(default)]
    tilewidth: u32,
    #[serde(default)]
    tileheight: u32,
    #[serde(default)]
    margin: u32,
    #[serde(default)]
    spacing: u32,
    columns: Option<u32>,
    tilecount: Option<u32>,
    #[serde(default)]
    tiles: Vec<JTile>,
    tileoffset: Option<JPoint>,
    objectalignment: Option<String>,
    /// `"tile"` (default) or `"grid"`.
    tilerendersize: Option<String>,
    /// `"stretch"` (default) or `"preserve-aspect-fit"`.
    fillmode: Option<String>,
    transparentcolor: Option<String>,
}

impl JTileset {
    /// Its `transparentcolor` as RGB (ignored when not a colour).
    fn transparent(&self) -> Option<[u8; 3]> {
        let c = parse_color(self.transparentcolor.as_deref()?)?;
        Some([c[0], c[1], c[2]])
    }
}

#[derive(Deserialize)]
struct JTile {
    id: u32,
    /// An image-collection tile's own image.
    image: Option<String>,
    #[serde(default)]
    imagewidth: u32,
    #[serde(default)]
    imageheight: u32,
    /// A collection tile's sub-rectangle of its image (Tiled 1.9).
    #[serde(default)]
    x: i64,
    #[serde(default)]
    y: i64,
    #[serde(default)]
    width: i64,
    #[serde(default)]
    height: i64,
    #[serde(default)]
    properties: Vec<JProperty>,
    #[serde(default)]
    animation: Vec<JFrame>,
    /// Collision shapes.
    objectgroup: Option<JObjectGroup>,
}

#[derive(Deserialize)]
struct JObjectGroup {
    #[serde(default)]
    objects: Vec<JObject>,
}

#[derive(Deserialize)]
struct JProperty {
    name: String,
    #[serde(rename = "type", default)]
    kind: String,
    value: serde_json::Value,
}

#[derive(Deserialize)]
struct JFrame {
    tileid: u32,
    duration: u32,
}

const FLIP_H: u32 = 0x8000_0000;
const FLIP_V: u32 = 0x4000_0000;
const FLIP_D: u32 = 0x2000_0000;
const ROTATED_HEX: u32 = 0x1000_0000;

fn tile_of(raw: u32) -> Tile {
    Tile {
        gid: raw & !(FLIP_H | FLIP_V | FLIP_D | ROTATED_HEX),
        flip_h: raw & FLIP_H != 0,
        flip_v: raw & FLIP_V != 0,
        flip_d: raw & FLIP_D != 0,
    }
}

/// A layer's or chunk's gids: a JSON array (CSV format), or base64 text, optionally
/// compressed, holding `count` ids.
fn gids(
    v: &serde_json::Value,
    encoding: Option<&str>,
    compression: Option<&str>,
    count: u64,
    what: &str,
) -> Result<Vec<u32>, TiledError> {
    if encoding == Some("base64") {
        let text = v.as_str().ok_or_else(|| {
            TiledError::Invalid(format!("{what}: base64 layer data is not a string"))
        })?;
        if count > MAX_LAYER_TILES {
            return Err(TiledError::Invalid(format!(
                "{what}: {count} tiles is over the {MAX_LAYER_TILES}-tile limit"
            )));
        }
        return decode_gids(text, compression.unwrap_or(""), count as usize)
            .map_err(|m| TiledError::Invalid(format!("{what}: {m}")));
    }
    if let Some(e) = encoding.filter(|e| *e != "csv") {
        return Err(TiledError::Unsupported(format!(
            "{what}: layer encoding {e:?} (csv or base64)"
        )));
    }
    match v {
        serde_json::Value::Array(a) => a
            .iter()
            .map(|x| {
                x.as_u64()
                    .and_then(|n| u32::try_from(n).ok())
                    .ok_or_else(|| TiledError::Invalid(format!("{what}: {x} is not a tile id")))
            })
            .collect(),
        serde_json::Value::String(_) => Err(TiledError::Invalid(format!(
            "{what}: layer data is a string but the layer has no base64 encoding"
        ))),
        _ => Err(TiledError::Invalid(format!(
            "{what}: layer data is not an array"
        ))),
    }
}

fn fill(
    layer: &mut TileLayer,
    data: &[u32],
    (x0, y0): (i32, i32),
    w: u32,
    h: u32,
    what: &str,
) -> Result<(), TiledError> {
    if data.len() as u64 != w as u64 * h as u64 {
        return Err(TiledError::Invalid(format!(
            "{what}: {} tiles of data for {w}×{h}",
            data.len()
        )));
    }
    for (i, &raw) in data.iter().enumerate() {
        let t = tile_of(raw);
        if !t.is_empty() {
            let p = TilePos {
                x: x0 + (i as u32 % w.max(1)) as i32,
                y: y0 + (i as u32 / w.max(1)) as i32,
            };
            layer.set(p, t);
        }
    }
    Ok(())
}

/// One Tiled object as a [`MapObject`] (position converted to world pixels; a tile
/// object's position moved from Tiled's anchor to the image's top-left).
fn object(map: &TileMap, o: &JObject, align: &dyn Fn(u32) -> ObjectAlignment) -> MapObject {
    let (x, y) = tiled_object_to_world(map, o.x, o.y);
    let shape = shape_of(o);
    let (x, y) = match shape {
        // Tiled places tile objects by their anchor: the tileset's alignment, by
        // default bottom-left (bottom-centre on isometric maps).
        ObjectShape::Tile(t) => {
            let (ax, ay) = align(t.gid).fraction(map.orientation == Orientation::Isometric);
            (x - ax * o.width, y - ay * o.height)
        }
        _ => (x, y),
    };
    MapObject {
        x,
        y,
        ..local_object(o, shape)
    }
}

/// An object as it is in the file (a tile's collision shape: pixels from the tile
/// image's top-left).
fn local_object(o: &JObject, shape: ObjectShape) -> MapObject {
    MapObject {
        id: o.id,
        name: o.name.clone(),
        class: o.class.clone(),
        x: o.x,
        y: o.y,
        width: o.width,
        height: o.height,
        rotation: o.rotation,
        visible: o.visible,
        shape,
    }
}

fn shape_of(o: &JObject) -> ObjectShape {
    let pts = |v: &[JPoint]| v.iter().map(|p| [p.x, p.y]).collect();
    if let Some(g) = o.gid {
        ObjectShape::Tile(tile_of(g))
    } else if o.point {
        ObjectShape::Point
    } else if o.ellipse {
        ObjectShape::Ellipse
    } else if o.capsule {
        ObjectShape::Capsule
    } else if let Some(p) = &o.polygon {
        ObjectShape::Polygon(pts(p))
    } else if let Some(p) = &o.polyline {
        ObjectShape::Polyline(pts(p))
    } else if let Some(t) = &o.text {
        ObjectShape::Text(t.to_object())
    } else {
        ObjectShape::Rect
    }
}

/// What [`layers`] reads into besides the map: warnings, and the one-tile tilesets of
/// image layers (given gids from `next_gid` on).
struct Ctx<'a> {
    dir: &'a Path,
    /// `(first gid, end gid, alignment)` of the map's tilesets.
    aligns: Vec<(u32, u32, ObjectAlignment)>,
    infinite: bool,
    warnings: Vec<String>,
    next_gid: u32,
    extra: Vec<LoadedSet>,
    templates: super::template::Templates,
}

fn layers(map: &mut TileMap, ls: &[JLayer], up: &Inherit, cx: &mut Ctx) -> Result<(), TiledError> {
    for l in ls {
        let what = format!("layer {:?}", l.name);
        let tint = match &l.tintcolor {
            Some(t) => Some(parse_color(t).ok_or_else(|| {
                TiledError::Invalid(format!(
                    "{what}: tint colour {t:?} is not #RRGGBB or #AARRGGBB"
                ))
            })?),
            None => None,
        };
        let me = up.with(
            l.visible,
            l.opacity,
            [l.offsetx, l.offsety],
            [l.parallaxx, l.parallaxy],
            tint,
        );
        match l.kind.as_str() {
            "tilelayer" => {
                let (enc, comp) = (l.encoding.as_deref(), l.compression.as_deref());
                let mut layer = me.tile_layer(&l.name, map.chunk_size);
                if cx.infinite {
                    for c in l.chunks.iter().flatten() {
                        fill(
                            &mut layer,
                            &gids(&c.data, enc, comp, c.width as u64 * c.height as u64, &what)?,
                            (c.x, c.y),
                            c.width,
                            c.height,
                            &what,
                        )?;
                    }
                } else {
                    let data = l
                        .data
                        .as_ref()
                        .ok_or_else(|| TiledError::Invalid(format!("{what}: no data")))?;
                    fill(
                        &mut layer,
                        &gids(data, enc, comp, l.width as u64 * l.height as u64, &what)?,
                        (l.x, l.y),
                        l.width,
                        l.height,
                        &what,
                    )?;
                }
                map.layers.push(Layer::Tiles(layer));
            }
            "objectgroup" => {
                let mut objects = Vec::new();
                for v in &l.objects {
                    let v = match v.get("template").and_then(|t| t.as_str()) {
                        Some(t) => {
                            let path = cx.dir.join(t);
                            let loaders = super::template::Loaders {
                                tileset: &external_tileset,
                                tsj_to_tsx: &tsj_to_tsx,
                            };
                            match cx
                                .templates
                                .resolve_json(&path, v, &mut cx.next_gid, &loaders)
                            {
                                Ok(v) => v,
                                Err(e) => {
                                    cx.warnings.push(format!(
                                        "{what}: object {} uses template {}: {e}; skipped",
                                        v.get("id").map_or("?".into(), |i| i.to_string()),
                                        path.display()
                                    ));
                                    continue;
                                }
                            }
                        }
                        None => v.clone(),
                    };
                    let o: JObject = serde_json::from_value(v)
                        .map_err(|e| TiledError::Json(format!("{what}: object: {e}")))?;
                    let align = |gid: u32| {
                        cx.aligns
                            .iter()
                            .find(|a| a.0 <= gid && gid < a.1)
                            .map(|a| a.2)
                            .or_else(|| cx.templates.alignment(gid))
                            .unwrap_or_default()
                    };
                    objects.push(object(map, &o, &align));
                }
                let color = l.color.as_deref().and_then(parse_color);
                let order = match l.draworder.as_deref() {
                    Some("index") => DrawOrder::Index,
                    _ => DrawOrder::TopDown,
                };
                map.layers
                    .push(me.object_layer(&l.name, color, order, objects));
            }
            "group" => layers(map, &l.layers, &me, cx)?,
            "imagelayer" => {
                let Some(image) = l.image.as_deref().filter(|i| !i.is_empty()) else {
                    continue;
                };
                let gid = cx.next_gid;
                let mut set = image_layer_set(
                    &l.name,
                    gid,
                    cx.dir.join(image),
                    (l.imagewidth, l.imageheight),
                )?;
                set.0.transparent_color = l
                    .transparentcolor
                    .as_deref()
                    .and_then(parse_color)
                    .map(|c| [c[0], c[1], c[2]]);
                cx.next_gid = gid
                    .checked_add(1)
                    .ok_or_else(|| TiledError::Invalid("more than 2³² tile ids".into()))?;
                cx.extra.push(set);
                map.layers
                    .push(me.image_layer(&l.name, gid, (l.repeatx, l.repeaty)));
            }
            other => cx
                .warnings
                .push(format!("{what}: unknown layer type {other:?}; skipped")),
        }
    }
    Ok(())
}

/// A map's orientation from Tiled's names.
pub(super) fn orientation_of(
    orientation: &str,
    axis: Option<&str>,
    index: Option<&str>,
    side: i64,
) -> Result<Orientation, TiledError> {
    let stagger = || -> Result<Stagger, TiledError> {
        let axis = match axis.unwrap_or("y") {
            "x" => StaggerAxis::X,
            "y" => StaggerAxis::Y,
            other => {
                return Err(TiledError::Invalid(format!(
                    "stagger axis {other:?} (x or y)"
                )))
            }
        };
        let even = match index.unwrap_or("odd") {
            "odd" => false,
            "even" => true,
            other => {
                return Err(TiledError::Invalid(format!(
                    "stagger index {other:?} (odd or even)"
                )))
            }
        };
        Ok(Stagger { axis, even })
    };
    Ok(match orientation {
        "orthogonal" => Orientation::Orthogonal,
        "isometric" => Orientation::Isometric,
        "staggered" => Orientation::Staggered(stagger()?),
        "hexagonal" => Orientation::Hexagonal {
            stagger: stagger()?,
            side_length: u32::try_from(side)
                .ok()
                .filter(|s| *s < 1 << 16)
                .ok_or_else(|| TiledError::Invalid(format!("hex side length {side}")))?,
        },
        other => {
            return Err(TiledError::Unsupported(format!(
                "{other} orientation (orthogonal, isometric, staggered and hexagonal maps)"
            )))
        }
    })
}

/// Parse a Tiled JSON map held in memory; tileset image paths are resolved against
/// `dir` (not read).
pub fn parse_tiled_json(text: &str, dir: &Path) -> Result<TiledMap, TiledError> {
    let j: JMap = serde_json::from_str(text).map_err(|e| TiledError::Json(e.to_string()))?;
    let orientation = orientation_of(
        &j.orientation,
        j.staggeraxis.as_deref(),
        j.staggerindex.as_deref(),
        j.hexsidelength,
    )?;
    let mut map = TileMap::new(j.tilewidth, j.tileheight, 32)
        .map_err(|e| TiledError::Invalid(e.to_string()))?;
    map.orientation = orientation;
    let fin = |v: f32| if v.is_finite() { v } else { 0.0 };
    map.parallax_origin = [fin(j.parallaxoriginx), fin(j.parallaxoriginy)];
    let mut tilesets = Vec::new();
    let mut images = Vec::new();
    let mut tile_images = Vec::new();
    let mut next_gid = 1u32;
    for t in &j.tilesets {
        let (set, image, tiles) = match &t.source {
            None => json_tileset(t, t.firstgid, dir)?,
            Some(src) => external_tileset(&dir.join(src), t.firstgid)?,
        };
        next_gid = next_gid.max(
            u32::try_from(set.first_gid as u64 + set.tile_count() as u64)
                .map_err(|_| TiledError::Invalid("more than 2³² tile ids".into()))?,
        );
        images.push(image);
        tile_images.push(tiles);
        tilesets.push(set);
    }
    let mut cx = Ctx {
        dir,
        aligns: tilesets
            .iter()
            .map(|s: &Tileset| {
                (
                    s.first_gid,
                    s.first_gid.saturating_add(s.tile_count()),
                    s.object_alignment,
                )
            })
            .collect(),
        infinite: j.infinite,
        warnings: Vec::new(),
        next_gid,
        extra: Vec::new(),
        templates: super::template::Templates::new(),
    };
    layers(&mut map, &j.layers, &Inherit::default(), &mut cx)?;
    // Image layers' sets, then templates'.
    let mut whole_images = vec![false; tilesets.len()];
    whole_images.resize(tilesets.len() + cx.extra.len(), true);
    for (set, image, tiles) in cx.extra.into_iter().chain(cx.templates.into_sets()) {
        images.push(image);
        tile_images.push(tiles);
        tilesets.push(set);
    }
    whole_images.resize(tilesets.len(), false);
    Ok(TiledMap {
        map,
        tilesets,
        images,
        whole_images,
        tile_images,
        warnings: cx.warnings,
    })
}

/// A JSON tileset (embedded in a map, or a `.tsj` file's) whose local tile 0 has global
/// id `first_gid`, with its image paths resolved against `dir`.
fn json_tileset(t: &JTileset, first_gid: u32, dir: &Path) -> Result<LoadedSet, TiledError> {
    let invalid =
        |e: super::tileset::TilesetError| TiledError::Invalid(format!("tileset {:?}: {e}", t.name));
    let (mut set, image, tile_images) = match &t.image {
        Some(image) => {
            let path = dir.join(image);
            let tile = (t.tilewidth, t.tileheight);
            let size = atlas_size(
                &path,
                (t.imagewidth, t.imageheight),
                tile,
                t.margin,
                t.spacing,
                (t.columns, t.tilecount),
            );
            let set = Tileset::new(t.name.clone(), first_gid, tile, t.margin, t.spacing, size)
                .map_err(invalid)?
                .with_grid(t.columns, t.tilecount)
                .0;
            (set, path, Vec::new())
        }
        None => {
            // An image collection: one image per tile, packed into one atlas.
            let tiles = t
                .tiles
                .iter()
                .filter_map(|tile| {
                    let img = tile.image.as_ref()?;
                    let path = dir.join(img);
                    let size = atlas_size(
                        &path,
                        (tile.imagewidth, tile.imageheight),
                        (t.tilewidth.max(1), t.tileheight.max(1)),
                        0,
                        0,
                        (None, None),
                    );
                    let rect = sub_rect(tile.x, tile.y, tile.width, tile.height, size);
                    let (w, h) = rect.map_or(size, |r| (r[2], r[3]));
                    Some((
                        TileImage {
                            id: tile.id,
                            path,
                            rect,
                            transparent: t.transparent(),
                        },
                        w,
                        h,
                    ))
                })
                .collect();
            collection_set(&t.name, first_gid, tiles)?
        }
    };
    if let Some(o) = &t.tileoffset {
        let c = |v: f32| {
            if v.is_finite() {
                v.clamp(-1e6, 1e6) as i32
            } else {
                0
            }
        };
        set.tile_offset = [c(o.x), c(o.y)];
    }
    set.object_alignment = t
        .objectalignment
        .as_deref()
        .and_then(ObjectAlignment::from_tiled)
        .unwrap_or_default();
    set.render_size = match t.tilerendersize.as_deref() {
        Some("grid") => TileRenderSize::Grid,
        _ => TileRenderSize::Tile,
    };
    set.fill_mode = match t.fillmode.as_deref() {
        Some("preserve-aspect-fit") => FillMode::PreserveAspectFit,
        _ => FillMode::Stretch,
    };
    set.transparent_color = t.transparent();
    for tile in &t.tiles {
        if let Some(g) = tile.objectgroup.as_ref().filter(|g| !g.objects.is_empty()) {
            let shapes = g
                .objects
                .iter()
                .map(|o| local_object(o, shape_of(o)))
                .collect();
            set.collision.insert(tile.id, shapes);
        }
        for p in &tile.properties {
            let v = match &p.value {
                serde_json::Value::Bool(b) => Property::Bool(*b),
                serde_json::Value::Number(n) if n.is_i64() => {
                    Property::Int(n.as_i64().unwrap_or(0))
                }
                serde_json::Value::Number(n) => Property::Float(n.as_f64().unwrap_or(0.0)),
                other => Property::Str(
                    other
                        .as_str()
                        .map_or_else(|| other.to_string(), str::to_string),
                ),
            };
            set.properties
                .entry(tile.id)
                .or_default()
                .insert(p.name.clone(), v);
        }
        if !tile.animation.is_empty() {
            let frames = tile
                .animation
                .iter()
                .map(|f| Frame {
                    tile: f.tileid,
                    duration_ms: f.duration,
                })
                .collect();
            set.set_animation(tile.id, frames)
                .map_err(|e| TiledError::Invalid(format!("tileset {:?}: {e}", t.name)))?;
        }
    }
    Ok((set, image, tile_images))
}

/// An external tileset of a JSON map: `.tsj`/`.json` (JSON) or `.tsx` (XML, through the
/// `tiled` crate). Errors name the file.
fn external_tileset(path: &Path, first_gid: u32) -> Result<LoadedSet, TiledError> {
    let named = |e: TiledError| match e {
        e @ TiledError::Io { .. } => e,
        e => TiledError::Invalid(format!("tileset {}: {e}", path.display())),
    };
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if ext == "tsx" {
        // Read as a TMX map's tilesets are, with the same fix-ups (old files without
        // counts or image sizes).
        let tileset = |t: &str| tsj_to_tsx(t).map_err(|e| e.to_string());
        let conv = super::tmx_fixup::JsonToXml {
            tileset: &tileset,
            template: &super::template::tj_to_tx,
        };
        let reader = |p: &Path| super::tmx_fixup::read_resource(p, &conv);
        let ts = tiled::Loader::with_reader(reader)
            .load_tsx_tileset(path)
            .map_err(|e| named(TiledError::Json(format!("TSX: {e}"))))?;
        return super::tsx::tileset_from_tiled(&ts, first_gid).map_err(named);
    }
    let text = std::fs::read_to_string(path).map_err(|source| TiledError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let t: JTileset =
        serde_json::from_str(&text).map_err(|e| named(TiledError::Json(e.to_string())))?;
    if t.source.is_some() {
        return Err(named(TiledError::Invalid(
            "a tileset file refers to another tileset".into(),
        )));
    }
    json_tileset(&t, first_gid, path.parent().unwrap_or(Path::new("."))).map_err(named)
}

/// A JSON tileset file (`.tsj`) as TSX XML, for TMX maps that refer to one (the `tiled`
/// crate reads only TSX): name, tile size, margin, spacing, tile count, columns, the
/// image, tile properties and animations.
pub(super) fn tsj_to_tsx(text: &str) -> Result<String, TiledError> {
    let t: JTileset = serde_json::from_str(text).map_err(|e| TiledError::Json(e.to_string()))?;
    let esc = |s: &str| {
        s.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
            .replace('"', "&quot;")
    };
    // The crate requires a tile count; Tiled's own rule gives it when the file has none
    // (for an image collection: one past the largest tile id).
    let count = match (t.tilecount, &t.image) {
        (Some(c), _) => c,
        (None, None) => t.tiles.iter().map(|tile| tile.id + 1).max().unwrap_or(0),
        (None, Some(_)) => Tileset::new(
            t.name.clone(),
            1,
            (t.tilewidth, t.tileheight),
            t.margin,
            t.spacing,
            (t.imagewidth, t.imageheight),
        )
        .map_err(|e| TiledError::Invalid(format!("tileset {:?}: {e}", t.name)))?
        .with_grid(t.columns, None)
        .0
        .tile_count(),
    };
    let mut x = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<tileset version=\"1.10\" name=\"{}\" tilewidth=\"{}\" tileheight=\"{}\" spacing=\"{}\" margin=\"{}\" tilecount=\"{count}\"{}>\n",
        esc(&t.name),
        t.tilewidth,
        t.tileheight,
        t.spacing,
        t.margin,
        t.columns.map(|c| format!(" columns=\"{c}\"")).unwrap_or_default()
            + &t.objectalignment
                .as_deref()
                .filter(|a| ObjectAlignment::from_tiled(a).is_some())
                .map(|a| format!(" objectalignment=\"{a}\""))
                .unwrap_or_default()
            + &t.tilerendersize
                .as_deref()
                .filter(|a| matches!(*a, "tile" | "grid"))
                .map(|a| format!(" tilerendersize=\"{a}\""))
                .unwrap_or_default()
            + &t.fillmode
                .as_deref()
                .filter(|a| matches!(*a, "stretch" | "preserve-aspect-fit"))
                .map(|a| format!(" fillmode=\"{a}\""))
                .unwrap_or_default(),
    );
    let trans = t
        .transparent()
        .map(|[r, g, b]| format!(" trans=\"{r:02x}{g:02x}{b:02x}\""))
        .unwrap_or_default();
    let image = |indent: &str, src: &str, w: u32, h: u32| {
        format!(
            "{indent}<image source=\"{}\"{trans} width=\"{w}\" height=\"{h}\"/>\n",
            esc(src)
        )
    };
    if let Some(o) = &t.tileoffset {
        x += &format!(" <tileoffset x=\"{}\" y=\"{}\"/>\n", o.x as i32, o.y as i32);
    }
    if let Some(src) = &t.image {
        x += &image(" ", src, t.imagewidth, t.imageheight);
    }
    for tile in &t.tiles {
        x += &format!(" <tile id=\"{}\">\n", tile.id);
        if let Some(src) = &tile.image {
            x += &image("  ", src, tile.imagewidth, tile.imageheight);
        }
        if !tile.properties.is_empty() {
            x += "  <properties>\n";
            for p in &tile.properties {
                let value = match &p.value {
                    serde_json::Value::String(v) => v.clone(),
                    serde_json::Value::Bool(_) | serde_json::Value::Number(_) => {
                        p.value.to_string()
                    }
                    // Class-typed values are not carried over.
                    _ => continue,
                };
                let kind = if p.kind.is_empty() {
                    "string"
                } else {
                    p.kind.as_str()
                };
                x += &format!(
                    "   <property name=\"{}\" type=\"{}\" value=\"{}\"/>\n",
                    esc(&p.name),
                    esc(kind),
                    esc(&value)
                );
            }
            x += "  </properties>\n";
        }
        if !tile.animation.is_empty() {
            x += "  <animation>\n";
            for f in &tile.animation {
                x += &format!(
                    "   <frame tileid=\"{}\" duration=\"{}\"/>\n",
                    f.tileid, f.duration
                );
            }
            x += "  </animation>\n";
        }
        x += " </tile>\n";
    }
    x += "</tileset>\n";
    Ok(x)
}

/// Read a `.tmj` file (see [`parse_tiled_json`]).
pub fn load_tiled_json(path: impl AsRef<Path>) -> Result<TiledMap, TiledError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| TiledError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_tiled_json(&text, path.parent().unwrap_or(Path::new(".")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tiles::load_atlases;
    use std::path::PathBuf;

    const MAP: &str = r#"{
      "orientation": "orthogonal", "tilewidth": 8, "tileheight": 8, "infinite": false,
      "width": 3, "height": 2,
      "layers": [
        {"type": "tilelayer", "name": "ground", "width": 3, "height": 2, "x": 0, "y": 0,
         "data": [1, 2, 0, 2147483651, 0, 4]},
        {"type": "group", "name": "g", "layers": [
          {"type": "tilelayer", "name": "top", "width": 3, "height": 2, "opacity": 0.5, "visible": false,
           "data": [0, 0, 0, 0, 1073741826, 0]}]},
        {"type": "objectgroup", "name": "things", "objects": [
          {"name": "hero", "gid": 3, "x": 10, "y": 20, "width": 8, "height": 8},
          {"name": "spawn", "point": true, "x": 4, "y": 5},
          {"name": "zone", "x": 1, "y": 2, "width": 30, "height": 40}]}
      ],
      "tilesets": [{"firstgid": 1, "name": "t", "image": "atlas.png", "imagewidth": 32, "imageheight": 16,
        "tilewidth": 8, "tileheight": 8, "margin": 0, "spacing": 0,
        "tiles": [{"id": 1, "properties": [{"name": "solid", "type": "bool", "value": true}]},
                  {"id": 2, "animation": [{"tileid": 5, "duration": 100}, {"tileid": 0, "duration": 200}]}]}]
    }"#;

    #[test]
    fn reads_layers_objects_flips_and_tilesets() {
        let m = parse_tiled_json(MAP, Path::new("maps")).unwrap();
        let g = m.map.tile_layer(0).unwrap();
        assert_eq!(g.get(TilePos { x: 0, y: 0 }), Tile::new(1));
        let t = g.get(TilePos { x: 0, y: 1 });
        assert_eq!(
            (t.gid, t.flip_h, t.flip_v, t.flip_d),
            (3, true, false, false)
        );
        let top = m.map.tile_layer(1).unwrap();
        assert_eq!((top.visible, top.opacity), (false, 0.5));
        assert!(top.get(TilePos { x: 1, y: 1 }).flip_v);
        let Layer::Objects(ol) = &m.map.layers[2] else {
            panic!()
        };
        let objects = &ol.objects;
        assert_eq!(objects.len(), 3);
        assert_eq!(
            (objects[0].tile().map(|t| t.gid), objects[0].y),
            (Some(3), 12.0)
        );
        assert_eq!(objects[1].shape, ObjectShape::Point);
        assert_eq!(
            (objects[2].shape.kind(), objects[2].width),
            ("rectangle", 30.0)
        );
        assert_eq!(m.images, vec![PathBuf::from("maps/atlas.png")]);
        let set = &m.tilesets[0];
        assert!(set.flag(1, "solid"));
        assert_eq!((set.frame_at(2, 50), set.frame_at(2, 150)), (5, 0));
    }

    #[test]
    fn unsupported_features_are_named() {
        let named = |text: String, what: &str| match parse_tiled_json(&text, Path::new(".")) {
            Err(TiledError::Unsupported(m)) => assert!(m.contains(what), "{m}"),
            Err(e) => panic!("{what}: got {e}"),
            Ok(_) => panic!("{what}: accepted"),
        };
        named(MAP.replace("\"orthogonal\"", "\"oblique\""), "oblique");
        // A missing external tileset is an error naming the file.
        let missing = MAP.replace(
            "\"name\": \"t\", \"image\": \"atlas.png\"",
            "\"source\": \"no-such.tsj\", \"name\": \"t\"",
        );
        assert!(matches!(
            parse_tiled_json(&missing, Path::new("maps")),
            Err(TiledError::Io { path, .. }) if path.ends_with("maps/no-such.tsj")
        ));
        // Base64 data, plain and compressed, reads like the CSV array; bad data is an
        // error naming the layer.
        use base64::Engine;
        use std::io::Write;
        let raw: Vec<u8> = [1u32, 2, 0, 2147483651, 0, 4]
            .iter()
            .flat_map(|g| g.to_le_bytes())
            .collect();
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), Default::default());
        z.write_all(&raw).unwrap();
        let b64 = |b: &[u8]| base64::engine::general_purpose::STANDARD.encode(b);
        let csv = parse_tiled_json(MAP, Path::new(".")).unwrap();
        for (enc, data) in [("", b64(&raw)), ("zlib", b64(&z.finish().unwrap()))] {
            let text = MAP.replace(
                "\"data\": [1, 2, 0, 2147483651, 0, 4]",
                &format!(
                    "\"encoding\": \"base64\", \"compression\": \"{enc}\", \"data\": \"{data}\""
                ),
            );
            let m = parse_tiled_json(&text, Path::new(".")).unwrap();
            let tiles = |m: &TiledMap| m.map.tile_layer(0).unwrap().tiles().collect::<Vec<_>>();
            assert_eq!(tiles(&m), tiles(&csv), "{enc}");
        }
        let bad = MAP.replace(
            "\"data\": [1, 2, 0, 2147483651, 0, 4]",
            "\"encoding\": \"base64\", \"compression\": \"zlib\", \"data\": \"eJw=\"",
        );
        assert!(matches!(
            parse_tiled_json(&bad, Path::new(".")),
            Err(TiledError::Invalid(m)) if m.contains("ground")
        ));
        // Invalid ones.
        assert!(matches!(
            parse_tiled_json("{", Path::new(".")),
            Err(TiledError::Json(_))
        ));
        assert!(matches!(
            parse_tiled_json(
                &MAP.replace("[1, 2, 0, 2147483651, 0, 4]", "[1, 2]"),
                Path::new(".")
            ),
            Err(TiledError::Invalid(_))
        ));
        assert!(matches!(
            parse_tiled_json(
                &MAP.replace("\"tileid\": 5", "\"tileid\": 99"),
                Path::new(".")
            ),
            Err(TiledError::Invalid(_))
        ));
        // A missing tileset image is a warning naming the file and the tileset; its
        // tiles are a checker.
        let mut m = parse_tiled_json(MAP, Path::new("/nonexistent-dir")).unwrap();
        let px = load_atlases(&mut m).unwrap();
        assert!(
            m.warnings
                .iter()
                .any(|w| w.contains("/nonexistent-dir/atlas.png") && w.contains("tileset \"t\"")),
            "{:?}",
            m.warnings
        );
        assert_eq!(px[0][..4], crate::tiles::MISSING_COLORS[0]);
    }

    #[test]
    fn infinite_maps_read_their_chunks() {
        let text = r#"{"orientation": "orthogonal", "tilewidth": 4, "tileheight": 4, "infinite": true,
          "layers": [{"type": "tilelayer", "name": "a", "chunks": [
            {"x": -16, "y": 0, "width": 2, "height": 1, "data": [7, 0]},
            {"x": 16, "y": -16, "width": 1, "height": 2, "data": [0, 9]}]}],
          "tilesets": []}"#;
        let m = parse_tiled_json(text, Path::new(".")).unwrap();
        let l = m.map.tile_layer(0).unwrap();
        assert_eq!(l.get(TilePos { x: -16, y: 0 }).gid, 7);
        assert_eq!(l.get(TilePos { x: 16, y: -15 }).gid, 9);
        assert_eq!(l.tiles().count(), 2);
    }
}
