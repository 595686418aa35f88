//! A small deterministic 2D world: bodies (boxes and circles; dynamic, kinematic,
//! static), solid tiles, contacts with begin/end events, collision layers.
//!
//! Each [`World::step`] is split into substeps so that no body moves more than half of
//! the smallest tile or body size per substep (up to `max_substeps`): a body at up to
//! one tile per step cannot pass through a one-tile wall. A substep integrates
//! velocities (gravity, then position), updates the broadphase, and resolves every
//! contact in handle order: the overlap is removed by moving the bodies apart in
//! proportion to their inverse masses, then an impulse along the normal (restitution)
//! and a Coulomb friction impulse along the tangent change their velocities. All of it
//! is plain f32 arithmetic in a fixed order, so the same inputs give the same outputs
//! bit for bit.

use super::tiles::{TileError, TileGrid};
use crate::math::Aabb2;
use crate::spatial::{Broadphase, BroadphaseError, Handle, Slots};
use glam::Vec2;

/// A body's collision shape, centred on its position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Axis-aligned box with these half-extents.
    Aabb {
        /// Half width and half height.
        half: Vec2,
    },
    /// Circle.
    Circle {
        /// Radius.
        radius: f32,
    },
}

impl Shape {
    fn half_extents(&self) -> Vec2 {
        match *self {
            Shape::Aabb { half } => half,
            Shape::Circle { radius } => Vec2::splat(radius),
        }
    }
    fn area(&self) -> f32 {
        match *self {
            Shape::Aabb { half } => 4.0 * half.x * half.y,
            Shape::Circle { radius } => std::f32::consts::PI * radius * radius,
        }
    }
}

/// How a body moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyKind {
    /// Moved by velocity, gravity and contacts.
    Dynamic,
    /// Moved by its velocity only; pushes dynamic bodies, is never pushed.
    Kinematic,
    /// Never moves.
    Static,
}

/// What a new body is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyDesc {
    /// Shape.
    pub shape: Shape,
    /// Kind.
    pub kind: BodyKind,
    /// Centre, world units.
    pub position: Vec2,
    /// Velocity, world units per second.
    pub velocity: Vec2,
    /// Mass per unit area (default 1).
    pub density: f32,
    /// Bounciness in [0, 1] (default 0); a contact uses the larger of the two.
    pub restitution: f32,
    /// Friction coefficient ≥ 0 (default 0.5); a contact uses the geometric mean.
    pub friction: f32,
    /// Layers this body is on (bits; default 1).
    pub layer: u32,
    /// Layers this body collides with (bits; default all). Two bodies collide when each
    /// one's layer meets the other's mask.
    pub mask: u32,
}

impl BodyDesc {
    /// A dynamic body of `shape` at `position`, with the defaults.
    pub fn dynamic(shape: Shape, position: Vec2) -> Self {
        Self {
            shape,
            kind: BodyKind::Dynamic,
            position,
            velocity: Vec2::ZERO,
            density: 1.0,
            restitution: 0.0,
            friction: 0.5,
            layer: 1,
            mask: u32::MAX,
        }
    }
}

/// A body in the world.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// What it was made from (position and velocity are the current ones).
    pub desc: BodyDesc,
    inv_mass: f32,
    proxy: Handle,
}

impl Body {
    /// Centre now.
    pub fn position(&self) -> Vec2 {
        self.desc.position
    }
    /// Velocity now.
    pub fn velocity(&self) -> Vec2 {
        self.desc.velocity
    }
    /// Box around the shape now.
    pub fn aabb(&self) -> Aabb2 {
        Aabb2::from_center(self.desc.position, self.desc.shape.half_extents())
    }
}

/// Handle of a body.
pub type BodyHandle = Handle;

/// What a contact is with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Collider {
    /// A body.
    Body(BodyHandle),
    /// A merged rectangle of solid tiles (index in [`World::tile_rects`]).
    Tiles(u32),
}

/// A contact starting or ending.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContactEvent {
    /// The two began touching during the last step.
    Begin(Collider, Collider),
    /// The two stopped touching during the last step.
    End(Collider, Collider),
}

/// World knobs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldParams {
    /// Gravity, world units per second² (default (0, −9.81)).
    pub gravity: Vec2,
    /// Most substeps per step (default 16).
    pub max_substeps: u32,
}

impl Default for WorldParams {
    fn default() -> Self {
        Self {
            gravity: Vec2::new(0.0, -9.81),
            max_substeps: 16,
        }
    }
}

/// Why a world call was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorldError {
    /// A body description has a NaN/infinite or non-positive size, a bad density,
    /// restitution or friction, or a NaN/infinite position or velocity.
    #[error("invalid body: {0}")]
    Body(&'static str),
    /// Unknown or removed body.
    #[error("unknown or removed body")]
    UnknownBody,
    /// A step length that is not finite and positive.
    #[error("step length must be finite and > 0")]
    Step,
    /// A body left f32 range (its box is no longer finite).
    #[error("a body's position overflowed")]
    Overflow,
    /// The broadphase refused a box.
    #[error(transparent)]
    Broadphase(#[from] BroadphaseError),
    /// A bad tile grid.
    #[error(transparent)]
    Tiles(#[from] TileError),
}

/// A contact between two colliders: unit normal from `a` to `b` and overlap depth.
struct Manifold {
    normal: Vec2,
    depth: f32,
}

/// The 2D world, generic over its broadphase.
#[derive(Clone, Debug)]
pub struct World<B: Broadphase> {
    params: WorldParams,
    broadphase: B,
    bodies: Slots<Body>,
    /// Owner of each broadphase proxy, by proxy index.
    owners: Vec<Option<Collider>>,
    tiles: Option<TileGrid>,
    tile_rects: Vec<Aabb2>,
    tile_proxies: Vec<Handle>,
    contacts: Vec<(Collider, Collider)>,
    events: Vec<ContactEvent>,
    pairs: Vec<(Handle, Handle)>,
    last_substeps: u32,
}

impl<B: Broadphase> World<B> {
    /// An empty world over `broadphase` (which should be empty).
    pub fn new(params: WorldParams, broadphase: B) -> Result<Self, WorldError> {
        if !params.gravity.is_finite() || params.max_substeps == 0 {
            return Err(WorldError::Body(
                "gravity must be finite and max_substeps >= 1",
            ));
        }
        Ok(Self {
            params,
            broadphase,
            bodies: Slots::default(),
            owners: Vec::new(),
            tiles: None,
            tile_rects: Vec::new(),
            tile_proxies: Vec::new(),
            contacts: Vec::new(),
            events: Vec::new(),
            pairs: Vec::new(),
            last_substeps: 0,
        })
    }

    fn set_owner(&mut self, proxy: Handle, c: Option<Collider>) {
        let i = proxy.index as usize;
        if self.owners.len() <= i {
            self.owners.resize(i + 1, None);
        }
        self.owners[i] = c;
    }

    /// Add a body; errors for invalid sizes, densities, coefficients or positions.
    pub fn add_body(&mut self, desc: BodyDesc) -> Result<BodyHandle, WorldError> {
        let h = desc.shape.half_extents();
        if !(h.is_finite() && h.x > 0.0 && h.y > 0.0) {
            return Err(WorldError::Body("shape sizes must be finite and > 0"));
        }
        if !(desc.position.is_finite() && desc.velocity.is_finite()) {
            return Err(WorldError::Body("position and velocity must be finite"));
        }
        if !(desc.density.is_finite() && desc.density > 0.0) {
            return Err(WorldError::Body("density must be finite and > 0"));
        }
        if !((0.0..=1.0).contains(&desc.restitution)
            && desc.friction.is_finite()
            && desc.friction >= 0.0)
        {
            return Err(WorldError::Body(
                "restitution must be in [0, 1] and friction >= 0",
            ));
        }
        let inv_mass = match desc.kind {
            BodyKind::Dynamic => 1.0 / (desc.density * desc.shape.area()),
            _ => 0.0,
        };
        if !inv_mass.is_finite() {
            return Err(WorldError::Body("mass must be finite and > 0"));
        }
        let aabb = Aabb2::from_center(desc.position, h);
        let proxy = self.broadphase.insert(aabb)?;
        let bh = self
            .bodies
            .insert(Body {
                desc,
                inv_mass,
                proxy,
            })
            .ok_or(BroadphaseError::Full)?;
        self.set_owner(proxy, Some(Collider::Body(bh)));
        Ok(bh)
    }

    /// Remove a body (its contacts end without an event).
    pub fn remove_body(&mut self, h: BodyHandle) -> Result<(), WorldError> {
        let b = self.bodies.remove(h).ok_or(WorldError::UnknownBody)?;
        self.broadphase.remove(b.proxy)?;
        self.set_owner(b.proxy, None);
        self.contacts
            .retain(|&(a, c)| a != Collider::Body(h) && c != Collider::Body(h));
        Ok(())
    }

    /// A body, or `None`.
    pub fn body(&self, h: BodyHandle) -> Option<&Body> {
        self.bodies.get(h)
    }

    /// Set a body's velocity.
    pub fn set_velocity(&mut self, h: BodyHandle, v: Vec2) -> Result<(), WorldError> {
        if !v.is_finite() {
            return Err(WorldError::Body("velocity must be finite"));
        }
        self.bodies
            .get_mut(h)
            .ok_or(WorldError::UnknownBody)?
            .desc
            .velocity = v;
        Ok(())
    }

    /// Handles of all bodies, by index.
    pub fn body_handles(&self) -> Vec<BodyHandle> {
        self.bodies
            .iter()
            .map(|(i, _)| self.bodies.handle(i))
            .collect()
    }

    /// Change gravity (world units per second²; ignored unless finite).
    pub fn set_gravity(&mut self, g: Vec2) {
        if g.is_finite() {
            self.params.gravity = g;
        }
    }

    /// Replace the solid tiles (merged into rectangles, see [`TileGrid::merged`]).
    pub fn set_tiles(&mut self, grid: TileGrid) -> Result<(), WorldError> {
        grid.check()?;
        for p in std::mem::take(&mut self.tile_proxies) {
            self.broadphase.remove(p)?;
            self.set_owner(p, None);
        }
        self.contacts
            .retain(|&(a, b)| !matches!(a, Collider::Tiles(_)) && !matches!(b, Collider::Tiles(_)));
        self.tile_rects = grid.merged().iter().map(|r| grid.rect_box(r)).collect();
        for (i, r) in self.tile_rects.clone().iter().enumerate() {
            let p = self.broadphase.insert(*r)?;
            self.set_owner(p, Some(Collider::Tiles(i as u32)));
            self.tile_proxies.push(p);
        }
        self.tiles = Some(grid);
        Ok(())
    }

    /// The merged solid-tile rectangles, world boxes.
    pub fn tile_rects(&self) -> &[Aabb2] {
        &self.tile_rects
    }

    /// Contacts after the last step, sorted.
    pub fn contacts(&self) -> &[(Collider, Collider)] {
        &self.contacts
    }

    /// Contacts that began or ended during the last step (begins first, each sorted).
    pub fn events(&self) -> &[ContactEvent] {
        &self.events
    }

    /// Substeps the last step took.
    pub fn last_substeps(&self) -> u32 {
        self.last_substeps
    }

    /// The broadphase (its stats and queries).
    pub fn broadphase(&self) -> &B {
        &self.broadphase
    }

    /// A hash of every body's position and velocity bits, in handle order (for
    /// determinism checks).
    pub fn state_hash(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for (i, b) in self.bodies.iter() {
            for v in [
                i,
                b.desc.position.x.to_bits(),
                b.desc.position.y.to_bits(),
                b.desc.velocity.x.to_bits(),
                b.desc.velocity.y.to_bits(),
            ] {
                h = (h ^ v as u64).wrapping_mul(0x100_0000_01b3);
            }
        }
        h
    }

    /// Advance by `dt` seconds.
    pub fn step(&mut self, dt: f32) -> Result<(), WorldError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(WorldError::Step);
        }
        // Substeps: no body moves more than half the smallest tile or body extent.
        let mut min_size = self.tiles.as_ref().map_or(f32::INFINITY, |t| t.tile_size);
        let mut max_move = 0.0f32;
        for (_, b) in self.bodies.iter() {
            if b.desc.kind == BodyKind::Static {
                continue;
            }
            min_size = min_size.min(2.0 * b.desc.shape.half_extents().min_element());
            let v = b.desc.velocity
                + if b.desc.kind == BodyKind::Dynamic {
                    self.params.gravity * dt
                } else {
                    Vec2::ZERO
                };
            max_move = max_move.max(v.abs().max_element() * dt);
        }
        let n = if min_size.is_finite() && max_move > 0.0 {
            ((max_move / (0.5 * min_size)).ceil() as u32).clamp(1, self.params.max_substeps)
        } else {
            1
        };
        self.last_substeps = n;
        let h = dt / n as f32;
        let mut touching: Vec<(Collider, Collider)> = Vec::new();
        let indices: Vec<u32> = self.bodies.iter().map(|(i, _)| i).collect();
        for _ in 0..n {
            // Integrate.
            for &i in &indices {
                let b = self.bodies.items[i as usize].value.as_mut().expect("live");
                match b.desc.kind {
                    BodyKind::Static => continue,
                    BodyKind::Dynamic => b.desc.velocity += self.params.gravity * h,
                    BodyKind::Kinematic => {}
                }
                b.desc.position += b.desc.velocity * h;
                let aabb = Aabb2::from_center(b.desc.position, b.desc.shape.half_extents());
                if aabb.check().is_err() {
                    return Err(WorldError::Overflow);
                }
                self.broadphase.update(b.proxy, aabb)?;
            }
            // Contacts in a fixed order.
            let mut pairs = std::mem::take(&mut self.pairs);
            self.broadphase.pairs(&mut pairs);
            let mut cs: Vec<(Collider, Collider)> = pairs
                .iter()
                .filter_map(|&(p, q)| {
                    let a = self.owners.get(p.index as usize).copied().flatten()?;
                    let b = self.owners.get(q.index as usize).copied().flatten()?;
                    Some(if a <= b { (a, b) } else { (b, a) })
                })
                .collect();
            self.pairs = pairs;
            cs.sort_unstable();
            for (a, b) in cs {
                if self.resolve(a, b) {
                    touching.push((a, b));
                }
            }
        }
        touching.sort_unstable();
        touching.dedup();
        // Events: the difference between the old and new contact sets.
        self.events.clear();
        let (old, new) = (&self.contacts, &touching);
        let begins = new.iter().filter(|c| old.binary_search(c).is_err());
        let ends = old.iter().filter(|c| new.binary_search(c).is_err());
        self.events
            .extend(begins.map(|&(a, b)| ContactEvent::Begin(a, b)));
        self.events
            .extend(ends.map(|&(a, b)| ContactEvent::End(a, b)));
        self.contacts = touching;
        Ok(())
    }

    /// Shape, position and inverse mass of a collider, and its material.
    fn collider(&self, c: Collider) -> Option<(Shape, Vec2, f32, f32, f32, u32, u32)> {
        match c {
            Collider::Body(h) => {
                let b = self.bodies.get(h)?;
                let d = &b.desc;
                Some((
                    d.shape,
                    d.position,
                    b.inv_mass,
                    d.restitution,
                    d.friction,
                    d.layer,
                    d.mask,
                ))
            }
            Collider::Tiles(i) => {
                let r = self.tile_rects.get(i as usize)?;
                Some((
                    Shape::Aabb {
                        half: r.half_extents(),
                    },
                    r.center(),
                    0.0,
                    0.0,
                    0.5,
                    u32::MAX,
                    u32::MAX,
                ))
            }
        }
    }

    /// Resolve one contact; returns whether the two touch.
    fn resolve(&mut self, a: Collider, b: Collider) -> bool {
        let (Some(ca), Some(cb)) = (self.collider(a), self.collider(b)) else {
            return false;
        };
        let (sa, pa, ia, ea, fa, la, ma) = ca;
        let (sb, pb, ib, eb, fb, lb, mb) = cb;
        if la & mb == 0 || lb & ma == 0 {
            return false;
        }
        let Some(m) = manifold(sa, pa, sb, pb) else {
            return false;
        };
        let w = ia + ib;
        if w == 0.0 {
            return true;
        }
        // Separate in proportion to inverse mass.
        let corr = m.normal * m.depth;
        let (da, db) = (-corr * (ia / w), corr * (ib / w));
        let va = self.velocity_of(a);
        let vb = self.velocity_of(b);
        let rel = vb - va;
        let vn = rel.dot(m.normal);
        let (mut dva, mut dvb) = (Vec2::ZERO, Vec2::ZERO);
        if vn < 0.0 {
            let e = ea.max(eb);
            let j = -(1.0 + e) * vn / w;
            let t = rel - m.normal * vn;
            let tl = t.length();
            let mut imp = m.normal * j;
            if tl > 0.0 {
                let tn = t / tl;
                let mu = (fa * fb).sqrt();
                let jt = (-rel.dot(tn) / w).clamp(-mu * j, mu * j);
                imp += tn * jt;
            }
            dva = -imp * ia;
            dvb = imp * ib;
        }
        self.nudge(a, da, dva);
        self.nudge(b, db, dvb);
        true
    }

    fn velocity_of(&self, c: Collider) -> Vec2 {
        match c {
            Collider::Body(h) => self.bodies.get(h).map_or(Vec2::ZERO, |b| b.desc.velocity),
            Collider::Tiles(_) => Vec2::ZERO,
        }
    }

    fn nudge(&mut self, c: Collider, dp: Vec2, dv: Vec2) {
        if let Collider::Body(h) = c {
            if let Some(b) = self.bodies.get_mut(h) {
                if b.inv_mass == 0.0 {
                    return;
                }
                b.desc.position += dp;
                b.desc.velocity += dv;
                let aabb = b.aabb();
                let proxy = b.proxy;
                // A finite move of a finite box stays valid unless it overflows, which
                // the next integration reports.
                let _ = self.broadphase.update(proxy, aabb);
            }
        }
    }
}

/// Contact of two shapes at centres `pa`, `pb`: normal from a to b, depth ≥ 0 (0 when
/// just touching); `None` when apart.
fn manifold(sa: Shape, pa: Vec2, sb: Shape, pb: Vec2) -> Option<Manifold> {
    match (sa, sb) {
        (Shape::Aabb { half: ha }, Shape::Aabb { half: hb }) => {
            let d = pb - pa;
            let o = ha + hb - d.abs();
            if o.x < 0.0 || o.y < 0.0 {
                return None;
            }
            // The axis of least overlap; ties and equal centres resolve to +x / +y.
            Some(if o.x < o.y {
                Manifold {
                    normal: Vec2::new(if d.x < 0.0 { -1.0 } else { 1.0 }, 0.0),
                    depth: o.x,
                }
            } else {
                Manifold {
                    normal: Vec2::new(0.0, if d.y < 0.0 { -1.0 } else { 1.0 }),
                    depth: o.y,
                }
            })
        }
        (Shape::Circle { radius: ra }, Shape::Circle { radius: rb }) => {
            let d = pb - pa;
            let dist = d.length();
            let depth = ra + rb - dist;
            if depth < 0.0 {
                return None;
            }
            let normal = if dist > 0.0 { d / dist } else { Vec2::X };
            Some(Manifold { normal, depth })
        }
        (Shape::Aabb { half }, Shape::Circle { radius }) => box_circle(pa, half, pb, radius),
        (Shape::Circle { radius }, Shape::Aabb { half }) => {
            box_circle(pb, half, pa, radius).map(|m| Manifold {
                normal: -m.normal,
                depth: m.depth,
            })
        }
    }
}

/// Box (centre `pb`, half-extents `h`) against circle (centre `pc`, radius `r`): normal
/// from the box to the circle.
fn box_circle(pb: Vec2, h: Vec2, pc: Vec2, r: f32) -> Option<Manifold> {
    let d = pc - pb;
    let closest = d.clamp(-h, h);
    let inside = closest == d;
    if inside {
        // Centre inside the box: push out along the nearer face.
        let o = h - d.abs();
        return Some(if o.x < o.y {
            Manifold {
                normal: Vec2::new(if d.x < 0.0 { -1.0 } else { 1.0 }, 0.0),
                depth: o.x + r,
            }
        } else {
            Manifold {
                normal: Vec2::new(0.0, if d.y < 0.0 { -1.0 } else { 1.0 }),
                depth: o.y + r,
            }
        });
    }
    let v = d - closest;
    let dist = v.length();
    if dist > r {
        return None;
    }
    let normal = if dist > 0.0 { v / dist } else { Vec2::X };
    Some(Manifold {
        normal,
        depth: r - dist,
    })
}
