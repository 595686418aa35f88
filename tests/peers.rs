//! The peer comparisons' work checks on small instances (feature `peers`; `.ci/run`
//! runs `cargo test --features peers --test peers`): every picking peer hits what the
//! picker hits, every broadphase finds the brute-force pair count, and a peer that
//! disagrees is reported as an error.

use terrane::bench::peers::{
    hit_tolerance, obvhs_rays, run_pick_peers, run_sprite_peers, terrain_soup, Broccoli, BvhCrate,
    ObvhsBvh2, ObvhsCwBvh, ObvhsPreset, Parry2d, ParryHeightField, PeersError, Rstar,
    TerraneBroadphase, TerraneSoup,
};
use terrane::bench::{pick_rays, SpriteScene};
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::picking::{reference_hit, PickerParams, TerrainPicker};

fn terrain() -> Heightfield {
    Heightfield::generate(&GenerateParams {
        amplitude: 80.0,
        feature_size: 60.0,
        ..GenerateParams::new(97, 129, 5)
    })
    .unwrap()
}

#[test]
fn every_picking_peer_hits_what_the_picker_hits() {
    let hf = terrain();
    let mut rays = pick_rays(&hf, 4000, 3);
    // Every 8th ray turned upwards (a miss), every 8th from beside the terrain just
    // above its highest point, descending at 1 to 7 % (grazing the relief; hits or
    // misses). Not from below the surface: the picker's triangles are two-sided and
    // parry3d's heightfield cast finds no hit from underneath. parry3d gets only the
    // rays from above: 0.31 misses about 1 in 20 of the rays from beside, which enter
    // its box through a side face (when the entry point rounds to just outside the
    // grid, it starts the walk from a corner cell picked by the signs of the ray's
    // origin, which is the likely cause).
    let (_, hi) = hf.height_range();
    for (i, r) in rays.iter_mut().enumerate() {
        if i % 8 == 0 {
            r.dir = -r.dir;
        } else if i % 8 == 1 {
            r.origin.x = -50.0;
            r.origin.y = hi as f64 + 1.0;
            r.dir.y = -0.01 * (1 + i % 7) as f32 * r.dir.length();
            r.dir.x = r.dir.x.abs() + 1.0;
        }
    }
    let mut picker = TerrainPicker::new(&hf, PickerParams::default()).unwrap();
    let mut n_hit = 0u64;
    // The count peers are held to is the picker's, and the picker agrees with the f64
    // reference ray by ray.
    for r in &rays {
        let hit = picker.closest_hit(r).unwrap().is_some();
        let reference = reference_hit(&hf, r.origin, r.dir.as_dvec3(), r.t_max as f64);
        assert_eq!(reference.is_some(), hit);
        n_hit += hit as u64;
    }
    assert!(
        n_hit > 3000 && n_hit < 3600,
        "a mix of hits and misses: {n_hit}"
    );
    let soup = terrain_soup(&hf);
    assert_eq!(soup.len(), 96 * 128 * 2);
    let orays = obvhs_rays(&rays);
    let tol = hit_tolerance(rays.len());
    let blas = TerraneSoup::build(&soup);
    let mut counts = vec![
        ("terrane_blas", blas.hits(&TerraneSoup::rays(&rays))),
        (
            "bvh_1t",
            BvhCrate::build(&soup, false).hits(&BvhCrate::rays(&rays)),
        ),
        (
            "bvh_par",
            BvhCrate::build(&soup, true).hits(&BvhCrate::rays(&rays)),
        ),
    ];
    for p in ObvhsPreset::ALL {
        counts.push((p.name(), ObvhsCwBvh::build(&soup, p).hits(&orays)));
        counts.push((p.name(), ObvhsBvh2::build(&soup, p).hits(&orays)));
    }
    let parry = ParryHeightField::new(&hf);
    let above: Vec<_> = (0..rays.len())
        .filter(|i| i % 8 != 1)
        .map(|i| rays[i])
        .collect();
    let above_hits = above
        .iter()
        .filter(|r| picker.closest_hit(r).unwrap().is_some())
        .count() as u64;
    let got = parry.hits(&parry.rays(&above));
    assert!(
        got.abs_diff(above_hits) <= tol,
        "parry3d: {got} hits, picker {above_hits}"
    );
    for (name, got) in counts {
        assert!(
            got.abs_diff(n_hit) <= tol,
            "{name}: {got} hits, picker {n_hit}"
        );
    }
}

#[test]
fn bvh_crate_early_exit_returns_the_closest_hit() {
    let hf = terrain();
    let rays = pick_rays(&hf, 2000, 8);
    let mut picker = TerrainPicker::new(&hf, PickerParams::default()).unwrap();
    let bv = BvhCrate::build(&terrain_soup(&hf), false);
    let mut compared = 0;
    for (wr, br) in rays.iter().zip(BvhCrate::rays(&rays)) {
        let (Some(h), Some(d)) = (picker.closest_hit(wr).unwrap(), bv.closest(&br)) else {
            continue;
        };
        // bvh normalises the direction, so its distance is t·|dir|.
        let want = h.t * wr.dir.length();
        assert!(
            (d - want).abs() <= 1e-3 * want.max(1.0),
            "bvh distance {d}, picker {want}"
        );
        compared += 1;
    }
    assert!(compared > 1500, "{compared}");
}

#[test]
fn pick_peers_report_checks_and_ratios() {
    let hf = terrain();
    let r = run_pick_peers(&hf, 1500, 2, ObvhsPreset::Fastest, 4).unwrap();
    assert_eq!(r.rounds, 2);
    assert_eq!(r.hits.len(), 6);
    for (name, &h) in &r.hits {
        assert!(h.abs_diff(r.terrane_hits) <= r.hit_tolerance, "{name}");
    }
    for key in ["obvhs_cwbvh", "obvhs_bvh2", "bvh", "parry3d_heightfield"] {
        let p = r.peers[key];
        assert_eq!(p.rounds, 2);
        assert!(
            p.ratio_min > 0.0 && p.ratio_min <= p.ratio_median && p.ratio_median <= p.ratio_max
        );
    }
    assert_eq!(r.soup_peers.len(), 3);
    let json = serde_json::to_value(&r).unwrap();
    assert!(json["peers"]["obvhs_cwbvh"]["ratio_median"].is_f64());
    assert!(matches!(
        run_pick_peers(&hf, 10, 0, ObvhsPreset::Fastest, 4),
        Err(PeersError::Params(_))
    ));
}

fn brute_pairs(s: &SpriteScene) -> u64 {
    let boxes: Vec<_> = (0..s.centers.len()).map(|i| s.aabb(i)).collect();
    let mut n = 0;
    for i in 0..boxes.len() {
        for j in i + 1..boxes.len() {
            n += boxes[i].overlaps(&boxes[j]) as u64;
        }
    }
    n
}

#[test]
fn every_broadphase_finds_the_brute_force_pair_count() {
    for count in [700, 2500] {
        let mut s = SpriteScene::new(count, 6);
        let mut hash = TerraneBroadphase::hash(&s);
        let mut quad = TerraneBroadphase::quadtree(&s);
        let mut broccoli = Broccoli::new(count);
        let mut parry = Parry2d::new(&s);
        for frame in 0..4 {
            s.step();
            let want = brute_pairs(&s);
            assert!(want > 0);
            let got = [
                hash.frame(&s),
                quad.frame(&s),
                broccoli.frame(&s),
                Rstar.frame(&s),
                parry.frame(&s),
            ];
            assert_eq!(got, [want; 5], "{count} boxes, frame {frame}");
        }
    }
}

#[test]
fn sprite_peers_report_checks_every_frame() {
    let r = run_sprite_peers(1200, 3, 2, 5).unwrap();
    assert_eq!((r.rounds, r.frames_per_round), (2, 3));
    assert_eq!(
        r.peers.keys().copied().collect::<Vec<_>>(),
        ["broccoli", "parry2d", "rstar"]
    );
    assert!(r.pairs_per_frame > 0.0);
    assert_eq!(r.terrane_quadtree.rounds, 2);
    assert!(matches!(
        run_sprite_peers(0, 3, 2, 5),
        Err(PeersError::Params(_))
    ));
}
