//! Solvers sum the many-light matrix: Σ_j A(i, j) over the virtual lights for every gather
//! point i, each in its own way. [`brute`] evaluates every element with a shadow ray — the
//! oracle every other solver is checked against on the same lights and gather points.
//!
//! Two interfaces. [`PointSolver`] shades one gather point (brute force, lightcuts,
//! stochastic lightcuts; compensation's recursion uses one). [`Solver`] sums a whole
//! [`GatherSet`] — a tile's points or, for the methods whose [`Scope`] is the image, every
//! point of the pass at once — and gives each pixel its value: [`PerPoint`] adapts a point
//! solver, and multidimensional lightcuts (`mdlc`), reconstruction cuts (`reconstruct`) and
//! the matrix methods (`matrix`) take the set whole.

pub mod brute;
pub mod cut;
pub mod lightcuts;
pub mod lighttree;
pub mod matrix;
pub mod mdlc;
pub mod reconstruct;
pub mod slc;

use crate::gather::{GatherPoint, GatherSet};
use crate::math::{luminance, Rgb};
use crate::sampling::rng::hash3;
use crate::sampling::Pcg32;
use crate::stats::RayStats;
use crate::vpl::Columns;
use std::sync::atomic::AtomicBool;

/// Orders a priority-queue entry by its `bound` field alone (a max-heap pops the
/// largest bound first), for the cut refinements of lightcuts and MDLC.
macro_rules! order_by_bound {
    ($t:ty) => {
        impl PartialEq for $t {
            fn eq(&self, o: &Self) -> bool {
                self.bound == o.bound
            }
        }
        impl Eq for $t {}
        impl PartialOrd for $t {
            fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
                Some(self.cmp(o))
            }
        }
        impl Ord for $t {
            fn cmp(&self, o: &Self) -> std::cmp::Ordering {
                self.bound.total_cmp(&o.bound)
            }
        }
    };
}
pub(crate) use order_by_bound;

/// A solver's answer for one gather point.
#[derive(Clone, Copy, Debug, Default)]
pub struct Shade {
    pub value: Rgb,
    /// Energy the clamp removed (visible part), for reporting.
    pub clamped_away: Rgb,
    /// Lights (or clusters) evaluated: the cut size for lightcuts.
    pub evaluated: u32,
}

/// Which lights a gather point sums (interleaved sampling: subset k of n, each light in
/// exactly one subset, values scaled by n).
#[derive(Clone, Copy, Debug)]
pub struct Subset {
    pub k: u32,
    pub n: u32,
}

impl Subset {
    pub const ALL: Subset = Subset { k: 0, n: 1 };
}

/// Shades one gather point at a time.
pub trait PointSolver: Sync + Send {
    fn name(&self) -> String;
    /// The point's radiance towards `gp.wo` from the lights of `subset` (unweighted).
    fn shade(
        &self,
        cols: &Columns,
        gp: &GatherPoint,
        subset: Subset,
        rng: &mut Pcg32,
        stats: &mut RayStats,
    ) -> Shade;
}

/// What gather points a [`Solver`] needs at once.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scope {
    /// Any set of whole pixels (the pass hands it one tile at a time).
    Tile,
    /// Every gather point of the pass's image in one set.
    Image,
}

/// What a solve runs with besides the columns and the rows.
pub struct SolveRun<'a> {
    /// The render's seed and the pass: every random number a solver draws derives from them
    /// (and the pixel), so an image does not depend on how the work was split.
    pub seed: u64,
    pub pass: u32,
    /// Progress over an image-wide solve (done, total); tile solves are counted by the pass.
    pub progress: &'a (dyn Fn(u64, u64) + Sync),
    pub cancel: &'a AtomicBool,
}

impl SolveRun<'_> {
    /// The random numbers of pixel `pixel`'s solve in this pass (stream 7).
    pub fn pixel_rng(&self, pixel: usize) -> Pcg32 {
        Pcg32::new(hash3(self.seed, pixel as u64, self.pass as u64), 7)
    }
}

/// A solver's answer for one pixel of a set: Σ over its gather points of weight ⊙ radiance.
#[derive(Clone, Copy, Debug, Default)]
pub struct PixelShade {
    pub pixel: u32,
    pub value: Rgb,
    /// Luminance the clamps removed (weighted), for reporting.
    pub clamped_away: f32,
    /// Lights, clusters or pairs evaluated, over `points` gather points (the `cut.Y` AOV is
    /// their ratio).
    pub evaluated: f64,
    pub points: u32,
}

/// A solve's answer for a set: one [`PixelShade`] per pixel that has points, in the set's
/// order.
#[derive(Clone, Debug, Default)]
pub struct Solved {
    pub pixels: Vec<PixelShade>,
    pub stats: RayStats,
    /// A raised cancel flag stopped it: some pixels are missing or incomplete.
    pub cancelled: bool,
    /// A matrix method's figures (rows, clusters, times).
    pub matrix: Option<matrix::Report>,
}

/// Sums the matrix over a set of gather points.
pub trait Solver: Sync + Send {
    fn name(&self) -> String;
    fn scope(&self) -> Scope;
    fn solve(&self, cols: &Columns, set: &GatherSet, run: &SolveRun) -> Solved;
}

/// A [`PointSolver`] over a set, point by point, with the pixel's random numbers
/// ([`SolveRun::pixel_rng`]) drawn in the order of its points. With `interleave` n > 1,
/// the point of camera sample k sums light subset k mod n (interleaved sampling: a pixel's
/// n samples see every light once).
pub struct PerPoint<P> {
    pub solver: P,
    pub interleave: u32,
}

impl<P: PointSolver> PerPoint<P> {
    pub fn new(solver: P) -> PerPoint<P> {
        PerPoint {
            solver,
            interleave: 1,
        }
    }
}

impl<P: PointSolver> Solver for PerPoint<P> {
    fn name(&self) -> String {
        self.solver.name()
    }

    fn scope(&self) -> Scope {
        Scope::Tile
    }

    fn solve(&self, cols: &Columns, set: &GatherSet, run: &SolveRun) -> Solved {
        let mut out = Solved::default();
        let n = self.interleave.max(1);
        for (px, range) in set.pixel_spans() {
            let mut rng = run.pixel_rng(px);
            let mut ps = PixelShade {
                pixel: px as u32,
                ..Default::default()
            };
            for i in range {
                let gp = &set.points[i];
                let subset = Subset {
                    k: set.sample[i] % n,
                    n,
                };
                let sh = self
                    .solver
                    .shade(cols, gp, subset, &mut rng, &mut out.stats);
                ps.value += gp.weight * sh.value;
                ps.clamped_away += luminance(gp.weight * sh.clamped_away);
                ps.evaluated += sh.evaluated as f64;
                ps.points += 1;
            }
            out.pixels.push(ps);
        }
        out
    }
}

/// Applies the context's share clamp to a gather point's estimated `sum` of `terms` terms,
/// given the (value, weight, is a point VPL) of the terms in it that may be cut — each
/// visible point-VPL term, and each visible term of another light that stands for more
/// than itself (weight above 1) — and an estimate `count` of the lights brute force would
/// sum at the point.
///
/// Two cuts, in this order: brute force's own, of point VPLs only (each light's value to
/// `bound(count)` of the point VPLs' total — so the estimate's expectation is brute
/// force's clamped sum, not the unclamped one), then the cut of each term of weight above 1 to
/// `bound(terms)` of the sum it is then part of — measured against the other terms, so
/// that one term ten times all the others together cannot raise its own bound (one
/// representative close to the point, or one sky
/// direction seen through a window that the rows never saw, scaled up for its cluster, is
/// a splotch).
pub(crate) fn share_clamp(
    cols: &Columns,
    mut sum: Rgb,
    spiky: &[(Rgb, f32, bool)],
    count: f64,
    terms: usize,
) -> Rgb {
    let Some(rc) = cols.relative_clamp else {
        return sum;
    };
    let total: f32 = spiky
        .iter()
        .filter(|t| t.2)
        .map(|&(v, wt, _)| luminance(v) * wt)
        .sum();
    let per_light = rc.bound(count.round() as usize) * total;
    // a share b of the cut sum: t ≤ b (others + t), so t ≤ b / (1 − b) · others
    let b = rc.bound(terms);
    let ratio = if b < 1.0 {
        b / (1.0 - b)
    } else {
        f32::INFINITY
    };
    let whole = luminance(sum);
    if !(whole > 0.0) {
        return sum;
    }
    for &(v, wt, point) in spiky {
        let l = luminance(v);
        if !(l > 0.0) {
            continue;
        }
        let mut keep = if point { (per_light / l).min(1.0) } else { 1.0 };
        let lw = l * keep * wt;
        // (a term of weight 1 is a light alone, exact: brute force's cut is all it gets)
        let per_term = ratio * (whole - l * wt).max(0.0);
        if wt > 1.0 && lw > per_term {
            keep *= per_term / lw;
        }
        sum -= v * (wt * (1.0 - keep));
    }
    sum
}
