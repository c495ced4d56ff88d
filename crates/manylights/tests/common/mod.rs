//! Shared helpers of the integration tests.
#![allow(dead_code)]

pub mod ies;
pub mod pair;
pub mod profiled;
pub mod quad;

use manylights::film::Film;
use manylights::gather::{GatherPoint, GatherSet};
use manylights::image::Image;
use manylights::manylight::{pass_lights, LightOptions, ManyLightOptions, ManyLightReport};
use manylights::scene::{self, LoadOptions, Scene};
use manylights::session::{Method, Session, Settings};
use manylights::vpl::VirtualLights;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

pub fn load(rel: &str) -> Scene {
    scene::load(&repo().join(rel), &LoadOptions::default()).expect("scene loads")
}

/// A repository scene at `w × h`.
pub fn load_at(rel: &str, w: usize, h: usize) -> Scene {
    let mut d = scene::load_desc(&repo().join(rel), &LoadOptions::default()).expect("scene loads");
    d.film.width = w;
    d.film.height = h;
    scene::build::build(d).expect("scene builds")
}

pub fn reference(rel: &str) -> Image {
    Image::read(&repo().join(rel), false).expect("reference reads")
}

/// Renders through a session: `settings` at `spp` and `seed`, with Sobol samples unless
/// `settings` names a sampler (the tests' figures were recorded with them, whatever sampler
/// the scene file names).
pub fn render(
    scene: &Scene,
    mut settings: Settings,
    spp: u32,
    seed: u64,
) -> (Film, Option<ManyLightReport>) {
    settings.spp = Some(spp);
    settings.seed = seed;
    settings
        .sampler
        .get_or_insert(manylights::sampling::SamplerKind::Sobol);
    Session::prepare(scene, settings)
        .expect("session")
        .render_with_report(&|_| {}, &AtomicBool::new(false))
        .expect("render")
}

/// The reference path tracer.
pub fn path_trace(scene: &Scene, spp: u32, seed: u64) -> Film {
    render(scene, Settings::new(Method::Path), spp, seed).0
}

/// A many-light method with its report.
pub fn many_light(
    scene: &Scene,
    opts: &ManyLightOptions,
    spp: u32,
    seed: u64,
) -> (Film, ManyLightReport) {
    let (f, r) = render(
        scene,
        Settings::new(Method::ManyLight(opts.clone())),
        spp,
        seed,
    );
    (f, r.expect("a many-light report"))
}

/// The virtual lights of pass `pass` of `opts` (through the scene's camera and depth).
pub fn lights(scene: &Scene, opts: &LightOptions, seed: u64, pass: u32) -> VirtualLights {
    pass_lights(
        scene,
        &scene.camera,
        opts,
        scene.integrator.max_depth,
        seed,
        pass,
    )
}

/// Camera sample 0 of every pixel's gather points, with their pixels.
pub fn gather_points(scene: &Scene) -> Vec<(usize, GatherPoint<'_>)> {
    let set = GatherSet::one_per_pixel(scene, &scene.camera);
    set.pixel
        .iter()
        .zip(set.points)
        .map(|(&p, gp)| (p as usize, gp))
        .collect()
}

/// The mean luminance of `settings`' images of `scene` over seeds 1..=`seeds`, and its
/// standard error (from the seeds' spread); every image finite.
pub fn luminance_over_seeds(scene: &Scene, settings: &Settings, seeds: u64) -> (f64, f64) {
    let lum: Vec<f64> = (1..=seeds)
        .map(|seed| {
            let s = Settings {
                seed,
                ..settings.clone()
            };
            let f = Session::prepare(scene, s)
                .unwrap()
                .render(&|_| {}, &AtomicBool::new(false))
                .unwrap();
            assert_eq!(f.rgb.count_non_finite(), 0);
            manylights::math::luminance(f.rgb.mean()) as f64
        })
        .collect();
    let n = lum.len() as f64;
    let m = lum.iter().sum::<f64>() / n;
    let sd = (lum.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0)).sqrt();
    (m, sd / n.sqrt())
}

/// An 8×8 scene of one diffuse cube and nothing that emits (`tag` names its temporary
/// folder).
pub fn dark_scene(tag: &str) -> Scene {
    let dir = std::env::temp_dir().join(format!("ml-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("dark.xml");
    std::fs::write(
        &p,
        r#"<scene version="3.0.0">
    <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film></sensor>
    <shape type="cube"><bsdf type="diffuse"/></shape>
</scene>"#,
    )
    .unwrap();
    let s = scene::load(&p, &Default::default()).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    s
}

/// The first light called `ty` (its `type_name`).
pub fn find_light<'a>(
    s: &'a Scene,
    ty: &str,
) -> (manylights::geometry::LightId, &'a manylights::light::Light) {
    let i = (0..s.lights.len())
        .find(|&i| s.lights.lights[i].type_name() == ty)
        .unwrap_or_else(|| panic!("no {ty} light"));
    (manylights::geometry::LightId(i as u32), &s.lights.lights[i])
}

/// The radiance arriving at `p` from light `id` (one sample: exact for point lights).
pub fn li_at(s: &Scene, id: manylights::geometry::LightId, p: glam::Vec3) -> glam::Vec3 {
    let ctx = manylights::light::LightCtx {
        p,
        n: glam::Vec3::ZERO,
    };
    s.lights
        .sample_li(id, &ctx, glam::Vec2::ZERO)
        .map_or(glam::Vec3::ZERO, |x| x.li)
}

/// `a` within `rel` of `b` (relative to b's largest channel).
pub fn close(a: glam::Vec3, b: glam::Vec3, rel: f32) -> bool {
    (a - b).abs().max_element() <= rel * b.abs().max_element().max(1e-6)
}

/// Instant radiosity (6000 unclamped virtual lights in two passes, brute force) agrees
/// with the path tracer (256 spp) on `s`: image means within 2% per channel, no NaN.
pub fn ir_matches_path_tracer(s: &Scene) {
    use manylights::manylight::SolverOptions;
    let reference = path_trace(s, 256, 11);
    let st = ManyLightOptions {
        lights: LightOptions {
            vpls: 6000,
            passes: 2,
            clamp: manylights::vpl::ClampSetting::Off,
            ..Default::default()
        },
        solver: SolverOptions::Brute,
    };
    let (img, _) = many_light(s, &st, 2, 5);
    let c = manylights::image::compare(&img.rgb, &reference.rgb).unwrap();
    eprintln!(
        "IR vs path tracer: mean ratio {:?}, relMSE {:.2e}",
        c.mean_ratio, c.rel_mse
    );
    for m in c.mean_ratio {
        assert!((m - 1.0).abs() < 0.02, "mean ratio {:?}", c.mean_ratio);
    }
    assert_eq!(img.rgb.count_non_finite(), 0);
}

/// A 12 × 4 × 24 m grey room lit by `n` small spherical lamps in rows under its ceiling
/// (Mitsuba 3; the same total power whatever `n`), seen from one end at `res` × ¾`res`.
pub fn lamp_room(tag: &str, n: usize, res: usize) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ml-lamps-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut lamps = String::new();
    let cols = ((n as f64 / 2.0).sqrt().ceil() as usize).max(1);
    let radius = 0.05f32;
    let radiance = 400.0 / (n as f32 * 4.0 * std::f32::consts::PI.powi(2) * radius * radius);
    for i in 0..n {
        let (r, c) = (i / cols, i % cols);
        let x = -6.0 + (c as f32 + 0.5) * 12.0 / cols as f32;
        let z = -12.0 + (r as f32 + 0.5) * 24.0 / n.div_ceil(cols) as f32;
        lamps += &format!(
            r#"<shape type="sphere"><point name="center" x="{x}" y="3.6" z="{z}"/><float name="radius" value="{radius}"/><emitter type="area"><rgb name="radiance" value="{radiance}"/></emitter></shape>
"#
        );
    }
    let text = format!(
        r#"<scene version="3.0.0">
<sensor type="perspective"><float name="fov" value="65"/>
  <transform name="to_world"><lookat origin="0, 1.6, -11.5" target="0, 1.8, 0" up="0, 1, 0"/></transform>
  <film type="hdrfilm"><integer name="width" value="{res}"/><integer name="height" value="{h}"/></film>
</sensor>
<bsdf type="diffuse" id="grey"><rgb name="reflectance" value="0.55"/></bsdf>
{floor}{ceiling}{a}{b}{c}{d}
{lamps}</scene>"#,
        h = res * 3 / 4,
        floor = grey_wall(r#"<scale x="6" y="12"/><rotate x="1" angle="-90"/>"#),
        ceiling = grey_wall(r#"<scale x="6" y="12"/><rotate x="1" angle="90"/><translate y="4"/>"#),
        a = grey_wall(
            r#"<scale x="12" y="2"/><rotate y="1" angle="90"/><translate x="-6" y="2"/>"#
        ),
        b = grey_wall(
            r#"<scale x="12" y="2"/><rotate y="1" angle="-90"/><translate x="6" y="2"/>"#
        ),
        c = grey_wall(r#"<scale x="6" y="2"/><translate y="2" z="-12"/><rotate y="1" angle="0"/>"#),
        d = grey_wall(
            r#"<scale x="6" y="2"/><rotate y="1" angle="180"/><translate y="2" z="12"/>"#
        ),
    );
    let p = dir.join("lamps.xml");
    std::fs::write(&p, text).unwrap();
    p
}

/// A Mitsuba `rectangle` placed by `transform` (its elements) with the BSDF `grey`.
pub fn grey_wall(transform: &str) -> String {
    format!(
        r#"<shape type="rectangle"><transform name="to_world">{transform}</transform><ref id="grey"/></shape>"#
    )
}
