//! Region, ray and k-nearest queries.

use super::cells::Range;
use super::{SpatialHash, COORD_LIMIT, NONE};
use crate::math::{Aabb2, Ray2};
use crate::spatial::broadphase::{nearest_start, set_nearest, sort_hits};
use crate::spatial::dda::walk_cells;
use crate::spatial::{BroadphaseError, Handle, RayHit2};
use glam::Vec2;

impl SpatialHash {
    /// [`Broadphase::query`](crate::spatial::Broadphase::query).
    pub(super) fn query_region(
        &self,
        region: Aabb2,
        out: &mut Vec<Handle>,
    ) -> Result<(), BroadphaseError> {
        region.check()?;
        out.clear();
        let q = self.range(&region);
        let mut ids = Vec::new();
        self.cells_in(q, |h| {
            let key = self.blocks[h as usize].key;
            self.for_entries(h, |id, b| {
                if !b.overlaps(&region) {
                    return;
                }
                // Report from the first cell of (object range ∩ query range) only.
                let r = self.range_of(id);
                if key == (r.x0.max(q.x0), r.y0.max(q.y0)) {
                    ids.push(id);
                }
            });
        });
        for &a in &self.oversize {
            if self.live_box(a).overlaps(&region) {
                ids.push(a);
            }
        }
        ids.sort_unstable();
        out.extend(ids.iter().map(|&i| self.handle(i)));
        Ok(())
    }

    /// [`Broadphase::raycast`](crate::spatial::Broadphase::raycast).
    pub(super) fn raycast_cells(
        &self,
        ray: &Ray2,
        out: &mut Vec<RayHit2>,
    ) -> Result<(), BroadphaseError> {
        ray.check()?;
        out.clear();
        let mut hits: Vec<(u32, f32)> = Vec::new();
        for &a in &self.oversize {
            if let Some(t) = self.live_box(a).ray_entry(ray) {
                hits.push((a, t));
            }
        }
        // Clip the ray to the bounds of everything (so infinite rays end).
        if let Some((t0, t1)) = self.bounds().and_then(|b| b.ray_interval(ray)) {
            let s = self.params.cell_size;
            let p0 = ray.origin + ray.dir * t0;
            let p1 = ray.origin + ray.dir * t1;
            let (cx, cy) = (self.cell(p0.x), self.cell(p0.y));
            let (ex, ey) = (self.cell(p1.x), self.cell(p1.y));
            let steps =
                (ex as i64 - cx as i64).unsigned_abs() + (ey as i64 - cy as i64).unsigned_abs();
            let visit = |h: u32, hits: &mut Vec<(u32, f32)>| {
                self.for_entries(h, |id, b| {
                    if let Some(t) = b.ray_entry(ray) {
                        hits.push((id, t));
                    }
                });
            };
            if steps > (self.objs.len() + self.cells.len()) as u64 {
                // A walk longer than testing everything: test everything.
                for (i, o) in self.objs.iter() {
                    if o.oversize == NONE {
                        if let Some(t) = self.boxes[i as usize].ray_entry(ray) {
                            hits.push((i, t));
                        }
                    }
                }
            } else {
                let look = |x: i32, y: i32| {
                    if let Some(h) = self.cells.get((x, y)) {
                        visit(h, &mut hits);
                    }
                };
                walk_cells(ray, s, (cx, cy), (ex, ey), t1, look);
            }
        }
        hits.sort_unstable_by_key(|h| h.0);
        hits.dedup_by_key(|h| h.0);
        out.extend(hits.iter().map(|&(i, t)| RayHit2 {
            handle: self.handle(i),
            t,
        }));
        sort_hits(out);
        Ok(())
    }

    /// [`Broadphase::nearest`](crate::spatial::Broadphase::nearest).
    pub(super) fn nearest_k(
        &self,
        p: Vec2,
        k: usize,
        out: &mut Vec<(Handle, f32)>,
    ) -> Result<(), BroadphaseError> {
        if !nearest_start(p, k, self.objs.len(), out)? {
            return Ok(());
        }
        let mut cand: Vec<(u32, f32)> = self
            .oversize
            .iter()
            .map(|&a| (a, self.live_box(a).distance(p)))
            .collect();
        let s = self.params.cell_size;
        let (px, py) = (self.cell(p.x), self.cell(p.y));
        let br = self.cells.extent().unwrap_or(Range {
            x0: px,
            y0: py,
            x1: px,
            y1: py,
        });
        // Rings of cells around p's cell; ring r's cells are at least (r − 1)·s away.
        let max_r = [
            (px as i64 - br.x0 as i64).abs(),
            (br.x1 as i64 - px as i64).abs(),
            (py as i64 - br.y0 as i64).abs(),
            (br.y1 as i64 - py as i64).abs(),
        ]
        .into_iter()
        .max()
        .unwrap_or(0);
        let mut visited: u64 = 0;
        let mut r: i64 = 0;
        loop {
            // Enough candidates and the next ring cannot be nearer: done.
            // An object spanning several cells is found once per cell: count it once.
            cand.sort_unstable_by_key(|c| c.0);
            cand.dedup_by_key(|c| c.0);
            if cand.len() >= k {
                let mut d: Vec<f32> = cand.iter().map(|c| c.1).collect();
                d.sort_unstable_by(f32::total_cmp);
                if d[k - 1] < (r - 1).max(0) as f32 * s {
                    break;
                }
            }
            if r > max_r {
                break;
            }
            let ring = if r == 0 { 1 } else { 8 * r as u64 };
            visited += ring;
            if visited > (self.objs.len() + self.cells.len()) as u64 * 2 {
                // Rings cost more than a scan: scan everything instead.
                cand.clear();
                for (i, _) in self.objs.iter() {
                    cand.push((i, self.boxes[i as usize].distance(p)));
                }
                break;
            }
            let mut look = |x: i64, y: i64| {
                if x.abs() > COORD_LIMIT as i64 || y.abs() > COORD_LIMIT as i64 {
                    return;
                }
                if let Some(h) = self.cells.get((x as i32, y as i32)) {
                    self.for_entries(h, |id, b| cand.push((id, b.distance(p))));
                }
            };
            let (cx, cy) = (px as i64, py as i64);
            if r == 0 {
                look(cx, cy);
            } else {
                for x in cx - r..=cx + r {
                    look(x, cy - r);
                    look(x, cy + r);
                }
                for y in cy - r + 1..=cy + r - 1 {
                    look(cx - r, y);
                    look(cx + r, y);
                }
            }
            r += 1;
        }
        cand.sort_unstable_by_key(|c| c.0);
        cand.dedup_by_key(|c| c.0);
        set_nearest(out, cand.iter().map(|&(i, d)| (self.handle(i), d)), k);
        Ok(())
    }
}
