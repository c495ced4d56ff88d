//! The gather stage of a many-light pass, per pixel: its camera samples traced to gather
//! points, what the camera sees emitted (anti-aliased over many more samples than are
//! shaded), and — when direct light comes from the emitters rather than virtual lights —
//! that direct light at each point.

use super::{trace, GatherPoint, GatherSet, MAX_SPECULAR};
use crate::camera::Camera;
use crate::geometry::Ray;
use crate::material::TransportMode;
use crate::math::{luminance, Rgb};
use crate::sampling::rng::hash3;
use crate::sampling::{Pcg32, Sampler};
use crate::scene::Scene;
use crate::stats::RayStats;
use glam::Vec2;

/// Camera samples for what a pixel sees emit directly where an emitter's edge crosses it
/// (its first [`Gatherer::emission_spp`] samples disagree). A bright light's edge pixel is
/// otherwise the image's worst: at 32 samples one sample of the cbox's light (13.5 in
/// luminance) is worth 0.4, on a pixel under 1. A power of two, where the Sobol points are
/// stratified.
pub const EDGE_EMISSION_SPP: u32 = 1024;
/// Samples past the shaded ones that always look for an edge (when `spp` ≥ `emission_spp`).
const EDGE_PROBES: u32 = 8;

/// First sampler dimension of the compensation bounce's random numbers
/// ([`GatherSet::comp_u`]): after the camera's four and the gather path's glass choices, at
/// the start of a group of four.
const COMPENSATION_DIM: u32 = (4 + MAX_SPECULAR).div_ceil(4) * 4;

/// How one pass gathers its pixels.
pub struct Gatherer<'a> {
    pub scene: &'a Scene,
    pub camera: &'a Camera,
    pub seed: u64,
    /// Gather points (camera samples) per pixel in this pass.
    pub spp: u32,
    /// Camera sample indices each pass owns: pass p uses p·stride … p·stride + spp − 1
    /// (≥ `spp`; the last pass of a time budget may take fewer samples than the others).
    pub stride: u32,
    pub pass: u32,
    pub passes: u32,
    /// Camera samples per pixel for what the camera sees emit directly (light sources,
    /// through mirrors): cheap, and small bright emitters need many to be anti-aliased.
    /// The shading uses `spp` of them; both averages are unbiased, so the sum is too. A
    /// pixel whose samples disagree (an emitter's edge crosses it) takes
    /// [`EDGE_EMISSION_SPP`].
    pub emission_spp: u32,
    /// Light samples per gather point for direct light from the emitters
    /// ([`GatherPoint::known`]); None: direct light comes from virtual lights.
    pub direct_samples: Option<u32>,
    /// Keep each point's compensation random numbers ([`GatherSet::comp_u`]).
    pub compensate: bool,
    pub hide_emitters: bool,
}

impl<'a> Gatherer<'a> {
    /// Pixel (x, y)'s gather points over its `spp` camera samples, appended to `set` (each
    /// weight divided by `spp`), with direct light from the emitters kept on them when asked.
    /// Returns what does not depend on the solver: the emission the camera sees and the
    /// direct light from the emitters (weighted, averaged over the samples).
    pub fn pixel(
        &self,
        (x, y): (usize, usize),
        set: &mut GatherSet<'a>,
        sampler: &mut Sampler,
        st: &mut RayStats,
    ) -> Rgb {
        let scene = self.scene;
        let px = y * self.camera.width + x;
        let spp = self.spp.max(1);
        // the direct light's random numbers, per pixel and pass
        let mut rng = Pcg32::new(hash3(self.seed, px as u64, self.pass as u64), 10);
        let mut emitted = Rgb::ZERO;
        let mut l = Rgb::ZERO;
        for k in 0..spp {
            let ray = self
                .camera
                .sample_ray(x, y, self.pass * self.stride + k, self.seed, sampler);
            st.camera_rays += 1;
            let g = trace(scene, &ray, sampler, st, self.hide_emitters);
            emitted += g.emitted;
            for mut gp in g.points {
                if let Some(n) = self.direct_samples {
                    gp.known = direct_light(scene, &gp, n, &mut rng, st);
                    l += gp.weight * gp.known;
                }
                if self.compensate {
                    let u2 = sampler.get_2d(COMPENSATION_DIM);
                    set.comp_u
                        .push([sampler.get_1d(COMPENSATION_DIM + 2), u2.x, u2.y]);
                }
                gp.weight /= spp as f32;
                set.push(px, k, gp);
            }
        }
        l / spp as f32 + self.emission(emitted, spp, (x, y), sampler, st)
    }

    /// The average of what pixel (x, y) sees emitted over [`Self::emission_spp`] camera
    /// samples, given the `sum` over the first `n` (the shaded ones); an emitter's edge
    /// gets [`EDGE_EMISSION_SPP`].
    fn emission(
        &self,
        sum: Rgb,
        n: u32,
        (x, y): (usize, usize),
        sampler: &mut Sampler,
        st: &mut RayStats,
    ) -> Rgb {
        // a few samples past the shaded ones always, to tell an edge pixel
        let first = self
            .emission_spp
            .max(n + EDGE_PROBES.min(self.emission_spp));
        // sample indices past the ones passes use for shading (a fixed stride per pass,
        // as the count varies between pixels)
        let base = self.passes * self.stride.max(1) + self.pass * EDGE_EMISSION_SPP.max(first);
        let mut emitted = |k: u32, st: &mut RayStats| {
            let ray = self.camera.sample_ray(x, y, base + k, self.seed, sampler);
            st.camera_rays += 1;
            trace(self.scene, &ray, sampler, st, self.hide_emitters).emitted
        };
        let mut acc = sum;
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for k in n..first {
            let e = emitted(k, st);
            acc += e;
            (lo, hi) = (lo.min(luminance(e)), hi.max(luminance(e)));
        }
        // the samples disagree among themselves or with the shaded ones' mean (by a
        // quarter of the brightest: a sky's gentle gradient is no edge): an emitter's
        // edge crosses the pixel, and its coverage times a bright emission needs many
        // more samples than the shading
        let mean = if n > 0 { luminance(sum) / n as f32 } else { lo };
        let (top, bottom) = (hi.max(mean), lo.min(mean));
        if first >= EDGE_EMISSION_SPP || top <= 0.0 || top - bottom <= 0.25 * top {
            return acc / first as f32;
        }
        for k in first..EDGE_EMISSION_SPP {
            acc += emitted(k, st);
        }
        acc / EDGE_EMISSION_SPP as f32
    }
}

/// Direct light at a gather point from the emitters themselves: `n` light samples, each with
/// a shadow ray.
pub fn direct_light(
    scene: &Scene,
    gp: &GatherPoint,
    n: u32,
    rng: &mut Pcg32,
    stats: &mut RayStats,
) -> Rgb {
    let lights = &scene.lights;
    let lc =
        crate::light::LightCtx::at_surface(gp.p, gp.shading_normal(), gp.bsdf.bsdf.transmits());
    // one light's sample and shadow ray, the light chosen with probability `pmf`
    let one = |id, pmf: f32, rng: &mut Pcg32, stats: &mut RayStats| -> Rgb {
        let Some(ls) = lights.sample_li(id, &lc, Vec2::new(rng.next_f32(), rng.next_f32())) else {
            return Rgb::ZERO;
        };
        let f = gp.bsdf.eval(gp.wo, ls.wi, TransportMode::Radiance);
        if f == Rgb::ZERO {
            return Rgb::ZERO;
        }
        let o = gp.spawn_origin(ls.wi);
        let v = ls.p - o;
        let d = v.length();
        stats.shadow_rays += 1;
        if scene.occluded(&Ray::new(o, v / d, d * (1.0 - 1e-4))) {
            Rgb::ZERO
        } else {
            f * ls.li / (pmf * ls.pdf)
        }
    };
    let mut acc = Rgb::ZERO;
    for _ in 0..n {
        let Some((id, pmf)) = lights.sampler.sample(&lc, rng.next_f32()) else {
            continue;
        };
        if lights.infinite.len() > 1 && lights.get(id).is_infinite() {
            // the lights at infinity together (see `Lights::next_event_pmf`)
            let pg = lights.next_event_pmf(&lc, id);
            for &l in &lights.infinite {
                acc += one(l, pg, rng, stats);
            }
        } else {
            acc += one(id, pmf, rng, stats);
        }
    }
    acc / n.max(1) as f32
}
