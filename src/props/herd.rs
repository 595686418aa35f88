//! Things that move: a herd of animals wandering on the terrain, with a BVH over their
//! boxes rebuilt from scratch every step by the linear builder.

use crate::math::Aabb3;
use crate::rng::SplitMix64;
use crate::spatial::bvh::{BoxBvh, BuildParams, Builder, BvhError};
use glam::{Vec2, Vec3};
use std::time::Instant;

/// Size of one animal's box: half width in x/z and height, metres.
const HALF: f32 = 0.6;
const HEIGHT: f32 = 1.4;

/// What one [`Herd::step`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct HerdStats {
    /// Animals.
    pub count: u32,
    /// Rebuilding the BVH (boxes, LBVH), milliseconds.
    pub rebuild_ms: f64,
    /// The rebuilt tree's SAH cost.
    pub sah: f32,
}

/// Animals wandering over a terrain-local rectangle `[0, extent.x] × [0, extent.y]`:
/// each walks at its own speed (0.5–2 m/s), turns a little at random each step, turns
/// back at the edges, and stands on the ground the caller's `height_at(x, z)` gives
/// (where it gives NaN, not known there, an animal keeps its height; 0 at the start).
/// Deterministic for a seed and a sequence of `dt`.
pub struct Herd {
    pos: Vec<Vec3>,
    vel: Vec<Vec2>,
    boxes: Vec<Aabb3>,
    bvh: BoxBvh,
    extent: Vec2,
    rng: SplitMix64,
}

impl Herd {
    /// `count` animals at seeded random places in the rectangle. Errors for a bad
    /// extent or more than the BVH holds (2²⁴).
    pub fn new(
        count: usize,
        extent: Vec2,
        seed: u64,
        height_at: impl Fn(f32, f32) -> f32,
    ) -> Result<Self, BvhError> {
        if !(extent.is_finite() && extent.x > 0.0 && extent.y > 0.0) {
            return Err(BvhError::Params("herd extent must be finite and > 0"));
        }
        let mut rng = SplitMix64::new(seed);
        let mut pos = Vec::with_capacity(count);
        let mut vel = Vec::with_capacity(count);
        for _ in 0..count {
            let x = rng.range_f32(0.0, extent.x);
            let z = rng.range_f32(0.0, extent.y);
            let y = height_at(x, z);
            pos.push(Vec3::new(x, if y.is_finite() { y } else { 0.0 }, z));
            let a = rng.range_f32(0.0, std::f32::consts::TAU);
            vel.push(Vec2::from_angle(a) * rng.range_f32(0.5, 2.0));
        }
        let params = BuildParams {
            builder: Builder::Lbvh,
            max_leaf: 4,
            ..Default::default()
        };
        let mut h = Self {
            pos,
            vel,
            boxes: Vec::with_capacity(count),
            bvh: BoxBvh::build(&[], params)?,
            extent,
            rng,
        };
        h.rebuild()?;
        Ok(h)
    }

    /// Move every animal by `dt` seconds, put it on the ground and rebuild the BVH.
    pub fn step(
        &mut self,
        dt: f32,
        height_at: impl Fn(f32, f32) -> f32,
    ) -> Result<HerdStats, BvhError> {
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(BvhError::Params("herd step: dt must be finite and ≥ 0"));
        }
        for (p, v) in self.pos.iter_mut().zip(self.vel.iter_mut()) {
            let turn = self.rng.range_f32(-0.3, 0.3) * dt;
            *v = Vec2::from_angle(turn).rotate(*v);
            let mut x = p.x + v.x * dt;
            let mut z = p.z + v.y * dt;
            if !(0.0..=self.extent.x).contains(&x) {
                v.x = -v.x;
                x = x.clamp(0.0, self.extent.x);
            }
            if !(0.0..=self.extent.y).contains(&z) {
                v.y = -v.y;
                z = z.clamp(0.0, self.extent.y);
            }
            let y = height_at(x, z);
            *p = Vec3::new(x, if y.is_finite() { y } else { p.y }, z);
        }
        let t0 = Instant::now();
        self.rebuild()?;
        Ok(HerdStats {
            count: self.pos.len() as u32,
            rebuild_ms: t0.elapsed().as_secs_f64() * 1e3,
            sah: self.bvh.sah_cost(),
        })
    }

    fn rebuild(&mut self) -> Result<(), BvhError> {
        self.boxes.clear();
        self.boxes.extend(self.pos.iter().map(|p| Aabb3 {
            min: *p - Vec3::new(HALF, 0.0, HALF),
            max: *p + Vec3::new(HALF, HEIGHT, HALF),
        }));
        self.bvh.rebuild(&self.boxes)
    }

    /// Positions of the animals' feet (terrain-local metres).
    pub fn positions(&self) -> &[Vec3] {
        &self.pos
    }
    /// The heading of animal `i` as a yaw about +Y (radians; the animal mesh faces +X),
    /// as [`DrawInstance::yaw`](super::DrawInstance) takes it.
    pub fn yaw(&self, i: usize) -> f32 {
        let v = self.vel[i];
        (-v.y).atan2(v.x).rem_euclid(std::f32::consts::TAU)
    }
    /// Their boxes (ids are indices here and in the BVH).
    pub fn boxes(&self) -> &[Aabb3] {
        &self.boxes
    }
    /// The BVH over [`Herd::boxes`], rebuilt at the last step.
    pub fn bvh(&self) -> &BoxBvh {
        &self.bvh
    }
}
