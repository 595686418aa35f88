//! `terrane bench stream`: a deterministic low, fast flight over a streamed terrain,
//! paced in real time, measuring what a game would feel: time to the first complete
//! frame, per-frame selection and streaming cost, page traffic, fallback (nodes drawn
//! coarser than selected because their pages had not arrived) and peak memory.

use super::stats::Summary;
use crate::heightfield::Heightfield;
use crate::picking::{reference_hit, PickerParams, TerrainPicker, WorldRay, DEFAULT_CHUNK_BUDGET};
use crate::stream::{gather_rect, StreamError, TiffSourceOptions, TileKey};
use crate::terrain::{LodSelection, LodSettings, NodeId, StreamOptions, Terrain, TerrainError};
use crate::Camera;
use glam::{DVec3, Vec3};
use std::path::Path;
use std::time::{Duration, Instant};

/// Parameters of [`run_stream_bench`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StreamBenchConfig {
    /// Frames of flight (default 600: 10 s at 60 Hz).
    pub frames: u32,
    /// Frame rate the flight is paced at (default 60); frames never wait for I/O.
    pub fps: f64,
    /// Flight speed, metres per second (default 300).
    pub speed_m_s: f64,
    /// Height above the highest ground under the camera, metres (default 100).
    pub altitude_m: f64,
    /// Seed of the flight's start and heading.
    pub seed: u64,
    /// LOD settings.
    pub settings: LodSettings,
    /// Most frames spent waiting at the start for the first complete frame.
    pub max_open_frames: u32,
    /// Rays of the pick batch, cast from cameras along the flight (default 100).
    pub pick_rays: u32,
    /// Viewport, pixels (default 1920×1080).
    pub viewport: glam::UVec2,
    /// Vertical field of view, radians (default 60°).
    pub fov_y: f32,
    /// Far plane, metres (default 20 km).
    pub far: f32,
}

impl Default for StreamBenchConfig {
    fn default() -> Self {
        Self {
            frames: 600,
            fps: 60.0,
            speed_m_s: 300.0,
            altitude_m: 100.0,
            seed: 1,
            settings: LodSettings::default(),
            max_open_frames: 600,
            pick_rays: 100,
            viewport: glam::UVec2::new(1920, 1080),
            fov_y: 60f32.to_radians(),
            far: 20_000.0,
        }
    }
}

/// Median and maximum of a per-frame count.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct CountSummary {
    /// Median over frames.
    pub median: f64,
    /// Largest.
    pub max: f64,
}

/// Page traffic over the whole run.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct PageTraffic {
    /// Pages resident at the end.
    pub resident: u64,
    /// Pages loaded (pinned ones included).
    pub loaded: u64,
    /// Pages evicted.
    pub evicted: u64,
    /// Loaded pages dropped for lack of room (budget below one frame's working set).
    pub rejected: u64,
    /// Tiles that failed to load.
    pub failed: u64,
}

/// What [`run_stream_bench`] measured.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct StreamBenchReport {
    /// Samples per side of the source (width).
    pub size: u32,
    /// Samples along Z.
    pub depth: u32,
    /// Source file size, bytes.
    pub file_bytes: u64,
    /// Page cache budget, bytes.
    pub budget_bytes: u64,
    /// Peak resident set of the process (VmHWM), bytes; `None` off Linux.
    pub rss_peak_bytes: Option<u64>,
    /// Opening the terrain (source, quadtree, pinned levels), milliseconds.
    pub open_tree_ms: f64,
    /// Whether the quadtree came from its sidecar.
    pub tree_from_sidecar: bool,
    /// From the start of opening to the first frame with nothing missing, milliseconds.
    pub open_ms: f64,
    /// Frames it took to get there.
    pub open_frames: u32,
    /// LOD selection per frame, microseconds.
    pub select_us: Summary,
    /// The whole streaming step per frame (selection, residency, requests, fallback),
    /// microseconds.
    pub frame_us: Summary,
    /// The same selection on the same tree without streaming (what the in-memory
    /// terrain pays for this flight), measured in the same frames (alternately before
    /// and after the streaming step), microseconds.
    pub in_memory_select_us: Summary,
    /// Page traffic.
    pub pages: PageTraffic,
    /// Pages taken in per frame.
    pub loads_per_frame: CountSummary,
    /// Decoded bytes read into pages during the flight over its wall time, MiB/s.
    pub io_mib_per_s: f64,
    /// Frames of flight.
    pub frames: u32,
    /// Frames where some node was drawn coarser than selected.
    pub frames_with_fallback: u32,
    /// Largest fallback in levels over the flight.
    pub max_fallback_levels: u32,
    /// Selected nodes with nothing resident to draw them from, over the flight.
    pub holes: u64,
    /// Nodes drawn per frame.
    pub drawn: CountSummary,
    /// Pages the drawn nodes read per frame: the GPU page atlas a renderer needs
    /// (`TerrainRenderer::new_streamed`'s slots).
    pub frame_pages: CountSummary,
    /// Flight distance, metres.
    pub distance_m: f64,
    /// Picks on chunks not yet built (each loads its chunk from the source),
    /// milliseconds per pick.
    pub pick_ms_non_resident: Summary,
    /// The same picks again, their chunks resident, milliseconds per pick.
    pub pick_ms_resident: Summary,
    /// Rays in the pick batch.
    pub pick_rays: u32,
    /// Of those, rays that hit.
    pub pick_hits: u32,
    /// Rays whose pick disagrees with the f64 reference (a DDA over the full-resolution
    /// samples under the ray, read from the source): hit vs miss either way, or `t`
    /// off by more than 10⁻⁴ relative.
    pub misses_vs_reference: u32,
    /// Remarks (source warnings, sidecar rebuilds).
    pub warnings: Vec<String>,
}

/// Peak resident set size of this process, bytes (Linux `VmHWM`).
pub fn rss_peak_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// The flight's camera at time `t` seconds: a straight line from a seeded start along a
/// seeded heading, reflected at the terrain's edges, `altitude_m` above the highest
/// ground of the leaf under it, looking ahead and 12° down. Also the default camera of
/// `terrane render` and `terrane view` on a streamed file.
pub fn flight_camera(t: &Terrain, cfg: &StreamBenchConfig, time: f64) -> Camera {
    let tree = t.tree();
    let s = tree.spacing() as f64;
    let (cx, cz) = tree.cells();
    let (w, d) = (cx as f64 * s, cz as f64 * s);
    let mut rng = crate::rng::SplitMix64::new(cfg.seed);
    let start = DVec3::new(
        rng.range_f64(0.2, 0.8) * w,
        0.0,
        rng.range_f64(0.2, 0.8) * d,
    );
    let heading = rng.range_f64(0.0, std::f64::consts::TAU);
    let dir = DVec3::new(heading.cos(), 0.0, heading.sin());
    let fold = |v: f64, len: f64| {
        let m = v.rem_euclid(2.0 * len);
        if m > len {
            2.0 * len - m
        } else {
            m
        }
    };
    let dist = cfg.speed_m_s * time;
    let p = start + dir * dist;
    let (x, z) = (fold(p.x, w), fold(p.z, d));
    // Direction after reflections: the sign flips with each fold.
    let sx = if (p.x.div_euclid(w) as i64) % 2 == 0 {
        1.0
    } else {
        -1.0
    };
    let sz = if (p.z.div_euclid(d) as i64) % 2 == 0 {
        1.0
    } else {
        -1.0
    };
    let fwd = DVec3::new(dir.x * sx, 0.0, dir.z * sz);
    let leaf = tree.node_cells(0) as f64 * s;
    let n = NodeId {
        level: 0,
        x: ((x / leaf) as u32).min(tree.level_dims(0).0 - 1),
        z: ((z / leaf) as u32).min(tree.level_dims(0).1 - 1),
    };
    let ground = tree.min_max(n)[1] as f64;
    let pos = t.origin() + DVec3::new(x, ground + cfg.altitude_m, z);
    let look = fwd * 12f64.to_radians().cos() - DVec3::Y * 12f64.to_radians().sin();
    Camera {
        viewport: cfg.viewport,
        fov_y: cfg.fov_y,
        far: cfg.far,
        ..Camera::look_at(pos, pos + look * 100.0, Vec3::Y)
    }
}

/// Open `path` as a streamed terrain and fly over it. See the module docs.
pub fn run_stream_bench(
    path: &Path,
    tiff: &TiffSourceOptions,
    opts: &StreamOptions,
    cfg: &StreamBenchConfig,
) -> Result<StreamBenchReport, TerrainError> {
    let start = Instant::now();
    let (mut t, open) = Terrain::open(path, tiff, opts)?;
    let info = t.cache().source().info().clone();
    let mut rep = StreamBenchReport {
        size: info.width,
        depth: info.depth,
        file_bytes: std::fs::metadata(path).map_or(0, |m| m.len()),
        budget_bytes: opts.cache.budget_bytes,
        open_tree_ms: open.ms,
        tree_from_sidecar: open.tree.from_sidecar,
        frames: cfg.frames,
        ..Default::default()
    };
    rep.warnings.extend(open.warnings);
    rep.warnings.extend(open.tree.warnings);
    let frame_time = Duration::from_secs_f64(1.0 / cfg.fps);
    let mut out = LodSelection::default();

    // The first complete frame at the start of the flight, frames paced as in flight.
    let cam0 = flight_camera(&t, cfg, 0.0);
    let mut next = Instant::now();
    loop {
        let st = t.frame(&cam0, &cfg.settings, &mut out)?;
        rep.open_frames += 1;
        if st.fallback_nodes == 0 || rep.open_frames >= cfg.max_open_frames {
            break;
        }
        next += frame_time;
        if let Some(w) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
    }
    rep.open_ms = start.elapsed().as_secs_f64() * 1e3;

    let mut select = Vec::new();
    let mut frame = Vec::new();
    let mut loads = Vec::new();
    let mut drawn = Vec::new();
    let mut pages = Vec::new();
    let mut page_list = Vec::new();
    let bytes0 = t.cache().stats().loaded_bytes;
    let flight = Instant::now();
    let mut next = Instant::now();
    let mut mem = Vec::with_capacity(cfg.frames as usize);
    let mut sel = LodSelection::default();
    for f in 0..cfg.frames {
        let cam = flight_camera(&t, cfg, f as f64 / cfg.fps);
        // The in-memory path (the same selection on the same tree, without streaming)
        // in the same frame, before the streaming step on even frames and after it on
        // odd ones, so neither gets the other's warm caches every time.
        let mut in_memory = |t: &Terrain| -> Result<(), TerrainError> {
            let s = Instant::now();
            t.tree()
                .select_into(t.origin(), &cam, &cfg.settings, &mut sel)?;
            mem.push(s.elapsed().as_secs_f64() * 1e6);
            Ok(())
        };
        if f % 2 == 0 {
            in_memory(&t)?;
        }
        let st = t.frame(&cam, &cfg.settings, &mut out)?;
        if f % 2 == 1 {
            in_memory(&t)?;
        }
        select.push(st.select_us);
        frame.push(st.frame_us);
        loads.push(st.loads as f64);
        drawn.push(st.drawn as f64);
        t.frame_pages(&out, &mut page_list);
        pages.push(page_list.len() as f64);
        rep.frames_with_fallback += (st.fallback_nodes > 0) as u32;
        rep.max_fallback_levels = rep.max_fallback_levels.max(st.max_fallback_levels);
        rep.holes += st.holes as u64;
        next += frame_time;
        if let Some(w) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
    }
    let secs = flight.elapsed().as_secs_f64();
    let ps = t.cache().stats();
    rep.io_mib_per_s = (ps.loaded_bytes - bytes0) as f64 / (1 << 20) as f64 / secs.max(1e-9);
    rep.pages = PageTraffic {
        resident: ps.resident,
        loaded: ps.loaded,
        evicted: ps.evicted,
        rejected: ps.rejected,
        failed: ps.failed,
    };
    rep.select_us = Summary::of(&select);
    rep.frame_us = Summary::of(&frame);
    let cs = |v: &[f64]| {
        let s = Summary::of(v);
        CountSummary {
            median: s.median,
            max: s.max,
        }
    };
    rep.loads_per_frame = cs(&loads);
    rep.drawn = cs(&drawn);
    rep.frame_pages = cs(&pages);
    rep.distance_m = cfg.speed_m_s * cfg.frames as f64 / cfg.fps;
    rep.in_memory_select_us = Summary::of(&mem);
    picks(&t, cfg, &mut rep)?;
    rep.warnings.extend(t.cache_mut().take_errors());
    rep.rss_peak_bytes = rss_peak_bytes();
    Ok(rep)
}

/// Level-0 samples `[x0, x1] × [z0, z1]` of the terrain's source as a heightfield.
fn window(
    t: &Terrain,
    (x0, z0, x1, z1): (u32, u32, u32, u32),
) -> Result<Heightfield, TerrainError> {
    let src = t.cache().source();
    let info = src.info();
    let h = gather_rect(info, (x0, z0, x1, z1), |tx, tz| {
        let mut buf = vec![0f32; info.tile_samples()];
        src.read_tile(TileKey { level: 0, tx, tz }, &mut buf)?;
        Ok(buf)
    })?;
    let (w, d) = (x1 - x0 + 1, z1 - z0 + 1);
    let s = info.spacing as f64;
    let origin = t.origin() + DVec3::new(x0 as f64 * s, 0.0, z0 as f64 * s);
    Ok(Heightfield::new(w, d, info.spacing, origin, h).map_err(StreamError::from)?)
}

/// The pick batch: rays from cameras along the flight, 25° to 70° down, within 30° of
/// the heading, 1 km long; timed on cold chunks, then warm, then checked against the
/// f64 reference.
fn picks(
    t: &Terrain,
    cfg: &StreamBenchConfig,
    rep: &mut StreamBenchReport,
) -> Result<(), TerrainError> {
    if cfg.pick_rays == 0 {
        return Ok(());
    }
    let mut picker = TerrainPicker::paged(
        t.cache().source().clone(),
        t.tree(),
        PickerParams::default(),
        DEFAULT_CHUNK_BUDGET,
    )
    .map_err(|e| StreamError::InvalidParameter(e.to_string()))?;
    let mut rng = crate::rng::SplitMix64::new(cfg.seed ^ 0x5eed);
    let len = 1000.0f32;
    let rays: Vec<WorldRay> = (0..cfg.pick_rays)
        .map(|i| {
            let time = (i as f64 / cfg.pick_rays as f64) * cfg.frames as f64 / cfg.fps;
            let cam = flight_camera(t, cfg, time);
            let f = cam.forward();
            let yaw = f.z.atan2(f.x) + rng.range_f32(-0.5, 0.5);
            let pitch = rng.range_f32(25f32.to_radians(), 70f32.to_radians());
            let dir = Vec3::new(
                yaw.cos() * pitch.cos(),
                -pitch.sin(),
                yaw.sin() * pitch.cos(),
            );
            WorldRay {
                origin: cam.position,
                dir,
                t_max: len,
            }
        })
        .collect();
    let pick_err = |e: crate::picking::PickError| StreamError::InvalidParameter(e.to_string());
    let mut cold = Vec::new();
    let mut hits = Vec::new();
    for r in &rays {
        let before = picker.cache_stats().chunk_loads;
        let s = Instant::now();
        let h = picker.closest_hit(r).map_err(pick_err)?;
        let ms = s.elapsed().as_secs_f64() * 1e3;
        if picker.cache_stats().chunk_loads > before {
            cold.push(ms);
        }
        hits.push(h);
    }
    let mut warm = Vec::new();
    for (r, h) in rays.iter().zip(&hits) {
        let s = Instant::now();
        let again = picker.closest_hit(r).map_err(pick_err)?;
        warm.push(s.elapsed().as_secs_f64() * 1e3);
        debug_assert_eq!(&again, h);
    }
    rep.pick_ms_non_resident = Summary::of(&cold);
    rep.pick_ms_resident = Summary::of(&warm);
    rep.pick_rays = rays.len() as u32;
    rep.pick_hits = hits.iter().filter(|h| h.is_some()).count() as u32;
    // The f64 reference over the samples under each ray's whole path.
    let tree = t.tree();
    let s = tree.spacing() as f64;
    let (cx, cz) = tree.cells();
    for (r, h) in rays.iter().zip(&hits) {
        let o = r.origin - t.origin();
        let e = o + r.dir.as_dvec3() * len as f64;
        let cell = |v: f64, n: u32| ((v / s).floor().max(0.0) as u32).min(n);
        let (x0, x1) = (cell(o.x.min(e.x) - s, cx), cell(o.x.max(e.x) + 2.0 * s, cx));
        let (z0, z1) = (cell(o.z.min(e.z) - s, cz), cell(o.z.max(e.z) + 2.0 * s, cz));
        if x0 >= x1 || z0 >= z1 {
            // The ray stays outside the terrain: both must miss.
            rep.misses_vs_reference += h.is_some() as u32;
            continue;
        }
        let hf = window(t, (x0, z0, x1, z1))?;
        let refh = reference_hit(&hf, r.origin, r.dir.as_dvec3(), len as f64);
        let ok = match (h, refh) {
            (None, None) => true,
            (Some(a), Some(b)) => ((a.t as f64) - b).abs() <= 1e-4 * b.max(1.0),
            _ => false,
        };
        rep.misses_vs_reference += (!ok) as u32;
    }
    Ok(())
}
