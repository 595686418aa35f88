//! Frustum extraction and box classification against an f64 corner-by-corner reference.

use glam::{DVec3, Mat4, Vec3};
use terrane::math::{Aabb3, Containment, Frustum};
use terrane::rng::SplitMix64;
use terrane::Camera;

#[test]
fn classification_is_conservative_and_inside_is_true() {
    let mut rng = SplitMix64::new(3);
    let (mut outside, mut inside, mut crossing) = (0, 0, 0);
    for _ in 0..300 {
        let pos = DVec3::new(
            rng.range_f64(-500.0, 500.0),
            rng.range_f64(-50.0, 300.0),
            rng.range_f64(-500.0, 500.0),
        );
        let mut cam =
            Camera::from_yaw_pitch(pos, rng.range_f32(0.0, 6.3), rng.range_f32(-1.5, 1.5));
        cam.fov_y = rng.range_f32(0.2, 2.0);
        cam.near = rng.range_f32(0.05, 2.0);
        cam.far = rng.range_f32(10.0, 5000.0);
        let vp = cam.view_projection(DVec3::ZERO);
        let f = Frustum::from_view_projection(vp);
        let m = vp.as_dmat4();
        for _ in 0..200 {
            let c = Vec3::new(
                rng.range_f32(-800.0, 800.0),
                rng.range_f32(-100.0, 400.0),
                rng.range_f32(-800.0, 800.0),
            );
            let h = Vec3::new(
                rng.range_f32(0.0, 60.0),
                rng.range_f32(0.0, 60.0),
                rng.range_f32(0.0, 60.0),
            );
            let b = Aabb3::new(c - h, c + h);
            // Reference in f64 on the 8 corners, clip space: inside when -w<=x,y<=w, 0<=z<=w.
            let corners: Vec<_> = (0..8)
                .map(|i| {
                    let p = DVec3::new(
                        if i & 1 == 0 { b.min.x } else { b.max.x } as f64,
                        if i & 2 == 0 { b.min.y } else { b.max.y } as f64,
                        if i & 4 == 0 { b.min.z } else { b.max.z } as f64,
                    );
                    m * p.extend(1.0)
                })
                .collect();
            let planes: [fn(&glam::DVec4) -> f64; 6] = [
                |p| p.w + p.x,
                |p| p.w - p.x,
                |p| p.w + p.y,
                |p| p.w - p.y,
                |p| p.z,
                |p| p.w - p.z,
            ];
            let all_out_of_one = planes.iter().any(|pl| corners.iter().all(|c| pl(c) < 0.0));
            let all_in = planes
                .iter()
                .all(|pl| corners.iter().all(|c| pl(c) >= -1e-3));
            match f.classify(&b) {
                Containment::Outside => {
                    outside += 1;
                    assert!(
                        all_out_of_one,
                        "box {b:?} reported outside but is not outside a plane"
                    );
                }
                Containment::Inside => {
                    inside += 1;
                    assert!(all_in, "box {b:?} reported inside but a corner is out");
                }
                // Crossing is always a safe answer (the box gets refined or drawn).
                Containment::Intersecting => crossing += 1,
            }
        }
    }
    assert!(
        outside > 1000 && inside > 100 && crossing > 1000,
        "{outside} {inside} {crossing}"
    );
}

#[test]
fn corners_lie_on_their_planes() {
    let cam = Camera::look_at(
        DVec3::new(10.0, 20.0, 30.0),
        DVec3::new(0.0, 0.0, 0.0),
        Vec3::Y,
    );
    let vp: Mat4 = cam.view_projection(DVec3::ZERO);
    let f = Frustum::from_view_projection(vp);
    for c in Frustum::corners(vp) {
        // Each corner is on three planes and inside the others.
        let d: Vec<f32> = f.planes.iter().map(|p| p.signed_distance(c)).collect();
        assert!(d.iter().all(|&x| x > -1e-2 * (1.0 + c.length())), "{d:?}");
        assert_eq!(
            d.iter()
                .filter(|x| x.abs() < 1e-2 * (1.0 + c.length()))
                .count(),
            3,
            "{d:?}"
        );
    }
    // The camera looks at the origin: a small box there is inside.
    assert_eq!(
        f.classify(&Aabb3::new(Vec3::splat(-0.5), Vec3::splat(0.5))),
        Containment::Inside
    );
    // Behind the camera: outside.
    assert_eq!(
        f.classify(&Aabb3::new(
            Vec3::new(19.0, 39.0, 59.0),
            Vec3::new(21.0, 41.0, 61.0)
        )),
        Containment::Outside
    );
}

/// The four-box SIMD test gives, lane by lane, exactly the scalar test's result: the
/// same boxes outside and the same crossing masks, for every plane mask.
#[test]
fn four_box_classification_equals_the_scalar_test() {
    use glam::Vec4;
    let mut rng = SplitMix64::new(8);
    let mut seen = [0usize; 3];
    for _ in 0..200 {
        let pos = DVec3::new(
            rng.range_f64(-500.0, 500.0),
            rng.range_f64(-50.0, 300.0),
            rng.range_f64(-500.0, 500.0),
        );
        let mut cam =
            Camera::from_yaw_pitch(pos, rng.range_f32(0.0, 6.3), rng.range_f32(-1.5, 1.5));
        cam.far = rng.range_f32(10.0, 5000.0);
        let f = Frustum::from_view_projection(cam.view_projection(DVec3::ZERO));
        for _ in 0..100 {
            let boxes: Vec<Aabb3> = (0..4)
                .map(|_| {
                    let c = Vec3::new(
                        rng.range_f32(-800.0, 800.0),
                        rng.range_f32(-100.0, 400.0),
                        rng.range_f32(-800.0, 800.0),
                    );
                    // Some flat boxes (a terrain node with one height) and some large.
                    let h = Vec3::new(
                        rng.range_f32(0.0, 300.0),
                        if rng.range_f32(0.0, 1.0) < 0.2 {
                            0.0
                        } else {
                            rng.range_f32(0.0, 60.0)
                        },
                        rng.range_f32(0.0, 300.0),
                    );
                    Aabb3::new(c - h, c + h)
                })
                .collect();
            let lane = |a: usize, hi: bool| {
                Vec4::from_array([0, 1, 2, 3].map(|k| {
                    if hi {
                        boxes[k].max[a]
                    } else {
                        boxes[k].min[a]
                    }
                }))
            };
            let lo = [lane(0, false), lane(1, false), lane(2, false)];
            let hi = [lane(0, true), lane(1, true), lane(2, true)];
            let mask = (rng.next_u64() % 64) as u8;
            let (outside, masks) = f.classify4_masked(lo, hi, mask);
            for (k, b) in boxes.iter().enumerate() {
                let (c, m) = f.classify_masked(b, mask);
                assert_eq!(outside & (1 << k) != 0, c == Containment::Outside, "{b:?}");
                if c != Containment::Outside {
                    assert_eq!(masks[k], m, "{b:?} mask {mask:#b}");
                }
                seen[c as usize] += 1;
            }
        }
    }
    assert!(
        seen.iter().all(|&n| n > 1000),
        "every outcome exercised: {seen:?}"
    );
}
