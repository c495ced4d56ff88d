//! `bench daylight`: rooms lit through their windows (issue 33). The path tracer's sky
//! sampling through the openings it finds (`light::guide`) against sampling the whole
//! sky, at equal samples per pixel, on the bundled interior under three skies; the same
//! lights, the same seeds, the guided and the unguided renders alternated.

use crate::common::{emit, median, render_path, BenchArgs};
use anyhow::Result;
use manylights::auto::Quality;
use manylights::film::Film;
use manylights::image::compare;
use manylights::light::sunsky::{daylight, Up};
use manylights::scene::{self, LoadOptions, Scene};
use manylights::session::{Method, Session, Settings};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// The automatic pipeline at `quality`, as a user gets it (its pilot included).
fn render_auto(scene: &Scene, quality: Quality, seed: u64) -> Result<Film> {
    let mut settings = Settings::new(Method::Auto(quality));
    settings.seed = seed;
    let session = Session::prepare(scene, settings)?;
    Ok(session
        .render_with_report(&|_| {}, &AtomicBool::new(false))?
        .0)
}

/// A daylight override: `--sun` and `--sky`'s turbidity.
type Sky<'a> = Option<(&'a str, Option<f32>)>;

/// The interior under `sky` (None: its own directional sun and constant sky) at `w × h`;
/// `guided: false` turns the sky guides off.
fn interior(root: &Path, sky: Sky, (w, h): (usize, usize), guided: bool) -> Result<Scene> {
    let opts = LoadOptions {
        daylight: sky
            .map(|(sun, t)| daylight(Some(sun), t, Up::Y))
            .transpose()
            .map_err(anyhow::Error::msg)?,
        // daylight alone: the ceiling lamp off
        params: vec![("lamp".into(), "0, 0, 0".into())],
        ..Default::default()
    };
    let mut d = scene::load_desc(&root.join("scenes/interior/interior.xml"), &opts)?;
    d.film.width = w;
    d.film.height = h;
    let s = scene::build::build(d)?;
    if !guided {
        let _ = s.lights.guide.set(None);
    }
    Ok(s)
}

pub fn bench_daylight(root: &Path, args: &BenchArgs, report: &mut String) -> Result<()> {
    let quick = args.quick;
    let size = if quick { (64, 48) } else { (96, 72) };
    let ref_spp = if quick { 1024 } else { 4096 };
    let spps: &[u32] = if quick { &[16] } else { &[16, 64] };
    let seeds = if quick { 2 } else { args.repeats.max(2) };
    let skies: [(&str, Sky); 3] = [
        ("its own sun and constant sky", None),
        ("sun and sky (--sun 29,112)", Some(("29,112", None))),
        ("sky alone (--sun off --sky 3)", Some(("off", Some(3.0)))),
    ];
    let mut s = format!(
        "## Daylight through openings (issue 33)\n\nThe bundled interior at {}×{}, lit through its window alone (its ceiling lamp off, `-D lamp=0,0,0`); the path tracer (Sobol; max depth 2: direct light alone, what sky sampling decides; 8: all of it) sampling the sky through the openings its guide found, against the same path tracer sampling the whole sky, at equal samples per pixel; and the automatic pipeline (preview, with its pilot) whose sky's virtual lights leave from where the regions see the sky, against one whose leave from the whole sky. relMSE against the guided path tracer at {ref_spp} spp (unbiased either way), the median over {seeds} seeds; seconds are medians of the same renders, guided and unguided alternated. The guide's build (camera paths and its rays) is timed apart.\n\n\
         | sky | max depth | spp | guided relMSE | whole-sky relMSE | ratio | guided s | whole-sky s | guide build s | regions (guided) |\n|---|---|---|---|---|---|---|---|---|---|\n",
        size.0, size.1
    );
    for (name, sky) in skies {
        for depth in [2, 8] {
            let mut guided = interior(root, sky, size, true)?;
            let mut plain = interior(root, sky, size, false)?;
            for s in [&mut guided, &mut plain] {
                s.integrator.max_depth = depth;
                // the sky seen straight through the window is left out: its edges' antialiasing
                // noise is the same either way and would hide what the sampling changes
                s.integrator.hide_emitters = true;
            }
            let t = Instant::now();
            let g = scene::openings::sky_guides(&guided);
            let build_s = t.elapsed().as_secs_f64();
            let regions = g.map(|g| g.regions()).unwrap_or((0, 0));
            let reference = render_path(&guided, ref_spp, 999)?;
            // one row: guided and unguided renders by `render` (scene, seed), seeds
            // alternated
            let mut row = |label: &str,
                           render: &dyn Fn(&Scene, u64) -> Result<Film>|
             -> Result<()> {
                let (mut eg, mut ep, mut tg, mut tp) = (vec![], vec![], vec![], vec![]);
                for seed in 0..seeds as u64 {
                    for (scene, e, t) in [(&guided, &mut eg, &mut tg), (&plain, &mut ep, &mut tp)] {
                        let f = render(scene, seed)?;
                        e.push(compare(&f.rgb, &reference.rgb)?.rel_mse);
                        t.push(f.seconds);
                    }
                }
                let (eg, ep) = (median(eg), median(ep));
                s += &format!(
                    "| {name} | {depth} | {label} | {eg:.2e} | {ep:.2e} | {:.2}× | {:.2} | {:.2} | {build_s:.2} | {} ({}) |\n",
                    ep / eg,
                    median(tg),
                    median(tp),
                    regions.0,
                    regions.1
                );
                eprint!(".");
                Ok(())
            };
            for &spp in spps {
                row(&spp.to_string(), &|sc, seed| render_path(sc, spp, seed))?;
            }
            if depth == 8 {
                // the many-light pipeline: the sky's virtual lights leave from where the
                // camera's regions see it (or from the whole sky)
                row("auto preview", &|sc, seed| {
                    render_auto(sc, Quality::Preview, seed)
                })?;
            }
        }
    }
    s += "\n";
    emit(&s);
    report.push_str(&s);
    Ok(())
}
