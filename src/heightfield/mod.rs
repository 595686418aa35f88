//! Heightfields: storage, sampling, import/export (PNG, RAW, GeoTIFF, scattered
//! points) and procedural generation.
//!
//! A [`Heightfield`] of `width × depth` samples spans X (columns) and Z (rows). Row 0 is
//! at the smallest Z, column 0 at the smallest X. Sample `(x, z)` sits at terrain-local
//! position `(x · spacing, height, z · spacing)`; the world position adds `origin` (f64).
//! Heights are stored as f32 metres relative to `origin.y`.

mod atomic;
mod error;
mod field;
mod fill;
mod generate;
mod geotiff;
mod io;
mod load;
mod noise;
mod points;
pub(crate) mod push_pull;

pub use crate::stream::{GeoCrs, GeoRef, GeoTiffReport, PLAUSIBLE_HEIGHT_M};
pub(crate) use atomic::hidden_sibling;
pub use atomic::{write_atomic, write_atomic_with};
pub use error::HeightfieldError;
pub(crate) use field::check_size;
pub use field::{Heightfield, SampleRect, DEFAULT_MAX_SAMPLES};
pub use fill::Fill;
pub use generate::GenerateParams;
pub(crate) use generate::Generator;
pub use geotiff::GeoTiffOptions;
pub use io::{ImportOptions, ImportReport, PngExport, PNG_MAPPING_KEY};
pub use load::{auto_height_scale, HeightFormat, LoadOptions, LoadReport, SaveReport};
pub use noise::Noise2;
pub use points::{read_points, Interpolation, PointsFormat, PointsOptions, PointsReport};
