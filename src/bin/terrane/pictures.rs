//! `terrane map`: top-down pictures of one frame's LOD selection or of a broadphase.

use crate::args::*;
use crate::terrain::{load, pick_camera, settings};
use crate::Res;
use glam::Vec2;
use terrane::bench::SpriteScene;
use terrane::debug::{draw_broadphase_map, draw_lod_map, MapOptions};
use terrane::math::Aabb2;
use terrane::spatial::{Broadphase, HashParams, LooseQuadtree, QuadtreeParams, SpatialHash};
use terrane::terrain::Terrain;

pub fn map_sprites(a: &MapArgs) -> Res<()> {
    let scene = SpriteScene::new(a.count, a.terrain.seed);
    let boxes: Vec<Aabb2> = (0..a.count).map(|i| scene.aabb(i)).collect();
    let mut bp: Box<dyn Broadphase> = match a.backend {
        Backend::Hash => Box::new(SpatialHash::new(HashParams::default())?),
        Backend::Quadtree => Box::new(LooseQuadtree::new(QuadtreeParams::default())?),
    };
    for b in &boxes {
        bp.insert(*b)?;
    }
    let mut pairs = Vec::new();
    bp.pairs(&mut pairs);
    let view = Aabb2::new(Vec2::ZERO, Vec2::splat(scene.side));
    draw_broadphase_map(bp.as_ref(), &boxes, view, a.map_size)?.save_png(&a.out)?;
    let st = bp.stats();
    println!(
        "{}: {} boxes, {} pairs, {} cells/nodes in use (max {} objects, mean {:.2})",
        a.out.display(),
        a.count,
        pairs.len(),
        st.cells,
        st.max_per_cell,
        st.mean_per_cell
    );
    Ok(())
}

pub fn map_lod(a: &MapArgs) -> Res<()> {
    let (hf, _) = load(&a.terrain)?;
    let terrain = Terrain::new(hf, a.terrain.leaf_size)?;
    let v = &a.view;
    let cam = pick_camera(&a.cam, v, &terrain, a.terrain.seed)?;
    let sel = terrain.select(&cam, &settings(v))?;
    let pm = draw_lod_map(
        &terrain,
        &cam,
        &sel,
        &MapOptions {
            max_size: a.map_size,
        },
    )?;
    pm.save_png(&a.out)?;
    let s = sel.stats;
    println!(
        "{}: {} nodes ({} visited, {} culled), {} triangles, max pixel error {:.2} px",
        a.out.display(),
        s.selected,
        s.visited,
        s.culled,
        s.triangles,
        s.max_pixel_error
    );
    Ok(())
}
