//! pbrt-v4 features: `loopsubdiv` through the loader, `power` / `illuminance`
//! normalisation of point, spot, area and distant lights as pbrt-v4 defines it, and an
//! unknown light type named with file:line (goniometric and projection lights:
//! `profiled_lights.rs`).

use manylights::geometry::LightId;
use manylights::light::Light;
use manylights::scene::{self, LoadOptions, Scene};
use std::f32::consts::PI;
use std::path::PathBuf;

fn tmp(name: &str, data: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ml-pbrt-feat-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join(name);
    std::fs::write(&p, data).unwrap();
    p
}

fn load(name: &str, body: &str) -> Scene {
    let src = format!(
        "LookAt 0 0 5 0 0 0 0 1 0\nCamera \"perspective\" \"float fov\" 40\nWorldBegin\n{body}"
    );
    scene::load(&tmp(name, &src), &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

fn close(a: f32, b: f32, rel: f32) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-6)
}

const TETRA: &str = "\"point3 P\" [1 1 1  1 -1 -1  -1 1 -1  -1 -1 1] \"integer indices\" [0 1 2  0 3 1  0 2 3  1 3 2]";

#[test]
fn loopsubdiv_subdivides_the_control_mesh() {
    for levels in [0, 1, 2, 3] {
        let s = load(
            "loop.pbrt",
            &format!("Shape \"loopsubdiv\" \"integer levels\" {levels} {TETRA}\n"),
        );
        assert_eq!(s.stats.triangles, 4 * 4usize.pow(levels), "levels {levels}");
        assert!(s.warnings.iter().all(|w| !w.message.contains("loopsubdiv")));
        assert_eq!(
            s.geometry.meshes[0].normals.len(),
            s.geometry.meshes[0].positions.len()
        );
    }
    // default: 3 levels
    let s = load("loop3.pbrt", &format!("Shape \"loopsubdiv\" {TETRA}\n"));
    assert_eq!(s.stats.triangles, 4 * 64);
    // the limit surface lies inside the control tetrahedron, off its vertices
    let far = s.geometry.meshes[0]
        .positions
        .iter()
        .map(|p| p.length())
        .fold(0.0f32, f32::max);
    assert!(far < 3f32.sqrt() * 0.8, "{far}");
    // negative levels: an error naming file and line
    let src = format!("WorldBegin\nShape \"loopsubdiv\"\n \"integer levels\" -1 {TETRA}\n");
    let e = scene::load(&tmp("neg.pbrt", &src), &LoadOptions::default())
        .err()
        .expect("loads")
        .to_string();
    assert!(e.contains("neg.pbrt:3") && e.contains("levels"), "{e}");
    // huge levels are lowered (to at most 4 Mi triangles), with a warning
    let src = format!("WorldBegin\nShape \"loopsubdiv\" \"integer levels\" 40 {TETRA}\n");
    let d = scene::load_desc(&tmp("big.pbrt", &src), &LoadOptions::default()).unwrap();
    assert!(d.shapes[0].mesh.indices.len() <= 1 << 22);
    assert!(d.warnings.iter().any(|w| w.message.contains("lowered")));
}

fn light_power(s: &Scene, pred: impl Fn(&Light) -> bool) -> f32 {
    (0..s.lights.len())
        .filter(|&i| pred(&s.lights.lights[i]))
        .map(|i| s.lights.power(LightId(i as u32)).x)
        .sum()
}

#[test]
fn point_and_spot_power_as_pbrt_v4() {
    // pbrt-v4: I × scale × power / k_e, k_e = 4π for a point light; the RGB's own
    // magnitude is kept (pbrt divides by the illuminant's photometric value only)
    let s = load(
        "pp.pbrt",
        "LightSource \"point\" \"rgb I\" [2 2 2] \"float power\" 100 \"float scale\" 0.5\nShape \"sphere\" \"float radius\" 0.1\n",
    );
    let Light::Point { intensity, .. } = s.lights.lights.last().unwrap() else {
        panic!()
    };
    assert!(
        close(intensity.x, 2.0 * 0.5 * 100.0 / (4.0 * PI), 1e-5),
        "{intensity}"
    );
    assert!(s.warnings.iter().all(|w| !w.message.contains("power")));
    // spot: k_e = 2π((1 − cos(cone − delta)) + (cos(cone − delta) − cos cone)/2): with
    // I = 1 its power is exactly the given one
    let s = load(
        "sp.pbrt",
        "LightSource \"spot\" \"rgb I\" [1 1 1] \"float power\" 50 \"float coneangle\" 40 \"float conedeltaangle\" 10\nShape \"sphere\" \"float radius\" 0.1\n",
    );
    let p = light_power(&s, |l| matches!(l, Light::Spot { .. }));
    assert!(close(p, 50.0, 1e-4), "{p}");
    // without power: the plain values
    let s = load(
        "p0.pbrt",
        "LightSource \"point\" \"rgb I\" [3 3 3]\nShape \"sphere\" \"float radius\" 0.1\n",
    );
    let Light::Point { intensity, .. } = s.lights.lights.last().unwrap() else {
        panic!()
    };
    assert_eq!(intensity.x, 3.0);
}

#[test]
fn area_power_per_pbrt_shape() {
    let is_area = |l: &Light| matches!(l, Light::Triangle { .. });
    // pbrt makes one light per triangle of a mesh: two equal triangles of a 2×2 quad,
    // each emitting the power (L = power / (π · 2))
    let quad = "Shape \"trianglemesh\" \"point3 P\" [-1 -1 0 1 -1 0 1 1 0 -1 1 0] \"integer indices\" [0 1 2 0 2 3]\n";
    let s = load(
        "aq.pbrt",
        &format!("AttributeBegin\nAreaLightSource \"diffuse\" \"rgb L\" [1 1 1] \"float power\" 10\n{quad}AttributeEnd\n"),
    );
    let p = light_power(&s, is_area);
    assert!(close(p, 2.0 * 10.0, 1e-4), "{p}");
    assert_eq!(s.geometry.meshes.len(), 1, "equal areas stay one mesh");
    // two-sided halves the radiance; scale multiplies
    let s = load(
        "aq2.pbrt",
        &format!("AttributeBegin\nAreaLightSource \"diffuse\" \"rgb L\" [1 1 1] \"float power\" 10 \"bool twosided\" true \"float scale\" 3\n{quad}AttributeEnd\n"),
    );
    let p = light_power(&s, is_area);
    assert!(close(p, 3.0 * 2.0 * 10.0, 1e-4), "{p}");
    // unequal triangles: each still emits the power (the mesh is split per triangle)
    let s = load(
        "au.pbrt",
        "AttributeBegin\nAreaLightSource \"diffuse\" \"rgb L\" [1 1 1] \"float power\" 7\nShape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0 3 0 0 0 3 0] \"integer indices\" [0 1 2 1 3 4]\nAttributeEnd\n",
    );
    for i in 0..2 {
        let pi = s.lights.power(LightId(i)).x;
        assert!(close(pi, 7.0, 1e-4), "triangle {i}: {pi}");
    }
    // a quadric is one pbrt shape: L = power / (π · 4πr²) over the analytic area, and a
    // sphere is one light with exactly that power
    let s = load(
        "as.pbrt",
        "AttributeBegin\nAreaLightSource \"diffuse\" \"rgb L\" [1 1 1] \"float power\" 5\nShape \"sphere\" \"float radius\" 0.5\nAttributeEnd\n",
    );
    assert_eq!(s.lights.len(), 1);
    let p = light_power(&s, |l| matches!(l, Light::Sphere { .. }));
    assert!(close(p, 5.0, 1e-4), "{p}");
}

#[test]
fn distant_illuminance_and_unsupported_lights_named() {
    let s = load(
        "d.pbrt",
        "LightSource \"distant\" \"rgb L\" [0.5 0.5 0.5] \"float illuminance\" 8 \"point3 from\" [0 1 0] \"point3 to\" [0 0 0]\nShape \"sphere\" \"float radius\" 0.1\n",
    );
    let Light::Directional { irradiance, .. } = s.lights.lights.last().unwrap() else {
        panic!()
    };
    assert!(close(irradiance.x, 4.0, 1e-6), "{irradiance}");
    let src = "WorldBegin\nLightSource \"laser\" \"string filename\" \"g.exr\"\nLightSource \"portal\" \"float power\" 3\nShape \"sphere\"\n";
    let d = scene::load_desc(&tmp("gp.pbrt", src), &LoadOptions::default()).unwrap();
    let w: Vec<String> = d.warnings.iter().map(|w| w.to_string()).collect();
    assert!(
        w.iter()
            .any(|w| w.contains("gp.pbrt:2") && w.contains("laser")),
        "{w:?}"
    );
    assert!(
        w.iter()
            .any(|w| w.contains("gp.pbrt:3") && w.contains("portal")),
        "{w:?}"
    );
}

#[test]
fn shape_alpha_is_a_stochastic_cut_out() {
    use glam::Vec3;
    use manylights::geometry::Ray;
    let quad = |alpha: &str| {
        format!("Shape \"trianglemesh\" {alpha} \"point3 P\" [-1 -1 0 1 -1 0 1 1 0 -1 1 0] \"integer indices\" [0 1 2 0 2 3]\n")
    };
    let hits = |s: &Scene| {
        let mut n = 0;
        for i in 0..10_000 {
            let (x, y) = (
                (i % 100) as f32 / 100.0 * 1.8 - 0.9,
                (i / 100) as f32 / 100.0 * 1.8 - 0.9,
            );
            let r = Ray::new(Vec3::new(x, y, 5.0), Vec3::NEG_Z, f32::INFINITY);
            let h = s.intersect(&r).is_some();
            assert_eq!(h, s.occluded(&r), "camera and shadow rays agree");
            n += h as usize;
        }
        n as f64 / 10_000.0
    };
    let s = load("a1.pbrt", &quad("\"float alpha\" 1"));
    assert_eq!(s.stats.alpha_tested_meshes, 0);
    assert_eq!(hits(&s), 1.0);
    let s = load("a0.pbrt", &quad("\"float alpha\" 0"));
    assert_eq!(s.stats.alpha_tested_meshes, 1);
    assert_eq!(hits(&s), 0.0);
    let s = load("aq.pbrt", &quad("\"float alpha\" 0.25"));
    let f = hits(&s);
    assert!((f - 0.25).abs() < 0.02, "{f}");
    assert!(s.warnings.iter().all(|w| !w.message.contains("alpha")));
    // a texture that does not exist: an error naming file and line
    let src = format!("WorldBegin\n{}", quad("\"texture alpha\" \"nope\""));
    let e = scene::load(&tmp("anope.pbrt", &src), &LoadOptions::default())
        .err()
        .expect("loads")
        .to_string();
    assert!(e.contains("anope.pbrt:2") && e.contains("nope"), "{e}");
}

/// pbrt's independent sampler is ours, its low-discrepancy ones are rendered with our
/// Sobol, and an unknown one gets a warning with file:line.
#[test]
fn sampler_names_map_to_ours() {
    use manylights::sampling::SamplerKind;
    for (name, want, warns) in [
        ("independent", Some(SamplerKind::Independent), false),
        ("zsobol", Some(SamplerKind::Sobol), false),
        ("pmj02bn", Some(SamplerKind::Sobol), false),
        ("lattice", None, true),
    ] {
        let src = format!(
            "Sampler \"{name}\" \"integer pixelsamples\" 4\nWorldBegin\nShape \"sphere\"\n"
        );
        let d =
            scene::load_desc(&tmp(&format!("{name}.pbrt"), &src), &LoadOptions::default()).unwrap();
        assert_eq!(d.integrator.sampler, want, "{name}");
        let named = d
            .warnings
            .iter()
            .any(|w| w.to_string().contains(&format!("{name}.pbrt:1")));
        assert_eq!(named, warns, "{name}: {:?}", d.warnings);
    }
}
