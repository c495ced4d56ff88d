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
    // metallic (B of the metallic-roughness texture) varies 0.35–1: the metal/plastic blend
    assert_eq!(
        s.stats.materials_by_type,
        vec![("metallicroughness".to_string(), 1)]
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
    // emissive texture: every triangle of the bottle is an area light, but only those
    // its texture lights have power; and no punctual lights: the default sky as well
    assert_eq!(count(&s.stats.lights_by_type, "area"), 4510);
    assert_eq!(count(&s.stats.lights_by_type, "constant"), 1);
    let lit = (0..s.lights.len())
        .filter(|&i| {
            let id = manylights::geometry::LightId(i as u32);
            matches!(s.lights.get(id), manylights::light::Light::Triangle { .. })
                && s.lights.power(id).max_element() > 0.0
        })
        .count();
    eprintln!("water bottle: {lit} of 4510 emitting triangles have power");
    // their power is the texture's over the surface they cover: the sum against the
    // whole texture's mean over the whole surface (which the texture's uv layout need not
    // cover evenly, so only a bound)
    let (mut per_tri, mut whole) = (0.0f64, 0.0f64);
    for i in 0..s.lights.len() {
        let id = manylights::geometry::LightId(i as u32);
        if let manylights::light::Light::Triangle { area, emission, .. } = s.lights.get(id) {
            per_tri += s.lights.power(id).x as f64;
            whole += (s.lights.emissions[*emission as usize].radiance.mean().x * area) as f64
                * std::f64::consts::PI;
        }
    }
    eprintln!("water bottle: emitted power {per_tri:.3e} per triangle, {whole:.3e} by the mean");
    assert!(lit > 0 && lit < 4510, "{lit}");
    // the normal map (downsampled to 512², see PROVENANCE.md) in the file's TANGENT frame
    assert_eq!(s.stats.normal_mapped_meshes, 1);
    assert_eq!(
        s.geometry.meshes[0].tangents.len(),
        s.geometry.meshes[0].positions.len()
    );
    assert!(s.materials[0].normal_map.is_some());
    assert!(
        s.warnings.iter().all(|w| !w.message.contains("normal")),
        "{:?}",
        s.warnings
    );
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
    let img = path_trace(&s, 16, 1).rgb;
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
    let a = path_trace(&sg, spp, 1).rgb;
    let a2 = path_trace(&sb, spp, 2).rgb;
    let c = path_trace(&sp, spp, 3).rgb;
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
    // node graphs that are not trees (shared children, cycles) are refused, not walked
    for (name, nodes) in [
        ("dag.gltf", r#"[{"children":[1,2]},{"children":[2]},{}]"#),
        ("cycle.gltf", r#"[{"children":[1]},{"children":[0]}]"#),
    ] {
        let j = format!(
            r#"{{"asset":{{"version":"2.0"}},"scenes":[{{"nodes":[0]}}],"nodes":{nodes}}}"#
        );
        let e = load_err(name, j.as_bytes());
        assert!(e.contains(name) && e.contains("child"), "{e}");
    }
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
/// `/usr/bin/time -v manylights info FILE`, or read this test's own figures (time and peak
/// RSS of loading and of building; run it twice, the first run writes the files).
/// `ML_BENCH_N` sets n (default 708: 1.0 M triangles).
#[test]
#[ignore]
fn write_load_benchmark_scenes() {
    let n: usize = std::env::var("ML_BENCH_N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(708);
    let dir = std::env::var("ML_BENCH_DIR").map_or(std::env::temp_dir(), PathBuf::from);
    // written once: measure on a second run, in a process whose heap is still clean
    let g = dir.join(format!("grid-{n}.glb"));
    if !g.exists() {
        std::fs::write(&g, pair::grid_glb(n)).unwrap();
    }
    let p = dir.join(format!("grid-{n}.pbrt"));
    if !p.exists() {
        std::fs::write(&p, pair::grid_pbrt(n)).unwrap();
    }
    eprintln!("{} triangles: {} {}", 2 * n * n, g.display(), p.display());
    // time and peak memory of each stage (peak RSS reset between them via clear_refs)
    let peak_mib = || -> f64 {
        let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
        s.lines()
            .find(|l| l.starts_with("VmHWM:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|k| k.parse::<f64>().ok())
            .map_or(f64::NAN, |k| k / 1024.0)
    };
    let reset = || {
        let _ = std::fs::write("/proc/self/clear_refs", "5");
    };
    for f in [&g, &p] {
        reset();
        let base = peak_mib();
        let t0 = std::time::Instant::now();
        let d = desc(f);
        let (t_load, m_load) = (t0.elapsed().as_secs_f64(), peak_mib());
        let t1 = std::time::Instant::now();
        let s = build::build(d).unwrap();
        let (t_build, m_build) = (t1.elapsed().as_secs_f64(), peak_mib());
        let mt = s.stats.triangles as f64 / 1e6;
        eprintln!(
            "{}: {:.2} M triangles; load {:.3} s ({:.3} s/M), peak {:.0} MiB ({:.0} MiB/M above the {:.0} MiB before); build {:.3} s, peak {:.0} MiB ({:.0} MiB/M)",
            f.display(), mt, t_load, t_load / mt, m_load, (m_load - base) / mt, base, t_build, m_build, (m_build - base) / mt
        );
    }
}

/// A 2×2 PNG (linear values, sRGB-encoded in the file): red, 0.5 grey / green, blue.
fn tiny_png() -> Vec<u8> {
    let mut img = manylights::image::Image::new(2, 2);
    img.pixels = vec![
        glam::Vec3::new(1.0, 0.0, 0.0),
        glam::Vec3::splat(0.5),
        glam::Vec3::new(0.0, 1.0, 0.0),
        glam::Vec3::new(0.0, 0.0, 1.0),
    ];
    let p = std::env::temp_dir().join(format!("ml-tiny-{}.png", std::process::id()));
    img.write_png(&p, 0.0).unwrap();
    std::fs::read(&p).unwrap()
}

#[test]
fn gltf_textures_transforms_lights_and_strips() {
    use manylights::material::MaterialKind;
    use manylights::scene::desc::LightDesc;
    let mut bin = Vec::new();
    for x in [0f32, 0., 0., 1., 0., 0., 0., 1., 0., 1., 1., 0.] {
        bin.extend(x.to_le_bytes());
    }
    for x in [0f32, 0., 1., 0., 0., 1., 1., 1.] {
        bin.extend(x.to_le_bytes());
    }
    let png_bytes = tiny_png();
    let png = pair::b64(&png_bytes);
    let buf = pair::b64(&bin);
    // the spot's node turns −90° about x: its −z axis becomes −y (shining down)
    let s = std::f32::consts::FRAC_1_SQRT_2;
    // as .gltf (buffer and image in data URIs) or as .glb (both in the binary chunk)
    let make = |glb: bool| -> Vec<u8> {
        let (image, buffer, extra_view) = if glb {
            (
                r#"{"bufferView":2,"mimeType":"image/png"}"#.to_string(),
                format!(r#"{{"byteLength":{}}}"#, 80 + png_bytes.len()),
                format!(
                    r#",{{"buffer":0,"byteOffset":80,"byteLength":{}}}"#,
                    png_bytes.len()
                ),
            )
        } else {
            (
                format!(r#"{{"uri":"data:image/png;base64,{png}"}}"#),
                format!(
                    r#"{{"byteLength":80,"uri":"data:application/octet-stream;base64,{buf}"}}"#
                ),
                String::new(),
            )
        };
        let json = format!(
            r#"{{"asset":{{"version":"2.0"}},"extensionsUsed":["KHR_texture_transform","KHR_lights_punctual"],
"extensions":{{"KHR_lights_punctual":{{"lights":[{{"type":"spot","intensity":10,"color":[1,0.5,0.25],"spot":{{"innerConeAngle":0.2,"outerConeAngle":0.5}}}},{{"type":"directional","intensity":2}}]}}}},
"scenes":[{{"nodes":[0,1,2]}}],
"nodes":[{{"mesh":0}},{{"rotation":[-{s},0,0,{s}],"translation":[0,3,0],"extensions":{{"KHR_lights_punctual":{{"light":0}}}}}},{{"extensions":{{"KHR_lights_punctual":{{"light":1}}}}}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_0":1}},"mode":5,"material":0}}]}}],
"materials":[{{"pbrMetallicRoughness":{{"baseColorTexture":{{"index":0,"extensions":{{"KHR_texture_transform":{{"offset":[0.5,0],"scale":[0.5,1]}}}}}},"metallicFactor":0,"roughnessFactor":0.5}}}}],
"textures":[{{"source":0,"sampler":0}}],"samplers":[{{"magFilter":9728,"wrapS":33071,"wrapT":33071}}],
"images":[{image}],
"buffers":[{buffer}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":48}},{{"buffer":0,"byteOffset":48,"byteLength":32}}{extra_view}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},{{"bufferView":1,"componentType":5126,"count":4,"type":"VEC2"}}]}}"#
        );
        if glb {
            let mut b = bin.clone();
            b.extend(&png_bytes);
            pair::glb_of(json, b)
        } else {
            json.into_bytes()
        }
    };
    for glb in [false, true] {
        let d = if glb {
            desc(&tmp("tex.glb", &make(true)))
        } else {
            desc(&tmp("tex.gltf", &make(false)))
        };
        assert_eq!(d.shapes.len(), 1);
        assert_eq!(d.shapes[0].mesh.indices.len(), 2); // a 4-vertex strip
        let MaterialKind::RoughPlastic { alpha, diffuse, .. } = &d.materials[0].kind else {
            panic!("{:?}", d.materials[0].kind);
        };
        assert!((alpha - 0.25).abs() < 1e-6); // roughness²
                                              // uv (0, 0) → (0.5, 0): texel (1, 0), 0.5 grey after sRGB decoding; nearest, clamped
        let c = diffuse.eval(glam::Vec2::new(0.0, 0.0));
        assert!(
            (c - glam::Vec3::splat(0.5)).abs().max_element() < 0.01,
            "{c:?}"
        );
        let c = diffuse.eval(glam::Vec2::new(0.9, 0.9)); // → (0.95, 0.9): texel (1, 1), blue
        assert!((c - glam::Vec3::Z).abs().max_element() < 0.01, "{c:?}");
        let (mut spot, mut dir) = (false, false);
        for l in &d.lights {
            match l {
                LightDesc::Spot {
                    to_world,
                    intensity,
                    cutoff_deg,
                    beam_width_deg,
                } => {
                    spot = true;
                    assert!((cutoff_deg - 0.5f32.to_degrees()).abs() < 1e-3);
                    assert!((beam_width_deg - 0.2f32.to_degrees()).abs() < 1e-3);
                    assert!((*intensity - glam::Vec3::new(10.0, 5.0, 2.5)).length() < 1e-4);
                    let axis = to_world.vector(glam::Vec3::Z);
                    assert!((axis - -glam::Vec3::Y).length() < 1e-5, "{axis:?}");
                    assert!(
                        (to_world.point(glam::Vec3::ZERO) - glam::Vec3::new(0.0, 3.0, 0.0))
                            .length()
                            < 1e-5
                    );
                }
                LightDesc::Directional {
                    direction,
                    irradiance,
                } => {
                    dir = true;
                    assert!((*direction - -glam::Vec3::Z).length() < 1e-6);
                    assert_eq!(*irradiance, glam::Vec3::splat(2.0));
                }
                other => panic!("unexpected light {other:?}"),
            }
        }
        assert!(spot && dir);
        // no emitter besides the punctual lights: no sky added
        assert!(!d.warnings.iter().any(|w| w.message.contains("sky")));
    }
}

#[test]
fn pbrt_textures_lights_and_includes() {
    use manylights::material::{MaterialKind, Texture};
    use manylights::scene::desc::LightDesc;
    tmp("tiny.png", &tiny_png());
    tmp(
        "inc.pbrt",
        b"Texture \"checks\" \"spectrum\" \"checkerboard\" \"rgb tex1\" [1 0 0] \"rgb tex2\" [0 0 1] \"float uscale\" 4 \"float vscale\" 4\n",
    );
    let src = b"LookAt 0 0 -5 0 0 0 0 1 0\nCamera \"perspective\" \"float fov\" 40\nFilm \"rgb\" \"integer xresolution\" 32 \"integer yresolution\" 16\nWorldBegin\nInclude \"inc.pbrt\"\nTexture \"img\" \"spectrum\" \"imagemap\" \"string filename\" \"tiny.png\" \"string filter\" \"point\"\nMaterial \"diffuse\" \"texture reflectance\" \"img\"\nShape \"bilinearmesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0 1 1 0] \"point2 uv\" [0 0 1 0 0 1 1 1]\nMaterial \"conductor\" \"spectrum eta\" \"metal-Au-eta\" \"spectrum k\" \"metal-Au-k\" \"float roughness\" 0.04\nShape \"disk\" \"float radius\" 2\nMaterial \"coateddiffuse\" \"texture reflectance\" \"checks\"\nShape \"sphere\"\nLightSource \"spot\" \"point3 from\" [0 4 0] \"point3 to\" [0 0 0] \"float coneangle\" 40 \"float conedelta\" 10 \"rgb I\" [2 2 2] \"float scale\" 3\nLightSource \"distant\" \"point3 from\" [0 0 0] \"point3 to\" [0 -1 0] \"rgb L\" [1 1 1]\nLightSource \"infinite\" \"rgb L\" [0.1 0.2 0.3]\n";
    let d = desc(&tmp("tex.pbrt", src));
    assert!(d.warnings.is_empty(), "{:?}", d.warnings);
    assert_eq!((d.film.width, d.film.height), (32, 16));
    assert_eq!(d.shapes.len(), 3);
    assert_eq!(d.shapes[0].mesh.indices.len(), 2);
    // imagemap: pbrt looks t up flipped, so uv (0, 0) is the image's bottom-left texel (green)
    let MaterialKind::Diffuse { reflectance } = &d.materials[0].kind else {
        panic!()
    };
    let uv = d.shapes[0].mesh.uvs[0]; // our flipped v
    let c = reflectance.eval(uv + glam::Vec2::new(0.01, -0.01));
    assert!((c - glam::Vec3::Y).abs().max_element() < 0.01, "{c:?}");
    let MaterialKind::RoughConductor { alpha_u, eta, .. } = &d.materials[1].kind else {
        panic!("{:?}", d.materials[1].kind)
    };
    assert!((alpha_u.mean().x - 0.2).abs() < 1e-6); // √0.04
    assert_eq!(*eta, manylights::material::ior::conductor("Au").unwrap().0);
    // coateddiffuse with pbrt's default roughness 0: a smooth plastic
    let MaterialKind::Plastic { diffuse, .. } = &d.materials[2].kind else {
        panic!("{:?}", d.materials[2].kind)
    };
    assert!(matches!(diffuse, Texture::Checkerboard { .. }));
    assert_eq!(diffuse.mean(), glam::Vec3::new(0.5, 0.0, 0.5));
    assert_eq!(d.lights.len(), 3);
    let LightDesc::Spot {
        intensity,
        cutoff_deg,
        beam_width_deg,
        to_world,
    } = &d.lights[0]
    else {
        panic!()
    };
    assert_eq!(
        (*intensity, *cutoff_deg, *beam_width_deg),
        (glam::Vec3::splat(6.0), 40.0, 30.0)
    );
    assert!((to_world.vector(glam::Vec3::Z) - -glam::Vec3::Y).length() < 1e-5);
    assert!(
        matches!(d.lights[1], LightDesc::Directional { direction, .. } if (direction - -glam::Vec3::Y).length() < 1e-6)
    );
    assert!(
        matches!(d.lights[2], LightDesc::Constant { radiance } if radiance == glam::Vec3::new(0.1, 0.2, 0.3))
    );
}
