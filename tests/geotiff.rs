//! GeoTIFF import on files the tests write themselves: strips through the `tiff`
//! encoder (every compression it writes), tiles through a small hand-written TIFF
//! writer (which also makes the broken files).

use std::io::Cursor;
use terrane::heightfield::{Fill, GeoRef, GeoTiffOptions, Heightfield, HeightfieldError};
use terrane::stream::{HeightSource, MemorySource, TiffSource, TiffSourceOptions};
use tiff::encoder::{colortype, Compression, DeflateLevel, TiffEncoder};
use tiff::tags::Tag;

/// GeoKey directory: projected (1024 = 1), PixelIsArea (1025 = 1), EPSG 32633, metres.
const PROJECTED_KEYS: [u16; 20] = [
    1, 1, 0, 4, 1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, 32633, 3076, 0, 1, 9001,
];

struct Geo<'a> {
    scale: Option<[f64; 3]>,
    tie: Option<[f64; 6]>,
    keys: Option<&'a [u16]>,
    nodata: Option<&'a str>,
}

const NO_GEO: Geo<'static> = Geo {
    scale: None,
    tie: None,
    keys: None,
    nodata: None,
};

fn utm<'a>(nodata: Option<&'a str>) -> Geo<'a> {
    Geo {
        scale: Some([30.0, 30.0, 0.0]),
        tie: Some([0.0, 0.0, 0.0, 500_000.0, 4_600_000.0, 0.0]),
        keys: Some(&PROJECTED_KEYS),
        nodata,
    }
}

/// A striped GeoTIFF from the `tiff` encoder.
fn encode<C: colortype::ColorType>(
    w: u32,
    h: u32,
    data: &[C::Inner],
    compression: Compression,
    geo: &Geo,
) -> Vec<u8>
where
    [C::Inner]: tiff::encoder::TiffValue,
{
    let mut buf = Cursor::new(Vec::new());
    {
        let mut enc = TiffEncoder::new(&mut buf)
            .unwrap()
            .with_compression(compression);
        let mut img = enc.new_image::<C>(w, h).unwrap();
        img.rows_per_strip(3).unwrap();
        let e = img.encoder();
        if let Some(s) = geo.scale {
            e.write_tag(Tag::ModelPixelScaleTag, &s[..]).unwrap();
        }
        if let Some(t) = geo.tie {
            e.write_tag(Tag::ModelTiepointTag, &t[..]).unwrap();
        }
        if let Some(k) = geo.keys {
            e.write_tag(Tag::GeoKeyDirectoryTag, k).unwrap();
        }
        if let Some(n) = geo.nodata {
            e.write_tag(Tag::GdalNodata, n).unwrap();
        }
        img.write_data(data).unwrap();
    }
    buf.into_inner()
}

/// A minimal little-endian TIFF writer: entries are (tag, type, count, payload bytes);
/// `blobs` are written first and their offsets passed to `entries`.
fn handmade(
    blobs: &[Vec<u8>],
    entries: impl FnOnce(&[u32]) -> Vec<(u16, u16, u32, Vec<u8>)>,
) -> Vec<u8> {
    let mut out = b"II*\0\0\0\0\0".to_vec();
    let mut offsets = Vec::new();
    for b in blobs {
        offsets.push(out.len() as u32);
        out.extend_from_slice(b);
        if out.len() % 2 == 1 {
            out.push(0);
        }
    }
    let mut es = entries(&offsets);
    es.sort_by_key(|e| e.0);
    let ifd = out.len() as u32;
    out[4..8].copy_from_slice(&ifd.to_le_bytes());
    let mut extra_at = ifd + 2 + 12 * es.len() as u32 + 4;
    let mut extra = Vec::new();
    out.extend_from_slice(&(es.len() as u16).to_le_bytes());
    for (tag, ty, count, payload) in &es {
        out.extend_from_slice(&tag.to_le_bytes());
        out.extend_from_slice(&ty.to_le_bytes());
        out.extend_from_slice(&count.to_le_bytes());
        if payload.len() <= 4 {
            let mut v = payload.clone();
            v.resize(4, 0);
            out.extend_from_slice(&v);
        } else {
            out.extend_from_slice(&extra_at.to_le_bytes());
            extra.extend_from_slice(payload);
            if payload.len() % 2 == 1 {
                extra.push(0);
            }
            extra_at = ifd + 2 + 12 * es.len() as u32 + 4 + extra.len() as u32;
        }
    }
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&extra);
    out
}

const SHORT: u16 = 3;
const LONG: u16 = 4;

fn short(tag: u16, v: u16) -> (u16, u16, u32, Vec<u8>) {
    (tag, SHORT, 1, v.to_le_bytes().to_vec())
}
fn long(tag: u16, v: u32) -> (u16, u16, u32, Vec<u8>) {
    (tag, LONG, 1, v.to_le_bytes().to_vec())
}
fn longs(tag: u16, v: &[u32]) -> (u16, u16, u32, Vec<u8>) {
    (
        tag,
        LONG,
        v.len() as u32,
        v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    )
}

/// A tiled single-band f32 TIFF (uncompressed), tiles of `t × t` (partial tiles at the
/// right and bottom edges padded, as the format requires).
fn tiled_f32(w: u32, h: u32, t: u32, data: &[f32]) -> Vec<u8> {
    let (tx, ty) = (w.div_ceil(t), h.div_ceil(t));
    let mut blobs = Vec::new();
    for j in 0..ty {
        for i in 0..tx {
            let mut tile = Vec::new();
            for y in 0..t {
                for x in 0..t {
                    let (gx, gy) = (i * t + x, j * t + y);
                    let v = if gx < w && gy < h {
                        data[(gy * w + gx) as usize]
                    } else {
                        0.0
                    };
                    tile.extend_from_slice(&v.to_le_bytes());
                }
            }
            blobs.push(tile);
        }
    }
    let counts = vec![t * t * 4; blobs.len()];
    handmade(&blobs, |offs| {
        vec![
            long(256, w),
            long(257, h),
            short(258, 32),
            short(259, 1),
            short(262, 1),
            short(277, 1),
            long(322, t),
            long(323, t),
            longs(324, offs),
            longs(325, &counts),
            short(339, 3),
        ]
    })
}

fn terrain(w: u32, h: u32) -> Vec<f32> {
    (0..w * h)
        .map(|i| {
            let (x, z) = ((i % w) as f32, (i / w) as f32);
            100.0 + 20.0 * (x * 0.37).sin() + 7.0 * (z * 0.21).cos() + 0.5 * x - 0.25 * z
        })
        .collect()
}

#[test]
fn int16_dem_with_georeferencing_and_nodata() {
    let (w, h) = (37, 29);
    let mut src: Vec<i16> = terrain(w, h).iter().map(|v| v.round() as i16).collect();
    let holes = [5usize, 6, 7, 40, 41, 200, 1000, (w * h - 1) as usize];
    for &i in &holes {
        src[i] = -32768;
    }
    let bytes =
        encode::<colortype::GrayI16>(w, h, &src, Compression::Uncompressed, &utm(Some("-32768")));
    let (hf, rep) = Heightfield::from_geotiff_bytes(&bytes, &GeoTiffOptions::default()).unwrap();
    assert_eq!((hf.width(), hf.depth()), (w, h));
    assert_eq!(rep.format, "geotiff-i16");
    assert_eq!(rep.layout, "strips");
    assert_eq!(rep.compression, "none");
    assert_eq!(hf.spacing(), 30.0);
    assert_eq!(rep.pixel_size, Some([30.0, 30.0]));
    // PixelIsArea: sample (0, 0)'s centre is half a pixel in from the tiepoint corner.
    assert_eq!(rep.geo_origin, Some([500_015.0, 4_599_985.0]));
    let crs = rep.crs.unwrap();
    assert_eq!(
        (crs.model_type, crs.epsg, crs.pixel_is_point),
        (Some(1), Some(32633), false)
    );
    assert_eq!(rep.nodata_value, Some(-32768.0));
    assert_eq!(rep.nodata_filled, holes.len() as u64);
    for (i, &v) in src.iter().enumerate() {
        let got = hf.heights()[i];
        if v != -32768 {
            assert_eq!(got, v as f32, "sample {i}");
            continue;
        }
        // A filled sample (push–pull) is a blend of the valid samples around it: within
        // the range of the valid samples within 8 of it.
        let (x, z) = ((i as u32 % w) as i64, (i as u32 / w) as i64);
        let near: Vec<f32> = (0..src.len())
            .filter(|&j| src[j] != -32768)
            .filter(|&j| {
                let (a, b) = ((j as u32 % w) as i64, (j as u32 / w) as i64);
                (a - x).abs() <= 8 && (b - z).abs() <= 8
            })
            .map(|j| src[j] as f32)
            .collect();
        let lo = near.iter().copied().fold(f32::INFINITY, f32::min);
        let hi = near.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        assert!(
            got >= lo && got <= hi,
            "sample {i}: filled with {got}, outside its valid neighbours' {lo}..{hi}"
        );
    }
    // A constant fill, and the geographic origin used as the world origin.
    let opts = GeoTiffOptions {
        fill: Fill::Value(-1.0),
        use_geo_origin: true,
        ..GeoTiffOptions::default()
    };
    let (hf, rep) = Heightfield::from_geotiff_bytes(&bytes, &opts).unwrap();
    assert!(rep.warnings.is_empty(), "{:?}", rep.warnings);
    assert_eq!(hf.origin().x, 500_015.0);
    assert_eq!(hf.origin().z, -4_599_985.0);
    for &i in &holes {
        assert_eq!(hf.heights()[i], -1.0);
    }
}

#[test]
fn every_sample_type_and_compression_reads_back() {
    let (w, h) = (23, 17);
    let t = terrain(w, h);
    let u16s: Vec<u16> = t.iter().map(|v| (v * 100.0) as u16).collect();
    let i32s: Vec<i32> = t.iter().map(|v| (v * -1000.0) as i32).collect();
    let u8s: Vec<u8> = t.iter().map(|v| *v as u8).collect();
    let f64s: Vec<f64> = t.iter().map(|v| *v as f64 * 1.5).collect();
    let comps = || {
        [
            Compression::Uncompressed,
            Compression::Lzw,
            Compression::Deflate(DeflateLevel::Balanced),
            Compression::Packbits,
        ]
    };
    let names = ["none", "lzw", "deflate", "packbits"];
    let opts = GeoTiffOptions::default();
    for (c, name) in comps().into_iter().zip(names) {
        let read = |bytes: Vec<u8>| Heightfield::from_geotiff_bytes(&bytes, &opts).unwrap();
        let (hf, rep) = read(encode::<colortype::Gray32Float>(w, h, &t, c, &NO_GEO));
        assert_eq!(
            (rep.format.as_str(), rep.compression.as_str()),
            ("geotiff-f32", name)
        );
        assert_eq!(hf.heights(), &t[..]);
        // No georeferencing: spacing 1, no origin.
        assert_eq!((hf.spacing(), rep.geo_origin, rep.crs), (1.0, None, None));
        let (hf, _) = read(encode::<colortype::Gray16>(w, h, &u16s, c, &NO_GEO));
        assert!(hf.heights().iter().zip(&u16s).all(|(a, b)| *a == *b as f32));
        let (hf, rep) = read(encode::<colortype::GrayI32>(w, h, &i32s, c, &NO_GEO));
        assert_eq!(rep.format, "geotiff-i32");
        assert!(hf.heights().iter().zip(&i32s).all(|(a, b)| *a == *b as f32));
        let (hf, _) = read(encode::<colortype::Gray8>(w, h, &u8s, c, &NO_GEO));
        assert!(hf.heights().iter().zip(&u8s).all(|(a, b)| *a == *b as f32));
        let (hf, _) = read(encode::<colortype::Gray64Float>(w, h, &f64s, c, &NO_GEO));
        assert!(hf.heights().iter().zip(&f64s).all(|(a, b)| *a == *b as f32));
    }
}

#[test]
fn tiles_read_like_strips() {
    for (w, h, t) in [(40, 33, 16), (16, 16, 16), (5, 70, 16), (100, 3, 32)] {
        let src = terrain(w, h);
        let (hf, rep) =
            Heightfield::from_geotiff_bytes(&tiled_f32(w, h, t, &src), &GeoTiffOptions::default())
                .unwrap();
        assert_eq!(rep.layout, "tiles");
        assert_eq!((hf.width(), hf.depth()), (w, h));
        assert_eq!(hf.heights(), &src[..], "{w}x{h} tiles {t}");
    }
}

#[test]
fn float_nan_is_nodata_and_units_convert() {
    let (w, h) = (12, 10);
    let mut src = terrain(w, h);
    src[13] = f32::NAN;
    src[14] = -9999.0;
    // Vertical units in feet (VerticalUnitsGeoKey 4099 = 9002).
    let keys = [1u16, 1, 0, 2, 1024, 0, 1, 1, 4099, 0, 1, 9002];
    let geo = Geo {
        scale: Some([10.0, 10.0, 0.0]),
        tie: None,
        keys: Some(&keys),
        nodata: Some("-9999"),
    };
    let bytes = encode::<colortype::Gray32Float>(w, h, &src, Compression::Lzw, &geo);
    let (hf, rep) = Heightfield::from_geotiff_bytes(&bytes, &GeoTiffOptions::default()).unwrap();
    assert_eq!(rep.nodata_filled, 2);
    assert_eq!(rep.height_scale, 0.3048);
    assert_eq!(
        rep.geo_origin, None,
        "pixel size but no tiepoint: no origin"
    );
    assert_eq!(hf.spacing(), 10.0);
    assert_eq!(hf.heights()[0], src[0] * 0.3048);
    // Both holes (row 1, columns 1 and 2) are filled within the heights of the valid
    // samples around them (rows 0..4, columns 0..6: what the fill's blocks reach).
    let around: Vec<f32> = (0..4)
        .flat_map(|z| (0..6).map(move |x| z * w as usize + x))
        .filter(|j| ![13, 14].contains(j))
        .map(|j| hf.heights()[j])
        .collect();
    let lo = around.iter().copied().fold(f32::INFINITY, f32::min);
    let hi = around.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    for i in [13, 14] {
        let v = hf.heights()[i];
        assert!(
            v.is_finite() && v >= lo - 1e-3 && v <= hi + 1e-3,
            "{v} vs {lo}..{hi}"
        );
    }
    // An explicit scale and NoData override the file.
    let opts = GeoTiffOptions {
        height_scale: Some(2.0),
        nodata: Some(src[0] as f64),
        ..GeoTiffOptions::default()
    };
    let (hf, rep) = Heightfield::from_geotiff_bytes(&bytes, &opts).unwrap();
    assert_eq!(
        rep.nodata_filled, 2,
        "NaN and the overriding value; -9999 is now data"
    );
    assert_eq!(hf.heights()[14], -9999.0 * 2.0);
}

#[test]
fn geographic_pixels_become_metres_with_square_spacing() {
    let (w, h) = (30, 20);
    let src = terrain(w, h);
    // 1 arc-second pixels at 60° N: about 15.5 m east-west, 30.7 m north-south.
    let keys = [1u16, 1, 0, 2, 1024, 0, 1, 2, 2048, 0, 1, 4326];
    let arcsec = 1.0 / 3600.0;
    let geo = Geo {
        scale: Some([arcsec, arcsec, 0.0]),
        tie: Some([0.0, 0.0, 0.0, 10.0, 60.0 + 10.0 * arcsec, 0.0]),
        keys: Some(&keys),
        nodata: None,
    };
    let bytes = encode::<colortype::Gray32Float>(
        w,
        h,
        &src,
        Compression::Deflate(DeflateLevel::Fast),
        &geo,
    );
    let (hf, rep) = Heightfield::from_geotiff_bytes(&bytes, &GeoTiffOptions::default()).unwrap();
    assert_eq!(rep.crs.unwrap().epsg, Some(4326));
    let ew = arcsec * 111_320.0 * 60f64.to_radians().cos();
    assert!(
        (hf.spacing() as f64 - ew).abs() < 0.01 * ew,
        "{}",
        hf.spacing()
    );
    // Rows resampled to the same spacing: the north-south extent is kept.
    let ns = arcsec * 110_574.0 * (h - 1) as f64;
    let got = hf.spacing() as f64 * (hf.depth() - 1) as f64;
    assert!((got - ns).abs() <= hf.spacing() as f64, "{got} vs {ns}");
    assert!(rep.warnings.iter().any(|w| w.contains("geographic")));
    assert!(rep.warnings.iter().any(|w| w.contains("resampled")));
    // The first and last rows are kept exactly.
    assert_eq!(hf.row(0), &src[..w as usize]);
    // A given spacing is used as is (no resampling).
    let opts = GeoTiffOptions {
        spacing: Some(5.0),
        ..GeoTiffOptions::default()
    };
    let (hf, _) = Heightfield::from_geotiff_bytes(&bytes, &opts).unwrap();
    assert_eq!((hf.spacing(), hf.depth()), (5.0, h));
}

#[test]
fn bad_files_are_clear_errors() {
    let (w, h) = (9, 7);
    let src = terrain(w, h);
    let unsupported = |r: Result<_, HeightfieldError>, what: &str| match r {
        Err(HeightfieldError::UnsupportedFormat(m)) => assert!(m.contains(what), "{m}"),
        Err(e) => panic!("expected unsupported {what}, got {e}"),
        Ok(_) => panic!("expected unsupported {what}"),
    };
    let opts = GeoTiffOptions::default();
    // Several bands.
    let rgb: Vec<u8> = (0..w * h * 3).map(|i| i as u8).collect();
    let bytes = encode::<colortype::RGB8>(w, h, &rgb, Compression::Uncompressed, &NO_GEO);
    unsupported(
        Heightfield::from_geotiff_bytes(&bytes, &opts),
        "single-band",
    );
    // JPEG compression (code 7) and 1-bit samples, from the hand writer.
    let base = |bits: u16, comp: u16| {
        handmade(&[vec![0u8; 64]], |o| {
            vec![
                long(256, 4),
                long(257, 4),
                short(258, bits),
                short(259, comp),
                short(262, 1),
                short(277, 1),
                long(273, o[0]),
                long(278, 4),
                long(279, 64),
            ]
        })
    };
    assert!(Heightfield::from_geotiff_bytes(&base(32, 1), &opts).is_ok());
    unsupported(
        Heightfield::from_geotiff_bytes(&base(32, 7), &opts),
        "compression",
    );
    unsupported(Heightfield::from_geotiff_bytes(&base(1, 1), &opts), "1-bit");
    // A huge size in the header is refused before anything is allocated.
    let huge = handmade(&[vec![0u8; 4]], |o| {
        vec![
            long(256, 1 << 20),
            long(257, 1 << 20),
            short(258, 32),
            short(259, 1),
            short(262, 1),
            short(277, 1),
            long(273, o[0]),
            long(278, 1 << 20),
            long(279, 4),
            short(339, 3),
        ]
    });
    let r = Heightfield::from_geotiff_bytes(&huge, &opts);
    assert!(matches!(r, Err(HeightfieldError::TooLarge { .. })), "{r:?}");
    // Under the limit but larger than the file could hold uncompressed: refused too.
    let lying = handmade(&[vec![0u8; 4]], |o| {
        vec![
            long(256, 1 << 14),
            long(257, 1 << 14),
            short(258, 32),
            short(259, 1),
            short(262, 1),
            short(277, 1),
            long(273, o[0]),
            long(278, 1 << 14),
            long(279, 4),
            short(339, 3),
        ]
    });
    let r = Heightfield::from_geotiff_bytes(&lying, &opts);
    assert!(
        matches!(&r, Err(HeightfieldError::Decode(m)) if m.contains("needs")),
        "{r:?}"
    );
    // A strip pointing past the end of the file.
    let short_strip = handmade(&[vec![0u8; 10]], |_| {
        vec![
            long(256, 4),
            long(257, 4),
            short(258, 32),
            short(259, 1),
            short(262, 1),
            short(277, 1),
            long(273, 1 << 20),
            long(278, 4),
            long(279, 64),
        ]
    });
    assert!(Heightfield::from_geotiff_bytes(&short_strip, &opts).is_err());
    // Every sample NoData.
    let bytes = encode::<colortype::Gray32Float>(
        w,
        h,
        &vec![f32::NAN; (w * h) as usize],
        Compression::Uncompressed,
        &NO_GEO,
    );
    assert!(matches!(
        Heightfield::from_geotiff_bytes(&bytes, &opts),
        Err(HeightfieldError::NoValidData(_))
    ));
    // Not a TIFF; empty; bad spacing; an unreadable NoData tag.
    assert!(matches!(
        Heightfield::from_geotiff_bytes(b"P5 not a tiff at all", &opts),
        Err(HeightfieldError::Decode(_))
    ));
    assert!(Heightfield::from_geotiff_bytes(&[], &opts).is_err());
    let good = encode::<colortype::Gray32Float>(w, h, &src, Compression::Lzw, &utm(None));
    let bad_spacing = GeoTiffOptions {
        spacing: Some(-1.0),
        ..opts
    };
    assert!(matches!(
        Heightfield::from_geotiff_bytes(&good, &bad_spacing),
        Err(HeightfieldError::InvalidParameter(_))
    ));
    let bytes =
        encode::<colortype::Gray32Float>(w, h, &src, Compression::Uncompressed, &utm(Some("none")));
    assert!(matches!(
        Heightfield::from_geotiff_bytes(&bytes, &opts),
        Err(HeightfieldError::Decode(m)) if m.contains("NoData")
    ));
    // Every truncation and many corruptions of good files: an error or a heightfield,
    // never a panic or a hang.
    let tiled = tiled_f32(20, 20, 16, &terrain(20, 20));
    never_panics(&[&good, &tiled], 0x9E37_79B9_7F4A_7C15);
}

/// Every truncation of each file, and 3000 copies with three seeded random bytes each:
/// read as an error or a heightfield, never a panic or a hang.
fn never_panics(files: &[&Vec<u8>], seed: u64) {
    let opts = GeoTiffOptions::default();
    for file in files {
        for len in 0..file.len() {
            let _ = Heightfield::from_geotiff_bytes(&file[..len], &opts);
        }
        let mut rng = seed;
        for _ in 0..3000 {
            let mut f = file.to_vec();
            for _ in 0..3 {
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                let at = (rng % f.len() as u64) as usize;
                f[at] = (rng >> 32) as u8;
            }
            let _ = Heightfield::from_geotiff_bytes(&f, &opts);
        }
    }
}

#[test]
fn written_geotiffs_read_back_exactly() {
    use glam::DVec3;
    let (w, h) = (33, 21);
    let hf = Heightfield::new(w, h, 2.5, DVec3::new(1000.5, 0.0, -2000.25), terrain(w, h)).unwrap();
    let bytes = hf.to_geotiff_bytes().unwrap();
    let opts = GeoTiffOptions {
        use_geo_origin: true,
        ..GeoTiffOptions::default()
    };
    let (mut back, rep) = Heightfield::from_geotiff_bytes(&bytes, &opts).unwrap();
    // A heightfield without georeferencing is written on a local metre grid, which it
    // reads back with.
    assert_eq!(
        back.geo().map(|g| (**g).clone()),
        Some(GeoRef::local(hf.spacing(), hf.origin()))
    );
    back.set_geo(None);
    assert_eq!(back, hf);
    assert_eq!(rep.geo_origin, Some([1000.5, 2000.25]));
    assert!(rep.crs.unwrap().pixel_is_point);
    assert_eq!(rep.compression, "deflate");
    let dir = std::env::temp_dir().join(format!("terrane-geotiff-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("t.tif");
    hf.write_geotiff(&path).unwrap();
    let (mut back, _) = Heightfield::from_geotiff_path(&path, &opts).unwrap();
    back.set_geo(None);
    assert_eq!(back, hf);
    assert!(matches!(
        Heightfield::from_geotiff_path(dir.join("missing.tif"), &opts),
        Err(HeightfieldError::Io { .. })
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Strips of `rows` rows, or square tiles of `t` pixels.
#[derive(Clone, Copy)]
enum Blocks {
    Strips(u32),
    Tiles(u32),
}

/// A chunked single-band TIFF from the hand writer: samples of `bits` bits and
/// SampleFormat `format` (1 unsigned, 2 signed, 3 float), compression `comp` (1 none,
/// 8 deflate, 50000 ZSTD) after predictor `predictor` (1, 2 or 3), with the chunks in
/// `sparse` left out (offset and byte count 0) and `extra` tags.
#[allow(clippy::too_many_arguments)]
fn chunked(
    (w, h): (u32, u32),
    data: &[f64],
    (bits, format): (u16, u16),
    blocks: Blocks,
    comp: u16,
    predictor: u16,
    sparse: &[usize],
    extra: Vec<(u16, u16, u32, Vec<u8>)>,
) -> Vec<u8> {
    let bps = bits as usize / 8;
    let to_bytes = |v: f64| -> Vec<u8> {
        match (bits, format) {
            (32, 3) => (v as f32).to_le_bytes().to_vec(),
            (64, 3) => v.to_le_bytes().to_vec(),
            (16, 2) => (v as i16).to_le_bytes().to_vec(),
            (16, 1) => (v as u16).to_le_bytes().to_vec(),
            (32, 2) => (v as i32).to_le_bytes().to_vec(),
            _ => panic!("test writer: {bits} bits format {format}"),
        }
    };
    let (bw, bh) = match blocks {
        Blocks::Strips(r) => (w, r),
        Blocks::Tiles(t) => (t, t),
    };
    let (across, down) = (w.div_ceil(bw), h.div_ceil(bh));
    let mut blobs = Vec::new();
    for j in 0..down {
        for i in 0..across {
            // Tiles are padded to the full block; the last strip holds only its rows.
            let rows = match blocks {
                Blocks::Strips(_) => bh.min(h - j * bh),
                Blocks::Tiles(_) => bh,
            };
            let mut raw = Vec::new();
            for y in 0..rows {
                let mut row = Vec::new();
                for x in 0..bw {
                    let (gx, gy) = (i * bw + x, j * bh + y);
                    let v = if gx < w && gy < h {
                        data[(gy * w + gx) as usize]
                    } else {
                        0.0
                    };
                    row.extend(to_bytes(v));
                }
                match predictor {
                    1 => {}
                    2 => {
                        // Horizontal differencing of the little-endian integers.
                        let n = row.len() / bps;
                        let get = |r: &[u8], k: usize| {
                            let mut b = [0u8; 8];
                            b[..bps].copy_from_slice(&r[k * bps..][..bps]);
                            u64::from_le_bytes(b)
                        };
                        let vals: Vec<u64> = (0..n).map(|k| get(&row, k)).collect();
                        for k in (1..n).rev() {
                            let d = vals[k].wrapping_sub(vals[k - 1]);
                            row[k * bps..][..bps].copy_from_slice(&d.to_le_bytes()[..bps]);
                        }
                    }
                    3 => {
                        // Byte planes (most significant first), then byte differencing.
                        let n = row.len() / bps;
                        let mut planes = vec![0u8; row.len()];
                        for s in 0..n {
                            for b in 0..bps {
                                planes[b * n + s] = row[s * bps + (bps - 1 - b)];
                            }
                        }
                        for k in (1..planes.len()).rev() {
                            planes[k] = planes[k].wrapping_sub(planes[k - 1]);
                        }
                        row = planes;
                    }
                    p => panic!("predictor {p}"),
                }
                raw.extend(row);
            }
            let stored = match comp {
                1 => raw,
                8 => {
                    use std::io::Write;
                    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), Default::default());
                    e.write_all(&raw).unwrap();
                    e.finish().unwrap()
                }
                50000 => ruzstd::encoding::compress_to_vec(
                    &raw[..],
                    ruzstd::encoding::CompressionLevel::Fastest,
                ),
                c => panic!("compression {c}"),
            };
            // A sparse chunk takes no room in the file.
            blobs.push(if sparse.contains(&blobs.len()) {
                Vec::new()
            } else {
                stored
            });
        }
    }
    let mut counts: Vec<u32> = blobs.iter().map(|b| b.len() as u32).collect();
    for &s in sparse {
        counts[s] = 0;
    }
    handmade(&blobs, |offs| {
        let mut offs = offs.to_vec();
        for &s in sparse {
            offs[s] = 0;
        }
        let mut e = vec![
            long(256, w),
            long(257, h),
            short(258, bits),
            short(259, comp),
            short(262, 1),
            short(277, 1),
            short(317, predictor),
            short(339, format),
        ];
        match blocks {
            Blocks::Strips(r) => {
                e.push(long(278, r));
                e.push(longs(273, &offs));
                e.push(longs(279, &counts));
            }
            Blocks::Tiles(t) => {
                e.push(long(322, t));
                e.push(long(323, t));
                e.push(longs(324, &offs));
                e.push(longs(325, &counts));
            }
        }
        e.extend(extra);
        e
    })
}

const DOUBLE: u16 = 12;
const ASCII: u16 = 2;

fn doubles(tag: u16, v: &[f64]) -> (u16, u16, u32, Vec<u8>) {
    (
        tag,
        DOUBLE,
        v.len() as u32,
        v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    )
}

fn ascii(tag: u16, s: &str) -> (u16, u16, u32, Vec<u8>) {
    let mut b = s.as_bytes().to_vec();
    b.push(0);
    (tag, ASCII, b.len() as u32, b)
}

#[test]
fn zstd_chunks_with_every_predictor_read_like_uncompressed() {
    let (w, h) = (40, 33);
    let src: Vec<f64> = terrain(w, h).iter().map(|&v| v as f64).collect();
    let opts = GeoTiffOptions::default();
    for blocks in [Blocks::Strips(5), Blocks::Tiles(16)] {
        for (ty, predictor) in [
            ((32, 3), 1),
            ((32, 3), 3),
            ((64, 3), 3),
            ((16, 2), 1),
            ((16, 2), 2),
            ((16, 1), 2),
            ((32, 2), 2),
        ] {
            let bytes = chunked((w, h), &src, ty, blocks, 50000, predictor, &[], vec![]);
            let (hf, rep) = Heightfield::from_geotiff_bytes(&bytes, &opts)
                .unwrap_or_else(|e| panic!("{ty:?} predictor {predictor}: {e}"));
            assert_eq!(rep.compression, "zstd");
            let want: Vec<f32> = src
                .iter()
                .map(|&v| match ty {
                    (32, 3) => v as f32,
                    (64, 3) => v as f32,
                    (16, 2) => v as i16 as f32,
                    (16, 1) => v as u16 as f32,
                    _ => v as i32 as f32,
                })
                .collect();
            assert_eq!(hf.heights(), &want[..], "{ty:?} predictor {predictor}");
            // The same raster through the tiff crate's own decoder (Deflate).
            if predictor != 3 || ty == (32, 3) {
                let deflated = chunked((w, h), &src, ty, blocks, 8, predictor, &[], vec![]);
                let (d, _) = Heightfield::from_geotiff_bytes(&deflated, &opts).unwrap();
                assert_eq!(d.heights(), hf.heights(), "{ty:?} predictor {predictor}");
            }
        }
    }
}

#[test]
fn sparse_chunks_are_nodata() {
    let (w, h) = (40, 33);
    let src: Vec<f64> = terrain(w, h).iter().map(|&v| v as f64).collect();
    let opts = GeoTiffOptions {
        fill: Fill::Value(-5.0),
        ..GeoTiffOptions::default()
    };
    for comp in [1, 8, 50000] {
        // Tile 1 covers x 16..32, y 0..16; strip 2 covers rows 10..15.
        for (blocks, sparse, missing) in [
            (Blocks::Tiles(16), 1usize, (16..32, 0..16)),
            (Blocks::Strips(5), 2usize, (0..40, 10..15)),
        ] {
            let bytes = chunked((w, h), &src, (32, 3), blocks, comp, 1, &[sparse], vec![]);
            let (hf, rep) = Heightfield::from_geotiff_bytes(&bytes, &opts)
                .unwrap_or_else(|e| panic!("compression {comp}: {e}"));
            assert_eq!(rep.sparse_chunks, 1);
            let n = missing.0.len() * missing.1.len();
            assert_eq!(rep.nodata_filled, n as u64);
            assert!(rep.warnings.iter().any(|m| m.contains("sparse")));
            for z in 0..h as usize {
                for x in 0..w as usize {
                    let got = hf.heights()[z * w as usize + x];
                    if missing.0.contains(&x) && missing.1.contains(&z) {
                        assert_eq!(got, -5.0);
                    } else {
                        assert_eq!(got, src[z * w as usize + x] as f32);
                    }
                }
            }
        }
    }
}

#[test]
fn a_mostly_sparse_uncompressed_file_is_smaller_than_its_raster_and_reads() {
    let (w, h) = (40, 33);
    let src: Vec<f64> = terrain(w, h).iter().map(|&v| v as f64).collect();
    let sparse: Vec<usize> = (0..8).collect();
    let bytes = chunked(
        (w, h),
        &src,
        (32, 3),
        Blocks::Tiles(16),
        1,
        1,
        &sparse,
        vec![],
    );
    assert!(
        (bytes.len() as u32) < w * h * 4,
        "the test needs a file smaller than its raster"
    );
    let (hf, rep) = Heightfield::from_geotiff_bytes(&bytes, &GeoTiffOptions::default()).unwrap();
    assert_eq!(rep.sparse_chunks, 8);
    // Only tile 8 (x 32..40, y 32..33) holds data; everything else is filled from it.
    assert_eq!(
        hf.heights()[(32 * w + 35) as usize],
        src[(32 * w + 35) as usize] as f32
    );
    assert_eq!(rep.nodata_filled, (w * h - 8) as u64);
}

/// An uncompressed striped raster whose GDAL NoData tag is `text`.
fn with_nodata(size: (u32, u32), src: &[f64], ty: (u16, u16), text: &str) -> Vec<u8> {
    let tag = vec![ascii(42113, text)];
    chunked(size, src, ty, Blocks::Strips(4), 1, 1, &[], tag)
}

#[test]
fn nodata_is_compared_in_the_band_type() {
    let (w, h) = (24, 20);
    let holes = [0usize, 13, 14, 200, 479];
    for (stored, text) in [
        (-3.4e38f32, "-3.4e+38"),
        (f32::MIN, "-3.4028234663852886e+38"),
        (-9999.0, "-9999"),
    ] {
        let mut src: Vec<f64> = terrain(w, h).iter().map(|&v| v as f64).collect();
        for &i in &holes {
            src[i] = stored as f64;
        }
        let bytes = with_nodata((w, h), &src, (32, 3), text);
        let (hf, rep) = Heightfield::from_geotiff_bytes(&bytes, &GeoTiffOptions::default())
            .unwrap_or_else(|e| panic!("{text}: {e}"));
        assert_eq!(rep.nodata_filled, holes.len() as u64, "{text}");
        let lo = hf.heights().iter().cloned().fold(f32::INFINITY, f32::min);
        assert!(lo > 0.0, "{text}: a NoData cliff to {lo}");
        assert!(
            !rep.warnings.iter().any(|m| m.contains("plausible")),
            "{text}"
        );
    }
    // Without a NoData tag the same holes are heights, and the report warns.
    let mut src: Vec<f64> = terrain(w, h).iter().map(|&v| v as f64).collect();
    src[7] = -3.4e38;
    let bytes = chunked((w, h), &src, (32, 3), Blocks::Strips(4), 1, 1, &[], vec![]);
    let (_, rep) = Heightfield::from_geotiff_bytes(&bytes, &GeoTiffOptions::default()).unwrap();
    assert!(
        rep.warnings
            .iter()
            .any(|m| m.contains("not plausible") && m.contains("1 samples")),
        "{:?}",
        rep.warnings
    );
    // Streamed, the same file warns too (from its quadtree's height range).
    let dir = std::env::temp_dir().join(format!("terrane-implausible-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cliff.tif");
    std::fs::write(&path, &bytes).unwrap();
    let (_, orep) = terrane::terrain::Terrain::open(
        &path,
        &TiffSourceOptions::default(),
        &terrane::terrain::StreamOptions::default(),
    )
    .unwrap();
    assert!(
        orep.warnings.iter().any(|m| m.contains("not plausible")),
        "{:?}",
        orep.warnings
    );
    std::fs::remove_dir_all(&dir).unwrap();
    // An integer band: NoData cast to the type; one it cannot hold matches nothing.
    let mut src: Vec<f64> = terrain(w, h).iter().map(|&v| v.round() as f64).collect();
    src[3] = -9999.0;
    for (text, filled) in [("-9999.0", 1), ("-9999.5", 0), ("-3.4e38", 0)] {
        let bytes = with_nodata((w, h), &src, (16, 2), text);
        let (_, rep) = Heightfield::from_geotiff_bytes(&bytes, &GeoTiffOptions::default())
            .unwrap_or_else(|e| panic!("{text}: {e}"));
        assert_eq!(rep.nodata_filled, filled, "i16 band, NoData {text}");
    }
}

#[test]
fn south_up_and_mirrored_rasters_are_read_north_up() {
    let (w, h) = (12, 9);
    let src: Vec<f64> = terrain(w, h).iter().map(|&v| v as f64).collect();
    let at = |x: u32, z: u32| src[(z * w + x) as usize] as f32;
    let keys: Vec<u8> = PROJECTED_KEYS
        .iter()
        .flat_map(|k| k.to_le_bytes())
        .collect();
    let geokeys = (34735, SHORT, PROJECTED_KEYS.len() as u32, keys);
    let read = |extra: Vec<(u16, u16, u32, Vec<u8>)>| {
        let mut e = extra;
        e.push(geokeys.clone());
        let bytes = chunked((w, h), &src, (32, 3), Blocks::Strips(4), 1, 1, &[], e);
        Heightfield::from_geotiff_bytes(&bytes, &GeoTiffOptions::default()).unwrap()
    };
    // A ModelTransformation whose y term is positive: row 0 is the southern edge.
    let mut m = [0.0f64; 16];
    (m[0], m[3], m[5], m[7], m[15]) = (30.0, 500_000.0, 30.0, 4_600_000.0, 1.0);
    let (hf, rep) = read(vec![doubles(34264, &m)]);
    assert!(rep.rows_flipped && !rep.columns_flipped);
    assert!(rep.warnings.iter().any(|m| m.contains("south-up")));
    assert_eq!(rep.pixel_size, Some([30.0, 30.0]));
    // The new first row is the stored last one; its centre is the northernmost.
    assert_eq!(
        rep.geo_origin,
        Some([500_015.0, 4_600_000.0 + (h as f64 - 0.5) * 30.0])
    );
    for z in 0..h {
        for x in 0..w {
            assert_eq!(hf.heights()[(z * w + x) as usize], at(x, h - 1 - z));
        }
    }
    // The same with a negative y pixel scale and a tiepoint; and x mirrored.
    let tie = doubles(33922, &[0.0, 0.0, 0.0, 500_000.0, 4_600_000.0, 0.0]);
    let (hf2, rep2) = read(vec![doubles(33550, &[30.0, -30.0, 0.0]), tie.clone()]);
    assert_eq!(
        (hf2.heights(), rep2.geo_origin),
        (hf.heights(), rep.geo_origin)
    );
    let (hf, rep) = read(vec![doubles(33550, &[-30.0, 30.0, 0.0]), tie]);
    assert!(rep.columns_flipped && !rep.rows_flipped);
    assert_eq!(
        rep.geo_origin,
        Some([500_000.0 - (w as f64 - 0.5) * 30.0, 4_599_985.0])
    );
    for z in 0..h {
        for x in 0..w {
            assert_eq!(hf.heights()[(z * w + x) as usize], at(w - 1 - x, z));
        }
    }
}

#[test]
fn rasters_without_real_georeferencing_are_read_on_a_metre_grid_with_a_warning() {
    let (w, h) = (12, 9);
    let src: Vec<f64> = terrain(w, h).iter().map(|&v| v as f64).collect();
    let read = |extra| {
        let bytes = chunked((w, h), &src, (32, 3), Blocks::Strips(4), 1, 1, &[], extra);
        let (hf, rep) =
            Heightfield::from_geotiff_bytes(&bytes, &GeoTiffOptions::default()).unwrap();
        assert_eq!(hf.spacing(), 1.0);
        assert!(!rep.rows_flipped && !rep.columns_flipped);
        assert_eq!(hf.heights()[0], src[0] as f32);
        rep.warnings
    };
    let warns = read(vec![]);
    assert!(
        warns.iter().any(|m| m.contains("no georeferencing")),
        "{warns:?}"
    );
    let mut identity = [0.0f64; 16];
    (identity[0], identity[5], identity[10], identity[15]) = (1.0, 1.0, 1.0, 1.0);
    let warns = read(vec![doubles(34264, &identity)]);
    assert!(warns.iter().any(|m| m.contains("identity")), "{warns:?}");
    let gcps: Vec<f64> = (0..3)
        .flat_map(|i| {
            [
                i as f64 * 5.0,
                2.0,
                0.0,
                1000.0 + i as f64 * 150.0,
                5000.0,
                0.0,
            ]
        })
        .collect();
    let warns = read(vec![doubles(33922, &gcps)]);
    assert!(
        warns.iter().any(|m| m.contains("3 ground control points")),
        "{warns:?}"
    );
}

#[test]
fn decode_errors_name_the_chunk_and_the_file() {
    let (w, h) = (40, 33);
    let src: Vec<f64> = terrain(w, h).iter().map(|&v| v as f64).collect();
    let opts = GeoTiffOptions::default();
    for comp in [8, 50000] {
        let mut bytes = chunked(
            (w, h),
            &src,
            (32, 3),
            Blocks::Tiles(16),
            comp,
            1,
            &[],
            vec![],
        );
        // The third tile's data begins after two compressed tiles (plus padding) and the
        // 8-byte header: find it from the offsets tag instead of guessing.
        let good = Heightfield::from_geotiff_bytes(&bytes, &opts);
        assert!(good.is_ok());
        let mut dec = tiff::decoder::Decoder::new(Cursor::new(&bytes)).unwrap();
        let offs = dec.get_tag_u64_vec(Tag::TileOffsets).unwrap();
        let at = offs[2] as usize;
        for b in &mut bytes[at..at + 12] {
            *b = 0xA5;
        }
        let e = Heightfield::from_geotiff_bytes(&bytes, &opts).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("tile 2 of 9"), "compression {comp}: {msg}");
        assert!(msg.contains("x 32..40, y 0..16"), "{msg}");
        // Through a path, the error names the file.
        let dir = std::env::temp_dir().join(format!("terrane-gt-err-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("broken-dem.tif");
        std::fs::write(&path, &bytes).unwrap();
        let msg = Heightfield::from_geotiff_path(&path, &opts)
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("broken-dem.tif") && msg.contains("tile 2"),
            "{msg}"
        );
        let msg = Heightfield::load(&path, &Default::default())
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("broken-dem.tif") && msg.contains("tile 2"),
            "{msg}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
    // Truncations and seeded corruption of ZSTD and sparse files: an error or a
    // heightfield, never a panic.
    let zstd = chunked(
        (20, 20),
        &src[..400],
        (32, 3),
        Blocks::Tiles(16),
        50000,
        3,
        &[],
        vec![],
    );
    let sparse = chunked(
        (20, 20),
        &src[..400],
        (16, 2),
        Blocks::Strips(3),
        50000,
        2,
        &[1, 4],
        vec![],
    );
    never_panics(&[&zstd, &sparse], 0x2545_F491_4F6C_DD1D);
}

/// The cases the one reader must read the same way whole and streamed: strips and
/// tiles, f32 and int16 NoData, south-up by scale and by transformation, west-running,
/// an axis-aligned north-up transformation, non-square pixels (projected and
/// geographic), a sparse tile; each as (name, file bytes).
fn reader_cases() -> Vec<(&'static str, Vec<u8>)> {
    let (w, h) = (70, 45);
    let mut f: Vec<f64> = terrain(w, h).iter().map(|&v| v as f64).collect();
    let mut i: Vec<f64> = f.iter().map(|v| v.round()).collect();
    for z in 10..16 {
        for x in 20..31 {
            f[(z * w + x) as usize] = -9999.0;
            i[(z * w + x) as usize] = -32768.0;
        }
    }
    let keys = |k: &[u16]| {
        (
            34735,
            SHORT,
            k.len() as u32,
            k.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>(),
        )
    };
    let utm = || keys(&PROJECTED_KEYS);
    let tie = || doubles(33922, &[0.0, 0.0, 0.0, 500_000.0, 4_100_000.0, 0.0]);
    let scale = |sx: f64, sy: f64| doubles(33550, &[sx, sy, 0.0]);
    let transform = |sx: f64, sy: f64| {
        let mut m = [0.0f64; 16];
        (m[0], m[3], m[5], m[7], m[10], m[15]) = (sx, 500_000.0, sy, 4_100_000.0, 1.0, 1.0);
        doubles(34264, &m)
    };
    let f32_nd = || ascii(42113, "-9999");
    let f32s =
        |blocks, comp, pred, extra| chunked((w, h), &f, (32, 3), blocks, comp, pred, &[], extra);
    vec![
        (
            "strips-f32-deflate-nodata",
            f32s(
                Blocks::Strips(4),
                8,
                3,
                vec![utm(), scale(30.0, 30.0), tie(), f32_nd()],
            ),
        ),
        (
            "tiles-i16-zstd-nodata",
            chunked(
                (w, h),
                &i,
                (16, 2),
                Blocks::Tiles(16),
                50000,
                2,
                &[],
                vec![utm(), scale(30.0, 30.0), tie(), ascii(42113, "-32768")],
            ),
        ),
        (
            "south-up-scale",
            f32s(
                Blocks::Tiles(32),
                1,
                1,
                vec![utm(), scale(30.0, -30.0), tie(), f32_nd()],
            ),
        ),
        (
            "south-up-transformation",
            f32s(
                Blocks::Strips(7),
                1,
                1,
                vec![utm(), transform(30.0, 30.0), f32_nd()],
            ),
        ),
        (
            "north-up-transformation",
            f32s(
                Blocks::Tiles(16),
                1,
                1,
                vec![utm(), transform(30.0, -30.0), f32_nd()],
            ),
        ),
        (
            "west-running",
            f32s(
                Blocks::Tiles(16),
                1,
                1,
                vec![utm(), scale(-30.0, 30.0), tie(), f32_nd()],
            ),
        ),
        (
            "non-square-south-up",
            f32s(
                Blocks::Strips(5),
                8,
                3,
                vec![utm(), scale(30.0, -47.0), tie(), f32_nd()],
            ),
        ),
        (
            "geographic",
            f32s(
                Blocks::Tiles(16),
                1,
                1,
                vec![
                    keys(&[1, 1, 0, 3, 1024, 0, 1, 2, 1025, 0, 1, 1, 2048, 0, 1, 4326]),
                    scale(0.0004, 0.0003),
                    doubles(33922, &[0.0, 0.0, 0.0, 15.0, 45.0, 0.0]),
                    f32_nd(),
                ],
            ),
        ),
        (
            "sparse-tile",
            chunked(
                (w, h),
                &f,
                (32, 3),
                Blocks::Tiles(16),
                1,
                1,
                &[3],
                vec![utm(), scale(30.0, 30.0), tie(), f32_nd()],
            ),
        ),
    ]
}

/// Every tile of every level of `a` equals `b`'s (the same layout), sample for sample.
fn same_tiles(a: &dyn HeightSource, b: &dyn HeightSource, what: &str) {
    assert_eq!(a.info().levels, b.info().levels, "{what}");
    let n = a.info().tile_samples();
    let (mut ta, mut tb) = (vec![0f32; n], vec![0f32; n]);
    for key in a.info().all_keys() {
        a.read_tile(key, &mut ta).unwrap();
        b.read_tile(key, &mut tb).unwrap();
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert!(bits(&ta) == bits(&tb), "{what}: tile {key:?} differs");
    }
}

/// One reader: a file loaded whole and streamed tile by tile (from disk) is the same
/// terrain (size, spacing, origin, georeferencing, remarks, every sample, NoData filled
/// with a constant or by the push–pull fill); and what the
/// one writer saves from the whole load streams back equal to it on every level.
#[test]
fn one_reader_loaded_whole_equals_streamed() {
    let dir = std::env::temp_dir().join(format!("terrane-one-reader-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut cases = reader_cases();
    for name in [
        "gdal_cog_f32_deflate.tif",
        "gdal_cog_f32_zstd_bigtiff.tif",
        "gdal_cog_i16_lzw.tif",
        "gdal_tiled_f32_average_overviews.tif",
    ] {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data")
            .join(name);
        cases.push((name, std::fs::read(p).unwrap()));
    }
    // Both fills: a constant, and the push–pull fill (computed per tile when streamed).
    for (name, bytes, fill) in cases
        .iter()
        .flat_map(|(n, b)| [Fill::Value(-1.0), Fill::Nearest].map(|f| (n, b, f)))
    {
        let name = &format!("{name} {fill:?}");
        let path = dir.join(format!("{}.tif", name.replace(' ', "_")));
        std::fs::write(&path, bytes).unwrap();
        let whole_opts = GeoTiffOptions {
            fill,
            ..GeoTiffOptions::default()
        };
        let (hf, rep) = Heightfield::from_geotiff_path(&path, &whole_opts).unwrap();
        let src = TiffSource::open(
            &path,
            &TiffSourceOptions {
                fill,
                ..TiffSourceOptions::default()
            },
        )
        .unwrap();
        let info = src.info();
        assert_eq!(
            (info.width, info.depth, info.spacing, info.origin),
            (hf.width(), hf.depth(), hf.spacing(), hf.origin()),
            "{name}"
        );
        assert_eq!(info.geo.as_deref(), hf.geo().map(|g| &**g), "{name}");
        assert_eq!(src.report().warnings, rep.warnings, "{name}");
        assert_eq!(src.report().geo_origin, rep.geo_origin, "{name}");
        let mut buf = vec![0f32; info.tile_samples()];
        // The push–pull fill computed per tile below a small kept level (windows of
        // several levels per tile) gives the same samples.
        let small = TiffSource::open(
            &path,
            &TiffSourceOptions {
                fill,
                fill_kept_samples: 16,
                ..TiffSourceOptions::default()
            },
        )
        .unwrap();
        for (key, src) in info.level_keys(0).flat_map(|k| [(k, &src), (k, &small)]) {
            src.read_tile(key, &mut buf).unwrap();
            let (x0, z0) = (key.tx * info.tile_width, key.tz * info.tile_height);
            for z in z0..(z0 + info.tile_height).min(hf.depth()) {
                for x in x0..(x0 + info.tile_width).min(hf.width()) {
                    let s = buf[((z - z0) * info.tile_width + x - x0) as usize];
                    assert_eq!(s.to_bits(), hf.get(x, z).to_bits(), "{name}: ({x}, {z})");
                }
            }
        }
        // Saved by the one writer: tiled with overviews, and every level streams back
        // as the in-memory terrain's levels (decimation of the same samples).
        let saved = dir.join(format!("{}-saved.tif", name.replace(' ', "_")));
        hf.save(&saved).unwrap();
        let back = TiffSource::open(&saved, &TiffSourceOptions::default()).unwrap();
        assert_eq!(back.report().layout, "tiles", "{name}");
        // Read back north-up and square: nothing flipped or resampled again (a
        // geographic file still says how its degrees became metres).
        let (r, f) = (back.report(), &back.report().warnings);
        assert!(
            !r.rows_flipped && !r.columns_flipped && r.resampled_depth.is_none(),
            "{name}"
        );
        assert!(
            f.iter().all(|m| m.starts_with("geographic CRS")),
            "{name}: {f:?}"
        );
        let mem = MemorySource::new(&hf, back.info().tile_width).unwrap();
        same_tiles(&back, &mem, name);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `[tiepoint, pixel scale]` of a GeoTIFF as the `tiff` crate (an independent reader)
/// decodes them, and its GeoKey directory.
fn raw_georef(bytes: &[u8]) -> (Vec<f64>, Vec<f64>, Vec<u16>) {
    let mut d = tiff::decoder::Decoder::new(Cursor::new(bytes)).unwrap();
    let tie = d.get_tag_f64_vec(Tag::ModelTiepointTag).unwrap();
    let scale = d.get_tag_f64_vec(Tag::ModelPixelScaleTag).unwrap();
    let keys = d.get_tag_u16_vec(Tag::GeoKeyDirectoryTag).unwrap();
    (tie, scale, keys)
}

/// One writer keeps the source's georeferencing: the CRS keys with their ASCII and
/// double parameters, the raster type, the NoData tag, and the map position of every
/// sample (after a flip and a resampling too), through `Heightfield::save`, a streamed
/// conversion, and a second round trip.
#[test]
fn saved_geotiffs_keep_the_source_georeferencing() {
    let (w, h) = (40, 30);
    let data: Vec<f64> = terrain(w, h).iter().map(|&v| v as f64).collect();
    // EPSG:32633 with a citation (ASCII) and a false easting (double) key; PixelIsArea.
    let dir_keys: [u16; 28] = [
        1, 1, 0, 6, 1024, 0, 1, 1, 1025, 0, 1, 1, 1026, 34737, 22, 0, 3072, 0, 1, 32633, 3076, 0,
        1, 9001, 3082, 34736, 1, 0,
    ];
    let citation = "WGS 84 / UTM zone 33N|";
    let key_entry = (
        34735,
        SHORT,
        dir_keys.len() as u32,
        dir_keys
            .iter()
            .flat_map(|k| k.to_le_bytes())
            .collect::<Vec<u8>>(),
    );
    let tmp = std::env::temp_dir().join(format!("terrane-georef-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    for (name, sy, expect_tie_y, expect_py) in [
        // North-up: the tiepoint stays where it was.
        ("north-up", 30.0, 4_100_000.0, 30.0),
        // South-up (rows run north from the tiepoint): written north-up, its
        // north-west corner h rows above the source's south-west tiepoint.
        ("south-up", -30.0, 4_100_000.0 + h as f64 * 30.0, 30.0),
        // Non-square pixels: rows resampled to 30 m; sample (0, 0) stays at the first
        // row's centre (22.5 m below the tiepoint), so the new pixel's corner is 15 m
        // above it.
        ("non-square", 45.0, 4_100_000.0 - 22.5 + 15.0, 30.0),
    ] {
        let bytes = chunked(
            (w, h),
            &data,
            (32, 3),
            Blocks::Tiles(16),
            8,
            3,
            &[],
            vec![
                key_entry.clone(),
                ascii(34737, citation),
                doubles(34736, &[500_000.0]),
                doubles(33550, &[30.0, sy, 0.0]),
                doubles(33922, &[0.0, 0.0, 0.0, 500_000.0, 4_100_000.0, 0.0]),
                ascii(42113, "-9999"),
            ],
        );
        let (hf, rep) =
            Heightfield::from_geotiff_bytes(&bytes, &GeoTiffOptions::default()).unwrap();
        let geo = hf.geo().expect("georeferenced").clone();
        assert_eq!(geo.crs().epsg, Some(32633), "{name}");
        let out = hf.to_geotiff_bytes().unwrap();
        let (tie, scale, keys) = raw_georef(&out);
        assert_eq!(&tie[3..5], &[500_000.0, expect_tie_y], "{name}");
        assert_eq!(scale[0], 30.0, "{name}");
        if name == "non-square" {
            // 30 rows of 45 m become round(29 · 1.5) + 1 = 45 rows of 30 m.
            assert_eq!(hf.depth(), 45);
        }
        assert_eq!(scale[1], expect_py, "{name}");
        // The keys: the source's, with vertical units (4099) in metres added.
        let mut expect: Vec<u16> = vec![1, 1, 0, 7];
        let mut entries: Vec<[u16; 4]> = dir_keys[4..]
            .chunks(4)
            .map(|c| c.try_into().unwrap())
            .collect();
        entries.push([4099, 0, 1, 9001]);
        entries.sort();
        expect.extend(entries.iter().flatten());
        assert_eq!(keys, expect, "{name}");
        let (back, rep2) =
            Heightfield::from_geotiff_bytes(&out, &GeoTiffOptions::default()).unwrap();
        assert_eq!(back.heights(), hf.heights(), "{name}");
        assert_eq!(rep2.geo_origin, rep.geo_origin, "{name}");
        let g2 = back.geo().unwrap();
        assert_eq!(
            (g2.ascii.as_str(), &g2.doubles[..]),
            (citation, &[500_000.0][..]),
            "{name}"
        );
        assert_eq!(g2.nodata.as_deref(), Some("-9999"), "{name}");
        assert!(
            (g2.pixel[1] - geo.pixel[1]).abs() < 1e-9 && g2.origin == geo.origin,
            "{name}"
        );
        // A second round trip writes the same file, byte for byte.
        assert_eq!(back.to_geotiff_bytes().unwrap(), out, "{name}");
        // The streamed conversion writes the same georeferencing.
        let src_path = tmp.join(format!("{name}.tif"));
        std::fs::write(&src_path, &bytes).unwrap();
        let src = TiffSource::open(&src_path, &TiffSourceOptions::default()).unwrap();
        let conv = tmp.join(format!("{name}-conv.tif"));
        terrane::stream::convert_cog(&src, &conv, 16, &Default::default()).unwrap();
        let (tie_c, scale_c, keys_c) = raw_georef(&std::fs::read(&conv).unwrap());
        assert_eq!((tie_c, scale_c, keys_c), (tie, scale, keys), "{name}");
    }
    std::fs::remove_dir_all(&tmp).unwrap();
}

/// A 4-band RGBA raster is refused by the one reader, loaded whole or streamed.
#[test]
fn colour_rasters_are_refused_both_ways() {
    let px: Vec<u8> = (0..16 * 8 * 4).map(|i| i as u8).collect();
    let bytes = encode::<colortype::RGBA8>(16, 8, &px, Compression::Uncompressed, &NO_GEO);
    let e = Heightfield::from_geotiff_bytes(&bytes, &GeoTiffOptions::default()).unwrap_err();
    assert!(
        matches!(&e, HeightfieldError::UnsupportedFormat(m) if m.contains("4 bands")),
        "{e}"
    );
    let p = std::env::temp_dir().join(format!("terrane-rgba-{}.tif", std::process::id()));
    std::fs::write(&p, &bytes).unwrap();
    let e = TiffSource::open(&p, &TiffSourceOptions::default())
        .err()
        .unwrap();
    assert!(
        e.to_string().contains("4 bands") && e.to_string().contains("rgba"),
        "{e}"
    );
    std::fs::remove_file(&p).unwrap();
}
