//! Spherical and disk emitters are one light each (issue 34): a room lit by sphere lamps
//! and a disk downlight renders the same as with each lamp given as its triangles (the path tracer's means, a glossy floor
//! included, so that light sampling and hitting the lamps agree under MIS), the automatic
//! pipeline agrees with the path tracer there, and lamps of one material share one mesh.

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
            let mut obj = String::new();
            for p in &m.positions {
                obj += &format!("v {} {} {}\n", p.x, p.y, p.z);
            }
            for t in &m.indices {
                obj += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
            }
            let name = format!("lamp{k}.obj");
            std::fs::write(dir.join(&name), obj).unwrap();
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
        let mut obj = String::new();
        for p in &m.positions {
            obj += &format!("v {} {} {}\n", p.x, p.y, p.z);
        }
        for t in &m.indices {
            obj += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
        }
        std::fs::write(dir.join("disk.obj"), obj).unwrap();
        shapes += &format!(
            "<shape type=\"obj\"><string name=\"filename\" value=\"disk.obj\"/><ref id=\"white\"/>{disk_emitter}</shape>\n"
        );
    } else {
        shapes += &format!(
            "<shape type=\"disk\"><transform name=\"to_world\"><scale value=\"0.3\"/><rotate x=\"1\" angle=\"90\"/><translate x=\"0.2\" y=\"0.97\" z=\"-0.2\"/></transform><ref id=\"white\"/>{disk_emitter}</shape>\n"
        );
    }
    let xml = format!(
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
    );
    let path = dir.join(if as_triangles {
        "triangles.xml"
    } else {
        "spheres.xml"
    });
    std::fs::write(&path, xml).unwrap();
    path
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
