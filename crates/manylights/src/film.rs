//! The film: a render's image and its named AOV planes (`error.Y`, `cut.Y`, …) with the
//! metadata that describes them, and the one place where passes are averaged.
//!
//! A render adds each complete pass ([`PassImage`]) to an [`Accumulator`] with a weight
//! (its samples per pixel: the last pass of a time budget may have fewer), which keeps the
//! weighted sums in double precision and, per pixel, the weighted sum of squared
//! luminances: the weighted mean of the passes is the image, and their spread gives
//! `error.Y`, the standard error of that mean (with two or more passes), and the film's
//! predicted relMSE. Planes are row-major, one value per pixel.

use crate::image::{Image, ImageError};
use crate::math::luminance;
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
    /// The image's relMSE predicted from the spread of its passes (the mean over pixels of
    /// error.Y² / (Y² + 0.01), `compare`'s definition on luminance); None with one pass.
    pub predicted_rel_mse: Option<f64>,
    /// What the user should know about how the render went (a time budget too short for
    /// one pass…), one sentence each.
    pub notes: Vec<String>,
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
    /// Σ of the passes' weights.
    weight: f64,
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
            weight: 0.0,
            partial: None,
            stats: RayStats::default(),
        }
    }

    /// Complete passes added so far.
    pub fn passes(&self) -> u32 {
        self.passes
    }

    /// The mean of the complete passes so far (black before the first): a progressive
    /// render's preview.
    pub fn mean(&self) -> Image {
        let mut image = Image::new(self.width, self.height);
        if self.weight > 0.0 {
            for (p, s) in image.pixels.iter_mut().zip(&self.sum) {
                *p = (*s / self.weight).as_vec3();
            }
        }
        image
    }

    /// Adds a pass with weight `weight` (its samples per pixel, relative to the others');
    /// an incomplete one (cancelled) is kept aside, and used only if no pass completes.
    pub fn add(&mut self, pass: PassImage, weight: f64) {
        self.stats.add(&pass.stats);
        if !pass.complete {
            if self.passes == 0 {
                self.partial = Some(pass);
            }
            return;
        }
        for (i, p) in pass.image.pixels.iter().enumerate() {
            self.sum[i] += p.as_dvec3() * weight;
            let lum = luminance(*p) as f64;
            self.sum_lum2[i] += weight * lum * lum;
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
        self.weight += weight;
    }

    /// The mean image and its planes: `error.Y` where `error` asks for it (the standard
    /// error of the mean over two or more passes, zero with one), `cut.Y` where the passes
    /// had one (their mean); and the predicted relMSE (two or more passes).
    pub fn finish(self, error: bool) -> (Image, Vec<Aov>, Option<f64>) {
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
                return (p.image, aovs, None);
            }
        }
        let np = self.passes.max(1) as f64;
        let sw = if self.weight > 0.0 { self.weight } else { 1.0 };
        let mut image = Image::new(w, h);
        let mut err = vec![0f32; w * h];
        let mut rel = 0f64;
        for (i, e) in err.iter_mut().enumerate() {
            let m = self.sum[i] / sw;
            image.pixels[i] = m.as_vec3();
            if self.passes > 1 {
                // passes weighted by their samples (inverse variance): the mean's variance
                // is Σ w (x − m)² / ((n − 1) Σ w), the usual estimate for equal weights
                let ml = luminance(m.as_vec3()) as f64;
                let var = (self.sum_lum2[i] / sw - ml * ml).max(0.0) * np / (np - 1.0);
                let se2 = var / np;
                *e = se2.sqrt() as f32; // standard error of the mean
                rel += se2 / (ml * ml + 0.01);
            }
        }
        let predicted = (self.passes > 1).then(|| rel / (w * h).max(1) as f64);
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
        (image, aovs, predicted)
    }
}
