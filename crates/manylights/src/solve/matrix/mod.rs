//! Matrix methods (course chapter 5): the image is a gather points × lights matrix; a few
//! rows are evaluated in full, the lights are clustered on what the rows show, and only
//! representative columns (or representative visibility) are computed for every gather
//! point.
//!
//! | method | rows | what a gather point evaluates |
//! |---|---|---|
//! | [`Method::Mrcs`] (Hašan et al. 2007) | stratified over the image | one weighted representative column per cluster |
//! | [`Method::LightSlice`] (Ou & Pellacini 2011) | one per slice of gather points | its slice's refinement of a global clustering |
//! | [`Method::VisClust`] (Davidovič et al. 2010) | stratified | every light's shading, one shadow ray per cluster |
//! | [`Method::KmeansVis`] (Dong et al. 2009) | none | as above, clusters by k-means on position and normal |
//!
//! Unlike a point solver, these need every gather point of the image at once: [`solve`]
//! takes them as a [`GatherSet`] and returns each one's value; [`Matrix`] is the method as
//! a [`super::Solver`] of the pass.
//!
//! Matrix elements are the same [`crate::vpl::element`]s `solve::brute` sums (same clamp,
//! same VSL integral), so every method is checked against brute force on the same lights
//! and gather points. Clustering works on luminance (one float per reduced element); the
//! estimates are full colour.

pub mod cluster;
mod lightslice;
mod mrcs;
mod visclust;

pub(crate) use super::share_clamp;
use crate::gather::{GatherPoint, GatherSet};
use crate::math::{luminance, Rgb};
use crate::sampling::Pcg32;
use crate::stats::RayStats;
use crate::vpl::element;
use crate::vpl::Columns;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    Mrcs,
    LightSlice,
    VisClust,
    KmeansVis,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Mrcs => "mrcs",
            Method::LightSlice => "lightslice",
            Method::VisClust => "visclust",
            Method::KmeansVis => "kmeans-vis",
        }
    }
}

/// What MRCS's automatic mode aims at instead of fixed rows and columns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Budget {
    /// Wall seconds for the solve (rows, clustering and columns).
    Time(f32),
    /// Predicted relative error of the image sum (see [`cluster`]): clusters are split
    /// until the reduced matrix's predicted error is below it.
    Error(f32),
}

impl std::str::FromStr for Budget {
    type Err = String;
    fn from_str(s: &str) -> Result<Budget, String> {
        let (kind, v) = s
            .split_once(':')
            .ok_or_else(|| format!("expected time:SECONDS or error:RELATIVE, got '{s}'"))?;
        let v: f32 = v
            .trim()
            .parse()
            .map_err(|_| format!("'{v}' is not a number"))?;
        if !(v > 0.0 && v.is_finite()) {
            return Err("the value must be positive".to_string());
        }
        match kind.trim() {
            "time" => Ok(Budget::Time(v)),
            "error" => Ok(Budget::Error(v)),
            k => Err(format!("unknown kind '{k}' (time or error)")),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    pub method: Method,
    /// Sampled rows (for LightSlice: slices, one row each).
    pub rows: usize,
    /// Clusters: representative columns (MRCS, LightSlice) or visibility queries
    /// (VisClust, KmeansVis) per gather point.
    pub columns: usize,
    pub budget: Option<Budget>,
    /// Share of uniform choice mixed into representative selection (keeps lights the
    /// rows did not see reachable: unbiased).
    pub defensive: f32,
}

impl Default for Settings {
    fn default() -> Self {
        // the paper's Temple: 300 rows, 900 columns
        Settings {
            method: Method::Mrcs,
            rows: 300,
            columns: 900,
            budget: None,
            defensive: 0.05,
        }
    }
}

/// What a solve did, for reports.
#[derive(Clone, Debug, Default)]
pub struct Report {
    pub rows: usize,
    /// Clusters (mean over slices for LightSlice).
    pub columns: f64,
    pub row_seconds: f64,
    pub cluster_seconds: f64,
    pub column_seconds: f64,
    /// MRCS: predicted relative error of the reduced matrix's sum (√(Σ cost / 2) / ‖Σ ρ‖).
    pub predicted_error: f64,
}

/// Per gather point values (weights applied) and shadow rays each cast.
pub struct Solution {
    pub values: Vec<Rgb>,
    pub evaluated: Vec<u32>,
    pub report: Report,
    pub stats: RayStats,
    pub cancelled: bool,
}

impl Solution {
    /// A column phase's output with its report; its shadow rays are added to `stats`.
    fn new(
        (values, evaluated, cancelled): (Vec<Rgb>, Vec<u32>, bool),
        mut stats: RayStats,
        report: Report,
    ) -> Solution {
        stats.shadow_rays += evaluated.iter().map(|&e| e as u64).sum::<u64>();
        Solution {
            values,
            evaluated,
            report,
            stats,
            cancelled,
        }
    }
}

/// Runs a matrix method over every gather point; `progress(done, total)` over the column
/// phase. Call from inside the thread pool that should do the work.
pub fn solve(
    cols: &Columns,
    gset: &GatherSet,
    s: &Settings,
    seed: u64,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancel: &AtomicBool,
) -> Solution {
    let mut rng = Pcg32::new(seed, 0x3a7);
    if cols.vls.is_empty() || gset.points.is_empty() {
        // nothing to sum (a scene without light, or nothing in view)
        return Solution {
            values: vec![Rgb::ZERO; gset.points.len()],
            evaluated: vec![0; gset.points.len()],
            report: Report::default(),
            stats: RayStats::default(),
            cancelled: false,
        };
    }
    match s.method {
        Method::Mrcs => mrcs::solve(cols, gset, s, &mut rng, progress, cancel),
        Method::LightSlice => lightslice::solve(cols, gset, s, &mut rng, progress, cancel),
        Method::VisClust | Method::KmeansVis => {
            visclust::solve(cols, gset, s, &mut rng, progress, cancel)
        }
    }
}

/// A matrix method as a solver of the pass: every gather point of the image at once.
pub struct Matrix {
    pub settings: Settings,
}

impl super::Solver for Matrix {
    fn name(&self) -> String {
        self.settings.method.name().into()
    }

    fn scope(&self) -> super::Scope {
        super::Scope::Image
    }

    fn solve(&self, cols: &Columns, set: &GatherSet, run: &super::SolveRun) -> super::Solved {
        let seed = crate::sampling::rng::hash3(run.seed, run.pass as u64, 0x3c);
        let sol = solve(cols, set, &self.settings, seed, run.progress, run.cancel);
        let pixels = set
            .pixel
            .iter()
            .zip(&sol.values)
            .zip(&sol.evaluated)
            .map(|((&pixel, &value), &e)| super::PixelShade {
                pixel,
                value,
                clamped_away: 0.0,
                evaluated: e as f64,
                points: 1,
            })
            .collect();
        super::Solved {
            pixels,
            stats: sol.stats,
            cancelled: sol.cancelled,
            matrix: Some(sol.report),
        }
    }
}

/// `count` rows stratified over the image: the image is cut into about `count` blocks and
/// each block contributes one of its gather points at random. Blocks with no gather point
/// (sky) contribute none.
pub fn sample_rows(gset: &GatherSet, count: usize, rng: &mut Pcg32) -> Vec<usize> {
    let (w, h) = (gset.width.max(1), gset.height.max(1));
    let count = count.clamp(1, gset.points.len().max(1));
    // blocks of about equal area
    let bx = ((count as f64 * w as f64 / h as f64).sqrt().round() as usize).clamp(1, w);
    let by = count.div_ceil(bx).clamp(1, h);
    let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); bx * by];
    for (i, &p) in gset.pixel.iter().enumerate() {
        let (x, y) = (p as usize % w, p as usize / w);
        buckets[(y * by / h) * bx + x * bx / w].push(i as u32);
    }
    buckets
        .iter()
        .filter(|b| !b.is_empty())
        .map(|b| b[(rng.next_u32() as usize) % b.len()] as usize)
        .collect()
}

/// Reduced columns: `out[j * r + k]` = luminance of row `rows[k]`'s element for light j
/// (visibility included, gather point weight applied); with `unoccluded`, the same
/// without visibility goes to the second array. Lights are split across threads, so the
/// column-major output needs no transpose.
pub fn reduced_columns(
    cols: &Columns,
    gset: &GatherSet,
    rows: &[usize],
    unoccluded: bool,
    stats: &mut RayStats,
) -> (Vec<f32>, Vec<f32>) {
    let r = rows.len();
    let n = cols.vls.len();
    let mut shadowed = vec![0f32; n * r];
    let mut open = if unoccluded {
        vec![0f32; n * r]
    } else {
        Vec::new()
    };
    const CHUNK: usize = 256;
    let rays: u64 = if unoccluded {
        shadowed
            .par_chunks_mut(CHUNK * r.max(1))
            .zip(open.par_chunks_mut(CHUNK * r.max(1)))
            .enumerate()
            .map(|(c, (s, u))| fill_columns(cols, gset, rows, c * CHUNK, s, Some(u)))
            .sum()
    } else {
        shadowed
            .par_chunks_mut(CHUNK * r.max(1))
            .enumerate()
            .map(|(c, s)| fill_columns(cols, gset, rows, c * CHUNK, s, None))
            .sum()
    };
    stats.shadow_rays += rays;
    (shadowed, open)
}

/// One full column of the matrix: light `j`'s contribution to every gather point
/// (visibility included, gather point weight applied), in parallel over the points. The
/// column phases of MRCS and LightSlice evaluate the same elements point by point over the
/// representatives instead, which keeps a task's rays coherent and its points' sums in
/// registers.
pub fn column(cols: &Columns, gset: &GatherSet, j: usize, stats: &mut RayStats) -> Vec<Rgb> {
    const CHUNK: usize = 256;
    let mut out = vec![Rgb::ZERO; gset.points.len()];
    let rays: u64 = out
        .par_chunks_mut(CHUNK)
        .enumerate()
        .map(|(c, vals)| {
            let mut rays = 0;
            for (k, v) in vals.iter_mut().enumerate() {
                let gp = &gset.points[c * CHUNK + k];
                if let Some(e) = element(cols, gp, j) {
                    rays += 1;
                    if !cols.scene.occluded(&e.shadow) {
                        *v = gp.weight * e.value;
                    }
                }
            }
            rays
        })
        .sum();
    stats.shadow_rays += rays;
    out
}

fn fill_columns(
    cols: &Columns,
    gset: &GatherSet,
    rows: &[usize],
    j0: usize,
    out: &mut [f32],
    mut open: Option<&mut [f32]>,
) -> u64 {
    let r = rows.len();
    let mut rays = 0;
    for (jj, col) in out.chunks_mut(r.max(1)).enumerate() {
        let j = j0 + jj;
        for (k, &i) in rows.iter().enumerate() {
            let gp = &gset.points[i];
            if let Some(e) = element(cols, gp, j) {
                let u = luminance(gp.weight * e.value);
                if let Some(o) = open.as_deref_mut() {
                    o[jj * r + k] = u;
                }
                rays += 1;
                if !cols.scene.occluded(&e.shadow) {
                    col[k] = u;
                }
            }
        }
    }
    rays
}

/// A representative column as the column phase reads it: light `j` with weight `wt`, the
/// share clamp's kind, and a diffuse point VPL's position, emission normal and intensity
/// (its element then needs no BSDF: [`crate::vpl::diffuse_point_response`]). Kept
/// together, the representatives of a point are read in order from one array.
#[derive(Clone, Copy, Debug)]
pub struct Rep {
    pub j: u32,
    pub wt: f32,
    point: bool,
    diffuse: Option<(glam::Vec3, glam::Vec3, Rgb)>,
}

/// The [`Rep`]s of `(light, weight)` representatives.
pub fn prepare_reps(cols: &Columns, reps: &[(u32, f32)]) -> Vec<Rep> {
    reps.iter()
        .map(|&(j, wt)| Rep {
            j,
            wt,
            point: cols.vls.lights[j as usize].is_point_vpl(),
            diffuse: crate::vpl::diffuse_point(cols.vls, &cols.cache, j as usize)
                .map(|(n, i)| (cols.vls.lights[j as usize].position(), n, i)),
        })
        .collect()
}

/// Σ over `reps` of weight × element, visibility included, for one gather point (its
/// weight applied): a reduced brute force over representative columns.
///
/// With the context's relative clamp, each point-light representative's weighted
/// contribution is cut to the share bound of the point's total (estimated by the weighted
/// sum) for as many terms as there are representatives — as brute force cuts each light's
/// share among all lights: else one representative close to the point, scaled up for its
/// cluster, is a splotch. The bias vanishes as the columns grow.
pub fn shade_reps(cols: &Columns, gp: &GatherPoint, reps: &[Rep], rays: &mut u64) -> Rgb {
    thread_local! {
        static CLAMPED: std::cell::RefCell<Vec<(Rgb, f32, bool)>> = const { std::cell::RefCell::new(Vec::new()) };
    }
    let mut sum = Rgb::ZERO;
    CLAMPED.with_borrow_mut(|spiky| {
        spiky.clear();
        // Σ 1/p over the representatives that face the point: an unbiased estimate of the
        // number of lights brute force would sum here (its share bound's n)
        let mut count = 0f64;
        for r in reps {
            let wt = r.wt;
            let e = match r.diffuse {
                Some((p, n, i)) => crate::vpl::diffuse_point_response(gp, p, n, cols.clamp)
                    .map(|e| (e.value * i, e.shadow)),
                None => element(cols, gp, r.j as usize).map(|e| (e.value, e.shadow)),
            };
            if let Some((value, shadow)) = e {
                *rays += 1;
                count += wt as f64;
                if !cols.scene.occluded(&shadow) {
                    sum += value * wt;
                    if cols.relative_clamp.is_some() && (r.point || wt > 1.0) {
                        spiky.push((value, wt, r.point));
                    }
                }
            }
        }
        sum = share_clamp(cols, sum, spiky, count, reps.len());
    });
    gp.weight * sum
}

/// Runs `f(gather point index, rays) -> value` over all gather points in parallel,
/// with progress and cancellation; returns values and shadow rays per point.
pub(crate) fn for_each_point(
    n: usize,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancel: &AtomicBool,
    f: &(dyn Fn(usize, &mut u64) -> Rgb + Sync),
) -> (Vec<Rgb>, Vec<u32>, bool) {
    const CHUNK: usize = 64;
    let chunks = n.div_ceil(CHUNK) as u64;
    let done = std::sync::atomic::AtomicU64::new(0);
    let parts: Vec<(Vec<Rgb>, Vec<u32>, bool)> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let range = c * CHUNK..((c + 1) * CHUNK).min(n);
            if cancel.load(Ordering::Relaxed) {
                return (vec![Rgb::ZERO; range.len()], vec![0; range.len()], true);
            }
            let mut vals = Vec::with_capacity(range.len());
            let mut evals = Vec::with_capacity(range.len());
            for i in range {
                let mut rays = 0u64;
                let v = f(i, &mut rays);
                vals.push(if v.is_finite() { v } else { Rgb::ZERO });
                evals.push(rays as u32);
            }
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, chunks);
            (vals, evals, false)
        })
        .collect();
    let mut values = Vec::with_capacity(n);
    let mut evaluated = Vec::with_capacity(n);
    let mut cancelled = false;
    for (v, e, c) in parts {
        values.extend(v);
        evaluated.extend(e);
        cancelled |= c;
    }
    (values, evaluated, cancelled)
}

/// [`cluster::start`] for the context's lights, planned for `columns` clusters: the
/// unseen lights get the defensive share of them, grouped by kind (directional or not)
/// and place.
pub(crate) fn start_clusters(
    cols: &Columns,
    points: &cluster::Points,
    columns: usize,
    defensive: f32,
) -> Vec<cluster::Cluster> {
    let unseen = (columns as f32 * defensive).ceil() as usize;
    cluster::start(points, columns, unseen, |j| {
        let l = &cols.vls.lights[j as usize];
        (
            l.kind as u8,
            l.p,
            luminance(l.flux(&cols.scene.lights)).max(0.0),
        )
    })
}

/// Normalises reduced columns in place: returns the norms (the weights `w_j`) and leaves
/// `x_j = ρ_j / ‖ρ_j‖` (zero columns stay zero).
pub fn normalise_columns(x: &mut [f32], dim: usize) -> Vec<f32> {
    x.par_chunks_mut(dim.max(1))
        .map(|c| {
            let n = c.iter().map(|v| v * v).sum::<f32>().sqrt();
            if n > 0.0 {
                c.iter_mut().for_each(|v| *v /= n);
            }
            n
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budgets_parse_and_reject_nonsense() {
        assert_eq!("time:2.5".parse::<Budget>(), Ok(Budget::Time(2.5)));
        assert_eq!("error:0.01".parse::<Budget>(), Ok(Budget::Error(0.01)));
        for bad in ["time", "time:-1", "speed:3", "error:nan", "error:x"] {
            assert!(bad.parse::<Budget>().is_err(), "{bad}");
        }
    }
}
