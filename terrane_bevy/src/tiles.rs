//! Tiled maps in Bevy's 2D: [`TileMapPlugin`] loads a map through Terrane's importer
//! (everything `terrane tiles` reads: TMX and JSON, orthogonal, isometric, staggered,
//! hexagonal, image collections, object art), draws it from Terrane's draw list with
//! tile-layer chunks kept on the GPU (Terrane's `ChunkCache` plans which chunk lives in
//! which pool slot; only chunks that appear or change are uploaded), animates tiles,
//! and spawns the map's objects ([`TileObject`]) and its solid tiles and per-tile
//! collision shapes ([`TileCollider`]) as child entities.
//!
//! Frames: map pixel `(x, y)` (y down, Tiled's) is at Bevy local `(x, −y)` of the map
//! entity, so the map hangs below and right of the entity's translation (translation
//! only: the pass draws axis-aligned). The camera is the active `Camera2d` of the
//! highest order, with an orthographic projection (any scale; not rotated).

use bevy::camera::Projection;
use bevy::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;
use terrane::tiles::{
    load_map, map_colliders, open_map, sort_by_bottom, CachePlan, CacheStats, ChunkCache,
    DrawStats, Layer, MapObject, Tile, TileGlobals, TileQuad, TileScene, View2, DEFAULT_POOL_BYTES,
};

/// Tiled maps in Bevy's 2D (see the module docs). Add it after `DefaultPlugins`.
pub struct TileMapPlugin;

impl Plugin for TileMapPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(
            PostUpdate,
            (load_maps, map_frames)
                .chain()
                .after(bevy::transform::TransformSystems::Propagate)
                // The camera's projection area is this frame's.
                .after(bevy::camera::CameraUpdateSystems),
        )
        .add_plugins(crate::tiles_render::TileRenderPlugin);
    }
}

/// A Tiled map to load (`.tmx`, `.tmj` or `.json`; tileset images beside it as the
/// file says). Loading failures land on the entity as [`TileMapLoadError`].
#[derive(Component, Clone, Debug, PartialEq)]
#[require(TileMapSettings, Transform, Visibility)]
pub struct TileMapSource {
    /// The map file.
    pub path: PathBuf,
}

impl TileMapSource {
    /// The map at `path`.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self { path: path.into() }
    }
}

/// How a map is drawn and what is spawned for it.
#[derive(Component, Clone, Debug, PartialEq)]
pub struct TileMapSettings {
    /// GPU memory of the chunk pool, bytes (default 64 MiB).
    pub pool_bytes: u64,
    /// Animation clock, milliseconds; `None` (default): the app's elapsed time.
    pub time_ms: Option<u64>,
    /// Spawn a [`TileObject`] child per object of the map's object layers (default on).
    pub spawn_objects: bool,
    /// Spawn [`TileCollider`] children for solid tiles and per-tile collision shapes
    /// (default on; orthogonal maps only).
    pub spawn_colliders: bool,
    /// The boolean tile property that marks a tile without shapes solid (Tiled's usual
    /// `solid`).
    pub solid_property: String,
    /// Draw the map's shape, point and text objects as Tiled draws them (Terrane's
    /// object art; default on). Off: only tiles, tile objects and image layers.
    pub object_art: bool,
}

impl Default for TileMapSettings {
    fn default() -> Self {
        Self {
            pool_bytes: DEFAULT_POOL_BYTES,
            time_ms: None,
            spawn_objects: true,
            spawn_colliders: true,
            solid_property: "solid".into(),
            object_art: true,
        }
    }
}

/// Why a map could not be loaded (the file and the reason).
#[derive(Component, Clone, Debug)]
pub struct TileMapLoadError(pub String);

/// An object of the map (child of the map entity, at the object's top-left in Bevy
/// local coordinates: `(x, −y)` map pixels).
#[derive(Component, Clone, Debug, PartialEq)]
pub struct TileObject {
    /// The object layer's name.
    pub layer: String,
    /// The object as Terrane read it (id, name, class, size, rotation, shape; a tile
    /// object's gid is in its shape).
    pub object: MapObject,
}

/// A collider of the map (child of the map entity, its `Transform` at the shape's
/// centre in Bevy local coordinates).
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub enum TileCollider {
    /// An axis-aligned box of these half extents (map pixels).
    Box {
        /// Half width and half height.
        half_size: Vec2,
    },
    /// A circle.
    Circle {
        /// Radius, map pixels.
        radius: f32,
    },
}

/// A game sprite drawn by the map's pass over its layers: the image of tile `gid` of
/// the map's tilesets (animated like the map's tiles), its top-left at the entity's
/// world position (Bevy coordinates; map pixels relative to the map entity). Sprites
/// of every map draw over that map, sorted by their bottom edge (top-down games' "sort
/// by y").
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq)]
#[require(Transform)]
pub struct TileSprite {
    /// Global tile id (as in the map's layers; flip bits allowed).
    pub gid: u32,
}

/// What the plugin did for a map in the last frame.
#[derive(Component, Clone, Copy, Debug, Default, PartialEq)]
pub struct TileFrameStats {
    /// The draw list's counts (chunks, tiles, sprites, images).
    pub draw: DrawStats,
    /// The chunk pool's (cached, uploaded and evicted chunks, per-frame quads).
    pub cache: CacheStats,
    /// [`TileSprite`]s drawn.
    pub sprites: u32,
    /// The frame on the CPU (view, plan, sprites), microseconds.
    pub frame_us: f64,
}

/// Tileset pixels for the GPU: one array layer per tileset (in the scene's atlas
/// order), RGBA8 sRGB straight alpha, each `sizes[i]` texels in a `width × height`
/// layer.
pub(crate) struct TileAtlases {
    pub width: u32,
    pub height: u32,
    pub sizes: Vec<(u32, u32)>,
    pub pixels: Vec<Vec<u8>>,
}

/// A loaded map (a component on the map entity).
#[derive(Component)]
pub struct TileMapState {
    inner: Arc<Mutex<TileMapCore>>,
    /// What the import skipped or read approximately, one line each.
    pub warnings: Vec<String>,
}

/// What [`TileMapState`] holds.
pub struct TileMapCore {
    /// The map and its tilesets, ready to draw (change tiles through
    /// `scene.map`, then call `scene.reindex()`).
    pub scene: TileScene,
    pub(crate) cache: ChunkCache,
    pub(crate) plan: CachePlan,
    pub(crate) atlases: Arc<TileAtlases>,
    pub(crate) sent: u64,
    pub(crate) resync: Arc<AtomicBool>,
}

impl TileMapState {
    /// Lock the map (poisoning is ignored).
    pub fn lock(&self) -> MutexGuard<'_, TileMapCore> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// One frame of one map for the render world.
#[derive(Component, Clone)]
pub(crate) struct TileDrawFrame {
    pub frame: u64,
    /// The frame whose GPU pool this one's uploads complete (0: from an empty pool).
    pub base: u64,
    pub resync: Arc<AtomicBool>,
    pub globals: TileGlobals,
    pub plan: Arc<CachePlan>,
    /// [`TileSprite`]s, drawn after the plan.
    pub sprites: Arc<[TileQuad]>,
    pub atlases: Arc<TileAtlases>,
    /// Sort key among 2D items (the map entity's world z).
    pub z: f32,
}

/// Map pixels (y down) to Bevy local coordinates (y up).
fn to_local(x: f32, y: f32) -> Vec2 {
    Vec2::new(x, -y)
}

/// An opened map: its state, the import's warnings, and what to spawn under it.
struct Opened {
    core: TileMapCore,
    warnings: Vec<String>,
    /// (layer name, object).
    objects: Vec<(String, MapObject)>,
    /// Colliders and their centres (Bevy local).
    colliders: Vec<(TileCollider, Vec2)>,
}

fn open(src: &TileMapSource, s: &TileMapSettings) -> Result<Opened, String> {
    let path = src.path.display();
    let tiled = if s.object_art {
        open_map(&src.path)
    } else {
        load_map(&src.path).and_then(|mut m| m.load_images().map(|_| m))
    }
    // (Terrane's Tiled errors name the file.)
    .map_err(|e| e.to_string())?;
    let atlases = tiled.loaded_atlases().map_err(|e| format!("{path}: {e}"))?;
    let scene =
        TileScene::new(tiled.map.clone(), &tiled.tilesets).map_err(|e| format!("{path}: {e}"))?;
    // The scene's atlas index is the position in `tiled.tilesets` (file order).
    let width = atlases
        .iter()
        .map(|a| a.set.image_width)
        .max()
        .unwrap_or(1)
        .max(1);
    let height = atlases
        .iter()
        .map(|a| a.set.image_height)
        .max()
        .unwrap_or(1)
        .max(1);
    let gpu = TileAtlases {
        width,
        height,
        sizes: atlases
            .iter()
            .map(|a| (a.set.image_width, a.set.image_height))
            .collect(),
        pixels: atlases.iter().map(|a| a.rgba.to_vec()).collect(),
    };
    drop(atlases);
    let mut objects = Vec::new();
    if s.spawn_objects {
        for l in &tiled.map.layers {
            if let Layer::Objects(ol) = l {
                for o in &ol.objects {
                    objects.push((ol.name.clone(), o.clone()));
                }
            }
        }
    }
    let mut colliders = Vec::new();
    if s.spawn_colliders {
        let c = map_colliders(&tiled.map, &tiled.tilesets, &s.solid_property);
        for r in &c.rects {
            let (min, max) = (r.min, r.max);
            colliders.push((
                TileCollider::Box {
                    half_size: Vec2::new(max.x - min.x, max.y - min.y) * 0.5,
                },
                to_local((min.x + max.x) * 0.5, (min.y + max.y) * 0.5),
            ));
        }
        for &(c, r) in &c.circles {
            colliders.push((TileCollider::Circle { radius: r }, to_local(c.x, c.y)));
        }
    }
    let core = TileMapCore {
        scene,
        cache: ChunkCache::new(s.pool_bytes),
        plan: CachePlan::default(),
        atlases: Arc::new(gpu),
        sent: 0,
        resync: Arc::default(),
    };
    Ok(Opened {
        core,
        warnings: tiled.warnings,
        objects,
        colliders,
    })
}

/// Open every new (or changed) [`TileMapSource`].
fn load_maps(
    mut commands: Commands,
    new: Query<(Entity, &TileMapSource, &TileMapSettings), Changed<TileMapSource>>,
) {
    for (e, src, s) in &new {
        match open(src, s) {
            Ok(Opened {
                core,
                warnings,
                objects,
                colliders,
            }) => {
                for w in &warnings {
                    warn!("tile map {}: {w}", src.path.display());
                }
                let mut ec = commands.entity(e);
                ec.despawn_related::<Children>()
                    .remove::<TileMapLoadError>()
                    .insert(TileMapState {
                        inner: Arc::new(Mutex::new(core)),
                        warnings,
                    });
                ec.with_children(|p| {
                    for (layer, object) in objects {
                        let at = to_local(object.x, object.y);
                        p.spawn((
                            TileObject { layer, object },
                            Transform::from_translation(at.extend(0.0)),
                        ));
                    }
                    for (c, at) in colliders {
                        p.spawn((c, Transform::from_translation(at.extend(0.0))));
                    }
                });
            }
            Err(msg) => {
                error!("tile map: {msg}");
                commands
                    .entity(e)
                    .remove::<TileMapState>()
                    .insert(TileMapLoadError(msg));
            }
        }
    }
}

/// The map-pixel view of an orthographic camera over a map whose entity is at
/// `map_at` (Bevy world): `None` for a camera without a size or an orthographic
/// projection.
pub(crate) fn map_view(
    cam: &Camera,
    cam_gt: &GlobalTransform,
    proj: &Projection,
    map_at: Vec3,
) -> Option<(View2, (u32, u32))> {
    let Projection::Orthographic(o) = proj else {
        return None;
    };
    let size = cam.physical_viewport_size()?;
    if size.x == 0 || size.y == 0 || o.area.width() <= 0.0 {
        return None;
    }
    let c = cam_gt.translation();
    let left = c.x + o.area.min.x;
    let top = c.y + o.area.max.y;
    let view = View2 {
        x: left - map_at.x,
        y: map_at.y - top,
        zoom: size.x as f32 / o.area.width(),
    };
    Some((view, (size.x, size.y)))
}

/// Each map's frame: the view, the plan (uploads, draws, per-frame quads).
fn map_frames(
    mut commands: Commands,
    mut frame_no: Local<u64>,
    time: Res<Time>,
    cams: Query<(&Camera, &GlobalTransform, &Projection), With<Camera2d>>,
    maps: Query<(Entity, &TileMapState, &TileMapSettings, &GlobalTransform)>,
    sprites: Query<(&TileSprite, &GlobalTransform)>,
) {
    *frame_no += 1;
    let cam = cams
        .iter()
        .filter(|(c, _, _)| c.is_active)
        .max_by_key(|(c, _, _)| c.order);
    let Some((cam, cam_gt, proj)) = cam else {
        return;
    };
    for (e, state, s, gt) in &maps {
        let t0 = Instant::now();
        let at = gt.translation();
        let Some((view, target)) = map_view(cam, cam_gt, proj, at) else {
            continue;
        };
        let Ok(globals) = TileGlobals::new(view, target) else {
            warn_once!("tile map {e}: the camera's view is not finite");
            continue;
        };
        let time_ms = s.time_ms.unwrap_or(time.elapsed().as_millis() as u64);
        let mut guard = state.lock();
        let core = &mut *guard;
        if core.resync.swap(false, Ordering::AcqRel) {
            // The render world missed a frame's uploads: the pool starts over.
            core.cache.clear();
            core.sent = 0;
        }
        let rect = view.world_rect(target.0, target.1);
        let draw = match core
            .scene
            .prepare_cached(&mut core.cache, rect, time_ms, &mut core.plan)
        {
            Ok(d) => d,
            Err(err) => {
                warn_once!("tile map {e}: {err}");
                continue;
            }
        };
        let mut quads: Vec<TileQuad> = sprites
            .iter()
            .filter_map(|(s, g)| {
                let p = g.translation();
                core.scene
                    .sprite_quad(Tile::new(s.gid), p.x - at.x, at.y - p.y, time_ms)
            })
            .collect();
        sort_by_bottom(&mut quads);
        let frame = TileDrawFrame {
            frame: *frame_no,
            base: core.sent,
            resync: core.resync.clone(),
            globals,
            plan: Arc::new(core.plan.clone()),
            sprites: quads.into(),
            atlases: core.atlases.clone(),
            z: at.z,
        };
        core.sent = *frame_no;
        let stats = TileFrameStats {
            draw,
            cache: core.plan.cache,
            sprites: frame.sprites.len() as u32,
            frame_us: t0.elapsed().as_secs_f64() * 1e6,
        };
        drop(guard);
        commands.entity(e).insert((frame, stats));
    }
}
