//! One pass of a many-light method: virtual lights → gather points → solve → compensation
//! → the pass's image. Every pass of a render shares its [`PassPlan`]; passes differ only
//! in the light set and the camera samples they draw.

use super::{pass_lights, ManyLightOptions, ManyLightReport, SolverOptions};
use crate::camera::Camera;
use crate::compensate::Compensation;
use crate::film::PassImage;
use crate::gather::{GatherSet, Gatherer};
use crate::image::Image;
use crate::math::{luminance, Rgb};
use crate::render::{for_each_tile, tiles, Isolated, Tile};
use crate::sampling::rng::hash3;
use crate::sampling::{Pcg32, Sampler, SamplerKind};
use crate::scene::Scene;
use crate::solve::brute::Brute;
use crate::solve::lightcuts::Lightcuts;
use crate::solve::lighttree::build_trees;
use crate::solve::matrix::Matrix;
use crate::solve::mdlc::Mdlc;
use crate::solve::reconstruct::Reconstruct;
use crate::solve::slc::StochasticLightcuts;
use crate::solve::{PerPoint, PixelShade, PointSolver, Scope, SolveRun, Solver, Subset};
use crate::stats::RayStats;
use crate::vpl::{Columns, DirectMode};
use std::sync::atomic::AtomicBool;

/// What every pass of a many-light render shares.
pub(crate) struct PassPlan<'a> {
    pub scene: &'a Scene,
    pub camera: &'a Camera,
    pub options: &'a ManyLightOptions,
    /// Gather points (camera samples) per pixel in this pass.
    pub spp: u32,
    /// Camera sample indices each pass owns (≥ `spp`; see [`Gatherer::stride`]).
    pub stride: u32,
    pub seed: u64,
    pub sampler: SamplerKind,
    /// Passes planned (sample indices of the emission estimate are laid out by it).
    pub passes: u32,
    pub max_depth: i32,
    pub tile_size: usize,
}

/// The solver a pass sums its matrix with, and the point solver compensation's recursion
/// shades with.
enum PassSolver {
    Brute(PerPoint<Brute>),
    Lightcuts(PerPoint<Lightcuts>),
    Stochastic(PerPoint<StochasticLightcuts>),
    Mdlc(Mdlc),
    Reconstruct(Reconstruct),
    Matrix(Matrix),
}

impl PassSolver {
    fn solver(&self) -> &dyn Solver {
        match self {
            PassSolver::Brute(s) => s,
            PassSolver::Lightcuts(s) => s,
            PassSolver::Stochastic(s) => s,
            PassSolver::Mdlc(s) => s,
            PassSolver::Reconstruct(s) => s,
            PassSolver::Matrix(s) => s,
        }
    }

    fn point(&self) -> Option<&dyn PointSolver> {
        match self {
            PassSolver::Brute(s) => Some(&s.solver),
            PassSolver::Lightcuts(s) => Some(&s.solver),
            PassSolver::Stochastic(s) => Some(&s.solver),
            PassSolver::Mdlc(s) => Some(&s.lc),
            PassSolver::Reconstruct(s) => Some(&s.lc),
            PassSolver::Matrix(_) => None,
        }
    }

    /// Lights a compensation recursion's point sums: interleaving splits them among the
    /// pixel's gather points (brute force only).
    fn interleave(&self) -> u32 {
        match self {
            PassSolver::Brute(s) => s.interleave,
            _ => 1,
        }
    }
}

/// One tile's gather stage: its points, and per pixel what does not depend on the solver
/// (emission seen, direct light from the emitters, compensation).
struct Gathered<'a> {
    tile: Tile,
    set: GatherSet<'a>,
    base: Vec<Rgb>,
    stats: RayStats,
}

impl PassPlan<'_> {
    /// Renders pass `pass` on the current thread pool, its figures added to `report`.
    /// `progress(done, total)` counts the pass's work units.
    pub(crate) fn render(
        &self,
        pass: u32,
        report: &mut ManyLightReport,
        progress: &(dyn Fn(u64, u64) + Sync),
        cancel: &AtomicBool,
    ) -> PassImage {
        let (scene, opts) = (self.scene, &self.options.lights);
        let tg = std::time::Instant::now();
        // (what the workers read throughout the pass is isolated on lines of its own)
        let vls = Isolated::new(pass_lights(
            scene,
            self.camera,
            opts,
            self.max_depth,
            self.seed,
            pass,
        ));
        report.generate_seconds += tg.elapsed().as_secs_f64();
        report.vpls_per_pass.push(vls.len());
        report.paths_per_pass.push(vls.stats.paths);
        report.candidates += vls.stats.candidates;
        if vls.stats.candidates > 0 {
            report.kept += (vls.len() - vls.stats.per_bounce.first().copied().unwrap_or(0)) as u64;
        }
        report.light_bytes = vls.bytes();
        let cols = Isolated::new(Columns::clamped(scene, &vls, opts.clamp, opts.compensate));
        report.clamp_bound = cols.clamp.bound();
        let solver = Isolated::new(self.solver(&cols, pass, report));
        let comp = opts.compensate.then(|| {
            Isolated::new(Compensation {
                solver: solver
                    .point()
                    .expect("compensation is validated against the solver"),
                direct: opts.direct,
                direct_samples: opts.direct_samples,
                // each compensation bounce lengthens the path by one segment
                max_depth: super::effective_bounces(self.max_depth, opts).clamp(1, 4),
            })
        });
        let gatherer = Isolated::new(Gatherer {
            scene,
            camera: self.camera,
            seed: self.seed,
            spp: self.spp.max(1),
            stride: self.stride.max(self.spp.max(1)),
            pass,
            passes: self.passes.max(1),
            emission_spp: opts.emission_spp,
            direct_samples: (opts.direct == DirectMode::Emitters).then_some(opts.direct_samples),
            compensate: comp.is_some(),
            hide_emitters: scene.integrator.hide_emitters,
        });
        let interleave = solver.interleave();
        // the gather stage of a tile, with compensation (it does not depend on the solve)
        let gather = |t: Tile| -> Gathered {
            let mut g = Gathered {
                tile: t,
                set: GatherSet::new(self.camera.width, self.camera.height),
                base: Vec::with_capacity(t.pixel_count()),
                stats: RayStats::default(),
            };
            let mut sampler = Sampler::new(self.sampler);
            for (x, y) in t.pixels() {
                let b = gatherer.pixel((x, y), &mut g.set, &mut sampler, &mut g.stats);
                g.base.push(b);
            }
            if let Some(comp) = &comp {
                self.compensate(comp, &cols, &mut g, pass, interleave);
            }
            g
        };
        let tiles = tiles(self.camera.width, self.camera.height, self.tile_size);
        let (w, h) = (self.camera.width, self.camera.height);
        let mut film = PassFilm::new(w, h);
        let unit = tiles.len() as u64;
        match solver.solver().scope() {
            Scope::Tile => {
                // a pixel at a time: its gather points stay in the caches between the gather
                // stage and the solve (lightcuts at 16 gather points per pixel, 128×128,
                // against the renderer before the session: a whole tile's points at once
                // 0.975× its speed, a row's 0.959×, a pixel's 0.982×, medians of 8
                // alternated renders each)
                let done = for_each_tile(&tiles, progress, cancel, &|t| {
                    let run = SolveRun {
                        seed: self.seed,
                        pass,
                        progress: &|_, _| {},
                        cancel,
                    };
                    t.pixels()
                        .map(|(x, y)| {
                            // (a pixel of many gather points is long: the flag is looked
                            // at before each)
                            if cancel.load(std::sync::atomic::Ordering::Relaxed) {
                                return None;
                            }
                            let mut g = gather(Tile {
                                x0: x,
                                x1: x + 1,
                                y0: y,
                                y1: y + 1,
                            });
                            let s = solver.solver().solve(&cols, &g.set, &run);
                            g.stats.add(&s.stats);
                            Some((g, s))
                        })
                        .collect::<Option<Vec<_>>>()
                });
                for r in done {
                    let Some(rows) = r else {
                        film.complete = false;
                        continue;
                    };
                    for (g, s) in rows {
                        film.place_base(&g);
                        film.apply(&s.pixels);
                    }
                }
            }
            Scope::Image => {
                // gathering is the first half of the pass's progress, the solve the second
                let half = |d: u64, _: u64| progress(d, 2 * unit);
                let done = for_each_tile(&tiles, &half, cancel, &|t| Some(gather(t)));
                let mut parts = Vec::with_capacity(done.len());
                for g in done {
                    let Some(g) = g else {
                        film.complete = false;
                        continue;
                    };
                    film.place_base(&g);
                    parts.push(g);
                }
                if film.complete {
                    let set = merge_by_pixel(parts, w, h);
                    let second = |d: u64, t: u64| progress(unit + d * unit / t.max(1), 2 * unit);
                    let run = SolveRun {
                        seed: self.seed,
                        pass,
                        progress: &second,
                        cancel,
                    };
                    let s = solver.solver().solve(&cols, &set, &run);
                    film.stats.add(&s.stats);
                    film.complete &= !s.cancelled;
                    if let Some(m) = s.matrix {
                        let r = report.matrix.get_or_insert_with(Default::default);
                        r.rows = m.rows;
                        r.columns = m.columns;
                        r.predicted_error = m.predicted_error;
                        r.row_seconds += m.row_seconds;
                        r.cluster_seconds += m.cluster_seconds;
                        r.column_seconds += m.column_seconds;
                    }
                    film.apply(&s.pixels);
                }
            }
        }
        report.clamped_fraction += film.clamped; // (divided by the image total at the end)
        film.finish()
    }

    /// The pass's solver over `cols`, with its light trees built where it cuts them.
    fn solver(&self, cols: &Columns, pass: u32, report: &mut ManyLightReport) -> PassSolver {
        let mut trees = || {
            let diag = self.scene.geometry.bounds.diagonal().length();
            let t = build_trees(cols.vls, &cols.cache, diag, self.seed ^ pass as u64);
            report.tree_seconds += t.build_seconds;
            report.tree_bytes = t.bytes();
            t
        };
        match &self.options.solver {
            SolverOptions::Brute => PassSolver::Brute(PerPoint {
                solver: Brute,
                interleave: if self.options.lights.interleave {
                    self.spp.max(1)
                } else {
                    1
                },
            }),
            SolverOptions::Lightcuts(o) => {
                let lc = Lightcuts::new(trees(), o.error, o.max_cut);
                if o.reconstruct {
                    PassSolver::Reconstruct(Reconstruct::new(lc))
                } else {
                    PassSolver::Lightcuts(PerPoint::new(lc))
                }
            }
            SolverOptions::Stochastic(o) => {
                PassSolver::Stochastic(PerPoint::new(StochasticLightcuts {
                    trees: trees(),
                    error: o.error,
                    max_cut: o.max_cut,
                }))
            }
            SolverOptions::Mdlc(o) => {
                PassSolver::Mdlc(Mdlc::new(Lightcuts::new(trees(), o.error, o.max_cut)))
            }
            SolverOptions::Matrix(m) => PassSolver::Matrix(Matrix { settings: *m }),
        }
    }

    /// Compensation of a tile's gather points, added to their pixels' base values: each
    /// point's first bounce from its camera sample's random numbers, the rest from the
    /// pixel's own (stream 11).
    fn compensate(
        &self,
        comp: &Compensation,
        cols: &Columns,
        g: &mut Gathered,
        pass: u32,
        interleave: u32,
    ) {
        let w = self.camera.width;
        let t = g.tile;
        for (px, range) in g.set.pixel_spans() {
            let mut rng = Pcg32::new(hash3(self.seed, px as u64, pass as u64), 11);
            let mut l = Rgb::ZERO;
            for i in range {
                let gp = &g.set.points[i];
                let subset = Subset {
                    k: g.set.sample[i] % interleave,
                    n: interleave,
                };
                let [uc, ux, uy] = g.set.comp_u[i];
                let u = Some((uc, glam::Vec2::new(ux, uy)));
                l += gp.weight * comp.estimate(cols, gp, subset, &mut rng, &mut g.stats, 0, u);
            }
            let (x, y) = (px % w, px / w);
            g.base[(y - t.y0) * t.width() + (x - t.x0)] += l;
        }
    }
}

/// A pass's image as its stages fill it: each pixel's base value (gather stage and
/// compensation), then the solver's contributions in the order given.
struct PassFilm {
    image: Image,
    cut_sum: Vec<f64>,
    cut_n: Vec<u32>,
    clamped: f64,
    stats: RayStats,
    complete: bool,
}

impl PassFilm {
    fn new(w: usize, h: usize) -> PassFilm {
        PassFilm {
            image: Image::new(w, h),
            cut_sum: vec![0.0; w * h],
            cut_n: vec![0; w * h],
            clamped: 0.0,
            stats: RayStats::default(),
            complete: true,
        }
    }

    /// A tile's base values, and its gather stage's rays.
    fn place_base(&mut self, g: &Gathered) {
        self.stats.add(&g.stats);
        for ((x, y), b) in g.tile.pixels().zip(&g.base) {
            self.image.set(x, y, *b);
        }
    }

    fn apply(&mut self, shades: &[PixelShade]) {
        for s in shades {
            let p = s.pixel as usize;
            self.image.pixels[p] += s.value;
            self.cut_sum[p] += s.evaluated;
            self.cut_n[p] += s.points;
            self.clamped += s.clamped_away as f64;
        }
    }

    /// The pass image; a pixel that is not finite (a degenerate path) is black and counted.
    fn finish(mut self) -> PassImage {
        for p in &mut self.image.pixels {
            if !p.is_finite() {
                *p = Rgb::ZERO;
                self.stats.bad_samples += 1;
            }
        }
        let cut = self
            .cut_sum
            .iter()
            .zip(&self.cut_n)
            .map(|(&c, &n)| if n > 0 { c as f32 / n as f32 } else { 0.0 })
            .collect();
        PassImage {
            image: self.image,
            cut: Some(cut),
            stats: self.stats,
            complete: self.complete,
        }
    }
}

/// The tiles' gather sets as one set of the whole image, its points in pixel order (the
/// order the image-wide solvers' row sampling and cuts read them in).
fn merge_by_pixel<'a>(parts: Vec<Gathered<'a>>, w: usize, h: usize) -> GatherSet<'a> {
    let mut spans: Vec<(usize, usize, std::ops::Range<usize>)> = Vec::new();
    for (k, g) in parts.iter().enumerate() {
        spans.extend(g.set.pixel_spans().map(|(px, r)| (px, k, r)));
    }
    spans.sort_unstable_by_key(|s| s.0);
    let mut set = GatherSet::new(w, h);
    let has_u = parts.iter().any(|g| !g.set.comp_u.is_empty());
    for (px, k, r) in spans {
        let s = &parts[k].set;
        for i in r {
            set.push(px, s.sample[i], s.points[i]);
            if has_u {
                set.comp_u.push(s.comp_u[i]);
            }
        }
    }
    set
}

/// The clamped-away share of the image: the sum [`PassPlan::render`] kept, over the mean
/// image's total luminance and the passes.
pub(crate) fn clamped_fraction(clamped_sum: f64, image: &Image, passes: u32) -> f64 {
    let total: f64 = image.pixels.iter().map(|p| luminance(*p) as f64).sum();
    if total > 0.0 {
        clamped_sum / passes.max(1) as f64 / total
    } else {
        0.0
    }
}
