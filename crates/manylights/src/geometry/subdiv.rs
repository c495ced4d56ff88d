//! Loop subdivision of triangle meshes (Loop 1987, as pbrt-v4's `loopsubdiv` shape does):
//! every level splits each triangle into four; old ("even") vertices move to
//! (1 − nβ)·v + β·Σ neighbours (β = 3/16 for valence 3, else 3/(8n)), new ("odd") edge
//! vertices are 3/8 of the edge's ends plus 1/8 of the two opposite vertices. Boundary
//! rules: a boundary vertex moves to ¾·v + ⅛ of its two boundary neighbours, a boundary
//! edge vertex is the edge's midpoint. After the last level every vertex is pushed to its
//! limit position (interior: γ = 1/(n + 3/(8β)), (1 − nγ)·v + γ·Σ neighbours; boundary:
//! ⅗·v + ⅕ of its boundary neighbours).
//!
//! Non-manifold input does not fail: an edge shared by more than two triangles is split at
//! its midpoint, and a vertex on such an edge, or with other than two boundary edges (a
//! corner where two boundaries meet), keeps its position.

use glam::Vec3;
use std::collections::HashMap;

/// Per edge (lower vertex index first): how many triangles use it and up to two opposite
/// vertices.
struct EdgeInfo {
    faces: u32,
    opposite: [u32; 2],
    /// Index of the new vertex on this edge.
    mid: u32,
}

/// One level's vertex neighbourhoods.
struct Rings {
    sum: Vec<Vec3>,
    valence: Vec<u32>,
    boundary_sum: Vec<Vec3>,
    boundary_edges: Vec<u32>,
    /// On an edge with more than two faces.
    irregular: Vec<bool>,
}

fn edges(indices: &[[u32; 3]], nv: u32) -> HashMap<(u32, u32), EdgeInfo> {
    let mut e: HashMap<(u32, u32), EdgeInfo> = HashMap::with_capacity(indices.len() * 2);
    let mut next = nv;
    for t in indices {
        for k in 0..3 {
            let (a, b, c) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
            let key = (a.min(b), a.max(b));
            let info = e.entry(key).or_insert_with(|| {
                next += 1;
                EdgeInfo {
                    faces: 0,
                    opposite: [c, c],
                    mid: next - 1,
                }
            });
            if info.faces < 2 {
                info.opposite[info.faces as usize] = c;
            }
            info.faces += 1;
        }
    }
    e
}

fn rings(p: &[Vec3], e: &HashMap<(u32, u32), EdgeInfo>) -> Rings {
    let n = p.len();
    let mut r = Rings {
        sum: vec![Vec3::ZERO; n],
        valence: vec![0; n],
        boundary_sum: vec![Vec3::ZERO; n],
        boundary_edges: vec![0; n],
        irregular: vec![false; n],
    };
    for (&(a, b), info) in e {
        let (a, b) = (a as usize, b as usize);
        r.sum[a] += p[b];
        r.sum[b] += p[a];
        r.valence[a] += 1;
        r.valence[b] += 1;
        match info.faces {
            1 => {
                r.boundary_sum[a] += p[b];
                r.boundary_sum[b] += p[a];
                r.boundary_edges[a] += 1;
                r.boundary_edges[b] += 1;
            }
            2 => {}
            _ => {
                r.irregular[a] = true;
                r.irregular[b] = true;
            }
        }
    }
    r
}

fn beta(n: u32) -> f32 {
    if n == 3 {
        3.0 / 16.0
    } else {
        3.0 / (8.0 * n as f32)
    }
}

/// `levels` rounds of Loop subdivision of a mesh (indices must be in range), vertices
/// pushed to the limit surface at the end. Triangle count: 4^levels × the input's.
pub fn loop_subdivide(
    positions: &[Vec3],
    indices: &[[u32; 3]],
    levels: u32,
) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut p = positions.to_vec();
    let mut tris = indices.to_vec();
    if levels == 0 || tris.is_empty() {
        return (p, tris);
    }
    for _ in 0..levels {
        let nv = p.len() as u32;
        let e = edges(&tris, nv);
        let r = rings(&p, &e);
        let mut q = vec![Vec3::ZERO; nv as usize + e.len()];
        // even vertices
        for v in 0..nv as usize {
            q[v] = if r.irregular[v] || r.valence[v] == 0 {
                p[v]
            } else if r.boundary_edges[v] == 0 {
                let n = r.valence[v];
                let b = beta(n);
                p[v] * (1.0 - n as f32 * b) + r.sum[v] * b
            } else if r.boundary_edges[v] == 2 {
                p[v] * 0.75 + r.boundary_sum[v] * 0.125
            } else {
                p[v]
            };
        }
        // odd vertices
        for (&(a, b), info) in &e {
            let (pa, pb) = (p[a as usize], p[b as usize]);
            q[info.mid as usize] = if info.faces == 2 {
                let [c, d] = info.opposite;
                (pa + pb) * 0.375 + (p[c as usize] + p[d as usize]) * 0.125
            } else {
                (pa + pb) * 0.5
            };
        }
        let mid = |a: u32, b: u32| e[&(a.min(b), a.max(b))].mid;
        let mut next = Vec::with_capacity(tris.len() * 4);
        for &[a, b, c] in &tris {
            let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
            next.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        p = q;
        tris = next;
    }
    // limit positions
    let e = edges(&tris, p.len() as u32);
    let r = rings(&p, &e);
    let limit: Vec<Vec3> = (0..p.len())
        .map(|v| {
            if r.irregular[v] || r.valence[v] == 0 {
                p[v]
            } else if r.boundary_edges[v] == 0 {
                let n = r.valence[v];
                let g = 1.0 / (n as f32 + 3.0 / (8.0 * beta(n)));
                p[v] * (1.0 - n as f32 * g) + r.sum[v] * g
            } else if r.boundary_edges[v] == 2 {
                p[v] * 0.6 + r.boundary_sum[v] * 0.2
            } else {
                p[v]
            }
        })
        .collect();
    (limit, tris)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetrahedron() -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let p = vec![
            Vec3::new(1.0, 1.0, 1.0),
            Vec3::new(1.0, -1.0, -1.0),
            Vec3::new(-1.0, 1.0, -1.0),
            Vec3::new(-1.0, -1.0, 1.0),
        ];
        // outward winding
        let t = vec![[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]];
        (p, t)
    }

    /// The unit cube, two triangles per face (vertices of valence 4, 5 and 6).
    fn cube() -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let m = crate::geometry::shapes::cube();
        // shapes::cube has separate vertices per face: weld them
        let mut p: Vec<Vec3> = Vec::new();
        let mut map = Vec::new();
        for v in &m.positions {
            let i = p
                .iter()
                .position(|q| (*q - *v).length() < 1e-6)
                .unwrap_or_else(|| {
                    p.push(*v);
                    p.len() - 1
                });
            map.push(i as u32);
        }
        let t = m
            .indices
            .iter()
            .map(|t| t.map(|i| map[i as usize]))
            .collect();
        (p, t)
    }

    /// Largest angle between the normals of two triangles sharing an edge.
    fn max_crease_deg(p: &[Vec3], t: &[[u32; 3]]) -> f32 {
        let n: Vec<Vec3> = t
            .iter()
            .map(|t| {
                let v = t.map(|i| p[i as usize]);
                (v[1] - v[0]).cross(v[2] - v[0]).normalize()
            })
            .collect();
        let mut by_edge: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
        for (k, t) in t.iter().enumerate() {
            for j in 0..3 {
                let (a, b) = (t[j], t[(j + 1) % 3]);
                by_edge.entry((a.min(b), a.max(b))).or_default().push(k);
            }
        }
        by_edge
            .values()
            .filter(|f| f.len() == 2)
            .map(|f| n[f[0]].dot(n[f[1]]).clamp(-1.0, 1.0).acos().to_degrees())
            .fold(0.0, f32::max)
    }

    #[test]
    fn counts_are_four_to_the_levels() {
        for (p, t) in [tetrahedron(), cube()] {
            for levels in 0..4u32 {
                let (q, s) = loop_subdivide(&p, &t, levels);
                assert_eq!(s.len(), t.len() * 4usize.pow(levels));
                // a closed mesh: V − E + F = 2 with E = 3F/2
                let f = s.len() as i64;
                assert_eq!(q.len() as i64 - 3 * f / 2 + f, 2, "levels {levels}");
                assert!(s.iter().flatten().all(|&i| (i as usize) < q.len()));
            }
        }
    }

    /// The surface converges: creases between neighbouring triangles shrink (about halving
    /// per level once the extraordinary vertices are isolated: a smooth limit), and the limit point of an original vertex is the same
    /// whatever the level it is computed at.
    #[test]
    fn converges_to_a_smooth_limit() {
        for (name, (p, t)) in [("tetrahedron", tetrahedron()), ("cube", cube())] {
            let mut last = max_crease_deg(&p, &t);
            let mut limits: Vec<Vec<Vec3>> = Vec::new();
            for levels in 1..=5u32 {
                let (q, s) = loop_subdivide(&p, &t, levels);
                let c = max_crease_deg(&q, &s);
                // measured: tetrahedron 92°, 65°, 39°, 22°, 11° at levels 1–5
                let ratio = if levels >= 3 { 0.65 } else { 0.9 };
                assert!(
                    c < ratio * last,
                    "{name} level {levels}: crease {c}° after {last}°"
                );
                last = c;
                limits.push(q[..p.len()].to_vec());
                // the orientation survives (normals point away from the centre)
                let centre = q.iter().copied().sum::<Vec3>() / q.len() as f32;
                for tri in &s {
                    let v = tri.map(|i| q[i as usize]);
                    let n = (v[1] - v[0]).cross(v[2] - v[0]);
                    assert!(n.dot(v[0] - centre) > 0.0, "{name}: inward triangle");
                }
            }
            assert!(last < 15.0, "{name}: crease {last}° after 5 levels");
            for l in &limits[1..] {
                for (a, b) in l.iter().zip(&limits[0]) {
                    assert!((*a - *b).length() < 1e-4, "{name}: limit moved {a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn boundaries_and_non_manifold_input() {
        // a square of two triangles: its boundary follows the boundary rules
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        let t = vec![[0, 1, 2], [0, 2, 3]];
        let (q, s) = loop_subdivide(&p, &t, 3);
        assert_eq!(s.len(), 2 * 64);
        assert!(q.iter().all(|v| v.z == 0.0 && v.is_finite()));
        // corner 1, one level: ¾(1, 0) + ⅛((0, 0) + (1, 1)) = (0.875, 0.125); then its limit
        // ⅗ of that + ⅕ of its new boundary neighbours (0.5, 0) and (1, 0.5)
        let (q1, _) = loop_subdivide(&p, &t, 1);
        assert!(
            (q1[1] - Vec3::new(0.825, 0.175, 0.0)).length() < 1e-6,
            "{}",
            q1[1]
        );
        // three triangles on one edge: no panic, counts hold
        let p = vec![
            Vec3::ZERO,
            Vec3::X,
            Vec3::Y,
            Vec3::Z,
            Vec3::new(0.5, -1.0, 0.3),
        ];
        let t = vec![[0, 1, 2], [1, 0, 3], [0, 1, 4]];
        let (q, s) = loop_subdivide(&p, &t, 2);
        assert_eq!(s.len(), 3 * 16);
        assert!(q.iter().all(|v| v.is_finite()));
        // the shared edge's ends stay where they were
        assert_eq!(q[0], Vec3::ZERO);
        assert_eq!(q[1], Vec3::X);
    }
}
