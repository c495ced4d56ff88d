//! LightSlice (Ou & Pellacini 2011): one global clustering of the lights, refined
//! differently in each slice of the image.
//!
//! 1. The gather points are cut into `rows` slices of nearby position and normal (median
//!    splits of the largest slice along its widest axis); each slice gives one row.
//! 2. The lights are clustered on all rows, as in MRCS, into `columns / 2` clusters.
//! 3. Per slice, the global clusters are split further — on the rows of the slice and its
//!    nearest neighbour slices only, since one row alone is too little to cluster on — into
//!    `columns` clusters, and representatives are drawn on those local reduced columns.
//!
//! A gather point evaluates its slice's representatives: the same number of shadow rays as
//! MRCS with `columns`, spent where its neighbourhood needs them.

use super::cluster::{self, Points, Stop};
use super::{
    for_each_point, normalise_columns, prepare_reps, reduced_columns, shade_reps, start_clusters,
    Report, Settings, Solution,
};
use crate::gather::GatherSet;
use crate::sampling::Pcg32;
use crate::stats::RayStats;
use crate::vpl::Columns;
use rayon::prelude::*;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// Neighbour slices (the slice itself included) whose rows refine a slice's clusters.
const NEIGHBOURS: usize = 10;
/// Weight of the normal against position (scene diagonal = 1) when slicing.
const NORMAL_WEIGHT: f32 = 0.15;

fn key(cols: &Columns, gp: &crate::gather::GatherPoint) -> [f32; 6] {
    let b = &cols.scene.geometry.bounds;
    let inv = 1.0 / b.diagonal().length().max(1e-12);
    let p = (gp.p - b.min) * inv;
    let n = gp.shading_normal() * NORMAL_WEIGHT;
    [p.x, p.y, p.z, n.x, n.y, n.z]
}

/// Slices of gather points: repeatedly halves the slice with most points at the median of
/// its widest key axis.
pub(super) fn slices(keys: &[[f32; 6]], count: usize) -> Vec<Vec<u32>> {
    cluster::median_split(keys, (0..keys.len() as u32).collect(), count)
}

pub(super) fn solve(
    cols: &Columns,
    gset: &GatherSet,
    s: &Settings,
    rng: &mut Pcg32,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancel: &AtomicBool,
) -> Solution {
    let mut stats = RayStats::default();
    let n = cols.vls.len();
    let n_gp = gset.points.len();
    let keys: Vec<[f32; 6]> = gset.points.iter().map(|gp| key(cols, gp)).collect();
    let sl = slices(&keys, s.rows.max(1));
    let mut slice_of = vec![0u32; n_gp];
    for (k, members) in sl.iter().enumerate() {
        for &g in members {
            slice_of[g as usize] = k as u32;
        }
    }
    // one row per slice, and the slice's centre for finding neighbours
    let rows: Vec<usize> = sl
        .iter()
        .map(|m| m[(rng.next_u32() as usize) % m.len().max(1)] as usize)
        .collect();
    let centres: Vec<[f32; 6]> = sl
        .iter()
        .map(|m| {
            let mut c = [0f32; 6];
            for &g in m {
                for a in 0..6 {
                    c[a] += keys[g as usize][a];
                }
            }
            c.map(|v| v / m.len().max(1) as f32)
        })
        .collect();
    let r = rows.len();
    let tr = Instant::now();
    let (mut x, _) = reduced_columns(cols, gset, &rows, false, &mut stats);
    let row_seconds = tr.elapsed().as_secs_f64();

    let tc = Instant::now();
    let w = normalise_columns(&mut x, r);
    let points = Points {
        dim: r,
        x: &x,
        w: &w,
    };
    let global = cluster::refine(
        &points,
        start_clusters(cols, &points, s.columns, s.defensive),
        Stop {
            max_clusters: (s.columns / 2).clamp(1, n.max(1)),
            total_cost: 0.0,
        },
        rng,
    );
    let seeds: Vec<u64> = (0..r).map(|_| rng.next_u32() as u64).collect();
    // the lights renumbered so that each global cluster is a contiguous range (position
    // q holds light perm[q]), and the reduced matrix row by row in that order (ρ = x w):
    // a slice then reads its neighbours' rows as streams and its clusters' members in order
    let perm: Vec<u32> = global
        .iter()
        .flat_map(|c| c.members.iter().copied())
        .collect();
    let mut ranges = Vec::with_capacity(global.len());
    let mut at = 0u32;
    for c in &global {
        ranges.push(at..at + c.members.len() as u32);
        at += c.members.len() as u32;
    }
    let w_perm: Vec<f32> = perm.iter().map(|&j| w[j as usize]).collect();
    // (a transpose in bands of 8 rows: each light's 8 values are one read)
    const BAND: usize = 8;
    let mut by_row = vec![0f32; n * r];
    by_row
        .par_chunks_mut((n * BAND).max(1))
        .enumerate()
        .for_each(|(b, band)| {
            let k0 = b * BAND;
            let rows_here = band.len() / n.max(1);
            for (q, &j) in perm.iter().enumerate() {
                let j = j as usize;
                let src = &x[j * r + k0..j * r + k0 + rows_here];
                for (m, &v) in src.iter().enumerate() {
                    band[m * n + q] = v * w[j];
                }
            }
        });
    let local_reps: Vec<Vec<super::Rep>> = (0..r)
        .into_par_iter()
        .map(|k| {
            let mut near: Vec<(f32, usize)> = centres
                .iter()
                .enumerate()
                .map(|(o, c)| {
                    let d: f32 = c
                        .iter()
                        .zip(&centres[k])
                        .map(|(a, b)| (a - b).powi(2))
                        .sum();
                    (d, o)
                })
                .collect();
            near.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
            let dims: Vec<usize> = near.iter().take(NEIGHBOURS).map(|p| p.1).collect();
            let d = dims.len();
            let rows_of = |m: usize| &by_row[dims[m] * n..(dims[m] + 1) * n];
            // the local reduced columns are ρ_j restricted to the neighbour rows; they are
            // never stored whole: the local norms and the start clusters' sums come from
            // passes along the rows, and a cluster's points are gathered when it is split
            let mut lw = vec![0f32; n];
            for m in 0..d {
                for (a, &v) in lw.iter_mut().zip(rows_of(m)) {
                    *a += v * v;
                }
            }
            lw.iter_mut().for_each(|a| *a = a.sqrt());
            // with x = ρ / ‖ρ‖ and w = ‖ρ‖: W = Q = Σ w and S = Σ ρ
            let start: Vec<cluster::Cluster> = ranges
                .iter()
                .map(|range| {
                    let (a, b) = (range.start as usize, range.end as usize);
                    let weight: f64 = lw[a..b].iter().map(|&v| v as f64).sum();
                    let s2: f64 = (0..d)
                        .map(|m| {
                            rows_of(m)[a..b]
                                .iter()
                                .map(|&v| v as f64)
                                .sum::<f64>()
                                .powi(2)
                        })
                        .sum();
                    cluster::Cluster::without_sums(
                        range.clone().collect(),
                        (2.0 * (weight * weight - s2)).max(0.0),
                        weight,
                    )
                })
                .collect();
            let mut lrng = Pcg32::new(seeds[k], 0x51);
            let (mut px, mut pw) = (Vec::new(), Vec::new());
            let local = cluster::refine_with(
                start,
                Stop {
                    max_clusters: s.columns.clamp(1, n.max(1)),
                    total_cost: 0.0,
                },
                |c| {
                    // the cluster's points, numbered 0.. in member order
                    px.clear();
                    pw.clear();
                    for &q in &c.members {
                        let q = q as usize;
                        let wq = lw[q];
                        let inv = if wq > 0.0 { 1.0 / wq } else { 0.0 };
                        px.extend((0..d).map(|m| rows_of(m)[q] * inv));
                        pw.push(wq);
                    }
                    let pts = Points {
                        dim: d,
                        x: &px,
                        w: &pw,
                    };
                    let own = cluster::Cluster::without_sums(
                        (0..c.members.len() as u32).collect(),
                        c.cost,
                        c.weight,
                    );
                    let (mut a, mut b) = cluster::split(&pts, &own, &mut lrng)?;
                    for part in [&mut a, &mut b] {
                        part.members
                            .iter_mut()
                            .for_each(|i| *i = c.members[*i as usize]);
                    }
                    Some((a, b))
                },
            );
            // the neighbourhood's few rows judge a light's importance noisily: draw from an
            // equal mixture of the local and the global norms (unbiased either way)
            let reps: Vec<(u32, f32)> = local
                .iter()
                .map(|c| {
                    let (q, wt) = cluster::pick_mixture(
                        &[&lw, &w_perm],
                        &c.members,
                        s.defensive as f64,
                        &mut lrng,
                    );
                    (perm[q as usize], wt)
                })
                .collect();
            prepare_reps(cols, &reps)
        })
        .collect();
    drop(x);
    let cluster_seconds = tc.elapsed().as_secs_f64();
    let tcol = Instant::now();
    // slice by slice: the points of a task share their representatives (coherent)
    let order: Vec<u32> = sl.concat();
    let (v, e, c) = for_each_point(n_gp, progress, cancel, &|k, rays| {
        let i = order[k] as usize;
        let reps = &local_reps[slice_of[i] as usize];
        shade_reps(cols, &gset.points[i], reps, rays)
    });
    let mut values = vec![crate::math::Rgb::ZERO; n_gp];
    let mut evaluated = vec![0u32; n_gp];
    for (k, &i) in order.iter().enumerate() {
        values[i as usize] = v[k];
        evaluated[i as usize] = e[k];
    }
    let columns_out = (values, evaluated, c);
    let mean_cols =
        local_reps.iter().map(|v| v.len() as f64).sum::<f64>() / local_reps.len().max(1) as f64;
    Solution::new(
        columns_out,
        stats,
        Report {
            rows: r,
            columns: mean_cols,
            row_seconds,
            cluster_seconds,
            column_seconds: tcol.elapsed().as_secs_f64(),
            predicted_error: 0.0,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slices_partition_the_points_into_equal_halves() {
        let mut rng = Pcg32::new(4, 4);
        let keys: Vec<[f32; 6]> = (0..1000)
            .map(|_| std::array::from_fn(|_| rng.next_f32()))
            .collect();
        let s = slices(&keys, 64);
        assert_eq!(s.len(), 64);
        let mut seen = vec![false; 1000];
        for m in &s {
            assert!((15..=16).contains(&m.len()), "{}", m.len());
            for &g in m {
                assert!(!seen[g as usize]);
                seen[g as usize] = true;
            }
        }
        assert!(seen.iter().all(|&b| b));
    }
}
