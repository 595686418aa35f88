//! GPU rendering (feature `gpu`, wgpu 30): the terrain renderer, the props renderer,
//! the 2D tile/sprite renderer, and a headless context
//! that renders offscreen and reads the image back (for `terrane render`, golden-image
//! tests and `bench render`).
//!
//! The renderer borrows a `Device` and `Queue` and records into a render pass it is
//! given: see [`TerrainRenderer`]. WGSL sources live in `shaders/`.

mod bench;
mod headless;
mod look;
mod offscreen;
mod pages;
mod pass;
mod props;
mod readback;
mod terrain;
mod tiles;

pub use bench::{run_render_bench, RenderBenchReport};
pub(crate) use headless::opaque;
pub use headless::{clear_rgba8, coverage, write_png, HeadlessRenderer, CLEAR_COLOR};
pub use look::{with_look, LOOK_WGSL, SKY_WGSL};
pub use offscreen::{
    GpuContext, OffscreenTarget, DEPTH_FORMAT, OFFSCREEN_FORMAT, OPTIONAL_FEATURES,
};
pub use pass::{color_depth_pass, globals_bind_group, texture_entry, uniform_entry};
pub use props::{PropFrameStats, PropRenderer, PROPS_WGSL};
pub use readback::Readback;
pub use terrain::{
    FrameStats, RenderSettings, ShadeMode, TerrainRenderer, DEFAULT_ATLAS_BYTES, IN_MEMORY_PAGE,
    LINES_WGSL, TERRAIN_WGSL,
};
pub use tiles::{Camera2, SceneFrame, TileFrameStats, TileRenderer, TILES_WGSL};

/// What can go wrong setting up or using the GPU.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No GPU adapter (not even a software one).
    #[error(
        "no GPU adapter found ({0}). Install a Vulkan driver; for software rendering on \
         Debian/Ubuntu: `apt-get install mesa-vulkan-drivers`. The headless tools \
         (`terrane bench`, `terrane map`) need no GPU."
    )]
    NoAdapter(String),
    /// The adapter refused to create a device.
    #[error("cannot create a GPU device: {0}")]
    Device(String),
    /// The height pages do not fit this device's page atlas (its texture side and
    /// array layers).
    #[error(
        "the terrain needs {pages} height pages, more than this device's page atlas \
         holds ({max}); stream it (`--heightmap FILE.tif`, a tiled GeoTIFF) or use a \
         smaller terrain"
    )]
    TooLarge {
        /// Pages asked for.
        pages: u64,
        /// Most pages the device holds.
        max: u64,
    },
    /// A bad parameter.
    #[error("renderer setup: {0}")]
    Setup(String),
    /// Reading the rendered image back failed.
    #[error("readback failed: {0}")]
    Readback(String),
    /// Writing a PNG failed.
    #[error("cannot write {path}: {message}")]
    Write {
        /// Target file.
        path: String,
        /// Why.
        message: String,
    },
}
