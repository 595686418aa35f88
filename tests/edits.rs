//! Brush edits update the quadtree exactly as a rebuild from scratch would.

mod common;
use common::*;
use glam::DVec2;
use terrane::rng::SplitMix64;
use terrane::terrain::{Brush, BrushKind, QuadTree, Terrain};

fn assert_same_as_rebuild(t: &Terrain) {
    let fresh = QuadTree::build(&t.heightfield().unwrap(), t.tree().leaf_size()).unwrap();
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
        let (ex, ez) = t.heightfield().unwrap().extent();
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
            let before = t.heightfield().unwrap().clone();
            let r = t.apply_brush(&b).unwrap();
            // Samples outside the returned rectangle are untouched.
            let hf = t.heightfield().unwrap();
            for z in 0..hf.depth() {
                for x in 0..hf.width() {
                    let inside =
                        r.is_some_and(|r| x >= r.x0 && x <= r.x1 && z >= r.z0 && z <= r.z1);
                    if !inside {
                        assert_eq!(hf.get(x, z), before.get(x, z));
                    }
                }
            }
            t.tree().validate(&t.heightfield().unwrap()).unwrap();
            assert_same_as_rebuild(&t);
        }
    }
}

#[test]
fn raise_changes_heights_and_bounds() {
    let mut t = terrain(65, 65, 1, 8);
    let c = DVec2::new(48.0, 48.0);
    let h0 = t.heightfield().unwrap().height_at_world(c.x, c.y);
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
    let h1 = t.heightfield().unwrap().height_at_world(c.x, c.y);
    assert!((h1 - h0 - 5.0).abs() < 0.5, "{h0} -> {h1}");
    let root = t.tree().root();
    assert!(t.tree().min_max(root)[1] >= t.heightfield().unwrap().height_range().1);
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
    assert!(t
        .heightfield()
        .unwrap()
        .heights()
        .iter()
        .all(|h| h.is_finite()));
    t.tree().validate(&t.heightfield().unwrap()).unwrap();
}

/// A random brush over (and a little beyond) the terrain.
fn random_brush(rng: &mut SplitMix64, ex: f32, ez: f32, i: u32) -> Brush {
    let kind = match i % 4 {
        0 => BrushKind::Raise,
        1 => BrushKind::Lower,
        2 => BrushKind::Flatten { target: None },
        _ => BrushKind::Smooth,
    };
    Brush {
        kind,
        center: DVec2::new(
            rng.range_f64(-10.0, ex as f64 + 10.0),
            rng.range_f64(-10.0, ez as f64 + 10.0),
        ),
        radius: rng.range_f32(0.5, 25.0),
        strength: rng.range_f32(0.0, 20.0),
    }
}

/// Strokes of overlapping brushes, undone one by one, give back each earlier terrain
/// bit for bit (heights and quadtree); redone, the edited ones; a new edit clears the
/// redo stack; the picker follows undo exactly.
#[test]
fn undo_and_redo_restore_every_stroke_exactly() {
    use terrane::picking::{PickerParams, TerrainPicker};
    use terrane::terrain::EditHistory;
    let mut rng = SplitMix64::new(41);
    let mut t = terrain(97, 81, 7, 8);
    let (ex, ez) = t.heightfield().unwrap().extent();
    let mut picker =
        TerrainPicker::new(&t.heightfield().unwrap(), PickerParams::default()).unwrap();
    let mut h = EditHistory::default();
    let mut states = vec![t.heightfield().unwrap().heights().to_vec()];
    for s in 0..12u32 {
        h.begin_stroke();
        for i in 0..(1 + s % 7) {
            if let Some(r) = t
                .apply_brush_recorded(&random_brush(&mut rng, ex, ez, i + s), &mut h)
                .unwrap()
            {
                picker.update(&t.heightfield().unwrap(), r).unwrap();
            }
        }
        h.end_stroke();
        states.push(t.heightfield().unwrap().heights().to_vec());
    }
    let recorded = h.stats().undo_depth as usize;
    assert!(recorded >= 10, "{:?}", h.stats());
    for k in (states.len() - recorded..states.len()).rev() {
        assert_eq!(t.heightfield().unwrap().heights(), &states[k][..]);
        if let Some(r) = t.undo(&mut h).unwrap() {
            picker.update(&t.heightfield().unwrap(), r).unwrap();
        }
        assert_eq!(
            t.heightfield().unwrap().heights(),
            &states[k - 1][..],
            "undo to state {}",
            k - 1
        );
        t.tree().validate(&t.heightfield().unwrap()).unwrap();
        assert_same_as_rebuild(&t);
    }
    // The picker, updated by the undone rectangles, equals one built afresh.
    let mut fresh = TerrainPicker::new(&t.heightfield().unwrap(), PickerParams::default()).unwrap();
    for _ in 0..300 {
        let ray = terrane::picking::WorldRay {
            origin: glam::DVec3::new(
                rng.range_f64(0.0, ex as f64),
                400.0,
                rng.range_f64(0.0, ez as f64),
            ),
            dir: glam::Vec3::new(rng.range_f32(-0.3, 0.3), -1.0, rng.range_f32(-0.3, 0.3)),
            t_max: 1e4,
        };
        assert_eq!(
            picker.closest_hit(&ray).unwrap(),
            fresh.closest_hit(&ray).unwrap()
        );
    }
    assert!(t.undo(&mut h).unwrap().is_none(), "everything was undone");
    // Redo walks forward again.
    let base = states.len() - recorded - 1;
    for (k, state) in states.iter().enumerate().skip(base + 1).take(3) {
        t.redo(&mut h).unwrap();
        assert_eq!(
            t.heightfield().unwrap().heights(),
            &state[..],
            "redo to state {k}"
        );
        assert_same_as_rebuild(&t);
    }
    // A new edit drops what could still be redone.
    let b = Brush {
        kind: BrushKind::Raise,
        center: DVec2::new(ex as f64 * 0.5, ez as f64 * 0.5),
        radius: 10.0,
        strength: 3.0,
    };
    t.apply_brush_recorded(&b, &mut h).unwrap();
    assert_eq!(h.stats().redo_depth, 0);
    assert!(t.redo(&mut h).unwrap().is_none());
    t.undo(&mut h).unwrap();
    assert_eq!(t.heightfield().unwrap().heights(), &states[base + 3][..]);
}

/// A small budget keeps only the newest strokes; what is kept still undoes exactly.
#[test]
fn history_budget_drops_the_oldest_strokes() {
    use terrane::terrain::EditHistory;
    let mut rng = SplitMix64::new(3);
    let mut t = terrain(65, 65, 1, 8);
    let (ex, ez) = t.heightfield().unwrap().extent();
    let mut h = EditHistory::new(64 << 10);
    let mut states = vec![t.heightfield().unwrap().heights().to_vec()];
    for s in 0..40u32 {
        h.begin_stroke();
        for i in 0..3 {
            t.apply_brush_recorded(&random_brush(&mut rng, ex, ez, i + s), &mut h)
                .unwrap();
        }
        h.end_stroke();
        states.push(t.heightfield().unwrap().heights().to_vec());
        let st = h.stats();
        assert!(st.used_bytes <= st.budget_bytes, "{st:?}");
    }
    let st = h.stats();
    assert!(st.dropped > 0 && st.undo_depth > 0, "{st:?}");
    for k in (states.len() - st.undo_depth as usize..states.len()).rev() {
        t.undo(&mut h).unwrap();
        assert_eq!(t.heightfield().unwrap().heights(), &states[k - 1][..]);
    }
    assert!(t.undo(&mut h).unwrap().is_none());
}
