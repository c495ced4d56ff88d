//! Cameras (perspective and thin lens, Mitsuba conventions: camera space looks down +z
//! with +y up and +x to the left) and pixel reconstruction filters, which are importance
//! sampled so that every sample has weight one and tiles stay independent.

use crate::geometry::Ray;
use crate::math::Transform;
use crate::sampling::{warp, Distribution1D};
use glam::{Vec2, Vec3};

/// Which image axis the field of view refers to (Mitsuba's `fov_axis`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FovAxis {
    X,
    Y,
    Diagonal,
    Smaller,
    Larger,
}

#[derive(Clone, Debug, PartialEq)]
pub enum PixelFilter {
    /// Uniform over a square of half-width `radius` pixels (0.5: the pixel itself).
    Box { radius: f32 },
    /// Triangle filter of half-width `radius` pixels.
    Tent { radius: f32 },
    /// Windowed Gaussian (Mitsuba's: stddev in pixels, radius 4σ).
    Gaussian { stddev: f32 },
}

impl Default for PixelFilter {
    fn default() -> Self {
        PixelFilter::Box { radius: 0.5 }
    }
}

/// A filter ready for sampling.
#[derive(Clone, Debug)]
pub struct FilterSampler {
    filter: PixelFilter,
    table: Option<(Distribution1D, f32)>,
}

impl FilterSampler {
    pub fn new(filter: PixelFilter) -> FilterSampler {
        let table = match filter {
            PixelFilter::Gaussian { stddev } => {
                let r = 4.0 * stddev;
                let alpha = -1.0 / (2.0 * stddev * stddev);
                let n = 512;
                let vals: Vec<f32> = (0..n)
                    .map(|i| {
                        let x = -r + 2.0 * r * (i as f32 + 0.5) / n as f32;
                        ((alpha * x * x).exp() - (alpha * r * r).exp()).max(0.0)
                    })
                    .collect();
                Some((Distribution1D::new(&vals), r))
            }
            _ => None,
        };
        FilterSampler { filter, table }
    }

    /// Offset from the pixel centre, in pixels, distributed as the filter.
    #[inline]
    pub fn sample(&self, u: Vec2) -> Vec2 {
        match self.filter {
            PixelFilter::Box { radius } => (u * 2.0 - Vec2::ONE) * radius,
            PixelFilter::Tent { radius } => {
                Vec2::new(warp::sample_tent(u.x), warp::sample_tent(u.y)) * radius
            }
            PixelFilter::Gaussian { .. } => {
                let (d, r) = self.table.as_ref().expect("gaussian table");
                let x = d.sample_continuous(u.x).0;
                let y = d.sample_continuous(u.y).0;
                Vec2::new(x * 2.0 * r - r, y * 2.0 * r - r)
            }
        }
    }
}

#[derive(Clone, Debug)]
pub struct Camera {
    pub to_world: Transform,
    pub width: usize,
    pub height: usize,
    /// tan of the half field of view along x and y.
    pub tan_half: Vec2,
    pub near_clip: f32,
    pub far_clip: f32,
    pub lens_radius: f32,
    pub focus_distance: f32,
    pub filter: FilterSampler,
    /// The field of view as the scene gives it, kept so that the camera can be remade at
    /// another resolution ([`Camera::with_resolution`]).
    fov_deg: f32,
    fov_axis: FovAxis,
}

impl Camera {
    /// `fov_deg` along `axis`; image `width × height`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        to_world: Transform,
        fov_deg: f32,
        axis: FovAxis,
        width: usize,
        height: usize,
        near_clip: f32,
        far_clip: f32,
        lens_radius: f32,
        focus_distance: f32,
        filter: PixelFilter,
    ) -> Camera {
        let aspect = width as f32 / height as f32;
        let t = (0.5 * fov_deg.to_radians()).tan();
        let given_axis = axis;
        let axis = match axis {
            FovAxis::Smaller => {
                if aspect > 1.0 {
                    FovAxis::Y
                } else {
                    FovAxis::X
                }
            }
            FovAxis::Larger => {
                if aspect > 1.0 {
                    FovAxis::X
                } else {
                    FovAxis::Y
                }
            }
            a => a,
        };
        let tan_half = match axis {
            FovAxis::X => Vec2::new(t, t / aspect),
            FovAxis::Y => Vec2::new(t * aspect, t),
            _ => {
                // diagonal
                let d = (1.0 + aspect * aspect).sqrt();
                Vec2::new(t * aspect / d, t / d)
            }
        };
        Camera {
            to_world,
            width,
            height,
            tan_half,
            near_clip,
            far_clip,
            lens_radius,
            focus_distance,
            filter: FilterSampler::new(filter),
            fov_deg,
            fov_axis: given_axis,
        }
    }

    /// The same camera with a `width × height` image: the field of view is kept along the
    /// axis the scene gave it for, the other follows the new aspect ratio (as a renderer
    /// told another film size does).
    pub fn with_resolution(&self, width: usize, height: usize) -> Camera {
        let mut c = Camera::new(
            self.to_world,
            self.fov_deg,
            self.fov_axis,
            width,
            height,
            self.near_clip,
            self.far_clip,
            self.lens_radius,
            self.focus_distance,
            PixelFilter::Box { radius: 0.5 },
        );
        c.filter = self.filter.clone();
        c
    }

    /// The middle `width × height` pixels of this camera's image, at its pixel density: a
    /// narrower field of view (each axis scaled by the width's share; keep the aspect).
    pub fn center_crop(&self, width: usize, height: usize) -> Camera {
        let f = width as f32 / self.width.max(1) as f32;
        let half = (0.5 * self.fov_deg.to_radians()).tan() * f;
        let mut c = Camera {
            fov_deg: (2.0 * half.atan()).to_degrees(),
            ..self.clone()
        };
        c = c.with_resolution(width, height);
        c
    }

    /// Camera sample `index` of pixel (x, y): the sampler is positioned there (dimensions
    /// 0–3 are used: filter offset, lens) and the ray through the sampled film position is
    /// returned. Each pixel's samples depend only on (seed, pixel, index).
    #[inline]
    pub fn sample_ray(
        &self,
        x: usize,
        y: usize,
        index: u32,
        seed: u64,
        sampler: &mut crate::sampling::Sampler,
    ) -> Ray {
        sampler.start(seed, (y * self.width + x) as u64, index);
        let off = self.filter.sample(sampler.get_2d(0));
        let film = Vec2::new(x as f32 + 0.5 + off.x, y as f32 + 0.5 + off.y);
        self.generate_ray(film, sampler.get_2d(2))
    }

    pub fn position(&self) -> Vec3 {
        self.to_world.point(Vec3::ZERO)
    }

    /// Ray through continuous film position `film` (pixels, origin top-left) and lens sample.
    #[inline]
    pub fn generate_ray(&self, film: Vec2, u_lens: Vec2) -> Ray {
        let sx = film.x / self.width as f32;
        let sy = film.y / self.height as f32;
        let d = Vec3::new(
            (1.0 - 2.0 * sx) * self.tan_half.x,
            (1.0 - 2.0 * sy) * self.tan_half.y,
            1.0,
        );
        let (o_local, d_local) = if self.lens_radius > 0.0 {
            let lens = warp::square_to_disk_concentric(u_lens) * self.lens_radius;
            let o = Vec3::new(lens.x, lens.y, 0.0);
            let focus = d * self.focus_distance;
            (o, crate::math::normalize(focus - o))
        } else {
            (Vec3::ZERO, crate::math::normalize(d))
        };
        let o = self.to_world.point(o_local);
        let dir = crate::math::normalize(self.to_world.vector(d_local));
        // near clip is measured along the optical axis, as in Mitsuba
        let near_t = self.near_clip / d_local.z;
        let far_t = self.far_clip / d_local.z;
        Ray::new(o + dir * near_t, dir, (far_t - near_t).max(0.0))
    }

    /// Film position (pixels) where a world point projects, for a pinhole; None when behind.
    pub fn project(&self, p: Vec3) -> Option<Vec2> {
        let l = self.to_world.inv.transform_point3(p);
        if l.z <= 0.0 {
            return None;
        }
        let x = l.x / l.z / self.tan_half.x;
        let y = l.y / l.z / self.tan_half.y;
        Some(Vec2::new(
            (1.0 - x) * 0.5 * self.width as f32,
            (1.0 - y) * 0.5 * self.height as f32,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_ray_looks_forward_and_projection_inverts() {
        let t = Transform::look_at(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y).unwrap();
        let cam = Camera::new(
            t,
            40.0,
            FovAxis::X,
            320,
            200,
            0.0,
            1e4,
            0.0,
            1.0,
            PixelFilter::default(),
        );
        let r = cam.generate_ray(Vec2::new(160.0, 100.0), Vec2::ZERO);
        assert!((r.d - Vec3::NEG_Z).length() < 1e-5);
        // left of the image is -x in world for this camera (looking down -z, +y up)
        let r = cam.generate_ray(Vec2::new(0.0, 100.0), Vec2::ZERO);
        assert!(r.d.x < 0.0);
        let r = cam.generate_ray(Vec2::new(160.0, 0.0), Vec2::ZERO);
        assert!(r.d.y > 0.0);
        let p = r.at(3.0);
        let f = cam.project(p).unwrap();
        assert!((f - Vec2::new(160.0, 0.0)).length() < 1e-2, "{f:?}");
        // horizontal fov is 40°
        let r = cam.generate_ray(Vec2::new(320.0, 100.0), Vec2::ZERO);
        assert!((r.d.dot(Vec3::NEG_Z).acos().to_degrees() - 20.0).abs() < 1e-3);
    }

    #[test]
    fn thin_lens_focuses() {
        let t = Transform::look_at(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y).unwrap();
        let cam = Camera::new(
            t,
            40.0,
            FovAxis::Y,
            100,
            100,
            0.0,
            1e4,
            0.5,
            5.0,
            PixelFilter::default(),
        );
        let film = Vec2::new(30.0, 60.0);
        let a = cam.generate_ray(film, Vec2::new(0.1, 0.9));
        let b = cam.generate_ray(film, Vec2::new(0.8, 0.3));
        assert!((a.o - b.o).length() > 0.1);
        // both pass through the same point on the focal plane z = 0
        let pa = a.at(-a.o.z / a.d.z);
        let pb = b.at(-b.o.z / b.d.z);
        assert!((pa - pb).length() < 1e-4);
    }

    #[test]
    fn filters_have_right_support_and_spread() {
        let mut rng = crate::sampling::Pcg32::new(1, 2);
        for (f, r, var) in [
            (PixelFilter::Box { radius: 0.5 }, 0.5, 1.0 / 12.0),
            (PixelFilter::Tent { radius: 1.0 }, 1.0, 1.0 / 6.0),
            (PixelFilter::Gaussian { stddev: 0.5 }, 2.0, 0.25),
        ] {
            let s = FilterSampler::new(f.clone());
            let mut acc = 0.0f64;
            let n = 100_000;
            for _ in 0..n {
                let o = s.sample(Vec2::new(rng.next_f32(), rng.next_f32()));
                assert!(o.x.abs() <= r + 1e-5 && o.y.abs() <= r + 1e-5);
                acc += (o.x * o.x) as f64;
            }
            let v = acc / n as f64;
            // windowing shrinks the Gaussian's variance slightly
            assert!((v - var).abs() < 0.03 * var + 0.01, "{f:?}: variance {v}");
        }
    }
}
