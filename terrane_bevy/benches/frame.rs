//! The plugin's CPU work per frame against Terrane's core doing the same work, along
//! the `terrane bench lod` flyover (64 cameras, 1280×720) over a 1025² terrain (4 km,
//! CDLOD ranges):
//!
//! * `core`: `Terrain::frame` (selection and residency), `place_pages` (atlas slots,
//!   uploads handed to a callback that drops them) and `drawn_instances`: the CPU half
//!   of Terrane's own renderer's frame, before its GPU calls;
//! * `plugin`: one `App::update()` of a Bevy app with `TerranePlugin` and no renderer
//!   (`MinimalPlugins`, transforms) per camera: the same work, plus Bevy's schedule, the
//!   conversions and the frame handed to the render world.
//!
//! Both make the same number of instances for every camera (checked before timing).
//! Each iteration runs all 64 cameras: divide by 64 for one frame.

use bevy::camera::Projection;
use bevy::prelude::*;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::sync::Arc;
use terrane::bench::flyover_path;
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::stream::PageAtlas;
use terrane::terrain::draw::{atlas_slots, drawn_instances, place_pages, PatchParams};
use terrane::terrain::{LodSelection, QuadTree, Terrain};
use terrane_bevy::{TerrainFrameStats, TerrainSettings, TerrainSource, TerranePlugin};

const CAMERAS: usize = 64;

fn heightfield() -> Heightfield {
    Heightfield::generate(&GenerateParams {
        spacing: 4.0,
        amplitude: 300.0,
        feature_size: 1500.0,
        ..GenerateParams::new(1025, 1025, 3)
    })
    .unwrap()
}

/// The core's frame loop over one terrain, as the renderer runs it.
struct CoreLoop {
    t: Terrain,
    atlas: PageAtlas,
    drawn: LodSelection,
    list: Vec<terrane::stream::TileKey>,
    instances: Vec<terrane::terrain::draw::PatchInstance>,
    settings: TerrainSettings,
}

impl CoreLoop {
    fn new(hf: &Heightfield, settings: &TerrainSettings) -> Self {
        let tree = QuadTree::build(hf, settings.stream.leaf_size).unwrap();
        let t = Terrain::resident(hf.clone(), tree, &settings.stream).unwrap();
        let info = t.cache().source().info().clone();
        let slots = atlas_slots(&info, settings.atlas_bytes).unwrap();
        Self {
            atlas: PageAtlas::new(&info, slots),
            t,
            drawn: LodSelection::default(),
            list: Vec::new(),
            instances: Vec::new(),
            settings: settings.clone(),
        }
    }

    fn frame(&mut self, cam: &terrane::Camera) -> usize {
        self.t
            .frame(cam, &self.settings.lod, &mut self.drawn)
            .unwrap();
        let placed = place_pages(
            &mut self.atlas,
            &mut self.t,
            &self.drawn,
            &mut self.list,
            |_, _, _, _| {},
        );
        let params = PatchParams::of(&self.t, self.settings.apron);
        let fallback = self.t.fallback_error() > 0.0;
        drawn_instances(
            &self.t,
            &self.atlas,
            &self.drawn.nodes,
            &placed,
            &params,
            fallback,
            &mut self.instances,
        );
        self.instances.len()
    }
}

/// A Bevy app with the plugin and no renderer, over the same terrain.
fn plugin_app(hf: &Heightfield, settings: &TerrainSettings) -> (App, Entity, Entity) {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        bevy::transform::TransformPlugin,
        TerranePlugin,
    ));
    let terrain = app
        .world_mut()
        .spawn((
            TerrainSource::Heightfield(Arc::new(hf.clone())),
            settings.clone(),
        ))
        .id();
    let cam = app
        .world_mut()
        .spawn((Camera3d::default(), Transform::default()))
        .id();
    app.update();
    (app, terrain, cam)
}

/// Point the app's camera like `c` (the terrain's origin is the world origin).
fn place(app: &mut App, cam: Entity, c: &terrane::Camera) {
    let w = app.world_mut();
    let p = c.position;
    let q = c.orientation;
    *w.get_mut::<Transform>(cam).unwrap() = Transform {
        translation: Vec3::new(p.x as f32, p.y as f32, p.z as f32),
        rotation: Quat::from_xyzw(q.x, q.y, q.z, q.w),
        ..default()
    };
    *w.get_mut::<Projection>(cam).unwrap() = Projection::Perspective(PerspectiveProjection {
        fov: c.fov_y,
        near: c.near,
        far: c.far,
        ..default()
    });
}

fn frame(c: &mut Criterion) {
    let hf = heightfield();
    // Without a render target Bevy's camera has no size: the plugin assumes 1280×720.
    let cams = flyover_path(&hf, CAMERAS, glam::UVec2::new(1280, 720), 1.0, 20_000.0, 1);
    let settings = TerrainSettings::default();
    let mut core = CoreLoop::new(&hf, &settings);
    let (mut app, terrain, cam) = plugin_app(&hf, &settings);
    // The work check: the same instances on every camera.
    let mut seeing = 0;
    for (i, c) in cams.iter().enumerate() {
        let want = core.frame(c);
        place(&mut app, cam, c);
        app.update();
        let got = app
            .world()
            .get::<TerrainFrameStats>(terrain)
            .expect("the plugin drew a frame")
            .instances as usize;
        assert_eq!(got, want, "camera {i}: plugin {got} instances, core {want}");
        seeing += (want > 0) as usize;
    }
    assert!(
        seeing >= CAMERAS / 2,
        "{seeing} of {CAMERAS} cameras see the terrain"
    );
    let mut g = c.benchmark_group("terrain_frame");
    g.throughput(Throughput::Elements(cams.len() as u64));
    g.bench_function("core", |b| {
        b.iter(|| {
            let mut n = 0;
            for c in &cams {
                n += core.frame(c);
            }
            n
        })
    });
    g.bench_function("plugin", |b| {
        b.iter(|| {
            for c in &cams {
                place(&mut app, cam, c);
                app.update();
            }
        })
    });
    g.finish();
}

criterion_group!(benches, frame);
criterion_main!(benches);
