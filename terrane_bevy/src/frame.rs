//! The main-world half of drawing: each frame, per terrain, Terrane's LOD selection
//! for the camera, the pages the drawn nodes read placed in the page atlas (new ones
//! queued for upload), and the instance records; the render world copies them.

use crate::convert::{quat_to_t, vec3_to_t};
use crate::source::{TerrainCamera, TerrainSettings, TerrainState};
use bevy::camera::Projection;
use bevy::prelude::*;
use bytemuck::Zeroable;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;
use terrane::look::{MaterialTextures, MaterialsUniform};
use terrane::stream::PageAtlas;
use terrane::terrain::draw::{
    drawn_instances, level_records, place_pages, AtlasLayout, DrawGlobals, PatchInstance,
    PatchParams, MAX_DRAW_LEVELS,
};

/// What the plugin did for a terrain in the last frame (a component on the terrain
/// entity; `Copy`, for a HUD or a benchmark).
#[derive(Component, Clone, Copy, Debug, Default, PartialEq)]
pub struct TerrainFrameStats {
    /// Nodes the LOD selection chose.
    pub selected: u32,
    /// Nodes drawn (after streaming fallback, less those whose pages had no slot).
    pub drawn: u32,
    /// Drawn nodes standing in, at a coarser level, for selected nodes whose pages
    /// were not loaded yet (streaming).
    pub fallback_nodes: u32,
    /// Instances (node quadrants) drawn.
    pub instances: u32,
    /// Pages the drawn nodes read.
    pub pages: u32,
    /// Pages queued for upload to the GPU this frame.
    pub page_uploads: u32,
    /// Pages with no atlas slot or no data (their nodes are not drawn).
    pub pages_missing: u32,
    /// Drawn nodes left out because a page they read had no slot.
    pub nodes_skipped: u32,
    /// Bytes queued for the GPU this frame (pages, table, instances, uniforms).
    pub upload_bytes: u64,
    /// LOD selection time, microseconds.
    pub select_us: f64,
    /// The whole per-terrain frame on the CPU (selection, residency, page placement,
    /// instances), microseconds.
    pub frame_us: f64,
}

/// One frame of one terrain, for the render world (extracted every frame).
#[derive(Component, Clone)]
pub(crate) struct TerrainDrawFrame {
    /// Counts frames, so the render world applies each frame's uploads once.
    pub frame: u64,
    /// The frame whose GPU state this one's uploads complete (0: from an empty atlas).
    /// A render world that did not apply exactly that frame sets `resync` instead.
    pub base: u64,
    /// Asks the main world to start from an empty atlas (see `TerrainCore::resync`).
    pub resync: Arc<AtomicBool>,
    pub layout: AtlasLayout,
    pub levels: [[u32; 4]; MAX_DRAW_LEVELS],
    pub table_len: usize,
    pub leaf_size: u32,
    pub instances: Arc<[PatchInstance]>,
    pub skirts: bool,
    /// (slot, samples) of pages new in their slots this frame.
    pub uploads: Arc<[(u32, Arc<[f32]>)]>,
    /// The whole packed page table, when it changed.
    pub table: Option<Arc<[u32]>>,
    pub globals: DrawGlobals,
    pub world_from_local: Mat4,
    /// x: perceptual roughness; y: reflectance; z: 1 with material layers; w: 1 to
    /// draw the albedo unlit.
    pub shading: [f32; 4],
    /// x: water level (m); y: clarity (m); z: ripple strength; w: 1 with water.
    pub water: [f32; 4],
    /// The material layers' textures (with their generation), if any.
    pub materials: Option<(u64, Arc<MaterialTextures>)>,
    /// This frame's material rules.
    pub rules: MaterialsUniform,
}

/// The camera the terrain is selected for: one marked [`TerrainCamera`], else the
/// active 3D camera of the highest order.
pub(crate) fn pick_camera<'a>(
    cams: impl Iterator<Item = (&'a Camera, &'a GlobalTransform, &'a Projection, bool)>,
) -> Option<(&'a Camera, &'a GlobalTransform, &'a Projection)> {
    let mut best: Option<(bool, isize, (&Camera, &GlobalTransform, &Projection))> = None;
    for (c, g, p, marked) in cams {
        if !c.is_active {
            continue;
        }
        let key = (marked, c.order);
        if best.is_none_or(|b| key > (b.0, b.1)) {
            best = Some((marked, c.order, (c, g, p)));
        }
    }
    best.map(|b| b.2)
}

/// Terrane's camera for Bevy's `cam` (at `cam_gt`) over a terrain whose local frame
/// is `terrain_gt` and whose Terrane origin is `origin`. `None` for a camera that is
/// not perspective or whose numbers are not valid.
pub(crate) fn terrane_camera(
    cam: &Camera,
    cam_gt: &GlobalTransform,
    proj: &Projection,
    terrain_gt: &GlobalTransform,
    origin: glam::DVec3,
) -> Option<terrane::Camera> {
    let Projection::Perspective(p) = proj else {
        return None;
    };
    let to_local = terrain_gt.affine().inverse();
    let pos = to_local.transform_point3(cam_gt.translation());
    let (_, trot, _) = terrain_gt.to_scale_rotation_translation();
    let rot = trot.inverse() * cam_gt.rotation();
    let viewport = cam
        .physical_viewport_size()
        .unwrap_or(UVec2::new(1280, 720))
        .max(UVec2::ONE);
    let c = terrane::Camera {
        position: origin + vec3_to_t(pos).as_dvec3(),
        orientation: quat_to_t(rot).normalize(),
        fov_y: p.fov,
        viewport: glam::UVec2::new(viewport.x, viewport.y),
        near: p.near,
        far: p.far,
    };
    c.validate().ok().map(|_| c)
}

/// Each terrain's frame: selection, residency, page placement, instances.
pub(crate) fn terrain_frames(
    mut commands: Commands,
    mut frame_no: Local<u64>,
    cams: Query<(&Camera, &GlobalTransform, &Projection, Has<TerrainCamera>), With<Camera3d>>,
    terrains: Query<(Entity, &TerrainState, &TerrainSettings, &GlobalTransform)>,
    drawing: Option<Res<crate::render::TerrainDrawing>>,
) {
    *frame_no += 1;
    let Some((cam, cam_gt, proj)) = pick_camera(cams.iter()) else {
        return;
    };
    for (e, state, settings, gt) in &terrains {
        let t0 = Instant::now();
        let mut guard = state.lock();
        let core = &mut *guard;
        let origin = core.terrain.origin();
        let Some(tcam) = terrane_camera(cam, cam_gt, proj, gt, origin) else {
            continue;
        };
        if core.resync.swap(false, Ordering::AcqRel) {
            // The render world missed some uploads: everything goes up again.
            core.atlas = PageAtlas::new(core.terrain.cache().source().info(), core.slots);
            core.table_dirty = true;
            core.sent = 0;
        }
        // Without a renderer, no textures to make.
        let made = match drawing {
            Some(_) => core.material_frame(settings),
            None => Ok(None),
        };
        let (materials, rules) = match made {
            Ok(Some((generation, t, u))) => (Some((generation, t)), u),
            Ok(None) => (None, MaterialsUniform::zeroed()),
            Err(msg) => {
                if !msg.is_empty() {
                    error!("terrain {e}: {msg}");
                }
                (None, MaterialsUniform::zeroed())
            }
        };
        let water = settings.water.map_or([0.0, 3.0, 0.0, 0.0], |w| {
            [w.level_m, w.clarity_m.max(0.01), w.waves, 1.0]
        });
        let mut drawn = std::mem::take(&mut core.drawn);
        let st = match core.terrain.frame(&tcam, &settings.lod, &mut drawn) {
            Ok(s) => s,
            Err(err) => {
                warn_once!("terrain {e}: {err}");
                core.drawn = drawn;
                continue;
            }
        };
        // Edited pages go up again when next drawn.
        for k in core.terrain.take_changed_pages() {
            core.atlas.remove(k);
        }
        let mut uploads: Vec<(u32, Arc<[f32]>)> = Vec::new();
        let placed = place_pages(
            &mut core.atlas,
            &mut core.terrain,
            &drawn,
            &mut core.list,
            |slot, _, data, _| uploads.push((slot, data.clone())),
        );
        let table_len = core.atlas.table().len();
        let table: Option<Arc<[u32]>> = (core.atlas.take_changed().is_some() || core.table_dirty)
            .then(|| core.layout.packed_table(&core.atlas, 0..table_len).into());
        core.table_dirty = false;
        // Fallback nodes meet finer neighbours with T-junctions: skirts on all.
        let fallback = core.terrain.fallback_error() > 0.0;
        let params = PatchParams::of(&core.terrain, settings.apron);
        let (skirts, skipped) = drawn_instances(
            &core.terrain,
            &core.atlas,
            &drawn.nodes,
            &placed,
            &params,
            fallback,
            &mut core.instances,
        );
        let info = core.terrain.cache().source().info();
        let globals = DrawGlobals {
            view_proj: tcam.view_projection(origin).to_cols_array_2d(),
            camera: tcam.local_position(origin).extend(0.0).to_array(),
            light: [0.0, 1.0, 0.0, 0.0],
            params: [
                info.spacing,
                params.height_range.0,
                params.height_range.1,
                1.0,
            ],
            dims: [info.width, info.depth, 0, info.levels.len() as u32 - 1],
            pages: DrawGlobals::page_dims((info.tile_width, info.tile_height)),
            extra: [tcam.pixel_scale(), (params.leaf_size / 2) as f32, 0.0, 0.0],
        };
        let levels = level_records(info, &core.atlas);
        let page_bytes = info.tile_samples() as u64 * 4;
        let instances: Arc<[PatchInstance]> = core.instances.as_slice().into();
        let upload_bytes = uploads.len() as u64 * page_bytes
            + table.as_ref().map_or(0, |t| t.len() as u64 * 4)
            + (instances.len() * std::mem::size_of::<PatchInstance>()) as u64
            + std::mem::size_of::<DrawGlobals>() as u64;
        let stats = TerrainFrameStats {
            selected: st.selected,
            drawn: drawn.nodes.len() as u32,
            fallback_nodes: st.fallback_nodes,
            instances: instances.len() as u32,
            pages: placed.pages,
            page_uploads: placed.uploads,
            pages_missing: placed.missing,
            nodes_skipped: skipped,
            upload_bytes,
            select_us: st.select_us,
            frame_us: 0.0,
        };
        let frame = TerrainDrawFrame {
            frame: *frame_no,
            base: core.sent,
            resync: core.resync.clone(),
            layout: core.layout,
            levels,
            table_len,
            leaf_size: params.leaf_size,
            instances,
            skirts,
            uploads: uploads.into(),
            table,
            globals,
            world_from_local: gt.to_matrix(),
            shading: [
                settings.roughness,
                0.3,
                materials.is_some() as u32 as f32,
                settings.albedo_only as u32 as f32,
            ],
            water,
            materials,
            rules,
        };
        core.drawn = drawn;
        core.sent = *frame_no;
        drop(guard);
        let stats = TerrainFrameStats {
            frame_us: t0.elapsed().as_secs_f64() * 1e6,
            ..stats
        };
        commands.entity(e).insert((frame, stats));
    }
}
