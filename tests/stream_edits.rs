//! Edits on a streamed terrain: random brushes give the heights the in-memory terrain's
//! brushes give, on every level (overviews decimated); the quadtree's min/max follow
//! exactly and its errors never fall below an exact rebuild's; picks after an edit
//! equal the in-memory picker's on the edited heights; undo through snapshots gives
//! back the terrain; a save writes a file that reads back edited and keeps the old file
//! whole when it fails.

use glam::{DVec2, DVec3};
use std::sync::Arc;
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::picking::{PickerParams, TerrainPicker, WorldRay, DEFAULT_CHUNK_BUDGET};
use terrane::rng::SplitMix64;
use terrane::stream::{write_cog, CogOptions, HeightSource, MemorySource, TiffSourceOptions};
use terrane::terrain::{
    sidecar_path, Brush, BrushKind, EditHistory, QuadTree, StreamOptions, Terrain,
};

const TILE: u32 = 64;

fn heightfield() -> Heightfield {
    Heightfield::generate(&GenerateParams {
        spacing: 2.0,
        amplitude: 150.0,
        feature_size: 400.0,
        ..GenerateParams::new(513, 449, 4)
    })
    .unwrap()
}

fn streamed(hf: &Heightfield) -> Terrain {
    let src = Arc::new(MemorySource::new(Arc::new(hf.clone()), TILE).unwrap());
    let tree = QuadTree::build(hf, 16).unwrap();
    let opts = StreamOptions {
        leaf_size: 16,
        ..Default::default()
    };
    Terrain::from_source(src, tree, &opts).unwrap()
}

fn brush(rng: &mut SplitMix64, hf: &Heightfield, i: usize) -> Brush {
    let (ex, ez) = hf.extent();
    Brush {
        kind: match i % 4 {
            0 => BrushKind::Raise,
            1 => BrushKind::Lower,
            2 => BrushKind::Smooth,
            _ => BrushKind::Flatten {
                target: Some(rng.range_f64(0.0, 150.0) as f32),
            },
        },
        // Some brushes overhang the edges.
        center: DVec2::new(
            rng.range_f64(-0.1, 1.1) * ex as f64,
            rng.range_f64(-0.1, 1.1) * ez as f64,
        ),
        radius: rng.range_f64(3.0, 90.0) as f32,
        strength: rng.range_f64(0.1, 40.0) as f32,
    }
}

/// Every tile of every level of `t`'s edited source equals `hf`'s (decimated).
fn same_tiles(t: &Terrain, hf: &Heightfield, what: &str) {
    let want = MemorySource::new(Arc::new(hf.clone()), TILE).unwrap();
    let info = want.info().clone();
    let mut a = vec![0f32; info.tile_samples()];
    let mut b = a.clone();
    for key in info.all_keys() {
        t.edits().read_tile(key, &mut a).unwrap();
        want.read_tile(key, &mut b).unwrap();
        assert!(a == b, "{what}: tile {key:?} differs");
    }
}

/// Min/max equal the exact tree's; errors are at least the exact ones, and almost all
/// equal them.
fn tree_bounds(t: &Terrain, exact: &QuadTree, what: &str) {
    let (mut equal, mut all) = (0, 0);
    for n in exact.nodes() {
        all += 1;
        equal += (t.tree().error(n) == exact.error(n)) as u32;
        assert_eq!(t.tree().min_max(n), exact.min_max(n), "{what}: {n:?}");
        assert!(
            t.tree().error(n) >= exact.error(n),
            "{what}: {n:?} error {} below the exact {}",
            t.tree().error(n),
            exact.error(n)
        );
    }
    assert!(
        equal * 100 >= all * 95,
        "{what}: {equal} of {all} errors exact"
    );
}

#[test]
fn random_brushes_equal_the_in_memory_brushes_on_every_level() {
    let hf = heightfield();
    let mut t = streamed(&hf);
    let mut mem = Terrain::new(hf, 16).unwrap();
    let mut rng = SplitMix64::new(3);
    let mut changed = 0;
    for i in 0..40 {
        let b = brush(&mut rng, &mem.heightfield().unwrap(), i);
        let r = t.apply_brush(&b).unwrap();
        assert_eq!(r, mem.apply_brush(&b).unwrap(), "brush {i}");
        changed += r.is_some() as u32;
        if i % 8 == 7 {
            same_tiles(&t, &mem.heightfield().unwrap(), &format!("after brush {i}"));
            tree_bounds(&t, mem.tree(), &format!("after brush {i}"));
        }
    }
    assert!(changed > 20);
    assert!(t.has_unsaved_edits());
    // The pages a renderer must upload again, and the rectangles a picker follows.
    assert!(!t.take_changed_pages().is_empty());
    assert_eq!(t.take_changed_rects().len(), changed as usize);
    // A flatten to the height under the centre: the same up to its target's last bit.
    let b = Brush {
        kind: BrushKind::Flatten { target: None },
        center: DVec2::new(300.0, 400.0),
        radius: 40.0,
        strength: 0.7,
    };
    let r = t.apply_brush(&b).unwrap().unwrap();
    mem.apply_brush(&b).unwrap();
    let got = t.edits().read_rect(r).unwrap();
    for z in r.z0..=r.z1 {
        for x in r.x0..=r.x1 {
            let g = got[((z - r.z0) * (r.x1 - r.x0 + 1) + x - r.x0) as usize];
            assert!((g - mem.heightfield().unwrap().get(x, z)).abs() < 1e-3);
        }
    }
    // Bad brushes are errors, never edits.
    for bad in [f32::NAN, -1.0, 0.0] {
        let b = Brush { radius: bad, ..b };
        assert!(t.apply_brush(&b).is_err());
    }
}

#[test]
fn picks_after_edits_equal_the_in_memory_picker() {
    let hf = heightfield();
    let mut t = streamed(&hf);
    let mut mem = Terrain::new(hf, 16).unwrap();
    let params = PickerParams::default();
    let mut picker = TerrainPicker::paged(
        t.cache().source().clone(),
        t.tree(),
        params,
        DEFAULT_CHUNK_BUDGET,
    )
    .unwrap();
    let mut rng = SplitMix64::new(9);
    // Warm the chunk cache first, so stale chunks would show.
    let (ex, ez) = mem.heightfield().unwrap().extent();
    let ray = |rng: &mut SplitMix64| {
        let o = DVec3::new(
            rng.range_f64(0.0, ex as f64),
            600.0,
            rng.range_f64(0.0, ez as f64),
        );
        let target = DVec3::new(
            rng.range_f64(0.0, ex as f64),
            0.0,
            rng.range_f64(0.0, ez as f64),
        );
        WorldRay {
            origin: o,
            dir: (target - o).as_vec3(),
            t_max: f32::INFINITY,
        }
    };
    for _ in 0..200 {
        picker.closest_hit(&ray(&mut rng)).unwrap();
    }
    for i in 0..12 {
        let b = Brush {
            kind: BrushKind::Raise,
            strength: 60.0,
            ..brush(&mut rng, &mem.heightfield().unwrap(), i)
        };
        t.apply_brush(&b).unwrap();
        mem.apply_brush(&b).unwrap();
    }
    for r in t.take_changed_rects() {
        picker.update_from(&t, r).unwrap();
    }
    let mut reference = TerrainPicker::new(&mem.heightfield().unwrap(), params).unwrap();
    let mut hits = 0;
    for i in 0..400 {
        let r = ray(&mut rng);
        let a = picker.closest_hit(&r).unwrap();
        let b = reference.closest_hit(&r).unwrap();
        assert_eq!(
            a.map(|h| (h.t, h.position)),
            b.map(|h| (h.t, h.position)),
            "ray {i}"
        );
        hits += a.is_some() as u32;
    }
    assert!(hits > 300);
}

/// One undo history for both terrains: random overlapping strokes on a streamed and
/// an in-memory terrain, each recorded in its own `EditHistory`; after every undo and
/// redo the streamed tiles (all levels) equal the in-memory heights.
#[test]
fn one_history_undoes_and_redoes_strokes_on_both_terrains() {
    let hf = heightfield();
    let original = Terrain::new(hf.clone(), 16).unwrap();
    let mut t = streamed(&hf);
    let mut mem = Terrain::new(hf.clone(), 16).unwrap();
    let (mut hs, mut hm) = (EditHistory::default(), EditHistory::default());
    let mut rng = SplitMix64::new(5);
    let mut strokes = 0;
    for s in 0..4 {
        hs.begin_stroke();
        hm.begin_stroke();
        for i in 0..3 {
            let b = brush(&mut rng, &hf, s * 3 + i);
            let r = t.apply_brush_recorded(&b, &mut hs).unwrap();
            assert_eq!(r, mem.apply_brush_recorded(&b, &mut hm).unwrap());
        }
        let (a, b) = (hs.end_stroke(), hm.end_stroke());
        assert_eq!(a, b);
        strokes += a as u32;
    }
    assert!(strokes >= 2, "{strokes} strokes landed");
    assert_eq!(hs.stats().undo_depth, strokes);
    assert!(hs.stats().used_bytes > 0);
    same_tiles(&t, &mem.heightfield().unwrap(), "painted");
    for k in 0..strokes {
        assert!(t.undo(&mut hs).unwrap().is_some());
        assert!(mem.undo(&mut hm).unwrap().is_some());
        same_tiles(&t, &mem.heightfield().unwrap(), &format!("undo {k}"));
        tree_bounds(&t, mem.tree(), &format!("undo {k}"));
    }
    assert_eq!(t.undo(&mut hs).unwrap(), None, "nothing left to undo");
    same_tiles(&t, &original.heightfield().unwrap(), "all undone");
    assert!(!t.is_edited(), "every tile back to the source's");
    for k in 0..strokes {
        assert!(t.redo(&mut hs).unwrap().is_some());
        assert!(mem.redo(&mut hm).unwrap().is_some());
        same_tiles(&t, &mem.heightfield().unwrap(), &format!("redo {k}"));
        tree_bounds(&t, mem.tree(), &format!("redo {k}"));
    }
    assert_eq!(hs.stats().redo_depth, 0);
    // A new edit after an undo clears the redo stack.
    t.undo(&mut hs).unwrap();
    let b = brush(&mut rng, &hf, 99);
    t.apply_brush_recorded(&b, &mut hs).unwrap();
    assert_eq!(hs.stats().redo_depth, 0);
}

/// The byte budget holds for a streamed terrain: the oldest strokes go, the newest
/// still undo exactly.
#[test]
fn a_small_history_budget_keeps_the_newest_streamed_strokes() {
    let hf = heightfield();
    let mut t = streamed(&hf);
    let mut mem = Terrain::new(hf.clone(), 16).unwrap();
    // About two strokes' worth of 64² tiles (a few per level each).
    let tile = t.edits().info().tile_samples() * 4;
    let mut hs = EditHistory::new(tile * 12);
    let mut states = Vec::new();
    let mut rng = SplitMix64::new(11);
    for i in 0..8 {
        let b = brush(&mut rng, &hf, i);
        states.push(mem.heightfield().unwrap().clone());
        t.apply_brush_recorded(&b, &mut hs).unwrap();
        mem.apply_brush(&b).unwrap();
        let st = hs.stats();
        assert!(st.used_bytes <= st.budget_bytes, "{st:?}");
    }
    let st = hs.stats();
    assert!(st.dropped > 0 && st.undo_depth >= 1, "{st:?}");
    // Undo until nothing is left: each undo gives the terrain before its stroke. An
    // undone stroke holds what it wrote (tiles where it held "not edited"), counted
    // again, so the budget may drop older strokes on the way; it always holds.
    let mut k = 0;
    while t.undo(&mut hs).unwrap().is_some() {
        same_tiles(&t, &states[states.len() - 1 - k], &format!("undo {k}"));
        let s = hs.stats();
        assert!(s.used_bytes <= s.budget_bytes, "{s:?}");
        k += 1;
    }
    assert!(
        (1..=st.undo_depth as usize).contains(&k),
        "{k} undos of {st:?}"
    );
}

#[test]
fn a_save_writes_the_edits_and_a_failed_one_keeps_the_old_file() {
    let dir = std::env::temp_dir().join(format!("terrane-stream-edits-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("t.tif");
    let hf = heightfield();
    let src = MemorySource::new(Arc::new(hf.clone()), TILE).unwrap();
    write_cog(&src, &path, &CogOptions::default()).unwrap();
    let opts = StreamOptions {
        leaf_size: 16,
        ..Default::default()
    };
    let (mut t, rep) = Terrain::open(&path, &TiffSourceOptions::default(), &opts).unwrap();
    assert!(!rep.tree.from_sidecar);
    let mut mem = Terrain::new(hf, 16).unwrap();
    let mut rng = SplitMix64::new(8);
    for i in 0..12 {
        let b = brush(&mut rng, &mem.heightfield().unwrap(), i);
        t.apply_brush(&b).unwrap();
        mem.apply_brush(&b).unwrap();
    }
    // A save that cannot be written: an error, the file and the edits untouched.
    let old = std::fs::read(&path).unwrap();
    let bad = dir.join("missing-folder").join("t.tif");
    assert!(t.save(&bad, &CogOptions::default()).is_err());
    assert_eq!(std::fs::read(&path).unwrap(), old);
    assert!(t.has_unsaved_edits());
    // Save over the file it was opened from.
    let saved = t.save(&path, &CogOptions::default()).unwrap();
    assert!(saved.warning.is_none(), "{saved:?}");
    assert!(!t.has_unsaved_edits());
    same_tiles(&t, &mem.heightfield().unwrap(), "after the save");
    drop(t);
    let (back, rep) = Terrain::open(&path, &TiffSourceOptions::default(), &opts).unwrap();
    assert!(rep.tree.from_sidecar, "the saved quadtree is used: {rep:?}");
    same_tiles(&back, &mem.heightfield().unwrap(), "reopened");
    tree_bounds(&back, mem.tree(), "reopened");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Whether every tile of every level of the file at `path` equals `hf`'s.
fn file_holds(path: &std::path::Path, hf: &Heightfield) -> bool {
    let f = terrane::stream::TiffSource::open(path, &TiffSourceOptions::default()).unwrap();
    let want = MemorySource::new(hf, TILE).unwrap();
    let info = want.info().clone();
    assert_eq!(f.info().levels, info.levels);
    let (mut a, mut b) = (
        vec![0f32; info.tile_samples()],
        vec![0f32; info.tile_samples()],
    );
    let same = info.all_keys().all(|key| {
        f.read_tile(key, &mut a).unwrap();
        want.read_tile(key, &mut b).unwrap();
        a == b
    });
    same
}

/// Every tile of the file is followed by GDAL's trailer (its last 4 bytes again).
fn trailers_hold(path: &std::path::Path) -> bool {
    let f = terrane::stream::TiffSource::open(path, &TiffSourceOptions::default()).unwrap();
    let layout = f.in_place_layout().expect("Terrane's uncompressed layout");
    assert!(layout.trailer);
    let len = f.info().tile_samples() * 4;
    let bytes = std::fs::read(path).unwrap();
    layout.offsets.iter().flatten().all(|&o| {
        let end = o as usize + len;
        bytes[end - 4..end] == bytes[end..end + 4]
    })
}

/// A file and its sidecar, written once: the terrain before any edit.
fn pristine(dir: &std::path::Path, hf: &Heightfield) -> std::path::PathBuf {
    let path = dir.join("pristine.tif");
    let src = MemorySource::new(hf, TILE).unwrap();
    write_cog(&src, &path, &CogOptions::default()).unwrap();
    let opts = StreamOptions {
        leaf_size: 16,
        ..Default::default()
    };
    Terrain::open(&path, &TiffSourceOptions::default(), &opts).unwrap();
    path
}

fn copy_with_sidecar(from: &std::path::Path, to: &std::path::Path) {
    std::fs::copy(from, to).unwrap();
    std::fs::copy(sidecar_path(from), sidecar_path(to)).unwrap();
    let _ = std::fs::remove_file(terrane::stream::journal_path(to));
}

/// Saving over the opened file writes only the changed tiles, in place; a save after
/// an undo past the last save writes the source's samples back.
#[test]
fn saves_over_the_opened_file_write_only_the_changed_tiles() {
    let dir = std::env::temp_dir().join(format!("terrane-in-place-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let hf = heightfield();
    let path = dir.join("t.tif");
    copy_with_sidecar(&pristine(&dir, &hf), &path);
    let opts = StreamOptions {
        leaf_size: 16,
        ..Default::default()
    };
    let (mut t, _) = Terrain::open(&path, &TiffSourceOptions::default(), &opts).unwrap();
    let mut history = EditHistory::default();
    let mut mem = Terrain::new(hf.clone(), 16).unwrap();
    let b = Brush {
        kind: BrushKind::Raise,
        center: DVec2::new(300.0, 200.0),
        radius: 30.0,
        strength: 5.0,
    };
    t.apply_brush_recorded(&b, &mut history).unwrap().unwrap();
    mem.apply_brush(&b).unwrap();
    let rep = t.save(&path, &CogOptions::default()).unwrap();
    assert!(rep.in_place, "{rep:?}");
    let total: u64 = t.edits().info().all_keys().count() as u64;
    assert!(
        rep.cog.tiles >= 1 && rep.cog.tiles < total / 4,
        "{} of {total}",
        rep.cog.tiles
    );
    assert!(file_holds(&path, &mem.heightfield().unwrap()));
    assert!(trailers_hold(&path));
    // Nothing changed since: nothing written.
    assert_eq!(t.save(&path, &CogOptions::default()).unwrap().cog.tiles, 0);
    // Undo past the save, save again: the file is the source again.
    t.undo(&mut history).unwrap().unwrap();
    same_tiles(&t, &hf, "undone");
    let rep = t.save(&path, &CogOptions::default()).unwrap();
    assert!(rep.in_place && rep.cog.tiles >= 1);
    assert!(file_holds(&path, &hf));
    drop(t);
    let (back, rep) = Terrain::open(&path, &TiffSourceOptions::default(), &opts).unwrap();
    assert!(rep.tree.from_sidecar, "{rep:?}");
    tree_bounds(&back, &QuadTree::build(&hf, 16).unwrap(), "reopened");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// An in-place save killed at every step (the journal torn, each tile write torn,
/// after the file is synced, after the sidecar is written) and the file reopened each
/// time: the old terrain when the journal was not whole, else the new one, on every
/// tile of every level; and the quadtree opened with it is that terrain's.
#[test]
fn an_in_place_save_killed_at_any_step_leaves_the_old_or_the_new_terrain() {
    let dir = std::env::temp_dir().join(format!("terrane-kill-save-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let hf = heightfield();
    let clean = pristine(&dir, &hf);
    let opts = StreamOptions {
        leaf_size: 16,
        ..Default::default()
    };
    let mut rng = SplitMix64::new(31);
    let brushes: Vec<Brush> = (0..3).map(|i| brush(&mut rng, &hf, i)).collect();
    let mut mem = Terrain::new(hf.clone(), 16).unwrap();
    for b in &brushes {
        mem.apply_brush(b).unwrap();
    }
    let edited = mem.heightfield().unwrap().clone();
    let path = dir.join("t.tif");
    let edit = |path: &std::path::Path| {
        let (mut t, _) = Terrain::open(path, &TiffSourceOptions::default(), &opts).unwrap();
        for b in &brushes {
            t.apply_brush(b).unwrap();
        }
        t
    };
    // How many tile writes the save makes.
    copy_with_sidecar(&clean, &path);
    let writes = edit(&path)
        .save(&path, &CogOptions::default())
        .unwrap()
        .cog
        .tiles as usize;
    assert!(writes >= 3, "{writes}");
    for step in 0..=writes + 2 {
        copy_with_sidecar(&clean, &path);
        let mut t = edit(&path);
        assert!(t
            .save_crashing(&path, terrane::stream::CrashAt(step))
            .is_err());
        drop(t);
        let want = if step == 0 { &hf } else { &edited };
        let (back, rep) = Terrain::open(&path, &TiffSourceOptions::default(), &opts).unwrap();
        assert!(file_holds(&path, want), "step {step}");
        assert!(
            !terrane::stream::journal_path(&path).exists(),
            "step {step}"
        );
        if step > 0 {
            assert!(
                !rep.tree.from_sidecar,
                "step {step}: the sidecar may be either's"
            );
        }
        tree_bounds(
            &back,
            &QuadTree::build(want, 16).unwrap(),
            &format!("step {step}"),
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A whole-file save prepared with `whole_save` writes the terrain as it was then, on
/// another thread, while the terrain goes on being edited: the file holds the first
/// stroke only, its sidecar matches it, and the terrain stays unsaved.
#[test]
fn a_whole_save_on_a_worker_writes_the_terrain_as_it_was() {
    let dir = std::env::temp_dir().join(format!("terrane-whole-save-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let hf = heightfield();
    let mut t = streamed(&hf);
    let mut mem = Terrain::new(hf.clone(), 16).unwrap();
    let b = |x: f64, z: f64| Brush {
        kind: BrushKind::Raise,
        center: DVec2::new(x, z),
        radius: 30.0,
        strength: 5.0,
    };
    t.apply_brush(&b(300.0, 200.0)).unwrap();
    mem.apply_brush(&b(300.0, 200.0)).unwrap();
    let out = dir.join("out.tif");
    let job = t.whole_save(&out, &CogOptions::default());
    assert_eq!(job.path(), out.as_path());
    let worker = std::thread::spawn(move || job.run());
    // Edited while the worker writes: not in the file.
    t.apply_brush(&b(600.0, 500.0)).unwrap();
    let rep = worker.join().unwrap().unwrap();
    assert!(!rep.in_place && rep.cog.tiles > 0, "{rep:?}");
    t.saved_whole(&out, true);
    assert!(t.has_unsaved_edits());
    assert!(
        file_holds(&out, &mem.heightfield().unwrap()),
        "the file is the first stroke"
    );
    let (back, orep) = Terrain::open(
        &out,
        &TiffSourceOptions::default(),
        &StreamOptions {
            leaf_size: 16,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(orep.tree.from_sidecar, "{orep:?}");
    tree_bounds(&back, mem.tree(), "the saved sidecar");
    std::fs::remove_dir_all(&dir).unwrap();
}
