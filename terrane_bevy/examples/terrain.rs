//! Fly over a Terrane terrain in Bevy: a generated 1025² terrain (4 km square), or
//! `-- --heightmap big.tif` (a tiled GeoTIFF is streamed). Lit by Bevy's sun with
//! shadows (the terrain casts them too), in Bevy's distance fog, shaded with
//! Terrane's material layers; `-- --water 120` floods it to 120 m. A Bevy cube stands
//! in it.
//!
//! Controls: W/A/S/D and Q/E fly (Shift: faster), right mouse drag looks; click the
//! terrain to pick it (a marker sphere goes to the hit); hold B and click (or drag) to
//! raise it, Ctrl+Z / Ctrl+Y undo and redo; Ctrl+S saves (a streamed file in place,
//! else `terrain_bevy_saved.tif`).
//!
//! `-- --frames N --screenshot out.png` renders N frames, saves the last and exits (CI).

use bevy::camera::Projection;
use bevy::input::mouse::AccumulatedMouseMotion;
use bevy::light::CascadeShadowConfigBuilder;
use bevy::pbr::{DistanceFog, FogFalloff};
use bevy::picking::mesh_picking::MeshPickingPlugin;
use bevy::picking::pointer::PointerButton;
use bevy::prelude::*;
use bevy::render::view::screenshot::{save_to_disk, Screenshot};
use std::path::PathBuf;
use terrane::heightfield::GenerateParams;
use terrane::terrain::{Brush, BrushKind};
use terrane_bevy::{
    TerrainEdit, TerrainEdited, TerrainFrameStats, TerrainQuery, TerrainSettings, TerrainSource,
    TerranePlugin,
};

#[derive(Resource, Default)]
struct Args {
    heightmap: Option<PathBuf>,
    water: Option<f32>,
    frames: Option<u32>,
    screenshot: Option<PathBuf>,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args::default();
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--heightmap" => a.heightmap = Some(value()?.into()),
            "--water" => a.water = Some(value()?.parse().map_err(|e| format!("--water: {e}"))?),
            "--frames" => a.frames = Some(value()?.parse().map_err(|e| format!("--frames: {e}"))?),
            "--screenshot" => a.screenshot = Some(value()?.into()),
            other => {
                return Err(format!(
                    "unknown flag {other} (--heightmap, --water, --frames, --screenshot)"
                ))
            }
        }
    }
    Ok(a)
}

fn main() -> AppExit {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("terrain example: {e}");
            return AppExit::error();
        }
    };
    App::new()
        .add_plugins((
            DefaultPlugins.set(WindowPlugin {
                primary_window: Some(Window {
                    title: "Terrane in Bevy".into(),
                    resolution: (1280, 720).into(),
                    ..default()
                }),
                ..default()
            }),
            MeshPickingPlugin,
            TerranePlugin,
        ))
        .insert_resource(args)
        .insert_resource(ClearColor(Color::srgb(0.62, 0.74, 0.88)))
        .add_systems(Startup, setup)
        .add_systems(Update, (fly, edit_keys, report, frames))
        .run()
}

#[derive(Component)]
struct Marker;

#[derive(Component)]
struct Terrain;

fn setup(
    mut commands: Commands,
    args: Res<Args>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    let source = match &args.heightmap {
        Some(p) => TerrainSource::file(p),
        // 4 km square, 300 m of relief.
        None => TerrainSource::Procedural(GenerateParams {
            spacing: 4.0,
            amplitude: 300.0,
            feature_size: 1500.0,
            ..GenerateParams::new(1025, 1025, 7)
        }),
    };
    let water = match args.water.map(terrane::look::Water::at).transpose() {
        Ok(w) => w,
        Err(e) => {
            error!("--water: {e}");
            None
        }
    };
    let settings = TerrainSettings { water, ..default() };
    commands
        .spawn((source, settings, Terrain))
        .observe(on_terrain_click);
    commands.spawn((
        Camera3d::default(),
        Projection::Perspective(PerspectiveProjection {
            far: 20_000.0,
            near: 0.5,
            ..default()
        }),
        Transform::from_xyz(700.0, 420.0, 800.0)
            .looking_at(Vec3::new(2000.0, 0.0, 2300.0), Vec3::Y),
        DistanceFog {
            color: Color::srgb(0.62, 0.74, 0.88),
            directional_light_color: Color::srgba(1.0, 0.95, 0.85, 0.5),
            directional_light_exponent: 30.0,
            falloff: FogFalloff::from_visibility_colors(
                20_000.0,
                Color::srgb(0.35, 0.5, 0.66),
                Color::srgb(0.8, 0.84, 1.0),
            ),
        },
    ));
    commands.spawn((
        DirectionalLight {
            illuminance: 10_000.0,
            shadow_maps_enabled: true,
            ..default()
        },
        Transform::from_xyz(1.0, 0.6, 0.8).looking_at(Vec3::ZERO, Vec3::Y),
        CascadeShadowConfigBuilder {
            maximum_distance: 3000.0,
            first_cascade_far_bound: 200.0,
            ..default()
        }
        .build(),
    ));
    commands.spawn((
        Mesh3d(meshes.add(Cuboid::new(40.0, 40.0, 40.0))),
        MeshMaterial3d(materials.add(Color::srgb(0.8, 0.2, 0.15))),
        Transform::from_xyz(1600.0, 60.0, 1800.0),
    ));
    commands.spawn((
        Mesh3d(meshes.add(Sphere::new(4.0))),
        MeshMaterial3d(materials.add(Color::srgb(1.0, 0.9, 0.1))),
        Transform::from_xyz(0.0, -1000.0, 0.0),
        Marker,
        Pickable::IGNORE,
    ));
}

/// A click on the terrain: the marker goes to Terrane's exact hit; with B held, a
/// raise brush there.
fn on_terrain_click(
    click: On<Pointer<Click>>,
    keys: Res<ButtonInput<KeyCode>>,
    mut marker: Query<&mut Transform, With<Marker>>,
    mut edits: MessageWriter<TerrainEdit>,
) {
    if click.button != PointerButton::Primary {
        return;
    }
    let Some(p) = click.hit.position else { return };
    info!(
        "terrain hit at {p:.2} (normal {:?}, distance {:.2})",
        click.hit.normal, click.hit.depth
    );
    if let Ok(mut t) = marker.single_mut() {
        t.translation = p;
    }
    if keys.pressed(KeyCode::KeyB) {
        edits.write(TerrainEdit::Brush {
            terrain: click.entity,
            brush: Brush {
                kind: BrushKind::Raise,
                center: glam::DVec2::new(p.x as f64, p.z as f64),
                radius: 40.0,
                strength: 8.0,
            },
        });
    }
}

fn edit_keys(
    keys: Res<ButtonInput<KeyCode>>,
    terrain: Query<Entity, With<Terrain>>,
    mut edits: MessageWriter<TerrainEdit>,
    mut done: MessageReader<TerrainEdited>,
    args: Res<Args>,
) {
    let Ok(terrain) = terrain.single() else {
        return;
    };
    let ctrl = keys.any_pressed([KeyCode::ControlLeft, KeyCode::ControlRight]);
    if ctrl && keys.just_pressed(KeyCode::KeyZ) {
        edits.write(TerrainEdit::Undo { terrain });
    }
    if ctrl && keys.just_pressed(KeyCode::KeyY) {
        edits.write(TerrainEdit::Redo { terrain });
    }
    if ctrl && keys.just_pressed(KeyCode::KeyS) {
        let path = args
            .heightmap
            .is_none()
            .then(|| PathBuf::from("terrain_bevy_saved.tif"));
        edits.write(TerrainEdit::Save { terrain, path });
    }
    for d in done.read() {
        info!("{d:?}");
    }
}

fn fly(
    time: Res<Time>,
    keys: Res<ButtonInput<KeyCode>>,
    buttons: Res<ButtonInput<MouseButton>>,
    motion: Res<AccumulatedMouseMotion>,
    ground: TerrainQuery,
    mut cam: Query<&mut Transform, With<Camera3d>>,
) {
    let Ok(mut t) = cam.single_mut() else { return };
    if buttons.pressed(MouseButton::Right) {
        let (yaw, pitch, _) = t.rotation.to_euler(EulerRot::YXZ);
        let yaw = yaw - motion.delta.x * 0.003;
        let pitch = (pitch - motion.delta.y * 0.003).clamp(-1.5, 1.5);
        t.rotation = Quat::from_euler(EulerRot::YXZ, yaw, pitch, 0.0);
    }
    let mut v = Vec3::ZERO;
    for (k, d) in [
        (KeyCode::KeyW, t.forward().as_vec3()),
        (KeyCode::KeyS, -t.forward().as_vec3()),
        (KeyCode::KeyD, t.right().as_vec3()),
        (KeyCode::KeyA, -t.right().as_vec3()),
        (KeyCode::KeyE, Vec3::Y),
        (KeyCode::KeyQ, -Vec3::Y),
    ] {
        if keys.pressed(k) {
            v += d;
        }
    }
    let speed = if keys.pressed(KeyCode::ShiftLeft) {
        600.0
    } else {
        120.0
    };
    t.translation += v * speed * time.delta_secs();
    // Stay above the ground (a character controller's query).
    if let Some(h) = ground.height_at(t.translation.x, t.translation.z) {
        t.translation.y = t.translation.y.max(h + 2.0);
    }
}

fn report(stats: Query<&TerrainFrameStats, Changed<TerrainFrameStats>>, mut n: Local<u32>) {
    *n += 1;
    if !(*n).is_multiple_of(120) {
        return;
    }
    for s in &stats {
        info!(
            "terrain: {} nodes, {} instances, {} pages ({} uploaded), {:.0} µs on the CPU",
            s.drawn, s.instances, s.pages, s.page_uploads, s.frame_us
        );
    }
}

fn frames(
    mut commands: Commands,
    args: Res<Args>,
    mut n: Local<u32>,
    mut exit: MessageWriter<AppExit>,
    stats: Query<&TerrainFrameStats>,
    failed: Query<&terrane_bevy::TerrainLoadError>,
) {
    let Some(total) = args.frames else { return };
    *n += 1;
    if let Some(e) = failed.iter().next() {
        error!("terrain example: {}", e.0);
        exit.write(AppExit::error());
        return;
    }
    if *n == total {
        if let Some(path) = &args.screenshot {
            commands
                .spawn(Screenshot::primary_window())
                .observe(save_to_disk(path.clone()));
        }
    }
    if *n >= total + 5 {
        // A scripted run checks its result: the terrain was selected and drawn.
        match stats.iter().next() {
            Some(s) if s.drawn > 0 && s.instances > 0 => {
                info!("terrain example: {} nodes drawn in the last frame", s.drawn);
                exit.write(AppExit::Success);
            }
            s => {
                error!("terrain example: nothing drawn ({s:?})");
                exit.write(AppExit::error());
            }
        }
    }
}
