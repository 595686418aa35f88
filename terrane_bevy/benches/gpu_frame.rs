//! Whole frames, GPU included, on whatever adapter there is (lavapipe on this project's
//! machines): Terrane's own renderer (`HeadlessRenderer`, the game look: material
//! layers, sky, fog, light-page shadows and ambient occlusion) against a headless Bevy
//! app with `TerranePlugin` (material layers lit by Bevy's PBR, a directional light
//! with 4 shadow cascades the terrain is drawn into, distance fog), along the same
//! `bench lod` flyover over the same 1025² terrain into a 640×360 image. Each frame is
//! waited for (the core's `render` reads the image back; the Bevy app's device is
//! polled until idle), so a frame's time is its latency: frames per second = 1000 /
//! ms. Rounds run the three one after the other (Terrane's renderer, the plugin, the
//! plugin with the sun's shadow maps off); medians and spreads over the rounds, and
//! the ratio. The answer is checked first: on every camera both draw the
//! same number of instances.
//!
//! `cargo bench -p terrane_bevy --bench gpu_frame` (5 rounds of 32 frames);
//! under `cargo test --bench gpu_frame` one round of 4 frames, as a check that it runs.

#[path = "../tests/common/mod.rs"]
mod common;

use bevy::light::CascadeShadowConfigBuilder;
use bevy::pbr::{DistanceFog, FogFalloff};
use bevy::prelude::*;
use bevy::render::render_resource::PollType;
use bevy::render::renderer::RenderDevice;
use bevy::render::RenderApp;
use std::sync::Arc;
use std::time::Instant;
use terrane::bench::flyover_path;
use terrane::heightfield::Heightfield;
use terrane::render::{GpuContext, HeadlessRenderer, RenderSettings};
use terrane::terrain::{LodSelection, Terrain};
use terrane_bevy::{TerrainFrameStats, TerrainSettings, TerrainSource};

const W: u32 = 640;
const H: u32 = 360;

fn place(app: &mut App, cam: Entity, c: &terrane::Camera) {
    let p = c.position;
    let q = c.orientation;
    *app.world_mut().get_mut::<Transform>(cam).unwrap() = Transform {
        translation: Vec3::new(p.x as f32, p.y as f32, p.z as f32),
        rotation: Quat::from_xyzw(q.x, q.y, q.z, q.w),
        ..default()
    };
}

/// A headless Bevy app drawing the terrain into a `W × H` image.
struct BevyFlight {
    h: common::Harness,
}

impl BevyFlight {
    fn new(
        hf: &Heightfield,
        settings: &TerrainSettings,
        cams: &[terrane::Camera],
        shadows: bool,
    ) -> Self {
        let mut h = common::Harness::new(
            TerrainSource::Heightfield(Arc::new(hf.clone())),
            settings.clone(),
            Transform::default(),
            PerspectiveProjection {
                fov: 1.0,
                near: cams[0].near,
                far: cams[0].far,
                ..default()
            },
            (W, H),
        );
        let w = h.app.world_mut();
        w.entity_mut(h.camera).insert(DistanceFog {
            falloff: FogFalloff::from_visibility(20_000.0),
            ..default()
        });
        let sun = w
            .query_filtered::<Entity, With<DirectionalLight>>()
            .single(w)
            .unwrap();
        w.entity_mut(sun).insert((
            DirectionalLight {
                illuminance: 10_000.0,
                shadow_maps_enabled: shadows,
                ..default()
            },
            CascadeShadowConfigBuilder {
                maximum_distance: 3000.0,
                first_cascade_far_bound: 200.0,
                ..default()
            }
            .build(),
        ));
        Self { h }
    }

    /// One frame from `c`, waited for; the instances drawn.
    fn frame(&mut self, c: &terrane::Camera) -> u32 {
        place(&mut self.h.app, self.h.camera, c);
        self.h.app.update();
        self.h
            .app
            .sub_app(RenderApp)
            .world()
            .resource::<RenderDevice>()
            .poll(PollType::wait_indefinitely())
            .unwrap();
        self.h
            .app
            .world()
            .get::<TerrainFrameStats>(self.h.terrain)
            .unwrap()
            .instances
    }

    /// Milliseconds per frame over `cams`.
    fn flight(&mut self, cams: &[terrane::Camera]) -> f64 {
        let t0 = Instant::now();
        for c in cams {
            self.frame(c);
        }
        t0.elapsed().as_secs_f64() * 1e3 / cams.len() as f64
    }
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
    // The `frame` bench's terrain: 4 km, 300 m of relief.
    let hf = common::hills(1025, 3);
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

    // Two Bevy apps: the tests' harness (an image target, a sun) with fog and the
    // example's cascades, the sun's shadow maps on in one and off in the other (what
    // the shadow passes cost). Each is checked, and warmed up, first.
    let mut apps: Vec<BevyFlight> = [true, false]
        .into_iter()
        .map(|shadows| BevyFlight::new(&hf, &settings, &cams, shadows))
        .collect();
    for app in &mut apps {
        for (i, c) in cams.iter().enumerate() {
            t.frame(c, &settings.lod, &mut sel).unwrap();
            let (_, fs) = r.render(c, &sel, &look, &[]).unwrap();
            let got = app.frame(c);
            assert_eq!(
                got, fs.instances,
                "camera {i}: plugin {got} instances, core {}",
                fs.instances
            );
        }
    }
    let (mut core_ms, mut bevy_ms, mut plain_ms, mut ratio) = (vec![], vec![], vec![], vec![]);
    for round in 0..rounds {
        let t0 = Instant::now();
        for c in &cams {
            t.frame(c, &settings.lod, &mut sel).unwrap();
            r.render(c, &sel, &look, &[]).unwrap();
        }
        let core = t0.elapsed().as_secs_f64() * 1e3 / cams.len() as f64;
        let [bevy, plain] = [0, 1].map(|k| apps[k].flight(&cams));
        println!("round {round}: core {core:.1} ms/frame, plugin {bevy:.1}, plugin without shadow maps {plain:.1}");
        core_ms.push(core);
        bevy_ms.push(bevy);
        plain_ms.push(plain);
        ratio.push(bevy / core);
    }
    let spread = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(0.0, f64::max);
        (lo, hi)
    };
    let (cl, ch) = spread(&core_ms);
    let (bl, bh) = spread(&bevy_ms);
    let (pl, ph) = spread(&plain_ms);
    let (rl, rh) = spread(&ratio);
    let (core, bevy, plain) = (
        median(&mut core_ms),
        median(&mut bevy_ms),
        median(&mut plain_ms),
    );
    println!(
        "{adapter}, {W}×{H}, {} frames × {rounds} rounds:\n  core   {core:.1} ms/frame [{cl:.1}–{ch:.1}] ({:.1} fps)\n  plugin {bevy:.1} ms/frame [{bl:.1}–{bh:.1}] ({:.1} fps)\n  plugin without shadow maps {plain:.1} ms/frame [{pl:.1}–{ph:.1}] ({:.1} fps)\n  plugin / core {:.2} [{rl:.2}–{rh:.2}]",
        cams.len(),
        1000.0 / core,
        1000.0 / bevy,
        1000.0 / plain,
        median(&mut ratio),
    );
}
