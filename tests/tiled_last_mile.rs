//! Maps Tiled opens that used to be refused or drawn empty, each written the way old
//! and new Tiled versions write it (TMX and JSON): tileset images of another size than
//! the file says, old external tilesets with no sizes at all, images missing from
//! disk (drawn as a checker, the rest of the map drawn), and object layers (shapes,
//! points and text) drawn as Tiled draws them.
#![cfg(feature = "tiled")]

mod common;

use std::path::{Path, PathBuf};
use terrane::tiles::{open_map, render_view, TiledMap, View2, MISSING_COLORS};

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("terrane-last-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Texel `(x, y)` of a test atlas: every 16 × 16 cell its own colour, opaque.
fn texel(x: u32, y: u32) -> [u8; 4] {
    [
        (x * 3) as u8,
        (y * 5) as u8,
        (100 + (x / 16) * 20 + (y / 16) * 7) as u8,
        255,
    ]
}

fn write_atlas(path: &Path, w: u32, h: u32) {
    image::RgbaImage::from_fn(w, h, |x, y| image::Rgba(texel(x, y)))
        .save(path)
        .unwrap();
}

/// A `w × h`-tile map of 16 × 16 tiles in TMX and JSON with `tilesets` (TMX and JSON
/// text of each) and one layer of `gids`, plus `extra` layers (TMX, JSON).
fn map_pair(
    w: u32,
    h: u32,
    tilesets: &[(&str, &str)],
    gids: &[u32],
    extra: (&str, &str),
) -> (String, String) {
    let csv: Vec<String> = gids.iter().map(u32::to_string).collect();
    let tmx = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" orientation="orthogonal" renderorder="right-down" width="{w}" height="{h}" tilewidth="16" tileheight="16" infinite="0">
{}
 <layer id="1" name="ground" width="{w}" height="{h}"><data encoding="csv">{}</data></layer>
{}
</map>"#,
        tilesets.iter().map(|t| t.0).collect::<Vec<_>>().join("\n"),
        csv.join(","),
        extra.0
    );
    let mut layers = vec![format!(
        r#"{{"type":"tilelayer","name":"ground","width":{w},"height":{h},"data":[{}]}}"#,
        csv.join(",")
    )];
    if !extra.1.is_empty() {
        layers.push(extra.1.to_string());
    }
    let json = format!(
        r#"{{"orientation":"orthogonal","tilewidth":16,"tileheight":16,"width":{w},"height":{h},
  "layers":[{}], "tilesets":[{}]}}"#,
        layers.join(","),
        tilesets.iter().map(|t| t.1).collect::<Vec<_>>().join(",")
    );
    (tmx, json)
}

/// Both files of a pair opened (`name.tmx`, `name.tmj`).
fn open_pair(dir: &Path, name: &str, (tmx, json): &(String, String)) -> Vec<(String, TiledMap)> {
    let mut out = Vec::new();
    for (ext, text) in [("tmx", tmx), ("tmj", json)] {
        let file = dir.join(format!("{name}.{ext}"));
        std::fs::write(&file, text).unwrap();
        let m = open_map(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        out.push((file.display().to_string(), m));
    }
    out
}

/// The RGBA of pixel `(x, y)` of a zoom-1 render of the map's top-left `w × h` pixels.
fn render(m: &TiledMap, w: u32, h: u32) -> impl Fn(u32, u32) -> [u8; 4] {
    let atlases = m.loaded_atlases().unwrap();
    let pm = render_view(
        &m.map,
        &atlases,
        w,
        h,
        View2 {
            x: 0.0,
            y: 0.0,
            zoom: 1.0,
        },
        0,
    )
    .unwrap();
    let data = pm.data().to_vec();
    move |x, y| {
        let i = ((y * w + x) * 4) as usize;
        [data[i], data[i + 1], data[i + 2], data[i + 3]]
    }
}

#[test]
fn an_image_of_another_size_than_declared_is_drawn_at_its_real_size() {
    let dir = tmpdir("size");
    // The file says 32 × 16 (2 tiles); the image is 64 × 48 (4 columns, 3 rows), as
    // when an artist widened the atlas and the map was not saved again.
    write_atlas(&dir.join("atlas.png"), 64, 48);
    let ts = (
        r#" <tileset firstgid="1" name="grown" tilewidth="16" tileheight="16" tilecount="2" columns="2"><image source="atlas.png" width="32" height="16"/></tileset>"#,
        r#"{"firstgid":1,"name":"grown","tilewidth":16,"tileheight":16,"tilecount":2,"columns":2,"image":"atlas.png","imagewidth":32,"imageheight":16}"#,
    );
    // Local ids 0, 5 and 11: (0, 0), (1, 1) and (3, 2) in the real 4-column grid.
    let pair = map_pair(3, 1, &[ts], &[1, 6, 12], ("", ""));
    for (name, m) in open_pair(&dir, "m", &pair) {
        assert!(
            m.warnings
                .iter()
                .any(|w| w.contains("atlas.png") && w.contains("64×48") && w.contains("32×16")),
            "{name}: {:?}",
            m.warnings
        );
        let set = &m.tilesets[0];
        assert_eq!((set.columns(), set.tile_count()), (4, 12), "{name}");
        let px = render(&m, 48, 16);
        for (i, (cx, cy)) in [(0u32, 0u32), (1, 1), (3, 2)].into_iter().enumerate() {
            for (x, y) in [(0, 0), (7, 3), (15, 15)] {
                assert_eq!(
                    px(i as u32 * 16 + x, y),
                    texel(cx * 16 + x, cy * 16 + y),
                    "{name}: tile {i} texel ({x}, {y})"
                );
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn old_tilesets_without_counts_or_sizes_take_the_grid_from_the_image() {
    let dir = tmpdir("old");
    write_atlas(&dir.join("atlas.png"), 48, 32);
    // As Tiled 0.9 wrote an external tileset: no tilecount, no columns, no image size.
    std::fs::write(
        dir.join("old.tsx"),
        r#"<?xml version="1.0" encoding="UTF-8"?>
<tileset name="old" tilewidth="16" tileheight="16">
 <image source="atlas.png"/>
</tileset>"#,
    )
    .unwrap();
    let ext = (
        r#" <tileset firstgid="1" source="old.tsx"/>"#,
        r#"{"firstgid":1,"source":"old.tsx"}"#,
    );
    // And the same tileset embedded (TMX) or without sizes (JSON).
    let embedded = (
        r#" <tileset firstgid="1" name="old" tilewidth="16" tileheight="16"><image source="atlas.png"/></tileset>"#,
        r#"{"firstgid":1,"name":"old","tilewidth":16,"tileheight":16,"image":"atlas.png"}"#,
    );
    for (k, ts) in [ext, embedded].into_iter().enumerate() {
        let pair = map_pair(2, 1, &[ts], &[5, 3], ("", ""));
        for (name, m) in open_pair(&dir, &format!("m{k}"), &pair) {
            let set = &m.tilesets[0];
            assert_eq!((set.columns(), set.tile_count()), (3, 6), "{name}");
            let px = render(&m, 32, 16);
            // Local 4 is (1, 1); local 2 is (2, 0).
            assert_eq!(px(3, 4), texel(16 + 3, 16 + 4), "{name}");
            assert_eq!(px(16 + 9, 2), texel(32 + 9, 2), "{name}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn missing_images_are_warned_about_and_drawn_as_a_checker() {
    let dir = tmpdir("missing");
    write_atlas(&dir.join("a.png"), 32, 16);
    let a = (
        r#" <tileset firstgid="1" name="here" tilewidth="16" tileheight="16" tilecount="2" columns="2"><image source="a.png" width="32" height="16"/></tileset>"#,
        r#"{"firstgid":1,"name":"here","tilewidth":16,"tileheight":16,"tilecount":2,"columns":2,"image":"a.png","imagewidth":32,"imageheight":16}"#,
    );
    let b = (
        r#" <tileset firstgid="3" name="gone" tilewidth="16" tileheight="16" tilecount="4" columns="4"><image source="gone.png" width="64" height="16"/></tileset>"#,
        r#"{"firstgid":3,"name":"gone","tilewidth":16,"tileheight":16,"tilecount":4,"columns":4,"image":"gone.png","imagewidth":64,"imageheight":16}"#,
    );
    let image_layer = (
        r#" <imagelayer id="2" name="backdrop" offsetx="0" offsety="16"><image source="sky.png" width="32" height="8"/></imagelayer>"#,
        r#"{"type":"imagelayer","name":"backdrop","image":"sky.png","imagewidth":32,"imageheight":8,"offsetx":0,"offsety":16}"#,
    );
    // An image collection with one image there and one missing.
    write_atlas(&dir.join("one.png"), 16, 16);
    let c = (
        r#" <tileset firstgid="7" name="pics" tilewidth="16" tileheight="16" tilecount="2" columns="0"><tile id="0"><image source="one.png" width="16" height="16"/></tile><tile id="1"><image source="two.png" width="16" height="16"/></tile></tileset>"#,
        r#"{"firstgid":7,"name":"pics","tilewidth":16,"tileheight":16,"tilecount":2,"columns":0,"tiles":[{"id":0,"image":"one.png","imagewidth":16,"imageheight":16},{"id":1,"image":"two.png","imagewidth":16,"imageheight":16}]}"#,
    );
    let pair = map_pair(5, 1, &[a, b, c], &[2, 4, 0, 7, 8], image_layer);
    for (name, m) in open_pair(&dir, "m", &pair) {
        let px = render(&m, 80, 16);
        assert_eq!(
            px(48 + 5, 6),
            texel(5, 6),
            "{name}: the collection's image that is there"
        );
        assert_eq!(px(64 + 2, 2), MISSING_COLORS[0], "{name}: its missing one");
        assert_eq!(px(64 + 12, 2), MISSING_COLORS[1], "{name}");
        assert!(
            m.warnings
                .iter()
                .any(|w| w.contains("two.png") && w.contains("\"pics\", tile 1")),
            "{name}: {:?}",
            m.warnings
        );
        for (file, who) in [("gone.png", "\"gone\""), ("sky.png", "backdrop")] {
            assert!(
                m.warnings
                    .iter()
                    .any(|w| w.contains(file) && w.contains(who) && w.contains("checker")),
                "{name}: {file}: {:?}",
                m.warnings
            );
        }
        let px = render(&m, 80, 24);
        // The tileset that is there draws as always.
        assert_eq!(px(5, 6), texel(16 + 5, 6), "{name}");
        // The missing one's tile is a 2 × 2 checker, magenta top-left.
        assert_eq!(px(16 + 2, 2), MISSING_COLORS[0], "{name}");
        assert_eq!(px(16 + 12, 2), MISSING_COLORS[1], "{name}");
        assert_eq!(px(16 + 12, 12), MISSING_COLORS[0], "{name}");
        // So is the image layer's image, at its place and size.
        assert_eq!(px(1, 17), MISSING_COLORS[0], "{name}");
        assert_eq!(px(31, 23), MISSING_COLORS[0], "{name}");
        assert_eq!(px(20, 17), MISSING_COLORS[1], "{name}");
        assert_eq!(px(40, 20), [0; 4], "{name}");
        // Nothing at the empty cell.
        assert_eq!(px(40, 8), [0; 4], "{name}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Pixel `(x, y)` of a premultiplied RGBA8 image `w` wide.
fn at(data: &[u8], w: u32, x: u32, y: u32) -> [u8; 4] {
    let i = ((y * w + x) * 4) as usize;
    [data[i], data[i + 1], data[i + 2], data[i + 3]]
}

/// A 64 × 48 map with one object layer of `objects` (TMX and JSON text of each) in
/// colour `#ff3080c0`, written and opened both ways.
fn object_maps(dir: &Path, name: &str, objects: &[(&str, &str)]) -> Vec<(String, TiledMap)> {
    let tmx = format!(
        r##"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" orientation="orthogonal" renderorder="right-down" width="8" height="6" tilewidth="16" tileheight="16" infinite="0">
 <objectgroup id="1" name="things" color="#ff3080c0">
{}
 </objectgroup>
</map>"##,
        objects.iter().map(|o| o.0).collect::<Vec<_>>().join("\n")
    );
    let json = format!(
        r##"{{"orientation":"orthogonal","tilewidth":16,"tileheight":16,"width":8,"height":6,
  "layers":[{{"type":"objectgroup","name":"things","color":"#ff3080c0","objects":[{}]}}], "tilesets":[]}}"##,
        objects.iter().map(|o| o.1).collect::<Vec<_>>().join(",")
    );
    open_pair(dir, name, &(tmx, json))
}

#[test]
fn shapes_and_points_are_drawn_in_the_layer_colour() {
    let dir = tmpdir("shapes");
    let objects = [
        (
            r#"<object id="1" name="zone" x="8" y="8" width="40" height="20"/>"#,
            r#"{"id":1,"name":"zone","x":8,"y":8,"width":40,"height":20}"#,
        ),
        (
            r#"<object id="2" name="pond" x="100" y="10" width="20" height="30"><ellipse/></object>"#,
            r#"{"id":2,"name":"pond","x":100,"y":10,"width":20,"height":30,"ellipse":true}"#,
        ),
        (
            r#"<object id="3" name="rock" x="20" y="60"><polygon points="0,0 30,0 15,20"/></object>"#,
            r#"{"id":3,"name":"rock","x":20,"y":60,"polygon":[{"x":0,"y":0},{"x":30,"y":0},{"x":15,"y":20}]}"#,
        ),
        (
            r#"<object id="4" name="path" x="70" y="60"><polyline points="0,0 40,0"/></object>"#,
            r#"{"id":4,"name":"path","x":70,"y":60,"polyline":[{"x":0,"y":0},{"x":40,"y":0}]}"#,
        ),
        (
            r#"<object id="5" name="spawn" x="100" y="80"><point/></object>"#,
            r#"{"id":5,"name":"spawn","x":100,"y":80,"point":true}"#,
        ),
        (
            r#"<object id="6" name="hidden" x="60" y="8" width="10" height="10" visible="0"/>"#,
            r#"{"id":6,"name":"hidden","x":60,"y":8,"width":10,"height":10,"visible":false}"#,
        ),
    ];
    let mut shots = Vec::new();
    for (name, m) in object_maps(&dir, "s", &objects) {
        let atlases = m.loaded_atlases().unwrap();
        let pm = render_view(
            &m.map,
            &atlases,
            128,
            96,
            View2 {
                x: 0.0,
                y: 0.0,
                zoom: 1.0,
            },
            0,
        )
        .unwrap();
        let px = |x, y| at(pm.data(), 128, x, y);
        // Inside a closed shape: the layer colour at alpha 50 (premultiplied).
        let fill = [
            (0x30 * 50 + 127) / 255,
            (0x80 * 50 + 127) / 255,
            (0xc0 * 50 + 127) / 255,
            50,
        ];
        for (x, y) in [(28, 18), (110, 25), (35, 65)] {
            let p = px(x, y);
            for c in 0..4 {
                assert!(
                    p[c].abs_diff(fill[c] as u8) <= 1,
                    "{name}: fill at ({x}, {y}): {p:?}"
                );
            }
        }
        // On an outline: the colour, opaque.
        for (x, y) in [(8, 18), (28, 8), (90, 60), (110, 10)] {
            assert_eq!(
                px(x, y),
                [0x30, 0x80, 0xc0, 255],
                "{name}: outline at ({x}, {y})"
            );
        }
        // The shadow: black, half a line width down-right of the bottom edge.
        assert_eq!(px(28, 29), [0, 0, 0, 255], "{name}");
        // A polyline is not filled; a point is a pin over its position.
        assert_eq!(px(90, 64)[3], 0, "{name}");
        assert!(px(100, 70)[3] > 0 && px(100, 90)[3] == 0, "{name}");
        // Hidden objects are not drawn; nor is anything outside the shapes.
        assert_eq!(px(65, 13), [0; 4], "{name}");
        assert_eq!(px(4, 90), [0; 4], "{name}");
        shots.push(pm.data().to_vec());
    }
    assert_eq!(shots[0], shots[1], "TMX and JSON draw the same");
    // Turned off, only tile objects are drawn.
    let (_, mut m) = object_maps(&dir, "s", &objects).remove(0);
    m.draw_objects(None);
    assert!(m.tilesets.is_empty());
    let pm = render_view(
        &m.map,
        &m.loaded_atlases().unwrap(),
        128,
        96,
        View2 {
            x: 0.0,
            y: 0.0,
            zoom: 1.0,
        },
        0,
    )
    .unwrap();
    assert!(pm.data().iter().all(|&b| b == 0));
    std::fs::remove_dir_all(&dir).ok();
}

/// The coverage of `lines` (text, pen x, baseline y in world pixels) at `px` pixels per
/// em in DejaVu Sans `face`, rasterised through `ab_glyph` directly: each glyph drawn
/// source-over at its position, kerned. A `w × h` grid from the world origin.
fn reference(face: &[u8], px: f32, lines: &[(&str, f32, f32)], w: u32, h: u32) -> Vec<f32> {
    use ab_glyph::{Font, FontRef, ScaleFont};
    let font = FontRef::try_from_slice(face).unwrap();
    let scale = ab_glyph::PxScale::from(px * font.height_unscaled() / font.units_per_em().unwrap());
    let sf = font.as_scaled(scale);
    let mut cov = vec![0f32; (w * h) as usize];
    for &(text, x0, baseline) in lines {
        let mut x = x0;
        let mut prev = None;
        for c in text.chars() {
            let id = font.glyph_id(c);
            if let Some(p) = prev {
                x += sf.kern(p, id);
            }
            let g = id.with_scale_and_position(scale, ab_glyph::point(x, baseline));
            if let Some(o) = font.outline_glyph(g) {
                let b = o.px_bounds();
                o.draw(|gx, gy, v| {
                    let (gx, gy) = (b.min.x as i32 + gx as i32, b.min.y as i32 + gy as i32);
                    if gx >= 0 && gy >= 0 && (gx as u32) < w && (gy as u32) < h {
                        let d = &mut cov[(gy as u32 * w + gx as u32) as usize];
                        let v = v.clamp(0.0, 1.0);
                        *d = *d + v - *d * v;
                    }
                });
            }
            x += sf.h_advance(id);
            prev = Some(id);
        }
    }
    cov
}

/// Pen advance of `text` (kerned) and the font's ascent, descent and line spacing.
fn measure(face: &[u8], px: f32, text: &str) -> (f32, [f32; 3]) {
    use ab_glyph::{Font, FontRef, ScaleFont};
    let font = FontRef::try_from_slice(face).unwrap();
    let scale = ab_glyph::PxScale::from(px * font.height_unscaled() / font.units_per_em().unwrap());
    let sf = font.as_scaled(scale);
    let mut x = 0.0;
    let mut prev = None;
    for c in text.chars() {
        let id = font.glyph_id(c);
        if let Some(p) = prev {
            x += sf.kern(p, id);
        }
        x += sf.h_advance(id);
        prev = Some(id);
    }
    (
        x,
        [
            sf.ascent(),
            sf.descent(),
            sf.ascent() - sf.descent() + sf.line_gap(),
        ],
    )
}

#[test]
fn text_objects_match_the_font_rasterised_directly() {
    let dir = tmpdir("text");
    let (w, h) = (128u32, 96u32);
    // The box: 112 × 64 at (8, 16); the colour #c0ff4010 (alpha c0).
    let (bx, by, bw, bh) = (8.0f32, 16.0f32, 112.0f32, 64.0f32);
    let color = [0xff, 0x40, 0x10, 0xc0];
    let cases: Vec<(&str, &str, bool, bool, f32, &str)> = vec![
        // (halign, valign, wrap, bold, size, text)
        ("left", "top", false, false, 16.0, "Tiled AVA"),
        ("center", "center", false, false, 13.0, "Wave To"),
        ("right", "bottom", false, true, 18.0, "Bold yay"),
        ("left", "top", true, false, 16.0, "Hello wide world"),
        ("right", "center", true, true, 15.0, "Hello wide world"),
    ];
    for (k, &(ha, va, wrap, bold, size, text)) in cases.iter().enumerate() {
        let face = if bold {
            dejavu::sans::bold()
        } else {
            dejavu::sans::regular()
        };
        // The lines the reference expects: wrapped cases break after "wide".
        let words: Vec<&str> = if wrap {
            vec!["Hello wide", "world"]
        } else {
            vec![text]
        };
        let box_w = if wrap {
            measure(face, size, "Hello wide").0 + 3.0
        } else {
            bw
        };
        let (_, [ascent, _, spacing]) = measure(face, size, "x");
        let block = words.len() as f32 * spacing;
        let top = match va {
            "top" => by,
            "center" => by + (bh - block) / 2.0,
            _ => by + bh - block,
        };
        let lines: Vec<(&str, f32, f32)> = words
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let lw = measure(face, size, t).0;
                let x = match ha {
                    "left" => bx,
                    "center" => bx + (box_w - lw) / 2.0,
                    _ => bx + box_w - lw,
                };
                (*t, x, top + ascent + i as f32 * spacing)
            })
            .collect();
        let want = reference(face, size, &lines, w, h);
        let attrs = format!(
            r##"fontfamily="sans-serif" pixelsize="{size}" wrap="{}" color="#c0ff4010" bold="{}" halign="{ha}" valign="{va}""##,
            wrap as u8, bold as u8
        );
        let objects = [(
            format!(
                r#"<object id="1" name="t" x="{bx}" y="{by}" width="{box_w}" height="{bh}"><text {attrs}>{text}</text></object>"#
            ),
            format!(
                r##"{{"id":1,"name":"t","x":{bx},"y":{by},"width":{box_w},"height":{bh},"text":{{"text":"{text}","fontfamily":"sans-serif","pixelsize":{size},"wrap":{wrap},"color":"#c0ff4010","bold":{bold},"halign":"{ha}","valign":"{va}"}}}}"##
            ),
        )];
        let objects: Vec<(&str, &str)> = objects
            .iter()
            .map(|(a, b)| (a.as_str(), b.as_str()))
            .collect();
        for (name, m) in object_maps(&dir, &format!("t{k}"), &objects) {
            assert!(m.warnings.is_empty(), "{name}: {:?}", m.warnings);
            let atlases = m.loaded_atlases().unwrap();
            let pm = render_view(
                &m.map,
                &atlases,
                w,
                h,
                View2 {
                    x: 0.0,
                    y: 0.0,
                    zoom: 1.0,
                },
                0,
            )
            .unwrap();
            let mut inked = 0;
            for y in 0..h {
                for x in 0..w {
                    let c = want[(y * w + x) as usize];
                    let a = c * color[3] as f32 / 255.0;
                    let expect = [
                        color[0] as f32 * a,
                        color[1] as f32 * a,
                        color[2] as f32 * a,
                        255.0 * a,
                    ];
                    let got = at(pm.data(), w, x, y);
                    for ch in 0..4 {
                        assert!(
                            (got[ch] as f32 - expect[ch]).abs() <= 2.0,
                            "{name} case {k} ({ha}, {va}, wrap {wrap}): pixel ({x}, {y}) channel {ch}: {got:?}, want {expect:?}"
                        );
                    }
                    inked += (c > 0.5) as u32;
                }
            }
            assert!(
                inked > 30,
                "{name} case {k}: the text draws ({inked} pixels)"
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn text_styles_fallback_fonts_and_isometric_shapes() {
    use terrane::tiles::{layout_text, text_coverage, ObjectShape, TextObject};
    let dir = tmpdir("styles");
    let objects = [
        (
            r#"<object id="1" x="4" y="4" width="120" height="24"><text fontfamily="Comic Sans MS" underline="1" strikeout="1" italic="1">Styled</text></object>"#,
            r#"{"id":1,"x":4,"y":4,"width":120,"height":24,"text":{"text":"Styled","fontfamily":"Comic Sans MS","underline":true,"strikeout":true,"italic":true}}"#,
        ),
        (
            r#"<object id="2" x="4" y="40" width="40" height="50"><text wrap="1" halign="justify">a b c Supercalifragilistic</text></object>"#,
            r#"{"id":2,"x":4,"y":40,"width":40,"height":50,"text":{"text":"a b c Supercalifragilistic","wrap":true,"halign":"justify"}}"#,
        ),
    ];
    for (name, m) in object_maps(&dir, "s", &objects) {
        // The family falls back to the embedded one, with a warning naming it.
        assert!(
            m.warnings
                .iter()
                .any(|w| w.contains("Comic Sans MS") && w.contains("DejaVu Sans")),
            "{name}: {:?}",
            m.warnings
        );
        let terrane::tiles::Layer::Objects(l) = &m.map.layers[0] else {
            panic!()
        };
        let ObjectShape::Text(t) = &l.objects[0].shape else {
            panic!()
        };
        assert!(t.underline && t.strikeout && t.italic && !t.bold, "{name}");
        // Underline and strike-out are full-width bars of the line.
        let lay = layout_text(t, 120.0, 24.0);
        let ([x0, y0], w, _, cov) = text_coverage(t, &lay);
        let bars = terrane::tiles::text_decorations(t, &lay);
        assert_eq!(bars.len(), 2, "{name}");
        for b in &bars {
            let y = (b[1].round() as i32 - y0) as u32;
            let (a, z) = (
                (b[0].round() as i32 - x0) as u32,
                (b[2].round() as i32 - x0) as u32,
            );
            assert!(
                (a..z).all(|x| cov[(y * w + x) as usize] == 1.0),
                "{name}: {b:?}"
            );
        }
        // Italic is another face than regular.
        let upright = TextObject {
            italic: false,
            ..t.clone()
        };
        assert_ne!(
            text_coverage(&upright, &layout_text(&upright, 120.0, 24.0)).3,
            cov,
            "{name}"
        );
        // Wrapping: words first, the long word broken anywhere; justified lines span the
        // box (all but a paragraph's last).
        let ObjectShape::Text(t2) = &l.objects[1].shape else {
            panic!()
        };
        let lay = layout_text(t2, 40.0, 50.0);
        assert!(lay.lines.len() >= 3, "{name}: {}", lay.lines.len());
        for line in &lay.lines {
            assert!(
                line.x[1] <= 40.0 + 1e-3,
                "{name}: a line overhangs: {:?}",
                line.x
            );
        }
        let first = &lay.lines[0];
        assert!(
            (first.x[1] - 40.0).abs() < 0.5 || first.glyphs.len() == 1,
            "{name}: {:?}",
            first.x
        );
    }
    // An isometric map's rectangle is a diamond on screen.
    let tmx = r#"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" orientation="isometric" renderorder="right-down" width="4" height="4" tilewidth="32" tileheight="16" infinite="0">
 <objectgroup id="1" name="o"><object id="1" x="0" y="0" width="32" height="32"/></objectgroup>
</map>"#;
    std::fs::write(dir.join("iso.tmx"), tmx).unwrap();
    let m = open_map(dir.join("iso.tmx")).unwrap();
    let view = View2 {
        x: -32.0,
        y: 0.0,
        zoom: 1.0,
    };
    let pm = render_view(&m.map, &m.loaded_atlases().unwrap(), 128, 64, view, 0).unwrap();
    // Object (0, 0) is world (16, 0), the top corner of tile (0, 0); the 2 × 2-tile
    // rectangle is a diamond with corners (16, 0), (48, 16), (16, 32), (-16, 16).
    assert!(at(pm.data(), 128, 32 + 16, 16)[3] > 0, "inside the diamond");
    assert_eq!(at(pm.data(), 128, 32 + 47, 16)[3], 255, "its right corner");
    assert_eq!(
        at(pm.data(), 128, 32 - 12, 2)[3],
        0,
        "outside the diamond, inside its box"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Truncated and corrupted maps on the new paths (image sizes, missing images, shape
/// and text objects) give an error or a drawable map, never a panic.
#[test]
fn corrupted_object_and_image_maps_never_panic() {
    let dir = tmpdir("corrupt");
    write_atlas(&dir.join("a.png"), 48, 32);
    std::fs::write(
        dir.join("old.tsx"),
        r#"<tileset name="old" tilewidth="16" tileheight="16"><image source="a.png"/></tileset>"#,
    )
    .unwrap();
    let tmx = r##"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" orientation="orthogonal" renderorder="right-down" width="2" height="2" tilewidth="16" tileheight="16" infinite="0">
 <tileset firstgid="1" name="a" tilewidth="16" tileheight="16" tilecount="2" columns="2"><image source="a.png" width="32" height="16"/></tileset>
 <tileset firstgid="7" source="old.tsx"/>
 <tileset firstgid="20" name="gone" tilewidth="16" tileheight="16" tilecount="1" columns="1"><image source="gone.png" width="16" height="16"/></tileset>
 <layer id="1" name="l" width="2" height="2"><data encoding="csv">1,6,8,20</data></layer>
 <objectgroup id="2" name="o" color="#ff00ff00">
  <object id="1" x="2" y="3" width="20" height="10" rotation="30"><ellipse/></object>
  <object id="2" x="5" y="5"><polygon points="0,0 10,0 5,8"/></object>
  <object id="3" x="1" y="1" width="30" height="20"><text pixelsize="12" wrap="1" halign="justify" valign="bottom" color="#80ff0000" bold="1" italic="1" underline="1">Hi there friend</text></object>
  <object id="4" x="9" y="9"><point/></object>
 </objectgroup>
</map>"##;
    let json = r##"{"orientation":"orthogonal","tilewidth":16,"tileheight":16,"width":2,"height":2,
  "layers":[{"type":"tilelayer","name":"l","width":2,"height":2,"data":[1,6,8,20]},
   {"type":"objectgroup","name":"o","color":"#ff00ff00","objects":[
    {"id":1,"x":2,"y":3,"width":20,"height":10,"rotation":30,"capsule":true},
    {"id":2,"x":5,"y":5,"polyline":[{"x":0,"y":0},{"x":10,"y":0}]},
    {"id":3,"x":1,"y":1,"width":30,"height":20,"text":{"text":"Hi there friend","pixelsize":12,"wrap":true,"halign":"center","color":"#80ff0000","strikeout":true}},
    {"id":4,"x":9,"y":9,"point":true}]}],
  "tilesets":[{"firstgid":1,"name":"a","tilewidth":16,"tileheight":16,"tilecount":2,"columns":2,"image":"a.png","imagewidth":32,"imageheight":16},
   {"firstgid":7,"source":"old.tsx"},
   {"firstgid":20,"name":"gone","tilewidth":16,"tileheight":16,"tilecount":1,"columns":1,"image":"gone.png","imagewidth":16,"imageheight":16}]}"##;
    let view = View2 {
        x: -8.0,
        y: -8.0,
        zoom: 1.0,
    };
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    for (name, text) in [("c.tmx", tmx), ("c.tmj", json)] {
        let path = dir.join(name);
        let draw = |b: &[u8]| {
            std::fs::write(&path, b).unwrap();
            if let Ok(m) = open_map(&path) {
                let atlases = m.loaded_atlases().unwrap();
                let _ = render_view(&m.map, &atlases, 48, 40, view, 0);
            }
        };
        // The intact map draws, with the expected warnings.
        std::fs::write(&path, text).unwrap();
        let m = open_map(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            m.warnings.iter().any(|w| w.contains("gone.png")),
            "{name}: {:?}",
            m.warnings
        );
        assert!(
            m.warnings
                .iter()
                .any(|w| w.contains("64") || w.contains("48×32")),
            "{name}: {:?}",
            m.warnings
        );
        render_view(&m.map, &m.loaded_atlases().unwrap(), 48, 40, view, 0).unwrap();
        let bytes = text.as_bytes();
        for n in (0..bytes.len()).step_by(7) {
            draw(&bytes[..n]);
        }
        for _ in 0..400 {
            let b = common::mutate(bytes, &mut s, b"0123456789-.e\"<>/ #", 3);
            draw(&b);
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Many objects: their images go on as many pages (tilesets) of at most
/// `ART_PAGE_SIDE`² as they need, gids consecutive, and an object draws the same
/// pixels whether its image is on the first page or a later one; a large upright
/// rectangle costs no more texels than a small one.
#[test]
fn object_images_page_and_draw_the_same_on_any_page() {
    use terrane::tiles::{
        bake_objects, Layer, MapObject, ObjectLayer, ObjectShape, ObjectStyle, TextObject, TileMap,
        ART_PAGE_SIDE,
    };
    let label = |i: usize, x: f32, y: f32| {
        let mut o = MapObject::sprite("t", terrane::tiles::Tile::new(1), (x, y), (160.0, 40.0));
        o.shape = ObjectShape::Text(TextObject {
            pixel_size: 18.0,
            ..TextObject::new(format!("Label {i} ok"))
        });
        o
    };
    let mut many = TileMap::new(16, 16, 32).unwrap();
    let objects: Vec<MapObject> = (0..4000).map(|i| label(i, 0.0, i as f32 * 50.0)).collect();
    many.layers
        .push(Layer::Objects(ObjectLayer::new("o", objects)));
    let baked = bake_objects(&mut many, 1, &ObjectStyle::default());
    assert!(baked.warnings.is_empty(), "{:?}", baked.warnings);
    assert!(baked.tilesets.len() >= 2, "{} pages", baked.tilesets.len());
    let mut next = 1;
    for s in &baked.tilesets {
        assert!(s.image_width <= ART_PAGE_SIDE && s.image_height <= ART_PAGE_SIDE);
        assert_eq!(s.first_gid, next);
        next += s.tile_count();
    }
    // The last label alone in a map, at the same place.
    let last = 3999;
    let mut one = TileMap::new(16, 16, 32).unwrap();
    one.layers.push(Layer::Objects(ObjectLayer::new(
        "o",
        vec![label(last, 0.0, last as f32 * 50.0)],
    )));
    let alone = bake_objects(&mut one, 1, &ObjectStyle::default());
    let view = View2 {
        x: 0.0,
        y: last as f32 * 50.0 - 8.0,
        zoom: 1.0,
    };
    let draw = |map: &TileMap, sets: &[terrane::tiles::Tileset]| {
        let atlases: Vec<terrane::tiles::Atlas> = sets
            .iter()
            .map(|s| terrane::tiles::Atlas {
                set: s,
                rgba: s.pixels().unwrap(),
            })
            .collect();
        render_view(map, &atlases, 200, 60, view, 0)
            .unwrap()
            .data()
            .to_vec()
    };
    let a = draw(&many, &baked.tilesets);
    assert!(a.iter().any(|&b| b != 0), "the label is drawn");
    assert_eq!(
        a,
        draw(&one, &alone.tilesets),
        "the same pixels from a later page"
    );
    // A 20 000-pixel rectangle is four one-texel images, like a small one.
    let mut zone = TileMap::new(16, 16, 32).unwrap();
    let mut o = MapObject::sprite(
        "z",
        terrane::tiles::Tile::new(1),
        (5.0, 5.0),
        (20000.0, 9000.0),
    );
    o.shape = ObjectShape::Rect;
    zone.layers
        .push(Layer::Objects(ObjectLayer::new("o", vec![o])));
    let z = bake_objects(&mut zone, 1, &ObjectStyle::default());
    assert_eq!(z.texels, 3, "fill, shadow and outline colours");
}

/// A missing image's placeholder costs one tile's texels whatever size the file
/// declares; past 2²⁰ tiles the set draws nothing, with a warning, never a huge
/// allocation.
#[test]
fn placeholders_are_bounded_by_the_tile_not_the_declared_atlas() {
    let dir = tmpdir("bounded");
    let json = r#"{"orientation":"orthogonal","tilewidth":16,"tileheight":16,"width":2,"height":1,
  "layers":[{"type":"tilelayer","name":"l","width":2,"height":1,"data":[60001, 3]}],
  "tilesets":[
   {"firstgid":1,"name":"big","tilewidth":16,"tileheight":16,"tilecount":62500,"columns":250,"image":"big.png","imagewidth":4000,"imageheight":4000},
   {"firstgid":70000,"name":"huge","tilewidth":8,"tileheight":8,"image":"huge.png","imagewidth":60000,"imageheight":60000}]}"#;
    std::fs::write(dir.join("b.tmj"), json).unwrap();
    let m = open_map(dir.join("b.tmj")).unwrap();
    let big = &m.tilesets[0];
    assert_eq!(big.tile_count(), 62500);
    assert_eq!(big.pixels().unwrap().len(), 16 * 16 * 4);
    assert!(m.tilesets[1].pixels().unwrap().len() <= 4);
    assert!(
        m.warnings
            .iter()
            .any(|w| w.contains("huge") && w.contains("not drawn")),
        "{:?}",
        m.warnings
    );
    let px = render(&m, 32, 16);
    assert_eq!(px(2, 2), MISSING_COLORS[0]);
    assert_eq!(px(12, 12), MISSING_COLORS[0]);
    assert_eq!(px(12, 2), MISSING_COLORS[1]);
    std::fs::remove_dir_all(&dir).ok();
}

/// Tiled's transparent colour (`trans`, `transparentcolor`) and a tileset's
/// `tilerendersize="grid"` with both fill modes, in TMX and JSON (the JSON map's third
/// tileset external, as `.tsj`, so the TSX conversion carries them too).
#[test]
fn transparent_colours_and_grid_render_sizes() {
    let dir = tmpdir("trans");
    let magenta = |x: u32, y: u32| x < 4 && y < 4;
    image::RgbaImage::from_fn(32, 16, |x, y| {
        image::Rgba(if magenta(x, y) {
            [255, 0, 255, 255]
        } else {
            texel(x, y)
        })
    })
    .save(dir.join("keyed.png"))
    .unwrap();
    write_atlas(&dir.join("big.png"), 64, 32);
    write_atlas(&dir.join("wide.png"), 32, 16);
    std::fs::write(
        dir.join("wide.tsj"),
        r#"{"name":"wide","tilewidth":32,"tileheight":16,"tilecount":1,"columns":1,"image":"wide.png","imagewidth":32,"imageheight":16,"tilerendersize":"grid","fillmode":"preserve-aspect-fit"}"#,
    )
    .unwrap();
    let keyed = (
        r#" <tileset firstgid="1" name="keyed" tilewidth="16" tileheight="16" tilecount="2" columns="2"><image source="keyed.png" trans="ff00ff" width="32" height="16"/></tileset>"#,
        r##"{"firstgid":1,"name":"keyed","tilewidth":16,"tileheight":16,"tilecount":2,"columns":2,"image":"keyed.png","imagewidth":32,"imageheight":16,"transparentcolor":"#ff00ff"}"##,
    );
    let big = (
        r#" <tileset firstgid="3" name="big" tilewidth="32" tileheight="32" tilecount="2" columns="2" tilerendersize="grid"><image source="big.png" width="64" height="32"/></tileset>"#,
        r#"{"firstgid":3,"name":"big","tilewidth":32,"tileheight":32,"tilecount":2,"columns":2,"image":"big.png","imagewidth":64,"imageheight":32,"tilerendersize":"grid"}"#,
    );
    let wide = (
        r#" <tileset firstgid="5" source="wide.tsj"/>"#,
        r#"{"firstgid":5,"source":"wide.tsj"}"#,
    );
    let pair = map_pair(3, 1, &[keyed, big, wide], &[1, 4, 5], ("", ""));
    for (name, m) in open_pair(&dir, "m", &pair) {
        let px = render(&m, 48, 16);
        // The keyed texels are transparent, the rest as they are.
        assert_eq!(px(1, 1), [0; 4], "{name}");
        assert_eq!(px(6, 6), texel(6, 6), "{name}");
        // A 32 × 32 tile drawn over the 16 × 16 cell: every other texel (nearest, at
        // the pixel centre).
        for (x, y) in [(0, 0), (5, 9), (15, 15)] {
            assert_eq!(
                px(16 + x, y),
                texel(32 + 2 * x + 1, 2 * y + 1),
                "{name}: ({x}, {y})"
            );
        }
        // A 32 × 16 tile fitted into the cell: 16 × 8, centred (rows 4..12).
        assert_eq!(px(32 + 3, 2), [0; 4], "{name}: above the fitted tile");
        assert_eq!(px(32 + 3, 14), [0; 4], "{name}: below it");
        assert_eq!(px(32 + 3, 4 + 2), texel(2 * 3 + 1, 2 * 2 + 1), "{name}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// An object layer's `draworder`: by y (Tiled's default, `topdown`: a TMX file leaves
/// it out) or in file order (`index`).
#[test]
fn object_layers_draw_top_down_unless_in_index_order() {
    let dir = tmpdir("order");
    write_atlas(&dir.join("a.png"), 32, 16);
    // Object 1 (tile 2) ends lower than object 2 (tile 1), which overlaps it.
    for (order, tmx_attr, json_attr) in [
        ("topdown", "", r#","draworder":"topdown""#),
        ("index", r#" draworder="index""#, r#","draworder":"index""#),
    ] {
        let tmx = format!(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" orientation="orthogonal" renderorder="right-down" width="4" height="4" tilewidth="16" tileheight="16" infinite="0">
 <tileset firstgid="1" name="a" tilewidth="16" tileheight="16" tilecount="2" columns="2"><image source="a.png" width="32" height="16"/></tileset>
 <objectgroup id="1" name="o"{tmx_attr}>
  <object id="1" gid="2" x="0" y="30" width="16" height="16"/>
  <object id="2" gid="1" x="4" y="20" width="16" height="16"/>
 </objectgroup>
</map>"#
        );
        let json = format!(
            r#"{{"orientation":"orthogonal","tilewidth":16,"tileheight":16,"width":4,"height":4,
  "layers":[{{"type":"objectgroup","name":"o"{json_attr},"objects":[
    {{"id":1,"gid":2,"x":0,"y":30,"width":16,"height":16}},{{"id":2,"gid":1,"x":4,"y":20,"width":16,"height":16}}]}}],
  "tilesets":[{{"firstgid":1,"name":"a","tilewidth":16,"tileheight":16,"tilecount":2,"columns":2,"image":"a.png","imagewidth":32,"imageheight":16}}]}}"#
        );
        for (name, m) in open_pair(&dir, order, &(tmx, json)) {
            let px = render(&m, 32, 32);
            // (10, 16) is in both: object 1's texel (26, 2), object 2's (6, 12).
            let want = if order == "topdown" {
                texel(16 + 10, 2)
            } else {
                texel(6, 12)
            };
            assert_eq!(px(10, 16), want, "{name}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
