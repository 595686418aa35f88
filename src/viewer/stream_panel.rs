//! The streamed viewer's "Streaming" panel: residency figures, the LOD and drawing
//! toggles and the brush controls (the panel reads `Copy` stats and edits plain
//! settings, as `ui::budgets_window` does for the in-memory viewer).

use crate::render::{FrameStats, RenderSettings, ShadeMode};
use crate::terrain::{BrushKind, HistoryStats, LodMode, LodSettings, StreamFrameStats};

/// What the panel shows.
pub(super) struct PanelFigures<'a> {
    pub st: &'a StreamFrameStats,
    pub fs: &'a FrameStats,
    pub cache_budget: u64,
    pub atlas_slots: u64,
    pub adapter: &'a str,
}

/// The brush controls the panel edits.
pub(super) struct BrushUi<'a> {
    pub on: &'a mut bool,
    pub kind: &'a mut BrushKind,
    pub radius: &'a mut f32,
    pub strength: &'a mut f32,
    pub edited_tiles: usize,
    pub history: HistoryStats,
}

/// The "Streaming" panel: residency figures, the LOD and drawing toggles, the brush.
pub(super) fn stream_panel(
    ctx: &egui::Context,
    f: &PanelFigures,
    lod: &mut LodSettings,
    render: &mut RenderSettings,
    (boxes, freeze): (&mut bool, &mut bool),
    brush: &mut BrushUi,
) {
    let mib = |b: u64| b as f64 / (1u64 << 20) as f64;
    egui::Window::new("Streaming")
        .default_pos([8.0, 8.0])
        .show(ctx, |ui| {
            let (st, fs) = (f.st, f.fs);
            egui::Grid::new("stream figures")
                .striped(true)
                .show(ui, |ui| {
                    let mut row = |k: &str, v: String| {
                        ui.label(k);
                        ui.label(v);
                        ui.end_row();
                    };
                    row("adapter", f.adapter.to_string());
                    row(
                        "nodes",
                        format!("{} selected, {} drawn", st.selected, st.drawn),
                    );
                    row(
                        "fallback",
                        format!(
                            "{} nodes, at most {} levels coarser; {} holes",
                            st.fallback_nodes, st.max_fallback_levels, st.holes
                        ),
                    );
                    row(
                        "CPU pages",
                        format!(
                            "{} resident ({:.0} of {:.0} MiB), {} pinned, {} in flight",
                            st.pages.resident,
                            mib(st.pages.resident_bytes),
                            mib(f.cache_budget),
                            st.pages.pinned,
                            st.pages.in_flight
                        ),
                    );
                    row(
                        "page traffic",
                        format!(
                            "{} loaded, {} evicted, {} failed; {} this frame",
                            st.pages.loaded, st.pages.evicted, st.pages.failed, st.loads
                        ),
                    );
                    row(
                        "GPU atlas",
                        format!(
                            "{} pages this frame of {} slots, {} uploaded, {} missing",
                            fs.pages, f.atlas_slots, fs.page_uploads, fs.pages_missing
                        ),
                    );
                    row(
                        "CPU time",
                        format!(
                            "select {:.0} µs, streaming step {:.0} µs, prepare {:.0} µs",
                            st.select_us, st.frame_us, fs.prepare_us
                        ),
                    );
                    row(
                        "triangles",
                        format!("{} in {} draw calls", fs.triangles, fs.draw_calls),
                    );
                });
            ui.separator();
            ui.horizontal(|ui| {
                ui.radio_value(&mut lod.mode, LodMode::Ranges, "distance ranges");
                ui.radio_value(
                    &mut lod.mode,
                    LodMode::ScreenSpaceError,
                    "screen-space error",
                );
            });
            if lod.mode == LodMode::ScreenSpaceError {
                ui.add(
                    egui::Slider::new(&mut lod.max_pixel_error, 0.5..=16.0).text("max error, px"),
                );
            } else {
                ui.add(egui::Slider::new(&mut lod.lod_ratio, 1.5..=4.0).text("LOD ratio"));
            }
            let mut lod_colors = render.mode == ShadeMode::LodColors;
            ui.checkbox(&mut lod_colors, "LOD colours (L)");
            render.mode = if lod_colors {
                ShadeMode::LodColors
            } else {
                ShadeMode::Shaded
            };
            ui.checkbox(&mut render.wireframe, "wireframe");
            ui.checkbox(&mut render.morph, "morph");
            ui.checkbox(boxes, "node boxes");
            ui.checkbox(freeze, "freeze selection (F)");
            ui.separator();
            ui.checkbox(brush.on, "brush (B): left-drag paints");
            ui.horizontal(|ui| {
                ui.radio_value(brush.kind, BrushKind::Raise, "raise");
                ui.radio_value(brush.kind, BrushKind::Lower, "lower");
                ui.radio_value(brush.kind, BrushKind::Smooth, "smooth");
                ui.radio_value(brush.kind, BrushKind::Flatten { target: None }, "flatten");
            });
            ui.add(egui::Slider::new(brush.radius, 2.0..=500.0).text("radius, m"));
            ui.add(egui::Slider::new(brush.strength, 0.05..=200.0).text("strength per second"));
            let h = brush.history;
            ui.label(format!(
                "{} tiles edited in memory; {} strokes to undo, {} to redo ({:.1} of {:.0} MiB); Ctrl+S saves",
                brush.edited_tiles,
                h.undo_depth,
                h.redo_depth,
                mib(h.used_bytes),
                mib(h.budget_bytes)
            ));
        });
}
