//! Small geometric helpers shared by every stage: orthonormal frames, transforms,
//! spherical coordinates and robust float tricks.

use glam::{Mat3, Mat4, Vec2, Vec3, Vec3A};

pub use std::f32::consts::{FRAC_1_PI, PI};

pub mod cone;
pub const INV_2PI: f32 = 0.5 * FRAC_1_PI;
pub const INV_4PI: f32 = 0.25 * FRAC_1_PI;

/// Linear RGB radiometric quantity (radiance, reflectance, power, …).
pub type Rgb = Vec3;

/// Mean of the three channels (the "luminance" Mitsuba uses for sampling weights).
#[inline]
pub fn mean(c: Rgb) -> f32 {
    (c.x + c.y + c.z) * (1.0 / 3.0)
}

/// Rec. 709 luminance.
#[inline]
pub fn luminance(c: Rgb) -> f32 {
    0.212671 * c.x + 0.715160 * c.y + 0.072169 * c.z
}

#[inline]
pub fn sqr(x: f32) -> f32 {
    x * x
}

#[inline]
pub fn safe_sqrt(x: f32) -> f32 {
    x.max(0.0).sqrt()
}

#[inline]
pub fn safe_acos(x: f32) -> f32 {
    x.clamp(-1.0, 1.0).acos()
}

/// 1/√x from the hardware estimate refined by one Newton step: relative error under 3e-7
/// (a correctly rounded `1.0 / x.sqrt()` has 1e-7), without the long latency of a square
/// root followed by a division. Normalisations sit on the path tracer's critical path
/// several times a bounce; using this for them made the Cornell box render about 4%
/// faster. `x` must be positive and finite.
#[inline(always)]
pub fn rsqrt(x: f32) -> f32 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_cvtss_f32, _mm_rsqrt_ss, _mm_set_ss};
        // SAFETY: SSE is part of the x86_64 baseline.
        let y = unsafe { _mm_cvtss_f32(_mm_rsqrt_ss(_mm_set_ss(x))) };
        y * (1.5 - 0.5 * x * y * y)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        1.0 / x.sqrt()
    }
}

/// `v` scaled to unit length with [`rsqrt`], or zero where `v` is zero or not finite
/// (as glam's `normalize_or_zero`, which takes over where |v|² is subnormal).
#[inline(always)]
pub fn normalize_or_zero(v: Vec3) -> Vec3 {
    normalize_or_zero_a(v.into()).into()
}

/// [`normalize_or_zero`] of a 4-wide vector.
#[inline(always)]
pub fn normalize_or_zero_a(v: Vec3A) -> Vec3A {
    let l2 = v.length_squared();
    if (f32::MIN_POSITIVE..=f32::MAX).contains(&l2) {
        v * rsqrt(l2)
    } else {
        v.normalize_or_zero()
    }
}

/// (|v|, v / |v|) with [`rsqrt`]; v must be non-zero (a zero v gives NaN, as the division
/// would).
#[inline(always)]
pub fn length_and_direction(v: Vec3) -> (f32, Vec3) {
    let (l, d) = length_and_direction_a(v.into());
    (l, d.into())
}

/// [`length_and_direction`] of a 4-wide vector.
#[inline(always)]
pub fn length_and_direction_a(v: Vec3A) -> (f32, Vec3A) {
    let l2 = v.length_squared();
    if (f32::MIN_POSITIVE..=f32::MAX).contains(&l2) {
        let inv = rsqrt(l2);
        (l2 * inv, v * inv)
    } else {
        let l = v.length();
        (l, v / l)
    }
}

/// `v` scaled to unit length with [`rsqrt`] (v non-zero, as for glam's `normalize`).
#[inline(always)]
pub fn normalize(v: Vec3) -> Vec3 {
    length_and_direction(v).1
}

/// Orthonormal frame with `n` as its z axis. Local coordinates are what BSDFs work in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub s: Vec3,
    pub t: Vec3,
    pub n: Vec3,
}

impl Frame {
    /// A frame around a unit normal (Duff et al. 2017, "Building an orthonormal basis, revisited").
    #[inline]
    pub fn from_normal(n: Vec3) -> Frame {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let s = Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let t = Vec3::new(b, sign + n.y * n.y * a, -n.y);
        Frame { s, t, n }
    }

    /// A frame with `n` as z and `s` projected orthogonal to it as x (for anisotropic BSDFs).
    #[inline]
    pub fn from_normal_tangent(n: Vec3, s: Vec3) -> Frame {
        let (na, sa) = (Vec3A::from(n), Vec3A::from(s));
        let s = normalize_or_zero_a(sa - na * na.dot(sa));
        if s.length_squared() < 0.5 {
            return Frame::from_normal(n);
        }
        Frame {
            s: s.into(),
            t: na.cross(s).into(),
            n,
        }
    }

    /// The frame of a transform's images of x, y and z: `z` normalised as the normal, `x`
    /// made orthogonal to it, the third axis on `y`'s side (a mirroring transform keeps
    /// its handedness). None where the axes are degenerate (a singular transform).
    pub fn from_axes(x: Vec3, y: Vec3, z: Vec3) -> Option<Frame> {
        let n = z.try_normalize()?;
        let s = (x - n * n.dot(x)).try_normalize()?;
        let mut t = n.cross(s);
        if t.dot(y) < 0.0 {
            t = -t;
        }
        (t.dot(y).abs() > 1e-6 * y.length()).then_some(Frame { s, t, n })
    }

    #[inline]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.s), v.dot(self.t), v.dot(self.n))
    }

    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.s * v.x + self.t * v.y + self.n * v.z
    }
}

/// Local-frame trigonometry (z is the normal).
#[inline]
pub fn cos_theta(w: Vec3) -> f32 {
    w.z
}
#[inline]
pub fn cos2_theta(w: Vec3) -> f32 {
    w.z * w.z
}
#[inline]
pub fn sin2_theta(w: Vec3) -> f32 {
    (1.0 - w.z * w.z).max(0.0)
}
#[inline]
pub fn tan2_theta(w: Vec3) -> f32 {
    sin2_theta(w) / cos2_theta(w)
}

/// Reflect `w` about the local normal (0,0,1).
#[inline]
pub fn reflect_local(w: Vec3) -> Vec3 {
    Vec3::new(-w.x, -w.y, w.z)
}

/// Reflect `w` about the unit vector `m` (both pointing away from the surface).
#[inline]
pub fn reflect(w: Vec3, m: Vec3) -> Vec3 {
    2.0 * w.dot(m) * m - w
}

/// Unit direction from spherical angles (theta from +z).
#[inline]
pub fn spherical_direction(sin_theta: f32, cos_theta: f32, phi: f32) -> Vec3 {
    let (sp, cp) = phi.sin_cos();
    Vec3::new(sin_theta * cp, sin_theta * sp, cos_theta)
}

/// An affine transform with its inverse and the normal matrix kept beside it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    pub m: Mat4,
    pub inv: Mat4,
}

impl Default for Transform {
    fn default() -> Self {
        Transform::IDENTITY
    }
}

impl Transform {
    pub const IDENTITY: Transform = Transform {
        m: Mat4::IDENTITY,
        inv: Mat4::IDENTITY,
    };

    pub fn new(m: Mat4) -> Transform {
        Transform {
            m,
            inv: m.inverse(),
        }
    }

    /// Whether the matrix is finite and invertible (singular transforms are rejected at load).
    pub fn is_valid(&self) -> bool {
        self.m.is_finite() && self.inv.is_finite() && self.m.determinant().abs() > 1e-30
    }

    pub fn then(&self, outer: &Transform) -> Transform {
        Transform {
            m: outer.m * self.m,
            inv: self.inv * outer.inv,
        }
    }

    #[inline]
    pub fn point(&self, p: Vec3) -> Vec3 {
        self.m.transform_point3(p)
    }

    #[inline]
    pub fn vector(&self, v: Vec3) -> Vec3 {
        self.m.transform_vector3(v)
    }

    /// Transforms a normal (by the inverse transpose); not normalised.
    #[inline]
    pub fn normal(&self, n: Vec3) -> Vec3 {
        Mat3::from_mat4(self.inv).transpose() * n
    }

    /// The scale factor of a similarity (rotation, mirror, uniform scale and translation;
    /// columns orthogonal and of one length within 1e-4), None for any other transform.
    pub fn uniform_scale(&self) -> Option<f32> {
        let m = Mat3::from_mat4(self.m);
        let l = [m.x_axis.length(), m.y_axis.length(), m.z_axis.length()];
        let s = l[0];
        let tol = 1e-4 * s;
        let ortho = m.x_axis.dot(m.y_axis).abs() <= tol * s
            && m.y_axis.dot(m.z_axis).abs() <= tol * s
            && m.x_axis.dot(m.z_axis).abs() <= tol * s;
        (s > 0.0 && s.is_finite() && (l[1] - s).abs() <= tol && (l[2] - s).abs() <= tol && ortho)
            .then_some(s)
    }

    /// Whether the transform flips orientation (negative determinant).
    pub fn swaps_handedness(&self) -> bool {
        Mat3::from_mat4(self.m).determinant() < 0.0
    }

    pub fn translate(v: Vec3) -> Transform {
        Transform::new(Mat4::from_translation(v))
    }

    pub fn scale(v: Vec3) -> Transform {
        Transform::new(Mat4::from_scale(v))
    }

    /// Rotation by `angle_deg` degrees about `axis` (right-handed, as Mitsuba and pbrt).
    pub fn rotate(axis: Vec3, angle_deg: f32) -> Transform {
        let axis = axis.normalize_or_zero();
        if axis == Vec3::ZERO {
            return Transform::IDENTITY;
        }
        Transform::new(Mat4::from_axis_angle(axis, angle_deg.to_radians()))
    }

    /// Mitsuba's `lookat`: camera space has +z forward, +y up and +x to the left.
    pub fn look_at(origin: Vec3, target: Vec3, up: Vec3) -> Option<Transform> {
        let dir = (target - origin).normalize_or_zero();
        if dir == Vec3::ZERO {
            return None;
        }
        let left = up.normalize_or_zero().cross(dir).normalize_or_zero();
        if left == Vec3::ZERO {
            return None;
        }
        let new_up = dir.cross(left);
        let m = Mat4::from_cols(
            left.extend(0.0),
            new_up.extend(0.0),
            dir.extend(0.0),
            origin.extend(1.0),
        );
        Some(Transform::new(m))
    }
}

/// Axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds3 {
    pub min: Vec3,
    pub max: Vec3,
}

impl Default for Bounds3 {
    fn default() -> Self {
        Bounds3::EMPTY
    }
}

impl Bounds3 {
    pub const EMPTY: Bounds3 = Bounds3 {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    pub fn from_point(p: Vec3) -> Bounds3 {
        Bounds3 { min: p, max: p }
    }

    #[inline]
    pub fn extend(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }

    #[inline]
    pub fn union(&self, o: &Bounds3) -> Bounds3 {
        Bounds3 {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x || self.min.y > self.max.y || self.min.z > self.max.z
    }

    pub fn center(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }

    pub fn diagonal(&self) -> Vec3 {
        if self.is_empty() {
            Vec3::ZERO
        } else {
            self.max - self.min
        }
    }

    /// Centre and radius of a sphere enclosing the box.
    pub fn bounding_sphere(&self) -> (Vec3, f32) {
        if self.is_empty() {
            return (Vec3::ZERO, 0.0);
        }
        let c = self.center();
        (c, (self.max - c).length())
    }

    pub fn surface_area(&self) -> f32 {
        let d = self.diagonal();
        2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
    }

    /// Whether `p` lies in the box (boundary included).
    #[inline]
    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// Squared distance from `p` to the nearest point of the box (0 inside).
    #[inline]
    pub fn distance_squared(&self, p: Vec3) -> f32 {
        let d = (self.min - p).max(p - self.max).max(Vec3::ZERO);
        d.length_squared()
    }

    pub fn transformed(&self, t: &Transform) -> Bounds3 {
        let mut b = Bounds3::EMPTY;
        if self.is_empty() {
            return b;
        }
        for i in 0..8 {
            let c = Vec3::new(
                if i & 1 == 0 { self.min.x } else { self.max.x },
                if i & 2 == 0 { self.min.y } else { self.max.y },
                if i & 4 == 0 { self.min.z } else { self.max.z },
            );
            b.extend(t.point(c));
        }
        b
    }
}

/// Direction to (u, v) in [0,1]² on a Mitsuba-style lat-long map (+y up).
#[inline]
pub fn latlong_to_dir(uv: Vec2) -> Vec3 {
    let phi = uv.x * 2.0 * PI;
    let theta = uv.y * PI;
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    Vec3::new(sp * st, ct, -cp * st)
}

/// Inverse of [`latlong_to_dir`].
#[inline]
pub fn dir_to_latlong(d: Vec3) -> Vec2 {
    let phi = d.x.atan2(-d.z);
    let phi = if phi < 0.0 { phi + 2.0 * PI } else { phi };
    let theta = safe_acos(d.y);
    Vec2::new(phi * INV_2PI, theta * FRAC_1_PI)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rsqrt_is_within_its_stated_error() {
        // every power of two and the mantissas between, over the normal range
        let mut worst = 0.0f64;
        for e in -126..=127 {
            for k in 0..64 {
                let x = 2f32.powi(e) * (1.0 + k as f32 / 64.0);
                if !x.is_finite() {
                    continue;
                }
                let exact = 1.0 / (x as f64).sqrt();
                worst = worst.max(((rsqrt(x) as f64 - exact) / exact).abs());
            }
        }
        assert!(worst < 3e-7, "relative error {worst:e}");
    }

    #[test]
    fn fast_normalize_agrees_with_glam_and_handles_the_edges() {
        for v in [
            Vec3::new(3.0, -4.0, 12.0),
            Vec3::new(1e-20, 0.0, 0.0),
            Vec3::new(1e19, 1e19, -1e19),
        ] {
            let (l, d) = length_and_direction(v);
            assert!((d - v.normalize()).length() < 1e-6, "{v}");
            assert!(((l - v.length()) / v.length()).abs() < 1e-6, "{v}");
            assert!(
                (normalize_or_zero(v) - v.normalize()).length() < 1e-6,
                "{v}"
            );
        }
        assert_eq!(normalize_or_zero(Vec3::ZERO), Vec3::ZERO);
        assert_eq!(normalize_or_zero(Vec3::new(f32::NAN, 0.0, 0.0)), Vec3::ZERO);
        assert_eq!(
            normalize_or_zero(Vec3::new(f32::INFINITY, 0.0, 0.0)),
            Vec3::ZERO
        );
    }

    #[test]
    fn frame_is_orthonormal() {
        for n in [
            Vec3::Z,
            -Vec3::Z,
            Vec3::X,
            Vec3::new(0.3, -0.4, 0.866).normalize(),
            Vec3::new(0.0, 0.0, -0.99999).normalize(),
        ] {
            let f = Frame::from_normal(n);
            assert!((f.s.length() - 1.0).abs() < 1e-5);
            assert!((f.t.length() - 1.0).abs() < 1e-5);
            assert!(f.s.dot(f.t).abs() < 1e-5 && f.s.dot(n).abs() < 1e-5);
            let v = Vec3::new(0.2, 0.5, -0.7);
            assert!((f.to_world(f.to_local(v)) - v).length() < 1e-5);
        }
    }

    #[test]
    fn latlong_round_trip() {
        for &(u, v) in &[(0.1f32, 0.2f32), (0.7, 0.9), (0.5, 0.5), (0.99, 0.01)] {
            let d = latlong_to_dir(Vec2::new(u, v));
            let uv = dir_to_latlong(d);
            assert!((uv - Vec2::new(u, v)).length() < 1e-4, "{uv:?} vs {u} {v}");
        }
    }

    #[test]
    fn look_at_is_mitsuba_convention() {
        let t = Transform::look_at(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y).unwrap();
        // forward maps to -z, left maps to -x (camera looks down -z with +y up).
        assert!((t.vector(Vec3::Z) - Vec3::NEG_Z).length() < 1e-6);
        assert!((t.vector(Vec3::X) - Vec3::NEG_X).length() < 1e-6);
    }
}

/// Unit vector to 32 bits (octahedral mapping, 16 bits per coordinate; error < 1e-4 rad).
#[inline]
pub fn encode_octahedral(v: Vec3) -> u32 {
    let l1 = v.x.abs() + v.y.abs() + v.z.abs();
    if !(l1 > 0.0) {
        return 0;
    }
    let (mut x, mut y) = (v.x / l1, v.y / l1);
    if v.z < 0.0 {
        let (ox, oy) = (x, y);
        x = (1.0 - oy.abs()) * ox.signum();
        y = (1.0 - ox.abs()) * oy.signum();
    }
    let q = |c: f32| (((c.clamp(-1.0, 1.0) * 0.5 + 0.5) * 65535.0).round() as u32) & 0xffff;
    q(x) | (q(y) << 16)
}

/// Inverse of [`encode_octahedral`].
#[inline]
pub fn decode_octahedral(e: u32) -> Vec3 {
    let x = (e & 0xffff) as f32 / 65535.0 * 2.0 - 1.0;
    let y = (e >> 16) as f32 / 65535.0 * 2.0 - 1.0;
    let z = 1.0 - x.abs() - y.abs();
    let (x, y) = if z < 0.0 {
        ((1.0 - y.abs()) * x.signum(), (1.0 - x.abs()) * y.signum())
    } else {
        (x, y)
    };
    Vec3::new(x, y, z).normalize_or_zero()
}

#[cfg(test)]
mod octahedral_tests {
    use super::*;

    #[test]
    fn octahedral_round_trip() {
        let mut rng = crate::sampling::Pcg32::new(1, 1);
        for _ in 0..10_000 {
            let v = crate::sampling::warp::square_to_uniform_sphere(Vec2::new(
                rng.next_f32(),
                rng.next_f32(),
            ));
            let w = decode_octahedral(encode_octahedral(v));
            assert!(v.dot(w) > 1.0 - 1e-6, "{v:?} {w:?}");
        }
        for v in [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z] {
            assert!(decode_octahedral(encode_octahedral(v)).dot(v) > 0.99999);
        }
    }
}

/// Starts loading the cache line holding `p` into the caches: a hint, valid for any
/// address (a prefetch never faults).
#[inline(always)]
pub fn prefetch<T>(p: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing architecturally and never faults, whatever the address
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>(p as *const i8)
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}
