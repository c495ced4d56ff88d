//! A one-quad glTF file built in memory (buffer and PNG images as base64 data URIs) for
//! the material-feature tests and as a fuzzing seed: the quad spans [−1, 1]² at z = 0,
//! faces +z, with TEXCOORD_0 running u along +x and v along −y (glTF's v runs down the
//! image), and optionally TEXCOORD_1 (u mirrored) and TANGENT.

/// What the quad's file holds besides its geometry.
pub struct Quad {
    /// The JSON of its one material (textures index `images` in order).
    pub material: String,
    /// PNG files, one texture each (nearest filtering, clamped).
    pub images: Vec<Vec<u8>>,
    pub uv1: bool,
    pub tangent: Option<[f32; 4]>,
}

pub const POSITIONS: [[f32; 3]; 4] = [[-1., -1., 0.], [1., -1., 0.], [1., 1., 0.], [-1., 1., 0.]];
pub const UV0: [[f32; 2]; 4] = [[0., 1.], [1., 1.], [1., 0.], [0., 0.]];
pub const UV1: [[f32; 2]; 4] = [[1., 1.], [0., 1.], [0., 0.], [1., 0.]];

pub fn base64(data: &[u8]) -> String {
    const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in data.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// An RGBA PNG of `w`×`h` pixels from `f(x, y)`.
pub fn png(w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 4]) -> Vec<u8> {
    let img = image::RgbaImage::from_fn(w, h, |x, y| image::Rgba(f(x, y)));
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

/// An RGB PNG (no alpha channel).
pub fn png_rgb(w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 3]) -> Vec<u8> {
    let img = image::RgbImage::from_fn(w, h, |x, y| image::Rgb(f(x, y)));
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

pub fn gltf(q: &Quad) -> String {
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut push = |bin: &mut Vec<u8>, data: &[f32], count: usize, ty: &str, extra: &str| {
        let off = bin.len();
        for x in data {
            bin.extend(x.to_le_bytes());
        }
        views.push(format!(
            r#"{{"buffer":0,"byteOffset":{off},"byteLength":{}}}"#,
            data.len() * 4
        ));
        accessors.push(format!(
            r#"{{"bufferView":{},"componentType":5126,"count":{count},"type":"{ty}"{extra}}}"#,
            views.len() - 1
        ));
        accessors.len() - 1
    };
    let flat = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<f32>>();
    let flat2 = |v: &[[f32; 2]]| v.iter().flatten().copied().collect::<Vec<f32>>();
    let pos = push(
        &mut bin,
        &flat(&POSITIONS),
        4,
        "VEC3",
        r#","min":[-1,-1,0],"max":[1,1,0]"#,
    );
    let nrm = push(&mut bin, &flat(&[[0., 0., 1.]; 4]), 4, "VEC3", "");
    let uv0 = push(&mut bin, &flat2(&UV0), 4, "VEC2", "");
    let mut attrs = format!(r#""POSITION":{pos},"NORMAL":{nrm},"TEXCOORD_0":{uv0}"#);
    if q.uv1 {
        let a = push(&mut bin, &flat2(&UV1), 4, "VEC2", "");
        attrs += &format!(r#","TEXCOORD_1":{a}"#);
    }
    if let Some(t) = q.tangent {
        let data: Vec<f32> = (0..4).flat_map(|_| t).collect();
        let a = push(&mut bin, &data, 4, "VEC4", "");
        attrs += &format!(r#","TANGENT":{a}"#);
    }
    let off = bin.len();
    for i in [0u32, 1, 2, 0, 2, 3] {
        bin.extend(i.to_le_bytes());
    }
    views.push(format!(
        r#"{{"buffer":0,"byteOffset":{off},"byteLength":24}}"#
    ));
    accessors.push(format!(
        r#"{{"bufferView":{},"componentType":5125,"count":6,"type":"SCALAR"}}"#,
        views.len() - 1
    ));
    let idx = accessors.len() - 1;
    let images: Vec<String> = q
        .images
        .iter()
        .map(|p| format!(r#"{{"uri":"data:image/png;base64,{}"}}"#, base64(p)))
        .collect();
    let textures: Vec<String> = (0..q.images.len())
        .map(|i| format!(r#"{{"source":{i},"sampler":0}}"#))
        .collect();
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{{"attributes":{{{attrs}}},"indices":{idx},"material":0}}]}}],
"materials":[{material}],
{tex}"accessors":[{accessors}],"bufferViews":[{views}],
"buffers":[{{"byteLength":{len},"uri":"data:application/octet-stream;base64,{b64}"}}]}}"#,
        material = q.material,
        tex = if q.images.is_empty() {
            String::new()
        } else {
            format!(
                r#""samplers":[{{"magFilter":9728,"minFilter":9728,"wrapS":33071,"wrapT":33071}}],
"textures":[{}],"images":[{}],"#,
                textures.join(","),
                images.join(",")
            )
        },
        accessors = accessors.join(","),
        views = views.join(","),
        len = bin.len(),
        b64 = base64(&bin),
    )
}
