//! What both viewers share for scripted, reproducible runs: the one input type window
//! events and script lines become, the pointer-over-panel rule, the frame clock
//! (measured time, the fixed step, the script's actions of each frame) and the JSON
//! reports.

use super::script::{Script, ScriptAction, ScriptButton};
use crate::heightfield::Heightfield;
use crate::ui::FrameTimes;
use std::path::{Path, PathBuf};
use std::time::Instant;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::keyboard::{KeyCode, PhysicalKey};

/// What a run did, written as JSON by `--report` (for tests and bug reports): the
/// same fields for every terrain.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ViewerReport {
    /// Frames drawn, by the script's clock (frames drawn while a dropped file was
    /// opening on a worker are not counted, so a scripted run's count is exact).
    pub frames: u32,
    /// The camera at the end.
    pub camera: ReportCamera,
    /// The terrain at the end (hashed when it fits in memory).
    pub heightfield: ReportHeightfield,
    /// Brush strokes that changed the terrain.
    pub strokes: u32,
    /// Brush applications (one per painted frame).
    pub dabs: u32,
    /// Time of one brush application (edit layer, pages, quadtree, picker), ms.
    pub dab_ms: ReportTimes,
    /// Strokes that can be undone at the end.
    pub undo_depth: u32,
    /// Strokes that can be redone at the end.
    pub redo_depth: u32,
    /// Every pick, world metres, in order.
    pub picks: Vec<[f64; 3]>,
    /// Files saved, in order.
    pub saved: Vec<String>,
    /// Tiles (all levels) held edited at the end.
    pub edited_tiles: usize,
    /// Whether edits were left unsaved at the end.
    pub unsaved: bool,
    /// Frames with nodes drawn coarser than selected because pages were missing (0
    /// for a terrain held in memory: every page is resident).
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
    /// Frame times as measured (not the fixed step), milliseconds.
    pub frame_ms: ReportTimes,
    /// Messages the run showed (saves, loads, refused actions, errors), in order.
    pub messages: Vec<String>,
    /// The props layer's figures of the last frame (`None` with props off).
    pub props: Option<crate::ui::PropFigures>,
}

/// The camera in a [`ViewerReport`].
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ReportCamera {
    /// World position, metres.
    pub position: [f64; 3],
    /// Height above the ground under it, metres.
    pub height_above_ground: f64,
}

/// The terrain in a [`ViewerReport`].
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ReportHeightfield {
    /// Samples per row.
    pub width: u32,
    /// Rows.
    pub depth: u32,
    /// FNV-1a (64-bit) of the heights' bits, row-major, as 16 hex digits.
    pub hash: String,
}

/// Frame-time summary in a [`ViewerReport`].
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct ReportTimes {
    /// Median, ms.
    pub median: f64,
    /// 99th percentile (nearest rank), ms.
    pub p99: f64,
}

/// FNV-1a of a heightfield's heights (their bit patterns), as 16 hex digits: equal
/// hashes mean equal terrains, for scripted-run checks.
pub fn heights_hash(hf: &Heightfield) -> String {
    bits_hash(hf.heights().iter().copied())
}

/// FNV-1a (64-bit) of `values`' bit patterns, little-endian, as 16 hex digits.
pub(super) fn bits_hash(values: impl Iterator<Item = f32>) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in values {
        for b in v.to_bits().to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

impl ReportTimes {
    /// Median and 99th percentile (nearest rank) of `ms`.
    pub(super) fn of(ms: &[f64]) -> Self {
        let mut v = ms.to_vec();
        v.sort_by(|a, b| a.total_cmp(b));
        let pct = |q: f64| {
            v.get(((v.len() as f64 * q).ceil() as usize).saturating_sub(1))
                .copied()
                .unwrap_or(0.0)
        };
        Self {
            median: pct(0.5),
            p99: pct(0.99),
        }
    }
}

/// Whether a run is over after `drawn` frames: at `frames`, or one frame past the
/// script's last action.
pub(super) fn run_over(frames: Option<u32>, script: Option<&Script>, drawn: u32) -> bool {
    match (frames, script) {
        (Some(n), _) => drawn >= n,
        (None, Some(s)) => drawn > s.last_frame().unwrap_or(0),
        (None, None) => false,
    }
}

/// One input, from the window or a script: both go through each viewer's `input`.
pub(super) enum Input {
    Key(KeyCode, bool),
    Move(f64, f64),
    Button(ScriptButton, bool),
    Wheel(f32),
}

impl Input {
    /// The input a window event is, and whether egui may take it: presses only (a
    /// release always reaches the scene, ending a stroke, a look or a drag).
    pub(super) fn of(event: &WindowEvent) -> Option<(Input, bool)> {
        Some(match event {
            WindowEvent::CursorMoved { position, .. } => {
                (Input::Move(position.x, position.y), true)
            }
            WindowEvent::MouseInput { state, button, .. } => {
                let down = *state == ElementState::Pressed;
                let b = match button {
                    MouseButton::Left => ScriptButton::Left,
                    MouseButton::Right => ScriptButton::Right,
                    MouseButton::Middle => ScriptButton::Middle,
                    _ => return None,
                };
                (Input::Button(b, down), down)
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let d = match delta {
                    MouseScrollDelta::LineDelta(_, y) => *y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                (Input::Wheel(d), true)
            }
            WindowEvent::KeyboardInput { event, .. } => {
                let PhysicalKey::Code(code) = event.physical_key else {
                    return None;
                };
                let down = event.state == ElementState::Pressed;
                if event.repeat && down {
                    return None;
                }
                (Input::Key(code, down), down)
            }
            _ => return None,
        })
    }
}

/// Whether window pixel `(x, y)` is over one of `ctx`'s windows or areas that take
/// input: the pointer where it is now, against the panel's last layout (egui's own
/// "wants the pointer" is last frame's, and misses a press that arrives with the
/// pointer's first move onto the panel).
pub(super) fn pointer_over_ui(ctx: &egui::Context, x: f64, y: f64) -> bool {
    let ppp = ctx.pixels_per_point();
    let pos = egui::pos2(x as f32 / ppp, y as f32 / ppp);
    ctx.layer_id_at(pos)
        .is_some_and(|l| l.order != egui::Order::Background)
}

/// Frame timing of a run: the measured frame time (recorded unclamped, for the HUD and
/// the report) and the simulated step (the fixed one, or the measured one up to 0.25 s).
pub(super) struct FrameClock {
    last: Instant,
    /// Measured frame times after the first frame, ms.
    pub measured_ms: Vec<f64>,
}

impl FrameClock {
    pub fn new() -> Self {
        Self {
            last: Instant::now(),
            measured_ms: Vec::new(),
        }
    }

    /// Start frame `drawn` (frames drawn so far): record the time since the last one in
    /// `times` and return the step to simulate.
    pub fn tick(&mut self, drawn: u32, times: &mut FrameTimes, fixed_dt: Option<f32>) -> f32 {
        let now = Instant::now();
        let measured = (now - self.last).as_secs_f32();
        self.last = now;
        times.push(measured * 1000.0);
        if drawn > 0 {
            self.measured_ms.push(measured as f64 * 1000.0);
        }
        fixed_dt.unwrap_or(measured.min(0.25))
    }
}

/// The actions `script` holds for frame `frame` (none without a script).
pub(super) fn actions_at(script: Option<&Script>, frame: u32) -> Vec<ScriptAction> {
    script.map_or_else(Vec::new, |s| s.at(frame).cloned().collect())
}

/// Write `report` as pretty JSON to `path`, atomically.
pub(super) fn write_report(path: &Path, report: &impl serde::Serialize) -> Result<(), String> {
    let text = serde_json::to_string_pretty(report).map_err(|e| e.to_string())?;
    crate::heightfield::write_atomic(path, text.as_bytes()).map_err(|e| format!("report: {e}"))
}

/// Where this frame's screenshot goes: the path F12 or a script asked for, F12's
/// default name (`--screenshot` or `terrane-N.png`), or `--screenshot` on the last
/// frame of a run.
pub(super) fn screenshot_path(
    requested: Option<Option<PathBuf>>,
    last: bool,
    screenshot: Option<&PathBuf>,
    frames_drawn: u32,
) -> Option<PathBuf> {
    match (requested, last && screenshot.is_some()) {
        (Some(Some(p)), _) => Some(p),
        (Some(None), _) | (None, true) => Some(
            screenshot
                .cloned()
                .unwrap_or_else(|| PathBuf::from(format!("terrane-{frames_drawn}.png"))),
        ),
        (None, false) => None,
    }
}

/// Submit and present the frame, writing the screenshot at `path` if given; a
/// screenshot that is only the clear colour is an error, as is a failed one.
pub(super) fn present(
    win: &mut super::window::WindowGpu,
    enc: wgpu::CommandEncoder,
    extra: Vec<wgpu::CommandBuffer>,
    surface_tex: wgpu::SurfaceTexture,
    path: Option<&Path>,
) -> Option<super::ViewerError> {
    let shown = || path.unwrap_or(Path::new("")).display();
    match win.submit_and_present(enc, extra, surface_tex, path) {
        Ok(Some(c)) if c > 0.0 => {
            println!(
                "screenshot: {} ({:.1}% of pixels not sky)",
                shown(),
                c * 100.0
            );
            None
        }
        Ok(Some(_)) => Some(super::ViewerError::Terrain(format!(
            "{}: the frame is only the clear colour",
            shown()
        ))),
        Ok(None) => None,
        Err(e) => Some(e.into()),
    }
}
