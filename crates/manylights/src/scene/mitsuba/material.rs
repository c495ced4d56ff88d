//! Mitsuba BSDFs and textures → our materials: bitmap and checkerboard textures (with
//! their uv transforms), the IOR names and tables, microfacet distributions and roughness,
//! and every `bsdf` plugin we map (nested, referenced or inline).

use super::props::Props;
use super::xml::Element;
use super::Loader;
use crate::geometry::MaterialId;
use crate::image::Image;
use crate::material::{
    ior, AlphaCutout, AlphaMode, Material, MaterialKind, MicrofacetType, NormalMap, NormalMapKind,
    Texture,
};
use crate::math::Rgb;
use crate::scene::{Location, SceneError};
use glam::{Affine2, Mat2, Vec2, Vec3};
use std::path::Path;
use std::sync::Arc;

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
    // ----------------------------------------------------------------------- textures

    pub(super) fn image(
        &mut self,
        dir: &Path,
        file: &str,
        raw: bool,
        loc: &Location,
    ) -> Option<Arc<Image>> {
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

    pub(super) fn texture_of(&mut self, el: &'a Element) -> Result<Texture, SceneError> {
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

    pub(super) fn uv_transform(&self, p: &Props) -> Result<Affine2, SceneError> {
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
    pub(super) fn tex_param(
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
    pub(super) fn float_tex(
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

    pub(super) fn ior_param(
        &mut self,
        p: &Props,
        name: &str,
        default: f32,
    ) -> Result<f32, SceneError> {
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

    pub(super) fn eta_of(&mut self, p: &Props, default_int: f32) -> Result<f32, SceneError> {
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

    pub(super) fn conductor_ior(&mut self, p: &Props) -> Result<(Rgb, Rgb), SceneError> {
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

    pub(super) fn alphas(&mut self, p: &Props<'a>) -> Result<(Texture, Texture), SceneError> {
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

    pub(super) fn material_of(&mut self, el: &'a Element) -> Result<MaterialId, SceneError> {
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

    /// The nested bsdfs of a wrapper: its inline ones, then its references to bsdfs.
    fn bsdf_children(&self, p: &Props<'a>) -> Vec<&'a Element> {
        let refs = p.refs().into_iter();
        let refs = refs.filter(|r| self.resolve(r).is_ok_and(|e| e.tag == "bsdf"));
        p.children("bsdf").into_iter().chain(refs).collect()
    }

    pub(super) fn nested_bsdf(&mut self, p: &Props<'a>) -> Result<Option<Material>, SceneError> {
        let kids = self.bsdf_children(p);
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

    pub(super) fn bsdf(&mut self, el: &'a Element) -> Result<Material, SceneError> {
        let p = Props::new(el, "bsdf");
        let ty = p.ty().to_string();
        let name = el.attr("id").unwrap_or(&ty).to_string();
        let c = Texture::constant;
        let kind = match ty.as_str() {
            "diffuse" => MaterialKind::Diffuse {
                reflectance: self.tex_param(&p, "reflectance", c(0.5))?,
            },
            "roughdiffuse" => MaterialKind::RoughDiffuse {
                // 0.6 takes `diffuseReflectance` as well
                reflectance: if p.has("diffuse_reflectance") {
                    self.tex_param(&p, "diffuse_reflectance", c(0.5))?
                } else {
                    self.tex_param(&p, "reflectance", c(0.5))?
                },
                alpha: self.float_tex(&p, "alpha", 0.2)?.unwrap_or(c(0.2)),
                fast: p.bool("use_fast_approx", false)?,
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
            "mask" => {
                // Mitsuba's mask: the surface is there with probability `opacity` (the
                // luminance of a colour texture); stochastic cut-outs do that in every ray
                let opacity = self
                    .float_tex(&p, "opacity", 0.5)?
                    .unwrap_or(c(0.5))
                    .mapped(|v| Vec3::splat(crate::math::luminance(v).clamp(0.0, 1.0)));
                let mut m = self.nested_bsdf(&p)?.unwrap_or_default();
                m.alpha = Some(AlphaCutout {
                    alpha: opacity,
                    mode: AlphaMode::Stochastic,
                });
                self.finish(p);
                return Ok(m);
            }
            "normalmap" | "bumpmap" => {
                let (texture, scale, kind) = if ty == "normalmap" {
                    let Some(t) = p.plugin("normalmap") else {
                        return Err(SceneError::invalid(
                            &el.loc,
                            "normalmap needs a texture named 'normalmap'",
                        ));
                    };
                    (self.texture_of(t)?, 1.0, NormalMapKind::DpDu)
                } else {
                    let t = p.first_child("texture").or_else(|| {
                        p.refs()
                            .into_iter()
                            .find(|r| self.resolve(r).is_ok_and(|e| e.tag == "texture"))
                    });
                    let Some(t) = t else {
                        return Err(SceneError::invalid(
                            &el.loc,
                            "bumpmap needs a nested height texture",
                        ));
                    };
                    let tex = self.texture_of(t)?;
                    (tex, p.float("scale", 1.0)?, NormalMapKind::Bump)
                };
                let mut m = self.nested_bsdf(&p)?.unwrap_or_default();
                m.normal_map = Some(NormalMap {
                    texture,
                    scale,
                    kind,
                });
                self.finish(p);
                return Ok(m);
            }
            "blendbsdf" => {
                // (1 − weight) × the first nested bsdf + weight × the second
                let weight = self.float_tex(&p, "weight", 0.5)?.unwrap_or(c(0.5));
                let kids = self.bsdf_children(&p);
                if kids.len() != 2 {
                    return Err(SceneError::invalid(
                        &el.loc,
                        format!("blendbsdf needs two nested bsdfs, has {}", kids.len()),
                    ));
                }
                let mut parts = Vec::new();
                for k in kids {
                    let k = if k.tag == "ref" { self.resolve(k)? } else { k };
                    parts.push(self.bsdf(k)?);
                }
                let second = parts.pop().expect("two");
                let first = parts.pop().expect("two");
                if [&first, &second]
                    .iter()
                    .any(|m| m.normal_map.is_some() || m.alpha.is_some())
                {
                    let loc = el.loc.clone();
                    self.warn(
                        &loc,
                        "blendbsdf: the normal maps and masks of its parts are not applied",
                    );
                }
                let two_sided = first.two_sided || second.two_sided;
                self.finish(p);
                return Ok(Material {
                    name,
                    kind: MaterialKind::Blend {
                        first: Box::new(first),
                        second: Box::new(second),
                        weight,
                    },
                    two_sided,
                    normal_map: None,
                    alpha: None,
                });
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

    /// Black diffuse, for emitting shapes without a bsdf (as Mitsuba).
    pub(super) fn black_material(&mut self) -> MaterialId {
        if let Some(m) = self.black_material {
            return m;
        }
        let mut mat = Material::diffuse(Vec3::ZERO);
        mat.name = "emitter (black)".into();
        let m = self.desc.add_material(mat);
        self.black_material = Some(m);
        m
    }

    pub(super) fn default_material(&mut self) -> MaterialId {
        if let Some(m) = self.default_material {
            return m;
        }
        let m = self.desc.add_material(Material::diffuse(Vec3::splat(0.5)));
        self.default_material = Some(m);
        m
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
