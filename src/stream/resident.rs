//! [`ResidentSource`]: the terrain's heights held in memory as one heightfield, which
//! the edit layer writes in place: the fully resident case of a streamed terrain's
//! source. Its pages are never copied (a page cache over it passes reads through),
//! edits cost what an edit of a plain heightfield costs, and overviews are the
//! decimated lattice read on demand, so they follow every edit for free.

use super::source::read_decimated;
use super::{HeightSource, SourceInfo, StreamError, TileKey, TileRead};
use crate::heightfield::Heightfield;
use std::sync::{RwLock, RwLockReadGuard, RwLockWriteGuard};

/// The heights of a resident terrain, borrowed for reading (see
/// [`ResidentSource::heightfield`]).
pub type HeightsRef<'a> = RwLockReadGuard<'a, Heightfield>;

/// A heightfield in memory that edits write in place. See the module docs.
pub struct ResidentSource {
    hf: RwLock<Heightfield>,
    info: SourceInfo,
}

impl ResidentSource {
    /// `hf` seen as square tiles of `tile` samples (a multiple of 16; the page size a
    /// renderer uploads) with decimated overviews. Errors: a tile size that is not a
    /// multiple of 16 in 16..=4096.
    pub fn new(hf: Heightfield, tile: u32) -> Result<Self, StreamError> {
        let mut info = SourceInfo::new(hf.width(), hf.depth(), tile, hf.spacing(), hf.origin())?;
        info.geo = hf.geo().cloned();
        Ok(Self {
            hf: RwLock::new(hf),
            info,
        })
    }

    /// The heights now (a read lock: edits wait while it is held).
    pub fn heightfield(&self) -> HeightsRef<'_> {
        self.hf.read().unwrap_or_else(|e| e.into_inner())
    }

    /// The heights for writing (the edit layer's in-place writes and undo).
    pub(crate) fn heightfield_mut(&self) -> RwLockWriteGuard<'_, Heightfield> {
        self.hf.write().unwrap_or_else(|e| e.into_inner())
    }

    /// The heights, taken back.
    pub fn into_heightfield(self) -> Heightfield {
        self.hf.into_inner().unwrap_or_else(|e| e.into_inner())
    }
}

impl HeightSource for ResidentSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn is_resident(&self) -> bool {
        true
    }

    fn read_tile(&self, key: TileKey, out: &mut [f32]) -> Result<TileRead, StreamError> {
        read_decimated(&self.heightfield(), &self.info, key, out)
    }
}
