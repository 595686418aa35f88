//! A map object's outline in world pixels: what the 2D viewer debug-draws and what a
//! game can turn into a collider (a polygon) or a trigger.

use super::map::{MapObject, ObjectShape};

impl MapObject {
    /// The outline in world pixels (y down), rotated about the object's anchor:
    /// rectangles, tiles and text give their 4 corners, ellipses and capsules
    /// `segments` points (at least 8), polygons and polylines their vertices, a point
    /// its position. Whether the outline is closed: [`MapObject::outline_closed`].
    /// Tile objects rotate about their bottom-left corner (Tiled's default alignment on
    /// orthogonal maps); see [`MapObject::outline_about`] for others.
    pub fn outline(&self, segments: usize) -> Vec<[f32; 2]> {
        self.outline_about(segments, (0.0, 1.0))
    }

    /// [`MapObject::outline`] with a tile object rotated about the point `anchor` of its
    /// box, as fractions of its width and height from the top-left (its tileset's
    /// [`crate::tiles::ObjectAlignment::fraction`]); other shapes rotate about their
    /// position as always.
    pub fn outline_about(&self, segments: usize, anchor: (f32, f32)) -> Vec<[f32; 2]> {
        let (w, h) = (self.width, self.height);
        let n = segments.max(8);
        let local: Vec<[f32; 2]> = match &self.shape {
            ObjectShape::Rect | ObjectShape::Tile(_) | ObjectShape::Text(_) => {
                vec![[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]]
            }
            ObjectShape::Point => vec![[0.0, 0.0]],
            ObjectShape::Polygon(p) | ObjectShape::Polyline(p) => p.clone(),
            ObjectShape::Ellipse => (0..n)
                .map(|i| {
                    let a = i as f32 / n as f32 * std::f32::consts::TAU;
                    [w * 0.5 * (1.0 + a.cos()), h * 0.5 * (1.0 + a.sin())]
                })
                .collect(),
            ObjectShape::Capsule => {
                // Two half circles of radius half the shorter side, joined by straight
                // sides along the longer one.
                let r = 0.5 * w.min(h);
                let half = n / 2;
                let arc = |cx: f32, cy: f32, start: f32| {
                    (0..=half).map(move |i| {
                        let a = start + i as f32 / half as f32 * std::f32::consts::PI;
                        [cx + r * a.cos(), cy + r * a.sin()]
                    })
                };
                use std::f32::consts::FRAC_PI_2;
                if w >= h {
                    // Right end (from top to bottom), then left end.
                    arc(w - r, r, -FRAC_PI_2)
                        .chain(arc(r, r, FRAC_PI_2))
                        .collect()
                } else {
                    // Bottom end (right to left), then top end.
                    arc(r, h - r, 0.0)
                        .chain(arc(r, r, std::f32::consts::PI))
                        .collect()
                }
            }
        };
        // Tile objects rotate about their anchor (the box's top-left is stored).
        let pivot = match self.shape {
            ObjectShape::Tile(_) => [anchor.0 * w, anchor.1 * h],
            _ => [0.0, 0.0],
        };
        let (s, c) = self.rotation.to_radians().sin_cos();
        local
            .into_iter()
            .map(|[px, py]| {
                let (dx, dy) = (px - pivot[0], py - pivot[1]);
                // Clockwise on screen with y down is the usual rotation matrix.
                [
                    self.x + pivot[0] + dx * c - dy * s,
                    self.y + pivot[1] + dx * s + dy * c,
                ]
            })
            .collect()
    }

    /// Whether [`MapObject::outline`] is a closed loop (everything but polylines and
    /// points).
    pub fn outline_closed(&self) -> bool {
        !matches!(self.shape, ObjectShape::Polyline(_) | ObjectShape::Point)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tiles::Tile;

    fn obj(shape: ObjectShape, w: f32, h: f32, rotation: f32) -> MapObject {
        MapObject {
            id: 1,
            name: "o".into(),
            class: String::new(),
            x: 10.0,
            y: 20.0,
            width: w,
            height: h,
            rotation,
            visible: true,
            shape,
        }
    }

    fn close(a: [f32; 2], b: [f32; 2]) -> bool {
        (a[0] - b[0]).abs() < 1e-3 && (a[1] - b[1]).abs() < 1e-3
    }

    #[test]
    fn outlines_lie_on_their_shapes_and_rotate_about_the_anchor() {
        // A rectangle turned 90° clockwise about its top-left: (w, 0) goes to (0, w).
        let r = obj(ObjectShape::Rect, 4.0, 2.0, 90.0).outline(8);
        assert!(close(r[1], [10.0, 24.0]), "{r:?}");
        assert!(close(r[2], [8.0, 24.0]), "{r:?}");
        // A tile object turns about its bottom-left, which stays put.
        let t = obj(ObjectShape::Tile(Tile::new(1)), 4.0, 2.0, 90.0).outline(8);
        assert!(close(t[3], [10.0, 22.0]), "{t:?}");
        // Centre-aligned (box at (10, 20), 4 × 2): turned 180° about (12, 21), its
        // corners swap places.
        let c = obj(ObjectShape::Tile(Tile::new(1)), 4.0, 2.0, 180.0).outline_about(8, (0.5, 0.5));
        assert!(
            close(c[0], [14.0, 22.0]) && close(c[2], [10.0, 20.0]),
            "{c:?}"
        );
        // Every ellipse point satisfies the ellipse equation.
        for p in obj(ObjectShape::Ellipse, 30.0, 12.0, 0.0).outline(64) {
            let (u, v) = ((p[0] - 25.0) / 15.0, (p[1] - 26.0) / 6.0);
            assert!((u * u + v * v - 1.0).abs() < 1e-4, "{p:?}");
        }
        // Capsule points are within its box and at distance r from a spine point.
        for (w, h) in [(40.0, 10.0), (10.0, 40.0)] {
            let pts = obj(ObjectShape::Capsule, w, h, 0.0).outline(32);
            let r = 0.5f32 * w.min(h);
            for p in &pts {
                let (lx, ly) = (p[0] - 10.0, p[1] - 20.0);
                assert!(lx > -1e-3 && lx < w + 1e-3 && ly > -1e-3 && ly < h + 1e-3);
                // Nearest point on the spine segment.
                let (sx, sy) = if w >= h {
                    (lx.clamp(r, w - r), r)
                } else {
                    (r, ly.clamp(r, h - r))
                };
                let d = ((lx - sx).powi(2) + (ly - sy).powi(2)).sqrt();
                assert!((d - r).abs() < 1e-3, "{w}x{h}: {p:?} at {d}");
            }
        }
        let poly = obj(
            ObjectShape::Polyline(vec![[0.0, 0.0], [5.0, 1.0]]),
            0.0,
            0.0,
            0.0,
        );
        assert_eq!(poly.outline(8), vec![[10.0, 20.0], [15.0, 21.0]]);
        assert!(!poly.outline_closed());
        assert_eq!(
            obj(ObjectShape::Point, 0.0, 0.0, 0.0).outline(8),
            vec![[10.0, 20.0]]
        );
    }
}
