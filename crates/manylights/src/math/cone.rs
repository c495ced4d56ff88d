//! Cones of directions, as the light sampler's and the light trees' bounds hold them: the
//! smallest cone around two, and the largest cosine between a direction and a cone —
//! shared by `light::sampler` (pbrt-v4's light BVH) and `solve::lighttree` (lightcuts).

use glam::Vec3;
use std::f32::consts::PI;

/// Which cone [`union`] found: one of the two (it holds the other), or a new one.
enum Union {
    A,
    B,
    Sphere,
    New(Vec3, f32),
}

fn union_of(a: Vec3, ta: f32, b: Vec3, tb: f32) -> Union {
    if ta >= PI || tb >= PI {
        return Union::Sphere;
    }
    let d = a.dot(b).clamp(-1.0, 1.0).acos();
    if d + tb <= ta {
        return Union::A;
    }
    if d + ta <= tb {
        return Union::B;
    }
    let t = (ta + d + tb) * 0.5;
    if t >= PI {
        return Union::Sphere;
    }
    let axis = a.cross(b);
    if axis.length_squared() < 1e-12 {
        return Union::Sphere;
    }
    let rot = glam::Quat::from_axis_angle(axis.normalize(), t - ta);
    Union::New((rot * a).normalize(), t)
}

/// The smallest cone containing the cone around `a` of half angle `ta` and the one around
/// `b` of half angle `tb` (radians), as (axis, half angle) — pbrt-v4's
/// `DirectionCone::Union`. A half angle of π is the whole sphere (about `a`).
pub fn union(a: Vec3, ta: f32, b: Vec3, tb: f32) -> (Vec3, f32) {
    match union_of(a, ta, b, tb) {
        Union::A => (a, ta),
        Union::B => (b, tb),
        Union::Sphere => (a, PI),
        Union::New(w, t) => (w, t),
    }
}

/// [`union`] of cones given by the cosines of their half angles, returning the cosine (an
/// input cone that holds the other is returned exactly as given).
pub fn union_cos(a: Vec3, cos_a: f32, b: Vec3, cos_b: f32) -> (Vec3, f32) {
    if cos_a <= -1.0 || cos_b <= -1.0 {
        return (a, -1.0); // (either is the whole sphere: no angles needed)
    }
    let angle = |c: f32| c.clamp(-1.0, 1.0).acos();
    match union_of(a, angle(cos_a), b, angle(cos_b)) {
        Union::A => (a, cos_a),
        Union::B => (b, cos_b),
        Union::Sphere => (a, -1.0),
        Union::New(w, t) => (w, t.cos()),
    }
}

/// cos(max(0, a − b)) for angles a, b given by their sines and cosines (pbrt-v4's
/// `cosSubClamped`): 1 where a ≤ b, else cos(a − b), negative beyond π/2.
#[inline]
pub fn cos_sub(sin_a: f32, cos_a: f32, sin_b: f32, cos_b: f32) -> f32 {
    if cos_a > cos_b {
        1.0
    } else {
        cos_a * cos_b + sin_a * sin_b
    }
}

/// sin(max(0, a − b)) for angles given by their sines and cosines (pbrt-v4's
/// `sinSubClamped`).
#[inline]
pub fn sin_sub(sin_a: f32, cos_a: f32, sin_b: f32, cos_b: f32) -> f32 {
    if cos_a > cos_b {
        0.0
    } else {
        sin_a * cos_b - cos_a * sin_b
    }
}

/// cos(max(0, a − b)) for angles given by their cosines, clamped at 0 beyond π/2 — the
/// largest cosine between a direction at angle a from an axis and any direction within b of
/// it — without inverse trigonometry.
#[inline]
pub fn cos_sub_clamped(cos_a: f32, cos_b: f32) -> f32 {
    if cos_a >= cos_b {
        return 1.0;
    }
    let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
    let sin_b = (1.0 - cos_b * cos_b).max(0.0).sqrt();
    // a > b here; a − b ≥ π/2 exactly when the cosine of the difference is ≤ 0
    cos_sub(sin_a, cos_a, sin_b, cos_b).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The union holds both cones: every direction of either lies within its half angle.
    #[test]
    fn union_contains_both() {
        let mut rng = crate::sampling::Pcg32::new(5, 1);
        let mut dir = || {
            let u = glam::Vec2::new(rng.next_f32(), rng.next_f32());
            crate::sampling::warp::square_to_uniform_sphere(u)
        };
        for _ in 0..2000 {
            let (a, b) = (dir(), dir());
            let (ta, tb) = (a.x.abs() * 1.5, b.y.abs() * 1.5);
            let (w, t) = union(a, ta, b, tb);
            let within = |axis: Vec3, half: f32| w.dot(axis).clamp(-1.0, 1.0).acos() + half;
            assert!(within(a, ta) <= t + 1e-3, "{a} {ta} {b} {tb} -> {w} {t}");
            assert!(within(b, tb) <= t + 1e-3, "{a} {ta} {b} {tb} -> {w} {t}");
            let (wc, c) = union_cos(a, ta.cos(), b, tb.cos());
            assert!((wc - w).length() < 1e-4 && (c - t.cos()).abs() < 1e-4);
        }
    }

    /// The cosine bounds agree with the angles they stand for.
    #[test]
    fn cos_sub_matches_angles() {
        for i in 0..50 {
            for j in 0..50 {
                let (a, b) = (i as f32 * PI / 49.0, j as f32 * PI / 49.0);
                let want = (a - b).max(0.0).cos();
                let got = cos_sub(a.sin(), a.cos(), b.sin(), b.cos());
                assert!((got - want).abs() < 1e-5, "{a} {b}: {got} vs {want}");
                let clamped = cos_sub_clamped(a.cos(), b.cos());
                assert!((clamped - want.max(0.0)).abs() < 1e-5);
                let s = sin_sub(a.sin(), a.cos(), b.sin(), b.cos());
                assert!((s - (a - b).max(0.0).sin()).abs() < 1e-5);
            }
        }
    }
}
