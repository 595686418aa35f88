//! Workloads shared by `terrane bench` and the criterion benches: deterministic camera
//! paths, the LOD benchmark with its brute-force baseline, the edit benchmark, the
//! picking benchmark, the props benchmark, the moving-sprites broadphase benchmark, the point-cloud
//! import benchmark, the tile-map benchmark and the streamed-terrain flight.

mod camera_path;
mod edit;
mod import;
mod lod;
#[cfg(feature = "peers")]
pub mod peers;
mod pick;
mod props;
mod sprites;
mod stats;
mod stream;
mod tiles;

pub use camera_path::flyover_path;
pub use edit::{run_edit_bench, EditBenchReport};
pub use import::{run_import_bench, ImportBenchReport, ImportRun};
pub use lod::{run_lod_bench, LodBenchConfig, LodBenchReport};
pub use pick::{pick_rays, run_pick_bench, PickBenchReport};
pub use props::{
    flight_views, herd_rays, knn_queries, props_field, run_props_bench, KdReport, KnnRates,
    LbvhReport, OctreeReport, PropsBenchConfig, PropsBenchError, PropsBenchReport,
};
pub use sprites::{run_sprites_bench, BackendReport, SpriteScene, SpritesBenchReport};
pub use stats::{median, percentile, percentile_sorted, Summary};
pub use stream::{
    flight_camera, rss_peak_bytes, run_stream_bench, CountSummary, PageTraffic, StreamBenchConfig,
    StreamBenchReport,
};
pub use tiles::{
    run_tiles_bench, tiles_bench_map, TilesBenchConfig, TilesBenchReport, TilesZoomRun,
};
