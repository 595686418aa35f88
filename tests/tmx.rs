//! TMX import (feature `tiled`) on maps the tests write: the demo map equals its JSON
//! twin, every layer encoding, external tilesets, isometric maps, and errors (named
//! features, missing files, truncated and corrupted files never panic).
#![cfg(feature = "tiled")]

use base64::Engine;
use std::io::Write;
use std::path::{Path, PathBuf};
use terrane::tiles::demo::{demo_map_json, demo_map_tmx};
use terrane::tiles::{
    load_atlases, load_map, parse_tiled_json, parse_tmx, Layer, ObjectShape, Orientation, TilePos,
    TiledError,
};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("terrane-tmx-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn demo_tmx_equals_the_json_map() {
    let dir = root().join("assets");
    let j = parse_tiled_json(&demo_map_json("demo_tiles.png"), &dir).unwrap();
    let t = parse_tmx(
        demo_map_tmx("demo_tiles.png").as_bytes(),
        &dir.join("demo.tmx"),
    )
    .unwrap();
    assert_eq!(t.map, j.map);
    assert_eq!(t.tilesets, j.tilesets);
    assert_eq!(t.images, j.images);
    // The committed file is the generator's, and loads by extension with its atlas.
    let file = std::fs::read_to_string(dir.join("demo.tmx")).unwrap();
    assert_eq!(
        file,
        demo_map_tmx("demo_tiles.png"),
        "regenerate with `terrane tiles demo`"
    );
    let mut m = load_map(dir.join("demo.tmx")).unwrap();
    assert_eq!(m.map, j.map);
    assert_eq!(load_atlases(&mut m).unwrap().len(), 1);
}

/// A 3×2 map whose single layer is written with `data` (the `<data>` element).
fn small_map(extra_tileset: &str, data: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" orientation="orthogonal" renderorder="right-down" width="3" height="2" tilewidth="8" tileheight="8" infinite="0">
 <tileset firstgid="1" name="a" tilewidth="8" tileheight="8" tilecount="8" columns="4">
  <image source="a.png" width="32" height="16"/>
 </tileset>
 {extra_tileset}
 <layer id="1" name="l" width="3" height="2">
  {data}
 </layer>
</map>"#
    )
}

const GIDS: [u32; 6] = [1, 0, 3 | 0x8000_0000, 0, 8 | 0x4000_0000, 2];

fn check_small(m: &terrane::tiles::TiledMap) {
    let l = m.map.tile_layer(0).unwrap();
    let got: Vec<(i32, i32, u32, bool, bool)> = l
        .tiles()
        .map(|(p, t)| (p.x, p.y, t.gid, t.flip_h, t.flip_v))
        .collect();
    let mut want = vec![
        (0, 0, 1, false, false),
        (2, 0, 3, true, false),
        (1, 1, 8, false, true),
        (2, 1, 2, false, false),
    ];
    want.sort_by_key(|w| (w.0, w.1));
    let mut got = got;
    got.sort_by_key(|w| (w.0, w.1));
    assert_eq!(got, want);
}

fn le_bytes() -> Vec<u8> {
    GIDS.iter().flat_map(|g| g.to_le_bytes()).collect()
}

#[test]
fn every_layer_encoding_reads_the_same_tiles() {
    let b64 = |b: &[u8]| base64::engine::general_purpose::STANDARD.encode(b);
    let csv = GIDS
        .iter()
        .map(|g| g.to_string())
        .collect::<Vec<_>>()
        .join(",");
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    z.write_all(&le_bytes()).unwrap();
    let zlib = z.finish().unwrap();
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    gz.write_all(&le_bytes()).unwrap();
    let gzip = gz.finish().unwrap();
    for data in [
        format!(r#"<data encoding="csv">{csv}</data>"#),
        format!(r#"<data encoding="base64">{}</data>"#, b64(&le_bytes())),
        format!(
            r#"<data encoding="base64" compression="zlib">{}</data>"#,
            b64(&zlib)
        ),
        format!(
            r#"<data encoding="base64" compression="gzip">{}</data>"#,
            b64(&gzip)
        ),
    ] {
        let m = parse_tmx(small_map("", &data).as_bytes(), Path::new("x/m.tmx")).unwrap();
        check_small(&m);
        assert_eq!(m.images, vec![PathBuf::from("x/a.png")]);
    }
    // zstd (the crate cannot: its zstd is a C build) reads the same tiles too; data
    // that is not zstd is an error naming the layer.
    let zstd = ruzstd::encoding::compress_to_vec(
        &le_bytes()[..],
        ruzstd::encoding::CompressionLevel::Fastest,
    );
    let data = format!(
        "<data encoding=\"base64\" compression=\"zstd\">\n   {}\n  </data>",
        b64(&zstd)
    );
    let m = parse_tmx(small_map("", &data).as_bytes(), Path::new("x/m.tmx")).unwrap();
    check_small(&m);
    let bad = format!(
        r#"<data encoding="base64" compression="zstd">{}</data>"#,
        b64(&zlib)
    );
    match parse_tmx(small_map("", &bad).as_bytes(), Path::new("m.tmx")) {
        Err(e) => assert!(e.to_string().contains("\"l\""), "{e}"),
        Ok(_) => panic!("zlib bytes read as zstd"),
    }
    // An infinite map's zstd chunks.
    let chunk = |x: i32, gids: &[u32]| {
        let raw: Vec<u8> = gids.iter().flat_map(|g| g.to_le_bytes()).collect();
        let z = ruzstd::encoding::compress_to_vec(
            &raw[..],
            ruzstd::encoding::CompressionLevel::Fastest,
        );
        format!(
            r#"<chunk x="{x}" y="0" width="2" height="1">{}</chunk>"#,
            b64(&z)
        )
    };
    let inf = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" orientation="orthogonal" renderorder="right-down" width="3" height="2" tilewidth="8" tileheight="8" infinite="1">
 <tileset firstgid="1" name="a" tilewidth="8" tileheight="8" tilecount="8" columns="4"><image source="a.png" width="32" height="16"/></tileset>
 <layer id="1" name="l" width="3" height="2"><data encoding="base64" compression="zstd">{}{}</data></layer>
</map>"#,
        chunk(0, &[1, 2]),
        chunk(-2, &[0, 5])
    );
    let m = parse_tmx(inf.as_bytes(), Path::new("i.tmx")).unwrap();
    let l = m.map.tile_layer(0).unwrap();
    let mut got: Vec<(i32, i32, u32)> = l.tiles().map(|(p, t)| (p.x, p.y, t.gid)).collect();
    got.sort();
    assert_eq!(got, vec![(-1, 0, 5), (0, 0, 1), (1, 0, 2)]);
}

#[test]
fn external_tilesets_are_read_and_missing_files_are_named() {
    let dir = tmpdir("ext");
    std::fs::write(
        dir.join("b.tsx"),
        r#"<?xml version="1.0" encoding="UTF-8"?>
<tileset version="1.10" name="b" tilewidth="8" tileheight="8" tilecount="4" columns="2">
 <image source="b.png" width="16" height="16"/>
 <tile id="1"><properties><property name="solid" type="bool" value="true"/></properties></tile>
</tileset>"#,
    )
    .unwrap();
    let csv = "1,0,9,0,10,2";
    let text = small_map(
        r#"<tileset firstgid="9" source="b.tsx"/>"#,
        &format!(r#"<data encoding="csv">{csv}</data>"#),
    );
    std::fs::write(dir.join("m.tmx"), &text).unwrap();
    let mut m = load_map(dir.join("m.tmx")).unwrap();
    assert_eq!(m.tilesets.len(), 2);
    assert_eq!(m.images[1], dir.join("b.png"));
    // Our gids number the second set right after the first's 8 tiles.
    let l = m.map.tile_layer(0).unwrap();
    let t = l.get(TilePos { x: 1, y: 1 });
    assert_eq!(t.gid, 9 + 1);
    assert!(m.tilesets[1].flag(t.gid - m.tilesets[1].first_gid, "solid"));
    // The missing atlas images are warnings naming each file and its tileset (Tiled
    // opens the map); their tiles are checkers.
    let px = load_atlases(&mut m).unwrap();
    for (file, set) in [("a.png", "\"a\""), ("b.png", "\"b\"")] {
        assert!(
            m.warnings
                .iter()
                .any(|w| w.contains(file) && w.contains(set) && w.contains("checker")),
            "{file}: {:?}",
            m.warnings
        );
    }
    assert_eq!(px[1][..4], terrane::tiles::MISSING_COLORS[0]);
    // A missing .tsx names it.
    std::fs::remove_file(dir.join("b.tsx")).unwrap();
    match load_map(dir.join("m.tmx")) {
        Err(e @ TiledError::Io { .. }) => assert!(e.to_string().contains("b.tsx"), "{e}"),
        other => panic!("{:?}", other.err()),
    }
    match load_map(dir.join("nope.tmx")) {
        Err(e @ TiledError::Io { .. }) => assert!(e.to_string().contains("nope.tmx"), "{e}"),
        other => panic!("{:?}", other.err()),
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn isometric_and_infinite_maps() {
    let mut cells = vec!["0"; 256];
    cells[0] = "2";
    cells[1] = "1";
    let chunk = cells.join(",");
    let text = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" orientation="isometric" renderorder="right-down" width="4" height="4" tilewidth="32" tileheight="16" infinite="1">
 <tileset firstgid="1" name="a" tilewidth="32" tileheight="32" tilecount="2" columns="2">
  <image source="a.png" width="64" height="32"/>
 </tileset>
 <layer id="1" name="l" width="4" height="4">
  <data encoding="csv">
   <chunk x="-16" y="0" width="16" height="16">{chunk}</chunk>
  </data>
 </layer>
 <objectgroup id="2" name="o">
  <object id="1" name="p" x="16" y="16"><point/></object>
  <object id="2" name="s" gid="1" x="32" y="0" width="32" height="32"/>
 </objectgroup>
</map>"#
    );
    let m = parse_tmx(text.as_bytes(), Path::new("iso.tmx")).unwrap();
    assert_eq!(m.map.orientation, Orientation::Isometric);
    let l = m.map.tile_layer(0).unwrap();
    assert_eq!(l.get(TilePos { x: -16, y: 0 }).gid, 2);
    assert_eq!(l.get(TilePos { x: -15, y: 0 }).gid, 1);
    assert_eq!(l.tiles().count(), 2);
    let Layer::Objects(ol) = &m.map.layers[1] else {
        panic!()
    };
    let objects = &ol.objects;
    // Object (16, 16) is tile-space (1, 1), the bottom vertex of tile (0, 0): world
    // (16, 16).
    assert_eq!(
        (
            objects[0].name.as_str(),
            objects[0].x,
            objects[0].y,
            &objects[0].shape
        ),
        ("p", 16.0, 16.0, &ObjectShape::Point)
    );
    // A tile object at tile-space (2, 0) = world (48, 16), anchored bottom-centre.
    let o = &objects[1];
    assert!(
        o.tile().is_some() && o.x == 48.0 - 16.0 && o.y == 16.0 - 32.0,
        "{o:?}"
    );
}

#[test]
fn unsupported_features_are_named_and_bad_files_never_panic() {
    let base = demo_map_tmx("demo_tiles.png");
    let named = |text: String, what: &str| match parse_tmx(text.as_bytes(), Path::new("m.tmx")) {
        Err(TiledError::Unsupported(m)) => assert!(m.contains(what), "{what}: {m}"),
        Err(e) => panic!("{what}: got {e}"),
        Ok(_) => panic!("{what}: accepted"),
    };
    named(
        base.replace("orientation=\"orthogonal\"", "orientation=\"oblique\""),
        "Oblique",
    );
    // A layer with fewer tiles than its size is invalid, not a panic inside the crate.
    let short = small_map("", r#"<data encoding="csv">1,2</data>"#);
    assert!(matches!(
        parse_tmx(short.as_bytes(), Path::new("m.tmx")),
        Err(TiledError::Invalid(_))
    ));
    // Every truncation, and seeded byte corruptions: an error or a map, never a panic.
    let bytes = base.as_bytes();
    for n in (0..bytes.len()).step_by(7) {
        let _ = parse_tmx(&bytes[..n], Path::new("m.tmx"));
    }
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    for _ in 0..1500 {
        let mut b = bytes.to_vec();
        for _ in 0..3 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let i = (s % b.len() as u64) as usize;
            b[i] = (s >> 32) as u8;
        }
        let _ = parse_tmx(&b, Path::new("m.tmx"));
    }
}

/// Every object shape Tiled writes is read as data, in TMX and in JSON alike, and the
/// image layer beside them is read too.
#[test]
fn every_object_shape_is_data_and_image_layers_are_read() {
    let shapes_tmx = r#"<objectgroup id="3" name="objects">
  <object id="1" name="spawn" type="spawn" x="64" y="64"><point/></object>
  <object id="2" name="zone" x="48" y="48" width="400" height="200" rotation="30"/>
  <object id="4" name="pond" x="10" y="20" width="30" height="12"><ellipse/></object>
  <object id="5" name="pill" x="1" y="2" width="40" height="10"><capsule/></object>
  <object id="6" name="rock" x="100" y="100"><polygon points="0,0 16,0 8,-12"/></object>
  <object id="7" name="path" x="5" y="6" visible="0"><polyline points="0,0 10,5 20,0"/></object>
  <object id="8" name="sign" x="7" y="8" width="50" height="20"><text wrap="1">Hello</text></object>
 </objectgroup>
 <imagelayer id="9" name="sky" repeatx="1"><image source="sky.png" width="4" height="4"/></imagelayer>"#;
    let base = demo_map_tmx("demo_tiles.png");
    let start = base.find("<objectgroup").unwrap();
    let end = base.find("</objectgroup>").unwrap() + "</objectgroup>".len();
    let tmx = format!("{}{}{}", &base[..start], shapes_tmx, &base[end..]);
    let m = parse_tmx(tmx.as_bytes(), Path::new("m.tmx")).unwrap();

    let json = demo_map_json("demo_tiles.png");
    let start = json.find(r#"{"type":"objectgroup""#).unwrap();
    let end = json[start..].find("]}").unwrap() + start + 2;
    let shapes_json = r#"{"type":"objectgroup","name":"objects","objects":[
   {"id":1,"name":"spawn","type":"spawn","point":true,"x":64,"y":64},
   {"id":2,"name":"zone","x":48,"y":48,"width":400,"height":200,"rotation":30},
   {"id":4,"name":"pond","ellipse":true,"x":10,"y":20,"width":30,"height":12},
   {"id":5,"name":"pill","capsule":true,"x":1,"y":2,"width":40,"height":10},
   {"id":6,"name":"rock","x":100,"y":100,"polygon":[{"x":0,"y":0},{"x":16,"y":0},{"x":8,"y":-12}]},
   {"id":7,"name":"path","x":5,"y":6,"visible":false,"polyline":[{"x":0,"y":0},{"x":10,"y":5},{"x":20,"y":0}]},
   {"id":8,"name":"sign","x":7,"y":8,"width":50,"height":20,"text":{"text":"Hello","wrap":true}}]},
  {"type":"imagelayer","name":"sky","image":"sky.png","imagewidth":4,"imageheight":4,"repeatx":true}"#;
    let json = format!("{}{}{}", &json[..start], shapes_json, &json[end..]);
    let j = parse_tiled_json(&json, Path::new(".")).unwrap();

    for (what, m) in [("tmx", &m), ("json", &j)] {
        // The image layer is read, with a one-tile tileset of its own after the map's.
        assert!(m.warnings.is_empty(), "{what}: {:?}", m.warnings);
        let sky = m
            .map
            .layers
            .iter()
            .find_map(|l| match l {
                Layer::Image(l) => Some(l),
                _ => None,
            })
            .unwrap();
        assert_eq!(
            (sky.name.as_str(), sky.repeat_x, sky.repeat_y),
            ("sky", true, false)
        );
        let set = m.tilesets.last().unwrap();
        assert_eq!(
            (set.first_gid, set.tile_count(), set.image_width),
            (sky.tile.gid, 1, 4),
            "{what}"
        );
        assert!(m.images.last().unwrap().ends_with("sky.png"), "{what}");
        let objects = m
            .map
            .layers
            .iter()
            .find_map(|l| match l {
                Layer::Objects(l) => Some(&l.objects),
                _ => None,
            })
            .unwrap();
        let got: Vec<(&str, &str, f32, f32, f32, f32)> = objects
            .iter()
            .map(|o| (o.name.as_str(), o.shape.kind(), o.x, o.y, o.width, o.height))
            .collect();
        assert_eq!(
            got,
            vec![
                ("spawn", "point", 64.0, 64.0, 0.0, 0.0),
                ("zone", "rectangle", 48.0, 48.0, 400.0, 200.0),
                ("pond", "ellipse", 10.0, 20.0, 30.0, 12.0),
                ("pill", "capsule", 1.0, 2.0, 40.0, 10.0),
                ("rock", "polygon", 100.0, 100.0, 0.0, 0.0),
                ("path", "polyline", 5.0, 6.0, 0.0, 0.0),
                ("sign", "text", 7.0, 8.0, 50.0, 20.0),
            ],
            "{what}"
        );
        assert_eq!(
            (objects[0].class.as_str(), objects[0].id),
            ("spawn", 1),
            "{what}"
        );
        assert_eq!(objects[1].rotation, 30.0, "{what}");
        assert_eq!(
            objects[4].shape,
            ObjectShape::Polygon(vec![[0.0, 0.0], [16.0, 0.0], [8.0, -12.0]]),
            "{what}"
        );
        assert!(!objects[5].visible && objects[4].visible, "{what}");
        assert_eq!(
            objects[6].shape,
            ObjectShape::Text(terrane::tiles::TextObject {
                wrap: true,
                ..terrane::tiles::TextObject::new("Hello")
            }),
            "{what}"
        );
    }
}

/// External tilesets: a JSON map with a `.tsj` or a `.tsx` tileset, and a TMX map with a
/// `.tsj` one, read exactly like the embedded tileset (paths relative to the tileset).
#[test]
fn external_json_and_tsx_tilesets_read_like_embedded_ones() {
    let dir = std::env::temp_dir().join(format!("terrane-ext-ts-{}", std::process::id()));
    let sets = dir.join("sets");
    std::fs::create_dir_all(&sets).unwrap();
    let json = demo_map_json("../demo_tiles.png");
    let embedded = parse_tiled_json(&json, &sets).unwrap();

    // The embedded JSON tileset, without its firstgid, as sets/demo.tsj.
    let start = json.find(r#""tilesets":["#).unwrap() + r#""tilesets":["#.len();
    let end = json.rfind(']').unwrap();
    let tsj = json[start..end].replace(r#""firstgid":1,"#, "");
    std::fs::write(sets.join("demo.tsj"), &tsj).unwrap();
    // The TMX map's tileset element as sets/demo.tsx.
    let tmx = demo_map_tmx("../demo_tiles.png");
    let t0 = tmx.find("<tileset").unwrap();
    let t1 = tmx.find("</tileset>").unwrap() + "</tileset>".len();
    let tsx = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{}\n",
        tmx[t0..t1].replace(" firstgid=\"1\"", "")
    );
    std::fs::write(sets.join("demo.tsx"), tsx).unwrap();

    let check = |m: &terrane::tiles::TiledMap, what: &str| {
        assert_eq!(m.tilesets, embedded.tilesets, "{what}");
        assert_eq!(
            m.images[0].canonicalize().ok(),
            dir.join("demo_tiles.png").canonicalize().ok(),
            "{what}: {:?}",
            m.images
        );
        assert_eq!(m.images[0].file_name().unwrap(), "demo_tiles.png", "{what}");
        assert_eq!(m.map.layers.len(), embedded.map.layers.len(), "{what}");
    };
    // `canonicalize` needs the file: write the atlas beside the map.
    std::fs::write(dir.join("demo_tiles.png"), b"not read here").unwrap();
    let entry = |src: &str| format!(r#""tilesets":[{{"firstgid":1,"source":"{src}"}}]"#);
    let json_with = |src: &str| {
        format!(
            "{}{}{}",
            &json[..start - r#""tilesets":["#.len()],
            entry(src),
            &json[end + 1..]
        )
    };
    for src in ["sets/demo.tsj", "sets/demo.tsx"] {
        let m = parse_tiled_json(&json_with(src), &dir).unwrap_or_else(|e| panic!("{src}: {e}"));
        check(&m, src);
    }
    // A TMX map that refers to the JSON tileset.
    let tmx_with = format!(
        "{}<tileset firstgid=\"1\" source=\"sets/demo.tsj\"/>{}",
        &tmx[..t0],
        &tmx[t1..]
    );
    std::fs::write(dir.join("m.tmx"), &tmx_with).unwrap();
    let m = load_map(dir.join("m.tmx")).unwrap();
    check(&m, "tmx + tsj");
    let from_tmx = parse_tmx(tmx.as_bytes(), &dir.join("embedded.tmx")).unwrap();
    assert_eq!(m.tilesets, from_tmx.tilesets);
    // A broken tileset file is an error naming it.
    std::fs::write(sets.join("demo.tsj"), "{ not json").unwrap();
    let e = parse_tiled_json(&json_with("sets/demo.tsj"), &dir)
        .unwrap_err()
        .to_string();
    assert!(e.contains("demo.tsj"), "{e}");
    let e = load_map(dir.join("m.tmx")).unwrap_err().to_string();
    assert!(e.contains("demo.tsj"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Older maps Tiled still opens: tilesets without `tilecount` (inline and in a `.tsx`)
/// read as Tiled infers them, the same as the complete file.
#[test]
fn tilesets_without_a_tile_count_read_as_tiled_infers_them() {
    let dir = tmpdir("old");
    let tmx = demo_map_tmx("demo_tiles.png");
    let full = parse_tmx(tmx.as_bytes(), &dir.join("full.tmx")).unwrap();
    let old = tmx.replace(" tilecount=\"8\" columns=\"4\"", "");
    assert_ne!(old, tmx);
    let m = parse_tmx(old.as_bytes(), &dir.join("old.tmx")).unwrap();
    assert_eq!(m.tilesets, full.tilesets);
    // The same tileset as an old external .tsx.
    let t0 = old.find("<tileset").unwrap();
    let t1 = old.find("</tileset>").unwrap() + "</tileset>".len();
    let tsx = old[t0..t1].replace(" firstgid=\"1\"", "");
    std::fs::write(
        dir.join("old.tsx"),
        format!("<?xml version=\"1.0\"?>\n{tsx}\n"),
    )
    .unwrap();
    let ext = format!(
        "{}<tileset firstgid=\"1\" source=\"old.tsx\"/>{}",
        &old[..t0],
        &old[t1..]
    );
    std::fs::write(dir.join("ext.tmx"), ext).unwrap();
    let m = load_map(dir.join("ext.tmx")).unwrap();
    assert_eq!(m.tilesets, full.tilesets);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Image-collection tilesets (one image per tile, ids with gaps, images of several
/// sizes), in JSON and TMX: packed into one atlas at load and drawn pixel for pixel like
/// the source images, bottom-aligned to their cells; the scene's draw list equals the
/// brute-force one.
#[test]
fn image_collection_tilesets_are_packed_and_drawn() {
    use terrane::tiles::{open_map, render_view, TileScene, View2};
    let dir = tmpdir("coll");
    // (id, width, height): ids 1, 3 and 4 are absent.
    let imgs = [(0u32, 16u32, 16u32), (2, 32, 48), (5, 8, 8)];
    let pixel = |id: u32, x: u32, y: u32| {
        image::Rgba([
            (id * 70 + x * 5) as u8,
            (y * 5) as u8,
            200 - id as u8 * 30,
            255,
        ])
    };
    for &(id, w, h) in &imgs {
        let img = image::RgbaImage::from_fn(w, h, |x, y| pixel(id, x, y));
        img.save(dir.join(format!("t{id}.png"))).unwrap();
    }
    // Tiles: gid 1 (id 0) at (0, 0), gid 3 (id 2) at (1, 2), gid 6 (id 5) at (3, 1).
    let data = [1u32, 0, 0, 0, 0, 0, 0, 6, 0, 3, 0, 0];
    let csv = data.map(|g| g.to_string()).join(",");
    let tiles_json: Vec<String> = imgs
        .iter()
        .map(|(id, w, h)| {
            format!(r#"{{"id":{id},"image":"t{id}.png","imagewidth":{w},"imageheight":{h}}}"#)
        })
        .collect();
    let json = format!(
        r#"{{"orientation":"orthogonal","tilewidth":16,"tileheight":16,"width":4,"height":3,
  "layers":[{{"type":"tilelayer","name":"l","width":4,"height":3,"data":[{csv}]}}],
  "tilesets":[{{"firstgid":1,"name":"things","tilewidth":32,"tileheight":48,"tilecount":6,"columns":0,
    "tiles":[{}]}}]}}"#,
        tiles_json.join(",")
    );
    let tiles_tmx: String = imgs
        .iter()
        .map(|(id, w, h)| {
            format!(
                r#"<tile id="{id}"><image source="t{id}.png" width="{w}" height="{h}"/></tile>"#
            )
        })
        .collect();
    let tmx = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" orientation="orthogonal" renderorder="right-down" width="4" height="3" tilewidth="16" tileheight="16" infinite="0">
 <tileset firstgid="1" name="things" tilewidth="32" tileheight="48" tilecount="6" columns="0">{tiles_tmx}</tileset>
 <layer id="1" name="l" width="4" height="3"><data encoding="csv">{csv}</data></layer>
</map>"#
    );
    std::fs::write(dir.join("c.tmj"), json).unwrap();
    std::fs::write(dir.join("c.tmx"), tmx).unwrap();
    let mut shots = Vec::new();
    for name in ["c.tmj", "c.tmx"] {
        let m = open_map(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        let set = &m.tilesets[0];
        assert!(set.is_collection(), "{name}");
        assert_eq!(set.tile_count(), 6);
        assert_eq!(set.pixel_rect(1), None);
        let atlases = m.loaded_atlases().unwrap();
        let view = View2 {
            x: 0.0,
            y: -48.0,
            zoom: 1.0,
        };
        let pm = render_view(&m.map, &atlases, 64, 96, view, 0).unwrap();
        let at = |x: u32, y: u32| {
            let p = pm.pixel(x, y).unwrap();
            [p.red(), p.green(), p.blue(), p.alpha()]
        };
        // Each image's top-left in the picture: cell (cx, cy), bottom-aligned.
        for &(id, (cx, cy)) in &[(0u32, (0u32, 0u32)), (2, (1, 2)), (5, (3, 1))] {
            let (_, w, h) = imgs.iter().copied().find(|t| t.0 == id).unwrap();
            let (x0, y0) = (cx * 16, (cy * 16 + 16 + 48) - h);
            for y in 0..h {
                for x in 0..w {
                    assert_eq!(
                        at(x0 + x, y0 + y),
                        pixel(id, x, y).0,
                        "{name}: tile {id} at {x},{y}"
                    );
                }
            }
        }
        // The scene (GPU and viewer path) draws the same quads as the brute force.
        let sets: Vec<_> = m.tilesets.clone();
        let mut scene = TileScene::new(m.map.clone(), &sets).unwrap();
        let vb =
            terrane::math::Aabb2::new(glam::Vec2::new(-40.0, -60.0), glam::Vec2::new(90.0, 70.0));
        let mut a = Vec::new();
        scene.prepare(vb, 0, &mut a).unwrap();
        let mut b = Vec::new();
        terrane::tiles::quads_in_range(&m.map, &sets, vb, 0, &mut b);
        assert_eq!(a, b, "{name}");
        assert_eq!(a.len(), 3);
        shots.push(pm.data().to_vec());
    }
    assert_eq!(shots[0], shots[1], "JSON and TMX draw the same");
    // A tile image that is not the size the tileset says is drawn at its real size
    // (the collection repacked), with a warning naming it, as Tiled does.
    image::RgbaImage::from_pixel(5, 7, image::Rgba([9, 8, 7, 255]))
        .save(dir.join("t5.png"))
        .unwrap();
    for name in ["c.tmj", "c.tmx"] {
        let m = open_map(dir.join(name)).unwrap();
        assert!(
            m.warnings
                .iter()
                .any(|w| w.contains("t5.png") && w.contains("5×7") && w.contains("8×8")),
            "{name}: {:?}",
            m.warnings
        );
        let set = &m.tilesets[0];
        let (x, y, w, h) = set.pixel_rect(5).unwrap();
        assert_eq!((w, h), (5, 7), "{name}");
        let px = set.pixels().unwrap();
        let at = ((y * set.image_width + x) * 4) as usize;
        assert_eq!(px[at..at + 4], [9, 8, 7, 255], "{name}");
        // The other tiles keep their images.
        let (x, y, w, h) = set.pixel_rect(2).unwrap();
        assert_eq!((w, h), (32, 48));
        let at = (((y + 1) * set.image_width + x + 1) * 4) as usize;
        assert_eq!(px[at..at + 4], pixel(2, 1, 1).0, "{name}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
