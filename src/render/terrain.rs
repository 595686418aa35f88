//! The terrain pass: a quarter-patch grid mesh instanced once per drawn quadrant of
//! every selected node, heights read from height pages, CDLOD morphing in the shader; a
//! wireframe overlay from a line index buffer; skirts; debug lines.
//!
//! One concern, one struct: the pipelines, the constructors (in-memory and streamed)
//! and the per-frame `prepare`/`render` share `TerrainRenderer`'s state. What needs no
//! GPU (the mesh, instances, atlas layout, page placement, the vertex shader) is the
//! core's `terrain::draw`, shared with the Bevy plugin; the page atlas's GPU side
//! (texture, table, uploads) is in `pages.rs`, and the light pages' computation and
//! relighting in `terrain/light.rs`.

mod light;

use super::look::{with_look, LookUniform, MaterialGpu, SkyPass};
use super::pages::GpuPages;
use super::pass::{texture_entry, uniform_entry};
use super::RenderError;
use crate::camera::Camera;
use crate::debug::DebugLine;
use crate::heightfield::{Heightfield, SampleRect};
use crate::look::{
    LightParams, LightPlan, LightTexel, LookSettings, Materials, SplatMap, MATERIALS_WGSL,
};
use crate::stream::{Placed, SourceInfo, TileKey};
use crate::terrain::draw::{
    atlas_slots, drawn_instances, patch_instances, place_pages, DrawGlobals as Globals,
    PatchInstance as Instance, PatchMesh, PatchParams, TERRAIN_VERTEX_WGSL,
};
use crate::terrain::{LodSelection, SelectedNode, Terrain};
use bytemuck::{Pod, Zeroable};
use glam::{DVec3, Vec3};
use std::time::Instant;
use wgpu::util::DeviceExt;

/// WGSL of the terrain pass (`shaders/terrain.wgsl`; built after
/// [`LOOK_WGSL`](super::LOOK_WGSL), see [`with_look`]).
pub const TERRAIN_WGSL: &str = include_str!("../../shaders/terrain.wgsl");
/// WGSL of the debug-line pass (`shaders/lines.wgsl`).
pub const LINES_WGSL: &str = include_str!("../../shaders/lines.wgsl");

/// How the terrain is coloured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ShadeMode {
    /// Height and slope colouring with simple lighting (default).
    #[default]
    Shaded,
    /// Each node in its LOD level's colour (the top-down map's palette), lit.
    LodColors,
}

/// Per-frame drawing options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderSettings {
    /// Colouring (default shaded).
    pub mode: ShadeMode,
    /// Draw the triangle edges over the terrain (default off).
    pub wireframe: bool,
    /// CDLOD morphing on (default) or off (to see the level transitions).
    pub morph: bool,
    /// Unit vector towards the light of the debug look, terrain-local (default from
    /// the upper south-west). The game look is lit by `look.sun`.
    pub light_dir: Vec3,
    /// Materials, sky, fog, shadows, water, or the debug look (default: the game
    /// look). The sun of the shadows is the one the renderer was lit for
    /// ([`TerrainRenderer::relight`]; a streamed terrain relights itself).
    pub look: LookSettings,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            mode: ShadeMode::Shaded,
            wireframe: false,
            morph: true,
            light_dir: Vec3::new(-0.4, 0.8, 0.45).normalize(),
            look: LookSettings::default(),
        }
    }
}

impl RenderSettings {
    /// The debug look: today's plain height-and-slope shading on the flat sky colour
    /// (no materials, fog, shadows or water); the rest as the default.
    pub fn debug() -> Self {
        Self {
            look: LookSettings::debug(),
            ..Self::default()
        }
    }
}

/// What a frame's `prepare` produced, for the budget panel and `bench render`.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct FrameStats {
    /// Instances drawn (one per drawn node quadrant).
    pub instances: u32,
    /// Draw calls the terrain takes (1, or 2 with the wireframe overlay); debug lines
    /// add one more.
    pub draw_calls: u32,
    /// Triangles submitted (instances × quarter-patch triangles).
    pub triangles: u64,
    /// Bytes written to GPU buffers this frame.
    pub upload_bytes: u64,
    /// CPU time of `prepare` (instance building and uploads), microseconds.
    pub prepare_us: f64,
    /// Height pages the drawn nodes read this frame (streamed terrain; 0 in memory).
    pub pages: u32,
    /// Pages written to the GPU atlas this frame (streamed terrain).
    pub page_uploads: u32,
    /// Pages a drawn node needed that had no atlas slot or no data (a streamed
    /// terrain whose frame needs more pages than the atlas has slots); their nodes are
    /// not drawn. 0 when the atlas is large enough.
    pub pages_missing: u32,
    /// Nodes not drawn because of `pages_missing`.
    pub nodes_skipped: u32,
    /// Light pages (sun shadows, ambient occlusion) computed this frame.
    pub light_pages: u32,
    /// CPU time computing them, microseconds (part of `prepare_us`).
    pub light_us: f64,
    /// Pages lit with part of their window missing (a streamed terrain's neighbours
    /// not yet loaded), waiting to be lit again exactly; they are asked for.
    pub light_partial: u32,
    /// Whether the frame's `look.sun` (or `look.light`) differs from what the light
    /// pages were computed for (an in-memory terrain's renderer waits for
    /// [`TerrainRenderer::relight`]; the frame is shaded with the lit sun).
    pub sun_pending: bool,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct LineVertex {
    pos: [f32; 3],
    color: [f32; 4],
}

/// Tile side of the height pages of an in-memory terrain, samples.
pub const IN_MEMORY_PAGE: u32 = 256;

/// GPU memory for the page atlas of a streamed terrain by default, bytes (256 MiB:
/// 1024 pages of 256² f32).
pub const DEFAULT_ATLAS_BYTES: u64 = 256 << 20;

/// The terrain renderer. It borrows a `Device` and `Queue` and draws into a render pass
/// it is given (colour + depth of the formats passed to the constructor), so a window,
/// an offscreen target, the tests and an embedding game share one code path.
///
/// Heights live in pages: an atlas of fixed-size slots (an `R32Float` texture array)
/// and a table `(level, tile) → slot` the vertex shader reads per fetch. A node of tree
/// level `k` reads source level `min(k, coarsest)`; its normals come from that level
/// and morph into the next coarser level's with the geometry. An in-memory terrain
/// ([`TerrainRenderer::new`]) is the fully resident case: every page of its decimated
/// levels in a slot for good. A streamed terrain
/// ([`TerrainRenderer::new_streamed`]) places each frame's pages in an LRU atlas and
/// uploads those not yet there from its page cache.
///
/// Lifecycle: a constructor once; [`update_heights`](Self::update_heights) after an
/// edit of an in-memory terrain (uploads only the changed rectangle of every level);
/// each frame [`prepare`](Self::prepare) (or [`prepare_streamed`](Self::prepare_streamed))
/// with the camera and the selection, then [`render`](Self::render) into a pass.
pub struct TerrainRenderer {
    terrain_fill: wgpu::RenderPipeline,
    terrain_wire: wgpu::RenderPipeline,
    terrain_wire_fade: wgpu::RenderPipeline,
    lines_pipeline: wgpu::RenderPipeline,
    globals: wgpu::Buffer,
    look_buffer: wgpu::Buffer,
    terrain_layout: wgpu::BindGroupLayout,
    terrain_bind: wgpu::BindGroup,
    materials: MaterialGpu,
    sky: SkyPass,
    light: LightPlan,
    light_frame: (u32, f64),
    /// Pages whose light was computed with some window pages missing (filled from
    /// coarser levels), with those pages: lit again once they are resident.
    light_partial: std::collections::HashMap<TileKey, Vec<TileKey>>,
    lines_bind: wgpu::BindGroup,
    pages: GpuPages,
    streamed: bool,
    page_list: Vec<TileKey>,
    grid_vertices: wgpu::Buffer,
    tri_indices: wgpu::Buffer,
    line_indices: wgpu::Buffer,
    tri_count: u32,
    skirt_count: u32,
    /// Whether some instance of this frame has a skirt.
    skirts: bool,
    line_index_count: u32,
    instances: wgpu::Buffer,
    instance_capacity: usize,
    instance_data: Vec<Instance>,
    line_buffer: wgpu::Buffer,
    line_capacity: usize,
    line_data: Vec<LineVertex>,
    dims: [u32; 2],
    spacing: f32,
    origin: DVec3,
    leaf_size: u32,
    height_range: (f32, f32),
    settings: RenderSettings,
    frame: FrameStats,
}

/// Page-related counts of a frame, for [`FrameStats`].
#[derive(Clone, Copy, Default)]
struct PageFrame {
    pages: u32,
    uploads: u32,
    missing: u32,
    skipped: u32,
    bytes: u64,
}

impl TerrainRenderer {
    /// Set up for the in-memory heightfield `hf` drawn with `leaf_size`-cell nodes
    /// (the terrain's quadtree leaf size), into targets of `color_format` and
    /// `depth_format`: every page of `hf`'s decimated levels is uploaded once.
    ///
    /// Errors: pages that do not fit the device's texture array, a leaf size that is
    /// not a power of two ≥ 2.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        color_format: wgpu::TextureFormat,
        depth_format: wgpu::TextureFormat,
        hf: &Heightfield,
        leaf_size: u32,
    ) -> Result<Self, RenderError> {
        Self::in_memory(
            device,
            queue,
            (color_format, depth_format),
            hf,
            leaf_size,
            None,
        )
    }

    /// [`TerrainRenderer::new`] with atlas layers of at most `side_cap` texels a side.
    fn in_memory(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        (color_format, depth_format): (wgpu::TextureFormat, wgpu::TextureFormat),
        hf: &Heightfield,
        leaf_size: u32,
        side_cap: Option<u32>,
    ) -> Result<Self, RenderError> {
        let info = SourceInfo::new(
            hf.width(),
            hf.depth(),
            IN_MEMORY_PAGE,
            hf.spacing(),
            hf.origin(),
        )
        .map_err(|e| RenderError::Setup(e.to_string()))?;
        let slots: u32 = info.levels.iter().map(|l| l.tiles_x * l.tiles_z).sum();
        let mut r = Self::with_pages(
            device,
            queue,
            color_format,
            depth_format,
            &info,
            leaf_size,
            slots,
            hf.height_range(),
            side_cap,
        )?;
        r.pages.atlas.begin_frame();
        for key in info.all_keys() {
            let placed = r.pages.atlas.place(key);
            debug_assert!(matches!(placed, Placed::Upload(_)), "{placed:?}");
        }
        r.pages.flush_table(queue);
        r.pages
            .write_decimated(queue, hf, (0, 0, hf.width() - 1, hf.depth() - 1))?;
        let keys: Vec<TileKey> = info.all_keys().collect();
        r.light_in_memory(queue, hf, &keys)?;
        Ok(r)
    }

    /// Set up for the streamed terrain `t` with a page atlas of at most `atlas_bytes`
    /// of GPU memory (e.g. [`DEFAULT_ATLAS_BYTES`]; no more slots than the source has
    /// pages). Each frame's pages must fit the atlas, or the nodes that read the pages
    /// left out are not drawn ([`FrameStats::pages_missing`]).
    ///
    /// Errors: an atlas of under 16 pages (or fewer than the source has), one that
    /// does not fit the device's texture array, a source with more than 32 levels.
    pub fn new_streamed(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        color_format: wgpu::TextureFormat,
        depth_format: wgpu::TextureFormat,
        t: &Terrain,
        atlas_bytes: u64,
    ) -> Result<Self, RenderError> {
        let info = t.cache().source().info().clone();
        let slots = atlas_slots(&info, atlas_bytes).map_err(RenderError::Setup)?;
        let [lo, hi] = t.tree().min_max(t.tree().root());
        let mut r = Self::with_pages(
            device,
            queue,
            color_format,
            depth_format,
            &info,
            t.tree().leaf_size(),
            slots,
            (lo, hi),
            None,
        )?;
        r.streamed = true;
        Ok(r)
    }

    /// Pipelines, mesh and an empty page atlas of `slots` pages for `info`.
    #[allow(clippy::too_many_arguments)]
    fn with_pages(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        color_format: wgpu::TextureFormat,
        depth_format: wgpu::TextureFormat,
        info: &SourceInfo,
        leaf_size: u32,
        slots: u32,
        height_range: (f32, f32),
        side_cap: Option<u32>,
    ) -> Result<Self, RenderError> {
        if !(leaf_size >= 2 && leaf_size.is_power_of_two()) {
            return Err(RenderError::Setup(format!(
                "leaf size {leaf_size} must be a power of two >= 2"
            )));
        }
        let pages = GpuPages::new(device, info, slots, side_cap)?;
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("terrane globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let vf = wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT;
        let fr = wgpu::ShaderStages::FRAGMENT;
        let filterable = |binding: u32| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: fr,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Float { filterable: true },
                view_dimension: wgpu::TextureViewDimension::D2Array,
                multisampled: false,
            },
            count: None,
        };
        let sampler = |binding: u32| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: fr,
            ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
            count: None,
        };
        let terrain_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("terrane terrain"),
            entries: &[
                uniform_entry(0, vf),
                texture_entry(
                    1,
                    wgpu::ShaderStages::VERTEX,
                    wgpu::TextureViewDimension::D2Array,
                ),
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::VERTEX,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage { read_only: true },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                uniform_entry(3, wgpu::ShaderStages::VERTEX),
                texture_entry(
                    4,
                    wgpu::ShaderStages::VERTEX,
                    wgpu::TextureViewDimension::D2Array,
                ),
                uniform_entry(5, vf),
                uniform_entry(6, fr),
                filterable(7),
                filterable(8),
                sampler(9),
                filterable(10),
                sampler(11),
            ],
        });
        let lines_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("terrane lines"),
            entries: &[uniform_entry(0, wgpu::ShaderStages::VERTEX)],
        });
        let look_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("terrane look"),
            size: std::mem::size_of::<LookUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let extent = [
            (info.width.max(2) - 1) as f32 * info.spacing,
            (info.depth.max(2) - 1) as f32 * info.spacing,
        ];
        let materials = MaterialGpu::new(device, queue, &Materials::default(), None, extent)?;
        let terrain_bind = terrain_bind_group(
            device,
            &terrain_layout,
            &globals,
            &pages,
            &look_buffer,
            &materials,
        );
        let lines_bind =
            super::pass::globals_bind_group(device, "terrane lines", &lines_layout, &globals, None);
        let terrain_shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("terrain.wgsl"),
            source: wgpu::ShaderSource::Wgsl(
                with_look(&format!(
                    "{TERRAIN_WGSL}\n{MATERIALS_WGSL}\n{TERRAIN_VERTEX_WGSL}"
                ))
                .into(),
            ),
        });
        let lines_shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("lines.wgsl"),
            source: wgpu::ShaderSource::Wgsl(LINES_WGSL.into()),
        });
        let terrain_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("terrane terrain"),
            bind_group_layouts: &[Some(&terrain_layout)],
            immediate_size: 0,
        });
        let lines_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("terrane lines"),
            bind_group_layouts: &[Some(&lines_layout)],
            immediate_size: 0,
        });
        let grid_layout = wgpu::VertexBufferLayout {
            array_stride: 8,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Uint32x2],
        };
        let instance_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Instance>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &wgpu::vertex_attr_array![1 => Uint32x2, 2 => Uint32x2, 3 => Float32x2, 4 => Uint32, 5 => Float32],
        };
        let depth = |write: bool, bias: wgpu::DepthBiasState| wgpu::DepthStencilState {
            format: depth_format,
            depth_write_enabled: Some(write),
            depth_compare: Some(wgpu::CompareFunction::LessEqual),
            stencil: wgpu::StencilState::default(),
            bias,
        };
        let terrain_pipeline = |topology, vs: &str, fs: &str, depth_state, blend| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(fs),
                layout: Some(&terrain_pl),
                vertex: wgpu::VertexState {
                    module: &terrain_shader,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers: &[Some(grid_layout.clone()), Some(instance_layout.clone())],
                },
                primitive: wgpu::PrimitiveState {
                    topology,
                    cull_mode: None,
                    ..Default::default()
                },
                depth_stencil: Some(depth_state),
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &terrain_shader,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: color_format,
                        blend,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let terrain_fill = terrain_pipeline(
            wgpu::PrimitiveTopology::TriangleList,
            "vs_main",
            "fs_main",
            depth(true, wgpu::DepthBiasState::default()),
            None,
        );
        // `vs_wire` pulls lines towards the camera a little so they win over the fill.
        let terrain_wire = terrain_pipeline(
            wgpu::PrimitiveTopology::LineList,
            "vs_wire",
            "fs_wire",
            depth(false, wgpu::DepthBiasState::default()),
            None,
        );
        // The game look's wireframe: faded lines blended over the terrain (the
        // terrain's alpha of 1 stays 1).
        let terrain_wire_fade = terrain_pipeline(
            wgpu::PrimitiveTopology::LineList,
            "vs_wire",
            "fs_wire",
            depth(false, wgpu::DepthBiasState::default()),
            Some(wgpu::BlendState::ALPHA_BLENDING),
        );
        let sky = SkyPass::new(device, color_format, depth_format, &look_buffer);
        let light = LightPlan::new(
            info,
            height_range,
            LookSettings::default().sun,
            LightParams::default(),
        );
        let lines_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("terrane lines"),
            layout: Some(&lines_pl),
            vertex: wgpu::VertexState {
                module: &lines_shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<LineVertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x4],
                })],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::LineList,
                ..Default::default()
            },
            depth_stencil: Some(depth(false, wgpu::DepthBiasState::default())),
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &lines_shader,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(color_format.into())],
            }),
            multiview_mask: None,
            cache: None,
        });
        let PatchMesh {
            vertices: verts,
            triangles: mut tris,
            lines,
            skirt,
        } = PatchMesh::quarter(leaf_size / 2);
        let tri_count = tris.len() as u32;
        let skirt_count = skirt.len() as u32;
        tris.extend_from_slice(&skirt);
        let grid_vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("terrane patch vertices"),
            contents: bytemuck::cast_slice(&verts),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let tri_indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("terrane patch triangles"),
            contents: bytemuck::cast_slice(&tris),
            usage: wgpu::BufferUsages::INDEX,
        });
        let line_indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("terrane patch lines"),
            contents: bytemuck::cast_slice(&lines),
            usage: wgpu::BufferUsages::INDEX,
        });
        let make_instances = |n: usize| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("terrane instances"),
                size: (n * std::mem::size_of::<Instance>()) as u64,
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let line_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("terrane debug lines"),
            size: (64 * std::mem::size_of::<LineVertex>()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Ok(Self {
            terrain_fill,
            terrain_wire,
            terrain_wire_fade,
            lines_pipeline,
            globals,
            look_buffer,
            terrain_layout,
            terrain_bind,
            materials,
            sky,
            light,
            light_frame: (0, 0.0),
            light_partial: Default::default(),
            lines_bind,
            pages,
            streamed: false,
            page_list: Vec::new(),
            grid_vertices,
            tri_indices,
            line_indices,
            tri_count,
            skirt_count,
            skirts: false,
            line_index_count: lines.len() as u32,
            instances: make_instances(1024),
            instance_capacity: 1024,
            instance_data: Vec::new(),
            line_buffer,
            line_capacity: 64,
            line_data: Vec::new(),
            dims: [info.width, info.depth],
            spacing: info.spacing,
            origin: info.origin,
            leaf_size,
            height_range,
            settings: RenderSettings::default(),
            frame: FrameStats::default(),
        })
    }

    /// Upload the samples of `rect` (e.g. what a brush changed) from `hf`, which must
    /// have the size the renderer was made for (an in-memory terrain's renderer). Only
    /// that rectangle is written, on every level (level `k` holds the samples at
    /// multiples of `2ᵏ`). Returns the bytes written.
    pub fn update_heights(
        &mut self,
        queue: &wgpu::Queue,
        hf: &Heightfield,
        rect: SampleRect,
    ) -> Result<u64, RenderError> {
        if self.streamed {
            return Err(RenderError::Setup(
                "update_heights is for an in-memory terrain's renderer; a streamed \
                 terrain's pages come from its page cache"
                    .into(),
            ));
        }
        if [hf.width(), hf.depth()] != self.dims {
            return Err(RenderError::Setup(format!(
                "heightfield is {}x{}, the renderer was made for {}x{}",
                hf.width(),
                hf.depth(),
                self.dims[0],
                self.dims[1]
            )));
        }
        let x1 = rect.x1.min(self.dims[0] - 1);
        let z1 = rect.z1.min(self.dims[1] - 1);
        if rect.x0 > x1 || rect.z0 > z1 {
            return Ok(0);
        }
        let bytes = self
            .pages
            .write_decimated(queue, hf, (rect.x0, rect.z0, x1, z1))?;
        self.height_range = hf.height_range();
        // The light of every page that reads the changed samples (its own and those
        // downwind of the sun within the shadow reach).
        let keys = self.light.pages_reading(SampleRect {
            x0: rect.x0,
            z0: rect.z0,
            x1,
            z1,
        });
        self.light_in_memory(queue, hf, &keys)?;
        Ok(bytes)
    }

    /// The sun the light pages were computed for.
    pub fn lit_sun(&self) -> crate::look::Sun {
        self.light.sun()
    }

    /// The parameters the light pages were computed with.
    pub fn lit_params(&self) -> LightParams {
        self.light.params()
    }

    /// Use `materials`' rules (bands, weights, blend depth, noise, detail distances,
    /// triplanar slope) from the next frame on without making the textures again: its
    /// layers must have the same sources, seed and texture size as the set the
    /// textures were made from (else [`set_materials`](Self::set_materials)).
    pub fn set_rules(
        &mut self,
        queue: &wgpu::Queue,
        materials: &Materials,
    ) -> Result<(), RenderError> {
        self.materials.update_rules(queue, materials)
    }

    /// Use `materials` (and the user's `splat` maps, if any) from the next frame on:
    /// their textures are generated (or loaded) and uploaded here.
    pub fn set_materials(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        materials: &Materials,
        splat: Option<&SplatMap>,
    ) -> Result<(), RenderError> {
        let extent = [
            (self.dims[0].max(2) - 1) as f32 * self.spacing,
            (self.dims[1].max(2) - 1) as f32 * self.spacing,
        ];
        self.materials = MaterialGpu::new(device, queue, materials, splat, extent)?;
        self.terrain_bind = terrain_bind_group(
            device,
            &self.terrain_layout,
            &self.globals,
            &self.pages,
            &self.look_buffer,
            &self.materials,
        );
        Ok(())
    }

    /// GPU memory of the textures, bytes: `(height and light pages, material layers
    /// and splat maps)`.
    pub fn texture_bytes(&self) -> (u64, u64) {
        (self.pages.bytes(), self.materials.bytes)
    }

    /// The fog's base height (m): the terrain's lowest height (the props pass takes
    /// it through [`PropRenderer::set_fog_base`](super::PropRenderer::set_fog_base)).
    pub fn fog_base(&self) -> f32 {
        self.height_range.0
    }

    /// Milliseconds the material textures took to make and upload.
    pub fn materials_build_ms(&self) -> f64 {
        self.materials.build_ms
    }

    /// Build this frame's instances (one per drawn quadrant of every selected node),
    /// upload them, the globals and `lines`, and return the frame's stats. `camera` is
    /// the one the selection was made for (or any other, e.g. a detached debug camera).
    /// For an in-memory terrain's renderer; a streamed one uses
    /// [`prepare_streamed`](Self::prepare_streamed) (here it would draw with whatever
    /// pages its atlas holds).
    pub fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        camera: &Camera,
        selection: &LodSelection,
        settings: &RenderSettings,
        lines: &[DebugLine],
    ) -> FrameStats {
        let t0 = Instant::now();
        self.settings = *settings;
        self.light_frame = (0, 0.0);
        self.build_instances(selection.nodes.iter(), false);
        self.finish(
            device,
            queue,
            camera,
            settings,
            lines,
            PageFrame::default(),
            t0,
        )
    }

    /// [`prepare`](Self::prepare) for a streamed terrain: `drawn` is what
    /// [`Terrain::frame`] wrote (every node's pages resident in `t`'s cache).
    /// Places the pages the nodes read in the atlas (the least recently used slots not
    /// used this frame give way), uploads those not yet there (or edited since, see
    /// [`Terrain::take_changed_pages`]) from `t`'s cache and the changed part
    /// of the page table, then builds and uploads the instances.
    #[allow(clippy::too_many_arguments)]
    pub fn prepare_streamed(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        camera: &Camera,
        t: &mut Terrain,
        drawn: &LodSelection,
        settings: &RenderSettings,
        lines: &[DebugLine],
    ) -> FrameStats {
        let t0 = Instant::now();
        self.settings = *settings;
        self.light_frame = (0, 0.0);
        let mut pf = PageFrame::default();
        // Edited pages: uploaded again when next drawn; the colours follow the height
        // range.
        let changed = t.take_changed_pages();
        for &k in &changed {
            self.pages.atlas.remove(k);
        }
        let [lo, hi] = t.tree().min_max(t.tree().root());
        self.height_range = (lo, hi);
        // Edited pages relight the pages downwind of them too.
        if !changed.is_empty() {
            let (tw, th) = self.pages.tile;
            for k in &changed {
                let step = 1u32 << k.level;
                let rect = SampleRect {
                    x0: k.tx * tw * step,
                    z0: k.tz * th * step,
                    x1: ((k.tx + 1) * tw * step).min(self.dims[0]) - 1,
                    z1: ((k.tz + 1) * th * step).min(self.dims[1]) - 1,
                };
                for r in self.light.pages_reading(rect) {
                    self.pages.atlas.remove(r);
                }
            }
        }
        // A new sun (or light parameters) lights every page again as it is uploaded.
        if settings.look.sun != self.light.sun() || settings.look.light != self.light.params() {
            let info = self.light_info();
            self.light_partial.clear();
            self.light = LightPlan::new(&info, (lo, hi), settings.look.sun, settings.look.light);
            for k in info.all_keys() {
                self.pages.atlas.remove(k);
            }
        }
        let mut light: Vec<LightTexel> = Vec::new();
        self.relight_partial(queue, t, &mut light, &mut pf);
        let mut list = std::mem::take(&mut self.page_list);
        // Fallback nodes meet finer neighbours with T-junctions: every node of such a
        // frame hangs a skirt.
        let fallback = t.fallback_error() > 0.0;
        let mut uploads: Vec<(u32, TileKey, std::sync::Arc<[f32]>)> = Vec::new();
        let placed = place_pages(
            &mut self.pages.atlas,
            t,
            drawn,
            &mut list,
            |slot, key, data, _| uploads.push((slot, key, data.clone())),
        );
        let (tw, th) = self.pages.tile;
        for (slot, key, data) in uploads {
            pf.bytes += self.pages.write(queue, slot, (0, 0), (tw, th), &data);
            // Its light, from the pages the cache holds around it.
            let tl = Instant::now();
            let cache = t.cache_mut();
            let mut read = |k: TileKey| {
                if k == key {
                    Some(data.clone())
                } else {
                    cache.get(k)
                }
            };
            if let Some(missing) = self.light.compute(key, &mut read, &mut light) {
                pf.bytes += self.pages.write_light(queue, slot, &light);
                self.light_frame.0 += 1;
                if missing.is_empty() {
                    self.light_partial.remove(&key);
                } else {
                    for &m in &missing {
                        cache.request(m);
                    }
                    self.light_partial.insert(key, missing);
                }
            }
            self.light_frame.1 += tl.elapsed().as_secs_f64() * 1e6;
        }
        pf.pages = placed.pages;
        pf.uploads = placed.uploads;
        pf.missing = placed.missing;
        pf.bytes += self.pages.flush_table(queue);
        let p = self.patch_params();
        let (skirts, skipped) = drawn_instances(
            t,
            &self.pages.atlas,
            &drawn.nodes,
            &placed,
            &p,
            fallback,
            &mut self.instance_data,
        );
        self.skirts = skirts;
        pf.skipped = skipped;
        self.page_list = list;
        self.finish(device, queue, camera, settings, lines, pf, t0)
    }

    /// This frame's instances from the drawn nodes ([`patch_instances`]; the apron
    /// in the game look).
    fn build_instances<'a>(
        &mut self,
        nodes: impl Iterator<Item = &'a SelectedNode>,
        skirt_all: bool,
    ) {
        let p = self.patch_params();
        self.skirts = patch_instances(nodes, &p, skirt_all, &mut self.instance_data);
    }

    /// What [`patch_instances`] needs (the apron in the game look).
    fn patch_params(&self) -> PatchParams {
        PatchParams {
            leaf_size: self.leaf_size,
            dims: self.dims,
            spacing: self.spacing,
            height_range: self.height_range,
            apron: !self.settings.look.debug,
        }
    }

    /// Upload the instances, lines and globals; the frame's stats.
    #[allow(clippy::too_many_arguments)]
    fn finish(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        camera: &Camera,
        settings: &RenderSettings,
        lines: &[DebugLine],
        pf: PageFrame,
        t0: Instant,
    ) -> FrameStats {
        self.settings = *settings;
        let mut upload = pf.bytes;
        if self.instance_data.len() > self.instance_capacity {
            self.instance_capacity = self.instance_data.len().next_power_of_two();
            self.instances = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("terrane instances"),
                size: (self.instance_capacity * std::mem::size_of::<Instance>()) as u64,
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
        }
        if !self.instance_data.is_empty() {
            let bytes: &[u8] = bytemuck::cast_slice(&self.instance_data);
            queue.write_buffer(&self.instances, 0, bytes);
            upload += bytes.len() as u64;
        }
        self.line_data.clear();
        for l in lines {
            self.line_data.push(LineVertex {
                pos: l.a.to_array(),
                color: l.color,
            });
            self.line_data.push(LineVertex {
                pos: l.b.to_array(),
                color: l.color,
            });
        }
        if self.line_data.len() > self.line_capacity {
            self.line_capacity = self.line_data.len().next_power_of_two();
            self.line_buffer = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("terrane debug lines"),
                size: (self.line_capacity * std::mem::size_of::<LineVertex>()) as u64,
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
        }
        if !self.line_data.is_empty() {
            let bytes: &[u8] = bytemuck::cast_slice(&self.line_data);
            queue.write_buffer(&self.line_buffer, 0, bytes);
            upload += bytes.len() as u64;
        }
        let cam = camera.local_position(self.origin);
        let globals = Globals {
            view_proj: camera.view_projection(self.origin).to_cols_array_2d(),
            camera: [cam.x, cam.y, cam.z, 0.0],
            light: settings
                .light_dir
                .normalize_or(Vec3::Y)
                .extend(0.0)
                .to_array(),
            params: [
                self.spacing,
                self.height_range.0,
                self.height_range.1,
                if settings.morph { 1.0 } else { 0.0 },
            ],
            dims: [
                self.dims[0],
                self.dims[1],
                match settings.mode {
                    ShadeMode::Shaded => 0,
                    ShadeMode::LodColors => 1,
                },
                self.pages.coarsest,
            ],
            pages: Globals::page_dims(self.pages.tile),
            extra: [
                camera.pixel_scale(),
                (self.leaf_size / 2) as f32,
                (!settings.look.debug) as u32 as f32,
                0.0,
            ],
        };
        queue.write_buffer(&self.globals, 0, bytemuck::bytes_of(&globals));
        upload += std::mem::size_of::<Globals>() as u64;
        // The look, shaded with the sun the light pages were made for.
        let mut look = settings.look;
        let sun_pending = look.sun != self.light.sun() || look.light != self.light.params();
        look.sun = self.light.sun();
        let lu = LookUniform::new(&look, camera, self.origin, self.height_range.0);
        queue.write_buffer(&self.look_buffer, 0, bytemuck::bytes_of(&lu));
        upload += std::mem::size_of::<LookUniform>() as u64;
        let instances = self.instance_data.len() as u32;
        self.frame = FrameStats {
            instances,
            draw_calls: (instances > 0) as u32
                * (1 + settings.wireframe as u32 + self.skirts as u32)
                + (!self.line_data.is_empty()) as u32
                + (settings.look.sky && !settings.look.debug) as u32,
            triangles: instances as u64 * (self.tri_count / 3) as u64,
            upload_bytes: upload,
            prepare_us: t0.elapsed().as_secs_f64() * 1e6,
            pages: pf.pages,
            page_uploads: pf.uploads,
            pages_missing: pf.missing,
            nodes_skipped: pf.skipped,
            light_pages: self.light_frame.0,
            light_us: self.light_frame.1,
            light_partial: self.light_partial.len() as u32,
            sun_pending,
        };
        self.frame
    }

    /// Record the terrain (one instanced draw, plus one for the wireframe) and the
    /// debug lines into `pass`, as prepared by the last [`prepare`](Self::prepare).
    pub fn render(&self, pass: &mut wgpu::RenderPass<'_>) {
        self.render_sky(pass);
        self.render_terrain(pass);
    }

    /// The sky alone (the game look's; nothing in the debug look): the first part of
    /// [`render`](Self::render), for hosts that time or place passes themselves.
    pub fn render_sky(&self, pass: &mut wgpu::RenderPass<'_>) {
        let look = &self.settings.look;
        if look.sky && !look.debug {
            self.sky.render(pass);
        }
    }

    /// The terrain, its wireframe and the debug lines: the rest of
    /// [`render`](Self::render).
    pub fn render_terrain(&self, pass: &mut wgpu::RenderPass<'_>) {
        let look = &self.settings.look;
        let n = self.instance_data.len() as u32;
        if n > 0 {
            pass.set_bind_group(0, &self.terrain_bind, &[]);
            pass.set_vertex_buffer(0, self.grid_vertices.slice(..));
            pass.set_vertex_buffer(1, self.instances.slice(..));
            pass.set_pipeline(&self.terrain_fill);
            pass.set_index_buffer(self.tri_indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..self.tri_count, 0, 0..n);
            if self.skirts {
                let skirt = self.tri_count..self.tri_count + self.skirt_count;
                pass.draw_indexed(skirt, 0, 0..n);
            }
            if self.settings.wireframe {
                pass.set_pipeline(if look.debug {
                    &self.terrain_wire
                } else {
                    &self.terrain_wire_fade
                });
                pass.set_index_buffer(self.line_indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..self.line_index_count, 0, 0..n);
            }
        }
        if !self.line_data.is_empty() {
            pass.set_pipeline(&self.lines_pipeline);
            pass.set_bind_group(0, &self.lines_bind, &[]);
            pass.set_vertex_buffer(0, self.line_buffer.slice(..));
            pass.draw(0..self.line_data.len() as u32, 0..1);
        }
    }

    /// Page slots in the GPU atlas.
    pub fn atlas_slots(&self) -> u32 {
        self.pages.atlas.slots()
    }

    /// The last frame's stats.
    pub fn frame_stats(&self) -> FrameStats {
        self.frame
    }
}

/// The terrain pass's bind group (see terrain.wgsl's bindings).
fn terrain_bind_group(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    globals: &wgpu::Buffer,
    pages: &GpuPages,
    look: &wgpu::Buffer,
    m: &MaterialGpu,
) -> wgpu::BindGroup {
    use wgpu::BindingResource as R;
    let res = [
        globals.as_entire_binding(),
        R::TextureView(&pages.view),
        pages.table.as_entire_binding(),
        pages.levels.as_entire_binding(),
        R::TextureView(&pages.light_view),
        look.as_entire_binding(),
        m.uniform.as_entire_binding(),
        R::TextureView(&m.albedo),
        R::TextureView(&m.normal),
        R::Sampler(&m.repeat),
        R::TextureView(&m.splat),
        R::Sampler(&m.clamp),
    ];
    let entries: Vec<wgpu::BindGroupEntry> = res
        .into_iter()
        .enumerate()
        .map(|(i, resource)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource,
        })
        .collect();
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("terrane terrain"),
        layout,
        entries: &entries,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pages spread over many rows and layers (a 512-texel layer holds 2×2 pages)
    /// draw the same image as one layer: the packed table entries and the slot
    /// placement agree.
    #[test]
    fn pages_over_rows_and_layers_draw_the_same_image() {
        match super::super::GpuContext::headless(true) {
            Ok(_) => {}
            Err(e) => {
                assert_ne!(
                    std::env::var("TERRANE_REQUIRE_GPU").as_deref(),
                    Ok("1"),
                    "{e}"
                );
                eprintln!("skipping: {e}");
                return;
            }
        }
        let hf = Heightfield::generate(&crate::heightfield::GenerateParams {
            spacing: 4.0,
            amplitude: 300.0,
            ..crate::heightfield::GenerateParams::new(1025, 1025, 2)
        })
        .unwrap();
        let terrain = crate::terrain::Terrain::new(hf, 16).unwrap();
        let mut cam = Camera::look_at(
            DVec3::new(200.0, 900.0, 4300.0),
            DVec3::new(2200.0, 0.0, 1500.0),
            Vec3::Y,
        );
        cam.viewport = glam::UVec2::new(256, 144);
        cam.far = 9000.0;
        let sel = terrain.select(&cam, &Default::default()).unwrap();
        let formats = (super::super::OFFSCREEN_FORMAT, super::super::DEPTH_FORMAT);
        let mut shots = Vec::new();
        for cap in [None, Some(512)] {
            let ctx = super::super::GpuContext::headless(true).unwrap();
            let renderer = TerrainRenderer::in_memory(
                &ctx.device,
                &ctx.queue,
                formats,
                &terrain.heightfield().unwrap(),
                16,
                cap,
            )
            .unwrap();
            if cap.is_some() {
                // 39 pages, 4 a layer.
                assert_eq!(renderer.pages.layout.per_layer, 4);
                assert_eq!(renderer.atlas_slots(), 39);
            }
            let target = super::super::OffscreenTarget::new(&ctx.device, 256, 144).unwrap();
            let mut h = super::super::HeadlessRenderer {
                ctx,
                target,
                renderer,
                props: None,
                coverage: 0.0,
            };
            let (rgba, _) = h
                .render(&cam, &sel, &RenderSettings::default(), &[])
                .unwrap();
            assert!(super::super::coverage(&rgba) > 0.3);
            shots.push(rgba);
        }
        assert!(shots[0] == shots[1], "the images differ");
    }
}
