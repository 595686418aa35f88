//! `terrane bench …`: each benchmark's setup; the reports print themselves.

use crate::args::*;
use crate::terrain::{load, load_sized, settings};
use crate::Res;
use glam::UVec2;
#[cfg(feature = "gpu")]
use terrane::bench::flyover_path;
use terrane::bench::{
    run_edit_bench, run_import_bench, run_lod_bench, run_pick_bench, run_props_bench,
    run_sprites_bench, LodBenchConfig, PropsBenchConfig,
};
use terrane::picking::PickerParams;
use terrane::terrain::Terrain;

pub fn bench_lod(a: &LodArgs) -> Res<()> {
    if a.view.frames == 0 {
        return Err("--frames must be at least 1".into());
    }
    let t0 = std::time::Instant::now();
    let (hf, source) = load(&a.terrain)?;
    let t_load = t0.elapsed();
    let t0 = std::time::Instant::now();
    let terrain = Terrain::new(hf, a.terrain.leaf_size)?;
    let t_build = t0.elapsed();
    let cfg = LodBenchConfig {
        settings: settings(&a.view),
        frames: a.view.frames,
        viewport: UVec2::new(a.view.width, a.view.height),
        fov_y: a.view.fov.to_radians(),
        far: a.view.far,
        seed: a.terrain.seed,
        compare: a.compare,
        source,
        load_s: t_load.as_secs_f64(),
        build_s: t_build.as_secs_f64(),
    };
    let r = run_lod_bench(&terrain, &cfg)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{r}");
    }
    Ok(())
}

pub fn bench_edit(a: &EditArgs) -> Res<()> {
    if a.count == 0 {
        return Err("--count must be at least 1".into());
    }
    let (hf, _) = load(&a.terrain)?;
    let mut terrain = Terrain::new(hf, a.terrain.leaf_size)?;
    let r = run_edit_bench(&mut terrain, a.radius, a.count, a.terrain.seed)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{r}");
    }
    Ok(())
}

pub fn bench_sprites(a: &SpritesArgs) -> Res<()> {
    if a.frames == 0 {
        return Err("--frames must be at least 1".into());
    }
    if a.peers {
        return sprite_peers(a);
    }
    let r = run_sprites_bench(a.count, a.frames, a.seed, a.check)?;
    if r.backends_agree == Some(false) {
        return Err("the backends found different pair sets".into());
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{r}");
    }
    Ok(())
}

pub fn bench_props(a: &PropsArgs) -> Res<()> {
    let (hf, _) = load(&a.terrain)?;
    let cfg = PropsBenchConfig {
        count: a.count,
        moving: a.moving,
        frames: a.view.frames,
        viewport: UVec2::new(a.view.width, a.view.height),
        fov_y: a.view.fov.to_radians(),
        far: a.view.far,
        seed: a.terrain.seed,
        knn_queries: a.knn_queries,
        knn_check: a.knn_check,
    };
    if a.peers {
        return props_peers(a, &hf, &cfg);
    }
    let r = run_props_bench(&hf, &cfg)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{r}");
    }
    Ok(())
}

#[cfg(feature = "peers")]
fn props_peers(
    a: &PropsArgs,
    hf: &terrane::heightfield::Heightfield,
    cfg: &PropsBenchConfig,
) -> Res<()> {
    let r = terrane::bench::peers::run_props_peers(hf, cfg, a.rounds)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{r}");
    }
    Ok(())
}

#[cfg(not(feature = "peers"))]
fn props_peers(
    _: &PropsArgs,
    _: &terrane::heightfield::Heightfield,
    _: &PropsBenchConfig,
) -> Res<()> {
    Err(NO_PEERS.into())
}

pub fn bench_pick(a: &PickArgs) -> Res<()> {
    let (hf, _) = load_sized(&a.terrain, 1025)?;
    if a.peers {
        return pick_peers(a, &hf);
    }
    let mut params = PickerParams {
        chunk_cells: a.chunk_cells,
        ..PickerParams::default()
    };
    params.bvh.max_leaf = a.bvh_leaf;
    params.bvh.bins = a.bvh_bins;
    let r = run_pick_bench(&hf, params, a.rays, a.check, a.terrain.seed)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{r}");
    }
    Ok(())
}

#[cfg(feature = "peers")]
fn sprite_peers(a: &SpritesArgs) -> Res<()> {
    let r = terrane::bench::peers::run_sprite_peers(a.count, a.frames, a.rounds, a.seed)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{r}");
    }
    Ok(())
}

#[cfg(feature = "peers")]
fn pick_peers(a: &PickArgs, hf: &terrane::heightfield::Heightfield) -> Res<()> {
    use terrane::bench::peers::{run_pick_peers, ObvhsPreset};
    let preset = ObvhsPreset::parse(&a.obvhs_preset).ok_or_else(|| {
        format!(
            "--obvhs-preset {:?}: expected fastest, very-fast, fast, medium, slow or very-slow",
            a.obvhs_preset
        )
    })?;
    let r = run_pick_peers(hf, a.rays, a.rounds, preset, a.terrain.seed)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{r}");
    }
    Ok(())
}

#[cfg(not(feature = "peers"))]
const NO_PEERS: &str =
    "--peers needs the peer crates: build with `cargo run --release --features peers -- bench ...`";

#[cfg(not(feature = "peers"))]
fn sprite_peers(_: &SpritesArgs) -> Res<()> {
    Err(NO_PEERS.into())
}

#[cfg(not(feature = "peers"))]
fn pick_peers(_: &PickArgs, _: &terrane::heightfield::Heightfield) -> Res<()> {
    Err(NO_PEERS.into())
}

#[cfg(feature = "gpu")]
pub fn bench_render(a: &RenderBenchArgs) -> Res<()> {
    let (hf, _) = load(&a.terrain)?;
    let procedural = a.terrain.heightmap.is_none().then(|| hf.height_range());
    let look = a.look.settings(procedural)?;
    let terrain = Terrain::new(hf, a.terrain.leaf_size)?;
    let v = &a.view;
    if v.frames == 0 {
        return Err("--frames must be at least 1".into());
    }
    let path = flyover_path(
        &*crate::terrain::hf_of(&terrain)?,
        v.frames,
        UVec2::new(v.width, v.height),
        v.fov.to_radians(),
        v.far,
        a.terrain.seed,
    );
    let r = terrane::render::run_render_bench(
        &terrain,
        &path,
        &settings(v),
        &terrane::render::RenderSettings {
            look,
            ..Default::default()
        },
        v.width,
        v.height,
    )?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{r}");
    }
    Ok(())
}

pub fn bench_import(a: &ImportBenchArgs) -> Res<()> {
    let r = run_import_bench(a.points, a.grid, a.seed, a.threads)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{r}");
    }
    Ok(())
}

pub fn bench_tiles(a: &TilesBenchArgs) -> Res<()> {
    let cfg = terrane::bench::TilesBenchConfig {
        size: a.size,
        frames: a.frames,
        screen: (a.width.max(1), a.height.max(1)),
        seed: a.seed,
        baseline: !a.no_baseline,
        scroll_px: a.scroll_px,
        ..Default::default()
    };
    let r = terrane::bench::run_tiles_bench(&cfg)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{r}");
    }
    Ok(())
}

pub fn bench_stream(a: &StreamBenchArgs) -> Res<()> {
    if a.view.frames == 0 {
        return Err("--frames must be at least 1".into());
    }
    if !(a.fps.is_finite() && a.fps > 0.0 && a.speed.is_finite() && a.speed >= 0.0) {
        return Err("--fps must be > 0 and --speed >= 0 (finite)".into());
    }
    if !a.altitude.is_finite() {
        return Err("--altitude must be finite".into());
    }
    let opts = terrane::terrain::StreamOptions {
        leaf_size: a.leaf_size,
        loads_per_frame: a.loads_per_frame.max(1),
        cache: terrane::stream::PageCacheOptions {
            budget_bytes: a.budget_mib.saturating_mul(1 << 20),
            loader_threads: a.loaders.max(1),
            ..Default::default()
        },
        ..Default::default()
    };
    let cfg = terrane::bench::StreamBenchConfig {
        frames: a.view.frames as u32,
        fps: a.fps,
        speed_m_s: a.speed,
        altitude_m: a.altitude,
        seed: a.seed,
        settings: settings(&a.view),
        viewport: UVec2::new(a.view.width, a.view.height),
        fov_y: a.view.fov.to_radians(),
        far: a.view.far,
        ..Default::default()
    };
    let r = terrane::bench::run_stream_bench(&a.heightmap, &Default::default(), &opts, &cfg)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    let mib = |b: u64| b as f64 / (1u64 << 20) as f64;
    println!(
        "{}: {}x{} samples, {:.0} MiB on disk, budget {} MiB",
        a.heightmap.display(),
        r.size,
        r.depth,
        mib(r.file_bytes),
        a.budget_mib
    );
    println!(
        "  open: tree {:.0} ms ({}), first complete frame {:.0} ms after {} frames",
        r.open_tree_ms,
        if r.tree_from_sidecar {
            "sidecar"
        } else {
            "built"
        },
        r.open_ms,
        r.open_frames
    );
    println!(
        "  flight: {} frames at {} fps, {:.0} m at {} m/s, {} m above ground",
        r.frames, a.fps, r.distance_m, a.speed, a.altitude
    );
    println!(
        "  select {:.1} µs median ({:.1} p99); streaming step {:.1} µs median ({:.1} p99); in-memory select {:.1} µs",
        r.select_us.median, r.select_us.p99, r.frame_us.median, r.frame_us.p99, r.in_memory_select_us.median
    );
    println!(
        "  pages: {} loaded, {} evicted, {} resident, {} rejected, {} failed; loads/frame {} median, {} max; {:.1} MiB/s",
        r.pages.loaded, r.pages.evicted, r.pages.resident, r.pages.rejected, r.pages.failed,
        r.loads_per_frame.median, r.loads_per_frame.max, r.io_mib_per_s
    );
    println!(
        "  drawn: {} nodes median ({} max), reading {} pages median ({} max: the GPU atlas needs as many slots)",
        r.drawn.median, r.drawn.max, r.frame_pages.median, r.frame_pages.max
    );
    println!(
        "  fallback: {} of {} frames, at most {} levels; holes {}",
        r.frames_with_fallback, r.frames, r.max_fallback_levels, r.holes
    );
    println!(
        "  picks: {} rays, {} hits, {} disagree with the f64 reference; {:.2} ms median ({:.2} max) loading their chunk, {:.3} ms median ({:.3} max) resident",
        r.pick_rays,
        r.pick_hits,
        r.misses_vs_reference,
        r.pick_ms_non_resident.median,
        r.pick_ms_non_resident.max,
        r.pick_ms_resident.median,
        r.pick_ms_resident.max
    );
    if let Some(b) = r.rss_peak_bytes {
        println!("  peak RSS {:.0} MiB", mib(b));
    }
    for w in &r.warnings {
        println!("  warning: {w}");
    }
    Ok(())
}
