//! The interface every 2D broadphase implements, its handles, hits, stats and errors,
//! and the helpers the backends share.

pub use super::slots::Handle;
use crate::math::{Aabb2, Aabb2Error, Ray2, RayError};
use glam::Vec2;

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

impl From<Aabb2Error> for BroadphaseError {
    fn from(e: Aabb2Error) -> Self {
        match e {
            Aabb2Error::NonFinite => Self::NonFinite,
            Aabb2Error::Inverted => Self::Inverted,
        }
    }
}

impl From<RayError> for BroadphaseError {
    fn from(_: RayError) -> Self {
        Self::BadRay
    }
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
