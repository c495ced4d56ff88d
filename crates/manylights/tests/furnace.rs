//! Analytic scenes: the answer is known exactly, so any bias in sampling, MIS weights or
//! Russian roulette shows.

mod common;
use common::*;
use glam::Vec3;
use manylights::camera::FovAxis;
use manylights::geometry::shapes;
use manylights::light::AreaEmission;
use manylights::material::{Material, MaterialKind, Texture};
use manylights::math::Transform;
use manylights::scene::desc::{CameraDesc, FilmDesc, LightDesc, SceneDesc, ShapeDesc};
use manylights::scene::{build::build, IntegratorSettings};

fn camera_at(p: Vec3, target: Vec3) -> CameraDesc {
    CameraDesc {
        to_world: Transform::look_at(p, target, Vec3::Y).unwrap(),
        fov_deg: 60.0,
        fov_axis: FovAxis::X,
        near_clip: 1e-3,
        ..Default::default()
    }
}

fn small_film() -> FilmDesc {
    FilmDesc {
        width: 48,
        height: 32,
        ..Default::default()
    }
}

/// Inside a closed diffuse sphere of albedo a emitting e everywhere, radiance is e/(1−a).
#[test]
fn closed_emitting_sphere_gives_e_over_one_minus_albedo() {
    for (albedo, e) in [(0.5f32, 1.0f32), (0.8, 0.25)] {
        let mut desc = SceneDesc {
            camera: camera_at(Vec3::new(0.1, 0.2, 0.0), Vec3::new(1.0, 0.0, 0.3)),
            film: small_film(),
            spp: 64,
            integrator: IntegratorSettings::default(),
            ..Default::default()
        };
        let mat = desc.add_material(Material {
            name: "wall".into(),
            kind: MaterialKind::Diffuse {
                reflectance: Texture::constant(albedo),
            },
            two_sided: false,
            normal_map: None,
            alpha: None,
        });
        let mut m = shapes::sphere(Vec3::ZERO, 2.0, 24);
        m.flip(); // face inwards
        desc.shapes.push(ShapeDesc {
            analytic: None,
            mesh: m,
            to_world: Transform::IDENTITY,
            material: mat,
            emission: Some(AreaEmission {
                radiance: Texture::constant(e),
                two_sided: false,
            }),
            loc: None,
        });
        let s = build(desc).unwrap();
        let r = path_trace(&s, 64, 3);
        let expect = e / (1.0 - albedo);
        let mean = r.rgb.mean();
        eprintln!("albedo {albedo}, e {e}: mean {mean:?}, expected {expect}");
        assert!(
            (mean - Vec3::splat(expect)).abs().max_element() < 0.01 * expect,
            "{mean:?}"
        );
        // every pixel is the same radiance: no pixel far off
        let worst = r
            .rgb
            .pixels
            .iter()
            .map(|p| (p.x - expect).abs() / expect)
            .fold(0.0, f32::max);
        assert!(worst < 0.25, "worst pixel off by {worst}");
    }
}

/// Lossless materials under a uniform sky of radiance 1 reflect exactly 1 in every pixel.
#[test]
fn white_furnace_for_lossless_materials() {
    let kinds = vec![
        (
            "white diffuse",
            MaterialKind::Diffuse {
                reflectance: Texture::constant(1.0),
            },
            true,
        ),
        (
            "perfect mirror",
            MaterialKind::Conductor {
                eta: Vec3::ZERO,
                k: Vec3::ONE,
                specular: Texture::constant(1.0),
            },
            true,
        ),
        (
            "glass",
            MaterialKind::Dielectric {
                eta: 1.5,
                reflect: Texture::constant(1.0),
                transmit: Texture::constant(1.0),
            },
            false,
        ),
    ];
    for (name, kind, two_sided) in kinds {
        let mut desc = SceneDesc {
            camera: camera_at(Vec3::new(0.0, 0.5, 4.0), Vec3::ZERO),
            film: small_film(),
            spp: 32,
            ..Default::default()
        };
        let mat = desc.add_material(Material {
            name: name.into(),
            kind,
            two_sided,
            normal_map: None,
            alpha: None,
        });
        for (c, r) in [(Vec3::ZERO, 1.0), (Vec3::new(1.2, -0.3, 0.5), 0.4)] {
            desc.shapes.push(ShapeDesc {
                analytic: None,
                mesh: shapes::sphere(c, r, 32),
                to_world: Transform::IDENTITY,
                material: mat,
                emission: None,
                loc: None,
            });
        }
        desc.lights.push(LightDesc::Constant {
            radiance: Vec3::ONE,
        });
        let s = build(desc).unwrap();
        let r = path_trace(&s, 32, 5);
        let mean = r.rgb.mean();
        eprintln!("{name}: mean {mean:?}");
        assert!(
            (mean - Vec3::ONE).abs().max_element() < 0.01,
            "{name}: {mean:?}"
        );
    }
}

#[test]
fn renders_are_deterministic_for_a_seed_and_any_thread_count() {
    let s = load("scenes/cbox/cbox.xml");
    let run = |threads: usize, seed: u64| {
        let settings = manylights::session::Settings {
            threads,
            ..manylights::session::Settings::new(manylights::session::Method::Path)
        };
        common::render(&s, settings, 4, seed).0.rgb
    };
    let a = run(1, 7);
    let b = run(2, 7);
    let c = run(2, 8);
    assert_eq!(a.pixels, b.pixels);
    assert_ne!(a.pixels, c.pixels);
}

#[test]
fn scene_without_emitters_renders_black_with_a_warning() {
    let mut desc = SceneDesc {
        camera: camera_at(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO),
        film: small_film(),
        spp: 2,
        ..Default::default()
    };
    let mat = desc.add_material(Material::diffuse(Vec3::splat(0.5)));
    desc.shapes.push(ShapeDesc {
        analytic: None,
        mesh: shapes::cube(),
        to_world: Transform::IDENTITY,
        material: mat,
        emission: None,
        loc: None,
    });
    let s = build(desc).unwrap();
    assert!(s.warnings.iter().any(|w| w.message.contains("no emitters")));
    let r = path_trace(&s, 2, 0);
    assert!(r.rgb.pixels.iter().all(|p| *p == Vec3::ZERO));
}
