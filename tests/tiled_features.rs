//! Tiled features beyond plain grids, on maps the tests write in both TMX and JSON:
//! staggered and hexagonal maps (drawn against an independent per-pixel reference
//! that places tiles by Tiled's formula), layer offsets, tints and parallax combined
//! through groups, tileset tile offsets, image layers with repeat, tile objects
//! stretched and rotated, templates (`.tx` and `.tj`, with their own tilesets),
//! per-tile collision shapes, and corrupted files that never panic.
#![cfg(feature = "tiled")]

mod common;

use std::path::{Path, PathBuf};
use terrane::tiles::{
    load_map, map_colliders, open_map, parse_tiled_json, parse_tmx, render_view, Layer,
    ObjectShape, Orientation, Stagger, StaggerAxis, TileScene, TiledMap, View2,
};

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("terrane-feat-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The texel colour of the test atlas (4 tiles of 16 × 16 in a row; some texels
/// transparent, to check blending and the transparent corners of diamonds).
fn texel(x: u32, y: u32) -> [u8; 4] {
    [
        (x * 4) as u8,
        (y * 9) as u8,
        ((x / 16) * 60 + 20) as u8,
        if (x + 2 * y).is_multiple_of(7) {
            0
        } else {
            255
        },
    ]
}

fn write_atlas(dir: &Path) {
    let img = image::RgbaImage::from_fn(64, 16, |x, y| image::Rgba(texel(x, y)));
    img.save(dir.join("atlas.png")).unwrap();
}

/// Source-over of straight-alpha `src` onto premultiplied `dst`, as the CPU renderer
/// blends (opacity 1, no tint).
fn over(dst: &mut [u8; 4], src: [u8; 4]) {
    let a = src[3] as f32 / 255.0;
    if a <= 0.0 {
        return;
    }
    for c in 0..3 {
        dst[c] = (src[c] as f32 * a + dst[c] as f32 * (1.0 - a))
            .round()
            .min(255.0) as u8;
    }
    dst[3] = (a * 255.0 + dst[3] as f32 * (1.0 - a)).round().min(255.0) as u8;
}

/// A map in TMX and JSON with one `w × h` layer of `gids` (row-major) over the atlas,
/// `attrs` added to the map element (orientation, stagger).
fn grid_map(
    attrs: &str,
    json_attrs: &str,
    tw: u32,
    th: u32,
    w: u32,
    h: u32,
    gids: &[u32],
) -> (String, String) {
    let csv = gids
        .iter()
        .map(|g| g.to_string())
        .collect::<Vec<_>>()
        .join(",");
    let tmx = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" {attrs} renderorder="right-down" width="{w}" height="{h}" tilewidth="{tw}" tileheight="{th}" infinite="0">
 <tileset firstgid="1" name="a" tilewidth="16" tileheight="16" tilecount="4" columns="4">
  <image source="atlas.png" width="64" height="16"/>
 </tileset>
 <layer id="1" name="ground" width="{w}" height="{h}"><data encoding="csv">{csv}</data></layer>
</map>"#
    );
    let json = format!(
        r#"{{{json_attrs},"tilewidth":{tw},"tileheight":{th},"width":{w},"height":{h},
  "layers":[{{"type":"tilelayer","name":"ground","width":{w},"height":{h},"data":[{csv}]}}],
  "tilesets":[{{"firstgid":1,"name":"a","tilewidth":16,"tileheight":16,"tilecount":4,"columns":4,
    "image":"atlas.png","imagewidth":64,"imageheight":16}}]}}"#
    );
    (tmx, json)
}

/// Both files of a map, written and opened with their atlases; they must agree.
fn open_both(dir: &Path, name: &str, tmx: &str, json: &str) -> TiledMap {
    std::fs::write(dir.join(format!("{name}.tmx")), tmx).unwrap();
    std::fs::write(dir.join(format!("{name}.tmj")), json).unwrap();
    let t = open_map(dir.join(format!("{name}.tmx"))).unwrap();
    let j = open_map(dir.join(format!("{name}.tmj"))).unwrap();
    assert_eq!(t.map, j.map, "{name}: TMX and JSON differ");
    assert_eq!(t.tilesets, j.tilesets, "{name}");
    t
}

/// Staggered and hexagonal maps, both axes and indices, draw exactly what a per-pixel
/// reference draws: every tile placed by Tiled's `tileToScreenCoords`, its 16 × 16
/// image bottom-aligned to the cell, painted in Tiled's order (rows; on maps staggered
/// along x, each row's unshifted columns first).
#[test]
fn staggered_and_hexagonal_maps_draw_like_tiled() {
    let dir = tmpdir("stagger");
    write_atlas(&dir);
    let (w, h) = (6u32, 5u32);
    let mut s = 12345u64;
    let gids: Vec<u32> = (0..w * h)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % 5) as u32
        })
        .collect();
    for (kind, axis, index, side, tw, th) in [
        ("staggered", "y", "odd", 0u32, 16u32, 8u32),
        ("staggered", "x", "even", 0, 16, 8),
        ("staggered", "x", "odd", 0, 17, 9),
        ("hexagonal", "y", "odd", 4, 14, 12),
        ("hexagonal", "y", "even", 6, 16, 14),
        ("hexagonal", "x", "odd", 6, 14, 12),
        ("hexagonal", "x", "even", 4, 16, 16),
    ] {
        let side_attr = if kind == "hexagonal" {
            format!(r#" hexsidelength="{side}""#)
        } else {
            String::new()
        };
        let side_json = if kind == "hexagonal" {
            format!(r#","hexsidelength":{side}"#)
        } else {
            String::new()
        };
        let (tmx, json) = grid_map(
            &format!(
                r#"orientation="{kind}" staggeraxis="{axis}" staggerindex="{index}"{side_attr}"#
            ),
            &format!(
                r#""orientation":"{kind}","staggeraxis":"{axis}","staggerindex":"{index}"{side_json}"#
            ),
            tw,
            th,
            w,
            h,
            &gids,
        );
        let what = format!("{kind} {axis} {index}");
        let m = open_both(&dir, "s", &tmx, &json);
        let stagger = Stagger {
            axis: if axis == "x" {
                StaggerAxis::X
            } else {
                StaggerAxis::Y
            },
            even: index == "even",
        };
        let want_orientation = if kind == "hexagonal" {
            Orientation::Hexagonal {
                stagger,
                side_length: side,
            }
        } else {
            Orientation::Staggered(stagger)
        };
        assert_eq!(m.map.orientation, want_orientation, "{what}");
        // Tiled's placement, written out: sizes rounded down to even, hexagon sides
        // along the staggered axis, every other row/column shifted by half.
        let (ew, eh) = ((tw & !1) as i64, (th & !1) as i64);
        let shifted = |i: i64| (i.rem_euclid(2) == 1) != (index == "even");
        let place = |x: i64, y: i64| -> (i64, i64) {
            if axis == "x" {
                let col_w = (ew - side as i64) / 2 + side as i64;
                let row_h = eh / 2;
                (x * col_w, y * eh + if shifted(x) { row_h } else { 0 })
            } else {
                let row_h = (eh - side as i64) / 2 + side as i64;
                let col_w = ew / 2;
                (x * ew + if shifted(y) { col_w } else { 0 }, y * row_h)
            }
        };
        let mut order = Vec::new();
        for y in 0..h as i64 {
            if axis == "x" {
                order.extend((0..w as i64).filter(|&x| !shifted(x)).map(|x| (x, y)));
                order.extend((0..w as i64).filter(|&x| shifted(x)).map(|x| (x, y)));
            } else {
                order.extend((0..w as i64).map(|x| (x, y)));
            }
        }
        for (vx, vy, zoom) in [(-10.0f32, -20.0f32, 1u32), (3.0, -5.0, 2)] {
            let (iw, ih) = (120u32, 90u32);
            let view = View2 {
                x: vx,
                y: vy,
                zoom: zoom as f32,
            };
            let got = render_view(&m.map, &m.loaded_atlases().unwrap(), iw, ih, view, 0).unwrap();
            for py in 0..ih {
                for px in 0..iw {
                    let wx = vx as i64 + (px / zoom) as i64;
                    let wy = vy as i64 + (py / zoom) as i64;
                    let mut want = [0u8; 4];
                    for &(x, y) in &order {
                        let g = gids[(y * w as i64 + x) as usize];
                        if g == 0 {
                            continue;
                        }
                        let (cx, cy) = place(x, y);
                        // The image's top-left: the cell's bottom-left minus its height.
                        let (ix, iy) = (cx, cy + th as i64 - 16);
                        if (ix..ix + 16).contains(&wx) && (iy..iy + 16).contains(&wy) {
                            let u = (g - 1) * 16 + (wx - ix) as u32;
                            over(&mut want, texel(u, (wy - iy) as u32));
                        }
                    }
                    let i = ((py * iw + px) * 4) as usize;
                    assert_eq!(
                        &got.data()[i..i + 4],
                        &want,
                        "{what}, view {view:?}, pixel ({px}, {py})"
                    );
                }
            }
            // The scene (chunk index) draws the same list as the brute force.
            let sets = m.tilesets.clone();
            let mut scene = TileScene::new(m.map.clone(), &sets).unwrap();
            let (mut a, mut b) = (Vec::new(), Vec::new());
            let rect = view.world_rect(iw, ih);
            scene.prepare(rect, 0, &mut a).unwrap();
            terrane::tiles::quads_in_range(&m.map, &sets, rect, 0, &mut b);
            assert_eq!(a, b, "{what}");
        }
        // World ↔ tile: each tile's centre maps back to it.
        for y in 0..h as i32 {
            for x in 0..w as i32 {
                let p = terrane::tiles::TilePos { x, y };
                let (cx, cy) = place(x as i64, y as i64);
                let c = (cx as f32 + ew as f32 / 2.0, cy as f32 + eh as f32 / 2.0);
                assert_eq!(m.map.tile_to_world(p), (cx as f32, cy as f32), "{what}");
                assert_eq!(m.map.world_to_tile(c.0, c.1), p, "{what}");
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Layer offsets add, opacities and tints multiply and parallax factors multiply down
/// the group tree, in TMX and JSON alike; the tileset's tile offset moves its tiles;
/// parallax moves a layer relative to the camera.
#[test]
fn offsets_tints_parallax_and_tile_offsets() {
    let dir = tmpdir("offsets");
    write_atlas(&dir);
    let tmx = r##"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" orientation="orthogonal" renderorder="right-down" width="2" height="1" tilewidth="16" tileheight="16" infinite="0" parallaxoriginx="8" parallaxoriginy="-4">
 <tileset firstgid="1" name="a" tilewidth="16" tileheight="16" tilecount="4" columns="4">
  <tileoffset x="2" y="-3"/>
  <image source="atlas.png" width="64" height="16"/>
 </tileset>
 <group id="1" name="g" offsetx="10" offsety="4" opacity="0.5" tintcolor="#ff8080" parallaxx="0.5">
  <layer id="2" name="inner" width="2" height="1" offsetx="3" offsety="-2" opacity="0.5" tintcolor="#80ffffff" parallaxy="2"><data encoding="csv">1,0</data></layer>
 </group>
 <layer id="3" name="plain" width="2" height="1"><data encoding="csv">0,2</data></layer>
</map>"##;
    let json = r##"{"orientation":"orthogonal","tilewidth":16,"tileheight":16,"width":2,"height":1,
  "parallaxoriginx":8,"parallaxoriginy":-4,
  "layers":[
   {"type":"group","name":"g","offsetx":10,"offsety":4,"opacity":0.5,"tintcolor":"#ff8080","parallaxx":0.5,"layers":[
     {"type":"tilelayer","name":"inner","width":2,"height":1,"offsetx":3,"offsety":-2,"opacity":0.5,
      "tintcolor":"#80ffffff","parallaxy":2,"data":[1,0]}]},
   {"type":"tilelayer","name":"plain","width":2,"height":1,"data":[0,2]}],
  "tilesets":[{"firstgid":1,"name":"a","tilewidth":16,"tileheight":16,"tilecount":4,"columns":4,
    "image":"atlas.png","imagewidth":64,"imageheight":16,"tileoffset":{"x":2,"y":-3}}]}"##;
    let m = open_both(&dir, "o", tmx, json);
    assert_eq!(m.tilesets[0].tile_offset, [2, -3]);
    assert_eq!(m.map.parallax_origin, [8.0, -4.0]);
    let inner = m.map.tile_layer(0).unwrap();
    assert_eq!(inner.offset, [13.0, 2.0]);
    assert_eq!(inner.opacity, 0.25);
    assert_eq!(inner.parallax, [0.5, 2.0]);
    // #ff8080 × #80ffffff (alpha 0x80): red 255, green and blue 128, alpha 128.
    assert_eq!(inner.tint, [255, 128, 128, 128]);
    let plain = m.map.tile_layer(1).unwrap();
    assert_eq!(
        (plain.offset, plain.tint, plain.opacity),
        ([0.0; 2], [255; 4], 1.0)
    );

    // Drawn: the plain layer's tile 2 at cell (16, 0) plus the tile offset (2, −3).
    let atlases = m.loaded_atlases().unwrap();
    let view = View2 {
        x: 0.0,
        y: 0.0,
        zoom: 1.0,
    };
    let (iw, ih) = (64u32, 32u32);
    let got = render_view(&m.map, &atlases, iw, ih, view, 0).unwrap();
    let at = |x: u32, y: u32| {
        let i = ((y * iw + x) * 4) as usize;
        [
            got.data()[i],
            got.data()[i + 1],
            got.data()[i + 2],
            got.data()[i + 3],
        ]
    };
    // Pixel (18 + 5, 0 + 1) shows texel (16 + 5, 3 + 1) of the atlas (tile 2's).
    let mut want = [0u8; 4];
    over(&mut want, texel(16 + 5, 4));
    // The inner layer's tile 1 is drawn at offset + parallax shift + tile offset; with
    // the view's centre at (32, 16): shift = (13 + 0.5·(32 − 8), 2 + (1 − 2)·(16 + 4))
    // = (25, −18), so its image spans x 27..43, y −21..−5: off the image.
    assert_eq!(at(23, 1), want);
    let sets = m.tilesets.clone();
    let mut scene = TileScene::new(m.map.clone(), &sets).unwrap();
    let mut quads = Vec::new();
    scene
        .prepare(view.world_rect(iw, ih), 0, &mut quads)
        .unwrap();
    assert_eq!(quads.len(), 1, "{quads:?}");
    // With the camera 12 pixels higher (centre (32, 4)) the parallax-2 layer moves
    // down twice as far as the map: shift (25, 2 + (1 − 2)·(4 + 4)) = (25, −6).
    let up = View2 {
        x: 0.0,
        y: -12.0,
        zoom: 1.0,
    };
    scene.prepare(up.world_rect(iw, ih), 0, &mut quads).unwrap();
    let inner_q = quads
        .iter()
        .find(|q| q.src == [0, 0])
        .expect("inner tile drawn");
    assert_eq!(inner_q.pos, [25.0 + 2.0, -6.0 - 3.0]);
    assert_eq!(
        (inner_q.opacity, inner_q.tint),
        (0.25, [255, 128, 128, 128])
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Image layers, plain and repeated along x, in TMX and JSON: drawn at their offset,
/// each pixel the image's.
#[test]
fn image_layers_are_drawn_and_repeated() {
    let dir = tmpdir("imagelayer");
    write_atlas(&dir);
    let tmx = r#"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" orientation="orthogonal" renderorder="right-down" width="1" height="1" tilewidth="16" tileheight="16" infinite="0">
 <imagelayer id="1" name="sky" offsetx="5" offsety="3" repeatx="1"><image source="atlas.png" width="64" height="16"/></imagelayer>
 <imagelayer id="2" name="empty"/>
</map>"#;
    let json = r#"{"orientation":"orthogonal","tilewidth":16,"tileheight":16,"width":1,"height":1,
  "layers":[{"type":"imagelayer","name":"sky","offsetx":5,"offsety":3,"repeatx":true,"image":"atlas.png",
             "imagewidth":64,"imageheight":16},
            {"type":"imagelayer","name":"empty","image":""}],
  "tilesets":[]}"#;
    let m = open_both(&dir, "i", tmx, json);
    assert_eq!(
        m.map.layers.len(),
        1,
        "an image layer without an image draws nothing"
    );
    let Layer::Image(l) = &m.map.layers[0] else {
        panic!("not an image layer")
    };
    assert!(l.repeat_x && !l.repeat_y);
    let (iw, ih) = (200u32, 30u32);
    for vx in [0.0f32, -150.0, 777.0] {
        let view = View2 {
            x: vx,
            y: 0.0,
            zoom: 1.0,
        };
        let got = render_view(&m.map, &m.loaded_atlases().unwrap(), iw, ih, view, 0).unwrap();
        for py in 0..ih {
            for px in 0..iw {
                let (wx, wy) = (vx as i64 + px as i64, py as i64);
                let mut want = [0u8; 4];
                if (3..19).contains(&wy) {
                    over(
                        &mut want,
                        texel((wx - 5).rem_euclid(64) as u32, (wy - 3) as u32),
                    );
                }
                let i = ((py * iw + px) * 4) as usize;
                assert_eq!(
                    &got.data()[i..i + 4],
                    &want,
                    "view x {vx}: pixel ({px}, {py})"
                );
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Templates: a `.tx` template showing a tile of its own tileset and a `.tj` shape
/// template, used by a TMX and a JSON map; instances override fields; a missing template
/// skips its object with a warning naming the file. The tile object is drawn
/// stretched to the template's size.
#[test]
fn templates_resolve_with_their_tilesets() {
    let dir = tmpdir("templates");
    write_atlas(&dir);
    std::fs::write(
        dir.join("trees.tsx"),
        r#"<?xml version="1.0" encoding="UTF-8"?>
<tileset version="1.10" name="trees" tilewidth="16" tileheight="16" tilecount="4" columns="4">
 <image source="atlas.png" width="64" height="16"/>
</tileset>"#,
    )
    .unwrap();
    std::fs::write(
        dir.join("tree.tx"),
        r#"<?xml version="1.0" encoding="UTF-8"?>
<template>
 <tileset firstgid="1" source="trees.tsx"/>
 <object name="tree" type="prop" gid="3" width="32" height="32"/>
</template>"#,
    )
    .unwrap();
    std::fs::write(
        dir.join("zone.tj"),
        r#"{"type":"template","object":{"name":"zone","type":"trigger","width":40,"height":20,"ellipse":true}}"#,
    )
    .unwrap();
    let tmx = r#"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" orientation="orthogonal" renderorder="right-down" width="4" height="4" tilewidth="16" tileheight="16" infinite="0">
 <objectgroup id="1" name="things">
  <object id="1" template="tree.tx" x="10" y="50"/>
  <object id="2" template="zone.tj" x="5" y="6" name="renamed"/>
 </objectgroup>
</map>"#;
    let json = r#"{"orientation":"orthogonal","tilewidth":16,"tileheight":16,"width":4,"height":4,
  "layers":[{"type":"objectgroup","name":"things","objects":[
     {"id":1,"template":"tree.tx","x":10,"y":50},
     {"id":2,"template":"zone.tj","x":5,"y":6,"name":"renamed"},
     {"id":3,"template":"missing.tj","x":0,"y":0}]}],
  "tilesets":[]}"#;
    std::fs::write(dir.join("t.tmx"), tmx).unwrap();
    std::fs::write(dir.join("t.tmj"), json).unwrap();
    let mut t = open_map(dir.join("t.tmx")).unwrap();
    let mut j = open_map(dir.join("t.tmj")).unwrap();
    // The tree alone is checked below (the zone's ellipse is drawn over it).
    t.draw_objects(None);
    j.draw_objects(None);
    for (what, m) in [("tmx", &t), ("json", &j)] {
        let Layer::Objects(l) = &m.map.layers[0] else {
            panic!("{what}")
        };
        let tree = &l.objects[0];
        let set = m.tilesets.iter().find(|s| s.name == "trees").expect(what);
        assert_eq!(
            tree.tile().map(|t| t.gid),
            Some(set.first_gid + 2),
            "{what}"
        );
        assert_eq!(
            (
                tree.name.as_str(),
                tree.class.as_str(),
                tree.x,
                tree.y,
                tree.width,
                tree.height
            ),
            ("tree", "prop", 10.0, 18.0, 32.0, 32.0),
            "{what}"
        );
        // Drawn stretched: the 16 × 16 tile over 32 × 32 pixels from (10, 18).
        let view = View2 {
            x: 0.0,
            y: 0.0,
            zoom: 1.0,
        };
        let got = render_view(&m.map, &m.loaded_atlases().unwrap(), 64, 64, view, 0).unwrap();
        for (px, py) in [(10u32, 18u32), (11, 19), (25, 40), (41, 49)] {
            let mut want = [0u8; 4];
            over(&mut want, texel(32 + (px - 10) / 2, (py - 18) / 2));
            let i = ((py * 64 + px) * 4) as usize;
            assert_eq!(&got.data()[i..i + 4], &want, "{what}: ({px}, {py})");
        }
        let i = ((50 * 64 + 20) * 4) as usize;
        assert_eq!(&got.data()[i..i + 4], &[0u8; 4], "{what}: below the tree");
    }
    // The `.tj` shape template, in the JSON map and (as TX) in the TMX map.
    for (what, m) in [("tmx", &t), ("json", &j)] {
        let Layer::Objects(l) = &m.map.layers[0] else {
            panic!()
        };
        assert_eq!(l.objects.len(), 2, "{what}");
        let zone = &l.objects[1];
        assert_eq!(
            (
                zone.name.as_str(),
                zone.class.as_str(),
                zone.shape.clone(),
                zone.x,
                zone.width
            ),
            ("renamed", "trigger", ObjectShape::Ellipse, 5.0, 40.0),
            "{what}"
        );
    }
    assert!(
        j.warnings.iter().any(|w| w.contains("missing.tj")),
        "{:?}",
        j.warnings
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Per-tile collision shapes from TSX, TMX and JSON tilesets become the same colliders.
#[test]
fn collision_shapes_become_colliders() {
    let dir = tmpdir("collision");
    write_atlas(&dir);
    let tmx = r#"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" orientation="orthogonal" renderorder="right-down" width="3" height="1" tilewidth="16" tileheight="16" infinite="0">
 <tileset firstgid="1" name="a" tilewidth="16" tileheight="16" tilecount="4" columns="4">
  <image source="atlas.png" width="64" height="16"/>
  <tile id="0"><objectgroup draworder="index" id="2"><object id="1" x="0" y="0" width="16" height="16"/></objectgroup></tile>
  <tile id="1"><objectgroup draworder="index" id="2"><object id="1" x="0" y="8" width="16" height="8"/></objectgroup></tile>
  <tile id="2"><objectgroup draworder="index" id="2"><object id="1" x="4" y="4" width="8" height="8"><ellipse/></object></objectgroup></tile>
 </tileset>
 <layer id="1" name="l" width="3" height="1"><data encoding="csv">1,2,3</data></layer>
</map>"#;
    let json = r#"{"orientation":"orthogonal","tilewidth":16,"tileheight":16,"width":3,"height":1,
  "layers":[{"type":"tilelayer","name":"l","width":3,"height":1,"data":[1,2,3]}],
  "tilesets":[{"firstgid":1,"name":"a","tilewidth":16,"tileheight":16,"tilecount":4,"columns":4,
    "image":"atlas.png","imagewidth":64,"imageheight":16,"tiles":[
     {"id":0,"objectgroup":{"draworder":"index","objects":[{"id":1,"x":0,"y":0,"width":16,"height":16}]}},
     {"id":1,"objectgroup":{"objects":[{"id":1,"x":0,"y":8,"width":16,"height":8}]}},
     {"id":2,"objectgroup":{"objects":[{"id":1,"x":4,"y":4,"width":8,"height":8,"ellipse":true}]}}]}]}"#;
    let m = open_both(&dir, "c", tmx, json);
    let c = map_colliders(&m.map, &m.tilesets, "solid");
    let b = |x0: f32, y0: f32, x1: f32, y1: f32| {
        terrane::math::Aabb2::new(glam::Vec2::new(x0, y0), glam::Vec2::new(x1, y1))
    };
    assert_eq!(
        c.rects,
        vec![b(0.0, 0.0, 16.0, 16.0), b(16.0, 8.0, 32.0, 16.0)]
    );
    assert_eq!(c.circles, vec![(glam::Vec2::new(40.0, 8.0), 4.0)]);
    assert_eq!(c.approximated, 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Truncated and corrupted staggered maps with groups, image layers and templates:
/// an error or a map, never a panic.
#[test]
fn corrupted_feature_maps_never_panic() {
    let dir = tmpdir("corrupt");
    write_atlas(&dir);
    std::fs::write(
        dir.join("zone.tj"),
        r#"{"type":"template","object":{"name":"zone","width":40,"height":20,"ellipse":true}}"#,
    )
    .unwrap();
    let tmx = r##"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" orientation="hexagonal" staggeraxis="x" staggerindex="odd" hexsidelength="6" renderorder="right-down" width="2" height="2" tilewidth="14" tileheight="12" infinite="0" parallaxoriginx="3">
 <tileset firstgid="1" name="a" tilewidth="16" tileheight="16" tilecount="4" columns="4">
  <tileoffset x="1" y="2"/>
  <image source="atlas.png" width="64" height="16"/>
  <tile id="1"><objectgroup><object id="1" x="0" y="8" width="16" height="8" rotation="45"/></objectgroup></tile>
 </tileset>
 <group id="1" name="g" offsetx="4" tintcolor="#80ff0000" parallaxx="0.25">
  <layer id="2" name="l" width="2" height="2"><data encoding="csv">1,2,3,4</data></layer>
  <imagelayer id="3" name="sky" repeatx="1" repeaty="1"><image source="atlas.png" width="64" height="16"/></imagelayer>
 </group>
</map>"##;
    let json = r##"{"orientation":"staggered","staggeraxis":"y","staggerindex":"even","tilewidth":16,"tileheight":8,
  "width":2,"height":2,"layers":[
   {"type":"group","name":"g","offsetx":4,"tintcolor":"#80ff0000","layers":[
     {"type":"tilelayer","name":"l","width":2,"height":2,"data":[1,2,3,4]},
     {"type":"imagelayer","name":"sky","image":"atlas.png","imagewidth":64,"imageheight":16,"repeaty":true},
     {"type":"objectgroup","name":"o","objects":[{"id":1,"template":"zone.tj","x":1,"y":2},
        {"id":2,"gid":2,"x":3,"y":4,"width":20,"height":10,"rotation":30}]}]}],
  "tilesets":[{"firstgid":1,"name":"a","tilewidth":16,"tileheight":16,"tilecount":4,"columns":4,
    "image":"atlas.png","imagewidth":64,"imageheight":16,"tileoffset":{"x":1,"y":2}}]}"##;
    // The intact files read, and draw.
    for (name, text) in [("h.tmx", tmx), ("s.tmj", json)] {
        std::fs::write(dir.join(name), text).unwrap();
        let m = open_map(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        let view = View2 {
            x: -20.0,
            y: -20.0,
            zoom: 1.0,
        };
        render_view(&m.map, &m.loaded_atlases().unwrap(), 80, 60, view, 0).unwrap();
    }
    let mut s = 0x2545_f491_4f6c_dd1du64;
    for (name, text) in [("h.tmx", tmx), ("s.tmj", json)] {
        let bytes = text.as_bytes();
        let path = dir.join(name);
        let parse = |b: &[u8]| {
            if name.ends_with("tmx") {
                let _ = parse_tmx(b, &path);
            } else if let Ok(t) = std::str::from_utf8(b) {
                let _ = parse_tiled_json(t, &dir);
            }
        };
        for n in (0..bytes.len()).step_by(5) {
            parse(&bytes[..n]);
        }
        for _ in 0..600 {
            let b = common::mutate(bytes, &mut s, b"0123456789-.e\"<>/ #", 3);
            parse(&b);
        }
    }
    // A map whose template is missing still loads (the object is skipped).
    let _ = load_map(dir.join("s.tmj")).unwrap();
    // Errors from reading a map file name it; `root` gives the cause.
    let oblique = tmx.replace("orientation=\"hexagonal\"", "orientation=\"oblique\"");
    std::fs::write(dir.join("oblique.tmx"), oblique).unwrap();
    let e = load_map(dir.join("oblique.tmx")).unwrap_err();
    assert!(e.to_string().contains("oblique.tmx"), "{e}");
    assert!(
        matches!(e.root(), terrane::tiles::TiledError::Unsupported(m) if m.contains("Oblique")),
        "{e}"
    );
    std::fs::write(dir.join("broken.tmj"), "{\"orientation\": 3").unwrap();
    let e = load_map(dir.join("broken.tmj")).unwrap_err().to_string();
    assert!(e.contains("broken.tmj"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Image-collection tiles that show a sub-rectangle of their image (Tiled 1.9's tile
/// `x`/`y`/`width`/`height`) draw that part only, in TMX and JSON; a rectangle outside
/// the image is an error naming the file.
#[test]
fn collection_tiles_draw_their_sub_rectangle() {
    let dir = tmpdir("subrect");
    write_atlas(&dir);
    let tmx = |w2: u32| {
        format!(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" orientation="orthogonal" renderorder="right-down" width="2" height="1" tilewidth="16" tileheight="16" infinite="0">
 <tileset firstgid="1" name="parts" tilewidth="16" tileheight="16" tilecount="2" columns="0">
  <tile id="0" x="16" y="0" width="16" height="16"><image source="atlas.png" width="64" height="16"/></tile>
  <tile id="1" x="40" y="4" width="{w2}" height="8"><image source="atlas.png" width="64" height="16"/></tile>
 </tileset>
 <layer id="1" name="l" width="2" height="1"><data encoding="csv">1,2</data></layer>
</map>"#
        )
    };
    let json = r#"{"orientation":"orthogonal","tilewidth":16,"tileheight":16,"width":2,"height":1,
  "layers":[{"type":"tilelayer","name":"l","width":2,"height":1,"data":[1,2]}],
  "tilesets":[{"firstgid":1,"name":"parts","tilewidth":16,"tileheight":16,"tilecount":2,"columns":0,"tiles":[
    {"id":0,"image":"atlas.png","imagewidth":64,"imageheight":16,"x":16,"y":0,"width":16,"height":16},
    {"id":1,"image":"atlas.png","imagewidth":64,"imageheight":16,"x":40,"y":4,"width":8,"height":8}]}]}"#;
    let m = open_both(&dir, "p", &tmx(8), json);
    let view = View2 {
        x: 0.0,
        y: 0.0,
        zoom: 1.0,
    };
    let got = render_view(&m.map, &m.loaded_atlases().unwrap(), 32, 16, view, 0).unwrap();
    for y in 0..16u32 {
        for x in 0..32u32 {
            let mut want = [0u8; 4];
            if x < 16 {
                over(&mut want, texel(16 + x, y));
            } else if y >= 8 && x < 24 {
                over(&mut want, texel(40 + x - 16, 4 + y - 8));
            }
            let i = ((y * 32 + x) * 4) as usize;
            assert_eq!(&got.data()[i..i + 4], &want, "pixel ({x}, {y})");
        }
    }
    // A rectangle reaching out of the image keeps its size, transparent outside the
    // image (as Qt's copy, which Tiled uses), with a warning.
    std::fs::write(dir.join("bad.tmx"), tmx(30)).unwrap();
    let m = open_map(dir.join("bad.tmx")).unwrap();
    assert!(
        m.warnings
            .iter()
            .any(|w| w.contains("atlas.png") && w.contains("30×8")),
        "{:?}",
        m.warnings
    );
    assert_eq!(
        m.tilesets[0].pixel_rect(1).map(|r| (r.2, r.3)),
        Some((30, 8))
    );
    let got = render_view(&m.map, &m.loaded_atlases().unwrap(), 48, 16, view, 0).unwrap();
    let at = |x: u32, y: u32| {
        let i = ((y * 48 + x) * 4) as usize;
        got.data()[i..i + 4].to_vec()
    };
    let mut want = [0u8; 4];
    over(&mut want, texel(40 + 3, 4 + 2));
    assert_eq!(at(16 + 3, 8 + 2), want);
    assert_eq!(at(16 + 27, 8 + 2), [0; 4], "outside the image");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A tileset's `objectalignment` moves its tile objects' anchor, the point they are
/// placed by and rotate about, in TMX and JSON: a centre-aligned object rotated 90°
/// stays centred on its position.
#[test]
fn object_alignment_sets_the_anchor() {
    let dir = tmpdir("align");
    write_atlas(&dir);
    let tmx = r#"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" orientation="orthogonal" renderorder="right-down" width="4" height="4" tilewidth="16" tileheight="16" infinite="0">
 <tileset firstgid="1" name="a" tilewidth="16" tileheight="16" tilecount="4" columns="4" objectalignment="center">
  <image source="atlas.png" width="64" height="16"/>
 </tileset>
 <objectgroup id="1" name="o"><object id="1" gid="2" x="40" y="40" width="16" height="16" rotation="90"/></objectgroup>
</map>"#;
    let json = r#"{"orientation":"orthogonal","tilewidth":16,"tileheight":16,"width":4,"height":4,
  "layers":[{"type":"objectgroup","name":"o","objects":[{"id":1,"gid":2,"x":40,"y":40,"width":16,"height":16,"rotation":90}]}],
  "tilesets":[{"firstgid":1,"name":"a","tilewidth":16,"tileheight":16,"tilecount":4,"columns":4,
    "image":"atlas.png","imagewidth":64,"imageheight":16,"objectalignment":"center"}]}"#;
    let m = open_both(&dir, "a", tmx, json);
    let Layer::Objects(l) = &m.map.layers[0] else {
        panic!()
    };
    assert_eq!((l.objects[0].x, l.objects[0].y), (32.0, 32.0));
    let view = View2 {
        x: 0.0,
        y: 0.0,
        zoom: 1.0,
    };
    let got = render_view(&m.map, &m.loaded_atlases().unwrap(), 64, 64, view, 0).unwrap();
    for wy in 0..64u32 {
        for wx in 0..64u32 {
            // Rotated 90° clockwise about (40, 40): the image's x runs down from y = 32,
            // its y runs left from x = 48.
            let (lx, ly) = (wy as f32 + 0.5 - 32.0, 47.5 - wx as f32);
            let mut want = [0u8; 4];
            if (0.0..16.0).contains(&lx) && (0.0..16.0).contains(&ly) {
                over(&mut want, texel(16 + lx as u32, ly as u32));
            }
            let i = ((wy * 64 + wx) * 4) as usize;
            assert_eq!(&got.data()[i..i + 4], &want, "pixel ({wx}, {wy})");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
