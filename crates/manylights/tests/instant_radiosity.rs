//! Instant radiosity against known answers and the reference path tracer: flux and energy
//! accounting, clamping darkens (and says by how much), compensation restores the energy,
//! passes converge, VSLs keep the glossy energy that clamped VPLs lose.

mod common;
use common::*;
use glam::Vec3;
use manylights::film::Film;
use manylights::image::compare;
use manylights::manylight::{
    LightOptions, LightcutsOptions, ManyLightOptions, ManyLightReport, MdlcOptions, SolverOptions,
};
use manylights::scene::desc::{FilmDesc, SceneDesc};
use manylights::vpl::{ClampSetting, DirectMode};

/// Instant radiosity (brute force) with `s`.
fn ir_render(
    scene: &manylights::scene::Scene,
    s: &LightOptions,
    spp: u32,
    seed: u64,
) -> (Film, ManyLightReport) {
    solved(scene, s, SolverOptions::Brute, spp, seed)
}

/// `s`'s virtual lights summed by `solver`.
fn solved(
    scene: &manylights::scene::Scene,
    s: &LightOptions,
    solver: SolverOptions,
    spp: u32,
    seed: u64,
) -> (Film, ManyLightReport) {
    let opts = ManyLightOptions {
        lights: s.clone(),
        solver,
    };
    many_light(scene, &opts, spp, seed)
}

fn lightcuts(reconstruct: bool) -> SolverOptions {
    SolverOptions::Lightcuts(LightcutsOptions {
        reconstruct,
        ..Default::default()
    })
}

fn small(path: &str, w: usize) -> manylights::scene::Scene {
    sized(path, w, w)
}

fn sized(path: &str, width: usize, height: usize) -> manylights::scene::Scene {
    let mut d: SceneDesc =
        manylights::scene::load_desc(&repo().join(path), &Default::default()).unwrap();
    d.film = FilmDesc {
        width,
        height,
        ..d.film
    };
    manylights::scene::build::build(d).unwrap()
}

/// Inside a closed emitting diffuse sphere the answer is e/(1−a) everywhere; the VPL
/// estimate (no clamping, unbounded bounces) must average to it — with VPL rejection too,
/// which keeps lights by their (pilot-estimated) contribution and divides their flux by
/// the probability of keeping them.
#[test]
fn closed_sphere_furnace() {
    furnace(None);
    furnace(Some(manylights::vpl::reject::Rejection::default()));
}

fn furnace(rejection: Option<manylights::vpl::reject::Rejection>) {
    use manylights::geometry::shapes;
    use manylights::light::AreaEmission;
    use manylights::material::{Material, MaterialKind, Texture};
    use manylights::math::Transform;
    use manylights::scene::desc::{CameraDesc, ShapeDesc};
    let (albedo, e) = (0.5f32, 1.0f32);
    let mut d = SceneDesc {
        camera: CameraDesc {
            to_world: Transform::look_at(
                Vec3::new(0.1, 0.2, 0.0),
                Vec3::new(1.0, 0.0, 0.3),
                Vec3::Y,
            )
            .unwrap(),
            fov_deg: 60.0,
            ..Default::default()
        },
        film: FilmDesc {
            width: 24,
            height: 16,
            ..Default::default()
        },
        spp: 4,
        ..Default::default()
    };
    let m = d.add_material(Material {
        name: "w".into(),
        kind: MaterialKind::Diffuse {
            reflectance: Texture::constant(albedo),
        },
        two_sided: false,
        normal_map: None,
        alpha: None,
    });
    let mut sph = shapes::sphere(Vec3::ZERO, 2.0, 16);
    sph.flip();
    d.shapes.push(ShapeDesc {
        analytic: None,
        mesh: sph,
        to_world: Transform::IDENTITY,
        material: m,
        emission: Some(AreaEmission {
            radiance: Texture::constant(e),
            two_sided: false,
        }),
        loc: None,
    });
    let s = manylights::scene::build::build(d).unwrap();
    let settings = LightOptions {
        vpls: 4000,
        passes: 8,
        clamp: ClampSetting::Off,
        rejection,
        ..Default::default()
    };
    let (r, rep) = ir_render(&s, &settings, 4, 1);
    let expect = e / (1.0 - albedo);
    let mean = r.rgb.mean();
    eprintln!(
        "furnace (rejection {}): mean {mean:?} expected {expect}, {} lights/pass, kept {} of {}",
        rejection.is_some(),
        rep.vpls_per_pass[0],
        rep.kept,
        rep.candidates
    );
    assert!(
        (mean - Vec3::splat(expect)).abs().max_element() < 0.01 * expect,
        "{mean:?}"
    );
    // the per-pixel error estimate from the spread between passes exists and is sane
    let err = r.aov("error.Y").unwrap();
    let mean_err = err.iter().sum::<f32>() / err.len() as f32;
    assert!(mean_err > 0.0 && mean_err < 0.2 * expect, "{mean_err}");
}

#[test]
fn clamping_darkens_and_compensation_restores_the_cornell_box() {
    let s = small("scenes/cbox/cbox.xml", 128);
    let reference = reference("scenes/cbox/ref/cbox.exr").downsample(2);
    let base = LightOptions {
        vpls: 1500,
        passes: 6,
        ..Default::default()
    };
    let (clamped, rep) = ir_render(&s, &base, 4, 3);
    let (comp, _) = ir_render(
        &s,
        &LightOptions {
            compensate: true,
            ..base.clone()
        },
        4,
        3,
    );
    let sc = compare(&clamped.rgb, &reference).unwrap();
    let sk = compare(&comp.rgb, &reference).unwrap();
    eprintln!(
        "clamped: mean {:?}, clamped away {:.3}% (bound {:.1}); compensated: mean {:?}, relMSE {:.2e}",
        sc.mean_ratio,
        rep.clamped_fraction * 100.0,
        rep.clamp_bound,
        sk.mean_ratio,
        sk.rel_mse
    );
    assert!(rep.clamped_fraction > 1e-4, "the clamp removed nothing");
    let lum = |m: [f64; 3]| 0.2126 * m[0] + 0.7152 * m[1] + 0.0722 * m[2];
    assert!(
        lum(sc.mean_ratio) < lum(sk.mean_ratio),
        "clamped is not darker than compensated"
    );
    for c in sk.mean_ratio {
        assert!(
            (c - 1.0).abs() < 0.01,
            "compensated mean {:?}",
            sk.mean_ratio
        );
    }
}

#[test]
fn error_falls_as_passes_grow() {
    let s = small("scenes/cbox/cbox.xml", 64);
    let reference = reference("scenes/cbox/ref/cbox.exr").downsample(4);
    let err = |passes: u32| {
        let (r, _) = ir_render(
            &s,
            &LightOptions {
                vpls: 800,
                passes,
                compensate: true,
                ..Default::default()
            },
            4,
            11,
        );
        compare(&r.rgb, &reference).unwrap().rel_mse
    };
    let (e1, e8) = (err(1), err(8));
    eprintln!("relMSE 1 pass {e1:.2e}, 8 passes {e8:.2e}");
    assert!(e8 < 0.5 * e1, "{e1} -> {e8}");
}

/// VSLs spread a glossy light's flux instead of letting the clamp cut its spikes: on the
/// glossy box at equal light count they lose at least 2× less energy than clamped VPLs, as
/// the issue asks (0.65% against 1.75%; 1.07% with the paper's cosine-weighted cone instead
/// of the exact disk).
#[test]
fn vsls_lose_less_energy_than_clamped_vpls_on_the_glossy_box() {
    let s = small("scenes/cbox/cbox-glossy.xml", 96);
    let reference = reference("scenes/cbox/ref/cbox-glossy.exr");
    // the reference at 96² by resampling: compare image means only
    let ref_mean = reference.mean();
    // direct light from the emitters (as Hašan et al. render it): the comparison is about
    // the indirect light the virtual lights carry
    let base = LightOptions {
        vpls: 2000,
        passes: 4,
        direct: DirectMode::Emitters,
        ..Default::default()
    };
    let (vpl, _) = ir_render(&s, &base, 4, 5);
    let (vsl, _) = ir_render(
        &s,
        &LightOptions {
            vsl: true,
            ..base.clone()
        },
        4,
        5,
    );
    let lum = |c: Vec3| manylights::math::luminance(c);
    let loss_vpl = 1.0 - lum(vpl.rgb.mean()) / lum(ref_mean);
    let loss_vsl = 1.0 - lum(vsl.rgb.mean()) / lum(ref_mean);
    eprintln!(
        "energy lost: clamped VPLs {:.2}%, VSLs {:.2}%",
        loss_vpl * 100.0,
        loss_vsl * 100.0
    );
    assert!(loss_vpl > 0.0);
    assert!(
        loss_vsl.abs() * 2.0 < loss_vpl,
        "VPL loss {loss_vpl}, VSL loss {loss_vsl}"
    );
}

#[test]
fn brute_row_sums_to_its_shade() {
    use manylights::sampling::Pcg32;
    use manylights::solve::{brute::Brute, PointSolver, Subset};
    use manylights::vpl::Columns;
    let s = small("scenes/cbox/cbox.xml", 32);
    let vls = lights(
        &s,
        &LightOptions {
            vpls: 500,
            ..Default::default()
        },
        1,
        0,
    );
    let ctx = Columns::clamped(&s, &vls, ClampSetting::Auto, false).with_relative_clamp(None);
    let mut sampler = manylights::sampling::Sampler::new(manylights::sampling::SamplerKind::Sobol);
    let mut stats = Default::default();
    let mut checked = 0;
    for (x, y) in [(16, 16), (5, 28), (27, 9)] {
        let ray = s.camera.sample_ray(x, y, 0, 0, &mut sampler);
        let g = manylights::gather::trace(&s, &ray, &mut sampler, &mut stats, false);
        for gp in &g.points {
            let row = Brute.row(&ctx, gp, &mut stats);
            let sum: Vec3 = row.iter().sum();
            let sh = Brute.shade(&ctx, gp, Subset::ALL, &mut Pcg32::new(1, 1), &mut stats);
            assert!((sum - sh.value).abs().max_element() <= 1e-4 * sum.max_element().max(1e-3));
            checked += 1;
        }
    }
    assert_eq!(checked, 3);
}

/// A closed room of zero-thickness two-sided walls, lit only by the sun outside: nothing
/// reaches the inside. Virtual lights land on the outer faces; a VSL's sphere there holds
/// the points on the inner face, which must still see nothing of it (they once did: the
/// cone integral counted the light leaving towards the outside).
#[test]
fn vsls_do_not_leak_through_zero_thickness_walls() {
    let dir = std::env::temp_dir().join(format!("ml-vsl-leak-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("room.xml");
    std::fs::write(
        &path,
        r#"<scene version="3.0.0">
    <sensor type="perspective">
        <float name="fov" value="100"/>
        <transform name="to_world"><lookat origin="0.1, 0.2, 0" target="1, 0.3, 0.4" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="24"/></film>
    </sensor>
    <bsdf type="twosided" id="w"><bsdf type="diffuse"><rgb name="reflectance" value="0.8"/></bsdf></bsdf>
    <shape type="cube"><ref id="w"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale value="6"/><rotate x="1" angle="-90"/><translate y="-1.2"/></transform><ref id="w"/></shape>
    <emitter type="directional"><vector name="direction" x="-0.6" y="-0.5" z="-0.3"/><rgb name="irradiance" value="5"/></emitter>
</scene>"#,
    )
    .unwrap();
    let s = manylights::scene::load(&path, &Default::default()).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    for vsl in [false, true] {
        let settings = LightOptions {
            vpls: 2000,
            passes: 2,
            vsl,
            ..Default::default()
        };
        let (r, rep) = ir_render(&s, &settings, 2, 3);
        let max = r
            .rgb
            .pixels
            .iter()
            .fold(0.0f32, |m, c| m.max(c.max_element()));
        eprintln!(
            "vsl {vsl}: {} lights/pass, brightest inside pixel {max:e}",
            rep.vpls_per_pass[0]
        );
        assert!(rep.vpls_per_pass[0] > 100);
        // (a seam of the cube may let through a grazing ray: 1e-12 of the sun, not a leak)
        assert!(max < 1e-6, "vsl {vsl}: light leaks inside ({max})");
    }
}

/// VPL rejection by image contribution (Georgiev & Slusallek 2010) on the interior, lit by
/// sun and sky through a window: most particle lights land outside, where the camera sees
/// nothing of them. Kept by their contribution, the same number of lights gives a lower
/// error against the reference, and the image stays unbiased (its mean matches the
/// reference's).
#[test]
fn vpl_rejection_keeps_the_lights_the_image_needs() {
    use manylights::vpl::reject::Rejection;
    let s = sized("scenes/interior/interior.xml", 128, 96);
    let reference = reference("scenes/interior/ref/interior-128x96-1024spp.exr");
    let base = LightOptions {
        vpls: 2000,
        passes: 4,
        clamp: ClampSetting::Off,
        ..Default::default()
    };
    let (plain, _) = ir_render(&s, &base, 1, 7);
    let (kept, rep) = ir_render(
        &s,
        &LightOptions {
            rejection: Some(Rejection::default()),
            ..base.clone()
        },
        1,
        7,
    );
    let acceptance = rep.kept as f64 / rep.candidates as f64;
    let (e_plain, e_kept) = (
        compare(&plain.rgb, &reference).unwrap().rel_mse,
        compare(&kept.rgb, &reference).unwrap().rel_mse,
    );
    let lum = |c: Vec3| manylights::math::luminance(c);
    let (m_ref, m_plain, m_kept) = (
        lum(reference.mean()),
        lum(plain.rgb.mean()),
        lum(kept.rgb.mean()),
    );
    eprintln!(
        "kept {} of {} ({:.1}%); relMSE {e_plain:.3e} without, {e_kept:.3e} with; means ref {m_ref:.4} without {m_plain:.4} with {m_kept:.4}",
        rep.kept,
        rep.candidates,
        100.0 * acceptance
    );
    assert!(acceptance < 0.7, "{acceptance}");
    assert!(e_kept < 0.8 * e_plain, "{e_kept} vs {e_plain}");
    // (unclamped, the image mean is heavy-tailed: 3.6% off without rejection here; the
    // furnace checks unbiasedness to 0.2%)
    assert!((m_kept / m_ref - 1.0).abs() < 0.03, "{m_kept} vs {m_ref}");
}

/// The shading that is not a virtual light's — direct light from the emitters, clamping
/// compensation — is averaged over the pixel's samples whatever the solver, and the
/// emission the camera sees over its own, larger sample count: multidimensional lightcuts
/// once divided the first by the second too, and lost three quarters of the direct light
/// at 4 spp. Image means of brute force, lightcuts and MDLC on the same lights agree.
#[test]
fn solvers_agree_with_direct_light_from_the_emitters_and_compensation() {
    let s = small("scenes/cbox/cbox.xml", 32);
    let mean = |solver: SolverOptions, compensate: bool| {
        let settings = LightOptions {
            vpls: 2000,
            direct: DirectMode::Emitters,
            compensate,
            ..Default::default()
        };
        assert!(settings.emission_spp > 4);
        let (r, _) = solved(&s, &settings, solver, 4, 3);
        manylights::math::luminance(r.rgb.mean())
    };
    for compensate in [false, true] {
        let brute = mean(SolverOptions::Brute, compensate);
        for solver in [
            lightcuts(false),
            SolverOptions::Mdlc(MdlcOptions::default()),
        ] {
            let name = format!("{solver:?}");
            let m = mean(solver, compensate);
            eprintln!("compensate {compensate}: brute {brute:.5}, {name} {m:.5}");
            assert!(
                (m / brute - 1.0).abs() < 0.02,
                "compensate {compensate}: {name} mean {m} against brute force {brute}"
            );
        }
    }
}

/// Rendering with reconstruction cuts (`--reconstruct`) gives lightcuts' image, with
/// several camera samples per pixel: per-pixel differences far below the image's own noise
/// with direct light from the virtual lights; the same mean with direct light from the
/// emitters and compensation (whose random numbers the two renders draw differently).
#[test]
fn reconstruction_cuts_render_the_lightcuts_image() {
    let s = sized("scenes/interior/interior.xml", 64, 48);
    for (direct, compensate) in [(DirectMode::Vpl, false), (DirectMode::Emitters, true)] {
        let render = |reconstruct: bool| {
            let settings = LightOptions {
                vpls: 4000,
                direct,
                compensate,
                ..Default::default()
            };
            solved(&s, &settings, lightcuts(reconstruct), 2, 5)
        };
        let ((full, rf), (rec, rr)) = (render(false), render(true));
        let c = compare(&rec.rgb, &full.rgb).unwrap();
        let (mf, mr) = (full.rgb.mean(), rec.rgb.mean());
        eprintln!(
            "{direct:?}, compensate {compensate}: relMSE {:.2e}, means {mf:?} {mr:?}, cuts {:.1} {:.1}",
            c.rel_mse, rf.mean_cut, rr.mean_cut
        );
        assert!(rec.rgb.pixels.iter().all(|p| p.is_finite()));
        if direct == DirectMode::Vpl {
            assert!(c.rel_mse < 1e-4, "relMSE {}", c.rel_mse);
        }
        for ch in 0..3 {
            assert!((mr[ch] / mf[ch] - 1.0).abs() < 0.01, "{mr:?} vs {mf:?}");
        }
        assert!(rr.mean_cut > 0.0);
    }
}

/// A pixel an emitter's edge crosses takes `EDGE_EMISSION_SPP` camera samples for what it
/// sees emit: the cbox light's edge pixels (partly covered, 0.4 to 11 of the light's 13.5 in
/// the reference) come within 0.06 of the reference on average, where 64 samples leave
/// them 0.12 off (one sample of the light is 0.2). The other pixels keep their 64.
#[test]
fn emitter_edges_take_more_emission_samples() {
    let s = small("scenes/cbox/cbox.xml", 256);
    let reference = reference("scenes/cbox/ref/cbox.exr");
    let settings = LightOptions {
        vpls: 1000,
        ..Default::default()
    };
    let lc = SolverOptions::Lightcuts(LightcutsOptions {
        error: 0.1,
        ..Default::default()
    });
    let (r, _) = solved(&s, &settings, lc, 1, 1);
    let lum = |img: &manylights::image::Image, x: usize, y: usize| {
        manylights::math::luminance(img.pixels[y * 256 + x])
    };
    let (mut err, mut n) = (0.0f64, 0usize);
    for y in 1..255 {
        for x in 1..255 {
            // partly covered: beside a pixel inside the light
            let lq = lum(&reference, x, y);
            let beside = (0..9).any(|k| lum(&reference, x + k % 3 - 1, y + k / 3 - 1) > 12.0);
            if (0.4..11.0).contains(&lq) && beside {
                err += (lum(&r.rgb, x, y) - lq).abs() as f64;
                n += 1;
            }
        }
    }
    assert!(n > 40, "{n} edge pixels");
    let mae = err / n as f64;
    eprintln!("{n} edge pixels, {mae} off on average");
    assert!(mae < 0.06, "edge pixels {mae} off on average");
    let pixels = 256 * 256u64;
    let base = pixels * settings.emission_spp as u64;
    let extra = r.stats.camera_rays - base;
    // each edge pixel takes up to 1024 − 64 more; no other pixel does
    assert!(
        extra >= n as u64 * 500
            && extra <= 3 * n as u64 * manylights::gather::EDGE_EMISSION_SPP as u64,
        "{extra} extra camera rays for {n} edge pixels"
    );
}
