//! Mesh instances: a game's own meshes (rocks, buildings) under an affine transform,
//! picked through the same TLAS as the terrain chunks.

use super::picker::{Instance, InstanceId, PickerError, TerrainPicker};
use crate::spatial::bvh::Blas;
use glam::DAffine3;
use std::sync::Arc;

/// The inverse of `t`, when `t` is finite and safely invertible.
fn checked_inverse(t: &DAffine3) -> Result<DAffine3, PickerError> {
    let finite =
        t.matrix3.to_cols_array().iter().all(|v| v.is_finite()) && t.translation.is_finite();
    let det = t.matrix3.determinant();
    if !finite || !det.is_normal() {
        return Err(PickerError::Transform);
    }
    let inv = t.inverse();
    let ok =
        inv.matrix3.to_cols_array().iter().all(|v| v.is_finite()) && inv.translation.is_finite();
    ok.then_some(inv).ok_or(PickerError::Transform)
}

impl TerrainPicker {
    /// Place `mesh` (a BLAS over triangles in its own local frame; share one `Arc`
    /// between many instances) in the world with `world_from_local` (any invertible
    /// affine map: translation, rotation, scale, shear). Rebuilds the TLAS (cost grows
    /// with chunks + instances; not timed yet). Errors for an empty
    /// mesh or a non-finite or singular transform.
    pub fn add_instance(
        &mut self,
        mesh: Arc<Blas>,
        world_from_local: DAffine3,
    ) -> Result<InstanceId, PickerError> {
        if mesh.triangle_count() == 0 {
            return Err(PickerError::EmptyMesh);
        }
        let local_from_world = checked_inverse(&world_from_local)?;
        let id = InstanceId(self.take_instance_id()?);
        self.instances.push(Instance {
            id,
            blas: mesh,
            world_from_local,
            local_from_world,
        });
        self.rebuild_tlas();
        Ok(id)
    }

    /// [`TerrainPicker::add_instance`] for many meshes at once, with one TLAS rebuild
    /// (build it with [`Builder::Lbvh`](crate::spatial::bvh::Builder::Lbvh) through
    /// [`PickerParams::tlas_builder`](super::PickerParams::tlas_builder) when this runs
    /// often). Checks every item first: on an error nothing is added. Ids ascend in
    /// the items' order.
    pub fn add_instances(
        &mut self,
        items: impl IntoIterator<Item = (Arc<Blas>, DAffine3)>,
    ) -> Result<Vec<InstanceId>, PickerError> {
        let mut staged = Vec::new();
        for (mesh, world_from_local) in items {
            if mesh.triangle_count() == 0 {
                return Err(PickerError::EmptyMesh);
            }
            let local_from_world = checked_inverse(&world_from_local)?;
            staged.push((mesh, world_from_local, local_from_world));
        }
        if self.next_instance as u64 + staged.len() as u64 > u32::MAX as u64 {
            return Err(PickerError::TooManyInstances);
        }
        let mut ids = Vec::with_capacity(staged.len());
        for (blas, world_from_local, local_from_world) in staged {
            let id = InstanceId(self.take_instance_id()?);
            self.instances.push(Instance {
                id,
                blas,
                world_from_local,
                local_from_world,
            });
            ids.push(id);
        }
        if !ids.is_empty() {
            self.rebuild_tlas();
        }
        Ok(ids)
    }

    /// Remove many instances with one TLAS rebuild. Errors (removing nothing) when an
    /// id is unknown.
    pub fn remove_instances(&mut self, ids: &[InstanceId]) -> Result<(), PickerError> {
        let mut gone: Vec<InstanceId> = ids.to_vec();
        gone.sort_unstable();
        gone.dedup();
        for &id in &gone {
            self.instance_index(id)?;
        }
        if gone.is_empty() {
            return Ok(());
        }
        self.instances
            .retain(|i| gone.binary_search(&i.id).is_err());
        self.rebuild_tlas();
        Ok(())
    }

    /// Move an instance (rebuilds the TLAS). Errors for an unknown id or a bad
    /// transform.
    pub fn set_instance_transform(
        &mut self,
        id: InstanceId,
        world_from_local: DAffine3,
    ) -> Result<(), PickerError> {
        let local_from_world = checked_inverse(&world_from_local)?;
        let k = self.instance_index(id)?;
        let inst = &mut self.instances[k];
        inst.world_from_local = world_from_local;
        inst.local_from_world = local_from_world;
        self.rebuild_tlas();
        Ok(())
    }

    /// Remove an instance; its id is not reused.
    pub fn remove_instance(&mut self, id: InstanceId) -> Result<(), PickerError> {
        let k = self.instance_index(id)?;
        self.instances.remove(k);
        self.rebuild_tlas();
        Ok(())
    }

    /// Instance ids in the order they were added.
    pub fn instance_ids(&self) -> Vec<InstanceId> {
        self.instances.iter().map(|i| i.id).collect()
    }

    /// The transform of an instance.
    pub fn instance_transform(&self, id: InstanceId) -> Result<DAffine3, PickerError> {
        Ok(self.instances[self.instance_index(id)?].world_from_local)
    }

    fn instance_index(&self, id: InstanceId) -> Result<usize, PickerError> {
        // Ids ascend in insertion order and removal keeps the order.
        self.instances
            .binary_search_by_key(&id, |i| i.id)
            .map_err(|_| PickerError::UnknownInstance(id))
    }
}
