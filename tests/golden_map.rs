//! Golden-image tests for the tiny-skia top-down map: exact comparison with the PNGs in
//! tests/golden/. On a mismatch the test writes `<name>-actual.png` and `<name>-diff.png`
//! next to the golden file. Regenerate with `UPDATE_SNAPSHOTS=1 cargo test --test golden_map`.

use glam::{DVec3, Vec3};
use std::path::PathBuf;
use terrane::debug::{draw_lod_map, MapOptions};
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::terrain::{LodSettings, Terrain};
use terrane::Camera;

fn check(name: &str, pm: &tiny_skia::Pixmap) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let golden = dir.join(format!("{name}.png"));
    let update = std::env::var_os("UPDATE_SNAPSHOTS").is_some_and(|v| v == "1");
    if update || !golden.exists() {
        pm.save_png(&golden).unwrap();
        if !update {
            panic!(
                "{} did not exist and was written; check it in",
                golden.display()
            );
        }
        return;
    }
    let want = tiny_skia::Pixmap::load_png(&golden).unwrap();
    let same =
        want.width() == pm.width() && want.height() == pm.height() && want.data() == pm.data();
    if !same {
        pm.save_png(dir.join(format!("{name}-actual.png"))).unwrap();
        if want.width() == pm.width() && want.height() == pm.height() {
            let mut diff = pm.clone();
            let mut differing = 0;
            for (d, (a, b)) in diff
                .pixels_mut()
                .iter_mut()
                .zip(want.pixels().iter().zip(pm.pixels()))
            {
                let hit = a != b;
                differing += hit as usize;
                *d = if hit {
                    tiny_skia::ColorU8::from_rgba(255, 0, 255, 255).premultiply()
                } else {
                    tiny_skia::ColorU8::from_rgba(0, 0, 0, 255).premultiply()
                };
            }
            diff.save_png(dir.join(format!("{name}-diff.png"))).unwrap();
            panic!(
                "{name}: {differing} pixels differ from {}",
                golden.display()
            );
        }
        panic!(
            "{name}: size {}x{} differs from {}",
            pm.width(),
            pm.height(),
            golden.display()
        );
    }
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
