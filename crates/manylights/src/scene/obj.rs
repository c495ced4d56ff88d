//! Wavefront OBJ/MTL. Our own reader rather than `tobj`: errors must name the line, loading
//! large files must be fast, and negative indices, polygons (fan-triangulated), groups and
//! `usemtl` splits must all behave — so the ~300 lines are worth owning.
//!
//! MTL mapping: `Kd`/`map_Kd` diffuse; `Ke` emission (an area light); `Ks` with `Ns` a
//! glossy coat (GGX α = √(2/(Ns+2))) over `Kd`, or a rough metal when `Kd` is black;
//! `illum` 5 a mirror; `illum` 4/6/7/9 or `d` < 1 with `Ni` a dielectric.

use super::desc::{SceneDesc, ShapeDesc};
use super::{Location, SceneError, Warning};
use crate::geometry::{MaterialId, Mesh};
use crate::light::AreaEmission;
use crate::material::{Material, MaterialKind, MicrofacetType, Texture};
use crate::math::Transform;
use glam::{Vec2, Vec3};
use std::collections::HashMap;
use std::path::Path;

const MAX_FILE_BYTES: u64 = 4 << 30;

/// What an OBJ file holds, before it becomes scene shapes.
pub struct ObjMeshes {
    /// Meshes split by material, with the material name in use.
    pub meshes: Vec<(Mesh, Option<String>)>,
    /// `mtllib` files named by the OBJ (relative to it).
    pub mtllibs: Vec<String>,
    pub warnings: Vec<Warning>,
}

fn err(path: &Path, line: usize, msg: impl Into<String>) -> SceneError {
    SceneError::Syntax {
        loc: Location::new(path, line as u32),
        message: msg.into(),
    }
}

fn parse_f(tok: Option<&str>, path: &Path, line: usize, what: &str) -> Result<f32, SceneError> {
    let t = tok.ok_or_else(|| err(path, line, format!("{what}: missing number")))?;
    t.parse::<f32>()
        .map_err(|_| err(path, line, format!("{what}: '{t}' is not a number")))
}

/// Resolves a 1-based (or negative, relative) OBJ index against `count` elements.
fn resolve_index(
    tok: &str,
    count: usize,
    path: &Path,
    line: usize,
    what: &str,
) -> Result<usize, SceneError> {
    let i: i64 = tok.parse().map_err(|_| {
        err(
            path,
            line,
            format!("{what} index '{tok}' is not an integer"),
        )
    })?;
    let idx = if i > 0 {
        i - 1
    } else if i < 0 {
        count as i64 + i
    } else {
        return Err(err(
            path,
            line,
            format!("{what} index 0 is invalid (OBJ indices start at 1)"),
        ));
    };
    if idx < 0 || idx as usize >= count {
        return Err(err(
            path,
            line,
            format!("{what} index {i} is out of range ({count} defined so far)"),
        ));
    }
    Ok(idx as usize)
}

struct Builder {
    mesh: Mesh,
    material: Option<String>,
    remap: HashMap<(u32, u32, u32), u32>,
    has_uv: bool,
    has_n: bool,
}

impl Builder {
    fn new(name: &str, material: Option<String>) -> Builder {
        Builder {
            mesh: Mesh {
                name: name.to_string(),
                ..Default::default()
            },
            material,
            remap: HashMap::new(),
            has_uv: false,
            has_n: false,
        }
    }
}

/// Reads an OBJ file's geometry. `flip_v` turns OBJ's bottom-up `vt` into the top-down
/// convention used for image lookups (Mitsuba's `flip_tex_coords`, default on).
pub fn load_meshes(path: &Path, flip_v: bool) -> Result<ObjMeshes, SceneError> {
    let meta = std::fs::metadata(path).map_err(|e| SceneError::io(path, e))?;
    if meta.len() > MAX_FILE_BYTES {
        return Err(SceneError::io(path, "file too large"));
    }
    let bytes = std::fs::read(path).map_err(|e| SceneError::io(path, e))?;
    let text = String::from_utf8_lossy(&bytes);
    let mut pos: Vec<Vec3> = Vec::new();
    let mut tex: Vec<Vec2> = Vec::new();
    let mut nrm: Vec<Vec3> = Vec::new();
    let mut done: Vec<Builder> = Vec::new();
    let mut group = String::from(path.file_stem().and_then(|s| s.to_str()).unwrap_or("obj"));
    let mut cur = Builder::new(&group, None);
    let mut mtllibs = Vec::new();
    let mut warnings = Vec::new();
    let mut unsupported: HashMap<String, usize> = HashMap::new();
    let mut face: Vec<u32> = Vec::with_capacity(8);
    for (ln0, raw) in text.lines().enumerate() {
        let line = ln0 + 1;
        let l = raw.split('#').next().unwrap_or("").trim();
        if l.is_empty() {
            continue;
        }
        let mut it = l.split_ascii_whitespace();
        let Some(key) = it.next() else { continue };
        match key {
            "v" => {
                let x = parse_f(it.next(), path, line, "v")?;
                let y = parse_f(it.next(), path, line, "v")?;
                let z = parse_f(it.next(), path, line, "v")?;
                pos.push(Vec3::new(x, y, z));
            }
            "vt" => {
                let u = parse_f(it.next(), path, line, "vt")?;
                let v = match it.next() {
                    Some(t) => parse_f(Some(t), path, line, "vt")?,
                    None => 0.0,
                };
                tex.push(Vec2::new(u, if flip_v { 1.0 - v } else { v }));
            }
            "vn" => {
                let x = parse_f(it.next(), path, line, "vn")?;
                let y = parse_f(it.next(), path, line, "vn")?;
                let z = parse_f(it.next(), path, line, "vn")?;
                nrm.push(Vec3::new(x, y, z));
            }
            "f" => {
                face.clear();
                for vt in it {
                    let mut parts = vt.split('/');
                    let vi =
                        resolve_index(parts.next().unwrap_or(""), pos.len(), path, line, "vertex")?;
                    let ti = match parts.next() {
                        Some(s) if !s.is_empty() => {
                            Some(resolve_index(s, tex.len(), path, line, "texture")?)
                        }
                        _ => None,
                    };
                    let ni = match parts.next() {
                        Some(s) if !s.is_empty() => {
                            Some(resolve_index(s, nrm.len(), path, line, "normal")?)
                        }
                        _ => None,
                    };
                    let key = (
                        vi as u32,
                        ti.map_or(u32::MAX, |t| t as u32),
                        ni.map_or(u32::MAX, |n| n as u32),
                    );
                    let b = &mut cur;
                    let idx = *b.remap.entry(key).or_insert_with(|| {
                        b.mesh.positions.push(pos[vi]);
                        b.mesh.uvs.push(ti.map_or(Vec2::ZERO, |t| tex[t]));
                        b.mesh.normals.push(ni.map_or(Vec3::ZERO, |n| nrm[n]));
                        (b.mesh.positions.len() - 1) as u32
                    });
                    b.has_uv |= ti.is_some();
                    b.has_n |= ni.is_some();
                    face.push(idx);
                }
                if face.len() < 3 {
                    return Err(err(
                        path,
                        line,
                        format!("face with {} vertices (need at least 3)", face.len()),
                    ));
                }
                for k in 1..face.len() - 1 {
                    cur.mesh.indices.push([face[0], face[k], face[k + 1]]);
                }
            }
            "usemtl" => {
                let name = it.collect::<Vec<_>>().join(" ");
                if cur.material.as_deref() != Some(name.as_str()) {
                    let next = Builder::new(&group, Some(name));
                    done.push(std::mem::replace(&mut cur, next));
                }
            }
            "g" | "o" => {
                group = it.collect::<Vec<_>>().join(" ");
                if !cur.mesh.indices.is_empty() {
                    let next = Builder::new(&group, cur.material.clone());
                    done.push(std::mem::replace(&mut cur, next));
                } else {
                    cur.mesh.name = group.clone();
                }
            }
            "mtllib" => mtllibs.extend(it.map(|s| s.to_string())),
            "s" | "vp" => {}
            other => *unsupported.entry(other.to_string()).or_default() += 1,
        }
    }
    done.push(cur);
    for (k, n) in unsupported {
        warnings.push(Warning {
            loc: Some(Location::new(path, 0)),
            message: format!("OBJ statement '{k}' is not supported ({n} lines ignored)"),
        });
    }
    let meshes = done
        .into_iter()
        .filter(|b| !b.mesh.indices.is_empty())
        .map(|mut b| {
            if !b.has_uv {
                b.mesh.uvs.clear();
            }
            if !b.has_n {
                b.mesh.normals.clear();
            }
            (b.mesh, b.material)
        })
        .collect();
    Ok(ObjMeshes {
        meshes,
        mtllibs,
        warnings,
    })
}

/// Concatenates meshes into one (Mitsuba loads a whole OBJ file as one shape).
pub fn merge(meshes: Vec<Mesh>) -> Mesh {
    let mut out = Mesh::default();
    let any_uv = meshes.iter().any(|m| !m.uvs.is_empty());
    let any_n = meshes.iter().any(|m| !m.normals.is_empty());
    for m in meshes {
        let base = out.positions.len() as u32;
        let n = m.positions.len();
        out.positions.extend(&m.positions);
        if any_uv {
            if m.uvs.is_empty() {
                out.uvs.extend(std::iter::repeat_n(Vec2::ZERO, n));
            } else {
                out.uvs.extend(&m.uvs);
            }
        }
        if any_n {
            if m.normals.is_empty() {
                // zero normals fall back to the face normal at shading time
                out.normals.extend(std::iter::repeat_n(Vec3::ZERO, n));
            } else {
                out.normals.extend(&m.normals);
            }
        }
        out.indices
            .extend(m.indices.iter().map(|t| t.map(|i| i + base)));
        if out.name.is_empty() {
            out.name = m.name;
        }
    }
    out
}

/// An MTL material and its emission.
pub struct MtlEntry {
    pub material: Material,
    pub emission: Option<Vec3>,
}

/// Parses an MTL file into materials by name.
pub fn load_mtl(
    path: &Path,
    warnings: &mut Vec<Warning>,
) -> Result<HashMap<String, MtlEntry>, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|e| SceneError::io(path, e))?;
    #[derive(Default, Clone)]
    struct Raw {
        kd: Option<Vec3>,
        ks: Option<Vec3>,
        ke: Option<Vec3>,
        ns: Option<f32>,
        ni: Option<f32>,
        d: Option<f32>,
        illum: Option<u32>,
        map_kd: Option<String>,
        line: usize,
    }
    let mut raws: Vec<(String, Raw)> = Vec::new();
    for (ln0, raw) in text.lines().enumerate() {
        let line = ln0 + 1;
        let l = raw.split('#').next().unwrap_or("").trim();
        let mut it = l.split_ascii_whitespace();
        let Some(key) = it.next() else { continue };
        let rgb = |it: &mut std::str::SplitAsciiWhitespace| -> Result<Vec3, SceneError> {
            let r = parse_f(it.next(), path, line, key)?;
            let g = it
                .next()
                .map(|t| parse_f(Some(t), path, line, key))
                .transpose()?
                .unwrap_or(r);
            let b = it
                .next()
                .map(|t| parse_f(Some(t), path, line, key))
                .transpose()?
                .unwrap_or(r);
            Ok(Vec3::new(r, g, b))
        };
        if key == "newmtl" {
            raws.push((
                it.collect::<Vec<_>>().join(" "),
                Raw {
                    line,
                    ..Default::default()
                },
            ));
            continue;
        }
        let Some((_, cur)) = raws.last_mut() else {
            continue;
        };
        match key {
            "Kd" => cur.kd = Some(rgb(&mut it)?),
            "Ks" => cur.ks = Some(rgb(&mut it)?),
            "Ke" => cur.ke = Some(rgb(&mut it)?),
            "Ns" => cur.ns = Some(parse_f(it.next(), path, line, "Ns")?),
            "Ni" => cur.ni = Some(parse_f(it.next(), path, line, "Ni")?),
            "d" => cur.d = Some(parse_f(it.next(), path, line, "d")?),
            "Tr" => cur.d = Some(1.0 - parse_f(it.next(), path, line, "Tr")?),
            "illum" => cur.illum = it.next().and_then(|t| t.parse().ok()),
            "map_Kd" => cur.map_kd = it.last().map(|s| s.to_string()),
            _ => {}
        }
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut out = HashMap::new();
    for (name, r) in raws {
        let kd =
            r.kd.unwrap_or(Vec3::splat(0.5))
                .clamp(Vec3::ZERO, Vec3::ONE);
        let ks = r.ks.unwrap_or(Vec3::ZERO).clamp(Vec3::ZERO, Vec3::ONE);
        let ns = r.ns.unwrap_or(10.0).max(0.0);
        let alpha = (2.0 / (ns + 2.0)).sqrt();
        let diffuse = match &r.map_kd {
            Some(f) => match crate::image::Image::read(&dir.join(f), false) {
                Ok(img) => Texture::bitmap(std::sync::Arc::new(img)),
                Err(e) => {
                    warnings.push(Warning {
                        loc: Some(Location::new(path, r.line as u32)),
                        message: format!("{e}; using Kd instead"),
                    });
                    Texture::Constant(kd)
                }
            },
            None => Texture::Constant(kd),
        };
        let illum = r.illum.unwrap_or(2);
        let eta = r.ni.unwrap_or(1.5).max(1.0001);
        let kind = if matches!(illum, 4 | 6 | 7 | 9) || r.d.is_some_and(|d| d < 1.0) {
            MaterialKind::Dielectric {
                eta,
                reflect: Texture::constant(1.0),
                transmit: Texture::constant(1.0),
            }
        } else if illum == 5 || (ks.max_element() > 0.0 && kd.max_element() < 0.02) {
            if ns >= 1000.0 {
                MaterialKind::Conductor {
                    eta: Vec3::ZERO,
                    k: Vec3::ONE,
                    specular: Texture::Constant(ks),
                }
            } else {
                MaterialKind::RoughConductor {
                    distribution: MicrofacetType::Ggx,
                    alpha_u: Texture::constant(alpha),
                    alpha_v: Texture::constant(alpha),
                    eta: Vec3::ZERO,
                    k: Vec3::ONE,
                    specular: Texture::Constant(ks),
                }
            }
        } else if ks.max_element() > 0.0 {
            Material::rough_plastic(
                MicrofacetType::Ggx,
                alpha,
                1.5,
                diffuse,
                Texture::Constant(ks),
                false,
            )
        } else {
            MaterialKind::Diffuse {
                reflectance: diffuse,
            }
        };
        out.insert(
            name.clone(),
            MtlEntry {
                material: Material {
                    name,
                    kind,
                    two_sided: true,
                    normal_map: None,
                    alpha: None,
                },
                emission: r.ke.filter(|e| e.max_element() > 0.0),
            },
        );
    }
    Ok(out)
}

/// Loads an OBJ file as a whole scene: MTL materials, `Ke` emitters, a framing camera.
pub fn load_scene(path: &Path) -> Result<SceneDesc, SceneError> {
    let mut parts = load_meshes(path, true)?;
    let mut desc = SceneDesc {
        source: path.to_path_buf(),
        spp: 64,
        ..Default::default()
    };
    desc.warnings.append(&mut parts.warnings);
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut mtl: HashMap<String, MtlEntry> = HashMap::new();
    for lib in &parts.mtllibs {
        let p = dir.join(lib);
        match load_mtl(&p, &mut desc.warnings) {
            Ok(m) => mtl.extend(m),
            Err(e) => desc.warn(
                Some(Location::new(path, 0)),
                format!("{e}; using a grey diffuse material"),
            ),
        }
    }
    let mut ids: HashMap<String, (MaterialId, Option<Vec3>)> = HashMap::new();
    let mut default = None;
    for (mesh, mname) in parts.meshes {
        let (mat, emission) = match mname.as_ref().and_then(|n| mtl.get(n).map(|e| (n, e))) {
            Some((n, e)) => *ids.entry(n.clone()).or_insert_with(|| {
                let id = desc.add_material(e.material.clone());
                (id, e.emission)
            }),
            None => {
                if let Some(n) = &mname {
                    desc.warn(
                        Some(Location::new(path, 0)),
                        format!("material '{n}' is not in any mtllib; using grey diffuse"),
                    );
                }
                let id = *default.get_or_insert_with(|| {
                    let mut m = Material::diffuse(Vec3::splat(0.5));
                    m.two_sided = true;
                    desc.add_material(m)
                });
                (id, None)
            }
        };
        desc.shapes.push(ShapeDesc {
            analytic: None,
            mesh,
            to_world: Transform::IDENTITY,
            material: mat,
            emission: emission.map(|e| AreaEmission {
                radiance: Texture::Constant(e),
                two_sided: false,
            }),
            loc: Some(Location::new(path, 0)),
        });
    }
    super::desc::frame_scene(&mut desc);
    Ok(desc)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(name: &str, text: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("ml-obj-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn negative_indices_polygons_and_groups() {
        let p = write(
            "a.obj",
            "v 0 0 0\r\nv 1 0 0\r\nv 1 1 0\r\nv 0 1 0\r\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\ng quad\nusemtl a\nf -4/-4 -3/-3 -2/-2 -1/-1\nusemtl b # comment\nf 1 2 3\n",
        );
        let m = load_meshes(&p, true).unwrap();
        assert_eq!(m.meshes.len(), 2);
        assert_eq!(m.meshes[0].0.indices.len(), 2);
        assert_eq!(m.meshes[0].1.as_deref(), Some("a"));
        assert_eq!(m.meshes[0].0.uvs[0], Vec2::new(0.0, 1.0)); // flipped v
        assert!(m.meshes[1].0.uvs.is_empty());
    }

    #[test]
    fn errors_name_the_line() {
        let p = write("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 zero\n");
        let e = load_meshes(&p, true).err().unwrap().to_string();
        assert!(e.contains("bad.obj:3") && e.contains("zero"), "{e}");
        let p = write("bad2.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n");
        let e = load_meshes(&p, true).err().unwrap().to_string();
        assert!(
            e.contains("bad2.obj:4") && e.contains("out of range"),
            "{e}"
        );
        let p = write("bad3.obj", "v 0 0 0\nf 1 1\n");
        assert!(load_meshes(&p, true).is_err());
    }
}
