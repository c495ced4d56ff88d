//! pbrt-v4 lights and shapes, and the orientation rules that decide an emitter's front.

use super::parse::{Directive, R};
use super::{v3, Loader};
use crate::geometry::{shapes, MaterialId, Mesh};
use crate::image::Image;
use crate::light::AreaEmission;
use crate::math::{Rgb, Transform};
use crate::scene::desc::{spot_to_world, LightDesc, ShapeDesc};
use crate::scene::SceneError;
use glam::{Mat4, Vec2, Vec3};
use std::path::Path;
use std::sync::Arc;

impl Loader {
    // ------------------------------------------------------------------ lights

    pub(super) fn light(&mut self, d: &Directive, dir: &Path) -> R<()> {
        let ty = d.strs[0].clone();
        let p = &d.params;
        let what = format!("LightSource \"{ty}\"");
        let scale = p.float("scale", 1.0)?;
        if p.has("power") || p.has("illuminance") {
            self.warn(&d.loc, format!("{what}: power/illuminance normalisation is not supported; using the given radiometric values × scale"));
            p.ignore(&["power", "illuminance"]);
        }
        let m = self.gs.ctm;
        let colour = |l: &mut Loader, name: &str| -> R<Rgb> {
            Ok(l.spectrum(p, name, &d.loc)?.map_or(Vec3::ONE, |t| t.mean()) * scale)
        };
        let light = match ty.as_str() {
            "point" => {
                let from = v3(p.floats("from")?, Vec3::ZERO);
                LightDesc::Point {
                    position: m.transform_point3(from),
                    intensity: colour(self, "I")?,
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
                LightDesc::Spot {
                    to_world: spot_to_world(pos, dirw),
                    intensity: colour(self, "I")?,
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
                LightDesc::Directional {
                    direction: dirw.normalize(),
                    irradiance: colour(self, "L")?,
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
                    let img = self.image(&dir.join(&file), true, &floc)?;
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
                    radiance: colour(self, "L")?,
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

    // ------------------------------------------------------------------ shapes

    pub(super) fn shape(&mut self, d: &Directive, dir: &Path) -> R<()> {
        let ty = d.strs[0].clone();
        let p = &d.params;
        let what = format!("Shape \"{ty}\"");
        // whether the mesh's own normals say which side is the front
        let mut oriented_by_normals = false;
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
                p.ignore(&["S", "faceIndices", "levels"]);
                if ty == "loopsubdiv" {
                    self.warn(
                        &d.loc,
                        "loopsubdiv: rendering the control mesh without subdivision",
                    );
                }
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
                shapes::sphere(Vec3::ZERO, r, 48)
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
                let mut m = shapes::disk(64);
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
                let mut m = shapes::cylinder(r, 64);
                let (lo, hi) = (z0.min(z1), z0.max(z1));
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
        if p.has("alpha") {
            self.warn(
                &d.loc,
                format!("{what}: alpha cut-outs are not supported; rendered opaque"),
            );
            p.ignore(&["alpha"]);
        }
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
        let material = self.current_material();
        let emission = self.gs.area.as_ref().map(|a| AreaEmission {
            radiance: a.radiance.clone(),
            two_sided: a.two_sided,
        });
        if mesh.name.is_empty() {
            mesh.name = ty.clone();
        }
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
                    loc: Some(d.loc.clone()),
                });
            }
            None => self.desc.shapes.push(ShapeDesc {
                mesh,
                to_world,
                material,
                emission,
                loc: Some(d.loc.clone()),
            }),
        }
        Ok(())
    }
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

/// pbrt-v4's `EqualAreaSphereToSquare` (Clarberg's mapping).
fn equal_area_sphere_to_square(d: Vec3) -> Vec2 {
    let (x, y, z) = (d.x.abs(), d.y.abs(), d.z.abs());
    let r = (1.0 - z).max(0.0).sqrt();
    let a = x.max(y);
    let b = if a == 0.0 { 0.0 } else { x.min(y) / a };
    let mut phi = b.atan() * std::f32::consts::FRAC_2_PI;
    if x < y {
        phi = 1.0 - phi;
    }
    let mut v = phi * r;
    let mut u = r - v;
    if d.z < 0.0 {
        std::mem::swap(&mut u, &mut v);
        u = 1.0 - u;
        v = 1.0 - v;
    }
    u = u.copysign(d.x);
    v = v.copysign(d.y);
    Vec2::new(0.5 * (u + 1.0), 0.5 * (v + 1.0))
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
