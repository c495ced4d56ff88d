//! Ray queries over triangles: an obvhs compressed wide BVH (CWBVH) per object
//! ([`Blas`]), and a top-level CWBVH over instances when the scene has any ([`Accel`]).
//!
//! Triangles are stored in BVH leaf order as `(v0, e1, e2)` so that the leaf test touches
//! one contiguous 48-byte record (measured ~15% faster than looking through
//! `primitive_indices` on the Cornell box and the bunny).
//!
//! Laid out as obvhs is: `node` (the triangle record and the node test, scalar and AVX2),
//! `traversal` (the front-to-back walk), `blas` (an object's BVH: build and queries),
//! `tlas` (instances).

mod blas;
mod node;
mod tlas;
mod traversal;

pub use blas::Blas;
pub use tlas::{Accel, InstanceRecord};

use glam::{UVec2, Vec2, Vec3};

/// A ray with origin, unit direction and maximum distance.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub o: Vec3,
    pub d: Vec3,
    pub tmax: f32,
}

impl Ray {
    pub fn new(o: Vec3, d: Vec3, tmax: f32) -> Ray {
        Ray { o, d, tmax }
    }
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.o + self.d * t
    }
}

/// Where a ray hit: which instance, mesh (index into the object's mesh list) and triangle,
/// with the barycentrics of vertices 1 and 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub instance: u32,
    /// Global mesh index ([`super::Geometry::meshes`]).
    pub mesh: u32,
    pub tri: u32,
    pub b: Vec2,
    /// The triangle's place in its BLAS ([`Blas::triangle`]): the intersector's own copy of
    /// it, still in cache after the hit. `u32::MAX` where not set (occluder hits).
    pub prim: u32,
}

impl Hit {
    /// No hit yet, searching closer than `tmax` (`instance` is `u32::MAX` until one is found).
    pub fn none(tmax: f32) -> Hit {
        Hit {
            t: tmax,
            instance: u32::MAX,
            mesh: 0,
            tri: 0,
            b: Vec2::ZERO,
            prim: u32::MAX,
        }
    }
}

// UVec2 is used only as a compact pair here.
const _: () = assert!(std::mem::size_of::<UVec2>() == 8);

#[cfg(test)]
mod tests;
