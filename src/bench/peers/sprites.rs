//! The broadphase peers on the `bench sprites` workload: broccoli 6.3, rstar 0.14 and
//! parry2d 0.31's BVH, each following the moving boxes the way its docs recommend (the
//! doc comment of each says how), next to Terrane's two broadphases. Every `frame` takes
//! the scene as it is now and returns the number of overlapping pairs.

use crate::bench::SpriteScene;
use crate::physics2d::{
    Broadphase, Handle, HashParams, LooseQuadtree, QuadtreeParams, SpatialHash,
};
use glam::Vec2;

/// One of Terrane's broadphases with the scene's boxes inserted once and updated in
/// place every frame.
pub struct TerraneBroadphase<B: Broadphase> {
    bp: B,
    handles: Vec<Handle>,
    out: Vec<(Handle, Handle)>,
}

impl TerraneBroadphase<SpatialHash> {
    /// The spatial hash with its default parameters (cell size 4).
    pub fn hash(scene: &SpriteScene) -> Self {
        Self::new(
            SpatialHash::new(HashParams::default()).expect("default params"),
            scene,
        )
    }
}

impl TerraneBroadphase<LooseQuadtree> {
    /// The loose quadtree over the scene's square (loose factor 2).
    pub fn quadtree(scene: &SpriteScene) -> Self {
        let bp = LooseQuadtree::new(QuadtreeParams {
            root_center: Vec2::splat(scene.side * 0.5),
            root_half: (scene.side * 0.5).max(1.0).log2().ceil().exp2(),
            ..QuadtreeParams::default()
        })
        .expect("finite params");
        Self::new(bp, scene)
    }
}

impl<B: Broadphase> TerraneBroadphase<B> {
    /// Insert the scene's boxes into `bp`.
    pub fn new(mut bp: B, scene: &SpriteScene) -> Self {
        let handles = (0..scene.centers.len())
            .map(|i| bp.insert(scene.aabb(i)).expect("finite boxes"))
            .collect();
        Self {
            bp,
            handles,
            out: Vec::new(),
        }
    }

    /// Update every box, then find all pairs.
    pub fn frame(&mut self, scene: &SpriteScene) -> u64 {
        for (i, &h) in self.handles.iter().enumerate() {
            self.bp.update(h, scene.aabb(i)).expect("live handle");
        }
        self.bp.pairs(&mut self.out);
        self.out.len() as u64
    }
}

/// broccoli: its tree rebuilt from the boxes every frame (`Tree::new`, then
/// `find_colliding_pairs`), the way its docs follow moving objects.
pub struct Broccoli {
    ids: Vec<u32>,
}

impl Broccoli {
    /// For `count` boxes.
    pub fn new(count: usize) -> Self {
        Self {
            ids: (0..count as u32).collect(),
        }
    }

    /// Rebuild and count pairs.
    pub fn frame(&mut self, scene: &SpriteScene) -> u64 {
        let mut items: Vec<(broccoli::axgeom::Rect<f32>, &mut u32)> = self
            .ids
            .iter_mut()
            .enumerate()
            .map(|(i, id)| {
                let a = scene.aabb(i);
                (
                    broccoli::axgeom::rect(a.min.x, a.max.x, a.min.y, a.max.y),
                    id,
                )
            })
            .collect();
        let mut tree = broccoli::Tree::new(&mut items);
        let mut n = 0u64;
        tree.find_colliding_pairs(|_, _| n += 1);
        n
    }
}

/// rstar: `RTree::bulk_load` every frame (its fastest way to follow boxes that all
/// move), then the tree against itself (`intersection_candidates_with_other_tree`),
/// each unordered pair counted once.
pub struct Rstar;

impl Rstar {
    /// Rebuild and count pairs.
    pub fn frame(&mut self, scene: &SpriteScene) -> u64 {
        use rstar::primitives::{GeomWithData, Rectangle};
        let items: Vec<GeomWithData<Rectangle<[f32; 2]>, u32>> = (0..scene.centers.len())
            .map(|i| {
                let a = scene.aabb(i);
                GeomWithData::new(
                    Rectangle::from_corners([a.min.x, a.min.y], [a.max.x, a.max.y]),
                    i as u32,
                )
            })
            .collect();
        let tree = rstar::RTree::bulk_load(items);
        tree.intersection_candidates_with_other_tree(&tree)
            .filter(|(a, b)| a.data < b.data)
            .count() as u64
    }
}

/// parry2d's `Bvh`, kept across frames and followed as rapier's broad phase does:
/// `insert_or_update_partially` for every box, `refit`, `optimize_incremental`, then the
/// self-traversal `traverse_bvtt_single_tree`.
pub struct Parry2d {
    bvh: parry2d::partitioning::Bvh,
    ws: parry2d::partitioning::BvhWorkspace,
}

impl Parry2d {
    fn aabb(scene: &SpriteScene, i: usize) -> parry2d::bounding_volume::Aabb {
        use parry2d::math::Vector;
        let a = scene.aabb(i);
        parry2d::bounding_volume::Aabb::new(
            Vector::new(a.min.x, a.min.y),
            Vector::new(a.max.x, a.max.y),
        )
    }

    /// Built from the scene's boxes (`Bvh::from_leaves`).
    pub fn new(scene: &SpriteScene) -> Self {
        let boxes: Vec<_> = (0..scene.centers.len())
            .map(|i| Self::aabb(scene, i))
            .collect();
        Self {
            bvh: parry2d::partitioning::Bvh::from_leaves(Default::default(), &boxes),
            ws: Default::default(),
        }
    }

    /// Update, refit, re-optimise and count pairs.
    pub fn frame(&mut self, scene: &SpriteScene) -> u64 {
        for i in 0..scene.centers.len() {
            self.bvh
                .insert_or_update_partially(Self::aabb(scene, i), i as u32, 0.0);
        }
        self.bvh.refit(&mut self.ws);
        self.bvh.optimize_incremental(&mut self.ws);
        let mut n = 0u64;
        self.bvh
            .traverse_bvtt_single_tree::<false>(&mut self.ws, &mut |_, _| n += 1);
        n
    }
}
