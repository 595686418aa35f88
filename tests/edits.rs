//! Brush edits update the quadtree exactly as a rebuild from scratch would.

mod common;
use common::*;
use glam::DVec2;
use terrane::rng::SplitMix64;
use terrane::terrain::{Brush, BrushKind, QuadTree, Terrain};

fn assert_same_as_rebuild(t: &Terrain) {
    let fresh = QuadTree::build(t.heightfield(), t.tree().leaf_size()).unwrap();
    let tree = t.tree();
    for id in tree.nodes() {
        assert_eq!(tree.min_max(id), fresh.min_max(id), "{id:?} min/max");
        assert_eq!(tree.error(id), fresh.error(id), "{id:?} error");
    }
}

#[test]
fn brushes_update_like_a_rebuild() {
    let mut rng = SplitMix64::new(5);
    // Small brushes inside big coarse cells exercise the changed-samples-only path,
    // lowering brushes on the maximum the whole-node rescan.
    for (w, d, leaf) in [(97, 61, 8), (130, 129, 16), (33, 200, 4), (150, 90, 2)] {
        let mut t = terrain(w, d, rng.next_u64(), leaf);
        let (ex, ez) = t.heightfield().extent();
        for i in 0..150 {
            let kind = match i % 5 {
                0 => BrushKind::Raise,
                1 => BrushKind::Lower,
                2 => BrushKind::Flatten { target: None },
                3 => BrushKind::Flatten {
                    target: Some(rng.range_f32(-10.0, 100.0)),
                },
                _ => BrushKind::Smooth,
            };
            let b = Brush {
                kind,
                center: DVec2::new(
                    rng.range_f64(-20.0, ex as f64 + 20.0),
                    rng.range_f64(-20.0, ez as f64 + 20.0),
                ),
                radius: if i % 3 == 0 {
                    rng.range_f32(0.5, 4.0)
                } else {
                    rng.range_f32(0.5, 40.0)
                },
                strength: rng.range_f32(0.0, 30.0),
            };
            let before = t.heightfield().clone();
            let r = t.apply_brush(&b).unwrap();
            // Samples outside the returned rectangle are untouched.
            let hf = t.heightfield();
            for z in 0..hf.depth() {
                for x in 0..hf.width() {
                    let inside =
                        r.is_some_and(|r| x >= r.x0 && x <= r.x1 && z >= r.z0 && z <= r.z1);
                    if !inside {
                        assert_eq!(hf.get(x, z), before.get(x, z));
                    }
                }
            }
            t.tree().validate(t.heightfield()).unwrap();
            assert_same_as_rebuild(&t);
        }
    }
}

#[test]
fn raise_changes_heights_and_bounds() {
    let mut t = terrain(65, 65, 1, 8);
    let c = DVec2::new(48.0, 48.0);
    let h0 = t.heightfield().height_at_world(c.x, c.y);
    let r = t
        .apply_brush(&Brush {
            kind: BrushKind::Raise,
            center: c,
            radius: 10.0,
            strength: 5.0,
        })
        .unwrap()
        .expect("brush inside the terrain");
    assert!(r.x0 <= 32 && r.x1 >= 32);
    let h1 = t.heightfield().height_at_world(c.x, c.y);
    assert!((h1 - h0 - 5.0).abs() < 0.5, "{h0} -> {h1}");
    let root = t.tree().root();
    assert!(t.tree().min_max(root)[1] >= t.heightfield().height_range().1);
}

#[test]
fn brush_outside_or_invalid() {
    let mut t = terrain(65, 65, 1, 8);
    let b = Brush {
        kind: BrushKind::Raise,
        center: DVec2::new(-500.0, 0.0),
        radius: 10.0,
        strength: 1.0,
    };
    assert_eq!(t.apply_brush(&b).unwrap(), None);
    for b in [
        Brush {
            center: DVec2::new(f64::NAN, 0.0),
            ..b
        },
        Brush { radius: 0.0, ..b },
        Brush {
            radius: f32::INFINITY,
            ..b
        },
        Brush {
            strength: -1.0,
            ..b
        },
        Brush {
            strength: f32::NAN,
            ..b
        },
        Brush {
            kind: BrushKind::Flatten {
                target: Some(f32::INFINITY),
            },
            ..b
        },
    ] {
        assert!(t.apply_brush(&b).is_err(), "{b:?} accepted");
    }
    // Repeated huge raises stay finite.
    let big = Brush {
        kind: BrushKind::Raise,
        center: DVec2::new(32.0, 32.0),
        radius: 5.0,
        strength: 1.0e6,
    };
    for _ in 0..3 {
        t.apply_brush(&big).unwrap();
    }
    assert!(t.heightfield().heights().iter().all(|h| h.is_finite()));
    t.tree().validate(t.heightfield()).unwrap();
}
