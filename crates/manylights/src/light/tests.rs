//! Chi-square tests of every light's `sample_li` against `pdf_li`, of the light samplers'
//! choices against their pmfs, and flux conservation of `sample_le`.

use super::*;
use crate::math::Transform;
use crate::sampling::chi2::{chi2_discrete, chi2_sphere};
use crate::sampling::Pcg32;
use sampler::LightSamplerKind;
use std::sync::Arc;

fn profile_image(w: usize, h: usize) -> crate::image::Image {
    let mut img = crate::image::Image::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let v = if (x * 3 + y) % 7 == 0 { 8.0 } else { 0.5 };
            img.set(x, y, Vec3::new(v, 0.3 * v + x as f32 * 0.1, 1.0));
        }
    }
    img
}

/// A spot-shaped equal-area profile (as an IES file becomes): lit within 25° of +z,
/// brighter towards +x, so that its bounding cone is narrow.
fn spot_profile() -> Profile {
    let n = 64;
    let mut img = crate::image::Image::new(n, n);
    for y in 0..n {
        for x in 0..n {
            let st = glam::Vec2::new((x as f32 + 0.5) / n as f32, (y as f32 + 0.5) / n as f32);
            let d = profile::equal_area_square_to_sphere(st);
            let v = if d.z > 25f32.to_radians().cos() {
                30.0 * (1.0 + 0.5 * d.x)
            } else {
                0.0
            };
            img.set(x, y, Vec3::splat(v));
        }
    }
    Profile::equal_area(Arc::new(img), "ies")
}

fn test_lights() -> Lights {
    let mut env = crate::image::Image::new(32, 16);
    for y in 0..16 {
        for x in 0..32 {
            let v = if (4..7).contains(&x) && (3..6).contains(&y) {
                50.0
            } else {
                0.2 + 0.05 * x as f32
            };
            env.set(x, y, Vec3::new(v, v * 0.5, v * 0.25));
        }
    }
    let lights = vec![
        Light::Triangle {
            v: [
                Vec3::new(-1.0, 2.0, -1.0),
                Vec3::new(1.0, 2.0, -1.0),
                Vec3::new(0.0, 2.0, 1.0),
            ],
            uv: [Vec2::ZERO, Vec2::X, Vec2::Y],
            n: Vec3::NEG_Y,
            area: 2.0,
            emission: 0,
        },
        Light::Triangle {
            v: [
                Vec3::new(2.0, 0.0, 0.0),
                Vec3::new(2.0, 1.0, 0.0),
                Vec3::new(2.0, 0.0, 1.0),
            ],
            uv: [Vec2::ZERO, Vec2::X, Vec2::Y],
            n: Vec3::X,
            area: 0.5,
            emission: 1,
        },
        Light::Point {
            p: Vec3::new(0.0, 1.0, 0.0),
            intensity: Vec3::splat(3.0),
        },
        // spheres far (the small-angle cone) and near, seen from the tests' points
        Light::Sphere {
            center: Vec3::new(-1.5, 0.5, 2.0),
            radius: 0.6,
            emission: 0,
        },
        Light::Sphere {
            center: Vec3::new(40.0, 30.0, -20.0),
            radius: 0.5,
            emission: 1,
        },
        Light::Disk {
            center: Vec3::new(0.3, 1.5, 0.1),
            a: Vec3::new(0.6, 0.0, 0.0),
            b: Vec3::new(0.0, 0.0, 0.6),
            emission: 0,
        },
        Light::Spot {
            p: Vec3::new(0.0, 3.0, 0.0),
            frame: crate::math::Frame::from_normal(Vec3::NEG_Y),
            intensity: Vec3::splat(10.0),
            cos_cutoff: 30f32.to_radians().cos(),
            cutoff: 30f32.to_radians(),
            beam_width: 20f32.to_radians(),
        },
        Light::Directional {
            dir: Vec3::new(0.3, -1.0, 0.2).normalize(),
            irradiance: Vec3::splat(2.0),
        },
        Light::Envmap(Box::new(Envmap::new(
            Arc::new(env),
            Transform::rotate(Vec3::Y, 30.0),
            1.0,
        ))),
        Light::Constant {
            radiance: Vec3::splat(0.5),
        },
        Light::Profiled {
            p: Vec3::new(0.5, 1.5, -0.5),
            frame: crate::math::Frame::from_normal(Vec3::new(0.2, 1.0, 0.1).normalize()),
            scale: Vec3::new(2.0, 1.5, 1.0),
            profile: Arc::new(Profile::goniometric(&profile_image(16, 16))),
        },
        Light::Profiled {
            p: Vec3::new(-0.5, 2.5, 0.5),
            frame: crate::math::Frame::from_normal(Vec3::new(0.1, -1.0, 0.3).normalize()),
            scale: Vec3::splat(4.0),
            profile: Arc::new(Profile::projection(Arc::new(profile_image(24, 12)), 50.0)),
        },
        // a spot-shaped equal-area profile, as IES files become
        Light::Profiled {
            p: Vec3::new(0.8, 2.0, 0.2),
            frame: crate::math::Frame::from_normal(Vec3::new(-0.3, -1.0, 0.2).normalize()),
            scale: Vec3::new(1.0, 0.9, 0.8),
            profile: Arc::new(spot_profile()),
        },
        // a sun of 20° aperture (the real one's quarter degree gives chi-square no bins)
        Light::Sun {
            dir: Vec3::new(0.4, 0.8, -0.2).normalize(),
            one_minus_cos: 1.0 - 10f32.to_radians().cos(),
            radiance: Vec3::new(3.0, 2.0, 1.0),
        },
        // cylinders upright beside the tests' points and tilted above them
        Light::Cylinder {
            cyl: cylinder::Cylinder {
                base: Vec3::new(-0.8, -0.5, -0.6),
                a: Vec3::new(0.25, 0.0, 0.0),
                b: Vec3::new(0.0, 0.0, -0.25),
                h: Vec3::new(0.0, 1.2, 0.0),
            },
            emission: 0,
        },
        {
            let xf = Transform::rotate(Vec3::new(1.0, 0.3, -0.5).normalize(), 40.0)
                .then(&Transform::translate(Vec3::new(0.4, 1.1, 0.2)));
            Light::Cylinder {
                cyl: cylinder::Cylinder {
                    base: xf.point(Vec3::ZERO),
                    a: xf.vector(Vec3::new(0.15, 0.0, 0.0)),
                    b: xf.vector(Vec3::new(0.0, 0.15, 0.0)),
                    h: xf.vector(Vec3::new(0.0, 0.0, 0.9)),
                },
                emission: 1,
            }
        },
    ];
    let mut l = Lights {
        lights,
        emissions: vec![
            AreaEmission {
                radiance: Texture::Constant(Vec3::new(5.0, 4.0, 3.0)),
                two_sided: false,
            },
            AreaEmission {
                radiance: Texture::Constant(Vec3::new(1.0, 1.0, 1.0)),
                two_sided: true,
            },
        ],
        triangle_means: Vec::new(),
        infinite: vec![LightId(7), LightId(8), LightId(9)],
        sampler: LightSampler::default(),
        scene_center: Vec3::ZERO,
        scene_radius: 3.0,
        guide: Default::default(),
    };
    l.rebuild_sampler(LightSamplerKind::Bvh);
    l
}

#[test]
fn sample_li_matches_pdf_li() {
    let lights = test_lights();
    let ctx = LightCtx {
        p: Vec3::new(0.1, 0.2, 0.3),
        n: Vec3::ZERO,
    };
    for (i, l) in lights.lights.iter().enumerate() {
        if l.is_delta() {
            continue;
        }
        let id = LightId(i as u32);
        let mut rng = Pcg32::new(3, i as u64);
        // pdf_li needs the point on the light: trace the direction to the triangle's plane
        let hit_point = |wi: Vec3| -> Option<Vec3> {
            match l {
                Light::Triangle { v, n, .. } => {
                    let denom = n.dot(wi);
                    if denom == 0.0 {
                        return None;
                    }
                    let t = n.dot(v[0] - ctx.p) / denom;
                    if t <= 0.0 {
                        return None;
                    }
                    let p = ctx.p + wi * t;
                    // inside the triangle?
                    let (e0, e1, e2) = (v[1] - v[0], v[2] - v[1], v[0] - v[2]);
                    let inside = [(e0, v[0]), (e1, v[1]), (e2, v[2])]
                        .iter()
                        .all(|(e, a)| e.cross(p - *a).dot(*n) >= 0.0);
                    inside.then_some(p)
                }
                Light::Disk { center, a, b, .. } => {
                    // the plane, then inside the polygon: the sector's edge
                    let n = a.cross(*b).normalize();
                    let denom = n.dot(wi);
                    if denom == 0.0 {
                        return None;
                    }
                    let t = n.dot(*center - ctx.p) / denom;
                    let p = ctx.p + wi * t;
                    let (x, y) = ((p - *center).dot(*a), (p - *center).dot(*b));
                    let r2 = a.length_squared();
                    let seg = 2.0 * std::f32::consts::PI / disk::SEGMENTS as f32;
                    let k = (y.atan2(x).rem_euclid(2.0 * std::f32::consts::PI) / seg).floor();
                    let mid = (k + 0.5) * seg;
                    // distance along the sector's bisector within the edge's
                    let along = (x * mid.cos() + y * mid.sin()) / r2.sqrt();
                    (t > 0.0 && along <= r2.sqrt() * (0.5 * seg).cos()).then_some(p)
                }
                Light::Cylinder { cyl, .. } => {
                    // the nearest of the prism's sides the ray meets
                    (0..cylinder::SEGMENTS as i32)
                        .filter_map(|k| {
                            let (c0, c1) = (cyl.base + cyl.corner(k), cyl.base + cyl.corner(k + 1));
                            let n = cyl.normal(k);
                            let t = n.dot(c0 - ctx.p) / n.dot(wi);
                            let q = ctx.p + wi * t;
                            let e = c1 - c0;
                            let s = (q - c0).dot(e) / e.length_squared();
                            let z = (q - cyl.base).dot(cyl.h) / cyl.h.length_squared();
                            (t > 0.0 && (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&z))
                                .then_some((t, q))
                        })
                        .min_by(|x, y| x.0.total_cmp(&y.0))
                        .map(|(_, q)| q)
                }
                Light::Sphere { center, radius, .. } => {
                    // the nearest intersection of the ray with the sphere
                    let oc = ctx.p - *center;
                    let b = oc.dot(wi);
                    let disc = b * b - (oc.length_squared() - radius * radius);
                    (disc >= 0.0 && -b - disc.sqrt() > 0.0).then(|| ctx.p + wi * (-b - disc.sqrt()))
                }
                _ => Some(ctx.p + wi * 100.0),
            }
        };
        let r = chi2_sphere(
            16,
            300_000,
            |_| {
                lights
                    .sample_li(id, &ctx, Vec2::new(rng.next_f32(), rng.next_f32()))
                    .map(|s| s.wi)
            },
            |wi| match hit_point(wi) {
                Some(p) => lights.pdf_li(id, &ctx, wi, p) as f64,
                None => 0.0,
            },
        );
        assert!(r.p_value > 1e-4, "light {i} ({}): {r:?}", l.type_name());
    }
}

#[test]
fn light_samplers_match_their_pmfs() {
    for kind in [
        LightSamplerKind::Bvh,
        LightSamplerKind::Power,
        LightSamplerKind::Uniform,
    ] {
        let mut lights = test_lights();
        // add many small emitters so the BVH has depth
        for k in 0..200 {
            let x = (k % 20) as f32 * 0.2 - 2.0;
            let z = (k / 20) as f32 * 0.2 - 1.0;
            lights.lights.push(Light::Triangle {
                v: [
                    Vec3::new(x, 2.5, z),
                    Vec3::new(x + 0.1, 2.5, z),
                    Vec3::new(x, 2.5, z + 0.1),
                ],
                uv: [Vec2::ZERO; 3],
                n: if k % 3 == 0 { Vec3::Y } else { Vec3::NEG_Y },
                area: 0.005,
                emission: (k % 2) as u32,
            });
        }
        // and axis-aligned rectangles, each three triangles with the rectangle's box (a group
        // leaf of the BVH): two halves and a smaller third, so their powers differ
        for k in 0..6 {
            let (x, z) = (k as f32 * 0.5 - 1.5, 0.7);
            let c = |dx: f32, dz: f32| Vec3::new(x + dx, 1.8, z + dz);
            for (tri, area) in [
                ([c(0.0, 0.0), c(0.3, 0.0), c(0.3, 0.2)], 0.03),
                ([c(0.0, 0.0), c(0.3, 0.2), c(0.0, 0.2)], 0.03),
                ([c(0.0, 0.0), c(0.3, 0.1), c(0.3, 0.2)], 0.015),
            ] {
                lights.lights.push(Light::Triangle {
                    v: tri,
                    uv: [Vec2::ZERO; 3],
                    n: Vec3::NEG_Y,
                    area,
                    emission: k % 2,
                });
            }
        }
        lights.rebuild_sampler(kind);
        let n = lights.len();
        if kind == LightSamplerKind::Bvh {
            // one leaf per rectangle: 12 fewer leaves, so 24 fewer nodes than a leaf per light
            let finite = (0..n).filter(|&i| !lights.lights[i].is_infinite()).count();
            assert_eq!(lights.sampler.node_count(), 2 * finite - 1 - 24);
        }
        for (p, nrm) in [
            (Vec3::new(0.1, 0.2, 0.3), Vec3::Y),
            (Vec3::new(-1.5, 2.4, 0.0), Vec3::ZERO),
            (Vec3::new(1.9, 0.5, 0.5), Vec3::NEG_X),
            (Vec3::new(-0.4, 1.2, 0.8), Vec3::Y),
        ] {
            let ctx = LightCtx { p, n: nrm };
            let total: f64 = (0..n)
                .map(|i| lights.sampler.pmf(&ctx, LightId(i as u32)) as f64)
                .sum();
            assert!((total - 1.0).abs() < 1e-3, "{kind:?}: pmfs sum to {total}");
            let mut rng = Pcg32::new(8, 1);
            let pv = chi2_discrete(
                n,
                400_000,
                |_| {
                    lights
                        .sampler
                        .sample(&ctx, rng.next_f32())
                        .map_or(0, |(id, pmf)| {
                            let expect = lights.sampler.pmf(&ctx, id);
                            assert!(
                                (pmf - expect).abs() <= 1e-4 * expect.max(1e-3),
                                "{pmf} vs {expect}"
                            );
                            id.0 as usize
                        })
                },
                |i| lights.sampler.pmf(&ctx, LightId(i as u32)) as f64,
            );
            assert!(pv > 1e-4, "{kind:?} at {p:?}: p = {pv}");
        }
    }
}

/// A light BVH must never give zero probability to a light that illuminates the point.
#[test]
fn bvh_importance_is_conservative() {
    let lights = test_lights();
    let mut rng = Pcg32::new(4, 4);
    for _ in 0..2000 {
        let p = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 6.0;
        let ctx = LightCtx { p, n: Vec3::ZERO };
        for (i, l) in lights.lights.iter().enumerate() {
            let id = LightId(i as u32);
            if l.is_infinite() {
                continue;
            }
            let s = lights.sample_li(id, &ctx, Vec2::new(rng.next_f32(), rng.next_f32()));
            if let Some(s) = s {
                if s.li.max_element() > 0.0 {
                    assert!(
                        lights.sampler.pmf(&ctx, id) > 0.0,
                        "light {i} unreachable from {p:?}"
                    );
                }
            }
        }
    }
}

/// E[sample_le weight] equals the light's power: the particles carry all emitted flux.
#[test]
fn emission_sampling_conserves_flux() {
    let lights = test_lights();
    for (i, l) in lights.lights.iter().enumerate() {
        let id = LightId(i as u32);
        let mut rng = Pcg32::new(6, i as u64);
        let n = 200_000;
        let mut acc = glam::DVec3::ZERO;
        for _ in 0..n {
            if let Some(e) = lights.sample_le(
                id,
                Vec2::new(rng.next_f32(), rng.next_f32()),
                Vec2::new(rng.next_f32(), rng.next_f32()),
            ) {
                acc += e.weight.as_dvec3();
            }
        }
        let est = acc / n as f64;
        let power = lights.power(id).as_dvec3();
        let rel = ((est - power) / power).abs().max_element();
        // the spot's power formula is approximate (pbrt's smoothstep form): 5%
        let tol = if matches!(l, Light::Spot { .. }) {
            0.05
        } else {
            0.01
        };
        assert!(
            rel < tol,
            "light {i} ({}): flux {est:?} vs power {power:?}",
            l.type_name()
        );
    }
}

/// The particles leaving a goniometric or projection light follow its profile's density
/// in the light's frame, and carry its intensity.
#[test]
fn profiled_emission_follows_the_profile() {
    let lights = test_lights();
    for (i, l) in lights.lights.iter().enumerate() {
        let Light::Profiled { frame, profile, .. } = l else {
            continue;
        };
        let id = LightId(i as u32);
        let mut rng = Pcg32::new(13, i as u64);
        let r = chi2_sphere(
            16,
            300_000,
            |_| {
                lights
                    .sample_le(id, Vec2::ZERO, Vec2::new(rng.next_f32(), rng.next_f32()))
                    .map(|e| e.dir)
            },
            |d| profile.pdf(frame.to_local(d)) as f64,
        );
        assert!(r.p_value > 1e-4, "light {i}: {r:?}");
        // sample_li sees the same intensity the particles leave with
        let ctx = LightCtx {
            p: Vec3::new(0.3, -0.4, 0.2),
            n: Vec3::ZERO,
        };
        let to = ctx.p - l_position(l);
        let want = l.profiled_intensity(to.normalize()) / to.length_squared();
        let got = lights
            .sample_li(id, &ctx, Vec2::ZERO)
            .map_or(Vec3::ZERO, |s| s.li);
        assert!((got - want).abs().max_element() <= 1e-5 * want.max_element().max(1e-6));
    }
}

fn l_position(l: &Light) -> Vec3 {
    match l {
        Light::Profiled { p, .. } => *p,
        _ => unreachable!(),
    }
}

/// The particles leaving an area light are distributed by its cosine emission profile.
#[test]
fn emission_directions_match_cosine_profile() {
    let lights = test_lights();
    for id in [LightId(0), LightId(1)] {
        let Light::Triangle { n, emission, .. } = lights.get(id).clone() else {
            unreachable!()
        };
        let two = lights.emissions[emission as usize].two_sided;
        let mut rng = Pcg32::new(12, id.0 as u64);
        let r = chi2_sphere(
            16,
            300_000,
            |_| {
                lights
                    .sample_le(
                        id,
                        Vec2::new(rng.next_f32(), rng.next_f32()),
                        Vec2::new(rng.next_f32(), rng.next_f32()),
                    )
                    .map(|e| e.dir)
            },
            |d| {
                let c = n.dot(d);
                let c = if two { c.abs() * 0.5 } else { c.max(0.0) };
                (c / crate::math::PI) as f64
            },
        );
        assert!(r.p_value > 1e-4, "light {}: {r:?}", id.0);
    }
}

/// From inside a sphere light the far side faces away: no sample carries light, and the
/// density by area at the point a direction meets integrates to one over all directions.
#[test]
fn sphere_light_from_inside() {
    let lights = test_lights();
    let (i, (c, r)) = lights
        .lights
        .iter()
        .enumerate()
        .find_map(|(i, l)| match l {
            Light::Sphere { center, radius, .. } => Some((i, (*center, *radius))),
            _ => None,
        })
        .expect("a sphere");
    let id = LightId(i as u32);
    let ctx = LightCtx {
        p: c + Vec3::new(0.1, -0.2, 0.15) * r,
        n: Vec3::ZERO,
    };
    let mut rng = Pcg32::new(9, 2);
    let mut integral = 0f64;
    let n = 200_000;
    for _ in 0..n {
        let u = Vec2::new(rng.next_f32(), rng.next_f32());
        assert!(lights.sample_li(id, &ctx, u).is_none());
        let wi = crate::sampling::warp::square_to_uniform_sphere(Vec2::new(
            rng.next_f32(),
            rng.next_f32(),
        ));
        let oc = ctx.p - c;
        let b = oc.dot(wi);
        let t = -b + (b * b - (oc.length_squared() - r * r)).sqrt();
        let pdf = lights.pdf_li(id, &ctx, wi, ctx.p + wi * t) as f64;
        integral += pdf * 4.0 * std::f64::consts::PI;
    }
    let mean = integral / n as f64;
    assert!((mean - 1.0).abs() < 0.01, "{mean}");
}

/// A tree over enough lights to be built in parallel subtrees, with sampled and gathered
/// split costs, still gives each light the probability it samples it with.
#[test]
fn large_light_tree_matches_its_pmf() {
    let mut rng = Pcg32::new(11, 3);
    let n = 300_000;
    let mut lights = Lights {
        emissions: vec![AreaEmission {
            radiance: Texture::Constant(Vec3::ONE),
            two_sided: false,
        }],
        scene_radius: 3.0,
        guide: Default::default(),
        ..Default::default()
    };
    for _ in 0..n {
        let p = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 4.0;
        let nrm = crate::sampling::warp::square_to_uniform_sphere(Vec2::new(
            rng.next_f32(),
            rng.next_f32(),
        ));
        let f = crate::math::Frame::from_normal(nrm);
        let s = 0.01 + 0.02 * rng.next_f32();
        let v = [p, p + f.s * s, p + f.t * s];
        lights.lights.push(Light::Triangle {
            v,
            uv: [Vec2::ZERO; 3],
            n: nrm,
            area: 0.5 * s * s,
            emission: 0,
        });
    }
    lights.rebuild_sampler(LightSamplerKind::Bvh);
    assert_eq!(lights.sampler.node_count(), 2 * n - 1);
    let ctx = LightCtx {
        p: Vec3::new(0.3, -0.2, 0.1),
        n: Vec3::Y,
    };
    let total: f64 = (0..n)
        .map(|i| lights.sampler.pmf(&ctx, LightId(i as u32)) as f64)
        .sum();
    let bounds: Vec<_> = (0..n).map(|i| lights.bounds(LightId(i as u32))).collect();
    let powers: Vec<f32> = (0..n)
        .map(|i| crate::math::luminance(lights.power(LightId(i as u32))))
        .collect();
    let earlier = LightSampler::with_build(
        LightSamplerKind::Bvh,
        &bounds,
        &powers,
        sampler::Build::EARLIER,
    );
    let total_earlier: f64 = (0..n)
        .map(|i| earlier.pmf(&ctx, LightId(i as u32)) as f64)
        .sum();
    // (a point's normal zeroes whole subtrees whose parents' bounds still reach it: the
    // mass lost there is the earlier build's too)
    assert!(
        total <= 1.0 + 1e-3 && (total - total_earlier).abs() < 0.01,
        "pmfs sum to {total} (earlier build: {total_earlier})"
    );
    for _ in 0..20_000 {
        if let Some((id, pmf)) = lights.sampler.sample(&ctx, rng.next_f32()) {
            let expect = lights.sampler.pmf(&ctx, id);
            assert!(
                (pmf - expect).abs() <= 1e-4 * expect.max(1e-6),
                "{pmf} vs {expect}"
            );
        }
    }
}

/// A guide learnt behind a "window" (directions with x > 0.5 escape, the rest meet a
/// wall): the guided environment map and constant sky sample what `pdf_li` says, inside a
/// guided region, and send most of their samples out through the window.
#[test]
fn guided_sky_sampling_matches_its_pdf() {
    use guide::{GuidePoint, SkyGuides};
    let lights = test_lights();
    let plain = test_lights();
    let points: Vec<GuidePoint> = (0..400)
        .map(|i| GuidePoint {
            p: Vec3::new(
                0.1 + (i % 20) as f32 * 0.01,
                0.2,
                0.3 + (i / 20) as f32 * 0.01,
            ),
            n: if i % 2 == 0 { Vec3::Y } else { Vec3::ZERO },
        })
        .collect();
    let window = |d: Vec3| d.x > 0.5;
    let g = SkyGuides::build(&points, &lights, |_, d| window(d)).expect("a guide");
    let (regions, guided) = g.regions();
    assert!(
        guided > 0 && guided <= regions,
        "{regions} regions, {guided} guided"
    );
    lights.guide.set(Some(Arc::new(g))).unwrap();
    for q in [points[0], points[1]] {
        let ctx = LightCtx { p: q.p, n: q.n };
        for &id in &lights.infinite {
            let l = lights.get(id);
            if !matches!(l, Light::Envmap(_) | Light::Constant { .. }) {
                continue;
            }
            let mut rng = Pcg32::new(11, id.0 as u64);
            let (mut out, mut n) = (0usize, 0usize);
            let r = chi2_sphere(
                16,
                300_000,
                |_| {
                    let s = lights.sample_li(id, &ctx, Vec2::new(rng.next_f32(), rng.next_f32()));
                    if let Some(s) = &s {
                        n += 1;
                        out += window(s.wi) as usize;
                    }
                    s.map(|s| s.wi)
                },
                |wi| lights.pdf_li(id, &ctx, wi, ctx.p + wi * 100.0) as f64,
            );
            assert!(r.p_value > 1e-4, "{} at {q:?}: {r:?}", l.type_name());
            // the window is a quarter of the sphere; the guide sends more samples there
            // than the light alone does (twice as many, or most of them)
            let share = out as f64 / n as f64;
            let alone = {
                let mut rng = Pcg32::new(12, id.0 as u64);
                let (mut out, mut n) = (0usize, 0usize);
                for _ in 0..100_000 {
                    if let Some(s) =
                        plain.sample_li(id, &ctx, Vec2::new(rng.next_f32(), rng.next_f32()))
                    {
                        n += 1;
                        out += window(s.wi) as usize;
                    }
                }
                out as f64 / n as f64
            };
            assert!(
                share > 0.7 || share > 2.0 * alone,
                "{}: {share:.2} through the window, {alone:.2} unguided",
                l.type_name()
            );
            // the densities are the same through the mixture's both parts
            let wi = Vec3::new(0.8, 0.5, 0.33).normalize();
            let own = match l {
                Light::Envmap(e) => e.pdf(wi),
                _ => warp::uniform_sphere_pdf(),
            };
            assert!(lights.pdf_li(id, &ctx, wi, wi * 100.0) > 2.0 * own);
        }
    }
    // the scene-wide sampling of their particles: unbiased (the weights average to the
    // light's power) and through the window more often than alone
    for &id in &lights.infinite {
        let l = lights.get(id);
        if !matches!(l, Light::Envmap(_) | Light::Constant { .. }) {
            continue;
        }
        let share = |ls: &Lights| {
            let mut rng = Pcg32::new(13, id.0 as u64);
            let (mut out, mut sum, n) = (0usize, glam::DVec3::ZERO, 200_000);
            for _ in 0..n {
                let u = Vec2::new(rng.next_f32(), rng.next_f32());
                let v = Vec2::new(rng.next_f32(), rng.next_f32());
                if let Some(e) = ls.sample_le(id, u, v) {
                    out += window(-e.dir) as usize;
                    sum += e.weight.as_dvec3();
                }
            }
            (out as f64 / n as f64, sum / n as f64)
        };
        let ((guided, mean), (alone, _)) = (share(&lights), share(&plain));
        let power = lights.power(id).as_dvec3();
        let rel = ((mean - power) / power).abs().max_element();
        assert!(
            rel < 0.02,
            "{}: mean weight {mean} vs power {power}",
            l.type_name()
        );
        assert!(
            guided > 1.5 * alone,
            "{}: {guided:.2} of the particles through the window, {alone:.2} unguided",
            l.type_name()
        );
    }
    // outside every region the lights sample as they would alone
    let far = LightCtx {
        p: Vec3::new(5.0, 5.0, 5.0),
        n: Vec3::Y,
    };
    let wi = Vec3::new(-0.8, 0.5, 0.33).normalize();
    let constant = (0..lights.len())
        .map(|i| LightId(i as u32))
        .find(|&id| matches!(lights.get(id), Light::Constant { .. }))
        .unwrap();
    assert_eq!(
        lights.pdf_li(constant, &far, wi, wi * 100.0),
        warp::uniform_sphere_pdf()
    );
}
