//! The one terrain viewer (`terrane view`), for every terrain: a heightfield in memory
//! is the fully resident case of the one [`Terrain`] (its heights in a
//! `stream::ResidentSource`, every page resident), so the same [`TerrainPicker`], paged
//! renderer, [`EditHistory`], keys, panel, saves and report serve a generated terrain,
//! a PNG and a 32769² GeoTIFF alike.
//!
//! What it does: fly and orbit cameras that cannot get lost (Home frames the terrain);
//! exact picks on press; brush strokes in metres per second with a ring on the ground;
//! undo/redo per stroke within a byte budget; Ctrl+S (a `.tif` opened from disk is
//! saved in place, only the changed tiles; any other path is written whole, atomically,
//! in the format its extension names); a dropped file replaces the terrain; the
//! "Budgets" panel with the LOD, renderer, streaming and picking figures for any
//! terrain, the height× slider and the patch size (for terrains that fit in memory);
//! the HUD line, F1 help, F12 screenshots and scripted runs with a JSON report.
//! Input, edits, undo, saves and the frame all act on one `App`, so they stay together.

use super::camera_control::{CameraControl, Ground, Keys};
use super::hud::{hud_and_help, hud_line};
use super::props::ViewerProps;
use super::run::{
    actions_at, pointer_over_ui, present, run_over, screenshot_path, write_report, FrameClock,
    Input,
};
use super::script::{ScriptAction, ScriptButton};
use super::shell::{run_mode, Mode};
use super::window::WindowGpu;
use super::{
    heights_hash, load_for_viewing, ReportCamera, ReportHeightfield, ReportTimes, ViewerError,
    ViewerOptions, ViewerReport,
};
use crate::camera::Camera;
use crate::debug::{frustum_lines, marker_lines, node_box_lines, ring_lines, DebugLine};
use crate::heightfield::{HeightFormat, Heightfield, DEFAULT_MAX_SAMPLES};
use crate::picking::{PickerParams, TerrainPicker, WorldRay, DEFAULT_CHUNK_BUDGET};
use crate::render::{
    FrameStats, PropRenderer, RenderSettings, ShadeMode, TerrainRenderer, DEFAULT_ATLAS_BYTES,
    DEPTH_FORMAT,
};
use crate::stream::{CogOptions, HeightSource, TiffSourceOptions};
use crate::terrain::{
    Brush, EditHistory, LodSelection, QuadTree, StreamFrameStats, StreamOptions, Terrain,
    DEFAULT_HISTORY_BUDGET,
};
use crate::ui::{budgets_window, FrameTimes, PanelData, PanelState, StreamFigures};
use glam::{DVec2, DVec3};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use winit::event::WindowEvent;
use winit::event_loop::ActiveEventLoop;
use winit::keyboard::KeyCode;

/// How the viewer streams, beyond [`ViewerOptions`].
#[derive(Clone, Copy, Debug)]
pub struct StreamViewOptions {
    /// GPU page atlas, bytes (default [`DEFAULT_ATLAS_BYTES`]; a terrain in memory gets
    /// at least all its pages).
    pub atlas_bytes: u64,
    /// How a GeoTIFF dropped on the window is read (default: the reader's defaults).
    pub tiff: TiffSourceOptions,
    /// How a file is streamed (page cache, leaf size; default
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

struct Gpu {
    win: WindowGpu,
    renderer: TerrainRenderer,
}

struct App {
    opts: ViewerOptions,
    sopts: StreamViewOptions,
    terrain: Terrain,
    picker: TerrainPicker,
    gpu: Option<Gpu>,
    error: Option<ViewerError>,
    panel: PanelState,
    control: CameraControl,
    keys: Keys,
    right_down: bool,
    cursor: Option<(f64, f64)>,
    ctrl: bool,
    shift: bool,
    drawn: LodSelection,
    stream: StreamFrameStats,
    frame_stats: FrameStats,
    frozen: Option<Camera>,
    pick: Option<DVec3>,
    /// The terrain point under the cursor (the brush ring's centre).
    hover: Option<DVec3>,
    history: EditHistory,
    /// Edits since the terrain was opened or last saved.
    unsaved: bool,
    /// The height factor the terrain is at (the panel's "height ×").
    applied_factor: f32,
    show_help: bool,
    /// The last message (save, load, error), shown in the HUD.
    status: String,
    dab_ms: Vec<f64>,
    times: FrameTimes,
    clock: FrameClock,
    frames_drawn: u32,
    screenshot_requested: Option<Option<PathBuf>>,
    report: ViewerReport,
    /// Pages loaded by the terrains this one replaced (the report counts the run).
    loaded_before: u64,
    /// Edits so far (dabs, undos, redos, rescales): a save that began at another count
    /// leaves the terrain unsaved.
    edits: u64,
    /// A save running on a worker thread.
    saving: Option<Saving>,
    /// A file being opened on a worker thread (a first open builds the quadtree, a
    /// minute on a 32769² file): the terrain on screen stays until it is ready.
    opening: Option<Opening>,
    /// The latest progress report of the library's long work, for the overlay.
    progress: Arc<Mutex<Option<(String, u64, u64)>>>,
    /// Frames drawn while an open was running (scripts do not advance during them).
    waiting_frames: u32,
    /// The props layer while the panel has props on.
    props: Option<ViewerProps>,
    /// What the last cursor ray hit (terrain chunk or instance).
    last_target: Option<crate::picking::PickTarget>,
    /// The material rules the renderer draws with (the panel's, once applied).
    rules_applied: crate::look::Materials,
}

/// A save on a worker: the file, whether it is a GeoTIFF of the terrain, the edit count
/// when it began, the worker (its message).
struct Saving {
    path: PathBuf,
    tif: bool,
    edits_at_start: u64,
    job: std::thread::JoinHandle<Result<String, String>>,
}

/// A file being opened.
struct Opening {
    path: PathBuf,
    job: std::thread::JoinHandle<Result<(Terrain, Vec<String>), String>>,
}

/// Read `path` as a terrain (the worker's side of [`App::open_file`]): a GeoTIFF
/// streamed, another heightmap loaded and held resident.
fn open_terrain(
    path: &Path,
    sopts: &StreamViewOptions,
    load: &crate::heightfield::LoadOptions,
) -> Result<(Terrain, Vec<String>), String> {
    let mut notes = Vec::new();
    if HeightFormat::of_path(path).ok() == Some(HeightFormat::GeoTiff) {
        let (t, rep) =
            Terrain::open(path, &sopts.tiff, &sopts.stream).map_err(|e| e.to_string())?;
        notes.extend(rep.warnings);
        notes.extend(rep.tree.warnings);
        return Ok((t, notes));
    }
    let (hf, note) = load_for_viewing(path, load)?;
    notes.extend(note);
    let tree = QuadTree::build(&hf, sopts.stream.leaf_size).map_err(|e| e.to_string())?;
    Ok((resident(hf, tree, &sopts.stream)?, notes))
}

/// One frame's brush application at `at`: the panel's strength is per second, so a
/// frame applies `strength · dt` (frame-rate independent).
pub(super) fn dab(panel: &PanelState, at: DVec3, dt: f32) -> Brush {
    let dt = if dt.is_finite() { dt.max(0.0) } else { 0.0 };
    Brush {
        kind: panel.brush,
        center: DVec2::new(at.x, at.z),
        radius: panel.brush_radius,
        strength: (panel.brush_strength * dt).clamp(0.0, 1.0e6),
    }
}

/// `hf` as a fully resident terrain with `tree` ([`Terrain::resident`]).
fn resident(hf: Heightfield, tree: QuadTree, opts: &StreamOptions) -> Result<Terrain, String> {
    Terrain::resident(hf, tree, opts).map_err(|e| e.to_string())
}

impl App {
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

    /// Whether window pixel `(x, y)` is over an egui window (decided with the pointer
    /// where it is now, against the panel's last layout).
    fn over_ui(&mut self, (x, y): (f64, f64)) -> bool {
        self.gpu
            .as_ref()
            .is_some_and(|g| pointer_over_ui(g.win.egui_state.egui_ctx(), x, y))
    }

    /// The exact point under the cursor: the ground while the brush is on, whatever is in
    /// front (terrain or prop) otherwise (builds its chunk if needed).
    fn cursor_hit(&mut self) -> Option<DVec3> {
        let (x, y) = self.cursor?;
        let cam = self.camera();
        let ray = WorldRay {
            origin: cam.position,
            dir: cam.pixel_ray(x as f32, y as f32),
            t_max: cam.far * 2.0,
        };
        // The brush paints the ground under the props; a click picks what is in front.
        let hit = if self.panel.brush_on {
            self.picker.closest_terrain_hit(&ray)
        } else {
            self.picker.closest_hit(&ray)
        };
        match hit {
            Ok(h) => {
                self.last_target = h.map(|h| h.target);
                h.map(|h| h.position)
            }
            Err(e) => {
                self.say(format!("pick: {e}"));
                None
            }
        }
    }

    /// One input, from the window (`ui`: egui took it) or a script.
    fn input(&mut self, ev: Input, ui: bool) {
        match ev {
            Input::Move(x, y) => self.cursor = Some((x, y)),
            Input::Button(ScriptButton::Left, true) => {
                if ui || self.cursor.is_some_and(|c| self.over_ui(c)) {
                    return;
                }
                // A pick happens on the press itself, even if the button is released
                // before the next frame.
                if let Some(p) = self.cursor_hit() {
                    self.pick = Some(p);
                    self.report.picks.push(p.to_array());
                    if let Some((q, name)) = self
                        .props
                        .as_ref()
                        .and_then(|v| v.picked(self.last_target?))
                    {
                        let msg = format!("picked a {name} (chunk {:?}, #{})", q.chunk, q.index);
                        self.say(msg);
                    }
                }
                if self.panel.brush_on {
                    self.end_stroke();
                    self.history.begin_stroke();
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
                    let p = &mut self.panel;
                    match (code, self.ctrl) {
                        (KeyCode::F12, _) => self.screenshot_requested = Some(None),
                        (KeyCode::F1, _) => self.show_help = !self.show_help,
                        (KeyCode::Home, _) => self.control.home(&self.terrain),
                        (KeyCode::KeyS, true) => self.save(None),
                        (KeyCode::KeyZ, true) => self.undo(self.shift),
                        (KeyCode::KeyY, true) => self.undo(true),
                        (KeyCode::KeyO, false) => p.orbit = !p.orbit,
                        (KeyCode::KeyB, false) => p.brush_on = !p.brush_on,
                        (KeyCode::KeyF, false) => p.freeze = !p.freeze,
                        (KeyCode::KeyL, false) => p.lod_colors = !p.lod_colors,
                        (KeyCode::KeyG, false) => p.look.debug = !p.look.debug,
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

    /// One brush application at the cursor, `dt` seconds' worth.
    fn paint(&mut self, dt: f32) {
        let Some(hit) = self.cursor_hit() else { return };
        let b = dab(&self.panel, hit, dt);
        let t0 = std::time::Instant::now();
        match self.terrain.apply_brush_recorded(&b, &mut self.history) {
            Ok(Some(_)) => {
                self.report.dabs += 1;
                self.unsaved = true;
                self.edits += 1;
                self.follow_edits();
                self.dab_ms.push(t0.elapsed().as_secs_f64() * 1e3);
            }
            Ok(None) => {}
            Err(e) => self.say(format!("brush: {e}")),
        }
    }

    /// The picker follows the edits (the renderer takes the changed pages itself).
    fn follow_edits(&mut self) {
        for r in self.terrain.take_changed_rects() {
            if let Err(e) = self.picker.update_from(&self.terrain, r) {
                self.say(format!("pick: {e}"));
            }
            if let Some(p) = self.props.as_mut() {
                p.edited(r);
            }
        }
    }

    fn end_stroke(&mut self) {
        if self.history.end_stroke() {
            self.report.strokes += 1;
            self.control.set_bounds(&self.terrain);
        }
    }

    fn undo(&mut self, redo: bool) {
        self.end_stroke();
        let r = if redo {
            self.terrain.redo(&mut self.history)
        } else {
            self.terrain.undo(&mut self.history)
        };
        let m = match r {
            Ok(Some(_)) => {
                self.unsaved = true;
                self.edits += 1;
                if redo { "redone" } else { "undone" }.to_string()
            }
            Ok(None) => if redo {
                "nothing to redo"
            } else {
                "nothing to undo"
            }
            .to_string(),
            Err(e) => format!("undo: {e}"),
        };
        self.say(m);
        self.follow_edits();
        self.control.set_bounds(&self.terrain);
    }

    fn save_path(&self) -> Option<&Path> {
        self.opts.save_to.as_deref().or(self.opts.source.as_deref())
    }

    /// Save to `path`, or to `--save-to` / the file the terrain came from. A `.tif`
    /// over the file the terrain was opened from is saved in place (only the changed
    /// tiles, journaled; fast, at once); any other save writes the whole file on a worker
    /// thread (a `.tif` from a frozen copy of the edits, another format from the heights
    /// of a terrain that fits in memory), atomically, with a progress overlay, while the
    /// terrain can still be flown and edited. A failed save leaves the file as it was and
    /// the edits here.
    fn save(&mut self, path: Option<PathBuf>) {
        self.end_stroke();
        self.finish_save(true);
        let Some(path) = path.or_else(|| self.save_path().map(Path::to_path_buf)) else {
            self.say("nothing to save to: start with --heightmap FILE or --save-to FILE".into());
            return;
        };
        let opts = CogOptions::default();
        let tif = HeightFormat::of_path(&path).ok() == Some(HeightFormat::GeoTiff);
        if tif && self.terrain.saves_in_place(&path, &opts) {
            let r = self.terrain.save(&path, &opts).map(|rep| {
                let m = format!(
                    "saved {} in place: {} changed tiles ({:.0} ms)",
                    path.display(),
                    rep.cog.tiles,
                    rep.ms
                );
                match rep.warning {
                    Some(w) => format!("{m}; {w}"),
                    None => m,
                }
            });
            let now = self.edits;
            self.saved(&path, r.map_err(|e| e.to_string()), now);
            return;
        }
        let shown = path.display().to_string();
        let job: Box<dyn FnOnce() -> Result<String, String> + Send> = if tif {
            let w = self.terrain.whole_save(&path, &opts);
            Box::new(move || {
                let rep = w.run().map_err(|e| e.to_string())?;
                let m = format!(
                    "saved {shown} ({} bytes, {:.1} s)",
                    rep.cog.file_bytes,
                    rep.ms / 1e3
                );
                Ok(match rep.warning {
                    Some(w) => format!("{m}; {w}"),
                    None => m,
                })
            })
        } else {
            match self.terrain.to_heightfield(DEFAULT_MAX_SAMPLES) {
                Ok(hf) => {
                    let p = path.clone();
                    Box::new(move || {
                        let r = hf.save(&p).map_err(|e| e.to_string())?;
                        Ok(format!("saved {shown} ({} bytes, {:?})", r.bytes, r.format))
                    })
                }
                Err(e) => {
                    let now = self.edits;
                    self.saved(&path, Err(e.to_string()), now);
                    return;
                }
            }
        };
        *self.progress.lock().unwrap_or_else(|e| e.into_inner()) = None;
        self.saving = Some(Saving {
            path,
            tif,
            edits_at_start: self.edits,
            job: std::thread::spawn(job),
        });
    }

    /// A save finished: the message, the report, the unsaved flag (still set when the
    /// terrain was edited while a worker wrote it).
    fn saved(&mut self, path: &Path, r: Result<String, String>, edits_at_start: u64) {
        match r {
            Ok(m) => {
                self.unsaved = self.edits != edits_at_start;
                self.report.saved.push(path.display().to_string());
                self.say(m);
            }
            Err(e) => self.say(format!("not saved, {} unchanged: {e}", path.display())),
        }
    }

    /// Take in a finished save (`wait`: wait for it).
    fn finish_save(&mut self, wait: bool) {
        if !self
            .saving
            .as_ref()
            .is_some_and(|s| wait || s.job.is_finished())
        {
            return;
        }
        let Some(Saving {
            path,
            tif,
            edits_at_start,
            job,
        }) = self.saving.take()
        else {
            return;
        };
        let r = job
            .join()
            .unwrap_or_else(|_| Err("the save panicked".into()));
        if tif && r.is_ok() {
            self.terrain
                .saved_whole(&path, self.edits != edits_at_start);
        }
        self.saved(&path, r, edits_at_start);
    }

    /// Whether a file is being opened or saved on a worker.
    fn busy(&self) -> bool {
        self.opening.is_some() || self.saving.is_some()
    }

    /// Make `t` the viewer's terrain: a picker and a renderer for it, a fresh undo
    /// history, the camera's bounds. Errors leave the old terrain in place.
    fn replace_terrain(&mut self, t: Terrain) -> Result<(), String> {
        let picker = new_picker(&t).map_err(|e| e.to_string())?;
        if let Some(g) = self.gpu.as_mut() {
            g.renderer = new_renderer(&g.win, &t, self.sopts.atlas_bytes)?;
        }
        self.picker = picker;
        self.loaded_before += self.terrain.cache().stats().loaded;
        self.terrain = t;
        // The props follow the new ground (made again at the next frame).
        self.props = None;
        self.history.clear();
        self.frozen = None;
        self.hover = None;
        self.panel.leaf_size = self.terrain.tree().leaf_size();
        self.control.set_bounds(&self.terrain);
        Ok(())
    }

    /// Open another file in place of this terrain (drop or a script's `drop`), on a
    /// worker thread: a GeoTIFF is streamed with the options the viewer started with,
    /// any other heightmap is loaded (with the viewer's load options) and held
    /// resident. Frames go on meanwhile, with an overlay of the progress; when it is
    /// ready the camera frames it and Ctrl+S writes back to it. An open asked for while
    /// one runs waits for it first.
    fn open_file(&mut self, path: &Path) {
        self.end_stroke();
        self.finish_open(true);
        self.finish_save(true);
        *self.progress.lock().unwrap_or_else(|e| e.into_inner()) = None;
        let (p, sopts, load) = (path.to_path_buf(), self.sopts, self.opts.load);
        let job = std::thread::spawn(move || open_terrain(&p, &sopts, &load));
        self.opening = Some(Opening {
            path: path.to_path_buf(),
            job,
        });
    }

    /// Install the file being opened once its worker is done (`wait`: wait for it).
    fn finish_open(&mut self, wait: bool) {
        if !self
            .opening
            .as_ref()
            .is_some_and(|o| wait || o.job.is_finished())
        {
            return;
        }
        let Some(Opening { path, job }) = self.opening.take() else {
            return;
        };
        let opened = job
            .join()
            .unwrap_or_else(|_| Err("the open panicked".into()));
        let discarded = self.unsaved;
        match opened.and_then(|(t, notes)| self.replace_terrain(t).map(|()| notes)) {
            Ok(notes) => {
                if discarded {
                    self.say("the previous terrain's edits were not saved".into());
                }
                for n in notes {
                    self.say(n);
                }
                self.applied_factor = 1.0;
                self.panel.height_factor = 1.0;
                self.panel.height_factor_edit = 1.0;
                self.pick = None;
                self.unsaved = false;
                self.control.home(&self.terrain);
                self.opts.source = Some(path.clone());
                let i = self.terrain.edits().info();
                let (w, d) = (i.width, i.depth);
                self.say(format!("opened {} ({w}×{d})", path.display()));
            }
            Err(e) => self.say(format!("not opened: {e}")),
        }
    }

    /// The terrain's heights rebuilt in memory by `f` (the heights and the quadtree
    /// leaf size to use): the height× slider and the patch size. Terrains past
    /// [`DEFAULT_MAX_SAMPLES`] say so and stay.
    fn rebuild(
        &mut self,
        leaf: u32,
        f: impl FnOnce(&mut Heightfield) -> Result<(), String>,
    ) -> Result<(), String> {
        self.end_stroke();
        self.finish_save(true);
        let mut hf = self
            .terrain
            .to_heightfield(DEFAULT_MAX_SAMPLES)
            .map_err(|e| format!("{e} (height × and the patch size need the terrain in memory)"))?;
        f(&mut hf)?;
        let tree = QuadTree::build(&hf, leaf).map_err(|e| e.to_string())?;
        let t = resident(hf, tree, &self.sopts.stream)?;
        self.replace_terrain(t)
    }

    /// Scale every height so the terrain is `factor` × as loaded (the panel's
    /// "height ×"); the quadtree, picker and renderer are rebuilt and the undo history
    /// starts over (its samples are of the old scale).
    fn rescale(&mut self, factor: f32) {
        let k = factor / self.applied_factor;
        let leaf = self.terrain.tree().leaf_size();
        let r = if factor.is_finite() && factor > 0.0 && k.is_finite() {
            self.rebuild(leaf, |hf| {
                for h in hf.heights_mut() {
                    *h *= k;
                }
                Ok(())
            })
        } else {
            Err(format!("height factor {factor}"))
        };
        match r {
            Ok(()) => {
                self.applied_factor = factor;
                self.unsaved = true;
                self.edits += 1;
                self.say(format!("heights × {factor:.2} (undo history cleared)"));
            }
            Err(e) => {
                self.panel.height_factor = self.applied_factor;
                self.panel.height_factor_edit = self.applied_factor;
                self.say(format!("not rescaled: {e}"));
            }
        }
    }

    /// The panel's leaf size changed: rebuild the quadtree over the same heights.
    fn rebuild_leaf_size(&mut self) {
        let leaf = self.panel.leaf_size;
        if leaf == self.terrain.tree().leaf_size() {
            return;
        }
        if let Err(e) = self.rebuild(leaf, |_| Ok(())) {
            self.panel.leaf_size = self.terrain.tree().leaf_size();
            self.say(format!("leaf size {leaf}: {e}"));
        }
    }

    /// The brush ring around `c`, at the height of the hit (the ground under the rest
    /// of the ring may not be resident).
    fn ring_lines(&self, c: DVec3, lines: &mut Vec<DebugLine>) {
        let r = self.panel.brush_radius as f64;
        ring_lines(c, r, self.terrain.origin(), |_, _| c.y + 0.5, lines);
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
            ScriptAction::Drop(p) => self.open_file(&p),
            ScriptAction::Save(p) => self.save(Some(p)),
            ScriptAction::Undo => self.undo(false),
            ScriptAction::Redo => self.undo(true),
            ScriptAction::Screenshot(p) => self.screenshot_requested = Some(Some(p)),
        }
    }

    fn write_report(&mut self) {
        let Some(path) = self.opts.report.clone() else {
            return;
        };
        let p = self.control.position;
        let h = self.history.stats();
        let r = &mut self.report;
        r.props = self.props.as_ref().map(|p| p.figures);
        // Frames by the script's clock (not those drawn while a file was opening).
        r.frames = self.frames_drawn - self.waiting_frames;
        r.camera = ReportCamera {
            position: p.to_array(),
            height_above_ground: self.control.height_above_ground(&self.terrain),
        };
        let i = self.terrain.edits().info();
        r.heightfield = ReportHeightfield {
            width: i.width,
            depth: i.depth,
            // Hashed when the terrain fits in memory.
            hash: self
                .terrain
                .to_heightfield(DEFAULT_MAX_SAMPLES)
                .map(|hf| heights_hash(&hf))
                .unwrap_or_default(),
        };
        r.undo_depth = h.undo_depth;
        r.redo_depth = h.redo_depth;
        r.frame_ms = ReportTimes::of(&self.clock.measured_ms);
        r.dab_ms = ReportTimes::of(&self.dab_ms);
        r.edited_tiles = self.terrain.edits().edited_tiles();
        r.unsaved = self.unsaved;
        if let Err(e) = write_report(&path, &self.report) {
            self.error = Some(ViewerError::Terrain(e));
        }
    }

    /// The props' frame: made, remade (density) or dropped as the panel says, then
    /// stepped (chunks around the eye, picker, herd, cull, nearest to the cursor).
    fn step_props(&mut self, cam: &Camera, dt: f32) {
        let want = self.panel.props;
        if let Some(p) = &mut self.props {
            if !want || p.density != self.panel.props_density {
                p.leave(&mut self.picker);
                self.props = None;
            }
        }
        if want && self.props.is_none() {
            match ViewerProps::new(&self.terrain, self.panel.props_density) {
                Ok(p) => self.props = Some(p),
                Err(e) => {
                    self.say(format!("props: {e}"));
                    self.panel.props = false;
                    return;
                }
            }
        }
        let cursor = if self.panel.nearest && self.props.is_some() {
            self.cursor_hit()
                .map(|p| (p - self.terrain.origin()).as_vec3())
        } else {
            None
        };
        let Some(p) = self.props.as_mut() else {
            return;
        };
        if let Err(e) = p.step(
            &mut self.terrain,
            &mut self.picker,
            cam,
            cursor,
            dt,
            &self.panel,
        ) {
            self.say(format!("props: {e}"));
        }
    }

    /// Draw one frame; true when the last frame was drawn.
    fn draw_frame(&mut self) -> bool {
        // The readout shows the real frame time; the simulation takes at most 0.25 s
        // per frame (or the fixed step).
        let dt = self
            .clock
            .tick(self.frames_drawn, &mut self.times, self.opts.fixed_dt);
        self.finish_open(false);
        self.finish_save(false);
        // The script's clock: frames drawn while an open or a save ran on a worker do
        // not count, so a script sees its result on the next frame, however long it took.
        let script_frame = self.frames_drawn - self.waiting_frames;
        if self.busy() {
            self.waiting_frames += 1;
        } else {
            for a in actions_at(self.opts.script.as_ref(), script_frame) {
                self.scripted(a);
            }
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
            self.control.home(&self.terrain);
        }
        if self.panel.height_factor != self.applied_factor {
            self.rescale(self.panel.height_factor);
        }
        self.control.orbit = self.panel.orbit;
        self.control
            .update(dt, &self.keys, &self.terrain, self.panel.underground);
        if self.history.in_stroke() && self.panel.brush_on {
            self.paint(dt);
        }
        self.hover = if self.panel.brush_on {
            self.cursor_hit()
        } else {
            None
        };
        self.rebuild_leaf_size();
        let cam = self.camera();
        if !self.panel.freeze {
            self.frozen = None;
        } else if self.frozen.is_none() {
            self.frozen = Some(cam);
        }
        let select_cam = self.frozen.unwrap_or(cam);
        match self
            .terrain
            .frame(&select_cam, &self.panel.lod, &mut self.drawn)
        {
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
        self.report.pages_loaded = self.loaded_before + st.pages.loaded;
        self.step_props(&cam, dt);
        let o = self.terrain.origin();
        let mut lines: Vec<DebugLine> = Vec::new();
        if let Some(p) = &self.props {
            p.lines(&mut lines);
        }
        if self.panel.boxes {
            node_box_lines(&self.drawn, self.terrain.extent(), &mut lines);
        }
        if let Some(f) = &self.frozen {
            frustum_lines(f.view_projection(o), [1.0; 4], &mut lines);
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
            look: self.panel.look,
            ..RenderSettings::default()
        };
        let height_range = {
            let [lo, hi] = self.terrain.tree().min_max(self.terrain.tree().root());
            (lo, hi)
        };
        let last = !self.busy()
            && run_over(
                self.opts.frames,
                self.opts.script.as_ref(),
                self.frames_drawn - self.waiting_frames + 1,
            );
        let above = self.control.height_above_ground(&self.terrain);
        let picker = self.picker.cache_stats();
        let history = self.history.stats();
        let save_path = self.save_path().map(Path::to_path_buf);
        let cache_budget = self.terrain.cache().options().budget_bytes;
        let edited_tiles = self.terrain.edits().edited_tiles();
        let unsaved = self.unsaved;
        let Some(g) = self.gpu.as_mut() else {
            return false;
        };
        if self.panel.materials != self.rules_applied {
            match g.renderer.set_rules(&g.win.queue, &self.panel.materials) {
                Ok(()) => self.rules_applied = self.panel.materials.clone(),
                Err(e) => {
                    // Rules the panel cannot draw (e.g. a band made empty): back to the
                    // last ones that worked.
                    self.say(format!("materials: {e}"));
                    self.panel.materials = self.rules_applied.clone();
                }
            }
        }
        let Some(g) = self.gpu.as_mut() else {
            return false;
        };
        self.frame_stats = g.renderer.prepare_streamed(
            &g.win.device,
            &g.win.queue,
            &cam,
            &mut self.terrain,
            &self.drawn,
            &settings,
            &lines,
        );
        if let Some(p) = self.props.as_mut() {
            if p.renderer.is_none() {
                match PropRenderer::new(
                    &g.win.device,
                    g.win.config.format,
                    DEPTH_FORMAT,
                    &p.draw_types(),
                ) {
                    Ok(r) => p.renderer = Some(r),
                    Err(e) => self.error = Some(ViewerError::Terrain(e.to_string())),
                }
            }
            let origin = self.terrain.origin();
            if let Some(r) = p.renderer.as_mut() {
                r.set_fog_base(g.renderer.fog_base());
                p.figures.draw = r.prepare(
                    &g.win.device,
                    &g.win.queue,
                    &cam,
                    origin,
                    &settings,
                    &p.lists,
                );
            }
        }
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
            if let Some(r) = self.props.as_ref().and_then(|p| p.renderer.as_ref()) {
                r.render(&mut pass);
            }
        }
        // egui on top, in a pass that keeps the terrain.
        let adapter = g.win.adapter_name.clone();
        let data = PanelData {
            lod: &self.drawn.stats,
            frame: &fs,
            picker: &picker,
            stream: StreamFigures {
                frame: st,
                cache_budget,
                atlas_slots: g.renderer.atlas_slots() as u64,
                edited_tiles,
                unsaved,
            },
            times: &self.times,
            pick: self.pick,
            camera: cam.position,
            adapter: &adapter,
            history,
            save_path: save_path.as_deref(),
            props: self.props.as_ref().map(|p| &p.figures),
            texture_bytes: g.renderer.texture_bytes(),
            height_range,
        };
        let hud = hud_line(
            &self.times,
            &self.drawn.stats,
            above,
            self.pick,
            &self.status,
        );
        let panel = &mut self.panel;
        let help = &mut self.show_help;
        let busy = self
            .opening
            .as_ref()
            .map(|o| format!("opening {}", o.path.display()))
            .or_else(|| {
                self.saving
                    .as_ref()
                    .map(|s| format!("saving {}", s.path.display()))
            })
            .map(|what| {
                let p = self
                    .progress
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .clone();
                (what, p)
            });
        let extra = g.win.egui_pass(&mut enc, &view, |ctx| {
            budgets_window(ctx, panel, &data);
            hud_and_help(ctx, &hud, help);
            if let Some((what, p)) = &busy {
                progress_overlay(ctx, what, p.as_ref());
            }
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

/// The centred overlay while a file opens or saves: what, and the library's latest
/// report.
fn progress_overlay(ctx: &egui::Context, what: &str, p: Option<&(String, u64, u64)>) {
    egui::Window::new("Working")
        .anchor(egui::Align2::CENTER_CENTER, [0.0, 0.0])
        .collapsible(false)
        .resizable(false)
        .show(ctx, |ui| {
            ui.label(what);
            match p {
                Some((task, done, total)) => {
                    ui.label(task.as_str());
                    ui.add(
                        egui::ProgressBar::new(*done as f32 / (*total).max(1) as f32)
                            .show_percentage(),
                    );
                }
                None => {
                    ui.spinner();
                }
            }
        });
}

/// The paged renderer for `t`: a terrain in memory gets an atlas that holds all its
/// pages, a streamed one `atlas_bytes`.
fn new_renderer(win: &WindowGpu, t: &Terrain, atlas_bytes: u64) -> Result<TerrainRenderer, String> {
    let info = t.edits().info();
    let all = info.all_keys().count() as u64 * info.tile_samples() as u64 * 4;
    let bytes = if t.edits().base().is_resident() {
        atlas_bytes.max(all)
    } else {
        atlas_bytes
    };
    TerrainRenderer::new_streamed(
        &win.device,
        &win.queue,
        win.config.format,
        DEPTH_FORMAT,
        t,
        bytes,
    )
    .map_err(|e| e.to_string())
}

impl Mode for App {
    fn open(&mut self, el: &ActiveEventLoop) -> Result<(), ViewerError> {
        let win = WindowGpu::new(el, "Terrane", self.opts.size.unwrap_or((1280, 720)))?;
        let mut renderer = new_renderer(&win, &self.terrain, self.sopts.atlas_bytes)
            .map_err(ViewerError::Terrain)?;
        if self.opts.splat.is_some() || self.opts.materials != Default::default() {
            renderer
                .set_materials(
                    &win.device,
                    &win.queue,
                    &self.opts.materials,
                    self.opts.splat.as_ref(),
                )
                .map_err(|e| ViewerError::Terrain(e.to_string()))?;
        }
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

/// Run the viewer on `terrain` until the window closes (or `frames` are drawn, or the
/// script is over). Uses every field of `opts`: the window, frames, screenshot,
/// script, fixed step, report, `source` and `save_to` (where Ctrl+S writes),
/// `history_budget` (undo; 0: [`DEFAULT_HISTORY_BUDGET`]) and `load` (dropped files).
/// Errors, never panics, for no display, no adapter or a terrain too large for the
/// GPU.
pub fn run_with(
    terrain: Terrain,
    opts: ViewerOptions,
    sopts: StreamViewOptions,
) -> Result<ViewerReport, ViewerError> {
    let picker = new_picker(&terrain).map_err(|e| ViewerError::Terrain(e.to_string()))?;
    let control = CameraControl::looking_over(&terrain);
    let history = EditHistory::new(if opts.history_budget == 0 {
        DEFAULT_HISTORY_BUDGET
    } else {
        opts.history_budget
    });
    let panel_rules = opts.materials.clone();
    let panel = PanelState {
        leaf_size: terrain.tree().leaf_size(),
        props: !opts.no_props,
        look: opts.look,
        sun_edit: [opts.look.sun.azimuth_deg, opts.look.sun.elevation_deg],
        light_edit: opts.look.light,
        materials: opts.materials.clone(),
        water_level: opts.look.water.map_or_else(
            || {
                // Default slider position: a quarter of the way up the relief.
                let [lo, hi] = terrain.tree().min_max(terrain.tree().root());
                lo + (hi - lo) * 0.25
            },
            |w| w.level_m,
        ),
        ..PanelState::default()
    };
    let app = App {
        opts,
        sopts,
        terrain,
        picker,
        gpu: None,
        error: None,
        panel,
        control,
        keys: Keys::default(),
        right_down: false,
        cursor: None,
        ctrl: false,
        shift: false,
        drawn: LodSelection::default(),
        stream: StreamFrameStats::default(),
        frame_stats: FrameStats::default(),
        frozen: None,
        pick: None,
        hover: None,
        history,
        unsaved: false,
        applied_factor: 1.0,
        show_help: false,
        status: String::new(),
        dab_ms: Vec::new(),
        times: FrameTimes::new(300),
        clock: FrameClock::new(),
        frames_drawn: 0,
        screenshot_requested: None,
        report: ViewerReport::default(),
        loaded_before: 0,
        edits: 0,
        saving: None,
        opening: None,
        progress: Arc::new(Mutex::new(None)),
        waiting_frames: 0,
        props: None,
        last_target: None,
        rules_applied: panel_rules,
    };
    // The library's progress reports feed the overlay (and whatever sink was there).
    let before = crate::progress::current_sink();
    let (latest, chained) = (app.progress.clone(), before.clone());
    crate::progress::set_sink(Some(Arc::new(move |r: &crate::progress::Report| {
        *latest.lock().unwrap_or_else(|e| e.into_inner()) =
            Some((r.task.to_string(), r.done, r.total));
        if let Some(b) = &chained {
            b(r);
        }
    })));
    let r = run_mode(app).map(|a| a.report);
    crate::progress::set_sink(before);
    r
}

/// [`run_with`] with the default view options (the terrain's leaf size): the viewer
/// for a terrain of any source, e.g. [`Terrain::new`] over a heightfield.
pub fn run(terrain: Terrain, opts: ViewerOptions) -> Result<ViewerReport, ViewerError> {
    let sopts = StreamViewOptions {
        stream: StreamOptions {
            leaf_size: terrain.tree().leaf_size(),
            ..StreamOptions::default()
        },
        ..StreamViewOptions::default()
    };
    run_with(terrain, opts, sopts)
}

/// The viewer's picker of `t`: paged for every terrain (chunks built when the cursor
/// first reaches them), so opening a file never waits on a whole build; its hits are
/// those of a picker built up front.
fn new_picker(t: &Terrain) -> Result<TerrainPicker, crate::picking::PickerError> {
    TerrainPicker::paged(
        t.edits().clone(),
        t.tree(),
        PickerParams {
            // The props near the eye come and go chunk by chunk (thousands of
            // instances): the linear builder rebuilds the TLAS about ten times faster.
            tlas_builder: crate::spatial::bvh::Builder::Lbvh,
            ..PickerParams::default()
        },
        DEFAULT_CHUNK_BUDGET,
    )
}
