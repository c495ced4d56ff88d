//! Materials: scene-level descriptions with textures ([`Material`]) that resolve, at each
//! hit, into a [`Bsdf`] with concrete parameters, wrapped in the shading frame
//! ([`SurfaceBsdf`]) that converts world directions and handles two-sidedness.
//!
//! | material | Mitsuba plugin | parameters |
//! |---|---|---|
//! | `Diffuse` | `diffuse` | reflectance (texture) |
//! | `Conductor` | `conductor` | eta, k (complex IOR per channel), specular_reflectance |
//! | `RoughConductor` | `roughconductor` | distribution, alpha_u/alpha_v (textures), eta, k |
//! | `Plastic` | `plastic` | int_ior/ext_ior, diffuse_reflectance, nonlinear |
//! | `RoughPlastic` | `roughplastic` | distribution, alpha, int_ior/ext_ior, diffuse_reflectance, nonlinear |
//! | `Dielectric` | `dielectric` | int_ior/ext_ior |
//! | `ThinDielectric` | `thindielectric` | int_ior/ext_ior |
//! | `RoughDielectric` | `roughdielectric` | distribution, alpha_u/alpha_v, int_ior/ext_ior |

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
    Null,
}

#[derive(Clone, Debug)]
pub struct Material {
    pub name: String,
    pub kind: MaterialKind,
    /// Mirror back-side hits to the front (Mitsuba's `twosided`; glTF/OBJ materials).
    pub two_sided: bool,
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

    /// Short type name, for `info` and warnings.
    pub fn type_name(&self) -> &'static str {
        match self.kind {
            MaterialKind::Diffuse { .. } => "diffuse",
            MaterialKind::Conductor { .. } => "conductor",
            MaterialKind::RoughConductor { .. } => "roughconductor",
            MaterialKind::Plastic { .. } => "plastic",
            MaterialKind::RoughPlastic { .. } => "roughplastic",
            MaterialKind::Dielectric { .. } => "dielectric",
            MaterialKind::ThinDielectric { .. } => "thindielectric",
            MaterialKind::RoughDielectric { .. } => "roughdielectric",
            MaterialKind::Null => "null",
        }
    }

    /// Resolves textures at `uv` into a concrete BSDF.
    pub fn bsdf_at(&self, uv: Vec2) -> Bsdf<'_> {
        match &self.kind {
            MaterialKind::Diffuse { reflectance } => Bsdf::Diffuse {
                reflectance: reflectance.eval(uv).clamp(Vec3::ZERO, Vec3::ONE),
            },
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
                let (d, s) = (
                    diffuse.eval(uv).clamp(Vec3::ZERO, Vec3::ONE),
                    specular.eval(uv),
                );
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
                diffuse: diffuse.eval(uv).clamp(Vec3::ZERO, Vec3::ONE),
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
            MaterialKind::Null => Bsdf::Null,
        }
    }

    pub fn texture_memory(&self) -> usize {
        let ts: Vec<&Texture> = match &self.kind {
            MaterialKind::Diffuse { reflectance } => vec![reflectance],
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
            MaterialKind::Null => vec![],
        };
        ts.iter().map(|t| t.memory_bytes()).sum()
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

    #[inline]
    pub fn sample(&self, wo: Vec3, uc: f32, u: Vec2, mode: TransportMode) -> Option<BsdfSample> {
        let mut lo = self.frame.to_local(wo);
        let flip = self.two_sided && lo.z < 0.0;
        if flip {
            lo.z = -lo.z;
        }
        let mut s = self.bsdf.sample(lo, uc, u, mode)?;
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
