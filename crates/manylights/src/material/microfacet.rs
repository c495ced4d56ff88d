//! Microfacet distributions (GGX / Trowbridge–Reitz and Beckmann, anisotropic) with Smith
//! masking, and Fresnel equations — evaluated exactly as Mitsuba 3 does, so that images of
//! Mitsuba scenes match its references without a bias.
//!
//! Sampling differs from Mitsuba where it does not change the expected value: GGX uses
//! Heitz's 2018 visible-normal sampling; Beckmann samples D·cosθ.

use crate::math::{sqr, PI};
use crate::sampling::warp;
use glam::{Vec2, Vec3};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MicrofacetType {
    Ggx,
    Beckmann,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Microfacet {
    pub kind: MicrofacetType,
    pub alpha_u: f32,
    pub alpha_v: f32,
}

impl Microfacet {
    pub fn new(kind: MicrofacetType, alpha_u: f32, alpha_v: f32) -> Microfacet {
        // Mitsuba clamps roughness to 1e-4 to keep the model finite
        Microfacet {
            kind,
            alpha_u: alpha_u.max(1e-4),
            alpha_v: alpha_v.max(1e-4),
        }
    }

    /// Microfacet normal density D(m).
    #[inline]
    pub fn d(&self, m: Vec3) -> f32 {
        let (au, av) = (self.alpha_u, self.alpha_v);
        let cos2 = m.z * m.z;
        let r = match self.kind {
            MicrofacetType::Beckmann => {
                (-(sqr(m.x / au) + sqr(m.y / av)) / cos2).exp() / (PI * au * av * cos2 * cos2)
            }
            MicrofacetType::Ggx => 1.0 / (PI * au * av * sqr(sqr(m.x / au) + sqr(m.y / av) + cos2)),
        };
        if r * m.z > 1e-20 && r.is_finite() {
            r
        } else {
            0.0
        }
    }

    /// Smith's monodirectional masking G1(v, m).
    #[inline]
    pub fn g1(&self, v: Vec3, m: Vec3) -> f32 {
        if v.dot(m) * v.z <= 0.0 {
            return 0.0;
        }
        let xy = sqr(self.alpha_u * v.x) + sqr(self.alpha_v * v.y);
        if xy == 0.0 {
            return 1.0;
        }
        let tan2 = xy / sqr(v.z);
        match self.kind {
            MicrofacetType::Beckmann => {
                let a = 1.0 / tan2.sqrt();
                if a >= 1.6 {
                    1.0
                } else {
                    (3.535 * a + 2.181 * a * a) / (1.0 + 2.276 * a + 2.577 * a * a)
                }
            }
            MicrofacetType::Ggx => 2.0 / (1.0 + (1.0 + tan2).sqrt()),
        }
    }

    #[inline]
    pub fn g(&self, wi: Vec3, wo: Vec3, m: Vec3) -> f32 {
        self.g1(wi, m) * self.g1(wo, m)
    }

    /// Samples a microfacet normal seen from `wi` (wi.z > 0). Returns (m, pdf of m).
    #[inline]
    pub fn sample(&self, wi: Vec3, u: Vec2) -> (Vec3, f32) {
        match self.kind {
            MicrofacetType::Ggx => {
                // Heitz 2018: stretch, sample the projected hemisphere, unstretch
                let vh = Vec3::new(self.alpha_u * wi.x, self.alpha_v * wi.y, wi.z).normalize();
                let lensq = vh.x * vh.x + vh.y * vh.y;
                let t1 = if lensq > 0.0 {
                    Vec3::new(-vh.y, vh.x, 0.0) / lensq.sqrt()
                } else {
                    Vec3::X
                };
                let t2 = vh.cross(t1);
                let d = warp::square_to_disk_concentric(u);
                let (mut p1, mut p2) = (d.x, d.y);
                let s = 0.5 * (1.0 + vh.z);
                let _ = &mut p1;
                p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * p2;
                let nh = t1 * p1 + t2 * p2 + vh * (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt();
                let m =
                    Vec3::new(self.alpha_u * nh.x, self.alpha_v * nh.y, nh.z.max(1e-6)).normalize();
                (m, self.pdf(wi, m))
            }
            MicrofacetType::Beckmann => {
                let (sin_phi, cos_phi, alpha2) = if self.alpha_u == self.alpha_v {
                    let (s, c) = (2.0 * PI * u.y).sin_cos();
                    (s, c, self.alpha_u * self.alpha_u)
                } else {
                    let ratio = self.alpha_v / self.alpha_u;
                    let tmp = ratio * (2.0 * PI * u.y).tan();
                    let cos_phi =
                        (1.0 / (tmp * tmp + 1.0).sqrt()).copysign((u.y - 0.5).abs() - 0.25);
                    let sin_phi = cos_phi * tmp;
                    let a2 = 1.0 / (sqr(cos_phi / self.alpha_u) + sqr(sin_phi / self.alpha_v));
                    (sin_phi, cos_phi, a2)
                };
                let cos_theta = 1.0 / (1.0 - alpha2 * (1.0 - u.x).ln()).sqrt();
                let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
                let m = Vec3::new(cos_phi * sin_theta, sin_phi * sin_theta, cos_theta);
                (m, self.pdf(wi, m))
            }
        }
    }

    /// Density of [`Self::sample`] over microfacet normals.
    #[inline]
    pub fn pdf(&self, wi: Vec3, m: Vec3) -> f32 {
        match self.kind {
            MicrofacetType::Ggx => {
                if wi.z <= 0.0 {
                    return 0.0;
                }
                self.d(m) * self.g1(wi, m) * wi.dot(m).abs() / wi.z
            }
            MicrofacetType::Beckmann => self.d(m) * m.z.max(0.0),
        }
    }
}

/// Unpolarised Fresnel reflectance of a dielectric interface with relative IOR `eta`
/// (inside / outside). `cos_i` is signed: negative means arriving from inside.
/// Returns (R, cosθt signed opposite to cos_i, eta_it, eta_ti).
#[inline]
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> (f32, f32, f32, f32) {
    let outside = cos_i >= 0.0;
    let (eta_it, eta_ti) = if outside {
        (eta, 1.0 / eta)
    } else {
        (1.0 / eta, eta)
    };
    let cos_t_sqr = 1.0 - (1.0 - cos_i * cos_i) * eta_ti * eta_ti;
    let ci = cos_i.abs();
    let ct = cos_t_sqr.max(0.0).sqrt();
    let r = if eta == 1.0 {
        0.0
    } else if ci == 0.0 {
        1.0
    } else {
        let a_s = (ci - eta_it * ct) / (ci + eta_it * ct);
        let a_p = (ct - eta_it * ci) / (ct + eta_it * ci);
        0.5 * (a_s * a_s + a_p * a_p)
    };
    let cos_t = if cos_i >= 0.0 { -ct } else { ct };
    (r, cos_t, eta_it, eta_ti)
}

/// Fresnel reflectance of a conductor with complex IOR `eta + i·k` per channel.
#[inline]
pub fn fresnel_conductor(cos_i: f32, eta: Vec3, k: Vec3) -> Vec3 {
    let c2 = cos_i * cos_i;
    let s2 = 1.0 - c2;
    let s4 = s2 * s2;
    let f = |er: f32, ei: f32| {
        let t1 = er * er - ei * ei - s2;
        let a2pb2 = (t1 * t1 + 4.0 * ei * ei * er * er).max(0.0).sqrt();
        let a = (0.5 * (a2pb2 + t1)).max(0.0).sqrt();
        let term1 = a2pb2 + c2;
        let term2 = 2.0 * cos_i * a;
        let rs = (term1 - term2) / (term1 + term2);
        let term3 = a2pb2 * c2 + s4;
        let term4 = term2 * s2;
        let rp = rs * (term3 - term4) / (term3 + term4);
        0.5 * (rs + rp)
    };
    Vec3::new(f(eta.x, k.x), f(eta.y, k.y), f(eta.z, k.z))
}

/// Hemispherical average of dielectric Fresnel reflectance (Mitsuba's fit: Egan & Hilgeman
/// for eta < 1, d'Eon & Irving otherwise).
pub fn fresnel_diffuse_reflectance(eta: f32) -> f32 {
    let inv = 1.0 / eta;
    if eta < 1.0 {
        0.0636 * inv + eta * (eta * -1.4399 + 0.7099) + 0.6681
    } else {
        let c = [0.919317f32, -3.4793, 6.75335, -7.80989, 4.98554, -1.36881];
        c.iter().rev().fold(0.0, |acc, &ci| acc * inv + ci)
    }
}

/// Refraction of `wi` about microfacet normal `m` given the cosine of the transmitted
/// direction and the ratio eta_ti (Mitsuba's convention).
#[inline]
pub fn refract(wi: Vec3, m: Vec3, cos_t: f32, eta_ti: f32) -> Vec3 {
    m * (wi.dot(m) * eta_ti + cos_t) - wi * eta_ti
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::chi2_sphere;
    use crate::sampling::Pcg32;

    /// ∫ D(m) cosθm dm = 1 — the projected area of microfacets is the macro-surface.
    #[test]
    fn distributions_are_normalised() {
        for kind in [MicrofacetType::Ggx, MicrofacetType::Beckmann] {
            for (au, av) in [(0.1, 0.1), (0.5, 0.5), (0.2, 0.6)] {
                let mf = Microfacet::new(kind, au, av);
                let n = 800;
                let mut acc = 0.0f64;
                for i in 0..n {
                    for j in 0..n {
                        let z = (i as f64 + 0.5) / n as f64;
                        let phi = 2.0 * std::f64::consts::PI * (j as f64 + 0.5) / n as f64;
                        let r = (1.0 - z * z).sqrt();
                        let m = Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32);
                        acc += mf.d(m) as f64 * z;
                    }
                }
                let integral = acc * 2.0 * std::f64::consts::PI / (n * n) as f64;
                assert!(
                    (integral - 1.0).abs() < 0.01,
                    "{kind:?} {au} {av}: {integral}"
                );
            }
        }
    }

    #[test]
    fn normal_sampling_matches_pdf() {
        for kind in [MicrofacetType::Ggx, MicrofacetType::Beckmann] {
            for (au, av) in [(0.3, 0.3), (0.15, 0.5)] {
                let mf = Microfacet::new(kind, au, av);
                let wi = Vec3::new(0.5, 0.2, 0.7).normalize();
                let mut rng = Pcg32::new(1, 1);
                let r = chi2_sphere(
                    16,
                    400_000,
                    |_| Some(mf.sample(wi, Vec2::new(rng.next_f32(), rng.next_f32())).0),
                    |m| mf.pdf(wi, m) as f64,
                );
                assert!(r.p_value > 1e-4, "{kind:?} {au} {av}: {r:?}");
                assert!((r.pdf_integral - 1.0).abs() < 0.02, "{r:?}");
            }
        }
    }

    #[test]
    fn fresnel_limits() {
        let (r, ..) = fresnel_dielectric(1.0, 1.5);
        assert!((r - 0.04).abs() < 1e-4);
        let (r, ..) = fresnel_dielectric(-0.1, 1.5); // total internal reflection
        assert_eq!(r, 1.0);
        let f = fresnel_conductor(1.0, Vec3::splat(1.5), Vec3::ZERO);
        assert!((f.x - 0.04).abs() < 1e-4);
        // a perfect mirror (Mitsuba's "none": eta 0, k 1) reflects everything
        let f = fresnel_conductor(0.3, Vec3::ZERO, Vec3::ONE);
        assert!((f.x - 1.0).abs() < 1e-4);
        assert!((fresnel_diffuse_reflectance(1.0 / 1.5) - 0.596).abs() < 0.01);
    }
}
