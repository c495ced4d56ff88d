//! Gather points — the rows of the many-light matrix: camera paths followed through perfect
//! mirrors and glass until they reach a surface that can be lit, collecting the emission they
//! see on the way. A surface with a delta coat over a non-delta base (smooth plastic) splits:
//! its base becomes a gather point and the path continues along the mirror direction.

use crate::geometry::{Ray, SurfaceInteraction};
use crate::material::TransportMode;
use crate::math::Rgb;
use crate::render::RayStats;
use crate::sampling::Sampler;
use crate::scene::Scene;
use crate::vpl::GatherPoint;

/// What one camera sample found.
pub struct Gathered<'a> {
    /// Emission seen directly or through delta bounces (weighted).
    pub emitted: Rgb,
    pub points: Vec<GatherPoint<'a>>,
    /// The surface interactions of the gather points (same order), for compensation.
    pub hits: Vec<SurfaceInteraction>,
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
        hits: Vec::new(),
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
                out.emitted += w * scene.lights.le_area(id, si.b, si.wo);
            }
        }
        let bsdf = scene.bsdf(&si);
        if !bsdf.bsdf.is_delta() {
            out.points.push(GatherPoint {
                p: si.p,
                ng: si.ng,
                offset: si.offset,
                wo: si.wo,
                bsdf,
                weight: w,
                known: Rgb::ZERO,
            });
            out.hits.push(si);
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
