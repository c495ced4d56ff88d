//! `pt`: path-tracing throughput against Mitsuba 3 (scalar and LLVM variants), alternated
//! round by round, on the Cornell box and a 261k-triangle version of it.

use crate::common::{median, mitsuba_python, mitsuba_render, render_with, BenchArgs};
use crate::scenes::highpoly_scene;
use anyhow::{bail, Result};
use manylights::image::{compare, Image};
use manylights::sampling::SamplerKind;
use manylights::scene::{self, LoadOptions};
use manylights::session::{Method, Settings};
use std::path::Path;

struct PtRow {
    scene: String,
    renderer: String,
    seconds: f64,
    samples_per_s: f64,
    rel_mse: Option<f64>,
}

/// How a `bench pt` row names our sampler: the scene's own (the first row) or ours.
fn sampler_label(kind: SamplerKind, scenes: bool) -> String {
    let name = kind.name();
    if scenes {
        format!("{name}, the scene's")
    } else {
        name.to_string()
    }
}

pub fn bench_pt(args: &BenchArgs, root: &Path, report: &mut String) -> Result<()> {
    let spp: u32 = args.spp.unwrap_or(if args.quick { 16 } else { 64 });
    if spp == 0 {
        bail!("--spp must be at least 1");
    }
    let max_depth = 8;
    let scenes = vec![
        (
            "cbox".to_string(),
            root.join("scenes/cbox/cbox.xml"),
            Some(root.join("scenes/cbox/ref/cbox.exr")),
        ),
        (
            "cbox-highpoly (261k tris)".to_string(),
            highpoly_scene(root, &args.out)?,
            None,
        ),
    ];
    let mts = mitsuba_python(args);
    let mut rows: Vec<PtRow> = Vec::new();
    for (name, path, reference) in &scenes {
        let mut desc = scene::load_desc(path, &LoadOptions::default())?;
        desc.integrator.max_depth = max_depth;
        let s = scene::build::build(desc)?;
        let pixels = (s.camera.width * s.camera.height) as f64;
        // ours with the sampler the scene names (Mitsuba renders with it too), and with
        // our Sobol where that is another
        let mut samplers = vec![s.integrator.sampler.unwrap_or(SamplerKind::Sobol)];
        if samplers[0] != SamplerKind::Sobol {
            samplers.push(SamplerKind::Sobol);
        }
        // Rounds alternate the renderers (ours, then each Mitsuba variant, one render each),
        // so that the machine's drift over minutes — up to 15% here — lands on all of them
        // alike instead of on whichever ran during a slow spell.
        const VARIANTS: [&str; 2] = ["scalar_rgb", "llvm_ad_rgb"];
        let mut times = vec![Vec::new(); samplers.len()];
        let mut imgs = vec![None; samplers.len()];
        let mut mts_times: [Vec<f64>; VARIANTS.len()] = Default::default();
        let mut mts_skip: [Option<String>; VARIANTS.len()] = Default::default();
        let mts_img = |variant: &str| {
            args.out.join(format!(
                "mitsuba-{variant}-{}.exr",
                path.file_stem().unwrap().to_string_lossy()
            ))
        };
        for k in 0..args.repeats {
            for (j, &sampler) in samplers.iter().enumerate() {
                let st = Settings {
                    sampler: Some(sampler),
                    ..Settings::new(Method::Path)
                };
                let (r, _) = render_with(&s, st, spp, k as u64)?;
                times[j].push(r.seconds);
                imgs[j] = Some(r.rgb);
            }
            let Some(py) = &mts else { continue };
            for (v, variant) in VARIANTS.iter().enumerate() {
                if mts_skip[v].is_some() {
                    continue;
                }
                match mitsuba_render(py, root, path, variant, spp, 1, &mts_img(variant)) {
                    Ok(t) => mts_times[v].push(t),
                    Err(why) => mts_skip[v] = Some(why),
                }
            }
        }
        let refimg = reference
            .as_ref()
            .map(|r| Image::read(r, false))
            .transpose()?;
        let err = |i: &Image| {
            refimg
                .as_ref()
                .and_then(|r| compare(i, r).ok())
                .map(|e| e.rel_mse)
        };
        for (j, sampler) in samplers.iter().enumerate() {
            let t = median(std::mem::take(&mut times[j]));
            rows.push(PtRow {
                scene: name.clone(),
                renderer: format!(
                    "manylights ({})",
                    sampler_label(*sampler, j == 0 && s.integrator.sampler.is_some())
                ),
                seconds: t,
                samples_per_s: pixels * spp as f64 / t,
                rel_mse: imgs[j].as_ref().and_then(err),
            });
        }
        if mts.is_none() {
            continue;
        }
        for (v, variant) in VARIANTS.iter().enumerate() {
            if let Some(why) = &mts_skip[v] {
                eprintln!("skipping Mitsuba {variant}: {why}");
                continue;
            }
            let t = median(std::mem::take(&mut mts_times[v]));
            let e = Image::read(&mts_img(variant), false)
                .ok()
                .as_ref()
                .and_then(err);
            rows.push(PtRow {
                scene: name.clone(),
                renderer: format!("mitsuba {variant}"),
                seconds: t,
                samples_per_s: pixels * spp as f64 / t,
                rel_mse: e,
            });
        }
    }
    let mut s = format!(
        "## Path-tracing throughput\n\n256x256, {spp} spp, max_depth {max_depth}, rr_depth 5, both cores; median of {} runs. \
         Ours renders with the sampler the scene names, as Mitsuba does (the first of our rows), \
         and with our Owen-scrambled Sobol where that is another; the ratio column gives ours ÷ \
         theirs for each of our rows, in that order.\n\n\
         | scene | renderer | seconds | M samples/s | ours ÷ theirs (throughput) | relMSE vs reference |\n|---|---|---|---|---|---|\n",
        args.repeats
    );
    for r in &rows {
        let ours: Vec<f64> = rows
            .iter()
            .filter(|o| o.scene == r.scene && o.renderer.starts_with("manylights"))
            .map(|o| o.samples_per_s)
            .collect();
        s += &format!(
            "| {} | {} | {:.2} | {:.2} | {} | {} |\n",
            r.scene,
            r.renderer,
            r.seconds,
            r.samples_per_s / 1e6,
            if r.renderer.starts_with("manylights") {
                "1".to_string()
            } else {
                ours.iter()
                    .map(|o| format!("{:.2}", o / r.samples_per_s))
                    .collect::<Vec<_>>()
                    .join(", ")
            },
            r.rel_mse.map_or("–".into(), |e| format!("{e:.2e}"))
        );
    }
    crate::common::emit(&s);
    report.push_str(&s);
    Ok(())
}
