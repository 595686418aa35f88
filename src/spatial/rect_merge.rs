//! Greedy merging of a grid's set cells into disjoint rectangles: long floors and walls
//! of solid tiles become single boxes (no snagging on tile seams, fewer broadphase
//! objects). Used by the 2D world's tile solids and the tile engine's collision export.

/// A rectangle of set cells `[x0, x1) × [y0, y1)` (cell coordinates).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct TileRect {
    /// First column.
    pub x0: u32,
    /// First row.
    pub y0: u32,
    /// Column after the last.
    pub x1: u32,
    /// Row after the last.
    pub y1: u32,
}

/// The set cells of a `width × height` grid as disjoint rectangles: each row's runs of
/// set cells, merged upwards with identical runs of the rows above (greedy); in a
/// deterministic order (by first row, then column).
pub fn merge_rects(width: u32, height: u32, is_set: impl Fn(u32, u32) -> bool) -> Vec<TileRect> {
    let mut done: Vec<TileRect> = Vec::new();
    // Open rectangles: runs of the previous row, (x0, x1) → first row.
    let mut open: Vec<(u32, u32, u32)> = Vec::new();
    for y in 0..=height {
        let mut runs = Vec::new();
        if y < height {
            let mut x = 0;
            while x < width {
                if is_set(x, y) {
                    let x0 = x;
                    while x < width && is_set(x, y) {
                        x += 1;
                    }
                    runs.push((x0, x));
                } else {
                    x += 1;
                }
            }
        }
        let mut next = Vec::with_capacity(runs.len());
        for &(x0, x1) in &runs {
            // Continue the open rectangle with the same span, or start one.
            match open.iter().position(|&(a, b, _)| a == x0 && b == x1) {
                Some(k) => next.push(open.swap_remove(k)),
                None => next.push((x0, x1, y)),
            }
        }
        for (x0, x1, y0) in open.drain(..) {
            done.push(TileRect { x0, y0, x1, y1: y });
        }
        open = next;
    }
    done.sort_unstable_by_key(|r| (r.y0, r.x0));
    done
}
