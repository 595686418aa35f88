//! A 2D world on a tile map: load the demo map, turn its solid tiles into static
//! boxes (`physics2d::add_map_solids`), drop crates on it and step the world. The
//! crates must come to rest on the ground: none may end up inside a solid tile or fall
//! out of the map.
//!
//! Run: `cargo run --release --example tile_world` (CI runs it; it fails when a check
//! fails).

use glam::Vec2;
use terrane::physics2d::{add_map_solids, BodyDesc, Shape, World, WorldParams};
use terrane::spatial::{HashParams, SpatialHash};
use terrane::tiles::demo::demo_map_json;
use terrane::tiles::parse_tiled_json;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let m = parse_tiled_json(
        &demo_map_json("demo_tiles.png"),
        std::path::Path::new("assets"),
    )?;
    let (tw, th) = (m.map.tile_width as f32, m.map.tile_height as f32);
    // Map pixels are y down: gravity is +y.
    let hash = SpatialHash::new(HashParams {
        cell_size: 32.0,
        ..HashParams::default()
    })?;
    let mut world = World::new(
        WorldParams {
            gravity: Vec2::new(0.0, 400.0),
            ..WorldParams::default()
        },
        hash,
    )?;
    let solids = add_map_solids(&mut world, &m.map, &m.tilesets, "solid")?;
    if solids.is_empty() {
        return Err("the demo map has no solid tiles".into());
    }
    // Crates in a row across the top of the map, inside its stone border.
    let mut crates = Vec::new();
    for i in 0..20 {
        let p = Vec2::new(3.0 * tw + i as f32 * 1.5 * tw, 2.5 * th);
        let desc = BodyDesc::dynamic(
            Shape::Aabb {
                half: Vec2::new(5.0, 5.0),
            },
            p,
        );
        crates.push(world.add_body(desc)?);
    }
    for _ in 0..600 {
        world.step(1.0 / 60.0)?;
    }
    let map_h = 24.0 * th;
    for h in &crates {
        let b = world.body(*h).ok_or("a crate vanished")?;
        let bb = b.aabb();
        for (_, r) in &solids {
            // Resting contact may touch; more than a pixel of overlap is a failure.
            let ox = bb.max.x.min(r.max.x) - bb.min.x.max(r.min.x);
            let oy = bb.max.y.min(r.max.y) - bb.min.y.max(r.min.y);
            if ox > 1.0 && oy > 1.0 {
                return Err(
                    format!("a crate at {:?} is inside a solid tile {r:?}", b.position()).into(),
                );
            }
        }
        if !(0.0..=map_h).contains(&b.position().y) {
            return Err(format!("a crate fell out of the map: {:?}", b.position()).into());
        }
        if b.velocity().length() > 5.0 {
            return Err(format!("a crate is still moving after 10 s: {:?}", b.velocity()).into());
        }
    }
    println!(
        "{} solid rectangles, {} crates at rest after 600 steps (world hash {:016x})",
        solids.len(),
        crates.len(),
        world.state_hash()
    );
    Ok(())
}
