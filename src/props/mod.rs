//! Props on the terrain: trees, rocks and bushes placed by rules, stored per terrain
//! chunk, culled by a loose octree per chunk and type.
//!
//! * [`PropParams`] / [`PropType`]: the seed and, per type, its mesh ([`PropShape`]),
//!   density, spacing, height and slope ranges, scale range and LOD distances.
//! * Placement (`scatter`): seeded Poisson-disc sets (dart throwing with priorities),
//!   local, so a chunk depends only on the seed, the rules and its own ground; the same
//!   for any thread count, any tiling and in memory or streamed.
//! * [`PropField`]: the chunks of one [`Terrain`](crate::terrain::Terrain). A chunk is
//!   a level-0 tile; it is generated when its pages are resident
//!   ([`PropField::update`], within a radius of the eye, a budget of chunks per frame)
//!   and dropped with them, so a terrain of any size carries props in bounded memory,
//!   and nothing is stored. [`PropField::edited`] after a brush regenerates the chunks
//!   under it, so the props there sit on the new ground.
//! * [`PropField::cull`]: per chunk and type, the octree's frustum cull with
//!   hierarchical accept and distance LOD; out come [`DrawInstance`] lists per
//!   (type, LOD), ready to upload.
//!
//! * [`prop_mesh`]: the procedural meshes (two levels of detail per shape, then a
//!   billboard), for the renderer and for picking.
//! * [`PropPicking`]: props in the terrain picker's TLAS (one BLAS per type, an
//!   instance per prop near the eye), so a click returns terrain or prop.
//! * [`PropField::nearest`]: the props nearest a point (the cursor), exact, through a
//!   k-d tree per chunk.
//! * [`Herd`]: props that move (animals wandering on the ground), with a
//!   [`BoxBvh`](crate::spatial::bvh::BoxBvh) over their boxes rebuilt every step by the
//!   linear builder.
//!
//! Units: metres, degrees, instances per hectare; positions terrain-local (relative to
//! the terrain origin) unless said.

mod field;
mod ground;
mod herd;
mod mesh;
mod picking;
mod scatter;
mod types;

pub use field::{
    DrawInstance, PropChunk, PropCullStats, PropDrawList, PropField, PropHit, PropUpdateStats,
};
pub use herd::{Herd, HerdStats};
pub use mesh::{billboard_color, billboard_outline, prop_mesh, PropMesh, MESH_LODS};
pub use picking::{prop_transform, PickedProp, PropPickStats, PropPicking};
pub use types::{PropError, PropInstance, PropParams, PropShape, PropType};
