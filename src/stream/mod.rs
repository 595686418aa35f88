//! Terrain streamed from disk: the [`HeightSource`] trait (one tile of one level at a
//! time), its implementations (a tiled GeoTIFF file, a heightfield in memory, the
//! procedural generator) and a writer of tiled GeoTIFFs with overviews in the layout of
//! GDAL's COG driver, which never holds more than a row of tiles.
//!
//! Levels: level 0 is full resolution; level `k` has `⌈n / 2ᵏ⌉` samples per axis and
//! spacing `spacing · 2ᵏ`. Terrane's own levels are decimated (level `k` sample `i` is
//! level-0 sample `i·2ᵏ`, the vertex lattice of the quadtree's coarser levels); a
//! GDAL-written file's overviews are whatever its resampling made them.

mod cog_write;
mod edits;
mod error;
mod georef;
mod journal;
mod page_atlas;
mod page_cache;
mod resident;
mod rows;
mod source;
mod tiff_decode;
mod tiff_ifd;
mod tiff_region;
mod tiff_source;

pub use cog_write::{convert_cog, write_cog, write_cog_to, CogCompression, CogOptions, CogReport};
pub use edits::{EditedSource, Replaced, TileState, Written};
pub use error::StreamError;
pub use georef::{GeoCrs, GeoRef};
pub(crate) use journal::{fnv1a, with_suffix};
pub use journal::{journal_path, recover, write_in_place, CrashAt, TileWrite, SIDECAR_SUFFIX};
pub use page_atlas::{PageAtlas, Placed};
pub use page_cache::{PageCache, PageCacheOptions, PageStats};
pub use resident::{HeightsRef, ResidentSource};
pub(crate) use rows::{gather_rect, RowReader};
pub use source::{
    GeneratedSource, HeightSource, LevelInfo, MemorySource, SourceInfo, TileKey, TileRead,
};
pub use tiff_region::{GeoTiffReport, TiffSource};
pub use tiff_source::{implausible_heights, InPlaceLayout, TiffSourceOptions, PLAUSIBLE_HEIGHT_M};
