//! TMX and TSX files that Tiled opens but the `tiled` crate refuses, fixed up before the
//! crate parses them; anything the scans do not understand is left as it is (the crate
//! then reports it).
//!
//! * A `<tileset>` without `tilecount` (Tiled before 0.13 did not write it, as in Tiled's
//!   own `sewers.tmx` and `perspective_walls.tmx` examples): Tiled infers the count from
//!   the tileset's image; [`fill_tilecounts`] fills in the same number.
//! * An `<image>` without `width` and `height` (old Tiled wrote neither, nor a
//!   `tilecount` or `columns`, in external `.tsx` files): the crate requires both;
//!   [`fill_image_sizes`] reads them from the image file's header, as Tiled takes the
//!   image's real size.
//! * zstd-compressed layer data (the crate's zstd support is a C build, off here):
//!   [`zstd_layers_to_csv`] decodes it with `ruzstd` and writes the same gids as CSV.

/// How JSON files a TMX map refers to become the XML the `tiled` crate reads: a JSON
/// tileset (`.tsj`, `.json`) as TSX, a JSON template (`.tj`) as TX. Given by the
/// importers, so this module depends on neither.
pub(crate) struct JsonToXml<'a> {
    pub tileset: Convert<'a>,
    pub template: Convert<'a>,
}

/// A JSON file's text to XML text (or why not).
pub(crate) type Convert<'a> = &'a dyn Fn(&str) -> Result<String, String>;

/// How the `tiled` crate reads a map's files: JSON tilesets and templates converted
/// by `conv`, everything else with the fix-ups of this module ([`fix_up`]).
pub(crate) fn read_resource(
    p: &std::path::Path,
    conv: &JsonToXml,
) -> Result<std::io::Cursor<Vec<u8>>, std::io::Error> {
    let bytes = std::fs::read(p)?;
    let ext = p
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let bad = |e: String| std::io::Error::new(std::io::ErrorKind::InvalidData, e);
    let convert: Option<Convert> = match ext.as_str() {
        "tj" => Some(conv.template),
        "tsj" | "json" => Some(conv.tileset),
        _ => None,
    };
    if let Some(f) = convert {
        let text = String::from_utf8(bytes).map_err(|e| bad(e.to_string()))?;
        return Ok(std::io::Cursor::new(f(&text).map_err(bad)?.into_bytes()));
    }
    let dir = p.parent().unwrap_or(std::path::Path::new("."));
    Ok(std::io::Cursor::new(fix_up(&bytes, dir)?.unwrap_or(bytes)))
}

/// The fix-ups, in turn, for a file in directory `dir` (image paths are relative to
/// it); `None` when the file needs none.
pub(crate) fn fix_up(
    bytes: &[u8],
    dir: &std::path::Path,
) -> Result<Option<Vec<u8>>, std::io::Error> {
    let sized = fill_image_sizes(bytes, dir);
    let text = sized.as_deref().unwrap_or(bytes);
    let counted = fill_tilecounts(text).or(sized);
    let text = counted.as_deref().unwrap_or(bytes);
    let csv = zstd_layers_to_csv(text)
        .map_err(|m| std::io::Error::new(std::io::ErrorKind::InvalidData, m))?;
    Ok(csv.or(counted))
}

/// `text` with `width` and `height` added to every `<image …>` tag that lacks one,
/// read from the image file's header (its `source` resolved against `dir`; for an
/// image that cannot be read, the size of its tileset's grid). Unchanged when nothing
/// is missing.
pub(crate) fn fill_image_sizes(text: &[u8], dir: &std::path::Path) -> Option<Vec<u8>> {
    let s = std::str::from_utf8(text).ok()?;
    let mut out = String::new();
    let mut at = 0;
    let mut changed = false;
    // (`<imagelayer` is another tag.)
    while let Some((start, end)) = start_tag(s, at, "image") {
        let tag = &s[start..end];
        let body_end = if tag.ends_with('/') { end - 1 } else { end };
        out.push_str(&s[at..body_end]);
        at = body_end;
        if attr(tag, "width").is_some() && attr(tag, "height").is_some() {
            continue;
        }
        let Some(src) = attr(tag, "source") else {
            continue;
        };
        let path = dir.join(unescape(src));
        let (w, h) = match image::image_dimensions(&path) {
            Ok(size) => size,
            // Missing: the grid the enclosing tileset's `columns` and `tilecount` give
            // (one tile without them); the image's absence is warned about when the
            // images are loaded, and its tiles drawn as a checker.
            Err(_) => s[..start]
                .rfind("<tileset")
                // Only the tileset the image is in (not one closed before it).
                .filter(|&t| !s[t..start].contains("</tileset>"))
                .and_then(|t| s[t..start].find('>').map(|e| &s[t..t + e]))
                .map_or((1, 1), grid_size),
        };
        if attr(tag, "width").is_none() {
            out.push_str(&format!(" width=\"{w}\""));
        }
        if attr(tag, "height").is_none() {
            out.push_str(&format!(" height=\"{h}\""));
        }
        changed = true;
    }
    if !changed {
        return None;
    }
    out.push_str(&s[at..]);
    Some(out.into_bytes())
}

/// The atlas size a `<tileset …>` start tag's grid needs: `columns` (1 when absent) by
/// `tilecount / columns` rows of `tilewidth × tileheight` tiles with its margin and
/// spacing.
fn grid_size(tag: &str) -> (u32, u32) {
    let num = |k: &str| attr(tag, k).and_then(|v| v.trim().parse::<u32>().ok());
    super::tiled_map::grid_extent(
        (
            num("tilewidth").unwrap_or(1),
            num("tileheight").unwrap_or(1),
        ),
        num("margin").unwrap_or(0),
        num("spacing").unwrap_or(0),
        num("columns"),
        num("tilecount"),
    )
}

/// XML's five predefined entities decoded (enough for a file name).
fn unescape(v: &str) -> String {
    v.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

/// `text` with `tilecount="N"` added to every `<tileset …>` start tag that lacks one,
/// N being what Tiled computes from the `<image>`'s size, the tile size, the margin and
/// the spacing. Unchanged when nothing is missing (no copy is made then).
pub(crate) fn fill_tilecounts(text: &[u8]) -> Option<Vec<u8>> {
    let s = std::str::from_utf8(text).ok()?;
    let mut out = String::with_capacity(s.len() + 64);
    let mut at = 0;
    let mut changed = false;
    while let Some((start, end)) = start_tag(s, at, "tileset") {
        let tag = &s[start..end];
        out.push_str(&s[at..end]);
        at = end;
        // A self-closing tag refers to an external file, which is fixed when read.
        if tag.ends_with('/') || attr(tag, "tilecount").is_some() {
            continue;
        }
        let close = s[end..].find("</tileset>").map_or(s.len(), |c| end + c);
        let Some(img_rel) = s[end..close].find("<image") else {
            continue;
        };
        let img_start = end + img_rel;
        let Some(img_end) = s[img_start..].find('>').map(|e| img_start + e) else {
            continue;
        };
        let img = &s[img_start..img_end];
        let num = |t: &str, name: &str| attr(t, name).and_then(|v| v.trim().parse::<u64>().ok());
        let (Some(tw), Some(th), Some(iw), Some(ih)) = (
            num(tag, "tilewidth"),
            num(tag, "tileheight"),
            num(img, "width"),
            num(img, "height"),
        ) else {
            continue;
        };
        let margin = num(tag, "margin").unwrap_or(0);
        let spacing = num(tag, "spacing").unwrap_or(0);
        let fit =
            |img: u64, tile: u64| (img.saturating_sub(margin) + spacing) / (tile + spacing).max(1);
        let count = fit(iw, tw) * fit(ih, th);
        out.push_str(&format!(" tilecount=\"{count}\""));
        changed = true;
    }
    if !changed {
        return None;
    }
    out.push_str(&s[at..]);
    Some(out.into_bytes())
}

/// `text` with every `<data encoding="base64" compression="zstd">` (finite layers, and
/// the `<chunk>`s of infinite ones) rewritten as CSV data of the same gids. `None` when
/// there is none; an error (naming the layer) when one does not decode.
pub(crate) fn zstd_layers_to_csv(text: &[u8]) -> Result<Option<Vec<u8>>, String> {
    let Ok(s) = std::str::from_utf8(text) else {
        return Ok(None);
    };
    if !s.contains("zstd") {
        return Ok(None);
    }
    let mut out = String::with_capacity(s.len());
    let mut at = 0;
    let mut changed = false;
    while let Some(rel) = s[at..].find("<data") {
        let start = at + rel;
        let Some(end) = s[start..].find('>').map(|e| start + e) else {
            break;
        };
        let tag = &s[start..end];
        if attr(tag, "compression") != Some("zstd") || tag.ends_with('/') {
            out.push_str(&s[at..=end]);
            at = end + 1;
            continue;
        }
        let Some(close) = s[end..].find("</data>").map(|c| end + c) else {
            break;
        };
        // The layer's size, from the nearest `<layer …>` before the data.
        let layer_tag = s[..start]
            .rfind("<layer")
            .and_then(|l| s[l..start].find('>').map(|e| &s[l..l + e]))
            .unwrap_or("");
        let name = attr(layer_tag, "name").unwrap_or("?");
        let num = |t: &str, k: &str| attr(t, k).and_then(|v| v.trim().parse::<u64>().ok());
        let csv = |b64: &str, w: Option<u64>, h: Option<u64>| -> Result<String, String> {
            let (Some(w), Some(h)) = (w, h) else {
                return Err(format!(
                    "layer {name:?}: zstd data without a width and height"
                ));
            };
            let count = w
                .checked_mul(h)
                .filter(|&c| c <= super::tiled_map::MAX_LAYER_TILES);
            let count =
                count.ok_or_else(|| format!("layer {name:?}: {w}×{h} tiles is too many"))?;
            let gids = super::layer_data::decode_gids(b64, "zstd", count as usize)
                .map_err(|m| format!("layer {name:?}: {m}"))?;
            Ok(gids
                .iter()
                .map(u32::to_string)
                .collect::<Vec<_>>()
                .join(","))
        };
        let body = &s[end + 1..close];
        let new_body = if body.contains("<chunk") {
            // Infinite map: each chunk carries its own size and base64 text.
            let mut b = String::new();
            let mut k = 0;
            while let Some(cr) = body[k..].find("<chunk") {
                let c0 = k + cr;
                let Some(c1) = body[c0..].find('>').map(|e| c0 + e) else {
                    break;
                };
                let Some(c2) = body[c1..].find("</chunk>").map(|e| c1 + e) else {
                    break;
                };
                let ctag = &body[c0..c1];
                b.push_str(&body[k..=c1]);
                b.push_str(&csv(
                    &body[c1 + 1..c2],
                    num(ctag, "width"),
                    num(ctag, "height"),
                )?);
                k = c2;
            }
            b.push_str(&body[k..]);
            b
        } else {
            csv(body, num(layer_tag, "width"), num(layer_tag, "height"))?
        };
        out.push_str(&s[at..start]);
        out.push_str("<data encoding=\"csv\">");
        out.push_str(&new_body);
        at = close;
        changed = true;
    }
    if !changed {
        return Ok(None);
    }
    out.push_str(&s[at..]);
    Ok(Some(out.into_bytes()))
}

/// The next start tag `<name …>` at or after byte `from`: where its `<` and its `>`
/// are. A longer name (`<tilesetx`, `<imagelayer`) is another tag; `None` when there is
/// no such tag or it is not closed.
fn start_tag(s: &str, from: usize, name: &str) -> Option<(usize, usize)> {
    let mut at = from;
    loop {
        let start = at + s[at..].find('<')?;
        let after = start + 1;
        if s[after..].starts_with(name)
            && s[after + name.len()..]
                .starts_with(|c: char| c.is_whitespace() || c == '>' || c == '/')
        {
            return s[start..].find('>').map(|e| (start, start + e));
        }
        at = after;
    }
}

/// The value of attribute `name` in a start tag (double or single quotes).
fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let mut rest = tag;
    while let Some(i) = rest.find(name) {
        let before = rest[..i].chars().next_back();
        let after = rest[i + name.len()..].trim_start();
        if before.is_some_and(char::is_whitespace) {
            if let Some(v) = after.strip_prefix('=') {
                let v = v.trim_start();
                let q = v.chars().next()?;
                if q == '"' || q == '\'' {
                    let body = &v[1..];
                    return body.find(q).map(|e| &body[..e]);
                }
            }
        }
        rest = &rest[i + name.len()..];
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_tilecounts_are_filled_as_tiled_infers_them() {
        let old = r#"<map><tileset firstgid="1" name="a" tilewidth="16" tileheight="16" margin="1" spacing="2">
  <image source="a.png" width="71" height="37"/>
 </tileset><tileset firstgid="9" source="b.tsx"/>
 <tileset firstgid="20" name='c' tilewidth='8' tileheight='8' tilecount='3'><image source="c.png" width="8" height="24"/></tileset></map>"#;
        let fixed = String::from_utf8(fill_tilecounts(old.as_bytes()).unwrap()).unwrap();
        // (71 − 1 + 2) / 18 = 4 columns, (37 − 1 + 2) / 18 = 2 rows.
        assert!(fixed.contains(r#"spacing="2" tilecount="8">"#), "{fixed}");
        // The external reference and the complete tileset are untouched.
        assert!(fixed.contains(r#"<tileset firstgid="9" source="b.tsx"/>"#));
        assert_eq!(fixed.matches("tilecount").count(), 2);
        assert!(fill_tilecounts(fixed.as_bytes()).is_none());
        assert!(fill_tilecounts(b"<map></map>").is_none());
        assert_eq!(attr(r#"<x tilewidth="5" width="7""#, "width"), Some("7"));
        // Truncated text is left alone, never a panic.
        for n in 0..old.len() {
            let _ = fill_tilecounts(&old.as_bytes()[..n]);
        }
    }

    #[test]
    fn missing_image_sizes_come_from_the_file_or_the_grid() {
        let dir = std::env::temp_dir().join(format!("terrane-fixup-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        image::RgbaImage::new(48, 32)
            .save(dir.join("a b.png"))
            .unwrap();
        let old = r#"<tileset name="o" tilewidth="16" tileheight="16"><image source="a b.png"/></tileset>
<imagelayer name="i"><image source='a b.png' width="9"></image></imagelayer>
<tileset name="g" tilewidth="8" tileheight="4" columns="3" tilecount="7"><image source="gone.png"/></tileset>"#;
        let fixed = String::from_utf8(fill_image_sizes(old.as_bytes(), &dir).unwrap()).unwrap();
        assert!(
            fixed.contains(r#"<image source="a b.png" width="48" height="32"/>"#),
            "{fixed}"
        );
        assert!(fixed.contains(r#"width="9" height="32">"#), "{fixed}");
        // Missing: the grid's size, 3 columns by 3 rows.
        assert!(
            fixed.contains(r#"<image source="gone.png" width="24" height="12"/>"#),
            "{fixed}"
        );
        assert!(fill_image_sizes(fixed.as_bytes(), &dir).is_none());
        // An image layer's missing image after a tileset is not given that tileset's grid.
        let layer = r#"<tileset name="g" tilewidth="8" tileheight="4" columns="3" tilecount="7"><image source="a b.png"/></tileset><imagelayer name="i"><image source="gone.png"/></imagelayer>"#;
        let fixed = String::from_utf8(fill_image_sizes(layer.as_bytes(), &dir).unwrap()).unwrap();
        assert!(
            fixed.contains(r#"<image source="gone.png" width="1" height="1"/>"#),
            "{fixed}"
        );
        let with_counts =
            String::from_utf8(fix_up(old.as_bytes(), &dir).unwrap().unwrap()).unwrap();
        assert!(with_counts.contains(r#"tilecount="6""#), "{with_counts}");
        for n in 0..old.len() {
            let _ = fix_up(&old.as_bytes()[..n], &dir);
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn zstd_layers_become_csv_and_bad_ones_never_panic() {
        use base64::Engine;
        let raw: Vec<u8> = [3u32, 0, 7, 1]
            .iter()
            .flat_map(|g| g.to_le_bytes())
            .collect();
        let z = ruzstd::encoding::compress_to_vec(
            &raw[..],
            ruzstd::encoding::CompressionLevel::Fastest,
        );
        let b64 = base64::engine::general_purpose::STANDARD.encode(z);
        let text = format!(
            r#"<map><layer id="1" name="g" width="2" height="2"><data encoding="base64" compression="zstd">
   {b64}
  </data></layer><layer name="c"><data encoding="csv">1,2</data></layer></map>"#
        );
        let fixed =
            String::from_utf8(zstd_layers_to_csv(text.as_bytes()).unwrap().unwrap()).unwrap();
        assert!(
            fixed.contains(r#"<data encoding="csv">3,0,7,1</data>"#),
            "{fixed}"
        );
        assert!(fixed.contains(r#"<data encoding="csv">1,2</data>"#));
        assert!(zstd_layers_to_csv(fixed.as_bytes()).unwrap().is_none());
        for n in 0..text.len() {
            let _ = zstd_layers_to_csv(&text.as_bytes()[..n]);
        }
        let wrong = text.replace(r#"width="2""#, r#"width="3""#);
        let e = zstd_layers_to_csv(wrong.as_bytes()).unwrap_err();
        assert!(e.contains("\"g\""), "{e}");
    }
}
