//! The interactive viewer (feature `viewer`): one terrain viewer for every terrain
//! ([`run`], or [`run_with`] and its view options; see `app.rs`) and the 2D tile viewer ([`run_tiles`]). The camera control, the HUD, the
//! frame-loop helpers, scripts ([`script`]), the window and the 2D viewer live in their
//! own files.

mod app;
mod camera_control;
mod hud;
mod props;
mod run;
pub mod script;
mod shell;
mod tiles2d;
mod window;

use crate::heightfield::Heightfield;
pub use app::{run, run_with, StreamViewOptions};
pub use run::{heights_hash, ReportCamera, ReportHeightfield, ReportTimes, ViewerReport};
use run::{pointer_over_ui, run_over, Input};
use script::Script;
use std::path::{Path, PathBuf};
pub use tiles2d::{run_tiles, TilesReport, TilesViewerOptions};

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
    /// Undo memory budget, bytes (0: [`crate::terrain::DEFAULT_HISTORY_BUDGET`]).
    pub history_budget: usize,
    /// How a dropped heightmap is read (spacing, height scale, …).
    pub load: crate::heightfield::LoadOptions,
    /// Start without props (the panel turns them on); default false: props on.
    pub no_props: bool,
    /// The look the viewer starts with (the panel's Look section changes it).
    pub look: crate::look::LookSettings,
    /// The user's splat maps, if any (they override the material rules).
    pub splat: Option<crate::look::SplatMap>,
    /// The material layers (default: [`Materials::default`](crate::look::Materials)).
    pub materials: crate::look::Materials,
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
    Render(#[from] crate::render::RenderError),
    /// The terrain could not be prepared.
    #[error("terrain: {0}")]
    Terrain(String),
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

#[cfg(test)]
mod tests {
    use super::app::dab;
    use super::hud::hud_and_help;
    use super::run::pointer_over_ui;
    use crate::terrain::Terrain;
    use crate::ui::{budgets_window, FrameTimes, PanelData, PanelState};
    use glam::DVec3;

    /// A second of painting raises the centre by the strength, whatever the frame rate.
    #[test]
    fn brush_rate_is_per_second() {
        let panel = PanelState {
            brush_strength: 2.0,
            brush_radius: 10.0,
            ..PanelState::default()
        };
        for fps in [4u32, 10, 60, 240] {
            let mut t = Terrain::new(
                crate::heightfield::Heightfield::flat(65, 65, 0.0).unwrap(),
                8,
            )
            .unwrap();
            let c = DVec3::new(32.0, 0.0, 32.0);
            for _ in 0..fps {
                t.apply_brush(&dab(&panel, c, 1.0 / fps as f32)).unwrap();
            }
            let h = t.heightfield().unwrap().get(32, 32);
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
            stream: Default::default(),
            times: &times,
            pick: None,
            camera: DVec3::ZERO,
            adapter: "test",
            history: Default::default(),
            save_path: None,
            props: None,
            texture_bytes: (0, 0),
            height_range: (0.0, 100.0),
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
