//! Instant radiosity (Keller 1997; course chapters 2–3) as an integrator: per pass, a fresh
//! set of virtual lights is traced, every pixel's gather points sum it with a solver, the
//! clamped-away part is (optionally) compensated by path tracing, and passes are averaged —
//! consistent as passes grow, with the spread between passes as a per-pixel error estimate.
//!
//! Parameters: `vpls` (virtual lights per pass), `passes`, `direct` (virtual lights or the
//! emitters themselves for direct light), `clamp` (`Auto`: bound the geometry term by the
//! virtual light density N/A, and each light's share of a gather point's total by 4/√n —
//! both relax as the number of lights grows; `Off`; a geometry bound in 1/m²),
//! `compensate`, `vsl` (virtual spherical lights, radius `vsl_scale` × distance to the
//! `vsl_k`-th nearest light), `spp` gather points per pixel (interleaved: each uses 1/spp of
//! the lights, so a pixel sees every light once).

use crate::compensate::{direct_light, Compensation};
use crate::gather;
use crate::math::{luminance, Rgb};
use crate::render::{
    aov_planes, camera_sample, render_pixels, RayStats, RenderError, RenderResult, RenderSettings,
};
use crate::sampling::rng::hash3;
use crate::sampling::Pcg32;
use crate::scene::Scene;
use crate::solve::{brute::Brute, Shade, SolveCtx, Solver, Subset};
use crate::vpl::{
    self, knn, Clamp, DirectMode, GenerateSettings, LightCache, VirtualLights, VlKind, VslSamples,
};
use std::sync::atomic::AtomicBool;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ClampSetting {
    Auto,
    Off,
    Value(f32),
}

/// How each gather point sums the virtual lights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SolverChoice {
    /// Every light with a shadow ray (the oracle).
    Brute,
    /// Lightcuts with a relative error threshold and a maximum cut size.
    Lightcuts { error: f32, max_cut: usize },
    /// Stochastic lightcuts (unbiased).
    Stochastic { error: f32, max_cut: usize },
    /// Multidimensional lightcuts: a cut through gather tree × light tree per pixel.
    Mdlc { error: f32, max_cut: usize },
    /// A matrix method (row-column sampling, LightSlice, visibility clustering) over all
    /// of the image's gather points at once.
    Matrix(crate::solve::matrix::Settings),
}

#[derive(Clone, Debug)]
pub struct IrSettings {
    pub solver: SolverChoice,
    pub vpls: usize,
    pub passes: u32,
    pub direct: DirectMode,
    /// Light samples per gather point when direct light comes from the emitters.
    pub direct_samples: u32,
    pub clamp: ClampSetting,
    pub compensate: bool,
    pub vsl: bool,
    pub vsl_k: usize,
    pub vsl_scale: f32,
    pub vsl_samples: VslSamples,
    pub interleave: bool,
    /// Camera samples per pixel for what the camera sees emit directly (light sources,
    /// through mirrors): cheap, and small bright emitters need many to be anti-aliased. The
    /// shading uses `spp` of them; both averages are unbiased, so the sum is too. A pixel
    /// whose samples disagree (an emitter's edge crosses it) takes [`EDGE_EMISSION_SPP`].
    pub emission_spp: u32,
    /// Longest particle path; further limited by the scene's `max_depth`.
    pub max_bounces: u32,
    /// Keep particle lights by their image contribution (Georgiev & Slusallek 2010).
    pub rejection: Option<crate::vpl::reject::Rejection>,
    /// Lightcuts: full cuts on a grid every [`RECONSTRUCTION_SPACING`] pixels,
    /// reconstruction cuts between (Walter et al. 2005, §5; see
    /// [`crate::solve::reconstruct`]).
    pub reconstruct: bool,
}

/// Pixels between the full cuts of reconstruction cuts. Against 8 on the cbox and the
/// interior (100k lights, `manylights bench lightcuts`), 4 was both faster (fewer points
/// whose neighbours differ from them get full cuts) and closer to brute force.
pub const RECONSTRUCTION_SPACING: usize = 4;

impl Default for IrSettings {
    fn default() -> Self {
        IrSettings {
            solver: SolverChoice::Brute,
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
            reconstruct: false,
        }
    }
}

/// Per-render figures for reports and the CLI summary.
#[derive(Clone, Debug, Default)]
pub struct IrReport {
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
    pub matrix: Option<crate::solve::matrix::Report>,
}

/// Total surface area of the scene's triangles (after instancing).
pub fn scene_area(scene: &Scene) -> f32 {
    let g = &scene.geometry;
    g.instances
        .iter()
        .map(|inst| {
            g.objects[inst.object as usize]
                .meshes
                .iter()
                .map(|&m| {
                    let mesh = &g.meshes[m as usize];
                    (0..mesh.triangle_count())
                        .map(|t| {
                            let v = mesh.vertices(t).map(|p| inst.to_world.point(p));
                            0.5 * (v[1] - v[0]).cross(v[2] - v[0]).length()
                        })
                        .sum::<f32>()
                })
                .sum::<f32>()
        })
        .sum()
}

/// The geometry-term bound for a light set: the density of virtual lights on the scene's
/// surfaces, N / A — connections closer than the typical spacing between lights are clamped,
/// and the bound grows (the bias vanishes) as the number of lights grows.
pub fn auto_clamp(scene: &Scene, n_surface: usize) -> f32 {
    let a = scene_area(scene).max(1e-12);
    (n_surface.max(1) as f32 / a).max(1e-6)
}

/// The clamp for a setting and a light set; `compensate`: compensation will restore what
/// it removes (then `Auto` is tighter, see [`compensated_clamp_divisor`]).
pub fn make_clamp(
    setting: ClampSetting,
    scene: &Scene,
    vls: &VirtualLights,
    compensate: bool,
) -> Clamp {
    match setting {
        ClampSetting::Off => Clamp::Off,
        ClampSetting::Value(b) => Clamp::Geometry(b),
        ClampSetting::Auto => {
            let n = clamped_lights(vls);
            let divisor = if compensate {
                compensated_clamp_divisor(n)
            } else {
                1.0
            };
            Clamp::Geometry(auto_clamp(scene, n) / divisor)
        }
    }
}

/// With compensation, `--clamp auto` bounds the geometry term by the light density divided
/// by this: 1 up to 4k lights, growing with their number to 80 at 320k (clamping
/// connections closer than up to about 9 times the lights' spacing). Compensation's paths
/// restore what that removes, and averaged over a pixel's gather points they are less noisy
/// than the nearest lights' 1/d² spikes, most of all in corners. Measured with MDLC
/// (docs/bench-ir.md), at a divisor of 32 against none:
/// - cbox, 300k lights, 64 gather points: relMSE 2.0e-4 → 1.3e-4, +15% time;
/// - many-light box, 1M lights, 128 gather points: 1.85e-4 → 1.61e-4, +10%;
/// - interior, 100k lights, 16 gather points, two seeds: 2.5e-3/3.8e-3 → 1.6e-3/1.7e-3,
///   +8%.
///
/// Since compensation's first bounce is stratified over the pixel's gather points
/// ([`compensation_sample`]) its noise is lower, and clamping harder pays (two seeds each):
/// - cbox, 300k lights, 16 gather points, error 0.63: divisor 32 → 82 (a clamp of 150 /m²;
///   this rule gives 75), relMSE 9.2e-5/1.09e-4 → 8.5e-5/1.05e-4;
/// - interior, 100k lights, 16 gather points, error 0.16 (128×96): divisor 10 → 25,
///   2.0e-3/2.1e-3 → 1.7e-3/1.7e-3, +8% time;
/// - many-light box, 1M lights, 64 gather points, error 0.16: divisor 32 → 80, 2.24e-4 →
///   2.18e-4.
///
/// Few lights are spaced far apart, and there a large divisor would clamp most of the
/// light: the quick suite's 500-light interior went from 3.8e-2 to 2.0e-1 at 32,
/// compensation's paths carrying nearly all of it.
pub fn compensated_clamp_divisor(lights: usize) -> f32 {
    (lights as f32 / 4_000.0).clamp(1.0, 80.0)
}

/// Lights the geometry clamp counts in the density (surface lights and emitter points).
fn clamped_lights(vls: &VirtualLights) -> usize {
    vls.lights
        .iter()
        .filter(|l| l.depth > 0 || l.kind == VlKind::Emitter)
        .count()
}

/// The contribution clamp that goes with a clamp setting: on unless clamping is off
/// (scale 4: a light may carry up to 4/√n of its gather point's total).
pub fn relative_clamp(setting: ClampSetting) -> Option<crate::solve::RelativeClamp> {
    match setting {
        ClampSetting::Off => None,
        _ => Some(crate::solve::RelativeClamp { scale: 4.0 }),
    }
}

/// Turns surface lights into VSLs: radius = scale × distance to the k-th nearest surface light.
pub fn make_vsls(vls: &mut VirtualLights, k: usize, scale: f32) {
    let idx: Vec<usize> = (0..vls.len())
        .filter(|&i| vls.lights[i].kind == VlKind::Surface)
        .collect();
    let pts: Vec<glam::Vec3> = idx.iter().map(|&i| vls.lights[i].position()).collect();
    let r = knn::radii(&pts, k, scale);
    for (&i, r) in idx.iter().zip(r) {
        vls.lights[i].radius = r;
    }
}

/// Particle bounces that keep paths within the scene's `max_depth` (Mitsuba counts
/// segments: camera → gather point → virtual light of bounce k is k + 2 segments).
pub fn effective_bounces(scene: &Scene, s: &IrSettings) -> u32 {
    let md = scene.integrator.max_depth;
    if md < 0 {
        s.max_bounces
    } else {
        s.max_bounces.min((md - 2).max(0) as u32)
    }
}

/// Generates the virtual lights of one pass.
pub fn pass_lights(scene: &Scene, s: &IrSettings, seed: u64, pass: u32) -> VirtualLights {
    let mut vls = vpl::generate(
        scene,
        &GenerateSettings {
            target: s.vpls,
            max_bounces: effective_bounces(scene, s),
            direct: s.direct,
            seed: hash3(seed, pass as u64, 0x1e) | 1,
            rejection: s.rejection,
            ..Default::default()
        },
    );
    if s.vsl {
        make_vsls(&mut vls, s.vsl_k, s.vsl_scale);
    }
    vls
}

/// Camera samples for what a pixel sees emit directly where an emitter's edge crosses it
/// (its first [`IrSettings::emission_spp`] samples disagree). A bright light's edge pixel
/// is otherwise the image's worst: at 32 samples one sample of the cbox's light (13.5 in
/// luminance) is worth 0.4, on a pixel under 1. A power of two, where the Sobol points are
/// stratified.
pub const EDGE_EMISSION_SPP: u32 = 1024;
/// Samples past the shaded ones that always look for an edge (when `spp` ≥ `emission_spp`).
const EDGE_PROBES: u32 = 8;

/// The emission average of a pixel given the sum over the camera samples shaded so far.
type EmissionFn<'a> =
    dyn Fn(Rgb, u32, usize, usize, &mut crate::sampling::Sampler, &mut RayStats) -> Rgb + Sync + 'a;

/// Pixel (x, y)'s gather points over its `spp` camera samples of this pass, each with its
/// sample and its weight divided by `spp`, direct light from the emitters kept on them
/// (`GatherPoint::known`). Returns what the camera saw emitted (summed over the samples),
/// that direct light and `comp`'s estimate (weighted, averaged over them), and the points.
#[allow(clippy::too_many_arguments)] // the pass's state, each used
fn gather_pixel<'s>(
    scene: &'s Scene,
    s: &IrSettings,
    rs: &RenderSettings,
    ctx: &SolveCtx,
    comp: Option<&Compensation>,
    pass: u32,
    (x, y): (usize, usize),
    sampler: &mut crate::sampling::Sampler,
    st: &mut RayStats,
    rng: &mut Pcg32,
) -> (Rgb, Rgb, Vec<(u32, vpl::GatherPoint<'s>)>) {
    let spp = rs.spp.max(1);
    let mut emitted = Rgb::ZERO;
    let mut l = Rgb::ZERO;
    let mut pts = Vec::new();
    for k in 0..spp {
        let ray = camera_sample(scene, x, y, pass * spp + k, rs.seed, sampler);
        st.camera_rays += 1;
        let g = gather::trace(scene, &ray, sampler, st, scene.integrator.hide_emitters);
        emitted += g.emitted;
        for mut gp in g.points {
            if s.direct == DirectMode::Emitters {
                gp.known = direct_light(ctx, &gp, s.direct_samples, rng, st);
                l += gp.weight * gp.known;
            }
            if let Some(comp) = comp {
                let u = Some(compensation_sample(sampler));
                l += gp.weight * comp.estimate(ctx, &gp, Subset::ALL, rng, st, 0, u);
            }
            gp.weight /= spp as f32;
            pts.push((k, gp));
        }
    }
    (emitted, l / spp as f32, pts)
}

/// The first compensation bounce's random numbers from the camera sample's sequence (past
/// the dimensions the camera and the gather path use): the pixel's gather points then
/// stratify the hemisphere between them.
fn compensation_sample(sampler: &mut crate::sampling::Sampler) -> (f32, glam::Vec2) {
    let u2 = sampler.get_2d(COMPENSATION_DIM);
    (sampler.get_1d(COMPENSATION_DIM + 2), u2)
}

/// First sampler dimension of [`compensation_sample`]: after the camera's four and the
/// gather path's glass choices, at the start of a group of four.
const COMPENSATION_DIM: u32 = (4 + crate::gather::MAX_SPECULAR).div_ceil(4) * 4;

/// Per pixel, its gather points and the camera sample each came from.
type PixelPoints<'s> = Vec<Vec<(u32, vpl::GatherPoint<'s>)>>;

/// The first half of an image-wide pass: every pixel's gather points, each with the camera
/// sample it came from and its weight divided by `spp`, with direct light from the emitters
/// kept on them (`GatherPoint::known`). The image holds what does not depend on the solver:
/// that direct light, `comp`'s estimate when given, and what the camera sees emitted.
#[allow(clippy::too_many_arguments)] // the pass's state, each used
fn gather_pass<'s>(
    scene: &'s Scene,
    s: &IrSettings,
    rs: &RenderSettings,
    ctx: &SolveCtx,
    comp: Option<&Compensation>,
    pass: u32,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancel: &AtomicBool,
    emission_only: &EmissionFn,
) -> Result<(crate::render::PixelsResult, PixelPoints<'s>), RenderError> {
    use std::sync::OnceLock;
    let (w, h) = (scene.camera.width, scene.camera.height);
    let spp = rs.spp.max(1);
    let slots: Vec<OnceLock<Vec<(u32, vpl::GatherPoint)>>> =
        (0..w * h).map(|_| OnceLock::new()).collect();
    // the gather phase is the first half of the pass's progress
    let half = |d: u64, t: u64| progress(d, 2 * t);
    let r = render_pixels(w, h, 2, rs, &half, cancel, &|x, y, _aov, sampler, st| {
        let mut rng = Pcg32::new(hash3(rs.seed, (y * w + x) as u64, pass as u64), 7);
        let (emitted, l, pts) =
            gather_pixel(scene, s, rs, ctx, comp, pass, (x, y), sampler, st, &mut rng);
        let _ = slots[y * w + x].set(pts);
        l + emission_only(emitted, spp, x, y, sampler, st)
    })?;
    let pts = slots
        .into_iter()
        .map(|c| c.into_inner().unwrap_or_default())
        .collect();
    Ok((r, pts))
}

/// One pass of a matrix method: trace every pixel's gather points (and what they see emit
/// directly), solve the whole matrix at once, add each point's value to its pixel.
#[allow(clippy::too_many_arguments)]
fn matrix_pass(
    scene: &Scene,
    s: &IrSettings,
    ms: &crate::solve::matrix::Settings,
    rs: &RenderSettings,
    ctx: &SolveCtx,
    pass: u32,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancel: &AtomicBool,
    emission_only: &EmissionFn,
    report: &mut IrReport,
) -> Result<crate::render::PixelsResult, RenderError> {
    use crate::solve::matrix::{self, GatherSet};
    let (w, h) = (scene.camera.width, scene.camera.height);
    let (mut r, pts) = gather_pass(
        scene,
        s,
        rs,
        ctx,
        None,
        pass,
        progress,
        cancel,
        emission_only,
    )?;
    let mut gset = GatherSet {
        points: Vec::new(),
        pixel: Vec::new(),
        width: w,
        height: h,
    };
    for (i, p) in pts.into_iter().enumerate() {
        for (_, gp) in p {
            gset.points.push(gp);
            gset.pixel.push(i as u32);
        }
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(rs.threads)
        .build()
        .map_err(|e| RenderError::Threads(rs.threads, e.to_string()))?;
    let second = |d: u64, t: u64| progress(t + d, 2 * t);
    let sol = pool.install(|| {
        matrix::solve(
            ctx,
            &gset,
            ms,
            hash3(rs.seed, pass as u64, 0x3c),
            &second,
            cancel,
        )
    });
    r.stats.add(&sol.stats);
    r.cancelled |= sol.cancelled;
    let mut count = vec![0u32; w * h];
    for ((&p, v), &e) in gset.pixel.iter().zip(&sol.values).zip(&sol.evaluated) {
        let p = p as usize;
        r.image.pixels[p] += *v;
        r.aovs[2 * p + 1] += e as f32;
        count[p] += 1;
    }
    for (p, &c) in count.iter().enumerate() {
        if c > 0 {
            r.aovs[2 * p + 1] /= c as f32;
        }
    }
    let m = report.matrix.get_or_insert_with(Default::default);
    m.rows = sol.report.rows;
    m.columns = sol.report.columns;
    m.predicted_error = sol.report.predicted_error;
    m.row_seconds += sol.report.row_seconds;
    m.cluster_seconds += sol.report.cluster_seconds;
    m.column_seconds += sol.report.column_seconds;
    Ok(r)
}

/// One pass of lightcuts with reconstruction cuts: every pixel's gather points first (with
/// direct light from the emitters and compensation, which do not depend on the cut), then,
/// per camera sample, the image's cuts at once, since a reconstruction cut needs its
/// neighbours'. Points of pixels with several for a sample (specular chains) get full cuts.
#[allow(clippy::too_many_arguments)] // the pass's state, each used
fn reconstruct_pass(
    scene: &Scene,
    s: &IrSettings,
    rs: &RenderSettings,
    ctx: &SolveCtx,
    lc: &crate::solve::lightcuts::Lightcuts,
    comp: &Compensation,
    pass: u32,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancel: &AtomicBool,
    emission_only: &EmissionFn,
) -> Result<crate::render::PixelsResult, RenderError> {
    let (w, h) = (scene.camera.width, scene.camera.height);
    let spp = rs.spp.max(1);
    // the cuts' random numbers, per pixel and camera sample (the gather phase's are stream 7)
    let rng_of =
        |px: usize, k: u32| Pcg32::new(hash3(rs.seed, px as u64, pass as u64), 8 + k as u64);
    let (mut r, pts) = gather_pass(
        scene,
        s,
        rs,
        ctx,
        s.compensate.then_some(comp),
        pass,
        progress,
        cancel,
        emission_only,
    )?;
    if r.cancelled {
        return Ok(r);
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(rs.threads)
        .build()
        .map_err(|e| RenderError::Threads(rs.threads, e.to_string()))?;
    let mut n_gp = vec![0u32; w * h];
    for k in 0..spp {
        if cancel.load(std::sync::atomic::Ordering::Relaxed) {
            r.cancelled = true;
            break;
        }
        let (grid, others) = crate::solve::reconstruct::one_per_pixel(
            w * h,
            pts.iter().enumerate().flat_map(|(px, p)| {
                p.iter()
                    .filter(|(kk, _)| *kk == k)
                    .map(move |(_, gp)| (px, *gp))
            }),
        );
        let (shades, st, rest) = pool.install(|| {
            use rayon::prelude::*;
            let (shades, st) = lc.shade_image(ctx, &grid, (w, h), RECONSTRUCTION_SPACING, &|px| {
                rng_of(px, k)
            });
            let rest: Vec<(usize, Rgb, Shade)> = others
                .par_iter()
                .map(|(px, gp)| {
                    let mut st = RayStats::default();
                    let sh = lc.shade(ctx, gp, Subset::ALL, &mut rng_of(*px, k), &mut st);
                    (*px, gp.weight, sh)
                })
                .collect();
            (shades, st, rest)
        });
        r.stats.add(&st);
        let all = shades
            .into_iter()
            .enumerate()
            .filter_map(|(px, sh)| grid[px].as_ref().map(|g| (px, g.weight, sh)))
            .chain(rest);
        for (px, weight, sh) in all {
            r.image.pixels[px] += weight * sh.value;
            r.aovs[2 * px] += luminance(weight * sh.clamped_away);
            r.aovs[2 * px + 1] += sh.evaluated as f32;
            n_gp[px] += 1;
        }
        progress(spp as u64 + k as u64 + 1, 2 * spp as u64);
    }
    for (px, &n) in n_gp.iter().enumerate() {
        r.aovs[2 * px + 1] /= n.max(1) as f32;
    }
    Ok(r)
}

/// Renders with instant radiosity and the solver `s.solver` names.
pub fn render(
    scene: &Scene,
    s: &IrSettings,
    rs: &RenderSettings,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancel: &AtomicBool,
) -> Result<(RenderResult, IrReport), RenderError> {
    let (w, h) = (scene.camera.width, scene.camera.height);
    let spp = rs.spp.max(1);
    let passes = s.passes.max(1);
    let t0 = std::time::Instant::now();
    let mut sum = vec![glam::DVec3::ZERO; w * h];
    let mut sum_lum2 = vec![0f64; w * h];
    let mut stats = RayStats::default();
    let mut report = IrReport::default();
    let mut clamped_total = 0f64;
    let mut cut_sum = vec![0f32; w * h];
    let mut cancelled = false;
    for pass in 0..passes {
        let tg = std::time::Instant::now();
        let vls = pass_lights(scene, s, rs.seed, pass);
        report.generate_seconds += tg.elapsed().as_secs_f64();
        report.vpls_per_pass.push(vls.len());
        report.paths_per_pass.push(vls.stats.paths);
        report.candidates += vls.stats.candidates;
        if vls.stats.candidates > 0 {
            report.kept += (vls.len() - vls.stats.per_bounce.first().copied().unwrap_or(0)) as u64;
        }
        report.light_bytes = vls.bytes();
        let cache = LightCache::new(scene, &vls);
        let brute = Brute;
        let cuts = match s.solver {
            SolverChoice::Brute | SolverChoice::Matrix(_) => None,
            SolverChoice::Lightcuts { error, max_cut }
            | SolverChoice::Stochastic { error, max_cut }
            | SolverChoice::Mdlc { error, max_cut } => {
                let diag = scene.geometry.bounds.diagonal().length();
                let trees =
                    crate::solve::lighttree::build_trees(&vls, &cache, diag, rs.seed ^ pass as u64);
                report.tree_seconds += trees.build_seconds;
                report.tree_bytes = trees.bytes();
                Some(crate::solve::lightcuts::Lightcuts {
                    trees,
                    error,
                    max_cut,
                    stochastic: matches!(s.solver, SolverChoice::Stochastic { .. }),
                    cull_blocked: true,
                })
            }
        };
        let solver: &dyn Solver = match &cuts {
            None => &brute,
            Some(c) => c,
        };
        let clamp = make_clamp(s.clamp, scene, &vls, s.compensate);
        report.clamp_bound = clamp.bound();
        let ctx = SolveCtx {
            scene,
            vls: &vls,
            cache: &cache,
            clamp,
            // compensation restores what the geometry bound removes; the share bound it
            // cannot restore, so compensated renders (unbiased) go without it
            relative_clamp: if s.compensate {
                None
            } else {
                relative_clamp(s.clamp)
            },
            vsl: s.vsl_samples,
        };
        let comp = Compensation {
            solver,
            direct: s.direct,
            direct_samples: s.direct_samples,
            // each compensation bounce lengthens the path by one segment
            max_depth: effective_bounces(scene, s).clamp(1, 4),
        };
        // interleaving splits the lights among a pixel's gather points; cuts use them all
        let n_sub = if s.interleave && s.solver == SolverChoice::Brute {
            spp
        } else {
            1
        };
        // pass progress spread over the whole render
        let prog = |d: u64, t: u64| progress(pass as u64 * t + d, passes as u64 * t);
        // the emission average over `emission_spp` camera samples, given the sum over the
        // first `n` (those that were shaded too)
        let emission_only = |sum: Rgb,
                             n: u32,
                             x: usize,
                             y: usize,
                             sampler: &mut crate::sampling::Sampler,
                             st: &mut RayStats|
         -> Rgb {
            // a few samples past the shaded ones always, to tell an edge pixel
            let first = s.emission_spp.max(n + EDGE_PROBES.min(s.emission_spp));
            // sample indices past the ones passes use for shading (a fixed stride per pass,
            // as the count varies between pixels)
            let base = passes * spp + pass * EDGE_EMISSION_SPP.max(first);
            let mut emitted = |k: u32, st: &mut RayStats| {
                let ray = camera_sample(scene, x, y, base + k, rs.seed, sampler);
                st.camera_rays += 1;
                gather::trace(scene, &ray, sampler, st, scene.integrator.hide_emitters).emitted
            };
            let mut acc = sum;
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            for k in n..first {
                let e = emitted(k, st);
                acc += e;
                (lo, hi) = (lo.min(luminance(e)), hi.max(luminance(e)));
            }
            // the samples disagree among themselves or with the shaded ones' mean (by a
            // quarter of the brightest: a sky's gentle gradient is no edge): an emitter's
            // edge crosses the pixel, and its coverage times a bright emission needs many
            // more samples than the shading
            let mean = if n > 0 { luminance(sum) / n as f32 } else { lo };
            let (top, bottom) = (hi.max(mean), lo.min(mean));
            if first >= EDGE_EMISSION_SPP || top <= 0.0 || top - bottom <= 0.25 * top {
                return acc / first as f32;
            }
            for k in first..EDGE_EMISSION_SPP {
                acc += emitted(k, st);
            }
            acc / EDGE_EMISSION_SPP as f32
        };
        // each pass fills the image and its AOVs (clamped-away luminance, cut size)
        let r = if let SolverChoice::Matrix(ms) = &s.solver {
            if s.compensate {
                return Err(RenderError::Unsupported(
                    "compensation with a matrix method (use --integrator ir or lightcuts)".into(),
                ));
            }
            matrix_pass(
                scene,
                s,
                ms,
                rs,
                &ctx,
                pass,
                &prog,
                cancel,
                &emission_only,
                &mut report,
            )?
        } else if let (true, SolverChoice::Lightcuts { .. }, Some(lc)) =
            (s.reconstruct, &s.solver, &cuts)
        {
            reconstruct_pass(
                scene,
                s,
                rs,
                &ctx,
                lc,
                &comp,
                pass,
                &prog,
                cancel,
                &emission_only,
            )?
        } else {
            let mdlc = match (&s.solver, &cuts) {
                (SolverChoice::Mdlc { .. }, Some(c)) => Some(crate::solve::mdlc::Mdlc::new(c)),
                _ => None,
            };
            render_pixels(w, h, 2, rs, &prog, cancel, &|x, y, aov, sampler, st| {
                if let Some(md) = &mdlc {
                    // all of the pixel's gather points at once
                    let mut rng = Pcg32::new(hash3(rs.seed, (y * w + x) as u64, pass as u64), 7);
                    // (what the camera sees emitted is averaged over the emission samples, the
                    // gather points' own shading over `spp`)
                    let comp = s.compensate.then_some(&comp);
                    let (emitted, l, pts) = gather_pixel(
                        scene,
                        s,
                        rs,
                        &ctx,
                        comp,
                        pass,
                        (x, y),
                        sampler,
                        st,
                        &mut rng,
                    );
                    let pts: Vec<vpl::GatherPoint> = pts.into_iter().map(|(_, gp)| gp).collect();
                    let (v, pairs) = md.shade_pixel(&ctx, &pts, &mut rng, st);
                    aov[0] = 0.0;
                    aov[1] = pairs as f32;
                    return l + emission_only(emitted, spp, x, y, sampler, st) + v;
                }
                let mut acc = Rgb::ZERO;
                let mut clamped = 0f32;
                let mut cut = 0u32;
                let mut n_gp = 0u32;
                let mut emitted_sum = Rgb::ZERO;
                let mut rng = Pcg32::new(hash3(rs.seed, (y * w + x) as u64, pass as u64), 7);
                for k in 0..spp {
                    let ray = camera_sample(scene, x, y, pass * spp + k, rs.seed, sampler);
                    st.camera_rays += 1;
                    let g = gather::trace(scene, &ray, sampler, st, scene.integrator.hide_emitters);
                    let mut l = g.emitted;
                    emitted_sum += g.emitted;
                    let subset = Subset {
                        k: k % n_sub,
                        n: n_sub,
                    };
                    for mut gp in g.points {
                        let mut lg = Rgb::ZERO;
                        if s.direct == DirectMode::Emitters {
                            gp.known = direct_light(&ctx, &gp, s.direct_samples, &mut rng, st);
                            lg += gp.known;
                        }
                        let gp = &gp;
                        let sh = solver.shade(&ctx, gp, subset, &mut rng, st);
                        cut += sh.evaluated;
                        n_gp += 1;
                        lg += sh.value;
                        clamped += luminance(gp.weight * sh.clamped_away);
                        if s.compensate {
                            let u = Some(compensation_sample(sampler));
                            lg += comp.estimate(&ctx, gp, subset, &mut rng, st, 0, u);
                        }
                        l += gp.weight * lg;
                    }
                    acc += l;
                }
                aov[0] = clamped / spp as f32;
                aov[1] = if n_gp > 0 {
                    cut as f32 / n_gp as f32
                } else {
                    0.0
                };
                (acc - emitted_sum) / spp as f32
                    + emission_only(emitted_sum, spp, x, y, sampler, st)
            })?
        };
        stats.add(&r.stats);
        cancelled |= r.cancelled;
        for (i, p) in r.image.pixels.iter().enumerate() {
            sum[i] += p.as_dvec3();
            let lum = luminance(*p) as f64;
            sum_lum2[i] += lum * lum;
            clamped_total += r.aovs[2 * i] as f64;
            cut_sum[i] += r.aovs[2 * i + 1];
        }
        if cancelled {
            break;
        }
    }
    let mut image = crate::image::Image::new(w, h);
    let mut err = vec![0f32; w * h];
    let np = passes as f64;
    let mut total = 0f64;
    for i in 0..w * h {
        let m = sum[i] / np;
        image.pixels[i] = m.as_vec3();
        total += luminance(m.as_vec3()) as f64;
        if passes > 1 {
            let ml = luminance(m.as_vec3()) as f64;
            let var = (sum_lum2[i] / np - ml * ml).max(0.0) * np / (np - 1.0);
            err[i] = (var / np).sqrt() as f32; // standard error of the mean
        }
    }
    report.clamped_fraction = if total > 0.0 {
        clamped_total / np / total
    } else {
        0.0
    };
    let mut aovs = aov_planes(vec!["error.Y".into()], &err, w * h);
    let cut_mean: Vec<f32> = cut_sum.iter().map(|c| c / np as f32).collect();
    let (mut csum, mut cmax) = (0f64, 0f32);
    for c in &cut_mean {
        csum += *c as f64;
        cmax = cmax.max(*c);
    }
    report.mean_cut = csum / (w * h).max(1) as f64;
    report.max_cut = cmax;
    aovs.push(("cut.Y".into(), cut_mean));
    Ok((
        RenderResult {
            image,
            aovs,
            seconds: t0.elapsed().as_secs_f64(),
            stats,
            spp: spp * passes,
            cancelled,
        },
        report,
    ))
}
