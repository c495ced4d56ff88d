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
//! | shape `alpha` (float or float texture) | stochastic cut-out (present with probability alpha, per ray — pbrt-v4's hashed test) on the shape's own copy of its material |
//! | shape loopsubdiv (P, indices, levels = 3) | [`crate::geometry::subdiv::loop_subdivide`]: 4^levels × the control triangles at their limit positions, smooth normals; at most 4 Mi triangles (levels lowered, warned) |
//! | materials diffuse, conductor, dielectric, thindielectric, coateddiffuse, coatedconductor, diffusetransmission, interface | diffuse, (rough)conductor, (rough)dielectric, thindielectric, (rough)plastic, rough conductor without its coat (warned), diffuse (warned), null |
//! | Texture imagemap, scale, mix, checkerboard, constant | bitmap, scaled, blended constants, checkerboard |
//! | LightSource point, spot, distant, infinite (L or an equal-area image) · AreaLightSource diffuse (L, scale, twosided) | point, spot, directional, constant / envmap (resampled to lat-long), area emission |
//! | LightSource goniometric (filename: a square equal-area image, I, scale) and projection (filename, fov = 90, scale) | [`crate::light::Light::Profiled`] at the current transform's origin: the goniometric diagram in pbrt's light frame with y and z swapped and its channels averaged, the projector looking down +z with the image's top at +y; nearest-pixel lookups as pbrt's |
//! | `power` of point (k_e = 4π), goniometric (k_e = ∫ mean channel dω), projection (k_e = ∫ luminance dω), spot (k_e = 2π((1 − cos start) + (cos start − cos end)/2)), diffuse area lights (k_e = π · area · (2 if twosided), per shape pbrt makes: per triangle of a mesh, per patch of a bilinear mesh, per quadric with its analytic area) · `illuminance` of distant lights | value × scale × power / k_e (distant: × illuminance) — pbrt-v4's formulas, the RGB value's magnitude kept as pbrt keeps it |
//!
//! **Conventions.** pbrt's camera space has +x to the image's right; ours (Mitsuba's) has
//! +x to the left, so the camera's world transform is pbrt's times a mirror in x — the same
//! scene file then gives the same image. World coordinates are used as they are. pbrt reads
//! image textures with t flipped; we flip v at load (as Mitsuba's `flip_tex_coords`) and
//! texture lookups stay unflipped. An emitter's front is pbrt's surface normal: the
//! shading normal's side where a mesh has `N`, otherwise the winding's, turned over by
//! `ReverseOrientation` and by transforms that swap handedness (quadrics: outward, turned
//! over by `ReverseOrientation`, and inward under a mirroring transform, as in pbrt-v4). RGB light values are taken
//! as radiance (pbrt-v4 normalises its RGB illuminants so that this holds in sRGB).
//!
//! A distant light's `illuminance` is taken as the irradiance on a patch facing the light
//! (pbrt-v4's `sc *= E_v` in one version of its source); another version divides by a
//! cosine with the light-space y axis (`k_e = -w.y`, "an upward-facing patch"), which we
//! do not follow.
//!
//! Everything else — media, other shapes (curves, …), materials and lights (`portal`
//! infinite lights, …), spectral data given as samples, `power` of other lights,
//! displacement — gives one warning that names the feature with file:line.

mod material;
pub mod parse;
mod shape;

use super::desc::{CameraDesc, FilmDesc, GroupDesc, InstanceDesc, SceneDesc};
use super::{LoadOptions, Location, SceneError};
use crate::camera::{FovAxis, PixelFilter};
use crate::geometry::MaterialId;
use crate::image::Image;
use crate::material::Texture;
use crate::math::Transform;
use glam::{Mat4, Vec3};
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
        search_dir: path.parent().unwrap_or(Path::new(".")).to_path_buf(),
        camera_seen: false,
        images: HashMap::new(),
        ies: HashMap::new(),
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
    /// pbrt-v4's `power` (W per shape pbrt creates; see `Loader::power_pieces`).
    power: Option<f32>,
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
    /// The first file's directory, against which names are resolved.
    search_dir: PathBuf,
    camera_seen: bool,
    images: HashMap<(PathBuf, bool), Arc<Image>>,
    /// IES files read, shared by the fixtures that name them.
    ies: HashMap<PathBuf, Arc<crate::light::Profile>>,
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
        // pbrt-v4 resolves every relative name (Include, textures, PLY files) against the
        // directory of the first file, not of the including one
        let dir = self.search_dir.clone();
        let mut p = Parser::new(&text, path);
        while let Some(d) = p.next_directive()? {
            if !self.directive(&d, &dir, depth)? {
                p.skip_to_directive()?;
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
        if self.in_world
            && matches!(
                name,
                "Camera" | "Film" | "Sampler" | "PixelFilter" | "Integrator"
            )
        {
            // pbrt-v4 refuses these inside the world block; we take them, with a warning
            self.warn(
                &d.loc,
                format!("{name} after WorldBegin (pbrt-v4 would refuse it)"),
            );
        }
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
                let (kind, substitute) = super::sampler_kind(&d.strs[0]);
                if let Some(why) = substitute {
                    self.warn(&d.loc, why);
                }
                self.desc.integrator.sampler = kind;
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
                d.params.ignore_all();
                if name != "Accelerator" {
                    self.warn(&d.loc, format!("{name} is not supported; ignored"));
                }
            }
            "MakeNamedMedium" | "MediumInterface" => {
                d.params.ignore_all();
                self.warn(
                    &d.loc,
                    format!("{name}: participating media are not supported; ignored"),
                );
            }
            "Attribute" => {
                d.params.ignore_all();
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
                let power = d.params.float("power", -1.0)?;
                let power = (power > 0.0 && power.is_finite()).then_some(power);
                self.finish(&d.params, "AreaLightSource \"diffuse\"");
                self.gs.area = Some(AreaLight {
                    radiance: l.scaled(Vec3::splat(scale)),
                    two_sided,
                    power,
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
}
