//! The push–pull fill of missing samples (NoData, cells outside a point cloud's hull),
//! defined so that it can be computed whole or tile by tile with the same result, bit
//! for bit (Gortler et al., "The Lumigraph", 1996; the pyramid form of Kraus' "Pyramid
//! Filters Based on Bilinear Interpolation", 2007).
//!
//! * **Pull.** Level `k + 1` has `⌈w/2⌉ × ⌈d/2⌉` samples; its sample `(i, j)` is the
//!   mean of the valid samples of level `k`'s block `{2i, 2i+1} × {2j, 2j+1}` (summed
//!   in that order, in f64), missing when none is. Levels go up to one sample.
//! * **Push.** From the top down, every missing sample of level `k` takes the bilinear
//!   blend of the filled level `k + 1` at its position (`x/2 − 1/4`, clamped to the
//!   level): weights ¼ and ¾, the blocks' centres. Valid samples keep their values.
//!
//! A filled sample is a convex combination of valid ones (so it lies within their
//! range, and a hole in a flat region gets that height), and holes fill smoothly from
//! their borders. Every value depends only on the level-0 samples, each computed by the
//! same operations wherever it is computed: [`fill_whole`] runs the recursion over the
//! whole raster; a [`TopPyramid`] keeps the filled levels from `k` up (built in one pass
//! over strips of `2ᵏ` rows) and [`TopPyramid::fill_rect`] computes levels below `k`
//! over a window around the rectangle only. A test holds the two equal for every `k`.

/// A window of one pyramid level: samples `[x0, x0 + w) × [z0, z0 + d)`, row-major,
/// NaN where missing.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Win {
    pub x0: u32,
    pub z0: u32,
    pub w: u32,
    pub d: u32,
    pub v: Vec<f32>,
}

impl Win {
    fn at(&self, x: u32, z: u32) -> f32 {
        debug_assert!(x >= self.x0 && x < self.x0 + self.w && z >= self.z0 && z < self.z0 + self.d);
        self.v[(z - self.z0) as usize * self.w as usize + (x - self.x0) as usize]
    }
}

/// Samples of each level, `dims[0] = (w, d)` up to one sample.
pub(crate) fn level_dims(w: u32, d: u32) -> Vec<(u32, u32)> {
    let mut dims = vec![(w, d)];
    while let Some(&(a, b)) = dims.last() {
        if a <= 1 && b <= 1 {
            break;
        }
        dims.push((a.div_ceil(2), b.div_ceil(2)));
    }
    dims
}

/// The next level's window over `fine`'s blocks. `fine` starts on even indices and
/// holds every sample of the blocks it touches (it ends on an even index or at the
/// level's end, `fine_dims`).
pub(crate) fn pull(fine: &Win, fine_dims: (u32, u32)) -> Win {
    debug_assert!(fine.x0.is_multiple_of(2) && fine.z0.is_multiple_of(2));
    debug_assert!((fine.x0 + fine.w).is_multiple_of(2) || fine.x0 + fine.w == fine_dims.0);
    debug_assert!((fine.z0 + fine.d).is_multiple_of(2) || fine.z0 + fine.d == fine_dims.1);
    let (x0, z0) = (fine.x0 / 2, fine.z0 / 2);
    let (x1, z1) = (
        (fine.x0 + fine.w).div_ceil(2),
        (fine.z0 + fine.d).div_ceil(2),
    );
    let (w, d) = (x1 - x0, z1 - z0);
    let mut v = Vec::with_capacity(w as usize * d as usize);
    let (fx1, fz1) = (fine.x0 + fine.w, fine.z0 + fine.d);
    for j in z0..z1 {
        for i in x0..x1 {
            let (mut sum, mut n) = (0f64, 0u32);
            for (dx, dz) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let (x, z) = (2 * i + dx, 2 * j + dz);
                if x < fx1 && z < fz1 {
                    let s = fine.at(x, z);
                    if !s.is_nan() {
                        sum += s as f64;
                        n += 1;
                    }
                }
            }
            v.push(if n == 0 {
                f32::NAN
            } else {
                (sum / n as f64) as f32
            });
        }
    }
    Win { x0, z0, w, d, v }
}

/// Where fine sample `i` reads the coarser level of `cn` samples: the two indices and
/// the weight of the second.
fn tap(i: u32, cn: u32) -> (u32, u32, f64) {
    let x = (i as f64 * 0.5 - 0.25).clamp(0.0, (cn - 1) as f64);
    let a = x.floor() as u32;
    let b = (a + 1).min(cn - 1);
    (a, b, x - a as f64)
}

/// The coarser indices that fine samples `a..=b` read (of `cn`).
fn cover(a: u32, b: u32, cn: u32) -> (u32, u32) {
    (tap(a, cn).0, tap(b, cn).1)
}

/// Fill the missing samples of `fine` inside `only` (`[x0, x1] × [z0, z1]`, inclusive,
/// within `fine`) from `coarse`, the filled next level of `cdims` samples, which holds
/// the samples `only` reads.
pub(crate) fn push(coarse: &Win, cdims: (u32, u32), fine: &mut Win, only: [u32; 4]) {
    let [x0, z0, x1, z1] = only;
    for z in z0..=z1 {
        let (za, zb, fz) = tap(z, cdims.1);
        for x in x0..=x1 {
            let at = (z - fine.z0) as usize * fine.w as usize + (x - fine.x0) as usize;
            if !fine.v[at].is_nan() {
                continue;
            }
            let (xa, xb, fx) = tap(x, cdims.0);
            let row =
                |zz: u32| coarse.at(xa, zz) as f64 * (1.0 - fx) + coarse.at(xb, zz) as f64 * fx;
            fine.v[at] = (row(za) * (1.0 - fz) + row(zb) * fz) as f32;
        }
    }
}

/// Fill every NaN of the row-major `w × d` raster `values` (see the module docs).
/// Returns `false` (and leaves `values`) when no sample is valid.
pub(crate) fn fill_whole(values: &mut [f32], w: u32, d: u32) -> bool {
    let dims = level_dims(w, d);
    let mut levels = vec![Win {
        x0: 0,
        z0: 0,
        w,
        d,
        v: values.to_vec(),
    }];
    for k in 1..dims.len() {
        let next = pull(&levels[k - 1], dims[k - 1]);
        levels.push(next);
    }
    if levels.last().is_none_or(|t| t.v[0].is_nan()) {
        return false;
    }
    for k in (0..dims.len() - 1).rev() {
        let (lo, hi) = levels.split_at_mut(k + 1);
        let (cw, cd) = dims[k];
        push(&hi[0], dims[k + 1], &mut lo[k], [0, 0, cw - 1, cd - 1]);
    }
    values.copy_from_slice(&levels[0].v);
    true
}

/// The filled pyramid levels from `k` up, over the whole raster: what a tile-by-tile
/// fill keeps in memory (see the module docs).
#[derive(Clone, Debug)]
pub(crate) struct TopPyramid {
    k: u32,
    dims: Vec<(u32, u32)>,
    /// Filled levels `k..`, whole.
    filled: Vec<Win>,
}

impl TopPyramid {
    /// The level kept: the finest whose samples are at most `max_samples`.
    pub(crate) fn level_for(w: u32, d: u32, max_samples: u64) -> u32 {
        level_dims(w, d)
            .iter()
            .position(|&(a, b)| a as u64 * b as u64 <= max_samples)
            .unwrap_or(level_dims(w, d).len() - 1) as u32
    }

    /// Build from the `w × d` raster, reading level-0 rows `z0..z1` (whole rows,
    /// row-major, NaN where missing) with `rows`, strips of `2ᵏ` rows at a time.
    /// `Ok(None)`: no sample is valid.
    pub(crate) fn build<E>(
        w: u32,
        d: u32,
        k: u32,
        mut rows: impl FnMut(u32, u32, &mut Vec<f32>) -> Result<(), E>,
    ) -> Result<Option<Self>, E> {
        let dims = level_dims(w, d);
        let k = k.min(dims.len() as u32 - 1);
        let (kw, kd) = dims[k as usize];
        let mut top = Vec::with_capacity(kw as usize * kd as usize);
        let mut buf = Vec::new();
        let strip = 1u32 << k;
        for j in 0..kd {
            let (z0, z1) = (j * strip, ((j + 1) * strip).min(d));
            rows(z0, z1, &mut buf)?;
            let mut win = Win {
                x0: 0,
                z0,
                w,
                d: z1 - z0,
                v: std::mem::take(&mut buf),
            };
            for &dl in &dims[..k as usize] {
                win = pull(&win, dl);
            }
            debug_assert_eq!((win.w, win.d, win.z0), (kw, 1, j));
            top.extend_from_slice(&win.v);
            buf = win.v;
        }
        let mut filled = vec![Win {
            x0: 0,
            z0: 0,
            w: kw,
            d: kd,
            v: top,
        }];
        for l in k as usize + 1..dims.len() {
            let next = pull(filled.last().expect("level k"), dims[l - 1]);
            filled.push(next);
        }
        if filled.last().is_none_or(|t| t.v[0].is_nan()) {
            return Ok(None);
        }
        for i in (0..filled.len() - 1).rev() {
            let l = k as usize + i;
            let (lo, hi) = filled.split_at_mut(i + 1);
            let (cw, cd) = dims[l];
            push(&hi[0], dims[l + 1], &mut lo[i], [0, 0, cw - 1, cd - 1]);
        }
        Ok(Some(Self { k, dims, filled }))
    }

    /// The level kept whole.
    #[cfg(test)]
    pub(crate) fn level(&self) -> u32 {
        self.k
    }

    /// Fill the NaNs of level-0 samples `[x0, x1] × [z0, z1]` (inclusive), held in
    /// `out` (row-major, `stride` samples a row), reading level-0 windows with
    /// `read(x0, z0, w, d)` (row-major `w × d`, NaN where missing) for the levels below
    /// the kept one.
    pub(crate) fn fill_rect<E>(
        &self,
        rect: [u32; 4],
        out: &mut [f32],
        stride: usize,
        mut read: impl FnMut(u32, u32, u32, u32) -> Result<Vec<f32>, E>,
    ) -> Result<(), E> {
        let k = self.k as usize;
        // The windows each level needs, level 0 up to k.
        let mut wins = vec![rect];
        for l in 0..k {
            let [a, c, b, e] = wins[l];
            let (cw, cd) = self.dims[l + 1];
            let (xa, xb) = cover(a, b, cw);
            let (za, zb) = cover(c, e, cd);
            wins.push([xa, za, xb, zb]);
        }
        let fine = if k == 0 {
            None
        } else {
            // Level 0 under the level-(k−1) window, aligned to 2^(k−1) blocks, pulled up.
            let s = 1u32 << (k - 1);
            let [a, c, b, e] = wins[k - 1];
            let (w0, d0) = self.dims[0];
            let (x0, z0) = (a * s, c * s);
            let (x1, z1) = (((b + 1) * s).min(w0), ((e + 1) * s).min(d0));
            let v = read(x0, z0, x1 - x0, z1 - z0)?;
            let mut levels = vec![Win {
                x0,
                z0,
                w: x1 - x0,
                d: z1 - z0,
                v,
            }];
            for l in 1..k {
                let next = pull(&levels[l - 1], self.dims[l - 1]);
                levels.push(next);
            }
            // Push down from the kept level, each level over its window only.
            for l in (0..k).rev() {
                let [a, c, b, e] = wins[l];
                if l + 1 == k {
                    push(&self.filled[0], self.dims[k], &mut levels[l], [a, c, b, e]);
                } else {
                    let (lo, hi) = levels.split_at_mut(l + 1);
                    push(&hi[0], self.dims[l + 1], &mut lo[l], [a, c, b, e]);
                }
            }
            Some(levels.swap_remove(0))
        };
        let [x0, z0, x1, z1] = rect;
        let src = fine.as_ref().unwrap_or(&self.filled[0]);
        for z in z0..=z1 {
            let row = &mut out[(z - z0) as usize * stride..];
            for x in x0..=x1 {
                let o = &mut row[(x - x0) as usize];
                if o.is_nan() {
                    *o = src.at(x, z);
                }
            }
        }
        Ok(())
    }

    /// An estimate of the filled height at level-0 sample `(x, z)` from the kept levels
    /// (the level `max(level, k)` block blend at that point): for a coarse level's
    /// missing samples, whose exact fill would need the level-0 samples under them.
    pub(crate) fn estimate(&self, level: u32, x: u32, z: u32) -> f32 {
        let m = (level.max(self.k) as usize).min(self.dims.len() - 1);
        let win = &self.filled[m - self.k as usize];
        let (cw, cd) = self.dims[m];
        let s = (1u64 << m) as f64;
        let at = |p: u32, n: u32| {
            let x = ((p as f64 + 0.5) / s - 0.5).clamp(0.0, (n - 1) as f64);
            let a = x.floor() as u32;
            (a, (a + 1).min(n - 1), x - a as f64)
        };
        let (xa, xb, fx) = at(x, cw);
        let (za, zb, fz) = at(z, cd);
        let row = |zz: u32| win.at(xa, zz) as f64 * (1.0 - fx) + win.at(xb, zz) as f64 * fx;
        (row(za) * (1.0 - fz) + row(zb) * fz) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// A raster with holes: blobs and scattered samples, or almost nothing valid.
    fn raster(rng: &mut SplitMix64, w: u32, d: u32, case: usize) -> Vec<f32> {
        let mut v: Vec<f32> = (0..w * d)
            .map(|i| ((i % w) as f32 * 0.37).sin() * 40.0 + (i / w) as f32 * 0.5)
            .collect();
        let p = [0.02, 0.3, 0.7, 0.97][case % 4];
        for s in v.iter_mut() {
            if rng.next_f64() < p {
                *s = f32::NAN;
            }
        }
        // A blob hole.
        let (cx, cz, r) = (
            rng.range_u32(0, w - 1) as i64,
            rng.range_u32(0, d - 1) as i64,
            rng.range_u32(0, 12) as i64,
        );
        for z in 0..d as i64 {
            for x in 0..w as i64 {
                if (x - cx).pow(2) + (z - cz).pow(2) <= r * r {
                    v[(z * w as i64 + x) as usize] = f32::NAN;
                }
            }
        }
        v
    }

    #[test]
    fn tile_by_tile_equals_whole_for_every_kept_level() {
        let mut rng = SplitMix64::new(17);
        for case in 0..40 {
            let w = rng.range_u32(1, 70);
            let d = rng.range_u32(1, 60);
            let src = raster(&mut rng, w, d, case);
            let mut whole = src.clone();
            let ok = fill_whole(&mut whole, w, d);
            let levels = level_dims(w, d).len() as u32;
            for k in 0..levels {
                let rows = |z0: u32, z1: u32, out: &mut Vec<f32>| -> Result<(), ()> {
                    out.clear();
                    out.extend_from_slice(&src[(z0 * w) as usize..(z1 * w) as usize]);
                    Ok(())
                };
                let top = TopPyramid::build(w, d, k, rows).unwrap();
                let Some(top) = top else {
                    assert!(!ok, "case {case} k {k}: the whole fill found valid data");
                    continue;
                };
                assert!(ok, "case {case} k {k}");
                // Random rectangles, and a tiling of 16² tiles.
                let mut rects = Vec::new();
                for _ in 0..6 {
                    let (x0, z0) = (rng.range_u32(0, w - 1), rng.range_u32(0, d - 1));
                    rects.push([x0, z0, rng.range_u32(x0, w - 1), rng.range_u32(z0, d - 1)]);
                }
                for tz in 0..d.div_ceil(16) {
                    for tx in 0..w.div_ceil(16) {
                        let (x0, z0) = (tx * 16, tz * 16);
                        rects.push([x0, z0, (x0 + 15).min(w - 1), (z0 + 15).min(d - 1)]);
                    }
                }
                for [x0, z0, x1, z1] in rects {
                    let rw = (x1 - x0 + 1) as usize;
                    let mut out: Vec<f32> = (z0..=z1)
                        .flat_map(|z| src[(z * w + x0) as usize..=(z * w + x1) as usize].to_vec())
                        .collect();
                    top.fill_rect([x0, z0, x1, z1], &mut out, rw, |a, c, ww, dd| {
                        Ok::<_, ()>(
                            (c..c + dd)
                                .flat_map(|z| {
                                    src[(z * w + a) as usize..(z * w + a + ww) as usize].to_vec()
                                })
                                .collect(),
                        )
                    })
                    .unwrap();
                    for z in z0..=z1 {
                        for x in x0..=x1 {
                            let got = out[(z - z0) as usize * rw + (x - x0) as usize];
                            let want = whole[(z * w + x) as usize];
                            assert_eq!(
                                got.to_bits(),
                                want.to_bits(),
                                "case {case} {w}x{d} k {k} sample ({x}, {z})"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn fills_are_convex_and_keep_valid_samples() {
        let mut rng = SplitMix64::new(5);
        for case in 0..40 {
            let (w, d) = (rng.range_u32(1, 50), rng.range_u32(1, 50));
            let src = raster(&mut rng, w, d, case);
            let mut v = src.clone();
            let valid: Vec<f32> = src.iter().copied().filter(|s| !s.is_nan()).collect();
            if !fill_whole(&mut v, w, d) {
                assert!(valid.is_empty());
                continue;
            }
            let lo = valid.iter().copied().fold(f32::INFINITY, f32::min);
            let hi = valid.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            for (a, b) in src.iter().zip(&v) {
                assert!(b.is_finite());
                if a.is_nan() {
                    assert!(
                        *b >= lo - 1e-3 && *b <= hi + 1e-3,
                        "case {case}: {b} outside {lo}..{hi}"
                    );
                } else {
                    assert_eq!(a.to_bits(), b.to_bits());
                }
            }
        }
        // A hole in a flat field takes the field's height exactly.
        let mut v = vec![7.25f32; 33 * 17];
        for s in &mut v[100..140] {
            *s = f32::NAN;
        }
        assert!(fill_whole(&mut v, 33, 17));
        assert!(v.iter().all(|&s| s == 7.25));
        let mut none = vec![f32::NAN; 12];
        assert!(!fill_whole(&mut none, 4, 3));
        assert!(none.iter().all(|s| s.is_nan()));
    }

    #[test]
    fn the_estimate_of_a_kept_level_is_within_the_valid_range() {
        let mut rng = SplitMix64::new(9);
        let (w, d) = (97, 65);
        let src = raster(&mut rng, w, d, 1);
        let rows = |z0: u32, z1: u32, out: &mut Vec<f32>| -> Result<(), ()> {
            out.clear();
            out.extend_from_slice(&src[(z0 * w) as usize..(z1 * w) as usize]);
            Ok(())
        };
        let top = TopPyramid::build(w, d, 2, rows).unwrap().unwrap();
        assert_eq!(top.level(), 2);
        let valid: Vec<f32> = src.iter().copied().filter(|s| !s.is_nan()).collect();
        let lo = valid.iter().copied().fold(f32::INFINITY, f32::min);
        let hi = valid.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        for level in 0..5 {
            for z in (0..d).step_by(3) {
                for x in (0..w).step_by(5) {
                    let e = top.estimate(level, x, z);
                    assert!(e >= lo - 1e-3 && e <= hi + 1e-3, "{e}");
                }
            }
        }
        assert_eq!(TopPyramid::level_for(97, 65, 97 * 65), 0);
        assert_eq!(TopPyramid::level_for(97, 65, 49 * 33), 1);
        assert_eq!(TopPyramid::level_for(97, 65, 0), 7);
    }
}
