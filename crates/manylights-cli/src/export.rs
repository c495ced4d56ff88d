//! `manylights export`: the *loaded* scene in a neutral form, for other renderers (the
//! benchmark report builds its Blender Cycles scene from it, `tools/report/cycles_render.py`).
//!
//! `DIR/scene.json` holds the camera, film, integrator depth, materials (type and
//! parameters as the loader resolved them), emitters and a list of meshes; each mesh is a
//! little-endian binary PLY of **world-space** triangles (`mesh-NNNN.ply`: `x y z`, then
//! `nx ny nz` when the mesh has shading normals, then `u v` when it has texture
//! coordinates; faces as `uchar 3, uint` indices). Shapes without emission that share a
//! material and the same attributes are merged into one mesh; every emitting shape has its
//! own. Bitmaps (textures, environment maps) are written as linear float EXRs beside them.
//! Instanced groups are flattened, placed as `scene::build` places them.
//!
//! Conventions are the renderer's (Mitsuba's): the camera looks down its +z with +y up and
//! +x to the image's **left**; an emitter's front is its triangles' winding normal; texture
//! coordinates index images with row 0 at v = 0; a lat-long map's u = 0 column looks down
//! −z of its frame and v = 0 is its +y pole.

use anyhow::{bail, Context, Result};
use manylights::camera::{Camera, FovAxis, PixelFilter};
use manylights::geometry::Mesh;
use manylights::image::Image;
use manylights::light::AreaEmission;
use manylights::material::bsdf::ROUGH_TRANSMITTANCE_RES;
use manylights::material::microfacet::{fresnel_dielectric, fresnel_diffuse_reflectance};
use manylights::material::{MaterialKind, MicrofacetType, Texture};
use manylights::math::Transform;
use manylights::scene::desc::{LightDesc, SceneDesc};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::sync::Arc;

/// What an export wrote (for the summary line and tests).
pub struct ExportSummary {
    pub meshes: usize,
    pub triangles: usize,
    pub textures: usize,
}

/// Writes `desc` (resolution and spp already applied) into `dir`.
pub fn export(desc: &SceneDesc, dir: &Path) -> Result<ExportSummary> {
    if desc.film.width == 0 || desc.film.height == 0 {
        bail!("the image has no pixels");
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut tex = Textures::new(dir);

    // camera, as the renderer builds it (the field of view resolved for this aspect)
    let c = &desc.camera;
    let cam = Camera::new(
        c.to_world,
        c.fov_deg,
        c.fov_axis,
        desc.film.width,
        desc.film.height,
        c.near_clip,
        c.far_clip,
        c.lens_radius,
        c.focus_distance,
        desc.film.filter.clone(),
    );
    let m = c.to_world.m;
    let origin = c.to_world.point(glam::Vec3::ZERO);
    let camera = json!({
        "to_world": mat4_rows(&c.to_world),
        "origin": v3(origin),
        "forward": v3(c.to_world.vector(glam::Vec3::Z).normalize_or_zero()),
        "up": v3(c.to_world.vector(glam::Vec3::Y).normalize_or_zero()),
        "left": v3(c.to_world.vector(glam::Vec3::X).normalize_or_zero()),
        "tan_half": [cam.tan_half.x, cam.tan_half.y],
        "fov_x_deg": 2.0 * cam.tan_half.x.atan().to_degrees(),
        "fov_y_deg": 2.0 * cam.tan_half.y.atan().to_degrees(),
        "fov_deg": c.fov_deg,
        "fov_axis": match c.fov_axis {
            FovAxis::X => "x",
            FovAxis::Y => "y",
            FovAxis::Diagonal => "diagonal",
            FovAxis::Smaller => "smaller",
            FovAxis::Larger => "larger",
        },
        "near_clip": c.near_clip,
        "far_clip": c.far_clip,
        "lens_radius": c.lens_radius,
        "focus_distance": c.focus_distance,
        "mirrors_handedness": m.determinant() < 0.0,
    });
    let filter = match desc.film.filter {
        PixelFilter::Box { radius } => json!({"type": "box", "radius": radius}),
        PixelFilter::Tent { radius } => json!({"type": "tent", "radius": radius}),
        PixelFilter::Gaussian { stddev } => json!({"type": "gaussian", "stddev": stddev}),
    };

    let mut materials = Vec::new();
    for mat in &desc.materials {
        materials.push(material_json(mat, &mut tex)?);
    }

    // world-space meshes, grouped by (material, emission, attributes)
    struct Group {
        mesh: Mesh,
        emission: Option<AreaEmission>,
        shapes: Vec<String>,
    }
    let mut groups: Vec<Group> = Vec::new();
    let mut index: BTreeMap<String, usize> = BTreeMap::new();
    let mut add = |mut mesh: Mesh, to_world: &Transform, emission: &Option<AreaEmission>| {
        if *to_world != Transform::IDENTITY {
            mesh.transform(to_world);
        }
        mesh.sanitize();
        if mesh.indices.is_empty() {
            return;
        }
        // emitters keep a mesh each, as the scene has them: Cycles' light tree bounds a mesh
        // as a whole before it looks inside, and merged small emitters sample worse
        let key = emission.is_none().then(|| {
            format!(
                "{} {} {}",
                mesh.material.0,
                !mesh.normals.is_empty(),
                !mesh.uvs.is_empty()
            )
        });
        let name = mesh.name.clone();
        match key.as_ref().and_then(|k| index.get(k)) {
            Some(&g) => {
                let dst = &mut groups[g].mesh;
                let base = dst.positions.len() as u32;
                dst.positions.extend_from_slice(&mesh.positions);
                dst.normals.extend_from_slice(&mesh.normals);
                dst.uvs.extend_from_slice(&mesh.uvs);
                dst.indices
                    .extend(mesh.indices.iter().map(|t| t.map(|i| i + base)));
                groups[g].shapes.push(name);
            }
            None => {
                if let Some(k) = key {
                    index.insert(k, groups.len());
                }
                groups.push(Group {
                    mesh,
                    emission: emission.clone(),
                    shapes: vec![name],
                });
            }
        }
    };
    for s in &desc.shapes {
        let mut mesh = s.tessellated().into_owned();
        mesh.material = s.material;
        add(mesh, &s.to_world, &s.emission);
    }
    for inst in &desc.instances {
        let Some(g) = desc.groups.get(inst.group) else {
            continue;
        };
        // as scene::build does: a group's shapes are in its object space
        for s in &g.shapes {
            let mut mesh = s.tessellated().into_owned();
            mesh.material = s.material;
            add(mesh, &inst.to_world, &s.emission);
        }
    }
    let mut meshes = Vec::new();
    let mut triangles = 0;
    for (k, g) in groups.iter().enumerate() {
        let file = format!("mesh-{k:04}.ply");
        write_ply(&dir.join(&file), &g.mesh)?;
        triangles += g.mesh.indices.len();
        let emission = match &g.emission {
            None => Value::Null,
            Some(e) => json!({
                "radiance": tex.json(&e.radiance)?,
                "two_sided": e.two_sided,
            }),
        };
        meshes.push(json!({
            "file": file,
            "material": g.mesh.material.0,
            "vertices": g.mesh.positions.len(),
            "triangles": g.mesh.indices.len(),
            "normals": !g.mesh.normals.is_empty(),
            "uvs": !g.mesh.uvs.is_empty(),
            "emission": emission,
            "shapes": g.shapes,
        }));
    }

    let mut lights = Vec::new();
    // (baked skies live until the export is written: `tex` knows images by address)
    let mut baked = Vec::new();
    for l in &desc.lights {
        if let LightDesc::SunSky(sky) = l {
            // the sky as the environment map we render, the sun as a distant disk
            use manylights::light::sunsky::{SKY_HEIGHT, SKY_WIDTH};
            if sky.sky_scale > 0.0 {
                let (image, to_world) = sky.bake_sky(SKY_WIDTH, SKY_HEIGHT);
                baked.push(std::sync::Arc::new(image));
                lights.push(json!({
                    "type": "envmap",
                    "file": tex.image(&baked[baked.len() - 1])?,
                    "to_world": mat4_rows(&to_world),
                    "scale": 1.0,
                }));
            }
            let radiance = sky.sun_radiance();
            if radiance.max_element() > 0.0 {
                let omega = manylights::light::sun_solid_angle(sky.sun_cone().1);
                lights.push(json!({
                    "type": "sun",
                    "direction": v3(-sky.sun_world()),
                    "irradiance": v3(radiance * omega),
                    "angle_deg": sky.sun_aperture_deg,
                }));
            }
            continue;
        }
        lights.push(match l {
            LightDesc::Point {
                position,
                intensity,
            } => json!({"type": "point", "position": v3(*position), "intensity": v3(*intensity)}),
            LightDesc::Spot {
                to_world,
                intensity,
                cutoff_deg,
                beam_width_deg,
            } => json!({
                "type": "spot",
                "to_world": mat4_rows(to_world),
                "position": v3(to_world.point(glam::Vec3::ZERO)),
                "direction": v3(to_world.vector(glam::Vec3::Z).normalize_or_zero()),
                "intensity": v3(*intensity),
                "cutoff_deg": cutoff_deg,
                "beam_width_deg": beam_width_deg,
            }),
            LightDesc::Directional {
                direction,
                irradiance,
            } => json!({
                "type": "directional",
                "direction": v3(direction.normalize_or_zero()),
                "irradiance": v3(*irradiance),
            }),
            LightDesc::Envmap {
                image,
                to_world,
                scale,
            } => json!({
                "type": "envmap",
                "file": tex.image(image)?,
                "to_world": mat4_rows(to_world),
                "scale": scale,
            }),
            LightDesc::Constant { radiance } => {
                json!({"type": "constant", "radiance": v3(*radiance)})
            }
            LightDesc::SunSky(_) => unreachable!("written above"),
            LightDesc::Profiled {
                position,
                frame,
                scale,
                profile,
            } => {
                let mut j = json!({
                    "type": profile.type_name(),
                    "position": v3(*position),
                    "axes": [v3(frame.s), v3(frame.t), v3(frame.n)],
                    "scale": v3(*scale),
                    "file": tex.image(profile.image())?,
                });
                if let manylights::light::profile::ProfileKind::Projection { half_w, half_h } =
                    profile.kind
                {
                    j["window"] = json!([half_w, half_h]);
                }
                j
            }
        });
    }

    let doc = json!({
        "format": "manylights-export 1",
        "source": desc.source.display().to_string(),
        "resolution": [desc.film.width, desc.film.height],
        "spp": desc.spp,
        "integrator": {
            "name": desc.integrator.name,
            "max_depth": desc.integrator.max_depth,
            "rr_depth": desc.integrator.rr_depth,
            "hide_emitters": desc.integrator.hide_emitters,
        },
        "camera": camera,
        "filter": filter,
        "materials": materials,
        "meshes": meshes,
        "lights": lights,
        "triangles": triangles,
        "warnings": desc.warnings.iter().map(|w| w.to_string()).collect::<Vec<_>>(),
    });
    let path = dir.join("scene.json");
    let tmp = dir.join("scene.json.tmp");
    std::fs::write(&tmp, serde_json::to_string_pretty(&doc)? + "\n")
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display()))?;
    Ok(ExportSummary {
        meshes: meshes.len(),
        triangles,
        textures: tex.written.len(),
    })
}

fn v3(v: glam::Vec3) -> Value {
    json!([v.x, v.y, v.z])
}

/// Row-major 4×4.
fn mat4_rows(t: &Transform) -> Value {
    let r = t.m.transpose().to_cols_array_2d();
    json!(r)
}

fn distribution(d: MicrofacetType) -> &'static str {
    match d {
        MicrofacetType::Ggx => "ggx",
        MicrofacetType::Beckmann => "beckmann",
    }
}

fn material_json(mat: &manylights::material::Material, tex: &mut Textures) -> Result<Value> {
    let mut j = match &mat.kind {
        MaterialKind::Diffuse { reflectance } => json!({
            "type": "diffuse",
            "reflectance": tex.json(reflectance)?,
        }),
        MaterialKind::Blend {
            first,
            second,
            weight,
        } => json!({
            "type": "blendbsdf",
            "weight": tex.json(weight)?,
            "first": material_json(first, tex)?,
            "second": material_json(second, tex)?,
        }),
        MaterialKind::RoughDiffuse {
            reflectance,
            alpha,
            fast,
        } => json!({
            "type": "roughdiffuse",
            "reflectance": tex.json(reflectance)?,
            "alpha": tex.json(alpha)?,
            "use_fast_approx": fast,
        }),
        MaterialKind::Conductor { eta, k, specular } => json!({
            "type": "conductor",
            "eta": v3(*eta), "k": v3(*k),
            "specular_reflectance": tex.json(specular)?,
        }),
        MaterialKind::RoughConductor {
            distribution: d,
            alpha_u,
            alpha_v,
            eta,
            k,
            specular,
        } => json!({
            "type": "roughconductor",
            "distribution": distribution(*d),
            "alpha_u": tex.json(alpha_u)?, "alpha_v": tex.json(alpha_v)?,
            "eta": v3(*eta), "k": v3(*k),
            "specular_reflectance": tex.json(specular)?,
        }),
        MaterialKind::Plastic {
            eta,
            diffuse,
            specular,
            nonlinear,
        } => json!({
            "type": "plastic",
            "eta": eta,
            "diffuse_reflectance": tex.json(diffuse)?,
            "specular_reflectance": tex.json(specular)?,
            "nonlinear": nonlinear,
            // as for roughplastic: 1 − Fresnel at cosines 0..1, internal diffuse reflectance
            "external_transmittance": (0..ROUGH_TRANSMITTANCE_RES)
                .map(|i| {
                    let mu = (i as f32 / (ROUGH_TRANSMITTANCE_RES - 1) as f32).max(1e-6);
                    1.0 - fresnel_dielectric(mu, *eta).0
                })
                .collect::<Vec<f32>>(),
            "internal_reflectance": fresnel_diffuse_reflectance(1.0 / *eta),
        }),
        MaterialKind::RoughPlastic {
            distribution: d,
            alpha,
            eta,
            diffuse,
            specular,
            nonlinear,
            tables,
        } => json!({
            "type": "roughplastic",
            "distribution": distribution(*d),
            "alpha": alpha,
            "eta": eta,
            "diffuse_reflectance": tex.json(diffuse)?,
            "specular_reflectance": tex.json(specular)?,
            "nonlinear": nonlinear,
            // Mitsuba's tables, as our BSDF uses them: transmittance into the coating at
            // cosines 0..1 (evenly spaced) and the internal diffuse reflectance
            "external_transmittance": tables.external_transmittance,
            "internal_reflectance": tables.internal_reflectance,
        }),
        MaterialKind::Dielectric {
            eta,
            reflect,
            transmit,
        } => json!({
            "type": "dielectric",
            "eta": eta,
            "specular_reflectance": tex.json(reflect)?,
            "specular_transmittance": tex.json(transmit)?,
        }),
        MaterialKind::ThinDielectric {
            eta,
            reflect,
            transmit,
        } => json!({
            "type": "thindielectric",
            "eta": eta,
            "specular_reflectance": tex.json(reflect)?,
            "specular_transmittance": tex.json(transmit)?,
        }),
        MaterialKind::RoughDielectric {
            distribution: d,
            alpha_u,
            alpha_v,
            eta,
            reflect,
            transmit,
        } => json!({
            "type": "roughdielectric",
            "distribution": distribution(*d),
            "alpha_u": tex.json(alpha_u)?, "alpha_v": tex.json(alpha_v)?,
            "eta": eta,
            "specular_reflectance": tex.json(reflect)?,
            "specular_transmittance": tex.json(transmit)?,
        }),
        MaterialKind::MetallicRoughness {
            base,
            metallic,
            alpha,
            plastic_alpha,
            eta,
            ..
        } => json!({
            "type": "metallicroughness",
            "base_color": tex.json(base)?,
            "metallic": tex.json(metallic)?,
            "alpha": tex.json(alpha)?,
            "plastic_alpha": plastic_alpha,
            "eta": eta,
        }),
        MaterialKind::Null => json!({"type": "null"}),
    };
    j["name"] = json!(mat.name);
    j["two_sided"] = json!(mat.two_sided);
    Ok(j)
}

/// Bitmaps written once each (by identity), named `tex-NNN.exr`.
struct Textures<'a> {
    dir: &'a Path,
    written: Vec<(*const Image, String)>,
}

impl<'a> Textures<'a> {
    fn new(dir: &'a Path) -> Self {
        Textures {
            dir,
            written: Vec::new(),
        }
    }

    fn image(&mut self, image: &Arc<Image>) -> Result<String> {
        let ptr = Arc::as_ptr(image);
        if let Some((_, f)) = self.written.iter().find(|(p, _)| *p == ptr) {
            return Ok(f.clone());
        }
        let file = format!("tex-{:03}.exr", self.written.len());
        image
            .write_exr(&self.dir.join(&file), &[], &[])
            .with_context(|| format!("writing {file}"))?;
        self.written.push((ptr, file.clone()));
        Ok(file)
    }

    fn json(&mut self, t: &Texture) -> Result<Value> {
        let affine = |a: &glam::Affine2| {
            let (m, t) = (a.matrix2, a.translation);
            json!([[m.x_axis.x, m.y_axis.x, t.x], [m.x_axis.y, m.y_axis.y, t.y]])
        };
        Ok(match t {
            Texture::Constant(c) => json!({"rgb": v3(*c)}),
            Texture::Bitmap {
                image,
                to_uv,
                wrap,
                filter,
                scale,
                ..
            } => json!({
                "bitmap": self.image(image)?,
                "to_uv": affine(to_uv),
                "wrap": match wrap {
                    manylights::material::texture::Wrap::Repeat => "repeat",
                    manylights::material::texture::Wrap::Mirror => "mirror",
                    manylights::material::texture::Wrap::Clamp => "clamp",
                },
                "filter": match filter {
                    manylights::material::texture::Filter::Bilinear => "bilinear",
                    manylights::material::texture::Filter::Nearest => "nearest",
                },
                "scale": v3(*scale),
                "mean": v3(t.mean()),
            }),
            Texture::Checkerboard { a, b, to_uv } => json!({
                "checkerboard": {"color0": v3(*a), "color1": v3(*b), "to_uv": affine(to_uv)},
                "mean": v3(t.mean()),
            }),
        })
    }
}

/// Little-endian binary PLY of a world-space mesh.
fn write_ply(path: &Path, mesh: &Mesh) -> Result<()> {
    let n = mesh.positions.len();
    let has_n = mesh.normals.len() == n && n > 0;
    let has_uv = mesh.uvs.len() == n && n > 0;
    let mut head = format!(
        "ply\nformat binary_little_endian 1.0\ncomment manylights export (world space)\n\
         element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
    );
    if has_n {
        head += "property float nx\nproperty float ny\nproperty float nz\n";
    }
    if has_uv {
        head += "property float u\nproperty float v\n";
    }
    head += &format!(
        "element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        mesh.indices.len()
    );
    let mut buf = Vec::with_capacity(head.len() + n * 32 + mesh.indices.len() * 13);
    buf.extend_from_slice(head.as_bytes());
    for i in 0..n {
        let mut put = |v: f32| buf.extend_from_slice(&v.to_le_bytes());
        let p = mesh.positions[i];
        put(p.x);
        put(p.y);
        put(p.z);
        if has_n {
            let q = mesh.normals[i];
            put(q.x);
            put(q.y);
            put(q.z);
        }
        if has_uv {
            let t = mesh.uvs[i];
            put(t.x);
            put(t.y);
        }
    }
    for t in &mesh.indices {
        buf.push(3);
        for i in t {
            buf.extend_from_slice(&i.to_le_bytes());
        }
    }
    let mut f =
        std::fs::File::create(path).with_context(|| format!("writing {}", path.display()))?;
    f.write_all(&buf)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
