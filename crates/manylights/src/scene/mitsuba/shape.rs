//! Mitsuba shapes and emitters → shape and light descriptions: mesh files, the analytic
//! shapes (tessellated), shape groups and instances, area emitters on shapes, and the
//! point, spot, directional, environment and constant emitters (daylight: `daylight.rs`).

use super::props::Props;
use super::xml::Element;
use super::Loader;
use crate::geometry::{shapes, Mesh};
use crate::image::Image;
use crate::light::AreaEmission;
use crate::material::Texture;
use crate::math::{Frame, Transform};
use crate::scene::desc::{Analytic, GroupDesc, InstanceDesc, LightDesc, ShapeDesc};
use crate::scene::{ies, SceneError};
use glam::Vec3;
use std::sync::Arc;

impl<'a> Loader<'a> {
    // ------------------------------------------------------------------------- shapes

    pub(super) fn mesh_file(
        &mut self,
        p: &Props,
        el: &Element,
        ty: &str,
    ) -> Result<Mesh, SceneError> {
        let (file, floc) = p
            .string("filename")
            .ok_or_else(|| SceneError::invalid(&el.loc, format!("{ty} shape needs a filename")))?;
        let path = el.dir.join(&file);
        if !path.is_file() {
            return Err(SceneError::invalid(
                &floc,
                format!("mesh file {} not found", path.display()),
            ));
        }
        let mut mesh = if ty == "obj" {
            let flip_v = p.bool("flip_tex_coords", true)?;
            let mut parts = crate::scene::obj::load_meshes(&path, flip_v)?;
            for w in parts.warnings.drain(..) {
                self.desc.warnings.push(w);
            }
            crate::scene::obj::merge(parts.meshes.into_iter().map(|(m, _)| m).collect())
        } else {
            let flip_v = p.bool("flip_tex_coords", false)?;
            crate::scene::ply::load_mesh(&path, flip_v)?
        };
        mesh.name = file;
        if p.bool("face_normals", false)? {
            mesh.normals.clear();
        } else if mesh.normals.is_empty() {
            // Mitsuba smooths a mesh that comes without normals
            mesh.compute_angle_weighted_normals();
        }
        p.ignore(&["max_smooth_angle", "collapse"]);
        Ok(mesh)
    }

    /// Handles a `<shape>`; `group` collects shapes of a shapegroup instead of the scene.
    pub(super) fn shape(
        &mut self,
        el: &'a Element,
        group: Option<usize>,
    ) -> Result<(), SceneError> {
        let p = Props::new(el, "shape");
        let ty = p.ty().to_string();
        let to_world = p.transform("to_world")?.unwrap_or_default();
        let mut analytic = true;
        let mut shape_kind = None; // the analytic shape, for an emitter that is one light
        let mut sphere = None; // a sphere's centre and radius, its tessellation deferred
        let mut mesh = match ty.as_str() {
            "rectangle" => shapes::rectangle(),
            "cube" => shapes::cube(),
            "disk" => {
                shape_kind = Some(Analytic::Disk {
                    center: Vec3::ZERO,
                    a: Vec3::X,
                    b: Vec3::Y,
                });
                shapes::disk(crate::light::disk::SEGMENTS)
            }
            "sphere" => {
                let c = p.point("center")?.unwrap_or(Vec3::ZERO);
                let r = p.float("radius", 1.0)?;
                if r <= 0.0 {
                    return Err(SceneError::invalid(
                        &el.loc,
                        "sphere radius must be positive",
                    ));
                }
                shape_kind = Some(Analytic::Sphere {
                    center: c,
                    radius: r,
                });
                // tessellated below unless it is a lamp, whose triangles the build shares
                sphere = Some((c, r));
                Mesh::default()
            }
            "cylinder" => {
                let p0 = p.point("p0")?.unwrap_or(Vec3::ZERO);
                let p1 = p.point("p1")?.unwrap_or(Vec3::Z);
                let r = p.float("radius", 1.0)?;
                let axis = p1 - p0;
                if axis.length() == 0.0 || r <= 0.0 {
                    return Err(SceneError::invalid(
                        &el.loc,
                        "cylinder needs p0 != p1 and a positive radius",
                    ));
                }
                let mut m = shapes::cylinder(r, crate::light::cylinder::SEGMENTS);
                let f = crate::math::Frame::from_normal(axis.normalize());
                shape_kind = Some(Analytic::Cylinder(crate::light::cylinder::Cylinder {
                    base: p0,
                    a: f.s * r,
                    b: f.t * r,
                    h: axis,
                }));
                let local = Transform::new(glam::Mat4::from_cols(
                    f.s.extend(0.0),
                    f.t.extend(0.0),
                    axis.extend(0.0),
                    p0.extend(1.0),
                ));
                m.transform(&local);
                m
            }
            "obj" | "ply" => {
                analytic = false;
                self.mesh_file(&p, el, &ty)?
            }
            "shapegroup" => {
                let gi = self.desc.groups.len();
                let name = el.attr("id").unwrap_or("shapegroup").to_string();
                self.desc.groups.push(GroupDesc {
                    name: name.clone(),
                    shapes: Vec::new(),
                });
                self.groups.insert(name, gi);
                for s in p.children("shape") {
                    self.shape(s, Some(gi))?;
                }
                self.finish(p);
                return Ok(());
            }
            "instance" => {
                let r = p.refs().first().copied().ok_or_else(|| {
                    SceneError::invalid(&el.loc, "instance needs a <ref> to a shapegroup")
                })?;
                let id = r.attr("id").unwrap_or("");
                let gi = *self.groups.get(id).ok_or_else(|| {
                    SceneError::invalid(
                        &r.loc,
                        format!("'{id}' is not a shapegroup defined before"),
                    )
                })?;
                self.desc.instances.push(InstanceDesc {
                    group: gi,
                    to_world,
                });
                self.finish(p);
                return Ok(());
            }
            "serialized" => {
                p.ignore(&["filename", "shape_index", "face_normals", "flip_normals"]);
                p.children("bsdf");
                p.refs();
                p.children("emitter");
                let loc = el.loc.clone();
                self.warn(&loc, "shape 'serialized' (Mitsuba's binary mesh format) is not supported; skipped — convert it to PLY");
                self.finish(p);
                return Ok(());
            }
            other => {
                let other = other.to_string();
                let loc = el.loc.clone();
                self.warn(
                    &loc,
                    format!("shape type '{other}' is not supported; skipped"),
                );
                return Ok(());
            }
        };
        // analytic shapes keep their normal through mirroring transforms (Mitsuba): the
        // winding turns back, the shading normals (transformed as normals) are right
        let mirrored = analytic && to_world.swaps_handedness();
        if mirrored {
            mesh.reverse_winding();
        }
        let flipped = p.bool("flip_normals", false)?;
        if flipped {
            mesh.flip();
            shape_kind = None; // (emitting inwards: its triangles stay the lights)
        }
        if mesh.name.is_empty() || analytic {
            mesh.name = el.attr("id").unwrap_or(&ty).to_string();
        }
        // material: a nested bsdf, or a reference to one
        let mut material = None;
        for b in p.children("bsdf").into_iter().chain(p.refs()) {
            let target = if b.tag == "ref" { self.resolve(b)? } else { b };
            if target.tag != "bsdf" {
                if target.tag == "texture" || target.tag == "emitter" {
                    continue;
                }
                return Err(SceneError::invalid(
                    &b.loc,
                    format!("shape references a <{}>, expected a bsdf", target.tag),
                ));
            }
            if material.is_some() {
                let loc = b.loc.clone();
                self.warn(&loc, "shape has more than one bsdf; using the first");
                continue;
            }
            material = Some(self.material_of(b)?);
        }
        // Mitsuba (3 and 0.6) gives a shape without a bsdf diffuse 0.5, and an emitting one
        // a black diffuse: a lamp does not reflect
        let emits = p
            .children("emitter")
            .iter()
            .any(|e| e.attr("type") == Some("area"));
        let material = match material {
            Some(m) => m,
            None if emits => self.black_material(),
            None => self.default_material(),
        };
        let mut emission = None;
        for e in p.children("emitter") {
            let ep = Props::new(e, "emitter");
            if ep.ty() != "area" {
                let loc = e.loc.clone();
                let t = ep.ty().to_string();
                self.warn(
                    &loc,
                    format!("emitter '{t}' inside a shape is not supported (only area)"),
                );
                continue;
            }
            let radiance = self.tex_param(&ep, "radiance", Texture::constant(1.0))?;
            emission = Some(AreaEmission {
                radiance,
                two_sided: false,
            });
            self.finish(ep);
        }
        self.finish(p);
        let mut shape = ShapeDesc {
            mesh,
            to_world,
            material,
            emission,
            analytic: shape_kind,
            loc: Some(el.loc.clone()),
        };
        // a sphere lamp of the world keeps no triangles of its own: ten thousand lamps
        // would be 90 M triangles tessellated and dropped by the build
        if let Some((c, r)) = sphere {
            if group.is_some() || !shape.is_world_lamp() {
                let name = std::mem::take(&mut shape.mesh.name);
                shape.mesh = shapes::sphere(c, r, crate::scene::desc::SPHERE_RINGS);
                shape.mesh.name = name;
                if mirrored {
                    shape.mesh.reverse_winding();
                }
                if flipped {
                    shape.mesh.flip();
                }
            }
        }
        match group {
            Some(g) => self.desc.groups[g].shapes.push(shape),
            None => self.desc.shapes.push(shape),
        }
        Ok(())
    }

    // ----------------------------------------------------------------------- emitters

    /// A `point` or `spot` with an IES file (`filename`, our extension): the fixture at
    /// `position` or `to_world`'s origin, its axis (the IES nadir) along `to_world`'s +z,
    /// 0° along +x and 90° along −y, its candela values × `intensity` (default 1).
    fn ies_emitter(
        &mut self,
        p: &Props<'a>,
        el: &'a Element,
        ty: &str,
        to_world: Option<Transform>,
    ) -> Result<LightDesc, SceneError> {
        let (file, _) = p
            .string("filename")
            .ok_or_else(|| SceneError::invalid(&el.loc, "filename must be a string"))?;
        let to_world = to_world.unwrap_or_default();
        let position = match p.point("position")? {
            Some(x) => x,
            None => to_world.point(Vec3::ZERO),
        };
        let profile =
            ies::cached_profile(&mut self.ies, &el.dir.join(&file), &mut self.desc.warnings)?;
        if ty == "spot" {
            for name in ["cutoff_angle", "beam_width"] {
                if p.has(name) {
                    self.warn(
                        &el.loc,
                        format!("spot \"{name}\" is ignored: the IES file gives the beam"),
                    );
                }
            }
            p.ignore(&["cutoff_angle", "beam_width"]);
        }
        let frame = Frame::from_axes(
            to_world.vector(Vec3::X),
            to_world.vector(Vec3::Y),
            to_world.vector(Vec3::Z),
        )
        .ok_or_else(|| SceneError::invalid(&el.loc, format!("{ty}: to_world is singular")))?;
        Ok(LightDesc::Profiled {
            position,
            frame,
            scale: p
                .color("intensity", &mut self.desc.warnings)?
                .unwrap_or(Vec3::ONE),
            profile,
        })
    }

    pub(super) fn emitter(&mut self, el: &'a Element) -> Result<(), SceneError> {
        let p = Props::new(el, "emitter");
        let ty = p.ty().to_string();
        let to_world = p.transform("to_world")?;
        let light = match ty.as_str() {
            "point" | "spot" if p.has("filename") => self.ies_emitter(&p, el, &ty, to_world)?,
            "point" => {
                let pos = match p.point("position")? {
                    Some(x) => x,
                    None => to_world.unwrap_or_default().point(Vec3::ZERO),
                };
                LightDesc::Point {
                    position: pos,
                    intensity: p
                        .color("intensity", &mut self.desc.warnings)?
                        .unwrap_or(Vec3::ONE),
                }
            }
            "spot" => {
                let cutoff = p.float("cutoff_angle", 20.0)?;
                let beam = p.float("beam_width", cutoff * 0.75)?;
                if !(cutoff > 0.0 && cutoff <= 180.0) {
                    return Err(SceneError::invalid(
                        &el.loc,
                        "spot cutoff_angle must be in (0, 180]",
                    ));
                }
                LightDesc::Spot {
                    to_world: to_world.unwrap_or_default(),
                    intensity: p
                        .color("intensity", &mut self.desc.warnings)?
                        .unwrap_or(Vec3::ONE),
                    cutoff_deg: cutoff,
                    beam_width_deg: beam,
                }
            }
            "directional" => {
                let dir = match p.point("direction")? {
                    Some(d) => d,
                    None => to_world.unwrap_or_default().vector(Vec3::Z),
                };
                if dir.length_squared() == 0.0 {
                    return Err(SceneError::invalid(
                        &el.loc,
                        "directional light needs a non-zero direction",
                    ));
                }
                LightDesc::Directional {
                    direction: dir.normalize(),
                    irradiance: p
                        .color("irradiance", &mut self.desc.warnings)?
                        .unwrap_or(Vec3::ONE),
                }
            }
            "envmap" => {
                let (file, floc) = p
                    .string("filename")
                    .ok_or_else(|| SceneError::invalid(&el.loc, "envmap needs a filename"))?;
                let scale = p.float("scale", 1.0)?;
                let path = el.dir.join(&file);
                // 8-bit images are sRGB-encoded (Mitsuba converts them to linear)
                let img = Image::read(&path, false)
                    .map_err(|e| SceneError::invalid(&floc, e.to_string()))?;
                LightDesc::Envmap {
                    image: Arc::new(img),
                    to_world: to_world.unwrap_or_default(),
                    scale,
                }
            }
            "constant" => LightDesc::Constant {
                radiance: p
                    .color("radiance", &mut self.desc.warnings)?
                    .unwrap_or(Vec3::ONE),
            },
            "sunsky" | "sun" | "sky" if ty == "sunsky" || !self.v3 => {
                let lights = self.daylight(&p, &ty, self.v3, to_world)?;
                self.finish(p);
                self.desc.lights.extend(lights);
                return Ok(());
            }
            "area" => {
                return Err(SceneError::invalid(
                    &el.loc,
                    "an area emitter must be inside a <shape>",
                ));
            }
            other => {
                let other = other.to_string();
                self.warn(
                    &el.loc,
                    format!("emitter '{other}' is not supported; skipped"),
                );
                return Ok(());
            }
        };
        self.finish(p);
        self.desc.lights.push(light);
        Ok(())
    }
}
