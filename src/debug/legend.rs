//! Legends and scale bars for the top-down pictures: text in the embedded DejaVu Sans
//! (rasterised by `ab_glyph`), a level legend, a scale bar of a round length.

use ab_glyph::{Font, FontRef, PxScale, ScaleFont};
use std::sync::OnceLock;
use tiny_skia::{Color, Paint, Pixmap, Rect, Transform};

fn font() -> &'static FontRef<'static> {
    static F: OnceLock<FontRef<'static>> = OnceLock::new();
    F.get_or_init(|| {
        FontRef::try_from_slice(dejavu::sans::regular()).expect("embedded DejaVu Sans")
    })
}

/// Width of `text` at `px` pixels (em), pixels.
pub fn text_width(text: &str, px: f32) -> f32 {
    let f = font().as_scaled(PxScale::from(px));
    text.chars().map(|c| f.h_advance(f.glyph_id(c))).sum()
}

/// Draw `text` with its baseline's left end at `(x, y)`, `px` pixels high, in `rgb`.
pub fn draw_text(pm: &mut Pixmap, x: f32, y: f32, text: &str, px: f32, rgb: [u8; 3]) {
    let font = font();
    let scaled = font.as_scaled(PxScale::from(px));
    let (w, h) = (pm.width() as i32, pm.height() as i32);
    let mut pen = x;
    for c in text.chars() {
        let id = scaled.glyph_id(c);
        let g = id.with_scale_and_position(PxScale::from(px), ab_glyph::point(pen, y));
        pen += scaled.h_advance(id);
        let Some(o) = font.outline_glyph(g) else {
            continue;
        };
        let b = o.px_bounds();
        let pixels = pm.pixels_mut();
        o.draw(|gx, gy, cov| {
            let (px_, py) = (b.min.x as i32 + gx as i32, b.min.y as i32 + gy as i32);
            if px_ < 0 || py < 0 || px_ >= w || py >= h || cov <= 0.0 {
                return;
            }
            let p = &mut pixels[(py * w + px_) as usize];
            let d = p.demultiply();
            let a = cov.min(1.0);
            let mix = |dst: u8, src: u8| (dst as f32 * (1.0 - a) + src as f32 * a).round() as u8;
            *p = tiny_skia::ColorU8::from_rgba(
                mix(d.red(), rgb[0]),
                mix(d.green(), rgb[1]),
                mix(d.blue(), rgb[2]),
                255,
            )
            .premultiply();
        });
    }
}

/// Fill a rectangle (pixels), clipped to the picture.
fn fill(pm: &mut Pixmap, x0: f32, y0: f32, x1: f32, y1: f32, c: Color) {
    let (w, h) = (pm.width() as f32, pm.height() as f32);
    let r = Rect::from_ltrb(x0.max(0.0), y0.max(0.0), x1.min(w), y1.min(h));
    if let Some(r) = r {
        let mut paint = Paint::default();
        paint.set_color(c);
        paint.anti_alias = false;
        pm.fill_rect(r, &paint, Transform::identity(), None);
    }
}

/// The round length (1, 2 or 5 × 10ᵏ) nearest below `max`, and its label with `unit`.
pub fn round_length(max: f64, unit: &str) -> (f64, String) {
    if !(max.is_finite() && max > 0.0) {
        return (0.0, format!("0 {unit}"));
    }
    let p = 10f64.powf(max.log10().floor());
    let m = [5.0, 2.0, 1.0]
        .into_iter()
        .find(|m| m * p <= max)
        .unwrap_or(1.0);
    let len = m * p;
    let label = if unit == "m" && len >= 1000.0 {
        format!("{} km", len / 1000.0)
    } else if len >= 1.0 {
        format!("{len} {unit}")
    } else {
        format!("{len:.3} {unit}").trim_end_matches('0').to_string()
    };
    (len, label)
}

/// A scale bar at the picture's bottom-left: a round length of at most a quarter of
/// the width, `units_per_px` world units (`unit`, e.g. "m") per pixel, in alternating
/// white and black halves on a dark box with its label.
pub fn draw_scale_bar(pm: &mut Pixmap, units_per_px: f64, unit: &str) {
    let w = pm.width() as f32;
    let h = pm.height() as f32;
    let px = (h / 40.0).clamp(9.0, 18.0);
    let (len, label) = round_length(units_per_px * w as f64 / 4.0, unit);
    let bar = (len / units_per_px) as f32;
    if bar < 4.0 {
        return;
    }
    let (x0, y1) = (px, h - px);
    let tw = text_width(&label, px);
    fill(
        pm,
        x0 - 4.0,
        y1 - px * 2.2,
        x0 + bar.max(tw) + 4.0,
        y1 + 4.0,
        Color::from_rgba8(0, 0, 0, 150),
    );
    let y0 = y1 - px * 0.5;
    fill(pm, x0, y0, x0 + bar / 2.0, y1, Color::WHITE);
    fill(
        pm,
        x0 + bar / 2.0,
        y0,
        x0 + bar,
        y1,
        Color::from_rgba8(110, 110, 110, 255),
    );
    draw_text(pm, x0, y0 - px * 0.35, &label, px, [255, 255, 255]);
}

/// A legend at the picture's top-right: a swatch and a label per entry.
pub fn draw_legend(pm: &mut Pixmap, title: &str, entries: &[([u8; 3], String)]) {
    if entries.is_empty() {
        return;
    }
    let w = pm.width() as f32;
    let px = (pm.height() as f32 / 40.0).clamp(9.0, 16.0);
    let line = px * 1.35;
    let widest = entries
        .iter()
        .map(|(_, s)| text_width(s, px) + px * 1.6)
        .fold(text_width(title, px), f32::max);
    let (x0, y0) = (w - widest - px * 1.5, px * 0.6);
    let rows = entries.len() as f32 + 1.0;
    fill(
        pm,
        x0 - 4.0,
        y0 - 2.0,
        w - px * 0.5,
        y0 + rows * line + 4.0,
        Color::from_rgba8(0, 0, 0, 160),
    );
    draw_text(pm, x0, y0 + px, title, px, [255, 255, 255]);
    for (i, (rgb, label)) in entries.iter().enumerate() {
        let y = y0 + (i as f32 + 1.0) * line;
        fill(
            pm,
            x0,
            y + px * 0.2,
            x0 + px,
            y + px * 1.1,
            Color::from_rgba8(rgb[0], rgb[1], rgb[2], 255),
        );
        draw_text(pm, x0 + px * 1.6, y + px, label, px, [235, 235, 235]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_lengths_and_labels() {
        assert_eq!(round_length(730.0, "m"), (500.0, "500 m".to_string()));
        assert_eq!(round_length(2600.0, "m"), (2000.0, "2 km".to_string()));
        assert_eq!(round_length(19.0, "px"), (10.0, "10 px".to_string()));
        assert_eq!(round_length(0.3, "m").0, 0.2);
        assert_eq!(round_length(f64::NAN, "m").0, 0.0);
    }

    #[test]
    fn text_and_bars_draw_pixels() {
        let mut pm = Pixmap::new(200, 100).unwrap();
        pm.fill(Color::from_rgba8(0, 0, 255, 255));
        draw_scale_bar(&mut pm, 10.0, "m");
        draw_legend(
            &mut pm,
            "level",
            &[([255, 0, 0], "0".into()), ([0, 255, 0], "1".into())],
        );
        let px = pm.pixels();
        let white = px
            .iter()
            .filter(|p| p.red() == 255 && p.green() == 255 && p.blue() == 255)
            .count();
        let red = px
            .iter()
            .filter(|p| p.red() == 255 && p.green() == 0 && p.blue() == 0)
            .count();
        assert!(white > 50, "{white}");
        assert!(red > 20, "{red}");
    }
}
