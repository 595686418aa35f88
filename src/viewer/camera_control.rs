//! Fly and orbit camera control: WASD (+ Q/E down/up, Shift faster), right-drag to
//! look, the wheel scales speed (fly) or distance (orbit). Fly speed grows with the
//! height above the ground; the camera stays above the terrain unless asked.

use crate::camera::Camera;
use crate::heightfield::Heightfield;
use glam::{DVec3, Vec3};
use winit::keyboard::KeyCode;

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
    was_orbit: bool,
}

impl CameraControl {
    /// Above the terrain's south edge, looking north over it.
    pub fn looking_over(hf: &Heightfield) -> Self {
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
        let f = 1.15f32.powf(lines);
        if self.orbit {
            self.distance = (self.distance / f as f64).clamp(2.0, 1e6);
        } else {
            self.speed = (self.speed * f).clamp(0.01, 100.0);
        }
    }

    /// Advance by `dt` seconds with the held keys.
    pub fn update(&mut self, dt: f32, keys: &Keys, hf: &Heightfield, underground: bool) {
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
        if self.orbit {
            dir += flat * (f as i32 - b as i32) as f32 + right * (r as i32 - l as i32) as f32;
            let speed = (self.distance as f32 * 0.8).max(5.0) * if keys.fast { 4.0 } else { 1.0 };
            self.target += (dir * speed * dt).as_dvec3();
            self.distance =
                (self.distance * (1.0 + (d as i32 - u as i32) as f64 * dt as f64)).clamp(2.0, 1e6);
            self.position = self.target - fwd.as_dvec3() * self.distance;
        } else {
            dir += fwd * (f as i32 - b as i32) as f32 + right * (r as i32 - l as i32) as f32;
            dir.y += (u as i32 - d as i32) as f32;
            // Speed grows with height above the ground: slow near it, fast high up.
            let above = (self.position.y - ground(self.position)).abs() as f32;
            let speed = (above * 1.2).max(8.0) * self.speed * if keys.fast { 4.0 } else { 1.0 };
            self.position += (dir.normalize_or_zero() * speed * dt).as_dvec3();
        }
        if !underground {
            let min = ground(self.position) + 2.0;
            if self.position.y < min {
                self.position.y = min;
            }
        }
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
        let hf = Heightfield::flat(65, 65, 10.0).unwrap();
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
