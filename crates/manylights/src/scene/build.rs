//! Stage 3: instantiate a [`SceneDesc`] into the runtime [`Scene`].

use super::desc::{Analytic, LightDesc, SceneDesc, ShapeDesc};
use super::{Scene, SceneError, SceneStats, Warning};
use crate::camera::Camera;
use crate::geometry::{build_geometry, Mesh, Object};
use crate::image::MAX_PIXELS;
use crate::light::{sampler::LightSamplerKind, AreaEmission, Envmap, Light, Lights};
use crate::material::Texture;
use crate::math::{Frame, Transform};
use std::collections::BTreeMap;

/// What one shape becomes: its mesh (in the world, or in its group's space), its emission,
/// and the analytic sphere it stands for when it is one light.
struct Prepared {
    mesh: Mesh,
    emission: Option<AreaEmission>,
    lamp: Option<Analytic>,
}

/// Rings of the tessellation rays find a sphere lamp by (its silhouette's solid angle
/// within 0.1% of the sphere's, so that sampling the sphere and hitting the tessellation
/// agree); one mesh shared by every lamp of a material.
const LAMP_RINGS: u32 = super::desc::SPHERE_RINGS;

/// The analytic shape (placed) of an emitter that is one light: uniform radiance,
/// one-sided, a sphere, disk or cylinder under a similarity.
pub(crate) fn lamp(
    emission: &Option<AreaEmission>,
    analytic: Option<Analytic>,
    to_world: &Transform,
) -> Option<Analytic> {
    let a = analytic?.transformed(to_world)?;
    let finite = match a {
        Analytic::Sphere { center, radius } => {
            radius > 0.0 && center.is_finite() && radius.is_finite()
        }
        Analytic::Disk { center, a, b } => {
            center.is_finite() && a.is_finite() && b.is_finite() && a.cross(b).length() > 0.0
        }
        Analytic::Cylinder(c) => c.is_proper(),
    };
    match emission {
        Some(AreaEmission {
            radiance: Texture::Constant(_),
            two_sided: false,
        }) if finite => Some(a),
        _ => None,
    }
}

/// Mesh, emission and sanitising report for one shape. An emitting analytic sphere with
/// uniform radiance under a similarity transform is one light ([`Light::Sphere`]).
fn prepare(shape: ShapeDesc, warnings: &mut Vec<Warning>) -> Prepared {
    // a sphere whose loader left its triangles to the build (a lamp, or so it seemed)
    let shape = match shape.tessellated() {
        std::borrow::Cow::Owned(mesh) => ShapeDesc { mesh, ..shape },
        std::borrow::Cow::Borrowed(_) => shape,
    };
    let ShapeDesc {
        mut mesh,
        to_world,
        material,
        emission,
        analytic,
        loc,
    } = shape;
    let lamp = lamp(&emission, analytic, &to_world);
    // into the world, or for a shape of a group into the group's space (Mitsuba lets a
    // shapegroup's shapes have their own to_world)
    if to_world != Transform::IDENTITY {
        mesh.transform(&to_world);
    }
    mesh.material = material;
    let rep = mesh.sanitize();
    if !rep.is_clean() {
        let mut parts = Vec::new();
        if rep.non_finite_vertices > 0 {
            parts.push(format!(
                "{} non-finite or absurdly far (beyond 1e12) vertices",
                rep.non_finite_vertices
            ));
        }
        if rep.degenerate_triangles > 0 {
            parts.push(format!("{} degenerate triangles", rep.degenerate_triangles));
        }
        if rep.out_of_range_triangles > 0 {
            parts.push(format!(
                "{} triangles with out-of-range indices",
                rep.out_of_range_triangles
            ));
        }
        if rep.bad_normals > 0 {
            parts.push(format!("{} bad normals", rep.bad_normals));
        }
        warnings.push(Warning {
            loc,
            message: format!(
                "shape '{}': dropped or repaired {}",
                mesh.name,
                parts.join(", ")
            ),
        });
    }
    Prepared {
        mesh,
        emission,
        lamp,
    }
}

/// The lights of a sun and sky: the sky rasterised as an environment map, the sun's disk
/// (while it is above the horizon); each only when its scale is above zero.
fn sunsky_lights(sky: &crate::light::sunsky::SunSky) -> Vec<Light> {
    use crate::light::sunsky::{SKY_HEIGHT, SKY_WIDTH};
    let mut out = Vec::new();
    if sky.sky_scale > 0.0 {
        let (image, to_world) = sky.bake_sky(SKY_WIDTH, SKY_HEIGHT);
        out.push(Light::Envmap(Box::new(Envmap::new(
            std::sync::Arc::new(image),
            to_world,
            1.0,
        ))));
    }
    let radiance = sky.sun_radiance();
    if radiance.max_element() > 0.0 {
        out.push(Light::Sun {
            dir: sky.sun_world(),
            one_minus_cos: sky.sun_cone().1,
            radiance,
        });
    }
    out
}

pub fn build(desc: SceneDesc) -> Result<Scene, SceneError> {
    let t0 = std::time::Instant::now();
    let SceneDesc {
        source,
        camera,
        film,
        integrator,
        spp,
        materials,
        shapes,
        groups,
        instances,
        lights: light_descs,
        mut warnings,
    } = desc;

    let film_loc = film.loc.clone().unwrap_or(super::Location::new(&source, 0));
    if film.width == 0 || film.height == 0 {
        return Err(SceneError::invalid(
            &film_loc,
            format!("image size {}x{} has no pixels", film.width, film.height),
        ));
    }
    if film.width.saturating_mul(film.height) > MAX_PIXELS
        || film.width > 1 << 17
        || film.height > 1 << 17
    {
        return Err(SceneError::invalid(
            &film_loc,
            format!(
                "image size {}x{} is too large (at most 2^30 pixels)",
                film.width, film.height
            ),
        ));
    }
    if spp == 0 {
        return Err(SceneError::invalid(
            &film_loc,
            "sample count must be at least 1",
        ));
    }

    // meshes: world shapes first, then each group's shapes
    let mut meshes = Vec::new();
    let mut emissions: Vec<Option<AreaEmission>> = Vec::new();
    // per mesh: the one light it is, where it is a lamp (in its object's space)
    let mut lamps_of: Vec<Option<Analytic>> = Vec::new();
    let mut world = Vec::new();
    // emitting spheres of the world: placements of one shared unit sphere per material,
    // each one light (its centre, radius and emission)
    let mut lamps: BTreeMap<u32, Vec<(Transform, AreaEmission)>> = BTreeMap::new();
    for s in shapes {
        if let Some(Analytic::Sphere {
            center: c,
            radius: r,
        }) = lamp(&s.emission, s.analytic, &s.to_world)
        {
            let xf = Transform::scale(glam::Vec3::splat(r)).then(&Transform::translate(c));
            let e = s.emission.expect("a lamp emits");
            lamps.entry(s.material.0).or_default().push((xf, e));
            continue;
        }
        let p = prepare(s, &mut warnings);
        if p.mesh.indices.is_empty() {
            continue;
        }
        world.push(meshes.len() as u32);
        meshes.push(p.mesh);
        emissions.push(p.emission);
        lamps_of.push(p.lamp);
    }
    let mut group_objects: Vec<(Object, Vec<Transform>)> = Vec::new();
    let mut group_index = BTreeMap::new();
    for (gi, g) in groups.into_iter().enumerate() {
        let mut obj = Object {
            name: g.name.clone(),
            meshes: Vec::new(),
        };
        for s in g.shapes {
            let p = prepare(s, &mut warnings);
            if p.mesh.indices.is_empty() {
                continue;
            }
            obj.meshes.push(meshes.len() as u32);
            meshes.push(p.mesh);
            emissions.push(p.emission);
            lamps_of.push(p.lamp);
        }
        group_index.insert(gi, group_objects.len());
        group_objects.push((obj, Vec::new()));
    }
    for inst in &instances {
        if let Some(&k) = group_index.get(&inst.group) {
            group_objects[k].1.push(inst.to_world);
        }
    }
    group_objects.retain(|(o, x)| !o.meshes.is_empty() && !x.is_empty());
    let mut lamp_emissions: BTreeMap<usize, Vec<AreaEmission>> = BTreeMap::new();
    for (material, placed) in lamps {
        let mut mesh = crate::geometry::shapes::sphere(glam::Vec3::ZERO, 1.0, LAMP_RINGS);
        mesh.name = "sphere lamps".into();
        mesh.material = crate::geometry::MaterialId(material);
        let obj = Object {
            name: mesh.name.clone(),
            meshes: vec![meshes.len() as u32],
        };
        emissions.push(Some(placed[0].1.clone()));
        lamps_of.push(Some(Analytic::Sphere {
            center: glam::Vec3::ZERO,
            radius: 1.0,
        }));
        meshes.push(mesh);
        lamp_emissions.insert(
            group_objects.len(),
            placed.iter().map(|p| p.1.clone()).collect(),
        );
        group_objects.push((obj, placed.into_iter().map(|p| p.0).collect()));
    }
    // an instanced lamp stays one light only if every placement keeps its shape
    for (o, xfs) in &group_objects {
        if xfs.iter().any(|x| x.uniform_scale().is_none()) {
            for &m in &o.meshes {
                lamps_of[m as usize] = None;
            }
        }
    }

    // area emissions, deduplicated per shape
    let mut area_emissions: Vec<AreaEmission> = Vec::new();
    let mut mesh_emission_index: Vec<Option<u32>> = Vec::with_capacity(meshes.len());
    for e in &emissions {
        mesh_emission_index.push(e.as_ref().map(|e| {
            area_emissions.push(e.clone());
            area_emissions.len() as u32 - 1
        }));
    }
    // each lamp placement's own emission (object k + 1: the world is object 0)
    let lamp_emission_index: BTreeMap<u32, Vec<u32>> = lamp_emissions
        .into_iter()
        .map(|(k, es)| {
            let ids = es
                .into_iter()
                .map(|e| {
                    area_emissions.push(e);
                    area_emissions.len() as u32 - 1
                })
                .collect();
            (k as u32 + 1, ids)
        })
        .collect();
    // lights per mesh: one for a lamp, else one per triangle
    let emitters: Vec<u32> = mesh_emission_index
        .iter()
        .zip(&meshes)
        .zip(&lamps_of)
        .map(|((e, m), s)| match (e, s) {
            (None, _) => 0,
            (Some(_), Some(_)) => 1,
            (Some(_), None) => m.triangle_count() as u32,
        })
        .collect();
    // tangents only where a normal map needs them (from the file, else from the uvs)
    let mut normal_mapped = 0usize;
    for m in &mut meshes {
        let nm = materials.get(m.material.0 as usize).is_some_and(|mat| {
            mat.normal_map
                .as_ref()
                .is_some_and(|n| n.kind == crate::material::NormalMapKind::Tangent)
        });
        if !nm {
            m.tangents = Vec::new();
            continue;
        }
        normal_mapped += 1;
        if m.tangents.is_empty() {
            m.compute_tangents();
        }
    }
    let alpha: Vec<_> = meshes
        .iter()
        .map(|m| {
            materials
                .get(m.material.0 as usize)
                .and_then(|mat| mat.alpha.clone())
        })
        .collect();
    let alpha_tested = alpha.iter().filter(|a| a.is_some()).count();
    let mut geometry = build_geometry(meshes, &emitters, world, group_objects);
    geometry.set_alpha(alpha);

    // one light per emissive triangle, in the id order build_geometry assigned
    let mut lights: Vec<Light> = Vec::new();
    let mut placement = vec![0usize; geometry.objects.len()];
    for inst in &geometry.instances {
        let xf = &inst.to_world;
        let k = placement[inst.object as usize];
        placement[inst.object as usize] += 1;
        let own = lamp_emission_index.get(&inst.object).map(|es| es[k]);
        for &mi in &geometry.objects[inst.object as usize].meshes {
            let Some(e) = mesh_emission_index[mi as usize] else {
                continue;
            };
            if let Some(a) = lamps_of[mi as usize].and_then(|a| a.transformed(xf)) {
                let emission = own.unwrap_or(e);
                lights.push(match a {
                    Analytic::Sphere { center, radius } => Light::Sphere {
                        center,
                        radius,
                        emission,
                    },
                    Analytic::Disk { center, a, b } => Light::Disk {
                        center,
                        a,
                        b,
                        emission,
                    },
                    Analytic::Cylinder(cyl) => Light::Cylinder { cyl, emission },
                });
                continue;
            }
            let m = &geometry.meshes[mi as usize];
            for t in 0..m.triangle_count() {
                let idx = m.indices[t];
                let v = m.vertices(t).map(|p| xf.point(p));
                let uv = if m.uvs.is_empty() {
                    [glam::Vec2::ZERO, glam::Vec2::X, glam::Vec2::Y]
                } else {
                    idx.map(|i| m.uvs[i as usize])
                };
                let c = (v[1] - v[0]).cross(v[2] - v[0]);
                let area = 0.5 * c.length();
                lights.push(Light::Triangle {
                    v,
                    uv,
                    n: c.normalize_or_zero(),
                    area,
                    emission: e,
                });
            }
        }
    }
    debug_assert_eq!(
        lights.len() as u32,
        geometry
            .instances
            .last()
            .map(|i| i.light_base
                + geometry.objects[i.object as usize]
                    .meshes
                    .iter()
                    .map(|&m| emitters[m as usize])
                    .sum::<u32>())
            .unwrap_or(0)
    );
    for ld in light_descs {
        if let LightDesc::SunSky(sky) = &ld {
            lights.extend(sunsky_lights(sky));
            continue;
        }
        lights.push(match ld {
            LightDesc::Point {
                position,
                intensity,
            } => Light::Point {
                p: position,
                intensity,
            },
            LightDesc::Spot {
                to_world,
                intensity,
                cutoff_deg,
                beam_width_deg,
            } => {
                let dir = to_world.vector(glam::Vec3::Z).normalize_or_zero();
                Light::Spot {
                    p: to_world.point(glam::Vec3::ZERO),
                    frame: Frame::from_normal(dir),
                    intensity,
                    cos_cutoff: cutoff_deg.to_radians().cos(),
                    cutoff: cutoff_deg.to_radians(),
                    beam_width: beam_width_deg.min(cutoff_deg).to_radians(),
                }
            }
            LightDesc::Directional {
                direction,
                irradiance,
            } => Light::Directional {
                dir: direction.normalize_or_zero(),
                irradiance,
            },
            LightDesc::Envmap {
                image,
                to_world,
                scale,
            } => Light::Envmap(Box::new(Envmap::new(image, to_world, scale))),
            LightDesc::Constant { radiance } => Light::Constant { radiance },
            LightDesc::SunSky(_) => unreachable!("handled above"),
            LightDesc::Profiled {
                position,
                frame,
                scale,
                profile,
            } => Light::Profiled {
                p: position,
                frame,
                scale,
                profile,
            },
        });
    }
    let (center, radius) = geometry.bounds.bounding_sphere();
    let triangle_means = if area_emissions.iter().any(|e| !e.radiance.is_constant()) {
        use rayon::prelude::*;
        lights
            .par_iter()
            .map(|l| match l {
                Light::Triangle { uv, emission, .. } => {
                    let r = &area_emissions[*emission as usize].radiance;
                    if r.is_constant() {
                        glam::Vec3::ZERO
                    } else {
                        crate::light::triangle_mean(r, *uv)
                    }
                }
                _ => glam::Vec3::ZERO,
            })
            .collect()
    } else {
        Vec::new()
    };
    let mut light_set = Lights {
        lights,
        emissions: area_emissions,
        triangle_means,
        infinite: Vec::new(),
        sampler: Default::default(),
        scene_center: center,
        scene_radius: radius,
        guide: Default::default(),
    };
    light_set.rebuild_sampler(LightSamplerKind::Bvh);

    if geometry.triangle_count() == 0 {
        warnings.push(Warning {
            loc: Some(super::Location::new(&source, 0)),
            message: "the scene has no geometry".into(),
        });
    }
    if !light_set.emit() {
        warnings.push(Warning {
            loc: Some(super::Location::new(&source, 0)),
            message: "the scene has no emitters: the image will be black".into(),
        });
    }

    let cam = Camera::new(
        camera.to_world,
        camera.fov_deg,
        camera.fov_axis,
        film.width,
        film.height,
        camera.near_clip,
        camera.far_clip,
        camera.lens_radius,
        camera.focus_distance,
        film.filter.clone(),
    );

    let mut stats = SceneStats {
        triangles: geometry.triangle_count(),
        instanced_triangles: geometry.instanced_triangle_count(),
        meshes: geometry.meshes.len(),
        normal_mapped_meshes: normal_mapped,
        alpha_tested_meshes: alpha_tested,
        instances: geometry.instances.len(),
        geometry_bytes: geometry.memory_bytes(),
        ..Default::default()
    };
    let mut mat_counts: BTreeMap<String, usize> = BTreeMap::new();
    for m in &materials {
        *mat_counts.entry(m.type_name().to_string()).or_default() += 1;
        stats.texture_bytes += m.texture_memory();
    }
    stats.materials_by_type = mat_counts.into_iter().collect();
    let mut light_counts: BTreeMap<String, usize> = BTreeMap::new();
    // (fixtures of one IES file share its profile: counted once)
    let mut profiles = std::collections::HashSet::new();
    for l in &light_set.lights {
        *light_counts.entry(l.type_name().to_string()).or_default() += 1;
        stats.texture_bytes += match l {
            Light::Envmap(e) => e.image.pixels.len() * std::mem::size_of::<crate::math::Rgb>(),
            Light::Profiled { profile, .. } if profiles.insert(std::sync::Arc::as_ptr(profile)) => {
                profile.bytes()
            }
            _ => 0,
        };
    }
    stats.lights_by_type = light_counts.into_iter().collect();
    stats.build_seconds = t0.elapsed().as_secs_f64();

    Ok(Scene {
        source,
        geometry,
        materials,
        lights: light_set,
        camera: cam,
        spp,
        integrator,
        warnings,
        stats,
    })
}
