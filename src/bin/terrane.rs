//! `terrane`: headless tools over the Terrane library (benchmarks, pictures, terrain
//! generation). The binary only parses arguments and calls the library.

use clap::{Args, Parser, Subcommand, ValueEnum};
use glam::{DVec3, UVec2, Vec2};
use std::path::PathBuf;
use std::process::ExitCode;
use terrane::bench::{
    flyover_path, run_edit_bench, run_import_bench, run_lod_bench, run_pick_bench,
    run_sprites_bench, LodBenchConfig, SpriteScene,
};
use terrane::debug::{draw_broadphase_map, draw_lod_map, MapOptions};
use terrane::heightfield::{
    Fill, GenerateParams, GeoTiffOptions, Heightfield, ImportOptions, Interpolation, PointsFormat,
    PointsOptions,
};
use terrane::physics2d::{
    Aabb2, Broadphase, HashParams, LooseQuadtree, QuadtreeParams, SpatialHash,
};
use terrane::picking::PickerParams;
use terrane::terrain::{LodMode, LodSettings, Terrain};
use terrane::Camera;

#[derive(Parser)]
#[command(
    name = "terrane",
    version,
    about = "Terrane terrain engine: headless tools"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Option<Cmd>,
}

#[derive(Subcommand)]
enum Cmd {
    /// Benchmarks (headless, no GPU).
    #[command(subcommand)]
    Bench(BenchCmd),
    /// Draw a top-down picture of one frame's LOD selection (PNG).
    Map(MapArgs),
    /// Render one frame offscreen on the GPU (any adapter, e.g. lavapipe) to a PNG.
    #[cfg(feature = "gpu")]
    Render(RenderArgs),
    /// The interactive viewer (the default without a subcommand).
    #[cfg(feature = "viewer")]
    View(ViewerArgs),
    /// Generate a procedural heightfield (or convert a heightmap) and save it as a 16-bit
    /// PNG or a float GeoTIFF.
    Generate(GenerateArgs),
    /// Import real terrain (a GeoTIFF DEM, or a text file of x, y, height points) and
    /// save it as a 16-bit PNG.
    Import(ImportArgs),
    /// 2D tile maps: the 2D viewer (no subcommand), a CPU render of a view, or the demo
    /// content.
    Tiles(TilesArgs),
}

#[derive(Subcommand)]
enum BenchCmd {
    /// LOD selection and culling along a deterministic flyover, vs a brute-force baseline.
    Lod(LodArgs),
    /// Brush edits with their quadtree update, at seeded random positions.
    Edit(EditArgs),
    /// Terrain picking: closest-hit throughput, f64 reference check, refit after a brush.
    Pick(PickArgs),
    /// 2D broadphases on moving boxes: update and all-pairs time per frame.
    Sprites(SpritesArgs),
    /// Scattered points to a grid: triangulation and interpolation time, and error.
    Import(ImportBenchArgs),
    /// Tile maps: per-frame visible-chunk selection and draw-list (instance) preparation
    /// on a 4096² map with 3 layers, vs building the list without the index.
    Tiles(TilesBenchArgs),
    /// Headless rendering along the `bench lod` path: CPU time per frame (selection,
    /// instance upload, encoding), draw calls, instances, triangles, GPU time.
    #[cfg(feature = "gpu")]
    Render(RenderBenchArgs),
}

#[cfg(feature = "gpu")]
#[derive(Args)]
struct RenderBenchArgs {
    #[command(flatten)]
    terrain: TerrainArgs,
    #[command(flatten)]
    view: ViewArgs,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct ImportBenchArgs {
    /// Random points of the procedural surface.
    #[arg(long, default_value_t = 1_000_000)]
    points: usize,
    /// Grid samples per side (1 m spacing).
    #[arg(long, default_value_t = 2049)]
    grid: u32,
    /// Seed of the surface and the points.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Interpolation threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
struct TilesArgs {
    #[command(subcommand)]
    cmd: Option<TilesCmd>,
    #[command(flatten)]
    view: TilesViewArgs,
}

/// `terrane tiles [--map PATH]`: the 2D viewer.
#[derive(Args)]
struct TilesViewArgs {
    /// A Tiled map (.tmx, .tmj, .json); default: the built-in demo map.
    #[arg(long)]
    map: Option<PathBuf>,
    #[command(flatten)]
    window: WindowArgs,
    /// Physics sprites at the start.
    #[arg(long, default_value_t = 300)]
    sprites: u32,
    /// Tile (global id) the sprites show; default the map's first tile object.
    #[arg(long)]
    sprite_gid: Option<u32>,
}

#[derive(Args)]
struct TilesBenchArgs {
    /// Map side, tiles.
    #[arg(long, default_value_t = 4096)]
    size: u32,
    /// Frames per zoom.
    #[arg(long, default_value_t = 240)]
    frames: u32,
    /// Screen width, pixels.
    #[arg(long, default_value_t = 1920)]
    width: u32,
    /// Screen height, pixels.
    #[arg(long, default_value_t = 1080)]
    height: u32,
    /// Skip the no-index baseline.
    #[arg(long)]
    no_baseline: bool,
    /// Seed of the map.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
enum TilesCmd {
    /// Draw a view of a Tiled map (.tmx, .tmj) with the CPU renderer (pixel-exact at
    /// integer zoom).
    Render(TilesRenderArgs),
    /// Write the generated demo tileset (demo_tiles.png) and map (demo.tmj, demo.tmx) to a
    /// folder.
    Demo {
        /// Output folder.
        #[arg(long, default_value = "assets")]
        out: PathBuf,
    },
}

#[derive(Args)]
struct TilesRenderArgs {
    /// A Tiled map: .tmx (feature `tiled`), .tmj or .json.
    #[arg(long, default_value = "assets/demo.tmj")]
    map: PathBuf,
    /// Output PNG.
    #[arg(long, default_value = "view.png")]
    out: PathBuf,
    /// "x,y,zoom": world pixel at the top-left and an integer zoom.
    #[arg(long, default_value = "0,0,2")]
    camera: String,
    /// Image width, pixels.
    #[arg(long, default_value_t = 1280)]
    width: u32,
    /// Image height, pixels.
    #[arg(long, default_value_t = 768)]
    height: u32,
    /// Animation time, milliseconds.
    #[arg(long, default_value_t = 0)]
    time_ms: u64,
}

#[derive(Clone, Copy, ValueEnum)]
enum Interp {
    Natural,
    Barycentric,
}

#[derive(Args)]
struct ImportArgs {
    /// Input: .tif/.tiff (GeoTIFF) or .csv/.txt/.xyz (points: x, y, height per line).
    input: PathBuf,
    /// Output 16-bit PNG.
    #[arg(long)]
    out: PathBuf,
    /// Sample spacing, metres (points: default 1; GeoTIFF: default from the file).
    #[arg(long)]
    spacing: Option<f32>,
    /// Metres per stored unit (GeoTIFF; default from its vertical units, else 1).
    #[arg(long)]
    height_scale: Option<f32>,
    /// GeoTIFF NoData value (default: GDAL's tag).
    #[arg(long, allow_hyphen_values = true)]
    nodata: Option<f64>,
    /// Fill for NoData / outside the points' hull: `nearest` or a height.
    #[arg(long, default_value = "nearest", allow_hyphen_values = true)]
    fill: String,
    /// Points: zero-based columns of x, y and height.
    #[arg(long, default_value = "0,1,2")]
    columns: String,
    /// Points: interpolation.
    #[arg(long, value_enum, default_value_t = Interp::Natural)]
    interp: Interp,
    /// Print the import report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct SpritesArgs {
    /// Boxes (half-sizes 0.5..2 in a world of side 3·√count).
    #[arg(long, default_value_t = 100_000)]
    count: usize,
    /// Frames timed.
    #[arg(long, default_value_t = 100)]
    frames: usize,
    /// Seed of the scene.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Keep every frame's pairs and check both backends found the same sets.
    #[arg(long)]
    check: bool,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct PickArgs {
    #[command(flatten)]
    terrain: TerrainArgs,
    /// Rays to cast.
    #[arg(long, default_value_t = 1_000_000)]
    rays: usize,
    /// Rays compared with the f64 DDA reference.
    #[arg(long, default_value_t = 10_000)]
    check: usize,
    /// Cells per chunk side (one BLAS per chunk).
    #[arg(long, default_value_t = PickerParams::default().chunk_cells)]
    chunk_cells: u32,
    /// Largest BLAS leaf: cells for terrain chunks (1..=64), triangles for meshes.
    #[arg(long, default_value_t = PickerParams::default().bvh.max_leaf)]
    bvh_leaf: u32,
    /// SAH bins per axis (2..=64).
    #[arg(long, default_value_t = PickerParams::default().bvh.bins)]
    bvh_bins: u32,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct EditArgs {
    #[command(flatten)]
    terrain: TerrainArgs,
    /// Brush radius, metres.
    #[arg(long, default_value_t = 20.0)]
    radius: f32,
    /// Number of brushes.
    #[arg(long, default_value_t = 500)]
    count: usize,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum MapWhat {
    Lod,
    Sprites,
}

#[derive(Clone, Copy, ValueEnum)]
enum Backend {
    Hash,
    Quadtree,
}

#[derive(Clone, Copy, ValueEnum)]
enum Mode {
    Ranges,
    Sse,
}

#[derive(Args, Clone)]
struct TerrainArgs {
    /// Procedural N×N heightfield (ignored with --heightmap); default 4097, 1025 for
    /// `bench pick`.
    #[arg(long)]
    size: Option<u32>,
    /// Seed of the procedural terrain and the camera path.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Load a heightmap: .png (8/16-bit), .tif/.tiff (GeoTIFF DEM), .r16/.raw (u16 LE)
    /// or .f32 (f32 LE); RAW needs --raw-width and --raw-depth.
    #[arg(long)]
    heightmap: Option<PathBuf>,
    /// Samples per row of a RAW heightmap.
    #[arg(long)]
    raw_width: Option<u32>,
    /// Rows of a RAW heightmap.
    #[arg(long)]
    raw_depth: Option<u32>,
    /// Sample spacing, metres (default 1; a GeoTIFF's from its pixel size).
    #[arg(long)]
    spacing: Option<f32>,
    /// Metres per unit (integer formats: full scale; f32 and GeoTIFF: multiplier).
    #[arg(long)]
    height_scale: Option<f32>,
    /// Procedural: wavelength of the coarsest noise octave, metres.
    #[arg(long, default_value_t = 2048.0)]
    feature_size: f32,
    /// Cells per quadtree leaf (power of two, 2..=256).
    #[arg(long, default_value_t = 32)]
    leaf_size: u32,
}

#[derive(Args, Clone)]
struct ViewArgs {
    /// LOD policy.
    #[arg(long, value_enum, default_value_t = Mode::Ranges)]
    mode: Mode,
    /// SSE: max projected error, pixels.
    #[arg(long, default_value_t = 1.0)]
    pixel_error: f32,
    /// SSE: node budget.
    #[arg(long, default_value_t = 4096)]
    budget: u32,
    /// Ranges: view distance in metres (default: the far plane).
    #[arg(long)]
    view_distance: Option<f32>,
    /// Ranges: LOD distance ratio.
    #[arg(long, default_value_t = 2.0)]
    lod_ratio: f32,
    /// Viewport width, pixels.
    #[arg(long, default_value_t = 1920)]
    width: u32,
    /// Viewport height, pixels.
    #[arg(long, default_value_t = 1080)]
    height: u32,
    /// Vertical field of view, degrees.
    #[arg(long, default_value_t = 60.0)]
    fov: f32,
    /// Far plane, metres.
    #[arg(long, default_value_t = 40000.0)]
    far: f32,
    /// Frames on the camera path.
    #[arg(long, default_value_t = 600)]
    frames: usize,
}

#[derive(Args)]
struct LodArgs {
    #[command(flatten)]
    terrain: TerrainArgs,
    #[command(flatten)]
    view: ViewArgs,
    /// Also compare SSE and ranges triangle counts at the same max pixel error.
    #[arg(long)]
    compare: bool,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct MapArgs {
    /// What to draw: the terrain LOD selection, or a 2D broadphase on the sprites
    /// benchmark's boxes.
    #[arg(value_enum, default_value_t = MapWhat::Lod)]
    what: MapWhat,
    /// Sprites: boxes to draw.
    #[arg(long, default_value_t = 2000)]
    count: usize,
    /// Sprites: which broadphase.
    #[arg(long, value_enum, default_value_t = Backend::Hash)]
    backend: Backend,
    #[command(flatten)]
    terrain: TerrainArgs,
    #[command(flatten)]
    view: ViewArgs,
    #[command(flatten)]
    cam: CameraArgs,
    /// Output PNG.
    #[arg(long, default_value = "lod.png")]
    out: PathBuf,
    /// Longest image side, pixels.
    #[arg(long, default_value_t = 1024)]
    map_size: u32,
}

#[derive(Args, Clone)]
struct CameraArgs {
    /// Frame of the `bench lod` camera path to use.
    #[arg(long, default_value_t = 0)]
    frame: usize,
    /// Explicit camera position "x,y,z" (world metres) instead of the path.
    #[arg(long)]
    camera: Option<String>,
    /// With --camera: yaw in degrees (0 looks along -Z).
    #[arg(long, default_value_t = 0.0)]
    yaw: f32,
    /// With --camera: pitch in degrees (negative looks down).
    #[arg(long, default_value_t = -20.0)]
    pitch: f32,
}

/// Default viewer arguments (parsed from nothing) for the no-subcommand case.
#[cfg(feature = "viewer")]
#[derive(Parser)]
struct ViewerCli {
    #[command(flatten)]
    args: ViewerArgs,
}

#[cfg(feature = "viewer")]
#[derive(Args)]
struct ViewerArgs {
    #[command(flatten)]
    terrain: TerrainArgs,
    #[command(flatten)]
    window: WindowArgs,
}

/// What both viewers take about their window.
#[derive(Args)]
struct WindowArgs {
    /// Draw this many frames, write --screenshot and exit (for automation).
    #[arg(long)]
    frames: Option<u32>,
    /// Where the last frame (or F12) is written.
    #[arg(long)]
    screenshot: Option<PathBuf>,
    /// Window width, pixels.
    #[arg(long, default_value_t = 1280)]
    width: u32,
    /// Window height, pixels.
    #[arg(long, default_value_t = 720)]
    height: u32,
}

#[derive(Clone, Copy, ValueEnum)]
enum Shade {
    Shaded,
    Lod,
}

#[cfg(feature = "gpu")]
#[derive(Args)]
struct RenderArgs {
    #[command(flatten)]
    terrain: TerrainArgs,
    #[command(flatten)]
    view: ViewArgs,
    #[command(flatten)]
    cam: CameraArgs,
    /// Output PNG (the image is --width × --height).
    #[arg(long, default_value = "shot.png")]
    out: PathBuf,
    /// Colouring: height/slope shading or LOD level colours.
    #[arg(long, value_enum, default_value_t = Shade::Shaded)]
    shade: Shade,
    /// Draw triangle edges over the terrain.
    #[arg(long)]
    wireframe: bool,
    /// Turn CDLOD morphing off.
    #[arg(long)]
    no_morph: bool,
    /// Draw the selected nodes' boxes.
    #[arg(long)]
    boxes: bool,
}

#[derive(Args)]
struct GenerateArgs {
    #[command(flatten)]
    terrain: TerrainArgs,
    /// Output: a 16-bit PNG, or a 32-bit float GeoTIFF for .tif / .tiff.
    #[arg(long)]
    out: PathBuf,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("terrane: error: {e}");
            ExitCode::FAILURE
        }
    }
}

type Res<T> = Result<T, Box<dyn std::error::Error>>;

fn load(a: &TerrainArgs) -> Res<(Heightfield, String)> {
    load_sized(a, 4097)
}

fn load_sized(a: &TerrainArgs, default_size: u32) -> Res<(Heightfield, String)> {
    let size = a.size.unwrap_or(default_size);
    let opts = ImportOptions {
        spacing: a.spacing.unwrap_or(1.0),
        height_scale: a.height_scale,
        ..ImportOptions::default()
    };
    let Some(path) = &a.heightmap else {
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
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let raw_dims = || -> Res<(u32, u32)> {
        match (a.raw_width, a.raw_depth) {
            (Some(w), Some(d)) => Ok((w, d)),
            _ => Err("RAW heightmaps need --raw-width and --raw-depth".into()),
        }
    };
    let hf = match ext.as_str() {
        "png" => {
            let (hf, rep) = Heightfield::from_png_path(path, &opts)?;
            for w in rep.warnings {
                eprintln!("terrane: warning: {w}");
            }
            hf
        }
        "tif" | "tiff" => {
            let opts = GeoTiffOptions {
                spacing: a.spacing,
                height_scale: a.height_scale,
                ..GeoTiffOptions::default()
            };
            let (hf, rep) = Heightfield::from_geotiff_path(path, &opts)?;
            for w in &rep.warnings {
                eprintln!("terrane: warning: {w}");
            }
            if rep.nodata_filled > 0 {
                eprintln!(
                    "terrane: {} NoData samples filled from their nearest valid sample",
                    rep.nodata_filled
                );
            }
            hf
        }
        "r16" | "raw" => {
            let (w, d) = raw_dims()?;
            Heightfield::from_raw_u16_path(path, w, d, &opts)?
        }
        "f32" | "r32" => {
            let (w, d) = raw_dims()?;
            Heightfield::from_raw_f32_path(path, w, d, &opts)?
        }
        _ => {
            return Err(format!(
                "{}: unknown heightmap extension (png, tif, tiff, r16, raw, f32, r32)",
                path.display()
            )
            .into())
        }
    };
    Ok((hf, path.display().to_string()))
}

fn settings(v: &ViewArgs) -> LodSettings {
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

fn run(cli: Cli) -> Res<()> {
    let Some(cmd) = cli.cmd else {
        #[cfg(feature = "viewer")]
        {
            // No subcommand: the viewer on the built-in terrain.
            use clap::Parser;
            let v = ViewerCli::parse_from(["terrane"]);
            return run_viewer(&v.args);
        }
        #[cfg(not(feature = "viewer"))]
        {
            use clap::CommandFactory;
            Cli::command().print_help()?;
            println!("\nBuilt without the `viewer` feature: try `terrane bench lod`.");
            return Ok(());
        }
    };
    match cmd {
        Cmd::Bench(BenchCmd::Lod(a)) => {
            if a.view.frames == 0 {
                return Err("--frames must be at least 1".into());
            }
            let t0 = std::time::Instant::now();
            let (hf, source) = load(&a.terrain)?;
            let t_load = t0.elapsed();
            let t0 = std::time::Instant::now();
            let terrain = Terrain::new(hf, a.terrain.leaf_size)?;
            let t_build = t0.elapsed();
            let cfg = LodBenchConfig {
                settings: settings(&a.view),
                frames: a.view.frames,
                viewport: UVec2::new(a.view.width, a.view.height),
                fov_y: a.view.fov.to_radians(),
                far: a.view.far,
                seed: a.terrain.seed,
                compare: a.compare,
                source,
                load_s: t_load.as_secs_f64(),
                build_s: t_build.as_secs_f64(),
            };
            let r = run_lod_bench(&terrain, &cfg)?;
            if a.json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                println!(
                    "heightfield {}x{} ({}), load/generate {:.2} s, quadtree build {:.2} s, {} levels, {:.2} MiB",
                    r.heightfield.width,
                    r.heightfield.depth,
                    r.heightfield.source,
                    r.heightfield.load_s,
                    r.heightfield.quadtree_build_s,
                    r.quadtree_levels,
                    r.quadtree_bytes as f64 / (1 << 20) as f64
                );
                println!(
                    "mode {}, {} frames at {}x{}: select median {:.1} us (p99 {:.1}, max {:.1}); brute force {:.1} us; speedup {:.1}x",
                    r.mode, r.frames, r.viewport[0], r.viewport[1], r.select_us.median, r.select_us.p99,
                    r.select_us.max, r.brute_us.median, r.speedup_vs_brute
                );
                println!(
                    "nodes visited {} selected {} culled {} (medians); triangles {}; max pixel error median {:.2} px; budget hit {} frames; view distance too small {} frames",
                    r.nodes.visited_median, r.nodes.selected_median, r.nodes.culled_median, r.triangles_median,
                    r.max_pixel_error, r.budget_hit_frames, r.view_distance_too_small_frames
                );
                if let Some(c) = &r.sse_vs_ranges {
                    println!(
                        "sse/ranges triangles at the same max pixel error: median ratio {:.3} over {} frames ({} vs {} triangles, {:.2} px)",
                        c.triangle_ratio_median, c.frames_compared, c.sse_triangles_median, c.ranges_triangles_median,
                        c.pixel_error_median
                    );
                }
            }
            Ok(())
        }
        Cmd::Bench(BenchCmd::Edit(a)) => {
            if a.count == 0 {
                return Err("--count must be at least 1".into());
            }
            let (hf, _) = load(&a.terrain)?;
            let mut terrain = Terrain::new(hf, a.terrain.leaf_size)?;
            let r = run_edit_bench(&mut terrain, a.radius, a.count, a.terrain.seed)?;
            if a.json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                println!(
                    "{}x{}: {} brushes of {} m with quadtree update: median {:.1} us, p99 {:.1} us, max {:.1} us",
                    r.heightfield[0], r.heightfield[1], r.edits, r.radius, r.edit_us.median, r.edit_us.p99, r.edit_us.max
                );
            }
            Ok(())
        }
        Cmd::Bench(BenchCmd::Sprites(a)) => {
            if a.frames == 0 {
                return Err("--frames must be at least 1".into());
            }
            let r = run_sprites_bench(a.count, a.frames, a.seed, a.check)?;
            if a.check && !r.backends_agree {
                return Err("the backends found different pair sets".into());
            }
            if a.json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                for (name, b) in [("hash", &r.hash), ("quadtree", &r.quadtree)] {
                    println!(
                        "{name}: {} boxes, {:.0} pairs/frame: update {:.3} ms + pairs {:.3} ms = frame {:.3} ms (median of {} frames), {} bytes",
                        r.count, r.pairs_per_frame, b.update_ms_median, b.pairs_ms_median, b.frame_ms_median, r.frames, b.memory_bytes
                    );
                }
                println!(
                    "world: step {:.3} ms (median), {} substeps, {} contacts",
                    r.world_step_ms_median, r.world_substeps, r.world_contacts
                );
            }
            Ok(())
        }
        Cmd::Bench(BenchCmd::Pick(a)) => {
            let (hf, _) = load_sized(&a.terrain, 1025)?;
            let mut params = PickerParams {
                chunk_cells: a.chunk_cells,
                ..PickerParams::default()
            };
            params.bvh.max_leaf = a.bvh_leaf;
            params.bvh.bins = a.bvh_bins;
            let r = run_pick_bench(&hf, params, a.rays, a.check, a.terrain.seed)?;
            if a.json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                println!(
                    "{}x{}: {} triangles in {} chunks, build {:.0} ms; {:.3} M rays/s stackless, {:.3} M rays/s stack, {:.3} M rays/s wide; {} of {} hit; {} misses and {} t mismatches vs the f64 reference over {} rays; update after a 20 m brush {:.3} ms median, {:.3} ms max over {} frames",
                    r.heightfield[0], r.heightfield[1], r.triangles, r.chunks, r.build_ms,
                    r.stackless_rays_per_s / 1e6, r.stack_rays_per_s / 1e6, r.wide_rays_per_s / 1e6, r.hits, r.rays,
                    r.misses_vs_reference, r.t_mismatches, r.checked, r.refit_ms, r.refit_ms_max, r.edit_frames
                );
            }
            Ok(())
        }
        Cmd::Map(a) if matches!(a.what, MapWhat::Sprites) => {
            let scene = SpriteScene::new(a.count, a.terrain.seed);
            let boxes: Vec<Aabb2> = (0..a.count).map(|i| scene.aabb(i)).collect();
            let mut bp: Box<dyn Broadphase> = match a.backend {
                Backend::Hash => Box::new(SpatialHash::new(HashParams::default())?),
                Backend::Quadtree => Box::new(LooseQuadtree::new(QuadtreeParams::default())?),
            };
            for b in &boxes {
                bp.insert(*b)?;
            }
            let mut pairs = Vec::new();
            bp.pairs(&mut pairs);
            let view = Aabb2::new(Vec2::ZERO, Vec2::splat(scene.side));
            draw_broadphase_map(bp.as_ref(), &boxes, view, a.map_size)?.save_png(&a.out)?;
            let st = bp.stats();
            println!(
                "{}: {} boxes, {} pairs, {} cells/nodes in use (max {} objects, mean {:.2})",
                a.out.display(),
                a.count,
                pairs.len(),
                st.cells,
                st.max_per_cell,
                st.mean_per_cell
            );
            Ok(())
        }
        Cmd::Map(a) => {
            let (hf, _) = load(&a.terrain)?;
            let terrain = Terrain::new(hf, a.terrain.leaf_size)?;
            let v = &a.view;
            let cam = pick_camera(&a.cam, v, &terrain, a.terrain.seed)?;
            let sel = terrain.select(&cam, &settings(v))?;
            let pm = draw_lod_map(
                &terrain,
                &cam,
                &sel,
                &MapOptions {
                    max_size: a.map_size,
                },
            )?;
            pm.save_png(&a.out)?;
            let s = sel.stats;
            println!(
                "{}: {} nodes ({} visited, {} culled), {} triangles, max pixel error {:.2} px",
                a.out.display(),
                s.selected,
                s.visited,
                s.culled,
                s.triangles,
                s.max_pixel_error
            );
            Ok(())
        }
        #[cfg(feature = "gpu")]
        Cmd::Render(a) => run_render(&a),
        #[cfg(feature = "viewer")]
        Cmd::View(a) => run_viewer(&a),
        #[cfg(feature = "gpu")]
        Cmd::Bench(BenchCmd::Render(a)) => {
            let (hf, _) = load(&a.terrain)?;
            let terrain = Terrain::new(hf, a.terrain.leaf_size)?;
            let v = &a.view;
            if v.frames == 0 {
                return Err("--frames must be at least 1".into());
            }
            let path = flyover_path(
                terrain.heightfield(),
                v.frames,
                UVec2::new(v.width, v.height),
                v.fov.to_radians(),
                v.far,
                a.terrain.seed,
            );
            let r = terrane::render::run_render_bench(
                &terrain,
                &path,
                &settings(v),
                &terrane::render::RenderSettings::default(),
                v.width,
                v.height,
            )?;
            if a.json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                println!(
                    "{} frames at {}x{} on {}",
                    r.frames, r.width, r.height, r.adapter
                );
                println!(
                    "cpu per frame: median {:.0} us (select {:.0}, prepare {:.0}, encode {:.0}); gpu {}",
                    r.cpu_frame_us.median,
                    r.select_us.median,
                    r.prepare_us.median,
                    r.encode_us.median,
                    r.gpu_us
                        .map(|g| format!("median {:.0} us", g.median))
                        .unwrap_or_else(|| "no timestamps".into())
                );
                println!(
                    "draw calls {:.0}, instances {:.0}, triangles {:.0} (medians); {}",
                    r.draw_calls_median, r.instances_median, r.triangles_median, r.note
                );
            }
            Ok(())
        }
        Cmd::Bench(BenchCmd::Import(a)) => {
            let r = run_import_bench(a.points, a.grid, a.seed, a.threads)?;
            if a.json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                println!(
                    "{} points to {}² samples, {} threads",
                    a.points, r.grid, r.threads
                );
                for (name, x) in [
                    ("natural neighbour", &r.natural_neighbor),
                    ("barycentric", &r.barycentric),
                ] {
                    println!(
                        "{name}: triangulate {:.0} ms, interpolate {:.0} ms, total {:.0} ms, {} triangles, max error {:.3} m, rms {:.4} m",
                        x.triangulate_ms, x.interpolate_ms, x.total_ms, x.triangles, x.max_error_m, x.rms_error_m
                    );
                }
            }
            Ok(())
        }
        Cmd::Import(a) => run_import(&a),
        Cmd::Bench(BenchCmd::Tiles(a)) => {
            let cfg = terrane::bench::TilesBenchConfig {
                size: a.size,
                frames: a.frames,
                screen: (a.width.max(1), a.height.max(1)),
                seed: a.seed,
                baseline: !a.no_baseline,
                ..Default::default()
            };
            let r = terrane::bench::run_tiles_bench(&cfg)?;
            if a.json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                println!(
                    "{}x{} tiles, {} layers, {} tiles in {} chunks ({:.0} MiB); generated in {:.0} ms, indexed in {:.1} ms",
                    r.size, r.size, r.layers, r.tiles, r.chunks, r.map_mib, r.generate_ms, r.index_ms
                );
                for z in &r.runs {
                    println!(
                        "zoom {}: {:.0}x{:.0} px view, {:.0} chunks, {:.0} tiles/frame; select {:.1} µs, prepare {:.0} µs (p99 {:.0}), no-index baseline {:.0} µs (medians of {} frames)",
                        z.zoom, z.view_px.0, z.view_px.1, z.chunks_drawn, z.tiles_drawn, z.select_us.median, z.prepare_us.median, z.prepare_us.p99, z.brute_us.median, r.frames
                    );
                }
            }
            Ok(())
        }
        Cmd::Tiles(TilesArgs { cmd: None, view }) => run_tiles_viewer(&view),
        Cmd::Tiles(TilesArgs {
            cmd: Some(TilesCmd::Demo { out }),
            ..
        }) => {
            use terrane::tiles::demo::{demo_atlas_rgba, demo_map_json, demo_map_tmx};
            std::fs::create_dir_all(&out)?;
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
        Cmd::Tiles(TilesArgs {
            cmd: Some(TilesCmd::Render(a)),
            ..
        }) => {
            use terrane::tiles::{load_atlases, load_map, render_view, View2};
            let c: Vec<&str> = a.camera.split(',').map(str::trim).collect();
            let (x, y, zoom) = match c.as_slice() {
                [x, y, z] => (x.parse::<f32>()?, y.parse::<f32>()?, z.parse::<u32>()?),
                _ => return Err("--camera wants x,y,zoom".into()),
            };
            let m = load_map(&a.map)?;
            let pixels = load_atlases(&m)?;
            let atlases = m.atlases(&pixels);
            let t0 = std::time::Instant::now();
            let pm = render_view(
                &m.map,
                &atlases,
                a.width,
                a.height,
                View2 { x, y, zoom },
                a.time_ms,
            )?;
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            pm.save_png(&a.out)?;
            println!(
                "{}: {}x{} at zoom {zoom} from {} ({} layers), drawn in {ms:.1} ms",
                a.out.display(),
                a.width,
                a.height,
                a.map.display(),
                m.map.layers.len()
            );
            Ok(())
        }
        Cmd::Generate(a) => {
            let (hf, _) = load(&a.terrain)?;
            let tif =
                a.out.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                    e.eq_ignore_ascii_case("tif") || e.eq_ignore_ascii_case("tiff")
                });
            if tif {
                hf.write_geotiff(&a.out)?;
                println!(
                    "{}: {}x{} samples at {} m, f32 GeoTIFF",
                    a.out.display(),
                    hf.width(),
                    hf.depth(),
                    hf.spacing()
                );
                return Ok(());
            }
            let m = hf.write_png16(&a.out)?;
            println!(
                "{}: {}x{} samples, 0 = {:.3} m, 65535 = {:.3} m",
                a.out.display(),
                hf.width(),
                hf.depth(),
                m.min,
                m.max
            );
            Ok(())
        }
    }
}

fn run_import(a: &ImportArgs) -> Res<()> {
    let fill = match a.fill.as_str() {
        "nearest" => Fill::Nearest,
        v => Fill::Value(
            v.parse::<f32>()
                .map_err(|_| format!("--fill {v:?}: use `nearest` or a height"))?,
        ),
    };
    let ext = a
        .input
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let (hf, report) = match ext.as_str() {
        "tif" | "tiff" => {
            let opts = GeoTiffOptions {
                spacing: a.spacing,
                height_scale: a.height_scale,
                nodata: a.nodata,
                fill,
                ..GeoTiffOptions::default()
            };
            let (hf, rep) = Heightfield::from_geotiff_path(&a.input, &opts)?;
            for w in &rep.warnings {
                eprintln!("terrane: warning: {w}");
            }
            let json = serde_json::to_value(&rep)?;
            (hf, json)
        }
        "csv" | "txt" | "xyz" | "pts" => {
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
            let columns: [usize; 3] = cols.try_into().map_err(|_| {
                format!(
                    "--columns {:?}: exactly three indices (x, y, height)",
                    a.columns
                )
            })?;
            let format = PointsFormat {
                columns,
                ..PointsFormat::default()
            };
            let opts = PointsOptions {
                spacing: a.spacing.unwrap_or(1.0),
                interpolation: match a.interp {
                    Interp::Natural => Interpolation::NaturalNeighbor,
                    Interp::Barycentric => Interpolation::Barycentric,
                },
                outside: fill,
                ..PointsOptions::default()
            };
            let (hf, rep) = Heightfield::from_points_path(&a.input, &format, &opts)?;
            let json = serde_json::to_value(&rep)?;
            (hf, json)
        }
        _ => {
            return Err(format!(
            "{}: unknown input extension (tif, tiff for GeoTIFF; csv, txt, xyz, pts for points)",
            a.input.display()
        )
            .into())
        }
    };
    let m = hf.write_png16(&a.out)?;
    if a.json {
        let out = serde_json::json!({
            "input": a.input.display().to_string(),
            "out": a.out.display().to_string(),
            "width": hf.width(),
            "depth": hf.depth(),
            "spacing": hf.spacing(),
            "png_min_m": m.min,
            "png_max_m": m.max,
            "report": report,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "{}: {}x{} samples at {} m, 0 = {:.3} m, 65535 = {:.3} m",
            a.out.display(),
            hf.width(),
            hf.depth(),
            hf.spacing(),
            m.min,
            m.max
        );
        if let serde_json::Value::Object(map) = &report {
            for (k, v) in map {
                println!("  {k}: {v}");
            }
        }
    }
    Ok(())
}

/// The camera of `--camera x,y,z --yaw --pitch`, or frame `--frame` of the `bench lod` path.
fn pick_camera(c: &CameraArgs, v: &ViewArgs, terrain: &Terrain, seed: u64) -> Res<Camera> {
    let a = c;
    Ok(match &a.camera {
        Some(s) => {
            let p: Vec<f64> = s
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()?;
            if p.len() != 3 {
                return Err("--camera wants x,y,z".into());
            }
            let mut c = Camera::from_yaw_pitch(
                DVec3::new(p[0], p[1], p[2]),
                a.yaw.to_radians(),
                a.pitch.to_radians(),
            );
            c.viewport = UVec2::new(v.width, v.height);
            c.fov_y = v.fov.to_radians();
            c.far = v.far;
            c
        }
        None => {
            let path = flyover_path(
                terrain.heightfield(),
                v.frames.max(1),
                UVec2::new(v.width, v.height),
                v.fov.to_radians(),
                v.far,
                seed,
            );
            *path
                .get(a.frame)
                .ok_or("--frame is past the end of the path (see --frames)")?
        }
    })
}

#[cfg(feature = "gpu")]
fn run_render(a: &RenderArgs) -> Res<()> {
    use terrane::debug::node_box_lines;
    use terrane::render::{write_png, GpuContext, HeadlessRenderer, RenderSettings, ShadeMode};
    let (hf, name) = load(&a.terrain)?;
    let terrain = Terrain::new(hf, a.terrain.leaf_size)?;
    let v = &a.view;
    let cam = pick_camera(&a.cam, v, &terrain, a.terrain.seed)?;
    let sel = terrain.select(&cam, &settings(v))?;
    let ctx = GpuContext::headless(false)?;
    let adapter = ctx.adapter_name();
    let mut r = HeadlessRenderer::new(ctx, &terrain, v.width, v.height)?;
    let rs = RenderSettings {
        mode: match a.shade {
            Shade::Shaded => ShadeMode::Shaded,
            Shade::Lod => ShadeMode::LodColors,
        },
        wireframe: a.wireframe,
        morph: !a.no_morph,
        ..RenderSettings::default()
    };
    let mut lines = Vec::new();
    if a.boxes {
        node_box_lines(&sel, terrain.heightfield().extent(), &mut lines);
    }
    let (rgba, fs) = r.render(&cam, &sel, &rs, &lines)?;
    write_png(&a.out, &rgba, v.width, v.height)?;
    let cover = terrane::render::coverage(&rgba);
    println!(
        "{}: {}x{} on {adapter}, terrain {name}: {} nodes, {} instances, {} draw calls, {} triangles, {:.1}% of pixels drawn",
        a.out.display(),
        v.width,
        v.height,
        sel.stats.selected,
        fs.instances,
        fs.draw_calls,
        fs.triangles,
        cover * 100.0
    );
    if cover == 0.0 {
        return Err(
            "the frame is only sky: the camera sees no terrain (see --camera / --frame)".into(),
        );
    }
    Ok(())
}

#[cfg(feature = "viewer")]
fn run_tiles_viewer(a: &TilesViewArgs) -> Res<()> {
    use terrane::tiles::demo::{demo_atlas_rgba, demo_map_json};
    use terrane::tiles::{load_atlases, load_map, parse_tiled_json};
    let (m, pixels) = match &a.map {
        Some(p) => {
            let m = load_map(p)?;
            let px = load_atlases(&m)?;
            (m, px)
        }
        None => (
            parse_tiled_json(&demo_map_json("demo_tiles.png"), std::path::Path::new("."))?,
            vec![demo_atlas_rgba()],
        ),
    };
    terrane::viewer::run_tiles(
        m,
        pixels,
        terrane::viewer::TilesViewerOptions {
            frames: a.window.frames,
            screenshot: a.window.screenshot.clone(),
            size: Some((a.window.width, a.window.height)),
            sprites: a.sprites,
            sprite_gid: a.sprite_gid,
            ..Default::default()
        },
    )?;
    Ok(())
}

#[cfg(not(feature = "viewer"))]
fn run_tiles_viewer(_a: &TilesViewArgs) -> Res<()> {
    Err("this terrane was built without the `viewer` feature; `terrane tiles render` draws a view on the CPU".into())
}

#[cfg(feature = "viewer")]
fn run_viewer(a: &ViewerArgs) -> Res<()> {
    let t0 = std::time::Instant::now();
    // The built-in terrain: 2049² procedural samples at 2 m (a 4 km square).
    let hf = if a.terrain.heightmap.is_none() && a.terrain.size.is_none() {
        Heightfield::generate(&GenerateParams {
            spacing: a.terrain.spacing.unwrap_or(2.0),
            amplitude: a.terrain.height_scale.unwrap_or(500.0),
            feature_size: 3000.0,
            ..GenerateParams::new(2049, 2049, a.terrain.seed)
        })?
    } else {
        load(&a.terrain)?.0
    };
    let terrain = Terrain::new(hf, a.terrain.leaf_size)?;
    eprintln!(
        "terrane: {}x{} terrain ready in {:.2} s",
        terrain.heightfield().width(),
        terrain.heightfield().depth(),
        t0.elapsed().as_secs_f64()
    );
    terrane::viewer::run(
        terrain,
        terrane::viewer::ViewerOptions {
            frames: a.window.frames,
            screenshot: a.window.screenshot.clone(),
            size: Some((a.window.width, a.window.height)),
        },
    )?;
    Ok(())
}
