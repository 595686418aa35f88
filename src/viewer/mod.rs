//! The interactive viewer (feature `viewer`): a winit window with the terrain renderer
//! and the egui "Budgets" panel; fly and orbit cameras that cannot get lost (Home
//! frames the terrain), picking on press, brush strokes in metres per second with a
//! ring on the ground, undo/redo per stroke, save (Ctrl+S, atomic), opening a dropped
//! heightmap, an always-visible HUD line, F1 help, F12 screenshots, and scripted,
//! deterministic runs with a JSON report ([`script`]).
//!
//! This file is the in-memory terrain tool's mode (`App`): input, edits, undo, saves
//! and the frame all act on one `App`, so they stay together. The camera control,
//! the HUD, the frame-loop helpers, scripts, the window, the streamed-terrain mode and
//! the 2D viewer live in their own files.

mod camera_control;
mod hud;
mod run;
pub mod script;
mod shell;
mod stream_panel;
mod streamed;
mod tiles2d;
mod window;

use crate::camera::Camera;
use crate::debug::{frustum_lines, marker_lines, node_box_lines, ring_lines, DebugLine};
use crate::heightfield::{Heightfield, SampleRect};
use crate::picking::{PickerParams, TerrainPicker, WorldRay};
use crate::render::{
    FrameStats, RenderError, RenderSettings, ShadeMode, TerrainRenderer, DEPTH_FORMAT,
};
use crate::terrain::{Brush, EditHistory, LodSelection, Terrain, DEFAULT_HISTORY_BUDGET};
use crate::ui::{budgets_window, FrameTimes, PanelData, PanelState};
use camera_control::{CameraControl, Keys};
use glam::{DVec2, DVec3};
use hud::{hud_and_help, hud_line};
use run::{actions_at, pointer_over_ui, present, run_over, screenshot_path, FrameClock, Input};
pub use run::{heights_hash, ReportCamera, ReportHeightfield, ReportTimes, ViewerReport};
use script::{Script, ScriptAction, ScriptButton};
use shell::{run_mode, Mode};
use std::path::{Path, PathBuf};
pub use streamed::{run_streamed, StreamViewOptions, StreamViewReport};
pub use tiles2d::{run_tiles, TilesReport, TilesViewerOptions};
use window::WindowGpu;
use winit::event::WindowEvent;
use winit::event_loop::ActiveEventLoop;
use winit::keyboard::KeyCode;

/// How the viewer starts.
#[derive(Clone, Debug, Default)]
pub struct ViewerOptions {
    /// Render this many frames, write `screenshot` (if set) and exit; `None`: run until
    /// the window closes (or, with a script, one frame past its last action).
    pub frames: Option<u32>,
    /// Where `frames` mode (and F12 without a path) writes the last frame.
    pub screenshot: Option<PathBuf>,
    /// Window size in pixels (default 1280×720).
    pub size: Option<(u32, u32)>,
    /// The file the terrain came from: Ctrl+S writes it back in its format.
    pub source: Option<PathBuf>,
    /// Where Ctrl+S writes instead (its extension picks the format).
    pub save_to: Option<PathBuf>,
    /// Inputs to replay, frame by frame ([`script`]).
    pub script: Option<Script>,
    /// Simulate every frame as this many seconds (deterministic runs); `None`: the
    /// measured frame time.
    pub fixed_dt: Option<f32>,
    /// Write a JSON report of the run here at the end.
    pub report: Option<PathBuf>,
    /// Undo memory budget, bytes (0: [`DEFAULT_HISTORY_BUDGET`]).
    pub history_budget: usize,
    /// How a dropped heightmap is read (spacing, height scale, …).
    pub load: crate::heightfield::LoadOptions,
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
    ctrl: bool,
    shift: bool,
    selection: Option<LodSelection>,
    frozen: Option<Camera>,
    pick: Option<DVec3>,
    /// The terrain point under the cursor (the brush ring's centre).
    hover: Option<DVec3>,
    cursor: Option<(f64, f64)>,
    /// A stroke is in progress: the left button went down on the terrain.
    stroke: bool,
    /// Brush applications before the open stroke.
    stroke_dabs: u32,
    /// The height factor the terrain is at (the panel's "height ×").
    applied_factor: f32,
    right_down: bool,
    history: EditHistory,
    show_help: bool,
    /// The last message (save, load, error), shown in the HUD.
    status: String,
    times: FrameTimes,
    clock: FrameClock,
    frames_drawn: u32,
    screenshot_requested: Option<Option<PathBuf>>,
    frame_stats: FrameStats,
    report: ViewerReport,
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
        let size = self
            .gpu
            .as_ref()
            .map(|g| (g.win.config.width, g.win.config.height))
            .unwrap_or((1280, 720));
        self.control.camera_for(size)
    }

    /// The terrain point under the cursor.
    fn cursor_hit(&self) -> Option<DVec3> {
        let (x, y) = self.cursor?;
        let cam = self.camera();
        let ray = WorldRay {
            origin: cam.position,
            dir: cam.pixel_ray(x as f32, y as f32),
            t_max: cam.far * 2.0,
        };
        self.picker
            .closest_hit(&ray)
            .ok()
            .flatten()
            .map(|h| h.position)
    }

    /// Whether window pixel `(x, y)` is over an egui window (decided with the pointer
    /// where it is now, against the panel's last layout).
    fn over_ui(&mut self, (x, y): (f64, f64)) -> bool {
        let Some(g) = &mut self.gpu else { return false };
        pointer_over_ui(g.win.egui_state.egui_ctx(), x, y)
    }

    /// The renderer and the picker follow changed rectangles of the heights.
    fn follow_edits(&mut self, rects: &[SampleRect]) {
        for r in rects {
            if let Some(g) = &mut self.gpu {
                let _ = g
                    .renderer
                    .update_heights(&g.win.queue, self.terrain.heightfield(), *r);
            }
            let _ = self.picker.update(self.terrain.heightfield(), *r);
        }
    }

    /// One brush application at the cursor, `dt` seconds' worth.
    fn paint(&mut self, dt: f32) {
        let Some(hit) = self.cursor_hit() else { return };
        let b = dab(&self.panel, hit, dt);
        match self.terrain.apply_brush_recorded(&b, &mut self.history) {
            Ok(Some(rect)) => {
                self.follow_edits(&[rect]);
                self.report.dabs += 1;
                // The marker sits on the edited ground.
                let y = self.terrain.heightfield().height_at_world(hit.x, hit.z);
                self.pick = Some(DVec3::new(hit.x, y, hit.z));
            }
            Ok(None) => {}
            Err(e) => self.status = format!("brush: {e}"),
        }
    }

    fn end_stroke(&mut self) {
        if self.stroke {
            self.history.end_stroke();
            if self.report.dabs > self.stroke_dabs {
                self.report.edits += 1;
            }
            self.stroke = false;
            self.control.set_bounds(self.terrain.heightfield());
        }
    }

    fn undo(&mut self, redo: bool) {
        self.end_stroke();
        let rects = if redo {
            self.terrain.redo(&mut self.history)
        } else {
            self.terrain.undo(&mut self.history)
        };
        self.status = match (rects.is_empty(), redo) {
            (true, false) => "nothing to undo".into(),
            (true, true) => "nothing to redo".into(),
            (false, false) => "undone".into(),
            (false, true) => "redone".into(),
        };
        self.follow_edits(&rects);
        self.control.set_bounds(self.terrain.heightfield());
    }

    /// Save to `path`, or to `--save-to` / the source file.
    fn save(&mut self, path: Option<PathBuf>) {
        self.end_stroke();
        let Some(path) = path.or_else(|| self.save_path().map(Path::to_path_buf)) else {
            self.status =
                "nothing to save to: start with --heightmap FILE or --save-to FILE".into();
            self.report.messages.push(self.status.clone());
            return;
        };
        self.status = match self.terrain.heightfield().save(&path) {
            Ok(r) => {
                self.report.saved.push(path.clone());
                format!(
                    "saved {} ({} bytes, {:?})",
                    path.display(),
                    r.bytes,
                    r.format
                )
            }
            // The old file is untouched: the save is atomic.
            Err(e) => format!("not saved: {e}"),
        };
        self.report.messages.push(self.status.clone());
    }

    fn save_path(&self) -> Option<&Path> {
        self.opts.save_to.as_deref().or(self.opts.source.as_deref())
    }

    /// Make `terrain` the viewer's: a renderer for it, and, when its heights differ
    /// from the current ones, a picker and a fresh undo history (same heights: a new
    /// leaf size keeps both). The selection starts over. Errors leave the old terrain in
    /// place.
    fn replace_terrain(&mut self, terrain: Terrain, heights_changed: bool) -> Result<(), String> {
        let picker = if heights_changed {
            Some(
                TerrainPicker::new(terrain.heightfield(), PickerParams::default())
                    .map_err(|e| e.to_string())?,
            )
        } else {
            None
        };
        if let Some(g) = &mut self.gpu {
            g.renderer = TerrainRenderer::new(
                &g.win.device,
                &g.win.queue,
                g.win.config.format,
                DEPTH_FORMAT,
                terrain.heightfield(),
                terrain.tree().leaf_size(),
            )
            .map_err(|e| e.to_string())?;
        }
        self.terrain = terrain;
        if let Some(p) = picker {
            self.picker = p;
            self.history.clear();
        }
        self.selection = None;
        self.control.set_bounds(self.terrain.heightfield());
        Ok(())
    }

    /// Open `path` as the new terrain (a dropped file): the camera frames it, the undo
    /// history starts over, Ctrl+S writes back to it.
    fn open(&mut self, path: &Path) {
        self.end_stroke();
        let leaf = self.terrain.tree().leaf_size();
        let result = load_for_viewing(path, &self.opts.load).and_then(|(hf, note)| {
            if let Some(n) = note {
                self.report.messages.push(n);
            }
            let t = Terrain::new(hf, leaf).map_err(|e| e.to_string())?;
            self.replace_terrain(t, true)
        });
        if let Err(e) = result {
            self.status = format!("not opened: {e}");
            self.report.messages.push(self.status.clone());
            return;
        }
        self.applied_factor = 1.0;
        self.panel.height_factor = 1.0;
        self.panel.height_factor_edit = 1.0;
        self.pick = None;
        self.control.home(self.terrain.heightfield());
        self.opts.source = Some(path.to_path_buf());
        let hf = self.terrain.heightfield();
        self.status = format!("opened {} ({}×{})", path.display(), hf.width(), hf.depth());
        self.report.messages.push(self.status.clone());
    }

    /// One input, from the window (`ui`: egui took it) or a script.
    fn input(&mut self, ev: Input, ui: bool) {
        match ev {
            Input::Move(x, y) => self.cursor = Some((x, y)),
            Input::Button(ScriptButton::Left, true) => {
                let over = ui || self.cursor.is_some_and(|c| self.over_ui(c));
                if over {
                    return;
                }
                // A pick happens on the press itself, even if the button is released
                // before the next frame.
                if let Some(p) = self.cursor_hit() {
                    self.pick = Some(p);
                    self.report.picks.push(p.to_array());
                }
                if self.panel.brush_on {
                    self.history.begin_stroke();
                    self.stroke = true;
                    self.stroke_dabs = self.report.dabs;
                }
            }
            Input::Button(ScriptButton::Left, false) => self.end_stroke(),
            Input::Button(ScriptButton::Right, down) => {
                self.right_down = down && !ui && !self.cursor.is_some_and(|c| self.over_ui(c));
            }
            Input::Button(ScriptButton::Middle, _) => {}
            Input::Wheel(d) => {
                if !ui && !self.cursor.is_some_and(|c| self.over_ui(c)) {
                    self.control.scroll(d);
                }
            }
            Input::Key(code, down) => {
                match code {
                    KeyCode::ControlLeft | KeyCode::ControlRight => self.ctrl = down,
                    KeyCode::ShiftLeft | KeyCode::ShiftRight => self.shift = down,
                    _ => {}
                }
                if down && !ui {
                    match (code, self.ctrl) {
                        (KeyCode::F12, _) => self.screenshot_requested = Some(None),
                        (KeyCode::F1, _) => self.show_help = !self.show_help,
                        (KeyCode::Home, _) => self.control.home(self.terrain.heightfield()),
                        (KeyCode::KeyS, true) => self.save(None),
                        (KeyCode::KeyZ, true) => self.undo(self.shift),
                        (KeyCode::KeyY, true) => self.undo(true),
                        (KeyCode::KeyO, false) => self.panel.orbit = !self.panel.orbit,
                        (KeyCode::KeyB, false) => self.panel.brush_on = !self.panel.brush_on,
                        (KeyCode::KeyF, false) => self.panel.freeze = !self.panel.freeze,
                        (KeyCode::KeyL, false) => self.panel.lod_colors = !self.panel.lod_colors,
                        _ => {}
                    }
                }
                // Movement: not while Ctrl is held (Ctrl+S must not fly backwards); a
                // release always arrives.
                if !down || (!ui && !self.ctrl) {
                    self.keys.set(code, down);
                }
            }
        }
    }

    /// A scripted action, through the same input path as the window's.
    fn scripted(&mut self, a: ScriptAction) {
        // Pointer events reach egui too, so a scripted click on the panel uses it.
        let push = |app: &mut App, e: egui::Event| {
            if let Some(g) = &mut app.gpu {
                g.win.egui_state.egui_input_mut().events.push(e);
            }
        };
        let ppp = self
            .gpu
            .as_ref()
            .map_or(1.0, |g| g.win.egui_state.egui_ctx().pixels_per_point());
        match a {
            ScriptAction::Key { code, down } => self.input(Input::Key(code, down), false),
            ScriptAction::Move(x, y) => {
                if self.right_down {
                    if let Some((px, py)) = self.cursor {
                        self.control.look((x - px) as f32, (y - py) as f32);
                    }
                }
                push(
                    self,
                    egui::Event::PointerMoved(egui::pos2(x as f32 / ppp, y as f32 / ppp)),
                );
                self.input(Input::Move(x, y), false);
            }
            ScriptAction::Button(b, down) => {
                if let Some((x, y)) = self.cursor {
                    let button = match b {
                        ScriptButton::Left => egui::PointerButton::Primary,
                        ScriptButton::Right => egui::PointerButton::Secondary,
                        ScriptButton::Middle => egui::PointerButton::Middle,
                    };
                    push(
                        self,
                        egui::Event::PointerButton {
                            pos: egui::pos2(x as f32 / ppp, y as f32 / ppp),
                            button,
                            pressed: down,
                            modifiers: egui::Modifiers::default(),
                        },
                    );
                }
                self.input(Input::Button(b, down), false);
            }
            ScriptAction::Wheel(d) => self.input(Input::Wheel(d), false),
            ScriptAction::Drop(p) => self.open(&p),
            ScriptAction::Save(p) => self.save(Some(p)),
            ScriptAction::Undo => self.undo(false),
            ScriptAction::Redo => self.undo(true),
            ScriptAction::Screenshot(p) => self.screenshot_requested = Some(Some(p)),
        }
    }

    /// Scale every height so the terrain is `factor` × as loaded (the panel's
    /// "height ×"); the quadtree, picker and renderer are rebuilt and the undo history
    /// starts over (its samples are of the old scale).
    fn rescale(&mut self, factor: f32) {
        self.end_stroke();
        let k = factor / self.applied_factor;
        let mut hf = self.terrain.heightfield().clone();
        for h in hf.heights_mut() {
            *h *= k;
        }
        let leaf = self.terrain.tree().leaf_size();
        let result = if factor.is_finite() && factor > 0.0 && k.is_finite() {
            Terrain::new(hf, leaf)
                .map_err(|e| e.to_string())
                .and_then(|t| self.replace_terrain(t, true))
        } else {
            Err(format!("height factor {factor}"))
        };
        match result {
            Ok(()) => {
                self.applied_factor = factor;
                self.status = format!("heights × {factor:.2} (undo history cleared)");
            }
            Err(e) => {
                self.panel.height_factor = self.applied_factor;
                self.panel.height_factor_edit = self.applied_factor;
                self.status = format!("not rescaled: {e}");
            }
        }
    }

    /// The panel's leaf size changed: rebuild the quadtree and the renderer (the
    /// heights, and so the picker, are unchanged).
    fn rebuild_leaf_size(&mut self) {
        let leaf = self.panel.leaf_size;
        if leaf == self.terrain.tree().leaf_size() {
            return;
        }
        let result = Terrain::new(self.terrain.heightfield().clone(), leaf)
            .map_err(|e| e.to_string())
            .and_then(|t| self.replace_terrain(t, false));
        if let Err(e) = result {
            self.status = format!("leaf size {leaf}: {e}");
            self.panel.leaf_size = self.terrain.tree().leaf_size();
        }
    }

    /// The brush ring: a circle of the brush radius on the ground around `c`.
    fn ring_lines(&self, c: DVec3, lines: &mut Vec<DebugLine>) {
        let hf = self.terrain.heightfield();
        let r = self.panel.brush_radius as f64;
        ring_lines(
            c,
            r,
            hf.origin(),
            |x, z| hf.height_at_world(x, z) + 0.5,
            lines,
        );
    }

    /// Whether the run is over after `drawn` frames (`--frames`, or one frame past
    /// the script's end).
    fn finished_after(&self, drawn: u32) -> bool {
        run_over(self.opts.frames, self.opts.script.as_ref(), drawn)
    }

    fn write_report(&mut self) {
        let Some(path) = self.opts.report.clone() else {
            return;
        };
        let hf = self.terrain.heightfield();
        let h = self.history.stats();
        self.report.frames = self.frames_drawn;
        self.report.camera = ReportCamera {
            position: self.control.position.to_array(),
            height_above_ground: self.control.height_above_ground(hf),
        };
        self.report.heightfield = ReportHeightfield {
            width: hf.width(),
            depth: hf.depth(),
            hash: heights_hash(hf),
        };
        self.report.undo_depth = h.undo_depth;
        self.report.redo_depth = h.redo_depth;
        self.report.frame_ms = ReportTimes::of(&self.clock.measured_ms);
        if let Err(e) = run::write_report(&path, &self.report) {
            self.error = Some(ViewerError::Terrain(e));
        }
    }

    /// Draw one frame; true when the last frame was drawn.
    fn draw_frame(&mut self) -> bool {
        // The readout shows the real frame time; the simulation takes at most 0.25 s
        // per frame (or the fixed step).
        let dt = self
            .clock
            .tick(self.frames_drawn, &mut self.times, self.opts.fixed_dt);
        for a in actions_at(self.opts.script.as_ref(), self.frames_drawn) {
            self.scripted(a);
        }
        let req = std::mem::take(&mut self.panel.requests);
        if req.save {
            self.save(None);
        }
        if req.undo {
            self.undo(false);
        }
        if req.redo {
            self.undo(true);
        }
        if req.home {
            self.control.home(self.terrain.heightfield());
        }
        if self.panel.height_factor != self.applied_factor {
            self.rescale(self.panel.height_factor);
        }
        self.control.orbit = self.panel.orbit;
        self.control.update(
            dt,
            &self.keys,
            self.terrain.heightfield(),
            self.panel.underground,
        );
        if self.stroke && self.panel.brush_on {
            self.paint(dt);
        }
        self.hover = if self.panel.brush_on {
            self.cursor_hit()
        } else {
            None
        };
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
        if let Some(h) = self.hover {
            self.ring_lines(h, &mut lines);
        }
        if let Some(p) = self.pick {
            marker_lines(p, cam.position, o, &mut lines);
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
        let history = self.history.stats();
        let above = self.control.height_above_ground(self.terrain.heightfield());
        let save_path = self.save_path().map(Path::to_path_buf);
        let last = self.finished_after(self.frames_drawn + 1);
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
            history,
            save_path: save_path.as_deref(),
        };
        let hud = hud_line(&self.times, &sel.stats, above, self.pick, &self.status);
        let panel = &mut self.panel;
        let help = &mut self.show_help;
        let extra = g.win.egui_pass(&mut enc, &view, |ctx| {
            budgets_window(ctx, panel, &data);
            hud_and_help(ctx, &hud, help);
        });
        self.frames_drawn += 1;
        let path = screenshot_path(
            self.screenshot_requested.take(),
            last,
            self.opts.screenshot.as_ref(),
            self.frames_drawn,
        );
        if let Some(e) = present(&mut g.win, enc, extra, surface_tex, path.as_deref()) {
            self.error = Some(e);
        }
        if last {
            self.end_stroke();
            self.write_report();
        }
        last
    }
}

/// One frame's brush application at `at`: the panel's strength is per second, so a
/// frame applies `strength · dt` (frame-rate independent).
fn dab(panel: &PanelState, at: DVec3, dt: f32) -> Brush {
    let dt = if dt.is_finite() { dt.max(0.0) } else { 0.0 };
    Brush {
        kind: panel.brush,
        center: DVec2::new(at.x, at.z),
        radius: panel.brush_radius,
        strength: (panel.brush_strength * dt).clamp(0.0, 1.0e6),
    }
}

/// Read a heightmap for the viewer: as [`Heightfield::load`], except that an integer
/// heightmap (PNG, u16 RAW) without a chosen height scale gets
/// [`crate::heightfield::auto_height_scale`] of its extent; the note says which.
pub fn load_for_viewing(
    path: &Path,
    opts: &crate::heightfield::LoadOptions,
) -> Result<(Heightfield, Option<String>), String> {
    let (hf, rep) = Heightfield::load(path, opts).map_err(|e| e.to_string())?;
    let integer =
        crate::heightfield::HeightFormat::of_path(path).is_ok_and(|f| f.needs_height_scale());
    // (A Terrane PNG carries its own height range.)
    if !integer || opts.height_scale.is_some() || rep.png_mapping.is_some() {
        return Ok((hf, None));
    }
    let (ex, ez) = hf.extent();
    let scale = crate::heightfield::auto_height_scale(ex.max(ez));
    let again = crate::heightfield::LoadOptions {
        height_scale: Some(scale),
        ..*opts
    };
    let (hf, _) = Heightfield::load(path, &again).map_err(|e| e.to_string())?;
    Ok((
        hf,
        Some(format!(
            "{}: height scale {scale:.0} m for full white (chosen from the {:.0} m extent; --height-scale to set it)",
            path.display(),
            ex.max(ez)
        )),
    ))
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
        if let WindowEvent::DroppedFile(path) = &event {
            return self.open(path);
        }
        if let Some((input, egui_may_take)) = Input::of(&event) {
            self.input(input, consumed && egui_may_take);
        }
    }

    fn mouse_motion(&mut self, dx: f64, dy: f64) {
        if self.right_down {
            self.control.look(dx as f32, dy as f32);
        }
    }
}

/// Open the viewer on `terrain` and run until the window closes (or `frames` are
/// drawn, or the script is over). Errors, never panics, for no display, no adapter or
/// a terrain too large for the GPU.
pub fn run(terrain: Terrain, opts: ViewerOptions) -> Result<(), ViewerError> {
    let picker = TerrainPicker::new(terrain.heightfield(), PickerParams::default())
        .map_err(|e| ViewerError::Terrain(e.to_string()))?;
    let control = CameraControl::looking_over(terrain.heightfield());
    let panel = PanelState {
        leaf_size: terrain.tree().leaf_size(),
        ..PanelState::default()
    };
    let budget = if opts.history_budget == 0 {
        DEFAULT_HISTORY_BUDGET
    } else {
        opts.history_budget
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
        ctrl: false,
        shift: false,
        selection: None,
        frozen: None,
        pick: None,
        hover: None,
        cursor: None,
        stroke: false,
        stroke_dabs: 0,
        applied_factor: 1.0,
        right_down: false,
        history: EditHistory::new(budget),
        show_help: false,
        status: String::new(),
        times: FrameTimes::new(300),
        clock: FrameClock::new(),
        frames_drawn: 0,
        screenshot_requested: None,
        frame_stats: FrameStats::default(),
        report: ViewerReport::default(),
    };
    run_mode(app).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A second of painting raises the centre by the strength, whatever the frame rate.
    #[test]
    fn brush_rate_is_per_second() {
        let panel = PanelState {
            brush_strength: 2.0,
            brush_radius: 10.0,
            ..PanelState::default()
        };
        for fps in [4u32, 10, 60, 240] {
            let mut t = Terrain::new(Heightfield::flat(65, 65, 0.0).unwrap(), 8).unwrap();
            let c = DVec3::new(32.0, 0.0, 32.0);
            for _ in 0..fps {
                t.apply_brush(&dab(&panel, c, 1.0 / fps as f32)).unwrap();
            }
            let h = t.heightfield().get(32, 32);
            assert!((h - 2.0).abs() < 1e-3, "{fps} fps: {h}");
        }
        assert_eq!(dab(&panel, DVec3::ZERO, f32::NAN).strength, 0.0);
    }

    /// A press over the panel belongs to the panel, decided with the pointer's
    /// position now; elsewhere it reaches the terrain.
    #[test]
    fn pointer_over_the_panel_is_the_panels() {
        let ctx = egui::Context::default();
        let mut st = PanelState::default();
        let (lod, frame, picker) = Default::default();
        let times = FrameTimes::new(4);
        let d = PanelData {
            lod: &lod,
            frame: &frame,
            picker: &picker,
            times: &times,
            pick: None,
            camera: DVec3::ZERO,
            adapter: "test",
            history: Default::default(),
            save_path: None,
        };
        let input = || egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(
                egui::Pos2::ZERO,
                egui::vec2(1280.0, 720.0),
            )),
            ..Default::default()
        };
        for _ in 0..2 {
            let mut out = ctx.run_pass(input(), |ctx| {
                budgets_window(ctx, &mut st, &d);
                hud_and_help(ctx, "hud", &mut false);
            });
            out.textures_delta.clear();
        }
        assert!(pointer_over_ui(&ctx, 60.0, 60.0), "inside the panel");
        assert!(!pointer_over_ui(&ctx, 900.0, 500.0), "over the terrain");
        // The HUD line is click-through.
        assert!(!pointer_over_ui(&ctx, 1270.0, 12.0), "on the HUD");
    }
}
