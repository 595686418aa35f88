//! A static k-d tree over 3D points: balanced (median splits on the widest axis of each
//! node's points), stored flat (the points reordered so every node is a contiguous
//! range; split planes in an implicit heap array, children of node `i` at `2i + 1` and
//! `2i + 2`), with leaf buckets. Exact k-nearest, radius and box queries.
//!
//! Conventions: points are `Vec3` in the caller's units (metres for props); ids are the
//! points' indices in the slice given to [`KdTree::build`]. Distances are squared.
//! Answers are deterministic: neighbours sorted by `(distance², id)` (a tie at the k-th
//! place goes to the smaller id), box hits by id. Boxes and radii are closed.

use glam::Vec3;

/// Why a tree could not be built or queried.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KdError {
    /// A point (by id) or a query with a NaN or infinite coordinate or radius.
    #[error("not finite: {0}")]
    NotFinite(String),
    /// More points than 32-bit ids can name.
    #[error("{0} points: at most 2³² − 1")]
    TooMany(usize),
    /// A bad parameter.
    #[error("bad parameter: {0}")]
    Params(String),
}

/// Build parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KdParams {
    /// Most points in a leaf (≥ 1, default 32): nodes with more are split. Leaves are
    /// scanned 32 at a time from coordinate arrays, so 16–32 are the fast sizes here.
    pub bucket: usize,
}

impl Default for KdParams {
    fn default() -> Self {
        Self { bucket: 32 }
    }
}

/// One answer of [`KdTree::nearest`] and [`KdTree::within`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbour {
    /// The point's id (its index in the built slice).
    pub id: u32,
    /// Squared distance to the query.
    pub dist_sq: f32,
}

/// What a tree holds (for the panel and `bench props`).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct KdStats {
    /// Points.
    pub points: u32,
    /// Nodes, leaves included.
    pub nodes: u32,
    /// Longest root-to-leaf path, edges.
    pub depth: u32,
    /// Heap bytes of the tree.
    pub bytes: u64,
}

/// A split plane: the axis (0, 1, 2; 3 marks a leaf) and its coordinate. Points of the
/// lower child have coordinates ≤ `at`, the upper child's ≥ `at`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Split {
    at: f32,
    axis: u8,
}

const LEAF: u8 = 3;

/// A static, balanced k-d tree over 3D points.
#[derive(Clone, Debug)]
pub struct KdTree {
    /// The points' coordinates (x, y, z arrays: the leaf scans vectorise), reordered
    /// so each node covers a contiguous range.
    xyz: [Vec<f32>; 3],
    /// `ids[i]`: the original index of point `i`.
    ids: Vec<u32>,
    /// Split planes by heap index.
    splits: Vec<Split>,
    /// Most points in a leaf.
    bucket: usize,
}

impl KdTree {
    /// Build over `points` (any number, duplicates allowed); errors on a NaN or
    /// infinite coordinate (naming the point) or a zero bucket.
    pub fn build(points: &[Vec3], params: KdParams) -> Result<Self, KdError> {
        if params.bucket == 0 {
            return Err(KdError::Params("bucket must be at least 1".into()));
        }
        if points.len() >= u32::MAX as usize {
            return Err(KdError::TooMany(points.len()));
        }
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(KdError::NotFinite(format!("point {i}: {}", points[i])));
        }
        let mut ids: Vec<u32> = (0..points.len() as u32).collect();
        let mut splits = Vec::new();
        build_node(points, &mut ids, 0, params.bucket, &mut splits);
        let xyz = [0, 1, 2].map(|a| ids.iter().map(|&i| points[i as usize][a]).collect());
        Ok(Self {
            xyz,
            ids,
            splits,
            bucket: params.bucket,
        })
    }

    /// Points in the tree.
    pub fn len(&self) -> usize {
        self.xyz[0].len()
    }

    /// Whether the tree holds no point.
    pub fn is_empty(&self) -> bool {
        self.xyz[0].is_empty()
    }

    /// Sizes and memory.
    pub fn stats(&self) -> KdStats {
        let mut depth = 0;
        let mut nodes = 0;
        self.walk(0, 0, self.xyz[0].len(), 0, &mut |_, _, _, d| {
            nodes += 1;
            depth = depth.max(d);
        });
        KdStats {
            points: self.xyz[0].len() as u32,
            nodes,
            depth,
            bytes: (self.xyz[0].capacity() * 12
                + self.ids.capacity() * 4
                + self.splits.capacity() * std::mem::size_of::<Split>()) as u64,
        }
    }

    /// The `k` points nearest `q` into `out` (cleared first), sorted by
    /// `(distance², id)`; fewer when the tree holds fewer. Errors on a query that is
    /// not finite.
    pub fn nearest(&self, q: Vec3, k: usize, out: &mut Vec<Neighbour>) -> Result<(), KdError> {
        out.clear();
        if !q.is_finite() {
            return Err(KdError::NotFinite(format!("query {q}")));
        }
        if k == 0 || self.is_empty() {
            return Ok(());
        }
        let mut best = Best {
            k: k.min(self.len()),
            list: out,
        };
        self.knn(0, 0, self.xyz[0].len(), q, Vec3::ZERO, &mut best);
        Ok(())
    }

    /// Every point within distance `r` of `q` (closed: distance ≤ `r`) into `out`
    /// (cleared first), sorted by `(distance², id)`. Errors on a query or radius that
    /// is not finite, or a negative radius.
    pub fn within(&self, q: Vec3, r: f32, out: &mut Vec<Neighbour>) -> Result<(), KdError> {
        out.clear();
        if !q.is_finite() || !r.is_finite() || r < 0.0 {
            return Err(KdError::NotFinite(format!("query {q}, radius {r}")));
        }
        let r2 = r * r;
        self.radius(0, 0, self.xyz[0].len(), q, r2, out);
        out.sort_by(|a, b| a.dist_sq.total_cmp(&b.dist_sq).then(a.id.cmp(&b.id)));
        Ok(())
    }

    /// The ids of every point inside the closed box `[min, max]` into `out` (cleared
    /// first), ascending. An empty box (`min > max` on an axis) holds nothing; errors
    /// on a corner that is not finite.
    pub fn in_box(&self, min: Vec3, max: Vec3, out: &mut Vec<u32>) -> Result<(), KdError> {
        out.clear();
        if !min.is_finite() || !max.is_finite() {
            return Err(KdError::NotFinite(format!("box {min} – {max}")));
        }
        self.boxed(0, 0, self.xyz[0].len(), min, max, out);
        out.sort_unstable();
        Ok(())
    }

    /// Check the tree: every id once, every node's points on the right side of its
    /// split, every leaf at most a bucket.
    pub fn validate(&self) -> Result<(), String> {
        let mut seen = vec![false; self.ids.len()];
        for &id in &self.ids {
            let s = seen
                .get_mut(id as usize)
                .ok_or(format!("id {id} out of range"))?;
            if *s {
                return Err(format!("id {id} twice"));
            }
            *s = true;
        }
        if self.xyz[0].len() != self.ids.len() {
            return Err("points and ids differ in length".into());
        }
        let mut err = None;
        self.walk(0, 0, self.xyz[0].len(), 0, &mut |node, lo, hi, _| {
            let leaf = self.splits.get(node).is_none_or(|s| s.axis == LEAF);
            if leaf {
                if hi - lo > self.bucket && err.is_none() {
                    err = Some(format!("leaf {node} holds {} points", hi - lo));
                }
                return;
            }
            let s = self.splits[node];
            let mid = (lo + hi) / 2;
            let a = s.axis as usize;
            let low_ok = self.xyz[a][lo..mid].iter().all(|&v| v <= s.at);
            let high_ok = self.xyz[a][mid..hi].iter().all(|&v| v >= s.at);
            if !(low_ok && high_ok) && err.is_none() {
                err = Some(format!(
                    "node {node}: points on the wrong side of its split"
                ));
            }
        });
        if let Some(e) = err {
            return Err(e);
        }
        Ok(())
    }

    /// Visit every node: `(heap index, range start, range end, depth)`.
    fn walk(
        &self,
        node: usize,
        lo: usize,
        hi: usize,
        depth: u32,
        f: &mut dyn FnMut(usize, usize, usize, u32),
    ) {
        f(node, lo, hi, depth);
        if self.is_leaf(node) {
            return;
        }
        let mid = (lo + hi) / 2;
        self.walk(2 * node + 1, lo, mid, depth + 1, f);
        self.walk(2 * node + 2, mid, hi, depth + 1, f);
    }

    #[inline]
    fn point(&self, i: usize) -> Vec3 {
        Vec3::new(self.xyz[0][i], self.xyz[1][i], self.xyz[2][i])
    }

    fn is_leaf(&self, node: usize) -> bool {
        self.splits.get(node).is_none_or(|s| s.axis == LEAF)
    }

    /// k-nearest below `node` (points `lo..hi`); `off` is the query's distance to the
    /// node's cell along each axis (0 inside its slab), whose squared length bounds the
    /// squared distance to every point of the cell from below (computed as
    /// `distance_squared` computes it, so the bound holds in f32 too: Arya and Mount's
    /// incremental distance).
    fn knn(&self, node: usize, lo: usize, hi: usize, q: Vec3, off: Vec3, best: &mut Best<'_>) {
        if self.is_leaf(node) {
            // Distances of a block of points at once (the same arithmetic as
            // `distance_squared`), then the few that can enter the list.
            const BLOCK: usize = 32;
            let mut d = [0f32; BLOCK];
            for base in (lo..hi).step_by(BLOCK) {
                let n = BLOCK.min(hi - base);
                let (xs, ys, zs) = (
                    &self.xyz[0][base..base + n],
                    &self.xyz[1][base..base + n],
                    &self.xyz[2][base..base + n],
                );
                for j in 0..n {
                    let (dx, dy, dz) = (xs[j] - q.x, ys[j] - q.y, zs[j] - q.z);
                    d[j] = dx * dx + dy * dy + dz * dz;
                }
                for (j, &dj) in d.iter().enumerate().take(n) {
                    if best.full() && dj > best.worst() {
                        continue;
                    }
                    best.offer(Neighbour {
                        id: self.ids[base + j],
                        dist_sq: dj,
                    });
                }
            }
            return;
        }
        let s = self.splits[node];
        let mid = (lo + hi) / 2;
        let a = s.axis as usize;
        let d = q[a] - s.at;
        let (near, far) = if d <= 0.0 {
            ((2 * node + 1, lo, mid), (2 * node + 2, mid, hi))
        } else {
            ((2 * node + 2, mid, hi), (2 * node + 1, lo, mid))
        };
        self.knn(near.0, near.1, near.2, q, off, best);
        let mut far_off = off;
        far_off[a] = d.abs();
        // A tie at the bound can still win on its id: prune only when strictly farther.
        if !best.full() || far_off.length_squared() <= best.worst() {
            self.knn(far.0, far.1, far.2, q, far_off, best);
        }
    }

    fn radius(
        &self,
        node: usize,
        lo: usize,
        hi: usize,
        q: Vec3,
        r2: f32,
        out: &mut Vec<Neighbour>,
    ) {
        if self.is_leaf(node) {
            for i in lo..hi {
                let d = self.point(i).distance_squared(q);
                if d <= r2 {
                    out.push(Neighbour {
                        id: self.ids[i],
                        dist_sq: d,
                    });
                }
            }
            return;
        }
        let s = self.splits[node];
        let mid = (lo + hi) / 2;
        let d = q[s.axis as usize] - s.at;
        if d <= 0.0 || d * d <= r2 {
            self.radius(2 * node + 1, lo, mid, q, r2, out);
        }
        if d >= 0.0 || d * d <= r2 {
            self.radius(2 * node + 2, mid, hi, q, r2, out);
        }
    }

    fn boxed(&self, node: usize, lo: usize, hi: usize, min: Vec3, max: Vec3, out: &mut Vec<u32>) {
        if self.is_leaf(node) {
            for i in lo..hi {
                let p = self.point(i);
                if p.cmpge(min).all() && p.cmple(max).all() {
                    out.push(self.ids[i]);
                }
            }
            return;
        }
        let s = self.splits[node];
        let mid = (lo + hi) / 2;
        let a = s.axis as usize;
        if min[a] <= s.at {
            self.boxed(2 * node + 1, lo, mid, min, max, out);
        }
        if max[a] >= s.at {
            self.boxed(2 * node + 2, mid, hi, min, max, out);
        }
    }
}

/// Split `ids` (a node's points) at its median on the widest axis, recursively, and
/// record the planes by heap index `node`.
fn build_node(
    points: &[Vec3],
    ids: &mut [u32],
    node: usize,
    bucket: usize,
    splits: &mut Vec<Split>,
) {
    if splits.len() <= node {
        splits.resize(
            node + 1,
            Split {
                at: 0.0,
                axis: LEAF,
            },
        );
    }
    if ids.len() <= bucket {
        return;
    }
    let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
    for &i in ids.iter() {
        lo = lo.min(points[i as usize]);
        hi = hi.max(points[i as usize]);
    }
    let ext = hi - lo;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let mid = ids.len() / 2;
    // The median by (coordinate, id): deterministic whatever the input order.
    let key = |i: &u32| (points[*i as usize][axis], *i);
    ids.select_nth_unstable_by(mid, |a, b| {
        let (ka, kb) = (key(a), key(b));
        ka.0.total_cmp(&kb.0).then(ka.1.cmp(&kb.1))
    });
    let at = points[ids[mid] as usize][axis];
    splits[node] = Split {
        at,
        axis: axis as u8,
    };
    let (l, r) = ids.split_at_mut(mid);
    build_node(points, l, 2 * node + 1, bucket, splits);
    build_node(points, r, 2 * node + 2, bucket, splits);
}

/// The k best neighbours so far, sorted by `(distance², id)` in the caller's list.
struct Best<'a> {
    k: usize,
    list: &'a mut Vec<Neighbour>,
}

impl Best<'_> {
    #[inline]
    fn full(&self) -> bool {
        self.list.len() >= self.k
    }

    /// The k-th best squared distance (only meaningful when full).
    #[inline]
    fn worst(&self) -> f32 {
        self.list.last().map_or(f32::INFINITY, |n| n.dist_sq)
    }

    #[inline]
    fn offer(&mut self, n: Neighbour) {
        let before = |a: &Neighbour| (a.dist_sq, a.id) < (n.dist_sq, n.id);
        if self.full() {
            match self.list.last() {
                Some(w) if !before(w) && (w.dist_sq, w.id) != (n.dist_sq, n.id) => {
                    self.list.pop();
                }
                _ => return,
            }
        }
        // Insertion from the back: k is small.
        let mut i = self.list.len();
        while i > 0 && !before(&self.list[i - 1]) {
            i -= 1;
        }
        self.list.insert(i, n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// Random points, some duplicated and some on a coarse lattice (ties everywhere).
    fn cloud(rng: &mut SplitMix64, n: usize) -> Vec<Vec3> {
        let mut p: Vec<Vec3> = (0..n)
            .map(|_| match rng.range_u32(0, 3) {
                0 => Vec3::new(
                    rng.range_u32(0, 6) as f32,
                    rng.range_u32(0, 6) as f32,
                    rng.range_u32(0, 6) as f32,
                ),
                _ => Vec3::new(
                    rng.range_f32(-50.0, 50.0),
                    rng.range_f32(-5.0, 5.0),
                    rng.range_f32(-50.0, 50.0),
                ),
            })
            .collect();
        for i in 0..n / 10 {
            let j = rng.range_u32(0, n as u32 - 1) as usize;
            p[i] = p[j];
        }
        p
    }

    fn brute_knn(p: &[Vec3], q: Vec3, k: usize) -> Vec<Neighbour> {
        let mut all: Vec<Neighbour> = p
            .iter()
            .enumerate()
            .map(|(i, x)| Neighbour {
                id: i as u32,
                dist_sq: x.distance_squared(q),
            })
            .collect();
        all.sort_by(|a, b| a.dist_sq.total_cmp(&b.dist_sq).then(a.id.cmp(&b.id)));
        all.truncate(k);
        all
    }

    /// Every point within `r` of `q`, by `(distance², id)`.
    fn brute_within(p: &[Vec3], q: Vec3, r: f32) -> Vec<Neighbour> {
        brute_knn(p, q, p.len())
            .into_iter()
            .filter(|x| x.dist_sq <= r * r)
            .collect()
    }

    /// The ids of the points in the closed box `[a, b]`, ascending.
    fn brute_box(p: &[Vec3], a: Vec3, b: Vec3) -> Vec<u32> {
        (0..p.len() as u32)
            .filter(|&i| p[i as usize].cmpge(a).all() && p[i as usize].cmple(b).all())
            .collect()
    }

    #[test]
    fn queries_equal_brute_force_with_ties() {
        let mut rng = SplitMix64::new(17);
        let mut out = Vec::new();
        let mut ids = Vec::new();
        for case in 0..60 {
            let n = rng.range_u32(0, 400) as usize;
            let p = cloud(&mut rng, n);
            let bucket = rng.range_u32(1, 12) as usize;
            let t = KdTree::build(&p, KdParams { bucket }).unwrap();
            t.validate().unwrap();
            assert_eq!(t.len(), n);
            for _ in 0..20 {
                let q = if rng.next_f64() < 0.5 && n > 0 {
                    p[rng.range_u32(0, n as u32 - 1) as usize]
                } else {
                    Vec3::new(
                        rng.range_u32(0, 6) as f32,
                        rng.range_f32(-6.0, 6.0),
                        rng.range_f32(-60.0, 60.0),
                    )
                };
                for k in [0, 1, 2, 8, 33, n + 5] {
                    t.nearest(q, k, &mut out).unwrap();
                    assert_eq!(out, brute_knn(&p, q, k), "case {case}: k {k} at {q}");
                }
                // Whole radii from lattice queries land exactly on points and planes.
                let r = if rng.next_f64() < 0.4 {
                    rng.range_u32(0, 4) as f32
                } else {
                    rng.range_f32(0.0, 20.0)
                };
                t.within(q, r, &mut out).unwrap();
                assert_eq!(out, brute_within(&p, q, r), "case {case}: radius {r}");
                let a = Vec3::new(rng.range_f32(-60.0, 60.0), -6.0, rng.range_f32(-60.0, 60.0));
                let b = a + Vec3::new(rng.range_f32(0.0, 40.0), 12.0, rng.range_f32(0.0, 40.0));
                // Corners on the lattice too (closed boxes).
                let (a, b) = if rng.next_f64() < 0.3 {
                    (a.round(), b.round())
                } else {
                    (a, b)
                };
                t.in_box(a, b, &mut ids).unwrap();
                assert_eq!(ids, brute_box(&p, a, b), "case {case}: box");
            }
        }
    }

    /// Points, queries, radii and box corners all on a lattice: split planes, radii
    /// and box faces fall exactly on points, where closed tests and ties matter.
    #[test]
    fn lattice_queries_are_exact_on_every_boundary() {
        let mut rng = SplitMix64::new(5);
        let lattice = |rng: &mut SplitMix64| {
            Vec3::new(
                rng.range_u32(0, 5) as f32,
                rng.range_u32(0, 5) as f32,
                rng.range_u32(0, 5) as f32,
            )
        };
        let (mut out, mut ids) = (Vec::new(), Vec::new());
        for case in 0..40 {
            let n = rng.range_u32(1, 300) as usize;
            let p: Vec<Vec3> = (0..n).map(|_| lattice(&mut rng)).collect();
            let t = KdTree::build(
                &p,
                KdParams {
                    bucket: rng.range_u32(1, 4) as usize,
                },
            )
            .unwrap();
            t.validate().unwrap();
            for _ in 0..30 {
                let q = lattice(&mut rng);
                let k = rng.range_u32(1, 40) as usize;
                t.nearest(q, k, &mut out).unwrap();
                assert_eq!(out, brute_knn(&p, q, k), "case {case}");
                let r = rng.range_u32(0, 3) as f32;
                t.within(q, r, &mut out).unwrap();
                assert_eq!(out, brute_within(&p, q, r), "case {case}: radius {r}");
                let a = lattice(&mut rng);
                let b = a + lattice(&mut rng) * 0.5;
                t.in_box(a, b.round(), &mut ids).unwrap();
                assert_eq!(ids, brute_box(&p, a, b.round()), "case {case}: box");
            }
        }
    }

    #[test]
    fn bad_input_is_an_error_and_empty_trees_answer_nothing() {
        let p = [Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0)];
        assert!(matches!(
            KdTree::build(&p, KdParams::default()),
            Err(KdError::NotFinite(m)) if m.contains("point 1")
        ));
        assert!(KdTree::build(&p[..1], KdParams { bucket: 0 }).is_err());
        let t = KdTree::build(&[], KdParams::default()).unwrap();
        t.validate().unwrap();
        let mut out = vec![Neighbour {
            id: 9,
            dist_sq: 0.0,
        }];
        t.nearest(Vec3::ZERO, 3, &mut out).unwrap();
        assert!(out.is_empty());
        assert!(t.nearest(Vec3::splat(f32::INFINITY), 1, &mut out).is_err());
        assert!(t.within(Vec3::ZERO, -1.0, &mut out).is_err());
        assert!(t.within(Vec3::ZERO, f32::NAN, &mut out).is_err());
        let mut ids = Vec::new();
        assert!(t
            .in_box(Vec3::ZERO, Vec3::splat(f32::NAN), &mut ids)
            .is_err());
        // All points equal: still a valid tree, every query exact.
        let same = vec![Vec3::ONE; 100];
        let t = KdTree::build(&same, KdParams { bucket: 4 }).unwrap();
        t.validate().unwrap();
        t.nearest(Vec3::ZERO, 5, &mut out).unwrap();
        assert_eq!(
            out.iter().map(|n| n.id).collect::<Vec<_>>(),
            [0, 1, 2, 3, 4]
        );
        let s = t.stats();
        assert_eq!(s.points, 100);
        assert!(s.nodes >= 31 && s.depth >= 4 && s.bytes > 0, "{s:?}");
    }
}
