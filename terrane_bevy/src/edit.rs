//! Editing: [`TerrainEdit`] messages (brush dabs in strokes, undo, redo, save), applied
//! in `PostUpdate` before the frame's drawing, as `terrane view` applies them: the
//! heights, the quadtree, the picker and the drawn pages follow; every outcome is
//! answered by a [`TerrainEdited`] message.

use crate::source::TerrainState;
use bevy::prelude::*;
use std::path::PathBuf;
use terrane::heightfield::SampleRect;
use terrane::stream::CogOptions;
use terrane::terrain::Brush;

/// An edit of the terrain entity `terrain`.
#[derive(Message, Clone, Debug, PartialEq)]
pub enum TerrainEdit {
    /// Start a stroke: the dabs until [`TerrainEdit::EndStroke`] undo as one.
    BeginStroke {
        /// The terrain entity.
        terrain: Entity,
    },
    /// One brush application (raise, lower, smooth, flatten; centre in Terrane world
    /// X/Z metres, see [`Brush`]). Outside a stroke it is a stroke of its own.
    Brush {
        /// The terrain entity.
        terrain: Entity,
        /// The brush.
        brush: Brush,
    },
    /// End the open stroke.
    EndStroke {
        /// The terrain entity.
        terrain: Entity,
    },
    /// Undo the last stroke.
    Undo {
        /// The terrain entity.
        terrain: Entity,
    },
    /// Redo the last undone stroke.
    Redo {
        /// The terrain entity.
        terrain: Entity,
    },
    /// Save the terrain as a GeoTIFF (atomic: a crash leaves the old file or the new
    /// one, never a mix): to `path`, or the file it was opened from.
    Save {
        /// The terrain entity.
        terrain: Entity,
        /// Where (`None`: the file it came from).
        path: Option<PathBuf>,
    },
}

/// What a [`TerrainEdit`] did.
#[derive(Message, Clone, Debug, PartialEq)]
pub enum TerrainEdited {
    /// Heights changed in this level-0 sample rectangle (a brush, undo or redo).
    Changed {
        /// The terrain entity.
        terrain: Entity,
        /// The samples that may have changed.
        rect: SampleRect,
    },
    /// Saved to this file.
    Saved {
        /// The terrain entity.
        terrain: Entity,
        /// The file written.
        path: PathBuf,
    },
    /// The edit failed (the reason names the file or the value).
    Failed {
        /// The terrain entity.
        terrain: Entity,
        /// Why.
        reason: String,
    },
}

impl TerrainEdit {
    fn terrain(&self) -> Entity {
        match self {
            Self::BeginStroke { terrain }
            | Self::Brush { terrain, .. }
            | Self::EndStroke { terrain }
            | Self::Undo { terrain }
            | Self::Redo { terrain }
            | Self::Save { terrain, .. } => *terrain,
        }
    }
}

pub(crate) fn apply_edits(
    mut edits: MessageReader<TerrainEdit>,
    mut done: MessageWriter<TerrainEdited>,
    terrains: Query<&TerrainState>,
) {
    for edit in edits.read() {
        let terrain = edit.terrain();
        let Ok(state) = terrains.get(terrain) else {
            done.write(TerrainEdited::Failed {
                terrain,
                reason: format!("entity {terrain} has no opened terrain"),
            });
            continue;
        };
        let mut guard = state.lock();
        let core = &mut *guard;
        let changed = match edit {
            TerrainEdit::BeginStroke { .. } => {
                core.history.begin_stroke();
                Ok(None)
            }
            TerrainEdit::EndStroke { .. } => {
                core.history.end_stroke();
                Ok(None)
            }
            TerrainEdit::Brush { brush, .. } => core
                .terrain
                .apply_brush_recorded(brush, &mut core.history)
                .map_err(|e| e.to_string()),
            TerrainEdit::Undo { .. } => core
                .terrain
                .undo(&mut core.history)
                .map_err(|e| e.to_string()),
            TerrainEdit::Redo { .. } => core
                .terrain
                .redo(&mut core.history)
                .map_err(|e| e.to_string()),
            TerrainEdit::Save { path, .. } => {
                let Some(path) = path.clone().or_else(|| state.path.clone()) else {
                    done.write(TerrainEdited::Failed {
                        terrain,
                        reason: "save: the terrain has no file; give a path".into(),
                    });
                    continue;
                };
                match core.terrain.save(&path, &CogOptions::default()) {
                    Ok(_) => {
                        done.write(TerrainEdited::Saved { terrain, path });
                    }
                    Err(e) => {
                        done.write(TerrainEdited::Failed {
                            terrain,
                            reason: format!("saving {}: {e}", path.display()),
                        });
                    }
                }
                continue;
            }
        };
        match changed {
            Ok(Some(rect)) => {
                // The picker follows every rectangle the terrain says changed.
                for r in core.terrain.take_changed_rects() {
                    if let Err(e) = core.picker.update_from(&core.terrain, r) {
                        warn!("terrain {terrain}: picker update: {e}");
                    }
                }
                done.write(TerrainEdited::Changed { terrain, rect });
            }
            Ok(None) => {}
            Err(reason) => {
                done.write(TerrainEdited::Failed { terrain, reason });
            }
        }
    }
}
