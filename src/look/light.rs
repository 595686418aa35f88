//! Sun shadows and ambient occlusion of the heightfield, one height page at a time.
//!
//! For every sample of a page this computes two bytes: how much of the sun it sees
//! (0 in shadow, 255 lit) and its ambient occlusion (255 open, lower in hollows). The
//! renderer keeps them in a second page atlas beside the heights, in the same slots,
//! and reads them per vertex like the heights, so they morph between levels with the
//! geometry.
//!
//! **Shadows** come from a sweep (a horizon map for one sun direction): walking away
//! from the sun one column (or row) at a time, the *shadow height* `S(p) = max(H(p),
//! S(p + u) − |u|·tan(elevation))` (with `u` one step towards the sun, `S(p + u)`
//! interpolated between the two samples of the previous column) is the top of the
//! shadow volume; a sample is in shadow by `S(p + u) − |u|·tan(el) − H(p)` metres, and
//! the lit fraction falls from 1 to 0 over a penumbra of about two samples' drop. It
//! costs O(1) a sample. A page is swept in a window that reaches `margin` samples
//! towards the sun (its level's share of [`LightPlan::reach_m`] metres, the same
//! distance on every level, so shadows do not change at LOD borders) and reads the
//! neighbouring pages the reader has; a page it lacks is filled from the first
//! coarser level the reader has.
//!
//! **Ambient occlusion** is obscurance from the mean height around the sample (a box
//! of [`LightParams::ao_radius_m`] metres, by a summed-area table): a sample below its
//! surroundings is occluded by how far below, relative to the radius.

use super::Sun;
use crate::heightfield::SampleRect;
use crate::stream::{SourceInfo, TileKey};
use std::collections::HashMap;
use std::sync::Arc;

/// Most samples a page window reaches towards the sun, on any level: it bounds the
/// work per page ((tile + 512)·tile samples at most) and, on level 0, the reach.
pub const MAX_MARGIN: u32 = 512;

/// What to compute and how far.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LightParams {
    /// Sun shadows (default on); off: every sample lit.
    pub shadows: bool,
    /// Ambient occlusion (default on); off: every sample open.
    pub ao: bool,
    /// Longest shadow, metres (default 4000). The reach used is the smallest of
    /// this, the terrain's relief over tan(elevation) (nothing casts farther) and
    /// [`MAX_MARGIN`] level-0 samples.
    pub max_reach_m: f32,
    /// Radius of the occlusion box, metres (default 24; at least one sample of a
    /// level).
    pub ao_radius_m: f32,
    /// Occlusion strength (default 1): a sample `d` metres below the mean of its box
    /// loses `strength · d / radius` of its ambient light, at most 0.75.
    pub ao_strength: f32,
}

impl Default for LightParams {
    fn default() -> Self {
        Self {
            shadows: true,
            ao: true,
            max_reach_m: 4000.0,
            ao_radius_m: 24.0,
            ao_strength: 1.0,
        }
    }
}

/// The per-page light of one terrain under one sun: margins per level, the sweep's
/// constants.
#[derive(Clone, Debug)]
pub struct LightPlan {
    info: SourceInfo,
    sun: Sun,
    params: LightParams,
    /// Horizontal unit vector towards the sun (x, z); zero when the sun is overhead.
    toward: [f32; 2],
    tan_el: f32,
    /// Shadow reach, metres.
    reach_m: f32,
}

/// The 2 bytes per sample a page's light holds: sun visibility, ambient occlusion.
pub type LightTexel = [u8; 2];

impl LightPlan {
    /// A plan for `info`'s levels under `sun`; `relief` is the terrain's lowest and
    /// highest height (m), which bound how far a shadow can fall.
    pub fn new(info: &SourceInfo, relief: (f32, f32), sun: Sun, params: LightParams) -> Self {
        let d = sun.direction();
        let h = (d.x * d.x + d.z * d.z).sqrt();
        let toward = if h > 1e-6 {
            [d.x / h, d.z / h]
        } else {
            [0.0, 0.0]
        };
        let tan_el = sun.elevation_deg.max(0.5).to_radians().tan();
        // The relief rounded up to a power of two metres, so that edits rarely change
        // the reach (and with it every page's light).
        let span = (relief.1 - relief.0).max(1.0);
        let span = if span.is_finite() {
            span.log2().ceil().exp2()
        } else {
            1.0
        };
        let reach_m = (span / tan_el)
            .min(params.max_reach_m.max(0.0))
            .min(MAX_MARGIN as f32 * info.spacing);
        Self {
            info: info.clone(),
            sun,
            params,
            toward,
            tan_el,
            reach_m,
        }
    }

    /// The sun this plan is for.
    pub fn sun(&self) -> Sun {
        self.sun
    }

    /// The parameters.
    pub fn params(&self) -> LightParams {
        self.params
    }

    /// How far shadows reach, metres (the same on every level).
    pub fn reach_m(&self) -> f32 {
        self.reach_m
    }

    /// Samples of `level` the window reaches towards the sun.
    pub fn margin(&self, level: u32) -> u32 {
        if !self.params.shadows || self.toward == [0.0, 0.0] {
            return 0;
        }
        let s = self.info.spacing * (1u32 << level.min(31)) as f32;
        ((self.reach_m / s).ceil() as u32).min(MAX_MARGIN)
    }

    /// Occlusion box radius on `level`, samples (0 with occlusion off).
    pub fn ao_radius(&self, level: u32) -> u32 {
        if !self.params.ao {
            return 0;
        }
        let s = self.info.spacing * (1u32 << level.min(31)) as f32;
        ((self.params.ao_radius_m / s).round() as u32).clamp(1, 32)
    }

    /// The samples of `key`'s level its light reads: `[x0, x1) × [z0, z1)`, clipped
    /// to the level.
    pub fn window(&self, key: TileKey) -> [u32; 4] {
        let Some(l) = self.info.levels.get(key.level as usize) else {
            return [0; 4];
        };
        let (tw, th) = (self.info.tile_width, self.info.tile_height);
        let m = self.margin(key.level) as f32;
        let r = self.ao_radius(key.level);
        let [sx, sz] = self.toward;
        // Rays drift along the minor axis by up to m·|minor/major| samples, plus a
        // few samples for the interpolation's spread.
        let major = sx.abs().max(sz.abs()).max(1e-6);
        let (mx, mz) = (
            (m * sx.abs() / major).ceil() as u32 + (m > 0.0) as u32 * 2,
            (m * sz.abs() / major).ceil() as u32 + (m > 0.0) as u32 * 2,
        );
        let (x0, z0) = (key.tx * tw, key.tz * th);
        let (x1, z1) = ((x0 + tw).min(l.width), (z0 + th).min(l.depth));
        let lo_x = x0.saturating_sub(r.max(if sx < 0.0 { mx } else { 0 }));
        let hi_x = (x1 + r.max(if sx > 0.0 { mx } else { 0 })).min(l.width);
        let lo_z = z0.saturating_sub(r.max(if sz < 0.0 { mz } else { 0 }));
        let hi_z = (z1 + r.max(if sz > 0.0 { mz } else { 0 })).min(l.depth);
        [lo_x, lo_z, hi_x, hi_z]
    }

    /// The pages whose light reads level-0 samples `rect` (what a brush changed):
    /// every level's pages whose [`window`](Self::window) holds one of them.
    pub fn pages_reading(&self, rect: SampleRect) -> Vec<TileKey> {
        let mut out = Vec::new();
        for level in 0..self.info.levels.len() as u32 {
            let step = 1u32 << level;
            let (ax, az) = (rect.x0.div_ceil(step), rect.z0.div_ceil(step));
            let (bx, bz) = (rect.x1 / step, rect.z1 / step);
            if ax > bx || az > bz {
                continue;
            }
            for key in self.info.level_keys(level) {
                let [x0, z0, x1, z1] = self.window(key);
                if ax < x1 && bx >= x0 && az < z1 && bz >= z0 {
                    out.push(key);
                }
            }
        }
        out
    }

    /// The light of page `key` into `out` (`tile_width × tile_height` texels, row by
    /// row; samples past the level's edge get the edge's light). `read` gives a
    /// page's samples when it has them (a page cache's resident pages; every page for
    /// a terrain in memory). Returns `None` when `read` lacks `key` itself, else the
    /// pages of the window `read` lacked (filled from coarser levels): empty when the
    /// light is exact, otherwise compute it again once they are there.
    pub fn compute(
        &self,
        key: TileKey,
        read: &mut dyn FnMut(TileKey) -> Option<Arc<[f32]>>,
        out: &mut Vec<LightTexel>,
    ) -> Option<Vec<TileKey>> {
        let l = *self.info.levels.get(key.level as usize)?;
        let (tw, th) = (self.info.tile_width, self.info.tile_height);
        let own = read(key)?;
        let [wx0, wz0, wx1, wz1] = self.window(key);
        let (w, h) = ((wx1 - wx0) as usize, (wz1 - wz0) as usize);
        let (heights, missing) = self.gather(key, own, [wx0, wz0, wx1, wz1], read);
        let spacing = self.info.spacing * (1u32 << key.level) as f32;
        let vis = if self.params.shadows && self.margin(key.level) > 0 {
            Some(sweep(&heights, w, h, self.toward, self.tan_el, spacing))
        } else {
            None
        };
        // Occlusion needs only the page and `r` samples around it, not the sun-ward
        // window: its own sub-window `[ax0, ax1) × [az0, az1)`.
        let r = self.ao_radius(key.level);
        let (x0, z0) = (key.tx * tw, key.tz * th);
        let (ax0, az0) = (x0.saturating_sub(r).max(wx0), z0.saturating_sub(r).max(wz0));
        let (ax1, az1) = (
            (x0 + tw + r).min(l.width).min(wx1),
            (z0 + th + r).min(l.depth).min(wz1),
        );
        let aw = (ax1 - ax0) as usize;
        let ao = (r > 0).then(|| {
            let mut sub = Vec::with_capacity(aw * (az1 - az0) as usize);
            for z in az0..az1 {
                let row = (z - wz0) as usize * w;
                sub.extend_from_slice(
                    &heights[row + (ax0 - wx0) as usize..row + (ax1 - wx0) as usize],
                );
            }
            occlusion(
                &sub,
                aw,
                (az1 - az0) as usize,
                r as usize,
                spacing,
                self.params.ao_strength,
            )
        });
        out.clear();
        out.resize((tw * th) as usize, [255, 255]);
        for j in 0..th {
            let z = (z0 + j).min(l.depth - 1);
            for i in 0..tw {
                let x = (x0 + i).min(l.width - 1);
                let wi = (z - wz0) as usize * w + (x - wx0) as usize;
                let ai = (z - az0) as usize * aw + (x - ax0) as usize;
                out[(j * tw + i) as usize] = [
                    vis.as_ref().map_or(255, |v| v[wi]),
                    ao.as_ref().map_or(255, |a| a[ai]),
                ];
            }
        }
        Some(missing)
    }

    /// Heights of the window `[x0, x1) × [z0, z1)` of `key`'s level: from the pages
    /// `read` has, the missing ones from the first coarser level it has (nearest
    /// sample), or else the nearest sample of `key`'s own page.
    fn gather(
        &self,
        key: TileKey,
        own: Arc<[f32]>,
        [x0, z0, x1, z1]: [u32; 4],
        read: &mut dyn FnMut(TileKey) -> Option<Arc<[f32]>>,
    ) -> (Vec<f32>, Vec<TileKey>) {
        let (tw, th) = (self.info.tile_width, self.info.tile_height);
        let (w, h) = ((x1 - x0) as usize, (z1 - z0) as usize);
        let mut out = vec![0.0f32; w * h];
        let mut pages: HashMap<TileKey, Option<Arc<[f32]>>> = HashMap::new();
        let mut missing = Vec::new();
        pages.insert(key, Some(own.clone()));
        let levels = self.info.levels.len() as u32;
        for tz in z0 / th..=(z1 - 1) / th {
            for tx in x0 / tw..=(x1 - 1) / tw {
                let k = TileKey {
                    level: key.level,
                    tx,
                    tz,
                };
                let page = pages.entry(k).or_insert_with(|| read(k)).clone();
                if page.is_none() {
                    missing.push(k);
                }
                let (ax, bx) = ((tx * tw).max(x0), ((tx + 1) * tw).min(x1));
                let (az, bz) = ((tz * th).max(z0), ((tz + 1) * th).min(z1));
                for z in az..bz {
                    for x in ax..bx {
                        let v = match &page {
                            Some(p) => p[((z - tz * th) * tw + (x - tx * tw)) as usize],
                            None => {
                                let mut v = None;
                                for c in key.level + 1..levels {
                                    let d = c - key.level;
                                    let (cx, cz) = (x >> d, z >> d);
                                    let ck = TileKey {
                                        level: c,
                                        tx: cx / tw,
                                        tz: cz / th,
                                    };
                                    let p = pages.entry(ck).or_insert_with(|| read(ck));
                                    if let Some(p) = p {
                                        v = Some(p[((cz % th) * tw + (cx % tw)) as usize]);
                                        break;
                                    }
                                }
                                v.unwrap_or_else(|| {
                                    let ox = x.clamp(key.tx * tw, key.tx * tw + tw - 1);
                                    let oz = z.clamp(key.tz * th, key.tz * th + th - 1);
                                    own[((oz - key.tz * th) * tw + (ox - key.tx * tw)) as usize]
                                })
                            }
                        };
                        out[(z - z0) as usize * w + (x - x0) as usize] =
                            if v.is_finite() { v } else { 0.0 };
                    }
                }
            }
        }
        (out, missing)
    }
}

/// Sun visibility (0–255) of every sample of a `w × h` window of heights spaced
/// `spacing` metres, the sun towards `toward` (horizontal unit vector) at `tan_el`.
pub(crate) fn sweep(
    heights: &[f32],
    w: usize,
    h: usize,
    toward: [f32; 2],
    tan_el: f32,
    spacing: f32,
) -> Vec<u8> {
    let mut vis = vec![255u8; w * h];
    if w == 0 || h == 0 {
        return vis;
    }
    // Work in (major, minor) coordinates: `major` steps one sample towards the sun.
    let x_major = toward[0].abs() >= toward[1].abs();
    let (a, b) = if x_major {
        (toward[0], toward[1])
    } else {
        (toward[1], toward[0])
    };
    let (nm, nn) = if x_major { (w, h) } else { (h, w) };
    let dir = if a > 0.0 { 1isize } else { -1 };
    let slope = b / a.abs();
    let step = (1.0 + slope * slope).sqrt() * spacing;
    let drop = step * tan_el;
    // Penumbra: the drop over about two steps, at least a few centimetres.
    let pen = (2.0 * drop).max(0.05);
    let at = |m: usize, n: usize| if x_major { n * w + m } else { m * w + n };
    let mut prev = vec![0.0f32; nn];
    let mut cur = vec![0.0f32; nn];
    // The column nearest the sun sees it (nothing beyond it is known).
    let first = if dir > 0 { nm - 1 } else { 0 };
    for (n, p) in prev.iter_mut().enumerate() {
        *p = heights[at(first, n)];
    }
    for s in 1..nm {
        let m = if dir > 0 { nm - 1 - s } else { s };
        for n in 0..nn {
            let hgt = heights[at(m, n)];
            let f = n as f32 + slope;
            let shadow = if f < 0.0 || f > (nn - 1) as f32 {
                f32::NEG_INFINITY
            } else {
                let i = (f.floor() as usize).min(nn - 1);
                let t = f - i as f32;
                let j = (i + 1).min(nn - 1);
                prev[i] + (prev[j] - prev[i]) * t - drop
            };
            let depth = shadow - hgt;
            if depth > 0.0 {
                let t = (depth / pen).min(1.0);
                let lit = 1.0 - t * t * (3.0 - 2.0 * t);
                vis[at(m, n)] = (lit * 255.0).round() as u8;
            }
            cur[n] = hgt.max(shadow);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    vis
}

/// Ambient light (0–255) of every sample of a `w × h` window: obscurance from the
/// mean height of the `(2r+1)²` box around it (clipped to the window).
pub(crate) fn occlusion(
    heights: &[f32],
    w: usize,
    h: usize,
    r: usize,
    spacing: f32,
    strength: f32,
) -> Vec<u8> {
    // Summed-area table in f64 of heights relative to the first sample.
    let base = heights.first().copied().unwrap_or(0.0) as f64;
    let mut sat = vec![0.0f64; (w + 1) * (h + 1)];
    for z in 0..h {
        let mut row = 0.0;
        for x in 0..w {
            row += heights[z * w + x] as f64 - base;
            sat[(z + 1) * (w + 1) + x + 1] = sat[z * (w + 1) + x + 1] + row;
        }
    }
    let radius_m = r as f64 * spacing as f64;
    let mut out = vec![255u8; w * h];
    for z in 0..h {
        let (z0, z1) = (z.saturating_sub(r), (z + r + 1).min(h));
        for x in 0..w {
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let sum = sat[z1 * (w + 1) + x1] - sat[z0 * (w + 1) + x1] - sat[z1 * (w + 1) + x0]
                + sat[z0 * (w + 1) + x0];
            let mean = sum / ((x1 - x0) * (z1 - z0)) as f64 + base;
            let below = (mean - heights[z * w + x] as f64).max(0.0);
            let occ = (strength as f64 * below / radius_m).min(0.75);
            out[z * w + x] = ((1.0 - occ) * 255.0).round() as u8;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64 as Rng;

    fn noise(w: usize, h: usize, seed: u64, amp: f32) -> Vec<f32> {
        let mut rng = Rng::new(seed);
        let mut v: Vec<f32> = (0..w * h).map(|_| rng.range_f32(0.0, amp)).collect();
        // A few smoothing passes so shadows have structure.
        for _ in 0..2 {
            let c = v.clone();
            for z in 1..h - 1 {
                for x in 1..w - 1 {
                    v[z * w + x] = (c[z * w + x] * 4.0
                        + c[z * w + x - 1]
                        + c[z * w + x + 1]
                        + c[(z - 1) * w + x]
                        + c[(z + 1) * w + x])
                        / 8.0;
                }
            }
        }
        v
    }

    /// With the sun along an axis the sweep needs no interpolation, so it must equal a
    /// brute-force march: shadowed exactly where some sample towards the sun rises
    /// above the sun's ray.
    #[test]
    fn axis_aligned_sweep_equals_a_brute_force_march() {
        let (w, h, sp) = (97usize, 61usize, 2.0f32);
        for (seed, toward) in [
            (1, [1.0, 0.0]),
            (2, [-1.0, 0.0]),
            (3, [0.0, 1.0]),
            (4, [0.0, -1.0]),
        ] {
            let hs = noise(w, h, seed, 40.0);
            let tan_el = 0.35f32;
            let vis = sweep(&hs, w, h, toward, tan_el, sp);
            let (dx, dz) = (toward[0] as isize, toward[1] as isize);
            let mut shadowed = 0;
            for z in 0..h as isize {
                for x in 0..w as isize {
                    let h0 = hs[z as usize * w + x as usize];
                    // Highest excess of a sample towards the sun over the ray.
                    let mut excess = f32::NEG_INFINITY;
                    let (mut i, mut j, mut k) = (x + dx, z + dz, 1.0f32);
                    while (0..w as isize).contains(&i) && (0..h as isize).contains(&j) {
                        let e = hs[j as usize * w + i as usize] - (h0 + k * sp * tan_el);
                        excess = excess.max(e);
                        i += dx;
                        j += dz;
                        k += 1.0;
                    }
                    let v = vis[z as usize * w + x as usize];
                    // The sweep's shadow depth is this excess (exact along an axis).
                    if excess <= 0.0 {
                        assert_eq!(v, 255, "({x},{z}) toward {toward:?} is lit");
                    } else {
                        shadowed += 1;
                        // The penumbra's formula on the exact depth.
                        let t = (excess / (2.0 * sp * tan_el)).min(1.0);
                        let lit = ((1.0 - t * t * (3.0 - 2.0 * t)) * 255.0).round() as u8;
                        assert!(
                            v.abs_diff(lit) <= 1,
                            "({x},{z}) toward {toward:?}: {v}, expected {lit}"
                        );
                    }
                }
            }
            assert!(
                shadowed > 100,
                "the test terrain casts shadows ({shadowed})"
            );
        }
    }

    /// A diagonal sun: the sweep interpolates between samples, so it agrees with a
    /// fine ray march on almost every sample (it may differ at shadow edges only).
    #[test]
    fn diagonal_sweep_agrees_with_a_fine_ray_march() {
        let (w, h, sp) = (80usize, 80usize, 1.0f32);
        let hs = noise(w, h, 9, 30.0);
        let toward = [0.8f32, -0.6];
        let tan_el = 0.4;
        let vis = sweep(&hs, w, h, toward, tan_el, sp);
        let bilinear = |x: f32, z: f32| {
            let (i, j) = (x.floor() as usize, z.floor() as usize);
            let (i1, j1) = ((i + 1).min(w - 1), (j + 1).min(h - 1));
            let (tx, tz) = (x - i as f32, z - j as f32);
            let a = hs[j * w + i] + (hs[j * w + i1] - hs[j * w + i]) * tx;
            let b = hs[j1 * w + i] + (hs[j1 * w + i1] - hs[j1 * w + i]) * tx;
            a + (b - a) * tz
        };
        let (mut agree, mut total) = (0, 0);
        for z in 0..h {
            for x in 0..w {
                let h0 = hs[z * w + x];
                let mut shadow = false;
                let mut t = 0.25f32;
                loop {
                    let (px, pz) = (x as f32 + toward[0] * t, z as f32 + toward[1] * t);
                    if px < 0.0 || pz < 0.0 || px > (w - 1) as f32 || pz > (h - 1) as f32 {
                        break;
                    }
                    if bilinear(px, pz) > h0 + t * sp * tan_el + 0.5 {
                        shadow = true;
                        break;
                    }
                    t += 0.25;
                }
                let v = vis[z * w + x];
                if v == 0 || v == 255 {
                    total += 1;
                    agree += ((v == 0) == shadow) as usize;
                }
            }
        }
        assert!(agree as f64 >= 0.97 * total as f64, "{agree} of {total}");
    }

    /// A pit is occluded, a peak and a plane are not.
    #[test]
    fn occlusion_darkens_hollows_only() {
        let (w, h) = (21usize, 21usize);
        let mut hs = vec![10.0f32; w * h];
        let flat = occlusion(&hs, w, h, 3, 1.0, 1.0);
        assert!(flat.iter().all(|&v| v == 255));
        hs[10 * w + 10] = 0.0;
        hs[5 * w + 5] = 30.0;
        let a = occlusion(&hs, w, h, 3, 1.0, 1.0);
        assert!(a[10 * w + 10] < 128, "{}", a[10 * w + 10]);
        assert_eq!(a[5 * w + 5], 255);
    }

    /// Pages of a terrain computed one by one with a reader that has every page give
    /// the same light as one window over the whole level, wherever a sample's
    /// shadow comes from within the reach.
    #[test]
    fn pages_see_their_neighbours_shadows() {
        use crate::heightfield::{GenerateParams, Heightfield};
        use crate::stream::{HeightSource, MemorySource};
        let hf = Heightfield::generate(&GenerateParams {
            spacing: 8.0,
            amplitude: 600.0,
            ..GenerateParams::new(300, 200, 5)
        })
        .unwrap();
        let src = MemorySource::new(Arc::new(hf.clone()), 64).unwrap();
        let info = src.info().clone();
        let sun = Sun::new(250.0, 12.0).unwrap();
        let plan = LightPlan::new(&info, hf.height_range(), sun, LightParams::default());
        assert!(plan.margin(0) >= 64, "{}", plan.margin(0));
        let mut read = |k: TileKey| {
            let mut v = vec![0.0; info.tile_samples()];
            src.read_tile(k, &mut v).ok()?;
            Some(Arc::<[f32]>::from(v))
        };
        let (w, h) = (hf.width() as usize, hf.depth() as usize);
        let toward = plan.toward;
        let whole = sweep(hf.heights(), w, h, toward, plan.tan_el, 8.0);
        let mut page = Vec::new();
        let (mut same, mut n, mut shadowed) = (0, 0, 0);
        for key in info.level_keys(0) {
            plan.compute(key, &mut read, &mut page).unwrap();
            for j in 0..64u32 {
                for i in 0..64u32 {
                    let (x, z) = (key.tx * 64 + i, key.tz * 64 + j);
                    if x >= hf.width() || z >= hf.depth() {
                        continue;
                    }
                    // Only samples far enough from the west edge that the whole
                    // level's sweep does not see farther than the page's window.
                    let v = whole[z as usize * w + x as usize];
                    n += 1;
                    same += (page[(j * 64 + i) as usize][0].abs_diff(v) <= 8) as usize;
                    shadowed += (v < 128) as usize;
                }
            }
        }
        assert!(shadowed > n / 20, "shadows to compare ({shadowed} of {n})");
        assert!(same as f64 >= 0.99 * n as f64, "{same} of {n}");
    }

    #[test]
    fn edits_relight_the_pages_downwind_of_the_sun() {
        let info = SourceInfo::new(1024, 1024, 256, 1.0, glam::DVec3::ZERO).unwrap();
        // Sun in the east: an edit casts shadows westwards.
        let plan = LightPlan::new(
            &info,
            (0.0, 100.0),
            Sun::new(90.0, 20.0).unwrap(),
            LightParams::default(),
        );
        let rect = SampleRect {
            x0: 600,
            z0: 600,
            x1: 610,
            z1: 610,
        };
        let keys = plan.pages_reading(rect);
        let l0: Vec<_> = keys.iter().filter(|k| k.level == 0).collect();
        // Its own page and the one to the west (within 275 m), not the east one.
        assert!(l0.iter().any(|k| (k.tx, k.tz) == (2, 2)));
        assert!(l0.iter().any(|k| (k.tx, k.tz) == (1, 2)));
        assert!(!l0.iter().any(|k| (k.tx, k.tz) == (3, 2)));
        assert!(keys.iter().any(|k| k.level == 2));
    }
}
