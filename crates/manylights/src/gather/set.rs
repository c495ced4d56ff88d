//! A set of gather points — the rows of a tile or of the whole image, for one pass — with
//! the pixel and camera sample each came from, grouped by pixel.

use super::GatherPoint;
use crate::camera::Camera;
use crate::sampling::{Sampler, SamplerKind};
use crate::scene::Scene;
use crate::stats::RayStats;
use std::ops::Range;

/// Gather points grouped by pixel: `points[i]` belongs to pixel `pixel[i]` (y · width + x)
/// and came from its camera sample `sample[i]` of the pass. The points of one pixel are
/// consecutive, in the order of their camera samples; each point's `weight` is already
/// divided by its pixel's sample count, so a pixel's value is Σ weight ⊙ radiance.
pub struct GatherSet<'a> {
    pub points: Vec<GatherPoint<'a>>,
    pub pixel: Vec<u32>,
    pub sample: Vec<u32>,
    /// The first compensation bounce's random numbers of each point (lobe, direction), from
    /// its camera sample's sequence (see `crate::compensate`); empty when the pass does not
    /// compensate.
    pub comp_u: Vec<[f32; 3]>,
    /// The image the pixels index.
    pub width: usize,
    pub height: usize,
}

impl<'a> GatherSet<'a> {
    /// An empty set over a `width × height` image.
    pub fn new(width: usize, height: usize) -> GatherSet<'a> {
        GatherSet {
            points: Vec::new(),
            pixel: Vec::new(),
            sample: Vec::new(),
            comp_u: Vec::new(),
            width,
            height,
        }
    }

    /// Adds a point of pixel `pixel`, camera sample `sample` (after the pixel's earlier
    /// points).
    #[inline]
    pub fn push(&mut self, pixel: usize, sample: u32, gp: GatherPoint<'a>) {
        debug_assert!(self.pixel.last().is_none_or(|&p| p as usize <= pixel));
        self.points.push(gp);
        self.pixel.push(pixel as u32);
        self.sample.push(sample);
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Each pixel that has points, with the range of its points.
    pub fn pixel_spans(&self) -> impl Iterator<Item = (usize, Range<usize>)> + '_ {
        let mut start = 0;
        std::iter::from_fn(move || {
            let px = *self.pixel.get(start)?;
            let len = self.pixel[start..].partition_point(|&p| p == px);
            let r = start..start + len;
            start += len;
            Some((px as usize, r))
        })
    }

    /// Appends `other`'s points (of pixels after this set's).
    pub fn append(&mut self, mut other: GatherSet<'a>) {
        self.points.append(&mut other.points);
        self.pixel.append(&mut other.pixel);
        self.sample.append(&mut other.sample);
        self.comp_u.append(&mut other.comp_u);
    }

    /// The gather points of camera sample 0 of every pixel of `camera`'s image (seed 0, the
    /// emitters shown), for tests and benchmarks that run solvers on fixed points.
    pub fn one_per_pixel(scene: &'a Scene, camera: &Camera) -> GatherSet<'a> {
        let mut sampler = Sampler::new(SamplerKind::Sobol);
        let mut st = RayStats::default();
        let (w, h) = (camera.width, camera.height);
        let mut g = GatherSet::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let ray = camera.sample_ray(x, y, 0, 0, &mut sampler);
                for gp in super::trace(scene, &ray, &mut sampler, &mut st, false).points {
                    g.push(y * w + x, 0, gp);
                }
            }
        }
        g
    }
}
