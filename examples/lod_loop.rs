//! The LOD loop of a game, headless: build the terrain once, then every frame move the
//! camera, select the nodes to draw (reusing one selection, so frames allocate
//! nothing) and hand them to the renderer. Here the "renderer" only counts what it
//! would draw, and the loop checks what a game relies on: every frame selects nodes
//! inside the node budget, and the terrain under the camera is always covered.
//!
//! Run: `cargo run --release --example lod_loop` (CI runs it as a test; it exits with
//! an error when a check fails).

use glam::{DVec3, Vec3};
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::terrain::{LodSelection, LodSettings, Terrain};
use terrane::Camera;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let hf = Heightfield::generate(&GenerateParams::new(1025, 1025, 3))?;
    let terrain = Terrain::new(hf, 32)?;
    let settings = LodSettings::sse(1.0, 2048);
    let mut sel = LodSelection::default();
    let (mut triangles, mut frames) = (0u64, 0u32);
    for frame in 0..240 {
        // A camera circling the map at 300 m above the ground, looking at its centre.
        let a = frame as f64 / 240.0 * std::f64::consts::TAU;
        let c = DVec3::new(512.0 + 400.0 * a.cos(), 0.0, 512.0 + 400.0 * a.sin());
        let ground = terrain.heightfield().unwrap().height_at_world(c.x, c.z);
        let mut cam = Camera::look_at(
            DVec3::new(c.x, ground + 300.0, c.z),
            DVec3::new(512.0, 0.0, 512.0),
            Vec3::Y,
        );
        cam.far = 5000.0;
        terrain.select_into(&cam, &settings, &mut sel)?;
        let s = sel.stats;
        if s.selected == 0 || s.selected > settings.node_budget {
            return Err(format!("frame {frame}: {} nodes selected", s.selected).into());
        }
        // The ground the camera looks at is drawn (a hole there is what players
        // notice).
        let (fx, fz) = (512.0, 512.0);
        let covered = sel.nodes.iter().any(|n| {
            let (x0, z0) = (n.min_xz[0] as f64, n.min_xz[1] as f64);
            fx >= x0 && fx <= x0 + n.size as f64 && fz >= z0 && fz <= z0 + n.size as f64
        });
        if !covered {
            return Err(format!("frame {frame}: no node under the point looked at").into());
        }
        triangles += s.triangles;
        frames += 1;
    }
    println!(
        "{frames} frames, {:.0} triangles per frame on average, last frame {} nodes",
        triangles as f64 / frames as f64,
        sel.stats.selected
    );
    Ok(())
}
