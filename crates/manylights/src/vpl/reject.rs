//! Virtual lights where the image needs them: rejection by image contribution (Georgiev &
//! Slusallek 2010, course chapter 3).
//!
//! Each candidate light a particle leaves is shaded at a few pilot gather points (camera
//! rays through random pixels, with shadow rays): Φ_i, its estimated image contribution. It
//! is kept with probability p_i = min(Φ_i / Φ_v + ε, 1), where Φ_v is the mean contribution
//! of a separate pilot set of candidates, and a kept light's flux is divided by p_i —
//! Russian roulette, so the image stays unbiased whatever the estimate's quality; ε keeps
//! every light possible, for the pixels the pilot points missed. Lights outside a room lit
//! through its window, or behind the camera, then rarely survive, and the budget goes to
//! the lights that are seen.

use super::{element, Columns, VirtualLight, VirtualLights};
use crate::camera::Camera;
use crate::gather::GatherPoint;
use crate::math::luminance;
use crate::sampling::rng::hash3;
use crate::sampling::{Pcg32, Sampler, SamplerKind};
use crate::scene::Scene;
use crate::stats::RayStats;
use rayon::prelude::*;

/// Settings of VPL rejection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rejection {
    /// Camera rays whose gather points estimate a candidate's contribution.
    pub pilot_rays: usize,
    /// Smallest acceptance probability (Georgiev & Slusallek's ε).
    pub epsilon: f32,
}

impl Default for Rejection {
    fn default() -> Self {
        Rejection {
            pilot_rays: 64,
            epsilon: 0.05,
        }
    }
}

/// The pilot gather points and the target contribution Φ_v.
pub(crate) struct Estimator<'a> {
    scene: &'a Scene,
    points: Vec<GatherPoint<'a>>,
    target: f32,
    epsilon: f32,
}

impl<'a> Estimator<'a> {
    /// Traces the pilot rays (through pixels of `camera` drawn at random from `seed`). None
    /// when none of them reaches a surface that can gather: then there is nothing to
    /// estimate with.
    pub(crate) fn new(
        scene: &'a Scene,
        camera: &Camera,
        r: &Rejection,
        seed: u64,
    ) -> Option<Estimator<'a>> {
        let (w, h) = (camera.width.max(1), camera.height.max(1));
        let mut rng = Pcg32::new(hash3(seed, 0x9e7, 1), 0x51);
        let mut sampler = Sampler::new(SamplerKind::Independent);
        let mut stats = RayStats::default();
        let mut points = Vec::new();
        for k in 0..r.pilot_rays.max(1) {
            let x = ((rng.next_f32() * w as f32) as usize).min(w - 1);
            let y = ((rng.next_f32() * h as f32) as usize).min(h - 1);
            let ray = camera.sample_ray(x, y, k as u32, seed, &mut sampler);
            points
                .extend(crate::gather::trace(scene, &ray, &mut sampler, &mut stats, false).points);
        }
        (!points.is_empty()).then_some(Estimator {
            scene,
            points,
            target: 0.0,
            epsilon: r.epsilon.clamp(1e-4, 1.0),
        })
    }

    /// Estimated image contribution (luminance summed over the pilot points) of each light.
    pub(crate) fn contributions(&self, lights: &[VirtualLight]) -> Vec<f32> {
        let vls = VirtualLights {
            lights: lights.to_vec(),
            stats: Default::default(),
        };
        let cols = Columns::new(self.scene, &vls);
        (0..lights.len())
            .into_par_iter()
            .map(|j| {
                let mut sum = 0.0f32;
                for gp in &self.points {
                    let Some(e) = element(&cols, gp, j) else {
                        continue;
                    };
                    let v = luminance(gp.weight * e.value);
                    if v > 0.0 && v.is_finite() && !self.scene.occluded(&e.shadow) {
                        sum += v;
                    } else if !v.is_finite() {
                        // a light on the pilot point itself: certainly wanted
                        sum = f32::INFINITY;
                    }
                }
                sum
            })
            .collect()
    }

    /// Sets Φ_v from the contributions of a pilot set of candidates (their mean).
    pub(crate) fn set_target(&mut self, pilot: &[f32]) {
        let finite: Vec<f32> = pilot.iter().copied().filter(|v| v.is_finite()).collect();
        let mean = finite.iter().sum::<f32>() / finite.len().max(1) as f32;
        self.target = mean;
    }

    /// Acceptance probability of a candidate with estimated contribution `phi`.
    pub(crate) fn probability(&self, phi: f32) -> f32 {
        if !(self.target > 0.0) {
            return 1.0; // no pilot light was seen: keep everything
        }
        (phi / self.target + self.epsilon).min(1.0)
    }
}
