//! pbrt-v4 textures and materials: parameter values (rgb, named spectra, textures) and the
//! mapping of pbrt's material types onto ours.

use super::parse::{self, Directive, Params, R};
use super::Loader;
use crate::geometry::MaterialId;
use crate::image::Image;
use crate::material::texture::{Filter, Wrap};
use crate::material::{ior, Material, MaterialKind, MicrofacetType, Texture};
use crate::math::Rgb;
use crate::scene::{Location, SceneError};
use glam::{Affine2, Vec2, Vec3};
use std::path::Path;
use std::sync::Arc;

impl Loader {
    // ------------------------------------------------------------------ textures

    pub(super) fn image(&mut self, file: &Path, raw: bool, loc: &Location) -> R<Arc<Image>> {
        if let Some(i) = self.images.get(&(file.to_path_buf(), raw)) {
            return Ok(i.clone());
        }
        let img = Image::read(file, raw).map_err(|e| SceneError::invalid(loc, e.to_string()))?;
        let img = Arc::new(img);
        self.images.insert((file.to_path_buf(), raw), img.clone());
        Ok(img)
    }

    /// A spectrum-valued parameter: rgb, a named spectrum, blackbody, or a texture.
    pub(super) fn spectrum(
        &mut self,
        p: &Params,
        name: &str,
        loc: &Location,
    ) -> R<Option<Texture>> {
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
    pub(super) fn float_param(&mut self, p: &Params, name: &str, default: f32) -> R<Texture> {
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

    pub(super) fn texture(&mut self, d: &Directive, dir: &Path) -> R<()> {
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
                // pbrt-v4: 8-bit PNGs default to sRGB, everything else to linear
                let png = Path::new(&file)
                    .extension()
                    .is_some_and(|e| e.eq_ignore_ascii_case("png"));
                let raw = match enc.as_deref() {
                    None => !png,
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
                let invert = p.bool("invert", false)?;
                p.ignore(&["maxanisotropy"]);
                let t = Texture::Bitmap {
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
                };
                if invert {
                    t.mapped(|c| (Vec3::ONE - c).max(Vec3::ZERO))
                } else {
                    t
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
                p.ignore_all();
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

    pub(super) fn alphas(&mut self, p: &Params, prefix: &str) -> R<(Texture, Texture)> {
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
            if remap {
                t.mapped(|c| c.max(Vec3::ZERO).powf(0.5))
            } else {
                t
            }
        };
        Ok((to_alpha(u), to_alpha(v)))
    }

    pub(super) fn conductor_ior(&mut self, p: &Params, prefix: &str) -> R<(Rgb, Rgb)> {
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

    pub(super) fn dielectric_eta(&mut self, p: &Params) -> R<f32> {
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
    pub(super) fn material(
        &mut self,
        ty: &str,
        p: &Params,
        loc: &Location,
        what: &str,
    ) -> R<MaterialId> {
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
                Material::metal(au, av, eta, k, specular)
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
                Material::coated_diffuse(alpha, eta, diffuse)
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
                p.ignore_all();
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
            normal_map: None,
            alpha: None,
        }))
    }

    pub(super) fn current_material(&mut self) -> MaterialId {
        if let Some(m) = self.gs.material {
            return m;
        }
        *self.default_material.get_or_insert_with(|| {
            let mut m = Material::diffuse(Vec3::splat(0.5));
            m.two_sided = true;
            self.desc.add_material(m)
        })
    }
}
