//! Many-light rendering (instant radiosity, Keller 1997; course chapters 2–5) as one pass
//! that flows one way, repeated for independent light sets and averaged:
//!
//! ```text
//! virtual lights (vpl) ─┐
//! gather points (gather) ┴─► solve ──► + compensation ──► pass image ──► film
//! ```
//!
//! Per pass ([`pass`]): a fresh set of virtual lights is traced ([`pass_lights`]), every
//! pixel's gather points are traced (with what they see emitted and, optionally, direct
//! light from the emitters), a solver sums the matrix — a tile at a time, or the whole
//! image at once for the methods that need it — the clamped-away part is optionally
//! restored by path tracing (Kollig–Keller compensation), and the pass's image goes to the
//! film, which averages passes and keeps the spread between them as an error estimate.
//!
//! The options here are the typed settings of every many-light method: [`LightOptions`]
//! (how the columns are made and clamped, shared by all) and [`SolverOptions`] (how they
//! are summed, each method with its own options struct).

pub(crate) mod pass;

use crate::camera::Camera;
use crate::sampling::rng::hash3;
use crate::scene::Scene;
use crate::solve::matrix;
use crate::vpl::{
    self, knn, ClampSetting, DirectMode, GenerateSettings, VirtualLights, VslSamples,
};

/// How a many-light method makes and bounds its virtual lights (the instant-radiosity
/// options every method shares).
#[derive(Clone, Debug, PartialEq)]
pub struct LightOptions {
    /// Virtual lights per pass.
    pub vpls: usize,
    /// Independent light sets, averaged (the image converges as they grow).
    pub passes: u32,
    /// Direct light from virtual lights, or from the emitters themselves.
    pub direct: DirectMode,
    /// Light samples per gather point when direct light comes from the emitters.
    pub direct_samples: u32,
    pub clamp: ClampSetting,
    /// Restore what clamping removes by path tracing (Kollig & Keller 2004): unbiased.
    pub compensate: bool,
    /// Virtual spherical lights (Hašan et al. 2009): radius `vsl_scale` × the distance to
    /// the `vsl_k`-th nearest surface light.
    pub vsl: bool,
    pub vsl_k: usize,
    pub vsl_scale: f32,
    pub vsl_samples: VslSamples,
    /// Brute force splits the lights among a pixel's gather points (interleaved sampling):
    /// each sums 1/spp of them, so that a pixel sees every light once.
    pub interleave: bool,
    /// Camera samples per pixel for what the camera sees emit directly (see
    /// [`crate::gather::Gatherer::emission_spp`]).
    pub emission_spp: u32,
    /// Longest particle path; further limited by the scene's `max_depth`.
    pub max_bounces: u32,
    /// Keep particle lights by their image contribution (Georgiev & Slusallek 2010).
    pub rejection: Option<vpl::reject::Rejection>,
}

impl Default for LightOptions {
    fn default() -> Self {
        LightOptions {
            vpls: 10_000,
            passes: 1,
            direct: DirectMode::Vpl,
            direct_samples: 1,
            clamp: ClampSetting::Auto,
            compensate: false,
            vsl: false,
            vsl_k: 10,
            vsl_scale: 1.0,
            vsl_samples: VslSamples::default(),
            interleave: true,
            emission_spp: 64,
            max_bounces: 64,
            rejection: None,
        }
    }
}

/// Lightcuts' options (Walter et al. 2005).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightcutsOptions {
    /// Relative error threshold of a cut (Weber's law).
    pub error: f32,
    /// Largest cut (clusters per gather point).
    pub max_cut: usize,
    /// Full cuts every [`crate::solve::reconstruct::RECONSTRUCTION_SPACING`] pixels only,
    /// reconstruction cuts between them.
    pub reconstruct: bool,
}

impl Default for LightcutsOptions {
    fn default() -> Self {
        LightcutsOptions {
            error: 0.02,
            max_cut: 1000,
            reconstruct: false,
        }
    }
}

/// Stochastic lightcuts' options (Yuksel 2019).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlcOptions {
    pub error: f32,
    /// Largest cut. Stochastic lightcuts draw a light per cluster: cost grows with the cut,
    /// while the error is mostly the light set's. 10k lights, relMSE against the
    /// references: cbox 4 spp, cut ≤ 1000 (mean 304) 39.8 s 9.5e-4; 8 spp, cut ≤ 64:
    /// 21.7 s 8.9e-4. Interior 128×96, 16 spp: cut ≤ 1000, 21.0 s 7.6e-3; cut ≤ 64, 5.8 s
    /// 8.2e-3. Hence the default of 64.
    pub max_cut: usize,
}

impl Default for SlcOptions {
    fn default() -> Self {
        SlcOptions {
            error: 0.02,
            max_cut: 64,
        }
    }
}

/// Multidimensional lightcuts' options (Walter et al. 2006).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MdlcOptions {
    /// Relative error threshold of a pixel's cut; from 0.125 on, each final pair is shaded
    /// with up to four light representatives.
    pub error: f32,
    /// Largest light cut; a pixel's cut holds up to four times as many pairs.
    pub max_cut: usize,
}

impl Default for MdlcOptions {
    fn default() -> Self {
        MdlcOptions {
            error: 0.02,
            max_cut: 1000,
        }
    }
}

/// How the virtual lights are summed.
#[derive(Clone, Debug, PartialEq)]
pub enum SolverOptions {
    /// Every light with a shadow ray: the oracle.
    Brute,
    Lightcuts(LightcutsOptions),
    Stochastic(SlcOptions),
    Mdlc(MdlcOptions),
    /// A matrix method (row-column sampling, LightSlice, visibility clustering) over all of
    /// the image's gather points at once.
    Matrix(matrix::Settings),
}

impl SolverOptions {
    /// The integrator name this solver goes by (`ir` for brute force).
    pub fn name(&self) -> &'static str {
        match self {
            SolverOptions::Brute => "ir",
            SolverOptions::Lightcuts(_) => "lightcuts",
            SolverOptions::Stochastic(_) => "slc",
            SolverOptions::Mdlc(_) => "mdlc",
            SolverOptions::Matrix(m) => m.method.name(),
        }
    }
}

/// A many-light method: its virtual lights and how they are summed.
#[derive(Clone, Debug, PartialEq)]
pub struct ManyLightOptions {
    pub lights: LightOptions,
    pub solver: SolverOptions,
}

/// Per-render figures of a many-light method, for reports and the CLI's summary.
#[derive(Clone, Debug, Default)]
pub struct ManyLightReport {
    pub vpls_per_pass: Vec<usize>,
    pub clamp_bound: f32,
    /// Image-mean radiance the clamp removed, before compensation, over the image mean.
    pub clamped_fraction: f64,
    pub generate_seconds: f64,
    pub paths_per_pass: Vec<u64>,
    /// VPL rejection: particle lights considered and kept, over all passes (0 without it).
    pub candidates: u64,
    pub kept: u64,
    pub light_bytes: usize,
    /// Lights (or clusters) each gather point evaluated: mean and largest pixel mean.
    pub mean_cut: f64,
    pub max_cut: f32,
    pub tree_seconds: f64,
    pub tree_bytes: usize,
    /// Matrix methods: what the last pass's solve did (times summed over passes).
    pub matrix: Option<matrix::Report>,
}

impl ManyLightReport {
    /// Adds the figures of another pass (rendered apart: a distributed render's), as
    /// rendering it after these would have.
    pub fn merge(&mut self, o: ManyLightReport) {
        self.vpls_per_pass.extend(o.vpls_per_pass);
        self.paths_per_pass.extend(o.paths_per_pass);
        self.generate_seconds += o.generate_seconds;
        self.tree_seconds += o.tree_seconds;
        self.candidates += o.candidates;
        self.kept += o.kept;
        self.clamped_fraction += o.clamped_fraction;
        if o.light_bytes > 0 {
            (self.light_bytes, self.clamp_bound) = (o.light_bytes, o.clamp_bound);
        }
        self.tree_bytes = self.tree_bytes.max(o.tree_bytes);
        if let Some(m) = o.matrix {
            let r = self.matrix.get_or_insert_with(Default::default);
            (r.rows, r.columns, r.predicted_error) = (m.rows, m.columns, m.predicted_error);
            r.row_seconds += m.row_seconds;
            r.cluster_seconds += m.cluster_seconds;
            r.column_seconds += m.column_seconds;
        }
    }
}

/// Particle bounces that keep paths within `max_depth` segments (Mitsuba counts segments:
/// camera → gather point → virtual light of bounce k is k + 2 segments; -1: unlimited).
pub fn effective_bounces(max_depth: i32, s: &LightOptions) -> u32 {
    if max_depth < 0 {
        s.max_bounces
    } else {
        s.max_bounces.min((max_depth - 2).max(0) as u32)
    }
}

/// The virtual lights of pass `pass` (VPL rejection, when on, looks through `camera`),
/// with paths of at most `max_depth` segments.
pub fn pass_lights(
    scene: &Scene,
    camera: &Camera,
    s: &LightOptions,
    max_depth: i32,
    seed: u64,
    pass: u32,
) -> VirtualLights {
    let mut vls = vpl::generate(
        scene,
        camera,
        &GenerateSettings {
            target: s.vpls,
            max_bounces: effective_bounces(max_depth, s),
            direct: s.direct,
            seed: hash3(seed, pass as u64, 0x1e) | 1,
            rejection: s.rejection,
            ..Default::default()
        },
    );
    if s.vsl {
        knn::make_vsls(&mut vls, s.vsl_k, s.vsl_scale);
    }
    vls
}
