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
    #[error("not supported: {0}")]
    Unsupported(String),
}

/// Output of [`render_pixels`].
pub struct PixelsResult {
    pub image: Image,
    /// Extra per-pixel channels, `n_aov` per pixel, row-major.
    pub aovs: Vec<f32>,
    pub stats: RayStats,
    pub cancelled: bool,
}

/// What computes one pixel: (x, y, extra channels out, sampler, counters) → value.
pub type PixelFn<'a> =
    dyn Fn(usize, usize, &mut [f32], &mut Sampler, &mut RayStats) -> Rgb + Sync + 'a;

/// The tile loop every integrator runs on: `pixel(x, y, aov_out, sampler, stats)` returns
/// the pixel's value and may fill `n_aov` extra channels. Tiles run on a pool of
/// `settings.threads` threads; progress is reported per tile; a raised `cancel` skips the
/// tiles not started yet.
pub fn render_pixels(
    width: usize,
    height: usize,
    n_aov: usize,
    settings: &RenderSettings,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancel: &AtomicBool,
    pixel: &PixelFn,
) -> Result<PixelsResult, RenderError> {
    let (w, h) = (width, height);
    let ts = settings.tile_size.max(1);
    let tiles: Vec<(usize, usize)> = (0..h.div_ceil(ts))
        .flat_map(|ty| (0..w.div_ceil(ts)).map(move |tx| (tx * ts, ty * ts)))
        .collect();
    let total = tiles.len() as u64;
    let done = Arc::new(AtomicU64::new(0));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads)
        .build()
        .map_err(|e| RenderError::Threads(settings.threads, e.to_string()))?;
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
                        let i = ((y - y0) * (x1 - x0) + (x - x0)) * n_aov;
                        let c = pixel(x, y, &mut aov[i..i + n_aov], &mut sampler, &mut stats);
                        px.push(if c.is_finite() { c } else { Rgb::ZERO });
                    }
                }
                let d = done.fetch_add(1, Ordering::Relaxed) + 1;
                progress(d, total);
                ((x0, y0), px, aov, stats)
            })
            .collect()
    });
    let mut image = Image::new(w, h);
    let mut aovs = vec![0f32; w * h * n_aov];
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
            aovs[(y * w + x) * n_aov..(y * w + x + 1) * n_aov]
                .copy_from_slice(&aov[i * n_aov..(i + 1) * n_aov]);
        }
    }
    Ok(PixelsResult {
        image,
        aovs,
        stats,
        cancelled,
    })
}

/// Splits interleaved AOV data into named planes.
pub fn aov_planes(names: Vec<String>, data: &[f32], pixels: usize) -> Vec<(String, Vec<f32>)> {
    let n = names.len();
    names
        .into_iter()
        .enumerate()
        .map(|(k, name)| (name, (0..pixels).map(|i| data[i * n + k]).collect()))
        .collect()
}

/// A camera sample of pixel (x, y): the film position and ray, sampler positioned at
/// sample `index` (dimensions 0–3 used).
#[inline]
pub fn camera_sample(
    scene: &Scene,
    x: usize,
    y: usize,
    index: u32,
    seed: u64,
    sampler: &mut Sampler,
) -> Ray {
    let cam = &scene.camera;
    sampler.start(seed, (y * cam.width + x) as u64, index);
    let off = cam.filter.sample(sampler.get_2d(0));
    let film = Vec2::new(x as f32 + 0.5 + off.x, y as f32 + 0.5 + off.y);
    cam.generate_ray(film, sampler.get_2d(2))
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
    let aov_names = integrator.aov_names();
    let n_aov = aov_names.len();
    let t0 = std::time::Instant::now();
    let spp = settings.spp.max(1);
    let r = render_pixels(
        w,
        h,
        n_aov,
        settings,
        progress,
        cancel,
        &|x, y, aov, sampler, stats| {
            let mut sum = glam::DVec3::ZERO;
            for s in 0..spp {
                let ray = camera_sample(scene, x, y, s, settings.seed, sampler);
                stats.camera_rays += 1;
                let l = integrator.li(scene, &ray, sampler, stats);
                if l.is_finite() {
                    sum += l.max(Rgb::ZERO).as_dvec3();
                } else {
                    stats.bad_samples += 1;
                }
            }
            if n_aov > 0 {
                integrator.aovs((x, y), aov);
            }
            (sum / spp as f64).as_vec3()
        },
    )?;
    Ok(RenderResult {
        aovs: aov_planes(aov_names, &r.aovs, w * h),
        image: r.image,
        seconds: t0.elapsed().as_secs_f64(),
        stats: r.stats,
        spp,
        cancelled: r.cancelled,
    })
}
