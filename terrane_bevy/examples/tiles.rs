//! A Tiled map in Bevy's 2D with a sprite that walks on it: the map (the demo map, or
//! `-- --map level.tmx`) drawn by `TileMapPlugin`, a `TileSprite` moved by W/A/S/D or
//! the arrows, stopped by the map's `TileCollider`s (solid tiles and per-tile
//! shapes), and the camera following it. Mouse wheel zooms. The map's objects are
//! listed in the log.
//!
//! `-- --frames N --screenshot out.png` renders N frames (the sprite walking on its
//! own), saves the last and exits, with an error when the map drew nothing (CI).

use bevy::input::mouse::AccumulatedMouseScroll;
use bevy::prelude::*;
use bevy::render::view::screenshot::{save_to_disk, Screenshot};
use std::path::PathBuf;
use terrane_bevy::{
    TileCollider, TileFrameStats, TileMapLoadError, TileMapPlugin, TileMapSource, TileMapState,
    TileObject, TileSprite,
};

#[derive(Resource, Default)]
struct Args {
    map: Option<PathBuf>,
    frames: Option<u32>,
    screenshot: Option<PathBuf>,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args::default();
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--map" => a.map = Some(value()?.into()),
            "--frames" => a.frames = Some(value()?.parse().map_err(|e| format!("--frames: {e}"))?),
            "--screenshot" => a.screenshot = Some(value()?.into()),
            other => {
                return Err(format!(
                    "unknown flag {other} (--map, --frames, --screenshot)"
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
            eprintln!("tiles example: {e}");
            return AppExit::error();
        }
    };
    App::new()
        .add_plugins((
            DefaultPlugins.set(WindowPlugin {
                primary_window: Some(Window {
                    title: "Terrane tiles in Bevy".into(),
                    resolution: (960, 600).into(),
                    ..default()
                }),
                ..default()
            }),
            TileMapPlugin,
        ))
        .insert_resource(args)
        .insert_resource(ClearColor(Color::srgb(0.1, 0.1, 0.12)))
        .add_systems(Startup, setup)
        .add_systems(Update, (walk, zoom, list_objects, frames))
        .run()
}

#[derive(Component)]
struct Walker {
    /// Direction of the automatic walk (scripted runs).
    auto: Vec2,
}

/// Map pixels of the sprite's image (its collision box).
const SPRITE: Vec2 = Vec2::new(16.0, 16.0);

fn setup(mut commands: Commands, args: Res<Args>) {
    let path = args
        .map
        .clone()
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/demo.tmj"));
    commands.spawn(TileMapSource::new(path));
    commands.spawn((Camera2d, Transform::from_xyz(160.0, -120.0, 0.0)));
    // The demo's crate (gid 8) as the walker; any gid of the map's tilesets works.
    commands.spawn((
        TileSprite { gid: 8 },
        Transform::from_xyz(64.0, -64.0, 0.0),
        Walker {
            auto: Vec2::new(1.0, -0.6).normalize(),
        },
    ));
}

/// Whether a sprite box at `top_left` (Bevy coordinates) overlaps a collider.
fn blocked(top_left: Vec2, colliders: &Query<(&TileCollider, &GlobalTransform)>) -> bool {
    let lo = Vec2::new(top_left.x, top_left.y - SPRITE.y);
    let hi = Vec2::new(top_left.x + SPRITE.x, top_left.y);
    colliders.iter().any(|(c, g)| {
        let at = g.translation().truncate();
        match *c {
            TileCollider::Box { half_size } => {
                lo.x < at.x + half_size.x
                    && hi.x > at.x - half_size.x
                    && lo.y < at.y + half_size.y
                    && hi.y > at.y - half_size.y
            }
            TileCollider::Circle { radius } => {
                let nearest = at.clamp(lo, hi);
                nearest.distance(at) < radius
            }
        }
    })
}

fn walk(
    time: Res<Time>,
    keys: Res<ButtonInput<KeyCode>>,
    args: Res<Args>,
    colliders: Query<(&TileCollider, &GlobalTransform)>,
    mut walker: Query<(&mut Transform, &mut Walker), Without<Camera2d>>,
    mut cam: Query<&mut Transform, With<Camera2d>>,
) {
    let Ok((mut t, mut w)) = walker.single_mut() else {
        return;
    };
    let mut dir = Vec2::ZERO;
    for (k, d) in [
        (KeyCode::KeyW, Vec2::Y),
        (KeyCode::ArrowUp, Vec2::Y),
        (KeyCode::KeyS, -Vec2::Y),
        (KeyCode::ArrowDown, -Vec2::Y),
        (KeyCode::KeyD, Vec2::X),
        (KeyCode::ArrowRight, Vec2::X),
        (KeyCode::KeyA, -Vec2::X),
        (KeyCode::ArrowLeft, -Vec2::X),
    ] {
        if keys.pressed(k) {
            dir += d;
        }
    }
    // Scripted runs walk on their own, at a fixed step (the same frames every run).
    let step = if args.frames.is_some() {
        dir = w.auto;
        2.0
    } else {
        120.0 * time.delta_secs()
    };
    let mv = dir.normalize_or_zero() * step;
    // Axis by axis, so the sprite slides along walls; bounce when scripted.
    for axis in [Vec2::X, Vec2::Y] {
        let next = t.translation.truncate() + mv * axis;
        if !blocked(next, &colliders) {
            t.translation.x = next.x;
            t.translation.y = next.y;
        } else if args.frames.is_some() {
            let a = w.auto;
            w.auto = a - 2.0 * a * axis;
        }
    }
    if let Ok(mut c) = cam.single_mut() {
        c.translation.x = t.translation.x + SPRITE.x / 2.0;
        c.translation.y = t.translation.y - SPRITE.y / 2.0;
    }
}

fn zoom(scroll: Res<AccumulatedMouseScroll>, mut cam: Query<&mut Projection, With<Camera2d>>) {
    if scroll.delta.y == 0.0 {
        return;
    }
    if let Ok(mut p) = cam.single_mut() {
        if let Projection::Orthographic(o) = &mut *p {
            o.scale = (o.scale * (1.0 - 0.1 * scroll.delta.y)).clamp(0.125, 8.0);
        }
    }
}

fn list_objects(
    new: Query<&TileObject, Added<TileObject>>,
    maps: Query<&TileMapState, Added<TileMapState>>,
) {
    for m in &maps {
        for w in &m.warnings {
            warn!("map: {w}");
        }
    }
    for o in &new {
        info!(
            "object {} {:?} (class {:?}) in layer {:?} at ({}, {})",
            o.object.id, o.object.name, o.object.class, o.layer, o.object.x, o.object.y
        );
    }
}

fn frames(
    mut commands: Commands,
    args: Res<Args>,
    mut n: Local<u32>,
    mut exit: MessageWriter<AppExit>,
    stats: Query<&TileFrameStats>,
    failed: Query<&TileMapLoadError>,
) {
    let Some(total) = args.frames else { return };
    *n += 1;
    if let Some(e) = failed.iter().next() {
        error!("tiles example: {}", e.0);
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
        match stats.iter().next() {
            Some(s) if s.draw.tiles > 0 && s.sprites == 1 => {
                info!(
                    "tiles example: {} tiles and {} sprite drawn",
                    s.draw.tiles, s.sprites
                );
                exit.write(AppExit::Success);
            }
            s => {
                error!("tiles example: the map drew nothing ({s:?})");
                exit.write(AppExit::error());
            }
        }
    }
}
