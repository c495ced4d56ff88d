//! Matrix row-column sampling (Hašan, Pellacini & Bala 2007).
//!
//! 1. Evaluate `rows` full rows, stratified over the image: the reduced columns ρ_j.
//! 2. Cluster the lights on (ρ_j / ‖ρ_j‖, weight ‖ρ_j‖) by top-down splitting of the
//!    costliest cluster ([`super::cluster`]) into `columns` clusters.
//! 3. Per cluster draw a representative k with probability ∝ ‖ρ_k‖ (plus a little uniform
//!    choice) and add its full column scaled by 1 / p_k: an unbiased estimate of the sum of
//!    all columns for every gather point.
//!
//! The automatic mode (an open problem in the paper) picks rows and columns from a budget:
//! for time, a probe of a few rows measures the cost of one matrix element and a quarter of
//! the budget goes to rows; what the rows really cost then plans the columns for what is
//! left, and the column phase corrects the plan by timing itself on one point in 16 (see
//! `timed_columns`; the predicted error reported is that of the clustering most points
//! got); for error,
//! clusters are split until the predicted relative error of the reduced sum,
//! √(Σ cost / 2) / ‖Σ ρ‖, is below the target.

use super::cluster::{self, Points, Stop};
use super::{
    for_each_point, normalise_columns, prepare_reps, reduced_columns, sample_rows, shade_reps,
    start_clusters, Budget, Rep, Report, Settings, Solution,
};
use crate::gather::GatherSet;
use crate::sampling::Pcg32;
use crate::stats::RayStats;
use crate::vpl::Columns;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// The clustering and representatives of MRCS for given reduced columns (normalised in
/// place), refined from the clusters `start` makes: `(light, weight)` per cluster and the
/// predicted relative error.
pub(super) fn clusters_and_reps(
    x: &mut [f32],
    dim: usize,
    max_clusters: usize,
    error: Option<f32>,
    defensive: f32,
    start: impl FnOnce(&Points) -> Vec<cluster::Cluster>,
    rng: &mut Pcg32,
) -> (Vec<(u32, f32)>, f64) {
    let w = normalise_columns(x, dim);
    let points = Points { dim, x, w: &w };
    let n = points.len();
    let start = start(&points);
    let s2 = cluster::norm2_of_sum(&points, &start);
    let total_cost = match error {
        Some(e) => 2.0 * (e as f64).powi(2) * s2,
        None => 0.0,
    };
    let clusters = cluster::refine(
        &points,
        start,
        Stop {
            max_clusters: max_clusters.clamp(1, n.max(1)),
            total_cost,
        },
        rng,
    );
    let predicted = predicted(cluster::total_cost(&clusters), s2);
    let reps = clusters
        .iter()
        .map(|c| cluster::pick_representative(&w, c, defensive as f64, rng))
        .collect();
    (reps, predicted)
}

/// The predicted relative error of the reduced sum, √(Σ cost / 2) / ‖Σ ρ‖, from the
/// clusters' total cost and ‖Σ ρ‖².
fn predicted(total_cost: f64, s2: f64) -> f64 {
    if s2 > 0.0 {
        (total_cost / 2.0 / s2).sqrt()
    } else {
        0.0
    }
}

/// Seconds per matrix element in the column phase: 32 runs of 64 consecutive points (the
/// column phase's tasks, coherent as they are), 64 lights drawn as representatives are (in
/// proportion to what the probe rows saw of them, `seen`).
fn column_probe(cols: &Columns, gset: &GatherSet, seen: &[f32], rng: &mut Pcg32) -> f64 {
    let n = cols.vls.len() as u32;
    let total: f64 = seen.iter().map(|&v| v as f64).sum();
    let reps: Vec<(u32, f32)> = (0..64)
        .map(|k| {
            if !(total > 0.0) {
                return (rng.next_u32() % n, 1.0);
            }
            // stratified over the CDF of `seen`
            let u = (k as f64 + rng.next_f32() as f64) / 64.0 * total;
            let mut acc = 0f64;
            let j = seen
                .iter()
                .position(|&v| {
                    acc += v as f64;
                    acc > u
                })
                .unwrap_or(seen.len() - 1);
            (j as u32, 1.0)
        })
        .collect();
    let n_gp = gset.points.len();
    let pts: Vec<usize> = (0..32)
        .flat_map(|_| {
            let start = rng.next_u32() as usize % n_gp;
            (start..start + 64).map(move |i| i % n_gp)
        })
        .collect();
    let reps = prepare_reps(cols, &reps);
    let t = Instant::now();
    let (_, _, _) = for_each_point(
        pts.len(),
        &|_, _| {},
        &AtomicBool::new(false),
        &|i, rays| shade_reps(cols, &gset.points[pts[i]], &reps, rays),
    );
    t.elapsed().as_secs_f64() / (pts.len() * reps.len()) as f64
}

/// The time budget's clustering and column phase. The clustering is refined to twice the
/// planned columns with its history kept, and every cluster it made gets a representative.
/// One gather point in 16 (every 16th task) is shaded with the planned clustering, which
/// measures what a representative really costs here; the other points, in three
/// interleaved rounds, get the clustering (coarser or finer, at most the refinement's) that
/// fits the time left at the cost measured so far. Each point's estimate is unbiased
/// whatever clustering it gets.
#[allow(clippy::too_many_arguments)]
fn timed_columns(
    cols: &Columns,
    gset: &GatherSet,
    s: &Settings,
    budget: f64,
    t0: Instant,
    mut x: Vec<f32>,
    row_idx: &[usize],
    columns: usize,
    stats: RayStats,
    row_seconds: f64,
    rng: &mut Pcg32,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancel: &AtomicBool,
) -> Solution {
    let n = cols.vls.len();
    let n_gp = gset.points.len();
    let tc = Instant::now();
    let dim = row_idx.len();
    let w = normalise_columns(&mut x, dim);
    let points = Points { dim, x: &x, w: &w };
    let start = start_clusters(cols, &points, columns, s.defensive);
    let s2 = cluster::norm2_of_sum(&points, &start);
    let tree = cluster::refine_tree(
        start,
        Stop {
            max_clusters: (2 * columns).clamp(1, n.max(1)),
            total_cost: 0.0,
        },
        |c| cluster::split(&points, c, rng),
    );
    let reps: Vec<(u32, f32)> = tree
        .nodes
        .iter()
        .map(|c| cluster::pick_representative(&w, c, s.defensive as f64, rng))
        .collect();
    let reps = prepare_reps(cols, &reps);
    let cluster_seconds = tc.elapsed().as_secs_f64();
    drop(x);
    let tcol = Instant::now();
    // rounds of interleaved tasks, each covering the whole image: the planned clustering
    // on every 16th task, then the rest in three rounds, each sized on the cost per
    // representative per point measured so far (a moment of noise on a shared machine
    // then moves one round's clustering, not the image's)
    const TASK: usize = 64;
    const ROUNDS: usize = 3;
    let mut rounds: Vec<Vec<usize>> = vec![Vec::new(); 1 + ROUNDS];
    for i in 0..n_gp {
        let t = i / TASK;
        rounds[if t.is_multiple_of(16) {
            0
        } else {
            1 + t % ROUNDS
        }]
        .push(i);
    }
    let all_chunks: u64 = rounds.iter().map(|r| r.len().div_ceil(TASK) as u64).sum();
    let (mut values, mut evaluated) = (vec![crate::math::Rgb::ZERO; n_gp], vec![0u32; n_gp]);
    let (mut cancelled, mut offset) = (false, 0u64);
    let (mut spent, mut elements) = (0f64, 0f64);
    let mut k = columns;
    for (q, pts) in rounds.iter().enumerate() {
        if q > 0 {
            let per = spent / elements.max(1.0);
            let todo: usize = rounds[q..].iter().map(|r| r.len()).sum();
            let left = budget - t0.elapsed().as_secs_f64();
            k = ((0.97 * left / (todo.max(1) as f64 * per)).max(1.0) as usize).min(n.max(1));
        }
        let reps_k: Vec<Rep> = tree.cut(k).iter().map(|&i| reps[i as usize]).collect();
        let t = Instant::now();
        let (v, e, c) = for_each_point(
            pts.len(),
            &|d, _| progress(d + offset, all_chunks),
            cancel,
            &|i, rays| shade_reps(cols, &gset.points[pts[i]], &reps_k, rays),
        );
        spent += t.elapsed().as_secs_f64();
        elements += (pts.len() * reps_k.len()) as f64;
        offset += pts.len().div_ceil(TASK) as u64;
        cancelled |= c;
        for (j, &i) in pts.iter().enumerate() {
            values[i] = v[j];
            evaluated[i] = e[j];
        }
    }
    // the predicted error of the last round's clustering (most points get about it)
    let cost: f64 = tree
        .cut(k)
        .iter()
        .map(|&i| tree.nodes[i as usize].cost)
        .sum();
    let predicted_error = predicted(cost, s2);
    Solution::new(
        (values, evaluated, cancelled),
        stats,
        Report {
            rows: row_idx.len(),
            columns: elements / n_gp.max(1) as f64,
            row_seconds,
            cluster_seconds,
            column_seconds: tcol.elapsed().as_secs_f64(),
            predicted_error,
        },
    )
}

pub(super) fn solve(
    cols: &Columns,
    gset: &GatherSet,
    s: &Settings,
    rng: &mut Pcg32,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancel: &AtomicBool,
) -> Solution {
    let t0 = Instant::now();
    let mut stats = RayStats::default();
    let n = cols.vls.len();
    let n_gp = gset.points.len();
    let (mut rows, mut columns) = (s.rows, s.columns);
    let mut error = None;
    let time = match s.budget {
        Some(Budget::Time(t)) if n > 0 && n_gp > 0 => Some(t as f64),
        Some(Budget::Error(e)) => {
            error = Some(e);
            columns = n;
            None
        }
        _ => None,
    };
    if let Some(t) = time {
        // a probe of 8 rows sizes the rows to a quarter of the budget
        let probe = sample_rows(gset, 8, rng);
        let tp = Instant::now();
        reduced_columns(cols, gset, &probe, false, &mut stats);
        let per_row_element = tp.elapsed().as_secs_f64() / (probe.len() * n).max(1) as f64;
        rows = ((0.25 * t / (n as f64 * per_row_element)) as usize).clamp(16, 2000);
    }
    let row_idx = sample_rows(gset, rows, rng);
    let tr = Instant::now();
    let (mut x, _) = reduced_columns(cols, gset, &row_idx, false, &mut stats);
    let row_seconds = tr.elapsed().as_secs_f64();
    if let Some(t) = time {
        // the columns get what is left, sized on what a row element really cost; a column
        // element costs about as much (its shadow ray dominates), and the short column
        // probe's ratio to a row element is trusted only within [0.5, 3]
        let r = row_idx.len().max(1);
        let per_row_element = row_seconds / (r * n).max(1) as f64;
        let seen: Vec<f32> = x.chunks(r).map(|c| c.iter().sum()).collect();
        let per_col_element = column_probe(cols, gset, &seen, rng)
            .clamp(0.5 * per_row_element, 3.0 * per_row_element);
        let rest = t - t0.elapsed().as_secs_f64();
        // clustering costs a few percent; the columns get the remainder
        columns = ((0.85 * rest / (n_gp as f64 * per_col_element)).max(1.0) as usize).clamp(1, n);
    }
    if let Some(t) = time {
        return timed_columns(
            cols,
            gset,
            s,
            t,
            t0,
            x,
            &row_idx,
            columns,
            stats,
            row_seconds,
            rng,
            progress,
            cancel,
        );
    }
    let tc = Instant::now();
    // (with an error budget, the start is planned for the columns asked for)
    let planned = if error.is_some() { s.columns } else { columns };
    let (reps, predicted) = clusters_and_reps(
        &mut x,
        row_idx.len(),
        columns,
        error,
        s.defensive,
        |p| start_clusters(cols, p, planned, s.defensive),
        rng,
    );
    drop(x);
    let reps = prepare_reps(cols, &reps);
    let cluster_seconds = tc.elapsed().as_secs_f64();
    let tcol = Instant::now();
    let columns_out = for_each_point(n_gp, progress, cancel, &|i, rays| {
        shade_reps(cols, &gset.points[i], &reps, rays)
    });
    Solution::new(
        columns_out,
        stats,
        Report {
            rows: row_idx.len(),
            columns: reps.len() as f64,
            row_seconds,
            cluster_seconds,
            column_seconds: tcol.elapsed().as_secs_f64(),
            predicted_error: predicted,
        },
    )
}
