//! Generate a terrain, build its quadtree and select the nodes for one camera.
//! Run: `cargo run --release --example quickstart`

use glam::{DVec3, Vec3};
use terrane::heightfield::{GenerateParams, Heightfield};
use terrane::terrain::{LodSettings, Terrain};
use terrane::Camera;

fn main() {
    let hf = Heightfield::generate(&GenerateParams::new(1025, 1025, 7)).expect("valid parameters");
    println!("height range {:?}", hf.height_range());
    let terrain = Terrain::new(hf, 32).expect("valid leaf size");
    let cam = Camera::look_at(
        DVec3::new(512.0, 1200.0, -300.0),
        DVec3::new(512.0, 0.0, 512.0),
        Vec3::Y,
    );
    for settings in [LodSettings::default(), LodSettings::sse(1.0, 1024)] {
        let sel = terrain.select(&cam, &settings).expect("valid camera");
        let s = sel.stats;
        println!(
            "{}: {} nodes selected, {} visited, {} culled, {} triangles, max error {:.2} px",
            s.mode.name(),
            s.selected,
            s.visited,
            s.culled,
            s.triangles,
            s.max_pixel_error
        );
        for n in sel.nodes.iter().take(3) {
            println!(
                "  level {} at {:?} quadrants {:04b}",
                n.id.level, n.min_xz, n.quadrants
            );
        }
    }
}
