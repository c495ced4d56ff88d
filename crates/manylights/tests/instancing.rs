//! Mitsuba shapegroups and instances: a shape's own transform inside a group, and scenes
//! whose only geometry is instanced (the world object is empty).

use glam::Vec3;
use manylights::geometry::Ray;
use manylights::scene::{self, LoadOptions};
use std::path::PathBuf;

fn write(name: &str, xml: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ml-instancing-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join(name);
    std::fs::write(&p, xml).unwrap();
    p
}

fn scene_with(instances: &[f32]) -> String {
    let mut s = String::from(
        r#"<scene version="3.0.0">
  <shape type="shapegroup" id="g">
    <shape type="rectangle"><transform name="to_world"><translate x="10"/></transform></shape>
  </shape>
"#,
    );
    for y in instances {
        s += &format!(
            r#"  <shape type="instance"><ref id="g"/><transform name="to_world"><translate y="{y}"/></transform></shape>
"#
        );
    }
    s + "  <emitter type=\"constant\"/>\n</scene>\n"
}

#[test]
fn one_instance_of_a_transformed_group_shape() {
    for (name, ys) in [("one.xml", vec![0.0]), ("two.xml", vec![0.0, 5.0])] {
        let p = write(name, &scene_with(&ys));
        let s = scene::load(&p, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
        let b = s.geometry.bounds;
        assert!(
            (b.min.x - 9.0).abs() < 1e-4 && (b.max.x - 11.0).abs() < 1e-4,
            "{name}: {b:?}"
        );
        for &y in &ys {
            // the rectangle lies in z = 0, facing +z, at x ∈ [9, 11], y ∈ [y − 1, y + 1]
            let ray = Ray::new(Vec3::new(10.0, y, 3.0), -Vec3::Z, f32::INFINITY);
            let si = s
                .intersect(&ray)
                .unwrap_or_else(|| panic!("{name}: no hit at y = {y}"));
            assert!(
                (si.p - Vec3::new(10.0, y, 0.0)).length() < 1e-4,
                "{name}: {:?}",
                si.p
            );
            assert!(s.occluded(&Ray::new(Vec3::new(10.0, y, 3.0), -Vec3::Z, 10.0)));
        }
        // where the group's shape would be without its own transform: nothing
        assert!(s
            .intersect(&Ray::new(Vec3::new(0.0, 0.0, 3.0), -Vec3::Z, f32::INFINITY))
            .is_none());
    }
}
