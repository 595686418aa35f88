//! The command line: every subcommand's arguments (clap derive). One concern, kept in
//! one file on purpose: it is only the argument structs, their value parsers and the
//! small conversions to library settings, so a flag's name, help and default are
//! found in one place (the commands themselves live in their own files).

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
use terrane::picking::PickerParams;

#[derive(Parser)]
#[command(
    name = "terrane",
    version,
    about = "Terrane: the terrain and tile viewers (the default), benchmarks, pictures, terrain generation and import"
)]
pub struct Cli {
    #[command(subcommand)]
    pub cmd: Option<Cmd>,
}

#[derive(Subcommand)]
pub enum Cmd {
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
    /// Generate a procedural heightfield (or convert a heightmap) and save it (PNG,
    /// GeoTIFF or RAW, by the output's extension).
    Generate(GenerateArgs),
    /// Import real terrain (a GeoTIFF DEM, a text file of x, y, height points, or any
    /// heightmap) and save it as a 16-bit PNG, with the import report.
    Import(ImportArgs),
    /// 2D tile maps: the 2D viewer (no subcommand), a CPU render of a view, or the demo
    /// content.
    Tiles(TilesArgs),
}

#[derive(Subcommand)]
pub enum BenchCmd {
    /// LOD selection and culling along a deterministic flyover, vs a brute-force baseline.
    Lod(LodArgs),
    /// Brush edits with their quadtree update, at seeded random positions.
    Edit(EditArgs),
    /// Terrain picking: closest-hit throughput, f64 reference check, refit after a brush.
    Pick(PickArgs),
    /// Props: scatter, octree culling along the `bench lod` flight vs brute force, k-d
    /// tree k-nearest rate, the moving herd's LBVH rebuild vs binned SAH.
    Props(PropsArgs),
    /// 2D broadphases on moving boxes: update and all-pairs time per frame.
    Sprites(SpritesArgs),
    /// Scattered points to a grid: triangulation and interpolation time, and error.
    Import(ImportBenchArgs),
    /// A streamed terrain (a GeoTIFF, tiled or striped): a real-time low, fast flight measuring
    /// time to the first complete frame, per-frame cost, page traffic, fallback and peak
    /// memory.
    Stream(StreamBenchArgs),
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
pub struct RenderBenchArgs {
    #[command(flatten)]
    pub terrain: TerrainArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    #[command(flatten)]
    pub look: LookArgs,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct ImportBenchArgs {
    /// Random points of the procedural surface.
    #[arg(long, default_value_t = 1_000_000)]
    pub points: usize,
    /// Grid samples per side (1 m spacing).
    #[arg(long, default_value_t = 2049)]
    pub grid: u32,
    /// Seed of the surface and the points.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Interpolation threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct TilesArgs {
    #[command(subcommand)]
    pub cmd: Option<TilesCmd>,
    #[command(flatten)]
    pub view: TilesViewArgs,
}

/// `terrane tiles [--map PATH]`: the 2D viewer.
#[derive(Args)]
pub struct TilesViewArgs {
    /// A Tiled map (.tmx, .tmj, .json); default: the built-in demo map.
    #[arg(long)]
    pub map: Option<PathBuf>,
    #[command(flatten)]
    pub window: WindowArgs,
    /// Physics sprites at the start.
    #[arg(long, default_value_t = 300)]
    pub sprites: u32,
    /// Tile (global id) the sprites show; default the map's first tile object.
    #[arg(long)]
    pub sprite_gid: Option<u32>,
    /// Draw shape, point and text objects as Tiled does (on/off; tile objects are
    /// always drawn).
    #[arg(long, default_value = "on", value_name = "on|off", action = clap::ArgAction::Set, hide_possible_values = true,
          value_parser = clap::builder::BoolishValueParser::new())]
    pub objects: bool,
    #[command(flatten)]
    pub scripted: ScriptArgs,
}

/// Scripted, deterministic runs of both viewers.
#[derive(Args)]
pub struct ScriptArgs {
    /// Replay this input script (one `FRAME ACTION ARGS` per line: key, move, button,
    /// wheel, screenshot; the terrain viewer also drop, save, undo, redo); the run ends
    /// a frame after its last action unless --frames says otherwise.
    #[arg(long)]
    pub script: Option<PathBuf>,
    /// Simulate every frame as this many seconds (deterministic runs).
    #[arg(long)]
    pub fixed_dt: Option<f32>,
    /// Write a JSON report of the run here (terrain viewer: camera, terrain hash,
    /// edits, picks, saves; 2D viewer: sprites, camera, state hash; both: frame times).
    #[arg(long)]
    pub report: Option<PathBuf>,
}

#[cfg(feature = "viewer")]
impl ScriptArgs {
    /// The parsed script and the checked fixed step; errors name the flag.
    pub fn load(&self) -> Result<(Option<terrane::viewer::script::Script>, Option<f32>), String> {
        if let Some(dt) = self.fixed_dt {
            if !(dt.is_finite() && dt > 0.0 && dt <= 1.0) {
                return Err(format!("--fixed-dt {dt}: expected seconds in (0, 1]"));
            }
        }
        let script = match &self.script {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .map_err(|e| format!("--script {}: {e}", p.display()))?;
                Some(
                    terrane::viewer::script::Script::parse(&text)
                        .map_err(|e| format!("--script {}: {e}", p.display()))?,
                )
            }
            None => None,
        };
        Ok((script, self.fixed_dt))
    }
}

#[derive(Args)]
pub struct TilesBenchArgs {
    /// Map side, tiles.
    #[arg(long, default_value_t = 4096)]
    pub size: u32,
    /// Frames per zoom.
    #[arg(long, default_value_t = 240)]
    pub frames: u32,
    /// Screen width, pixels.
    #[arg(long, default_value_t = 1920)]
    pub width: u32,
    /// Screen height, pixels.
    #[arg(long, default_value_t = 1080)]
    pub height: u32,
    /// Skip the no-index baseline.
    #[arg(long)]
    pub no_baseline: bool,
    /// Scrolling speed of the GPU-resident path's second run, screen pixels per frame.
    #[arg(long, default_value_t = 8.0)]
    pub scroll_px: f32,
    /// Seed of the map.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Subcommand)]
pub enum TilesCmd {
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
pub struct TilesRenderArgs {
    /// A Tiled map: .tmx, .tmj or .json; default: the built-in demo map.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Output PNG.
    #[arg(long, default_value = "view.png", value_parser = png_path)]
    pub out: PathBuf,
    /// "x,y,zoom": world pixel at the top-left and an integer zoom.
    #[arg(long, default_value = "0,0,2", allow_hyphen_values = true)]
    pub camera: String,
    /// Image width, pixels.
    #[arg(long, default_value_t = 1280)]
    pub width: u32,
    /// Image height, pixels.
    #[arg(long, default_value_t = 768)]
    pub height: u32,
    /// Animation time, milliseconds.
    #[arg(long, default_value_t = 0)]
    pub time_ms: u64,
    /// Draw shape, point and text objects as Tiled does (on/off; tile objects are
    /// always drawn).
    #[arg(long, default_value = "on", value_name = "on|off", action = clap::ArgAction::Set, hide_possible_values = true,
          value_parser = clap::builder::BoolishValueParser::new())]
    pub objects: bool,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Interp {
    Natural,
    Barycentric,
}

#[derive(Args)]
pub struct ImportArgs {
    /// Input: .tif/.tiff (GeoTIFF) or .csv/.txt/.xyz (points: x, y, height per line).
    pub input: PathBuf,
    /// Output heightmap, format by extension: a 16-bit PNG, a tiled 32-bit float
    /// GeoTIFF with overviews (.tif, .tiff), u16 RAW (.r16, .raw) or f32 RAW (.f32,
    /// .r32).
    #[arg(long, value_parser = heightmap_out)]
    pub out: PathBuf,
    /// Sample spacing, metres (points: default 1; GeoTIFF: default from the file).
    #[arg(long)]
    pub spacing: Option<f32>,
    /// Metres per stored unit (GeoTIFF; default from its vertical units, else 1).
    #[arg(long)]
    pub height_scale: Option<f32>,
    /// GeoTIFF NoData value (default: GDAL's tag).
    #[arg(long, allow_hyphen_values = true)]
    pub nodata: Option<f64>,
    /// Fill for NoData / outside the points' hull: `nearest` or a height.
    #[arg(long, default_value = "nearest", allow_hyphen_values = true)]
    pub fill: String,
    /// Points: zero-based columns of x, y and height.
    #[arg(long, default_value = "0,1,2")]
    pub columns: String,
    /// Points: interpolation.
    #[arg(long, value_enum, default_value_t = Interp::Natural)]
    pub interp: Interp,
    /// Print the import report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Convert a GeoTIFF to a .tif tile by tile, never holding the raster: the same
    /// file as without (`--compress` and `--tile-size` alike; `--compress none` for a
    /// file to edit, which saves in place). Automatic past the in-memory limit (2³⁰
    /// samples).
    #[arg(long)]
    pub stream: bool,
    #[command(flatten)]
    pub tiff: TiffOutArgs,
}

#[derive(Args)]
pub struct SpritesArgs {
    /// Boxes (half-sizes 0.5..2 in a world of side 3·√count).
    #[arg(long, default_value_t = 100_000)]
    pub count: usize,
    /// Frames timed.
    #[arg(long, default_value_t = 100)]
    pub frames: usize,
    /// Seed of the scene.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Keep every frame's pairs and check both backends found the same sets.
    #[arg(long)]
    pub check: bool,
    /// Instead: time Terrane's broadphases against broccoli, rstar and parry2d in
    /// interleaved rounds of `--frames` frames, every frame's pair counts checked equal
    /// (needs a build with `--features peers`).
    #[arg(long)]
    pub peers: bool,
    /// Interleaved rounds with `--peers`.
    #[arg(long, default_value_t = 15)]
    pub rounds: usize,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct PickArgs {
    #[command(flatten)]
    pub terrain: TerrainArgs,
    /// Rays to cast.
    #[arg(long, default_value_t = 1_000_000)]
    pub rays: usize,
    /// Rays compared with the f64 DDA reference.
    #[arg(long, default_value_t = 10_000)]
    pub check: usize,
    /// Cells per chunk side (one BLAS per chunk).
    #[arg(long, default_value_t = PickerParams::default().chunk_cells)]
    pub chunk_cells: u32,
    /// Largest BLAS leaf: cells for terrain chunks (1..=64), triangles for meshes.
    #[arg(long, default_value_t = PickerParams::default().bvh.max_leaf)]
    pub bvh_leaf: u32,
    /// SAH bins per axis (2..=64).
    #[arg(long, default_value_t = PickerParams::default().bvh.bins)]
    pub bvh_bins: u32,
    /// Instead: time the picker against obvhs, bvh and parry3d (and Terrane's mesh BLAS
    /// against the soup BVHs) on the same triangles and `--rays` rays in interleaved
    /// rounds, hit counts checked (needs a build with `--features peers`).
    #[arg(long)]
    pub peers: bool,
    /// Interleaved rounds with `--peers`.
    #[arg(long, default_value_t = 15)]
    pub rounds: usize,
    /// obvhs build preset with `--peers`: fastest, very-fast, fast, medium, slow or
    /// very-slow (default: slow, the best-traversing one measured on this workload).
    #[arg(long, default_value = "slow")]
    pub obvhs_preset: String,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct EditArgs {
    #[command(flatten)]
    pub terrain: TerrainArgs,
    /// Brush radius, metres.
    #[arg(long, default_value_t = 20.0)]
    pub radius: f32,
    /// Number of brushes.
    #[arg(long, default_value_t = 500)]
    pub count: usize,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum MapWhat {
    Lod,
    Sprites,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Backend {
    Hash,
    Quadtree,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Mode {
    Ranges,
    Sse,
}

#[derive(Args, Clone)]
pub struct TerrainArgs {
    /// Procedural N×N heightfield (ignored with --heightmap); default 4097, 1025 for
    /// `bench pick`; the viewer without --size or --heightmap opens a built-in 2049² at
    /// 2 m spacing and 500 m height.
    #[arg(long)]
    pub size: Option<u32>,
    /// Seed of the procedural terrain and the camera path.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Load a heightmap: .png (8/16-bit), .tif/.tiff (GeoTIFF DEM), .r16/.raw (u16 LE),
    /// .f32/.r32 (f32 LE) or a point file (.csv/.txt/.xyz/.pts); RAW needs --raw-width
    /// and --raw-depth.
    #[arg(long)]
    pub heightmap: Option<PathBuf>,
    /// Samples per row of a RAW heightmap.
    #[arg(long)]
    pub raw_width: Option<u32>,
    /// Rows of a RAW heightmap.
    #[arg(long)]
    pub raw_depth: Option<u32>,
    /// Sample spacing, metres (default 1; a GeoTIFF's from its pixel size).
    #[arg(long)]
    pub spacing: Option<f32>,
    /// Metres per unit (integer formats: full scale; f32 and GeoTIFF: multiplier).
    #[arg(long)]
    pub height_scale: Option<f32>,
    /// Procedural: wavelength of the coarsest noise octave, metres.
    #[arg(long, default_value_t = 2048.0)]
    pub feature_size: f32,
    /// Cells per quadtree leaf (power of two, 2..=256).
    #[arg(long, default_value_t = 32)]
    pub leaf_size: u32,
}

#[derive(Args, Clone)]
pub struct ViewArgs {
    /// LOD policy.
    #[arg(long, value_enum, default_value_t = Mode::Ranges)]
    pub mode: Mode,
    /// SSE: max projected error, pixels.
    #[arg(long, default_value_t = 1.0)]
    pub pixel_error: f32,
    /// SSE: node budget.
    #[arg(long, default_value_t = 4096)]
    pub budget: u32,
    /// Ranges: view distance in metres (default: the far plane).
    #[arg(long)]
    pub view_distance: Option<f32>,
    /// Ranges: LOD distance ratio.
    #[arg(long, default_value_t = 2.0)]
    pub lod_ratio: f32,
    /// Viewport width, pixels.
    #[arg(long, default_value_t = 1920)]
    pub width: u32,
    /// Viewport height, pixels.
    #[arg(long, default_value_t = 1080)]
    pub height: u32,
    /// Vertical field of view, degrees.
    #[arg(long, default_value_t = 60.0)]
    pub fov: f32,
    /// Far plane, metres.
    #[arg(long, default_value_t = 40000.0)]
    pub far: f32,
    /// Frames on the camera path.
    #[arg(long, default_value_t = 600)]
    pub frames: usize,
}

#[derive(Args)]
pub struct PropsArgs {
    #[command(flatten)]
    pub terrain: TerrainArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Props to place (the default types' densities are scaled to reach about this).
    #[arg(long, default_value_t = 1_000_000)]
    pub count: usize,
    /// Moving props (the herd) whose LBVH is rebuilt every frame.
    #[arg(long, default_value_t = 100_000)]
    pub moving: usize,
    /// k-nearest queries timed for each k (1 and 8).
    #[arg(long, default_value_t = 100_000)]
    pub knn_queries: usize,
    /// Of which compared with a sort of every prop.
    #[arg(long, default_value_t = 100)]
    pub knn_check: usize,
    /// Instead: time the k-d tree against kiddo, the LBVH against binned SAH and obvhs,
    /// and the octree cull against brute force, in interleaved rounds, answers checked
    /// (needs a build with `--features peers`).
    #[arg(long)]
    pub peers: bool,
    /// Interleaved rounds with `--peers`.
    #[arg(long, default_value_t = 11)]
    pub rounds: usize,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct LodArgs {
    #[command(flatten)]
    pub terrain: TerrainArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Also compare SSE and ranges triangle counts at the same max pixel error.
    #[arg(long)]
    pub compare: bool,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct StreamBenchArgs {
    /// The terrain: a GeoTIFF, tiled or striped (`terrane generate --size N --out big.tif` writes
    /// one); its quadtree is cached beside it as `<file>.terrane-tree`.
    #[arg(long)]
    pub heightmap: PathBuf,
    /// Page cache budget, MiB.
    #[arg(long, default_value_t = 512)]
    pub budget_mib: u64,
    /// Flight speed, metres per second.
    #[arg(long, default_value_t = 300.0)]
    pub speed: f64,
    /// Flight height above the highest ground under the camera, metres.
    #[arg(long, default_value_t = 100.0)]
    pub altitude: f64,
    /// Frame rate the flight is paced at.
    #[arg(long, default_value_t = 60.0)]
    pub fps: f64,
    /// Loaded pages taken in per frame (the upload budget).
    #[arg(long, default_value_t = 16)]
    pub loads_per_frame: usize,
    /// Background loader threads.
    #[arg(long, default_value_t = 2)]
    pub loaders: usize,
    /// Cells per quadtree leaf (power of two, 2..=256).
    #[arg(long, default_value_t = 32)]
    pub leaf_size: u32,
    /// Seed of the flight's start and heading.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct MapArgs {
    /// What to draw: the terrain LOD selection, or a 2D broadphase on the sprites
    /// benchmark's boxes.
    #[arg(value_enum, default_value_t = MapWhat::Lod)]
    pub what: MapWhat,
    /// Sprites: boxes to draw.
    #[arg(long, default_value_t = 2000)]
    pub count: usize,
    /// Sprites: which broadphase.
    #[arg(long, value_enum, default_value_t = Backend::Hash)]
    pub backend: Backend,
    #[command(flatten)]
    pub terrain: TerrainArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    #[command(flatten)]
    pub cam: CameraArgs,
    /// Output PNG.
    #[arg(long, default_value = "lod.png", value_parser = png_path)]
    pub out: PathBuf,
    /// Longest image side, pixels.
    #[arg(long, default_value_t = 1024)]
    pub map_size: u32,
}

#[derive(Args, Clone)]
pub struct CameraArgs {
    /// Frame of the `bench lod` camera path to use.
    #[arg(long, default_value_t = 0)]
    pub frame: usize,
    /// Explicit camera position "x,y,z" (world metres) instead of the path.
    #[arg(long, allow_hyphen_values = true)]
    pub camera: Option<String>,
    /// With --camera: yaw in degrees (0 looks along -Z).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub yaw: f32,
    /// With --camera: pitch in degrees (negative looks down).
    #[arg(long, default_value_t = -20.0, allow_negative_numbers = true)]
    pub pitch: f32,
}

/// Default viewer arguments (parsed from nothing) for the no-subcommand case.
#[cfg(feature = "viewer")]
#[derive(Parser)]
pub struct ViewerCli {
    #[command(flatten)]
    pub args: ViewerArgs,
}

#[cfg(feature = "viewer")]
#[derive(Args)]
pub struct ViewerArgs {
    #[command(flatten)]
    pub terrain: TerrainArgs,
    #[command(flatten)]
    pub window: WindowArgs,
    /// Props (trees, rocks, bushes and a moving herd) on the terrain (on/off; the
    /// panel's Props section turns them on and off too).
    #[arg(long, default_value = "on", value_name = "on|off", action = clap::ArgAction::Set, hide_possible_values = true,
          value_parser = clap::builder::BoolishValueParser::new())]
    pub props: bool,
    /// Where Ctrl+S writes (default: back to --heightmap, in its format); the
    /// extension picks the format (.png, .tif, .r16, .f32).
    #[arg(long, value_parser = heightmap_out)]
    pub save_to: Option<PathBuf>,
    #[command(flatten)]
    pub scripted: ScriptArgs,
    #[command(flatten)]
    pub look: LookArgs,
    /// Undo memory budget, MiB.
    #[arg(long, default_value_t = 256.0)]
    pub undo_budget_mib: f64,
    #[command(flatten)]
    pub stream: StreamArgs,
}

/// What both viewers take about their window.
#[derive(Args)]
pub struct WindowArgs {
    /// Draw this many frames, write --screenshot and exit (for automation).
    #[arg(long)]
    pub frames: Option<u32>,
    /// Where the last frame (or F12) is written.
    #[arg(long, value_parser = png_path)]
    pub screenshot: Option<PathBuf>,
    /// Window width, pixels.
    #[arg(long, default_value_t = 1280)]
    pub width: u32,
    /// Window height, pixels.
    #[arg(long, default_value_t = 720)]
    pub height: u32,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Shade {
    Shaded,
    Lod,
}

#[cfg(feature = "gpu")]
#[derive(Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub terrain: TerrainArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    #[command(flatten)]
    pub cam: CameraArgs,
    /// Output PNG (the image is --width × --height).
    #[arg(long, default_value = "shot.png", value_parser = png_path)]
    pub out: PathBuf,
    /// Colouring: height/slope shading or LOD level colours.
    #[arg(long, value_enum, default_value_t = Shade::Shaded)]
    pub shade: Shade,
    /// Draw triangle edges over the terrain.
    #[arg(long)]
    pub wireframe: bool,
    /// Turn CDLOD morphing off.
    #[arg(long)]
    pub no_morph: bool,
    /// Draw the selected nodes' boxes.
    #[arg(long)]
    pub boxes: bool,
    /// Draw props (trees, rocks, bushes scattered by the default rules, seeded by
    /// --seed) on the terrain (on/off).
    #[arg(long, default_value = "off", value_name = "on|off", action = clap::ArgAction::Set, hide_possible_values = true,
          value_parser = clap::builder::BoolishValueParser::new())]
    pub props: bool,
    #[command(flatten)]
    pub look: LookArgs,
    #[command(flatten)]
    pub stream: StreamArgs,
}

/// How the terrain looks (`render`, `view`).
#[cfg(feature = "gpu")]
#[derive(Args, Clone)]
pub struct LookArgs {
    /// The look: `game` (materials, sky, fog, shadows, water) or `debug` (plain
    /// height-and-slope shading on a flat sky, as before).
    #[arg(long, value_enum, default_value_t = LookMode::Game)]
    pub look: LookMode,
    /// The sun: azimuth (degrees clockwise from north, −Z) and elevation (degrees
    /// above the horizon), e.g. 225,35.
    #[arg(long, value_name = "AZ,EL", default_value = "225,35", value_parser = sun_arg)]
    pub sun: terrane::look::Sun,
    /// A water plane at this height, metres (the heightfield's heights), or `off`.
    /// Default: lakes up to 55% of the relief on a procedural terrain, none on a file.
    #[arg(long, value_name = "M|off", allow_negative_numbers = true, value_parser = water_arg)]
    pub water_level: Option<WaterLevel>,
    /// Replace a material layer's textures with PNGs: NAME=ALBEDO.png, optionally
    /// :HEIGHT.png and :NORMAL.png (DirectX-style; leave HEIGHT empty to give only a
    /// normal map: NAME=A.png::N.png). Layers: grass, dirt, rock, snow, sand;
    /// repeatable.
    #[arg(long, value_name = "NAME=PNG[:PNG[:PNG]]")]
    pub layer_texture: Vec<String>,
    /// A splat map: an RGBA PNG whose channels weight material layers 0–3 (a second
    /// --splat: layers 4–7), stretched over the terrain; it overrides the rules where
    /// its weights are not zero.
    #[arg(long, value_name = "PATH")]
    pub splat: Vec<PathBuf>,
    /// Fog with aerial perspective (on/off).
    #[arg(long, default_value = "on", value_name = "on|off", action = clap::ArgAction::Set, hide_possible_values = true,
          value_parser = clap::builder::BoolishValueParser::new())]
    pub fog: bool,
    /// Sun shadows and ambient occlusion (on/off).
    #[arg(long, default_value = "on", value_name = "on|off", action = clap::ArgAction::Set, hide_possible_values = true,
          value_parser = clap::builder::BoolishValueParser::new())]
    pub shadows: bool,
    /// Material layers (on/off; off: one plain colour, lit).
    #[arg(long, default_value = "on", value_name = "on|off", action = clap::ArgAction::Set, hide_possible_values = true,
          value_parser = clap::builder::BoolishValueParser::new())]
    pub materials: bool,
}

#[cfg(feature = "gpu")]
#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum LookMode {
    Game,
    Debug,
}

/// `--water-level`: a height or off.
#[cfg(feature = "gpu")]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WaterLevel {
    Off,
    At(f32),
}

#[cfg(feature = "gpu")]
fn water_arg(s: &str) -> Result<WaterLevel, String> {
    if matches!(
        s.trim().to_ascii_lowercase().as_str(),
        "off" | "none" | "no"
    ) {
        return Ok(WaterLevel::Off);
    }
    s.trim()
        .parse::<f32>()
        .ok()
        .filter(|v| v.is_finite())
        .map(WaterLevel::At)
        .ok_or_else(|| format!("{s:?}: give a height in metres (e.g. 120) or off"))
}

#[cfg(feature = "gpu")]
fn sun_arg(s: &str) -> Result<terrane::look::Sun, String> {
    terrane::look::Sun::parse(s).map_err(|e| e.to_string())
}

#[cfg(feature = "gpu")]
impl LookArgs {
    /// The look settings these flags ask for; `procedural` is the relief (lowest,
    /// highest m) of a procedural terrain, which gets a lake by default.
    pub fn settings(
        &self,
        procedural: Option<(f32, f32)>,
    ) -> Result<terrane::look::LookSettings, String> {
        use terrane::look::{LookSettings, Water};
        let level = match (self.water_level, procedural) {
            (Some(WaterLevel::At(m)), _) => Some(m),
            (None, Some((lo, hi))) => Some(lo + (hi - lo) * 0.55),
            _ => None,
        };
        let water = match level {
            Some(m) => Some(Water::at(m).map_err(|e| format!("--water-level: {e}"))?),
            None => None,
        };
        Ok(LookSettings {
            debug: self.look == LookMode::Debug,
            sun: self.sun,
            materials: self.materials,
            shadows: self.shadows,
            ao: self.shadows,
            fog: if self.fog {
                Some(Default::default())
            } else {
                None
            },
            water,
            ..LookSettings::default()
        })
    }

    /// The material layers: the defaults with the textures `--layer-texture` names.
    pub fn materials(&self) -> Result<terrane::look::Materials, String> {
        use terrane::look::{LayerSource, Materials};
        let mut m = Materials::default();
        for spec in &self.layer_texture {
            let (name, files) = spec.split_once('=').ok_or_else(|| {
                format!("--layer-texture {spec:?}: write NAME=ALBEDO.png[:HEIGHT.png[:NORMAL.png]]")
            })?;
            let mut parts = files.split(':');
            let albedo = parts.next().unwrap_or_default();
            let mut next = || parts.next().filter(|p| !p.is_empty()).map(PathBuf::from);
            let (height, normal) = (next(), next());
            let names: Vec<String> = m.layers.iter().map(|l| l.name.clone()).collect();
            let l = m
                .layers
                .iter_mut()
                .find(|l| l.name == name.trim())
                .ok_or_else(|| {
                    format!(
                        "--layer-texture: no layer {name:?} (layers: {})",
                        names.join(", ")
                    )
                })?;
            l.source = LayerSource::Png {
                albedo: PathBuf::from(albedo),
                height,
                normal,
            };
        }
        Ok(m)
    }

    /// Whether the materials or splat maps differ from the defaults.
    pub fn custom_materials(&self) -> bool {
        !self.layer_texture.is_empty() || !self.splat.is_empty()
    }

    /// The splat maps, if any were given.
    pub fn splat_map(&self) -> Result<Option<terrane::look::SplatMap>, String> {
        if self.splat.is_empty() {
            return Ok(None);
        }
        terrane::look::SplatMap::load(&self.splat)
            .map(Some)
            .map_err(|e| format!("--splat: {e}"))
    }
}

/// How a GeoTIFF is streamed (`render`, `view`).
#[cfg(feature = "gpu")]
#[derive(Args, Clone)]
pub struct StreamArgs {
    /// Stream the --heightmap (a GeoTIFF, e.g. from `terrane generate --out
    /// x.tif` or GDAL's COG driver) from disk instead of loading it; automatic past the
    /// in-memory limit (2^30 samples).
    #[arg(long)]
    pub stream: bool,
    /// Streaming: CPU page cache budget, MiB.
    #[arg(long, default_value_t = 512)]
    pub budget_mib: u64,
    /// Streaming: GPU page atlas, MiB (256² f32 pages are 256 KiB).
    #[arg(long, default_value_t = 256)]
    pub atlas_mib: u64,
}

#[derive(Args)]
pub struct GenerateArgs {
    #[command(flatten)]
    pub terrain: TerrainArgs,
    /// Output, format by extension: a 16-bit PNG, a tiled 32-bit float GeoTIFF with
    /// overviews (.tif, .tiff; procedural terrain is written tile by tile, never whole
    /// in memory), u16 RAW (.r16, .raw) or f32 RAW (.f32, .r32).
    #[arg(long, value_parser = heightmap_out)]
    pub out: PathBuf,
    #[command(flatten)]
    pub tiff: TiffOutArgs,
}

/// How a .tif output is tiled and compressed.
#[derive(Args, Clone, Copy)]
pub struct TiffOutArgs {
    /// GeoTIFF output: samples per tile side (a multiple of 16, 16 to 4096).
    #[arg(long, default_value_t = 256)]
    pub tile_size: u32,
    /// GeoTIFF output: tile compression.
    #[arg(long, value_enum, default_value_t = Compress::Deflate)]
    pub compress: Compress,
}

/// GeoTIFF tile compression.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Compress {
    /// Uncompressed tiles: fastest to write and read.
    None,
    /// Deflate with the floating-point predictor (GDAL's PREDICTOR=3).
    Deflate,
}

/// An output path for a command that writes PNG: refused unless it ends in `.png`.
pub fn png_path(s: &str) -> Result<PathBuf, String> {
    let p = PathBuf::from(s);
    match p.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("png") => Ok(p),
        _ => Err("this command writes a PNG image: give a path ending in .png".into()),
    }
}

/// An output heightmap path: its extension picks the format (png, tif/tiff, r16/raw,
/// f32/r32).
pub fn heightmap_out(s: &str) -> Result<PathBuf, String> {
    use terrane::heightfield::HeightFormat;
    let p = PathBuf::from(s);
    match HeightFormat::of_path(&p) {
        Ok(HeightFormat::Points) => {
            Err("point files are an import format; save as .png, .tif, .r16 or .f32".into())
        }
        Ok(_) => Ok(p),
        Err(_) => Err(
            "unknown heightmap extension: give .png (16-bit), .tif/.tiff (f32 GeoTIFF), \
             .r16/.raw (u16 RAW) or .f32/.r32 (f32 RAW)"
                .into(),
        ),
    }
}
