//! The terrain viewer's "Budgets" panel.

use super::frame_times::{frame_plot, FrameTimes};
use super::row;
use crate::picking::ChunkCacheStats;
use crate::render::FrameStats;
use crate::terrain::{BrushKind, HistoryStats, LodMode, LodSettings, LodStats, StreamFrameStats};
use glam::DVec3;

/// What the panel edits.
#[derive(Clone, Debug, PartialEq)]
pub struct PanelState {
    /// LOD policy and its parameters.
    pub lod: LodSettings,
    /// Cells per quadtree leaf (the patch resolution); changing it rebuilds the tree.
    pub leaf_size: u32,
    /// Colour nodes by LOD level.
    pub lod_colors: bool,
    /// Triangle edges over the terrain.
    pub wireframe: bool,
    /// CDLOD morphing.
    pub morph: bool,
    /// Draw the selected nodes' boxes.
    pub boxes: bool,
    /// Freeze the selection and culling (the frozen frustum is drawn).
    pub freeze: bool,
    /// Left mouse paints with the brush (otherwise it picks).
    pub brush_on: bool,
    /// Brush operation.
    pub brush: BrushKind,
    /// Brush radius, metres.
    pub brush_radius: f32,
    /// Brush strength per second of painting (metres for raise/lower, a fraction for
    /// flatten/smooth): frame-rate independent.
    pub brush_strength: f32,
    /// Orbit camera instead of the fly camera.
    pub orbit: bool,
    /// Let the camera go under the terrain.
    pub underground: bool,
    /// Set by the panel's buttons; the viewer acts on them and clears them.
    pub requests: PanelRequests,
    /// Heights × this (1: as loaded); the viewer rescales the terrain when it changes.
    pub height_factor: f32,
    /// The slider's value while it is dragged (applied on release).
    pub height_factor_edit: f32,
    /// Draw and pick props.
    pub props: bool,
    /// Props' densities × this (1: the default rules); the viewer regenerates when it
    /// changes.
    pub props_density: f32,
    /// The density slider's value while it is dragged (applied on release).
    pub props_density_edit: f32,
    /// The moving herd (its LBVH is rebuilt every frame).
    pub herd: bool,
    /// Highlight the props nearest the cursor (the k-d tree query).
    pub nearest: bool,
}

/// Actions asked for by the panel's buttons this frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PanelRequests {
    /// Save the terrain (as Ctrl+S).
    pub save: bool,
    /// Undo the last stroke (as Ctrl+Z).
    pub undo: bool,
    /// Redo (as Ctrl+Shift+Z).
    pub redo: bool,
    /// Frame the whole terrain (as Home).
    pub home: bool,
}

impl Default for PanelState {
    fn default() -> Self {
        Self {
            lod: LodSettings::default(),
            leaf_size: 32,
            lod_colors: false,
            wireframe: false,
            morph: true,
            boxes: false,
            freeze: false,
            brush_on: false,
            brush: BrushKind::Raise,
            brush_radius: 30.0,
            brush_strength: 2.0,
            orbit: false,
            underground: false,
            requests: PanelRequests::default(),
            height_factor: 1.0,
            height_factor_edit: 1.0,
            props: true,
            props_density: 1.0,
            props_density_edit: 1.0,
            herd: true,
            nearest: true,
        }
    }
}

/// The streaming figures of a frame (any terrain: one held in memory shows every page
/// resident and no fallback).
#[derive(Clone, Copy, Debug, Default)]
pub struct StreamFigures {
    /// The streamed terrain's frame step.
    pub frame: StreamFrameStats,
    /// The CPU page cache's budget, bytes.
    pub cache_budget: u64,
    /// Pages the GPU atlas holds.
    pub atlas_slots: u64,
    /// Tiles (all levels) held edited in memory.
    pub edited_tiles: usize,
    /// Edits not yet saved.
    pub unsaved: bool,
}

/// What the panel shows this frame.
#[derive(Clone, Copy, Debug)]
pub struct PanelData<'a> {
    /// The selection's stats.
    pub lod: &'a LodStats,
    /// The renderer's stats.
    pub frame: &'a FrameStats,
    /// The picker's stats.
    pub picker: &'a ChunkCacheStats,
    /// Residency, page traffic and fallback.
    pub stream: StreamFigures,
    /// Frame times.
    pub times: &'a FrameTimes,
    /// The last pick (world position), if any.
    pub pick: Option<DVec3>,
    /// Camera world position.
    pub camera: DVec3,
    /// Adapter description.
    pub adapter: &'a str,
    /// The undo/redo stacks.
    pub history: HistoryStats,
    /// Where Ctrl+S writes (`None`: nowhere; the viewer says how to choose).
    pub save_path: Option<&'a std::path::Path>,
    /// The props layer's figures, when it runs.
    pub props: Option<&'a PropFigures>,
}

/// The props layer's figures of a frame, for the panel (and the viewer's report).
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct PropFigures {
    /// Chunks held.
    pub chunks: u32,
    /// Instances held.
    pub instances: u64,
    /// Heap bytes of the chunks (instances, octrees, k-d trees).
    pub bytes: u64,
    /// This frame's update (chunks generated, dropped, waiting; generation time).
    pub update: crate::props::PropUpdateStats,
    /// This frame's cull (octree counters, instances per LOD, time).
    pub cull: crate::props::PropCullStats,
    /// This frame's props pass (draw calls, instances, triangles).
    pub draw: crate::render::PropFrameStats,
    /// The herd's step (LBVH rebuild time), when on.
    pub herd: Option<crate::props::HerdStats>,
    /// Animals drawn (found with a box query on the herd's LBVH, then culled).
    pub herd_drawn: u32,
    /// Props placed in the picker (chunks within the pick radius).
    pub pick_instances: u32,
    /// The nearest-props query (k-d trees) time, microseconds; props found.
    pub nearest_us: f64,
    /// See `nearest_us`.
    pub nearest: usize,
}

/// The "Props" section: toggles, the density slider, and the layer's figures.
fn props_ui(ui: &mut egui::Ui, st: &mut PanelState, f: Option<&PropFigures>) {
    egui::CollapsingHeader::new("Props")
        .default_open(false)
        .show(ui, |ui| {
            ui.checkbox(&mut st.props, "props")
                .on_hover_text("Trees, rocks and bushes placed by rules, drawn and pickable.");
            let r = ui
                .add(egui::Slider::new(&mut st.props_density_edit, 0.1..=3.0).text("density ×"))
                .on_hover_text("Every type's density × this (spacings ÷ its square root); regenerates on release.");
            if r.drag_stopped() || (r.changed() && !r.dragged()) {
                st.props_density = st.props_density_edit;
            }
            ui.checkbox(&mut st.herd, "moving herd")
                .on_hover_text("Animals wandering on the ground; their BVH (LBVH) is rebuilt every frame.");
            ui.checkbox(&mut st.nearest, "nearest to the cursor")
                .on_hover_text("Mark the 8 props nearest the ground point under the cursor (k-d trees).");
            let Some(f) = f else {
                ui.label("(off)");
                return;
            };
            let c = &f.cull;
            egui::Grid::new("props").striped(true).show(ui, |ui| {
                row(ui, "held", format!("{} instances in {} chunks, {:.1} MiB", f.instances, f.chunks, f.bytes as f64 / (1u64 << 20) as f64), "Props of the chunks whose pages are resident within the generation radius.");
                row(ui, "generation", format!("{} chunks, {:.1} ms; {} waiting for pages", f.update.generated, f.update.generate_ms, f.update.waiting), "Chunks scattered this frame (budgeted), and those whose pages are not in yet.");
                row(ui, "octree nodes", format!("{} visited, {} accepted, {} culled", c.octree.visited, c.octree.accepted, c.octree.culled), "Accepted: inside the frustum and one LOD band, taken whole. Culled: outside a plane or beyond the last band.");
                row(ui, "instances", format!("{} mesh, {} simplified, {} billboards", c.drawn[0], c.drawn[1], c.drawn[2]), "Props drawn per level of detail.");
                row(ui, "cull", format!("{:.0} µs, {} items tested", c.us, c.octree.items_tested), "Octree culling and the draw lists, CPU.");
                row(ui, "draw", format!("{} calls, {} triangles", f.draw.draw_calls, f.draw.triangles), "One instanced draw per (type, LOD) list.");
                match f.herd {
                    Some(h) => row(ui, "herd LBVH", format!("{} animals, rebuilt in {:.2} ms; {} drawn", h.count, h.rebuild_ms, f.herd_drawn), "The moving set's BVH, built from scratch every frame."),
                    None => row(ui, "herd", "off".into(), "The moving herd is off."),
                }
                row(ui, "k-d query", format!("{} nearest in {:.1} µs", f.nearest, f.nearest_us), "The props nearest the cursor, through each chunk's k-d tree.");
                row(ui, "picking", format!("{} props in the TLAS", f.pick_instances), "Props of the chunks near the eye, instanced in the picker.");
            });
        });
}

/// Draw the "Budgets" window.
pub fn budgets_window(ctx: &egui::Context, st: &mut PanelState, d: &PanelData) {
    egui::Window::new("Budgets")
        .default_pos([10.0, 10.0])
        .default_width(320.0)
        .vscroll(true)
        .show(ctx, |ui| budgets_ui(ui, st, d));
}

/// The panel's contents (for hosts that place it themselves).
pub fn budgets_ui(ui: &mut egui::Ui, st: &mut PanelState, d: &PanelData) {
    let l = d.lod;
    egui::CollapsingHeader::new("Terrain LOD")
        .default_open(true)
        .show(ui, |ui| {
            egui::Grid::new("lod").striped(true).show(ui, |ui| {
                let budget = if l.node_budget == u32::MAX {
                    "none (ranges)".to_string()
                } else {
                    l.node_budget.to_string()
                };
                row(ui, "selected / budget", format!("{} / {budget}", l.selected), "Nodes drawn this frame, against the node budget (SSE mode only).");
                row(ui, "visited", l.visited.to_string(), "Nodes whose bounding box the traversal examined.");
                row(ui, "culled", l.culled.to_string(), "Nodes rejected by the view frustum.");
                row(ui, "triangles", l.triangles.to_string(), "Triangles of the drawn patches (drawn quadrants, clipped at the edges).");
                row(ui, "max pixel error", format!("{:.2} px", l.max_pixel_error), "Largest projected geometric error of a drawn node.");
                row(ui, "budget was the limit", (if l.budget_hit { "yes" } else { "no" }).into(), "SSE: refinement stopped at the node budget before every node met the pixel error.");
                row(ui, "view distance too small", (if l.view_distance_too_small { "yes" } else { "no" }).into(), "Ranges: a level's range is closer to the next than a node diagonal; morphs can be cut short.");
            });
            ui.label("per level: selected / visited / culled")
                .on_hover_text("Level 0 is the finest (leaves).");
            egui::Grid::new("levels").striped(true).show(ui, |ui| {
                for k in 0..l.levels as usize {
                    ui.label(format!("L{k}"));
                    ui.label(format!(
                        "{} / {} / {}",
                        l.selected_per_level[k], l.visited_per_level[k], l.culled_per_level[k]
                    ));
                    ui.end_row();
                }
            });
        });
    egui::CollapsingHeader::new("Renderer")
        .default_open(false)
        .show(ui, |ui| {
            egui::Grid::new("gpu").striped(true).show(ui, |ui| {
                let f = d.frame;
                row(
                    ui,
                    "adapter",
                    d.adapter.to_string(),
                    "The GPU (or software rasteriser) in use.",
                );
                row(
                    ui,
                    "instances",
                    f.instances.to_string(),
                    "Patch instances: one per drawn quadrant of a selected node.",
                );
                row(
                    ui,
                    "draw calls",
                    f.draw_calls.to_string(),
                    "Terrain (1, or 2 with the wireframe) plus debug lines.",
                );
                row(
                    ui,
                    "upload",
                    format!("{} B", f.upload_bytes),
                    "Bytes written to GPU buffers this frame.",
                );
                row(
                    ui,
                    "prepare",
                    format!("{:.0} µs", f.prepare_us),
                    "CPU time building and uploading this frame's instances.",
                );
            });
        });
    egui::CollapsingHeader::new("Streaming")
        .default_open(false)
        .show(ui, |ui| {
            let f = &d.stream;
            let (st, fs) = (&f.frame, d.frame);
            let mib = |b: u64| b as f64 / (1u64 << 20) as f64;
            egui::Grid::new("stream").striped(true).show(ui, |ui| {
                row(ui, "nodes", format!("{} selected, {} drawn", st.selected, st.drawn), "Nodes the selection chose, and drawn after fallback.");
                row(ui, "fallback", format!("{} nodes, at most {} levels coarser; {} holes", st.fallback_nodes, st.max_fallback_levels, st.holes), "Selected nodes whose pages were not resident, drawn from their nearest resident ancestor.");
                row(ui, "CPU pages", format!("{} resident ({:.0} of {:.0} MiB), {} pinned, {} in flight", st.pages.resident, mib(st.pages.resident_bytes), mib(f.cache_budget), st.pages.pinned, st.pages.in_flight), "The page cache: tiles of every level read from the source.");
                row(ui, "page traffic", format!("{} loaded, {} evicted, {} failed; {} this frame", st.pages.loaded, st.pages.evicted, st.pages.failed, st.loads), "Pages read, dropped and failed since the start.");
                row(ui, "GPU atlas", format!("{} pages this frame of {} slots, {} uploaded, {} missing", fs.pages, f.atlas_slots, fs.page_uploads, fs.pages_missing), "Height pages in the GPU texture array.");
                row(ui, "CPU time", format!("select {:.0} µs, streaming step {:.0} µs", st.select_us, st.frame_us), "LOD selection, and the whole step with residency and fallback.");
                row(ui, "edits", format!("{} tiles in memory{}", f.edited_tiles, if f.unsaved { ", unsaved" } else { "" }), "Tiles the brush changed (every level), held over the source until saved.");
            });
        });
    egui::CollapsingHeader::new("Picking")
        .default_open(false)
        .show(ui, |ui| {
            let p = d.picker;
            egui::Grid::new("bvh").striped(true).show(ui, |ui| {
                row(
                    ui,
                    "chunks resident",
                    p.resident_chunks.to_string(),
                    "Chunk BVHs built from the source and cached.",
                );
                row(
                    ui,
                    "chunk loads",
                    format!("{} in {:.0} ms", p.chunk_loads, p.load_ms),
                    "Chunks read and built since the start, and the time it took.",
                );
                row(
                    ui,
                    "evicted",
                    p.evicted.to_string(),
                    "Chunks dropped from the cache (its byte budget).",
                );
                row(
                    ui,
                    "memory",
                    format!("{:.1} MiB", p.resident_bytes as f64 / (1 << 20) as f64),
                    "Bytes of the cached chunk BVHs.",
                );
            });
            match d.pick {
                Some(p) => ui.label(format!("pick: {:.2}, {:.2}, {:.2}", p.x, p.y, p.z)),
                None => ui.label("pick: (click the ground)"),
            }
            .on_hover_text("World position of the last pick (metres).");
        });
    props_ui(ui, st, d.props);
    egui::CollapsingHeader::new("Frame time")
        .default_open(true)
        .show(ui, |ui| {
            ui.label(format!(
                "mean {:.2} ms, p99 {:.2} ms",
                d.times.mean(),
                d.times.p99()
            ))
            .on_hover_text("Wall time per frame over the last frames.");
            frame_plot(ui, d.times);
        });
    egui::CollapsingHeader::new("Debug")
        .default_open(false)
        .show(ui, |ui| {
            ui.checkbox(&mut st.lod_colors, "LOD colours (L)")
                .on_hover_text("Colour each node by its level.");
            ui.checkbox(&mut st.wireframe, "wireframe")
                .on_hover_text("Triangle edges over the terrain.");
            ui.checkbox(&mut st.morph, "morph")
                .on_hover_text("CDLOD vertex morphing (off shows level seams).");
            ui.checkbox(&mut st.boxes, "node boxes")
                .on_hover_text("Bounding boxes of the drawn nodes.");
            ui.checkbox(&mut st.freeze, "freeze selection (F)")
                .on_hover_text("Keep the selection and draw its frustum; fly out to look at it.");
            ui.checkbox(&mut st.orbit, "orbit camera")
                .on_hover_text("Orbit the view centre instead of flying (O).");
            ui.checkbox(&mut st.underground, "allow underground")
                .on_hover_text("Let the camera pass below the terrain.");
        });
    egui::CollapsingHeader::new("LOD settings")
        .default_open(true)
        .show(ui, |ui| {
            ui.horizontal(|ui| {
                ui.radio_value(&mut st.lod.mode, LodMode::Ranges, "ranges")
                    .on_hover_text("CDLOD distance ranges with morphing.");
                ui.radio_value(
                    &mut st.lod.mode,
                    LodMode::ScreenSpaceError,
                    "screen-space error",
                )
                .on_hover_text("Refine the worst node first until the pixel error or the budget.");
            });
            // Sliders that do nothing in the current mode are disabled.
            let sse = st.lod.mode == LodMode::ScreenSpaceError;
            ui.add_enabled(
                sse,
                egui::Slider::new(&mut st.lod.max_pixel_error, 0.25..=16.0)
                    .logarithmic(true)
                    .text("pixel error"),
            )
            .on_hover_text("SSE: largest projected error allowed, pixels.");
            ui.add_enabled(
                sse,
                egui::Slider::new(&mut st.lod.node_budget, 16..=16384)
                    .logarithmic(true)
                    .text("node budget"),
            )
            .on_hover_text("SSE: most nodes a selection may hold.");
            ui.add_enabled(
                !sse,
                egui::Slider::new(&mut st.lod.lod_ratio, 1.25..=4.0).text("LOD ratio"),
            )
            .on_hover_text("Ranges: each level's range over the next finer one.");
            let mut vd = st.lod.view_distance.unwrap_or(20_000.0);
            if ui
                .add_enabled(
                    !sse,
                    egui::Slider::new(&mut vd, 500.0..=200_000.0)
                        .logarithmic(true)
                        .text("view distance"),
                )
                .on_hover_text("Ranges: distance of the coarsest level's range, metres.")
                .changed()
            {
                st.lod.view_distance = Some(vd);
            }
            let mut exp = st.leaf_size.trailing_zeros();
            if ui
                .add(egui::Slider::new(&mut exp, 3..=7).text("patch (2^n cells)"))
                .on_hover_text("Cells per leaf node (patch resolution); rebuilds the quadtree.")
                .changed()
            {
                st.leaf_size = 1 << exp;
            }
        });
    egui::CollapsingHeader::new("Brush")
        .default_open(false)
        .show(ui, |ui| {
            ui.checkbox(&mut st.brush_on, "paint with the left mouse button")
                .on_hover_text(
                    "Off: a click picks. On: dragging applies the brush at the picked point.",
                );
            ui.horizontal(|ui| {
                for (k, name) in [
                    (BrushKind::Raise, "raise"),
                    (BrushKind::Lower, "lower"),
                    (BrushKind::Flatten { target: None }, "flatten"),
                    (BrushKind::Smooth, "smooth"),
                ] {
                    ui.radio_value(&mut st.brush, k, name);
                }
            });
            ui.add(
                egui::Slider::new(&mut st.brush_radius, 2.0..=500.0)
                    .logarithmic(true)
                    .text("radius (m)"),
            );
            ui.add(
                egui::Slider::new(&mut st.brush_strength, 0.05..=200.0)
                    .logarithmic(true)
                    .text("strength (/s)"),
            )
            .on_hover_text(
                "Per second of painting, whatever the frame rate: metres (raise/lower) or a \
                 fraction of the way (flatten/smooth).",
            );
        });
    egui::CollapsingHeader::new("Edits")
        .default_open(true)
        .show(ui, |ui| {
            let h = d.history;
            ui.horizontal(|ui| {
                st.requests.undo |= ui
                    .add_enabled(h.undo_depth > 0, egui::Button::new("undo"))
                    .on_hover_text("Ctrl+Z: undo the last stroke")
                    .clicked();
                st.requests.redo |= ui
                    .add_enabled(h.redo_depth > 0, egui::Button::new("redo"))
                    .on_hover_text("Ctrl+Shift+Z or Ctrl+Y")
                    .clicked();
                st.requests.save |= ui
                    .add_enabled(d.save_path.is_some(), egui::Button::new("save"))
                    .on_hover_text(d.save_path.map_or_else(
                        || "No file: start with --heightmap FILE or --save-to FILE".to_string(),
                        |p| format!("Ctrl+S: write {}", p.display()),
                    ))
                    .clicked();
                st.requests.home |= ui
                    .button("home")
                    .on_hover_text("Home: frame the whole terrain")
                    .clicked();
            });
            let r = ui
                .add(
                    egui::Slider::new(&mut st.height_factor_edit, 0.05..=20.0)
                        .logarithmic(true)
                        .text("height ×"),
                )
                .on_hover_text(
                    "Scale every height (applied when the slider is released; clears the undo history).",
                );
            if r.drag_stopped() || (r.changed() && !r.dragged()) {
                st.height_factor = st.height_factor_edit;
            }
            egui::Grid::new("edits").show(ui, |ui| {
                row(
                    ui,
                    "undo / redo",
                    format!(
                        "{} / {} strokes, {:.1} of {:.0} MiB",
                        h.undo_depth,
                        h.redo_depth,
                        h.used_bytes as f64 / (1 << 20) as f64,
                        h.budget_bytes as f64 / (1 << 20) as f64
                    ),
                    "Strokes that can be undone and redone, and the memory they hold (oldest dropped beyond the budget).",
                );
            });
        });
    ui.label(format!(
        "camera {:.0}, {:.0}, {:.0} · WASD/QE fly, right-drag look, wheel speed, O orbit, B brush, F freeze, L LOD colours, F12 screenshot",
        d.camera.x, d.camera.y, d.camera.z
    ));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_panel_runs_headless() {
        // egui needs no window: one pass over the panel with default data.
        let ctx = egui::Context::default();
        let mut st = PanelState::default();
        let lod = LodStats {
            mode: LodMode::Ranges,
            levels: 3,
            visited: 10,
            culled: 2,
            selected: 5,
            visited_per_level: [0; crate::terrain::MAX_LEVELS],
            culled_per_level: [0; crate::terrain::MAX_LEVELS],
            selected_per_level: [0; crate::terrain::MAX_LEVELS],
            triangles: 100,
            max_pixel_error: 0.5,
            node_budget: u32::MAX,
            budget_hit: false,
            view_distance_too_small: false,
        };
        let frame = FrameStats::default();
        let picker = ChunkCacheStats::default();
        let times = FrameTimes::new(10);
        let d = PanelData {
            lod: &lod,
            frame: &frame,
            picker: &picker,
            stream: StreamFigures::default(),
            times: &times,
            pick: None,
            camera: DVec3::ZERO,
            adapter: "test",
            history: HistoryStats::default(),
            save_path: None,
            props: None,
        };
        let mut out = ctx.run_pass(egui::RawInput::default(), |ctx| {
            budgets_window(ctx, &mut st, &d)
        });
        assert!(!out.shapes.is_empty());
        assert!(
            !out.textures_delta.set.is_empty(),
            "the font atlas is uploaded"
        );
        out.textures_delta.clear();
        assert_eq!(st, PanelState::default(), "nothing edited without input");
    }
}
