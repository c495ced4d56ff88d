//! Reconstruction cuts (Walter et al. 2005, §5): full lightcuts on a sparse grid of image
//! samples, cheaper cuts for the gather points between them.
//!
//! A gather point between four grid samples that all see a surface like its own (diffuse,
//! about the same normal, the same plane) walks the light trees guided by their cuts
//! instead of by bounds. A cluster any of the four refined is refined. A cluster at or below
//! all four cuts is shaded by its representative as follows:
//! - all four saw their cluster containing it lit: without a shadow ray;
//! - all four saw it dark (occluded, culled, facing away): as dark;
//! - all four found it wholly behind the same opaque patch (lightcuts' blocked test): as
//!   dark, for certain — the points from which a box, or a cone of directions, lies behind
//!   a convex polygon form a convex set, and the point lies inside the four's quadrilateral;
//! - the four disagree: with a shadow ray, as a lightcut would.
//!
//! Two checks keep the trust in the rest from costing accuracy. A cluster taken as dark
//! that would be bright enough to matter on its own if lit (over the share of the total
//! each lightcut cluster's error bound may take) gets its shadow ray anyway: light leaking
//! through a gap the four samples miss. And a few clusters are checked by shadow rays — of
//! those taken as lit, some drawn in proportion to their values (so that the more of the
//! lit value the point does not see, the surer a check finds it); of those taken as dark,
//! the brightest: if one is not as the neighbours saw it, the point lies in a crevice or a
//! shadow they do not share, and it gets a seeded lightcut instead (below).
//!
//! No bounds, no priority queue and few shadow rays: such a point costs about a quarter of
//! a full cut (interior, 100k lights). The price is in what the grid does not see: a shadow or a light smaller than
//! the grid spacing, which none of the four samples meets, is missed, and a point there is
//! shaded as its neighbours are. A reconstruction cut holds every cluster any of the four
//! refined down to, so it can be larger than the lightcut's `max_cut` (its clusters cost no
//! bounds, and most of them no shadow ray).
//!
//! Where only some of the four are like the point (an edge, another material nearby), their
//! cuts are the lightcut's starting cut instead of the roots, and it is refined by bounds and
//! shadow rays as usual: the error bound holds, at about half the cost. Where none is (a
//! glossy surface, a thin object), the point gets a full cut of its own.

use super::cut::{CutRecord, Seen, Side, ABOVE, CLUSTER_SHARE};
use super::lightcuts::Lightcuts;
use super::{PixelShade, Scope, Shade, SolveRun, Solved, Solver};
use crate::gather::{GatherPoint, GatherSet};
use crate::math::{luminance, prefetch, Rgb};
use crate::sampling::rng::hash3;
use crate::sampling::Pcg32;
use crate::stats::RayStats;
use crate::vpl::Columns;
use std::sync::atomic::Ordering;

const NEIGHBOURS: usize = 4;

/// What a reconstruction cut takes on trust from its neighbours about a cluster.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Trust {
    /// All four saw it lit, or all dark.
    Lit,
    Dark,
    /// All four saw it behind the same patch. The points from which a convex box (or a
    /// cone of directions) lies wholly behind a convex polygon form a convex set, so a
    /// point between the four — on their plane, inside their quadrilateral — sees it so
    /// too: dark, without a check.
    Behind,
    /// They disagree: its shadow ray is traced.
    None,
}

/// Clusters taken as lit whose visibility a reconstruction cut checks, chosen in
/// proportion to their values (stratified): a share f of the lit value that the point does
/// not in fact see is caught with probability about min(1, f × this), and every cluster
/// worth more than 1/this of it is always checked.
pub const LIT_CHECKS: usize = 8;

/// Clusters taken as dark whose visibility a reconstruction cut checks: the brightest.
pub const DARK_CHECKS: usize = 4;

/// The [`DARK_CHECKS`] brightest clusters offered: (value, stop index).
#[derive(Default)]
struct Brightest {
    best: [(f32, Option<u32>); DARK_CHECKS],
}

impl Brightest {
    #[inline]
    fn offer(&mut self, value: f32, stop: usize) {
        // (the dimmest kept is replaced)
        let (k, dimmest) = self
            .best
            .iter()
            .enumerate()
            .min_by(|a, b| a.1 .0.total_cmp(&b.1 .0))
            .expect("DARK_CHECKS > 0");
        if value > dimmest.0 {
            self.best[k] = (value, Some(stop as u32));
        }
    }

    fn stops(&self) -> impl Iterator<Item = usize> + '_ {
        self.best.iter().filter_map(|(_, s)| s.map(|s| s as usize))
    }
}

/// [`LIT_CHECKS`] stops drawn from `cumulative` (running sums of the lit clusters' values,
/// with their stop indices) in proportion to value, stratified with offset `u`.
fn stratified(cumulative: &[(f32, u32)], u: f32) -> impl Iterator<Item = usize> + '_ {
    let total = cumulative.last().map_or(0.0, |c| c.0);
    let mut j = 0;
    (0..LIT_CHECKS).filter_map(move |i| {
        if total <= 0.0 {
            return None;
        }
        let target = (i as f32 + u) / LIT_CHECKS as f32 * total;
        while j + 1 < cumulative.len() && cumulative[j].0 < target {
            j += 1;
        }
        Some(cumulative[j].1 as usize)
    })
}

/// Splits `points` (pixel, gather point) into those alone in their pixel, one entry per
/// pixel of `pixels` for [`Lightcuts::shade_image`], and the rest (pixels with several:
/// specular chains), which get full cuts.
pub fn split_single<'a>(
    pixels: usize,
    points: impl IntoIterator<Item = (usize, GatherPoint<'a>)>,
) -> (Vec<Option<GatherPoint<'a>>>, Vec<(usize, GatherPoint<'a>)>) {
    let points: Vec<(usize, GatherPoint)> = points.into_iter().collect();
    let mut count = vec![0u32; pixels];
    for (px, _) in &points {
        count[*px] += 1;
    }
    let mut alone: Vec<Option<GatherPoint>> = vec![None; pixels];
    let mut others = Vec::new();
    for (px, gp) in points {
        if count[px] == 1 {
            alone[px] = Some(gp);
        } else {
            others.push((px, gp));
        }
    }
    (alone, others)
}

/// Whether the cuts of sample `s` can guide the cut of gather point `p`: both diffuse, with
/// normals within about 18° and `s` on `p`'s tangent plane (within 5% of their distance).
/// Edges, creases and steps between parallel surfaces fail it.
pub fn similar(p: &GatherPoint, s: &GatherPoint) -> bool {
    use crate::material::Bsdf;
    let diffuse = |g: &GatherPoint| matches!(g.bsdf.bsdf, Bsdf::Diffuse { .. });
    if !(diffuse(p) && diffuse(s)) {
        return false;
    }
    let (np, ns) = (p.shading_normal(), s.shading_normal());
    if np.dot(ns) < 0.95 || p.ng.dot(s.ng) < 0.95 || p.wo.dot(np) * s.wo.dot(ns) <= 0.0 {
        return false;
    }
    let d = s.p - p.p;
    d.dot(p.ng).abs() <= 0.05 * d.length() + 1e-6
}

impl Lightcuts {
    /// A full (deterministic) lightcut at `gp`, and its record for the points around it.
    pub fn shade_recorded(
        &self,
        cols: &Columns,
        gp: &GatherPoint,
        stats: &mut RayStats,
    ) -> (Shade, CutRecord) {
        let mut rec = CutRecord::default();
        let sh = self.shade_deterministic(cols, gp, stats, Some(&mut rec));
        rec.shade = sh;
        (sh, rec)
    }

    /// Walks the trees in preorder as the neighbours' `cuts` guide (a node any of them
    /// refined is refined) and gives `visit` each node where the walk stops — at or below
    /// every neighbour's cut — with how each neighbour saw it.
    fn guided_walk(
        &self,
        cuts: [&CutRecord; NEIGHBOURS],
        mut visit: impl FnMut(u16, u32, [Side; NEIGHBOURS]),
    ) {
        // (node, its parent's sides), walked in preorder: each cut is then met in key order
        let mut stack: Vec<(u32, [Side; NEIGHBOURS])> = Vec::with_capacity(64);
        let mut cursors = [0usize; NEIGHBOURS];
        for (ti, t) in self.trees.trees.iter().enumerate() {
            let ti = ti as u16;
            stack.push((0, [ABOVE; NEIGHBOURS]));
            while let Some((ni, mut sides)) = stack.pop() {
                for ((s, c), cur) in sides.iter_mut().zip(&cuts).zip(&mut cursors) {
                    if *s == ABOVE {
                        *s = c.side(ti, ni, cur);
                    }
                }
                let n = &t.nodes[ni as usize];
                if !n.is_leaf() && sides.contains(&ABOVE) {
                    // (the left child, next in preorder, on top)
                    stack.push((n.right, sides));
                    stack.push((ni + 1, sides));
                    // (the right child is read after the left subtree: start loading it)
                    prefetch(t.nodes.as_ptr().wrapping_add(n.right as usize));
                    continue;
                }
                visit(ti, ni, sides);
            }
        }
    }

    /// The cut of a gather point all four of whose neighbours are like it, guided by their
    /// `cuts`, with their visibility (see the module docs). Clusters all four saw dark whose
    /// unshadowed value is over the cut's threshold share of the neighbours' mean total
    /// (the share lightcuts bound each cluster's error to) are not taken on trust: their
    /// shadow rays are traced. [`LIT_CHECKS`] of those taken as lit, drawn in proportion
    /// to their values, and the [`DARK_CHECKS`] brightest taken as dark are checked;
    /// `None` if one of those is not as the neighbours saw it (the point lies in a
    /// crevice, a shadow or a spot of light they do not share).
    pub fn shade_reconstructed(
        &self,
        cols: &Columns,
        gp: &GatherPoint,
        cuts: [&CutRecord; NEIGHBOURS],
        rng: &mut Pcg32,
        stats: &mut RayStats,
    ) -> Option<Shade> {
        let mut total = Rgb::ZERO;
        let mut clamped = Rgb::ZERO;
        // the walk first, then the clusters' evaluation, whose lights (scattered over
        // memory) are loaded a few clusters ahead
        let mut stops: Vec<(u16, u32, Trust)> = Vec::with_capacity(cuts[0].len() + 16);
        self.guided_walk(cuts, |ti, ni, sides| {
            let seen: [Seen; NEIGHBOURS] = std::array::from_fn(|k| cuts[k].seen[sides[k] as usize]);
            let trust = match seen {
                _ if seen.iter().all(|&s| s == Seen::Lit) => Trust::Lit,
                [Seen::Behind(p), ..] if seen.iter().all(|&s| s == Seen::Behind(p)) => {
                    Trust::Behind
                }
                _ if seen
                    .iter()
                    .all(|s| matches!(s, Seen::Dark | Seen::Behind(_))) =>
                {
                    Trust::Dark
                }
                _ => Trust::None,
            };
            stops.push((ti, ni, trust));
        });
        let node = |k: usize| {
            let (ti, ni, _) = stops[k];
            &self.trees.trees[ti as usize].nodes[ni as usize]
        };
        const AHEAD: usize = 8;
        for k in 0..stops.len().min(AHEAD) {
            self.trees.prefetch_light(cols, node(k).rep as usize);
        }
        // a cluster taken as dark whose unshadowed value is over the threshold share of the
        // total (the neighbours' mean: about the point's own) is not taken on trust; those
        // taken as lit are checked by the draw below, which finds any such cluster that is
        // dark (it holds more than 1/LIT_CHECKS of the lit value) or is unlikely to miss
        // many small ones
        let near = cuts.iter().map(|c| luminance(c.shade.value)).sum::<f32>() / NEIGHBOURS as f32;
        let eps = self.error * CLUSTER_SHARE * (near + luminance(gp.known));
        let mut dark_checks = Brightest::default();
        // (running sums of the values taken as lit, for the checks drawn from them)
        let mut lit: Vec<(f32, u32)> = Vec::with_capacity(stops.len());
        let mut lit_sum = 0f32;
        for k in 0..stops.len() {
            if k + AHEAD < stops.len() {
                self.trees
                    .prefetch_light(cols, node(k + AHEAD).rep as usize);
            }
            let n = node(k);
            let i = n.intensity();
            let trust = stops[k].2;
            if trust == Trust::Behind {
                continue;
            }
            if trust == Trust::None {
                let (v, c, _, _) = self.trees.shadowed(cols, gp, n.rep as usize, stats, None);
                total += v * i;
                clamped += c * i;
                continue;
            }
            // (a lit one's ray is only built if it is drawn for a check; a dark one's is
            // traced when it is bright)
            let (v, c, ray) = if trust == Trust::Lit {
                let Some((v, c)) = self.trees.response(cols, gp, n.rep as usize) else {
                    continue;
                };
                (v, c, None)
            } else {
                let Some((e, r)) = self.trees.element(cols, gp, n.rep as usize) else {
                    continue;
                };
                (e.value * r, e.clamped_away * r, Some(e.shadow))
            };
            let (v, c) = (v * i, c * i);
            let l = luminance(v);
            let seen = if let (Some(ray), true) = (ray, l > eps) {
                stats.shadow_rays += 1;
                !cols.scene.occluded(&ray)
            } else if trust == Trust::Lit {
                lit_sum += l;
                lit.push((lit_sum, k as u32));
                true
            } else {
                dark_checks.offer(l, k);
                false
            };
            if seen {
                total += v;
                clamped += c;
            }
        }
        let evaluated = stops.len() as u32;
        let checks = stratified(&lit, rng.next_f32())
            .map(|k| (k, true))
            .chain(dark_checks.stops().map(|k| (k, false)));
        for (k, taken_lit) in checks {
            // (the element again: only the clusters checked need their rays)
            let Some((e, _)) = self.trees.element(cols, gp, node(k).rep as usize) else {
                continue;
            };
            stats.shadow_rays += 1;
            if cols.scene.occluded(&e.shadow) == taken_lit {
                return None;
            }
        }
        Some(Shade {
            value: total,
            clamped_away: clamped,
            evaluated,
        })
    }

    /// The cut of a gather point only some of whose neighbours are like it: their `cuts`
    /// give the starting cut, which is then refined as a lightcut (bounds, shadow rays).
    /// Their visibility is not used: one side of an edge says little of the other.
    pub fn shade_seeded(
        &self,
        cols: &Columns,
        gp: &GatherPoint,
        cuts: [&CutRecord; NEIGHBOURS],
        stats: &mut RayStats,
    ) -> Shade {
        let mut start = Vec::with_capacity(cuts.iter().map(|c| c.len()).max().unwrap_or(0));
        self.guided_walk(cuts, |ti, ni, _| start.push((ti, ni)));
        self.refine_from(cols, gp, &start, stats, None)
    }

    /// Shades a `w`×`h` image of gather points (at most one per pixel; `None` where a pixel
    /// has none to shade here) with full cuts every `spacing` pixels in x and y (and on the
    /// last row and column). Between them: reconstruction cuts where the four samples around
    /// a point are [`similar`] to it, cuts refined from the similar ones' where only some
    /// are, full cuts where none is. `rng(pixel)` gives each pixel its random numbers.
    /// Returns the shades (default where there is no point) and the rays traced.
    pub fn shade_image(
        &self,
        cols: &Columns,
        gps: &[Option<GatherPoint>],
        (w, h): (usize, usize),
        spacing: usize,
        rng: &(dyn Fn(usize) -> Pcg32 + Sync),
    ) -> (Vec<Shade>, RayStats) {
        use rayon::prelude::*;
        assert_eq!(gps.len(), w * h, "one entry per pixel");
        let s = spacing.max(1);
        let on_grid = |x: usize, y: usize| {
            (x.is_multiple_of(s) || x + 1 == w) && (y.is_multiple_of(s) || y + 1 == h)
        };
        let mut shades = vec![Shade::default(); w * h];
        let mut stats = RayStats::default();
        // bands of rows, so that only a band's grid cuts are held at once (its last grid row
        // is cut again as the next band's first)
        let band = 16 * s;
        let mut y_begin = 0;
        while y_begin < h {
            let y_end = (y_begin + band).min(h - 1);
            let last = y_end == h - 1;
            let grid: Vec<Option<CutRecord>> = (y_begin * w..(y_end + 1) * w)
                .into_par_iter()
                .map(|px| {
                    let gp = gps[px].as_ref().filter(|_| on_grid(px % w, px / w))?;
                    let mut st = RayStats::default();
                    let (_, mut rec) = self.shade_recorded(cols, gp, &mut st);
                    rec.stats = st;
                    Some(rec)
                })
                .collect();
            let record = |x: usize, y: usize| grid[(y - y_begin) * w + x].as_ref();
            let out_end = if last { h } else { y_end };
            let done: Vec<(usize, Shade, RayStats)> = (y_begin * w..out_end * w)
                .into_par_iter()
                .filter_map(|px| {
                    let (x, y) = (px % w, px / w);
                    let gp = gps[px].as_ref()?;
                    if let Some(r) = record(x, y) {
                        return Some((px, r.shade, r.stats));
                    }
                    let mut st = RayStats::default();
                    let (x0, y0) = (x / s * s, y / s * s);
                    let (x1, y1) = ((x0 + s).min(w - 1), (y0 + s).min(h - 1));
                    let like: Vec<&CutRecord> = [(x0, y0), (x1, y0), (x0, y1), (x1, y1)]
                        .into_iter()
                        .filter(|&(cx, cy)| {
                            gps[cy * w + cx].as_ref().is_some_and(|g| similar(gp, g))
                        })
                        .filter_map(|(cx, cy)| record(cx, cy))
                        .collect();
                    let cuts = || [0, 1, 2, 3].map(|i| like[i % like.len()]);
                    let mut rng = rng(px);
                    let sh = match like.len() {
                        0 => self.shade_deterministic(cols, gp, &mut st, None),
                        NEIGHBOURS => self
                            .shade_reconstructed(cols, gp, cuts(), &mut rng, &mut st)
                            .unwrap_or_else(|| self.shade_seeded(cols, gp, cuts(), &mut st)),
                        _ => self.shade_seeded(cols, gp, cuts(), &mut st),
                    };
                    Some((px, sh, st))
                })
                .collect();
            for (px, sh, st) in done {
                shades[px] = sh;
                stats.add(&st);
            }
            if last {
                break;
            }
            y_begin = y_end;
        }
        (shades, stats)
    }
}

/// Pixels between the full cuts of reconstruction cuts. Against 8 on the cbox and the
/// interior (100k lights, `manylights bench lightcuts`), 4 was both faster (fewer points
/// whose neighbours differ from them get full cuts) and closer to brute force.
pub const RECONSTRUCTION_SPACING: usize = 4;

/// Lightcuts with reconstruction cuts as a solver over the whole image: per camera sample,
/// the points alone in their pixel are shaded together by [`Lightcuts::shade_image`] (a
/// reconstruction cut needs its neighbours'), the points of pixels with several for that
/// sample (specular chains) by full cuts.
pub struct Reconstruct {
    pub lc: Lightcuts,
    /// Pixels between full cuts ([`RECONSTRUCTION_SPACING`]).
    pub spacing: usize,
}

impl Reconstruct {
    pub fn new(lc: Lightcuts) -> Reconstruct {
        Reconstruct {
            lc,
            spacing: RECONSTRUCTION_SPACING,
        }
    }
}

impl Solver for Reconstruct {
    fn name(&self) -> String {
        "lightcuts".into()
    }

    fn scope(&self) -> Scope {
        Scope::Image
    }

    fn solve(&self, cols: &Columns, set: &GatherSet, run: &SolveRun) -> Solved {
        use rayon::prelude::*;
        let (w, h) = (set.width, set.height);
        // the cuts' random numbers, per pixel and camera sample
        let rng_of = |px: usize, k: u32| {
            Pcg32::new(hash3(run.seed, px as u64, run.pass as u64), 8 + k as u64)
        };
        let mut out = Solved::default();
        let spp = set.sample.iter().max().map_or(0, |&k| k + 1);
        for k in 0..spp {
            if run.cancel.load(Ordering::Relaxed) {
                out.cancelled = true;
                break;
            }
            let (grid, others) = split_single(
                w * h,
                (0..set.len())
                    .filter(|&i| set.sample[i] == k)
                    .map(|i| (set.pixel[i] as usize, set.points[i])),
            );
            let (shades, st) = self
                .lc
                .shade_image(cols, &grid, (w, h), self.spacing, &|px| rng_of(px, k));
            out.stats.add(&st);
            let rest: Vec<(usize, Rgb, Shade, RayStats)> = others
                .par_iter()
                .map(|(px, gp)| {
                    let mut st = RayStats::default();
                    let sh = self.lc.shade_deterministic(cols, gp, &mut st, None);
                    (*px, gp.weight, sh, st)
                })
                .collect();
            let all = shades
                .into_iter()
                .enumerate()
                .filter_map(|(px, sh)| grid[px].as_ref().map(|g| (px, g.weight, sh)))
                .chain(rest.into_iter().map(|(px, wt, sh, st)| {
                    out.stats.add(&st);
                    (px, wt, sh)
                }));
            let mut contributions = Vec::new();
            for (px, weight, sh) in all {
                contributions.push(PixelShade {
                    pixel: px as u32,
                    value: weight * sh.value,
                    clamped_away: luminance(weight * sh.clamped_away),
                    evaluated: sh.evaluated as f64,
                    points: 1,
                });
            }
            out.pixels.append(&mut contributions);
            (run.progress)(k as u64 + 1, spp as u64);
        }
        out
    }
}
