//! What both Tiled importers return: the map with its tilesets and their images, the
//! error they share, and Tiled's object coordinates.

use super::map::TileMap;
use super::software::Atlas;
use super::tileset::Tileset;
use std::path::PathBuf;

/// Largest layer (or chunk) read, in tiles (2²⁸; a 16 384² map), checked before its
/// data is allocated.
#[cfg(feature = "tiled")]
pub(crate) const MAX_LAYER_TILES: u64 = 1 << 28;

/// Why a Tiled map could not be imported.
#[derive(Debug, thiserror::Error)]
pub enum TiledError {
    /// Reading a file failed (a missing tileset image names the file).
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// Not valid Tiled JSON.
    #[error("not a Tiled JSON map: {0}")]
    Json(String),
    /// A Tiled feature this importer does not support.
    #[error("unsupported Tiled feature: {0}")]
    Unsupported(String),
    /// Inconsistent sizes or ids in the file.
    #[error("invalid map: {0}")]
    Invalid(String),
    /// Something in the map file `path` (or a file it refers to, which the message
    /// names) could not be read; from [`crate::tiles::load_map`].
    #[error("{path}: {source}")]
    File {
        /// The map file.
        path: PathBuf,
        /// What went wrong.
        #[source]
        source: Box<TiledError>,
    },
    /// A tileset image could not be decoded.
    #[error("tileset image {path}: {message}")]
    Image {
        /// The image file.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

/// A Tiled map: the map and its tilesets with their image paths (relative to the map).
#[derive(Clone, Debug)]
pub struct TiledMap {
    /// The map.
    pub map: TileMap,
    /// Tilesets in file order.
    pub tilesets: Vec<Tileset>,
    /// Each tileset's image file, resolved against the map's directory (for an image
    /// collection, its first tile's image).
    pub images: Vec<PathBuf>,
    /// For each tileset that is an image collection, its tiles' images; empty for grid
    /// atlases.
    pub tile_images: Vec<Vec<TileImage>>,
    /// For each tileset, whether it is the one-tile set holding an image layer's image
    /// (its tile is the whole image, whatever its size).
    pub whole_images: Vec<bool>,
    /// What the import skipped or read approximately (an unsupported layer type, a
    /// feature drawn differently from Tiled), one line each; the rest of the map is
    /// read.
    pub warnings: Vec<String>,
}

impl TiledError {
    /// The error without the file it came from ([`TiledError::File`] unwrapped).
    pub fn root(&self) -> &TiledError {
        match self {
            TiledError::File { source, .. } => source.root(),
            e => e,
        }
    }

    /// `self`, named as coming from map file `path` (errors that already name their
    /// file, a missing or undecodable file, are left as they are).
    pub fn in_file(self, path: &std::path::Path) -> TiledError {
        match self {
            e @ (TiledError::Io { .. } | TiledError::Image { .. } | TiledError::File { .. }) => e,
            e => TiledError::File {
                path: path.to_path_buf(),
                source: Box::new(e),
            },
        }
    }
}

impl TiledMap {
    /// Read every tileset's image into it ([`Tileset::pixels`]), as [`load_atlases`]
    /// does: an image of another size than declared is drawn at its real size, a
    /// missing one as a checker, each with a warning in [`TiledMap::warnings`].
    pub fn load_images(&mut self) -> Result<(), TiledError> {
        let pixels = load_atlases(self)?;
        for ((set, px), path) in self.tilesets.iter_mut().zip(pixels).zip(&self.images) {
            set.set_pixels(px).map_err(|e| TiledError::Image {
                path: path.clone(),
                message: e.to_string(),
            })?;
        }
        Ok(())
    }

    /// Draw its shape, point and text objects as Tiled does (`Some(style)`), or only
    /// its tile objects (`None`): bakes them ([`crate::tiles::bake_objects`]) into
    /// extra tilesets ([`crate::tiles::OBJECT_ART_TILESET`], last in
    /// [`TiledMap::tilesets`], their image paths empty) replacing any earlier ones, and
    /// adds what was not drawn to [`TiledMap::warnings`]. [`crate::tiles::open_map`]
    /// calls it with the default style; call it again after changing objects.
    pub fn draw_objects(&mut self, style: Option<&super::object_art::ObjectStyle>) {
        use super::object_art::OBJECT_ART_TILESET;
        while let Some(i) = (0..self.tilesets.len()).find(|&i| {
            self.tilesets[i].name == OBJECT_ART_TILESET && self.images[i].as_os_str().is_empty()
        }) {
            self.tilesets.remove(i);
            self.images.remove(i);
            self.tile_images.remove(i);
            if i < self.whole_images.len() {
                self.whole_images.remove(i);
            }
        }
        let Some(style) = style else {
            for l in &mut self.map.layers {
                if let super::map::Layer::Objects(l) = l {
                    l.art.clear();
                }
            }
            return;
        };
        let first = self
            .tilesets
            .iter()
            .map(|t| t.first_gid as u64 + t.tile_count() as u64)
            .max()
            .unwrap_or(1)
            .clamp(1, u32::MAX as u64) as u32;
        let baked = super::object_art::bake_objects(&mut self.map, first, style);
        self.warnings.extend(baked.warnings);
        for set in baked.tilesets {
            self.tilesets.push(set);
            self.images.push(PathBuf::new());
            self.tile_images.push(Vec::new());
        }
        self.whole_images.resize(self.tilesets.len(), false);
    }

    /// The tilesets with their own pixels, as the renderers take them; errors naming
    /// the first tileset whose image was not loaded.
    pub fn loaded_atlases(&self) -> Result<Vec<Atlas<'_>>, TiledError> {
        self.tilesets
            .iter()
            .zip(&self.images)
            .map(|(set, path)| {
                let rgba = set.pixels().ok_or_else(|| TiledError::Image {
                    path: path.clone(),
                    message: format!(
                        "tileset {:?}: image not loaded (use open_map or load_images)",
                        set.name
                    ),
                })?;
                Ok(Atlas { set, rgba })
            })
            .collect()
    }

    /// The tilesets paired with separately loaded pixels (from [`load_atlases`]), as
    /// the CPU renderer takes them.
    pub fn atlases<'a>(&'a self, pixels: &'a [Vec<u8>]) -> Vec<Atlas<'a>> {
        self.tilesets
            .iter()
            .zip(pixels)
            .map(|(set, rgba)| Atlas { set, rgba })
            .collect()
    }
}

/// One tile's image in an image-collection tileset.
#[derive(Clone, Debug, PartialEq)]
pub struct TileImage {
    /// Local tile id.
    pub id: u32,
    /// The image file, resolved against the tileset's directory.
    pub path: PathBuf,
    /// The part of the image the tile shows, `[x, y, width, height]` pixels (Tiled 1.9's
    /// tile `x`/`y`/`width`/`height`); `None`: the whole image.
    pub rect: Option<[u32; 4]>,
    /// Texels of this exact colour are transparent (the image's `trans`).
    pub transparent: Option<[u8; 3]>,
}

/// A tileset and where its pixels come from: the atlas image, and for an image
/// collection each tile's image.
#[cfg(feature = "tiled")]
pub(crate) type LoadedSet = (Tileset, PathBuf, Vec<TileImage>);

/// An image-collection tileset from its tiles' images with the `(width, height)` each
/// shows (its sub-rectangle's, else the image's), any order, packed by
/// [`Tileset::from_images`].
#[cfg(feature = "tiled")]
pub(crate) fn collection_set(
    name: &str,
    first_gid: u32,
    mut tiles: Vec<(TileImage, u32, u32)>,
) -> Result<LoadedSet, TiledError> {
    tiles.sort_by_key(|t| t.0.id);
    let Some(first) = tiles.first().map(|t| t.0.path.clone()) else {
        return Err(TiledError::Invalid(format!(
            "tileset {name:?} has neither an image nor tile images"
        )));
    };
    let sizes: Vec<(u32, u32, u32)> = tiles.iter().map(|t| (t.0.id, t.1, t.2)).collect();
    let set = Tileset::from_images(name, first_gid, &sizes)
        .map_err(|e| TiledError::Invalid(format!("tileset {name:?}: {e}")))?;
    Ok((set, first, tiles.into_iter().map(|t| t.0).collect()))
}

/// A collection tile's sub-rectangle from Tiled's `x`, `y`, `width`, `height` (`width`
/// or `height` 0: to the image's edge, as Tiled defaults them), or `None` for the
/// whole image.
#[cfg(feature = "tiled")]
pub(crate) fn sub_rect(x: i64, y: i64, w: i64, h: i64, image: (u32, u32)) -> Option<[u32; 4]> {
    if x == 0 && y == 0 && (w == 0 || w == image.0 as i64) && (h == 0 || h == image.1 as i64) {
        return None;
    }
    let c = |v: i64| v.clamp(0, u32::MAX as i64) as u32;
    let (x, y) = (c(x), c(y));
    let w = if w > 0 {
        c(w)
    } else {
        image.0.saturating_sub(x)
    };
    let h = if h > 0 {
        c(h)
    } else {
        image.1.saturating_sub(y)
    };
    Some([x, y, w, h])
}

/// World position (see [`Orientation`]) of a Tiled object coordinate. Orthogonal maps
/// use pixels as they are; isometric maps measure both object axes along the tile
/// axes in units of the tile height.
#[cfg(feature = "tiled")]
pub(crate) fn tiled_object_to_world(map: &TileMap, ox: f32, oy: f32) -> (f32, f32) {
    use super::map::Orientation;
    match map.orientation {
        // Staggered and hexagonal maps place objects in pixels, as orthogonal ones.
        Orientation::Orthogonal | Orientation::Staggered(_) | Orientation::Hexagonal { .. } => {
            (ox, oy)
        }
        Orientation::Isometric => {
            let (tw, th) = (map.tile_width as f32, map.tile_height as f32);
            let (fx, fy) = (ox / th, oy / th);
            ((fx - fy) * tw * 0.5 + tw * 0.5, (fx + fy) * th * 0.5)
        }
    }
}

/// What a layer inherits from the groups it is in: Tiled multiplies opacity, tint and
/// parallax and adds offsets down the group tree.
#[cfg(feature = "tiled")]
#[derive(Clone, Copy, Debug)]
pub(crate) struct Inherit {
    pub visible: bool,
    pub opacity: f32,
    pub offset: [f32; 2],
    pub parallax: [f32; 2],
    pub tint: [u8; 4],
}

#[cfg(feature = "tiled")]
impl Default for Inherit {
    fn default() -> Self {
        Self {
            visible: true,
            opacity: 1.0,
            offset: [0.0; 2],
            parallax: [1.0; 2],
            tint: super::map::NO_TINT,
        }
    }
}

#[cfg(feature = "tiled")]
impl Inherit {
    /// A layer's own values combined with its groups' (`self`). Non-finite values are
    /// replaced by the defaults.
    pub fn with(
        &self,
        visible: bool,
        opacity: f32,
        offset: [f32; 2],
        parallax: [f32; 2],
        tint: Option<[u8; 4]>,
    ) -> Self {
        let fin = |v: f32, d: f32| if v.is_finite() { v } else { d };
        let t = tint.unwrap_or(super::map::NO_TINT);
        let mul = |a: u8, b: u8| ((a as u32 * b as u32 + 127) / 255) as u8;
        Self {
            visible: self.visible && visible,
            opacity: self.opacity * fin(opacity, 1.0).clamp(0.0, 1.0),
            offset: [
                self.offset[0] + fin(offset[0], 0.0),
                self.offset[1] + fin(offset[1], 0.0),
            ],
            parallax: [
                self.parallax[0] * fin(parallax[0], 1.0),
                self.parallax[1] * fin(parallax[1], 1.0),
            ],
            tint: [
                mul(self.tint[0], t[0]),
                mul(self.tint[1], t[1]),
                mul(self.tint[2], t[2]),
                mul(self.tint[3], t[3]),
            ],
        }
    }
}

#[cfg(feature = "tiled")]
impl Inherit {
    /// A tile layer named `name` with these values.
    pub fn tile_layer(&self, name: &str, chunk_size: u32) -> super::map::TileLayer {
        let mut l = super::map::TileLayer::new(name, chunk_size);
        l.visible = self.visible;
        l.opacity = self.opacity;
        l.offset = self.offset;
        l.parallax = self.parallax;
        l.tint = self.tint;
        l
    }

    /// An object layer named `name` of `objects` drawn in `color` (Tiled's default when
    /// `None`) in `draw_order` with these values.
    pub fn object_layer(
        &self,
        name: &str,
        color: Option<[u8; 4]>,
        draw_order: super::map::DrawOrder,
        objects: Vec<super::map::MapObject>,
    ) -> super::map::Layer {
        super::map::Layer::Objects(super::map::ObjectLayer {
            name: name.into(),
            visible: self.visible,
            opacity: self.opacity,
            offset: self.offset,
            parallax: self.parallax,
            tint: self.tint,
            color: color.unwrap_or(super::objects::DEFAULT_OBJECT_COLOR),
            objects,
            draw_order,
            art: Vec::new(),
        })
    }

    /// An image layer named `name` showing gid `gid` with these values.
    pub fn image_layer(&self, name: &str, gid: u32, repeat: (bool, bool)) -> super::map::Layer {
        super::map::Layer::Image(super::map::ImageLayer {
            name: name.into(),
            visible: self.visible,
            opacity: self.opacity,
            offset: self.offset,
            parallax: self.parallax,
            tint: self.tint,
            tile: super::map::Tile::new(gid),
            repeat_x: repeat.0,
            repeat_y: repeat.1,
        })
    }
}

/// Tiled's colour text, `#RRGGBB` or `#AARRGGBB` (the `#` optional), as RGBA8.
#[cfg(feature = "tiled")]
pub(crate) fn parse_color(s: &str) -> Option<[u8; 4]> {
    let h = s.trim().trim_start_matches('#');
    let b = |i: usize| u8::from_str_radix(h.get(i..i + 2)?, 16).ok();
    match h.len() {
        6 => Some([b(0)?, b(2)?, b(4)?, 255]),
        8 => Some([b(2)?, b(4)?, b(6)?, b(0)?]),
        _ => None,
    }
}

/// The atlas size a grid of `columns` (1 when absent or 0) by `count / columns` rows
/// of `tile` pixels with `margin` and `spacing` needs: the size of a tileset whose
/// file gives no image size and whose image cannot be read.
#[cfg(feature = "tiled")]
pub(crate) fn grid_extent(
    tile: (u32, u32),
    margin: u32,
    spacing: u32,
    columns: Option<u32>,
    count: Option<u32>,
) -> (u32, u32) {
    let cols = columns.filter(|&c| c > 0).unwrap_or(1) as u64;
    let rows = count.map_or(1, |n| (n as u64).div_ceil(cols).max(1));
    let side = |n: u64, t: u32| {
        (2 * margin as u64 + n * (t as u64 + spacing as u64)).clamp(1, 1 << 16) as u32
    };
    (side(cols, tile.0), side(rows, tile.1))
}

/// How many tiles grid tileset `set` has cut from its image's real size (read from
/// the header at `path`); 0 for a collection or an image that cannot be read. What the
/// TMX importer, which numbers gids itself, reserves for a tileset whose image has
/// more tiles than its file says.
#[cfg(feature = "tiled")]
pub(crate) fn real_tile_count(set: &Tileset, path: &std::path::Path) -> u32 {
    if set.is_collection() {
        return 0;
    }
    image::image_dimensions(path)
        .ok()
        .and_then(|size| {
            Tileset::new(
                "",
                1,
                (set.tile_width, set.tile_height),
                set.margin,
                set.spacing,
                size,
            )
            .ok()
        })
        .map_or(0, |t| t.tile_count())
}

/// The size of the atlas at `path` when the file gives none (`declared` has a 0): its
/// header's, or when it cannot be read, [`grid_extent`]'s.
#[cfg(feature = "tiled")]
pub(crate) fn atlas_size(
    path: &std::path::Path,
    declared: (u32, u32),
    tile: (u32, u32),
    margin: u32,
    spacing: u32,
    grid: (Option<u32>, Option<u32>),
) -> (u32, u32) {
    if declared.0 > 0 && declared.1 > 0 {
        return declared;
    }
    image::image_dimensions(path)
        .unwrap_or_else(|_| grid_extent(tile, margin, spacing, grid.0, grid.1))
}

/// The one-tile tileset that holds an image layer's image: its size is the image
/// file's (read from its header; Tiled draws the image as it is), else what the map
/// says, else 1 × 1 (a missing image is warned about when the images are loaded, and
/// drawn as a checker).
#[cfg(feature = "tiled")]
pub(crate) fn image_layer_set(
    layer: &str,
    first_gid: u32,
    path: PathBuf,
    (width, height): (u32, u32),
) -> Result<LoadedSet, TiledError> {
    let (w, h) = match image::image_dimensions(&path) {
        Ok(size) => size,
        Err(_) if width > 0 && height > 0 => (width, height),
        Err(_) => (1, 1),
    };
    let set = Tileset::new(
        format!("image layer {layer}"),
        first_gid,
        (w, h),
        0,
        0,
        (w, h),
    )
    .map_err(|e| TiledError::Invalid(format!("image layer {layer:?}: {e}")))?;
    Ok((set, path, Vec::new()))
}

/// Read and decode one image file as RGBA8.
fn read_rgba(path: &std::path::Path) -> Result<image::RgbaImage, TiledError> {
    let bytes = std::fs::read(path).map_err(|source| TiledError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(image::load_from_memory(&bytes)
        .map_err(|e| TiledError::Image {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?
        .to_rgba8())
}

/// `img` with the texels of colour `key` made transparent (Tiled's `trans`: an exact
/// match of red, green and blue, as Qt's colour mask).
fn keyed(mut img: image::RgbaImage, key: Option<[u8; 3]>) -> image::RgbaImage {
    if let Some(k) = key {
        for p in img.pixels_mut() {
            if p.0[..3] == k {
                p.0 = [0; 4];
            }
        }
    }
    img
}

/// The colours of the placeholder drawn where a tileset's image is missing: magenta
/// and black, the usual "missing texture" checker.
pub const MISSING_COLORS: [[u8; 4]; 2] = [[255, 0, 255, 255], [0, 0, 0, 255]];

/// Fill rectangle `(x, y, w, h)` of an RGBA8 image `aw` wide with a 2 × 2 checker
/// (magenta top-left).
fn checker(atlas: &mut [u8], aw: usize, (x, y, w, h): (u32, u32, u32, u32)) {
    let (hw, hh) = (w.div_ceil(2).max(1), h.div_ceil(2).max(1));
    for row in 0..h {
        for col in 0..w {
            let c = MISSING_COLORS[((col / hw + row / hh) % 2) as usize];
            let at = ((y + row) as usize * aw + (x + col) as usize) * 4;
            if let Some(px) = atlas.get_mut(at..at + 4) {
                px.copy_from_slice(&c);
            }
        }
    }
}

/// Most texels of the one tile image a missing image's placeholder has (2²⁴: 64 MiB).
const MAX_PLACEHOLDER_TEXELS: u64 = 1 << 24;

/// `set` (whose image is missing) turned into its placeholder: every tile shows the
/// same magenta-and-black checker of the tile's size, kept once (a collection whose ids
/// all show one rectangle), so the memory does not grow with the declared atlas; its
/// pixels. A set whose tiles are over [`MAX_PLACEHOLDER_TEXELS`] or that has more than
/// 2²⁰ tiles draws nothing instead (a warning says so).
fn placeholder(set: &mut Tileset, who: &str, warnings: &mut Vec<String>) -> Vec<u8> {
    let (tw, th) = (set.tile_width.max(1), set.tile_height.max(1));
    let ids: Vec<(u32, [u32; 4])> = (0..set.tile_count().min(1 << 20))
        .map(|id| (id, [0, 0, tw, th]))
        .collect();
    let fits = tw as u64 * th as u64 <= MAX_PLACEHOLDER_TEXELS && set.tile_count() <= 1 << 20;
    let layout = Tileset::from_packed(set.name.clone(), set.first_gid, (tw, th), &ids);
    match layout {
        Ok(layout) if fits => {
            *set = set.regridded(layout);
            let mut rgba = vec![0u8; tw as usize * th as usize * 4];
            checker(&mut rgba, tw as usize, (0, 0, tw, th));
            rgba
        }
        _ => {
            warnings.push(format!(
                "{who}: {} tiles of {tw}×{th} are too many or too large for a placeholder; \
                 they are not drawn",
                set.tile_count()
            ));
            if let Ok(one) = Tileset::new(set.name.clone(), set.first_gid, (1, 1), 0, 0, (1, 1)) {
                *set = set.regridded(one.with_grid(None, Some(1)).0);
            }
            vec![0; 4]
        }
    }
}

/// What a missing or undecodable image becomes: a warning naming the file and what
/// wanted it (Tiled opens such maps and draws the rest); other errors stay errors.
fn missing(e: TiledError, who: &str, warnings: &mut Vec<String>) -> Result<(), TiledError> {
    match e {
        TiledError::Io { .. } | TiledError::Image { .. } => {
            warnings.push(format!(
                "{who}: {e}; its tiles are drawn as a magenta-and-black checker"
            ));
            Ok(())
        }
        e => Err(e),
    }
}

/// Load each tileset's atlas as RGBA8; an image collection's tile images are packed
/// into its atlas (transparent between them). As Tiled does:
///
/// * an image whose size differs from what the file declared is used at its real size
///   (the tileset's grid, or the collection's packing, is recomputed, its tile count
///   capped at the gids before the next tileset) with a warning in
///   [`TiledMap::warnings`];
/// * an image that is missing or cannot be decoded gives a warning naming the file and
///   the tileset (or image layer) that wanted it, and its tiles are drawn as a
///   magenta-and-black checker ([`MISSING_COLORS`]); the rest of the map is drawn.
///
/// The tilesets of `m` are updated to the sizes drawn.
pub fn load_atlases(m: &mut TiledMap) -> Result<Vec<Vec<u8>>, TiledError> {
    let TiledMap {
        tilesets,
        images,
        tile_images,
        whole_images,
        warnings,
        ..
    } = m;
    let mut out = Vec::with_capacity(tilesets.len());
    // The gids each set may use: up to the next set's first gid.
    let mut firsts: Vec<u32> = tilesets.iter().map(|s| s.first_gid).collect();
    firsts.sort_unstable();
    for (i, (set, path)) in tilesets.iter_mut().zip(images.iter()).enumerate() {
        // A tileset with no image file (baked object images) keeps its own pixels.
        if let (true, Some(px)) = (path.as_os_str().is_empty(), set.pixels()) {
            out.push(px.to_vec());
            continue;
        }
        let first = set.first_gid;
        let room = firsts
            .iter()
            .find(|&&f| f > first)
            .map_or(u32::MAX - first, |&f| f - first);
        let tiles = tile_images.get(i).map_or(&[][..], Vec::as_slice);
        let whole = whole_images.get(i).copied().unwrap_or(false);
        let who = if whole {
            set.name.clone()
        } else {
            format!("tileset {:?}", set.name)
        };
        let px = if tiles.is_empty() {
            grid_atlas(set, path, &who, whole, room, warnings)?
        } else {
            collection_atlas(set, tiles, &who, warnings)?
        };
        out.push(px);
    }
    Ok(out)
}

/// A grid atlas (or an image layer's image when `whole`) from `path`, `set` regridded
/// to the image's real size.
fn grid_atlas(
    set: &mut Tileset,
    path: &std::path::Path,
    who: &str,
    whole: bool,
    room: u32,
    warnings: &mut Vec<String>,
) -> Result<Vec<u8>, TiledError> {
    let img = match read_rgba(path) {
        Ok(img) => keyed(img, set.transparent_color),
        Err(e) => {
            missing(e, who, warnings)?;
            return Ok(placeholder(set, who, warnings));
        }
    };
    let (w, h) = img.dimensions();
    if (w, h) != (set.image_width, set.image_height) {
        let tile = if whole {
            (w, h)
        } else {
            (set.tile_width, set.tile_height)
        };
        let (margin, spacing) = (set.margin, set.spacing);
        let regrid = Tileset::new(
            set.name.clone(),
            set.first_gid,
            tile,
            margin,
            spacing,
            (w, h),
        )
        .map_err(|e| TiledError::Image {
            path: path.to_path_buf(),
            message: format!("{who}: {e}"),
        })?;
        let most = regrid.tile_count().min(room);
        let regrid = regrid.with_grid(None, Some(most)).0;
        warnings.push(format!(
            "{who}: image {} is {w}×{h}, the file says {}×{}; drawn at the image's size as \
             Tiled does ({} tiles, {} columns)",
            path.display(),
            set.image_width,
            set.image_height,
            regrid.tile_count(),
            regrid.columns()
        ));
        *set = set.regridded(regrid);
    }
    Ok(img.into_raw())
}

/// An image collection's atlas: each tile's image (its sub-rectangle, clamped to the
/// image) packed; the packing is redone when an image's real size is not the declared
/// one; a missing image's tile is a checker.
fn collection_atlas(
    set: &mut Tileset,
    tiles: &[TileImage],
    who: &str,
    warnings: &mut Vec<String>,
) -> Result<Vec<u8>, TiledError> {
    let mut imgs = Vec::with_capacity(tiles.len());
    let mut repack = false;
    for t in tiles {
        let declared = set.pixel_rect(t.id).map(|r| (r.2, r.3));
        let img = match read_rgba(&t.path) {
            Ok(img) => keyed(img, t.transparent.or(set.transparent_color)),
            Err(e) => {
                missing(e, &format!("{who}, tile {}", t.id), warnings)?;
                imgs.push(None);
                continue;
            }
        };
        let img = match t.rect {
            Some([rx, ry, rw, rh]) => {
                // As Qt's image copy, which Tiled uses: what lies outside the image is
                // transparent, the rectangle keeps its size.
                let (iw, ih) = img.dimensions();
                let (x, y) = (rx.min(iw), ry.min(ih));
                let (cw, ch) = (rw.min(iw - x), rh.min(ih - y));
                if (cw, ch) != (rw, rh) {
                    warnings.push(format!(
                        "{who}, tile {}: its rectangle {rw}×{rh} at ({rx}, {ry}) reaches out \
                         of the {iw}×{ih} image {}; transparent outside it, as in Tiled",
                        t.id,
                        t.path.display()
                    ));
                }
                let mut part = image::RgbaImage::new(rw, rh);
                let inside = image::imageops::crop_imm(&img, x, y, cw, ch).to_image();
                image::imageops::replace(&mut part, &inside, 0, 0);
                part
            }
            None => img,
        };
        if declared != Some(img.dimensions()) {
            let (dw, dh) = declared.unwrap_or((0, 0));
            warnings.push(format!(
                "{who}, tile {}: image {} is {}×{}, the file says {dw}×{dh}; drawn at the \
                 image's size as Tiled does",
                t.id,
                t.path.display(),
                img.width(),
                img.height()
            ));
            repack = true;
        }
        imgs.push(Some(img));
    }
    if repack {
        let sizes: Vec<(u32, u32, u32)> = tiles
            .iter()
            .zip(&imgs)
            .filter_map(|(t, img)| {
                let (w, h) = match img {
                    Some(i) => i.dimensions(),
                    None => set.pixel_rect(t.id).map(|r| (r.2, r.3))?,
                };
                Some((t.id, w, h))
            })
            .collect();
        let packed = Tileset::from_images(set.name.clone(), set.first_gid, &sizes)
            .map_err(|e| TiledError::Invalid(format!("{who}: {e}")))?;
        *set = set.regridded(packed);
    }
    let aw = set.image_width as usize;
    let mut atlas = vec![0u8; aw * set.image_height as usize * 4];
    for (t, img) in tiles.iter().zip(&imgs) {
        let Some((x, y, w, h)) = set.pixel_rect(t.id) else {
            continue;
        };
        let Some(img) = img else {
            checker(&mut atlas, aw, (x, y, w, h));
            continue;
        };
        for row in 0..h.min(img.height()) as usize {
            let n = w.min(img.width()) as usize * 4;
            let src = &img.as_raw()[row * img.width() as usize * 4..][..n];
            let at = ((y as usize + row) * aw + x as usize) * 4;
            atlas[at..at + n].copy_from_slice(src);
        }
    }
    Ok(atlas)
}
