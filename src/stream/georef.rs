//! Georeferencing as a GeoTIFF states it, carried from the file Terrane read to every
//! file it writes: the GeoKey directory with its double and ASCII parameters (the CRS,
//! verbatim), the raster type, the grid's origin and pixel size in map units, and the
//! NoData tag.
//!
//! Orientation: a [`GeoRef`] always describes the terrain's grid, after the reader's
//! flips and resampling: sample `(0, 0)` is the north-western sample, columns run east
//! (+X) and rows run south (+Z), so a file written from it is north-up whatever its
//! source was, and every sample keeps its map coordinates.

use super::tiff_ifd::Value;
use glam::DVec3;

/// GeoKey ids Terrane reads.
pub(crate) mod key {
    /// GTModelTypeGeoKey: 1 projected, 2 geographic, 3 geocentric.
    pub const MODEL_TYPE: u16 = 1024;
    /// GTRasterTypeGeoKey: 1 PixelIsArea (default), 2 PixelIsPoint.
    pub const RASTER_TYPE: u16 = 1025;
    /// GeographicTypeGeoKey (EPSG code of a geographic CRS).
    pub const GEOGRAPHIC_TYPE: u16 = 2048;
    /// ProjectedCSTypeGeoKey (EPSG code of a projected CRS).
    pub const PROJECTED_CS_TYPE: u16 = 3072;
    /// ProjLinearUnitsGeoKey.
    pub const PROJ_LINEAR_UNITS: u16 = 3076;
    /// VerticalUnitsGeoKey.
    pub const VERTICAL_UNITS: u16 = 4099;
}

/// TIFF tags of the georeferencing.
pub(crate) mod tag {
    pub const MODEL_PIXEL_SCALE: u16 = 33550;
    pub const MODEL_TIEPOINT: u16 = 33922;
    pub const MODEL_TRANSFORMATION: u16 = 34264;
    pub const GEO_KEY_DIRECTORY: u16 = 34735;
    pub const GEO_DOUBLE_PARAMS: u16 = 34736;
    pub const GEO_ASCII_PARAMS: u16 = 34737;
    pub const GDAL_NODATA: u16 = 42113;
}

/// EPSG unit code of the metre.
const METRE: u16 = 9001;

/// Metres per unit for an EPSG unit-of-measure code (linear units).
pub(crate) fn unit_metres(code: u16) -> Option<f64> {
    match code {
        9001 => Some(1.0),
        9002 => Some(0.3048),
        9003 => Some(1200.0 / 3937.0),
        9036 => Some(1000.0),
        _ => None,
    }
}

/// The file's coordinate reference system, as far as the GeoKeys say.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct GeoCrs {
    /// GTModelType: 1 projected, 2 geographic, 3 geocentric (`None`: not given).
    pub model_type: Option<u16>,
    /// EPSG code of the projected or geographic CRS, if given.
    pub epsg: Option<u16>,
    /// Whether the raster type is PixelIsPoint (samples at pixel corners' model
    /// coordinates) rather than the default PixelIsArea.
    pub pixel_is_point: bool,
}

/// Where a terrain's samples sit in a map, as a GeoTIFF says (see the module docs).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct GeoRef {
    /// GeoKey directory entries `[key, location, count, value]` as stored (location 0:
    /// the value is inline; 34736 / 34737: `count` values at index `value` of
    /// [`GeoRef::doubles`] / [`GeoRef::ascii`]), without the directory's header.
    pub keys: Vec<[u16; 4]>,
    /// GeoDoubleParams (tag 34736).
    pub doubles: Vec<f64>,
    /// GeoAsciiParams (tag 34737).
    pub ascii: String,
    /// Map coordinates (easting, northing, or longitude, latitude; the CRS's units) of
    /// the centre of sample (0, 0), the north-western sample.
    pub origin: [f64; 2],
    /// Map units between samples: along +X (east) and along +Z (rows, southward). Both
    /// positive.
    pub pixel: [f64; 2],
    /// The source's GDAL NoData tag, verbatim.
    pub nodata: Option<String>,
}

impl GeoRef {
    /// The georeferencing Terrane writes for a terrain that has none of its own: a
    /// projected grid in metres (no CRS code), sample (0, 0) at easting `origin.x`,
    /// northing `−origin.z`, PixelIsPoint, pixel size `spacing`.
    pub fn local(spacing: f32, origin: DVec3) -> Self {
        let s = spacing as f64;
        Self {
            keys: vec![
                [key::MODEL_TYPE, 0, 1, 1],
                [key::RASTER_TYPE, 0, 1, 2],
                [key::PROJ_LINEAR_UNITS, 0, 1, METRE],
                [key::VERTICAL_UNITS, 0, 1, METRE],
            ],
            doubles: Vec::new(),
            ascii: String::new(),
            origin: [origin.x, -origin.z],
            pixel: [s, s],
            nodata: None,
        }
    }

    /// The inline value of GeoKey `k`, if the directory has it.
    pub fn key(&self, k: u16) -> Option<u16> {
        self.keys
            .iter()
            .find(|e| e[0] == k && e[1] == 0)
            .map(|e| e[3])
    }

    /// The CRS as far as the keys say.
    pub fn crs(&self) -> GeoCrs {
        GeoCrs {
            model_type: self.key(key::MODEL_TYPE),
            epsg: self
                .key(key::PROJECTED_CS_TYPE)
                .or(self.key(key::GEOGRAPHIC_TYPE))
                .filter(|&c| c != 0 && c != 32767),
            pixel_is_point: self.key(key::RASTER_TYPE) == Some(2),
        }
    }

    /// Whether the CRS is geographic (degrees).
    pub fn is_geographic(&self) -> bool {
        self.key(key::MODEL_TYPE) == Some(2)
    }

    /// Metres per map unit of a projected CRS (1 when the keys do not say; `None` for
    /// a geographic CRS or an unknown unit code).
    pub fn linear_unit_metres(&self) -> Option<f64> {
        if self.is_geographic() {
            return None;
        }
        match self.key(key::PROJ_LINEAR_UNITS) {
            Some(u) => unit_metres(u),
            None => Some(1.0),
        }
    }

    /// The entries of a GeoKey directory tag (34735): header `[1, 1, 0, n]`, then each
    /// key's four shorts.
    pub(crate) fn parse_keys(dir: &[u64]) -> Vec<[u16; 4]> {
        if dir.len() < 4 {
            return Vec::new();
        }
        let n = dir[3] as usize;
        dir[4..]
            .chunks_exact(4)
            .take(n)
            .map(|e| [e[0] as u16, e[1] as u16, e[2] as u16, e[3] as u16])
            .collect()
    }

    /// The TIFF tags of this georeferencing for a file of f32 heights in metres:
    /// ModelPixelScale, ModelTiepoint (the corner of pixel (0, 0) for PixelIsArea, its
    /// centre for PixelIsPoint), the GeoKey directory with its parameters (vertical
    /// units set to metres, since Terrane writes metres) and the NoData tag.
    pub(crate) fn tiff_entries(&self) -> Vec<(u16, Value)> {
        let [px, py] = self.pixel;
        let [ox, oy] = self.origin;
        let (tx, ty) = if self.crs().pixel_is_point {
            (ox, oy)
        } else {
            (ox - px / 2.0, oy + py / 2.0)
        };
        let mut keys: Vec<[u16; 4]> = self
            .keys
            .iter()
            .copied()
            .filter(|k| k[0] != key::VERTICAL_UNITS)
            .collect();
        keys.push([key::VERTICAL_UNITS, 0, 1, METRE]);
        keys.sort_by_key(|k| k[0]);
        let mut dir = vec![1u16, 1, 0, keys.len() as u16];
        dir.extend(keys.iter().flatten());
        let mut e = vec![
            (tag::MODEL_PIXEL_SCALE, Value::Double(vec![px, py, 0.0])),
            (
                tag::MODEL_TIEPOINT,
                Value::Double(vec![0.0, 0.0, 0.0, tx, ty, 0.0]),
            ),
            (tag::GEO_KEY_DIRECTORY, Value::Short(dir)),
        ];
        if !self.doubles.is_empty() {
            e.push((tag::GEO_DOUBLE_PARAMS, Value::Double(self.doubles.clone())));
        }
        if !self.ascii.is_empty() {
            e.push((tag::GEO_ASCII_PARAMS, Value::Ascii(self.ascii.clone())));
        }
        if let Some(nd) = &self.nodata {
            e.push((tag::GDAL_NODATA, Value::Ascii(nd.clone())));
        }
        e
    }
}
