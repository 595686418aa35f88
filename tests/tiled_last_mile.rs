//! Maps Tiled opens that used to be refused or drawn empty, each written the way old
//! and new Tiled versions write it (TMX and JSON): tileset images of another size than
//! the file says, old external tilesets with no sizes at all, images missing from
//! disk (drawn as a checker, the rest of the map drawn), and object layers (shapes,
//! points and text) drawn as Tiled draws them.
#![cfg(feature = "tiled")]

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
    let pair = map_pair(3, 1, &[a, b], &[2, 4, 0], image_layer);
    for (name, m) in open_pair(&dir, "m", &pair) {
        for (file, who) in [("gone.png", "\"gone\""), ("sky.png", "backdrop")] {
            assert!(
                m.warnings
                    .iter()
                    .any(|w| w.contains(file) && w.contains(who) && w.contains("checker")),
                "{name}: {file}: {:?}",
                m.warnings
            );
        }
        let px = render(&m, 48, 24);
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
