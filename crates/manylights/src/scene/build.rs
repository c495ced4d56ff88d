//! Stage 3: instantiate a [`SceneDesc`] into the runtime [`Scene`].

use super::desc::{LightDesc, SceneDesc, ShapeDesc};
use super::{Scene, SceneError, SceneStats, Warning};
use crate::camera::Camera;
use crate::geometry::{build_geometry, LightId, Mesh, Object};
use crate::image::MAX_PIXELS;
use crate::light::{sampler::LightSamplerKind, AreaEmission, Envmap, Light, Lights};
use crate::math::{Frame, Transform};
use std::collections::BTreeMap;

/// Mesh, emission and sanitising report for one shape.
fn prepare(shape: ShapeDesc, warnings: &mut Vec<Warning>) -> (Mesh, Option<AreaEmission>) {
    let ShapeDesc {
        mut mesh,
        to_world,
        material,
        emission,
        loc,
    } = shape;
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
    (mesh, emission)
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
    let mut world = Vec::new();
    for s in shapes {
        let (m, e) = prepare(s, &mut warnings);
        if m.indices.is_empty() {
            continue;
        }
        world.push(meshes.len() as u32);
        meshes.push(m);
        emissions.push(e);
    }
    let mut group_objects: Vec<(Object, Vec<Transform>)> = Vec::new();
    let mut group_index = BTreeMap::new();
    for (gi, g) in groups.into_iter().enumerate() {
        let mut obj = Object {
            name: g.name.clone(),
            meshes: Vec::new(),
        };
        for s in g.shapes {
            let (m, e) = prepare(s, &mut warnings);
            if m.indices.is_empty() {
                continue;
            }
            obj.meshes.push(meshes.len() as u32);
            meshes.push(m);
            emissions.push(e);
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

    // area emissions, deduplicated per shape
    let mut area_emissions: Vec<AreaEmission> = Vec::new();
    let mut mesh_emission_index: Vec<Option<u32>> = Vec::with_capacity(meshes.len());
    for e in &emissions {
        mesh_emission_index.push(e.as_ref().map(|e| {
            area_emissions.push(e.clone());
            area_emissions.len() as u32 - 1
        }));
    }
    let emissive: Vec<bool> = mesh_emission_index.iter().map(|e| e.is_some()).collect();
    // tangents only where a normal map needs them (from the file, else from the uvs)
    let mut normal_mapped = 0usize;
    for m in &mut meshes {
        let nm = materials
            .get(m.material.0 as usize)
            .is_some_and(|mat| mat.normal_map.is_some());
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
    let mut geometry = build_geometry(meshes, &emissive, world, group_objects);
    geometry.set_alpha(alpha);

    // one light per emissive triangle, in the id order build_geometry assigned
    let mut lights: Vec<Light> = Vec::new();
    for inst in &geometry.instances {
        let xf = &inst.to_world;
        for &mi in &geometry.objects[inst.object as usize].meshes {
            let Some(e) = mesh_emission_index[mi as usize] else {
                continue;
            };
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
                    .filter(|&&m| emissive[m as usize])
                    .map(|&m| geometry.meshes[m as usize].triangle_count() as u32)
                    .sum::<u32>())
            .unwrap_or(0)
    );
    for ld in light_descs {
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
    let mut light_set = Lights {
        lights,
        emissions: area_emissions,
        infinite: Vec::new(),
        sampler: Default::default(),
        scene_center: center,
        scene_radius: radius,
    };
    light_set.rebuild_sampler(LightSamplerKind::Bvh);

    if geometry.triangle_count() == 0 {
        warnings.push(Warning {
            loc: Some(super::Location::new(&source, 0)),
            message: "the scene has no geometry".into(),
        });
    }
    let emits =
        (0..light_set.len()).any(|i| light_set.power(LightId(i as u32)).max_element() > 0.0);
    if !emits {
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
    for l in &light_set.lights {
        *light_counts.entry(l.type_name().to_string()).or_default() += 1;
        stats.texture_bytes += match l {
            Light::Envmap(e) => e.image.pixels.len() * std::mem::size_of::<crate::math::Rgb>(),
            Light::Profiled { profile, .. } => profile.bytes(),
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
