//! A headless Bevy app (no window: the camera draws into an image, read back with
//! Bevy's screenshot) with Terrane's plugin, for the plugin's tests. Run one test at a
//! time (`--test-threads=1`): each app owns a GPU device.
#![allow(dead_code)]

use bevy::app::PluginsState;
use bevy::camera::{Projection, RenderTarget};
use bevy::core_pipeline::tonemapping::Tonemapping;
use bevy::log::LogPlugin;
use bevy::picking::mesh_picking::MeshPickingPlugin;
use bevy::prelude::*;
use bevy::render::render_resource::{TextureFormat, TextureUsages};
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured};
use bevy::render::view::Msaa;
use bevy::window::ExitCondition;
use bevy::winit::WinitPlugin;
use std::sync::{Arc, Mutex};
use terrane_bevy::{TerrainSettings, TerrainSource, TerranePlugin, TileMapPlugin};

/// Whether a GPU adapter exists (Terrane's own probe: Vulkan first, lavapipe in CI).
/// Without one, print why and return `false`, or panic under `TERRANE_REQUIRE_GPU=1`.
pub fn have_gpu() -> bool {
    match terrane::render::GpuContext::headless(true) {
        Ok(_) => true,
        Err(e) => {
            if std::env::var("TERRANE_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("TERRANE_REQUIRE_GPU=1 but no GPU adapter: {e}");
            }
            eprintln!("skipping: no GPU adapter ({e})");
            false
        }
    }
}

/// The tests' terrain: `size²` samples 4 m apart, 300 m of relief.
pub fn hills(size: u32, seed: u64) -> terrane::heightfield::Heightfield {
    terrane::heightfield::Heightfield::generate(&terrane::heightfield::GenerateParams {
        spacing: 4.0,
        amplitude: 300.0,
        feature_size: 1500.0,
        ..terrane::heightfield::GenerateParams::new(size, size, seed)
    })
    .unwrap()
}

/// The clear colour (magenta: never a terrain colour).
pub const CLEAR: [u8; 3] = [255, 0, 255];

/// A headless Bevy app (no window opens) with Terrane's plugins, ready to update.
pub fn headless_app() -> App {
    let mut app = App::new();
    app.add_plugins(
        DefaultPlugins
            // A primary window entity that never opens (no winit): Bevy's picking
            // only maps pointers to cameras when one exists.
            .set(WindowPlugin {
                primary_window: Some(Window::default()),
                exit_condition: ExitCondition::DontExit,
                ..default()
            })
            .disable::<WinitPlugin>()
            .disable::<LogPlugin>(),
    )
    .add_plugins((TerranePlugin, TileMapPlugin, MeshPickingPlugin))
    .insert_resource(ClearColor(Color::srgb_u8(CLEAR[0], CLEAR[1], CLEAR[2])));
    while app.plugins_state() == PluginsState::Adding {
        bevy::tasks::tick_global_task_pools_on_main_thread();
    }
    app.finish();
    app.cleanup();
    app
}

/// A `w × h` RGBA8 sRGB image a camera can draw into and a screenshot can read.
pub fn image_target(app: &mut App, w: u32, h: u32) -> Handle<Image> {
    let mut img = Image::new_target_texture(w, h, TextureFormat::Rgba8UnormSrgb, None);
    img.texture_descriptor.usage |= TextureUsages::COPY_SRC;
    app.world_mut().resource_mut::<Assets<Image>>().add(img)
}

/// Draw frames until a screenshot of `target` comes back: RGBA8 (sRGB) rows, top to
/// bottom.
pub fn capture(app: &mut App, target: &Handle<Image>) -> Vec<u8> {
    let got: Arc<Mutex<Option<Vec<u8>>>> = Arc::default();
    let sink = got.clone();
    app.world_mut()
        .spawn(Screenshot::image(target.clone()))
        .observe(move |shot: On<ScreenshotCaptured>| {
            let img = shot
                .image
                .clone()
                .try_into_dynamic()
                .expect("an RGBA8 image");
            *sink.lock().unwrap() = Some(img.to_rgba8().into_raw());
        });
    for _ in 0..30 {
        app.update();
        if let Some(px) = got.lock().unwrap().take() {
            return px;
        }
    }
    panic!("no screenshot after 30 frames");
}

/// A headless app with the plugin, a terrain and a camera drawing into a `w × h` image.
pub struct Harness {
    pub app: App,
    pub terrain: Entity,
    pub camera: Entity,
    pub target: Handle<Image>,
    pub w: u32,
    pub h: u32,
}

impl Harness {
    /// The app over `source`, its camera at `transform` with vertical FOV `fov` (rad),
    /// near/far planes (m).
    pub fn new(
        source: TerrainSource,
        settings: TerrainSettings,
        transform: Transform,
        proj: PerspectiveProjection,
        (w, h): (u32, u32),
    ) -> Self {
        let mut app = headless_app();
        let target = image_target(&mut app, w, h);
        let camera = app
            .world_mut()
            .spawn((
                Camera3d::default(),
                RenderTarget::Image(target.clone().into()),
                Projection::Perspective(proj),
                Msaa::Off,
                Tonemapping::None,
                transform,
            ))
            .id();
        let terrain = app.world_mut().spawn((source, settings)).id();
        // A sun with shadows (the coverage tests do not depend on it; a person looking
        // at the saved images does).
        app.world_mut().spawn((
            DirectionalLight {
                illuminance: 10_000.0,
                shadow_maps_enabled: true,
                ..default()
            },
            Transform::from_xyz(1.0, 0.6, 0.8).looking_at(Vec3::ZERO, Vec3::Y),
        ));
        Self {
            app,
            terrain,
            camera,
            target,
            w,
            h,
        }
    }

    /// Run `n` frames.
    pub fn frames(&mut self, n: u32) {
        for _ in 0..n {
            self.app.update();
        }
    }

    /// Draw frames until a screenshot of the camera's image comes back.
    pub fn capture(&mut self) -> Vec<u8> {
        capture(&mut self.app, &self.target)
    }
}

/// Which pixels are not the clear colour (within `tol` per channel).
pub fn mask_not(rgba: &[u8], clear: [u8; 3], tol: u8) -> Vec<bool> {
    rgba.chunks_exact(4)
        .map(|p| (0..3).any(|i| p[i].abs_diff(clear[i]) > tol))
        .collect()
}

/// Intersection over union of two pixel masks (1 when both are empty).
pub fn iou(a: &[bool], b: &[bool]) -> f64 {
    assert_eq!(a.len(), b.len());
    let i = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
    let u = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
    if u == 0 {
        1.0
    } else {
        i as f64 / u as f64
    }
}

/// Write an RGBA8 image for a person to look at (under `target/terrane_bevy_tests`).
pub fn save(name: &str, rgba: &[u8], w: u32, h: u32) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/terrane_bevy_tests");
    std::fs::create_dir_all(&dir).unwrap();
    image::RgbaImage::from_raw(w, h, rgba.to_vec())
        .unwrap()
        .save(dir.join(name))
        .unwrap();
}
