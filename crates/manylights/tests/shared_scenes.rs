//! The third-party scenes of the developers' set (`../shared/scenes`, too large to bundle:
//! 34 MB for the staircase) load with what their files hold and render. A clone without
//! that folder skips these tests, saying so; the scenes' sources are in
//! `../shared/scenes/PROVENANCE.md` (the staircase: Benedikt Bitterli's "The Wooden
//! Staircase", Mitsuba 0.6; the bunny: the Stanford 3D Scanning Repository).

mod common;
use common::*;
use manylights::scene::{self, Scene};
use std::path::PathBuf;

fn shared(rel: &str) -> Option<PathBuf> {
    let p = repo().join("../shared/scenes").join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!(
            "skipped: {} is not here (see the module notes)",
            p.display()
        );
        None
    }
}

/// Triangles the OBJ files' faces make (a polygon of n vertices: n − 2).
fn obj_triangles(dir: &std::path::Path) -> usize {
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "obj") {
            let text = std::fs::read_to_string(&p).unwrap();
            n += text
                .lines()
                .filter(|l| l.starts_with("f "))
                .map(|l| l.split_whitespace().count() - 3)
                .sum::<usize>();
        }
    }
    n
}

fn degenerate_dropped(s: &Scene) -> usize {
    s.warnings
        .iter()
        .filter_map(|w| {
            let m = &w.message;
            let k = m.find(" degenerate triangles")?;
            m[..k].rsplit(' ').next()?.parse::<usize>().ok()
        })
        .sum()
}

fn renders(s: &Scene) {
    let r = path_trace(s, 2, 1);
    assert_eq!(r.rgb.count_non_finite(), 0);
    let mean = r.rgb.mean();
    assert!(mean.max_element() > 0.0, "black image: {mean}");
}

#[test]
fn staircase_mitsuba_0_6_loads_what_its_files_hold_and_renders() {
    let Some(p) = shared("staircase-bitterli-mitsuba06/scene.xml") else {
        return;
    };
    let mut d = scene::load_desc(&p, &Default::default()).unwrap();
    // its camera at a tenth of the resolution, for the render below
    d.film.width = 36;
    d.film.height = 64;
    let s = scene::build::build(d).unwrap();
    // every face of the 774 OBJ files and the emitter's rectangle (two triangles), less the
    // degenerate ones (named in warnings)
    let want = obj_triangles(&p.parent().unwrap().join("models")) + 2;
    assert_eq!(s.stats.triangles + degenerate_dropped(&s), want);
    // one rectangle emitter (two triangles), the only light
    assert_eq!(s.stats.lights_by_type, vec![("area".to_string(), 2)]);
    // its BSDF types (0.6 names and camelCase parameters upgraded)
    let types: Vec<&str> = s
        .stats
        .materials_by_type
        .iter()
        .map(|(t, _)| t.as_str())
        .collect();
    for t in [
        "conductor",
        "dielectric",
        "diffuse",
        "roughconductor",
        "roughplastic",
    ] {
        assert!(types.contains(&t), "no {t} among {types:?}");
    }
    // nothing unknown was silently read: the warnings are the sppm integrator, the unused
    // scene-level bumpmap and degenerate triangles
    for w in &s.warnings {
        let m = &w.message;
        assert!(
            m.contains("degenerate") || m.contains("sppm") || m.contains("never used"),
            "unexpected warning: {w}"
        );
    }
    renders(&s);
}

#[test]
fn stanford_bunny_ply_loads_what_its_files_hold_and_renders() {
    for (file, faces) in [("bun_zipper.ply", 69_451), ("bun_zipper_res4.ply", 948)] {
        let Some(p) = shared(&format!("stanford-bunny/{file}")) else {
            return;
        };
        // the header's face count
        let head = std::fs::read_to_string(&p).unwrap();
        let n: usize = head
            .lines()
            .find_map(|l| l.strip_prefix("element face "))
            .and_then(|x| x.trim().parse().ok())
            .unwrap();
        assert_eq!(n, faces);
        let mut d = scene::load_desc(&p, &Default::default()).unwrap();
        d.film.width = 32;
        d.film.height = 24;
        let s = scene::build::build(d).unwrap();
        assert_eq!(s.stats.triangles + degenerate_dropped(&s), faces, "{file}");
        // no camera, no light in a PLY: a framing camera and the announced white sky
        assert_eq!(s.stats.lights_by_type, vec![("constant".to_string(), 1)]);
        renders(&s);
    }
}
