//! GPU rendering on whatever adapter exists (lavapipe in CI): golden images per debug
//! mode compared with a tolerance, a crack test, and partial height uploads. Without an
//! adapter the tests print why and pass, unless `TERRANE_REQUIRE_GPU=1`, where they fail.
#![cfg(feature = "gpu")]

mod common;
use common::gpu;

use glam::{DVec3, UVec2};
use terrane::debug::node_box_lines;
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::render::{GpuContext, HeadlessRenderer, RenderSettings, ShadeMode};
use terrane::terrain::{Brush, BrushKind, LodSettings, Terrain};
use terrane::Camera;

const W: u32 = 320;
const H: u32 = 180;

fn terrain() -> Terrain {
    let p = GenerateParams {
        spacing: 4.0,
        amplitude: 300.0,
        feature_size: 1500.0,
        ..GenerateParams::new(513, 513, 3)
    };
    Terrain::new(Heightfield::generate(&p).unwrap(), 16).unwrap()
}

fn camera(pos: DVec3, yaw: f32, pitch: f32) -> Camera {
    let mut c = Camera::from_yaw_pitch(pos, yaw.to_radians(), pitch.to_radians());
    c.viewport = UVec2::new(W, H);
    c.far = 6000.0;
    c
}

/// The golden scene: from the south edge, looking north over the terrain.
fn golden_camera() -> Camera {
    camera(DVec3::new(1024.0, 700.0, 2300.0), 0.0, -22.0)
}

/// Compare with `tests/golden/{name}.png` by mean and 99th-percentile difference
/// (rasterisers differ in the last bit of coverage and rounding).
fn check_golden(name: &str, rgba: &[u8]) {
    common::check_golden(
        name,
        W,
        H,
        rgba,
        common::Tolerance::MeanP99 { mean: 1.5, p99: 40 },
    );
}

#[test]
fn golden_images_per_debug_mode() {
    let Some(ctx) = gpu() else { return };
    let t = terrain();
    let cam = golden_camera();
    let sel = t.select(&cam, &LodSettings::default()).unwrap();
    assert!(sel.stats.selected > 10);
    let mut r = HeadlessRenderer::new(ctx, &t, W, H).unwrap();
    let shaded = RenderSettings::default();
    let modes = [
        ("render_shaded", shaded),
        (
            "render_lod",
            RenderSettings {
                mode: ShadeMode::LodColors,
                ..shaded
            },
        ),
        (
            "render_wireframe",
            RenderSettings {
                wireframe: true,
                ..shaded
            },
        ),
    ];
    for (name, s) in modes {
        let (rgba, stats) = r.render(&cam, &sel, &s, &[]).unwrap();
        // One instanced draw for the terrain (two with the wireframe), whatever the
        // number of nodes.
        assert_eq!(stats.draw_calls, 1 + s.wireframe as u32, "{name}");
        assert!(stats.instances as usize >= sel.nodes.len());
        check_golden(name, &rgba);
    }
    // Node boxes as debug lines: one more draw call, and the image changes.
    let mut lines = Vec::new();
    node_box_lines(&sel, t.heightfield().unwrap().extent(), &mut lines);
    let (plain, _) = r.render(&cam, &sel, &shaded, &[]).unwrap();
    let (boxed, stats) = r.render(&cam, &sel, &shaded, &lines).unwrap();
    assert_eq!(stats.draw_calls, 2);
    assert_ne!(plain, boxed);
    assert!(terrane::render::coverage(&plain) > 0.5);
}

/// The sky's pixel value, from a frame with nothing drawn.
fn sky(r: &mut HeadlessRenderer, t: &Terrain, cam: &Camera) -> [u8; 4] {
    let mut empty = t.select(cam, &LodSettings::default()).unwrap();
    empty.nodes.clear();
    let (rgba, _) = r
        .render(cam, &empty, &RenderSettings::default(), &[])
        .unwrap();
    assert!(rgba.chunks(4).all(|p| p == &rgba[..4]));
    let clear = terrane::render::clear_rgba8();
    assert!(rgba[..4].iter().zip(clear).all(|(a, b)| a.abs_diff(b) <= 1));
    assert_eq!(terrane::render::coverage(&rgba), 0.0);
    [rgba[0], rgba[1], rgba[2], rgba[3]]
}

/// Views that see only terrain: low over the middle, looking down steeply enough that
/// every pixel's ray meets it (heights reach ~300 m: cameras 200+ m above the highest
/// ground, the top row of pixels 40° or more below the horizon, the footprint inside
/// the 2048 m terrain). Position, yaw and pitch (degrees).
const CRACK_VIEWS: [(DVec3, f32, f32); 3] = [
    (DVec3::new(1024.0, 500.0, 1200.0), 0.0, -70.0),
    (DVec3::new(900.0, 550.0, 900.0), 40.0, -72.0),
    (DVec3::new(1200.0, 520.0, 1100.0), -70.0, -75.0),
];

#[test]
fn lod_transitions_leave_no_cracks() {
    let Some(ctx) = gpu() else { return };
    let t = terrain();
    let mut r = HeadlessRenderer::new(ctx, &t, W, H).unwrap();
    // Low over the middle, looking down steeply enough that every pixel's ray meets the
    // terrain, with ranges short enough that levels (and their morph zones) change
    // within the view and long enough that the selection does not flag them as too
    // small for clean morphs.
    let settings = LodSettings {
        view_distance: Some(10_000.0),
        lod_ratio: 2.0,
        ..LodSettings::default()
    };
    let sky = {
        let cam = camera(DVec3::new(1024.0, 500.0, 1200.0), 0.0, -70.0);
        sky(&mut r, &t, &cam)
    };
    let mut cracks_without_morph = 0;
    for (i, &(pos, yaw, pitch)) in CRACK_VIEWS.iter().enumerate() {
        let cam = camera(pos, yaw, pitch);
        let sel = t.select(&cam, &settings).unwrap();
        let mut levels: Vec<u8> = sel.nodes.iter().map(|n| n.id.level).collect();
        levels.sort_unstable();
        levels.dedup();
        assert!(levels.len() >= 2, "view {i}: levels {levels:?}");
        // The selection's own precondition for crack-free morphing.
        assert!(!sel.stats.view_distance_too_small, "view {i}");
        let (rgba, _) = r
            .render(&cam, &sel, &RenderSettings::default(), &[])
            .unwrap();
        if std::env::var("TERRANE_DUMP").is_ok() {
            let img = image::RgbaImage::from_raw(W, H, rgba.clone()).unwrap();
            img.save(std::env::temp_dir().join(format!("crack{i}.png")))
                .unwrap();
        }
        let holes = rgba.chunks(4).filter(|p| *p == sky).count();
        assert_eq!(holes, 0, "view {i}: {holes} sky pixels through the terrain");
        // Control: without morphing, T-junctions between levels do open (so these
        // views can see a crack when there is one).
        let no_morph = RenderSettings {
            morph: false,
            ..RenderSettings::default()
        };
        let (rgba, _) = r.render(&cam, &sel, &no_morph, &[]).unwrap();
        cracks_without_morph += rgba.chunks(4).filter(|p| *p == sky).count();
    }
    assert!(
        cracks_without_morph > 0,
        "the views show no crack even without morphing"
    );
}

/// SSE mode does not morph: its level changes are T-junctions, closed by the skirts
/// every non-morphing node hangs down to its lowest sample. Same views as the ranges
/// crack test; no pixel may be the clear colour.
#[test]
fn sse_level_changes_leave_no_cracks() {
    let Some(ctx) = gpu() else { return };
    let t = terrain();
    let mut r = HeadlessRenderer::new(ctx, &t, W, H).unwrap();
    let sky = {
        let cam = camera(DVec3::new(1024.0, 500.0, 1200.0), 0.0, -70.0);
        sky(&mut r, &t, &cam)
    };
    let settings = LodSettings {
        mode: terrane::terrain::LodMode::ScreenSpaceError,
        max_pixel_error: 2.0,
        ..LodSettings::default()
    };
    for (i, &(pos, yaw, pitch)) in CRACK_VIEWS.iter().enumerate() {
        let cam = camera(pos, yaw, pitch);
        let sel = t.select(&cam, &settings).unwrap();
        let mut levels: Vec<u8> = sel.nodes.iter().map(|n| n.id.level).collect();
        levels.sort_unstable();
        levels.dedup();
        assert!(levels.len() >= 2, "view {i}: levels {levels:?}");
        let (rgba, stats) = r
            .render(&cam, &sel, &RenderSettings::default(), &[])
            .unwrap();
        // The surface and its skirts.
        assert_eq!(stats.draw_calls, 2, "view {i}");
        let holes = rgba.chunks(4).filter(|p| *p == sky).count();
        assert_eq!(holes, 0, "view {i}: {holes} sky pixels through the terrain");
    }
}

#[test]
fn edits_upload_only_the_changed_rectangle() {
    let Some(ctx) = gpu() else { return };
    let mut t = terrain();
    let cam = golden_camera();
    let mut r = HeadlessRenderer::new(ctx, &t, W, H).unwrap();
    let sel = t.select(&cam, &LodSettings::default()).unwrap();
    let (before, _) = r
        .render(&cam, &sel, &RenderSettings::default(), &[])
        .unwrap();
    let rect = t
        .apply_brush(&Brush {
            kind: BrushKind::Raise,
            center: glam::DVec2::new(1024.0, 1024.0),
            radius: 120.0,
            strength: 80.0,
        })
        .unwrap()
        .expect("the brush touches the terrain");
    let bytes = r
        .renderer
        .update_heights(&r.ctx.queue, &t.heightfield().unwrap(), rect)
        .unwrap();
    // Every level holds the rectangle's samples at multiples of 2^level.
    let hf = t.heightfield().unwrap();
    let (x1, z1) = (rect.x1.min(hf.width() - 1), rect.z1.min(hf.depth() - 1));
    let expected: u64 = (0..terrane::stream::SourceInfo::new(
        hf.width(),
        hf.depth(),
        terrane::render::IN_MEMORY_PAGE,
        1.0,
        glam::DVec3::ZERO,
    )
    .unwrap()
    .levels
    .len() as u32)
        .map(|l| {
            let n = |a: u32, b: u32| ((b >> l) + 1).saturating_sub(a.div_ceil(1 << l)) as u64;
            n(rect.x0, x1) * n(rect.z0, z1) * 4
        })
        .sum();
    assert!(expected > rect.sample_count() * 4);
    assert_eq!(bytes, expected);
    assert!(
        bytes
            < (t.heightfield().unwrap().width() * t.heightfield().unwrap().depth() * 4) as u64 / 10
    );
    let sel = t.select(&cam, &LodSettings::default()).unwrap();
    let (after, _) = r
        .render(&cam, &sel, &RenderSettings::default(), &[])
        .unwrap();
    assert_ne!(before, after, "the raised hill shows");
    // A fresh renderer over the edited terrain draws the same frame.
    let ctx = GpuContext::headless(true).unwrap();
    let mut fresh = HeadlessRenderer::new(ctx, &t, W, H).unwrap();
    let (again, _) = fresh
        .render(&cam, &sel, &RenderSettings::default(), &[])
        .unwrap();
    assert_eq!(after, again);
}

/// Props on the terrain: the golden image, one draw call per non-empty (type, LOD)
/// list, and the props change the picture only where they are.
#[test]
fn golden_props() {
    use terrane::props::{PropDrawList, PropField, PropParams};
    let Some(ctx) = gpu() else { return };
    let mut t = terrain();
    let hf = t.heightfield().unwrap().clone();
    let (x, z) = (1024.0, 1500.0);
    let ground = hf.height_at_world(x, z);
    let cam = camera(DVec3::new(x, ground + 35.0, z), 0.3, -8.0);
    let sel = t.select(&cam, &LodSettings::default()).unwrap();
    let mut props = PropField::new(PropParams::default(), &t).unwrap();
    props.generate_all(&mut t).unwrap();
    let f = terrane::math::Frustum::from_view_projection(cam.view_projection(hf.origin()));
    let mut lists = PropDrawList::default();
    let st = props.cull(&f, cam.local_position(hf.origin()), &mut lists);
    let per_lod = st.drawn;
    assert!(
        per_lod.iter().all(|&n| n > 0),
        "every LOD drawn: {per_lod:?}"
    );
    let mut r = HeadlessRenderer::new(ctx, &t, W, H).unwrap();
    let s = RenderSettings::default();
    let (plain, _) = r.render(&cam, &sel, &s, &[]).unwrap();
    r.enable_props(&props.params().types).unwrap();
    let ps = r.prepare_props(&cam, hf.origin(), &s, &lists).unwrap();
    let lists_drawn = lists
        .lists
        .iter()
        .flatten()
        .filter(|l| !l.is_empty())
        .count() as u32;
    assert_eq!(ps.draw_calls, lists_drawn);
    assert!(ps.draw_calls <= 9);
    assert_eq!(ps.instances.iter().sum::<u32>() as usize, lists.len());
    let (with, _) = r.render(&cam, &sel, &s, &[]).unwrap();
    let changed = plain
        .chunks_exact(4)
        .zip(with.chunks_exact(4))
        .filter(|(a, b)| a != b)
        .count();
    let frac = changed as f64 / (W * H) as f64;
    assert!(
        frac > 0.02 && frac < 0.9,
        "props changed {frac} of the picture"
    );
    check_golden("render_props", &with);
}
