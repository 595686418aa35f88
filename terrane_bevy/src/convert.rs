//! Bevy (glam 0.32) ↔ Terrane (glam 0.30) values: both are plain f32/f64 arrays.

use bevy::math::{Quat, Vec3};
use terrane::terrain::draw::DrawGlobals;

/// Terrane's `Vec3` from Bevy's.
pub fn vec3_to_t(v: Vec3) -> glam::Vec3 {
    glam::Vec3::from_array(v.to_array())
}

/// Bevy's `Vec3` from Terrane's.
pub fn vec3_from_t(v: glam::Vec3) -> Vec3 {
    Vec3::from_array(v.to_array())
}

/// Terrane's `Quat` from Bevy's.
pub fn quat_to_t(q: Quat) -> glam::Quat {
    glam::Quat::from_array(q.to_array())
}

/// Size check of the shared uniform (the WGSL struct is 160 bytes).
const _: () = assert!(std::mem::size_of::<DrawGlobals>() == 160);
