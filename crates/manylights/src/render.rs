//! The render session every front end shares (CLI, service, Python): prepare an
//! integrator for a scene, run it over image tiles on a thread pool with a progress
//! callback and a cancel flag, and return the image with its statistics.
//!
//! Tiles are independent and each pixel's samples depend only on (seed, pixel, sample
//! index), so a render is deterministic for a given seed whatever the thread count.

use crate::geometry::Ray;
use crate::image::Image;
use crate::math::Rgb;
use crate::sampling::{Sampler, SamplerKind};
use crate::scene::Scene;
use glam::Vec2;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

/// Counters an integrator updates while it works (per thread, summed at the end).
#[derive(Clone, Copy, Debug, Default)]
pub struct RayStats {
    pub camera_rays: u64,
    pub closest_rays: u64,
    pub shadow_rays: u64,
    /// Samples whose radiance was not finite (dropped, never written to the image).
    pub bad_samples: u64,
}

impl RayStats {
    pub fn add(&mut self, o: &RayStats) {
        self.camera_rays += o.camera_rays;
        self.closest_rays += o.closest_rays;
        self.shadow_rays += o.shadow_rays;
        self.bad_samples += o.bad_samples;
    }
    pub fn total_rays(&self) -> u64 {
        self.closest_rays + self.shadow_rays
    }
}

/// Where a camera sample starts.
pub struct CameraSample {
    pub pixel: (usize, usize),
    pub index: u32,
    pub ray: Ray,
    pub film: Vec2,
}

/// Something that computes radiance along camera rays.
pub trait Integrator: Sync + Send {
    fn name(&self) -> String;

    /// Radiance along `ray`. The sampler is positioned at the sample; the camera used
    /// dimensions 0–3, so integrators start at dimension 4.
    fn li(&self, scene: &Scene, ray: &Ray, sampler: &mut Sampler, stats: &mut RayStats) -> Rgb;

    /// Extra per-pixel channels this integrator writes (e.g. "error.Y"), if any.
    fn aov_names(&self) -> Vec<String> {
        Vec::new()
    }

    /// Values of the extra channels for a pixel, after its samples.
    fn aovs(&self, _pixel: (usize, usize), _out: &mut [f32]) {}
}

#[derive(Clone, Debug)]
pub struct RenderSettings {
    pub spp: u32,
    pub seed: u64,
    /// 0 = all cores.
    pub threads: usize,
    pub tile_size: usize,
    pub sampler: SamplerKind,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            spp: 16,
            seed: 0,
            threads: 0,
            tile_size: 16,
            sampler: SamplerKind::Sobol,
        }
    }
}

pub struct RenderResult {
    pub image: Image,
    pub aovs: Vec<(String, Vec<f32>)>,
    pub seconds: f64,
    pub stats: RayStats,
    pub spp: u32,
    pub cancelled: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("cannot start {0} threads: {1}")]
    Threads(usize, String),
}

/// Runs the camera-ray loop of `integrator` over the image.
pub fn render(
    scene: &Scene,
    integrator: &dyn Integrator,
    settings: &RenderSettings,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancel: &AtomicBool,
) -> Result<RenderResult, RenderError> {
    let cam = &scene.camera;
    let (w, h) = (cam.width, cam.height);
    let ts = settings.tile_size.max(1);
    let tiles: Vec<(usize, usize)> = (0..h.div_ceil(ts))
        .flat_map(|ty| (0..w.div_ceil(ts)).map(move |tx| (tx * ts, ty * ts)))
        .collect();
    let total = tiles.len() as u64;
    let done = Arc::new(AtomicU64::new(0));
    let aov_names = integrator.aov_names();
    let n_aov = aov_names.len();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads)
        .build()
        .map_err(|e| RenderError::Threads(settings.threads, e.to_string()))?;
    let t0 = std::time::Instant::now();
    let spp = settings.spp.max(1);
    type TileOut = ((usize, usize), Vec<Rgb>, Vec<f32>, RayStats);
    let results: Vec<TileOut> = pool.install(|| {
        use rayon::prelude::*;
        tiles
            .par_iter()
            .map(|&(x0, y0)| {
                let mut stats = RayStats::default();
                let x1 = (x0 + ts).min(w);
                let y1 = (y0 + ts).min(h);
                let mut px = Vec::with_capacity((x1 - x0) * (y1 - y0));
                let mut aov = vec![0f32; (x1 - x0) * (y1 - y0) * n_aov];
                if cancel.load(Ordering::Relaxed) {
                    return ((x0, y0), px, aov, stats);
                }
                let mut sampler = Sampler::new(settings.sampler);
                for y in y0..y1 {
                    for x in x0..x1 {
                        let pixel_index = (y * w + x) as u64;
                        let mut sum = glam::DVec3::ZERO;
                        for s in 0..spp {
                            sampler.start(settings.seed, pixel_index, s);
                            let off = cam.filter.sample(sampler.get_2d(0));
                            let film = Vec2::new(x as f32 + 0.5 + off.x, y as f32 + 0.5 + off.y);
                            let ray = cam.generate_ray(film, sampler.get_2d(2));
                            stats.camera_rays += 1;
                            let l = integrator.li(scene, &ray, &mut sampler, &mut stats);
                            if l.is_finite() {
                                sum += l.max(Rgb::ZERO).as_dvec3();
                            } else {
                                stats.bad_samples += 1;
                            }
                        }
                        px.push((sum / spp as f64).as_vec3());
                        if n_aov > 0 {
                            let i = ((y - y0) * (x1 - x0) + (x - x0)) * n_aov;
                            integrator.aovs((x, y), &mut aov[i..i + n_aov]);
                        }
                    }
                }
                let d = done.fetch_add(1, Ordering::Relaxed) + 1;
                progress(d, total);
                ((x0, y0), px, aov, stats)
            })
            .collect()
    });
    let mut image = Image::new(w, h);
    let mut aovs: Vec<(String, Vec<f32>)> = aov_names
        .into_iter()
        .map(|n| (n, vec![0.0; w * h]))
        .collect();
    let mut stats = RayStats::default();
    let mut cancelled = false;
    for ((x0, y0), px, aov, st) in results {
        stats.add(&st);
        let x1 = (x0 + ts).min(w);
        if px.is_empty() {
            cancelled = true;
            continue;
        }
        for (i, c) in px.iter().enumerate() {
            let (x, y) = (x0 + i % (x1 - x0), y0 + i / (x1 - x0));
            image.set(x, y, *c);
            for (k, (_, a)) in aovs.iter_mut().enumerate() {
                a[y * w + x] = aov[i * n_aov + k];
            }
        }
    }
    Ok(RenderResult {
        image,
        aovs,
        seconds: t0.elapsed().as_secs_f64(),
        stats,
        spp,
        cancelled,
    })
}
