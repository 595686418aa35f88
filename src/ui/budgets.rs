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
    /// The look (materials, sky, fog, shadows, water, or the debug look).
    pub look: crate::look::LookSettings,
    /// The sun sliders' values (azimuth, elevation in degrees); `look.sun` takes
    /// them on release (the light pages are computed again).
    pub sun_edit: [f32; 2],
    /// The water slider's level (m), kept while the water is off.
    pub water_level: f32,
    /// The material layers' rules the panel edits (the viewer applies a change with
    /// `TerrainRenderer::set_rules`; the textures stay).
    pub materials: crate::look::Materials,
    /// The light sliders' values; `look.light` takes them on release.
    pub light_edit: crate::look::LightParams,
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
            look: crate::look::LookSettings::default(),
            sun_edit: {
                let s = crate::look::Sun::default();
                [s.azimuth_deg, s.elevation_deg]
            },
            water_level: 0.0,
            materials: crate::look::Materials::default(),
            light_edit: crate::look::LightParams::default(),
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
    /// GPU texture memory, bytes: height and light pages, material layers and splat
    /// maps.
    pub texture_bytes: (u64, u64),
    /// The terrain's lowest and highest height (m), for the water slider.
    pub height_range: (f32, f32),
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

/// The "Look" section: the debug-look switch, materials, sky, fog, shadows, the sun,
/// the water.
fn look_ui(ui: &mut egui::Ui, st: &mut PanelState, d: &PanelData) {
    egui::CollapsingHeader::new("Look")
        .default_open(false)
        .show(ui, |ui| {
            let lk = &mut st.look;
            ui.checkbox(&mut lk.debug, "debug look (G)")
                .on_hover_text("Plain height-and-slope shading on a flat sky: the look before materials, fog, shadows and water.");
            ui.add_enabled_ui(!lk.debug, |ui| {
                ui.checkbox(&mut lk.materials, "materials")
                    .on_hover_text("Grass, dirt, rock, snow and sand layers by height (m), slope and curvature, height-blended.");
                ui.checkbox(&mut lk.albedo, "albedo only")
                    .on_hover_text("The surface colour unlit: no sun, shadows, fog, water or tone curve.");
                ui.checkbox(&mut lk.sky, "sky").on_hover_text("Sky gradient and sun disc.");
                let mut fog = lk.fog.is_some();
                ui.checkbox(&mut fog, "fog").on_hover_text("Height fog with aerial perspective.");
                match (fog, lk.fog) {
                    (true, None) => lk.fog = Some(Default::default()),
                    (false, Some(_)) => lk.fog = None,
                    _ => {}
                }
                if let Some(f) = lk.fog.as_mut() {
                    let mut per_km = f.density * 1000.0;
                    if ui
                        .add(egui::Slider::new(&mut per_km, 0.0..=2.0).text("fog /km"))
                        .on_hover_text("Extinction per kilometre at the terrain's lowest height.")
                        .changed()
                    {
                        f.density = per_km / 1000.0;
                    }
                    ui.add(egui::Slider::new(&mut f.falloff_m, 50.0..=5000.0).logarithmic(true).text("fog height m"))
                        .on_hover_text("Height over which the fog thins by e.");
                }
                ui.checkbox(&mut lk.shadows, "sun shadows")
                    .on_hover_text("From light pages swept from the heights (same reach on every level).");
                ui.checkbox(&mut lk.ao, "ambient occlusion")
                    .on_hover_text("Obscurance from the heights around each sample.");
                let le = &mut st.light_edit;
                let r1 = ui.add(egui::Slider::new(&mut le.max_reach_m, 50.0..=8000.0).logarithmic(true).text("shadow reach m"))
                    .on_hover_text("Longest shadow (also bounded by the relief over tan(elevation) and 512 level-0 samples); relights on release.");
                let r2 = ui.add(egui::Slider::new(&mut le.ao_radius_m, 2.0..=200.0).logarithmic(true).text("AO radius m"));
                let r3 = ui.add(egui::Slider::new(&mut le.ao_strength, 0.0..=4.0).text("AO strength"));
                let released = |r: &egui::Response| r.drag_stopped() || (r.changed() && !r.dragged());
                if released(&r1) || released(&r2) || released(&r3) {
                    lk.light.max_reach_m = le.max_reach_m;
                    lk.light.ao_radius_m = le.ao_radius_m;
                    lk.light.ao_strength = le.ao_strength;
                }
                lk.light.shadows = true;
                lk.light.ao = true;
                let a = ui.add(egui::Slider::new(&mut st.sun_edit[0], 0.0..=360.0).text("sun azimuth °"))
                    .on_hover_text("Clockwise from north (−Z); the shadows are computed again on release.");
                let e = ui.add(egui::Slider::new(&mut st.sun_edit[1], 1.0..=90.0).text("sun elevation °"));
                let done = |r: &egui::Response| r.drag_stopped() || (r.changed() && !r.dragged());
                if done(&a) || done(&e) {
                    if let Ok(s) = crate::look::Sun::new(st.sun_edit[0], st.sun_edit[1]) {
                        lk.sun = s;
                    }
                }
                let mut water = lk.water.is_some();
                ui.checkbox(&mut water, "water").on_hover_text("A water plane at the level below.");
                let (lo, hi) = d.height_range;
                let wr = ui.add(egui::Slider::new(&mut st.water_level, lo.min(hi)..=hi.max(lo + 1.0)).text("water level m"));
                if water {
                    let mut w = lk.water.unwrap_or(crate::look::Water { level_m: st.water_level, clarity_m: 3.0, waves: 1.0 });
                    w.level_m = st.water_level;
                    if wr.changed() || lk.water.is_none() {
                        lk.water = Some(w);
                    }
                    if let Some(w) = lk.water.as_mut() {
                        ui.add(egui::Slider::new(&mut w.clarity_m, 0.2..=30.0).logarithmic(true).text("clarity m"));
                        ui.add(egui::Slider::new(&mut w.waves, 0.0..=3.0).text("ripples"));
                    }
                } else {
                    lk.water = None;
                }
            });
            materials_ui(ui, &mut st.materials);
            egui::Grid::new("look").striped(true).show(ui, |ui| {
                let f = d.frame;
                row(ui, "light pages", format!("{} this frame, {:.0} µs", f.light_pages, f.light_us), "Sun shadow and occlusion pages computed on the CPU (when pages arrive, after edits, after the sun moves).");
                if f.sun_pending {
                    row(ui, "sun", "relighting".into(), "The light pages are being computed for the new sun.");
                }
                row(ui, "textures", format!("{:.1} MiB pages, {:.1} MiB materials", d.texture_bytes.0 as f64 / 1048576.0, d.texture_bytes.1 as f64 / 1048576.0), "GPU memory: height + light page atlases; material layer arrays (all mips) and splat maps.");
            });
        });
}

/// The material layers' rules: per layer its weight and its height and slope bands;
/// the blend, noise, detail and triplanar settings.
fn materials_ui(ui: &mut egui::Ui, m: &mut crate::look::Materials) {
    egui::CollapsingHeader::new("Material layers")
        .default_open(false)
        .show(ui, |ui| {
            ui.add(egui::Slider::new(&mut m.blend_depth, 0.01..=1.0).text("height blend depth"))
                .on_hover_text("How far below the highest (weight + detail height) a layer still shows: small is sharp.");
            ui.add(egui::Slider::new(&mut m.border_noise, 0.0..=60.0).text("border noise m"))
                .on_hover_text("Metres of height (and half as many degrees of slope) by which noise moves the rules' borders.");
            ui.add(egui::Slider::new(&mut m.triplanar_deg, 0.0..=90.0).text("triplanar above °"));
            let far = m.detail_far_m;
            ui.add(egui::Slider::new(&mut m.detail_near_m, 0.0..=far.max(1.0) - 1.0).text("detail full to m"));
            let near = m.detail_near_m;
            ui.add(egui::Slider::new(&mut m.detail_far_m, near + 1.0..=5000.0).logarithmic(true).text("detail gone at m"));
            for l in m.layers.iter_mut() {
                ui.separator();
                ui.label(&l.name);
                let r = &mut l.rule;
                ui.add(egui::Slider::new(&mut r.weight, 0.0..=1.0).text("weight"));
                ui.horizontal(|ui| {
                    ui.label(if r.above_water { "height above water m" } else { "height m" });
                    let (lo, hi) = (r.height_m[0], r.height_m[1]);
                    let mut a = lo.max(-20000.0);
                    let mut b = hi.min(20000.0);
                    ui.add(egui::DragValue::new(&mut a).speed(5.0).range(-20000.0..=b));
                    ui.add(egui::DragValue::new(&mut b).speed(5.0).range(a..=20000.0));
                    // The open ends stay open unless moved.
                    if a != lo.max(-20000.0) {
                        r.height_m[0] = a;
                    }
                    if b != hi.min(20000.0) {
                        r.height_m[1] = b;
                    }
                });
                ui.horizontal(|ui| {
                    ui.label("slope °");
                    let hi = r.slope_deg[1];
                    ui.add(egui::DragValue::new(&mut r.slope_deg[0]).speed(0.5).range(0.0..=hi));
                    let lo = r.slope_deg[0];
                    ui.add(egui::DragValue::new(&mut r.slope_deg[1]).speed(0.5).range(lo..=90.0));
                });
            }
        });
}

/// The LOD colours' legend: a swatch per level.
fn lod_legend(ui: &mut egui::Ui, levels: usize) {
    ui.horizontal_wrapped(|ui| {
        ui.label("levels:");
        for k in 0..levels.max(1) {
            let [r, g, b] = crate::debug::level_color(k as u8);
            let (rect, _) = ui.allocate_exact_size(egui::vec2(14.0, 14.0), egui::Sense::hover());
            ui.painter()
                .rect_filled(rect, 2.0, egui::Color32::from_rgb(r, g, b));
            ui.label(k.to_string());
        }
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
                row(
                    ui,
                    "passes (CPU)",
                    format!(
                        "terrain {:.0} µs (light pages {:.0}), props {}",
                        f.prepare_us,
                        f.light_us,
                        d.props
                            .map_or("off".into(), |p| format!("{:.0} µs", p.draw.prepare_us + p.cull.us))
                    ),
                    "Per pass, the CPU time of this frame: the terrain's prepare (light pages computed for arriving pages included), the props' cull and upload. The sky costs no CPU. GPU times per pass: `terrane bench render` on hardware with timestamp queries.",
                );
                row(
                    ui,
                    "texture memory",
                    format!(
                        "{:.1} MiB",
                        (d.texture_bytes.0 + d.texture_bytes.1) as f64 / 1048576.0
                    ),
                    "Height + light page atlases and the material layers' arrays.",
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
    look_ui(ui, st, d);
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
            if st.lod_colors {
                let levels = d
                    .lod
                    .visited_per_level
                    .iter()
                    .rposition(|&v| v > 0)
                    .map_or(1, |i| i + 1);
                lod_legend(ui, levels);
            }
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
            texture_bytes: (0, 0),
            height_range: (0.0, 100.0),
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
