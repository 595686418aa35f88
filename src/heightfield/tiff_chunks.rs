//! Reading a single-band TIFF raster chunk by chunk (strips or tiles), as GDAL does:
//!
//! * **Sparse chunks** (offset or byte count 0, which GDAL writes with `SPARSE_OK`) are
//!   NoData, not a decode error.
//! * **ZSTD** chunks (compression 50000, common in GDAL's COGs) are decoded here with
//!   the pure-Rust `ruzstd`, including the horizontal (2) and floating-point (3)
//!   predictors; every other compression goes through the `tiff` crate's chunk reader.
//! * **NoData is compared in the band's sample type**: GDAL casts its NoData value to
//!   the band type before comparing, so a float32 band whose NoData is written as
//!   `-3.4e+38` matches the samples stored as `-3.4e38f32`. A value that the type cannot
//!   hold (a fraction or an out-of-range number for an integer band) matches nothing.
//! * A chunk that fails to decode is named in the error (strip or tile index and its
//!   pixel rectangle).

use super::HeightfieldError;
use std::io::{Cursor, Read};
use tiff::decoder::{ChunkType, Decoder, DecodingResult};
use tiff::tags::Tag;

/// TIFF compression code of Zstandard (GDAL, libtiff).
pub(crate) const COMPRESSION_ZSTD: u16 = 50000;

/// Band sample type (TIFF SampleFormat × BitsPerSample).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum SampleType {
    U8,
    U16,
    U32,
    U64,
    I8,
    I16,
    I32,
    I64,
    F16,
    F32,
    F64,
}

impl SampleType {
    /// From SampleFormat (1 unsigned, 2 signed, 3 float) and bits per sample.
    pub(crate) fn new(format: u16, bits: u8) -> Option<Self> {
        use SampleType as S;
        Some(match (format, bits) {
            (1, 8) => S::U8,
            (1, 16) => S::U16,
            (1, 32) => S::U32,
            (1, 64) => S::U64,
            (2, 8) => S::I8,
            (2, 16) => S::I16,
            (2, 32) => S::I32,
            (2, 64) => S::I64,
            (3, 16) => S::F16,
            (3, 32) => S::F32,
            (3, 64) => S::F64,
            _ => return None,
        })
    }

    /// Bytes per sample.
    pub(crate) fn bytes(self) -> usize {
        use SampleType as S;
        match self {
            S::U8 | S::I8 => 1,
            S::U16 | S::I16 | S::F16 => 2,
            S::U32 | S::I32 | S::F32 => 4,
            S::U64 | S::I64 | S::F64 => 8,
        }
    }

    /// The report's format name, e.g. `"geotiff-f32"`.
    pub(super) fn name(self) -> &'static str {
        use SampleType as S;
        match self {
            S::U8 => "geotiff-u8",
            S::U16 => "geotiff-u16",
            S::U32 => "geotiff-u32",
            S::U64 => "geotiff-u64",
            S::I8 => "geotiff-i8",
            S::I16 => "geotiff-i16",
            S::I32 => "geotiff-i32",
            S::I64 => "geotiff-i64",
            S::F16 => "geotiff-f16",
            S::F32 => "geotiff-f32",
            S::F64 => "geotiff-f64",
        }
    }

    /// Integer range, for the integer types.
    fn int_range(self) -> Option<(i128, i128)> {
        use SampleType as S;
        Some(match self {
            S::U8 => (0, u8::MAX as i128),
            S::U16 => (0, u16::MAX as i128),
            S::U32 => (0, u32::MAX as i128),
            S::U64 => (0, u64::MAX as i128),
            S::I8 => (i8::MIN as i128, i8::MAX as i128),
            S::I16 => (i16::MIN as i128, i16::MAX as i128),
            S::I32 => (i32::MIN as i128, i32::MAX as i128),
            S::I64 => (i64::MIN as i128, i64::MAX as i128),
            _ => return None,
        })
    }
}

/// A NoData value cast to the band's sample type, the way GDAL compares it.
#[derive(Clone, Copy, Debug)]
pub(crate) enum NoData {
    /// No NoData value (NaN samples of float bands are still missing).
    Unset,
    /// The value cannot be represented in the band type: no sample matches.
    Never,
    /// An integer band's NoData.
    Int(i128),
    /// A float band's NoData, already rounded to the band's precision.
    Float(f64),
    /// NaN: float samples that are NaN (always missing anyway).
    NaN,
}

impl NoData {
    /// Whether a decoded sample is missing (NaN, or equal to the NoData value).
    pub(crate) fn is_missing(self, v: f64) -> bool {
        v.is_nan()
            || match self {
                NoData::Int(n) => v == n as f64,
                NoData::Float(f) => v == f,
                NoData::Unset | NoData::Never | NoData::NaN => false,
            }
    }

    /// `value` cast to `ty` as GDAL does.
    pub(crate) fn new(value: Option<f64>, ty: SampleType) -> Self {
        let Some(v) = value else {
            return NoData::Unset;
        };
        if v.is_nan() {
            return NoData::NaN;
        }
        match ty.int_range() {
            Some((lo, hi)) => {
                if v.is_finite() && v.fract() == 0.0 && v >= lo as f64 && v <= hi as f64 {
                    NoData::Int(v as i128)
                } else {
                    NoData::Never
                }
            }
            None => match ty {
                // f16 bands: compared at f32 precision (f16 values are exact in f32).
                SampleType::F16 | SampleType::F32 => NoData::Float(v as f32 as f64),
                _ => NoData::Float(v),
            },
        }
    }
}

/// The raster read: heights in stored units (0 where missing) and a validity mask.
pub(super) struct Raster {
    pub heights: Vec<f32>,
    pub valid: Vec<bool>,
    /// Chunks absent from the file (sparse), read as NoData.
    pub sparse_chunks: u64,
}

/// Where chunk `i` lies in the raster and how large its stored block is.
#[derive(Clone, Copy, Debug)]
struct ChunkRect {
    x: u32,
    y: u32,
    /// Pixels of data (the block cropped to the raster).
    w: u32,
    h: u32,
    /// Samples per stored row (a tile's full width; the raster's width for strips).
    stride: u32,
    /// Rows stored (a tile's full height; the strip's rows).
    rows: u32,
}

struct Layout {
    kind: &'static str,
    /// Block size: tile width × height, or raster width × rows per strip.
    bw: u32,
    bh: u32,
    across: u32,
    count: u32,
    w: u32,
    h: u32,
}

impl Layout {
    fn rect(&self, i: u32) -> ChunkRect {
        let (cx, cy) = (i % self.across, i / self.across);
        let (x, y) = (cx * self.bw, cy * self.bh);
        let w = self.bw.min(self.w - x);
        let h = self.bh.min(self.h - y);
        if self.kind == "strip" {
            ChunkRect {
                x,
                y,
                w,
                h,
                stride: self.w,
                rows: h,
            }
        } else {
            ChunkRect {
                x,
                y,
                w,
                h,
                stride: self.bw,
                rows: self.bh,
            }
        }
    }

    fn describe(&self, i: u32) -> String {
        let r = self.rect(i);
        format!(
            "{} {i} of {} (pixels x {}..{}, y {}..{})",
            self.kind,
            self.count,
            r.x,
            r.x + r.w,
            r.y,
            r.y + r.h
        )
    }
}

fn tiff_msg(e: tiff::TiffError) -> String {
    e.to_string()
}

/// Read every chunk of the current image into a raster of `w × h` samples.
///
/// `bytes` is the whole file (for the chunks this module decodes itself);
/// `compression` and `predictor` are the image's tags.
pub(super) fn read_raster(
    dec: &mut Decoder<Cursor<&[u8]>>,
    bytes: &[u8],
    (w, h): (u32, u32),
    ty: SampleType,
    compression: u16,
    predictor: u16,
    nodata: Option<f64>,
) -> Result<Raster, HeightfieldError> {
    let err = |m: String| HeightfieldError::Decode(format!("TIFF: {m}"));
    let (bw, bh) = dec.chunk_dimensions();
    let kind = match dec.get_chunk_type() {
        ChunkType::Strip => "strip",
        ChunkType::Tile => "tile",
    };
    if bw == 0 || bh == 0 {
        return Err(err(format!("{kind} size {bw}×{bh}")));
    }
    let (bw, bh) = if kind == "strip" {
        (w, bh.min(h))
    } else {
        (bw, bh)
    };
    // A tile far larger than the raster is a corrupt header, not a reason to allocate.
    let block = bw as u64 * bh as u64 * ty.bytes() as u64;
    let limit = (w as u64 * h as u64 * ty.bytes() as u64).saturating_mul(4) + (64 << 20);
    if block > limit {
        return Err(err(format!(
            "{kind}s of {bw}×{bh} samples for a {w}×{h} raster"
        )));
    }
    let across = w.div_ceil(bw);
    let down = h.div_ceil(bh);
    let count = across
        .checked_mul(down)
        .ok_or_else(|| err(format!("{across}×{down} {kind}s is too many")))?;
    let layout = Layout {
        kind,
        bw,
        bh,
        across,
        count,
        w,
        h,
    };
    let (off_tag, count_tag) = if kind == "strip" {
        (Tag::StripOffsets, Tag::StripByteCounts)
    } else {
        (Tag::TileOffsets, Tag::TileByteCounts)
    };
    let tag_vec = |dec: &mut Decoder<Cursor<&[u8]>>, tag: Tag| -> Result<Vec<u64>, _> {
        match dec.find_tag(tag).map_err(tiff_msg).map_err(err)? {
            Some(v) => v.into_u64_vec().map_err(tiff_msg).map_err(err),
            None => Ok(Vec::new()),
        }
    };
    let offsets = tag_vec(dec, off_tag)?;
    let counts = tag_vec(dec, count_tag)?;
    if offsets.len() < count as usize || counts.len() < count as usize {
        return Err(err(format!(
            "a {w}×{h} raster in {kind}s of {bw}×{bh} needs {count} {kind} offsets and byte counts; the file has {} and {}",
            offsets.len(),
            counts.len()
        )));
    }
    // An uncompressed raster cannot be larger than the file: refuse a corrupt size
    // before allocating for it (sparse chunks take no room, so only present ones count).
    if compression == 1 {
        let need: u64 = (0..count)
            .filter(|&i| offsets[i as usize] != 0 && counts[i as usize] != 0)
            .map(|i| {
                let r = layout.rect(i);
                r.stride as u64 * r.rows as u64 * ty.bytes() as u64
            })
            .sum();
        if need > bytes.len() as u64 {
            return Err(err(format!(
                "a {w}×{h} raster of {}-byte samples needs {need} bytes in its {kind}s; the file has {}",
                ty.bytes(),
                bytes.len()
            )));
        }
    }

    let n = w as usize * h as usize;
    let mut heights = vec![0.0f32; n];
    let mut valid = vec![false; n];
    let nd = NoData::new(nodata, ty);
    let little = bytes.starts_with(b"II");
    let mut sparse = 0u64;
    for i in 0..count {
        let rect = layout.rect(i);
        if offsets[i as usize] == 0 || counts[i as usize] == 0 {
            sparse += 1;
            continue;
        }
        let at = |m: String| err(format!("{}: {m}", layout.describe(i)));
        let values: Vec<f64> = if compression == COMPRESSION_ZSTD {
            let (off, len) = (offsets[i as usize], counts[i as usize]);
            let end = off.checked_add(len).filter(|&e| e <= bytes.len() as u64);
            let Some(end) = end else {
                return Err(at(format!(
                    "{len} bytes at offset {off} run past the end of the file ({} bytes)",
                    bytes.len()
                )));
            };
            let raw = &bytes[off as usize..end as usize];
            let need = rect.stride as usize * rect.rows as usize * ty.bytes();
            let mut data = zstd_block(raw, need).map_err(&at)?;
            // The last strip may hold fewer rows than rows-per-strip; a tile is whole.
            let got_rows = data.len() / (rect.stride as usize * ty.bytes());
            if got_rows < rect.h as usize {
                return Err(at(format!(
                    "decompressed to {} bytes; its {}×{} samples need {}",
                    data.len(),
                    rect.stride,
                    rect.h,
                    rect.stride as usize * rect.h as usize * ty.bytes()
                )));
            }
            data.truncate(got_rows * rect.stride as usize * ty.bytes());
            undo_predictor(&mut data, predictor, rect.stride as usize, ty, little).map_err(&at)?;
            samples_from_bytes(&data, ty, little, predictor == 3)
        } else {
            let img = dec.read_chunk(i).map_err(|e| at(tiff_msg(e)))?;
            decoded_values(img)
        };
        // `tiff` returns a chunk cropped to the raster; ours keep the stored stride.
        let stride = if values.len() >= rect.stride as usize * rect.h as usize {
            rect.stride as usize
        } else if values.len() >= rect.w as usize * rect.h as usize {
            rect.w as usize
        } else {
            return Err(at(format!(
                "decoded {} samples for {}×{}",
                values.len(),
                rect.w,
                rect.h
            )));
        };
        for row in 0..rect.h as usize {
            let src = &values[row * stride..][..rect.w as usize];
            let dst = (rect.y as usize + row) * w as usize + rect.x as usize;
            for (k, &v) in src.iter().enumerate() {
                if !nd.is_missing(v) {
                    heights[dst + k] = v as f32;
                    valid[dst + k] = true;
                }
            }
        }
    }
    Ok(Raster {
        heights,
        valid,
        sparse_chunks: sparse,
    })
}

/// A chunk the `tiff` crate decoded, as f64 values (exact for every type but 64-bit
/// integers beyond 2⁵³, which no DEM holds).
fn decoded_values(img: DecodingResult) -> Vec<f64> {
    use DecodingResult as D;
    match img {
        D::U8(v) => v.into_iter().map(f64::from).collect(),
        D::U16(v) => v.into_iter().map(f64::from).collect(),
        D::U32(v) => v.into_iter().map(f64::from).collect(),
        D::U64(v) => v.into_iter().map(|x| x as f64).collect(),
        D::I8(v) => v.into_iter().map(f64::from).collect(),
        D::I16(v) => v.into_iter().map(f64::from).collect(),
        D::I32(v) => v.into_iter().map(f64::from).collect(),
        D::I64(v) => v.into_iter().map(|x| x as f64).collect(),
        D::F16(v) => v.into_iter().map(|x| x.to_f64()).collect(),
        D::F32(v) => v.into_iter().map(f64::from).collect(),
        D::F64(v) => v,
    }
}

/// Decompress one Zstandard chunk, reading at most `need` bytes of output (a chunk
/// never holds more than its block; more is ignored, not allocated).
pub(crate) fn zstd_block(raw: &[u8], need: usize) -> Result<Vec<u8>, String> {
    let mut src = raw;
    let dec =
        ruzstd::decoding::StreamingDecoder::new(&mut src).map_err(|e| format!("ZSTD: {e}"))?;
    let mut out = Vec::with_capacity(need);
    dec.take(need as u64)
        .read_to_end(&mut out)
        .map_err(|e| format!("ZSTD: {e}"))?;
    Ok(out)
}

/// Undo TIFF predictor 2 (horizontal differencing of samples) or 3 (floating point:
/// byte planes, most significant first, then byte differencing) on rows of `stride`
/// samples. Predictor 3 leaves each sample's bytes big-endian.
pub(crate) fn undo_predictor(
    data: &mut [u8],
    predictor: u16,
    stride: usize,
    ty: SampleType,
    little: bool,
) -> Result<(), String> {
    let bps = ty.bytes();
    let row_bytes = stride * bps;
    match predictor {
        1 => {}
        2 => {
            for row in data.chunks_exact_mut(row_bytes) {
                match bps {
                    1 => {
                        for i in 1..row.len() {
                            row[i] = row[i].wrapping_add(row[i - 1]);
                        }
                    }
                    2 => hdiff::<2>(row, little),
                    4 => hdiff::<4>(row, little),
                    8 => hdiff::<8>(row, little),
                    _ => unreachable!("sample sizes are 1, 2, 4 or 8 bytes"),
                }
            }
        }
        3 => {
            if !matches!(ty, SampleType::F16 | SampleType::F32 | SampleType::F64) {
                return Err("the floating-point predictor (3) on an integer band".into());
            }
            let mut tmp = vec![0u8; row_bytes];
            for row in data.chunks_exact_mut(row_bytes) {
                for i in 1..row.len() {
                    row[i] = row[i].wrapping_add(row[i - 1]);
                }
                tmp.copy_from_slice(row);
                for s in 0..stride {
                    for b in 0..bps {
                        row[s * bps + b] = tmp[b * stride + s];
                    }
                }
            }
        }
        p => return Err(format!("predictor {p} (supported: 1 none, 2, 3)")),
    }
    Ok(())
}

/// Horizontal differencing undone on `N`-byte integers of the file's byte order.
fn hdiff<const N: usize>(row: &mut [u8], little: bool) {
    let get = |b: &[u8]| -> u64 {
        let mut v = 0u64;
        for k in 0..N {
            let byte = if little { b[N - 1 - k] } else { b[k] };
            v = (v << 8) | byte as u64;
        }
        v
    };
    let mask = if N == 8 {
        u64::MAX
    } else {
        (1u64 << (N * 8)) - 1
    };
    let mut prev = get(&row[..N]);
    for s in row.chunks_exact_mut(N).skip(1) {
        let v = get(s).wrapping_add(prev) & mask;
        for k in 0..N {
            let byte = (v >> (8 * k)) as u8;
            if little {
                s[k] = byte;
            } else {
                s[N - 1 - k] = byte;
            }
        }
        prev = v;
    }
}

/// Samples from raw bytes: the file's byte order, or big-endian after predictor 3.
pub(crate) fn samples_from_bytes(
    data: &[u8],
    ty: SampleType,
    little: bool,
    fp_predicted: bool,
) -> Vec<f64> {
    let le = little && !fp_predicted;
    macro_rules! conv {
        ($t:ty, $n:expr, $to:expr) => {
            data.chunks_exact($n)
                .map(|c| {
                    let a: [u8; $n] = c.try_into().unwrap();
                    let v = if le {
                        <$t>::from_le_bytes(a)
                    } else {
                        <$t>::from_be_bytes(a)
                    };
                    $to(v)
                })
                .collect()
        };
    }
    use SampleType as S;
    match ty {
        S::U8 => data.iter().map(|&b| b as f64).collect(),
        S::I8 => data.iter().map(|&b| b as i8 as f64).collect(),
        S::U16 => conv!(u16, 2, f64::from),
        S::I16 => conv!(i16, 2, f64::from),
        S::U32 => conv!(u32, 4, f64::from),
        S::I32 => conv!(i32, 4, f64::from),
        S::U64 => conv!(u64, 8, |v| v as f64),
        S::I64 => conv!(i64, 8, |v| v as f64),
        S::F16 => conv!(u16, 2, f16_to_f64),
        S::F32 => conv!(f32, 4, f64::from),
        S::F64 => conv!(f64, 8, |v| v),
    }
}

/// IEEE half-precision bits to f64.
fn f16_to_f64(bits: u16) -> f64 {
    let sign = if bits & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = ((bits >> 10) & 0x1f) as i32;
    let frac = (bits & 0x3ff) as f64;
    sign * match exp {
        0 => frac * 2f64.powi(-24),
        31 if frac == 0.0 => f64::INFINITY,
        31 => f64::NAN,
        e => (1.0 + frac / 1024.0) * 2f64.powi(e - 15),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nodata_is_cast_to_the_band_type() {
        // -3.4e38 written as text, stored as f32: the f32 rounding of the text matches.
        let NoData::Float(f) = NoData::new(Some(-3.4e38), SampleType::F32) else {
            panic!()
        };
        assert_eq!(f, -3.4e38f32 as f64);
        assert_ne!(f, -3.4e38);
        assert!(matches!(
            NoData::new(Some(-9999.0), SampleType::I16),
            NoData::Int(-9999)
        ));
        assert!(matches!(
            NoData::new(Some(-9999.0), SampleType::U16),
            NoData::Never
        ));
        assert!(matches!(
            NoData::new(Some(0.5), SampleType::I32),
            NoData::Never
        ));
        assert!(matches!(
            NoData::new(Some(f64::NAN), SampleType::F32),
            NoData::NaN
        ));
    }

    #[test]
    fn predictors_undo_what_they_do() {
        // Predictor 2 on little- and big-endian u16, wrapping.
        let vals: [u16; 5] = [65530, 3, 40000, 7, 7];
        for little in [true, false] {
            let mut enc = Vec::new();
            let mut prev = 0u16;
            for (i, &v) in vals.iter().enumerate() {
                let d = if i == 0 { v } else { v.wrapping_sub(prev) };
                prev = v;
                enc.extend(if little {
                    d.to_le_bytes()
                } else {
                    d.to_be_bytes()
                });
            }
            undo_predictor(&mut enc, 2, 5, SampleType::U16, little).unwrap();
            let back: Vec<f64> = samples_from_bytes(&enc, SampleType::U16, little, false);
            assert_eq!(back, vals.map(f64::from));
        }
        // Predictor 3 on f32: byte planes MSB first, then byte differencing.
        let fv: [f32; 4] = [1.5, -2.25, 1e10, f32::MIN];
        let n = fv.len();
        let mut planes = vec![0u8; n * 4];
        for (s, v) in fv.iter().enumerate() {
            for (b, byte) in v.to_be_bytes().iter().enumerate() {
                planes[b * n + s] = *byte;
            }
        }
        let mut enc = planes.clone();
        for i in (1..enc.len()).rev() {
            enc[i] = enc[i].wrapping_sub(enc[i - 1]);
        }
        undo_predictor(&mut enc, 3, n, SampleType::F32, true).unwrap();
        let back = samples_from_bytes(&enc, SampleType::F32, true, true);
        assert_eq!(back, fv.map(f64::from));
    }

    #[test]
    fn half_floats_decode() {
        assert_eq!(f16_to_f64(0x3c00), 1.0);
        assert_eq!(f16_to_f64(0xc000), -2.0);
        assert_eq!(f16_to_f64(0x0001), 2f64.powi(-24));
        assert!(f16_to_f64(0x7e00).is_nan());
        assert_eq!(f16_to_f64(0x7bff), 65504.0);
    }
}
