//! Virtual lights — the columns of the many-light matrix — and their contribution to a
//! gather point (the matrix element, shared by every solver).
//!
//! | kind | made from | `power` holds | emission towards ω |
//! |---|---|---|---|
//! | `Surface` | a light particle landing on a surface (Keller 1997) | flux Φ (W) | Φ · f*(ωin, ω)·\|cos θ\| — the cosine-weighted BSDF lobe, diffuse *and* glossy |
//! | `Emitter` | a point sampled on an area light | intensity along the normal I₀ = Φ/π (W/sr) | I₀ · max(cos θ, 0) (both faces if two-sided) |
//! | `Omni` | a point light | intensity I (W/sr) | I |
//! | `Spot` | a spot light | intensity I (W/sr) | I · falloff(θ) |
//! | `Directional` | a sun, a sky or environment direction | irradiance E (W/m²) | E along one direction |
//! | `Profiled` | a goniometric or projection light ([`VirtualLight::profiled_light`]) | its peak intensity I_max per channel | the light's own profile, ≤ I_max |
//!
//! A `Surface` light with a radius ([`VirtualLight::vsl_radius`]) is a virtual *spherical* light (Hašan et al. 2009): its
//! flux spread over a sphere, its contribution an integral over the cone the sphere subtends.
//! Storage is 48 bytes per light ([`VirtualLight`]).
//!
//! [`Columns`] holds a pass's lights with what every solver needs to evaluate them;
//! [`element`] is one matrix element (a light at a [`crate::gather::GatherPoint`]).

mod columns;
mod element;
pub mod generate;
pub mod knn;
mod light;
pub mod reject;

pub use columns::{
    auto_clamp, compensated_clamp_divisor, make_clamp, relative_clamp, scene_area, Clamp,
    ClampSetting, Columns, RelativeClamp, VslSamples,
};
pub use element::{
    diffuse_point, diffuse_point_response, diffuse_point_value, element, element_response,
    is_diffuse, visibility_ray, vsl_geometry_bound, Element, VSL_MIN_COS,
};
pub use generate::{generate, DirectMode, GenerateSettings, GenerateStats};
pub use light::{VirtualLight, VlKind};

use crate::material::SurfaceBsdf;
use crate::math::Frame;
use crate::scene::Scene;

/// A set of virtual lights with how it was made.
#[derive(Clone, Debug, Default)]
pub struct VirtualLights {
    pub lights: Vec<VirtualLight>,
    pub stats: GenerateStats,
}

impl VirtualLights {
    pub fn len(&self) -> usize {
        self.lights.len()
    }
    pub fn is_empty(&self) -> bool {
        self.lights.is_empty()
    }
    pub fn bytes(&self) -> usize {
        self.lights.len() * std::mem::size_of::<VirtualLight>()
    }
}

/// Per-light data resolved once per solve: the BSDF and frame of surface lights.
pub struct LightCache<'a> {
    pub bsdfs: Vec<Option<SurfaceBsdf<'a>>>,
}

impl<'a> LightCache<'a> {
    pub fn new(scene: &'a Scene, vls: &VirtualLights) -> LightCache<'a> {
        let bsdfs = vls
            .lights
            .iter()
            .map(|l| {
                if l.kind != VlKind::Surface {
                    return None;
                }
                let m = &scene.materials[l.material().0 as usize];
                Some(SurfaceBsdf::new(
                    Frame::from_normal(l.normal()),
                    m.bsdf_at(l.uv()),
                    m.two_sided,
                ))
            })
            .collect();
        LightCache { bsdfs }
    }
}
