//! manylights: a physically based renderer built on many-light methods.
//!
//! Data flows one way (see ARCHITECTURE.md):
//! `scene → (virtual lights, gather points) → solver → + compensation → film`,
//! with [`reference`] (a unidirectional path tracer) as the ground truth.

// Reference values (Mitsuba's BSDF figures, IOR tables, quadrature) keep every digit they
// came with; and `!(x > 0.0)` is how this code says "not positive, or NaN" on purpose.
#![allow(clippy::excessive_precision, clippy::neg_cmp_op_on_partial_ord)]

pub mod camera;
pub mod compensate;
pub mod gather;
pub mod geometry;
pub mod image;
pub mod ir;
pub mod light;
pub mod material;
pub mod math;
pub mod reference;
pub mod render;
pub mod sampling;
pub mod scene;
pub mod solve;
pub mod vpl;
