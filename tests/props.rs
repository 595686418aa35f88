//! Props: spacing honoured (all pairs), rules honoured, deterministic for any thread
//! count, the same in memory and streamed (any tiling), props on the new ground after
//! brushes, bounded chunks on a large streamed terrain, culling equal to brute force.

use glam::{DVec2, DVec3, Vec3};
use std::sync::Arc;
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::math::Frustum;
use terrane::props::{PropField, PropParams, PropShape, PropType};
use terrane::stream::{GeneratedSource, HeightSource, MemorySource, PageCacheOptions};
use terrane::terrain::{Brush, BrushKind, QuadTree, StreamOptions, Terrain};
use terrane::Camera;

fn field(w: u32, d: u32, spacing: f32, seed: u64) -> Heightfield {
    Heightfield::generate(&GenerateParams {
        spacing,
        amplitude: 60.0 * spacing,
        feature_size: 120.0 * spacing,
        ..GenerateParams::new(w, d, seed)
    })
    .unwrap()
}

fn one_type(density: f32, spacing: f32) -> PropType {
    PropType {
        name: "test".into(),
        shape: PropShape::Bush,
        density,
        spacing,
        height: [f32::NEG_INFINITY, f32::INFINITY],
        slope: [0.0, 90.0],
        scale: [0.5, 1.5],
        lod: [20.0, 60.0, 200.0],
    }
}

/// Instances sorted canonically (type, then yaw bits, which are unique draws).
fn canonical(p: &PropField) -> Vec<(u16, Vec3, f32, f32)> {
    let mut v = p.world_instances();
    v.sort_by_key(|a| (a.0, a.2.to_bits()));
    v
}

#[test]
fn spacing_is_honoured_across_chunk_borders() {
    // 2×2 chunks of 256 samples at 0.25 m: a 75 m square, a few thousand instances.
    let hf = field(300, 300, 0.25, 3);
    let mut t = Terrain::new(hf, 32).unwrap();
    for (density, spacing) in [(2500.0, 1.0), (500.0, 2.2), (800.0, 0.0), (1500.0, 1.3)] {
        let params = PropParams {
            types: vec![
                one_type(density, spacing),
                one_type(density * 0.5, spacing * 1.5),
            ],
            ..Default::default()
        };
        let mut props = PropField::new(params, &t).unwrap();
        let st = props.generate_all(&mut t).unwrap();
        props.validate().unwrap();
        assert_eq!(st.chunks, 4);
        let all = props.world_instances();
        for kind in 0..2u16 {
            let pts: Vec<Vec3> = all.iter().filter(|p| p.0 == kind).map(|p| p.1).collect();
            let r = props.params().types[kind as usize].spacing;
            let mut closest = f32::INFINITY;
            for a in 0..pts.len() {
                for b in a + 1..pts.len() {
                    let (dx, dz) = (pts[a].x - pts[b].x, pts[a].z - pts[b].z);
                    closest = closest.min((dx * dx + dz * dz).sqrt());
                }
            }
            // Within f32 rounding of the chunk-relative positions.
            assert!(closest >= r - 1e-4, "type {kind}: {closest} < {r}");
            // The density is near the target (75 m × 75 m = 0.5625 ha).
            let want = props.params().types[kind as usize].density * 0.5625;
            let n = pts.len() as f32;
            assert!(
                (n - want).abs() < 0.15 * want + 20.0,
                "type {kind}: {n} vs {want}"
            );
        }
    }
}

#[test]
fn rules_are_honoured_and_props_stand_on_the_drawn_ground() {
    let hf = field(513, 513, 1.0, 8);
    let (lo, hi) = hf.height_range();
    let mid = (lo + hi) * 0.5;
    let mut flat = one_type(300.0, 2.0);
    flat.slope = [0.0, 12.0];
    flat.height = [mid, f32::INFINITY];
    let mut steep = one_type(200.0, 2.0);
    steep.slope = [25.0, 90.0];
    steep.height = [f32::NEG_INFINITY, mid];
    let params = PropParams {
        types: vec![flat, steep],
        seed: 11,
        ..Default::default()
    };
    let mut t = Terrain::new(hf.clone(), 32).unwrap();
    let mut props = PropField::new(params.clone(), &t).unwrap();
    props.generate_all(&mut t).unwrap();
    let all = props.world_instances();
    let mut count = [0; 2];
    for (kind, p, yaw, scale) in &all {
        let ty = &params.types[*kind as usize];
        count[*kind as usize] += 1;
        let ground = hf.height_triangulated(p.x, p.z);
        assert!((p.y - ground).abs() < 1e-3, "{p} vs ground {ground}");
        let world = hf.origin().y as f32 + p.y;
        assert!(world >= ty.height[0] - 1e-3 && world <= ty.height[1] + 1e-3);
        let n = hf.normal_bilinear(p.x, p.z);
        let slope = n.y.clamp(-1.0, 1.0).acos().to_degrees();
        assert!(
            slope >= ty.slope[0] - 0.05 && slope <= ty.slope[1] + 0.05,
            "type {kind}: slope {slope} at {p}"
        );
        assert!(*scale >= ty.scale[0] && *scale <= ty.scale[1]);
        assert!((0.0..std::f32::consts::TAU).contains(yaw));
        let (ex, ez) = hf.extent();
        assert!(p.x >= 0.0 && p.z >= 0.0 && p.x <= ex && p.z <= ez);
    }
    assert!(count[0] > 100 && count[1] > 100, "{count:?}");
    // The held chunks' ground is the drawn surface (what the herd walks on).
    let mut rng = terrane::rng::SplitMix64::new(2);
    let (ex, ez) = hf.extent();
    for _ in 0..2000 {
        let (x, z) = (
            rng.range_f32(0.0, ex * 0.999),
            rng.range_f32(0.0, ez * 0.999),
        );
        let h = props.height_at(x, z).expect("every chunk is held");
        assert!((h - hf.height_triangulated(x, z)).abs() < 1e-3, "{x} {z}");
    }
    assert_eq!(props.height_at(-1.0, 5.0), None);
    assert_eq!(props.height_at(5.0, ez + 1.0), None);
}

#[test]
fn the_same_for_any_thread_count_tiling_and_streamed() {
    let hf = field(700, 600, 1.0, 5);
    let params = PropParams {
        seed: 99,
        ..Default::default()
    };
    let in_memory = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let mut t = Terrain::new(hf.clone(), 32).unwrap();
                let mut p = PropField::new(params.clone(), &t).unwrap();
                p.generate_all(&mut t).unwrap();
                p.validate().unwrap();
                canonical(&p)
            })
    };
    let one = in_memory(1);
    assert!(one.len() > 2000, "{}", one.len());
    assert_eq!(in_memory(3), one, "3 threads");
    // Streamed through the page cache (pages loaded by workers), two tilings.
    for tile in [256, 128] {
        let src = Arc::new(MemorySource::new(Arc::new(hf.clone()), tile).unwrap());
        let tree = QuadTree::build(&hf, 32).unwrap();
        let mut t = Terrain::from_source(src, tree, &StreamOptions::default()).unwrap();
        let mut p = PropField::new(
            PropParams {
                radius: Some(5000.0),
                chunks_per_frame: 3,
                ..params.clone()
            },
            &t,
        )
        .unwrap();
        let eye = Vec3::new(350.0, 100.0, 300.0);
        let mut frames = 0;
        loop {
            let st = p.update(&mut t, eye).unwrap();
            if st.waiting == 0 && st.generated == 0 {
                break;
            }
            t.cache_mut().wait_idle();
            frames += 1;
            assert!(frames < 200, "never finished");
        }
        p.validate().unwrap();
        let got = canonical(&p);
        assert_eq!(got.len(), one.len(), "tile {tile}");
        for (a, b) in got.iter().zip(&one) {
            assert_eq!((a.0, a.2, a.3), (b.0, b.2, b.3), "tile {tile}");
            if tile == 256 {
                assert_eq!(a.1, b.1, "tile {tile}: same chunks, same bits");
            } else {
                assert!((a.1 - b.1).abs().max_element() < 1e-3, "{} vs {}", a.1, b.1);
            }
        }
    }
}

#[test]
fn props_follow_the_ground_after_brushes() {
    let hf = field(600, 520, 1.0, 2);
    let params = PropParams::default();
    let mut t = Terrain::new(hf, 32).unwrap();
    let mut p = PropField::new(params.clone(), &t).unwrap();
    p.generate_all(&mut t).unwrap();
    let before = p.instance_count();
    for (i, (x, z)) in [(250.0, 260.0), (257.0, 5.0), (590.0, 510.0)]
        .into_iter()
        .enumerate()
    {
        let b = Brush {
            kind: if i % 2 == 0 {
                BrushKind::Raise
            } else {
                BrushKind::Lower
            },
            center: DVec2::new(x, z),
            radius: 40.0,
            strength: 25.0,
        };
        let rect = t.apply_brush(&b).unwrap().unwrap();
        p.edited(rect);
        let st = p.update(&mut t, Vec3::new(300.0, 50.0, 260.0)).unwrap();
        assert!(st.generated >= 1, "{st:?}");
    }
    p.validate().unwrap();
    // Every prop stands on the edited ground...
    let now = t.to_heightfield(u64::MAX).unwrap();
    for (_, q, _, _) in p.world_instances() {
        let g = now.height_triangulated(q.x, q.z);
        assert!((q.y - g).abs() < 1e-3, "{q} vs {g}");
    }
    // ...and the set is what a fresh generation on the edited terrain gives.
    let mut fresh_t = Terrain::new(now, 32).unwrap();
    let mut fresh = PropField::new(params, &fresh_t).unwrap();
    fresh.generate_all(&mut fresh_t).unwrap();
    assert_eq!(canonical(&p), canonical(&fresh));
    assert!(p.instance_count() > before / 2);
}

#[test]
fn a_large_streamed_terrain_holds_bounded_chunks() {
    // 4097² samples 4 m apart (16 km; 1 km chunks), generated on demand: only chunks
    // near the eye are generated, and they are dropped as it moves on.
    let gp = GenerateParams {
        spacing: 4.0,
        ..GenerateParams::new(4097, 4097, 7)
    };
    let src: Arc<dyn HeightSource> = Arc::new(GeneratedSource::new(&gp, 256).unwrap());
    let opts = StreamOptions {
        cache: PageCacheOptions {
            budget_bytes: 32 << 20,
            ..Default::default()
        },
        ..Default::default()
    };
    let tree = QuadTree::build_from_source(&*src, 64, &opts.build)
        .unwrap()
        .0;
    let mut t = Terrain::from_source(src, tree, &opts).unwrap();
    let radius = 1500.0;
    let params = PropParams {
        radius: Some(radius),
        chunks_per_frame: 64,
        ..Default::default()
    };
    let mut p = PropField::new(params, &t).unwrap();
    let mut max_chunks = 0;
    let mut seen = std::collections::BTreeSet::new();
    for step in 0..5 {
        let eye = Vec3::new(2000.0 + step as f32 * 3000.0, 300.0, 8000.0);
        for _ in 0..6 {
            p.update(&mut t, eye).unwrap();
            t.cache_mut().wait_idle();
        }
        let st = p.update(&mut t, eye).unwrap();
        assert_eq!(st.waiting, 0, "{st:?}");
        max_chunks = max_chunks.max(st.chunks);
        // Every held chunk is within 1.25 radii of the eye (x/z distance to its square).
        for c in p.chunks() {
            let lo = c.origin;
            let hi = lo + Vec3::new(1024.0, 0.0, 1024.0);
            let d = Vec3::new(
                (lo.x - eye.x).max(eye.x - hi.x).max(0.0),
                0.0,
                (lo.z - eye.z).max(eye.z - hi.z).max(0.0),
            );
            assert!(d.length() <= radius * 1.25, "{:?} at {d}", (c.tx, c.tz));
            seen.insert((c.tx, c.tz));
        }
        p.validate().unwrap();
    }
    // A 3 km disc over 1 km chunks (and the hysteresis ring): at most 5 × 5.
    assert!(max_chunks <= 25, "{max_chunks}");
    assert!(
        seen.len() > max_chunks as usize,
        "the chunks did not follow the eye"
    );
}

#[test]
fn culling_equals_the_brute_force_over_all_instances() {
    let hf = field(1025, 1025, 1.0, 4);
    let mut t = Terrain::new(hf.clone(), 32).unwrap();
    let params = PropParams::default();
    let mut p = PropField::new(params.clone(), &t).unwrap();
    p.generate_all(&mut t).unwrap();
    let all = p.world_instances();
    let mut out = Default::default();
    let mut checked = 0;
    for (i, (pos, target)) in [
        (
            DVec3::new(100.0, 80.0, 100.0),
            DVec3::new(600.0, 0.0, 700.0),
        ),
        (
            DVec3::new(512.0, 400.0, 512.0),
            DVec3::new(520.0, 0.0, 500.0),
        ),
        (
            DVec3::new(900.0, 30.0, 50.0),
            DVec3::new(100.0, 10.0, 900.0),
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let cam = Camera::look_at(pos, target, Vec3::Y);
        let f = Frustum::from_view_projection(cam.view_projection(hf.origin()));
        let eye = cam.local_position(hf.origin());
        let st = p.cull(&f, eye, &mut out);
        // Brute force: every instance's box against the planes, its band by distance.
        let mut want: Vec<Vec<(u16, [u32; 3])>> = vec![Vec::new(); 3];
        for (kind, q, _, scale) in &all {
            let ty = &params.types[*kind as usize];
            let b = ty.bounds(*q, *scale);
            if f.classify(&b) == terrane::math::Containment::Outside {
                continue;
            }
            let band =
                terrane::spatial::lod_band((b.center() - eye).length_squared(), &ty.lod_bands_sq());
            if band < 3 {
                want[band].push((*kind, q.to_array().map(f32::to_bits)));
            }
        }
        let mut total = 0;
        for lod in 0..3 {
            let mut got: Vec<(u16, [u32; 3])> = out
                .lists
                .iter()
                .enumerate()
                .flat_map(|(k, l)| {
                    l[lod]
                        .iter()
                        .map(move |d| (k as u16, d.pos.map(f32::to_bits)))
                })
                .collect();
            got.sort();
            want[lod].sort();
            assert_eq!(got.len(), want[lod].len(), "camera {i} LOD {lod}");
            assert_eq!(got, want[lod], "camera {i} LOD {lod}");
            total += got.len();
        }
        assert_eq!(st.drawn.iter().sum::<u64>() as usize, total);
        checked += total;
    }
    assert!(checked > 1000, "{checked}");
}

#[test]
fn nearest_props_equal_a_sort() {
    let hf = field(700, 600, 1.0, 12);
    let mut t = Terrain::new(hf, 32).unwrap();
    let mut p = PropField::new(PropParams::default(), &t).unwrap();
    p.generate_all(&mut t).unwrap();
    // Every instance with its chunk and index, for the brute force.
    let mut all = Vec::new();
    for c in p.chunks() {
        for (i, q) in c.instances.iter().enumerate() {
            all.push(((c.tx, c.tz), i as u32, c.origin + Vec3::from(q.pos)));
        }
    }
    assert!(all.len() > 1000);
    let mut rng = terrane::rng::SplitMix64::new(4);
    let mut out = Vec::new();
    for i in 0..60 {
        let q = if i % 3 == 0 {
            all[rng.range_u32(0, all.len() as u32 - 1) as usize].2 // on a prop: distance 0
        } else {
            Vec3::new(
                rng.range_f32(-100.0, 800.0),
                rng.range_f32(-50.0, 200.0),
                rng.range_f32(-100.0, 700.0),
            )
        };
        let k = [1, 5, 8, 40][i % 4];
        p.nearest(q, k, &mut out);
        let mut want: Vec<(f32, u32, u32, u32)> = all
            .iter()
            .map(|(c, idx, pos)| ((*pos - q).length_squared(), c.1, c.0, *idx))
            .collect();
        want.sort_by(|a, b| {
            a.0.total_cmp(&b.0)
                .then((a.1, a.2, a.3).cmp(&(b.1, b.2, b.3)))
        });
        want.truncate(k);
        let got: Vec<(f32, u32, u32, u32)> = out
            .iter()
            .map(|h| (h.dist_sq, h.chunk.1, h.chunk.0, h.index))
            .collect();
        // Distances are computed by the tree and the sort alike (same f32 formula).
        assert_eq!(got.len(), k);
        for (g, w) in got.iter().zip(&want) {
            assert!((g.0 - w.0).abs() <= 1e-3 * w.0.max(1.0), "{g:?} vs {w:?}");
        }
        let gs: std::collections::BTreeSet<_> = got.iter().map(|g| (g.1, g.2, g.3)).collect();
        let ws: std::collections::BTreeSet<_> = want.iter().map(|w| (w.1, w.2, w.3)).collect();
        if gs != ws {
            // Only a tie at the k-th distance may differ.
            let kth = want[k - 1].0;
            assert!(
                got.iter().all(|g| g.0 <= kth * (1.0 + 1e-5) + 1e-6),
                "{got:?} vs {want:?}"
            );
        }
    }
    p.nearest(Vec3::NAN, 3, &mut out);
    assert!(out.is_empty());
}

#[test]
fn a_herd_walks_on_the_ground_under_a_valid_bvh() {
    use terrane::props::Herd;
    let hf = field(257, 257, 2.0, 6);
    let (ex, ez) = hf.extent();
    let h = |x: f32, z: f32| hf.height_triangulated(x, z);
    let mut herd = Herd::new(3000, glam::Vec2::new(ex, ez), 5, h).unwrap();
    let start = herd.positions().to_vec();
    for _ in 0..20 {
        let st = herd.step(0.5, h).unwrap();
        assert_eq!(st.count, 3000);
        herd.bvh().validate().unwrap();
        assert_eq!(herd.bvh().len(), 3000);
    }
    let mut moved = 0;
    for (p, s) in herd.positions().iter().zip(&start) {
        assert!(p.x >= 0.0 && p.x <= ex && p.z >= 0.0 && p.z <= ez);
        assert!((p.y - hf.height_triangulated(p.x, p.z)).abs() < 1e-4);
        moved += ((*p - *s).length() > 1.0) as usize;
    }
    assert!(moved > 2500, "{moved}");
    // Box queries on the rebuilt tree equal testing every box.
    let q = terrane::math::Aabb3::new(Vec3::new(100.0, -1e3, 100.0), Vec3::new(300.0, 1e3, 260.0));
    let mut got = Vec::new();
    herd.bvh().in_box(&q, &mut got);
    let want: Vec<u32> = herd
        .boxes()
        .iter()
        .enumerate()
        .filter(|(_, b)| b.min.cmple(q.max).all() && b.max.cmpge(q.min).all())
        .map(|(i, _)| i as u32)
        .collect();
    assert_eq!(got, want);
    assert!(Herd::new(3, glam::Vec2::new(f32::NAN, 1.0), 1, h).is_err());
    assert!(herd.step(f32::NAN, h).is_err());
}

#[test]
fn a_click_returns_the_prop_or_the_terrain_in_front() {
    use terrane::picking::{PickTarget, PickerParams, TerrainPicker, WorldRay};
    use terrane::props::{prop_mesh, prop_transform, PropPicking};
    use terrane::spatial::bvh::Builder;
    let hf = field(257, 257, 2.0, 9);
    let mut t = Terrain::new(hf.clone(), 32).unwrap();
    let mut p = PropField::new(PropParams::default(), &t).unwrap();
    p.generate_all(&mut t).unwrap();
    let mut picker = TerrainPicker::new(
        &hf,
        PickerParams {
            tlas_builder: Builder::Lbvh,
            ..Default::default()
        },
    )
    .unwrap();
    let mut pp = PropPicking::new(&p).unwrap();
    let eye = Vec3::new(256.0, 100.0, 256.0);
    let st = pp.sync(&p, &mut picker, eye, 1e6).unwrap();
    assert_eq!(st.instances as u64, p.instance_count());
    picker.validate().unwrap();
    // Brute force: every prop's mesh triangles in world space, and the terrain's f64
    // reference; the closest wins.
    let origin = hf.origin();
    let meshes: Vec<Vec<[Vec3; 3]>> = p
        .params()
        .types
        .iter()
        .map(|ty| prop_mesh(ty.shape, 0).triangles())
        .collect();
    let world: Vec<(PropKey, Vec<[DVec3; 3]>)> = p
        .chunks()
        .flat_map(|c| {
            let meshes = &meshes;
            c.instances.iter().enumerate().map(move |(i, q)| {
                let xf = prop_transform(origin, c.origin + Vec3::from(q.pos), q.yaw, q.scale);
                let tris = meshes[q.kind as usize]
                    .iter()
                    .map(|tr| tr.map(|v| xf.transform_point3(v.as_dvec3())))
                    .collect();
                (((c.tx, c.tz), i as u32), tris)
            })
        })
        .collect();
    let mut rng = terrane::rng::SplitMix64::new(17);
    let (mut on_props, mut on_terrain) = (0, 0);
    for _ in 0..300 {
        let (_, tris) = &world[rng.range_u32(0, world.len() as u32 - 1) as usize];
        let target = (tris[0][0] + tris[0][1] + tris[0][2]) / 3.0;
        let from = target
            + DVec3::new(
                rng.range_f64(-30.0, 30.0),
                rng.range_f64(5.0, 40.0),
                rng.range_f64(-30.0, 30.0),
            );
        let dir = (target - from).normalize();
        let ray = WorldRay {
            origin: from,
            dir: dir.as_vec3(),
            t_max: f32::INFINITY,
        };
        let mut best: Option<(f64, Option<PropKey>)> =
            terrane::picking::reference_hit(&hf, from, dir, f64::INFINITY).map(|t| (t, None));
        // Every hit is nearer than the aimed-at triangle (≤ 60 m): props beyond 100 m of
        // the ray's origin cannot be it (props are under 12 m across).
        for (key, tris) in &world {
            if (tris[0][0] - from).length() > 100.0 {
                continue;
            }
            for tr in tris {
                if let Some(t) = moller(from, dir, tr) {
                    if best.is_none_or(|(b, _)| t < b) {
                        best = Some((t, Some(*key)));
                    }
                }
            }
        }
        let got = picker.closest_hit(&ray).unwrap();
        // Through the props, the terrain alone: the f64 reference's hit.
        let ground = picker.closest_terrain_hit(&ray).unwrap();
        let want_ground = terrane::picking::reference_hit(&hf, from, dir, f64::INFINITY);
        match (ground, want_ground) {
            (Some(g), Some(w)) => {
                assert!(matches!(g.target, PickTarget::Terrain { .. }));
                assert!(
                    (g.t as f64 - w).abs() < 1e-3 * w.max(1.0),
                    "ground {} vs {w}",
                    g.t
                );
            }
            (None, None) => {}
            (g, w) => panic!("terrain-only pick {g:?} vs reference {w:?}"),
        }
        let (want_t, want_prop) = best.expect("aimed at a prop");
        let h = got.expect("the picker misses what the brute force hits");
        assert!(
            (h.t as f64 - want_t).abs() < 1e-3 * want_t.max(1.0),
            "t {} vs {want_t}",
            h.t
        );
        let got_prop = pp.prop_of(h.target).map(|q| (q.chunk, q.index));
        if got_prop != want_prop {
            // Something else hit at the same t: a tie (a prop's foot on the ground, two
            // props touching), never a different distance.
            assert!(
                (h.t as f64 - want_t).abs() < 1e-4 * want_t.max(1.0),
                "{got_prop:?} vs {want_prop:?} at {} vs {want_t}",
                h.t
            );
        }
        assert_eq!(
            got_prop.is_none(),
            matches!(h.target, PickTarget::Terrain { .. })
        );
        if got_prop.is_some() {
            on_props += 1;
        } else {
            on_terrain += 1;
        }
    }
    assert!(
        on_props > 150,
        "{on_props} on props, {on_terrain} on terrain"
    );
    // Moving away: chunks out of the radius leave the picker.
    let st = pp
        .sync(&p, &mut picker, Vec3::new(-1e4, 0.0, -1e4), 100.0)
        .unwrap();
    assert_eq!(st.instances, 0);
    assert!(st.removed_chunks > 0);
    picker.validate().unwrap();
}

/// A prop by chunk and index.
type PropKey = ((u32, u32), u32);

/// Möller–Trumbore in f64 (two-sided), for the brute force.
fn moller(o: DVec3, d: DVec3, [a, b, c]: &[DVec3; 3]) -> Option<f64> {
    let (e1, e2) = (*b - *a, *c - *a);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-14 {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - *a;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(q) * inv;
    (t > 0.0).then_some(t)
}

#[test]
fn scaled_rules_give_proportionally_more_props() {
    let hf = field(513, 513, 1.0, 21);
    let mut t = Terrain::new(hf, 32).unwrap();
    let base = PropParams::default();
    let count = |p: PropParams, t: &mut Terrain| {
        let mut f = PropField::new(p, t).unwrap();
        f.generate_all(t).unwrap().instances as f64
    };
    let one = count(base.clone(), &mut t);
    let four = count(base.scaled(4.0), &mut t);
    assert!(one > 1000.0, "{one}");
    assert!((four / one - 4.0).abs() < 0.3, "{four} vs 4 × {one}");
    // The cap follows: a spacing-limited type stays valid when scaled.
    base.scaled(4.0).validate().unwrap();
}
