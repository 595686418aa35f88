//! Reading a source's full-resolution rows in bands, a row of tiles at a time (the
//! streamed quadtree build and the streaming converter).

use super::{HeightSource, SourceInfo, StreamError, TileKey};
use rayon::prelude::*;

/// Rows of a source's level 0, read a row of tiles at a time; the last row of tiles is
/// kept, since consecutive bands share it.
pub(crate) struct RowReader<'a> {
    src: &'a dyn HeightSource,
    width: usize,
    /// (tile row, its samples `tile_height × width`).
    cached: Option<(u32, Vec<f32>)>,
    /// Level-0 tiles read so far.
    pub tiles_read: u64,
    /// NoData samples the source reported in them.
    pub nodata: u64,
}

impl<'a> RowReader<'a> {
    /// A reader of `src`'s level 0.
    pub fn new(src: &'a dyn HeightSource) -> Self {
        Self {
            width: src.info().width as usize,
            src,
            cached: None,
            tiles_read: 0,
            nodata: 0,
        }
    }

    fn tile_row(&mut self, tr: u32) -> Result<&[f32], StreamError> {
        if self.cached.as_ref().is_none_or(|c| c.0 != tr) {
            let info = self.src.info();
            let (tw, th) = (info.tile_width as usize, info.tile_height as usize);
            let tiles_x = info.levels[0].tiles_x;
            let w = self.width;
            let src = self.src;
            let tiles: Vec<(Vec<f32>, u32)> = (0..tiles_x)
                .into_par_iter()
                .map(|tx| {
                    let mut t = vec![0f32; tw * th];
                    let r = src.read_tile(
                        TileKey {
                            level: 0,
                            tx,
                            tz: tr,
                        },
                        &mut t,
                    )?;
                    Ok((t, r.nodata))
                })
                .collect::<Result<_, StreamError>>()?;
            let mut rows = match self.cached.take() {
                Some((_, v)) if v.len() == th * w => v,
                _ => vec![0f32; th * w],
            };
            for (tx, (t, nodata)) in tiles.iter().enumerate() {
                let x0 = tx * tw;
                let n = tw.min(w - x0);
                for r in 0..th {
                    rows[r * w + x0..][..n].copy_from_slice(&t[r * tw..][..n]);
                }
                self.nodata += *nodata as u64;
            }
            self.tiles_read += tiles_x as u64;
            self.cached = Some((tr, rows));
        }
        Ok(&self.cached.as_ref().unwrap().1)
    }

    /// Sample rows `z0..=z1` into `out` (`width` samples per row).
    pub fn rows(&mut self, z0: u32, z1: u32, out: &mut Vec<f32>) -> Result<(), StreamError> {
        let th = self.src.info().tile_height;
        let w = self.width;
        out.clear();
        let mut z = z0;
        while z <= z1 {
            let tr = z / th;
            let end = ((tr + 1) * th - 1).min(z1);
            let rows = self.tile_row(tr)?;
            let a = (z - tr * th) as usize * w;
            let b = (end - tr * th + 1) as usize * w;
            out.extend_from_slice(&rows[a..b]);
            z = end + 1;
        }
        Ok(())
    }
}

/// Level-0 samples `[x0, x1] × [z0, z1]` (closed ranges), row-major, copied out of the
/// tiles that `tile(tx, tz)` returns (from the source, or a caller's memo of tiles).
pub(crate) fn gather_rect<T: AsRef<[f32]>>(
    info: &SourceInfo,
    (x0, z0, x1, z1): (u32, u32, u32, u32),
    mut tile: impl FnMut(u32, u32) -> Result<T, StreamError>,
) -> Result<Vec<f32>, StreamError> {
    let (tw, th) = (info.tile_width, info.tile_height);
    let w = x1 - x0 + 1;
    let mut h = vec![0f32; w as usize * (z1 - z0 + 1) as usize];
    for tz in z0 / th..=z1 / th {
        for tx in x0 / tw..=x1 / tw {
            let t = tile(tx, tz)?;
            let t = t.as_ref();
            let (ax, bx) = (x0.max(tx * tw), x1.min(tx * tw + tw - 1));
            let (az, bz) = (z0.max(tz * th), z1.min(tz * th + th - 1));
            for z in az..=bz {
                let row =
                    &t[((z - tz * th) * tw + ax - tx * tw) as usize..][..(bx - ax + 1) as usize];
                let at = ((z - z0) * w + ax - x0) as usize;
                h[at..at + row.len()].copy_from_slice(row);
            }
        }
    }
    Ok(h)
}
