//! pbrt-v4 scene files (`.pbrt`): a hand-written tokenizer and parser ([`parse`]) that keep
//! file:line for every token, and the directives mapped onto our [`SceneDesc`].
//!
//! | pbrt-v4 | here |
//! |---|---|
//! | `Camera "perspective"` fov (shorter image axis), lensradius, focaldistance | thin-lens camera, [`FovAxis::Smaller`] |
//! | `Film` xresolution, yresolution (filename is kept by the CLI's own `-o`) · `Sampler` pixelsamples · `PixelFilter` box/triangle/gaussian · `Integrator` maxdepth | film, spp, filter, max_depth = maxdepth + 1 (we count segments) |
//! | LookAt, Translate, Rotate, Scale, Transform, ConcatTransform, Identity, CoordinateSystem, CoordSysTransform, AttributeBegin/End, TransformBegin/End | the current transform stack |
//! | ObjectBegin/End, ObjectInstance | instanced groups |
//! | Include, Import | read in place, at most [`MAX_INCLUDE_DEPTH`] deep |
//! | shapes trianglemesh, plymesh, bilinearmesh, sphere, disk, cylinder | meshes (quadrics tessellated; partial ones warned) |
//! | materials diffuse, conductor, dielectric, thindielectric, coateddiffuse, coatedconductor, diffusetransmission, interface | diffuse, (rough)conductor, (rough)dielectric, thindielectric, (rough)plastic, rough conductor without its coat (warned), diffuse (warned), null |
//! | Texture imagemap, scale, mix, checkerboard, constant | bitmap, scaled, blended constants, checkerboard |
//! | LightSource point, spot, distant, infinite (L or an equal-area image) · AreaLightSource diffuse (L, scale, twosided) | point, spot, directional, constant / envmap (resampled to lat-long), area emission |
//!
//! **Conventions.** pbrt's camera space has +x to the image's right; ours (Mitsuba's) has
//! +x to the left, so the camera's world transform is pbrt's times a mirror in x — the same
//! scene file then gives the same image. World coordinates are used as they are. pbrt reads
//! image textures with t flipped; we flip v at load (as Mitsuba's `flip_tex_coords`) and
//! texture lookups stay unflipped. An emitter's front is pbrt's surface normal: the
//! shading normal's side where a mesh has `N`, otherwise the winding's, turned over by
//! `ReverseOrientation` and by transforms that swap handedness. RGB light values are taken
//! as radiance (pbrt-v4 normalises its RGB illuminants so that this holds in sRGB).
//!
//! Everything else — media, other shapes, materials and lights, spectral data given as
//! samples, `power` normalisation, alpha cut-outs, displacement — gives one warning that
//! names the feature with file:line.

pub mod parse;

use super::desc::{
    spot_to_world, CameraDesc, FilmDesc, GroupDesc, InstanceDesc, LightDesc, SceneDesc, ShapeDesc,
};
use super::{LoadOptions, Location, SceneError};
use crate::camera::{FovAxis, PixelFilter};
use crate::geometry::{shapes, MaterialId, Mesh};
use crate::image::Image;
use crate::light::AreaEmission;
use crate::material::texture::{Filter, Wrap};
use crate::material::{ior, Material, MaterialKind, MicrofacetType, Texture};
use crate::math::{Rgb, Transform};
use glam::{Affine2, Mat4, Vec2, Vec3};
use parse::{Directive, Params, Parser, R};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// How deep Include/Import may nest.
pub const MAX_INCLUDE_DEPTH: usize = 32;
const MAX_FILE_BYTES: u64 = 4 << 30;

/// Loads a pbrt-v4 scene file.
pub fn load(path: &Path, _opts: &LoadOptions) -> Result<SceneDesc, SceneError> {
    let mut l = Loader {
        desc: SceneDesc {
            source: path.to_path_buf(),
            spp: 16,
            film: FilmDesc {
                width: 1280,
                height: 720,
                filter: PixelFilter::Gaussian { stddev: 0.5 },
                loc: None,
            },
            ..Default::default()
        },
        gs: State::default(),
        stack: Vec::new(),
        named_coords: HashMap::new(),
        named_materials: HashMap::new(),
        float_tex: HashMap::new(),
        spec_tex: HashMap::new(),
        objects: HashMap::new(),
        object: None,
        default_material: None,
        in_world: false,
        camera_seen: false,
        images: HashMap::new(),
    };
    l.desc.integrator.max_depth = 6;
    l.file(path, 0)?;
    if !l.camera_seen {
        l.desc.warn(
            Some(Location::new(path, 0)),
            "no Camera: using pbrt's default (at the origin looking down +z, fov 90)",
        );
        l.desc.camera = CameraDesc {
            to_world: Transform::scale(Vec3::new(-1.0, 1.0, 1.0)),
            fov_deg: 90.0,
            fov_axis: FovAxis::Smaller,
            ..Default::default()
        };
    }
    Ok(l.desc)
}

#[derive(Clone)]
struct AreaLight {
    radiance: Texture,
    two_sided: bool,
}

#[derive(Clone)]
struct State {
    ctm: Mat4,
    reverse: bool,
    material: Option<MaterialId>,
    area: Option<AreaLight>,
}

impl Default for State {
    fn default() -> Self {
        State {
            ctm: Mat4::IDENTITY,
            reverse: false,
            material: None,
            area: None,
        }
    }
}

struct Loader {
    desc: SceneDesc,
    gs: State,
    /// Saved states and whether each was saved by AttributeBegin (else TransformBegin).
    stack: Vec<(State, bool, Location)>,
    named_coords: HashMap<String, Mat4>,
    named_materials: HashMap<String, MaterialId>,
    float_tex: HashMap<String, Texture>,
    spec_tex: HashMap<String, Texture>,
    objects: HashMap<String, usize>,
    /// The object being defined (group index, name, where).
    object: Option<(usize, Location)>,
    default_material: Option<MaterialId>,
    in_world: bool,
    camera_seen: bool,
    images: HashMap<(PathBuf, bool), Arc<Image>>,
}

fn nums<const N: usize>(d: &Directive) -> R<[f32; N]> {
    if d.nums.len() != N {
        return Err(SceneError::invalid(
            &d.loc,
            format!("{} needs {N} numbers, found {}", d.name, d.nums.len()),
        ));
    }
    Ok(std::array::from_fn(|i| d.nums[i] as f32))
}

fn v3(a: Option<Vec<f32>>, default: Vec3) -> Vec3 {
    match a {
        Some(v) if v.len() >= 3 => Vec3::new(v[0], v[1], v[2]),
        _ => default,
    }
}

/// pbrt's `LookAt` (camera-from-world).
fn look_at(d: &Directive) -> R<Mat4> {
    let v = nums::<9>(d)?;
    let (o, t, up) = (
        Vec3::new(v[0], v[1], v[2]),
        Vec3::new(v[3], v[4], v[5]),
        Vec3::new(v[6], v[7], v[8]),
    );
    // pbrt's camera frame (right = up × dir) is Mitsuba's (left = up × dir) matrix
    let t = Transform::look_at(o, t, up).ok_or_else(|| {
        SceneError::invalid(
            &d.loc,
            "LookAt: eye equals target, or up is parallel to the view",
        )
    })?;
    Ok(t.inv)
}

impl Loader {
    fn warn(&mut self, loc: &Location, msg: impl Into<String>) {
        self.desc.warn(Some(loc.clone()), msg);
    }

    fn finish(&mut self, p: &Params, what: &str) {
        p.finish(what, &mut self.desc.warnings);
    }

    fn file(&mut self, path: &Path, depth: usize) -> R<()> {
        let meta = std::fs::metadata(path).map_err(|e| SceneError::io(path, e))?;
        if meta.len() > MAX_FILE_BYTES {
            return Err(SceneError::io(path, "file too large"));
        }
        let bytes = std::fs::read(path).map_err(|e| SceneError::io(path, e))?;
        let text = String::from_utf8_lossy(&bytes);
        let toks = parse::tokenize(&text, path)?;
        drop(bytes);
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        let mut p = Parser::new(&toks, path);
        while let Some(d) = p.next_directive()? {
            if !self.directive(&d, &dir, depth)? {
                p.skip_to_directive();
            }
        }
        Ok(())
    }

    /// Applies one directive; `false` for an unknown one (its arguments are skipped).
    fn directive(&mut self, d: &Directive, dir: &Path, depth: usize) -> R<bool> {
        let name = d.name.as_str();
        let ctm = |l: &mut Loader, m: Mat4| {
            l.gs.ctm *= m;
        };
        match name {
            "Identity" => self.gs.ctm = Mat4::IDENTITY,
            "Translate" => ctm(
                self,
                Mat4::from_translation(Vec3::from_array(nums::<3>(d)?)),
            ),
            "Scale" => ctm(self, Mat4::from_scale(Vec3::from_array(nums::<3>(d)?))),
            "Rotate" => {
                let [a, x, y, z] = nums::<4>(d)?;
                ctm(self, Transform::rotate(Vec3::new(x, y, z), a).m);
            }
            "LookAt" => {
                let m = look_at(d)?;
                ctm(self, m);
            }
            "Transform" | "ConcatTransform" => {
                let v = nums::<16>(d)?;
                let m = Mat4::from_cols_array(&v);
                if name == "Transform" {
                    self.gs.ctm = m;
                } else {
                    ctm(self, m);
                }
            }
            "CoordinateSystem" => {
                self.named_coords.insert(d.strs[0].clone(), self.gs.ctm);
            }
            "CoordSysTransform" => match self.named_coords.get(&d.strs[0]) {
                Some(m) => self.gs.ctm = *m,
                None => {
                    let n = d.strs[0].clone();
                    self.warn(
                        &d.loc,
                        format!("CoordSysTransform: no coordinate system '{n}'"),
                    );
                }
            },
            "AttributeBegin" | "TransformBegin" => {
                if name == "TransformBegin" {
                    self.warn(
                        &d.loc,
                        "TransformBegin is deprecated in pbrt-v4 (treated as saving the transform)",
                    );
                }
                self.stack
                    .push((self.gs.clone(), name == "AttributeBegin", d.loc.clone()));
                if self.stack.len() > 1 << 16 {
                    return Err(SceneError::invalid(
                        &d.loc,
                        "attribute blocks nested too deep",
                    ));
                }
            }
            "AttributeEnd" | "TransformEnd" => {
                let Some((saved, attr, _)) = self.stack.pop() else {
                    return Err(SceneError::invalid(
                        &d.loc,
                        format!("{name} without a matching begin"),
                    ));
                };
                if attr {
                    self.gs = saved;
                } else {
                    self.gs.ctm = saved.ctm;
                }
            }
            "ReverseOrientation" => self.gs.reverse = !self.gs.reverse,
            "WorldBegin" => {
                self.in_world = true;
                self.named_coords.insert("world".into(), Mat4::IDENTITY);
                self.gs.ctm = Mat4::IDENTITY;
            }
            "WorldEnd" => {}
            "Camera" => self.camera(d)?,
            "Film" => self.film(d)?,
            "Sampler" => {
                let n = d.params.int("pixelsamples", 16)?;
                if !(1..=1 << 24).contains(&n) {
                    return Err(SceneError::invalid(
                        &d.loc,
                        format!("pixelsamples {n} is out of range (1..2^24)"),
                    ));
                }
                self.desc.spp = n as u32;
                d.params.ignore(&["seed", "randomization", "jitter"]);
                self.finish(&d.params, &format!("Sampler \"{}\"", d.strs[0]));
            }
            "PixelFilter" => self.filter(d)?,
            "Integrator" => {
                let ty = d.strs[0].clone();
                if !matches!(ty.as_str(), "path" | "volpath") {
                    self.warn(
                        &d.loc,
                        format!("Integrator \"{ty}\" is not supported; using our path tracer"),
                    );
                }
                let md = d.params.int("maxdepth", 5)?;
                self.desc.integrator.max_depth = md.clamp(-1, 1 << 20) as i32 + 1;
                d.params.ignore(&["regularize", "lightsampler"]);
                self.finish(&d.params, &format!("Integrator \"{ty}\""));
            }
            "Accelerator" | "ColorSpace" | "Option" => {
                d.params.ignore(
                    &d.params
                        .list
                        .iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>(),
                );
                if name != "Accelerator" {
                    self.warn(&d.loc, format!("{name} is not supported; ignored"));
                }
            }
            "MakeNamedMedium" | "MediumInterface" => {
                d.params.ignore(
                    &d.params
                        .list
                        .iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>(),
                );
                self.warn(
                    &d.loc,
                    format!("{name}: participating media are not supported; ignored"),
                );
            }
            "Attribute" => {
                d.params.ignore(
                    &d.params
                        .list
                        .iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>(),
                );
                self.warn(
                    &d.loc,
                    "Attribute (default parameter values) is not supported; ignored",
                );
            }
            "ActiveTransform" | "TransformTimes" => {
                self.warn(
                    &d.loc,
                    format!("{name}: motion blur is not supported; ignored"),
                );
            }
            "Material" => {
                let id = self.material(&d.strs[0], &d.params, &d.loc, "Material")?;
                self.gs.material = Some(id);
            }
            "MakeNamedMaterial" => {
                let n = d.strs[0].clone();
                let ty = d.params.string("type")?.map(|s| s.0).ok_or_else(|| {
                    SceneError::invalid(
                        &d.loc,
                        format!("MakeNamedMaterial \"{n}\" needs a \"string type\""),
                    )
                })?;
                let id = self.material(&ty, &d.params, &d.loc, &format!("material \"{n}\""))?;
                if let Some(m) = self.desc.materials.get_mut(id.0 as usize) {
                    m.name = n.clone();
                }
                if self.named_materials.contains_key(&n) {
                    self.warn(&d.loc, format!("named material \"{n}\" redefined"));
                }
                self.named_materials.insert(n, id);
            }
            "NamedMaterial" => {
                let n = &d.strs[0];
                match self.named_materials.get(n) {
                    Some(&id) => self.gs.material = Some(id),
                    None => {
                        return Err(SceneError::invalid(
                            &d.loc,
                            format!("NamedMaterial: no material named \"{n}\""),
                        ))
                    }
                }
            }
            "Texture" => self.texture(d, dir)?,
            "LightSource" => self.light(d, dir)?,
            "AreaLightSource" => {
                let ty = d.strs[0].clone();
                if ty != "diffuse" {
                    self.warn(
                        &d.loc,
                        format!("AreaLightSource \"{ty}\" is not supported; ignored"),
                    );
                    return Ok(true);
                }
                let l = self
                    .spectrum(&d.params, "L", &d.loc)?
                    .unwrap_or(Texture::constant(1.0));
                let scale = d.params.float("scale", 1.0)?;
                let two_sided = d.params.bool("twosided", false)?;
                if d.params.has("filename") {
                    self.warn(
                        &d.loc,
                        "AreaLightSource: image emission (filename) is not supported; using L",
                    );
                    d.params.ignore(&["filename"]);
                }
                if d.params.has("power") {
                    self.warn(
                        &d.loc,
                        "AreaLightSource: power normalisation is not supported; using L × scale",
                    );
                    d.params.ignore(&["power"]);
                }
                self.finish(&d.params, "AreaLightSource \"diffuse\"");
                self.gs.area = Some(AreaLight {
                    radiance: l.scaled(Vec3::splat(scale)),
                    two_sided,
                });
            }
            "Shape" => self.shape(d, dir)?,
            "ObjectBegin" => {
                if self.object.is_some() {
                    return Err(SceneError::invalid(
                        &d.loc,
                        "ObjectBegin inside another object",
                    ));
                }
                let n = d.strs[0].clone();
                let g = self.desc.groups.len();
                self.desc.groups.push(GroupDesc {
                    name: n.clone(),
                    shapes: Vec::new(),
                });
                self.objects.insert(n, g);
                self.object = Some((g, d.loc.clone()));
                self.stack.push((self.gs.clone(), true, d.loc.clone()));
            }
            "ObjectEnd" => {
                if self.object.take().is_none() {
                    return Err(SceneError::invalid(&d.loc, "ObjectEnd without ObjectBegin"));
                }
                if let Some((saved, _, _)) = self.stack.pop() {
                    self.gs = saved;
                }
            }
            "ObjectInstance" => {
                let n = &d.strs[0];
                let g = *self.objects.get(n).ok_or_else(|| {
                    SceneError::invalid(&d.loc, format!("ObjectInstance: no object named \"{n}\""))
                })?;
                let t = Transform::new(self.gs.ctm);
                if !t.is_valid() {
                    self.warn(&d.loc, "ObjectInstance with a singular transform; skipped");
                } else {
                    self.desc.instances.push(InstanceDesc {
                        group: g,
                        to_world: t,
                    });
                }
            }
            "Include" | "Import" => {
                if depth >= MAX_INCLUDE_DEPTH {
                    return Err(SceneError::invalid(
                        &d.loc,
                        format!("{name} nested deeper than {MAX_INCLUDE_DEPTH} files (a cycle?)"),
                    ));
                }
                let f = dir.join(&d.strs[0]);
                if f.extension().is_some_and(|e| e == "gz") {
                    return Err(SceneError::invalid(
                        &d.loc,
                        "gzip-compressed pbrt files are not supported",
                    ));
                }
                self.file(&f, depth + 1).map_err(|e| match e {
                    SceneError::Io { path, message } => SceneError::invalid(
                        &d.loc,
                        format!("{name} \"{}\": {message}", path.display()),
                    ),
                    e => e,
                })?;
            }
            _ => {
                self.warn(
                    &d.loc,
                    format!("directive '{name}' is not supported; skipped"),
                );
                return Ok(false);
            }
        }
        Ok(true)
    }

    // ------------------------------------------------------------------ camera, film

    fn camera(&mut self, d: &Directive) -> R<()> {
        let ty = d.strs[0].clone();
        let p = &d.params;
        self.camera_seen = true;
        if ty != "perspective" {
            self.warn(
                &d.loc,
                format!("Camera \"{ty}\" is not supported; using a perspective camera"),
            );
        }
        let world_from_camera = self.gs.ctm.inverse();
        self.named_coords.insert("camera".into(), world_from_camera);
        let to_world =
            Transform::new(world_from_camera * Mat4::from_scale(Vec3::new(-1.0, 1.0, 1.0)));
        if !to_world.is_valid() {
            return Err(SceneError::invalid(
                &d.loc,
                "Camera: the camera transform is singular",
            ));
        }
        let fov = p.float("fov", 90.0)?;
        if !(fov > 0.0 && fov < 180.0) {
            return Err(SceneError::invalid(
                &d.loc,
                format!("Camera: fov {fov} is outside (0, 180)"),
            ));
        }
        let lens = p.float("lensradius", 0.0)?;
        let focus = p.float("focaldistance", 1e6)?;
        if lens < 0.0 || focus <= 0.0 {
            return Err(SceneError::invalid(
                &d.loc,
                "Camera: lensradius must be >= 0 and focaldistance > 0",
            ));
        }
        p.ignore(&["shutteropen", "shutterclose"]);
        self.finish(p, &format!("Camera \"{ty}\""));
        self.desc.camera = CameraDesc {
            to_world,
            fov_deg: fov,
            fov_axis: FovAxis::Smaller,
            near_clip: 1e-3,
            far_clip: 1e12,
            lens_radius: lens,
            focus_distance: focus,
        };
        Ok(())
    }

    fn film(&mut self, d: &Directive) -> R<()> {
        let p = &d.params;
        let w = p.int("xresolution", 1280)?;
        let h = p.int("yresolution", 720)?;
        if !(1..=1 << 17).contains(&w) || !(1..=1 << 17).contains(&h) {
            return Err(SceneError::invalid(
                &d.loc,
                format!("Film: resolution {w}x{h} is out of range"),
            ));
        }
        self.desc.film.width = w as usize;
        self.desc.film.height = h as usize;
        self.desc.film.loc = Some(d.loc.clone());
        // the output name is the CLI's business
        p.ignore(&["filename", "savefp16"]);
        self.finish(p, &format!("Film \"{}\"", d.strs[0]));
        Ok(())
    }

    fn filter(&mut self, d: &Directive) -> R<()> {
        let ty = d.strs[0].clone();
        let p = &d.params;
        let r = |def: f32| -> R<f32> {
            let x = p.float("xradius", def)?;
            let y = p.float("yradius", def)?;
            Ok(0.5 * (x + y))
        };
        self.desc.film.filter = match ty.as_str() {
            "box" => PixelFilter::Box { radius: r(0.5)? },
            "triangle" => PixelFilter::Tent { radius: r(2.0)? },
            "gaussian" => {
                let _ = r(1.5)?;
                PixelFilter::Gaussian {
                    stddev: p.float("sigma", 0.5)?,
                }
            }
            other => {
                let other = other.to_string();
                p.ignore(&["xradius", "yradius", "B", "C", "tau"]);
                self.warn(
                    &d.loc,
                    format!("PixelFilter \"{other}\" is not supported; using a gaussian"),
                );
                PixelFilter::Gaussian { stddev: 0.5 }
            }
        };
        if let PixelFilter::Box { radius } | PixelFilter::Tent { radius } = self.desc.film.filter {
            if !(radius > 0.0 && radius < 64.0) {
                return Err(SceneError::invalid(
                    &d.loc,
                    "PixelFilter: radius out of range",
                ));
            }
        }
        if let PixelFilter::Gaussian { stddev } = self.desc.film.filter {
            if !(stddev > 0.0 && stddev < 16.0) {
                return Err(SceneError::invalid(
                    &d.loc,
                    "PixelFilter: sigma out of range",
                ));
            }
        }
        self.finish(p, &format!("PixelFilter \"{ty}\""));
        Ok(())
    }

    // ------------------------------------------------------------------ textures

    fn image(&mut self, file: &Path, raw: bool, loc: &Location) -> R<Arc<Image>> {
        if let Some(i) = self.images.get(&(file.to_path_buf(), raw)) {
            return Ok(i.clone());
        }
        let img = Image::read(file, raw).map_err(|e| SceneError::invalid(loc, e.to_string()))?;
        let img = Arc::new(img);
        self.images.insert((file.to_path_buf(), raw), img.clone());
        Ok(img)
    }

    /// A spectrum-valued parameter: rgb, a named spectrum, blackbody, or a texture.
    fn spectrum(&mut self, p: &Params, name: &str, loc: &Location) -> R<Option<Texture>> {
        let Some(par) = p.get(name) else {
            return Ok(None);
        };
        let (ty, ploc) = (par.ty.clone(), par.loc.clone());
        let _ = loc;
        Ok(Some(match (ty.as_str(), &par.vals) {
            ("rgb", parse::Values::Num(v)) if v.len() >= 3 => {
                Texture::Constant(Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32))
            }
            ("float", parse::Values::Num(v)) if !v.is_empty() => Texture::constant(v[0] as f32),
            ("texture", parse::Values::Str(v)) if !v.is_empty() => {
                match self
                    .spec_tex
                    .get(&v[0])
                    .or_else(|| self.float_tex.get(&v[0]))
                {
                    Some(t) => t.clone(),
                    None => {
                        return Err(SceneError::invalid(
                            &ploc,
                            format!("'{name}': no texture named \"{}\"", v[0]),
                        ))
                    }
                }
            }
            ("spectrum", parse::Values::Str(v)) if !v.is_empty() => {
                let s = v[0].clone();
                if !s.starts_with("stdillum") {
                    self.warn(&ploc, format!("named spectrum \"{s}\" for '{name}' is not supported here; using white"));
                }
                Texture::constant(1.0)
            }
            ("spectrum", parse::Values::Num(v)) if v.len() >= 2 => {
                // (wavelength, value) pairs: their mean value, grey
                let vals: Vec<f64> = v.chunks_exact(2).map(|c| c[1]).collect();
                let m = vals.iter().sum::<f64>() / vals.len().max(1) as f64;
                self.warn(
                    &ploc,
                    format!("sampled spectrum for '{name}' reduced to its mean {m:.3} (grey)"),
                );
                Texture::constant(m as f32)
            }
            ("blackbody", parse::Values::Num(v)) if !v.is_empty() => {
                self.warn(
                    &ploc,
                    format!(
                        "blackbody {} K for '{name}' approximated by white of the same luminance",
                        v[0]
                    ),
                );
                Texture::constant(1.0)
            }
            _ => {
                return Err(SceneError::invalid(
                    &ploc,
                    format!("'{name}': \"{ty}\" values are not a colour"),
                ))
            }
        }))
    }

    /// A float-valued parameter (number or float texture).
    fn float_param(&mut self, p: &Params, name: &str, default: f32) -> R<Texture> {
        Ok(match p.get(name) {
            None => Texture::constant(default),
            Some(par) if par.ty == "texture" => {
                let loc = par.loc.clone();
                let n = match &par.vals {
                    parse::Values::Str(v) if !v.is_empty() => v[0].clone(),
                    _ => {
                        return Err(SceneError::invalid(
                            &loc,
                            format!("'{name}' needs a texture name"),
                        ))
                    }
                };
                self.float_tex.get(&n).cloned().ok_or_else(|| {
                    SceneError::invalid(&loc, format!("'{name}': no float texture \"{n}\""))
                })?
            }
            Some(_) => Texture::constant(p.float(name, default)?),
        })
    }

    fn texture(&mut self, d: &Directive, dir: &Path) -> R<()> {
        let (name, kind, class) = (d.strs[0].clone(), d.strs[1].clone(), d.strs[2].clone());
        let p = &d.params;
        let what = format!("Texture \"{name}\" \"{class}\"");
        let float = match kind.as_str() {
            "float" => true,
            "spectrum" | "color" => false,
            other => {
                return Err(SceneError::invalid(
                    &d.loc,
                    format!("Texture \"{name}\": type \"{other}\" is neither float nor spectrum"),
                ))
            }
        };
        let get = |l: &mut Loader, pname: &str, def: f32| -> R<Texture> {
            if float {
                l.float_param(p, pname, def)
            } else {
                Ok(l.spectrum(p, pname, &d.loc)?
                    .unwrap_or(Texture::constant(def)))
            }
        };
        let su = p.float("uscale", 1.0)?;
        let sv = p.float("vscale", 1.0)?;
        let du = p.float("udelta", 0.0)?;
        let dv = p.float("vdelta", 0.0)?;
        if let Some((m, loc)) = p.string("mapping")? {
            if m != "uv" {
                self.warn(
                    &loc,
                    format!("{what}: mapping \"{m}\" is not supported; using uv"),
                );
            }
        }
        // pbrt: st = (su·u + du, sv·v + dv), looked up at t' = 1 − t; our v is already 1 − v
        let tex = match class.as_str() {
            "imagemap" => {
                let (file, floc) = p.string("filename")?.ok_or_else(|| {
                    SceneError::invalid(&d.loc, format!("{what} needs a filename"))
                })?;
                let enc = p.string("encoding")?.map(|s| s.0);
                let raw = match enc.as_deref() {
                    None => float,
                    Some("sRGB") => false,
                    Some("linear") => true,
                    Some(e) => {
                        self.warn(
                            &floc,
                            format!("{what}: encoding \"{e}\" is not supported; using sRGB"),
                        );
                        false
                    }
                };
                let img = self.image(&dir.join(&file), raw, &floc)?;
                let wrap = match p.string("wrap")?.map(|s| s.0).as_deref() {
                    None | Some("repeat") => Wrap::Repeat,
                    Some("clamp") => Wrap::Clamp,
                    Some(w) => {
                        self.warn(
                            &floc,
                            format!("{what}: wrap \"{w}\" is not supported; using repeat"),
                        );
                        Wrap::Repeat
                    }
                };
                let filter = match p.string("filter")?.map(|s| s.0).as_deref() {
                    Some("point") => Filter::Nearest,
                    _ => Filter::Bilinear,
                };
                let scale = p.float("scale", 1.0)?;
                if p.bool("invert", false)? {
                    self.warn(&floc, format!("{what}: invert is not supported; ignored"));
                }
                p.ignore(&["maxanisotropy"]);
                Texture::Bitmap {
                    mean: img.mean(),
                    image: img,
                    to_uv: Affine2::from_scale_angle_translation(
                        Vec2::new(su, sv),
                        0.0,
                        Vec2::new(du, 1.0 - sv - dv),
                    ),
                    wrap,
                    filter,
                    scale: Vec3::splat(scale),
                }
            }
            "checkerboard" => {
                let a = get(self, "tex1", 1.0)?;
                let b = get(self, "tex2", 0.0)?;
                if p.int("dimension", 2)? != 2 || !a.is_constant() || !b.is_constant() {
                    self.warn(&d.loc, format!("{what}: only 2D checkerboards of constants are supported; using their means"));
                }
                Texture::Checkerboard {
                    a: a.mean(),
                    b: b.mean(),
                    to_uv: Affine2::from_scale_angle_translation(
                        Vec2::new(0.5 * su, -0.5 * sv),
                        0.0,
                        Vec2::new(0.5 * du, 0.5 * (sv + dv)),
                    ),
                }
            }
            "scale" => {
                let t = get(self, "tex", 1.0)?;
                let s = self.float_param(p, "scale", 1.0)?;
                if !s.is_constant() {
                    self.warn(
                        &d.loc,
                        format!("{what}: a textured scale is not supported; using its mean"),
                    );
                }
                t.scaled(s.mean())
            }
            "mix" => {
                let a = get(self, "tex1", 0.0)?;
                let b = get(self, "tex2", 1.0)?;
                let amt = self.float_param(p, "amount", 0.5)?;
                match (&a, &b, &amt) {
                    (Texture::Constant(x), Texture::Constant(y), Texture::Constant(t)) => {
                        Texture::Constant(x.lerp(*y, t.x))
                    }
                    _ => {
                        self.warn(&d.loc, format!("{what}: mixing textures is not supported; using the blend of their means"));
                        let t = amt.mean().x;
                        Texture::Constant(a.mean().lerp(b.mean(), t))
                    }
                }
            }
            "constant" => get(self, "value", 1.0)?,
            other => {
                let other = other.to_string();
                self.warn(
                    &d.loc,
                    format!("texture class \"{other}\" is not supported; using 0.5"),
                );
                p.ignore(&p.list.iter().map(|x| x.name.as_str()).collect::<Vec<_>>());
                Texture::constant(0.5)
            }
        };
        self.finish(p, &what);
        if float {
            self.float_tex.insert(name, tex);
        } else {
            self.spec_tex.insert(name, tex);
        }
        Ok(())
    }

    // ------------------------------------------------------------------ materials

    fn alphas(&mut self, p: &Params, prefix: &str) -> R<(Texture, Texture)> {
        let r = self.float_param(p, &format!("{prefix}roughness"), 0.0)?;
        let u = if p.has(&format!("{prefix}uroughness")) {
            self.float_param(p, &format!("{prefix}uroughness"), 0.0)?
        } else {
            r.clone()
        };
        let v = if p.has(&format!("{prefix}vroughness")) {
            self.float_param(p, &format!("{prefix}vroughness"), 0.0)?
        } else {
            r
        };
        let remap = p.bool("remaproughness", true)?;
        // pbrt-v4's TrowbridgeReitzDistribution::RoughnessToAlpha is √roughness
        let to_alpha = |t: Texture| -> Texture {
            if !remap {
                return t;
            }
            match t {
                Texture::Constant(c) => Texture::Constant(c.max(Vec3::ZERO).powf(0.5)),
                Texture::Bitmap {
                    image,
                    to_uv,
                    wrap,
                    filter,
                    scale,
                    ..
                } => {
                    let mut img = (*image).clone();
                    for px in &mut img.pixels {
                        *px = (*px * scale).max(Vec3::ZERO).powf(0.5);
                    }
                    Texture::Bitmap {
                        mean: img.mean(),
                        image: Arc::new(img),
                        to_uv,
                        wrap,
                        filter,
                        scale: Vec3::ONE,
                    }
                }
                t => t,
            }
        };
        Ok((to_alpha(u), to_alpha(v)))
    }

    fn conductor_ior(&mut self, p: &Params, prefix: &str) -> R<(Rgb, Rgb)> {
        let mut eta = ior::conductor("Cu").unwrap_or((Vec3::ZERO, Vec3::ONE));
        let names = [format!("{prefix}eta"), format!("{prefix}k")];
        for (i, n) in names.iter().enumerate() {
            let Some(par) = p.get(n) else { continue };
            let loc = par.loc.clone();
            match (&par.ty[..], &par.vals) {
                ("spectrum", parse::Values::Str(v)) if !v.is_empty() => {
                    let metal = v[0]
                        .strip_prefix("metal-")
                        .and_then(|s| s.strip_suffix(if i == 0 { "-eta" } else { "-k" }));
                    match metal.and_then(ior::conductor) {
                        Some((e, k)) => {
                            if i == 0 {
                                eta.0 = e
                            } else {
                                eta.1 = k
                            }
                        }
                        None => {
                            let s = v[0].clone();
                            self.warn(
                                &loc,
                                format!("spectrum \"{s}\" is not among our metals; using copper"),
                            );
                        }
                    }
                }
                ("rgb", parse::Values::Num(v)) if v.len() >= 3 => {
                    let c = Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32);
                    if i == 0 {
                        eta.0 = c
                    } else {
                        eta.1 = c
                    }
                }
                ("float", parse::Values::Num(v)) if !v.is_empty() => {
                    let c = Vec3::splat(v[0] as f32);
                    if i == 0 {
                        eta.0 = c
                    } else {
                        eta.1 = c
                    }
                }
                _ => {
                    let s = n.clone();
                    self.warn(
                        &loc,
                        format!("'{s}': this kind of value is not supported; using copper"),
                    );
                }
            }
        }
        Ok(eta)
    }

    fn dielectric_eta(&mut self, p: &Params) -> R<f32> {
        let Some(par) = p.get("eta") else {
            return Ok(1.5);
        };
        let loc = par.loc.clone();
        let eta = match (&par.ty[..], &par.vals) {
            ("float", parse::Values::Num(v)) if !v.is_empty() => v[0] as f32,
            ("spectrum", parse::Values::Str(v)) if !v.is_empty() => match v[0].as_str() {
                "glass-BK7" => 1.5046,
                "glass-BAF10" => 1.67,
                "glass-FK51A" => 1.4866,
                "glass-LASF9" => 1.85,
                "glass-F5" | "glass-SF5" => 1.603,
                "glass-F10" => 1.62,
                "glass-F11" => 1.62,
                "fused silica" | "glass-fused-silica" => 1.458,
                s => {
                    let s = s.to_string();
                    self.warn(
                        &loc,
                        format!("eta spectrum \"{s}\" is not known; using 1.5"),
                    );
                    1.5
                }
            },
            _ => {
                self.warn(&loc, "eta: spectral values are not supported; using 1.5");
                1.5
            }
        };
        if !(eta > 0.0 && eta.is_finite()) {
            return Err(SceneError::invalid(
                &loc,
                format!("eta {eta} must be positive"),
            ));
        }
        Ok(if (eta - 1.0).abs() < 1e-4 {
            1.0001
        } else {
            eta
        })
    }

    /// Builds a material of pbrt type `ty` and adds it.
    fn material(&mut self, ty: &str, p: &Params, loc: &Location, what: &str) -> R<MaterialId> {
        p.ignore(&["type"]);
        let mut two_sided = true;
        let kind = match ty {
            "diffuse" => MaterialKind::Diffuse {
                reflectance: self
                    .spectrum(p, "reflectance", loc)?
                    .unwrap_or(Texture::constant(0.5)),
            },
            "conductor" | "coatedconductor" => {
                let prefix = if ty == "coatedconductor" {
                    self.warn(loc, "coatedconductor approximated by its conductor (the dielectric coat is dropped)");
                    p.ignore(&[
                        "interface.roughness",
                        "interface.uroughness",
                        "interface.vroughness",
                        "interface.eta",
                        "thickness",
                        "albedo",
                        "g",
                        "maxdepth",
                        "nsamples",
                    ]);
                    "conductor."
                } else {
                    ""
                };
                let (mut eta, mut k) = self.conductor_ior(p, prefix)?;
                let specular = match self.spectrum(p, "reflectance", loc)? {
                    Some(r) => {
                        // pbrt's artist-friendly reflectance: a mirror tinted by it
                        (eta, k) = (Vec3::ZERO, Vec3::ONE);
                        r
                    }
                    None => Texture::constant(1.0),
                };
                let (au, av) = self.alphas(p, prefix)?;
                if au.is_constant() && av.is_constant() && au.mean().x < 1e-4 && av.mean().x < 1e-4
                {
                    MaterialKind::Conductor { eta, k, specular }
                } else {
                    MaterialKind::RoughConductor {
                        distribution: MicrofacetType::Ggx,
                        alpha_u: au,
                        alpha_v: av,
                        eta,
                        k,
                        specular,
                    }
                }
            }
            "dielectric" | "thindielectric" => {
                two_sided = false;
                let eta = self.dielectric_eta(p)?;
                let (au, av) = self.alphas(p, "")?;
                let one = Texture::constant(1.0);
                if ty == "thindielectric" {
                    MaterialKind::ThinDielectric {
                        eta,
                        reflect: one.clone(),
                        transmit: one,
                    }
                } else if au.is_constant()
                    && av.is_constant()
                    && au.mean().x < 1e-4
                    && av.mean().x < 1e-4
                {
                    MaterialKind::Dielectric {
                        eta,
                        reflect: one.clone(),
                        transmit: one,
                    }
                } else {
                    MaterialKind::RoughDielectric {
                        distribution: MicrofacetType::Ggx,
                        alpha_u: au,
                        alpha_v: av,
                        eta,
                        reflect: one.clone(),
                        transmit: one,
                    }
                }
            }
            "coateddiffuse" => {
                let diffuse = self
                    .spectrum(p, "reflectance", loc)?
                    .unwrap_or(Texture::constant(0.5));
                let eta = self.dielectric_eta(p)?;
                let (au, av) = self.alphas(p, "")?;
                if !au.is_constant() || !av.is_constant() {
                    self.warn(loc, format!("{what}: textured roughness of a coated diffuse is not supported; using its mean"));
                }
                let alpha = 0.5 * (au.mean().x + av.mean().x);
                p.ignore(&["thickness", "albedo", "g", "maxdepth", "nsamples"]);
                if alpha < 1e-4 {
                    MaterialKind::Plastic {
                        eta,
                        diffuse,
                        specular: Texture::constant(1.0),
                        nonlinear: false,
                    }
                } else {
                    Material::rough_plastic(
                        MicrofacetType::Ggx,
                        alpha.min(1.0),
                        eta,
                        diffuse,
                        Texture::constant(1.0),
                        false,
                    )
                }
            }
            "diffusetransmission" => {
                self.warn(loc, format!("{what}: diffusetransmission approximated by a diffuse reflector (no transmission)"));
                p.ignore(&["transmittance"]);
                let r = self
                    .spectrum(p, "reflectance", loc)?
                    .unwrap_or(Texture::constant(0.25));
                let s = p.float("scale", 1.0)?;
                MaterialKind::Diffuse {
                    reflectance: r.scaled(Vec3::splat(s)),
                }
            }
            "interface" | "" | "none" => MaterialKind::Null,
            other => {
                self.warn(
                    loc,
                    format!(
                        "{what}: material type \"{other}\" is not supported; using grey diffuse"
                    ),
                );
                p.ignore(&p.list.iter().map(|x| x.name.as_str()).collect::<Vec<_>>());
                MaterialKind::Diffuse {
                    reflectance: Texture::constant(0.5),
                }
            }
        };
        if p.has("displacement") || p.has("normalmap") {
            self.warn(
                loc,
                format!("{what}: displacement and normal maps are not supported; ignored"),
            );
            p.ignore(&["displacement", "normalmap"]);
        }
        self.finish(p, what);
        Ok(self.desc.add_material(Material {
            name: ty.to_string(),
            kind,
            two_sided,
        }))
    }

    fn current_material(&mut self) -> MaterialId {
        if let Some(m) = self.gs.material {
            return m;
        }
        *self.default_material.get_or_insert_with(|| {
            let mut m = Material::diffuse(Vec3::splat(0.5));
            m.two_sided = true;
            self.desc.add_material(m)
        })
    }

    // ------------------------------------------------------------------ lights

    fn light(&mut self, d: &Directive, dir: &Path) -> R<()> {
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
                p.ignore(&p.list.iter().map(|x| x.name.as_str()).collect::<Vec<_>>());
                return Ok(());
            }
        };
        self.finish(p, &what);
        self.desc.lights.push(light);
        Ok(())
    }

    // ------------------------------------------------------------------ shapes

    fn shape(&mut self, d: &Directive, dir: &Path) -> R<()> {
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
                if idx.len() % per != 0 {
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
                let m = super::ply::load_mesh(&dir.join(&file), true).map_err(|e| match e {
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
                p.ignore(&p.list.iter().map(|x| x.name.as_str()).collect::<Vec<_>>());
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
        orient(
            &mut mesh,
            oriented_by_normals,
            self.gs.reverse,
            to_world.swaps_handedness(),
        );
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
