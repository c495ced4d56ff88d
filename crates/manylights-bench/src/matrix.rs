//! Matrix-method benchmark (issue 6): MRCS, LightSlice, visibility clustering and clustered
//! visibility side by side with lightcuts, on the same virtual lights and gather points,
//! against brute force.

use crate::common::{load_at, median};
use anyhow::Result;
use manylights::gather::GatherSet;
use manylights::image::rel_se;
use manylights::manylight::{pass_lights, LightOptions};
use manylights::math::Rgb;
use manylights::sampling::Pcg32;
use manylights::scene::Scene;
use manylights::solve::brute::Brute;
use manylights::solve::lightcuts::Lightcuts;
use manylights::solve::lighttree::build_trees;
use manylights::solve::matrix::{self, Budget, Method, Settings};
use manylights::solve::{PointSolver, Subset};
use manylights::stats::RayStats;
use manylights::vpl::{ClampSetting, Columns, RelativeClamp};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

fn gather_set(s: &Scene) -> GatherSet<'_> {
    GatherSet::one_per_pixel(s, &s.camera)
}

/// Per-pixel image of per-point values.
fn to_image(g: &GatherSet, values: &[Rgb]) -> Vec<Rgb> {
    let mut img = vec![Rgb::ZERO; g.width * g.height];
    for (&p, v) in g.pixel.iter().zip(values) {
        img[p as usize] += *v;
    }
    img
}

/// Per-solver brute force over the points of the pixels `pick` accepts.
fn per_point(
    cols: &Columns,
    g: &GatherSet,
    solver: &dyn PointSolver,
    pick: &[bool],
) -> (Vec<Rgb>, f64) {
    use rayon::prelude::*;
    let t = Instant::now();
    let v = (0..g.points.len())
        .into_par_iter()
        .map(|i| {
            if !pick[g.pixel[i] as usize] {
                return Rgb::ZERO;
            }
            let gp = &g.points[i];
            let mut st = RayStats::default();
            gp.weight
                * solver
                    .shade(cols, gp, Subset::ALL, &mut Pcg32::new(i as u64, 3), &mut st)
                    .value
        })
        .collect();
    (v, t.elapsed().as_secs_f64())
}

/// relMSE (as `manylights compare`) over the picked pixels, and the ratio of their sums.
fn rel_mse(a: &[Rgb], b: &[Rgb], pick: &[bool]) -> (f64, f64) {
    let (mut e, mut n, mut sa, mut sb) = (0f64, 0usize, 0f64, 0f64);
    for i in 0..a.len() {
        if !pick[i] {
            continue;
        }
        e += rel_se(a[i], b[i]);
        for c in 0..3 {
            sa += a[i][c] as f64;
            sb += b[i][c] as f64;
        }
        n += 3;
    }
    (e / n.max(1) as f64, if sb > 0.0 { sa / sb } else { 1.0 })
}

/// One rung of a ladder: columns, median seconds, mean relMSE over the seeds, shadow rays
/// per point.
struct Rung {
    columns: usize,
    seconds: f64,
    rel_mse: f64,
    rays: f64,
}

/// Seeds per rung of the equal-time ladders (one seed's relMSE swings ±50% with a splotch).
const LADDER_SEEDS: u64 = 3;

/// `method` at each of `columns` (300 rows), [`LADDER_SEEDS`] seeds each.
fn ladder(
    cols: &Columns,
    g: &GatherSet,
    oracle: &[Rgb],
    pick: &[bool],
    method: Method,
    columns: &[usize],
) -> Vec<Rung> {
    columns
        .iter()
        .map(|&c| {
            let (mut ts, mut e, mut rays) = (Vec::new(), 0.0, 0.0);
            for seed in 0..LADDER_SEEDS {
                let st = Settings {
                    method,
                    rows: 300,
                    columns: c,
                    ..Default::default()
                };
                let t = Instant::now();
                let sol = matrix::solve(
                    cols,
                    g,
                    &st,
                    100 + seed,
                    &|_, _| {},
                    &AtomicBool::new(false),
                );
                ts.push(t.elapsed().as_secs_f64());
                e += rel_mse(&to_image(g, &sol.values), oracle, pick).0 / LADDER_SEEDS as f64;
                rays += sol.evaluated.iter().map(|&v| v as f64).sum::<f64>()
                    / (g.points.len().max(1) as u64 * LADDER_SEEDS) as f64;
            }
            Rung {
                columns: c,
                seconds: median(ts),
                rel_mse: e,
                rays,
            }
        })
        .collect()
}

/// relMSE on `curve` at `seconds`, interpolated log-log between its rungs (None outside).
fn error_at(curve: &[Rung], seconds: f64) -> Option<f64> {
    let mut pts: Vec<(f64, f64)> = curve
        .iter()
        .map(|r| (r.seconds.ln(), r.rel_mse.ln()))
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let x = seconds.ln();
    pts.windows(2).find_map(|w| {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        (x0 <= x && x <= x1 && x1 > x0).then(|| (y0 + (y1 - y0) * (x - x0) / (x1 - x0)).exp())
    })
}

struct Row {
    method: String,
    seconds: f64,
    rel_mse: f64,
    ratio: f64,
    per_point: f64,
    note: String,
}

pub fn bench_matrix(root: &Path, quick: bool, report: &mut String) -> Result<()> {
    let (n, scenes): (usize, [(&str, usize, usize); 2]) = if quick {
        (
            10_000,
            [
                ("scenes/cbox/cbox.xml", 64, 64),
                ("scenes/interior/interior.xml", 64, 48),
            ],
        )
    } else {
        (
            100_000,
            [
                ("scenes/cbox/cbox.xml", 256, 256),
                ("scenes/interior/interior.xml", 256, 192),
            ],
        )
    };
    let mut s = format!(
        "## Matrix methods (issue 6)\n\n{n} virtual lights, one gather point per pixel, geometry clamp auto. \
         Brute force runs on the same lights and gather points on 1 pixel in 64 (8×8 subsampling), its time (the mean of its two runs) scaled by 64; \
         relMSE and the ratio of image sums are against it on those pixels. Two oracles: without the share clamp (for lightcuts \
         and the paper-faithful MRCS) and with it (the `--clamp auto` default, for the matrix methods, which cut each \
         representative's weighted share as brute force cuts each light's). MRCS 300 + 900 and LightSlice: median time and mean relMSE \
         of 3 seeds; the rest one run each; wall times on a shared 2-core machine are noisy to ±15%.\n\n"
    );
    for (rel, w, h) in scenes {
        let sc = load_at(root, rel, w, h)?;
        let g = gather_set(&sc);
        let npx = w * h;
        let pick: Vec<bool> = (0..npx)
            .map(|p| (p % w).is_multiple_of(8) && (p / w).is_multiple_of(8))
            .collect();
        let opts = LightOptions {
            vpls: n,
            ..Default::default()
        };
        let vls = pass_lights(&sc, &sc.camera, &opts, sc.integrator.max_depth, 1, 0);
        let mk = |share: bool| {
            Columns::clamped(&sc, &vls, ClampSetting::Auto, false)
                .with_relative_clamp(share.then_some(RelativeClamp { scale: 4.0 }))
        };
        let (plain, shared) = (mk(false), mk(true));
        let (b0, tb0) = per_point(&plain, &g, &Brute, &pick);
        let (b1, tb1) = per_point(&shared, &g, &Brute, &pick);
        let (b0, b1) = (to_image(&g, &b0), to_image(&g, &b1));
        // (the mean of its two runs, with and without the share clamp: they cost the same)
        let t_brute =
            0.5 * (tb0 + tb1) * npx as f64 / pick.iter().filter(|&&p| p).count().max(1) as f64;
        let mut rows = Vec::new();
        // lightcuts at its defaults
        let t = Instant::now();
        let trees = build_trees(
            &vls,
            &plain.cache,
            sc.geometry.bounds.diagonal().length(),
            1,
        );
        let lc = Lightcuts::new(trees, 0.02, 1000);
        let all = vec![true; npx];
        let (vlc, _) = per_point(&plain, &g, &lc, &all);
        let t_lc = t.elapsed().as_secs_f64();
        let (e, r) = rel_mse(&to_image(&g, &vlc), &b0, &pick);
        rows.push(Row {
            method: "lightcuts (2%, max cut 1000)".into(),
            seconds: t_lc,
            rel_mse: e,
            ratio: r,
            per_point: 0.0,
            note: "tree build included".into(),
        });
        // the visibility-clustering methods shade every light at every point (their cost is
        // brute force's less the shadow rays): they run on the subsampled points, their
        // column phase scaled like brute force's
        let mut sub = GatherSet::new(w, h);
        for i in (0..g.len()).filter(|&i| pick[g.pixel[i] as usize]) {
            sub.push(g.pixel[i] as usize, g.sample[i], g.points[i]);
        }
        let scale = g.points.len() as f64 / sub.points.len().max(1) as f64;
        // `seeds` runs (seeds 7, 8, ...): median seconds, mean relMSE and sum ratio, the
        // first run's report
        let mut run = |label: String, cols: &Columns, st: Settings, oracle: &[Rgb], seeds: u64| {
            let full = !matches!(st.method, Method::VisClust | Method::KmeansVis);
            let gs = if full { &g } else { &sub };
            let (mut times, mut e, mut r, mut first) = (Vec::new(), 0.0, 0.0, None);
            for seed in 7..7 + seeds.max(1) {
                let t = Instant::now();
                let sol = matrix::solve(cols, gs, &st, seed, &|_, _| {}, &AtomicBool::new(false));
                let mut secs = t.elapsed().as_secs_f64();
                if !full {
                    secs += sol.report.column_seconds * (scale - 1.0);
                }
                times.push(secs);
                let (es, rs) = rel_mse(&to_image(gs, &sol.values), oracle, &pick);
                e += es / seeds.max(1) as f64;
                r += rs / seeds.max(1) as f64;
                first.get_or_insert(sol);
            }
            let secs = median(times);
            let sol = first.expect("at least one run");
            let label = if seeds > 1 {
                format!("{label} (median of {seeds} seeds)")
            } else {
                label
            };
            let rp = &sol.report;
            let per = sol.evaluated.iter().map(|&v| v as f64).sum::<f64>()
                / gs.points.len().max(1) as f64;
            rows.push(Row {
                method: label,
                seconds: secs,
                rel_mse: e,
                ratio: r,
                per_point: per,
                note: format!(
                    "{}{} rows, {:.0} clusters; rows {:.2} s, clustering {:.2} s, columns {:.2} s{}",
                    if full {
                        ""
                    } else {
                        "on the subsampled points, column time scaled; "
                    },
                    rp.rows,
                    rp.columns,
                    rp.row_seconds,
                    rp.cluster_seconds,
                    rp.column_seconds,
                    if rp.predicted_error > 0.0 {
                        format!("; predicted error of the sum {:.2e}", rp.predicted_error)
                    } else {
                        String::new()
                    }
                ),
            });
            secs
        };
        let base = |m: Method| Settings {
            method: m,
            rows: 300,
            columns: 900,
            ..Default::default()
        };
        run(
            "MRCS 300 + 900, no share clamp".into(),
            &plain,
            base(Method::Mrcs),
            &b0,
            1,
        );
        // the headline rows (MRCS at the paper's setting, LightSlice) as medians
        let seeds = if quick { 1 } else { 3 };
        let t_mrcs = run(
            "MRCS 300 + 900".into(),
            &shared,
            base(Method::Mrcs),
            &b1,
            seeds,
        );
        let t_ls = run(
            "LightSlice 300 slices, 450 → 900".into(),
            &shared,
            base(Method::LightSlice),
            &b1,
            seeds,
        );
        run(
            format!("MRCS auto, time budget {t_ls:.2} s (LightSlice's)"),
            &shared,
            Settings {
                budget: Some(Budget::Time(t_ls as f32)),
                ..base(Method::Mrcs)
            },
            &b1,
            1,
        );
        run(
            format!("MRCS auto, time budget {t_mrcs:.2} s"),
            &shared,
            Settings {
                budget: Some(Budget::Time(t_mrcs as f32)),
                ..base(Method::Mrcs)
            },
            &b1,
            1,
        );
        run(
            "MRCS auto, error budget 1%".into(),
            &shared,
            Settings {
                budget: Some(Budget::Error(0.01)),
                ..base(Method::Mrcs)
            },
            &b1,
            1,
        );
        run(
            "VisClust 300 rows, 900 clusters".into(),
            &shared,
            base(Method::VisClust),
            &b1,
            1,
        );
        run(
            "KmeansVis 900 clusters".into(),
            &shared,
            base(Method::KmeansVis),
            &b1,
            1,
        );
        s += &format!(
            "### {} ({w}×{h}, {} gather points, {} lights)\n\nbrute force: {:.1} s (scaled)\n\n\
             | method | s | speedup over brute | relMSE vs brute | sum ratio | shadow rays per point | notes |\n|---|---|---|---|---|---|---|\n",
            rel.rsplit('/').next().unwrap_or(rel),
            g.points.len(),
            vls.len(),
            t_brute
        );
        for r in &rows {
            s += &format!(
                "| {} | {:.2} | {:.0}× | {:.2e} | {:.4} | {} | {} |\n",
                r.method,
                r.seconds,
                t_brute / r.seconds,
                r.rel_mse,
                r.ratio,
                if r.per_point > 0.0 {
                    format!("{:.0}", r.per_point)
                } else {
                    "–".into()
                },
                r.note
            );
        }
        // equal time: both methods at a ladder of columns; LightSlice's error against
        // MRCS's at the same seconds, interpolated on MRCS's curve
        let (mrcs_cols, ls_cols): (&[usize], &[usize]) = if quick {
            (&[150, 300, 600], &[150, 300])
        } else {
            (&[450, 900, 1350, 1800, 2700], &[600, 900, 1350])
        };
        let mc = ladder(&shared, &g, &b1, &pick, Method::Mrcs, mrcs_cols);
        let lsc = ladder(&shared, &g, &b1, &pick, Method::LightSlice, ls_cols);
        s += &format!(
            "\n**Equal time, MRCS vs LightSlice** (300 rows; median seconds and mean relMSE vs brute over {LADDER_SEEDS} seeds per rung)\n\n\
             | method | columns | s | relMSE | shadow rays per point | MRCS relMSE at the same time | LightSlice's error / MRCS's |\n|---|---|---|---|---|---|---|\n"
        );
        for r in &mc {
            s += &format!(
                "| MRCS | {} | {:.2} | {:.2e} | {:.0} | | |\n",
                r.columns, r.seconds, r.rel_mse, r.rays
            );
        }
        for r in &lsc {
            let (at, ratio) = match error_at(&mc, r.seconds) {
                Some(e) => (format!("{e:.2e}"), format!("{:.2}", r.rel_mse / e)),
                None => ("outside MRCS's ladder".into(), "–".into()),
            };
            s += &format!(
                "| LightSlice | {} | {:.2} | {:.2e} | {:.0} | {at} | {ratio} |\n",
                r.columns, r.seconds, r.rel_mse, r.rays
            );
        }
        s += "\n";
        eprint!(".");
    }
    eprintln!();
    crate::common::emit(&s);
    report.push_str(&s);
    Ok(())
}
