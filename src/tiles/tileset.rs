//! Tilesets: a grid of tiles in an atlas image (tile size, margin, spacing), UVs with a
//! half-texel inset against bleeding, per-tile properties and animations.

use super::map::MapObject;
use std::collections::BTreeMap;
use std::sync::Arc;

/// A property value from the editor.
#[derive(Clone, Debug, PartialEq)]
pub enum Property {
    /// Boolean.
    Bool(bool),
    /// Integer.
    Int(i64),
    /// Float.
    Float(f64),
    /// String.
    Str(String),
}

/// One animation frame: a local tile id shown for `duration_ms`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Local tile id (any tile of the set, not necessarily adjacent).
    pub tile: u32,
    /// Milliseconds (≥ 1).
    pub duration_ms: u32,
}

/// Why a tileset was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TilesetError {
    /// Sizes that leave no whole tile, or zero.
    #[error("tileset geometry: {0}")]
    Geometry(String),
    /// An animation refers to a tile outside the set or has a zero duration.
    #[error("animation of tile {tile}: {message}")]
    Animation {
        /// Animated tile.
        tile: u32,
        /// What is wrong.
        message: String,
    },
}

/// Which point of a tile object's box is its position and its rotation's pivot
/// (Tiled's tileset `objectalignment`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ObjectAlignment {
    /// Tiled's default: bottom-left on orthogonal (and staggered, hexagonal) maps,
    /// bottom-centre on isometric ones.
    #[default]
    Unspecified,
    /// Top-left corner.
    TopLeft,
    /// Middle of the top edge.
    Top,
    /// Top-right corner.
    TopRight,
    /// Middle of the left edge.
    Left,
    /// Centre.
    Center,
    /// Middle of the right edge.
    Right,
    /// Bottom-left corner.
    BottomLeft,
    /// Middle of the bottom edge.
    Bottom,
    /// Bottom-right corner.
    BottomRight,
}

impl ObjectAlignment {
    /// The anchor as fractions of the box's width and height from its top-left, on an
    /// isometric map or not.
    pub fn fraction(self, isometric: bool) -> (f32, f32) {
        use ObjectAlignment::*;
        match self {
            Unspecified if isometric => (0.5, 1.0),
            Unspecified | BottomLeft => (0.0, 1.0),
            TopLeft => (0.0, 0.0),
            Top => (0.5, 0.0),
            TopRight => (1.0, 0.0),
            Left => (0.0, 0.5),
            Center => (0.5, 0.5),
            Right => (1.0, 0.5),
            Bottom => (0.5, 1.0),
            BottomRight => (1.0, 1.0),
        }
    }

    /// From Tiled's name (`"topleft"`, …, `"unspecified"`); `None` for anything else.
    pub fn from_tiled(name: &str) -> Option<Self> {
        use ObjectAlignment::*;
        Some(match name {
            "unspecified" | "" => Unspecified,
            "topleft" => TopLeft,
            "top" => Top,
            "topright" => TopRight,
            "left" => Left,
            "center" => Center,
            "right" => Right,
            "bottomleft" => BottomLeft,
            "bottom" => Bottom,
            "bottomright" => BottomRight,
            _ => return None,
        })
    }
}

/// The size a tileset's tiles are drawn at in tile layers (Tiled's `tilerendersize`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TileRenderSize {
    /// At the tile image's own size, its bottom-left on the cell's (Tiled's default).
    #[default]
    Tile,
    /// At the map's grid cell size (as [`FillMode`] says).
    Grid,
}

/// How a tile drawn at another size than its image fills the target (Tiled's
/// `fillmode`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FillMode {
    /// Stretched over the whole target (Tiled's default).
    #[default]
    Stretch,
    /// Scaled by one factor to fit inside the target, centred in it.
    PreserveAspectFit,
}

/// A tileset over an atlas image of `image_width × image_height` pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct Tileset {
    /// Name.
    pub name: String,
    /// Global id of local tile 0 in maps that use this set.
    pub first_gid: u32,
    /// Tile width, pixels.
    pub tile_width: u32,
    /// Tile height, pixels.
    pub tile_height: u32,
    /// Pixels around the whole grid.
    pub margin: u32,
    /// Pixels between tiles.
    pub spacing: u32,
    /// Atlas width, pixels.
    pub image_width: u32,
    /// Atlas height, pixels.
    pub image_height: u32,
    /// Where its tiles are drawn relative to their cell, pixels, x right and y down
    /// (Tiled's `<tileoffset>`); applies to tile objects too.
    pub tile_offset: [i32; 2],
    /// The anchor of tile objects showing its tiles.
    pub object_alignment: ObjectAlignment,
    /// The size its tiles are drawn at in tile layers (Tiled's `tilerendersize`).
    pub render_size: TileRenderSize,
    /// How a tile drawn at another size than its image fills it (Tiled's `fillmode`).
    pub fill_mode: FillMode,
    /// Texels of this exact colour are transparent (Tiled's image `trans`), applied
    /// when the image is loaded.
    pub transparent_color: Option<[u8; 3]>,
    columns: u32,
    count: u32,
    /// An image collection's packed rectangles `[x, y, w, h]` by local id (`None`: no
    /// tile with that id); `None` for a grid atlas.
    rects: Option<Arc<[Option<[u32; 4]>]>>,
    /// Properties by local tile id.
    pub properties: BTreeMap<u32, BTreeMap<String, Property>>,
    /// Collision shapes by local tile id (Tiled's per-tile `<objectgroup>`), positions
    /// in pixels from the tile image's top-left; [`crate::tiles::map_colliders`] turns
    /// them into physics colliders.
    pub collision: BTreeMap<u32, Vec<MapObject>>,
    animations: BTreeMap<u32, Vec<Frame>>,
    /// The atlas image, RGBA8, once loaded (shared between clones).
    pixels: Option<Arc<[u8]>>,
}

impl Tileset {
    /// A tileset cut from an atlas; errors when not even one tile fits.
    ///
    /// Columns and rows follow Tiled: `(image − margin + spacing) / (tile + spacing)`
    /// (the margin counts once, so an atlas with a margin on the left and top only is
    /// cut as Tiled cuts it). A file's own `columns` and `tilecount` override this
    /// through [`Tileset::with_grid`].
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: impl Into<String>,
        first_gid: u32,
        (tile_width, tile_height): (u32, u32),
        margin: u32,
        spacing: u32,
        (image_width, image_height): (u32, u32),
    ) -> Result<Self, TilesetError> {
        if tile_width == 0 || tile_height == 0 || first_gid == 0 {
            return Err(TilesetError::Geometry(
                "tile size must be non-zero and first_gid at least 1".into(),
            ));
        }
        let fit = |img: u32, tile: u32| -> u32 {
            (img.saturating_sub(margin) as u64 + spacing as u64)
                .checked_div(tile as u64 + spacing as u64)
                .unwrap_or(0)
                .min(u32::MAX as u64) as u32
        };
        let (columns, rows) = (fit(image_width, tile_width), fit(image_height, tile_height));
        if columns == 0 || rows == 0 {
            return Err(TilesetError::Geometry(format!(
                "a {image_width}×{image_height} image with margin {margin} holds no {tile_width}×{tile_height} tile"
            )));
        }
        Ok(Self {
            name: name.into(),
            first_gid,
            tile_width,
            tile_height,
            margin,
            spacing,
            image_width,
            image_height,
            tile_offset: [0; 2],
            object_alignment: ObjectAlignment::Unspecified,
            render_size: TileRenderSize::Tile,
            fill_mode: FillMode::Stretch,
            transparent_color: None,
            columns,
            count: columns.saturating_mul(rows),
            rects: None,
            properties: BTreeMap::new(),
            collision: BTreeMap::new(),
            animations: BTreeMap::new(),
            pixels: None,
        })
    }

    /// The atlas image as RGBA8 (`image_width × image_height × 4` bytes, rows top to
    /// bottom), when it has been loaded ([`crate::tiles::open_map`],
    /// [`crate::tiles::TiledMap::load_images`] or [`Tileset::set_pixels`]).
    pub fn pixels(&self) -> Option<&[u8]> {
        self.pixels.as_deref()
    }

    /// Give the tileset its atlas pixels (RGBA8, rows top to bottom); errors when the
    /// length is not `image_width × image_height × 4`.
    pub fn set_pixels(&mut self, rgba: Vec<u8>) -> Result<(), TilesetError> {
        let want = self.image_width as u64 * self.image_height as u64 * 4;
        if rgba.len() as u64 != want {
            return Err(TilesetError::Geometry(format!(
                "{}: {} bytes of pixels for a {}×{} atlas (want {want})",
                self.name,
                rgba.len(),
                self.image_width,
                self.image_height
            )));
        }
        self.pixels = Some(rgba.into());
        Ok(())
    }

    /// An image-collection tileset (one image per tile, as Tiled's "collection of
    /// images"): `tiles` are `(local id, width, height)`; the images are packed into one
    /// atlas (shelf packing, 1 px apart, at most 8192 wide) whose pixels
    /// [`Tileset::set_pixels`] takes, blitted at [`Tileset::pixel_rect`]. Ids may have
    /// gaps; `tile_width`/`tile_height` are the largest image's.
    pub fn from_images(
        name: impl Into<String>,
        first_gid: u32,
        tiles: &[(u32, u32, u32)],
    ) -> Result<Self, TilesetError> {
        let name = name.into();
        let bad = |m: String| TilesetError::Geometry(format!("{name}: {m}"));
        if first_gid == 0 {
            return Err(bad("first_gid must be at least 1".into()));
        }
        if tiles.is_empty() {
            return Err(bad("an image collection with no images".into()));
        }
        if let Some(t) = tiles.iter().find(|t| t.1 == 0 || t.2 == 0) {
            return Err(bad(format!("tile {} has an empty image", t.0)));
        }
        let sizes: Vec<(u32, u32)> = tiles.iter().map(|t| (t.1, t.2)).collect();
        let ((aw, ah), pos) =
            super::atlas_pack::pack_shelves(&sizes, super::atlas_pack::MAX_ATLAS_SIDE, 1)
                .map_err(bad)?;
        let placed: Vec<(u32, [u32; 4])> = tiles
            .iter()
            .zip(pos)
            .map(|(t, p)| (t.0, [p.0, p.1, t.1, t.2]))
            .collect();
        Self::from_packed(name, first_gid, (aw, ah), &placed)
    }

    /// An image collection whose images are already placed in a `width × height`
    /// atlas: `tiles` are `(local id, [x, y, w, h])` (ids may have gaps; rectangles
    /// inside the atlas). What [`Tileset::from_images`] builds after packing.
    pub(crate) fn from_packed(
        name: String,
        first_gid: u32,
        (aw, ah): (u32, u32),
        tiles: &[(u32, [u32; 4])],
    ) -> Result<Self, TilesetError> {
        let bad = |m: String| TilesetError::Geometry(format!("{name}: {m}"));
        if first_gid == 0 || tiles.is_empty() {
            return Err(bad("an empty collection, or first_gid 0".into()));
        }
        let count = tiles.iter().map(|t| t.0 as u64 + 1).max().unwrap_or(0);
        if count > 1 << 20 {
            return Err(bad(format!(
                "tile id {} is too large for a collection",
                count - 1
            )));
        }
        let mut rects = vec![None; count as usize];
        for &(id, r) in tiles {
            if r[0] as u64 + r[2] as u64 > aw as u64 || r[1] as u64 + r[3] as u64 > ah as u64 {
                return Err(bad(format!("tile {id} lies outside the {aw}×{ah} atlas")));
            }
            if rects[id as usize].is_some() {
                return Err(bad(format!("tile {id} appears twice")));
            }
            rects[id as usize] = Some(r);
        }
        Ok(Self {
            name,
            first_gid,
            tile_width: tiles.iter().map(|t| t.1[2]).max().unwrap_or(1),
            tile_height: tiles.iter().map(|t| t.1[3]).max().unwrap_or(1),
            margin: 0,
            spacing: 0,
            image_width: aw,
            image_height: ah,
            tile_offset: [0; 2],
            object_alignment: ObjectAlignment::Unspecified,
            render_size: TileRenderSize::Tile,
            fill_mode: FillMode::Stretch,
            transparent_color: None,
            columns: 1,
            count: count as u32,
            rects: Some(rects.into()),
            properties: BTreeMap::new(),
            collision: BTreeMap::new(),
            animations: BTreeMap::new(),
            pixels: None,
        })
    }

    /// This tileset cut as `layout` is (its tile size, margin, spacing, atlas size,
    /// grid or packing), keeping its own name, first gid, offsets, properties,
    /// collision shapes and the animations whose frames are still in the set: what a
    /// tileset becomes when its image turns out to be another size than its file said.
    /// The pixels are dropped (they were of the old size).
    pub fn regridded(&self, layout: Tileset) -> Tileset {
        let count = layout.count;
        let animations = self
            .animations
            .iter()
            .filter(|(id, f)| **id < count && f.iter().all(|f| f.tile < count))
            .map(|(id, f)| (*id, f.clone()))
            .collect();
        Tileset {
            name: self.name.clone(),
            first_gid: self.first_gid,
            tile_offset: self.tile_offset,
            object_alignment: self.object_alignment,
            render_size: self.render_size,
            fill_mode: self.fill_mode,
            transparent_color: self.transparent_color,
            properties: self.properties.clone(),
            collision: self.collision.clone(),
            animations,
            pixels: None,
            ..layout
        }
    }

    /// Whether this is an image collection ([`Tileset::from_images`]).
    pub fn is_collection(&self) -> bool {
        self.rects.is_some()
    }

    /// Use the tileset file's own `columns` and `tilecount` (Tiled writes both) where
    /// they describe tiles inside the image; a value that does not fit is ignored and
    /// the computed one kept, as Tiled does when it loads the image. Returns the set and
    /// whether both given values were used.
    pub fn with_grid(mut self, columns: Option<u32>, tile_count: Option<u32>) -> (Self, bool) {
        if self.rects.is_some() {
            return (self, false);
        }
        let mut used = true;
        let fits = |n: u32, tile: u32, img: u32| {
            n >= 1
                && self.margin as u64
                    + (n as u64 - 1) * (tile as u64 + self.spacing as u64)
                    + tile as u64
                    <= img as u64
        };
        match columns {
            Some(c) if fits(c, self.tile_width, self.image_width) => self.columns = c,
            Some(_) => used = false,
            None => {}
        }
        let rows_fit = (self.image_height.saturating_sub(self.margin) as u64 + self.spacing as u64)
            / (self.tile_height as u64 + self.spacing as u64);
        let most = (self.columns as u64 * rows_fit).min(u32::MAX as u64) as u32;
        match tile_count {
            Some(n) if n >= 1 && n <= most => self.count = n,
            Some(_) => used = false,
            None => self.count = most,
        }
        (self, used)
    }

    /// Tiles per atlas row.
    pub fn columns(&self) -> u32 {
        self.columns
    }

    /// Tiles in the set.
    pub fn tile_count(&self) -> u32 {
        self.count
    }

    /// Whether global id `gid` belongs to this set; its local id if so.
    pub fn local(&self, gid: u32) -> Option<u32> {
        let l = gid.checked_sub(self.first_gid)?;
        (l < self.tile_count()).then_some(l)
    }

    /// Pixel rectangle `(x, y, w, h)` of local tile `id` in the atlas (`None` past the
    /// set, or for an id an image collection does not have).
    pub fn pixel_rect(&self, id: u32) -> Option<(u32, u32, u32, u32)> {
        if id >= self.tile_count() {
            return None;
        }
        if let Some(rects) = &self.rects {
            return rects[id as usize].map(|[x, y, w, h]| (x, y, w, h));
        }
        let (c, r) = (id % self.columns, id / self.columns);
        Some((
            self.margin + c * (self.tile_width + self.spacing),
            self.margin + r * (self.tile_height + self.spacing),
            self.tile_width,
            self.tile_height,
        ))
    }

    /// UVs `[u0, v0, u1, v1]` of local tile `id`, inset by half a texel on every side
    /// so sampling at any zoom never reads a neighbour's texels.
    pub fn uv(&self, id: u32) -> Option<[f32; 4]> {
        let (x, y, w, h) = self.pixel_rect(id)?;
        let (iw, ih) = (self.image_width as f32, self.image_height as f32);
        Some([
            (x as f32 + 0.5) / iw,
            (y as f32 + 0.5) / ih,
            ((x + w) as f32 - 0.5) / iw,
            ((y + h) as f32 - 0.5) / ih,
        ])
    }

    /// Animate local tile `id` with `frames` (durations ≥ 1 ms, tiles in the set).
    pub fn set_animation(&mut self, id: u32, frames: Vec<Frame>) -> Result<(), TilesetError> {
        let err = |message: String| TilesetError::Animation { tile: id, message };
        if id >= self.tile_count() {
            return Err(err("not a tile of this set".into()));
        }
        if frames.is_empty() {
            return Err(err("no frames".into()));
        }
        for f in &frames {
            if f.tile >= self.tile_count() {
                return Err(err(format!("frame tile {} is outside the set", f.tile)));
            }
            if f.duration_ms == 0 {
                return Err(err("a frame lasts 0 ms".into()));
            }
        }
        self.animations.insert(id, frames);
        Ok(())
    }

    /// Whether local tile `id` has an animation.
    pub fn is_animated(&self, id: u32) -> bool {
        self.animations.contains_key(&id)
    }

    /// The local tile shown for `id` at `time_ms` (its animation looped; itself when
    /// not animated).
    pub fn frame_at(&self, id: u32, time_ms: u64) -> u32 {
        let Some(frames) = self.animations.get(&id) else {
            return id;
        };
        let total: u64 = frames.iter().map(|f| f.duration_ms as u64).sum();
        let mut t = time_ms % total;
        for f in frames {
            if t < f.duration_ms as u64 {
                return f.tile;
            }
            t -= f.duration_ms as u64;
        }
        frames[frames.len() - 1].tile
    }

    /// A boolean property of local tile `id` (`false` when absent or not a bool).
    pub fn flag(&self, id: u32, name: &str) -> bool {
        matches!(
            self.properties.get(&id).and_then(|p| p.get(name)),
            Some(Property::Bool(true))
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atlas_geometry_uvs_and_animation() {
        // 4 columns × 2 rows of 16×16 with margin 1 and spacing 2: 1 + 4·16 + 3·2 + 1 = 72.
        let mut t = Tileset::new("t", 1, (16, 16), 1, 2, (72, 38)).unwrap();
        assert_eq!((t.columns(), t.tile_count()), (4, 8));
        // Tiled's formula counts the margin once: the same grid with no right or
        // bottom margin still has 4 × 2 tiles (the old rule found 3 × 1).
        let u = Tileset::new("u", 1, (16, 16), 1, 2, (71, 37)).unwrap();
        assert_eq!((u.columns(), u.tile_count()), (4, 8));
        // The file's columns and tile count win where they fit the image.
        let (g, used) = u.clone().with_grid(Some(3), Some(5));
        assert!(used);
        assert_eq!(
            (g.columns(), g.tile_count(), g.pixel_rect(4)),
            (3, 5, Some((19, 19, 16, 16)))
        );
        let (g, used) = u.with_grid(Some(9), Some(99));
        assert!(!used);
        assert_eq!((g.columns(), g.tile_count()), (4, 8));
        assert_eq!(t.pixel_rect(5), Some((19, 19, 16, 16)));
        assert_eq!(t.pixel_rect(8), None);
        let [u0, v0, u1, v1] = t.uv(5).unwrap();
        assert_eq!(
            (u0 * 72.0, v0 * 38.0, u1 * 72.0, v1 * 38.0),
            (19.5, 19.5, 34.5, 34.5)
        );
        assert_eq!(
            (t.local(1), t.local(8), t.local(9), t.local(0)),
            (Some(0), Some(7), None, None)
        );
        // Non-adjacent frames with their own durations, looped.
        t.set_animation(
            2,
            vec![
                Frame {
                    tile: 6,
                    duration_ms: 100,
                },
                Frame {
                    tile: 0,
                    duration_ms: 50,
                },
            ],
        )
        .unwrap();
        assert_eq!(t.frame_at(2, 0), 6);
        assert_eq!(t.frame_at(2, 99), 6);
        assert_eq!(t.frame_at(2, 100), 0);
        assert_eq!(t.frame_at(2, 149), 0);
        assert_eq!(t.frame_at(2, 150), 6);
        assert_eq!(t.frame_at(3, 1234), 3);
        assert!(t
            .set_animation(
                2,
                vec![Frame {
                    tile: 9,
                    duration_ms: 1
                }]
            )
            .is_err());
        assert!(t
            .set_animation(
                2,
                vec![Frame {
                    tile: 1,
                    duration_ms: 0
                }]
            )
            .is_err());
        assert!(t.set_animation(2, vec![]).is_err());
        assert!(Tileset::new("t", 1, (16, 16), 0, 0, (15, 16)).is_err());
        assert!(Tileset::new("t", 0, (16, 16), 0, 0, (16, 16)).is_err());
        t.properties
            .entry(4)
            .or_default()
            .insert("solid".into(), Property::Bool(true));
        assert!(t.flag(4, "solid") && !t.flag(3, "solid"));
    }
}
