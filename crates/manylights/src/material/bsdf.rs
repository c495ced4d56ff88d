//! Per-hit BSDFs in the local shading frame (z = normal), one closed enum.
//!
//! Conventions (pbrt's names, Mitsuba's maths): `wo` points towards the viewer (Mitsuba's
//! `si.wi`), `wi` towards the light. [`Bsdf::eval`] returns f·|cosθi| — the BSDF times the
//! foreshortening of the light direction, as Mitsuba's `eval` does — and every `sample`
//! returns the weight f·|cosθi|/pdf with its pdf beside it.
//!
//! One-sided models (diffuse, conductors, plastics) are black from behind; the material's
//! `two_sided` flag (Mitsuba's `twosided`) mirrors both directions to the front first.

use super::microfacet::{fresnel_conductor, fresnel_dielectric, refract, Microfacet};
use crate::math::{reflect, reflect_local, Rgb, FRAC_1_PI};
use crate::sampling::warp;
use glam::{Vec2, Vec3};

/// Whether light or importance is being transported (they differ only for refraction).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransportMode {
    Radiance,
    Importance,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsdfSample {
    pub wi: Vec3,
    /// f·|cosθi| / pdf
    pub weight: Rgb,
    /// Solid-angle density; for delta lobes the discrete probability of the lobe.
    pub pdf: f32,
    pub delta: bool,
    /// Relative IOR crossed (1 for reflection), for Russian roulette.
    pub eta: f32,
}

/// Tables Mitsuba's `roughplastic` precomputes per (alpha, eta): transmittance into the
/// coating by incident cosine, and the internal diffuse reflectance.
#[derive(Clone, Debug, PartialEq)]
pub struct RoughPlasticTables {
    pub external_transmittance: Vec<f32>,
    pub internal_reflectance: f32,
}

pub const ROUGH_TRANSMITTANCE_RES: usize = 64;

impl RoughPlasticTables {
    pub fn lerp(&self, x: f32) -> f32 {
        let n = self.external_transmittance.len();
        let x = x.clamp(0.0, 1.0) * (n - 1) as f32;
        let i = (x as usize).min(n - 2);
        let w1 = x - i as f32;
        self.external_transmittance[i] * (1.0 - w1) + self.external_transmittance[i + 1] * w1
    }

    /// Computes the tables by Gauss–Legendre quadrature over visible normals, discretised as
    /// Mitsuba does (64 cosines from 1e-6 to 1; internal reflectance as twice the mean of
    /// R(μ)·μ over them), so its bias is matched too.
    pub fn compute(mf: &Microfacet, eta: f32) -> RoughPlasticTables {
        let res = ROUGH_TRANSMITTANCE_RES;
        let mus: Vec<f32> = (0..res)
            .map(|i| (i as f32 / (res - 1) as f32).max(1e-6))
            .collect();
        let wi_of = |mu: f32| Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
        // Mitsuba integrates over visible normals with 32 (eta > 1) or 128 nodes; our Beckmann
        // sampler is not a visible-normal one, so it needs more nodes for the same accuracy.
        let boost = if mf.kind == super::microfacet::MicrofacetType::Beckmann {
            2
        } else {
            1
        };
        let ext: Vec<f32> = mus
            .iter()
            .map(|&mu| {
                let wi = wi_of(mu);
                quadrature(boost * if eta > 1.0 { 32 } else { 128 }, |u| {
                    let (m, w) = visible_normal(mf, wi, u);
                    let (f, cos_t, _, eta_ti) = fresnel_dielectric(wi.dot(m), eta);
                    let wo = refract(wi, m, cos_t, eta_ti);
                    if wo.z * wi.z >= 0.0 {
                        0.0
                    } else {
                        w * mf.g1(wo, m) * (1.0 - f)
                    }
                })
            })
            .collect();
        let inv_eta = 1.0 / eta;
        let internal: f32 = mus
            .iter()
            .map(|&mu| {
                let wi = wi_of(mu);
                let r = quadrature(boost * if inv_eta > 1.0 { 32 } else { 128 }, |u| {
                    let (m, w) = visible_normal(mf, wi, u);
                    let wo = reflect(wi, m);
                    if wo.z <= 0.0 || wi.z <= 0.0 {
                        return 0.0;
                    }
                    let (f, ..) = fresnel_dielectric(wi.dot(m), inv_eta);
                    w * mf.g1(wo, m) * f
                });
                r * mu
            })
            .sum::<f32>()
            / res as f32
            * 2.0;
        RoughPlasticTables {
            external_transmittance: ext,
            internal_reflectance: internal,
        }
    }
}

/// A microfacet normal with the weight that turns our sampler into an expectation over
/// visible normals (1 for GGX, whose sampler samples them directly).
fn visible_normal(mf: &Microfacet, wi: Vec3, u: Vec2) -> (Vec3, f32) {
    let (m, pdf) = mf.sample(wi, u);
    match mf.kind {
        super::microfacet::MicrofacetType::Ggx => (m, 1.0),
        super::microfacet::MicrofacetType::Beckmann => {
            let vis = mf.d(m) * mf.g1(wi, m) * wi.dot(m).max(0.0) / wi.z;
            (m, if pdf > 0.0 { vis / pdf } else { 0.0 })
        }
    }
}

/// Gauss–Legendre quadrature of `f` over [0,1]².
fn quadrature(n: usize, f: impl Fn(Vec2) -> f32) -> f32 {
    let (x, w) = gauss_legendre(n);
    let mut acc = 0.0f64;
    for i in 0..n {
        for j in 0..n {
            let u = Vec2::new(0.5 * x[i] as f32 + 0.5, 0.5 * x[j] as f32 + 0.5);
            acc += f(u) as f64 * w[i] * w[j] * 0.25;
        }
    }
    acc as f32
}

/// Nodes and weights of n-point Gauss–Legendre quadrature on [-1, 1] (Newton on P_n).
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0f64, z);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            dp = n as f64 * (z * p1 - p0) / (z * z - 1.0);
            let dz = p1 / dp;
            z -= dz;
            if dz.abs() < 1e-15 {
                break;
            }
        }
        x[i] = z;
        w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
    (x, w)
}

/// A BSDF with its parameters resolved at one hit (textures already looked up).
#[derive(Clone, Copy, Debug)]
pub enum Bsdf<'a> {
    Diffuse {
        reflectance: Rgb,
    },
    /// Oren–Nayar rough diffuse, as Mitsuba 0.6's `roughdiffuse` evaluates it
    /// ([`oren_nayar`]); `sigma2` is the slope variance, (α/√2)².
    RoughDiffuse {
        reflectance: Rgb,
        sigma2: f32,
        fast: bool,
    },
    /// Smooth conductor (mirror with complex Fresnel).
    Conductor {
        eta: Rgb,
        k: Rgb,
        specular: Rgb,
    },
    RoughConductor {
        mf: Microfacet,
        eta: Rgb,
        k: Rgb,
        specular: Rgb,
    },
    /// Smooth plastic: Fresnel-weighted delta coat over a diffuse base (Mitsuba `plastic`).
    Plastic {
        eta: f32,
        diffuse: Rgb,
        specular: Rgb,
        fdr_int: f32,
        nonlinear: bool,
        specular_weight: f32,
    },
    /// GGX/Beckmann coat over a diffuse base (Mitsuba `roughplastic`).
    RoughPlastic {
        mf: Microfacet,
        eta: f32,
        diffuse: Rgb,
        specular: Rgb,
        tables: &'a RoughPlasticTables,
        nonlinear: bool,
        specular_weight: f32,
    },
    /// Smooth dielectric interface (glass); `eta` = interior / exterior IOR.
    Dielectric {
        eta: f32,
        reflect: Rgb,
        transmit: Rgb,
    },
    /// Thin dielectric sheet (no refraction offset, Mitsuba `thindielectric`).
    ThinDielectric {
        eta: f32,
        reflect: Rgb,
        transmit: Rgb,
    },
    RoughDielectric {
        mf: Microfacet,
        eta: f32,
        reflect: Rgb,
        transmit: Rgb,
    },
    /// glTF metallic-roughness with metallic strictly between 0 and 1: `metallic` × a GGX
    /// conductor (a mirror's Fresnel tinted by `base`) + (1 − `metallic`) × a GGX rough
    /// plastic (IOR `eta`, white coat) over `base`. eval and pdf are the weighted sums;
    /// sampling picks a lobe with probability equal to its weight (one-sample MIS).
    MetallicRoughness {
        metal_mf: Microfacet,
        plastic_mf: Microfacet,
        base: Rgb,
        metallic: f32,
        eta: f32,
        tables: &'a RoughPlasticTables,
        specular_weight: f32,
    },
    /// Mitsuba's `blendbsdf`: (1 − `weight`) × `first` + `weight` × `second`, each
    /// resolved at `uv` when used ([`Bsdf::mix_parts`]); sampled as the metal/plastic
    /// blend is, a part picked with probability equal to its weight.
    Blend {
        first: &'a super::Material,
        second: &'a super::Material,
        uv: Vec2,
        weight: f32,
    },
    /// Lets light pass unchanged (Mitsuba `null`).
    Null,
}

impl<'a> Bsdf<'a> {
    /// The two parts of a mixture and the first one's weight: [`Bsdf::MetallicRoughness`]'s
    /// metal and plastic, [`Bsdf::Blend`]'s second and first BSDF; `None` for every other.
    #[inline]
    pub fn mix_parts(&self) -> Option<(Bsdf<'a>, Bsdf<'a>, f32)> {
        match *self {
            Bsdf::Blend {
                first,
                second,
                uv,
                weight,
            } => Some((second.bsdf_at(uv), first.bsdf_at(uv), weight)),
            Bsdf::MetallicRoughness {
                metal_mf,
                plastic_mf,
                base,
                metallic,
                eta,
                tables,
                specular_weight,
            } => Some((
                Bsdf::RoughConductor {
                    mf: metal_mf,
                    eta: Vec3::ZERO,
                    k: Vec3::ONE,
                    specular: base,
                },
                Bsdf::RoughPlastic {
                    mf: plastic_mf,
                    eta,
                    diffuse: base,
                    specular: Vec3::ONE,
                    tables,
                    nonlinear: false,
                    specular_weight,
                },
                metallic,
            )),
            _ => None,
        }
    }
}

impl Bsdf<'_> {
    /// All lobes are delta (no point in sampling lights from here).
    pub fn is_delta(&self) -> bool {
        if let Some((a, b, _)) = self.blend_parts() {
            return a.is_delta() && b.is_delta();
        }
        matches!(
            self,
            Bsdf::Conductor { .. }
                | Bsdf::Dielectric { .. }
                | Bsdf::ThinDielectric { .. }
                | Bsdf::Null
        )
    }

    /// Has a delta lobe (a path through it cannot be found by light sampling).
    pub fn has_delta(&self) -> bool {
        if let Some((a, b, _)) = self.blend_parts() {
            return a.has_delta() || b.has_delta();
        }
        self.is_delta() || matches!(self, Bsdf::Plastic { .. })
    }

    /// [`Self::mix_parts`] of a [`Bsdf::Blend`] only.
    #[inline]
    fn blend_parts(&self) -> Option<(Bsdf<'_>, Bsdf<'_>, f32)> {
        match self {
            Bsdf::Blend { .. } => self.mix_parts(),
            _ => None,
        }
    }

    /// Whether the BSDF transmits (both hemispheres matter).
    pub fn transmits(&self) -> bool {
        if let Some((a, b, _)) = self.blend_parts() {
            return a.transmits() || b.transmits();
        }
        matches!(
            self,
            Bsdf::Dielectric { .. }
                | Bsdf::ThinDielectric { .. }
                | Bsdf::RoughDielectric { .. }
                | Bsdf::Null
        )
    }

    /// Approximate albedo colour (for AOVs, VPL heuristics).
    pub fn albedo(&self) -> Rgb {
        match *self {
            Bsdf::Diffuse { reflectance } | Bsdf::RoughDiffuse { reflectance, .. } => reflectance,
            Bsdf::Conductor { specular, .. } | Bsdf::RoughConductor { specular, .. } => specular,
            Bsdf::Plastic { diffuse, .. } | Bsdf::RoughPlastic { diffuse, .. } => diffuse,
            Bsdf::MetallicRoughness { base, .. } => base,
            Bsdf::Blend { .. } => match self.mix_parts() {
                Some((a, b, w)) => a.albedo() * w + b.albedo() * (1.0 - w),
                None => Vec3::ZERO,
            },
            Bsdf::Dielectric { transmit, .. }
            | Bsdf::ThinDielectric { transmit, .. }
            | Bsdf::RoughDielectric { transmit, .. } => transmit,
            Bsdf::Null => Vec3::ONE,
        }
    }

    /// f·|cosθi| for the pair (wo towards viewer, wi towards light), local frame.
    pub fn eval(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> Rgb {
        let (ci, co) = (wi.z, wo.z);
        match *self {
            Bsdf::Diffuse { reflectance } => {
                if ci > 0.0 && co > 0.0 {
                    reflectance * (FRAC_1_PI * ci)
                } else {
                    Vec3::ZERO
                }
            }
            Bsdf::RoughDiffuse {
                reflectance,
                sigma2,
                fast,
            } => {
                if ci <= 0.0 || co <= 0.0 {
                    return Vec3::ZERO;
                }
                oren_nayar(reflectance, sigma2, fast, wo, wi)
            }
            Bsdf::RoughConductor {
                mf,
                eta,
                k,
                specular,
            } => {
                if ci <= 0.0 || co <= 0.0 {
                    return Vec3::ZERO;
                }
                let h = (wo + wi).normalize();
                let d = mf.d(h);
                if d == 0.0 {
                    return Vec3::ZERO;
                }
                let g = mf.g(wo, wi, h);
                let f = fresnel_conductor(wo.dot(h), eta, k);
                specular * f * (d * g / (4.0 * co))
            }
            Bsdf::Plastic {
                eta,
                diffuse,
                fdr_int,
                nonlinear,
                ..
            } => {
                if ci <= 0.0 || co <= 0.0 {
                    return Vec3::ZERO;
                }
                let (f_o, ..) = fresnel_dielectric(co, eta);
                let (f_i, ..) = fresnel_dielectric(ci, eta);
                let diff = plastic_base(diffuse, fdr_int, nonlinear);
                diff * (FRAC_1_PI / (eta * eta) * ci * (1.0 - f_o) * (1.0 - f_i))
            }
            Bsdf::RoughPlastic {
                mf,
                eta,
                diffuse,
                specular,
                tables,
                nonlinear,
                ..
            } => {
                if ci <= 0.0 || co <= 0.0 {
                    return Vec3::ZERO;
                }
                let h = (wo + wi).normalize();
                let d = mf.d(h);
                let (f, ..) = fresnel_dielectric(wo.dot(h), eta);
                let g = mf.g(wo, wi, h);
                let spec = specular * (f * d * g / (4.0 * co));
                let (t_o, t_i) = (tables.lerp(co), tables.lerp(ci));
                let diff = plastic_base(diffuse, tables.internal_reflectance, nonlinear);
                spec + diff * (FRAC_1_PI / (eta * eta) * ci * t_o * t_i)
            }
            Bsdf::RoughDielectric {
                mf,
                eta,
                reflect: kr,
                transmit: kt,
            } => rough_dielectric_eval(&mf, eta, kr, kt, wo, wi, mode),
            Bsdf::MetallicRoughness { .. } | Bsdf::Blend { .. } => {
                let Some((metal, plastic, m)) = self.mix_parts() else {
                    return Vec3::ZERO;
                };
                metal.eval(wo, wi, mode) * m + plastic.eval(wo, wi, mode) * (1.0 - m)
            }
            Bsdf::Conductor { .. }
            | Bsdf::Dielectric { .. }
            | Bsdf::ThinDielectric { .. }
            | Bsdf::Null => Vec3::ZERO,
        }
    }

    /// [`Self::eval`] and [`Self::pdf`] of one pair at once (next-event estimation needs
    /// both): a diffuse lobe reads its cosines once, without a second dispatch.
    #[inline]
    pub fn eval_pdf(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> (Rgb, f32) {
        match *self {
            Bsdf::Diffuse { reflectance } => {
                let (ci, co) = (wi.z, wo.z);
                if ci > 0.0 && co > 0.0 {
                    (reflectance * (FRAC_1_PI * ci), FRAC_1_PI * ci)
                } else {
                    // (the pdf of a direction below is 0 too: `cosine_hemisphere_pdf`)
                    (Vec3::ZERO, 0.0)
                }
            }
            _ => (self.eval(wo, wi, mode), self.pdf(wo, wi)),
        }
    }

    /// Solid-angle density of [`Self::sample`] producing `wi` (0 for delta lobes).
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        let (ci, co) = (wi.z, wo.z);
        match *self {
            Bsdf::Diffuse { .. } | Bsdf::RoughDiffuse { .. } => {
                if co > 0.0 {
                    warp::cosine_hemisphere_pdf(wi)
                } else {
                    0.0
                }
            }
            Bsdf::RoughConductor { mf, .. } => {
                if ci <= 0.0 || co <= 0.0 {
                    return 0.0;
                }
                let h = (wo + wi).normalize();
                mf.pdf(wo, h) / (4.0 * wi.dot(h).abs())
            }
            Bsdf::Plastic {
                eta,
                specular_weight,
                ..
            } => {
                if ci <= 0.0 || co <= 0.0 {
                    return 0.0;
                }
                let (f_o, ..) = fresnel_dielectric(co, eta);
                let ps = f_o * specular_weight;
                let pd = (1.0 - f_o) * (1.0 - specular_weight);
                warp::cosine_hemisphere_pdf(wi) * pd / (ps + pd)
            }
            Bsdf::RoughPlastic {
                mf,
                tables,
                specular_weight,
                ..
            } => {
                if ci <= 0.0 || co <= 0.0 {
                    return 0.0;
                }
                let ps = rough_plastic_spec_prob(tables, co, specular_weight);
                let h = (wo + wi).normalize();
                let spec = mf.pdf(wo, h) / (4.0 * wi.dot(h).abs());
                ps * spec + (1.0 - ps) * warp::cosine_hemisphere_pdf(wi)
            }
            Bsdf::RoughDielectric { mf, eta, .. } => rough_dielectric_pdf(&mf, eta, wo, wi),
            Bsdf::MetallicRoughness { .. } | Bsdf::Blend { .. } => {
                let Some((metal, plastic, m)) = self.mix_parts() else {
                    return 0.0;
                };
                metal.pdf(wo, wi) * m + plastic.pdf(wo, wi) * (1.0 - m)
            }
            Bsdf::Conductor { .. }
            | Bsdf::Dielectric { .. }
            | Bsdf::ThinDielectric { .. }
            | Bsdf::Null => 0.0,
        }
    }

    /// Samples an incident direction given `wo`. `uc` picks a lobe, `u` the direction.
    pub fn sample(&self, wo: Vec3, uc: f32, u: Vec2, mode: TransportMode) -> Option<BsdfSample> {
        let co = wo.z;
        let from_eval = |wi: Vec3, bsdf: &Bsdf| -> Option<BsdfSample> {
            let pdf = bsdf.pdf(wo, wi);
            if !(pdf > 0.0) {
                return None;
            }
            let f = bsdf.eval(wo, wi, mode);
            Some(BsdfSample {
                wi,
                weight: f / pdf,
                pdf,
                delta: false,
                eta: 1.0,
            })
        };
        match *self {
            Bsdf::Diffuse { reflectance } => sample_diffuse(reflectance, co, u),
            Bsdf::RoughDiffuse { .. } => {
                if co <= 0.0 {
                    return None;
                }
                from_eval(warp::square_to_cosine_hemisphere(u), self)
            }
            Bsdf::Conductor { eta, k, specular } => {
                if co <= 0.0 {
                    return None;
                }
                Some(BsdfSample {
                    wi: reflect_local(wo),
                    weight: specular * fresnel_conductor(co, eta, k),
                    pdf: 1.0,
                    delta: true,
                    eta: 1.0,
                })
            }
            Bsdf::RoughConductor { mf, .. } => {
                if co <= 0.0 {
                    return None;
                }
                let (m, _) = mf.sample(wo, u);
                let wi = reflect(wo, m);
                if wi.z <= 0.0 {
                    return None;
                }
                from_eval(wi, self)
            }
            Bsdf::Plastic {
                eta,
                specular,
                specular_weight,
                ..
            } => {
                if co <= 0.0 {
                    return None;
                }
                let (f_o, ..) = fresnel_dielectric(co, eta);
                let ps = f_o * specular_weight;
                let pd = (1.0 - f_o) * (1.0 - specular_weight);
                let ps = ps / (ps + pd);
                if uc < ps {
                    Some(BsdfSample {
                        wi: reflect_local(wo),
                        weight: specular * (f_o / ps),
                        pdf: ps,
                        delta: true,
                        eta: 1.0,
                    })
                } else {
                    let wi = warp::square_to_cosine_hemisphere(u);
                    if wi.z <= 0.0 {
                        return None;
                    }
                    from_eval(wi, self)
                }
            }
            Bsdf::RoughPlastic {
                mf,
                tables,
                specular_weight,
                ..
            } => {
                if co <= 0.0 {
                    return None;
                }
                let ps = rough_plastic_spec_prob(tables, co, specular_weight);
                let wi = if uc < ps {
                    reflect(wo, mf.sample(wo, u).0)
                } else {
                    warp::square_to_cosine_hemisphere(u)
                };
                if wi.z <= 0.0 {
                    return None;
                }
                from_eval(wi, self)
            }
            Bsdf::Dielectric {
                eta,
                reflect: kr,
                transmit: kt,
            } => {
                let (r, cos_t, eta_it, eta_ti) = fresnel_dielectric(co, eta);
                if uc <= r {
                    Some(BsdfSample {
                        wi: reflect_local(wo),
                        weight: kr,
                        pdf: r,
                        delta: true,
                        eta: 1.0,
                    })
                } else {
                    let wi = Vec3::new(-eta_ti * wo.x, -eta_ti * wo.y, cos_t);
                    let scale = if mode == TransportMode::Radiance {
                        eta_ti * eta_ti
                    } else {
                        1.0
                    };
                    Some(BsdfSample {
                        wi,
                        weight: kt * scale,
                        pdf: 1.0 - r,
                        delta: true,
                        eta: eta_it,
                    })
                }
            }
            Bsdf::ThinDielectric {
                eta,
                reflect: kr,
                transmit: kt,
            } => {
                let (mut r, ..) = fresnel_dielectric(co.abs(), eta);
                // inter-reflections inside the sheet
                if r < 1.0 {
                    r += (1.0 - r) * (1.0 - r) * r / (1.0 - r * r);
                }
                if uc <= r {
                    Some(BsdfSample {
                        wi: reflect_local(wo),
                        weight: kr,
                        pdf: r,
                        delta: true,
                        eta: 1.0,
                    })
                } else {
                    Some(BsdfSample {
                        wi: -wo,
                        weight: kt,
                        pdf: 1.0 - r,
                        delta: true,
                        eta: 1.0,
                    })
                }
            }
            Bsdf::RoughDielectric { mf, eta, .. } => {
                let side = if co >= 0.0 { 1.0 } else { -1.0 };
                let wo_up = wo * side;
                let (m, _) = mf.sample(wo_up, u);
                let (f, cos_t, eta_it, eta_ti) = fresnel_dielectric(wo.dot(m), eta);
                let (wi, reflected) = if uc <= f {
                    (reflect(wo, m), true)
                } else {
                    (refract(wo, m, cos_t, eta_ti), false)
                };
                if reflected && wi.z * co <= 0.0 || !reflected && wi.z * co >= 0.0 {
                    return None;
                }
                let mut s = from_eval(wi, self)?;
                if !reflected {
                    s.eta = eta_it;
                }
                Some(s)
            }
            Bsdf::MetallicRoughness { .. } | Bsdf::Blend { .. } => {
                let (metal, plastic, m) = self.mix_parts()?;
                // pick a lobe by uc, reuse what is left of uc inside the lobe
                let (s, chosen) = if uc < m {
                    (metal.sample(wo, uc / m, u, mode)?, m)
                } else {
                    let uc = ((uc - m) / (1.0 - m)).min(1.0 - f32::EPSILON);
                    (plastic.sample(wo, uc, u, mode)?, 1.0 - m)
                };
                if s.delta {
                    // a blend's delta part: f = chosen × its f, picked with that probability
                    return Some(BsdfSample {
                        pdf: s.pdf * chosen,
                        ..s
                    });
                }
                from_eval(s.wi, self)
            }
            Bsdf::Null => Some(BsdfSample {
                wi: -wo,
                weight: Vec3::ONE,
                pdf: 1.0,
                delta: true,
                eta: 1.0,
            }),
        }
    }
}

/// Oren–Nayar's f·cos θi, as Mitsuba 0.6's `roughdiffuse` writes it: the full model with
/// its inter-reflection term (Oren & Nayar 1994, eq. 30 with the ρ² term), or with `fast`
/// the "qualitative" A + B·max(0, cos Δφ)·sin α·tan β. Both directions above the surface.
pub(crate) fn oren_nayar(rho: Rgb, sigma2: f32, fast: bool, wo: Vec3, wi: Vec3) -> Rgb {
    let (co, ci) = (wo.z.min(1.0), wi.z.min(1.0));
    let (so, si) = (
        (1.0 - co * co).max(0.0).sqrt(),
        (1.0 - ci * ci).max(0.0).sqrt(),
    );
    // cos(φo − φi), 0 where either direction is the normal
    let cos_dphi = if so > 1e-4 && si > 1e-4 {
        ((wo.x * wi.x + wo.y * wi.y) / (so * si)).clamp(-1.0, 1.0)
    } else {
        0.0
    };
    // α = max(θo, θi), β = min: sin α from the more grazing one, tan β from the other
    let (sin_a, sin_b, tan_b) = if ci > co {
        (so, si, si / ci)
    } else {
        (si, so, so / co)
    };
    if fast {
        let a = 1.0 - 0.5 * sigma2 / (sigma2 + 0.33);
        let b = 0.45 * sigma2 / (sigma2 + 0.09);
        return rho * (FRAC_1_PI * ci * (a + b * cos_dphi.max(0.0) * sin_a * tan_b));
    }
    let (alpha, beta) = (co.acos().max(ci.acos()), co.acos().min(ci.acos()));
    let t = sigma2 / (sigma2 + 0.09);
    let t2 = 4.0 * FRAC_1_PI * FRAC_1_PI * alpha * beta;
    let t3 = 2.0 * beta * FRAC_1_PI;
    let c1 = 1.0 - 0.5 * sigma2 / (sigma2 + 0.33);
    let c2 = 0.45
        * t
        * if cos_dphi > 0.0 {
            sin_a
        } else {
            sin_a - t3 * t3 * t3
        };
    let c3 = 0.125 * t * t2 * t2;
    let c4 = 0.17 * sigma2 / (sigma2 + 0.13);
    // tan((α + β)/2) by the half-angle formula
    let cos_a = (1.0 - sin_a * sin_a).max(0.0).sqrt();
    let cos_b = (1.0 - sin_b * sin_b).max(0.0).sqrt();
    let tan_half = (sin_a + sin_b) / (cos_a + cos_b).max(1e-7);
    let single = c1 + cos_dphi * c2 * tan_b + (1.0 - cos_dphi.abs()) * c3 * tan_half;
    let double = c4 * (1.0 - cos_dphi * t3 * t3);
    (rho * single + rho * rho * double) * (FRAC_1_PI * ci)
}

/// An upper bound of [`oren_nayar`]'s f·cos θi over every θi with cos θi ≤ `c`, for a
/// fixed `wo` (the lightcuts material bound): each term of the full model bounded apart
/// (the fast model's terms are the first two of them).
pub(crate) fn oren_nayar_bound(rho: Rgb, sigma2: f32, co: f32, c: f32) -> Rgb {
    let co = co.clamp(1e-4, 1.0);
    let so = (1.0 - co * co).max(0.0).sqrt();
    let t = sigma2 / (sigma2 + 0.09);
    let c1 = 1.0 - 0.5 * sigma2 / (sigma2 + 0.33);
    // sin α tan β cos θi ≤ max(1, tan θo)·c; tan((α+β)/2) cos θi ≤ (1 + sin θo)/cos θo · c
    let single = c1 + 0.45 * t * (so / co).max(1.0) + 0.125 * t * (1.0 + so) / co;
    let double = 2.0 * 0.17 * sigma2 / (sigma2 + 0.13);
    (rho * single + rho * rho * double) * (FRAC_1_PI * c.max(0.0))
}

#[inline]
fn plastic_base(diffuse: Rgb, internal: f32, nonlinear: bool) -> Rgb {
    if nonlinear {
        diffuse / (Vec3::ONE - diffuse * internal)
    } else {
        diffuse / (1.0 - internal)
    }
}

#[inline]
fn rough_plastic_spec_prob(tables: &RoughPlasticTables, co: f32, specular_weight: f32) -> f32 {
    let t_o = tables.lerp(co);
    let ps = (1.0 - t_o) * specular_weight;
    let pd = t_o * (1.0 - specular_weight);
    ps / (ps + pd)
}

/// Half vector of a rough dielectric configuration, oriented to +z, and the eta of the
/// side `wo` is on. None for grazing/degenerate pairs.
#[inline]
fn dielectric_half(eta: f32, wo: Vec3, wi: Vec3) -> Option<(Vec3, bool, f32)> {
    let (co, ci) = (wo.z, wi.z);
    if co == 0.0 || ci == 0.0 {
        return None;
    }
    let reflected = co * ci > 0.0;
    let eta_side = if co > 0.0 { eta } else { 1.0 / eta };
    let m = (wo + wi * if reflected { 1.0 } else { eta_side }).normalize_or_zero();
    if m == Vec3::ZERO {
        return None;
    }
    let m = if m.z < 0.0 { -m } else { m };
    // discard back-facing microfacets
    if wo.dot(m) * co <= 0.0 || wi.dot(m) * ci <= 0.0 {
        return None;
    }
    Some((m, reflected, eta_side))
}

fn rough_dielectric_eval(
    mf: &Microfacet,
    eta: f32,
    kr: Rgb,
    kt: Rgb,
    wo: Vec3,
    wi: Vec3,
    mode: TransportMode,
) -> Rgb {
    let Some((m, reflected, eta_side)) = dielectric_half(eta, wo, wi) else {
        return Vec3::ZERO;
    };
    let d = mf.d(m);
    let (f, ..) = fresnel_dielectric(wo.dot(m), eta);
    let g = mf.g(wo, wi, m);
    if reflected {
        kr * (f * d * g / (4.0 * wo.z.abs()))
    } else {
        let denom = wo.dot(m) + eta_side * wi.dot(m);
        let scale = if mode == TransportMode::Radiance {
            1.0 / (eta_side * eta_side)
        } else {
            1.0
        };
        let v = scale * (1.0 - f) * d * g * eta_side * eta_side * wo.dot(m) * wi.dot(m)
            / (wo.z * denom * denom);
        kt * v.abs()
    }
}

fn rough_dielectric_pdf(mf: &Microfacet, eta: f32, wo: Vec3, wi: Vec3) -> f32 {
    let Some((m, reflected, eta_side)) = dielectric_half(eta, wo, wi) else {
        return 0.0;
    };
    let dm_dwi = if reflected {
        1.0 / (4.0 * wi.dot(m))
    } else {
        let denom = wo.dot(m) + eta_side * wi.dot(m);
        eta_side * eta_side * wi.dot(m) / (denom * denom)
    };
    let wo_up = if wo.z >= 0.0 { wo } else { -wo };
    let mut p = mf.pdf(wo_up, m);
    let (f, ..) = fresnel_dielectric(wo.dot(m), eta);
    p *= if reflected { f } else { 1.0 - f };
    (p * dm_dwi).abs()
}

/// [`Bsdf::sample`] of a diffuse surface (`co`: cos θo), which the path tracer's
/// [`super::SurfaceBsdf::sample`] also takes inline, past the call and the match.
#[inline(always)]
pub(crate) fn sample_diffuse(reflectance: Rgb, co: f32, u: Vec2) -> Option<BsdfSample> {
    if co <= 0.0 {
        return None;
    }
    let wi = warp::square_to_cosine_hemisphere(u);
    if wi.z <= 0.0 {
        return None;
    }
    Some(BsdfSample {
        wi,
        weight: reflectance,
        pdf: warp::cosine_hemisphere_pdf(wi),
        delta: false,
        eta: 1.0,
    })
}
