//! A streamed terrain's frames: with a budget that holds everything it draws exactly
//! the in-memory selection; with a small budget, along random camera paths, the drawn
//! regions still tile everything selected with no hole and no overlap, every page a
//! drawn node uses is resident, and a tile that cannot be read is drawn from a coarser
//! level instead of failing the frame.

use std::sync::Arc;
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::rng::SplitMix64;
use terrane::stream::{
    HeightSource, MemorySource, PageCacheOptions, SourceInfo, StreamError, TileKey, TileRead,
};
use terrane::terrain::{LodMode, LodSelection, LodSettings, QuadTree, StreamOptions, Terrain};
use terrane::Camera;

fn camera(rng: &mut SplitMix64, size: f64) -> Camera {
    Camera::look_at(
        glam::DVec3::new(
            rng.range_f64(-0.1 * size, 1.1 * size),
            rng.range_f64(30.0, 700.0),
            rng.range_f64(-0.1 * size, 1.1 * size),
        ),
        glam::DVec3::new(rng.range_f64(0.0, size), 0.0, rng.range_f64(0.0, size)),
        glam::Vec3::Y,
    )
}

fn settings(i: usize) -> LodSettings {
    LodSettings {
        mode: if i.is_multiple_of(2) {
            LodMode::Ranges
        } else {
            LodMode::ScreenSpaceError
        },
        ..LodSettings::default()
    }
}

/// Frames until nothing is missing (each frame's requests read before the next).
fn settle(t: &mut Terrain, cam: &Camera, s: &LodSettings, out: &mut LodSelection) {
    for _ in 0..30 {
        let st = t.frame(cam, s, out).unwrap();
        if st.fallback_nodes == 0 {
            return;
        }
        t.cache_mut().wait_idle();
    }
    panic!("never settled");
}

#[test]
fn a_budget_that_holds_everything_draws_the_in_memory_selection() {
    let hf = Heightfield::generate(&GenerateParams::new(1025, 1025, 5)).unwrap();
    let terrain = Terrain::new(hf.clone(), 32).unwrap();
    let src = Arc::new(MemorySource::new(Arc::new(hf), 64).unwrap());
    let opts = StreamOptions {
        loads_per_frame: usize::MAX,
        ..Default::default()
    };
    let tree = QuadTree::build_from_source(&*src, 32, &opts.build)
        .unwrap()
        .0;
    let mut t = Terrain::from_source(src, tree, &opts).unwrap();
    let mut rng = SplitMix64::new(1);
    let mut out = LodSelection::default();
    for i in 0..16 {
        let cam = camera(&mut rng, 1024.0);
        let s = settings(i);
        settle(&mut t, &cam, &s, &mut out);
        let want = terrain.select(&cam, &s).unwrap();
        assert_eq!(out.nodes, want.nodes, "camera {i}");
        assert_eq!(out.stats.triangles, want.stats.triangles);
    }
}

/// Paint the drawn quadrants on a grid of half-leaf cells; returns the counts.
fn paint(tree: &QuadTree, sel: &LodSelection) -> (Vec<u8>, usize) {
    let hl = tree.leaf_size() / 2;
    let (cx, cz) = tree.cells();
    let (gx, gz) = (cx.div_ceil(hl) as usize, cz.div_ceil(hl) as usize);
    let mut g = vec![0u8; gx * gz];
    for sn in &sel.nodes {
        let (x0, z0, x1, z1) = tree.cell_rect(sn.id);
        let half = tree.node_cells(sn.id.level as u32) / 2;
        for q in 0..4u32 {
            if sn.quadrants & (1 << q) == 0 {
                continue;
            }
            let qx0 = x0 + (q & 1) * half;
            let qz0 = z0 + (q >> 1) * half;
            let (qx1, qz1) = ((qx0 + half).min(x1), (qz0 + half).min(z1));
            for z in qz0 / hl..qz1.div_ceil(hl) {
                for x in qx0 / hl..qx1.div_ceil(hl) {
                    g[z as usize * gx + x as usize] += 1;
                }
            }
        }
    }
    (g, gx)
}

#[test]
fn a_small_budget_never_leaves_holes_or_overlaps() {
    let hf = Heightfield::generate(&GenerateParams::new(2049, 1500, 9)).unwrap();
    let src = Arc::new(MemorySource::new(Arc::new(hf.clone()), 64).unwrap());
    let opts = StreamOptions {
        cache: PageCacheOptions {
            budget_bytes: 48 * 64 * 64 * 4,
            pinned_tiles_per_level: 4,
            ..Default::default()
        },
        loads_per_frame: 6,
        ..Default::default()
    };
    let tree = QuadTree::build(&hf, 32).unwrap();
    let mut t = Terrain::from_source(src, tree, &opts).unwrap();
    let mut rng = SplitMix64::new(2);
    let mut out = LodSelection::default();
    let mut fallbacks = 0;
    for path in 0..6 {
        let a = camera(&mut rng, 2048.0);
        let b = camera(&mut rng, 2048.0);
        let s = settings(path);
        for f in 0..40 {
            let u = f as f64 / 39.0;
            let cam = Camera::look_at(
                a.position.lerp(b.position, u),
                a.position.lerp(b.position, u) + glam::DVec3::new(300.0, -200.0, 250.0),
                glam::Vec3::Y,
            );
            let st = t.frame(&cam, &s, &mut out).unwrap();
            assert_eq!(st.holes, 0);
            fallbacks += st.fallback_nodes;
            let (orig, _) = paint(t.tree(), t.last_selection());
            let (drawn, _) = paint(t.tree(), &out);
            for (i, (&o, &d)) in orig.iter().zip(&drawn).enumerate() {
                assert!(o <= 1, "the selection itself overlaps at {i}");
                assert!(d <= 1, "path {path} frame {f}: overlap at cell {i}");
                assert!(o == 0 || d == 1, "path {path} frame {f}: hole at cell {i}");
            }
            // Every page a drawn node uses is resident (in use: not evicted).
            let mut tiles = Vec::new();
            for sn in &out.nodes {
                tiles.clear();
                t.node_tiles(sn.id, &mut tiles);
                for k in &tiles {
                    assert!(t.cache().is_resident(*k), "{k:?} of {:?}", sn.id);
                }
            }
            let mut pages = Vec::new();
            t.frame_pages(&out, &mut pages);
            assert!(pages.windows(2).all(|p| p[0] < p[1]));
            assert!(pages.iter().all(|k| t.cache().is_resident(*k)));
            assert!(st.pages.resident_bytes <= opts.cache.budget_bytes);
            if f % 5 == 0 {
                std::thread::sleep(std::time::Duration::from_millis(2));
            }
        }
    }
    assert!(fallbacks > 0, "the budget was meant to force fallbacks");
    assert!(t.cache().stats().evicted > 0, "and evictions");
}

/// Tile (1, 1) of level 0 cannot be read.
struct Broken(MemorySource);

impl HeightSource for Broken {
    fn info(&self) -> &SourceInfo {
        self.0.info()
    }
    fn read_tile(&self, key: TileKey, out: &mut [f32]) -> Result<TileRead, StreamError> {
        if key
            == (TileKey {
                level: 0,
                tx: 1,
                tz: 1,
            })
        {
            return Err(StreamError::Tile {
                path: "broken.tif".into(),
                level: 0,
                tx: 1,
                tz: 1,
                message: "corrupt".into(),
            });
        }
        self.0.read_tile(key, out)
    }
}

#[test]
fn an_unreadable_tile_is_drawn_from_a_coarser_level() {
    let hf = Heightfield::generate(&GenerateParams::new(513, 513, 3)).unwrap();
    let src = Arc::new(Broken(MemorySource::new(Arc::new(hf.clone()), 64).unwrap()));
    let tree = QuadTree::build(&hf, 16).unwrap();
    let opts = StreamOptions {
        loads_per_frame: usize::MAX,
        ..Default::default()
    };
    let mut t = Terrain::from_source(src, tree, &opts).unwrap();
    // Just above the broken tile (samples 64..128), looking down at it.
    let top = hf.height_range().1 as f64;
    let cam = Camera::look_at(
        glam::DVec3::new(96.0, top + 30.0, 40.0),
        glam::DVec3::new(96.0, top - 200.0, 100.0),
        glam::Vec3::Y,
    );
    let s = LodSettings::sse(0.25, 4096);
    let mut out = LodSelection::default();
    let mut last = Default::default();
    for _ in 0..10 {
        last = t.frame(&cam, &s, &mut out).unwrap();
        t.cache_mut().wait_idle();
    }
    assert!(last.fallback_nodes > 0, "{last:?}");
    assert_eq!(last.holes, 0);
    let errors = t.cache_mut().take_errors();
    assert_eq!(errors.len(), 1, "logged once: {errors:?}");
    assert!(errors[0].contains("level 0 tile (1, 1)"));
    assert!(t.cache().has_failed(TileKey {
        level: 0,
        tx: 1,
        tz: 1
    }));
    // Nothing drawn at level 0 uses the broken tile.
    let mut tiles = Vec::new();
    for sn in &out.nodes {
        tiles.clear();
        t.node_tiles(sn.id, &mut tiles);
        assert!(!tiles.contains(&TileKey {
            level: 0,
            tx: 1,
            tz: 1
        }));
    }
}

#[test]
fn bench_stream_flies_a_small_file() {
    use terrane::bench::{run_stream_bench, StreamBenchConfig};
    use terrane::stream::{write_cog, CogOptions, GeneratedSource};
    let dir = std::env::temp_dir().join(format!("terrane-streamed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("fly.tif");
    let p = GenerateParams::new(2049, 2049, 4);
    write_cog(
        &GeneratedSource::new(&p, 128).unwrap(),
        &path,
        &CogOptions::default(),
    )
    .unwrap();
    let opts = StreamOptions {
        cache: PageCacheOptions {
            budget_bytes: 8 << 20,
            ..Default::default()
        },
        ..Default::default()
    };
    let cfg = StreamBenchConfig {
        frames: 60,
        fps: 600.0,
        speed_m_s: 3000.0,
        ..Default::default()
    };
    let r = run_stream_bench(&path, &Default::default(), &opts, &cfg).unwrap();
    assert!(!r.tree_from_sidecar);
    assert_eq!((r.size, r.depth, r.frames), (2049, 2049, 60));
    assert_eq!(r.holes, 0);
    assert!(r.open_frames >= 1 && r.pages.loaded > 0);
    assert!(r.select_us.median > 0.0 && r.frame_us.median >= r.select_us.median);
    assert!((r.distance_m - 300.0).abs() < 1e-9);
    assert_eq!(r.pick_rays, 100);
    assert!(r.pick_hits > 50, "{}", r.pick_hits);
    assert_eq!(r.misses_vs_reference, 0);
    assert!(r.pick_ms_non_resident.median > 0.0);
    let again = run_stream_bench(&path, &Default::default(), &opts, &cfg).unwrap();
    assert!(again.tree_from_sidecar, "{:?}", again.warnings);
}
