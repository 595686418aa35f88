//! The props pass: the procedural meshes of every prop type at two levels of detail and
//! a billboard, drawn instanced from the culled lists of [`PropField::cull`]: one draw
//! call per non-empty (type, LOD) list, one instance buffer for all of them.
//!
//! [`PropField::cull`]: crate::props::PropField::cull

use super::look::{with_look, LookUniform};
use super::terrain::RenderSettings;
use super::RenderError;
use crate::camera::Camera;
use crate::props::{
    billboard_color, billboard_outline, prop_mesh, DrawInstance, PropDrawList, PropType,
};
use bytemuck::{Pod, Zeroable};
use glam::DVec3;
use std::time::Instant;
use wgpu::util::DeviceExt;

/// WGSL of the props pass (`shaders/props.wgsl`).
pub const PROPS_WGSL: &str = include_str!("../../shaders/props.wgsl");

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Globals {
    view_proj: [[f32; 4]; 4],
    camera: [f32; 4],
    light: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Vertex {
    pos: [f32; 3],
    normal: [f32; 3],
    color: [f32; 3],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Inst {
    at: [f32; 3],
    yaw: f32,
    scale: f32,
}

/// What a frame of the props pass drew.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct PropFrameStats {
    /// Draw calls (one per non-empty (type, LOD) list).
    pub draw_calls: u32,
    /// Instances drawn, per LOD (mesh, simplified, billboard).
    pub instances: [u32; 3],
    /// Triangles submitted.
    pub triangles: u64,
    /// Bytes written to the instance buffer.
    pub upload_bytes: u64,
    /// CPU time of `prepare`, microseconds.
    pub prepare_us: f64,
}

/// The GPU side of the props: vertex buffers per (type, LOD), one instance buffer.
pub struct PropRenderer {
    mesh_pipeline: wgpu::RenderPipeline,
    billboard_pipeline: wgpu::RenderPipeline,
    globals: wgpu::Buffer,
    look: wgpu::Buffer,
    /// The fog's base height (m): the terrain's lowest, as the terrain pass uses.
    fog_base: f32,
    bind: wgpu::BindGroup,
    /// Per type, per LOD: the vertex buffer and its vertex count.
    meshes: Vec<[(wgpu::Buffer, u32); 3]>,
    instances: wgpu::Buffer,
    capacity: usize,
    staging: Vec<Inst>,
    /// Per draw: type, LOD, first instance, count.
    draws: Vec<(usize, usize, u32, u32)>,
    frame: PropFrameStats,
}

impl PropRenderer {
    /// Set up for `types` into targets of `color_format` and `depth_format`.
    pub fn new(
        device: &wgpu::Device,
        color_format: wgpu::TextureFormat,
        depth_format: wgpu::TextureFormat,
        types: &[PropType],
    ) -> Result<Self, RenderError> {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("terrane props"),
            entries: &[
                super::pass::uniform_entry(0, wgpu::ShaderStages::VERTEX_FRAGMENT),
                super::pass::uniform_entry(1, wgpu::ShaderStages::VERTEX_FRAGMENT),
            ],
        });
        let look = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("terrane props look"),
            size: std::mem::size_of::<LookUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("terrane props globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("terrane props"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: globals.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: look.as_entire_binding(),
                },
            ],
        });
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("props.wgsl"),
            source: wgpu::ShaderSource::Wgsl(with_look(PROPS_WGSL).into()),
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("terrane props"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let vertex_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x3],
        };
        let instance_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Inst>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &wgpu::vertex_attr_array![3 => Float32x3, 4 => Float32, 5 => Float32],
        };
        let pipeline = |vs: &str, cull: Option<wgpu::Face>| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(vs),
                layout: Some(&pl),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers: &[Some(vertex_layout.clone()), Some(instance_layout.clone())],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    cull_mode: cull,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: depth_format,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::LessEqual),
                    stencil: wgpu::StencilState::default(),
                    bias: wgpu::DepthBiasState::default(),
                }),
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some("fs_main"),
                    compilation_options: Default::default(),
                    targets: &[Some(color_format.into())],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let mesh_pipeline = pipeline("vs_mesh", Some(wgpu::Face::Back));
        let billboard_pipeline = pipeline("vs_billboard", None);
        let upload = |label: &str, v: &[Vertex]| {
            (
                device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(label),
                    contents: bytemuck::cast_slice(v),
                    usage: wgpu::BufferUsages::VERTEX,
                }),
                v.len() as u32,
            )
        };
        let meshes = types
            .iter()
            .map(|t| {
                let mesh = |lod| {
                    let m = prop_mesh(t.shape, lod);
                    let v: Vec<Vertex> = (0..m.positions.len())
                        .map(|i| Vertex {
                            pos: m.positions[i],
                            normal: m.normals[i],
                            color: m.colors[i],
                        })
                        .collect();
                    upload("terrane prop mesh", &v)
                };
                let color = billboard_color(t.shape);
                let quad: Vec<Vertex> = billboard_outline(t.shape)
                    .iter()
                    .map(|&[x, y]| Vertex {
                        pos: [x, y, 0.0],
                        normal: [0.0, 0.0, 1.0],
                        color,
                    })
                    .collect();
                [mesh(0), mesh(1), upload("terrane prop billboard", &quad)]
            })
            .collect();
        let capacity = 1024;
        Ok(Self {
            mesh_pipeline,
            billboard_pipeline,
            globals,
            look,
            fog_base: 0.0,
            bind,
            meshes,
            instances: Self::instance_buffer(device, capacity),
            capacity,
            staging: Vec::new(),
            draws: Vec::new(),
            frame: PropFrameStats::default(),
        })
    }

    fn instance_buffer(device: &wgpu::Device, n: usize) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("terrane prop instances"),
            size: (n * std::mem::size_of::<Inst>()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// Upload this frame's lists (terrain-local positions; the terrain's `origin`
    /// makes the view matrix, as for the terrain pass).
    pub fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        camera: &Camera,
        origin: DVec3,
        settings: &RenderSettings,
        lists: &PropDrawList,
    ) -> PropFrameStats {
        let t0 = Instant::now();
        self.staging.clear();
        self.draws.clear();
        let mut st = PropFrameStats::default();
        for (kind, per_lod) in lists.lists.iter().enumerate().take(self.meshes.len()) {
            for (lod, list) in per_lod.iter().enumerate() {
                if list.is_empty() {
                    continue;
                }
                let first = self.staging.len() as u32;
                self.staging
                    .extend(list.iter().map(|d: &DrawInstance| Inst {
                        at: d.pos,
                        yaw: d.yaw,
                        scale: d.scale,
                    }));
                self.draws.push((kind, lod, first, list.len() as u32));
                st.instances[lod] += list.len() as u32;
                st.triangles += list.len() as u64 * (self.meshes[kind][lod].1 / 3) as u64;
            }
        }
        if self.staging.len() > self.capacity {
            self.capacity = self.staging.len().next_power_of_two();
            self.instances = Self::instance_buffer(device, self.capacity);
        }
        if !self.staging.is_empty() {
            queue.write_buffer(&self.instances, 0, bytemuck::cast_slice(&self.staging));
        }
        let g = Globals {
            view_proj: camera.view_projection(origin).to_cols_array_2d(),
            camera: camera.local_position(origin).extend(1.0).to_array(),
            light: settings
                .light_dir
                .normalize_or(glam::Vec3::Y)
                .extend(0.0)
                .to_array(),
        };
        queue.write_buffer(&self.globals, 0, bytemuck::bytes_of(&g));
        let lu = LookUniform::new(&settings.look, camera, origin, self.fog_base);
        queue.write_buffer(&self.look, 0, bytemuck::bytes_of(&lu));
        st.draw_calls = self.draws.len() as u32;
        st.upload_bytes = (self.staging.len() * std::mem::size_of::<Inst>()
            + std::mem::size_of::<Globals>()) as u64;
        st.prepare_us = t0.elapsed().as_secs_f64() * 1e6;
        self.frame = st;
        st
    }

    /// Record the prepared draws into `pass` (after the terrain: same depth buffer).
    pub fn render(&self, pass: &mut wgpu::RenderPass<'_>) {
        if self.draws.is_empty() {
            return;
        }
        pass.set_bind_group(0, &self.bind, &[]);
        pass.set_vertex_buffer(1, self.instances.slice(..));
        for &(kind, lod, first, count) in &self.draws {
            let (buf, verts) = &self.meshes[kind][lod];
            pass.set_pipeline(if lod == 2 {
                &self.billboard_pipeline
            } else {
                &self.mesh_pipeline
            });
            pass.set_vertex_buffer(0, buf.slice(..));
            pass.draw(0..*verts, first..first + count);
        }
    }

    /// The fog's base height, metres: give it the terrain pass's
    /// ([`TerrainRenderer::fog_base`](super::TerrainRenderer::fog_base)) so props and
    /// ground fade alike.
    pub fn set_fog_base(&mut self, base_m: f32) {
        self.fog_base = base_m;
    }

    /// The last frame's counts.
    pub fn frame_stats(&self) -> PropFrameStats {
        self.frame
    }
}
