//! Whole frames, GPU included, on whatever adapter there is (lavapipe on this project's
//! machines): Terrane's own renderer (`HeadlessRenderer`, the game look: material
//! layers, sky, fog, light-page shadows and ambient occlusion) against a headless Bevy
//! app with `TerranePlugin` (material layers lit by Bevy's PBR, a directional light
//! with 4 shadow cascades the terrain is drawn into, distance fog), along the same
//! `bench lod` flyover over the same 1025² terrain into a 640×360 image. Each frame is
//! waited for (the core's `render` reads the image back; the Bevy app's device is
//! polled until idle), so a frame's time is its latency: frames per second = 1000 /
//! ms. Rounds alternate the two, one after the other; medians and spreads over the
//! rounds, and the ratio. The answer is checked first: on every camera both draw the
//! same number of instances.
//!
//! `cargo bench -p terrane_bevy --bench gpu_frame` (5 rounds of 32 frames);
//! under `cargo test --bench gpu_frame` one round of 4 frames, as a check that it runs.

#[path = "../tests/common/mod.rs"]
mod common;

use bevy::camera::{Projection, RenderTarget};
use bevy::core_pipeline::tonemapping::Tonemapping;
use bevy::light::CascadeShadowConfigBuilder;
use bevy::pbr::{DistanceFog, FogFalloff};
use bevy::prelude::*;
use bevy::render::render_resource::PollType;
use bevy::render::renderer::RenderDevice;
use bevy::render::view::Msaa;
use bevy::render::RenderApp;
use std::sync::Arc;
use std::time::Instant;
use terrane::bench::flyover_path;
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::render::{GpuContext, HeadlessRenderer, RenderSettings};
use terrane::terrain::{LodSelection, Terrain};
use terrane_bevy::{TerrainFrameStats, TerrainSettings, TerrainSource};

const W: u32 = 640;
const H: u32 = 360;

fn heightfield() -> Heightfield {
    Heightfield::generate(&GenerateParams {
        spacing: 4.0,
        amplitude: 300.0,
        feature_size: 1500.0,
        ..GenerateParams::new(1025, 1025, 3)
    })
    .unwrap()
}

fn place(app: &mut App, cam: Entity, c: &terrane::Camera) {
    let p = c.position;
    let q = c.orientation;
    *app.world_mut().get_mut::<Transform>(cam).unwrap() = Transform {
        translation: Vec3::new(p.x as f32, p.y as f32, p.z as f32),
        rotation: Quat::from_xyzw(q.x, q.y, q.z, q.w),
        ..default()
    };
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let (rounds, frames) = if full { (5, 32) } else { (1, 4) };
    if !common::have_gpu() {
        return;
    }
    let hf = heightfield();
    let settings = TerrainSettings::default();
    let cams = flyover_path(&hf, frames, glam::UVec2::new(W, H), 1.0, 20_000.0, 1);

    // Terrane's renderer.
    let tree = terrane::terrain::QuadTree::build(&hf, settings.stream.leaf_size).unwrap();
    let mut t = Terrain::resident(hf.clone(), tree, &settings.stream).unwrap();
    let ctx = GpuContext::headless(true).unwrap();
    let adapter = ctx.adapter_name();
    let mut r = HeadlessRenderer::new(ctx, &t, W, H).unwrap();
    let look = RenderSettings::default();
    let mut sel = LodSelection::default();

    // The Bevy app.
    let mut app = common::headless_app();
    let target = common::image_target(&mut app, W, H);
    let cam = app
        .world_mut()
        .spawn((
            Camera3d::default(),
            RenderTarget::Image(target.into()),
            Projection::Perspective(PerspectiveProjection {
                fov: 1.0,
                near: cams[0].near,
                far: cams[0].far,
                ..default()
            }),
            Msaa::Off,
            Tonemapping::None,
            DistanceFog {
                falloff: FogFalloff::from_visibility(20_000.0),
                ..default()
            },
        ))
        .id();
    let terrain = app
        .world_mut()
        .spawn((
            TerrainSource::Heightfield(Arc::new(hf.clone())),
            settings.clone(),
        ))
        .id();
    app.world_mut().spawn((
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
    let wait = |app: &App| {
        app.sub_app(RenderApp)
            .world()
            .resource::<RenderDevice>()
            .poll(PollType::wait_indefinitely())
            .unwrap();
    };

    // The check: the same instances on every camera.
    for (i, c) in cams.iter().enumerate() {
        t.frame(c, &settings.lod, &mut sel).unwrap();
        let (_, fs) = r.render(c, &sel, &look, &[]).unwrap();
        place(&mut app, cam, c);
        app.update();
        wait(&app);
        let got = app
            .world()
            .get::<TerrainFrameStats>(terrain)
            .unwrap()
            .instances;
        assert_eq!(
            got, fs.instances,
            "camera {i}: plugin {got} instances, core {}",
            fs.instances
        );
    }

    let (mut core_ms, mut bevy_ms, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
    for round in 0..rounds {
        let t0 = Instant::now();
        for c in &cams {
            t.frame(c, &settings.lod, &mut sel).unwrap();
            r.render(c, &sel, &look, &[]).unwrap();
        }
        let core = t0.elapsed().as_secs_f64() * 1e3 / cams.len() as f64;
        let t0 = Instant::now();
        for c in &cams {
            place(&mut app, cam, c);
            app.update();
            wait(&app);
        }
        let bevy = t0.elapsed().as_secs_f64() * 1e3 / cams.len() as f64;
        println!("round {round}: core {core:.1} ms/frame, plugin {bevy:.1} ms/frame");
        core_ms.push(core);
        bevy_ms.push(bevy);
        ratio.push(bevy / core);
    }
    let spread = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(0.0, f64::max);
        (lo, hi)
    };
    let (cl, ch) = spread(&core_ms);
    let (bl, bh) = spread(&bevy_ms);
    let (rl, rh) = spread(&ratio);
    println!(
        "{adapter}, {W}×{H}, {} frames × {rounds} rounds:\n  core   {:.1} ms/frame [{cl:.1}–{ch:.1}] ({:.1} fps)\n  plugin {:.1} ms/frame [{bl:.1}–{bh:.1}] ({:.1} fps)\n  plugin / core {:.2} [{rl:.2}–{rh:.2}]",
        cams.len(),
        median(&mut core_ms.clone()),
        1000.0 / median(&mut core_ms.clone()),
        median(&mut bevy_ms.clone()),
        1000.0 / median(&mut bevy_ms.clone()),
        median(&mut ratio),
    );
}
