//! Stanford PLY, ASCII and binary (little and big endian): positions, normals and texture
//! coordinates of `vertex` elements and polygon lists of `face` elements (fan-triangulated);
//! other properties and elements are skipped. Counts are checked against the file size
//! before anything is allocated, so a hostile header cannot exhaust memory.

use super::desc::{SceneDesc, ShapeDesc};
use super::{Location, SceneError};
use crate::geometry::Mesh;
use crate::material::Material;
use crate::math::Transform;
use glam::{Vec2, Vec3};
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Scalar> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
}

#[derive(Clone, Debug)]
enum Property {
    Scalar(String, Scalar),
    List(String, Scalar, Scalar),
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

#[derive(Clone, Copy, PartialEq)]
enum Format {
    Ascii,
    Le,
    Be,
}

struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
    format: Format,
    path: &'a Path,
    /// ASCII: tokens of the current body; line numbers for messages.
    tokens: Vec<(&'a str, u32)>,
    tok: usize,
}

impl<'a> Reader<'a> {
    fn fail(&self, msg: impl Into<String>) -> SceneError {
        let line = if self.format == Format::Ascii {
            self.tokens
                .get(self.tok.min(self.tokens.len().saturating_sub(1)))
                .map_or(0, |t| t.1)
        } else {
            0
        };
        SceneError::Syntax {
            loc: Location::new(self.path, line),
            message: if self.format == Format::Ascii {
                msg.into()
            } else {
                format!("{} (at byte {})", msg.into(), self.pos)
            },
        }
    }

    fn read(&mut self, t: Scalar) -> Result<f64, SceneError> {
        if self.format == Format::Ascii {
            let Some(&(s, _)) = self.tokens.get(self.tok) else {
                return Err(self.fail("file ends before all elements were read"));
            };
            self.tok += 1;
            return s
                .parse::<f64>()
                .map_err(|_| self.fail(format!("'{s}' is not a number")));
        }
        let n = t.size();
        if self.pos + n > self.data.len() {
            return Err(self.fail("file is truncated"));
        }
        let b = &self.data[self.pos..self.pos + n];
        self.pos += n;
        let mut a = [0u8; 8];
        a[..n].copy_from_slice(b);
        if self.format == Format::Be {
            a[..n].reverse();
        }
        Ok(match t {
            Scalar::I8 => a[0] as i8 as f64,
            Scalar::U8 => a[0] as f64,
            Scalar::I16 => i16::from_le_bytes([a[0], a[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([a[0], a[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes(a),
        })
    }
}

fn header_err(path: &Path, line: usize, msg: impl Into<String>) -> SceneError {
    SceneError::Syntax {
        loc: Location::new(path, line as u32),
        message: msg.into(),
    }
}

/// Reads the mesh of a PLY file.
pub fn load_mesh(path: &Path, flip_v: bool) -> Result<Mesh, SceneError> {
    let data = std::fs::read(path).map_err(|e| SceneError::io(path, e))?;
    parse(&data, path, flip_v)
}

pub fn parse(data: &[u8], path: &Path, flip_v: bool) -> Result<Mesh, SceneError> {
    // header
    let end = data
        .windows(10)
        .position(|w| w == b"end_header")
        .ok_or_else(|| header_err(path, 1, "not a PLY file (no end_header)"))?;
    let header =
        std::str::from_utf8(&data[..end]).map_err(|_| header_err(path, 1, "header is not text"))?;
    let mut body = end + 10;
    while body < data.len() && (data[body] == b'\r' || data[body] == b' ') {
        body += 1;
    }
    if body < data.len() && data[body] == b'\n' {
        body += 1;
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut lines = header.lines().enumerate();
    match lines.next() {
        Some((_, l)) if l.trim() == "ply" => {}
        _ => return Err(header_err(path, 1, "not a PLY file (missing 'ply' magic)")),
    }
    for (i, l) in lines {
        let ln = i + 1;
        let t: Vec<&str> = l.split_ascii_whitespace().collect();
        match t.first().copied() {
            None | Some("comment") | Some("obj_info") => {}
            Some("format") => {
                format = Some(match t.get(1).copied() {
                    Some("ascii") => Format::Ascii,
                    Some("binary_little_endian") => Format::Le,
                    Some("binary_big_endian") => Format::Be,
                    f => return Err(header_err(path, ln, format!("unknown PLY format {f:?}"))),
                })
            }
            Some("element") => {
                let (Some(name), Some(count)) = (t.get(1), t.get(2)) else {
                    return Err(header_err(path, ln, "element needs a name and a count"));
                };
                let count: usize = count.parse().map_err(|_| {
                    header_err(path, ln, format!("element count '{count}' is not a number"))
                })?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let Some(e) = elements.last_mut() else {
                    return Err(header_err(path, ln, "property before any element"));
                };
                let p = if t.get(1) == Some(&"list") {
                    let (Some(c), Some(v), Some(n)) = (t.get(2), t.get(3), t.get(4)) else {
                        return Err(header_err(
                            path,
                            ln,
                            "list property needs count type, value type and name",
                        ));
                    };
                    let c = Scalar::parse(c)
                        .ok_or_else(|| header_err(path, ln, format!("unknown type '{c}'")))?;
                    let v = Scalar::parse(v)
                        .ok_or_else(|| header_err(path, ln, format!("unknown type '{v}'")))?;
                    Property::List(n.to_string(), c, v)
                } else {
                    let (Some(ty), Some(n)) = (t.get(1), t.get(2)) else {
                        return Err(header_err(path, ln, "property needs a type and a name"));
                    };
                    let ty = Scalar::parse(ty)
                        .ok_or_else(|| header_err(path, ln, format!("unknown type '{ty}'")))?;
                    Property::Scalar(n.to_string(), ty)
                };
                e.props.push(p);
            }
            Some(other) => {
                return Err(header_err(
                    path,
                    ln,
                    format!("unknown header line '{other}'"),
                ))
            }
        }
    }
    let format = format.ok_or_else(|| header_err(path, 1, "missing format line"))?;
    // every element needs at least one byte (binary) or one token (ascii): reject counts the
    // file cannot possibly hold before allocating for them
    let remaining = data.len().saturating_sub(body);
    let total: usize = elements
        .iter()
        .map(|e| e.count)
        .fold(0usize, |a, b| a.saturating_add(b));
    if total > remaining {
        return Err(header_err(
            path,
            1,
            format!(
                "header declares {total} elements but the file has only {remaining} bytes of data"
            ),
        ));
    }
    let body_text;
    let mut r = Reader {
        data,
        pos: body,
        format,
        path,
        tokens: Vec::new(),
        tok: 0,
    };
    if format == Format::Ascii {
        body_text = std::str::from_utf8(&data[body..])
            .map_err(|_| header_err(path, 1, "ASCII body is not text"))?;
        let header_lines = header.lines().count() as u32 + 1;
        for (i, l) in body_text.lines().enumerate() {
            for tok in l.split_ascii_whitespace() {
                r.tokens.push((tok, header_lines + 1 + i as u32));
            }
        }
    }
    let mut mesh = Mesh {
        name: path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("ply")
            .to_string(),
        ..Default::default()
    };
    let mut have_n = false;
    let mut have_uv = false;
    for e in &elements {
        let is_vertex = e.name == "vertex";
        let is_face = e.name == "face";
        if is_vertex {
            let names: Vec<&str> = e
                .props
                .iter()
                .map(|p| match p {
                    Property::Scalar(n, _) | Property::List(n, _, _) => n.as_str(),
                })
                .collect();
            have_n = names.contains(&"nx");
            have_uv = names
                .iter()
                .any(|n| matches!(*n, "u" | "s" | "texture_u" | "texture_s"));
            mesh.positions.reserve(e.count);
        }
        let mut vals = [0f64; 8]; // x y z nx ny nz u v
        for _ in 0..e.count {
            vals[..].fill(0.0);
            let mut face_idx: Vec<u32> = Vec::new();
            for p in &e.props {
                match p {
                    Property::Scalar(n, t) => {
                        let v = r.read(*t)?;
                        if is_vertex {
                            let slot = match n.as_str() {
                                "x" => 0,
                                "y" => 1,
                                "z" => 2,
                                "nx" => 3,
                                "ny" => 4,
                                "nz" => 5,
                                "u" | "s" | "texture_u" | "texture_s" => 6,
                                "v" | "t" | "texture_v" | "texture_t" => 7,
                                _ => continue,
                            };
                            vals[slot] = v;
                        }
                    }
                    Property::List(n, ct, vt) => {
                        let c = r.read(*ct)?;
                        if !(c >= 0.0) || c > 1e6 {
                            return Err(r.fail(format!("list length {c} is invalid")));
                        }
                        let c = c as usize;
                        let take = is_face && (n == "vertex_indices" || n == "vertex_index");
                        for _ in 0..c {
                            let v = r.read(*vt)?;
                            if take {
                                if !(v >= 0.0) || v >= u32::MAX as f64 {
                                    return Err(r.fail(format!("vertex index {v} is invalid")));
                                }
                                face_idx.push(v as u32);
                            }
                        }
                    }
                }
            }
            if is_vertex {
                mesh.positions
                    .push(Vec3::new(vals[0] as f32, vals[1] as f32, vals[2] as f32));
                if have_n {
                    mesh.normals
                        .push(Vec3::new(vals[3] as f32, vals[4] as f32, vals[5] as f32));
                }
                if have_uv {
                    let v = vals[7] as f32;
                    mesh.uvs
                        .push(Vec2::new(vals[6] as f32, if flip_v { 1.0 - v } else { v }));
                }
            }
            if is_face && face_idx.len() >= 3 {
                for k in 1..face_idx.len() - 1 {
                    mesh.indices
                        .push([face_idx[0], face_idx[k], face_idx[k + 1]]);
                }
            }
        }
    }
    let n = mesh.positions.len() as u32;
    if let Some(bad) = mesh.indices.iter().flatten().find(|&&i| i >= n) {
        return Err(header_err(
            path,
            0,
            format!("face refers to vertex {bad} but there are only {n}"),
        ));
    }
    Ok(mesh)
}

/// Loads a PLY file as a scene: a grey diffuse mesh, a framing camera, a default sky.
pub fn load_scene(path: &Path) -> Result<SceneDesc, SceneError> {
    let mesh = load_mesh(path, false)?;
    let mut desc = SceneDesc {
        source: path.to_path_buf(),
        spp: 64,
        ..Default::default()
    };
    let mut m = Material::diffuse(Vec3::splat(0.7));
    m.two_sided = true;
    let mat = desc.add_material(m);
    desc.shapes.push(ShapeDesc {
        analytic: None,
        mesh,
        to_world: Transform::IDENTITY,
        material: mat,
        emission: None,
        loc: Some(Location::new(path, 0)),
    });
    super::desc::frame_scene(&mut desc);
    Ok(desc)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ascii_and_binary_agree() {
        let ascii = b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty float confidence\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0 1\n1 0 0 1\n1 1 0 1\n0 1 0 1\n4 0 1 2 3\n";
        let m = parse(ascii, Path::new("a.ply"), false).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.indices, vec![[0, 1, 2], [0, 2, 3]]);
        let mut bin = b"ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n".to_vec();
        for v in [[0.0f64, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
            for c in v {
                bin.extend(c.to_be_bytes());
            }
        }
        bin.push(3);
        for i in [0u32, 1, 2] {
            bin.extend(i.to_be_bytes());
        }
        let m = parse(&bin, Path::new("b.ply"), false).unwrap();
        assert_eq!(m.positions[1], Vec3::X);
        assert_eq!(m.indices, vec![[0, 1, 2]]);
    }

    #[test]
    fn hostile_headers_fail_cleanly() {
        let huge = b"ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nend_header\n";
        assert!(parse(huge, Path::new("h.ply"), false).is_err());
        let trunc = b"ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n\x00\x00\x00\x00";
        let e = parse(trunc, Path::new("t.ply"), false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("truncated"), "{e}");
        let bad_index = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n3 0 1 2\n";
        let e = parse(bad_index, Path::new("i.ply"), false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("only 1"), "{e}");
        assert!(parse(b"garbage", Path::new("g.ply"), false).is_err());
    }
}
