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
    // The debug look: today's plain shading, unchanged by the game look.
    let shaded = RenderSettings::debug();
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
        .render(cam, &empty, &RenderSettings::debug(), &[])
        .unwrap();
    assert!(rgba.chunks(4).all(|p| p == &rgba[..4]));
    assert_eq!(r.last_coverage(), 0.0);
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

/// Pixels of the last frame no terrain covers (sky, in either look).
fn holes(r: &HeadlessRenderer) -> usize {
    ((1.0 - r.last_coverage()) * (W * H) as f64).round() as usize
}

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
        for rs in [RenderSettings::debug(), RenderSettings::default()] {
            let (rgba, _) = r.render(&cam, &sel, &rs, &[]).unwrap();
            if std::env::var("TERRANE_DUMP").is_ok() {
                let img = image::RgbaImage::from_raw(W, H, rgba.clone()).unwrap();
                img.save(std::env::temp_dir().join(format!("crack{i}.png")))
                    .unwrap();
            }
            let n = holes(&r);
            assert_eq!(n, 0, "view {i}: {n} sky pixels through the terrain");
            if rs.look.debug {
                // The sky colour and the alpha count agree.
                assert_eq!(rgba.chunks(4).filter(|p| *p == sky).count(), 0);
            }
            // Control: without morphing, T-junctions between levels do open (so these
            // views can see a crack when there is one).
            let no_morph = RenderSettings { morph: false, ..rs };
            let (rgba, _) = r.render(&cam, &sel, &no_morph, &[]).unwrap();
            let h = holes(&r);
            if rs.look.debug {
                assert_eq!(rgba.chunks(4).filter(|p| *p == sky).count(), h);
            }
            cracks_without_morph += h;
        }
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
        for rs in [RenderSettings::debug(), RenderSettings::default()] {
            let (rgba, stats) = r.render(&cam, &sel, &rs, &[]).unwrap();
            // The surface and its skirts (and the game look's sky).
            assert_eq!(stats.draw_calls, 2 + !rs.look.debug as u32, "view {i}");
            let h = holes(&r);
            assert_eq!(h, 0, "view {i}: {h} sky pixels through the terrain");
            if rs.look.debug {
                assert_eq!(rgba.chunks(4).filter(|p| *p == sky).count(), 0);
            }
        }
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
    let s = RenderSettings::debug();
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

/// The game look: materials, sky, fog, shadows, water and the faded wireframe, each a
/// golden image, and each one's effect checked against the same frame without it.
#[test]
fn golden_images_of_the_game_look() {
    use terrane::look::{Sun, Water};
    let Some(ctx) = gpu() else { return };
    let t = terrain();
    let cam = golden_camera();
    let sel = t.select(&cam, &LodSettings::default()).unwrap();
    let mut r = HeadlessRenderer::new(ctx, &t, W, H).unwrap();
    let game = RenderSettings::default();
    let (rgba, stats) = r.render(&cam, &sel, &game, &[]).unwrap();
    // Sky, surface, border aprons.
    assert_eq!(stats.draw_calls, 3);
    assert!(stats.light_pages == 0 && !stats.sun_pending, "{stats:?}");
    let cover = r.last_coverage();
    assert!(cover > 0.5, "{cover}");
    check_golden("render_game", &rgba);
    let mean_diff = |a: &[u8], b: &[u8], rows: std::ops::Range<u32>| {
        let (mut s, mut n) = (0u64, 0u64);
        for y in rows {
            for x in 0..W {
                let i = ((y * W + x) * 4) as usize;
                s += (0..3)
                    .map(|c| a[i + c].abs_diff(b[i + c]) as u64)
                    .sum::<u64>();
                n += 1;
            }
        }
        s as f64 / n as f64
    };
    // Materials: the layers change the ground.
    let plain = RenderSettings {
        look: terrane::look::LookSettings {
            materials: false,
            ..game.look
        },
        ..game
    };
    let (no_mat, _) = r.render(&cam, &sel, &plain, &[]).unwrap();
    assert!(mean_diff(&rgba, &no_mat, 0..H) > 5.0);
    // Fog: far terrain (the upper rows of terrain) changes more than near terrain.
    let no_fog = RenderSettings {
        look: terrane::look::LookSettings {
            fog: None,
            ..game.look
        },
        ..game
    };
    // Low over the southern edge, looking along the ground: near at the bottom, the
    // far side (2 km) at the horizon.
    let hf = t.heightfield().unwrap().clone();
    let ground = hf.height_at_world(1024.0, 1980.0);
    let low_cam = camera(DVec3::new(1024.0, ground + 25.0, 1980.0), 0.0, -6.0);
    let low_sel = t.select(&low_cam, &LodSettings::default()).unwrap();
    let (fogged, _) = r.render(&low_cam, &low_sel, &game, &[]).unwrap();
    let (clear, _) = r.render(&low_cam, &low_sel, &no_fog, &[]).unwrap();
    let (far, near) = (
        mean_diff(&fogged, &clear, H * 50 / 100..H * 56 / 100),
        mean_diff(&fogged, &clear, H * 92 / 100..H),
    );
    assert!(far > near * 2.0 && far > 3.0, "fog far {far}, near {near}");
    // Shadows: a low sun darkens the ground behind the hills; off, it does not.
    let low = Sun::new(100.0, 6.0).unwrap();
    let low_sun = RenderSettings {
        look: terrane::look::LookSettings {
            sun: low,
            ..game.look
        },
        ..game
    };
    // Before the relight the frame says the sun is pending (and is shaded with the
    // lit one).
    let (_, pending) = r.render(&cam, &sel, &low_sun, &[]).unwrap();
    assert!(pending.sun_pending);
    r.relight(&t, &low_sun.look).unwrap();
    let (lit, stats) = r.render(&cam, &sel, &low_sun, &[]).unwrap();
    assert!(!stats.sun_pending);
    check_golden("render_game_low_sun", &lit);
    let no_shadows = RenderSettings {
        look: terrane::look::LookSettings {
            shadows: false,
            ..low_sun.look
        },
        ..low_sun
    };
    let (unshadowed, _) = r.render(&cam, &sel, &no_shadows, &[]).unwrap();
    if std::env::var("TERRANE_DUMP").is_ok() {
        terrane::render::write_png("/tmp/unshadowed.png", &unshadowed, W, H).unwrap();
    }
    let darker = lit
        .chunks_exact(4)
        .zip(unshadowed.chunks_exact(4))
        .filter(|(a, b)| {
            let sum = |p: &[u8]| p[..3].iter().map(|&v| v as u32).sum::<u32>();
            (sum(a) as f64) < 0.85 * sum(b) as f64
        })
        .count() as f64
        / (W * H) as f64;
    assert!(darker > 0.02, "shadows darken {darker} of the picture");
    r.relight(&t, &game.look).unwrap();
    // Water: lakes in the valleys (the terrain spans about 0-300 m).
    let [lo, hi] = t.tree().min_max(t.tree().root());
    let wet = RenderSettings {
        look: terrane::look::LookSettings {
            water: Some(Water::at(lo + (hi - lo) * 0.45).unwrap()),
            ..game.look
        },
        ..game
    };
    let (water, _) = r.render(&cam, &sel, &wet, &[]).unwrap();
    assert_eq!(
        r.last_coverage(),
        cover,
        "water lies on the terrain, not the sky"
    );
    let changed = rgba
        .chunks_exact(4)
        .zip(water.chunks_exact(4))
        .filter(|(a, b)| a != b)
        .count() as f64
        / (W * H) as f64;
    assert!(changed > 0.05 && changed < cover, "water changed {changed}");
    check_golden("render_game_water", &water);
    // The faded wireframe: it darkens the distance much less than the debug
    // wireframe, which turns into a solid mass there.
    let wire = RenderSettings {
        wireframe: true,
        ..game
    };
    let (w, _) = r.render(&cam, &sel, &wire, &[]).unwrap();
    check_golden("render_game_wireframe", &w);
    let far_band = H * 38 / 100..H * 50 / 100;
    let far_w = mean_diff(&w, &rgba, far_band.clone());
    assert!(far_w > 1.0, "the wireframe shows ({far_w})");
    let dbg_wire = RenderSettings {
        wireframe: true,
        ..RenderSettings::debug()
    };
    let (dw, _) = r.render(&cam, &sel, &dbg_wire, &[]).unwrap();
    let (dplain, _) = r.render(&cam, &sel, &RenderSettings::debug(), &[]).unwrap();
    let far_d = mean_diff(&dw, &dplain, far_band);
    assert!(far_w < 0.6 * far_d, "faded {far_w}, debug {far_d}");
}

/// From above and outside, the terrain's border hangs an apron down below its lowest
/// height: no sky shows under the edge in the game look, where the debug look (no
/// apron) shows it.
#[test]
fn the_border_never_shows_sky_beneath_it() {
    let Some(ctx) = gpu() else { return };
    let t = terrain();
    let mut r = HeadlessRenderer::new(ctx, &t, W, H).unwrap();
    // South of the terrain, above it, looking north and down at the southern edge.
    let cam = camera(DVec3::new(1024.0, 900.0, 2700.0), 0.0, -35.0);
    let sel = t.select(&cam, &LodSettings::default()).unwrap();
    r.render(&cam, &sel, &RenderSettings::debug(), &[]).unwrap();
    let open = r.last_coverage();
    r.render(&cam, &sel, &RenderSettings::default(), &[])
        .unwrap();
    let apron = r.last_coverage();
    assert!(apron > open + 0.01, "apron {apron}, open {open}");
}
