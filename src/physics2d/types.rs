//! Types shared by the 2D broadphases: boxes, handles, rays, hits, stats, errors.

use glam::Vec2;

/// A closed axis-aligned box in the 2D world (`min <= p <= max`), world units (metres
/// by convention; x right, y up). `repr(C)`: four `f32`s, `min.x, min.y, max.x, max.y`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct Aabb2 {
    /// Lower corner.
    pub min: Vec2,
    /// Upper corner.
    pub max: Vec2,
}

impl Aabb2 {
    /// The box `[min, max]` (not checked; see [`Aabb2::check`]).
    pub const fn new(min: Vec2, max: Vec2) -> Self {
        Self { min, max }
    }

    /// The box with centre `c` and half-extents `h`.
    pub fn from_center(c: Vec2, h: Vec2) -> Self {
        Self {
            min: c - h,
            max: c + h,
        }
    }

    /// `Ok` when both corners are finite and `min <= max` on both axes.
    pub fn check(&self) -> Result<(), BroadphaseError> {
        if !(self.min.is_finite() && self.max.is_finite()) {
            Err(BroadphaseError::NonFinite)
        } else if !(self.min.cmple(self.max).all()) {
            Err(BroadphaseError::Inverted)
        } else {
            Ok(())
        }
    }

    /// Whether the two closed boxes share a point (touching counts).
    #[inline(always)]
    pub fn overlaps(&self, o: &Aabb2) -> bool {
        self.min.x <= o.max.x
            && o.min.x <= self.max.x
            && self.min.y <= o.max.y
            && o.min.y <= self.max.y
    }

    /// Centre.
    pub fn center(&self) -> Vec2 {
        (self.min + self.max) * 0.5
    }

    /// Half-extents.
    pub fn half_extents(&self) -> Vec2 {
        (self.max - self.min) * 0.5
    }

    /// Smallest box containing both.
    pub fn union(&self, o: &Aabb2) -> Aabb2 {
        Aabb2 {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    /// Euclidean distance from `p` to the box (0 inside or on it).
    pub fn distance(&self, p: Vec2) -> f32 {
        let d = (self.min - p).max(p - self.max).max(Vec2::ZERO);
        d.length()
    }

    /// Where `ray` enters the closed box, within `[0, ray.max_t]`: `Some(0)` when it
    /// starts inside. Zero direction components are handled exactly (no `0·∞`).
    pub fn ray_entry(&self, ray: &Ray2) -> Option<f32> {
        self.ray_interval(ray).map(|(t0, _)| t0)
    }

    /// The `t` interval where `ray` is inside the closed box, within `[0, ray.max_t]`.
    pub fn ray_interval(&self, ray: &Ray2) -> Option<(f32, f32)> {
        let (mut t0, mut t1) = (0.0f32, ray.max_t);
        for a in 0..2 {
            let (o, d) = (ray.origin[a], ray.dir[a]);
            if d == 0.0 {
                if o < self.min[a] || o > self.max[a] {
                    return None;
                }
            } else {
                let inv = 1.0 / d;
                let (ta, tb) = ((self.min[a] - o) * inv, (self.max[a] - o) * inv);
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
            }
        }
        (t0 <= t1).then_some((t0, t1))
    }
}

/// A stable handle to an object in a broadphase (or a body in the world): the slot
/// index and a generation, so a removed object's handle never refers to a later one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Handle {
    /// Slot index (reused after removal, with a new generation).
    pub index: u32,
    /// Generation of the slot when the handle was made.
    pub generation: u32,
}

/// A 2D ray `origin + t · dir`, `t` in `[0, max_t]` (units of `dir`; it need not be unit
/// length).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray2 {
    /// Start.
    pub origin: Vec2,
    /// Direction (finite, not zero).
    pub dir: Vec2,
    /// Largest `t` (`f32::INFINITY` for none).
    pub max_t: f32,
}

impl Ray2 {
    /// Check the ray: finite origin, finite non-zero direction, `max_t >= 0` and not NaN.
    pub fn check(&self) -> Result<(), BroadphaseError> {
        if !(self.origin.is_finite() && self.dir.is_finite())
            || self.dir == Vec2::ZERO
            || self.max_t.is_nan()
            || self.max_t < 0.0
        {
            return Err(BroadphaseError::BadRay);
        }
        Ok(())
    }
}

/// A ray hit on an object's box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit2 {
    /// The object.
    pub handle: Handle,
    /// Where the ray enters its box (0 when it starts inside).
    pub t: f32,
}

/// Budgets and use of a broadphase, for the debug UI and benchmarks.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct BroadphaseStats {
    /// Live objects.
    pub objects: u32,
    /// Cells (hash) or nodes (quadtree) in use.
    pub cells: u32,
    /// Most objects in one cell or node.
    pub max_per_cell: u32,
    /// Mean objects per cell or node in use.
    pub mean_per_cell: f32,
    /// Objects kept outside the cells: the hash's oversize list (boxes spanning more
    /// than its cell limit); 0 for the quadtree.
    pub oversize: u32,
    /// Quadtree depth (levels below the root); 0 for the hash.
    pub depth: u32,
    /// Pairs found by the last [`Broadphase::pairs`] call.
    pub pairs: u32,
    /// Bytes of the structure's own arrays (capacity).
    pub memory_bytes: u64,
}

/// Why a broadphase call was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum BroadphaseError {
    /// A box corner is NaN or infinite.
    #[error("box has a NaN or infinite corner")]
    NonFinite,
    /// `min > max` on an axis.
    #[error("box has min > max")]
    Inverted,
    /// The handle does not refer to a live object (removed, or from elsewhere).
    #[error("unknown or removed handle")]
    UnknownHandle,
    /// 2³² − 1 objects are live.
    #[error("too many objects")]
    Full,
    /// A ray with a NaN/infinite origin or direction, a zero direction or a bad `max_t`.
    #[error("ray must have a finite origin, a finite non-zero direction and max_t >= 0")]
    BadRay,
    /// A parameter (cell size, loose factor, ...) out of range.
    #[error("invalid broadphase parameter: {0}")]
    Params(&'static str),
}

/// One interface over the 2D broadphases ([`SpatialHash`](super::SpatialHash),
/// [`LooseQuadtree`](super::LooseQuadtree)). A trait rather than an enum so the world
/// (and a game) can be generic over the backend with static dispatch in the per-frame
/// loops, and a game can plug in its own.
///
/// Order guarantees: [`pairs`](Broadphase::pairs) reports each overlapping pair once
/// as `(a, b)` with `a.index < b.index`, in an order that depends only on the sequence
/// of calls made (never on addresses or hash seeds); region and k-nearest results are
/// sorted (by index; by distance then index), ray hits by `t` then index.
pub trait Broadphase {
    /// Add an object; errors for a NaN/infinite or inverted box.
    fn insert(&mut self, aabb: Aabb2) -> Result<Handle, BroadphaseError>;
    /// Move or resize an object.
    fn update(&mut self, h: Handle, aabb: Aabb2) -> Result<(), BroadphaseError>;
    /// Remove an object; its handle becomes invalid.
    fn remove(&mut self, h: Handle) -> Result<(), BroadphaseError>;
    /// The object's box, or `None` for an invalid handle.
    fn get(&self, h: Handle) -> Option<Aabb2>;
    /// Live objects.
    fn len(&self) -> usize;
    /// Whether there are no live objects.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Every pair of live objects whose boxes overlap (closed: touching counts), each
    /// once, appended to `out` (cleared first).
    fn pairs(&mut self, out: &mut Vec<(Handle, Handle)>);
    /// Objects whose boxes overlap `region`, ascending by index, into `out` (cleared).
    fn query(&self, region: Aabb2, out: &mut Vec<Handle>) -> Result<(), BroadphaseError>;
    /// Objects whose boxes the ray reaches within `[0, max_t]`, by entry `t` then
    /// index, into `out` (cleared).
    fn raycast(&self, ray: &Ray2, out: &mut Vec<RayHit2>) -> Result<(), BroadphaseError>;
    /// The `k` objects whose boxes are nearest to `p` (distance 0 inside), by distance
    /// then index, into `out` (cleared).
    fn nearest(
        &self,
        p: Vec2,
        k: usize,
        out: &mut Vec<(Handle, f32)>,
    ) -> Result<(), BroadphaseError>;
    /// Counters.
    fn stats(&self) -> BroadphaseStats;
    /// Every region the structure uses (hash: occupied cells; quadtree: nodes, their
    /// squares without the loose margin) with the objects it holds, for debug drawing.
    fn for_each_region(&self, f: &mut dyn FnMut(Aabb2, u32));
    /// Check every invariant of the structure.
    fn validate(&self) -> Result<(), String>;
}

/// Object slots with generations: the storage both broadphases share.
#[derive(Clone, Debug)]
pub(crate) struct Slots<T> {
    pub(crate) items: Vec<Slot<T>>,
    free: Vec<u32>,
    live: usize,
}

#[derive(Clone, Debug)]
pub(crate) struct Slot<T> {
    pub(crate) generation: u32,
    pub(crate) value: Option<T>,
}

impl<T> Default for Slots<T> {
    fn default() -> Self {
        Self {
            items: Vec::new(),
            free: Vec::new(),
            live: 0,
        }
    }
}

impl<T> Slots<T> {
    pub(crate) fn insert(&mut self, v: T) -> Result<Handle, BroadphaseError> {
        self.live += 1;
        if let Some(i) = self.free.pop() {
            let s = &mut self.items[i as usize];
            s.value = Some(v);
            return Ok(Handle {
                index: i,
                generation: s.generation,
            });
        }
        if self.items.len() >= u32::MAX as usize {
            self.live -= 1;
            return Err(BroadphaseError::Full);
        }
        self.items.push(Slot {
            generation: 0,
            value: Some(v),
        });
        Ok(Handle {
            index: self.items.len() as u32 - 1,
            generation: 0,
        })
    }

    pub(crate) fn get(&self, h: Handle) -> Option<&T> {
        let s = self.items.get(h.index as usize)?;
        if s.generation == h.generation {
            s.value.as_ref()
        } else {
            None
        }
    }

    pub(crate) fn get_mut(&mut self, h: Handle) -> Option<&mut T> {
        let s = self.items.get_mut(h.index as usize)?;
        if s.generation == h.generation {
            s.value.as_mut()
        } else {
            None
        }
    }

    pub(crate) fn remove(&mut self, h: Handle) -> Option<T> {
        let s = self.items.get_mut(h.index as usize)?;
        if s.generation != h.generation || s.value.is_none() {
            return None;
        }
        s.generation = s.generation.wrapping_add(1);
        self.free.push(h.index);
        self.live -= 1;
        s.value.take()
    }

    pub(crate) fn len(&self) -> usize {
        self.live
    }

    /// The handle of live slot `i`.
    pub(crate) fn handle(&self, i: u32) -> Handle {
        Handle {
            index: i,
            generation: self.items[i as usize].generation,
        }
    }

    /// Live slots in index order.
    pub(crate) fn iter(&self) -> impl Iterator<Item = (u32, &T)> {
        self.items
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.value.as_ref().map(|v| (i as u32, v)))
    }

    pub(crate) fn memory_bytes(&self) -> usize {
        self.items.capacity() * std::mem::size_of::<Slot<T>>() + self.free.capacity() * 4
    }
}

/// Sort `hits` by `t`, then handle index.
pub(crate) fn sort_hits(hits: &mut [RayHit2]) {
    hits.sort_unstable_by(|a, b| {
        a.t.total_cmp(&b.t)
            .then(a.handle.index.cmp(&b.handle.index))
    });
}

/// Shared start of `nearest`: errors for a non-finite point, clears `out`, and says
/// whether there is anything to search (`k > 0` and objects exist).
pub(crate) fn nearest_start(
    p: Vec2,
    k: usize,
    objects: usize,
    out: &mut Vec<(Handle, f32)>,
) -> Result<bool, BroadphaseError> {
    if !p.is_finite() {
        return Err(BroadphaseError::NonFinite);
    }
    out.clear();
    Ok(k > 0 && objects > 0)
}

/// Keep in `out` the `k` nearest `(handle, distance)` candidates, by distance then index.
pub(crate) fn set_nearest(
    out: &mut Vec<(Handle, f32)>,
    cand: impl Iterator<Item = (Handle, f32)>,
    k: usize,
) {
    out.clear();
    out.extend(cand);
    out.sort_unstable_by(|a, b| a.1.total_cmp(&b.1).then(a.0.index.cmp(&b.0.index)));
    out.truncate(k);
}
