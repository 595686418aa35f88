//! What both viewer modes share: a window with a wgpu surface and depth buffer, egui
//! drawn over the frame, screenshots copied from the surface, and presenting.

use super::ViewerError;
use crate::render::{color_depth_pass, write_png, Readback, RenderError, DEPTH_FORMAT};
use std::path::Path;
use std::sync::Arc;
use winit::event_loop::ActiveEventLoop;
use winit::window::Window;

pub(super) fn depth_view(device: &wgpu::Device, w: u32, h: u32) -> wgpu::TextureView {
    device
        .create_texture(&wgpu::TextureDescriptor {
            label: Some("viewer depth"),
            size: wgpu::Extent3d {
                width: w.max(1),
                height: h.max(1),
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        })
        .create_view(&Default::default())
}

/// A window, its surface (sRGB when offered), device, depth buffer and egui state.
pub(super) struct WindowGpu {
    pub window: Arc<Window>,
    pub surface: wgpu::Surface<'static>,
    pub config: wgpu::SurfaceConfiguration,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter_name: String,
    pub depth: wgpu::TextureView,
    pub egui_state: egui_winit::State,
    pub egui_renderer: egui_wgpu::Renderer,
}

impl WindowGpu {
    /// Open a `size` window titled `title` and set up the GPU for it.
    pub fn new(el: &ActiveEventLoop, title: &str, (w, h): (u32, u32)) -> Result<Self, ViewerError> {
        let attrs = Window::default_attributes()
            .with_title(title)
            .with_inner_size(winit::dpi::PhysicalSize::new(w, h));
        let window = Arc::new(
            el.create_window(attrs)
                .map_err(|e| ViewerError::Display(e.to_string()))?,
        );
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle());
        let surface = instance
            .create_surface(window.clone())
            .map_err(|e| RenderError::Device(format!("cannot create a window surface: {e}")))?;
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: Some(&surface),
            apply_limit_buckets: false,
        }))
        .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let adapter_name = format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type);
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("terrane viewer"),
            required_features: crate::render::OPTIONAL_FEATURES & adapter.features(),
            required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        let size = window.inner_size();
        let mut config = surface
            .get_default_config(&adapter, size.width.max(1), size.height.max(1))
            .ok_or_else(|| {
                RenderError::Device("the window surface is not supported by the adapter".into())
            })?;
        let caps = surface.get_capabilities(&adapter);
        if let Some(f) = caps.formats.iter().find(|f| f.is_srgb()) {
            config.format = *f;
        }
        // Screenshots copy the frame out of the surface texture when the surface allows.
        if caps.usages.contains(wgpu::TextureUsages::COPY_SRC) {
            config.usage |= wgpu::TextureUsages::COPY_SRC;
        }
        config.present_mode = wgpu::PresentMode::AutoVsync;
        surface.configure(&device, &config);
        let egui_ctx = egui::Context::default();
        let egui_state = egui_winit::State::new(
            egui_ctx,
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            Some(device.limits().max_texture_dimension_2d as usize),
        );
        let egui_renderer = egui_wgpu::Renderer::new(
            &device,
            config.format,
            egui_wgpu::RendererOptions::default(),
        );
        Ok(Self {
            depth: depth_view(&device, config.width, config.height),
            window,
            surface,
            config,
            device,
            queue,
            adapter_name,
            egui_state,
            egui_renderer,
        })
    }

    /// Follow a window resize (ignores zero sizes).
    pub fn resize(&mut self, w: u32, h: u32) {
        if w > 0 && h > 0 {
            self.config.width = w;
            self.config.height = h;
            self.surface.configure(&self.device, &self.config);
            self.depth = depth_view(&self.device, w, h);
        }
    }

    /// The next surface texture, or `None` (after reconfiguring) when there is none now.
    pub fn acquire(&mut self) -> Option<wgpu::SurfaceTexture> {
        match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => Some(t),
            _ => {
                self.surface.configure(&self.device, &self.config);
                None
            }
        }
    }

    /// A pass over `view` that clears colour and depth, for the scene.
    pub fn scene_pass<'e>(
        &self,
        enc: &'e mut wgpu::CommandEncoder,
        view: &wgpu::TextureView,
        clear: wgpu::Color,
    ) -> wgpu::RenderPass<'e> {
        color_depth_pass(enc, "scene", view, Some(&self.depth), Some(clear), None)
    }

    /// Run `ui` and draw egui over `view` (keeping what is there). Returns the command
    /// buffers egui's callbacks need submitted before `enc`.
    pub fn egui_pass(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        view: &wgpu::TextureView,
        ui: impl FnMut(&egui::Context),
    ) -> Vec<wgpu::CommandBuffer> {
        let raw = self.egui_state.take_egui_input(&self.window);
        let ctx = self.egui_state.egui_ctx().clone();
        let mut out = ctx.run_pass(raw, ui);
        self.egui_state
            .handle_platform_output(&self.window, out.platform_output);
        let jobs = ctx.tessellate(out.shapes, out.pixels_per_point);
        for (id, deltas) in &out.textures_delta.set {
            for delta in deltas {
                self.egui_renderer
                    .update_texture(&self.device, &self.queue, *id, delta);
            }
        }
        let sd = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [self.config.width, self.config.height],
            pixels_per_point: out.pixels_per_point,
        };
        let extra = self
            .egui_renderer
            .update_buffers(&self.device, &self.queue, enc, &jobs, &sd);
        {
            let mut pass = color_depth_pass(enc, "egui", view, None, None, None).forget_lifetime();
            self.egui_renderer.render(&mut pass, &jobs, &sd);
        }
        for id in &out.textures_delta.free {
            self.egui_renderer.free_texture(id);
        }
        // Applied above; egui checks (in debug builds) that deltas are not dropped.
        out.textures_delta.clear();
        extra
    }

    /// Submit `extra` then `enc`; when `shot` is given, copy the frame to that PNG
    /// first. Presents the frame. Returns the screenshot's share of pixels drawn over
    /// the sky (alpha above 0: the sky pass and [`crate::render::CLEAR_COLOR`] write 0),
    /// when one was taken.
    pub fn submit_and_present(
        &mut self,
        mut enc: wgpu::CommandEncoder,
        extra: Vec<wgpu::CommandBuffer>,
        surface_tex: wgpu::SurfaceTexture,
        shot: Option<&Path>,
    ) -> Result<Option<f64>, RenderError> {
        let (w, h) = (self.config.width, self.config.height);
        let rb = shot.map(|_| {
            // Screenshots copy the surface texture, which needs COPY_SRC on the surface.
            self.config
                .usage
                .contains(wgpu::TextureUsages::COPY_SRC)
                .then(|| Readback::encode(&self.device, &mut enc, &surface_tex.texture, w, h))
        });
        self.queue.submit(extra.into_iter().chain([enc.finish()]));
        let mut result = Ok(None);
        if let (Some(rb), Some(path)) = (rb, shot) {
            let bgra = matches!(
                self.config.format,
                wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
            );
            result = rb
                .ok_or_else(|| {
                    RenderError::Readback(
                        "this window surface cannot be copied from; use `terrane render`".into(),
                    )
                })
                .and_then(|rb| rb.read(&self.device, bgra))
                .and_then(|mut rgba| {
                    // The sky (and the clear colour) have alpha 0: count what is drawn
                    // over them, then write an opaque picture.
                    let cover = crate::render::opaque(&mut rgba);
                    write_png(path, &rgba, w, h)?;
                    Ok(Some(cover))
                });
        }
        self.queue.present(surface_tex);
        result
    }
}
