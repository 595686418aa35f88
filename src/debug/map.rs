//! A top-down picture of a selection: X to the right, +Z down the image (row 0 of the
//! heightfield at the top), heights shaded in gray.
//!
//! * drawn quadrants are tinted by their node's level ([`level_color`]: level 0 red,
//!   then orange, yellow, green, cyan, blue, violet, ...), node outlines in dark gray;
//! * terrain that nothing covers (culled or beyond the view distance) is dark;
//! * the frustum's edges are drawn in white, the camera as a white dot with a line
//!   along its view direction;
//! * a legend (top right) names the levels drawn and their cell sizes; a scale bar
//!   (bottom left) gives metres.

use crate::math::Frustum;
use crate::terrain::{LodSelection, Terrain};
use crate::Camera;
use tiny_skia::{Color, Paint, PathBuilder, Pixmap, Rect, Stroke, Transform};

/// Size of the picture.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapOptions {
    /// Longest side of the image in pixels (default 1024, at most 8192).
    pub max_size: u32,
}

impl Default for MapOptions {
    fn default() -> Self {
        Self { max_size: 1024 }
    }
}

/// Why a map could not be drawn or saved.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    /// Image size out of range.
    #[error("map size must be 16..=8192 pixels")]
    Size,
    /// Writing the PNG failed.
    #[error("cannot write PNG: {0}")]
    Png(String),
    /// The terrain's heights are paged from a source, not resident.
    #[error("a map draws a resident terrain's heights; this terrain is paged from a source")]
    NotResident,
}

/// Colour of a level (cycles after 8 levels).
pub fn level_color(level: u8) -> [u8; 3] {
    const C: [[u8; 3]; 8] = [
        [230, 40, 40],
        [240, 140, 30],
        [240, 220, 40],
        [70, 200, 70],
        [40, 200, 210],
        [50, 100, 230],
        [150, 70, 220],
        [220, 80, 180],
    ];
    C[level as usize % C.len()]
}

/// Draw `sel` (made for `camera`) over `terrain`.
pub fn draw_lod_map(
    terrain: &Terrain,
    camera: &Camera,
    sel: &LodSelection,
    opts: &MapOptions,
) -> Result<Pixmap, MapError> {
    if !(16..=8192).contains(&opts.max_size) {
        return Err(MapError::Size);
    }
    let hf = terrain.heightfield().ok_or(MapError::NotResident)?;
    let tree = terrain.tree();
    let (cx, cz) = tree.cells();
    // Pixels per cell.
    let scale = opts.max_size as f32 / cx.max(cz) as f32;
    let (w, h) = (
        ((cx as f32 * scale).round() as u32).max(1),
        ((cz as f32 * scale).round() as u32).max(1),
    );
    let mut pm = Pixmap::new(w, h).ok_or(MapError::Size)?;
    // Per pixel: which level covers it (255 = none).
    let mut level = vec![u8::MAX; (w * h) as usize];
    for n in &sel.nodes {
        let (x0, z0, x1, z1) = tree.cell_rect(n.id);
        let half = tree.node_cells(n.id.level as u32) / 2;
        for q in 0..4u8 {
            if n.quadrants & (1 << q) == 0 {
                continue;
            }
            let qx0 = x0 + (q & 1) as u32 * half;
            let qz0 = z0 + (q >> 1) as u32 * half;
            let qx1 = (qx0 + half).min(x1);
            let qz1 = (qz0 + half).min(z1);
            let px = |c: u32| ((c as f32 * scale).round() as u32).min(w);
            let pz = |c: u32| ((c as f32 * scale).round() as u32).min(h);
            for y in pz(qz0)..pz(qz1) {
                for x in px(qx0)..px(qx1) {
                    level[(y * w + x) as usize] = n.id.level;
                }
            }
        }
    }
    let (lo, hi) = hf.height_range();
    let range = (hi - lo).max(1e-6);
    let sp = hf.spacing();
    let pixels = pm.pixels_mut();
    for y in 0..h {
        for x in 0..w {
            let lx = (x as f32 + 0.5) / scale * sp;
            let lz = (y as f32 + 0.5) / scale * sp;
            let n = hf.normal_bilinear(lx, lz);
            let shade = 0.35
                + 0.4 * ((hf.height_bilinear(lx, lz) - lo) / range)
                + 0.25 * n.dot(glam::Vec3::new(-0.5, 0.8, -0.3).normalize()).max(0.0);
            let shade = shade.clamp(0.0, 1.0);
            let l = level[(y * w + x) as usize];
            let rgb = if l == u8::MAX {
                let g = (shade * 70.0) as u8;
                [g, g, g]
            } else {
                let c = level_color(l);
                c.map(|v| (v as f32 * (0.45 + 0.55 * shade)) as u8)
            };
            pixels[(y * w + x) as usize] =
                tiny_skia::ColorU8::from_rgba(rgb[0], rgb[1], rgb[2], 255).premultiply();
        }
    }
    // Node outlines.
    let mut paint = Paint::default();
    paint.set_color(Color::from_rgba8(20, 20, 20, 200));
    paint.anti_alias = false;
    let stroke = Stroke {
        width: 1.0,
        ..Stroke::default()
    };
    let mut pb = PathBuilder::new();
    for n in &sel.nodes {
        let (x0, z0, x1, z1) = tree.cell_rect(n.id);
        if let Some(r) = Rect::from_ltrb(
            x0 as f32 * scale,
            z0 as f32 * scale,
            x1 as f32 * scale,
            z1 as f32 * scale,
        ) {
            pb.push_rect(r);
        }
    }
    if let Some(p) = pb.finish() {
        pm.stroke_path(&p, &paint, &stroke, Transform::identity(), None);
    }
    // Frustum edges and camera, terrain-local metres → pixels.
    let origin = hf.origin();
    let to_px = |v: glam::Vec3| (v.x / sp * scale, v.z / sp * scale);
    // Frustum edges clipped to the terrain's height slab, so the outline shows the part
    // of the frustum that can touch the terrain.
    let corners = Frustum::corners(camera.view_projection(origin));
    let edges = [
        (0, 1),
        (1, 2),
        (2, 3),
        (3, 0),
        (4, 5),
        (5, 6),
        (6, 7),
        (7, 4),
        (0, 4),
        (1, 5),
        (2, 6),
        (3, 7),
    ];
    let mut pb = PathBuilder::new();
    for (a, b) in edges {
        if let Some((p, q)) = clip_to_slab(corners[a], corners[b], lo, hi) {
            let (ax, ay) = to_px(p);
            let (bx, by) = to_px(q);
            if [ax, ay, bx, by]
                .iter()
                .all(|v| v.is_finite() && v.abs() < 1e7)
            {
                pb.move_to(ax, ay);
                pb.line_to(bx, by);
            }
        }
    }
    let eye = camera.local_position(origin);
    let (ex, ey) = to_px(eye);
    let f = camera.forward();
    let flat = glam::Vec2::new(f.x, f.z).normalize_or_zero() * 30.0;
    pb.move_to(ex, ey);
    pb.line_to(ex + flat.x, ey + flat.y);
    paint.set_color(Color::from_rgba8(255, 255, 255, 230));
    paint.anti_alias = true;
    let thick = Stroke {
        width: 2.0,
        ..Stroke::default()
    };
    if let Some(p) = pb.finish() {
        pm.stroke_path(&p, &paint, &thick, Transform::identity(), None);
    }
    if let Some(c) = PathBuilder::from_circle(ex, ey, 5.0) {
        pm.fill_path(
            &c,
            &paint,
            tiny_skia::FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
    // Legend (the levels drawn, with their cell size) and scale bar.
    let mut levels: Vec<u8> = sel.nodes.iter().map(|n| n.id.level).collect();
    levels.sort_unstable();
    levels.dedup();
    let cell = |l: u8| {
        let m = sp as f64 * (1u64 << l) as f64;
        if m >= 1.0 {
            format!("{} ({m:.0} m cells)", l)
        } else {
            format!("{} ({m:.2} m cells)", l)
        }
    };
    let mut entries: Vec<([u8; 3], String)> =
        levels.iter().map(|&l| (level_color(l), cell(l))).collect();
    entries.push(([70, 70, 70], "not drawn".into()));
    super::legend::draw_legend(&mut pm, "LOD level", &entries);
    super::legend::draw_scale_bar(&mut pm, (sp / scale) as f64, "m");
    Ok(pm)
}

/// The part of segment `a`–`b` with `lo <= y <= hi`, if any.
fn clip_to_slab(
    a: glam::Vec3,
    b: glam::Vec3,
    lo: f32,
    hi: f32,
) -> Option<(glam::Vec3, glam::Vec3)> {
    let (mut t0, mut t1) = (0f32, 1f32);
    let dy = b.y - a.y;
    if dy.abs() < 1e-12 {
        if a.y < lo || a.y > hi {
            return None;
        }
    } else {
        let (ta, tb) = ((lo - a.y) / dy, (hi - a.y) / dy);
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
        if t0 > t1 {
            return None;
        }
    }
    Some((a + (b - a) * t0, a + (b - a) * t1))
}
