//! The tile-map plugin against Terrane's CPU renderer: the same Tiled map and view give
//! the same pixels (within one step per channel where the CPU image is opaque), also
//! after the camera moves (chunks that appear are uploaded to the pool, the others
//! stay) and with animated tiles at a fixed clock; the map's objects and colliders are
//! entities. Headless Bevy on whatever adapter exists (lavapipe in CI); without one the
//! tests print why and pass, unless `TERRANE_REQUIRE_GPU=1`.

mod common;
use common::*;

use bevy::camera::RenderTarget;
use bevy::core_pipeline::tonemapping::Tonemapping;
use bevy::prelude::*;
use bevy::render::view::Msaa;
use std::path::PathBuf;
use terrane::tiles::{render_view, View2};
use terrane_bevy::{
    TileCollider, TileFrameStats, TileMapSettings, TileMapSource, TileMapState, TileObject,
};

const W: u32 = 320;
const H: u32 = 200;

fn demo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/demo.tmj")
}

/// The camera transform whose view's top-left is map pixel `(x, y)` at zoom 1 (a map
/// entity at the origin; Bevy's default orthographic projection, one world unit per
/// pixel).
fn camera_at(x: f32, y: f32) -> Transform {
    Transform::from_xyz(x + W as f32 / 2.0, -(y + H as f32 / 2.0), 0.0)
}

/// A headless app drawing the map at `path` under `settings` into a `W × H` image, its
/// camera's view at map pixel (0, 0), after one frame: (app, image, camera, map).
fn tile_app(
    path: &std::path::Path,
    settings: TileMapSettings,
) -> (App, Handle<Image>, Entity, Entity) {
    let mut app = headless_app();
    let target = image_target(&mut app, W, H);
    let cam = app
        .world_mut()
        .spawn((
            Camera2d,
            RenderTarget::Image(target.clone().into()),
            Msaa::Off,
            Tonemapping::None,
            camera_at(0.0, 0.0),
        ))
        .id();
    let map = app
        .world_mut()
        .spawn((TileMapSource::new(path), settings))
        .id();
    app.update();
    (app, target, cam, map)
}

/// A headless app drawing the demo map (with or without object art) at a fixed clock.
fn map_app(object_art: bool, time_ms: u64) -> (App, Handle<Image>, Entity, Entity) {
    let (app, target, cam, map) = tile_app(
        &demo(),
        TileMapSettings {
            time_ms: Some(time_ms),
            object_art,
            ..default()
        },
    );
    assert!(
        app.world().get::<TileMapState>(map).is_some(),
        "the map loaded"
    );
    // The first frame uploads the visible chunks to the pool.
    let first = *app.world().get::<TileFrameStats>(map).unwrap();
    assert!(
        first.cache.uploaded_chunks > 0 && first.cache.uploaded_chunks == first.cache.cached_chunks,
        "the first frame uploads what it draws from the pool: {first:?}"
    );
    (app, target, cam, map)
}

/// The plugin's pixels and the CPU renderer's for three views (the camera moving, so
/// chunks come into view), compared where `compare(pixel, cpu_pixel)` says; returns
/// the uploads per frame.
fn compare_views(object_art: bool) -> Vec<u32> {
    let time_ms = 700;
    let (mut app, target, cam, map) = map_app(object_art, time_ms);
    let mut tiled = terrane::tiles::load_map(demo()).unwrap();
    tiled.load_images().unwrap();
    if object_art {
        tiled.draw_objects(Some(&terrane::tiles::ObjectStyle::default()));
    }
    let atlases = tiled.loaded_atlases().unwrap();
    let sets: Vec<_> = atlases.iter().map(|a| a.set.clone()).collect();
    let art = sets
        .iter()
        .position(|t| t.name == terrane::tiles::OBJECT_ART_TILESET);
    let mut uploaded = Vec::new();
    for (i, (x, y)) in [(0.0, 0.0), (37.0, 21.0), (160.0, 96.0)]
        .into_iter()
        .enumerate()
    {
        *app.world_mut().get_mut::<Transform>(cam).unwrap() = camera_at(x, y);
        let bevy = capture(&mut app, &target);
        let stats = *app.world().get::<TileFrameStats>(map).unwrap();
        uploaded.push(stats.cache.uploaded_chunks);
        let view = View2 { x, y, zoom: 1.0 };
        let cpu = render_view(&tiled.map, &atlases, W, H, view, time_ms).unwrap();
        let cpu = cpu.data();
        let tag = if object_art { "art" } else { "tiles" };
        save(&format!("{tag}{i}-bevy.png"), &bevy, W, H);
        save(&format!("{tag}{i}-cpu.png"), cpu, W, H);
        // Object art fills shapes with partial alpha, which blends in linear light on
        // the GPU's sRGB target and in sRGB values on the CPU: compare the pixels where
        // every art quad is fully opaque or fully transparent.
        let mut partial = vec![false; (W * H) as usize];
        if let Some(art) = art {
            let mut quads = Vec::new();
            terrane::tiles::quads_in_range(
                &tiled.map,
                &sets,
                view.world_rect(W, H),
                time_ms,
                &mut quads,
            );
            for q in quads.iter().filter(|q| q.atlas as usize == art) {
                let alone = terrane::tiles::rasterize(&[*q], &atlases, W, H, view).unwrap();
                for (p, a) in partial.iter_mut().zip(alone.data().chunks_exact(4)) {
                    *p |= a[3] != 0 && a[3] != 255;
                }
            }
        }
        let (mut compared, mut worst, mut off) = (0, 0u8, 0);
        for ((b, c), p) in bevy.chunks_exact(4).zip(cpu.chunks_exact(4)).zip(&partial) {
            if c[3] != 255 || *p {
                continue;
            }
            compared += 1;
            let d = (0..3).map(|k| b[k].abs_diff(c[k])).max().unwrap();
            worst = worst.max(d);
            off += (d > 1) as u32;
        }
        println!(
            "{tag} view {i} at ({x}, {y}): {compared} opaque pixels compared, worst {worst} steps, {off} over one; {stats:?}"
        );
        let min = if object_art { W * H / 8 } else { W * H / 2 };
        assert!(
            compared > min as usize,
            "{tag} view {i}: {compared} pixels compared"
        );
        assert_eq!(
            off, 0,
            "{tag} view {i}: {off} opaque pixels differ by more than one step (worst {worst})"
        );
    }
    if !object_art {
        // The objects and colliders are entities under the map.
        let objects = app
            .world_mut()
            .query::<(&TileObject, &ChildOf)>()
            .iter(app.world())
            .filter(|(_, p)| p.parent() == map)
            .count();
        let want_objects: usize = tiled
            .map
            .layers
            .iter()
            .map(|l| match l {
                terrane::tiles::Layer::Objects(o) => o.objects.len(),
                _ => 0,
            })
            .sum();
        assert!(want_objects > 0, "the demo has objects");
        assert_eq!(objects, want_objects, "one entity per object");
        let colliders = app
            .world_mut()
            .query::<&TileCollider>()
            .iter(app.world())
            .count();
        let want = terrane::tiles::map_colliders(&tiled.map, &tiled.tilesets, "solid");
        assert!(!want.rects.is_empty(), "the demo has solid tiles");
        assert_eq!(
            colliders,
            want.rects.len() + want.circles.len(),
            "one entity per collider"
        );
        println!("{objects} objects, {colliders} colliders");
    }
    uploaded
}

#[test]
fn the_plugin_draws_the_cpu_renderers_pixels() {
    if !have_gpu() {
        return;
    }
    let uploads = compare_views(false);
    // The demo's chunks stay in the pool while the camera moves over them.
    assert_eq!(uploads, [0, 0, 0], "no chunk uploaded again");
}

#[test]
fn the_plugin_draws_the_object_art_where_the_cpu_does() {
    if !have_gpu() {
        return;
    }
    compare_views(true);
}

#[test]
fn a_missing_map_is_an_error_on_the_entity() {
    if !have_gpu() {
        return;
    }
    let mut app = headless_app();
    let map = app
        .world_mut()
        .spawn(TileMapSource::new("/nonexistent/map.tmx"))
        .id();
    app.update();
    let err = app
        .world()
        .get::<terrane_bevy::TileMapLoadError>(map)
        .expect("an error component");
    assert!(
        err.0.contains("/nonexistent/map.tmx"),
        "the error names the file: {}",
        err.0
    );
}

/// Animated tiles follow the clock: at two times the plugin draws the CPU renderer's
/// frames, and they differ.
#[test]
fn animated_tiles_follow_the_clock() {
    if !have_gpu() {
        return;
    }
    let (mut app, target, _cam, map) = map_app(false, 0);
    let mut tiled = terrane::tiles::load_map(demo()).unwrap();
    tiled.load_images().unwrap();
    let atlases = tiled.loaded_atlases().unwrap();
    let mut frames = Vec::new();
    // The demo animates a tile: 400 ms of one image, 250 ms of another.
    for t in [0u64, 500, 1000] {
        app.world_mut()
            .get_mut::<TileMapSettings>(map)
            .unwrap()
            .time_ms = Some(t);
        let bevy = capture(&mut app, &target);
        let view = View2 {
            x: 0.0,
            y: 0.0,
            zoom: 1.0,
        };
        let cpu = render_view(&tiled.map, &atlases, W, H, view, t).unwrap();
        let off = bevy
            .chunks_exact(4)
            .zip(cpu.data().chunks_exact(4))
            .filter(|(b, c)| c[3] == 255 && (0..3).any(|k| b[k].abs_diff(c[k]) > 1))
            .count();
        assert_eq!(
            off, 0,
            "at {t} ms: {off} pixels differ from the CPU's frame"
        );
        frames.push(bevy);
    }
    let changed = |a: &[u8], b: &[u8]| {
        a.chunks_exact(4)
            .zip(b.chunks_exact(4))
            .filter(|(x, y)| x != y)
            .count()
    };
    let (c1, c2) = (
        changed(&frames[0], &frames[1]),
        changed(&frames[1], &frames[2]),
    );
    println!("animation: {c1} and {c2} pixels changed between the three times");
    assert!(c1 > 0 && c2 > 0, "the animated tiles changed at each time");
}

/// `TileSprite` entities draw over the map, sorted by their bottom edge, as the CPU
/// renderer draws the same quads.
#[test]
fn sprites_draw_over_the_map_as_the_cpu_draws_them() {
    if !have_gpu() {
        return;
    }
    let (mut app, target, _cam, map) = map_app(false, 0);
    let spots: Vec<(u32, f32, f32)> = (0..12)
        .map(|i| {
            (
                7 + i % 2,
                20.0 + i as f32 * 23.0,
                30.0 + (i * 37 % 90) as f32,
            )
        })
        .collect();
    for &(gid, x, y) in &spots {
        // Map pixel (x, y) is Bevy (x, -y) with the map at the origin.
        app.world_mut().spawn((
            terrane_bevy::TileSprite { gid },
            Transform::from_xyz(x, -y, 0.0),
        ));
    }
    let bevy = capture(&mut app, &target);
    assert_eq!(
        app.world().get::<TileFrameStats>(map).unwrap().sprites,
        spots.len() as u32
    );
    let mut tiled = terrane::tiles::load_map(demo()).unwrap();
    tiled.load_images().unwrap();
    let atlases = tiled.loaded_atlases().unwrap();
    let scene = terrane::tiles::TileScene::new(tiled.map.clone(), &tiled.tilesets).unwrap();
    let view = View2 {
        x: 0.0,
        y: 0.0,
        zoom: 1.0,
    };
    let mut quads = Vec::new();
    let sets: Vec<_> = atlases.iter().map(|a| a.set.clone()).collect();
    terrane::tiles::quads_in_range(&tiled.map, &sets, view.world_rect(W, H), 0, &mut quads);
    let mut sprites: Vec<_> = spots
        .iter()
        .map(|&(g, x, y)| {
            scene
                .sprite_quad(terrane::tiles::Tile::new(g), x, y, 0)
                .unwrap()
        })
        .collect();
    terrane::tiles::sort_by_bottom(&mut sprites);
    quads.extend(sprites);
    let cpu = terrane::tiles::rasterize(&quads, &atlases, W, H, view).unwrap();
    save("sprites-bevy.png", &bevy, W, H);
    let mut compared = 0;
    for (b, c) in bevy.chunks_exact(4).zip(cpu.data().chunks_exact(4)) {
        if c[3] == 255 {
            compared += 1;
            assert!(
                (0..3).all(|k| b[k].abs_diff(c[k]) <= 1),
                "Bevy {b:?}, CPU {c:?}"
            );
        }
    }
    assert!(compared > (W * H / 2) as usize);
}

/// A generated `w × h` map of `orientation` over the demo's tileset (its animations
/// and solid tiles included), written as Tiled JSON with the tileset image beside it:
/// a ground layer of every cell and a sparse top layer, from a seeded hash.
fn big_map(dir: &std::path::Path, orientation: &str, w: u32, h: u32, tile: (u32, u32)) -> PathBuf {
    let demo: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(demo()).unwrap()).unwrap();
    let hash = |i: u32, salt: u32| {
        let mut x = (i as u64 ^ (salt as u64) << 32).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        x ^= x >> 29;
        x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        (x ^ (x >> 32)) as u32
    };
    let ground: Vec<u32> = (0..w * h).map(|i| 1 + hash(i, 1) % 4).collect();
    let top: Vec<u32> = (0..w * h)
        .map(|i| {
            if hash(i, 2) % 7 == 0 {
                5 + hash(i, 3) % 3
            } else {
                0
            }
        })
        .collect();
    let layer = |name: &str, data: &[u32]| {
        serde_json::json!({
            "type": "tilelayer", "name": name, "x": 0, "y": 0, "width": w, "height": h,
            "opacity": 1, "visible": true, "data": data,
        })
    };
    let mut map = serde_json::json!({
        "type": "map", "orientation": orientation, "renderorder": "right-down",
        "infinite": false, "width": w, "height": h, "tilewidth": tile.0, "tileheight": tile.1,
        "layers": [layer("ground", &ground), layer("top", &top)],
        "tilesets": demo["tilesets"].clone(),
    });
    if orientation == "staggered" {
        map["staggeraxis"] = "y".into();
        map["staggerindex"] = "odd".into();
    }
    std::fs::create_dir_all(dir).unwrap();
    let assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets");
    std::fs::copy(assets.join("demo_tiles.png"), dir.join("demo_tiles.png")).unwrap();
    let path = dir.join(format!("big_{orientation}.tmj"));
    std::fs::write(&path, serde_json::to_string(&map).unwrap()).unwrap();
    path
}

/// A map far bigger than the pool, orthogonal, isometric and staggered: a camera
/// flying over it makes the pool evict chunks and upload others (orthogonal; the
/// other layouts are drawn from the per-frame list, as the core plans them), and
/// every frame equals Terrane's CPU renderer's within one step per channel on opaque
/// pixels.
#[test]
fn a_flight_over_a_big_map_evicts_chunks_and_draws_the_cpu_pixels() {
    if !have_gpu() {
        return;
    }
    let dir =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/terrane_bevy_tests/big_maps");
    let time_ms = 300;
    for (orientation, tile) in [
        ("orthogonal", (16, 16)),
        ("isometric", (16, 8)),
        ("staggered", (16, 8)),
    ] {
        let path = big_map(&dir, orientation, 300, 200, tile);
        let mut tiled = terrane::tiles::load_map(&path).unwrap();
        tiled.load_images().unwrap();
        let atlases = tiled.loaded_atlases().unwrap();
        let (mut app, target, cam, map) = tile_app(
            &path,
            TileMapSettings {
                time_ms: Some(time_ms),
                // A pool for about two views' chunks.
                pool_bytes: 256 << 10,
                spawn_colliders: false,
                ..default()
            },
        );
        assert!(
            app.world().get::<TileMapState>(map).is_some(),
            "{orientation}: the map loaded"
        );
        // Over the map's pixels, diagonally (isometric maps are a diamond: its middle
        // band).
        let (mw, mh) = match orientation {
            "isometric" => ((300 + 200) * tile.0 / 2, (300 + 200) * tile.1 / 2),
            _ => (
                300 * tile.0,
                200 * tile.1 / if orientation == "staggered" { 2 } else { 1 },
            ),
        };
        let (mut evicted, mut uploaded, mut frames, mut dynamic) = (0, 0, 0, 0);
        for i in 0..10 {
            let f = i as f32 / 9.0;
            let (x, y) = match orientation {
                "isometric" => (
                    (mw as f32 * (0.2 + 0.6 * f)).round(),
                    (mh as f32 * 0.5 - H as f32 / 2.0).round(),
                ),
                _ => (((mw - W) as f32 * f).round(), ((mh - H) as f32 * f).round()),
            };
            let x = x - if orientation == "isometric" {
                mw as f32 / 2.0
            } else {
                0.0
            };
            *app.world_mut().get_mut::<Transform>(cam).unwrap() = camera_at(x, y);
            // The frame that sees the new view plans the pool (the capture's further
            // frames at the same view upload nothing).
            app.update();
            let stats = *app.world().get::<TileFrameStats>(map).unwrap();
            let bevy = capture(&mut app, &target);
            evicted += stats.cache.evicted_chunks;
            dynamic += stats.cache.dynamic_quads;
            uploaded += stats.cache.uploaded_chunks;
            frames += 1;
            let view = View2 { x, y, zoom: 1.0 };
            let cpu = render_view(&tiled.map, &atlases, W, H, view, time_ms).unwrap();
            let cpu = cpu.data();
            let (mut compared, mut off, mut worst) = (0, 0, 0u8);
            for (b, c) in bevy.chunks_exact(4).zip(cpu.chunks_exact(4)) {
                if c[3] != 255 {
                    continue;
                }
                compared += 1;
                let d = (0..3).map(|k| b[k].abs_diff(c[k])).max().unwrap();
                worst = worst.max(d);
                off += (d > 1) as u32;
            }
            if i == 5 {
                save(&format!("big-{orientation}-bevy.png"), &bevy, W, H);
                save(&format!("big-{orientation}-cpu.png"), cpu, W, H);
            }
            assert!(
                compared > (W * H / 2) as usize,
                "{orientation} frame {i} at ({x}, {y}): {compared} opaque pixels"
            );
            assert_eq!(off, 0, "{orientation} frame {i} at ({x}, {y}): {off} pixels more than one step off (worst {worst})");
        }
        println!("{orientation}: {frames} frames equal the CPU renderer's; {uploaded} chunk uploads, {evicted} evictions, {dynamic} per-frame quads");
        if orientation == "orthogonal" {
            assert!(evicted > 0, "{orientation}: the pool evicted chunks");
        } else {
            // The core caches only layers whose tiles cannot overlap (orthogonal):
            // the others are drawn from the per-frame list.
            assert_eq!(uploaded, 0, "{orientation}: no layer cached");
            assert!(dynamic > 0, "{orientation}: drawn per frame");
        }
    }
}
