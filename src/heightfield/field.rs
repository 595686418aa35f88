use super::HeightfieldError;

/// Default limit on samples a loader accepts: 1 Gi (2³⁰) samples, 4 GiB of f32.
pub const DEFAULT_MAX_SAMPLES: u64 = 1 << 30;
use crate::stream::GeoRef;
use glam::{DVec3, Vec3};
use std::sync::Arc;

/// An inclusive rectangle of sample indices: columns `x0..=x1`, rows `z0..=z1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SampleRect {
    /// First column.
    pub x0: u32,
    /// First row.
    pub z0: u32,
    /// Last column (inclusive).
    pub x1: u32,
    /// Last row (inclusive).
    pub z1: u32,
}

impl SampleRect {
    /// Number of samples in the rectangle.
    pub fn sample_count(&self) -> u64 {
        (self.x1 - self.x0 + 1) as u64 * (self.z1 - self.z0 + 1) as u64
    }

    /// The smallest rectangle containing both.
    pub fn union(&self, o: &SampleRect) -> SampleRect {
        SampleRect {
            x0: self.x0.min(o.x0),
            z0: self.z0.min(o.z0),
            x1: self.x1.max(o.x1),
            z1: self.z1.max(o.z1),
        }
    }
}

/// A regular grid of heights.
///
/// * `width` samples along X (columns), `depth` along Z (rows); both ≥ 2, any value
///   (non-square and non-2ⁿ+1 sizes are fine).
/// * Row-major storage: sample `(x, z)` is at index `z * width + x`; row 0 is at the
///   smallest Z.
/// * Sample `(x, z)` is at terrain-local `(x·spacing, h, z·spacing)` metres; world
///   positions add `origin` (f64, so terrains far from the world origin stay exact).
/// * Heights are f32 metres relative to `origin.y`, always finite.
///
/// Cells (the squares between four samples) are triangulated along the diagonal from
/// `(x, z)` to `(x+1, z+1)`; the quadtree's geometric error and the picker use that
/// triangulation, the renderer draws it.
#[derive(Clone, Debug, PartialEq)]
pub struct Heightfield {
    width: u32,
    depth: u32,
    spacing: f32,
    origin: DVec3,
    heights: Vec<f32>,
    /// Where the samples sit in a map, when they came from (or go to) a GeoTIFF.
    geo: Option<Arc<GeoRef>>,
}

impl Heightfield {
    /// A heightfield from row-major heights (metres relative to `origin.y`).
    ///
    /// Errors: a size below 2, a `heights` length other than `width * depth`, a spacing
    /// that is not finite and positive, a non-finite origin or height.
    pub fn new(
        width: u32,
        depth: u32,
        spacing: f32,
        origin: DVec3,
        heights: Vec<f32>,
    ) -> Result<Self, HeightfieldError> {
        check_size(width as u64, depth as u64, u64::MAX)?;
        check_spacing(spacing)?;
        if !origin.is_finite() {
            return Err(HeightfieldError::InvalidParameter(format!(
                "origin {origin} is not finite"
            )));
        }
        let expected = width as u64 * depth as u64;
        if heights.len() as u64 != expected {
            return Err(HeightfieldError::SizeMismatch {
                expected: expected * 4,
                actual: heights.len() as u64 * 4,
            });
        }
        if let Some(index) = heights.iter().position(|h| !h.is_finite()) {
            return Err(HeightfieldError::NonFinite {
                index,
                x: (index % width as usize) as u32,
                z: (index / width as usize) as u32,
            });
        }
        Ok(Self {
            width,
            depth,
            spacing,
            origin,
            heights,
            geo: None,
        })
    }

    /// A flat heightfield at `height` metres, spacing 1 m, origin zero. At most
    /// [`super::DEFAULT_MAX_SAMPLES`] samples.
    pub fn flat(width: u32, depth: u32, height: f32) -> Result<Self, HeightfieldError> {
        check_size(width as u64, depth as u64, super::DEFAULT_MAX_SAMPLES)?;
        Self::new(
            width,
            depth,
            1.0,
            DVec3::ZERO,
            vec![height; width as usize * depth as usize],
        )
    }

    /// Samples along X.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Samples along Z.
    pub fn depth(&self) -> u32 {
        self.depth
    }
    /// Distance between neighbouring samples, metres (same along X and Z).
    pub fn spacing(&self) -> f32 {
        self.spacing
    }
    /// World position of sample (0, 0) at height 0.
    pub fn origin(&self) -> DVec3 {
        self.origin
    }
    /// Where the samples sit in a map (CRS, map origin, pixel size), if known: a
    /// GeoTIFF's georeferencing, which [`Heightfield::save`] to `.tif` writes back.
    pub fn geo(&self) -> Option<&Arc<GeoRef>> {
        self.geo.as_ref()
    }

    /// Set (or clear) the georeferencing. Its pixel size should be this grid's: a
    /// resampled or cropped heightfield needs a georeferencing of its own.
    pub fn set_geo(&mut self, geo: Option<Arc<GeoRef>>) {
        self.geo = geo;
    }

    /// Move the heightfield in the world: the world position of sample (0, 0) at
    /// height 0.
    pub fn set_origin(&mut self, origin: DVec3) -> Result<(), HeightfieldError> {
        if !origin.is_finite() {
            return Err(HeightfieldError::InvalidParameter(
                "origin is not finite".into(),
            ));
        }
        self.origin = origin;
        Ok(())
    }
    /// Terrain-local extent in metres: `((width-1)·spacing, (depth-1)·spacing)`.
    pub fn extent(&self) -> (f32, f32) {
        (
            (self.width - 1) as f32 * self.spacing,
            (self.depth - 1) as f32 * self.spacing,
        )
    }
    /// All heights, row-major.
    pub fn heights(&self) -> &[f32] {
        &self.heights
    }
    /// Memory used by the samples, bytes.
    pub fn memory_bytes(&self) -> usize {
        self.heights.len() * std::mem::size_of::<f32>()
    }
    /// Height of sample `(x, z)` in metres (relative to `origin.y`). Panics when out of
    /// range, like slice indexing; use [`Heightfield::try_get`] for a checked read.
    #[inline]
    pub fn get(&self, x: u32, z: u32) -> f32 {
        self.heights[z as usize * self.width as usize + x as usize]
    }
    /// Height of sample `(x, z)`, or `None` outside the grid.
    pub fn try_get(&self, x: u32, z: u32) -> Option<f32> {
        (x < self.width && z < self.depth).then(|| self.get(x, z))
    }
    /// One row of samples (row `z`, all columns).
    #[inline]
    pub fn row(&self, z: u32) -> &[f32] {
        let w = self.width as usize;
        &self.heights[z as usize * w..(z as usize + 1) * w]
    }
    /// Mutable heights of the samples (crate-internal: edits must update the quadtree).
    pub(crate) fn heights_mut(&mut self) -> &mut [f32] {
        &mut self.heights
    }
    /// The whole grid as a rectangle.
    pub fn full_rect(&self) -> SampleRect {
        SampleRect {
            x0: 0,
            z0: 0,
            x1: self.width - 1,
            z1: self.depth - 1,
        }
    }
    /// Smallest and largest height, metres.
    pub fn height_range(&self) -> (f32, f32) {
        self.heights
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &h| {
                (lo.min(h), hi.max(h))
            })
    }

    /// Bilinear height at terrain-local `(x, z)` metres. Positions outside the grid are
    /// clamped to its edge. Non-finite input returns NaN.
    pub fn height_bilinear(&self, x: f32, z: f32) -> f32 {
        let (i, j, fx, fz) = self.locate(x, z);
        if !fx.is_finite() || !fz.is_finite() {
            return f32::NAN;
        }
        let h00 = self.get(i, j);
        let h10 = self.get(i + 1, j);
        let h01 = self.get(i, j + 1);
        let h11 = self.get(i + 1, j + 1);
        let a = h00 + (h10 - h00) * fx;
        let b = h01 + (h11 - h01) * fx;
        a + (b - a) * fz
    }

    /// Height of the triangulated surface (the mesh the renderer draws, diagonal from
    /// `(x, z)` to `(x+1, z+1)`) at terrain-local `(x, z)` metres, clamped to the grid.
    pub fn height_triangulated(&self, x: f32, z: f32) -> f32 {
        let (i, j, fx, fz) = self.locate(x, z);
        if !fx.is_finite() || !fz.is_finite() {
            return f32::NAN;
        }
        let h00 = self.get(i, j);
        let h11 = self.get(i + 1, j + 1);
        if fx >= fz {
            let h10 = self.get(i + 1, j);
            h00 + (h10 - h00) * fx + (h11 - h10) * fz
        } else {
            let h01 = self.get(i, j + 1);
            h00 + (h01 - h00) * fz + (h11 - h01) * fx
        }
    }

    /// Unit surface normal of the bilinear surface at terrain-local `(x, z)` metres
    /// (clamped to the grid). Points up (+Y) for a flat field.
    pub fn normal_bilinear(&self, x: f32, z: f32) -> Vec3 {
        let (i, j, fx, fz) = self.locate(x, z);
        if !fx.is_finite() || !fz.is_finite() {
            return Vec3::Y;
        }
        let h00 = self.get(i, j);
        let h10 = self.get(i + 1, j);
        let h01 = self.get(i, j + 1);
        let h11 = self.get(i + 1, j + 1);
        // Partial derivatives of the bilinear patch, per metre.
        let dhdx = ((h10 - h00) * (1.0 - fz) + (h11 - h01) * fz) / self.spacing;
        let dhdz = ((h01 - h00) * (1.0 - fx) + (h11 - h10) * fx) / self.spacing;
        Vec3::new(-dhdx, 1.0, -dhdz).normalize()
    }

    /// World-space bilinear height at world `(x, z)` (f64 metres); the result is a world Y.
    pub fn height_at_world(&self, x: f64, z: f64) -> f64 {
        let lx = (x - self.origin.x) as f32;
        let lz = (z - self.origin.z) as f32;
        self.origin.y + self.height_bilinear(lx, lz) as f64
    }

    /// Cell index and fractions for a local position, clamped to the grid.
    fn locate(&self, x: f32, z: f32) -> (u32, u32, f32, f32) {
        let gx = (x / self.spacing).clamp(0.0, (self.width - 1) as f32);
        let gz = (z / self.spacing).clamp(0.0, (self.depth - 1) as f32);
        if gx.is_nan() || gz.is_nan() {
            return (0, 0, f32::NAN, f32::NAN);
        }
        let i = (gx.floor() as u32).min(self.width - 2);
        let j = (gz.floor() as u32).min(self.depth - 2);
        (i, j, gx - i as f32, gz - j as f32)
    }
}

pub(crate) fn check_size(width: u64, depth: u64, limit: u64) -> Result<u64, HeightfieldError> {
    if width < 2 || depth < 2 {
        return Err(HeightfieldError::TooSmall { width, depth });
    }
    let samples = width.saturating_mul(depth);
    if samples > limit || width > u32::MAX as u64 || depth > u32::MAX as u64 {
        return Err(HeightfieldError::TooLarge {
            width,
            depth,
            samples,
            limit,
        });
    }
    Ok(samples)
}

pub(crate) fn check_spacing(spacing: f32) -> Result<(), HeightfieldError> {
    if !(spacing.is_finite() && spacing > 0.0) {
        return Err(HeightfieldError::InvalidParameter(format!(
            "spacing {spacing} must be finite and > 0"
        )));
    }
    Ok(())
}
