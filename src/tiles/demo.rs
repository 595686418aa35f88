//! The project's own demo content, generated (nothing copied): a 16×16-pixel tileset of
//! eight tiles (grass, dirt, stone, brick, two water frames, a flower, a crate) and a
//! 40×24 sample map with two tile layers, an animated water pool, solid walls and an
//! object layer, as Tiled JSON.

use crate::rng::SplitMix64;

/// Tile size of the demo set, pixels.
pub const DEMO_TILE: u32 = 16;
/// Local ids of the demo tiles.
pub mod ids {
    /// Grass.
    pub const GRASS: u32 = 0;
    /// Dirt.
    pub const DIRT: u32 = 1;
    /// Stone (solid).
    pub const STONE: u32 = 2;
    /// Brick (solid).
    pub const BRICK: u32 = 3;
    /// Water, frame 1 (animated with frame 2).
    pub const WATER_A: u32 = 4;
    /// Water, frame 2.
    pub const WATER_B: u32 = 5;
    /// A flower (on the top layer, transparent around it).
    pub const FLOWER: u32 = 6;
    /// A crate (solid).
    pub const CRATE: u32 = 7;
}

/// The demo atlas: 4×2 tiles of 16×16, RGBA8 (64×32 pixels), deterministic.
pub fn demo_atlas_rgba() -> Vec<u8> {
    let (w, h) = (4 * DEMO_TILE, 2 * DEMO_TILE);
    let mut px = vec![0u8; (w * h * 4) as usize];
    let mut rng = SplitMix64::new(42);
    for id in 0..8u32 {
        let (ox, oy) = ((id % 4) * DEMO_TILE, (id / 4) * DEMO_TILE);
        for y in 0..DEMO_TILE {
            for x in 0..DEMO_TILE {
                let n = (rng.next_f64() * 24.0) as i32 - 12;
                let c = |r: i32, g: i32, b: i32| {
                    [
                        (r + n).clamp(0, 255) as u8,
                        (g + n).clamp(0, 255) as u8,
                        (b + n).clamp(0, 255) as u8,
                        255u8,
                    ]
                };
                let edge = x == 0 || y == 0 || x == DEMO_TILE - 1 || y == DEMO_TILE - 1;
                let rgba = match id {
                    ids::GRASS => c(70, 150, 60),
                    ids::DIRT => c(130, 95, 60),
                    ids::STONE => {
                        if edge {
                            c(80, 80, 85)
                        } else {
                            c(125, 125, 130)
                        }
                    }
                    ids::BRICK => {
                        let mortar = y % 8 == 7 || (x + if y % 16 < 8 { 0 } else { 8 }) % 16 == 15;
                        if mortar {
                            c(200, 195, 185)
                        } else {
                            c(160, 60, 45)
                        }
                    }
                    ids::WATER_A | ids::WATER_B => {
                        let phase = if id == ids::WATER_A { 0 } else { 4 };
                        let wave = (x + y + phase) % 8 < 2;
                        if wave {
                            c(120, 170, 230)
                        } else {
                            c(40, 90, 190)
                        }
                    }
                    ids::FLOWER => {
                        let (dx, dy) = (x as i32 - 8, y as i32 - 6);
                        if dx * dx + dy * dy <= 6 {
                            [240, 220, 60, 255]
                        } else if dx * dx + dy * dy <= 14 {
                            [230, 80, 140, 255]
                        } else if x == 8 && y > 8 {
                            [40, 120, 40, 255]
                        } else {
                            [0, 0, 0, 0]
                        }
                    }
                    _ => {
                        if edge || x == y || x + y == DEMO_TILE - 1 {
                            c(110, 75, 35)
                        } else {
                            c(175, 130, 70)
                        }
                    }
                };
                let i = (((oy + y) * w + ox + x) * 4) as usize;
                px[i..i + 4].copy_from_slice(&rgba);
            }
        }
    }
    px
}

/// The demo map's two tile layers (ground, top) as raw Tiled gids, row-major 40×24.
fn demo_layers() -> (i32, i32, Vec<u32>, Vec<u32>) {
    let (w, h) = (40i32, 24i32);
    let g = |id: u32| id + 1;
    let mut ground = Vec::new();
    let mut top = Vec::new();
    let mut rng = SplitMix64::new(7);
    for y in 0..h {
        for x in 0..w {
            let wall = x == 0 || y == 0 || x == w - 1 || y == h - 1;
            let pool = (14..22).contains(&x) && (9..15).contains(&y);
            let path = y == 17 && x > 2 && x < w - 3;
            ground.push(if wall {
                g(ids::STONE)
            } else if pool {
                g(ids::WATER_A)
            } else if path {
                g(ids::DIRT)
            } else {
                g(ids::GRASS)
            });
            let inner_wall = x == 30 && (4..14).contains(&y);
            let t = if inner_wall {
                g(ids::BRICK)
            } else if !wall && !pool && !path && rng.next_f64() < 0.06 {
                g(ids::FLOWER) | if rng.next_f64() < 0.5 { 0x8000_0000 } else { 0 }
            } else if (x, y) == (8, 5) || (x, y) == (9, 5) {
                g(ids::CRATE)
            } else {
                0
            };
            top.push(t);
        }
    }
    (w, h, ground, top)
}

/// The demo map as Tiled JSON, its tileset image named `image` (relative to the map).
pub fn demo_map_json(image: &str) -> String {
    let (w, h, ground, top) = demo_layers();
    let g = |id: u32| id + 1;
    let list = |v: &[u32]| {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    format!(
        r#"{{"type":"map","orientation":"orthogonal","renderorder":"right-down","infinite":false,
"width":{w},"height":{h},"tilewidth":16,"tileheight":16,
"layers":[
 {{"type":"tilelayer","name":"ground","x":0,"y":0,"width":{w},"height":{h},"opacity":1,"visible":true,"data":[{ground}]}},
 {{"type":"tilelayer","name":"top","x":0,"y":0,"width":{w},"height":{h},"opacity":1,"visible":true,"data":[{top}]}},
 {{"type":"objectgroup","name":"objects","objects":[
   {{"id":1,"name":"spawn","point":true,"x":64,"y":64,"width":0,"height":0}},
   {{"id":2,"name":"bounce-zone","x":48,"y":48,"width":400,"height":200}},
   {{"id":3,"name":"crate","gid":{crate},"x":160,"y":336,"width":16,"height":16}}]}}
],
"tilesets":[{{"firstgid":1,"name":"terrane-demo","image":"{image}","imagewidth":64,"imageheight":32,
 "tilewidth":16,"tileheight":16,"margin":0,"spacing":0,"tilecount":8,"columns":4,
 "tiles":[
  {{"id":{stone},"properties":[{{"name":"solid","type":"bool","value":true}}]}},
  {{"id":{brick},"properties":[{{"name":"solid","type":"bool","value":true}}]}},
  {{"id":{crate_id},"properties":[{{"name":"solid","type":"bool","value":true}}]}},
  {{"id":{wa},"animation":[{{"tileid":{wa},"duration":400}},{{"tileid":{wb},"duration":250}}]}}]}}]
}}
"#,
        ground = list(&ground),
        top = list(&top),
        crate = g(ids::CRATE),
        stone = ids::STONE,
        brick = ids::BRICK,
        crate_id = ids::CRATE,
        wa = ids::WATER_A,
        wb = ids::WATER_B,
    )
}

/// The same demo map as Tiled TMX (XML, CSV layer data), for the `tiled` importer.
pub fn demo_map_tmx(image: &str) -> String {
    let (w, h, ground, top) = demo_layers();
    let g = |id: u32| id + 1;
    let list = |v: &[u32]| {
        v.chunks(w as usize)
            .map(|row| {
                row.iter()
                    .map(|x| x.to_string())
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect::<Vec<_>>()
            .join(",\n")
    };
    let solid = |id: u32| {
        format!(
            "  <tile id=\"{id}\">\n   <properties>\n    <property name=\"solid\" type=\"bool\" value=\"true\"/>\n   </properties>\n  </tile>\n"
        )
    };
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" tiledversion="1.10.2" orientation="orthogonal" renderorder="right-down" width="{w}" height="{h}" tilewidth="16" tileheight="16" infinite="0" nextlayerid="4" nextobjectid="4">
 <tileset firstgid="1" name="terrane-demo" tilewidth="16" tileheight="16" tilecount="8" columns="4">
  <image source="{image}" width="64" height="32"/>
{s1}{s2}{s3}  <tile id="{wa}">
   <animation>
    <frame tileid="{wa}" duration="400"/>
    <frame tileid="{wb}" duration="250"/>
   </animation>
  </tile>
 </tileset>
 <layer id="1" name="ground" width="{w}" height="{h}">
  <data encoding="csv">
{ground}
</data>
 </layer>
 <layer id="2" name="top" width="{w}" height="{h}">
  <data encoding="csv">
{top}
</data>
 </layer>
 <objectgroup id="3" name="objects">
  <object id="1" name="spawn" x="64" y="64">
   <point/>
  </object>
  <object id="2" name="bounce-zone" x="48" y="48" width="400" height="200"/>
  <object id="3" name="crate" gid="{crate}" x="160" y="336" width="16" height="16"/>
 </objectgroup>
</map>
"#,
        ground = list(&ground),
        top = list(&top),
        crate = g(ids::CRATE),
        s1 = solid(ids::STONE),
        s2 = solid(ids::BRICK),
        s3 = solid(ids::CRATE),
        wa = ids::WATER_A,
        wb = ids::WATER_B,
    )
}

#[cfg(all(test, feature = "tiled"))]
mod tests {
    use super::*;
    use crate::tiles::{parse_tiled_json, solid_rects, TilePos};
    use std::path::Path;

    #[test]
    fn the_demo_map_imports_and_has_its_features() {
        let m = parse_tiled_json(&demo_map_json("demo_tiles.png"), Path::new("assets")).unwrap();
        assert_eq!(m.map.layers.len(), 3);
        let set = &m.tilesets[0];
        assert_eq!(set.tile_count(), 8);
        assert!(set.flag(ids::STONE, "solid") && set.flag(ids::CRATE, "solid"));
        assert_ne!(
            set.frame_at(ids::WATER_A, 0),
            set.frame_at(ids::WATER_A, 500)
        );
        let ground = m.map.tile_layer(0).unwrap();
        assert_eq!(ground.get(TilePos { x: 15, y: 10 }).gid, ids::WATER_A + 1);
        let solid = |t: crate::tiles::Tile| t.gid > 0 && set.flag(t.gid - 1, "solid");
        // The stone border merges into a handful of rectangles, not 124 tiles.
        let rects = solid_rects(ground, 16, 16, solid);
        assert!(rects.len() <= 4, "{}", rects.len());
        assert_eq!(demo_atlas_rgba().len(), 64 * 32 * 4);
        assert_eq!(demo_atlas_rgba(), demo_atlas_rgba(), "deterministic");
    }
}
