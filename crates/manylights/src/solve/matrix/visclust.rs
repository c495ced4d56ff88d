//! Shading from every light, visibility from a few: visibility clustering (Davidovič,
//! Křivánek, Hašan, Slusallek & Bala 2010) and clustered visibility (Dong et al. 2009).
//!
//! A gather point sums the unshadowed contribution of every light, but traces one shadow
//! ray per cluster, to the cluster's representative, and lets its answer stand for every
//! member: `Σ_C V(x, rep_C) Σ_{j∈C} U(x, j)`. A cluster whose representative is hidden
//! costs one ray and no shading.
//!
//! - **VisClust** clusters on sampled rows of the matrix, refining a coarse k-means
//!   clustering (a quarter of the clusters): light j is the point
//!   `(V_kj Ũ_kj)_k / ‖Ũ_j‖` with weight `‖Ũ_j‖`, where Ũ is the unshadowed row k divided by
//!   the row's total — the L2 error of each pixel's *relative* value when lights of a
//!   cluster share visibility, as pairwise cluster cost ([`super::cluster`]).
//! - **KmeansVis** clusters by k-means on position and normal alone (no rows): the simple
//!   baseline.
//!
//! Directional lights and lights with a position are never mixed in one cluster.

use super::cluster::{self, Points, Stop};
use super::{for_each_point, reduced_columns, sample_rows, Method, Report, Settings};
use super::{normalise_columns, share_clamp, Solution};
use crate::gather::GatherSet;
use crate::math::Rgb;
use crate::sampling::Pcg32;
use crate::stats::RayStats;
use crate::vpl::Columns;
use crate::vpl::{element, visibility_ray, VirtualLights, VlKind};
use rayon::prelude::*;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// The two groups no cluster spans: lights with a position, directional lights.
fn groups(vls: &VirtualLights) -> [Vec<u32>; 2] {
    let mut g = [Vec::new(), Vec::new()];
    for (j, l) in vls.lights.iter().enumerate() {
        g[(l.kind == VlKind::Directional) as usize].push(j as u32);
    }
    g
}

/// Visibility clusters as (representative, members).
type VisClusters = Vec<(u32, Vec<u32>)>;

fn row_clusters(
    cols: &Columns,
    gset: &GatherSet,
    s: &Settings,
    rng: &mut Pcg32,
    stats: &mut RayStats,
) -> (VisClusters, usize, f64) {
    let rows = sample_rows(gset, s.rows, rng);
    let r = rows.len();
    let t = Instant::now();
    let (mut shadowed, mut open) = reduced_columns(cols, gset, &rows, true, stats);
    let row_seconds = t.elapsed().as_secs_f64();
    let n = cols.vls.len();
    // each row's total, so that every pixel counts by its relative error
    let mut total = vec![0f64; r];
    for j in 0..n {
        for k in 0..r {
            total[k] += shadowed[j * r + k] as f64;
        }
    }
    let inv: Vec<f32> = total
        .iter()
        .map(|&t| if t > 0.0 { (1.0 / t) as f32 } else { 0.0 })
        .collect();
    shadowed
        .par_chunks_mut(r.max(1))
        .zip(open.par_chunks_mut(r.max(1)))
        .for_each(|(sc, oc)| {
            for k in 0..sc.len() {
                sc[k] *= inv[k];
                oc[k] *= inv[k];
            }
        });
    let w = normalise_columns(&mut open, r);
    drop(open);
    shadowed
        .par_chunks_mut(r.max(1))
        .zip(w.par_iter())
        .for_each(|(c, &wj)| {
            if wj > 0.0 {
                c.iter_mut().for_each(|v| *v /= wj);
            }
        });
    let points = Points {
        dim: r,
        x: &shadowed,
        w: &w,
    };
    // start from a coarse spatial clustering: the rows see a few hundred points, and a light
    // hidden from all of them says nothing about where it is visible — its neighbours do
    let coarse = Settings {
        columns: (s.columns / 4).max(1),
        ..*s
    };
    // (a light worth a cluster alone, a sun, must not take another light's visibility)
    let heavy = cluster::heavy(&points, s.columns, |j| {
        crate::math::luminance(cols.vls.lights[j as usize].flux(&cols.scene.lights)).max(0.0)
    });
    let mut start: Vec<cluster::Cluster> = heavy
        .iter()
        .enumerate()
        .filter(|(_, &h)| h)
        .map(|(j, _)| cluster::cluster(&points, vec![j as u32]))
        .collect();
    for (_, mut members) in kmeans_clusters(cols, &coarse, rng) {
        members.retain(|&j| !heavy[j as usize]);
        if !members.is_empty() {
            start.push(cluster::cluster(&points, members));
        }
    }
    let clusters = cluster::refine(
        &points,
        start,
        Stop {
            max_clusters: s.columns.clamp(1, n.max(1)),
            total_cost: 0.0,
        },
        rng,
    );
    let out = clusters
        .into_iter()
        .map(|c| {
            let (rep, _) = cluster::pick_representative(&w, &c, s.defensive as f64, rng);
            (rep, c.members)
        })
        .collect();
    (out, r, row_seconds)
}

/// Features for k-means: position over the scene diagonal and the normal (weighted);
/// directional lights: their direction.
fn features(cols: &Columns) -> Vec<[f32; 6]> {
    let b = &cols.scene.geometry.bounds;
    let inv = 1.0 / b.diagonal().length().max(1e-12);
    cols.vls
        .lights
        .iter()
        .map(|l| {
            let n = match l.kind {
                VlKind::Surface | VlKind::Emitter | VlKind::Spot | VlKind::Profiled => {
                    l.normal() * 0.3
                }
                _ => glam::Vec3::ZERO,
            };
            let p = if l.kind == VlKind::Directional {
                l.position()
            } else {
                (l.position() - b.min) * inv
            };
            [p.x, p.y, p.z, n.x, n.y, n.z]
        })
        .collect()
}

#[inline]
fn d2(a: &[f32; 6], b: &[f32; 6]) -> f32 {
    (0..6).map(|k| (a[k] - b[k]) * (a[k] - b[k])).sum()
}

/// Lloyd's k-means of `members` into `k` clusters, seeded by stratified sampling in
/// proportion to power; representative = the member nearest the centroid.
pub(super) fn kmeans(
    f: &[[f32; 6]],
    power: &[f32],
    members: &[u32],
    k: usize,
    iterations: usize,
    rng: &mut Pcg32,
) -> VisClusters {
    let k = k.clamp(1, members.len().max(1));
    if members.is_empty() {
        return Vec::new();
    }
    // seeds: stratified over the power CDF (bright lights get their own clusters)
    let total: f64 = members.iter().map(|&j| power[j as usize] as f64).sum();
    let mut chosen = vec![false; members.len()];
    let mut acc = 0f64;
    let mut next = 0usize;
    let u0 = rng.next_f32() as f64;
    for (idx, &j) in members.iter().enumerate() {
        acc += if total > 0.0 {
            power[j as usize] as f64 / total
        } else {
            1.0 / members.len() as f64
        };
        while next < k && (next as f64 + u0) / k as f64 <= acc {
            next += 1;
            chosen[idx] = true;
        }
    }
    // a bright light drew several strata: fill up with the others, evenly spread
    let mut have = chosen.iter().filter(|&&c| c).count();
    let stride = (members.len() / k).max(1);
    let order = (0..members.len()).step_by(stride).chain(0..members.len());
    for idx in order {
        if have >= k {
            break;
        }
        if !chosen[idx] {
            chosen[idx] = true;
            have += 1;
        }
    }
    let mut centres: Vec<[f32; 6]> = members
        .iter()
        .zip(&chosen)
        .filter(|(_, &c)| c)
        .map(|(&j, _)| f[j as usize])
        .collect();
    let mut assign = vec![0u32; members.len()];
    for _ in 0..iterations.max(1) {
        assign
            .par_iter_mut()
            .zip(members.par_iter())
            .for_each(|(a, &j)| {
                let x = &f[j as usize];
                let mut best = (f32::INFINITY, 0u32);
                for (c, ctr) in centres.iter().enumerate() {
                    let d = d2(x, ctr);
                    if d < best.0 {
                        best = (d, c as u32);
                    }
                }
                *a = best.1;
            });
        let mut sum = vec![[0f64; 7]; centres.len()];
        for (&a, &j) in assign.iter().zip(members) {
            let s = &mut sum[a as usize];
            for q in 0..6 {
                s[q] += f[j as usize][q] as f64;
            }
            s[6] += 1.0;
        }
        for (c, s) in centres.iter_mut().zip(&sum) {
            if s[6] > 0.0 {
                *c = std::array::from_fn(|q| (s[q] / s[6]) as f32);
            }
        }
    }
    let mut out: Vec<(u32, Vec<u32>)> = vec![(u32::MAX, Vec::new()); centres.len()];
    let mut best_d = vec![f32::INFINITY; centres.len()];
    for (&a, &j) in assign.iter().zip(members) {
        let c = a as usize;
        out[c].1.push(j);
        let d = d2(&f[j as usize], &centres[c]);
        if d < best_d[c] {
            best_d[c] = d;
            out[c].0 = j;
        }
    }
    out.retain(|c| !c.1.is_empty());
    out
}

fn kmeans_clusters(cols: &Columns, s: &Settings, rng: &mut Pcg32) -> VisClusters {
    let f = features(cols);
    let power: Vec<f32> = cols
        .vls
        .lights
        .iter()
        .map(|l| crate::math::luminance(l.power()))
        .collect();
    let n = cols.vls.len().max(1);
    let mut out = Vec::new();
    for g in groups(cols.vls) {
        if g.is_empty() {
            continue;
        }
        let k = ((s.columns as f64 * g.len() as f64 / n as f64).round() as usize).max(1);
        out.extend(kmeans(&f, &power, &g, k, 8, rng));
    }
    out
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
    let tc = Instant::now();
    let (clusters, rows, row_seconds) = if s.method == Method::VisClust {
        row_clusters(cols, gset, s, rng, &mut stats)
    } else {
        (kmeans_clusters(cols, s, rng), 0, 0.0)
    };
    let cluster_seconds = tc.elapsed().as_secs_f64() - row_seconds;
    let tcol = Instant::now();
    let columns_out = for_each_point(gset.points.len(), progress, cancel, &|i, rays| {
        let gp = &gset.points[i];
        let mut sum = Rgb::ZERO;
        let mut spiky = Vec::new();
        // the lights brute force's share bound counts: those facing the point (the
        // members of hidden clusters, not evaluated, are counted as if they did)
        let mut count = 0usize;
        for (rep, members) in &clusters {
            *rays += 1;
            if cols
                .scene
                .occluded(&visibility_ray(cols, gp, *rep as usize))
            {
                count += members.len();
                continue;
            }
            for &j in members {
                if let Some(e) = element(cols, gp, j as usize) {
                    count += 1;
                    sum += e.value;
                    if cols.relative_clamp.is_some() && cols.vls.lights[j as usize].is_point_vpl() {
                        spiky.push((e.value, 1.0, true));
                    }
                }
            }
        }
        gp.weight * share_clamp(cols, sum, &spiky, count as f64, count)
    });
    Solution::new(
        columns_out,
        stats,
        Report {
            rows,
            columns: clusters.len() as f64,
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
    fn kmeans_finds_separated_groups_and_keeps_every_light() {
        let mut rng = Pcg32::new(8, 8);
        let f: Vec<[f32; 6]> = (0..300)
            .map(|i| {
                let c = (i % 3) as f32 * 10.0;
                [c + rng.next_f32() * 0.1, c, 0.0, 0.0, 0.0, 1.0]
            })
            .collect();
        let power = vec![1.0; 300];
        let members: Vec<u32> = (0..300).collect();
        let cl = kmeans(&f, &power, &members, 3, 10, &mut rng);
        assert_eq!(cl.len(), 3);
        let mut seen = vec![false; 300];
        for (rep, m) in &cl {
            assert_eq!(m.len(), 100);
            assert!(m.contains(rep));
            let g = m[0] % 3;
            assert!(m.iter().all(|&j| j % 3 == g));
            for &j in m {
                seen[j as usize] = true;
            }
        }
        assert!(seen.iter().all(|&b| b));
    }
}
