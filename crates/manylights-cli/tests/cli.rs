//! The command line on good and bad input: every failure is one clear line and a non-zero
//! exit, and nothing half-written is left behind.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_manylights"))
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ml-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs and returns (exit code, stderr).
fn run(args: &[&str]) -> (i32, String, String) {
    let out = bin().args(args).output().expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).to_string(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().to_string()
}

fn scene_xml(body: &str) -> String {
    format!(
        r#"<?xml version="1.0"?>
<scene version="3.0.0">
  <sensor type="perspective">
    <float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
    <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="24"/></film>
    <sampler type="independent"><integer name="sample_count" value="2"/></sampler>
  </sensor>
{body}
</scene>"#
    )
}

fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.contains(".tmp"))
        .collect()
}

#[test]
fn renders_the_bundled_scene_and_writes_exr_and_png() {
    let d = tmpdir("ok");
    let out = d.join("cbox.exr");
    let scene = repo().join("scenes/cbox/cbox.xml");
    let (code, _, err) = run(&[
        "render",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--spp",
        "2",
        "--res",
        "64x64",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.exists() && d.join("cbox.png").exists());
    assert!(err.contains("rays/s"), "{err}");
    let img = manylights::image::Image::read(&out, false).unwrap();
    assert_eq!((img.width, img.height), (64, 64));
    assert!(img.mean().x > 0.05);
    // compare against itself: zero error
    let (code, stdout, _) = run(&[
        "compare",
        out.to_str().unwrap(),
        out.to_str().unwrap(),
        "--error-map",
        d.join("e.png").to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    assert!(stdout.contains("relMSE 0.0000e0"), "{stdout}");
    assert!(d.join("e.png").exists());
    let (code, stdout, _) = run(&["info", scene.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("triangles   36")
            && stdout.contains("2 area")
            && stdout.contains("sampler     independent (as the scene names)"),
        "{stdout}"
    );
    assert!(leftovers(&d).is_empty());
}

#[test]
fn info_counts_normal_mapped_meshes() {
    let scene = repo().join("scenes/gltf/WaterBottle/glTF/WaterBottle.gltf");
    let (code, stdout, err) = run(&["info", scene.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(
        stdout.contains("meshes      1 (1 normal-mapped, 0 alpha-tested)"),
        "{stdout}"
    );
}

/// `manylights info scene | head -0`: the reader is gone before the first line is written;
/// the command ends quietly, without a panic message.
#[test]
fn a_closed_pipe_ends_output_quietly() {
    let scene = repo().join("scenes/cbox/cbox.xml");
    let mut child = bin()
        .args(["info", scene.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("runs");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("ends");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.code(), Some(0), "{err}");
}

fn expect_error(args: &[&str], needles: &[&str]) {
    let (code, _, err) = run(args);
    assert_ne!(code, 0, "should fail: {args:?}");
    let last = err.lines().last().unwrap_or("");
    assert!(last.starts_with("error: "), "{err}");
    for n in needles {
        assert!(err.contains(n), "expected '{n}' in: {err}");
    }
}

#[test]
fn bad_input_gives_one_clear_line() {
    let d = tmpdir("bad");
    let out = d.join("o.exr");
    let o = out.to_str().unwrap();
    // malformed XML names the line
    let f = write(
        &d,
        "malformed.xml",
        "<scene version=\"3.0.0\">\n<shape type=\"cube\">\n</scene>\n",
    );
    expect_error(
        &["render", &f, "-o", o],
        &["malformed.xml:3", "malformed XML"],
    );
    // missing mesh file names it
    let f = write(
        &d,
        "nomesh.xml",
        &scene_xml(r#"<shape type="obj"><string name="filename" value="missing.obj"/></shape>"#),
    );
    expect_error(&["render", &f, "-o", o], &["missing.obj", "not found"]);
    // unknown reference
    let f = write(
        &d,
        "badref.xml",
        &scene_xml(r#"<shape type="cube"><ref id="nope"/></shape>"#),
    );
    expect_error(&["render", &f, "-o", o], &["unknown id 'nope'"]);
    // bad numbers, with the line
    let f = write(
        &d,
        "badnum.xml",
        &scene_xml(r#"<shape type="sphere"><float name="radius" value="big"/></shape>"#),
    );
    expect_error(
        &["render", &f, "-o", o],
        &["badnum.xml:9", "'big' is not a number"],
    );
    // zero and absurd resolutions, zero spp
    let ok = repo().join("scenes/cbox/cbox.xml");
    let okp = ok.to_str().unwrap();
    expect_error(
        &["render", okp, "-o", o, "--res", "0x10"],
        &["at least one pixel"],
    );
    expect_error(
        &["render", okp, "-o", o, "--res", "100000x100000"],
        &["too large"],
    );
    expect_error(&["render", okp, "-o", o, "--spp", "0"], &["at least 1"]);
    let (code, _, _) = run(&["render", okp, "-o", o, "--spp", "-3"]);
    assert_ne!(code, 0);
    let f = write(
        &d,
        "hugefilm.xml",
        &scene_xml("").replace("value=\"32\"", "value=\"9000000\""),
    );
    expect_error(&["render", &f, "-o", o], &["too large"]);
    // unwritable output
    expect_error(
        &["render", okp, "-o", "/nonexistent-dir/x.exr", "--spp", "1"],
        &["does not exist"],
    );
    // recursive include
    let a = write(
        &d,
        "a.xml",
        "<scene version=\"3.0.0\"><include filename=\"b.xml\"/></scene>",
    );
    write(
        &d,
        "b.xml",
        "<scene version=\"3.0.0\"><include filename=\"a.xml\"/></scene>",
    );
    expect_error(&["render", &a, "-o", o], &["recursive include"]);
    // unknown format, missing file
    let f = write(&d, "scene.txt", "hello");
    expect_error(&["render", &f, "-o", o], &["unknown scene format"]);
    expect_error(&["render", "/no/such/scene.xml", "-o", o], &["not found"]);
    // a parameter with no value
    let f = write(
        &d,
        "param.xml",
        &scene_xml(r#"<shape type="sphere"><float name="radius" value="$r"/></shape>"#),
    );
    expect_error(&["render", &f, "-o", o], &["$r has no value"]);
    // ... which -D supplies
    let (code, _, err) = run(&["render", &f, "-o", o, "-D", "r=0.5", "-q"]);
    assert_eq!(code, 0, "{err}");
    assert!(!leftovers(&d).iter().any(|n| n.contains("o.exr")));
}

#[test]
fn degenerate_geometry_and_nan_vertices_are_dropped_with_warnings() {
    let d = tmpdir("nan");
    write(
        &d,
        "m.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 0 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\nf 1 2 5\n",
    );
    let f = write(
        &d,
        "nan.xml",
        &scene_xml(
            r#"<shape type="obj"><string name="filename" value="m.obj"/></shape>
<emitter type="constant"><rgb name="radiance" value="1"/></emitter>"#,
        ),
    );
    let out = d.join("nan.exr");
    let (code, _, err) = run(&["render", &f, "-o", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("non-finite") && err.contains("degenerate"),
        "{err}"
    );
    let img = manylights::image::Image::read(&out, false).unwrap();
    assert_eq!(img.count_non_finite(), 0);
}

#[test]
fn an_empty_scene_renders_black_and_many_light_methods_refuse_a_dark_one() {
    let d = tmpdir("empty");
    let f = write(&d, "empty.xml", &scene_xml(""));
    let out = d.join("e.exr");
    let (code, _, err) = run(&["render", &f, "-o", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("no geometry") && err.contains("no emitters"),
        "{err}"
    );
    let img = manylights::image::Image::read(&out, false).unwrap();
    assert_eq!(img.mean().to_array(), [0.0; 3]);
    // and every many-light method: no lights to sum is an error naming the method, not a
    // black image (nor a panic)
    let lit_nothing = write(
        &d,
        "dark.xml",
        &scene_xml("<shape type=\"rectangle\"><bsdf type=\"diffuse\"/></shape>"),
    );
    for m in [
        "ir",
        "lightcuts",
        "mdlc",
        "mrcs",
        "lightslice",
        "visclust",
        "kmeans-vis",
    ] {
        let (code, _, err) = run(&[
            "render",
            &lit_nothing,
            "-o",
            out.to_str().unwrap(),
            "--integrator",
            m,
            "--res",
            "8x8",
        ]);
        assert_ne!(code, 0, "{m}: {err}");
        assert!(err.contains("no emitters") && err.contains(m), "{m}: {err}");
    }
}

#[test]
fn unknown_and_unused_parameters_are_reported_with_their_line() {
    let d = tmpdir("unused");
    let f = write(
        &d,
        "u.xml",
        &scene_xml(
            r#"<shape type="cube"><bsdf type="diffuse"><float name="roughness" value="0.3"/></bsdf></shape>
<shape type="teapot"/>
<emitter type="constant"/>"#,
        ),
    );
    let (code, _, err) = run(&["render", &f, "-o", d.join("u.exr").to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("u.xml:9") && err.contains("unused parameter 'roughness'"),
        "{err}"
    );
    assert!(
        err.contains("u.xml:10") && err.contains("'teapot' is not supported"),
        "{err}"
    );
}

#[test]
fn mitsuba_06_scene_loads_with_camel_case_names() {
    let d = tmpdir("v06");
    let f = write(
        &d,
        "old.xml",
        r#"<?xml version="1.0"?>
<scene version="0.6.0">
  <default name="spp" value="2"/>
  <integrator type="path"><integer name="maxDepth" value="3"/></integrator>
  <sensor type="perspective">
    <float name="fov" value="40"/>
    <transform name="toWorld"><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="$spp"/></sampler>
    <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/><boolean name="banner" value="false"/></film>
  </sensor>
  <bsdf type="roughplastic" id="p"><float name="intIOR" value="1.5"/><rgb name="diffuseReflectance" value="0.5"/><string name="distribution" value="ggx"/></bsdf>
  <shape type="cube"><ref id="p"/></shape>
  <shape type="rectangle"><transform name="toWorld"><translate z="3"/></transform><emitter type="area"><spectrum name="radiance" value="5"/></emitter></shape>
</scene>"#,
    );
    let (code, stdout, err) = run(&["info", &f]);
    assert_eq!(code, 0, "{err}");
    assert!(
        stdout.contains("max_depth 3")
            && stdout.contains("1 roughplastic")
            && stdout.contains("warnings    0"),
        "{stdout}"
    );
}

#[test]
fn every_many_light_integrator_renders_and_bad_options_are_refused() {
    let d = tmpdir("many");
    let scene = repo().join("scenes/cbox/cbox.xml");
    let s = scene.to_str().unwrap();
    for &m in manylights::session::MANY_LIGHT_INTEGRATORS {
        let out = d.join(format!("{m}.exr"));
        let (code, _, err) = run(&[
            "render",
            s,
            "-o",
            out.to_str().unwrap(),
            "--integrator",
            m,
            "--vpls",
            "600",
            "--res",
            "24x24",
            "--spp",
            "1",
        ]
        .into_iter()
        .chain(
            if matches!(m, "mrcs" | "lightslice" | "visclust" | "kmeans-vis") {
                vec!["--rows", "40", "--columns", "80"]
            } else {
                vec![]
            },
        )
        .collect::<Vec<_>>());
        assert_eq!(code, 0, "{m}: {err}");
        let img = manylights::image::Image::read(&out, false).unwrap();
        assert!(img.mean().x > 0.05 && img.mean().is_finite(), "{m}");
    }
    let o = d.join("x.exr");
    let o = o.to_str().unwrap();
    let base = ["render", s, "-o", o, "--res", "8x8", "--integrator"];
    let with = |extra: &[&'static str]| -> Vec<&str> {
        base.iter().copied().chain(extra.iter().copied()).collect()
    };
    expect_error(
        &with(&["mrcs", "--budget", "speed:3"]),
        &["--budget", "speed"],
    );
    expect_error(&with(&["mrcs", "--budget", "time:-1"]), &["positive"]);
    expect_error(
        &with(&["lightslice", "--budget", "time:1"]),
        &["--budget", "mrcs", "lightslice"],
    );
    expect_error(&with(&["mrcs", "--compensate"]), &["--compensate"]);
    expect_error(&with(&["visclust", "--columns", "0"]), &["--columns"]);
    expect_error(&with(&["slc", "--max-cut", "0"]), &["--max-cut"]);
    expect_error(
        &with(&["mdlc", "--reconstruct"]),
        &["--reconstruct", "lightcuts"],
    );
    // reconstruction cuts render (an image width that the grid spacing does not divide)
    let r = d.join("rec.exr");
    let (code, _, err) = run(&[
        "render",
        s,
        "-o",
        r.to_str().unwrap(),
        "--integrator",
        "lightcuts",
        "--reconstruct",
        "--vpls",
        "600",
        "--res",
        "23x9",
        "--spp",
        "2",
    ]);
    assert_eq!(code, 0, "--reconstruct: {err}");
    let img = manylights::image::Image::read(&r, false).unwrap();
    assert!(img.mean().x > 0.05 && img.mean().is_finite());
    assert!(leftovers(&d).is_empty());
}

#[test]
fn export_writes_the_loaded_scene_as_json_and_ply() {
    let d = tmpdir("export");
    let out = d.join("cbox");
    let scene = repo().join("scenes/cbox/cbox.xml");
    let (code, _, err) = run(&[
        "export",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--res",
        "64x48",
        "--spp",
        "8",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("exported 36 triangles"), "{err}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("scene.json")).unwrap()).unwrap();
    assert_eq!(j["format"], "manylights-export 1");
    assert_eq!(j["resolution"], serde_json::json!([64, 48]));
    assert_eq!(j["spp"], 8);
    assert_eq!(j["integrator"]["max_depth"], 8);
    assert_eq!(j["triangles"], 36);
    // camera at z = 3.9 looking down -z; fov_axis "smaller" is y for a wide image
    let cam = &j["camera"];
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    assert!((f(&cam["origin"][2]) - 3.9).abs() < 1e-5);
    assert!((f(&cam["forward"][2]) + 1.0).abs() < 1e-6);
    assert!((f(&cam["fov_y_deg"]) - 39.3077).abs() < 1e-3, "{cam}");
    assert!((f(&cam["tan_half"][0]) / f(&cam["tan_half"][1]) - 64.0 / 48.0).abs() < 1e-5);
    assert_eq!(j["filter"]["type"], "box");
    // every mesh file is a binary PLY with the triangles the JSON lists; one emits
    let meshes = j["meshes"].as_array().unwrap();
    let mut tris = 0;
    let mut emitters = 0;
    for m in meshes {
        let bytes = std::fs::read(out.join(m["file"].as_str().unwrap())).unwrap();
        let head = String::from_utf8_lossy(&bytes[..bytes.len().min(512)]).to_string();
        assert!(head.starts_with("ply\nformat binary_little_endian 1.0\n"));
        let n = m["triangles"].as_u64().unwrap();
        assert!(head.contains(&format!("element face {n}\n")), "{head}");
        tris += n;
        if !m["emission"].is_null() {
            emitters += 1;
            assert_eq!(n, 2);
            assert!((f(&m["emission"]["radiance"]["rgb"][0]) - 18.387).abs() < 1e-3);
            assert_eq!(m["emission"]["two_sided"], false);
        }
    }
    assert_eq!(tris, 36);
    assert_eq!(emitters, 1);
    let mats = j["materials"].as_array().unwrap();
    assert!(mats.iter().all(|m| m["type"] == "diffuse"));

    // bad arguments: one clear line each
    let o = out.to_str().unwrap();
    let s = scene.to_str().unwrap();
    expect_error(
        &["export", "nope.xml", "--out", o],
        &["nope.xml", "not found"],
    );
    expect_error(&["export", s, "--out", o, "--res", "64"], &["--res"]);
    expect_error(&["export", s, "--out", o, "--spp", "0"], &["--spp"]);
    let file = write(&d, "file.txt", "x");
    expect_error(&["export", s, "--out", &file], &["not a directory"]);
    let _ = std::fs::remove_dir_all(&d);
}

/// Ctrl-C stops a render between tiles: the exit code is 130, the message says so, and no
/// file is written under the output name (nor a temporary one beside it).
#[test]
fn an_interrupted_render_writes_nothing() {
    let d = tmpdir("sigint");
    let out = d.join("o.exr");
    let scene = repo().join("scenes/cbox/cbox.xml");
    let child = bin()
        .args([
            "render",
            scene.to_str().unwrap(),
            "--integrator",
            "path",
            "--spp",
            "100000",
            "-o",
            out.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("runs");
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(killed.success());
    let t0 = std::time::Instant::now();
    let o = child.wait_with_output().expect("exits");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        t0.elapsed().as_secs_f64() < 30.0,
        "took {:?} to stop",
        t0.elapsed()
    );
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("interrupted") && err.contains("nothing written"),
        "{err}"
    );
    let names: Vec<String> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    assert!(names.is_empty(), "left behind: {names:?}");
}

/// Options that do not apply to the integrator, or cannot go together, are errors naming
/// them (they were silently ignored before the session checked them).
#[test]
fn options_that_do_not_apply_are_errors() {
    let d = tmpdir("notfor");
    let o = d.join("o.exr");
    let o = o.to_str().unwrap();
    let scene = repo().join("scenes/cbox/cbox.xml");
    let sc = scene.to_str().unwrap();
    expect_error(
        &[
            "render",
            sc,
            "-o",
            o,
            "--integrator",
            "mdlc",
            "--reconstruct",
        ],
        &["reconstruct", "mdlc"],
    );
    expect_error(
        &[
            "render",
            sc,
            "-o",
            o,
            "--integrator",
            "path",
            "--vpls",
            "1000",
        ],
        &["vpls", "path"],
    );
    expect_error(
        &[
            "render",
            sc,
            "-o",
            o,
            "--integrator",
            "visclust",
            "--compensate",
        ],
        &["compensate", "visclust"],
    );
    expect_error(
        &[
            "render",
            sc,
            "-o",
            o,
            "--integrator",
            "lightcuts",
            "--error",
            "2",
        ],
        &["error 2", "(0, 1)"],
    );
    expect_error(&["render", sc, "-o", o, "--time", "0"], &["time 0"]);
    assert!(std::fs::read_dir(&d).unwrap().next().is_none());
}
