//! Lightcuts and stochastic lightcuts against the brute-force oracle on the same virtual
//! lights and gather points; light-tree invariants; conservativeness of the bounds.

mod common;
use common::*;
use glam::Vec3;
use manylights::gather::GatherPoint;
use manylights::manylight::{pass_lights, LightOptions};
use manylights::math::luminance;
use manylights::sampling::{Pcg32, Sampler, SamplerKind};
use manylights::scene::desc::SceneDesc;
use manylights::scene::Scene;
use manylights::solve::lightcuts::Lightcuts;
use manylights::solve::lighttree::{build_trees, TreeKind};
use manylights::solve::slc::StochasticLightcuts;
use manylights::solve::{brute::Brute, PointSolver, Subset};
use manylights::stats::RayStats;
use manylights::vpl::{make_clamp, ClampSetting, Columns, LightCache, VirtualLights};

fn scene(path: &str, w: usize, h: usize) -> Scene {
    let mut d: SceneDesc =
        manylights::scene::load_desc(&repo().join(path), &Default::default()).unwrap();
    d.film.width = w;
    d.film.height = h;
    let s = manylights::scene::build::build(d).unwrap();
    // as a session does: where the sky comes in through openings, its lights and
    // lightcuts' directional clusters know them
    manylights::scene::openings::sky_guides(&s);
    s
}

/// Gather points of one camera sample per pixel.
fn gather_points(s: &Scene) -> Vec<(usize, GatherPoint<'_>)> {
    common::gather_points(s)
}

fn lights(s: &Scene, n: usize, vsl: bool) -> VirtualLights {
    let opts = LightOptions {
        vpls: n,
        vsl,
        ..Default::default()
    };
    pass_lights(s, &s.camera, &opts, s.integrator.max_depth, 7, 0)
}

/// The solvers' context with the geometry clamp `auto` and nothing else set.
fn auto_clamp_ctx<'a>(s: &'a Scene, vls: &'a VirtualLights, _cache: &LightCache) -> Columns<'a> {
    Columns::new(s, vls).with_clamp(make_clamp(ClampSetting::Auto, s, vls, false))
}

/// Per-pixel relative error of lightcuts vs brute force is within the 2% threshold in at
/// least 99% of the pixels that have non-negligible radiance — with blocked clusters culled
/// and without. Returns the mean cut of each (culled first).
fn check_against_brute(path: &str, n: usize, vsl: bool) -> (f64, f64) {
    let s = scene(path, 48, 36);
    let vls = lights(&s, n, vsl);
    let cache = LightCache::new(&s, &vls);
    let trees = build_trees(&vls, &cache, s.geometry.bounds.diagonal().length(), 1);
    trees.validate(&vls).unwrap();
    let ctx = auto_clamp_ctx(&s, &vls, &cache);
    let mut lc = Lightcuts::new(trees, 0.02, 100_000);
    let npx = s.camera.width * s.camera.height;
    let mut b = vec![Vec3::ZERO; npx];
    let mut st = RayStats::default();
    let gps = gather_points(&s);
    for (px, gp) in &gps {
        // VSL integrals are Monte Carlo: the same random numbers for both solvers
        b[*px] += gp.weight
            * Brute
                .shade(
                    &ctx,
                    gp,
                    Subset::ALL,
                    &mut Pcg32::new(*px as u64, 1),
                    &mut st,
                )
                .value;
    }
    let mut cuts = [0.0; 2];
    for cull in [true, false] {
        lc.cull_blocked = cull;
        let mut a = vec![Vec3::ZERO; npx];
        let mut cut = 0u64;
        for (px, gp) in &gps {
            let sh = lc.shade(
                &ctx,
                gp,
                Subset::ALL,
                &mut Pcg32::new(*px as u64, 1),
                &mut st,
            );
            cut += sh.evaluated as u64;
            a[*px] += gp.weight * sh.value;
        }
        let cut = cut as f64 / gps.len() as f64;
        within_threshold(path, n, vsl, cull, &a, &b, cut);
        cuts[!cull as usize] = cut;
    }
    (cuts[0], cuts[1])
}

fn within_threshold(path: &str, n: usize, vsl: bool, cull: bool, a: &[Vec3], b: &[Vec3], cut: f64) {
    let mean_b = b.iter().map(|c| luminance(*c)).sum::<f32>() / b.len() as f32;
    let (mut ok, mut total, mut worst) = (0, 0, 0.0f32);
    for (x, y) in a.iter().zip(b) {
        let ly = luminance(*y);
        if ly < 0.01 * mean_b {
            continue;
        }
        total += 1;
        let e = (luminance(*x) - ly).abs() / ly;
        worst = worst.max(e);
        if e <= 0.02 {
            ok += 1;
        }
    }
    let frac = ok as f64 / total.max(1) as f64;
    eprintln!(
        "{path} ({n} lights{}{}): {:.2}% of {total} pixels within 2%, worst {:.2}%, mean cut {cut:.1}",
        if vsl { ", VSL" } else { "" },
        if cull { "" } else { ", no culling" },
        frac * 100.0,
        worst * 100.0,
    );
    assert!(
        frac >= 0.99,
        "only {:.2}% of pixels within the threshold",
        frac * 100.0
    );
}

#[test]
fn lightcuts_matches_brute_force_on_the_cornell_box() {
    check_against_brute("scenes/cbox/cbox.xml", 8000, false);
}

#[test]
fn lightcuts_matches_brute_force_on_the_glossy_box() {
    check_against_brute("scenes/cbox/cbox-glossy.xml", 8000, false);
}

#[test]
fn lightcuts_matches_brute_force_on_the_interior_with_sun_and_sky() {
    let (culled, plain) = check_against_brute("scenes/interior/interior.xml", 8000, false);
    // the sun and sky behind the walls or outside the openings, and the lights they leave
    // outside, are culled
    assert!(
        culled < 0.8 * plain,
        "culling blocked clusters cut the mean cut from {plain:.1} to only {culled:.1}"
    );
}

#[test]
fn lightcuts_matches_brute_force_with_goniometric_and_projection_lights() {
    let p = common::profiled::room("lc", 8, common::profiled::DEFAULT_LIGHTS);
    check_against_brute(p.to_str().unwrap(), 4000, false);
}

#[test]
fn lightcuts_matches_brute_force_with_ies_fixtures() {
    let p = common::ies::room("lc", 8, 8, common::ies::DEFAULT_LIGHTS);
    check_against_brute(p.to_str().unwrap(), 4000, false);
}

#[test]
fn lightcuts_matches_brute_force_with_vsls() {
    check_against_brute("scenes/cbox/cbox-glossy.xml", 4000, true);
}

/// The Cornell box lit by a point light and a spot light instead of its area light.
fn point_spot_box() -> Scene {
    let xml = std::fs::read_to_string(repo().join("scenes/cbox/cbox.xml")).unwrap();
    let start = xml.find("<shape type=\"rectangle\" id=\"light\">").unwrap();
    let end = start + xml[start..].find("</shape>").unwrap() + "</shape>".len();
    let lights = r#"<emitter type="point"><point name="position" x="0.3" y="0.8" z="0.2"/><rgb name="intensity" value="2, 1.8, 1.5"/></emitter>
<emitter type="spot"><transform name="to_world"><lookat origin="-0.5, 0.9, 0.5" target="0, -1, -0.3" up="0, 0, 1"/></transform><rgb name="intensity" value="8"/><float name="cutoff_angle" value="30"/></emitter>"#;
    let text = format!("{}{}{}", &xml[..start], lights, &xml[end..])
        .replace("value=\"256\"", "value=\"24\"");
    let dir = std::env::temp_dir().join(format!("ml-ps-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("ps.xml");
    std::fs::write(&p, text).unwrap();
    manylights::scene::load(&p, &Default::default()).unwrap()
}

/// A node's bound is never below the true (unshadowed, unclamped) contribution of any light
/// below it, over random gather points and nodes, for every light and material type.
#[test]
fn bounds_are_conservative() {
    for (path, vsl) in [
        ("scenes/cbox/cbox-glossy.xml", false),
        ("scenes/cbox/cbox-glossy.xml", true),
        ("scenes/interior/interior.xml", false),
        ("scenes/cbox/cbox-manylights.xml", false),
        ("point-spot", false),
        ("profiled", false),
    ] {
        let s = if path == "point-spot" {
            point_spot_box()
        } else if path == "profiled" {
            let p = common::profiled::room("bounds", 24, common::profiled::DEFAULT_LIGHTS);
            scene(p.to_str().unwrap(), 24, 24)
        } else {
            scene(path, 24, 18)
        };
        let vls = lights(&s, 3000, vsl);
        let cache = LightCache::new(&s, &vls);
        let trees = build_trees(&vls, &cache, s.geometry.bounds.diagonal().length(), 3);
        trees.validate(&vls).unwrap();
        let ctx = Columns {
            vsl: manylights::vpl::VslSamples { cone: 16, bsdf: 4 },
            ..Columns::new(&s, &vls)
        };
        let lc = Lightcuts::new(trees, 0.02, 1000);
        let mut rng = Pcg32::new(5, 5);
        let gps = gather_points(&s);
        let mut kinds = std::collections::HashSet::new();
        for (_, gp) in gps.iter().step_by(7) {
            for t in &lc.trees.trees {
                // random nodes, and with VSLs every leaf too: single lights near the gather
                // point are where a spherical light's bound is tightest
                let leaves: Vec<usize> = if vsl {
                    (0..t.nodes.len())
                        .filter(|&i| t.nodes[i].is_leaf())
                        .collect()
                } else {
                    Vec::new()
                };
                let picks = (0..20)
                    .map(|_| (rng.next_u32() as usize) % t.nodes.len())
                    .collect::<Vec<_>>();
                for ni in picks.into_iter().chain(leaves) {
                    let n = &t.nodes[ni];
                    let bound =
                        manylights::solve::lighttree::cluster_bound(gp, t.kind, n, f32::INFINITY);
                    // every light below the node
                    let mut stack = vec![ni];
                    while let Some(i) = stack.pop() {
                        let m = &t.nodes[i];
                        if m.is_leaf() {
                            let j = m.rep as usize;
                            if let Some(e) = manylights::vpl::element(&ctx, gp, j) {
                                let v = luminance(e.value);
                                // VSL integrals are estimates: allow their noise
                                let tol = if vls.lights[j].vsl_radius() > 0.0 {
                                    1.5
                                } else {
                                    1.0 + 1e-3
                                };
                                assert!(
                                    v <= bound * tol + 1e-6,
                                    "{path}: {:?} light {j} ({:?}) gives {v} above its node's bound {bound}",
                                    t.kind,
                                    vls.lights[j].kind
                                );
                                kinds.insert(format!("{:?}", vls.lights[j].kind));
                            }
                        } else {
                            stack.push(i + 1);
                            stack.push(m.right as usize);
                        }
                    }
                }
            }
        }
        eprintln!("{path}: bounds held for light kinds {kinds:?}");
    }
}

/// Stochastic lightcuts is unbiased: its mean over many seeds equals brute force.
#[test]
fn stochastic_lightcuts_is_unbiased() {
    let s = scene("scenes/cbox/cbox.xml", 16, 12);
    let vls = lights(&s, 4000, false);
    let cache = LightCache::new(&s, &vls);
    let ctx = auto_clamp_ctx(&s, &vls, &cache);
    let slc = StochasticLightcuts {
        trees: build_trees(&vls, &cache, s.geometry.bounds.diagonal().length(), 1),
        error: 0.02,
        max_cut: 32,
    };
    let mut st = RayStats::default();
    let gps = gather_points(&s);
    let (mut sum_b, mut sum_s) = (0f64, 0f64);
    let mut var = 0f64;
    let seeds = 64;
    for (px, gp) in &gps {
        let b = luminance(
            gp.weight
                * Brute
                    .shade(&ctx, gp, Subset::ALL, &mut Pcg32::new(0, 0), &mut st)
                    .value,
        ) as f64;
        sum_b += b;
        let (mut m, mut m2) = (0f64, 0f64);
        for k in 0..seeds {
            let v = luminance(
                gp.weight
                    * slc
                        .shade(
                            &ctx,
                            gp,
                            Subset::ALL,
                            &mut Pcg32::new(*px as u64, k),
                            &mut st,
                        )
                        .value,
            ) as f64;
            m += v;
            m2 += v * v;
        }
        m /= seeds as f64;
        var += (m2 / seeds as f64 - m * m) / seeds as f64;
        sum_s += m;
    }
    let se = var.sqrt();
    eprintln!("brute {sum_b:.4}, stochastic mean {sum_s:.4} ± {se:.4}");
    assert!(
        (sum_s - sum_b).abs() < 4.0 * se + 1e-3 * sum_b,
        "{sum_s} vs {sum_b} (se {se})"
    );
}

#[test]
fn light_tree_builds_a_million_lights_and_validates() {
    let s = scene("scenes/cbox/cbox.xml", 8, 8);
    let vls = lights(&s, 200_000, false);
    let cache = LightCache::new(&s, &vls);
    let t = build_trees(&vls, &cache, 3.5, 1);
    t.validate(&vls).unwrap();
    assert_eq!(
        t.trees
            .iter()
            .filter(|t| t.kind == TreeKind::Oriented)
            .count(),
        1
    );
    let leaves: usize = t
        .trees
        .iter()
        .map(|t| t.nodes.iter().filter(|n| n.is_leaf()).count())
        .sum();
    assert_eq!(leaves, vls.len());
    eprintln!(
        "200k lights: {} nodes, built in {:.3} s",
        t.node_count(),
        t.build_seconds
    );
}

/// Pixel (x, y)'s gather points from 8 camera samples (weights shared among them), and
/// brute force's sum over all their pairs with the lights.
fn pixel_and_brute<'a>(
    s: &'a Scene,
    ctx: &Columns,
    x: usize,
    y: usize,
    sampler: &mut Sampler,
    st: &mut RayStats,
) -> (Vec<GatherPoint<'a>>, Vec3) {
    let mut pts = Vec::new();
    for k in 0..8 {
        let ray = s.camera.sample_ray(x, y, k, 0, sampler);
        for mut gp in manylights::gather::trace(s, &ray, sampler, st, false).points {
            gp.weight /= 8.0;
            pts.push(gp);
        }
    }
    let b = pts
        .iter()
        .map(|gp| {
            gp.weight
                * Brute
                    .shade(ctx, gp, Subset::ALL, &mut Pcg32::new(0, 0), st)
                    .value
        })
        .sum();
    (pts, b)
}

/// Multidimensional lightcuts against brute force over all gather × light pairs of each
/// pixel (8 gather points per pixel): within the 2% target in ≥ 99% of the pixels.
#[test]
fn mdlc_matches_brute_force_over_all_pairs() {
    for path in ["scenes/cbox/cbox.xml", "scenes/interior/interior.xml"] {
        let s = scene(path, 32, 24);
        let vls = lights(&s, 6000, false);
        let cache = LightCache::new(&s, &vls);
        let ctx = auto_clamp_ctx(&s, &vls, &cache);
        let lc = Lightcuts {
            trees: build_trees(&vls, &cache, s.geometry.bounds.diagonal().length(), 1),
            error: 0.02,
            max_cut: 100_000,
            cull_blocked: true,
        };
        let md = manylights::solve::mdlc::Mdlc::new(lc);
        let mut sampler = Sampler::new(SamplerKind::Sobol);
        let mut st = RayStats::default();
        let (mut vals, mut pairs) = (Vec::new(), 0u64);
        for y in 0..s.camera.height {
            for x in 0..s.camera.width {
                let (pts, b) = pixel_and_brute(&s, &ctx, x, y, &mut sampler, &mut st);
                let (v, p) =
                    md.shade_pixel(&ctx, &pts, &mut Pcg32::new(x as u64, y as u64), &mut st);
                pairs += p as u64;
                vals.push((luminance(v), luminance(b)));
            }
        }
        let mean_b = vals.iter().map(|v| v.1).sum::<f32>() / vals.len() as f32;
        let sig: Vec<&(f32, f32)> = vals.iter().filter(|v| v.1 >= 0.01 * mean_b).collect();
        let ok = sig
            .iter()
            .filter(|(a, b)| (a - b).abs() <= 0.02 * b)
            .count();
        let worst = sig
            .iter()
            .map(|(a, b)| (a - b).abs() / b)
            .fold(0.0f32, f32::max);
        let frac = ok as f64 / sig.len().max(1) as f64;
        eprintln!(
            "{path}: MDLC {:.2}% of {} pixels within 2% (worst {:.2}%), {:.0} pairs per pixel for 8 gather points",
            frac * 100.0,
            sig.len(),
            worst * 100.0,
            pairs as f64 / vals.len() as f64
        );
        assert!(frac >= 0.99, "{path}: {:.2}%", frac * 100.0);
    }
}

/// At a loose threshold (the equal-time renders' 0.5), MDLC's further samples per final
/// pair (other light representatives, other gather points) keep it unbiased against brute
/// force over all pairs, and cut its per-pixel error well below that of one sample.
#[test]
fn mdlc_samples_per_pair_lower_the_error_of_loose_cuts() {
    let s = scene("scenes/cbox/cbox.xml", 24, 18);
    let vls = lights(&s, 20_000, false);
    let cache = LightCache::new(&s, &vls);
    let ctx = auto_clamp_ctx(&s, &vls, &cache);
    let lc = Lightcuts {
        trees: build_trees(&vls, &cache, s.geometry.bounds.diagonal().length(), 1),
        error: 0.5,
        max_cut: 100_000,
        cull_blocked: true,
    };
    let md = manylights::solve::mdlc::Mdlc::new(lc);
    assert_eq!(md.samples, 4.0);
    let one = manylights::solve::mdlc::Mdlc {
        samples: 1.0,
        lc: md.lc.clone(),
    };
    let mut sampler = Sampler::new(SamplerKind::Sobol);
    let mut st = RayStats::default();
    // per pixel: brute force, then MDLC with 4 samples and with 1, each over 4 seeds
    let mut rows: Vec<(f32, [f32; 4], [f32; 4])> = Vec::new();
    for y in 0..s.camera.height {
        for x in 0..s.camera.width {
            let (pts, b) = pixel_and_brute(&s, &ctx, x, y, &mut sampler, &mut st);
            let (mut four, mut single) = ([0f32; 4], [0f32; 4]);
            for seed in 0..4u64 {
                let key = (y as u64 * 1000 + x as u64) * 4 + seed;
                four[seed as usize] = luminance(
                    md.shade_pixel(&ctx, &pts, &mut Pcg32::new(key, 7), &mut st)
                        .0,
                );
                single[seed as usize] = luminance(
                    one.shade_pixel(&ctx, &pts, &mut Pcg32::new(key, 7), &mut st)
                        .0,
                );
            }
            rows.push((luminance(b), four, single));
        }
    }
    let mean_b = rows.iter().map(|r| r.0 as f64).sum::<f64>() / rows.len() as f64;
    let sig: Vec<_> = rows
        .iter()
        .filter(|r| r.0 as f64 >= 0.01 * mean_b)
        .collect();
    let rel_mse = |four: bool| {
        sig.iter()
            .map(|r| {
                let v = if four { &r.1 } else { &r.2 };
                v.iter()
                    .map(|&v| ((v - r.0) / r.0).powi(2) as f64)
                    .sum::<f64>()
                    / 4.0
            })
            .sum::<f64>()
            / sig.len() as f64
    };
    let (e4, e1) = (rel_mse(true), rel_mse(false));
    let mean4: f64 = rows
        .iter()
        .map(|r| r.1.iter().sum::<f32>() as f64 / 4.0)
        .sum();
    let brute: f64 = rows.iter().map(|r| r.0 as f64).sum();
    let bias4 = mean4 / brute - 1.0;
    eprintln!("error 0.5: relMSE against brute force {e4:.3e} with 4 samples per pair, {e1:.3e} with 1; image mean off by {:.3}%", bias4 * 100.0);
    assert!(e4 < 0.6 * e1, "4 samples {e4:.3e}, 1 sample {e1:.3e}");
    assert!(bias4.abs() < 0.01, "mean off by {:.3}%", bias4 * 100.0);
}

/// Stochastic lightcuts on a glossy receiver: clusters whose box holds the point have an
/// infinite bound there (no geometry-clamp cap for glossy BSDFs); they must be split, not
/// sampled once in proportion to intensity — that made fireflies of 1000× the pixel.
#[test]
fn stochastic_lightcuts_has_no_fireflies_on_glossy_receivers() {
    let s = scene("scenes/cbox/cbox-glossy.xml", 48, 36);
    let vls = lights(&s, 1000, false);
    let cache = LightCache::new(&s, &vls);
    let ctx = auto_clamp_ctx(&s, &vls, &cache)
        .with_relative_clamp(Some(manylights::vpl::RelativeClamp { scale: 4.0 }));
    let slc = StochasticLightcuts {
        trees: build_trees(&vls, &cache, s.geometry.bounds.diagonal().length(), 1),
        error: 0.02,
        max_cut: 1000,
    };
    let mut st = RayStats::default();
    let (mut worst, mut e, mut n) = (0f64, 0f64, 0usize);
    for (px, gp) in &gather_points(&s) {
        let b = luminance(
            gp.weight
                * Brute
                    .shade(&ctx, gp, Subset::ALL, &mut Pcg32::new(0, 0), &mut st)
                    .value,
        ) as f64;
        let v = luminance(
            gp.weight
                * slc
                    .shade(
                        &ctx,
                        gp,
                        Subset::ALL,
                        &mut Pcg32::new(*px as u64, 1),
                        &mut st,
                    )
                    .value,
        ) as f64;
        worst = worst.max(v / (b + 0.05));
        e += (v - b).powi(2) / (b * b + 0.01);
        n += 1;
    }
    let rel_mse = e / n as f64;
    assert!(worst < 20.0, "brightest pixel {worst}× brute force's");
    assert!(rel_mse < 0.05, "relMSE {rel_mse} against brute force");
}

/// The light cut's fast path for diffuse point VPLs gives what the general element gives
/// divided by the light's intensity — on the glossy box too (glossy receivers, diffuse and
/// glossy lights), with the clamp on.
#[test]
fn diffuse_point_response_is_the_element_per_unit_intensity() {
    for path in ["scenes/cbox/cbox.xml", "scenes/cbox/cbox-glossy.xml"] {
        let s = scene(path, 24, 24);
        let vls = lights(&s, 3000, false);
        let cache = LightCache::new(&s, &vls);
        let trees = build_trees(&vls, &cache, s.geometry.bounds.diagonal().length(), 1);
        let gps = gather_points(&s);
        let (mut compared, mut clamped) = (0, 0);
        // the auto clamp, and one that cuts most elements
        let clamps = [
            make_clamp(ClampSetting::Auto, &s, &vls, false),
            manylights::vpl::Clamp::Geometry(0.5),
        ];
        let cols: Vec<Columns> = clamps
            .iter()
            .map(|&c| Columns::new(&s, &vls).with_clamp(c))
            .collect();
        for (ci, j) in (0..clamps.len()).flat_map(|c| (0..vls.len()).map(move |j| (c, j))) {
            let clamp = clamps[ci];
            if !trees.is_diffuse_point(j) {
                continue;
            }
            let n = manylights::math::decode_octahedral(trees.point[j].normal);
            for (_, gp) in gps.iter().step_by(7) {
                let fast =
                    manylights::vpl::diffuse_point_response(gp, vls.lights[j].position(), n, clamp);
                let full = manylights::vpl::element_response(&cols[ci], gp, j);
                match (fast, full) {
                    (None, None) => {}
                    (Some(a), Some(b)) => {
                        let r = trees.response_scale[j];
                        for (x, y) in [(a.value, b.value * r), (a.clamped_away, b.clamped_away * r)]
                        {
                            let tol = 1e-4 * y.abs().max_element() + 1e-12;
                            assert!(
                                (x - y).abs().max_element() <= tol,
                                "{path} light {j}: {x} vs {y}"
                            );
                        }
                        assert!((a.shadow.d - b.shadow.d).length() < 1e-5);
                        compared += 1;
                        clamped += (b.clamped_away != Vec3::ZERO) as usize;
                    }
                    (a, b) => panic!(
                        "{path} light {j}: fast path {:?}, element {:?}",
                        a.map(|e| e.value),
                        b.map(|e| e.value)
                    ),
                }
            }
        }
        assert!(compared > 1000, "{path}: only {compared} elements compared");
        assert!(
            clamped > 100,
            "{path}: only {clamped} clamped elements compared"
        );
        eprintln!("{path}: {compared} elements agree ({clamped} clamped)");
    }
}

/// The occluder tests behind lightcut culling never call a cluster blocked that is not: in
/// the interior (walls with a window, a doorway, furniture) and in a room built of
/// instanced, rotated and non-uniformly scaled cubes with gaps between them, over random
/// points, cones of directions and boxes of positions that the test calls blocked, every
/// sampled ray or segment is indeed occluded — and the test does call many blocked,
/// floor-and-wall corners included. A box behind one patch from four origins is behind it
/// from every point between them (what reconstruction cuts rely on).
#[test]
fn occluder_culling_is_conservative() {
    check_occluders(&scene("scenes/interior/interior.xml", 8, 6));
    let dir = std::env::temp_dir().join(format!("ml-occ-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("cubes.xml");
    let inst = |s: &str, r: &str, t: &str| {
        format!(
            r#"<shape type="instance"><ref id="c"/><transform name="to_world"><scale value="{s}"/>{r}<translate value="{t}"/></transform></shape>"#
        )
    };
    let walls = [
        inst("4 0.05 3", "", "0 -0.05 0"),
        inst("4 0.05 3", "", "0 3.05 0"),
        inst("0.05 1.5 3", "", "-4.05 1.5 0"),
        inst("0.05 1.5 3", "", "4.05 1.5 0"),
        inst("4 1.5 0.05", "", "0 1.5 -3.05"),
        // the front wall in two pieces, a metre apart
        inst("1.5 1.5 0.05", "", "-2.5 1.5 3.05"),
        inst("2 1.5 0.05", "", "2 1.5 3.05"),
        // a tilted pillar
        inst("0.3 1.5 0.2", r#"<rotate y="1" angle="30"/>"#, "1 1.5 -1"),
    ]
    .concat();
    std::fs::write(
        &p,
        format!(
            r#"<scene version="3.0.0"><shape type="shapegroup" id="c"><shape type="cube"/></shape>{walls}
<emitter type="constant"/></scene>"#
        ),
    )
    .unwrap();
    let s = manylights::scene::load(&p, &Default::default()).unwrap();
    assert!(s.geometry.instances.len() >= 8, "the walls are instances");
    check_occluders(&s);
}

fn check_occluders(s: &Scene) {
    use manylights::geometry::patches::PyramidCache;
    use manylights::geometry::Ray;
    let g = &s.geometry;
    let far = 100.0;
    let mut rng = Pcg32::new(3, 9);
    let mut u = || rng.next_f32();
    let (mut cones, mut boxes, mut two) = (0, 0, 0);
    let (mut between_cones, mut between_boxes) = (0, 0);
    // a point between `corners` with weights `w`
    let between = |corners: &[Vec3], w: [f32; 4]| {
        let sum: f32 = w.iter().sum();
        corners
            .iter()
            .zip(w)
            .fold(Vec3::ZERO, |acc, (c, wk)| acc + *c * (wk / sum))
    };
    let mut cache = PyramidCache::default();
    for i in 0..3000 {
        cache.clear();
        let o = Vec3::new(-3.9 + 7.8 * u(), 0.05 + 2.9 * u(), -2.9 + 5.8 * u());
        let z = 1.0 - 2.0 * u();
        let phi = std::f32::consts::TAU * u();
        let r = (1.0 - z * z).max(0.0).sqrt();
        let axis = Vec3::new(r * phi.cos(), r * phi.sin(), z);
        if i % 2 == 0 {
            let half = 0.02 + 0.6 * u();
            let Some(hit) = g.occluder(&Ray::new(o, axis, far)) else {
                continue;
            };
            if !g.cone_meets_patch(&mut cache, &hit, o, axis, half.cos(), far) {
                continue;
            }
            cones += 1;
            // does the cone need the second patch? (corner cones)
            let mut one = PyramidCache::default();
            if !g.cone_meets_patch(&mut one, &hit, o, axis, half.cos(), 1e-3) {
                two += 1;
            }
            let f = manylights::math::Frame::from_normal(axis);
            let dir = |a: f32, b: f32| {
                let ct = 1.0 - a * (1.0 - half.cos());
                let st = (1.0 - ct * ct).max(0.0).sqrt();
                let ph = std::f32::consts::TAU * b;
                f.to_world(Vec3::new(st * ph.cos(), st * ph.sin(), ct))
            };
            for _ in 0..200 {
                let w = dir(u(), u());
                assert!(
                    g.occluded(&Ray::new(o, w, far)),
                    "cone at {o:?} around {axis:?} ({half} rad) called blocked, but {w:?} escapes"
                );
            }
            // as for boxes below: blocked by one patch from four origins, blocked from
            // every point between them
            let key = g.patch_key(&hit);
            let mut corners = vec![o];
            while corners.len() < 4 {
                let c = o + Vec3::new(u() - 0.5, u() - 0.5, u() - 0.5) * 0.6;
                let Some(h) = g
                    .occluder(&Ray::new(c, axis, far))
                    .filter(|h| g.patch_key(h) == key)
                else {
                    break;
                };
                if g.cone_meets_patches(&mut cache, &h, c, axis, half.cos(), far) != 1 {
                    break;
                }
                corners.push(c);
            }
            if corners.len() < 4 {
                continue;
            }
            between_cones += 1;
            for _ in 0..50 {
                let p = between(&corners, [u(), u(), u(), u()]);
                let w = dir(u(), u());
                assert!(
                    g.occluded(&Ray::new(p, w, far)),
                    "cone around {axis:?} ({half} rad) blocked by one patch from {corners:?}, \
                     but {w:?} escapes from {p:?} between them"
                );
            }
        } else {
            let c = o + axis * (0.5 + 6.0 * u());
            let ext = Vec3::new(u(), u(), u()) * 0.8;
            let (bmin, bmax) = (c - ext, c + ext);
            let d = c - o;
            let ray = Ray::new(o, d.normalize(), d.length() * (1.0 - 1e-4));
            let Some(hit) = g.occluder(&ray) else {
                continue;
            };
            if !g.box_behind_patch(&mut cache, &hit, o, bmin, bmax) {
                continue;
            }
            boxes += 1;
            for _ in 0..200 {
                let q = bmin + (bmax - bmin) * Vec3::new(u(), u(), u());
                let d = q - o;
                let ray = Ray::new(o, d.normalize(), d.length() * (1.0 - 1e-4));
                assert!(
                    g.occluded(&ray),
                    "box {bmin:?}–{bmax:?} called behind a wall from {o:?}, but {q:?} is visible"
                );
            }
            // reconstruction cuts take a box behind one patch from four origins as behind
            // it from every point between them (the origins that see it so are convex)
            let key = g.patch_key(&hit);
            let mut corners = vec![o];
            while corners.len() < 4 {
                let c = o + Vec3::new(u() - 0.5, u() - 0.5, u() - 0.5) * 0.6;
                let d = 0.5 * (bmin + bmax) - c;
                let ray = Ray::new(c, d.normalize(), d.length() * (1.0 - 1e-4));
                let Some(h) = g.occluder(&ray).filter(|h| g.patch_key(h) == key) else {
                    break;
                };
                if !g.box_behind_patch(&mut cache, &h, c, bmin, bmax) {
                    break;
                }
                corners.push(c);
            }
            if corners.len() < 4 {
                continue;
            }
            between_boxes += 1;
            for _ in 0..50 {
                let p = between(&corners, [u(), u(), u(), u()]);
                let q = bmin + (bmax - bmin) * Vec3::new(u(), u(), u());
                let d = q - p;
                let ray = Ray::new(p, d.normalize(), d.length() * (1.0 - 1e-4));
                assert!(
                    g.occluded(&ray),
                    "box {bmin:?}–{bmax:?} behind one patch from {corners:?}, but {q:?} is \
                     visible from {p:?} between them"
                );
            }
        }
    }
    eprintln!(
        "{cones} cones ({two} across two patches) and {boxes} boxes called blocked; \
         {between_cones} cones and {between_boxes} boxes from four origins"
    );
    assert!(
        cones > 300 && two > 30 && boxes > 100 && between_cones > 20 && between_boxes > 20,
        "{cones} cones ({two} across two), {boxes} boxes; from four origins \
         {between_cones} cones, {between_boxes} boxes"
    );
}

/// Radiance a gather point already has from elsewhere (direct light sampled from the
/// emitters: [`GatherPoint::known`]) counts in the total a cut refines against: with as much
/// again known, the cut is smaller, and the pixel's error stays within 2% of everything it
/// sees in ≥ 99% of pixels.
#[test]
fn known_radiance_loosens_the_cut_within_the_threshold_of_the_total() {
    let s = scene("scenes/cbox/cbox.xml", 48, 36);
    let vls = lights(&s, 2000, false);
    let cache = LightCache::new(&s, &vls);
    let ctx = auto_clamp_ctx(&s, &vls, &cache);
    let lc = Lightcuts {
        trees: build_trees(&vls, &cache, s.geometry.bounds.diagonal().length(), 1),
        error: 0.02,
        max_cut: 100_000,
        cull_blocked: true,
    };
    // stochastic lightcuts: their cut from the bounds shrinks the same way
    let slc = StochasticLightcuts {
        trees: lc.trees.clone(),
        error: lc.error,
        max_cut: lc.max_cut,
    };
    let mut st = RayStats::default();
    let (mut cut_plain, mut cut_known, mut ok, mut total) = (0u64, 0u64, 0, 0);
    let (mut slc_plain, mut slc_known) = (0u64, 0u64);
    for (px, gp) in gather_points(&s) {
        let rng = || Pcg32::new(px as u64, 1);
        let b = Brute
            .shade(&ctx, &gp, Subset::ALL, &mut rng(), &mut st)
            .value;
        let mut cut = |solver: &dyn PointSolver, gp: &GatherPoint| {
            let sh = solver.shade(&ctx, gp, Subset::ALL, &mut rng(), &mut st);
            (sh.evaluated as u64, sh.value)
        };
        let known = GatherPoint { known: b, ..gp };
        cut_plain += cut(&lc, &gp).0;
        let (n, value) = cut(&lc, &known);
        cut_known += n;
        slc_plain += cut(&slc, &gp).0;
        slc_known += cut(&slc, &known).0;
        let seen = luminance(b + known.known);
        if seen > 0.0 {
            total += 1;
            ok += ((luminance(value) - luminance(b)).abs() <= 0.02 * seen) as u32;
        }
    }
    let frac = ok as f64 / total as f64;
    eprintln!("cut {cut_plain} -> {cut_known} with known radiance; {frac:.4} within 2%");
    eprintln!("stochastic cut {slc_plain} -> {slc_known} with known radiance");
    assert!(cut_known * 10 < cut_plain * 9, "{cut_plain} -> {cut_known}");
    assert!(frac >= 0.99, "{frac}");
    assert!(slc_known * 10 < slc_plain * 9, "{slc_plain} -> {slc_known}");
}

/// Reconstruction cuts (full cuts every 4 pixels, guided cuts between) stay within the 2%
/// target of brute force in ≥ 99% of the pixels, as full cuts do, and cost less.
#[test]
fn reconstruction_cuts_match_brute_force() {
    for path in ["scenes/cbox/cbox.xml", "scenes/interior/interior.xml"] {
        let s = scene(path, 96, 72);
        let (w, h) = (s.camera.width, s.camera.height);
        let vls = lights(&s, 8000, false);
        let cache = LightCache::new(&s, &vls);
        let trees = build_trees(&vls, &cache, s.geometry.bounds.diagonal().length(), 1);
        let ctx = auto_clamp_ctx(&s, &vls, &cache);
        let lc = Lightcuts::new(trees, 0.02, 100_000);
        let (mut st, mut full_st) = (RayStats::default(), RayStats::default());
        let mut grid: Vec<Option<GatherPoint>> = vec![None; w * h];
        let (mut b, mut full) = (vec![Vec3::ZERO; w * h], vec![Vec3::ZERO; w * h]);
        let mut full_cut = 0u64;
        for (px, gp) in gather_points(&s) {
            let rng = || Pcg32::new(px as u64, 1);
            b[px] += gp.weight
                * Brute
                    .shade(&ctx, &gp, Subset::ALL, &mut rng(), &mut st)
                    .value;
            let sh = lc.shade(&ctx, &gp, Subset::ALL, &mut rng(), &mut full_st);
            full[px] += gp.weight * sh.value;
            full_cut += sh.evaluated as u64;
            assert!(
                grid[px].is_none(),
                "{path}: one gather point per pixel here"
            );
            grid[px] = Some(gp);
        }
        let (shades, recon_st) =
            lc.shade_image(&ctx, &grid, (w, h), 4, &|px| Pcg32::new(px as u64, 1));
        let mut a = vec![Vec3::ZERO; w * h];
        let mut cut = 0u64;
        for (px, sh) in shades.iter().enumerate() {
            if let Some(gp) = &grid[px] {
                a[px] = gp.weight * sh.value;
                cut += sh.evaluated as u64;
            }
        }
        let n = grid.iter().flatten().count() as f64;
        within_threshold(path, 8000, false, true, &full, &b, full_cut as f64 / n);
        within_threshold(path, 8000, false, true, &a, &b, cut as f64 / n);
        eprintln!(
            "{path}: shadow rays {} reconstructed, {} full",
            recon_st.shadow_rays, full_st.shadow_rays
        );
        assert!(
            (recon_st.shadow_rays as f64) < 0.85 * full_st.shadow_rays as f64,
            "{path}: reconstruction traced {} shadow rays, full cuts {}",
            recon_st.shadow_rays,
            full_st.shadow_rays
        );
    }
}

/// A point guided by four copies of its own cut walks exactly that cut: the reconstruction
/// cut (visibility reused) and the seeded lightcut both give the full cut's value.
#[test]
fn a_cut_guided_by_itself_is_the_same_cut() {
    let s = scene("scenes/interior/interior.xml", 40, 30);
    let vls = lights(&s, 4000, false);
    let cache = LightCache::new(&s, &vls);
    let trees = build_trees(&vls, &cache, s.geometry.bounds.diagonal().length(), 1);
    let ctx = auto_clamp_ctx(&s, &vls, &cache);
    let lc = Lightcuts::new(trees, 0.02, 1000);
    let mut st = RayStats::default();
    let mut checked = 0;
    for (px, gp) in gather_points(&s) {
        let rng = || Pcg32::new(px as u64, 1);
        let (full, rec) = lc.shade_recorded(&ctx, &gp, &mut st);
        assert_eq!(
            rec.len(),
            full.evaluated as usize,
            "the record holds the whole cut"
        );
        let cuts = [&rec; 4];
        let r = lc
            .shade_reconstructed(&ctx, &gp, cuts, &mut rng(), &mut st)
            .expect("its own cut's visibility");
        let seeded = lc.shade_seeded(&ctx, &gp, cuts, &mut st);
        let (lf, lr, ls) = (
            luminance(full.value),
            luminance(r.value),
            luminance(seeded.value),
        );
        assert_eq!(r.evaluated, full.evaluated, "pixel {px}");
        assert!(
            (lr - lf).abs() <= 1e-4 * lf + 1e-12,
            "pixel {px}: {lr} vs {lf}"
        );
        assert!(
            (ls - lf).abs() <= 1e-4 * lf + 1e-12,
            "pixel {px}: seeded {ls} vs {lf}"
        );
        checked += 1;
    }
    assert!(checked > 1000);
}

/// Every representative of a node (the first and the further ones MDLC's samples use) is
/// drawn among its lights in proportion to intensity (chi-square over tree seeds), and
/// together they are a systematic sample: where no light holds a quarter of a node's
/// intensity, its four representatives are four different lights.
#[test]
fn representatives_are_drawn_in_proportion_to_intensity_and_spread() {
    use manylights::sampling::chi2::chi2_discrete;
    use manylights::solve::lighttree::ALT_REPS;
    let s = scene("scenes/cbox/cbox.xml", 8, 8);
    let vls = lights(&s, 60, false);
    let cache = LightCache::new(&s, &vls);
    let oriented = |seed: u64| {
        let t = build_trees(&vls, &cache, 3.5, seed);
        let ti = t
            .trees
            .iter()
            .position(|t| t.kind == TreeKind::Oriented)
            .unwrap();
        (t, ti)
    };
    let (t, ti) = oriented(0);
    let root = &t.trees[ti].nodes[0];
    let total = luminance(root.intensity());
    let leaves: Vec<usize> = t.trees[ti]
        .nodes
        .iter()
        .filter(|n| n.is_leaf())
        .map(|n| n.rep as usize)
        .collect();
    let slot: std::collections::HashMap<usize, usize> =
        leaves.iter().enumerate().map(|(i, &j)| (j, i)).collect();
    let seeds = 6000;
    let trees: Vec<_> = (0..seeds as u64).map(|k| oriented(1000 + k)).collect();
    for k in 0..=ALT_REPS {
        let p = chi2_discrete(
            leaves.len(),
            seeds,
            |i| {
                let (t, ti) = &trees[i];
                slot[&(t.trees[*ti].rep(0, k) as usize)]
            },
            |i| (luminance(t.intensity[leaves[i]]) / total) as f64,
        );
        assert!(
            p > 1e-3,
            "representative {k} of the root: chi-square p = {p:.2e}"
        );
    }
    // the root and every node whose brightest light holds under a quarter of it
    let mut checked = 0;
    for (t, ti) in &trees[..200] {
        let tree = &t.trees[*ti];
        for i in 0..tree.nodes.len() {
            let n = &tree.nodes[i];
            if n.is_leaf() {
                continue;
            }
            let mut stack = vec![i];
            let mut brightest = 0f32;
            while let Some(j) = stack.pop() {
                let m = &tree.nodes[j];
                if m.is_leaf() {
                    brightest = brightest.max(luminance(m.intensity()));
                } else {
                    stack.extend([j + 1, m.right as usize]);
                }
            }
            if brightest >= 0.24 * luminance(n.intensity()) {
                continue;
            }
            let mut r: Vec<u32> = (0..=ALT_REPS).map(|k| tree.rep(i, k)).collect();
            r.sort_unstable();
            r.dedup();
            assert_eq!(r.len(), 1 + ALT_REPS, "node {i}: representatives repeat");
            checked += 1;
        }
    }
    assert!(checked > 1000, "{checked}");
}
