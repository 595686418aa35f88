//! A picture of a 2D broadphase: the regions it uses (spatial-hash cells or quadtree
//! nodes, brighter the more objects they hold) and the objects' boxes, x to the right
//! and y up, with a legend and a scale bar in world units.

use super::map::MapError;
use crate::math::Aabb2;
use crate::spatial::Broadphase;
use tiny_skia::{Color, Paint, PathBuilder, Pixmap, Rect, Stroke, Transform};

/// Draw `bp`'s regions and the boxes in `boxes` onto a `size`-pixel-wide square image
/// covering `view` (world units; the longer side fits).
pub fn draw_broadphase_map(
    bp: &dyn Broadphase,
    boxes: &[Aabb2],
    view: Aabb2,
    size: u32,
) -> Result<Pixmap, MapError> {
    if !(16..=8192).contains(&size) || view.check().is_err() {
        return Err(MapError::Size);
    }
    let ext = (view.max - view.min).max_element().max(1e-6);
    let scale = size as f32 / ext;
    let mut pix = Pixmap::new(size, size).ok_or(MapError::Size)?;
    pix.fill(Color::from_rgba8(16, 18, 24, 255));
    // World y up, image y down; clipped to the image (tiny-skia expects on-canvas
    // rectangles), `None` when nothing is left.
    let side = size as f32;
    let to_px = |b: &Aabb2| {
        let x0 = ((b.min.x - view.min.x) * scale).max(0.0);
        let x1 = ((b.max.x - view.min.x) * scale).min(side);
        let y0 = ((view.max.y - b.max.y) * scale).max(0.0);
        let y1 = ((view.max.y - b.min.y) * scale).min(side);
        if !(x0 < side && y0 < side && x1 > 0.0 && y1 > 0.0) {
            return None;
        }
        // At least one pixel, so no sub-pixel rectangle reaches tiny-skia.
        let (x0, y0) = (x0.min(side - 1.0), y0.min(side - 1.0));
        Rect::from_ltrb(x0, y0, x1.max(x0 + 1.0), y1.max(y0 + 1.0))
    };
    let mut regions = Vec::new();
    bp.for_each_region(&mut |b, n| regions.push((b, n)));
    let max_n = regions.iter().map(|r| r.1).max().unwrap_or(1).max(1);
    let mut paint = Paint {
        anti_alias: false,
        ..Paint::default()
    };
    for (b, n) in &regions {
        if let Some(r) = to_px(b) {
            let t = (*n as f32 / max_n as f32).sqrt();
            paint.set_color_rgba8(30, (40.0 + 120.0 * t) as u8, (60.0 + 160.0 * t) as u8, 255);
            pix.fill_rect(r, &paint, Transform::identity(), None);
            let path = PathBuilder::from_rect(r);
            paint.set_color_rgba8(70, 80, 100, 255);
            pix.stroke_path(
                &path,
                &paint,
                &Stroke {
                    width: 0.5,
                    ..Stroke::default()
                },
                Transform::identity(),
                None,
            );
        }
    }
    paint.set_color_rgba8(250, 190, 60, 170);
    for b in boxes {
        if let Some(r) = to_px(b) {
            pix.fill_rect(r, &paint, Transform::identity(), None);
        }
    }
    super::legend::draw_legend(
        &mut pix,
        "broadphase",
        &[
            ([30, 40, 60], "empty region".into()),
            ([30, 160, 220], format!("region, {max_n} objects")),
            ([250, 190, 60], format!("object ({})", boxes.len())),
        ],
    );
    super::legend::draw_scale_bar(&mut pix, 1.0 / scale as f64, "units");
    Ok(pix)
}
