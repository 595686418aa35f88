//! Tiled's encoded tile-layer data: base64 of little-endian u32 global ids, optionally
//! zlib-, gzip- or zstd-compressed (what Tiled writes for TMX and JSON maps alike).
//! Decompressed output is bounded by the layer's size before anything is allocated
//! from the stream.

use std::io::Read;

/// Decode `text` (base64, whitespace ignored) compressed with `compression` (`""`,
/// `"zlib"`, `"gzip"` or `"zstd"`) into exactly `count` raw gids (flip bits included).
pub(crate) fn decode_gids(text: &str, compression: &str, count: usize) -> Result<Vec<u32>, String> {
    use base64::Engine;
    let clean: String = text.chars().filter(|c| !c.is_whitespace()).collect();
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(clean.as_bytes())
        .map_err(|e| format!("layer data is not valid base64: {e}"))?;
    let want = count
        .checked_mul(4)
        .ok_or_else(|| "layer too large".to_string())?;
    let raw = match compression {
        "" => bytes,
        "zlib" => read_bounded(flate2::read::ZlibDecoder::new(&bytes[..]), want, "zlib")?,
        "gzip" => read_bounded(flate2::read::GzDecoder::new(&bytes[..]), want, "gzip")?,
        "zstd" => {
            let mut src = &bytes[..];
            let dec = ruzstd::decoding::StreamingDecoder::new(&mut src)
                .map_err(|e| format!("zstd layer data: {e}"))?;
            read_bounded(dec, want, "zstd")?
        }
        other => {
            return Err(format!(
                "layer compression {other:?} (supported: none, zlib, gzip, zstd)"
            ))
        }
    };
    if raw.len() != want {
        return Err(format!(
            "layer data holds {} bytes; its {count} tiles need {want}",
            raw.len()
        ));
    }
    Ok(raw
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

/// Read at most `want + 1` bytes (one more tells a stream that is too long).
fn read_bounded(r: impl Read, want: usize, what: &str) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(want.min(1 << 26));
    r.take(want as u64 + 1)
        .read_to_end(&mut out)
        .map_err(|e| format!("{what} layer data: {e}"))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use base64::Engine;
    use std::io::Write;

    #[test]
    fn every_compression_round_trips_and_bad_data_is_an_error() {
        let gids: Vec<u32> = vec![1, 2, 0, 0x8000_0003, 7, 0x4000_0001];
        let raw: Vec<u8> = gids.iter().flat_map(|g| g.to_le_bytes()).collect();
        let b64 = |b: &[u8]| base64::engine::general_purpose::STANDARD.encode(b);
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), Default::default());
        z.write_all(&raw).unwrap();
        let mut g = flate2::write::GzEncoder::new(Vec::new(), Default::default());
        g.write_all(&raw).unwrap();
        let zs = ruzstd::encoding::compress_to_vec(
            &raw[..],
            ruzstd::encoding::CompressionLevel::Fastest,
        );
        for (text, c) in [
            (b64(&raw), ""),
            (b64(&z.finish().unwrap()), "zlib"),
            (b64(&g.finish().unwrap()), "gzip"),
            (b64(&zs), "zstd"),
        ] {
            // Tiled's TMX puts newlines and indentation around the text.
            let spaced = format!("\n   {text}\n  ");
            assert_eq!(decode_gids(&spaced, c, 6).unwrap(), gids, "{c}");
            assert!(decode_gids(&text, c, 5).is_err(), "{c}: too long");
            assert!(decode_gids(&text, c, 7).is_err(), "{c}: too short");
        }
        assert!(decode_gids("not base64!", "", 1).is_err());
        assert!(decode_gids(&b64(&raw), "lzma", 6).is_err());
        assert!(decode_gids(&b64(b"garbage garbage"), "zlib", 6).is_err());
        assert!(decode_gids(&b64(b"garbage garbage"), "zstd", 6).is_err());
    }
}
