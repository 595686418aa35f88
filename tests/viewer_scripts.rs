//! Scripted viewer sessions (`terrane view --script … --fixed-dt … --report …`) in a
//! real window: a stroke then undo gives back the original terrain; a stroke then save
//! then reload gives the edited one; 600 frames of held keys keep the camera in its
//! box; a click picks a point on the ground. They need a display and an adapter: under
//! `xvfb-run` with lavapipe in CI; elsewhere they run when `DISPLAY` is set or
//! `xvfb-run` exists, and skip with a printed reason otherwise (they fail instead when
//! `TERRANE_REQUIRE_GPU=1`).
#![cfg(all(feature = "viewer", feature = "cli"))]

use std::path::{Path, PathBuf};
use std::process::Command;
use terrane::heightfield::{Heightfield, LoadOptions};
use terrane::viewer::heights_hash;

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("terrane-vs-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `terrane view ARGS` in a window: directly when a display is set, else under
/// `xvfb-run`; `None` (skip) when neither can run.
fn view(args: &[&str]) -> Option<serde_json::Value> {
    let exe = env!("CARGO_BIN_EXE_terrane");
    let has_display =
        std::env::var_os("DISPLAY").is_some() || std::env::var_os("WAYLAND_DISPLAY").is_some();
    let xvfb = Command::new("xvfb-run").arg("--help").output().is_ok();
    let mut cmd = if has_display {
        Command::new(exe)
    } else if xvfb {
        let mut c = Command::new("xvfb-run");
        c.args(["-a", "-s", "-screen 0 1024x768x24", exe]);
        c
    } else {
        let why = "no display and no xvfb-run";
        assert!(
            std::env::var("TERRANE_REQUIRE_GPU").as_deref() != Ok("1"),
            "TERRANE_REQUIRE_GPU=1 but {why}"
        );
        println!("skipped: {why}");
        return None;
    };
    let report = args
        .windows(2)
        .find(|w| w[0] == "--report")
        .map(|w| PathBuf::from(w[1]))
        .expect("a report path");
    // `--tiles-mode` (first): the 2D viewer instead of the terrain viewer.
    let (sub, args) = match args.first() {
        Some(&"--tiles-mode") => ("tiles", &args[1..]),
        _ => ("view", args),
    };
    let out = cmd.arg(sub).args(args).output().unwrap();
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let no_gpu = err.contains("adapter") || err.contains("cannot open a window");
        if no_gpu && std::env::var("TERRANE_REQUIRE_GPU").as_deref() != Ok("1") {
            println!("skipped: {err}");
            return None;
        }
        panic!("terrane view {args:?} failed:\n{err}");
    }
    let text = std::fs::read_to_string(&report).unwrap();
    Some(serde_json::from_str(&text).unwrap())
}

/// A 129² test terrain saved as an f32 GeoTIFF (exact round trip).
fn terrain_file(dir: &Path) -> (PathBuf, String) {
    let hf = Heightfield::generate(&terrane::heightfield::GenerateParams {
        spacing: 2.0,
        amplitude: 60.0,
        feature_size: 200.0,
        ..terrane::heightfield::GenerateParams::new(129, 129, 7)
    })
    .unwrap();
    let path = dir.join("start.tif");
    hf.save(&path).unwrap();
    let (back, _) = Heightfield::load(&path, &LoadOptions::default()).unwrap();
    (path, heights_hash(&back))
}

/// The sessions test input, edits, picks and saves, not the look: they draw the plain
/// shading, which lavapipe runs several times faster than the game look (that one is
/// tested in tests/render.rs and by CI's `view` smoke run).
const COMMON: &[&str] = &[
    "--width",
    "640",
    "--height",
    "480",
    "--fixed-dt",
    "0.05",
    "--look",
    "debug",
];

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

/// A stroke in the middle of the view (B turns the brush on; the panel covers the
/// window's left half, so the stroke is on the right).
const STROKE: &str =
    "1 key KeyB down\n1 key KeyB up\n2 move 500 330\n3 button left down\n20 button left up\n";

#[test]
fn a_stroke_then_undo_gives_back_the_terrain() {
    let dir = tmpdir("undo");
    let (start, original) = terrain_file(&dir);
    let script = write(&dir, "s.txt", &format!("{STROKE}22 key ControlLeft down\n22 key KeyZ down\n23 key KeyZ up\n23 key ControlLeft up\n"));
    let report = dir.join("r.json");
    let mut args = vec!["--heightmap", start.to_str().unwrap(), "--script", &script];
    args.extend_from_slice(COMMON);
    args.extend_from_slice(&["--report", report.to_str().unwrap()]);
    let Some(r) = view(&args) else { return };
    assert!(r["dabs"].as_u64().unwrap() > 5, "{r}");
    assert_eq!(r["strokes"], 1, "{r}");
    assert_eq!(r["undo_depth"], 0, "{r}");
    assert_eq!(r["redo_depth"], 1, "{r}");
    assert_eq!(r["heightfield"]["hash"], original.as_str(), "{r}");
    // The click picked a point on the ground.
    let p = &r["picks"][0];
    let (x, y, z) = (
        p[0].as_f64().unwrap(),
        p[1].as_f64().unwrap(),
        p[2].as_f64().unwrap(),
    );
    let (hf, _) = Heightfield::load(&start, &LoadOptions::default()).unwrap();
    assert!(
        (y - hf.height_at_world(x, z)).abs() < 0.05,
        "pick {x}, {y}, {z} is not on the ground ({})",
        hf.height_at_world(x, z)
    );
    // And it is the point under pixel (500, 330) of the starting camera (the viewer's
    // documented start: over the south edge, 12% of the extent above the highest
    // point, looking north 0.35 rad down), cast here with a fresh picker.
    let (ex, ez) = hf.extent();
    let (_, hi) = hf.height_range();
    let o = hf.origin();
    let pos = o + glam::DVec3::new(
        ex as f64 * 0.5,
        hi as f64 + ex.max(ez) as f64 * 0.12,
        ez as f64 * 0.95,
    );
    let mut cam = terrane::Camera::from_yaw_pitch(pos, 0.0, -0.35);
    cam.viewport = glam::UVec2::new(640, 480);
    let mut picker = terrane::picking::TerrainPicker::new(&hf, Default::default()).unwrap();
    let ray = terrane::picking::WorldRay {
        origin: pos,
        dir: cam.pixel_ray(500.0, 330.0),
        t_max: 1e6,
    };
    let want = picker
        .closest_hit(&ray)
        .unwrap()
        .expect("the ray hits")
        .position;
    assert!(
        (want - glam::DVec3::new(x, y, z)).length() < 1e-3,
        "pick {x}, {y}, {z}, expected {want}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_stroke_then_save_then_reload_gives_the_edited_terrain() {
    let dir = tmpdir("save");
    let (start, original) = terrain_file(&dir);
    let edited = dir.join("edited.tif");
    let edited_png = dir.join("edited.png");
    let script = write(
        &dir,
        "s.txt",
        &format!(
            "{STROKE}22 save {}\n22 save {}\n",
            edited.display(),
            edited_png.display()
        ),
    );
    let report = dir.join("r.json");
    let mut args = vec!["--heightmap", start.to_str().unwrap(), "--script", &script];
    args.extend_from_slice(COMMON);
    args.extend_from_slice(&["--report", report.to_str().unwrap()]);
    let Some(r) = view(&args) else { return };
    let hash = r["heightfield"]["hash"].as_str().unwrap().to_string();
    assert_ne!(hash, original, "the stroke changed nothing: {r}");
    let (back, _) = Heightfield::load(&edited, &LoadOptions::default()).unwrap();
    assert_eq!(heights_hash(&back), hash, "{r}");
    assert_eq!(r["saved"][0], edited.to_str().unwrap());
    // The 16-bit PNG carries its height range: it reads back within its quantisation.
    let (png, rep) = Heightfield::load(&edited_png, &LoadOptions::default()).unwrap();
    let [lo, hi] = rep.png_mapping.expect("a Terrane PNG");
    let step = (hi - lo) / 65535.0;
    for (a, b) in back.heights().iter().zip(png.heights()) {
        assert!((a - b).abs() <= step * 0.5 + 1e-4, "{a} vs {b}");
    }
    // Reopened in the viewer (a dropped file): the same terrain.
    let report2 = dir.join("r2.json");
    let script2 = write(&dir, "s2.txt", &format!("1 drop {}\n", edited.display()));
    let mut args = vec!["--heightmap", start.to_str().unwrap(), "--script", &script2];
    args.extend_from_slice(COMMON);
    args.extend_from_slice(&["--report", report2.to_str().unwrap()]);
    let r2 = view(&args).unwrap();
    assert_eq!(r2["heightfield"]["hash"], hash.as_str(), "{r2}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn six_hundred_frames_of_held_keys_keep_the_camera_in_its_box() {
    let dir = tmpdir("keys");
    let script = write(
        &dir,
        "s.txt",
        "0 key KeyS down\n0 key KeyE down\n0 key ShiftLeft down\n0 wheel 30\n300 key KeyS up\n300 key KeyD down\n599 key KeyD up\n",
    );
    let report = dir.join("r.json");
    let mut args = vec!["--size", "129", "--script", &script, "--frames", "600"];
    args.extend_from_slice(&["--width", "320", "--height", "240", "--fixed-dt", "0.5"]);
    // A test of the camera's bounds, not of the look (see COMMON).
    args.extend_from_slice(&["--look", "debug"]);
    args.extend_from_slice(&["--report", report.to_str().unwrap()]);
    let Some(r) = view(&args) else { return };
    assert_eq!(r["frames"], 600);
    // The built 129² terrain at 1 m: a 128 m extent; the box is 2 extents around it
    // and 3 above its top.
    let p = &r["camera"]["position"];
    let (x, y, z) = (
        p[0].as_f64().unwrap(),
        p[1].as_f64().unwrap(),
        p[2].as_f64().unwrap(),
    );
    assert!(
        (-256.0..=384.0).contains(&x) && (-256.0..=384.0).contains(&z),
        "{r}"
    );
    assert!(y.is_finite() && y <= 2000.0, "{r}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A drag that starts on the panel never paints, even when it ends over the terrain;
/// a click pressed and released within one frame still picks.
#[test]
fn a_drag_from_the_panel_never_paints_and_quick_clicks_pick() {
    let dir = tmpdir("panel");
    let (start, original) = terrain_file(&dir);
    let script = write(
        &dir,
        "s.txt",
        "1 key KeyB down\n1 key KeyB up\n2 move 60 100\n3 button left down\n4 move 300 300\n5 move 500 330\n15 button left up\n16 key KeyB down\n16 key KeyB up\n17 move 520 340\n18 button left down\n18 button left up\n",
    );
    let report = dir.join("r.json");
    let mut args = vec!["--heightmap", start.to_str().unwrap(), "--script", &script];
    args.extend_from_slice(COMMON);
    args.extend_from_slice(&["--report", report.to_str().unwrap()]);
    let Some(r) = view(&args) else { return };
    assert_eq!(r["dabs"], 0, "{r}");
    assert_eq!(r["heightfield"]["hash"], original.as_str(), "{r}");
    assert_eq!(r["picks"].as_array().unwrap().len(), 1, "{r}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Props in the viewer: generated around the eye, culled, drawn in a few instanced
/// draws, the herd's LBVH rebuilt every frame, the nearest props to the cursor found,
/// the nearby props in the picker; `--props off` runs without them.
#[test]
fn a_session_with_props_draws_picks_and_moves_them() {
    let dir = tmpdir("props");
    let (start, _) = terrain_file(&dir);
    let script = write(
        &dir,
        "s.txt",
        "2 move 500 330
6 button left down
6 button left up
",
    );
    let report = dir.join("r.json");
    let mut args = vec!["--heightmap", start.to_str().unwrap(), "--script", &script];
    args.extend_from_slice(COMMON);
    args.extend_from_slice(&["--report", report.to_str().unwrap()]);
    let Some(r) = view(&args) else { return };
    let p = &r["props"];
    assert!(p["instances"].as_u64().unwrap() > 100, "{p}");
    assert!(p["chunks"].as_u64().unwrap() >= 1, "{p}");
    let drawn: u64 = p["cull"]["drawn"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert!(drawn > 10, "{p}");
    let calls = p["draw"]["draw_calls"].as_u64().unwrap();
    assert!((1..=12).contains(&calls), "{p}");
    assert_eq!(p["herd"]["count"], 20000, "{p}");
    assert!(p["pick_instances"].as_u64().unwrap() > 0, "{p}");
    assert_eq!(p["nearest"], 8, "{p}");
    assert_eq!(r["picks"].as_array().unwrap().len(), 1, "{r}");
    // Off: no props figures.
    let mut off = args.clone();
    off.extend_from_slice(&["--props", "off"]);
    let Some(r) = view(&off) else { return };
    assert!(r["props"].is_null(), "{r}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `terrane tiles ARGS` like [`view`].
fn tiles(args: &[&str]) -> Option<serde_json::Value> {
    let mut all = vec!["--tiles-mode"];
    all.extend_from_slice(args);
    view(&all)
}

/// The 2D viewer's scripted run: clicks spawn sprites, the wheel zooms, keys pan; with
/// a fixed step two runs end in the same simulation state.
#[test]
fn tiles_scripts_spawn_pan_zoom_and_repeat_exactly() {
    let dir = tmpdir("tiles");
    let script = write(
        &dir,
        "s.txt",
        "1 move 900 300\n2 button left down\n2 button left up\n5 wheel 1\n6 key KeyD down\n20 key KeyD up\n30 button left down\n31 button left up\n",
    );
    let mut reports = Vec::new();
    for k in 0..2 {
        let report = dir.join(format!("r{k}.json"));
        let args = [
            "--sprites",
            "20",
            "--script",
            &script,
            "--fixed-dt",
            "0.02",
            "--width",
            "1024",
            "--height",
            "600",
            "--report",
            report.to_str().unwrap(),
        ];
        let Some(r) = tiles(&args) else { return };
        reports.push(r);
    }
    let (a, b) = (&reports[0], &reports[1]);
    assert_eq!(a["frames"], 32, "{a}");
    // Two clicks of 20 sprites each (the panel's default; fewer where tiles are solid,
    // and sprites that fall far off the map are removed).
    let n = a["sprites"].as_u64().unwrap();
    assert!(n > 20 + 20, "{a}");
    assert_eq!(a["state_hash"], b["state_hash"], "{a}\n{b}");
    assert_eq!(a["camera"], b["camera"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A session on a streamed tiled GeoTIFF (`--stream`, a 1 MiB page cache): flying
/// never shows a hole or leaves a drawn node without its pages, a click picks a point
/// on the ground exactly; a stroke then undo leaves nothing edited, a second stroke
/// then save writes a file that differs from the source only under the stroke, and
/// the source file is never written; files dropped on the window replace the terrain.
#[test]
fn a_streamed_session_flies_picks_paints_undoes_and_saves() {
    let dir = tmpdir("streamed");
    let hf = Heightfield::generate(&terrane::heightfield::GenerateParams {
        spacing: 2.0,
        amplitude: 120.0,
        feature_size: 400.0,
        ..terrane::heightfield::GenerateParams::new(513, 513, 9)
    })
    .unwrap();
    let path = dir.join("big.tif");
    let src = terrane::stream::MemorySource::new(std::sync::Arc::new(hf.clone()), 64).unwrap();
    terrane::stream::write_cog(&src, &path, &Default::default()).unwrap();
    let before = std::fs::read(&path).unwrap();
    let out = dir.join("out.tif");
    let hills = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hills_257.png");
    let script = write(
        &dir,
        "s.txt",
        &format!(
            "0 key KeyW down\n0 key ShiftLeft down\n60 key ShiftLeft up\n90 key KeyW up\n\
             100 move 500 330\n101 button left down\n101 button left up\n\
             102 key KeyB down\n102 key KeyB up\n103 button left down\n120 button left up\n\
             121 undo\n122 button left down\n140 button left up\n141 save {}\n\
             142 drop {}\n143 key KeyF down\n143 key KeyF up\n144 drop {}\n",
            out.display(),
            out.display(),
            hills.display()
        ),
    );
    let report = dir.join("r.json");
    let mut args = vec!["--heightmap", path.to_str().unwrap(), "--stream"];
    args.extend_from_slice(&["--budget-mib", "1", "--script", &script]);
    args.extend_from_slice(COMMON);
    args.extend_from_slice(&["--report", report.to_str().unwrap()]);
    let Some(r) = view(&args) else { return };
    // The last drop is installed on the frame after it (opens run on a worker; the
    // script's clock waits for them).
    assert_eq!(r["frames"], 146, "{r}");
    assert_eq!(r["holes"], 0, "{r}");
    assert_eq!(r["pages_missing"], 0, "{r}");
    assert!(r["pages_loaded"].as_u64().unwrap() > 0, "{r}");
    // The first pick (brush off) is a point of the surface: the terrain's height there.
    let picks = r["picks"].as_array().unwrap();
    assert_eq!(picks.len(), 3, "{r}");
    let p: Vec<f64> = picks[0]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let ground = hf.height_at_world(p[0], p[2]);
    assert!((p[1] - ground).abs() < 0.05, "pick {p:?}, ground {ground}");
    assert_eq!(r["strokes"], 2, "{r}");
    assert!(r["dabs"].as_u64().unwrap() >= 30, "{r}");
    assert_eq!(r["saved"][0], out.to_str().unwrap(), "{r}");
    assert_eq!(r["unsaved"], false, "{r}");
    // Dropped files replace the terrain: the saved GeoTIFF (streamed), then a PNG
    // (loaded, drawn through the same pages), with a frozen selection in between.
    let msgs = r["messages"].to_string();
    assert!(
        msgs.contains("opened") && msgs.contains("out.tif (513×513)"),
        "{r}"
    );
    assert!(msgs.contains("hills_257.png (257×257)"), "{r}");
    assert_eq!(r["edited_tiles"], 0, "{r}");
    // The source is untouched; the saved file is the source plus one stroke (the
    // undone one is not in it: a raise of at most 2 m/s · 18 frames · 0.05 s).
    assert_eq!(std::fs::read(&path).unwrap(), before);
    let (saved, _) = Heightfield::load(&out, &LoadOptions::default()).unwrap();
    let (mut changed, mut max_rise) = (0, 0f32);
    for z in 0..hf.depth() {
        for x in 0..hf.width() {
            let d = saved.get(x, z) - hf.get(x, z);
            assert!(d >= 0.0, "({x}, {z}) went down by {d}");
            changed += (d > 0.0) as u32;
            max_rise = max_rise.max(d);
        }
    }
    assert!(changed > 100, "{changed} samples changed");
    assert!(max_rise <= 2.0 * 18.0 * 0.05 + 1e-3, "rise {max_rise}");
    assert!(terrane::terrain::sidecar_path(&out).exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Any GeoTIFF `terrane view` opens (here a small one, without `--stream`) is the one
/// streamed terrain held resident: no frame falls back, and Ctrl+S over it saves in
/// place, writing only the changed tiles.
#[test]
fn a_small_geotiff_is_resident_and_saves_in_place() {
    let dir = tmpdir("in-place");
    let hf =
        Heightfield::generate(&terrane::heightfield::GenerateParams::new(513, 513, 3)).unwrap();
    let path = dir.join("a.tif");
    let src = terrane::stream::MemorySource::new(std::sync::Arc::new(hf.clone()), 256).unwrap();
    terrane::stream::write_cog(&src, &path, &Default::default()).unwrap();
    let script = write(
        &dir,
        "s.txt",
        &format!("{STROKE}22 save {}\n", path.display()),
    );
    let report = dir.join("r.json");
    let mut args = vec!["--heightmap", path.to_str().unwrap(), "--script", &script];
    args.extend_from_slice(COMMON);
    args.extend_from_slice(&["--report", report.to_str().unwrap()]);
    let Some(r) = view(&args) else { return };
    assert_eq!(r["frames_with_fallback"], 0, "{r}");
    assert_eq!(r["pages_missing"], 0, "{r}");
    assert_eq!(r["strokes"], 1, "{r}");
    let m = r["messages"].to_string();
    assert!(m.contains("in place"), "{r}");
    assert_eq!(r["unsaved"], false, "{r}");
    let (back, _) = Heightfield::load(&path, &LoadOptions::default()).unwrap();
    assert_eq!(
        heights_hash(&back),
        r["heightfield"]["hash"].as_str().unwrap(),
        "{r}"
    );
    assert_ne!(
        heights_hash(&back),
        heights_hash(&hf),
        "the stroke changed nothing"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
