//! Tiled TMX import through the `tiled` crate (feature `tiled`): orthogonal,
//! isometric, staggered and hexagonal maps, finite or infinite, every layer data
//! encoding (CSV, base64, zlib, gzip, and zstd through [`super::tmx_fixup`]), external
//! `.tsx` and `.tsj` tilesets, groups (offsets, opacity, tint and parallax combined),
//! image layers, templates (the crate resolves them; tile objects from a template's
//! own tileset bring that tileset), every object shape (tile, rectangle, ellipse,
//! capsule, point, polygon, polyline, text), image collections, tile offsets,
//! properties, animations and collision shapes. The result is the same [`TiledMap`]
//! the JSON importer makes. The crate reads files through our reader, which fixes up
//! what it refuses but Tiled opens (older tilesets without `tilecount`, zstd data, JSON
//! tilesets). Not supported, and reported by name: oblique maps.

use super::map::{
    DrawOrder, Layer, MapObject, ObjectShape, Orientation, Stagger, StaggerAxis, Tile, TileMap,
    TilePos,
};
use super::tiled_map::{
    image_layer_set, real_tile_count, tiled_object_to_world, Inherit, LoadedSet, TiledError,
    TiledMap, MAX_LAYER_TILES,
};
use super::tmx_fixup::{fix_up, read_resource, JsonToXml};
use super::tsx::tileset_from_tiled;
use std::collections::HashMap;
use std::io::Cursor;
use std::path::Path;
use std::sync::Arc;

fn tiled_err(e: tiled::Error) -> TiledError {
    match e {
        tiled::Error::ResourceLoadingError { path, err } => TiledError::Io {
            path,
            source: std::io::Error::other(err.to_string()),
        },
        tiled::Error::InvalidEncodingFormat {
            encoding,
            compression,
        } => TiledError::Unsupported(format!(
            "layer data encoding {:?} with compression {:?} (use CSV, base64, zlib or gzip)",
            encoding.unwrap_or_default(),
            compression.unwrap_or_default()
        )),
        other => TiledError::Json(format!("TMX: {other}")),
    }
}

/// Read a `.tmx` file and the `.tsx` tilesets it refers to (tileset image paths are
/// resolved, not read: see [`super::load_atlases`]).
pub fn load_tmx(path: impl AsRef<Path>) -> Result<TiledMap, TiledError> {
    let path = path.as_ref();
    if !path.is_file() {
        return Err(TiledError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        });
    }
    let mut loader = tiled::Loader::with_reader(read);
    let m = loader.load_tmx_map(path).map_err(tiled_err)?;
    convert(&m)
}

/// JSON tilesets and templates as the crate's XML.
const JSON_TO_XML: JsonToXml<'static> = JsonToXml {
    tileset: &tsj,
    template: &super::template::tj_to_tx,
};

fn tsj(text: &str) -> Result<String, String> {
    super::tiled_json::tsj_to_tsx(text).map_err(|e| e.to_string())
}

/// How the `tiled` crate reads a map's files (see [`read_resource`]).
fn read(p: &Path) -> Result<Cursor<Vec<u8>>, std::io::Error> {
    read_resource(p, &JSON_TO_XML)
}

/// Parse a TMX map held in memory as if it were the file `path` (external tilesets
/// are read from disk relative to it).
pub fn parse_tmx(text: &[u8], path: &Path) -> Result<TiledMap, TiledError> {
    let own = path.to_path_buf();
    let bytes = fix_up(text, path.parent().unwrap_or(Path::new(".")))
        .map_err(|e| TiledError::Invalid(e.to_string()))?
        .unwrap_or_else(|| text.to_vec());
    let reader = move |p: &Path| -> Result<Cursor<Vec<u8>>, std::io::Error> {
        if p == own {
            Ok(Cursor::new(bytes.clone()))
        } else {
            read(p)
        }
    };
    let mut loader = tiled::Loader::with_reader(reader);
    let m = loader.load_tmx_map(path).map_err(tiled_err)?;
    convert(&m)
}

fn tile_of(d: &tiled::LayerTileData, first: &[u32]) -> Tile {
    Tile {
        gid: first[d.tileset_index()] + d.id(),
        flip_h: d.flip_h,
        flip_v: d.flip_v,
        flip_d: d.flip_d,
    }
}

fn convert(m: &tiled::Map) -> Result<TiledMap, TiledError> {
    let stagger = Stagger {
        axis: match m.stagger_axis {
            tiled::StaggerAxis::X => StaggerAxis::X,
            tiled::StaggerAxis::Y => StaggerAxis::Y,
        },
        even: m.stagger_index == tiled::StaggerIndex::Even,
    };
    let orientation = match m.orientation {
        tiled::Orientation::Orthogonal => Orientation::Orthogonal,
        tiled::Orientation::Isometric => Orientation::Isometric,
        tiled::Orientation::Staggered => Orientation::Staggered(stagger),
        tiled::Orientation::Hexagonal => Orientation::Hexagonal {
            stagger,
            side_length: m
                .hex_side_length
                .and_then(|s| u32::try_from(s).ok())
                .filter(|s| *s < 1 << 16)
                .ok_or_else(|| {
                    TiledError::Invalid(format!("hex side length {:?}", m.hex_side_length))
                })?,
        },
        other => {
            return Err(TiledError::Unsupported(format!(
                "{other:?} orientation (orthogonal, isometric, staggered and hexagonal maps)"
            )))
        }
    };
    let mut map = TileMap::new(m.tile_width, m.tile_height, 32)
        .map_err(|e| TiledError::Invalid(e.to_string()))?;
    map.orientation = orientation;
    let fin = |v: f32| if v.is_finite() { v } else { 0.0 };
    map.parallax_origin = [fin(m.parallax_origin_x), fin(m.parallax_origin_y)];
    // Our gids: tilesets numbered in file order, each after the previous one's tiles.
    let mut first = Vec::new();
    let mut tilesets = Vec::new();
    let mut images = Vec::new();
    let mut next = 1u32;
    let mut tile_images = Vec::new();
    for ts in m.tilesets() {
        let (set, image, tiles) = tileset_from_tiled(ts, next)?;
        tile_images.push(tiles);
        first.push(next);
        // Room for the tiles of the image's real size too (drawn as Tiled does).
        let room = set
            .tile_count()
            .max(ts.tilecount)
            .max(real_tile_count(&set, &image));
        next = next
            .checked_add(room)
            .ok_or_else(|| TiledError::Invalid("more than 2³² tiles in the tilesets".into()))?;
        images.push(image);
        tilesets.push(set);
    }
    let aligns: Vec<_> = m
        .tilesets()
        .iter()
        .map(|t| super::tsx::alignment(t.object_alignment))
        .collect();
    let mut ctx = Ctx {
        first: &first,
        aligns: &aligns,
        warnings: Vec::new(),
        next_gid: next,
        extra: Vec::new(),
        whole: Vec::new(),
        template_sets: HashMap::new(),
    };
    for l in m.layers() {
        ctx.layer(&mut map, l, &Inherit::default())?;
    }
    let mut whole_images = vec![false; tilesets.len()];
    whole_images.extend(&ctx.whole);
    for (set, image, tiles) in ctx.extra {
        images.push(image);
        tile_images.push(tiles);
        tilesets.push(set);
    }
    Ok(TiledMap {
        map,
        tilesets,
        images,
        tile_images,
        whole_images,
        warnings: ctx.warnings,
    })
}

struct Ctx<'a> {
    first: &'a [u32],
    /// Each map tileset's object alignment.
    aligns: &'a [super::tileset::ObjectAlignment],
    warnings: Vec<String>,
    /// The next free gid, for the tilesets of image layers and templates.
    next_gid: u32,
    /// Tilesets beyond the map's own (image layers', templates'), in gid order.
    extra: Vec<LoadedSet>,
    /// For each of `extra`, whether it holds an image layer's image.
    whole: Vec<bool>,
    /// A template's tileset (by its address in the crate's cache) → our first gid.
    template_sets: HashMap<*const tiled::Tileset, u32>,
}

impl Ctx<'_> {
    fn add_set(&mut self, set: LoadedSet, whole: bool) -> Result<u32, TiledError> {
        let first = self.next_gid;
        self.next_gid = first
            .checked_add(set.0.tile_count().max(1))
            .ok_or_else(|| TiledError::Invalid("more than 2³² tiles in the tilesets".into()))?;
        self.extra.push(set);
        self.whole.push(whole);
        Ok(first)
    }

    /// Our first gid of a template's tileset, reading it on first use.
    fn template_set(&mut self, ts: &Arc<tiled::Tileset>) -> Result<u32, TiledError> {
        if let Some(g) = self.template_sets.get(&Arc::as_ptr(ts)) {
            return Ok(*g);
        }
        let set = tileset_from_tiled(ts, self.next_gid)?;
        let g = self.add_set(set, false)?;
        self.template_sets.insert(Arc::as_ptr(ts), g);
        Ok(g)
    }
}

impl Ctx<'_> {
    fn layer(
        &mut self,
        map: &mut TileMap,
        l: tiled::Layer,
        up: &Inherit,
    ) -> Result<(), TiledError> {
        let what = format!("layer {:?}", l.name);
        let me = up.with(
            l.visible,
            l.opacity,
            [l.offset_x, l.offset_y],
            [l.parallax_x, l.parallax_y],
            l.tint_color.map(|c| [c.red, c.green, c.blue, c.alpha]),
        );
        match l.layer_type() {
            tiled::LayerType::Tiles(t) => {
                let mut layer = me.tile_layer(&l.name, map.chunk_size);
                match t {
                    tiled::TileLayer::Finite(f) => {
                        let (w, h) = (f.width(), f.height());
                        if w as u64 * h as u64 > MAX_LAYER_TILES {
                            return Err(TiledError::Invalid(format!(
                                "{what}: {w}×{h} tiles is over the {MAX_LAYER_TILES}-tile limit"
                            )));
                        }
                        // The crate indexes its tile vector without checking that the
                        // file held width × height entries; a short layer panics inside
                        // it. Catch that and report the file as invalid.
                        let read = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                            let mut tiles = Vec::new();
                            for y in 0..h as i32 {
                                for x in 0..w as i32 {
                                    if let Some(d) = f.get_tile_data(x, y) {
                                        tiles.push((TilePos { x, y }, tile_of(d, self.first)));
                                    }
                                }
                            }
                            tiles
                        }))
                        .map_err(|_| {
                            TiledError::Invalid(format!(
                                "{what}: fewer tiles of data than its {w}×{h} size"
                            ))
                        })?;
                        for (p, t) in read {
                            layer.set(p, t);
                        }
                    }
                    tiled::TileLayer::Infinite(inf) => {
                        let (cw, ch) = (
                            tiled::ChunkData::WIDTH as i32,
                            tiled::ChunkData::HEIGHT as i32,
                        );
                        for ((cx, cy), c) in inf.chunks() {
                            for y in 0..ch {
                                for x in 0..cw {
                                    if let Some(d) = c.get_tile_data(x, y) {
                                        let p = TilePos {
                                            x: cx.saturating_mul(cw).saturating_add(x),
                                            y: cy.saturating_mul(ch).saturating_add(y),
                                        };
                                        layer.set(p, tile_of(d, self.first));
                                    }
                                }
                            }
                        }
                    }
                }
                map.layers.push(Layer::Tiles(layer));
            }
            tiled::LayerType::Objects(o) => {
                let mut objects = Vec::new();
                for obj in o.objects() {
                    let (x, y) = tiled_object_to_world(map, obj.x, obj.y);
                    let name = obj.name.clone();
                    let pts = |p: &[(f32, f32)]| p.iter().map(|&(a, b)| [a, b]).collect();
                    // Where the object's position is on its box (tile objects: the
                    // tileset's alignment).
                    let mut anchor = (0.0, 0.0);
                    let ((width, height), shape) = match (&obj.shape, obj.tile_data()) {
                        (tiled::ObjectShape::Rect { width, height }, Some(td)) => {
                            let (first, align) = match td.tileset_location() {
                                tiled::TilesetLocation::Map(i) => (
                                    self.first.get(*i).copied().ok_or_else(|| {
                                        TiledError::Invalid(format!(
                                            "{what}: object {name:?} tileset {i}"
                                        ))
                                    })?,
                                    self.aligns.get(*i).copied().unwrap_or_default(),
                                ),
                                tiled::TilesetLocation::Template(ts) => (
                                    self.template_set(ts)?,
                                    super::tsx::alignment(ts.object_alignment),
                                ),
                            };
                            anchor = align.fraction(map.orientation == Orientation::Isometric);
                            let tile = Tile {
                                gid: first + td.id(),
                                flip_h: td.flip_h,
                                flip_v: td.flip_v,
                                flip_d: td.flip_d,
                            };
                            ((*width, *height), ObjectShape::Tile(tile))
                        }
                        (tiled::ObjectShape::Rect { width, height }, None) => {
                            ((*width, *height), ObjectShape::Rect)
                        }
                        (tiled::ObjectShape::Ellipse { width, height }, _) => {
                            ((*width, *height), ObjectShape::Ellipse)
                        }
                        (tiled::ObjectShape::Capsule { width, height }, _) => {
                            ((*width, *height), ObjectShape::Capsule)
                        }
                        (tiled::ObjectShape::Polygon { points }, _) => {
                            ((0.0, 0.0), ObjectShape::Polygon(pts(points)))
                        }
                        (tiled::ObjectShape::Polyline { points }, _) => {
                            ((0.0, 0.0), ObjectShape::Polyline(pts(points)))
                        }
                        (tiled::ObjectShape::Point(..), _) => ((0.0, 0.0), ObjectShape::Point),
                        (t @ tiled::ObjectShape::Text { width, height, .. }, _) => (
                            (*width, *height),
                            ObjectShape::Text(super::tsx::text_object(t)),
                        ),
                    };
                    // Tile objects are placed by their anchor (by default bottom-left,
                    // bottom-centre on isometric maps); the model keeps the box's
                    // top-left.
                    let (x, y) = (x - anchor.0 * width, y - anchor.1 * height);
                    objects.push(MapObject {
                        id: obj.id(),
                        name,
                        class: obj.user_type.clone(),
                        x,
                        y,
                        width,
                        height,
                        rotation: obj.rotation,
                        visible: obj.visible,
                        shape,
                    });
                }
                let color = o.colour.map(|c| [c.red, c.green, c.blue, c.alpha]);
                let order = match o.draw_order {
                    tiled::DrawOrder::TopDown => DrawOrder::TopDown,
                    tiled::DrawOrder::Index => DrawOrder::Index,
                };
                map.layers
                    .push(me.object_layer(&l.name, color, order, objects));
            }
            tiled::LayerType::Group(g) => {
                for sub in g.layers() {
                    self.layer(map, sub, &me)?;
                }
            }
            tiled::LayerType::Image(img) => {
                let Some(image) = &img.image else {
                    return Ok(());
                };
                let dim = |v: i32| u32::try_from(v).unwrap_or(0);
                // (The crate resolves the path against the map's directory.)
                let path = image.source.clone();
                let mut set = image_layer_set(
                    &l.name,
                    self.next_gid,
                    path,
                    (dim(image.width), dim(image.height)),
                )?;
                set.0.transparent_color = image.transparent_colour.map(super::tsx::rgb);
                let gid = self.add_set(set, true)?;
                map.layers
                    .push(me.image_layer(&l.name, gid, (img.repeat_x, img.repeat_y)));
            }
        }
        Ok(())
    }
}
