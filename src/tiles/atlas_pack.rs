//! Shelf packing of images into one atlas: how an image-collection tileset (one image
//! per tile) becomes a single texture that both renderers draw from like any atlas.

/// Atlases are at most this wide (every GPU's texture limit is at least 8192).
pub(crate) const MAX_ATLAS_SIDE: u32 = 8192;

/// Packed pages: each page's used size, and each image's `(page, x, y)` in input order.
pub(crate) type Pages = (Vec<(u32, u32)>, Vec<(u32, u32, u32)>);

/// A packed atlas: its size, and each image's top-left in input order.
pub(crate) type Packing = ((u32, u32), Vec<(u32, u32)>);

/// Places `sizes` (width, height) on shelves, tallest first, `pad` pixels apart (and
/// from the atlas's edges), in rows at most `max_width` wide. Returns the atlas size and
/// each image's top-left, in input order. Deterministic; errors when an image is wider
/// than `max_width` or the atlas would be taller than [`MAX_ATLAS_SIDE`].
pub(crate) fn pack_shelves(
    sizes: &[(u32, u32)],
    max_width: u32,
    pad: u32,
) -> Result<Packing, String> {
    let order = tallest_first(sizes);
    // A width near the square root of the area keeps the atlas roughly square.
    let area: u64 = sizes
        .iter()
        .map(|&(w, h)| (w + pad) as u64 * (h + pad) as u64)
        .sum();
    let widest = sizes.iter().map(|s| s.0).max().unwrap_or(0) + 2 * pad;
    if widest > max_width {
        return Err(format!(
            "an image {} pixels wide does not fit an atlas {max_width} wide",
            widest - 2 * pad
        ));
    }
    let width = ((area as f64).sqrt().ceil() as u32).clamp(widest.max(1), max_width);
    let (pages, pos) = shelves(sizes, &order, width, pad, u32::MAX);
    let (used_w, height) = pages[0];
    if height > MAX_ATLAS_SIDE {
        return Err(format!(
            "the images need an atlas {width}×{height}, over {MAX_ATLAS_SIDE} pixels"
        ));
    }
    Ok((
        (used_w, height),
        pos.into_iter().map(|p| (p.1, p.2)).collect(),
    ))
}

/// Shelf-packs `sizes` in `order` into rows `width` wide, starting a new page when a
/// shelf would pass `page_height`. Returns each page's used size and each image's
/// `(page, x, y)`, in input order.
fn shelves(sizes: &[(u32, u32)], order: &[usize], width: u32, pad: u32, page_height: u32) -> Pages {
    let mut pos = vec![(0, 0, 0); sizes.len()];
    let mut pages = Vec::new();
    let (mut x, mut y, mut shelf, mut used_w) = (pad, pad, 0u32, 0u32);
    for &i in order {
        let (w, h) = sizes[i];
        if x + w + pad > width && x > pad {
            y += shelf + pad;
            x = pad;
            shelf = 0;
        }
        // (Tallest first, so only a new shelf can pass the page's bottom; `y` is then
        // the last shelf's bottom plus the padding: the page's height.)
        if y as u64 + h as u64 + pad as u64 > page_height as u64 && y > pad {
            pages.push((used_w.max(1), y));
            (x, y, shelf, used_w) = (pad, pad, 0, 0);
        }
        pos[i] = (pages.len() as u32, x, y);
        x += w + pad;
        used_w = used_w.max(x);
        shelf = shelf.max(h);
    }
    pages.push((used_w.max(1), (y + shelf + pad).max(1)));
    (pages, pos)
}

/// Places `sizes` on shelves, tallest first, `pad` pixels apart, on as many pages of at
/// most `side × side` as they need. Returns each page's used size and each image's
/// `(page, x, y)`, in input order; errors when an image does not fit one page.
pub(crate) fn pack_pages(sizes: &[(u32, u32)], side: u32, pad: u32) -> Result<Pages, String> {
    if let Some(&(w, h)) = sizes.iter().find(|&&(w, h)| {
        w as u64 + 2 * pad as u64 > side as u64 || h as u64 + 2 * pad as u64 > side as u64
    }) {
        return Err(format!(
            "an image {w}×{h} does not fit a page {side}×{side}"
        ));
    }
    Ok(shelves(sizes, &tallest_first(sizes), side, pad, side))
}

/// Indices of `sizes`, tallest first, then widest, then in input order.
fn tallest_first(sizes: &[(u32, u32)]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..sizes.len()).collect();
    order.sort_by_key(|&i| {
        (
            std::cmp::Reverse(sizes[i].1),
            std::cmp::Reverse(sizes[i].0),
            i,
        )
    });
    order
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn packed_images_never_overlap_and_stay_inside() {
        let mut rng = SplitMix64::new(5);
        for case in 0..200 {
            let n = rng.range_u32(0, 40) as usize;
            let sizes: Vec<(u32, u32)> = (0..n)
                .map(|_| (rng.range_u32(1, 120), rng.range_u32(1, 90)))
                .collect();
            let ((aw, ah), pos) = pack_shelves(&sizes, 1024, 1).unwrap();
            assert_eq!(pos.len(), n);
            for i in 0..n {
                let (x, y) = pos[i];
                let (w, h) = sizes[i];
                assert!(x >= 1 && y >= 1 && x + w < aw && y + h < ah, "case {case}");
                for j in 0..i {
                    let (a, b) = (pos[j], sizes[j]);
                    // At least the padding apart on one axis.
                    let apart = x + w < a.0 || a.0 + b.0 < x || y + h < a.1 || a.1 + b.1 < y;
                    assert!(apart, "case {case}: {i} and {j} overlap");
                }
            }
            assert_eq!(pack_shelves(&sizes, 1024, 1).unwrap().1, pos);
        }
        assert!(pack_shelves(&[(2000, 4)], 1024, 1).is_err());
        // Pages: the same rules, each image inside its page, none overlapping.
        for case in 0..100 {
            let n = rng.range_u32(0, 300) as usize;
            let sizes: Vec<(u32, u32)> = (0..n)
                .map(|_| (rng.range_u32(1, 100), rng.range_u32(1, 100)))
                .collect();
            let (pages, pos) = pack_pages(&sizes, 256, 1).unwrap();
            for i in 0..n {
                let (p, x, y) = pos[i];
                let (w, h) = sizes[i];
                let (pw, ph) = pages[p as usize];
                assert!(
                    x >= 1 && y >= 1 && x + w < pw && y + h < ph && pw <= 256 && ph <= 256,
                    "case {case}"
                );
                for j in 0..i {
                    let (q, a0, a1) = pos[j];
                    let b = sizes[j];
                    let apart = p != q || x + w < a0 || a0 + b.0 < x || y + h < a1 || a1 + b.1 < y;
                    assert!(apart, "case {case}: {i} and {j} overlap");
                }
            }
        }
        assert!(pack_pages(&[(300, 4)], 256, 1).is_err());
        assert!(pack_shelves(&vec![(1000, 1000); 100], 1024, 1).is_err());
    }
}
