//! The streaming layer's sources and its tiled-GeoTIFF writer: every tile of every
//! level read back equals its source; the file has the structure GDAL's COG driver
//! writes (checked tag by tag, and read back by the independent `tiff` crate); files
//! GDAL wrote (tests/data) read as GDAL reads them; broken files and failed writes are
//! errors that name the file and the tile, never a panic or a half-written file.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use terrane::heightfield::{Fill, GenerateParams, Heightfield};
use terrane::rng::SplitMix64;
use terrane::stream::{
    write_cog, CogCompression, CogOptions, GeneratedSource, HeightSource, MemorySource, PageCache,
    PageCacheOptions, SourceInfo, StreamError, TiffSource, TiffSourceOptions, TileKey, TileRead,
};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("terrane-stream-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Every level of `src` reassembled into full rasters (row-major, level by level).
fn levels(src: &dyn HeightSource) -> Vec<Vec<f32>> {
    let info = src.info().clone();
    let (tw, th) = (info.tile_width as usize, info.tile_height as usize);
    let mut out = Vec::new();
    let mut buf = vec![0f32; tw * th];
    for (k, l) in info.levels.iter().enumerate() {
        let (w, d) = (l.width as usize, l.depth as usize);
        let mut r = vec![f32::NAN; w * d];
        for tz in 0..l.tiles_z {
            for tx in 0..l.tiles_x {
                let key = TileKey {
                    level: k as u32,
                    tx,
                    tz,
                };
                src.read_tile(key, &mut buf).unwrap();
                for row in 0..th {
                    let z = tz as usize * th + row;
                    for col in 0..tw {
                        let x = tx as usize * tw + col;
                        if x < w && z < d {
                            r[z * w + x] = buf[row * tw + col];
                        } else {
                            // Padding repeats the last column / row.
                            let (cx, cz) = (x.min(w - 1), z.min(d - 1));
                            let edge = cz - tz as usize * th;
                            let edge = buf[edge.min(th - 1) * tw + (cx - tx as usize * tw)];
                            assert_eq!(buf[row * tw + col], edge, "padding of {key:?}");
                        }
                    }
                }
            }
        }
        out.push(r);
    }
    out
}

fn decimate(hf: &Heightfield, k: u32) -> Vec<f32> {
    let s = 1usize << k;
    let (w, d) = (hf.width() as usize, hf.depth() as usize);
    let (lw, ld) = (w.div_ceil(s), d.div_ceil(s));
    let mut v = Vec::with_capacity(lw * ld);
    for z in 0..ld {
        for x in 0..lw {
            v.push(hf.heights()[z * s * w + x * s]);
        }
    }
    v
}

#[test]
fn source_info_halves_down_to_one_tile() {
    let i = SourceInfo::new(32769, 32769, 256, 1.0, glam::DVec3::ZERO).unwrap();
    let widths: Vec<u32> = i.levels.iter().map(|l| l.width).collect();
    assert_eq!(
        widths,
        [32769, 16385, 8193, 4097, 2049, 1025, 513, 257, 129]
    );
    assert_eq!(i.levels[0].tiles_x, 129);
    assert_eq!(i.levels[8].tiles_x, 1);
    let i = SourceInfo::new(300, 20, 16, 2.0, glam::DVec3::ZERO).unwrap();
    assert_eq!(
        i.levels
            .iter()
            .map(|l| (l.width, l.depth))
            .collect::<Vec<_>>(),
        [(300, 20), (150, 10), (75, 5), (38, 3), (19, 2), (10, 1)]
    );
    for bad in [0, 8, 17, 8192] {
        assert!(SourceInfo::new(100, 100, bad, 1.0, glam::DVec3::ZERO).is_err());
    }
    assert!(SourceInfo::new(1, 100, 16, 1.0, glam::DVec3::ZERO).is_err());
    assert!(SourceInfo::new(100, 100, 16, f32::NAN, glam::DVec3::ZERO).is_err());
}

#[test]
fn generated_source_is_generate_tile_by_tile() {
    for (w, d, tile) in [(333, 200, 64), (129, 129, 16), (2, 50, 16)] {
        let p = GenerateParams::new(w, d, 42);
        let hf = Heightfield::generate(&p).unwrap();
        let gen = levels(&GeneratedSource::new(&p, tile).unwrap());
        let mem = levels(&MemorySource::new(Arc::new(hf.clone()), tile).unwrap());
        assert_eq!(gen[0], hf.heights(), "{w}x{d}: level 0 bit for bit");
        for (k, (g, m)) in gen.iter().zip(&mem).enumerate() {
            assert_eq!(g, m, "{w}x{d} level {k}");
            assert_eq!(
                *m,
                decimate(&hf, k as u32),
                "{w}x{d} level {k} is decimation"
            );
        }
    }
}

#[test]
fn bad_requests_are_errors() {
    let hf = Arc::new(Heightfield::flat(100, 60, 3.0).unwrap());
    let src = MemorySource::new(hf, 32).unwrap();
    let mut buf = vec![0f32; 32 * 32];
    for key in [
        TileKey {
            level: 0,
            tx: 4,
            tz: 0,
        },
        TileKey {
            level: 0,
            tx: 0,
            tz: 2,
        },
        TileKey {
            level: 9,
            tx: 0,
            tz: 0,
        },
    ] {
        assert!(matches!(
            src.read_tile(key, &mut buf),
            Err(StreamError::InvalidRequest(_))
        ));
    }
    let mut short = vec![0f32; 10];
    assert!(src
        .read_tile(
            TileKey {
                level: 0,
                tx: 0,
                tz: 0
            },
            &mut short
        )
        .is_err());
}

/// Random heights (so compression has real work and no two samples match by luck).
fn random_field(w: u32, d: u32, seed: u64) -> Heightfield {
    let mut rng = SplitMix64::new(seed);
    let h: Vec<f32> = (0..w * d)
        .map(|_| rng.range_f64(-500.0, 3000.0) as f32)
        .collect();
    Heightfield::new(w, d, 2.5, glam::DVec3::new(1000.0, 0.0, -2000.0), h).unwrap()
}

#[test]
fn cog_round_trips_every_tile_of_every_level() {
    let mut rng = SplitMix64::new(5);
    for case in 0..6 {
        let w = rng.range_u32(2, 402);
        let d = rng.range_u32(2, 302);
        let tile = [16, 32, 64][case % 3];
        let hf = Arc::new(random_field(w, d, case as u64));
        let src = MemorySource::new(hf.clone(), tile).unwrap();
        for compression in [CogCompression::None, CogCompression::Deflate] {
            for bigtiff in [false, true] {
                let path = tmp(&format!("rt-{case}-{compression:?}-{bigtiff}.tif"));
                let opts = CogOptions {
                    compression,
                    bigtiff,
                };
                let rep = write_cog(&src, &path, &opts).unwrap();
                assert_eq!(rep.bigtiff, bigtiff);
                assert_eq!(rep.levels as usize, src.info().levels.len());
                assert_eq!(rep.file_bytes, std::fs::metadata(&path).unwrap().len());
                let back = TiffSource::open(&path, &TiffSourceOptions::default()).unwrap();
                assert!(back.warnings().is_empty(), "{:?}", back.warnings());
                assert_eq!(back.info().levels, src.info().levels);
                assert_eq!(back.info().spacing, 2.5);
                assert_eq!(back.is_bigtiff(), bigtiff);
                assert_eq!(
                    levels(&back),
                    levels(&src),
                    "{w}x{d} tile {tile} {compression:?} bigtiff {bigtiff}"
                );
                // A whole-file load (the same reader, all of level 0 at once) reads the
                // same full-resolution raster.
                let (hf2, _) = Heightfield::from_geotiff_path(&path, &Default::default()).unwrap();
                assert_eq!(hf2.heights(), hf.heights());
                std::fs::remove_file(&path).unwrap();
            }
        }
    }
}

/// Little-endian integers of a TIFF written by `write_cog`.
fn le16(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}
fn le32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

/// (tag → (type, count, value field)) of the classic-TIFF IFD at `at`, and the next.
fn ifd(b: &[u8], at: usize) -> (std::collections::BTreeMap<u16, (u16, u32, u32)>, u32) {
    let n = le16(b, at) as usize;
    let mut m = std::collections::BTreeMap::new();
    let mut prev = 0;
    for i in 0..n {
        let e = at + 2 + i * 12;
        let tag = le16(b, e);
        assert!(tag > prev, "entries sorted by tag");
        prev = tag;
        m.insert(tag, (le16(b, e + 2), le32(b, e + 4), le32(b, e + 8)));
    }
    (m, le32(b, at + 2 + n * 12))
}

fn longs(b: &[u8], e: (u16, u32, u32)) -> Vec<u32> {
    assert_eq!(e.0, 4, "LONG");
    if e.1 == 1 {
        return vec![e.2];
    }
    (0..e.1 as usize)
        .map(|i| le32(b, e.2 as usize + 4 * i))
        .collect()
}

#[test]
fn cog_layout_is_the_one_gdal_writes() {
    let hf = Arc::new(random_field(1000, 700, 9));
    let src = MemorySource::new(hf.clone(), 256).unwrap();
    let path = tmp("layout.tif");
    write_cog(&src, &path, &CogOptions::default()).unwrap();
    let b = std::fs::read(&path).unwrap();
    assert_eq!(&b[..4], b"II*\0");
    // GDAL's structural metadata right after the header.
    let ghost = std::str::from_utf8(&b[8..8 + 43]).unwrap();
    assert!(
        ghost.starts_with("GDAL_STRUCTURAL_METADATA_SIZE="),
        "{ghost}"
    );
    let text = String::from_utf8_lossy(&b[8..200]);
    assert!(text.contains("LAYOUT=IFDS_BEFORE_DATA"));
    assert!(text.contains("BLOCK_ORDER=ROW_MAJOR"));
    assert!(text.contains("BLOCK_LEADER=SIZE_AS_UINT4"));
    assert!(text.contains("BLOCK_TRAILER=LAST_4_BYTES_REPEATED"));

    let mut at = le32(&b, 4) as usize;
    let mut images = Vec::new();
    while at != 0 {
        let (m, next) = ifd(&b, at);
        images.push((at, m));
        at = next as usize;
    }
    // Full resolution, then overviews halving down to one tile: 1000 → 500 → 250.
    let sizes: Vec<(u32, u32)> = images.iter().map(|(_, m)| (m[&256].2, m[&257].2)).collect();
    assert_eq!(sizes, [(1000, 700), (500, 350), (250, 175)]);
    let mut first_data = Vec::new();
    for (k, (ifd_at, m)) in images.iter().enumerate() {
        assert_eq!(m[&254].2, u32::from(k > 0), "NewSubfileType");
        assert_eq!((m[&322].2, m[&323].2), (256, 256), "tile size");
        assert_eq!(m[&258].2 & 0xffff, 32, "BitsPerSample");
        assert_eq!(m[&339].2 & 0xffff, 3, "SampleFormat float");
        assert_eq!(m[&277].2 & 0xffff, 1, "one band");
        assert_eq!(m[&259].2 & 0xffff, 1, "uncompressed");
        assert!(!m.contains_key(&273), "no strips");
        // Geokeys on the full-resolution image only, as GDAL writes them.
        assert_eq!(m.contains_key(&34735), k == 0);
        assert_eq!(m.contains_key(&33550), k == 0);
        let offs = longs(&b, m[&324]);
        let counts = longs(&b, m[&325]);
        let (w, h) = sizes[k];
        assert_eq!(offs.len() as u32, w.div_ceil(256) * h.div_ceil(256));
        assert!(counts.iter().all(|&c| c == 256 * 256 * 4));
        // Row-major tiles, contiguous, each with GDAL's 4-byte leader (its size) and
        // trailer (its last 4 bytes again); every IFD before every tile.
        assert!(offs.windows(2).all(|p| p[1] == p[0] + 256 * 256 * 4 + 8));
        for (&o, &c) in offs.iter().zip(&counts) {
            let (o, c) = (o as usize, c as usize);
            assert_eq!(le32(&b, o - 4) as usize, c, "leader");
            assert_eq!(b[o + c - 4..o + c], b[o + c..o + c + 4], "trailer");
        }
        assert!((*ifd_at as u32) < offs[0]);
        first_data.push(offs[0]);
    }
    // The smallest overview's data first, the full resolution last.
    assert!(first_data.windows(2).all(|p| p[0] > p[1]), "{first_data:?}");
    // IFDs in ascending order right after the header.
    assert!(images.windows(2).all(|p| p[0].0 < p[1].0));

    // The `tiff` crate, an independent reader, reads every level.
    let mut dec = tiff::decoder::Decoder::new(std::io::Cursor::new(&b[..])).unwrap();
    let mut k = 0;
    loop {
        let (w, h) = dec.dimensions().unwrap();
        assert_eq!((w, h), sizes[k]);
        let tiff::decoder::DecodingResult::F32(v) = dec.read_image().unwrap() else {
            panic!("f32 image")
        };
        assert_eq!(v, decimate(&hf, k as u32), "level {k}");
        if !dec.more_images() {
            break;
        }
        dec.next_image().unwrap();
        k += 1;
    }
    assert_eq!(k, 2);
    std::fs::remove_file(&path).unwrap();
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// tests/data/gdal_cog_*.tif were written by GDAL 3.6.2 (`gdal_translate -of COG`,
/// BLOCKSIZE=128, RESAMPLING=NEAREST, UTM 33N, 2 m pixels): 300×200, f32 heights
/// `((7x + 13z) mod 1000) / 4` with a -9999 NoData box at rows 50..70, columns
/// 100..140 (Deflate, predictor 3), and i16 `(3x + 5z) mod 3000 − 500` with rows 0..16
/// NoData (-32768; LZW, predictor 2).
#[test]
fn gdal_cogs_read_as_gdal_reads_them() {
    let opts = TiffSourceOptions {
        fill: Fill::Value(-1.0),
        ..Default::default()
    };
    let f = TiffSource::open(data("gdal_cog_f32_deflate.tif"), &opts).unwrap();
    assert_eq!(f.compression(), "deflate");
    assert_eq!(f.nodata_value(), Some(-9999.0));
    let i = f.info();
    assert_eq!(
        (i.width, i.depth, i.tile_width, i.tile_height),
        (300, 200, 128, 128)
    );
    assert_eq!(i.spacing, 2.0);
    assert_eq!(
        i.levels
            .iter()
            .map(|l| (l.width, l.depth))
            .collect::<Vec<_>>(),
        [(300, 200), (150, 100), (75, 50)]
    );
    let lv = levels(&f);
    let expect_f = |x: usize, z: usize| {
        if (50..70).contains(&z) && (100..140).contains(&x) {
            -1.0
        } else {
            ((x * 7 + z * 13) % 1000) as f32 * 0.25
        }
    };
    for (k, l) in lv.iter().enumerate() {
        let s = 1 << k;
        let w = i.levels[k].width as usize;
        for (n, &v) in l.iter().enumerate() {
            let (x, z) = ((n % w) * s, (n / w) * s);
            assert_eq!(v, expect_f(x, z), "level {k} sample ({x}, {z})");
        }
    }
    // NoData is counted per tile: the box lies in tile (0, 0) and (1, 0) of level 0.
    let mut buf = vec![0f32; 128 * 128];
    let r0 = f
        .read_tile(
            TileKey {
                level: 0,
                tx: 0,
                tz: 0,
            },
            &mut buf,
        )
        .unwrap();
    let r1 = f
        .read_tile(
            TileKey {
                level: 0,
                tx: 1,
                tz: 0,
            },
            &mut buf,
        )
        .unwrap();
    assert_eq!(r0.nodata + r1.nodata, 20 * 40);

    let g = TiffSource::open(data("gdal_cog_i16_lzw.tif"), &opts).unwrap();
    assert_eq!(g.compression(), "lzw");
    let lv = levels(&g);
    let w = g.info().width as usize;
    for (n, &v) in lv[0].iter().enumerate() {
        let (x, z) = (n % w, n / w);
        let e = if z < 16 {
            -1.0
        } else {
            ((x * 3 + z * 5) % 3000) as f32 - 500.0
        };
        assert_eq!(v, e, "i16 sample ({x}, {z})");
    }
}

#[test]
fn broken_files_are_errors_naming_file_and_tile() {
    let hf = Arc::new(random_field(300, 300, 3));
    let src = MemorySource::new(hf, 64).unwrap();
    let path = tmp("whole.tif");
    write_cog(&src, &path, &CogOptions::default()).unwrap();
    let b = std::fs::read(&path).unwrap();

    // Truncated in the full-resolution data (the last part of the file): the file
    // opens (its IFDs come first), the lost tiles are errors, the others read.
    let cut = tmp("cut.tif");
    std::fs::write(&cut, &b[..b.len() - 64 * 64 * 4 * 3]).unwrap();
    let t = TiffSource::open(&cut, &TiffSourceOptions::default()).unwrap();
    let mut buf = vec![0f32; 64 * 64];
    let last = TileKey {
        level: 0,
        tx: 4,
        tz: 4,
    };
    match t.read_tile(last, &mut buf) {
        Err(e @ StreamError::Tile { .. }) => {
            let m = e.to_string();
            assert!(
                m.contains("cut.tif") && m.contains("level 0 tile (4, 4)"),
                "{m}"
            );
        }
        other => panic!("{other:?}"),
    }
    assert!(t
        .read_tile(
            TileKey {
                level: 0,
                tx: 0,
                tz: 0
            },
            &mut buf
        )
        .is_ok());
    assert!(t
        .read_tile(
            TileKey {
                level: 2,
                tx: 0,
                tz: 0
            },
            &mut buf
        )
        .is_ok());

    // Truncated in the header, garbage, empty, a strip GeoTIFF: format errors.
    for (name, bytes) in [
        ("head.tif", b[..100].to_vec()),
        ("garbage.tif", vec![0x5a; 5000]),
        ("empty.tif", vec![]),
    ] {
        let p = tmp(name);
        std::fs::write(&p, bytes).unwrap();
        let e = TiffSource::open(&p, &TiffSourceOptions::default())
            .err()
            .unwrap();
        assert!(e.to_string().contains(name), "{e}");
    }
    // What `Heightfield::write_geotiff` writes is tiled with overviews: it streams.
    let saved = tmp("saved.tif");
    Heightfield::flat(600, 300, 1.0)
        .unwrap()
        .write_geotiff(&saved)
        .unwrap();
    let s = TiffSource::open(&saved, &TiffSourceOptions::default()).unwrap();
    assert_eq!(s.report().layout, "tiles");
    assert_eq!(s.info().levels.len(), 3, "{:?}", s.info().levels);

    // Every single-byte corruption of the header and IFDs is an error or reads: never
    // a panic, never a huge allocation.
    let ifd_end = le32(&b, 4) as usize + 2000;
    let mut rng = SplitMix64::new(11);
    let p = tmp("flip.tif");
    for _ in 0..300 {
        let mut c = b[..].to_vec();
        let at = rng.range_u32(0, ifd_end as u32) as usize;
        c[at] = rng.next_u64() as u8;
        std::fs::write(&p, &c).unwrap();
        if let Ok(s) = TiffSource::open(&p, &TiffSourceOptions::default()) {
            let info = s.info().clone();
            let mut buf = vec![0f32; info.tile_samples()];
            for (k, l) in info.levels.iter().enumerate() {
                let _ = s.read_tile(
                    TileKey {
                        level: k as u32,
                        tx: l.tiles_x - 1,
                        tz: 0,
                    },
                    &mut buf,
                );
            }
        }
    }
}

/// A source whose tile (1, 1) of level 0 cannot be read.
struct Failing(MemorySource);

impl HeightSource for Failing {
    fn info(&self) -> &SourceInfo {
        self.0.info()
    }
    fn read_tile(&self, key: TileKey, out: &mut [f32]) -> Result<TileRead, StreamError> {
        if key
            == (TileKey {
                level: 0,
                tx: 1,
                tz: 1,
            })
        {
            return Err(StreamError::InvalidRequest("disk on fire".into()));
        }
        self.0.read_tile(key, out)
    }
}

#[test]
fn a_failed_write_leaves_the_old_file() {
    let path = tmp("keep.tif");
    std::fs::write(&path, b"old contents").unwrap();
    let src = Failing(MemorySource::new(Arc::new(random_field(100, 100, 1)), 32).unwrap());
    let e = write_cog(&src, &path, &CogOptions::default()).unwrap_err();
    assert!(e.to_string().contains("disk on fire"));
    assert_eq!(std::fs::read(&path).unwrap(), b"old contents");
    let dir = path.parent().unwrap();
    let leftovers: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("keep.tif."))
        .collect();
    assert!(leftovers.is_empty(), "temporary file left behind");
}

/// More GDAL 3.6.2 files of the same f32 raster (no NoData): a ZSTD + predictor 3 COG
/// written as BigTIFF, and a plain tiled GTiff (64² Deflate tiles) whose internal
/// overviews `gdaladdo -r average 2 4` added.
#[test]
fn gdal_bigtiff_zstd_and_averaged_overviews() {
    let f = |x: usize, z: usize| ((x * 7 + z * 13) % 1000) as f32 * 0.25;
    let z = TiffSource::open(data("gdal_cog_f32_zstd_bigtiff.tif"), &Default::default()).unwrap();
    assert!(z.is_bigtiff());
    assert_eq!(z.compression(), "zstd");
    let lv = levels(&z);
    for (n, &v) in lv[0].iter().enumerate() {
        assert_eq!(v, f(n % 300, n / 300));
    }
    for (k, l) in lv.iter().enumerate().skip(1) {
        let (s, w) = (1 << k, z.info().levels[k].width as usize);
        for (n, &v) in l.iter().enumerate() {
            assert_eq!(v, f((n % w) * s, (n / w) * s), "level {k}");
        }
    }

    let a = TiffSource::open(
        data("gdal_tiled_f32_average_overviews.tif"),
        &Default::default(),
    )
    .unwrap();
    assert!(a.warnings().is_empty(), "{:?}", a.warnings());
    assert_eq!((a.info().tile_width, a.info().levels.len()), (64, 3));
    let lv = levels(&a);
    for (n, &v) in lv[0].iter().enumerate() {
        assert_eq!(v, f(n % 300, n / 300));
    }
    // Overview samples are the means of their 2ᵏ × 2ᵏ blocks.
    for (k, l) in lv.iter().enumerate().skip(1) {
        let (s, w) = (1usize << k, a.info().levels[k].width as usize);
        for (n, &v) in l.iter().enumerate() {
            let (i, j) = (n % w, n / w);
            let mut sum = 0f64;
            for dz in 0..s {
                for dx in 0..s {
                    sum += f(i * s + dx, j * s + dz) as f64;
                }
            }
            let mean = sum / (s * s) as f64;
            assert!(
                (v as f64 - mean).abs() < 1e-3,
                "level {k} ({i}, {j}): {v} vs {mean}"
            );
        }
    }
}

/// The one-pass converter writes, from any source's full resolution, the file
/// `write_cog` writes from the same heights in memory (uncompressed), byte for byte.
#[test]
fn streaming_conversion_equals_the_in_memory_write() {
    use terrane::stream::convert_cog;
    for (name, tile) in [
        ("gdal_tiled_f32_average_overviews.tif", 64),
        ("gdal_cog_f32_zstd_bigtiff.tif", 16),
        ("gdal_cog_i16_lzw.tif", 256),
    ] {
        let src = TiffSource::open(data(name), &Default::default()).unwrap();
        let a = tmp(&format!("conv-{tile}.tif"));
        let rep = convert_cog(&src, &a, tile, &CogOptions::default()).unwrap();
        let (hf, _) = Heightfield::from_geotiff_path(data(name), &Default::default()).unwrap();
        let mem = MemorySource::new(Arc::new(hf), tile).unwrap();
        let b = tmp(&format!("mem-{tile}.tif"));
        write_cog(&mem, &b, &CogOptions::default()).unwrap();
        let (ba, bb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        if name.contains("i16") {
            // NoData rows: the in-memory reader fills them from their nearest valid
            // sample, the streaming source with its fill value; compare elsewhere.
            let back = TiffSource::open(&a, &Default::default()).unwrap();
            let lv = levels(&back);
            let want = levels(&mem);
            let w = back.info().width as usize;
            for (n, (x, y)) in lv[0].iter().zip(&want[0]).enumerate() {
                if n / w >= 16 {
                    assert_eq!(x, y, "sample {n}");
                }
            }
        } else {
            assert_eq!(ba.len(), bb.len(), "{name}");
            assert!(ba == bb, "{name}: the files differ");
        }
        assert_eq!(rep.file_bytes, ba.len() as u64);
        // Compressed through the spool: again the in-memory write's file, and no spool
        // left beside it.
        let deflate = CogOptions {
            compression: terrane::stream::CogCompression::Deflate,
            ..Default::default()
        };
        let ad = tmp(&format!("conv-deflate-{tile}.tif"));
        let rep = convert_cog(&src, &ad, tile, &deflate).unwrap();
        let bd = tmp(&format!("mem-deflate-{tile}.tif"));
        write_cog(&mem, &bd, &deflate).unwrap();
        let (ba, bb) = (std::fs::read(&ad).unwrap(), std::fs::read(&bd).unwrap());
        assert_eq!(rep.file_bytes, ba.len() as u64);
        if !name.contains("i16") {
            assert!(ba == bb, "{name}: the Deflate files differ");
        }
        assert_eq!(
            levels(&TiffSource::open(&ad, &Default::default()).unwrap()),
            levels(&TiffSource::open(&a, &Default::default()).unwrap()),
            "{name}: Deflate and uncompressed conversions hold different samples"
        );
        let spool = ad.parent().unwrap().join(format!(
            ".{}.{}.spool",
            ad.file_name().unwrap().to_string_lossy(),
            std::process::id()
        ));
        assert!(!spool.exists(), "{} was left", spool.display());
        // A BigTIFF conversion reads back the same.
        let c = tmp(&format!("conv-big-{tile}.tif"));
        convert_cog(
            &src,
            &c,
            tile,
            &CogOptions {
                bigtiff: true,
                ..Default::default()
            },
        )
        .unwrap();
        let back = TiffSource::open(&c, &Default::default()).unwrap();
        assert!(back.is_bigtiff());
        assert_eq!(
            levels(&back),
            levels(&TiffSource::open(&a, &Default::default()).unwrap())
        );
    }
}

/// The page atlas against a model of its policy: a free slot first, else the least
/// recently used slot not used this frame (lowest slot on a tie); never a slot the
/// frame uses; the indirection table always says where every page is.
#[test]
fn page_atlas_follows_its_policy() {
    use std::collections::BTreeMap;
    use terrane::stream::{PageAtlas, Placed};
    let info = SourceInfo::new(2049, 1500, 128, 1.0, glam::DVec3::ZERO).unwrap();
    let slots = 24;
    let mut atlas = PageAtlas::new(&info, slots);
    // Model: key → (slot, last frame used).
    let mut model: BTreeMap<TileKey, (u32, u64)> = BTreeMap::new();
    let mut rng = SplitMix64::new(21);
    let keys: Vec<TileKey> = info
        .levels
        .iter()
        .enumerate()
        .flat_map(|(k, l)| {
            (0..l.tiles_z).flat_map(move |tz| {
                (0..l.tiles_x).map(move |tx| TileKey {
                    level: k as u32,
                    tx,
                    tz,
                })
            })
        })
        .collect();
    for frame in 1..=300u64 {
        atlas.begin_frame();
        let n = rng.range_u32(0, 30) as usize;
        let mut used = std::collections::BTreeSet::new();
        for _ in 0..n {
            let key = keys[rng.range_u32(0, keys.len() as u32 - 1) as usize];
            let got = atlas.place(key);
            let want = if let Some(e) = model.get_mut(&key) {
                e.1 = frame;
                Placed::Resident(e.0)
            } else if (model.len() as u32) < slots {
                let taken: Vec<u32> = model.values().map(|e| e.0).collect();
                let s = (0..slots).find(|s| !taken.contains(s)).unwrap();
                model.insert(key, (s, frame));
                Placed::Upload(s)
            } else {
                let victim = model
                    .iter()
                    .filter(|(_, e)| e.1 < frame)
                    .min_by_key(|(_, e)| (e.1, e.0))
                    .map(|(k, e)| (*k, e.0));
                match victim {
                    Some((vk, s)) => {
                        model.remove(&vk);
                        model.insert(key, (s, frame));
                        Placed::Upload(s)
                    }
                    None => Placed::Full,
                }
            };
            assert_eq!(got, want, "frame {frame}, {key:?}");
            if got != Placed::Full {
                used.insert(key);
            }
            atlas.validate().unwrap();
        }
        // Every page this frame placed still has its slot, and the table says so.
        for k in &used {
            let s = atlas.slot(*k).expect("a page in use was evicted");
            assert_eq!(atlas.table()[atlas.table_index(*k).unwrap()], s);
        }
        if frame % 50 == 0 {
            if let Some((&k, _)) = model.iter().next() {
                atlas.remove(k);
                model.remove(&k);
                assert_eq!(atlas.slot(k), None);
                atlas.validate().unwrap();
            }
        }
    }
    assert_eq!(
        atlas.table_index(TileKey {
            level: 99,
            tx: 0,
            tz: 0
        }),
        None
    );
}

/// A source that panics reading tile (2, 0) of level 0, and counts nothing else.
struct Panicking(MemorySource);

impl HeightSource for Panicking {
    fn info(&self) -> &SourceInfo {
        self.0.info()
    }
    fn read_tile(&self, key: TileKey, out: &mut [f32]) -> Result<TileRead, StreamError> {
        if (key.level, key.tx, key.tz) == (0, 2, 0) {
            panic!("bad sector");
        }
        self.0.read_tile(key, out)
    }
}

/// A loader that panics fails its tile (logged once, never retried); the loaders and
/// the cache go on serving every other tile.
#[test]
fn a_panicking_source_fails_one_tile_not_the_cache() {
    let src = Arc::new(Panicking(
        MemorySource::new(Arc::new(random_field(160, 96, 3)), 32).unwrap(),
    ));
    // Pinned levels are read when the cache opens: a panic there is an error, not a
    // crash.
    let pinned = PageCache::new(src.clone(), PageCacheOptions::default());
    let e = pinned
        .err()
        .expect("the pinned level 0 holds the panicking tile");
    assert!(e.to_string().contains("bad sector"), "{e}");
    let opts = PageCacheOptions {
        loader_threads: 1,
        pinned_tiles_per_level: 0,
        ..PageCacheOptions::default()
    };
    let mut c = PageCache::new(src, opts).unwrap();
    c.begin_frame();
    let key = |tx| TileKey {
        level: 0,
        tx,
        tz: 0,
    };
    for tx in 0..5 {
        assert!(c.request(key(tx)));
    }
    c.wait_idle();
    assert!(c.has_failed(key(2)));
    let errors = c.take_errors();
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0].contains("bad sector"), "{errors:?}");
    for tx in [0, 1, 3, 4] {
        assert!(c.is_resident(key(tx)), "tile {tx}");
    }
    // The same (only) loader thread still reads.
    c.begin_frame();
    assert!(c.request(TileKey {
        level: 0,
        tx: 0,
        tz: 1
    }));
    c.wait_idle();
    assert!(c.is_resident(TileKey {
        level: 0,
        tx: 0,
        tz: 1
    }));
    assert!(!c.request(key(2)), "a failed tile is not retried");
}

/// A constant source of many small tiles (16² samples).
struct Flat(SourceInfo);

impl HeightSource for Flat {
    fn info(&self) -> &SourceInfo {
        &self.0
    }
    fn read_tile(&self, key: TileKey, out: &mut [f32]) -> Result<TileRead, StreamError> {
        out.fill(key.tx as f32);
        Ok(TileRead::default())
    }
}

/// With 10⁵ resident pages, each of another 10⁵ loads evicts the least recently used
/// page in O(log n) (a scan per eviction would be 10¹⁰ steps here), in exactly the
/// order of a brute-force scan: oldest frame first, then the smallest key.
#[test]
fn the_page_cache_evicts_in_lru_order_with_1e5_resident_pages() {
    let info = SourceInfo::new(16 * 640, 16 * 320, 16, 1.0, glam::DVec3::ZERO).unwrap();
    let page = 16 * 16 * 4;
    let n = 100_000u64;
    let opts = PageCacheOptions {
        budget_bytes: n * page,
        pinned_tiles_per_level: 0,
        loader_threads: 2,
        max_in_flight: 4096,
    };
    let mut c = PageCache::new(Arc::new(Flat(info.clone())), opts).unwrap();
    let keys: Vec<TileKey> = info.level_keys(0).collect();
    assert!(keys.len() as u64 >= 2 * n);
    // Fill the budget over 25 frames, 4000 pages a frame.
    for chunk in keys[..n as usize].chunks(4000) {
        c.begin_frame();
        for &k in chunk {
            assert!(c.request(k));
        }
        c.wait_idle();
    }
    assert_eq!(c.stats().resident, n);
    // Use a few old pages again: they move to the back of the order.
    c.begin_frame();
    let reused: Vec<TileKey> = keys[..n as usize].iter().step_by(997).copied().collect();
    for &k in &reused {
        assert!(c.touch(k));
    }
    // The next frame's loads evict the oldest frames' pages first, smallest key first.
    c.begin_frame();
    for &k in &keys[n as usize..n as usize + 4000] {
        assert!(c.request(k));
    }
    c.wait_idle();
    let evicted: Vec<TileKey> = keys[..n as usize]
        .iter()
        .copied()
        .filter(|k| !c.is_resident(*k))
        .collect();
    // The model: every page's (last frame used, key), oldest first.
    let mut model: Vec<(u64, TileKey)> = keys[..n as usize]
        .iter()
        .enumerate()
        .map(|(i, &k)| {
            let frame = if reused.contains(&k) {
                26
            } else {
                i as u64 / 4000 + 1
            };
            (frame, k)
        })
        .collect();
    model.sort();
    let mut expect: Vec<TileKey> = model[..4000].iter().map(|e| e.1).collect();
    expect.sort();
    let mut got = evicted.clone();
    got.sort();
    assert_eq!(got, expect);
    assert_eq!(c.stats().resident, n);
    // Another 10⁵ loads over 25 frames: never over budget, every new page resident.
    for chunk in keys[n as usize + 4000..(2 * n) as usize].chunks(4000) {
        c.begin_frame();
        for &k in chunk {
            assert!(c.request(k));
        }
        c.wait_idle();
        assert!(chunk.iter().all(|k| c.is_resident(*k)));
        assert!(c.stats().resident <= n);
    }
}

/// Tile payloads corrupted (byte flips inside compressed tiles, truncations), for
/// Deflate and uncompressed files: every tile of every level reads or fails with an
/// error naming the file and the tile; never a panic.
#[test]
fn corrupt_tile_payloads_are_errors_naming_file_and_tile() {
    let hf = Arc::new(random_field(150, 110, 9));
    let mut rng = SplitMix64::new(77);
    for compression in [CogCompression::Deflate, CogCompression::None] {
        let clean = tmp(&format!("payload-{compression:?}.tif"));
        let src = MemorySource::new(hf.clone(), 32).unwrap();
        write_cog(
            &src,
            &clean,
            &CogOptions {
                compression,
                bigtiff: false,
            },
        )
        .unwrap();
        let good = std::fs::read(&clean).unwrap();
        // The tile data follows the header and the IFDs (under 2 KiB here): corrupt
        // only the data.
        let data_start = 2048;
        assert!(good.len() > 4 * data_start);
        let path = tmp(&format!("payload-{compression:?}-bad.tif"));
        let mut errors = 0;
        for round in 0..120 {
            let mut bad = good.clone();
            if round % 10 == 9 {
                bad.truncate(rng.range_u32(data_start as u32, good.len() as u32) as usize);
            } else {
                for _ in 0..3 {
                    // (range_u32 includes its upper bound.)
                    let at = rng.range_u32(data_start as u32, good.len() as u32 - 1) as usize;
                    bad[at] ^= 1u8 << rng.range_u32(0, 7);
                }
            }
            std::fs::write(&path, &bad).unwrap();
            let Ok(s) = TiffSource::open(&path, &TiffSourceOptions::default()) else {
                continue;
            };
            let info = s.info().clone();
            let mut buf = vec![0f32; info.tile_samples()];
            for key in info.all_keys() {
                if let Err(e) = s.read_tile(key, &mut buf) {
                    errors += 1;
                    let m = e.to_string();
                    assert!(m.contains("payload-") && m.contains("tile"), "{m}");
                }
            }
        }
        if compression == CogCompression::Deflate {
            assert!(errors > 0, "no corruption was detected at all");
        }
    }
}
