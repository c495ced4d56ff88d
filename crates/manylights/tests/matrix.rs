//! Matrix methods (MRCS, LightSlice, visibility clustering, clustered visibility) against
//! the brute-force oracle on the same virtual lights and gather points.

mod common;
use common::*;
use glam::{DVec3, Vec3};
use manylights::gather::GatherSet;
use manylights::manylight::LightOptions;
use manylights::math::Rgb;
use manylights::sampling::Pcg32;
use manylights::scene::Scene;
use manylights::solve::matrix::{self, Budget, Method, Settings};
use manylights::solve::{brute::Brute, PointSolver, Subset};
use manylights::stats::RayStats;
use manylights::vpl::{make_clamp, ClampSetting, Columns, RelativeClamp, VirtualLights};
use std::sync::atomic::AtomicBool;

fn scene(path: &str, w: usize, h: usize) -> Scene {
    let mut d = manylights::scene::load_desc(&repo().join(path), &Default::default()).unwrap();
    d.film.width = w;
    d.film.height = h;
    manylights::scene::build::build(d).unwrap()
}

fn gather_set(s: &Scene) -> GatherSet<'_> {
    GatherSet::one_per_pixel(s, &s.camera)
}

fn lights(s: &Scene, n: usize) -> VirtualLights {
    common::lights(
        s,
        &LightOptions {
            vpls: n,
            ..Default::default()
        },
        3,
        0,
    )
}

struct Case<'a> {
    gset: GatherSet<'a>,
    vls: VirtualLights,
}

fn with_ctx<R>(s: &Scene, case: &Case, f: impl FnOnce(&Columns, &GatherSet) -> R) -> R {
    let ctx =
        Columns::new(s, &case.vls).with_clamp(make_clamp(ClampSetting::Auto, s, &case.vls, false));
    f(&ctx, &case.gset)
}

/// Loads `path` at w×h, traces `n` virtual lights and one gather point per pixel, and
/// calls `f` with the context, the points and brute force's value at each point.
fn on_brute(
    path: &str,
    w: usize,
    h: usize,
    n: usize,
    f: impl FnOnce(&Columns, &GatherSet, Vec<Rgb>),
) {
    let s = scene(path, w, h);
    let case = Case {
        gset: gather_set(&s),
        vls: lights(&s, n),
    };
    with_ctx(&s, &case, |ctx, g| f(ctx, g, brute(ctx, g)));
}

fn brute(ctx: &Columns, g: &GatherSet) -> Vec<Rgb> {
    let mut rng = Pcg32::new(1, 1);
    let mut st = RayStats::default();
    g.points
        .iter()
        .map(|gp| gp.weight * Brute.shade(ctx, gp, Subset::ALL, &mut rng, &mut st).value)
        .collect()
}

fn run(ctx: &Columns, g: &GatherSet, s: &Settings, seed: u64) -> Vec<Rgb> {
    let sol = matrix::solve(ctx, g, s, seed, &|_, _| {}, &AtomicBool::new(false));
    assert!(sol.values.iter().all(|v| v.is_finite()));
    sol.values
}

/// relMSE per gather point (as `manylights compare` does per pixel) and the ratio of sums.
fn rel_mse(a: &[Rgb], b: &[Rgb]) -> (f64, f64) {
    let (mut e, mut n) = (0f64, 0usize);
    let (mut sa, mut sb) = (0f64, 0f64);
    for (x, y) in a.iter().zip(b) {
        e += manylights::image::rel_se(*x, *y) / 3.0;
        sa += x.as_dvec3().element_sum();
        sb += y.as_dvec3().element_sum();
        n += 1;
    }
    (e / n.max(1) as f64, sa / sb)
}

fn settings(method: Method, rows: usize, columns: usize) -> Settings {
    Settings {
        method,
        rows,
        columns,
        ..Default::default()
    }
}

#[test]
fn one_cluster_per_light_is_brute_force() {
    on_brute("scenes/cbox/cbox.xml", 24, 18, 400, |ctx, g, b| {
        let n = ctx.vls.len();
        for m in [Method::Mrcs, Method::VisClust, Method::KmeansVis] {
            let v = run(ctx, g, &settings(m, 16, n), 5);
            for (x, y) in v.iter().zip(&b) {
                assert!(
                    (*x - *y).abs().max_element() <= 1e-4 * (1.0 + y.max_element()),
                    "{m:?}: {x} vs {y}"
                );
            }
        }
    });
}

/// Column evaluation: the full columns, summed, are brute force's rows summed.
#[test]
fn full_columns_sum_to_brute_force() {
    on_brute("scenes/cbox/cbox.xml", 24, 18, 300, |ctx, g, b| {
        let mut st = RayStats::default();
        let mut sum = vec![Rgb::ZERO; g.points.len()];
        for j in 0..ctx.vls.len() {
            for (s, v) in sum.iter_mut().zip(matrix::column(ctx, g, j, &mut st)) {
                *s += v;
            }
        }
        assert!(st.shadow_rays > 0);
        for (x, y) in sum.iter().zip(&b) {
            assert!(
                (*x - *y).abs().max_element() <= 1e-4 * (1.0 + y.max_element()),
                "{x} vs {y}"
            );
        }
    });
}

#[test]
fn mrcs_mean_over_seeds_is_brute_force() {
    on_brute("scenes/cbox/cbox.xml", 32, 24, 2000, |ctx, g, b| {
        let total_b: f64 = b.iter().map(|v| v.as_dvec3().element_sum()).sum();
        // few rows and columns: a strongly randomised estimate, so that a bias would show
        let runs = 48;
        let mut totals = Vec::new();
        let mut mean = vec![DVec3::ZERO; b.len()];
        for seed in 0..runs {
            let v = run(ctx, g, &settings(Method::Mrcs, 12, 40), seed);
            totals.push(v.iter().map(|v| v.as_dvec3().element_sum()).sum::<f64>());
            for (m, x) in mean.iter_mut().zip(&v) {
                *m += x.as_dvec3() / runs as f64;
            }
        }
        let mu = totals.iter().sum::<f64>() / runs as f64;
        let var = totals.iter().map(|t| (t - mu).powi(2)).sum::<f64>() / (runs - 1) as f64;
        let se = (var / runs as f64).sqrt();
        assert!(
            (mu - total_b).abs() <= 4.0 * se + 1e-4 * total_b,
            "MRCS mean {mu} vs brute {total_b} (standard error {se})"
        );
        // and per region: the left, middle and right thirds of the image
        for third in 0..3 {
            let (mut a, mut c) = (0f64, 0f64);
            for (i, &p) in g.pixel.iter().enumerate() {
                if (p as usize % g.width) * 3 / g.width == third {
                    a += mean[i].element_sum();
                    c += b[i].as_dvec3().element_sum();
                }
            }
            assert!((a / c - 1.0).abs() < 0.05, "third {third}: {a} vs {c}");
        }
    });
}

#[test]
fn mrcs_error_falls_as_columns_grow() {
    on_brute("scenes/cbox/cbox.xml", 32, 24, 3000, |ctx, g, b| {
        let mut last = f64::INFINITY;
        // without a clamp the error is heavy-tailed: mean over seeds, columns 6× apart
        for cols in [25, 150, 900] {
            let e: f64 = (0..12)
                .map(|seed| rel_mse(&run(ctx, g, &settings(Method::Mrcs, 64, cols), seed), &b).0)
                .sum::<f64>()
                / 12.0;
            eprintln!("MRCS {cols} columns: relMSE {e:.3e}");
            assert!(e < last, "relMSE {e} at {cols} columns, {last} with fewer");
            last = e;
        }
    });
}

/// Every method against brute force. Shared visibility is the known weak point of the
/// visibility-clustering methods in the interior, lit by sun and sky through a window: a
/// representative's visibility stands for lights on the other side of the window frame
/// (measured, mean of 4 seeds: VisClust relMSE 7e-3 and +7% on the sum, KmeansVis 2e-2
/// and −9%, one seed of it 6e-2), so there they are held to looser limits and judged on
/// the mean of 4 seeds; the data-driven clustering must still beat k-means.
#[test]
fn every_method_is_close_to_brute_force() {
    let mut visclust_err = Vec::new();
    for (path, n, vis_tol, vis_ratio) in [
        ("scenes/cbox/cbox.xml", 4000, 1e-3, 0.01),
        ("scenes/interior/interior.xml", 4000, 0.1, 0.4),
    ] {
        on_brute(path, 40, 30, n, |ctx, g, b| {
            let mut failed = Vec::new();
            for (m, tol, ratio_tol) in [
                (Method::Mrcs, 1e-2, 0.03),
                (Method::LightSlice, 1e-2, 0.03),
                (Method::VisClust, vis_tol, vis_ratio),
                (Method::KmeansVis, vis_tol, vis_ratio),
            ] {
                let seeds = if m == Method::VisClust || m == Method::KmeansVis {
                    2..6
                } else {
                    2..3
                };
                let k = (seeds.end - seeds.start) as f64;
                let (e, ratio) = seeds
                    .map(|seed| rel_mse(&run(ctx, g, &settings(m, 100, 600), seed), &b))
                    .fold((0.0, 0.0), |(e, r), (e1, r1)| (e + e1 / k, r + r1 / k));
                eprintln!("{path} {m:?}: relMSE {e:.2e}, sum ratio {ratio:.4}");
                if m == Method::VisClust || m == Method::KmeansVis {
                    visclust_err.push(e);
                }
                if !(e < tol && (ratio - 1.0).abs() < ratio_tol) {
                    failed.push(format!(
                        "{m:?}: relMSE {e} (limit {tol}), sum ratio {ratio}"
                    ));
                }
            }
            assert!(failed.is_empty(), "{path}: {failed:?}");
        });
    }
    // interior: visibility clustering on rows beats k-means on position alone
    assert!(visclust_err[2] < visclust_err[3], "{visclust_err:?}");
}

#[test]
fn error_budget_meets_its_prediction() {
    on_brute("scenes/cbox/cbox.xml", 32, 24, 3000, |ctx, g, b| {
        let total_b: Vec3 = b.iter().sum();
        let mut errs = Vec::new();
        for seed in 0..8 {
            let mut st = Settings {
                budget: Some(Budget::Error(0.01)),
                ..settings(Method::Mrcs, 200, 0)
            };
            st.columns = 1;
            let sol = matrix::solve(ctx, g, &st, seed, &|_, _| {}, &AtomicBool::new(false));
            assert!(sol.report.predicted_error <= 0.01 + 1e-6);
            let t: Vec3 = sol.values.iter().sum();
            errs.push(((t - total_b).length() / total_b.length()) as f64);
        }
        // the image sum's relative error, rms over seeds, is of the predicted size
        let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
        eprintln!("error budget 0.01: rms relative error of the sum {rms:.4}");
        assert!(rms < 0.03, "rms relative error {rms} for a 0.01 budget");
    });
}

/// The time budget's estimate stays unbiased whatever clustering each point gets (the
/// planned one on 1 point in 16, the one fitting the time left elsewhere), and it reports
/// the predicted error of what it did. (How well it meets the time is a benchmark figure.)
#[test]
fn time_budget_is_unbiased_and_reports_its_predicted_error() {
    // (lights enough that the budget cannot buy brute force, whose predicted error is 0)
    on_brute("scenes/cbox/cbox.xml", 32, 24, 20_000, |ctx, g, b| {
        let lum = |v: Vec3| v.dot(Vec3::new(0.2126, 0.7152, 0.0722)) as f64;
        let total_b = lum(b.iter().sum());
        let runs = 12;
        let mut sums = Vec::new();
        for seed in 0..runs {
            let st = Settings {
                budget: Some(Budget::Time(0.1)),
                ..settings(Method::Mrcs, 300, 900)
            };
            let sol = matrix::solve(ctx, g, &st, seed, &|_, _| {}, &AtomicBool::new(false));
            assert!(sol.values.iter().all(|v| v.is_finite()));
            let p = sol.report.predicted_error;
            assert!(p.is_finite() && p >= 0.0, "predicted error {p}");
            if sol.report.columns < 0.5 * ctx.vls.len() as f64 {
                assert!(
                    p > 0.0,
                    "predicted error 0 for {} columns",
                    sol.report.columns
                );
            }
            assert!(sol.report.rows >= 16 && sol.report.columns >= 1.0);
            sums.push(lum(sol.values.iter().sum()));
        }
        // the clustering each run gets depends on the machine's load: judge the mean by the
        // runs' own spread (4 standard errors), plus 1% — one run is one draw of the whole
        // image's representatives, heavy-tailed, and 12 of them can understate their spread
        // (CI once saw 0.57% off at a standard error of 0.11%); MRCS's unbiasedness itself is
        // tested on 48 seeds in `mrcs_mean_over_seeds_is_brute_force`
        let mean = sums.iter().sum::<f64>() / runs as f64;
        let var = sums.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (runs - 1) as f64;
        let se = (var / runs as f64).sqrt();
        let off = (mean - total_b).abs();
        eprintln!(
            "time budget: mean off brute force by {:+.4}, standard error {:.4}",
            (mean - total_b) / total_b,
            se / total_b
        );
        assert!(
            off <= 4.0 * se + 1e-2 * total_b,
            "mean of {runs} time-budget runs off brute force by {:.4} (standard error {:.4})",
            off / total_b,
            se / total_b
        );
    });
}

/// With the share clamp (the `--clamp auto` default), the representatives' estimate must
/// converge to brute force's clamped sum, not to the unclamped one: the cluster-space
/// clamp applies brute force's per-light cut before its own.
#[test]
fn share_clamped_estimate_matches_clamped_brute_force() {
    let s = scene("scenes/interior/interior.xml", 48, 36);
    let case = Case {
        gset: gather_set(&s),
        vls: lights(&s, 20_000),
    };
    let mk = |share: bool| {
        Columns::new(&s, &case.vls)
            .with_clamp(make_clamp(ClampSetting::Auto, &s, &case.vls, false))
            .with_relative_clamp(share.then_some(RelativeClamp { scale: 4.0 }))
    };
    let (plain, shared) = (mk(false), mk(true));
    let g = &case.gset;
    let sum = |v: &[Rgb]| v.iter().map(|x| x.as_dvec3().element_sum()).sum::<f64>();
    let clamped = sum(&brute(&shared, g));
    let unclamped = sum(&brute(&plain, g));
    for m in [Method::Mrcs, Method::LightSlice] {
        let runs = 6;
        let mean: f64 = (0..runs)
            .map(|seed| sum(&run(&shared, g, &settings(m, 300, 600), seed)))
            .sum::<f64>()
            / runs as f64;
        // brute force's clamp removes 2.8% here; cutting only each weighted term (the
        // clamp of cluster space alone) left 1.7% of it
        assert!(
            (mean / clamped - 1.0).abs() < 0.012,
            "{m:?}: mean {mean} vs clamped brute force {clamped} (unclamped {unclamped})"
        );
    }
}
