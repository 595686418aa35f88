//! Box queries: the chunks and triangles that overlap an axis-aligned world box.

use super::paged::PickError;
use super::picker::{transformed_box, BoxHit, PickTarget, PickerError, TerrainPicker};
use crate::spatial::bvh::{outward_f32, walk_boxes};
use crate::spatial::triangle_box::triangle_overlaps_box;
use glam::DVec3;

impl TerrainPicker {
    fn check_box(min: DVec3, max: DVec3) -> Result<(), PickerError> {
        if min.is_finite() && max.is_finite() && min.cmple(max).all() {
            Ok(())
        } else {
            Err(PickerError::InvalidBox)
        }
    }

    /// TLAS primitives (chunk or instance indices) whose boxes overlap the world box.
    fn prims_in_box(&self, min: DVec3, max: DVec3) -> Vec<u32> {
        let (lo, hi) = outward_f32(min - self.terrain_origin, max - self.terrain_origin);
        let mut out = Vec::new();
        walk_boxes(&self.tlas, lo, hi, |first, count| {
            out.extend_from_slice(&self.tlas_order[first..first + count]);
        });
        out.sort_unstable();
        out
    }

    /// TLAS primitives in the world box with every chunk among them built (a paged
    /// picker builds the missing ones, none evicting another of the query's).
    fn prims_in_box_loaded(&mut self, min: DVec3, max: DVec3) -> Result<Vec<u32>, PickError> {
        let prims = self.prims_in_box(min, max);
        for &p in &prims {
            if (p as usize) < self.chunks.len() && self.chunks[p as usize].is_none() {
                self.load_chunk(p, &prims)?;
            }
        }
        self.touch(&prims);
        Ok(prims)
    }

    /// Every triangle (terrain or instance, as the ray casts see them) that overlaps the
    /// closed world box `[min, max]` (metres), by an exact f64 triangle–box test; in
    /// [`BoxHit`]'s order (terrain chunks by column then row, then instances in the
    /// order added; then triangle index).
    /// Errors for a non-finite box or `min > max`, and (a paged picker, which builds
    /// the chunks in the box) a tile that cannot be read.
    pub fn triangles_in_box(&mut self, min: DVec3, max: DVec3) -> Result<Vec<BoxHit>, PickError> {
        Self::check_box(min, max)?;
        let mut out = Vec::new();
        for p in self.prims_in_box_loaded(min, max)? {
            if let Some(Some(c)) = self.chunks.get(p as usize) {
                let target = PickTarget::Terrain {
                    chunk: self.chunk_coords(p),
                };
                c.blas
                    .for_each_in_box(min - c.origin, max - c.origin, |triangle, _| {
                        out.push(BoxHit { target, triangle })
                    });
            } else {
                let inst = &self.instances[p as usize - self.chunks.len()];
                let target = PickTarget::Instance(inst.id);
                // Cull with the local box around the query box's corners, then test
                // exactly in world space.
                let (lo, hi) = transformed_box(&inst.local_from_world, min, max, DVec3::ZERO);
                let (lo, hi) = outward_f32(lo, hi);
                inst.blas.for_each_candidate(lo, hi, |triangle, t| {
                    let w = t.map(|v| inst.world_from_local.transform_point3(v.as_dvec3()));
                    if triangle_overlaps_box(w, min, max) {
                        out.push(BoxHit { target, triangle });
                    }
                });
            }
        }
        out.sort_unstable();
        Ok(out)
    }

    /// Terrain chunks (column, row) whose triangles' bounds overlap the world box, row
    /// by row. Errors as [`TerrainPicker::triangles_in_box`].
    pub fn chunks_in_box(&mut self, min: DVec3, max: DVec3) -> Result<Vec<(u32, u32)>, PickError> {
        Self::check_box(min, max)?;
        Ok(self
            .prims_in_box_loaded(min, max)?
            .into_iter()
            .filter(|&p| (p as usize) < self.chunks.len())
            .filter(|&p| {
                // The TLAS boxes are padded; answer with the chunk's exact bounds.
                let Some(c) = &self.chunks[p as usize] else {
                    return false;
                };
                let (lo, hi) = c.blas.bounds().expect("chunks have triangles");
                let (lo, hi) = (c.origin + lo.as_dvec3(), c.origin + hi.as_dvec3());
                lo.cmple(max).all() && hi.cmpge(min).all()
            })
            .map(|p| self.chunk_coords(p))
            .collect())
    }
}
