//! The egui debug panel (feature `ui`): "Budgets", what each structure may use and what
//! it uses now, a frame-time plot (egui_plot), debug toggles and LOD sliders. It only reads the
//! core's `Copy` stats structs and edits plain settings, so any egui host can show it.

mod budgets;
mod frame_times;
mod tiles_panel;

pub use budgets::{
    budgets_ui, budgets_window, PanelData, PanelRequests, PanelState, PropFigures, StreamFigures,
};
pub use frame_times::FrameTimes;
pub use tiles_panel::{tiles_ui, tiles_window, TilesPanelData, TilesPanelState};

/// One key/value row of a panel's `Grid`, with what the number measures on hover.
fn row(ui: &mut egui::Ui, name: &str, value: String, hover: &str) {
    ui.label(name).on_hover_text(hover);
    ui.label(value).on_hover_text(hover);
    ui.end_row();
}
