//! The film: a render's image and its named AOV planes (`error.Y`, `cut.Y`, …) with the
//! metadata that describes them, and the one place where passes are averaged.
//!
//! A render adds each complete pass ([`PassImage`]) to an [`Accumulator`], which keeps the
//! running sums in double precision and, per pixel, the sum of squared luminances: the
//! mean of the passes is the image, and their spread gives `error.Y`, the standard error
//! of the mean (with two or more passes). Planes are row-major, one value per pixel.

use crate::image::{Image, ImageError};
use crate::math::{luminance, Rgb};
use crate::stats::RayStats;
use glam::DVec3;
use std::path::Path;

/// One named single-channel plane of a film, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Aov {
    pub name: String,
    pub data: Vec<f32>,
}

/// A finished render: the image (`rgb`), its AOV planes and metadata.
#[derive(Clone, Debug)]
pub struct Film {
    /// Linear radiance, averaged over the passes.
    pub rgb: Image,
    /// Extra planes: `error.Y` (standard error of the pixel's luminance over the passes,
    /// with two or more), `cut.Y` (lights, clusters or pairs each gather point evaluated,
    /// many-light methods), …
    pub aovs: Vec<Aov>,
    /// Name–value pairs describing the render (scene, integrator, samples, seed, seconds,
    /// renderer), written into the EXR header.
    pub metadata: Vec<(String, String)>,
    /// Samples (or gather points) per pixel over the passes averaged.
    pub spp: u32,
    /// Passes averaged into the image.
    pub passes: u32,
    pub seconds: f64,
    pub stats: RayStats,
    /// The render was cancelled. The image is then the mean of the passes that completed;
    /// where none did, the first pass's finished tiles with the others black.
    pub cancelled: bool,
}

impl Film {
    /// The AOV plane named `name` (`error.Y`, `cut.Y`…; the image itself is [`Film::rgb`]).
    pub fn aov(&self, name: &str) -> Option<&[f32]> {
        self.aovs
            .iter()
            .find(|a| a.name == name)
            .map(|a| a.data.as_slice())
    }

    /// Every plane's name, `rgb` first.
    pub fn plane_names(&self) -> Vec<&str> {
        std::iter::once("rgb")
            .chain(self.aovs.iter().map(|a| a.name.as_str()))
            .collect()
    }

    /// The value of metadata entry `key`.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// Writes the image, its planes and metadata as float32 EXR (atomically: a temporary
    /// file renamed into place).
    pub fn write_exr(&self, path: &Path) -> Result<(), ImageError> {
        let planes: Vec<(String, Vec<f32>)> = self
            .aovs
            .iter()
            .map(|a| (a.name.clone(), a.data.clone()))
            .collect();
        self.rgb.write_exr(path, &self.metadata, &planes)
    }

    /// Writes the image as 8-bit sRGB PNG at `exposure` stops (atomically).
    pub fn write_png(&self, path: &Path, exposure: f32) -> Result<(), ImageError> {
        self.rgb.write_png(path, exposure)
    }
}

/// One pass's image and, for the many-light methods, its `cut.Y` plane.
pub struct PassImage {
    pub image: Image,
    pub cut: Option<Vec<f32>>,
    pub stats: RayStats,
    /// Whether every tile was rendered (false: cancelled part way).
    pub complete: bool,
}

/// Averages passes: sums in double precision, and the squared luminances for `error.Y`.
pub struct Accumulator {
    width: usize,
    height: usize,
    sum: Vec<DVec3>,
    sum_lum2: Vec<f64>,
    cut_sum: Option<Vec<f32>>,
    passes: u32,
    /// A pass that did not complete (kept only while no pass has).
    partial: Option<PassImage>,
    pub stats: RayStats,
}

impl Accumulator {
    pub fn new(width: usize, height: usize) -> Accumulator {
        Accumulator {
            width,
            height,
            sum: vec![DVec3::ZERO; width * height],
            sum_lum2: vec![0.0; width * height],
            cut_sum: None,
            passes: 0,
            partial: None,
            stats: RayStats::default(),
        }
    }

    /// Complete passes added so far.
    pub fn passes(&self) -> u32 {
        self.passes
    }

    /// Adds a pass; an incomplete one (cancelled) is kept aside, and used only if no
    /// pass completes.
    pub fn add(&mut self, pass: PassImage) {
        self.stats.add(&pass.stats);
        if !pass.complete {
            if self.passes == 0 {
                self.partial = Some(pass);
            }
            return;
        }
        for (i, p) in pass.image.pixels.iter().enumerate() {
            self.sum[i] += p.as_dvec3();
            let lum = luminance(*p) as f64;
            self.sum_lum2[i] += lum * lum;
        }
        if let Some(cut) = pass.cut {
            let acc = self
                .cut_sum
                .get_or_insert_with(|| vec![0.0; self.width * self.height]);
            for (a, c) in acc.iter_mut().zip(cut) {
                *a += c;
            }
        }
        self.passes += 1;
    }

    /// The mean image and its planes: `error.Y` where `error` asks for it (the standard
    /// error of the mean over two or more passes, zero with one), `cut.Y` where the passes
    /// had one (their mean).
    pub fn finish(self, error: bool) -> (Image, Vec<Aov>) {
        let (w, h) = (self.width, self.height);
        if self.passes == 0 {
            if let Some(p) = self.partial {
                let mut aovs = Vec::new();
                if error {
                    aovs.push(Aov {
                        name: "error.Y".into(),
                        data: vec![0.0; w * h],
                    });
                }
                if let Some(cut) = p.cut {
                    aovs.push(Aov {
                        name: "cut.Y".into(),
                        data: cut,
                    });
                }
                return (p.image, aovs);
            }
        }
        let np = self.passes.max(1) as f64;
        let mut image = Image::new(w, h);
        let mut err = vec![0f32; w * h];
        for (i, e) in err.iter_mut().enumerate() {
            let m = self.sum[i] / np;
            image.pixels[i] = m.as_vec3();
            if self.passes > 1 {
                let ml = luminance(m.as_vec3()) as f64;
                let var = (self.sum_lum2[i] / np - ml * ml).max(0.0) * np / (np - 1.0);
                *e = (var / np).sqrt() as f32; // standard error of the mean
            }
        }
        let mut aovs = Vec::new();
        if error {
            aovs.push(Aov {
                name: "error.Y".into(),
                data: err,
            });
        }
        if let Some(cut) = self.cut_sum {
            aovs.push(Aov {
                name: "cut.Y".into(),
                data: cut.iter().map(|c| c / np as f32).collect(),
            });
        }
        (image, aovs)
    }
}

/// The mean of an image's pixels by luminance (for reports).
pub fn mean_luminance(pixels: &[Rgb]) -> f64 {
    pixels.iter().map(|p| luminance(*p) as f64).sum::<f64>() / pixels.len().max(1) as f64
}
