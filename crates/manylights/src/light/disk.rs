//! A disk lamp as one light: the regular polygon of [`SEGMENTS`] fan triangles that rays
//! find it as, sampled uniformly by area — a fan triangle uniformly (they are equal), then
//! a point in it — so that sampling it and hitting it agree exactly.

use crate::math::PI;
use crate::sampling::warp;
use glam::{Vec2, Vec3};

/// Triangles of a disk's fan (Mitsuba's `disk` tessellation).
pub const SEGMENTS: u32 = 64;

/// The polygon's area for a disk centre + cos φ·a + sin φ·b.
#[inline]
pub fn area(a: Vec3, b: Vec3) -> f32 {
    0.5 * SEGMENTS as f32 * (2.0 * PI / SEGMENTS as f32).sin() * a.cross(b).length()
}

/// A uniform point on the polygon.
#[inline]
pub fn sample(center: Vec3, a: Vec3, b: Vec3, u: Vec2) -> Vec3 {
    let x = u.x * SEGMENTS as f32;
    let k = (x as u32).min(SEGMENTS - 1);
    let u = Vec2::new((x - k as f32).clamp(0.0, 1.0), u.y);
    let corner = |j: u32| {
        let phi = 2.0 * PI * (j % SEGMENTS) as f32 / SEGMENTS as f32;
        a * phi.cos() + b * phi.sin()
    };
    let t = warp::square_to_triangle(u);
    center + corner(k) * t.x + corner(k + 1) * t.y
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The polygon's area is the fan's, and samples stay inside the disk.
    #[test]
    fn samples_cover_the_polygon() {
        let (c, a, b) = (
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::new(0.5, 0.0, 0.0),
            Vec3::new(0.0, 0.0, -0.5),
        );
        let m = crate::geometry::shapes::disk(SEGMENTS);
        let fan: f32 = (0..m.indices.len())
            .map(|t| {
                let v = m.vertices(t);
                0.5 * (v[1] - v[0]).cross(v[2] - v[0]).length()
            })
            .sum();
        assert!(
            (area(a, b) - fan * 0.25).abs() < 1e-5,
            "{} vs {}",
            area(a, b),
            fan * 0.25
        );
        let mut rng = crate::sampling::Pcg32::new(3, 3);
        for _ in 0..10_000 {
            let p = sample(c, a, b, Vec2::new(rng.next_f32(), rng.next_f32()));
            assert!((p - c).length() <= 0.5 + 1e-5);
            assert!((p - c).dot(a.cross(b)).abs() < 1e-5);
        }
    }
}
