//! Terrain material layers and the rules that place them.

use super::LookError;
use std::path::PathBuf;

/// Most layers a material set holds (the shader's arrays).
pub const MAX_LAYERS: usize = 8;

/// A procedural texture style.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Pattern {
    /// Green streaks and patches.
    Grass,
    /// Brown earth with pebbles.
    Dirt,
    /// Grey ridged rock with strata.
    Rock,
    /// Soft white.
    Snow,
    /// Pale rippled sand.
    Sand,
    /// Grey-brown stones.
    Gravel,
}

impl Pattern {
    /// Every pattern.
    pub const ALL: [Pattern; 6] = [
        Pattern::Grass,
        Pattern::Dirt,
        Pattern::Rock,
        Pattern::Snow,
        Pattern::Sand,
        Pattern::Gravel,
    ];
}

/// Where a layer's textures come from.
#[derive(Clone, Debug, PartialEq)]
pub enum LayerSource {
    /// Generated from the material set's seed.
    Procedural(Pattern),
    /// The user's PNGs: an albedo (RGB; resized to the set's texture size), an
    /// optional height map (its red channel; without one the albedo's luminance) and an
    /// optional tangent-space normal map (R along +u, G along +v, i.e. image rows
    /// down: DirectX-style; flip G of an OpenGL-style map; without one, normals come
    /// from the height map).
    Png {
        /// Albedo PNG.
        albedo: PathBuf,
        /// Height PNG, if any.
        height: Option<PathBuf>,
        /// Normal-map PNG, if any.
        normal: Option<PathBuf>,
    },
}

/// Where a layer lies. Each test is a band `[lo, hi]` with soft edges `soft` wide
/// (the weight ramps from 0 at `lo − soft` to 1 at `lo`, and back down from `hi` to
/// `hi + soft`); the layer's rule weight is the product of the three bands.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LayerRule {
    /// Height band, metres (the heightfield's heights; `f32::MIN`/`MAX` for open).
    pub height_m: [f32; 2],
    /// Soft edge of the height band, metres.
    pub height_soft_m: f32,
    /// Whether `height_m` is measured from the water level (a shore layer); such a
    /// layer has no weight while the water is off.
    pub above_water: bool,
    /// Slope band, degrees from horizontal (0–90).
    pub slope_deg: [f32; 2],
    /// Soft edge of the slope band, degrees.
    pub slope_soft_deg: f32,
    /// Curvature band: how far the sample lies below the mean of its four
    /// neighbours, per metre of spacing (positive in hollows, negative on ridges).
    pub curvature: [f32; 2],
    /// Soft edge of the curvature band.
    pub curvature_soft: f32,
    /// Strength (0–1) the rule's weight is scaled by.
    pub weight: f32,
}

impl Default for LayerRule {
    /// Everywhere.
    fn default() -> Self {
        Self {
            height_m: [f32::MIN, f32::MAX],
            height_soft_m: 1.0,
            above_water: false,
            slope_deg: [0.0, 90.0],
            slope_soft_deg: 1.0,
            curvature: [-1e9, 1e9],
            curvature_soft: 0.01,
            weight: 1.0,
        }
    }
}

/// One material layer.
#[derive(Clone, Debug, PartialEq)]
pub struct MaterialLayer {
    /// A name for panels and errors.
    pub name: String,
    /// Its textures.
    pub source: LayerSource,
    /// Linear RGB multiplied into the albedo (1, 1, 1: as the texture is).
    pub tint: [f32; 3],
    /// World size of one texture repeat, metres.
    pub scale_m: f32,
    /// Where it lies.
    pub rule: LayerRule,
}

/// A terrain's material layers and how they blend.
#[derive(Clone, Debug, PartialEq)]
pub struct Materials {
    /// Up to [`MAX_LAYERS`] layers. The first is the ground where no rule holds.
    pub layers: Vec<MaterialLayer>,
    /// Seed of the procedural textures.
    pub seed: u64,
    /// Texture side, texels (a power of two, 16–2048; default 256).
    pub texture_size: u32,
    /// Height-blend depth (0–1, default 0.25): how far below the highest
    /// (weight + detail height) a layer may be and still show. Small: sharp,
    /// detail-following transitions; large: soft cross-fades.
    pub blend_depth: f32,
    /// How much noise breaks the rules' borders: metres of height and, ×0.5,
    /// degrees of slope (default 12).
    pub border_noise: f32,
    /// Distance (m) up to which the texture detail is full (default 120).
    pub detail_near_m: f32,
    /// Distance (m) beyond which only the layers' mean colours are drawn (default
    /// 900; the detail fades between the two, so it does not shimmer).
    pub detail_far_m: f32,
    /// Slope (degrees) above which the textures are mapped triplanar (default 35).
    pub triplanar_deg: f32,
}

impl Default for Materials {
    /// Grass, dirt, rock, snow and sand by height and slope in metres and degrees, on
    /// any terrain: snow above 1 700 m (not on a 60 m hill), rock on slopes over
    /// about 38°, dirt between, sand within 2 m of the water.
    fn default() -> Self {
        let layer = |name: &str, p: Pattern, scale_m: f32, rule: LayerRule| MaterialLayer {
            name: name.into(),
            source: LayerSource::Procedural(p),
            tint: [1.0; 3],
            scale_m,
            rule,
        };
        Self {
            layers: vec![
                layer(
                    "grass",
                    Pattern::Grass,
                    6.0,
                    LayerRule {
                        height_m: [f32::MIN, 1500.0],
                        height_soft_m: 150.0,
                        slope_deg: [0.0, 26.0],
                        slope_soft_deg: 6.0,
                        ..Default::default()
                    },
                ),
                layer(
                    "dirt",
                    Pattern::Dirt,
                    5.0,
                    LayerRule {
                        slope_deg: [22.0, 40.0],
                        slope_soft_deg: 6.0,
                        weight: 0.9,
                        ..Default::default()
                    },
                ),
                layer(
                    "rock",
                    Pattern::Rock,
                    14.0,
                    LayerRule {
                        slope_deg: [38.0, 90.0],
                        slope_soft_deg: 6.0,
                        ..Default::default()
                    },
                ),
                layer(
                    "snow",
                    Pattern::Snow,
                    10.0,
                    LayerRule {
                        height_m: [1700.0, f32::MAX],
                        height_soft_m: 120.0,
                        slope_deg: [0.0, 42.0],
                        slope_soft_deg: 6.0,
                        ..Default::default()
                    },
                ),
                layer(
                    "sand",
                    Pattern::Sand,
                    5.0,
                    LayerRule {
                        height_m: [f32::MIN, 2.0],
                        height_soft_m: 1.5,
                        above_water: true,
                        slope_deg: [0.0, 24.0],
                        slope_soft_deg: 6.0,
                        ..Default::default()
                    },
                ),
            ],
            seed: 1,
            texture_size: 256,
            blend_depth: 0.25,
            border_noise: 12.0,
            detail_near_m: 120.0,
            detail_far_m: 900.0,
            triplanar_deg: 35.0,
        }
    }
}

impl Materials {
    /// Check the set: 1 to [`MAX_LAYERS`] layers, finite rules with `lo ≤ hi`,
    /// positive scales and distances.
    pub fn validate(&self) -> Result<(), LookError> {
        if self.layers.is_empty() || self.layers.len() > MAX_LAYERS {
            return Err(LookError::Invalid(format!(
                "{} material layers: use 1 to {MAX_LAYERS}",
                self.layers.len()
            )));
        }
        for l in &self.layers {
            let r = &l.rule;
            let ok = l.scale_m.is_finite()
                && l.scale_m > 0.0
                && l.tint.iter().all(|c| c.is_finite() && *c >= 0.0)
                && !r.height_m[0].is_nan()
                && !r.height_m[1].is_nan()
                && r.height_m[0] <= r.height_m[1]
                && r.slope_deg[0] <= r.slope_deg[1]
                && r.curvature[0] <= r.curvature[1]
                && [
                    r.height_soft_m,
                    r.slope_soft_deg,
                    r.curvature_soft,
                    r.weight,
                ]
                .iter()
                .all(|v| v.is_finite() && *v >= 0.0);
            if !ok {
                return Err(LookError::Invalid(format!(
                    "material layer {:?}: scale {} m, rule {:?}: scales and soft edges \
                     must be finite and positive, bands low ≤ high",
                    l.name, l.scale_m, r
                )));
            }
        }
        let ok = self.detail_near_m >= 0.0
            && self.detail_far_m > self.detail_near_m
            && (0.0..=1.0).contains(&self.blend_depth)
            && self.border_noise.is_finite()
            && (0.0..=90.0).contains(&self.triplanar_deg);
        if !ok {
            return Err(LookError::Invalid(format!(
                "materials: detail {}–{} m (near < far), blend depth {} (0–1), border noise \
                 {}, triplanar above {}° (0–90)",
                self.detail_near_m,
                self.detail_far_m,
                self.blend_depth,
                self.border_noise,
                self.triplanar_deg
            )));
        }
        Ok(())
    }

    /// The rule weights of every layer at a point (what the shader computes, for
    /// tests and tools): `height` m, `slope_deg`, `curvature`, `water` level (m) if
    /// any. Before noise and height blending.
    pub fn rule_weights(
        &self,
        height: f32,
        slope_deg: f32,
        curvature: f32,
        water: Option<f32>,
    ) -> Vec<f32> {
        self.layers
            .iter()
            .map(|l| {
                let r = &l.rule;
                let h = match (r.above_water, water) {
                    (true, Some(w)) => height - w,
                    (true, None) => return 0.0,
                    _ => height,
                };
                band(h, r.height_m, r.height_soft_m)
                    * band(slope_deg, r.slope_deg, r.slope_soft_deg)
                    * band(curvature, r.curvature, r.curvature_soft)
                    * r.weight
            })
            .collect()
    }
}

/// 1 inside `[lo, hi]`, ramping to 0 over `soft` outside (smoothstep).
pub fn band(v: f32, [lo, hi]: [f32; 2], soft: f32) -> f32 {
    let s = soft.max(1e-6);
    let ss = |t: f32| {
        let t = t.clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    };
    ss((v - (lo - s)) / s) * (1.0 - ss((v - hi) / s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_rules_read_metres_and_degrees() {
        let m = Materials::default();
        m.validate().unwrap();
        let names: Vec<_> = m.layers.iter().map(|l| l.name.as_str()).collect();
        let top = |h: f32, s: f32, w: Option<f32>| {
            let v = m.rule_weights(h, s, 0.0, w);
            let i = (0..v.len()).max_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap();
            names[i]
        };
        // A 60 m hill has no snow; 2 000 m has.
        assert_eq!(top(60.0, 5.0, None), "grass");
        assert_eq!(top(2000.0, 5.0, None), "snow");
        assert_eq!(top(300.0, 60.0, None), "rock");
        assert_eq!(top(300.0, 31.0, None), "dirt");
        assert_eq!(top(11.0, 3.0, Some(10.0)), "sand");
        assert_eq!(top(11.0, 3.0, None), "grass");
        let mut bad = m.clone();
        bad.layers[0].rule.slope_deg = [40.0, 10.0];
        assert!(bad.validate().is_err());
        bad.layers.clear();
        assert!(bad.validate().is_err());
    }
}
