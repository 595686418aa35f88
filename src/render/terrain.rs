//! The terrain pass: a quarter-patch grid mesh instanced once per drawn quadrant of
//! every selected node, heights read from a texture, CDLOD morphing in the shader; a
//! wireframe overlay from a line index buffer; debug lines.

use super::pass::{globals_bind_group, texture_entry, uniform_entry};
use super::RenderError;
use crate::camera::Camera;
use crate::debug::DebugLine;
use crate::heightfield::{Heightfield, SampleRect};
use crate::terrain::LodSelection;
use bytemuck::{Pod, Zeroable};
use glam::{DVec3, Vec3};
use std::time::Instant;
use wgpu::util::DeviceExt;

/// WGSL of the terrain pass (`shaders/terrain.wgsl`).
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
    /// Unit vector towards the sun, terrain-local (default from the upper south-west).
    pub light_dir: Vec3,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            mode: ShadeMode::Shaded,
            wireframe: false,
            morph: true,
            light_dir: Vec3::new(-0.4, 0.8, 0.45).normalize(),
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
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Globals {
    view_proj: [[f32; 4]; 4],
    camera: [f32; 4],
    light: [f32; 4],
    params: [f32; 4],
    dims: [u32; 4],
}

/// One drawn node quadrant (32 bytes, matching `VsIn` in terrain.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable, Debug, PartialEq)]
struct Instance {
    node_sample: [u32; 2],
    quadrant: [u32; 2],
    morph: [f32; 2],
    level: u32,
    _pad: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct LineVertex {
    pos: [f32; 3],
    color: [f32; 4],
}

/// The quarter-patch mesh: `(n+1)²` grid vertices, triangles split along the
/// `(x, z)–(x+1, z+1)` diagonal like the heightfield, and the triangle edges as lines.
fn quarter_patch(n: u32) -> (Vec<[u32; 2]>, Vec<u32>, Vec<u32>) {
    let v = |x: u32, z: u32| z * (n + 1) + x;
    let verts = (0..=n).flat_map(|z| (0..=n).map(move |x| [x, z])).collect();
    let mut tris = Vec::with_capacity(6 * (n * n) as usize);
    let mut lines = Vec::new();
    for z in 0..n {
        for x in 0..n {
            let (a, b, c, d) = (v(x, z), v(x + 1, z), v(x, z + 1), v(x + 1, z + 1));
            tris.extend_from_slice(&[a, d, b, a, c, d]);
            lines.extend_from_slice(&[a, b, a, c, a, d]);
        }
    }
    for i in 0..n {
        lines.extend_from_slice(&[v(n, i), v(n, i + 1), v(i, n), v(i + 1, n)]);
    }
    (verts, tris, lines)
}

/// The terrain renderer. It borrows a `Device` and `Queue` and draws into a render pass
/// it is given (colour + depth of the formats passed to [`TerrainRenderer::new`]), so a
/// window, an offscreen target, the tests and an embedding game share one code path.
///
/// Lifecycle: [`new`](Self::new) once; [`update_heights`](Self::update_heights) after an
/// edit (uploads only the changed rectangle); each frame [`prepare`](Self::prepare) with
/// the camera and the selection, then [`render`](Self::render) into a pass.
pub struct TerrainRenderer {
    terrain_fill: wgpu::RenderPipeline,
    terrain_wire: wgpu::RenderPipeline,
    lines_pipeline: wgpu::RenderPipeline,
    globals: wgpu::Buffer,
    terrain_bind: wgpu::BindGroup,
    lines_bind: wgpu::BindGroup,
    heights: wgpu::Texture,
    grid_vertices: wgpu::Buffer,
    tri_indices: wgpu::Buffer,
    line_indices: wgpu::Buffer,
    tri_count: u32,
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

impl TerrainRenderer {
    /// Set up pipelines, the patch mesh and the height texture for `hf` drawn with
    /// `leaf_size`-cell nodes (the terrain's quadtree leaf size), into targets of
    /// `color_format` and `depth_format`.
    ///
    /// Errors: a heightfield larger than the device's 2D texture limit, a leaf size
    /// that is not a power of two ≥ 2.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        color_format: wgpu::TextureFormat,
        depth_format: wgpu::TextureFormat,
        hf: &Heightfield,
        leaf_size: u32,
    ) -> Result<Self, RenderError> {
        if !(leaf_size >= 2 && leaf_size.is_power_of_two()) {
            return Err(RenderError::Setup(format!(
                "leaf size {leaf_size} must be a power of two >= 2"
            )));
        }
        let max = device.limits().max_texture_dimension_2d;
        if hf.width() > max || hf.depth() > max {
            return Err(RenderError::TooLarge {
                width: hf.width(),
                depth: hf.depth(),
                max,
            });
        }
        let heights = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("terrane heights"),
            size: wgpu::Extent3d {
                width: hf.width(),
                height: hf.depth(),
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::R32Float,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("terrane globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let vf = wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT;
        let terrain_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("terrane terrain"),
            entries: &[
                uniform_entry(0, vf),
                texture_entry(
                    1,
                    wgpu::ShaderStages::VERTEX,
                    wgpu::TextureViewDimension::D2,
                ),
            ],
        });
        let lines_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("terrane lines"),
            entries: &[uniform_entry(0, wgpu::ShaderStages::VERTEX)],
        });
        let view = heights.create_view(&wgpu::TextureViewDescriptor::default());
        let terrain_bind = globals_bind_group(
            device,
            "terrane terrain",
            &terrain_layout,
            &globals,
            Some(&view),
        );
        let lines_bind = globals_bind_group(device, "terrane lines", &lines_layout, &globals, None);
        let terrain_shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("terrain.wgsl"),
            source: wgpu::ShaderSource::Wgsl(TERRAIN_WGSL.into()),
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
            attributes: &wgpu::vertex_attr_array![1 => Uint32x2, 2 => Uint32x2, 3 => Float32x2, 4 => Uint32],
        };
        let depth = |write: bool, bias: wgpu::DepthBiasState| wgpu::DepthStencilState {
            format: depth_format,
            depth_write_enabled: Some(write),
            depth_compare: Some(wgpu::CompareFunction::LessEqual),
            stencil: wgpu::StencilState::default(),
            bias,
        };
        let terrain_pipeline = |topology, vs: &str, fs: &str, depth_state| {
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
                    targets: &[Some(color_format.into())],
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
        );
        // `vs_wire` pulls lines towards the camera a little so they win over the fill.
        let terrain_wire = terrain_pipeline(
            wgpu::PrimitiveTopology::LineList,
            "vs_wire",
            "fs_wire",
            depth(false, wgpu::DepthBiasState::default()),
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
        let (verts, tris, lines) = quarter_patch(leaf_size / 2);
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
        let mut r = Self {
            terrain_fill,
            terrain_wire,
            lines_pipeline,
            globals,
            terrain_bind,
            lines_bind,
            heights,
            grid_vertices,
            tri_indices,
            line_indices,
            tri_count: tris.len() as u32,
            line_index_count: lines.len() as u32,
            instances: make_instances(1024),
            instance_capacity: 1024,
            instance_data: Vec::new(),
            line_buffer,
            line_capacity: 64,
            line_data: Vec::new(),
            dims: [hf.width(), hf.depth()],
            spacing: hf.spacing(),
            origin: hf.origin(),
            leaf_size,
            height_range: hf.height_range(),
            settings: RenderSettings::default(),
            frame: FrameStats::default(),
        };
        r.update_heights(queue, hf, hf.full_rect())?;
        Ok(r)
    }

    /// Upload the samples of `rect` (e.g. what a brush changed) from `hf`, which must
    /// have the size the renderer was made for. Only that rectangle is written.
    pub fn update_heights(
        &mut self,
        queue: &wgpu::Queue,
        hf: &Heightfield,
        rect: SampleRect,
    ) -> Result<u64, RenderError> {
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
        let w = x1 - rect.x0 + 1;
        let mut data = Vec::with_capacity(w as usize * (z1 - rect.z0 + 1) as usize * 4);
        for z in rect.z0..=z1 {
            let row = &hf.row(z)[rect.x0 as usize..=x1 as usize];
            data.extend_from_slice(bytemuck::cast_slice(row));
        }
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &self.heights,
                mip_level: 0,
                origin: wgpu::Origin3d {
                    x: rect.x0,
                    y: rect.z0,
                    z: 0,
                },
                aspect: wgpu::TextureAspect::All,
            },
            &data,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(w * 4),
                rows_per_image: None,
            },
            wgpu::Extent3d {
                width: w,
                height: z1 - rect.z0 + 1,
                depth_or_array_layers: 1,
            },
        );
        let (lo, hi) = hf.height_range();
        self.height_range = (lo, hi);
        Ok(data.len() as u64)
    }

    /// Build this frame's instances (one per drawn quadrant of every selected node),
    /// upload them, the globals and `lines`, and return the frame's stats. `camera` is
    /// the one the selection was made for (or any other, e.g. a detached debug camera).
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
        let half = self.leaf_size / 2;
        self.instance_data.clear();
        for n in &selection.nodes {
            let node_sample = [
                (n.min_xz[0] / self.spacing).round() as u32,
                (n.min_xz[1] / self.spacing).round() as u32,
            ];
            for q in 0..4u32 {
                if n.quadrants & (1 << q) == 0 {
                    continue;
                }
                self.instance_data.push(Instance {
                    node_sample,
                    quadrant: [(q & 1) * half, (q >> 1) * half],
                    morph: if n.morph[0].is_finite() {
                        n.morph
                    } else {
                        [f32::MAX, f32::MAX]
                    },
                    level: n.id.level as u32,
                    _pad: 0,
                });
            }
        }
        let mut upload = 0u64;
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
                0,
            ],
        };
        queue.write_buffer(&self.globals, 0, bytemuck::bytes_of(&globals));
        upload += std::mem::size_of::<Globals>() as u64;
        let instances = self.instance_data.len() as u32;
        self.frame = FrameStats {
            instances,
            draw_calls: (instances > 0) as u32 * (1 + settings.wireframe as u32)
                + (!self.line_data.is_empty()) as u32,
            triangles: instances as u64 * (self.tri_count / 3) as u64,
            upload_bytes: upload,
            prepare_us: t0.elapsed().as_secs_f64() * 1e6,
        };
        self.frame
    }

    /// Record the terrain (one instanced draw, plus one for the wireframe) and the
    /// debug lines into `pass`, as prepared by the last [`prepare`](Self::prepare).
    pub fn render(&self, pass: &mut wgpu::RenderPass<'_>) {
        let n = self.instance_data.len() as u32;
        if n > 0 {
            pass.set_bind_group(0, &self.terrain_bind, &[]);
            pass.set_vertex_buffer(0, self.grid_vertices.slice(..));
            pass.set_vertex_buffer(1, self.instances.slice(..));
            pass.set_pipeline(&self.terrain_fill);
            pass.set_index_buffer(self.tri_indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..self.tri_count, 0, 0..n);
            if self.settings.wireframe {
                pass.set_pipeline(&self.terrain_wire);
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

    /// The last frame's stats.
    pub fn frame_stats(&self) -> FrameStats {
        self.frame
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quarter_patch_mesh() {
        for n in [1u32, 2, 8, 16] {
            let (v, t, l) = quarter_patch(n);
            assert_eq!(v.len() as u32, (n + 1) * (n + 1));
            assert_eq!(t.len() as u32, 6 * n * n);
            // Edges: 3 per quad plus the far borders; each drawn once.
            assert_eq!(l.len() as u32, 2 * (3 * n * n + 2 * n));
            let mut edges: Vec<(u32, u32)> = l
                .chunks(2)
                .map(|e| (e[0].min(e[1]), e[0].max(e[1])))
                .collect();
            edges.sort_unstable();
            let before = edges.len();
            edges.dedup();
            assert_eq!(edges.len(), before, "n = {n}: an edge twice");
            assert!(t.iter().chain(&l).all(|&i| (i as usize) < v.len()));
        }
    }
}
