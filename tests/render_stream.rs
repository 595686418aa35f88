//! Drawing a streamed terrain on whatever adapter exists (lavapipe in CI): with a page
//! budget that holds everything, a tiled GeoTIFF renders exactly the image of the same
//! heightfield in memory; with small CPU and GPU budgets, fast low flights (ranges and
//! SSE) never show the sky through the terrain and never leave a drawn node without
//! its pages; an edit is drawn as in memory. Without
//! an adapter the tests print why and pass, unless `TERRANE_REQUIRE_GPU=1`.
#![cfg(feature = "gpu")]

mod common;
use common::gpu;

use glam::{DVec3, UVec2};
use std::sync::Arc;
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::render::{GpuContext, HeadlessRenderer, RenderSettings, ShadeMode, IN_MEMORY_PAGE};
use terrane::rng::SplitMix64;
use terrane::stream::{write_cog, CogOptions, MemorySource, PageCacheOptions, TiffSourceOptions};
use terrane::terrain::{LodMode, LodSelection, LodSettings, StreamOptions, Terrain};
use terrane::Camera;

const W: u32 = 320;
const H: u32 = 180;

fn heightfield(size: u32, seed: u64) -> Heightfield {
    Heightfield::generate(&GenerateParams {
        spacing: 4.0,
        amplitude: 300.0,
        feature_size: 1500.0,
        ..GenerateParams::new(size, size, seed)
    })
    .unwrap()
}

fn camera(pos: DVec3, target: DVec3) -> Camera {
    let mut c = Camera::look_at(pos, target, glam::Vec3::Y);
    c.viewport = UVec2::new(W, H);
    c.far = 8000.0;
    c
}

/// A tiled GeoTIFF of `hf` in `tile`² tiles, in a fresh temporary directory.
fn write_file(hf: &Heightfield, tile: u32, name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("terrane-render-stream-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    let src = MemorySource::new(Arc::new(hf.clone()), tile).unwrap();
    write_cog(&src, &path, &CogOptions::default()).unwrap();
    path
}

#[test]
fn a_budget_that_holds_everything_renders_the_in_memory_image() {
    let Some(ctx) = gpu() else { return };
    let hf = heightfield(1025, 3);
    let terrain = Terrain::new(hf.clone(), 16).unwrap();
    let mut mem = HeadlessRenderer::new(ctx, &terrain, W, H).unwrap();
    // The in-memory renderer's page size: the same levels, so the same samples.
    let path = write_file(&hf, IN_MEMORY_PAGE, "full.tif");
    let opts = StreamOptions {
        leaf_size: 16,
        loads_per_frame: usize::MAX,
        ..Default::default()
    };
    let (mut t, _) = Terrain::open(&path, &TiffSourceOptions::default(), &opts).unwrap();
    let ctx = GpuContext::headless(true).unwrap();
    let mut streamed = HeadlessRenderer::new_streamed(ctx, &t, W, H, 64 << 20).unwrap();
    let mut rng = SplitMix64::new(11);
    let mut out = LodSelection::default();
    let mut drawn_levels = std::collections::BTreeSet::new();
    for i in 0..8 {
        let size = 4096.0;
        let pos = DVec3::new(
            rng.range_f64(0.0, size),
            rng.range_f64(350.0, 900.0),
            rng.range_f64(0.0, size),
        );
        let target = DVec3::new(rng.range_f64(0.0, size), 0.0, rng.range_f64(0.0, size));
        let cam = camera(pos, target);
        let s = LodSettings {
            mode: if i % 2 == 0 {
                LodMode::Ranges
            } else {
                LodMode::ScreenSpaceError
            },
            ..LodSettings::default()
        };
        let rs = RenderSettings {
            mode: if i % 4 == 3 {
                ShadeMode::LodColors
            } else {
                ShadeMode::Shaded
            },
            ..RenderSettings::default()
        };
        // Settle: frames until every selected node is resident.
        for _ in 0..30 {
            if t.frame(&cam, &s, &mut out).unwrap().fallback_nodes == 0 {
                break;
            }
            t.cache_mut().wait_idle();
        }
        let want = terrain.select(&cam, &s).unwrap();
        assert_eq!(out.nodes, want.nodes, "camera {i}: selection");
        drawn_levels.extend(out.nodes.iter().map(|n| n.id.level));
        let (a, fa) = mem.render(&cam, &want, &rs, &[]).unwrap();
        let (b, fb) = streamed
            .render_streamed(&cam, &mut t, &out, &rs, &[])
            .unwrap();
        assert_eq!(fa.instances, fb.instances, "camera {i}");
        assert_eq!((fb.pages_missing, fb.nodes_skipped), (0, 0), "camera {i}");
        assert!(fb.pages > 0);
        assert!(mem.last_coverage() > 0.05, "camera {i} sees terrain");
        let differ = a.chunks(4).zip(b.chunks(4)).filter(|(p, q)| p != q).count();
        assert_eq!(differ, 0, "camera {i}: {differ} pixels differ");
    }
    // Coarse nodes (levels read from overviews) were among those compared.
    assert!(drawn_levels.iter().any(|&l| l >= 2), "{drawn_levels:?}");
    let _ = std::fs::remove_file(&path);
}

#[test]
fn a_small_budget_never_shows_a_hole() {
    if gpu().is_none() {
        return;
    }
    let hf = heightfield(2049, 7);
    let path = write_file(&hf, 128, "small.tif");
    let opts = StreamOptions {
        leaf_size: 16,
        cache: PageCacheOptions {
            // 96 pages of 128² f32 (6 MiB), pinned levels included.
            budget_bytes: 96 * 128 * 128 * 4,
            pinned_tiles_per_level: 16,
            ..Default::default()
        },
        loads_per_frame: 3,
        ..Default::default()
    };
    let (mut t, _) = Terrain::open(&path, &TiffSourceOptions::default(), &opts).unwrap();
    // A GPU atlas of 24 pages: the frames need at most a dozen, so slots are reused.
    let slots = 24;
    let mut r =
        HeadlessRenderer::new_streamed(gpu().unwrap(), &t, W, H, slots * 128 * 128 * 4).unwrap();
    let mut out = LodSelection::default();
    let (mut fallback_frames, mut uploads, mut max_pages, mut max_fallback) = (0, 0u64, 0, 0);
    let mut rng = SplitMix64::new(5);
    for leg in 0..3 {
        // A straight flight 100–140 m above the ground at 40 m per frame, looking ahead
        // and down steeply enough that every pixel's ray meets the ground.
        let size = 8192.0;
        // Ends 1.5 km inside the edges: the view reaches ~1 km from the camera.
        let a = DVec3::new(
            rng.range_f64(1500.0, 2000.0),
            0.0,
            rng.range_f64(1500.0, 6700.0),
        );
        let b = DVec3::new(size - a.x, 0.0, rng.range_f64(1500.0, 6700.0));
        let s = LodSettings {
            mode: if leg == 1 {
                LodMode::ScreenSpaceError
            } else {
                LodMode::Ranges
            },
            // Ranges long enough for clean morphs (the selection checks it below).
            view_distance: Some(40_000.0),
            ..LodSettings::default()
        };
        let frames = (a.distance(b) / 40.0) as usize;
        let dir = (b - a).normalize();
        let cam_at = |f: usize| {
            let p = a.lerp(b, f as f64 / frames as f64);
            let ground = hf.height_at_world(p.x, p.z);
            let pos = DVec3::new(p.x, ground + 120.0 + 20.0 * (f as f64 * 0.1).sin(), p.z);
            camera(pos, pos + dir * 40.0 - DVec3::Y * 100.0)
        };
        // Arrive: the start of the leg loaded as a user's first frames would.
        for _ in 0..30 {
            if t.frame(&cam_at(0), &s, &mut out).unwrap().fallback_nodes == 0 {
                break;
            }
            t.cache_mut().wait_idle();
        }
        for f in 0..frames {
            let cam = cam_at(f);
            let st = t.frame(&cam, &s, &mut out).unwrap();
            assert_eq!(st.holes, 0);
            assert!(!t.last_selection().stats.view_distance_too_small);
            fallback_frames += (st.fallback_nodes > 0) as u32;
            max_fallback = max_fallback.max(st.max_fallback_levels);
            let (rgba, fs) = r
                .render_streamed(&cam, &mut t, &out, &RenderSettings::default(), &[])
                .unwrap();
            assert_eq!(
                (fs.pages_missing, fs.nodes_skipped),
                (0, 0),
                "leg {leg} frame {f}: {fs:?}"
            );
            uploads += fs.page_uploads as u64;
            max_pages = max_pages.max(fs.pages);
            // Both modes: ranges morphs, SSE nodes (and every node of a frame with
            // fallback) hang skirts.
            let px = rgba.len() / 4;
            let sky = px - (r.last_coverage() * px as f64).round() as usize;
            if sky > 0 && std::env::var("TERRANE_DUMP").is_ok() {
                terrane::render::write_png("/tmp/sky.png", &rgba, W, H).unwrap();
            }
            assert_eq!(sky, 0, "leg {leg} frame {f}: {sky} sky pixels ({st:?})");
        }
    }
    // The budgets were small enough to matter: frames fell back to coarser pages and
    // the atlas reused its slots.
    eprintln!(
        "fallback in {fallback_frames} frames (at most {max_fallback} levels), {uploads} page \
         uploads, at most {max_pages} pages in a frame"
    );
    assert!(fallback_frames > 0);
    assert!(uploads > slots, "{uploads} uploads into {slots} slots");
    assert!(max_pages as u64 <= slots);
    let _ = std::fs::remove_file(&path);
}

/// An edit of a streamed terrain is drawn: its pages are uploaded again, and the frame
/// equals the in-memory terrain's after the same brush (ranges mode: the selection
/// depends on the exact min/max, not on the conservative errors).
#[test]
fn an_edit_is_drawn_as_in_memory() {
    let Some(ctx) = gpu() else { return };
    let hf = heightfield(1025, 4);
    let mut terrain = Terrain::new(hf.clone(), 16).unwrap();
    let mut mem = HeadlessRenderer::new(ctx, &terrain, W, H).unwrap();
    let path = write_file(&hf, IN_MEMORY_PAGE, "edit.tif");
    let opts = StreamOptions {
        leaf_size: 16,
        loads_per_frame: usize::MAX,
        ..Default::default()
    };
    let (mut t, _) = Terrain::open(&path, &TiffSourceOptions::default(), &opts).unwrap();
    let mut streamed =
        HeadlessRenderer::new_streamed(GpuContext::headless(true).unwrap(), &t, W, H, 64 << 20)
            .unwrap();
    let cam = camera(
        DVec3::new(1500.0, 700.0, 3600.0),
        DVec3::new(2000.0, 0.0, 2000.0),
    );
    let s = LodSettings::default();
    let rs = RenderSettings::default();
    let mut out = LodSelection::default();
    let mut draw = |t: &mut Terrain, terrain: &Terrain, mem: &mut HeadlessRenderer| {
        for _ in 0..30 {
            if t.frame(&cam, &s, &mut out).unwrap().fallback_nodes == 0 {
                break;
            }
            t.cache_mut().wait_idle();
        }
        let want = terrain.select(&cam, &s).unwrap();
        // The same nodes (a node's reported pixel error follows the errors, which an
        // edit of a streamed terrain may leave conservative).
        let key = |n: &terrane::terrain::SelectedNode| (n.id, n.quadrants, n.morph);
        assert!(out.nodes.iter().map(key).eq(want.nodes.iter().map(key)));
        let (a, _) = mem.render(&cam, &want, &rs, &[]).unwrap();
        let (b, fs) = streamed.render_streamed(&cam, t, &out, &rs, &[]).unwrap();
        assert_eq!(a.len(), b.len());
        let differ = a.chunks(4).zip(b.chunks(4)).filter(|(p, q)| p != q).count();
        if differ > 0 && std::env::var("TERRANE_DUMP").is_ok() {
            terrane::render::write_png("/tmp/edit_mem.png", &a, W, H).unwrap();
            terrane::render::write_png("/tmp/edit_st.png", &b, W, H).unwrap();
        }
        assert_eq!(differ, 0, "{differ} pixels differ ({fs:?})");
        (b, fs)
    };
    let (before, _) = draw(&mut t, &terrain, &mut mem);
    let b = terrane::terrain::Brush {
        kind: terrane::terrain::BrushKind::Raise,
        center: glam::DVec2::new(2000.0, 2000.0),
        radius: 300.0,
        strength: 120.0,
    };
    let rect = terrain.apply_brush(&b).unwrap().unwrap();
    mem.renderer
        .update_heights(&mem.ctx.queue, &terrain.heightfield().unwrap(), rect)
        .unwrap();
    assert_eq!(t.apply_brush(&b).unwrap(), Some(rect));
    let (after, fs) = draw(&mut t, &terrain, &mut mem);
    assert!(fs.page_uploads > 0, "{fs:?}");
    assert_ne!(before, after, "the raised hill shows");
    let _ = std::fs::remove_file(&path);
}
