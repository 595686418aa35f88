//! Heightfield construction, sampling, generation and every loader's bad-input path.

use glam::DVec3;
use std::io::Write;
use terrane::heightfield::{GenerateParams, Heightfield, HeightfieldError, ImportOptions};

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("terrane-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn png_bytes<P: image::Pixel<Subpixel = S> + image::PixelWithColorType, S: image::Primitive>(
    w: u32,
    h: u32,
    f: impl Fn(u32, u32) -> P,
) -> Vec<u8>
where
    [S]: image::EncodableLayout,
{
    let img = image::ImageBuffer::from_fn(w, h, f);
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
        .unwrap();
    out
}

fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in data {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

#[test]
fn sizes_and_values_are_checked() {
    assert!(matches!(
        Heightfield::flat(1, 5, 0.0),
        Err(HeightfieldError::TooSmall { .. })
    ));
    assert!(matches!(
        Heightfield::flat(0, 0, 0.0),
        Err(HeightfieldError::TooSmall { .. })
    ));
    assert!(matches!(
        Heightfield::new(3, 3, 1.0, DVec3::ZERO, vec![0.0; 8]),
        Err(HeightfieldError::SizeMismatch { .. })
    ));
    let mut v = vec![0.0; 9];
    v[4] = f32::NAN;
    assert!(matches!(
        Heightfield::new(3, 3, 1.0, DVec3::ZERO, v),
        Err(HeightfieldError::NonFinite {
            index: 4,
            x: 1,
            z: 1
        })
    ));
    for s in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        assert!(Heightfield::new(2, 2, s, DVec3::ZERO, vec![0.0; 4]).is_err());
    }
    assert!(Heightfield::new(2, 2, 1.0, DVec3::new(f64::NAN, 0.0, 0.0), vec![0.0; 4]).is_err());
}

#[test]
fn sampling() {
    // h = 2x + 3z (in samples), spacing 0.5 m.
    let (w, d) = (5u32, 4u32);
    let heights = (0..d)
        .flat_map(|z| (0..w).map(move |x| 2.0 * x as f32 + 3.0 * z as f32))
        .collect();
    let hf = Heightfield::new(w, d, 0.5, DVec3::new(100.0, 10.0, -50.0), heights).unwrap();
    assert_eq!(hf.get(4, 3), 17.0);
    assert_eq!(hf.try_get(5, 0), None);
    // Bilinear and triangulated surfaces are exact on a plane.
    for (x, z) in [
        (0.0, 0.0),
        (0.3, 0.9),
        (1.99, 1.49),
        (2.0, 1.5),
        (0.75, 0.25),
    ] {
        let expect = 2.0 * x / 0.5 + 3.0 * z / 0.5;
        assert!((hf.height_bilinear(x, z) - expect).abs() < 1e-4);
        assert!((hf.height_triangulated(x, z) - expect).abs() < 1e-4);
    }
    // Clamped outside the grid; NaN in, NaN out.
    assert_eq!(hf.height_bilinear(-10.0, -10.0), 0.0);
    assert_eq!(hf.height_bilinear(100.0, 100.0), 17.0);
    assert!(hf.height_bilinear(f32::NAN, 0.0).is_nan());
    // Normal of the plane h = 4x + 6z (per metre).
    let n = hf.normal_bilinear(0.6, 0.6);
    let expect = glam::Vec3::new(-4.0, 1.0, -6.0).normalize();
    assert!((n - expect).length() < 1e-5, "{n}");
    assert!((hf.height_at_world(100.5, -49.5) - (10.0 + 4.0 * 0.5 + 6.0 * 0.5)).abs() < 1e-5);
}

#[test]
fn triangulated_surface_picks_the_documented_diagonal() {
    // One cell: corners 0, 0, 0 and h11 = 1. Diagonal (0,0)-(1,1): at (0.75, 0.25) the
    // lower-right triangle (0,0),(1,0),(1,1) gives 0.25.
    let hf = Heightfield::new(2, 2, 1.0, DVec3::ZERO, vec![0.0, 0.0, 0.0, 1.0]).unwrap();
    assert!((hf.height_triangulated(0.75, 0.25) - 0.25).abs() < 1e-6);
    assert!((hf.height_triangulated(0.25, 0.75) - 0.25).abs() < 1e-6);
    assert!((hf.height_bilinear(0.75, 0.25) - 0.1875).abs() < 1e-6);
}

#[test]
fn generation_is_deterministic_and_seeded() {
    let p = GenerateParams::new(300, 123, 42);
    let a = Heightfield::generate(&p).unwrap();
    let b = Heightfield::generate(&p).unwrap();
    assert_eq!(a, b);
    let c = Heightfield::generate(&GenerateParams { seed: 43, ..p }).unwrap();
    assert_ne!(a, c);
    let (lo, hi) = a.height_range();
    assert!(
        lo >= -1.0 && hi <= p.amplitude * 1.01 && hi - lo > 10.0,
        "{lo}..{hi}"
    );
    assert!(Heightfield::generate(&GenerateParams { width: 1, ..p }).is_err());
    assert!(Heightfield::generate(&GenerateParams {
        feature_size: 0.0,
        ..p
    })
    .is_err());
    assert!(Heightfield::generate(&GenerateParams {
        amplitude: f32::NAN,
        ..p
    })
    .is_err());
    let huge = GenerateParams {
        width: 1 << 20,
        depth: 1 << 20,
        ..p
    };
    assert!(matches!(
        Heightfield::generate(&huge),
        Err(HeightfieldError::TooLarge { .. })
    ));
}

#[test]
fn png_gray8_gray16_and_color() {
    let opts = ImportOptions {
        height_scale: Some(100.0),
        ..Default::default()
    };
    let b8 = png_bytes(7, 3, |x, z| image::Luma([(x * 30 + z) as u8]));
    let (hf, rep) = Heightfield::from_png_bytes(&b8, &opts).unwrap();
    assert_eq!((hf.width(), hf.depth()), (7, 3));
    assert_eq!(rep.format, "png-gray8");
    assert!(rep.warnings.is_empty());
    assert!((hf.get(6, 2) - 182.0 / 255.0 * 100.0).abs() < 1e-4);

    let b16 = png_bytes(4, 5, |x, z| image::Luma([(x * 10000 + z * 7) as u16]));
    let (hf, rep) = Heightfield::from_png_bytes(&b16, &opts).unwrap();
    assert_eq!(rep.format, "png-gray16");
    // Row 0 is the first PNG row, at the smallest Z.
    assert!((hf.get(3, 4) - 30028.0 / 65535.0 * 100.0).abs() < 1e-3);

    let rgb = png_bytes(3, 3, |_, _| image::Rgb([255u8, 0, 0]));
    let (hf, rep) = Heightfield::from_png_bytes(&rgb, &opts).unwrap();
    assert_eq!(rep.format, "png-color");
    assert_eq!(rep.warnings.len(), 1);
    assert!((hf.get(0, 0) - 21.26).abs() < 1e-2);
    let rgba = png_bytes(3, 3, |_, _| image::Rgba([0u8, 255, 0, 10]));
    let (hf, _) = Heightfield::from_png_bytes(&rgba, &opts).unwrap();
    assert!((hf.get(1, 1) - 71.52).abs() < 1e-2);
}

#[test]
fn png_export_roundtrip() {
    let hf = Heightfield::generate(&GenerateParams::new(33, 20, 3)).unwrap();
    let path = tmp("roundtrip.png");
    let map = hf.write_png16(&path).unwrap();
    let opts = ImportOptions {
        height_scale: Some(map.max - map.min),
        ..Default::default()
    };
    let (back, _) = Heightfield::from_png_path(&path, &opts).unwrap();
    let step = (map.max - map.min) / 65535.0;
    for (a, b) in hf.heights().iter().zip(back.heights()) {
        assert!((a - (b + map.min)).abs() <= step, "{a} vs {}", b + map.min);
    }
    // Without a height scale, the file's own mapping (its text chunk) gives the heights
    // back within one step.
    let (back, rep) = Heightfield::from_png_path(&path, &ImportOptions::default()).unwrap();
    assert_eq!(rep.mapping, Some([map.min, map.max]));
    for (a, b) in hf.heights().iter().zip(back.heights()) {
        assert!((a - b).abs() <= step, "{a} vs {b}");
    }
    // A flat field exports zeros and reimports at its height.
    let flat = Heightfield::flat(4, 4, 7.0).unwrap();
    let (bytes, m) = flat.to_png16_bytes().unwrap();
    assert_eq!((m.min, m.max), (7.0, 7.0));
    let (back, _) = Heightfield::from_png_bytes(&bytes, &ImportOptions::default()).unwrap();
    assert!(back.heights().iter().all(|&h| h == 7.0));
    // A PNG without the chunk still reads with the scale (1000 m full white).
    let img =
        image::ImageBuffer::<image::Luma<u16>, _>::from_raw(2, 2, vec![0u16, 65535, 0, 0]).unwrap();
    let mut plain = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut plain),
        image::ImageFormat::Png,
    )
    .unwrap();
    let (back, rep) = Heightfield::from_png_bytes(&plain, &ImportOptions::default()).unwrap();
    assert_eq!((rep.mapping, back.get(1, 0)), (None, 1000.0));
}

#[test]
fn png_bad_inputs() {
    let opts = ImportOptions::default();
    // Missing file.
    let e = Heightfield::from_png_path("/nonexistent/terrane.png", &opts).unwrap_err();
    assert!(matches!(e, HeightfieldError::Io { .. }), "{e}");
    // Not a PNG, empty, truncated.
    assert!(matches!(
        Heightfield::from_png_bytes(b"hello world", &opts),
        Err(HeightfieldError::Decode(_))
    ));
    assert!(matches!(
        Heightfield::from_png_bytes(&[], &opts),
        Err(HeightfieldError::Decode(_))
    ));
    let good = png_bytes(64, 64, |x, z| image::Luma([(x * 1000 + z) as u16]));
    for cut in [8, 20, 33, 60, good.len() / 2, good.len() - 13] {
        let r = Heightfield::from_png_bytes(&good[..cut], &opts);
        assert!(r.is_err(), "truncated at {cut} accepted");
    }
    // Corrupt data bytes (inside IDAT).
    let mut bad = good.clone();
    let n = bad.len();
    for b in &mut bad[n / 2..n / 2 + 16] {
        *b ^= 0x5A;
    }
    assert!(Heightfield::from_png_bytes(&bad, &opts).is_err());
    // 1-pixel-wide image.
    let thin = png_bytes(1, 10, |_, _| image::Luma([0u8]));
    assert!(matches!(
        Heightfield::from_png_bytes(&thin, &opts),
        Err(HeightfieldError::TooSmall { .. })
    ));
    // Over a configured limit.
    let small_limit = ImportOptions {
        max_samples: 100,
        ..opts
    };
    assert!(matches!(
        Heightfield::from_png_bytes(&good, &small_limit),
        Err(HeightfieldError::TooLarge { .. })
    ));
    // A header that claims 100000 x 100000 (10^10 samples) with a valid CRC: rejected
    // from the header, before any allocation.
    let mut huge = good.clone();
    huge[16..20].copy_from_slice(&100_000u32.to_be_bytes());
    huge[20..24].copy_from_slice(&100_000u32.to_be_bytes());
    let crc = crc32(&huge[12..29]);
    huge[29..33].copy_from_slice(&crc.to_be_bytes());
    let e = Heightfield::from_png_bytes(&huge, &opts).unwrap_err();
    assert!(
        matches!(
            e,
            HeightfieldError::TooLarge {
                samples: 10_000_000_000,
                ..
            }
        ),
        "{e}"
    );
    // Bad options.
    assert!(Heightfield::from_png_bytes(
        &good,
        &ImportOptions {
            spacing: 0.0,
            ..opts
        }
    )
    .is_err());
    assert!(Heightfield::from_png_bytes(
        &good,
        &ImportOptions {
            height_scale: Some(f32::NAN),
            ..opts
        }
    )
    .is_err());
}

#[test]
fn raw_u16_and_f32() {
    let opts = ImportOptions::default();
    let vals: Vec<u16> = (0..12).map(|i| i * 5000).collect();
    let bytes: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    let hf = Heightfield::from_raw_u16_bytes(&bytes, 4, 3, &opts).unwrap();
    assert!((hf.get(3, 2) - 55000.0 / 65535.0 * 1000.0).abs() < 1e-3);
    let path = tmp("a.r16");
    std::fs::write(&path, &bytes).unwrap();
    assert_eq!(
        Heightfield::from_raw_u16_path(&path, 4, 3, &opts).unwrap(),
        hf
    );

    let f: Vec<f32> = (0..6).map(|i| i as f32 * 1.5 - 2.0).collect();
    let fb: Vec<u8> = f.iter().flat_map(|v| v.to_le_bytes()).collect();
    let hf = Heightfield::from_raw_f32_bytes(&fb, 3, 2, &opts).unwrap();
    assert_eq!(hf.heights(), &f[..]);
    let path = tmp("a.f32");
    std::fs::File::create(&path)
        .unwrap()
        .write_all(&fb)
        .unwrap();
    assert_eq!(
        Heightfield::from_raw_f32_path(&path, 3, 2, &opts).unwrap(),
        hf
    );
}

#[test]
fn raw_bad_inputs() {
    let opts = ImportOptions::default();
    let fb: Vec<u8> = [1.0f32, 2.0, 3.0, 4.0]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    // Length mismatch, both ways.
    assert!(matches!(
        Heightfield::from_raw_f32_bytes(&fb[..15], 2, 2, &opts),
        Err(HeightfieldError::SizeMismatch {
            expected: 16,
            actual: 15
        })
    ));
    assert!(matches!(
        Heightfield::from_raw_f32_bytes(&fb, 3, 2, &opts),
        Err(HeightfieldError::SizeMismatch { .. })
    ));
    assert!(matches!(
        Heightfield::from_raw_u16_bytes(&fb[..7], 2, 2, &opts),
        Err(HeightfieldError::SizeMismatch { .. })
    ));
    // Zero and 1-wide sizes.
    assert!(matches!(
        Heightfield::from_raw_f32_bytes(&[], 0, 0, &opts),
        Err(HeightfieldError::TooSmall { .. })
    ));
    assert!(matches!(
        Heightfield::from_raw_u16_bytes(&fb[..8], 1, 4, &opts),
        Err(HeightfieldError::TooSmall { .. })
    ));
    // NaN and infinity.
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let mut v = fb.clone();
        v[8..12].copy_from_slice(&bad.to_le_bytes());
        assert!(matches!(
            Heightfield::from_raw_f32_bytes(&v, 2, 2, &opts),
            Err(HeightfieldError::NonFinite {
                index: 2,
                x: 0,
                z: 1
            })
        ));
    }
    // A scale that overflows finite values to infinity is caught too.
    let big = ImportOptions {
        height_scale: Some(f32::MAX),
        ..opts
    };
    assert!(matches!(
        Heightfield::from_raw_f32_bytes(&fb, 2, 2, &big),
        Err(HeightfieldError::NonFinite { .. })
    ));
    // Huge claimed size: rejected before reading (the file is tiny).
    let path = tmp("tiny.f32");
    std::fs::write(&path, &fb).unwrap();
    let e = Heightfield::from_raw_f32_path(&path, 100_000, 100_000, &opts).unwrap_err();
    assert!(matches!(e, HeightfieldError::TooLarge { .. }), "{e}");
    let e = Heightfield::from_raw_f32_path(&path, 3, 3, &opts).unwrap_err();
    assert!(
        matches!(
            e,
            HeightfieldError::SizeMismatch {
                expected: 36,
                actual: 16
            }
        ),
        "{e}"
    );
    let e = Heightfield::from_raw_u16_path("/nonexistent/x.r16", 2, 2, &opts).unwrap_err();
    assert!(matches!(e, HeightfieldError::Io { .. }));
}

#[test]
fn bundled_asset_loads_and_builds() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/hills_257.png");
    let opts = ImportOptions {
        height_scale: Some(300.0),
        spacing: 2.0,
        ..Default::default()
    };
    let (hf, rep) = Heightfield::from_png_path(path, &opts).unwrap();
    assert_eq!(rep.format, "png-gray16");
    assert_eq!((hf.width(), hf.depth()), (257, 257));
    let (lo, hi) = hf.height_range();
    assert!(lo == 0.0 && (hi - 300.0).abs() < 1e-3, "{lo}..{hi}");
    let t = terrane::terrain::Terrain::new(hf, 16).unwrap();
    t.tree().validate(&t.heightfield().unwrap()).unwrap();
}

#[test]
fn random_corruption_never_panics() {
    // Flip random bytes of a valid PNG (and of RAW inputs) many times: every result is
    // Ok or Err, never a panic, and a successful decode has the header's size.
    let good = png_bytes(40, 30, |x, z| image::Luma([(x * 1500 + z * 3) as u16]));
    let mut rng = terrane::rng::SplitMix64::new(99);
    let opts = ImportOptions::default();
    for _ in 0..400 {
        let mut b = good.clone();
        for _ in 0..rng.range_u32(1, 8) {
            let i = rng.range_u32(0, b.len() as u32 - 1) as usize;
            b[i] = rng.next_u64() as u8;
        }
        let cut = rng.range_u32(0, b.len() as u32) as usize;
        for bytes in [&b[..], &b[..cut]] {
            if let Ok((hf, _)) = Heightfield::from_png_bytes(bytes, &opts) {
                assert!(hf.width() >= 2 && hf.depth() >= 2);
                assert!(hf.heights().iter().all(|h| h.is_finite()));
            }
        }
        let raw: Vec<u8> = (0..rng.range_u32(0, 64))
            .map(|_| rng.next_u64() as u8)
            .collect();
        let (w, d) = (rng.range_u32(0, 6), rng.range_u32(0, 6));
        if let Ok(hf) = Heightfield::from_raw_f32_bytes(&raw, w, d, &opts) {
            assert!(hf.heights().iter().all(|h| h.is_finite()));
        }
        let _ = Heightfield::from_raw_u16_bytes(&raw, w, d, &opts);
    }
}

/// `Heightfield::load` / `save` pick the format by extension and round-trip each one;
/// a failed save leaves the old file byte-identical and no temporary file behind.
#[test]
fn load_and_save_by_extension() {
    use terrane::heightfield::{HeightFormat, LoadOptions};
    let dir = std::env::temp_dir().join(format!("terrane-load-save-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let hf = Heightfield::generate(&GenerateParams::new(33, 17, 3)).unwrap();
    let (lo, hi) = hf.height_range();
    let step = (hi - lo) / 65535.0;
    for (name, format, tol, raw) in [
        ("a.png", HeightFormat::Png, step, false),
        ("a.tif", HeightFormat::GeoTiff, 0.0, false),
        ("a.r16", HeightFormat::RawU16, step, true),
        ("a.f32", HeightFormat::RawF32, 0.0, true),
    ] {
        let path = dir.join(name);
        let rep = hf.save(&path).unwrap();
        assert_eq!(rep.format, format);
        assert_eq!(rep.bytes, std::fs::metadata(&path).unwrap().len());
        let mut opts = LoadOptions::default();
        if raw {
            opts.raw_size = Some((33, 17));
        }
        if let Some([a, b]) = rep.mapping {
            // Integer formats store 0..=65535 over [a, b]: scale back to metres.
            opts.height_scale = Some(b - a);
        }
        let (back, lrep) = Heightfield::load(&path, &opts).unwrap();
        assert_eq!(lrep.format, format);
        assert_eq!((back.width(), back.depth()), (33, 17));
        let offset = rep.mapping.map_or(0.0, |[a, _]| a);
        for (x, y) in hf.heights().iter().zip(back.heights()) {
            assert!(
                (x - (y + offset)).abs() <= tol * 0.51 + 1e-4,
                "{name}: {x} vs {y}"
            );
        }
    }
    // RAW without its size: an error naming the file and the flags.
    let e = Heightfield::load(dir.join("a.r16"), &LoadOptions::default()).unwrap_err();
    assert!(
        e.to_string().contains("a.r16") && e.to_string().contains("--raw-width"),
        "{e}"
    );
    // Unknown extension: names the file.
    let e = Heightfield::load(dir.join("a.bmp"), &LoadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("a.bmp"), "{e}");
    // A save that fails (the target is a non-empty folder, so the final rename fails)
    // leaves the folder's file untouched and no temporary file.
    let target = dir.join("busy.png");
    std::fs::create_dir_all(&target).unwrap();
    std::fs::write(target.join("keep"), b"old").unwrap();
    assert!(hf.save(&target).is_err());
    assert_eq!(std::fs::read(target.join("keep")).unwrap(), b"old");
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    // A save refused before writing (points are import-only) leaves the old file.
    let old = std::fs::read(dir.join("a.png")).unwrap();
    let pts = dir.join("a.png.csv");
    std::fs::write(&pts, b"keep me").unwrap();
    assert!(hf.save(&pts).is_err());
    assert_eq!(std::fs::read(&pts).unwrap(), b"keep me");
    assert_eq!(std::fs::read(dir.join("a.png")).unwrap(), old);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The data-parallel builds (generation, the quadtree's error scan, the picker's chunk
/// BLASes) give bit-identical results on one thread and on all of them.
#[test]
fn parallel_builds_match_one_thread() {
    use terrane::picking::{PickerParams, TerrainPicker};
    use terrane::terrain::Terrain;
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let many = rayon::ThreadPoolBuilder::new()
        .num_threads(4)
        .build()
        .unwrap();
    let build = |pool: &rayon::ThreadPool| {
        pool.install(|| {
            let hf = Heightfield::generate(&GenerateParams::new(193, 129, 9)).unwrap();
            let t = Terrain::new(hf.clone(), 8).unwrap();
            let p = TerrainPicker::new(&hf, PickerParams::default()).unwrap();
            (hf, t.tree().clone(), format!("{:?}", p.chunk_stats()))
        })
    };
    let (a, b) = (build(&one), build(&many));
    assert_eq!(a.0.heights(), b.0.heights());
    assert_eq!(a.1, b.1, "quadtree min/max/error");
    assert_eq!(a.2, b.2, "picker chunks");
}
