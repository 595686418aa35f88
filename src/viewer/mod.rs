//! The interactive viewer (feature `viewer`): a winit window with the terrain renderer
//! and the egui "Budgets" panel; fly and orbit cameras, mouse picking, brush editing,
//! freezing the selection, F12 screenshots, and a fixed-frame mode for automation.

mod camera_control;
mod shell;
mod tiles2d;
mod window;

use crate::camera::Camera;
use crate::debug::{frustum_lines, node_box_lines, DebugLine};
use crate::picking::{PickerParams, TerrainPicker, WorldRay};
use crate::render::{
    FrameStats, RenderError, RenderSettings, ShadeMode, TerrainRenderer, DEPTH_FORMAT,
};
use crate::terrain::{Brush, LodSelection, Terrain};
use crate::ui::{budgets_window, FrameTimes, PanelData, PanelState};
use camera_control::{CameraControl, Keys};
use glam::{DVec2, DVec3, UVec2, Vec3};
use shell::{run_mode, Mode};
use std::path::{Path, PathBuf};
use std::time::Instant;
pub use tiles2d::{run_tiles, TilesViewerOptions};
use window::WindowGpu;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::ActiveEventLoop;
use winit::keyboard::{KeyCode, PhysicalKey};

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
    win: WindowGpu,
    renderer: TerrainRenderer,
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

impl App {
    fn init_gpu(&mut self, el: &ActiveEventLoop) -> Result<Gpu, ViewerError> {
        let win = WindowGpu::new(el, "Terrane", self.opts.size.unwrap_or((1280, 720)))?;
        let renderer = TerrainRenderer::new(
            &win.device,
            &win.queue,
            win.config.format,
            DEPTH_FORMAT,
            self.terrain.heightfield(),
            self.terrain.tree().leaf_size(),
        )?;
        Ok(Gpu { win, renderer })
    }

    fn camera(&self) -> Camera {
        let (w, h) = self
            .gpu
            .as_ref()
            .map(|g| (g.win.config.width, g.win.config.height))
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
                    .update_heights(&g.win.queue, self.terrain.heightfield(), rect);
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
                    &g.win.device,
                    &g.win.queue,
                    g.win.config.format,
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

    /// Draw one frame; true when the last of `--frames` was drawn.
    fn draw_frame(&mut self) -> bool {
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
                return false;
            }
            self.selection = sel;
        }
        let Some(sel) = self.selection.as_ref() else {
            return false;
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
        let Some(g) = self.gpu.as_mut() else {
            return false;
        };
        self.frame_stats =
            g.renderer
                .prepare(&g.win.device, &g.win.queue, &cam, sel, &settings, &lines);
        let Some(surface_tex) = g.win.acquire() else {
            return false;
        };
        let view = surface_tex.texture.create_view(&Default::default());
        let mut enc = g.win.device.create_command_encoder(&Default::default());
        {
            let mut pass = g
                .win
                .scene_pass(&mut enc, &view, crate::render::CLEAR_COLOR);
            g.renderer.render(&mut pass);
        }
        // egui on top, in a pass that keeps the terrain.
        let adapter = g.win.adapter_name.clone();
        let data = PanelData {
            lod: &sel.stats,
            frame: &self.frame_stats,
            picker: &stats,
            times: &self.times,
            pick: self.pick,
            camera: cam.position,
            adapter: &adapter,
        };
        let panel = &mut self.panel;
        let extra = g
            .win
            .egui_pass(&mut enc, &view, |ctx| budgets_window(ctx, panel, &data));
        self.frames_drawn += 1;
        let last = self.opts.frames.is_some_and(|n| self.frames_drawn >= n);
        let want_shot = self.screenshot_requested || (last && self.opts.screenshot.is_some());
        self.screenshot_requested = false;
        let path = want_shot.then(|| {
            self.opts
                .screenshot
                .clone()
                .unwrap_or_else(|| PathBuf::from(format!("terrane-{}.png", self.frames_drawn)))
        });
        match g
            .win
            .submit_and_present(enc, extra, surface_tex, path.as_deref())
        {
            Ok(Some(c)) if c > 0.0 => println!(
                "screenshot: {} ({:.1}% of pixels not sky)",
                path.as_deref().unwrap_or(Path::new("")).display(),
                c * 100.0
            ),
            Ok(Some(_)) => {
                self.error = Some(ViewerError::Terrain(format!(
                    "{}: the frame is only the clear colour",
                    path.as_deref().unwrap_or(Path::new("")).display()
                )))
            }
            Ok(None) => {}
            Err(e) => self.error = Some(e.into()),
        }
        last
    }
}

impl Mode for App {
    fn open(&mut self, el: &ActiveEventLoop) -> Result<(), ViewerError> {
        let g = self.init_gpu(el)?;
        self.gpu = Some(g);
        Ok(())
    }

    fn window(&mut self) -> Option<&mut WindowGpu> {
        self.gpu.as_mut().map(|g| &mut g.win)
    }

    fn frame(&mut self) -> bool {
        self.draw_frame()
    }

    fn take_error(&mut self) -> Option<ViewerError> {
        self.error.take()
    }

    fn event(&mut self, event: WindowEvent, consumed: bool) {
        match event {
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

    fn mouse_motion(&mut self, dx: f64, dy: f64) {
        if self.right_down {
            self.control.look(dx as f32, dy as f32);
        }
    }
}

/// Open the viewer on `terrain` and run until the window closes (or `frames` are
/// drawn). Errors, never panics, for no display, no adapter or a terrain too large for
/// the GPU.
pub fn run(terrain: Terrain, opts: ViewerOptions) -> Result<(), ViewerError> {
    let picker = TerrainPicker::new(terrain.heightfield(), PickerParams::default())
        .map_err(|e| ViewerError::Terrain(e.to_string()))?;
    let control = CameraControl::looking_over(terrain.heightfield());
    let panel = PanelState {
        leaf_size: terrain.tree().leaf_size(),
        ..PanelState::default()
    };
    let app = App {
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
    run_mode(app).map(|_| ())
}
