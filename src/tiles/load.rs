//! Reading a Tiled map by its file extension.

use super::tiled_map::{TiledError, TiledMap};
use std::path::Path;

/// Read a Tiled map by its extension: `.tmx`, `.tmj` or `.json` (both need feature
/// `tiled`, on by default). Tileset images are resolved, not read: see [`open_map`].
/// Errors name the map file ([`TiledError::File`]; [`TiledError::root`] gives the
/// cause) or the file they concern.
pub fn load_map(path: impl AsRef<Path>) -> Result<TiledMap, TiledError> {
    let path = path.as_ref();
    by_extension(path).map_err(|e| e.in_file(path))
}

fn by_extension(path: &Path) -> Result<TiledMap, TiledError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        #[cfg(feature = "tiled")]
        Some("tmx") => super::tmx::load_tmx(path),
        #[cfg(feature = "tiled")]
        Some("tmj") | Some("json") => super::tiled_json::load_tiled_json(path),
        #[cfg(not(feature = "tiled"))]
        Some("tmx") | Some("tmj") | Some("json") => Err(TiledError::Unsupported(
            "Tiled maps need terrane's `tiled` feature".into(),
        )),
        _ => Err(TiledError::Unsupported(
            "not a .tmx, .tmj or .json map".into(),
        )),
    }
}

/// Read a Tiled map by its extension (see [`load_map`]), every tileset's image into
/// its tileset ([`TiledMap::load_images`]), and its shape, point and text objects baked
/// to be drawn as Tiled draws them ([`TiledMap::draw_objects`]; `draw_objects(None)`
/// turns that off): the map ready to draw.
pub fn open_map(path: impl AsRef<Path>) -> Result<TiledMap, TiledError> {
    let mut m = load_map(path)?;
    m.load_images()?;
    m.draw_objects(Some(&super::object_art::ObjectStyle::default()));
    Ok(m)
}
