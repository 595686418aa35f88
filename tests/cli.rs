//! The `terrane` command line as a user types it: negative numbers as separate
//! arguments, errors that name the flag, output paths whose extension decides (or is
//! refused), the built-in demo map without `--map`.
#![cfg(feature = "cli")]

use std::path::PathBuf;
use std::process::{Command, Output};

fn terrane(dir: &PathBuf, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_terrane"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run terrane")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("terrane-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Whether `o` failed for want of a GPU adapter (the test then skips, saying why;
/// with `TERRANE_REQUIRE_GPU=1` that is a failure).
#[cfg(feature = "gpu")]
fn skipped_without_gpu(o: &Output) -> bool {
    if o.status.success() || !stderr(o).contains("no GPU adapter") {
        return false;
    }
    assert_ne!(
        std::env::var("TERRANE_REQUIRE_GPU").as_deref(),
        Ok("1"),
        "{}",
        stderr(o)
    );
    eprintln!("skipping: {}", stderr(o));
    true
}

#[test]
fn negative_numbers_are_values_and_bad_values_name_their_flag() {
    let dir = scratch("neg");
    let o = terrane(
        &dir,
        &[
            "map",
            "--size",
            "129",
            "--camera",
            "-40,300,-20",
            "--yaw",
            "-45",
            "--pitch",
            "-30",
            "--out",
            "m.png",
            "--map-size",
            "64",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.join("m.png").exists());
    let o = terrane(&dir, &["map", "--size", "129", "--pitch", "steep"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--pitch"), "{}", stderr(&o));
    let o = terrane(&dir, &["map", "--size", "129", "--camera", "1,2"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--camera"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn output_extensions_decide_or_are_refused() {
    let dir = scratch("out");
    // A PNG-only command refuses another extension, naming the flag.
    let o = terrane(&dir, &["map", "--size", "129", "--out", "m.jpg"]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("--out") && e.contains(".png"), "{e}");
    assert!(!dir.join("m.jpg").exists());
    // Heightmap outputs: the extension picks the format; an unknown one is refused.
    let o = terrane(&dir, &["generate", "--size", "65", "--out", "g.tif"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = terrane(&dir, &["generate", "--size", "65", "--out", "g.bmp"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--out"), "{}", stderr(&o));
    // `import` writes what its --out names: a GeoTIFF stays a GeoTIFF.
    let o = terrane(&dir, &["import", "g.tif", "--out", "back.tif", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let json = String::from_utf8_lossy(&o.stdout);
    assert!(json.contains("\"out_format\": \"geo-tiff\""), "{json}");
    let bytes = std::fs::read(dir.join("back.tif")).unwrap();
    assert!(bytes.starts_with(b"II*\0") || bytes.starts_with(b"MM\0*"));
    let o = terrane(&dir, &["import", "g.tif", "--out", "back.png"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read(dir.join("back.png"))
        .unwrap()
        .starts_with(b"\x89PNG"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn tiles_render_without_a_map_draws_the_built_in_demo() {
    // From a folder with no assets/: the demo comes from the binary.
    let dir = scratch("tiles");
    let o = terrane(
        &dir,
        &[
            "tiles", "render", "--out", "t.png", "--width", "64", "--height", "48", "--camera",
            "-8,-8,1",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("built-in demo"));
    assert!(dir.join("t.png").exists());
    // The demo's spawn point and bounce zone are drawn unless --objects off: the
    // bounce zone's outline runs along x = 48 … 448 at y = 48 (screen (56, 56) here).
    let view = [
        "tiles", "render", "--width", "64", "--height", "64", "--camera", "-8,-8,1", "--out",
    ];
    let with = terrane(&dir, &[&view[..], &["on.png", "--objects", "on"]].concat());
    let without = terrane(
        &dir,
        &[&view[..], &["off.png", "--objects", "off"]].concat(),
    );
    assert!(
        with.status.success() && without.status.success(),
        "{}",
        stderr(&without)
    );
    let px = |f: &str| {
        image::open(dir.join(f))
            .unwrap()
            .to_rgba8()
            .get_pixel(60, 56)
            .0
    };
    assert_ne!(px("on.png"), px("off.png"));
    let bad = terrane(
        &dir,
        &[&view[..], &["x.png", "--objects", "maybe"]].concat(),
    );
    assert!(
        !bad.status.success() && stderr(&bad).contains("--objects"),
        "{}",
        stderr(&bad)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Output into a pipe that is already closed (`terrane … | head -1` after `head` has
/// gone) ends the process quietly, as other tools do, instead of a panic.
#[cfg(unix)]
#[test]
fn a_closed_stdout_is_not_a_panic() {
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_terrane"))
        .args(["bench", "lod", "--size", "65", "--frames", "3", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_ne!(out.status.code(), Some(101), "{err}");
}

/// `render --stream` draws a tiled GeoTIFF from disk, and the same frame as loading
/// it; `--stream` on a file that cannot stream is an error naming the flag.
#[cfg(feature = "gpu")]
#[test]
fn render_streams_a_tiled_geotiff_like_the_loaded_one() {
    let dir = scratch("stream-render");
    let o = terrane(&dir, &["generate", "--size", "1025", "--out", "g.tif"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let shot = |out: &str, stream: bool| {
        let mut args = vec![
            "render",
            "--heightmap",
            "g.tif",
            "--width",
            "160",
            "--height",
            "90",
            "--camera",
            "500,500,1100",
            "--pitch",
            "-25",
            "--out",
            out,
        ];
        if stream {
            args.push("--stream");
        }
        terrane(&dir, &args)
    };
    let o = shot("mem.png", false);
    if skipped_without_gpu(&o) {
        return;
    }
    assert!(o.status.success(), "{}", stderr(&o));
    let o = shot("st.png", true);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("streamed g.tif") && out.contains("0 missing"),
        "{out}"
    );
    assert_eq!(
        std::fs::read(dir.join("mem.png")).unwrap(),
        std::fs::read(dir.join("st.png")).unwrap()
    );
    let o = terrane(&dir, &["generate", "--size", "65", "--out", "g.png"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = terrane(&dir, &["render", "--heightmap", "g.png", "--stream"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--stream"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The CLI never changes what it computes by path: a GDAL COG with a NoData box,
/// imported whole and with `--stream` (both with the default `--fill nearest`, the
/// push–pull fill), gives the same heights, spacing and origin, both outputs keep the
/// source's georeferencing, and they are the same file.
#[test]
fn import_whole_and_streamed_give_the_same_terrain() {
    use terrane::heightfield::{GeoTiffOptions, Heightfield};
    let dir = scratch("import-stream");
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/gdal_cog_f32_deflate.tif");
    let s = src.to_str().unwrap();
    let o = terrane(&dir, &["import", s, "--out", "whole.tif"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = terrane(&dir, &["import", s, "--stream", "--out", "streamed.tif"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let load =
        |p: &str| Heightfield::from_geotiff_path(dir.join(p), &GeoTiffOptions::default()).unwrap();
    let (a, ra) = load("whole.tif");
    let (b, rb) = load("streamed.tif");
    let (orig, _) = Heightfield::from_geotiff_path(&src, &GeoTiffOptions::default()).unwrap();
    assert_eq!((a.width(), a.depth(), a.spacing()), (300, 200, 2.0));
    assert_eq!(
        (a.width(), a.depth(), a.spacing(), a.origin()),
        (b.width(), b.depth(), b.spacing(), b.origin())
    );
    let bits = |h: &Heightfield| h.heights().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert!(bits(&a) == bits(&b), "the streamed import's heights differ");
    assert!(
        bits(&a) == bits(&orig),
        "the import is not the source's whole load"
    );
    assert_eq!(ra.geo_origin, rb.geo_origin);
    // The same file, byte for byte (Deflate both ways by default).
    let (fa, fb) = (
        std::fs::read(dir.join("whole.tif")).unwrap(),
        std::fs::read(dir.join("streamed.tif")).unwrap(),
    );
    assert!(
        fa == fb,
        "whole {} bytes, streamed {} bytes",
        fa.len(),
        fb.len()
    );
    assert_eq!(ra.crs, rb.crs);
    assert!(
        ra.crs.as_ref().is_some_and(|c| c.epsg == Some(32633)),
        "{:?}",
        ra.crs
    );
    // The filled box is a blend of its borders, not a constant.
    let boxed: Vec<f32> = (55..65)
        .flat_map(|z| (110..130).map(move |x| (x, z)))
        .map(|(x, z)| a.get(x, z))
        .collect();
    assert!(boxed.iter().any(|&v| v != boxed[0]), "{boxed:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `render --help` lists the look's flags; bad look values name their flag (and the
/// file); a splat map, a sun and a water level render, and `--look debug` draws a
/// different picture.
#[cfg(feature = "gpu")]
#[test]
fn render_takes_the_look_flags() {
    let dir = scratch("look");
    let o = terrane(&dir, &["render", "--help"]);
    let help = String::from_utf8_lossy(&o.stdout).into_owned();
    for flag in [
        "--water-level",
        "--sun",
        "--splat",
        "--look",
        "--layer-texture",
    ] {
        assert!(help.contains(flag), "render --help lacks {flag}:\n{help}");
    }
    for (args, needle) in [
        (vec!["--sun", "400"], "--sun"),
        (vec!["--sun", "10,95"], "--sun"),
        (vec!["--water-level", "deep"], "--water-level"),
        (vec!["--splat", "missing.png"], "missing.png"),
        (vec!["--layer-texture", "moss=a.png"], "moss"),
    ] {
        let mut a = vec!["render", "--size", "129", "--out", "x.png"];
        a.extend(args);
        let o = terrane(&dir, &a);
        assert!(!o.status.success(), "{a:?}");
        assert!(stderr(&o).contains(needle), "{a:?}: {}", stderr(&o));
    }
    // Layer 0 (grass) painted over the western half only.
    let mut img = image::RgbaImage::new(8, 8);
    for (x, _, p) in img.enumerate_pixels_mut() {
        *p = image::Rgba(if x < 4 { [0, 0, 255, 0] } else { [0; 4] });
    }
    img.save(dir.join("splat.png")).unwrap();
    let shot = |out: &str, extra: &[&str]| {
        let mut a = vec![
            "render", "--size", "257", "--width", "96", "--height", "64", "--out", out,
        ];
        a.extend_from_slice(extra);
        terrane(&dir, &a)
    };
    let o = shot("game.png", &["--sun", "90,20", "--water-level", "off"]);
    if skipped_without_gpu(&o) {
        return;
    }
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("look: game") && out.contains("no water"),
        "{out}"
    );
    let o = shot(
        "splat.png",
        &[
            "--sun",
            "90,20",
            "--water-level",
            "off",
            "--splat",
            "splat.png",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = shot("wet.png", &["--sun", "90,20", "--water-level", "200"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("water at 200.0 m"));
    let o = shot("debug.png", &["--look", "debug"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |f: &str| std::fs::read(dir.join(f)).unwrap();
    assert_ne!(read("game.png"), read("splat.png"));
    assert_ne!(read("game.png"), read("debug.png"));
    std::fs::remove_dir_all(&dir).unwrap();
}
