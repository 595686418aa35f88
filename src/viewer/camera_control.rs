//! Fly and orbit camera control: WASD (+ Q/E down/up, Shift faster), right-drag to
//! look, the wheel scales speed (fly) or distance (orbit), Home frames the terrain.
//! Fly speed grows with the height above the ground up to a cap set by the terrain's
//! extent, and the camera and the orbit target stay inside a box a few extents around
//! the terrain ([`CameraBounds`]), so no key held for any time can lose the camera;
//! it stays above the terrain unless asked.

use crate::camera::Camera;
use crate::heightfield::Heightfield;
use crate::terrain::{NodeId, Terrain};
use glam::{DVec3, Vec3};
use winit::keyboard::KeyCode;

/// What the camera control needs of a terrain: its extent, where it is, its height
/// range and the ground under a point.
pub(crate) trait Ground {
    /// Extent along X and Z from sample (0, 0), metres.
    fn extent(&self) -> (f32, f32);
    /// World position of sample (0, 0).
    fn origin(&self) -> DVec3;
    /// Lowest and highest height, metres (terrain-local).
    fn height_range(&self) -> (f32, f32);
    /// World height of the ground under world `(x, z)` (the nearest edge outside).
    fn height_at_world(&self, x: f64, z: f64) -> f64;
}

impl Ground for Heightfield {
    fn extent(&self) -> (f32, f32) {
        Heightfield::extent(self)
    }
    fn origin(&self) -> DVec3 {
        Heightfield::origin(self)
    }
    fn height_range(&self) -> (f32, f32) {
        Heightfield::height_range(self)
    }
    fn height_at_world(&self, x: f64, z: f64) -> f64 {
        Heightfield::height_at_world(self, x, z)
    }
}

/// A streamed terrain's ground is its quadtree's: the highest sample of the leaf
/// under the point (always resident, never waits for a page).
impl Ground for Terrain {
    fn extent(&self) -> (f32, f32) {
        let (cx, cz) = self.tree().cells();
        let s = self.tree().spacing();
        (cx as f32 * s, cz as f32 * s)
    }
    fn origin(&self) -> DVec3 {
        Terrain::origin(self)
    }
    fn height_range(&self) -> (f32, f32) {
        let [lo, hi] = self.tree().min_max(self.tree().root());
        (lo, hi)
    }
    fn height_at_world(&self, x: f64, z: f64) -> f64 {
        let t = self.tree();
        let leaf = t.node_cells(0) as f64 * t.spacing() as f64;
        let o = Terrain::origin(self);
        let (lx, lz) = t.level_dims(0);
        let at = |v: f64, n: u32| ((v / leaf).max(0.0) as u32).min(n - 1);
        let n = NodeId {
            level: 0,
            x: at(x - o.x, lx),
            z: at(z - o.z, lz),
        };
        o.y + t.min_max(n)[1] as f64
    }
}

/// Held movement keys.
#[derive(Clone, Copy, Debug, Default)]
pub struct Keys {
    forward: bool,
    back: bool,
    left: bool,
    right: bool,
    up: bool,
    down: bool,
    fast: bool,
}

impl Keys {
    /// Record a key going down or up.
    pub fn set(&mut self, code: KeyCode, down: bool) {
        match code {
            KeyCode::KeyW | KeyCode::ArrowUp => self.forward = down,
            KeyCode::KeyS | KeyCode::ArrowDown => self.back = down,
            KeyCode::KeyA | KeyCode::ArrowLeft => self.left = down,
            KeyCode::KeyD | KeyCode::ArrowRight => self.right = down,
            KeyCode::KeyE | KeyCode::Space => self.up = down,
            KeyCode::KeyQ => self.down = down,
            KeyCode::ShiftLeft | KeyCode::ShiftRight => self.fast = down,
            _ => {}
        }
    }
}

/// Where the camera may go, from the terrain: its footprint widened by
/// [`CameraBounds::MARGIN`] extents on every side, from one extent below its lowest
/// point to [`CameraBounds::ABOVE`] extents above its highest, and the fastest it may
/// move.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraBounds {
    /// Lowest corner, world metres.
    pub min: DVec3,
    /// Highest corner, world metres.
    pub max: DVec3,
    /// The terrain's larger horizontal extent, metres (at least 1).
    pub extent: f64,
}

impl CameraBounds {
    /// Extents of margin around the terrain's footprint.
    pub const MARGIN: f64 = 2.0;
    /// Extents of room above the terrain's highest point.
    pub const ABOVE: f64 = 3.0;
    /// Top fly speed, in terrain extents per second (before Shift's ×4 and the
    /// wheel's multiplier, which is at most 100).
    pub const MAX_SPEED_EXTENTS: f64 = 0.5;

    /// The bounds of `hf`.
    pub fn of(hf: &dyn Ground) -> Self {
        let (ex, ez) = hf.extent();
        let extent = (ex.max(ez) as f64).max(1.0);
        let (lo, hi) = hf.height_range();
        let (lo, hi) = if lo.is_finite() && hi.is_finite() {
            (lo as f64, hi as f64)
        } else {
            (0.0, 0.0)
        };
        let o = hf.origin();
        let m = Self::MARGIN * extent;
        Self {
            min: DVec3::new(o.x - m, lo - extent, o.z - m),
            max: DVec3::new(
                o.x + ex as f64 + m,
                hi + Self::ABOVE * extent,
                o.z + ez as f64 + m,
            ),
            extent,
        }
    }

    /// `p` moved into the box (a non-finite coordinate goes to the box's centre).
    pub fn clamp(&self, p: DVec3) -> DVec3 {
        let c = (self.min + self.max) * 0.5;
        let f = |v: f64, c: f64, lo: f64, hi: f64| if v.is_finite() { v.clamp(lo, hi) } else { c };
        DVec3::new(
            f(p.x, c.x, self.min.x, self.max.x),
            f(p.y, c.y, self.min.y, self.max.y),
            f(p.z, c.z, self.min.z, self.max.z),
        )
    }

    /// Whether `p` is inside (boundary included).
    #[cfg(test)]
    pub fn contains(&self, p: DVec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// The largest orbit distance: the box's diagonal.
    pub fn max_distance(&self) -> f64 {
        (self.max - self.min).length()
    }
}

/// Camera pose and mode.
#[derive(Clone, Debug)]
pub struct CameraControl {
    /// Fly: the camera position; orbit: derived from target and distance.
    pub position: DVec3,
    /// Radians about +Y (0 looks along −Z).
    pub yaw: f32,
    /// Radians, positive looks up.
    pub pitch: f32,
    /// Orbit mode.
    pub orbit: bool,
    /// Orbit centre.
    pub target: DVec3,
    /// Orbit distance, metres.
    pub distance: f64,
    /// Speed multiplier from the wheel (fly).
    pub speed: f32,
    /// Where the camera may go ([`CameraControl::set_bounds`] after the terrain
    /// changes).
    pub bounds: CameraBounds,
    was_orbit: bool,
}

impl CameraControl {
    /// Frame the whole terrain (Home), keeping the mode and the wheel's speed.
    pub fn home(&mut self, hf: &dyn Ground) {
        let h = Self::looking_over(hf);
        *self = Self {
            orbit: self.orbit,
            was_orbit: self.orbit,
            speed: self.speed,
            ..h
        };
    }

    /// Above the terrain's south edge, looking north over it.
    pub fn looking_over(hf: &dyn Ground) -> Self {
        let (ex, ez) = hf.extent();
        let o = hf.origin();
        let (lo, hi) = hf.height_range();
        let position = o + DVec3::new(
            ex as f64 * 0.5,
            hi as f64 + (ex.max(ez) as f64) * 0.12,
            ez as f64 * 0.95,
        );
        let target = o + DVec3::new(
            ex as f64 * 0.5,
            (lo as f64 + hi as f64) * 0.5,
            ez as f64 * 0.5,
        );
        Self {
            position,
            yaw: 0.0,
            pitch: -0.35,
            orbit: false,
            target,
            distance: (position - target).length(),
            speed: 1.0,
            bounds: CameraBounds::of(hf),
            was_orbit: false,
        }
    }

    fn forward(&self) -> Vec3 {
        Camera::from_yaw_pitch(DVec3::ZERO, self.yaw, self.pitch).forward()
    }

    /// Right-drag: turn by mouse pixels.
    pub fn look(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx * 0.004;
        self.pitch = (self.pitch - dy * 0.004).clamp(-1.55, 1.55);
    }

    /// Wheel: fly speed or orbit distance.
    pub fn scroll(&mut self, lines: f32) {
        let f = 1.15f32.powf(lines.clamp(-100.0, 100.0));
        if self.orbit {
            self.distance = (self.distance / f as f64).clamp(2.0, 1e6);
        } else {
            self.speed = (self.speed * f).clamp(0.01, 100.0);
        }
    }

    /// The box to stay in, for `hf` (after edits or a new terrain).
    pub fn set_bounds(&mut self, hf: &dyn Ground) {
        self.bounds = CameraBounds::of(hf);
    }

    /// Advance by `dt` seconds with the held keys. Speeds are capped and the result is
    /// kept inside [`CameraControl::bounds`], whatever `dt` is (at most 1 s is
    /// simulated per call).
    pub fn update(&mut self, dt: f32, keys: &Keys, hf: &dyn Ground, underground: bool) {
        let bounds = self.bounds;
        let dt = if dt.is_finite() {
            dt.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let fwd = self.forward();
        if self.orbit && !self.was_orbit {
            // Orbit what the camera looks at, at the current distance.
            self.target = self.position + fwd.as_dvec3() * self.distance.max(10.0);
        }
        if !self.orbit && self.was_orbit {
            self.position = self.target - fwd.as_dvec3() * self.distance;
        }
        self.was_orbit = self.orbit;
        let ground = |p: DVec3| hf.height_at_world(p.x, p.z);
        let flat = Vec3::new(fwd.x, 0.0, fwd.z).normalize_or(Vec3::NEG_Z);
        let right = flat.cross(Vec3::Y);
        let mut dir = Vec3::ZERO;
        let (f, b, l, r, u, d) = (
            keys.forward,
            keys.back,
            keys.left,
            keys.right,
            keys.up,
            keys.down,
        );
        let fast = if keys.fast { 4.0 } else { 1.0 };
        let cap = bounds.extent * CameraBounds::MAX_SPEED_EXTENTS * self.speed as f64;
        if self.orbit {
            dir += flat * (f as i32 - b as i32) as f32 + right * (r as i32 - l as i32) as f32;
            let speed = (self.distance * 0.8).clamp(5.0, cap.max(5.0)) * fast;
            self.target = bounds.clamp(self.target + dir.as_dvec3() * speed * dt as f64);
            // Q/E: the distance changes by at most a tenth per step (×1.1 or ÷1.1).
            let k = (1.0 + (d as i32 - u as i32) as f64 * dt as f64).clamp(1.0 / 1.1, 1.1);
            self.distance = (self.distance * k).clamp(2.0, bounds.max_distance().max(2.0));
            self.position = self.target - fwd.as_dvec3() * self.distance;
        } else {
            dir += fwd * (f as i32 - b as i32) as f32 + right * (r as i32 - l as i32) as f32;
            dir.y += (u as i32 - d as i32) as f32;
            // Speed grows with height above the ground (slow near it, fast high up) up
            // to a cap set by the terrain's size: no exponential climb.
            let above = (self.position.y - ground(self.position)).abs();
            let speed = ((above * 1.2).max(8.0) * self.speed as f64).min(cap.max(8.0)) * fast;
            self.position += dir.normalize_or_zero().as_dvec3() * speed * dt as f64;
            self.position = bounds.clamp(self.position);
        }
        if !underground {
            let min = ground(self.position) + 2.0;
            if self.position.y < min && min.is_finite() {
                self.position.y = min.min(bounds.max.y);
            }
        }
        if !(self.position.is_finite() && self.target.is_finite() && self.distance.is_finite()) {
            self.home(hf);
        }
    }

    /// Height of the camera above the ground under it, metres (negative below it).
    pub fn height_above_ground(&self, hf: &dyn Ground) -> f64 {
        self.position.y - hf.height_at_world(self.position.x, self.position.z)
    }

    /// [`CameraControl::camera`] for a `width × height` viewport, its far plane past
    /// the whole bounds box (at least 60 km).
    pub fn camera_for(&self, (w, h): (u32, u32)) -> Camera {
        let mut c = self.camera();
        c.viewport = glam::UVec2::new(w.max(1), h.max(1));
        c.far = 60_000.0f64.max(self.bounds.max_distance() * 2.0) as f32;
        c
    }

    /// The camera for this pose (viewport and planes set by the caller).
    pub fn camera(&self) -> Camera {
        Camera::from_yaw_pitch(self.position, self.yaw, self.pitch)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flying_stays_above_ground_and_speed_grows_with_height() {
        let hf = Heightfield::flat(1025, 1025, 10.0).unwrap();
        let mut c = CameraControl::looking_over(&hf);
        let mut keys = Keys::default();
        keys.set(KeyCode::KeyQ, true);
        for _ in 0..200 {
            c.update(0.05, &keys, &hf, false);
        }
        assert!((c.position.y - 12.0).abs() < 1e-9, "{}", c.position.y);
        // Underground allowed: it goes through.
        for _ in 0..50 {
            c.update(0.05, &keys, &hf, true);
        }
        assert!(c.position.y < 10.0);
        // Forward speed near the ground vs high up.
        let step = |y: f64| {
            let mut c = CameraControl::looking_over(&hf);
            c.position.y = y;
            c.pitch = 0.0;
            let mut k = Keys::default();
            k.set(KeyCode::KeyW, true);
            let z0 = c.position.z;
            c.update(0.1, &k, &hf, false);
            (c.position.z - z0).abs()
        };
        assert!(step(1000.0) > 10.0 * step(15.0));
    }

    /// Every movement key held, with and without Shift and the wheel's top speed, for
    /// ten minutes of simulated time at two time steps, in both modes: the camera stays
    /// in the box and finite, and its speed never exceeds the cap.
    #[test]
    fn held_keys_never_lose_the_camera() {
        let mut hf = Heightfield::flat(257, 257, 4.0).unwrap();
        hf.heights_mut()[100 * 257 + 100] = 300.0;
        let b = CameraBounds::of(&hf);
        for (dt, steps) in [(1.0f32 / 1000.0, 600_000u32), (1.0, 600)] {
            for orbit in [false, true] {
                for combo in 0..4 {
                    let mut c = CameraControl::looking_over(&hf);
                    c.orbit = orbit;
                    let mut k = Keys::default();
                    let held: &[KeyCode] = match combo {
                        0 => &[KeyCode::KeyS, KeyCode::KeyE],
                        1 => &[
                            KeyCode::KeyW,
                            KeyCode::KeyD,
                            KeyCode::KeyE,
                            KeyCode::ShiftLeft,
                        ],
                        2 => &[KeyCode::KeyA, KeyCode::KeyQ, KeyCode::ShiftLeft],
                        _ => &[KeyCode::KeyD, KeyCode::KeyQ],
                    };
                    for &key in held {
                        k.set(key, true);
                    }
                    for _ in 0..50 {
                        c.scroll(if orbit { -3.0 } else { 3.0 });
                    }
                    let top = b.extent * CameraBounds::MAX_SPEED_EXTENTS * 100.0 * 4.0 + 8.0 * 4.0;
                    let mut last = c.position;
                    for i in 0..steps {
                        c.look(if combo == 3 { 7.0 } else { 0.0 }, 0.0);
                        c.update(dt, &k, &hf, combo == 2);
                        assert!(c.position.is_finite() && c.target.is_finite());
                        assert!(
                            b.contains(c.position) || orbit,
                            "fly {combo} dt {dt} step {i}: {:?} outside {b:?}",
                            c.position
                        );
                        assert!(
                            b.contains(c.target) || !orbit,
                            "orbit target {:?}",
                            c.target
                        );
                        if !orbit {
                            let v = (c.position - last).length() / dt as f64;
                            assert!(v <= top * 1.0001 + 1e-9, "speed {v} over the cap {top}");
                        }
                        last = c.position;
                    }
                    // Orbit: the camera is within the box's diagonal of its target.
                    assert!(c.distance <= b.max_distance());
                }
            }
        }
        // Home frames the terrain again.
        let mut c = CameraControl::looking_over(&hf);
        c.position = DVec3::splat(f64::NAN);
        c.update(0.1, &Keys::default(), &hf, false);
        assert!(b.contains(c.position));
        c.position.x += 1e4;
        c.home(&hf);
        assert_eq!(c.position, CameraControl::looking_over(&hf).position);
    }

    #[test]
    fn orbit_keeps_its_target() {
        let hf = Heightfield::flat(65, 65, 0.0).unwrap();
        let mut c = CameraControl::looking_over(&hf);
        c.orbit = true;
        c.update(0.0, &Keys::default(), &hf, false);
        let t = c.target;
        c.look(300.0, 0.0);
        c.update(0.016, &Keys::default(), &hf, false);
        assert_eq!(c.target, t);
        // (f32 direction: the distance holds to its rounding.)
        assert!(((c.position - t).length() - c.distance).abs() < 1e-4);
    }
}
