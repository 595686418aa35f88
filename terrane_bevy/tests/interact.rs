//! Picking, gameplay queries and editing through the plugin, against Terrane's core:
//! 200 pointers' hits equal the core picker's on the same rays and are ordered against
//! Bevy's mesh picking by distance; `TerrainQuery` heights equal the heightfield's
//! triangulated surface; a brush changes the drawn image and undo restores it bit for
//! bit. Headless Bevy on whatever adapter exists (lavapipe in CI); without one the
//! tests print why and pass, unless `TERRANE_REQUIRE_GPU=1`.

mod common;
use common::*;

use bevy::asset::uuid::Uuid;
use bevy::camera::NormalizedRenderTarget;
use bevy::ecs::system::RunSystemOnce;
use bevy::picking::backend::ray::RayMap;
use bevy::picking::hover::HoverMap;
use bevy::picking::pointer::{Location, PointerId, PointerLocation};
use bevy::prelude::*;
use std::sync::Arc;
use terrane::heightfield::Heightfield;
use terrane::picking::{PickerParams, TerrainPicker, WorldRay};
use terrane::rng::SplitMix64;
use terrane::terrain::{Brush, BrushKind, Terrain};
use terrane_bevy::{TerrainEdit, TerrainSettings, TerrainSource, TerrainState};

const W: u32 = 320;
const H: u32 = 180;

fn heightfield() -> Heightfield {
    hills(257, 9)
}

fn proj() -> PerspectiveProjection {
    PerspectiveProjection {
        fov: 1.0,
        near: 0.5,
        far: 5000.0,
        ..default()
    }
}

fn harness(hf: &Heightfield, eye: Vec3, at: Vec3) -> Harness {
    let mut h = Harness::new(
        TerrainSource::Heightfield(Arc::new(hf.clone())),
        TerrainSettings::default(),
        Transform::from_translation(eye).looking_at(at, Vec3::Y),
        proj(),
        (W, H),
    );
    h.frames(2);
    h
}

/// FNV-1a of the terrain's heights (bit patterns).
fn heights_hash(h: &mut Harness) -> u64 {
    let e = h.terrain;
    let state = h
        .app
        .world()
        .get::<TerrainState>(e)
        .expect("the terrain opened");
    let core = state.lock();
    let hf = core.terrain.heightfield().expect("resident");
    hf.heights().iter().fold(0xcbf2_9ce4_8422_2325u64, |a, v| {
        (a ^ v.to_bits() as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

#[test]
fn picking_hits_equal_the_core_pickers_and_meshes_in_front_win() {
    if !have_gpu() {
        return;
    }
    let hf = heightfield();
    let mut h = harness(
        &hf,
        Vec3::new(200.0, 520.0, 150.0),
        Vec3::new(600.0, 60.0, 640.0),
    );
    // A Bevy cube half in the ground in the middle of the view: pointers over it hit
    // the cube (nearer) or the terrain (where the terrain hides the cube).
    let ground = hf.height_triangulated(600.0, 640.0);
    let cube = {
        let w = h.app.world_mut();
        let mesh = w
            .resource_mut::<Assets<Mesh>>()
            .add(Cuboid::new(160.0, 160.0, 160.0));
        let mat = w
            .resource_mut::<Assets<StandardMaterial>>()
            .add(Color::srgb(0.8, 0.2, 0.1));
        w.spawn((
            Mesh3d(mesh),
            MeshMaterial3d(mat),
            Transform::from_xyz(600.0, ground, 640.0),
        ))
        .id()
    };
    h.frames(1);
    let mut rng = SplitMix64::new(5);
    let target = NormalizedRenderTarget::Image(h.target.clone().into());
    let pointers: Vec<PointerId> = (0..200)
        .map(|i| {
            let id = PointerId::Custom(Uuid::from_u64_pair(rng.next_u64(), rng.next_u64()));
            // A quarter around the cube (at the centre of the view), the rest anywhere.
            let position = if i % 4 == 0 {
                Vec2::new(
                    rng.range_f32(W as f32 / 2.0 - 25.0, W as f32 / 2.0 + 25.0),
                    rng.range_f32(H as f32 / 2.0 - 25.0, H as f32 / 2.0 + 25.0),
                )
            } else {
                Vec2::new(rng.range_f32(0.0, W as f32), rng.range_f32(0.0, H as f32))
            };
            h.app.world_mut().spawn((
                id,
                PointerLocation::new(Location {
                    target: target.clone(),
                    position,
                }),
            ));
            id
        })
        .collect();
    h.frames(1);
    let rays: Vec<(PointerId, Ray3d)> = {
        let map = h.app.world().resource::<RayMap>();
        pointers
            .iter()
            .map(|p| {
                let (_, r) = map
                    .iter()
                    .find(|(id, _)| id.pointer == *p)
                    .expect("every pointer has a ray");
                (*p, *r)
            })
            .collect()
    };
    let hover = h.app.world().resource::<HoverMap>().0.clone();
    // The core picker over the same heights.
    let t = Terrain::new(hf.clone(), 32).unwrap();
    let mut picker = TerrainPicker::for_terrain(&t, PickerParams::default(), 64 << 20).unwrap();
    let (mut terrain_hits, mut cube_hits, mut misses) = (0, 0, 0);
    for (p, ray) in &rays {
        let d = ray.direction.as_vec3();
        let wr = WorldRay {
            origin: ray.origin.as_dvec3_t(),
            dir: (d / d.length()).as_vec3_t(),
            t_max: f32::INFINITY,
        };
        let want = picker.closest_hit(&wr).unwrap();
        let hovered = hover.get(p).cloned().unwrap_or_default();
        let cube_hit = hovered.get(&cube);
        let terrain_hit = hovered.get(&h.terrain);
        match (want, terrain_hit, cube_hit) {
            (None, None, None) => misses += 1,
            (None, Some(_), _) => {
                panic!("pointer {p:?}: a terrain hit where the core picker misses")
            }
            (Some(w), Some(got), None) => {
                terrain_hits += 1;
                let pos = got.position.unwrap();
                let want_pos = Vec3::new(
                    w.position.x as f32,
                    w.position.y as f32,
                    w.position.z as f32,
                );
                assert!(
                    pos.distance(want_pos) < 1e-3,
                    "pointer {p:?}: hit {pos} vs {want_pos}"
                );
                let n = got.normal.unwrap();
                assert!(
                    n.distance(Vec3::from_array(w.normal.to_array())) < 1e-5,
                    "pointer {p:?}: normal {n}"
                );
                let d = pos.distance(ray.origin);
                assert!(
                    (got.depth - d).abs() < 1e-3,
                    "pointer {p:?}: depth {} vs distance {d}",
                    got.depth
                );
            }
            (want, None, Some(c)) => {
                cube_hits += 1;
                // The cube is hovered (and blocks the terrain) only where it is nearer.
                if let Some(w) = want {
                    let wp = Vec3::new(
                        w.position.x as f32,
                        w.position.y as f32,
                        w.position.z as f32,
                    );
                    let d = (wp - ray.origin).length();
                    assert!(
                        c.depth <= d + 1e-3,
                        "pointer {p:?}: the cube at {} behind the terrain at {d}",
                        c.depth
                    );
                }
            }
            (w, t, c) => panic!("pointer {p:?}: core {w:?}, terrain {t:?}, cube {c:?}"),
        }
    }
    println!(
        "200 pointers: {terrain_hits} on the terrain, {cube_hits} on the cube, {misses} on the sky"
    );
    assert!(
        terrain_hits >= 100 && cube_hits >= 5,
        "the view covers both"
    );
}

/// glam (Bevy's 0.32) to Terrane's glam (0.30).
trait ToTerrane {
    fn as_dvec3_t(&self) -> glam::DVec3;
    fn as_vec3_t(&self) -> glam::Vec3;
}
impl ToTerrane for Vec3 {
    fn as_dvec3_t(&self) -> glam::DVec3 {
        glam::DVec3::new(self.x as f64, self.y as f64, self.z as f64)
    }
    fn as_vec3_t(&self) -> glam::Vec3 {
        glam::Vec3::new(self.x, self.y, self.z)
    }
}
impl ToTerrane for Dir3 {
    fn as_dvec3_t(&self) -> glam::DVec3 {
        self.as_vec3().as_dvec3_t()
    }
    fn as_vec3_t(&self) -> glam::Vec3 {
        self.as_vec3().as_vec3_t()
    }
}

#[test]
fn query_heights_equal_the_heightfields_surface() {
    if !have_gpu() {
        return;
    }
    let hf = heightfield();
    let mut h = harness(
        &hf,
        Vec3::new(200.0, 520.0, 150.0),
        Vec3::new(600.0, 60.0, 640.0),
    );
    let mut rng = SplitMix64::new(8);
    let (ex, ez) = hf.extent();
    let points: Vec<(f32, f32)> = (0..300)
        .map(|i| {
            if i < 100 {
                // Exactly on samples.
                (
                    (rng.range_u32(0, hf.width()) as f32) * 4.0,
                    (rng.range_u32(0, hf.depth()) as f32) * 4.0,
                )
            } else {
                (rng.range_f32(0.0, ex), rng.range_f32(0.0, ez))
            }
        })
        .collect();
    let pts = points.clone();
    let got: Vec<(Option<f32>, Option<Vec3>, Option<f32>)> = h
        .app
        .world_mut()
        .run_system_once(move |q: terrane_bevy::TerrainQuery| {
            let mut out: Vec<_> = pts
                .iter()
                .map(|&(x, z)| (q.height_at(x, z), q.normal_at(x, z), None))
                .collect();
            // Off the terrain: no height.
            out.push((q.height_at(-10.0, 50.0), None, None));
            out.push((q.height_at(50.0, ez + 10.0), None, None));
            out
        })
        .unwrap();
    for (&(x, z), (height, normal, _)) in points.iter().zip(&got) {
        let want = hf.height_triangulated(x, z);
        let got = height.unwrap_or_else(|| panic!("no height at ({x}, {z})"));
        assert!(
            (got - want).abs() <= 1e-3 * want.abs().max(1.0),
            "({x}, {z}): {got} vs {want}"
        );
        let n = normal.unwrap();
        assert!(
            (n.length() - 1.0).abs() < 1e-4 && n.y > 0.0,
            "({x}, {z}): normal {n}"
        );
    }
    assert_eq!(got[points.len()].0, None);
    assert_eq!(got[points.len() + 1].0, None);
}

#[test]
fn a_brush_changes_the_image_and_undo_restores_it() {
    if !have_gpu() {
        return;
    }
    let hf = heightfield();
    let mut h = harness(
        &hf,
        Vec3::new(200.0, 520.0, 150.0),
        Vec3::new(600.0, 60.0, 640.0),
    );
    let before = h.capture();
    let hash0 = heights_hash(&mut h);
    let terrain = h.terrain;
    h.app.world_mut().write_message(TerrainEdit::Brush {
        terrain,
        brush: Brush {
            kind: BrushKind::Raise,
            center: glam::DVec2::new(600.0, 640.0),
            radius: 120.0,
            strength: 60.0,
        },
    });
    h.frames(2);
    let raised = h.capture();
    let hash1 = heights_hash(&mut h);
    save("brush-before.png", &before, W, H);
    save("brush-raised.png", &raised, W, H);
    let changed = before
        .chunks_exact(4)
        .zip(raised.chunks_exact(4))
        .filter(|(a, b)| a != b)
        .count();
    println!("the brush changed {changed} pixels");
    assert_ne!(hash0, hash1, "the brush changed the heights");
    // Save: the file holds the edited heights, answered by `TerrainEdited::Saved`.
    let dir = std::env::temp_dir().join(format!("terrane-bevy-save-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("edited.tif");
    h.app.world_mut().write_message(TerrainEdit::Save {
        terrain,
        path: Some(path.clone()),
    });
    h.frames(1);
    let saved = h
        .app
        .world()
        .resource::<Messages<terrane_bevy::TerrainEdited>>()
        .iter_current_update_messages()
        .any(|m| matches!(m, terrane_bevy::TerrainEdited::Saved { path: p, .. } if *p == path));
    assert!(saved, "the save was answered");
    let (back, _) =
        Heightfield::load(&path, &terrane::heightfield::LoadOptions::default()).unwrap();
    {
        let state = h.app.world().get::<TerrainState>(terrain).unwrap();
        let core = state.lock();
        let now = core.terrain.heightfield().unwrap();
        assert_eq!(
            back.heights(),
            now.heights(),
            "the file holds the edited heights"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        changed > 200,
        "the brush changed the image ({changed} pixels)"
    );
    h.app
        .world_mut()
        .write_message(TerrainEdit::Undo { terrain });
    h.frames(2);
    let undone = h.capture();
    assert_eq!(heights_hash(&mut h), hash0, "undo restores the heights");
    let diff = before
        .chunks_exact(4)
        .zip(undone.chunks_exact(4))
        .filter(|(a, b)| a != b)
        .count();
    assert_eq!(
        diff, 0,
        "undo restores the image bit for bit ({diff} pixels differ)"
    );
}
