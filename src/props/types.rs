//! What a prop type is, its rules, its instances, and the errors of the props layer.

use glam::Vec3;

/// The procedural mesh a prop type is drawn with (generated, no art files), which also
/// fixes its bounds at scale 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
pub enum PropShape {
    /// A conifer: trunk and stacked cones, 8 m tall, 2.5 m crown radius.
    Tree,
    /// A boulder: a squashed, jittered icosphere, 1.2 m radius, sunk 0.3 m.
    Rock,
    /// A bush: a few blobs, 1.3 m tall, 1 m radius.
    Bush,
    /// A grazing animal (the [`Herd`](super::Herd)'s): body, head and legs, 1.4 m tall,
    /// 0.6 m half length, facing +X.
    Animal,
}

impl PropShape {
    /// Bounds at scale 1 around the instance's position (its foot on the ground) with
    /// any rotation about +Y: `(lowest y, highest y, radius in x/z)`, metres.
    pub fn extent(self) -> (f32, f32, f32) {
        match self {
            PropShape::Tree => (0.0, 8.0, 2.5),
            PropShape::Rock => (-0.3, 0.9, 1.2),
            PropShape::Bush => (-0.1, 1.3, 1.0),
            PropShape::Animal => (0.0, 1.4, 0.6),
        }
    }
}

/// One prop type and its placement rules. Units: metres, degrees, instances per
/// hectare (10⁴ m²).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PropType {
    /// Name for the panel and reports.
    pub name: String,
    /// The mesh and bounds.
    pub shape: PropShape,
    /// Target instances per hectare where the rules allow it (≥ 0). With a spacing
    /// `r` at most `10⁴ / (π r²)` is reachable; more is an error.
    pub density: f32,
    /// Smallest distance between two instances of this type (≥ 0), metres. Types do
    /// not space against each other.
    pub spacing: f32,
    /// World heights allowed, `[low, high]` metres.
    pub height: [f32; 2],
    /// Ground slopes allowed, `[low, high]` degrees (0 flat, 90 vertical).
    pub slope: [f32; 2],
    /// Uniform scale drawn from `[low, high]` (> 0).
    pub scale: [f32; 2],
    /// Where each level of detail ends, by distance from the eye to the instance's box
    /// centre, ascending: full mesh, simplified mesh, camera-facing billboard. Beyond
    /// the last, the instance is not drawn.
    pub lod: [f32; 3],
}

impl PropType {
    /// The squared LOD band ends (what the octree's culling takes).
    pub fn lod_bands_sq(&self) -> [f32; 3] {
        self.lod.map(|d| d * d)
    }

    /// The box of an instance at terrain-local `pos` with `scale`.
    pub fn bounds(&self, pos: Vec3, scale: f32) -> crate::math::Aabb3 {
        let (lo, hi, r) = self.shape.extent();
        crate::math::Aabb3 {
            min: pos + Vec3::new(-r, lo, -r) * scale,
            max: pos + Vec3::new(r, hi, r) * scale,
        }
    }

    /// Check the rules' numbers.
    pub fn validate(&self) -> Result<(), PropError> {
        let bad = |what: &str| PropError::Params(format!("prop type '{}': {what}", self.name));
        let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
        if !(self.density.is_finite() && self.density >= 0.0) {
            return Err(bad("density must be finite and ≥ 0 per hectare"));
        }
        if !(self.spacing.is_finite() && self.spacing >= 0.0) {
            return Err(bad("spacing must be finite and ≥ 0 m"));
        }
        let d = self.density as f64 / 1e4;
        let r = self.spacing as f64;
        if d * std::f64::consts::PI * r * r >= 0.99 {
            return Err(bad(&format!(
                "density {} per hectare is more than a spacing of {} m allows (at most {:.0})",
                self.density,
                self.spacing,
                0.99e4 / (std::f64::consts::PI * r * r)
            )));
        }
        // Heights may be open-ended (±∞); NaN is not.
        if self.height.iter().any(|h| h.is_nan()) || self.height[0] > self.height[1] {
            return Err(bad("height range must be [low, high] with low ≤ high"));
        }
        if !finite(&self.slope) || self.slope[0] > self.slope[1] {
            return Err(bad("slope range must be finite degrees, low ≤ high"));
        }
        if !finite(&self.scale) || self.scale[0] <= 0.0 || self.scale[0] > self.scale[1] {
            return Err(bad("scale range must be finite, > 0, low ≤ high"));
        }
        if !finite(&self.lod)
            || self.lod[0] <= 0.0
            || self.lod[0] > self.lod[1]
            || self.lod[1] > self.lod[2]
        {
            return Err(bad("LOD distances must be finite, > 0 and ascending"));
        }
        Ok(())
    }
}

/// The props of a terrain: the types and the seed. Everything else follows from these
/// and the ground, so nothing is stored.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PropParams {
    /// Seed of every random choice.
    pub seed: u64,
    /// The types (at most 65 535).
    pub types: Vec<PropType>,
    /// Chunks are generated within this distance of the eye in x/z (metres, default
    /// the largest LOD end) and dropped beyond 1.25 times it.
    pub radius: Option<f32>,
    /// Most chunks generated per [`PropField::update`](super::PropField::update)
    /// (default 8): the per-frame budget.
    pub chunks_per_frame: usize,
}

impl Default for PropParams {
    /// Conifers on gentle slopes, rocks on steep ones, bushes in between.
    fn default() -> Self {
        Self {
            seed: 1,
            types: vec![
                PropType {
                    name: "conifer".into(),
                    shape: PropShape::Tree,
                    density: 120.0,
                    spacing: 4.0,
                    height: [f32::NEG_INFINITY, f32::INFINITY],
                    slope: [0.0, 32.0],
                    scale: [0.7, 1.4],
                    lod: [120.0, 400.0, 1500.0],
                },
                PropType {
                    name: "rock".into(),
                    shape: PropShape::Rock,
                    density: 40.0,
                    spacing: 3.0,
                    height: [f32::NEG_INFINITY, f32::INFINITY],
                    slope: [18.0, 70.0],
                    scale: [0.5, 2.0],
                    lod: [80.0, 250.0, 700.0],
                },
                PropType {
                    name: "bush".into(),
                    shape: PropShape::Bush,
                    density: 250.0,
                    spacing: 2.0,
                    height: [f32::NEG_INFINITY, f32::INFINITY],
                    slope: [0.0, 40.0],
                    scale: [0.6, 1.3],
                    lod: [60.0, 180.0, 450.0],
                },
            ],
            radius: None,
            chunks_per_frame: 8,
        }
    }
}

impl PropParams {
    /// Check every type.
    pub fn validate(&self) -> Result<(), PropError> {
        if self.types.len() > u16::MAX as usize {
            return Err(PropError::Params(format!(
                "{} prop types: at most 65 535",
                self.types.len()
            )));
        }
        for t in &self.types {
            t.validate()?;
        }
        if let Some(r) = self.radius {
            if !(r.is_finite() && r > 0.0) {
                return Err(PropError::Params(format!(
                    "prop radius {r} m: must be finite and > 0"
                )));
            }
        }
        if self.chunks_per_frame == 0 {
            return Err(PropError::Params(
                "chunks_per_frame must be at least 1".into(),
            ));
        }
        Ok(())
    }

    /// The same rules with every density × `f` and every spacing ÷ √f: about `f` times
    /// the props, with the same blue-noise fill (λπr² is unchanged).
    pub fn scaled(&self, f: f32) -> PropParams {
        let mut p = self.clone();
        for t in &mut p.types {
            t.density *= f;
            t.spacing /= f.sqrt();
        }
        p
    }

    /// The generation radius (metres).
    pub fn generation_radius(&self) -> f32 {
        self.radius
            .unwrap_or_else(|| self.types.iter().map(|t| t.lod[2]).fold(0.0, f32::max))
    }
}

/// One placed prop: plain data, 20 bytes.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PropInstance {
    /// Index of its type in [`PropParams::types`].
    pub kind: u16,
    /// Position of its foot relative to its chunk's origin (the chunk's corner at the
    /// terrain's origin height), metres.
    pub pos: [f32; 3],
    /// Rotation about +Y, radians in `[0, 2π)`.
    pub yaw: f32,
    /// Uniform scale.
    pub scale: f32,
}

/// Why the props layer refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PropError {
    /// A rule or parameter out of range.
    #[error("{0}")]
    Params(String),
    /// A chunk would hold more instances than a chunk holds (2²⁴ per type).
    #[error(
        "chunk ({tx}, {tz}), type '{name}': {count} instances, more than 2²⁴: lower its density"
    )]
    TooMany {
        /// Chunk column.
        tx: u32,
        /// Chunk row.
        tz: u32,
        /// The type.
        name: String,
        /// Instances it would hold.
        count: usize,
    },
}
