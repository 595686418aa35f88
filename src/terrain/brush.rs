//! Terrain brushes: raise, lower, flatten and smooth, with a smooth radial falloff.

use crate::heightfield::SampleRect;
use glam::DVec2;

/// What a brush does to the heights under it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BrushKind {
    /// Add `strength · falloff` metres.
    Raise,
    /// Subtract `strength · falloff` metres.
    Lower,
    /// Move heights towards `target` (metres, relative to the terrain origin; `None`:
    /// the height under the brush centre) by the fraction `strength · falloff` (≤ 1).
    Flatten {
        /// Height to flatten to.
        target: Option<f32>,
    },
    /// Move heights towards the mean of their 3×3 neighbourhood by the fraction
    /// `strength · falloff` (≤ 1).
    Smooth,
}

/// One brush application. Falloff is `(1 − (d/r)²)²` for a sample at horizontal
/// distance `d < r` from the centre, 0 beyond.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Brush {
    /// Operation.
    pub kind: BrushKind,
    /// Centre in world X/Z, metres.
    pub center: DVec2,
    /// Radius in metres (> 0).
    pub radius: f32,
    /// Metres (raise/lower) or a fraction per application (flatten/smooth); 0..=10⁶.
    pub strength: f32,
}

/// Why a brush was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BrushError {
    /// Centre, radius, strength or target is NaN/infinite, or radius ≤ 0, or strength
    /// negative or above 10⁶.
    #[error("invalid brush: {0}")]
    Invalid(&'static str),
}

/// Heights are kept within ±this many metres so that repeated edits stay finite.
const HEIGHT_LIMIT: f32 = 1.0e9;

/// Where brush `b` lands on a grid of `w × d` samples `sp` metres apart from `origin`.
pub(crate) fn footprint_on(
    origin: glam::DVec3,
    sp: f32,
    (w, d): (u32, u32),
    b: &Brush,
) -> Result<Option<(SampleRect, f64, f64, f64)>, BrushError> {
    if !b.center.is_finite() {
        return Err(BrushError::Invalid("centre is not finite"));
    }
    if !(b.radius.is_finite() && b.radius > 0.0) {
        return Err(BrushError::Invalid("radius must be finite and > 0"));
    }
    if !(b.strength.is_finite() && (0.0..=1.0e6).contains(&b.strength)) {
        return Err(BrushError::Invalid("strength must be in 0..=1e6"));
    }
    if let BrushKind::Flatten { target: Some(t) } = b.kind {
        if !t.is_finite() {
            return Err(BrushError::Invalid("flatten target is not finite"));
        }
    }
    let sp = sp as f64;
    // Centre in sample units (f64: exact far from the world origin).
    let cx = (b.center.x - origin.x) / sp;
    let cz = (b.center.y - origin.z) / sp;
    let rs = b.radius as f64 / sp;
    let (w, d) = (w as f64, d as f64);
    let x0 = (cx - rs).ceil().max(0.0);
    let z0 = (cz - rs).ceil().max(0.0);
    let x1 = (cx + rs).floor().min(w - 1.0);
    let z1 = (cz + rs).floor().min(d - 1.0);
    if x0 > x1 || z0 > z1 {
        return Ok(None);
    }
    let rect = SampleRect {
        x0: x0 as u32,
        z0: z0 as u32,
        x1: x1 as u32,
        z1: z1 as u32,
    };
    Ok(Some((rect, cx, cz, rs)))
}

/// Where a brush lands and what it flattens to, in sample units of the whole grid.
pub(crate) struct Footprint {
    /// Samples it may change.
    pub rect: SampleRect,
    /// Centre, samples.
    pub cx: f64,
    /// Centre, samples.
    pub cz: f64,
    /// Radius, samples.
    pub rs: f64,
    /// Flatten target, metres (unused by the other kinds).
    pub target: f32,
}

/// The rectangle [`apply_window`] reads for `f` on a `dims` grid: the footprint grown
/// by one sample (smooth reads the neighbours), clamped.
pub(crate) fn read_rect(f: &Footprint, (w, d): (u32, u32)) -> SampleRect {
    SampleRect {
        x0: f.rect.x0.saturating_sub(1),
        z0: f.rect.z0.saturating_sub(1),
        x1: (f.rect.x1 + 1).min(w - 1),
        z1: (f.rect.z1 + 1).min(d - 1),
    }
}

/// Apply `b` landing at `f` to a window of a `dims` grid: `heights` holds rows of
/// `stride` samples, its sample 0 being grid sample `(ox, oz)`, and covers at least
/// [`read_rect`]. The same arithmetic as on the whole grid, so the result is equal.
pub(crate) fn apply_window(
    heights: &mut [f32],
    stride: usize,
    (ox, oz): (u32, u32),
    dims: (u32, u32),
    f: &Footprint,
    b: &Brush,
) {
    let (rect, cx, cz, rs, target) = (f.rect, f.cx, f.cz, f.rs, f.target);
    let at = |x: u32, z: u32| (z - oz) as usize * stride + (x - ox) as usize;
    // Smooth reads the pre-edit heights of the rectangle grown by one sample.
    let before: Option<(SampleRect, Vec<f32>)> = matches!(b.kind, BrushKind::Smooth).then(|| {
        let g = read_rect(f, dims);
        let mut v = Vec::with_capacity(g.sample_count() as usize);
        for z in g.z0..=g.z1 {
            v.extend_from_slice(&heights[at(g.x0, z)..=at(g.x1, z)]);
        }
        (g, v)
    });
    for z in rect.z0..=rect.z1 {
        for x in rect.x0..=rect.x1 {
            let dx = x as f64 - cx;
            let dz = z as f64 - cz;
            let t = (dx * dx + dz * dz) / (rs * rs);
            if t >= 1.0 {
                continue;
            }
            let fall = ((1.0 - t) * (1.0 - t)) as f32;
            let idx = at(x, z);
            let h = heights[idx];
            let nh = match b.kind {
                BrushKind::Raise => h + b.strength * fall,
                BrushKind::Lower => h - b.strength * fall,
                BrushKind::Flatten { .. } => h + (target - h) * (b.strength * fall).min(1.0),
                BrushKind::Smooth => {
                    let (g, v) = before.as_ref().expect("smooth keeps a copy");
                    let gw = (g.x1 - g.x0 + 1) as usize;
                    let (mut sum, mut n) = (0f32, 0f32);
                    for zz in z.saturating_sub(1).max(g.z0)..=(z + 1).min(g.z1) {
                        for xx in x.saturating_sub(1).max(g.x0)..=(x + 1).min(g.x1) {
                            sum += v[(zz - g.z0) as usize * gw + (xx - g.x0) as usize];
                            n += 1.0;
                        }
                    }
                    h + (sum / n - h) * (b.strength * fall).min(1.0)
                }
            };
            heights[idx] = nh.clamp(-HEIGHT_LIMIT, HEIGHT_LIMIT);
        }
    }
}
