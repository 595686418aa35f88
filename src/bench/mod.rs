//! Workloads shared by `terrane bench` and the criterion benches: deterministic camera
//! paths, the LOD benchmark with its brute-force baseline, and the edit benchmark.

mod camera_path;
mod edit;
mod lod;
mod stats;

pub use camera_path::flyover_path;
pub use edit::{run_edit_bench, EditBenchReport};
pub use lod::{run_lod_bench, LodBenchConfig, LodBenchReport};
pub use stats::Summary;
