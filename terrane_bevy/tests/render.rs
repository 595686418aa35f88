//! The plugin's drawing against Terrane's own renderer: the same terrain and camera
//! cover the same pixels, and Bevy meshes meet the terrain where Terrane's depth says.
//! On lavapipe under CI; without an adapter the tests print why and pass, unless
//! `TERRANE_REQUIRE_GPU=1`.

mod common;
use common::*;

use bevy::prelude::*;
use std::sync::Arc;
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::render::{GpuContext, HeadlessRenderer, RenderSettings, ShadeMode};
use terrane::terrain::{LodSelection, Terrain};
use terrane_bevy::{TerrainSettings, TerrainSource};

const W: u32 = 320;
const H: u32 = 180;

fn heightfield() -> Heightfield {
    Heightfield::generate(&GenerateParams {
        spacing: 4.0,
        amplitude: 300.0,
        feature_size: 1500.0,
        ..GenerateParams::new(257, 257, 5)
    })
    .unwrap()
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
        let tr = Transform::from_translation(eye).looking_at(at, Vec3::Y);
        let proj = PerspectiveProjection {
            fov: 1.0,
            near: 0.5,
            far: 5000.0,
            ..default()
        };
        let cam = terrane_camera(&tr, &proj);
        let (ours, ours_mask) = terrane_image(&hf, &cam, &settings);
        let mut h = Harness::new(
            TerrainSource::Heightfield(Arc::new(hf.clone())),
            settings.clone(),
            tr,
            proj,
            (W, H),
        );
        h.frames(3);
        let bevy = h.capture();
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
