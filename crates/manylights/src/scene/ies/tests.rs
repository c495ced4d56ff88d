use super::*;
use crate::sampling::chi2::chi2_sphere;
use crate::sampling::Pcg32;
use std::f32::consts::PI;

fn parse(text: &str) -> Result<(Ies, Vec<Warning>), SceneError> {
    let mut w = Vec::new();
    Ies::parse(text, Path::new("lamp.ies"), &mut w).map(|i| (i, w))
}

fn ok(text: &str) -> Ies {
    parse(text).unwrap_or_else(|e| panic!("{e}")).0
}

/// Local direction of type C angles (degrees): see the module's frame table.
fn c_dir(h: f32, v: f32) -> Vec3 {
    let (h, v) = (h.to_radians(), v.to_radians());
    Vec3::new(v.sin() * h.cos(), -v.sin() * h.sin(), v.cos())
}

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() <= 1e-4 * b.abs().max(1.0)
}

/// A file of the LM-63-2002 layout: the header lines, then `numbers`.
fn file(ty: u32, multiplier: f32, v: &[f32], h: &[f32], candela: &[f32]) -> String {
    let join = |a: &[f32]| {
        a.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(" ")
    };
    format!(
        "IESNA:LM-63-2002\n[TEST] manylights unit test\n[MANUFAC] none\nTILT=NONE\n\
         1 -1 {multiplier} {} {} {ty} 2 0.1 0.1 0\n1.0 1.0 20\n{}\n{}\n{}\n",
        v.len(),
        h.len(),
        join(v),
        join(h),
        join(candela)
    )
}

#[test]
fn values_at_the_files_angles_and_between_them() {
    // type C, quadrant symmetric: planes 0°, 45°, 90° over vertical 0°, 30°, 60°, 90°
    let c = [
        100.0, 80.0, 40.0, 0.0, // H = 0
        100.0, 70.0, 30.0, 0.0, // H = 45
        100.0, 60.0, 20.0, 0.0, // H = 90
    ];
    let i = ok(&file(
        1,
        1.0,
        &[0.0, 30.0, 60.0, 90.0],
        &[0.0, 45.0, 90.0],
        &c,
    ));
    assert_eq!(i.photometry, Photometry::C);
    assert_eq!(i.lumens, None);
    assert!(close(i.candela(c_dir(0.0, 0.0)), 100.0));
    assert!(close(i.candela(c_dir(0.0, 30.0)), 80.0));
    assert!(close(i.candela(c_dir(45.0, 60.0)), 30.0));
    assert!(close(i.candela(c_dir(90.0, 30.0)), 60.0));
    // halfway in V on the 0° plane: (80 + 40) / 2; halfway in H and V: the four's mean
    assert!(close(i.candela(c_dir(0.0, 45.0)), 60.0));
    assert!(close(
        i.candela(c_dir(22.5, 45.0)),
        0.25 * (80.0 + 40.0 + 70.0 + 30.0)
    ));
    // the quadrant repeats: 135° is 45°, 270° is 90°, 315° is 45°
    for (h, like) in [
        (135.0, 45.0),
        (180.0, 0.0),
        (270.0, 90.0),
        (315.0, 45.0),
        (200.0, 20.0),
    ] {
        let (a, b) = (i.candela(c_dir(h, 40.0)), i.candela(c_dir(like, 40.0)));
        assert!((a - b).abs() < 1e-2, "H {h}: {a} vs {like}: {b}");
    }
    // nothing above the horizon the file stops at
    assert_eq!(i.candela(c_dir(10.0, 120.0)), 0.0);
    assert_eq!(i.peak(), 100.0);
}

#[test]
fn every_type_c_symmetry() {
    let v = [0.0, 90.0, 180.0];
    // rotationally symmetric: one plane
    let r = ok(&file(1, 1.0, &v, &[0.0], &[10.0, 20.0, 30.0]));
    for h in [0.0, 77.0, 181.0, 300.0] {
        assert!(close(r.candela(c_dir(h, 90.0)), 20.0));
    }
    assert!(close(r.candela(c_dir(0.0, 135.0)), 25.0));
    // bilateral about the 0–180° plane: 300° is 60°
    let b = ok(&file(
        1,
        1.0,
        &v,
        &[0.0, 90.0, 180.0],
        &[1.0, 2.0, 3.0, 1.0, 5.0, 3.0, 1.0, 8.0, 3.0],
    ));
    assert!(close(
        b.candela(c_dir(300.0, 90.0)),
        b.candela(c_dir(60.0, 90.0))
    ));
    assert!(close(b.candela(c_dir(270.0, 90.0)), 5.0));
    assert!(close(b.candela(c_dir(135.0, 90.0)), 6.5));
    // bilateral about the 90–270° plane: 0° is 180°, 30° is 150°, 330° is 210°
    let b90 = ok(&file(
        1,
        1.0,
        &v,
        &[90.0, 180.0, 270.0],
        &[1.0, 2.0, 3.0, 1.0, 5.0, 3.0, 1.0, 8.0, 3.0],
    ));
    assert!(close(b90.candela(c_dir(0.0, 90.0)), 5.0));
    assert!(close(
        b90.candela(c_dir(30.0, 90.0)),
        b90.candela(c_dir(150.0, 90.0))
    ));
    assert!(close(
        b90.candela(c_dir(330.0, 90.0)),
        b90.candela(c_dir(210.0, 90.0))
    ));
    assert!(close(b90.candela(c_dir(225.0, 90.0)), 6.5));
    // no symmetry, the last plane short of 360°: 330° … 360° blends back into 0°
    let f = ok(&file(
        1,
        1.0,
        &v,
        &[0.0, 120.0, 240.0, 330.0],
        &[1.0, 4.0, 1.0, 1.0, 7.0, 1.0, 1.0, 10.0, 1.0, 1.0, 13.0, 1.0],
    ));
    assert!(close(f.candela(c_dir(120.0, 90.0)), 7.0));
    assert!(close(f.candela(c_dir(345.0, 90.0)), 0.5 * (13.0 + 4.0)));
    assert!(close(f.candela(c_dir(285.0, 90.0)), 11.5));
    // the whole circle given: 0° and 360° are one plane
    let f = ok(&file(
        1,
        1.0,
        &v,
        &[0.0, 180.0, 360.0],
        &[1.0, 4.0, 1.0, 1.0, 8.0, 1.0, 1.0, 4.0, 1.0],
    ));
    assert!(close(f.candela(c_dir(90.0, 90.0)), 6.0));
    assert!(close(f.candela(c_dir(270.0, 90.0)), 6.0));
}

#[test]
fn types_a_and_b_by_their_axes() {
    // type B, mirrored in both angles: H, V in 0 … 90
    let b = ok(&file(
        2,
        1.0,
        &[0.0, 45.0, 90.0],
        &[0.0, 45.0, 90.0],
        &[100.0, 50.0, 0.0, 60.0, 30.0, 0.0, 20.0, 10.0, 0.0],
    ));
    assert_eq!(b.photometry, Photometry::B);
    // (0, 0) is the axis; V rises towards −y (the polar axis is y), H turns about it
    assert!(close(b.candela(Vec3::Z), 100.0));
    let (s, c) = (45f32.to_radians().sin(), 45f32.to_radians().cos());
    assert!(close(b.candela(Vec3::new(0.0, -s, c)), 50.0));
    assert!(close(b.candela(Vec3::new(0.0, s, c)), 50.0)); // mirrored V
    assert!(close(b.candela(Vec3::new(s, 0.0, c)), 60.0));
    assert!(close(b.candela(Vec3::new(-s, 0.0, c)), 60.0)); // mirrored H
    assert_eq!(b.candela(-Vec3::Z), 0.0, "nothing behind H = ±90°");
}

#[test]
fn type_a_polar_axis_is_x() {
    let a = ok(&file(
        3,
        1.0,
        &[-90.0, 0.0, 90.0],
        &[-90.0, 0.0, 90.0],
        &[0.0, 10.0, 0.0, 0.0, 40.0, 0.0, 0.0, 10.0, 0.0],
    ));
    assert!(close(a.candela(Vec3::Z), 40.0));
    // V towards +x (the polar axis), H about it towards −y
    let (s, c) = (45f32.to_radians().sin(), 45f32.to_radians().cos());
    assert!(close(a.candela(Vec3::new(s, 0.0, c)), 20.0));
    assert!(close(a.candela(Vec3::new(0.0, -s, c)), 25.0));
    assert_eq!(a.candela(-Vec3::Z), 0.0, "nothing behind H = ±90°");
}

#[test]
fn multipliers_layouts_and_tilt() {
    // LM-63-1995: multiplier 2, ballast 0.9, ballast-lamp 0.5, lumens 1000 × 2 lamps;
    // numbers parted by commas and broken over lines anywhere; a TILT=INCLUDE block skipped
    let text =
        "IESNA:LM-63-1995\r\n[TEST] x\r\nTILT=INCLUDE\r\n1\r\n3\r\n0 45 90\r\n1, 0.9, 0.8\r\n\
                2 1000 2.0 3\n1 1 2 0.5 0.5 0\n0.9 0.5 40\n0 45\n90 0\n10 20\n30\n";
    let (i, w) = parse(text).unwrap();
    assert_eq!(i.lumens, Some(2000.0));
    assert!(close(i.candela(c_dir(0.0, 0.0)), 10.0 * 2.0 * 0.9 * 0.5));
    assert!(close(i.candela(c_dir(123.0, 90.0)), 30.0 * 0.9));
    assert!(
        w.iter().any(|w| w.message.contains("TILT=INCLUDE")),
        "{w:?}"
    );
    assert_eq!(w[0].loc.as_ref().unwrap().line, 3);
    // LM-63-1986: no version line, free text before TILT; a tilt file is named, not read
    let text = "Some maker\nSome lamp\nTILT=lamp.tlt\n1 -1 1 2 1 1 2 0 0 0\n1 1 0\n0 90 0 5 5\n";
    let (i, w) = parse(text).unwrap();
    assert!(close(i.candela(c_dir(0.0, 45.0)), 5.0));
    assert!(w[0].message.contains("lamp.tlt"), "{w:?}");
    // 2002's reserved field and 2019's file-generation type are not factors
    for (head, field) in [("IESNA:LM-63-2002", "0"), ("IES:LM-63-2019", "1.10000")] {
        let text = file(1, 1.0, &[0.0, 90.0], &[0.0], &[4.0, 4.0])
            .replace("1.0 1.0 20", &format!("1 {field} 20"))
            .replace("IESNA:LM-63-2002", head);
        assert!(close(ok(&text).candela(Vec3::Z), 4.0), "{head}");
    }
}

fn error(text: &str) -> String {
    match parse(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_files_are_errors_naming_the_line() {
    let good = file(1, 1.0, &[0.0, 45.0, 90.0], &[0.0, 90.0], &[1.0; 6]);
    // the header is lines 1-3, TILT line 4, counts 5, factors 6, angles 7-8, candela 9
    // (text replaced, by what, the error wanted)
    let cases = [
        ("TILT=NONE", "TILTED", "no TILT= line"),
        (
            "1 1 1 1 1 1",
            "1 1 1",
            "lamp.ies:9: the file ends where candela value 4 of 6",
        ),
        (
            "0 45 90",
            "0 x 90",
            "lamp.ies:7: vertical angle 2 of 3: \"x\" is not a number",
        ),
        (
            "0 45 90",
            "0 95 90",
            "lamp.ies:7: vertical angles must not decrease",
        ),
        (
            "0 45 90",
            "0 45 190",
            "lamp.ies:7: vertical angle 190° is outside 0° to 180°",
        ),
        (
            "0 90\n",
            "0 45\n",
            "lamp.ies:8: type C horizontal angles 0° to 45°",
        ),
        ("3 2 1 2", "3 2 4 2", "lamp.ies:5: photometric type 4"),
        (
            "3 2 1 2",
            "3.5 2 1 2",
            "lamp.ies:5: the number of vertical angles 3.5",
        ),
        (
            "3 2 1 2 0.1 0.1 0\n1.0 1.0 20\n0 45 90",
            "1 2 1 2 0.1 0.1 0\n1.0 1.0 20\n0",
            "at least two vertical angles",
        ),
        (
            "1 -1 1 3",
            "1 -1 0 3",
            "lamp.ies:5: a candela multiplier or ballast factor of 0",
        ),
        ("3 2 1 2", "100000 100000 1 2", "more than 4000000"),
        (
            "1 1 1 1 1 1",
            "1 1 1 1 1 inf",
            "lamp.ies:9: candela value 6 of 6: \"inf\" is not a number",
        ),
        (
            "1 1 1 1 1 1",
            "1 1 1 1 1 1e25",
            "lamp.ies:9: candela value 1e25",
        ),
        (
            &good,
            "TILT=NONE\n",
            "lamp.ies:1: the file ends where the number of lamps",
        ),
    ];
    for (from, to, want) in cases {
        assert!(good.contains(from), "{from}");
        let e = error(&good.replace(from, to));
        assert!(e.contains(want), "{e}\n  wanted: {want}");
    }
    // negative candela values: a warning naming the line, taken as 0
    let (i, w) = parse(&good.replace("1 1 1 1 1 1", "1 -2 1 1 1 1")).unwrap();
    assert_eq!(i.candela(c_dir(0.0, 45.0)), 0.0);
    assert!(
        w[0].to_string()
            .contains("lamp.ies:9: negative candela value -2"),
        "{w:?}"
    );
}

/// I(θ) = I0 cos θ below the horizon (a Lambertian downlight), in `step`° steps.
fn downlight(planes: &[f32], step: f32) -> Ies {
    let v: Vec<f32> = (0..=(90.0 / step) as usize)
        .map(|k| k as f32 * step)
        .collect();
    let mut c = Vec::new();
    for (j, h) in planes.iter().enumerate() {
        let _ = h;
        for a in &v {
            c.push(1000.0 * a.to_radians().cos().max(0.0) * (1.0 + 0.2 * j as f32));
        }
    }
    ok(&file(1, 1.0, &v, planes, &c))
}

#[test]
fn the_profile_keeps_the_flux_and_is_sampled_by_intensity() {
    // ∫ I0 cos θ dω over the lower hemisphere = π I0
    let i = downlight(&[0.0], 2.5);
    let p = i.profile();
    assert_eq!(p.type_name(), "ies");
    assert_eq!(i.resolution() % 2, 0);
    let flux = p.integral().x;
    assert!(
        (flux - PI * 1000.0).abs() < 0.01 * PI * 1000.0,
        "flux {flux}"
    );
    // the raster agrees with the file where it is smooth
    let mut rng = Pcg32::new(5, 3);
    for _ in 0..2000 {
        let d = crate::sampling::warp::square_to_uniform_sphere(Vec2::new(
            rng.next_f32(),
            rng.next_f32(),
        ));
        let (a, b) = (p.eval(d).x, i.candela(d));
        assert!((a - b).abs() < 0.03 * 1000.0, "{d}: raster {a}, file {b}");
    }
    // nothing lit above the horizon: the bounding cone is the lower hemisphere and the
    // pixels that straddle the horizon (under two pixels of 1.2°)
    assert!(
        p.cos_cone() > -0.042 && p.cos_cone() < 0.0,
        "cos cone {}",
        p.cos_cone()
    );
    // an asymmetric distribution's samples follow its density (coarse steps: a coarse
    // raster, which the test's cell integrals can afford)
    let i = downlight(&[0.0, 90.0, 180.0, 270.0], 15.0);
    let p = i.profile();
    let mut rng = Pcg32::new(7, 2);
    let r = chi2_sphere(
        16,
        200_000,
        |_| {
            p.sample(Vec2::new(rng.next_f32(), rng.next_f32()))
                .map(|(d, _, _)| d)
        },
        |d| p.pdf(d) as f64,
    );
    assert!(r.p_value > 1e-3, "chi-square p = {}", r.p_value);
}

#[test]
fn a_spot_file_is_bounded_by_its_beam() {
    // 10° half-angle beam: full to 8°, nothing from 10°
    let v = [0.0, 4.0, 8.0, 10.0, 90.0, 180.0];
    let i = ok(&file(
        1,
        1.0,
        &v,
        &[0.0],
        &[500.0, 500.0, 500.0, 0.0, 0.0, 0.0],
    ));
    let p = i.profile();
    let cone = p.cos_cone().acos().to_degrees();
    assert!((10.0..11.5).contains(&cone), "beam cone {cone}°");
    assert!(close(p.eval(Vec3::Z).x, 500.0));
}
