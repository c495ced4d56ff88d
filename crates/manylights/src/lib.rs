//! manylights: a physically based renderer built on many-light methods.
//!
//! Data flows one way (see ARCHITECTURE.md):
//! `scene → (virtual lights, gather points) → solver → + compensation → film`,
//! with [`reference`] (a unidirectional path tracer) as the ground truth. Everything renders
//! through one [`session::Session`]:
//!
//! ```
//! use manylights::scene::{self, LoadOptions};
//! use manylights::session::{Method, Session, Settings};
//! use std::sync::atomic::AtomicBool;
//!
//! let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cbox/cbox.xml");
//! let scene = scene::load(&path, &LoadOptions::default())?;
//! let settings = Settings {
//!     resolution: Some((64, 64)),
//!     spp: Some(4),
//!     ..Settings::new(Method::Path)
//! };
//! let film = Session::prepare(&scene, settings)?.render(&|_| {}, &AtomicBool::new(false))?;
//! film.write_exr(&std::env::temp_dir().join("manylights-doc-cbox.exr"))?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

// Reference values (Mitsuba's BSDF figures, IOR tables, quadrature) keep every digit they
// came with; and `!(x > 0.0)` is how this code says "not positive, or NaN" on purpose.
#![allow(clippy::excessive_precision, clippy::neg_cmp_op_on_partial_ord)]

pub mod auto;
pub mod camera;
pub mod compensate;
pub mod film;
pub mod gather;
pub mod geometry;
pub mod image;
pub mod light;
pub mod manylight;
pub mod material;
pub mod math;
pub mod reference;
pub mod render;
pub mod sampling;
pub mod scene;
pub mod session;
pub mod solve;
pub mod stats;
pub mod vpl;

/// The README's Rust example, compiled with the doc tests.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeExample;
