//! Openings found from the camera: the points the sky guides learn from
//! ([`crate::light::guide`]).
//!
//! Paths from the scene's own camera — a fixed 64 × 48 grid of pixels, a fixed seed, up to
//! [`BOUNCES`] bounces by BSDF sampling — give the surface points whose light the image
//! needs; a guide learns at them which directions reach the sky, with the same shadow rays
//! next-event estimation traces. Built once per scene and kept in its lights, so that it
//! does not depend on the render's resolution, seed or threads.

use super::Scene;
use crate::geometry::SurfaceInteraction;
use crate::light::guide::{GuidePoint, SkyGuides};
use crate::material::TransportMode;
use crate::sampling::Pcg32;
use glam::Vec2;
use rayon::prelude::*;
use std::sync::Arc;

/// Camera paths along each side of the film.
pub const PATHS: (usize, usize) = (64, 48);
/// Surface points kept per path: the first hit and the bounces after it.
pub const BOUNCES: usize = 3;

/// The scene's sky guides, built on first use; None where the scene has no environment
/// or constant sky, or its points see the sky nowhere through an opening.
pub fn sky_guides(scene: &Scene) -> Option<&SkyGuides> {
    scene
        .lights
        .guide
        .get_or_init(|| build(scene).map(Arc::new))
        .as_deref()
}

fn build(scene: &Scene) -> Option<SkyGuides> {
    let lights = &scene.lights;
    let sky = lights.infinite.iter().any(|&id| {
        matches!(
            lights.get(id),
            crate::light::Light::Envmap(_) | crate::light::Light::Constant { .. }
        )
    });
    if !sky || scene.geometry.triangle_count() == 0 {
        return None;
    }
    let cam = &scene.camera;
    let (w, h) = PATHS;
    let hits: Vec<SurfaceInteraction> = (0..w * h)
        .into_par_iter()
        .flat_map_iter(|i| {
            let mut rng = Pcg32::new(0x09e4, i as u64);
            let film = Vec2::new(
                ((i % w) as f32 + rng.next_f32()) / w as f32 * cam.width as f32,
                ((i / w) as f32 + rng.next_f32()) / h as f32 * cam.height as f32,
            );
            let mut ray = cam.generate_ray(film, Vec2::new(rng.next_f32(), rng.next_f32()));
            let mut out = Vec::with_capacity(BOUNCES);
            for _ in 0..BOUNCES {
                let Some(si) = scene.intersect(&ray) else {
                    break;
                };
                let bsdf = scene.bsdf(&si);
                let u = Vec2::new(rng.next_f32(), rng.next_f32());
                let next = bsdf.sample(si.wo, rng.next_f32(), u, TransportMode::Radiance);
                if !bsdf.bsdf.is_delta() {
                    out.push(si);
                }
                let Some(bs) = next else {
                    break;
                };
                ray = si.spawn_ray(bs.wi);
            }
            out
        })
        .collect();
    let points: Vec<GuidePoint> = hits
        .iter()
        .map(|si| {
            let n = if scene.bsdf(si).bsdf.transmits() {
                glam::Vec3::ZERO
            } else {
                si.sh.n
            };
            GuidePoint { p: si.p, n }
        })
        .collect();
    SkyGuides::build(&points, lights, |i, d| {
        !scene.occluded(&hits[i].spawn_ray(d))
    })
}
