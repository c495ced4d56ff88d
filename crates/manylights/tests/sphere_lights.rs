//! Spherical, disk and cylinder emitters are one light each (issue 34): a room lit by
//! sphere lamps and a disk downlight, or by a mirrored tube lamp, renders the same as with
//! each lamp given as its triangles (the path tracer's means, a glossy floor included, so
//! that light sampling and hitting the lamps agree under MIS), the automatic pipeline
//! agrees with the path tracer there, lamps of one material share one mesh, and pbrt-v4's
//! quadrics are lamps as Mitsuba's are.

mod common;
use common::luminance_over_seeds;
use manylights::auto::Quality;
use manylights::session::{Method, Settings};
use std::path::Path;

/// (centre, radius, radiance) of the lamps.
const LAMPS: [([f32; 3], f32, [f32; 3]); 3] = [
    ([-0.5, 0.6, 0.2], 0.25, [6.0, 5.0, 3.0]),
    ([0.6, 0.3, -0.4], 0.08, [40.0, 40.0, 60.0]),
    ([0.0, -0.7, 0.5], 0.15, [3.0, 8.0, 3.0]),
];

/// A box room with a rough metal floor, lit by [`LAMPS`]: as spheres, or as OBJ files of
/// the same tessellation (each triangle its own light).
fn room(dir: &Path, as_triangles: bool, spheres: bool) -> std::path::PathBuf {
    let mut shapes = String::new();
    for (k, (c, r, l)) in LAMPS.iter().enumerate().filter(|_| spheres) {
        let emitter = format!(
            "<emitter type=\"area\"><rgb name=\"radiance\" value=\"{}, {}, {}\"/></emitter>",
            l[0], l[1], l[2]
        );
        if as_triangles {
            let m = manylights::geometry::shapes::sphere(glam::Vec3::from(*c), *r, 48);
            let name = format!("lamp{k}.obj");
            std::fs::write(dir.join(&name), obj_text(&m)).unwrap();
            shapes += &format!(
                "<shape type=\"obj\"><string name=\"filename\" value=\"{name}\"/><ref id=\"white\"/>{emitter}</shape>\n"
            );
        } else {
            shapes += &format!(
                "<shape type=\"sphere\"><point name=\"center\" x=\"{}\" y=\"{}\" z=\"{}\"/><float name=\"radius\" value=\"{r}\"/><ref id=\"white\"/>{emitter}</shape>\n",
                c[0], c[1], c[2]
            );
        }
    }
    // a downlight in the ceiling: a disk facing down
    let disk_xf = manylights::math::Transform::scale(glam::Vec3::splat(0.3))
        .then(&manylights::math::Transform::rotate(glam::Vec3::X, 90.0))
        .then(&manylights::math::Transform::translate(glam::Vec3::new(
            0.2, 0.97, -0.2,
        )));
    let disk_emitter =
        "<emitter type=\"area\"><rgb name=\"radiance\" value=\"9, 8, 7\"/></emitter>";
    if as_triangles {
        let mut m = manylights::geometry::shapes::disk(64);
        m.transform(&disk_xf);
        std::fs::write(dir.join("disk.obj"), obj_text(&m)).unwrap();
        shapes += &format!(
            "<shape type=\"obj\"><string name=\"filename\" value=\"disk.obj\"/><ref id=\"white\"/>{disk_emitter}</shape>\n"
        );
    } else {
        shapes += &format!(
            "<shape type=\"disk\"><transform name=\"to_world\"><scale value=\"0.3\"/><rotate x=\"1\" angle=\"90\"/><translate x=\"0.2\" y=\"0.97\" z=\"-0.2\"/></transform><ref id=\"white\"/>{disk_emitter}</shape>\n"
        );
    }
    let path = dir.join(if as_triangles {
        "triangles.xml"
    } else {
        "spheres.xml"
    });
    std::fs::write(&path, room_xml(&shapes)).unwrap();
    path
}

/// The box room with a rough metal floor around `shapes`.
fn room_xml(shapes: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
  <sensor type="perspective"><float name="fov" value="50"/>
    <transform name="to_world"><lookat origin="0, 0, 3.4" target="0, 0, 0" up="0, 1, 0"/></transform>
    <film type="hdrfilm"><integer name="width" value="24"/><integer name="height" value="24"/></film></sensor>
  <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.7, 0.7, 0.7"/></bsdf>
  <bsdf type="roughconductor" id="metal"><float name="alpha" value="0.08"/></bsdf>
  <shape type="rectangle"><transform name="to_world"><rotate x="1" angle="-90"/><translate y="-1"/></transform><ref id="metal"/></shape>
  <shape type="rectangle"><transform name="to_world"><translate z="-1"/></transform><ref id="white"/></shape>
  <shape type="rectangle"><transform name="to_world"><rotate x="1" angle="90"/><translate y="1"/></transform><ref id="white"/></shape>
  <shape type="rectangle"><transform name="to_world"><rotate y="1" angle="90"/><translate x="-1"/></transform><ref id="white"/></shape>
  <shape type="rectangle"><transform name="to_world"><rotate y="1" angle="-90"/><translate x="1"/></transform><ref id="white"/></shape>
{shapes}</scene>"#
    )
}

/// An OBJ file of a mesh's triangles.
fn obj_text(m: &manylights::geometry::Mesh) -> String {
    let mut obj = String::new();
    for p in &m.positions {
        obj += &format!("v {} {} {}\n", p.x, p.y, p.z);
    }
    for t in &m.indices {
        obj += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    obj
}

fn mean_over_seeds(scene: &manylights::scene::Scene, method: &Method, spp: u32) -> (f64, f64) {
    let mut s = Settings::new(method.clone());
    s.spp = Some(spp);
    luminance_over_seeds(scene, &s, 4)
}

#[test]
fn sphere_lamps_render_as_their_triangles_do() {
    let dir = std::env::temp_dir().join(format!("ml-sphere-lights-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let load = |p: &Path| manylights::scene::load(p, &Default::default()).unwrap();
    let spheres = load(&room(&dir, false, true));
    let tris = load(&room(&dir, true, true));
    assert_eq!(spheres.lights.len(), 4, "one light per lamp");
    assert_eq!(tris.lights.len(), 3 * 9024 + 64); // (48 rings of 96, the poles fans)
                                                  // the lamps share one mesh of their material, placed three times
    assert_eq!(spheres.geometry.objects.len(), 2);
    assert_eq!(spheres.geometry.instances.len(), 4);
    let (a, ea) = mean_over_seeds(&spheres, &Method::Path, 256);
    let (b, eb) = mean_over_seeds(&tris, &Method::Path, 256);
    // (the tessellation's area is 0.1% below the sphere's)
    let tol = 3.0 * (ea * ea + eb * eb).sqrt() + 0.004 * b;
    assert!((a - b).abs() < tol, "spheres {a} vs triangles {b} (±{tol})");
    // the automatic pipeline's virtual lights leave the spheres as particles do
    let (c, ec) = mean_over_seeds(&spheres, &Method::Auto(Quality::Preview), 4);
    let tol = 3.0 * (ea * ea + ec * ec).sqrt() + 0.01 * a;
    assert!((c - a).abs() < tol, "auto {c} vs path {a} (±{tol})");
    // the downlight alone (it is a small part of the room's light above)
    let (a, ea) = mean_over_seeds(&load(&room(&dir, false, false)), &Method::Path, 256);
    let (b, eb) = mean_over_seeds(&load(&room(&dir, true, false)), &Method::Path, 256);
    let tol = 3.0 * (ea * ea + eb * eb).sqrt() + 0.002 * b;
    assert!(
        (a - b).abs() < tol,
        "disk {a} vs its triangles {b} (±{tol})"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A sphere lamp of the world keeps no triangles in the description (the build makes one
/// mesh for all lamps of a material); any other sphere — plain, flipped, textured, in a
/// shape group — is tessellated by the loader as before, and `tessellated()` gives a
/// lamp's triangles to whoever needs them (export, the default camera).
#[test]
fn the_loader_leaves_sphere_lamps_to_the_build() {
    let dir = std::env::temp_dir().join(format!("ml-lamp-desc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let lamp = r#"<emitter type="area"><rgb name="radiance" value="5"/></emitter>"#;
    let text = format!(
        r#"<scene version="3.0.0">
<shape type="sphere"><point name="center" x="0" y="1" z="0"/><float name="radius" value="0.2"/>{lamp}</shape>
<shape type="sphere"><float name="radius" value="0.5"/></shape>
<shape type="sphere"><boolean name="flip_normals" value="true"/>{lamp}</shape>
<shape type="sphere"><emitter type="area"><texture type="checkerboard" name="radiance"/></emitter></shape>
<shape type="shapegroup" id="g"><shape type="sphere">{lamp}</shape></shape>
<shape type="instance"><ref id="g"/></shape>
</scene>"#
    );
    let p = dir.join("s.xml");
    std::fs::write(&p, text).unwrap();
    let d = manylights::scene::load_desc(&p, &Default::default()).unwrap();
    let tris: Vec<usize> = d.shapes.iter().map(|s| s.mesh.indices.len()).collect();
    let full = manylights::geometry::shapes::sphere(glam::Vec3::ZERO, 1.0, 48)
        .indices
        .len();
    assert_eq!(tris, vec![0, full, full, full], "{tris:?}");
    assert_eq!(d.groups[0].shapes[0].mesh.indices.len(), full);
    assert_eq!(d.shapes[0].tessellated().indices.len(), full);
    let b = d.shapes[0].tessellated().bounds();
    assert!((b.max.y - 1.2).abs() < 1e-4 && (b.min.y - 0.8).abs() < 1e-4);
    let s = manylights::scene::build::build(d).unwrap();
    let spheres = (0..s.lights.len())
        .filter(|&i| matches!(s.lights.lights[i], manylights::light::Light::Sphere { .. }))
        .count();
    // the world lamp and the instanced one are one light each
    assert_eq!(spheres, 2);
}

/// A tube lamp (a Mitsuba `cylinder`, mirrored by its `to_world`) renders as its
/// triangles do, by the path tracer and by the automatic pipeline's virtual lights.
#[test]
fn a_tube_lamp_renders_as_its_triangles_do() {
    let dir = std::env::temp_dir().join(format!("ml-tube-lamp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let emitter = r#"<emitter type="area"><rgb name="radiance" value="12, 10, 7"/></emitter>"#;
    let tube = format!(
        r#"<shape type="cylinder"><point name="p0" x="-0.6" y="-0.9" z="-0.3"/><point name="p1" x="-0.3" y="0.5" z="-0.5"/><float name="radius" value="0.06"/>
  <transform name="to_world"><scale x="-1"/><translate x="0.1"/></transform><ref id="white"/>{emitter}</shape>"#
    );
    let analytic = dir.join("tube.xml");
    std::fs::write(&analytic, room_xml(&tube)).unwrap();
    // the same tessellation as the loader's, each triangle a light
    let desc = manylights::scene::load_desc(&analytic, &Default::default()).unwrap();
    let shape = desc.shapes.last().unwrap();
    assert!(matches!(
        shape.analytic,
        Some(manylights::scene::desc::Analytic::Cylinder(_))
    ));
    let mut m = shape.mesh.clone();
    m.transform(&shape.to_world);
    std::fs::write(dir.join("tube.obj"), obj_text(&m)).unwrap();
    let triangles = dir.join("tube-triangles.xml");
    let obj = format!(
        r#"<shape type="obj"><string name="filename" value="tube.obj"/><ref id="white"/>{emitter}</shape>"#
    );
    std::fs::write(&triangles, room_xml(&obj)).unwrap();
    let load = |p: &Path| manylights::scene::load(p, &Default::default()).unwrap();
    let (one, tris) = (load(&analytic), load(&triangles));
    assert_eq!(one.lights.len(), 1);
    assert!(matches!(
        one.lights.lights[0],
        manylights::light::Light::Cylinder { .. }
    ));
    assert_eq!(tris.lights.len(), 128);
    let (a, ea) = mean_over_seeds(&one, &Method::Path, 256);
    let (b, eb) = mean_over_seeds(&tris, &Method::Path, 256);
    let tol = 3.0 * (ea * ea + eb * eb).sqrt() + 0.002 * b;
    assert!(
        (a - b).abs() < tol,
        "tube {a} vs its triangles {b} (±{tol})"
    );
    let (c, ec) = mean_over_seeds(&one, &Method::Auto(Quality::Preview), 4);
    let tol = 3.0 * (ea * ea + ec * ec).sqrt() + 0.01 * a;
    assert!((c - a).abs() < tol, "auto {c} vs path {a} (±{tol})");
    std::fs::remove_dir_all(&dir).ok();
}

/// pbrt-v4's sphere, disk and cylinder area lights are one light each where their normals
/// face outwards; reversed, they stay their triangles. A world sphere lamp keeps no
/// triangles in the description.
#[test]
fn pbrt_quadric_lamps_are_one_light_each() {
    let dir = std::env::temp_dir().join(format!("ml-pbrt-lamps-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = r#"LookAt 0 0 5  0 0 0  0 1 0
Camera "perspective" "float fov" 40
Film "rgb" "integer xresolution" 8 "integer yresolution" 8
WorldBegin
AttributeBegin
  AreaLightSource "diffuse" "rgb L" [4 4 4]
  Translate -1 0 0
  Shape "sphere" "float radius" 0.3
AttributeEnd
AttributeBegin
  AreaLightSource "diffuse" "rgb L" [4 4 4]
  Translate 0 1 0
  Rotate 90 1 0 0
  Shape "disk" "float radius" 0.4 "float height" 0.1
AttributeEnd
AttributeBegin
  AreaLightSource "diffuse" "rgb L" [4 4 4]
  Translate 1 0 0
  Shape "cylinder" "float radius" 0.1 "float zmin" -0.5 "float zmax" 0.5
AttributeEnd
AttributeBegin
  AreaLightSource "diffuse" "rgb L" [4 4 4]
  ReverseOrientation
  Translate 0 -1 0
  Shape "cylinder" "float radius" 0.1
AttributeEnd
Shape "trianglemesh" "point3 P" [-3 -2 -3 3 -2 -3 3 -2 3] "integer indices" [0 1 2]
"#;
    let p = dir.join("lamps.pbrt");
    std::fs::write(&p, text).unwrap();
    let d = manylights::scene::load_desc(&p, &Default::default()).unwrap();
    assert_eq!(
        d.shapes[0].mesh.indices.len(),
        0,
        "the sphere lamp's triangles are the build's"
    );
    let s = manylights::scene::build::build(d).unwrap();
    let names: Vec<&str> = s
        .lights
        .lights
        .iter()
        .map(|l| match l {
            manylights::light::Light::Sphere { .. } => "sphere",
            manylights::light::Light::Disk { .. } => "disk",
            manylights::light::Light::Cylinder { .. } => "cylinder",
            manylights::light::Light::Triangle { .. } => "triangle",
            _ => "other",
        })
        .collect();
    let count = |n: &str| names.iter().filter(|&&x| x == n).count();
    assert_eq!(
        [
            count("sphere"),
            count("disk"),
            count("cylinder"),
            count("triangle")
        ],
        [1, 1, 1, 128],
        "the reversed cylinder stays its 128 triangles: {names:?}"
    );
    // the disk sits at its height along its +z (here -y after the rotation), facing +z
    let Some(manylights::light::Light::Disk { center, a, b, .. }) = s
        .lights
        .lights
        .iter()
        .find(|l| matches!(l, manylights::light::Light::Disk { .. }))
    else {
        unreachable!()
    };
    assert!(
        (*center - glam::Vec3::new(0.0, 0.9, 0.0)).length() < 1e-5,
        "{center}"
    );
    assert!(a.cross(*b).normalize().dot(glam::Vec3::NEG_Y) > 0.999);
    std::fs::remove_dir_all(&dir).ok();
}
