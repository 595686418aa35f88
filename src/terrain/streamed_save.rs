//! Saving a [`StreamedTerrain`]: in place through the journal when the opened file
//! takes it, else a whole rewrite (see [`StreamedTerrain::save`]). The rest of the
//! streamed terrain (selection, residency, fallback, edits) is `streamed.rs`.

use super::sidecar::{sidecar_path, SidecarKey};
use super::streamed::{StreamedError, StreamedTerrain};
use crate::stream::{
    write_cog, write_in_place, CogCompression, CogOptions, CogReport, CrashAt, HeightSource,
    StreamError, TileKey, TileWrite,
};
use std::path::Path;
use std::time::Instant;

/// What [`StreamedTerrain::save`] wrote.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StreamSaveReport {
    /// The file (for an in-place save: its size, and `tiles` = the tiles written).
    pub cog: CogReport,
    /// Whether only the changed tiles were written, in place, through a journal.
    pub in_place: bool,
    /// Time taken, milliseconds.
    pub ms: f64,
    /// The sidecar could not be written (the file was).
    pub warning: Option<String>,
}

impl StreamedTerrain {
    /// Write the edited terrain to `path`.
    ///
    /// * **In place** when `path` is the file the terrain was opened from, that file
    ///   takes it ([`TiffSource::in_place_layout`]: uncompressed f32 tiles, as Terrane
    ///   writes them) and `opts` asks for no compression: only the tiles that changed
    ///   since it was opened or last saved are written, on every level, through a
    ///   journal ([`crate::stream::write_in_place`]), so a crash at any moment leaves the
    ///   old terrain or the new one. One brush dab writes a few tiles per level.
    /// * Otherwise the whole terrain is written as a tiled GeoTIFF with overviews
    ///   ([`write_cog`], every level read through the edits, so unedited tiles keep
    ///   their samples), beside `path` and renamed over it. A 32769² file (5.6 GiB)
    ///   takes about 28 s here.
    ///
    /// Either way a failed save leaves the old file whole and the edits here, the
    /// source's georeferencing is kept, and the quadtree is saved as `path`'s sidecar
    /// (its errors conservative where edited).
    pub fn save(
        &mut self,
        path: &Path,
        opts: &CogOptions,
    ) -> Result<StreamSaveReport, StreamedError> {
        self.save_with(path, opts, None)
    }

    /// [`StreamedTerrain::save`] with a simulated crash of an in-place save (tests of
    /// the journal): it stops at `crash` as a killed process would.
    #[doc(hidden)]
    pub fn save_crashing(
        &mut self,
        path: &Path,
        crash: CrashAt,
    ) -> Result<StreamSaveReport, StreamedError> {
        self.save_with(path, &CogOptions::default(), Some(crash))
    }

    fn save_with(
        &mut self,
        path: &Path,
        opts: &CogOptions,
        crash: Option<CrashAt>,
    ) -> Result<StreamSaveReport, StreamedError> {
        let start = Instant::now();
        let info = self.edits.info().clone();
        let sidecar = sidecar_path(path);
        let mut warning = None;
        let same = path.canonicalize().ok();
        let in_place = self
            .file
            .as_ref()
            .filter(|(p, _)| Some(p) == same.as_ref())
            .filter(|_| opts.compression == CogCompression::None)
            .map(|(_, o)| o.clone());
        let tree = &self.tree;
        let write_sidecar = |warning: &mut Option<String>| -> Result<(), StreamError> {
            let key = SidecarKey::of_file(path, info.width, info.depth)?;
            *warning = crate::heightfield::write_atomic(&sidecar, &tree.to_sidecar(&key))
                .err()
                .map(|e| {
                    format!(
                        "{}: the quadtree could not be saved: {e}",
                        sidecar.display()
                    )
                });
            Ok(())
        };
        let (cog, in_place) = match in_place {
            Some(layout) => {
                let dirty = self.edits.dirty_against(&self.on_disk)?;
                let keys: Vec<TileKey> = dirty.iter().map(|d| d.0).collect();
                // Keep the source's samples of those tiles before they are written over
                // (undo past this save goes back to them).
                self.edits.keep_originals(&keys)?;
                let oy = self.origin.y as f32;
                let writes: Vec<TileWrite> = dirty
                    .iter()
                    .map(|(k, t)| {
                        let l = info.levels[k.level as usize];
                        let mut bytes: Vec<u8> =
                            t.iter().flat_map(|h| (h + oy).to_le_bytes()).collect();
                        if layout.trailer {
                            let last: [u8; 4] = bytes[bytes.len() - 4..].try_into().unwrap();
                            bytes.extend(last);
                        }
                        TileWrite {
                            offset: layout.offsets[k.level as usize]
                                [(k.tz * l.tiles_x + k.tx) as usize],
                            bytes,
                        }
                    })
                    .collect();
                write_in_place(path, &writes, || write_sidecar(&mut warning), crash)?;
                self.on_disk.extend(dirty);
                let file_bytes = std::fs::metadata(path)
                    .map_err(|source| StreamError::Io {
                        path: path.to_path_buf(),
                        source,
                    })?
                    .len();
                let cog = CogReport {
                    width: info.width,
                    depth: info.depth,
                    levels: info.levels.len() as u32,
                    tiles: writes.len() as u64,
                    file_bytes,
                    bigtiff: file_bytes > u32::MAX as u64,
                    implausible_samples: 0,
                };
                (cog, true)
            }
            None => {
                let cog = write_cog(&*self.edits, path, opts)?;
                write_sidecar(&mut warning)?;
                if self
                    .file
                    .as_ref()
                    .is_some_and(|(p, _)| Some(p) == same.as_ref())
                {
                    // The opened file was replaced by another layout: its offsets are
                    // gone (the source still reads the old file's samples, which the
                    // edits are over).
                    self.file = None;
                }
                (cog, false)
            }
        };
        self.unsaved = false;
        Ok(StreamSaveReport {
            cog,
            in_place,
            ms: start.elapsed().as_secs_f64() * 1e3,
            warning,
        })
    }
}
