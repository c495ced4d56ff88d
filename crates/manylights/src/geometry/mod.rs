//! Geometry: meshes, objects and instances, ray queries, and surface interactions.
//!
//! Shapes that appear once are baked into world space and share one object (one BVH);
//! shapes that a scene instances (Mitsuba `shapegroup`/`instance`, pbrt `ObjectInstance`,
//! glTF meshes used by several nodes) keep their own object, placed by a top-level BVH.

pub mod bvh;
pub mod mesh;
mod pages;
pub mod patches;
pub mod shapes;
pub mod subdiv;
mod tri8;

pub use bvh::{Hit, Ray};
pub use mesh::{MaterialId, Mesh, MeshId, SanitizeReport};

use crate::material::{AlphaCutout, NormalMap, NormalMapKind};
use crate::math::{Bounds3, Frame, Transform};
use glam::{UVec2, Vec2, Vec3, Vec3A};

/// Index of a light in the scene's light list.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LightId(pub u32);

/// A set of meshes with one BVH, placed by instances.
#[derive(Clone, Debug, Default)]
pub struct Object {
    pub name: String,
    /// Global indices of its meshes.
    pub meshes: Vec<u32>,
}

/// A placed object.
#[derive(Clone, Debug)]
pub struct Instance {
    pub object: u32,
    pub to_world: Transform,
    /// First light id of this instance's emissive triangles (see [`Geometry::light_at`]).
    pub light_base: u32,
}

/// Per-mesh emission bookkeeping: the offset of the mesh's lights within its object's
/// lights, if the mesh emits, and whether each triangle is a light of its own (else the
/// whole mesh is one light, an analytic emitter's tessellation).
#[derive(Clone, Copy, Debug, Default)]
pub struct MeshEmission {
    pub offset: Option<u32>,
    pub per_triangle: bool,
}

/// Everything ray tracing needs.
#[derive(Clone, Debug, Default)]
pub struct Geometry {
    pub meshes: Vec<Mesh>,
    pub mesh_emission: Vec<MeshEmission>,
    pub objects: Vec<Object>,
    pub instances: Vec<Instance>,
    pub accel: bvh::Accel,
    pub bounds: Bounds3,
    /// Cut-outs by global mesh index; empty when no mesh has one (see [`Geometry::set_alpha`]).
    pub alpha: Vec<Option<AlphaCutout>>,
    /// Coplanar triangles merged into convex polygons, built on first use.
    pub patches: std::sync::OnceLock<patches::Patches>,
}

/// Relative rounding error bound γ(n) = nε/(1−nε) with ε = 2⁻²⁴ (pbrt's error analysis).
#[inline]
pub const fn gamma(n: i32) -> f32 {
    let e = f32::EPSILON * 0.5;
    (n as f32 * e) / (1.0 - n as f32 * e)
}

/// A point on a surface where a ray hit, with everything shading needs.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceInteraction {
    pub p: Vec3,
    /// Distance along the ray that found it.
    pub t: f32,
    /// Unit geometric normal, from the triangle's winding (the side an area light emits to).
    pub ng: Vec3,
    /// Shading frame (interpolated normal when the mesh has normals).
    pub sh: Frame,
    pub uv: Vec2,
    /// Barycentrics of vertices 1 and 2 of the hit triangle.
    pub b: Vec2,
    /// Unit direction back along the ray (towards the camera or the previous vertex).
    pub wo: Vec3,
    /// Distance to push a spawned ray's origin along `ng` to escape the surface.
    pub offset: f32,
    pub instance: u32,
    pub mesh: u32,
    pub tri: u32,
    pub material: MaterialId,
    pub light: Option<LightId>,
}

impl SurfaceInteraction {
    /// Origin for a ray leaving in direction `d` that cannot re-hit this surface.
    #[inline]
    pub fn spawn_origin(&self, d: Vec3) -> Vec3 {
        let off = self.ng * self.offset;
        if d.dot(self.ng) >= 0.0 {
            self.p + off
        } else {
            self.p - off
        }
    }

    #[inline]
    pub fn spawn_ray(&self, d: Vec3) -> Ray {
        Ray::new(self.spawn_origin(d), d, f32::INFINITY)
    }

    /// Shadow ray towards point `target` (itself already offset off its surface); stops
    /// just short of it.
    #[inline]
    pub fn spawn_ray_to(&self, target: Vec3) -> Ray {
        let o = self.spawn_origin(target - self.p);
        let v = target - o;
        let (dist, d) = crate::math::length_and_direction(v);
        Ray::new(o, d, dist * (1.0 - 1e-4))
    }
}

/// A number in [0, 1) from a ray and the triangle it meets, for stochastic alpha: the same
/// for the same ray, independent between layers along it (a hash of the bits, after
/// pbrt-v4's `HashFloat(ray.o, ray.d)`, with the triangle added).
#[inline]
fn alpha_hash(ray: &Ray, p: UVec2) -> f32 {
    #[inline]
    fn mix(mut h: u64, x: u64) -> u64 {
        h ^= x.wrapping_mul(0x9e37_79b9_7f4a_7c15);
        h = (h ^ (h >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        h = (h ^ (h >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        h ^ (h >> 31)
    }
    let mut h = 0x243f_6a88_85a3_08d3u64;
    for x in [ray.o.x, ray.o.y, ray.o.z, ray.d.x, ray.d.y, ray.d.z] {
        h = mix(h, x.to_bits() as u64);
    }
    h = mix(h, ((p.x as u64) << 32) | p.y as u64);
    (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
}

/// Offset of a sampled surface point (on a light) towards the side of `ng` facing `towards`.
#[inline]
pub fn offset_point(p: Vec3A, ng: Vec3A, offset: f32, towards: Vec3A) -> Vec3A {
    if (towards - p).dot(ng) >= 0.0 {
        p + ng * offset
    } else {
        p - ng * offset
    }
}

/// Error bound of a point interpolated from three vertices by barycentrics.
#[inline]
pub fn interpolation_offset(ng: Vec3, b: [f32; 3], v: [Vec3; 3]) -> f32 {
    interpolation_offset_a(ng.into(), b, v.map(Vec3A::from))
}

/// [`interpolation_offset`] in 4-wide vectors.
#[inline(always)]
pub fn interpolation_offset_a(ng: Vec3A, b: [f32; 3], v: [Vec3A; 3]) -> f32 {
    rounding_offset(
        ng,
        (b[0] * v[0]).abs() + (b[1] * v[1]).abs() + (b[2] * v[2]).abs(),
    )
}

/// Offset along `ng` that clears the rounding of a point summed from terms whose absolute
/// values add up to `err` (per axis).
#[inline(always)]
fn rounding_offset(ng: Vec3A, err: Vec3A) -> f32 {
    // 4× the first-order bound: cheap insurance against the intersector's own error
    (4.0 * gamma(7) * ng.abs().dot(err)).max(1e-9)
}

impl Geometry {
    /// The meshes' planar patches (see [`patches`]), built on the first call.
    pub fn patches(&self) -> &patches::Patches {
        self.patches
            .get_or_init(|| patches::Patches::build(&self.meshes))
    }

    pub fn triangle_count(&self) -> usize {
        self.meshes.iter().map(|m| m.triangle_count()).sum()
    }

    /// Triangles after instancing (what the image contains).
    pub fn instanced_triangle_count(&self) -> usize {
        self.instances
            .iter()
            .map(|i| {
                self.objects[i.object as usize]
                    .meshes
                    .iter()
                    .map(|&m| self.meshes[m as usize].triangle_count())
                    .sum::<usize>()
            })
            .sum()
    }

    #[inline(always)]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        if self.alpha.is_empty() {
            self.accel.intersect(ray)
        } else {
            self.accel
                .intersect_filtered(ray, &|p, b| self.alpha_present(ray, p, b))
        }
    }

    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        self.occluder(ray).is_some()
    }

    /// A triangle that blocks `ray`, if any: the first one traversal finds (its `t` is not
    /// set).
    #[inline]
    pub fn occluder(&self, ray: &Ray) -> Option<Hit> {
        if self.alpha.is_empty() {
            self.accel.occluder_filtered(ray, &|_, _| true)
        } else {
            self.accel
                .occluder_filtered(ray, &|p, b| self.alpha_present(ray, p, b))
        }
    }

    /// Gives meshes cut-outs (`alpha[m]` for global mesh m) and marks the BLASes that hold
    /// them, so that only their traversal tests alpha.
    pub fn set_alpha(&mut self, alpha: Vec<Option<AlphaCutout>>) {
        if alpha.iter().all(|a| a.is_none()) {
            self.alpha.clear();
            for b in &mut self.accel.blas {
                b.alpha_tested = false;
            }
            return;
        }
        for (o, b) in self.objects.iter().zip(&mut self.accel.blas) {
            b.alpha_tested = o
                .meshes
                .iter()
                .any(|&m| alpha.get(m as usize).is_some_and(|a| a.is_some()));
        }
        self.alpha = alpha;
    }

    /// Whether the surface of triangle `p = (mesh, tri)` is there at barycentrics `b` for
    /// `ray` (always, for meshes without a cut-out).
    #[inline]
    fn alpha_present(&self, ray: &Ray, p: UVec2, b: Vec2) -> bool {
        let Some(Some(a)) = self.alpha.get(p.x as usize) else {
            return true;
        };
        let m = &self.meshes[p.x as usize];
        let uv = if m.uvs.is_empty() {
            b
        } else {
            let t = m.indices[p.y as usize].map(|i| m.uvs[i as usize]);
            t[0] * (1.0 - b.x - b.y) + t[1] * b.x + t[2] * b.y
        };
        a.present(uv, alpha_hash(ray, p))
    }

    /// Applies a normal map to the shading frame of `si`: the mesh's interpolated tangent
    /// (or, without tangents, the frame's ∂p/∂u) and handedness, in world space.
    pub fn apply_normal_map(&self, si: &mut SurfaceInteraction, nm: &NormalMap) {
        let m = &self.meshes[si.mesh as usize];
        let n = si.sh.n;
        if nm.kind == NormalMapKind::Bump {
            let (dpdu, dpdv) = self.dp_duv(si);
            let grad = nm.texture.luminance_grad(si.uv) * nm.scale;
            let p = crate::material::bump_normal(n, si.ng, dpdu, dpdv, grad);
            si.sh = Frame::from_normal_tangent(p, dpdu);
            return;
        }
        let (t, w) = if m.tangents.is_empty() || nm.kind == NormalMapKind::DpDu {
            (si.sh.s, 1.0)
        } else {
            let idx = m.indices[si.tri as usize];
            let b = [1.0 - si.b.x - si.b.y, si.b.x, si.b.y];
            let tg = idx.map(|i| m.tangents[i as usize]);
            let t = tg[0].truncate() * b[0] + tg[1].truncate() * b[1] + tg[2].truncate() * b[2];
            let w = tg[0].w * b[0] + tg[1].w * b[1] + tg[2].w * b[2];
            let xf = &self.instances[si.instance as usize].to_world;
            if *xf == Transform::IDENTITY {
                (t, w)
            } else {
                let flip = if xf.swaps_handedness() { -1.0 } else { 1.0 };
                (xf.vector(t), w * flip)
            }
        };
        if t.length_squared() < 1e-12 || !t.is_finite() {
            return;
        }
        let w = if w < 0.0 { -1.0 } else { 1.0 };
        let p = nm.perturb(si.uv, n, t, w);
        si.sh = Frame::from_normal_tangent(p, t);
    }

    /// ∂p/∂u and ∂p/∂v of the hit's triangle in world space, from its texture coordinates
    /// (the edges themselves where it has none or they are degenerate).
    pub fn dp_duv(&self, si: &SurfaceInteraction) -> (Vec3, Vec3) {
        let m = &self.meshes[si.mesh as usize];
        let idx = m.indices[si.tri as usize];
        let p = idx.map(|i| m.positions[i as usize]);
        let xf = &self.instances[si.instance as usize].to_world;
        let (e1, e2) = (xf.vector(p[1] - p[0]), xf.vector(p[2] - p[0]));
        if m.uvs.is_empty() {
            return (e1, e2);
        }
        let t = idx.map(|i| m.uvs[i as usize]);
        let (d1, d2) = (t[1] - t[0], t[2] - t[0]);
        let det = d1.x * d2.y - d1.y * d2.x;
        if !(det.abs() > 1e-12) {
            return (e1, e2);
        }
        let r = 1.0 / det;
        ((e1 * d2.y - e2 * d1.y) * r, (e2 * d1.x - e1 * d2.x) * r)
    }

    /// The area light of triangle `tri` of mesh `mesh` in `instance`, if it emits.
    #[inline]
    pub fn light_at(&self, instance: u32, mesh: u32, tri: u32) -> Option<LightId> {
        let e = self.mesh_emission.get(mesh as usize)?;
        let off = e.offset?;
        let tri = if e.per_triangle { tri } else { 0 };
        Some(LightId(
            self.instances[instance as usize].light_base + off + tri,
        ))
    }

    /// Builds the full surface interaction for a hit of `ray`.
    #[inline(always)]
    pub fn interaction(&self, ray: &Ray, hit: &Hit) -> SurfaceInteraction {
        let m = &self.meshes[hit.mesh as usize];
        let inst = &self.instances[hit.instance as usize];
        let xf = &inst.to_world;
        let identity = self.accel.instances[hit.instance as usize].identity;
        // The triangle as the intersector holds it (vertex 0, both edges and their cross
        // product, still in cache after the hit) rather than the mesh's indices and vertices:
        // on a 261k-triangle mesh those loads were a fifth of this function's time. In 4-wide
        // vectors (a third of the instructions of glam's Vec3).
        let b = [1.0 - hit.b.x - hit.b.y, hit.b.x, hit.b.y];
        let [v0, e1, e2, n_obj] = match self.accel.triangle(hit.instance, hit.prim) {
            Some(t) => t,
            // (object space, as the BLAS's copy: placed below)
            None => {
                let v = m.vertices(hit.tri as usize).map(Vec3A::from);
                let (e1, e2) = (v[1] - v[0], v[2] - v[0]);
                [v[0], e1, e2, e1.cross(e2)]
            }
        };
        let (v0, e1, e2, n_cross) = if identity {
            (v0, e1, e2, n_obj)
        } else {
            let (e1, e2) = (
                Vec3A::from(xf.vector(e1.into())),
                Vec3A::from(xf.vector(e2.into())),
            );
            (Vec3A::from(xf.point(v0.into())), e1, e2, e1.cross(e2))
        };
        let (be1, be2) = (e1 * b[1], e2 * b[2]);
        let p = v0 + be1 + be2;
        let ng = crate::math::normalize_or_zero_a(n_cross);
        let ng = if ng == Vec3A::ZERO {
            -Vec3A::from(ray.d)
        } else {
            ng
        };
        // the rounding bound of p = v0 + b1 e1 + b2 e2
        let offset = rounding_offset(ng, v0.abs() + be1.abs() + be2.abs());
        let (p, ng, e1, e2) = (
            Vec3::from(p),
            Vec3::from(ng),
            Vec3::from(e1),
            Vec3::from(e2),
        );

        let (uv, dpdu) = if m.uvs.is_empty() {
            (hit.b, e1)
        } else {
            let t = m.indices[hit.tri as usize].map(|i| m.uvs[i as usize]);
            let uv = t[0] * b[0] + t[1] * b[1] + t[2] * b[2];
            let (du1, du2) = (t[1] - t[0], t[2] - t[0]);
            let det = du1.x * du2.y - du1.y * du2.x;
            let dpdu = if det.abs() > 1e-12 {
                (e1 * du2.y - e2 * du1.y) / det
            } else {
                e1
            };
            (uv, dpdu)
        };

        let mut n = ng;
        if !m.normals.is_empty() {
            let ns = m.indices[hit.tri as usize].map(|i| m.normals[i as usize]);
            let mut s = ns[0] * b[0] + ns[1] * b[1] + ns[2] * b[2];
            if !identity {
                s = xf.normal(s);
            }
            let s = crate::math::normalize_or_zero(s);
            if s != Vec3::ZERO && s.is_finite() {
                n = s;
            }
        }
        SurfaceInteraction {
            p,
            t: hit.t,
            ng,
            sh: Frame::from_normal_tangent(n, dpdu),
            uv,
            b: hit.b,
            wo: -ray.d,
            offset,
            instance: hit.instance,
            mesh: hit.mesh,
            tri: hit.tri,
            material: m.material,
            light: self.light_at(hit.instance, hit.mesh, hit.tri),
        }
    }

    pub fn memory_bytes(&self) -> usize {
        self.meshes.iter().map(|m| m.memory_bytes()).sum::<usize>() + self.accel.memory_bytes()
    }
}

/// Builds [`Geometry`] from meshes and a list of (object meshes, instance transforms).
///
/// `world` lists meshes already in world space (one shared object, one identity instance);
/// `groups` lists instanced objects with their transforms. `emitters[m]` is how many lights
/// mesh m is (0: it does not emit; 1: one light, whatever its triangles; else one per
/// triangle); lights get consecutive ids in instance order starting at 0.
pub fn build_geometry(
    meshes: Vec<Mesh>,
    emitters: &[u32],
    world: Vec<u32>,
    groups: Vec<(Object, Vec<Transform>)>,
) -> Geometry {
    let mut objects = vec![Object {
        name: "world".into(),
        meshes: world,
    }];
    let mut placements: Vec<(u32, Transform)> = vec![(0, Transform::IDENTITY)];
    for (obj, xfs) in groups {
        let id = objects.len() as u32;
        objects.push(obj);
        placements.extend(xfs.into_iter().map(|x| (id, x)));
    }
    // emissive offsets within each object
    let mut mesh_emission = vec![MeshEmission::default(); meshes.len()];
    let mut object_emissive = vec![0u32; objects.len()];
    for (oi, o) in objects.iter().enumerate() {
        let mut off = 0u32;
        for &m in &o.meshes {
            let n = emitters.get(m as usize).copied().unwrap_or(0);
            if n > 0 {
                mesh_emission[m as usize] = MeshEmission {
                    offset: Some(off),
                    per_triangle: n > 1,
                };
                off += n;
            }
        }
        object_emissive[oi] = off;
    }
    let mut light_base = 0u32;
    let mut instances = Vec::new();
    for (obj, xf) in placements {
        instances.push(Instance {
            object: obj,
            to_world: xf,
            light_base,
        });
        light_base += object_emissive[obj as usize];
    }
    let blas: Vec<bvh::Blas> = {
        use rayon::prelude::*;
        objects
            .par_iter()
            .map(|o| {
                let ms: Vec<(&Mesh, u32)> =
                    o.meshes.iter().map(|&i| (&meshes[i as usize], i)).collect();
                bvh::Blas::build(&ms)
            })
            .collect()
    };
    let mut bounds = Bounds3::EMPTY;
    let records: Vec<bvh::InstanceRecord> = instances
        .iter()
        .map(|i| {
            bounds = bounds.union(&blas[i.object as usize].bounds.transformed(&i.to_world));
            bvh::InstanceRecord {
                blas: i.object,
                to_world: i.to_world,
                identity: i.to_world == Transform::IDENTITY,
            }
        })
        .collect();
    let accel = bvh::Accel::new(blas, records);
    Geometry {
        meshes,
        mesh_emission,
        objects,
        instances,
        accel,
        bounds,
        alpha: Vec::new(),
        patches: Default::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{warp, Pcg32};

    fn plane(size: f32) -> Mesh {
        let mut m = shapes::rectangle();
        m.transform(&Transform::scale(Vec3::splat(size)));
        m
    }

    #[test]
    fn hits_and_misses() {
        let g = build_geometry(vec![shapes::cube()], &[0], vec![0], vec![]);
        let r = Ray::new(Vec3::new(0.2, 0.3, 5.0), Vec3::NEG_Z, f32::INFINITY);
        let h = g.intersect(&r).expect("hit");
        assert!((h.t - 4.0).abs() < 1e-5);
        let si = g.interaction(&r, &h);
        assert!((si.ng - Vec3::Z).length() < 1e-5);
        assert!((si.p - Vec3::new(0.2, 0.3, 1.0)).length() < 1e-5);
        assert!(!g.occluded(&Ray::new(Vec3::new(0.0, 3.0, 5.0), Vec3::NEG_Z, 10.0)));
        assert!(g.occluded(&Ray::new(Vec3::new(0.0, 0.0, 5.0), Vec3::NEG_Z, 10.0)));
        assert!(!g.occluded(&Ray::new(Vec3::new(0.0, 0.0, 5.0), Vec3::NEG_Z, 3.9)));
    }

    #[test]
    fn empty_scene_misses() {
        let g = build_geometry(vec![], &[], vec![], vec![]);
        let r = Ray::new(Vec3::ZERO, Vec3::Z, f32::INFINITY);
        assert!(g.intersect(&r).is_none());
        assert!(!g.occluded(&r));
    }

    #[test]
    fn instances_place_copies() {
        let obj = Object {
            name: "c".into(),
            meshes: vec![0],
        };
        let xfs = vec![
            Transform::translate(Vec3::new(-3.0, 0.0, 0.0)),
            Transform::translate(Vec3::new(3.0, 0.0, 0.0)).then(&Transform::IDENTITY),
            Transform::scale(Vec3::splat(0.5))
                .then(&Transform::translate(Vec3::new(0.0, 4.0, 0.0))),
        ];
        let g = build_geometry(vec![shapes::cube()], &[12], vec![], vec![(obj, xfs)]);
        assert_eq!(g.instanced_triangle_count(), 36);
        for (x, y, expect_t) in [(-3.0, 0.0, 9.0), (3.0, 0.0, 9.0), (0.0, 4.0, 9.5)] {
            let r = Ray::new(Vec3::new(x, y, 10.0), Vec3::NEG_Z, f32::INFINITY);
            let h = g.intersect(&r).expect("hit");
            assert!((h.t - expect_t).abs() < 1e-4, "{x} {y}: {}", h.t);
            let si = g.interaction(&r, &h);
            assert!((si.ng - Vec3::Z).length() < 1e-4);
            assert!(si.light.is_some());
        }
        // distinct light ids per instance
        let l: Vec<_> = [-3.0f32, 3.0]
            .iter()
            .map(|&x| {
                let r = Ray::new(Vec3::new(x, 0.0, 10.0), Vec3::NEG_Z, f32::INFINITY);
                let h = g.intersect(&r).unwrap();
                g.interaction(&r, &h).light.unwrap()
            })
            .collect();
        assert_ne!(l[0], l[1]);
        assert!(g
            .intersect(&Ray::new(
                Vec3::new(0.0, 0.0, 10.0),
                Vec3::NEG_Z,
                f32::INFINITY
            ))
            .is_none());
    }

    /// A normal map keeps its meaning under mirroring transforms: the tangent is mirrored
    /// and its handedness flipped, so the bitangent (image up) stays where the mirror puts
    /// it — for instances (tangents transformed at the hit) and world meshes (baked).
    /// (Its instanced scene — an empty world object and one flat instance — also caught a
    /// panic in building the top-level BVH.)
    #[test]
    fn normal_map_under_mirroring_transforms() {
        use crate::material::{NormalMap, Texture};
        let mut quad = shapes::rectangle();
        quad.uvs = vec![
            Vec2::new(0.0, 1.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 0.0),
        ];
        quad.normals = vec![Vec3::Z; 4];
        quad.compute_tangents();
        assert!(quad
            .tangents
            .iter()
            .all(|t| (t.truncate() - Vec3::X).length() < 1e-5));
        let map = |n: Vec3| NormalMap {
            texture: Texture::Constant((n + Vec3::ONE) * 0.5),
            scale: 1.0,
            kind: crate::material::NormalMapKind::Tangent,
        };
        let mirror = Transform::scale(Vec3::new(-1.0, 1.0, 1.0));
        let down = Ray::new(Vec3::new(0.3, 0.2, 5.0), Vec3::NEG_Z, f32::INFINITY);
        let (tx, ty) = (Vec3::new(0.6, 0.0, 0.8), Vec3::new(0.0, 0.6, 0.8));
        // instanced
        let obj = Object {
            name: "q".into(),
            meshes: vec![0],
        };
        let inst = build_geometry(vec![quad.clone()], &[0], vec![], vec![(obj, vec![mirror])]);
        // baked into the world
        let mut baked = quad.clone();
        baked.transform(&mirror);
        let world = build_geometry(vec![baked], &[0], vec![0], vec![]);
        for g in [&inst, &world] {
            let h = g.intersect(&down).expect("hit");
            let si0 = g.interaction(&down, &h);
            let mut si = si0;
            g.apply_normal_map(&mut si, &map(ty));
            assert!((si.sh.n - ty).length() < 1e-4, "{:?}", si.sh.n);
            let mut si = si0;
            g.apply_normal_map(&mut si, &map(tx));
            assert!(
                (si.sh.n - Vec3::new(-0.6, 0.0, 0.8)).length() < 1e-4,
                "{:?}",
                si.sh.n
            );
        }
    }

    /// Shadow acne: rays leaving a large plane at grazing angles, from points far from the
    /// origin, must never hit the plane they start on.
    #[test]
    fn no_self_intersection_at_grazing_angles() {
        for scale in [1.0f32, 100.0, 10_000.0] {
            let mut m = plane(scale);
            m.transform(&Transform::rotate(Vec3::new(1.0, 2.0, 0.5), 37.0));
            m.transform(&Transform::translate(Vec3::new(0.3, -0.2, 0.7) * scale));
            let g = build_geometry(vec![m], &[0], vec![0], vec![]);
            let mut rng = Pcg32::new(9, scale as u64);
            let mut self_hits = 0;
            for _ in 0..20_000 {
                // camera ray from above towards a random point on the plane
                let c = g.bounds.center();
                let n = g.meshes[0].vertices(0);
                let ng = (n[1] - n[0]).cross(n[2] - n[0]).normalize();
                let target = c
                    + (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5)
                        * scale
                        * 1.5;
                let target = target - ng * ng.dot(target - c);
                let o = target + ng * scale * 0.5 + Vec3::new(0.1, 0.2, 0.0) * scale;
                let r = Ray::new(o, (target - o).normalize(), f32::INFINITY);
                let Some(h) = g.intersect(&r) else { continue };
                let si = g.interaction(&r, &h);
                // a grazing direction on the side the ray came from
                let f = Frame::from_normal(if si.ng.dot(si.wo) > 0.0 {
                    si.ng
                } else {
                    -si.ng
                });
                let mut d = warp::square_to_uniform_hemisphere(glam::Vec2::new(
                    rng.next_f32() * 0.01,
                    rng.next_f32(),
                ));
                d.z = d.z.max(1e-4);
                let d = f.to_world(d.normalize());
                if g.occluded(&si.spawn_ray(d)) {
                    self_hits += 1;
                }
            }
            assert_eq!(self_hits, 0, "scale {scale}");
        }
    }

    /// Light leaks: at the inside corner where two perpendicular walls meet, rays leaving one
    /// wall towards the other side of the other wall must be blocked.
    #[test]
    fn no_leaks_at_corners() {
        let mut floor = plane(1.0);
        floor.transform(&Transform::rotate(Vec3::X, -90.0)); // faces +y
        let mut wall = plane(1.0);
        wall.transform(&Transform::rotate(Vec3::Y, 90.0));
        wall.transform(&Transform::translate(Vec3::new(-1.0, 1.0, 0.0))); // x = -1, faces +x
        let g = build_geometry(vec![floor, wall], &[0, 0], vec![0, 1], vec![]);
        let mut leaks = 0;
        for i in 0..1000 {
            let eps = 1e-6 * (1 + i) as f32;
            let r = Ray::new(
                Vec3::new(-1.0 + eps, 2.0, 0.1),
                Vec3::new(0.0, -1.0, 0.0),
                f32::INFINITY,
            );
            let Some(h) = g.intersect(&r) else { continue };
            let si = g.interaction(&r, &h);
            // towards a point behind the wall, below the floor level? no: beyond the wall
            let target = Vec3::new(-3.0, 0.5, 0.1);
            let sr = si.spawn_ray_to(target);
            if !g.occluded(&sr) {
                leaks += 1;
            }
        }
        assert_eq!(leaks, 0);
    }
}
