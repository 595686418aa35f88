//! Workloads shared by `terrane bench` and the criterion benches: deterministic camera
//! paths and the LOD benchmark with its brute-force baseline.

mod camera_path;
mod lod;
mod stats;

pub use camera_path::flyover_path;
pub use lod::{run_lod_bench, LodBenchConfig, LodBenchReport};
pub use stats::Summary;
