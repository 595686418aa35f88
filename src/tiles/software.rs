//! The CPU tile renderer: a view of a map drawn into a tiny-skia pixmap, nearest
//! texels, pixel-exact at integer zooms (the golden reference for the GPU path).

use super::draw::{quads_in_range, TileQuad, FLIP_D, FLIP_H, FLIP_V};
use super::map::{Tile, TileMap};
use super::tileset::Tileset;
use crate::math::Aabb2;
use glam::Vec2;

/// The one 2D camera of the tile engine (CPU renderer, GPU pass, viewer): the world
/// point (map pixels, y down) at the image's top-left and the zoom (screen pixels per
/// map pixel). The GPU pass takes any zoom > 0; the CPU renderer is pixel-exact and
/// takes whole zooms ≥ 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View2 {
    /// World x at the left edge, map pixels.
    pub x: f32,
    /// World y at the top edge, map pixels (y down).
    pub y: f32,
    /// Screen pixels per map pixel (> 0; whole and ≥ 1 for the CPU renderer).
    pub zoom: f32,
}

/// Why a view could not be drawn.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TileRenderError {
    /// Zero or oversized image, or zoom 0.
    #[error("bad view: {0}")]
    View(String),
    /// An atlas image's size differs from its tileset's.
    #[error("tileset {0}: atlas image size does not match the tileset")]
    Atlas(String),
}

/// A tileset and its atlas pixels (RGBA8, straight alpha, row-major).
pub struct Atlas<'a> {
    /// The tileset.
    pub set: &'a Tileset,
    /// `set.image_width × set.image_height` RGBA8 pixels.
    pub rgba: &'a [u8],
}

/// The source texel of tile pixel `(u, v)` after the tile's flips (Tiled's order:
/// diagonal first, then horizontal and vertical).
fn flipped(t: Tile, u: u32, v: u32, w: u32, h: u32) -> (u32, u32) {
    let (mut u, mut v) = (u, v);
    if t.flip_d {
        std::mem::swap(&mut u, &mut v);
    }
    // (Non-square images swapped diagonally: clamp into the image, as the shader does.)
    let (mut u, mut v) = (u.min(w - 1), v.min(h - 1));
    if t.flip_h {
        u = w - 1 - u;
    }
    if t.flip_v {
        v = h - 1 - v;
    }
    (u.min(w - 1), v.min(h - 1))
}

/// Source-over blend of straight-alpha `src`, multiplied by `tint` (RGBA8) and
/// `opacity`, onto premultiplied `dst`.
fn blend(dst: &mut [u8], src: &[u8], opacity: f32, tint: [u8; 4]) {
    let a = src[3] as f32 / 255.0 * opacity * (tint[3] as f32 / 255.0);
    if a <= 0.0 {
        return;
    }
    for c in 0..3 {
        let s = src[c] as f32 * (tint[c] as f32 / 255.0) * a;
        dst[c] = (s + dst[c] as f32 * (1.0 - a)).round().min(255.0) as u8;
    }
    dst[3] = (a * 255.0 + dst[3] as f32 * (1.0 - a)).round().min(255.0) as u8;
}

/// Draw the visible layers of `map` (tile layers bottom to top with their opacity,
/// object-layer sprites) as seen by `view` into a `width × height` pixmap; animated
/// tiles show their frame at `time_ms`. Tiles whose gid is in no tileset are skipped.
/// This is [`quads_in_range`] followed by [`rasterize`].
pub fn render_view(
    map: &TileMap,
    atlases: &[Atlas],
    width: u32,
    height: u32,
    view: View2,
    time_ms: u64,
) -> Result<tiny_skia::Pixmap, TileRenderError> {
    check_view(width, height, view)?;
    let sets: Vec<Tileset> = atlases.iter().map(|a| a.set.clone()).collect();
    let mut quads = Vec::new();
    quads_in_range(
        map,
        &sets,
        view.world_rect(width, height),
        time_ms,
        &mut quads,
    );
    rasterize(&quads, atlases, width, height, view)
}

fn check_view(width: u32, height: u32, view: View2) -> Result<(), TileRenderError> {
    let whole_zoom = (1.0..=4096.0).contains(&view.zoom) && view.zoom.fract() == 0.0;
    if !(whole_zoom && view.x.is_finite() && view.y.is_finite()) {
        return Err(TileRenderError::View(format!(
            "zoom {} must be a whole number in 1..=4096 (the CPU renderer is pixel-exact) \
             and the origin finite",
            view.zoom
        )));
    }
    if width == 0 || height == 0 || width as u64 * height as u64 > 1 << 28 {
        return Err(TileRenderError::View(format!(
            "image size {width}×{height}"
        )));
    }
    Ok(())
}

impl View2 {
    /// The world rectangle (map pixels) a `width × height` image of this view shows.
    pub fn world_rect(&self, width: u32, height: u32) -> Aabb2 {
        let z = if self.zoom > 0.0 { self.zoom } else { 1.0 };
        let lo = Vec2::new(self.x, self.y);
        Aabb2::new(lo, lo + Vec2::new(width as f32, height as f32) / z)
    }
}

/// Rasterise a draw list (painter's order) with nearest texels: a screen pixel is
/// covered by a quad when its centre lies in the quad's screen rectangle (half-open,
/// the GPU's rule; for a rotated quad, in its rotated rectangle), and shows the texel
/// under that centre after the quad's flips (Tiled's order: diagonal first, then
/// horizontal and vertical), the image stretched to the quad's size. Source-over
/// blending with the quad's opacity and tint; transparent background.
pub fn rasterize(
    quads: &[TileQuad],
    atlases: &[Atlas],
    width: u32,
    height: u32,
    view: View2,
) -> Result<tiny_skia::Pixmap, TileRenderError> {
    check_view(width, height, view)?;
    for a in atlases {
        if a.rgba.len() as u64 != a.set.image_width as u64 * a.set.image_height as u64 * 4 {
            return Err(TileRenderError::Atlas(a.set.name.clone()));
        }
    }
    let mut pm = tiny_skia::Pixmap::new(width, height).expect("size checked");
    let z = view.zoom as f64;
    let data = pm.data_mut();
    for q in quads {
        let Some(a) = atlases.get(q.atlas as usize) else {
            continue;
        };
        let (sw, sh) = (q.size[0] as u32, q.size[1] as u32);
        let (dw, dh) = (q.dst[0] as f64, q.dst[1] as f64);
        if sw == 0 || sh == 0 || !(dw > 0.0 && dh > 0.0 && dw.is_finite() && dh.is_finite()) {
            continue;
        }
        // Texels per map pixel (exactly 1 for tiles drawn at their image's size).
        let (ku, kv) = (sw as f64 / dw, sh as f64 / dh);
        let t = Tile {
            gid: 1,
            flip_h: q.flags & FLIP_H != 0,
            flip_v: q.flags & FLIP_V != 0,
            flip_d: q.flags & FLIP_D != 0,
        };
        let mut put = |px: u32, py: u32, u: u32, v: u32| {
            let (u, v) = flipped(t, u.min(sw - 1), v.min(sh - 1), sw, sh);
            let (tx, ty) = (q.src[0] as u32 + u, q.src[1] as u32 + v);
            if tx >= a.set.image_width || ty >= a.set.image_height {
                return;
            }
            let si = ((ty * a.set.image_width + tx) * 4) as usize;
            let di = ((py * width + px) * 4) as usize;
            blend(
                &mut data[di..di + 4],
                &a.rgba[si..si + 4],
                q.opacity,
                q.tint,
            );
        };
        // Screen rectangle of the unrotated quad; pixels whose centres fall in
        // [x0, x1) × [y0, y1).
        let x0 = (q.pos[0] as f64 - view.x as f64) * z;
        let y0 = (q.pos[1] as f64 - view.y as f64) * z;
        let first = |v0: f64| (v0 - 0.5).ceil().max(0.0);
        if q.rotation == 0.0 {
            let (px0, py0) = (first(x0), first(y0));
            let px1 = ((x0 + dw * z - 0.5).ceil()).min(width as f64);
            let py1 = ((y0 + dh * z - 0.5).ceil()).min(height as f64);
            if px0 >= px1 || py0 >= py1 {
                continue;
            }
            for py in py0 as u32..py1 as u32 {
                let v = ((py as f64 + 0.5 - y0) / z * kv) as u32;
                for px in px0 as u32..px1 as u32 {
                    let u = ((px as f64 + 0.5 - x0) / z * ku) as u32;
                    put(px, py, u, v);
                }
            }
            continue;
        }
        // Rotated: visit the screen box of the corners, map each pixel centre back into
        // the quad's frame.
        let r = q.world_rect();
        let bx0 = first((r.min.x as f64 - view.x as f64) * z);
        let by0 = first((r.min.y as f64 - view.y as f64) * z);
        let bx1 = (((r.max.x as f64 - view.x as f64) * z - 0.5).ceil() + 1.0).min(width as f64);
        let by1 = (((r.max.y as f64 - view.y as f64) * z - 0.5).ceil() + 1.0).min(height as f64);
        let (s, c) = (q.rotation as f64).sin_cos();
        for py in by0 as u32..by1.max(by0) as u32 {
            for px in bx0 as u32..bx1.max(bx0) as u32 {
                let dx = (px as f64 + 0.5 - x0) / z;
                let dy = (py as f64 + 0.5 - y0) / z;
                let (lx, ly) = (dx * c + dy * s, -dx * s + dy * c);
                if (0.0..dw).contains(&lx) && (0.0..dh).contains(&ly) {
                    put(px, py, (lx * ku) as u32, (ly * kv) as u32);
                }
            }
        }
    }
    Ok(pm)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use crate::tiles::TilePos;

    /// A 4×2 atlas of 8×8 tiles, each texel a distinct colour (alpha varies).
    fn atlas() -> (Tileset, Vec<u8>) {
        let set = Tileset::new("t", 1, (8, 8), 0, 0, (32, 16)).unwrap();
        let mut px = Vec::new();
        for y in 0..16u32 {
            for x in 0..32u32 {
                px.extend_from_slice(&[
                    (x * 7) as u8,
                    (y * 13) as u8,
                    (x * y) as u8,
                    if (x + y) % 5 == 0 { 0 } else { 255 },
                ]);
            }
        }
        (set, px)
    }

    /// Tile objects are stretched to their size and rotated about their bottom-left
    /// corner, as Tiled draws them; checked against the texel each pixel must show.
    #[test]
    fn tile_objects_are_stretched_and_rotated_about_their_anchor() {
        use crate::tiles::{Layer, MapObject, ObjectLayer};
        let (set, px) = atlas();
        let atlases = [Atlas {
            set: &set,
            rgba: &px,
        }];
        let texel = |u: u32, v: u32| -> [u8; 4] {
            let mut want = [0u8; 4];
            let si = ((v * 32 + u) * 4) as usize;
            blend(&mut want, &px[si..si + 4], 1.0, crate::tiles::NO_TINT);
            want
        };
        let view = View2 {
            x: 0.0,
            y: 0.0,
            zoom: 1.0,
        };
        for rotation in [0.0f32, 90.0] {
            let mut map = TileMap::new(8, 8, 4).unwrap();
            // Tiled's object: bottom-left at (40, 40), 16 × 8, tile 1 (texels 0..8).
            let mut o = MapObject::sprite("o", Tile::new(1), (40.0, 32.0), (16.0, 8.0));
            o.rotation = rotation;
            map.layers
                .push(Layer::Objects(ObjectLayer::new("objects", vec![o])));
            let got = render_view(&map, &atlases, 64, 64, view, 0).unwrap();
            for wy in 0..64u32 {
                for wx in 0..64u32 {
                    // Where this pixel's centre lies in the object's 16 × 8 frame.
                    let (cx, cy) = (wx as f32 + 0.5, wy as f32 + 0.5);
                    let (lx, ly) = if rotation == 0.0 {
                        (cx - 40.0, cy - 32.0)
                    } else {
                        // Rotated 90° clockwise about (40, 40): the frame's x runs down
                        // from y = 40 and its y runs left from x = 48.
                        (cy - 40.0, 48.0 - cx)
                    };
                    let want = if (0.0..16.0).contains(&lx) && (0.0..8.0).contains(&ly) {
                        texel((lx / 2.0) as u32, ly as u32)
                    } else {
                        [0; 4]
                    };
                    let i = ((wy * 64 + wx) * 4) as usize;
                    assert_eq!(
                        &got.data()[i..i + 4],
                        &want,
                        "rotation {rotation} at ({wx}, {wy})"
                    );
                }
            }
        }
    }

    /// A tinted layer multiplies each texel by the tint.
    #[test]
    fn tint_multiplies_texels() {
        let (set, px) = atlas();
        let atlases = [Atlas {
            set: &set,
            rgba: &px,
        }];
        let mut map = TileMap::new(8, 8, 4).unwrap();
        let a = map.add_tile_layer("a");
        let l = map.tile_layer_mut(a).unwrap();
        l.set(TilePos { x: 0, y: 0 }, Tile::new(1));
        l.tint = [255, 0, 128, 255];
        let view = View2 {
            x: 0.0,
            y: 0.0,
            zoom: 1.0,
        };
        let got = render_view(&map, &atlases, 8, 8, view, 0).unwrap();
        let p = |x: u32, y: u32| {
            let i = ((y * 8 + x) * 4) as usize;
            [
                got.data()[i],
                got.data()[i + 1],
                got.data()[i + 2],
                got.data()[i + 3],
            ]
        };
        // Texel (3, 1): colour (21, 13, 3), opaque.
        assert_eq!(p(3, 1), [21, 0, 2, 255]);
    }

    #[test]
    fn integer_zoom_is_pixel_exact_against_a_per_pixel_reference() {
        let (set, px) = atlas();
        let mut map = TileMap::new(8, 8, 4).unwrap();
        let a = map.add_tile_layer("a");
        let b = map.add_tile_layer("b");
        let mut rng = SplitMix64::new(9);
        for _ in 0..300 {
            let p = TilePos {
                x: rng.range_u32(0, 20) as i32 - 5,
                y: rng.range_u32(0, 14) as i32 - 3,
            };
            let t = Tile {
                gid: rng.range_u32(1, 8),
                flip_h: rng.next_f64() < 0.3,
                flip_v: rng.next_f64() < 0.3,
                flip_d: rng.next_f64() < 0.3,
            };
            let layer = if rng.next_f64() < 0.5 { a } else { b };
            map.tile_layer_mut(layer).unwrap().set(p, t);
        }
        let atlases = [Atlas {
            set: &set,
            rgba: &px,
        }];
        for (vx, vy, zoom) in [(0.0, 0.0, 1u32), (-13.0, -7.0, 2), (5.0, 3.0, 3)] {
            let view = View2 {
                x: vx,
                y: vy,
                zoom: zoom as f32,
            };
            let (w, h) = (70u32, 45u32);
            let got = render_view(&map, &atlases, w, h, view, 0).unwrap();
            // Reference: per output pixel, find the map pixel, then each layer's texel.
            for py in 0..h {
                for qx in 0..w {
                    let mut want = [0u8; 4];
                    let wx = vx as i64 + (qx / zoom) as i64;
                    let wy = vy as i64 + (py / zoom) as i64;
                    for li in [a, b] {
                        let l = map.tile_layer(li).unwrap();
                        let tp = TilePos {
                            x: wx.div_euclid(8) as i32,
                            y: wy.div_euclid(8) as i32,
                        };
                        let t = l.get(tp);
                        if t.is_empty() {
                            continue;
                        }
                        let (u, v) =
                            flipped(t, wx.rem_euclid(8) as u32, wy.rem_euclid(8) as u32, 8, 8);
                        let (sx, sy, _, _) = set.pixel_rect(t.gid - 1).unwrap();
                        let si = (((sy + v) * 32 + sx + u) * 4) as usize;
                        blend(&mut want, &px[si..si + 4], 1.0, crate::tiles::NO_TINT);
                    }
                    let i = ((py * w + qx) * 4) as usize;
                    assert_eq!(
                        &got.data()[i..i + 4],
                        &want,
                        "view {view:?} pixel ({qx}, {py})"
                    );
                }
            }
        }
        assert!(render_view(
            &map,
            &atlases,
            0,
            10,
            View2 {
                x: 0.0,
                y: 0.0,
                zoom: 1.0
            },
            0
        )
        .is_err());
        assert!(render_view(
            &map,
            &atlases,
            10,
            10,
            View2 {
                x: 0.0,
                y: 0.0,
                zoom: 0.0
            },
            0
        )
        .is_err());
        let short = [Atlas {
            set: &set,
            rgba: &px[..10],
        }];
        assert!(render_view(
            &map,
            &short,
            10,
            10,
            View2 {
                x: 0.0,
                y: 0.0,
                zoom: 1.0
            },
            0
        )
        .is_err());
    }
}
