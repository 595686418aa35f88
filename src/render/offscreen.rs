//! A headless GPU context and an offscreen colour + depth target with readback.

use super::readback::Readback;
use super::RenderError;

/// Colour format of [`OffscreenTarget`] (what PNGs are read back from).
pub const OFFSCREEN_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
/// Depth format the renderer's pipelines expect in this crate's targets.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// An adapter, device and queue without a window.
pub struct GpuContext {
    /// The adapter in use.
    pub adapter: wgpu::Adapter,
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
}

/// Features Terrane's passes use when the device has them, requested by
/// [`GpuContext::headless`] and the viewer: `INDIRECT_FIRST_INSTANCE` lets the tile
/// pass draw a layer's cached chunks with one `multi_draw_indirect` (one draw per
/// chunk without it).
pub const OPTIONAL_FEATURES: wgpu::Features = wgpu::Features::INDIRECT_FIRST_INSTANCE;

impl GpuContext {
    /// A device on the first adapter that works headless; `prefer_software` asks for a
    /// CPU adapter (lavapipe) first, so tests pick the same one everywhere. Features the
    /// passes use when present ([`OPTIONAL_FEATURES`]) are enabled where the adapter has
    /// them.
    ///
    /// Errors: no adapter at all (the message says what to install), or no device.
    pub fn headless(prefer_software: bool) -> Result<Self, RenderError> {
        Self::headless_with(prefer_software, wgpu::Features::empty())
    }

    /// As [`GpuContext::headless`], also enabling those of `optional` the adapter has
    /// (e.g. `TIMESTAMP_QUERY` for GPU timings).
    pub fn headless_with(
        prefer_software: bool,
        optional: wgpu::Features,
    ) -> Result<Self, RenderError> {
        // Vulkan / Metal / DX12 first; GL only when none of those has an adapter (its EGL
        // probing is noisy on machines without a display).
        let mut adapters = Vec::new();
        for backends in [wgpu::Backends::PRIMARY, wgpu::Backends::GL] {
            let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
            desc.backends = backends;
            let instance = wgpu::Instance::new(desc);
            adapters = pollster::block_on(instance.enumerate_adapters(backends));
            if !adapters.is_empty() {
                break;
            }
        }
        let pick = adapters
            .iter()
            .position(|a| prefer_software && a.get_info().device_type == wgpu::DeviceType::Cpu)
            .or_else(|| {
                adapters
                    .iter()
                    .position(|a| a.get_info().device_type != wgpu::DeviceType::Cpu)
            })
            .or(if adapters.is_empty() { None } else { Some(0) });
        let adapter = match pick {
            Some(i) => adapters.into_iter().nth(i).expect("index from position"),
            None => {
                return Err(RenderError::NoAdapter(
                    "wgpu found no Vulkan, GL, Metal or DX12 adapter".into(),
                ))
            }
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("terrane"),
            required_features: (optional | OPTIONAL_FEATURES) & adapter.features(),
            required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        Ok(Self {
            adapter,
            device,
            queue,
        })
    }

    /// "name (backend, device type)" of the adapter.
    pub fn adapter_name(&self) -> String {
        let i = self.adapter.get_info();
        format!("{} ({:?}, {:?})", i.name, i.backend, i.device_type)
    }
}

/// A colour ([`OFFSCREEN_FORMAT`]) and depth ([`DEPTH_FORMAT`]) target that can be
/// read back to RGBA8 pixels.
pub struct OffscreenTarget {
    color: wgpu::Texture,
    depth: wgpu::Texture,
    width: u32,
    height: u32,
}

impl OffscreenTarget {
    /// A `width × height` target (each 1..=the device limit).
    pub fn new(device: &wgpu::Device, width: u32, height: u32) -> Result<Self, RenderError> {
        let max = device.limits().max_texture_dimension_2d;
        if width == 0 || height == 0 || width > max || height > max {
            return Err(RenderError::Setup(format!(
                "image size {width}x{height} must be 1..={max} on each side"
            )));
        }
        let tex = |format, usage, label| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        Ok(Self {
            color: tex(
                OFFSCREEN_FORMAT,
                wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                "terrane offscreen colour",
            ),
            depth: tex(
                DEPTH_FORMAT,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
                "terrane offscreen depth",
            ),
            width,
            height,
        })
    }

    /// Size in pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Recreate the textures at a new size.
    pub fn resize(
        &mut self,
        device: &wgpu::Device,
        width: u32,
        height: u32,
    ) -> Result<(), RenderError> {
        *self = Self::new(device, width, height)?;
        Ok(())
    }

    /// Encode a pass that clears to `clear` (linear RGB) and lets `draw` record into it.
    pub fn render_pass(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        clear: wgpu::Color,
        draw: impl FnOnce(&mut wgpu::RenderPass<'_>),
    ) {
        self.render_pass_timed(encoder, clear, None, draw)
    }

    /// [`OffscreenTarget::render_pass`] writing GPU timestamps at the pass's start and
    /// end when `timestamps` is given (needs `Features::TIMESTAMP_QUERY`).
    pub fn render_pass_timed(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        clear: wgpu::Color,
        timestamps: Option<wgpu::RenderPassTimestampWrites<'_>>,
        draw: impl FnOnce(&mut wgpu::RenderPass<'_>),
    ) {
        self.render_pass_with(encoder, Some(clear), timestamps, draw)
    }

    /// [`OffscreenTarget::render_pass_timed`] that keeps the colour already there when
    /// `clear` is `None` (a second pass over the first; depth is cleared either way).
    pub fn render_pass_with(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        clear: Option<wgpu::Color>,
        timestamps: Option<wgpu::RenderPassTimestampWrites<'_>>,
        draw: impl FnOnce(&mut wgpu::RenderPass<'_>),
    ) {
        let cv = self.color.create_view(&Default::default());
        let dv = self.depth.create_view(&Default::default());
        let mut pass = super::pass::color_depth_pass(
            encoder,
            "terrane offscreen",
            &cv,
            Some(&dv),
            clear,
            timestamps,
        );
        draw(&mut pass);
    }

    /// Copy the colour texture out: RGBA8 (sRGB), rows top to bottom, `width × 4`
    /// bytes each. The copy pads rows to wgpu's 256-byte alignment; the padding is
    /// removed here.
    pub fn read_rgba(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
    ) -> Result<Vec<u8>, RenderError> {
        let mut enc = device.create_command_encoder(&Default::default());
        let rb = Readback::encode(device, &mut enc, &self.color, self.width, self.height);
        queue.submit([enc.finish()]);
        rb.read(device, false)
    }
}
