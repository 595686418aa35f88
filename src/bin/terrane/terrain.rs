//! Terrain commands: loading (`--heightmap` or procedural), `generate`, `import` and
//! `view`, and the streaming helpers `render` shares (`render.rs`).

use crate::args::*;
use crate::Res;
use glam::{DVec3, UVec2};
use std::path::Path;
use std::sync::Arc;
use terrane::bench::flyover_path;
use terrane::heightfield::{
    Fill, GenerateParams, HeightFormat, Heightfield, Interpolation, LoadOptions, LoadReport,
    PointsFormat, SaveReport,
};
use terrane::stream::{
    convert_cog, write_cog, CogCompression, CogOptions, GeneratedSource, HeightSource,
    MemorySource, TiffSource, TiffSourceOptions,
};
use terrane::terrain::{LodMode, LodSettings, Terrain};
use terrane::Camera;

pub fn load(a: &TerrainArgs) -> Res<(Heightfield, String)> {
    load_sized(a, 4097)
}

pub fn load_sized(a: &TerrainArgs, default_size: u32) -> Res<(Heightfield, String)> {
    let Some(path) = &a.heightmap else {
        let size = a.size.unwrap_or(default_size);
        let p = GenerateParams {
            spacing: a.spacing.unwrap_or(1.0),
            amplitude: a.height_scale.unwrap_or(600.0),
            feature_size: a.feature_size,
            ..GenerateParams::new(size, size, a.seed)
        };
        return Ok((
            Heightfield::generate(&p)?,
            format!("procedural seed={}", a.seed),
        ));
    };
    let raw_size = match (a.raw_width, a.raw_depth) {
        (Some(w), Some(d)) => Some((w, d)),
        (None, None) => None,
        _ => return Err("--raw-width and --raw-depth go together".into()),
    };
    let opts = LoadOptions {
        spacing: a.spacing,
        height_scale: a.height_scale,
        raw_size,
        ..LoadOptions::default()
    };
    let (hf, rep) = Heightfield::load(path, &opts)?;
    report_load(&rep);
    Ok((hf, path.display().to_string()))
}

/// Print a load's warnings and fills to stderr.
fn report_load(rep: &LoadReport) {
    for w in &rep.warnings {
        eprintln!("terrane: warning: {w}");
    }
    if rep.filled > 0 {
        let what = if rep.points.is_some() {
            "grid samples outside the points' hull"
        } else {
            "NoData samples"
        };
        eprintln!(
            "terrane: {} {what} filled from their nearest valid sample",
            rep.filled
        );
    }
}

pub fn settings(v: &ViewArgs) -> LodSettings {
    LodSettings {
        mode: match v.mode {
            Mode::Ranges => LodMode::Ranges,
            Mode::Sse => LodMode::ScreenSpaceError,
        },
        view_distance: v.view_distance,
        lod_ratio: v.lod_ratio,
        max_pixel_error: v.pixel_error,
        node_budget: v.budget,
        ..LodSettings::default()
    }
}

/// The writer options of `--tile-size` / `--compress`.
fn cog_options(t: &TiffOutArgs) -> CogOptions {
    CogOptions {
        compression: match t.compress {
            Compress::None => CogCompression::None,
            Compress::Deflate => CogCompression::Deflate,
        },
        ..CogOptions::default()
    }
}

/// Save by the extension of `out`: `.tif`/`.tiff` as a tiled GeoTIFF with overviews
/// (`stream::write_cog`), the others through `Heightfield::save`.
pub fn save_heightmap(hf: Heightfield, out: &Path, t: &TiffOutArgs) -> Res<SaveReport> {
    if HeightFormat::of_path(out)? == HeightFormat::GeoTiff {
        let src = MemorySource::new(Arc::new(hf), t.tile_size)?;
        let rep = write_cog(&src, out, &cog_options(t))?;
        return Ok(SaveReport {
            format: HeightFormat::GeoTiff,
            bytes: rep.file_bytes,
            mapping: None,
        });
    }
    Ok(hf.save(out)?)
}

pub fn generate(a: &GenerateArgs) -> Res<()> {
    let t = &a.terrain;
    if t.heightmap.is_none() && HeightFormat::of_path(&a.out)? == HeightFormat::GeoTiff {
        // Procedural terrain to a GeoTIFF: tile by tile, never whole in memory.
        let size = t.size.unwrap_or(4097);
        let p = GenerateParams {
            spacing: t.spacing.unwrap_or(1.0),
            amplitude: t.height_scale.unwrap_or(600.0),
            feature_size: t.feature_size,
            ..GenerateParams::new(size, size, t.seed)
        };
        let src = GeneratedSource::new(&p, a.tiff.tile_size)?;
        let start = std::time::Instant::now();
        let rep = write_cog(&src, &a.out, &cog_options(&a.tiff))?;
        println!(
            "{}: {}x{} samples at {} m, f32 GeoTIFF in {}² tiles with {} overviews, {} bytes{} ({:.1} s)",
            a.out.display(),
            rep.width,
            rep.depth,
            p.spacing,
            a.tiff.tile_size,
            rep.levels - 1,
            rep.file_bytes,
            if rep.bigtiff { ", BigTIFF" } else { "" },
            start.elapsed().as_secs_f64()
        );
        return Ok(());
    }
    let (hf, _) = load(t)?;
    let (w, d, s) = (hf.width(), hf.depth(), hf.spacing());
    let rep = save_heightmap(hf, &a.out, &a.tiff)?;
    match (rep.format, rep.mapping) {
        (HeightFormat::GeoTiff, _) => println!(
            "{}: {w}x{d} samples at {s} m, f32 GeoTIFF in {}² tiles with overviews",
            a.out.display(),
            a.tiff.tile_size
        ),
        (_, Some([min, max])) => println!(
            "{}: {w}x{d} samples, 0 = {:.3} m, 65535 = {:.3} m",
            a.out.display(),
            min,
            max
        ),
        (_, None) => println!("{}: {w}x{d} samples, f32 metres", a.out.display()),
    }
    Ok(())
}

/// `--fill`: `nearest` (the push–pull fill, the same whole or tile by tile) or a height.
fn parse_fill(v: &str) -> Res<Fill> {
    match v {
        "nearest" => Ok(Fill::Nearest),
        v => match v.parse::<f32>() {
            Ok(h) if h.is_finite() => Ok(Fill::Value(h)),
            _ => Err(format!("--fill {v:?}: use `nearest` or a finite height in metres").into()),
        },
    }
}

/// `import` of a GeoTIFF to a `.tif`, tile by tile (`--stream`, or a raster past
/// the in-memory limit): never holds the raster. Returns false when it does not apply.
fn import_streamed(a: &ImportArgs) -> Res<bool> {
    let tif = |p: &std::path::Path| HeightFormat::of_path(p).ok() == Some(HeightFormat::GeoTiff);
    if !tif(&a.input) || !tif(&a.out) {
        if a.stream {
            return Err("--stream converts a GeoTIFF to a .tif output".into());
        }
        return Ok(false);
    }
    let fill = parse_fill(&a.fill)?;
    let opts = TiffSourceOptions {
        spacing: a.spacing,
        height_scale: a.height_scale,
        nodata: a.nodata,
        fill,
        ..Default::default()
    };
    let src = match TiffSource::open(&a.input, &opts) {
        Ok(s) => s,
        // Not a GeoTIFF the reader opens: the in-memory path says what is wrong.
        Err(_) if !a.stream => return Ok(false),
        Err(e) => return Err(e.into()),
    };
    let info = src.info();
    let samples = info.width as u64 * info.depth as u64;
    if !a.stream && samples <= terrane::heightfield::DEFAULT_MAX_SAMPLES {
        return Ok(false);
    }
    if !a.stream {
        eprintln!(
            "terrane: {}x{} samples is past the in-memory limit: converting tile by tile (the same file)",
            info.width, info.depth
        );
    }
    for w in src.warnings() {
        eprintln!("terrane: warning: {w}");
    }
    let start = std::time::Instant::now();
    let rep = convert_cog(&src, &a.out, a.tiff.tile_size, &cog_options(&a.tiff))?;
    if let Some(w) = terrane::stream::implausible_heights(Some(rep.implausible_samples), None) {
        eprintln!("terrane: warning: {w}");
    }
    let out = serde_json::json!({
        "input": a.input.display().to_string(),
        "out": a.out.display().to_string(),
        "streamed": true,
        "width": rep.width,
        "depth": rep.depth,
        "spacing": info.spacing,
        "levels": rep.levels,
        "file_bytes": rep.file_bytes,
        "bigtiff": rep.bigtiff,
        "seconds": start.elapsed().as_secs_f64(),
        "warnings": src.warnings(),
    });
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "{}: {}x{} samples at {} m, {} f32 GeoTIFF in {}² tiles with {} overviews, {} bytes (streamed, {:.1} s)",
            a.out.display(),
            rep.width,
            rep.depth,
            info.spacing,
            match a.tiff.compress {
                Compress::None => "uncompressed",
                Compress::Deflate => "Deflate",
            },
            a.tiff.tile_size,
            rep.levels - 1,
            rep.file_bytes,
            start.elapsed().as_secs_f64()
        );
    }
    Ok(true)
}

pub fn run_import(a: &ImportArgs) -> Res<()> {
    if import_streamed(a)? {
        return Ok(());
    }
    let fill = parse_fill(&a.fill)?;
    let mut points_format = PointsFormat::default();
    if matches!(HeightFormat::of_path(&a.input)?, HeightFormat::Points) {
        let cols: Vec<usize> = a
            .columns
            .split(',')
            .map(|c| c.trim().parse::<usize>())
            .collect::<Result<_, _>>()
            .map_err(|_| {
                format!(
                    "--columns {:?}: three zero-based indices, e.g. 0,1,2",
                    a.columns
                )
            })?;
        points_format.columns = cols.try_into().map_err(|_| {
            format!(
                "--columns {:?}: exactly three indices (x, y, height)",
                a.columns
            )
        })?;
    }
    let opts = LoadOptions {
        spacing: a.spacing,
        height_scale: a.height_scale,
        nodata: a.nodata,
        fill,
        points_format,
        interpolation: match a.interp {
            Interp::Natural => Interpolation::NaturalNeighbor,
            Interp::Barycentric => Interpolation::Barycentric,
        },
        ..LoadOptions::default()
    };
    let (hf, rep) = Heightfield::load(&a.input, &opts)?;
    for w in &rep.warnings {
        eprintln!("terrane: warning: {w}");
    }
    // The reader's own report: the GeoTIFF's or the point gridder's (as before), else
    // the common one.
    let report = match (&rep.geotiff, &rep.points) {
        (Some(g), _) => serde_json::to_value(g)?,
        (_, Some(p)) => serde_json::to_value(p)?,
        _ => serde_json::to_value(&rep)?,
    };
    // The output's format follows its extension (checked when parsing --out).
    let (w, d, spacing) = (hf.width(), hf.depth(), hf.spacing());
    let saved = save_heightmap(hf, &a.out, &a.tiff)?;
    let mapping = saved.mapping.map(|[lo, hi]| (lo, hi));
    if a.json {
        let out = serde_json::json!({
            "input": a.input.display().to_string(),
            "out": a.out.display().to_string(),
            "out_format": saved.format,
            "width": w,
            "depth": d,
            "spacing": spacing,
            "png_min_m": mapping.map(|m| m.0),
            "png_max_m": mapping.map(|m| m.1),
            "report": report,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        let range = match mapping {
            Some((lo, hi)) => format!(", 0 = {lo:.3} m, 65535 = {hi:.3} m"),
            None => " (f32 metres)".into(),
        };
        println!(
            "{}: {}x{} samples at {} m{range}",
            a.out.display(),
            w,
            d,
            spacing,
        );
        if let serde_json::Value::Object(map) = &report {
            for (k, v) in map {
                println!("  {k}: {v}");
            }
        }
    }
    Ok(())
}

/// The camera of `--camera x,y,z --yaw --pitch`, if given.
pub fn explicit_camera(a: &CameraArgs, v: &ViewArgs) -> Res<Option<Camera>> {
    let Some(s) = &a.camera else {
        return Ok(None);
    };
    let p: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
        .collect::<Option<Vec<f64>>>()
        .filter(|p| p.len() == 3)
        .ok_or_else(|| {
            format!("--camera {s:?}: three finite numbers x,y,z (metres), e.g. -800,400,1")
        })?;
    let mut c = Camera::from_yaw_pitch(
        DVec3::new(p[0], p[1], p[2]),
        a.yaw.to_radians(),
        a.pitch.to_radians(),
    );
    c.viewport = UVec2::new(v.width, v.height);
    c.fov_y = v.fov.to_radians();
    c.far = v.far;
    Ok(Some(c))
}

/// The heights of a resident terrain (every terrain the CLI builds from a loaded
/// heightfield is).
pub fn hf_of(t: &Terrain) -> Res<terrane::stream::HeightsRef<'_>> {
    t.heightfield()
        .ok_or_else(|| "this command needs the terrain's heights in memory".into())
}

/// The camera of `--camera x,y,z --yaw --pitch`, or frame `--frame` of the `bench lod` path.
pub fn pick_camera(c: &CameraArgs, v: &ViewArgs, terrain: &Terrain, seed: u64) -> Res<Camera> {
    if let Some(cam) = explicit_camera(c, v)? {
        return Ok(cam);
    }
    let path = flyover_path(
        &*hf_of(terrain)?,
        v.frames.max(1),
        UVec2::new(v.width, v.height),
        v.fov.to_radians(),
        v.far,
        seed,
    );
    Ok(*path
        .get(c.frame)
        .ok_or("--frame is past the end of the path (see --frames)")?)
}

/// The GeoTIFF to stream and how to read it, when streaming applies: with
/// `--stream`, or for a GeoTIFF past the in-memory limit. `None`: load it.
#[cfg(feature = "gpu")]
pub fn stream_source(
    t: &TerrainArgs,
    s: &StreamArgs,
) -> Res<Option<(std::path::PathBuf, TiffSourceOptions)>> {
    let tif = t
        .heightmap
        .as_ref()
        .filter(|p| HeightFormat::of_path(p).ok() == Some(HeightFormat::GeoTiff));
    let Some(path) = tif else {
        if s.stream {
            return Err("--stream needs --heightmap FILE.tif (a GeoTIFF)".into());
        }
        return Ok(None);
    };
    let opts = TiffSourceOptions {
        spacing: t.spacing,
        height_scale: t.height_scale,
        ..Default::default()
    };
    if s.stream {
        return Ok(Some((path.clone(), opts)));
    }
    // Not a GeoTIFF the reader opens: the in-memory path says what is wrong.
    let Ok(src) = TiffSource::open(path, &opts) else {
        return Ok(None);
    };
    let info = src.info();
    if info.width as u64 * info.depth as u64 <= terrane::heightfield::DEFAULT_MAX_SAMPLES {
        return Ok(None);
    }
    eprintln!(
        "terrane: {}x{} samples is past the in-memory limit: streaming {} from disk",
        info.width,
        info.depth,
        path.display()
    );
    Ok(Some((path.clone(), opts)))
}

/// A streamed terrain's options from `s`'s budgets.
#[cfg(feature = "gpu")]
fn stream_options(
    leaf_size: u32,
    s: &StreamArgs,
    loads_per_frame: usize,
) -> terrane::terrain::StreamOptions {
    terrane::terrain::StreamOptions {
        leaf_size,
        cache: terrane::stream::PageCacheOptions {
            budget_bytes: s.budget_mib.max(1) << 20,
            ..Default::default()
        },
        loads_per_frame,
        ..Default::default()
    }
}

/// Open a streamed terrain for drawing with `s`'s budgets.
#[cfg(feature = "gpu")]
pub fn open_streamed(
    path: &std::path::Path,
    tiff: &TiffSourceOptions,
    leaf_size: u32,
    s: &StreamArgs,
    loads_per_frame: usize,
) -> Res<terrane::terrain::Terrain> {
    let opts = stream_options(leaf_size, s, loads_per_frame);
    let (t, rep) = terrane::terrain::Terrain::open(path, tiff, &opts)?;
    for w in rep.warnings.iter().chain(&rep.tree.warnings) {
        eprintln!("terrane: warning: {w}");
    }
    eprintln!(
        "terrane: opened {} in {:.0} ms (quadtree {})",
        path.display(),
        rep.ms,
        if rep.tree.from_sidecar {
            "from its sidecar"
        } else {
            "built and saved beside it"
        }
    );
    Ok(t)
}

#[cfg(feature = "viewer")]
pub fn run_viewer(a: &ViewerArgs) -> Res<()> {
    let t0 = std::time::Instant::now();
    let (script, fixed_dt) = a.scripted.load()?;
    if !(a.undo_budget_mib.is_finite() && a.undo_budget_mib >= 1.0) {
        return Err(format!(
            "--undo-budget-mib {}: expected at least 1",
            a.undo_budget_mib
        )
        .into());
    }
    // Every GeoTIFF is opened as a streamed terrain (one path whatever its size; Ctrl+S
    // saves it in place); one whose pages all fit the page cache is held resident
    // (every page loaded when it opens, so no frame falls back).
    let geotiff = a
        .terrain
        .heightmap
        .as_ref()
        .filter(|p| HeightFormat::of_path(p).ok() == Some(HeightFormat::GeoTiff))
        .map(|p| {
            (
                p.clone(),
                TiffSourceOptions {
                    spacing: a.terrain.spacing,
                    height_scale: a.terrain.height_scale,
                    ..Default::default()
                },
            )
        });
    let load_opts = LoadOptions {
        spacing: a.terrain.spacing,
        height_scale: a.terrain.height_scale,
        ..LoadOptions::default()
    };
    if let Some((path, tiff)) = stream_source(&a.terrain, &a.stream)?.or(geotiff) {
        let mut sopts = stream_options(a.terrain.leaf_size, &a.stream, 16);
        let info = TiffSource::open(&path, &tiff)?.info().clone();
        let pages = info.all_keys().count() as u64 * info.tile_samples() as u64 * 4;
        if pages <= sopts.cache.budget_bytes {
            sopts.cache.pinned_tiles_per_level = u32::MAX;
        }
        let (t, rep) = terrane::terrain::Terrain::open(&path, &tiff, &sopts)?;
        for w in rep.warnings.iter().chain(&rep.tree.warnings) {
            eprintln!("terrane: warning: {w}");
        }
        eprintln!(
            "terrane: opened {} ({}x{}) in {:.0} ms (quadtree {}{})",
            path.display(),
            info.width,
            info.depth,
            rep.ms,
            if rep.tree.from_sidecar {
                "from its sidecar"
            } else {
                "built and saved beside it"
            },
            if pages <= sopts.cache.budget_bytes {
                "; every page resident"
            } else {
                ""
            }
        );
        let rep = terrane::viewer::run_with(
            t,
            terrane::viewer::ViewerOptions {
                frames: a.window.frames,
                screenshot: a.window.screenshot.clone(),
                size: Some((a.window.width, a.window.height)),
                source: Some(path),
                save_to: a.save_to.clone(),
                script,
                fixed_dt,
                report: a.scripted.report.clone(),
                history_budget: (a.undo_budget_mib * (1 << 20) as f64) as usize,
                load: load_opts,
                no_props: !a.props,
                look: a.look.settings(None)?,
                splat: a.look.splat_map()?,
                materials: a.look.materials()?,
            },
            terrane::viewer::StreamViewOptions {
                atlas_bytes: a.stream.atlas_mib.max(1) << 20,
                tiff,
                stream: stream_options(a.terrain.leaf_size, &a.stream, 16),
            },
        )?;
        if rep.unsaved {
            eprintln!("terrane: warning: the window closed with unsaved edits");
        }
        if rep.pages_missing > 0 {
            eprintln!(
                "terrane: warning: {} pages did not fit the {} MiB GPU page atlas (raise --atlas-mib)",
                rep.pages_missing, a.stream.atlas_mib
            );
        }
        return Ok(());
    }
    // The built-in terrain: 2049² procedural samples at 2 m (a 4 km square).
    let hf = if a.terrain.heightmap.is_none() && a.terrain.size.is_none() {
        Heightfield::generate(&GenerateParams {
            spacing: a.terrain.spacing.unwrap_or(2.0),
            amplitude: a.terrain.height_scale.unwrap_or(500.0),
            feature_size: 3000.0,
            ..GenerateParams::new(2049, 2049, a.terrain.seed)
        })?
    } else if let (Some(path), None) = (&a.terrain.heightmap, a.terrain.height_scale) {
        // An integer heightmap without a height scale: one chosen from its extent.
        let opts = LoadOptions {
            spacing: a.terrain.spacing,
            raw_size: a.terrain.raw_width.zip(a.terrain.raw_depth),
            ..LoadOptions::default()
        };
        let (hf, note) = terrane::viewer::load_for_viewing(path, &opts)?;
        if let Some(n) = note {
            eprintln!("terrane: {n}");
        }
        hf
    } else {
        load(&a.terrain)?.0
    };
    let procedural = a.terrain.heightmap.is_none().then(|| hf.height_range());
    let terrain = Terrain::new(hf, a.terrain.leaf_size)?;
    eprintln!(
        "terrane: {}x{} terrain ready in {:.2} s",
        terrain.tree().cells().0 + 1,
        terrain.tree().cells().1 + 1,
        t0.elapsed().as_secs_f64()
    );
    terrane::viewer::run(
        terrain,
        terrane::viewer::ViewerOptions {
            frames: a.window.frames,
            screenshot: a.window.screenshot.clone(),
            size: Some((a.window.width, a.window.height)),
            source: a.terrain.heightmap.clone(),
            save_to: a.save_to.clone(),
            script,
            fixed_dt,
            report: a.scripted.report.clone(),
            history_budget: (a.undo_budget_mib * (1 << 20) as f64) as usize,
            load: load_opts,
            no_props: !a.props,
            look: a.look.settings(procedural)?,
            splat: a.look.splat_map()?,
            materials: a.look.materials()?,
        },
    )?;
    Ok(())
}
