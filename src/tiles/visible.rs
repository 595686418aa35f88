//! Which chunks a camera rectangle sees, through the 2D loose quadtree over the
//! non-empty chunks of a layer, with stats for the budget panel.

use super::map::{ChunkPos, TileLayer};
use crate::math::Aabb2;
use crate::spatial::{Broadphase, BroadphaseError, Handle, LooseQuadtree, QuadtreeParams};
use glam::Vec2;
use std::collections::HashMap;

/// What a visible-chunk query found.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct ChunkStats {
    /// Non-empty chunks indexed.
    pub chunks: u32,
    /// Chunks the last query returned.
    pub visible: u32,
    /// Non-empty tiles in the visible chunks.
    pub tiles: u64,
    /// Quadtree nodes in use.
    pub nodes: u32,
}

/// The non-empty chunks of one tile layer in a loose quadtree, in map pixels.
pub struct ChunkIndex {
    tree: LooseQuadtree,
    chunk_of: HashMap<Handle, ChunkPos>,
    chunk_px: Vec2,
    stats: ChunkStats,
    hits: Vec<Handle>,
}

impl ChunkIndex {
    /// Index `layer`'s chunks of an orthogonal map (tiles of `tile_w × tile_h` pixels).
    pub fn new(layer: &TileLayer, tile_w: u32, tile_h: u32) -> Result<Self, BroadphaseError> {
        let n = layer.chunk_size() as f32;
        let chunk_px = Vec2::new(n * tile_w as f32, n * tile_h as f32);
        let boxes: Vec<(ChunkPos, Aabb2)> = layer
            .chunks()
            .map(|(c, _)| {
                let lo = Vec2::new(c.x as f32, c.y as f32) * chunk_px;
                (c, Aabb2::new(lo, lo + chunk_px))
            })
            .collect();
        let mut s = Self::from_boxes(&boxes)?;
        s.chunk_px = chunk_px;
        Ok(s)
    }

    /// Index chunks by the world boxes their tiles can cover (any projection).
    pub fn from_boxes(boxes: &[(ChunkPos, Aabb2)]) -> Result<Self, BroadphaseError> {
        let mut tree = LooseQuadtree::new(QuadtreeParams::default())?;
        let mut chunk_of = HashMap::new();
        for &(c, b) in boxes {
            let h = tree.insert(b)?;
            chunk_of.insert(h, c);
        }
        let chunk_px = boxes.first().map_or(Vec2::ZERO, |(_, b)| b.max - b.min);
        let stats = ChunkStats {
            chunks: chunk_of.len() as u32,
            nodes: tree.stats().cells,
            ..ChunkStats::default()
        };
        Ok(Self {
            tree,
            chunk_of,
            chunk_px,
            stats,
            hits: Vec::new(),
        })
    }

    /// Chunks overlapping the camera rectangle `view` (map pixels), sorted; `layer`
    /// gives the tile counts for the stats.
    pub fn visible(
        &mut self,
        view: Aabb2,
        layer: &TileLayer,
    ) -> Result<Vec<ChunkPos>, BroadphaseError> {
        let mut out = Vec::new();
        self.visible_into(view, layer, &mut out)?;
        out.sort_unstable();
        Ok(out)
    }

    /// [`ChunkIndex::visible`] into a reused vector, in no particular order.
    pub fn visible_into(
        &mut self,
        view: Aabb2,
        layer: &TileLayer,
        out: &mut Vec<ChunkPos>,
    ) -> Result<(), BroadphaseError> {
        self.hits.clear();
        self.tree.query(view, &mut self.hits)?;
        out.clear();
        out.extend(self.hits.iter().map(|h| self.chunk_of[h]));
        self.stats.visible = out.len() as u32;
        self.stats.tiles = out
            .iter()
            .filter_map(|c| layer.chunk(*c))
            .map(|ch| ch.filled() as u64)
            .sum();
        Ok(())
    }

    /// Chunk size in pixels (of the first chunk's box for [`ChunkIndex::from_boxes`]).
    pub fn chunk_pixels(&self) -> Vec2 {
        self.chunk_px
    }

    /// Stats of the index and the last query.
    pub fn stats(&self) -> ChunkStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use crate::tiles::{Tile, TilePos};

    #[test]
    fn visible_chunks_match_brute_force() {
        let mut rng = SplitMix64::new(2);
        let mut layer = TileLayer::new("g", 16);
        for _ in 0..3000 {
            let p = TilePos {
                x: rng.range_u32(0, 2000) as i32 - 1000,
                y: rng.range_u32(0, 1200) as i32 - 600,
            };
            layer.set(p, Tile::new(1));
        }
        let mut idx = ChunkIndex::new(&layer, 8, 8).unwrap();
        let px = idx.chunk_pixels();
        for _ in 0..200 {
            let c = Vec2::new(
                rng.range_f32(-9000.0, 9000.0),
                rng.range_f32(-5000.0, 5000.0),
            );
            let half = Vec2::new(rng.range_f32(1.0, 1500.0), rng.range_f32(1.0, 900.0));
            let view = Aabb2::new(c - half, c + half);
            let got = idx.visible(view, &layer).unwrap();
            let mut want: Vec<ChunkPos> = layer
                .chunks()
                .map(|(p, _)| p)
                .filter(|p| {
                    let lo = Vec2::new(p.x as f32, p.y as f32) * px;
                    Aabb2::new(lo, lo + px).overlaps(&view)
                })
                .collect();
            want.sort_unstable();
            assert_eq!(got, want);
            assert_eq!(idx.stats().visible as usize, want.len());
        }
        assert_eq!(idx.stats().chunks as usize, layer.chunks().count());
    }
}
