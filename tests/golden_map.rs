//! Golden-image tests for the tiny-skia top-down map: exact comparison with the PNGs in
//! tests/golden/ (through `common::check_golden`: a mismatch writes `<name>-actual.png`
//! and `<name>-diff.png`, a missing golden fails). Regenerate with
//! `UPDATE_SNAPSHOTS=1 cargo test --test golden_map`.

mod common;

use glam::{DVec3, Vec3};
use terrane::debug::{draw_lod_map, MapOptions};
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::terrain::{LodSettings, Terrain};
use terrane::Camera;

fn check(name: &str, pm: &tiny_skia::Pixmap) {
    common::check_golden(
        name,
        pm.width(),
        pm.height(),
        &common::pixmap_rgba(pm),
        common::Tolerance::Exact,
    );
}

fn scene() -> (Terrain, Camera) {
    let mut p = GenerateParams::new(257, 193, 5);
    p.feature_size = 256.0;
    p.amplitude = 120.0;
    let t = Terrain::new(Heightfield::generate(&p).unwrap(), 8).unwrap();
    let mut cam = Camera::look_at(
        DVec3::new(60.0, 90.0, 170.0),
        DVec3::new(200.0, 20.0, 40.0),
        Vec3::Y,
    );
    cam.far = 400.0;
    cam.viewport = glam::UVec2::new(640, 360);
    (t, cam)
}

#[test]
fn map_ranges_matches_golden() {
    let (t, cam) = scene();
    let s = LodSettings {
        view_distance: Some(300.0),
        ..LodSettings::default()
    };
    let sel = t.select(&cam, &s).unwrap();
    assert!(
        sel.stats.selected > 10
            && sel
                .stats
                .selected_per_level
                .iter()
                .filter(|&&c| c > 0)
                .count()
                >= 3
    );
    check(
        "lod_map_ranges",
        &draw_lod_map(&t, &cam, &sel, &MapOptions { max_size: 256 }).unwrap(),
    );
}

#[test]
fn map_sse_matches_golden() {
    let (t, cam) = scene();
    let sel = t.select(&cam, &LodSettings::sse(0.5, 400)).unwrap();
    assert!(sel.stats.selected > 10);
    check(
        "lod_map_sse",
        &draw_lod_map(&t, &cam, &sel, &MapOptions { max_size: 256 }).unwrap(),
    );
}
