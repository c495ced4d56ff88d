//! The automatic pipeline (`--integrator auto`): its images agree with the path tracer's
//! (their means within their noise), its own settings are not weakened by the scene file's,
//! a time budget is honoured, and a scene it cannot light renders black, not an error.

mod common;
use common::*;
use manylights::auto::Quality;
use manylights::math::luminance;
use manylights::sampling::SamplerKind;
use manylights::session::{Method, Options, Session, Settings};
use std::sync::atomic::AtomicBool;

fn auto(q: Quality) -> Settings {
    Settings::new(Method::Auto(q))
}

/// Over seeds, the mean luminance of `auto` at `preview` agrees with the path tracer's
/// (1024 spp) on every bundled scene: within three standard errors of the seeds' spread
/// (a light set's own scatter: several percent on the interior, whose particles mostly land
/// outside) and half a percent for the cuts.
#[test]
fn auto_means_agree_with_the_path_tracer() {
    for rel in [
        "scenes/cbox/cbox.xml",
        "scenes/cbox/cbox-glossy.xml",
        "scenes/cbox/cbox-manylights.xml",
        "scenes/interior/interior.xml",
    ] {
        let s = load_at(rel, 32, 24);
        let pt = luminance(path_trace(&s, 1024, 99).rgb.mean()) as f64;
        let (m, se) = luminance_over_seeds(&s, &auto(Quality::Preview), 4);
        let tol = 3.0 * se + 0.005 * pt;
        eprintln!("{rel}: auto {m:.5} ± {se:.5}, path {pt:.5}");
        assert!(
            (m - pt).abs() <= tol,
            "{rel}: auto {m} vs path {pt} (tolerance {tol})"
        );
    }
}

/// The automatic pipeline's samples are its own: Sobol, and its preset's gather points,
/// whatever the scene file names (the cbox names an independent sampler and 1024 spp);
/// `--integrator scene` takes the file's.
#[test]
fn the_scene_file_does_not_weaken_auto() {
    let s = load("scenes/cbox/cbox.xml");
    assert_eq!(s.integrator.sampler, Some(SamplerKind::Independent));
    let a = Session::prepare(&s, Options::default().settings(&s).unwrap()).unwrap();
    assert_eq!(a.settings().method, Method::Auto(Quality::Good));
    assert_eq!(a.sampler(), SamplerKind::Sobol);
    assert_eq!(a.spp(), Quality::Good.preset().gather);
    assert!(a.many_light().is_some_and(|m| m.lights.compensate));
    let sc = Options {
        integrator: Some("scene".into()),
        ..Default::default()
    };
    let b = Session::prepare(&s, sc.settings(&s).unwrap()).unwrap();
    assert_eq!(b.settings().method, Method::Path);
    assert_eq!((b.sampler(), b.spp()), (SamplerKind::Independent, s.spp));
}

/// `auto` at `good` with a time budget, checked to end near it (the pilot's time included).
fn render_within(s: &manylights::scene::Scene, budget: f64) -> manylights::film::Film {
    let f = Session::prepare(
        s,
        Settings {
            time: Some(budget),
            ..auto(Quality::Good)
        },
    )
    .unwrap()
    .render(&|_| {}, &AtomicBool::new(false))
    .unwrap();
    eprintln!(
        "budget {budget} s: {:.2} s, {} passes, {} samples per pixel",
        f.seconds, f.passes, f.spp
    );
    assert!(
        f.seconds > 0.6 * budget && f.seconds < 1.3 * budget,
        "{} s for a budget of {budget} s",
        f.seconds
    );
    f
}

/// `time` ends the render near the budget: passes until it is spent, the last sized to
/// end on it (the ±10% figure is a benchmark's; a test on a shared machine allows more).
#[test]
fn a_time_budget_is_honoured() {
    let s = load_at("scenes/cbox/cbox.xml", 64, 48);
    for budget in [1.5, 4.0] {
        let f = render_within(&s, budget);
        assert!(f.passes >= 2);
        assert!(f.predicted_rel_mse.is_some_and(|e| e > 0.0));
        assert!(f.notes.is_empty(), "{:?}", f.notes);
    }
}

/// A scene whose emitters give no light is path traced by `auto` (black), where an expert's
/// many-light method is refused.
#[test]
fn auto_renders_a_scene_without_light_black() {
    let s = dark_scene("auto-dark");
    let session = Session::prepare(&s, auto(Quality::Good)).unwrap();
    assert!(session.many_light().is_none());
    let f = session.render(&|_| {}, &AtomicBool::new(false)).unwrap();
    assert!(f.rgb.pixels.iter().all(|p| *p == glam::Vec3::ZERO));
}

/// Where much of the image is glossy, `auto` pilots both methods on a small image and
/// renders with the cheaper at its quality's error: the glossy box goes to the path tracer
/// (a glossy virtual light's bound is its lobe's peak, so its cuts refine far down), the
/// diffuse box keeps the many-light pipeline without a pilot. The choice is counted in rays,
/// not seconds, so preparing again chooses the same; a time budget pays for the pilot.
#[test]
fn a_pilot_sends_glossy_scenes_to_the_path_tracer() {
    let glossy = load_at("scenes/cbox/cbox-glossy.xml", 64, 64);
    let a = Session::prepare(&glossy, auto(Quality::Preview)).unwrap();
    assert!(
        a.many_light().is_none(),
        "the glossy box keeps virtual lights"
    );
    let again = Session::prepare(&glossy, auto(Quality::Preview)).unwrap();
    assert_eq!(again.spp(), a.spp());
    assert!(a.spp() > Quality::Preview.preset().gather);
    let f = a.render(&|_| {}, &AtomicBool::new(false)).unwrap();
    assert!(
        f.notes
            .iter()
            .any(|n| n.contains("auto chose the path tracer")),
        "{:?}",
        f.notes
    );
    let pt = luminance(path_trace(&glossy, 1024, 5).rgb.mean()) as f64;
    let m = luminance(f.rgb.mean()) as f64;
    assert!((m - pt).abs() < 0.02 * pt, "auto {m} vs path {pt}");

    let diffuse = load_at("scenes/cbox/cbox.xml", 64, 64);
    let b = Session::prepare(&diffuse, auto(Quality::Preview)).unwrap();
    assert!(b.many_light().is_some());
    let f = b.render(&|_| {}, &AtomicBool::new(false)).unwrap();
    assert!(f.notes.is_empty(), "{:?}", f.notes);

    // an expert's samples per pixel choose the method: no pilot
    let given = Settings {
        spp: Some(2),
        ..auto(Quality::Preview)
    };
    assert!(Session::prepare(&glossy, given)
        .unwrap()
        .many_light()
        .is_some());

    render_within(&glossy, 3.0);
}

/// A budget too short for the first many-light pass (a quarter of the level's) is path
/// traced, with a note, and ends on time: the interior's cuts are large (its first `good`
/// pass takes seconds even at 160×120), the path tracer's passes as small as need be.
#[test]
fn a_budget_too_short_for_a_many_light_pass_is_path_traced() {
    let s = load_at("scenes/interior/interior.xml", 160, 120);
    let f = render_within(&s, 2.0);
    assert!(
        f.notes.iter().any(|n| n.contains("auto path traced")),
        "{:?}",
        f.notes
    );
    assert!(f.spp > 1);
}

/// Where hundreds of lamps light a room, the pilot measures direct light from the emitters
/// (the light tree samples them) against virtual lights (each gather point's cut refines
/// into the many lamps near it) and takes the emitters; on the 1024-emitter box, whose
/// tiny ceiling lights cuts group well, it keeps virtual lights. The choice is pinned.
#[test]
fn a_pilot_takes_direct_light_from_many_lamps_from_the_emitters() {
    let hall = manylights::scene::load(&lamp_room("pilot", 300, 96), &Default::default()).unwrap();
    let cbox = load_at("scenes/cbox/cbox-manylights.xml", 96, 72);
    for (s, want) in [
        (&hall, manylights::vpl::generate::DirectMode::Emitters),
        (&cbox, manylights::vpl::generate::DirectMode::Vpl),
    ] {
        let a = Session::prepare(s, auto(Quality::Preview)).unwrap();
        eprintln!("{:?}: {:?}", want, a.notes());
        let m = a.many_light().expect("the many-light pipeline");
        assert_eq!(m.lights.direct, want, "{:?}", a.notes());
        let pinned = a.pinned();
        assert_eq!(pinned.direct, Some(want));
        // pinned, the same method without a pilot
        let b = Session::prepare(s, pinned).unwrap();
        assert_eq!(b.many_light().unwrap().lights.direct, want);
        assert!(b.notes().is_empty(), "{:?}", b.notes());
    }
    // by name: `direct` fixes auto's choice; it is not a setting of the other methods'
    let o = Options {
        direct: Some("emitters".into()),
        ..Default::default()
    };
    let st = o.settings(&hall).unwrap();
    assert_eq!(
        st.direct,
        Some(manylights::vpl::generate::DirectMode::Emitters)
    );
    let bad = Settings {
        direct: st.direct,
        ..Settings::new(Method::Path)
    };
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("direct"), "{e}");
}
