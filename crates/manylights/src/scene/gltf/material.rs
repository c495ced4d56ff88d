//! glTF materials and textures: metallic-roughness onto our conductor / plastic / their
//! blend, normal maps, alpha cut-outs, images (buffer views, data URIs, files) and their
//! samplers, coordinate sets and KHR_texture_transform.

use super::Loader;
use crate::geometry::MaterialId;
use crate::image::Image;
use crate::light::AreaEmission;
use crate::material::texture::{Filter, Wrap};
use crate::material::{AlphaCutout, AlphaMode, Material, NormalMap, NormalMapKind, Texture};
use crate::scene::SceneError;
use glam::{Affine2, Mat2, Vec2, Vec3};
use std::path::PathBuf;
use std::sync::Arc;

/// What a primitive needs to know about its material.
#[derive(Clone, Debug)]
pub(super) struct MaterialInfo {
    pub id: MaterialId,
    pub emission: Option<AreaEmission>,
    /// The TEXCOORD_n set the material's textures read (one per material).
    pub uv_set: u32,
    /// The material has a normal map: read TANGENT (else they are generated from the uvs).
    pub tangents: bool,
}

/// KHR_texture_transform: uv' = T(offset) · R(rotation) · S(scale) · uv.
#[derive(Clone, Copy, Debug)]
struct UvTransform {
    offset: [f32; 2],
    rotation: f32,
    scale: [f32; 2],
}

/// A reference to a texture: which texture, through which coordinate set and uv transform.
struct TexRef<'b> {
    texture: gltf::texture::Texture<'b>,
    set: u32,
    transform: Option<UvTransform>,
}

impl<'b> TexRef<'b> {
    fn of(info: &gltf::texture::Info<'b>) -> TexRef<'b> {
        let transform = info.texture_transform();
        TexRef {
            texture: info.texture(),
            set: transform
                .as_ref()
                .and_then(|x| x.tex_coord())
                .unwrap_or(info.tex_coord()),
            transform: transform.map(|x| UvTransform {
                offset: x.offset(),
                rotation: x.rotation(),
                scale: x.scale(),
            }),
        }
    }

    /// A normal texture's reference: the `gltf` crate leaves its KHR_texture_transform as
    /// raw JSON, read here with the extension's defaults.
    fn of_normal(nt: &gltf::material::NormalTexture<'b>) -> TexRef<'b> {
        let ext = nt.extension_value("KHR_texture_transform");
        let num = |v: Option<&gltf::json::Value>| v.and_then(|x| x.as_f64()).map(|x| x as f32);
        let pair = |key: &str, default: [f32; 2]| -> [f32; 2] {
            match ext.and_then(|e| e.get(key)).and_then(|v| v.as_array()) {
                Some(a) if a.len() == 2 => [
                    num(a.first()).unwrap_or(default[0]),
                    num(a.get(1)).unwrap_or(default[1]),
                ],
                _ => default,
            }
        };
        TexRef {
            texture: nt.texture(),
            set: ext
                .and_then(|e| e.get("texCoord"))
                .and_then(|v| v.as_u64())
                .map_or(nt.tex_coord(), |s| s.min(u32::MAX as u64) as u32),
            transform: ext.map(|e| UvTransform {
                offset: pair("offset", [0.0, 0.0]),
                rotation: num(e.get("rotation")).unwrap_or(0.0),
                scale: pair("scale", [1.0, 1.0]),
            }),
        }
    }
}

/// The bytes of a resource, or the file that holds them.
pub(super) enum Resource<'b> {
    Bytes(std::borrow::Cow<'b, [u8]>),
    File(PathBuf),
}

/// How an image is decoded: colour (sRGB), raw (linear data), or its alpha channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(super) enum ImageKind {
    Colour,
    Raw,
    Alpha,
}

impl Loader<'_> {
    // ------------------------------------------------------------------ materials

    pub(super) fn material(&mut self, m: &gltf::Material) -> Result<MaterialInfo, SceneError> {
        if let Some(r) = self.materials.get(&m.index()) {
            return Ok(r.clone());
        }
        let name = m.name().map_or_else(
            || format!("material {}", m.index().map_or(-1, |i| i as i64)),
            |s| s.to_string(),
        );
        // the coordinate set each texture reads: one per material (our meshes carry one)
        let mut sets: Vec<(&str, u32)> = Vec::new();
        let pbr = m.pbr_metallic_roughness();
        let bcf = pbr.base_color_factor();
        let bc = Vec3::from_slice(&bcf[..3]).clamp(Vec3::ZERO, Vec3::ONE);
        let base_ref = pbr.base_color_texture().map(|i| TexRef::of(&i));
        let base = match &base_ref {
            Some(r) => {
                sets.push(("baseColorTexture", r.set));
                self.texture(r, ImageKind::Colour, &name)?.scaled(bc)
            }
            None => Texture::Constant(bc),
        };
        let metallic_f = pbr.metallic_factor().clamp(0.0, 1.0);
        let rough = pbr.roughness_factor().clamp(0.0, 1.0);
        let mr_ref = pbr.metallic_roughness_texture().map(|i| TexRef::of(&i));
        let mut alpha_tex = None;
        let mut alpha = rough * rough;
        // metallic: the factor, times the B channel of the texture when there is one
        let mut metallic = Texture::constant(metallic_f);
        if let Some(r) = &mr_ref {
            sets.push(("metallicRoughnessTexture", r.set));
            let (img, tex) = self.texture_image(r, ImageKind::Raw, &name)?;
            let (lo, hi, sum) = img
                .pixels
                .iter()
                .fold((f32::MAX, f32::MIN, 0.0f64), |(lo, hi, s), p| {
                    (lo.min(p.z), hi.max(p.z), s + p.z as f64)
                });
            let mean_b = (sum / img.pixels.len().max(1) as f64) as f32;
            metallic = if metallic_f > 0.0 && hi - lo > 1e-3 {
                let idx = r.texture.source().index();
                let b_img = match self.metal_images.get(&idx) {
                    Some(b) => b.clone(),
                    None => {
                        let mut b = Image::new(img.width, img.height);
                        for (o, p) in b.pixels.iter_mut().zip(&img.pixels) {
                            *o = Vec3::splat(p.z);
                        }
                        let b = Arc::new(b);
                        self.metal_images.insert(idx, b.clone());
                        b
                    }
                };
                with_image(tex.clone(), b_img).scaled(Vec3::splat(metallic_f))
            } else {
                Texture::constant(metallic_f * mean_b)
            };
            let key = (r.texture.source().index(), rough.to_bits());
            let a_img = match self.alpha_images.get(&key) {
                Some(a) => a.clone(),
                None => {
                    let mut a = Image::new(img.width, img.height);
                    for (o, p) in a.pixels.iter_mut().zip(&img.pixels) {
                        *o = Vec3::splat((p.y * rough).powi(2));
                    }
                    let a = Arc::new(a);
                    self.alpha_images.insert(key, a.clone());
                    a
                }
            };
            alpha = crate::math::mean(a_img.mean());
            alpha_tex = Some(with_image(tex, a_img));
        }
        let at = alpha_tex.clone().unwrap_or(Texture::constant(alpha));
        let kind = match &metallic {
            Texture::Constant(c) if c.x >= 1.0 - 1e-3 => {
                // a perfect mirror's Fresnel (eta 0, k 1) tinted by the base colour
                Material::metal(at.clone(), at, Vec3::ZERO, Vec3::ONE, base)
            }
            Texture::Constant(c) if c.x <= 1e-3 => {
                if alpha_tex.is_some() {
                    self.warn(format!(
                        "{name}: our rough plastic takes one roughness: using the texture's mean α {alpha:.3}"
                    ));
                }
                Material::coated_diffuse(alpha, 1.5, base)
            }
            _ => {
                if alpha_tex.is_some() {
                    self.warn(format!(
                        "{name}: the plastic part of the metal/plastic blend takes one roughness: using the texture's mean α {alpha:.3} (the metal part follows the texture)"
                    ));
                }
                Material::metallic_roughness(base.clone(), metallic, at, alpha)
            }
        };
        // normal map (linear), in the tangent frame of TANGENT or of generated tangents
        let normal_map = match m.normal_texture() {
            Some(nt) => {
                let r = TexRef::of_normal(&nt);
                sets.push(("normalTexture", r.set));
                let scale = nt.scale();
                let scale = if scale.is_finite() { scale } else { 1.0 };
                Some(NormalMap {
                    texture: self.texture(&r, ImageKind::Raw, &name)?,
                    scale,
                    kind: NormalMapKind::Tangent,
                })
            }
            None => None,
        };
        // cut-outs: base-colour alpha × the texture's alpha channel
        let cutout = match m.alpha_mode() {
            gltf::material::AlphaMode::Opaque => None,
            mode => {
                let factor = if bcf[3].is_finite() {
                    bcf[3].clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let tex_alpha = match &base_ref {
                    Some(r) => self.alpha_texture(r, &name)?,
                    None => None,
                };
                let a = match tex_alpha {
                    Some(t) => t.scaled(Vec3::splat(factor)),
                    None => Texture::constant(factor),
                };
                let am = if mode == gltf::material::AlphaMode::Mask {
                    let c = m.alpha_cutoff().unwrap_or(0.5);
                    AlphaMode::Mask {
                        cutoff: if c.is_finite() { c } else { 0.5 },
                    }
                } else {
                    AlphaMode::Stochastic
                };
                // a constant alpha that always passes needs no test
                let always = match (&a, am) {
                    (Texture::Constant(c), AlphaMode::Mask { cutoff }) => c.x >= cutoff,
                    (Texture::Constant(c), AlphaMode::Stochastic) => c.x >= 1.0,
                    _ => false,
                };
                (!always).then_some(AlphaCutout { alpha: a, mode: am })
            }
        };
        // emission
        let strength = m.emissive_strength().unwrap_or(1.0).max(0.0);
        let ef = Vec3::from_array(m.emissive_factor()).max(Vec3::ZERO) * strength;
        let emission = if ef.max_element() > 0.0 {
            let radiance = match m.emissive_texture() {
                Some(info) => {
                    let r = TexRef::of(&info);
                    sets.push(("emissiveTexture", r.set));
                    self.texture(&r, ImageKind::Colour, &name)?.scaled(ef)
                }
                None => Texture::Constant(ef),
            };
            if cutout.is_some() {
                self.warn(format!(
                    "{name}: an emissive cut-out emits over its whole surface (light sampling ignores the alpha)"
                ));
            }
            Some(AreaEmission {
                radiance,
                two_sided: m.double_sided(),
            })
        } else {
            None
        };
        let uv_set = sets.first().map_or(0, |s| s.1);
        if let Some((which, set)) = sets.iter().find(|s| s.1 != uv_set) {
            self.warn(format!(
                "{name}: {which} reads TEXCOORD_{set} but {} reads TEXCOORD_{uv_set}; one set per material is supported: all read TEXCOORD_{uv_set}",
                sets[0].0
            ));
        }
        let id = self.desc.add_material(Material {
            name,
            kind,
            // glTF meshes are often open or inconsistently wound: shade both faces alike
            two_sided: true,
            normal_map,
            alpha: cutout,
        });
        let info = MaterialInfo {
            id,
            emission,
            uv_set,
            tangents: m.normal_texture().is_some(),
        };
        self.materials.insert(m.index(), info.clone());
        Ok(info)
    }

    /// A texture of `r`'s image decoded as `kind`.
    fn texture(
        &mut self,
        r: &TexRef,
        kind: ImageKind,
        material: &str,
    ) -> Result<Texture, SceneError> {
        Ok(self.texture_image(r, kind, material)?.1)
    }

    /// The alpha channel of `r`'s image as a texture (with `r`'s sampler and transform),
    /// `None` when the image has no alpha channel.
    fn alpha_texture(&mut self, r: &TexRef, material: &str) -> Result<Option<Texture>, SceneError> {
        let idx = r.texture.source().index();
        let img = match self.alpha_channel.get(&idx) {
            Some(a) => a.clone(),
            None => {
                let a = self.decode(idx, ImageKind::Alpha)?;
                self.alpha_channel.insert(idx, a.clone());
                a
            }
        };
        let Some(img) = img else { return Ok(None) };
        // the colour decode is cached from the base colour: only its sampler is taken
        let (_, tex) = self.texture_image(r, ImageKind::Colour, material)?;
        Ok(Some(with_image(tex, img)))
    }

    /// The image of `r` (decoded as `kind`) and a texture (with its sampler and uv
    /// transform) of it.
    fn texture_image(
        &mut self,
        r: &TexRef,
        kind: ImageKind,
        material: &str,
    ) -> Result<(Arc<Image>, Texture), SceneError> {
        let t = &r.texture;
        let img = self.image(t.source().index(), kind)?;
        let s = t.sampler();
        let wrap = |m: gltf::texture::WrappingMode| match m {
            gltf::texture::WrappingMode::ClampToEdge => Wrap::Clamp,
            gltf::texture::WrappingMode::MirroredRepeat => Wrap::Mirror,
            gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
        };
        let (ws, wt) = (wrap(s.wrap_s()), wrap(s.wrap_t()));
        if ws != wt {
            self.warn(format!(
                "{material}: different wrap modes for s and t are not supported; using the s mode"
            ));
        }
        let filter = match s.mag_filter() {
            Some(gltf::texture::MagFilter::Nearest) => Filter::Nearest,
            _ => Filter::Bilinear,
        };
        let mut to_uv = Affine2::IDENTITY;
        if let Some(x) = &r.transform {
            let (sn, cs) = x.rotation.sin_cos();
            let [sx, sy] = x.scale;
            let rs = Mat2::from_cols(Vec2::new(cs, -sn) * sx, Vec2::new(sn, cs) * sy);
            to_uv = Affine2::from_mat2_translation(rs, Vec2::from_array(x.offset));
            if !to_uv.is_finite() {
                to_uv = Affine2::IDENTITY;
            }
        }
        let tex = Texture::Bitmap {
            mean: img.mean(),
            image: img.clone(),
            to_uv,
            wrap: ws,
            filter,
            scale: Vec3::ONE,
        };
        Ok((img, tex))
    }

    /// Decodes image `index` as colour or raw data (once per kind).
    fn image(&mut self, index: usize, kind: ImageKind) -> Result<Arc<Image>, SceneError> {
        if let Some(i) = self.images.get(&(index, kind)) {
            return Ok(i.clone());
        }
        let img = self
            .decode(index, kind)?
            .ok_or_else(|| self.err(format!("image {index}: cannot be decoded")))?;
        self.images.insert((index, kind), img.clone());
        Ok(img)
    }

    /// Where the bytes of a glTF resource (`what`: an image, an IES profile) are: a
    /// bufferView's range, a base64 data URI, or a file beside the glTF.
    pub(super) fn resource(
        &self,
        what: &str,
        uri: Option<&str>,
        view: Option<usize>,
    ) -> Result<Resource<'_>, SceneError> {
        if let Some(v) = view {
            let view = self
                .doc
                .views()
                .nth(v)
                .ok_or_else(|| self.err(format!("{what}: bufferView {v} does not exist")))?;
            let data = &self.buffers[view.buffer().index()].0;
            // check_views made this range safe
            let bytes = data
                .get(view.offset()..view.offset() + view.length())
                .ok_or_else(|| self.err(format!("{what}: bufferView out of range")))?;
            return Ok(Resource::Bytes(std::borrow::Cow::Borrowed(bytes)));
        }
        let Some(uri) = uri else {
            return Err(self.err(format!("{what} has neither a uri nor a bufferView")));
        };
        if let Some(rest) = uri.strip_prefix("data:") {
            let b64 = rest
                .split_once(";base64,")
                .map(|(_, d)| d)
                .ok_or_else(|| self.err(format!("{what}: data URI is not base64")))?;
            let bytes = base64_decode(b64)
                .ok_or_else(|| self.err(format!("{what}: bad base64 in data URI")))?;
            return Ok(Resource::Bytes(std::borrow::Cow::Owned(bytes)));
        }
        Ok(Resource::File(self.base.join(percent_decode(uri))))
    }

    /// Decodes image `index` as `kind` (`None`: an alpha channel the image lacks).
    fn decode(&self, index: usize, kind: ImageKind) -> Result<Option<Arc<Image>>, SceneError> {
        let json = self
            .doc
            .as_json()
            .images
            .get(index)
            .ok_or_else(|| self.err(format!("image {index} does not exist")))?;
        let what = PathBuf::from(format!("{} (image {index})", self.path.display()));
        let raw = kind != ImageKind::Colour;
        let dec = |bytes: &[u8]| -> Result<Option<Image>, crate::image::ImageError> {
            if kind == ImageKind::Alpha {
                Image::decode_alpha(bytes, &what)
            } else {
                Image::decode(bytes, raw, &what).map(Some)
            }
        };
        let img = match self.resource(
            &format!("image {index}"),
            json.uri.as_deref(),
            json.buffer_view.map(|v| v.value()),
        )? {
            Resource::Bytes(bytes) => dec(&bytes),
            Resource::File(file) if kind == ImageKind::Alpha => Image::read_alpha(&file),
            Resource::File(file) => Image::read(&file, raw).map(Some),
        }
        .map_err(|e| self.err(format!("image {index}: {e}")))?;
        Ok(img.map(Arc::new))
    }
}

/// `tex` (a bitmap) with its image replaced by `img`.
fn with_image(tex: Texture, img: Arc<Image>) -> Texture {
    match tex {
        Texture::Bitmap {
            to_uv,
            wrap,
            filter,
            scale,
            ..
        } => Texture::Bitmap {
            mean: img.mean(),
            image: img,
            to_uv,
            wrap,
            filter,
            scale,
        },
        t => t,
    }
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            let hex = |c: u8| (c as char).to_digit(16);
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Standard base64 (with or without padding); `None` on a bad character.
fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    let (mut acc, mut bits) = (0u32, 0u32);
    for c in s.bytes() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            b'=' => break,
            b' ' | b'\n' | b'\r' | b'\t' => continue,
            _ => return None,
        } as u32;
        acc = (acc << 6) | v;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::gltf::range_ok;

    #[test]
    fn base64_and_percent() {
        assert_eq!(base64_decode("aGVsbG8=").unwrap(), b"hello");
        assert_eq!(base64_decode("aGVsbG8").unwrap(), b"hello");
        assert!(base64_decode("a*").is_none());
        assert_eq!(percent_decode("a%20b.png"), "a b.png");
        assert_eq!(percent_decode("a%2"), "a%2");
    }

    #[test]
    fn ranges() {
        assert!(range_ok(0, 12, 2, 12, 24));
        assert!(!range_ok(4, 12, 2, 12, 24));
        assert!(!range_ok(usize::MAX, 12, 2, 12, 24));
    }
}
