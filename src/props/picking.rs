//! Props in the terrain picker: one BLAS per prop type (its full mesh), instanced with
//! each prop's transform in the picker's TLAS, so a ray returns whatever is in front,
//! terrain or prop. Only the props of chunks near the eye are placed (a pick radius),
//! chunk by chunk, with one TLAS rebuild per change.

use super::field::PropField;
use super::mesh::prop_mesh;
use crate::picking::{InstanceId, PickTarget, PickerError, TerrainPicker};
use crate::spatial::bvh::{Blas, BuildParams, BvhError};
use glam::{DAffine3, DQuat, DVec3, Vec3};
use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

/// Which prop a picker instance is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PickedProp {
    /// Chunk (tile column, row).
    pub chunk: (u32, u32),
    /// Index in the chunk's instances.
    pub index: u32,
    /// Its type.
    pub kind: u16,
}

/// What one [`PropPicking::sync`] changed.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct PropPickStats {
    /// Chunks whose props were added to the picker.
    pub added_chunks: u32,
    /// Chunks whose props were taken out.
    pub removed_chunks: u32,
    /// Prop instances in the picker after the sync.
    pub instances: u32,
}

/// The props placed in a picker, by chunk.
pub struct PropPicking {
    /// Per type, the BLAS of its full mesh (local frame).
    blases: Vec<Arc<Blas>>,
    /// Chunk → its instances in the picker, and the chunk's generation it was placed
    /// from (a regenerated chunk is placed again).
    placed: BTreeMap<(u32, u32), (Vec<InstanceId>, u64)>,
    by_id: HashMap<InstanceId, PickedProp>,
}

/// The world transform of a prop: `translate(origin + pos) · rotate_y(yaw) · scale`.
pub fn prop_transform(terrain_origin: DVec3, pos: Vec3, yaw: f32, scale: f32) -> DAffine3 {
    DAffine3::from_scale_rotation_translation(
        DVec3::splat(scale as f64),
        DQuat::from_rotation_y(yaw as f64),
        terrain_origin + pos.as_dvec3(),
    )
}

impl PropPicking {
    /// BLASes for the field's types.
    pub fn new(field: &PropField) -> Result<Self, BvhError> {
        let blases = field
            .params()
            .types
            .iter()
            .map(|t| {
                Blas::build(&prop_mesh(t.shape, 0).triangles(), BuildParams::default())
                    .map(Arc::new)
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            blases,
            placed: BTreeMap::new(),
            by_id: HashMap::new(),
        })
    }

    /// Place the props of every held chunk within `radius` metres (x/z, to the chunk's
    /// square) of `eye` (terrain-local) and take out those of chunks beyond it, gone, or
    /// regenerated since: one TLAS rebuild when anything changed.
    pub fn sync(
        &mut self,
        field: &PropField,
        picker: &mut TerrainPicker,
        eye: Vec3,
        radius: f32,
    ) -> Result<PropPickStats, PickerError> {
        let mut st = PropPickStats::default();
        let want: BTreeMap<(u32, u32), u64> = field
            .chunks()
            .filter(|c| c.square_distance(eye) <= radius)
            .map(|c| ((c.tx, c.tz), c.generation()))
            .collect();
        let stale: Vec<(u32, u32)> = self
            .placed
            .iter()
            .filter(|(k, (_, g))| want.get(k) != Some(g))
            .map(|(k, _)| *k)
            .collect();
        let mut gone = Vec::new();
        for k in stale {
            if let Some((ids, _)) = self.placed.remove(&k) {
                for id in &ids {
                    self.by_id.remove(id);
                }
                gone.extend(ids);
                st.removed_chunks += 1;
            }
        }
        picker.remove_instances(&gone)?;
        let origin = field.terrain_origin();
        let mut items = Vec::new();
        let mut meta = Vec::new();
        for (&key, &generation) in &want {
            if self.placed.contains_key(&key) {
                continue;
            }
            let c = field.chunk(key.0, key.1).expect("wanted chunks are held");
            for (i, p) in c.instances.iter().enumerate() {
                let pos = c.origin + Vec3::from(p.pos);
                items.push((
                    self.blases[p.kind as usize].clone(),
                    prop_transform(origin, pos, p.yaw, p.scale),
                ));
                meta.push(PickedProp {
                    chunk: key,
                    index: i as u32,
                    kind: p.kind,
                });
            }
            self.placed.insert(key, (Vec::new(), generation));
            st.added_chunks += 1;
        }
        let ids = picker.add_instances(items)?;
        for (id, m) in ids.iter().zip(&meta) {
            self.by_id.insert(*id, *m);
            self.placed
                .get_mut(&m.chunk)
                .expect("placed above")
                .0
                .push(*id);
        }
        st.instances = self.by_id.len() as u32;
        Ok(st)
    }

    /// The prop a picker target is, if it is one of these.
    pub fn prop_of(&self, target: PickTarget) -> Option<PickedProp> {
        match target {
            PickTarget::Instance(id) => self.by_id.get(&id).copied(),
            PickTarget::Terrain { .. } => None,
        }
    }

    /// Prop instances placed in the picker.
    pub fn len(&self) -> usize {
        self.by_id.len()
    }
    /// Whether none are placed.
    pub fn is_empty(&self) -> bool {
        self.by_id.is_empty()
    }
}
