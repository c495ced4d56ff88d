//! glTF materials and textures: metallic-roughness onto our conductor / plastic, images
//! (buffer views, data URIs, files) and their samplers and KHR_texture_transform.

use super::Loader;
use crate::geometry::MaterialId;
use crate::image::Image;
use crate::light::AreaEmission;
use crate::material::texture::{Filter, Wrap};
use crate::material::{Material, Texture};
use crate::scene::SceneError;
use glam::{Affine2, Mat2, Vec2, Vec3};
use std::path::PathBuf;
use std::sync::Arc;

impl Loader<'_> {
    // ------------------------------------------------------------------ materials

    pub(super) fn material(
        &mut self,
        m: &gltf::Material,
    ) -> Result<(MaterialId, Option<AreaEmission>), SceneError> {
        if let Some(r) = self.materials.get(&m.index()) {
            return Ok(r.clone());
        }
        let name = m.name().map_or_else(
            || format!("material {}", m.index().map_or(-1, |i| i as i64)),
            |s| s.to_string(),
        );
        let pbr = m.pbr_metallic_roughness();
        let bc = Vec3::from_slice(&pbr.base_color_factor()[..3]).clamp(Vec3::ZERO, Vec3::ONE);
        let base = match pbr.base_color_texture() {
            Some(info) => self.texture(&info, false, &name)?.scaled(bc),
            None => Texture::Constant(bc),
        };
        let mut metallic = pbr.metallic_factor().clamp(0.0, 1.0);
        let rough = pbr.roughness_factor().clamp(0.0, 1.0);
        let mr_tex = pbr.metallic_roughness_texture();
        let mut alpha_tex = None;
        let mut alpha = rough * rough;
        if let Some(info) = &mr_tex {
            let (img, tex) = self.texture_image(info, true, &name)?;
            {
                // B = metallic: our materials cannot vary it per texel
                let (lo, hi, sum) = img
                    .pixels
                    .iter()
                    .fold((f32::MAX, f32::MIN, 0.0f64), |(lo, hi, s), p| {
                        (lo.min(p.z), hi.max(p.z), s + p.z as f64)
                    });
                let mean_b = (sum / img.pixels.len().max(1) as f64) as f32;
                if metallic > 0.0 && hi - lo > 0.1 {
                    self.warn(format!(
                        "{name}: metallic varies over the texture ({lo:.2}..{hi:.2}); our materials cannot blend, using its mean {:.2}",
                        metallic * mean_b
                    ));
                }
                metallic *= mean_b;
                let key = (info.texture().source().index(), rough.to_bits());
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
        }
        if metallic > 0.0 && metallic < 1.0 && mr_tex.is_none() {
            self.warn(format!(
                "{name}: metallic {metallic:.2} is between 0 and 1; our materials cannot blend, using {}",
                if metallic >= 0.5 { "a conductor" } else { "a plastic" }
            ));
        }
        let kind = if metallic >= 0.5 {
            // a perfect mirror's Fresnel (eta 0, k 1) tinted by the base colour
            let at = alpha_tex.unwrap_or(Texture::constant(alpha));
            Material::metal(at.clone(), at, Vec3::ZERO, Vec3::ONE, base)
        } else {
            if alpha_tex.is_some() {
                self.warn(format!(
                    "{name}: our rough plastic takes one roughness: using the texture's mean α {alpha:.3}"
                ));
            }
            Material::coated_diffuse(alpha, 1.5, base)
        };
        if m.normal_texture().is_some() {
            self.warn(format!(
                "{name}: normal maps are not supported (meshes carry no tangents); ignored"
            ));
        }
        match m.alpha_mode() {
            gltf::material::AlphaMode::Opaque => {}
            mode => self.warn(format!(
                "{name}: alpha mode {mode:?} is not supported; rendered opaque"
            )),
        }
        // emission
        let strength = m.emissive_strength().unwrap_or(1.0).max(0.0);
        let ef = Vec3::from_array(m.emissive_factor()).max(Vec3::ZERO) * strength;
        let emission = if ef.max_element() > 0.0 {
            let radiance = match m.emissive_texture() {
                Some(info) => self.texture(&info, false, &name)?.scaled(ef),
                None => Texture::Constant(ef),
            };
            Some(AreaEmission {
                radiance,
                two_sided: m.double_sided(),
            })
        } else {
            None
        };
        let id = self.desc.add_material(Material {
            name,
            kind,
            // glTF meshes are often open or inconsistently wound: shade both faces alike
            two_sided: true,
        });
        self.materials.insert(m.index(), (id, emission.clone()));
        Ok((id, emission))
    }

    /// A texture of `info`'s image, sRGB-decoded unless `raw`.
    pub(super) fn texture(
        &mut self,
        info: &gltf::texture::Info,
        raw: bool,
        material: &str,
    ) -> Result<Texture, SceneError> {
        Ok(self.texture_image(info, raw, material)?.1)
    }

    /// The image of `info` (sRGB-decoded unless `raw`) and a texture (with its sampler and
    /// uv transform) of it.
    pub(super) fn texture_image(
        &mut self,
        info: &gltf::texture::Info,
        raw: bool,
        material: &str,
    ) -> Result<(Arc<Image>, Texture), SceneError> {
        let t = info.texture();
        let img = self.image(t.source().index(), raw)?;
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
        let mut set = info.tex_coord();
        let mut to_uv = Affine2::IDENTITY;
        if let Some(x) = info.texture_transform() {
            let (sn, cs) = x.rotation().sin_cos();
            let [sx, sy] = x.scale();
            let rs = Mat2::from_cols(Vec2::new(cs, -sn) * sx, Vec2::new(sn, cs) * sy);
            to_uv = Affine2::from_mat2_translation(rs, Vec2::from_array(x.offset()));
            if !to_uv.is_finite() {
                to_uv = Affine2::IDENTITY;
            }
            if let Some(c) = x.tex_coord() {
                set = c;
            }
        }
        if set != 0 {
            self.warn(format!(
                "{material}: texture coordinate set {set} is not supported; using set 0"
            ));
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

    /// Decodes image `index` (once per `raw`).
    pub(super) fn image(&mut self, index: usize, raw: bool) -> Result<Arc<Image>, SceneError> {
        if let Some(i) = self.images.get(&(index, raw)) {
            return Ok(i.clone());
        }
        let json = self
            .doc
            .as_json()
            .images
            .get(index)
            .ok_or_else(|| self.err(format!("image {index} does not exist")))?;
        let what = PathBuf::from(format!("{} (image {index})", self.path.display()));
        let img = if let Some(v) = &json.buffer_view {
            let view = self.doc.views().nth(v.value()).ok_or_else(|| {
                self.err(format!(
                    "image {index}: bufferView {} does not exist",
                    v.value()
                ))
            })?;
            let data = &self.buffers[view.buffer().index()].0;
            // check_views made this range safe
            let bytes = data
                .get(view.offset()..view.offset() + view.length())
                .ok_or_else(|| self.err(format!("image {index}: bufferView out of range")))?;
            Image::decode(bytes, raw, &what)
        } else if let Some(uri) = &json.uri {
            if let Some(rest) = uri.strip_prefix("data:") {
                let b64 = rest
                    .split_once(";base64,")
                    .map(|(_, d)| d)
                    .ok_or_else(|| self.err(format!("image {index}: data URI is not base64")))?;
                let bytes = base64_decode(b64)
                    .ok_or_else(|| self.err(format!("image {index}: bad base64 in data URI")))?;
                Image::decode(&bytes, raw, &what)
            } else {
                let file = self.base.join(percent_decode(uri));
                Image::read(&file, raw)
            }
        } else {
            return Err(self.err(format!("image {index} has neither a uri nor a bufferView")));
        }
        .map_err(|e| self.err(format!("image {index}: {e}")))?;
        let img = Arc::new(img);
        self.images.insert((index, raw), img.clone());
        Ok(img)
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
