//! Solid tiles merged into rectangles for a physics world (`spatial::merge_rects`), in
//! map pixels (y down, like the map; give the world +y gravity).

use super::map::{Layer, Orientation, Tile, TileLayer, TileMap, TilePos};
use super::tileset::Tileset;
use crate::math::Aabb2;
use crate::spatial::merge_rects;
use glam::Vec2;

/// Most tiles a merge grid may span; a sparser layer is merged chunk by chunk.
const MAX_GRID: u64 = 1 << 24;

/// Rectangles (map pixels) covering exactly the tiles of `layer` for which `solid`
/// holds, merged greedily so long floors and walls are single boxes. Deterministic.
pub fn solid_rects(
    layer: &TileLayer,
    tile_w: u32,
    tile_h: u32,
    solid: impl Fn(Tile) -> bool,
) -> Vec<Aabb2> {
    let tiles: Vec<TilePos> = layer
        .tiles()
        .filter(|(_, t)| solid(*t))
        .map(|(p, _)| p)
        .collect();
    if tiles.is_empty() {
        return Vec::new();
    }
    let mut groups: Vec<Vec<TilePos>> = Vec::new();
    let bbox = |ts: &[TilePos]| {
        ts.iter()
            .fold((i32::MAX, i32::MAX, i32::MIN, i32::MIN), |b, p| {
                (b.0.min(p.x), b.1.min(p.y), b.2.max(p.x), b.3.max(p.y))
            })
    };
    let b = bbox(&tiles);
    let area = (b.2 as i64 - b.0 as i64 + 1) as u64 * (b.3 as i64 - b.1 as i64 + 1) as u64;
    if area <= MAX_GRID {
        groups.push(tiles);
    } else {
        // Sparse: one merge per chunk (rectangles then stop at chunk edges).
        let mut by_chunk: std::collections::BTreeMap<_, Vec<TilePos>> = Default::default();
        for p in tiles {
            by_chunk.entry(layer.chunk_of(p).0).or_default().push(p);
        }
        groups.extend(by_chunk.into_values());
    }
    let (tw, th) = (tile_w as f32, tile_h as f32);
    let mut out = Vec::new();
    for g in groups {
        let (x0, y0, x1, y1) = bbox(&g);
        let (w, h) = ((x1 - x0 + 1) as u32, (y1 - y0 + 1) as u32);
        let mut grid = vec![false; w as usize * h as usize];
        for p in &g {
            grid[(p.y - y0) as usize * w as usize + (p.x - x0) as usize] = true;
        }
        for r in merge_rects(w, h, |x, y| grid[y as usize * w as usize + x as usize]) {
            let (ax, ay) = (
                (x0 as i64 + r.x0 as i64) as f32,
                (y0 as i64 + r.y0 as i64) as f32,
            );
            let (bx, by) = (
                (x0 as i64 + r.x1 as i64) as f32,
                (y0 as i64 + r.y1 as i64) as f32,
            );
            out.push(Aabb2::new(
                Vec2::new(ax * tw, ay * th),
                Vec2::new(bx * tw, by * th),
            ));
        }
    }
    out
}

/// Rectangles (map pixels) covering every tile of every tile layer of an orthogonal
/// `map` whose tileset gives it the boolean property `property` (Tiled's usual
/// `solid`), merged per layer with [`solid_rects`]. Isometric maps have no axis-aligned
/// tile boxes and give none. Deterministic (layers in file order).
pub fn map_solid_rects(map: &TileMap, tilesets: &[Tileset], property: &str) -> Vec<Aabb2> {
    if map.orientation != Orientation::Orthogonal {
        return Vec::new();
    }
    let solid = |t: Tile| {
        tilesets
            .iter()
            .find_map(|s| s.local(t.gid).map(|id| s.flag(id, property)))
            .unwrap_or(false)
    };
    let mut out = Vec::new();
    for l in &map.layers {
        if let Layer::Tiles(l) = l {
            out.extend(solid_rects(l, map.tile_width, map.tile_height, solid));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn merged_rects_cover_exactly_the_solid_tiles() {
        let mut rng = SplitMix64::new(11);
        for case in 0..20 {
            let mut layer = TileLayer::new("solid", 8);
            let far = case % 5 == 0;
            for _ in 0..300 {
                let mut p = TilePos {
                    x: rng.range_u32(0, 40) as i32 - 20,
                    y: rng.range_u32(0, 30) as i32 - 10,
                };
                if far && rng.next_f64() < 0.3 {
                    // Far enough that the bounding box exceeds the merge grid.
                    p.x += 1 << 20;
                }
                layer.set(p, Tile::new(rng.range_u32(1, 3)));
            }
            let solid = |t: Tile| t.gid == 1;
            let rects = solid_rects(&layer, 16, 8, solid);
            // Every solid tile's centre is in exactly one rectangle; no other tile's is.
            let inside = |p: TilePos| {
                let c = Vec2::new((p.x as f32 + 0.5) * 16.0, (p.y as f32 + 0.5) * 8.0);
                rects
                    .iter()
                    .filter(|r| {
                        r.min.x <= c.x && c.x <= r.max.x && r.min.y <= c.y && c.y <= r.max.y
                    })
                    .count()
            };
            let mut covered_area = 0.0;
            for (p, t) in layer.tiles() {
                assert_eq!(inside(p), solid(t) as usize, "case {case}: tile {p:?}");
            }
            for r in &rects {
                covered_area += (r.max.x - r.min.x) as f64 * (r.max.y - r.min.y) as f64;
            }
            let solid_tiles = layer.tiles().filter(|(_, t)| solid(*t)).count();
            assert_eq!(
                covered_area,
                solid_tiles as f64 * 128.0,
                "case {case}: rectangles overlap or overhang"
            );
            assert!(rects.len() <= solid_tiles);
        }
    }
}
