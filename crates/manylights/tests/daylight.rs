//! Sun and sky in scenes: the courtyard under Mitsuba 3's `sunsky` against Mitsuba 3's own
//! renders (sun alone, sky alone: tools/sunsky/mitsuba_renders.py), the automatic pipeline
//! under both, Mitsuba 0.6's daylight emitters, and daylight for a scene of any format.

mod common;

use common::{path_trace, reference, render, repo};
use manylights::auto::Quality;
use manylights::image::{compare, Image};
use manylights::light::Light;
use manylights::scene::{self, desc::LightDesc, LoadOptions};
use manylights::session::{Method, Settings};

const COURTYARD: &str = "scenes/daylight/courtyard.xml";
const SUZANNE: &str = "scenes/gltf/Suzanne/glTF/Suzanne.gltf";

fn courtyard(sun: u32, sky: u32) -> manylights::scene::Scene {
    let opts = LoadOptions {
        params: vec![
            ("sun".into(), sun.to_string()),
            ("sky".into(), sky.to_string()),
        ],
        ..Default::default()
    };
    scene::load(&repo().join(COURTYARD), &opts).expect("courtyard loads")
}

fn sum(a: &Image, b: &Image) -> Image {
    let mut out = a.clone();
    for (o, p) in out.pixels.iter_mut().zip(&b.pixels) {
        *o += *p;
    }
    out
}

/// The path tracer under the sun alone and under the sky alone matches Mitsuba 3's images
/// of the same file: means within 2% per channel, relMSE at the level of the two renders'
/// noise (Mitsuba's reference, 2048 spp, has 1.5e-5 half against half / 4; ours at 256 spp
/// about 2e-4).
#[test]
fn sun_and_sky_match_mitsuba() {
    for (name, sun, sky) in [("sun", 1, 0), ("sky", 0, 1)] {
        let s = courtyard(sun, sky);
        let film = path_trace(&s, 256, 1);
        let r = reference(&format!("scenes/daylight/ref/courtyard-{name}.exr"));
        let e = compare(&film.rgb, &r).unwrap();
        for c in 0..3 {
            assert!(
                (e.mean_ratio[c] - 1.0).abs() < 0.02,
                "{name}: mean ratio {:?}",
                e.mean_ratio
            );
        }
        assert!(e.rel_mse < 1e-3, "{name}: relMSE {:.3e}", e.rel_mse);
    }
    // both at once: next-event estimation samples the sun and the sky together
    let film = path_trace(&courtyard(1, 1), 256, 1);
    let r = sum(
        &reference("scenes/daylight/ref/courtyard-sun.exr"),
        &reference("scenes/daylight/ref/courtyard-sky.exr"),
    );
    let e = compare(&film.rgb, &r).unwrap();
    for c in 0..3 {
        assert!(
            (e.mean_ratio[c] - 1.0).abs() < 0.02,
            "sun + sky: mean ratio {:?}",
            e.mean_ratio
        );
    }
    assert!(e.rel_mse < 1e-3, "sun + sky: relMSE {:.3e}", e.rel_mse);
}

/// The automatic pipeline (the sun one directional virtual light, the sky's lights from its
/// rasterised map) matches Mitsuba's sun + sky within 2% and at low error.
#[test]
fn auto_renders_sun_and_sky_as_mitsuba() {
    let s = courtyard(1, 1);
    let r = sum(
        &reference("scenes/daylight/ref/courtyard-sun.exr"),
        &reference("scenes/daylight/ref/courtyard-sky.exr"),
    );
    let (film, _) = render(&s, Settings::new(Method::Auto(Quality::Draft)), 8, 3);
    let e = compare(&film.rgb, &r).unwrap();
    for c in 0..3 {
        assert!((e.mean_ratio[c] - 1.0).abs() < 0.02, "{:?}", e.mean_ratio);
    }
    assert!(e.rel_mse < 2e-3, "relMSE {:.3e}", e.rel_mse);
}

fn write(dir: &std::path::Path, name: &str, text: &str) -> std::path::PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn scene_06(emitter: &str) -> String {
    format!(
        r#"<scene version="0.6.0">
  <sensor type="perspective"><transform name="toWorld"><lookat origin="0, 4, 6" target="0, 0, 0" up="0, 1, 0"/></transform></sensor>
  <shape type="rectangle"><transform name="toWorld"><rotate x="1" angle="-90"/><scale value="5"/></transform>
    <bsdf type="diffuse"/></shape>
  {emitter}
</scene>"#
    )
}

fn sunsky_of(desc: &manylights::scene::desc::SceneDesc) -> Vec<&manylights::light::sunsky::SunSky> {
    desc.lights
        .iter()
        .filter_map(|l| match l {
            LightDesc::SunSky(s) => Some(s),
            _ => None,
        })
        .collect()
}

/// Mitsuba 0.6's `sunsky`, `sun` and `sky`: +y up, camelCase names, `sunRadiusScale`
/// widening the sun at the same irradiance, `sky` without a sun and `sun` without a sky.
#[test]
fn mitsuba_06_daylight_emitters() {
    let dir = std::env::temp_dir().join("ml-daylight-06");
    let p = write(
        &dir,
        "sunsky.xml",
        &scene_06(
            r#"<emitter type="sunsky"><vector name="sunDirection" x="0" y="1" z="1"/>
             <float name="turbidity" value="4"/><float name="sunRadiusScale" value="4"/>
             <float name="skyScale" value="2"/><integer name="resolution" value="256"/></emitter>"#,
        ),
    );
    let d = scene::load_desc(&p, &LoadOptions::default()).unwrap();
    assert!(d.warnings.is_empty(), "{:?}", d.warnings);
    let s = sunsky_of(&d)[0];
    // +y up in the world: the sun 45° high towards +z
    let w = s.sun_world();
    assert!(
        (w - glam::Vec3::new(0.0, 1.0, 1.0).normalize()).length() < 1e-5,
        "{w}"
    );
    assert!((s.sun_elevation().to_degrees() - 45.0).abs() < 1e-3);
    assert!((s.sun_aperture_deg - 4.0 * 0.5358).abs() < 1e-5);
    assert_eq!((s.sky_scale, s.turbidity), (2.0, 4.0));
    // the wider sun has the irradiance of the standard one
    let standard = manylights::light::sunsky::SunSky {
        sun_aperture_deg: 0.5358,
        ..s.clone()
    };
    let irr = |x: &manylights::light::sunsky::SunSky| {
        x.sun_radiance() * manylights::light::sun_solid_angle(x.sun_cone().1)
    };
    assert!(
        ((irr(s) - irr(&standard)) / irr(&standard))
            .abs()
            .max_element()
            < 1e-4
    );

    for (ty, sun_on, sky_on) in [("sun", true, false), ("sky", false, true)] {
        let p = write(
            &dir,
            &format!("{ty}.xml"),
            &scene_06(&format!(
                r#"<emitter type="{ty}"><float name="hour" value="11"/><float name="latitude" value="50"/>
                   <float name="longitude" value="8"/><integer name="timezone" value="1"/></emitter>"#
            )),
        );
        let s = scene::load(&p, &LoadOptions::default()).unwrap();
        let kinds: Vec<&str> = s.lights.lights.iter().map(Light::type_name).collect();
        assert_eq!(kinds.contains(&"sun"), sun_on, "{ty}: {kinds:?}");
        assert_eq!(kinds.contains(&"envmap"), sky_on, "{ty}: {kinds:?}");
    }
}

/// Bad daylight input: turbidity out of range is clamped, a direction and a date both given
/// keep the direction, a sun below the horizon leaves the sky lit — each with a warning,
/// never a NaN; a zero sun direction is an error naming the emitter.
#[test]
fn bad_daylight_input_warns_and_renders() {
    let dir = std::env::temp_dir().join("ml-daylight-bad");
    let cases = [
        (r#"<float name="turbidity" value="14"/>"#, "turbidity"),
        (
            r#"<vector name="sunDirection" x="1" y="1" z="0"/><integer name="year" value="2020"/>"#,
            "direction wins",
        ),
        (
            r#"<vector name="sunDirection" x="1" y="-0.3" z="0"/>"#,
            "below the horizon",
        ),
    ];
    for (i, (params, warning)) in cases.iter().enumerate() {
        let p = write(
            &dir,
            &format!("bad{i}.xml"),
            &scene_06(&format!(r#"<emitter type="sunsky">{params}</emitter>"#)),
        );
        let d = scene::load_desc(&p, &LoadOptions::default()).unwrap();
        assert!(
            d.warnings.iter().any(|w| w.message.contains(warning)),
            "{params}: {:?}",
            d.warnings
        );
        let mut d = d;
        d.film.width = 16;
        d.film.height = 12;
        let s = scene::build::build(d).unwrap();
        let film = path_trace(&s, 4, 1);
        assert!(film.rgb.pixels.iter().all(|p| p.is_finite()));
        assert!(
            film.rgb.pixels.iter().any(|p| p.max_element() > 0.0),
            "{params}: black"
        );
    }
    let p = write(
        &dir,
        "zero.xml",
        &scene_06(
            r#"<emitter type="sunsky"><vector name="sunDirection" x="0" y="0" z="0"/></emitter>"#,
        ),
    );
    let e = scene::load_desc(&p, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("sun_direction") && e.contains("zero.xml"), "{e}");
}

/// `--sun`/`--sky` light a scene of any format: its environment and distant lights give
/// way to the sun and sky (local lights stay), the sun where the place and time put it.
#[test]
fn daylight_lights_any_scene() {
    use manylights::light::sunsky::{daylight, Up};
    // a glTF without emitters would get the white default sky; daylight replaces it
    let file = repo().join(SUZANNE);
    let sky = daylight(Some("30,135"), Some(2.5), Up::Y).unwrap();
    let opts = LoadOptions {
        daylight: Some(sky.clone()),
        ..Default::default()
    };
    let d = scene::load_desc(&file, &opts).unwrap();
    assert_eq!(sunsky_of(&d).len(), 1);
    // (the white sky it would have had goes, and so does its warning)
    assert!(
        !d.warnings.iter().any(|w| w.message.contains("sky")),
        "{:?}",
        d.warnings
    );
    assert!(!d
        .lights
        .iter()
        .any(|l| matches!(l, LightDesc::Constant { .. } | LightDesc::Envmap { .. })));
    // 30° up, to the south-east: +x east, −z north
    let w = sky.sun_world();
    let want = glam::Vec3::new(
        30f32.to_radians().cos() * 135f32.to_radians().sin(),
        30f32.to_radians().sin(),
        -30f32.to_radians().cos() * 135f32.to_radians().cos(),
    );
    assert!((w - want).length() < 1e-5, "{w} vs {want}");
    // z up: north +y
    let z = daylight(Some("30,0"), None, Up::Z).unwrap().sun_world();
    assert!(
        (z - glam::Vec3::new(0.0, 30f32.to_radians().cos(), 0.5)).length() < 1e-5,
        "{z}"
    );
    // a place and time; the sky alone; bad specs name the flag
    let paris = daylight(Some("2024-06-21T13:00@48.85,2.35,2"), None, Up::Y).unwrap();
    assert!(paris.sun_elevation().to_degrees() > 60.0);
    assert_eq!(
        daylight(Some("off"), None, Up::Y)
            .unwrap()
            .sun_radiance()
            .max_element(),
        0.0
    );
    for bad in [
        "north",
        "95,10",
        "2024-13-01T10:00@0,0,0",
        "2024-06-01T10:00@0,0",
    ] {
        let e = daylight(Some(bad), None, Up::Y).unwrap_err();
        assert!(e.contains("--sun"), "{bad}: {e}");
    }
    assert!(daylight(None, Some(11.0), Up::Y)
        .unwrap_err()
        .contains("--sky"));
}

/// The interior lit by the sky alone through its window (the ceiling lamp off), its
/// direct light path traced: sampling the sky through the openings the guide finds is
/// unbiased (means equal the whole-sky sampling's within noise) and at least twice less
/// noisy at equal samples (the benchmark measures 4× at 64 × 48: `bench daylight`).
#[test]
fn the_sky_through_the_openings_is_unbiased_and_less_noisy() {
    use manylights::light::sunsky::{daylight, Up};
    let load = |guided: bool| {
        let opts = LoadOptions {
            daylight: Some(daylight(Some("off"), Some(3.0), Up::Y).unwrap()),
            params: vec![("lamp".into(), "0, 0, 0".into())],
            ..Default::default()
        };
        let mut d = scene::load_desc(&repo().join("scenes/interior/interior.xml"), &opts).unwrap();
        d.film.width = 64;
        d.film.height = 48;
        let mut s = scene::build::build(d).unwrap();
        s.integrator.max_depth = 2;
        s.integrator.hide_emitters = true;
        if !guided {
            s.lights.guide.set(None).unwrap();
        }
        s
    };
    let (guided, plain) = (load(true), load(false));
    let g = scene::openings::sky_guides(&guided).expect("the window is found");
    let (regions, lit) = g.regions();
    assert!(lit > 0 && lit < regions, "{regions} regions, {lit} guided");
    assert!(scene::openings::sky_guides(&plain).is_none());
    let reference = path_trace(&plain, 1024, 7);
    let (mut eg, mut ep) = (0.0, 0.0);
    for seed in 0..2 {
        let fg = path_trace(&guided, 16, seed);
        let fp = path_trace(&plain, 16, seed);
        eg += compare(&fg.rgb, &reference.rgb).unwrap().rel_mse;
        ep += compare(&fp.rgb, &reference.rgb).unwrap().rel_mse;
    }
    assert!(eg * 2.0 < ep, "guided relMSE {eg:.2e}, whole sky {ep:.2e}");
    let long = path_trace(&guided, 512, 3);
    let e = compare(&long.rgb, &reference.rgb).unwrap();
    for c in 0..3 {
        assert!(
            (e.mean_ratio[c] - 1.0).abs() < 0.01,
            "guided mean ratio {:?}",
            e.mean_ratio
        );
    }
}
