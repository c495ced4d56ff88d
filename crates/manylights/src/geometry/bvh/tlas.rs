//! The scene's acceleration structure ([`Accel`]): the objects' BVHs and their placed
//! instances, with a top-level CWBVH over the instances when there are any.

use super::traversal::walk;
use super::{Blas, Hit, Ray};
use crate::math::Transform;
use glam::{UVec2, Vec2, Vec3, Vec3A};
use obvhs::{aabb::Aabb, cwbvh::CwBvh, ray::Ray as BvhRay, BvhBuildParams};
use std::time::Duration;

/// One placed copy of an object's BLAS.
#[derive(Clone, Debug)]
pub struct InstanceRecord {
    pub blas: u32,
    pub to_world: Transform,
    pub identity: bool,
}

/// The scene's acceleration structure: objects (BLAS) and their instances.
#[derive(Clone, Debug, Default)]
pub struct Accel {
    pub blas: Vec<Blas>,
    pub instances: Vec<InstanceRecord>,
    tlas: Option<CwBvh>,
    /// Instance index of each TLAS primitive.
    placed: Vec<u32>,
}

struct InstanceBox(Aabb);
impl obvhs::Boundable for InstanceBox {
    fn aabb(&self) -> Aabb {
        self.0
    }
}

impl Accel {
    pub fn new(blas: Vec<Blas>, instances: Vec<InstanceRecord>) -> Accel {
        // the TLAS holds the instances of non-empty objects only, each box padded where it
        // is flat: a TLAS over an empty world object's inverted box and one flat instance's
        // box made obvhs' builder index out of bounds (which of the two did it was not
        // isolated; `normal_map_under_mirroring_transforms` builds that scene)
        let placed: Vec<u32> = (0..instances.len() as u32)
            .filter(|&i| !blas[instances[i as usize].blas as usize].tris.is_empty())
            .collect();
        let tlas = if placed.len() > 1 {
            let boxes: Vec<InstanceBox> = placed
                .iter()
                .map(|&i| {
                    let i = &instances[i as usize];
                    let b = blas[i.blas as usize].bounds.transformed(&i.to_world);
                    let pad = (b.max - b.min).max_element().max(1e-6) * 1e-6;
                    let flat = (b.max - b.min).cmple(Vec3::ZERO);
                    let d = Vec3::select(flat, Vec3::splat(pad), Vec3::ZERO);
                    // an instance placed absurdly far (a transform scaling to 1e19) would
                    // overflow the builder's surface areas as a far vertex does (see
                    // `MAX_COORDINATE`): its box is cut there, and what lies beyond is unseen
                    let m = Vec3::splat(crate::geometry::mesh::MAX_COORDINATE);
                    InstanceBox(Aabb::new(
                        (b.min - d).clamp(-m, m).into(),
                        (b.max + d).clamp(-m, m).into(),
                    ))
                })
                .collect();
            Some(obvhs::cwbvh::builder::build_cwbvh(
                &boxes,
                BvhBuildParams::medium_build(),
                &mut Duration::default(),
            ))
        } else {
            None
        };
        Accel {
            blas,
            instances,
            tlas,
            placed,
        }
    }

    #[inline]
    fn instance_ray(inst: &InstanceRecord, o: Vec3, d: Vec3) -> (Vec3A, Vec3A) {
        if inst.identity {
            (o.into(), d.into())
        } else {
            // Directions are transformed without normalising so that t stays in world units.
            (
                inst.to_world.inv.transform_point3(o).into(),
                inst.to_world.inv.transform_vector3(d).into(),
            )
        }
    }

    #[inline(always)]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.intersect_filtered(ray, &|_, _| true)
    }

    /// The triangle of a closest hit as its BLAS holds it ([`Blas::triangle`], object space);
    /// `None` for a hit without one ([`Hit::prim`] unset).
    #[inline]
    pub fn triangle(&self, instance: u32, prim: u32) -> Option<[Vec3A; 4]> {
        if prim == u32::MAX {
            return None;
        }
        let inst = self.instances.get(instance as usize)?;
        Some(self.blas[inst.blas as usize].triangle(prim))
    }

    /// Closest hit, skipping triangles of alpha-tested BLASes that `filter` rejects (see
    /// [`Blas::intersect_filtered`]).
    #[inline(always)]
    pub fn intersect_filtered<F: Fn(UVec2, Vec2) -> bool>(
        &self,
        ray: &Ray,
        filter: &F,
    ) -> Option<Hit> {
        let mut hit = Hit::none(ray.tmax);
        match &self.tlas {
            None => {
                // one placed instance (or none)
                let idx = *self.placed.first()?;
                let (blas, o, d) = self.placed_ray(idx, ray);
                blas.intersect_filtered(o, d, &mut hit, idx, filter);
            }
            Some(tlas) => {
                self.walk_tlas(tlas, ray, |idx, blas, o, d, tmax| {
                    blas.intersect_filtered(o, d, &mut hit, idx, filter);
                    *tmax = hit.t;
                    false
                });
            }
        }
        (hit.instance != u32::MAX).then_some(hit)
    }

    pub fn occluded(&self, ray: &Ray) -> bool {
        self.occluded_filtered(ray, &|_, _| true)
    }

    /// Occlusion with the alpha filter of [`Accel::intersect_filtered`].
    pub fn occluded_filtered<F: Fn(UVec2, Vec2) -> bool>(&self, ray: &Ray, filter: &F) -> bool {
        self.occluder_filtered(ray, filter).is_some()
    }

    /// A triangle that blocks `ray` (the first traversal finds, not the closest), as a
    /// [`Hit`] whose `t` and barycentrics are not set.
    pub fn occluder_filtered<F: Fn(UVec2, Vec2) -> bool>(
        &self,
        ray: &Ray,
        filter: &F,
    ) -> Option<Hit> {
        let found = |idx: u32, p: UVec2| Hit {
            t: 0.0,
            instance: idx,
            mesh: p.x,
            tri: p.y,
            b: Vec2::ZERO,
            prim: u32::MAX,
        };
        match &self.tlas {
            None => {
                let &idx = self.placed.first()?;
                let (blas, o, d) = self.placed_ray(idx, ray);
                blas.occluder_filtered(o, d, ray.tmax, filter)
                    .map(|p| found(idx, p))
            }
            Some(tlas) => {
                let mut blocked = None;
                self.walk_tlas(tlas, ray, |idx, blas, o, d, _| {
                    blocked = blas
                        .occluder_filtered(o, d, ray.tmax, filter)
                        .map(|p| found(idx, p));
                    blocked.is_some()
                });
                blocked
            }
        }
    }

    /// Instance `idx`'s BLAS and `ray` in its object space.
    #[inline(always)]
    fn placed_ray(&self, idx: u32, ray: &Ray) -> (&Blas, Vec3A, Vec3A) {
        let inst = &self.instances[idx as usize];
        let (o, d) = Self::instance_ray(inst, ray.o, ray.d);
        (&self.blas[inst.blas as usize], o, d)
    }

    /// Walks the TLAS and calls `visit(instance, its BLAS, the ray in its object space,
    /// tmax)` for each instance whose box the ray meets within `tmax`, until `visit`
    /// returns `true`, which this then returns. `visit` may shorten `tmax`, as a closest
    /// hit does. (The scene without a TLAS, one placed instance, stays with each caller:
    /// a `visit` called from two places was no longer inlined, which cost the Cornell box
    /// 3.4% more instructions.)
    #[inline(always)]
    fn walk_tlas(
        &self,
        tlas: &CwBvh,
        ray: &Ray,
        mut visit: impl FnMut(u32, &Blas, Vec3A, Vec3A, &mut f32) -> bool,
    ) -> bool {
        let r = BvhRay::new(ray.o.into(), ray.d.into(), 0.0, ray.tmax);
        walk(
            &tlas.nodes,
            r.origin,
            r.inv_direction,
            &mut { ray.tmax },
            None,
            |first, n, tmax| {
                (first..first + n).any(|p| {
                    let idx = self.placed[tlas.primitive_indices[p as usize] as usize];
                    let (blas, o, d) = self.placed_ray(idx, ray);
                    visit(idx, blas, o, d, tmax)
                })
            },
        )
    }

    pub fn memory_bytes(&self) -> usize {
        self.blas.iter().map(|b| b.memory_bytes()).sum::<usize>()
            + self
                .tlas
                .as_ref()
                .map_or(0, |t| t.nodes.len() * 80 + t.primitive_indices.len() * 4)
    }
}
