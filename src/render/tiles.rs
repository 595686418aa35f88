//! The GPU 2D pass (feature `gpu`): tile and sprite quads ([`TileQuad`]) drawn as
//! instances of one 4-vertex strip, atlases in one texture array (one layer per
//! tileset, padded to the largest). Each frame's list is uploaded in one write; tiles
//! and sprites are separate draw calls over it (batches drawn in order).

use super::pass::{globals_bind_group, texture_entry, uniform_entry};
use super::RenderError;
use crate::tiles::{Atlas, TileQuad};
use bytemuck::{Pod, Zeroable};
use std::time::Instant;

/// WGSL of the tile pass (`shaders/tiles.wgsl`).
pub const TILES_WGSL: &str = include_str!("../../shaders/tiles.wgsl");

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Globals {
    origin: [f32; 2],
    zoom: f32,
    _pad: f32,
    target: [f32; 2],
    _pad2: [f32; 2],
}

// SAFETY: TileQuad is repr(C), 40 bytes of f32/u16/u8 fields with no padding
// (8 + 4 + 4 + 2 + 2 + 4 + 8 + 4 + 4, checked below), and every bit pattern is a valid
// value.
unsafe impl Zeroable for TileQuad {}
unsafe impl Pod for TileQuad {}
const _: () = assert!(std::mem::size_of::<TileQuad>() == 40);

/// The GPU pass's 2D camera: the tile engine's one view type, [`View2`] (any zoom
/// > 0 here).
pub type Camera2 = crate::tiles::View2;

/// What the last [`TileRenderer::prepare`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct TileFrameStats {
    /// Quads (instances) uploaded.
    pub instances: u32,
    /// Draw calls (one per non-empty batch).
    pub draw_calls: u32,
    /// Bytes written to the instance and uniform buffers.
    pub upload_bytes: u64,
    /// Instance buffer capacity, quads (what the renderer may use before it grows).
    pub capacity: u32,
    /// CPU time of `prepare`, microseconds.
    pub prepare_us: f64,
}

/// The tile/sprite renderer. Borrows the device and queue; records into a pass it is
/// given.
pub struct TileRenderer {
    pipeline: wgpu::RenderPipeline,
    bind: wgpu::BindGroup,
    globals: wgpu::Buffer,
    instances: wgpu::Buffer,
    capacity: u32,
    batches: Vec<std::ops::Range<u32>>,
    layers: u32,
    stats: TileFrameStats,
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
            size: std::mem::size_of::<Globals>() as u64,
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
            batches: Vec::new(),
            layers: n,
            stats: TileFrameStats::default(),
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
        if !(camera.zoom > 0.0
            && camera.zoom.is_finite()
            && camera.x.is_finite()
            && camera.y.is_finite())
        {
            return Err(RenderError::Setup(format!("bad 2D camera {camera:?}")));
        }
        let total: usize = batches.iter().map(|b| b.len()).sum();
        let total = u32::try_from(total)
            .map_err(|_| RenderError::Setup("more than 2³² quads in a frame".into()))?;
        if total > self.capacity {
            self.capacity = total.next_power_of_two().max(1024);
            self.instances = Self::instance_buffer(device, self.capacity);
        }
        let g = Globals {
            origin: [camera.x, camera.y],
            zoom: camera.zoom,
            _pad: 0.0,
            target: [target.0.max(1) as f32, target.1.max(1) as f32],
            _pad2: [0.0; 2],
        };
        queue.write_buffer(&self.globals, 0, bytemuck::bytes_of(&g));
        self.batches.clear();
        let mut offset = 0u32;
        let mut bytes = std::mem::size_of::<Globals>() as u64;
        for b in batches {
            if b.is_empty() {
                continue;
            }
            let data: &[u8] = bytemuck::cast_slice(b);
            queue.write_buffer(
                &self.instances,
                offset as u64 * std::mem::size_of::<TileQuad>() as u64,
                data,
            );
            bytes += data.len() as u64;
            self.batches.push(offset..offset + b.len() as u32);
            offset += b.len() as u32;
        }
        self.stats = TileFrameStats {
            instances: total,
            draw_calls: self.batches.len() as u32,
            upload_bytes: bytes,
            capacity: self.capacity,
            prepare_us: t0.elapsed().as_secs_f64() * 1e6,
        };
        Ok(self.stats)
    }

    /// Record the prepared batches into `pass`.
    pub fn render(&self, pass: &mut wgpu::RenderPass<'_>) {
        if self.batches.is_empty() {
            return;
        }
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind, &[]);
        pass.set_vertex_buffer(0, self.instances.slice(..));
        for r in &self.batches {
            pass.draw(0..4, r.clone());
        }
    }

    /// Stats of the last `prepare`.
    pub fn stats(&self) -> TileFrameStats {
        self.stats
    }
}
