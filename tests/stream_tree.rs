//! The quadtree of a streamed terrain: built band by band from a source, it equals the
//! in-memory build bit for bit (both passes exercised: small bands force the second);
//! its sidecar loads when it matches the source and is rebuilt when the source changes
//! or the sidecar is damaged.

use std::sync::Arc;
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::rng::SplitMix64;
use terrane::stream::{write_cog, CogOptions, MemorySource, TiffSource, TiffSourceOptions};
use terrane::terrain::{
    open_tree, sidecar_path, LodMode, LodSelection, LodSettings, QuadTree, SourceBuildOptions,
    Terrain,
};

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("terrane-tree-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn noisy(w: u32, d: u32, seed: u64) -> Heightfield {
    let mut rng = SplitMix64::new(seed);
    let h = (0..w * d).map(|_| rng.range_f32(-50.0, 400.0)).collect();
    Heightfield::new(w, d, 1.5, glam::DVec3::ZERO, h).unwrap()
}

#[test]
fn streamed_build_equals_in_memory_build() {
    let mut rng = SplitMix64::new(77);
    for case in 0..14 {
        let w = rng.range_u32(2, 700);
        let d = rng.range_u32(2, 700);
        let leaf = [2, 4, 8, 16, 32, 64][case % 6];
        let tile = [16, 32, 64, 128][case % 4];
        let hf = if case % 2 == 0 {
            noisy(w, d, case as u64)
        } else {
            Heightfield::generate(&GenerateParams::new(w, d, case as u64)).unwrap()
        };
        let Ok(mem) = QuadTree::build(&hf, leaf) else {
            continue;
        };
        let src = MemorySource::new(Arc::new(hf.clone()), tile).unwrap();
        for max_band_bytes in [1, 40_000, u64::MAX / 4] {
            let (t, stats) =
                QuadTree::build_from_source(&src, leaf, &SourceBuildOptions { max_band_bytes })
                    .unwrap();
            assert!(
                t == mem,
                "{w}x{d} leaf {leaf} tile {tile} band {} passes {}",
                stats.band_rows,
                stats.passes
            );
            t.validate(&hf).unwrap();
            if max_band_bytes == 1
                && mem.levels() > 1
                && (1 << (mem.levels() - 1)) > stats.band_rows
            {
                assert_eq!(stats.passes, 2, "{w}x{d} leaf {leaf}");
            }
        }
    }
}

#[test]
fn built_from_a_cog_file_too() {
    let hf = Heightfield::generate(&GenerateParams::new(1500, 900, 3)).unwrap();
    let path = tmp("tree.tif");
    write_cog(
        &MemorySource::new(Arc::new(hf.clone()), 256).unwrap(),
        &path,
        &CogOptions::default(),
    )
    .unwrap();
    let src = TiffSource::open(&path, &TiffSourceOptions::default()).unwrap();
    let opts = SourceBuildOptions {
        max_band_bytes: 200_000,
    };
    let (t, stats) = QuadTree::build_from_source(&src, 32, &opts).unwrap();
    assert_eq!(
        stats.passes, 2,
        "a 32-row band leaves level 6 (64-row cells) for the second pass"
    );
    assert!(t == QuadTree::build(&hf, 32).unwrap());

    // The selection from the tree alone equals the in-memory terrain's.
    let terrain = Terrain::new(hf, 32).unwrap();
    let mut rng = SplitMix64::new(4);
    for i in 0..20 {
        let cam = terrane::Camera::look_at(
            glam::DVec3::new(
                rng.range_f64(-200.0, 1700.0),
                rng.range_f64(50.0, 900.0),
                rng.range_f64(-200.0, 1100.0),
            ),
            glam::DVec3::new(rng.range_f64(0.0, 1500.0), 0.0, rng.range_f64(0.0, 900.0)),
            glam::Vec3::Y,
        );
        let settings = LodSettings {
            mode: if i % 2 == 0 {
                LodMode::Ranges
            } else {
                LodMode::ScreenSpaceError
            },
            ..LodSettings::default()
        };
        let a = terrain.select(&cam, &settings).unwrap();
        let mut b = LodSelection::default();
        t.select_into(glam::DVec3::ZERO, &cam, &settings, &mut b)
            .unwrap();
        assert_eq!(a.nodes, b.nodes);
    }
}

#[test]
fn sidecar_is_used_when_it_matches_and_rebuilt_otherwise() {
    let path = tmp("side.tif");
    let hf = noisy(400, 300, 8);
    let write = |hf: &Heightfield| {
        write_cog(
            &MemorySource::new(Arc::new(hf.clone()), 64).unwrap(),
            &path,
            &CogOptions::default(),
        )
        .unwrap()
    };
    write(&hf);
    let open = || {
        let src = TiffSource::open(&path, &TiffSourceOptions::default()).unwrap();
        open_tree(&path, &src, 16, &SourceBuildOptions::default()).unwrap()
    };
    let _ = std::fs::remove_file(sidecar_path(&path));
    let (t1, r1) = open();
    assert!(!r1.from_sidecar && r1.build.is_some() && r1.warnings.is_empty());
    assert!(sidecar_path(&path).exists());
    let (t2, r2) = open();
    assert!(r2.from_sidecar, "{r2:?}");
    assert!(t1 == t2);
    assert!(t2 == QuadTree::build(&hf, 16).unwrap());

    // Damaged sidecars: a flipped byte, a truncated file, garbage.
    let good = std::fs::read(sidecar_path(&path)).unwrap();
    for (what, bytes) in [
        ("checksum", {
            let mut b = good.clone();
            let n = b.len() / 2;
            b[n] ^= 0x40;
            b
        }),
        ("bytes", good[..good.len() - 10].to_vec()),
        ("not a Terrane", b"hello".to_vec()),
    ] {
        std::fs::write(sidecar_path(&path), &bytes).unwrap();
        let (t, r) = open();
        assert!(!r.from_sidecar);
        assert!(
            r.warnings
                .iter()
                .any(|w| w.contains(what) || w.contains("damaged")),
            "{what}: {:?}",
            r.warnings
        );
        assert!(t == t1);
        assert!(open().1.from_sidecar, "rewritten after the rebuild");
    }

    // The source changes (other heights, other size): stale, rebuilt.
    std::thread::sleep(std::time::Duration::from_millis(20));
    let hf2 = noisy(400, 300, 9);
    write(&hf2);
    let (t3, r3) = open();
    assert!(!r3.from_sidecar);
    assert!(
        r3.warnings.iter().any(|w| w.contains("another source")),
        "{:?}",
        r3.warnings
    );
    assert!(t3 == QuadTree::build(&hf2, 16).unwrap());
    // Another leaf size does not reuse it either.
    let src = TiffSource::open(&path, &TiffSourceOptions::default()).unwrap();
    let (t4, r4) = open_tree(&path, &src, 32, &SourceBuildOptions::default()).unwrap();
    assert!(!r4.from_sidecar);
    assert!(t4 == QuadTree::build(&hf2, 32).unwrap());
}
