//! The render session, the one way anything renders: settings resolved against the scene,
//! progress, cancellation, time budgets, the film's planes, and the errors it gives
//! instead of a black or torn image.

mod common;
use common::*;
use manylights::manylight::{LightOptions, ManyLightOptions, SolverOptions};
use manylights::session::{Method, Options, Progress, Session, SessionError, Settings};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;

fn ml(solver: SolverOptions, vpls: usize) -> Method {
    Method::ManyLight(ManyLightOptions {
        lights: LightOptions {
            vpls,
            ..Default::default()
        },
        solver,
    })
}

/// A resolution given to the session renders what loading the scene at that size renders,
/// bit for bit (the camera keeps the scene's field of view along its axis).
#[test]
fn resolution_override_equals_loading_at_that_size() {
    let s = load("scenes/cbox/cbox.xml");
    let small = load_at("scenes/cbox/cbox.xml", 40, 24);
    let a = render(
        &s,
        Settings {
            resolution: Some((40, 24)),
            ..Settings::new(Method::Path)
        },
        2,
        3,
    )
    .0;
    let b = path_trace(&small, 2, 3);
    assert_eq!((a.rgb.width, a.rgb.height), (40, 24));
    assert!(a.rgb.pixels == b.rgb.pixels);
}

/// Progress arrives for every tile, never goes back or past its total, and carries an
/// ETA once work is done; the film names its planes and says how it was made.
#[test]
fn progress_is_monotonic_and_the_film_describes_itself() {
    let s = load_at("scenes/cbox/cbox.xml", 48, 40);
    let settings = Settings {
        spp: Some(1),
        ..Settings::new(ml(SolverOptions::Brute, 500))
    };
    let mut settings = settings;
    if let Method::ManyLight(m) = &mut settings.method {
        m.lights.passes = 3;
    }
    let session = Session::prepare(&s, settings).unwrap();
    let seen = Mutex::new(Vec::<Progress>::new());
    let film = session
        .render(&|p| seen.lock().unwrap().push(*p), &AtomicBool::new(false))
        .unwrap();
    let seen = seen.into_inner().unwrap();
    // 48×40 in 16-pixel tiles: 3 × 3 tiles per pass, 3 passes
    assert_eq!(seen.len(), 27, "{} progress calls", seen.len());
    let mut done = 0;
    for p in &seen {
        assert!(p.done >= done && p.done <= p.total, "{p:?}");
        assert_eq!(p.passes, Some(3));
        assert!(p.eta.is_some_and(|e| e >= 0.0));
        done = p.done;
    }
    assert_eq!(seen.last().unwrap().done, seen.last().unwrap().total);
    assert_eq!(film.passes, 3);
    assert_eq!(film.plane_names(), ["rgb", "error.Y", "cut.Y"]);
    assert!(film.aov("error.Y").unwrap().iter().any(|&e| e > 0.0));
    assert_eq!(film.meta("integrator"), Some("ir"));
    assert_eq!(film.meta("passes"), Some("3"));
    assert!(!film.cancelled);
}

/// A raised cancel flag stops the render between tiles: the film says so, and what it
/// holds is whole — the passes that completed, or the first pass's finished tiles.
#[test]
fn cancel_stops_between_tiles_and_keeps_completed_passes() {
    let s = load_at("scenes/cbox/cbox.xml", 64, 64);
    // cancelled before anything starts: every tile skipped, the film marked
    let cancel = AtomicBool::new(true);
    let f = Session::prepare(&s, Settings::new(Method::Path))
        .unwrap()
        .render(&|_| {}, &cancel)
        .unwrap();
    assert!(f.cancelled && f.passes == 0);
    // cancelled in the third pass of four: the film is the mean of the two before it
    let mut settings = Settings {
        spp: Some(1),
        ..Settings::new(ml(SolverOptions::Brute, 300))
    };
    if let Method::ManyLight(m) = &mut settings.method {
        m.lights.passes = 4;
    }
    let session = Session::prepare(&s, settings.clone()).unwrap();
    let cancel = AtomicBool::new(false);
    let calls = AtomicU64::new(0);
    let f = session
        .render(
            &|p| {
                calls.fetch_add(1, Ordering::Relaxed);
                if p.pass == 2 {
                    cancel.store(true, Ordering::Relaxed);
                }
            },
            &cancel,
        )
        .unwrap();
    assert!(f.cancelled);
    assert_eq!(f.passes, 2);
    if let Method::ManyLight(m) = &mut settings.method {
        m.lights.passes = 2;
    }
    let two = Session::prepare(&s, settings)
        .unwrap()
        .render(&|_| {}, &AtomicBool::new(false))
        .unwrap();
    // (the sample layout of the emission estimate follows the passes planned)
    let c = manylights::image::compare(&f.rgb, &two.rgb).unwrap();
    assert!(c.rel_mse < 1e-3, "{}", c.rel_mse);
    assert!(f.rgb.count_non_finite() == 0);
}

/// With a time budget the session renders passes until it is spent: at least one, and
/// it does not start a pass it predicts would overrun.
#[test]
fn a_time_budget_renders_passes_until_it_is_spent() {
    let s = load_at("scenes/cbox/cbox.xml", 32, 32);
    let settings = Settings {
        spp: Some(1),
        time: Some(1.5),
        ..Settings::new(Method::Path)
    };
    let f = Session::prepare(&s, settings)
        .unwrap()
        .render(&|_| {}, &AtomicBool::new(false))
        .unwrap();
    assert!(f.passes > 1, "{} passes", f.passes);
    assert!(f.seconds < 1.5 * 1.5, "{} s", f.seconds);
    assert_eq!(f.spp, f.passes);
    assert!(f.aov("error.Y").is_some());
    // a budget too short for one pass still renders one
    let f = Session::prepare(
        &s,
        Settings {
            spp: Some(64),
            time: Some(1e-6),
            ..Settings::new(Method::Path)
        },
    )
    .unwrap()
    .render(&|_| {}, &AtomicBool::new(false))
    .unwrap();
    assert_eq!(f.passes, 1);
}

/// A many-light method on a scene whose emitters give no light is an error naming the
/// method, not a black image; so is a settings error, before anything renders.
#[test]
fn a_session_refuses_what_cannot_render() {
    let s = dark_scene("session");
    for solver in [
        SolverOptions::Brute,
        SolverOptions::Mdlc(Default::default()),
    ] {
        let e = Session::prepare(&s, Settings::new(ml(solver, 100)))
            .err()
            .expect("refused");
        assert!(matches!(e, SessionError::NoLights { .. }), "{e}");
        assert!(e.to_string().contains("no emitters"), "{e}");
    }
    // the path tracer renders it (black, with the loader's warning)
    let f = path_trace(&s, 1, 0);
    assert!(f.rgb.pixels.iter().all(|p| *p == glam::Vec3::ZERO));
    // settings errors come before the render and name the option
    let bad = Settings {
        spp: Some(0),
        ..Settings::new(Method::Path)
    };
    let e = Session::prepare(&s, bad)
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("spp 0"), "{e}");
    let e = Options {
        integrator: Some("mdlc".into()),
        reconstruct: true,
        ..Default::default()
    }
    .settings(&s)
    .unwrap_err();
    assert!(matches!(
        e,
        manylights::session::SettingsError::NotFor {
            option: "reconstruct",
            ..
        }
    ));
}

/// Every integrator renders through the session and gives a finite image of the right
/// size with the planes its kind writes.
#[test]
fn every_integrator_renders_through_the_session() {
    let s = load_at("scenes/cbox/cbox.xml", 24, 16);
    for &name in manylights::session::INTEGRATORS {
        let many = !matches!(name, "path" | "direct");
        let expert = manylights::session::MANY_LIGHT_INTEGRATORS.contains(&name);
        let o = Options {
            integrator: Some(name.into()),
            spp: Some(2),
            vpls: expert.then_some(1000),
            rows: matches!(name, "mrcs" | "lightslice" | "visclust").then_some(32),
            columns: matches!(name, "mrcs" | "lightslice" | "visclust" | "kmeans-vis")
                .then_some(64),
            ..Default::default()
        };
        let st = o.settings(&s).unwrap();
        let f = Session::prepare(&s, st)
            .unwrap()
            .render(&|_| {}, &AtomicBool::new(false))
            .unwrap();
        assert_eq!((f.rgb.width, f.rgb.height), (24, 16), "{name}");
        assert_eq!(f.rgb.count_non_finite(), 0, "{name}");
        assert!(f.rgb.mean().max_element() > 0.0, "{name}: black");
        assert_eq!(f.aov("cut.Y").is_some(), many, "{name}");
        let label = if name == "auto" { "auto (good)" } else { name };
        assert_eq!(f.meta("integrator"), Some(label), "{name}");
    }
}

/// Passes rendered one by one, in any order, and merged make the image a whole render
/// makes, bit for bit, planes and all (a distributed render's promise); what is not a
/// complete set of passes is refused.
#[test]
fn passes_rendered_apart_and_merged_equal_the_whole_render() {
    let s = load("scenes/cbox/cbox.xml");
    let none = |_: &Progress| {};
    let go = AtomicBool::new(false);
    let cases = [
        (
            "path",
            Options {
                integrator: Some("path".into()),
                spp: Some(2),
                passes: Some(3),
                ..Default::default()
            },
        ),
        (
            "mdlc",
            Options {
                integrator: Some("mdlc".into()),
                vpls: Some(1500),
                spp: Some(1),
                passes: Some(3),
                compensate: true,
                ..Default::default()
            },
        ),
        (
            "auto good",
            Options {
                quality: Some("good".into()),
                ..Default::default()
            },
        ),
    ];
    for (name, mut o) in cases {
        o.resolution = Some((24, 16));
        o.seed = Some(5);
        let session = Session::prepare(&s, o.settings(&s).unwrap()).unwrap();
        let passes = session.planned_passes().unwrap();
        assert!(passes >= 2, "{name}: {passes} passes");
        let whole = session.render(&none, &go).unwrap();
        let parts: Vec<_> = (0..passes)
            .rev()
            .map(|k| session.render_pass(k, &none, &go).unwrap())
            .collect();
        let (merged, _) = session.merge(parts, 1.0).unwrap();
        assert!(
            merged.rgb.pixels == whole.rgb.pixels,
            "{name}: images differ"
        );
        assert_eq!(merged.aovs, whole.aovs, "{name}: planes differ");
        assert_eq!(
            (merged.spp, merged.passes),
            (whole.spp, whole.passes),
            "{name}"
        );
        assert_eq!(merged.predicted_rel_mse, whole.predicted_rel_mse, "{name}");
        // a missing or repeated pass, or one that does not exist
        let one = vec![session.render_pass(0, &none, &go).unwrap()];
        assert!(matches!(
            session.merge(one, 1.0),
            Err(SessionError::Passes { .. })
        ));
        assert!(matches!(
            session.render_pass(passes, &none, &go),
            Err(SessionError::Pass { .. })
        ));
    }
    // the path tracer's passes are its samples in sets: as many in all, other sequences
    let o = Options {
        integrator: Some("path".into()),
        spp: Some(2),
        passes: Some(3),
        resolution: Some((24, 16)),
        ..Default::default()
    };
    let film = Session::prepare(&s, o.settings(&s).unwrap())
        .unwrap()
        .render(&none, &go)
        .unwrap();
    assert_eq!((film.spp, film.passes), (6, 3));
    // a time budget has no planned passes
    let timed = Options {
        integrator: Some("path".into()),
        time: Some(1.0),
        ..Default::default()
    };
    let session = Session::prepare(&s, timed.settings(&s).unwrap()).unwrap();
    assert_eq!(session.planned_passes(), None);
    assert!(matches!(
        session.render_pass(0, &none, &go),
        Err(SessionError::Budget)
    ));
    let zero = Options {
        integrator: Some("path".into()),
        passes: Some(0),
        ..Default::default()
    };
    assert!(zero.settings(&s).is_err());
    let wrong = Options {
        quality: Some("good".into()),
        passes: Some(2),
        ..Default::default()
    };
    assert!(
        wrong.settings(&s).is_err(),
        "auto's passes are its preset's"
    );
}
