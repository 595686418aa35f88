//! Selection against brute force: coverage (no gap, no overlap), conservative culling,
//! SSE budget / neighbour / error bounds, determinism.

mod common;
use common::*;
use glam::DVec3;
use terrane::rng::SplitMix64;
use terrane::terrain::{LodMode, LodSelection, LodSettings, Terrain};
use terrane::Camera;

/// Cells that must be drawn: their box is not fully outside a frustum plane and, in
/// ranges mode, it is within the view distance.
fn required(t: &Terrain, cam: &Camera, view_distance: Option<f64>) -> Vec<bool> {
    let planes = planes_f64(t, cam);
    let (cx, cz) = t.tree().cells();
    let eye = cam.position - t.heightfield().unwrap().origin();
    let mut req = vec![false; (cx * cz) as usize];
    for z in 0..cz {
        for x in 0..cx {
            let (lo, hi) = cell_box(t, x, z);
            let in_range = view_distance.is_none_or(|v| dist_to_box(eye, lo, hi) <= v * 0.999);
            req[(z * cx + x) as usize] = in_range && !box_outside(&planes, lo, hi);
        }
    }
    req
}

fn check_coverage(
    t: &Terrain,
    cam: &Camera,
    sel: &LodSelection,
    view: Option<f64>,
    rng: &mut SplitMix64,
) {
    let (count, _) = coverage(t, sel);
    let req = required(t, cam, view);
    let (cx, _) = t.tree().cells();
    for (i, (&c, &r)) in count.iter().zip(&req).enumerate() {
        assert!(
            c <= 1,
            "cell ({}, {}) covered {c} times",
            i as u32 % cx,
            i as u32 / cx
        );
        if r {
            assert_eq!(
                c,
                1,
                "visible cell ({}, {}) not covered",
                i as u32 % cx,
                i as u32 / cx
            );
        }
    }
    // Area: the drawn quadrants' areas add up to the covered cells.
    let area: u64 = sel
        .nodes
        .iter()
        .flat_map(|n| quadrant_rects(t, n))
        .map(|(x0, z0, x1, z1)| ((x1 - x0) * (z1 - z0)) as u64)
        .sum();
    assert_eq!(area, count.iter().filter(|&&c| c == 1).count() as u64);
    // Random points: exactly one drawn quadrant contains each required point.
    let s = t.heightfield().unwrap().spacing() as f64;
    let (ex, ez) = t.heightfield().unwrap().extent();
    for _ in 0..500 {
        let px = rng.range_f64(0.0, ex as f64);
        let pz = rng.range_f64(0.0, ez as f64);
        let (cxi, czi) = ((px / s) as u32, (pz / s) as u32);
        let hits = sel
            .nodes
            .iter()
            .flat_map(|n| quadrant_rects(t, n))
            .filter(|&(x0, z0, x1, z1)| {
                px >= x0 as f64 * s
                    && px < x1 as f64 * s
                    && pz >= z0 as f64 * s
                    && pz < z1 as f64 * s
            })
            .count();
        assert!(hits <= 1);
        if req[(czi * cx + cxi) as usize] {
            assert_eq!(hits, 1, "point ({px}, {pz}) not covered");
        }
    }
}

fn terrains() -> Vec<Terrain> {
    vec![
        terrain(97, 61, 1, 8),
        terrain(130, 257, 2, 16),
        terrain(2, 2, 3, 2),
        terrain(65, 65, 4, 32),
        terrain(300, 77, 5, 4),
    ]
}

#[test]
fn ranges_cover_visible_cells_exactly_once() {
    let mut rng = SplitMix64::new(11);
    for t in terrains() {
        for _ in 0..150 {
            let cam = random_camera(&t, &mut rng);
            let settings = LodSettings {
                view_distance: Some(rng.range_f32(20.0, 2000.0)),
                lod_ratio: rng.range_f32(1.3, 3.0),
                ..LodSettings::default()
            };
            let sel = t.select(&cam, &settings).unwrap();
            check_coverage(
                &t,
                &cam,
                &sel,
                settings.view_distance.map(|v| v as f64),
                &mut rng,
            );
            // Stats agree with the nodes.
            assert_eq!(sel.stats.selected as usize, sel.nodes.len());
            let per: u32 = sel.stats.selected_per_level.iter().sum();
            assert_eq!(per, sel.stats.selected);
            assert!(sel.stats.culled <= sel.stats.visited);
        }
    }
}

#[test]
fn ranges_levels_follow_distance() {
    // A node drawn at level k must reach into range k and not into range k-1 (unless
    // it is a partial node whose drawn quadrants are out of range k-1).
    let mut rng = SplitMix64::new(12);
    let t = terrain(257, 257, 9, 8);
    for _ in 0..40 {
        let cam = random_camera(&t, &mut rng);
        let s = LodSettings::default();
        let sel = t.select(&cam, &s).unwrap();
        let r = terrane::terrain::LodRanges::new(
            t.tree().levels(),
            cam.far,
            s.lod_ratio,
            s.morph_fraction,
        );
        let eye = local_cam(&t, &cam);
        for n in &sel.nodes {
            let aabb = t.tree().node_aabb(n.id);
            assert!(aabb.distance_to_point(eye) <= r.range[n.id.level as usize] * 1.0001);
            assert_eq!(n.morph[1], r.range[n.id.level as usize]);
            assert!(n.morph[0] < n.morph[1]);
        }
    }
}

#[test]
fn sse_covers_respects_budget_and_neighbours() {
    let mut rng = SplitMix64::new(13);
    for t in terrains() {
        for _ in 0..150 {
            let cam = random_camera(&t, &mut rng);
            let budget = rng.range_u32(0, 300);
            let s = LodSettings::sse(rng.range_f32(0.2, 8.0), budget);
            let sel = t.select(&cam, &s).unwrap();
            assert!(sel.nodes.len() <= budget as usize, "budget exceeded");
            assert_eq!(sel.stats.mode, LodMode::ScreenSpaceError);
            if budget == 0 {
                assert!(sel.nodes.is_empty());
                continue;
            }
            check_coverage(&t, &cam, &sel, None, &mut rng);
            check_neighbours(&t, &sel);
            if !sel.stats.budget_hit {
                assert!(sel.stats.max_pixel_error <= s.max_pixel_error);
            }
        }
    }
}

/// Edge-adjacent drawn cells never differ by more than one level.
fn check_neighbours(t: &Terrain, sel: &LodSelection) {
    let (_, level) = coverage(t, sel);
    let (cx, cz) = t.tree().cells();
    for z in 0..cz {
        for x in 0..cx {
            let a = level[(z * cx + x) as usize];
            if a == u8::MAX {
                continue;
            }
            for (nx, nz) in [(x + 1, z), (x, z + 1)] {
                if nx < cx && nz < cz {
                    let b = level[(nz * cx + nx) as usize];
                    if b != u8::MAX {
                        assert!(
                            a.abs_diff(b) <= 1,
                            "levels {a} and {b} meet at cell ({x}, {z})"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn sse_unlimited_budget_meets_error_bound_by_brute_force() {
    let mut rng = SplitMix64::new(14);
    for t in terrains() {
        for _ in 0..15 {
            let cam = random_camera(&t, &mut rng);
            let max_err = rng.range_f32(0.5, 4.0);
            let sel = t
                .select(&cam, &LodSettings::sse(max_err, u32::MAX))
                .unwrap();
            assert!(!sel.stats.budget_hit);
            let eye = local_cam(&t, &cam).as_dvec3();
            for n in &sel.nodes {
                let (x0, z0, x1, z1) = t.tree().cell_rect(n.id);
                let s = t.heightfield().unwrap().spacing() as f64;
                let lo = DVec3::new(x0 as f64 * s, n.min_height as f64, z0 as f64 * s);
                let hi = DVec3::new(x1 as f64 * s, n.max_height as f64, z1 as f64 * s);
                let d = dist_to_box(eye, lo, hi);
                let e = brute_error(&t, n.id);
                let rho = e * cam.pixel_scale() as f64 / d;
                assert!(
                    e == 0.0 || rho <= max_err as f64 * 1.001,
                    "{:?}: brute error {e} m at {d} m is {rho} px > {max_err}",
                    n.id
                );
            }
            check_neighbours(&t, &sel);
        }
    }
}

/// The SSE benchmark's brute-force baseline (every leaf alone, the coarsest level over
/// it within the error bound) bounds the selection from the coarse side: with no
/// budget, every leaf it finds visible is drawn, at its level or finer (finer only
/// where a neighbour forced a split).
#[test]
fn sse_brute_force_baseline_bounds_the_selection() {
    use terrane::math::Frustum;
    use terrane::terrain::brute_force_leaf_sse;
    let mut rng = SplitMix64::new(21);
    let (mut same, mut finer) = (0usize, 0usize);
    for t in terrains() {
        let tree = t.tree();
        let (nx, nz) = tree.level_dims(0);
        for _ in 0..12 {
            let cam = random_camera(&t, &mut rng);
            let max_err = rng.range_f32(0.5, 4.0);
            let sel = t
                .select(&cam, &LodSettings::sse(max_err, u32::MAX))
                .unwrap();
            let mut drawn = vec![u8::MAX; (nx * nz) as usize];
            for n in &sel.nodes {
                let l = n.id.level as u32;
                for z in (n.id.z << l)..((n.id.z + 1) << l).min(nz) {
                    for x in (n.id.x << l)..((n.id.x + 1) << l).min(nx) {
                        let q = if l == 0 {
                            n.quadrants
                        } else {
                            1 << (((x >> (l - 1)) & 1) | (((z >> (l - 1)) & 1) << 1))
                        };
                        if n.quadrants & q != 0 {
                            assert_eq!(drawn[(z * nx + x) as usize], u8::MAX, "overlap");
                            drawn[(z * nx + x) as usize] = l as u8;
                        }
                    }
                }
            }
            let origin = t.heightfield().unwrap().origin();
            let frustum = Frustum::from_view_projection(cam.view_projection(origin));
            let mut brute = Vec::new();
            let vis = brute_force_leaf_sse(
                tree,
                &frustum,
                cam.local_position(origin),
                cam.pixel_scale(),
                max_err,
                &mut brute,
            );
            assert_eq!(vis, brute.iter().filter(|&&l| l != u8::MAX).count());
            for (i, (&b, &d)) in brute.iter().zip(&drawn).enumerate() {
                if b != u8::MAX {
                    assert!(
                        d <= b,
                        "leaf ({}, {}): brute level {b}, drawn at {d} (MAX: not drawn)",
                        i as u32 % nx,
                        i as u32 / nx
                    );
                    if d == b {
                        same += 1;
                    } else {
                        finer += 1;
                    }
                }
            }
        }
    }
    assert!(
        same > 10 * finer,
        "{same} leaves at the brute level, {finer} finer"
    );
}

#[test]
fn geometric_error_matches_brute_force() {
    for t in terrains() {
        let tree = t.tree();
        for id in tree.nodes() {
            let e = tree.error(id) as f64;
            let b = brute_error(&t, id);
            assert!(
                (e - b).abs() <= 1e-3 * (1.0 + b),
                "{id:?}: {e} vs brute {b}"
            );
        }
        tree.validate(&t.heightfield().unwrap()).unwrap();
    }
}

#[test]
fn selection_is_deterministic() {
    let mut rng = SplitMix64::new(15);
    let a = terrain(200, 150, 21, 16);
    let b = terrain(200, 150, 21, 16);
    assert_eq!(*a.heightfield().unwrap(), *b.heightfield().unwrap());
    for _ in 0..20 {
        let cam = random_camera(&a, &mut rng);
        // Budgets that bind and that do not, interleaved through one reused output.
        for s in [
            LodSettings::default(),
            LodSettings::sse(1.0, 500),
            LodSettings::sse(0.5, 40),
        ] {
            let x = a.select(&cam, &s).unwrap();
            let y = b.select(&cam, &s).unwrap();
            assert_eq!(x, y);
            // Reusing the output buffer gives the same result.
            let mut z = y.clone();
            a.select_into(&cam, &s, &mut z).unwrap();
            assert_eq!(x, z);
            let bits = |s: &LodSelection| {
                s.nodes
                    .iter()
                    .map(|n| {
                        (
                            n.id,
                            n.quadrants,
                            n.pixel_error.to_bits(),
                            n.min_height.to_bits(),
                        )
                    })
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&x), bits(&z));
        }
    }
}

#[test]
fn far_origin_selects_like_origin() {
    // Terrain and camera shifted by 10^6 m select the same nodes.
    let mut rng = SplitMix64::new(16);
    let t0 = terrain(129, 129, 31, 8);
    let mut hf = t0.heightfield().unwrap().clone();
    let shift = DVec3::new(1.0e6, 0.0, -1.0e6);
    hf.set_origin(shift).unwrap();
    let t1 = Terrain::new(hf, 8).unwrap();
    for _ in 0..20 {
        let cam0 = random_camera(&t0, &mut rng);
        let mut cam1 = cam0;
        cam1.position += shift;
        for s in [LodSettings::default(), LodSettings::sse(1.0, 300)] {
            let a = t0.select(&cam0, &s).unwrap();
            let b = t1.select(&cam1, &s).unwrap();
            assert_eq!(a, b);
        }
    }
}

#[test]
fn bad_cameras_and_settings_are_errors() {
    let t = terrain(65, 65, 1, 8);
    let mut c = Camera::default();
    c.position.x = f64::NAN;
    assert!(t.select(&c, &LodSettings::default()).is_err());
    let c = Camera {
        orientation: glam::Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
        ..Camera::default()
    };
    assert!(t.select(&c, &LodSettings::default()).is_err());
    let mut c = Camera::default();
    c.viewport.x = 0;
    assert!(t.select(&c, &LodSettings::default()).is_err());
    let c = Camera {
        near: 0.0,
        ..Camera::default()
    };
    assert!(t.select(&c, &LodSettings::default()).is_err());
    let c = Camera::default();
    for s in [
        LodSettings {
            lod_ratio: 1.0,
            ..Default::default()
        },
        LodSettings {
            lod_ratio: f32::NAN,
            ..Default::default()
        },
        LodSettings {
            morph_fraction: 0.0,
            ..Default::default()
        },
        LodSettings {
            view_distance: Some(-1.0),
            ..Default::default()
        },
        LodSettings::sse(f32::NAN, 10),
        LodSettings::sse(-1.0, 10),
    ] {
        assert!(t.select(&c, &s).is_err(), "{s:?} accepted");
    }
}

#[test]
fn leaf_sizes_are_checked() {
    let hf = terrane::heightfield::Heightfield::flat(10, 10, 0.0).unwrap();
    for bad in [0, 1, 3, 12, 512] {
        assert!(
            Terrain::new(hf.clone(), bad).is_err(),
            "leaf size {bad} accepted"
        );
    }
    // 9 cells: leaf 2 needs nodes of 2, 4, 8, 16 cells; leaf 4: 4, 8, 16; leaf 256: one.
    for (ok, levels) in [(2, 4), (4, 3), (256, 1)] {
        let t = Terrain::new(hf.clone(), ok).unwrap();
        assert_eq!(t.tree().levels(), levels);
        t.tree().validate(&t.heightfield().unwrap()).unwrap();
    }
}

#[test]
fn camera_inside_node_forces_refinement() {
    // A camera in the middle of the terrain, just above the ground: SSE must refine the
    // nodes around it to leaves (their error is infinite in pixels).
    let t = terrain(257, 257, 3, 8);
    let hf = t.heightfield().unwrap();
    let (ex, ez) = hf.extent();
    let h = hf.height_bilinear(ex / 2.0, ez / 2.0);
    let cam = Camera::from_yaw_pitch(
        DVec3::new(ex as f64 / 2.0, h as f64 + 2.0, ez as f64 / 2.0),
        0.3,
        -0.2,
    );
    let sel = t.select(&cam, &LodSettings::sse(1.0, u32::MAX)).unwrap();
    let eye = local_cam(&t, &cam);
    for n in &sel.nodes {
        if t.tree().node_aabb(n.id).contains_point(eye) {
            assert!(n.id.level == 0 || t.tree().error(n.id) == 0.0);
        }
    }
}

#[test]
fn random_cameras_exercise_the_selection() {
    // Guard against a test suite that passes because nothing is ever selected.
    let mut rng = SplitMix64::new(11);
    let (mut nonempty, mut multi_level, mut partial, mut culled) = (0, 0, 0, 0);
    for t in terrains() {
        for _ in 0..150 {
            let cam = random_camera(&t, &mut rng);
            let sel = t.select(&cam, &LodSettings::default()).unwrap();
            nonempty += (!sel.nodes.is_empty()) as u32;
            multi_level += (sel
                .stats
                .selected_per_level
                .iter()
                .filter(|&&c| c > 0)
                .count()
                > 1) as u32;
            partial += sel.nodes.iter().any(|n| n.quadrants != 15) as u32;
            culled += (sel.stats.culled > 0) as u32;
        }
    }
    eprintln!(
        "nonempty {nonempty} multi-level {multi_level} partial {partial} culled {culled} of 200"
    );
    assert!(nonempty > 60 && multi_level > 20 && partial > 20 && culled > 20);
}
