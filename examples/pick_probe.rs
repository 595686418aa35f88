//! Preliminary picking measurements (until `terrane bench pick` lands with issue 3):
//! picker build, closest-hit throughput on one thread, and the picker update after a
//! 20 m brush. Run: `cargo run --release --example pick_probe -- 1025`

use glam::{DVec2, DVec3};
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::picking::{PickerParams, TerrainPicker, WorldRay};
use terrane::rng::SplitMix64;
use terrane::terrain::{Brush, BrushKind, Terrain};

fn main() {
    let n: u32 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1025);
    let hf = Heightfield::generate(&GenerateParams::new(n, n, 1)).expect("valid size");
    let t0 = std::time::Instant::now();
    let mut picker = TerrainPicker::new(&hf, PickerParams::default()).expect("valid terrain");
    let build = t0.elapsed();
    // Rays from 300-600 m above the terrain's base towards random ground points.
    let (lo, _) = hf.height_range();
    let mut rng = SplitMix64::new(7);
    let e = (n - 1) as f64 * hf.spacing() as f64;
    let rays: Vec<WorldRay> = (0..300_000)
        .map(|_| {
            let o = DVec3::new(
                rng.range_f64(0.0, e),
                lo as f64 + rng.range_f64(300.0, 600.0),
                rng.range_f64(0.0, e),
            );
            let t = DVec3::new(rng.range_f64(0.0, e), lo as f64, rng.range_f64(0.0, e));
            WorldRay {
                origin: o,
                dir: (t - o).as_vec3(),
                t_max: f32::INFINITY,
            }
        })
        .collect();
    let t0 = std::time::Instant::now();
    let hits = rays
        .iter()
        .filter(|r| matches!(picker.closest_hit(r), Ok(Some(_))))
        .count();
    let rays_per_s = rays.len() as f64 / t0.elapsed().as_secs_f64();
    // A 20 m brush moving along a circle: brush + quadtree update, then picker update.
    let mut terrain = Terrain::new(hf, 32).expect("valid leaf size");
    let mut update_us = Vec::new();
    for i in 0..300 {
        let a = i as f64 * 0.05;
        let b = Brush {
            kind: if i % 2 == 0 {
                BrushKind::Raise
            } else {
                BrushKind::Lower
            },
            center: DVec2::new(0.5 * e + 0.3 * e * a.cos(), 0.5 * e + 0.3 * e * a.sin()),
            radius: 20.0,
            strength: 0.5,
        };
        if let Some(r) = terrain.apply_brush(&b).expect("valid brush") {
            let t0 = std::time::Instant::now();
            picker
                .update(terrain.heightfield(), r)
                .expect("valid heights");
            update_us.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    update_us.sort_by(|a, b| a.total_cmp(b));
    let s = picker.stats();
    println!(
        "{n}x{n}: {} triangles in {} chunks, build {:.0} ms; {:.3} M rays/s ({hits} of {} hit); picker update after a 20 m brush: median {:.0} us, max {:.0} us; rebuilds {}",
        s.triangles,
        s.chunks,
        build.as_secs_f64() * 1e3,
        rays_per_s / 1e6,
        rays.len(),
        update_us[update_us.len() / 2],
        update_us[update_us.len() - 1],
        s.rebuilds
    );
}
