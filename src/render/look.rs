//! The GPU half of the look: the uniform every 3D pass shares (sun, sky, fog, water,
//! switches), the material layers' texture arrays and rules, splat maps, and the sky
//! pass (one full-screen triangle behind the scene).

use super::pass::uniform_entry;
use super::RenderError;
use crate::camera::Camera;
use crate::look::{LookSettings, MaterialTextures, Materials, SplatMap};
use bytemuck::{Pod, Zeroable};
use glam::DVec3;
use wgpu::util::DeviceExt;

/// WGSL of the shared look functions (`shaders/look.wgsl`), prepended to the 3D passes.
pub const LOOK_WGSL: &str = include_str!("../../shaders/look.wgsl");
/// WGSL of the sky pass (`shaders/sky.wgsl`; needs [`LOOK_WGSL`] before it).
pub const SKY_WGSL: &str = include_str!("../../shaders/sky.wgsl");

/// `shaders/look.wgsl` followed by `src`: how every 3D pass's module is built.
pub fn with_look(src: &str) -> String {
    format!("{LOOK_WGSL}\n{src}")
}

/// The `Look` uniform of look.wgsl (144 bytes).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable, Debug, PartialEq)]
pub(crate) struct LookUniform {
    inv_view_proj: [[f32; 4]; 4],
    camera: [f32; 4],
    sun: [f32; 4],
    fog: [f32; 4],
    water: [f32; 4],
    flags: [u32; 4],
}

impl LookUniform {
    /// The uniform for `look` seen from `camera` (positions relative to `origin`);
    /// `base_height` is the fog's base (the terrain's lowest height, m).
    pub(crate) fn new(
        look: &LookSettings,
        camera: &Camera,
        origin: DVec3,
        base_height: f32,
    ) -> Self {
        let cam = camera.local_position(origin);
        let fog = look.fog.filter(|_| !look.debug);
        let water = look.water.filter(|_| !look.debug);
        Self {
            inv_view_proj: camera.view_projection(origin).inverse().to_cols_array_2d(),
            camera: [cam.x, cam.y, cam.z, look.time_s],
            sun: look
                .sun
                .direction()
                .extend((look.sky && !look.debug) as u32 as f32)
                .to_array(),
            fog: [
                fog.map_or(0.0, |f| f.density.max(0.0)),
                fog.map_or(0.0, |f| 1.0 / f.falloff_m.max(1.0)),
                base_height,
                camera.pixel_scale(),
            ],
            water: [
                water.map_or(0.0, |w| w.level_m),
                water.map_or(3.0, |w| w.clarity_m),
                water.map_or(0.0, |w| w.waves),
                water.is_some() as u32 as f32,
            ],
            flags: [
                if look.debug {
                    1
                } else {
                    2 * look.albedo as u32
                },
                look.materials as u32,
                look.shadows as u32,
                look.ao as u32,
            ],
        }
    }
}

/// The material layers on the GPU: albedo/height and normal texture arrays (one
/// layer per material layer, every mip), the rules, the splat maps and samplers,
/// uploaded from the core's [`MaterialTextures`] (as the Bevy plugin does).
pub(crate) struct MaterialGpu {
    pub(crate) uniform: wgpu::Buffer,
    pub(crate) albedo: wgpu::TextureView,
    pub(crate) normal: wgpu::TextureView,
    pub(crate) splat: wgpu::TextureView,
    pub(crate) repeat: wgpu::Sampler,
    pub(crate) clamp: wgpu::Sampler,
    /// GPU memory of the textures, bytes.
    pub(crate) bytes: u64,
    /// Milliseconds the textures took to generate (or load) and upload.
    pub(crate) build_ms: f64,
    /// The textures' source data (its rules may change without new textures).
    textures: MaterialTextures,
}

impl MaterialGpu {
    /// Generate (or load) `m`'s textures and upload them with its rules; `splat` the
    /// user's weights over a terrain `extent_m` metres along X and Z.
    pub(crate) fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        m: &Materials,
        splat: Option<&SplatMap>,
        extent_m: [f32; 2],
    ) -> Result<Self, RenderError> {
        let t0 = std::time::Instant::now();
        let setup = |e: crate::look::LookError| RenderError::Setup(e.to_string());
        let t = MaterialTextures::build(m, splat, extent_m).map_err(setup)?;
        let [sw, sh] = t.splat_size;
        let max = device.limits().max_texture_dimension_2d;
        if sw > max || sh > max {
            return Err(RenderError::Setup(format!(
                "a {sw}×{sh} splat map is larger than this device's {max}-texel textures"
            )));
        }
        let u = t.uniform(m).map_err(setup)?;
        let (size, mips, layers) = (t.size, t.mips, t.layers.len() as u32);
        let make = |label: &str, format: wgpu::TextureFormat| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: size,
                    height: size,
                    depth_or_array_layers: layers,
                },
                mip_level_count: mips,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            })
        };
        let albedo = make("terrane layer albedo", wgpu::TextureFormat::Rgba8UnormSrgb);
        let normal = make("terrane layer normals", wgpu::TextureFormat::Rgba8Unorm);
        for (li, lt) in t.layers.iter().enumerate() {
            for mip in 0..mips {
                let side = t.mip_side(mip);
                let m = mip as usize;
                for (tex, data) in [(&albedo, &lt.albedo_height[m]), (&normal, &lt.normal[m])] {
                    queue.write_texture(
                        wgpu::TexelCopyTextureInfo {
                            texture: tex,
                            mip_level: mip,
                            origin: wgpu::Origin3d {
                                x: 0,
                                y: 0,
                                z: li as u32,
                            },
                            aspect: wgpu::TextureAspect::All,
                        },
                        bytemuck::cast_slice(data),
                        wgpu::TexelCopyBufferLayout {
                            offset: 0,
                            bytes_per_row: Some(side * 4),
                            rows_per_image: None,
                        },
                        wgpu::Extent3d {
                            width: side,
                            height: side,
                            depth_or_array_layers: 1,
                        },
                    );
                }
            }
        }
        let splat_tex = device.create_texture_with_data(
            queue,
            &wgpu::TextureDescriptor {
                label: Some("terrane splat maps"),
                size: wgpu::Extent3d {
                    width: sw,
                    height: sh,
                    depth_or_array_layers: t.splat_images.len() as u32,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: wgpu::TextureFormat::Rgba8Unorm,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            },
            wgpu::util::TextureDataOrder::LayerMajor,
            bytemuck::cast_slice(&t.splat_images.concat()),
        );
        let array = |t: &wgpu::Texture| {
            t.create_view(&wgpu::TextureViewDescriptor {
                dimension: Some(wgpu::TextureViewDimension::D2Array),
                ..Default::default()
            })
        };
        let repeat = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("terrane layers"),
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::Repeat,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Linear,
            ..Default::default()
        });
        let clamp = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("terrane splat"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("terrane materials"),
            contents: bytemuck::bytes_of(&u),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        Ok(Self {
            uniform,
            albedo: array(&albedo),
            normal: array(&normal),
            splat: array(&splat_tex),
            repeat,
            clamp,
            bytes: t.bytes(),
            build_ms: t0.elapsed().as_secs_f64() * 1e3,
            textures: t,
        })
    }

    /// Write `m`'s rules into the uniform, keeping the textures. Errors: `m`'s layers
    /// differ in source, number, seed or texture size from what the textures were
    /// made from, or its rules are invalid.
    pub(crate) fn update_rules(
        &mut self,
        queue: &wgpu::Queue,
        m: &Materials,
    ) -> Result<(), RenderError> {
        let u = self
            .textures
            .uniform(m)
            .map_err(|e| RenderError::Setup(format!("set_rules: {e} (use set_materials)")))?;
        queue.write_buffer(&self.uniform, 0, bytemuck::bytes_of(&u));
        Ok(())
    }
}

/// The sky pass: a full-screen triangle drawn first, no depth test or write.
pub(crate) struct SkyPass {
    pipeline: wgpu::RenderPipeline,
    bind: wgpu::BindGroup,
}

impl SkyPass {
    /// A sky pass reading the look uniform `look` into targets of `color_format` (and a
    /// depth attachment of `depth_format`, untouched).
    pub(crate) fn new(
        device: &wgpu::Device,
        color_format: wgpu::TextureFormat,
        depth_format: wgpu::TextureFormat,
        look: &wgpu::Buffer,
    ) -> Self {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("terrane sky"),
            entries: &[uniform_entry(0, wgpu::ShaderStages::FRAGMENT)],
        });
        let bind = super::pass::globals_bind_group(device, "terrane sky", &layout, look, None);
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("sky.wgsl"),
            source: wgpu::ShaderSource::Wgsl(with_look(SKY_WGSL).into()),
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("terrane sky"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("terrane sky"),
            layout: Some(&pl),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_sky"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                format: depth_format,
                depth_write_enabled: Some(false),
                depth_compare: Some(wgpu::CompareFunction::Always),
                stencil: wgpu::StencilState::default(),
                bias: wgpu::DepthBiasState::default(),
            }),
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_sky"),
                compilation_options: Default::default(),
                targets: &[Some(color_format.into())],
            }),
            multiview_mask: None,
            cache: None,
        });
        Self { pipeline, bind }
    }

    /// Draw the sky into `pass` (first, before the scene).
    pub(crate) fn render(&self, pass: &mut wgpu::RenderPass<'_>) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind, &[]);
        pass.draw(0..3, 0..1);
    }
}
