//! Triangle meshes: the one kind of geometry the ray tracer intersects. Analytic shapes
//! (rectangles, cubes, spheres, disks) are tessellated into meshes by [`super::shapes`].

use crate::math::{Bounds3, Transform};
use glam::{Vec2, Vec3, Vec4};

/// Index of a mesh in [`super::Geometry::meshes`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct MeshId(pub u32);

/// Index of a material in the scene's material list.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct MaterialId(pub u32);

/// A triangle mesh in its own object space.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub name: String,
    pub positions: Vec<Vec3>,
    /// Per-vertex shading normals; empty for flat shading.
    pub normals: Vec<Vec3>,
    /// Per-vertex texture coordinates; empty when the mesh has none.
    pub uvs: Vec<Vec2>,
    /// Per-vertex tangents for normal mapping (xyz: unit tangent along +u; w = ±1, the
    /// handedness: bitangent = w · normal × tangent, pointing towards −v, glTF's
    /// convention). Empty unless the mesh's material has a normal map.
    pub tangents: Vec<Vec4>,
    pub indices: Vec<[u32; 3]>,
    pub material: MaterialId,
}

/// Largest vertex coordinate kept: beyond it f32 resolves nothing usefully (steps of 6e4
/// units), and the BVH builder's surface areas overflow (a fuzzed glb with a vertex at 3e19
/// made obvhs index out of bounds). Vertices beyond it count as non-finite.
pub const MAX_COORDINATE: f32 = 1e12;

/// What [`Mesh::sanitize`] had to remove or repair.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SanitizeReport {
    /// Vertices with a NaN, an infinity or a coordinate beyond [`MAX_COORDINATE`].
    pub non_finite_vertices: usize,
    pub degenerate_triangles: usize,
    pub out_of_range_triangles: usize,
    pub bad_normals: usize,
}

impl SanitizeReport {
    pub fn is_clean(&self) -> bool {
        *self == SanitizeReport::default()
    }
}

impl Mesh {
    pub fn triangle_count(&self) -> usize {
        self.indices.len()
    }

    pub fn bounds(&self) -> Bounds3 {
        let mut b = Bounds3::EMPTY;
        for p in &self.positions {
            b.extend(*p);
        }
        b
    }

    #[inline]
    pub fn vertices(&self, tri: usize) -> [Vec3; 3] {
        let [a, b, c] = self.indices[tri];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    pub fn area(&self, tri: usize) -> f32 {
        let [a, b, c] = self.vertices(tri);
        0.5 * (b - a).cross(c - a).length()
    }

    /// Applies `t` to positions and normals in place.
    pub fn transform(&mut self, t: &Transform) {
        for p in &mut self.positions {
            *p = t.point(*p);
        }
        for n in &mut self.normals {
            *n = t.normal(*n).normalize_or_zero();
        }
        let flip = if t.swaps_handedness() { -1.0 } else { 1.0 };
        for tg in &mut self.tangents {
            let v = t.vector(tg.truncate()).normalize_or_zero();
            *tg = v.extend(tg.w * flip);
        }
    }

    /// Reverses the winding of every triangle (flips geometric normals), shading normals
    /// kept.
    pub fn reverse_winding(&mut self) {
        for t in &mut self.indices {
            t.swap(1, 2);
        }
    }

    /// Reverses the winding of every triangle (flips geometric normals) and negates shading normals.
    pub fn flip(&mut self) {
        self.reverse_winding();
        for n in &mut self.normals {
            *n = -*n;
        }
        // the normal is negated, so w flips to keep the bitangent where it was
        for tg in &mut self.tangents {
            tg.w = -tg.w;
        }
    }

    /// Drops triangles that cannot be rendered (indices out of range, a non-finite vertex,
    /// zero area) and repairs attribute arrays of the wrong length, so that nothing downstream
    /// sees a NaN. Returns what was changed, for the loader's warning list.
    pub fn sanitize(&mut self) -> SanitizeReport {
        let mut rep = SanitizeReport::default();
        let n = self.positions.len();
        let bad_vertex: Vec<bool> = self
            .positions
            .iter()
            // (max_element skips a NaN: test finiteness first)
            .map(|p| !p.is_finite() || p.abs().max_element() > MAX_COORDINATE)
            .collect();
        rep.non_finite_vertices = bad_vertex.iter().filter(|&&b| b).count();
        if !self.normals.is_empty() && self.normals.len() != n {
            rep.bad_normals += self.normals.len().abs_diff(n);
            self.normals.clear();
        }
        if !self.uvs.is_empty() && self.uvs.len() != n {
            self.uvs.clear();
        }
        if !self.tangents.is_empty() && (self.tangents.len() != n || self.uvs.is_empty()) {
            self.tangents.clear();
        }
        for tg in &mut self.tangents {
            let v = tg.truncate();
            if !tg.is_finite() || v.length_squared() < 1e-20 {
                *tg = Vec4::ZERO; // zero tangent: the hit falls back to the uv derivative
            } else {
                *tg = v.normalize().extend(if tg.w < 0.0 { -1.0 } else { 1.0 });
            }
        }
        for nn in &mut self.normals {
            if !nn.is_finite() || nn.length_squared() < 1e-20 {
                rep.bad_normals += 1;
                *nn = Vec3::ZERO; // zero normal: the hit falls back to the face normal
            } else {
                *nn = nn.normalize();
            }
        }
        for uv in &mut self.uvs {
            if !uv.is_finite() {
                *uv = Vec2::ZERO;
            }
        }
        let positions = &self.positions;
        self.indices.retain(|t| {
            if t.iter().any(|&i| i as usize >= n) {
                rep.out_of_range_triangles += 1;
                return false;
            }
            if t.iter().any(|&i| bad_vertex[i as usize]) {
                return false;
            }
            let [a, b, c] = [
                positions[t[0] as usize],
                positions[t[1] as usize],
                positions[t[2] as usize],
            ];
            let cr = (b - a).cross(c - a);
            if !(cr.length_squared() > 0.0) || !cr.is_finite() {
                rep.degenerate_triangles += 1;
                return false;
            }
            true
        });
        rep
    }

    /// Computes smooth area-weighted vertex normals (used when a format asks for smoothing
    /// but supplies none).
    pub fn compute_smooth_normals(&mut self) {
        let mut normals = vec![Vec3::ZERO; self.positions.len()];
        for t in &self.indices {
            let [a, b, c] = [
                self.positions[t[0] as usize],
                self.positions[t[1] as usize],
                self.positions[t[2] as usize],
            ];
            let n = (b - a).cross(c - a);
            for &i in t {
                normals[i as usize] += n;
            }
        }
        for n in &mut normals {
            *n = n.normalize_or_zero();
        }
        self.normals = normals;
    }

    /// Computes smooth vertex normals weighting each face's normal by its angle at the
    /// vertex (Thürmer & Wüthrich 1998), as Mitsuba does for a PLY or OBJ mesh without
    /// normals unless `face_normals` is set.
    pub fn compute_angle_weighted_normals(&mut self) {
        let nv = self.positions.len();
        let mut normals = vec![Vec3::ZERO; nv];
        for t in &self.indices {
            if t.iter().any(|&i| i as usize >= nv) {
                continue;
            }
            let p = t.map(|i| self.positions[i as usize]);
            let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
            if n == Vec3::ZERO || !n.is_finite() {
                continue;
            }
            for k in 0..3 {
                let d0 = (p[(k + 1) % 3] - p[k]).normalize_or_zero();
                let d1 = (p[(k + 2) % 3] - p[k]).normalize_or_zero();
                let angle = d0.dot(d1).clamp(-1.0, 1.0).acos();
                if angle.is_finite() {
                    normals[t[k] as usize] += n * angle;
                }
            }
        }
        for n in &mut normals {
            *n = n.normalize_or_zero();
        }
        self.normals = normals;
    }

    /// Per-vertex tangents from the texture coordinates, for a normal map when the file
    /// gives none: each triangle's ∂p/∂u and ∂p/∂v summed at its vertices, ∂p/∂u made
    /// orthogonal to the vertex normal (Gram–Schmidt), and the handedness chosen so that
    /// the bitangent n × t · w points along −∂p/∂v (image up: glTF's v runs down the image).
    /// This is what MikkTSpace approximates, without its splitting of vertices at seams.
    /// Does nothing without texture coordinates.
    pub fn compute_tangents(&mut self) {
        let nv = self.positions.len();
        if self.uvs.len() != nv || nv == 0 {
            return;
        }
        let mut tu = vec![Vec3::ZERO; nv];
        let mut tv = vec![Vec3::ZERO; nv];
        let mut face_n = vec![Vec3::ZERO; nv];
        for t in &self.indices {
            if t.iter().any(|&i| i as usize >= nv) {
                continue;
            }
            let p = t.map(|i| self.positions[i as usize]);
            let w = t.map(|i| self.uvs[i as usize]);
            let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
            let (d1, d2) = (w[1] - w[0], w[2] - w[0]);
            let det = d1.x * d2.y - d1.y * d2.x;
            if !(det.abs() > 1e-20) {
                continue;
            }
            // ∂p/∂u and ∂p/∂v, weighted by the triangle's area (|e1 × e2| = |det|·|∂p/∂u × ∂p/∂v|)
            let r = 1.0 / det;
            let dpdu = (e1 * d2.y - e2 * d1.y) * r;
            let dpdv = (e2 * d1.x - e1 * d2.x) * r;
            let area = e1.cross(e2).length();
            if !(dpdu.is_finite() && dpdv.is_finite()) {
                continue;
            }
            let (su, sv) = (dpdu.normalize_or_zero(), dpdv.normalize_or_zero());
            for &i in t {
                tu[i as usize] += su * area;
                tv[i as usize] += sv * area;
                face_n[i as usize] += e1.cross(e2);
            }
        }
        self.tangents = (0..nv)
            .map(|i| {
                let n = match self.normals.get(i) {
                    Some(n) if n.length_squared() > 0.5 => *n,
                    _ => face_n[i].normalize_or_zero(),
                };
                let t = (tu[i] - n * n.dot(tu[i])).normalize_or_zero();
                if t == Vec3::ZERO || !t.is_finite() {
                    return Vec4::ZERO;
                }
                let w = if n.cross(t).dot(tv[i]) > 0.0 {
                    -1.0
                } else {
                    1.0
                };
                t.extend(w)
            })
            .collect();
    }

    /// Approximate heap memory in bytes.
    pub fn memory_bytes(&self) -> usize {
        self.positions.len() * 12
            + self.normals.len() * 12
            + self.uvs.len() * 8
            + self.tangents.len() * 16
            + self.indices.len() * 12
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sanitize_drops_bad_triangles() {
        let mut m = Mesh {
            positions: vec![
                Vec3::ZERO,
                Vec3::X,
                Vec3::Y,
                Vec3::new(f32::NAN, 0.0, 0.0),
                Vec3::X * 2.0,
                Vec3::new(0.0, 3e19, 0.0),
            ],
            indices: vec![[0, 1, 2], [0, 1, 3], [0, 1, 4], [0, 1, 9], [0, 1, 5]],
            ..Default::default()
        };
        let r = m.sanitize();
        assert_eq!(m.indices, vec![[0, 1, 2]]);
        assert_eq!(r.non_finite_vertices, 2);
        assert_eq!(r.degenerate_triangles, 1);
        assert_eq!(r.out_of_range_triangles, 1);
    }
}
