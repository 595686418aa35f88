//! The interactive viewer (feature `viewer`): a winit window with the terrain renderer
//! and the egui "Budgets" panel; fly and orbit cameras, mouse picking, brush editing,
//! freezing the selection, F12 screenshots, and a fixed-frame mode for automation.

mod camera_control;

use crate::camera::Camera;
use crate::debug::{frustum_lines, node_box_lines, DebugLine};
use crate::picking::{PickerParams, TerrainPicker, WorldRay};
use crate::render::{
    write_png, FrameStats, Readback, RenderError, RenderSettings, ShadeMode, TerrainRenderer,
    DEPTH_FORMAT,
};
use crate::terrain::{Brush, LodSelection, Terrain};
use crate::ui::{budgets_window, FrameTimes, PanelData, PanelState};
use camera_control::{CameraControl, Keys};
use glam::{DVec2, DVec3, UVec2, Vec3};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;
use winit::application::ApplicationHandler;
use winit::event::{DeviceEvent, ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{KeyCode, PhysicalKey};
use winit::window::{Window, WindowId};

/// How the viewer starts.
#[derive(Clone, Debug, Default)]
pub struct ViewerOptions {
    /// Render this many frames, write `screenshot` (if set) and exit; `None`: run until
    /// the window closes.
    pub frames: Option<u32>,
    /// Where `frames` mode (and F12 without a path) writes the last frame.
    pub screenshot: Option<PathBuf>,
    /// Window size in pixels (default 1280×720).
    pub size: Option<(u32, u32)>,
}

/// Why the viewer could not run.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// No display to open a window on.
    #[error(
        "cannot open a window: {0}. The viewer needs a display (X11 or Wayland); on a \
         headless machine run it under `xvfb-run`, or use `terrane render` / `terrane bench`"
    )]
    Display(String),
    /// GPU setup failed.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The terrain could not be prepared.
    #[error("terrain: {0}")]
    Terrain(String),
}

struct Gpu {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter_name: String,
    depth: wgpu::TextureView,
    renderer: TerrainRenderer,
    egui_state: egui_winit::State,
    egui_renderer: egui_wgpu::Renderer,
}

struct App {
    opts: ViewerOptions,
    terrain: Terrain,
    picker: TerrainPicker,
    gpu: Option<Gpu>,
    error: Option<ViewerError>,
    panel: PanelState,
    control: CameraControl,
    keys: Keys,
    selection: Option<LodSelection>,
    frozen: Option<Camera>,
    pick: Option<DVec3>,
    cursor: Option<(f64, f64)>,
    left_down: bool,
    right_down: bool,
    times: FrameTimes,
    last: Instant,
    frames_drawn: u32,
    screenshot_requested: bool,
    frame_stats: FrameStats,
}

fn depth_view(device: &wgpu::Device, w: u32, h: u32) -> wgpu::TextureView {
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

impl App {
    fn init_gpu(&mut self, el: &ActiveEventLoop) -> Result<Gpu, ViewerError> {
        let (w, h) = self.opts.size.unwrap_or((1280, 720));
        let attrs = Window::default_attributes()
            .with_title("Terrane")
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
        let renderer = TerrainRenderer::new(
            &device,
            &queue,
            config.format,
            DEPTH_FORMAT,
            self.terrain.heightfield(),
            self.terrain.tree().leaf_size(),
        )?;
        let egui_ctx = egui::Context::default();
        crate::ui::install_fonts(&egui_ctx);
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
        Ok(Gpu {
            depth: depth_view(&device, config.width, config.height),
            window,
            surface,
            config,
            device,
            queue,
            adapter_name,
            renderer,
            egui_state,
            egui_renderer,
        })
    }

    fn camera(&self) -> Camera {
        let (w, h) = self
            .gpu
            .as_ref()
            .map(|g| (g.config.width, g.config.height))
            .unwrap_or((1280, 720));
        let mut c = self.control.camera();
        c.viewport = UVec2::new(w.max(1), h.max(1));
        c.far = 60_000.0;
        c
    }

    /// The ray under the cursor, world space.
    fn cursor_ray(&self) -> Option<WorldRay> {
        let (x, y) = self.cursor?;
        let cam = self.camera();
        Some(WorldRay {
            origin: cam.position,
            dir: cam.pixel_ray(x as f32, y as f32),
            t_max: cam.far * 2.0,
        })
    }

    fn pick_or_paint(&mut self) {
        let Some(ray) = self.cursor_ray() else { return };
        let Ok(Some(hit)) = self.picker.closest_hit(&ray) else {
            return;
        };
        self.pick = Some(hit.position);
        if !self.panel.brush_on {
            return;
        }
        let b = Brush {
            kind: self.panel.brush,
            center: DVec2::new(hit.position.x, hit.position.z),
            radius: self.panel.brush_radius,
            strength: self.panel.brush_strength,
        };
        if let Ok(Some(rect)) = self.terrain.apply_brush(&b) {
            // Renderer and picker follow every edit (only the changed rectangle).
            if let Some(g) = &mut self.gpu {
                let _ = g
                    .renderer
                    .update_heights(&g.queue, self.terrain.heightfield(), rect);
            }
            let _ = self.picker.update(self.terrain.heightfield(), rect);
        }
    }

    fn rebuild_leaf_size(&mut self) {
        let leaf = self.panel.leaf_size;
        if leaf == self.terrain.tree().leaf_size() {
            return;
        }
        let hf = self.terrain.heightfield().clone();
        if let Ok(t) = Terrain::new(hf, leaf) {
            self.terrain = t;
            if let Some(g) = &mut self.gpu {
                match TerrainRenderer::new(
                    &g.device,
                    &g.queue,
                    g.config.format,
                    DEPTH_FORMAT,
                    self.terrain.heightfield(),
                    leaf,
                ) {
                    Ok(r) => g.renderer = r,
                    Err(e) => self.error = Some(e.into()),
                }
            }
            self.selection = None;
        }
    }

    fn frame(&mut self, el: &ActiveEventLoop) {
        let now = Instant::now();
        let dt = (now - self.last).as_secs_f32().min(0.25);
        self.last = now;
        self.times.push(dt * 1000.0);
        self.control.orbit = self.panel.orbit;
        self.control.update(
            dt,
            &self.keys,
            self.terrain.heightfield(),
            self.panel.underground,
        );
        if self.left_down {
            self.pick_or_paint();
        }
        self.rebuild_leaf_size();
        let cam = self.camera();
        if self.panel.freeze {
            if self.frozen.is_none() {
                self.frozen = Some(cam);
            }
        } else {
            self.frozen = None;
        }
        let select_cam = self.frozen.unwrap_or(cam);
        if self.frozen.is_none() || self.selection.is_none() {
            let mut sel = self.selection.take();
            let r = match &mut sel {
                Some(s) => self.terrain.select_into(&select_cam, &self.panel.lod, s),
                None => self.terrain.select(&select_cam, &self.panel.lod).map(|s| {
                    sel = Some(s);
                }),
            };
            if r.is_err() {
                return;
            }
            self.selection = sel;
        }
        let Some(sel) = self.selection.as_ref() else {
            return;
        };
        let mut lines: Vec<DebugLine> = Vec::new();
        if self.panel.boxes {
            node_box_lines(sel, self.terrain.heightfield().extent(), &mut lines);
        }
        let o = self.terrain.heightfield().origin();
        if let Some(f) = &self.frozen {
            frustum_lines(f.view_projection(o), [1.0, 1.0, 1.0, 1.0], &mut lines);
        }
        if let Some(p) = self.pick {
            let c = (p - o).as_vec3();
            let s = 4.0f32.max((cam.position - p).length() as f32 * 0.01);
            let m = [1.0, 0.1, 0.1, 1.0];
            for d in [Vec3::X, Vec3::Y, Vec3::Z] {
                lines.push(DebugLine {
                    a: c - d * s,
                    b: c + d * s,
                    color: m,
                });
            }
        }
        let settings = RenderSettings {
            mode: if self.panel.lod_colors {
                ShadeMode::LodColors
            } else {
                ShadeMode::Shaded
            },
            wireframe: self.panel.wireframe,
            morph: self.panel.morph,
            ..RenderSettings::default()
        };
        let stats = self.picker.stats();
        let Some(g) = self.gpu.as_mut() else { return };
        self.frame_stats = g
            .renderer
            .prepare(&g.device, &g.queue, &cam, sel, &settings, &lines);
        let surface_tex = match g.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            _ => {
                g.surface.configure(&g.device, &g.config);
                return;
            }
        };
        let view = surface_tex.texture.create_view(&Default::default());
        let mut enc = g.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("terrain"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(crate::render::CLEAR_COLOR),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &g.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            g.renderer.render(&mut pass);
        }
        // egui on top, in a pass that keeps the terrain.
        let raw = g.egui_state.take_egui_input(&g.window);
        let ctx = g.egui_state.egui_ctx().clone();
        let data = PanelData {
            lod: &sel.stats,
            frame: &self.frame_stats,
            picker: &stats,
            times: &self.times,
            pick: self.pick,
            camera: cam.position,
            adapter: &g.adapter_name,
        };
        let panel = &mut self.panel;
        let mut out = ctx.run_pass(raw, |ctx| budgets_window(ctx, panel, &data));
        g.egui_state
            .handle_platform_output(&g.window, out.platform_output);
        let jobs = ctx.tessellate(out.shapes, out.pixels_per_point);
        for (id, deltas) in &out.textures_delta.set {
            for delta in deltas {
                g.egui_renderer
                    .update_texture(&g.device, &g.queue, *id, delta);
            }
        }
        let sd = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [g.config.width, g.config.height],
            pixels_per_point: out.pixels_per_point,
        };
        let extra = g
            .egui_renderer
            .update_buffers(&g.device, &g.queue, &mut enc, &jobs, &sd);
        {
            let mut pass = enc
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("egui"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Load,
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    depth_stencil_attachment: None,
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                })
                .forget_lifetime();
            g.egui_renderer.render(&mut pass, &jobs, &sd);
        }
        for id in &out.textures_delta.free {
            g.egui_renderer.free_texture(id);
        }
        // Applied above; egui checks (in debug builds) that deltas are not dropped.
        out.textures_delta.clear();
        self.frames_drawn += 1;
        let last = self.opts.frames.is_some_and(|n| self.frames_drawn >= n);
        let want_shot = self.screenshot_requested || (last && self.opts.screenshot.is_some());
        let shot = if want_shot {
            self.screenshot_requested = false;
            // Screenshots copy the surface texture, which needs COPY_SRC on the surface.
            let (w, h) = (g.config.width, g.config.height);
            Some(
                g.config
                    .usage
                    .contains(wgpu::TextureUsages::COPY_SRC)
                    .then(|| Readback::encode(&g.device, &mut enc, &surface_tex.texture, w, h)),
            )
        } else {
            None
        };
        g.queue.submit(extra.into_iter().chain([enc.finish()]));
        if let Some(rb) = shot {
            let path = self
                .opts
                .screenshot
                .clone()
                .unwrap_or_else(|| PathBuf::from(format!("terrane-{}.png", self.frames_drawn)));
            let bgra = matches!(
                g.config.format,
                wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
            );
            let res = rb
                .ok_or_else(|| {
                    RenderError::Readback(
                        "this window surface cannot be copied from; use `terrane render`".into(),
                    )
                })
                .and_then(|rb| rb.read(&g.device, bgra))
                .and_then(|rgba| {
                    write_png(&path, &rgba, g.config.width, g.config.height)?;
                    Ok(crate::render::coverage(&rgba))
                });
            match res {
                Ok(c) if c > 0.0 => println!(
                    "screenshot: {} ({:.1}% of pixels not sky)",
                    path.display(),
                    c * 100.0
                ),
                Ok(_) => {
                    self.error = Some(ViewerError::Terrain(format!(
                        "{}: the frame is only the clear colour",
                        path.display()
                    )))
                }
                Err(e) => self.error = Some(e.into()),
            }
        }
        g.queue.present(surface_tex);
        if last {
            el.exit();
        }
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.gpu.is_some() {
            return;
        }
        match self.init_gpu(el) {
            Ok(g) => {
                g.window.request_redraw();
                self.gpu = Some(g);
            }
            Err(e) => {
                self.error = Some(e);
                el.exit();
            }
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let consumed = match &mut self.gpu {
            Some(g) => g.egui_state.on_window_event(&g.window, &event).consumed,
            None => false,
        };
        match event {
            WindowEvent::CloseRequested => el.exit(),
            WindowEvent::Resized(size) => {
                if let Some(g) = &mut self.gpu {
                    if size.width > 0 && size.height > 0 {
                        g.config.width = size.width;
                        g.config.height = size.height;
                        g.surface.configure(&g.device, &g.config);
                        g.depth = depth_view(&g.device, size.width, size.height);
                    }
                }
            }
            WindowEvent::RedrawRequested => {
                self.frame(el);
                if self.error.is_some() {
                    el.exit();
                }
            }
            WindowEvent::CursorMoved { position, .. } => {
                self.cursor = Some((position.x, position.y));
            }
            WindowEvent::MouseInput { state, button, .. } => {
                let down = state == ElementState::Pressed;
                match button {
                    MouseButton::Left => self.left_down = down && !consumed,
                    MouseButton::Right => self.right_down = down && !consumed,
                    _ => {}
                }
            }
            WindowEvent::MouseWheel { delta, .. } if !consumed => {
                let d = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                self.control.scroll(d);
            }
            WindowEvent::KeyboardInput { event, .. } => {
                if let PhysicalKey::Code(code) = event.physical_key {
                    let down = event.state == ElementState::Pressed;
                    if down && code == KeyCode::F12 {
                        self.screenshot_requested = true;
                    }
                    if down && code == KeyCode::KeyO && !consumed {
                        self.panel.orbit = !self.panel.orbit;
                    }
                    if down && code == KeyCode::KeyB && !consumed {
                        self.panel.brush_on = !self.panel.brush_on;
                    }
                    if down && code == KeyCode::KeyF && !consumed {
                        self.panel.freeze = !self.panel.freeze;
                    }
                    if !consumed || !down {
                        self.keys.set(code, down);
                    }
                }
            }
            _ => {}
        }
    }

    fn device_event(
        &mut self,
        _el: &ActiveEventLoop,
        _id: winit::event::DeviceId,
        event: DeviceEvent,
    ) {
        if let DeviceEvent::MouseMotion { delta } = event {
            if self.right_down {
                self.control.look(delta.0 as f32, delta.1 as f32);
            }
        }
    }

    fn about_to_wait(&mut self, _el: &ActiveEventLoop) {
        if let Some(g) = &self.gpu {
            g.window.request_redraw();
        }
    }
}

/// Open the viewer on `terrain` and run until the window closes (or `frames` are
/// drawn). Errors, never panics, for no display, no adapter or a terrain too large for
/// the GPU.
pub fn run(terrain: Terrain, opts: ViewerOptions) -> Result<(), ViewerError> {
    let picker = TerrainPicker::new(terrain.heightfield(), PickerParams::default())
        .map_err(|e| ViewerError::Terrain(e.to_string()))?;
    let event_loop = EventLoop::new().map_err(|e| ViewerError::Display(e.to_string()))?;
    event_loop.set_control_flow(ControlFlow::Poll);
    let control = CameraControl::looking_over(terrain.heightfield());
    let panel = PanelState {
        leaf_size: terrain.tree().leaf_size(),
        ..PanelState::default()
    };
    let mut app = App {
        opts,
        terrain,
        picker,
        gpu: None,
        error: None,
        panel,
        control,
        keys: Keys::default(),
        selection: None,
        frozen: None,
        pick: None,
        cursor: None,
        left_down: false,
        right_down: false,
        times: FrameTimes::new(300),
        last: Instant::now(),
        frames_drawn: 0,
        screenshot_requested: false,
        frame_stats: FrameStats::default(),
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| ViewerError::Display(e.to_string()))?;
    match app.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
