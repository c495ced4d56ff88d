//! IES photometric fixtures (LM-63): Mitsuba `point`/`spot` and pbrt-v4 `goniometric`
//! lights reading `.ies` files shine as the files say, in the frame the docs give; a
//! uniform file is a point light; instant radiosity agrees with the path tracer; bad
//! fixtures are errors or warnings naming the file.

mod common;
use common::ies::*;
use common::*;
use glam::Vec3;
use manylights::image::compare;
use manylights::light::Light;
use manylights::scene;

/// World direction of type C angles (degrees) for a fixture whose local x, y, z are given.
fn world_dir(axes: [Vec3; 3], h: f32, v: f32) -> Vec3 {
    let (h, v) = (h.to_radians(), v.to_radians());
    axes[0] * (v.sin() * h.cos()) - axes[1] * (v.sin() * h.sin()) + axes[2] * v.cos()
}

#[test]
fn fixtures_shine_as_their_files_say() {
    // (directions on the files' planes: between planes the file's own linear
    // interpolation, not the model, is the truth)
    let s = scene::load(&room("conv", 16, 16, DEFAULT_LIGHTS), &Default::default()).unwrap();
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    let ies: Vec<usize> = (0..s.lights.len())
        .filter(|&i| s.lights.lights[i].type_name() == "ies")
        .collect();
    assert_eq!(ies.len(), 2);
    let id = |k: usize| manylights::geometry::LightId(ies[k] as u32);
    // the downlight: lookat down −y with up +z makes local x = +x, y = +z, z = −y
    let origin = Vec3::new(0.2, 1.8, 0.0);
    let axes = [Vec3::X, Vec3::Z, -Vec3::Y];
    for (h, v) in [
        (0.0, 0.0),
        (0.0, 30.0),
        (90.0, 30.0),
        (45.0, 50.0),
        (135.0, 60.0),
        (225.0, 20.0),
        (315.0, 45.0),
        (270.0, 35.0),
    ] {
        let d = 0.7;
        let p = origin + world_dir(axes, h, v) * d;
        let want = model(DOWN_PEAK, down_falloff, h, v) / (d * d);
        let got = li_at(&s, id(0), p);
        assert!(
            close(got, Vec3::splat(want), 0.04),
            "downlight at H {h}° V {v}°: {got} vs {want}"
        );
    }
    assert_eq!(li_at(&s, id(0), origin + Vec3::Y * 0.1), Vec3::ZERO);
    // handedness: an asymmetric file on the same lookat puts its 90° plane along −y of
    // the light's frame, world −z here (a mirror would light +z instead)
    let asym = r#"<emitter type="point"><string name="filename" value="asym.ies"/>
  <transform name="to_world"><lookat origin="0.2, 1.8, 0" target="0.2, 0, 0" up="0, 0, 1"/></transform></emitter>"#;
    let a = scene::load(&room("asym", 8, 8, asym), &Default::default()).unwrap();
    let (aid, _) = find_light(&a, "ies");
    for (h, v) in [(90.0, 40.0), (270.0, 40.0), (45.0, 30.0), (180.0, 60.0)] {
        let got = li_at(&a, aid, origin + world_dir(axes, h, v));
        let want = asym_model(h, v);
        assert!(
            close(got, Vec3::splat(want), 0.04),
            "asym at H {h}° V {v}°: {got} vs {want}"
        );
    }
    let towards = |d: Vec3| {
        li_at(
            &a,
            aid,
            origin + (Vec3::new(0.0, -1.0, 0.0) + d).normalize(),
        )
        .x
    };
    assert!(
        towards(-Vec3::Z) > 2.0 * towards(Vec3::Z),
        "the 90° plane lies towards −z"
    );
    // the washer: its beam along the lookat, intensity × rgb, nothing past 35°
    let Light::Profiled { p: o, frame, .. } = &s.lights.lights[ies[1]] else {
        unreachable!()
    };
    let axis = (Vec3::new(-0.3, 0.8, -1.0) - Vec3::new(-0.8, 1.9, 0.8)).normalize();
    assert!((frame.n - axis).length() < 1e-5);
    let axes = [frame.s, frame.t, frame.n];
    for (h, v) in [(0.0, 15.0), (90.0, 15.0), (225.0, 20.0)] {
        let want = model(WASHER_PEAK, washer_falloff, h, v);
        let got = li_at(&s, id(1), *o + world_dir(axes, h, v));
        assert!(
            close(got, Vec3::new(1.0, 0.8, 0.6) * want, 0.04),
            "washer at H {h}° V {v}°: {got} vs {want}"
        );
    }
    assert_eq!(
        li_at(&s, id(1), *o + world_dir(axes, 30.0, 40.0)),
        Vec3::ZERO
    );
}

#[test]
fn a_uniform_file_is_a_point_light() {
    let dir = room("uniform", 8, 8, "").parent().unwrap().to_path_buf();
    std::fs::write(
        dir.join("flat.ies"),
        "IESNA:LM-63-2002\nTILT=NONE\n1 -1 2.5 3 1 1 2 0 0 0\n1 1 0\n0 90 180\n0\n40 40 40\n",
    )
    .unwrap();
    let ies = r#"<emitter type="point"><string name="filename" value="flat.ies"/><point name="position" x="0.1" y="1.5" z="0.2"/></emitter>"#;
    let point = r#"<emitter type="point"><rgb name="intensity" value="100"/><point name="position" x="0.1" y="1.5" z="0.2"/></emitter>"#;
    let a = scene::load(&room("uniform", 24, 64, ies), &Default::default()).unwrap();
    let b = scene::load(&room("uniform-p", 24, 64, point), &Default::default()).unwrap();
    let (fa, fb) = (path_trace(&a, 64, 3), path_trace(&b, 64, 3));
    let c = compare(&fa.rgb, &fb.rgb).unwrap();
    eprintln!(
        "uniform IES vs point: {:?}, relMSE {:.2e}",
        c.mean_ratio, c.rel_mse
    );
    for m in c.mean_ratio {
        assert!((m - 1.0).abs() < 0.01, "{:?}", c.mean_ratio);
    }
}

#[test]
fn pbrt_goniometric_lights_read_ies_files() {
    let dir = std::env::temp_dir().join(format!("ml-ies-pbrt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("down.ies"), downlight()).unwrap();
    std::fs::write(dir.join("asym.ies"), asym()).unwrap();
    let text = r#"LookAt 0 1 3  0 1 0  0 1 0
Camera "perspective" "float fov" 60
Film "rgb" "integer xresolution" 8 "integer yresolution" 8
WorldBegin
AttributeBegin
  Translate 0 2 0
  LightSource "goniometric" "string filename" "down.ies" "rgb I" [1 1 1] "float power" 100
AttributeEnd
AttributeBegin
  Translate 0 1 0
  LightSource "goniometric" "string filename" "asym.ies"
AttributeEnd
Material "diffuse"
Shape "bilinearmesh" "point3 P" [-1 0 -1  1 0 -1  -1 0 1  1 0 1]
"#;
    std::fs::write(dir.join("s.pbrt"), text).unwrap();
    let s = scene::load(&dir.join("s.pbrt"), &Default::default()).unwrap();
    let (id, l) = find_light(&s, "ies");
    // `power` sets the flux; the nadir hangs along −y, 0° along +x, 90° along −z
    let _ = l;
    let phi = manylights::math::mean(s.lights.power(id));
    assert!((phi - 100.0).abs() < 0.1, "power {phi}");
    let axes = [Vec3::X, Vec3::Z, -Vec3::Y];
    let scale = 100.0 / mean_integral();
    for (h, v) in [(0.0, 0.0), (0.0, 45.0), (90.0, 45.0), (225.0, 30.0)] {
        let p = Vec3::new(0.0, 2.0, 0.0) + world_dir(axes, h, v);
        let want = model(DOWN_PEAK, down_falloff, h, v) * scale;
        let got = li_at(&s, id, p);
        assert!(
            close(got, Vec3::splat(want), 0.04),
            "H {h}° V {v}°: {got} vs {want}"
        );
    }
    // handedness: the 90° plane along −z
    let aid = manylights::geometry::LightId(id.0 + 1);
    assert_eq!(s.lights.lights[aid.0 as usize].type_name(), "ies");
    for (h, v) in [(90.0, 40.0), (270.0, 40.0), (135.0, 30.0)] {
        let got = li_at(&s, aid, Vec3::new(0.0, 1.0, 0.0) + world_dir(axes, h, v));
        let want = asym_model(h, v);
        assert!(
            close(got, Vec3::splat(want), 0.04),
            "asym H {h}° V {v}°: {got} vs {want}"
        );
    }
    let p90 = Vec3::new(0.0, 1.0, 0.0) + Vec3::new(0.0, -1.0, -1.0).normalize();
    assert!(li_at(&s, aid, p90).x > asym_model(90.0, 45.0) * 0.95);
}

/// ∫ I dω of the downlight (candela × sr), by the midpoint rule in its angles.
fn mean_integral() -> f32 {
    let (nh, nv) = (720, 360);
    let mut sum = 0.0f64;
    for i in 0..nh {
        for j in 0..nv {
            let h = (i as f32 + 0.5) * 360.0 / nh as f32;
            let v = (j as f32 + 0.5) * 180.0 / nv as f32;
            let dw = v.to_radians().sin()
                * (360f32 / nh as f32).to_radians()
                * (180f32 / nv as f32).to_radians();
            sum += (model(DOWN_PEAK, down_falloff, h, v) * dw) as f64;
        }
    }
    sum as f32
}

#[test]
fn gltf_ext_lights_ies_places_fixtures_on_nodes() {
    use common::quad::{base64, gltf, Quad};
    let dir = std::env::temp_dir().join(format!("ml-ies-gltf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("asym.ies"), asym()).unwrap();
    let quad = gltf(&Quad {
        material: r#"{"pbrMetallicRoughness":{"baseColorFactor":[0.8,0.8,0.8,1]}}"#.into(),
        images: vec![],
        uv1: false,
        tangent: None,
    });
    // node 1 hangs 2 m above the quad, aiming down −z (the handedness fixture); node 2 is turned 90° about x,
    // aiming along +y with its 90° plane along world +z; one profile a file, one a data URI
    let text = quad
        .replace(
            r#""scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],"#,
            r#""scenes":[{"nodes":[0,1,2]}],"nodes":[{"mesh":0},
{"translation":[0,0,2],"extensions":{"EXT_lights_ies":{"light":0,"multiplier":2,"color":[1,0.5,0.25]}}},
{"translation":[0.5,0,1],"rotation":[0.70710678,0,0,0.70710678],"extensions":{"EXT_lights_ies":{"light":1}}}],"#,
        )
        .replacen(
            r#"{"asset":{"version":"2.0"},"#,
            &format!(
                r#"{{"asset":{{"version":"2.0"}},"extensionsUsed":["EXT_lights_ies"],
"extensions":{{"EXT_lights_ies":{{"lights":[{{"uri":"asym.ies"}},{{"uri":"data:application/x-ies-lm-63;base64,{}"}}]}}}},"#,
                base64(washer().as_bytes())
            ),
            1,
        );
    assert!(text.contains("rotation"), "the quad's layout changed");
    std::fs::write(dir.join("fixtures.gltf"), &text).unwrap();
    let s = scene::load(&dir.join("fixtures.gltf"), &Default::default()).unwrap();
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    let ies: Vec<_> = (0..s.lights.len())
        .filter(|&i| s.lights.lights[i].type_name() == "ies")
        .map(|i| manylights::geometry::LightId(i as u32))
        .collect();
    assert_eq!(ies.len(), 2, "and no default sky");
    assert_eq!(s.lights.len(), 2);
    let cases = [
        // the aim down −z, 0° along +x, 90° along the node's +y (the light frame's −y)
        (
            ies[0],
            Vec3::new(0.0, 0.0, 2.0),
            [Vec3::X, -Vec3::Y, -Vec3::Z],
            Vec3::new(2.0, 1.0, 0.5),
            true,
        ),
        (
            ies[1],
            Vec3::new(0.5, 0.0, 1.0),
            [Vec3::X, -Vec3::Z, Vec3::Y],
            Vec3::ONE,
            false,
        ),
    ];
    for (id, o, axes, tint, down) in cases {
        for (h, v) in [(0.0, 15.0), (90.0, 15.0), (45.0, 20.0), (270.0, 10.0)] {
            let want = if down {
                asym_model(h, v)
            } else {
                model(WASHER_PEAK, washer_falloff, h, v)
            };
            let got = li_at(&s, id, o + world_dir(axes, h, v));
            assert!(
                close(got, tint * want, 0.04),
                "H {h}° V {v}°: {got} vs {}",
                tint * want
            );
        }
    }
}

#[test]
fn instant_radiosity_matches_the_path_tracer() {
    let s = scene::load(&room("ir", 24, 64, DEFAULT_LIGHTS), &Default::default()).unwrap();
    ir_matches_path_tracer(&s);
}

#[test]
fn bad_fixtures_are_errors_or_warnings_naming_the_file() {
    let load = |tag: &str, lights: &str| scene::load(&room(tag, 8, 8, lights), &Default::default());
    let error = |tag: &str, lights: &str| {
        load(tag, lights)
            .err()
            .unwrap_or_else(|| panic!("{tag} loads"))
            .to_string()
    };
    let e = error(
        "missing",
        r#"<emitter type="point"><string name="filename" value="nothere.ies"/></emitter>"#,
    );
    assert!(e.contains("nothere.ies"), "{e}");
    let p = room("bad", 8, 8, "");
    std::fs::write(
        p.with_file_name("bad.ies"),
        "IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 3 1 1 2 0 0 0\n1 1 0\n0 45 90\n0\n10 20\n",
    )
    .unwrap();
    let e = error(
        "bad",
        r#"<emitter type="point"><string name="filename" value="bad.ies"/></emitter>"#,
    );
    assert!(
        e.contains("bad.ies:7") && e.contains("candela value 3 of 3"),
        "{e}"
    );
    let e = error(
        "singular",
        r#"<emitter type="spot"><string name="filename" value="down.ies"/><transform name="to_world"><scale value="0"/></transform></emitter>"#,
    );
    assert!(e.contains("room.xml") && e.contains("singular"), "{e}");
    let s = load("cutoff", r#"<emitter type="spot"><string name="filename" value="washer.ies"/><float name="cutoff_angle" value="20"/></emitter>"#).unwrap();
    assert!(
        s.warnings
            .iter()
            .any(|w| w.message.contains("cutoff_angle") && w.message.contains("ignored")),
        "{:?}",
        s.warnings
    );
}
