//! Textures: constants, bitmaps (bilinear or nearest, repeat/clamp/mirror wrap, a 2D affine
//! uv transform) and checkerboards. Colour bitmaps are stored linear; 8-bit files are
//! sRGB-decoded on load unless marked raw (Mitsuba's `raw`, glTF's non-colour maps).

use crate::image::Image;
use crate::math::Rgb;
use glam::{Affine2, Vec2, Vec3};
use std::sync::Arc;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wrap {
    Repeat,
    Mirror,
    Clamp,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Filter {
    Bilinear,
    Nearest,
}

#[derive(Clone, Debug)]
pub enum Texture {
    Constant(Rgb),
    Bitmap {
        image: Arc<Image>,
        to_uv: Affine2,
        wrap: Wrap,
        filter: Filter,
        /// Multiplier applied to the looked-up value (glTF factors, pbrt `scale`).
        scale: Rgb,
        /// Mean of the image times `scale` (for sampling weights).
        mean: Rgb,
    },
    Checkerboard {
        a: Rgb,
        b: Rgb,
        to_uv: Affine2,
    },
}

impl Default for Texture {
    fn default() -> Self {
        Texture::Constant(Vec3::splat(0.5))
    }
}

#[inline]
fn wrap_coord(i: i64, n: usize, wrap: Wrap) -> usize {
    let n = n as i64;
    match wrap {
        Wrap::Repeat => i.rem_euclid(n) as usize,
        Wrap::Clamp => i.clamp(0, n - 1) as usize,
        Wrap::Mirror => {
            let p = i.rem_euclid(2 * n);
            (if p >= n { 2 * n - 1 - p } else { p }) as usize
        }
    }
}

/// The four texels a bilinear lookup at `st` (after the uv transform) blends — columns
/// xa, xb and rows ya, yb, wrapped — and its weights (tx, ty) towards xb and yb. None where
/// `st` is not finite.
#[inline(always)]
fn bilinear_taps(image: &Image, st: Vec2, wrap: Wrap) -> Option<([usize; 4], f32, f32)> {
    let (w, h) = (image.width, image.height);
    let (fx, fy) = (st.x * w as f32 - 0.5, st.y * h as f32 - 0.5);
    if !fx.is_finite() || !fy.is_finite() {
        return None;
    }
    let (x0, y0) = (fx.floor(), fy.floor());
    let (tx, ty) = (fx - x0, fy - y0);
    let (x0, y0) = (x0 as i64, y0 as i64);
    let (xa, xb) = (wrap_coord(x0, w, wrap), wrap_coord(x0 + 1, w, wrap));
    let (ya, yb) = (wrap_coord(y0, h, wrap), wrap_coord(y0 + 1, h, wrap));
    Some(([xa, xb, ya, yb], tx, ty))
}

impl Texture {
    pub fn constant(v: f32) -> Texture {
        Texture::Constant(Vec3::splat(v))
    }

    pub fn bitmap(image: Arc<Image>) -> Texture {
        let mean = image.mean();
        Texture::Bitmap {
            image,
            to_uv: Affine2::IDENTITY,
            wrap: Wrap::Repeat,
            filter: Filter::Bilinear,
            scale: Vec3::ONE,
            mean,
        }
    }

    pub fn is_constant(&self) -> bool {
        matches!(self, Texture::Constant(_))
    }

    /// Value at texture coordinates `uv` (v pointing down the image, row 0 at v = 0).
    ///
    /// A constant is read inline; the lookups are a call (every BSDF evaluates its textures
    /// at every hit, and most are constants).
    #[inline(always)]
    pub fn eval(&self, uv: Vec2) -> Rgb {
        match self {
            Texture::Constant(c) => *c,
            _ => self.eval_varying(uv),
        }
    }

    /// [`Texture::eval`] clamped to [0, 1] (reflectances), in a 4-wide vector: clamped as
    /// glam's `Vec3`, the value went through a stack slot whose 8-byte reload straddled two
    /// stores and waited for them (a failed store-to-load forwarding at every hit).
    #[inline(always)]
    pub fn eval_unit(&self, uv: Vec2) -> Rgb {
        glam::Vec3A::from(self.eval(uv))
            .clamp(glam::Vec3A::ZERO, glam::Vec3A::ONE)
            .into()
    }

    #[inline(never)]
    fn eval_varying(&self, uv: Vec2) -> Rgb {
        match self {
            Texture::Constant(c) => *c,
            Texture::Bitmap {
                image,
                to_uv,
                wrap,
                filter,
                scale,
                ..
            } => {
                let uv = to_uv.transform_point2(uv);
                let (w, h) = (image.width, image.height);
                let v = match filter {
                    Filter::Nearest => {
                        let x = wrap_coord((uv.x * w as f32).floor() as i64, w, *wrap);
                        let y = wrap_coord((uv.y * h as f32).floor() as i64, h, *wrap);
                        image.get(x, y)
                    }
                    Filter::Bilinear => {
                        let Some(([xa, xb, ya, yb], tx, ty)) = bilinear_taps(image, uv, *wrap)
                        else {
                            return Vec3::ZERO;
                        };
                        let top = image.get(xa, ya) * (1.0 - tx) + image.get(xb, ya) * tx;
                        let bot = image.get(xa, yb) * (1.0 - tx) + image.get(xb, yb) * tx;
                        top * (1.0 - ty) + bot * ty
                    }
                };
                v * *scale
            }
            Texture::Checkerboard { a, b, to_uv } => {
                let uv = to_uv.transform_point2(uv);
                let (x, y) = (uv.x - uv.x.floor(), uv.y - uv.y.floor());
                if (x > 0.5) == (y > 0.5) {
                    *a
                } else {
                    *b
                }
            }
        }
    }

    /// Scalar value (the first channel: roughness maps, masks).
    #[inline]
    pub fn eval_f(&self, uv: Vec2) -> f32 {
        self.eval(uv).x
    }

    /// Gradient in uv of the value's luminance (Rec. 709 weights, as Mitsuba's `eval_1`
    /// of a colour texture): the bilinear interpolant's exact derivative, through the uv
    /// transform. Zero for constants, checkerboards and nearest filtering.
    pub fn luminance_grad(&self, uv: Vec2) -> Vec2 {
        let Texture::Bitmap {
            image,
            to_uv,
            wrap,
            filter: Filter::Bilinear,
            scale,
            ..
        } = self
        else {
            return Vec2::ZERO;
        };
        let lum = |c: Rgb| crate::math::luminance(c * *scale);
        let (w, h) = (image.width, image.height);
        let st = to_uv.transform_point2(uv);
        let Some(([xa, xb, ya, yb], tx, ty)) = bilinear_taps(image, st, *wrap) else {
            return Vec2::ZERO;
        };
        let (c00, c10) = (lum(image.get(xa, ya)), lum(image.get(xb, ya)));
        let (c01, c11) = (lum(image.get(xa, yb)), lum(image.get(xb, yb)));
        let ds = ((c10 - c00) * (1.0 - ty) + (c11 - c01) * ty) * w as f32;
        let dt = ((c01 * (1.0 - tx) + c11 * tx) - (c00 * (1.0 - tx) + c10 * tx)) * h as f32;
        // chain rule through st = M uv + b: ∇uv = Mᵀ ∇st
        to_uv.matrix2.transpose() * Vec2::new(ds, dt)
    }

    /// Mean value over the texture domain.
    pub fn mean(&self) -> Rgb {
        match self {
            Texture::Constant(c) => *c,
            Texture::Bitmap { mean, scale, .. } => *mean * *scale,
            Texture::Checkerboard { a, b, .. } => 0.5 * (*a + *b),
        }
    }

    /// Largest value any lookup can return (for lightcuts' material bounds).
    pub fn max_value(&self) -> Rgb {
        match self {
            Texture::Constant(c) => *c,
            Texture::Bitmap { image, scale, .. } => {
                image.pixels.iter().fold(Vec3::ZERO, |m, p| m.max(*p)) * *scale
            }
            Texture::Checkerboard { a, b, .. } => a.max(*b),
        }
    }

    /// Returns the same texture with its values multiplied by `s`.
    pub fn scaled(self, s: Rgb) -> Texture {
        match self {
            Texture::Constant(c) => Texture::Constant(c * s),
            Texture::Bitmap {
                image,
                to_uv,
                wrap,
                filter,
                scale,
                mean,
            } => Texture::Bitmap {
                image,
                to_uv,
                wrap,
                filter,
                scale: scale * s,
                mean,
            },
            Texture::Checkerboard { a, b, to_uv } => Texture::Checkerboard {
                a: a * s,
                b: b * s,
                to_uv,
            },
        }
    }

    /// The texture with `f` applied to every value it can return (a bitmap is baked into
    /// a new image, its scale included).
    pub fn mapped(&self, f: impl Fn(Rgb) -> Rgb) -> Texture {
        match self {
            Texture::Constant(c) => Texture::Constant(f(*c)),
            Texture::Bitmap {
                image,
                to_uv,
                wrap,
                filter,
                scale,
                ..
            } => {
                let mut img = (**image).clone();
                for px in &mut img.pixels {
                    *px = f(*px * *scale);
                }
                Texture::Bitmap {
                    mean: img.mean(),
                    image: Arc::new(img),
                    to_uv: *to_uv,
                    wrap: *wrap,
                    filter: *filter,
                    scale: Vec3::ONE,
                }
            }
            Texture::Checkerboard { a, b, to_uv } => Texture::Checkerboard {
                a: f(*a),
                b: f(*b),
                to_uv: *to_uv,
            },
        }
    }

    pub fn memory_bytes(&self) -> usize {
        match self {
            Texture::Bitmap { image, .. } => image.pixels.len() * 12,
            _ => 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_interpolates_and_wraps() {
        let mut img = Image::new(2, 1);
        img.pixels = vec![Vec3::ZERO, Vec3::ONE];
        let t = Texture::bitmap(Arc::new(img));
        assert!((t.eval(Vec2::new(0.25, 0.5)).x - 0.0).abs() < 1e-6);
        assert!((t.eval(Vec2::new(0.75, 0.5)).x - 1.0).abs() < 1e-6);
        assert!((t.eval(Vec2::new(0.5, 0.5)).x - 0.5).abs() < 1e-6);
        // repeat: u = 1.25 is u = 0.25
        assert!((t.eval(Vec2::new(1.25, 0.5)).x - 0.0).abs() < 1e-6);
        assert!(t.eval(Vec2::new(f32::NAN, 0.0)).is_finite());
    }

    #[test]
    fn checkerboard_alternates() {
        let t = Texture::Checkerboard {
            a: Vec3::ONE,
            b: Vec3::ZERO,
            to_uv: Affine2::from_scale(Vec2::splat(2.0)),
        };
        assert_eq!(
            t.eval(Vec2::new(0.1, 0.1)),
            Vec3::ZERO.max(t.eval(Vec2::new(0.1, 0.1)))
        );
        assert_ne!(t.eval(Vec2::new(0.1, 0.1)), t.eval(Vec2::new(0.35, 0.1)));
        assert_eq!(t.mean(), Vec3::splat(0.5));
    }
}
