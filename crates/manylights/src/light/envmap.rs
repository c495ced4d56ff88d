//! Environment map: a lat-long image around the scene (Mitsuba's `envmap` convention: +y
//! up, u along azimuth), importance sampled by luminance × sinθ.

use crate::image::Image;
use crate::math::{dir_to_latlong, latlong_to_dir, luminance, Rgb, Transform, PI};
use crate::sampling::Distribution2D;
use glam::{Vec2, Vec3};
use std::sync::Arc;

#[derive(Clone, Debug)]
pub struct Envmap {
    pub image: Arc<Image>,
    pub to_world: Transform,
    pub scale: f32,
    dist: Distribution2D,
    mean: Rgb,
}

impl Envmap {
    pub fn new(image: Arc<Image>, to_world: Transform, scale: f32) -> Envmap {
        let (w, h) = (image.width, image.height);
        let mut weights = vec![0.0f32; w * h];
        let mut mean = glam::DVec3::ZERO;
        let mut wsum = 0.0f64;
        for y in 0..h {
            let sin_t = (PI * (y as f32 + 0.5) / h as f32).sin();
            for x in 0..w {
                let c = image.get(x, y);
                let c = if c.is_finite() {
                    c.max(Vec3::ZERO)
                } else {
                    Vec3::ZERO
                };
                weights[y * w + x] = luminance(c).max(0.0) * sin_t;
                mean += c.as_dvec3() * sin_t as f64;
                wsum += sin_t as f64;
            }
        }
        Envmap {
            dist: Distribution2D::new(&weights, w, h),
            mean: (mean / wsum.max(1e-30)).as_vec3() * scale,
            image,
            to_world,
            scale,
        }
    }

    /// Mean radiance over the sphere of directions.
    pub fn mean_radiance(&self) -> Rgb {
        self.mean
    }

    #[inline]
    fn lookup(&self, uv: Vec2) -> Rgb {
        let (w, h) = (self.image.width, self.image.height);
        // bilinear, wrapping in u and clamping in v
        let fx = uv.x * w as f32 - 0.5;
        let fy = (uv.y * h as f32 - 0.5).clamp(0.0, (h - 1) as f32);
        let (x0, y0) = (fx.floor(), fy.floor());
        let (tx, ty) = (fx - x0, fy - y0);
        let xa = (x0 as i64).rem_euclid(w as i64) as usize;
        let xb = (x0 as i64 + 1).rem_euclid(w as i64) as usize;
        let ya = y0 as usize;
        let yb = (ya + 1).min(h - 1);
        let top = self.image.get(xa, ya) * (1.0 - tx) + self.image.get(xb, ya) * tx;
        let bot = self.image.get(xa, yb) * (1.0 - tx) + self.image.get(xb, yb) * tx;
        let c = (top * (1.0 - ty) + bot * ty) * self.scale;
        if c.is_finite() {
            c.max(Vec3::ZERO)
        } else {
            Vec3::ZERO
        }
    }

    /// Radiance arriving from world direction `d` (pointing away from the scene).
    pub fn eval(&self, d: Vec3) -> Rgb {
        let local = self.to_world.inv.transform_vector3(d).normalize_or_zero();
        self.lookup(dir_to_latlong(local))
    }

    /// Returns (direction towards the environment, solid-angle pdf, radiance).
    pub fn sample(&self, u: Vec2) -> Option<(Vec3, f32, Rgb)> {
        let (uv, pdf_uv) = self.dist.sample(u);
        let sin_t = (uv.y * PI).sin();
        if pdf_uv <= 0.0 || sin_t <= 0.0 {
            return None;
        }
        let local = latlong_to_dir(uv);
        let d = self.to_world.vector(local).normalize();
        let pdf = pdf_uv / (2.0 * PI * PI * sin_t);
        Some((d, pdf, self.lookup(uv)))
    }

    pub fn pdf(&self, d: Vec3) -> f32 {
        let local = self.to_world.inv.transform_vector3(d).normalize_or_zero();
        let uv = dir_to_latlong(local);
        let sin_t = (uv.y * PI).sin();
        if sin_t <= 0.0 {
            return 0.0;
        }
        self.dist.pdf(uv) / (2.0 * PI * PI * sin_t)
    }
}
