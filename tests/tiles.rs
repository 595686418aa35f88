//! The CPU tile renderer on the demo map, compared exactly with goldens, and the demo
//! assets kept equal to what the generator writes.
#![cfg(feature = "tiled")]

mod common;

use std::path::PathBuf;
use terrane::tiles::demo::{demo_atlas_rgba, demo_map_json};
use terrane::tiles::{load_atlases, load_tiled_json, open_map, render_view, View2};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn demo_assets_match_the_generator() {
    let map = std::fs::read_to_string(root().join("assets/demo.tmj")).unwrap();
    assert_eq!(
        map,
        demo_map_json("demo_tiles.png"),
        "regenerate with `terrane tiles demo --out assets`"
    );
    let img = image::open(root().join("assets/demo_tiles.png"))
        .unwrap()
        .to_rgba8();
    assert_eq!(img.into_raw(), demo_atlas_rgba());
}

#[test]
fn cpu_views_match_goldens_exactly() {
    let m = open_map(root().join("assets/demo.tmj")).unwrap();
    let atlases = m.loaded_atlases().unwrap();
    for (name, view, t) in [
        (
            "tiles_zoom1",
            View2 {
                x: 0.0,
                y: 0.0,
                zoom: 1.0,
            },
            0,
        ),
        (
            "tiles_zoom3_water",
            View2 {
                x: 180.0,
                y: 120.0,
                zoom: 3.0,
            },
            500,
        ),
    ] {
        let pm = render_view(&m.map, &atlases, 320, 200, view, t).unwrap();
        common::check_golden(
            name,
            pm.width(),
            pm.height(),
            &common::pixmap_rgba(&pm),
            common::Tolerance::Exact,
        );
    }
    // Animation shows: the water frame differs over time.
    let at = |t| {
        let v = View2 {
            x: 240.0,
            y: 160.0,
            zoom: 1.0,
        };
        render_view(&m.map, &atlases, 64, 64, v, t).unwrap()
    };
    let (a, b) = (at(0), at(500));
    assert_ne!(a.data(), b.data());
}

/// A loaded map's tilesets carry their pixels; a map parsed without its images says
/// which image is missing instead of drawing nothing.
#[test]
fn opened_tilesets_carry_their_pixels() {
    let m = open_map(root().join("assets/demo.tmj")).unwrap();
    assert_eq!(m.tilesets[0].pixels(), Some(&demo_atlas_rgba()[..]));
    // Its tileset and the baked images of its point and rectangle objects.
    assert_eq!(m.loaded_atlases().unwrap().len(), 2);
    assert_eq!(m.tilesets[1].name, terrane::tiles::OBJECT_ART_TILESET);
    // The separate path still agrees.
    let mut bare = load_tiled_json(root().join("assets/demo.tmj")).unwrap();
    assert_eq!(load_atlases(&mut bare).unwrap()[0], demo_atlas_rgba());
    let e = bare.loaded_atlases().err().expect("no pixels loaded");
    assert!(e.to_string().contains("demo_tiles.png"), "{e}");
    // Wrong-sized pixels are refused.
    let mut set = bare.tilesets[0].clone();
    assert!(set.set_pixels(vec![0; 12]).is_err());
}
