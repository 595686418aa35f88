//! The 2D world: tile merging against the per-tile solids, determinism (bit for bit,
//! and the same on both broadphases), no tunnelling through one-tile walls, resting
//! contact, events, layers, and bad input.

use glam::Vec2;
use terrane::physics2d::{
    BodyDesc, BodyKind, Broadphase, Collider, ContactEvent, HashParams, LooseQuadtree,
    QuadtreeParams, Shape, SpatialHash, TileGrid, World, WorldError, WorldParams,
};
use terrane::rng::SplitMix64;

fn hash_world() -> World<SpatialHash> {
    World::new(
        WorldParams::default(),
        SpatialHash::new(HashParams {
            cell_size: 2.0,
            ..Default::default()
        })
        .unwrap(),
    )
    .unwrap()
}

/// A closed box of solid tiles with some solid blocks inside.
fn arena(rng: &mut SplitMix64, w: u32, h: u32) -> TileGrid {
    let mut g = TileGrid::new(w, h, 1.0, Vec2::ZERO);
    for x in 0..w {
        g.set(x, 0, true);
        g.set(x, h - 1, true);
    }
    for y in 0..h {
        g.set(0, y, true);
        g.set(w - 1, y, true);
    }
    for _ in 0..(w * h / 40) {
        g.set(rng.range_u32(2, w - 3), rng.range_u32(2, h - 3), true);
    }
    g
}

#[test]
fn merged_tiles_cover_exactly_the_solids() {
    let mut rng = SplitMix64::new(1);
    for (w, h, p) in [
        (1, 1, 1.0),
        (7, 3, 0.5),
        (40, 25, 0.3),
        (64, 64, 0.8),
        (33, 17, 0.05),
    ] {
        let mut g = TileGrid::new(w, h, 0.5, Vec2::new(-3.0, 2.0));
        for y in 0..h {
            for x in 0..w {
                g.set(x, y, rng.next_f64() < p);
            }
        }
        let rects = g.merged();
        let mut cover = vec![0u32; (w * h) as usize];
        for r in &rects {
            assert!(r.x0 < r.x1 && r.y0 < r.y1 && r.x1 <= w && r.y1 <= h);
            for y in r.y0..r.y1 {
                for x in r.x0..r.x1 {
                    cover[(y * w + x) as usize] += 1;
                }
            }
        }
        for y in 0..h {
            for x in 0..w {
                assert_eq!(
                    cover[(y * w + x) as usize],
                    g.is_solid(x, y) as u32,
                    "tile ({x}, {y})"
                );
            }
        }
        // Merging helps: a full row is one rectangle.
        if p >= 0.8 && w * h >= 16 {
            assert!(rects.len() < (w * h) as usize / 2);
        }
    }
    let mut full = TileGrid::new(10, 4, 1.0, Vec2::ZERO);
    full.solid.iter_mut().for_each(|s| *s = true);
    assert_eq!(full.merged().len(), 1);
}

fn populate<B: Broadphase>(world: &mut World<B>, seed: u64) {
    let mut rng = SplitMix64::new(seed);
    world.set_tiles(arena(&mut rng, 40, 30)).unwrap();
    for i in 0..150 {
        let shape = if i % 3 == 0 {
            Shape::Circle {
                radius: rng.range_f32(0.2, 0.6),
            }
        } else {
            Shape::Aabb {
                half: Vec2::new(rng.range_f32(0.2, 0.7), rng.range_f32(0.2, 0.7)),
            }
        };
        let mut d = BodyDesc::dynamic(
            shape,
            Vec2::new(rng.range_f32(3.0, 37.0), rng.range_f32(3.0, 27.0)),
        );
        d.velocity = Vec2::new(rng.range_f32(-8.0, 8.0), rng.range_f32(-8.0, 8.0));
        d.restitution = rng.range_f32(0.0, 0.8);
        d.friction = rng.range_f32(0.0, 1.0);
        if i % 25 == 0 {
            d.kind = BodyKind::Kinematic;
        }
        world.add_body(d).unwrap();
    }
}

#[test]
fn steps_are_deterministic_and_backend_independent() {
    let run_hash = || {
        let mut w = hash_world();
        populate(&mut w, 7);
        let mut hashes = Vec::new();
        for _ in 0..300 {
            w.step(1.0 / 60.0).unwrap();
            hashes.push(w.state_hash());
        }
        (hashes, w.events().to_vec())
    };
    let (a, ea) = run_hash();
    let (b, eb) = run_hash();
    assert_eq!(a, b);
    assert_eq!(ea, eb);
    // The quadtree finds the same pair set; contacts are resolved in sorted order, so
    // the simulation is the same bit for bit.
    let mut q = World::new(
        WorldParams::default(),
        LooseQuadtree::new(QuadtreeParams::default()).unwrap(),
    )
    .unwrap();
    populate(&mut q, 7);
    let mut c = Vec::new();
    for _ in 0..300 {
        q.step(1.0 / 60.0).unwrap();
        c.push(q.state_hash());
    }
    assert_eq!(a, c);
    q.broadphase().validate().unwrap();
}

#[test]
fn fast_bodies_do_not_tunnel_through_one_tile_walls() {
    for (tile, half, speed_tiles) in [
        (1.0f32, 0.2f32, 1.0f32),
        (1.0, 0.45, 1.0),
        (0.5, 0.1, 1.0),
        (2.0, 0.9, 0.99),
        (1.0, 0.05, 1.0),
    ] {
        for dir in [1.0f32, -1.0] {
            let mut w = World::new(
                WorldParams {
                    gravity: Vec2::ZERO,
                    ..Default::default()
                },
                SpatialHash::new(HashParams::default()).unwrap(),
            )
            .unwrap();
            // A one-tile wall at column 10.
            let mut g = TileGrid::new(21, 3, tile, Vec2::ZERO);
            for y in 0..3 {
                g.set(10, y, true);
            }
            w.set_tiles(g).unwrap();
            let start = if dir > 0.0 { 5.5 } else { 15.5 } * tile;
            let dt = 1.0 / 60.0;
            let mut d = BodyDesc::dynamic(
                Shape::Aabb {
                    half: Vec2::splat(half * tile),
                },
                Vec2::new(start, 1.5 * tile),
            );
            d.velocity = Vec2::new(dir * speed_tiles * tile / dt, 0.0);
            let b = w.add_body(d).unwrap();
            let mut c = BodyDesc::dynamic(
                Shape::Circle {
                    radius: half * tile,
                },
                Vec2::new(start, 0.8 * tile),
            );
            c.velocity = d.velocity;
            let cb = w.add_body(c).unwrap();
            for _ in 0..30 {
                w.step(dt).unwrap();
            }
            for h in [b, cb] {
                let x = w.body(h).unwrap().position().x;
                let near = if dir > 0.0 {
                    x < 10.0 * tile
                } else {
                    x > 11.0 * tile
                };
                assert!(near, "tile {tile} half {half} dir {dir}: body at {x}");
            }
        }
    }
}

#[test]
fn boxes_come_to_rest_on_the_floor_with_events() {
    let mut w = hash_world();
    let mut g = TileGrid::new(20, 5, 1.0, Vec2::ZERO);
    for x in 0..20 {
        g.set(x, 0, true);
    }
    w.set_tiles(g).unwrap();
    let b = w
        .add_body(BodyDesc::dynamic(
            Shape::Aabb {
                half: Vec2::splat(0.5),
            },
            Vec2::new(5.3, 4.0),
        ))
        .unwrap();
    let mut began = false;
    for _ in 0..240 {
        w.step(1.0 / 60.0).unwrap();
        began |= w
            .events()
            .contains(&ContactEvent::Begin(Collider::Body(b), Collider::Tiles(0)));
    }
    assert!(began);
    let body = w.body(b).unwrap();
    assert!(
        (body.position().y - 1.5).abs() < 0.02,
        "{:?}",
        body.position()
    );
    assert!(body.velocity().length() < 0.2);
    assert!(w
        .contacts()
        .contains(&(Collider::Body(b), Collider::Tiles(0))));
    // Thrown up: the contact ends.
    w.set_velocity(b, Vec2::new(0.0, 10.0)).unwrap();
    w.step(1.0 / 60.0).unwrap();
    assert!(w
        .events()
        .contains(&ContactEvent::End(Collider::Body(b), Collider::Tiles(0))));
}

#[test]
fn layers_and_masks_filter_contacts() {
    let mut w = World::new(
        WorldParams {
            gravity: Vec2::ZERO,
            ..Default::default()
        },
        SpatialHash::new(HashParams::default()).unwrap(),
    )
    .unwrap();
    let mut a = BodyDesc::dynamic(
        Shape::Aabb {
            half: Vec2::splat(0.5),
        },
        Vec2::ZERO,
    );
    a.layer = 0b01;
    a.mask = 0b01;
    let mut b = BodyDesc::dynamic(
        Shape::Aabb {
            half: Vec2::splat(0.5),
        },
        Vec2::new(0.5, 0.0),
    );
    b.layer = 0b10;
    b.mask = 0b11;
    let (ha, hb) = (w.add_body(a).unwrap(), w.add_body(b).unwrap());
    w.step(0.01).unwrap();
    assert!(w.contacts().is_empty());
    assert_eq!(w.body(ha).unwrap().position(), Vec2::ZERO);
    // Same layers: pushed apart.
    let mut c = a;
    c.position = Vec2::new(0.5, 0.0);
    let hc = w.add_body(c).unwrap();
    w.step(0.01).unwrap();
    assert!(w
        .contacts()
        .contains(&(Collider::Body(ha), Collider::Body(hc))));
    let gap = w.body(hc).unwrap().position().x - w.body(ha).unwrap().position().x;
    assert!(gap >= 0.999, "{gap}");
    let _ = hb;
}

#[test]
fn bad_input_is_refused() {
    let mut w = hash_world();
    let ok = BodyDesc::dynamic(Shape::Circle { radius: 1.0 }, Vec2::ZERO);
    for bad in [
        BodyDesc {
            position: Vec2::new(f32::NAN, 0.0),
            ..ok
        },
        BodyDesc {
            velocity: Vec2::splat(f32::INFINITY),
            ..ok
        },
        BodyDesc {
            shape: Shape::Circle { radius: 0.0 },
            ..ok
        },
        BodyDesc {
            shape: Shape::Aabb {
                half: Vec2::new(1.0, -1.0),
            },
            ..ok
        },
        BodyDesc { density: 0.0, ..ok },
        BodyDesc {
            restitution: 1.5,
            ..ok
        },
        BodyDesc {
            friction: f32::NAN,
            ..ok
        },
    ] {
        assert!(
            matches!(w.add_body(bad), Err(WorldError::Body(_))),
            "{bad:?}"
        );
    }
    let h = w.add_body(ok).unwrap();
    assert_eq!(w.step(0.0), Err(WorldError::Step));
    assert_eq!(w.step(f32::NAN), Err(WorldError::Step));
    assert!(w.set_velocity(h, Vec2::splat(f32::NAN)).is_err());
    w.remove_body(h).unwrap();
    assert_eq!(w.remove_body(h), Err(WorldError::UnknownBody));
    assert!(w
        .set_tiles(TileGrid {
            solid: vec![true; 3],
            ..TileGrid::new(2, 2, 1.0, Vec2::ZERO)
        })
        .is_err());
    assert!(w.set_tiles(TileGrid::new(2, 2, 0.0, Vec2::ZERO)).is_err());
    // An empty world steps.
    w.step(0.016).unwrap();
}
