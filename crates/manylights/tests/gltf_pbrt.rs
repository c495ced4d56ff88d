//! The glTF 2.0 and pbrt-v4 loaders: counts against what the files hold, the bitterli pbrt
//! scene against the Mitsuba render, a self-made scene written in both formats rendered to
//! agree within noise, and broken input meeting errors that name the file and the fault.

mod common;

use common::{pair, path_trace, reference, repo};
use manylights::image::compare;
use manylights::scene::{self, build, LoadOptions, Scene, SceneDesc};
use std::path::{Path, PathBuf};

fn tmp(name: &str, data: &[u8]) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ml-gltf-pbrt-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join(name);
    std::fs::write(&p, data).unwrap();
    p
}

fn desc(p: &Path) -> SceneDesc {
    scene::load_desc(p, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

fn count(v: &[(String, usize)], k: &str) -> usize {
    v.iter().find(|(n, _)| n == k).map_or(0, |x| x.1)
}

fn load_err(name: &str, data: &[u8]) -> String {
    let p = tmp(name, data);
    match scene::load(&p, &LoadOptions::default()) {
        Ok(_) => panic!("{name} loaded"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn suzanne_counts_and_default_sky() {
    let p = repo().join("scenes/gltf/Suzanne/glTF/Suzanne.gltf");
    let s = scene::load(&p, &LoadOptions::default()).unwrap();
    assert_eq!(s.stats.triangles, 3936);
    assert_eq!(
        s.stats.materials_by_type,
        vec![("roughconductor".to_string(), 1)]
    );
    assert_eq!(s.stats.lights_by_type, vec![("constant".to_string(), 1)]);
    assert!(s.stats.texture_bytes > 0);
    assert!(s.warnings.iter().any(|w| w.message.contains("white sky")));
    let opts = LoadOptions {
        no_default_sky: true,
        ..Default::default()
    };
    let d = scene::load_desc(&p, &opts).unwrap();
    assert!(d.lights.is_empty());
}

#[test]
fn water_bottle_counts() {
    let s = common::load("scenes/gltf/WaterBottle/glTF/WaterBottle.gltf");
    assert_eq!(s.stats.triangles, 4510);
    assert_eq!(
        s.stats.materials_by_type.iter().map(|x| x.1).sum::<usize>(),
        1
    );
    // emissive texture: every triangle of the bottle is an area light, no sky
    assert_eq!(count(&s.stats.lights_by_type, "area"), 4510);
    assert_eq!(count(&s.stats.lights_by_type, "constant"), 0);
    assert!(s.warnings.iter().any(|w| w.message.contains("normal maps")));
}

#[test]
fn bitterli_pbrt_counts_and_image_match_mitsuba() {
    let s = common::load("scenes/bitterli-cornell/scene-v4.pbrt");
    assert_eq!(s.stats.triangles, 36);
    assert_eq!(s.stats.materials_by_type, vec![("diffuse".to_string(), 8)]);
    assert_eq!(s.stats.lights_by_type, vec![("area".to_string(), 2)]);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    assert_eq!((s.camera.width, s.camera.height, s.spp), (1024, 1024, 64));
    // render at the reference's 256² (filtering differs slightly at edges; means must agree)
    let mut d = desc(&repo().join("scenes/bitterli-cornell/scene-v4.pbrt"));
    d.film.width = 256;
    d.film.height = 256;
    let s = build::build(d).unwrap();
    let img = path_trace(&s, 16, 1).image;
    let st = compare(
        &img,
        &reference("scenes/bitterli-cornell/ref/mitsuba3_scene_v3_256.exr"),
    )
    .unwrap();
    eprintln!(
        "bitterli pbrt vs Mitsuba 3: mean ratio {:?}, relMSE {:.3e}",
        st.mean_ratio, st.rel_mse
    );
    for c in st.mean_ratio {
        assert!((c - 1.0).abs() < 0.02, "mean ratio {:?}", st.mean_ratio);
    }
    // a mirrored image would put the red wall's pixels on green ones: relMSE ≫ 0.1
    assert!(st.rel_mse < 0.08, "relMSE {}", st.rel_mse);
}

fn pair_scene(p: &Path) -> Scene {
    let mut d = desc(p);
    d.film.width = 96;
    d.film.height = 72;
    build::build(d).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn self_made_pair_gltf_and_pbrt_render_alike() {
    let g = tmp("pair.gltf", pair::gltf_text().as_bytes());
    let b = tmp("pair.glb", &pair::glb());
    let p = tmp("pair.pbrt", pair::pbrt_text().as_bytes());
    let (sg, sb, sp) = (pair_scene(&g), pair_scene(&b), pair_scene(&p));
    for s in [&sg, &sb, &sp] {
        assert_eq!(s.stats.triangles, 2 + 2 + 2 + 12);
        assert_eq!(s.stats.instanced_triangles, 2 + 2 + 2 + 24);
        assert_eq!(count(&s.stats.lights_by_type, "area"), 2);
        assert_eq!(count(&s.stats.lights_by_type, "point"), 1);
        assert_eq!(count(&s.stats.lights_by_type, "constant"), 0);
        assert_eq!(count(&s.stats.materials_by_type, "roughplastic"), 3);
        assert_eq!(count(&s.stats.materials_by_type, "roughconductor"), 1);
    }
    assert!(sg.warnings.is_empty(), "{:?}", sg.warnings);
    assert!(sp.warnings.is_empty(), "{:?}", sp.warnings);
    let spp = 64;
    let a = path_trace(&sg, spp, 1).image;
    let a2 = path_trace(&sb, spp, 2).image;
    let c = path_trace(&sp, spp, 3).image;
    let noise = compare(&a2, &a).unwrap();
    let st = compare(&c, &a).unwrap();
    eprintln!(
        "pair: pbrt/glTF mean ratio {:?}, relMSE {:.3e} (glb/gltf, noise only: {:.3e}, {:?})",
        st.mean_ratio, st.rel_mse, noise.rel_mse, noise.mean_ratio
    );
    for k in st.mean_ratio {
        assert!((k - 1.0).abs() < 0.02, "mean ratio {:?}", st.mean_ratio);
    }
    assert!(
        st.rel_mse < 1.3 * noise.rel_mse + 1e-4,
        "relMSE {} vs noise {}",
        st.rel_mse,
        noise.rel_mse
    );
}

#[test]
fn gltf_camera_by_name_and_missing_one() {
    let g = tmp("named.gltf", pair::gltf_text().as_bytes());
    let opts = LoadOptions {
        camera: Some("cam".into()),
        ..Default::default()
    };
    let d = scene::load_desc(&g, &opts).unwrap();
    assert!((d.camera.fov_deg - pair::YFOV_RAD.to_degrees()).abs() < 1e-3);
    assert_eq!((d.film.width, d.film.height), (640, 480));
    let opts = LoadOptions {
        camera: Some("nope".into()),
        ..Default::default()
    };
    let e = scene::load_desc(&g, &opts).unwrap_err().to_string();
    assert!(e.contains("named.gltf") && e.contains("nope"), "{e}");
}

#[test]
fn broken_gltf_is_an_error_naming_the_fault() {
    let (json, bin) = pair::gltf_parts(Some("pair.bin"));
    // missing buffer file
    let e = load_err("nobin.gltf", json.as_bytes());
    assert!(e.contains("nobin.gltf") && e.contains("buffer"), "{e}");
    // buffer shorter than declared
    tmp("pair.bin", &bin[..bin.len() / 2]);
    let e = load_err("short.gltf", json.as_bytes());
    assert!(e.contains("short.gltf"), "{e}");
    // accessor overrunning its view
    tmp("pair.bin", &bin);
    let over = json.replacen(
        r#""count":4,"type":"VEC3""#,
        r#""count":40,"type":"VEC3""#,
        1,
    );
    let e = load_err("over.gltf", over.as_bytes());
    assert!(
        e.contains("over.gltf") && e.contains("accessor 0") && e.contains("overrun"),
        "{e}"
    );
    // an index past the vertices: write 99 over the first index of mesh 0
    let mut bin2 = bin.clone();
    bin2[48..52].copy_from_slice(&99u32.to_le_bytes());
    tmp("pair.bin", &bin2);
    let e = load_err("index.gltf", json.as_bytes());
    assert!(
        e.contains("index.gltf") && e.contains("index 99") && e.contains("out of range"),
        "{e}"
    );
    // truncated .glb
    let glb = pair::glb();
    for cut in [5, 20, glb.len() / 2, glb.len() - 3] {
        let e = load_err("cut.glb", &glb[..cut]);
        assert!(e.contains("cut.glb"), "{e}");
    }
}

#[test]
fn pbrt_errors_and_warnings_name_file_and_line() {
    let e = load_err("idx.pbrt", b"WorldBegin\nShape \"trianglemesh\"\n \"point3 P\" [0 0 0 1 0 0 0 1 0]\n \"integer indices\" [0 1 7]\n");
    assert!(e.contains("idx.pbrt:4") && e.contains("index 7"), "{e}");
    let e = load_err("str.pbrt", b"WorldBegin\n\nShape \"sphere");
    assert!(
        e.contains("str.pbrt:3") && e.contains("unterminated"),
        "{e}"
    );
    let e = load_err("self.pbrt", b"Include \"self.pbrt\"\n");
    assert!(e.contains("nested deeper"), "{e}");
    let e = load_err(
        "missing.pbrt",
        b"WorldBegin\nShape \"plymesh\" \"string filename\" \"nope.ply\"\n",
    );
    assert!(
        e.contains("missing.pbrt:2") && e.contains("nope.ply"),
        "{e}"
    );
    let p = tmp(
        "warn.pbrt",
        b"Camera \"perspective\"\nWorldBegin\nShape \"curve\" \"point3 P\" [0 0 0 1 1 1 2 2 2 3 3 3]\nMaterial \"diffuse\" \"float sigma\" 3\nShape \"sphere\"\n",
    );
    let d = desc(&p);
    let w: Vec<String> = d.warnings.iter().map(|w| w.to_string()).collect();
    assert!(
        w.iter()
            .any(|w| w.contains("warn.pbrt:3") && w.contains("curve")),
        "{w:?}"
    );
    assert!(
        w.iter()
            .any(|w| w.contains("warn.pbrt:4") && w.contains("sigma")),
        "{w:?}"
    );
    assert_eq!(d.shapes.len(), 1);
}

#[test]
fn pbrt_transforms_instances_and_orientation() {
    // a reversed, mirrored emitter still faces where pbrt says: ReverseOrientation on a
    // mesh without normals flips it; Scale -1 (swapping handedness) flips it back
    let src = b"LookAt 0 0 5 0 0 0 0 1 0\nCamera \"perspective\" \"float fov\" 30\nWorldBegin\nAttributeBegin\nAreaLightSource \"diffuse\" \"rgb L\" [1 1 1]\nReverseOrientation\nScale 1 1 -1\nShape \"trianglemesh\" \"point3 P\" [-1 -1 0 1 -1 0 1 1 0] \"integer indices\" [0 1 2]\nAttributeEnd\nObjectBegin \"o\"\nShape \"sphere\" \"float radius\" 0.1\nObjectEnd\nTranslate 1 0 0\nObjectInstance \"o\"\nObjectInstance \"o\"\n";
    let s = scene::load(&tmp("xf.pbrt", src), &LoadOptions::default()).unwrap();
    assert_eq!(s.stats.instances, 3); // the world and two object instances
    let manylights::light::Light::Triangle { n, .. } = &s.lights.lights[0] else {
        panic!("expected a triangle light first");
    };
    // winding normal +z, reversed → −z, mirrored in z → +z again (towards the camera)
    assert!(n.z > 0.99, "{n:?}");
    // the camera at z = 5 looks towards −z; pbrt's camera +x (image right) is up × dir =
    // world −x (pbrt is left-handed), so world +x lands on the image's left, as pbrt shows it
    let c = &s.camera;
    let px = c.project(glam::Vec3::new(0.5, 0.0, 0.0)).unwrap();
    assert!(px.x < c.width as f32 * 0.5, "{px:?}");
}

/// Writes the load-time benchmark scenes (a wavy grid of 2n² triangles as .glb and as
/// pbrt-v4 text) to `$ML_BENCH_DIR` (default: the temp dir); time them with
/// `/usr/bin/time -v manylights info FILE`. `ML_BENCH_N` sets n (default 708: 1.0 M triangles).
#[test]
#[ignore]
fn write_load_benchmark_scenes() {
    let n: usize = std::env::var("ML_BENCH_N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(708);
    let dir = std::env::var("ML_BENCH_DIR").map_or(std::env::temp_dir(), PathBuf::from);
    let g = dir.join(format!("grid-{n}.glb"));
    std::fs::write(&g, pair::grid_glb(n)).unwrap();
    let p = dir.join(format!("grid-{n}.pbrt"));
    std::fs::write(&p, pair::grid_pbrt(n)).unwrap();
    eprintln!("{} triangles: {} {}", 2 * n * n, g.display(), p.display());
}
