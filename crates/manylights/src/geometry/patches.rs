//! Planar patches: each mesh's coplanar triangles merged into convex polygons (a rectangle's
//! two triangles, a cube's faces, a tessellated disk), so that a solver can prove a whole
//! cone of rays blocked by one opaque polygon: lightcuts uses it to drop a cluster of
//! directional lights (sun and sky behind a wall) whose every direction meets the wall its
//! representative's shadow ray hit — the cluster's exact contribution, zero, instead of an
//! error bound that ignores visibility.
//!
//! A group of coplanar triangles becomes one polygon only when the triangles tile their
//! convex hull exactly (their areas add up to the hull's); otherwise each triangle is its own
//! patch. Built once, on first use ([`super::Geometry::patches`]).

use super::{Geometry, Hit, Mesh};
use glam::{DVec2, Vec3};
use std::collections::HashMap;

/// Largest group of coplanar triangles merged (bigger planar groups stay triangles).
const MAX_GROUP: usize = 4096;

/// One mesh's patches: triangle → polygon (`NONE`: the triangle alone), polygons' vertices
/// in the mesh's own space.
#[derive(Clone, Debug, Default)]
pub struct MeshPatches {
    tri_patch: Vec<u32>,
    /// Polygon p's vertices are `verts[start[p]..start[p + 1]]`, in order around it.
    start: Vec<u32>,
    verts: Vec<Vec3>,
}

const NONE: u32 = u32::MAX;

/// Patches of every mesh of a [`Geometry`], by global mesh index.
#[derive(Clone, Debug, Default)]
pub struct Patches {
    pub meshes: Vec<MeshPatches>,
}

impl Patches {
    pub fn build(meshes: &[Mesh]) -> Patches {
        Patches {
            meshes: meshes.iter().map(MeshPatches::build).collect(),
        }
    }
}

impl MeshPatches {
    fn build(mesh: &Mesh) -> MeshPatches {
        let n = mesh.triangle_count();
        let mut out = MeshPatches {
            tri_patch: vec![NONE; n],
            start: vec![0],
            verts: Vec::new(),
        };
        let scale = mesh.bounds().diagonal().length().max(1e-20);
        // group by plane: the unit normal with its largest component made positive, and the
        // offset, both quantised (a plane split across two bins only loses a merge)
        let mut groups: HashMap<[i64; 4], Vec<u32>> = HashMap::new();
        for t in 0..n {
            let [a, b, c] = mesh.vertices(t);
            let cr = (b - a).cross(c - a);
            let len = cr.length();
            if !(len > 1e-12 * scale * scale) {
                continue;
            }
            let mut nn = cr / len;
            let big = if nn.x.abs() >= nn.y.abs() && nn.x.abs() >= nn.z.abs() {
                nn.x
            } else if nn.y.abs() >= nn.z.abs() {
                nn.y
            } else {
                nn.z
            };
            if big < 0.0 {
                nn = -nn;
            }
            let d = nn.dot(a) / scale;
            let q = |x: f32| (x as f64 * 1e5).round() as i64;
            groups
                .entry([q(nn.x), q(nn.y), q(nn.z), q(d)])
                .or_default()
                .push(t as u32);
        }
        let mut keys: Vec<_> = groups.keys().copied().collect();
        keys.sort_unstable(); // deterministic patch order
        for k in keys {
            let tris = &groups[&k];
            if tris.len() < 2 || tris.len() > MAX_GROUP {
                continue;
            }
            if let Some(poly) = convex_tiling(mesh, tris) {
                let p = (out.start.len() - 1) as u32;
                out.verts.extend(poly);
                out.start.push(out.verts.len() as u32);
                for &t in tris {
                    out.tri_patch[t as usize] = p;
                }
            }
        }
        out
    }
}

/// The convex hull of coplanar triangles (vertices in order) if they tile it: their areas add
/// up to the hull's.
fn convex_tiling(mesh: &Mesh, tris: &[u32]) -> Option<Vec<Vec3>> {
    let [a, b, c] = mesh.vertices(tris[0] as usize);
    let n = (b - a).cross(c - a).normalize();
    let u = (b - a).normalize();
    let v = n.cross(u);
    let mut pts: Vec<(DVec2, Vec3)> = Vec::with_capacity(3 * tris.len());
    let proj = |p: Vec3| DVec2::new((p - a).dot(u) as f64, (p - a).dot(v) as f64);
    let mut area = 0.0f64;
    for &t in tris {
        let [p0, p1, p2] = mesh.vertices(t as usize).map(|p| (proj(p), p));
        area += 0.5 * (p1.0 - p0.0).perp_dot(p2.0 - p0.0).abs();
        pts.extend([p0, p1, p2]);
    }
    // Andrew's monotone chain, counter-clockwise, collinear points dropped
    pts.sort_by(|x, y| x.0.x.total_cmp(&y.0.x).then(x.0.y.total_cmp(&y.0.y)));
    pts.dedup_by(|x, y| x.0 == y.0);
    if pts.len() < 3 {
        return None;
    }
    let cross = |o: DVec2, p: DVec2, q: DVec2| (p - o).perp_dot(q - o);
    let mut hull: Vec<(DVec2, Vec3)> = Vec::with_capacity(pts.len() + 1);
    for pass in 0..2 {
        let floor = hull.len();
        let iter: Box<dyn Iterator<Item = &(DVec2, Vec3)>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= floor + 2
                && cross(hull[hull.len() - 2].0, hull[hull.len() - 1].0, p.0) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop(); // the last point starts the other chain
    }
    if hull.len() < 3 {
        return None;
    }
    let mut hull_area = 0.0;
    for i in 0..hull.len() {
        hull_area += hull[i].0.perp_dot(hull[(i + 1) % hull.len()].0);
    }
    let hull_area = 0.5 * hull_area;
    ((hull_area - area).abs() <= 1e-6 * hull_area).then(|| hull.into_iter().map(|h| h.1).collect())
}

/// The pyramid from a point through a patch: its sides' unit normals, pointing in, and the
/// patch's plane (unit normal pointing away from the point, and its distance).
#[derive(Clone, Copy, Debug)]
struct Pyramid {
    sides: (u32, u32),
    plane: Vec3,
    dist: f32,
}

/// Pyramids already built while shading one point: a point's shadow rays meet the same few
/// walls again and again. Keyed by instance, mesh, patch (or triangle) and apex.
#[derive(Default)]
pub struct PyramidCache {
    keys: Vec<(u32, u32, u32, Vec3)>,
    /// `None`: no pyramid (cut-outs, a degenerate side, the apex in the patch's plane).
    pyramids: Vec<Option<Pyramid>>,
    sides: Vec<Vec3>,
}

impl PyramidCache {
    pub fn clear(&mut self) {
        self.keys.clear();
        self.pyramids.clear();
        self.sides.clear();
    }
}

/// Which patch a triangle is on: instance, mesh, and polygon (or the triangle, flagged).
pub type PatchKey = [u32; 3];

impl Geometry {
    /// The patch the triangle `hit` is on.
    pub fn patch_key(&self, hit: &Hit) -> PatchKey {
        let mp = &self.patches().meshes[hit.mesh as usize];
        let patch = mp.tri_patch.get(hit.tri as usize).copied().unwrap_or(NONE);
        let id = if patch != NONE {
            patch
        } else {
            hit.tri | 0x8000_0000
        };
        [hit.instance, hit.mesh, id]
    }

    /// The pyramid from `o` through the opaque patch of the triangle `hit` is on, from
    /// `cache` or built into it.
    fn pyramid(&self, cache: &mut PyramidCache, hit: &Hit, o: Vec3) -> Option<Pyramid> {
        let mp = &self.patches().meshes[hit.mesh as usize];
        let patch = mp.tri_patch.get(hit.tri as usize).copied().unwrap_or(NONE);
        let [instance, mesh, id] = self.patch_key(hit);
        let key = (instance, mesh, id, o);
        if let Some(i) = cache.keys.iter().position(|k| *k == key) {
            return cache.pyramids[i];
        }
        let p = self.build_pyramid(cache, mp, patch, hit, o);
        cache.keys.push(key);
        cache.pyramids.push(p);
        p
    }

    fn build_pyramid(
        &self,
        cache: &mut PyramidCache,
        mp: &MeshPatches,
        patch: u32,
        hit: &Hit,
        o: Vec3,
    ) -> Option<Pyramid> {
        if let Some(Some(_)) = self.alpha.get(hit.mesh as usize) {
            return None; // cut-outs let rays through
        }
        let tri;
        let local: &[Vec3] = if patch != NONE {
            &mp.verts[mp.start[patch as usize] as usize..mp.start[patch as usize + 1] as usize]
        } else {
            tri = self.meshes[hit.mesh as usize].vertices(hit.tri as usize);
            &tri
        };
        let inst = &self.accel.instances[hit.instance as usize];
        let world = |p: Vec3| {
            if inst.identity {
                p - o
            } else {
                inst.to_world.point(p) - o
            }
        };
        let (q0, q1, q2) = (world(local[0]), world(local[1]), world(local[2]));
        let mut plane = (q1 - q0).cross(q2 - q0).normalize_or_zero();
        let mut dist = plane.dot(q0);
        if dist < 0.0 {
            (plane, dist) = (-plane, -dist);
        }
        if !(dist > 1e-6 * q0.length()) {
            return None;
        }
        let mut centroid = Vec3::ZERO;
        for &p in local {
            centroid += world(p);
        }
        let start = cache.sides.len() as u32;
        let mut a = world(local[local.len() - 1]);
        for &p in local {
            let b = world(p);
            let n = a.cross(b).normalize_or_zero();
            if n == Vec3::ZERO {
                cache.sides.truncate(start as usize);
                return None;
            }
            cache
                .sides
                .push(if n.dot(centroid) >= 0.0 { n } else { -n });
            a = b;
        }
        Some(Pyramid {
            sides: (start, cache.sides.len() as u32),
            plane,
            dist,
        })
    }

    /// Whether every ray from `o` with a direction in the cone (unit `axis`, half angle with
    /// cosine `cos_half` > 0) meets an opaque patch within `tmax`: the one `hit` is on, or
    /// that one and the next across the one side of its pyramid the cone crosses (a room's
    /// corner: floor and wall). The cone must lie inside every side of the first pyramid
    /// but that one, H; past H, inside the second pyramid — each of its sides either holds
    /// the whole cone or, with H, bounds a wedge the cone misses (the shared edge's side
    /// is H itself, reversed).
    #[allow(clippy::too_many_arguments)] // the cone, the ray and the cache, each used
    pub fn cone_meets_patch(
        &self,
        cache: &mut PyramidCache,
        hit: &Hit,
        o: Vec3,
        axis: Vec3,
        cos_half: f32,
        tmax: f32,
    ) -> bool {
        self.cone_meets_patches(cache, hit, o, axis, cos_half, tmax) > 0
    }

    /// [`Self::cone_meets_patch`], as the number of patches that block the cone: 0 (it is
    /// not blocked), 1 (the one `hit` is on) or 2 (that one and the next).
    #[allow(clippy::too_many_arguments)] // the cone, the ray and the cache, each used
    pub fn cone_meets_patches(
        &self,
        cache: &mut PyramidCache,
        hit: &Hit,
        o: Vec3,
        axis: Vec3,
        cos_half: f32,
        tmax: f32,
    ) -> u8 {
        if !(cos_half > 0.0) {
            return 0;
        }
        let sin_half = (1.0 - cos_half * cos_half).max(0.0).sqrt();
        // a margin for rounding: the test may only err towards "not blocked"
        let need = sin_half + 1e-5;
        let Some(k1) = self.pyramid(cache, hit, o) else {
            return 0;
        };
        let mut crossed: Option<Vec3> = None;
        for &n in &cache.sides[k1.sides.0 as usize..k1.sides.1 as usize] {
            if n.dot(axis) < need {
                if crossed.is_some() {
                    return 0;
                }
                crossed = Some(n);
            }
        }
        let Some(h) = crossed else {
            return 1;
        };
        // the cone's direction farthest past H finds the second patch
        let perp = (h - axis * h.dot(axis)).normalize_or_zero();
        let w = (axis * cos_half - perp * sin_half).normalize_or_zero();
        let Some(hit2) = self.intersect(&super::Ray::new(o, w, tmax)) else {
            return 0;
        };
        let Some(k2) = self.pyramid(cache, &hit2, o) else {
            return 0;
        };
        if k2.sides == k1.sides {
            return 0; // the same patch
        }
        let inside = cache.sides[k2.sides.0 as usize..k2.sides.1 as usize]
            .iter()
            .all(|&n| {
                if n.dot(axis) >= need {
                    return true;
                }
                let m = h + n;
                let len = m.length();
                len < 1e-5 || m.dot(axis) >= need * len
            });
        if inside {
            2
        } else {
            0
        }
    }

    /// Whether every segment from `o` to a point of the box meets the patch `hit` is on:
    /// the box's corners are inside the pyramid from `o` through the patch, and beyond the
    /// patch's plane (by a margin that covers shadow rays stopping short of their light).
    pub fn box_behind_patch(
        &self,
        cache: &mut PyramidCache,
        hit: &Hit,
        o: Vec3,
        bmin: Vec3,
        bmax: Vec3,
    ) -> bool {
        let Some(k) = self.pyramid(cache, hit, o) else {
            return false;
        };
        let corners: [Vec3; 8] = std::array::from_fn(|i| {
            Vec3::new(
                if i & 1 == 0 { bmin.x } else { bmax.x },
                if i & 2 == 0 { bmin.y } else { bmax.y },
                if i & 4 == 0 { bmin.z } else { bmax.z },
            ) - o
        });
        corners.iter().all(|c| {
            let l = c.length();
            k.plane.dot(*c) >= k.dist + 1e-3 * l
                && cache.sides[k.sides.0 as usize..k.sides.1 as usize]
                    .iter()
                    .all(|n| n.dot(*c) >= 1e-5 * l)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes;

    #[test]
    fn rectangles_cubes_and_disks_merge_into_convex_polygons() {
        let rect = shapes::rectangle();
        let p = MeshPatches::build(&rect);
        assert_eq!(p.start.len(), 2);
        assert_eq!(p.verts.len(), 4);
        let cube = shapes::cube();
        let p = MeshPatches::build(&cube);
        assert_eq!(p.start.len(), 7, "six faces");
        assert!(p.tri_patch.iter().all(|&t| t != NONE));
        let p = MeshPatches::build(&shapes::disk(48));
        assert_eq!(p.start.len(), 2, "one polygon");
        assert!(p.tri_patch.iter().all(|&t| t == 0));
        // an L of three squares is not convex: its triangles stay apart
        let mut l = Mesh::default();
        for (x, y) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)] {
            let b = l.positions.len() as u32;
            l.positions.extend([
                Vec3::new(x, y, 0.0),
                Vec3::new(x + 1.0, y, 0.0),
                Vec3::new(x + 1.0, y + 1.0, 0.0),
                Vec3::new(x, y + 1.0, 0.0),
            ]);
            l.indices.extend([[b, b + 1, b + 2], [b, b + 2, b + 3]]);
        }
        let p = MeshPatches::build(&l);
        assert_eq!(p.start.len(), 1);
    }
}
