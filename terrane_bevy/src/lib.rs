//! # terrane_bevy
//!
//! Terrane's terrain and Tiled maps inside a Bevy 0.19 app.
//!
//! - [`TerranePlugin`]: spawn an entity with a [`TerrainSource`] (a GeoTIFF in memory or
//!   streamed, a [`Heightfield`](terrane::heightfield::Heightfield), or a procedural
//!   terrain). Each frame the plugin reads the active 3D camera, runs Terrane's LOD
//!   selection ([`TerrainSettings::lod`]), keeps the pages the nodes read resident, and
//!   draws the selected nodes as instanced patches in a render pipeline of its own:
//!   heights in a page-atlas texture array found through a page table, morphed in the
//!   vertex shader (Terrane's own `terrain_vertex.wgsl`), shaded with Terrane's
//!   material layers and water (`materials.wgsl`, the module Terrane's renderer runs)
//!   and lit by Bevy's PBR functions (directional, point and spot lights, their
//!   shadows, `DistanceFog`), writing depth so Bevy meshes intersect it, and drawn into
//!   every light's shadow maps, so it casts shadows on itself and on Bevy's meshes.
//! - Picking: a `bevy_picking` backend ([`TerrainPickingPlugin`], in
//!   [`TerranePlugin`]): `Pointer<Click>` and hover events on the terrain carry
//!   Terrane's exact hit, ordered against Bevy's mesh picking by distance.
//! - [`TerrainQuery`]: heights, normals, ray casts and box queries for gameplay.
//! - Editing: [`TerrainEdit`] messages (brush strokes, undo, redo, save).
//! - [`TileMapPlugin`]: Tiled maps in Bevy's 2D, drawn from Terrane's draw list with
//!   chunks kept on the GPU, animated, with their objects and colliders as entities.
//!
//! Frames: the terrain entity's `GlobalTransform` places the terrain's local frame
//! (sample (0, 0) at the local origin, heights along +Y in metres) in the Bevy world;
//! use translation and rotation only (no scale: Terrane's units are metres).
#![warn(missing_docs)]

mod convert;
pub mod edit;
mod frame;
pub mod picking;
pub mod query;
mod render;
pub mod source;
pub mod tiles;
mod tiles_render;

pub use edit::{TerrainEdit, TerrainEdited};
pub use frame::TerrainFrameStats;
pub use picking::{TerrainHit, TerrainPickingPlugin};
pub use query::TerrainQuery;
pub use source::{TerrainCamera, TerrainLoadError, TerrainSettings, TerrainSource, TerrainState};
pub use terrane;
pub use tiles::{
    TileCollider, TileFrameStats, TileMapLoadError, TileMapPlugin, TileMapSettings, TileMapSource,
    TileMapState, TileObject, TileSprite,
};

use bevy::prelude::*;

/// Terrane's terrain in a Bevy app: loading [`TerrainSource`]s, the per-frame LOD and
/// page work, the render pipeline, the picking backend and the edit messages. Add it
/// after `DefaultPlugins`.
#[derive(Default)]
pub struct TerranePlugin;

/// The plugin's system sets, in `PostUpdate` after transforms propagate.
#[derive(SystemSet, Debug, Clone, PartialEq, Eq, Hash)]
pub enum TerraneSystems {
    /// Open new sources.
    Load,
    /// Apply [`TerrainEdit`] messages.
    Edit,
    /// Selection, pages and instances for the frame.
    Frame,
}

impl Plugin for TerranePlugin {
    fn build(&self, app: &mut App) {
        app.add_message::<TerrainEdit>()
            .add_message::<TerrainEdited>()
            .configure_sets(
                PostUpdate,
                (
                    TerraneSystems::Load,
                    TerraneSystems::Edit,
                    TerraneSystems::Frame,
                )
                    .chain()
                    .after(bevy::transform::TransformSystems::Propagate)
                    .after(bevy::camera::CameraUpdateSystems),
            )
            .add_systems(
                PostUpdate,
                (
                    source::load_sources.in_set(TerraneSystems::Load),
                    edit::apply_edits.in_set(TerraneSystems::Edit),
                    frame::terrain_frames.in_set(TerraneSystems::Frame),
                ),
            )
            .add_plugins((render::TerrainRenderPlugin, TerrainPickingPlugin));
    }
}
