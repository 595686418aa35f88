//! The terrain viewer's always-visible HUD line and its F1 help window.

use crate::ui::FrameTimes;
use glam::DVec3;

/// The HUD's one line: FPS, frame time (as measured), triangles, nodes, height above
/// the ground, the last pick and the last message.
pub(super) fn hud_line(
    times: &FrameTimes,
    lod: &crate::terrain::LodStats,
    above: f64,
    pick: Option<DVec3>,
    status: &str,
) -> String {
    let ms = times.last_ms();
    let fps = if ms > 0.0 { 1000.0 / ms } else { 0.0 };
    let pick = pick.map_or_else(
        || "no pick".to_string(),
        |p| format!("pick {:.1}, {:.1}, {:.1}", p.x, p.y, p.z),
    );
    format!(
        "{fps:.1} fps · {ms:.1} ms · {} triangles · {} nodes · {above:.0} m above ground · {pick}{}{status} · F1 help",
        lod.triangles,
        lod.selected,
        if status.is_empty() { "" } else { " · " }
    )
}

/// The always-visible HUD line (top right, click-through) and the F1 help window.
pub(super) fn hud_and_help(ctx: &egui::Context, hud: &str, help: &mut bool) {
    egui::Area::new(egui::Id::unique("terrane hud"))
        .anchor(egui::Align2::RIGHT_TOP, [-8.0, 8.0])
        .interactable(false)
        .show(ctx, |ui| {
            egui::Frame::popup(ui.style()).show(ui, |ui| {
                ui.label(egui::RichText::new(hud).monospace());
            });
        });
    if *help {
        egui::Window::new("Keys and mouse (F1)")
            .open(help)
            .default_pos([400.0, 80.0])
            .show(ctx, |ui| {
                egui::Grid::new("help").striped(true).show(ui, |ui| {
                    for (k, what) in HELP {
                        ui.label(*k);
                        ui.label(*what);
                        ui.end_row();
                    }
                });
            });
    }
}

/// Every binding, as F1 shows it.
const HELP: &[(&str, &str)] = &[
    (
        "W A S D / arrows",
        "fly forward, left, back, right (orbit: move the target)",
    ),
    ("E / Space, Q", "up, down (orbit: closer, farther)"),
    ("Shift", "four times faster"),
    ("right-drag", "look around"),
    ("wheel", "fly speed (orbit: distance)"),
    ("left click", "pick the ground point (shown in the HUD)"),
    (
        "left drag (B on)",
        "paint with the brush; one stroke per press",
    ),
    ("B", "brush on/off"),
    ("Ctrl+Z", "undo the last stroke"),
    ("Ctrl+Shift+Z, Ctrl+Y", "redo"),
    ("Ctrl+S", "save (the source file or --save-to)"),
    ("drop a file", "open a heightmap"),
    ("Home", "frame the whole terrain"),
    ("O", "orbit / fly camera"),
    ("F", "freeze the selection (the frustum is drawn)"),
    ("L", "LOD colours on/off"),
    ("G", "debug look on/off (plain shading, flat sky)"),
    ("F12", "screenshot"),
    ("F1", "this help"),
];
