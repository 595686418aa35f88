//! Decoding TIFF chunks (strips or tiles) as GDAL does, for the one GeoTIFF reader
//! ([`super::TiffSource`]):
//!
//! * Compressions: none, LZW (weezl), Deflate (flate2), PackBits and ZSTD (ruzstd,
//!   common in GDAL's COGs), each read only up to the chunk's block size (a corrupt
//!   stream never makes a larger buffer); the horizontal (2) and floating-point (3)
//!   predictors.
//! * **NoData is compared in the band's sample type**: GDAL casts its NoData value to
//!   the band type before comparing, so a float32 band whose NoData is written as
//!   `-3.4e+38` matches the samples stored as `-3.4e38f32`. A value that the type cannot
//!   hold (a fraction or an out-of-range number for an integer band) matches nothing.

use std::io::Read;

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
    pub(crate) fn name(self) -> &'static str {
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

/// Supported compressions by TIFF code, with their names.
pub(crate) fn compression_name(c: u16) -> Option<&'static str> {
    Some(match c {
        1 => "none",
        5 => "lzw",
        8 | 32946 => "deflate",
        32773 => "packbits",
        COMPRESSION_ZSTD => "zstd",
        _ => return None,
    })
}

/// Decompress one stored chunk, producing at most `max` bytes (a chunk never holds
/// more than its block; more is ignored, not allocated). Fewer bytes than the block are
/// returned as decoded: the caller checks them against what it needs.
pub(crate) fn decompress(raw: &[u8], compression: u16, max: usize) -> Result<Vec<u8>, String> {
    Ok(match compression {
        1 => raw[..raw.len().min(max)].to_vec(),
        8 | 32946 => {
            let mut v = Vec::with_capacity(max);
            flate2::read::ZlibDecoder::new(raw)
                .take(max as u64)
                .read_to_end(&mut v)
                .map_err(|e| format!("Deflate: {e}"))?;
            v
        }
        5 => {
            let mut d = weezl::decode::Decoder::with_tiff_size_switch(weezl::BitOrder::Msb, 8);
            let mut v = Vec::with_capacity(max);
            let r = d.into_vec(&mut v).decode(raw);
            // LZW streams may end without an end code; what decoded is kept (and checked
            // against the block's size by the caller).
            if let Err(e) = r.status {
                if v.is_empty() {
                    return Err(format!("LZW: {e}"));
                }
            }
            v.truncate(max);
            v
        }
        32773 => packbits(raw, max)?,
        COMPRESSION_ZSTD => zstd_block(raw, max)?,
        c => return Err(format!("compression {c}")),
    })
}

/// Decode PackBits (TIFF compression 32773), at most `need` bytes.
fn packbits(raw: &[u8], need: usize) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(need);
    let mut i = 0;
    while i < raw.len() && out.len() < need {
        let n = raw[i] as i8;
        i += 1;
        if n >= 0 {
            let k = n as usize + 1;
            let lit = raw
                .get(i..i + k)
                .ok_or("PackBits: a literal run past the end")?;
            out.extend_from_slice(lit);
            i += k;
        } else if n != -128 {
            let b = *raw.get(i).ok_or("PackBits: a repeat past the end")?;
            out.extend(std::iter::repeat_n(b, 1 + (-(n as i32)) as usize));
            i += 1;
        }
    }
    out.truncate(need);
    Ok(out)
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
