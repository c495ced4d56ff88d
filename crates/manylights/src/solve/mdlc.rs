//! Multidimensional lightcuts (Walter et al. 2006): a pixel's many gather points (from
//! anti-aliasing, depth of field, motion, glossy splitting) are clustered into a gather
//! tree, and a cut is chosen through the product of the gather tree and the light tree:
//! each (gather cluster, light cluster) pair is shaded by one pair of representatives,
//! scaled by the gather cluster's weight and the light cluster's intensity. Pairs are
//! refined — on the side with the larger bounds — until every pair's error bound is below
//! the cluster share of `error` × the pixel total. Sixteen gather points then cost a small
//! multiple of one, instead of sixteen times.
//!
//! Gather clusters hold diffuse gather points (their bound is ρ/π × a cosine bound); other
//! gather points are shaded on their own by lightcuts.

use super::cut::CLUSTER_SHARE;
use super::lightcuts::Lightcuts;
use super::lighttree::{LtNode, TreeKind, ALT_REPS};
use super::{PixelShade, PointSolver, Scope, SolveRun, Solved, Solver, Subset};
use crate::gather::{GatherPoint, GatherSet};
use crate::material::bound::max_cos_box_in;
use crate::material::Bsdf;
use crate::math::cone::cos_sub_clamped;
use crate::math::{luminance, prefetch, Bounds3, Frame, Rgb};
use crate::sampling::rng::hash3;
use crate::sampling::Pcg32;
use crate::stats::RayStats;
use crate::vpl::Columns;
use glam::Vec3;
use std::collections::BinaryHeap;

/// A node of a pixel's gather tree.
#[derive(Clone, Copy, Debug)]
struct GNode {
    b: Bounds3,
    /// Cone of shading normals (axis, cosine of half angle).
    axis: Vec3,
    cos_half: f32,
    /// Σ weights of its gather points, and the largest diffuse albedo among them.
    weight: Rgb,
    albedo_max: Rgb,
    rep: u32,
    /// Second child (the first follows); u32::MAX for a leaf.
    right: u32,
    /// Its gather points: positions lo..hi of the tree-ordered index.
    lo: u32,
    hi: u32,
}

fn albedo(gp: &GatherPoint) -> Rgb {
    match gp.bsdf.bsdf {
        Bsdf::Diffuse { reflectance } => reflectance,
        _ => Rgb::ZERO,
    }
}

/// Normal of a gather point facing the viewer (two-sided surfaces flip).
fn facing_normal(gp: &GatherPoint) -> Vec3 {
    let n = gp.shading_normal();
    if n.dot(gp.wo) < 0.0 {
        -n
    } else {
        n
    }
}

fn build_gather(
    gps: &[GatherPoint],
    idx: &mut [u32],
    base: u32,
    out: &mut Vec<GNode>,
    seed: u64,
) -> usize {
    let me = out.len();
    let mut b = Bounds3::EMPTY;
    let mut weight = Rgb::ZERO;
    let mut amax = Rgb::ZERO;
    let mut axis = Vec3::ZERO;
    for &i in idx.iter() {
        let g = &gps[i as usize];
        b.extend(g.p);
        weight += g.weight;
        amax = amax.max(albedo(g));
        axis += facing_normal(g);
    }
    let axis = axis.normalize_or_zero();
    let axis = if axis == Vec3::ZERO { Vec3::Z } else { axis };
    let cos_half = idx
        .iter()
        .map(|&i| axis.dot(facing_normal(&gps[i as usize])))
        .fold(1.0f32, f32::min)
        .clamp(-1.0, 1.0);
    out.push(GNode {
        b,
        axis,
        cos_half: if cos_half < 1.0 {
            (cos_half - 1e-4).max(-1.0)
        } else {
            cos_half
        },
        weight,
        albedo_max: amax,
        rep: idx[0],
        right: u32::MAX,
        lo: base,
        hi: base + idx.len() as u32,
    });
    if idx.len() == 1 {
        return me;
    }
    let ext = b.diagonal();
    let a = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    // halves at the median along the longest axis (the children order their own halves)
    let mid = idx.len() / 2;
    idx.select_nth_unstable_by(mid, |&p, &q| {
        gps[p as usize].p[a].total_cmp(&gps[q as usize].p[a])
    });
    let (l, r) = idx.split_at_mut(mid);
    let li = build_gather(gps, l, base, out, seed);
    let ri = build_gather(gps, r, base + mid as u32, out, seed);
    // representative: in proportion to the children's weights
    let (wl, wr) = (luminance(out[li].weight), luminance(out[ri].weight));
    let u =
        (hash3(seed, out[li].rep as u64, out[ri].rep as u64) >> 40) as f32 / (1u64 << 24) as f32;
    out[me].rep = if wl + wr <= 0.0 || u * (wl + wr) < wl {
        out[li].rep
    } else {
        out[ri].rep
    };
    out[me].right = ri as u32;
    me
}

struct Pair {
    bound: f32,
    g: u32,
    /// The gather point shading this pair: a position in the tree-ordered index.
    gpos: u32,
    tree: u16,
    l: u32,
    /// L(rep gather, rep light) with visibility; the pair's estimate is the gather weight ⊙
    /// that ⊙ the light intensity (recomputed when popped: a smaller entry moves faster
    /// through the heap).
    value: Rgb,
}

/// A pair's estimate: gather weight ⊙ representative response ⊙ light intensity (the same
/// expression when a pair is pushed and popped, so the running total cancels exactly).
#[inline]
fn pair_estimate(g: &GNode, value: Rgb, l: &LtNode) -> Rgb {
    g.weight * value * l.intensity()
}

super::order_by_bound!(Pair);

/// Share of the pixel error target each pair's bound may take. Pairs are many more per pixel
/// than a single point's clusters and share gather representatives, so their errors add up
/// more: a quarter of lightcuts' share keeps the cbox and interior tests within the target
/// (tests/lightcuts.rs); the 1024-emitter box still has 16% of pixels between 2% and 6%.
pub const MDLC_SHARE: f32 = CLUSTER_SHARE * 0.25;

/// Per-pixel shading with multidimensional lightcuts.
pub struct Mdlc {
    /// The light trees and the cut's threshold; also what shades the non-diffuse points.
    pub lc: Lightcuts,
    /// Samples per pair of the final cut, 1 ..= 1 + [`ALT_REPS`]: each shades another of
    /// the light node's representatives (drawn, like the first, in proportion to intensity;
    /// see [`super::lighttree::LightTree::rep`]) at a gather point of its own. One pair of
    /// representatives per pair lets a light cluster's deviation repeat over every gather
    /// point of the pixel that meets it (and over the neighbouring pixels whose cuts hold the
    /// same cluster); the samples average it down for one shadow ray each, without the
    /// heap's work of more pairs. [`Mdlc::new`] picks them by the threshold.
    pub samples: f32,
}

impl Mdlc {
    /// MDLC over `lc`'s trees, with [`Mdlc::samples_for`] its threshold.
    pub fn new(lc: Lightcuts) -> Mdlc {
        Mdlc {
            samples: Self::samples_for(lc.error),
            lc,
        }
    }

    /// Samples per final pair for a cut threshold, on average: 1 up to 0.125, then 8 × the
    /// threshold, 4 from 0.5 (a pair takes the floor or the ceiling of a fractional count at
    /// random, so that the cost grows smoothly with the threshold). Measured on the cbox
    /// (300k lights, 32 gather points per pixel, error × seconds at equal images): at
    /// 0.5–0.7, 4 samples do 20% better than one sample does at its best threshold
    /// (0.16–0.24); at 0.16 one or two samples are best, four 16% worse; at 0.02 four samples
    /// double the time for no gain — the cut is near exact there.
    pub fn samples_for(error: f32) -> f32 {
        (error * 8.0).clamp(1.0, (1 + ALT_REPS) as f32)
    }

    /// Bound on Σ over the pair's gather points (weighted) and lights of the contributions.
    fn bound(&self, cols: &Columns, g: &GNode, kind: TreeKind, l: &LtNode) -> f32 {
        let i = l.intensity();
        let lb = l.bounds();
        if kind == TreeKind::Directional {
            // incident directions −dir for dir in the node's box of unit vectors
            let f = Frame::from_normal(g.axis);
            let c = max_cos_box_in(&f, -lb.max, -lb.min);
            let cos = cos_sub_clamped(c, g.cos_half);
            return luminance(g.weight * g.albedo_max * i) * crate::math::FRAC_1_PI * cos;
        }
        // directions from the gather box to the light box: the Minkowski difference
        let (rmin, rmax) = if kind == TreeKind::Omni {
            l.radii()
        } else {
            (0.0, 0.0)
        };
        let rv = Vec3::splat(rmax);
        let dmin = lb.min - rv - g.b.max;
        let dmax = lb.max + rv - g.b.min;
        let gap = (lb.min - g.b.max).max(g.b.min - lb.max).max(Vec3::ZERO);
        let d2 = gap.length_squared();
        let f = Frame::from_normal(g.axis);
        let cos_r = cos_sub_clamped(max_cos_box_in(&f, dmin, dmax), g.cos_half);
        if cos_r <= 0.0 {
            return 0.0;
        }
        let mut geo = if rmax > 0.0 {
            crate::vpl::vsl_geometry_bound(d2, rmin, rmax)
        } else if d2 > 0.0 {
            1.0 / d2
        } else {
            f32::INFINITY
        };
        let b = cols.clamp.bound();
        if kind == TreeKind::Oriented {
            let w = l.axis();
            let fw = Frame::from_normal(w);
            // directions from lights to gather points: −(difference box)
            let c = max_cos_box_in(&fw, -dmax, -dmin);
            geo *= cos_sub_clamped(c, l.cos_half.clamp(-1.0, 1.0));
        }
        let m = luminance(g.weight * g.albedo_max * i) * crate::math::FRAC_1_PI;
        let mut v = m * cos_r * geo;
        if b.is_finite() {
            // clamped elements are at most I·ρ/π·b each
            v = v.min(m * b);
        }
        if v.is_nan() {
            f32::INFINITY
        } else {
            v
        }
    }

    /// The light's response at the gather point (per unit intensity, with visibility).
    fn eval(&self, cols: &Columns, gp: &GatherPoint, j: usize, stats: &mut RayStats) -> Rgb {
        self.lc.trees.eval(cols, gp, j, stats).0
    }

    /// Σ_i weight_i ⊙ radiance_i over the pixel's gather points; also returns the number of
    /// (gather cluster, light cluster) pairs evaluated.
    pub fn shade_pixel(
        &self,
        cols: &Columns,
        gps: &[GatherPoint],
        rng: &mut Pcg32,
        stats: &mut RayStats,
    ) -> (Rgb, u32) {
        let mut total = Rgb::ZERO;
        let mut pairs = 0u32;
        // non-diffuse gather points: ordinary lightcuts each
        let mut diffuse: Vec<GatherPoint> = Vec::with_capacity(gps.len());
        for gp in gps {
            if matches!(gp.bsdf.bsdf, Bsdf::Diffuse { .. }) {
                diffuse.push(*gp);
            } else {
                let sh = self.lc.shade(cols, gp, Subset::ALL, rng, stats);
                total += gp.weight * sh.value;
                pairs += sh.evaluated;
            }
        }
        if diffuse.is_empty() {
            return (total, pairs);
        }
        let mut nodes = Vec::with_capacity(2 * diffuse.len());
        let mut order: Vec<u32> = (0..diffuse.len() as u32).collect();
        build_gather(&diffuse, &mut order, 0, &mut nodes, rng.next_u32() as u64);
        // prefix sums of gather weights in tree order: a random point of a gather cluster in
        // proportion to weight. Each pair draws its own gather representative, so that the
        // deviation of one representative does not repeat over every light cluster paired
        // with it (which makes errors add up linearly instead of cancelling).
        let mut cum = Vec::with_capacity(order.len() + 1);
        cum.push(0f32);
        for &o in &order {
            let w = luminance(diffuse[o as usize].weight).max(0.0);
            cum.push(cum.last().unwrap() + w);
        }
        let pick = |g: &GNode, key: u64| -> u32 {
            let (lo, hi) = (g.lo as usize, g.hi as usize);
            let (a, b) = (cum[lo], cum[hi]);
            let u = (hash3(key, lo as u64, hi as u64) >> 40) as f32 / (1u64 << 24) as f32;
            let t = a + u * (b - a);
            // the point k with cum[k] <= t < cum[k + 1]. Where the weights are equal (a box
            // filter, first hits) cum is linear and u itself says where: start there and
            // walk; a binary search only if that is more than a few points off
            let mut k = lo + ((u * (hi - lo) as f32) as usize).min(hi - lo - 1);
            for _ in 0..4 {
                if k + 1 < hi && cum[k + 1] <= t {
                    k += 1;
                } else if k > lo && cum[k] > t {
                    k -= 1;
                } else {
                    return k as u32;
                }
            }
            let k = cum[lo + 1..=hi].partition_point(|&c| c <= t);
            (lo + k.min(hi - lo - 1)) as u32
        };
        let point = |pos: u32| &diffuse[order[pos as usize] as usize];
        let trees = &self.lc.trees;
        let mut heap = BinaryHeap::new();
        let mut est_total = Rgb::ZERO;
        let mut key = rng.next_u32() as u64;
        let push = |heap: &mut BinaryHeap<Pair>,
                    est_total: &mut Rgb,
                    pairs: &mut u32,
                    g: u32,
                    gpos: u32,
                    tree: u16,
                    l: u32,
                    value: Rgb| {
            let gn = &nodes[g as usize];
            let t = &trees.trees[tree as usize];
            let ln = &t.nodes[l as usize];
            *est_total += pair_estimate(gn, value, ln);
            *pairs += 1;
            let leaf = gn.right == u32::MAX && ln.is_leaf();
            if !ln.is_leaf() {
                // read if the pair is refined on its light side
                prefetch(t.nodes.as_ptr().wrapping_add(l as usize + 1));
                prefetch(t.nodes.as_ptr().wrapping_add(ln.right as usize));
            }
            heap.push(Pair {
                bound: if leaf {
                    0.0
                } else {
                    self.bound(cols, gn, t.kind, ln)
                },
                g,
                gpos,
                tree,
                l,
                value,
            });
        };
        for (ti, t) in trees.trees.iter().enumerate() {
            key = key.wrapping_add(1);
            let gpos = pick(&nodes[0], key);
            let v = self.eval(cols, point(gpos), t.nodes[0].rep as usize, stats);
            push(
                &mut heap,
                &mut est_total,
                &mut pairs,
                0,
                gpos,
                ti as u16,
                0,
                v,
            );
        }
        let eps = self.lc.error * MDLC_SHARE;
        // the pixel's radiance from elsewhere (see [`GatherPoint::known`])
        let known: Rgb = diffuse.iter().map(|g| g.weight * g.known).sum();
        while let Some(top) = heap.peek() {
            if top.bound <= eps * luminance(est_total + known)
                || pairs as usize >= self.lc.max_cut * 4
            {
                break;
            }
            let p = heap.pop().unwrap();
            let gn = nodes[p.g as usize];
            let t = &trees.trees[p.tree as usize];
            let ln = &t.nodes[p.l as usize];
            est_total -= pair_estimate(&gn, p.value, ln);
            pairs -= 1;
            // refine the side whose box is larger (a leaf cannot be refined)
            let refine_light = if gn.right == u32::MAX {
                true
            } else if ln.is_leaf() {
                false
            } else {
                ln.bounds().diagonal().length_squared() >= gn.b.diagonal().length_squared()
            };
            if refine_light {
                for c in [p.l + 1, ln.right] {
                    let cn = &t.nodes[c as usize];
                    // the child keeping the light representative keeps the pair's gather one
                    let (gpos, v) = if cn.rep == ln.rep {
                        (p.gpos, p.value)
                    } else {
                        key = key.wrapping_add(1);
                        let gpos = pick(&gn, key);
                        (gpos, self.eval(cols, point(gpos), cn.rep as usize, stats))
                    };
                    push(
                        &mut heap,
                        &mut est_total,
                        &mut pairs,
                        p.g,
                        gpos,
                        p.tree,
                        c,
                        v,
                    );
                }
            } else {
                for c in [p.g + 1, gn.right] {
                    let cg = &nodes[c as usize];
                    let (gpos, v) = if (cg.lo..cg.hi).contains(&p.gpos) {
                        (p.gpos, p.value)
                    } else {
                        key = key.wrapping_add(1);
                        let gpos = pick(cg, key);
                        (gpos, self.eval(cols, point(gpos), ln.rep as usize, stats))
                    };
                    push(
                        &mut heap,
                        &mut est_total,
                        &mut pairs,
                        c,
                        gpos,
                        p.tree,
                        p.l,
                        v,
                    );
                }
            }
        }
        // the final pairs' further samples (see [`Mdlc::samples`]): light representative k
        // of the pair's light node at a gather point of its own, drawn like the first
        let ns = self.samples.clamp(1.0, (1 + ALT_REPS) as f32);
        if ns > 1.0 {
            for p in heap.into_vec() {
                if !(p.bound > 0.0) {
                    continue;
                }
                key = key.wrapping_add(1);
                let u = (hash3(key, p.l as u64, 0x5a) >> 40) as f32 / (1u64 << 24) as f32;
                let ns = ((ns + u) as usize).min(1 + ALT_REPS);
                let t = &trees.trees[p.tree as usize];
                for k in 1..ns {
                    self.lc
                        .trees
                        .prefetch_light(cols, t.rep(p.l as usize, k) as usize);
                }
                let gn = &nodes[p.g as usize];
                let mut sum = p.value;
                for k in 1..ns {
                    key = key.wrapping_add(1);
                    let gpos = pick(gn, key);
                    sum += self.eval(cols, point(gpos), t.rep(p.l as usize, k) as usize, stats);
                }
                let ln = &t.nodes[p.l as usize];
                est_total += pair_estimate(gn, sum / ns as f32 - p.value, ln);
                pairs += (ns - 1) as u32;
            }
        }
        (total + est_total, pairs)
    }
}

impl Solver for Mdlc {
    fn name(&self) -> String {
        "mdlc".into()
    }

    fn scope(&self) -> Scope {
        Scope::Tile
    }

    /// Each pixel's gather points in one cut ([`Mdlc::shade_pixel`]), with the pixel's
    /// random numbers.
    fn solve(&self, cols: &Columns, set: &GatherSet, run: &SolveRun) -> Solved {
        let mut out = Solved::default();
        for (px, range) in set.pixel_spans() {
            let mut rng = run.pixel_rng(px);
            let (value, pairs) =
                self.shade_pixel(cols, &set.points[range], &mut rng, &mut out.stats);
            out.pixels.push(PixelShade {
                pixel: px as u32,
                value,
                clamped_away: 0.0,
                evaluated: pairs as f64,
                points: 1,
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manylight::{pass_lights, LightOptions};
    use crate::solve::lighttree::build_trees;

    /// The pair bound is never below the pair's true (unshadowed) contribution.
    #[test]
    fn pair_bounds_are_conservative() {
        let root =
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cbox/cbox.xml");
        let mut d = crate::scene::load_desc(&root, &Default::default()).unwrap();
        d.film.width = 16;
        d.film.height = 16;
        let s = crate::scene::build::build(d).unwrap();
        let opts = LightOptions {
            vpls: 3000,
            ..Default::default()
        };
        let vls = pass_lights(&s, &s.camera, &opts, s.integrator.max_depth, 1, 0);
        let ctx = Columns::new(&s, &vls);
        let md = Mdlc::new(Lightcuts::new(
            build_trees(&vls, &ctx.cache, 3.5, 1),
            0.02,
            1000,
        ));
        let lc = &md.lc;
        let mut sampler = crate::sampling::Sampler::new(crate::sampling::SamplerKind::Sobol);
        let mut st = RayStats::default();
        let mut rng = Pcg32::new(3, 3);
        let mut checked = 0;
        for y in 0..16 {
            for x in 0..16 {
                let mut pts = Vec::new();
                for k in 0..8 {
                    let ray = s.camera.sample_ray(x, y, k, 0, &mut sampler);
                    for mut gp in
                        crate::gather::trace(&s, &ray, &mut sampler, &mut st, false).points
                    {
                        gp.weight /= 8.0;
                        if matches!(gp.bsdf.bsdf, Bsdf::Diffuse { .. }) {
                            pts.push(gp);
                        }
                    }
                }
                if pts.is_empty() {
                    continue;
                }
                let mut nodes = Vec::new();
                let mut idx: Vec<u32> = (0..pts.len() as u32).collect();
                build_gather(&pts, &mut idx, 0, &mut nodes, 1);
                for t in &lc.trees.trees {
                    for _ in 0..6 {
                        let gi = rng.next_u32() as usize % nodes.len();
                        let li = rng.next_u32() as usize % t.nodes.len();
                        let b = md.bound(&ctx, &nodes[gi], t.kind, &t.nodes[li]);
                        // gather points below gi, lights below li
                        let mut gs = vec![gi];
                        let mut gl = Vec::new();
                        while let Some(i) = gs.pop() {
                            if nodes[i].right == u32::MAX {
                                gl.push(nodes[i].rep as usize)
                            } else {
                                gs.push(i + 1);
                                gs.push(nodes[i].right as usize)
                            }
                        }
                        let mut ls = vec![li];
                        let mut ll = Vec::new();
                        while let Some(i) = ls.pop() {
                            if t.nodes[i].is_leaf() {
                                ll.push(t.nodes[i].rep as usize)
                            } else {
                                ls.push(i + 1);
                                ls.push(t.nodes[i].right as usize)
                            }
                        }
                        let mut sum = Rgb::ZERO;
                        for &g in &gl {
                            for &j in &ll {
                                if let Some(e) = crate::vpl::element(&ctx, &pts[g], j) {
                                    sum += pts[g].weight * e.value;
                                }
                            }
                        }
                        assert!(
                            luminance(sum) <= b * 1.001 + 1e-7,
                            "pair ({gi}, {li}) in {:?}: sum {} above bound {b}",
                            t.kind,
                            luminance(sum)
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 100);
    }
}
