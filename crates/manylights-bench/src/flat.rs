//! `flat-cost`: the course's flat-cost plot (issue 34). The hall of
//! [`lamp_hall_xml`] lit by 10 to 100,000 fixtures of the same total power — spherical
//! lamps or IES downlights, each one light — rendered by the automatic pipeline at a fixed
//! quality as a user gets it, and by the path tracer (light-tree sampling) given the same
//! time. Their cost is compared at equal error: relMSE × seconds is the time to a relMSE
//! of 1 where the error falls as 1/time, so seconds × relMSE / target is the time to the
//! target. The reference is two path-traced halves; the error they still carry
//! (relMSE(half, half) / 4, about what their mean carries) is taken off every measured
//! relMSE, so that a small error is not drowned by the reference's own noise.

use crate::common::{
    auto_and_path, emit, mitsuba_python, mitsuba_render, render_path, repo_root, AutoAndPath,
    BenchArgs,
};
use crate::plot::{log_log_svg, Series};
use crate::scenes::{downlight_ies, lamp_hall_xml, Fixture};
use anyhow::Result;
use manylights::auto::Quality;
use manylights::image::{compare, Image};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// The relMSE the costs are given at.
const TARGET: f64 = 1e-3;

/// Samples per pixel of each reference half.
const REFERENCE_HALF_SPP: u32 = 128;

/// Samples per pixel of Mitsuba 3's render (its error then scaled to auto's time).
const MITSUBA_SPP: u32 = 64;

/// One row: a hall of `n` fixtures.
struct Row {
    n: usize,
    load: f64,
    auto_s: f64,
    auto_err: f64,
    path_err: f64,
    /// Mitsuba 3's relMSE at auto's time, and its image mean over the reference's.
    mitsuba: Option<(f64, f64)>,
}

impl Row {
    fn auto_cost(&self) -> f64 {
        self.auto_s * self.auto_err / TARGET
    }
    fn path_cost(&self) -> f64 {
        self.auto_s * self.path_err / TARGET
    }
}

pub fn bench_flat_cost(args: &BenchArgs, out: &Path, report: &mut String) -> Result<()> {
    let (w, h) = (160, 120);
    let counts: &[usize] = if args.quick {
        &[10, 100, 1000, 10_000]
    } else {
        &[10, 100, 1000, 10_000, 100_000]
    };
    let quality = Quality::Preview;
    let _ = writeln!(
        report,
        "## flat-cost: time against the number of fixtures at equal error (issue 34)\n\n\
         The hall of `scenes::lamp_hall_xml` ({w}×{h}, 40 m, 16 pillars) lit by n fixtures \
         of the same total power, each one light (lamps shrink where they would touch). \
         `auto` is `--quality {}` as a user gets it (its pilot included in its time and free \
         to choose); `path` the path tracer with the light tree given auto's time. relMSE \
         against two path-traced halves of {REFERENCE_HALF_SPP} spp, their own remaining \
         error (`ref`) taken off (≤: at the floor of a twentieth of it, where the reference \
         cannot tell); `to {TARGET:.0e}` is seconds × relMSE / {TARGET:.0e}, the \
         time to that relMSE where error falls as 1/time. `mean` is auto's image mean over \
         the reference's (luminance). Mitsuba 3 (`llvm_ad_rgb`, its `path` integrator on the \
         same file, where it reads it: the spherical lamps) renders {MITSUBA_SPP} spp, its \
         relMSE scaled to auto's time.\n",
        quality.name()
    );
    let dir = out.join("flat-cost");
    std::fs::create_dir_all(&dir)?;
    std::fs::write(dir.join("downlight.ies"), downlight_ies())?;
    let mut series = Vec::new();
    // (--scene spheres or ies: one kind only)
    let kinds = [Fixture::Sphere, Fixture::Ies].into_iter().filter(|k| {
        args.scene.as_deref().is_none_or(|s| match k {
            Fixture::Sphere => "spheres".contains(s),
            Fixture::Ies => "ies".contains(s),
        })
    });
    for kind in kinds {
        let name = match kind {
            Fixture::Sphere => "spherical lamps",
            Fixture::Ies => "IES downlights",
        };
        let _ = writeln!(
            report,
            "\n### {name}\n\n| fixtures | load (s) | ref relMSE | auto (s) | auto's direct light | auto relMSE | mean | auto to {TARGET:.0e} (s) | path relMSE | path to {TARGET:.0e} (s) | auto's gain | Mitsuba 3 relMSE at auto's time (mean) | auto's gain over Mitsuba |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        );
        let mut rows: Vec<Row> = Vec::new();
        for &n in counts {
            let path = dir.join(format!("hall-{}-{n}.xml", name.replace(' ', "-")));
            std::fs::write(&path, lamp_hall_xml(n, w, h, kind))?;
            let t = Instant::now();
            let scene = manylights::scene::load(&path, &Default::default())?;
            let load = t.elapsed().as_secs_f64();
            let half =
                |seed| -> Result<Image> { Ok(render_path(&scene, REFERENCE_HALF_SPP, seed)?.rgb) };
            let (a, b) = (half(7)?, half(8)?);
            let ref_err = compare(&a, &b)?.rel_mse / 4.0;
            let reference = Image {
                pixels: a
                    .pixels
                    .iter()
                    .zip(&b.pixels)
                    .map(|(x, y)| 0.5 * (*x + *y))
                    .collect(),
                ..a
            };
            // (below a twentieth of the reference's own error nothing can be told: the
            // floor, marked ≤ in the table)
            let floor = 0.05 * ref_err;
            let err = |img: &Image| -> Result<f64> {
                Ok((compare(img, &reference)?.rel_mse - ref_err).max(floor))
            };
            let shown = |e: f64| {
                if e <= floor {
                    format!("≤ {e:.1e}")
                } else {
                    format!("{e:.2e}")
                }
            };
            let AutoAndPath {
                auto,
                auto_seconds: auto_s,
                choice,
                path: pt,
            } = auto_and_path(&scene, quality)?;
            let mean_ratio = |img: &Image| {
                manylights::math::luminance(img.mean())
                    / manylights::math::luminance(reference.mean())
            };
            let mitsuba = match (kind, mitsuba_python(args)) {
                (Fixture::Sphere, Some(py)) => {
                    let img = dir.join(format!("mitsuba-{n}.exr"));
                    match mitsuba_render(
                        &py,
                        &repo_root(),
                        &path,
                        "llvm_ad_rgb",
                        MITSUBA_SPP,
                        1,
                        &img,
                    ) {
                        Ok(t) => {
                            let m = Image::read(&img, true)?;
                            Some((err(&m)? * t / auto_s, mean_ratio(&m) as f64))
                        }
                        Err(why) => {
                            eprintln!("Mitsuba 3 on {}: {why}", path.display());
                            None
                        }
                    }
                }
                _ => None,
            };
            let row = Row {
                n,
                load,
                auto_s,
                auto_err: err(&auto.rgb)?,
                path_err: err(&pt.rgb)?,
                mitsuba,
            };
            let (m_err, m_gain) = match row.mitsuba {
                Some((e, mean)) => (
                    format!("{e:.2e} ({mean:.3})"),
                    format!("{:.1}×", e / row.auto_err),
                ),
                None => ("—".into(), "—".into()),
            };
            let line = format!(
                "| {n} | {load:.2} | {ref_err:.1e} | {auto_s:.2} | {choice} | {} | {:.3} | {:.1} | {} | {:.1} | {:.1}× | {m_err} | {m_gain} |",
                shown(row.auto_err),
                mean_ratio(&auto.rgb),
                row.auto_cost(),
                shown(row.path_err),
                row.path_cost(),
                row.path_err / row.auto_err
            );
            emit(&format!("{line}\n"));
            let _ = writeln!(report, "{line}");
            rows.push(row);
        }
        // growth of the cost at equal error between the pairs of counts
        let cost_at = |n: usize, f: fn(&Row) -> f64| rows.iter().find(|r| r.n == n).map(f);
        let growth =
            |lo: usize, hi: usize, f: fn(&Row) -> f64| match (cost_at(lo, f), cost_at(hi, f)) {
                (Some(a), Some(b)) => format!("{:.2}×", b / a),
                _ => "not run".into(),
            };
        let _ = writeln!(
            report,
            "\nCost at equal error, {name}: 100 → 10,000 fixtures auto {} (path {}); 10 → 100,000 auto {} (path {}); load 10 → {}: {:.2} → {:.2} s.",
            growth(100, 10_000, Row::auto_cost),
            growth(100, 10_000, Row::path_cost),
            growth(10, 100_000, Row::auto_cost),
            growth(10, 100_000, Row::path_cost),
            rows.last().map_or(0, |r| r.n),
            rows.first().map_or(0.0, |r| r.load),
            rows.last().map_or(0.0, |r| r.load),
        );
        series.push(Series {
            name: format!("auto, {name}"),
            points: rows.iter().map(|r| (r.n as f64, r.auto_cost())).collect(),
            dashed: false,
        });
        series.push(Series {
            name: format!("path, {name}"),
            points: rows.iter().map(|r| (r.n as f64, r.path_cost())).collect(),
            dashed: true,
        });
        if rows.iter().any(|r| r.mitsuba.is_some()) {
            series.push(Series {
                name: format!("Mitsuba 3, {name}"),
                points: rows
                    .iter()
                    .filter_map(|r| r.mitsuba.map(|m| (r.n as f64, r.auto_s * m.0 / TARGET)))
                    .collect(),
                dashed: true,
            });
        }
    }
    let svg = log_log_svg(
        &format!("time to relMSE {TARGET:.0e} in the hall ({w}×{h})"),
        "fixtures",
        "seconds",
        &series,
    );
    let plot = out.join("flat-cost.svg");
    manylights::image::atomic_write(&plot, |p| {
        std::fs::write(p, &svg).map_err(|e| e.to_string())
    })
    .map_err(anyhow::Error::msg)?;
    let _ = writeln!(
        report,
        "\n![time to equal error against fixtures](flat-cost.svg)\n"
    );
    Ok(())
}
