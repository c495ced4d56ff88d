//! Many-light benchmarks: instant radiosity (issue 4), lightcuts scaling (issue 5), and
//! equal-time comparisons against the path tracers on the anchor scenes.

use crate::common::{load_at, median, render_ml, render_path, BenchArgs};
use anyhow::{bail, Result};
use manylights::film::Film;
use manylights::gather::{GatherPoint, GatherSet};
use manylights::image::{compare, rel_mse_where, Image};
use manylights::manylight::{
    pass_lights, LightOptions, LightcutsOptions, ManyLightOptions, MdlcOptions, SolverOptions,
};
use manylights::math::{luminance, Rgb};
use manylights::sampling::Pcg32;
use manylights::scene::Scene;
use manylights::solve::brute::Brute;
use manylights::solve::lightcuts::Lightcuts;
use manylights::solve::lighttree::build_trees;
use manylights::solve::reconstruct::split_single;
use manylights::solve::slc::StochasticLightcuts;
use manylights::solve::{PointSolver, Subset};
use manylights::stats::RayStats;
use manylights::vpl::{ClampSetting, Columns};
use std::path::Path;
use std::time::Instant;

/// A many-light method with `lights` and `solver`.
fn ml(lights: LightOptions, solver: SolverOptions) -> ManyLightOptions {
    ManyLightOptions { lights, solver }
}

/// Lightcuts with threshold `error` and the default largest cut.
fn lightcuts(error: f32) -> SolverOptions {
    SolverOptions::Lightcuts(LightcutsOptions {
        error,
        ..Default::default()
    })
}

/// The reference image for a scene at a size: a bundled one when it matches, else a path
/// traced one cached under `out`.
fn reference(root: &Path, out: &Path, rel: &str, s: &Scene, spp: u32) -> Result<Image> {
    let (w, h) = (s.camera.width, s.camera.height);
    let bundled = root.join(rel.replace(".xml", ".exr").replace("cbox/", "cbox/ref/"));
    if let Ok(img) = Image::read(&bundled, false) {
        if img.width == w && img.height == h {
            return Ok(img);
        }
        if img.width % w == 0 && img.width / w == img.height / h {
            return Ok(img.downsample(img.width / w));
        }
    }
    let name = rel.replace('/', "_").replace(".xml", "");
    let cached = out.join(format!("ref-{name}-{w}x{h}-{spp}spp.exr"));
    if let Ok(img) = Image::read(&cached, false) {
        return Ok(img);
    }
    eprintln!(
        "rendering a {spp}-spp reference of {rel} at {w}x{h} (cached in {})",
        cached.display()
    );
    let r = render_path(s, spp, 12345)?;
    r.rgb.write_exr(
        &cached,
        &[("reference".into(), format!("path tracer, {spp} spp"))],
        &[],
    )?;
    Ok(r.rgb)
}

pub fn bench_ir(root: &Path, out: &Path, quick: bool, report: &mut String) -> Result<()> {
    let counts: Vec<usize> = if quick {
        vec![1000, 4000]
    } else {
        vec![1000, 10_000, 100_000]
    };
    let scenes = [
        ("scenes/cbox/cbox.xml", 128usize, 128usize),
        ("scenes/cbox/cbox-glossy.xml", 128, 128),
        ("scenes/interior/interior.xml", 160, 120),
    ];
    let mut s = String::from(
        "## Instant radiosity (issue 4)\n\nEach row: one set of virtual lights, 4 interleaved gather points per pixel, relMSE against the reference \
         (Mitsuba 3's for the boxes, box-filtered to the size; our path tracer at 4096 spp for the interior). Brute force sums every light; \
         rows marked lightcuts use it instead (brute force at 100k lights would take tens of minutes per row).\n\n\
         | scene | lights | variant | solver | seconds | relMSE | image mean ÷ reference | clamped away |\n|---|---|---|---|---|---|---|---|\n",
    );
    for (rel, w, h) in scenes {
        let sc = load_at(root, rel, w, h)?;
        let reference = reference(root, out, rel, &sc, 4096)?;
        for &n in &counts {
            for (variant, comp, vsl) in [
                ("clamped", false, false),
                ("clamped + compensation", true, false),
                ("VSL", false, true),
            ] {
                let solver = if n > 20_000 {
                    lightcuts(0.02)
                } else {
                    SolverOptions::Brute
                };
                let irs = ml(
                    LightOptions {
                        vpls: n,
                        compensate: comp,
                        vsl,
                        ..Default::default()
                    },
                    solver.clone(),
                );
                let (r, rep) = render_ml(&sc, &irs, 4, 1)?;
                let st = compare(&r.rgb, &reference)?;
                let lum = |m: [f64; 3]| 0.2126 * m[0] + 0.7152 * m[1] + 0.0722 * m[2];
                s += &format!(
                    "| {} | {} | {} | {} | {:.2} | {:.2e} | {:.4} | {:.2}% |\n",
                    rel.rsplit('/').next().unwrap_or(rel),
                    n,
                    variant,
                    if solver == SolverOptions::Brute {
                        "brute"
                    } else {
                        "lightcuts"
                    },
                    r.seconds,
                    st.rel_mse,
                    lum(st.mean_ratio),
                    rep.clamped_fraction * 100.0
                );
                eprint!(".");
            }
        }
    }
    eprintln!();
    crate::common::emit(&s);
    report.push_str(&s);
    Ok(())
}

/// One camera sample per pixel: gather points with their pixel.
fn gather_points(s: &Scene) -> Vec<(usize, GatherPoint<'_>)> {
    let set = GatherSet::one_per_pixel(s, &s.camera);
    set.pixel
        .iter()
        .zip(set.points)
        .map(|(&p, gp)| (p as usize, gp))
        .collect()
}

/// [`solve_once`] `repeats` times: the image of the last and the median time (the
/// solvers are deterministic for given gather points, so the images are equal).
fn solve_all(
    cols: &Columns,
    solver: &dyn PointSolver,
    gps: &[(usize, GatherPoint)],
    npx: usize,
    repeats: usize,
) -> (Vec<Rgb>, f64, f64, u32) {
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..repeats.max(1) {
        let r = solve_once(cols, solver, gps, npx);
        times.push(r.1);
        last = Some(r);
    }
    times.sort_by(f64::total_cmp);
    let (img, _, mean, mx) = last.expect("at least one run");
    (img, times[times.len() / 2], mean, mx)
}

/// Sums `solver` over gather points (in parallel); returns per-pixel values, seconds, mean
/// and max of `evaluated`.
fn solve_once(
    cols: &Columns,
    solver: &dyn PointSolver,
    gps: &[(usize, GatherPoint)],
    npx: usize,
) -> (Vec<Rgb>, f64, f64, u32) {
    use rayon::prelude::*;
    let t = Instant::now();
    let res: Vec<(usize, Rgb, u32)> = gps
        .par_iter()
        .map(|(px, gp)| {
            let mut st = RayStats::default();
            let sh = solver.shade(
                cols,
                gp,
                Subset::ALL,
                &mut Pcg32::new(*px as u64, 3),
                &mut st,
            );
            (*px, gp.weight * sh.value, sh.evaluated)
        })
        .collect();
    let secs = t.elapsed().as_secs_f64();
    let mut img = vec![Rgb::ZERO; npx];
    let (mut sum, mut mx) = (0u64, 0u32);
    for (px, v, e) in res {
        img[px] += v;
        sum += e as u64;
        mx = mx.max(e);
    }
    (img, secs, sum as f64 / gps.len().max(1) as f64, mx)
}

/// Lightcuts with reconstruction cuts between full cuts every `spacing` pixels
/// ([`Lightcuts::shade_image`]): the image, the seconds and the mean cut. Pixels with
/// several gather points (specular chains) get full cuts for each.
fn solve_reconstructed(
    cols: &Columns,
    lc: &Lightcuts,
    gps: &[(usize, GatherPoint)],
    (w, h): (usize, usize),
    spacing: usize,
) -> (Vec<Rgb>, f64, f64) {
    let (grid, others) = split_single(w * h, gps.iter().copied());
    let t = Instant::now();
    let (shades, _) = lc.shade_image(cols, &grid, (w, h), spacing, &|px| Pcg32::new(px as u64, 3));
    let (mut img, _, _, _) = solve_once(cols, lc, &others, w * h);
    let secs = t.elapsed().as_secs_f64();
    let mut cut = 0.0;
    for (px, sh) in shades.iter().enumerate() {
        if let Some(gp) = &grid[px] {
            img[px] += gp.weight * sh.value;
            cut += sh.evaluated as f64;
        }
    }
    (img, secs, cut / grid.iter().flatten().count().max(1) as f64)
}

/// Share of the pixels (of those `pick` keeps with more than 1% of the mean luminance)
/// whose luminance is within 2% of brute force's, as tests/lightcuts.rs counts them.
fn within_2pct(a: &[Rgb], b: &[Rgb], pick: &dyn Fn(usize) -> bool) -> f64 {
    let lb: Vec<f32> = b.iter().map(|c| luminance(*c)).collect();
    let picked: Vec<usize> = (0..b.len()).filter(|&i| pick(i)).collect();
    let mean = picked.iter().map(|&i| lb[i]).sum::<f32>() / picked.len().max(1) as f32;
    let (mut ok, mut n) = (0usize, 0usize);
    for &i in &picked {
        if lb[i] < 0.01 * mean {
            continue;
        }
        n += 1;
        if (luminance(a[i]) - lb[i]).abs() <= 0.02 * lb[i] {
            ok += 1;
        }
    }
    ok as f64 / n.max(1) as f64
}

/// MDLC: the cost of 16 gather points per pixel against one (target ≤ 3×), next to plain
/// lightcuts with a cut per gather point. Whole renders (gather, trees, cuts) at 128×128.
fn bench_mdlc(root: &Path, quick: bool) -> Result<String> {
    let (w, h) = if quick { (48, 48) } else { (128, 128) };
    let mut s = format!(
        "\nMultidimensional lightcuts: whole renders at {w}×{h} (cbox, 10k lights, error 2%, max cut 1000), time at 16 gather \
         points per pixel over time at 1 (target ≤ 3×), and lightcuts with one cut per gather point for comparison; median of 3.\n\n\
         | solver | 1 gp/px s | 16 gp/px s | ratio | mean pairs or cut per pixel at 16 |\n|---|---|---|---|---|\n"
    );
    let sc = load_at(root, "scenes/cbox/cbox.xml", w, h)?;
    for (name, solver) in [
        ("mdlc", SolverOptions::Mdlc(MdlcOptions::default())),
        ("lightcuts", lightcuts(0.02)),
    ] {
        let irs = ml(
            LightOptions {
                vpls: 10_000,
                emission_spp: 1,
                ..Default::default()
            },
            solver,
        );
        let time = |spp: u32| -> Result<(f64, f64)> {
            let mut t = Vec::new();
            let mut cut = 0.0;
            for seed in 0..3 {
                let (r, rep) = render_ml(&sc, &irs, spp, seed)?;
                t.push(r.seconds);
                cut = rep.mean_cut * if name == "lightcuts" { spp as f64 } else { 1.0 };
            }
            t.sort_by(f64::total_cmp);
            Ok((t[1], cut))
        };
        let (t1, _) = time(1)?;
        let (t16, c16) = time(16)?;
        s += &format!(
            "| {name} | {t1:.2} | {t16:.2} | {:.2}× | {c16:.0} |\n",
            t16 / t1
        );
    }
    Ok(s)
}

pub fn bench_lightcuts(root: &Path, args: &BenchArgs, report: &mut String) -> Result<()> {
    let quick = args.quick;
    let counts: Vec<usize> = match &args.lights {
        Some(l) => l.clone(),
        None if quick => vec![1000, 10_000],
        None => vec![1000, 10_000, 100_000, 1_000_000],
    };
    let scenes: Vec<_> = [
        ("scenes/cbox/cbox.xml", 128usize, 128usize),
        ("scenes/interior/interior.xml", 160, 120),
    ]
    .into_iter()
    .filter(|(rel, _, _)| args.scene.as_ref().is_none_or(|f| rel.contains(f.as_str())))
    .collect();
    if scenes.is_empty() {
        bail!("--scene matches neither cbox nor interior");
    }
    let reps = if quick { 1 } else { 3 };
    let mut s = String::from(
        "## Lightcuts scaling (issue 5)\n\nTimes are medians of 3 runs (1 with --quick); lightcuts, brute force and reconstruction cuts take turns, so that the machine's drift falls on all alike. One gather point per pixel, error target 2% (cluster bound share 1/4), max cut 1000, \
         geometry clamp auto. Brute force runs on the same lights and gather points: on every pixel up to 10k lights, on 1 pixel in 64 \
         (8×8 subsampling) above, its time scaled by 64. relMSE is lightcuts against brute force on the pixels brute force computed.\n\n\
         | scene | lights | mean cut | cut % of lights | max cut | lightcuts s | brute s | speedup | relMSE vs brute | tree build s | tree MiB | node bytes |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut slc_rows = String::new();
    let mut recon_rows = String::new();
    for (rel, w, h) in scenes {
        let sc = load_at(root, rel, w, h)?;
        // as a session does: the sky's lights leave from where the camera sees it
        manylights::scene::openings::sky_guides(&sc);
        let gps = gather_points(&sc);
        let npx = w * h;
        for &n in &counts {
            let opts = LightOptions {
                vpls: n,
                ..Default::default()
            };
            let vls = pass_lights(&sc, &sc.camera, &opts, sc.integrator.max_depth, 1, 0);
            let cols =
                Columns::clamped(&sc, &vls, ClampSetting::Auto, false).with_relative_clamp(None);
            let trees = build_trees(&vls, &cols.cache, sc.geometry.bounds.diagonal().length(), 1);
            let (build_s, tree_bytes) = (trees.build_seconds, trees.bytes());
            let lc = Lightcuts::new(trees, 0.02, 1000);
            let sub = n > 10_000;
            // (off the reconstruction grids, whose pixels have full cuts)
            let pick = |px: usize| !sub || (px % w % 8 == 3 && px / w % 8 == 5);
            let sub_gps: Vec<(usize, GatherPoint)> =
                gps.iter().filter(|(p, _)| pick(*p)).cloned().collect();
            // the timed runs take turns (lightcuts, brute force, reconstruction at each
            // spacing), so that the machine's drift over minutes falls on all alike
            const SPACINGS: [usize; 2] = [4, 8];
            let (mut t_lc, mut t_b) = (Vec::new(), Vec::new());
            let mut t_r: [Vec<f64>; 2] = Default::default();
            let (mut last_lc, mut last_b, mut last_r) = (None, None, [None, None]);
            for _ in 0..reps.max(1) {
                let r = solve_once(&cols, &lc, &gps, npx);
                t_lc.push(r.1);
                last_lc = Some(r);
                let r = solve_once(&cols, &Brute, &sub_gps, npx);
                t_b.push(r.1);
                last_b = Some(r);
                for (k, spacing) in SPACINGS.into_iter().enumerate() {
                    let r = solve_reconstructed(&cols, &lc, &gps, (w, h), spacing);
                    t_r[k].push(r.1);
                    last_r[k] = Some(r);
                }
            }
            let (img_lc, _, mean_cut, max_cut) = last_lc.expect("at least one run");
            let t_lc = median(t_lc);
            let img_b = last_b.expect("at least one run").0;
            let scale = gps.len() as f64 / sub_gps.len().max(1) as f64;
            let t_brute = median(t_b) * scale;
            let e = rel_mse_where(&img_lc, &img_b, pick);
            let ok_lc = within_2pct(&img_lc, &img_b, &pick);
            for (k, spacing) in SPACINGS.into_iter().enumerate() {
                let (img_r, _, cut_r) = last_r[k].take().expect("at least one run");
                let t_r = median(std::mem::take(&mut t_r[k]));
                recon_rows += &format!(
                    "| {} | {} | {spacing} | {cut_r:.1} | {t_r:.2} | {:.0}× | {:.2}× | {:.2e} | {:.2}% | {:.2e} | {:.2}% |\n",
                    rel.rsplit('/').next().unwrap_or(rel),
                    vls.len(),
                    t_brute / t_r,
                    t_lc / t_r,
                    rel_mse_where(&img_r, &img_b, pick),
                    100.0 * within_2pct(&img_r, &img_b, &pick),
                    e,
                    100.0 * ok_lc,
                );
            }
            s += &format!(
                "| {} | {} | {:.1} | {:.3}% | {} | {:.2} | {:.1}{} | {:.0}× | {:.2e} | {:.3} | {:.1} | {} |\n",
                rel.rsplit('/').next().unwrap_or(rel),
                vls.len(),
                mean_cut,
                100.0 * mean_cut / vls.len() as f64,
                max_cut,
                t_lc,
                t_brute,
                if sub { " (scaled)" } else { "" },
                t_brute / t_lc,
                e,
                build_s,
                tree_bytes as f64 / (1u64 << 20) as f64,
                std::mem::size_of::<manylights::solve::lighttree::LtNode>()
            );
            eprint!(".");
            if n == 10_000 {
                // stochastic lightcuts: unbiased, one light per cluster; its error falls as 1/time
                let slc = StochasticLightcuts {
                    trees: lc.trees,
                    error: lc.error,
                    max_cut: lc.max_cut,
                };
                let (img_s, t_s, cut_s, _) = solve_all(&cols, &slc, &gps, npx, reps);
                let e_s = rel_mse_where(&img_s, &img_b, pick);
                // time SLC needs for lightcuts' error, extrapolating variance ∝ 1/samples
                let t_eq = t_s * (e_s / e.max(1e-12));
                slc_rows += &format!(
                    "| {} | {} | {:.1} | {:.2} | {:.2e} | {:.2} | {:.2e} | {:.2} | {:.2} |\n",
                    rel.rsplit('/').next().unwrap_or(rel),
                    vls.len(),
                    cut_s,
                    t_s,
                    e_s,
                    t_lc,
                    e,
                    t_eq,
                    t_eq / t_lc
                );
            }
        }
    }
    eprintln!();
    s += "\nStochastic vs deterministic lightcuts on the same lights (10k) and gather points, errors against brute force. \
          'SLC time at LC's error' extrapolates SLC's variance as 1/samples.\n\n\
          | scene | lights | SLC mean cut | SLC s | SLC relMSE | LC s | LC relMSE | SLC time at LC's error | ratio |\n|---|---|---|---|---|---|---|---|---|\n";
    s += &slc_rows;
    s += "\nReconstruction cuts (Walter et al. 2005, §5): full cuts every `spacing` pixels, cuts guided by the four around between them \
          (`--reconstruct`); same lights and gather points, errors against brute force on its pixels. 'within 2%': pixels (above 1% of the \
          mean) whose luminance is within 2% of brute force's, the tests' criterion (target ≥ 99%).\n\n\
          | scene | lights | spacing | mean cut | s | speedup vs brute | vs full lightcuts | relMSE vs brute | within 2% | lightcuts relMSE | lightcuts within 2% |\n\
          |---|---|---|---|---|---|---|---|---|---|---|\n";
    s += &recon_rows;
    if args.scene.is_none() && args.lights.is_none() {
        s += &bench_mdlc(root, quick)?;
    }
    crate::common::emit(&s);
    report.push_str(&s);
    Ok(())
}

/// Secant steps on a render parameter `x` (from `start`, with a calibration `(x, seconds)`)
/// until a render lands within 90–102% of `budget`, at most four: the longest render within
/// the budget, if any. `render(x)` returns the parameter it used (rounded,
/// clamped) and the render.
fn fit_to_budget(
    budget: f64,
    start: f64,
    calibration: (f64, f64),
    mut render: impl FnMut(f64) -> Result<(f64, Film)>,
) -> Result<Option<(f64, Film)>> {
    let (mut x, mut last) = (start, calibration);
    let mut kept: Option<(f64, Film)> = None;
    for _ in 0..4 {
        let (used, r) = render(x)?;
        let t = r.seconds;
        let done = (0.9 * budget..=1.02 * budget).contains(&t);
        let next = if used == last.0 {
            used
        } else {
            let slope = (t - last.1) / (used - last.0);
            if slope.abs() < 1e-9 {
                used
            } else {
                used + (budget - t) / slope
            }
        };
        last = (used, t);
        if t <= 1.02 * budget && kept.as_ref().is_none_or(|(_, k)| t > k.seconds) {
            kept = Some((used, r));
        }
        if done || next == used {
            break;
        }
        x = next;
    }
    Ok(kept)
}

/// Seeds each equal-time row is rendered with (one seed's relMSE moves ±20% on the cbox).
const EQUAL_TIME_SEEDS: u64 = 3;

/// A row's figures over seeds: `first` is the render at `seed`; `render(s)` renders the same
/// settings at seed `s`. Median seconds and mean relMSE against `reference` over
/// `seeds` seeds from `seed` on.
fn over_seeds(
    first: Film,
    seed: u64,
    seeds: u64,
    reference: &Image,
    mut render: impl FnMut(u64) -> Result<Film>,
) -> Result<(f64, f64)> {
    let mut times = vec![first.seconds];
    let mut err = compare(&first.rgb, reference)?.rel_mse;
    for k in 1..seeds.max(1) {
        let r = render(seed + k)?;
        times.push(r.seconds);
        err += compare(&r.rgb, reference)?.rel_mse;
    }
    Ok((median(times), err / seeds.max(1) as f64))
}

/// Equal-time comparison on the anchor scenes: our path tracer, IR with lightcuts and with
/// MDLC, each given the anchor's time. `py`: a Python with Mitsuba 3, which then renders the
/// Mitsuba anchors again in this run (their time is the budget, their error the one to
/// beat); without it, or with `quick`, the recorded figures stand in.
pub fn bench_equal_time(
    root: &Path,
    quick: bool,
    scene: Option<&str>,
    py: Option<&str>,
    out: &Path,
    report: &mut String,
) -> Result<()> {
    let seeds = if quick { 1 } else { EQUAL_TIME_SEEDS };
    let mut s = format!(
        "## Equal time on the anchor scenes (issues 4, 5)\n\n256x256; each of our rows is the median time and mean relMSE of {seeds} seeds, relMSE against the bundled Mitsuba 3 references (their own noise: \
         cbox about 3.7e-6 (Mitsuba 73,728 spp), many-light box 5.9e-5). Anchors marked 'this run' were rendered by Mitsuba 3.9.1 (llvm_ad_rgb, the machine's own time and error); \
         'recorded' ones are the figures in scenes/cbox/PROVENANCE.md (another machine of the same kind). Ours measured now.\n\n\
         | scene | renderer | settings | seconds | relMSE | anchor at its time | ratio (anchor ÷ ours) |\n|---|---|---|---|---|---|---|\n",
    );
    // (scene, recorded time, recorded error, anchor, Mitsuba spp when it is Mitsuba's)
    let cases: Vec<(&str, f64, f64, &str, Option<u32>)> = vec![
        (
            "scenes/cbox/cbox.xml",
            5.6,
            1.1e-3,
            "Mitsuba 3 path, 256 spp",
            Some(256),
        ),
        (
            "scenes/cbox/cbox.xml",
            19.5,
            3.0e-4,
            "Mitsuba 3 path, 1024 spp",
            Some(1024),
        ),
        (
            "scenes/cbox/cbox-manylights.xml",
            12.3,
            3.3e-3,
            "Cycles light tree, 64 spp",
            None,
        ),
        (
            "scenes/cbox/cbox-manylights.xml",
            33.0,
            2.9e-3,
            "Mitsuba 3 path, 1024 spp",
            Some(1024),
        ),
    ];
    let cases = cases
        .into_iter()
        .filter(|c| scene.is_none_or(|f| c.0.contains(f)));
    for (rel, budget, anchor_err, anchor, mts_spp) in cases {
        let file = rel.rsplit('/').next().unwrap_or(rel);
        let sc = load_at(root, rel, 256, 256)?;
        let reference = Image::read(
            &root.join(rel.replace("cbox/", "cbox/ref/").replace(".xml", ".exr")),
            false,
        )?;
        let (mut budget, mut anchor_err, mut anchor) =
            (budget, anchor_err, format!("{anchor} (recorded)"));
        if let (Some(py), Some(spp), false) = (py, mts_spp, quick) {
            let img = out.join(format!(
                "equal-time-mitsuba-{}-{spp}.exr",
                file.trim_end_matches(".xml")
            ));
            let measured = crate::common::mitsuba_render(
                py,
                root,
                &root.join(rel),
                "llvm_ad_rgb",
                spp,
                1,
                &img,
            )
            .and_then(|t| {
                let e = Image::read(&img, false)
                    .and_then(|i| compare(&i, &reference))
                    .map_err(|e| e.to_string())?;
                Ok((t, e.rel_mse))
            });
            match measured {
                Ok((t, e)) => {
                    (budget, anchor_err) = (t, e);
                    anchor = format!("Mitsuba 3 path, {spp} spp (this run)");
                }
                Err(why) => eprintln!("Mitsuba 3 anchor not re-run ({why}): recorded figures"),
            }
        }
        let budget = if quick { budget / 4.0 } else { budget };
        // path tracer: spp fitted to the budget from two calibration runs (a fixed cost
        // plus one per sample: scaling one short run left a third of the budget unused)
        let pt_at = |spp: u32, seed: u64| render_path(&sc, spp, seed);
        let cal = |spp: u32| pt_at(spp, 0).map(|r| r.seconds);
        let (t8, t32) = (cal(8)?, cal(32)?);
        let per = ((t32 - t8) / 24.0).max(1e-4);
        let spp = (((budget - (t8 - 8.0 * per)) / per) as u32).max(1);
        // (the line alone overshot a 47 s budget by 14%: secant steps from the renders)
        let fit = fit_to_budget(budget, spp as f64, (32.0, t32), |x| {
            let spp = (x as u32).max(1);
            Ok((spp as f64, pt_at(spp, 3)?))
        })?;
        if let Some((spp, r)) = fit {
            let spp = spp as u32;
            let (t, e) = over_seeds(r, 3, seeds, &reference, |seed| pt_at(spp, seed))?;
            s += &format!(
                "| {} | manylights path | {} spp | {:.1} | {:.2e} | {} {:.1e} @ {:.1} s | {:.1} |\n",
                file,
                spp,
                t,
                e,
                anchor,
                anchor_err,
                budget,
                anchor_err / e
            );
        }
        // IR + lightcuts: passes of 10k lights at 2 gather points per pixel until the budget
        let irs = ml(
            LightOptions {
                vpls: 10_000,
                ..Default::default()
            },
            lightcuts(0.08),
        );
        let (cal, _) = render_ml(&sc, &irs, 2, 1)?;
        let passes = ((budget / cal.seconds) as u32).max(1);
        let mut lc = irs.clone();
        lc.lights.passes = passes;
        let lc_at = |seed: u64| Ok(render_ml(&sc, &lc, 2, seed)?.0);
        let (t, e) = over_seeds(lc_at(2)?, 2, seeds, &reference, lc_at)?;
        s += &format!(
            "| {} | manylights lightcuts | 10k lights × {} passes, 2 gather/pixel, error 8% | {:.1} | {:.2e} | {} {:.1e} @ {:.1} s | {:.1} |\n",
            file,
            passes,
            t,
            e,
            anchor,
            anchor_err,
            budget,
            anchor_err / e
        );
        // IR as issue 4 asks for it, clamped + compensated, summed by MDLC: one light set,
        // gather points per pixel fitted to the budget from two calibration renders (its
        // cost grows slower than linearly in them). More lights cost a fixed time (tracing,
        // the tree, the first cut) and little per gather point, and lower the light set's
        // own noise: a million wins wherever it fits, 100k fits the shortest budgets. Two
        // cluster thresholds: a loose one (error 0.32, 2% of the pixel per pair) pays for
        // many gather points, a tighter one (0.16) for less correlated error between them.
        let mdlc = |vpls: usize, error: f32| {
            ml(
                LightOptions {
                    vpls,
                    compensate: true,
                    ..Default::default()
                },
                SolverOptions::Mdlc(MdlcOptions {
                    error,
                    ..Default::default()
                }),
            )
        };
        // the fitted render is seed 2; the row adds seeds 3, 4, ...
        let mut row = |vpls: usize, error: f32, spp: u32, r: Film| {
            let irs = mdlc(vpls, error);
            let at = |seed: u64| Ok(render_ml(&sc, &irs, spp, seed)?.0);
            let (t, e) = over_seeds(r, 2, seeds, &reference, at)?;
            s += &format!(
                "| {} | manylights mdlc + compensation | {}k lights, {} gather/pixel, error {:.0}% | {:.1} | {:.2e} | {} {:.1e} @ {:.1} s | {:.1} |\n",
                file,
                vpls / 1000,
                spp,
                error * 100.0,
                t,
                e,
                anchor,
                anchor_err,
                budget,
                anchor_err / e
            );
            Ok::<(), anyhow::Error>(())
        };
        for (vpls, error) in [(100_000, 0.32), (1_000_000, 0.16)] {
            let irs = mdlc(vpls, error);
            let (c2, _) = render_ml(&sc, &irs, 2, 1)?;
            let (c8, _) = render_ml(&sc, &irs, 8, 1)?;
            let b = ((c8.seconds - c2.seconds) / 6.0).max(1e-3);
            let a = c2.seconds - 2.0 * b;
            if a >= budget {
                continue; // the light set alone takes the budget
            }
            // the line through the calibrations overestimates the cost of many gather
            // points: secant steps from the renders themselves
            let spp = (((budget - a) / b) as u32).clamp(1, 2048);
            let fit = fit_to_budget(budget, spp as f64, (8.0, c8.seconds), |spp| {
                let spp = (spp as u32).clamp(1, 2048);
                Ok((spp as f64, render_ml(&sc, &irs, spp, 2)?.0))
            })?;
            match fit {
                // a light set that leaves room for only a few gather points per pixel is
                // not this row's method (one calibration run's noise can put it there)
                Some((spp, _)) if spp < 4.0 => {
                    eprintln!(
                        "{file}: {}k lights leave room for {spp} gather points: row skipped",
                        vpls / 1000
                    )
                }
                Some((spp, r)) => row(vpls, error, spp as u32, r)?,
                None => {}
            }
        }
        // 300k lights, 16 gather points, the cluster threshold fitted to the budget: more
        // gather points cost more and gain little there (at Mitsuba's 256-spp time, 16, 24
        // and 32 gave relMSE × seconds of 4.8e-4, 5.0e-4 and 4.9e-4; 12 and 8 did worse) —
        // the cut error is the floor, so the budget goes to a tighter threshold (its cost
        // grows about as 1/error; loose thresholds take more samples per pair, see
        // `Mdlc::samples_for`)
        const GATHER: u32 = 16;
        let at = |error: f64| mdlc(300_000, error.clamp(0.01, 1.0) as f32);
        let (c, _) = render_ml(&sc, &at(0.5), GATHER, 1)?;
        // cost ∝ 1/error from the calibration, then secant steps in log error
        let guess = (0.5 * c.seconds / budget).clamp(0.01, 1.0);
        let fit = fit_to_budget(budget, guess.ln(), (0.5f64.ln(), c.seconds), |le| {
            let error = le.exp().clamp(0.01, 1.0);
            Ok((error.ln(), render_ml(&sc, &at(error), GATHER, 2)?.0))
        })?;
        if let Some((le, r)) = fit {
            row(300_000, le.exp().clamp(0.01, 1.0) as f32, GATHER, r)?;
        }
        eprint!(".");
    }
    eprintln!();
    crate::common::emit(&s);
    report.push_str(&s);
    Ok(())
}
