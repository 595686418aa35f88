//! The GPU 2D pass (feature `gpu`): tile and sprite quads ([`TileQuad`]) drawn as
//! instances of one 4-vertex strip, atlases in one texture array (one layer per
//! tileset, padded to the largest). Two ways to feed it:
//!
//! * [`TileRenderer::prepare`]: each frame's list uploaded in one write; tiles and
//!   sprites are separate draw calls over it (batches drawn in order).
//! * [`TileRenderer::prepare_plan`]: a [`CachePlan`] from
//!   [`crate::tiles::TileScene::prepare_cached`]. Tile-layer chunks live in a pool
//!   buffer between frames (written only when a chunk first becomes visible or
//!   changes); each layer's visible chunks are one `multi_draw_indirect` (with
//!   `INDIRECT_FIRST_INSTANCE`; one draw per chunk without it), and only the small
//!   per-frame list (animated tiles, objects, images, sprites) is uploaded each frame.

use super::pass::{globals_bind_group, texture_entry, uniform_entry};
use super::RenderError;
use crate::math::Aabb2;
use crate::tiles::{
    Atlas, CachePlan, ChunkCache, PlanDraw, SceneError, TileGlobals, TileQuad, TileScene,
};
use std::time::Instant;

pub use crate::tiles::TILES_WGSL;

const _: () = assert!(std::mem::size_of::<TileQuad>() == 40);
const QUAD_BYTES: u64 = std::mem::size_of::<TileQuad>() as u64;

/// The GPU pass's 2D camera: the tile engine's one view type, [`View2`] (any zoom
/// > 0 here).
pub type Camera2 = crate::tiles::View2;

/// What the last [`TileRenderer::prepare`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct TileFrameStats {
    /// Quads (instances) drawn: with `prepare`, all uploaded this frame; with
    /// `prepare_plan`, `pool_instances` of them come from the chunk pool.
    pub instances: u32,
    /// Draw calls (one per non-empty batch).
    pub draw_calls: u32,
    /// Bytes written to the instance and uniform buffers.
    pub upload_bytes: u64,
    /// Instance buffer capacity, quads (what the renderer may use before it grows).
    pub capacity: u32,
    /// CPU time of `prepare` / `prepare_plan`, microseconds.
    pub prepare_us: f64,
    /// Quads drawn from the chunk pool (`prepare_plan`), of `instances`.
    pub pool_instances: u32,
    /// Pool size, bytes of GPU memory (`prepare_plan`).
    pub pool_bytes: u64,
}

/// What [`TileRenderer::prepare_scene`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct SceneFrame {
    /// The draw list's figures.
    pub draw: crate::tiles::DrawStats,
    /// The chunk cache's figures.
    pub cache: crate::tiles::CacheStats,
    /// The GPU pass's figures.
    pub gpu: TileFrameStats,
    /// CPU time of the whole frame's preparation (the plan and the uploads),
    /// microseconds.
    pub cpu_us: f64,
}

/// One recorded draw.
#[derive(Clone, Debug)]
enum Recorded {
    /// Instances of the per-frame buffer.
    Frame(std::ops::Range<u32>),
    /// Entries `range` of the indirect buffer (and of `pool_draws`), over the pool.
    Pool(std::ops::Range<u32>),
}

/// The tile/sprite renderer. Borrows the device and queue; records into a pass it is
/// given.
pub struct TileRenderer {
    pipeline: wgpu::RenderPipeline,
    bind: wgpu::BindGroup,
    globals: wgpu::Buffer,
    instances: wgpu::Buffer,
    capacity: u32,
    draws: Vec<Recorded>,
    layers: u32,
    stats: TileFrameStats,
    /// Chunk pool (`prepare_plan`) and its size in quads.
    pool: Option<(wgpu::Buffer, u64)>,
    /// Indirect draw arguments and their capacity in draws.
    indirect: Option<(wgpu::Buffer, u32)>,
    /// `(first_instance, instances)` of every pool draw (the indirect buffer's content).
    pool_draws: Vec<[u32; 4]>,
    /// `INDIRECT_FIRST_INSTANCE` is on: pool draws go out as `multi_draw_indirect`.
    multi_draw: bool,
    multi_draw_supported: bool,
    /// What the pool holds, for [`TileRenderer::prepare_scene`].
    cache: ChunkCache,
    plan: CachePlan,
}

impl TileRenderer {
    /// Upload `atlases` (RGBA8, sRGB) as one texture array and build the pipeline for
    /// `color_format` targets (with `depth_format` when the pass has depth; the tile
    /// pass neither tests nor writes it). Straight-alpha source-over blending.
    ///
    /// Errors: no atlas, an atlas whose pixels do not match its size, or atlases over
    /// the device's texture limits.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        atlases: &[Atlas],
        color_format: wgpu::TextureFormat,
        depth_format: Option<wgpu::TextureFormat>,
    ) -> Result<Self, RenderError> {
        if atlases.is_empty() {
            return Err(RenderError::Setup(
                "the tile pass needs at least one atlas".into(),
            ));
        }
        let lim = device.limits();
        let w = atlases
            .iter()
            .map(|a| a.set.image_width)
            .max()
            .unwrap_or(1)
            .max(1);
        let h = atlases
            .iter()
            .map(|a| a.set.image_height)
            .max()
            .unwrap_or(1)
            .max(1);
        let n = atlases.len() as u32;
        if w > lim.max_texture_dimension_2d
            || h > lim.max_texture_dimension_2d
            || n > lim.max_texture_array_layers
        {
            return Err(RenderError::Setup(format!(
                "{n} atlases of up to {w}x{h} exceed this device's texture limits ({} px, {} layers)",
                lim.max_texture_dimension_2d, lim.max_texture_array_layers
            )));
        }
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("terrane tile atlases"),
            size: wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: n,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba8UnormSrgb,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        for (i, a) in atlases.iter().enumerate() {
            let (aw, ah) = (a.set.image_width, a.set.image_height);
            if a.rgba.len() as u64 != aw as u64 * ah as u64 * 4 || aw == 0 || ah == 0 {
                return Err(RenderError::Setup(format!(
                    "atlas {}: {} bytes for {aw}x{ah} RGBA8",
                    a.set.name,
                    a.rgba.len()
                )));
            }
            queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &texture,
                    mip_level: 0,
                    origin: wgpu::Origin3d {
                        x: 0,
                        y: 0,
                        z: i as u32,
                    },
                    aspect: wgpu::TextureAspect::All,
                },
                a.rgba,
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(aw * 4),
                    rows_per_image: Some(ah),
                },
                wgpu::Extent3d {
                    width: aw,
                    height: ah,
                    depth_or_array_layers: 1,
                },
            );
        }
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("terrane tile globals"),
            size: std::mem::size_of::<TileGlobals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("terrane tiles"),
            entries: &[
                uniform_entry(0, wgpu::ShaderStages::VERTEX),
                texture_entry(
                    1,
                    wgpu::ShaderStages::FRAGMENT,
                    wgpu::TextureViewDimension::D2Array,
                ),
            ],
        });
        let view = texture.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });
        let bind = globals_bind_group(device, "terrane tiles", &layout, &globals, Some(&view));
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("tiles.wgsl"),
            source: wgpu::ShaderSource::Wgsl(TILES_WGSL.into()),
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("terrane tiles"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("terrane tiles"),
            layout: Some(&pl),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<TileQuad>() as u64,
                    step_mode: wgpu::VertexStepMode::Instance,
                    attributes: &wgpu::vertex_attr_array![
                        0 => Float32x2, 1 => Uint16x2, 2 => Uint16x2, 3 => Uint16x2, 4 => Float32,
                        5 => Float32x2, 6 => Float32, 7 => Unorm8x4
                    ],
                })],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleStrip,
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: depth_format.map(|format| wgpu::DepthStencilState {
                format,
                depth_write_enabled: Some(false),
                depth_compare: Some(wgpu::CompareFunction::Always),
                stencil: wgpu::StencilState::default(),
                bias: wgpu::DepthBiasState::default(),
            }),
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: color_format,
                    blend: Some(wgpu::BlendState {
                        color: wgpu::BlendComponent {
                            src_factor: wgpu::BlendFactor::SrcAlpha,
                            dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
                            operation: wgpu::BlendOperation::Add,
                        },
                        alpha: wgpu::BlendComponent {
                            src_factor: wgpu::BlendFactor::One,
                            dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
                            operation: wgpu::BlendOperation::Add,
                        },
                    }),
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let capacity = 1024;
        Ok(Self {
            pipeline,
            bind,
            globals,
            instances: Self::instance_buffer(device, capacity),
            capacity,
            draws: Vec::new(),
            layers: n,
            stats: TileFrameStats::default(),
            pool: None,
            indirect: None,
            pool_draws: Vec::new(),
            multi_draw: device
                .features()
                .contains(wgpu::Features::INDIRECT_FIRST_INSTANCE),
            multi_draw_supported: device
                .features()
                .contains(wgpu::Features::INDIRECT_FIRST_INSTANCE),
            cache: ChunkCache::default(),
            plan: CachePlan::default(),
        })
    }

    fn instance_buffer(device: &wgpu::Device, capacity: u32) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("terrane tile instances"),
            size: capacity as u64 * std::mem::size_of::<TileQuad>() as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// Draw a layer's pooled chunks with one `multi_draw_indirect` (`true`, the default
    /// where the device has `INDIRECT_FIRST_INSTANCE`) or with one draw per chunk
    /// (`false`; also what a device without the feature gets). Same pixels either way.
    pub fn set_multi_draw(&mut self, on: bool) {
        self.multi_draw = on && self.multi_draw_supported;
    }

    /// The GPU memory [`TileRenderer::prepare_scene`]'s chunk pool may use, bytes
    /// (default [`crate::tiles::DEFAULT_POOL_BYTES`], 64 MiB); chunks beyond it are drawn
    /// from the per-frame list. Starts the pool's bookkeeping over (the next frame
    /// uploads what it draws).
    pub fn set_pool_budget(&mut self, bytes: u64) {
        self.cache = ChunkCache::new(bytes);
    }

    /// Atlas layers in the texture array.
    pub fn atlas_count(&self) -> u32 {
        self.layers
    }

    /// Upload this frame's camera and quads: `batches` are drawn in order (e.g. the
    /// map's tiles, then the game's sprites), one draw call each. The instance buffer
    /// grows (doubling) when a frame needs more. `target` is the colour target's size.
    pub fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        camera: Camera2,
        target: (u32, u32),
        batches: &[&[TileQuad]],
    ) -> Result<TileFrameStats, RenderError> {
        let t0 = Instant::now();
        self.draws.clear();
        let mut bytes = self.write_globals(queue, camera, target)?;
        let total = self.write_frame(device, queue, batches, &mut bytes)?;
        self.stats = TileFrameStats {
            instances: total,
            draw_calls: self.draws.len() as u32,
            upload_bytes: bytes,
            capacity: self.capacity,
            prepare_us: t0.elapsed().as_secs_f64() * 1e6,
            pool_instances: 0,
            pool_bytes: self.pool.as_ref().map_or(0, |p| p.1 * QUAD_BYTES),
        };
        Ok(self.stats)
    }

    /// Check the camera and write the globals; returns the bytes written.
    fn write_globals(
        &self,
        queue: &wgpu::Queue,
        camera: Camera2,
        target: (u32, u32),
    ) -> Result<u64, RenderError> {
        let g = TileGlobals::new(camera, target).map_err(RenderError::Setup)?;
        queue.write_buffer(&self.globals, 0, bytemuck::bytes_of(&g));
        Ok(std::mem::size_of::<TileGlobals>() as u64)
    }

    /// Upload `batches` back to back into the per-frame buffer (growing it), one
    /// recorded draw per non-empty batch, appended to `self.draws` in order. Returns
    /// the quads written.
    fn write_frame(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        batches: &[&[TileQuad]],
        bytes: &mut u64,
    ) -> Result<u32, RenderError> {
        let total: usize = batches.iter().map(|b| b.len()).sum();
        let total = u32::try_from(total)
            .map_err(|_| RenderError::Setup("more than 2³² quads in a frame".into()))?;
        if total > self.capacity {
            self.capacity = total.next_power_of_two().max(1024);
            self.instances = Self::instance_buffer(device, self.capacity);
        }
        let mut offset = 0u32;
        for b in batches {
            if b.is_empty() {
                continue;
            }
            let data: &[u8] = bytemuck::cast_slice(b);
            queue.write_buffer(&self.instances, offset as u64 * QUAD_BYTES, data);
            *bytes += data.len() as u64;
            self.draws
                .push(Recorded::Frame(offset..offset + b.len() as u32));
            offset += b.len() as u32;
        }
        Ok(total)
    }

    /// A frame of `scene` seen through `camera` (the view is the target's world
    /// rectangle) at `time_ms`, with `extra` batches over it: the scene's tile-layer
    /// chunks come from this renderer's pool (see [`TileRenderer::prepare_plan`]), built
    /// and uploaded only when they first become visible or change. The renderer keeps
    /// the [`ChunkCache`] that goes with its pool. Returns the frame's draw-list and
    /// cache figures with the GPU pass's.
    #[allow(clippy::too_many_arguments)]
    pub fn prepare_scene(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        camera: Camera2,
        target: (u32, u32),
        scene: &mut TileScene,
        time_ms: u64,
        extra: &[&[TileQuad]],
    ) -> Result<SceneFrame, RenderError> {
        let t0 = Instant::now();
        let (w, h) = (target.0.max(1) as f32, target.1.max(1) as f32);
        let lo = glam::Vec2::new(camera.x, camera.y);
        let view = Aabb2::new(lo, lo + glam::Vec2::new(w, h) / camera.zoom);
        let mut plan = std::mem::take(&mut self.plan);
        let r = scene.prepare_cached(&mut self.cache, view, time_ms, &mut plan);
        let out = r
            .map_err(|e: SceneError| RenderError::Setup(e.to_string()))
            .and_then(|_| self.prepare_plan(device, queue, camera, target, &plan, extra));
        let frame = out.map(|gpu| SceneFrame {
            draw: plan.stats,
            cache: plan.cache,
            gpu,
            cpu_us: t0.elapsed().as_secs_f64() * 1e6,
        });
        self.plan = plan;
        frame
    }

    /// Upload what `plan` (from [`crate::tiles::TileScene::prepare_cached`] with the
    /// [`ChunkCache`] that goes with this renderer's pool: one cache per renderer, or the
    /// slots it names hold other chunks) needs this frame: its chunk uploads into the
    /// pool (grown, keeping its contents, when the plan needs more slots), its
    /// per-frame quads and then `extra` batches (e.g. the game's sprites, drawn over the
    /// map in order), and the indirect arguments of its slot draws.
    pub fn prepare_plan(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        camera: Camera2,
        target: (u32, u32),
        plan: &CachePlan,
        extra: &[&[TileQuad]],
    ) -> Result<TileFrameStats, RenderError> {
        let t0 = Instant::now();
        self.draws.clear();
        let mut bytes = self.write_globals(queue, camera, target)?;
        // The pool: grow (copying what it holds) when the plan needs more slots.
        let need = plan.pool_slots as u64 * plan.slot_quads as u64;
        let have = self.pool.as_ref().map_or(0, |p| p.1);
        if need > have {
            let cap = need.max(have * 2);
            let max = device.limits().max_buffer_size / QUAD_BYTES;
            if need > max {
                return Err(RenderError::Setup(format!(
                    "a tile pool of {need} quads is over this device's buffer limit ({max}); give the ChunkCache a smaller budget"
                )));
            }
            let cap = cap.min(max);
            let buffer = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("terrane tile chunk pool"),
                size: cap * QUAD_BYTES,
                usage: wgpu::BufferUsages::VERTEX
                    | wgpu::BufferUsages::COPY_DST
                    | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            if let Some((old, n)) = self.pool.take() {
                let mut enc = device.create_command_encoder(&Default::default());
                enc.copy_buffer_to_buffer(&old, 0, &buffer, 0, n * QUAD_BYTES);
                queue.submit([enc.finish()]);
            }
            self.pool = Some((buffer, cap));
        }
        if let Some((pool, _)) = &self.pool {
            for u in &plan.uploads {
                let q = &plan.upload_quads[u.first as usize..(u.first + u.count) as usize];
                if q.is_empty() {
                    continue;
                }
                let at = u.slot as u64 * plan.slot_quads as u64 * QUAD_BYTES;
                queue.write_buffer(pool, at, bytemuck::cast_slice(q));
                bytes += std::mem::size_of_val(q) as u64;
            }
        }
        // Draws in the plan's order; the per-frame ranges and then `extra` share the
        // per-frame buffer.
        let mut batches: Vec<&[TileQuad]> = Vec::with_capacity(plan.draws.len() + extra.len());
        let mut order = Vec::with_capacity(plan.draws.len());
        self.pool_draws.clear();
        let mut pool_instances = 0u32;
        for d in &plan.draws {
            match d {
                PlanDraw::Dynamic(r) => {
                    batches.push(&plan.dynamic[r.start as usize..r.end as usize]);
                    order.push(None);
                }
                PlanDraw::Slots(r) => {
                    let first = self.pool_draws.len() as u32;
                    for &(slot, n) in &plan.slot_draws[r.start as usize..r.end as usize] {
                        self.pool_draws.push([4, n, 0, slot * plan.slot_quads]);
                        pool_instances += n;
                    }
                    order.push(Some(first..self.pool_draws.len() as u32));
                }
            }
        }
        batches.extend_from_slice(extra);
        let frame_quads = self.write_frame(device, queue, &batches, &mut bytes)?;
        // Interleave: `write_frame` recorded the non-empty per-frame batches in order.
        let frames: Vec<Recorded> = std::mem::take(&mut self.draws);
        let mut frames = frames.into_iter();
        let mut b = 0usize;
        for o in order {
            match o {
                Some(r) => self.draws.push(Recorded::Pool(r)),
                None => {
                    if !batches[b].is_empty() {
                        self.draws
                            .push(frames.next().expect("one per non-empty batch"));
                    }
                    b += 1;
                }
            }
        }
        self.draws.extend(frames);
        // Indirect arguments.
        if !self.pool_draws.is_empty() && self.multi_draw {
            let n = self.pool_draws.len() as u32;
            if self.indirect.as_ref().is_none_or(|i| i.1 < n) {
                let cap = n.next_power_of_two().max(64);
                self.indirect = Some((
                    device.create_buffer(&wgpu::BufferDescriptor {
                        label: Some("terrane tile indirect draws"),
                        size: cap as u64 * 16,
                        usage: wgpu::BufferUsages::INDIRECT | wgpu::BufferUsages::COPY_DST,
                        mapped_at_creation: false,
                    }),
                    cap,
                ));
            }
            let (buf, _) = self.indirect.as_ref().expect("made above");
            let args: &[u8] = bytemuck::cast_slice(&self.pool_draws);
            queue.write_buffer(buf, 0, args);
            bytes += args.len() as u64;
        }
        let draw_calls = self
            .draws
            .iter()
            .map(|d| match d {
                Recorded::Frame(_) => 1,
                Recorded::Pool(r) if self.multi_draw => (!r.is_empty()) as u32,
                Recorded::Pool(r) => r.len() as u32,
            })
            .sum();
        self.stats = TileFrameStats {
            instances: frame_quads + pool_instances,
            draw_calls,
            upload_bytes: bytes,
            capacity: self.capacity,
            prepare_us: t0.elapsed().as_secs_f64() * 1e6,
            pool_instances,
            pool_bytes: self.pool.as_ref().map_or(0, |p| p.1 * QUAD_BYTES),
        };
        Ok(self.stats)
    }

    /// Record the prepared batches into `pass`.
    pub fn render(&self, pass: &mut wgpu::RenderPass<'_>) {
        if self.draws.is_empty() {
            return;
        }
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind, &[]);
        let mut on_pool = None;
        for d in &self.draws {
            match d {
                Recorded::Frame(r) => {
                    if on_pool != Some(false) {
                        pass.set_vertex_buffer(0, self.instances.slice(..));
                        on_pool = Some(false);
                    }
                    pass.draw(0..4, r.clone());
                }
                Recorded::Pool(r) => {
                    let Some((pool, _)) = &self.pool else {
                        continue;
                    };
                    if r.is_empty() {
                        continue;
                    }
                    if on_pool != Some(true) {
                        pass.set_vertex_buffer(0, pool.slice(..));
                        on_pool = Some(true);
                    }
                    match (&self.indirect, self.multi_draw) {
                        (Some((buf, _)), true) => {
                            pass.multi_draw_indirect(buf, r.start as u64 * 16, r.len() as u32)
                        }
                        _ => {
                            for a in &self.pool_draws[r.start as usize..r.end as usize] {
                                pass.draw(0..4, a[3]..a[3] + a[1]);
                            }
                        }
                    }
                }
            }
        }
    }

    /// Stats of the last `prepare`.
    pub fn stats(&self) -> TileFrameStats {
        self.stats
    }
}
