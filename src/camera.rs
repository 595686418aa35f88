//! A perspective camera: world position in f64, orientation, vertical field of view,
//! viewport in pixels and near/far planes.

use glam::{DVec3, Mat4, Quat, UVec2, Vec3};

/// A perspective camera.
///
/// The camera looks along its local **-Z** axis with local **+Y** up (right-handed, the
/// same convention as glam's `look_to_rh`). Its position is stored in f64 so that a
/// camera 10⁶ m from the world origin still produces exact terrain-local matrices: the
/// view matrix is always built relative to a given origin (usually the terrain's).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// World position in metres.
    pub position: DVec3,
    /// Rotation from camera space to world space.
    pub orientation: Quat,
    /// Vertical field of view in radians (0 < fov < π).
    pub fov_y: f32,
    /// Viewport size in pixels (width, height); used for the aspect ratio and for
    /// projecting geometric error to pixels.
    pub viewport: UVec2,
    /// Near plane distance in metres (> 0).
    pub near: f32,
    /// Far plane distance in metres (> near).
    pub far: f32,
}

impl Default for Camera {
    /// At the origin looking along -Z, 60° vertical FOV, 1920×1080, near 0.5 m, far 20 km.
    fn default() -> Self {
        Self {
            position: DVec3::ZERO,
            orientation: Quat::IDENTITY,
            fov_y: 60f32.to_radians(),
            viewport: UVec2::new(1920, 1080),
            near: 0.5,
            far: 20_000.0,
        }
    }
}

impl Camera {
    /// A camera at `position` looking towards `target` with the given `up` hint.
    /// When `target - position` is parallel to `up`, another up vector is chosen.
    pub fn look_at(position: DVec3, target: DVec3, up: Vec3) -> Self {
        let fwd = (target - position).as_vec3().normalize_or(Vec3::NEG_Z);
        Self::default().with_pose(position, fwd, up)
    }

    /// A camera at `position` with `yaw` (radians about +Y, 0 looks along -Z) and `pitch`
    /// (radians, positive looks up).
    pub fn from_yaw_pitch(position: DVec3, yaw: f32, pitch: f32) -> Self {
        Self {
            position,
            orientation: Quat::from_rotation_y(yaw) * Quat::from_rotation_x(pitch),
            ..Self::default()
        }
    }

    /// Set position and orientation from a forward direction and an up hint.
    pub fn with_pose(mut self, position: DVec3, forward: Vec3, up: Vec3) -> Self {
        let f = forward.normalize_or(Vec3::NEG_Z);
        let mut u = up.normalize_or(Vec3::Y);
        if f.cross(u).length_squared() < 1e-8 {
            u = if f.y.abs() < 0.9 {
                Vec3::Y
            } else {
                Vec3::NEG_Z
            };
        }
        let view = Mat4::look_to_rh(Vec3::ZERO, f, u);
        self.position = position;
        self.orientation = Quat::from_mat4(&view.inverse());
        self
    }

    /// Unit forward direction (world space).
    pub fn forward(&self) -> Vec3 {
        self.orientation * Vec3::NEG_Z
    }

    /// Unit up direction (world space).
    pub fn up(&self) -> Vec3 {
        self.orientation * Vec3::Y
    }

    /// Width / height of the viewport (1 when the viewport is degenerate).
    pub fn aspect(&self) -> f32 {
        if self.viewport.x == 0 || self.viewport.y == 0 {
            1.0
        } else {
            self.viewport.x as f32 / self.viewport.y as f32
        }
    }

    /// Camera position relative to `origin`, in f32 (computed in f64 first).
    pub fn local_position(&self, origin: DVec3) -> Vec3 {
        (self.position - origin).as_vec3()
    }

    /// View matrix in coordinates relative to `origin` (world → camera).
    pub fn view(&self, origin: DVec3) -> Mat4 {
        Mat4::look_to_rh(self.local_position(origin), self.forward(), self.up())
    }

    /// Projection matrix (camera → clip, wgpu depth range 0..1).
    pub fn projection(&self) -> Mat4 {
        Mat4::perspective_rh(self.fov_y, self.aspect(), self.near, self.far)
    }

    /// View-projection in coordinates relative to `origin`.
    pub fn view_projection(&self, origin: DVec3) -> Mat4 {
        self.projection() * self.view(origin)
    }

    /// Unit world direction of the ray through pixel `(px, py)` (pixels from the
    /// viewport's top-left corner; pixel centres at +0.5). The ray starts at `position`.
    pub fn pixel_ray(&self, px: f32, py: f32) -> Vec3 {
        let v = self.viewport.max(glam::UVec2::ONE).as_vec2();
        let ndc_x = 2.0 * px / v.x - 1.0;
        let ndc_y = 1.0 - 2.0 * py / v.y;
        let t = (self.fov_y * 0.5).tan();
        let local = Vec3::new(ndc_x * t * self.aspect(), ndc_y * t, -1.0);
        (self.orientation * local).normalize()
    }

    /// Pixels per metre of error at 1 m distance: `H / (2 tan(fov/2))`. A geometric error
    /// ε at distance d projects to `ε · pixel_scale() / d` pixels.
    pub fn pixel_scale(&self) -> f32 {
        self.viewport.y as f32 / (2.0 * (self.fov_y * 0.5).tan())
    }

    /// Check the camera's numbers: finite position, unit orientation, 0 < fov < π,
    /// non-zero viewport, 0 < near < far, all finite.
    pub fn validate(&self) -> Result<(), CameraError> {
        if !self.position.is_finite() || !self.orientation.is_finite() {
            return Err(CameraError::NonFinite);
        }
        if (self.orientation.length() - 1.0).abs() > 1e-3 {
            return Err(CameraError::Orientation);
        }
        if !(self.fov_y > 0.0 && self.fov_y < std::f32::consts::PI) {
            return Err(CameraError::FieldOfView(self.fov_y));
        }
        if self.viewport.x == 0 || self.viewport.y == 0 {
            return Err(CameraError::Viewport(self.viewport.x, self.viewport.y));
        }
        if !(self.near > 0.0 && self.far > self.near && self.far.is_finite()) {
            return Err(CameraError::DepthRange(self.near, self.far));
        }
        Ok(())
    }
}

/// Why a [`Camera`] cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// Position or orientation has a NaN or infinite component.
    #[error("camera position or orientation is not finite")]
    NonFinite,
    /// The orientation is not a unit quaternion.
    #[error("camera orientation is not a unit quaternion")]
    Orientation,
    /// Vertical field of view outside (0, π) radians.
    #[error("vertical field of view {0} rad is outside (0, pi)")]
    FieldOfView(f32),
    /// Viewport with a zero dimension.
    #[error("viewport {0}x{1} has a zero dimension")]
    Viewport(u32, u32),
    /// Near/far planes not `0 < near < far < inf`.
    #[error("near {0} / far {1} must satisfy 0 < near < far < inf")]
    DepthRange(f32, f32),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixel_rays_match_the_projection() {
        let mut c = Camera::from_yaw_pitch(DVec3::new(10.0, 20.0, 30.0), 0.7, -0.4);
        c.viewport = glam::UVec2::new(640, 360);
        let centre = c.pixel_ray(320.0, 180.0);
        assert!((centre - c.forward()).length() < 1e-6);
        // A point along any pixel's ray projects back onto that pixel.
        let vp = c.view_projection(DVec3::ZERO);
        for (px, py) in [(0.0, 0.0), (639.0, 10.0), (100.5, 359.0), (320.0, 90.0)] {
            let p = c.position.as_vec3() + c.pixel_ray(px, py) * 50.0;
            let ndc = vp.project_point3(p);
            let back = ((ndc.x + 1.0) * 0.5 * 640.0, (1.0 - ndc.y) * 0.5 * 360.0);
            assert!(
                (back.0 - px).abs() < 1e-2 && (back.1 - py).abs() < 1e-2,
                "{back:?} vs {px},{py}"
            );
        }
    }
}
