//! The viewer's props: the field of the terrain on screen (generated around the eye as
//! pages arrive, regenerated under brush strokes), its props in the picker near the
//! eye, the moving herd, the nearest props to the cursor, and the draw lists for the
//! props pass.

use super::camera_control::Ground as _;
use crate::camera::Camera;
use crate::debug::DebugLine;
use crate::heightfield::SampleRect;
use crate::math::{Aabb3, Containment, Frustum};
use crate::picking::{PickTarget, TerrainPicker};
use crate::props::{
    DrawInstance, Herd, PickedProp, PropDrawList, PropField, PropHit, PropParams, PropPicking,
    PropShape, PropType,
};
use crate::render::PropRenderer;
use crate::spatial::lod_band;
use crate::terrain::Terrain;
use crate::ui::{PanelState, PropFigures};
use glam::{Vec2, Vec3};
use std::time::Instant;

/// Props of chunks within this distance of the eye are in the picker, metres.
const PICK_RADIUS: f32 = 300.0;
/// Animals in the herd.
const HERD: usize = 20_000;

/// The type the herd is drawn as (the last list of the draw lists).
fn animal_type() -> PropType {
    PropType {
        name: "animal".into(),
        shape: PropShape::Animal,
        density: 0.0,
        spacing: 0.0,
        height: [f32::NEG_INFINITY, f32::INFINITY],
        slope: [0.0, 90.0],
        scale: [1.0, 1.0],
        lod: [60.0, 200.0, 500.0],
    }
}

pub(super) struct ViewerProps {
    field: PropField,
    picking: PropPicking,
    herd: Herd,
    /// This frame's draw lists (the field's types, then the herd).
    pub lists: PropDrawList,
    pub renderer: Option<PropRenderer>,
    pub figures: PropFigures,
    nearest: Vec<PropHit>,
    /// The animals near the eye this frame (reused).
    herd_ids: Vec<u32>,
    /// The density factor the field was made with.
    pub density: f32,
}

impl ViewerProps {
    /// Props for `t` at `density` × the default rules, and the herd (walking on the
    /// held chunks' ground, on any terrain).
    pub fn new(t: &Terrain, density: f32) -> Result<Self, String> {
        let field =
            PropField::new(PropParams::default().scaled(density), t).map_err(|e| e.to_string())?;
        let picking = PropPicking::new(&field).map_err(|e| e.to_string())?;
        let (ex, ez) = t.extent();
        let herd =
            Herd::new(HERD, Vec2::new(ex, ez), 7, |_, _| f32::NAN).map_err(|e| e.to_string())?;
        Ok(Self {
            field,
            picking,
            herd,
            lists: PropDrawList::default(),
            renderer: None,
            figures: PropFigures::default(),
            nearest: Vec::new(),
            herd_ids: Vec::new(),
            density,
        })
    }

    /// The types the props pass draws: the field's, then the herd's.
    pub fn draw_types(&self) -> Vec<PropType> {
        let mut v = self.field.params().types.clone();
        v.push(animal_type());
        v
    }

    /// A brush changed `rect`: its chunks are regenerated at the next step.
    pub fn edited(&mut self, rect: SampleRect) {
        self.field.edited(rect);
    }

    /// One frame: generate and drop chunks around the eye, place the nearby props in
    /// the picker, move the herd, cull for `cam`, find the props nearest `cursor`.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        t: &mut Terrain,
        picker: &mut TerrainPicker,
        cam: &Camera,
        cursor: Option<Vec3>,
        dt: f32,
        panel: &PanelState,
    ) -> Result<(), String> {
        let o = t.origin();
        let eye = cam.local_position(o);
        let mut f = PropFigures {
            update: self.field.update(t, eye).map_err(|e| e.to_string())?,
            ..Default::default()
        };
        f.pick_instances = self
            .picking
            .sync(&self.field, picker, eye, PICK_RADIUS)
            .map_err(|e| e.to_string())?
            .instances;
        let frustum = Frustum::from_view_projection(cam.view_projection(o));
        f.cull = self.field.cull(&frustum, eye, &mut self.lists);
        // The herd: moved, its LBVH rebuilt, the animals near the eye found through it.
        let mut herd_lists: [Vec<DrawInstance>; 3] = Default::default();
        if panel.herd {
            let herd = &mut self.herd;
            let field = &self.field;
            let st = herd
                .step(dt.min(0.25), |x, z| {
                    field.height_at(x, z).unwrap_or(f32::NAN)
                })
                .map_err(|e| e.to_string())?;
            f.herd = Some(st);
            let a = animal_type();
            let bands = a.lod_bands_sq();
            let r = a.lod[2];
            let around = Aabb3::new(eye - Vec3::splat(r), eye + Vec3::splat(r));
            herd.bvh().in_box(&around, &mut self.herd_ids);
            for &id in &self.herd_ids {
                let b = &herd.boxes()[id as usize];
                if frustum.classify(b) == Containment::Outside {
                    continue;
                }
                let band = lod_band((b.center() - eye).length_squared(), &bands);
                if band < 3 {
                    herd_lists[band].push(DrawInstance {
                        pos: herd.positions()[id as usize].to_array(),
                        yaw: herd.yaw(id as usize),
                        scale: 1.0,
                    });
                    f.herd_drawn += 1;
                }
            }
        }
        self.lists.lists.push(herd_lists);
        // The props nearest the cursor's ground point.
        self.nearest.clear();
        if let (true, Some(c)) = (panel.nearest, cursor) {
            let t0 = Instant::now();
            self.field.nearest(c, 8, &mut self.nearest);
            f.nearest_us = t0.elapsed().as_secs_f64() * 1e6;
            f.nearest = self.nearest.len();
        }
        f.chunks = self.field.chunks().count() as u32;
        f.instances = self.field.instance_count();
        f.bytes = self.field.memory_bytes();
        self.figures = f;
        Ok(())
    }

    /// Yellow rings around the props nearest the cursor.
    pub fn lines(&self, out: &mut Vec<DebugLine>) {
        for h in &self.nearest {
            let c = h.pos + Vec3::Y * 0.2;
            let n = 16;
            for k in 0..n {
                let a = |k: u32| {
                    let t = k as f32 / n as f32 * std::f32::consts::TAU;
                    c + Vec3::new(t.cos(), 0.0, t.sin()) * 1.8
                };
                out.push(DebugLine {
                    a: a(k),
                    b: a(k + 1),
                    color: [1.0, 0.9, 0.1, 1.0],
                });
            }
        }
    }

    /// The prop a pick hit, if it hit one.
    pub fn picked(&self, target: PickTarget) -> Option<(PickedProp, &str)> {
        let p = self.picking.prop_of(target)?;
        let name = self
            .field
            .params()
            .types
            .get(p.kind as usize)?
            .name
            .as_str();
        Some((p, name))
    }

    /// Take the props out of the picker (props turned off).
    pub fn leave(&mut self, picker: &mut TerrainPicker) {
        let _ = self
            .picking
            .sync(&self.field, picker, Vec3::splat(f32::INFINITY), 0.0);
    }
}
