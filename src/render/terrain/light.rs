//! The terrain renderer's light pages (sun shadows and ambient occlusion): computed
//! for an in-memory terrain from its heightfield, relit for a new sun, and, for a
//! streamed terrain, lit again once the neighbours a page's window lacked arrive. The
//! sweep itself is the core's `look::LightPlan`; this is where its pages meet the GPU
//! atlas.

use super::{PageFrame, TerrainRenderer};
use crate::heightfield::Heightfield;
use crate::look::{LightParams, LightPlan, LightTexel};
use crate::render::RenderError;
use crate::stream::{HeightSource, MemorySource, SourceInfo, TileKey};
use crate::terrain::Terrain;
use std::sync::Arc;
use std::time::Instant;

impl TerrainRenderer {
    /// Compute the light of `keys` from `hf` (in parallel) and upload it.
    pub(super) fn light_in_memory(
        &mut self,
        queue: &wgpu::Queue,
        hf: &Heightfield,
        keys: &[TileKey],
    ) -> Result<(), RenderError> {
        use rayon::prelude::*;
        let t0 = Instant::now();
        let src = MemorySource::new(hf, self.pages.tile.0)
            .map_err(|e| RenderError::Setup(e.to_string()))?;
        let n = src.info().tile_samples();
        let plan = &self.light;
        let lit: Vec<(TileKey, Vec<LightTexel>)> = keys
            .par_iter()
            .filter_map(|&k| {
                let mut read = |k2: TileKey| {
                    let mut v = vec![0.0f32; n];
                    src.read_tile(k2, &mut v).ok()?;
                    Some(Arc::<[f32]>::from(v))
                };
                let mut out = Vec::new();
                plan.compute(k, &mut read, &mut out)?;
                Some((k, out))
            })
            .collect();
        for (k, out) in &lit {
            if let Some(slot) = self.pages.atlas.slot(*k) {
                self.pages.write_light(queue, slot, out);
            }
        }
        self.light_frame.0 += lit.len() as u32;
        self.light_frame.1 += t0.elapsed().as_secs_f64() * 1e6;
        Ok(())
    }

    /// Compute the sun shadows and ambient occlusion again for `sun` and `params`
    /// (after the sun moved, or the terrain's relief changed much): every page of an
    /// in-memory terrain now; a streamed terrain's pages as they are next drawn
    /// (`prepare_streamed` does this itself when `look.sun` changes).
    pub fn relight(
        &mut self,
        queue: &wgpu::Queue,
        terrain: &Terrain,
        sun: crate::look::Sun,
        params: LightParams,
    ) -> Result<(), RenderError> {
        let relief = match terrain.heightfield() {
            Some(hf) => hf.height_range(),
            None => {
                let [lo, hi] = terrain.tree().min_max(terrain.tree().root());
                (lo, hi)
            }
        };
        let info = self.light_info();
        self.light = LightPlan::new(&info, relief, sun, params);
        if self.streamed {
            self.light_partial.clear();
            // Every page is lit again as it is next uploaded.
            for k in info.all_keys() {
                self.pages.atlas.remove(k);
            }
            return Ok(());
        }
        let hf = terrain.heightfield().ok_or_else(|| {
            RenderError::Setup("relight: an in-memory renderer needs an in-memory terrain".into())
        })?;
        if [hf.width(), hf.depth()] != self.dims {
            return Err(RenderError::Setup(format!(
                "relight: the terrain is {}x{}, the renderer was made for {}x{}",
                hf.width(),
                hf.depth(),
                self.dims[0],
                self.dims[1]
            )));
        }
        let keys: Vec<TileKey> = info.all_keys().collect();
        self.light_in_memory(queue, &hf, &keys)
    }

    /// The page layout the light plan reads.
    pub(super) fn light_info(&self) -> SourceInfo {
        let mut info = SourceInfo::new(
            self.dims[0],
            self.dims[1],
            self.pages.tile.0,
            self.spacing,
            self.origin,
        )
        .expect("the renderer's own layout is valid");
        info.tile_height = self.pages.tile.1;
        info
    }
    /// Light again (up to 32 a frame) the pages lit with missing neighbours whose
    /// neighbours have arrived; forget those that left the atlas.
    pub(super) fn relight_partial(
        &mut self,
        queue: &wgpu::Queue,
        t: &mut Terrain,
        light: &mut Vec<LightTexel>,
        pf: &mut PageFrame,
    ) {
        if self.light_partial.is_empty() {
            return;
        }
        let atlas = &self.pages.atlas;
        self.light_partial.retain(|k, _| atlas.slot(*k).is_some());
        let mut ready: Vec<TileKey> = self
            .light_partial
            .iter()
            .filter(|(_, miss)| miss.iter().all(|&m| t.cache().is_resident(m)))
            .map(|(&k, _)| k)
            .collect();
        ready.sort_unstable();
        ready.truncate(32);
        for key in ready {
            let tl = Instant::now();
            let Some(slot) = self.pages.atlas.slot(key) else {
                continue;
            };
            let cache = t.cache_mut();
            let mut read = |k: TileKey| cache.get(k);
            match self.light.compute(key, &mut read, light) {
                Some(missing) => {
                    pf.bytes += self.pages.write_light(queue, slot, light);
                    self.light_frame.0 += 1;
                    if missing.is_empty() {
                        self.light_partial.remove(&key);
                    } else {
                        self.light_partial.insert(key, missing);
                    }
                }
                None => {
                    self.light_partial.remove(&key);
                }
            }
            self.light_frame.1 += tl.elapsed().as_secs_f64() * 1e6;
        }
    }
}
