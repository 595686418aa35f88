//! How the terrain looks, as plain data: material layers and their rules, the
//! procedural layer textures, user splat maps, the sun, sky, fog and water settings,
//! and the per-page sun shadows and ambient occlusion computed from the heights.
//!
//! The GPU renderer (`render`, feature `gpu`) and a game's own renderer read these;
//! nothing here needs a GPU. Units: metres, degrees; the sun's azimuth is clockwise
//! from north (−Z).

mod light;
mod materials;
mod splat;
mod sun;
mod texgen;
mod upload;

pub use light::{LightParams, LightPlan, LightTexel, MAX_MARGIN};
pub use materials::{band, LayerRule, LayerSource, MaterialLayer, Materials, Pattern, MAX_LAYERS};
pub use splat::SplatMap;
pub use sun::Sun;
pub use texgen::{layer_texture, LayerTexture};
pub use upload::{LayerUniform, MaterialTextures, MaterialsUniform, MATERIALS_WGSL};

/// Largest image (texels) a layer texture or splat map is read from: bounds the
/// memory before decoding.
pub const MAX_IMAGE_TEXELS: u64 = 8192 * 8192;

/// What can be wrong with look settings or their files.
#[derive(Debug, thiserror::Error)]
pub enum LookError {
    /// A parameter out of range.
    #[error("{0}")]
    Invalid(String),
    /// A file that cannot be used.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
}

/// Distance fog with aerial perspective: exponential height fog whose colour is the
/// sky's towards the view (with the sun's glow), thicker low down and far away, and
/// bluer with distance (extinction by wavelength).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Fog {
    /// Extinction at the base height, per metre (default 1.2e-4: half the light
    /// gone after about 5.8 km).
    pub density: f32,
    /// Height over which the density falls by e, metres (default 600).
    pub falloff_m: f32,
}

impl Default for Fog {
    fn default() -> Self {
        Self {
            density: 1.2e-4,
            falloff_m: 600.0,
        }
    }
}

/// A water plane.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Water {
    /// Surface height, metres (the heightfield's heights).
    pub level_m: f32,
    /// Depth over which the light under water falls by e, metres (default 3).
    pub clarity_m: f32,
    /// Ripple strength (0 flat mirror, 1 default).
    pub waves: f32,
}

impl Water {
    /// Water at `level_m` with the default clarity and waves. Errors: not finite.
    pub fn at(level_m: f32) -> Result<Self, LookError> {
        if !level_m.is_finite() {
            return Err(LookError::Invalid(format!(
                "water level {level_m}: give a finite height in metres"
            )));
        }
        Ok(Self {
            level_m,
            clarity_m: 3.0,
            waves: 1.0,
        })
    }
}

/// Per-frame look switches and values (`Copy`: the panel and the CLI both set it).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LookSettings {
    /// The debug look: today's plain height-and-slope colours, flat sky colour, no
    /// materials, fog, shadows or water (default off). One switch away.
    pub debug: bool,
    /// The sun.
    pub sun: Sun,
    /// Material layers (default on).
    pub materials: bool,
    /// Draw the surface's albedo unlit: no light, shadows, fog, water or tone curve
    /// (default off). A debug view of the material layers, and what the Bevy
    /// plugin's layers are compared against.
    pub albedo: bool,
    /// Sun shadows (default on).
    pub shadows: bool,
    /// Ambient occlusion (default on).
    pub ao: bool,
    /// How the light pages are computed (shadow reach, occlusion radius and
    /// strength); a change relights every page, like a new sun.
    pub light: LightParams,
    /// Sky gradient and sun disc (default on; off: the flat clear colour).
    pub sky: bool,
    /// Fog, if any (default on).
    pub fog: Option<Fog>,
    /// Water, if any (default none).
    pub water: Option<Water>,
    /// Seconds, for the water's ripples (default 0: a still frame).
    pub time_s: f32,
}

impl Default for LookSettings {
    fn default() -> Self {
        Self {
            debug: false,
            sun: Sun::default(),
            materials: true,
            albedo: false,
            shadows: true,
            ao: true,
            light: LightParams::default(),
            sky: true,
            fog: Some(Fog::default()),
            water: None,
            time_s: 0.0,
        }
    }
}

impl LookSettings {
    /// The debug look (plain shading, flat sky) with this sun.
    pub fn debug() -> Self {
        Self {
            debug: true,
            ..Self::default()
        }
    }
}
