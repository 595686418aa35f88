//! The plugin's drawing against Terrane's own renderer: the same terrain and camera
//! cover the same pixels, and Bevy meshes meet the terrain where Terrane's depth says.
//! On lavapipe under CI; without an adapter the tests print why and pass, unless
//! `TERRANE_REQUIRE_GPU=1`.

mod common;
use common::*;

use bevy::prelude::*;
use std::sync::Arc;
use terrane::heightfield::Heightfield;
use terrane::render::{GpuContext, HeadlessRenderer, RenderSettings, ShadeMode};
use terrane::terrain::{LodSelection, Terrain};
use terrane_bevy::{TerrainSettings, TerrainSource};

const W: u32 = 320;
const H: u32 = 180;

fn heightfield() -> Heightfield {
    hills(257, 5)
}

/// A camera at `eye` looking at `at` (1 rad vertical FOV, planes 0.5 m and 5 km): its
/// Bevy transform and projection, and Terrane's camera for them.
fn view(eye: Vec3, at: Vec3) -> (Transform, PerspectiveProjection, terrane::Camera) {
    let tr = Transform::from_translation(eye).looking_at(at, Vec3::Y);
    let proj = PerspectiveProjection {
        fov: 1.0,
        near: 0.5,
        far: 5000.0,
        ..default()
    };
    let cam = terrane_camera(&tr, &proj);
    (tr, proj, cam)
}

/// Terrane's camera for a Bevy camera at `t` (same pose, FOV, planes, viewport).
fn terrane_camera(t: &Transform, p: &PerspectiveProjection) -> terrane::Camera {
    let q = t.rotation;
    terrane::Camera {
        position: glam::DVec3::new(
            t.translation.x as f64,
            t.translation.y as f64,
            t.translation.z as f64,
        ),
        orientation: glam::Quat::from_xyzw(q.x, q.y, q.z, q.w),
        fov_y: p.fov,
        viewport: glam::UVec2::new(W, H),
        near: p.near,
        far: p.far,
    }
}

/// Terrane's own image of `hf` from the camera, and which pixels the terrain covers
/// (alpha: the sky is 0).
fn terrane_image(
    hf: &Heightfield,
    cam: &terrane::Camera,
    s: &TerrainSettings,
) -> (Vec<u8>, Vec<bool>) {
    let tree = terrane::terrain::QuadTree::build(hf, s.stream.leaf_size).unwrap();
    let mut t = Terrain::resident(hf.clone(), tree, &s.stream).unwrap();
    let ctx = GpuContext::headless(true).unwrap();
    let mut r = HeadlessRenderer::new(ctx, &t, W, H).unwrap();
    let mut sel = LodSelection::default();
    t.frame(cam, &s.lod, &mut sel).unwrap();
    // The debug look: a flat sky of the clear colour, so coverage is a colour test.
    let mut settings = RenderSettings {
        mode: ShadeMode::Shaded,
        ..Default::default()
    };
    settings.look.debug = true;
    let (px, _) = r.render(cam, &sel, &settings, &[]).unwrap();
    let c = terrane::render::clear_rgba8();
    let mask = mask_not(&px, [c[0], c[1], c[2]], 1);
    (px, mask)
}

#[test]
fn the_plugin_covers_the_pixels_terranes_renderer_covers() {
    if !have_gpu() {
        return;
    }
    let hf = heightfield();
    // Terrane's debug look hangs no apron from the border.
    let settings = TerrainSettings {
        apron: false,
        ..Default::default()
    };
    let views = [
        (
            Vec3::new(-150.0, 420.0, -150.0),
            Vec3::new(512.0, 80.0, 512.0),
        ),
        (
            Vec3::new(600.0, 500.0, 1300.0),
            Vec3::new(400.0, 0.0, 300.0),
        ),
    ];
    for (i, (eye, at)) in views.into_iter().enumerate() {
        let (tr, proj, cam) = view(eye, at);
        let (ours, ours_mask) = terrane_image(&hf, &cam, &settings);
        let bevy = bevy_frame(&hf, settings.clone(), tr, proj);
        save(&format!("view{i}-bevy.png"), &bevy, W, H);
        save(&format!("view{i}-terrane.png"), &ours, W, H);
        let bevy_mask = mask_not(&bevy, CLEAR, 2);
        let covered = ours_mask.iter().filter(|m| **m).count() as f64 / ours_mask.len() as f64;
        let j = iou(&bevy_mask, &ours_mask);
        if j < 0.99 {
            // Where they differ: red only Bevy, green only Terrane.
            let diff: Vec<u8> = bevy_mask
                .iter()
                .zip(&ours_mask)
                .flat_map(|(b, o)| match (b, o) {
                    (true, false) => [255, 0, 0, 255],
                    (false, true) => [0, 255, 0, 255],
                    (true, true) => [90, 90, 90, 255],
                    _ => [0, 0, 0, 255],
                })
                .collect();
            save(&format!("view{i}-diff.png"), &diff, W, H);
        }
        println!(
            "view {i}: Terrane covers {:.1} % of the frame, IoU {j:.4}",
            covered * 100.0
        );
        assert!(covered > 0.2, "view {i}: the terrain is in view");
        assert!(j >= 0.99, "view {i}: IoU {j:.4} < 0.99");
    }
}

/// The plugin's image of `hf` under `settings` from a camera at `tr` (after 3 frames).
fn bevy_frame(
    hf: &Heightfield,
    settings: TerrainSettings,
    tr: Transform,
    proj: PerspectiveProjection,
) -> Vec<u8> {
    let mut h = Harness::new(
        TerrainSource::Heightfield(Arc::new(hf.clone())),
        settings,
        tr,
        proj,
        (W, H),
    );
    h.frames(3);
    h.capture()
}

/// Terrane's image of `hf` in the albedo view (`LookSettings::albedo`: the material
/// layers unlit) with `s`'s materials and splat maps.
fn terrane_albedo(hf: &Heightfield, cam: &terrane::Camera, s: &TerrainSettings) -> Vec<u8> {
    let tree = terrane::terrain::QuadTree::build(hf, s.stream.leaf_size).unwrap();
    let mut t = Terrain::resident(hf.clone(), tree, &s.stream).unwrap();
    let ctx = GpuContext::headless(true).unwrap();
    let mut r = HeadlessRenderer::new(ctx, &t, W, H).unwrap();
    r.set_materials(s.materials.as_ref().unwrap(), s.splat.as_deref())
        .unwrap();
    let mut sel = LodSelection::default();
    t.frame(cam, &s.lod, &mut sel).unwrap();
    let mut settings = RenderSettings::default();
    settings.look.albedo = true;
    r.render(cam, &sel, &settings, &[]).unwrap().0
}

/// Per-pixel comparison on `mask` less its border: (pixels, pixels with a channel
/// more than `tol` steps off, mean absolute step over the channels).
fn compare(a: &[u8], b: &[u8], mask: &[bool], tol: u8) -> (usize, usize, f64) {
    let (w, h) = (W as usize, H as usize);
    let (mut n, mut off, mut sum) = (0, 0, 0u64);
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let i = y * w + x;
            if ![i - 1, i + 1, i - w, i + w, i].iter().all(|&j| mask[j]) {
                continue;
            }
            n += 1;
            let d: Vec<u8> = (0..3)
                .map(|c| a[i * 4 + c].abs_diff(b[i * 4 + c]))
                .collect();
            off += (d.iter().any(|&v| v > tol)) as usize;
            sum += d.iter().map(|&v| v as u64).sum::<u64>();
        }
    }
    (n, off, sum as f64 / (3 * n.max(1)) as f64)
}

/// The core picker over `hf` (the exact reference for depth, shadows and water).
fn picker_of(hf: &Heightfield) -> terrane::picking::TerrainPicker {
    let t = Terrain::new(hf.clone(), 32).unwrap();
    terrane::picking::TerrainPicker::for_terrain(
        &t,
        terrane::picking::PickerParams::default(),
        64 << 20,
    )
    .unwrap()
}

/// The picker's hit through every pixel centre of `cam` (row by row; `None`: sky).
fn pixel_hits(
    picker: &mut terrane::picking::TerrainPicker,
    cam: &terrane::Camera,
) -> Vec<Option<terrane::picking::PickHit>> {
    let mut out = Vec::with_capacity((W * H) as usize);
    for py in 0..H {
        for px in 0..W {
            let ray = terrane::picking::WorldRay {
                origin: cam.position,
                dir: cam.pixel_ray(px as f32 + 0.5, py as f32 + 0.5),
                t_max: f32::INFINITY,
            };
            out.push(picker.closest_hit(&ray).unwrap());
        }
    }
    out
}

/// Over `pixels`: (both `got` and `want`, only `got`, only `want`).
fn agreement(
    pixels: &[usize],
    got: impl Fn(usize) -> bool,
    want: impl Fn(usize) -> bool,
) -> (usize, usize, usize) {
    let (mut both, mut only_got, mut only_want) = (0, 0, 0);
    for &i in pixels {
        match (got(i), want(i)) {
            (true, true) => both += 1,
            (true, false) => only_got += 1,
            (false, true) => only_want += 1,
            _ => {}
        }
    }
    (both, only_got, only_want)
}

/// The inner pixels (2 from the border) with no pixel of their 5×5 neighbourhood
/// where `other(j)` holds: pixels away from an edge of the reference.
fn away_from(other: impl Fn(usize, usize) -> bool) -> impl Iterator<Item = usize> {
    (2..H - 2)
        .flat_map(move |py| (2..W - 2).map(move |px| (py * W + px) as usize))
        .filter(move |&i| {
            let (px, py) = ((i as u32 % W) as i32, (i as u32 / W) as i32);
            !(-2i32..=2)
                .any(|dy| (-2i32..=2).any(|dx| other(i, ((py + dy) * W as i32 + px + dx) as usize)))
        })
}

/// Terrane's material layers come along: the plugin's albedo (the layers unlit,
/// `TerrainSettings::albedo_only`) equals Terrane's renderer's albedo view
/// (`LookSettings::albedo`) pixel for pixel, within 2 steps per channel on all but
/// 0.5 % of the terrain's inner pixels, for the default rules and for a user splat map;
/// and both differ from the plain colours and from each other, so the comparison sees
/// the layers.
#[test]
fn the_plugin_draws_terranes_material_layers() {
    if !have_gpu() {
        return;
    }
    let hf = heightfield();
    // Splat: left half of the terrain in stripes of rock (layer 2) and dirt (layer 1),
    // the right half left to the rules.
    let img: Vec<[u8; 4]> = (0..64 * 64)
        .map(|i| {
            let (x, y) = (i % 64, i / 64);
            match (x < 32, (y / 6) % 2 == 0) {
                (true, true) => [0, 0, 255, 0],
                (true, false) => [0, 255, 0, 0],
                _ => [0; 4],
            }
        })
        .collect();
    let splat = terrane::look::SplatMap {
        width: 64,
        height: 64,
        images: vec![img],
    };
    let (tr, proj, cam) = view(
        Vec3::new(-150.0, 420.0, -150.0),
        Vec3::new(512.0, 80.0, 512.0),
    );
    let mut images = Vec::new();
    for (case, splat) in [("rules", None), ("splat", Some(Arc::new(splat)))] {
        let settings = TerrainSettings {
            albedo_only: true,
            splat,
            ..Default::default()
        };
        let ours = terrane_albedo(&hf, &cam, &settings);
        let bevy = bevy_frame(&hf, settings.clone(), tr, proj.clone());
        save(&format!("albedo-{case}-bevy.png"), &bevy, W, H);
        save(&format!("albedo-{case}-terrane.png"), &ours, W, H);
        let mask = mask_not(&bevy, CLEAR, 2);
        let (n, off, mean) = compare(&bevy, &ours, &mask, 2);
        println!(
            "{case}: {n} inner terrain pixels, {off} more than 2 steps off ({:.3} %), mean {mean:.3} steps",
            off as f64 * 100.0 / n as f64
        );
        assert!(n > 10_000, "{case}: the terrain is in view ({n} pixels)");
        assert!(
            (off as f64) < n as f64 * 0.005,
            "{case}: {off} of {n} pixels more than 2 steps off"
        );
        images.push((bevy, mask));
    }
    // The plain height-and-slope colours, for contrast.
    let plain = TerrainSettings {
        albedo_only: true,
        materials: None,
        ..Default::default()
    };
    let plain = bevy_frame(&hf, plain, tr, proj);
    let (_, _, vs_plain) = compare(&images[0].0, &plain, &images[0].1, 2);
    let (_, changed, vs_splat) = compare(&images[0].0, &images[1].0, &images[0].1, 8);
    println!("layers against plain colours: mean {vs_plain:.1} steps; splat against rules: {changed} pixels, mean {vs_splat:.1}");
    assert!(vs_plain > 5.0, "the layers change the ground");
    assert!(changed > 5_000, "the splat map changes the ground");
}

/// Depth: a Bevy mesh (an unlit red plane at the terrain's middle height) and the
/// terrain hide each other where Terrane's depth says. The terrain is drawn at full
/// resolution (SSE with a 0.01 px error), so its surface is the heightfield's
/// triangles and the reference is exact: per pixel centre, the plane shows where the
/// ray meets it before the core picker's terrain hit. The tolerance is the contour
/// where the two surfaces cross: at most 0.1 % of the pixels
/// may disagree.
#[test]
fn bevy_meshes_meet_the_terrain_where_terranes_depth_says() {
    if !have_gpu() {
        return;
    }
    let hf = heightfield();
    let (lo, hi) = hf.height_range();
    let level = 0.5 * (lo + hi);
    let settings = TerrainSettings {
        lod: terrane::terrain::LodSettings::sse(0.01, 1 << 20),
        ..Default::default()
    };
    let mut picker = picker_of(&hf);
    let views = [
        (
            Vec3::new(300.0, 700.0, 200.0),
            Vec3::new(520.0, level, 560.0),
        ),
        (Vec3::new(900.0, 450.0, 950.0), Vec3::new(400.0, lo, 300.0)),
    ];
    for (i, (eye, at)) in views.into_iter().enumerate() {
        let (tr, proj, cam) = view(eye, at);
        let mut h = Harness::new(
            TerrainSource::Heightfield(Arc::new(hf.clone())),
            settings.clone(),
            tr,
            proj,
            (W, H),
        );
        {
            let w = h.app.world_mut();
            let mesh = w
                .resource_mut::<Assets<Mesh>>()
                .add(Plane3d::default().mesh().size(4000.0, 4000.0));
            let mat = w
                .resource_mut::<Assets<StandardMaterial>>()
                .add(StandardMaterial {
                    base_color: Color::srgb(1.0, 0.0, 0.0),
                    unlit: true,
                    ..default()
                });
            w.spawn((
                Mesh3d(mesh),
                MeshMaterial3d(mat),
                Transform::from_xyz(512.0, level, 512.0),
            ));
        }
        h.frames(3);
        let bevy = h.capture();
        save(&format!("depth{i}-bevy.png"), &bevy, W, H);
        let plane_bevy: Vec<bool> = bevy
            .chunks_exact(4)
            .map(|p| p[0] > 200 && p[1] < 40 && p[2] < 40)
            .collect();
        let plane_ref: Vec<bool> = pixel_hits(&mut picker, &cam)
            .iter()
            .enumerate()
            .map(|(i, hit)| {
                let d = cam.pixel_ray((i as u32 % W) as f32 + 0.5, (i as u32 / W) as f32 + 0.5);
                let o = cam.position;
                let t_plane = (level as f64 - o.y) / d.y as f64;
                let t_terrain = hit.as_ref().map_or(f64::INFINITY, |h| h.t as f64);
                // The plane is 4 km square around (512, 512).
                let at = o + d.as_dvec3() * t_plane;
                let on_plane = (at.x - 512.0).abs() <= 2000.0 && (at.z - 512.0).abs() <= 2000.0;
                t_plane > 0.0 && on_plane && t_plane < t_terrain
            })
            .collect();
        let differ = plane_bevy
            .iter()
            .zip(&plane_ref)
            .filter(|(a, b)| a != b)
            .count();
        let shown = plane_ref.iter().filter(|p| **p).count();
        let frac = differ as f64 / plane_ref.len() as f64;
        println!(
            "depth view {i}: the plane shows on {shown} of {} pixels; Bevy and Terrane's depth disagree on {differ} ({:.2} %)",
            plane_ref.len(),
            frac * 100.0
        );
        assert!(
            shown > 2000 && shown < plane_ref.len() - 2000,
            "view {i}: both are in view"
        );
        assert!(frac <= 0.001, "view {i}: {differ} pixels disagree");
    }
}

/// A tiled GeoTIFF streamed through small CPU and GPU budgets: a low flight never
/// shows the sky through the terrain (coarser resident pages stand in for pages not
/// loaded yet, with skirts), and the budgets were small enough to matter.
#[test]
fn a_streamed_file_shows_no_sky_through_the_terrain() {
    if !have_gpu() {
        return;
    }
    let hf = hills(1025, 7);
    let dir = std::env::temp_dir().join(format!("terrane-bevy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("stream.tif");
    let src = terrane::stream::MemorySource::new(Arc::new(hf.clone()), 128).unwrap();
    terrane::stream::write_cog(&src, &path, &terrane::stream::CogOptions::default()).unwrap();
    let page = 128 * 128 * 4;
    let settings = TerrainSettings {
        stream: terrane::terrain::StreamOptions {
            leaf_size: 16,
            cache: terrane::stream::PageCacheOptions {
                budget_bytes: 48 * page,
                pinned_tiles_per_level: 16,
                ..Default::default()
            },
            loads_per_frame: 2,
            ..Default::default()
        },
        atlas_bytes: 24 * page,
        lod: terrane::terrain::LodSettings {
            view_distance: Some(40_000.0),
            ..Default::default()
        },
        ..Default::default()
    };
    let proj = PerspectiveProjection {
        fov: 1.0,
        near: 0.5,
        far: 8000.0,
        ..default()
    };
    let pose = |f: u32| {
        // 60 m per frame across the terrain, 120 m above the ground, looking ahead and
        // down steeply enough that every pixel's ray meets the ground.
        let x = 800.0 + 60.0 * f as f32;
        let z = 900.0 + 40.0 * f as f32;
        let ground = hf.height_triangulated(x, z);
        let eye = Vec3::new(x, ground + 120.0, z);
        let ahead = Vec3::new(60.0, 0.0, 40.0).normalize();
        Transform::from_translation(eye).looking_at(eye + ahead * 40.0 - Vec3::Y * 100.0, Vec3::Y)
    };
    let mut h = Harness::new(TerrainSource::file(&path), settings, pose(0), proj, (W, H));
    // Every frame's stats (captures run several frames).
    #[derive(Resource, Default)]
    struct Totals {
        frames: u32,
        fallback_frames: u32,
        uploads: u64,
        missing: u32,
    }
    h.app.init_resource::<Totals>().add_systems(
        Last,
        |s: Query<&terrane_bevy::TerrainFrameStats>, mut t: ResMut<Totals>| {
            for s in &s {
                t.frames += 1;
                t.fallback_frames += (s.fallback_nodes > 0) as u32;
                t.uploads += s.page_uploads as u64;
                t.missing += s.pages_missing;
            }
        },
    );
    for f in 0..36 {
        *h.app.world_mut().get_mut::<Transform>(h.camera).unwrap() = pose(f);
        let px = h.capture();
        let stats = *h
            .app
            .world()
            .get::<terrane_bevy::TerrainFrameStats>(h.terrain)
            .expect("the file opened and was drawn");
        let sky = mask_not(&px, CLEAR, 2).iter().filter(|m| !**m).count();
        if sky > 0 {
            save("stream-sky.png", &px, W, H);
        }
        assert_eq!(sky, 0, "frame {f}: {sky} sky pixels ({stats:?})");
    }
    let t = h.app.world().resource::<Totals>();
    println!(
        "streamed: {} frames, fallback in {}, {} page uploads, {} pages without a slot",
        t.frames, t.fallback_frames, t.uploads, t.missing
    );
    assert_eq!(t.missing, 0, "every drawn node's pages had a slot");
    assert!(
        t.fallback_frames > 0,
        "the cache budget made frames fall back"
    );
    assert!(t.uploads > 24, "the atlas reused its slots");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Bevy's `DistanceFog` reaches the terrain: with a linear fog that is complete 1 m from
/// the camera, every terrain pixel is the fog's colour.
#[test]
fn distance_fog_covers_the_terrain() {
    if !have_gpu() {
        return;
    }
    let hf = heightfield();
    let (tr, proj, _) = view(
        Vec3::new(600.0, 500.0, 1300.0),
        Vec3::new(400.0, 0.0, 300.0),
    );
    let mut h = Harness::new(
        TerrainSource::Heightfield(Arc::new(hf)),
        TerrainSettings::default(),
        tr,
        proj,
        (W, H),
    );
    h.frames(2);
    let clear = h.capture();
    let fog = [40u8, 200, 90];
    h.app
        .world_mut()
        .entity_mut(h.camera)
        .insert(bevy::pbr::DistanceFog {
            color: Color::srgb_u8(fog[0], fog[1], fog[2]),
            falloff: bevy::pbr::FogFalloff::Linear {
                start: 0.0,
                end: 1.0,
            },
            ..default()
        });
    h.frames(2);
    let fogged = h.capture();
    let terrain = mask_not(&clear, CLEAR, 2);
    let n = terrain.iter().filter(|m| **m).count();
    assert!(n > (W * H / 4) as usize, "the terrain is in view");
    let (mut off, mut unfogged_like) = (0, 0);
    for ((a, b), t) in clear
        .chunks_exact(4)
        .zip(fogged.chunks_exact(4))
        .zip(&terrain)
    {
        if !*t {
            continue;
        }
        off += (0..3).any(|k| b[k].abs_diff(fog[k]) > 2) as usize;
        unfogged_like += (0..3).all(|k| a[k].abs_diff(fog[k]) <= 2) as usize;
    }
    println!("fog: {off} of {n} terrain pixels off the fog colour");
    assert_eq!(off, 0, "every terrain pixel is the fog colour");
    assert!(
        unfogged_like < n / 100,
        "without fog the terrain is not that colour"
    );
}

/// Shadows: the terrain is drawn into Bevy's shadow maps, so it shades itself (and
/// Bevy's meshes) where the sun is blocked. Over two ridges under a low sun (24° up) the plugin's frame
/// with shadow maps is compared with the same frame without: a pixel is in shadow
/// where it lost at least 35 % of its light. The reference is exact: per pixel centre,
/// the core picker's terrain hit, and from there a ray towards the sun that meets the
/// terrain again. Pixels facing the sun at under 8° are left out (unlit either way),
/// and so are pixels within 2 of a reference shadow edge (the shadow map's texels,
/// its filtering and Bevy's depth and normal biases move the edges); there the two
/// shadow masks must agree (IoU ≥ 0.85).
#[test]
fn the_terrain_casts_shadows_where_the_sun_is_blocked() {
    use bevy::light::{CascadeShadowConfigBuilder, DirectionalLightShadowMap};
    if !have_gpu() {
        return;
    }
    // Gentle hills with two ridges 100 m high along Z, the sun low in the east: each
    // ridge throws a shadow about 200 m long to the west.
    let base = heightfield();
    let n = base.width();
    let heights: Vec<f32> = (0..n * n)
        .map(|i| {
            let x = (i % n) as f32 * 4.0;
            let ridge = |c: f32| 100.0 * (-((x - c) / 25.0).powi(2)).exp();
            base.heights()[i as usize] * 0.2 + ridge(450.0) + ridge(850.0)
        })
        .collect();
    let hf = Heightfield::new(n, n, 4.0, glam::DVec3::ZERO, heights).unwrap();
    let settings = TerrainSettings {
        materials: None,
        lod: terrane::terrain::LodSettings::sse(0.5, 1 << 16),
        ..Default::default()
    };
    let sun = Vec3::new(0.9, 0.42, 0.15).normalize();
    let (tr, proj, cam) = view(
        Vec3::new(512.0, 650.0, -100.0),
        Vec3::new(512.0, 0.0, 600.0),
    );
    let mut frames = Vec::new();
    for shadows in [true, false] {
        let mut h = Harness::new(
            TerrainSource::Heightfield(Arc::new(hf.clone())),
            settings.clone(),
            tr,
            proj.clone(),
            (W, H),
        );
        let w = h.app.world_mut();
        w.insert_resource(DirectionalLightShadowMap { size: 4096 });
        let lights: Vec<Entity> = w
            .query_filtered::<Entity, With<DirectionalLight>>()
            .iter(w)
            .collect();
        for e in lights {
            w.entity_mut(e).insert((
                DirectionalLight {
                    illuminance: 10_000.0,
                    shadow_maps_enabled: shadows,
                    ..default()
                },
                Transform::from_translation(sun).looking_at(Vec3::ZERO, Vec3::Y),
                CascadeShadowConfigBuilder {
                    num_cascades: 1,
                    minimum_distance: 0.1,
                    maximum_distance: 3000.0,
                    first_cascade_far_bound: 3000.0,
                    overlap_proportion: 0.2,
                }
                .build(),
            ));
        }
        h.frames(3);
        let px = h.capture();
        save(&format!("shadows-{shadows}.png"), &px, W, H);
        frames.push(px);
    }
    let mut picker = picker_of(&hf);
    let to_sun = glam::Vec3::new(sun.x, sun.y, sun.z);
    let lum = |p: &[u8]| p[0] as f32 * 0.2126 + p[1] as f32 * 0.7152 + p[2] as f32 * 0.0722;
    // The reference: per pixel, None off the terrain or facing away from the sun, else
    // whether the sun is blocked.
    let hits = pixel_hits(&mut picker, &cam);
    let blocked: Vec<Option<bool>> = hits
        .iter()
        .map(|h| {
            let hit = h.as_ref().filter(|hit| hit.normal.dot(to_sun) >= 0.14)?;
            let sun_ray = terrane::picking::WorldRay {
                origin: hit.position + hit.normal.as_dvec3() * 0.05,
                dir: to_sun,
                t_max: f32::INFINITY,
            };
            Some(picker.closest_hit(&sun_ray).unwrap().is_some())
        })
        .collect();
    // Compared where the reference is the same over the pixel's 5×5 neighbourhood (away
    // from shadow edges, which the shadow map's texels and filtering blur).
    let compared: Vec<usize> =
        away_from(|i, j| blocked[i].is_some() && blocked[j] == blocked[i].map(|b| !b))
            .filter(|&i| blocked[i].is_some())
            .collect();
    let counted = compared.len();
    let dark =
        |i: usize| lum(&frames[0][i * 4..i * 4 + 4]) < 0.65 * lum(&frames[1][i * 4..i * 4 + 4]);
    let (both, only_bevy, only_ref) = agreement(&compared, dark, |i| blocked[i] == Some(true));
    let j = both as f64 / (both + only_bevy + only_ref).max(1) as f64;
    println!(
        "shadows: {counted} sunlit-facing terrain pixels away from shadow edges, {} in the terrain's shadow (picker), {} dark in Bevy; IoU {j:.3} ({only_bevy} only Bevy, {only_ref} only the picker)",
        both + only_ref,
        both + only_bevy
    );
    assert!(
        both + only_ref > counted / 20,
        "the view has shadows to find"
    );
    assert!(j >= 0.85, "shadow IoU {j:.3} < 0.85");
}

/// Water: with `TerrainSettings::water` the plugin draws Terrane's water where the
/// view ray crosses the water plane inside the terrain before it meets the ground:
/// the pixels that change against the same frame without water are those (the
/// reference: the core picker's hit below the level, the crossing inside the
/// terrain's extent), away from the shore (2 pixels), with IoU ≥ 0.95.
#[test]
fn water_covers_the_terrain_below_its_level() {
    if !have_gpu() {
        return;
    }
    let hf = heightfield();
    let (lo, hi) = hf.height_range();
    let level = lo + 0.55 * (hi - lo);
    let (tr, proj, cam) = view(
        Vec3::new(1300.0, 550.0, -200.0),
        Vec3::new(600.0, lo, 500.0),
    );
    let mut frames = Vec::new();
    for water in [Some(terrane::look::Water::at(level).unwrap()), None] {
        // Without material layers: Terrane's sand lies within 2 m of the water, so
        // with layers the dry shore changes too.
        let settings = TerrainSettings {
            water,
            materials: None,
            ..Default::default()
        };
        let px = bevy_frame(&hf, settings, tr, proj.clone());
        save(&format!("water-{}.png", water.is_some()), &px, W, H);
        frames.push(px);
    }
    let mut picker = picker_of(&hf);
    let extent = (hf.width() - 1) as f64 * 4.0;
    let wet: Vec<bool> = pixel_hits(&mut picker, &cam)
        .iter()
        .enumerate()
        .map(|(i, h)| {
            let d = cam
                .pixel_ray((i as u32 % W) as f32 + 0.5, (i as u32 / W) as f32 + 0.5)
                .as_dvec3();
            let at = cam.position + d * ((level as f64 - cam.position.y) / d.y);
            let inside = (0.0..=extent).contains(&at.x) && (0.0..=extent).contains(&at.z);
            h.as_ref()
                .is_some_and(|h| h.position.y < level as f64 && inside)
        })
        .collect();
    let compared: Vec<usize> = away_from(|i, j| wet[j] != wet[i]).collect();
    let n_wet = compared.iter().filter(|&&i| wet[i]).count();
    let changed =
        |i: usize| (0..3).any(|c| frames[0][i * 4 + c].abs_diff(frames[1][i * 4 + c]) > 4);
    let (both, only_bevy, only_ref) = agreement(&compared, changed, |i| wet[i]);
    let j = both as f64 / (both + only_bevy + only_ref).max(1) as f64;
    println!("water: {n_wet} wet pixels away from the shore (picker); IoU {j:.4} ({only_bevy} only Bevy, {only_ref} only the picker)");
    assert!(n_wet > 2_000, "the view has water ({n_wet} pixels)");
    assert!(j >= 0.95, "water IoU {j:.4} < 0.95");
}
