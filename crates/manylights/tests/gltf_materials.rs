//! glTF material features on a one-quad file: normal maps (generated and given tangents,
//! scale, coordinate set), alpha MASK and BLEND cut-outs for camera and shadow rays, the
//! metal/plastic blend for metallic between 0 and 1 (factor and texture), and texture
//! coordinate sets other than 0.

mod common;

use common::quad::{gltf, png, png_rgb, Quad};
use glam::{Vec2, Vec3};
use manylights::geometry::Ray;
use manylights::material::Bsdf;
use manylights::scene::{self, LoadOptions, Scene};

fn load(name: &str, q: &Quad) -> Scene {
    let d = std::env::temp_dir().join(format!("ml-gltf-mat-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join(name);
    std::fs::write(&p, gltf(q)).unwrap();
    scene::load(&p, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

fn down(x: f32, y: f32) -> Ray {
    Ray::new(Vec3::new(x, y, 5.0), Vec3::NEG_Z, f32::INFINITY)
}

/// A 1×1 normal map holding the tangent-space normal `n` (RGB = (n + 1)/2).
fn normal_png(n: Vec3) -> Vec<u8> {
    let c = ((n + Vec3::ONE) * 0.5 * 255.0).round();
    png_rgb(1, 1, |_, _| [c.x as u8, c.y as u8, c.z as u8])
}

fn normal_quad(n: Vec3, extra: &str, tangent: Option<[f32; 4]>, uv1: bool) -> Quad {
    Quad {
        material: format!(r#"{{"normalTexture":{{"index":0{extra}}}}}"#),
        images: vec![normal_png(n)],
        uv1,
        tangent,
    }
}

fn shading_normal(s: &Scene, x: f32, y: f32) -> Vec3 {
    s.intersect(&down(x, y)).expect("hit").sh.n
}

fn close(a: Vec3, b: Vec3, tol: f32) -> bool {
    (a - b).length() < tol
}

#[test]
fn normal_map_tilts_the_shading_normal_in_the_tangent_frame() {
    let tilt_x = Vec3::new(0.6, 0.0, 0.8);
    let tilt_y = Vec3::new(0.0, 0.6, 0.8);
    // without a normal map: the interpolated normal
    let plain = load(
        "plain.gltf",
        &Quad {
            material: "{}".into(),
            images: vec![],
            uv1: false,
            tangent: None,
        },
    );
    assert!(close(shading_normal(&plain, 0.3, 0.2), Vec3::Z, 1e-4));
    assert_eq!(plain.stats.normal_mapped_meshes, 0);
    assert!(plain.geometry.meshes[0].tangents.is_empty());

    // generated tangents: t along +u (+x), bitangent towards image up (−v, +y)
    let s = load("nx.gltf", &normal_quad(tilt_x, "", None, false));
    assert_eq!(s.stats.normal_mapped_meshes, 1);
    assert_eq!(s.geometry.meshes[0].tangents.len(), 4);
    let n = shading_normal(&s, 0.3, 0.2);
    assert!(close(n, tilt_x, 0.02), "{n:?}");
    let s = load("ny.gltf", &normal_quad(tilt_y, "", None, false));
    let n = shading_normal(&s, -0.4, 0.5);
    assert!(close(n, tilt_y, 0.02), "{n:?}");
    // the frame stays orthonormal around the new normal
    let f = s.intersect(&down(0.1, 0.1)).unwrap().sh;
    assert!(f.s.dot(f.n).abs() < 1e-4 && f.t.dot(f.n).abs() < 1e-4);

    // scale multiplies x and y
    let s = load(
        "scale.gltf",
        &normal_quad(tilt_x, r#","scale":0.5"#, None, false),
    );
    let n = shading_normal(&s, 0.3, 0.2);
    assert!(
        close(n, Vec3::new(0.3, 0.0, 0.8).normalize(), 0.02),
        "{n:?}"
    );

    // TANGENT from the file, its w the handedness: w = −1 turns the bitangent to −y
    let s = load(
        "tan.gltf",
        &normal_quad(tilt_y, "", Some([1.0, 0.0, 0.0, 1.0]), false),
    );
    assert!(close(shading_normal(&s, 0.2, 0.2), tilt_y, 0.02));
    let s = load(
        "tanw.gltf",
        &normal_quad(tilt_y, "", Some([1.0, 0.0, 0.0, -1.0]), false),
    );
    let n = shading_normal(&s, 0.2, 0.2);
    assert!(close(n, Vec3::new(0.0, -0.6, 0.8), 0.02), "{n:?}");
    // a file tangent along y (ignoring the uvs) is what is used
    let s = load(
        "tany.gltf",
        &normal_quad(tilt_x, "", Some([0.0, 1.0, 0.0, 1.0]), false),
    );
    let n = shading_normal(&s, 0.2, 0.2);
    assert!(close(n, Vec3::new(0.0, 0.6, 0.8), 0.02), "{n:?}");

    // the normal map reading TEXCOORD_1 (u mirrored): tangents follow that set
    let s = load(
        "nuv1.gltf",
        &normal_quad(tilt_x, r#","texCoord":1"#, None, true),
    );
    let n = shading_normal(&s, 0.3, 0.2);
    assert!(close(n, Vec3::new(-0.6, 0.0, 0.8), 0.02), "{n:?}");

    // KHR_texture_transform on the normal texture: a 2×1 map (left tilt_x, right
    // tilt_y), shifted by half and squeezed to its right pixel
    let two = |extra: &str| {
        let enc = |n: Vec3| ((n + Vec3::ONE) * 0.5 * 255.0).round();
        let (a, b) = (enc(tilt_x), enc(tilt_y));
        Quad {
            images: vec![png_rgb(2, 1, |x, _| {
                let c = if x == 0 { a } else { b };
                [c.x as u8, c.y as u8, c.z as u8]
            })],
            ..normal_quad(tilt_x, extra, None, false)
        }
    };
    let s = load("two.gltf", &two(""));
    assert!(close(shading_normal(&s, -0.5, 0.2), tilt_x, 0.02));
    assert!(close(shading_normal(&s, 0.5, 0.2), tilt_y, 0.02));
    let s = load(
        "twot.gltf",
        &two(r#","extensions":{"KHR_texture_transform":{"offset":[0.5,0],"scale":[0.5,1]}}"#),
    );
    let n = shading_normal(&s, -0.5, 0.2);
    assert!(close(n, tilt_y, 0.02), "{n:?}");
}

/// A quad whose left half (x < 0) has alpha 0 and right half alpha 1.
fn half_cut(mode: &str) -> Quad {
    Quad {
        material: format!(
            r#"{{"pbrMetallicRoughness":{{"baseColorTexture":{{"index":0}}}}{mode}}}"#
        ),
        images: vec![png(2, 1, |x, _| {
            [200, 200, 200, if x == 0 { 0 } else { 255 }]
        })],
        uv1: false,
        tangent: None,
    }
}

#[test]
fn alpha_mask_cuts_camera_and_shadow_rays() {
    let opaque = load("opaque.gltf", &half_cut(""));
    assert!(opaque.intersect(&down(-0.5, 0.0)).is_some());
    assert!(opaque.occluded(&down(-0.5, 0.0)));
    assert_eq!(opaque.stats.alpha_tested_meshes, 0);
    assert!(opaque.geometry.accel.blas.iter().all(|b| !b.alpha_tested));

    let s = load("mask.gltf", &half_cut(r#","alphaMode":"MASK""#));
    assert_eq!(s.stats.alpha_tested_meshes, 1);
    assert!(s.geometry.accel.blas[0].alpha_tested);
    for y in [-0.7f32, 0.0, 0.6] {
        assert!(
            s.intersect(&down(-0.5, y)).is_none(),
            "cut-out hit at y {y}"
        );
        assert!(!s.occluded(&down(-0.5, y)));
        assert!(s.intersect(&down(0.5, y)).is_some());
        assert!(s.occluded(&down(0.5, y)));
    }
    // from below too (the same test on every ray)
    let up = Ray::new(Vec3::new(-0.5, 0.1, -3.0), Vec3::Z, f32::INFINITY);
    assert!(s.intersect(&up).is_none());
    // a cutoff above every alpha removes all of it; 0 keeps all
    let s = load(
        "mask1.gltf",
        &half_cut(r#","alphaMode":"MASK","alphaCutoff":1.01"#),
    );
    assert!(s.intersect(&down(0.5, 0.0)).is_none());
    // base-colour factor alpha multiplies the texture's
    let mut q = half_cut(r#","alphaMode":"MASK""#);
    q.material = q.material.replace(
        r#""baseColorTexture""#,
        r#""baseColorFactor":[1,1,1,0.4],"baseColorTexture""#,
    );
    let s = load("maskf.gltf", &q);
    assert!(s.intersect(&down(0.5, 0.0)).is_none());
}

#[test]
fn alpha_blend_is_stochastic_with_the_right_fraction() {
    let q = Quad {
        material: r#"{"pbrMetallicRoughness":{"baseColorFactor":[1,1,1,0.3]},"alphaMode":"BLEND"}"#
            .into(),
        images: vec![],
        uv1: false,
        tangent: None,
    };
    let s = load("blend.gltf", &q);
    let n = 20_000;
    let mut hits = 0;
    let mut shadow = 0;
    for i in 0..n {
        let x = (i % 200) as f32 / 200.0 * 1.8 - 0.9;
        let y = (i / 200) as f32 / 100.0 * 1.8 - 0.9;
        let r = down(x, y);
        let h = s.intersect(&r).is_some();
        hits += h as usize;
        shadow += s.occluded(&r) as usize;
        // deterministic: the same ray sees the same surface
        assert_eq!(h, s.intersect(&r).is_some());
    }
    let f = hits as f64 / n as f64;
    let g = shadow as f64 / n as f64;
    // binomial σ = √(0.3·0.7/20000) ≈ 0.0032
    assert!((f - 0.3).abs() < 0.015, "hit fraction {f}");
    assert!((g - 0.3).abs() < 0.015, "shadow fraction {g}");
}

fn material_type(s: &Scene) -> String {
    s.stats.materials_by_type[0].0.clone()
}

#[test]
fn metallic_between_zero_and_one_blends_metal_and_plastic() {
    let mk = |m: &str| Quad {
        material: format!(
            r#"{{"pbrMetallicRoughness":{{"metallicFactor":{m},"roughnessFactor":0.5}}}}"#
        ),
        images: vec![],
        uv1: false,
        tangent: None,
    };
    assert_eq!(material_type(&load("m0.gltf", &mk("0"))), "roughplastic");
    assert_eq!(material_type(&load("m1.gltf", &mk("1"))), "roughconductor");
    let s = load("m05.gltf", &mk("0.5"));
    assert_eq!(material_type(&s), "metallicroughness");
    assert!(s.warnings.iter().all(|w| !w.message.contains("metallic")));
    let si = s.intersect(&down(0.1, 0.1)).unwrap();
    match s.bsdf(&si).bsdf {
        Bsdf::MetallicRoughness { metallic, .. } => assert!((metallic - 0.5).abs() < 1e-6),
        b => panic!("{b:?}"),
    }
    // B channel of metallicRoughnessTexture: left half 0, right half 1
    let q = Quad {
        material: r#"{"pbrMetallicRoughness":{"metallicRoughnessTexture":{"index":0}}}"#.into(),
        images: vec![png_rgb(2, 1, |x, _| [0, 128, if x == 0 { 0 } else { 255 }])],
        uv1: false,
        tangent: None,
    };
    let s = load("mtex.gltf", &q);
    assert_eq!(material_type(&s), "metallicroughness");
    let weight = |x: f32| {
        let si = s.intersect(&down(x, 0.0)).unwrap();
        match s.bsdf(&si).bsdf {
            Bsdf::MetallicRoughness { metallic, .. } => metallic,
            b => panic!("{b:?}"),
        }
    };
    assert!(weight(-0.5) < 1e-3 && weight(0.5) > 0.999);
}

#[test]
fn texture_coordinate_set_one() {
    let q = |uv1: bool| Quad {
        material: r#"{"pbrMetallicRoughness":{"baseColorTexture":{"index":0,"texCoord":1}}}"#
            .into(),
        images: vec![png_rgb(2, 1, |x, _| {
            if x == 0 {
                [255, 0, 0]
            } else {
                [0, 0, 255]
            }
        })],
        uv1,
        tangent: None,
    };
    let s = load("uv1.gltf", &q(true));
    let si = s.intersect(&down(0.5, 0.5)).unwrap();
    // TEXCOORD_1 mirrors u: x = 0.5 → u = 0.25 (set 0 would give 0.75)
    assert!(
        (si.uv - Vec2::new(0.25, 0.25)).length() < 1e-4,
        "{:?}",
        si.uv
    );
    // the right half of the quad shows the image's left (red) pixel
    let c = s.bsdf(&si).bsdf.albedo();
    assert!(c.x > 0.5 && c.z < 0.1, "{c:?}");
    assert!(s.warnings.iter().all(|w| !w.message.contains("TEXCOORD")));
    // a missing set: warned, set 0 used
    let s = load("uv1-missing.gltf", &q(false));
    assert!(
        s.warnings
            .iter()
            .any(|w| w.message.contains("TEXCOORD_1") && w.to_string().contains("uv1-missing")),
        "{:?}",
        s.warnings
    );
    let si = s.intersect(&down(0.5, 0.5)).unwrap();
    assert!((si.uv.x - 0.75).abs() < 1e-4);
    // textures of one material on different sets: warned, the first one's set used
    let mixed = Quad {
        material: r#"{"pbrMetallicRoughness":{"baseColorTexture":{"index":0,"texCoord":1}},"normalTexture":{"index":1}}"#.into(),
        images: vec![png_rgb(1, 1, |_, _| [10, 10, 10]), normal_png(Vec3::Z)],
        uv1: true,
        tangent: None,
    };
    let s = load("mixed.gltf", &mixed);
    assert!(
        s.warnings
            .iter()
            .any(|w| w.message.contains("normalTexture reads TEXCOORD_0")),
        "{:?}",
        s.warnings
    );
}

#[test]
fn broken_tangents_and_normal_textures_are_errors_naming_the_file() {
    // a TANGENT accessor of the wrong type
    let text = gltf(&normal_quad(Vec3::Z, "", Some([1.0, 0.0, 0.0, 1.0]), false));
    let bad = text.replace(r#""count":4,"type":"VEC4""#, r#""count":4,"type":"VEC3""#);
    let d = std::env::temp_dir().join(format!("ml-gltf-mat-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join("badtan.gltf");
    std::fs::write(&p, bad).unwrap();
    let e = scene::load(&p, &LoadOptions::default())
        .err()
        .expect("loads")
        .to_string();
    assert!(e.contains("badtan.gltf") && e.contains("TANGENT"), "{e}");
    // a normal texture that does not exist
    let text = gltf(&normal_quad(Vec3::Z, "", None, false)).replace(
        r#""normalTexture":{"index":0"#,
        r#""normalTexture":{"index":7"#,
    );
    let p = d.join("badnt.gltf");
    std::fs::write(&p, text).unwrap();
    let e = scene::load(&p, &LoadOptions::default())
        .err()
        .expect("loads")
        .to_string();
    assert!(e.contains("badnt.gltf"), "{e}");
    // POSITION naming an accessor that does not exist (the gltf crate's own validation
    // indexed it unchecked and panicked; found by the fuzzer)
    let p = d.join("nopos.gltf");
    std::fs::write(
        &p,
        r#"{"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}]}"#,
    )
    .unwrap();
    let e = scene::load(&p, &LoadOptions::default())
        .err()
        .expect("loads")
        .to_string();
    assert!(e.contains("nopos.gltf") && e.contains("accessor 0"), "{e}");
}

/// The normal map reaches the many-light code too: particle paths hit surfaces through
/// the same `Scene::intersect`, so the virtual lights they leave carry the mapped normal.
#[test]
fn virtual_lights_carry_the_mapped_normal() {
    use manylights::vpl::{generate::generate, generate::GenerateSettings, VlKind};
    let tilt_x = Vec3::new(0.6, 0.0, 0.8);
    let s = load("nvpl.gltf", &normal_quad(tilt_x, "", None, false));
    let vls = generate(
        &s,
        &s.camera,
        &GenerateSettings {
            target: 2000,
            ..Default::default()
        },
    );
    let surface: Vec<_> = vls
        .lights
        .iter()
        .filter(|l| l.kind == VlKind::Surface)
        .collect();
    assert!(surface.len() > 100, "{} surface lights", surface.len());
    for l in surface {
        assert!(close(l.normal(), tilt_x, 0.02), "{:?}", l.normal());
    }
}

/// An emissive texture black over one of the quad's two triangles: that triangle has no
/// power (it is never sampled), the other has the texture's mean over its own half; and an
/// asset without punctual lights keeps the default sky, its emission adding to it (as glTF
/// viewers show it; the sky had been switched off by any emissive surface).
#[test]
fn emissive_texture_lights_only_where_it_is_lit() {
    // white where u + v ≥ 1 in texels: the triangle (−1,−1), (1,−1), (1,1) (y < x)
    let n = 16;
    let q = Quad {
        material: r#"{"emissiveFactor":[1,1,1],"emissiveTexture":{"index":0}}"#.into(),
        images: vec![png_rgb(n, n, |x, y| {
            if x + y >= n {
                [255, 255, 255]
            } else {
                [0, 0, 0]
            }
        })],
        uv1: false,
        tangent: None,
    };
    let s = load("emissive-half.gltf", &q);
    assert!(
        s.stats
            .lights_by_type
            .contains(&("constant".to_string(), 1)),
        "{:?}",
        s.stats.lights_by_type
    );
    assert!(s
        .warnings
        .iter()
        .any(|w| w.message.contains("emissive surfaces add")));
    let tri = |x: f32, y: f32| s.intersect(&down(x, y)).expect("hit").light.expect("emits");
    let (lit, dark) = (tri(0.5, -0.5), tri(-0.5, 0.5));
    assert_ne!(lit, dark);
    assert_eq!(s.lights.power(dark), Vec3::ZERO);
    // the lit triangle: radiance 1 over its area 2, one-sided: π·2 W per channel, less
    // the black texels its diagonal cuts (half of 16 of its 128 texels: 6%)
    let p = s.lights.power(lit) / (2.0 * std::f32::consts::PI);
    assert!(p.x > 0.9 && p.x < 1.0, "{p:?}");
    // the sampler never picks the dark one
    let b = s.lights.bounds(dark);
    assert!(b.is_none_or(|b| b.phi == 0.0), "{b:?}");
}
