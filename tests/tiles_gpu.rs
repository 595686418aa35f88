//! The GPU tile pass on whatever adapter exists (lavapipe in CI): the same draw list
//! as the CPU renderer gives the same pixels, and no zoom (integer or not) shows seams
//! between tiles or texels bleeding in from neighbouring atlas tiles. Without an
//! adapter the tests print why and pass, unless `TERRANE_REQUIRE_GPU=1`.
#![cfg(all(feature = "gpu", feature = "tiled"))]

mod common;
use common::gpu;

use glam::Vec2;
use std::path::PathBuf;
use terrane::physics2d::Aabb2;
use terrane::render::{Camera2, GpuContext, OffscreenTarget, TileRenderer};
use terrane::tiles::{
    load_atlases, load_tiled_json, rasterize, sort_by_bottom, Atlas, CachePlan, ChunkCache, Tile,
    TileMap, TilePos, TileQuad, TileScene, Tileset, View2,
};

/// A tile renderer for the offscreen target's formats.
fn renderer(ctx: &GpuContext, atlases: &[Atlas]) -> TileRenderer {
    TileRenderer::new(
        &ctx.device,
        &ctx.queue,
        atlases,
        terrane::render::OFFSCREEN_FORMAT,
        Some(terrane::render::DEPTH_FORMAT),
    )
    .unwrap()
}

fn draw(
    ctx: &GpuContext,
    r: &mut TileRenderer,
    target: &OffscreenTarget,
    cam: Camera2,
    batches: &[&[TileQuad]],
) -> Vec<u8> {
    r.prepare(&ctx.device, &ctx.queue, cam, target.size(), batches)
        .unwrap();
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    target.render_pass(&mut enc, wgpu::Color::TRANSPARENT, |pass| r.render(pass));
    ctx.queue.submit([enc.finish()]);
    target.read_rgba(&ctx.device, &ctx.queue).unwrap()
}

/// Draw a cached plan (chunks from the renderer's pool) with `extra` batches over it.
fn draw_plan(
    ctx: &GpuContext,
    r: &mut TileRenderer,
    target: &OffscreenTarget,
    cam: Camera2,
    plan: &CachePlan,
    extra: &[&[TileQuad]],
) -> Vec<u8> {
    r.prepare_plan(&ctx.device, &ctx.queue, cam, target.size(), plan, extra)
        .unwrap();
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    target.render_pass(&mut enc, wgpu::Color::TRANSPARENT, |pass| r.render(pass));
    ctx.queue.submit([enc.finish()]);
    target.read_rgba(&ctx.device, &ctx.queue).unwrap()
}

/// Draw `scene` through the renderer's own chunk pool (`prepare_scene`).
fn draw_scene(
    ctx: &GpuContext,
    r: &mut TileRenderer,
    target: &OffscreenTarget,
    cam: Camera2,
    scene: &mut TileScene,
) -> (Vec<u8>, terrane::render::SceneFrame) {
    let f = r
        .prepare_scene(&ctx.device, &ctx.queue, cam, target.size(), scene, 0, &[])
        .unwrap();
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    target.render_pass(&mut enc, wgpu::Color::TRANSPARENT, |pass| r.render(pass));
    ctx.queue.submit([enc.finish()]);
    (target.read_rgba(&ctx.device, &ctx.queue).unwrap(), f)
}

#[test]
fn gpu_draws_the_cpu_pixels_of_the_demo_map() {
    let Some(ctx) = gpu() else { return };
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut m = load_tiled_json(root.join("assets/demo.tmj")).unwrap();
    let pixels = load_atlases(&mut m).unwrap();
    let atlases = m.atlases(&pixels);
    let mut scene = TileScene::new(m.map.clone(), &m.tilesets).unwrap();
    scene.sort_sprites_by_y = true;
    let (w, h) = (320u32, 200u32);
    let target = OffscreenTarget::new(&ctx.device, w, h).unwrap();
    let mut r = renderer(&ctx, &atlases);
    // Game sprites over the map, sorted by their bottom edge.
    let mut sprites: Vec<TileQuad> = (0..12)
        .filter_map(|i| {
            scene.sprite_quad(
                Tile::new(7 + i % 2),
                20.0 + i as f32 * 23.0,
                30.0 + (i * 37 % 90) as f32,
                0,
            )
        })
        .collect();
    sort_by_bottom(&mut sprites);
    // Stretched (twice: texel edges never fall on pixel centres) and rotated (by right
    // angles, for the same reason) sprites, as tile objects draw them; a tinted copy of
    // each is drawn on its own below.
    let mut tinted = Vec::new();
    for (k, turns) in [0.0f32, 1.0, 2.0, 3.0].into_iter().enumerate() {
        let mut q = scene
            .sprite_quad(Tile::new(5), 60.0 + k as f32 * 45.0, 130.0, 0)
            .unwrap();
        q.dst = [q.size[0] as f32 * 2.0, q.size[1] as f32 * 2.0];
        q.rotation = turns * std::f32::consts::FRAC_PI_2;
        sprites.push(q);
        q.tint = [255, 160, 64, 255];
        tinted.push(q);
    }
    let mut quads = Vec::new();
    // The pool's renderer and its cache go together, kept across frames.
    let mut plan_r = renderer(&ctx, &atlases);
    let (mut cache, mut plan) = (ChunkCache::default(), CachePlan::default());
    for (x, y, zoom, t) in [
        (0.0, 0.0, 1u32, 0u64),
        (100.0, 60.0, 2, 500),
        (-7.0, 13.0, 3, 900),
    ] {
        let view = View2 {
            x,
            y,
            zoom: zoom as f32,
        };
        scene.prepare(view.world_rect(w, h), t, &mut quads).unwrap();
        let gpu_px = draw(
            &ctx,
            &mut r,
            &target,
            Camera2 {
                x,
                y,
                zoom: zoom as f32,
            },
            &[&quads, &sprites],
        );
        // The same frame from the chunk pool: the same pixels, exactly.
        scene
            .prepare_cached(&mut cache, view.world_rect(w, h), t, &mut plan)
            .unwrap();
        let cam = Camera2 {
            x,
            y,
            zoom: zoom as f32,
        };
        let plan_px = draw_plan(&ctx, &mut plan_r, &target, cam, &plan, &[&sprites]);
        assert!(plan_px == gpu_px, "pool pixels differ at zoom {zoom}");
        let mut all = quads.clone();
        all.extend_from_slice(&sprites);
        let cpu = rasterize(&all, &atlases, w, h, view).unwrap();
        common::compare_images(
            &format!("tiles_gpu_zoom{zoom}"),
            w,
            h,
            &gpu_px,
            (w, h, &common::pixmap_rgba(&cpu)),
            common::Tolerance::Worst {
                max: 2,
                fraction: 0.001,
            },
            true,
        );
        // Tinted: the GPU encodes, multiplies and decodes through sRGB, so a channel
        // may round one step away from the CPU's product, never more. (The tint is
        // opaque: partial alpha blends in linear light on the GPU's sRGB target and in
        // sRGB values on the CPU; see ARCHITECTURE.md.)
        let cam = Camera2 {
            x,
            y,
            zoom: zoom as f32,
        };
        let gpu_px = draw(&ctx, &mut r, &target, cam, &[&tinted]);
        let cpu = rasterize(&tinted, &atlases, w, h, view).unwrap();
        common::compare_images(
            &format!("tiles_gpu_tint_zoom{zoom}"),
            w,
            h,
            &gpu_px,
            (w, h, &common::pixmap_rgba(&cpu)),
            common::Tolerance::Worst {
                max: 1,
                fraction: 1.0,
            },
            true,
        );
    }
}

/// A 4×4 set of 8×8 tiles with a 1-pixel margin and 2-pixel spacing painted magenta:
/// any magenta pixel on screen is a texel read from outside a tile. Each tile is one
/// solid colour with a distinct top-left texel (so flips are visible).
fn fence_atlas() -> (Tileset, Vec<u8>) {
    let (iw, ih) = (1 + 4 * 8 + 3 * 2 + 1, 1 + 4 * 8 + 3 * 2 + 1);
    let set = Tileset::new("fence", 1, (8, 8), 1, 2, (iw, ih)).unwrap();
    let mut px = vec![0u8; (iw * ih * 4) as usize];
    for p in px.chunks_mut(4) {
        p.copy_from_slice(&[255, 0, 255, 255]);
    }
    for id in 0..16u32 {
        let (sx, sy, _, _) = set.pixel_rect(id).unwrap();
        for v in 0..8 {
            for u in 0..8 {
                let i = (((sy + v) * iw + sx + u) * 4) as usize;
                let c = if (u, v) == (0, 0) {
                    [0, 0, 0, 255]
                } else {
                    [
                        20 + id as u8 * 13,
                        200 - id as u8 * 9,
                        60 + id as u8 * 5,
                        255,
                    ]
                };
                px[i..i + 4].copy_from_slice(&c);
            }
        }
    }
    (set, px)
}

#[test]
fn no_seams_or_bleeding_at_any_zoom() {
    let Some(ctx) = gpu() else { return };
    let (set, px) = fence_atlas();
    let mut map = TileMap::new(8, 8, 16).unwrap();
    let l = map.add_tile_layer("full");
    let mut s = 1u64;
    // 300×300 tiles: world −1200..1200 px, more than any view below.
    for y in -150..150 {
        for x in -150..150 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let r = (s >> 33) as u32;
            map.tile_layer_mut(l).unwrap().set(
                TilePos { x, y },
                Tile {
                    gid: 1 + r % 16,
                    flip_h: r & 0x100 != 0,
                    flip_v: r & 0x200 != 0,
                    flip_d: r & 0x400 != 0,
                },
            );
        }
    }
    let atlases = [Atlas {
        set: &set,
        rgba: &px,
    }];
    let mut scene = TileScene::new(map, std::slice::from_ref(&set)).unwrap();
    let (w, h) = (256u32, 160u32);
    let target = OffscreenTarget::new(&ctx.device, w, h).unwrap();
    let mut r = renderer(&ctx, &atlases);
    let mut pool_r = renderer(&ctx, &atlases);
    let mut reused = 0;
    eprintln!(
        "INDIRECT_FIRST_INSTANCE: {}",
        ctx.device
            .features()
            .contains(wgpu::Features::INDIRECT_FIRST_INSTANCE)
    );
    let mut quads = Vec::new();
    for (i, zoom) in [
        0.25f32, 0.37, 0.5, 0.999, 1.0, 1.001, 1.333, 2.0, 2.71, 3.0, 4.5, 7.9,
    ]
    .into_iter()
    .enumerate()
    {
        // Fractional camera origins too.
        let cam = Camera2 {
            x: -300.0 + i as f32 * 17.31,
            y: -200.0 + i as f32 * 9.77,
            zoom,
        };
        let lo = Vec2::new(cam.x, cam.y);
        let view = Aabb2::new(lo, lo + Vec2::new(w as f32, h as f32) / zoom);
        scene.prepare(view, 0, &mut quads).unwrap();
        let img = draw(&ctx, &mut r, &target, cam, &[&quads]);
        // From the chunk pool (kept across zooms, so later frames reuse chunks): the
        // same pixels, exactly, in a few draws.
        let (pooled, f) = draw_scene(&ctx, &mut pool_r, &target, cam, &mut scene);
        assert!(pooled == img, "zoom {zoom}: pool pixels differ");
        assert_eq!(f.draw.tiles, f.gpu.pool_instances);
        if ctx
            .device
            .features()
            .contains(wgpu::Features::INDIRECT_FIRST_INSTANCE)
        {
            assert_eq!(f.gpu.draw_calls, 1, "one multi-draw for the layer: {f:?}");
        }
        reused += f.cache.cached_chunks - f.cache.uploaded_chunks;
        // One draw per chunk instead: the same pixels.
        pool_r.set_multi_draw(false);
        let (per_chunk, _) = draw_scene(&ctx, &mut pool_r, &target, cam, &mut scene);
        assert!(per_chunk == img, "zoom {zoom}: per-chunk draws differ");
        assert_eq!(pool_r.stats().draw_calls, f.cache.cached_chunks);
        pool_r.set_multi_draw(true);
        let (mut holes, mut magenta) = (0, 0);
        for p in img.chunks(4) {
            holes += (p[3] != 255) as usize;
            magenta += (p == [255, 0, 255, 255]) as usize;
        }
        assert_eq!(
            (holes, magenta),
            (0, 0),
            "zoom {zoom}: {holes} seam pixels, {magenta} bled pixels"
        );
    }
    assert!(reused > 0, "later frames drew chunks already in the pool");
}

/// Shape, point and text objects (baked into the object-art tileset) drawn by the GPU
/// pass land where the CPU renderer puts them: at every pixel the art covers fully or
/// not at all (anti-aliased edges blend in linear light on the GPU, in sRGB values on
/// the CPU: see ARCHITECTURE.md), the two agree within one step of rounding.
#[test]
fn gpu_draws_the_object_art_where_the_cpu_does() {
    let Some(ctx) = gpu() else { return };
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut m = load_tiled_json(root.join("assets/demo.tmj")).unwrap();
    let terrane::tiles::Layer::Objects(l) = &mut m.map.layers[2] else {
        panic!("the demo's object layer")
    };
    let mut text = terrane::tiles::TextObject::new("Terrane 2D");
    text.pixel_size = 20.0;
    text.bold = true;
    text.color = [250, 240, 40, 255];
    let mut sign =
        terrane::tiles::MapObject::sprite("sign", Tile::new(1), (20.0, 100.0), (200.0, 30.0));
    sign.shape = terrane::tiles::ObjectShape::Text(text);
    sign.rotation = 90.0;
    let mut flat = sign.clone();
    flat.rotation = 0.0;
    flat.x = 90.0;
    l.objects.push(sign);
    l.objects.push(flat);
    // No fill: the outlines' and glyphs' cores are opaque, so most art pixels compare.
    let style = terrane::tiles::ObjectStyle {
        fill_alpha: 0,
        ..Default::default()
    };
    m.draw_objects(Some(&style));
    let pixels = load_atlases(&mut m).unwrap();
    let atlases = m.atlases(&pixels);
    let mut scene = TileScene::new(m.map.clone(), &m.tilesets).unwrap();
    let (w, h) = (320u32, 200u32);
    let target = OffscreenTarget::new(&ctx.device, w, h).unwrap();
    let mut r = renderer(&ctx, &atlases);
    // The art's pages come last.
    let art = m
        .tilesets
        .iter()
        .position(|t| t.name == terrane::tiles::OBJECT_ART_TILESET)
        .unwrap() as u16;
    let mut quads = Vec::new();
    for (x, y, zoom) in [(0.0f32, 0.0f32, 1u32), (10.0, 40.0, 2)] {
        let view = View2 {
            x,
            y,
            zoom: zoom as f32,
        };
        scene.prepare(view.world_rect(w, h), 0, &mut quads).unwrap();
        let cam = Camera2 {
            x,
            y,
            zoom: zoom as f32,
        };
        let gpu_px = draw(&ctx, &mut r, &target, cam, &[&quads]);
        let cpu = common::pixmap_rgba(&rasterize(&quads, &atlases, w, h, view).unwrap());
        // Where every art quad is fully opaque or fully transparent (a partly covered
        // pixel blends differently, even over an opaque one).
        let art_only: Vec<TileQuad> = quads.iter().copied().filter(|q| q.atlas >= art).collect();
        assert!(
            art_only.len() >= 4,
            "the art is drawn: {} quads",
            art_only.len()
        );
        let alone: Vec<Vec<u8>> = art_only
            .iter()
            .map(|q| common::pixmap_rgba(&rasterize(&[*q], &atlases, w, h, view).unwrap()))
            .collect();
        let (mut compared, mut opaque_art) = (0, 0);
        for i in 0..(w * h) as usize {
            let alphas = || alone.iter().map(|a| a[i * 4 + 3]);
            if alphas().any(|a| a != 0 && a != 255) {
                continue;
            }
            compared += 1;
            opaque_art += alphas().any(|a| a == 255) as u32;
            for c in 0..4 {
                let (g, k) = (gpu_px[i * 4 + c], cpu[i * 4 + c]);
                assert!(
                    g.abs_diff(k) <= 2,
                    "zoom {zoom}: pixel ({}, {}) channel {c}: GPU {g}, CPU {k}",
                    i as u32 % w,
                    i as u32 / w
                );
            }
        }
        assert!(
            opaque_art > 300,
            "zoom {zoom}: {opaque_art} opaque art pixels compared"
        );
        assert!(
            compared as f64 > 0.9 * (w * h) as f64,
            "zoom {zoom}: {compared} compared"
        );
    }
}
