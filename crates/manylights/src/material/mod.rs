//! Materials: scene-level descriptions with textures ([`Material`]) that resolve, at each
//! hit, into a [`Bsdf`] with concrete parameters, wrapped in the shading frame
//! ([`SurfaceBsdf`]) that converts world directions and handles two-sidedness.
//!
//! | material | Mitsuba plugin | parameters |
//! |---|---|---|
//! | `Diffuse` | `diffuse` | reflectance (texture) |
//! | `RoughDiffuse` | `roughdiffuse` (0.6) | reflectance, alpha (textures), useFastApprox |
//! | `Conductor` | `conductor` | eta, k (complex IOR per channel), specular_reflectance |
//! | `RoughConductor` | `roughconductor` | distribution, alpha_u/alpha_v (textures), eta, k |
//! | `Plastic` | `plastic` | int_ior/ext_ior, diffuse_reflectance, nonlinear |
//! | `RoughPlastic` | `roughplastic` | distribution, alpha, int_ior/ext_ior, diffuse_reflectance, nonlinear |
//! | `Dielectric` | `dielectric` | int_ior/ext_ior |
//! | `ThinDielectric` | `thindielectric` | int_ior/ext_ior |
//! | `RoughDielectric` | `roughdielectric` | distribution, alpha_u/alpha_v, int_ior/ext_ior |
//! | `MetallicRoughness` | — (glTF) | base colour, metallic weight (texture), metal α (texture), coat α, IOR 1.5 |
//! | `Blend` | `blendbsdf` | weight (texture), two nested bsdfs |

pub mod bound;
pub mod bsdf;
pub mod ior;
pub mod microfacet;
#[cfg(test)]
mod mitsuba_values;
pub mod texture;

pub use bsdf::{Bsdf, BsdfSample, RoughPlasticTables, TransportMode};
pub use microfacet::{Microfacet, MicrofacetType};
pub use texture::Texture;

use crate::math::{Frame, Rgb};
use glam::{Vec2, Vec3};
use std::sync::Arc;

#[derive(Clone, Debug)]
pub enum MaterialKind {
    Diffuse {
        reflectance: Texture,
    },
    /// Oren–Nayar ([`Bsdf::RoughDiffuse`]); `alpha` is Mitsuba's Beckmann-style RMS slope,
    /// the model's σ = α/√2 (Mitsuba 0.6's conversion).
    RoughDiffuse {
        reflectance: Texture,
        alpha: Texture,
        fast: bool,
    },
    Conductor {
        eta: Rgb,
        k: Rgb,
        specular: Texture,
    },
    RoughConductor {
        distribution: MicrofacetType,
        alpha_u: Texture,
        alpha_v: Texture,
        eta: Rgb,
        k: Rgb,
        specular: Texture,
    },
    Plastic {
        eta: f32,
        diffuse: Texture,
        specular: Texture,
        nonlinear: bool,
    },
    RoughPlastic {
        distribution: MicrofacetType,
        alpha: f32,
        eta: f32,
        diffuse: Texture,
        specular: Texture,
        nonlinear: bool,
        tables: Arc<RoughPlasticTables>,
    },
    Dielectric {
        eta: f32,
        reflect: Texture,
        transmit: Texture,
    },
    ThinDielectric {
        eta: f32,
        reflect: Texture,
        transmit: Texture,
    },
    RoughDielectric {
        distribution: MicrofacetType,
        alpha_u: Texture,
        alpha_v: Texture,
        eta: f32,
        reflect: Texture,
        transmit: Texture,
    },
    /// glTF metallic-roughness where metallic is neither 0 nor 1 (or varies over a
    /// texture): metallic × GGX conductor + (1 − metallic) × GGX rough plastic, both over
    /// `base` ([`Bsdf::MetallicRoughness`]). The metal's α may vary per texel; the plastic
    /// takes one α (`plastic_alpha`, for Mitsuba's precomputed tables).
    MetallicRoughness {
        base: Texture,
        metallic: Texture,
        alpha: Texture,
        plastic_alpha: f32,
        eta: f32,
        tables: Arc<RoughPlasticTables>,
    },
    /// Mitsuba's `blendbsdf`: (1 − weight) × `first` + weight × `second` ([`Bsdf::Blend`]);
    /// the weight's luminance, clamped to [0, 1]. The parts' own normal maps and cut-outs
    /// are not applied (the blend's are).
    Blend {
        first: Box<Material>,
        second: Box<Material>,
        weight: Texture,
    },
    Null,
}

#[derive(Clone, Debug)]
pub struct Material {
    pub name: String,
    pub kind: MaterialKind,
    /// Mirror back-side hits to the front (Mitsuba's `twosided`; glTF/OBJ materials).
    pub two_sided: bool,
    /// Tangent-space normal map, applied to the shading frame of every hit
    /// ([`crate::scene::Scene::intersect`]); meshes with it carry tangents.
    pub normal_map: Option<NormalMap>,
    /// Cut-out: where the surface is absent, rays pass through it (tested during
    /// traversal, for meshes with such a material only).
    pub alpha: Option<AlphaCutout>,
}

/// A tangent-space normal map (glTF `normalTexture`): a linear (not sRGB) RGB texture whose
/// value c gives the normal 2c − 1 in the frame (tangent, bitangent, normal), its x and y
/// multiplied by `scale` — glTF's `normalize((2c − 1) · (scale, scale, 1))`.
#[derive(Clone, Debug)]
pub struct NormalMap {
    pub texture: Texture,
    pub scale: f32,
    pub kind: NormalMapKind,
}

/// Which frame a [`NormalMap`] is read in, or whether it is a height field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NormalMapKind {
    /// The mesh's tangents (from the file, else generated from the uvs) and their
    /// handedness (glTF `normalTexture`).
    Tangent,
    /// Mitsuba's `normalmap`: the shading frame's ∂p/∂u as x and n × x as y, no scale.
    DpDu,
    /// Mitsuba's `bumpmap`: the texture is a height field (its luminance times `scale`),
    /// displacing ∂p/∂u and ∂p/∂v along the shading normal ([`bump_normal`]).
    Bump,
}

/// The shading normal of a bump map: the surface's ∂p/∂u and ∂p/∂v made tangent to the
/// shading normal `n` and displaced along it by the height's gradient `grad` (in uv),
/// their cross product turned to the side of the geometric normal `ng` — Mitsuba 3's
/// `bumpmap`. Returns `n` where the result is degenerate.
pub fn bump_normal(n: Vec3, ng: Vec3, dpdu: Vec3, dpdv: Vec3, grad: Vec2) -> Vec3 {
    let du = dpdu - n * n.dot(dpdu) + n * grad.x;
    let dv = dpdv - n * n.dot(dpdv) + n * grad.y;
    let b = du.cross(dv).normalize_or_zero();
    if b == Vec3::ZERO || !b.is_finite() {
        return n;
    }
    if b.dot(ng) < 0.0 {
        -b
    } else {
        b
    }
}

impl NormalMap {
    /// The perturbed unit shading normal at `uv` for the unit normal `n`, a tangent `t`
    /// (made orthogonal to `n` here) and the handedness `w` (bitangent = w · n × t).
    /// Returns `n` where the map or the tangent is unusable.
    #[inline]
    pub fn perturb(&self, uv: Vec2, n: Vec3, t: Vec3, w: f32) -> Vec3 {
        let c = self.texture.eval(uv) * 2.0 - Vec3::ONE;
        let local = Vec3::new(c.x * self.scale, c.y * self.scale, c.z);
        let t = (t - n * n.dot(t)).normalize_or_zero();
        if t == Vec3::ZERO {
            return n;
        }
        let b = n.cross(t) * w.signum();
        let p = (t * local.x + b * local.y + n * local.z).normalize_or_zero();
        if p == Vec3::ZERO || !p.is_finite() {
            n
        } else {
            p
        }
    }
}

/// How a cut-out decides where its surface is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AlphaMode {
    /// Present where alpha ≥ `cutoff` (glTF `MASK`, default cutoff ½).
    Mask { cutoff: f32 },
    /// Present with probability alpha, decided per ray and triangle by a hash of the ray
    /// (glTF `BLEND` read as stochastic transparency, pbrt-v4's treatment of `alpha`):
    /// deterministic for a given ray, and in expectation the blend's transmittance.
    Stochastic,
}

/// A cut-out: alpha (first channel of `alpha`) tested against [`AlphaMode`].
#[derive(Clone, Debug)]
pub struct AlphaCutout {
    pub alpha: Texture,
    pub mode: AlphaMode,
}

impl AlphaCutout {
    /// Whether the surface is there at `uv`; `u` in [0, 1) is the ray's hash (only
    /// [`AlphaMode::Stochastic`] reads it).
    #[inline]
    pub fn present(&self, uv: Vec2, u: f32) -> bool {
        let a = self.alpha.eval_f(uv);
        match self.mode {
            AlphaMode::Mask { cutoff } => a >= cutoff,
            AlphaMode::Stochastic => u < a,
        }
    }
}

impl Default for Material {
    fn default() -> Self {
        Material::diffuse(Vec3::splat(0.5))
    }
}

impl Material {
    pub fn diffuse(c: Rgb) -> Material {
        Material {
            name: "diffuse".into(),
            kind: MaterialKind::Diffuse {
                reflectance: Texture::Constant(c),
            },
            two_sided: false,
            normal_map: None,
            alpha: None,
        }
    }

    /// Builds a rough plastic, precomputing Mitsuba's transmittance tables.
    pub fn rough_plastic(
        distribution: MicrofacetType,
        alpha: f32,
        eta: f32,
        diffuse: Texture,
        specular: Texture,
        nonlinear: bool,
    ) -> MaterialKind {
        let mf = Microfacet::new(distribution, alpha, alpha);
        MaterialKind::RoughPlastic {
            distribution,
            alpha,
            eta,
            diffuse,
            specular,
            nonlinear,
            tables: Arc::new(RoughPlasticTables::compute(&mf, eta)),
        }
    }

    /// A white dielectric coat over `diffuse`: smooth [`MaterialKind::Plastic`] below
    /// α = 10⁻⁴, else GGX [`MaterialKind::RoughPlastic`] (α clamped to 1) — what glTF's
    /// dielectric metallic-roughness and pbrt's `coateddiffuse` map onto.
    pub fn coated_diffuse(alpha: f32, eta: f32, diffuse: Texture) -> MaterialKind {
        if alpha < 1e-4 {
            MaterialKind::Plastic {
                eta,
                diffuse,
                specular: Texture::constant(1.0),
                nonlinear: false,
            }
        } else {
            Material::rough_plastic(
                MicrofacetType::Ggx,
                alpha.min(1.0),
                eta,
                diffuse,
                Texture::constant(1.0),
                false,
            )
        }
    }

    /// A metal: smooth [`MaterialKind::Conductor`] when both roughnesses are constants
    /// below α = 10⁻⁴, else GGX [`MaterialKind::RoughConductor`].
    pub fn metal(
        alpha_u: Texture,
        alpha_v: Texture,
        eta: Rgb,
        k: Rgb,
        specular: Texture,
    ) -> MaterialKind {
        let smooth = |t: &Texture| t.is_constant() && t.mean().x < 1e-4;
        if smooth(&alpha_u) && smooth(&alpha_v) {
            MaterialKind::Conductor { eta, k, specular }
        } else {
            MaterialKind::RoughConductor {
                distribution: MicrofacetType::Ggx,
                alpha_u,
                alpha_v,
                eta,
                k,
                specular,
            }
        }
    }

    /// The glTF blend of metal and plastic with weight `metallic` (see
    /// [`MaterialKind::MetallicRoughness`]); α below 10⁻³ is raised to it, since the
    /// blend has no smooth (delta) lobes.
    pub fn metallic_roughness(
        base: Texture,
        metallic: Texture,
        alpha: Texture,
        plastic_alpha: f32,
    ) -> MaterialKind {
        let plastic_alpha = plastic_alpha.clamp(1e-3, 1.0);
        let eta = 1.5;
        let mf = Microfacet::new(MicrofacetType::Ggx, plastic_alpha, plastic_alpha);
        MaterialKind::MetallicRoughness {
            base,
            metallic,
            alpha,
            plastic_alpha,
            eta,
            tables: Arc::new(RoughPlasticTables::compute(&mf, eta)),
        }
    }

    /// Short type name, for `info` and warnings.
    pub fn type_name(&self) -> &'static str {
        match self.kind {
            MaterialKind::Diffuse { .. } => "diffuse",
            MaterialKind::RoughDiffuse { .. } => "roughdiffuse",
            MaterialKind::Conductor { .. } => "conductor",
            MaterialKind::RoughConductor { .. } => "roughconductor",
            MaterialKind::Plastic { .. } => "plastic",
            MaterialKind::RoughPlastic { .. } => "roughplastic",
            MaterialKind::Dielectric { .. } => "dielectric",
            MaterialKind::ThinDielectric { .. } => "thindielectric",
            MaterialKind::RoughDielectric { .. } => "roughdielectric",
            MaterialKind::MetallicRoughness { .. } => "metallicroughness",
            MaterialKind::Blend { .. } => "blendbsdf",
            MaterialKind::Null => "null",
        }
    }

    /// Resolves textures at `uv` into a concrete BSDF. Inlined: returned through memory, the
    /// BSDF was copied on with wide loads that waited on this function's narrow stores.
    #[inline(always)]
    pub fn bsdf_at(&self, uv: Vec2) -> Bsdf<'_> {
        match &self.kind {
            MaterialKind::Diffuse { reflectance } => Bsdf::Diffuse {
                reflectance: reflectance.eval_unit(uv),
            },
            MaterialKind::RoughDiffuse {
                reflectance,
                alpha,
                fast,
            } => {
                let sigma =
                    crate::math::mean(alpha.eval(uv)).max(0.0) * std::f32::consts::FRAC_1_SQRT_2;
                Bsdf::RoughDiffuse {
                    reflectance: reflectance.eval_unit(uv),
                    sigma2: sigma * sigma,
                    fast: *fast,
                }
            }
            MaterialKind::Conductor { eta, k, specular } => Bsdf::Conductor {
                eta: *eta,
                k: *k,
                specular: specular.eval(uv),
            },
            MaterialKind::RoughConductor {
                distribution,
                alpha_u,
                alpha_v,
                eta,
                k,
                specular,
            } => Bsdf::RoughConductor {
                mf: Microfacet::new(*distribution, alpha_u.eval_f(uv), alpha_v.eval_f(uv)),
                eta: *eta,
                k: *k,
                specular: specular.eval(uv),
            },
            MaterialKind::Plastic {
                eta,
                diffuse,
                specular,
                nonlinear,
            } => {
                let (d, s) = (diffuse.eval_unit(uv), specular.eval(uv));
                Bsdf::Plastic {
                    eta: *eta,
                    diffuse: d,
                    specular: s,
                    fdr_int: microfacet::fresnel_diffuse_reflectance(1.0 / *eta),
                    nonlinear: *nonlinear,
                    specular_weight: specular_weight(diffuse, specular),
                }
            }
            MaterialKind::RoughPlastic {
                distribution,
                alpha,
                eta,
                diffuse,
                specular,
                nonlinear,
                tables,
            } => Bsdf::RoughPlastic {
                mf: Microfacet::new(*distribution, *alpha, *alpha),
                eta: *eta,
                diffuse: diffuse.eval_unit(uv),
                specular: specular.eval(uv),
                tables,
                nonlinear: *nonlinear,
                specular_weight: specular_weight(diffuse, specular),
            },
            MaterialKind::Dielectric {
                eta,
                reflect,
                transmit,
            } => Bsdf::Dielectric {
                eta: *eta,
                reflect: reflect.eval(uv),
                transmit: transmit.eval(uv),
            },
            MaterialKind::ThinDielectric {
                eta,
                reflect,
                transmit,
            } => Bsdf::ThinDielectric {
                eta: *eta,
                reflect: reflect.eval(uv),
                transmit: transmit.eval(uv),
            },
            MaterialKind::RoughDielectric {
                distribution,
                alpha_u,
                alpha_v,
                eta,
                reflect,
                transmit,
            } => Bsdf::RoughDielectric {
                mf: Microfacet::new(*distribution, alpha_u.eval_f(uv), alpha_v.eval_f(uv)),
                eta: *eta,
                reflect: reflect.eval(uv),
                transmit: transmit.eval(uv),
            },
            MaterialKind::MetallicRoughness {
                base,
                metallic,
                alpha,
                plastic_alpha,
                eta,
                tables,
            } => {
                let a = alpha.eval_f(uv).clamp(1e-3, 1.0);
                let b = base.eval_unit(uv);
                Bsdf::MetallicRoughness {
                    metal_mf: Microfacet::new(MicrofacetType::Ggx, a, a),
                    plastic_mf: Microfacet::new(
                        MicrofacetType::Ggx,
                        *plastic_alpha,
                        *plastic_alpha,
                    ),
                    base: b,
                    metallic: metallic.eval_f(uv).clamp(0.0, 1.0),
                    eta: *eta,
                    tables,
                    specular_weight: specular_weight(base, &Texture::constant(1.0)),
                }
            }
            MaterialKind::Blend {
                first,
                second,
                weight,
            } => Bsdf::Blend {
                first,
                second,
                uv,
                weight: crate::math::luminance(weight.eval(uv)).clamp(0.0, 1.0),
            },
            MaterialKind::Null => Bsdf::Null,
        }
    }

    pub fn texture_memory(&self) -> usize {
        let ts: Vec<&Texture> = match &self.kind {
            MaterialKind::Diffuse { reflectance } => vec![reflectance],
            MaterialKind::RoughDiffuse {
                reflectance, alpha, ..
            } => vec![reflectance, alpha],
            MaterialKind::Conductor { specular, .. } => vec![specular],
            MaterialKind::RoughConductor {
                alpha_u,
                alpha_v,
                specular,
                ..
            } => vec![alpha_u, alpha_v, specular],
            MaterialKind::Plastic {
                diffuse, specular, ..
            }
            | MaterialKind::RoughPlastic {
                diffuse, specular, ..
            } => vec![diffuse, specular],
            MaterialKind::Dielectric {
                reflect, transmit, ..
            }
            | MaterialKind::ThinDielectric {
                reflect, transmit, ..
            } => vec![reflect, transmit],
            MaterialKind::RoughDielectric {
                alpha_u,
                alpha_v,
                reflect,
                transmit,
                ..
            } => vec![alpha_u, alpha_v, reflect, transmit],
            MaterialKind::MetallicRoughness {
                base,
                metallic,
                alpha,
                ..
            } => vec![base, metallic, alpha],
            MaterialKind::Blend { weight, .. } => vec![weight],
            MaterialKind::Null => vec![],
        };
        let nested = match &self.kind {
            MaterialKind::Blend { first, second, .. } => {
                first.texture_memory() + second.texture_memory()
            }
            _ => 0,
        };
        let ts: Vec<&Texture> = ts
            .into_iter()
            .chain(self.normal_map.as_ref().map(|n| &n.texture))
            .chain(self.alpha.as_ref().map(|a| &a.alpha))
            .collect();
        ts.iter().map(|t| t.memory_bytes()).sum::<usize>() + nested
    }
}

/// Mitsuba's lobe-selection weight: mean specular over mean diffuse plus specular.
fn specular_weight(diffuse: &Texture, specular: &Texture) -> f32 {
    let d = crate::math::mean(diffuse.mean());
    let s = crate::math::mean(specular.mean());
    if d + s > 0.0 {
        s / (d + s)
    } else {
        0.5
    }
}

/// A resolved BSDF in its shading frame, taking world-space directions.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceBsdf<'a> {
    pub frame: Frame,
    pub bsdf: Bsdf<'a>,
    pub two_sided: bool,
}

impl<'a> SurfaceBsdf<'a> {
    pub fn new(frame: Frame, bsdf: Bsdf<'a>, two_sided: bool) -> SurfaceBsdf<'a> {
        SurfaceBsdf {
            frame,
            bsdf,
            two_sided: two_sided && !bsdf.transmits(),
        }
    }

    /// Local directions, mirrored to the front when two-sided and seen from behind.
    #[inline]
    fn local(&self, wo: Vec3, wi: Vec3) -> (Vec3, Vec3) {
        let (mut lo, mut li) = (self.frame.to_local(wo), self.frame.to_local(wi));
        if self.two_sided && lo.z < 0.0 {
            lo.z = -lo.z;
            li.z = -li.z;
        }
        (lo, li)
    }

    #[inline]
    pub fn eval(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> Rgb {
        let (lo, li) = self.local(wo, wi);
        self.bsdf.eval(lo, li, mode)
    }

    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        let (lo, li) = self.local(wo, wi);
        self.bsdf.pdf(lo, li)
    }

    /// [`Self::eval`] and [`Self::pdf`] at once, the directions made local once.
    #[inline]
    pub fn eval_pdf(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> (Rgb, f32) {
        let (lo, li) = self.local(wo, wi);
        self.bsdf.eval_pdf(lo, li, mode)
    }

    /// Inlined into its callers, which then read the sample's fields where [`Bsdf::sample`]
    /// left them: copied on to a returned value, they were reloaded with wide loads that
    /// straddled the narrow stores just made, and waited for them.
    #[inline(always)]
    pub fn sample(&self, wo: Vec3, uc: f32, u: Vec2, mode: TransportMode) -> Option<BsdfSample> {
        let mut lo = self.frame.to_local(wo);
        let flip = self.two_sided && lo.z < 0.0;
        if flip {
            lo.z = -lo.z;
        }
        let mut s = match self.bsdf {
            // the common case inline: no call, and the sample stays in registers
            Bsdf::Diffuse { reflectance } => bsdf::sample_diffuse(reflectance, lo.z, u)?,
            _ => self.bsdf.sample(lo, uc, u, mode)?,
        };
        if flip {
            s.wi.z = -s.wi.z;
        }
        s.wi = self.frame.to_world(s.wi);
        if !s.weight.is_finite() || !s.wi.is_finite() {
            return None;
        }
        Some(s)
    }
}

#[cfg(test)]
mod tests;
