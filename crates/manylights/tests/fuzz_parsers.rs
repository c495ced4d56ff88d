//! Property tests: parsers meet mangled input with an error, never a panic, a hang or
//! unbounded memory. (Mutations of valid files reach deeper than random bytes.)

mod common;

use manylights::scene::{self, LoadOptions};
use proptest::prelude::*;
use std::path::PathBuf;

fn tmp(name: &str, data: &[u8]) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ml-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join(name);
    std::fs::write(&p, data).unwrap();
    p
}

/// Applies byte-level edits to a valid file.
fn mutate(base: &[u8], edits: &[(usize, u8, u8)]) -> Vec<u8> {
    let mut v = base.to_vec();
    for &(pos, kind, byte) in edits {
        if v.is_empty() {
            v.push(byte);
            continue;
        }
        let i = pos % v.len();
        match kind % 4 {
            0 => v[i] = byte,
            1 => v.insert(i, byte),
            2 => {
                v.remove(i);
            }
            _ => {
                // duplicate a chunk (grows structure: repeated elements, attributes)
                let end = (i + (byte as usize % 64)).min(v.len());
                let chunk: Vec<u8> = v[i..end].to_vec();
                v.splice(i..i, chunk);
            }
        }
    }
    v
}

fn load_and_build(p: &std::path::Path) {
    if let Ok(mut d) = scene::load_desc(p, &LoadOptions::default()) {
        // keep any render the fuzzer produces tiny
        d.film.width = d.film.width.min(8);
        d.film.height = d.film.height.min(8);
        if let Ok(s) = scene::build::build(d) {
            probe(&s);
        }
    }
}

/// Traces a few rays through the built scene (cut-outs, normal maps and BSDFs run on them).
fn probe(s: &scene::Scene) {
    use manylights::geometry::Ray;
    let (c, r) = s.geometry.bounds.bounding_sphere();
    if !c.is_finite() || !r.is_finite() {
        return;
    }
    for i in 0..16 {
        let d = glam::Vec3::new((i % 4) as f32 - 1.5, (i / 4) as f32 - 1.5, -3.0).normalize();
        let ray = Ray::new(c - d * (2.0 * r + 1.0), d, f32::INFINITY);
        if let Some(si) = s.intersect(&ray) {
            let b = s.bsdf(&si);
            let _ = b.sample(
                si.wo,
                0.3,
                glam::Vec2::new(0.2, 0.7),
                manylights::material::TransportMode::Radiance,
            );
        }
        let _ = s.occluded(&ray);
    }
}

const PBRT: &str = include_str!("../../../scenes/bitterli-cornell/scene-v4.pbrt");

/// Seeds for the glTF and pbrt fuzzers: the self-made pair scene in each form.
fn seeds() -> &'static (String, Vec<u8>, String) {
    static S: std::sync::OnceLock<(String, Vec<u8>, String)> = std::sync::OnceLock::new();
    S.get_or_init(|| {
        (
            common::pair::gltf_text(),
            common::pair::glb(),
            common::pair::pbrt_text(),
        )
    })
}

/// A seed reaching the material features: normal map on TEXCOORD_1 with TANGENT, an
/// alpha-masked base-colour texture, a metallic-roughness texture with varying metallic.
fn feature_seed() -> &'static str {
    static S: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    S.get_or_init(|| {
        use common::quad::{gltf, png, png_rgb, Quad};
        gltf(&Quad {
            material: r#"{"pbrMetallicRoughness":{"baseColorTexture":{"index":0,"texCoord":1},"metallicRoughnessTexture":{"index":2,"texCoord":1},"metallicFactor":0.7},"normalTexture":{"index":1,"texCoord":1,"scale":0.8},"alphaMode":"MASK","alphaCutoff":0.4}"#.into(),
            images: vec![
                png(2, 2, |x, y| [100, 150, 200, (60 * (x + 2 * y)) as u8]),
                png_rgb(1, 1, |_, _| [150, 128, 230]),
                png_rgb(2, 1, |x, _| [0, 100, 255 * x as u8]),
            ],
            uv1: true,
            tangent: Some([1.0, 0.0, 0.0, -1.0]),
        })
    })
}

const CBOX_XML: &str = include_str!("../../../scenes/cbox/cbox-glossy.xml");
const OBJ: &str = include_str!("../../../scenes/mcguire-cornell/CornellBox-Original.obj");
const PLY: &[u8] = b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty float u\nproperty float v\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0 0 0\n1 0 0 1 0\n1 1 0 1 1\n0 1 0 0 1\n3 0 1 2\n4 0 2 3 1\n";

/// An IES file and its profile: mangled input is an error or a distribution, with every
/// value finite and nothing negative.
fn ies_check(data: &[u8]) {
    use manylights::scene::ies::Ies;
    let text = String::from_utf8_lossy(data);
    let mut w = Vec::new();
    if let Ok(i) = Ies::parse(&text, std::path::Path::new("f.ies"), &mut w) {
        let p = i.profile();
        let total = p.integral();
        assert!(total.is_finite() && total.min_element() >= 0.0, "{total}");
        for k in 0..64 {
            let d = manylights::sampling::warp::square_to_uniform_sphere(glam::Vec2::new(
                (k % 8) as f32 / 8.0 + 0.01,
                (k / 8) as f32 / 8.0 + 0.01,
            ));
            let c = i.candela(d);
            assert!(c.is_finite() && c >= 0.0, "{d}: {c}");
        }
    }
}

fn ies_seed() -> String {
    common::ies::washer()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mitsuba_xml_never_panics(edits in prop::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..8)) {
        let p = tmp("f.xml", &mutate(CBOX_XML.as_bytes(), &edits));
        load_and_build(&p);
    }

    #[test]
    fn ies_never_panics(edits in prop::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..8)) {
        ies_check(&mutate(ies_seed().as_bytes(), &edits));
    }

    #[test]
    fn ies_random_numbers_never_panic(toks in prop::collection::vec(prop::sample::select(vec![
        "0", "1", "2", "3", "-1", "90", "180", "360", "270", "45", "1e30", "1e19", "-5", "0.5", "nan", ",", "\n",
    ]), 0..80)) {
        ies_check(format!("IESNA:LM-63-2002\nTILT=NONE\n{}", toks.join(" ")).as_bytes());
    }

    #[test]
    fn obj_never_panics(edits in prop::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..12)) {
        let p = tmp("f.obj", &mutate(OBJ.as_bytes(), &edits));
        load_and_build(&p);
    }

    #[test]
    fn ply_never_panics(edits in prop::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..8)) {
        let p = tmp("f.ply", &mutate(PLY, &edits));
        load_and_build(&p);
    }

    #[test]
    fn binary_ply_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..400), n in 0u32..1000) {
        let mut data = format!("ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\nelement face {n}\nproperty list uchar int vertex_indices\nend_header\n").into_bytes();
        data.extend(bytes);
        let p = tmp("b.ply", &data);
        load_and_build(&p);
    }

    #[test]
    fn gltf_never_panics(edits in prop::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..8)) {
        let p = tmp("f.gltf", &mutate(seeds().0.as_bytes(), &edits));
        load_and_build(&p);
    }

    #[test]
    fn gltf_material_features_never_panic(edits in prop::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..8)) {
        let p = tmp("m.gltf", &mutate(feature_seed().as_bytes(), &edits));
        load_and_build(&p);
    }

    #[test]
    fn glb_never_panics(edits in prop::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..8)) {
        let p = tmp("f.glb", &mutate(&seeds().1, &edits));
        load_and_build(&p);
    }

    #[test]
    fn glb_random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        let mut data = b"glTF\x02\0\0\0".to_vec();
        data.extend(((bytes.len() + 12) as u32).to_le_bytes());
        data.extend(bytes);
        let p = tmp("r.glb", &data);
        load_and_build(&p);
    }

    #[test]
    fn pbrt_never_panics(edits in prop::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..8), which in any::<bool>()) {
        let base = if which { PBRT.as_bytes() } else { seeds().2.as_bytes() };
        let p = tmp("f.pbrt", &mutate(base, &edits));
        load_and_build(&p);
    }

    #[test]
    fn pbrt_random_tokens_never_panic(toks in prop::collection::vec(prop::sample::select(vec![
        "WorldBegin", "AttributeBegin", "AttributeEnd", "Shape", "\"trianglemesh\"", "\"sphere\"",
        "\"point3 P\"", "\"integer indices\"", "[", "]", "0", "1", "-1", "1e30", "\"rgb L\"",
        "AreaLightSource", "\"diffuse\"", "ObjectBegin", "ObjectEnd", "ObjectInstance", "\"o\"",
        "Transform", "LookAt", "Camera", "\"perspective\"", "Texture", "\"float\"", "\"imagemap\"",
        "LightSource", "\"spot\"", "\"infinite\"", "ReverseOrientation", "Scale", "\"bool x\"", "true",
    ]), 0..60)) {
        let p = tmp("t.pbrt", toks.join(" ").as_bytes());
        load_and_build(&p);
    }
}

/// A one-byte edit of the glb seed the fuzzer found (CI, 2026-12-18): its instance boxes
/// made obvhs' TLAS builder index out of bounds.
#[test]
fn glb_edit_that_broke_the_tlas_builder() {
    let p = tmp(
        "tlas.glb",
        &mutate(&seeds().1, &[(3745431573314903919, 144, 95)]),
    );
    load_and_build(&p);
}
