//! Tiled object templates for JSON maps: `.tj` (JSON) and `.tx` (XML, read through the
//! `tiled` crate) files, each one object (and the tileset of its tile, if any). An
//! instance in a map is the template's object with the instance's own fields laid over
//! it, as Tiled does. A template's tileset joins the map's tilesets with gids after
//! theirs. (TMX maps: the `tiled` crate resolves templates itself; see `tmx.rs`.)

use super::tiled_map::{LoadedSet, TiledError};
use serde_json::{Map, Value};
use std::collections::HashMap;
use std::io::Cursor;
use std::path::{Path, PathBuf};

const FLAGS: u32 = 0xF000_0000;

/// One template: its object as Tiled JSON fields, and the tileset its `gid` counts in
/// (our first gid for that tileset, and the template's own first gid).
#[derive(Clone)]
struct Loaded {
    object: Map<String, Value>,
    tileset: Option<(u32, u32)>,
}

/// How templates read what they refer to, given by the JSON importer (so this module
/// does not depend on it): an external tileset file as a tileset with a first gid, and
/// a JSON tileset's text as the equivalent TSX (for `.tx` templates read by the
/// `tiled` crate).
pub(crate) struct Loaders<'a> {
    pub tileset: &'a dyn Fn(&Path, u32) -> Result<LoadedSet, TiledError>,
    pub tsj_to_tsx: &'a dyn Fn(&str) -> Result<String, TiledError>,
}

/// The templates a map uses (each read once), and the tilesets they brought.
#[derive(Default)]
pub(crate) struct Templates {
    cache: HashMap<PathBuf, Result<Loaded, String>>,
    /// Tileset file → our first gid.
    by_source: HashMap<PathBuf, u32>,
    sets: Vec<LoadedSet>,
}

impl Templates {
    /// No templates read yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// The object alignment of the template tileset holding `gid`, if one does.
    pub fn alignment(&self, gid: u32) -> Option<super::tileset::ObjectAlignment> {
        self.sets
            .iter()
            .find(|s| s.0.local(gid).is_some())
            .map(|s| s.0.object_alignment)
    }

    /// The tilesets the templates brought, to append to the map's (gids were given
    /// from the caller's `next_gid` on).
    pub fn into_sets(self) -> Vec<LoadedSet> {
        self.sets
    }

    /// The instance `inst` (a JSON map's object with a `template` field) resolved
    /// against the template file `path`: the template's object with the instance's
    /// fields over it, its gid moved into our gids. Errors (a message) name what is
    /// wrong; the file is named by the caller.
    pub fn resolve_json(
        &mut self,
        path: &Path,
        inst: &Value,
        next_gid: &mut u32,
        loaders: &Loaders,
    ) -> Result<Value, String> {
        if !self.cache.contains_key(path) {
            let loaded = self.load(path, next_gid, loaders);
            self.cache.insert(path.to_path_buf(), loaded);
        }
        let t = self.cache[path].clone()?;
        let mut out = t.object.clone();
        if let (Some((ours, theirs)), Some(g)) = (t.tileset, out.get("gid").and_then(Value::as_u64))
        {
            let g = g as u32;
            let local = (g & !FLAGS)
                .checked_sub(theirs)
                .ok_or_else(|| format!("gid {g} is below its tileset's first gid {theirs}"))?;
            let gid = ours
                .checked_add(local)
                .ok_or_else(|| "gid overflow".to_string())?;
            out.insert("gid".into(), Value::from(gid | (g & FLAGS)));
        }
        if let Value::Object(fields) = inst {
            // `class` (Tiled 1.9+) and `type` (older) name the same field.
            if fields.contains_key("class") || fields.contains_key("type") {
                out.remove("class");
                out.remove("type");
            }
            for (k, v) in fields {
                if k != "template" {
                    out.insert(k.clone(), v.clone());
                }
            }
        }
        Ok(Value::Object(out))
    }

    fn load(
        &mut self,
        path: &Path,
        next_gid: &mut u32,
        loaders: &Loaders,
    ) -> Result<Loaded, String> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        if ext == "tx" {
            return self.load_tx(path, next_gid, loaders);
        }
        let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
        let v: Value = serde_json::from_str(&text).map_err(|e| format!("not a template: {e}"))?;
        let object = v
            .get("object")
            .and_then(Value::as_object)
            .cloned()
            .ok_or("the template has no object")?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let tileset = match v.get("tileset") {
            Some(ts) => {
                let src = ts
                    .get("source")
                    .and_then(Value::as_str)
                    .ok_or("the template's tileset has no source")?;
                let theirs = ts.get("firstgid").and_then(Value::as_u64).unwrap_or(1) as u32;
                let src = dir.join(src);
                let ours = match self.by_source.get(&src) {
                    Some(g) => *g,
                    None => {
                        let set = (loaders.tileset)(&src, *next_gid).map_err(|e| e.to_string())?;
                        self.add(src, set, next_gid)?
                    }
                };
                Some((ours, theirs))
            }
            None => None,
        };
        Ok(Loaded { object, tileset })
    }

    fn add(&mut self, src: PathBuf, set: LoadedSet, next_gid: &mut u32) -> Result<u32, String> {
        let first = *next_gid;
        *next_gid = first
            .checked_add(set.0.tile_count())
            .ok_or("more than 2³² tile ids")?;
        self.by_source.insert(src, first);
        self.sets.push(set);
        Ok(first)
    }

    /// A `.tx` template, read by the `tiled` crate through a one-object map that uses
    /// it.
    fn load_tx(
        &mut self,
        path: &Path,
        next_gid: &mut u32,
        loaders: &Loaders,
    ) -> Result<Loaded, String> {
        let dir = path.parent().unwrap_or(Path::new("."));
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .ok_or("bad file name")?;
        let esc = name
            .replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('"', "&quot;");
        let probe = dir.join(".terrane-template-probe.tmx");
        let tmx = format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<map version=\"1.10\" orientation=\"orthogonal\" renderorder=\"right-down\" width=\"1\" height=\"1\" tilewidth=\"1\" tileheight=\"1\" infinite=\"0\" nextlayerid=\"2\" nextobjectid=\"2\"><objectgroup id=\"1\" name=\"t\"><object id=\"1\" template=\"{esc}\"/></objectgroup></map>"
        );
        let own = probe.clone();
        let tsj_to_tsx = loaders.tsj_to_tsx;
        let tileset = move |t: &str| tsj_to_tsx(t).map_err(|e| e.to_string());
        let reader = move |p: &Path| -> Result<Cursor<Vec<u8>>, std::io::Error> {
            if p == own {
                return Ok(Cursor::new(tmx.clone().into_bytes()));
            }
            let conv = super::tmx_fixup::JsonToXml {
                tileset: &tileset,
                template: &tj_to_tx,
            };
            super::tmx_fixup::read_resource(p, &conv)
        };
        let m = tiled::Loader::with_reader(reader)
            .load_tmx_map(&probe)
            .map_err(|e| format!("TX: {e}"))?;
        let layer = m.get_layer(0).ok_or("no object in the template")?;
        let tiled::LayerType::Objects(ol) = layer.layer_type() else {
            return Err("no object in the template".into());
        };
        let obj = ol.objects().next().ok_or("no object in the template")?;
        let mut o = Map::new();
        o.insert("name".into(), Value::from(obj.name.clone()));
        o.insert("type".into(), Value::from(obj.user_type.clone()));
        o.insert("rotation".into(), Value::from(obj.rotation));
        o.insert("visible".into(), Value::from(obj.visible));
        let pts = |p: &[(f32, f32)]| {
            Value::Array(
                p.iter()
                    .map(|&(x, y)| serde_json::json!({ "x": x, "y": y }))
                    .collect(),
            )
        };
        let size = |w: f32, h: f32, o: &mut Map<String, Value>| {
            o.insert("width".into(), Value::from(w));
            o.insert("height".into(), Value::from(h));
        };
        match &obj.shape {
            tiled::ObjectShape::Rect { width, height } => size(*width, *height, &mut o),
            tiled::ObjectShape::Ellipse { width, height } => {
                size(*width, *height, &mut o);
                o.insert("ellipse".into(), Value::from(true));
            }
            tiled::ObjectShape::Capsule { width, height } => {
                size(*width, *height, &mut o);
                o.insert("capsule".into(), Value::from(true));
            }
            tiled::ObjectShape::Polygon { points } => {
                o.insert("polygon".into(), pts(points));
            }
            tiled::ObjectShape::Polyline { points } => {
                o.insert("polyline".into(), pts(points));
            }
            tiled::ObjectShape::Point(..) => {
                o.insert("point".into(), Value::from(true));
            }
            t @ tiled::ObjectShape::Text { width, height, .. } => {
                size(*width, *height, &mut o);
                let t = super::tsx::text_object(t);
                let [r, g, b, a] = t.color;
                let align = |h: super::map::TextAlign| match h {
                    super::map::TextAlign::Left => "left",
                    super::map::TextAlign::Center => "center",
                    super::map::TextAlign::Right => "right",
                    super::map::TextAlign::Justify => "justify",
                };
                let valign = match t.valign {
                    super::map::TextVAlign::Top => "top",
                    super::map::TextVAlign::Center => "center",
                    super::map::TextVAlign::Bottom => "bottom",
                };
                o.insert(
                    "text".into(),
                    serde_json::json!({
                        "text": t.text, "fontfamily": t.font_family, "pixelsize": t.pixel_size,
                        "wrap": t.wrap, "color": format!("#{a:02x}{r:02x}{g:02x}{b:02x}"),
                        "bold": t.bold, "italic": t.italic, "underline": t.underline,
                        "strikeout": t.strikeout, "kerning": t.kerning,
                        "halign": align(t.halign), "valign": valign,
                    }),
                );
            }
        }
        let mut tileset = None;
        if let Some(td) = obj.tile_data() {
            let ts = match td.tileset_location() {
                tiled::TilesetLocation::Template(ts) => ts.clone(),
                tiled::TilesetLocation::Map(i) => m
                    .tilesets()
                    .get(*i)
                    .cloned()
                    .ok_or("the template's tileset is missing")?,
            };
            let ours = match self.by_source.get(&ts.source) {
                Some(g) => *g,
                None => {
                    let set = super::tsx::tileset_from_tiled(&ts, *next_gid)
                        .map_err(|e| e.to_string())?;
                    self.add(ts.source.clone(), set, next_gid)?
                }
            };
            let raw = td.id()
                | if td.flip_h { 0x8000_0000 } else { 0 }
                | if td.flip_v { 0x4000_0000 } else { 0 }
                | if td.flip_d { 0x2000_0000 } else { 0 };
            // Stored as our gid already: first gid 0 in the template's terms.
            o.insert("gid".into(), Value::from(raw));
            tileset = Some((ours, 0));
        }
        Ok(Loaded { object: o, tileset })
    }
}

/// A JSON template (`.tj`) as the equivalent `.tx` XML, for TMX maps that use one (the
/// `tiled` crate reads only XML): the tileset reference and the object's name, class,
/// gid, size, rotation, visibility and shape (object properties are not carried over).
pub(crate) fn tj_to_tx(text: &str) -> Result<String, String> {
    let v: Value = serde_json::from_str(text).map_err(|e| format!("not a template: {e}"))?;
    let o = v
        .get("object")
        .and_then(Value::as_object)
        .ok_or("the template has no object")?;
    let esc = |s: &str| {
        s.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
            .replace('"', "&quot;")
    };
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<template>\n");
    if let Some(ts) = v.get("tileset") {
        let src = ts
            .get("source")
            .and_then(Value::as_str)
            .ok_or("the template's tileset has no source")?;
        let first = ts.get("firstgid").and_then(Value::as_u64).unwrap_or(1);
        x += &format!(" <tileset firstgid=\"{first}\" source=\"{}\"/>\n", esc(src));
    }
    x += " <object";
    for (key, attr) in [("name", "name"), ("type", "type"), ("class", "type")] {
        if let Some(s) = o.get(key).and_then(Value::as_str) {
            x += &format!(" {attr}=\"{}\"", esc(s));
        }
    }
    for key in ["gid", "width", "height", "rotation"] {
        if let Some(n) = o.get(key).and_then(Value::as_f64).filter(|n| n.is_finite()) {
            if key == "gid" {
                x += &format!(" gid=\"{}\"", n as u64);
            } else {
                x += &format!(" {key}=\"{n}\"");
            }
        }
    }
    if let Some(false) = o.get("visible").and_then(Value::as_bool) {
        x += " visible=\"0\"";
    }
    x += ">";
    let pts = |k: &str| -> Option<String> {
        let a = o.get(k)?.as_array()?;
        Some(
            a.iter()
                .map(|p| {
                    let c = |n: &str| p.get(n).and_then(Value::as_f64).unwrap_or(0.0);
                    format!("{},{}", c("x"), c("y"))
                })
                .collect::<Vec<_>>()
                .join(" "),
        )
    };
    let flag = |k: &str| o.get(k).and_then(Value::as_bool) == Some(true);
    if flag("ellipse") {
        x += "<ellipse/>";
    } else if flag("point") {
        x += "<point/>";
    } else if flag("capsule") {
        x += "<capsule/>";
    } else if let Some(p) = pts("polygon") {
        x += &format!("<polygon points=\"{p}\"/>");
    } else if let Some(p) = pts("polyline") {
        x += &format!("<polyline points=\"{p}\"/>");
    } else if let Some(t) = o.get("text") {
        let s = t.get("text").and_then(Value::as_str).unwrap_or("");
        x += &format!("<text>{}</text>", esc(s));
    }
    x += "</object>\n</template>\n";
    Ok(x)
}
