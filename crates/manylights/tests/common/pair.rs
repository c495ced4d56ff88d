//! A small scene written twice — as glTF 2.0 (generated: buffers in a base64 data URI, or
//! as .glb) and as pbrt-v4 — for loader agreement tests and fuzzing seeds: a floor, a back
//! wall (rough metal), an emissive quad facing down, two instances of one cube, a point
//! light and a camera tilted 10° down.

/// Vertices and triangles of one mesh.
pub struct MeshData {
    pub positions: Vec<[f32; 3]>,
    pub indices: Vec<u32>,
}

fn quad(p: [[f32; 3]; 4]) -> MeshData {
    MeshData {
        positions: p.to_vec(),
        indices: vec![0, 1, 2, 0, 2, 3],
    }
}

pub fn floor() -> MeshData {
    quad([[-2., 0., -2.], [-2., 0., 2.], [2., 0., 2.], [2., 0., -2.]])
}
pub fn wall() -> MeshData {
    quad([[-2., 0., -2.], [2., 0., -2.], [2., 3., -2.], [-2., 3., -2.]])
}
pub fn light() -> MeshData {
    quad([
        [-0.5, 2.5, -0.5],
        [0.5, 2.5, -0.5],
        [0.5, 2.5, 0.5],
        [-0.5, 2.5, 0.5],
    ])
}

/// A cube of half-size 0.4 with outward winding (12 triangles).
pub fn cube() -> MeshData {
    let s = 0.4;
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = [0.0; 3];
            n[axis] = sign;
            let mut u = [0.0; 3];
            u[(axis + 1) % 3] = 1.0;
            // v = n × u
            let v = [
                n[1] * u[2] - n[2] * u[1],
                n[2] * u[0] - n[0] * u[2],
                n[0] * u[1] - n[1] * u[0],
            ];
            let base = positions.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                positions.push(std::array::from_fn(|k| s * (n[k] + u[k] * a + v[k] * b)));
            }
            indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
        }
    }
    MeshData { positions, indices }
}

pub const TILT_DEG: f32 = 10.0;
pub const YFOV_RAD: f32 = 0.8;
pub const EYE: [f32; 3] = [0.0, 1.2, 4.5];
/// Cube instances: translation and rotation about +y (degrees).
pub const CUBES: [([f32; 3], f32); 2] = [([-0.8, 0.4, 0.0], 0.0), ([0.9, 0.4, -0.5], 30.0)];
pub const POINT_POS: [f32; 3] = [1.5, 2.0, 1.5];
pub const POINT_RGB: [f32; 3] = [1.0, 0.8, 0.6];
pub const POINT_CD: f32 = 3.0;
pub const EMISSION: f32 = 5.0;

pub fn b64(data: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in data.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(T[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// (JSON, binary buffer). `uri`: the buffer's uri (None: the GLB's own chunk).
pub fn gltf_parts(uri: Option<&str>) -> (String, Vec<u8>) {
    let meshes = [floor(), wall(), light(), cube()];
    let mut bin: Vec<u8> = Vec::new();
    let (mut views, mut accs, mut mjson) = (Vec::new(), Vec::new(), Vec::new());
    let mats = [0, 1, 2, 3];
    for (mi, m) in meshes.iter().enumerate() {
        let (lo, hi) = m
            .positions
            .iter()
            .fold(([f32::MAX; 3], [f32::MIN; 3]), |(lo, hi), p| {
                (
                    std::array::from_fn(|k| lo[k].min(p[k])),
                    std::array::from_fn(|k| hi[k].max(p[k])),
                )
            });
        let off = bin.len();
        for p in &m.positions {
            for c in p {
                bin.extend(c.to_le_bytes());
            }
        }
        views.push(format!(
            r#"{{"buffer":0,"byteOffset":{off},"byteLength":{},"target":34962}}"#,
            m.positions.len() * 12
        ));
        accs.push(format!(
            r#"{{"bufferView":{},"componentType":5126,"count":{},"type":"VEC3","min":[{},{},{}],"max":[{},{},{}]}}"#,
            views.len() - 1,
            m.positions.len(),
            lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]
        ));
        let off = bin.len();
        for i in &m.indices {
            bin.extend(i.to_le_bytes());
        }
        views.push(format!(
            r#"{{"buffer":0,"byteOffset":{off},"byteLength":{},"target":34963}}"#,
            m.indices.len() * 4
        ));
        accs.push(format!(
            r#"{{"bufferView":{},"componentType":5125,"count":{},"type":"SCALAR"}}"#,
            views.len() - 1,
            m.indices.len()
        ));
        mjson.push(format!(
            r#"{{"name":"m{mi}","primitives":[{{"attributes":{{"POSITION":{}}},"indices":{},"material":{}}}]}}"#,
            accs.len() - 2,
            accs.len() - 1,
            mats[mi]
        ));
    }
    let half = (TILT_DEG.to_radians() * 0.5).sin_cos();
    let mut nodes = vec![
        r#"{"mesh":0}"#.to_string(),
        r#"{"mesh":1}"#.to_string(),
        r#"{"mesh":2}"#.to_string(),
        format!(
            r#"{{"name":"cam","camera":0,"translation":[{},{},{}],"rotation":[{},0,0,{}]}}"#,
            EYE[0], EYE[1], EYE[2], -half.0, half.1
        ),
        format!(
            r#"{{"translation":[{},{},{}],"extensions":{{"KHR_lights_punctual":{{"light":0}}}}}}"#,
            POINT_POS[0], POINT_POS[1], POINT_POS[2]
        ),
    ];
    for (t, deg) in CUBES {
        let h = (deg.to_radians() * 0.5).sin_cos();
        nodes.push(format!(
            r#"{{"mesh":3,"translation":[{},{},{}],"rotation":[0,{},0,{}]}}"#,
            t[0], t[1], t[2], h.0, h.1
        ));
    }
    let node_ids: Vec<String> = (0..nodes.len()).map(|i| i.to_string()).collect();
    let buffer = match uri {
        Some(u) => format!(r#"{{"byteLength":{},"uri":"{u}"}}"#, bin.len()),
        None => format!(r#"{{"byteLength":{}}}"#, bin.len()),
    };
    let json = format!(
        r#"{{"asset":{{"version":"2.0","generator":"manylights test"}},
"extensionsUsed":["KHR_lights_punctual","KHR_materials_emissive_strength"],
"extensions":{{"KHR_lights_punctual":{{"lights":[{{"type":"point","color":[{},{},{}],"intensity":{POINT_CD}}}]}}}},
"scene":0,"scenes":[{{"nodes":[{}]}}],
"nodes":[{}],
"cameras":[{{"type":"perspective","perspective":{{"yfov":{YFOV_RAD},"aspectRatio":1.3333334,"znear":0.01,"zfar":100}}}}],
"materials":[
 {{"name":"floor","pbrMetallicRoughness":{{"baseColorFactor":[0.7,0.7,0.7,1],"metallicFactor":0,"roughnessFactor":1}}}},
 {{"name":"wall","pbrMetallicRoughness":{{"baseColorFactor":[0.9,0.6,0.3,1],"metallicFactor":1,"roughnessFactor":0.5}}}},
 {{"name":"light","pbrMetallicRoughness":{{"baseColorFactor":[0,0,0,1],"metallicFactor":0,"roughnessFactor":1}},"emissiveFactor":[1,1,1],"extensions":{{"KHR_materials_emissive_strength":{{"emissiveStrength":{EMISSION}}}}}}},
 {{"name":"cube","pbrMetallicRoughness":{{"baseColorFactor":[0.2,0.4,0.8,1],"metallicFactor":0,"roughnessFactor":1}}}}],
"meshes":[{}],
"buffers":[{buffer}],
"bufferViews":[{}],
"accessors":[{}]}}"#,
        POINT_RGB[0],
        POINT_RGB[1],
        POINT_RGB[2],
        node_ids.join(","),
        nodes.join(","),
        mjson.join(","),
        views.join(","),
        accs.join(",")
    );
    (json, bin)
}

/// The scene as a `.gltf` with its buffer in a data URI.
pub fn gltf_text() -> String {
    let (_, bin) = gltf_parts(None);
    let uri = format!("data:application/octet-stream;base64,{}", b64(&bin));
    gltf_parts(Some(&uri)).0
}

/// The scene as a `.glb`.
pub fn glb() -> Vec<u8> {
    let (json, bin) = gltf_parts(None);
    glb_of(json, bin)
}

/// A `.glb` container of a JSON chunk and a binary chunk.
pub fn glb_of(json: String, mut bin: Vec<u8>) -> Vec<u8> {
    let mut j = json.into_bytes();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((j.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(j);
    out.extend((bin.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(bin);
    out
}

fn pbrt_mesh(m: &MeshData) -> String {
    let p: Vec<String> = m
        .positions
        .iter()
        .flatten()
        .map(|x| x.to_string())
        .collect();
    let i: Vec<String> = m.indices.iter().map(|x| x.to_string()).collect();
    format!(
        "Shape \"trianglemesh\" \"point3 P\" [ {} ] \"integer indices\" [ {} ]\n",
        p.join(" "),
        i.join(" ")
    )
}

/// The same scene in pbrt-v4 (materials chosen to map onto the same of ours).
pub fn pbrt_text() -> String {
    let t = TILT_DEG.to_radians();
    let dir = [0.0, -t.sin(), -t.cos()];
    let up = [0.0, t.cos(), -t.sin()];
    // pbrt is left-handed: the same LookAt shows the scene mirrored relative to a
    // right-handed camera (glTF's), so exporters put a mirror first (Blender's does too)
    let mut s = String::from("Scale -1 1 1\n");
    s += &format!(
        "LookAt {} {} {}  {} {} {}  {} {} {}\n",
        EYE[0],
        EYE[1],
        EYE[2],
        EYE[0] + dir[0],
        EYE[1] + dir[1],
        EYE[2] + dir[2],
        up[0],
        up[1],
        up[2]
    );
    s += &format!(
        "Camera \"perspective\" \"float fov\" [ {} ]\n",
        YFOV_RAD.to_degrees()
    );
    s += "Film \"rgb\" \"integer xresolution\" 640 \"integer yresolution\" 480 \"string filename\" \"pair.exr\"\n";
    s += "Sampler \"halton\" \"integer pixelsamples\" 16\nWorldBegin\n";
    s += &format!(
        "LightSource \"point\" \"rgb I\" [ {} {} {} ] \"point3 from\" [ {} {} {} ]\n",
        POINT_RGB[0] * POINT_CD,
        POINT_RGB[1] * POINT_CD,
        POINT_RGB[2] * POINT_CD,
        POINT_POS[0],
        POINT_POS[1],
        POINT_POS[2]
    );
    s += "MakeNamedMaterial \"floor\" \"string type\" \"coateddiffuse\" \"rgb reflectance\" [ 0.7 0.7 0.7 ] \"float roughness\" 1\n";
    // pbrt remaps roughness to α = √r: α 0.25 (glTF roughness 0.5) is r = 0.0625
    s += "MakeNamedMaterial \"wall\" \"string type\" \"conductor\" \"rgb reflectance\" [ 0.9 0.6 0.3 ] \"float roughness\" 0.0625\n";
    s += "MakeNamedMaterial \"cube\" \"string type\" \"coateddiffuse\" \"rgb reflectance\" [ 0.2 0.4 0.8 ] \"float roughness\" 1\n";
    s += "NamedMaterial \"floor\"\n";
    s += &pbrt_mesh(&floor());
    s += "NamedMaterial \"wall\"\n";
    s += &pbrt_mesh(&wall());
    s += &format!(
        "AttributeBegin\n  AreaLightSource \"diffuse\" \"rgb L\" [ {EMISSION} {EMISSION} {EMISSION} ]\n  Material \"coateddiffuse\" \"rgb reflectance\" [ 0 0 0 ] \"float roughness\" 1\n  {}AttributeEnd\n",
        pbrt_mesh(&light())
    );
    s += "ObjectBegin \"cube\"\nNamedMaterial \"cube\"\n";
    s += &pbrt_mesh(&cube());
    s += "ObjectEnd\n";
    for (t, deg) in CUBES {
        s += &format!(
            "AttributeBegin\n  Translate {} {} {}\n  Rotate {deg} 0 1 0\n  ObjectInstance \"cube\"\nAttributeEnd\n",
            t[0], t[1], t[2]
        );
    }
    s
}

/// A wavy n×n grid (2n² triangles) with normals and uvs: (positions, normals, uvs, indices).
#[allow(clippy::type_complexity)]
pub fn grid(n: usize) -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<[f32; 2]>, Vec<u32>) {
    let (mut p, mut nn, mut uv, mut idx) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for j in 0..=n {
        for i in 0..=n {
            let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
            let h = 0.05 * (20.0 * u).sin() * (20.0 * v).cos();
            p.push([u * 2.0 - 1.0, h, v * 2.0 - 1.0]);
            nn.push([0.0, 1.0, 0.0]);
            uv.push([u, v]);
        }
    }
    let w = (n + 1) as u32;
    for j in 0..n as u32 {
        for i in 0..n as u32 {
            let a = j * w + i;
            idx.extend([a, a + w, a + 1, a + 1, a + w, a + w + 1]);
        }
    }
    (p, nn, uv, idx)
}

/// The grid as a `.glb` (one mesh, default material, no camera: the loader frames it).
pub fn grid_glb(n: usize) -> Vec<u8> {
    let (p, nn, uv, idx) = grid(n);
    let mut bin = Vec::with_capacity(p.len() * 32 + idx.len() * 4);
    for x in p
        .iter()
        .flatten()
        .chain(nn.iter().flatten())
        .chain(uv.iter().flatten())
    {
        bin.extend(x.to_le_bytes());
    }
    for i in &idx {
        bin.extend(i.to_le_bytes());
    }
    let nv = p.len();
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"NORMAL":1,"TEXCOORD_0":2}},"indices":3}}]}}],
"buffers":[{{"byteLength":{}}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":{}}},{{"buffer":0,"byteOffset":{},"byteLength":{}}},{{"buffer":0,"byteOffset":{},"byteLength":{}}},{{"buffer":0,"byteOffset":{},"byteLength":{}}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":{nv},"type":"VEC3","min":[-1,-1,-1],"max":[1,1,1]}},{{"bufferView":1,"componentType":5126,"count":{nv},"type":"VEC3"}},{{"bufferView":2,"componentType":5126,"count":{nv},"type":"VEC2"}},{{"bufferView":3,"componentType":5125,"count":{},"type":"SCALAR"}}]}}"#,
        bin.len(),
        nv * 12,
        nv * 12,
        nv * 12,
        nv * 24,
        nv * 8,
        nv * 32,
        idx.len() * 4,
        idx.len()
    );
    glb_of(json, bin)
}

/// The grid as a pbrt-v4 `trianglemesh` (text) with an area light above it.
pub fn grid_pbrt(n: usize) -> String {
    use std::fmt::Write;
    let (p, nn, uv, idx) = grid(n);
    let mut s = String::from("LookAt 0 3 3 0 0 0 0 1 0\nCamera \"perspective\" \"float fov\" 45\nWorldBegin\nAttributeBegin\nAreaLightSource \"diffuse\" \"rgb L\" [4 4 4]\nShape \"sphere\" \"float radius\" 0.2\nAttributeEnd\nShape \"trianglemesh\"\n\"point3 P\" [");
    for x in p.iter().flatten() {
        let _ = write!(s, " {x}");
    }
    s += " ]\n\"normal N\" [";
    for x in nn.iter().flatten() {
        let _ = write!(s, " {x}");
    }
    s += " ]\n\"point2 uv\" [";
    for x in uv.iter().flatten() {
        let _ = write!(s, " {x}");
    }
    s += " ]\n\"integer indices\" [";
    for i in &idx {
        let _ = write!(s, " {i}");
    }
    s += " ]\n";
    s
}
