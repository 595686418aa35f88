//! Saving a [`Terrain`]: in place through the journal when the opened file
//! takes it, else a whole rewrite (see [`Terrain::save`]). The rest of the
//! streamed terrain (selection, residency, fallback) is `streamed.rs`, its edits `streamed_edit.rs`.

use super::sidecar::{sidecar_path, SidecarKey};
use super::terrain::{Terrain, TerrainError};
use crate::stream::{
    write_cog, write_in_place, CogCompression, CogOptions, CogReport, CrashAt, HeightSource,
    StreamError, TileKey, TileWrite,
};
use std::path::Path;
use std::time::Instant;

/// What [`Terrain::save`] wrote.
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

impl Terrain {
    /// Whether [`Terrain::save`] to `path` with `opts` writes only the
    /// changed tiles in place (the file it was opened from, uncompressed, laid out as
    /// Terrane writes it) rather than the whole file.
    pub fn saves_in_place(&self, path: &Path, opts: &CogOptions) -> bool {
        let same = path.canonicalize().ok();
        opts.compression == CogCompression::None
            && self
                .file
                .as_ref()
                .is_some_and(|(p, _)| Some(p) == same.as_ref())
    }

    /// A whole-file save of the terrain as it is now, to run on any thread
    /// ([`WholeSave::run`]) while the terrain goes on being drawn and edited (it writes a
    /// frozen copy of the edits: [`crate::stream::EditedSource::frozen`]). After it
    /// succeeds, call [`Terrain::saved_whole`]. [`Terrain::save`] of a
    /// file that is not saved in place is this, run at once.
    pub fn whole_save(&self, path: &Path, opts: &CogOptions) -> WholeSave {
        WholeSave {
            src: self.edits.frozen(),
            tree: self.tree.clone(),
            path: path.to_path_buf(),
            opts: *opts,
        }
    }

    /// A [`WholeSave`] to `path` succeeded: the terrain no longer takes in-place saves
    /// over a file it rewrote, and it has unsaved edits only if some were made since the
    /// save began (`edited_since`).
    pub fn saved_whole(&mut self, path: &Path, edited_since: bool) {
        let same = path.canonicalize().ok();
        if self
            .file
            .as_ref()
            .is_some_and(|(p, _)| Some(p) == same.as_ref())
        {
            self.file = None;
        }
        self.unsaved = edited_since;
    }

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
    ) -> Result<StreamSaveReport, TerrainError> {
        self.save_with(path, opts, None)
    }

    /// [`Terrain::save`] with a simulated crash of an in-place save (tests of
    /// the journal): it stops at `crash` as a killed process would.
    #[doc(hidden)]
    pub fn save_crashing(
        &mut self,
        path: &Path,
        crash: CrashAt,
    ) -> Result<StreamSaveReport, TerrainError> {
        self.save_with(path, &CogOptions::default(), Some(crash))
    }

    fn save_with(
        &mut self,
        path: &Path,
        opts: &CogOptions,
        crash: Option<CrashAt>,
    ) -> Result<StreamSaveReport, TerrainError> {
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
                let rep = self.whole_save(path, opts).run()?;
                self.saved_whole(path, false);
                return Ok(StreamSaveReport {
                    ms: start.elapsed().as_secs_f64() * 1e3,
                    ..rep
                });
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

/// A whole-file save prepared by [`Terrain::whole_save`]: the edits as they were,
/// the quadtree, the path. `Send`: run it on a worker.
pub struct WholeSave {
    src: crate::stream::EditedSource,
    tree: super::quadtree::QuadTree,
    path: std::path::PathBuf,
    opts: CogOptions,
}

impl WholeSave {
    /// The file it writes.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Write the file (atomically: a failure leaves the old one) and its quadtree
    /// sidecar (a sidecar that cannot be written is a warning: the next open rebuilds
    /// it).
    pub fn run(self) -> Result<StreamSaveReport, TerrainError> {
        let start = Instant::now();
        let info = self.src.info().clone();
        let cog = write_cog(&self.src, &self.path, &self.opts)?;
        let sidecar = sidecar_path(&self.path);
        let key = SidecarKey::of_file(&self.path, info.width, info.depth)?;
        let warning = crate::heightfield::write_atomic(&sidecar, &self.tree.to_sidecar(&key))
            .err()
            .map(|e| {
                format!(
                    "{}: the quadtree could not be saved: {e}",
                    sidecar.display()
                )
            });
        Ok(StreamSaveReport {
            cog,
            in_place: false,
            ms: start.elapsed().as_secs_f64() * 1e3,
            warning,
        })
    }
}
