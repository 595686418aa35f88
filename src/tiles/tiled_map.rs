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
    /// Read every tileset's image into it ([`Tileset::pixels`]); a missing or
    /// mismatched image is an error naming the file.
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

    /// An object layer named `name` of `objects` with these values.
    pub fn object_layer(
        &self,
        name: &str,
        objects: Vec<super::map::MapObject>,
    ) -> super::map::Layer {
        super::map::Layer::Objects(super::map::ObjectLayer {
            name: name.into(),
            visible: self.visible,
            opacity: self.opacity,
            offset: self.offset,
            parallax: self.parallax,
            tint: self.tint,
            objects,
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

/// The one-tile tileset that holds an image layer's image (`width × height`, read
/// from the file's header when the map does not say).
#[cfg(feature = "tiled")]
pub(crate) fn image_layer_set(
    layer: &str,
    first_gid: u32,
    path: PathBuf,
    (width, height): (u32, u32),
) -> Result<LoadedSet, TiledError> {
    let (w, h) = if width > 0 && height > 0 {
        (width, height)
    } else {
        image::image_dimensions(&path).map_err(|e| match e {
            image::ImageError::IoError(source) => TiledError::Io {
                path: path.clone(),
                source,
            },
            e => TiledError::Image {
                path: path.clone(),
                message: e.to_string(),
            },
        })?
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

/// Load each tileset's atlas as RGBA8, checking its size against the tileset; an image
/// collection's tile images are packed into its atlas (transparent between them). A
/// missing file is an error naming it.
pub fn load_atlases(m: &TiledMap) -> Result<Vec<Vec<u8>>, TiledError> {
    m.tilesets
        .iter()
        .zip(&m.images)
        .enumerate()
        .map(|(i, (set, path))| {
            if let Some(tiles) = m.tile_images.get(i).filter(|t| !t.is_empty()) {
                let (aw, ah) = (set.image_width as usize, set.image_height as usize);
                let mut atlas = vec![0u8; aw * ah * 4];
                for t in tiles {
                    let (id, p) = (&t.id, &t.path);
                    let mut img = read_rgba(p)?;
                    let Some((x, y, w, h)) = set.pixel_rect(*id) else {
                        continue;
                    };
                    if let Some([rx, ry, rw, rh]) = t.rect {
                        let fits = rx as u64 + rw as u64 <= img.width() as u64
                            && ry as u64 + rh as u64 <= img.height() as u64;
                        if !fits {
                            return Err(TiledError::Image {
                                path: p.clone(),
                                message: format!(
                                    "tile {id}'s rectangle {rw}×{rh} at ({rx}, {ry}) is outside the {}×{} image",
                                    img.width(),
                                    img.height()
                                ),
                            });
                        }
                        img = image::imageops::crop_imm(&img, rx, ry, rw, rh).to_image();
                    }
                    if img.dimensions() != (w, h) {
                        return Err(TiledError::Image {
                            path: p.clone(),
                            message: format!(
                                "image is {}×{}, the tileset says {w}×{h}",
                                img.width(),
                                img.height()
                            ),
                        });
                    }
                    for row in 0..h as usize {
                        let src = &img.as_raw()[row * w as usize * 4..][..w as usize * 4];
                        let at = ((y as usize + row) * aw + x as usize) * 4;
                        atlas[at..at + w as usize * 4].copy_from_slice(src);
                    }
                }
                return Ok(atlas);
            }
            let img = read_rgba(path)?;
            if img.dimensions() != (set.image_width, set.image_height) {
                return Err(TiledError::Image {
                    path: path.clone(),
                    message: format!(
                        "image is {}×{}, the tileset says {}×{}",
                        img.width(),
                        img.height(),
                        set.image_width,
                        set.image_height
                    ),
                });
            }
            Ok(img.into_raw())
        })
        .collect()
}
