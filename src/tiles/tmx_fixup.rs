//! Older TMX and TSX files that Tiled still opens but the `tiled` crate refuses: a
//! `<tileset>` without `tilecount` (Tiled before 0.13 did not write it, as in Tiled's own
//! `sewers.tmx` and `perspective_walls.tmx` examples). Tiled infers the count from the
//! tileset's image; this fills in the same number before the crate parses the file.
//! Only start tags of `<tileset>` elements with an `<image>` child are touched; anything
//! the scan does not understand is left as it is (the crate then reports it).

/// `text` with `tilecount="N"` added to every `<tileset …>` start tag that lacks one,
/// N being what Tiled computes from the `<image>`'s size, the tile size, the margin and
/// the spacing. Unchanged when nothing is missing (no copy is made then).
pub(crate) fn fill_tilecounts(text: &[u8]) -> Option<Vec<u8>> {
    let s = std::str::from_utf8(text).ok()?;
    let mut out = String::with_capacity(s.len() + 64);
    let mut at = 0;
    let mut changed = false;
    while let Some(rel) = s[at..].find("<tileset") {
        let start = at + rel;
        let after = start + "<tileset".len();
        // A longer tag name (`<tilesetx`) is not a tileset.
        if !s[after..].starts_with(|c: char| c.is_whitespace() || c == '>' || c == '/') {
            out.push_str(&s[at..after]);
            at = after;
            continue;
        }
        let Some(end_rel) = s[start..].find('>') else {
            break;
        };
        let end = start + end_rel;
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
}
