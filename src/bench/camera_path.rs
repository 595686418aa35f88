use crate::heightfield::Heightfield;
use crate::rng::SplitMix64;
use crate::Camera;
use glam::{DVec3, UVec2};

/// A deterministic flyover for benchmarks: six straight passes across the terrain at
/// three altitudes (20 m, 200 m and 2000 m above the ground under the camera), each
/// altitude once looking at the horizon (pitch −6°) and once straight down (−89°).
/// Headings differ per pass (golden-angle steps, jittered by `seed`). `frames` cameras
/// in total, `viewport` pixels, vertical field of view `fov_y` radians, far plane
/// `far` metres.
pub fn flyover_path(
    hf: &Heightfield,
    frames: usize,
    viewport: UVec2,
    fov_y: f32,
    far: f32,
    seed: u64,
) -> Vec<Camera> {
    let mut rng = SplitMix64::new(seed);
    let (ex, ez) = hf.extent();
    let (ex, ez) = (ex as f64, ez as f64);
    let centre = hf.origin() + DVec3::new(ex / 2.0, 0.0, ez / 2.0);
    const PASSES: usize = 6;
    let altitudes = [20.0, 200.0, 2000.0];
    let headings: Vec<f64> = (0..PASSES)
        .map(|p| p as f64 * 2.399_963 + rng.range_f64(-0.2, 0.2))
        .collect();
    (0..frames)
        .map(|i| {
            let pass = i * PASSES / frames.max(1);
            let start = pass * frames / PASSES;
            let end = ((pass + 1) * frames / PASSES).max(start + 1);
            let t = (i - start) as f64 / (end - start) as f64; // 0..1 along the pass
            let h = headings[pass];
            let dir = DVec3::new(h.sin(), 0.0, -h.cos());
            let half = 0.45 * ex.min(ez);
            let mut pos = centre + dir * (-half + 2.0 * half * t);
            pos.y = hf.height_at_world(pos.x, pos.z) + altitudes[pass / 2];
            let pitch: f32 = if pass.is_multiple_of(2) {
                (-6f32).to_radians()
            } else {
                (-89f32).to_radians()
            };
            let yaw = -(h as f32); // yaw 0 looks along -Z; dir(h) = (sin h, 0, -cos h)
            let mut c = Camera::from_yaw_pitch(pos, yaw, pitch);
            c.viewport = viewport;
            c.fov_y = fov_y;
            c.far = far;
            c
        })
        .collect()
}
