//! pbrt-v4's goniometric and projection lights: their images land where pbrt puts them,
//! `power` normalises them as pbrt-v4 does, bad input is an error naming the file and
//! line, and instant radiosity (their particles and their one virtual light each) agrees
//! with the path tracer on a room they light.

mod common;
use common::profiled::{diagram, room, slide, DEFAULT_LIGHTS};
use common::*;
use glam::Vec3;
use manylights::light::profile::equal_area_sphere_to_square;
use manylights::scene;

#[test]
fn images_land_where_pbrt_puts_them() {
    let s = scene::load(&room("conv", 16, DEFAULT_LIGHTS), &Default::default()).unwrap();
    assert!(
        s.warnings
            .iter()
            .all(|w| !w.message.contains("not supported")),
        "{:?}",
        s.warnings
    );

    // projector at (0, 0.9, −0.2) looking down (Rotate 90 about x takes +z to −y and +y to
    // +z): fov 60 across the slide's shorter side, its top row towards +z, its left column
    // towards −x
    let (pid, _) = find_light(&s, "projection");
    let (half_h, half_w) = (
        30f32.to_radians().tan(),
        30f32.to_radians().tan() * 8.0 / 6.0,
    );
    let origin = Vec3::new(0.0, 0.9, -0.2);
    for (px, py) in [(0usize, 0usize), (7, 0), (3, 5), (5, 2)] {
        let x = (2.0 * (px as f32 + 0.5) / 8.0 - 1.0) * half_w;
        let y = (1.0 - 2.0 * (py as f32 + 0.5) / 6.0) * half_h;
        let dir = Vec3::new(x, -1.0, y); // local (x, y, 1) in world axes
        let p = origin + dir * 0.6;
        let want = slide().get(px, py) * 1.5 / (dir * 0.6).length_squared();
        let got = li_at(&s, pid, p);
        assert!(
            close(got, want, 1e-4),
            "pixel ({px}, {py}): {got} vs {want}"
        );
    }
    // nothing behind the projector or outside its window
    assert_eq!(
        li_at(&s, pid, origin + Vec3::new(0.0, 0.05, 0.0)),
        Vec3::ZERO
    );
    assert_eq!(
        li_at(&s, pid, origin + Vec3::new(0.9, -0.1, 0.0)),
        Vec3::ZERO
    );

    // goniometric diagram at (−0.5, 0.3, −0.4) turned 30° about z: pbrt looks the light-space
    // direction (x, y, z) up at the equal-area square of (x, z, y), channels averaged
    let (gid, _) = find_light(&s, "goniometric");
    let origin = Vec3::new(-0.5, 0.3, -0.4);
    let rot = glam::Mat3::from_rotation_z(30f32.to_radians());
    let img = diagram();
    for l in [
        Vec3::new(0.3, 1.0, 0.2),
        Vec3::new(-0.7, 0.1, 0.4),
        Vec3::new(0.2, -0.6, -0.5),
        Vec3::new(0.05, 0.02, -1.0),
    ] {
        let l = l.normalize();
        let st = equal_area_sphere_to_square(Vec3::new(l.x, l.z, l.y));
        let (ix, iy) = (
            ((st.x * 16.0) as usize).min(15),
            ((st.y * 16.0) as usize).min(15),
        );
        let c = img.get(ix, iy);
        let grey = (c.x + c.y + c.z) / 3.0;
        let want = Vec3::new(1.0, 0.8, 0.6) * 0.4 * grey / 0.25;
        let got = li_at(&s, gid, origin + rot * l * 0.5);
        assert!(close(got, want, 1e-4), "direction {l}: {got} vs {want}");
    }
}

#[test]
fn power_is_normalised_as_pbrt_v4() {
    let lights = r#"AttributeBegin
  Translate 0 0.9 0
  Rotate 90 1 0 0
  LightSource "projection" "string filename" "slide.exr" "float fov" 45 "float scale" 3 "float power" 20
AttributeEnd
LightSource "goniometric" "string filename" "diagram.exr" "rgb I" [1 0.8 0.6] "float scale" 0.4 "float power" 10
"#;
    let s = scene::load(&room("power", 8, lights), &Default::default()).unwrap();
    assert!(s.warnings.iter().all(|w| !w.message.contains("power")));
    // pbrt-v4 multiplies its scale by power / k_e, so the light emits scale × power.
    // projection: k_e is the luminance of the slide's integral
    let (pid, _) = find_light(&s, "projection");
    let lum = manylights::math::luminance(s.lights.power(pid));
    assert!((lum - 3.0 * 20.0).abs() < 1e-3 * 60.0, "{lum}");
    // goniometric: k_e is the grey diagram's integral, so the power is I × scale × power
    let (gid, _) = find_light(&s, "goniometric");
    let p = s.lights.power(gid);
    assert!(close(p, Vec3::new(1.0, 0.8, 0.6) * 0.4 * 10.0, 1e-4), "{p}");
}

#[test]
fn bad_profiled_lights_are_errors_naming_file_and_line() {
    for (lights, want) in [
        (
            "LightSource \"goniometric\" \"rgb I\" [1 1 1]\n",
            "needs \"string filename\"",
        ),
        (
            "LightSource \"projection\" \"string filename\" \"slide.exr\" \"float fov\" 180\n",
            "fov",
        ),
        (
            "LightSource \"goniometric\" \"string filename\" \"slide.exr\"\n",
            "not square",
        ),
        (
            "LightSource \"projection\" \"string filename\" \"nothere.exr\"\n",
            "nothere.exr",
        ),
        (
            "Scale 0 0 0 LightSource \"goniometric\" \"string filename\" \"diagram.exr\"\n",
            "singular",
        ),
    ] {
        let e = scene::load(&room("bad", 8, lights), &Default::default())
            .err()
            .unwrap_or_else(|| panic!("{lights} loads"))
            .to_string();
        assert!(e.contains("room.pbrt:10") && e.contains(want), "{e}");
    }
}

#[test]
fn instant_radiosity_matches_the_path_tracer() {
    let s = scene::load(&room("ir", 24, DEFAULT_LIGHTS), &Default::default()).unwrap();
    ir_matches_path_tracer(&s);
}
