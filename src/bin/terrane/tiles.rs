//! `terrane tiles`: the 2D viewer, a CPU render of a view, the demo content.

use crate::args::{TilesRenderArgs, TilesViewArgs};
use crate::Res;
use std::path::Path;

/// `terrane tiles demo --out DIR`: the demo tileset and map (JSON and TMX).
pub fn demo(out: &Path) -> Res<()> {
    use terrane::tiles::demo::{demo_atlas_rgba, demo_map_json, demo_map_tmx};
    std::fs::create_dir_all(out)?;
    let png = out.join("demo_tiles.png");
    image::RgbaImage::from_raw(64, 32, demo_atlas_rgba())
        .ok_or("demo atlas size")?
        .save(&png)?;
    let map = out.join("demo.tmj");
    std::fs::write(&map, demo_map_json("demo_tiles.png"))?;
    let tmx = out.join("demo.tmx");
    std::fs::write(&tmx, demo_map_tmx("demo_tiles.png"))?;
    println!("{}, {} and {}", png.display(), map.display(), tmx.display());
    Ok(())
}

/// `terrane tiles render`: one view of a map through the CPU renderer.
pub fn render(a: &TilesRenderArgs) -> Res<()> {
    use terrane::tiles::{render_view, View2};
    let c: Vec<&str> = a.camera.split(',').map(str::trim).collect();
    let parsed = match c.as_slice() {
        [x, y, z] => match (x.parse::<f32>(), y.parse::<f32>(), z.parse::<u32>()) {
            (Ok(x), Ok(y), Ok(z)) if x.is_finite() && y.is_finite() && z > 0 => Some((x, y, z)),
            _ => None,
        },
        _ => None,
    };
    let (x, y, zoom) = parsed.ok_or_else(|| {
        format!(
            "--camera {:?}: x,y,zoom (world pixels of the top-left corner and a whole zoom \
             of at least 1), e.g. -64,0,2",
            a.camera
        )
    })?;
    let m = opened(a.map.as_deref(), a.objects)?;
    let atlases = m.loaded_atlases()?;
    let t0 = std::time::Instant::now();
    let pm = render_view(
        &m.map,
        &atlases,
        a.width,
        a.height,
        View2 {
            x,
            y,
            zoom: zoom as f32,
        },
        a.time_ms,
    )?;
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    pm.save_png(&a.out)?;
    println!(
        "{}: {}x{} at zoom {zoom} from {} ({} layers), drawn in {ms:.1} ms",
        a.out.display(),
        a.width,
        a.height,
        a.map
            .as_deref()
            .map_or("the built-in demo map".into(), |p| p.display().to_string()),
        m.map.layers.len()
    );
    Ok(())
}

#[cfg(feature = "viewer")]
pub fn run_tiles_viewer(a: &TilesViewArgs) -> Res<()> {
    let m = opened(a.map.as_deref(), a.objects)?;
    let (script, fixed_dt) = a.scripted.load()?;
    terrane::viewer::run_tiles(
        m,
        terrane::viewer::TilesViewerOptions {
            frames: a.window.frames,
            screenshot: a.window.screenshot.clone(),
            size: Some((a.window.width, a.window.height)),
            sprites: a.sprites,
            sprite_gid: a.sprite_gid,
            script,
            fixed_dt,
            report: a.scripted.report.clone(),
            ..Default::default()
        },
    )?;
    Ok(())
}

#[cfg(not(feature = "viewer"))]
pub fn run_tiles_viewer(_a: &TilesViewArgs) -> Res<()> {
    Err("this terrane was built without the `viewer` feature; `terrane tiles render` draws a view on the CPU".into())
}

/// The map at `path` (the built-in demo map when `None`) ready to draw, its shape,
/// point and text objects drawn when `objects`; its warnings printed.
fn opened(path: Option<&Path>, objects: bool) -> Res<terrane::tiles::TiledMap> {
    let style = terrane::tiles::ObjectStyle::default();
    let mut m = match path {
        // (open_map draws them.)
        Some(p) => terrane::tiles::open_map(p)?,
        None => {
            let mut m = demo_map()?;
            m.draw_objects(Some(&style));
            m
        }
    };
    if !objects {
        m.draw_objects(None);
    }
    for w in &m.warnings {
        eprintln!("terrane: warning: {w}");
    }
    Ok(m)
}

/// The built-in demo map with its atlas (what `terrane tiles demo` writes).
#[cfg(not(feature = "tiled"))]
fn demo_map() -> Res<terrane::tiles::TiledMap> {
    Err("the built-in demo map needs terrane's `tiled` feature".into())
}

/// The built-in demo map with its atlas (what `terrane tiles demo` writes).
#[cfg(feature = "tiled")]
fn demo_map() -> Res<terrane::tiles::TiledMap> {
    use terrane::tiles::demo::{demo_atlas_rgba, demo_map_json};
    let mut m = terrane::tiles::parse_tiled_json(
        &demo_map_json("demo_tiles.png"),
        std::path::Path::new("."),
    )?;
    m.tilesets[0].set_pixels(demo_atlas_rgba())?;
    Ok(m)
}
