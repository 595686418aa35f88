//! Scattered points to a grid: exactness on planes, convergence on a smooth surface,
//! the convex-hull fill, bad input, and the text reader.

use terrane::heightfield::{
    read_points, Fill, Heightfield, HeightfieldError, Interpolation, PointsFormat, PointsOptions,
};
use terrane::rng::SplitMix64;

const METHODS: [Interpolation; 2] = [Interpolation::NaturalNeighbor, Interpolation::Barycentric];

/// Random points in `[0, w] × [0, d]` plus the four corners (so the hull is the box).
fn scatter(n: usize, w: f64, d: f64, seed: u64, f: impl Fn(f64, f64) -> f64) -> Vec<[f64; 3]> {
    let mut rng = SplitMix64::new(seed);
    let mut pts: Vec<[f64; 3]> = [(0.0, 0.0), (w, 0.0), (0.0, d), (w, d)]
        .iter()
        .map(|&(x, y)| [x, y, f(x, y)])
        .collect();
    for _ in 0..n {
        let (x, y) = (rng.range_f64(0.0, w), rng.range_f64(0.0, d));
        pts.push([x, y, f(x, y)]);
    }
    pts
}

/// Point coordinates of grid sample (x, z) for north-up options at origin (0, d).
fn at(hf: &Heightfield, d: f64, x: u32, z: u32) -> (f64, f64) {
    let s = hf.spacing() as f64;
    (x as f64 * s, d - z as f64 * s)
}

#[test]
fn planes_are_reproduced_exactly() {
    let plane = |x: f64, y: f64| 312.5 + 0.75 * x - 1.25 * y;
    let (w, d) = (200.0, 150.0);
    let pts = scatter(400, w, d, 1, plane);
    for m in METHODS {
        let opts = PointsOptions {
            spacing: 2.5,
            interpolation: m,
            ..PointsOptions::default()
        };
        let (hf, rep) = Heightfield::from_points(&pts, &opts).unwrap();
        assert_eq!((hf.width(), hf.depth()), (81, 61));
        assert_eq!(rep.outside_hull, 0);
        assert_eq!(rep.points_used, 404);
        assert_eq!(rep.geo_origin, [0.0, 150.0]);
        let mut worst = 0.0f64;
        for z in 0..hf.depth() {
            for x in 0..hf.width() {
                let (px, py) = at(&hf, d, x, z);
                let exact = plane(px, py) as f32;
                worst = worst.max((hf.get(x, z) - exact).abs() as f64);
            }
        }
        // Exact up to the f32 the heights are stored in (heights here are < 600 m).
        assert!(worst <= 6.1e-5, "{m:?}: {worst}");
    }
}

#[test]
fn smooth_surfaces_converge_as_points_densify() {
    let f = |x: f64, y: f64| 40.0 * (x / 37.0).sin() * (y / 23.0).cos() + 0.1 * x;
    let (w, d) = (300.0, 200.0);
    for m in METHODS {
        let mut errs = Vec::new();
        for n in [1_000, 4_000, 16_000] {
            let pts = scatter(n, w, d, 7, f);
            let opts = PointsOptions {
                spacing: 2.0,
                interpolation: m,
                ..PointsOptions::default()
            };
            let (hf, _) = Heightfield::from_points(&pts, &opts).unwrap();
            // Away from the hull boundary (20 m), where the only data along the edge are
            // the corners and the error cannot shrink.
            let mut worst = 0.0f64;
            for z in 0..hf.depth() {
                for x in 0..hf.width() {
                    let (px, py) = at(&hf, d, x, z);
                    if px < 20.0 || py < 20.0 || px > w - 20.0 || py > d - 20.0 {
                        continue;
                    }
                    worst = worst.max((hf.get(x, z) as f64 - f(px, py)).abs());
                }
            }
            errs.push(worst);
        }
        // The stated bounds (metres, for a surface of ±40 m amplitude), and each
        // 4× denser cloud at least halves the worst error (second order: ~4×).
        let bounds = [4.0, 1.2, 0.35];
        for (e, b) in errs.iter().zip(bounds) {
            assert!(*e < b, "{m:?}: errors {errs:?} vs bounds {bounds:?}");
        }
        assert!(
            errs[1] < errs[0] / 2.0 && errs[2] < errs[1] / 2.0,
            "{m:?}: {errs:?}"
        );
        eprintln!("{m:?}: worst interior errors {errs:?} m");
    }
}

#[test]
fn outside_the_hull_is_filled_and_counted() {
    // A triangle of points inside a larger grid.
    let mut pts = vec![[10.0, 10.0, 5.0], [90.0, 10.0, 5.0], [10.0, 90.0, 5.0]];
    let mut rng = SplitMix64::new(4);
    for _ in 0..200 {
        let (a, b) = (rng.range_f64(0.0, 1.0), rng.range_f64(0.0, 1.0));
        let (a, b) = if a + b > 1.0 {
            (1.0 - a, 1.0 - b)
        } else {
            (a, b)
        };
        pts.push([10.0 + 80.0 * a, 10.0 + 80.0 * b, 5.0]);
    }
    let opts = PointsOptions {
        spacing: 1.0,
        bounds: Some([0.0, 0.0, 100.0, 100.0]),
        outside: Fill::Value(-3.0),
        north_up: false,
        ..PointsOptions::default()
    };
    let (hf, rep) = Heightfield::from_points(&pts, &opts).unwrap();
    assert_eq!((hf.width(), hf.depth()), (101, 101));
    let mut filled = 0;
    for z in 0..101 {
        for x in 0..101 {
            let (px, py) = (x as f64, z as f64);
            let inside = px > 10.5 && py > 10.5 && px + py < 99.0;
            let outside = px < 9.5 || py < 9.5 || px + py > 101.0;
            let v = hf.get(x, z);
            if v == -3.0 {
                filled += 1;
                assert!(!inside, "({x}, {z}) inside the hull was filled");
            } else {
                assert_eq!(v, 5.0);
                assert!(!outside, "({x}, {z}) outside the hull was interpolated");
            }
        }
    }
    assert_eq!(rep.outside_hull, filled);
    assert!(filled > 101 * 101 / 2);
    // The nearest fill takes the hull's value; the default fill is nearest.
    let (hf, _) = Heightfield::from_points(
        &pts,
        &PointsOptions {
            outside: Fill::Nearest,
            ..opts
        },
    )
    .unwrap();
    assert!(hf.heights().iter().all(|&h| h == 5.0));
}

#[test]
fn duplicates_and_bad_values_are_counted() {
    let mut pts = scatter(50, 20.0, 20.0, 2, |x, y| x + y);
    pts.push([5.0, 5.0, 1.0]);
    pts.push([5.0, 5.0, 3.0]);
    pts.push([5.0, 5.0, 5.0]);
    pts.push([f64::NAN, 1.0, 1.0]);
    pts.push([1.0, f64::INFINITY, 1.0]);
    pts.push([1.0, 1.0, f64::NEG_INFINITY]);
    pts.push([1e300, 1.0, 1.0]);
    let opts = PointsOptions {
        bounds: Some([0.0, 0.0, 20.0, 20.0]),
        north_up: false,
        ..PointsOptions::default()
    };
    let (hf, rep) = Heightfield::from_points(&pts, &opts).unwrap();
    assert_eq!(rep.points_in, 61);
    assert_eq!(rep.non_finite_skipped, 3);
    assert_eq!(rep.far_skipped, 1);
    assert_eq!(rep.duplicates_merged, 2);
    assert_eq!(rep.points_used, 55);
    // The merged point has the mean height, and the grid passes through it.
    assert!((hf.get(5, 5) - 3.0).abs() < 1e-5, "{}", hf.get(5, 5));
}

#[test]
fn bad_point_sets_are_clear_errors() {
    let opts = PointsOptions::default();
    let no_data = |r: Result<_, HeightfieldError>| {
        assert!(
            matches!(r, Err(HeightfieldError::NoValidData(_))),
            "{:?}",
            r.map(|_| ())
        )
    };
    no_data(Heightfield::from_points(&[], &opts));
    no_data(Heightfield::from_points(
        &[[0.0, 0.0, 1.0], [1.0, 1.0, 1.0]],
        &opts,
    ));
    // Three distinct positions needed, after merging and skipping.
    no_data(Heightfield::from_points(
        &[
            [0.0, 0.0, 1.0],
            [0.0, 0.0, 2.0],
            [1.0, 3.0, 1.0],
            [f64::NAN, 0.0, 0.0],
        ],
        &opts,
    ));
    // Collinear, along an axis and diagonally.
    no_data(Heightfield::from_points(
        &[[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [5.0, 0.0, 1.0]],
        &opts,
    ));
    let diag: Vec<[f64; 3]> = (0..100).map(|i| [i as f64, 2.0 * i as f64, 0.0]).collect();
    no_data(Heightfield::from_points(&diag, &opts));
    // Nearly collinear: a diagonal with millimetre jitter has triangles but no area
    // worth a grid cell; the error says so (it used to say "every sample is NoData").
    let jitter: Vec<[f64; 3]> = (0..200)
        .map(|i| {
            let t = i as f64;
            let j = if i % 2 == 0 { 1e-3 } else { -1e-3 };
            [t * 3.0 + j, t * 2.0 - j, t]
        })
        .collect();
    match Heightfield::from_points(&jitter, &opts) {
        Err(HeightfieldError::NoValidData(m)) => {
            assert!(m.contains("nearly collinear"), "{m}")
        }
        r => panic!("expected an error, got {:?}", r.map(|_| ())),
    }
    let tri = [[0.0, 0.0, 1.0], [10.0, 0.0, 1.0], [0.0, 10.0, 1.0]];
    for spacing in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        let o = PointsOptions { spacing, ..opts };
        assert!(matches!(
            Heightfield::from_points(&tri, &o),
            Err(HeightfieldError::InvalidParameter(_))
        ));
    }
    for bounds in [
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, f64::NAN, 1.0],
        [5.0, 0.0, 1.0, 1.0],
    ] {
        let o = PointsOptions {
            bounds: Some(bounds),
            ..opts
        };
        assert!(matches!(
            Heightfield::from_points(&tri, &o),
            Err(HeightfieldError::InvalidParameter(_))
        ));
    }
    // A grid over the sample limit is refused before anything is allocated.
    let o = PointsOptions {
        spacing: 1e-6,
        ..opts
    };
    assert!(matches!(
        Heightfield::from_points(&tri, &o),
        Err(HeightfieldError::TooLarge { .. })
    ));
    let o = PointsOptions {
        spacing: 1e-30,
        bounds: Some([0.0, 0.0, 1e30, 1e30]),
        ..opts
    };
    assert!(Heightfield::from_points(&tri, &o).is_err());
}

#[test]
fn threads_do_not_change_the_result_and_orientation_is_north_up() {
    let pts = scatter(3000, 120.0, 80.0, 9, |x, y| {
        (x * 0.1).sin() * 10.0 + y * 0.5
    });
    let grid = |threads| {
        Heightfield::from_points(
            &pts,
            &PointsOptions {
                spacing: 0.7,
                threads,
                use_geo_origin: true,
                ..PointsOptions::default()
            },
        )
        .unwrap()
        .0
    };
    let a = grid(1);
    assert_eq!(a, grid(3));
    assert_eq!(a, grid(0));
    // North up: row 0 is y = 80 (the max), so heights fall towards higher rows.
    assert!(a.get(0, 0) > a.get(0, a.depth() - 1));
    assert_eq!((a.origin().x, a.origin().z), (0.0, -80.0));
}

#[test]
fn text_point_files() {
    let text = "# survey\nx,y,z\n0,0,1\n10, 0, 2\n\n0,10,3\n";
    let pts = read_points(text.as_bytes(), &PointsFormat::default()).unwrap();
    assert_eq!(
        pts,
        vec![[0.0, 0.0, 1.0], [10.0, 0.0, 2.0], [0.0, 10.0, 3.0]]
    );
    // Whitespace and semicolons; another column order (h, x, y); nan parses.
    let text = "5 1 2\n6\t3 4\n7 5 nan\n";
    let f = PointsFormat {
        columns: [1, 2, 0],
        ..PointsFormat::default()
    };
    let pts = read_points(text.as_bytes(), &f).unwrap();
    assert_eq!(pts[0], [1.0, 2.0, 5.0]);
    assert_eq!(pts[1], [3.0, 4.0, 6.0]);
    assert!(pts[2][1].is_nan());
    let pts = read_points("1;2;3\n4;5;6".as_bytes(), &PointsFormat::default()).unwrap();
    assert_eq!(pts, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    // Errors name the line.
    let line = |text: &str| match read_points(text.as_bytes(), &PointsFormat::default()) {
        Err(HeightfieldError::Parse { line, .. }) => line,
        other => panic!("{other:?}"),
    };
    assert_eq!(line("1,2,3\n4,five,6\n"), 2);
    assert_eq!(line("1,2,3\n4,5\n"), 2);
    assert_eq!(
        line("x\n"),
        1,
        "a header needs as many fields as the columns"
    );
    let few = PointsFormat {
        max_points: 2,
        ..PointsFormat::default()
    };
    assert!(read_points("1,2,3\n1,2,3\n1,2,3\n".as_bytes(), &few).is_err());
    // A file through the path API.
    let dir = std::env::temp_dir().join(format!("terrane-points-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("p.xyz");
    std::fs::write(&path, "0 0 0\n4 0 4\n0 4 4\n4 4 8\n").unwrap();
    let (hf, rep) =
        Heightfield::from_points_path(&path, &PointsFormat::default(), &PointsOptions::default())
            .unwrap();
    assert_eq!((hf.width(), hf.depth(), rep.points_used), (5, 5, 4));
    assert!(matches!(
        Heightfield::from_points_path(
            dir.join("missing.csv"),
            &PointsFormat::default(),
            &PointsOptions::default()
        ),
        Err(HeightfieldError::Io { .. })
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}
