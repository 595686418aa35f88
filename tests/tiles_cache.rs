//! Chunks kept on the GPU (`TileScene::prepare_cached`), checked on the CPU: a plan drawn
//! in order (its slots as the pool holds them after its uploads) gives the pixels of
//! `TileScene::prepare`'s list, and the quads of that list, over pans, zooms, animation,
//! edits and a pool too small for the view; a still view uploads nothing.
#![cfg(feature = "tiled")]

use std::path::PathBuf;
use terrane::bench::tiles_bench_map;
use terrane::physics2d::Aabb2;
use terrane::tiles::{
    load_atlases, load_tiled_json, rasterize, Atlas, CachePlan, ChunkCache, Tile, TilePos,
    TileQuad, TileScene, Tileset, View2,
};

/// Quads as comparable keys.
fn key(q: &TileQuad) -> [u32; 12] {
    [
        q.pos[0].to_bits(),
        q.pos[1].to_bits(),
        q.src[0] as u32 | (q.src[1] as u32) << 16,
        q.size[0] as u32 | (q.size[1] as u32) << 16,
        q.atlas as u32 | (q.flags as u32) << 16,
        q.opacity.to_bits(),
        q.dst[0].to_bits(),
        q.dst[1].to_bits(),
        q.rotation.to_bits(),
        u32::from_le_bytes(q.tint),
        0,
        0,
    ]
}

fn touches(q: &TileQuad, v: &Aabb2) -> bool {
    let r = q.world_rect();
    r.min.x < v.max.x && v.min.x < r.max.x && r.min.y < v.max.y && v.min.y < r.max.y
}

/// One frame both ways: pixels equal, and the plan's quads that touch the view are
/// `prepare`'s quads (as a multiset).
#[allow(clippy::too_many_arguments)]
fn check_frame(
    scene: &mut TileScene,
    cache: &mut ChunkCache,
    plan: &mut CachePlan,
    pool: &mut Vec<TileQuad>,
    atlases: &[Atlas],
    view: View2,
    (w, h): (u32, u32),
    t: u64,
) {
    let rect = view.world_rect(w, h);
    let mut list = Vec::new();
    scene.prepare(rect, t, &mut list).unwrap();
    scene.prepare_cached(cache, rect, t, plan).unwrap();
    plan.apply_uploads(pool);
    let drawn = plan.quads(pool);
    let a = rasterize(&list, atlases, w, h, view).unwrap();
    let b = rasterize(&drawn, atlases, w, h, view).unwrap();
    assert!(a.data() == b.data(), "pixels differ at {view:?}, t = {t}");
    let mut want: Vec<_> = list.iter().map(key).collect();
    let mut got: Vec<_> = drawn
        .iter()
        .filter(|q| touches(q, &rect))
        .map(key)
        .collect();
    want.sort_unstable();
    got.sort_unstable();
    assert_eq!(got, want, "quads differ at {view:?}, t = {t}");
}

fn bench_atlas(set: &Tileset) -> Vec<u8> {
    let (w, h) = (set.image_width, set.image_height);
    (0..w * h)
        .flat_map(|i| {
            let (x, y) = (i % w, i / w);
            [(x * 2) as u8, (y * 2) as u8, ((x ^ y) * 8) as u8, 255]
        })
        .collect()
}

/// The benchmark map (512² tiles, seed `seed`), its tileset and atlas pixels.
fn bench_scene(seed: u64) -> (TileScene, Tileset, Vec<u8>) {
    let (map, sets) = tiles_bench_map(512, seed);
    let rgba = bench_atlas(&sets[0]);
    (TileScene::new(map, &sets).unwrap(), sets[0].clone(), rgba)
}

#[test]
fn cached_plans_draw_the_pixels_of_the_frame_list() {
    let (mut scene, set, rgba) = bench_scene(3);
    let atlases = [Atlas {
        set: &set,
        rgba: &rgba,
    }];
    let mut cache = ChunkCache::default();
    let (mut plan, mut pool) = (CachePlan::default(), Vec::new());
    let size = (240, 160);
    // A pan at zoom 1, then zoomed out, then back over the first view.
    let mut views = Vec::new();
    for k in 0..6 {
        views.push(View2 {
            x: 100.0 + 170.0 * k as f32,
            y: 37.0 + 61.0 * k as f32,
            zoom: 1.0,
        });
    }
    // A wide view (many chunks; the CPU rasteriser draws whole zooms only).
    let wide = (
        View2 {
            x: 900.0,
            y: 400.0,
            zoom: 1.0,
        },
        (1600, 1000),
    );
    views.push(wide.0);
    views.push(views[0]);
    for (i, v) in views.iter().enumerate() {
        let sz = if i == 6 { wide.1 } else { size };
        check_frame(
            &mut scene, &mut cache, &mut plan, &mut pool, &atlases, *v, sz, 0,
        );
        assert!(plan.cache.cached_chunks > 0);
    }
    // The first view again: every chunk is still in the pool.
    assert_eq!(plan.cache.uploaded_chunks, 0, "{:?}", plan.cache);
    // A still view uploads nothing, and draws a few slot ranges, not one per tile.
    let (v, sz) = wide;
    check_frame(
        &mut scene, &mut cache, &mut plan, &mut pool, &atlases, v, sz, 0,
    );
    check_frame(
        &mut scene, &mut cache, &mut plan, &mut pool, &atlases, v, sz, 16,
    );
    assert_eq!(plan.cache.uploaded_chunks, 0);
    assert!(plan.cache.draws <= 6, "{:?}", plan.cache);
    // An edit in view: that chunk alone is built again, and drawn with the new tile.
    let p = TilePos { x: 10, y: 5 };
    let ground = scene.map.tile_layer_mut(0).unwrap();
    assert_ne!(ground.get(p), Tile::new(5));
    ground.set(p, Tile::new(5));
    let v = views[0];
    check_frame(
        &mut scene, &mut cache, &mut plan, &mut pool, &atlases, v, size, 0,
    );
    assert_eq!(plan.cache.uploaded_chunks, 1, "{:?}", plan.cache);
    // A layer faded: its chunks are built again with the new opacity.
    if let terrane::tiles::Layer::Tiles(l) = &mut scene.map.layers[0] {
        l.opacity = 0.5;
    }
    check_frame(
        &mut scene, &mut cache, &mut plan, &mut pool, &atlases, v, size, 0,
    );
    assert!(plan.cache.uploaded_chunks > 0);
}

#[test]
fn a_pool_smaller_than_the_view_evicts_and_overflows_correctly() {
    let (mut scene, set, rgba) = bench_scene(4);
    let atlases = [Atlas {
        set: &set,
        rgba: &rgba,
    }];
    // Room for 5 chunks of 32² tiles.
    let mut cache = ChunkCache::new(5 * 1024 * 40);
    let (mut plan, mut pool) = (CachePlan::default(), Vec::new());
    let mut evicted = 0;
    for k in 0..5 {
        let v = View2 {
            x: 300.0 * k as f32,
            y: 150.0 * k as f32,
            zoom: 1.0,
        };
        check_frame(
            &mut scene,
            &mut cache,
            &mut plan,
            &mut pool,
            &atlases,
            v,
            (900, 700),
            0,
        );
        assert!(plan.cache.slots <= 5);
        assert!(
            plan.cache.dynamic_quads > 0,
            "the rest of the view is drawn per frame"
        );
        evicted += plan.cache.evicted_chunks;
    }
    assert!(evicted > 0);
}

#[test]
fn the_demo_map_with_animation_objects_and_images_matches() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut m = load_tiled_json(root.join("assets/demo.tmj")).unwrap();
    let pixels = load_atlases(&mut m).unwrap();
    let atlases = m.atlases(&pixels);
    let mut scene = TileScene::new(m.map.clone(), &m.tilesets).unwrap();
    scene.sort_sprites_by_y = true;
    let mut cache = ChunkCache::default();
    let (mut plan, mut pool) = (CachePlan::default(), Vec::new());
    for (k, t) in [0u64, 250, 500, 900, 1700].into_iter().enumerate() {
        let v = View2 {
            x: -7.0 + 31.0 * k as f32,
            y: 13.0 * k as f32,
            zoom: [1.0, 2.0, 1.0, 3.0, 1.0][k],
        };
        check_frame(
            &mut scene,
            &mut cache,
            &mut plan,
            &mut pool,
            &atlases,
            v,
            (320, 200),
            t,
        );
    }
    // Nothing changed but time: the last frames drew animated tiles per frame and
    // uploaded no chunk again.
    let v = View2 {
        x: 0.0,
        y: 0.0,
        zoom: 1.0,
    };
    check_frame(
        &mut scene,
        &mut cache,
        &mut plan,
        &mut pool,
        &atlases,
        v,
        (320, 200),
        100,
    );
    check_frame(
        &mut scene,
        &mut cache,
        &mut plan,
        &mut pool,
        &atlases,
        v,
        (320, 200),
        700,
    );
    assert_eq!(plan.cache.uploaded_chunks, 0, "{:?}", plan.cache);
}
