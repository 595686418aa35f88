//! Solid tiles merged into rectangles for a physics world (`spatial::merge_rects`), in
//! map pixels (y down, like the map; give the world +y gravity).

use super::map::{Layer, MapObject, ObjectShape, Orientation, Tile, TileLayer, TileMap, TilePos};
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

/// A map's colliders for a physics world, map pixels (y down).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MapColliders {
    /// Boxes: full-tile solids merged per layer ([`solid_rects`]), then the boxes of
    /// per-tile collision shapes, layer by layer and tile by tile.
    pub rects: Vec<Aabb2>,
    /// Circles `(centre, radius)`: per-tile ellipses with equal width and height.
    pub circles: Vec<(Vec2, f32)>,
    /// Per-tile shapes that are neither a box nor a circle (polygons, polylines,
    /// capsules, other ellipses, rectangles rotated off a right angle), added to
    /// [`MapColliders::rects`] as their bounding boxes.
    pub approximated: u32,
}

/// The colliders of every tile layer of an orthogonal `map`, in map pixels:
///
/// * a tile whose tileset gives it collision shapes (Tiled's per-tile
///   `<objectgroup>`) collides with those shapes, placed where its image is drawn
///   (bottom-aligned to the cell, the tileset's `tile_offset` applied) and flipped
///   with the tile; a single rectangle covering the whole cell counts as a full tile;
/// * a tile with no shapes whose tileset gives it the boolean `property` (Tiled's usual
///   `solid`) is a full tile;
/// * full tiles are merged into rectangles per layer ([`solid_rects`]).
///
/// Point and text shapes are not colliders. Other orientations have no axis-aligned
/// cells and give none. Deterministic (layers in file order).
pub fn map_colliders(map: &TileMap, tilesets: &[Tileset], property: &str) -> MapColliders {
    let mut out = MapColliders::default();
    if map.orientation != Orientation::Orthogonal {
        return out;
    }
    let (mw, mh) = (map.tile_width as f32, map.tile_height as f32);
    let find = |t: Tile| {
        tilesets
            .iter()
            .find_map(|s| s.local(t.gid).map(|id| (s, id)))
    };
    // Whether a tile is a full-cell solid.
    let full = |t: Tile| -> bool {
        let Some((s, id)) = find(t) else {
            return false;
        };
        match s.collision.get(&id).filter(|v| !v.is_empty()) {
            None => s.flag(id, property),
            Some(shapes) => {
                shapes.len() == 1 && {
                    let o = &shapes[0];
                    let (w, h) = image_size(s, id);
                    let (ox, oy) = (s.tile_offset[0] as f32, s.tile_offset[1] as f32);
                    o.shape == ObjectShape::Rect
                        && o.rotation.rem_euclid(360.0) == 0.0
                        && o.x + ox == 0.0
                        && o.y + oy + (mh - h) == 0.0
                        && o.width == mw
                        && o.height == mh
                        // (A flip moves the box unless the image is the cell.)
                        && ((w == mw && h == mh) || !(t.flip_h || t.flip_v || t.flip_d))
                }
            }
        }
    };
    for l in &map.layers {
        let Layer::Tiles(l) = l else { continue };
        out.rects
            .extend(solid_rects(l, map.tile_width, map.tile_height, full));
        for (p, t) in l.tiles() {
            if full(t) {
                continue;
            }
            let Some((s, id)) = find(t) else { continue };
            let Some(shapes) = s.collision.get(&id) else {
                continue;
            };
            let (w, h) = image_size(s, id);
            let origin = Vec2::new(
                p.x as f32 * mw + s.tile_offset[0] as f32,
                p.y as f32 * mh + mh - h + s.tile_offset[1] as f32,
            );
            for o in shapes {
                add_shape(&mut out, o, t, (w, h), origin);
            }
        }
    }
    out
}

fn image_size(s: &Tileset, id: u32) -> (f32, f32) {
    s.pixel_rect(id)
        .map_or((s.tile_width as f32, s.tile_height as f32), |r| {
            (r.2 as f32, r.3 as f32)
        })
}

/// A point of a `w × h` tile image after the tile's flips (diagonal, then horizontal
/// and vertical, as drawn).
fn flip(t: Tile, p: Vec2, (w, h): (f32, f32)) -> Vec2 {
    let mut p = p;
    if t.flip_d {
        p = Vec2::new(p.y, p.x);
    }
    if t.flip_h {
        p.x = w - p.x;
    }
    if t.flip_v {
        p.y = h - p.y;
    }
    p
}

fn add_shape(out: &mut MapColliders, o: &MapObject, t: Tile, size: (f32, f32), origin: Vec2) {
    let ok = |v: f32| v.is_finite();
    if !(ok(o.x) && ok(o.y) && ok(o.width) && ok(o.height) && ok(o.rotation)) {
        return;
    }
    let (s, c) = o.rotation.to_radians().sin_cos();
    let at = |x: f32, y: f32| {
        let local = Vec2::new(o.x + x * c - y * s, o.y + x * s + y * c);
        origin + flip(t, local, size)
    };
    let right_angle = (o.rotation.rem_euclid(90.0)).abs() < 1e-4
        || (90.0 - o.rotation.rem_euclid(90.0)).abs() < 1e-4;
    let bbox = |pts: &[Vec2]| {
        let (mut a, mut b) = (pts[0], pts[0]);
        for p in &pts[1..] {
            a = a.min(*p);
            b = b.max(*p);
        }
        Aabb2::new(a, b)
    };
    let (w, h) = (o.width, o.height);
    match &o.shape {
        ObjectShape::Point | ObjectShape::Text(_) | ObjectShape::Tile(_) => {}
        ObjectShape::Rect => {
            if w > 0.0 && h > 0.0 {
                out.rects
                    .push(bbox(&[at(0.0, 0.0), at(w, 0.0), at(0.0, h), at(w, h)]));
                out.approximated += !right_angle as u32;
            }
        }
        ObjectShape::Ellipse if (w - h).abs() < 1e-3 && w > 0.0 => {
            out.circles.push((at(w * 0.5, h * 0.5), w * 0.5));
        }
        ObjectShape::Ellipse | ObjectShape::Capsule => {
            if w > 0.0 && h > 0.0 {
                out.rects
                    .push(bbox(&[at(0.0, 0.0), at(w, 0.0), at(0.0, h), at(w, h)]));
                out.approximated += 1;
            }
        }
        ObjectShape::Polygon(v) | ObjectShape::Polyline(v) => {
            let pts: Vec<Vec2> = v
                .iter()
                .filter(|p| ok(p[0]) && ok(p[1]))
                .map(|p| at(p[0], p[1]))
                .collect();
            if !pts.is_empty() {
                out.rects.push(bbox(&pts));
                out.approximated += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// Per-tile shapes land where the tile is drawn, flipped with it; full-cell
    /// rectangles merge like `solid` tiles; checked against hand-computed boxes.
    #[test]
    fn per_tile_shapes_become_colliders() {
        let mut map = TileMap::new(16, 16, 8).unwrap();
        let mut set = Tileset::new("t", 1, (16, 16), 0, 0, (64, 16)).unwrap();
        let rect = |x: f32, y: f32, w: f32, h: f32| MapObject {
            id: 1,
            name: String::new(),
            class: String::new(),
            x,
            y,
            width: w,
            height: h,
            rotation: 0.0,
            visible: true,
            shape: ObjectShape::Rect,
        };
        // Tile 0 (gid 1): a full-cell box. Tile 1: the lower half. Tile 2: a circle of
        // radius 4 at (4, 4). Tile 3: a triangle (its bounding box, approximated).
        set.collision.insert(0, vec![rect(0.0, 0.0, 16.0, 16.0)]);
        set.collision.insert(1, vec![rect(0.0, 8.0, 16.0, 8.0)]);
        set.collision.insert(
            2,
            vec![MapObject {
                shape: ObjectShape::Ellipse,
                ..rect(0.0, 0.0, 8.0, 8.0)
            }],
        );
        set.collision.insert(
            3,
            vec![MapObject {
                shape: ObjectShape::Polygon(vec![[0.0, 0.0], [10.0, 0.0], [0.0, 6.0]]),
                ..rect(2.0, 3.0, 0.0, 0.0)
            }],
        );
        let l = map.add_tile_layer("a");
        let layer = map.tile_layer_mut(l).unwrap();
        layer.set(TilePos { x: 0, y: 0 }, Tile::new(1));
        layer.set(TilePos { x: 1, y: 0 }, Tile::new(1));
        layer.set(TilePos { x: 0, y: 2 }, Tile::new(2));
        layer.set(
            TilePos { x: 1, y: 2 },
            Tile {
                flip_v: true,
                ..Tile::new(2)
            },
        );
        layer.set(
            TilePos { x: 3, y: 3 },
            Tile {
                flip_h: true,
                ..Tile::new(3)
            },
        );
        layer.set(TilePos { x: 5, y: 5 }, Tile::new(4));
        let c = map_colliders(&map, &[set], "solid");
        let b =
            |x0: f32, y0: f32, x1: f32, y1: f32| Aabb2::new(Vec2::new(x0, y0), Vec2::new(x1, y1));
        assert_eq!(
            c.rects,
            vec![
                // The two full tiles, merged.
                b(0.0, 0.0, 32.0, 16.0),
                // Lower half of (0, 2); upper half of the flipped (1, 2).
                b(0.0, 40.0, 16.0, 48.0),
                b(16.0, 32.0, 32.0, 40.0),
                // The triangle's box (approximated): x 2..12, y 3..9 in cell (5, 5).
                b(82.0, 83.0, 92.0, 89.0),
            ]
        );
        // Flipped horizontally: centre (4, 4) → (12, 4).
        assert_eq!(c.circles, vec![(Vec2::new(60.0, 52.0), 4.0)]);
        assert_eq!(c.approximated, 1);
        // Orientation other than orthogonal: none.
        map.orientation = Orientation::Isometric;
        assert_eq!(map_colliders(&map, &[], "solid"), MapColliders::default());
    }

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
