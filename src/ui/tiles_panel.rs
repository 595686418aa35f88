//! The 2D viewer's "Budgets" panel.

use super::frame_times::{frame_plot, FrameTimes};
use super::row;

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
    /// Outline the map's objects (every shape, rotated) over the map.
    pub show_objects: bool,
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
            show_objects: true,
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
    pub broadphase: &'a crate::spatial::BroadphaseStats,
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
                row(ui, "tiles drawn", d.draw.tiles.to_string(), "Tile quads drawn this frame: every tile of the visible chunks kept in the GPU pool, plus the per-frame ones culled tile by tile.");
                row(ui, "map sprites", d.draw.sprites.to_string(), "Tile objects of the map's object layers in view.");
                row(ui, "image-layer quads", d.draw.images.to_string(), "Copies of image layers in view (repeated images draw one quad per copy).");
                row(ui, "chunk index nodes", d.draw.nodes.to_string(), "Loose-quadtree nodes over the chunks, all layers.");
                row(ui, "frame prep (CPU)", format!("{:.0} µs", d.prepare_us), "CPU time of the frame's map and sprites: select chunks, build the quads of chunks new to the GPU pool and of the per-frame list, upload them.");
            });
        });
    egui::CollapsingHeader::new("Renderer")
        .default_open(true)
        .show(ui, |ui| {
            egui::Grid::new("tgpu").striped(true).show(ui, |ui| {
                row(ui, "instances / capacity", format!("{} / {}", d.gpu.instances, d.gpu.capacity), "Quads drawn this frame (from the pool and the per-frame buffer), and what the per-frame buffer holds before it grows.");
                row(ui, "from the pool", format!("{} ({:.1} MiB pool)", d.gpu.pool_instances, d.gpu.pool_bytes as f64 / 1048576.0), "Quads drawn from tile-layer chunks kept on the GPU between frames, and the pool's size.");
                row(ui, "draw calls", d.gpu.draw_calls.to_string(), "One multi-draw per cached tile layer (one per chunk where the device lacks INDIRECT_FIRST_INSTANCE), one per per-frame range, one for the game sprites.");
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
    ui.checkbox(&mut st.show_objects, "outline map objects")
        .on_hover_text("Every object of the map's object layers (rectangles, ellipses, capsules, polygons, polylines, points, text boxes, tile objects), as data a game can turn into colliders or triggers.");
    ui.label(format!(
        "camera {:.0}, {:.0} ×{:.2} · WASD/arrows or right-drag pan, wheel zoom, click spawns, F12 screenshot",
        d.camera.0, d.camera.1, d.camera.2
    ));
}
