//! The benchmarks' own correctness checks on small instances, in `cargo test`: `bench
//! pick`'s comparison with the f64 reference (both directions, `t` and triangles) and
//! `bench sprites`' comparison of both broadphases with the brute-force pair set; `bench
//! edit`'s two terrains ending with the same heights.

use terrane::bench::{run_pick_bench, run_sprites_bench};
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::picking::PickerParams;

#[test]
fn pick_bench_agrees_with_the_reference_both_ways() {
    let hf = Heightfield::generate(&GenerateParams {
        amplitude: 80.0,
        feature_size: 90.0,
        ..GenerateParams::new(129, 129, 4)
    })
    .unwrap();
    let r = run_pick_bench(&hf, PickerParams::default(), 3000, 3000, 9).unwrap();
    assert_eq!(r.checked, 3000);
    assert_eq!(
        (
            r.misses_vs_reference,
            r.extra_hits_vs_reference,
            r.t_mismatches,
            r.triangle_mismatches
        ),
        (0, 0, 0, 0),
        "{r:?}"
    );
}

#[test]
fn sprites_bench_backends_equal_brute_force() {
    let r = run_sprites_bench(1500, 4, 3, true).unwrap();
    assert_eq!(r.backends_agree, Some(true));
    assert!(r.pairs_per_frame > 0.0);
    let r = run_sprites_bench(300, 2, 3, false).unwrap();
    assert_eq!(r.backends_agree, None, "no check, no claim");
}

/// `bench edit` applies the same brushes to the in-memory terrain and to the same
/// heights held as a resident streamed terrain, and checks both end with the same
/// heights (an error otherwise); both timings are taken.
#[test]
fn bench_edit_runs_both_terrains_to_the_same_heights() {
    let hf = terrane::heightfield::Heightfield::generate(
        &terrane::heightfield::GenerateParams::new(257, 257, 4),
    )
    .unwrap();
    let mut t = terrane::terrain::Terrain::new(hf, 16).unwrap();
    let r = terrane::bench::run_edit_bench(&mut t, 12.0, 40, 7).unwrap();
    assert_eq!(r.edits, 40);
    assert!(r.edit_us.median > 0.0 && r.paged_us.median > 0.0, "{r:?}");
    assert!(r.paged_over_resident.is_finite() && r.paged_over_resident > 0.0);
}
