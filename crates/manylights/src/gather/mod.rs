//! Gather points — the rows of the many-light matrix: camera paths followed through perfect
//! mirrors and glass until they reach a surface that can be lit, collecting the emission they
//! see on the way. A surface with a delta coat over a non-delta base (smooth plastic) splits:
//! its base becomes a gather point and the path continues along the mirror direction.
//!
//! [`GatherPoint`] is one row; [`GatherSet`] the rows of a tile or of the whole image, which
//! the solvers sum (`crate::solve`).

mod pixel;
mod set;

pub use pixel::{direct_light, Gatherer, EDGE_EMISSION_SPP};
pub use set::GatherSet;

use crate::geometry::{Ray, SurfaceInteraction};
use crate::material::{SurfaceBsdf, TransportMode};
use crate::math::Rgb;
use crate::sampling::Sampler;
use crate::scene::Scene;
use crate::stats::RayStats;
use glam::Vec3;

/// A shading point of the image (a row of the matrix): where a camera path stopped on a
/// surface that is not a perfect mirror or glass.
#[derive(Clone, Copy, Debug)]
pub struct GatherPoint<'a> {
    pub p: Vec3,
    /// Geometric normal and ray offset, for spawning shadow rays.
    pub ng: Vec3,
    pub offset: f32,
    /// Direction to the camera (or the previous vertex).
    pub wo: Vec3,
    pub bsdf: SurfaceBsdf<'a>,
    /// Throughput from the camera to here (delta bounces, filter weights).
    pub weight: Rgb,
    /// Radiance towards `wo` estimated apart from the virtual lights (direct light sampled
    /// from the emitters), zero when there is none. Cut solvers refine to a share of the
    /// total this and their own estimate make: Weber's law is about all that the eye sees.
    pub known: Rgb,
}

impl<'a> GatherPoint<'a> {
    /// The gather point at a surface hit, with its BSDF there and throughput `weight`.
    #[inline]
    pub fn at(si: &SurfaceInteraction, bsdf: SurfaceBsdf<'a>, weight: Rgb) -> GatherPoint<'a> {
        GatherPoint {
            p: si.p,
            ng: si.ng,
            offset: si.offset,
            wo: si.wo,
            bsdf,
            weight,
            known: Rgb::ZERO,
        }
    }

    #[inline]
    pub fn shading_normal(&self) -> Vec3 {
        self.bsdf.frame.n
    }

    #[inline]
    pub fn spawn_origin(&self, d: Vec3) -> Vec3 {
        if d.dot(self.ng) >= 0.0 {
            self.p + self.ng * self.offset
        } else {
            self.p - self.ng * self.offset
        }
    }
}

/// What one camera sample found.
pub struct Gathered<'a> {
    /// Emission seen directly or through delta bounces (weighted).
    pub emitted: Rgb,
    pub points: Vec<GatherPoint<'a>>,
}

/// Longest chain of delta bounces followed from the camera.
pub const MAX_SPECULAR: u32 = 8;

/// Follows `ray` from the camera. Sampler dimensions from 4 on are used for the choice of
/// glass lobes (one per delta bounce).
pub fn trace<'a>(
    scene: &'a Scene,
    ray: &Ray,
    sampler: &mut Sampler,
    stats: &mut RayStats,
    hide_emitters: bool,
) -> Gathered<'a> {
    let mut out = Gathered {
        emitted: Rgb::ZERO,
        points: Vec::new(),
    };
    // (ray, weight, depth)
    let mut stack: Vec<(Ray, Rgb, u32)> = vec![(*ray, Rgb::ONE, 0)];
    while let Some((r, w, depth)) = stack.pop() {
        stats.closest_rays += 1;
        let Some(si) = scene.intersect(&r) else {
            if !(depth == 0 && hide_emitters) {
                out.emitted += w * scene.lights.le_escaped(r.d);
            }
            continue;
        };
        if let Some(id) = si.light {
            if !(depth == 0 && hide_emitters) {
                out.emitted += w * scene.lights.le_area(id, &si);
            }
        }
        let bsdf = scene.bsdf(&si);
        if !bsdf.bsdf.is_delta() {
            out.points.push(GatherPoint::at(&si, bsdf, w));
            if !bsdf.bsdf.has_delta() {
                continue;
            }
        }
        if depth >= MAX_SPECULAR {
            continue;
        }
        if bsdf.bsdf.is_delta() {
            // mirrors continue; glass picks reflection or refraction (weight includes 1/p)
            let uc = sampler.get_1d(4 + depth);
            if let Some(bs) =
                bsdf.sample(si.wo, uc, glam::Vec2::splat(0.5), TransportMode::Radiance)
            {
                let next = w * bs.weight;
                if next.max_element() > 0.0 {
                    stack.push((si.spawn_ray(bs.wi), next, depth + 1));
                }
            }
        } else {
            // a delta coat over a lit base (smooth plastic): split off the mirror path
            // deterministically; uc = 0 selects the coat, weight × pdf undoes the choice
            if let Some(bs) =
                bsdf.sample(si.wo, 0.0, glam::Vec2::splat(0.5), TransportMode::Radiance)
            {
                if bs.delta {
                    let next = w * bs.weight * bs.pdf;
                    if next.max_element() > 0.0 {
                        stack.push((si.spawn_ray(bs.wi), next, depth + 1));
                    }
                }
            }
        }
    }
    out
}
