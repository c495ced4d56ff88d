//! Tessellation of Mitsuba's analytic shapes into meshes, in their canonical object spaces:
//! `rectangle` [-1,1]² at z = 0 facing +z, `cube` [-1,1]³ facing outwards, `sphere` of a
//! centre and radius, `disk` the unit disk at z = 0 facing +z, `cylinder` around +z.
//!
//! Flat shapes are exact after tessellation. Curved ones get smooth per-vertex normals
//! (the exact normal of the analytic surface at each vertex), fine enough that the
//! difference from the analytic surface is below a pixel at usual resolutions.

use super::mesh::Mesh;
use crate::math::PI;
use glam::{Vec2, Vec3};

pub fn rectangle() -> Mesh {
    Mesh {
        name: "rectangle".into(),
        positions: vec![
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(-1.0, 1.0, 0.0),
        ],
        normals: vec![],
        uvs: vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ],
        indices: vec![[0, 1, 2], [2, 3, 0]],
        ..Default::default()
    }
}

pub fn cube() -> Mesh {
    let mut m = Mesh {
        name: "cube".into(),
        ..Default::default()
    };
    // each face: normal axis, sign
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let n = Vec3::from_array({
                let mut a = [0.0; 3];
                a[axis] = sign;
                a
            });
            // two tangent axes forming a right-handed frame with n
            let u = Vec3::from_array({
                let mut a = [0.0; 3];
                a[(axis + 1) % 3] = 1.0;
                a
            });
            let v = n.cross(u);
            let base = m.positions.len() as u32;
            for (du, dv) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                m.positions.push(n + u * du + v * dv);
                m.uvs.push(Vec2::new((du + 1.0) * 0.5, (dv + 1.0) * 0.5));
            }
            m.indices.push([base, base + 1, base + 2]);
            m.indices.push([base + 2, base + 3, base]);
        }
    }
    m
}

/// UV sphere with `rings × 2·rings` quads.
pub fn sphere(center: Vec3, radius: f32, rings: u32) -> Mesh {
    let rings = rings.max(4);
    let segs = 2 * rings;
    let mut m = Mesh {
        name: "sphere".into(),
        ..Default::default()
    };
    for i in 0..=rings {
        let theta = PI * i as f32 / rings as f32;
        for j in 0..=segs {
            let phi = 2.0 * PI * j as f32 / segs as f32;
            let d = Vec3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            );
            m.positions.push(center + radius * d);
            m.normals.push(d);
            m.uvs
                .push(Vec2::new(j as f32 / segs as f32, i as f32 / rings as f32));
        }
    }
    let row = segs + 1;
    for i in 0..rings {
        for j in 0..segs {
            let (a, b, c, d) = (
                i * row + j,
                i * row + j + 1,
                (i + 1) * row + j + 1,
                (i + 1) * row + j,
            );
            // outward-facing winding
            if i != 0 {
                m.indices.push([a, d, b]);
            }
            if i != rings - 1 {
                m.indices.push([b, d, c]);
            }
        }
    }
    m
}

/// Unit disk at z = 0 facing +z, as a fan of `segments` triangles.
pub fn disk(segments: u32) -> Mesh {
    let segments = segments.max(8);
    let mut m = Mesh {
        name: "disk".into(),
        ..Default::default()
    };
    m.positions.push(Vec3::ZERO);
    m.uvs.push(Vec2::ZERO);
    for j in 0..segments {
        let phi = 2.0 * PI * j as f32 / segments as f32;
        m.positions.push(Vec3::new(phi.cos(), phi.sin(), 0.0));
        m.uvs.push(Vec2::new(1.0, j as f32 / segments as f32));
    }
    for j in 0..segments {
        let a = 1 + j;
        let b = 1 + (j + 1) % segments;
        m.indices.push([0, a, b]);
    }
    m
}

/// Open cylinder of the given radius from z = 0 to z = 1 (Mitsuba's `cylinder` before its
/// transform), normals facing outwards.
pub fn cylinder(radius: f32, segments: u32) -> Mesh {
    let segments = segments.max(8);
    let mut m = Mesh {
        name: "cylinder".into(),
        ..Default::default()
    };
    for j in 0..=segments {
        let phi = 2.0 * PI * j as f32 / segments as f32;
        let d = Vec3::new(phi.cos(), phi.sin(), 0.0);
        for z in [0.0, 1.0] {
            m.positions.push(d * radius + Vec3::Z * z);
            m.normals.push(d);
            m.uvs.push(Vec2::new(j as f32 / segments as f32, z));
        }
    }
    for j in 0..segments {
        let (a, b, c, d) = (2 * j, 2 * j + 2, 2 * j + 3, 2 * j + 1);
        m.indices.push([a, b, c]);
        m.indices.push([c, d, a]);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_outward(m: &Mesh, center: Vec3) {
        for t in 0..m.triangle_count() {
            let [a, b, c] = m.vertices(t);
            let n = (b - a).cross(c - a);
            let cen = (a + b + c) / 3.0;
            assert!(
                n.dot(cen - center) > 0.0,
                "{} triangle {t} faces inwards",
                m.name
            );
        }
    }

    #[test]
    fn closed_shapes_face_outwards_and_have_right_area() {
        let c = cube();
        check_outward(&c, Vec3::ZERO);
        let area: f32 = (0..c.triangle_count()).map(|t| c.area(t)).sum();
        assert!((area - 24.0).abs() < 1e-4);
        let s = sphere(Vec3::new(1.0, 2.0, 3.0), 2.0, 48);
        check_outward(&s, Vec3::new(1.0, 2.0, 3.0));
        let area: f32 = (0..s.triangle_count()).map(|t| s.area(t)).sum();
        assert!((area / (4.0 * PI * 4.0) - 1.0).abs() < 0.01);
    }

    #[test]
    fn flat_shapes_face_plus_z() {
        for m in [rectangle(), disk(32)] {
            for t in 0..m.triangle_count() {
                let [a, b, c] = m.vertices(t);
                assert!((b - a).cross(c - a).z > 0.0);
            }
        }
        let r = rectangle();
        assert!(((0..2).map(|t| r.area(t)).sum::<f32>() - 4.0).abs() < 1e-6);
    }
}
