//! The render-world half of the tile maps: the atlases as one texture array, the chunk
//! pool and the per-frame quads as instance buffers, and the plan's draws in order,
//! through Terrane's own tile shader (`shaders/tiles.wgsl`, the core's
//! `TILES_WGSL`) in Bevy's `Transparent2d` phase.

use crate::tiles::TileDrawFrame;
use bevy::core_pipeline::core_2d::{Transparent2d, CORE_2D_DEPTH_FORMAT};
use bevy::ecs::system::lifetimeless::{Read, SRes};
use bevy::ecs::system::SystemParamItem;
use bevy::math::FloatOrd;
use bevy::prelude::*;
use bevy::render::extract_component::{ExtractComponent, ExtractComponentPlugin};
use bevy::render::render_phase::{
    AddRenderCommand, DrawFunctions, PhaseItem, PhaseItemExtraIndex, RenderCommand,
    RenderCommandResult, SetItemPipeline, TrackedRenderPass, ViewSortedRenderPhases,
};
use bevy::render::render_resource::*;
use bevy::render::renderer::{RenderDevice, RenderQueue};
use bevy::render::sync_component::SyncComponent;
use bevy::render::view::{ExtractedView, Msaa};
use bevy::render::{Render, RenderApp, RenderStartup, RenderSystems};
use bevy::shader::Shader;
use std::sync::atomic::Ordering;
use terrane::tiles::{PlanDraw, TileQuad, TILES_WGSL};

const QUAD_BYTES: u64 = std::mem::size_of::<TileQuad>() as u64;

pub(crate) struct TileRenderPlugin;

impl SyncComponent for TileDrawFrame {
    type Target = Self;
}

impl ExtractComponent for TileDrawFrame {
    type QueryData = &'static TileDrawFrame;
    type QueryFilter = ();
    type Out = Self;

    fn extract_component(
        item: bevy::ecs::query::QueryItem<'_, '_, Self::QueryData>,
    ) -> Option<Self> {
        Some(item.clone())
    }
}

#[derive(Resource, Clone)]
struct TileShader(Handle<Shader>);

impl Plugin for TileRenderPlugin {
    fn build(&self, app: &mut App) {
        // Without a renderer maps load and plan their frames, and draw nothing.
        if app.get_sub_app(RenderApp).is_none() {
            return;
        }
        app.add_plugins(ExtractComponentPlugin::<TileDrawFrame>::default());
        let handle = app
            .world_mut()
            .resource_mut::<Assets<Shader>>()
            .add(Shader::from_wgsl(TILES_WGSL, "terrane/tiles.wgsl"));
        let Some(render_app) = app.get_sub_app_mut(RenderApp) else {
            return;
        };
        render_app
            .insert_resource(TileShader(handle))
            .add_render_command::<Transparent2d, DrawTiles>()
            .init_resource::<SpecializedRenderPipelines<TilePipeline>>()
            .add_systems(RenderStartup, init_pipeline)
            .add_systems(
                Render,
                (
                    prepare_tiles.in_set(RenderSystems::PrepareResources),
                    queue_tiles.in_set(RenderSystems::Queue),
                ),
            );
    }
}

#[derive(Resource)]
struct TilePipeline {
    layout: BindGroupLayoutDescriptor,
    shader: Handle<Shader>,
}

fn init_pipeline(mut commands: Commands, shader: Res<TileShader>) {
    let layout = BindGroupLayoutDescriptor::new(
        "terrane tiles",
        &[
            BindGroupLayoutEntry {
                binding: 0,
                visibility: ShaderStages::VERTEX,
                ty: BindingType::Buffer {
                    ty: BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            },
            BindGroupLayoutEntry {
                binding: 1,
                visibility: ShaderStages::FRAGMENT,
                ty: BindingType::Texture {
                    sample_type: TextureSampleType::Float { filterable: false },
                    view_dimension: TextureViewDimension::D2Array,
                    multisampled: false,
                },
                count: None,
            },
        ],
    );
    commands.insert_resource(TilePipeline {
        layout,
        shader: shader.0.clone(),
    });
}

/// The view's colour format and sample count.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
struct TileKey {
    format: TextureFormat,
    samples: u32,
}

impl SpecializedRenderPipeline for TilePipeline {
    type Key = TileKey;

    fn specialize(&self, key: TileKey) -> RenderPipelineDescriptor {
        let format = key.format;
        RenderPipelineDescriptor {
            label: Some("terrane tiles".into()),
            layout: vec![self.layout.clone()],
            vertex: VertexState {
                shader: self.shader.clone(),
                entry_point: Some("vs_main".into()),
                buffers: vec![bevy::mesh::VertexBufferLayout {
                    array_stride: QUAD_BYTES,
                    step_mode: VertexStepMode::Instance,
                    attributes: vec![
                        attr(VertexFormat::Float32x2, 0, 0),
                        attr(VertexFormat::Uint16x2, 8, 1),
                        attr(VertexFormat::Uint16x2, 12, 2),
                        attr(VertexFormat::Uint16x2, 16, 3),
                        attr(VertexFormat::Float32, 20, 4),
                        attr(VertexFormat::Float32x2, 24, 5),
                        attr(VertexFormat::Float32, 32, 6),
                        attr(VertexFormat::Unorm8x4, 36, 7),
                    ],
                }],
                ..default()
            },
            fragment: Some(FragmentState {
                shader: self.shader.clone(),
                entry_point: Some("fs_main".into()),
                targets: vec![Some(ColorTargetState {
                    format,
                    // Terrane's pass: straight alpha over.
                    blend: Some(BlendState {
                        color: BlendComponent {
                            src_factor: BlendFactor::SrcAlpha,
                            dst_factor: BlendFactor::OneMinusSrcAlpha,
                            operation: BlendOperation::Add,
                        },
                        alpha: BlendComponent {
                            src_factor: BlendFactor::One,
                            dst_factor: BlendFactor::OneMinusSrcAlpha,
                            operation: BlendOperation::Add,
                        },
                    }),
                    write_mask: ColorWrites::ALL,
                })],
                ..default()
            }),
            primitive: PrimitiveState {
                topology: PrimitiveTopology::TriangleStrip,
                cull_mode: None,
                ..default()
            },
            // Bevy's 2D transparent pass has a depth attachment; the map neither tests
            // nor writes it (painter's order, sorted by the map entity's z).
            depth_stencil: Some(DepthStencilState {
                format: CORE_2D_DEPTH_FORMAT,
                depth_write_enabled: Some(false),
                depth_compare: Some(CompareFunction::Always),
                stencil: StencilState::default(),
                bias: DepthBiasState::default(),
            }),
            multisample: MultisampleState {
                count: key.samples,
                ..default()
            },
            ..default()
        }
    }
}

fn attr(format: VertexFormat, offset: u64, shader_location: u32) -> VertexAttribute {
    VertexAttribute {
        format,
        offset,
        shader_location,
    }
}

/// One recorded draw: instances of the pool or of the per-frame buffer.
#[derive(Clone, Copy)]
enum TileDraw {
    Pool { first: u32, count: u32 },
    Frame { first: u32, count: u32 },
}

/// A map's GPU resources (a component on its render entity).
#[derive(Component)]
pub(crate) struct TileGpu {
    _atlas: Texture,
    globals: Buffer,
    pool: Option<(Buffer, u64)>,
    dynamic: Option<(Buffer, u64)>,
    draws: Vec<TileDraw>,
    frame: u64,
    bind_group: BindGroup,
}

fn prepare_tiles(
    mut commands: Commands,
    device: Res<RenderDevice>,
    queue: Res<RenderQueue>,
    cache: Res<PipelineCache>,
    pipeline: Option<Res<TilePipeline>>,
    mut maps: Query<(Entity, &TileDrawFrame, Option<&mut TileGpu>)>,
) {
    let Some(pipeline) = pipeline else {
        return;
    };
    for (e, f, gpu) in &mut maps {
        let mut fresh = None;
        let gpu = match gpu {
            Some(g) => g.into_inner(),
            None => {
                let a = &f.atlases;
                let atlas = device.create_texture(&TextureDescriptor {
                    label: Some("terrane tile atlases"),
                    size: Extent3d {
                        width: a.width,
                        height: a.height,
                        depth_or_array_layers: a.pixels.len().max(1) as u32,
                    },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: TextureDimension::D2,
                    format: TextureFormat::Rgba8UnormSrgb,
                    usage: TextureUsages::TEXTURE_BINDING | TextureUsages::COPY_DST,
                    view_formats: &[],
                });
                for (i, (px, &(w, h))) in a.pixels.iter().zip(&a.sizes).enumerate() {
                    if w == 0 || h == 0 {
                        continue;
                    }
                    crate::render::write_texels(&queue, &atlas, 0, [0, 0, i as u32], [w, h], px);
                }
                let globals = device.create_buffer_with_data(&BufferInitDescriptor {
                    label: Some("terrane tile globals"),
                    contents: bytemuck::bytes_of(&f.globals),
                    usage: BufferUsages::UNIFORM | BufferUsages::COPY_DST,
                });
                let view = atlas.create_view(&TextureViewDescriptor {
                    dimension: Some(TextureViewDimension::D2Array),
                    ..default()
                });
                let bind_group = device.create_bind_group(
                    "terrane tiles",
                    &cache.get_bind_group_layout(&pipeline.layout),
                    &[
                        BindGroupEntry {
                            binding: 0,
                            resource: globals.as_entire_binding(),
                        },
                        BindGroupEntry {
                            binding: 1,
                            resource: BindingResource::TextureView(&view),
                        },
                    ],
                );
                fresh.insert(TileGpu {
                    _atlas: atlas,
                    globals,
                    pool: None,
                    dynamic: None,
                    draws: Vec::new(),
                    frame: 0,
                    bind_group,
                })
            }
        };
        if gpu.frame == f.frame {
            // Already applied (a frame extracted twice).
        } else if f.base != 0 && gpu.frame != f.base {
            // The uploads build on a frame this copy never saw: draw nothing until the
            // main world starts the pool over.
            f.resync.store(true, Ordering::Release);
            gpu.frame = u64::MAX;
            gpu.draws.clear();
        } else {
            gpu.frame = f.frame;
            apply(&device, &queue, gpu, f);
        }
        if let Some(g) = fresh {
            commands.entity(e).insert(g);
        }
    }
}

/// Grow `buf` to hold `quads` (copying what it holds when `keep`).
fn ensure(
    device: &RenderDevice,
    queue: &RenderQueue,
    buf: &mut Option<(Buffer, u64)>,
    quads: u64,
    label: &'static str,
    keep: bool,
) {
    let have = buf.as_ref().map_or(0, |b| b.1);
    if quads <= have {
        return;
    }
    let cap = quads.max(have * 2).max(256);
    let new = device.create_buffer(&BufferDescriptor {
        label: Some(label),
        size: cap * QUAD_BYTES,
        usage: BufferUsages::VERTEX | BufferUsages::COPY_DST | BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    if let (true, Some((old, n))) = (keep, buf.take()) {
        let mut enc = device.create_command_encoder(&CommandEncoderDescriptor::default());
        enc.copy_buffer_to_buffer(&old, 0, &new, 0, n * QUAD_BYTES);
        queue.submit([enc.finish()]);
    }
    *buf = Some((new, cap));
}

/// This frame's uploads, per-frame quads and draws.
fn apply(device: &RenderDevice, queue: &RenderQueue, gpu: &mut TileGpu, f: &TileDrawFrame) {
    let plan = &f.plan;
    queue.write_buffer(&gpu.globals, 0, bytemuck::bytes_of(&f.globals));
    let need = plan.pool_slots as u64 * plan.slot_quads as u64;
    ensure(
        device,
        queue,
        &mut gpu.pool,
        need,
        "terrane tile chunk pool",
        true,
    );
    if let Some((pool, _)) = &gpu.pool {
        for u in &plan.uploads {
            let q = &plan.upload_quads[u.first as usize..(u.first + u.count) as usize];
            if !q.is_empty() {
                let at = u.slot as u64 * plan.slot_quads as u64 * QUAD_BYTES;
                queue.write_buffer(pool, at, bytemuck::cast_slice(q));
            }
        }
    }
    // The per-frame buffer: the plan's quads, then the sprites.
    let n_plan = plan.dynamic.len() as u64;
    ensure(
        device,
        queue,
        &mut gpu.dynamic,
        n_plan + f.sprites.len() as u64,
        "terrane tile frame quads",
        false,
    );
    if let Some((buf, _)) = &gpu.dynamic {
        if !plan.dynamic.is_empty() {
            queue.write_buffer(buf, 0, bytemuck::cast_slice(&plan.dynamic));
        }
        if !f.sprites.is_empty() {
            queue.write_buffer(buf, n_plan * QUAD_BYTES, bytemuck::cast_slice(&f.sprites));
        }
    }
    gpu.draws.clear();
    for d in &plan.draws {
        match d {
            PlanDraw::Slots(r) => {
                for &(slot, n) in &plan.slot_draws[r.start as usize..r.end as usize] {
                    if n > 0 {
                        gpu.draws.push(TileDraw::Pool {
                            first: slot * plan.slot_quads,
                            count: n,
                        });
                    }
                }
            }
            PlanDraw::Dynamic(r) if r.end > r.start => gpu.draws.push(TileDraw::Frame {
                first: r.start,
                count: r.end - r.start,
            }),
            PlanDraw::Dynamic(_) => {}
        }
    }
    if !f.sprites.is_empty() {
        gpu.draws.push(TileDraw::Frame {
            first: n_plan as u32,
            count: f.sprites.len() as u32,
        });
    }
}

/// Queue every map with draws in every 2D view's `Transparent2d` phase.
#[allow(clippy::too_many_arguments)]
fn queue_tiles(
    draw_functions: Res<DrawFunctions<Transparent2d>>,
    pipeline: Option<Res<TilePipeline>>,
    mut pipelines: ResMut<SpecializedRenderPipelines<TilePipeline>>,
    cache: Res<PipelineCache>,
    maps: Query<(
        Entity,
        &bevy::render::sync_world::MainEntity,
        &TileDrawFrame,
        &TileGpu,
    )>,
    mut phases: ResMut<ViewSortedRenderPhases<Transparent2d>>,
    views: Query<(&ExtractedView, &Msaa)>,
) {
    let Some(pipeline) = pipeline else {
        return;
    };
    let draw = draw_functions.read().id::<DrawTiles>();
    for (view, msaa) in &views {
        let Some(phase) = phases.get_mut(&view.retained_view_entity) else {
            continue;
        };
        let key = TileKey {
            format: view.target_format,
            samples: msaa.samples(),
        };
        let id = pipelines.specialize(&cache, &pipeline, key);
        for (e, main, f, gpu) in &maps {
            if gpu.draws.is_empty() {
                continue;
            }
            phase.add_transient(Transparent2d {
                sort_key: FloatOrd(f.z),
                entity: (e, *main),
                pipeline: id,
                draw_function: draw,
                batch_range: 0..1,
                extracted_index: usize::MAX,
                extra_index: PhaseItemExtraIndex::None,
                indexed: false,
            });
        }
    }
}

type DrawTiles = (SetItemPipeline, DrawTileQuads);

/// Bind the map's group and issue its draws in the plan's order.
struct DrawTileQuads;

impl<P: PhaseItem> RenderCommand<P> for DrawTileQuads {
    type Param = SRes<PipelineCache>;
    type ViewQuery = ();
    type ItemQuery = Read<TileGpu>;

    fn render<'w>(
        _item: &P,
        _view: (),
        gpu: Option<&'w TileGpu>,
        _param: SystemParamItem<'w, '_, Self::Param>,
        pass: &mut TrackedRenderPass<'w>,
    ) -> RenderCommandResult {
        let Some(gpu) = gpu else {
            return RenderCommandResult::Skip;
        };
        pass.set_bind_group(0, &gpu.bind_group, &[]);
        for d in &gpu.draws {
            match *d {
                TileDraw::Pool { first, count } => {
                    let Some((pool, _)) = &gpu.pool else { continue };
                    pass.set_vertex_buffer(0, pool.slice(..));
                    pass.draw(0..4, first..first + count);
                }
                TileDraw::Frame { first, count } => {
                    let Some((buf, _)) = &gpu.dynamic else {
                        continue;
                    };
                    pass.set_vertex_buffer(0, buf.slice(..));
                    pass.draw(0..4, first..first + count);
                }
            }
        }
        RenderCommandResult::Success
    }
}
