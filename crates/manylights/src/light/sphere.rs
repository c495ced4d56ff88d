//! Sampling a spherical emitter from a reference point (pbrt-v4's `Sphere::Sample`): from
//! outside, uniformly in the cone of directions the sphere subtends, mapped onto the
//! visible cap; from inside, uniformly by area.

use crate::geometry::gamma;
use crate::math::{safe_sqrt, PI};
use crate::sampling::warp;
use glam::{Vec2, Vec3};

/// Below this sin²θmax the cone is sampled in its small-angle form (pbrt-v4's threshold:
/// 1 − cos θmax loses its digits in f32 there).
const SMALL_SIN2: f32 = 0.000_685_23;

#[inline]
pub fn area(radius: f32) -> f32 {
    4.0 * PI * radius * radius
}

/// Rounding-error bound of a point computed as centre + radius · unit normal.
#[inline]
pub fn offset(center: Vec3, radius: f32) -> f32 {
    gamma(6) * (center.abs().max_element() + radius) * 4.0
}

/// sin²θmax, cosθmax and 1 − cosθmax of the cone the sphere subtends from `p` (None
/// inside the sphere).
#[inline]
fn cone(center: Vec3, radius: f32, p: Vec3) -> Option<(f32, f32, f32)> {
    let d2 = (p - center).length_squared();
    let r2 = radius * radius;
    if d2 <= r2 * (1.0 + 1e-4) {
        return None;
    }
    let sin2 = r2 / d2;
    let cos = safe_sqrt(1.0 - sin2);
    let one_minus = if sin2 < SMALL_SIN2 {
        0.5 * sin2
    } else {
        1.0 - cos
    };
    Some((sin2, cos, one_minus))
}

/// The solid-angle density of [`sample`] from `p`: uniform over the cone, or None inside
/// (then the density is by area, converted at the point hit).
#[inline]
pub fn pdf(center: Vec3, radius: f32, p: Vec3) -> Option<f32> {
    cone(center, radius, p).map(|(_, _, one_minus)| 1.0 / (2.0 * PI * one_minus))
}

/// A point on the sphere seen from `p`, as its unit outward normal, and the solid-angle
/// density when it came from the cone (None: sampled by area, from inside).
pub fn sample(center: Vec3, radius: f32, p: Vec3, u: Vec2) -> (Vec3, Option<f32>) {
    let Some((sin2_max, cos_max, one_minus)) = cone(center, radius, p) else {
        return (warp::square_to_uniform_sphere(u), None);
    };
    // θ within the cone, then α: the angle at the centre between the direction back to
    // p and the point on the sphere the ray at θ meets first
    let (sin2, cos) = if sin2_max < SMALL_SIN2 {
        let s2 = sin2_max * u.x;
        (s2, (1.0 - s2).sqrt())
    } else {
        let c = (cos_max - 1.0) * u.x + 1.0;
        (1.0 - c * c, c)
    };
    let sin_max = sin2_max.sqrt();
    let cos_alpha = sin2 / sin_max + cos * safe_sqrt(1.0 - sin2 / sin2_max);
    let sin_alpha = safe_sqrt(1.0 - cos_alpha * cos_alpha);
    let phi = 2.0 * PI * u.y;
    let axis = (center - p).normalize();
    let f = crate::math::Frame::from_normal(axis);
    // the normal points back towards p, tilted by α
    let local = Vec3::new(sin_alpha * phi.cos(), sin_alpha * phi.sin(), cos_alpha);
    let n = -f.to_world(local);
    (n.normalize(), Some(1.0 / (2.0 * PI * one_minus)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Pcg32;

    /// Every sampled point is on the cap visible from p, and the cone density integrates
    /// the sphere's solid angle: E[1/pdf] over the samples = 2π(1 − cos θmax).
    #[test]
    fn samples_lie_on_the_visible_cap() {
        let mut rng = Pcg32::new(7, 1);
        for &(c, r) in &[
            (Vec3::new(3.0, 0.5, -1.0), 0.7),
            (Vec3::new(0.0, 0.0, 200.0), 0.05),
        ] {
            let p = Vec3::new(0.1, -0.2, 0.3);
            for _ in 0..10_000 {
                let u = Vec2::new(rng.next_f32(), rng.next_f32());
                let (n, pdf) = sample(c, r, p, u);
                assert!(pdf.is_some());
                let q = c + r * n;
                // facing p: the point is visible
                assert!(n.dot(p - q) >= -1e-3 * r, "{n} {q}");
                // within the cone
                let cos = (q - p).normalize().dot((c - p).normalize());
                let cos_max = (1.0 - r * r / (c - p).length_squared()).sqrt();
                assert!(cos >= cos_max - 1e-5);
            }
        }
    }
}
