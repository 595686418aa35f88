//! Shape, point and text objects drawn as Tiled draws them, baked once into images on
//! pages of extra tilesets ([`OBJECT_ART_TILESET`], at most [`ART_PAGE_SIDE`]² each) so
//! that both renderers draw them as the quads they draw everything else with
//! ([`crate::tiles::ArtQuad`], in each layer's [`crate::tiles::ObjectLayer::art`]).
//! Upright rectangles are not images: one-texel colours stretched into a fill and
//! eight bars (shadow, outline), so their size costs nothing.
//!
//! The look is Tiled's: shapes in the layer's colour, outlined (with a black shadow
//! half a line width down and right) and filled at alpha 50; polylines outlined only;
//! points (and zero-sized rectangles and ellipses) as Tiled's pin marker; text in its
//! own colour and style ([`super::text`]). Shapes are baked as they are on screen (an
//! isometric map's shapes projected, rotation applied); text is baked upright and its
//! quad rotated. Images are at one texel per map pixel, so a zoom-1 view is pixel-exact,
//! except that an image larger than [`ObjectStyle::max_image_side`] is baked smaller
//! and stretched. Outlines are [`ObjectStyle::line_width`] map pixels wide (Tiled draws
//! them a fixed number of screen pixels wide at any zoom).

use super::atlas_pack::pack_pages;
use super::map::{ArtQuad, Layer, MapObject, ObjectShape, Orientation, TileMap};
use super::text::{is_embedded_family, layout_text, text_coverage, EMBEDDED_FONT_FAMILY};
use super::tileset::Tileset;

/// The name of the tileset that holds baked object images.
pub const OBJECT_ART_TILESET: &str = "terrane: object art";

/// How shape and point objects are drawn (Tiled's look by default).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectStyle {
    /// Outline width, map pixels (Tiled's default object line width: 2).
    pub line_width: f32,
    /// Alpha of the fill of closed shapes and markers, 0–255 (Tiled's: 50).
    pub fill_alpha: u8,
    /// Draw Tiled's black shadow under outlines.
    pub shadow: bool,
    /// Radius of a point's pin marker, map pixels (the pin is three radii tall).
    pub marker_radius: f32,
    /// Longest side of one baked image, texels; a larger object is baked at a lower
    /// resolution and stretched.
    pub max_image_side: u32,
}

impl Default for ObjectStyle {
    fn default() -> Self {
        Self {
            line_width: 2.0,
            fill_alpha: 50,
            shadow: true,
            marker_radius: 5.0,
            max_image_side: 2048,
        }
    }
}

/// What [`bake_objects`] made.
#[derive(Clone, Debug, Default)]
pub struct BakedObjects {
    /// The tilesets of the baked images, pixels loaded, each at most
    /// [`ART_PAGE_SIDE`] square, gids consecutive from the `first_gid` given (all named
    /// [`OBJECT_ART_TILESET`]); empty when no object needed one.
    pub tilesets: Vec<Tileset>,
    /// Objects baked.
    pub objects: u32,
    /// Texels of all baked images.
    pub texels: u64,
    /// What was drawn differently from Tiled or skipped, one line each.
    pub warnings: Vec<String>,
}

/// Side of one page (tileset) of baked images, texels: the GPU pass keeps all
/// tilesets in one texture array padded to the largest, so the object images never
/// make it larger than a common 2048² tileset would.
pub const ART_PAGE_SIDE: u32 = 2048;

/// At most this many texels are baked for one map (2²⁶: 256 MiB of RGBA8, 16 pages);
/// past it, every image is baked at a lower resolution.
const MAX_TEXELS: u64 = 1 << 26;

/// One image to bake: its straight-alpha RGBA8 texels.
struct Image {
    w: u32,
    h: u32,
    rgba: Vec<u8>,
}

/// One quad showing (stretching) an image: the object it draws and where.
struct Piece {
    layer: usize,
    object: u32,
    image: usize,
    pos: [f32; 2],
    dst: [f32; 2],
    rotation: f32,
}

/// The images and the quads that show them, with one-texel colour images shared.
#[derive(Default)]
struct Art {
    images: Vec<Image>,
    pieces: Vec<Piece>,
    colours: std::collections::HashMap<[u8; 4], usize>,
}

impl Art {
    /// The index of a one-texel image of colour `c` (stretched into bars and fills).
    fn colour(&mut self, c: [u8; 4]) -> usize {
        *self.colours.entry(c).or_insert_with(|| {
            self.images.push(Image {
                w: 1,
                h: 1,
                rgba: c.to_vec(),
            });
            self.images.len() - 1
        })
    }

    /// Show image `image` stretched over the upright rectangle at `pos`, `dst` big.
    fn bar(&mut self, image: usize, pos: [f32; 2], dst: [f32; 2]) {
        self.show(image, pos, dst, 0.0);
    }

    /// Show `img` at `pos` (its `dst` world size, rotated by `rotation`).
    fn image(&mut self, img: Image, pos: [f32; 2], dst: [f32; 2], rotation: f32) {
        self.images.push(img);
        self.show(self.images.len() - 1, pos, dst, rotation);
    }

    /// A quad of image `image` (its object filled in by the caller).
    fn show(&mut self, image: usize, pos: [f32; 2], dst: [f32; 2], rotation: f32) {
        self.pieces.push(Piece {
            layer: 0,
            object: 0,
            image,
            pos,
            dst,
            rotation,
        });
    }
}

/// Bake every visible shape, point and text object of `map`'s object layers into
/// tilesets whose tiles start at gid `first_gid`, and set each object layer's
/// [`crate::tiles::ObjectLayer::art`] to the quads that show them (replacing what was
/// there). Invisible objects are not baked (hidden layers are: a game may show them).
/// Never fails: what cannot be drawn is a warning.
pub fn bake_objects(map: &mut TileMap, first_gid: u32, style: &ObjectStyle) -> BakedObjects {
    let mut out = BakedObjects::default();
    let mut art = Art::default();
    let mut families: std::collections::BTreeMap<String, (u32, String)> = Default::default();
    let iso = map.orientation == Orientation::Isometric;
    let (tw, th) = (map.tile_width as f32, map.tile_height as f32);
    for (li, layer) in map.layers.iter_mut().enumerate() {
        let Layer::Objects(l) = layer else {
            continue;
        };
        l.art.clear();
        for (oi, o) in l.objects.iter().enumerate() {
            if !o.visible || matches!(o.shape, ObjectShape::Tile(_)) {
                continue;
            }
            let who = || {
                format!(
                    "object layer {:?}, {} object {} {:?}",
                    l.name,
                    o.shape.kind(),
                    o.id,
                    o.name
                )
            };
            let before = art.pieces.len();
            let drawn = match &o.shape {
                ObjectShape::Text(t) => {
                    if !is_embedded_family(&t.font_family) {
                        let f = families.entry(t.font_family.clone()).or_insert((0, who()));
                        f.0 += 1;
                    }
                    text_art(o, t, style, &mut art) || t.text.trim().is_empty()
                }
                ObjectShape::Rect
                    if !iso && o.rotation == 0.0 && o.width > 0.0 && o.height > 0.0 =>
                {
                    rect_art(o, l.color, style, &mut art)
                }
                _ => shape_art(o, l.color, style, iso.then_some((tw, th)), &mut art),
            };
            if !drawn {
                out.warnings
                    .push(format!("{}: nothing to draw (not finite or empty)", who()));
            }
            for p in &mut art.pieces[before..] {
                (p.layer, p.object) = (li, oi as u32);
            }
            out.objects += (art.pieces.len() > before) as u32;
        }
    }
    // One warning per font family, not per text object.
    for (family, (n, first)) in families {
        out.warnings.push(format!(
            "font family {family:?} is not embedded; its {n} text object(s) (the first: \
             {first}) are drawn in {EMBEDDED_FONT_FAMILY}"
        ));
    }
    if art.pieces.is_empty() {
        return out;
    }
    let mut images = art.images;
    // Bound the texels: past the budget, bake everything smaller (stretched back).
    let texels: u64 = images.iter().map(|i| i.w as u64 * i.h as u64).sum();
    if texels > MAX_TEXELS {
        let f = (MAX_TEXELS as f64 / texels as f64).sqrt() as f32;
        out.warnings.push(format!(
            "the objects' images need {texels} texels; baked at {:.0} % resolution",
            f * 100.0
        ));
        for img in &mut images {
            shrink(img, f);
        }
    }
    let sizes: Vec<(u32, u32)> = images.iter().map(|i| (i.w, i.h)).collect();
    let (pages, placed) = match pack_pages(&sizes, ART_PAGE_SIDE, 1) {
        Ok(p) => p,
        Err(e) => {
            out.warnings
                .push(format!("the objects' images: {e}; not drawn"));
            return out;
        }
    };
    // Each page's images by local id, in input order; gids consecutive over pages.
    let mut local = vec![0u32; images.len()];
    let mut tiles: Vec<Vec<(u32, [u32; 4])>> = vec![Vec::new(); pages.len()];
    for (i, &(page, x, y)) in placed.iter().enumerate() {
        let t = &mut tiles[page as usize];
        local[i] = t.len() as u32;
        t.push((local[i], [x, y, images[i].w, images[i].h]));
    }
    let mut firsts = Vec::with_capacity(pages.len());
    let mut next = first_gid.max(1) as u64;
    for (page, &(pw, ph)) in pages.iter().enumerate() {
        if next + tiles[page].len() as u64 > u32::MAX as u64 {
            out.warnings
                .push("the objects' images need more gids than are left; not drawn".into());
            return out;
        }
        let mut set = match Tileset::from_packed(
            OBJECT_ART_TILESET.into(),
            next as u32,
            (pw, ph),
            &tiles[page],
        ) {
            Ok(s) => s,
            Err(e) => {
                out.warnings.push(format!("object images: {e}; not drawn"));
                return out;
            }
        };
        let mut atlas = vec![0u8; pw as usize * ph as usize * 4];
        for (i, img) in images
            .iter()
            .enumerate()
            .filter(|(i, _)| placed[*i].0 as usize == page)
        {
            let (_, x, y) = placed[i];
            for (row, src) in img.rgba.chunks_exact(img.w as usize * 4).enumerate() {
                let at = ((y as usize + row) * pw as usize + x as usize) * 4;
                atlas[at..at + src.len()].copy_from_slice(src);
            }
            out.texels += img.w as u64 * img.h as u64;
        }
        if let Err(e) = set.set_pixels(atlas) {
            out.warnings.push(format!("object images: {e}; not drawn"));
            return out;
        }
        firsts.push(set.first_gid);
        next += tiles[page].len() as u64;
        out.tilesets.push(set);
    }
    for p in &art.pieces {
        if let Some(Layer::Objects(l)) = map.layers.get_mut(p.layer) {
            l.art.push(ArtQuad {
                object: p.object,
                gid: firsts[placed[p.image].0 as usize] + local[p.image],
                pos: p.pos,
                dst: p.dst,
                rotation: p.rotation,
            });
        }
    }
    out
}

/// `img` resampled (nearest) to `f` of its resolution, at least 1 × 1.
fn shrink(img: &mut Image, f: f32) {
    let (w, h) = (
        ((img.w as f32 * f) as u32).max(1),
        ((img.h as f32 * f) as u32).max(1),
    );
    if (w, h) == (img.w, img.h) {
        return;
    }
    let mut rgba = vec![0u8; w as usize * h as usize * 4];
    for y in 0..h {
        for x in 0..w {
            let (sx, sy) = (x * img.w / w, y * img.h / h);
            let s = ((sy * img.w + sx) * 4) as usize;
            let d = ((y * w + x) * 4) as usize;
            rgba[d..d + 4].copy_from_slice(&img.rgba[s..s + 4]);
        }
    }
    (img.w, img.h, img.rgba) = (w, h, rgba);
}

/// The longest side of a baked image: what fits a page with its padding.
fn max_side(style: &ObjectStyle) -> u32 {
    style.max_image_side.clamp(1, ART_PAGE_SIDE - 2)
}

/// An upright rectangle as stretched one-texel quads (any size costs four texels): its
/// fill, then the shadow and the outline as four bars each, Tiled's square-ended
/// outline `line_width` wide centred on the edges.
fn rect_art(o: &MapObject, color: [u8; 4], style: &ObjectStyle, art: &mut Art) -> bool {
    let (x, y, w, h) = (o.x, o.y, o.width, o.height);
    if ![x, y, w, h].iter().all(|v| v.is_finite()) {
        return false;
    }
    let lw = line_width(style);
    let half = lw * 0.5;
    let bars = [
        ([x - half, y - half], [w + lw, lw]),
        ([x - half, y + h - half], [w + lw, lw]),
        ([x - half, y - half], [lw, h + lw]),
        ([x + w - half, y - half], [lw, h + lw]),
    ];
    if style.fill_alpha > 0 {
        let fill = art.colour([color[0], color[1], color[2], style.fill_alpha]);
        art.bar(fill, [x, y], [w, h]);
    }
    if lw > 0.0 {
        if style.shadow {
            let black = art.colour([0, 0, 0, color[3]]);
            for (p, d) in bars {
                art.bar(black, [p[0] + half, p[1] + half], d);
            }
        }
        let c = art.colour(color);
        for (p, d) in bars {
            art.bar(c, p, d);
        }
    }
    true
}

/// The outline width of `style`, map pixels (0 to 64).
fn line_width(style: &ObjectStyle) -> f32 {
    if style.line_width.is_finite() {
        style.line_width.clamp(0.0, 64.0)
    } else {
        2.0
    }
}

/// A text object's image: upright, its quad rotated about the object's position.
fn text_art(o: &MapObject, t: &super::map::TextObject, style: &ObjectStyle, art: &mut Art) -> bool {
    let layout = layout_text(t, o.width, o.height);
    let ([x0, y0], w, h, cov) = text_coverage(t, &layout);
    if w == 0 || h == 0 || !(o.x.is_finite() && o.y.is_finite()) {
        return false;
    }
    let [r, g, b, a] = t.color;
    let mut rgba = Vec::with_capacity(cov.len() * 4);
    for c in cov {
        rgba.extend_from_slice(&[r, g, b, (c * a as f32).round() as u8]);
    }
    let rot = if o.rotation.is_finite() {
        o.rotation.to_radians()
    } else {
        0.0
    };
    let (s, c) = rot.sin_cos();
    let (dx, dy) = (x0 as f32, y0 as f32);
    let mut img = Image { w, h, rgba };
    let side = w.max(h);
    if side > max_side(style) {
        shrink(&mut img, max_side(style) as f32 / side as f32);
    }
    let pos = [o.x + dx * c - dy * s, o.y + dx * s + dy * c];
    art.image(img, pos, [w as f32, h as f32], rot);
    true
}

/// Tiled's pin marker for a point: a circle of radius `r` whose centre is two radii
/// above the tip, joined to the tip by its tangents; the outline, tip at the origin.
fn pin(r: f32) -> Vec<[f32; 2]> {
    // The tangents from the tip touch the circle 60° either side of straight down.
    let n = 24;
    let mut p: Vec<[f32; 2]> = (0..=n)
        .map(|i| {
            let a = (30.0 - 240.0 * i as f32 / n as f32).to_radians();
            [r * a.cos(), -2.0 * r + r * a.sin()]
        })
        .collect();
    p.push([0.0, 0.0]);
    p
}

/// A shape object's image as it is on screen: its outline (rotated, and projected on
/// an isometric map with tiles `iso`), filled unless a polyline.
fn shape_art(
    o: &MapObject,
    color: [u8; 4],
    style: &ObjectStyle,
    iso: Option<(f32, f32)>,
    art: &mut Art,
) -> bool {
    match shape_image(o, color, style, iso) {
        Some((img, pos, dst)) => {
            art.image(img, pos, dst, 0.0);
            true
        }
        None => false,
    }
}

/// [`shape_art`]'s image, its world top-left and size.
fn shape_image(
    o: &MapObject,
    color: [u8; 4],
    style: &ObjectStyle,
    iso: Option<(f32, f32)>,
) -> Option<(Image, [f32; 2], [f32; 2])> {
    if !(o.x.is_finite() && o.y.is_finite()) {
        return None;
    }
    let upright = MapObject {
        rotation: 0.0,
        x: 0.0,
        y: 0.0,
        ..o.clone()
    };
    let empty_box = !(o.width > 0.0 && o.height > 0.0);
    let marker = match &o.shape {
        ObjectShape::Point => true,
        ObjectShape::Rect | ObjectShape::Ellipse | ObjectShape::Capsule => empty_box,
        ObjectShape::Polygon(p) | ObjectShape::Polyline(p) => p.len() < 2,
        _ => false,
    };
    let (points, closed) = if marker {
        (pin(style.marker_radius), true)
    } else {
        (upright.outline(48), upright.outline_closed())
    };
    let rot = if o.rotation.is_finite() {
        o.rotation.to_radians()
    } else {
        0.0
    };
    let (s, c) = rot.sin_cos();
    // Object space → screen: projected on isometric maps (markers are not), rotated.
    let screen = |[x, y]: [f32; 2]| -> [f32; 2] {
        let (x, y) = match iso {
            Some((tw, th)) if !marker => ((x - y) * tw / (2.0 * th), (x + y) * 0.5),
            _ => (x, y),
        };
        [o.x + x * c - y * s, o.y + x * s + y * c]
    };
    let pts: Vec<[f32; 2]> = points.into_iter().map(screen).collect();
    if pts.iter().any(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return None;
    }
    let lw = line_width(style);
    let pad = lw + 2.0;
    let (mut lo, mut hi) = ([f32::MAX; 2], [f32::MIN; 2]);
    for p in &pts {
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    let lo = [(lo[0] - pad).floor(), (lo[1] - pad).floor()];
    let hi = [(hi[0] + pad).ceil(), (hi[1] + pad).ceil()];
    let (ww, wh) = (hi[0] - lo[0], hi[1] - lo[1]);
    if !(ww.is_finite() && wh.is_finite()) || ww > 1e7 || wh > 1e7 {
        return None;
    }
    let side = ww.max(wh);
    let k = (max_side(style) as f32 / side).min(1.0);
    let (w, h) = (
        ((ww * k).ceil() as u32).max(1),
        ((wh * k).ceil() as u32).max(1),
    );
    let mut pm = tiny_skia::Pixmap::new(w, h)?;
    let mut pb = tiny_skia::PathBuilder::new();
    for (i, p) in pts.iter().enumerate() {
        let (x, y) = ((p[0] - lo[0]) * k, (p[1] - lo[1]) * k);
        if i == 0 {
            pb.move_to(x, y);
        } else {
            pb.line_to(x, y);
        }
    }
    if closed {
        pb.close();
    }
    let path = pb.finish()?;
    let paint = |rgba: [u8; 4]| {
        let mut p = tiny_skia::Paint::default();
        p.set_color_rgba8(rgba[0], rgba[1], rgba[2], rgba[3]);
        p.anti_alias = true;
        p
    };
    let id = tiny_skia::Transform::identity();
    if closed {
        let fill = paint([color[0], color[1], color[2], style.fill_alpha]);
        pm.fill_path(&path, &fill, tiny_skia::FillRule::Winding, id, None);
    }
    if lw > 0.0 {
        let stroke = tiny_skia::Stroke {
            width: lw * k,
            line_cap: tiny_skia::LineCap::Round,
            line_join: tiny_skia::LineJoin::Round,
            ..Default::default()
        };
        if style.shadow {
            let d = lw * 0.5 * k;
            let shadow = paint([0, 0, 0, color[3]]);
            pm.stroke_path(
                &path,
                &shadow,
                &stroke,
                tiny_skia::Transform::from_translate(d, d),
                None,
            );
        }
        pm.stroke_path(&path, &paint(color), &stroke, id, None);
    }
    // Premultiplied (tiny-skia) to the straight alpha atlases hold.
    let mut rgba = Vec::with_capacity(pm.pixels().len() * 4);
    for p in pm.pixels() {
        let c = p.demultiply();
        rgba.extend_from_slice(&[c.red(), c.green(), c.blue(), c.alpha()]);
    }
    Some((Image { w, h, rgba }, lo, [ww, wh]))
}
