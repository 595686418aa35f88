//! The tile-map workload shared by `terrane bench tiles` and `benches/tiles.rs`: a
//! generated map (default 4096×4096 tiles of 16 px, three layers), a camera panning
//! across it, and per frame the visible-chunk selection, the full draw-list
//! preparation (selection + instance building), as a baseline the same list built
//! without the index, and the GPU-resident path's plan (chunks kept between frames).

use super::stats::Summary;
use crate::math::Aabb2;
use crate::rng::SplitMix64;
use crate::tiles::{
    CachePlan, ChunkCache, ChunkIndex, ChunkPos, Layer, SceneError, Tile, TileMap, TilePos,
    TileQuad, TileScene, Tileset,
};
use glam::Vec2;
use serde::Serialize;
use std::time::Instant;

/// What to run.
#[derive(Clone, Copy, Debug)]
pub struct TilesBenchConfig {
    /// Map side, tiles (default 4096).
    pub size: u32,
    /// Frames per zoom (default 240).
    pub frames: u32,
    /// Screen size, pixels (default 1920×1080).
    pub screen: (u32, u32),
    /// Zooms measured (screen pixels per map pixel).
    pub zooms: [f32; 2],
    /// Seed of the map.
    pub seed: u64,
    /// Also time the no-index baseline (default on).
    pub baseline: bool,
    /// Scrolling speed of the GPU-resident path's second run, screen pixels per frame
    /// (default 8: 480 px/s at 60 Hz).
    pub scroll_px: f32,
}

impl Default for TilesBenchConfig {
    fn default() -> Self {
        Self {
            size: 4096,
            frames: 240,
            screen: (1920, 1080),
            zooms: [1.0, 0.25],
            seed: 1,
            baseline: true,
            scroll_px: 8.0,
        }
    }
}

/// One zoom's per-frame figures (medians and tails over the frames).
#[derive(Clone, Debug, Serialize)]
pub struct TilesZoomRun {
    /// Screen pixels per map pixel.
    pub zoom: f32,
    /// Map pixels the view covers.
    pub view_px: (f32, f32),
    /// Visible-chunk selection (quadtree query over all three layers), microseconds.
    pub select_us: Summary,
    /// The whole draw list: selection plus instance building, microseconds.
    pub prepare_us: Summary,
    /// The same list built without the chunk index (the view's chunk range walked with
    /// one lookup per chunk position, then the same per-chunk code:
    /// [`crate::tiles::TileScene::prepare_unindexed`]), microseconds; zeros when not run.
    pub brute_us: Summary,
    /// Chunks drawn per frame (median).
    pub chunks_drawn: f64,
    /// Tile quads per frame (median).
    pub tiles_drawn: f64,
    /// Bytes of instances per frame (median), 40 per quad.
    pub instance_bytes: f64,
    /// The GPU-resident path ([`TileScene::prepare_cached`], as
    /// `render::TileRenderer::prepare_scene` runs it): CPU time per frame of the frame's
    /// plan (chunk selection, building the chunks that became visible, the per-frame
    /// list), microseconds. A fresh pool per zoom: the first frame builds every visible
    /// chunk (it is in `max`); the median is the panning camera's steady state. The
    /// renderer's own writes of the plan are not in it (`upload_bytes` says their size).
    pub frame_cpu_us: Summary,
    /// Chunks built and uploaded per frame, median (the pan brings new ones in).
    pub uploaded_chunks: f64,
    /// Bytes the cached path writes to the GPU per frame, median (new chunks and the
    /// per-frame list, 40 per quad).
    pub upload_bytes: f64,
    /// Draws of the cached plan per frame, median (one slot range per tile layer here).
    pub cached_draws: f64,
    /// The GPU-resident path at a game's scrolling speed: the camera moving
    /// [`TilesBenchConfig::scroll_px`] screen pixels per frame (diagonally, from the
    /// map's centre) instead of the pan above (which crosses the whole map in `frames`
    /// frames); CPU time per frame of the plan, microseconds (a fresh pool: the first
    /// frame, in `max`, builds every visible chunk).
    pub scroll_frame_cpu_us: Summary,
    /// Chunks uploaded per frame while scrolling, mean.
    pub scroll_uploaded_chunks: f64,
}

/// The report `terrane bench tiles --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct TilesBenchReport {
    /// Map side, tiles.
    pub size: u32,
    /// Tile layers.
    pub layers: u32,
    /// Non-empty tiles over all layers.
    pub tiles: u64,
    /// Non-empty chunks over all layers.
    pub chunks: u32,
    /// Chunk side, tiles.
    pub chunk_size: u32,
    /// Memory of the tile layers, MiB.
    pub map_mib: f64,
    /// Generating the map, milliseconds.
    pub generate_ms: f64,
    /// Building the scene (chunk indices), milliseconds.
    pub index_ms: f64,
    /// Frames per zoom.
    pub frames: u32,
    /// Screen size, pixels.
    pub screen: (u32, u32),
    /// Scrolling speed of the `scroll_*` figures, screen pixels per frame.
    pub scroll_px: f32,
    /// Per zoom.
    pub runs: Vec<TilesZoomRun>,
}

/// The benchmark map: `size²` tiles of 16×16 px in three layers: ground everywhere,
/// decoration in blobs over about a quarter of the map, and sparse top tiles (about
/// 2%); gids 1..=64 of one 8×8 tileset. Seeded.
pub fn tiles_bench_map(size: u32, seed: u64) -> (TileMap, Vec<Tileset>) {
    let set = Tileset::new("bench", 1, (16, 16), 0, 0, (128, 128)).expect("valid tileset");
    let mut map = TileMap::new(16, 16, 32).expect("valid map");
    let mut rng = SplitMix64::new(seed);
    let n = size as i32;
    let g = map.add_tile_layer("ground");
    let d = map.add_tile_layer("decor");
    let t = map.add_tile_layer("top");
    {
        let l = map.tile_layer_mut(g).expect("tile layer");
        for y in 0..n {
            for x in 0..n {
                l.set(TilePos { x, y }, Tile::new(1 + ((x ^ y) & 7) as u32));
            }
        }
    }
    {
        let l = map.tile_layer_mut(d).expect("tile layer");
        // Blobs: random discs until about a quarter of the area is covered.
        let mut covered = 0u64;
        let target = size as u64 * size as u64 / 4;
        while covered < target {
            let cx = rng.range_u32(0, size) as i32;
            let cy = rng.range_u32(0, size) as i32;
            let r = rng.range_u32(4, 40) as i32;
            for y in (cy - r).max(0)..(cy + r).min(n) {
                for x in (cx - r).max(0)..(cx + r).min(n) {
                    if (x - cx) * (x - cx) + (y - cy) * (y - cy) <= r * r {
                        l.set(TilePos { x, y }, Tile::new(9 + rng.range_u32(0, 16)));
                        covered += 1;
                    }
                }
            }
        }
    }
    {
        let l = map.tile_layer_mut(t).expect("tile layer");
        let count = size as u64 * size as u64 / 50;
        for _ in 0..count {
            let p = TilePos {
                x: rng.range_u32(0, size) as i32,
                y: rng.range_u32(0, size) as i32,
            };
            l.set(
                p,
                Tile {
                    gid: 33 + rng.range_u32(0, 32),
                    flip_h: rng.next_f64() < 0.5,
                    ..Tile::default()
                },
            );
        }
    }
    (map, vec![set])
}

/// The camera's top-left at frame `i` of `frames`: a diagonal pan across the map with a
/// sideways wave, staying inside it.
fn camera_at(i: u32, frames: u32, world: f32, view: Vec2) -> Vec2 {
    let s = i as f32 / frames.max(1) as f32;
    let room = (Vec2::splat(world) - view).max(Vec2::ZERO);
    Vec2::new(
        room.x * (0.5 + 0.45 * (s * std::f32::consts::TAU).sin()),
        room.y * s,
    )
}

/// Run the benchmark.
pub fn run_tiles_bench(cfg: &TilesBenchConfig) -> Result<TilesBenchReport, SceneError> {
    if cfg.size == 0 || cfg.size > 1 << 15 || cfg.frames == 0 {
        return Err(SceneError::Params(
            "map size must be 1..=32768 tiles and frames ≥ 1".into(),
        ));
    }
    if !(cfg.scroll_px.is_finite() && cfg.scroll_px >= 0.0) {
        return Err(SceneError::Params(
            "--scroll-px must be a finite number of pixels ≥ 0".into(),
        ));
    }
    let t0 = Instant::now();
    let (map, sets) = tiles_bench_map(cfg.size, cfg.seed);
    let generate_ms = t0.elapsed().as_secs_f64() * 1e3;
    let mut tiles = 0u64;
    let mut map_bytes = 0usize;
    for l in &map.layers {
        if let Layer::Tiles(l) = l {
            tiles += l.chunks().map(|(_, c)| c.filled() as u64).sum::<u64>();
            map_bytes += l.memory_bytes();
        }
    }
    let t1 = Instant::now();
    let mut scene = TileScene::new(map.clone(), &sets)?;
    let index_ms = t1.elapsed().as_secs_f64() * 1e3;
    // Stand-alone indices for timing the selection alone.
    let mut indices: Vec<(usize, ChunkIndex)> = Vec::new();
    for (i, l) in map.layers.iter().enumerate() {
        if let Layer::Tiles(l) = l {
            indices.push((i, ChunkIndex::new(l, 16, 16)?));
        }
    }
    let chunks = indices.iter().map(|(_, x)| x.stats().chunks).sum();
    let world = cfg.size as f32 * 16.0;
    let mut runs = Vec::new();
    let (mut quads, mut brute) = (Vec::<TileQuad>::new(), Vec::<TileQuad>::new());
    let mut vis: Vec<ChunkPos> = Vec::new();
    for &zoom in &cfg.zooms {
        let view_px = Vec2::new(cfg.screen.0 as f32, cfg.screen.1 as f32) / zoom;
        let (mut sel, mut prep, mut bru) = (Vec::new(), Vec::new(), Vec::new());
        let (mut cd, mut td) = (Vec::new(), Vec::new());
        let (mut cached, mut up, mut upb, mut draws) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut cache = ChunkCache::default();
        let mut plan = CachePlan::default();
        for i in 0..cfg.frames {
            let lo = camera_at(i, cfg.frames, world, view_px);
            let view = Aabb2::new(lo, lo + view_px);
            let s0 = Instant::now();
            let mut n = 0usize;
            for (li, idx) in &mut indices {
                let Layer::Tiles(l) = &map.layers[*li] else {
                    continue;
                };
                idx.visible_into(view, l, &mut vis)?;
                n += vis.len();
            }
            sel.push(s0.elapsed().as_secs_f64() * 1e6);
            std::hint::black_box(n);
            let p0 = Instant::now();
            let stats = scene.prepare(view, i as u64 * 16, &mut quads)?;
            prep.push(p0.elapsed().as_secs_f64() * 1e6);
            cd.push(stats.visible_chunks as f64);
            td.push(stats.tiles as f64);
            let c0 = Instant::now();
            scene.prepare_cached(&mut cache, view, i as u64 * 16, &mut plan)?;
            cached.push(c0.elapsed().as_secs_f64() * 1e6);
            up.push(plan.cache.uploaded_chunks as f64);
            upb.push(
                (plan.upload_quads.len() + plan.dynamic.len()) as f64
                    * std::mem::size_of::<TileQuad>() as f64,
            );
            draws.push(plan.draws.len() as f64);
            if cfg.baseline {
                let b0 = Instant::now();
                scene.prepare_unindexed(view, i as u64 * 16, &mut brute)?;
                bru.push(b0.elapsed().as_secs_f64() * 1e6);
                std::hint::black_box(brute.len());
            }
        }
        // Scrolling at a game's speed: the pool keeps most chunks between frames.
        let (mut scroll, mut scroll_up) = (Vec::new(), 0u64);
        let mut cache = ChunkCache::default();
        let start = (Vec2::splat(world) - view_px) * 0.5;
        for i in 0..cfg.frames {
            let lo = start + Vec2::splat(i as f32 * cfg.scroll_px / zoom);
            let view = Aabb2::new(lo, lo + view_px);
            let c0 = Instant::now();
            scene.prepare_cached(&mut cache, view, i as u64 * 16, &mut plan)?;
            scroll.push(c0.elapsed().as_secs_f64() * 1e6);
            scroll_up += plan.cache.uploaded_chunks as u64;
        }
        let tiles_drawn = Summary::of(&td).median;
        runs.push(TilesZoomRun {
            zoom,
            view_px: (view_px.x, view_px.y),
            select_us: Summary::of(&sel),
            prepare_us: Summary::of(&prep),
            brute_us: Summary::of(&bru),
            chunks_drawn: Summary::of(&cd).median,
            tiles_drawn,
            instance_bytes: tiles_drawn * std::mem::size_of::<TileQuad>() as f64,
            frame_cpu_us: Summary::of(&cached),
            uploaded_chunks: Summary::of(&up).median,
            upload_bytes: Summary::of(&upb).median,
            cached_draws: Summary::of(&draws).median,
            scroll_frame_cpu_us: Summary::of(&scroll),
            scroll_uploaded_chunks: scroll_up as f64 / cfg.frames as f64,
        });
    }
    Ok(TilesBenchReport {
        size: cfg.size,
        layers: 3,
        tiles,
        chunks,
        chunk_size: map.chunk_size,
        map_mib: map_bytes as f64 / (1024.0 * 1024.0),
        generate_ms,
        index_ms,
        frames: cfg.frames,
        screen: cfg.screen,
        scroll_px: cfg.scroll_px,
        runs,
    })
}

impl std::fmt::Display for TilesBenchReport {
    /// The report as `terrane bench` prints it without `--json`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{}x{} tiles, {} layers, {} tiles in {} chunks ({:.0} MiB); generated in {:.0} ms, indexed in {:.1} ms",
            self.size, self.size, self.layers, self.tiles, self.chunks, self.map_mib, self.generate_ms, self.index_ms
        )?;
        for z in &self.runs {
            writeln!(
            f,
            "zoom {}: {:.0}x{:.0} px view, {:.0} chunks, {:.0} tiles/frame; select {:.1} µs, prepare {:.0} µs (p99 {:.0}), no-index baseline {:.0} µs; GPU-resident chunks: frame CPU {:.0} µs (p99 {:.0}, max {:.0}), {:.0} chunks and {:.0} KiB uploaded, {:.0} draws; scrolling at {} px/frame: frame CPU {:.0} µs (p99 {:.0}), {:.2} chunks uploaded per frame (medians of {} frames)",
                z.zoom, z.view_px.0, z.view_px.1, z.chunks_drawn, z.tiles_drawn, z.select_us.median, z.prepare_us.median, z.prepare_us.p99, z.brute_us.median,
                z.frame_cpu_us.median, z.frame_cpu_us.p99, z.frame_cpu_us.max, z.uploaded_chunks, z.upload_bytes / 1024.0, z.cached_draws,
                self.scroll_px, z.scroll_frame_cpu_us.median, z.scroll_frame_cpu_us.p99, z.scroll_uploaded_chunks, self.frames
            )?;
        }
        Ok(())
    }
}
