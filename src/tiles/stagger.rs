//! Staggered and hexagonal grids, placed as Tiled places them (its `HexagonalRenderer`,
//! of which the staggered renderer is the case with side length 0): every other row
//! (stagger axis y) or column (axis x) is shifted by half a tile. Tile `(x, y)`'s box
//! is `tile_width × tile_height` pixels; its footprint is the hexagon (or, with side
//! length 0, the diamond) inscribed in that box, and the footprints tile the plane.

use super::map::{Orientation, Stagger, StaggerAxis, TileMap, TilePos};

/// Tiled's render parameters of a staggered (`side = 0`) or hexagonal grid, in pixels.
/// Tiled rounds the tile size down to even numbers for these grids; so does this.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Grid {
    pub stagger: Stagger,
    pub tw: i64,
    pub th: i64,
    pub side_x: i64,
    pub side_y: i64,
    pub col_w: i64,
    pub row_h: i64,
}

impl TileMap {
    /// The grid of a staggered or hexagonal map.
    pub(crate) fn stagger_grid(&self) -> Option<Grid> {
        match self.orientation {
            Orientation::Staggered(s) => Some(Grid::new(s, self.tile_width, self.tile_height, 0)),
            Orientation::Hexagonal {
                stagger,
                side_length,
            } => Some(Grid::new(
                stagger,
                self.tile_width,
                self.tile_height,
                side_length,
            )),
            _ => None,
        }
    }
}

impl Grid {
    /// The grid of `tile_w × tile_h` tiles with hexagon side `side` (0: staggered).
    pub fn new(stagger: Stagger, tile_w: u32, tile_h: u32, side: u32) -> Self {
        let (tw, th) = ((tile_w & !1) as i64, (tile_h & !1) as i64);
        let (side_x, side_y) = match stagger.axis {
            StaggerAxis::X => (side as i64, 0),
            StaggerAxis::Y => (0, side as i64),
        };
        let (off_x, off_y) = ((tw - side_x) / 2, (th - side_y) / 2);
        Self {
            stagger,
            tw,
            th,
            side_x,
            side_y,
            col_w: off_x + side_x,
            row_h: off_y + side_y,
        }
    }

    /// Whether row or column `i` of the staggered axis is shifted.
    #[inline]
    pub fn shifted(&self, i: i64) -> bool {
        (i & 1 == 1) ^ self.stagger.even
    }

    /// Pixels from one tile to the next along x and y (ignoring the shift).
    #[inline]
    pub fn step(&self) -> (i64, i64) {
        match self.stagger.axis {
            StaggerAxis::X => (self.col_w, self.th + self.side_y),
            StaggerAxis::Y => (self.tw + self.side_x, self.row_h),
        }
    }

    /// Top-left of tile `p`'s box, pixels (Tiled's `tileToScreenCoords`).
    #[inline]
    pub fn tile_to_world(&self, p: TilePos) -> (f64, f64) {
        let (x, y) = (p.x as i64, p.y as i64);
        let (sx, sy) = self.step();
        let (mut px, mut py) = (x * sx, y * sy);
        match self.stagger.axis {
            StaggerAxis::X if self.shifted(x) => py += self.row_h,
            StaggerAxis::Y if self.shifted(y) => px += self.col_w,
            _ => {}
        }
        (px as f64, py as f64)
    }

    /// The footprint's vertices relative to the box's top-left, clockwise from the top.
    pub fn footprint(&self) -> [(f64, f64); 6] {
        let (w, h) = (self.tw as f64, self.th as f64);
        match self.stagger.axis {
            StaggerAxis::Y => {
                let oy = ((self.th - self.side_y) / 2) as f64;
                let s = self.side_y as f64;
                [
                    (w * 0.5, 0.0),
                    (w, oy),
                    (w, oy + s),
                    (w * 0.5, h),
                    (0.0, oy + s),
                    (0.0, oy),
                ]
            }
            StaggerAxis::X => {
                let ox = ((self.tw - self.side_x) / 2) as f64;
                let s = self.side_x as f64;
                [
                    (ox, 0.0),
                    (ox + s, 0.0),
                    (w, h * 0.5),
                    (ox + s, h),
                    (ox, h),
                    (0.0, h * 0.5),
                ]
            }
        }
    }

    /// Whether `(x, y)` (relative to a box's top-left) is inside the footprint,
    /// boundary included.
    fn inside(&self, x: f64, y: f64) -> bool {
        let v = self.footprint();
        (0..6).all(|i| {
            let (a, b) = (v[i], v[(i + 1) % 6]);
            // Clockwise on screen (y down): inside is to the right of each edge.
            (b.0 - a.0) * (y - a.1) - (b.1 - a.1) * (x - a.0) >= -1e-9
        })
    }

    /// The tile whose footprint contains world point `(x, y)`; on a shared edge, the
    /// first of the candidates in row-major order.
    pub fn world_to_tile(&self, x: f64, y: f64) -> TilePos {
        let (sx, sy) = self.step();
        let (sx, sy) = (sx.max(1) as f64, sy.max(1) as f64);
        let gx = (x / sx).floor() as i64;
        let gy = (y / sy).floor() as i64;
        let clamp = |v: i64| v.clamp(i32::MIN as i64 + 4, i32::MAX as i64 - 4);
        let (gx, gy) = (clamp(gx), clamp(gy));
        let mut best: Option<(f64, TilePos)> = None;
        for ty in gy - 2..=gy + 1 {
            for tx in gx - 2..=gx + 1 {
                let p = TilePos {
                    x: tx as i32,
                    y: ty as i32,
                };
                let (bx, by) = self.tile_to_world(p);
                let (rx, ry) = (x - bx, y - by);
                if self.inside(rx, ry) {
                    return p;
                }
                // Nearest centre as the fallback (a point in no footprint: rounding).
                let d = (rx - self.tw as f64 * 0.5).powi(2) + (ry - self.th as f64 * 0.5).powi(2);
                if best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, p));
                }
            }
        }
        best.map_or(TilePos::default(), |b| b.1)
    }

    /// The inclusive tile range whose boxes can touch `[x0, x1] × [y0, y1]`.
    pub fn tile_range(&self, x0: f64, y0: f64, x1: f64, y1: f64) -> (TilePos, TilePos) {
        let (sx, sy) = self.step();
        let (sx, sy) = (sx.max(1) as f64, sy.max(1) as f64);
        let f = |v: f64| {
            v.floor()
                .clamp(i32::MIN as f64 / 2.0, i32::MAX as f64 / 2.0) as i32
        };
        // A box reaches `tw` (plus the shift) right and `th` down from its top-left.
        let reach_x = (self.tw + self.col_w) as f64;
        let reach_y = (self.th + self.row_h) as f64;
        (
            TilePos {
                x: f((x0 - reach_x) / sx),
                y: f((y0 - reach_y) / sy),
            },
            TilePos {
                x: f(x1 / sx) + 1,
                y: f(y1 / sy) + 1,
            },
        )
    }

    /// The world box covered by the boxes of tiles `lo..=hi`, pixels.
    pub fn range_box(&self, lo: TilePos, hi: TilePos) -> ((f64, f64), (f64, f64)) {
        let (sx, sy) = self.step();
        let (shift_x, shift_y) = match self.stagger.axis {
            StaggerAxis::X => (0, self.row_h),
            StaggerAxis::Y => (self.col_w, 0),
        };
        (
            (lo.x as f64 * sx as f64, lo.y as f64 * sy as f64),
            (
                (hi.x as f64 * sx as f64) + (shift_x + self.tw) as f64,
                (hi.y as f64 * sy as f64) + (shift_y + self.th) as f64,
            ),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn grids() -> Vec<Grid> {
        let mut out = Vec::new();
        for axis in [StaggerAxis::X, StaggerAxis::Y] {
            for even in [false, true] {
                for (w, h, side) in [
                    (32, 16, 0),
                    (64, 32, 0),
                    (14, 12, 6),
                    (32, 28, 16),
                    (33, 31, 8),
                ] {
                    out.push(Grid::new(Stagger { axis, even }, w, h, side));
                }
            }
        }
        out
    }

    #[test]
    fn places_tiles_as_tiled_does() {
        // Tiled's staggered example (isometric_staggered_grass_and_water: 64×32, axis
        // y, odd): odd rows shift right by half a tile, rows step by half a tile.
        let g = Grid::new(
            Stagger {
                axis: StaggerAxis::Y,
                even: false,
            },
            64,
            32,
            0,
        );
        assert_eq!(g.tile_to_world(TilePos { x: 0, y: 0 }), (0.0, 0.0));
        assert_eq!(g.tile_to_world(TilePos { x: 0, y: 1 }), (32.0, 16.0));
        assert_eq!(g.tile_to_world(TilePos { x: 2, y: 3 }), (160.0, 48.0));
        // Tiled's hexagonal-mini (14×12, side 6, axis y, odd): rows step by 9.
        let h = Grid::new(
            Stagger {
                axis: StaggerAxis::Y,
                even: false,
            },
            14,
            12,
            6,
        );
        assert_eq!(h.tile_to_world(TilePos { x: 1, y: 1 }), (21.0, 9.0));
        assert_eq!(h.tile_to_world(TilePos { x: 1, y: 2 }), (14.0, 18.0));
        // Axis x, even: even columns shift down.
        let x = Grid::new(
            Stagger {
                axis: StaggerAxis::X,
                even: true,
            },
            32,
            28,
            16,
        );
        assert_eq!(x.tile_to_world(TilePos { x: 0, y: 0 }), (0.0, 14.0));
        assert_eq!(x.tile_to_world(TilePos { x: 1, y: 0 }), (24.0, 0.0));
    }

    #[test]
    fn footprints_tile_the_plane_and_round_trip() {
        let mut rng = SplitMix64::new(9);
        for g in grids() {
            // Every tile's centre maps back to it.
            for ty in -6..6 {
                for tx in -6..6 {
                    let p = TilePos { x: tx, y: ty };
                    let (bx, by) = g.tile_to_world(p);
                    let c = (bx + g.tw as f64 * 0.5, by + g.th as f64 * 0.5);
                    assert_eq!(g.world_to_tile(c.0, c.1), p, "{g:?} {p:?}");
                }
            }
            // Random points: in exactly one footprint (away from edges), the one found.
            for _ in 0..2000 {
                let (x, y) = (
                    rng.range_f32(-300.0, 300.0) as f64,
                    rng.range_f32(-300.0, 300.0) as f64,
                );
                let mut holders = Vec::new();
                for ty in -40..40 {
                    for tx in -40..40 {
                        let p = TilePos { x: tx, y: ty };
                        let (bx, by) = g.tile_to_world(p);
                        if g.inside(x - bx, y - by) {
                            holders.push(p);
                        }
                    }
                }
                assert!(!holders.is_empty(), "{g:?}: ({x}, {y}) in no footprint");
                assert!(
                    holders.contains(&g.world_to_tile(x, y)),
                    "{g:?}: ({x}, {y})"
                );
                // The range of a box around the point holds the tile.
                let (lo, hi) = g.tile_range(x - 1.0, y - 1.0, x + 1.0, y + 1.0);
                let t = g.world_to_tile(x, y);
                assert!(lo.x <= t.x && t.x <= hi.x && lo.y <= t.y && t.y <= hi.y);
            }
        }
    }
}
