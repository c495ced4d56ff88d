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
        let mut env = Envmap {
            dist: Distribution2D::new(&vec![1.0; w * h], w, h),
            mean: Vec3::ZERO,
            image,
            to_world,
            scale: 1.0,
        };
        // Sampled over the w × h cells of (u, v), each by the bilinear lookup's mean over
        // it (3 × 3 points, Simpson's weights) plus a twentieth of its largest value
        // there, so that no cell the lookup lights has a zero pdf; × sin θ at its centre.
        let mut weights = vec![0.0f32; w * h];
        let mut mean = glam::DVec3::ZERO;
        let mut wsum = 0.0f64;
        const SIMPSON: [f32; 3] = [1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0];
        for y in 0..h {
            let sin_t = (PI * (y as f32 + 0.5) / h as f32).sin();
            for x in 0..w {
                let (mut avg, mut peak, mut c) = (0.0f32, 0.0f32, Vec3::ZERO);
                for (j, wy) in SIMPSON.iter().enumerate() {
                    for (i, wx) in SIMPSON.iter().enumerate() {
                        let uv = Vec2::new(
                            (x as f32 + 0.5 * i as f32) / w as f32,
                            (y as f32 + 0.5 * j as f32) / h as f32,
                        );
                        let v = env.lookup(uv);
                        avg += wx * wy * luminance(v);
                        peak = peak.max(luminance(v));
                        c += v * (wx * wy);
                    }
                }
                weights[y * w + x] = (avg + 0.05 * peak).max(0.0) * sin_t;
                mean += c.as_dvec3() * sin_t as f64;
                wsum += sin_t as f64;
            }
        }
        env.dist = Distribution2D::new(&weights, w, h);
        env.mean = (mean / wsum.max(1e-30)).as_vec3() * scale;
        env.scale = scale;
        env
    }

    /// Mean radiance over the sphere of directions.
    pub fn mean_radiance(&self) -> Rgb {
        self.mean
    }

    #[inline]
    fn lookup(&self, uv: Vec2) -> Rgb {
        let (w, h) = (self.image.width, self.image.height);
        // bilinear, wrapping in u; in v the first row is at θ = 0 and the last at θ = π
        // (Mitsuba 3's envmap: u·w − ½ across, v·(h − 1) down)
        let fx = uv.x * w as f32 - 0.5;
        let fy = (uv.y * (h - 1) as f32).clamp(0.0, (h - 1) as f32);
        if !fx.is_finite() || !fy.is_finite() {
            return Vec3::ZERO;
        }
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
        // the density as `pdf` gives it for the direction made (near a pole, a direction
        // rounds to the pole itself, where the density of its (u, v) cell does not hold)
        let pdf = self.pdf(d);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples next to the poles: a direction that rounds onto the pole itself had the
    /// density of its cell while `pdf` gave it 0 (a NaN in the MIS weights of a path).
    #[test]
    fn samples_at_the_poles_have_the_pdf_of_their_direction() {
        let mut img = Image::new(16, 8);
        for (i, p) in img.pixels.iter_mut().enumerate() {
            *p = Vec3::splat(1.0 + (i % 5) as f32);
        }
        let e = Envmap::new(Arc::new(img), Transform::rotate(Vec3::Y, 40.0), 1.0);
        let mut n = 0;
        for i in 0..4000 {
            let x = (i as f32 + 0.5) / 4000.0;
            for y in [0.0, 1e-7, 3e-6, 1e-5, 0.5, 1.0 - 3e-6, 1.0 - 1e-7] {
                if let Some((d, pdf, l)) = e.sample(Vec2::new(x, y)) {
                    n += 1;
                    assert!(pdf.is_finite() && pdf > 0.0 && l.is_finite(), "{x} {y}");
                    let again = e.pdf(d);
                    assert!(
                        (again - pdf).abs() <= 1e-4 * pdf,
                        "{x} {y}: {pdf} vs {again}"
                    );
                }
            }
        }
        assert!(n >= 4000, "{n}");
    }
}
