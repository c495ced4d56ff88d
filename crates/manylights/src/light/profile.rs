//! Point lights whose intensity follows an image: pbrt-v4's `goniometric` (a measured
//! intensity distribution over the whole sphere, stored in the equal-area octahedral square)
//! and `projection` (an image projected through a pinhole, like a slide projector).
//!
//! A [`Profile`] is the image and its geometry in the light's own frame, with unit scale:
//! [`Profile::eval`] gives the intensity (W/sr per unit scale) towards a local direction.
//! Lookups are nearest-pixel as in pbrt, so the intensity is constant over each pixel's patch
//! of directions, and [`Profile::sample`] draws a pixel in proportion to its share of the
//! flux, then a point uniformly inside it: its density is exact, not an approximation.
//!
//! | kind | local frame | pixel (s, t) ∈ [0,1]² ↔ direction | dω / ds dt |
//! |---|---|---|---|
//! | goniometric | pbrt's light frame after its y↔z swap | Clarberg's equal-area square | 4π |
//! | projection | +z forward, +y up in the image (pbrt flips y) | the plane z = 1, the shorter side spanning `fov` | A cos³θ (A: the image's area on the plane) |

use crate::image::Image;
use crate::math::{luminance, Rgb, PI};
use crate::sampling::Distribution2D;
use glam::{Vec2, Vec3};
use std::sync::Arc;

#[derive(Clone, Debug)]
pub enum ProfileKind {
    Goniometric,
    /// The screen window on the plane z = 1: x in [−w, w], y in [−h, h].
    Projection {
        half_w: f32,
        half_h: f32,
    },
}

impl ProfileKind {
    /// Direction (unit, local) of image coordinates `st` and the density dω / ds dt there.
    fn direction(&self, st: Vec2) -> (Vec3, f32) {
        match *self {
            ProfileKind::Goniometric => (equal_area_square_to_sphere(st), 4.0 * PI),
            ProfileKind::Projection { half_w, half_h } => {
                let x = (2.0 * st.x - 1.0) * half_w;
                let y = (1.0 - 2.0 * st.y) * half_h; // image rows run down
                let v = Vec3::new(x, y, 1.0);
                let d = v.normalize();
                let area = 4.0 * half_w * half_h;
                (d, area * d.z * d.z * d.z)
            }
        }
    }

    /// Image coordinates of local direction `d` (None outside the projector's window).
    fn coords(&self, d: Vec3) -> Option<Vec2> {
        match *self {
            ProfileKind::Goniometric => Some(equal_area_sphere_to_square(d.normalize_or_zero())),
            ProfileKind::Projection { half_w, half_h } => {
                if d.z < 1e-3 * d.length() {
                    return None;
                }
                let (x, y) = (d.x / d.z, d.y / d.z);
                if x.abs() > half_w || y.abs() > half_h {
                    return None;
                }
                Some(Vec2::new(
                    0.5 * (x / half_w + 1.0),
                    0.5 * (1.0 - y / half_h),
                ))
            }
        }
    }
}

#[derive(Clone, Debug)]
pub struct Profile {
    pub kind: ProfileKind,
    image: Arc<Image>,
    dist: Distribution2D,
    /// ∫ I dω over the sphere, per channel (unit scale).
    integral: Rgb,
    /// Largest intensity, per channel.
    max: Rgb,
    /// Cosine of the half-angle of a cone around +z that holds every lit direction.
    cos_cone: f32,
    /// What the light is called (`goniometric`, `projection`, `ies`).
    label: &'static str,
}

fn clean(c: Rgb) -> Rgb {
    if c.is_finite() {
        c.max(Vec3::ZERO)
    } else {
        Vec3::ZERO
    }
}

impl Profile {
    /// A goniometric diagram: a square equal-area image, its channels averaged (pbrt-v4
    /// keeps one channel, the average of R, G and B).
    pub fn goniometric(image: &Image) -> Profile {
        let mut grey = Image::new(image.width, image.height);
        for (o, c) in grey.pixels.iter_mut().zip(&image.pixels) {
            *o = Vec3::splat(crate::math::mean(clean(*c)));
        }
        Profile::build(ProfileKind::Goniometric, Arc::new(grey), "goniometric")
    }

    /// An intensity distribution already in the equal-area square (an IES file's, say),
    /// called `label`.
    pub fn equal_area(image: Arc<Image>, label: &'static str) -> Profile {
        Profile::build(ProfileKind::Goniometric, image, label)
    }

    /// A projector with field of view `fov_deg` across the image's shorter side.
    pub fn projection(image: Arc<Image>, fov_deg: f32) -> Profile {
        let t = (fov_deg.to_radians() * 0.5).tan();
        let aspect = image.width as f32 / image.height.max(1) as f32;
        let (half_w, half_h) = if aspect > 1.0 {
            (t * aspect, t)
        } else {
            (t, t / aspect)
        };
        Profile::build(
            ProfileKind::Projection { half_w, half_h },
            image,
            "projection",
        )
    }

    fn build(kind: ProfileKind, image: Arc<Image>, label: &'static str) -> Profile {
        let (w, h) = (image.width, image.height);
        let mut weights = vec![0.0f32; w * h];
        let mut integral = glam::DVec3::ZERO;
        let mut max = Vec3::ZERO;
        for y in 0..h {
            for x in 0..w {
                let c = clean(image.get(x, y));
                let st = Vec2::new((x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32);
                // the pixel's solid angle, from the density at its centre: exact for the
                // equal-area square, the midpoint rule on the projection plane
                let (_, jac) = kind.direction(st);
                let dw = jac / (w * h) as f32;
                weights[y * w + x] = luminance(c) * dw;
                integral += c.as_dvec3() * dw as f64;
                max = max.max(c);
            }
        }
        let cos_cone = match kind {
            ProfileKind::Goniometric => lit_cone(&weights, w, h),
            ProfileKind::Projection { half_w, half_h } => {
                1.0 / (1.0 + half_w * half_w + half_h * half_h).sqrt()
            }
        };
        Profile {
            kind,
            image,
            dist: Distribution2D::new(&weights, w, h),
            integral: integral.as_vec3(),
            max,
            cos_cone,
            label,
        }
    }

    fn lookup(&self, st: Vec2) -> Rgb {
        let (w, h) = (self.image.width, self.image.height);
        let x = ((st.x * w as f32) as usize).min(w - 1);
        let y = ((st.y * h as f32) as usize).min(h - 1);
        clean(self.image.get(x, y))
    }

    /// Intensity (unit scale) towards local direction `d`.
    pub fn eval(&self, d: Vec3) -> Rgb {
        self.kind.coords(d).map_or(Vec3::ZERO, |st| self.lookup(st))
    }

    /// Samples a local direction: (direction, solid-angle density, intensity).
    pub fn sample(&self, u: Vec2) -> Option<(Vec3, f32, Rgb)> {
        let (st, pdf_st) = self.dist.sample(u);
        let (d, jac) = self.kind.direction(st);
        if !(pdf_st > 0.0 && jac > 0.0) {
            return None;
        }
        Some((d, pdf_st / jac, self.lookup(st)))
    }

    /// Solid-angle density of [`Profile::sample`] producing local direction `d`.
    pub fn pdf(&self, d: Vec3) -> f32 {
        let Some(st) = self.kind.coords(d) else {
            return 0.0;
        };
        let (_, jac) = self.kind.direction(st);
        if jac > 0.0 {
            self.dist.pdf(st) / jac
        } else {
            0.0
        }
    }

    /// ∫ I dω over the sphere (W per unit scale), per channel.
    pub fn integral(&self) -> Rgb {
        self.integral
    }

    /// The largest intensity (per channel).
    pub fn max(&self) -> Rgb {
        self.max
    }

    /// Cosine of the half-angle of the cone around local +z that holds all emission.
    pub fn cos_cone(&self) -> f32 {
        self.cos_cone
    }

    /// The image the profile looks up (goniometric: its channel average in all three).
    pub fn image(&self) -> &Arc<Image> {
        &self.image
    }

    pub fn type_name(&self) -> &'static str {
        self.label
    }

    pub fn bytes(&self) -> usize {
        self.image.pixels.len() * (std::mem::size_of::<Rgb>() + 2 * 4)
    }
}

/// Cosine of the narrowest cone around +z holding every pixel of an equal-area image with
/// a non-zero weight: the lowest z of their corners (z depends only on |u| + |v| there,
/// which is extreme at a pixel's corners, since no pixel straddles u = 0 or v = 0 in an
/// image of even side; an odd side gets the whole sphere), less a rounding margin.
fn lit_cone(weights: &[f32], w: usize, h: usize) -> f32 {
    if !w.is_multiple_of(2) || !h.is_multiple_of(2) {
        return -1.0;
    }
    let mut lowest = 1.0f32;
    for y in 0..h {
        for x in 0..w {
            if weights[y * w + x] <= 0.0 {
                continue;
            }
            for (cx, cy) in [(x, y), (x + 1, y), (x, y + 1), (x + 1, y + 1)] {
                let st = Vec2::new(cx as f32 / w as f32, cy as f32 / h as f32);
                lowest = lowest.min(equal_area_square_to_sphere(st).z);
            }
        }
    }
    (lowest - 1e-4).max(-1.0)
}

/// Clarberg's equal-area mapping of the unit sphere to [0,1]² (pbrt-v4's
/// `EqualAreaSphereToSquare`): +z at the centre, −z at the corners.
pub fn equal_area_sphere_to_square(d: Vec3) -> Vec2 {
    let (x, y, z) = (d.x.abs(), d.y.abs(), d.z.abs());
    let r = (1.0 - z).max(0.0).sqrt();
    let a = x.max(y);
    let b = if a == 0.0 { 0.0 } else { x.min(y) / a };
    let mut phi = b.atan() * std::f32::consts::FRAC_2_PI;
    if x < y {
        phi = 1.0 - phi;
    }
    let mut v = phi * r;
    let mut u = r - v;
    if d.z < 0.0 {
        std::mem::swap(&mut u, &mut v);
        u = 1.0 - u;
        v = 1.0 - v;
    }
    u = u.copysign(d.x);
    v = v.copysign(d.y);
    Vec2::new(0.5 * (u + 1.0), 0.5 * (v + 1.0))
}

/// The inverse of [`equal_area_sphere_to_square`] (pbrt-v4's `EqualAreaSquareToSphere`).
pub fn equal_area_square_to_sphere(st: Vec2) -> Vec3 {
    let u = 2.0 * st.x - 1.0;
    let v = 2.0 * st.y - 1.0;
    let (up, vp) = (u.abs(), v.abs());
    let sd = 1.0 - (up + vp);
    let d = sd.abs();
    let r = 1.0 - d;
    let phi = if r == 0.0 { 1.0 } else { (vp - up) / r + 1.0 } * (PI / 4.0);
    let z = (1.0 - r * r).copysign(sd);
    let cos_phi = phi.cos().copysign(u);
    let sin_phi = phi.sin().copysign(v);
    let s = r * (2.0 - r * r).max(0.0).sqrt();
    Vec3::new(cos_phi * s, sin_phi * s, z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::chi2_sphere;
    use crate::sampling::Pcg32;

    fn test_image(w: usize, h: usize) -> Image {
        let mut img = Image::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let c = Vec3::new(
                    1.0 + (x as f32 * 0.7).sin(),
                    0.2 + (y as f32 / h as f32),
                    if (x + y) % 5 == 0 { 3.0 } else { 0.1 },
                );
                img.set(x, y, c);
            }
        }
        img
    }

    #[test]
    fn equal_area_round_trips() {
        let mut rng = Pcg32::new(3, 1);
        for _ in 0..10_000 {
            let st = Vec2::new(rng.next_f32(), rng.next_f32());
            let d = equal_area_square_to_sphere(st);
            assert!((d.length() - 1.0).abs() < 1e-4, "{d}");
            let back = equal_area_sphere_to_square(d);
            assert!((back - st).length() < 1e-3, "{st} -> {d} -> {back}");
        }
    }

    fn check_sampling(p: &Profile, what: &str) {
        let mut rng = Pcg32::new(7, 2);
        // the density integrates to one and agrees with eval / integral
        let r = chi2_sphere(
            24,
            400_000,
            |_| {
                p.sample(Vec2::new(rng.next_f32(), rng.next_f32()))
                    .map(|(d, _, _)| d)
            },
            |d| p.pdf(d) as f64,
        );
        assert!(r.p_value > 1e-3, "{what}: chi-square p = {}", r.p_value);
        let mut rng = Pcg32::new(9, 2);
        for _ in 0..2000 {
            let Some((d, pdf, v)) = p.sample(Vec2::new(rng.next_f32(), rng.next_f32())) else {
                continue;
            };
            assert!(
                (p.pdf(d) - pdf).abs() <= 1e-3 * pdf,
                "{what}: pdf {pdf} vs {}",
                p.pdf(d)
            );
            assert!((p.eval(d) - v).abs().max_element() <= 1e-4 * v.max_element().max(1e-3));
        }
    }

    #[test]
    fn goniometric_sampling_matches_its_density() {
        let p = Profile::goniometric(&test_image(32, 32));
        check_sampling(&p, "goniometric");
        // equal-area pixels: the integral is 4π times the mean pixel
        let img = test_image(32, 32);
        let mean: f32 = img
            .pixels
            .iter()
            .map(|c| crate::math::mean(*c))
            .sum::<f32>()
            / 1024.0;
        assert!((p.integral().x - 4.0 * PI * mean).abs() < 1e-3 * p.integral().x);
    }

    #[test]
    fn projection_sampling_matches_its_density() {
        for (w, h, fov) in [(40, 24, 60.0), (16, 30, 100.0)] {
            let p = Profile::projection(Arc::new(test_image(w, h)), fov);
            check_sampling(&p, "projection");
            // nothing behind the projector or outside its window
            assert_eq!(p.eval(-Vec3::Z), Vec3::ZERO);
            assert_eq!(p.eval(Vec3::new(1.0, 0.0, 1e-3)), Vec3::ZERO);
            // every sampled direction lies inside the bounding cone
            let mut rng = Pcg32::new(1, 5);
            for _ in 0..1000 {
                if let Some((d, _, _)) = p.sample(Vec2::new(rng.next_f32(), rng.next_f32())) {
                    assert!(d.z >= p.cos_cone() - 1e-5);
                }
            }
        }
    }

    #[test]
    fn projection_integral_is_the_solid_angle_for_a_white_image() {
        // a white image: ∫ I dω is the window's solid angle, 4 asin(sin a sin b) for a
        // rectangle of half-angles a, b
        let mut img = Image::new(64, 48);
        img.pixels.fill(Vec3::ONE);
        let p = Profile::projection(Arc::new(img), 70.0);
        let ProfileKind::Projection { half_w, half_h } = p.kind else {
            unreachable!()
        };
        let (a, b) = (half_w.atan(), half_h.atan());
        let omega = 4.0 * (a.sin() * b.sin()).asin();
        assert!(
            (p.integral().x - omega).abs() < 2e-3 * omega,
            "{} vs {omega}",
            p.integral().x
        );
    }

    #[test]
    fn projection_puts_the_image_top_up() {
        // the top row lights +y, the left column −x
        let mut img = Image::new(8, 8);
        img.set(0, 0, Vec3::new(5.0, 0.0, 0.0));
        let p = Profile::projection(Arc::new(img), 90.0);
        assert_eq!(p.eval(Vec3::new(-0.95, 0.95, 1.0)).x, 5.0);
        assert_eq!(p.eval(Vec3::new(0.95, -0.95, 1.0)).x, 0.0);
    }
}
