//! Clustering of weighted points, the engine of the matrix methods (Hašan et al. 2007).
//!
//! Each light `j` is a point `x_j` (its reduced column, or a variant of it) with a weight
//! `w_j`. A cluster's cost is the sum over its pairs
//!
//! ```text
//! cost(C) = Σ_{j,l ∈ C} w_j w_l ‖x_j − x_l‖²  =  2 (W·Q − ‖S‖²),
//! W = Σ w_j,  Q = Σ w_j ‖x_j‖²,  S = Σ w_j x_j,
//! ```
//!
//! so it is known from three running sums. For MRCS, `x_j = ρ_j / ‖ρ_j‖` and `w_j = ‖ρ_j‖`:
//! then `cost(C) / 2` is exactly the variance (summed over the reduced rows) of the
//! estimate `W_C x_k` with the representative k drawn with probability `w_k / W_C` — the
//! clustering minimises the error of the reduced matrix's estimate.
//!
//! Clusters are refined top-down: the cluster of highest cost is split by projecting its
//! points on a random line and cutting the sorted projections where the two halves' costs,
//! measured along the line, sum least (not at the median). A split never raises the total cost: the
//! cross pairs it removes are non-negative.

use crate::sampling::Pcg32;
use std::collections::BinaryHeap;

/// Points stored column by column: point `j` is `x[j*dim .. (j+1)*dim]`.
pub struct Points<'a> {
    pub dim: usize,
    pub x: &'a [f32],
    pub w: &'a [f32],
}

impl Points<'_> {
    #[inline]
    pub fn point(&self, j: u32) -> &[f32] {
        let j = j as usize;
        &self.x[j * self.dim..(j + 1) * self.dim]
    }
    pub fn len(&self) -> usize {
        self.w.len()
    }
    pub fn is_empty(&self) -> bool {
        self.w.is_empty()
    }
}

#[derive(Clone, Debug)]
pub struct Cluster {
    pub members: Vec<u32>,
    pub cost: f64,
    /// Σ w over the members.
    pub weight: f64,
    /// Q = Σ w ‖x‖² and S = Σ w x over the members (`s` empty when not kept): a split
    /// sums its smaller half and gets the larger one by difference.
    pub q: f64,
    pub s: Vec<f64>,
}

impl Cluster {
    /// A cluster known by its cost and weight only (its splits sum both halves).
    pub fn without_sums(members: Vec<u32>, cost: f64, weight: f64) -> Cluster {
        Cluster {
            members,
            cost,
            weight,
            q: 0.0,
            s: Vec::new(),
        }
    }

    /// The cluster of `members` from its sums; a single light costs nothing.
    fn from_sums(members: Vec<u32>, weight: f64, q: f64, s: Vec<f64>) -> Cluster {
        let s2: f64 = s.iter().map(|v| v * v).sum();
        let cost = if members.len() < 2 {
            0.0
        } else {
            (2.0 * (weight * q - s2)).max(0.0)
        };
        Cluster {
            members,
            cost,
            weight,
            q,
            s,
        }
    }
}

#[inline]
fn dot32(a: &[f32], b: &[f32]) -> f32 {
    // eight lanes of partial sums: vectorises
    let mut acc = [0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut t: f32 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    for v in acc {
        t += v;
    }
    t
}

/// (W, Q, S) over `members`: S in f32 over blocks of 64 members (vectorises), summed in
/// f64 between blocks.
fn sums(points: &Points, members: &[u32]) -> (f64, f64, Vec<f64>) {
    let dim = points.dim;
    let mut s = vec![0f64; dim];
    let mut block = vec![0f32; dim];
    let (mut w, mut q) = (0f64, 0f64);
    for chunk in members.chunks(64) {
        for &j in chunk {
            let wj = points.w[j as usize];
            if wj == 0.0 {
                continue;
            }
            let x = points.point(j);
            w += wj as f64;
            q += wj as f64 * dot32(x, x) as f64;
            for (b, &xk) in block.iter_mut().zip(x) {
                *b += wj * xk;
            }
        }
        for (a, b) in s.iter_mut().zip(block.iter_mut()) {
            *a += *b as f64;
            *b = 0.0;
        }
    }
    (w, q, s)
}

/// The cluster of `members` with its cost, weight and sums. Large clusters are summed in
/// parallel, in fixed blocks added in order (the same result on any number of threads).
pub fn cluster(points: &Points, members: Vec<u32>) -> Cluster {
    const BLOCK: usize = 4096;
    let (w, q, s) = if members.len() * points.dim > 1 << 16 && members.len() > BLOCK {
        use rayon::prelude::*;
        let parts: Vec<(f64, f64, Vec<f64>)> =
            members.par_chunks(BLOCK).map(|c| sums(points, c)).collect();
        let mut s = vec![0f64; points.dim];
        let (mut w, mut q) = (0f64, 0f64);
        for (pw, pq, ps) in parts {
            w += pw;
            q += pq;
            s.iter_mut().zip(&ps).for_each(|(a, b)| *a += b);
        }
        (w, q, s)
    } else {
        sums(points, &members)
    };
    Cluster::from_sums(members, w, q, s)
}

/// Splits a cluster in two along a random line (see the module notes); None when it
/// cannot be split (one member). The cut minimises the summed cost of the two halves'
/// projections on the line (O(1) per candidate from running sums); the halves' true costs
/// are then computed in full.
pub fn split(points: &Points, c: &Cluster, rng: &mut Pcg32) -> Option<(Cluster, Cluster)> {
    let m = c.members.len();
    if m < 2 {
        return None;
    }
    let dim = points.dim;
    let mut dir = vec![0f32; dim];
    for d in dir.iter_mut() {
        // Box–Muller: a Gaussian direction is uniform on the sphere
        let u1 = rng.next_f32().max(1e-12);
        let u2 = rng.next_f32();
        *d = (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos();
    }
    let project = |&j: &u32| (dot32(points.point(j), &dir), j);
    let mut proj: Vec<(f32, u32)> = if m * dim > 1 << 16 {
        use rayon::prelude::*;
        c.members.par_iter().map(project).collect()
    } else {
        c.members.iter().map(project).collect()
    };
    proj.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    // 1-D cost of a side: W Σ w p² − (Σ w p)²  (members of zero weight add nothing)
    let (mut wt, mut pt, mut qt) = (0f64, 0f64, 0f64);
    for &(p, j) in &proj {
        let wj = points.w[j as usize] as f64;
        wt += wj;
        pt += wj * p as f64;
        qt += wj * (p as f64) * (p as f64);
    }
    let (mut wl, mut pl, mut ql) = (0f64, 0f64, 0f64);
    let mut best = (f64::INFINITY, 0usize);
    for k in 0..m - 1 {
        let (p, j) = proj[k];
        let wj = points.w[j as usize] as f64;
        wl += wj;
        pl += wj * p as f64;
        ql += wj * (p as f64) * (p as f64);
        // never cut between equal projections: they could not be told apart
        if p == proj[k + 1].0 {
            continue;
        }
        let (wr, pr, qr) = (wt - wl, pt - pl, qt - ql);
        let cost = (wl * ql - pl * pl).max(0.0) + (wr * qr - pr * pr).max(0.0);
        if cost < best.0 {
            best = (cost, k);
        }
    }
    if !best.0.is_finite() {
        // every projection equal: halve by count so that refinement still progresses
        best.1 = m / 2 - 1;
    }
    let cut = best.1 + 1;
    let left: Vec<u32> = proj[..cut].iter().map(|p| p.1).collect();
    let right: Vec<u32> = proj[cut..].iter().map(|p| p.1).collect();
    if c.s.len() != dim {
        return Some((cluster(points, left), cluster(points, right)));
    }
    // the smaller half in full, the larger one as the parent less it
    let small_left = left.len() <= right.len();
    let (small, large) = if small_left {
        (left, right)
    } else {
        (right, left)
    };
    let a = cluster(points, small);
    let s: Vec<f64> = c.s.iter().zip(&a.s).map(|(p, q)| p - q).collect();
    let b = Cluster::from_sums(
        large,
        (c.weight - a.weight).max(0.0),
        (c.q - a.q).max(0.0),
        s,
    );
    Some(if small_left { (a, b) } else { (b, a) })
}

/// Cuts `items` (indices into `keys`) into `count` groups of nearby keys: repeatedly
/// halves the largest group at the median of its widest axis.
pub fn median_split<const N: usize>(
    keys: &[[f32; N]],
    items: Vec<u32>,
    count: usize,
) -> Vec<Vec<u32>> {
    let mut out: Vec<Vec<u32>> = vec![items];
    while out.len() < count {
        let (i, _) = out
            .iter()
            .enumerate()
            .max_by_key(|(_, s)| s.len())
            .expect("at least one group");
        if out[i].len() < 2 {
            break;
        }
        let mut s = std::mem::take(&mut out[i]);
        let mut lo = [f32::INFINITY; N];
        let mut hi = [f32::NEG_INFINITY; N];
        for &g in &s {
            for a in 0..N {
                lo[a] = lo[a].min(keys[g as usize][a]);
                hi[a] = hi[a].max(keys[g as usize][a]);
            }
        }
        let axis = (0..N)
            .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
            .unwrap_or(0);
        let mid = s.len() / 2;
        s.select_nth_unstable_by(mid, |&a, &b| {
            keys[a as usize][axis].total_cmp(&keys[b as usize][axis])
        });
        let right = s.split_off(mid);
        out[i] = s;
        out.push(right);
    }
    out
}

/// The lights worth a column alone: `w_j ≥ W / columns`, or `flux(j)` at least the
/// total's `1 / columns`.
pub fn heavy(points: &Points, columns: usize, flux: impl Fn(u32) -> f32) -> Vec<bool> {
    let n = points.len() as u32;
    let total: f64 = points.w.iter().map(|&v| v as f64).sum();
    let fluxes: Vec<f32> = (0..n).map(flux).collect();
    let all_flux: f64 = fluxes.iter().map(|&v| v as f64).sum();
    let per = 1.0 / columns.max(1) as f64;
    (0..n as usize)
        .map(|j| {
            let (w, f) = (points.w[j] as f64, fluxes[j] as f64);
            (total > 0.0 && w >= per * total) || (all_flux > 0.0 && f >= per * all_flux)
        })
        .collect()
}

/// Where refinement starts, so that its budget goes where the rows cannot judge well:
/// - a light worth a column alone — `w_j ≥ W / columns`, or a flux of at least the
///   total's `1 / columns` (a sun, a bright spot, even where no row saw it) — is a
///   cluster of its own: drawn from a cluster, it would carry the cluster's variance at
///   every point the rows did not see;
/// - the lights no row saw (`w_j = 0`) are `unseen` clusters of lights near each other
///   (`key`: a kind, a position or direction, the flux), drawn uniformly: mixed into clusters
///   of seen lights they could only be drawn by the defensive share, at weights
///   |C| / δ that make one visible light a splotch over every point it reaches;
/// - the rest is one cluster.
pub fn start(
    points: &Points,
    columns: usize,
    unseen: usize,
    key: impl Fn(u32) -> (u8, [f32; 3], f32),
) -> Vec<Cluster> {
    let n = points.len() as u32;
    let heavy = heavy(points, columns, |j| key(j).2);
    let (mut rest, mut zero, mut out) = (Vec::new(), Vec::new(), Vec::new());
    for j in 0..n {
        let w = points.w[j as usize];
        if heavy[j as usize] {
            out.push(cluster(points, vec![j]));
        } else if w == 0.0 {
            zero.push(j);
        } else {
            rest.push(j);
        }
    }
    if !zero.is_empty() {
        let mut kinds: Vec<(u8, Vec<u32>)> = Vec::new();
        let mut keys = Vec::with_capacity(zero.len());
        for (q, &j) in zero.iter().enumerate() {
            let (kind, p, _) = key(j);
            keys.push(p);
            match kinds.iter_mut().find(|k| k.0 == kind) {
                Some(k) => k.1.push(q as u32),
                None => kinds.push((kind, vec![q as u32])),
            }
        }
        let groups = unseen.max(kinds.len());
        for (_, items) in kinds {
            let share = ((groups * items.len()) as f64 / zero.len() as f64)
                .round()
                .max(1.0);
            for g in median_split(&keys, items, share as usize) {
                let members: Vec<u32> = g.iter().map(|&q| zero[q as usize]).collect();
                out.push(cluster(points, members));
            }
        }
    }
    if !rest.is_empty() {
        out.push(cluster(points, rest));
    }
    out
}

/// Max-heap entry by cost, then size (clusters without cost are split largest first:
/// their lights are the ones the rows did not see), then index.
struct ByCost(f64, usize, usize);
impl PartialEq for ByCost {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == std::cmp::Ordering::Equal
    }
}
impl Eq for ByCost {}
impl PartialOrd for ByCost {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for ByCost {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0
            .total_cmp(&o.0)
            .then(self.1.cmp(&o.1))
            .then(self.2.cmp(&o.2))
    }
}

/// When refinement stops.
#[derive(Clone, Copy, Debug)]
pub struct Stop {
    /// Largest number of clusters.
    pub max_clusters: usize,
    /// Stop once Σ cost ≤ this (0: only the count stops).
    pub total_cost: f64,
}

/// Splits the costliest cluster until `stop` holds or nothing can be split.
pub fn refine(
    points: &Points,
    clusters: Vec<Cluster>,
    stop: Stop,
    rng: &mut Pcg32,
) -> Vec<Cluster> {
    refine_with(clusters, stop, |c| split(points, c, rng))
}

/// [`refine`] with the split supplied (for points that are not stored as [`Points`]).
pub fn refine_with(
    clusters: Vec<Cluster>,
    stop: Stop,
    split: impl FnMut(&Cluster) -> Option<(Cluster, Cluster)>,
) -> Vec<Cluster> {
    refine_tree(clusters, stop, split).into_leaves()
}

/// A refinement with its history: every cluster it made (`nodes`, the start ones first)
/// and its splits in order, (parent, child, child) — so that the clustering after any
/// number of splits can be read back ([`Refinement::cut`]).
pub struct Refinement {
    pub nodes: Vec<Cluster>,
    pub start: usize,
    pub splits: Vec<(u32, u32, u32)>,
}

impl Refinement {
    /// The clusters (node indices) after as many splits as give `k` clusters (or all).
    pub fn cut(&self, k: usize) -> Vec<u32> {
        let mut live = vec![false; self.nodes.len()];
        live[..self.start].iter_mut().for_each(|l| *l = true);
        for &(p, a, b) in self.splits.iter().take(k.saturating_sub(self.start)) {
            live[p as usize] = false;
            live[a as usize] = true;
            live[b as usize] = true;
        }
        (0..self.nodes.len() as u32)
            .filter(|&i| live[i as usize])
            .collect()
    }

    /// The final clusters.
    pub fn into_leaves(self) -> Vec<Cluster> {
        let mut parent = vec![false; self.nodes.len()];
        for &(p, _, _) in &self.splits {
            parent[p as usize] = true;
        }
        self.nodes
            .into_iter()
            .zip(parent)
            .filter(|(_, p)| !p)
            .map(|(c, _)| c)
            .collect()
    }
}

/// [`refine_with`], keeping the history.
pub fn refine_tree(
    clusters: Vec<Cluster>,
    stop: Stop,
    mut split: impl FnMut(&Cluster) -> Option<(Cluster, Cluster)>,
) -> Refinement {
    let mut heap = BinaryHeap::new();
    let mut all: Vec<Cluster> = Vec::with_capacity(stop.max_clusters.max(clusters.len()));
    let mut splits = Vec::new();
    let mut total = 0f64;
    for c in clusters {
        total += c.cost;
        heap.push(ByCost(c.cost, c.members.len(), all.len()));
        all.push(c);
    }
    let start = all.len();
    let mut count = all.len();
    while count < stop.max_clusters {
        if stop.total_cost > 0.0 && total <= stop.total_cost {
            break;
        }
        let Some(ByCost(_, size, i)) = heap.pop() else {
            break;
        };
        if size < 2 {
            // the costliest cannot be split, so every other is a single light too
            break;
        }
        if let Some((a, b)) = split(&all[i]) {
            total += a.cost + b.cost - all[i].cost;
            splits.push((i as u32, all.len() as u32, all.len() as u32 + 1));
            for part in [a, b] {
                heap.push(ByCost(part.cost, part.members.len(), all.len()));
                all.push(part);
            }
            count += 1;
        }
    }
    Refinement {
        nodes: all,
        start,
        splits,
    }
}

/// ‖Σ_j w_j x_j‖² over every member of `clusters` (for MRCS, ‖Σ ρ‖²: the reduced sum's
/// squared norm), from the clusters' sums where they are kept.
pub fn norm2_of_sum(points: &Points, clusters: &[Cluster]) -> f64 {
    let mut s = vec![0f64; points.dim];
    for c in clusters {
        let own;
        let cs = if c.s.len() == points.dim {
            &c.s
        } else {
            own = sums(points, &c.members).2;
            &own
        };
        s.iter_mut().zip(cs).for_each(|(a, b)| *a += b);
    }
    s.iter().map(|v| v * v).sum()
}

/// Σ cost over clusters.
pub fn total_cost(clusters: &[Cluster]) -> f64 {
    clusters.iter().map(|c| c.cost).sum()
}

/// Draws a representative of `c`: with probability `(1 − δ) w_j / W + δ / |C|` (the
/// paper's `w_j / W` mixed with a little uniform choice, so that a light the sampled rows
/// did not see can still be picked and the estimate stays unbiased). Returns the light and
/// the weight `1 / p` its column is scaled by.
pub fn pick_representative(w: &[f32], c: &Cluster, defensive: f64, rng: &mut Pcg32) -> (u32, f32) {
    pick_mixture(&[w], &c.members, defensive, rng)
}

/// As [`pick_representative`], with the probability an equal mixture of `w_j / W` over
/// each weight array in `ws` that is not all zero on the cluster.
pub fn pick_mixture(ws: &[&[f32]], members: &[u32], defensive: f64, rng: &mut Pcg32) -> (u32, f32) {
    let m = members.len() as f64;
    let sums: Vec<f64> = ws
        .iter()
        .map(|w| members.iter().map(|&j| w[j as usize] as f64).sum())
        .collect();
    let live = sums.iter().filter(|&&s| s > 0.0).count();
    let delta = if live > 0 { defensive } else { 1.0 };
    let u = rng.next_f32() as f64;
    let mut acc = 0f64;
    let mut chosen = *members.last().expect("clusters are never empty");
    let mut p_chosen = 0f64;
    for &j in members {
        let mut p = delta / m;
        for (w, &s) in ws.iter().zip(&sums) {
            if s > 0.0 {
                p += (1.0 - delta) * w[j as usize] as f64 / (s * live as f64);
            }
        }
        acc += p;
        chosen = j;
        p_chosen = p;
        if u < acc {
            break;
        }
    }
    (chosen, (1.0 / p_chosen.max(1e-30)) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_cost(points: &Points, members: &[u32]) -> f64 {
        let mut c = 0f64;
        for &a in members {
            for &b in members {
                let d: f64 = points
                    .point(a)
                    .iter()
                    .zip(points.point(b))
                    .map(|(x, y)| (*x as f64 - *y as f64).powi(2))
                    .sum();
                c += points.w[a as usize] as f64 * points.w[b as usize] as f64 * d;
            }
        }
        c
    }

    fn random_points(n: usize, dim: usize, seed: u64) -> (Vec<f32>, Vec<f32>) {
        let mut rng = Pcg32::new(seed, 1);
        let x = (0..n * dim).map(|_| rng.next_f32()).collect();
        let w = (0..n)
            .map(|i| {
                if i % 7 == 0 {
                    0.0
                } else {
                    rng.next_f32() * 3.0
                }
            })
            .collect();
        (x, w)
    }

    #[test]
    fn cost_matches_the_pairwise_sum() {
        let (x, w) = random_points(60, 5, 3);
        let p = Points {
            dim: 5,
            x: &x,
            w: &w,
        };
        let members: Vec<u32> = (0..60).collect();
        let c = cluster(&p, members.clone());
        let b = brute_cost(&p, &members);
        assert!((c.cost - b).abs() <= 1e-6 * b, "{} vs {b}", c.cost);
    }

    #[test]
    fn splitting_never_increases_the_cost() {
        let (x, w) = random_points(500, 8, 9);
        let p = Points {
            dim: 8,
            x: &x,
            w: &w,
        };
        let mut rng = Pcg32::new(5, 5);
        let mut clusters = vec![cluster(&p, (0..500).collect())];
        let mut last = total_cost(&clusters);
        let root = last;
        let root_s = clusters[0].s.iter().map(|v| v * v).sum::<f64>().sqrt();
        for target in [2, 4, 16, 64, 200] {
            clusters = refine(
                &p,
                clusters,
                Stop {
                    max_clusters: target,
                    total_cost: 0.0,
                },
                &mut rng,
            );
            let t = total_cost(&clusters);
            assert!(t <= last * (1.0 + 1e-9), "cost rose from {last} to {t}");
            assert!(clusters.len() <= target);
            last = t;
            // every light in exactly one cluster
            let mut seen = vec![0u8; 500];
            for c in &clusters {
                for &j in &c.members {
                    seen[j as usize] += 1;
                }
                let b = brute_cost(&p, &c.members);
                // the running sums cancel: absolute error relative to the root's cost
                assert!(
                    (c.cost - b).abs() <= 1e-6 * b + 1e-9 * root,
                    "{} vs {b}",
                    c.cost
                );
                // the sums a split got by difference are the members' own (to the f32
                // rounding of S's blocks)
                let (w, q, s) = sums(&p, &c.members);
                assert!((c.weight - w).abs() <= 1e-9 * w.max(1.0));
                assert!((c.q - q).abs() <= 1e-6 * q.max(1.0));
                for (a, b) in c.s.iter().zip(&s) {
                    // (differences keep the root's rounding: absolute, on its scale)
                    assert!((a - b).abs() <= 1e-6 * root_s, "{a} vs {b}");
                }
            }
            assert!(seen.iter().all(|&s| s == 1));
        }
    }

    #[test]
    fn a_large_cluster_is_summed_in_parallel_as_in_series() {
        let (n, dim) = (9000, 12);
        let (x, w) = random_points(n, dim, 4);
        let p = Points { dim, x: &x, w: &w };
        let members: Vec<u32> = (0..n as u32).rev().collect();
        let c = cluster(&p, members.clone());
        let (w1, q1, s1) = sums(&p, &members);
        assert!((c.weight - w1).abs() <= 1e-9 * w1);
        assert!((c.q - q1).abs() <= 1e-9 * q1);
        for (a, b) in c.s.iter().zip(&s1) {
            assert!((a - b).abs() <= 1e-6 * b.abs().max(1.0), "{a} vs {b}");
        }
        // and the same on every run
        let again = cluster(&p, members);
        assert_eq!(c.s, again.s);
        assert_eq!(c.cost, again.cost);
    }

    #[test]
    fn the_split_is_the_best_cut_along_its_line() {
        // two well-separated groups on a line: any random direction separates them
        let dim = 3;
        let mut x = Vec::new();
        for i in 0..40 {
            let base = if i < 20 { 0.0 } else { 10.0 };
            x.extend_from_slice(&[base + (i % 3) as f32 * 0.01, base, base]);
        }
        let w = vec![1.0; 40];
        let p = Points { dim, x: &x, w: &w };
        let c = cluster(&p, (0..40).collect());
        let (a, b) = split(&p, &c, &mut Pcg32::new(1, 1)).unwrap();
        assert_eq!(a.members.len(), 20);
        assert_eq!(b.members.len(), 20);
        assert!(a.cost + b.cost < 1e-3 * c.cost);
    }

    #[test]
    fn representatives_are_drawn_with_the_stated_probability() {
        let w = [1.0f32, 3.0, 0.0, 4.0];
        let x = [0f32; 4];
        let p = Points {
            dim: 1,
            x: &x,
            w: &w,
        };
        let c = cluster(&p, vec![0, 1, 2, 3]);
        let mut rng = Pcg32::new(2, 2);
        let n = 200_000;
        let mut counts = [0u32; 4];
        let mut mean_w = [0f64; 4];
        for _ in 0..n {
            let (j, wt) = pick_representative(&w, &c, 0.1, &mut rng);
            counts[j as usize] += 1;
            mean_w[j as usize] = wt as f64;
        }
        for j in 0..4 {
            let p = 0.9 * w[j] as f64 / 8.0 + 0.1 / 4.0;
            let f = counts[j] as f64 / n as f64;
            assert!((f - p).abs() < 4.0 * (p * (1.0 - p) / n as f64).sqrt() + 1e-4);
            assert!((mean_w[j] - 1.0 / p).abs() < 1e-3 / p);
        }
    }

    #[test]
    fn start_isolates_heavy_lights_and_groups_unseen_ones_by_kind_and_place() {
        // 1000 lights: light 0 carries half the rows' weight, light 1 half the flux, every
        // third light was seen by no row (kind 0 on the left, kind 1 on the right)
        let n = 1000u32;
        let (x, mut w) = random_points(n as usize, 4, 9);
        for (j, v) in w.iter_mut().enumerate() {
            *v = if j % 3 == 2 { 0.0 } else { 1.0 };
        }
        w[0] = w.iter().sum::<f32>();
        let p = Points {
            dim: 4,
            x: &x,
            w: &w,
        };
        let key = |j: u32| {
            let kind = (j % 2) as u8;
            let flux = if j == 1 { n as f32 } else { 1.0 };
            (kind, [j as f32 + 1000.0 * kind as f32, 0.0, 0.0], flux)
        };
        let start = start(&p, 100, 8, key);
        let mut seen = vec![0u32; n as usize];
        for c in &start {
            for &j in &c.members {
                seen[j as usize] += 1;
            }
        }
        assert!(seen.iter().all(|&s| s == 1), "a partition");
        let single: Vec<u32> = start
            .iter()
            .filter(|c| c.members.len() == 1)
            .map(|c| c.members[0])
            .collect();
        assert_eq!(single, vec![0, 1]);
        let unseen: Vec<&Cluster> = start
            .iter()
            .filter(|c| c.members.len() > 1 && c.members.iter().all(|&j| w[j as usize] == 0.0))
            .collect();
        assert_eq!(unseen.len(), 8);
        for c in &unseen {
            // one kind each, and a contiguous run of places
            assert!(c.members.iter().all(|&j| j % 2 == c.members[0] % 2));
            let (lo, hi) = (
                c.members.iter().min().unwrap(),
                c.members.iter().max().unwrap(),
            );
            let inside = (0..n).filter(|j| j % 3 == 2 && j % 2 == lo % 2 && (lo..=hi).contains(&j));
            assert_eq!(inside.count(), c.members.len());
        }
        // the rest: one cluster of the seen lights
        assert_eq!(start.len(), 2 + 8 + 1);
    }

    #[test]
    fn a_refinement_can_be_cut_back_to_any_count() {
        let (x, w) = random_points(500, 6, 21);
        let p = Points {
            dim: 6,
            x: &x,
            w: &w,
        };
        let mut rng = Pcg32::new(5, 5);
        let tree = refine_tree(
            vec![cluster(&p, (0..500).collect())],
            Stop {
                max_clusters: 64,
                total_cost: 0.0,
            },
            |c| split(&p, c, &mut rng),
        );
        let mut last = f64::INFINITY;
        for k in [1, 2, 10, 33, 64] {
            let cut = tree.cut(k);
            assert_eq!(cut.len(), k);
            let mut seen = vec![false; 500];
            for &c in &cut {
                for &j in &tree.nodes[c as usize].members {
                    assert!(!seen[j as usize]);
                    seen[j as usize] = true;
                }
            }
            assert!(seen.iter().all(|&s| s), "a partition at {k}");
            // finer cuts never cost more
            let cost: f64 = cut.iter().map(|&c| tree.nodes[c as usize].cost).sum();
            assert!(cost <= last * (1.0 + 1e-9) + 1e-9, "{cost} > {last} at {k}");
            last = cost;
        }
        assert_eq!(tree.into_leaves().len(), 64);
    }
}
