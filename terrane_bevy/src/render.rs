//! The render-world half: the terrain's page atlas, page table, level records,
//! uniforms and instance buffer on the GPU, and one instanced draw (plus one for the
//! skirts) per view in Bevy's 3D pass, through a pipeline specialised from Bevy's mesh
//! pipeline (so the view, lights, shadows, fog and tone mapping bindings are Bevy's)
//! with the terrain's own bind group at group 2.
//!
//! The terrain is queued in the `Transparent3d` phase, sorted before every
//! transparent item (it is opaque and writes depth): Bevy's opaque meshes are drawn
//! first, the terrain depth-tests against them, and transparent meshes blend over it.
//! It is also a `NonMesh` item of every light view's `Shadow` phase, drawn depth only
//! by Terrane's vertex stage (`shadow.wgsl`). The material layers' textures are
//! uploaded from the core's `MaterialTextures` when a new set is made.

use crate::frame::TerrainDrawFrame;
use bevy::core_pipeline::core_3d::CORE_3D_DEPTH_FORMAT;
use bevy::core_pipeline::core_3d::{Transparent3d, TransparentSortingInfo3d};
use bevy::ecs::query::QueryItem;
use bevy::ecs::system::lifetimeless::{Read, SRes};
use bevy::ecs::system::SystemParamItem;
use bevy::mesh::{MeshVertexBufferLayoutRef, MeshVertexBufferLayouts, VertexBufferLayout};
use bevy::pbr::{
    LightEntity, MeshPipeline, MeshPipelineKey, MeshPipelineSystems, PrepassPipeline,
    SetMeshViewBindGroup, SetMeshViewBindingArrayBindGroup, SetPrepassViewBindGroup,
    SetPrepassViewEmptyBindGroup, Shadow, ShadowBatchSetKey, ShadowBinKey, ViewKeyCache,
};
use bevy::prelude::*;
use bevy::render::extract_component::{ExtractComponent, ExtractComponentPlugin};
use bevy::render::mesh::allocator::MeshSlabs;
use bevy::render::render_phase::{
    AddRenderCommand, BinnedRenderPhaseType, DrawFunctions, InputUniformIndex, PhaseItem,
    PhaseItemExtraIndex, RenderCommand, RenderCommandResult, SetItemPipeline, TrackedRenderPass,
    ViewBinnedRenderPhases, ViewSortedRenderPhases,
};
use bevy::render::render_resource::*;
use bevy::render::renderer::{RenderDevice, RenderQueue};
use bevy::render::sync_component::SyncComponent;
use bevy::render::sync_world::MainEntity;
use bevy::render::view::ExtractedView;
use bevy::render::{Render, RenderApp, RenderStartup, RenderSystems};
use bevy::shader::{Shader, ShaderDefVal};
use bytemuck::{Pod, Zeroable};
use std::sync::atomic::Ordering;
use terrane::look::{MaterialTextures, MaterialsUniform, MATERIALS_WGSL};
use terrane::terrain::draw::{DrawGlobals, PatchInstance, PatchMesh, TERRAIN_VERTEX_WGSL};

/// A shader of the plugin's: its own entry points (`own`) joined with the terrain's
/// bindings, Terrane's material layers and Terrane's vertex stage.
fn shader_source(own: &str) -> String {
    format!(
        "{own}\n{}\n{MATERIALS_WGSL}\n{TERRAIN_VERTEX_WGSL}",
        include_str!("bindings.wgsl")
    )
}

/// The main pass's shader and the shadow pass's.
#[derive(Resource, Clone)]
struct TerrainShader {
    main: Handle<Shader>,
    shadow: Handle<Shader>,
}

pub(crate) struct TerrainRenderPlugin;

/// Present in the main world when a renderer draws the terrains (so the material
/// layers' textures are made only then).
#[derive(Resource, Default)]
pub(crate) struct TerrainDrawing;

impl SyncComponent for TerrainDrawFrame {
    type Target = Self;
}

impl ExtractComponent for TerrainDrawFrame {
    type QueryData = &'static TerrainDrawFrame;
    type QueryFilter = ();
    type Out = Self;

    fn extract_component(item: QueryItem<'_, '_, Self::QueryData>) -> Option<Self> {
        Some(item.clone())
    }
}

impl Plugin for TerrainRenderPlugin {
    fn build(&self, app: &mut App) {
        // Without a renderer (a server, a benchmark) terrains are selected, queried and
        // edited, not drawn.
        if app.get_sub_app(RenderApp).is_none() {
            return;
        }
        app.add_plugins(ExtractComponentPlugin::<TerrainDrawFrame>::default())
            .init_resource::<TerrainDrawing>();
        let mut shaders = app.world_mut().resource_mut::<Assets<Shader>>();
        let shader = TerrainShader {
            main: shaders.add(Shader::from_wgsl(
                shader_source(include_str!("terrain.wgsl")),
                "terrane_bevy/terrain.wgsl",
            )),
            shadow: shaders.add(Shader::from_wgsl(
                shader_source(include_str!("shadow.wgsl")),
                "terrane_bevy/shadow.wgsl",
            )),
        };
        app.insert_resource(shader.clone());
        let Some(render_app) = app.get_sub_app_mut(RenderApp) else {
            return;
        };
        render_app
            .insert_resource(shader)
            .init_resource::<ShadowPipelineId>()
            .add_render_command::<Transparent3d, DrawTerrain>()
            .add_render_command::<Shadow, DrawTerrainShadow>()
            .init_resource::<SpecializedMeshPipelines<TerrainPipeline>>()
            .add_systems(RenderStartup, init_pipeline.after(MeshPipelineSystems))
            .add_systems(
                Render,
                (
                    prepare_terrain.in_set(RenderSystems::PrepareResources),
                    queue_terrain.in_set(RenderSystems::QueueMeshes),
                    queue_terrain_shadows.in_set(RenderSystems::QueueMeshes),
                ),
            );
    }
}

/// The plugin's uniform (`BevyTerrain` in terrain.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct BevyTerrainUniform {
    world_from_local: [[f32; 4]; 4],
    shading: [f32; 4],
    water: [f32; 4],
}

#[derive(Resource)]
struct TerrainPipeline {
    mesh_pipeline: MeshPipeline,
    shadow_shader: Handle<Shader>,
    /// The layers' sampler (repeating, trilinear) and the splat maps' (clamped).
    repeat: Sampler,
    clamp: Sampler,
    shader: Handle<Shader>,
    layout: BindGroupLayoutDescriptor,
    /// A position-only mesh layout, for Bevy's mesh pipeline to specialise from (its
    /// vertex buffers are replaced by the terrain's).
    mesh_layout: MeshVertexBufferLayoutRef,
}

fn init_pipeline(
    mut commands: Commands,
    device: Res<RenderDevice>,
    mesh_pipeline: Res<MeshPipeline>,
    shader: Res<TerrainShader>,
    mut layouts: ResMut<MeshVertexBufferLayouts>,
) {
    let mut mesh = Mesh::new(
        PrimitiveTopology::TriangleList,
        bevy::asset::RenderAssetUsages::default(),
    );
    mesh.insert_attribute(Mesh::ATTRIBUTE_POSITION, vec![[0.0f32; 3]]);
    let mesh_layout = mesh.get_mesh_vertex_buffer_layout(&mut layouts);
    let vf = ShaderStages::VERTEX | ShaderStages::FRAGMENT;
    let uniform = |binding, visibility| BindGroupLayoutEntry {
        binding,
        visibility,
        ty: BindingType::Buffer {
            ty: BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    };
    let pages = |binding| BindGroupLayoutEntry {
        binding,
        visibility: ShaderStages::VERTEX,
        ty: BindingType::Texture {
            sample_type: TextureSampleType::Float { filterable: false },
            view_dimension: TextureViewDimension::D2Array,
            multisampled: false,
        },
        count: None,
    };
    let layers = |binding| BindGroupLayoutEntry {
        binding,
        visibility: ShaderStages::FRAGMENT,
        ty: BindingType::Texture {
            sample_type: TextureSampleType::Float { filterable: true },
            view_dimension: TextureViewDimension::D2Array,
            multisampled: false,
        },
        count: None,
    };
    let sampler = |binding| BindGroupLayoutEntry {
        binding,
        visibility: ShaderStages::FRAGMENT,
        ty: BindingType::Sampler(SamplerBindingType::Filtering),
        count: None,
    };
    let layout = BindGroupLayoutDescriptor::new(
        "terrane terrain",
        &[
            uniform(0, vf),
            pages(1),
            BindGroupLayoutEntry {
                binding: 2,
                visibility: ShaderStages::VERTEX,
                ty: BindingType::Buffer {
                    ty: BufferBindingType::Storage { read_only: true },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            },
            uniform(3, ShaderStages::VERTEX),
            pages(4),
            uniform(5, vf),
            uniform(6, ShaderStages::FRAGMENT),
            layers(7),
            layers(8),
            sampler(9),
            layers(10),
            sampler(11),
        ],
    );
    // As Terrane's renderer samples the layers (render/look.rs).
    let repeat = device.create_sampler(&SamplerDescriptor {
        label: Some("terrane layers"),
        address_mode_u: AddressMode::Repeat,
        address_mode_v: AddressMode::Repeat,
        mag_filter: FilterMode::Linear,
        min_filter: FilterMode::Linear,
        mipmap_filter: MipmapFilterMode::Linear,
        ..default()
    });
    let clamp = device.create_sampler(&SamplerDescriptor {
        label: Some("terrane splat"),
        mag_filter: FilterMode::Linear,
        min_filter: FilterMode::Linear,
        ..default()
    });
    commands.insert_resource(TerrainPipeline {
        mesh_pipeline: mesh_pipeline.clone(),
        repeat,
        clamp,
        shader: shader.main.clone(),
        shadow_shader: shader.shadow.clone(),
        layout,
        mesh_layout,
    });
}

impl SpecializedMeshPipeline for TerrainPipeline {
    type Key = MeshPipelineKey;

    fn specialize(
        &self,
        key: Self::Key,
        layout: &MeshVertexBufferLayoutRef,
    ) -> Result<RenderPipelineDescriptor, SpecializedMeshPipelineError> {
        let mut d = self.mesh_pipeline.specialize(key, layout)?;
        d.label = Some("terrane terrain".into());
        // Bevy's material bindings (declared by pbr_functions' imports, unused here).
        let defs = [ShaderDefVal::UInt("MATERIAL_BIND_GROUP".into(), 3)];
        d.vertex.shader = self.shader.clone();
        d.vertex.entry_point = Some("vertex".into());
        d.vertex.shader_defs.extend(defs.iter().cloned());
        d.vertex.buffers = patch_buffers();
        let frag = d
            .fragment
            .as_mut()
            .expect("the mesh pipeline has a fragment stage");
        frag.shader = self.shader.clone();
        frag.entry_point = Some("fragment".into());
        frag.shader_defs.extend(defs.iter().cloned());
        d.layout.truncate(2);
        d.layout.push(self.layout.clone());
        // Skirts hang both ways; the terrain is seen from above and below its edges.
        d.primitive.cull_mode = None;
        Ok(d)
    }
}

/// The vertex buffers of the patch grid and the instances (terrain_vertex.wgsl's
/// `VsIn`).
fn patch_buffers() -> Vec<VertexBufferLayout> {
    vec![
        VertexBufferLayout {
            array_stride: 8,
            step_mode: VertexStepMode::Vertex,
            attributes: vec![VertexAttribute {
                format: VertexFormat::Uint32x2,
                offset: 0,
                shader_location: 0,
            }],
        },
        VertexBufferLayout {
            array_stride: std::mem::size_of::<PatchInstance>() as u64,
            step_mode: VertexStepMode::Instance,
            attributes: vec![
                VertexAttribute {
                    format: VertexFormat::Uint32x2,
                    offset: 0,
                    shader_location: 1,
                },
                VertexAttribute {
                    format: VertexFormat::Uint32x2,
                    offset: 8,
                    shader_location: 2,
                },
                VertexAttribute {
                    format: VertexFormat::Float32x2,
                    offset: 16,
                    shader_location: 3,
                },
                VertexAttribute {
                    format: VertexFormat::Uint32,
                    offset: 24,
                    shader_location: 4,
                },
                VertexAttribute {
                    format: VertexFormat::Float32,
                    offset: 28,
                    shader_location: 5,
                },
            ],
        },
    ]
}

/// The terrain's GPU resources (a component on its render entity).
#[derive(Component)]
pub(crate) struct TerrainGpu {
    atlas: Texture,
    globals: Buffer,
    bevy: Buffer,
    table: Buffer,
    table_len: usize,
    instances: Buffer,
    instance_cap: usize,
    grid: Buffer,
    indices: Buffer,
    tri_count: u32,
    skirt_count: u32,
    skirts: bool,
    count: u32,
    frame: u64,
    layout_key: terrane::terrain::draw::AtlasLayout,
    bind_group: BindGroup,
    light: Texture,
    levels: Buffer,
    layers: LayersGpu,
}

/// The material layers on the GPU, uploaded from the core's [`MaterialTextures`]
/// (the bytes Terrane's renderer uploads): albedo + height and normal arrays with
/// every mip, the splat maps, the rules.
struct LayersGpu {
    /// The textures' generation (0: none, 1×1 placeholders).
    generation: u64,
    rules: Buffer,
    albedo: Texture,
    normal: Texture,
    splat: Texture,
}

/// Write a `w × h` rectangle of 4-byte texels (`bytes`, row by row) into mip `mip` of
/// `tex` at `origin` (x, y, array layer): the page uploads, the material layers and
/// the tile atlases all go up this way.
pub(crate) fn write_texels(
    queue: &RenderQueue,
    tex: &Texture,
    mip: u32,
    [x, y, z]: [u32; 3],
    [w, h]: [u32; 2],
    bytes: &[u8],
) {
    queue.write_texture(
        TexelCopyTextureInfo {
            texture: tex,
            mip_level: mip,
            origin: Origin3d { x, y, z },
            aspect: TextureAspect::All,
        },
        bytes,
        TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(w * 4),
            rows_per_image: None,
        },
        Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: 1,
        },
    );
}

fn upload_layers(
    device: &RenderDevice,
    queue: &RenderQueue,
    made: Option<&(u64, std::sync::Arc<MaterialTextures>)>,
    rules: &MaterialsUniform,
) -> LayersGpu {
    let (size, mips, layers) =
        made.map_or((1, 1, 1), |(_, t)| (t.size, t.mips, t.layers.len() as u32));
    let make = |label: &str, format: TextureFormat, [w, h]: [u32; 2], layers: u32, mips: u32| {
        device.create_texture(&TextureDescriptor {
            label: Some(label),
            size: Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: layers,
            },
            mip_level_count: mips,
            sample_count: 1,
            dimension: TextureDimension::D2,
            format,
            usage: TextureUsages::TEXTURE_BINDING | TextureUsages::COPY_DST,
            view_formats: &[],
        })
    };
    let albedo = make(
        "terrane layer albedo",
        TextureFormat::Rgba8UnormSrgb,
        [size; 2],
        layers,
        mips,
    );
    let normal = make(
        "terrane layer normals",
        TextureFormat::Rgba8Unorm,
        [size; 2],
        layers,
        mips,
    );
    let (splat_size, splat_layers) = made.map_or(([1, 1], 1), |(_, t)| {
        (t.splat_size, t.splat_images.len() as u32)
    });
    let splat = make(
        "terrane splat maps",
        TextureFormat::Rgba8Unorm,
        splat_size,
        splat_layers,
        1,
    );
    let write = |tex: &Texture, mip: u32, layer: u32, size: [u32; 2], data: &[[u8; 4]]| {
        write_texels(
            queue,
            tex,
            mip,
            [0, 0, layer],
            size,
            bytemuck::cast_slice(data),
        );
    };
    if let Some((_, t)) = made {
        for (li, lt) in t.layers.iter().enumerate() {
            for mip in 0..t.mips {
                let side = t.mip_side(mip);
                write(
                    &albedo,
                    mip,
                    li as u32,
                    [side; 2],
                    &lt.albedo_height[mip as usize],
                );
                write(&normal, mip, li as u32, [side; 2], &lt.normal[mip as usize]);
            }
        }
        for (f, img) in t.splat_images.iter().enumerate() {
            write(&splat, 0, f as u32, t.splat_size, img);
        }
    }
    LayersGpu {
        generation: made.map_or(0, |m| m.0),
        rules: uniform_buffer(device, "terrane materials", bytemuck::bytes_of(rules)),
        albedo,
        normal,
        splat,
    }
}

fn uniform_buffer(device: &RenderDevice, label: &str, bytes: &[u8]) -> Buffer {
    device.create_buffer_with_data(&BufferInitDescriptor {
        label: Some(label),
        contents: bytes,
        usage: BufferUsages::UNIFORM | BufferUsages::COPY_DST,
    })
}

fn instance_buffer(device: &RenderDevice, cap: usize) -> Buffer {
    device.create_buffer(&BufferDescriptor {
        label: Some("terrane instances"),
        size: (cap * std::mem::size_of::<PatchInstance>()) as u64,
        usage: BufferUsages::VERTEX | BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// The terrain's group 2 (see terrain.wgsl's bindings).
#[allow(clippy::too_many_arguments)]
fn bind_group(
    device: &RenderDevice,
    cache: &PipelineCache,
    pipeline: &TerrainPipeline,
    atlas: &Texture,
    light: &Texture,
    globals: &Buffer,
    table: &Buffer,
    levels: &Buffer,
    bevy: &Buffer,
    layers: &LayersGpu,
) -> BindGroup {
    let array = TextureViewDescriptor {
        dimension: Some(TextureViewDimension::D2Array),
        ..default()
    };
    let views = [atlas, light, &layers.albedo, &layers.normal, &layers.splat]
        .map(|t| t.create_view(&array));
    let res = [
        globals.as_entire_binding(),
        BindingResource::TextureView(&views[0]),
        table.as_entire_binding(),
        levels.as_entire_binding(),
        BindingResource::TextureView(&views[1]),
        bevy.as_entire_binding(),
        layers.rules.as_entire_binding(),
        BindingResource::TextureView(&views[2]),
        BindingResource::TextureView(&views[3]),
        BindingResource::Sampler(&pipeline.repeat),
        BindingResource::TextureView(&views[4]),
        BindingResource::Sampler(&pipeline.clamp),
    ];
    let entries: Vec<BindGroupEntry> = res
        .into_iter()
        .enumerate()
        .map(|(i, resource)| BindGroupEntry {
            binding: i as u32,
            resource,
        })
        .collect();
    device.create_bind_group(
        "terrane terrain",
        &cache.get_bind_group_layout(&pipeline.layout),
        &entries,
    )
}

/// Create the GPU resources of new terrains; apply each frame's page uploads, table,
/// instances and uniforms.
fn prepare_terrain(
    mut commands: Commands,
    device: Res<RenderDevice>,
    queue: Res<RenderQueue>,
    cache: Res<PipelineCache>,
    pipeline: Option<Res<TerrainPipeline>>,
    mut terrains: Query<(Entity, &TerrainDrawFrame, Option<&mut TerrainGpu>)>,
) {
    let Some(pipeline) = pipeline else {
        return;
    };
    for (e, f, gpu) in &mut terrains {
        let bevy_u = BevyTerrainUniform {
            world_from_local: f.world_from_local.to_cols_array_2d(),
            shading: f.shading,
            water: f.water,
        };
        let mut fresh = None;
        let gpu = match gpu {
            Some(g) if g.layout_key == f.layout && g.table_len == f.table_len => g.into_inner(),
            _ => {
                let [w, h, layers] = f.layout.extent();
                let atlas = device.create_texture(&TextureDescriptor {
                    label: Some("terrane height pages"),
                    size: Extent3d {
                        width: w,
                        height: h,
                        depth_or_array_layers: layers,
                    },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: TextureDimension::D2,
                    format: TextureFormat::R32Float,
                    usage: TextureUsages::TEXTURE_BINDING | TextureUsages::COPY_DST,
                    view_formats: &[],
                });
                let light = device.create_texture(&TextureDescriptor {
                    label: Some("terrane light pages (unused)"),
                    size: Extent3d {
                        width: 1,
                        height: 1,
                        depth_or_array_layers: 1,
                    },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: TextureDimension::D2,
                    format: TextureFormat::Rg8Unorm,
                    usage: TextureUsages::TEXTURE_BINDING,
                    view_formats: &[],
                });
                let globals =
                    uniform_buffer(&device, "terrane globals", bytemuck::bytes_of(&f.globals));
                let levels =
                    uniform_buffer(&device, "terrane levels", bytemuck::cast_slice(&f.levels));
                let bevy = uniform_buffer(&device, "terrane bevy", bytemuck::bytes_of(&bevy_u));
                let table = device.create_buffer(&BufferDescriptor {
                    label: Some("terrane page table"),
                    size: (f.table_len.max(1) * 4) as u64,
                    usage: BufferUsages::STORAGE | BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                let mesh = PatchMesh::quarter(f.leaf_size / 2);
                let grid = device.create_buffer_with_data(&BufferInitDescriptor {
                    label: Some("terrane patch vertices"),
                    contents: bytemuck::cast_slice(&mesh.vertices),
                    usage: BufferUsages::VERTEX,
                });
                let mut idx = mesh.triangles.clone();
                idx.extend_from_slice(&mesh.skirt);
                let indices = device.create_buffer_with_data(&BufferInitDescriptor {
                    label: Some("terrane patch indices"),
                    contents: bytemuck::cast_slice(&idx),
                    usage: BufferUsages::INDEX,
                });
                let layers = upload_layers(&device, &queue, f.materials.as_ref(), &f.rules);
                let bind_group = bind_group(
                    &device, &cache, &pipeline, &atlas, &light, &globals, &table, &levels, &bevy,
                    &layers,
                );
                fresh.insert(TerrainGpu {
                    atlas,
                    globals,
                    levels,
                    bevy,
                    table,
                    table_len: f.table_len,
                    instances: instance_buffer(&device, 1024),
                    instance_cap: 1024,
                    grid,
                    indices,
                    tri_count: mesh.triangles.len() as u32,
                    skirt_count: mesh.skirt.len() as u32,
                    skirts: false,
                    count: 0,
                    frame: 0,
                    layout_key: f.layout,
                    bind_group,
                    light,
                    layers,
                })
            }
        };
        if gpu.layers.generation != f.materials.as_ref().map_or(0, |m| m.0) {
            gpu.layers = upload_layers(&device, &queue, f.materials.as_ref(), &f.rules);
            gpu.bind_group = bind_group(
                &device,
                &cache,
                &pipeline,
                &gpu.atlas,
                &gpu.light,
                &gpu.globals,
                &gpu.table,
                &gpu.levels,
                &gpu.bevy,
                &gpu.layers,
            );
        }
        if gpu.frame != f.frame && f.base != 0 && gpu.frame != f.base {
            // This frame's uploads build on a frame this GPU copy never saw (a frame
            // the render world skipped, or a new copy): draw nothing until the main
            // world starts again from an empty atlas.
            f.resync.store(true, Ordering::Release);
            gpu.frame = u64::MAX;
            gpu.count = 0;
        } else if gpu.frame != f.frame {
            gpu.frame = f.frame;
            let (tw, th) = f.layout.tile;
            for (slot, data) in f.uploads.iter() {
                let origin = f.layout.slot_origin(*slot);
                write_texels(
                    &queue,
                    &gpu.atlas,
                    0,
                    origin,
                    [tw, th],
                    bytemuck::cast_slice(data),
                );
            }
            if let Some(t) = &f.table {
                queue.write_buffer(&gpu.table, 0, bytemuck::cast_slice(t));
            }
            if f.instances.len() > gpu.instance_cap {
                gpu.instance_cap = f.instances.len().next_power_of_two();
                gpu.instances = instance_buffer(&device, gpu.instance_cap);
            }
            if !f.instances.is_empty() {
                queue.write_buffer(&gpu.instances, 0, bytemuck::cast_slice(&f.instances));
            }
            queue.write_buffer(&gpu.globals, 0, bytemuck::bytes_of(&f.globals));
            queue.write_buffer(&gpu.bevy, 0, bytemuck::bytes_of(&bevy_u));
            queue.write_buffer(&gpu.layers.rules, 0, bytemuck::bytes_of(&f.rules));
            gpu.count = f.instances.len() as u32;
            gpu.skirts = f.skirts;
        }
        if let Some(g) = fresh {
            commands.entity(e).insert(g);
        }
    }
}

/// Queue every terrain with instances in every 3D view's `Transparent3d` phase, drawn
/// before everything else in it.
#[allow(clippy::too_many_arguments)]
fn queue_terrain(
    draw_functions: Res<DrawFunctions<Transparent3d>>,
    pipeline: Option<Res<TerrainPipeline>>,
    mut pipelines: ResMut<SpecializedMeshPipelines<TerrainPipeline>>,
    cache: Res<PipelineCache>,
    terrains: Query<(Entity, &MainEntity, &TerrainGpu)>,
    mut phases: ResMut<ViewSortedRenderPhases<Transparent3d>>,
    views: Query<&ExtractedView>,
    view_keys: Res<ViewKeyCache>,
) {
    let Some(pipeline) = pipeline else {
        return;
    };
    let draw = draw_functions.read().id::<DrawTerrain>();
    for view in &views {
        let Some(phase) = phases.get_mut(&view.retained_view_entity) else {
            continue;
        };
        let Some(&view_key) = view_keys.get(&view.retained_view_entity) else {
            continue;
        };
        let key = view_key
            | MeshPipelineKey::from_primitive_topology_and_strip_index(
                PrimitiveTopology::TriangleList,
                None,
            );
        for (e, main, gpu) in &terrains {
            if gpu.count == 0 {
                continue;
            }
            let id = match pipelines.specialize(&cache, &pipeline, key, &pipeline.mesh_layout) {
                Ok(id) => id,
                Err(err) => {
                    error_once!("terrane terrain pipeline: {err}");
                    continue;
                }
            };
            phase.add_transient(Transparent3d {
                sorting_info: TransparentSortingInfo3d::Sorted {
                    mesh_center: Vec3::ZERO,
                    depth_bias: f32::NEG_INFINITY,
                },
                distance: f32::NEG_INFINITY,
                pipeline: id,
                entity: (e, *main),
                draw_function: draw,
                batch_range: 0..1,
                extra_index: PhaseItemExtraIndex::None,
                indexed: true,
            });
        }
    }
}

/// The shadow pipeline, once queued (it needs Bevy's prepass view layout).
#[derive(Resource, Default)]
struct ShadowPipelineId(Option<CachedRenderPipelineId>);

/// The terrain's shadow pipeline: Terrane's vertex stage through the light's view,
/// depth only, as Bevy's own shadow casters are drawn (reverse Z, `GreaterEqual`).
fn shadow_pipeline(
    pipeline: &TerrainPipeline,
    prepass: &PrepassPipeline,
) -> RenderPipelineDescriptor {
    RenderPipelineDescriptor {
        label: Some("terrane terrain shadows".into()),
        layout: vec![
            prepass.view_layout_no_motion_vectors.clone(),
            prepass.empty_layout.clone(),
            pipeline.layout.clone(),
        ],
        vertex: VertexState {
            shader: pipeline.shadow_shader.clone(),
            entry_point: Some("shadow_vertex".into()),
            buffers: patch_buffers(),
            ..default()
        },
        primitive: PrimitiveState {
            topology: PrimitiveTopology::TriangleList,
            cull_mode: None,
            ..default()
        },
        depth_stencil: Some(DepthStencilState {
            format: CORE_3D_DEPTH_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(CompareFunction::GreaterEqual),
            stencil: StencilState::default(),
            bias: DepthBiasState::default(),
        }),
        ..default()
    }
}

/// Queue every terrain with instances in every shadow-casting light's views (each
/// directional cascade, spot light, point light face): the terrain casts shadows on
/// itself and on Bevy's meshes. The nodes are those selected for the camera.
#[allow(clippy::too_many_arguments)]
fn queue_terrain_shadows(
    draw_functions: Res<DrawFunctions<Shadow>>,
    pipeline: Option<Res<TerrainPipeline>>,
    prepass: Option<Res<PrepassPipeline>>,
    mut id: ResMut<ShadowPipelineId>,
    cache: Res<PipelineCache>,
    terrains: Query<(Entity, &MainEntity, &TerrainGpu)>,
    mut phases: ResMut<ViewBinnedRenderPhases<Shadow>>,
    lights: Query<&ExtractedView, With<LightEntity>>,
) {
    let (Some(pipeline), Some(prepass)) = (pipeline, prepass) else {
        return;
    };
    let id = *id
        .0
        .get_or_insert_with(|| cache.queue_render_pipeline(shadow_pipeline(&pipeline, &prepass)));
    let draw = draw_functions.read().id::<DrawTerrainShadow>();
    for view in &lights {
        let Some(phase) = phases.get_mut(&view.retained_view_entity) else {
            continue;
        };
        for (e, main, gpu) in &terrains {
            // Binned phases are retained between frames: take the item out, and put it
            // back while the terrain draws something.
            phase.remove(*main);
            if gpu.count == 0 {
                continue;
            }
            phase.add(
                ShadowBatchSetKey {
                    pipeline: id,
                    draw_function: draw,
                    material_bind_group_index: None,
                    slabs: MeshSlabs::default(),
                },
                ShadowBinKey {
                    asset_id: AssetId::<Mesh>::invalid().untyped(),
                },
                (e, *main),
                InputUniformIndex::default(),
                BinnedRenderPhaseType::NonMesh,
            );
        }
    }
}

type DrawTerrainShadow = (
    SetItemPipeline,
    SetPrepassViewBindGroup<0>,
    SetPrepassViewEmptyBindGroup<1>,
    DrawTerrainPatches,
);

type DrawTerrain = (
    SetItemPipeline,
    SetMeshViewBindGroup<0>,
    SetMeshViewBindingArrayBindGroup<1>,
    DrawTerrainPatches,
);

/// Bind the terrain's group 2, its buffers, and draw the instances (and the skirts).
struct DrawTerrainPatches;

impl<P: PhaseItem> RenderCommand<P> for DrawTerrainPatches {
    type Param = SRes<PipelineCache>;
    type ViewQuery = ();
    type ItemQuery = Read<TerrainGpu>;

    fn render<'w>(
        _item: &P,
        _view: (),
        gpu: Option<&'w TerrainGpu>,
        _param: SystemParamItem<'w, '_, Self::Param>,
        pass: &mut TrackedRenderPass<'w>,
    ) -> RenderCommandResult {
        let Some(gpu) = gpu else {
            return RenderCommandResult::Skip;
        };
        pass.set_bind_group(2, &gpu.bind_group, &[]);
        pass.set_vertex_buffer(0, gpu.grid.slice(..));
        pass.set_vertex_buffer(1, gpu.instances.slice(..));
        pass.set_index_buffer(gpu.indices.slice(..), IndexFormat::Uint32);
        pass.draw_indexed(0..gpu.tri_count, 0, 0..gpu.count);
        if gpu.skirts {
            pass.draw_indexed(
                gpu.tri_count..gpu.tri_count + gpu.skirt_count,
                0,
                0..gpu.count,
            );
        }
        RenderCommandResult::Success
    }
}

/// Size check of the shared uniform against what the render world uploads.
const _: () = assert!(std::mem::size_of::<DrawGlobals>() == 160);
