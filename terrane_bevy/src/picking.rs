//! The `bevy_picking` backend: every pointer ray is cast at every terrain with
//! Terrane's picker, and the hits go to Bevy's picking as `PointerHits` (depth = the
//! distance along the ray, as Bevy's mesh picking reports it), so `Pointer<Click>`,
//! `Pointer<Over>` and the rest reach the terrain entity ordered against meshes by
//! distance. Read the exact hit from the event's `HitData` (position and normal in
//! world space) or again through [`TerrainQuery::ray_cast`](crate::TerrainQuery).

use crate::query::cast;
pub use crate::query::TerrainHit;
use crate::source::TerrainState;
use bevy::picking::backend::ray::RayMap;
use bevy::picking::backend::{HitData, PointerHits};
use bevy::picking::{Pickable, PickingSystems};
use bevy::prelude::*;

/// Adds the terrain picking backend (part of [`TerranePlugin`](crate::TerranePlugin)).
pub struct TerrainPickingPlugin;

impl Plugin for TerrainPickingPlugin {
    fn build(&self, app: &mut App) {
        // (Registered by Bevy's picking plugins too; here for apps without them.)
        app.add_message::<PointerHits>()
            .add_systems(PreUpdate, terrain_hits.in_set(PickingSystems::Backend));
    }
}

fn terrain_hits(
    // Absent without Bevy's picking plugins (then there are no pointers).
    rays: Option<Res<RayMap>>,
    cameras: Query<&Camera>,
    terrains: Query<(Entity, &TerrainState, &GlobalTransform, Option<&Pickable>)>,
    mut out: MessageWriter<PointerHits>,
) {
    let Some(rays) = rays else { return };
    for (&id, &ray) in rays.iter() {
        let Ok(camera) = cameras.get(id.camera) else {
            continue;
        };
        let mut picks = Vec::new();
        for (e, state, gt, pickable) in &terrains {
            if pickable.is_some_and(|p| !p.is_hoverable) {
                continue;
            }
            let mut core = state.lock();
            if let Some(h) = cast(e, &mut core, gt, ray, f32::INFINITY) {
                picks.push((
                    e,
                    HitData::new(id.camera, h.distance, Some(h.position), Some(h.normal)),
                ));
            }
        }
        if !picks.is_empty() {
            out.write(PointerHits::new(id.pointer, picks, camera.order as f32));
        }
    }
}
