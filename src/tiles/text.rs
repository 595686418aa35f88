//! Text objects laid out and rasterised as Tiled draws them: the embedded DejaVu Sans
//! (the face chosen by bold and italic) at the object's pixel size (the em), lines
//! broken at `\n` and, when wrapping, at word boundaries (anywhere inside a word wider
//! than the box, Qt's `WrapAtWordBoundaryOrAnywhere`), aligned in the object's box,
//! kerned, underlined and struck out. Glyphs are rasterised by `ab_glyph` at their
//! sub-pixel positions; a pixel's coverage combines overlapping glyphs as source-over
//! does (`a + b − a·b`).
//!
//! Units: map pixels, y down, relative to the object's box's top-left (its position,
//! before its rotation).

use super::map::{TextAlign, TextObject, TextVAlign};
use ab_glyph::{Font, FontRef, Glyph, GlyphId, PxScale, ScaleFont};
use std::sync::OnceLock;

/// The embedded faces: regular, bold, oblique, bold oblique.
struct Faces([FontRef<'static>; 4]);

fn faces() -> &'static Faces {
    static FACES: OnceLock<Faces> = OnceLock::new();
    FACES.get_or_init(|| {
        let f = |b: &'static [u8]| FontRef::try_from_slice(b).expect("embedded DejaVu Sans");
        Faces([
            f(dejavu::sans::regular()),
            f(dejavu::sans::bold()),
            f(dejavu::sans::oblique()),
            f(dejavu::sans::bold_oblique()),
        ])
    })
}

/// The family every text object is drawn in.
pub const EMBEDDED_FONT_FAMILY: &str = "DejaVu Sans";

/// Whether a font family named in a map is drawn as itself by the embedded font
/// (Tiled's default `sans-serif`, `sans`, DejaVu Sans, or no name); any other family
/// falls back to the embedded one (the caller warns).
pub fn is_embedded_family(family: &str) -> bool {
    let f = family.trim().to_ascii_lowercase();
    matches!(f.as_str(), "" | "sans-serif" | "sans" | "dejavu sans")
}

/// The embedded face a text object is drawn with.
pub fn text_face(t: &TextObject) -> &'static FontRef<'static> {
    &faces().0[t.bold as usize + 2 * t.italic as usize]
}

/// `ab_glyph`'s scale for a font whose em is `pixel_size` pixels (its scale is the
/// height from descent to ascent, not the em).
pub fn em_scale(font: &FontRef<'_>, pixel_size: f32) -> PxScale {
    let upem = font.units_per_em().unwrap_or(2048.0);
    PxScale::from(pixel_size * font.height_unscaled() / upem)
}

/// One laid-out line of a text object.
#[derive(Clone, Debug, PartialEq)]
pub struct TextLine {
    /// Its glyphs, positioned (x: pen, y: baseline), box coordinates.
    pub glyphs: Vec<Glyph>,
    /// Left and right of its ink-free extent (pen start, pen end without trailing
    /// spaces), box coordinates.
    pub x: [f32; 2],
    /// Baseline, box coordinates.
    pub baseline: f32,
}

/// A text object laid out in its box.
#[derive(Clone, Debug, PartialEq)]
pub struct TextLayout {
    /// Lines, top to bottom.
    pub lines: Vec<TextLine>,
    /// The scale glyphs are drawn at.
    pub scale: PxScale,
    /// Ascent, descent (negative) and line spacing at that scale, pixels.
    pub metrics: [f32; 3],
}

/// Lay out `t` in a `width × height` box (map pixels). Sizes that are not finite and
/// positive draw nothing; `width ≤ 0` turns wrapping off.
pub fn layout_text(t: &TextObject, width: f32, height: f32) -> TextLayout {
    let font = text_face(t);
    let size = if t.pixel_size.is_finite() && t.pixel_size > 0.0 {
        t.pixel_size.min(4096.0)
    } else {
        0.0
    };
    let scale = em_scale(font, size);
    let sf = font.as_scaled(scale);
    let (ascent, descent) = (sf.ascent(), sf.descent());
    let spacing = ascent - descent + sf.line_gap();
    let metrics = [ascent, descent, spacing];
    let mut out = TextLayout {
        lines: Vec::new(),
        scale,
        metrics,
    };
    if size == 0.0 {
        return out;
    }
    let width = if width.is_finite() { width } else { 0.0 };
    let height = if height.is_finite() { height } else { 0.0 };
    let wrap = t.wrap && width > 0.0;
    // Lines as (chars, ends a paragraph).
    let mut lines: Vec<(Vec<char>, bool)> = Vec::new();
    for para in t.text.split('\n') {
        let chars: Vec<char> = para.chars().filter(|&c| c != '\r').collect();
        if !wrap {
            lines.push((chars, true));
            continue;
        }
        let mut rest = &chars[..];
        loop {
            let n = fit(font, scale, t.kerning, rest, width);
            let (line, after) = rest.split_at(n);
            let mut after = after;
            // Spaces at a break belong to neither line.
            while after.first() == Some(&' ') {
                after = &after[1..];
            }
            lines.push((line.to_vec(), after.is_empty()));
            if after.is_empty() {
                break;
            }
            rest = after;
        }
    }
    let block = lines.len() as f32 * spacing;
    let top = match t.valign {
        TextVAlign::Top => 0.0,
        TextVAlign::Center => (height - block) * 0.5,
        TextVAlign::Bottom => height - block,
    };
    for (i, (chars, last)) in lines.iter().enumerate() {
        let trimmed = chars.len() - chars.iter().rev().take_while(|&&c| c == ' ').count();
        let natural = pen_width(font, scale, t.kerning, &chars[..trimmed]);
        let spaces = chars[..trimmed].iter().filter(|&&c| c == ' ').count();
        let justify = t.halign == TextAlign::Justify && !last && wrap && spaces > 0;
        let extra = if justify {
            ((width - natural) / spaces as f32).max(0.0)
        } else {
            0.0
        };
        let x0 = match t.halign {
            TextAlign::Left | TextAlign::Justify => 0.0,
            TextAlign::Center => (width - natural) * 0.5,
            TextAlign::Right => width - natural,
        };
        let baseline = top + ascent + i as f32 * spacing;
        let mut pen = Pen::new(font, scale, t.kerning, x0);
        let mut glyphs = Vec::with_capacity(chars.len());
        for &c in &chars[..trimmed] {
            let (id, x) = pen.add(c);
            glyphs.push(id.with_scale_and_position(scale, ab_glyph::point(x, baseline)));
            if c == ' ' {
                pen.x += extra;
            }
        }
        out.lines.push(TextLine {
            glyphs,
            x: [x0, pen.x],
            baseline,
        });
    }
    out
}

/// A pen moving along a line: glyph advances, kerned against the previous glyph when
/// asked.
struct Pen<'a> {
    font: ab_glyph::PxScaleFont<&'a FontRef<'a>>,
    kerning: bool,
    prev: Option<GlyphId>,
    /// Where the next glyph starts (before its kerning), pixels.
    x: f32,
}

impl<'a> Pen<'a> {
    fn new(font: &'a FontRef<'a>, scale: PxScale, kerning: bool, x: f32) -> Self {
        Self {
            font: font.as_scaled(scale),
            kerning,
            prev: None,
            x,
        }
    }

    /// Place `c`: its glyph and the pen position it is drawn at; the pen moves past it.
    fn add(&mut self, c: char) -> (GlyphId, f32) {
        let id = self.font.glyph_id(c);
        if let (Some(p), true) = (self.prev, self.kerning) {
            self.x += self.font.kern(p, id);
        }
        let at = self.x;
        self.x += self.font.h_advance(id);
        self.prev = Some(id);
        (id, at)
    }
}

/// Pen advance of `chars` on one line (kerned when asked).
fn pen_width(font: &FontRef<'_>, scale: PxScale, kerning: bool, chars: &[char]) -> f32 {
    let mut pen = Pen::new(font, scale, kerning, 0.0);
    for &c in chars {
        pen.add(c);
    }
    pen.x
}

/// How many of `chars` start the next wrapped line: up to the last space before the
/// line would be wider than `width` (trailing spaces may overhang), or, when a single
/// word is too wide, as many of its characters as fit (at least one).
fn fit(font: &FontRef<'_>, scale: PxScale, kerning: bool, chars: &[char], width: f32) -> usize {
    let mut pen = Pen::new(font, scale, kerning, 0.0);
    let mut last_break = None;
    for (i, &c) in chars.iter().enumerate() {
        pen.add(c);
        let x = pen.x;
        if c == ' ' {
            last_break = Some(i + 1);
            continue;
        }
        if x > width + 1e-3 {
            return match last_break {
                Some(b) => b,
                None => i.max(1),
            };
        }
    }
    chars.len()
}

/// The rectangles (box coordinates `[x0, y0, x1, y1]`) of a layout's underlines and
/// strike-out lines: the em's fifteenth thick (at least one pixel), under the baseline
/// by a tenth of the em and through it at 30 % of the em.
pub fn text_decorations(t: &TextObject, l: &TextLayout) -> Vec<[f32; 4]> {
    let em = t.pixel_size;
    let thick = (em / 15.0).max(1.0);
    let mut out = Vec::new();
    for line in &l.lines {
        if line.glyphs.is_empty() {
            continue;
        }
        let [x0, x1] = line.x;
        if t.underline {
            let y = line.baseline + em * 0.1;
            out.push([x0, y, x1, y + thick]);
        }
        if t.strikeout {
            let y = line.baseline - em * 0.3;
            out.push([x0, y, x1, y + thick]);
        }
    }
    out
}

/// Most pixels one text object's coverage may have (2²⁴, a 4096² image).
pub const MAX_TEXT_PIXELS: u64 = 1 << 24;

/// Coverage of a laid-out text object, `[x0, y0]` (box coordinates, whole pixels) the
/// top-left of a `w × h` grid: each glyph's coverage combined as source-over does,
/// then the decorations filled. Empty (0 × 0) when nothing is drawn or the text would
/// cover more than [`MAX_TEXT_PIXELS`].
pub fn text_coverage(t: &TextObject, l: &TextLayout) -> ([i32; 2], u32, u32, Vec<f32>) {
    let font = text_face(t);
    let mut outlined = Vec::new();
    let (mut lo, mut hi) = ([i32::MAX; 2], [i32::MIN; 2]);
    let mut grow = |a: [f32; 2], b: [f32; 2]| {
        lo = [
            lo[0].min(a[0].floor() as i32),
            lo[1].min(a[1].floor() as i32),
        ];
        hi = [hi[0].max(b[0].ceil() as i32), hi[1].max(b[1].ceil() as i32)];
    };
    for line in &l.lines {
        for g in &line.glyphs {
            if let Some(o) = font.outline_glyph(g.clone()) {
                let b = o.px_bounds();
                grow([b.min.x, b.min.y], [b.max.x, b.max.y]);
                outlined.push(o);
            }
        }
    }
    let decorations = text_decorations(t, l);
    for d in &decorations {
        grow([d[0], d[1]], [d[2], d[3]]);
    }
    if lo[0] >= hi[0] || lo[1] >= hi[1] {
        return ([0, 0], 0, 0, Vec::new());
    }
    let (w, h) = (
        (hi[0] as i64 - lo[0] as i64) as u64,
        (hi[1] as i64 - lo[1] as i64) as u64,
    );
    // Bounded before allocating: a text object of more than 2²⁴ pixels is not drawn.
    if w * h > MAX_TEXT_PIXELS {
        return ([0, 0], 0, 0, Vec::new());
    }
    let (w, h) = (w as u32, h as u32);
    let mut cov = vec![0f32; w as usize * h as usize];
    for o in &outlined {
        let b = o.px_bounds();
        let (bx, by) = (b.min.x as i32 - lo[0], b.min.y as i32 - lo[1]);
        o.draw(|x, y, c| {
            let (px, py) = (bx + x as i32, by + y as i32);
            if px >= 0 && py >= 0 && (px as u32) < w && (py as u32) < h {
                let v = &mut cov[py as usize * w as usize + px as usize];
                let c = c.clamp(0.0, 1.0);
                *v = *v + c - *v * c;
            }
        });
    }
    for d in &decorations {
        let (x0, x1) = (d[0].round() as i32 - lo[0], d[2].round() as i32 - lo[0]);
        let (y0, y1) = (d[1].round() as i32 - lo[1], d[3].round() as i32 - lo[1]);
        for y in y0.max(0)..y1.min(h as i32) {
            for x in x0.max(0)..x1.min(w as i32) {
                cov[y as usize * w as usize + x as usize] = 1.0;
            }
        }
    }
    (lo, w, h, cov)
}
