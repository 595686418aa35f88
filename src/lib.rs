//! # Terrane
//!
//! Terrain LOD, picking, sprite physics and 2D tiles for games. The core (this crate
//! without features) has no GPU, UI or windowing dependencies: a game calls it each
//! frame and gets plain data back.
//!
//! Conventions: right-handed, **Y up**, metres. A [`heightfield::Heightfield`] spans X
//! (columns) and Z (rows); row 0 is at the smallest Z.
//!
//! ```
//! use terrane::heightfield::{GenerateParams, Heightfield};
//! use terrane::terrain::{LodSettings, Terrain};
//! use terrane::Camera;
//! use glam::{DVec3, Vec3};
//!
//! let hf = Heightfield::generate(&GenerateParams::new(257, 257, 7)).unwrap();
//! let terrain = Terrain::new(hf, 32).unwrap();
//! let cam = Camera::look_at(DVec3::new(128.0, 1000.0, -50.0), DVec3::new(128.0, 0.0, 128.0), Vec3::Y);
//! let sel = terrain.select(&cam, &LodSettings::default()).unwrap();
//! assert!(sel.stats.selected > 0);
//! ```
#![warn(missing_docs)]

pub mod bench;
pub mod camera;
pub mod debug;
pub(crate) mod fast_hash;
pub mod heightfield;
pub(crate) mod hint;
pub mod look;
pub mod math;
pub mod physics2d;
pub mod picking;
pub mod progress;
pub mod props;
#[cfg(feature = "gpu")]
pub mod render;
pub mod rng;
pub mod spatial;
pub mod stream;
pub mod terrain;
pub mod tiles;
#[cfg(feature = "ui")]
pub mod ui;
#[cfg(feature = "viewer")]
pub mod viewer;

pub use camera::{Camera, CameraError};
