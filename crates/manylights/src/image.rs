//! Floating-point RGB images: reading (EXR, HDR, PNG, JPEG, …), writing EXR (float32 with
//! metadata and extra channels) and PNG (sRGB), always atomically, and image statistics
//! (relMSE, RMSE, MAE) with false-colour error maps.

use crate::math::Rgb;
use glam::Vec3;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    #[error("{path}: cannot read image: {reason}")]
    Read { path: PathBuf, reason: String },
    #[error("{path}: cannot write image: {reason}")]
    Write { path: PathBuf, reason: String },
    #[error("images differ in size: {a_w}x{a_h} vs {b_w}x{b_h}")]
    SizeMismatch {
        a_w: usize,
        a_h: usize,
        b_w: usize,
        b_h: usize,
    },
}

/// Linear RGB image, rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<Rgb>,
}

/// Upper bound on pixels of any image read or rendered (1 gigapixel); larger is refused.
pub const MAX_PIXELS: usize = 1 << 30;

impl Image {
    pub fn new(width: usize, height: usize) -> Image {
        Image {
            width,
            height,
            pixels: vec![Vec3::ZERO; width * height],
        }
    }

    #[inline]
    pub fn get(&self, x: usize, y: usize) -> Rgb {
        self.pixels[y * self.width + x]
    }

    #[inline]
    pub fn set(&mut self, x: usize, y: usize, c: Rgb) {
        self.pixels[y * self.width + x] = c;
    }

    pub fn mean(&self) -> Rgb {
        let mut s = glam::DVec3::ZERO;
        for p in &self.pixels {
            s += p.as_dvec3();
        }
        (s / self.pixels.len().max(1) as f64).as_vec3()
    }

    pub fn count_non_finite(&self) -> usize {
        self.pixels.iter().filter(|p| !p.is_finite()).count()
    }

    /// Reads an image. 8-bit formats are sRGB-decoded unless `raw`; EXR and HDR are linear.
    pub fn read(path: &Path, raw: bool) -> Result<Image, ImageError> {
        let err = |reason: String| ImageError::Read {
            path: path.to_path_buf(),
            reason,
        };
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        if !path.exists() {
            return Err(err("file not found".into()));
        }
        if ext == "exr" {
            let img = exr::prelude::read_first_rgba_layer_from_file(
                path,
                |res, _| {
                    if res.width() * res.height() > MAX_PIXELS {
                        Image::new(0, 0)
                    } else {
                        Image::new(res.width(), res.height())
                    }
                },
                |img: &mut Image, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                    if img.width > 0 {
                        img.pixels[pos.y() * img.width + pos.x()] = Vec3::new(r, g, b);
                    }
                },
            )
            .map_err(|e| err(e.to_string()))?;
            let img = img.layer_data.channel_data.pixels;
            if img.width == 0 {
                return Err(err("image too large".into()));
            }
            return Ok(img);
        }
        let reader = image::ImageReader::open(path)
            .map_err(|e| err(e.to_string()))?
            .with_guessed_format()
            .map_err(|e| err(e.to_string()))?;
        Image::decode_with(reader, raw).map_err(err)
    }

    /// Decodes an encoded image (PNG, JPEG, HDR, …) held in memory, as [`Image::read`]
    /// does a file; `name` says where the bytes came from, for the error.
    pub fn decode(bytes: &[u8], raw: bool, name: &Path) -> Result<Image, ImageError> {
        let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| ImageError::Read {
                path: name.to_path_buf(),
                reason: e.to_string(),
            })?;
        Image::decode_with(reader, raw).map_err(|reason| ImageError::Read {
            path: name.to_path_buf(),
            reason,
        })
    }

    /// The alpha channel of an encoded 8/16-bit or float image (PNG, …), linear, in all
    /// three channels; `None` when the image has no alpha channel.
    pub fn decode_alpha(bytes: &[u8], name: &Path) -> Result<Option<Image>, ImageError> {
        let err = |reason: String| ImageError::Read {
            path: name.to_path_buf(),
            reason,
        };
        let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| err(e.to_string()))?;
        Image::alpha_with(reader).map_err(err)
    }

    /// [`Image::decode_alpha`] of a file (EXR: `None`, its alpha is not read).
    pub fn read_alpha(path: &Path) -> Result<Option<Image>, ImageError> {
        let err = |reason: String| ImageError::Read {
            path: path.to_path_buf(),
            reason,
        };
        if !path.exists() {
            return Err(err("file not found".into()));
        }
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        if ext.eq_ignore_ascii_case("exr") {
            return Ok(None);
        }
        let reader = image::ImageReader::open(path)
            .map_err(|e| err(e.to_string()))?
            .with_guessed_format()
            .map_err(|e| err(e.to_string()))?;
        Image::alpha_with(reader).map_err(err)
    }

    fn alpha_with<R: std::io::BufRead + std::io::Seek>(
        mut reader: image::ImageReader<R>,
    ) -> Result<Option<Image>, String> {
        let mut limits = image::Limits::default();
        limits.max_alloc = Some(8 << 30);
        reader.limits(limits);
        let dynimg = reader.decode().map_err(|e| e.to_string())?;
        let (w, h) = (dynimg.width() as usize, dynimg.height() as usize);
        if w * h > MAX_PIXELS || w == 0 || h == 0 {
            return Err(format!("unsupported size {w}x{h}"));
        }
        if !dynimg.color().has_alpha() {
            return Ok(None);
        }
        let rgba = dynimg.to_rgba32f();
        let mut out = Image::new(w, h);
        for (o, p) in out.pixels.iter_mut().zip(rgba.pixels()) {
            *o = Vec3::splat(p[3]);
        }
        Ok(Some(out))
    }

    fn decode_with<R: std::io::BufRead + std::io::Seek>(
        mut reader: image::ImageReader<R>,
        raw: bool,
    ) -> Result<Image, String> {
        let mut limits = image::Limits::default();
        limits.max_alloc = Some(8 << 30);
        reader.limits(limits);
        let dynimg = reader.decode().map_err(|e| e.to_string())?;
        let (w, h) = (dynimg.width() as usize, dynimg.height() as usize);
        if w * h > MAX_PIXELS || w == 0 || h == 0 {
            return Err(format!("unsupported size {w}x{h}"));
        }
        let linear_source = matches!(
            dynimg,
            image::DynamicImage::ImageRgb32F(_) | image::DynamicImage::ImageRgba32F(_)
        );
        let rgb = dynimg.to_rgb32f();
        let mut out = Image::new(w, h);
        for (i, p) in rgb.pixels().enumerate() {
            let c = Vec3::new(p[0], p[1], p[2]);
            out.pixels[i] = if raw || linear_source {
                c
            } else {
                srgb_to_linear(c)
            };
        }
        Ok(out)
    }

    /// Writes float32 RGB EXR with string metadata and extra single-channel layers
    /// (named e.g. `cut.Y`), atomically.
    pub fn write_exr(
        &self,
        path: &Path,
        metadata: &[(String, String)],
        extra: &[(String, Vec<f32>)],
    ) -> Result<(), ImageError> {
        use exr::prelude::*;
        let err = |reason: String| ImageError::Write {
            path: path.to_path_buf(),
            reason,
        };
        let size = (self.width.max(1), self.height.max(1));
        let n = size.0 * size.1;
        let chan = |f: &dyn Fn(&Rgb) -> f32| -> Vec<f32> {
            let mut v: Vec<f32> = self.pixels.iter().map(f).collect();
            v.resize(n, 0.0);
            v
        };
        let mut channels: smallvec_like::Channels = vec![
            AnyChannel::new("R", FlatSamples::F32(chan(&|p| p.x))),
            AnyChannel::new("G", FlatSamples::F32(chan(&|p| p.y))),
            AnyChannel::new("B", FlatSamples::F32(chan(&|p| p.z))),
        ];
        for (name, data) in extra {
            let mut d = data.clone();
            d.resize(n, 0.0);
            channels.push(AnyChannel::new(name.as_str(), FlatSamples::F32(d)));
        }
        let mut attrs = LayerAttributes::named("");
        for (k, v) in metadata {
            attrs.other.insert(
                Text::from(k.as_str()),
                AttributeValue::Text(Text::from(v.as_str())),
            );
        }
        attrs.software_name = Some(Text::from("manylights"));
        let layer = Layer::new(
            size,
            attrs,
            Encoding::SMALL_LOSSLESS,
            AnyChannels::sort(channels.into_iter().collect()),
        );
        let image = exr::image::Image::from_layer(layer);
        atomic_write(path, |tmp| {
            image.write().to_file(tmp).map_err(|e| e.to_string())
        })
        .map_err(err)
    }

    /// The image as 8-bit sRGB after scaling by 2^exposure (clamped).
    fn to_srgb8(&self, exposure: f32) -> image::RgbImage {
        let scale = 2f32.powf(exposure);
        let mut buf = image::RgbImage::new(self.width as u32, self.height as u32);
        for (i, p) in buf.pixels_mut().enumerate() {
            let c = linear_to_srgb(self.pixels[i] * scale);
            *p = image::Rgb([to_u8(c.x), to_u8(c.y), to_u8(c.z)]);
        }
        buf
    }

    /// The bytes of an 8-bit sRGB PNG of the image at `exposure` stops (for a notebook's
    /// inline display or an HTTP response).
    pub fn encode_png(&self, exposure: f32) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        // writing into memory cannot fail for an RGB8 image
        let _ = self
            .to_srgb8(exposure)
            .write_to(&mut out, image::ImageFormat::Png);
        out.into_inner()
    }

    /// Writes an 8-bit sRGB PNG after scaling by 2^exposure (clamped), atomically.
    pub fn write_png(&self, path: &Path, exposure: f32) -> Result<(), ImageError> {
        let buf = self.to_srgb8(exposure);
        atomic_write(path, |tmp| {
            buf.save_with_format(tmp, image::ImageFormat::Png)
                .map_err(|e| e.to_string())
        })
        .map_err(|reason| ImageError::Write {
            path: path.to_path_buf(),
            reason,
        })
    }

    /// Box-filtered downsampling by an integer factor.
    pub fn downsample(&self, factor: usize) -> Image {
        let f = factor.max(1);
        let (w, h) = (self.width / f, self.height / f);
        let mut out = Image::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let mut s = Vec3::ZERO;
                for dy in 0..f {
                    for dx in 0..f {
                        s += self.get(x * f + dx, y * f + dy);
                    }
                }
                out.set(x, y, s / (f * f) as f32);
            }
        }
        out
    }
}

mod smallvec_like {
    pub type Channels = Vec<exr::prelude::AnyChannel<exr::prelude::FlatSamples>>;
}

#[inline]
fn to_u8(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

#[inline]
pub fn srgb_to_linear(c: Rgb) -> Rgb {
    let f = |v: f32| {
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    };
    Vec3::new(f(c.x), f(c.y), f(c.z))
}

#[inline]
pub fn linear_to_srgb(c: Rgb) -> Rgb {
    let f = |v: f32| {
        if !(v > 0.0) {
            0.0
        } else if v <= 0.0031308 {
            12.92 * v
        } else {
            1.055 * v.powf(1.0 / 2.4) - 0.055
        }
    };
    Vec3::new(f(c.x), f(c.y), f(c.z))
}

/// Writes through a temporary file in the same directory and renames it into place, so an
/// interrupted write never leaves a truncated file under the final name.
pub fn atomic_write(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), String> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(format!("directory {} does not exist", dir.display()));
    }
    let name = path
        .file_name()
        .ok_or_else(|| "not a file path".to_string())?
        .to_string_lossy()
        .to_string();
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_string())
        .unwrap_or_default();
    // keep the extension last so format detection by name still works
    let tmp = dir.join(format!(".{name}.{}.tmp.{ext}", std::process::id()));
    if let Err(e) = write(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        e.to_string()
    })
}

/// Error statistics of `img` against `reference`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorStats {
    /// Mean over pixels and channels of (x − r)² / (r² + 0.01) (the anchors' definition).
    pub rel_mse: f64,
    pub rmse: f64,
    pub mae: f64,
    /// Per-channel image means of `img` relative to `reference` (1 = equal).
    pub mean_ratio: [f64; 3],
}

/// A pixel's relative squared error against a reference, summed over its channels:
/// Σ_c (x_c − r_c)² / (r_c² + 0.01) — the anchors' relMSE term (the 0.01 keeps dark pixels
/// from dominating).
#[inline]
pub fn rel_se(x: Rgb, r: Rgb) -> f64 {
    let (x, r) = (x.as_dvec3(), r.as_dvec3());
    (0..3)
        .map(|c| {
            let d = x[c] - r[c];
            d * d / (r[c] * r[c] + 0.01)
        })
        .sum()
}

/// relMSE of `a` against `b` over the pixels `pick` keeps (mean over them and their
/// channels of [`rel_se`]).
pub fn rel_mse_where(a: &[Rgb], b: &[Rgb], pick: impl Fn(usize) -> bool) -> f64 {
    let (mut e, mut n) = (0f64, 0usize);
    for (i, (x, r)) in a.iter().zip(b).enumerate() {
        if pick(i) {
            e += rel_se(*x, *r);
            n += 3;
        }
    }
    e / n.max(1) as f64
}

pub fn compare(img: &Image, reference: &Image) -> Result<ErrorStats, ImageError> {
    if img.width != reference.width || img.height != reference.height {
        return Err(ImageError::SizeMismatch {
            a_w: img.width,
            a_h: img.height,
            b_w: reference.width,
            b_h: reference.height,
        });
    }
    let (mut rel, mut se, mut ae) = (0.0f64, 0.0f64, 0.0f64);
    let (mut sa, mut sb) = (glam::DVec3::ZERO, glam::DVec3::ZERO);
    for (a, b) in img.pixels.iter().zip(&reference.pixels) {
        rel += rel_se(*a, *b);
        let (a, b) = (a.as_dvec3(), b.as_dvec3());
        sa += a;
        sb += b;
        for c in 0..3 {
            let d = a[c] - b[c];
            se += d * d;
            ae += d.abs();
        }
    }
    let n = (img.pixels.len() * 3).max(1) as f64;
    Ok(ErrorStats {
        rel_mse: rel / n,
        rmse: (se / n).sqrt(),
        mae: ae / n,
        mean_ratio: [sa.x / sb.x, sa.y / sb.y, sa.z / sb.z],
    })
}

/// Per-pixel relative squared error, averaged over channels (for error maps).
pub fn rel_error_map(img: &Image, reference: &Image) -> Vec<f32> {
    img.pixels
        .iter()
        .zip(&reference.pixels)
        .map(|(a, b)| (rel_se(*a, *b) / 3.0) as f32)
        .collect()
}

/// False-colour image of scalar values on a log scale between `lo` and `hi`
/// (viridis-like ramp; below `lo` is dark blue, above `hi` yellow).
pub fn false_colour(values: &[f32], width: usize, height: usize, lo: f32, hi: f32) -> Image {
    let ramp = [
        Vec3::new(0.267, 0.005, 0.329),
        Vec3::new(0.229, 0.322, 0.546),
        Vec3::new(0.128, 0.567, 0.551),
        Vec3::new(0.369, 0.789, 0.383),
        Vec3::new(0.993, 0.906, 0.144),
    ];
    let (llo, lhi) = (lo.max(1e-30).ln(), hi.max(lo * 1.0001).ln());
    let mut img = Image::new(width, height);
    for (i, &v) in values.iter().enumerate().take(width * height) {
        let t = if v > 0.0 && v.is_finite() {
            ((v.ln() - llo) / (lhi - llo)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let x = t * (ramp.len() - 1) as f32;
        let k = (x as usize).min(ramp.len() - 2);
        let f = x - k as f32;
        // ramp is in display (sRGB) space: convert so that write_png shows it as designed
        img.pixels[i] = srgb_to_linear(ramp[k] * (1.0 - f) + ramp[k + 1] * f);
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exr_round_trip_and_atomic() {
        let dir = std::env::temp_dir().join(format!("ml-img-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut img = Image::new(7, 5);
        for (i, p) in img.pixels.iter_mut().enumerate() {
            *p = Vec3::new(i as f32, 0.5, 1e-3 * i as f32);
        }
        let path = dir.join("a.exr");
        img.write_exr(
            &path,
            &[("spp".into(), "4".into())],
            &[("cut.Y".into(), vec![1.0; 35])],
        )
        .unwrap();
        let back = Image::read(&path, false).unwrap();
        assert_eq!(back, img);
        // no temporary files left behind
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
            .collect();
        assert!(leftovers.is_empty());
        img.write_png(&dir.join("a.png"), 0.0).unwrap();
        let png = Image::read(&dir.join("a.png"), false).unwrap();
        assert_eq!(png.width, 7);
        let err = img
            .write_exr(Path::new("/nonexistent-dir/x.exr"), &[], &[])
            .unwrap_err();
        assert!(err.to_string().contains("nonexistent-dir"));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn srgb_round_trip() {
        for v in [0.0f32, 0.001, 0.2, 0.5, 1.0] {
            let c = srgb_to_linear(linear_to_srgb(Vec3::splat(v)));
            assert!((c.x - v).abs() < 1e-5);
        }
    }

    #[test]
    fn compare_statistics() {
        let mut a = Image::new(2, 1);
        let mut b = Image::new(2, 1);
        a.pixels = vec![Vec3::splat(1.0), Vec3::splat(0.0)];
        b.pixels = vec![Vec3::splat(0.5), Vec3::splat(0.0)];
        let s = compare(&a, &b).unwrap();
        assert!((s.mae - 0.25).abs() < 1e-9);
        assert!((s.rel_mse - 0.5 * 0.25 / 0.26).abs() < 1e-9);
        assert!(compare(&a, &Image::new(1, 1)).is_err());
    }
}
