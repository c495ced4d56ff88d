//! Conservative bounds of f·|cos θi| over a cone of incident directions — lightcuts' material
//! term, for glossy materials as well as diffuse ones.
//!
//! For a microfacet lobe, directions within angle δ of the mirror direction have half vectors
//! within δ/2 of the normal (reflection moves the incident direction at most twice as fast
//! as the half vector), and the distribution D decreases with the half vector's angle, so
//! D at max(0, δ_min)/2 bounds the lobe over the cone; Fresnel and masking are ≤ 1.

use super::bsdf::Bsdf;
use super::microfacet::{Microfacet, MicrofacetType};
use super::SurfaceBsdf;
use crate::math::cone::cos_sub_clamped;
use crate::math::{reflect_local, Rgb, FRAC_1_PI, PI};
use glam::Vec3;

/// Upper bound of D over half vectors at angle ≥ θ from the normal.
fn d_bound(mf: &Microfacet, theta: f32) -> f32 {
    let (au, av) = (mf.alpha_u, mf.alpha_v);
    let amax = au.max(av);
    let theta = theta.clamp(0.0, std::f32::consts::FRAC_PI_2);
    let t2 = theta.tan().powi(2);
    let iso = |a: f32, t2: f32| -> f32 {
        match mf.kind {
            MicrofacetType::Ggx => {
                let c2 = 1.0 / (1.0 + t2);
                1.0 / (PI * a * a * c2 * c2 * (1.0 + t2 / (a * a)).powi(2))
            }
            MicrofacetType::Beckmann => {
                // not monotone for α > 1/√2: its maximum is at tan²θ = 2α² − 1
                let t2 = t2.max(2.0 * a * a - 1.0);
                let c2 = 1.0 / (1.0 + t2);
                (-t2 / (a * a)).exp() / (PI * a * a * c2 * c2)
            }
        }
    };
    if !t2.is_finite() {
        return 0.0;
    }
    // an anisotropic lobe is below the isotropic one of its largest α, scaled
    let v = iso(amax, t2) * (amax * amax / (au * av));
    if v.is_finite() {
        v
    } else {
        f32::INFINITY
    }
}

/// Largest |cos θ| of directions in the cone (axis `a`, unit, local frame; half-angle with
/// cosine `cos_half`) — on the upper hemisphere only unless `both`.
#[inline]
pub fn max_cos(a: Vec3, cos_half: f32, both: bool) -> f32 {
    let c = if both { a.z.abs() } else { a.z };
    cos_sub_clamped(c.clamp(-1.0, 1.0), cos_half.clamp(-1.0, 1.0))
}

/// Upper bound of cos(angle between `z` and v) over the points v of a box (given by its
/// min and max corners, relative to the origin of the directions) — Walter et al.'s box
/// bound: the box's extent in a frame with `z` as its axis bounds z/|v| by
/// z_max / √(min x² + min y² + z_max²).
#[inline]
pub fn max_cos_box(z: Vec3, bmin: Vec3, bmax: Vec3) -> f32 {
    max_cos_box_in(&crate::math::Frame::from_normal(z), bmin, bmax)
}

/// [`max_cos_box`] in a given frame (its `n` is the axis). (Always inlined: the light
/// cut's hot spot, whose boxes were passed through memory and reloaded.)
#[inline(always)]
pub fn max_cos_box_in(f: &crate::math::Frame, bmin: Vec3, bmax: Vec3) -> f32 {
    // the box's extent in the frame: its centre transformed, its half size through |rows|
    let c = 0.5 * (bmin + bmax);
    let e = 0.5 * (bmax - bmin);
    let lc = f.to_local(c);
    let he = Vec3::new(f.s.abs().dot(e), f.t.abs().dot(e), f.n.abs().dot(e));
    let (lo, hi) = (lc - he, lc + he);
    if hi.z <= 0.0 {
        return 0.0;
    }
    let m2 = |a: f32, b: f32| {
        if a <= 0.0 && b >= 0.0 {
            0.0
        } else {
            (a * a).min(b * b)
        }
    };
    let d2 = m2(lo.x, hi.x) + m2(lo.y, hi.y);
    if d2 == 0.0 {
        return 1.0;
    }
    (hi.z / (d2 + hi.z * hi.z).sqrt()).min(1.0)
}

/// Smallest angle between direction `r` and the cone.
#[inline]
fn min_angle(a: Vec3, cos_half: f32, r: Vec3) -> f32 {
    let ang = a.dot(r).clamp(-1.0, 1.0).acos();
    (ang - cos_half.clamp(-1.0, 1.0).acos()).max(0.0)
}

impl Bsdf<'_> {
    /// Upper bound of `eval(wo, wi)` per channel for wi in the cone (local frame).
    pub fn bound_over_cone(&self, wo: Vec3, a: Vec3, cos_half: f32) -> Rgb {
        self.bound_over_cone_cos(wo, a, cos_half, 1.0)
    }

    /// As [`Self::bound_over_cone`], with an independent bound `cos_max` on cos θi over the
    /// directions (e.g. from the box the directions point into) — the smaller one is used.
    pub fn bound_over_cone_cos(&self, wo: Vec3, a: Vec3, cos_half: f32, cos_max: f32) -> Rgb {
        if wo.z <= 0.0 && !self.transmits() {
            return Rgb::ZERO;
        }
        let c = max_cos(a, cos_half, false).min(cos_max);
        if c <= 0.0 && !self.transmits() {
            return Rgb::ZERO;
        }
        let spec = |mf: &Microfacet| -> f32 {
            if c == 0.0 || wo.z <= 0.0 {
                return 0.0;
            }
            let delta = min_angle(a, cos_half, reflect_local(wo));
            d_bound(mf, 0.5 * delta) / (4.0 * wo.z)
        };
        match *self {
            Bsdf::Diffuse { reflectance } => reflectance * (FRAC_1_PI * c),
            Bsdf::RoughDiffuse {
                reflectance,
                sigma2,
                ..
            } => super::bsdf::oren_nayar_bound(reflectance, sigma2, wo.z, c),
            Bsdf::RoughConductor { mf, specular, .. } => specular * spec(&mf),
            Bsdf::RoughPlastic {
                mf,
                eta,
                diffuse,
                specular,
                tables,
                nonlinear,
                ..
            } => {
                let base = if nonlinear {
                    diffuse / (Vec3::ONE - diffuse * tables.internal_reflectance)
                } else {
                    diffuse / (1.0 - tables.internal_reflectance)
                };
                specular * spec(&mf) + base * (FRAC_1_PI / (eta * eta) * c)
            }
            Bsdf::Plastic {
                eta,
                diffuse,
                fdr_int,
                nonlinear,
                ..
            } => {
                let base = if nonlinear {
                    diffuse / (Vec3::ONE - diffuse * fdr_int)
                } else {
                    diffuse / (1.0 - fdr_int)
                };
                base * (FRAC_1_PI / (eta * eta) * c)
            }
            Bsdf::MetallicRoughness { .. } | Bsdf::Blend { .. } => match self.mix_parts() {
                Some((metal, plastic, m)) => {
                    metal.bound_over_cone_cos(wo, a, cos_half, cos_max) * m
                        + plastic.bound_over_cone_cos(wo, a, cos_half, cos_max) * (1.0 - m)
                }
                None => Rgb::ZERO,
            },
            Bsdf::Conductor { .. }
            | Bsdf::Dielectric { .. }
            | Bsdf::ThinDielectric { .. }
            | Bsdf::Null => Rgb::ZERO,
            Bsdf::RoughDielectric { .. } => Rgb::splat(f32::INFINITY),
        }
    }

    /// Largest value of eval(wo, ·) over all directions (the peak of a light's lobe).
    pub fn peak(&self, wo: Vec3) -> Rgb {
        self.bound_over_cone(wo, Vec3::Z, -1.0)
    }
}

impl SurfaceBsdf<'_> {
    /// Upper bound of `eval(wo, wi)` for world directions wi in the cone (axis `a`).
    pub fn bound_over_cone(&self, wo: Vec3, a: Vec3, cos_half: f32) -> Rgb {
        let mut lo = self.frame.to_local(wo);
        let mut la = self.frame.to_local(a);
        if self.two_sided && lo.z < 0.0 {
            lo.z = -lo.z;
            la.z = -la.z;
        }
        self.bsdf.bound_over_cone(lo, la, cos_half)
    }

    /// [`Self::bound_towards_box`] for a diffuse BSDF of `reflectance` (the common case,
    /// without leaving world space: ρ/π × the box's cosine bound; inlined into the light
    /// cut's loop).
    #[inline(always)]
    pub fn diffuse_bound_towards_box(
        &self,
        reflectance: Rgb,
        wo: Vec3,
        p: Vec3,
        bmin: Vec3,
        bmax: Vec3,
    ) -> Rgb {
        let mut frame = self.frame;
        if wo.dot(frame.n) <= 0.0 {
            if !self.two_sided {
                return Rgb::ZERO;
            }
            frame.n = -frame.n;
        }
        reflectance * (FRAC_1_PI * max_cos_box_in(&frame, bmin - p, bmax - p))
    }

    /// Upper bound of `eval(wo, wi)` for wi pointing from the shading point `p` into the box
    /// [bmin, bmax]: the cone around the box's bounding sphere, tightened by the box bound of
    /// the cosine at the receiver.
    pub fn bound_towards_box(
        &self,
        wo: Vec3,
        p: Vec3,
        bmin: Vec3,
        bmax: Vec3,
        a: Vec3,
        cos_half: f32,
    ) -> Rgb {
        if let Bsdf::Diffuse { reflectance } = self.bsdf {
            return self.diffuse_bound_towards_box(reflectance, wo, p, bmin, bmax);
        }
        let mut lo = self.frame.to_local(wo);
        let mut la = self.frame.to_local(a);
        let mut frame = self.frame;
        if self.two_sided && lo.z < 0.0 {
            lo.z = -lo.z;
            la.z = -la.z;
            frame.n = -frame.n;
        }
        let cos_max = if self.bsdf.transmits() {
            1.0
        } else {
            max_cos_box_in(&frame, bmin - p, bmax - p)
        };
        self.bsdf.bound_over_cone_cos(lo, la, cos_half, cos_max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_cosine_bound_is_conservative_and_tight_for_flat_boxes() {
        let mut rng = crate::sampling::Pcg32::new(8, 8);
        for _ in 0..5000 {
            let z = warp::square_to_uniform_sphere(Vec2::new(rng.next_f32(), rng.next_f32()));
            let lo = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 4.0 - 2.0;
            let hi = lo + Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            let b = max_cos_box(z, lo, hi);
            for _ in 0..16 {
                let v = lo + (hi - lo) * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
                let c = z.dot(v.normalize());
                assert!(c <= b + 1e-5, "cos {c} above bound {b}");
            }
        }
        // a thin box in the plane z = 0 next to the origin: nothing above the horizon
        let b = max_cos_box(
            Vec3::Z,
            Vec3::new(0.1, -1.0, -1e-4),
            Vec3::new(2.0, 1.0, 1e-4),
        );
        assert!(b < 1e-3, "{b}");
    }
    use crate::material::{Material, MaterialKind, Texture, TransportMode};
    use crate::sampling::{warp, Pcg32};
    use glam::Vec2;

    /// The bound is never below the true value, over random cones and directions inside them.
    #[test]
    fn bounds_are_conservative() {
        let mut mats = vec![
            MaterialKind::Diffuse {
                reflectance: Texture::Constant(Vec3::new(0.8, 0.4, 0.2)),
            },
            MaterialKind::RoughDiffuse {
                reflectance: Texture::Constant(Vec3::new(0.9, 0.4, 0.2)),
                alpha: Texture::constant(0.7),
                fast: false,
            },
            MaterialKind::RoughDiffuse {
                reflectance: Texture::Constant(Vec3::new(0.9, 0.4, 0.2)),
                alpha: Texture::constant(1.5),
                fast: true,
            },
            MaterialKind::RoughConductor {
                distribution: MicrofacetType::Ggx,
                alpha_u: Texture::constant(0.1),
                alpha_v: Texture::constant(0.1),
                eta: Vec3::splat(0.2),
                k: Vec3::splat(3.0),
                specular: Texture::constant(1.0),
            },
            MaterialKind::RoughConductor {
                distribution: MicrofacetType::Ggx,
                alpha_u: Texture::constant(0.05),
                alpha_v: Texture::constant(0.3),
                eta: Vec3::splat(0.2),
                k: Vec3::splat(3.0),
                specular: Texture::constant(1.0),
            },
            MaterialKind::RoughConductor {
                distribution: MicrofacetType::Beckmann,
                alpha_u: Texture::constant(0.9),
                alpha_v: Texture::constant(0.9),
                eta: Vec3::splat(0.2),
                k: Vec3::splat(3.0),
                specular: Texture::constant(1.0),
            },
            Material::rough_plastic(
                MicrofacetType::Ggx,
                0.15,
                1.5,
                Texture::constant(0.8),
                Texture::constant(1.0),
                false,
            ),
            MaterialKind::Plastic {
                eta: 1.5,
                diffuse: Texture::constant(0.6),
                specular: Texture::constant(1.0),
                nonlinear: true,
            },
            Material::metallic_roughness(
                Texture::constant(0.8),
                Texture::constant(0.6),
                Texture::constant(0.1),
                0.2,
            ),
        ];
        let mut rng = Pcg32::new(4, 2);
        // diffuse blended with the first rough conductor above
        let mut second = Material::diffuse(Vec3::ONE);
        second.kind = mats
            .iter()
            .find(|m| matches!(m, MaterialKind::RoughConductor { .. }))
            .cloned()
            .expect("a rough conductor");
        mats.push(MaterialKind::Blend {
            first: Box::new(Material::diffuse(Vec3::new(0.3, 0.6, 0.9))),
            second: Box::new(second),
            weight: Texture::constant(0.4),
        });
        for kind in mats {
            let m = Material {
                name: "m".into(),
                kind,
                two_sided: false,
                normal_map: None,
                alpha: None,
            };
            let b = m.bsdf_at(Vec2::ZERO);
            for _ in 0..3000 {
                let wo =
                    warp::square_to_uniform_hemisphere(Vec2::new(rng.next_f32(), rng.next_f32()));
                let a = warp::square_to_uniform_sphere(Vec2::new(rng.next_f32(), rng.next_f32()));
                let cos_half = 1.0 - rng.next_f32() * rng.next_f32() * 0.5;
                let bound = b.bound_over_cone(wo, a, cos_half);
                let f = crate::math::Frame::from_normal(a);
                for _ in 0..8 {
                    let wi = f.to_world(warp::square_to_uniform_cone(
                        Vec2::new(rng.next_f32(), rng.next_f32()),
                        cos_half,
                    ));
                    let v = b.eval(wo, wi, TransportMode::Radiance);
                    assert!(
                        (v - bound).max_element() <= 1e-4 * bound.max_element().max(1.0),
                        "{}: eval {v:?} above bound {bound:?} (wo {wo:?}, cone {a:?} {cos_half})",
                        m.type_name()
                    );
                }
            }
        }
    }
}
