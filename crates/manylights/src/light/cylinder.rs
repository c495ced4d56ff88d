//! A cylinder lamp as one light: the prism of [`SEGMENTS`] flat sides that rays find it as
//! (`geometry::shapes::cylinder`), base + cos φ·a + sin φ·b + t·h for t in [0, 1], emitting
//! outwards. From a reference point only the sides whose planes face it can light it (a
//! flat side faces a point wholly or not at all), so those are sampled, uniformly by area:
//! a side among them uniformly (they are equal), then a point on it. Half the samples that
//! pbrt-v4's whole-area sampling spends on the far side are saved, and sampling and hitting
//! agree exactly.

use crate::math::PI;
use glam::{Vec2, Vec3};

/// Sides of a cylinder's tessellation (the loaders' `shapes::cylinder(r, SEGMENTS)`).
pub const SEGMENTS: u32 = 64;

/// Angle of one side.
const SEG: f32 = 2.0 * PI / SEGMENTS as f32;

/// A placed cylinder: the centre of its base circle, two orthogonal radius vectors of
/// equal length (`a` × `b` along `h`), and its axis from base to top.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cylinder {
    pub base: Vec3,
    pub a: Vec3,
    pub b: Vec3,
    pub h: Vec3,
}

impl Cylinder {
    /// The polygon's corner `j` relative to the axis.
    #[inline]
    pub fn corner(&self, j: i32) -> Vec3 {
        let (s, c) = (j.rem_euclid(SEGMENTS as i32) as f32 * SEG).sin_cos();
        self.a * c + self.b * s
    }

    /// Area of one side.
    #[inline]
    pub fn side_area(&self) -> f32 {
        2.0 * self.a.length() * (0.5 * SEG).sin() * self.h.length()
    }

    #[inline]
    pub fn area(&self) -> f32 {
        SEGMENTS as f32 * self.side_area()
    }

    /// Unit outward normal of side `k` (between corners k and k + 1).
    #[inline]
    pub fn normal(&self, k: i32) -> Vec3 {
        (self.corner(k + 1) - self.corner(k))
            .cross(self.h)
            .normalize()
    }

    /// `p` in the base circle's frame, in units of the radius: (x, y) along a and b.
    #[inline]
    fn local(&self, p: Vec3) -> Vec2 {
        let q = p - self.base;
        let r2 = self.a.length_squared();
        Vec2::new(q.dot(self.a), q.dot(self.b)) / r2
    }

    /// The sides whose planes face `p`: the first (possibly negative, taken modulo
    /// [`SEGMENTS`]) and how many follow it; None where none does (inside the prism).
    #[inline]
    pub fn facing(&self, p: Vec3) -> Option<(i32, u32)> {
        let l = self.local(p);
        let rho = l.length();
        // side k, its mid angle m, faces p where ρ cos(m − θ) > cos(SEG / 2)
        let c = (0.5 * SEG).cos();
        if !(rho > c) {
            return None;
        }
        let theta = l.y.atan2(l.x);
        let alpha = (c / rho).acos();
        let first = ((theta - alpha) / SEG - 0.5).ceil() as i32;
        let last = ((theta + alpha) / SEG - 0.5).floor() as i32;
        let count = (last - first + 1).clamp(0, SEGMENTS as i32) as u32;
        (count > 0).then_some((first, count))
    }

    /// The side a point of the prism lies on.
    #[inline]
    fn side_of(&self, p: Vec3) -> i32 {
        let l = self.local(p);
        ((l.y.atan2(l.x) / SEG).floor() as i32).rem_euclid(SEGMENTS as i32)
    }

    /// A uniform point on side `k` and its normal.
    #[inline]
    fn on_side(&self, k: i32, u: Vec2) -> (Vec3, Vec3) {
        let (c0, c1) = (self.corner(k), self.corner(k + 1));
        let p = self.base + c0 + (c1 - c0) * u.x + self.h * u.y;
        (p, self.normal(k))
    }

    /// A point on the sides facing `p`, its normal and its density by area (None: no
    /// side faces `p`).
    #[inline]
    pub fn sample(&self, p: Vec3, u: Vec2) -> Option<(Vec3, Vec3, f32)> {
        let (first, count) = self.facing(p)?;
        let x = u.x * count as f32;
        let j = (x as u32).min(count - 1);
        let u = Vec2::new((x - j as f32).clamp(0.0, 1.0), u.y);
        let (q, n) = self.on_side(first + j as i32, u);
        Some((q, n, 1.0 / (count as f32 * self.side_area())))
    }

    /// The density by area of [`Cylinder::sample`] from `p` at `q` on the prism.
    #[inline]
    pub fn pdf_area(&self, p: Vec3, q: Vec3) -> f32 {
        let Some((first, count)) = self.facing(p) else {
            return 0.0;
        };
        let k = self.side_of(q);
        if ((k - first).rem_euclid(SEGMENTS as i32) as u32) < count {
            1.0 / (count as f32 * self.side_area())
        } else {
            0.0
        }
    }

    /// The normal of the side a point of the prism lies on.
    #[inline]
    pub fn normal_at(&self, q: Vec3) -> Vec3 {
        self.normal(self.side_of(q))
    }

    /// A uniform point on the whole prism and its normal.
    #[inline]
    pub fn sample_any(&self, u: Vec2) -> (Vec3, Vec3) {
        let x = u.x * SEGMENTS as f32;
        let k = (x as u32).min(SEGMENTS - 1);
        self.on_side(k as i32, Vec2::new((x - k as f32).clamp(0.0, 1.0), u.y))
    }

    /// Half extents about the axis' bounding box (the circle's per axis).
    #[inline]
    pub fn radial_extent(&self) -> Vec3 {
        let (a, b) = (self.a, self.b);
        Vec3::new(a.x.hypot(b.x), a.y.hypot(b.y), a.z.hypot(b.z))
    }

    /// Rounding-error bound of a point on the prism.
    #[inline]
    pub fn offset(&self) -> f32 {
        crate::geometry::gamma(6)
            * (self.base.abs().max_element() + self.a.length() + self.h.length())
            * 4.0
    }

    pub fn is_finite(&self) -> bool {
        self.base.is_finite() && self.a.is_finite() && self.b.is_finite() && self.h.is_finite()
    }

    /// Non-degenerate: a radius and a height.
    pub fn is_proper(&self) -> bool {
        self.is_finite() && self.a.cross(self.b).length() > 0.0 && self.h.length() > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Pcg32;

    fn cyl() -> Cylinder {
        Cylinder {
            base: Vec3::new(0.5, -1.0, 2.0),
            a: Vec3::new(0.3, 0.0, 0.0),
            b: Vec3::new(0.0, 0.0, -0.3),
            h: Vec3::new(0.0, 1.5, 0.0),
        }
    }

    /// The prism is the tessellation's: same area, the sides' normals as its triangles'.
    #[test]
    fn the_prism_is_the_tessellation() {
        let c = cyl();
        let mut m = crate::geometry::shapes::cylinder(1.0, SEGMENTS);
        let xf = crate::math::Transform::new(glam::Mat4::from_cols(
            c.a.extend(0.0),
            c.b.extend(0.0),
            c.h.extend(0.0),
            c.base.extend(1.0),
        ));
        m.transform(&xf);
        let mut area = 0.0;
        for t in 0..m.triangle_count() {
            let v = m.vertices(t);
            let n = (v[1] - v[0]).cross(v[2] - v[0]);
            area += 0.5 * n.length();
            let cen = (v[0] + v[1] + v[2]) / 3.0;
            let ours = c.normal_at(cen);
            assert!(ours.dot(n.normalize()) > 0.9999, "triangle {t}");
        }
        assert!((area - c.area()).abs() < 1e-4 * area, "{area} {}", c.area());
    }

    /// The facing sides are exactly those whose planes have the point in front, and
    /// samples lie on them with the stated density.
    #[test]
    fn facing_sides_are_the_ones_in_front() {
        let c = cyl();
        let mut rng = Pcg32::new(5, 2);
        for _ in 0..2000 {
            let p = Vec3::new(
                rng.next_f32() * 4.0 - 1.5,
                rng.next_f32() * 4.0 - 3.0,
                rng.next_f32() * 4.0,
            );
            let front: Vec<i32> = (0..SEGMENTS as i32)
                .filter(|&k| c.normal(k).dot(p - (c.base + c.corner(k))) > 1e-5)
                .collect();
            let behind = |k: i32| c.normal(k).dot(p - (c.base + c.corner(k))) < -1e-5;
            match c.facing(p) {
                None => assert!(front.is_empty(), "{p}: {front:?}"),
                Some((first, count)) => {
                    let set: Vec<i32> = (0..count as i32)
                        .map(|j| (first + j).rem_euclid(SEGMENTS as i32))
                        .collect();
                    for k in &front {
                        assert!(set.contains(k), "{p}: side {k} faces but is not counted");
                    }
                    for &k in &set {
                        assert!(!behind(k), "{p}: side {k} is behind but counted");
                    }
                    let (q, n, pdf) = c
                        .sample(p, Vec2::new(rng.next_f32(), rng.next_f32()))
                        .unwrap();
                    assert!(n.dot(p - q) >= -1e-4);
                    assert!((c.pdf_area(p, q) - pdf).abs() < 1e-3 * pdf);
                }
            }
        }
    }
}
