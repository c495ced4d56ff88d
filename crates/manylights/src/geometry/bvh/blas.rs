//! An object's BVH ([`Blas`]): obvhs' CWBVH build over its meshes' triangles, and its
//! closest-hit, any-hit and occluder queries (whole eight-triangle blocks for a small one,
//! [`crate::geometry::tri8`]).

use super::node::{intersect_tri, prefetch_bytes, TriRecord};
use super::traversal::walk;
use super::Hit;
use crate::geometry::pages::PagedSlice;
use crate::math::Bounds3;
use glam::{UVec2, Vec2, Vec3A};
use obvhs::{cwbvh::node::CwBvhNode, ray::Ray as BvhRay, triangle::Triangle, BvhBuildParams};
use std::time::Duration;

/// Bottom-level acceleration structure over the triangles of some meshes.
#[derive(Clone, Debug, Default)]
pub struct Blas {
    /// The CWBVH's nodes (obvhs' build, without its primitive indices, which `tris` and
    /// `prims` have applied), and the triangles in its order: on huge pages when large
    /// (see [`crate::geometry::pages`]).
    pub(super) nodes: PagedSlice<CwBvhNode>,
    pub(super) tris: PagedSlice<TriRecord>,
    /// (global mesh index, triangle index) per BVH-ordered triangle
    pub(super) prims: Vec<UVec2>,
    pub bounds: Bounds3,
    /// Some of its meshes are cut out (alpha-tested): traversal asks the filter about
    /// each triangle hit. Off for every other BLAS, whose loop stays the plain one.
    pub alpha_tested: bool,
    /// Prefetch in traversal: the BLAS is over [`prefetch_bytes`].
    pub(super) prefetch: bool,
    /// A BLAS of at most [`SMALL_BLAS`] triangles: all of them (`tris` in order) in blocks
    /// of eight, which queries test whole instead of walking the tree ([`crate::geometry::tri8`]).
    pub(super) blocks: Vec<crate::geometry::tri8::Block>,
}

/// The most triangles a BLAS tests whole rather than walks (see [`crate::geometry::tri8`]): eight
/// blocks. Renders of the Cornell box (36 triangles) took 0.89× the time with blocks; with
/// a sphere of 24 triangles added (60), 0.95–0.97×; with one of 48 (84), 1.16×; of 80
/// (116), 1.4×: past a few blocks, testing everything costs more than the walk's culling
/// saves.
pub(super) const SMALL_BLAS: usize = 64;

impl Blas {
    /// Builds over `meshes`, whose global indices are `mesh_ids`.
    pub fn build(meshes: &[(&crate::geometry::Mesh, u32)]) -> Blas {
        let mut tris = Vec::new();
        let mut prims = Vec::new();
        let mut bounds = Bounds3::EMPTY;
        for (m, id) in meshes {
            for (t, idx) in m.indices.iter().enumerate() {
                let [a, b, c] = idx.map(|i| m.positions[i as usize]);
                bounds.extend(a);
                bounds.extend(b);
                bounds.extend(c);
                tris.push(Triangle {
                    v0: a.into(),
                    v1: b.into(),
                    v2: c.into(),
                });
                prims.push(UVec2::new(*id, t as u32));
            }
        }
        if tris.is_empty() {
            return Blas::default();
        }
        let bvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            &tris,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        let records = PagedSlice::collect(bvh.primitive_indices.iter().map(|&i| {
            let t = &tris[i as usize];
            let (e1, e2) = (t.v1 - t.v0, t.v2 - t.v0);
            TriRecord {
                v0: t.v0,
                e1,
                e2,
                ng: e1.cross(e2),
            }
        }));
        let prims = bvh
            .primitive_indices
            .iter()
            .map(|&i| prims[i as usize])
            .collect();
        let mut blas = Blas {
            nodes: PagedSlice::collect(bvh.nodes.iter().copied()),
            tris: records,
            prims,
            bounds,
            alpha_tested: false,
            prefetch: false,
            blocks: Vec::new(),
        };
        if crate::geometry::tri8::AVAILABLE && blas.tris.len() <= SMALL_BLAS {
            blas.blocks = crate::geometry::tri8::pack(
                blas.tris
                    .iter()
                    .map(|t| [t.v0, t.e1, t.e2, t.ng].map(|v| v.to_array())),
            );
        }
        blas.prefetch = blas.memory_bytes() > prefetch_bytes();
        blas
    }

    pub fn triangle_count(&self) -> usize {
        self.tris.len()
    }

    pub fn memory_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<CwBvhNode>()
            + self.tris.len() * std::mem::size_of::<TriRecord>()
            + self.prims.len() * 8
            + self.blocks.len() * std::mem::size_of::<crate::geometry::tri8::Block>()
    }

    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Closest hit along `ray` closer than `hit.t`; updates `hit` and returns whether it did.
    #[inline]
    pub fn intersect(&self, o: Vec3A, d: Vec3A, hit: &mut Hit, instance: u32) -> bool {
        self.intersect_filtered(o, d, hit, instance, &|_, _| true)
    }

    /// [`Blas::intersect`] where, if this BLAS holds alpha-tested meshes, a triangle hit
    /// counts only when `filter((mesh, triangle), barycentrics)` says the surface is there.
    /// A BLAS without them never calls `filter` (its loop is the plain one).
    #[inline]
    pub fn intersect_filtered<F: Fn(UVec2, Vec2) -> bool>(
        &self,
        o: Vec3A,
        d: Vec3A,
        hit: &mut Hit,
        instance: u32,
        filter: &F,
    ) -> bool {
        if self.alpha_tested {
            self.intersect_impl::<true, F>(o, d, hit, instance, filter)
        } else {
            self.intersect_impl::<false, F>(o, d, hit, instance, filter)
        }
    }

    #[inline(always)]
    fn intersect_impl<const ALPHA: bool, F: Fn(UVec2, Vec2) -> bool>(
        &self,
        o: Vec3A,
        d: Vec3A,
        hit: &mut Hit,
        instance: u32,
        filter: &F,
    ) -> bool {
        if self.tris.is_empty() {
            return false;
        }
        if !ALPHA && !self.blocks.is_empty() {
            let Some((i, t, u, v)) = crate::geometry::tri8::closest(&self.blocks, o, d, hit.t)
            else {
                return false;
            };
            let p = self.prims[i as usize];
            *hit = Hit {
                t,
                instance,
                mesh: p.x,
                tri: p.y,
                b: Vec2::new(u, v),
                prim: i,
            };
            return true;
        }
        let inv_d = BvhRay::new(o, d, 0.0, hit.t).inv_direction;
        let mut tmax = hit.t;
        let mut best = u32::MAX;
        let mut bary = Vec2::ZERO;
        let fetch = self.prefetch.then_some(&self.tris[..]);
        walk(&self.nodes, o, inv_d, &mut tmax, fetch, |first, n, tmax| {
            for i in first as usize..(first + n) as usize {
                if let Some((t, u, v)) = intersect_tri(&self.tris[i], o, d, *tmax) {
                    if !ALPHA || filter(self.prims[i], Vec2::new(u, v)) {
                        *tmax = t;
                        best = i as u32;
                        bary = Vec2::new(u, v);
                    }
                }
            }
            false
        });
        if best == u32::MAX {
            return false;
        }
        let p = self.prims[best as usize];
        *hit = Hit {
            t: tmax,
            instance,
            mesh: p.x,
            tri: p.y,
            b: bary,
            prim: best,
        };
        true
    }

    /// Triangle `prim` (a [`Hit::prim`]) as the intersector holds it, in object space:
    /// vertex 0, the edges to vertices 1 and 2, and their cross product.
    #[inline]
    pub fn triangle(&self, prim: u32) -> [Vec3A; 4] {
        let t = &self.tris[prim as usize];
        [t.v0, t.e1, t.e2, t.ng]
    }

    /// Whether anything lies along `ray` before `tmax`.
    #[inline]
    pub fn occluded(&self, o: Vec3A, d: Vec3A, tmax: f32) -> bool {
        self.occluded_filtered(o, d, tmax, &|_, _| true)
    }

    /// [`Blas::occluded`] with the alpha filter of [`Blas::intersect_filtered`].
    #[inline]
    pub fn occluded_filtered<F: Fn(UVec2, Vec2) -> bool>(
        &self,
        o: Vec3A,
        d: Vec3A,
        tmax: f32,
        filter: &F,
    ) -> bool {
        self.occluder_filtered(o, d, tmax, filter).is_some()
    }

    /// The first triangle traversal finds along the ray before `tmax` (any one, not the
    /// closest): its (mesh, triangle).
    #[inline]
    pub fn occluder_filtered<F: Fn(UVec2, Vec2) -> bool>(
        &self,
        o: Vec3A,
        d: Vec3A,
        tmax: f32,
        filter: &F,
    ) -> Option<UVec2> {
        if self.alpha_tested {
            self.occluded_impl::<true, F>(o, d, tmax, filter)
        } else {
            self.occluded_impl::<false, F>(o, d, tmax, filter)
        }
    }

    #[inline(always)]
    fn occluded_impl<const ALPHA: bool, F: Fn(UVec2, Vec2) -> bool>(
        &self,
        o: Vec3A,
        d: Vec3A,
        tmax: f32,
        filter: &F,
    ) -> Option<UVec2> {
        if self.tris.is_empty() {
            return None;
        }
        if !ALPHA && !self.blocks.is_empty() {
            return crate::geometry::tri8::any(&self.blocks, o, d, tmax)
                .map(|i| self.prims[i as usize]);
        }
        let inv_d = BvhRay::new(o, d, 0.0, tmax).inv_direction;
        let mut hit = None;
        let fetch = self.prefetch.then_some(&self.tris[..]);
        walk(
            &self.nodes,
            o,
            inv_d,
            &mut { tmax },
            fetch,
            |first, n, _| {
                for i in first as usize..(first + n) as usize {
                    if let Some((_, u, v)) = intersect_tri(&self.tris[i], o, d, tmax) {
                        if !ALPHA || filter(self.prims[i], Vec2::new(u, v)) {
                            hit = Some(self.prims[i]);
                            return true;
                        }
                    }
                }
                false
            },
        );
        hit
    }
}
