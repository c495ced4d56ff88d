//! The ground truth: a unidirectional path tracer with next-event estimation and multiple
//! importance sampling (power heuristic), Russian roulette and a maximum depth, matching
//! Mitsuba 3's `path` integrator in what it estimates (so its references are comparable).
//!
//! Parameters: `max_depth` — longest path in segments, as Mitsuba counts (1 = emitters
//! seen directly, 2 = direct lighting; -1 unlimited); `rr_depth` — depth from which
//! Russian roulette may end paths (survival probability min(max throughput · η², 0.95)).

use crate::geometry::Ray;
use crate::light::LightCtx;
use crate::material::TransportMode;
use crate::math::Rgb;
use crate::render::Integrator;
use crate::sampling::{warp::mis_power, Sampler};
use crate::scene::Scene;
use crate::stats::RayStats;
use glam::Vec2;

#[derive(Clone, Debug)]
pub struct PathTracer {
    pub max_depth: i32,
    pub rr_depth: i32,
    pub hide_emitters: bool,
}

impl PathTracer {
    pub fn from_scene(scene: &Scene) -> PathTracer {
        PathTracer {
            max_depth: scene.integrator.max_depth,
            rr_depth: scene.integrator.rr_depth,
            hide_emitters: scene.integrator.hide_emitters,
        }
    }
}

/// First sampler dimension used by bounce `depth` (8 per bounce after the camera's 4):
/// +0,+1 light position, +2 light choice, +3 BSDF lobe, +4,+5 BSDF direction, +6 roulette.
#[inline]
pub fn bounce_dim(depth: u32) -> u32 {
    4 + 8 * depth
}

/// `u` moved by `j` steps of the R2 sequence's offsets (modulo 1): the sample of the
/// `j`-th light at infinity, uniform as `u` is.
#[inline]
fn rotated(u: Vec2, j: usize) -> Vec2 {
    if j == 0 {
        return u;
    }
    let v = u + Vec2::new(0.754_877_7, 0.569_840_3) * j as f32;
    (v - v.floor()).min(Vec2::splat(1.0 - f32::EPSILON))
}

/// Next-event estimation from `si` towards light `id`, chosen with probability `pmf`: the
/// light's sample from `u`, its shadow ray, weighed against BSDF sampling (power
/// heuristic) unless the light is a delta.
#[inline]
#[allow(clippy::too_many_arguments)] // the shading state, each used
fn connect(
    scene: &Scene,
    si: &crate::geometry::SurfaceInteraction,
    bsdf: &crate::material::SurfaceBsdf,
    ctx: &LightCtx,
    id: crate::geometry::LightId,
    pmf: f32,
    u: Vec2,
    stats: &mut RayStats,
) -> Rgb {
    let Some(ls) = scene.lights.sample_li(id, ctx, u) else {
        return Rgb::ZERO;
    };
    let (f, bsdf_pdf) = bsdf.eval_pdf(si.wo, ls.wi, TransportMode::Radiance);
    if f == Rgb::ZERO || ls.li == Rgb::ZERO {
        return Rgb::ZERO;
    }
    stats.shadow_rays += 1;
    if scene.occluded(&si.spawn_ray_to(ls.p)) {
        return Rgb::ZERO;
    }
    let lp = pmf * ls.pdf;
    let w = if ls.delta {
        1.0
    } else {
        mis_power(lp, bsdf_pdf)
    };
    f * ls.li * (w / lp)
}

impl Integrator for PathTracer {
    fn name(&self) -> String {
        if self.max_depth == 2 {
            "direct".into()
        } else {
            "path".into()
        }
    }

    fn li(
        &self,
        scene: &Scene,
        camera_ray: &Ray,
        sampler: &mut Sampler,
        stats: &mut RayStats,
    ) -> Rgb {
        let lights = &scene.lights;
        let mut l = Rgb::ZERO;
        let mut beta = Rgb::ONE;
        let mut eta = 1.0f32;
        let mut ray = *camera_ray;
        // previous scattering vertex: light-sampling context, BSDF pdf, whether delta
        let mut prev: Option<(LightCtx, f32, bool)> = None;
        let mut depth: u32 = 0;
        loop {
            stats.closest_rays += 1;
            let Some(si) = scene.intersect(&ray) else {
                let hidden = depth == 0 && self.hide_emitters;
                if !lights.infinite.is_empty() && !hidden {
                    for &id in &lights.infinite {
                        let le = lights.le_infinite(id, ray.d);
                        if le == Rgb::ZERO {
                            continue;
                        }
                        let w = match prev {
                            Some((ctx, pdf, false)) => {
                                let lp = lights.next_event_pmf(&ctx, id)
                                    * lights.pdf_li(id, &ctx, ray.d, ray.o);
                                mis_power(pdf, lp)
                            }
                            _ => 1.0,
                        };
                        l += beta * le * w;
                    }
                }
                break;
            };
            if let Some(id) = si.light {
                if !(depth == 0 && self.hide_emitters) {
                    let le = lights.le_area(id, &si);
                    if le != Rgb::ZERO {
                        let w = match prev {
                            Some((ctx, pdf, false)) => {
                                let lp = lights.next_event_pmf(&ctx, id)
                                    * lights.pdf_li(id, &ctx, ray.d, si.p);
                                mis_power(pdf, lp)
                            }
                            _ => 1.0,
                        };
                        l += beta * le * w;
                    }
                }
            }
            if self.max_depth >= 0 && depth as i32 + 1 >= self.max_depth {
                break;
            }
            let bsdf = scene.bsdf(&si);
            // this bounce's eight sampler dimensions, fetched at once (see `bounce_dim`)
            let u = sampler.get_8(bounce_dim(depth));
            let ctx = LightCtx::at_surface(si.p, si.sh.n, bsdf.bsdf.transmits());
            // the continuation is sampled first, though used last: its chain of dependent
            // steps (a division, a series, a square root) then runs while the shadow ray is
            // traced, not after it
            let uc = u[3];
            let ub = Vec2::new(u[4], u[5]);
            let continued = bsdf.sample(si.wo, uc, ub, TransportMode::Radiance);

            // next-event estimation
            if !bsdf.bsdf.is_delta() {
                let ul = Vec2::new(u[0], u[1]);
                let usel = u[2];
                if let Some((id, pmf)) = lights.sampler.sample(&ctx, usel) {
                    if lights.infinite.len() > 1 && lights.get(id).is_infinite() {
                        // the lights at infinity together, each with its own shadow ray
                        // (see `Lights::next_event_pmf`), their samples rotations of one
                        let pg = lights.next_event_pmf(&ctx, id);
                        for (j, &li) in lights.infinite.iter().enumerate() {
                            let uj = rotated(ul, j);
                            l += beta * connect(scene, &si, &bsdf, &ctx, li, pg, uj, stats);
                        }
                    } else {
                        l += beta * connect(scene, &si, &bsdf, &ctx, id, pmf, ul, stats);
                    }
                }
            }

            // continue the path
            let Some(bs) = continued else {
                break;
            };
            beta *= bs.weight;
            eta *= bs.eta;
            prev = Some((ctx, bs.pdf, bs.delta));
            ray = si.spawn_ray(bs.wi);
            depth += 1;
            let bmax = beta.max_element();
            if !(bmax > 0.0) {
                break;
            }
            if depth as i32 >= self.rr_depth {
                let q = (bmax * eta * eta).min(0.95);
                if u[6] >= q {
                    break;
                }
                beta /= q;
            }
        }
        l
    }
}
