//! pbrt-v4 lights and shapes, and the orientation rules that decide an emitter's front.

use super::parse::{Directive, R};
use super::{v3, Loader};
use crate::geometry::{shapes, MaterialId, Mesh};
use crate::image::Image;
use crate::light::profile::equal_area_sphere_to_square;
use crate::light::{AreaEmission, Profile};
use crate::material::{AlphaCutout, AlphaMode, Texture};
use crate::math::Frame;
use crate::math::{Rgb, Transform};
use crate::scene::desc::{spot_to_world, Analytic, LightDesc, ShapeDesc};
use crate::scene::{ies, Location, SceneError};
use glam::{Mat4, Vec2, Vec3};
use std::path::Path;
use std::sync::Arc;

impl Loader {
    // ------------------------------------------------------------------ lights

    pub(super) fn light(&mut self, d: &Directive, dir: &Path) -> R<()> {
        let ty = d.strs[0].clone();
        let p = &d.params;
        let what = format!("LightSource \"{ty}\"");
        let mut scale = p.float("scale", 1.0)?;
        // pbrt-v4's `power` (point, spot) and `illuminance` (distant): the scale that makes
        // the light emit that much, the RGB value's own magnitude kept (pbrt divides by the
        // photometric value of the colour space's illuminant only, which our RGB = radiance
        // reading leaves out: see the module notes)
        let power = match ty.as_str() {
            "point" | "spot" | "goniometric" | "projection" => positive(p.float("power", -1.0)?),
            _ => None,
        };
        let illuminance = match ty.as_str() {
            "distant" => positive(p.float("illuminance", -1.0)?),
            _ => None,
        };
        for name in ["power", "illuminance"] {
            if p.has(name)
                && !matches!(
                    (name, ty.as_str()),
                    ("power", "point" | "spot" | "goniometric" | "projection")
                        | ("illuminance", "distant")
                )
            {
                self.warn(&d.loc, format!("{what}: \"{name}\" normalisation is not supported for this light; using the given values × scale"));
                p.ignore(&[name]);
            }
        }
        let m = self.gs.ctm;
        let colour = |l: &mut Loader, name: &str, scale: f32| -> R<Rgb> {
            Ok(l.spectrum(p, name, &d.loc)?.map_or(Vec3::ONE, |t| t.mean()) * scale)
        };
        let light = match ty.as_str() {
            "point" => {
                let from = v3(p.floats("from")?, Vec3::ZERO);
                if let Some(phi) = power {
                    scale *= phi / (4.0 * std::f32::consts::PI);
                }
                LightDesc::Point {
                    position: m.transform_point3(from),
                    intensity: colour(self, "I", scale)?,
                }
            }
            "spot" => {
                let from = v3(p.floats("from")?, Vec3::ZERO);
                let to = v3(p.floats("to")?, Vec3::Z);
                let cone = p.float("coneangle", 30.0)?;
                let delta = p.float("conedelta", 5.0)?;
                if !(cone > 0.0 && cone <= 180.0) {
                    return Err(SceneError::invalid(
                        &d.loc,
                        "spot coneangle must be in (0, 180]",
                    ));
                }
                let pos = m.transform_point3(from);
                let dirw = m.transform_vector3(to - from);
                if dirw.length_squared() == 0.0 || !dirw.is_finite() {
                    return Err(SceneError::invalid(&d.loc, "spot light: from equals to"));
                }
                if let Some(phi) = power {
                    // pbrt-v4: k_e = 2π((1 − cos start) + (cos start − cos end)/2)
                    let c_end = cone.to_radians().cos();
                    let c_start = (cone - delta).clamp(0.0, cone).to_radians().cos();
                    let k_e =
                        2.0 * std::f32::consts::PI * ((1.0 - c_start) + 0.5 * (c_start - c_end));
                    if k_e > 0.0 {
                        scale *= phi / k_e;
                    }
                }
                LightDesc::Spot {
                    to_world: spot_to_world(pos, dirw),
                    intensity: colour(self, "I", scale)?,
                    cutoff_deg: cone,
                    beam_width_deg: (cone - delta).clamp(0.0, cone),
                }
            }
            "distant" => {
                let from = v3(p.floats("from")?, Vec3::ZERO);
                let to = v3(p.floats("to")?, Vec3::Z);
                let dirw = m.transform_vector3(to - from);
                if dirw.length_squared() == 0.0 || !dirw.is_finite() {
                    return Err(SceneError::invalid(&d.loc, "distant light: from equals to"));
                }
                if let Some(e) = illuminance {
                    // illuminance on a patch facing the light (see the module notes)
                    scale *= e;
                }
                LightDesc::Directional {
                    direction: dirw.normalize(),
                    irradiance: colour(self, "L", scale)?,
                }
            }
            "goniometric" | "projection" => {
                let Some((file, floc)) = p.string("filename")? else {
                    return Err(SceneError::invalid(
                        &d.loc,
                        format!("{what} needs \"string filename\" (its intensity image)"),
                    ));
                };
                // the light sits at the origin of the current transform
                let (x, y, z) = (
                    m.transform_vector3(Vec3::X),
                    m.transform_vector3(Vec3::Y),
                    m.transform_vector3(Vec3::Z),
                );
                // pbrt-v4 swaps y and z for the goniometric diagram (its pole is the light's
                // +y) and scales it by I; the projector looks along +z with the image's top
                // at +y. An IES file (our extension) hangs its nadir along the light's −y
                // (pbrt scenes are y-up), 0° along +x and 90° along −z. `power` divides by
                // k_e, the profile's integral: its mean channel for the diagram and the IES
                // distribution, its luminance for the projector
                let (profile, frame, mut s, k_e) = if ty == "goniometric" && is_ies(&file) {
                    let profile = ies::cached_profile(
                        &mut self.ies,
                        &dir.join(&file),
                        &mut self.desc.warnings,
                    )?;
                    let k_e = crate::math::mean(profile.integral());
                    (
                        profile,
                        Frame::from_axes(x, z, -y),
                        colour(self, "I", scale)?,
                        k_e,
                    )
                } else if ty == "goniometric" {
                    let img = self.profile_image(&dir.join(&file), &file, &floc, &what)?;
                    if img.width != img.height {
                        return Err(SceneError::invalid(
                            &floc,
                            format!(
                                "{what}: \"{file}\" is {}×{}, not square (pbrt-v4's equal-area layout)",
                                img.width, img.height
                            ),
                        ));
                    }
                    let profile = Profile::goniometric(&img);
                    let k_e = crate::math::mean(profile.integral());
                    (
                        Arc::new(profile),
                        Frame::from_axes(x, z, y),
                        colour(self, "I", scale)?,
                        k_e,
                    )
                } else {
                    let img = self.profile_image(&dir.join(&file), &file, &floc, &what)?;
                    let fov = p.float("fov", 90.0)?;
                    if !(fov > 0.0 && fov < 180.0) {
                        return Err(SceneError::invalid(
                            &d.loc,
                            format!("{what}: fov {fov} must be in (0, 180)"),
                        ));
                    }
                    let profile = Profile::projection(img, fov);
                    let k_e = crate::math::luminance(profile.integral());
                    (
                        Arc::new(profile),
                        Frame::from_axes(x, y, z),
                        Vec3::splat(scale),
                        k_e,
                    )
                };
                let Some(frame) = frame else {
                    return Err(SceneError::invalid(
                        &d.loc,
                        format!("{what}: the current transform is singular"),
                    ));
                };
                if let Some(phi) = power.filter(|_| k_e > 0.0) {
                    s *= phi / k_e;
                }
                LightDesc::Profiled {
                    position: m.transform_point3(Vec3::ZERO),
                    frame,
                    scale: s,
                    profile,
                }
            }
            "infinite" => match p.string("filename")? {
                Some((file, floc)) => {
                    if p.has("L") {
                        self.warn(
                            &floc,
                            format!("{what}: both L and filename given; using the image"),
                        );
                        p.ignore(&["L"]);
                    }
                    // 8-bit images are sRGB-encoded, as pbrt-v4 reads them
                    let img = self.image(&dir.join(&file), false, &floc)?;
                    let latlong = if img.width == img.height {
                        equal_area_to_latlong(&img)
                    } else {
                        self.warn(&floc, format!("{what}: \"{file}\" is not square (pbrt-v4's equal-area layout); read as lat-long"));
                        (*img).clone()
                    };
                    LightDesc::Envmap {
                        image: Arc::new(latlong),
                        to_world: Transform::new(m),
                        scale,
                    }
                }
                None => LightDesc::Constant {
                    radiance: colour(self, "L", scale)?,
                },
            },
            other => {
                let other = other.to_string();
                self.warn(
                    &d.loc,
                    format!("LightSource \"{other}\" is not supported; skipped"),
                );
                p.ignore_all();
                return Ok(());
            }
        };
        self.finish(p, &what);
        self.desc.lights.push(light);
        Ok(())
    }

    /// The intensity image of a goniometric or projection light, checked.
    fn profile_image(
        &mut self,
        path: &Path,
        file: &str,
        floc: &Location,
        what: &str,
    ) -> R<Arc<Image>> {
        let img = self.image(path, false, floc)?;
        if img.width == 0 || img.height == 0 {
            return Err(SceneError::invalid(
                floc,
                format!("{what}: \"{file}\" is empty"),
            ));
        }
        if img.count_non_finite() > 0 {
            return Err(SceneError::invalid(
                floc,
                format!("{what}: \"{file}\" has NaN or infinite pixels"),
            ));
        }
        Ok(img)
    }

    // ------------------------------------------------------------------ shapes

    pub(super) fn shape(&mut self, d: &Directive, dir: &Path) -> R<()> {
        let ty = d.strs[0].clone();
        let p = &d.params;
        let what = format!("Shape \"{ty}\"");
        // whether the mesh's own normals say which side is the front
        let mut oriented_by_normals = false;
        // pbrt's Area() of a quadric (object space, analytic), for area-light `power`
        let mut quadric_area = None;
        // the analytic quadric, for an emitter that is one light
        let mut lamp_shape = None;
        let mut mesh = match ty.as_str() {
            "trianglemesh" | "bilinearmesh" | "loopsubdiv" => {
                let pos: Vec<Vec3> = p
                    .tuples::<3>("P")?
                    .ok_or_else(|| {
                        SceneError::invalid(&d.loc, format!("{what} needs \"point3 P\""))
                    })?
                    .into_iter()
                    .map(Vec3::from_array)
                    .collect();
                let per = if ty == "bilinearmesh" { 4 } else { 3 };
                let idx: Vec<i64> = match p.ints("indices")? {
                    Some(v) => v,
                    None if pos.len() == per => (0..per as i64).collect(),
                    None => {
                        return Err(SceneError::invalid(
                            &d.loc,
                            format!("{what} needs \"integer indices\""),
                        ))
                    }
                };
                if !idx.len().is_multiple_of(per) {
                    return Err(SceneError::invalid(
                        &d.loc,
                        format!("{what}: {} indices is not a multiple of {per}", idx.len()),
                    ));
                }
                if let Some(bad) = idx.iter().find(|&&i| i < 0 || i as usize >= pos.len()) {
                    let l = p.get("indices").map_or(d.loc.clone(), |x| x.loc.clone());
                    return Err(SceneError::invalid(
                        &l,
                        format!("{what}: index {bad} is out of range ({} points)", pos.len()),
                    ));
                }
                let normals: Vec<Vec3> = p
                    .tuples::<3>("N")?
                    .unwrap_or_default()
                    .into_iter()
                    .map(Vec3::from_array)
                    .collect();
                let uv_name = if p.has("uv") { "uv" } else { "st" };
                let uvs: Vec<Vec2> = p
                    .tuples::<2>(uv_name)?
                    .unwrap_or_default()
                    .into_iter()
                    .map(|[u, v]| Vec2::new(u, 1.0 - v))
                    .collect();
                for (n, len) in [("N", normals.len()), ("uv", uvs.len())] {
                    if len != 0 && len != pos.len() {
                        let l = p.get(n).map_or(d.loc.clone(), |x| x.loc.clone());
                        return Err(SceneError::invalid(
                            &l,
                            format!("{what}: {n} has {len} entries for {} points", pos.len()),
                        ));
                    }
                }
                p.ignore(&["S", "faceIndices"]);
                let indices: Vec<[u32; 3]> = if per == 4 {
                    // bilinear patch p00 p10 p01 p11: two triangles with the patch's normal
                    idx.chunks_exact(4)
                        .flat_map(|c| {
                            let c = [c[0] as u32, c[1] as u32, c[2] as u32, c[3] as u32];
                            [[c[0], c[1], c[3]], [c[0], c[3], c[2]]]
                        })
                        .collect()
                } else {
                    idx.chunks_exact(3)
                        .map(|c| [c[0] as u32, c[1] as u32, c[2] as u32])
                        .collect()
                };
                if ty == "loopsubdiv" {
                    self.loop_subdiv(
                        p,
                        &d.loc,
                        pos,
                        &indices,
                        !normals.is_empty(),
                        !uvs.is_empty(),
                    )?
                } else {
                    oriented_by_normals = !normals.is_empty();
                    Mesh {
                        name: ty.clone(),
                        positions: pos,
                        normals,
                        uvs,
                        indices,
                        material: MaterialId(0),
                        tangents: Vec::new(),
                    }
                }
            }
            "plymesh" => {
                let (file, floc) = p
                    .string("filename")?
                    .ok_or_else(|| SceneError::invalid(&d.loc, "plymesh needs a filename"))?;
                if p.has("displacement") {
                    self.warn(&d.loc, "plymesh: displacement is not supported; ignored");
                    p.ignore(&["displacement", "edgelength"]);
                }
                let m =
                    crate::scene::ply::load_mesh(&dir.join(&file), true).map_err(|e| match e {
                        SceneError::Io { path, message } => {
                            SceneError::invalid(&floc, format!("\"{}\": {message}", path.display()))
                        }
                        e => e,
                    })?;
                oriented_by_normals = !m.normals.is_empty();
                m
            }
            "sphere" => {
                let r = p.float("radius", 1.0)?;
                if !(r > 0.0) {
                    return Err(SceneError::invalid(
                        &d.loc,
                        "sphere radius must be positive",
                    ));
                }
                let (zmin, zmax, phimax) = (
                    p.float("zmin", -r)?,
                    p.float("zmax", r)?,
                    p.float("phimax", 360.0)?,
                );
                if zmin > -r || zmax < r || phimax < 360.0 {
                    self.warn(&d.loc, "partial spheres (zmin/zmax/phimax) are not supported; using the whole sphere");
                }
                quadric_area = Some(4.0 * std::f32::consts::PI * r * r);
                lamp_shape = Some(Analytic::Sphere {
                    center: Vec3::ZERO,
                    radius: r,
                });
                // a world sphere is tessellated once it is known not to be a lamp (whose
                // triangles are the build's, shared by its material's lamps)
                if self.object.is_some() {
                    shapes::sphere(Vec3::ZERO, r, crate::scene::desc::SPHERE_RINGS)
                } else {
                    Mesh::default()
                }
            }
            "disk" => {
                let r = p.float("radius", 1.0)?;
                let h = p.float("height", 0.0)?;
                if !(r > 0.0) {
                    return Err(SceneError::invalid(&d.loc, "disk radius must be positive"));
                }
                if p.float("innerradius", 0.0)? > 0.0 || p.float("phimax", 360.0)? < 360.0 {
                    self.warn(
                        &d.loc,
                        "disk innerradius/phimax are not supported; using the full disk",
                    );
                }
                quadric_area = Some(std::f32::consts::PI * r * r);
                lamp_shape = Some(Analytic::Disk {
                    center: Vec3::new(0.0, 0.0, h),
                    a: Vec3::X * r,
                    b: Vec3::Y * r,
                });
                let mut m = shapes::disk(crate::light::disk::SEGMENTS);
                m.transform(&Transform::new(
                    Mat4::from_translation(Vec3::new(0.0, 0.0, h))
                        * Mat4::from_scale(Vec3::new(r, r, 1.0)),
                ));
                m
            }
            "cylinder" => {
                let r = p.float("radius", 1.0)?;
                let (z0, z1) = (p.float("zmin", -1.0)?, p.float("zmax", 1.0)?);
                if !(r > 0.0) || z0 == z1 {
                    return Err(SceneError::invalid(
                        &d.loc,
                        "cylinder needs a positive radius and zmin != zmax",
                    ));
                }
                if p.float("phimax", 360.0)? < 360.0 {
                    self.warn(
                        &d.loc,
                        "cylinder phimax is not supported; using the full cylinder",
                    );
                }
                let mut m = shapes::cylinder(r, crate::light::cylinder::SEGMENTS);
                let (lo, hi) = (z0.min(z1), z0.max(z1));
                lamp_shape = Some(Analytic::Cylinder(crate::light::cylinder::Cylinder {
                    base: Vec3::new(0.0, 0.0, lo),
                    a: Vec3::X * r,
                    b: Vec3::Y * r,
                    h: Vec3::Z * (hi - lo),
                }));
                quadric_area = Some(2.0 * std::f32::consts::PI * r * (hi - lo));
                m.transform(&Transform::new(
                    Mat4::from_translation(Vec3::new(0.0, 0.0, lo))
                        * Mat4::from_scale(Vec3::new(1.0, 1.0, hi - lo)),
                ));
                m
            }
            other => {
                let other = other.to_string();
                self.warn(
                    &d.loc,
                    format!("Shape \"{other}\" is not supported; skipped"),
                );
                p.ignore_all();
                return Ok(());
            }
        };
        // pbrt-v4's `alpha` (float or float texture): the surface is there with probability
        // alpha, decided per ray (its HashFloat test) — our stochastic cut-out
        let cutout = if p.has("alpha") {
            let a = self.float_param(p, "alpha", 1.0)?;
            let opaque = matches!(&a, Texture::Constant(c) if c.x >= 1.0);
            (!opaque).then_some(AlphaCutout {
                alpha: a,
                mode: AlphaMode::Stochastic,
            })
        } else {
            None
        };
        p.ignore(&["emissionfilename"]);
        self.finish(p, &what);
        let to_world = Transform::new(self.gs.ctm);
        if !to_world.is_valid() {
            self.warn(&d.loc, format!("{what}: singular transform; skipped"));
            return Ok(());
        }
        // pbrt's quadrics take their normal in object space (flipped by ReverseOrientation
        // and by handedness) and transform it as a normal, so under a mirror it turns
        // inwards — as a world-space winding does by itself: only `reverse` is left to apply
        let quadric = matches!(ty.as_str(), "sphere" | "disk" | "cylinder");
        let swaps = to_world.swaps_handedness() && !quadric;
        orient(&mut mesh, oriented_by_normals, self.gs.reverse, swaps);
        let mut material = self.current_material();
        if let Some(cut) = cutout {
            // the shape's own copy of its material, with the cut-out
            let mut m = self.desc.materials[material.0 as usize].clone();
            m.alpha = Some(cut);
            material = self.desc.add_material(m);
        }
        if mesh.name.is_empty() {
            mesh.name = ty.clone();
        }
        let pieces: Vec<(Mesh, Option<AreaEmission>)> = match self.gs.area.clone() {
            None => vec![(mesh, None)],
            Some(a) => match a.power {
                None => vec![(
                    mesh,
                    Some(AreaEmission {
                        radiance: a.radiance,
                        two_sided: a.two_sided,
                    }),
                )],
                Some(phi) => {
                    let per = if ty == "bilinearmesh" { 2 } else { 1 };
                    self.power_pieces(mesh, &to_world, quadric_area, per, &a, phi, &d.loc)
                }
            },
        };
        // a whole quadric with its normals outwards (not reversed, not mirrored) is one light
        let analytic = lamp_shape
            .filter(|_| pieces.len() == 1 && !self.gs.reverse && !to_world.swaps_handedness());
        for (mut mesh, emission) in pieces {
            match &self.object {
                Some((g, _)) => {
                    // group shapes live in object space: bake the transform in
                    mesh.transform(&to_world);
                    let g = *g;
                    self.desc.groups[g].shapes.push(ShapeDesc {
                        mesh,
                        to_world: Transform::IDENTITY,
                        material,
                        emission,
                        analytic: analytic.and_then(|a| a.transformed(&to_world)),
                        loc: Some(d.loc.clone()),
                    });
                }
                None => {
                    let mut shape = ShapeDesc {
                        mesh,
                        to_world,
                        material,
                        emission,
                        analytic,
                        loc: Some(d.loc.clone()),
                    };
                    if let Some(Analytic::Sphere { radius, .. }) = lamp_shape {
                        if !shape.is_world_lamp() {
                            let mut m = shapes::sphere(
                                Vec3::ZERO,
                                radius,
                                crate::scene::desc::SPHERE_RINGS,
                            );
                            orient(&mut m, false, self.gs.reverse, false);
                            m.name = std::mem::take(&mut shape.mesh.name);
                            shape.mesh = m;
                        }
                    }
                    self.desc.shapes.push(shape)
                }
            }
        }
        Ok(())
    }
}

/// Most triangles a `loopsubdiv` may make (its `levels` are lowered to stay below).
const MAX_SUBDIV_TRIANGLES: usize = 1 << 22;

impl Loader {
    /// pbrt-v4's `loopsubdiv`: `levels` (default 3) rounds of Loop subdivision of the
    /// control mesh, vertices at their limit positions, smooth normals (area-weighted
    /// vertex normals of the result, where pbrt computes the limit surface's normals).
    /// pbrt takes neither normals nor uvs for it: given ones are dropped with a warning.
    fn loop_subdiv(
        &mut self,
        p: &super::parse::Params,
        loc: &crate::scene::Location,
        pos: Vec<Vec3>,
        indices: &[[u32; 3]],
        had_normals: bool,
        had_uvs: bool,
    ) -> R<Mesh> {
        let levels = p.int("levels", 3)?;
        if levels < 0 {
            let l = p.get("levels").map_or(loc.clone(), |x| x.loc.clone());
            return Err(SceneError::invalid(
                &l,
                format!("loopsubdiv: levels {levels} is negative"),
            ));
        }
        let mut levels = levels.min(30) as u32;
        while levels > 0
            && indices.len().saturating_mul(1usize << (2 * levels)) > MAX_SUBDIV_TRIANGLES
        {
            levels -= 1;
        }
        if levels as i64 != p.int("levels", 3)? {
            self.warn(loc, format!("loopsubdiv: levels lowered to {levels} (at most {MAX_SUBDIV_TRIANGLES} triangles)"));
        }
        if had_normals || had_uvs {
            self.warn(loc, "loopsubdiv: N and uv are not loopsubdiv parameters; dropped (normals come from the subdivided surface)");
        }
        let (positions, indices) = crate::geometry::subdiv::loop_subdivide(&pos, indices, levels);
        let mut m = Mesh {
            name: "loopsubdiv".into(),
            positions,
            indices,
            ..Default::default()
        };
        m.compute_smooth_normals();
        Ok(m)
    }

    /// An emitting shape with pbrt-v4's area-light `power`: pbrt makes one light per shape
    /// it creates — per triangle of a triangle mesh (per patch, `per` = 2 triangles, of a
    /// bilinear mesh), one for a quadric — and scales each one's radiance by
    /// power / (π · area · (2 if two-sided)), area in world space for triangles and pbrt's
    /// analytic object-space area for quadrics. Pieces of equal area stay one mesh; otherwise
    /// the mesh is split into one mesh per piece.
    #[allow(clippy::too_many_arguments)]
    fn power_pieces(
        &mut self,
        mesh: Mesh,
        to_world: &Transform,
        quadric_area: Option<f32>,
        per: usize,
        a: &super::AreaLight,
        phi: f32,
        loc: &crate::scene::Location,
    ) -> Vec<(Mesh, Option<AreaEmission>)> {
        let sides = if a.two_sided { 2.0 } else { 1.0 };
        let emit = |area: f32| {
            let k = phi / (std::f32::consts::PI * area * sides);
            Some(AreaEmission {
                radiance: a.radiance.clone().scaled(Vec3::splat(if k.is_finite() {
                    k
                } else {
                    0.0
                })),
                two_sided: a.two_sided,
            })
        };
        if let Some(area) = quadric_area {
            return vec![(mesh, emit(area))];
        }
        let world = |t: usize| -> f32 {
            let v = mesh.vertices(t).map(|p| to_world.point(p));
            0.5 * (v[1] - v[0]).cross(v[2] - v[0]).length()
        };
        let n = mesh.triangle_count();
        if n == 0
            || mesh
                .indices
                .iter()
                .flatten()
                .any(|&i| i as usize >= mesh.positions.len())
        {
            return vec![(mesh, None)];
        }
        let areas: Vec<f32> = (0..n.div_ceil(per))
            .map(|g| (g * per..((g + 1) * per).min(n)).map(world).sum())
            .collect();
        let (lo, hi) = areas
            .iter()
            .fold((f32::MAX, 0.0f32), |(lo, hi), &x| (lo.min(x), hi.max(x)));
        if hi <= lo * 1.001 || areas.len() > 65_536 {
            if hi > lo * 1.001 {
                self.warn(loc, format!("AreaLightSource power over {} shapes of unequal area: using their mean area (pbrt-v4 normalises each one)", areas.len()));
            }
            let mean = areas.iter().sum::<f32>() / areas.len() as f32;
            return vec![(mesh, emit(mean))];
        }
        areas
            .iter()
            .enumerate()
            .map(|(g, &area)| {
                // the piece's own vertices only
                let tris = g * per..((g + 1) * per).min(n);
                let mut m = Mesh {
                    name: format!("{} [{g}]", mesh.name),
                    material: mesh.material,
                    ..Default::default()
                };
                let mut map: Vec<(u32, u32)> = Vec::new();
                for t in &mesh.indices[tris] {
                    let tri = t.map(|i| match map.iter().find(|(o, _)| *o == i) {
                        Some(&(_, k)) => k,
                        None => {
                            let k = m.positions.len() as u32;
                            map.push((i, k));
                            let i = i as usize;
                            m.positions.push(mesh.positions[i]);
                            if let Some(&nn) = mesh.normals.get(i) {
                                m.normals.push(nn);
                            }
                            if let Some(&uv) = mesh.uvs.get(i) {
                                m.uvs.push(uv);
                            }
                            k
                        }
                    });
                    m.indices.push(tri);
                }
                (m, emit(area))
            })
            .collect()
    }
}

/// `Some(x)` for a positive finite x (pbrt's "given" for power and illuminance).
fn positive(x: f32) -> Option<f32> {
    (x > 0.0 && x.is_finite()).then_some(x)
}

/// Winds a mesh so that, after a transform that swaps handedness or not, its geometric
/// normal is pbrt's surface normal: on the side of the shading normals where the mesh has
/// them, else the winding's, flipped by ReverseOrientation.
fn orient(mesh: &mut Mesh, by_normals: bool, reverse: bool, swaps: bool) {
    let swap_all = if by_normals {
        let n = mesh.positions.len();
        for t in &mut mesh.indices {
            if t.iter().any(|&i| i as usize >= n) || mesh.normals.len() != n {
                continue;
            }
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            let ns: Vec3 = t.iter().map(|&i| mesh.normals[i as usize]).sum();
            if (b - a).cross(c - a).dot(ns) < 0.0 {
                t.swap(1, 2);
            }
        }
        swaps
    } else {
        reverse ^ swaps
    };
    if swap_all {
        for t in &mut mesh.indices {
            t.swap(1, 2);
        }
    }
}

/// Whether a goniometric light's file is an IES photometric file (by its extension).
fn is_ies(file: &str) -> bool {
    Path::new(file)
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("ies"))
}

/// Resamples pbrt-v4's equal-area octahedral environment image into our lat-long layout
/// (same directions in the light's frame).
fn equal_area_to_latlong(src: &Image) -> Image {
    let n = src.width.max(1);
    let (w, h) = (2 * n, n);
    let mut out = Image::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let uv = Vec2::new((x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32);
            let d = crate::math::latlong_to_dir(uv);
            let st = equal_area_sphere_to_square(d);
            let px = ((st.x * n as f32) as usize).min(n - 1);
            let py = ((st.y * src.height as f32) as usize).min(src.height.saturating_sub(1));
            out.set(x, y, src.get(px, py));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_area_corners() {
        // +z maps to the centre, −z to the corners
        let c = equal_area_sphere_to_square(Vec3::Z);
        assert!((c - Vec2::splat(0.5)).length() < 1e-6);
        let e = equal_area_sphere_to_square(-Vec3::Z);
        assert!((e.x - 0.5).abs() > 0.49 && (e.y - 0.5).abs() > 0.49);
    }

    #[test]
    fn orientation_follows_normals_and_reverse() {
        let mut m = Mesh {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
            normals: vec![-Vec3::Z; 3],
            indices: vec![[0, 1, 2]],
            ..Default::default()
        };
        orient(&mut m, true, false, false);
        assert_eq!(m.indices[0], [0, 2, 1]);
        let mut m2 = m.clone();
        m2.normals.clear();
        orient(&mut m2, false, true, false);
        assert_eq!(m2.indices[0], [0, 1, 2]);
    }
}
