//! Mitsuba scene files (versions 0.6 and 3.x) → [`SceneDesc`].
//!
//! Supported: `integrator` (path, direct; ours by name), `sensor` perspective/thinlens with
//! `film` hdrfilm/ldrfilm, `rfilter` box/tent/gaussian and `sampler` sample_count; shapes
//! obj, ply, rectangle, cube, sphere, disk, cylinder, shapegroup/instance; bsdfs diffuse,
//! conductor, roughconductor, plastic, roughplastic, dielectric, thindielectric,
//! roughdielectric, twosided, null (bumpmap, normalmap and mask are ignored with a warning,
//! keeping their nested BSDF); emitters area, point, spot, directional, envmap, constant;
//! textures bitmap, checkerboard; `<default>`/`$param`, `<ref>`, `<include>` and transforms.
//! Anything else — an unknown plugin, an unused parameter — is a warning with file:line.

mod props;
pub mod xml;

use self::props::Props;
use self::xml::Element;
use super::desc::{CameraDesc, FilmDesc, GroupDesc, InstanceDesc, LightDesc, SceneDesc, ShapeDesc};
use super::{LoadOptions, Location, SceneError, Warning};
use crate::camera::{FovAxis, PixelFilter};
use crate::geometry::{shapes, MaterialId, Mesh};
use crate::image::Image;
use crate::light::AreaEmission;
use crate::material::{ior, Material, MaterialKind, MicrofacetType, Texture};
use crate::math::{Rgb, Transform};
use glam::{Affine2, Mat2, Vec2, Vec3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Integrators we implement, by the name a scene or the CLI uses.
pub const KNOWN_INTEGRATORS: &[&str] = &["path", "direct"];

struct Loader<'a> {
    desc: SceneDesc,
    ids: HashMap<String, &'a Element>,
    materials: HashMap<String, MaterialId>,
    textures: HashMap<String, Texture>,
    images: HashMap<(PathBuf, bool), Arc<Image>>,
    groups: HashMap<String, usize>,
    default_material: Option<MaterialId>,
}

fn register_ids<'a>(
    el: &'a Element,
    ids: &mut HashMap<String, &'a Element>,
    warnings: &mut Vec<Warning>,
) {
    for c in &el.children {
        if c.tag != "ref" {
            if let Some(id) = c.attr("id") {
                if ids.insert(id.to_string(), c).is_some() {
                    warnings.push(Warning {
                        loc: Some(c.loc.clone()),
                        message: format!("id '{id}' is defined twice; the last definition is used"),
                    });
                }
            }
        }
        register_ids(c, ids, warnings);
    }
}

pub fn load(path: &Path, opts: &LoadOptions) -> Result<SceneDesc, SceneError> {
    let parsed = xml::parse(path, &opts.params)?;
    let root = &parsed.root;
    let mut desc = SceneDesc {
        source: path.to_path_buf(),
        spp: 16,
        ..Default::default()
    };
    let mut ids = HashMap::new();
    register_ids(root, &mut ids, &mut desc.warnings);
    let mut l = Loader {
        desc,
        ids,
        materials: HashMap::new(),
        textures: HashMap::new(),
        images: HashMap::new(),
        groups: HashMap::new(),
        default_material: None,
    };
    let mut have_sensor = false;
    for c in &root.children {
        match c.tag.as_str() {
            "integrator" => l.integrator(c)?,
            "sensor" => {
                if have_sensor {
                    l.warn(&c.loc, "only the first <sensor> is used");
                    continue;
                }
                have_sensor = true;
                l.sensor(c)?;
            }
            "shape" => l.shape(c, None)?,
            "emitter" => l.emitter(c)?,
            "bsdf" | "texture" => {
                if c.attr("id").is_none() {
                    l.warn(
                        &c.loc,
                        format!("<{}> at scene level without an id is never used", c.tag),
                    );
                }
            }
            "medium" | "phase" | "volume" => l.warn(
                &c.loc,
                format!("participating media are not supported: <{}> ignored", c.tag),
            ),
            other => l.warn(&c.loc, format!("unknown element <{other}> ignored")),
        }
    }
    if !have_sensor {
        l.warn(
            &root.loc,
            "no <sensor>: using Mitsuba's default camera at the origin looking down +z",
        );
    }
    Ok(l.desc)
}

fn parse_distribution(p: &Props, loc: &Location) -> Result<MicrofacetType, SceneError> {
    match p.string("distribution") {
        None => Ok(MicrofacetType::Beckmann),
        Some((s, l)) => match s.as_str() {
            "ggx" => Ok(MicrofacetType::Ggx),
            "beckmann" => Ok(MicrofacetType::Beckmann),
            "phong" | "as" => Err(SceneError::invalid(
                &l,
                format!("microfacet distribution '{s}' is not supported (use ggx or beckmann)"),
            )),
            _ => {
                let _ = loc;
                Err(SceneError::invalid(
                    &l,
                    format!("unknown microfacet distribution '{s}'"),
                ))
            }
        },
    }
}

impl<'a> Loader<'a> {
    fn warn(&mut self, loc: &Location, msg: impl Into<String>) {
        self.desc.warn(Some(loc.clone()), msg);
    }

    fn finish(&mut self, p: Props) {
        p.finish(&mut self.desc.warnings);
    }

    fn resolve(&self, r: &Element) -> Result<&'a Element, SceneError> {
        let id = r
            .attr("id")
            .ok_or_else(|| SceneError::invalid(&r.loc, "<ref> needs an id"))?;
        self.ids
            .get(id)
            .copied()
            .ok_or_else(|| SceneError::invalid(&r.loc, format!("reference to unknown id '{id}'")))
    }

    // ----------------------------------------------------------------- integrator, sensor

    fn integrator(&mut self, el: &'a Element) -> Result<(), SceneError> {
        let p = Props::new(el, "integrator");
        let ty = p.ty().to_string();
        let s = &mut self.desc.integrator;
        s.name = ty.clone();
        match ty.as_str() {
            "path" | "direct" => {
                s.max_depth = p.int("max_depth", if ty == "direct" { 2 } else { -1 })? as i32;
                s.rr_depth = p.int("rr_depth", 5)? as i32;
                s.hide_emitters = p.bool("hide_emitters", false)?;
                p.ignore(&[
                    "strict_normals",
                    "emitter_samples",
                    "bsdf_samples",
                    "samples_per_pass",
                ]);
                if ty == "direct" {
                    s.max_depth = 2;
                }
                self.finish(p);
            }
            "aov" | "moment" => {
                let inner = p.children("integrator");
                match inner.first() {
                    Some(i) => {
                        let loc = el.loc.clone();
                        self.warn(
                            &loc,
                            format!(
                                "integrator '{ty}' is not supported; using its nested integrator"
                            ),
                        );
                        self.integrator(i)?;
                    }
                    None => {
                        let loc = el.loc.clone();
                        self.warn(
                            &loc,
                            format!("integrator '{ty}' is not supported; using path"),
                        );
                        self.desc.integrator.name = "path".into();
                    }
                }
            }
            _ => {
                // Keep the depth settings everyone shares; the rest belongs to an
                // integrator we do not have.
                s.max_depth = p.int("max_depth", -1)? as i32;
                s.rr_depth = p.int("rr_depth", 5)? as i32;
                s.name = "path".into();
                let loc = el.loc.clone();
                self.warn(
                    &loc,
                    format!("integrator '{ty}' is not available; using the path tracer"),
                );
            }
        }
        Ok(())
    }

    fn sensor(&mut self, el: &'a Element) -> Result<(), SceneError> {
        let p = Props::new(el, "sensor");
        let ty = p.ty().to_string();
        if !matches!(ty.as_str(), "perspective" | "thinlens") {
            return Err(SceneError::invalid(
                &el.loc,
                format!("sensor type '{ty}' is not supported (perspective, thinlens)"),
            ));
        }
        let mut cam = CameraDesc {
            to_world: p.transform("to_world")?.unwrap_or_default(),
            near_clip: p.float("near_clip", 1e-2)?,
            far_clip: p.float("far_clip", 1e4)?,
            ..Default::default()
        };
        cam.fov_axis = match p.string("fov_axis") {
            None => FovAxis::X,
            Some((s, l)) => match s.as_str() {
                "x" => FovAxis::X,
                "y" => FovAxis::Y,
                "diagonal" => FovAxis::Diagonal,
                "smaller" => FovAxis::Smaller,
                "larger" => FovAxis::Larger,
                _ => return Err(SceneError::invalid(&l, format!("unknown fov_axis '{s}'"))),
            },
        };
        if p.has("fov") {
            cam.fov_deg = p.float("fov", 39.3077)?;
        } else if let Some((fl, l)) = p.string("focal_length") {
            let mm: f32 = fl.trim_end_matches("mm").trim().parse().map_err(|_| {
                SceneError::invalid(&l, format!("focal_length '{fl}' is not a length in mm"))
            })?;
            cam.fov_deg = 2.0 * (36.0 / (2.0 * mm)).atan().to_degrees();
            cam.fov_axis = FovAxis::X;
        }
        if !(cam.fov_deg > 0.0 && cam.fov_deg < 180.0) {
            return Err(SceneError::invalid(
                &el.loc,
                format!("fov {} is outside (0, 180) degrees", cam.fov_deg),
            ));
        }
        if !(cam.near_clip >= 0.0 && cam.far_clip > cam.near_clip) {
            return Err(SceneError::invalid(
                &el.loc,
                "need 0 <= near_clip < far_clip",
            ));
        }
        if ty == "thinlens" {
            cam.lens_radius = p.float("aperture_radius", 0.03)?;
            cam.focus_distance = p.float("focus_distance", 1.0)?;
            if cam.lens_radius < 0.0 || cam.focus_distance <= 0.0 {
                return Err(SceneError::invalid(
                    &el.loc,
                    "aperture_radius must be >= 0 and focus_distance > 0",
                ));
            }
        }
        let open = p.float("shutter_open", 0.0)?;
        let close = p.float("shutter_close", 0.0)?;
        if close > open {
            let loc = el.loc.clone();
            self.warn(&loc, "motion blur (shutter_open/close) is not supported; rendering at the shutter opening");
        }
        self.desc.camera = cam;
        for f in p.children("film") {
            self.film(f)?;
        }
        for s in p.children("sampler") {
            let sp = Props::new(s, "sampler");
            let (kind, substitute) = super::sampler_kind(s.attr("type").unwrap_or(""));
            if let Some(why) = substitute {
                self.warn(&s.loc, why);
            }
            self.desc.integrator.sampler = kind;
            let n = sp.int("sample_count", 4)?;
            if n <= 0 || n > 1 << 24 {
                return Err(SceneError::invalid(
                    &s.loc,
                    format!("sample_count {n} is out of range (1..2^24)"),
                ));
            }
            self.desc.spp = n as u32;
            sp.ignore(&[
                "seed",
                "jitter",
                "scramble",
                "dimension",
                "strength",
                "resolution",
            ]);
            self.finish(sp);
        }
        self.finish(p);
        Ok(())
    }

    fn film(&mut self, el: &'a Element) -> Result<(), SceneError> {
        let p = Props::new(el, "film");
        let w = p.int("width", 768)?;
        let h = p.int("height", 576)?;
        if w <= 0 || h <= 0 {
            return Err(SceneError::invalid(
                &el.loc,
                format!("film size {w}x{h} has no pixels"),
            ));
        }
        let mut film = FilmDesc {
            width: w as usize,
            height: h as usize,
            loc: Some(el.loc.clone()),
            ..Default::default()
        };
        p.ignore(&[
            "pixel_format",
            "component_format",
            "file_format",
            "banner",
            "high_quality_edges",
            "gamma",
            "attach_log",
            "tonemap_method",
            "exposure",
            "sample_border",
            "compensate",
        ]);
        if p.has("crop_width") || p.has("crop_offset_x") {
            let loc = el.loc.clone();
            self.warn(
                &loc,
                "film crop windows are not supported; rendering the full frame",
            );
            p.ignore(&[
                "crop_width",
                "crop_height",
                "crop_offset_x",
                "crop_offset_y",
            ]);
        }
        for rf in p.children("rfilter") {
            let rp = Props::new(rf, "rfilter");
            film.filter = match rp.ty() {
                "box" => PixelFilter::Box { radius: 0.5 },
                "tent" => PixelFilter::Tent {
                    radius: rp.float("radius", 1.0)?,
                },
                "gaussian" => PixelFilter::Gaussian {
                    stddev: rp.float("stddev", 0.5)?,
                },
                other => {
                    let loc = rf.loc.clone();
                    let other = other.to_string();
                    self.warn(
                        &loc,
                        format!("pixel filter '{other}' is not supported; using gaussian"),
                    );
                    PixelFilter::Gaussian { stddev: 0.5 }
                }
            };
            self.finish(rp);
        }
        self.finish(p);
        self.desc.film = film;
        Ok(())
    }

    // ----------------------------------------------------------------------- textures

    fn image(&mut self, dir: &Path, file: &str, raw: bool, loc: &Location) -> Option<Arc<Image>> {
        let path = dir.join(file);
        if let Some(i) = self.images.get(&(path.clone(), raw)) {
            return Some(i.clone());
        }
        match Image::read(&path, raw) {
            Ok(img) => {
                let a = Arc::new(img);
                self.images.insert((path, raw), a.clone());
                Some(a)
            }
            Err(e) => {
                self.warn(loc, format!("{e}; rendering a magenta placeholder instead"));
                None
            }
        }
    }

    fn texture_of(&mut self, el: &'a Element) -> Result<Texture, SceneError> {
        if el.tag == "ref" {
            let id = el.attr("id").unwrap_or("").to_string();
            if let Some(t) = self.textures.get(&id) {
                return Ok(t.clone());
            }
            let target = self.resolve(el)?;
            let t = self.texture_of(target)?;
            self.textures.insert(id, t.clone());
            return Ok(t);
        }
        if el.tag != "texture" {
            return Err(SceneError::invalid(
                &el.loc,
                format!("expected a texture, found <{}>", el.tag),
            ));
        }
        let p = Props::new(el, "texture");
        let ty = p.ty().to_string();
        let uv = self.uv_transform(&p)?;
        let t = match ty.as_str() {
            "bitmap" => {
                let (file, floc) = p.string("filename").ok_or_else(|| {
                    SceneError::invalid(&el.loc, "bitmap texture needs a filename")
                })?;
                let mut raw = p.bool("raw", false)?;
                if p.has("gamma") {
                    // Mitsuba 0.6: gamma 1 means linear data
                    raw = (p.float("gamma", 2.2)? - 1.0).abs() < 1e-3;
                }
                let filter = match p.string("filter_type") {
                    Some((s, _)) if s == "nearest" => crate::material::texture::Filter::Nearest,
                    _ => crate::material::texture::Filter::Bilinear,
                };
                let wrap = match p.string("wrap_mode") {
                    Some((s, _)) if s == "clamp" => crate::material::texture::Wrap::Clamp,
                    Some((s, _)) if s == "mirror" => crate::material::texture::Wrap::Mirror,
                    _ => crate::material::texture::Wrap::Repeat,
                };
                p.ignore(&["cache", "max_anisotropy", "accel", "format"]);
                match self.image(&el.dir, &file, raw, &floc) {
                    Some(img) => {
                        let mut t = Texture::bitmap(img);
                        if let Texture::Bitmap {
                            to_uv,
                            wrap: w,
                            filter: f,
                            ..
                        } = &mut t
                        {
                            *to_uv = uv;
                            *w = wrap;
                            *f = filter;
                        }
                        t
                    }
                    None => placeholder(),
                }
            }
            "checkerboard" => {
                let a = p
                    .color("color0", &mut self.desc.warnings)?
                    .unwrap_or(Vec3::splat(0.4));
                let b = p
                    .color("color1", &mut self.desc.warnings)?
                    .unwrap_or(Vec3::splat(0.2));
                Texture::Checkerboard { a, b, to_uv: uv }
            }
            "scale" => {
                let s = p.float("scale", 1.0)?;
                let inner = p
                    .plugin("texture")
                    .or_else(|| p.children("texture").first().copied())
                    .ok_or_else(|| {
                        SceneError::invalid(&el.loc, "scale texture needs a nested texture")
                    })?;
                self.texture_of(inner)?.scaled(Vec3::splat(s))
            }
            other => {
                let other = other.to_string();
                self.warn(
                    &el.loc,
                    format!("texture type '{other}' is not supported; using 0.5 grey"),
                );
                return Ok(Texture::constant(0.5));
            }
        };
        self.finish(p);
        Ok(t)
    }

    fn uv_transform(&self, p: &Props) -> Result<Affine2, SceneError> {
        let mut a = Affine2::IDENTITY;
        if let Some(t) = p.transform("to_uv")? {
            let m = t.m;
            a = Affine2::from_mat2_translation(
                Mat2::from_cols(
                    m.x_axis.truncate().truncate(),
                    m.y_axis.truncate().truncate(),
                ),
                m.w_axis.truncate().truncate(),
            );
        }
        let (us, vs) = (p.float("uscale", 1.0)?, p.float("vscale", 1.0)?);
        let (uo, vo) = (p.float("uoffset", 0.0)?, p.float("voffset", 0.0)?);
        if us != 1.0 || vs != 1.0 || uo != 0.0 || vo != 0.0 {
            a = Affine2::from_scale_angle_translation(Vec2::new(us, vs), 0.0, Vec2::new(uo, vo))
                * a;
        }
        Ok(a)
    }

    /// A parameter that may be a colour or a texture.
    fn tex_param(
        &mut self,
        p: &Props<'a>,
        name: &str,
        default: Texture,
    ) -> Result<Texture, SceneError> {
        if let Some(c) = p.color(name, &mut self.desc.warnings)? {
            return Ok(Texture::Constant(c));
        }
        match p.plugin(name) {
            Some(e) => self.texture_of(e),
            None => Ok(default),
        }
    }

    /// A scalar parameter that may be a float or a texture (roughness maps).
    fn float_tex(
        &mut self,
        p: &Props<'a>,
        name: &str,
        default: f32,
    ) -> Result<Option<Texture>, SceneError> {
        if !p.has(name) {
            return Ok(None);
        }
        if let Some(e) = p.plugin(name) {
            return self.texture_of(e).map(Some);
        }
        Ok(Some(Texture::constant(p.float(name, default)?)))
    }

    // -------------------------------------------------------------------------- bsdfs

    fn ior_param(&mut self, p: &Props, name: &str, default: f32) -> Result<f32, SceneError> {
        if !p.has(name) {
            return Ok(default);
        }
        if let Some((s, l)) = p.string(name) {
            return ior::dielectric(&s).ok_or_else(|| {
                SceneError::invalid(&l, format!("unknown index of refraction '{s}'"))
            });
        }
        let v = p.float(name, default)?;
        if v <= 0.0 {
            return Err(SceneError::invalid(
                p.loc(),
                format!("{name} must be positive"),
            ));
        }
        Ok(v)
    }

    fn eta_of(&mut self, p: &Props, default_int: f32) -> Result<f32, SceneError> {
        let int = self.ior_param(p, "int_ior", default_int)?;
        let ext = self.ior_param(p, "ext_ior", 1.000277)?;
        let eta = int / ext;
        if (eta - 1.0).abs() < 1e-6 {
            return Err(SceneError::invalid(
                p.loc(),
                "interior and exterior IOR must differ",
            ));
        }
        Ok(eta)
    }

    fn conductor_ior(&mut self, p: &Props) -> Result<(Rgb, Rgb), SceneError> {
        let ext = p.float("ext_eta", 1.0)?;
        let (mut eta, mut k) = if let Some((m, l)) = p.string("material") {
            ior::conductor(&m).ok_or_else(|| {
                SceneError::invalid(&l, format!("unknown conductor material '{m}'"))
            })?
        } else {
            ior::conductor("none").unwrap()
        };
        if p.has("eta") || p.has("k") {
            eta = p
                .color("eta", &mut self.desc.warnings)?
                .unwrap_or(Vec3::ZERO);
            k = p.color("k", &mut self.desc.warnings)?.unwrap_or(Vec3::ONE);
        }
        Ok((eta / ext, k / ext))
    }

    fn alphas(&mut self, p: &Props<'a>) -> Result<(Texture, Texture), SceneError> {
        if let Some(a) = self.float_tex(p, "alpha", 0.1)? {
            return Ok((a.clone(), a));
        }
        let au = self
            .float_tex(p, "alpha_u", 0.1)?
            .unwrap_or(Texture::constant(0.1));
        let av = self
            .float_tex(p, "alpha_v", 0.1)?
            .unwrap_or(Texture::constant(0.1));
        Ok((au, av))
    }

    fn material_of(&mut self, el: &'a Element) -> Result<MaterialId, SceneError> {
        if el.tag == "ref" {
            let id = el.attr("id").unwrap_or("").to_string();
            if let Some(m) = self.materials.get(&id) {
                return Ok(*m);
            }
            let target = self.resolve(el)?;
            if target.tag != "bsdf" {
                return Err(SceneError::invalid(
                    &el.loc,
                    format!("'{id}' is a <{}>, not a bsdf", target.tag),
                ));
            }
            let m = self.material_of(target)?;
            self.materials.insert(id, m);
            return Ok(m);
        }
        if let Some(id) = el.attr("id") {
            if let Some(m) = self.materials.get(id) {
                return Ok(*m);
            }
        }
        let mut mat = self.bsdf(el)?;
        if let Some(id) = el.attr("id") {
            mat.name = id.to_string();
        }
        let mid = self.desc.add_material(mat);
        if let Some(id) = el.attr("id") {
            self.materials.insert(id.to_string(), mid);
        }
        Ok(mid)
    }

    fn nested_bsdf(&mut self, p: &Props<'a>) -> Result<Option<Material>, SceneError> {
        let kids: Vec<&Element> = p.children("bsdf").into_iter().chain(p.refs()).collect();
        match kids.first() {
            None => Ok(None),
            Some(k) => {
                let k = if k.tag == "ref" { self.resolve(k)? } else { k };
                if kids.len() > 1 {
                    let loc = p.loc().clone();
                    self.warn(
                        &loc,
                        format!("{}: only the first nested bsdf is used", p.what),
                    );
                }
                self.bsdf(k).map(Some)
            }
        }
    }

    fn bsdf(&mut self, el: &'a Element) -> Result<Material, SceneError> {
        let p = Props::new(el, "bsdf");
        let ty = p.ty().to_string();
        let name = el.attr("id").unwrap_or(&ty).to_string();
        let c = Texture::constant;
        let kind = match ty.as_str() {
            "diffuse" => MaterialKind::Diffuse {
                reflectance: self.tex_param(&p, "reflectance", c(0.5))?,
            },
            "conductor" => {
                let (eta, k) = self.conductor_ior(&p)?;
                MaterialKind::Conductor {
                    eta,
                    k,
                    specular: self.tex_param(&p, "specular_reflectance", c(1.0))?,
                }
            }
            "roughconductor" => {
                let distribution = parse_distribution(&p, &el.loc)?;
                let (alpha_u, alpha_v) = self.alphas(&p)?;
                let (eta, k) = self.conductor_ior(&p)?;
                p.ignore(&["sample_visible"]);
                MaterialKind::RoughConductor {
                    distribution,
                    alpha_u,
                    alpha_v,
                    eta,
                    k,
                    specular: self.tex_param(&p, "specular_reflectance", c(1.0))?,
                }
            }
            "plastic" => MaterialKind::Plastic {
                eta: self.eta_of(&p, 1.49)?,
                diffuse: self.tex_param(&p, "diffuse_reflectance", c(0.5))?,
                specular: self.tex_param(&p, "specular_reflectance", c(1.0))?,
                nonlinear: p.bool("nonlinear", false)?,
            },
            "roughplastic" => {
                let distribution = parse_distribution(&p, &el.loc)?;
                let alpha = p.float("alpha", 0.1)?;
                if p.has("alpha_u") || p.plugin("alpha").is_some() {
                    return Err(SceneError::invalid(
                        &el.loc,
                        "roughplastic takes a constant isotropic alpha (as Mitsuba)",
                    ));
                }
                p.ignore(&["sample_visible"]);
                let eta = self.eta_of(&p, 1.49)?;
                let diffuse = self.tex_param(&p, "diffuse_reflectance", c(0.5))?;
                let specular = self.tex_param(&p, "specular_reflectance", c(1.0))?;
                let nonlinear = p.bool("nonlinear", false)?;
                Material::rough_plastic(distribution, alpha, eta, diffuse, specular, nonlinear)
            }
            "dielectric" | "thindielectric" => {
                let eta = self.eta_of(&p, 1.5046)?;
                let reflect = self.tex_param(&p, "specular_reflectance", c(1.0))?;
                let transmit = self.tex_param(&p, "specular_transmittance", c(1.0))?;
                if ty == "dielectric" {
                    MaterialKind::Dielectric {
                        eta,
                        reflect,
                        transmit,
                    }
                } else {
                    MaterialKind::ThinDielectric {
                        eta,
                        reflect,
                        transmit,
                    }
                }
            }
            "roughdielectric" => {
                let distribution = parse_distribution(&p, &el.loc)?;
                let (alpha_u, alpha_v) = self.alphas(&p)?;
                p.ignore(&["sample_visible"]);
                MaterialKind::RoughDielectric {
                    distribution,
                    alpha_u,
                    alpha_v,
                    eta: self.eta_of(&p, 1.5046)?,
                    reflect: self.tex_param(&p, "specular_reflectance", c(1.0))?,
                    transmit: self.tex_param(&p, "specular_transmittance", c(1.0))?,
                }
            }
            "null" => MaterialKind::Null,
            "twosided" => {
                let mut m = self.nested_bsdf(&p)?.unwrap_or_default();
                m.two_sided = true;
                m.name = name;
                self.finish(p);
                return Ok(m);
            }
            "bumpmap" | "normalmap" | "mask" | "blendbsdf" => {
                p.ignore(&["map", "normalmap", "scale", "opacity", "weight"]);
                p.children("texture");
                let loc = el.loc.clone();
                self.warn(
                    &loc,
                    format!("bsdf '{ty}' is not supported; using its nested bsdf without it"),
                );
                let m = self.nested_bsdf(&p)?.unwrap_or_default();
                self.finish(p);
                return Ok(m);
            }
            other => {
                let other = other.to_string();
                let loc = el.loc.clone();
                self.warn(
                    &loc,
                    format!("bsdf '{other}' is not supported; using diffuse 0.5"),
                );
                return Ok(Material::diffuse(Vec3::splat(0.5)));
            }
        };
        self.finish(p);
        Ok(Material {
            name,
            kind,
            two_sided: false,
            normal_map: None,
            alpha: None,
        })
    }

    // ------------------------------------------------------------------------- shapes

    fn default_material(&mut self) -> MaterialId {
        if let Some(m) = self.default_material {
            return m;
        }
        let m = self.desc.add_material(Material::diffuse(Vec3::splat(0.5)));
        self.default_material = Some(m);
        m
    }

    fn mesh_file(&mut self, p: &Props, el: &Element, ty: &str) -> Result<Mesh, SceneError> {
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
            let mut parts = super::obj::load_meshes(&path, flip_v)?;
            for w in parts.warnings.drain(..) {
                self.desc.warnings.push(w);
            }
            super::obj::merge(parts.meshes.into_iter().map(|(m, _)| m).collect())
        } else {
            let flip_v = p.bool("flip_tex_coords", false)?;
            super::ply::load_mesh(&path, flip_v)?
        };
        mesh.name = file;
        if p.bool("face_normals", false)? {
            mesh.normals.clear();
        }
        p.ignore(&["max_smooth_angle", "collapse"]);
        Ok(mesh)
    }

    /// Handles a `<shape>`; `group` collects shapes of a shapegroup instead of the scene.
    fn shape(&mut self, el: &'a Element, group: Option<usize>) -> Result<(), SceneError> {
        let p = Props::new(el, "shape");
        let ty = p.ty().to_string();
        let to_world = p.transform("to_world")?.unwrap_or_default();
        let mut analytic = true;
        let mut mesh = match ty.as_str() {
            "rectangle" => shapes::rectangle(),
            "cube" => shapes::cube(),
            "disk" => shapes::disk(64),
            "sphere" => {
                let c = p.point("center")?.unwrap_or(Vec3::ZERO);
                let r = p.float("radius", 1.0)?;
                if r <= 0.0 {
                    return Err(SceneError::invalid(
                        &el.loc,
                        "sphere radius must be positive",
                    ));
                }
                shapes::sphere(c, r, 48)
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
                let mut m = shapes::cylinder(r, 64);
                let f = crate::math::Frame::from_normal(axis.normalize());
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
        if analytic && to_world.swaps_handedness() {
            // analytic shapes keep their normal through mirroring transforms (Mitsuba)
            mesh.flip();
        }
        if p.bool("flip_normals", false)? {
            mesh.flip();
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
        let material = match material {
            Some(m) => m,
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
        let shape = ShapeDesc {
            mesh,
            to_world,
            material,
            emission,
            loc: Some(el.loc.clone()),
        };
        match group {
            Some(g) => self.desc.groups[g].shapes.push(shape),
            None => self.desc.shapes.push(shape),
        }
        Ok(())
    }

    // ----------------------------------------------------------------------- emitters

    fn emitter(&mut self, el: &'a Element) -> Result<(), SceneError> {
        let p = Props::new(el, "emitter");
        let ty = p.ty().to_string();
        let to_world = p.transform("to_world")?;
        let light = match ty.as_str() {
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

/// Magenta/black checker shown where a texture file is missing.
fn placeholder() -> Texture {
    Texture::Checkerboard {
        a: Vec3::new(1.0, 0.0, 1.0),
        b: Vec3::ZERO,
        to_uv: Affine2::from_scale(Vec2::splat(8.0)),
    }
}

#[cfg(test)]
mod tests;
