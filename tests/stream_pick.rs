//! Picking on a streamed terrain equals the in-memory picker hit for hit (chunk,
//! triangle, t, position), with a chunk cache large or small enough to evict; bad rays
//! and unreadable tiles are errors.

mod common;

use std::sync::Arc;
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::picking::{PickError, PickerParams, TerrainPicker, WorldRay, DEFAULT_CHUNK_BUDGET};
use terrane::rng::SplitMix64;
use terrane::stream::{HeightSource, MemorySource, SourceInfo, StreamError, TileKey, TileRead};
use terrane::terrain::QuadTree;

fn rays(rng: &mut SplitMix64, n: usize, size: f64, top: f64, origin: glam::DVec3) -> Vec<WorldRay> {
    (0..n)
        .map(|i| {
            let o = glam::DVec3::new(
                rng.range_f64(-0.2 * size, 1.2 * size),
                rng.range_f64(top * 0.5, top + 300.0),
                rng.range_f64(-0.2 * size, 1.2 * size),
            );
            // Aimed at a point of the terrain's footprint near or below its surface;
            // every third ray grazes (a far target, a nearly horizontal direction).
            let target = glam::DVec3::new(
                rng.range_f64(0.0, size),
                rng.range_f64(-100.0, top * 0.6),
                rng.range_f64(0.0, size),
            );
            let mut dir = (target - o).as_vec3();
            if i % 3 == 0 {
                dir.y *= 0.05;
            }
            WorldRay {
                origin: origin + o,
                dir,
                t_max: if i % 4 == 0 { 300.0 } else { f32::INFINITY },
            }
        })
        .collect()
}

#[test]
fn streamed_picks_equal_in_memory_picks() {
    for (case, (w, d, origin, chunk, budget)) in [
        (700, 500, glam::DVec3::ZERO, 64, 256 << 20),
        (513, 513, glam::DVec3::ZERO, 32, 200_000),
        (
            600,
            450,
            glam::DVec3::new(1.0e6, 250.0, -3.0e5),
            64,
            1 << 20,
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let hf = Heightfield::generate(&GenerateParams {
            origin,
            ..GenerateParams::new(w, d, case as u64)
        })
        .unwrap();
        let params = PickerParams {
            chunk_cells: chunk,
            ..Default::default()
        };
        let mut mem = TerrainPicker::new(&hf, params).unwrap();
        let src = Arc::new(MemorySource::new(Arc::new(hf.clone()), 128).unwrap());
        let tree = QuadTree::build(&hf, 32).unwrap();
        let mut sp = TerrainPicker::paged(src, &tree, params, budget).unwrap();
        let mut rng = SplitMix64::new(case as u64 + 10);
        let top = hf.height_range().1 as f64;
        let mut hits = 0;
        for (k, r) in rays(&mut rng, 1500, w as f64, top, origin)
            .iter()
            .enumerate()
        {
            let a = mem.closest_hit(r).unwrap();
            let b = sp.closest_hit(r).unwrap();
            hits += a.is_some() as u32;
            assert_eq!(a, b, "case {case} ray {k}: {r:?}");
        }
        assert!(hits > 500, "case {case}: {hits} hits");
        let st = sp.cache_stats();
        assert!(st.chunk_loads > 0);
        assert!(st.resident_bytes <= budget, "{st:?}");
        if budget < (1 << 21) {
            assert!(st.evicted > 0, "case {case}: the budget was meant to evict");
        }
    }
}

#[test]
fn bad_rays_are_errors() {
    let hf = Heightfield::generate(&GenerateParams::new(129, 129, 1)).unwrap();
    let tree = QuadTree::build(&hf, 16).unwrap();
    let src = Arc::new(MemorySource::new(Arc::new(hf), 64).unwrap());
    let mut sp =
        TerrainPicker::paged(src, &tree, PickerParams::default(), DEFAULT_CHUNK_BUDGET).unwrap();
    for r in [
        WorldRay {
            origin: glam::DVec3::new(f64::NAN, 0.0, 0.0),
            dir: glam::Vec3::NEG_Y,
            t_max: 10.0,
        },
        WorldRay {
            origin: glam::DVec3::ZERO,
            dir: glam::Vec3::ZERO,
            t_max: 10.0,
        },
        WorldRay {
            origin: glam::DVec3::ZERO,
            dir: glam::Vec3::NEG_Y,
            t_max: f32::NAN,
        },
    ] {
        assert!(
            matches!(sp.closest_hit(&r), Err(PickError::Ray(_))),
            "{r:?}"
        );
    }
}

struct Broken(MemorySource);

impl HeightSource for Broken {
    fn info(&self) -> &SourceInfo {
        self.0.info()
    }
    fn read_tile(&self, key: TileKey, out: &mut [f32]) -> Result<TileRead, StreamError> {
        if key.level == 0 && key.tx == 0 && key.tz == 0 {
            return Err(StreamError::InvalidRequest("unreadable".into()));
        }
        self.0.read_tile(key, out)
    }
}

#[test]
fn an_unreadable_tile_is_an_error_for_rays_that_reach_it() {
    let hf = Heightfield::generate(&GenerateParams::new(257, 257, 2)).unwrap();
    let tree = QuadTree::build(&hf, 16).unwrap();
    let src = Arc::new(Broken(MemorySource::new(Arc::new(hf), 64).unwrap()));
    let mut sp =
        TerrainPicker::paged(src, &tree, PickerParams::default(), DEFAULT_CHUNK_BUDGET).unwrap();
    let down = |x: f64, z: f64| WorldRay {
        origin: glam::DVec3::new(x, 2000.0, z),
        dir: glam::Vec3::NEG_Y,
        t_max: f32::INFINITY,
    };
    assert!(sp.closest_hit(&down(10.0, 10.0)).is_err());
    assert!(sp.closest_hit(&down(200.0, 200.0)).unwrap().is_some());
}

/// One picker for a terrain: built up front (`for_terrain` with room) and paged over
/// the same resident terrain (`for_terrain` with a 1-byte budget, so every query
/// evicts all but its own chunks) give the same closest hits, occlusion answers and
/// box queries, and both follow the same brushes.
#[test]
fn a_terrain_picker_is_the_same_built_up_front_or_paged() {
    use terrane::terrain::{Brush, BrushKind, Terrain};
    let hf = Heightfield::generate(&GenerateParams::new(300, 260, 4)).unwrap();
    let top = hf.height_range().1 as f64;
    let mut t = Terrain::new(hf, 16).unwrap();
    let params = PickerParams {
        chunk_cells: 32,
        ..Default::default()
    };
    let mut full = TerrainPicker::for_terrain(&t, params, DEFAULT_CHUNK_BUDGET).unwrap();
    let mut paged = TerrainPicker::for_terrain(&t, params, 1).unwrap();
    assert!(!full.is_paged() && paged.is_paged());
    let mut rng = SplitMix64::new(77);
    // A few mesh instances (boxes of two triangles a face) in both.
    let (lo, hi) = (0.0f32, top as f32);
    for _ in 0..5 {
        let h = glam::Vec3::new(
            rng.range_f32(2.0, 12.0),
            rng.range_f32(2.0, 12.0),
            rng.range_f32(2.0, 12.0),
        );
        let tris = common::box_mesh(h);
        let mesh = Arc::new(terrane::spatial::bvh::Blas::build(&tris, Default::default()).unwrap());
        let at = glam::DVec3::new(
            rng.range_f64(10.0, 290.0),
            rng.range_f64(lo as f64, hi as f64),
            rng.range_f64(10.0, 250.0),
        );
        let xf = glam::DAffine3::from_translation(at);
        let a = full.add_instance(mesh.clone(), xf).unwrap();
        let b = paged.add_instance(mesh, xf).unwrap();
        assert_eq!(a, b);
    }
    let mut on_instances = 0;
    for round in 0..2 {
        for (k, r) in rays(&mut rng, 600, 300.0, top, glam::DVec3::ZERO)
            .iter()
            .enumerate()
        {
            let h = full.closest_hit(r).unwrap();
            assert_eq!(h, paged.closest_hit(r).unwrap(), "round {round} ray {k}");
            on_instances += h
                .is_some_and(|h| matches!(h.target, terrane::picking::PickTarget::Instance(_)))
                as u32;
            assert_eq!(full.any_hit(r).unwrap(), paged.any_hit(r).unwrap());
        }
        for _ in 0..20 {
            let c = glam::DVec3::new(
                rng.range_f64(0.0, 300.0),
                rng.range_f64(0.0, top),
                rng.range_f64(0.0, 260.0),
            );
            let e = glam::DVec3::new(rng.range_f64(1.0, 40.0), 30.0, rng.range_f64(1.0, 40.0));
            let (a, b) = (c - e, c + e);
            assert_eq!(
                full.triangles_in_box(a, b).unwrap(),
                paged.triangles_in_box(a, b).unwrap()
            );
            assert_eq!(
                full.chunks_in_box(a, b).unwrap(),
                paged.chunks_in_box(a, b).unwrap()
            );
        }
        // Brushes, then both follow the terrain.
        for i in 0..6 {
            let b = Brush {
                kind: if i % 2 == 0 {
                    BrushKind::Raise
                } else {
                    BrushKind::Lower
                },
                center: glam::DVec2::new(rng.range_f64(0.0, 300.0), rng.range_f64(0.0, 260.0)),
                radius: 20.0,
                strength: 30.0,
            };
            t.apply_brush(&b).unwrap();
        }
        for r in t.take_changed_rects() {
            full.update_from(&t, r).unwrap();
            paged.update_from(&t, r).unwrap();
        }
        full.validate().unwrap();
        paged.validate().unwrap();
    }
    assert!(on_instances > 0, "no ray reached an instance");
    let st = paged.cache_stats();
    assert!(st.evicted > 0 && st.chunk_loads > st.evicted, "{st:?}");
    assert_eq!(full.cache_stats().chunk_loads, 0);
}
