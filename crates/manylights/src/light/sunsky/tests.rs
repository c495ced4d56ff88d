use super::*;
use crate::light::Envmap;
use std::sync::Arc;

use super::mitsuba_values::{self, CASES};

fn case_sky(c: &mitsuba_values::Case) -> SunSky {
    let sun = match c.when {
        Some((latitude, longitude, timezone, year, month, day, hour, minute)) => {
            let (z, a) = sun_position(
                &DateTime {
                    year,
                    month,
                    day,
                    hour,
                    minute,
                    second: 0.0,
                },
                &Location {
                    latitude,
                    longitude,
                    timezone,
                },
            );
            sun_direction_z_up(z, a)
        }
        None => Vec3::from_array(c.sun).normalize(),
    };
    SunSky {
        sun,
        turbidity: c.turbidity,
        albedo: Rgb::from_array(c.albedo),
        sun_scale: c.sun_scale,
        sky_scale: c.sky_scale,
        sun_aperture_deg: c.sun_aperture_deg,
        ..Default::default()
    }
}

fn rel(a: Rgb, b: Rgb) -> f32 {
    ((a - b).abs() / b.abs().max(Rgb::splat(1e-6))).max_element()
}

/// The sky's radiance at a dozen directions per case (zenith, a degree above the horizon,
/// a degree and five from the sun, …) is Mitsuba 3's within 1%.
#[test]
fn sky_radiance_matches_mitsuba() {
    for c in CASES {
        let sky = case_sky(c);
        let model = sky.sky_model();
        for (d, want) in c.sky {
            let got = sky.sky_radiance(&model, Vec3::from_array(*d));
            let e = rel(got, Rgb::from_array(*want));
            assert!(
                e < 0.01,
                "{}: {d:?}: {got} vs Mitsuba {want:?} ({e:.4})",
                c.name
            );
        }
    }
}

/// The sun's radiance is Mitsuba 3's within 1%, aperture and scale included (where the
/// low sun's colour leaves sRGB, Mitsuba keeps a negative channel; we clamp it to zero).
#[test]
fn sun_radiance_matches_mitsuba() {
    for c in CASES {
        let got = case_sky(c).sun_radiance();
        let e = rel(got, Rgb::from_array(c.sun_radiance).max(Rgb::ZERO));
        assert!(
            e < 0.01,
            "{}: {got} vs Mitsuba {:?} ({e:.4})",
            c.name,
            c.sun_radiance
        );
    }
}

/// The sun's position from place, date and time is Mitsuba's within 0.02°.
#[test]
fn sun_position_matches_mitsuba() {
    for c in CASES.iter().filter(|c| c.when.is_some()) {
        let got = case_sky(c).sun;
        let want = Vec3::from_array(c.sun).normalize();
        let deg = got.dot(want).clamp(-1.0, 1.0).acos().to_degrees();
        assert!(deg < 0.02, "{}: {got} vs {want} ({deg}°)", c.name);
    }
}

/// The rasterised sky an environment map samples equals the model within 1% wherever it
/// is more than 3° from the sun and 1° above the horizon.
#[test]
fn baked_sky_is_the_model() {
    for c in CASES {
        let mut sky = case_sky(c);
        sky.to_world = Transform::new(glam::Mat4::from_rotation_x(-std::f32::consts::FRAC_PI_2));
        let model = sky.sky_model();
        let (image, to_world) = sky.bake_sky(SKY_WIDTH, SKY_HEIGHT);
        let env = Envmap::new(Arc::new(image), to_world, 1.0);
        let sun = sky.sun_world();
        let mut rng = crate::sampling::Pcg32::new(7, 0);
        let mut checked = 0;
        while checked < 2000 {
            let d = crate::sampling::warp::square_to_uniform_sphere(glam::Vec2::new(
                rng.next_f32(),
                rng.next_f32(),
            ));
            let local = sky.to_world.inv.transform_vector3(d);
            if local.z < 0.02 || d.dot(sun) > 3f32.to_radians().cos() {
                continue;
            }
            let want = sky.sky_radiance(&model, d);
            let e = rel(env.eval(d), want);
            assert!(
                e < 0.01,
                "{}: {d}: {} vs {want} ({e:.4})",
                c.name,
                env.eval(d)
            );
            checked += 1;
        }
        // and below the horizon it is black
        let down = sky.to_world.vector(Vec3::new(0.3, 0.1, -0.9)).normalize();
        assert_eq!(env.eval(down), Rgb::ZERO);
    }
}

/// Turbidity outside the model's range is clamped to its ends; a sun below the horizon
/// gives no sun and the sky of a sun on the horizon, never NaN.
#[test]
fn out_of_range_inputs_stay_finite() {
    let below = SunSky {
        sun: Vec3::new(0.6, 0.0, -0.8),
        ..Default::default()
    };
    assert_eq!(below.sun_radiance(), Rgb::ZERO);
    let m = below.sky_model();
    let l = m.eval(Vec3::new(0.0, 0.6, 0.8));
    assert!(
        l.is_finite() && l.min_element() >= 0.0 && l.max_element() > 0.0,
        "{l}"
    );
    for t in [-5.0, 0.0, 1.0, 10.0, 25.0] {
        let s = SunSky {
            turbidity: t,
            sun: Vec3::new(0.5, 0.2, 0.7).normalize(),
            ..Default::default()
        };
        let clamped = SunSky {
            turbidity: t.clamp(TURBIDITY_RANGE.0, TURBIDITY_RANGE.1),
            ..s.clone()
        };
        let d = Vec3::new(-0.3, 0.1, 0.9).normalize();
        assert_eq!(s.sky_model().eval(d), clamped.sky_model().eval(d));
        assert!(s.sun_radiance().is_finite());
    }
}

/// The real sun (a quarter degree): every sample lies in its disk, sees its radiance and
/// has the density 1/Ω of its disk, and rays just outside the disk miss it.
#[test]
fn the_sun_disk_is_sampled_within_itself() {
    use crate::light::{Light, LightCtx, Lights};
    let sky = SunSky {
        sun: Vec3::new(0.2, 0.5, 0.8).normalize(),
        ..Default::default()
    };
    let (half, one_minus_cos) = sky.sun_cone();
    let dir = sky.sun_world();
    let mut lights = Lights {
        lights: vec![Light::Sun {
            dir,
            one_minus_cos,
            radiance: sky.sun_radiance(),
        }],
        scene_radius: 1.0,
        guide: Default::default(),
        ..Default::default()
    };
    lights.rebuild_sampler(crate::light::sampler::LightSamplerKind::Bvh);
    let id = crate::geometry::LightId(0);
    let ctx = LightCtx {
        p: Vec3::ZERO,
        n: Vec3::ZERO,
    };
    let omega = crate::light::sun_solid_angle(one_minus_cos) as f64;
    let exact = 4.0 * std::f64::consts::PI * (0.5 * half as f64).sin().powi(2);
    assert!((omega / exact - 1.0).abs() < 1e-5, "{omega} vs {exact}");
    let mut rng = crate::sampling::Pcg32::new(3, 0);
    let mut max_angle = 0.0f32;
    for _ in 0..20_000 {
        let s = lights
            .sample_li(id, &ctx, glam::Vec2::new(rng.next_f32(), rng.next_f32()))
            .unwrap();
        assert_eq!(lights.le_infinite(id, s.wi), sky.sun_radiance());
        assert!((s.pdf as f64 * omega - 1.0).abs() < 1e-5);
        assert_eq!(lights.pdf_li(id, &ctx, s.wi, s.p), s.pdf);
        max_angle = max_angle.max(s.wi.cross(dir).length().asin());
    }
    assert!(
        max_angle <= half * 1.001 && max_angle > half * 0.99,
        "{max_angle} vs {half}"
    );
    let f = crate::math::Frame::from_normal(dir);
    let outside = f.to_world(Vec3::new((half * 1.02).sin(), 0.0, (half * 1.02).cos()));
    assert_eq!(lights.le_infinite(id, outside), Rgb::ZERO);
    // its power is its irradiance over the scene's disk
    let e = sun_irradiance(sky.turbidity, sky.sun_elevation());
    let p = lights.power(id) / (PI * 1.0);
    assert!(((p - e).abs() / e).max_element() < 1e-4, "{p} vs {e}");
}
