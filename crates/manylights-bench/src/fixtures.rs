//! `fixtures`: design-size scenes (issue 34). The light tree's build over n emitting
//! triangles — time and bytes per light, against the earlier build (exact cone unions in
//! every split's cost) in the same run — and a hall lit by 100 to 3,180 spherical lamps:
//! load, path-traced and automatic renders, their cost against the number of fixtures.

use crate::common::{auto_and_path, emit, median, render_with, AutoAndPath, BenchArgs};
use crate::scenes::{bumpy_sphere, downlight_ies, lamp_hall_xml, Fixture};
use anyhow::Result;
use glam::Vec3;
use manylights::auto::Quality;
use manylights::image::compare;
use manylights::light::sampler::{Build, LightSamplerKind, EXACT_MAX};
use manylights::light::{LightBounds, LightSampler};
use manylights::math::Bounds3;
use manylights::session::{Method, Settings};
use manylights::vpl::generate::DirectMode;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// The bounds of every triangle of a displaced sphere of about `n` triangles, each a
/// one-sided emitter of unit radiance (normals in every direction: the hard case).
fn triangle_lights(n: usize) -> (Vec<Option<LightBounds>>, Vec<f32>) {
    let rings = ((n as f64 / 4.0).sqrt().ceil() as u32).max(4);
    let m = bumpy_sphere(Vec3::ZERO, 1.0, rings);
    let mut bounds = Vec::with_capacity(m.indices.len());
    let mut powers = Vec::with_capacity(m.indices.len());
    for t in 0..m.indices.len() {
        let v = m.vertices(t);
        let c = (v[1] - v[0]).cross(v[2] - v[0]);
        let phi = 0.5 * c.length() * std::f32::consts::PI;
        let mut b = Bounds3::from_point(v[0]);
        b.extend(v[1]);
        b.extend(v[2]);
        bounds.push(Some(LightBounds {
            bounds: b,
            w: c.normalize_or_zero(),
            phi,
            cos_theta_o: 1.0,
            cos_theta_e: 0.0,
            two_sided: false,
        }));
        powers.push(phi);
    }
    (bounds, powers)
}

pub fn bench_fixtures(args: &BenchArgs, out: &Path, report: &mut String) -> Result<()> {
    report.push_str("## fixtures: light-tree build and many-lamp scenes (issue 34)\n\n");
    report.push_str(
        "Light-tree build over n emitting triangles of a displaced sphere (every normal \
         direction), median of the repeats; `earlier` is the build before issue 34 (exact \
         cone unions in every split's cost, every light costed, one thread), run alternately \
         in the same process; bytes per light count \
         the nodes, group entries, trails and the alias table.\n\n\
         | triangles | build (s) | earlier build (s) | speed-up | nodes | bytes per light |\n|---|---|---|---|---|---|\n",
    );
    let sizes: &[usize] = if args.quick {
        &[100_000, 1_000_000]
    } else {
        &[100_000, 1_000_000, 10_000_000]
    };
    for &n in sizes {
        let (bounds, powers) = triangle_lights(n);
        let (mut ours, mut exact) = (Vec::new(), Vec::new());
        let mut s = LightSampler::default();
        // the exact build on 10M triangles takes minutes: once
        let exact_runs = if n > 2_000_000 { 1 } else { args.repeats };
        for r in 0..args.repeats.max(exact_runs) {
            if r < args.repeats {
                let t = Instant::now();
                s = LightSampler::new(LightSamplerKind::Bvh, &bounds, &powers);
                ours.push(t.elapsed().as_secs_f64());
            }
            if r < exact_runs {
                let t = Instant::now();
                let e = LightSampler::with_build(
                    LightSamplerKind::Bvh,
                    &bounds,
                    &powers,
                    Build::EARLIER,
                );
                exact.push(t.elapsed().as_secs_f64());
                drop(e);
            }
        }
        let (a, b) = (median(ours), median(exact));
        let line = format!(
            "| {} | {a:.2} | {b:.2} | {:.1}× | {} | {:.0} |\n",
            bounds.len(),
            b / a,
            s.node_count(),
            s.memory_bytes() as f64 / bounds.len() as f64
        );
        emit(&line);
        report.push_str(&line);
    }
    let _ = writeln!(
        report,
        "\n(splits of more than {EXACT_MAX} lights gather their buckets' cones from a box of \
         the normals, those of more than {} lights are costed on a sample of {}; every node's \
         own bounds are exact; subtrees of 65 536 lights or more build in parallel.)\n",
        4 * Build::DEFAULT.sample,
        Build::DEFAULT.sample
    );

    // the hall at a growing number of lamps
    let (w, h) = if args.quick { (160, 120) } else { (320, 240) };
    let counts: &[usize] = if args.quick {
        &[100, 1000]
    } else {
        &[100, 300, 1000, 3180]
    };
    let _ = writeln!(
        report,
        "A 40 m hall lit by n spherical lamps or n IES downlights (`scenes::lamp_hall_xml`, \
         the same total power), {w}×{h}, each fixture one light. Load is parsing and building (BVH, light tree); `auto` is the automatic \
         pipeline at `preview` as a user gets it (its pilot, included in its time, chooses \
         where direct light comes from, or the path tracer); `VPL direct` is its pass with \
         direct light from virtual lights (MDLC over all of them, the choice before the \
         pilot weighed the emitters); `+NEE` the pass with direct light from the emitters \
         ({} light-tree samples per gather point) and virtual lights for the indirect only; \
         `path` the path tracer given auto's time. relMSE against a 256 spp path-traced \
         reference.\n\n\
         | fixtures | lights | load (s) | auto (s) | auto relMSE | auto's direct light | VPL direct (s) | relMSE | mean cut | +NEE (s) | +NEE relMSE | path relMSE at auto's time |\n|---|---|---|---|---|---|---|---|---|---|---|---|",
        manylights::auto::DIRECT_SAMPLES
    );
    let dir = out.join("fixtures");
    std::fs::create_dir_all(&dir)?;
    std::fs::write(dir.join("downlight.ies"), downlight_ies())?;
    let runs = [Fixture::Sphere, Fixture::Ies]
        .into_iter()
        .flat_map(|k| counts.iter().map(move |&n| (k, n)));
    for (kind, n) in runs {
        let name = match kind {
            Fixture::Sphere => "spheres",
            Fixture::Ies => "IES spots",
        };
        let path = dir.join(format!("hall-{name}-{n}.xml").replace(' ', "-"));
        std::fs::write(&path, lamp_hall_xml(n, w, h, kind))?;
        let t = Instant::now();
        let scene = manylights::scene::load(&path, &Default::default())?;
        let load = t.elapsed().as_secs_f64();
        let reference = render_with(&scene, Settings::new(Method::Path), 256, 7)?.0;
        let err = |f: &manylights::film::Film| -> Result<f64> {
            Ok(compare(&f.rgb, &reference.rgb)?.rel_mse)
        };
        let preset = Quality::Preview.preset();
        // auto as a user gets it: no samples given, so its pilot runs
        let AutoAndPath {
            auto,
            auto_seconds: auto_s,
            choice,
            path: pt,
        } = auto_and_path(&scene, Quality::Preview)?;
        let t = Instant::now();
        let (vpl, rep) = render_with(
            &scene,
            Settings::new(Method::ManyLight(preset.options())),
            preset.gather,
            1,
        )?;
        let vpl_s = t.elapsed().as_secs_f64();
        let mut nee = preset.options();
        manylights::auto::set_direct(&mut nee, DirectMode::Emitters);
        let t = Instant::now();
        let (nee_film, _) = render_with(
            &scene,
            Settings::new(Method::ManyLight(nee)),
            preset.gather,
            1,
        )?;
        let nee_s = t.elapsed().as_secs_f64();
        let line = format!(
            "| {n} {name} | {} | {load:.2} | {auto_s:.2} | {:.2e} | {choice} | {vpl_s:.2} | {:.2e} | {:.0} | {nee_s:.2} | {:.2e} | {:.2e} |",
            scene.lights.len(),
            err(&auto)?,
            err(&vpl)?,
            rep.map_or(0.0, |r| r.mean_cut),
            err(&nee_film)?,
            err(&pt)?,
        );
        emit(&format!("{line}\n"));
        let _ = writeln!(report, "{line}");
    }
    report.push('\n');
    Ok(())
}
