//! The tile engine every render runs on, and the camera-ray pass of per-ray integrators
//! (the path tracer).
//!
//! An image is cut into square tiles, run on a thread pool; progress is counted per tile and
//! a raised cancel flag skips the tiles not started yet. Each pixel's samples depend only on
//! (seed, pixel, sample index), so a render is deterministic for a given seed whatever the
//! thread count.

use crate::camera::Camera;
use crate::film::PassImage;
use crate::geometry::Ray;
use crate::image::Image;
use crate::math::Rgb;
use crate::sampling::{Sampler, SamplerKind};
use crate::scene::Scene;
use crate::stats::RayStats;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// A value the workers read throughout a pass, on cache lines of its own (boxed, aligned
/// to 128 bytes: two lines, as the adjacent-line prefetcher pairs them). A struct on a
/// worker's stack shares lines with the frames that worker writes, and every read by the
/// other worker then misses: fields read for every sample, there, cost a two-thread render
/// 3% (measured with the path tracer's pass and its settings).
#[repr(align(128))]
pub struct Isolated<T>(T);

impl<T> Isolated<T> {
    pub fn new(value: T) -> Box<Isolated<T>> {
        Box::new(Isolated(value))
    }
}

impl<T> std::ops::Deref for Isolated<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.0
    }
}

/// Something that computes radiance along camera rays.
pub trait Integrator: Sync + Send {
    fn name(&self) -> String;

    /// Radiance along `ray`. The sampler is positioned at the sample; the camera used
    /// dimensions 0–3, so integrators start at dimension 4.
    fn li(&self, scene: &Scene, ray: &Ray, sampler: &mut Sampler, stats: &mut RayStats) -> Rgb;
}

/// A rectangle of pixels: x in `x0..x1`, y in `y0..y1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tile {
    pub x0: usize,
    pub y0: usize,
    pub x1: usize,
    pub y1: usize,
}

impl Tile {
    pub fn width(&self) -> usize {
        self.x1 - self.x0
    }

    pub fn pixel_count(&self) -> usize {
        (self.x1 - self.x0) * (self.y1 - self.y0)
    }

    /// Its pixels in row-major order.
    pub fn pixels(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (self.y0..self.y1).flat_map(move |y| (self.x0..self.x1).map(move |x| (x, y)))
    }
}

/// The tiles of a `width × height` image, `size` pixels on a side, row by row.
pub fn tiles(width: usize, height: usize, size: usize) -> Vec<Tile> {
    let ts = size.max(1);
    (0..height.div_ceil(ts))
        .flat_map(|ty| {
            (0..width.div_ceil(ts)).map(move |tx| Tile {
                x0: tx * ts,
                y0: ty * ts,
                x1: ((tx + 1) * ts).min(width),
                y1: ((ty + 1) * ts).min(height),
            })
        })
        .collect()
}

/// Runs `work` over `tiles` on the current thread pool, in parallel; `progress(done,
/// total)` after each tile. A tile not started when `cancel` is raised is skipped (`None`);
/// `work` may abandon one it is in (returning `None`) when it sees the flag raised.
pub fn for_each_tile<T: Send>(
    tiles: &[Tile],
    progress: &(dyn Fn(u64, u64) + Sync),
    cancel: &AtomicBool,
    work: &(dyn Fn(Tile) -> Option<T> + Sync),
) -> Vec<Option<T>> {
    use rayon::prelude::*;
    let total = tiles.len() as u64;
    let done = AtomicU64::new(0);
    tiles
        .par_iter()
        .map(|&t| {
            if cancel.load(Ordering::Relaxed) {
                return None;
            }
            let r = work(t)?;
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
            Some(r)
        })
        .collect()
}

/// What a per-ray pass renders: every pixel's `spp` camera samples of pass `pass` (sample
/// indices pass·stride … pass·stride + spp − 1).
pub struct RayPass<'a> {
    pub scene: &'a Scene,
    pub camera: &'a Camera,
    pub integrator: &'a dyn Integrator,
    pub spp: u32,
    /// Sample indices each pass owns (≥ `spp`).
    pub stride: u32,
    pub seed: u64,
    pub sampler: SamplerKind,
    pub pass: u32,
    pub tile_size: usize,
}

impl RayPass<'_> {
    /// Renders the pass on the current thread pool. Non-finite samples are dropped (and
    /// counted); negative radiance is clamped to zero.
    pub fn render(&self, progress: &(dyn Fn(u64, u64) + Sync), cancel: &AtomicBool) -> PassImage {
        let cam = self.camera;
        let (w, h) = (cam.width, cam.height);
        let spp = self.spp.max(1);
        let base = self.pass * self.stride.max(spp);
        let tiles = tiles(w, h, self.tile_size);
        let out = for_each_tile(&tiles, progress, cancel, &|t: Tile| {
            let mut stats = RayStats::default();
            let mut sampler = Sampler::new(self.sampler);
            let mut px = Vec::with_capacity(t.pixel_count());
            for (x, y) in t.pixels() {
                // (a pixel of many samples is long: the flag is looked at before each)
                if cancel.load(Ordering::Relaxed) {
                    return None;
                }
                let mut sum = glam::DVec3::ZERO;
                for s in 0..spp {
                    let ray = cam.sample_ray(x, y, base + s, self.seed, &mut sampler);
                    stats.camera_rays += 1;
                    let l = self
                        .integrator
                        .li(self.scene, &ray, &mut sampler, &mut stats);
                    if l.is_finite() {
                        sum += l.max(Rgb::ZERO).as_dvec3();
                    } else {
                        stats.bad_samples += 1;
                    }
                }
                let c = (sum / spp as f64).as_vec3();
                px.push(if c.is_finite() { c } else { Rgb::ZERO });
            }
            Some((px, stats))
        });
        let mut image = Image::new(w, h);
        let mut stats = RayStats::default();
        let mut complete = true;
        for (t, r) in tiles.iter().zip(out) {
            let Some((px, st)) = r else {
                complete = false;
                continue;
            };
            stats.add(&st);
            for ((x, y), c) in t.pixels().zip(px) {
                image.set(x, y, c);
            }
        }
        PassImage {
            image,
            cut: None,
            stats,
            complete,
        }
    }
}
