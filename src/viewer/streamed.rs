//! The viewer on a streamed terrain (`terrane view --heightmap big.tif`): the fly and
//! orbit cameras over a [`StreamedTerrain`], drawn through the paged renderer from a
//! page cache that never makes a frame wait for the disk; exact picks through a
//! [`StreamPicker`]; a "Streaming" panel with the residency figures and the LOD and
//! drawing toggles and the brush; the HUD line, F1 help, F12 screenshots and scripted
//! runs. Brush strokes edit the terrain in memory (the file is untouched until Ctrl+S,
//! which writes it atomically); Ctrl+Z / Ctrl+Shift+Z undo and redo whole strokes
//! through the one [`EditHistory`] (the in-memory viewer's, with its byte budget,
//! `--undo-budget-mib`). F freezes the selection and L toggles LOD colours, as in the
//! in-memory viewer; a file dropped on the window (or a script's `drop`) replaces the
//! terrain: a GeoTIFF streamed, another heightmap loaded and drawn through the pages.

use super::camera_control::{CameraControl, Ground, Keys};
use super::run::{
    actions_at, pointer_over_ui, present, run_over, screenshot_path, write_report, FrameClock,
    Input,
};
use super::script::{ScriptAction, ScriptButton};
use super::shell::{run_mode, Mode};
use super::stream_panel::{stream_panel, BrushUi, PanelFigures};
use super::window::WindowGpu;
use super::{ReportCamera, ReportTimes, ViewerError, ViewerOptions};
use crate::camera::Camera;
use crate::debug::{frustum_lines, marker_lines, node_box_lines, ring_lines, DebugLine};
use crate::picking::{StreamPicker, StreamPickerOptions, WorldRay};
use crate::render::{
    FrameStats, RenderSettings, ShadeMode, TerrainRenderer, DEFAULT_ATLAS_BYTES, DEPTH_FORMAT,
};
use crate::stream::{CogOptions, HeightSource, MemorySource, TiffSourceOptions};
use crate::terrain::{
    Brush, BrushKind, EditHistory, LodSelection, LodSettings, QuadTree, StreamFrameStats,
    StreamOptions, StreamedTerrain, DEFAULT_HISTORY_BUDGET,
};
use crate::ui::FrameTimes;
use glam::DVec3;
use std::path::PathBuf;
use winit::event::WindowEvent;
use winit::event_loop::ActiveEventLoop;
use winit::keyboard::KeyCode;

/// How the streamed viewer starts, beyond [`ViewerOptions`].
#[derive(Clone, Copy, Debug)]
pub struct StreamViewOptions {
    /// GPU page atlas, bytes (default [`DEFAULT_ATLAS_BYTES`]).
    pub atlas_bytes: u64,
    /// How a GeoTIFF dropped on the window is read (default: the reader's defaults).
    pub tiff: TiffSourceOptions,
    /// How a dropped file is streamed (page cache, leaf size; default
    /// [`StreamOptions::default`]).
    pub stream: StreamOptions,
}

impl Default for StreamViewOptions {
    fn default() -> Self {
        Self {
            atlas_bytes: DEFAULT_ATLAS_BYTES,
            tiff: TiffSourceOptions::default(),
            stream: StreamOptions::default(),
        }
    }
}

/// What a streamed viewer run did (written with `--report`).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct StreamViewReport {
    /// Frames drawn.
    pub frames: u32,
    /// The camera at the end.
    pub camera: ReportCamera,
    /// Frames with nodes drawn coarser than selected because pages were missing.
    pub frames_with_fallback: u32,
    /// Most levels a node was drawn coarser than selected.
    pub max_fallback_levels: u32,
    /// Selected nodes with no resident ancestor, over the run (0 while the coarsest
    /// levels are pinned).
    pub holes: u64,
    /// Pages a drawn node needed that the GPU atlas could not hold, over the run.
    pub pages_missing: u64,
    /// Pages written to the GPU atlas, over the run.
    pub page_uploads: u64,
    /// Most pages one frame read.
    pub max_frame_pages: u32,
    /// Pages read from the source into the CPU cache, over the run.
    pub pages_loaded: u64,
    /// Picks: the ground points hit, world metres.
    pub picks: Vec<[f64; 3]>,
    /// Brush applications (one per frame of a stroke on the terrain).
    pub dabs: u32,
    /// Time of one brush application (edit layer, pages, quadtree, picker), ms.
    pub dab_ms: ReportTimes,
    /// Strokes that changed the terrain.
    pub strokes: u32,
    /// Files written by saves, in order.
    pub saved: Vec<String>,
    /// Tiles (all levels) held edited at the end.
    pub edited_tiles: usize,
    /// Whether edits were left unsaved at the end.
    pub unsaved: bool,
    /// Messages shown (refused actions, errors), in order.
    pub messages: Vec<String>,
    /// Frame times after the first frame.
    pub frame_ms: ReportTimes,
}

struct Gpu {
    win: WindowGpu,
    renderer: TerrainRenderer,
}

struct StreamApp {
    opts: ViewerOptions,
    sopts: StreamViewOptions,
    terrain: StreamedTerrain,
    picker: StreamPicker,
    gpu: Option<Gpu>,
    error: Option<ViewerError>,
    control: CameraControl,
    keys: Keys,
    right_down: bool,
    cursor: Option<(f64, f64)>,
    lod: LodSettings,
    render: RenderSettings,
    boxes: bool,
    drawn: LodSelection,
    stream: StreamFrameStats,
    frame_stats: FrameStats,
    pick: Option<DVec3>,
    show_help: bool,
    status: String,
    brush_on: bool,
    brush: BrushKind,
    brush_radius: f32,
    brush_strength: f32,
    ctrl: bool,
    shift: bool,
    /// Undo and redo, by stroke, within the byte budget.
    history: EditHistory,
    /// F: the selection is made for the camera of the moment F was pressed.
    freeze: bool,
    frozen: Option<Camera>,
    hover: Option<DVec3>,
    dab_ms: Vec<f64>,
    times: FrameTimes,
    clock: FrameClock,
    frames_drawn: u32,
    screenshot_requested: Option<Option<PathBuf>>,
    report: StreamViewReport,
}

impl StreamApp {
    fn camera(&self) -> Camera {
        let size = self
            .gpu
            .as_ref()
            .map(|g| (g.win.config.width, g.win.config.height))
            .unwrap_or((1280, 720));
        self.control.camera_for(size)
    }

    fn say(&mut self, msg: String) {
        self.report.messages.push(msg.clone());
        self.status = msg;
    }

    fn over_ui(&mut self, (x, y): (f64, f64)) -> bool {
        self.gpu
            .as_ref()
            .is_some_and(|g| pointer_over_ui(g.win.egui_state.egui_ctx(), x, y))
    }

    /// The exact ground point under the cursor (loads its chunk if needed).
    fn cursor_hit(&mut self) -> Option<DVec3> {
        let (x, y) = self.cursor?;
        let cam = self.camera();
        let ray = WorldRay {
            origin: cam.position,
            dir: cam.pixel_ray(x as f32, y as f32),
            t_max: cam.far * 2.0,
        };
        match self.picker.closest_hit(&ray) {
            Ok(h) => h.map(|h| h.position),
            Err(e) => {
                self.say(format!("pick: {e}"));
                None
            }
        }
    }

    fn input(&mut self, ev: Input, ui: bool) {
        match ev {
            Input::Move(x, y) => self.cursor = Some((x, y)),
            Input::Button(ScriptButton::Left, true) => {
                if ui || self.cursor.is_some_and(|c| self.over_ui(c)) {
                    return;
                }
                if let Some(p) = self.cursor_hit() {
                    self.pick = Some(p);
                    self.report.picks.push(p.to_array());
                }
                if self.brush_on {
                    self.end_stroke();
                    self.history.begin_stroke();
                }
            }
            Input::Button(ScriptButton::Left, false) => self.end_stroke(),
            Input::Button(ScriptButton::Right, down) => {
                self.right_down = down && !ui && !self.cursor.is_some_and(|c| self.over_ui(c));
            }
            Input::Button(..) => {}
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
                if down && !ui && self.ctrl {
                    match code {
                        KeyCode::KeyS => self.save(None),
                        KeyCode::KeyZ => self.undo(self.shift),
                        KeyCode::KeyY => self.undo(true),
                        _ => {}
                    }
                } else if down && !ui {
                    match code {
                        KeyCode::KeyB => self.brush_on = !self.brush_on,
                        KeyCode::F12 => self.screenshot_requested = Some(None),
                        KeyCode::F1 => self.show_help = !self.show_help,
                        KeyCode::Home => self.control.home(&self.terrain),
                        KeyCode::KeyO => self.control.orbit = !self.control.orbit,
                        KeyCode::KeyF => self.freeze = !self.freeze,
                        KeyCode::KeyL => {
                            self.render.mode = match self.render.mode {
                                ShadeMode::Shaded => ShadeMode::LodColors,
                                ShadeMode::LodColors => ShadeMode::Shaded,
                            }
                        }
                        _ => {}
                    }
                }
                // Movement: not while Ctrl is held (Ctrl+S must not fly backwards).
                if !down || (!ui && !self.ctrl) {
                    self.keys.set(code, down);
                }
            }
        }
    }

    /// One brush application at the cursor, `dt` seconds' worth (strength is per
    /// second, as in the in-memory viewer).
    fn paint(&mut self, dt: f32) {
        let Some(hit) = self.cursor_hit() else { return };
        let dt = if dt.is_finite() { dt.max(0.0) } else { 0.0 };
        let b = Brush {
            kind: self.brush,
            center: glam::DVec2::new(hit.x, hit.z),
            radius: self.brush_radius,
            strength: (self.brush_strength * dt).clamp(0.0, 1.0e6),
        };
        let t0 = std::time::Instant::now();
        match self.terrain.apply_brush_recorded(&b, &mut self.history) {
            Ok(Some(_)) => {
                self.report.dabs += 1;
                self.follow_edits();
                self.dab_ms.push(t0.elapsed().as_secs_f64() * 1e3);
            }
            Ok(None) => {}
            Err(e) => self.say(format!("brush: {e}")),
        }
    }

    /// The picker follows the edits.
    fn follow_edits(&mut self) {
        for r in self.terrain.take_changed_rects() {
            self.picker.update_region(self.terrain.tree(), r);
        }
    }

    fn end_stroke(&mut self) {
        if self.history.end_stroke() {
            self.report.strokes += 1;
        }
    }

    fn undo(&mut self, redo: bool) {
        self.end_stroke();
        let r = if redo {
            self.terrain.redo(&mut self.history)
        } else {
            self.terrain.undo(&mut self.history)
        };
        match r {
            Ok(Some(_)) => self.say(if redo { "redone" } else { "undone" }.into()),
            Ok(None) => self.say(
                if redo {
                    "nothing to redo"
                } else {
                    "nothing to undo"
                }
                .into(),
            ),
            Err(e) => self.say(format!("undo: {e}")),
        }
        self.follow_edits();
    }

    /// Save to `path`, or to `--save-to` / the file the terrain came from (atomic:
    /// a failed save leaves the file as it was and the edits here).
    fn save(&mut self, path: Option<PathBuf>) {
        self.end_stroke();
        let Some(path) = path
            .or_else(|| self.opts.save_to.clone())
            .or_else(|| self.opts.source.clone())
        else {
            self.say("nowhere to save: give --save-to".into());
            return;
        };
        let is_tif = crate::heightfield::HeightFormat::of_path(&path).ok()
            == Some(crate::heightfield::HeightFormat::GeoTiff);
        if !is_tif {
            self.say(format!(
                "{}: a streamed terrain saves as a tiled GeoTIFF (.tif)",
                path.display()
            ));
            return;
        }
        match self.terrain.save(&path, &CogOptions::default()) {
            Ok(rep) => {
                let mut m = if rep.in_place {
                    format!(
                        "saved {} in place: {} changed tiles ({:.0} ms)",
                        path.display(),
                        rep.cog.tiles,
                        rep.ms
                    )
                } else {
                    format!(
                        "saved {} ({:.0} MiB, {:.1} s)",
                        path.display(),
                        rep.cog.file_bytes as f64 / (1u64 << 20) as f64,
                        rep.ms / 1e3
                    )
                };
                if let Some(w) = rep.warning {
                    m = format!("{m}; {w}");
                }
                self.report.saved.push(path.display().to_string());
                self.say(m);
            }
            Err(e) => self.say(format!("save failed, {} unchanged: {e}", path.display())),
        }
    }

    /// Open another file in place of this terrain (drop or a script's `drop`): a
    /// GeoTIFF is streamed with the options the viewer started with, any other
    /// heightmap is loaded (as the in-memory viewer loads it) and drawn through the same
    /// pages. The picker, renderer and undo history start over; on an error the
    /// terrain stays as it was.
    fn open_file(&mut self, path: &std::path::Path) {
        self.end_stroke();
        match self.load_terrain(path) {
            Ok((t, warnings)) => {
                for w in warnings {
                    self.say(w);
                }
                self.history.clear();
                self.pick = None;
                self.hover = None;
                self.frozen = None;
                self.control.home(&t);
                let (w, d) = (t.edits().info().width, t.edits().info().depth);
                self.terrain = t;
                self.opts.source = Some(path.to_path_buf());
                self.say(format!("opened {} ({w}×{d})", path.display()));
            }
            Err(e) => self.say(format!("not opened: {e}")),
        }
    }

    /// The terrain, picker and renderer for `path` (installed here), and the remarks.
    fn load_terrain(
        &mut self,
        path: &std::path::Path,
    ) -> Result<(StreamedTerrain, Vec<String>), String> {
        let tif = crate::heightfield::HeightFormat::of_path(path).ok()
            == Some(crate::heightfield::HeightFormat::GeoTiff);
        let mut warnings = Vec::new();
        let t = if tif {
            let (t, rep) = StreamedTerrain::open(path, &self.sopts.tiff, &self.sopts.stream)
                .map_err(|e| e.to_string())?;
            warnings.extend(rep.warnings);
            t
        } else {
            let (hf, note) = super::load_for_viewing(path, &self.opts.load)?;
            warnings.extend(note);
            let tree =
                QuadTree::build(&hf, self.sopts.stream.leaf_size).map_err(|e| e.to_string())?;
            let src = MemorySource::new(std::sync::Arc::new(hf), 256).map_err(|e| e.to_string())?;
            StreamedTerrain::new(std::sync::Arc::new(src), tree, &self.sopts.stream)
                .map_err(|e| e.to_string())?
        };
        let picker = StreamPicker::new(
            t.cache().source().clone(),
            t.tree(),
            StreamPickerOptions::default(),
        )
        .map_err(|e| e.to_string())?;
        if let Some(g) = self.gpu.as_mut() {
            g.renderer = TerrainRenderer::new_streamed(
                &g.win.device,
                g.win.config.format,
                DEPTH_FORMAT,
                &t,
                self.sopts.atlas_bytes,
            )
            .map_err(|e| e.to_string())?;
        }
        self.picker = picker;
        Ok((t, warnings))
    }

    /// The brush ring around `c`, at the height of the hit (the ground under the rest
    /// of the ring is not read: its pages may not be resident).
    fn ring_lines(&self, c: DVec3, lines: &mut Vec<DebugLine>) {
        let r = self.brush_radius as f64;
        ring_lines(c, r, self.terrain.origin(), |_, _| c.y + 0.5, lines);
    }

    fn scripted(&mut self, a: ScriptAction) {
        match a {
            ScriptAction::Key { code, down } => self.input(Input::Key(code, down), false),
            ScriptAction::Move(x, y) => {
                if self.right_down {
                    if let Some((px, py)) = self.cursor {
                        self.control.look((x - px) as f32, (y - py) as f32);
                    }
                }
                self.input(Input::Move(x, y), false);
            }
            ScriptAction::Button(b, down) => self.input(Input::Button(b, down), false),
            ScriptAction::Wheel(d) => self.input(Input::Wheel(d), false),
            ScriptAction::Screenshot(p) => self.screenshot_requested = Some(Some(p)),
            ScriptAction::Save(p) => self.save(Some(p)),
            ScriptAction::Undo => self.undo(false),
            ScriptAction::Redo => self.undo(true),
            ScriptAction::Drop(p) => self.open_file(&p),
        }
    }

    fn draw_frame(&mut self) -> bool {
        let dt = self
            .clock
            .tick(self.frames_drawn, &mut self.times, self.opts.fixed_dt);
        for a in actions_at(self.opts.script.as_ref(), self.frames_drawn) {
            self.scripted(a);
        }
        self.control.update(dt, &self.keys, &self.terrain, false);
        if self.history.in_stroke() && self.brush_on {
            self.paint(dt);
        }
        self.hover = if self.brush_on {
            self.cursor_hit()
        } else {
            None
        };
        let cam = self.camera();
        if !self.freeze {
            self.frozen = None;
        } else if self.frozen.is_none() {
            self.frozen = Some(cam);
        }
        let select_cam = self.frozen.unwrap_or(cam);
        match self.terrain.frame(&select_cam, &self.lod, &mut self.drawn) {
            Ok(st) => self.stream = st,
            Err(e) => {
                self.error = Some(ViewerError::Terrain(e.to_string()));
                return true;
            }
        }
        for e in self.terrain.cache_mut().take_errors() {
            self.say(e);
        }
        let st = self.stream;
        self.report.frames_with_fallback += (st.fallback_nodes > 0) as u32;
        self.report.max_fallback_levels =
            self.report.max_fallback_levels.max(st.max_fallback_levels);
        self.report.holes += st.holes as u64;
        self.report.pages_loaded = st.pages.loaded;
        let mut lines: Vec<DebugLine> = Vec::new();
        if self.boxes {
            node_box_lines(&self.drawn, self.terrain.extent(), &mut lines);
        }
        if let Some(f) = &self.frozen {
            frustum_lines(
                f.view_projection(self.terrain.origin()),
                [1.0; 4],
                &mut lines,
            );
        }
        if let Some(h) = self.hover {
            self.ring_lines(h, &mut lines);
        }
        if let Some(p) = self.pick {
            marker_lines(p, cam.position, self.terrain.origin(), &mut lines);
        }
        let last = run_over(
            self.opts.frames,
            self.opts.script.as_ref(),
            self.frames_drawn + 1,
        );
        let above = self.control.position.y
            - self
                .terrain
                .height_at_world(self.control.position.x, self.control.position.z);
        let Some(g) = self.gpu.as_mut() else {
            return false;
        };
        self.frame_stats = g.renderer.prepare_streamed(
            &g.win.device,
            &g.win.queue,
            &cam,
            &mut self.terrain,
            &self.drawn,
            &self.render,
            &lines,
        );
        let fs = self.frame_stats;
        self.report.pages_missing += fs.pages_missing as u64;
        self.report.page_uploads += fs.page_uploads as u64;
        self.report.max_frame_pages = self.report.max_frame_pages.max(fs.pages);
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
        let ms = self.times.last_ms();
        let pick = self.pick.map_or_else(
            || "no pick".to_string(),
            |p| format!("pick {:.1}, {:.1}, {:.1}", p.x, p.y, p.z),
        );
        let hud = format!(
            "{:.1} fps · {ms:.1} ms · {} nodes ({} fell back) · {} pages · {above:.0} m above ground · {pick}{}{}{} · F1 help",
            if ms > 0.0 { 1000.0 / ms } else { 0.0 },
            st.drawn,
            st.fallback_nodes,
            st.pages.resident,
            if self.terrain.has_unsaved_edits() {
                " · unsaved edits"
            } else {
                ""
            },
            if self.status.is_empty() { "" } else { " · " },
            self.status
        );
        let cache_budget = self.terrain.cache().options().budget_bytes;
        let atlas_slots = g.renderer.atlas_slots() as u64;
        let adapter = g.win.adapter_name.clone();
        let edited = self.terrain.edits().edited_tiles();
        let (lod, render, help) = (&mut self.lod, &mut self.render, &mut self.show_help);
        let toggles = (&mut self.boxes, &mut self.freeze);
        let mut brush = BrushUi {
            on: &mut self.brush_on,
            kind: &mut self.brush,
            radius: &mut self.brush_radius,
            strength: &mut self.brush_strength,
            edited_tiles: edited,
            history: self.history.stats(),
        };
        let extra = g.win.egui_pass(&mut enc, &view, |ctx| {
            stream_panel(
                ctx,
                &PanelFigures {
                    st: &st,
                    fs: &fs,
                    cache_budget,
                    atlas_slots,
                    adapter: &adapter,
                },
                lod,
                render,
                (toggles.0, toggles.1),
                &mut brush,
            );
            super::hud::hud_and_help(ctx, &hud, help);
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

    fn write_report(&mut self) {
        let Some(path) = self.opts.report.clone() else {
            return;
        };
        let p = self.control.position;
        self.report.frames = self.frames_drawn;
        self.report.camera = ReportCamera {
            position: p.to_array(),
            height_above_ground: p.y - self.terrain.height_at_world(p.x, p.z),
        };
        self.report.frame_ms = ReportTimes::of(&self.clock.measured_ms);
        self.report.dab_ms = ReportTimes::of(&self.dab_ms);
        self.report.edited_tiles = self.terrain.edits().edited_tiles();
        self.report.unsaved = self.terrain.has_unsaved_edits();
        if let Err(e) = write_report(&path, &self.report) {
            self.error = Some(ViewerError::Terrain(e));
        }
    }
}

impl Mode for StreamApp {
    fn open(&mut self, el: &ActiveEventLoop) -> Result<(), ViewerError> {
        let win = WindowGpu::new(el, "Terrane", self.opts.size.unwrap_or((1280, 720)))?;
        let renderer = TerrainRenderer::new_streamed(
            &win.device,
            win.config.format,
            DEPTH_FORMAT,
            &self.terrain,
            self.sopts.atlas_bytes,
        )?;
        self.gpu = Some(Gpu { win, renderer });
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
        if let WindowEvent::DroppedFile(p) = &event {
            let p = p.clone();
            self.open_file(&p);
            return;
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

/// Open the viewer on the streamed terrain `terrain` and run until the window closes
/// (or `frames` are drawn, or the script is over). Uses `opts`' window, frames,
/// screenshot, script, fixed step, report, `source` and `save_to` (where Ctrl+S
/// writes) and `history_budget` (undo; 0: [`DEFAULT_HISTORY_BUDGET`]).
pub fn run_streamed(
    terrain: StreamedTerrain,
    opts: ViewerOptions,
    sopts: StreamViewOptions,
) -> Result<StreamViewReport, ViewerError> {
    let tree = terrain.tree();
    let picker = StreamPicker::new(
        terrain.cache().source().clone(),
        tree,
        StreamPickerOptions::default(),
    )
    .map_err(|e| ViewerError::Terrain(e.to_string()))?;
    let control = CameraControl::looking_over(&terrain);
    let history = EditHistory::new(if opts.history_budget == 0 {
        DEFAULT_HISTORY_BUDGET
    } else {
        opts.history_budget
    });
    let app = StreamApp {
        opts,
        sopts,
        terrain,
        picker,
        gpu: None,
        error: None,
        control,
        keys: Keys::default(),
        right_down: false,
        cursor: None,
        lod: LodSettings::default(),
        render: RenderSettings::default(),
        boxes: false,
        drawn: LodSelection::default(),
        stream: StreamFrameStats::default(),
        frame_stats: FrameStats::default(),
        pick: None,
        show_help: false,
        status: String::new(),
        brush_on: false,
        brush: BrushKind::Raise,
        brush_radius: 30.0,
        brush_strength: 2.0,
        ctrl: false,
        shift: false,
        history,
        freeze: false,
        frozen: None,
        hover: None,
        dab_ms: Vec::new(),
        times: FrameTimes::new(300),
        clock: FrameClock::new(),
        frames_drawn: 0,
        screenshot_requested: None,
        report: StreamViewReport::default(),
    };
    run_mode(app).map(|a| a.report)
}
