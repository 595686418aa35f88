//! Picking with a mesh instance: a game places a prop (a BLAS over its triangles,
//! shared between instances) on the terrain, then casts rays from the cursor. A ray
//! aimed at the prop hits the prop, one aimed beside it hits the ground, and moving the
//! instance moves the hit.
//!
//! Run: `cargo run --release --example pick_mesh` (CI runs it; it fails when a check
//! fails).

use glam::{DAffine3, DVec3, Vec3};
use std::sync::Arc;
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::picking::{PickTarget, PickerParams, TerrainPicker, WorldRay};
use terrane::spatial::bvh::{Blas, BuildParams};

/// A unit cube's 12 triangles, centred at the origin.
fn cube() -> Vec<[Vec3; 3]> {
    let v = |x: f32, y: f32, z: f32| Vec3::new(x - 0.5, y - 0.5, z - 0.5);
    let quads = [
        [v(0., 0., 0.), v(1., 0., 0.), v(1., 1., 0.), v(0., 1., 0.)],
        [v(0., 0., 1.), v(0., 1., 1.), v(1., 1., 1.), v(1., 0., 1.)],
        [v(0., 0., 0.), v(0., 1., 0.), v(0., 1., 1.), v(0., 0., 1.)],
        [v(1., 0., 0.), v(1., 0., 1.), v(1., 1., 1.), v(1., 1., 0.)],
        [v(0., 1., 0.), v(1., 1., 0.), v(1., 1., 1.), v(0., 1., 1.)],
        [v(0., 0., 0.), v(0., 0., 1.), v(1., 0., 1.), v(1., 0., 0.)],
    ];
    quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect()
}

fn down(x: f64, z: f64) -> WorldRay {
    WorldRay {
        origin: DVec3::new(x, 5000.0, z),
        dir: Vec3::NEG_Y,
        t_max: f32::INFINITY,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let hf = Heightfield::generate(&GenerateParams::new(257, 257, 11))?;
    let mut picker = TerrainPicker::new(&hf, PickerParams::default())?;
    let mesh = Arc::new(Blas::build(&cube(), BuildParams::default())?);
    // A 20 m crate standing on the ground at (100, 140).
    let (x, z) = (100.0, 140.0);
    let ground = hf.height_at_world(x, z);
    let place = |x: f64, z: f64, y: f64| {
        DAffine3::from_scale_rotation_translation(
            DVec3::splat(20.0),
            glam::DQuat::IDENTITY,
            DVec3::new(x, y + 10.0, z),
        )
    };
    let id = picker.add_instance(mesh, place(x, z, ground))?;

    let on_crate = picker
        .closest_hit(&down(x, z))?
        .ok_or("the ray missed everything")?;
    if on_crate.target != PickTarget::Instance(id)
        || (on_crate.position.y - (ground + 20.0)).abs() > 1e-3
    {
        return Err(format!("expected the crate's top, got {on_crate:?}").into());
    }
    let beside = picker
        .closest_hit(&down(x + 40.0, z))?
        .ok_or("missed the ground")?;
    if !matches!(beside.target, PickTarget::Terrain { .. }) {
        return Err(format!("expected the ground beside the crate, got {beside:?}").into());
    }
    // Move the crate 40 m east: the same ray now hits it there, and the ground here.
    let ground2 = hf.height_at_world(x + 40.0, z);
    picker.set_instance_transform(id, place(x + 40.0, z, ground2))?;
    let moved = picker.closest_hit(&down(x + 40.0, z))?.ok_or("missed")?;
    let old = picker.closest_hit(&down(x, z))?.ok_or("missed")?;
    if moved.target != PickTarget::Instance(id) || !matches!(old.target, PickTarget::Terrain { .. })
    {
        return Err(format!("after the move: {moved:?}, {old:?}").into());
    }
    picker.validate()?;
    println!(
        "crate top at {:.2} m, ground beside it at {:.2} m; after the move the crate is hit at x = {:.1}",
        on_crate.position.y, beside.position.y, moved.position.x
    );
    Ok(())
}
