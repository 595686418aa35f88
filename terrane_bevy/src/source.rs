//! What a terrain is made from ([`TerrainSource`]), how it is drawn and streamed
//! ([`TerrainSettings`]), and the opened terrain ([`TerrainState`]).

use bevy::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex, MutexGuard};
use terrane::heightfield::{GenerateParams, HeightFormat, Heightfield, LoadOptions};
use terrane::look::{MaterialTextures, Materials, SplatMap, Water};
use terrane::picking::{PickerParams, TerrainPicker, DEFAULT_CHUNK_BUDGET};
use terrane::stream::{PageAtlas, TiffSourceOptions, TileKey};
use terrane::terrain::draw::{atlas_slots, AtlasLayout, PatchInstance};
use terrane::terrain::{EditHistory, LodSelection, LodSettings, QuadTree, StreamOptions, Terrain};

/// Where a terrain's heights come from. Spawn it on an entity (with a `Transform`
/// placing the terrain's local frame, and optionally [`TerrainSettings`]); the plugin
/// opens it in `PostUpdate` and adds [`TerrainState`] (or [`TerrainLoadError`]).
#[derive(Component, Clone, Debug)]
#[require(TerrainSettings, Transform, Visibility)]
pub enum TerrainSource {
    /// A generated terrain (Terrane's fractal noise), held in memory.
    Procedural(GenerateParams),
    /// A heightfield the game made or loaded, held in memory.
    Heightfield(Arc<Heightfield>),
    /// A heightmap file: a tiled GeoTIFF is streamed (pages loaded as the camera
    /// needs them, the file never read whole) unless `stream` is false; other formats
    /// (PNG, ASC, an untiled GeoTIFF) are loaded into memory.
    File {
        /// The file.
        path: PathBuf,
        /// Stream a tiled GeoTIFF (default true in [`TerrainSource::file`]).
        stream: bool,
    },
}

impl TerrainSource {
    /// A file, streamed when it is a tiled GeoTIFF.
    pub fn file(path: impl Into<PathBuf>) -> Self {
        Self::File {
            path: path.into(),
            stream: true,
        }
    }
}

/// How a terrain is selected, streamed, picked and shaded. Defaults: CDLOD ranges with
/// morphing, 32-cell leaves, a 128 MiB page atlas, Terrane's default page cache.
#[derive(Component, Clone, Debug)]
pub struct TerrainSettings {
    /// LOD selection (ranges or screen-space error, budgets). The frustum's far plane
    /// is the camera's (`PerspectiveProjection::far`, 1000 m by Bevy's default: raise
    /// it for a large terrain).
    pub lod: LodSettings,
    /// Streaming: leaf size, page cache budget, loads per frame.
    pub stream: StreamOptions,
    /// Reading GeoTIFFs (spacing, vertical units, NoData).
    pub tiff: TiffSourceOptions,
    /// Reading other heightmaps (height scale of PNGs, spacing).
    pub load: LoadOptions,
    /// GPU memory of the page atlas, bytes (no more pages than the source has; under 16
    /// pages is a [`TerrainLoadError`]).
    pub atlas_bytes: u64,
    /// Picker chunk cache budget, bytes.
    pub picker_bytes: u64,
    /// Undo history budget, bytes.
    pub history_bytes: usize,
    /// Surface roughness for Bevy's PBR (perceptual, 0..1).
    pub roughness: f32,
    /// Hang a wall from the terrain's outer border down to each border node's lowest
    /// height, so the terrain reads as a solid block from outside (Terrane's game look
    /// does; default on).
    pub apron: bool,
    /// Terrane's material layers, shaded by the same WGSL as Terrane's renderer
    /// (default: `Materials::default()`, grass, dirt, rock, snow and sand by height and
    /// slope). `None`: plain height-and-slope colours. Changing the rules only
    /// rewrites a uniform; changing a layer's source, the seed or the texture size
    /// regenerates the textures (tens of milliseconds per layer at 256²).
    pub materials: Option<Materials>,
    /// User splat maps: their weights replace the rules where painted (default none).
    pub splat: Option<Arc<SplatMap>>,
    /// A water plane at a height of the heightfield's (m), shaded as Terrane's water
    /// (absorption along the view ray's path through the water, Bevy's lights
    /// reflected; default none).
    pub water: Option<Water>,
    /// Draw the surface's albedo unlit: no light, shadows, fog or water (a debug view
    /// of the layers, as Terrane's `LookSettings::albedo`; default off).
    pub albedo_only: bool,
}

impl Default for TerrainSettings {
    fn default() -> Self {
        Self {
            lod: LodSettings::default(),
            stream: StreamOptions::default(),
            tiff: TiffSourceOptions::default(),
            load: LoadOptions::default(),
            atlas_bytes: 128 << 20,
            picker_bytes: DEFAULT_CHUNK_BUDGET,
            history_bytes: terrane::terrain::DEFAULT_HISTORY_BUDGET,
            roughness: 0.92,
            apron: true,
            materials: Some(Materials::default()),
            splat: None,
            water: None,
            albedo_only: false,
        }
    }
}

/// Marks the camera the terrain selects its LOD for. Without one, the active 3D camera
/// with the highest `order` is used.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct TerrainCamera;

/// Why a [`TerrainSource`] could not be opened (the file and the reason); the entity
/// draws nothing.
#[derive(Component, Clone, Debug)]
pub struct TerrainLoadError(pub String);

/// The opened terrain: Terrane's one [`Terrain`] (in memory or streamed), its picker,
/// its undo history, and the page atlas the GPU copy follows. Lock it with
/// [`TerrainState::lock`] (systems of the plugin hold it briefly).
#[derive(Component)]
pub struct TerrainState {
    inner: Arc<Mutex<TerrainCore>>,
    /// The file it came from, if any (saves go there by default).
    pub path: Option<PathBuf>,
    /// Warnings from opening it.
    pub warnings: Vec<String>,
}

/// What [`TerrainState`] holds.
pub struct TerrainCore {
    /// The terrain.
    pub terrain: Terrain,
    /// Its picker (follows edits).
    pub picker: TerrainPicker,
    /// Undo and redo.
    pub history: EditHistory,
    pub(crate) atlas: PageAtlas,
    pub(crate) layout: AtlasLayout,
    pub(crate) drawn: LodSelection,
    pub(crate) list: Vec<TileKey>,
    pub(crate) instances: Vec<PatchInstance>,
    /// Whether the GPU copy needs the whole table again.
    pub(crate) table_dirty: bool,
    /// Atlas slots (the atlas starts empty again after a resync).
    pub(crate) slots: u32,
    /// The frame number last handed to the render world (0: none since the atlas was
    /// last empty).
    pub(crate) sent: u64,
    /// Set by the render world when it missed a frame's uploads: the next frame starts
    /// from an empty atlas and uploads every page it draws again.
    pub(crate) resync: Arc<AtomicBool>,
    /// The material layers' textures, if made.
    pub(crate) materials: Option<MaterialSet>,
    /// Materials that could not be made (not tried again until they change).
    pub(crate) materials_failed: Option<Materials>,
}

/// Material textures made for a terrain, with what they were made from.
pub(crate) struct MaterialSet {
    /// Counts the sets made (process-wide), so the render world uploads each once.
    pub generation: u64,
    pub textures: Arc<MaterialTextures>,
    pub splat: Option<Arc<SplatMap>>,
}

impl TerrainCore {
    /// The textures and uniform of `settings`' materials, making the textures when
    /// there are none yet or the layers' sources, seed, size or splat maps changed.
    /// `Err`: the materials cannot be made (invalid rules, an unreadable layer image;
    /// an empty message when these materials already failed).
    pub(crate) fn material_frame(
        &mut self,
        settings: &TerrainSettings,
    ) -> Result<Option<(u64, Arc<MaterialTextures>, terrane::look::MaterialsUniform)>, String> {
        use std::sync::atomic::{AtomicU64, Ordering};
        static GENERATION: AtomicU64 = AtomicU64::new(1);
        let Some(m) = &settings.materials else {
            return Ok(None);
        };
        let same_splat = |s: &MaterialSet| match (&s.splat, &settings.splat) {
            (Some(a), Some(b)) => Arc::ptr_eq(a, b),
            (None, None) => true,
            _ => false,
        };
        if let Some(set) = self.materials.as_ref().filter(|s| same_splat(s)) {
            if let Ok(u) = set.textures.uniform(m) {
                return Ok(Some((set.generation, set.textures.clone(), u)));
            }
        }
        if self.materials_failed.as_ref() == Some(m) {
            return Err(String::new());
        }
        let info = self.terrain.cache().source().info();
        let extent = [
            (info.width.max(2) - 1) as f32 * info.spacing,
            (info.depth.max(2) - 1) as f32 * info.spacing,
        ];
        let made = MaterialTextures::build(m, settings.splat.as_deref(), extent)
            .and_then(|t| t.uniform(m).map(|u| (t, u)));
        let (textures, u) = match made {
            Ok(x) => x,
            Err(e) => {
                self.materials_failed = Some(m.clone());
                return Err(format!("materials: {e}"));
            }
        };
        self.materials_failed = None;
        let set = MaterialSet {
            generation: GENERATION.fetch_add(1, Ordering::Relaxed),
            textures: Arc::new(textures),
            splat: settings.splat.clone(),
        };
        let out = (set.generation, set.textures.clone(), u);
        self.materials = Some(set);
        Ok(Some(out))
    }
}

impl TerrainState {
    /// Lock the terrain (poisoning is ignored: the data stays consistent between
    /// Terrane calls).
    pub fn lock(&self) -> MutexGuard<'_, TerrainCore> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A state over `terrain` (atlas sized by `settings`).
    pub fn new(terrain: Terrain, settings: &TerrainSettings) -> Result<Self, String> {
        let info = terrain.cache().source().info().clone();
        let slots = atlas_slots(&info, settings.atlas_bytes)?;
        // WebGPU's guaranteed limits (8192² texels, 256 layers): every adapter has them.
        let layout = AtlasLayout::new((info.tile_width, info.tile_height), slots, 8192, 256)?;
        let picker =
            TerrainPicker::for_terrain(&terrain, PickerParams::default(), settings.picker_bytes)
                .map_err(|e| e.to_string())?;
        Ok(Self {
            inner: Arc::new(Mutex::new(TerrainCore {
                atlas: PageAtlas::new(&info, slots),
                layout,
                terrain,
                picker,
                history: EditHistory::new(settings.history_bytes),
                drawn: LodSelection::default(),
                list: Vec::new(),
                instances: Vec::new(),
                table_dirty: true,
                slots,
                sent: 0,
                resync: Arc::default(),
                materials: None,
                materials_failed: None,
            })),
            path: None,
            warnings: Vec::new(),
        })
    }
}

/// Open `src` (on the calling thread).
pub fn open_source(
    src: &TerrainSource,
    s: &TerrainSettings,
) -> Result<(Terrain, Vec<String>), String> {
    let resident = |hf: Heightfield| -> Result<Terrain, String> {
        let tree = QuadTree::build(&hf, s.stream.leaf_size).map_err(|e| e.to_string())?;
        Terrain::resident(hf, tree, &s.stream).map_err(|e| e.to_string())
    };
    match src {
        TerrainSource::Procedural(p) => {
            let hf = Heightfield::generate(p).map_err(|e| format!("generating a terrain: {e}"))?;
            Ok((resident(hf)?, Vec::new()))
        }
        TerrainSource::Heightfield(hf) => Ok((resident((**hf).clone())?, Vec::new())),
        TerrainSource::File { path, stream } => {
            let geotiff = HeightFormat::of_path(path).ok() == Some(HeightFormat::GeoTiff);
            if geotiff && *stream {
                let (t, rep) = Terrain::open(path, &s.tiff, &s.stream)
                    .map_err(|e| format!("{}: {e}", path.display()))?;
                let mut w = rep.warnings;
                w.extend(rep.tree.warnings);
                return Ok((t, w));
            }
            let (hf, _) =
                Heightfield::load(path, &s.load).map_err(|e| format!("{}: {e}", path.display()))?;
            Ok((resident(hf)?, Vec::new()))
        }
    }
}

/// Open every new [`TerrainSource`] (also when it changes): [`TerrainState`] on
/// success, [`TerrainLoadError`] (logged) on failure.
pub(crate) fn load_sources(
    mut commands: Commands,
    new: Query<(Entity, &TerrainSource, &TerrainSettings), Changed<TerrainSource>>,
) {
    for (e, src, settings) in &new {
        let opened = open_source(src, settings)
            .and_then(|(t, w)| TerrainState::new(t, settings).map(|s| (s, w)));
        match opened {
            Ok((mut state, warnings)) => {
                for w in &warnings {
                    warn!("terrain {e}: {w}");
                }
                if let TerrainSource::File { path, .. } = src {
                    state.path = Some(path.clone());
                }
                state.warnings = warnings;
                commands
                    .entity(e)
                    .remove::<TerrainLoadError>()
                    .insert(state);
            }
            Err(msg) => {
                error!("terrain {e}: {msg}");
                commands
                    .entity(e)
                    .remove::<TerrainState>()
                    .insert(TerrainLoadError(msg));
            }
        }
    }
}
