//! Warps from the unit square to common domains, each with its density beside it.

use crate::math::{FRAC_1_PI, INV_2PI, INV_4PI, PI};
use glam::{Vec2, Vec3, Vec4};

/// Shirley–Chiu concentric map of the square onto the unit disk.
#[inline]
pub fn square_to_disk_concentric(u: Vec2) -> Vec2 {
    let o = 2.0 * u - Vec2::ONE;
    if o.x == 0.0 && o.y == 0.0 {
        return Vec2::ZERO;
    }
    // The angle is π/4·(y/x), or π/2 minus π/4·(x/y): sine and cosine of an angle within
    // ±π/4 either way, where short series are exact to f32 precision. Which of the two
    // holds is a coin toss for random u, so it is chosen by vector selects, not by a
    // branch that would be mispredicted half the time (as scalar selects, LLVM makes them
    // a branch again).
    let x_major = Vec4::splat(o.x.abs()).cmpgt(Vec4::splat(o.y.abs()));
    let nd = Vec4::select(
        x_major,
        Vec4::new(o.y, o.x, 0.0, 0.0),
        Vec4::new(o.x, o.y, 0.0, 0.0),
    );
    let (num, r) = (nd.x, nd.y);
    let (s, c) = sin_cos_quarter(PI / 4.0 * (num / r));
    let sc = Vec4::select(
        x_major,
        Vec4::new(c, s, 0.0, 0.0),
        Vec4::new(s, c, 0.0, 0.0),
    );
    (sc * r).truncate().truncate()
}

/// Sine and cosine of `a` in [-π/4, π/4], by their Taylor series to degrees 9 and 10
/// (truncation below 3e-8; libm's `sin_cos` was 2–3% of a path-traced render).
#[inline]
fn sin_cos_quarter(a: f32) -> (f32, f32) {
    // Horner steps as fused multiply-adds, by reciprocals rather than divisions: the
    // chain is on the path of every diffuse bounce (its divisions and separate adds were
    // the hot spots of BSDF sampling)
    let a2 = a * a;
    let s = a2.mul_add(1.0 / 362_880.0, -1.0 / 5040.0);
    let s = a2.mul_add(s, 1.0 / 120.0);
    let s = a2.mul_add(s, -1.0 / 6.0);
    let s = a * a2.mul_add(s, 1.0);
    let c = a2.mul_add(-1.0 / 3_628_800.0, 1.0 / 40_320.0);
    let c = a2.mul_add(c, -1.0 / 720.0);
    let c = a2.mul_add(c, 1.0 / 24.0);
    let c = a2.mul_add(c, -0.5);
    let c = a2.mul_add(c, 1.0);
    (s, c)
}

#[inline]
pub fn square_to_cosine_hemisphere(u: Vec2) -> Vec3 {
    let d = square_to_disk_concentric(u);
    let z = (1.0 - d.length_squared()).max(0.0).sqrt();
    Vec3::new(d.x, d.y, z)
}

#[inline]
pub fn cosine_hemisphere_pdf(w: Vec3) -> f32 {
    if w.z > 0.0 {
        w.z * FRAC_1_PI
    } else {
        0.0
    }
}

#[inline]
pub fn square_to_uniform_sphere(u: Vec2) -> Vec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = (2.0 * PI * u.y).sin_cos();
    Vec3::new(r * c, r * s, z)
}

#[inline]
pub fn uniform_sphere_pdf() -> f32 {
    INV_4PI
}

#[inline]
pub fn square_to_uniform_hemisphere(u: Vec2) -> Vec3 {
    let z = u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = (2.0 * PI * u.y).sin_cos();
    Vec3::new(r * c, r * s, z)
}

#[inline]
pub fn uniform_hemisphere_pdf() -> f32 {
    INV_2PI
}

/// Uniform direction in the cone of directions within `acos(cos_max)` of +z.
#[inline]
pub fn square_to_uniform_cone(u: Vec2, cos_max: f32) -> Vec3 {
    let cos_t = (1.0 - u.x) + u.x * cos_max;
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    let (s, c) = (2.0 * PI * u.y).sin_cos();
    Vec3::new(c * sin_t, s * sin_t, cos_t)
}

#[inline]
pub fn uniform_cone_pdf(cos_max: f32) -> f32 {
    1.0 / (2.0 * PI * (1.0 - cos_max))
}

/// Barycentrics (b1, b2) of a uniform point on a triangle (Heitz 2019's low-distortion map).
#[inline]
pub fn square_to_triangle(u: Vec2) -> Vec2 {
    let (b0, b1);
    if u.x < u.y {
        b0 = u.x / 2.0;
        b1 = u.y - b0;
    } else {
        b1 = u.y / 2.0;
        b0 = u.x - b1;
    }
    // returns (b1, b2) such that p = (1-b1-b2) p0 + b1 p1 + b2 p2
    Vec2::new(b0, b1)
}

/// Tent distribution on [-1, 1] (density 1 - |x|).
#[inline]
pub fn sample_tent(u: f32) -> f32 {
    if u < 0.5 {
        (2.0 * u).sqrt() - 1.0
    } else {
        1.0 - (2.0 - 2.0 * u).max(0.0).sqrt()
    }
}

/// Power heuristic with β = 2 (Veach), as Mitsuba 3's path tracer uses.
#[inline]
pub fn mis_power(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2.is_infinite() {
        return 1.0;
    }
    if a2 + b2 > 0.0 {
        a2 / (a2 + b2)
    } else {
        0.0
    }
}

/// Balance heuristic.
#[inline]
pub fn mis_balance(a: f32, b: f32) -> f32 {
    if a.is_infinite() {
        return 1.0;
    }
    if a + b > 0.0 {
        a / (a + b)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quarter_sin_cos_matches_libm() {
        let mut worst = 0.0f32;
        for i in 0..=100_000 {
            let a = (i as f32 / 50_000.0 - 1.0) * (PI / 4.0);
            let (s, c) = sin_cos_quarter(a);
            let (s0, c0) = a.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        assert!(worst < 2e-7, "{worst}");
    }

    #[test]
    fn concentric_map_keeps_both_branches() {
        // (r cos θ, r sin θ) with θ = π/2 − π/4·(x/y) in the second branch
        for u in [
            Vec2::new(0.9, 0.6),
            Vec2::new(0.6, 0.95),
            Vec2::new(0.1, 0.3),
        ] {
            let o = 2.0 * u - Vec2::ONE;
            let (r, theta) = if o.x.abs() > o.y.abs() {
                (o.x, PI / 4.0 * (o.y / o.x))
            } else {
                (o.y, PI / 2.0 - PI / 4.0 * (o.x / o.y))
            };
            let want = Vec2::new(r * theta.cos(), r * theta.sin());
            assert!((square_to_disk_concentric(u) - want).length() < 1e-6, "{u}");
        }
    }
}
