//! [`TerrainQuery`]: what a character controller or an AI asks of the terrain (heights,
//! normals, ray casts, box queries), answered by Terrane's picker on the exact drawn
//! surface at full resolution, in Bevy's world coordinates.

use crate::convert::{vec3_from_t, vec3_to_t};
use crate::source::{TerrainCore, TerrainState};
use bevy::ecs::system::SystemParam;
use bevy::math::Ray3d;
use bevy::prelude::*;
use terrane::picking::{BoxHit, PickHit, WorldRay};

/// A hit on a terrain, in Bevy's world coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TerrainHit {
    /// The terrain entity.
    pub entity: Entity,
    /// World position of the hit.
    pub position: Vec3,
    /// Unit world normal of the hit triangle (up side of the terrain).
    pub normal: Vec3,
    /// Distance along the ray (world units; the ray's direction is unit length).
    pub distance: f32,
    /// Terrane's hit (Terrane world coordinates: f64 positions, chunk and triangle).
    pub terrane: PickHit,
}

/// Cast `ray` (Bevy world, unit direction) at the terrain of `state` placed at `gt`,
/// no farther than `max` (world units).
pub(crate) fn cast(
    entity: Entity,
    core: &mut TerrainCore,
    gt: &GlobalTransform,
    ray: Ray3d,
    max: f32,
) -> Option<TerrainHit> {
    let to_local = gt.affine().inverse();
    let o = to_local.transform_point3(ray.origin);
    let d = to_local.transform_vector3(*ray.direction);
    let len = d.length();
    if !(len.is_finite() && len > 0.0 && o.is_finite()) {
        return None;
    }
    let origin = core.terrain.origin();
    let wr = WorldRay {
        origin: origin + vec3_to_t(o).as_dvec3(),
        dir: vec3_to_t(d / len),
        // No scale in the terrain's transform: local metres are world units.
        t_max: max,
    };
    let hit = core.picker.closest_hit(&wr).ok()??;
    let local = vec3_from_t((hit.position - origin).as_vec3());
    let position = gt.transform_point(local);
    let normal = gt
        .affine()
        .transform_vector3(vec3_from_t(hit.normal))
        .normalize_or_zero();
    Some(TerrainHit {
        entity,
        position,
        normal,
        distance: position.distance(ray.origin),
        terrane: hit,
    })
}

/// Gameplay queries against every opened terrain. Coordinates are Bevy world
/// coordinates; "up" is each terrain's local +Y.
#[derive(SystemParam)]
pub struct TerrainQuery<'w, 's> {
    terrains: Query<'w, 's, (Entity, &'static TerrainState, &'static GlobalTransform)>,
}

impl TerrainQuery<'_, '_> {
    /// The closest terrain hit along `ray` within `max` world units (`f32::INFINITY`:
    /// no limit); `None` for a miss or a degenerate ray.
    pub fn ray_cast(&self, ray: Ray3d, max: f32) -> Option<TerrainHit> {
        let mut best: Option<TerrainHit> = None;
        for (e, state, gt) in &self.terrains {
            let mut core = state.lock();
            if let Some(h) = cast(e, &mut core, gt, ray, max) {
                if best.is_none_or(|b| h.distance < b.distance) {
                    best = Some(h);
                }
            }
        }
        best
    }

    /// The surface under (or over) world point `(x, z)`: the hit of a vertical ray
    /// from above the terrain's highest point. `None` off every terrain.
    pub fn surface_at(&self, x: f32, z: f32) -> Option<TerrainHit> {
        let mut best: Option<TerrainHit> = None;
        for (e, state, gt) in &self.terrains {
            let mut core = state.lock();
            let [_, hi] = core.terrain.tree().min_max(core.terrain.tree().root());
            let up = gt.affine().transform_vector3(Vec3::Y).normalize_or(Vec3::Y);
            // A point on the terrain's top plane above (x, z) along its up axis.
            let local = gt.affine().inverse().transform_point3(Vec3::new(x, 0.0, z));
            let top = gt.transform_point(Vec3::new(local.x, hi + 1.0, local.z));
            let Ok(dir) = Dir3::new(-up) else { continue };
            if let Some(h) = cast(e, &mut core, gt, Ray3d::new(top, dir), f32::INFINITY) {
                if best.is_none_or(|b| h.position.y > b.position.y) {
                    best = Some(h);
                }
            }
        }
        best
    }

    /// The terrain's height (world Y) at world `(x, z)`: the drawn surface at full
    /// resolution (the triangles through the samples), `None` off every terrain.
    pub fn height_at(&self, x: f32, z: f32) -> Option<f32> {
        self.surface_at(x, z).map(|h| h.position.y)
    }

    /// The unit surface normal at world `(x, z)` (the triangle's), `None` off every
    /// terrain.
    pub fn normal_at(&self, x: f32, z: f32) -> Option<Vec3> {
        self.surface_at(x, z).map(|h| h.normal)
    }

    /// Every terrain triangle that overlaps the world box `[min, max]` (exact
    /// triangle–box test), per terrain entity. The box is taken in each terrain's local
    /// frame (exact for terrains placed by translation).
    pub fn triangles_in_box(&self, min: Vec3, max: Vec3) -> Vec<(Entity, BoxHit)> {
        let mut out = Vec::new();
        for (e, state, gt) in &self.terrains {
            let mut core = state.lock();
            let inv = gt.affine().inverse();
            let (a, b) = (inv.transform_point3(min), inv.transform_point3(max));
            let origin = core.terrain.origin();
            let lo = origin + vec3_to_t(a.min(b)).as_dvec3();
            let hi = origin + vec3_to_t(a.max(b)).as_dvec3();
            if let Ok(hits) = core.picker.triangles_in_box(lo, hi) {
                out.extend(hits.into_iter().map(|h| (e, h)));
            }
        }
        out
    }
}
