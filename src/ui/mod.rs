//! The egui debug panel (feature `ui`): "Budgets", what each structure may use and what
//! it uses now, a frame-time plot, debug toggles and LOD sliders. It only reads the
//! core's `Copy` stats structs and edits plain settings, so any egui host can show it.

use crate::picking::PickerStats;
use crate::render::FrameStats;
use crate::terrain::{BrushKind, LodMode, LodSettings, LodStats};
use glam::DVec3;
use std::collections::VecDeque;

/// Give `ctx` the panel's fonts (Ubuntu Light for text, Hack for monospace). Call once
/// per context; without it egui 0.38 has no glyphs (its font crate is not published).
pub fn install_fonts(ctx: &egui::Context) {
    use std::sync::Arc;
    let mut fonts = egui::FontDefinitions::empty();
    fonts.font_data.insert(
        "ubuntu".into(),
        Arc::new(egui::FontData::from_static(
            epaint_default_fonts::UBUNTU_LIGHT,
        )),
    );
    fonts.font_data.insert(
        "hack".into(),
        Arc::new(egui::FontData::from_static(
            epaint_default_fonts::HACK_REGULAR,
        )),
    );
    fonts.font_data.insert(
        "icons".into(),
        Arc::new(egui::FontData::from_static(
            epaint_default_fonts::EGUI_ICONS,
        )),
    );
    fonts.families.insert(
        egui::FontFamily::Proportional,
        vec!["ubuntu".into(), "icons".into()],
    );
    fonts.families.insert(
        egui::FontFamily::Monospace,
        vec!["hack".into(), "ubuntu".into(), "icons".into()],
    );
    ctx.set_fonts(fonts);
}

/// The last frame times (ms), for the plot, mean and p99.
#[derive(Clone, Debug)]
pub struct FrameTimes {
    times: VecDeque<f32>,
    cap: usize,
}

impl FrameTimes {
    /// Keep the last `cap` frames.
    pub fn new(cap: usize) -> Self {
        Self {
            times: VecDeque::with_capacity(cap),
            cap: cap.max(1),
        }
    }

    /// Add one frame time, milliseconds.
    pub fn push(&mut self, ms: f32) {
        if self.times.len() == self.cap {
            self.times.pop_front();
        }
        self.times.push_back(ms);
    }

    /// Mean of the kept frames, ms (0 when empty).
    pub fn mean(&self) -> f32 {
        if self.times.is_empty() {
            return 0.0;
        }
        self.times.iter().sum::<f32>() / self.times.len() as f32
    }

    /// 99th percentile of the kept frames, ms (0 when empty).
    pub fn p99(&self) -> f32 {
        let mut v: Vec<f32> = self.times.iter().copied().collect();
        if v.is_empty() {
            return 0.0;
        }
        v.sort_by(f32::total_cmp);
        v[(v.len() * 99 / 100).min(v.len() - 1)]
    }

    /// The kept frames, oldest first.
    pub fn iter(&self) -> impl Iterator<Item = f32> + '_ {
        self.times.iter().copied()
    }
}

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
    /// Brush strength (metres for raise/lower, fraction for flatten/smooth).
    pub brush_strength: f32,
    /// Orbit camera instead of the fly camera.
    pub orbit: bool,
    /// Let the camera go under the terrain.
    pub underground: bool,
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
        }
    }
}

/// What the panel shows this frame.
#[derive(Clone, Copy, Debug)]
pub struct PanelData<'a> {
    /// The selection's stats.
    pub lod: &'a LodStats,
    /// The renderer's stats.
    pub frame: &'a FrameStats,
    /// The picker's stats.
    pub picker: &'a PickerStats,
    /// Frame times.
    pub times: &'a FrameTimes,
    /// The last pick (world position), if any.
    pub pick: Option<DVec3>,
    /// Camera world position.
    pub camera: DVec3,
    /// Adapter description.
    pub adapter: &'a str,
}

fn row(ui: &mut egui::Ui, name: &str, value: String, hover: &str) {
    ui.label(name).on_hover_text(hover);
    ui.label(value).on_hover_text(hover);
    ui.end_row();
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
        .default_open(true)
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
    egui::CollapsingHeader::new("Picking BVH")
        .default_open(false)
        .show(ui, |ui| {
            let p = d.picker;
            egui::Grid::new("bvh").striped(true).show(ui, |ui| {
                row(ui, "chunks", p.chunks.to_string(), "Terrain chunks, one bottom-level BVH each.");
                row(ui, "BLAS nodes", p.blas_nodes.to_string(), "Nodes of all chunk BVHs.");
                row(ui, "BLAS depth", p.blas_depth.to_string(), "Deepest chunk BVH.");
                row(ui, "TLAS nodes / depth", format!("{} / {}", p.tlas_nodes, p.tlas_depth), "The top-level BVH over chunks.");
                row(ui, "worst SAH ratio", format!("{:.3}", p.worst_sah_ratio), "Largest SAH cost of a refitted chunk relative to its last build (rebuilt past 1.3).");
                row(ui, "refits / rebuilds", format!("{} / {}", p.refits, p.rebuilds), "Chunk refits and rebuilds after edits since start.");
                row(ui, "memory", format!("{:.1} MiB", p.memory_bytes as f64 / (1 << 20) as f64), "Picker memory.");
            });
            match d.pick {
                Some(p) => ui.label(format!("pick: {:.2}, {:.2}, {:.2}", p.x, p.y, p.z)),
                None => ui.label("pick: (click the ground)"),
            }
            .on_hover_text("World position of the last pick (metres).");
        });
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
        .default_open(true)
        .show(ui, |ui| {
            ui.checkbox(&mut st.lod_colors, "LOD colours")
                .on_hover_text("Colour each node by its level.");
            ui.checkbox(&mut st.wireframe, "wireframe")
                .on_hover_text("Triangle edges over the terrain.");
            ui.checkbox(&mut st.morph, "morph")
                .on_hover_text("CDLOD vertex morphing (off shows level seams).");
            ui.checkbox(&mut st.boxes, "node boxes")
                .on_hover_text("Bounding boxes of the drawn nodes.");
            ui.checkbox(&mut st.freeze, "freeze selection")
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
            ui.add(
                egui::Slider::new(&mut st.lod.max_pixel_error, 0.25..=16.0)
                    .logarithmic(true)
                    .text("pixel error"),
            )
            .on_hover_text("SSE: largest projected error allowed, pixels.");
            ui.add(
                egui::Slider::new(&mut st.lod.node_budget, 16..=16384)
                    .logarithmic(true)
                    .text("node budget"),
            )
            .on_hover_text("SSE: most nodes a selection may hold.");
            ui.add(egui::Slider::new(&mut st.lod.lod_ratio, 1.25..=4.0).text("LOD ratio"))
                .on_hover_text("Ranges: each level's range over the next finer one.");
            let mut vd = st.lod.view_distance.unwrap_or(20_000.0);
            if ui
                .add(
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
                egui::Slider::new(&mut st.brush_strength, 0.05..=20.0)
                    .logarithmic(true)
                    .text("strength"),
            )
            .on_hover_text(
                "Metres per application (raise/lower) or a fraction (flatten/smooth, capped at 1).",
            );
        });
    ui.label(format!(
        "camera {:.0}, {:.0}, {:.0} · WASD/QE fly, right-drag look, wheel speed, O orbit, B brush, F freeze, F12 screenshot",
        d.camera.x, d.camera.y, d.camera.z
    ));
}

/// Frame times as a line plot (egui's painter: egui_plot has no release for egui 0.38).
fn frame_plot(ui: &mut egui::Ui, t: &FrameTimes) {
    let (rect, _) = ui.allocate_exact_size(
        egui::vec2(ui.available_width().max(120.0), 60.0),
        egui::Sense::hover(),
    );
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 2.0, egui::Color32::from_gray(20));
    let v: Vec<f32> = t.iter().collect();
    if v.len() < 2 {
        return;
    }
    let top = v.iter().copied().fold(1.0f32, f32::max) * 1.1;
    let pts: Vec<egui::Pos2> = v
        .iter()
        .enumerate()
        .map(|(i, &ms)| {
            egui::pos2(
                rect.left() + rect.width() * i as f32 / (v.len() - 1) as f32,
                rect.bottom() - rect.height() * (ms / top),
            )
        })
        .collect();
    painter.add(egui::Shape::line(
        pts,
        egui::Stroke::new(1.0, egui::Color32::LIGHT_GREEN),
    ));
    let y = rect.bottom() - rect.height() * (t.p99() / top);
    painter.hline(
        rect.x_range(),
        y,
        egui::Stroke::new(1.0, egui::Color32::from_rgb(200, 120, 60)),
    );
    painter.text(
        rect.left_top() + egui::vec2(4.0, 2.0),
        egui::Align2::LEFT_TOP,
        format!("{top:.1} ms"),
        egui::FontId::monospace(10.0),
        egui::Color32::GRAY,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_times_keep_the_last_frames() {
        let mut t = FrameTimes::new(100);
        assert_eq!((t.mean(), t.p99()), (0.0, 0.0));
        for i in 0..250 {
            t.push(i as f32);
        }
        assert_eq!(t.iter().count(), 100);
        assert_eq!(t.iter().next(), Some(150.0));
        assert_eq!(t.mean(), 199.5);
        assert_eq!(t.p99(), 249.0);
    }

    #[test]
    fn the_panel_runs_headless() {
        // egui needs no window: one pass over the panel with default data.
        let ctx = egui::Context::default();
        install_fonts(&ctx);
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
        let picker = PickerStats::default();
        let times = FrameTimes::new(10);
        let d = PanelData {
            lod: &lod,
            frame: &frame,
            picker: &picker,
            times: &times,
            pick: None,
            camera: DVec3::ZERO,
            adapter: "test",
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

/// What the 2D panel edits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TilesPanelState {
    /// Zoom in whole steps (pixel-exact pixel art).
    pub integer_zoom: bool,
    /// Physics running.
    pub simulate: bool,
    /// Gravity, map pixels per second² (y down).
    pub gravity: f32,
    /// Bounciness of new sprites, 0..1.
    pub restitution: f32,
    /// Sprites added per click.
    pub spawn_per_click: u32,
    /// Draw game sprites sorted by their bottom edge.
    pub sort_sprites: bool,
}

impl Default for TilesPanelState {
    fn default() -> Self {
        Self {
            integer_zoom: true,
            simulate: true,
            gravity: 300.0,
            restitution: 0.8,
            spawn_per_click: 20,
            sort_sprites: true,
        }
    }
}

/// What the 2D panel shows (all `Copy` stats from the core and the renderer).
pub struct TilesPanelData<'a> {
    /// The last frame's draw list.
    pub draw: &'a crate::tiles::DrawStats,
    /// The renderer's last upload.
    pub gpu: &'a crate::render::TileFrameStats,
    /// The physics broadphase.
    pub broadphase: &'a crate::physics2d::BroadphaseStats,
    /// Live sprites (dynamic bodies).
    pub sprites: u32,
    /// Static solid rectangles from the map.
    pub solids: u32,
    /// CPU time of the last physics step, milliseconds.
    pub physics_ms: f32,
    /// CPU time of the last draw-list preparation, microseconds.
    pub prepare_us: f32,
    /// Frame times.
    pub times: &'a FrameTimes,
    /// Camera: world x, y at the top-left, zoom.
    pub camera: (f32, f32, f32),
    /// Adapter name.
    pub adapter: &'a str,
}

/// Draw the 2D mode's "Budgets" window.
pub fn tiles_window(ctx: &egui::Context, st: &mut TilesPanelState, d: &TilesPanelData) {
    egui::Window::new("Budgets")
        .default_pos([10.0, 10.0])
        .default_width(300.0)
        .vscroll(true)
        .show(ctx, |ui| tiles_ui(ui, st, d));
}

/// The 2D panel's contents.
pub fn tiles_ui(ui: &mut egui::Ui, st: &mut TilesPanelState, d: &TilesPanelData) {
    egui::CollapsingHeader::new("Tile map")
        .default_open(true)
        .show(ui, |ui| {
            egui::Grid::new("tiles").striped(true).show(ui, |ui| {
                row(ui, "visible / chunks", format!("{} / {}", d.draw.visible_chunks, d.draw.chunks), "Chunks (all tile layers) the quadtree query returned for the view, of all non-empty chunks.");
                row(ui, "tiles drawn", d.draw.tiles.to_string(), "Tile quads in this frame's draw list (after culling each tile to the view).");
                row(ui, "map sprites", d.draw.sprites.to_string(), "Tile objects of the map's object layers in view.");
                row(ui, "chunk index nodes", d.draw.nodes.to_string(), "Loose-quadtree nodes over the chunks, all layers.");
                row(ui, "draw list prep", format!("{:.0} µs", d.prepare_us), "CPU time to select chunks and build the frame's quads.");
            });
        });
    egui::CollapsingHeader::new("Renderer")
        .default_open(true)
        .show(ui, |ui| {
            egui::Grid::new("tgpu").striped(true).show(ui, |ui| {
                row(ui, "instances / capacity", format!("{} / {}", d.gpu.instances, d.gpu.capacity), "Quads uploaded this frame, and what the instance buffer holds before it grows.");
                row(ui, "draw calls", d.gpu.draw_calls.to_string(), "One for the map, one for the game sprites.");
                row(ui, "upload", format!("{:.1} KiB", d.gpu.upload_bytes as f64 / 1024.0), "Bytes written to GPU buffers this frame.");
            });
        });
    egui::CollapsingHeader::new("Physics")
        .default_open(true)
        .show(ui, |ui| {
            let b = d.broadphase;
            egui::Grid::new("tphys").striped(true).show(ui, |ui| {
                row(ui, "sprites", d.sprites.to_string(), "Dynamic bodies.");
                row(
                    ui,
                    "solid rectangles",
                    d.solids.to_string(),
                    "Solid tiles merged into static boxes.",
                );
                row(
                    ui,
                    "broadphase cells",
                    b.cells.to_string(),
                    "Spatial-hash cells in use.",
                );
                row(
                    ui,
                    "max per cell",
                    b.max_per_cell.to_string(),
                    "Most objects in one cell.",
                );
                row(
                    ui,
                    "pairs",
                    b.pairs.to_string(),
                    "Candidate pairs of the last step.",
                );
                row(
                    ui,
                    "memory",
                    format!("{:.1} KiB", b.memory_bytes as f64 / 1024.0),
                    "The hash's own arrays.",
                );
                row(
                    ui,
                    "step",
                    format!("{:.2} ms", d.physics_ms),
                    "CPU time of the last physics step.",
                );
            });
            ui.checkbox(&mut st.simulate, "simulate");
            ui.add(egui::Slider::new(&mut st.gravity, -1000.0..=1000.0).text("gravity px/s²"));
            ui.add(egui::Slider::new(&mut st.restitution, 0.0..=1.0).text("bounce (new sprites)"));
            ui.add(egui::Slider::new(&mut st.spawn_per_click, 1..=200).text("per click"));
        });
    egui::CollapsingHeader::new("Frame")
        .default_open(true)
        .show(ui, |ui| {
            ui.label(format!(
                "{:.2} ms mean, {:.2} ms p99 ({})",
                d.times.mean(),
                d.times.p99(),
                d.adapter
            ));
            frame_plot(ui, d.times);
        });
    ui.checkbox(&mut st.integer_zoom, "integer zoom (pixel art)");
    ui.checkbox(&mut st.sort_sprites, "sort sprites by y");
    ui.label(format!(
        "camera {:.0}, {:.0} ×{:.2} · WASD/arrows or right-drag pan, wheel zoom, click spawns, F12 screenshot",
        d.camera.0, d.camera.1, d.camera.2
    ));
}
