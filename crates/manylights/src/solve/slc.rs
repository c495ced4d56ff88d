//! Stochastic lightcuts (Yuksel 2019): the cut is formed from the clusters' bounds alone,
//! and each cluster is shaded by one light drawn from its subtree in proportion to the
//! children's bounds, divided by its probability — unbiased, free of the representatives'
//! correlated structure, converging with samples.
//!
//! Parameters: `error` (relative threshold of the cut, default 0.02), `max_cut` (default
//! 64: a small cut gives about the same error in a quarter to a half of the time).

use super::cut::CLUSTER_SHARE;
use super::lighttree::{cluster_bound, LightTrees};
use super::{PointSolver, Shade, Subset};
use crate::gather::GatherPoint;
use crate::math::{luminance, Rgb};
use crate::sampling::Pcg32;
use crate::stats::RayStats;
use crate::vpl::Columns;
use std::collections::BinaryHeap;

/// Stochastic lightcuts over a pass's light trees.
pub struct StochasticLightcuts {
    pub trees: LightTrees,
    /// Relative error threshold of the cut.
    pub error: f32,
    /// Largest cut (clusters, one light drawn from each).
    pub max_cut: usize,
}

/// A cluster of the cut being formed.
#[derive(Clone, Copy)]
struct Entry {
    bound: f32,
    tree: u16,
    node: u32,
}

super::order_by_bound!(Entry);

impl StochasticLightcuts {
    /// The stochastic cut at `gp`: clusters from the bounds, one light drawn per cluster.
    pub fn shade_at(
        &self,
        cols: &Columns,
        gp: &GatherPoint,
        rng: &mut Pcg32,
        stats: &mut RayStats,
    ) -> Shade {
        // cut from the bounds alone; a cluster whose bound is infinite (its box holds the
        // point, at a receiver the geometry clamp cannot cap) is always split, and the
        // threshold comes from the finite bounds — else an infinite total would stop the
        // cut at once and leave huge clusters to one sample each (fireflies)
        let mut heap = BinaryHeap::new();
        let mut cut: Vec<(u16, u32)> = Vec::new();
        // (radiance the point has from elsewhere counts in the total: see
        // [`GatherPoint::known`])
        let mut total_bound = luminance(gp.known);
        let finite = |b: f32| if b.is_finite() { b } else { 0.0 };
        for (ti, t) in self.trees.trees.iter().enumerate() {
            let b = cluster_bound(gp, t.kind, &t.nodes[0], cols.clamp.bound());
            total_bound += finite(b);
            heap.push(Entry {
                bound: b,
                tree: ti as u16,
                node: 0,
            });
        }
        while let Some(top) = heap.peek() {
            let leaf = self.trees.trees[top.tree as usize].nodes[top.node as usize].is_leaf();
            if leaf
                || (top.bound.is_finite() && top.bound <= self.error * CLUSTER_SHARE * total_bound)
                || cut.len() + heap.len() >= self.max_cut
            {
                let e = heap.pop().unwrap();
                cut.push((e.tree, e.node));
                continue;
            }
            let e = heap.pop().unwrap();
            let t = &self.trees.trees[e.tree as usize];
            let n = &t.nodes[e.node as usize];
            total_bound -= finite(e.bound);
            for ci in [e.node as usize + 1, n.right as usize] {
                let b = cluster_bound(gp, t.kind, &t.nodes[ci], cols.clamp.bound());
                total_bound += finite(b);
                heap.push(Entry {
                    bound: b,
                    tree: e.tree,
                    node: ci as u32,
                });
            }
        }
        let mut total = Rgb::ZERO;
        let mut clamped = Rgb::ZERO;
        // for the share clamp: the point VPLs drawn, (value, 1/p), and Σ 1/p over the lights
        // drawn that face the point (an unbiased count of those brute force sums)
        let mut spiky = Vec::new();
        let mut count = 0f64;
        for &(ti, ni) in &cut {
            let t = &self.trees.trees[ti as usize];
            let mut i = ni as usize;
            let mut p = 1.0f32;
            // descend: children chosen in proportion to their bounds (intensity if both 0)
            while !t.nodes[i].is_leaf() {
                let (a, b) = (i + 1, t.nodes[i].right as usize);
                let mut wa = cluster_bound(gp, t.kind, &t.nodes[a], cols.clamp.bound());
                let mut wb = cluster_bound(gp, t.kind, &t.nodes[b], cols.clamp.bound());
                if !(wa.is_finite() && wb.is_finite()) || wa + wb <= 0.0 {
                    wa = luminance(t.nodes[a].intensity());
                    wb = luminance(t.nodes[b].intensity());
                }
                if wa + wb <= 0.0 {
                    p = 0.0;
                    break;
                }
                let pa = wa / (wa + wb);
                if rng.next_f32() < pa {
                    p *= pa;
                    i = a;
                } else {
                    p *= 1.0 - pa;
                    i = b;
                }
            }
            if p > 0.0 {
                let j = t.nodes[i].rep as usize;
                let (v, c, facing) = self.trees.eval_facing(cols, gp, j, stats);
                let int = self.trees.intensity[j];
                total += v * int / p;
                clamped += c * int / p;
                if facing {
                    count += 1.0 / p as f64;
                }
                if cols.relative_clamp.is_some() && v != Rgb::ZERO {
                    let point = cols.vls.lights[j].is_point_vpl();
                    if point || p < 1.0 {
                        spiky.push((v * int, 1.0 / p, point));
                    }
                }
            }
        }
        // as brute force cuts each light's share and the matrix methods each
        // representative's: a glossy VPL drawn with a small probability is a firefly
        let before = total;
        total = super::share_clamp(cols, total, &spiky, count, cut.len());
        clamped += before - total;
        Shade {
            value: total,
            clamped_away: clamped,
            evaluated: cut.len() as u32,
        }
    }
}

impl PointSolver for StochasticLightcuts {
    fn name(&self) -> String {
        "slc".into()
    }

    fn shade(
        &self,
        cols: &Columns,
        gp: &GatherPoint,
        _subset: Subset,
        rng: &mut Pcg32,
        stats: &mut RayStats,
    ) -> Shade {
        self.shade_at(cols, gp, rng, stats)
    }
}
